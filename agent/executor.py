"""The ThinkBot episode loop: sub-goals from /complete, object positions from /localize.

For each human step the executor asks the completer for the step's sub-goals (task,
steps, current step, completed sub-goals, observed objects, room). Each sub-goal needs
an instance of its object in reach: a seen instance is walked to directly; an unseen
one is searched for where the row's location source points (for the localizer rows,
the cell to stand at with the most heatmap mass around it per step of walking, over the
whole map; the nearest frontier; or the simulator's truth for the oracle row), looking
around there and asking again, with the grown map, for the next search. In reach, the executor
acts with a GridHome ``LowAction``. A failed action or an object that cannot be found
sends it back to the completer with the true progress and the new observations (closed
loop), a bounded number of times per step; a re-ask that ruled out one more container
(opened empty, or newly found closed) does not count against that bound.

A search that ends at a closed container (the localizer, or the oracle, put the object
in the fridge) does not open it: opening is a sub-goal nobody stated, so recovering it
is the completer's job. The executor stands at the container, reports it as a done
GotoLocation at its cell, and asks again; the completer, which tracks open and closed
per reported cell, then plans the open. The no-completer row never opens it. The one
exception is a box's lid, lifted when putting into the box (ALFRED leaves boxes open,
so no completer plans that open).

The agent knows only what it observed (the mapper), plus its own sensor geometry: it
uses the simulator's visibility test to pick standing poses from which a known object
is in reach, as a robot knows its camera's field of view.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Protocol

import numpy as np

from thinkbot.agent.ablations import Ablation, LocationSource
from thinkbot.agent.mapper import Mapper
from thinkbot.agent.navigation import (
    DELTAS,
    GridPose,
    frontier_cells,
    likeliest_per_step,
    path_distances,
    plan_path,
)
from thinkbot.agent.trace import NO_OBSERVER, EpisodeObserver
from thinkbot.client.maps import decode_heatmap
from thinkbot.client.schema import (
    Action,
    AgentPose,
    CompleteOptions,
    CompleteRequest,
    CompleteResponse,
    Heading,
    LocalizeOptions,
    LocalizeRequest,
    LocalizeResponse,
    ObjectClass,
    Point,
    RoomType,
    SubGoal,
)
from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.dynamics import MAX_FAILURES, MAX_STEPS, LowAction, episode_over, step
from thinkbot.sim.perception import SMALL_RANGE_CELLS, in_reach, observe, visibility
from thinkbot.sim.world import Pose, State

# Bounds that keep a hopeless episode from spinning until MAX_STEPS.
MAX_ASKS_PER_STEP = 4  # /complete calls for one human step (the first ask + re-asks)
# The search policy over the localizer's heatmap: stand where the most heat lies within
# SEARCH_RADIUS cells per step of walking there (+ WALK_OFFSET). Chosen on GridHome and
# ALFRED valid_seen against the earlier top-20-peaks rule (valid_seen full PLWSR 59.9 ->
# 63.8 GridHome, 59.8 -> 61.6 ALFRED).
SEARCH_RADIUS = 2
WALK_OFFSET = 4.0
MAX_FREE_ASKS_PER_STEP = 8  # re-asks that each ruled out one more container
MAX_SEARCHES = 3  # search targets tried for one unseen object
MAX_APPROACHES = 3  # walks toward one seen instance before trying another
NAV_MOVES = 300  # actions one walk may take
REACH_RADIUS = 2  # forward distance (cells) of the standing poses considered for reach


class PlanningService(Protocol):
    """What the executor needs from ``thinkbot.client.ThinkBotClient``."""

    def complete(self, request: CompleteRequest) -> CompleteResponse: ...

    def localize(self, request: LocalizeRequest) -> LocalizeResponse: ...


@dataclass
class Frame:
    """One recorded step for the GIF: the state after it and the latest heatmap."""

    state: State
    heatmap: np.ndarray | None


@dataclass
class EpisodeRun:
    """What one episode did, in the numbers the evaluation reports."""

    success: bool = False
    gc_satisfied: int = 0
    gc_total: int = 0
    path_len: int = 0
    complete_calls: int = 0
    localize_calls: int = 0
    failed_actions: int = 0
    subgoals_done: list[SubGoal] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)


class EpisodeOver(Exception):
    """The simulator's step or failure budget ran out."""


class _Surprise(Exception):
    """Something the plan assumed unseen came into view: the plan may be stale."""


class _NotFound(Exception):
    """No instance of a sub-goal's object could be found or reached."""


class _AtClosedContainer(_NotFound):
    """The search ended in front of a closed container where the object was expected.

    The executor does not open it on its own: opening is a sub-goal nobody stated, so
    recovering it is the completer's job. The executor reports where it now stands (a
    GotoLocation of the container) and asks again.
    """

    def __init__(self, cls: str, container_id: str) -> None:
        super().__init__(f"{cls} not in view; it may be inside {container_id}, which is closed")
        self.container_id = container_id


class Executor:
    """Runs episodes against a planning service under one ablation row."""

    def __init__(
        self,
        service: PlanningService,
        ablation: Ablation,
        *,
        record: bool = False,
        max_steps: int = MAX_STEPS,
    ) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        self.service = service
        self.ablation = ablation
        self.record = record
        self.max_steps = min(max_steps, MAX_STEPS)

    def execute(
        self,
        state: State,
        goal: str,
        steps: list[str],
        *,
        observer: EpisodeObserver = NO_OBSERVER,
    ) -> tuple[State, EpisodeRun]:
        """Executes the human ``steps`` of ``goal`` from ``state``: the final state and run.
        ``observer`` hears every exchange and action (``thinkbot.agent.trace``)."""
        ep = _Episode(self, state, goal, steps, observer)
        try:
            ep.execute()
        except EpisodeOver as exc:
            ep.note(f"episode over: {exc}")
        ep.run.path_len = ep.actions
        return ep.state, ep.run

    def run(
        self,
        state: State,
        task: Any,
        goal: str,
        steps: list[str],
        *,
        observer: EpisodeObserver = NO_OBSERVER,
    ) -> EpisodeRun:
        """``execute`` scored against ``task`` with ALFRED's goal conditions."""
        from thinkbot.sim.tasks import goal_conditions

        final, run = self.execute(state, goal, steps, observer=observer)
        satisfied, total = goal_conditions(final, task)
        run.success = total > 0 and satisfied >= total
        run.gc_satisfied, run.gc_total = int(satisfied), int(total)
        observer.on_end(run)
        return run


def sim_class(cls: str) -> tuple[str, bool]:
    """GridHome keeps a sliced object its class with ``is_sliced``: AppleSliced -> Apple."""
    if cls.endswith("Sliced") and cls[: -len("Sliced")] in CLASSES:
        return cls[: -len("Sliced")], True
    return cls, False


class _Episode:
    """The mutable state of one episode; every decision lives here."""

    def __init__(
        self,
        owner: Executor,
        state: State,
        goal: str,
        steps: list[str],
        observer: EpisodeObserver = NO_OBSERVER,
    ) -> None:
        self.owner = owner
        self.observer = observer
        self.state = state
        self.goal = goal
        self.steps = [s for s in steps if s.strip()] or [goal]
        scene = state.scene
        self.mapper = Mapper(scene.width, scene.height)
        self.run = EpisodeRun()
        self.actions = 0
        self.heatmap: np.ndarray | None = None
        self.room = _room(scene.room_type)
        self.focus: dict[str, str] = {}  # class -> the instance its sub-goals act on
        # Objects put somewhere: their (hot, cold, clean) state just before, and the walk
        # count then. ``placed()`` reads delivery from these.
        self.put_as: dict[str, tuple[tuple[bool, bool, bool], int]] = {}
        self.gotos = 0  # GotoLocation sub-goals tried: a put is sealed once the agent moves on
        self.reported: set[str] = set()  # closed containers reported so far
        self.emptied: dict[str, set[str]] = {}  # wanted class -> containers opened without it
        self.opened_for: dict[str, set[str]] = {}  # wanted class -> containers opened for it
        self.searched: dict[str, list[tuple[int, int]]] = {}
        self.watch: tuple[str, int] | None = None  # (class, instances seen) to react to
        self.last_target: str | None = None  # the instance the last sub-goal acted on
        self.scores: dict[tuple[int, int], float] = {}  # the last /localize top-k scores
        self.mapper.update(observe(self.state))
        self._record()
        observer.on_start(state, goal, self.steps, self.mapper.explored)

    # -- bookkeeping ---------------------------------------------------------------------

    def note(self, text: str) -> None:
        self.run.log.append(f"[{self.actions}] {text}")
        self.observer.on_note(text)

    def _record(self) -> None:
        if self.owner.record:
            self.run.frames.append(Frame(self.state, self.heatmap))

    @property
    def pose(self) -> GridPose:
        p = self.state.agent
        return GridPose(p.x, p.y, p.heading)

    def act(self, kind: str, object_id: str | None = None) -> bool:
        """One low-level action; returns its success and folds the new view into the map."""
        if self.actions >= self.owner.max_steps or episode_over(self.state):
            raise EpisodeOver(f"step budget spent after {self.actions} actions")
        self.state, result = step(self.state, LowAction(kind, object_id))
        self.actions += 1
        if not result.success:
            self.run.failed_actions += 1
            self.note(f"{kind} {object_id or ''} failed: {result.message}")
        self.mapper.update(observe(self.state))
        self._record()
        self.observer.on_action(kind, object_id, result, self.state, self.mapper.explored)
        if self.run.failed_actions >= MAX_FAILURES:
            raise EpisodeOver(f"{MAX_FAILURES} failed actions")
        if self.watch is not None:
            cls, before = self.watch
            if len(self.mapper.instances(cls)) > before:
                self.watch = None
                raise _Surprise(f"{cls} came into view")
        return result.success

    # -- the two service questions ----------------------------------------------------------

    def ask(self, step_idx: int, completed: list[SubGoal] | None = None) -> list[SubGoal]:
        request = CompleteRequest(
            task=self.goal,
            instructions=self.steps,
            current_step=step_idx,
            completed=list(self.run.subgoals_done if completed is None else completed),
            observed=self.mapper.observed(),
            room=self.room,
            options=CompleteOptions(backend=self.owner.ablation.backend),
        )
        self.run.complete_calls += 1
        response = self.owner.service.complete(request)
        self.observer.on_complete(request, response)
        self.note(
            f"complete step {step_idx}: "
            + (", ".join(f"{s.action.value} {s.object.value}" for s in response.subgoals) or "-")
        )
        return list(response.subgoals)

    def localize(self, text: str, cls: str, instruction: str) -> list[tuple[int, int]]:
        p = self.pose
        request = LocalizeRequest(
            map=self.mapper.semantic_map(),
            text=text,
            target=ObjectClass(cls),
            instruction=instruction or None,
            agent=AgentPose(x=p.x, y=p.y, heading=Heading(p.heading)),
            top_k=20,
            options=LocalizeOptions(model=self.owner.ablation.model),
        )
        self.run.localize_calls += 1
        response = self.owner.service.localize(request)
        heat = np.clip(decode_heatmap(response.heatmap).astype(np.float32), 0.0, 1.0)
        peak = float(heat.max())
        self.heatmap = heat / peak if peak > 0 else heat
        self.observer.on_localize(request, response, self.heatmap)
        self.scores = {(c.x, c.y): float(c.score) for c in response.top_k}
        cells = [(c.x, c.y) for c in response.top_k]
        return cells or [(response.best.x, response.best.y)]

    # -- the loop ------------------------------------------------------------------------

    def execute(self) -> None:
        for step_idx, instruction in enumerate(self.steps):
            asks = free = 0
            while asks < MAX_ASKS_PER_STEP:
                before = self._containers_ruled_out()
                subgoals = self.ask(step_idx)
                if not subgoals or self._run_subgoals(step_idx, subgoals, instruction):
                    self.observer.on_step(step_idx, done=True)
                    break
                # A re-ask after ruling out one more container (opened empty, or newly
                # reported closed) is progress through the likely places, not a retry.
                news = self._containers_ruled_out() > before
                if news and free < MAX_FREE_ASKS_PER_STEP:
                    free += 1
                else:
                    asks += 1
            else:
                self.observer.on_step(step_idx, done=False)  # its asks are spent

    def _containers_ruled_out(self) -> int:
        return sum(len(v) for v in self.emptied.values()) + len(self.reported)

    def _run_subgoals(self, step_idx: int, subgoals: list[SubGoal], instruction: str) -> bool:
        """The step's sub-goals in order; False when one failed (the caller asks again)."""
        for i, sg in enumerate(subgoals):
            try:
                ok = self.do(step_idx, sg, subgoals[i + 1 :], instruction)
            except _AtClosedContainer as exc:
                self.note(f"at a closed container: {exc}")
                self._report(Action.GOTO, exc.container_id)
                self.focus[self.state.obj(exc.container_id).cls] = exc.container_id
                self.gotos += 1
                self.reported.add(exc.container_id)
                if sg.action is Action.GOTO and i == len(subgoals) - 1:
                    continue  # the step's walk ended where the object is: the step is done
                return False
            except _NotFound as exc:
                self.note(f"not found: {exc}")
                self._undo_empty_open(sg)
                return False
            except _Surprise as exc:
                self.note(f"surprise: {exc}; asking again")
                return False
            finally:
                self.watch = None
            if not ok:
                return False
            self.run.subgoals_done.append(self._where_done(sg))
        return True

    def _where_done(self, sg: SubGoal) -> SubGoal:
        """The sub-goal as done, with the cell it was done at: the place gone to, the
        container opened or closed, the object picked up, the object delivered. The
        completer reasons per instance from these (a container opened and closed empty
        is not proposed again; the cabinet stood at is open or closed, not its class)."""
        oid = self.last_target
        self.last_target = None
        if oid is None or sg.action not in _POSITIONED:
            return sg
        position = self._instance_point(oid)
        return sg if position is None else sg.model_copy(update={"position": position})

    def _instance_point(self, oid: str) -> Point | None:
        """The map cell the observed list gives the instance (its first seen cell)."""
        cls = self.state.obj(oid).cls
        for i, x, y in self.mapper.instances(cls):
            if i == oid:
                return Point(x=x, y=y)
        return None

    # -- sub-goals -----------------------------------------------------------------------

    def do(self, step_idx: int, sg: SubGoal, later: list[SubGoal], instruction: str) -> bool:
        action, cls = sg.action, sg.object.value
        text = sg.text or f"{action.value} {cls}"
        if action is Action.GOTO:
            hint = self._wanted(later) or self._peek_wanted(step_idx, sg)
            if hint is not None and hint != cls and not self.mapper.instances(sim_class(hint)[0]):
                # Walking to where the completer guessed the object is: if it shows up
                # elsewhere on the way, the guess is stale and the completer should know.
                base = sim_class(hint)[0]
                self.watch = (base, len(self.mapper.instances(base)))
            self.gotos += 1  # counted when tried: a walk that fails has still moved on
            self.last_target = self.reach(cls, text, instruction, hint=hint)
            return True
        if action is Action.PUT:
            where = sg.receptacle.value if sg.receptacle is not None else cls
            held = self.state.holding
            if held is None:
                self.note(f"PutObject {where}: nothing in hand")
                return False
            oid = self.reach(where, text, instruction)
            recep = self.state.obj(oid)
            lid = CLASSES[recep.cls].movable_receptacle and CLASSES[recep.cls].openable
            # A box's lid: ALFRED leaves boxes open, so no completer plans to open one;
            # a closed lid is lifted as part of putting in, not a sub-goal.
            if lid and not recep.is_open and self.act("OpenObject", oid):
                self._report(Action.OPEN, oid)
            before = self._condition(held)
            ok = self.act("PutObject", oid)
            if ok:
                self.last_target = held  # reported at the delivered object's cell
                self.put_as[held] = (before, self.gotos)
                # It is in there now: that container is no longer one opened in vain.
                self.emptied.get(self.state.obj(held).cls, set()).discard(oid)
            return ok
        if action is Action.PICKUP:
            base, _ = sim_class(cls)
            held = self.state.holding
            if held is not None and self.state.obj(held).cls == base:
                return True  # a re-ask repeated a pickup that already happened
            opened = self.opened_for.get(base, set())
            done = self.run.subgoals_done
            if (
                # Only right after opening a container for it: once the completer has
                # no container left to propose, a plain pickup means search the room.
                done
                and done[-1].action is Action.OPEN
                and opened
                and opened <= self.emptied.get(base, set())
                and not self.mapper.instances(base)
            ):
                # The completer sent us to a container for it and it is not inside: ask
                # again rather than search the room for something believed to be in there.
                raise _NotFound(f"{cls} is not in {', '.join(sorted(self.opened_for[base]))}")
            oid = self.reach(cls, text, instruction, exclude=self.placed())
            ok = self.act("PickupObject", oid)
            if ok:
                self.last_target = oid
                self.opened_for.pop(base, None)
            elif self.focus.get(base) == oid:
                del self.focus[base]
            return ok
        oid = self.reach(cls, text, instruction, hint=self._wanted(later))
        obj = self.state.obj(oid)
        # Re-asks may repeat an Open/Close/Toggle that already holds; acting again would
        # only be a failed action.
        already = {
            Action.OPEN: obj.is_open,
            Action.CLOSE: not obj.is_open,
            Action.TOGGLE_ON: obj.is_on,
            Action.TOGGLE_OFF: not obj.is_on,
            Action.SLICE: obj.is_sliced,
        }[action]
        self.last_target = oid
        if already:
            return True
        ok = self.act(action.value, oid)
        if ok and action is Action.OPEN:
            wanted = self._wanted(later)
            if wanted is not None:
                base = sim_class(wanted)[0]
                self.opened_for.setdefault(base, set()).add(oid)
                self._look_inside(oid, wanted)
                if not self._seen_in(wanted, oid):
                    self.emptied.setdefault(base, set()).add(oid)
        return ok

    def _wanted(self, later: list[SubGoal]) -> str | None:
        """The next object to pick up among the step's remaining sub-goals."""
        for sg in later:
            if sg.action is Action.PICKUP:
                return sg.object.value
            if sg.action is Action.PUT:
                return None
        return None

    def _peek_wanted(self, step_idx: int, goto: SubGoal) -> str | None:
        """What the next step will pick up once here: a hint for which instance to go to.

        The service is stateless, so asking about the next step with this GotoLocation
        counted as done is a plain question; only worth it when the choice matters.
        """
        if step_idx + 1 >= len(self.steps):
            return None
        cls = goto.object.value
        info = CLASSES.get(sim_class(cls)[0])
        if info is None or not info.receptacle or len(self.mapper.instances(cls)) == 1:
            return None
        nxt = self.ask(step_idx + 1, completed=[*self.run.subgoals_done, goto])
        return self._wanted(nxt)

    def _look_inside(self, container_id: str, wanted: str) -> None:
        """Looks at every cell of an opened container until ``wanted`` shows up: a big
        fixture (a fridge) can hide its own far cells from where it was opened."""
        r2 = SMALL_RANGE_CELLS * SMALL_RANGE_CELLS
        for cell in self.state.cells_of(container_id):
            if self._seen_in(wanted, container_id):
                return
            if visibility(self.state.scene, self.state.agent).get(cell, r2 + 1) <= r2:
                continue
            goals = self._poses_near(
                [cell], self.mapper.passable(optimistic=False), partial(self._sees, cell, r2)
            )
            if goals:
                self._walk(partial(set, goals), stop=lambda: self._seen_in(wanted, container_id))

    def _sees(self, cell: tuple[int, int], r2: int, pose: GridPose) -> bool:
        """Whether ``cell`` is in view within ``r2`` (squared cells) from ``pose``."""
        vis = visibility(self.state.scene, Pose(pose.x, pose.y, pose.heading))
        return vis.get(cell, r2 + 1) <= r2

    def _condition(self, oid: str) -> tuple[bool, bool, bool]:
        obj = self.state.obj(oid)
        return (obj.is_hot, obj.is_cold, obj.is_clean)

    def placed(self) -> set[str]:
        """Objects delivered somewhere: a second pickup of their class means another one.

        A put is delivery once the agent has gone somewhere else since, unless what it
        was put in has changed it (heated, cooled, cleaned): that one is meant to come
        back out. Until then, taking it back is the rest of a chain ("cool the apple in
        the fridge, then take it out", even an apple that was cold already). Telling
        them apart this way rather than by the receptacle keeps "two towels to the
        sink" from taking the first towel back out of the basin.
        """
        return {
            oid
            for oid, (before, gotos) in self.put_as.items()
            if self.gotos > gotos and self._condition(oid) == before
        }

    def _seen_in(self, wanted: str, container_id: str) -> bool:
        base, _ = sim_class(wanted)
        cells = set(self.state.cells_of(container_id))
        return any((x, y) in cells for _, x, y in self.mapper.instances(base))

    def _undo_empty_open(self, sg: SubGoal) -> None:
        """A pickup found nothing in the container opened for it: close it and report it.

        The completer reasons from the progress; a container recorded as closed again
        leads it to open one more of that kind, and ``emptied`` keeps this one out.
        """
        if sg.action is not Action.PICKUP:
            return
        base, _ = sim_class(sg.object.value)
        for oid in self.emptied.get(base, set()):
            obj = self.state.obj(oid)
            if obj.is_open and self._approach(oid) and self.act("CloseObject", oid):
                self._report(Action.CLOSE, oid)
                self.focus.pop(obj.cls, None)

    # -- reaching an instance --------------------------------------------------------------

    def reach(
        self,
        cls: str,
        text: str,
        instruction: str,
        *,
        hint: str | None = None,
        exclude: set[str] | None = None,
    ) -> str:
        """Gets an instance of ``cls`` in reach and returns its id, searching while unseen."""
        base, sliced = sim_class(cls)
        exclude = exclude or set()
        tried: set[str] = set()
        searches = 0
        while True:
            # Containers already opened in vain for the hinted object are out: look for
            # another instance instead (the search below finds unseen ones).
            skip = (
                exclude | tried | self.emptied.get(sim_class(hint)[0], set())
                if hint
                else (exclude | tried)
            )
            candidates = [
                (oid, x, y)
                for oid, x, y in self.mapper.instances(base)
                if oid not in skip and self._usable(oid, sliced)
            ]
            if candidates:
                oid = self._choose(base, candidates, hint, instruction)
                if self._approach(oid):
                    self.focus[base] = oid
                    self.searched.pop(base, None)  # a later search is for another instance
                    return oid
                tried.add(oid)
                continue
            if searches >= MAX_SEARCHES:
                raise _NotFound(f"{cls} after {searches} searches")
            searches += 1
            target = self._search_target(text, base, instruction)
            if target is None:
                raise _NotFound(f"{cls}: nowhere left to search")
            self._search_at(*target, base)

    def _usable(self, oid: str, sliced: bool) -> bool:
        if self.state.holding == oid:
            return False
        return not sliced or self.state.obj(oid).is_sliced

    def _choose(
        self, cls: str, candidates: list[tuple[str, int, int]], hint: str | None, instruction: str
    ) -> str:
        """The focused instance, else the one nearest the hinted object, else the nearest."""
        ids = {c[0] for c in candidates}
        if self.focus.get(cls) in ids:
            return self.focus[cls]
        if len(candidates) == 1:
            return candidates[0][0]
        pool = candidates
        anchor: tuple[int, int] | None = None
        if hint is not None:
            hbase, _ = sim_class(hint)
            seen = self.mapper.instances(hbase)
            if seen:
                anchor = (seen[0][1], seen[0][2])
            elif len(pool) > 1:
                cells = self._location_cells(f"pick up the {hint}", hbase, instruction)
                anchor = cells[0] if cells else None
        if anchor is not None:
            ax, ay = anchor
            return min(pool, key=lambda c: (abs(c[1] - ax) + abs(c[2] - ay), c[0]))[0]
        dist = path_distances((self.pose.x, self.pose.y), self.mapper.passable(optimistic=True))
        return min(pool, key=lambda c: (_reach_cost(dist, c[1], c[2]), c[0]))[0]

    def _known_cells(self, oid: str) -> list[tuple[int, int]]:
        """Cells of the instance that the agent has seen (a fixture spans several)."""
        cells = [(x, y) for i, x, y in self.mapper.instances(self.state.obj(oid).cls) if i == oid]
        explored = self.mapper.explored
        if self.state.scene.fixture_by_id.get(oid) is not None:
            cells += [c for c in self.state.cells_of(oid) if explored[c[1], c[0]]]
        return sorted(set(cells))

    def _reach_poses(self, oid: str, passable: np.ndarray) -> set[GridPose]:
        """Standing poses near the instance's known cells from which it is in reach."""
        return self._poses_near(
            self._known_cells(oid),
            passable,
            lambda pose: in_reach(self.state, oid, Pose(pose.x, pose.y, pose.heading)),
        )

    def _poses_near(
        self,
        cells: list[tuple[int, int]],
        passable: np.ndarray,
        accept: Callable[[GridPose], bool],
    ) -> set[GridPose]:
        """Up to six reachable poses facing ``cells`` from close by that ``accept`` takes,
        nearest first."""
        h, w = passable.shape
        dist = path_distances((self.pose.x, self.pose.y), passable)
        options: list[tuple[int, GridPose]] = []
        seen: set[GridPose] = set()
        for tx, ty in cells:
            for heading, (fx, fy) in DELTAS.items():
                sx_, sy_ = -fy, fx  # the heading's sideways direction
                for f in range(1, REACH_RADIUS + 1):
                    for lat in range(-f, f + 1):
                        x = tx - f * fx - lat * sx_
                        y = ty - f * fy - lat * sy_
                        if not (0 <= x < w and 0 <= y < h) or not passable[y, x]:
                            continue
                        pose = GridPose(x, y, heading)
                        if pose in seen or dist[y, x] < 0:
                            continue
                        seen.add(pose)
                        options.append((int(dist[y, x]), pose))
        options.sort()
        goals: set[GridPose] = set()
        for _, pose in options:
            if accept(pose):
                goals.add(pose)
                if len(goals) >= 6:
                    break
        return goals

    def _approach(self, oid: str) -> bool:
        """Walks until ``oid`` is in reach; False when no standing pose works."""
        for _ in range(MAX_APPROACHES):
            if in_reach(self.state, oid):
                return True
            goals = self._reach_poses(oid, self.mapper.passable(optimistic=False))
            if not goals:
                goals = self._reach_poses(oid, self.mapper.passable(optimistic=True))
            if not goals:
                return False
            self._walk(partial(set, goals), stop=lambda: in_reach(self.state, oid))
        return in_reach(self.state, oid)

    def _walk(self, goals_fn: Callable[[], set[GridPose]], stop: Callable[[], bool]) -> bool:
        """Walks toward a goal pose, re-planning whenever the map changed; True on arrival."""
        plan: list[str] = []
        version = self.mapper.version
        for _ in range(NAV_MOVES):
            if stop():
                return True
            goals = goals_fn()
            if not goals:
                return False
            if self.pose in goals:
                return True
            if not plan or self.mapper.version != version:
                version = self.mapper.version
                found = plan_path(self.pose, goals, self.mapper.passable(optimistic=True))
                if found is None:
                    return False
                plan = found
            if not self.act(plan.pop(0)):
                plan = []  # the world disagreed with the map: re-plan from the new view
        return False

    # -- searching for an unseen object ----------------------------------------------------

    def _location_cells(self, text: str, cls: str, instruction: str) -> list[tuple[int, int]]:
        source = self.owner.ablation.location
        if source is LocationSource.ORACLE:
            return self._oracle_cells(cls)
        if source is LocationSource.FRONTIER:
            return self._frontier_order()
        return self.localize(text, cls, instruction)

    def _search_target(
        self, text: str, cls: str, instruction: str
    ) -> tuple[tuple[int, int], tuple[int, int]] | None:
        """Where to look next: (the cell to stand at, the likeliest cell in view there)."""
        searched = self.searched.setdefault(cls, [])
        self.scores = {}
        # The localizer reads the map, which shows the ones already delivered: not there.
        delivered = {c for oid in self.placed() for c in self._known_cells(oid)}
        fresh = [
            cell
            for cell in self._location_cells(text, cls, instruction)
            if cell not in delivered
            and all(abs(cell[0] - sx) + abs(cell[1] - sy) > 1 for sx, sy in searched)
        ]
        if not fresh:
            return None
        if self.scores and self.heatmap is not None:  # this search asked the localizer
            spot = self._likeliest_spot(self.heatmap, searched, delivered)
            if spot is not None:
                return spot
        return fresh[0], fresh[0]

    def _likeliest_spot(
        self,
        heatmap: np.ndarray,
        searched: list[tuple[int, int]],
        delivered: set[tuple[int, int]],
    ) -> tuple[tuple[int, int], tuple[int, int]] | None:
        """The whole heatmap against walking cost (``likeliest_per_step``), minus what is
        known not to hold the object: the delivered ones' cells, and the surroundings of
        the spots already searched for it (looked at up close, all around)."""
        heat = heatmap.astype(np.float64).copy()
        for x, y in delivered:
            heat[y, x] = 0.0
        r = SEARCH_RADIUS
        for sx, sy in searched:
            heat[max(0, sy - r) : sy + r + 1, max(0, sx - r) : sx + r + 1] = 0.0
        dist = path_distances((self.pose.x, self.pose.y), self.mapper.passable(optimistic=True))
        return likeliest_per_step(heat, dist, r, WALK_OFFSET)

    def _oracle_cells(self, cls: str) -> list[tuple[int, int]]:
        """Ground-truth cells of every instance of ``cls``, nearest first (gt-location)."""
        placed = self.placed()
        cells = [
            c
            for o in self.state.objects
            if o.cls == cls and o.id not in placed and o.id != self.state.holding
            for c in self.state.cells_of(o.id)
        ]
        dist = path_distances((self.pose.x, self.pose.y), self.mapper.passable(optimistic=True))
        return sorted(set(cells), key=lambda c: (_reach_cost(dist, *c), c))

    def _frontier_order(self) -> list[tuple[int, int]]:
        """Reachable frontier cells, nearest first (the no-localizer row's exploration)."""
        free = self.mapper.known_free
        dist = path_distances((self.pose.x, self.pose.y), free | self._here_mask())
        cells = [c for c in frontier_cells(free, self.mapper.explored) if dist[c[1], c[0]] > 0]
        return sorted(cells, key=lambda c: (int(dist[c[1], c[0]]), c))

    def _here_mask(self) -> np.ndarray:
        mask = np.zeros((self.mapper.height, self.mapper.width), dtype=bool)
        mask[self.pose.y, self.pose.x] = True
        return mask

    def _search_at(self, cell: tuple[int, int], focus: tuple[int, int], cls: str) -> None:
        """Walks to (or next to) ``cell`` and looks around; stops once ``cls`` is seen.

        ``focus`` is the likeliest cell in view there: when it belongs to a closed
        container, the search ends standing at that container."""
        self.searched.setdefault(cls, []).append(cell)
        self.note(f"search {cls} at {cell} (likeliest {focus}) from {(self.pose.x, self.pose.y)}")
        x, y = cell
        before = len(self.mapper.instances(cls))

        def found() -> bool:
            return len(self.mapper.instances(cls)) > before

        def goals() -> set[GridPose]:
            passable = self.mapper.passable(optimistic=True)
            if passable[y, x]:
                return {GridPose(x, y, h) for h in DELTAS}
            near = set()
            for h, (dx, dy) in DELTAS.items():
                sx, sy = x - dx, y - dy
                if 0 <= sx < passable.shape[1] and 0 <= sy < passable.shape[0] and passable[sy, sx]:
                    near.add(GridPose(sx, sy, h))
            return near

        self._walk(goals, stop=found)
        for _ in range(3):  # the other three headings
            if found():
                return
            self.act("RotateRight")
        if found():
            return
        # Pointed into a closed container (the fridge the localizer, or the oracle, put
        # the apple in): stand at it and let the completer decide to open it.
        info = CLASSES.get(cls)
        box = self._closed_container_at(focus, cls) if info and info.pickupable else None
        if box is not None and self._approach(box):
            raise _AtClosedContainer(cls, box)

    def _closed_container_at(self, cell: tuple[int, int], cls: str) -> str | None:
        """The closed, seen container (not yet opened in vain for ``cls``) at ``cell``."""
        if not self.mapper.explored[cell[1], cell[0]]:
            return None
        for o in self.state.objects:
            if (
                o.cls != cls
                and CLASSES[o.cls].openable
                and CLASSES[o.cls].receptacle  # a laptop opens, but holds nothing
                and not o.is_open
                and o.id not in self.emptied.get(cls, set())
                and cell in self.state.cells_of(o.id)
            ):
                return o.id
        return None

    def _report(self, action: Action, oid: str) -> None:
        """Records an action the executor took on its own as a recovered sub-goal."""
        self.run.subgoals_done.append(
            SubGoal(
                action=action,
                object=ObjectClass(self.state.obj(oid).cls),
                recovered=True,
                position=self._instance_point(oid),
            )
        )


# Sub-goals reported with the cell of the instance they acted on.
_POSITIONED = frozenset({Action.GOTO, Action.OPEN, Action.CLOSE, Action.PICKUP, Action.PUT})


def _reach_cost(dist: np.ndarray, x: int, y: int) -> int:
    """Path distance to the nearest reachable cell at or next to (x, y); large if none."""
    h, w = dist.shape
    best = 1 << 20
    for dx, dy in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)):
        nx, ny = x + dx, y + dy
        if 0 <= nx < w and 0 <= ny < h and dist[ny, nx] >= 0:
            best = min(best, int(dist[ny, nx]))
    return best


def _room(room_type: str) -> RoomType | None:
    try:
        return RoomType(room_type)
    except ValueError:
        return None
