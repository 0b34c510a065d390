"""Training and evaluation examples from GridHome: partial maps, a sub-goal text, the truth.

One example = the semantic map a ``MapAccumulator`` has built after some steps of an episode
(along the expert trajectory or a random exploration walk), a sub-goal text naming a target
class in one of several phrasings, and the ground-truth mask of every cell holding that class
now, observed or not. An object inside or on a receptacle counts as its receptacle's cells (the
agent walks to the receptacle), plus its own cell. Maps are stored bit-packed: one snapshot
serves several targets, so a dataset of thousands of examples fits in memory.

Only ``make_dataset("train", ...)`` feeds training; the other splits are for validation and
the benchmark.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from thinkbot.sim.capabilities import CLASSES, MAP_CLASSES
from thinkbot.sim.dynamics import LowAction, step
from thinkbot.sim.mapping import CATEGORIES, MapAccumulator
from thinkbot.sim.perception import observe
from thinkbot.sim.world import State
from thinkbot.vocabulary import LOCALIZER_TRAINING_NAMES, written_names

if TYPE_CHECKING:
    from thinkbot.sim.splits import Episode


def class_phrase(cls: str, rng: random.Random) -> str:
    """A natural noun phrase for ``cls`` ("CounterTop" -> "counter" or "countertop" ...)."""
    options = written_names(cls, LOCALIZER_TRAINING_NAMES)
    return rng.choice(options)


_TEMPLATES: dict[str, tuple[str, ...]] = {
    "GotoLocation": ("Go to the {o}", "Walk to the {o}", "Find the {o}", "Head over to the {o}"),
    "PickupObject": ("Pick up the {o}", "Take the {o}", "Grab the {o}", "Get the {o}"),
    "OpenObject": ("Open the {o}",),
    "CloseObject": ("Close the {o}",),
    "ToggleObjectOn": ("Turn on the {o}", "Switch on the {o}"),
    "ToggleObjectOff": ("Turn off the {o}", "Switch off the {o}"),
    "SliceObject": ("Slice the {o}", "Cut the {o}"),
    "PutObject": ("Put it in the {o}", "Place it on the {o}", "Put the object in the {o}"),
}


def subgoal_text(action: str, cls: str, rng: random.Random) -> str:
    """A sub-goal sentence for ``action`` on ``cls`` in one of several phrasings."""
    templates = _TEMPLATES.get(action, _TEMPLATES["GotoLocation"])
    return rng.choice(templates).format(o=class_phrase(cls, rng))


def plausible_action(cls: str, rng: random.Random) -> str:
    """An action that makes sense on ``cls``, from its capabilities."""
    info = CLASSES.get(cls)
    actions = ["GotoLocation"]
    if info is not None:
        if info.pickupable:
            actions += ["PickupObject", "PickupObject"]
        if info.openable:
            actions.append("OpenObject")
        if info.toggleable:
            actions.append("ToggleObjectOn")
        if info.sliceable:
            actions.append("SliceObject")
        if info.receptacle and info.fixture:
            actions.append("PutObject")
    return rng.choice(actions)


def truth_mask(state: State, cls: str) -> np.ndarray:
    """(H, W) bool: every cell holding ``cls`` in ``state`` (a ``thinkbot.sim.world.State``).

    Fixtures count with all their cells; a movable object with its own cell and the cells of
    the fixture it is (transitively) in or on. A held object is nowhere on the map.
    """
    if not isinstance(state, State):
        raise TypeError(f"expected a GridHome State, got {type(state).__name__}")
    scene = state.scene
    mask = np.zeros((scene.height, scene.width), dtype=bool)
    for o in state.objects:
        if o.cls != cls or o.id == state.holding:
            continue
        cells: list[tuple[int, int]] = list(state.cells_of(o.id))
        parent, held = o.parent, False
        while parent is not None:
            if parent == state.holding:
                held = True
            p = state.obj(parent)
            if parent in scene.fixture_by_id:
                cells.extend(scene.fixture_by_id[parent].cells)
                break
            parent = p.parent
        if held:
            continue
        for x, y in cells:
            mask[y, x] = True
    return mask


def scene_classes(state: State) -> list[str]:
    """Classes present on the map in ``state`` (not held), in a stable order."""
    present = {o.cls for o in state.objects if o.id != state.holding}
    return [c for c in MAP_CLASSES if c in present]


@dataclass
class Snapshot:
    """A bit-packed (C, H, W) map plus the agent cell it was taken at."""

    bits: np.ndarray  # uint8 packbits of the (C, H, W) {0,1} grid
    shape: tuple[int, int, int]
    agent: tuple[int, int]

    @classmethod
    def pack(cls, grid: np.ndarray, agent: tuple[int, int]) -> Snapshot:
        shape = (int(grid.shape[0]), int(grid.shape[1]), int(grid.shape[2]))
        return cls(np.packbits(grid.astype(bool).ravel()), shape, agent)

    def grid(self) -> np.ndarray:
        """(C, H, W) float32 in {0, 1}."""
        n = self.shape[0] * self.shape[1] * self.shape[2]
        return np.unpackbits(self.bits, count=n).reshape(self.shape).astype(np.float32)


@dataclass
class Example:
    snapshot: int  # index into Dataset.snapshots
    text: str
    target: str
    truth: np.ndarray  # packbits of the (H, W) bool mask
    source: str  # "expert" or "explore"

    def truth_mask(self, shape: tuple[int, int]) -> np.ndarray:
        return np.unpackbits(self.truth, count=shape[0] * shape[1]).reshape(shape).astype(bool)


@dataclass
class Dataset:
    categories: list[str]
    snapshots: list[Snapshot] = field(default_factory=list)
    examples: list[Example] = field(default_factory=list)

    def item(self, i: int) -> tuple[np.ndarray, str, np.ndarray, Example]:
        """(grid (C, H, W) float32, text, truth (H, W) bool, example) of example ``i``."""
        ex = self.examples[i]
        snap = self.snapshots[ex.snapshot]
        return snap.grid(), ex.text, ex.truth_mask(snap.shape[1:]), ex

    def texts(self) -> list[str]:
        return sorted({e.text for e in self.examples})

    def __len__(self) -> int:
        return len(self.examples)


def explore_actions(rng: random.Random, n: int) -> list[LowAction]:
    """A random exploration walk: mostly forward, turning at random (and when blocked)."""
    out = []
    for _ in range(n):
        r = rng.random()
        kind = "MoveAhead" if r < 0.65 else "RotateLeft" if r < 0.825 else "RotateRight"
        out.append(LowAction(kind))
    return out


def rollout_maps(
    state: State,
    actions: Iterable[LowAction],
    take_at: set[int],
    on_snapshot: Callable[[State, np.ndarray, tuple[int, int]], None],
    turn_when_blocked: bool = False,
) -> None:
    """Steps ``actions`` from ``state``, mapping every observation; calls back at ``take_at``.

    Time t = number of actions taken; t = 0 is the first observation.
    """
    acc = MapAccumulator(state.scene.width, state.scene.height)
    acc.update(observe(state))
    last = max(take_at) if take_at else -1
    if 0 in take_at:
        on_snapshot(state, acc.grid, state.agent.cell)
    for t, action in enumerate(actions, start=1):
        if t > last:
            break
        new_state, result = step(state, action)
        if turn_when_blocked and not result.success and action.kind == "MoveAhead":
            # Blocked while exploring: turn instead, so the walk keeps discovering.
            new_state, _ = step(state, LowAction("RotateRight"))
        state = new_state
        acc.update(observe(state))
        if t in take_at:
            on_snapshot(state, acc.grid, state.agent.cell)


def snapshot_examples(
    dataset: Dataset,
    state: State,
    grid: np.ndarray,
    agent: tuple[int, int],
    source: str,
    plan_targets: list[tuple[str, str]],
    rng: random.Random,
    targets_per_snapshot: int = 4,
) -> None:
    """Adds one map snapshot and its examples: up to two of the task's own (action, class)
    targets, the rest other classes present in the scene."""
    snap_index = len(dataset.snapshots)
    dataset.snapshots.append(Snapshot.pack(grid, agent))
    present = scene_classes(state)
    picks: list[tuple[str, str]] = []
    for action, cls in rng.sample(plan_targets, min(2, len(plan_targets))):
        picks.append((action, cls))
    others = [c for c in present if c not in {c for _, c in picks}]
    for cls in rng.sample(others, min(len(others), targets_per_snapshot - len(picks))):
        picks.append((plausible_action(cls, rng), cls))
    for action, cls in picks:
        mask = truth_mask(state, cls)
        if not mask.any():
            continue
        dataset.examples.append(
            Example(
                snap_index,
                subgoal_text(action, cls, rng),
                cls,
                np.packbits(mask.ravel()),
                source,
            )
        )


def episode_examples(
    dataset: Dataset,
    episode: Episode,
    rng: random.Random,
    snapshots_per_rollout: int = 2,
    targets_per_snapshot: int = 4,
    explore_steps: int = 80,
) -> None:
    """Adds examples from one GridHome episode: snapshots along both rollouts, several targets."""
    state, plan = episode.state, episode.plan
    plan_targets: list[tuple[str, str]] = []
    for sub in plan.subgoals:
        if sub.action == "PutObject" and sub.receptacle_cls:
            plan_targets.append(("PutObject", sub.receptacle_cls))  # localize where it goes
        else:
            plan_targets.append((sub.action, sub.object_cls))

    def add(s: State, grid: np.ndarray, agent: tuple[int, int], source: str) -> None:
        snapshot_examples(dataset, s, grid, agent, source, plan_targets, rng, targets_per_snapshot)

    expert = list(plan.low_actions)
    if expert:
        times = set(rng.sample(range(len(expert) + 1), min(snapshots_per_rollout, len(expert) + 1)))
        rollout_maps(state, expert, times, lambda s, g, a: add(s, g, a, "expert"))
    times = set(rng.sample(range(explore_steps + 1), snapshots_per_rollout))
    walk = explore_actions(rng, explore_steps)
    rollout_maps(state, walk, times, lambda s, g, a: add(s, g, a, "explore"), True)


def make_dataset(
    split: str,
    n_episodes: int,
    seed: int = 0,
    start: int = 0,
    progress: Callable[[int], None] | None = None,
) -> Dataset:
    """Examples from GridHome episodes ``start .. start + n_episodes - 1`` of ``split``."""
    from thinkbot.sim.splits import SPLITS, make_episode

    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; one of {', '.join(SPLITS)}")
    dataset = Dataset(categories=list(CATEGORIES))
    for i in range(start, start + n_episodes):
        rng = random.Random(f"{seed}:{split}:{i}")
        episode_examples(dataset, make_episode(split, i), rng)
        if progress is not None:
            progress(i - start + 1)
    return dataset


def alfred_train_dataset(
    path: str,
    n_trajectories: int,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    explore_steps: int = 60,
) -> Dataset:
    """Examples from ALFRED **train** trajectories' scenes as GridHome imports them.

    Real floor plans with ALFRED's own object placements. Per trajectory: the map after a
    full turn at the start pose (what an episode starts from) and one along a random
    exploration walk; targets are the task's object and receptacles plus other classes of
    the scene. A seeded sample spreads the ``n_trajectories`` over the split's task types.
    """
    from thinkbot.alfred.importer import import_trajectory
    from thinkbot.alfred.reader import open_alfred

    source = open_alfred(path)
    dataset = Dataset(categories=list(CATEGORIES))
    ids = sorted(source.trajectory_ids("train"))
    random.Random(f"{seed}:alfred-train").shuffle(ids)
    made = 0
    for traj_id in ids:
        if made >= n_trajectories:
            break
        try:
            traj = source.trajectory("train", traj_id)
            state = import_trajectory(source, traj).state
        except (ValueError, KeyError):  # the importer cannot build every scene
            continue
        rng = random.Random(f"{seed}:alfred:{traj_id}")
        pp = traj.pddl_params
        targets = [("PickupObject", pp.object_target)]
        if pp.parent_target:
            targets.append(("PutObject", pp.parent_target))
        if pp.mrecep_target:
            targets.append(("PickupObject", pp.mrecep_target))
        if pp.toggle_target:
            targets.append(("ToggleObjectOn", pp.toggle_target))
        targets = [(a, c) for a, c in targets if c in CATEGORIES]
        turn = [LowAction("RotateRight")] * 4
        walk = turn + explore_actions(rng, explore_steps)
        times = {4, rng.randrange(5, len(walk) + 1)}

        def add(s: State, grid: np.ndarray, agent: tuple[int, int]) -> None:
            snapshot_examples(dataset, s, grid, agent, "alfred", targets, rng)  # noqa: B023

        rollout_maps(state, walk, times, add, True)
        made += 1
        if progress is not None:
            progress(made)
    return dataset


def merge(a: Dataset, b: Dataset) -> Dataset:
    """One dataset holding both (same channels); ``b``'s snapshot indices are shifted."""
    if a.categories != b.categories:
        raise ValueError("datasets with different channels cannot be merged")
    shift = len(a.snapshots)
    out = Dataset(categories=list(a.categories), snapshots=a.snapshots + b.snapshots)
    out.examples = a.examples + [
        Example(e.snapshot + shift, e.text, e.target, e.truth, e.source) for e in b.examples
    ]
    return out
