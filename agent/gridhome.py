"""GridHome's implementation of the embodiment protocol, and its evaluation tools.

``GridHomeBody`` wraps a GridHome ``State``: it steps the simulator's pure dynamics,
turns ``perception.observe`` into the protocol's ``Observation`` (the open / on / sliced
state of what is in view; never hot, cold or clean, which a camera cannot see), and
answers the sensor model with GridHome's visibility test. ``GridHomeTruth`` is the
gt-location row's oracle. ``run_in_gridhome`` runs one episode and scores the final state
with ALFRED's goal conditions.

This is the agent's one module, besides episode construction and evaluation, that reads
the simulator's state (``tests/test_package_imports.py`` holds the allowlist).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from thinkbot.agent.embodiment import (
    ActionResult,
    BodySpec,
    Cell,
    Observation,
    SeenCell,
    SeenObject,
)
from thinkbot.agent.navigation import GridPose
from thinkbot.agent.trace import NO_OBSERVER, EpisodeObserver
from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.dynamics import LowAction, step
from thinkbot.sim.perception import (
    INTERACT_RANGE_CELLS,
    SMALL_RANGE_CELLS,
    observe,
    visibility,
)
from thinkbot.sim.world import Pose, Scene, State

if TYPE_CHECKING:
    from thinkbot.agent.executor import EpisodeRun, Executor


def _protocol_cells(scene: Scene, pose: Pose, cells: tuple[Any, ...]) -> tuple[SeenCell, ...]:
    """The protocol's cells in view from ``pose``; cached per scene like the simulator's own
    view tables, since the cells in view depend on the pose alone."""
    key = ("protocol-cells", pose.x, pose.y, pose.heading)
    hit = scene.cache.get(key)
    if hit is None:
        hit = tuple(SeenCell(c.x, c.y, c.kind, c.cls, c.object_id) for c in cells)
        scene.cache[key] = hit
    return hit


class GridHomeBody:
    """A GridHome episode as an ``Embodiment``; ``state`` is the world's truth, for scoring."""

    def __init__(self, state: State) -> None:
        self.state = state
        scene = state.scene
        self._spec = BodySpec(
            map_width=scene.width,
            map_height=scene.height,
            reach_cells=INTERACT_RANGE_CELLS,
            close_range_cells=SMALL_RANGE_CELLS,
            room=scene.room_type,
        )

    @property
    def spec(self) -> BodySpec:
        return self._spec

    def observe(self) -> Observation:
        raw = observe(self.state)
        pose = raw.pose
        objects = tuple(
            SeenObject(
                o.id,
                o.cls,
                o.x,
                o.y,
                o.parent,
                is_open=o.is_open if CLASSES[o.cls].openable else None,
                is_on=o.is_on if CLASSES[o.cls].toggleable else None,
                is_sliced=o.is_sliced if CLASSES[o.cls].sliceable else None,
            )
            for o in raw.objects
        )
        return Observation(
            GridPose(pose.x, pose.y, pose.heading),
            _protocol_cells(self.state.scene, pose, raw.cells),
            objects,
            raw.holding,
            raw.holding_cls,
        )

    def act(self, kind: str, object_id: str | None = None) -> ActionResult:
        self.state, result = step(self.state, LowAction(kind, object_id))
        return ActionResult(result.success, result.message)

    def view_from(self, pose: GridPose) -> Mapping[Cell, int]:
        return visibility(self.state.scene, Pose(pose.x, pose.y, pose.heading))

    def world_record(self) -> object:
        return self.state


class GridHomeTruth:
    """The simulator's ground truth for the gt-location row's oracle (an evaluation tool:
    the executor reads it for that row only)."""

    def __init__(self, body: GridHomeBody) -> None:
        self._body = body

    @property
    def state(self) -> State:
        """The simulator's state now (what ``scripts/agent_localize_data.py`` reads the
        localizer's training truth from)."""
        return self._body.state

    def instance_cells(self, cls: str) -> list[tuple[str, tuple[Cell, ...]]]:
        state = self._body.state
        return [(o.id, state.cells_of(o.id)) for o in state.objects if o.cls == cls]


def execute_in_gridhome(
    executor: Executor,
    state: State,
    goal: str,
    steps: list[str],
    *,
    observer: EpisodeObserver = NO_OBSERVER,
) -> tuple[State, EpisodeRun]:
    """Runs the human ``steps`` of ``goal`` from ``state``: the final state and the run."""
    body = GridHomeBody(state)
    run = executor.execute(body, goal, steps, observer=observer, ground_truth=GridHomeTruth(body))
    return body.state, run


def run_in_gridhome(
    executor: Executor,
    state: State,
    task: Any,
    goal: str,
    steps: list[str],
    *,
    observer: EpisodeObserver = NO_OBSERVER,
) -> EpisodeRun:
    """``execute_in_gridhome`` scored against ``task`` (a ``sim.tasks.TaskSpec``) with
    ALFRED's goal conditions."""
    from thinkbot.sim.tasks import goal_conditions

    final, run = execute_in_gridhome(executor, state, goal, steps, observer=observer)
    satisfied, total = goal_conditions(final, task)
    run.success = total > 0 and satisfied >= total
    run.gc_satisfied, run.gc_total = int(satisfied), int(total)
    observer.on_end(run)
    return run
