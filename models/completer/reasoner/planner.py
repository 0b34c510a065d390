"""The knowledge reasoner: reads the request, asks the skill table which skill the step
means, and lets that skill plan; everything it knows comes from the request."""

from __future__ import annotations

from thinkbot.client.schema import CompleteRequest, SubGoal
from thinkbot.models.completer.goal import Goal
from thinkbot.models.completer.parser import parse_step
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.seen import SeenObjects
from thinkbot.models.completer.reasoner.skill import SkillBook, Turn
from thinkbot.models.completer.reasoner.skills import SKILLS


class KnowledgeReasoner:
    """Plans one step; pure and deterministic (the same request gives the same plan)."""

    def __init__(self, skills: SkillBook | None = None) -> None:
        self.skills = skills if skills is not None else SkillBook(SKILLS)

    def plan(self, request: CompleteRequest) -> tuple[str, list[SubGoal]]:
        """The thought chain and the sub-goals of the request's current step."""
        steps = request.instructions or [request.task]
        index = min(request.current_step, len(steps) - 1)
        step = parse_step(steps[index])
        nxt = parse_step(steps[index + 1]) if index + 1 < len(steps) else None
        progress = Progress.of(request.completed)
        goal = Goal.of(request.task)
        later = [parse_step(s) for s in steps[index + 1 :]]
        draft = PlanDraft(
            seen=SeenObjects(request.observed, progress, request.not_found),
            goal=goal,
            skills=self.skills,
            later=later,
        )
        draft.think(goal.describe())
        draft.think(f'Current step {index + 1}/{len(steps)}: "{step.text.strip()}".')
        if progress.holding is not None:
            draft.think(f"I am holding the {progress.holding.value}.")
        if progress.at is not None:
            draft.think(f"I am at the {progress.at.value}.")
        skill = self.skills.choose(step, progress, goal, nxt)
        draft.think(f"The step asks me to {skill.asks}.")
        skill.plan(draft, Turn(step, progress, nxt))
        if not draft.subgoals:
            draft.think("I find nothing in this step that I can act on.")
        return " ".join(draft.thoughts), draft.subgoals[: request.options.max_subgoals]
