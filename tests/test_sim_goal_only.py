"""GridHome's goal-only instructions: the same episodes, steps that never say the state."""

from __future__ import annotations

import re

from thinkbot.models.completer.goal import Goal
from thinkbot.sim.instructions import InstructionMode
from thinkbot.sim.splits import make_episode

# Words that would give a goal state away inside a step.
_STATE = re.compile(
    r"\b(heat|warm|cook|hot|cool|chill|cold|rinse|wash|clean|slice|cut|turn on|switch)\b", re.I
)
_GOAL_ONLY = InstructionMode.GOAL_ONLY


def test_goal_only_keeps_the_episode_and_is_seeded() -> None:
    for i in range(12):
        full = make_episode("valid_seen", i)
        sparse = make_episode("valid_seen", i, instructions=_GOAL_ONLY)
        assert sparse.state == full.state and sparse.task == full.task
        assert sparse.plan.low_actions == full.plan.low_actions
        assert [len(a.steps) for a in sparse.annotations] == [
            len(a.steps) for a in full.annotations
        ]
        again = make_episode("valid_seen", i, instructions=_GOAL_ONLY)
        assert again.annotations == sparse.annotations


def test_goal_only_steps_leave_the_states_to_the_task_sentence() -> None:
    checked = 0
    for i in range(60):
        ep = make_episode("valid_seen", i, instructions=_GOAL_ONLY)
        changes = ep.task.task_type.startswith(("pick_heat", "pick_cool", "pick_clean"))
        for ann in ep.annotations:
            for step in ann.steps:
                # "a slice of bread" names the piece to take; the slicing itself is not said.
                assert not _STATE.search(step.replace("slice of", "").replace(" slice", "")), step
            if changes:
                assert Goal.of(ann.goal).states, ann.goal
                checked += 1
    assert checked > 0
