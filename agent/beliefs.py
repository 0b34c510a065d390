"""What the agent knows during one episode: one object with named questions and updates.

Everything here comes from two sources a robot has: its observations (the map, where it
saw which object, in or on what, the open / on / sliced state it saw) and the results of
its own actions (a container it opened is open; an object it put somewhere is in there; an
apple inside the microwave it switched on is hot). The executor asks these beliefs, never
the world.
"""

from __future__ import annotations

from collections.abc import Set
from dataclasses import dataclass

import numpy as np

from thinkbot.agent.embodiment import ActionResult, BodySpec, Cell, CellKind, Observation
from thinkbot.agent.mapper import Mapper
from thinkbot.agent.navigation import GridPose
from thinkbot.vocabulary import Cap, ObjectClass, caps

Condition = tuple[bool, bool, bool]  # (hot, cold, clean) of an object

# What a successful action tells the agent about its target's state: (state, value).
_ACTION_OUTCOMES: dict[str, tuple[str, bool]] = {
    "OpenObject": ("open", True),
    "CloseObject": ("open", False),
    "ToggleObjectOn": ("on", True),
    "ToggleObjectOff": ("on", False),
    "SliceObject": ("sliced", True),
}


def affords(cls: str | None, cap: Cap) -> bool:
    """Whether a class (a name as seen or asked for) affords ``cap``, in the vocabulary's
    terms (ALFRED's); a name outside the vocabulary affords nothing."""
    member = ObjectClass.__members__.get(cls or "")
    return member is not None and bool(caps(member) & cap)


@dataclass(frozen=True)
class Effect:
    """What running an appliance does to what is inside: a successful ``action`` on a
    thing that affords ``source`` gives ``condition`` to what is inside ``where`` (the
    thing itself, or the basin it runs water into)."""

    action: str
    source: Cap
    where: str  # "itself" or "its basin"
    condition: str  # "hot", "cold" or "clean"
    # Every put into the thing ends with this action anyway (a fridge is closed after
    # putting away): the change alone does not mean the object is to come back out.
    incidental: bool = False


# ALFRED's appliances, as the agent knows them (GridHome's dynamics apply the same rules;
# which things take the change is the simulator's business, so a thing inside counts as
# changed: it was put there to be).
EFFECTS: tuple[Effect, ...] = (
    Effect("ToggleObjectOn", Cap.HEATER, "itself", "hot"),
    Effect("CloseObject", Cap.COOLER, "itself", "cold", incidental=True),
    Effect("ToggleObjectOn", Cap.WATER, "its basin", "clean"),
)
_CONDITIONS = ("hot", "cold", "clean")  # the order of a Condition


@dataclass(frozen=True)
class Delivery:
    """An object the agent put somewhere: its condition just before, and how many walks
    the agent had begun then (a put is sealed once it walks on)."""

    condition: Condition
    walks: int


class Beliefs:
    """The agent's knowledge of one episode."""

    def __init__(self, spec: BodySpec) -> None:
        self.spec = spec
        self.map = Mapper(spec.map_width, spec.map_height)
        self.pose = GridPose(0, 0, "N")
        self.holding: str | None = None
        self.holding_cls: str | None = None
        self._classes: dict[str, str] = {}  # object id -> class as seen
        self._fixture_cells: dict[str, set[Cell]] = {}  # fixture id -> its cells seen
        self._states: dict[str, dict[str, bool]] = {}  # id -> {"open"|"on"|"sliced": value}
        self._in_view: dict[str, Cell] = {}  # id -> cell, in the latest observation
        self._parents: dict[str, str | None] = {}  # id -> what it is in or on (None: in hand)
        self._conditions: dict[str, set[str]] = {}  # id -> conditions its own actions gave it
        self._focus: dict[str, str] = {}  # class -> the instance its sub-goals act on
        # class -> the instance its own actions put through a chain (heated, cooled or
        # washed in an appliance it ran, or sliced): the one to deliver (``chained``)
        self._chained: dict[str, str] = {}
        self._deliveries: dict[str, Delivery] = {}  # in the order first put
        self._last_put: str | None = None  # the object its latest put placed
        self._refused: set[str] = set()  # receptacles a put into failed
        # id -> walks begun when its last change came from an incidental effect
        self._incidental: dict[str, int] = {}
        self._walks = 0  # GotoLocation sub-goals begun
        self._reported: set[str] = set()  # closed containers reported to the completer
        # wanted class -> containers opened without it, in opening order (dict keys: an
        # ordered set). They are closed again in that order: a set's order would follow the
        # process's string-hash seed, and so would the path (tests/test_agent_determinism.py).
        self._emptied: dict[str, dict[str, None]] = {}
        self._opened_for: dict[str, set[str]] = {}  # wanted class -> containers opened for it
        self._searched: dict[str, list[Cell]] = {}  # class -> spots searched for it
        # Classes whose search gave up, in order (dict keys: an ordered set): the
        # completer's evidence that a name for furniture means another piece.
        self._not_found: dict[str, None] = {}
        # Cells seen from within close range (small things show only there): where a look
        # for a small object has been done.
        self.close_seen = np.zeros((spec.map_height, spec.map_width), dtype=bool)

    # -- what the senses say -----------------------------------------------------------------

    def take_in(self, obs: Observation) -> None:
        """Folds one observation into the map and the object memory."""
        self.map.update(obs)
        self.pose = obs.pose
        self.holding, self.holding_cls = obs.holding, obs.holding_cls
        r2 = self.spec.close_range_cells**2
        px, py = obs.pose.x, obs.pose.y
        h, w = self.close_seen.shape
        for c in obs.cells:
            if (c.x - px) ** 2 + (c.y - py) ** 2 <= r2 and 0 <= c.x < w and 0 <= c.y < h:
                self.close_seen[c.y, c.x] = True
            if c.kind == CellKind.FIXTURE and c.object_id is not None:
                self._fixture_cells.setdefault(c.object_id, set()).add((c.x, c.y))
        self._in_view = {}
        for o in obs.objects:
            self._classes[o.id] = o.cls
            self._in_view[o.id] = (o.x, o.y)
            self._parents[o.id] = o.parent
            states = self._states.setdefault(o.id, {})
            for name, value in (("open", o.is_open), ("on", o.is_on), ("sliced", o.is_sliced)):
                if value is not None:
                    states[name] = value

    def learn_from(self, kind: str, object_id: str | None, result: ActionResult) -> None:
        """What a successful action tells: its target's new state, where what it moved
        is now, and what an appliance it ran did to what is inside (``EFFECTS``). Called
        before the observation that follows the action (hands still as they were)."""
        if not result.success or object_id is None:
            return
        outcome = _ACTION_OUTCOMES.get(kind)
        if outcome is not None:
            name, value = outcome
            self._states.setdefault(object_id, {})[name] = value
        if kind == "SliceObject":
            self._note_chained(object_id)
        if kind == "PickupObject":
            self._parents[object_id] = None
        elif kind == "PutObject" and self.holding is not None:
            self._parents[self.holding] = object_id
            self._run_sources_into(object_id)
        cls = self._classes.get(object_id)
        for effect in EFFECTS:
            if effect.action == kind and affords(cls, effect.source):
                where = object_id if effect.where == "itself" else self._parents.get(object_id)
                if where is not None:
                    self._give(effect, where)
                    self._chain_through(where)

    def _run_sources_into(self, receptacle_id: str) -> None:
        """Putting something into a basin whose water runs washes it at once."""
        for oid, parent in list(self._parents.items()):
            if parent != receptacle_id or not self.is_on(oid):
                continue
            for effect in EFFECTS:
                if effect.where == "its basin" and affords(self._classes.get(oid), effect.source):
                    self._give(effect, receptacle_id)

    def _give(self, effect: Effect, container_id: str) -> None:
        for oid in self.contents(container_id):
            self._conditions.setdefault(oid, set()).add(effect.condition)
            if effect.incidental:
                self._incidental[oid] = self._walks
            else:
                self._incidental.pop(oid, None)

    def _chain_through(self, container_id: str) -> None:
        """An appliance its own action ran changed what the agent itself put in there
        (the other eggs already in the sink changed too, but were not the plan's)."""
        for oid in self.contents(container_id):
            if oid in self._deliveries:
                self._note_chained(oid)

    def _note_chained(self, object_id: str) -> None:
        cls = self._classes.get(object_id)
        if cls is not None:
            self._chained[cls] = object_id

    def contents(self, container_id: str) -> list[str]:
        """What the agent believes is inside or on ``container_id``, nested things too."""
        out: list[str] = []
        for oid in self._parents:
            parent = self._parents.get(oid)
            seen: set[str] = set()
            while parent is not None and parent not in seen:
                if parent == container_id:
                    out.append(oid)
                    break
                seen.add(parent)
                parent = self._parents.get(parent)
        return out

    def condition(self, object_id: str) -> Condition:
        """(hot, cold, clean) as its own actions left the object (a camera sees none)."""
        given = self._conditions.get(object_id, set())
        hot, cold, clean = (c in given for c in _CONDITIONS)
        return (hot, cold, clean)

    def hidden(self, object_id: str) -> bool:
        """Whether something around the object is believed closed (it cannot be seen)."""
        return self.closed_around(object_id) is not None

    def closed_around(self, object_id: str) -> str | None:
        """The innermost thing around the object believed closed, if any."""
        parent = self._parents.get(object_id)
        seen: set[str] = set()
        while parent is not None and parent not in seen:
            if self.is_open(parent) is False:
                return parent
            seen.add(parent)
            parent = self._parents.get(parent)
        return None

    def closed_containers_at(self, cell: Cell) -> list[tuple[str, str]]:
        """(id, class) of every receptacle seen closed (or closed by its own hand) with a
        known cell at ``cell`` (a laptop closes too, but holds nothing)."""
        return [
            (oid, cls)
            for oid, cls in self._classes.items()
            if affords(cls, Cap.RECEPTACLE)
            and self.is_open(oid) is False
            and cell in self.known_cells(oid)
        ]

    def closed_containers(self) -> list[tuple[str, str]]:
        """(id, class) of every receptacle seen closed (or closed by its own hand)."""
        return [
            (oid, cls)
            for oid, cls in self._classes.items()
            if affords(cls, Cap.RECEPTACLE) and self.is_open(oid) is False
        ]

    def surface_cells(self) -> set[Cell]:
        """The known cells of every receptacle not believed closed (a counter, a
        dresser's top, an open drawer): what lies there shows to a look."""
        return {
            cell
            for oid, cells in self._fixture_cells.items()
            if affords(self._classes.get(oid), Cap.RECEPTACLE) and self.is_open(oid) is not False
            for cell in cells
        }

    def class_of(self, object_id: str) -> str | None:
        return self._classes.get(object_id)

    def instances(self, cls: str) -> list[tuple[str, int, int]]:
        """(object id, x, y) of every instance of ``cls`` seen, at its last seen cell."""
        return self.map.instances(cls)

    def seen_cell(self, object_id: str) -> Cell | None:
        """The cell the observed list gives the instance (where it was last seen)."""
        cls = self._classes.get(object_id)
        if cls is None:
            return None
        for i, x, y in self.map.instances(cls):
            if i == object_id:
                return (x, y)
        return None

    def known_cells(self, object_id: str) -> list[Cell]:
        """Cells of the instance the agent has seen (a fixture spans several)."""
        cells = set(self._fixture_cells.get(object_id, ()))
        cell = self.seen_cell(object_id)
        if cell is not None:
            cells.add(cell)
        return sorted(cells)

    def _d2_from_here(self, cell: Cell) -> int:
        return (cell[0] - self.pose.x) ** 2 + (cell[1] - self.pose.y) ** 2

    def in_reach(self, object_id: str) -> bool:
        """Whether the object is in view now, close enough to act on."""
        cell = self._in_view.get(object_id)
        return cell is not None and self._d2_from_here(cell) <= self.spec.reach_cells**2

    def in_reach_now(self) -> list[str]:
        """The objects (fixtures too) in view now and close enough to act on, nearest
        first (ties by id)."""
        near = sorted((self._d2_from_here(cell), oid) for oid, cell in self._in_view.items())
        return [oid for d2, oid in near if d2 <= self.spec.reach_cells**2]

    def _state(self, object_id: str, name: str) -> bool | None:
        return self._states.get(object_id, {}).get(name)

    def is_open(self, object_id: str) -> bool | None:
        """Open as last seen or as its own action left it; None when never told."""
        return self._state(object_id, "open")

    def is_on(self, object_id: str) -> bool | None:
        return self._state(object_id, "on")

    def is_sliced(self, object_id: str) -> bool | None:
        return self._state(object_id, "sliced")

    # -- which instance the plan is about -------------------------------------------------

    def focus(self, cls: str) -> str | None:
        """The instance of ``cls`` the current sub-goals act on."""
        return self._focus.get(cls)

    def set_focus(self, cls: str, object_id: str) -> None:
        self._focus[cls] = object_id

    def drop_focus(self, cls: str) -> None:
        self._focus.pop(cls, None)

    def chained(self, cls: str) -> str | None:
        """The instance of ``cls`` its own actions last put through a chain: heated,
        cooled or washed by an appliance it ran while the object was where it had put it,
        or sliced. Taking ``cls`` again after the chain means this one (ALFRED scores the
        placed object's own state), not whichever is nearest."""
        return self._chained.get(cls)

    def parent_of(self, object_id: str) -> str | None:
        """What the object is believed to be in or on (None: in hand or never seen)."""
        return self._parents.get(object_id)

    def water_source_at(self, receptacle_id: str) -> str | None:
        """A thing seen at ``receptacle_id`` that runs water into it (the faucet seen at
        a basin, as ``EFFECTS`` reads "its basin"), the first seen; None when none was."""
        for oid, parent in self._parents.items():  # first-seen order: deterministic
            if parent == receptacle_id and affords(self._classes.get(oid), Cap.WATER):
                return oid
        return None

    # -- deliveries -------------------------------------------------------------------------

    def begin_walk(self) -> None:
        """A GotoLocation was begun: counted when tried, since a failed walk still moved on."""
        self._walks += 1

    def record_put(self, object_id: str, condition: Condition) -> None:
        self._deliveries[object_id] = Delivery(condition, self._walks)
        self._last_put = object_id

    def last_put(self) -> str | None:
        """The object the latest successful put placed (None before any)."""
        return self._last_put

    def note_put_refused(self, receptacle_id: str) -> None:
        """A put into the receptacle failed in the world (full, or not for this object)."""
        self._refused.add(receptacle_id)

    def put_refused(self, receptacle_id: str) -> bool:
        return receptacle_id in self._refused

    def deliveries(self) -> dict[str, Delivery]:
        return dict(self._deliveries)

    def walks_since(self, delivery: Delivery) -> int:
        return self._walks - delivery.walks

    def left_after_incidental_change(self, object_id: str) -> bool:
        """Whether the agent walked on after the object's last change, when that change
        was incidental to putting it away (cooled by the fridge door it closed): it was
        stored, not chilled to be taken back out (two lettuces into the fridge)."""
        at = self._incidental.get(object_id)
        return at is not None and self._walks > at

    # -- containers ruled out ----------------------------------------------------------------

    def opened_for(self, cls: str) -> Set[str]:
        """Containers opened to find ``cls`` (a base class, not yet picked up; read-only)."""
        return self._opened_for.get(cls, set())

    def note_opened_for(self, cls: str, container_id: str) -> None:
        self._opened_for.setdefault(cls, set()).add(container_id)

    def forget_opened_for(self, cls: str) -> None:
        self._opened_for.pop(cls, None)

    def emptied_for(self, cls: str) -> Set[str]:
        """Containers opened for ``cls`` that did not hold one, in opening order (a
        read-only view)."""
        return self._emptied.get(cls, {}).keys()

    def note_emptied(self, cls: str, container_id: str) -> None:
        self._emptied.setdefault(cls, {})[container_id] = None

    def note_filled(self, cls: str, container_id: str) -> None:
        """A ``cls`` was put into the container: it no longer counts as opened in vain."""
        self._emptied.get(cls, {}).pop(container_id, None)

    def note_reported(self, container_id: str) -> None:
        """A closed container the search ended at was reported to the completer."""
        self._reported.add(container_id)

    def containers_reported(self) -> int:
        """Closed containers the search ended at and reported to the completer."""
        return len(self._reported)

    def containers_ruled_out(self) -> int:
        """Containers opened empty plus closed ones reported: a re-ask after one more of
        these is progress through the likely places, not a retry."""
        return sum(len(v) for v in self._emptied.values()) + len(self._reported)

    # -- searches ---------------------------------------------------------------------------

    def searched(self, cls: str) -> list[Cell]:
        """The spots searched so far for ``cls``, in order."""
        return list(self._searched.get(cls, ()))

    def note_searched(self, cls: str, cell: Cell) -> None:
        self._searched.setdefault(cls, []).append(cell)

    def forget_searches(self, cls: str) -> None:
        """An instance was found: a later search is for another one."""
        self._searched.pop(cls, None)

    def note_not_found(self, cls: str) -> None:
        """A search for ``cls`` gave up without finding one."""
        self._not_found[cls] = None

    def not_found(self) -> list[str]:
        """The classes searched for in vain and not seen since, in the order given up on
        (a class seen later, however it came into view, is no longer absent)."""
        return [c for c in self._not_found if not self.instances(c)]
