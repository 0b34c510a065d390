"""What the completed sub-goals say about the world now: the reasoner's only memory.

The service is stateless, so every request carries the sub-goals done so far; reading them
in order gives what is held, what is open, what was sliced or switched on, where the agent
went last and (when the agent reports cells) which container instances it opened and found
empty. The guard reads the same progress, so both judge a plan against one account.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    searched_here: bool = False  # the container gone to was opened and closed empty
    from_cooler: set[ObjectClass] = field(default_factory=set)  # taken from a fridge

    @classmethod
    def of(cls, completed: list[SubGoal]) -> Progress:
        """The progress after ``completed``, read in the order they were done."""
        p = cls()
        chilling: ObjectClass | None = None
        # Containers open now, by cell: (class, whether anything was taken or put since).
        opening: dict[Cell, tuple[ObjectClass, bool]] = {}
        for sg in completed:
            obj = sg.object
            pos = (sg.position.x, sg.position.y) if sg.position is not None else None
            if sg.action is Action.GOTO:
                p.at = obj
                p.at_cell = pos
                p.searched_here = False
            elif sg.action is Action.PICKUP:
                p.holding = obj
                opening = {c: (k, True) for c, (k, _) in opening.items()}
                if pos is not None:
                    # Taken again (out of the microwave, the fridge, the sink): not delivered.
                    p.delivered = [(k, c) for k, c in p.delivered if not (k is obj and c == pos)]
                if obj is chilling:
                    p.cooled = True  # taken back out of the fridge: the cooling chain is done
                # Taken from the fridge in the first place: people call it cold, so a goal
                # that says cold needs no round trip recovered (a step may still ask one).
                if p.at is not None and has(p.at, Cap.COOLER):
                    p.from_cooler.add(obj)
            elif sg.action is Action.PUT:
                where = sg.receptacle or obj
                chilling = obj if has(where, Cap.COOLER) else None
                p.holding = None
                opening = {c: (k, True) for c, (k, _) in opening.items()}
                if pos is not None:
                    p.delivered.append((obj, pos))
            elif sg.action is Action.OPEN:
                p.open_now.add(obj)
                if pos is not None:
                    p.open_cells.add(pos)
                    opening[pos] = (obj, False)
                    p.closed_at.pop(pos, None)
            elif sg.action is Action.CLOSE:
                p.open_now.discard(obj)
                p.closed_once.add(obj)
                if pos is not None:
                    p.open_cells.discard(pos)
                    p.closed_at[pos] = obj
                    was = opening.pop(pos, None)
                    if was is not None and not was[1]:
                        # Opened and closed with nothing taken: whatever is wanted and
                        # unseen is not in there (it would have been seen when open).
                        p.emptied.add((obj, pos))
                        p.searched_here = p.searched_here or obj is p.at
            elif sg.action is Action.TOGGLE_OFF:
                p.on_now.discard(obj)
            elif sg.action is Action.TOGGLE_ON:
                p.on_now.add(obj)
                if has(obj, Cap.HEATER):
                    p.heated = True
                elif obj is TAP:
                    p.cleaned = True
            elif sg.action is Action.SLICE:
                p.sliced.add(obj)
        return p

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
