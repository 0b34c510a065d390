"""What the agent knows during one episode: one object with named questions and updates.

Everything here comes from two sources a robot has: its observations (the map, where it
saw which object, the open / on / sliced state it saw) and the results of its own actions
(a container it opened is open; an object it put somewhere is delivered there). The
executor asks these beliefs, never the world.
"""

from __future__ import annotations

from collections.abc import Set
from dataclasses import dataclass

from thinkbot.agent.embodiment import ActionResult, BodySpec, Cell, CellKind, Observation
from thinkbot.agent.mapper import Mapper
from thinkbot.agent.navigation import GridPose

Condition = tuple[bool, bool, bool]  # (hot, cold, clean) of an object

# What a successful action tells the agent about its target's state: (state, value).
_ACTION_OUTCOMES: dict[str, tuple[str, bool]] = {
    "OpenObject": ("open", True),
    "CloseObject": ("open", False),
    "ToggleObjectOn": ("on", True),
    "ToggleObjectOff": ("on", False),
    "SliceObject": ("sliced", True),
}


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
        self._focus: dict[str, str] = {}  # class -> the instance its sub-goals act on
        self._deliveries: dict[str, Delivery] = {}
        self._walks = 0  # GotoLocation sub-goals begun
        self._reported: set[str] = set()  # closed containers reported to the completer
        # wanted class -> containers opened without it, in opening order (dict keys: an
        # ordered set). They are closed again in that order: a set's order would follow the
        # process's string-hash seed, and so would the path (tests/test_agent_determinism.py).
        self._emptied: dict[str, dict[str, None]] = {}
        self._opened_for: dict[str, set[str]] = {}  # wanted class -> containers opened for it
        self._searched: dict[str, list[Cell]] = {}  # class -> spots searched for it

    # -- what the senses say -----------------------------------------------------------------

    def take_in(self, obs: Observation) -> None:
        """Folds one observation into the map and the object memory."""
        self.map.update(obs)
        self.pose = obs.pose
        self.holding, self.holding_cls = obs.holding, obs.holding_cls
        for c in obs.cells:
            if c.kind == CellKind.FIXTURE and c.object_id is not None:
                self._fixture_cells.setdefault(c.object_id, set()).add((c.x, c.y))
        self._in_view = {}
        for o in obs.objects:
            self._classes[o.id] = o.cls
            self._in_view[o.id] = (o.x, o.y)
            states = self._states.setdefault(o.id, {})
            for name, value in (("open", o.is_open), ("on", o.is_on), ("sliced", o.is_sliced)):
                if value is not None:
                    states[name] = value

    def learn_from(self, kind: str, object_id: str | None, result: ActionResult) -> None:
        """What a successful action tells about its target, before the next look."""
        outcome = _ACTION_OUTCOMES.get(kind)
        if result.success and outcome is not None and object_id is not None:
            name, value = outcome
            self._states.setdefault(object_id, {})[name] = value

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

    def in_reach(self, object_id: str) -> bool:
        """Whether the object is in view now, close enough to act on."""
        cell = self._in_view.get(object_id)
        if cell is None:
            return False
        d2 = (cell[0] - self.pose.x) ** 2 + (cell[1] - self.pose.y) ** 2
        return d2 <= self.spec.reach_cells**2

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

    # -- deliveries -------------------------------------------------------------------------

    def begin_walk(self) -> None:
        """A GotoLocation was begun: counted when tried, since a failed walk still moved on."""
        self._walks += 1

    def record_put(self, object_id: str, condition: Condition) -> None:
        self._deliveries[object_id] = Delivery(condition, self._walks)

    def deliveries(self) -> dict[str, Delivery]:
        return dict(self._deliveries)

    def walks_since(self, delivery: Delivery) -> int:
        return self._walks - delivery.walks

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
