"""`thinkbot bench localizer`: full, no-graph and the baselines on GridHome or ALFRED maps.

GridHome: maps and targets exactly as in training (``make_dataset``) on the split asked
for. ALFRED: each trajectory's scene imported into GridHome (``thinkbot.alfred.importer``), the map
revealed by a full turn in place at the start pose, the target = ``object_target``, the
truth = the cells of the receptacle it sits in (and its own cell).

Every model answers the same ``LocalizeRequest`` (map encoded as on the wire, the sub-goal
text, the agent pose and the target class; the networks read only the map and the text).
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from thinkbot.client.maps import decode_map, encode_map
from thinkbot.client.schema import AgentPose, LocalizeOptions, LocalizeRequest, ObjectClass
from thinkbot.lab.localizer_data import (
    Dataset,
    Example,
    Snapshot,
    rollout_maps,
    subgoal_text,
    truth_mask,
)
from thinkbot.models.localizer.evaluate import Score, score_heatmap, summarize
from thinkbot.sim.dynamics import LowAction
from thinkbot.sim.world import State

# "colocation" is the prior alone; "colocation+seen" (benchmark-only, no
# LocalizerModel value) first points at the target's own observed cells, then the prior.
ROWS = ("full", "no-graph", "random", "frontier", "colocation", "colocation+seen")


def look_around(state: State) -> tuple[np.ndarray, tuple[int, int]]:
    """The map after a full turn in place (4 x RotateRight) at the start pose, and the agent."""
    taken: list[tuple[np.ndarray, tuple[int, int]]] = []
    turn = [LowAction("RotateRight")] * 4
    rollout_maps(state, turn, {4}, lambda _s, g, a: taken.append((g, a)))
    return taken[-1]


def alfred_dataset(path: str | Path, split: str, n: int, seed: int = 0) -> Dataset:
    """Examples from ``n`` importable ALFRED trajectories of ``split``, a seeded sample.

    The split's trajectories are listed task by task, so the first ``n`` would all share a
    few target classes; a seeded shuffle spreads them over the split.
    """
    from thinkbot.alfred.importer import import_trajectory
    from thinkbot.alfred.reader import open_alfred
    from thinkbot.sim.mapping import CATEGORIES

    source = open_alfred(path)
    data = Dataset(categories=list(CATEGORIES))
    ids = list(source.trajectory_ids(split))
    random.Random(seed).shuffle(ids)
    for traj_id in ids:
        if len(data) >= n:
            break
        try:
            traj = source.trajectory(split, traj_id)
            ep = import_trajectory(source, traj)
        except Exception:
            continue
        target = traj.pddl_params.object_target
        truth = truth_mask(ep.state, target)
        if not truth.any():
            continue
        rng = random.Random(f"{seed}:{traj.id}")
        grid, agent = look_around(ep.state)
        data.snapshots.append(Snapshot.pack(grid, agent))
        text = subgoal_text("PickupObject", target, rng)
        data.examples.append(
            Example(len(data.snapshots) - 1, text, target, np.packbits(truth.ravel()), "alfred")
        )
    return data


def _request(data: Dataset, i: int) -> tuple[LocalizeRequest, np.ndarray, np.ndarray]:
    grid, text, truth, ex = data.item(i)
    snap = data.snapshots[ex.snapshot]
    target = ObjectClass(ex.target) if ex.target in ObjectClass.__members__ else None
    request = LocalizeRequest(
        map=encode_map(grid, data.categories),
        text=text,
        target=target,
        agent=AgentPose(x=snap.agent[0], y=snap.agent[1]),
        top_k=3,
        options=LocalizeOptions(),
    )
    return request, decode_map(request.map), truth


def run_benchmark(
    data: Dataset,
    weights_dir: str | None = None,
    priors_path: str | None = None,
    rows: tuple[str, ...] = ROWS,
    progress: Callable[[int], None] | None = None,
) -> dict[str, dict[str, float | int | str]]:
    """One summary row per model over every example of ``data`` (an error row if it cannot run)."""
    from thinkbot.client.schema import LocalizerModel
    from thinkbot.models.localizer.base import Localizer, LocalizerConfig
    from thinkbot.models.localizer.baselines import (
        COLOCATION_SEEN,
        BaselineLocalizer,
        ColocationPrior,
    )
    from thinkbot.models.localizer.common import LocalizerError
    from thinkbot.models.localizer.factory import ThinkBotLocalizer, default_priors_path
    from thinkbot.models.localizer.inference import NetworkLocalizer, forward_heatmaps

    localizer = ThinkBotLocalizer(
        LocalizerConfig(
            default_model=LocalizerModel.OBSERVED_MASK,
            weights_dir=weights_dir,
            priors_path=priors_path,
        )
    )
    errors: dict[str, str] = {}
    models: dict[str, Localizer] = {}
    for row in rows:  # a model that cannot run (no weights, no prior CSV) gets an error row
        try:
            if row == COLOCATION_SEEN:  # not a service model: built here from the same CSV
                prior = ColocationPrior(priors_path or default_priors_path())
                models[row] = BaselineLocalizer(COLOCATION_SEEN, prior)
            else:
                models[row] = localizer.model_for(LocalizerModel(row))
        except LocalizerError as exc:
            errors[row] = f"{type(exc).__name__}: {exc}"
    rows = tuple(r for r in rows if r not in errors)
    scores: dict[str, list[Score]] = {r: [] for r in rows}
    seen: list[bool] = []  # the target is already on the map (any baseline can point at it)
    timings: dict[str, float] = dict.fromkeys(rows, 0.0)
    try:
        batch = 32
        for s in range(0, len(data), batch):
            chunk = [_request(data, i) for i in range(s, min(len(data), s + batch))]
            for req, g, _ in chunk:
                cats = req.map.categories
                name = None if req.target is None else req.target.value
                seen.append(name in cats and bool(g[cats.index(name)].any()))
            for row in rows:
                model = models[row]
                t0 = time.perf_counter()
                if isinstance(model, NetworkLocalizer):
                    prepared = [model.prepare(req, g) for req, g, _ in chunk]
                    texts, grids, targets = (list(col) for col in zip(*prepared, strict=True))
                    heats = forward_heatmaps(model.model, model.encoder, texts, grids, targets)
                elif isinstance(model, BaselineLocalizer):
                    heats = [model.heatmap(req, g) for req, g, _ in chunk]
                else:
                    raise TypeError(f"row {row!r}: unexpected localizer {type(model).__name__}")
                timings[row] += time.perf_counter() - t0
                for heat, (_, _, truth) in zip(heats, chunk, strict=True):
                    scores[row].append(score_heatmap(heat, truth))
            if progress is not None:
                progress(min(len(data), s + batch))
    finally:
        localizer.close()
    table: dict[str, dict[str, float | int | str]] = {r: {"error": e} for r, e in errors.items()}
    for row in rows:
        table[row] = dict(summarize(scores[row]))
        # Extra fields: the same metrics split by whether the target was already seen.
        # unseen_* (target not on the map yet) is the case the localizer exists for; the
        # top1_target_* / n_target_* names are kept for readers of the earlier JSON and
        # for the CLI's table.
        for flag, label in ((True, "seen"), (False, "unseen")):
            part = summarize([sc for sc, f in zip(scores[row], seen, strict=True) if f == flag])
            table[row][f"{label}_top1"] = part["top1"]
            table[row][f"{label}_top3"] = part["top3"]
            table[row][f"{label}_n"] = part["n"]
            table[row][f"top1_target_{label}"] = part["top1"]
            table[row][f"n_target_{label}"] = part["n"]
        table[row]["ms_per_map"] = round(1000 * timings[row] / max(len(data), 1), 2)
    return table
