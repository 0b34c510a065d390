"""Episode sources: GridHome's generated splits and real ALFRED trajectories.

Both become ``EvalEpisode``s: an initial GridHome state, the task (ALFRED's pddl_params as
``TaskSpec``), one annotator's instructions (goal plus steps, as ALFRED's ``task_desc`` and
``high_descs``) and the expert's path length.

ALFRED's protocol: every (trajectory, annotation) pair is one episode, and a trajectory the
importer cannot build (or whose expert plan does not replay to the goal in the imported
scene) is still an episode per annotation, a failure with its reason (``skip_reason``).

Path weights are in the agent's own units. The agent acts in GridHome's low actions (a move
is one grid cell, a turn is 90 degrees, no LookUp/LookDown). ALFRED's ``low_actions`` count
0.25 m steps, camera tilts and ALFRED's detours; in an imported scene they are about 2.3
times the grid actions of the same walk, so weighting by them would let any agent "beat the
expert". The expert length of a built ALFRED episode is therefore the number of GridHome
actions in which ALFRED's own expert plan replays in the imported scene (``replay_expert``:
its interactions, in order, with the shortest grid walks between them); for GridHome it is
the length of GridHome's expert plan. Only a trajectory that could not be replayed falls back
to ALFRED's count without LookUp/LookDown: that overstates its weight, which can only lower
the path-weighted scores (its success is 0 either way).
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thinkbot.agent.records import episode_key
from thinkbot.vocabulary import whole_of

ALFRED_ORDER_SEED = 0
INSTRUCTION_MODES = ("full", "goal-only")  # thinkbot.sim.instructions.InstructionMode's values
INSTRUCTIONS_HELP = (
    "GridHome's instruction mode: full, or goal-only (the steps say where to go and what to "
    "take and put; goal states only in the task sentence)."
)
_CAMERA_TILTS = frozenset({"LookUp", "LookDown"})


@dataclass(frozen=True)
class EvalEpisode:
    """One episode: a trajectory (or GridHome seed) with one annotator's words."""

    split: str  # the source, as in the row key: "alfred:valid_seen", "valid_unseen:hard"
    trajectory: str
    annotation: int
    task_type: str
    goal: str
    steps: tuple[str, ...]
    expert_len: int
    hard: bool
    gc_total: int  # ALFRED's goal-condition count for the task
    state: Any = None  # thinkbot.sim.world.State; None when not built
    task: Any = None  # thinkbot.sim.tasks.TaskSpec; None when not built
    skip_reason: str = ""  # why it could not be built; "" when built

    @property
    def key(self) -> str:
        return episode_key(self.split, self.trajectory, self.annotation)

    @property
    def id(self) -> str:
        return self.key

    @property
    def built(self) -> bool:
        return not self.skip_reason


def gridhome_episodes(
    split: str, n: int, *, hard: bool = False, start: int = 0, instructions: str = "full"
) -> Iterator[EvalEpisode]:
    """``n`` deterministic GridHome episodes of ``split`` (its hard subset when ``hard``), each
    with its first annotation; ``instructions`` is ``full`` or ``goal-only``
    (``thinkbot.sim.instructions``)."""
    from thinkbot.sim.instructions import InstructionMode
    from thinkbot.sim.metrics import opens_before_first_pickup
    from thinkbot.sim.splits import SPLITS, make_episode
    from thinkbot.sim.tasks import goal_conditions

    mode = InstructionMode(instructions)
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; GridHome splits are {', '.join(SPLITS)}")
    if n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    label = f"{split}{':hard' if hard else ''}{':goal-only' if instructions != 'full' else ''}"
    for i in range(start, start + n):
        ep = make_episode(split, i, hard=hard, instructions=mode)
        first = ep.annotations[0]
        yield EvalEpisode(
            split=label,
            trajectory=str(ep.id),
            annotation=0,
            task_type=str(ep.task.task_type),
            goal=first.goal,
            steps=tuple(first.steps),
            expert_len=len(ep.plan.low_actions),
            hard=opens_before_first_pickup(a.kind for a in ep.plan.low_actions),
            gc_total=goal_conditions(ep.state, ep.task)[1],
            state=ep.state,
            task=ep.task,
        )


def default_alfred_path(repo_root: Path) -> Path:
    """Where the project keeps ALFRED data: ``../shared/alfred`` beside the checkout."""
    return repo_root.parent / "shared" / "alfred"


def alfred_order(ids: list[str]) -> list[str]:
    """ALFRED's ids sort by task type; a fixed shuffle makes any prefix a mix of all seven."""
    out = sorted(ids)
    random.Random(ALFRED_ORDER_SEED).shuffle(out)
    return out


def _type_of(traj_id: str) -> str:
    """The task type from ALFRED's folder name (``<type>-<object>-...-<scene>/<trial>``)."""
    return traj_id.split("-", 1)[0]


def _sliced_in(traj_id: str) -> bool:
    """Whether ALFRED's folder name names a piece as its object (``...-AppleSliced-...``)."""
    fields = traj_id.split("-")
    return len(fields) > 1 and whole_of(fields[1])[1]


def _trajectory_episodes(source: Any, split: str, traj_id: str) -> list[EvalEpisode]:
    """Every annotation of one trajectory: built episodes, or failures with the reason."""
    from thinkbot.sim.alfred_import import import_trajectory, replay_expert
    from thinkbot.sim.metrics import opens_before_first_pickup
    from thinkbot.sim.tasks import TASK_TYPES, condition_total

    label = f"alfred:{split}"
    try:
        traj = source.trajectory(split, traj_id)
    except (ValueError, KeyError) as exc:  # an unreadable traj_data.json: one failed episode
        task_type = _type_of(traj_id)
        total = condition_total(task_type, _sliced_in(traj_id)) if task_type in TASK_TYPES else 1
        unread = EvalEpisode(
            split=label,
            trajectory=traj_id,
            annotation=0,
            task_type=task_type,
            goal="",
            steps=(),
            expert_len=1,
            hard=False,
            gc_total=total,
            skip_reason=f"read: {exc}",
        )
        return [unread]
    low = [a.api_action for a in traj.low_actions]
    hard = opens_before_first_pickup(low)
    total = (
        condition_total(traj.task_type, traj.pddl_params.object_sliced)
        if traj.task_type in TASK_TYPES
        else 1
    )
    state = task = None
    reason = ""
    expert_len = max(1, sum(kind not in _CAMERA_TILTS for kind in low))
    try:
        imported = import_trajectory(source, traj)
        replay = replay_expert(imported)
    except (ValueError, KeyError) as exc:  # AlfredImportError is a ValueError
        reason = f"import: {exc}"
    else:
        if replay.ok:
            state, task, expert_len = imported.state, imported.task, max(1, replay.steps)
        else:
            reason = f"expert replay: {replay.reason}"
    out = []
    for i, ann in enumerate(traj.annotations or [None]):
        steps = tuple(s for s in (ann.high_descs if ann else []) if s.strip())
        goal = (ann.task_desc.strip() if ann else "") or " ".join(steps)
        why = reason or ("" if goal else "annotation has no words")
        out.append(
            EvalEpisode(
                split=label,
                trajectory=traj_id,
                annotation=i,
                task_type=traj.task_type,
                goal=goal,
                steps=steps,
                expert_len=expert_len,
                hard=hard,
                gc_total=total,
                state=None if why else state,
                task=None if why else task,
                skip_reason=why,
            )
        )
    return out


def alfred_episodes(
    path: Path, split: str, n: int | None = None, *, start: int = 0
) -> Iterator[EvalEpisode]:
    """ALFRED's episodes of ``split``, every annotation of every trajectory, in the fixed
    shuffled trajectory order (annotations of a trajectory together); ``n`` caps the count
    after skipping ``start``. Trajectories that cannot be built come as failed episodes."""
    from thinkbot.sim.alfred import open_alfred

    if n is not None and n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    if not path.exists():
        raise FileNotFoundError(f"no ALFRED data at {path}")
    source = open_alfred(path)
    if split not in source.splits():
        raise ValueError(
            f"ALFRED split {split!r} is not in {path}; it has {', '.join(source.splits())}"
        )
    index = made = 0
    for traj_id in alfred_order(source.trajectory_ids(split)):
        episodes = _trajectory_episodes(source, split, traj_id)
        for ep in episodes:
            if n is not None and made >= n:
                return
            if index >= start:
                made += 1
                yield ep
            index += 1
