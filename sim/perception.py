"""Egocentric observations: what the agent sees from its pose.

The field of view is a 90 degree cone ahead (cells with forward distance f >= 1 and lateral offset
|l| <= f) out to ``VIEW_RANGE_CELLS``; walls and tall fixtures (fridges, shelves) block the line of
sight, low furniture does not. Small objects are seen only within ``SMALL_RANGE_CELLS``; objects
inside a closed container are never seen. Visibility is a pure function of (scene, pose), so it is
computed once per pose and cached on the scene: that keeps ``step`` and ``observe`` fast.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

from thinkbot.sim.capabilities import CLASSES, ROOM_OBJECTS
from thinkbot.sim.world import Cell, ObjectState, Pose, Scene, State

VIEW_RANGE_CELLS = 14  # 3.5 m
SMALL_RANGE_CELLS = 6  # 1.5 m: small things only up close
INTERACT_RANGE_CELLS = 6  # 1.5 m, ALFRED's visibility distance for interaction


class SeenCell(NamedTuple):
    """One cell in view: ``kind`` is "floor", "wall" or "fixture" (with ``cls``, ``object_id``).

    Observation parts are NamedTuples: immutable like the rest of the state, and several times
    cheaper to build than frozen dataclasses (they are made on every step).
    """

    x: int
    y: int
    kind: str
    cls: str | None = None
    object_id: str | None = None


class SeenObject(NamedTuple):
    """A visible object (fixtures included, with ``parent`` None) at its cell."""

    id: str
    cls: str
    x: int
    y: int
    parent: str | None
    is_open: bool = False
    is_on: bool = False
    is_sliced: bool = False
    is_hot: bool = False
    is_cold: bool = False
    is_clean: bool = False

    @property
    def cell(self) -> Cell:
        return (self.x, self.y)


@dataclass(frozen=True, slots=True)
class Observation:
    pose: Pose
    cells: tuple[SeenCell, ...]
    objects: tuple[SeenObject, ...]
    holding: str | None  # object id in hand
    holding_cls: str | None


_LOOKALIKES: tuple[tuple[str, ...], ...] = (
    ("Mug", "Cup"),
    ("Knife", "ButterKnife"),
    ("Fork", "Spoon"),
    ("Pen", "Pencil"),
    ("SaltShaker", "PepperShaker"),
    ("SoapBottle", "SprayBottle"),
    ("WineBottle", "Glassbottle"),
    ("Bowl", "Plate"),
    ("Pan", "Pot"),
    ("Apple", "Tomato", "Potato"),
    ("Cloth", "Towel", "HandTowel"),
    ("CellPhone", "RemoteControl", "CreditCard"),
    ("Book", "Newspaper", "Laptop"),
    ("Vase", "Statue", "Candle"),
    ("TissueBox", "Box"),
    ("SoapBar", "DishSponge"),
)
# What a noisy detector may report a class as.
CONFUSABLE: dict[str, frozenset[str]] = {
    cls: frozenset(group) - {cls} for group in _LOOKALIKES for cls in group
}


@dataclass(frozen=True)
class NoiseParams:
    """Seeded detection noise (off unless passed to ``observe``).

    Each visible pickupable object is missed with ``miss_prob`` or reported as another class with
    ``confuse_prob`` (a look-alike from ``CONFUSABLE`` when it has one, else a class of the
    room). The draw depends only on (seed, step, pose), so a replay sees the same noise.
    """

    seed: int = 0
    miss_prob: float = 0.1
    confuse_prob: float = 0.05

    def __post_init__(self) -> None:
        for name in ("miss_prob", "confuse_prob"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p}")


def _round(v: float) -> int:
    return int(v + 0.5) if v >= 0 else -int(-v + 0.5)


@cache
def _rays(
    heading: str, radius: int
) -> tuple[tuple[int, int, int, tuple[tuple[int, int], ...]], ...]:
    """Relative (dx, dy, dist2, cells strictly between) for every cell in the view cone."""
    out = []
    for f in range(1, radius + 1):
        for lat in range(-f, f + 1):
            d2 = f * f + lat * lat
            if d2 > radius * radius:
                continue
            dx, dy = {"N": (lat, -f), "E": (f, lat), "S": (-lat, f), "W": (-f, -lat)}[heading]
            n = 3 * max(abs(dx), abs(dy))
            between: list[tuple[int, int]] = []
            for k in range(1, n):
                c = (_round(dx * k / n), _round(dy * k / n))
                if c not in ((0, 0), (dx, dy)) and c not in between:
                    between.append(c)
            out.append((dx, dy, d2, tuple(between)))
    out.sort(key=lambda r: r[2])
    return tuple(out)


def _cell_table(scene: Scene) -> list[Cell]:
    """One shared tuple per cell (row-major): every cached table points at these, which keeps
    a fully explored 40x40 scene's visibility cache to tens of megabytes."""
    table = scene.cache.get("cells")
    if table is None:
        table = [(x, y) for y in range(scene.height) for x in range(scene.width)]
        scene.cache["cells"] = table
    return table


def _seen_cells(scene: Scene) -> dict[Cell, SeenCell]:
    """One shared SeenCell per cell of the scene."""
    table = scene.cache.get("seen-cells")
    if table is None:
        fx_cls = {f.id: f.cls for f in scene.fixtures}
        table = {}
        for c in _cell_table(scene):
            if c in scene.walls:
                table[c] = SeenCell(c[0], c[1], "wall")
            elif c in scene.owner:
                fid = scene.owner[c]
                table[c] = SeenCell(c[0], c[1], "fixture", fx_cls[fid], fid)
            else:
                table[c] = SeenCell(c[0], c[1], "floor")
        scene.cache["seen-cells"] = table
    return table


def visibility(scene: Scene, pose: Pose) -> dict[Cell, int]:
    """Cells visible from ``pose`` mapped to squared distance in cells (cached per scene)."""
    key = ("vis", pose.x, pose.y, pose.heading)
    hit = scene.cache.get(key)
    if hit is not None:
        return hit
    occ = scene.occluding
    x0, y0 = pose.x, pose.y
    cells = _cell_table(scene)
    w, h = scene.width, scene.height
    vis: dict[Cell, int] = {}
    for dx, dy, d2, between in _rays(pose.heading, VIEW_RANGE_CELLS):
        x, y = x0 + dx, y0 + dy
        if not (0 <= x < w and 0 <= y < h):
            continue
        if any((x0 + bx, y0 + by) in occ for bx, by in between):
            continue
        vis[cells[y * w + x]] = d2
    scene.cache[key] = vis
    return vis


def _static_view(
    scene: Scene, pose: Pose
) -> tuple[tuple[SeenCell, ...], tuple[tuple[str, Cell], ...]]:
    """The seen cells and (fixture id, nearest seen cell) for a pose; cached per scene."""
    key = ("view", pose.x, pose.y, pose.heading)
    hit = scene.cache.get(key)
    if hit is not None:
        return hit
    vis = visibility(scene, pose)
    table = _seen_cells(scene)
    cells: list[SeenCell] = []
    fixtures: dict[str, tuple[int, Cell]] = {}
    for c, d2 in vis.items():
        sc = table[c]
        cells.append(sc)
        if sc.object_id is not None and (
            sc.object_id not in fixtures or d2 < fixtures[sc.object_id][0]
        ):
            fixtures[sc.object_id] = (d2, c)
    out = (tuple(cells), tuple((fid, c) for fid, (_, c) in fixtures.items()))
    scene.cache[key] = out
    return out


def _seen(o: ObjectState, cls: str, cell: Cell) -> SeenObject:
    return SeenObject(
        o.id, cls, cell[0], cell[1], o.parent, o.is_open, o.is_on, o.is_sliced, o.is_hot,
        o.is_cold, o.is_clean,
    )  # fmt: skip


def _hidden(o: ObjectState, objs: tuple[ObjectState, ...], index: Mapping[str, int]) -> bool:
    """State.hidden without the id lookups (this runs for every object on every step)."""
    while o.parent is not None:
        o = objs[index[o.parent]]
        if not o.is_open and CLASSES[o.cls].openable:
            return True
    return False


def observe(state: State, noise: NoiseParams | None = None) -> Observation:
    """What the agent sees now. Deterministic; with ``noise``, deterministic given its seed."""
    scene = state.scene
    vis = visibility(scene, state.agent)
    cells, fixtures = _static_view(scene, state.agent)
    small_r2 = SMALL_RANGE_CELLS * SMALL_RANGE_CELLS
    objs, index = state.objects, state.index
    seen: list[SeenObject] = []
    for fid, c in fixtures:
        fo = objs[index[fid]]
        seen.append(_seen(fo, fo.cls, c))
    rng = (
        random.Random(
            f"{noise.seed}:{state.step}:{state.agent.x}:{state.agent.y}:{state.agent.heading}"
        )
        if noise is not None
        else None
    )
    for o in state.objects:
        if o.cell is None or o.parent is None:
            continue  # fixtures are reported above, held things are in hand
        d2 = vis.get(o.cell)
        if d2 is None:
            continue
        ci = CLASSES[o.cls]
        if ci.small and d2 > small_r2:
            continue
        if _hidden(o, objs, index):
            continue
        cls = o.cls
        if rng is not None and noise is not None and ci.pickupable:
            if rng.random() < noise.miss_prob:
                continue
            if rng.random() < noise.confuse_prob:
                # Detectors confuse look-alikes first (mug/cup, pen/pencil), else any class
                # of the room.
                pool = sorted(CONFUSABLE.get(o.cls, ())) or sorted(
                    ROOM_OBJECTS[scene.room_type] - {o.cls}
                )
                cls = pool[rng.randrange(len(pool))]
        seen.append(_seen(o, cls, o.cell))
    held = state.holding
    return Observation(
        state.agent, cells, tuple(seen), held, None if held is None else state.obj(held).cls
    )


def in_reach(state: State, object_id: str, pose: Pose | None = None) -> bool:
    """True when the object is visible from ``pose`` (default: the agent's) within 1.5 m."""
    pose = state.agent if pose is None else pose
    vis = visibility(state.scene, pose)
    r2 = INTERACT_RANGE_CELLS * INTERACT_RANGE_CELLS
    for c in state.cells_of(object_id):
        d2 = vis.get(c)
        if d2 is not None and d2 <= r2:
            return not state.hidden(object_id)
    return False
