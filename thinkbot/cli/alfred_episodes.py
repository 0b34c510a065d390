"""ALFRED's trajectories as the agent's evaluation episodes (``thinkbot eval --alfred``).

They become ``EvalEpisode``s (``thinkbot.agent.episodes``): an initial GridHome state, the task
(ALFRED's pddl_params as ``TaskSpec``), one annotator's instructions (``task_desc`` and
``high_descs``) and the expert's path length. This wiring lives in the CLI so that the agent
imports neither ALFRED's reader nor its importer (``thinkbot.alfred``).

ALFRED's protocol: every (trajectory, annotation) pair is one episode, and a trajectory the
importer cannot build (or whose expert plan does not replay to the goal in the imported
scene) is still an episode per annotation, a failure with its reason (``skip_reason``).

Path weights are in the agent's own units. The agent acts in GridHome's low actions (a move
is one grid cell, a turn is 90 degrees, no LookUp/LookDown). ALFRED's ``low_actions`` count
0.25 m steps, camera tilts and ALFRED's detours; in an imported scene they are about 2.3
times the grid actions of the same walk, so weighting by them would let any agent "beat the
expert". The expert length of a built ALFRED episode is therefore the number of GridHome
actions in which ALFRED's own expert plan replays in the imported scene (``replay_expert``:
its interactions, in order, with the shortest grid walks between them). Only a trajectory
that could not be replayed falls back to ALFRED's count without LookUp/LookDown: that
overstates its weight, which can only lower the path-weighted scores (its success is 0 either
way).
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from thinkbot.agent.episodes import EvalEpisode
from thinkbot.vocabulary import whole_of

ALFRED_ORDER_SEED = 0
_CAMERA_TILTS = frozenset({"LookUp", "LookDown"})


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
    from thinkbot.alfred.importer import import_trajectory, replay_expert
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
    from thinkbot.alfred.reader import open_alfred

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
