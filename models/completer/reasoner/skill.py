"""A skill, the rungs that choose it, and the one table that holds them all.

A skill is one thing a step can ask for (take, put, heat, ...). It says three things:

- ``rungs()``: which readings of a step mean it (the words that state it), each with a
  rank: the table asks every skill's rungs from the lowest rank up and the first that
  applies picks its skill (rungs of one rank in table order), so the dispatcher is a loop
  that never grows;
- ``stand_before()``: where to stand before it, asked when the step before it is a walk;
- ``plan()``: the sub-goals it plans, with the thoughts that explain them.

Each gets the step as a ``Turn`` (the step, the progress before it, the step after) and
the walk before it as a ``Walk``. An ``ApplianceSkill`` brings the goal object to a state
in an appliance found by capability (heat: ``Cap.HEATER``); the table also asks these
whether a step does its state now, and the put skill asks them to recover a state the goal
wants and no step did.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.goal import APPLIANCE_FOR, Goal, GoalState
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.parser import ParsedStep, Verb, parse_step
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.naming import SHELF, receptacles_named
from thinkbot.models.completer.reasoner.progress import Progress


@dataclass(frozen=True, slots=True)
class Turn:
    """The step a skill plans, the progress before it and the step after it."""

    step: ParsedStep
    progress: Progress
    nxt: ParsedStep | None = None


@dataclass(frozen=True, slots=True)
class Walk:
    """A walk step that asks the skill of the step after it (``then``) where it ends."""

    step: ParsedStep
    progress: Progress
    then: ParsedStep
    named: list[ObjectClass]  # the receptacles the walk names, places first


@dataclass(frozen=True, slots=True)
class StepFacts:
    """What a rung reads to decide whether the step means its skill."""

    step: ParsedStep
    progress: Progress
    goal: Goal
    chained: ApplianceSkill | None  # the state the step brings the held object to now
    nxt: ParsedStep | None = None  # the step after it, when the planner knows it

    @property
    def holding(self) -> ObjectClass | None:
        return self.progress.holding

    def says(self, verb: Verb) -> bool:
        return verb in self.step.verbs


@dataclass(frozen=True, slots=True)
class StateCue:
    """What an appliance skill reads to tell whether a step does its state now."""

    step: ParsedStep
    progress: Progress
    goal_words: tuple[str, ...]  # the task sentence's
    place: ObjectClass | None  # the fixed receptacle the step names first


@dataclass(frozen=True, slots=True)
class Rung:
    """One reading of a step that means a skill; lower ranks are asked first."""

    rank: int
    reading: str  # what the step is taken to say, for a person reading the ladder
    applies: Callable[[StepFacts], bool]


class Skill(ABC):
    """One thing a step can ask for; see the module docstring."""

    verb: Verb  # the verb it plans (the thought chain says the next step "will <verb>")
    asks: str  # the request in the thought chain's words: "pick something up"

    def rungs(self) -> tuple[Rung, ...]:
        """The readings of a step that mean this skill."""
        return ()

    @abstractmethod
    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        """Adds the sub-goals of ``turn.step`` to ``draft``."""

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        """Where ``walk`` ends when the step after it means this skill; by default the
        first receptacle the walk names."""
        return walk.named[0] if walk.named else None


class ApplianceSkill(Skill):
    """A state reached in an appliance (heated in a heater, ...): see the module docstring."""

    state: GoalState
    goal_stems: tuple[str, ...]  # task-sentence stems that want the state ("chill", "cold")

    def __init__(self) -> None:
        self.asks = f"{self.verb.value} what I hold"  # "heat what I hold"

    @property
    def cap(self) -> Cap:
        """What its appliance can do (the goal's table: heated -> ``Cap.HEATER``)."""
        return APPLIANCE_FOR[self.state]

    @property
    def gerund(self) -> str:
        return f"{self.verb.value.capitalize()}ing"

    def rungs(self) -> tuple[Rung, ...]:
        return (
            Rung(
                20,
                f"it does the {self.state.value} state now, by its verb or with a put or open",
                lambda f: (
                    f.chained is self
                    and (f.says(self.verb) or f.says(Verb.PUT) or f.says(Verb.OPEN))
                ),
            ),
            Rung(120, f"it does the {self.state.value} state now", lambda f: f.chained is self),
        )

    @abstractmethod
    def does_now(self, cue: StateCue) -> bool:
        """Whether the step brings the held object to the state now."""

    @abstractmethod
    def reached(self, progress: Progress, held: ObjectClass) -> bool:
        """Whether the held object already has the state."""

    @abstractmethod
    def recover(self, draft: PlanDraft, held: ObjectClass, progress: Progress) -> Progress:
        """Plans the state nobody stated, standing at this skill's appliance; returns the
        progress after."""

    def stated_in(self, step: ParsedStep) -> bool:
        """Whether ``step`` does the state itself: its verb, or the appliance named."""
        return self.verb in step.verbs or any(has(c, self.cap) for c in step.classes())

    def appliance_for(self, draft: PlanDraft, walk: Walk) -> ObjectClass:
        """The appliance the step after ``walk`` uses."""
        return draft.seen.with_cap(self.cap)

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        appliance = self.appliance_for(draft, walk)
        draft.think(f"{self.gerund} is done in the {appliance.value}.")
        return appliance


class RoundTripSkill(ApplianceSkill):
    """A state reached inside a closed appliance, the way ALFRED's expert heats and cools:
    open, put in, close, (switch on and off), open, take it back, close."""

    switched: bool  # switched on and off with the object inside (a heater, not a cooler)
    chain_words: str  # the chain in the thought chain's words; "{obj}" is the held object

    @abstractmethod
    def with_state(self, progress: Progress) -> Progress:
        """``progress`` with the state reached."""

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        obj = turn.progress.holding
        if obj is None:
            return
        appliance = draft.seen.with_cap(self.cap)
        chain = self.chain_words.format(obj=obj.value)
        draft.think(f"{self.gerund} means the {appliance.value}: {chain}.")
        said = turn.step.verbs
        # The state's own verb ("heat it", "chill it") states the switch when there is
        # one, else the put.
        by_verb = self.verb in said
        dest = draft.goal.destination
        if (
            turn.nxt is None
            and Verb.PUT in said
            and not said & {self.verb, Verb.PICKUP}
            and (dest is None or appliance in dest)
        ):
            # The last step puts it in the appliance the task ends at: it is delivered
            # there, not taken back out.
            draft.think(f"This is the last step: the {obj.value} stays in the {appliance.value}.")
            if turn.progress.is_closed(appliance):
                draft.add(Action.OPEN, appliance, stated=Verb.OPEN in said)
            draft.add(Action.PUT, obj, appliance, stated=True)
            draft.add(Action.CLOSE, appliance, stated=Verb.CLOSE in said)
            return
        through_appliance(
            draft,
            turn.progress,
            turn.step,
            obj,
            appliance,
            put_said=Verb.PUT in said or (by_verb and not self.switched),
            switch_said=(by_verb or Verb.TOGGLE_ON in said) if self.switched else None,
        )

    def recover(self, draft: PlanDraft, held: ObjectClass, progress: Progress) -> Progress:
        appliance = progress.at
        if appliance is None:
            raise ValueError("recover() is planned standing at the appliance")
        switch = False if self.switched else None
        nothing_said = parse_step("")
        through_appliance(
            draft, progress, nothing_said, held, appliance, put_said=False, switch_said=switch
        )
        return self.with_state(
            replace(
                progress,
                open_now=progress.open_now - {appliance},
                closed_once=progress.closed_once | {appliance},
            )
        )


def through_appliance(
    draft: PlanDraft,
    progress: Progress,
    step: ParsedStep,
    obj: ObjectClass,
    appliance: ObjectClass,
    *,
    put_said: bool,
    switch_said: bool | None,
) -> None:
    """ALFRED's expert heats and cools alike: open, put in, close, (switch on and off
    when ``switch_said`` is not None), open, take it back, close."""
    said = step.verbs
    if progress.is_closed(appliance):
        draft.add(Action.OPEN, appliance, stated=Verb.OPEN in said)
    draft.add(Action.PUT, obj, appliance, stated=put_said)
    draft.add(Action.CLOSE, appliance, stated=Verb.CLOSE in said)
    if switch_said is not None:
        draft.add(Action.TOGGLE_ON, appliance, stated=switch_said)
        draft.add(Action.TOGGLE_OFF, appliance, stated=Verb.TOGGLE_OFF in said)
    draft.add(Action.OPEN, appliance, stated=False)
    draft.add(Action.PICKUP, obj, stated=Verb.PICKUP in said, cell=draft.seen.cell(appliance))
    draft.add(Action.CLOSE, appliance, stated=False)


class SkillBook:
    """The skill table: every skill, and the ladder of their rungs by rank."""

    def __init__(self, skills: Sequence[Skill]) -> None:
        self.skills = tuple(skills)
        rungs = [(rung, skill) for skill in self.skills for rung in skill.rungs()]
        # Rungs of one rank are asked in table order (sorted is stable): the appliance
        # skills share theirs, as at most one of them is the state a step does now.
        self.ladder = tuple(sorted(rungs, key=lambda pair: pair[0].rank))
        self.transformations = tuple(s for s in self.skills if isinstance(s, ApplianceSkill))

    def choose(
        self, step: ParsedStep, progress: Progress, goal: Goal, nxt: ParsedStep | None = None
    ) -> Skill:
        """The skill ``step`` asks for: the first rung up the ladder that applies."""
        facts = StepFacts(step, progress, goal, self.chained(step, progress, goal), nxt)
        for rung, skill in self.ladder:
            if rung.applies(facts):
                return skill
        raise ValueError("no rung applies to the step: the skill table needs a catch-all rung")

    def chained(self, step: ParsedStep, progress: Progress, goal: Goal) -> ApplianceSkill | None:
        """The state the step brings the held object to now, if any (in table order)."""
        held = progress.holding
        if held is None:
            return None
        knife_goal = any(w in goal.parsed.words for w in ("knife", "knives"))
        if has(held, Cap.KNIFE) and Verb.CLEAN not in step.verbs and not knife_goal:
            return None  # a slicing task's knife is put down anywhere, fridge included
        places = [c for _, c in receptacles_named(step, held, None) if not has(c, Cap.PICKUP)]
        first = places[0] if places else None
        if first is SHELF and progress.at is not None and has(progress.at, Cap.OPENABLE):
            first = progress.at  # "put the apple on the top shelf" standing at the fridge
        cue = StateCue(step, progress, goal.parsed.words, first)
        for skill in self.transformations:
            if skill.does_now(cue):
                return skill
        return None
