"""Building scenes and initial states: from ASCII drawings (test fixtures) or by hand.

An ASCII scene is a list of equal-length rows: ``#`` wall, ``.`` floor, a letter a fixture class
(``DEFAULT_LEGEND``). Each connected group of the same letter is one fixture, so two cabinets side
by side need different letters or a gap; ids are numbered in reading order (``Cabinet|1``...).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from thinkbot.sim.capabilities import ATTACHED_ON, CLASSES
from thinkbot.sim.world import Cell, Fixture, ObjectState, Pose, Scene, State

DEFAULT_LEGEND: dict[str, str] = {
    "C": "CounterTop",
    "F": "Fridge",
    "M": "Microwave",
    "K": "Cabinet",
    "k": "Cabinet",
    "D": "Drawer",
    "d": "Drawer",
    "S": "SinkBasin",
    "B": "StoveBurner",
    "T": "DiningTable",
    "E": "CoffeeMachine",
    "G": "GarbageCan",
    "H": "Shelf",
    "O": "Sofa",
    "A": "ArmChair",
    "c": "CoffeeTable",
    "s": "SideTable",
    "R": "Dresser",
    "W": "Desk",
    "Z": "Bed",
    "X": "Safe",
    "t": "Toilet",
    "U": "BathtubBasin",
    "h": "TowelHolder",
    "L": "FloorLamp",
    "V": "TVStand",
}


def from_ascii(
    rows: Sequence[str],
    *,
    room_type: str = "kitchen",
    scene_id: str = "ascii",
    legend: Mapping[str, str] | None = None,
) -> Scene:
    """A scene from a drawing; raises ValueError on ragged rows or unknown characters."""
    legend = DEFAULT_LEGEND if legend is None else legend
    if not rows or any(len(r) != len(rows[0]) for r in rows):
        raise ValueError("ASCII scene rows must be non-empty and of equal length")
    walls: set[Cell] = set()
    letters: dict[Cell, str] = {}
    for y, row in enumerate(rows):
        for x, ch in enumerate(row):
            if ch == "#":
                walls.add((x, y))
            elif ch == ".":
                continue
            elif ch in legend:
                letters[(x, y)] = ch
            else:
                raise ValueError(f"unknown character {ch!r} at ({x}, {y})")
    fixtures: list[Fixture] = []
    counts: dict[str, int] = {}
    done: set[Cell] = set()
    for y in range(len(rows)):
        for x in range(len(rows[0])):
            if (x, y) not in letters or (x, y) in done:
                continue
            ch = letters[(x, y)]
            group, stack = [], [(x, y)]
            done.add((x, y))
            while stack:
                c = stack.pop()
                group.append(c)
                for n in ((c[0] + 1, c[1]), (c[0] - 1, c[1]), (c[0], c[1] + 1), (c[0], c[1] - 1)):
                    if letters.get(n) == ch and n not in done:
                        done.add(n)
                        stack.append(n)
            cls = legend[ch]
            counts[cls] = counts.get(cls, 0) + 1
            fixtures.append(
                Fixture(
                    f"{cls}|{counts[cls]}", cls, tuple(sorted(group, key=lambda c: (c[1], c[0])))
                )
            )
    return Scene(scene_id, room_type, len(rows[0]), len(rows), frozenset(walls), tuple(fixtures))


@dataclass(frozen=True)
class Placement:
    """An object to place: ``cls`` in or on receptacle ``parent`` (a fixture or object id)."""

    cls: str
    parent: str
    id: str | None = None  # default: "<cls>|<n>"
    cell: Cell | None = None  # which of the parent's cells; default: spread deterministically


def build_state(
    scene: Scene,
    agent: Pose,
    placements: Sequence[Placement] = (),
    *,
    open_ids: Sequence[str] = (),
    on_ids: Sequence[str] = (),
    faucets: bool = True,
) -> State:
    """The initial state: every fixture as an object, then the placements in order.

    A parent must be placed before its children (a mug before the pen in it). With ``faucets``,
    every SinkBasin gets a Faucet, as AI2-THOR sinks have. Raises ValueError when a placement is
    not accepted by its receptacle or the agent does not stand on free floor.
    """
    if agent.cell not in scene.free:
        raise ValueError(f"agent cell {agent.cell} is not free floor")
    objs: list[ObjectState] = [ObjectState(f.id, f.cls, None, f.cells[0]) for f in scene.fixtures]
    by_id = {o.id: o for o in objs}
    counts: dict[str, int] = {}
    for o in objs:
        n = int(o.id.split("|")[-1]) if o.id.split("|")[-1].isdigit() else 0
        counts[o.cls] = max(counts.get(o.cls, 0), n)

    def add(cls: str, parent: str, oid: str | None, at: Cell | None = None) -> None:
        if cls not in CLASSES:
            raise ValueError(f"unknown class {cls!r}")
        if parent not in by_id:
            raise ValueError(f"{cls}: unknown parent {parent!r} (place parents first)")
        p = by_id[parent]
        pi = CLASSES[p.cls]
        attached = cls in ATTACHED_ON and p.cls in ATTACHED_ON[cls]
        if not attached and cls not in pi.accepts:
            raise ValueError(f"{p.id} ({p.cls}) does not accept a {cls}")
        if oid is None:
            counts[cls] = counts.get(cls, 0) + 1
            oid = f"{cls}|{counts[cls]}"
        if oid in by_id:
            raise ValueError(f"duplicate object id {oid}")
        cells = scene.fixture_by_id[p.id].cells if p.id in scene.fixture_by_id else (p.cell,)
        # Several things on one counter spread over its cells, deterministically by count.
        n_here = sum(1 for o in objs if o.parent == p.id)
        cell = cells[(n_here * 7) % len(cells)] if cells and cells[0] is not None else None
        if at is not None:
            if at not in cells:
                raise ValueError(f"{cls}: cell {at} is not a cell of {p.id}")
            cell = at
        o = ObjectState(oid, cls, p.id, cell)
        objs.append(o)
        by_id[oid] = o

    if faucets:
        for f in scene.fixtures:
            if f.cls == "SinkBasin":
                add("Faucet", f.id, None)
    for pl in placements:
        add(pl.cls, pl.parent, pl.id, pl.cell)
    opened, switched = set(open_ids), set(on_ids)
    for oid in opened | switched:
        if oid not in by_id:
            raise ValueError(f"unknown object id {oid!r} in open_ids/on_ids")
    final = [
        ObjectState(o.id, o.cls, o.parent, o.cell, is_open=o.id in opened, is_on=o.id in switched)
        for o in objs
    ]
    return State(scene, agent, tuple(final))
