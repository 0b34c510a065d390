"""Episode sources: GridHome's generated splits, and the episode type every source yields.

Each source gives ``EvalEpisode``s: an initial GridHome state, the task (ALFRED's pddl_params as
``TaskSpec``), one annotator's instructions (goal plus steps, as ALFRED's ``task_desc`` and
``high_descs``) and the expert's path length. Real ALFRED trajectories come from
``thinkbot.cli.alfred_episodes``, which wires ALFRED's importer (``thinkbot.alfred``) to this
type, so the agent does not import the ALFRED package.

Path weights are in the agent's own units: for GridHome the expert length is the length of
GridHome's expert plan (ALFRED's are explained in ``thinkbot.cli.alfred_episodes``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from thinkbot.agent.records import episode_key

INSTRUCTION_MODES = ("full", "goal-only")  # thinkbot.sim.instructions.InstructionMode's values
INSTRUCTIONS_HELP = (
    "GridHome's instruction mode: full, or goal-only (the steps say where to go and what to "
    "take and put; goal states only in the task sentence)."
)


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
