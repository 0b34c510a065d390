"""ALFRED's seven task types and their goal conditions, counted as ALFRED's ``env/tasks.py``.

``goal_conditions(state, task)`` returns ``(satisfied, total)``; the task succeeds when all are
satisfied. Containment is direct (the object's ``parent``), as THOR's ``receptacleObjectIds``.
State flags follow ALFRED's env: ``is_hot``/``is_cold``/``is_clean`` record that the object was
in a microwave switched on / a fridge being closed / a basin whose faucet was switched on.
A sliced variant adds one condition (some object of the target class is sliced) and requires the
placed object to be a sliced one. GridHome slicing keeps the object (flag ``is_sliced``) instead of
spawning ``AppleSliced`` pieces, so pick_two has no sliced variant here.
"""

from __future__ import annotations

from dataclasses import dataclass

from thinkbot.sim.perception import visibility
from thinkbot.sim.world import ObjectState, State
from thinkbot.vocabulary import piece_of

TASK_TYPES: tuple[str, ...] = (
    "pick_and_place_simple",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_two_obj_and_place",
    "pick_and_place_with_movable_recep",
)


@dataclass(frozen=True)
class TaskSpec:
    """ALFRED's ``pddl_params``; empty strings mean "not used" as in ALFRED's JSON."""

    task_type: str
    object_target: str
    parent_target: str = ""
    toggle_target: str = ""
    mrecep_target: str = ""
    object_sliced: bool = False

    def __post_init__(self) -> None:
        if self.task_type not in TASK_TYPES:
            raise ValueError(f"unknown task type {self.task_type!r}")
        if not self.object_target:
            raise ValueError("object_target is required")
        needs = {
            "look_at_obj_in_light": ("toggle_target",),
            "pick_and_place_with_movable_recep": ("mrecep_target", "parent_target"),
        }.get(self.task_type, ("parent_target",))
        for name in needs:
            if not getattr(self, name):
                raise ValueError(f"{self.task_type} needs {name}")
        if self.object_sliced and self.task_type == "pick_two_obj_and_place":
            raise ValueError("pick_two_obj_and_place has no sliced variant in GridHome")

    @property
    def name(self) -> str:
        """ALFRED's task folder name: type-object-mrecep-parent (toggle for look_at)."""
        obj = piece_of(self.object_target) if self.object_sliced else self.object_target
        parent = (
            self.toggle_target if self.task_type == "look_at_obj_in_light" else self.parent_target
        )
        return f"{self.task_type}-{obj}-{self.mrecep_target or 'None'}-{parent}"


def _targets(state: State, task: TaskSpec) -> list[ObjectState]:
    return [
        o
        for o in state.objects
        if o.cls == task.object_target and (o.is_sliced or not task.object_sliced)
    ]


def _in_class(state: State, o: ObjectState, cls: str) -> bool:
    return o.parent is not None and state.obj(o.parent).cls == cls


def goal_conditions(state: State, task: TaskSpec) -> tuple[int, int]:
    """(satisfied, total) goal conditions of ``task`` in ``state``, as ALFRED counts them."""
    targets = _targets(state, task)
    s, ts = 0, 0
    if task.object_sliced:
        ts += 1
        if any(o.cls == task.object_target and o.is_sliced for o in state.objects):
            s += 1
    tt = task.task_type
    if tt == "pick_and_place_simple":
        ts += 1
        s += any(_in_class(state, o, task.parent_target) for o in targets)
    elif tt == "look_at_obj_in_light":
        ts += 2
        # ALFRED: some light of the class is on *and visible* from where the agent stands.
        vis = visibility(state.scene, state.agent)
        s += any(
            o.cls == task.toggle_target
            and o.is_on
            and any(c in vis for c in state.cells_of(o.id))
            and not state.hidden(o.id)
            for o in state.objects
        )
        s += state.holding is not None and any(o.id == state.holding for o in targets)
    elif tt in (
        "pick_clean_then_place_in_recep",
        "pick_heat_then_place_in_recep",
        "pick_cool_then_place_in_recep",
    ):
        flag = {
            "pick_clean_then_place_in_recep": "is_clean",
            "pick_heat_then_place_in_recep": "is_hot",
            "pick_cool_then_place_in_recep": "is_cold",
        }[tt]
        ts += 3
        placed = [o for o in targets if _in_class(state, o, task.parent_target)]
        s += bool(placed)
        s += any(getattr(o, flag) for o in targets)
        s += any(getattr(o, flag) for o in placed)
    elif tt == "pick_two_obj_and_place":
        ts += 2
        per_recep: dict[str, int] = {}
        for o in targets:
            if _in_class(state, o, task.parent_target) and o.parent is not None:
                per_recep[o.parent] = per_recep.get(o.parent, 0) + 1
        s += min(max(per_recep.values(), default=0), 2)
    else:  # pick_and_place_with_movable_recep
        ts += 3
        mreceps = [o for o in state.objects if o.cls == task.mrecep_target]
        holding_target = {o.parent for o in targets if o.parent is not None}
        in_parent = {m.id for m in mreceps if _in_class(state, m, task.parent_target)}
        s += any(m.id in holding_target for m in mreceps)
        s += bool(in_parent)
        # ALFRED's third condition is one stack: a movable receptacle that holds a target
        # and sits in a parent (an apple in one bowl and another bowl on the table is not it).
        s += bool(in_parent & holding_target)
    return s, ts


# How many goal conditions each task type has (ALFRED's ``ts`` before the sliced one), so a
# trajectory the importer could not build still counts its conditions as unmet.
CONDITIONS: dict[str, int] = {
    "pick_and_place_simple": 1,
    "look_at_obj_in_light": 2,
    "pick_clean_then_place_in_recep": 3,
    "pick_heat_then_place_in_recep": 3,
    "pick_cool_then_place_in_recep": 3,
    "pick_two_obj_and_place": 2,
    "pick_and_place_with_movable_recep": 3,
}


def condition_total(task_type: str, sliced: bool) -> int:
    """ALFRED's goal-condition count for a task type (sliced variants add one; ALFRED's
    sliced pick-two adds two, counting both pieces)."""
    if task_type not in CONDITIONS:
        raise ValueError(f"unknown task type {task_type!r}")
    extra = (2 if task_type == "pick_two_obj_and_place" else 1) if sliced else 0
    return CONDITIONS[task_type] + extra


def goal_satisfied(state: State, task: TaskSpec) -> bool:
    s, ts = goal_conditions(state, task)
    return s == ts
