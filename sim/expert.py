"""A full-knowledge expert: ALFRED's high-level plan, the primitive sub-goals, the low actions.

The plan follows ALFRED's expert: every Open and Close is explicit (open the container, take or
put, close it again); heat = microwave (open, put, close, on, off, open, take, close); cool =
fridge (open, put, close, open, take, close); clean = sink basin + faucet (put, on, off, take);
slice = take a knife, slice, put the knife down, take the slice; look_at_obj_in_light = take the
object, switch the lamp on. Navigation is a breadth-first search over poses to the nearest pose
from which the target is in reach. Every action is executed through ``dynamics.step`` while
planning, so a returned plan is known to work; ``len(low_actions)`` is the expert path length.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.dynamics import LowAction, step
from thinkbot.sim.perception import INTERACT_RANGE_CELLS, _rays
from thinkbot.sim.tasks import TaskSpec, goal_satisfied
from thinkbot.sim.world import HEADING_DELTA, HEADINGS, Cell, Pose, Scene, State


class ExpertError(RuntimeError):
    """The expert could not complete the task (the generator then rejects the episode)."""


@dataclass(frozen=True)
class HighAction:
    """One entry of ALFRED's ``high_pddl``: action on a target (and receptacle, for PutObject)."""

    action: str  # GotoLocation, PickupObject, PutObject, CoolObject, HeatObject, ...
    target_cls: str
    target_id: str | None
    receptacle_cls: str | None = None
    receptacle_id: str | None = None


@dataclass(frozen=True)
class ExpertSubgoal:
    """A primitive sub-goal (thinkbot.client.schema.Action vocabulary), including Open/Close.

    For PutObject, ``object_cls`` is what is put and ``receptacle_cls`` where it goes.
    """

    action: str
    object_cls: str
    object_id: str
    receptacle_cls: str | None = None
    receptacle_id: str | None = None
    high_idx: int = 0


@dataclass
class ExpertPlan:
    high_pddl: list[HighAction] = field(default_factory=list)
    subgoals: list[ExpertSubgoal] = field(default_factory=list)
    low_actions: list[LowAction] = field(default_factory=list)
    high_idx: list[int] = field(default_factory=list)  # per low action
    states: list[State] = field(default_factory=list, repr=False)  # state before each high action

    def __len__(self) -> int:
        return len(self.low_actions)


def reach_poses(scene: Scene, cells: Iterable[Cell]) -> frozenset[tuple[int, int, str]]:
    """Poses on free floor from which one of ``cells`` is in reach (cached per scene and cell)."""
    out: set[tuple[int, int, str]] = set()
    occ = scene.occluding
    for cell in cells:
        key = ("reach", cell)
        hit = scene.cache.get(key)
        if hit is None:
            poses = set()
            for h in HEADINGS:
                for dx, dy, _d2, between in _rays(h, INTERACT_RANGE_CELLS):
                    ax, ay = cell[0] - dx, cell[1] - dy
                    if (ax, ay) not in scene.free:
                        continue
                    if any((ax + bx, ay + by) in occ for bx, by in between):
                        continue
                    poses.add((ax, ay, h))
            hit = frozenset(poses)
            scene.cache[key] = hit
        out |= hit
    return frozenset(out)


PoseKey = tuple[int, int, str]  # (x, y, heading): a pose as the walker's search knows it


def walk_to(scene: Scene, start: Pose, is_goal: Callable[[PoseKey], bool]) -> list[str] | None:
    """Shortest MoveAhead/RotateLeft/RotateRight sequence from ``start`` to a pose for which
    ``is_goal`` holds, by breadth-first search over free (cell, heading) poses; None if none.

    GridHome's one walker: the expert asks it for a set of poses, ALFRED's importer for poses
    that pass GridHome's ``in_reach``. Poses are tested in the order the search finds them, so
    the first to pass is the one a shortest path reaches first."""
    s0 = (start.x, start.y, start.heading)
    if is_goal(s0):
        return []
    prev: dict[PoseKey, tuple[PoseKey, str]] = {}
    seen = {s0}
    queue = deque([s0])
    free = scene.free
    while queue:
        cur = queue.popleft()
        x, y, h = cur
        hi = HEADINGS.index(h)
        dx, dy = HEADING_DELTA[h]
        for kind, nxt in (
            ("MoveAhead", (x + dx, y + dy, h)),
            ("RotateLeft", (x, y, HEADINGS[(hi - 1) % 4])),
            ("RotateRight", (x, y, HEADINGS[(hi + 1) % 4])),
        ):
            if nxt in seen or (nxt[0], nxt[1]) not in free:
                continue
            seen.add(nxt)
            prev[nxt] = (cur, kind)
            if is_goal(nxt):
                path = []
                node = nxt
                while node != s0:
                    node, k = prev[node]
                    path.append(k)
                return path[::-1]
            queue.append(nxt)
    return None


def navigate(scene: Scene, start: Pose, goals: frozenset[PoseKey]) -> list[str] | None:
    """Shortest MoveAhead/RotateLeft/RotateRight sequence from ``start`` to any goal pose."""
    return walk_to(scene, start, goals.__contains__)


class _Builder:
    def __init__(self, state: State) -> None:
        self.state = state
        self.plan = ExpertPlan()

    @property
    def hi(self) -> int:
        return len(self.plan.high_pddl) - 1

    def high(self, action: HighAction) -> None:
        self.plan.high_pddl.append(action)
        self.plan.states.append(self.state)

    def act(self, kind: str, object_id: str | None = None) -> None:
        a = LowAction(kind, object_id)
        self.state, res = step(self.state, a)
        if not res.success:
            raise ExpertError(f"{kind} {object_id or ''} failed: {res.message}")
        self.plan.low_actions.append(a)
        self.plan.high_idx.append(self.hi)

    def sub(self, kind: str, object_id: str, receptacle_id: str | None = None) -> None:
        """Executes an interaction and records it as a primitive sub-goal."""
        held = self.state.holding
        self.act(kind, object_id)
        obj_cls = self.state.obj(object_id).cls
        if kind == "PutObject":
            if held is None:
                raise ExpertError("PutObject with empty hands")
            self.plan.subgoals.append(
                ExpertSubgoal(kind, self.state.obj(held).cls, held, obj_cls, object_id, self.hi)
            )
        else:
            self.plan.subgoals.append(ExpertSubgoal(kind, obj_cls, object_id, None, None, self.hi))

    def path_to(self, object_id: str, reach_also: str | None = None) -> list[str] | None:
        """Shortest walk to a pose reaching ``object_id`` (and ``reach_also``, when a pose
        reaches both; else ``object_id`` alone)."""
        s = self.state
        cells = s.cells_of(object_id) or s.cells_of(self.anchor(object_id))
        goals = reach_poses(s.scene, cells)
        if reach_also is not None:
            both = goals & reach_poses(s.scene, s.cells_of(reach_also))
            path = navigate(s.scene, s.agent, both) if both else None
            if path is not None:
                return path
        return navigate(s.scene, s.agent, goals)

    def anchor(self, object_id: str) -> str:
        """The outermost receptacle (a fixture) an object sits in."""
        o = self.state.obj(object_id)
        while o.parent is not None:
            o = self.state.obj(o.parent)
        return o.id

    def goto(
        self, object_id: str, location_id: str | None = None, reach_also: str | None = None
    ) -> None:
        """GotoLocation: ALFRED names the receptacle where the target is (or the target itself).
        ``reach_also``: a second object to have in reach from the same pose, if possible."""
        loc = location_id or object_id
        path = self.path_to(object_id, reach_also)
        if path is None:
            raise ExpertError(f"no path to {object_id}")
        loc_cls = self.state.obj(loc).cls
        self.high(HighAction("GotoLocation", loc_cls, loc))
        self.plan.subgoals.append(ExpertSubgoal("GotoLocation", loc_cls, loc, None, None, self.hi))
        for k in path:
            self.act(k)

    def closed_around(self, object_id: str) -> list[str]:
        """Closed openable containers around an object, outermost first."""
        out = []
        o = self.state.obj(object_id)
        while o.parent is not None:
            p = self.state.obj(o.parent)
            if CLASSES[p.cls].openable and not p.is_open:
                out.append(p.id)
            o = p
        return out[::-1]

    def location_of(self, object_id: str) -> str:
        """ALFRED's GotoLocation target for an object: its receptacle (a fixture), if any."""
        return self.anchor(object_id)

    def pickup(self, object_id: str, close_after: tuple[str, ...] = ()) -> None:
        obj = self.state.obj(object_id)
        parent = obj.parent
        self.high(
            HighAction(
                "PickupObject",
                obj.cls,
                object_id,
                None if parent is None else self.state.obj(parent).cls,
                parent,
            )
        )
        opened = self.closed_around(object_id)
        for c in opened:
            self.sub("OpenObject", c)
        self.sub("PickupObject", object_id)
        for c in reversed([*close_after, *opened]):
            self.sub("CloseObject", c)

    def put(self, receptacle_id: str, keep_open: bool = False) -> list[str]:
        """PutObject with the Opens it needs; returns containers left open with ``keep_open``."""
        held = self.state.holding
        if held is None:
            raise ExpertError("put with empty hands")
        rec = self.state.obj(receptacle_id)
        self.high(HighAction("PutObject", self.state.obj(held).cls, held, rec.cls, receptacle_id))
        opened = self.closed_around(receptacle_id)
        if CLASSES[rec.cls].openable and not rec.is_open:
            opened.append(receptacle_id)
        for c in opened:
            self.sub("OpenObject", c)
        self.sub("PutObject", receptacle_id)
        if keep_open:
            # Only the containers around it stay open: a box being filled is closed at once,
            # since it cannot be closed once it is in hand.
            if opened and opened[-1] == receptacle_id:
                self.sub("CloseObject", receptacle_id)
                opened = opened[:-1]
            return opened
        for c in reversed(opened):
            self.sub("CloseObject", c)
        return []

    def nearest(self, candidates: Iterable[str]) -> str:
        best: tuple[int, str] | None = None
        for cid in sorted(candidates):
            path = self.path_to(cid)
            if path is not None and (best is None or len(path) < best[0]):
                best = (len(path), cid)
        if best is None:
            raise ExpertError("no reachable candidate")
        return best[1]

    def of_class(self, cls: str, accepting: str | None = None) -> list[str]:
        return [
            o.id
            for o in self.state.objects
            if o.cls == cls
            and o.id != self.state.holding
            and (accepting is None or accepting in CLASSES[o.cls].accepts)
        ]


def _get(b: _Builder, object_id: str) -> None:
    """Go to an object's location and pick it up."""
    b.goto(object_id, b.location_of(object_id))
    b.pickup(object_id)


def _slice_first(b: _Builder, object_id: str) -> None:
    """Take a knife, slice the object, put the knife down where it is handy."""
    knives = [o.id for o in b.state.objects if CLASSES[o.cls].slicer and o.cell is not None]
    knife = b.nearest(knives)
    _get(b, knife)
    loc = b.location_of(object_id)
    b.goto(object_id, loc)
    b.high(HighAction("SliceObject", b.state.obj(object_id).cls, object_id))
    opened = b.closed_around(object_id)
    for c in opened:
        b.sub("OpenObject", c)
    b.sub("SliceObject", object_id)
    for c in reversed(opened):
        b.sub("CloseObject", c)
    knife_cls = b.state.obj(knife).cls
    drops = [
        o.id
        for o in b.state.objects
        if CLASSES[o.cls].fixture
        and knife_cls in CLASSES[o.cls].accepts
        and not CLASSES[o.cls].openable
    ]
    anchor = b.anchor(object_id)
    drop = anchor if anchor in drops else b.nearest(drops)
    b.goto(drop)
    b.put(drop)


def _transform(b: _Builder, kind: str) -> None:
    """Heat, cool or clean the held object at the nearest suitable appliance."""
    held = b.state.holding
    if held is None:
        raise ExpertError(f"{kind} with empty hands")
    held_cls = b.state.obj(held).cls
    if kind == "CleanObject":
        basins = [
            o.parent
            for o in b.state.objects
            if CLASSES[o.cls].water_source
            and o.parent is not None
            and held_cls in CLASSES[b.state.obj(o.parent).cls].accepts
        ]
        basin = b.nearest(basins)
        faucet = next(
            o.id for o in b.state.objects if o.parent == basin and CLASSES[o.cls].water_source
        )
        # Stand where both the basin and its faucet are in reach: the faucet's cell is one of
        # the basin's, but the nearest pose reaching the basin may not see that cell.
        b.goto(basin, reach_also=faucet)
        b.high(HighAction("CleanObject", held_cls, held, b.state.obj(basin).cls, basin))
        b.sub("PutObject", basin)
        b.sub("ToggleObjectOn", faucet)
        b.sub("ToggleObjectOff", faucet)
        b.sub("PickupObject", held)
        return
    flag = "heat_source" if kind == "HeatObject" else "cold_source"
    units = [
        o.id
        for o in b.state.objects
        if getattr(CLASSES[o.cls], flag) and held_cls in CLASSES[o.cls].accepts
    ]
    unit = b.nearest(units)
    b.goto(unit)
    b.high(HighAction(kind, held_cls, held, b.state.obj(unit).cls, unit))
    if not b.state.obj(unit).is_open:
        b.sub("OpenObject", unit)
    b.sub("PutObject", unit)
    b.sub("CloseObject", unit)
    if kind == "HeatObject":
        b.sub("ToggleObjectOn", unit)
        b.sub("ToggleObjectOff", unit)
    b.sub("OpenObject", unit)
    b.sub("PickupObject", held)
    b.sub("CloseObject", unit)


def _place(b: _Builder, parent_cls: str) -> None:
    held = b.state.holding
    if held is None:
        raise ExpertError("place with empty hands")
    parent = b.nearest(b.of_class(parent_cls, accepting=b.state.obj(held).cls))
    b.goto(parent)
    b.put(parent)


def _pick_target(b: _Builder, task: TaskSpec, exclude: frozenset[str] = frozenset()) -> str:
    """The nearest instance of the target class, preferring one not yet on the goal receptacle.

    One already there is still the right one when nothing else is left: it must be heated,
    cooled, cleaned or sliced and put back, or carried in its movable receptacle (ALFRED's
    "cool the bread and put it on the counter" with the bread lying on the counter)."""
    cands = [
        o
        for o in b.state.objects
        if o.cls == task.object_target and o.id not in exclude and o.cell is not None
    ]
    away = [
        o.id
        for o in cands
        if not (o.parent is not None and b.state.obj(o.parent).cls == task.parent_target)
    ]
    if not cands:
        raise ExpertError(f"no {task.object_target} to use")
    return b.nearest(away or [o.id for o in cands])


def expert_plan(state: State, task: TaskSpec) -> ExpertPlan:
    """The gold plan for ``task`` from ``state``; raises ExpertError if it cannot be done."""
    b = _Builder(state)
    tt = task.task_type
    target = _pick_target(b, task)
    if task.object_sliced:
        _slice_first(b, target)
    if tt == "pick_two_obj_and_place":
        _get(b, target)
        _place(b, task.parent_target)
        first_parent = b.state.obj(target).parent
        second = _pick_target(b, task, exclude=frozenset({target}))
        _get(b, second)
        if first_parent is None:
            raise ExpertError("first object was not placed")
        b.goto(first_parent)
        b.put(first_parent)
    elif tt == "look_at_obj_in_light":
        _get(b, target)
        lamps = [o.id for o in b.state.objects if o.cls == task.toggle_target]
        lamp = b.nearest(lamps)
        b.goto(lamp)
        b.high(HighAction("ToggleObject", task.toggle_target, lamp))
        b.sub("ToggleObjectOn", lamp)
    elif tt == "pick_and_place_with_movable_recep":
        _get(b, target)
        mreceps = [
            o.id
            for o in b.state.objects
            if o.cls == task.mrecep_target and o.cell is not None and o.id != target
        ]
        mrecep = b.nearest(mreceps)
        b.goto(mrecep, b.location_of(mrecep))
        # The container around the movable receptacle stays open until it is taken out.
        left_open = b.put(mrecep, keep_open=True)
        b.pickup(mrecep, close_after=tuple(left_open))
        _place(b, task.parent_target)
    else:
        _get(b, target)
        if tt != "pick_and_place_simple":
            _transform(
                b,
                {
                    "pick_clean_then_place_in_recep": "CleanObject",
                    "pick_heat_then_place_in_recep": "HeatObject",
                    "pick_cool_then_place_in_recep": "CoolObject",
                }[tt],
            )
        _place(b, task.parent_target)
    b.high(HighAction("NoOp", "", None))
    if not goal_satisfied(b.state, task):
        raise ExpertError(f"plan for {task.name} ends without satisfying the goal")
    b.plan.states.append(b.state)
    return b.plan
