"""The ThinkBot episode loop: sub-goals from /complete, object positions from /localize.

For each human step the executor asks the completer for the step's sub-goals (task,
steps, current step, completed sub-goals, observed objects, room). Each sub-goal needs
an instance of its object in reach: a seen instance is walked to directly; an unseen
one is searched for where the row's location source points: for the localizer rows, the
pose whose look covers the most heatmap mass per action spent getting there, over the
whole map (the look policy: ``SEARCH_POLICY``), asking again with the grown map after
each look; the nearest frontier for the no-localizer row, or the ground truth for the
oracle row, looking around there. In reach, the
executor acts through the body's embodiment protocol (``thinkbot.agent.embodiment``). A
failed action or an object that cannot be found sends it back to the completer with the
progress and the new observations (closed loop), a bounded number of times per step; a
re-ask that ruled out one more container (opened empty, or newly found closed) does not
count against that bound.

The plan names classes; the executor keeps to instances. Taking a class again after a
chain (heated, cooled, washed, sliced) takes the instance that went through it, and a
second object of a class already delivered goes to the receptacle instance the first
went to (pick-two is scored per receptacle instance, as ALFRED's goal conditions are).

A search that ends at a closed container (the localizer, or the oracle, put the object
in the fridge) does not open it: opening is a sub-goal nobody stated, so recovering it
is the completer's job. The executor stands at the container, reports it as a done
GotoLocation at its cell, and asks again; the completer, which tracks open and closed
per reported cell, then plans the open. The no-completer row never opens it. The one
exception is a box's lid, lifted when putting into the box (ALFRED leaves boxes open,
so no completer plans that open).

Three parts: the beliefs (``thinkbot.agent.beliefs``: what the agent knows), the
per-action sub-goal handlers (``thinkbot.agent.subgoal_handlers``: one per action, in a
table) and the loop here, with reaching and searching. The agent knows what it observed
and what its own actions returned, plus its body's sensor model (``view_from``: which
cells a pose would see) to pick standing poses from which a known object is in reach,
as a robot knows its camera's field of view. It never reads the world's hidden state;
only the gt-location row's oracle reads the ground truth, an evaluation tool the caller
passes in (``GroundTruth``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Protocol

import numpy as np

from thinkbot.agent.ablations import Ablation, LocationSource
from thinkbot.agent.beliefs import Beliefs, affords
from thinkbot.agent.embodiment import (
    ALFRED_MAX_ACTIONS,
    ALFRED_MAX_FAILURES,
    Cell,
    Embodiment,
    GroundTruth,
)
from thinkbot.agent.navigation import (
    DELTAS,
    HEADINGS,
    GridPose,
    best_look,
    cone_cells,
    facing_poses,
    frontier_cells,
    in_view,
    likeliest_per_step,
    path_distances,
    plan_path,
    pose_distances,
    view_gain,
)
from thinkbot.agent.subgoal_handlers import (
    HANDLERS,
    AtClosedContainer,
    NotFound,
    SightingAlarm,
    SubGoalJob,
    Surprise,
    whole_class,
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
from thinkbot.vocabulary import WIRE_NAMES, Cap

# Bounds that keep a hopeless episode from spinning until the action budget.
MAX_ASKS_PER_STEP = 4  # /complete calls for one human step (the first ask + re-asks)
# The earlier search policy over the localizer's heatmap (``SEARCH_POLICY = "window"``):
# stand where the most heat lies within SEARCH_RADIUS cells per step of walking there
# (+ WALK_OFFSET), and look around. It was also the look policy's fallback when no look
# covers any heat; no longer: on ALFRED valid_seen (full row, 2037ea7) those searches found
# 1 object in 559 and cost 6,458 steps; without them, GridHome valid_seen and its hard
# subset keep their SR (98.0, 97.0).
SEARCH_RADIUS = 2
WALK_OFFSET = 4.0
# The look policy (``SEARCH_POLICY = "look"``): every reachable pose competes by the heat its
# look would cover (``view_gain``: the cone ahead, ray-cast over the agent's own map, within
# close range for a small thing, LOOK_RADIUS_LARGE cells for furniture) per action spent
# getting there (+ LOOK_OFFSET); after each look the localizer is asked again (closed loop),
# up to MAX_LOOKS looks for one object, fewer when the looks showed the likely places
# (MISS_STOP), and none once no look covers any heat. Heat is dropped where the agent has
# already looked (close up for a pickupable object), but on closed containers not yet
# opened for it, and LOOK_EXPLORE of the mass is spread over the unexplored cells (the
# localizer's own top-1 on unseen targets is below 0.5). Chosen on GridHome and ALFRED
# valid_seen (every second of the first 200 episodes; models/localizer/results/README.md).
SEARCH_POLICY = "look"
LOOK_OFFSET = 2.0
LOOK_RADIUS_LARGE = 10
MAX_LOOKS = 8
LOOK_EXPLORE = 0.3  # share of the mass spread evenly over the unexplored cells
# Closed containers (``BOX_OPTIONS``): a look shows no closed container's inside, so the
# heat on a closed container's own cells counts for no look; each closed container not yet
# opened in vain competes on its own, by that heat per action (the walk to face it, plus
# OPEN_COST for opening, looking in and closing it), and only a search chosen for a
# container ends standing at it for the completer to open (a look whose likeliest cell
# turns out to be a closed container goes on searching). Off: on ALFRED valid_seen (first
# 200) it gave full +2.1 PLWSR (OPEN_COST 6, the best of 2, 6, 12 and 24) but cost GridHome
# valid_seen 4.2 and its hard subset 11.4, where the heat on closed containers is right
# (models/localizer/results/README.md).
BOX_OPTIONS = False
OPEN_COST = 6.0
# When every seen instance of a container class was opened in vain for the object the
# plan wants and the completer asks for one more, at most this many looks for another.
MAX_OTHER_BOX_LOOKS = 2
# One reach's search gives up before MAX_LOOKS once its looks, each showing a share of the
# heat then left to check, would all have missed the object with a chance below MISS_STOP
# (the product of one minus each share): the heat says where the object would be if the
# room has one, so empty looks at its likely places are evidence that the room has none.
# Without it, searches for a class the room lacks (ALFRED layouts import only their
# receptacles and what the plan uses, so "the coffee table" may not exist) took 27% of all
# steps of ALFRED valid_seen's full row. 0.2 of 0.1 / 0.2 / 0.3: ALFRED valid_seen full
# PLWSR 60.0 / 60.3 / 60.4 (SR 84.0 each), GridHome valid_seen hard SR 97.0 / 97.0 / 96.0.
MISS_STOP = 0.2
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
    """One recorded step for the GIF: the body's world record after it (GridHome: the
    state) and the latest heatmap."""

    state: Any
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
    """The episode's action or failure budget ran out."""


class Executor:
    """Runs episodes against a planning service under one ablation row."""

    def __init__(
        self,
        service: PlanningService,
        ablation: Ablation,
        *,
        record: bool = False,
        max_steps: int = ALFRED_MAX_ACTIONS,
        max_failures: int = ALFRED_MAX_FAILURES,
    ) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        self.service = service
        self.ablation = ablation
        self.record = record
        self.max_steps = min(max_steps, ALFRED_MAX_ACTIONS)
        self.max_failures = max_failures

    def execute(
        self,
        body: Embodiment,
        goal: str,
        steps: list[str],
        *,
        observer: EpisodeObserver = NO_OBSERVER,
        ground_truth: GroundTruth | None = None,
    ) -> EpisodeRun:
        """Executes the human ``steps`` of ``goal`` with ``body``. ``observer`` hears every
        exchange and action (``thinkbot.agent.trace``); ``ground_truth`` answers the
        gt-location row's oracle (an evaluation tool, required for that row only)."""
        if self.ablation.location is LocationSource.ORACLE and ground_truth is None:
            raise ValueError(f"the {self.ablation.name} row needs a ground truth to read")
        ep = Episode(self, body, goal, steps, observer, ground_truth)
        try:
            ep.execute()
        except EpisodeOver as exc:
            ep.note(f"episode over: {exc}")
        ep.run.path_len = ep.actions
        return ep.run


class Episode:
    """One episode: the loop, reaching and searching, over the beliefs."""

    def __init__(
        self,
        owner: Executor,
        body: Embodiment,
        goal: str,
        steps: list[str],
        observer: EpisodeObserver,
        ground_truth: GroundTruth | None,
    ) -> None:
        self.owner = owner
        self.body = body
        self.observer = observer
        self.ground_truth = ground_truth
        self.goal = goal
        self.steps = [s for s in steps if s.strip()] or [goal]
        self.beliefs: Beliefs = Beliefs(body.spec)
        self.reach2 = body.spec.reach_cells**2  # squared cells: views give squared distances
        self.run = EpisodeRun()
        self.actions = 0
        self.heatmap: np.ndarray | None = None
        self.room = _room(body.spec.room)
        self.alarm: SightingAlarm | None = None  # set while a walk follows a stale-able guess
        self.last_target: str | None = None  # the instance the last sub-goal acted on
        self.scores: dict[Cell, float] = {}  # the last /localize top-k scores
        self.failed_looks: set[GridPose] = set()  # look poses the walk could not reach
        self.box_look: GridPose | None = None  # the pose chosen to open a closed container at
        self.look_share: float | None = None  # the heat share the chosen look shows
        # Cells the looks for small things were meant to cover: what the camera did not
        # show from there (a sight line the map did not know was blocked) is not tried again.
        self.covered = np.zeros((body.spec.map_height, body.spec.map_width), dtype=bool)
        self.beliefs.take_in(body.observe())
        self._record()
        observer.on_start(body.world_record(), goal, self.steps, self.beliefs.map.explored)

    # -- bookkeeping ---------------------------------------------------------------------

    def note(self, text: str) -> None:
        self.run.log.append(f"[{self.actions}] {text}")
        self.observer.on_note(text)

    def _record(self) -> None:
        if self.owner.record:
            self.run.frames.append(Frame(self.body.world_record(), self.heatmap))

    @property
    def pose(self) -> GridPose:
        return self.beliefs.pose

    def act(self, kind: str, object_id: str | None = None) -> bool:
        """One low-level action; returns its success and folds the new view into the map."""
        if self.actions >= self.owner.max_steps:
            raise EpisodeOver(f"step budget spent after {self.actions} actions")
        result = self.body.act(kind, object_id)
        self.actions += 1
        if not result.success:
            self.run.failed_actions += 1
            self.note(f"{kind} {object_id or ''} failed: {result.reason}")
        self.beliefs.learn_from(kind, object_id, result)
        self.beliefs.take_in(self.body.observe())
        self._record()
        self.observer.on_action(
            kind, object_id, result, self.body.world_record(), self.beliefs.map.explored
        )
        if self.run.failed_actions >= self.owner.max_failures:
            raise EpisodeOver(f"{self.owner.max_failures} failed actions")
        rung = None if self.alarm is None else self.alarm.rung(self.beliefs)
        if rung is not None:
            self.alarm = None
            raise Surprise(f"{rung} came into view")
        return result.success

    def class_of(self, oid: str) -> str:
        """The class the instance was seen as (the executor acts only on what it saw)."""
        cls = self.beliefs.class_of(oid)
        if cls is None:
            raise KeyError(f"{oid} was never seen")
        return cls

    # -- the two service questions ----------------------------------------------------------

    def ask(self, step_idx: int, completed: list[SubGoal] | None = None) -> list[SubGoal]:
        request = CompleteRequest(
            task=self.goal,
            instructions=self.steps,
            current_step=step_idx,
            completed=list(self.run.subgoals_done if completed is None else completed),
            observed=self.beliefs.map.observed(),
            room=self.room,
            not_found=[ObjectClass(c) for c in self.beliefs.not_found() if c in WIRE_NAMES],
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

    def localize(self, text: str, cls: str, instruction: str) -> list[Cell]:
        p = self.pose
        request = LocalizeRequest(
            map=self.beliefs.map.semantic_map(),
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
                before = self.beliefs.containers_ruled_out()
                reported = self.beliefs.containers_reported()
                subgoals = self.ask(step_idx)
                if not subgoals or self._run_subgoals(step_idx, subgoals, instruction):
                    self.observer.on_step(step_idx, done=True)
                    break
                # A re-ask after ruling out one more container (opened empty, or newly
                # reported closed) is progress through the likely places, not a retry.
                # A search that ended at a closed container not reported before hands it
                # to the completer to open: that re-ask is half of searching one
                # container (the open comes next), so it spends no free ask; the reported
                # set only grows, so these are bounded by the room's containers. Counted,
                # the heatmap's way through containers (report, open in vain) spent two
                # free asks per container where the completer's list spent one, and ran
                # out after four (GridHome valid_seen hard 32, 14, 75).
                if self.beliefs.containers_reported() > reported:
                    continue
                news = self.beliefs.containers_ruled_out() > before
                if news and free < MAX_FREE_ASKS_PER_STEP:
                    free += 1
                else:
                    asks += 1
            else:
                self.observer.on_step(step_idx, done=False)  # its asks are spent

    def _run_subgoals(self, step_idx: int, subgoals: list[SubGoal], instruction: str) -> bool:
        """The step's sub-goals in order; False when one failed (the caller asks again)."""
        for i, sg in enumerate(subgoals):
            job = SubGoalJob(step_idx, sg, subgoals[i + 1 :], instruction)
            try:
                ok = HANDLERS[sg.action](self, job)
            except AtClosedContainer as exc:
                self.note(f"at a closed container: {exc}")
                self.report(Action.GOTO, exc.container_id)
                self.beliefs.set_focus(self.class_of(exc.container_id), exc.container_id)
                self.beliefs.begin_walk()
                self.beliefs.note_reported(exc.container_id)
                if sg.action is Action.GOTO and i == len(subgoals) - 1:
                    continue  # the step's walk ended where the object is: the step is done
                return False
            except NotFound as exc:
                self.note(f"not found: {exc}")
                self.close_emptied_containers(sg)
                return False
            except Surprise as exc:
                self.note(f"surprise: {exc}; asking again")
                return False
            finally:
                self.alarm = None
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
        """The map cell the observed list gives the instance (where it was last seen)."""
        cell = self.beliefs.seen_cell(oid)
        return None if cell is None else Point(x=cell[0], y=cell[1])

    def report(self, action: Action, oid: str) -> None:
        """Records an action the executor took on its own as a recovered sub-goal."""
        self.run.subgoals_done.append(
            SubGoal(
                action=action,
                object=ObjectClass(self.class_of(oid)),
                recovered=True,
                position=self._instance_point(oid),
            )
        )

    def report_put(self, held_cls: str, receptacle: str, held: str) -> None:
        """Records a put the executor made on its own (``held`` into ``receptacle``) as a
        recovered sub-goal, at the put object's cell as a done put is."""
        self.run.subgoals_done.append(
            SubGoal(
                action=Action.PUT,
                object=ObjectClass(held_cls),
                receptacle=ObjectClass(self.class_of(receptacle)),
                recovered=True,
                position=self._instance_point(held),
            )
        )

    def close_emptied_containers(self, sg: SubGoal) -> None:
        """A pickup found nothing in the containers opened for it: close them, report it.

        The completer reasons from the progress; a container recorded as closed again
        leads it to open one more of that kind, and the beliefs keep this one out.
        """
        if sg.action is not Action.PICKUP:
            return
        base, _ = whole_class(sg.object.value)
        for oid in self.beliefs.emptied_for(base):
            if self.beliefs.is_open(oid) and self.approach(oid) and self.act("CloseObject", oid):
                self.report(Action.CLOSE, oid)
                self.beliefs.drop_focus(self.class_of(oid))

    def delivered(self) -> set[str]:
        """Objects delivered somewhere: a second pickup of their class means another one.

        A put is delivery once the agent has gone somewhere else since, unless what it
        was put in has changed it (heated, cooled, cleaned): that one is meant to come
        back out. Until then, taking it back is the rest of a chain ("cool the apple in
        the fridge, then take it out", even an apple that was cold already). Telling
        them apart this way rather than by the receptacle keeps "two towels to the
        sink" from taking the first towel back out of the basin. A change that any put
        brings (the fridge door closed on it) is delivery too once the agent walked on
        after it: "two lettuces into the fridge" leaves the first one there.
        """
        b = self.beliefs
        return {
            oid
            for oid, put in b.deliveries().items()
            if b.walks_since(put) > 0
            and (b.condition(oid) == put.condition or b.left_after_incidental_change(oid))
        }

    # -- reaching an instance --------------------------------------------------------------

    def reach(
        self,
        cls: str,
        text: str,
        instruction: str,
        *,
        hint: str | None = None,
        exclude: set[str] | None = None,
        prefer: str | None = None,
    ) -> str:
        """Gets an instance of ``cls`` in reach and returns its id, searching while unseen.

        ``prefer`` is the instance the plan means (the one that went through a chain,
        the receptacle the first of two went to): chosen over the focused or nearest one
        while it can be reached. Shut in a closed container, it is not swapped for
        another: the search ends standing at that container (``AtClosedContainer``)."""
        base, sliced = whole_class(cls)
        exclude = exclude or set()
        tried: set[str] = set()
        searches = 0
        missed = 1.0  # the chance that this reach's looks so far all missed it (MISS_STOP)
        if prefer is not None and prefer not in exclude:
            box = self.beliefs.closed_around(prefer)
            if box is not None and self.approach(box):
                self._at_closed_container(cls, box)
        while True:
            # Containers already opened in vain for the hinted object are out: look for
            # another instance instead (the search below finds unseen ones).
            skip = (
                exclude | tried | self.beliefs.emptied_for(whole_class(hint)[0])
                if hint
                else (exclude | tried)
            )
            candidates = [
                (oid, x, y)
                for oid, x, y in self.beliefs.instances(base)
                if oid not in skip and self._usable(oid, sliced)
            ]
            if candidates:
                oid = self._choose(base, candidates, hint, instruction, prefer)
                if self.approach(oid):
                    self.beliefs.set_focus(base, oid)
                    self.beliefs.forget_searches(base)  # a later search is for another one
                    return oid
                if oid == prefer:
                    self.note(f"{oid} cannot be reached; trying another {base}")
                tried.add(oid)
                continue
            if searches >= self._search_budget(base, hint):
                self.beliefs.note_not_found(base)
                raise NotFound(f"{cls} after {searches} searches")
            if missed < MISS_STOP:
                self.beliefs.note_not_found(base)
                raise NotFound(f"{cls}: its likely places looked at (missed with {missed:.2f})")
            searches += 1
            target = self._search_target(text, base, instruction)
            if target is None:
                self.beliefs.note_not_found(base)
                raise NotFound(f"{cls}: nowhere left to search")
            share, seen = self.look_share, {oid for oid, _, _ in self.beliefs.instances(base)}
            self._search_at(*target, base)
            if share is not None and {oid for oid, _, _ in self.beliefs.instances(base)} <= seen:
                missed *= 1.0 - min(max(share, 0.0), 1.0)

    def _search_budget(self, base: str, hint: str | None) -> int:
        """Searches for an unseen instance of ``base``: MAX_LOOKS (MAX_SEARCHES under the
        window policy), but MAX_OTHER_BOX_LOOKS for one more container to open for the
        hinted object when every one seen was opened in vain for it: the completer
        proposes the next likely kind of place, the room is not combed for another."""
        limit = MAX_LOOKS if SEARCH_POLICY == "look" else MAX_SEARCHES
        if hint is None:
            return limit
        emptied = self.beliefs.emptied_for(whole_class(hint)[0])
        if any(oid in emptied for oid, _, _ in self.beliefs.instances(base)):
            return min(limit, MAX_OTHER_BOX_LOOKS)
        return limit

    def nearest(self, oids: list[str]) -> str:
        """The instance among ``oids`` (seen ones) nearest to walk to; ties by id."""
        dist = self._distances_from_here()

        def cost(oid: str) -> tuple[int, str]:
            cell = self.beliefs.seen_cell(oid)
            return (_reach_cost(dist, *cell) if cell is not None else 1 << 21, oid)

        return min(oids, key=cost)

    def _usable(self, oid: str, sliced: bool) -> bool:
        if self.beliefs.holding == oid:
            return False
        return not sliced or bool(self.beliefs.is_sliced(oid))

    def _choose(
        self,
        cls: str,
        candidates: list[tuple[str, int, int]],
        hint: str | None,
        instruction: str,
        prefer: str | None = None,
    ) -> str:
        """The preferred instance, else the focused one, else the one nearest the hinted
        object, else the nearest."""
        ids = {c[0] for c in candidates}
        if prefer is not None and prefer in ids:
            return prefer
        focused = self.beliefs.focus(cls)
        if focused in ids:
            return focused
        if len(candidates) == 1:
            return candidates[0][0]
        pool = candidates
        anchor: Cell | None = None
        if hint is not None:
            hbase, _ = whole_class(hint)
            seen = self.beliefs.instances(hbase)
            if seen:
                anchor = (seen[0][1], seen[0][2])
            elif len(pool) > 1:
                cells = self.location_cells(f"pick up the {hint}", hbase, instruction)
                anchor = cells[0] if cells else None
        if anchor is not None:
            ax, ay = anchor
            return min(pool, key=lambda c: (abs(c[1] - ax) + abs(c[2] - ay), c[0]))[0]
        dist = self._distances_from_here()
        return min(pool, key=lambda c: (_reach_cost(dist, c[1], c[2]), c[0]))[0]

    def _reach_poses(self, oid: str, passable: np.ndarray) -> set[GridPose]:
        """Standing poses near the instance's known cells from which one of them would be
        in view and in reach (none while it is believed shut in a closed container)."""
        if self.beliefs.hidden(oid):
            return set()
        cells = self.beliefs.known_cells(oid)
        return self.poses_near(cells, passable, partial(self.sees_any, cells, self.reach2))

    def sees_any(self, cells: list[Cell], r2: int, pose: GridPose) -> bool:
        """Whether one of ``cells`` is in view within ``r2`` (squared cells) from ``pose``."""
        view = self.body.view_from(pose)
        return any(view.get(c, r2 + 1) <= r2 for c in cells)

    def poses_near(
        self,
        cells: list[Cell],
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

    def approach(self, oid: str) -> bool:
        """Walks until ``oid`` is in reach; False when no standing pose works."""
        for _ in range(MAX_APPROACHES):
            if self.beliefs.in_reach(oid):
                return True
            goals = self._reach_poses(oid, self.beliefs.map.passable(optimistic=False))
            if not goals:
                goals = self._reach_poses(oid, self.beliefs.map.passable(optimistic=True))
            if not goals:
                return False
            self.walk(partial(set, goals), stop=lambda: self.beliefs.in_reach(oid))
        return self.beliefs.in_reach(oid)

    def walk(self, goals_fn: Callable[[], set[GridPose]], stop: Callable[[], bool]) -> bool:
        """Walks toward a goal pose, re-planning whenever the map changed; True on arrival."""
        plan: list[str] = []
        version = self.beliefs.map.version
        for _ in range(NAV_MOVES):
            if stop():
                return True
            goals = goals_fn()
            if not goals:
                return False
            if self.pose in goals:
                return True
            if not plan or self.beliefs.map.version != version:
                version = self.beliefs.map.version
                found = plan_path(self.pose, goals, self.beliefs.map.passable(optimistic=True))
                if found is None:
                    return False
                plan = found
            if not self.act(plan.pop(0)):
                plan = []  # the world disagreed with the map: re-plan from the new view
        return False

    # -- searching for an unseen object ----------------------------------------------------

    def location_cells(self, text: str, cls: str, instruction: str) -> list[Cell]:
        source = self.owner.ablation.location
        if source is LocationSource.ORACLE:
            return self._oracle_cells(cls)
        if source is LocationSource.FRONTIER:
            return self._frontier_order()
        return self.localize(text, cls, instruction)

    def _search_target(
        self, text: str, cls: str, instruction: str
    ) -> tuple[Cell | GridPose, Cell] | None:
        """Where to look next: (the cell to stand at and look around, or the pose to look
        from; the likeliest cell in view there)."""
        searched = self.beliefs.searched(cls)
        self.scores = {}
        self.look_share = None
        # The localizer reads the map, which shows the ones already delivered: not there.
        delivered = {c for oid in self.delivered() for c in self.beliefs.known_cells(oid)}
        cells = self.location_cells(text, cls, instruction)
        if SEARCH_POLICY == "look" and self.scores and self.heatmap is not None:
            # None: no look covers any heat, so nowhere is left to look.
            return self._best_look(self.heatmap, cls, delivered)
        fresh = [
            cell
            for cell in cells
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

    def _best_look(
        self, heatmap: np.ndarray, cls: str, delivered: set[Cell]
    ) -> tuple[GridPose, Cell] | None:
        """The look policy (see ``SEARCH_POLICY``): the pose to look from and the likeliest
        cell its look covers, or None when no look covers any heat left."""
        small = affords(cls, Cap.PICKUP)
        heat = heatmap.astype(np.float64).copy()
        for x, y in delivered:
            heat[y, x] = 0.0
        if small:
            looked = self.beliefs.close_seen | self.covered
        else:
            looked = self.beliefs.map.explored.copy()
        boxes = self._closed_boxes(cls) if small else {}
        # A look shows no closed container's inside: what it may hold is won only by
        # opening it, so under BOX_OPTIONS each closed container competes on its own
        # (``_box_option``) and its inside is no look's gain.
        unseeable = self._unseeable(looked, boxes) if BOX_OPTIONS else None
        for cells in boxes.values():  # a closed container still may hold it
            for x, y in cells:
                looked[y, x] = False
        heat[looked] = 0.0
        blocked = self.beliefs.map.obstacle
        unknown = ~self.beliefs.map.explored & ~looked
        if LOOK_EXPLORE > 0 and heat.sum() > 0 and unknown.any():
            heat = (1 - LOOK_EXPLORE) * heat / heat.sum() + LOOK_EXPLORE * unknown / unknown.sum()
        seen_heat = heat if unseeable is None else np.where(unseeable, 0.0, heat)
        radius = self.body.spec.close_range_cells if small else LOOK_RADIUS_LARGE
        gain = view_gain(seen_heat, blocked, radius)
        for failed in self.failed_looks:
            gain[HEADINGS.index(failed.heading), failed.y, failed.x] = 0.0
        passable = self.beliefs.map.passable(optimistic=True)
        dist = pose_distances(self.pose, passable)
        pose = best_look(gain, dist, LOOK_OFFSET)
        box = self._box_option(heat, boxes, dist) if BOX_OPTIONS else None
        if box is not None:
            box_pose, box_cell, box_utility = box
            look_utility = (
                -1.0
                if pose is None
                else float(gain[HEADINGS.index(pose.heading), pose.y, pose.x])
                / (int(dist[HEADINGS.index(pose.heading), pose.y, pose.x]) + LOOK_OFFSET)
            )
            if box_utility > look_utility:
                self.box_look = box_pose
                return box_pose, box_cell
        if pose is None:
            return None
        covered = cone_cells(pose, blocked, radius)
        focus = max(covered, key=lambda c: (seen_heat[c[1], c[0]], c))
        # The share this look shows of the heat still to be checked: what any look could
        # show, plus the closed containers' (shown by no look, checked by opening them:
        # while they hold heat, looks elsewhere are no reason to give up). Heat deep in
        # a wall, which no look reaches and nothing can check, is not counted.
        inside = {c for cells in boxes.values() for c in cells}
        checkable = in_view(dist >= 0, blocked, radius)
        for x, y in inside:
            checkable[y, x] = True
        total = float(seen_heat[checkable].sum())
        shown = sum(float(seen_heat[y, x]) for x, y in covered if (x, y) not in inside)
        self.look_share = shown / total if total > 0 else 0.0
        return pose, focus

    def _unseeable(self, looked: np.ndarray, boxes: dict[str, list[Cell]]) -> np.ndarray:
        """The cells no look gains from: those ``looked`` at already, and the closed
        ``boxes``' cells but for what lies on top (a dresser's drawers share its cells)."""
        out = looked.copy()
        surfaces = self.beliefs.surface_cells()
        for cells in boxes.values():
            for x, y in cells:
                out[y, x] |= (x, y) not in surfaces
        return out

    def _closed_boxes(self, cls: str) -> dict[str, list[Cell]]:
        """The closed containers (seen closed, not yet opened in vain for ``cls``) and
        their known cells."""
        emptied = self.beliefs.emptied_for(cls)
        return {
            oid: cells
            for oid, ocls in self.beliefs.closed_containers()
            if ocls != cls and oid not in emptied
            if (cells := self.beliefs.known_cells(oid))
        }

    def _box_option(
        self, heat: np.ndarray, boxes: dict[str, list[Cell]], dist: np.ndarray
    ) -> tuple[GridPose, Cell, float] | None:
        """The closed container whose heat (summed over its cells) per action is the
        most: the walk to a pose facing it in reach, plus OPEN_COST (open and close it);
        (that pose, its likeliest cell, the utility), or None when none holds heat."""
        best: tuple[float, GridPose, Cell] | None = None
        passable = self.beliefs.map.passable(optimistic=False)  # one map for every box
        for _oid, cells in sorted(boxes.items()):
            mass = float(sum(heat[y, x] for x, y in cells))
            if mass <= 0:
                continue
            steps = [
                (int(dist[HEADINGS.index(p.heading), p.y, p.x]), p)
                for p in facing_poses(cells, passable)
                if dist[HEADINGS.index(p.heading), p.y, p.x] >= 0
            ]
            if not steps:
                continue
            d, p = min(steps)
            utility = mass / (d + OPEN_COST + LOOK_OFFSET)
            if best is None or utility > best[0]:
                focus = max(cells, key=lambda c: (heat[c[1], c[0]], c))
                best = (utility, p, focus)
        return None if best is None else (best[1], best[2], best[0])

    def _likeliest_spot(
        self, heatmap: np.ndarray, searched: list[Cell], delivered: set[Cell]
    ) -> tuple[Cell, Cell] | None:
        """The whole heatmap against walking cost (``likeliest_per_step``), minus what is
        known not to hold the object: the delivered ones' cells, and the surroundings of
        the spots already searched for it (looked at up close, all around)."""
        heat = heatmap.astype(np.float64).copy()
        for x, y in delivered:
            heat[y, x] = 0.0
        r = SEARCH_RADIUS
        for sx, sy in searched:
            heat[max(0, sy - r) : sy + r + 1, max(0, sx - r) : sx + r + 1] = 0.0
        dist = self._distances_from_here()
        return likeliest_per_step(heat, dist, r, WALK_OFFSET)

    def _oracle_cells(self, cls: str) -> list[Cell]:
        """Ground-truth cells of every instance of ``cls``, nearest first (gt-location)."""
        if self.ground_truth is None:
            raise ValueError("the oracle row needs a ground truth")
        delivered = self.delivered()
        cells = [
            c
            for oid, where in self.ground_truth.instance_cells(cls)
            if oid not in delivered and oid != self.beliefs.holding
            for c in where
        ]
        dist = self._distances_from_here()
        return sorted(set(cells), key=lambda c: (_reach_cost(dist, *c), c))

    def _frontier_order(self) -> list[Cell]:
        """Reachable frontier cells, nearest first (the no-localizer row's exploration)."""
        free = self.beliefs.map.known_free
        dist = path_distances((self.pose.x, self.pose.y), free | self._here_mask())
        cells = [c for c in frontier_cells(free, self.beliefs.map.explored) if dist[c[1], c[0]] > 0]
        return sorted(cells, key=lambda c: (int(dist[c[1], c[0]]), c))

    def _distances_from_here(self) -> np.ndarray:
        """Walking distances from the agent's cell over the optimistic map (-1: none)."""
        passable = self.beliefs.map.passable(optimistic=True)
        return path_distances((self.pose.x, self.pose.y), passable)

    def _here_mask(self) -> np.ndarray:
        mask = np.zeros((self.beliefs.map.height, self.beliefs.map.width), dtype=bool)
        mask[self.pose.y, self.pose.x] = True
        return mask

    def _search_at(self, where: Cell | GridPose, focus: Cell, cls: str) -> None:
        """Walks to (or next to) a cell and looks around, or to a pose and looks from it;
        stops once ``cls`` is seen.

        ``focus`` is the likeliest cell in view there: when it belongs to a closed
        container, the search ends standing at that container."""
        cell = (where.x, where.y) if isinstance(where, GridPose) else where
        self.beliefs.note_searched(cls, cell)
        shows = "" if self.look_share is None else f", shows {self.look_share:.0%} of the heat left"
        here = (self.pose.x, self.pose.y)
        self.note(f"search {cls} at {where} (likeliest {focus}) from {here}{shows}")
        x, y = cell
        before = len(self.beliefs.instances(cls))

        def found() -> bool:
            return len(self.beliefs.instances(cls)) > before

        def goals() -> set[GridPose]:
            passable = self.beliefs.map.passable(optimistic=True)
            if passable[y, x]:
                return {GridPose(x, y, h) for h in DELTAS}
            near = set()
            for h, (dx, dy) in DELTAS.items():
                sx, sy = x - dx, y - dy
                if 0 <= sx < passable.shape[1] and 0 <= sy < passable.shape[0] and passable[sy, sx]:
                    near.add(GridPose(sx, sy, h))
            return near

        if isinstance(where, GridPose):
            if not self.walk(lambda: {where}, stop=found) and not found():
                self.failed_looks.add(where)
            elif affords(cls, Cap.PICKUP):
                radius = self.body.spec.close_range_cells
                for cx, cy in cone_cells(where, self.beliefs.map.obstacle, radius):
                    self.covered[cy, cx] = True
        else:
            self.walk(goals, stop=found)
            for _ in range(3):  # the other three headings
                if found():
                    return
                self.act("RotateRight")
        if found():
            return
        # Pointed into a closed container (the fridge the localizer, or the oracle, put
        # the apple in): stand at it and let the completer decide to open it.
        box = self._closed_container_at(focus, cls) if affords(cls, Cap.PICKUP) else None
        chosen_for_box = not (BOX_OPTIONS and isinstance(where, GridPose)) or where == self.box_look
        if box is not None and not chosen_for_box:
            # The look's likeliest cell turned out to be a closed container: it competes
            # with the next looks as every closed container does (``_box_option``).
            box = None
        if box is not None and self.approach(box):
            self._at_closed_container(cls, box)

    def _at_closed_container(self, cls: str, box: str) -> None:
        """Standing at the closed ``box`` that may hold the ``cls`` looked for: the
        completer decides to open it (``AtClosedContainer``), but for a lid. A box's lid is
        no sub-goal in the wire's vocabulary (ALFRED's expert never opens a box, so the
        completer plans no OpenObject Box and reads a box as open), so the executor lifts
        it, as it does to put into the box, and looks in; handed to the completer, the
        box was read as open and the pickup sent the search back to it until the asks ran
        out (GridHome valid_seen 10, 52, 78, 190)."""
        if not affords(self.class_of(box), Cap.LID):
            raise AtClosedContainer(cls, box)
        if self.act("OpenObject", box):
            self.note(f"lifted the lid of {box} to look for the {cls}")
            self.report(Action.OPEN, box)

    def _closed_container_at(self, cell: Cell, cls: str) -> str | None:
        """The closed, seen container (not yet opened in vain for ``cls``) at ``cell``."""
        if not self.beliefs.map.explored[cell[1], cell[0]]:
            return None
        emptied = self.beliefs.emptied_for(cls)
        for oid, ocls in self.beliefs.closed_containers_at(cell):
            if ocls != cls and oid not in emptied:
                return oid
        return None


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


def _room(room_type: str | None) -> RoomType | None:
    if room_type is None:
        return None
    try:
        return RoomType(room_type)
    except ValueError:
        return None
