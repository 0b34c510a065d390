"""Where objects are kept: the network's heat read against the receptacles on the map.

An object lies on or in a receptacle, never on bare floor, and some receptacles hold it far
more often than others: a pillow lies on a bed or a sofa, now and then on an arm chair,
never in a sink. The network regresses heat per cell and spreads much of it over unexplored
space: on ALFRED valid_seen's localize calls for a pickupable target not yet seen, 55% of
its mass lay on unexplored cells while the true receptacle was already on the map in 72% of
them (``models/localizer/results/README.md``). ``where_kept`` weighs each cell by what the
map already shows there:

- explored free floor: 0 (nothing is kept there);
- an explored receptacle: x ``KEPT_BOOST`` times its share of the target in ALFRED's train
  plans (``holders``: how often the target starts there, over its likeliest receptacle), at
  least ``NEVER_KEPT`` (a receptacle it never starts in, a lamp); a container that opens
  (a fridge, a drawer) at least x 1: its inside is not on the map, so what the map shows
  is no reason to weigh it below the network's own guess;
- the target's own sightings: x ``KEPT_BOOST``;
- unexplored cells: unchanged.

The network still ranks the cells within each receptacle class; what changes is the weight
of one receptacle class against another and of what is known against what is not. A target
with no row (a fixture such as a desk) is answered as the network says. With ``KEPT_HEAT``
on, ``full`` and ``no-graph`` answer through it alike (``inference.forward_heatmaps``); the
baselines never do.

The holder table is ALFRED *train* data (``sim/data/alfred_priors.json``, made by
``thinkbot.alfred.priors``): ``placement``, every room type together.
"""

from __future__ import annotations

import json
from collections import Counter
from functools import cache
from importlib import resources

import numpy as np

from thinkbot.models.localizer.network import BASE_CHANNELS
from thinkbot.vocabulary import Cap, ObjectClass, caps

# Off by default: on ALFRED valid_seen (all 820) it gives full +0.9 PLWSR (56.20 against
# 55.31, SR unchanged), on GridHome valid_seen a tie (72.13 against 72.14), but on GridHome's
# hard subset, where every object is hidden in a closed container, -2.2 PLWSR (59.35 against
# 61.52, one success fewer): ALFRED's train placements put most objects on open surfaces,
# and the weight they give counters and tables sends the search there before the container
# (models/localizer/results/README.md).
KEPT_HEAT = False
KEPT_BOOST = 8.0
NEVER_KEPT = 0.05


@cache
def holders() -> dict[str, dict[str, float]]:
    """object class -> {receptacle class: how often it starts there, over the most often}.

    From ALFRED train's ``placement`` (all room types together); a class that never starts
    anywhere there falls back to ``accepts`` (the receptacles it was put in or taken out of).
    """
    text = resources.files("thinkbot.sim").joinpath("data/alfred_priors.json").read_text()
    data = json.loads(text)
    counts: dict[str, Counter[str]] = {}
    for objects in data["placement"].values():
        for obj, receptacles in objects.items():
            counts.setdefault(obj, Counter()).update(receptacles)
    placed = set(counts)
    for receptacle, objects in data["accepts"].items():
        for obj, n in objects.items():
            if obj not in placed:
                counts.setdefault(obj, Counter())[receptacle] += n
    return {obj: {r: n / max(c.values()) for r, n in c.items()} for obj, c in counts.items()}


def _opens(name: str) -> bool:
    """Whether the class opens (a fridge, a drawer): what it holds is not on the map."""
    member = ObjectClass.__members__.get(name)
    return member is not None and bool(caps(member) & Cap.OPENABLE)


def where_kept(
    heat: np.ndarray,
    grid: np.ndarray,
    channels: list[str],
    target: str | None,
    *,
    boost: float | None = None,
    never: float | None = None,
) -> np.ndarray:
    """``heat`` (H, W) rescaled by the receptacles of ``grid`` (C, H, W), in [0, 1] again.

    ``channels`` names ``grid``'s channels (``obstacle`` and ``explored`` among them);
    ``target`` is the class looked for. The result is divided by its maximum when that
    exceeds 1, so the answer stays a heatmap in [0, 1] with the same ranking.
    """
    boost = KEPT_BOOST if boost is None else boost
    never = NEVER_KEPT if never is None else never
    kept_in = holders().get(target) if target is not None else None
    if not kept_in or "explored" not in channels or "obstacle" not in channels:
        return heat
    explored = grid[channels.index("explored")] > 0.5
    obstacle = grid[channels.index("obstacle")] > 0.5
    weight = np.ones(heat.shape, dtype=np.float32)
    weight[explored & ~obstacle] = 0.0
    per_class = np.array(
        [
            0.0
            if name in BASE_CHANNELS or name == target  # map channels, not classes
            else max(boost * kept_in.get(name, 0.0), 1.0 if _opens(name) else never)
            for name in channels
        ],
        dtype=np.float32,
    )  # (C,)
    known = ((grid > 0.5) & explored).astype(np.float32) * per_class[:, None, None]  # (C, H, W)
    known = known.max(axis=0)  # (H, W): a cell of two classes (a lamp on a desk) takes the larger
    if target in channels:  # a sighting weighs as a holder, wherever it is
        known[grid[channels.index(target)] > 0.5] = boost
    has_class = known > 0
    weight[has_class] = known[has_class]
    out = (heat * weight).astype(np.float32)
    peak = float(out.max())
    return out / peak if peak > 1.0 else out
