"""The observed objects the reasoner fits a step's words to.

The request lists what the agent has seen, class and cell. ``SeenObjects`` indexes them by
class and answers the reasoner's questions about them: which of a name's candidate classes
is here, where the nearest instance is, what an object lies on, which closed container an
object was last seen inside. (It is not the simulator's scene: only what was observed.)
"""

from __future__ import annotations

from typing import Final

from thinkbot.client.schema import ObjectClass, ObservedObject, Point
from thinkbot.models.completer.knowledge_base import (
    APPLIANCES,
    LAST_RESORT,
    STAND_INS,
    Cap,
    has,
)
from thinkbot.models.completer.reasoner.progress import Cell, Progress

NEAR_CELLS: Final = 1.5  # an object this close to a receptacle's cell is on or in it

_CONTENTS_AROUND: Final = frozenset({ObjectClass.Fridge})
"""Containers whose contents are seen on the cells around their own, not only on it (a
fridge is deep and tall: what stands on its shelves maps beside its cell)."""


def cell_distance(a: Cell, b: Cell) -> float:
    return float(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5)


class SeenObjects:
    """The observed objects, indexed by class.

    With a ``progress`` that carries cells, objects already delivered are left out (they
    are not the ones to fetch), and containers opened and found empty are remembered so
    that the next instance, or the next likely class, is proposed instead.
    """

    def __init__(
        self,
        observed: list[ObservedObject],
        progress: Progress | None = None,
        not_found: list[ObjectClass] | None = None,
    ) -> None:
        self.cells: dict[ObjectClass, list[Cell]] = {}
        gone = set(progress.delivered) if progress is not None else set()
        for o in observed:
            if (o.object, (o.x, o.y)) in gone:
                continue
            self.cells.setdefault(o.object, []).append((o.x, o.y))
        self.emptied = set(progress.emptied) if progress is not None else set()
        self.closed_at = dict(progress.closed_at) if progress is not None else {}
        # Classes the agent searched for in vain (the request's ``not_found``).
        self.not_found = frozenset(not_found or ())

    def unsearched(self, cls: ObjectClass) -> list[Cell]:
        """Observed cells of ``cls`` not opened and found empty."""
        return [c for c in self.cells.get(cls, []) if (cls, c) not in self.emptied]

    def enclosing(self, cls: ObjectClass) -> tuple[ObjectClass, Cell] | None:
        """The closed container every observed ``cls`` was last seen inside, if any: seen
        while it was open, the object is out of reach once it is closed again."""
        cells = self.cells.get(cls, [])
        if not cells or not self.closed_at:
            return None
        found: tuple[ObjectClass, Cell] | None = None
        for c in cells:
            inside = [
                (box, pos)
                for pos, box in self.closed_at.items()
                if box is not cls
                and cell_distance(c, pos) <= (NEAR_CELLS if box in _CONTENTS_AROUND else 0.0)
            ]
            if not inside:
                return None  # one instance lies in the open
            found = found or inside[0]
        return found

    def seen(self, cls: ObjectClass) -> bool:
        return cls in self.cells

    def searched_in_vain(self, cls: ObjectClass) -> bool:
        """Whether the agent searched for ``cls`` and found none (and none is observed)."""
        return cls in self.not_found and cls not in self.cells

    def with_cap(self, cap: Cap) -> ObjectClass:
        """The appliance with ``cap`` in this room: an observed one, else the usual one."""
        usual = [c for c in APPLIANCES if has(c, cap)]
        seen = [c for c in usual if self.seen(c)]
        return (seen or usual)[0]

    def resolve(
        self, candidates: tuple[ObjectClass, ...], anchor: ObjectClass | None = None
    ) -> ObjectClass:
        """The observed candidate (nearest to ``anchor`` when several are), else the first."""
        seen = [c for c in candidates if c in self.cells]
        if not seen:
            stand = [
                s
                for c in candidates
                for s in STAND_INS.get(c, ())
                if anchor is not None and (self.near(anchor, s) or self.near(s, anchor))
            ]
            return stand[0] if stand else candidates[0]
        if all(c in LAST_RESORT for c in seen):
            # "The table" with only the counter in sight: the counter is a table only in
            # a room without one, so a table not searched for yet is looked for first.
            unsearched = [c for c in candidates if c not in LAST_RESORT and c not in self.not_found]
            if unsearched:
                return unsearched[0]
        seen = [c for c in seen if c not in LAST_RESORT] or seen
        if anchor is None or anchor not in self.cells or len(seen) == 1:
            return seen[0]
        anchors = self.cells[anchor]
        return min(
            seen,
            key=lambda c: (
                min(cell_distance(a, b) for a in anchors for b in self.cells[c]),
                candidates.index(c),
            ),
        )

    def position(self, cls: ObjectClass, near: ObjectClass | None = None) -> Point | None:
        """Where ``cls`` is: the instance nearest to ``near``'s instances when given."""
        cells = self.cells.get(cls)
        if not cells:
            return None
        cells = self.unsearched(cls) or cells
        if near is not None and near in self.cells and near is not cls:
            anchors = self.cells[near]
            cells = sorted(cells, key=lambda c: min(cell_distance(c, a) for a in anchors))
        return Point(x=cells[0][0], y=cells[0][1])

    def cell(self, cls: ObjectClass) -> Cell | None:
        """Where an observed ``cls`` is, as a cell (what is put in it is taken back there)."""
        pos = self.position(cls)
        return (pos.x, pos.y) if pos is not None else None

    def located(self, cls: ObjectClass) -> str:
        """``cls`` and its cell in the words of the thought chain."""
        pos = self.position(cls)
        return f"{cls.value} at ({pos.x}, {pos.y})" if pos else f"{cls.value} (not observed)"

    def near(self, cls: ObjectClass, anchor: ObjectClass, within: float = NEAR_CELLS) -> bool:
        """Whether an observed ``cls`` lies on or beside an observed ``anchor`` (any of their
        cells at most ``within`` cells apart)."""
        a_cells = self.cells.get(anchor, [])
        return any(cell_distance(c, a) <= within for c in self.cells.get(cls, []) for a in a_cells)

    def nearest_receptacle(self, cls: ObjectClass, *, surface: bool = False) -> ObjectClass | None:
        """The observed open receptacle closest to an observed ``cls`` (what it lies on).
        With ``surface``, only one without a door or drawer: a cabinet or drawer below
        the counter maps nearer than the counter a ladle lies on (ALFRED train, walks to
        an object in sight whose named place is missing: the nearest receptacle sent 29
        to a cabinet or drawer where the gold walk went to the counter; the surface first
        broke none)."""
        best: tuple[float, ObjectClass] | None = None
        for c in self.cells.get(cls, []):
            for rcls, rcells in self.cells.items():
                if rcls is cls or not has(rcls, Cap.RECEPTACLE) or has(rcls, Cap.PICKUP):
                    continue
                if surface and has(rcls, Cap.OPENABLE):
                    continue
                d = min(cell_distance(c, r) for r in rcells)
                if best is None or d < best[0]:
                    best = (d, rcls)
        return best[1] if best is not None and best[0] <= 2 * NEAR_CELLS else None
