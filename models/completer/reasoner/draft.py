"""The plan being written for one step: its sub-goals and the thoughts that led to them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from thinkbot.client.schema import Action, ObjectClass, Point, SubGoal
from thinkbot.models.completer.goal import Goal
from thinkbot.models.completer.parser import ParsedStep
from thinkbot.models.completer.reasoner.progress import Cell
from thinkbot.models.completer.reasoner.seen import SeenObjects
from thinkbot.models.completer.subgoal_text import subgoal_text

if TYPE_CHECKING:
    from thinkbot.models.completer.reasoner.skill import SkillBook


@dataclass(slots=True)
class PlanDraft:
    """Sub-goals with the thought chain that led to them, and what the skills consult:
    the observed objects, the goal, the steps still to come and the skill table."""

    seen: SeenObjects
    goal: Goal
    skills: SkillBook
    later: list[ParsedStep] = field(default_factory=list)  # the steps after this one
    thoughts: list[str] = field(default_factory=list)
    subgoals: list[SubGoal] = field(default_factory=list)
    container_cell: Cell | None = None  # the cell of the container found to hold it
    place_cell: Cell | None = None  # the cell of the receptacle a walk goes back to

    def think(self, line: str) -> None:
        self.thoughts.append(line)

    def add(
        self,
        action: Action,
        obj: ObjectClass,
        receptacle: ObjectClass | None = None,
        *,
        stated: bool,
        near: ObjectClass | None = None,
        cell: Cell | None = None,
    ) -> None:
        """Appends a sub-goal, ``recovered`` unless the step ``stated`` it; its position is
        ``cell``, else where the object (a put's receptacle) is seen, nearest ``near``."""
        where = receptacle if action is Action.PUT and receptacle is not None else obj
        position = Point(x=cell[0], y=cell[1]) if cell else self.seen.position(where, near)
        self.subgoals.append(
            SubGoal(
                action=action,
                object=obj,
                receptacle=receptacle,
                text=subgoal_text(action, obj, receptacle),
                recovered=not stated,
                position=position,
            )
        )
