"""Deterministic episodes for GridHome's five splits, plus the ``hard`` subset of each.

Seen splits (train, valid_seen, test_seen) draw layouts from one pool of style-A layouts and differ
in tasks, placements and start poses; unseen splits use layout generators never used for training
(style B for valid_unseen, style C for test_unseen; see ``layouts``). Tasks follow ALFRED's own
train distribution of (task type, object, receptacle...) per room type; objects are placed by
``PLACEMENT_PRIORS``. An episode is ``hard`` when every instance of the target starts inside a
closed container (no instruction ever says open); ``hard=True`` builds only such episodes.
Every episode is solved by the expert before it is returned, so the expert solves 100% by
construction (a layout where it cannot is resampled).
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass

from thinkbot.sim.capabilities import (
    ATTACHED_ON,
    CLASSES,
    PLACEMENT_PRIORS,
    ROOM_OBJECTS,
    ROOM_TYPES,
    alfred_statistics,
)
from thinkbot.sim.expert import ExpertError, ExpertPlan, expert_plan
from thinkbot.sim.instructions import Annotation, InstructionMode, write_instructions
from thinkbot.sim.layouts import generate_scene
from thinkbot.sim.scenes import Placement, build_state
from thinkbot.sim.tasks import TASK_TYPES, TaskSpec, goal_satisfied
from thinkbot.sim.world import HEADINGS, Pose, Scene, State

SPLITS: tuple[str, ...] = ("train", "valid_seen", "valid_unseen", "test_seen", "test_unseen")

# (layout style, number of layouts per room type) per split.
LAYOUT_POOLS: dict[str, tuple[str, int]] = {
    "train": ("A", 25),
    "valid_seen": ("A", 25),
    "test_seen": ("A", 25),
    "valid_unseen": ("B", 6),
    "test_unseen": ("C", 6),
}
ROOM_WEIGHTS: dict[str, float] = {
    "kitchen": 0.45,
    "living_room": 0.2,
    "bedroom": 0.2,
    "bathroom": 0.15,
}
# With this probability a target is drawn among closed containers only, on top of what the
# priors give: ALFRED's statistics alone leave too few hidden targets to evaluate on.
HIDDEN_BOOST = 0.2


@dataclass(frozen=True)
class Episode:
    id: str
    split: str
    state: State
    task: TaskSpec
    annotations: list[Annotation]
    plan: ExpertPlan
    hard: bool

    @property
    def expert_len(self) -> int:
        return len(self.plan.low_actions)


def _templates(room: str) -> list[tuple[TaskSpec, int]]:
    out: list[tuple[TaskSpec, int]] = []
    for tt, obj, mrecep, parent, toggle, sliced, count in alfred_statistics()["tasks"].get(
        room, []
    ):
        names = [n for n in (obj, mrecep, parent, toggle) if n]
        if any(n not in CLASSES for n in names) or not CLASSES[obj].pickupable:
            continue
        if sliced and (tt == "pick_two_obj_and_place" or not CLASSES[obj].sliceable):
            continue
        out.append((TaskSpec(tt, obj, parent, toggle, mrecep, bool(sliced)), int(count)))
    return out


def _feasible(task: TaskSpec, scene: Scene) -> bool:
    present = {f.cls for f in scene.fixtures}
    need: set[str] = set()
    if task.parent_target:
        need.add(task.parent_target)
    tt = task.task_type
    if tt == "pick_heat_then_place_in_recep":
        need.add("Microwave")
    elif tt == "pick_cool_then_place_in_recep":
        need.add("Fridge")
    elif tt == "pick_clean_then_place_in_recep":
        need.add("SinkBasin")
    elif tt == "look_at_obj_in_light":
        if task.toggle_target == "DeskLamp":
            if not present & set(ATTACHED_ON["DeskLamp"]):
                return False
        else:
            need.add(task.toggle_target)
    if not need <= present:
        return False
    if task.parent_target:
        held = task.mrecep_target or task.object_target
        if held not in CLASSES[task.parent_target].accepts:
            return False
    return not task.mrecep_target or task.object_target in CLASSES[task.mrecep_target].accepts


class _Placer:
    def __init__(self, scene: Scene, rng: random.Random) -> None:
        self.scene = scene
        self.rng = rng
        self.by_cls: dict[str, list[str]] = {}
        for f in scene.fixtures:
            self.by_cls.setdefault(f.cls, []).append(f.id)
        self.placements: list[Placement] = []

    def place(
        self, cls: str, *, exclude: frozenset[str] = frozenset(), closed: bool = False
    ) -> bool:
        """Places one ``cls`` by the room's prior; ``closed`` keeps to openable receptacles."""
        prior = PLACEMENT_PRIORS[self.scene.room_type].get(cls, ())
        ok = [
            (r, w)
            for r, w in prior
            if r in self.by_cls and r not in exclude and (not closed or CLASSES[r].openable)
        ]
        if not ok:
            ok = [
                (r, 1.0)
                for r in sorted(self.by_cls)
                if cls in CLASSES[r].accepts
                and r not in exclude
                and (not closed or CLASSES[r].openable)
            ]
        if not ok:
            return False
        r = self.rng.choices([r for r, _ in ok], weights=[w for _, w in ok])[0]
        fid = self.rng.choice(self.by_cls[r])
        cell = self.rng.choice(self.scene.fixture_by_id[fid].cells)
        self.placements.append(Placement(cls, fid, cell=cell))
        return True

    def attach(self, cls: str) -> bool:
        hosts = [fid for host in ATTACHED_ON[cls] for fid in self.by_cls.get(host, [])]
        if not hosts:
            return False
        fid = self.rng.choice(sorted(hosts))
        self.placements.append(
            Placement(cls, fid, cell=self.rng.choice(self.scene.fixture_by_id[fid].cells))
        )
        return True


def _populate(
    task: TaskSpec, scene: Scene, rng: random.Random, hard: bool
) -> list[Placement] | None:
    p = _Placer(scene, rng)
    room = scene.room_type
    not_in = frozenset({task.parent_target} - {""})
    n_targets = 2 if task.task_type == "pick_two_obj_and_place" else 1
    if rng.random() < 0.2:
        n_targets += 1
    hide = hard or rng.random() < HIDDEN_BOOST
    for _ in range(n_targets):
        if not p.place(task.object_target, exclude=not_in, closed=hide):
            return None
    if task.mrecep_target:
        for _ in range(rng.choice((1, 1, 2))):
            if not p.place(task.mrecep_target, exclude=not_in):
                return None
    if task.object_sliced:
        knife = rng.choice(("Knife", "Knife", "ButterKnife"))
        if not p.place(knife):
            return None
    if (
        task.task_type == "look_at_obj_in_light"
        and task.toggle_target == "DeskLamp"
        and not p.attach("DeskLamp")
    ):
        return None
    if room in ("living_room", "bedroom") and rng.random() < 0.4:
        p.attach("DeskLamp")
    skip = {task.object_target, task.mrecep_target}
    pool = sorted(ROOM_OBJECTS[room] - skip)
    for _ in range(rng.randint(8, 18)):
        p.place(pool[rng.randrange(len(pool))], closed=rng.random() < 0.3)
    return p.placements


def _is_hard(state: State, task: TaskSpec) -> bool:
    targets = [o for o in state.objects if o.cls == task.object_target]
    return bool(targets) and all(state.hidden(o.id) for o in targets)


def make_episode(
    split: str,
    index: int,
    hard: bool = False,
    task_type: str | None = None,
    instructions: InstructionMode = InstructionMode.FULL,
) -> Episode:
    """The ``index``-th episode of ``split`` (the ``index``-th hard one with ``hard``).

    ``task_type`` restricts the draw to one of ``TASK_TYPES`` (a different, equally
    deterministic sequence of episodes). ``instructions`` picks how much the steps say:
    the goal-only annotations are drawn from their own seed after the episode is built,
    so both modes give the same scenes, tasks and expert plans.
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    if index < 0:
        raise ValueError("index must be >= 0")
    if task_type is not None and task_type not in TASK_TYPES:
        raise ValueError(f"unknown task type {task_type!r}")
    rng = random.Random(f"episode:{split}:{index}:{int(hard)}:{task_type or ''}")
    style, pool = LAYOUT_POOLS[split]
    rooms = list(ROOM_TYPES)
    last_error = ""
    for _attempt in range(200):
        room = rng.choices(rooms, weights=[ROOM_WEIGHTS[r] for r in rooms])[0]
        scene = generate_scene(room, style, rng.randrange(pool))
        templates = [
            (t, n)
            for t, n in _templates(room)
            if (task_type is None or t.task_type == task_type) and _feasible(t, scene)
        ]
        if not templates:
            continue
        task = rng.choices([t for t, _ in templates], weights=[n for _, n in templates])[0]
        placements = _populate(task, scene, rng, hard)
        if placements is None:
            continue
        free = sorted(scene.free)
        start = free[rng.randrange(len(free))]
        state = build_state(scene, Pose(start[0], start[1], rng.choice(HEADINGS)), placements)
        if goal_satisfied(state, task):
            continue
        is_hard = _is_hard(state, task)
        if hard and not is_hard:
            continue
        try:
            plan = expert_plan(state, task)
        except ExpertError as exc:
            last_error = str(exc)
            continue
        annotations = write_instructions(plan, task, state, rng, n=3)
        eid = (
            f"{split}-{index:06d}"
            + ("-hard" if hard else "")
            + (f"-{task_type}" if task_type else "")
        )
        if instructions is not InstructionMode.FULL:
            own = random.Random(f"instructions:{instructions.value}:{eid}")
            annotations = write_instructions(plan, task, state, own, n=3, mode=instructions)
        return Episode(eid, split, state, task, annotations, plan, is_hard)
    raise RuntimeError(f"could not generate {split} episode {index}: {last_error}")


def episodes(
    split: str,
    n: int,
    hard: bool = False,
    start: int = 0,
    task_type: str | None = None,
    instructions: InstructionMode = InstructionMode.FULL,
) -> Iterator[Episode]:
    """Episodes ``start`` .. ``start + n - 1`` of ``split`` (only hard ones with ``hard``)."""
    for i in range(start, start + n):
        yield make_episode(split, i, hard, task_type, instructions)
