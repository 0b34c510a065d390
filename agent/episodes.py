"""Episode sources: GridHome's generated splits and real ALFRED trajectories.

Both become one ``EvalEpisode``: an initial GridHome state, the task (ALFRED's
pddl_params as ``TaskSpec``), the human instructions (goal plus steps, as ALFRED's
``task_desc`` and ``high_descs``) and the expert's path length (for the path-weighted
metrics).
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ALFRED_ORDER_SEED = 0
INSTRUCTION_MODES = ("full", "goal-only")  # thinkbot.sim.instructions.InstructionMode's values
INSTRUCTIONS_HELP = (
    "GridHome's instruction mode: full, or goal-only (the steps say where to go and what to "
    "take and put; goal states only in the task sentence)."
)


@dataclass(frozen=True)
class EvalEpisode:
    id: str
    task_type: str
    state: Any  # thinkbot.sim.world.State
    task: Any  # thinkbot.sim.tasks.TaskSpec
    instructions: tuple[tuple[str, tuple[str, ...]], ...]  # (goal, steps) per annotator
    expert_len: int
    hard: bool = False


def gridhome_episodes(
    split: str, n: int, *, hard: bool = False, start: int = 0, instructions: str = "full"
) -> Iterator[EvalEpisode]:
    """``n`` deterministic GridHome episodes of ``split`` (its hard subset when ``hard``);
    ``instructions`` is ``full`` or ``goal-only`` (``thinkbot.sim.instructions``)."""
    from thinkbot.sim.instructions import InstructionMode
    from thinkbot.sim.splits import SPLITS, make_episode

    mode = InstructionMode(instructions)
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; GridHome splits are {', '.join(SPLITS)}")
    if n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    for i in range(start, start + n):
        ep = make_episode(split, i, hard=hard, instructions=mode)
        yield EvalEpisode(
            id=str(ep.id),
            task_type=str(ep.task.task_type),
            state=ep.state,
            task=ep.task,
            instructions=tuple((a.goal, tuple(a.steps)) for a in ep.annotations),
            expert_len=len(ep.plan.low_actions),
            hard=bool(ep.hard),
        )


def default_alfred_path(repo_root: Path) -> Path:
    """Where the project keeps ALFRED data: ``../shared/alfred`` beside the checkout."""
    return repo_root.parent / "shared" / "alfred"


@dataclass
class AlfredSkips:
    """Trajectories left out, with why (the importer could not build or replay them)."""

    reasons: dict[str, str]


def alfred_episodes(
    path: Path, split: str, n: int, *, start: int = 0, skips: AlfredSkips | None = None
) -> Iterator[EvalEpisode]:
    """``n`` ALFRED trajectories of ``split`` in GridHome scenes built by the importer, with
    the real human instructions. A trajectory is used only when ALFRED's own expert plan
    replays to success in the imported scene (otherwise the scene, not the agent, would
    be judged); the others are recorded in ``skips``."""
    from thinkbot.sim.alfred import open_alfred
    from thinkbot.sim.alfred_import import import_trajectory, replay_expert

    if n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    if not path.exists():
        raise FileNotFoundError(f"no ALFRED data at {path}")
    source = open_alfred(path)
    if split not in source.splits():
        raise ValueError(
            f"ALFRED split {split!r} is not in {path}; it has {', '.join(source.splits())}"
        )
    # ALFRED's ids sort by task type; a fixed shuffle makes any prefix a mix of all seven.
    ids = sorted(source.trajectory_ids(split))
    random.Random(ALFRED_ORDER_SEED).shuffle(ids)
    made = 0
    for traj_id in ids[start:]:
        if made >= n:
            return
        try:
            traj = source.trajectory(split, traj_id)
            ep = import_trajectory(source, traj)
            replay = replay_expert(ep)
        except (ValueError, KeyError) as exc:  # AlfredImportError is a ValueError
            if skips is not None:
                skips.reasons[traj_id] = f"import: {exc}"
            continue
        if not replay.ok:
            if skips is not None:
                skips.reasons[traj_id] = f"expert replay: {replay.reason}"
            continue
        notes = tuple(
            (a.task_desc, tuple(s for s in a.high_descs if s.strip()))
            for a in ep.annotations
            if a.task_desc.strip()
        )
        if not notes:
            if skips is not None:
                skips.reasons[traj_id] = "no annotations"
            continue
        made += 1
        yield EvalEpisode(
            id=str(ep.id),
            task_type=str(traj.task_type),
            state=ep.state,
            task=ep.task,
            instructions=notes,
            expert_len=len(traj.low_actions),
        )
