"""What the completed sub-goals say about the world now: the reasoner's only memory.

The service is stateless, so every request carries the sub-goals done so far; reading them
in order gives what is held, what is open, what was sliced or switched on, where the agent
went last and (when the agent reports cells) which container instances it opened and found
empty. The guard reads the same progress, so both judge a plan against one account.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

from thinkbot.client.schema import Action, ObjectClass, SubGoal
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.reasoner.appliances import TAP

Cell = tuple[int, int]


@dataclass(slots=True)
class Progress:
    """What the completed sub-goals say about the world now."""

    holding: ObjectClass | None = None
    open_now: set[ObjectClass] = field(default_factory=set)
    closed_once: set[ObjectClass] = field(default_factory=set)  # closed at least once
    sliced: set[ObjectClass] = field(default_factory=set)
    on_now: set[ObjectClass] = field(default_factory=set)  # switched on, not off since
    heated: bool = False
    cooled: bool = False
    cleaned: bool = False
    at: ObjectClass | None = None  # the last GotoLocation target
    at_cell: Cell | None = None  # its instance's cell, when reported
    open_cells: set[Cell] = field(default_factory=set)  # instances open now
    # Per instance, from the cells the agent reports on its done sub-goals (optional):
    emptied: set[tuple[ObjectClass, Cell]] = field(default_factory=set)
    closed_at: dict[Cell, ObjectClass] = field(default_factory=dict)
    delivered: list[tuple[ObjectClass, Cell]] = field(default_factory=list)
    # Per delivered instance still in place: (object, receptacle, the receptacle's cell).
    # The second of two goes where the first went ("walk back to where you put the first
    # watch", then "put it to the left of the first one": no place named in either).
    put_in: list[tuple[ObjectClass, ObjectClass, Cell | None]] = field(default_factory=list)
    searched_here: bool = False  # the container gone to was opened and closed empty
    from_cooler: set[ObjectClass] = field(default_factory=set)  # taken from a fridge
    # Every class a done sub-goal acted on or put into: "the pan with the apple in it" is
    # the Pot the apple went into, not another pan in sight.
    handled: set[ObjectClass] = field(default_factory=set)

    @classmethod
    def of(cls, completed: list[SubGoal]) -> Progress:
        """The progress after ``completed``, read in the order they were done."""
        reading = _Reading(cls())
        for sg in completed:
            pos = (sg.position.x, sg.position.y) if sg.position is not None else None
            reading.progress.handled.add(sg.object)
            if sg.receptacle is not None:
                reading.progress.handled.add(sg.receptacle)
            read = _READ_ACTION.get(sg.action)
            if read is not None:  # an action this reader does not know changes nothing
                read(reading, sg, pos)
        return reading.progress

    def is_closed(self, cls: ObjectClass) -> bool:
        """Openable and not open now (laptops start open: closed only once closed).

        Per instance for the one the agent stands at when cells are reported: another
        cabinet left open does not make this one open."""
        if not has(cls, Cap.OPENABLE):
            return False
        if has(cls, Cap.STARTS_OPEN):
            return cls in self.closed_once and cls not in self.open_now
        if cls is self.at and self.at_cell is not None:
            return self.at_cell not in self.open_cells
        return cls not in self.open_now

    def is_open(self, cls: ObjectClass) -> bool:
        """Opened and not closed since (the instance stood at, when cells are reported)."""
        if cls is self.at and self.at_cell is not None and not has(cls, Cap.STARTS_OPEN):
            return self.at_cell in self.open_cells
        return cls in self.open_now


def _near(a: Cell, b: Cell) -> bool:
    """Within 1.5 cells: an object on or in a receptacle maps beside the receptacle's cell
    (``seen.NEAR_CELLS``, not imported: seen imports this module)."""
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 <= 1.5**2


class _Reading:
    """One pass over the done sub-goals: the progress so far, and what only the pass needs."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.chilling: ObjectClass | None = None  # put in the fridge last
        # Containers open now, by cell: (class, whether anything was taken or put since).
        self.opening: dict[Cell, tuple[ObjectClass, bool]] = {}

    def went(self, sg: SubGoal, pos: Cell | None) -> None:
        p = self.progress
        p.at = sg.object
        p.at_cell = pos
        p.searched_here = False

    def took(self, sg: SubGoal, pos: Cell | None) -> None:
        p, obj = self.progress, sg.object
        p.holding = obj
        self.opening = {c: (k, True) for c, (k, _) in self.opening.items()}
        if pos is not None:
            # Taken again (out of the microwave, the fridge, the sink): not delivered.
            p.delivered = [(k, c) for k, c in p.delivered if not (k is obj and c == pos)]
            # Taken back out of where it went: the cells of an object and of the
            # receptacle it lies in differ by a cell or so.
            p.put_in = [(k, r, c) for k, r, c in p.put_in if not (k is obj and c and _near(c, pos))]
        else:
            # No cells reported: taken where I stand is taken back out of it (the sink
            # rinsed it, the fridge chilled it); taken elsewhere it is another instance.
            p.put_in = [(k, r, c) for k, r, c in p.put_in if not (k is obj and r is p.at)]
        if obj is self.chilling:
            p.cooled = True  # taken back out of the fridge: the cooling chain is done
        # Taken from the fridge in the first place: people call it cold, so a goal that
        # says cold needs no round trip recovered (a step may still ask one).
        if p.at is not None and has(p.at, Cap.COOLER):
            p.from_cooler.add(obj)

    def put(self, sg: SubGoal, pos: Cell | None) -> None:
        p, obj = self.progress, sg.object
        where = sg.receptacle or obj
        self.chilling = obj if has(where, Cap.COOLER) else None
        p.holding = None
        self.opening = {c: (k, True) for c, (k, _) in self.opening.items()}
        if pos is not None:
            p.delivered.append((obj, pos))
        if sg.receptacle is not None:
            p.put_in.append((obj, sg.receptacle, pos))

    def opened(self, sg: SubGoal, pos: Cell | None) -> None:
        p, obj = self.progress, sg.object
        p.open_now.add(obj)
        if pos is not None:
            p.open_cells.add(pos)
            self.opening[pos] = (obj, False)
            p.closed_at.pop(pos, None)

    def closed(self, sg: SubGoal, pos: Cell | None) -> None:
        p, obj = self.progress, sg.object
        p.open_now.discard(obj)
        p.closed_once.add(obj)
        if pos is None:
            return
        p.open_cells.discard(pos)
        p.closed_at[pos] = obj
        was = self.opening.pop(pos, None)
        if was is not None and not was[1]:
            # Opened and closed with nothing taken: whatever is wanted and unseen is not
            # in there (it would have been seen when open).
            p.emptied.add((obj, pos))
            p.searched_here = p.searched_here or obj is p.at

    def switched_on(self, sg: SubGoal, pos: Cell | None) -> None:
        p, obj = self.progress, sg.object
        p.on_now.add(obj)
        if has(obj, Cap.HEATER):
            p.heated = True
        elif obj is TAP:
            p.cleaned = True

    def switched_off(self, sg: SubGoal, pos: Cell | None) -> None:
        self.progress.on_now.discard(sg.object)

    def sliced(self, sg: SubGoal, pos: Cell | None) -> None:
        self.progress.sliced.add(sg.object)


_READ_ACTION: Final[dict[Action, Callable[[_Reading, SubGoal, Cell | None], None]]] = {
    Action.GOTO: _Reading.went,
    Action.PICKUP: _Reading.took,
    Action.PUT: _Reading.put,
    Action.OPEN: _Reading.opened,
    Action.CLOSE: _Reading.closed,
    Action.TOGGLE_ON: _Reading.switched_on,
    Action.TOGGLE_OFF: _Reading.switched_off,
    Action.SLICE: _Reading.sliced,
}
"""What each done action tells (every action of the wire's vocabulary has a row)."""
