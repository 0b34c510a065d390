"""The ``template`` backend: the step's stated actions plus the task type's template chains.

This is the paper's "w/o Instruction Completer" row (Table 2), the planner of FILM and
Prompter: the task type, read from the goal text as FILM's language model reads it, brings
its fixed chain of sub-goals (heat: open the microwave, put in, close, switch on and off,
open, take out, close; cool: the same in the fridge without the switch; clean: put in the
sink, run the faucet, take out; slice: take a knife, slice; look in light: switch on the
lamp), and a put into a container the words name opens and closes it, as FILM's
place template does. Everything else comes from the words of the step, every action they
state, in their order.

What it never does is recover a sub-goal the words leave out: no Open of a container the
object might be hidden in (so a hidden object stays hidden), no walk to a place the words
do not name, no guess from the observed objects. That recovery is exactly what the
``knowledge`` completer adds. It shares the parser with the other backends, so the rows
differ only in the reasoning.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from dataclasses import dataclass

from thinkbot.client.schema import Action, CompleteRequest, CompleteResponse, ObjectClass, SubGoal
from thinkbot.models.completer.base import InProcessCompleter, current_step_text
from thinkbot.models.completer.knowledge_base import GOAL_WORDS, SLICED, Cap, has
from thinkbot.models.completer.parser import Mention, ParsedStep, Verb, parse_step, words_of
from thinkbot.models.completer.subgoal_text import subgoal_text

C = ObjectClass
# A step often chains clauses ("pick up the egg and heat it"); each is parsed on its own so
# its verb goes with its own objects.
_CLAUSE_BREAK = re.compile(r"(?:[.;,!?]|\band then\b|\bthen\b|\band\b)", re.I)
_LOOK_WORDS = ("look", "examine", "inspect", "view", "check", "read", "study", "observe")
_SLICE_WORDS = ("slice", "sliced", "cut", "piece", "chop")
_LIGHT_WORDS = ("lamp", "light")
_DEFAULT_HEATER, _DEFAULT_COOLER, _DEFAULT_WASHER = C.Microwave, C.Fridge, C.SinkBasin
_DEFAULT_KNIFE, _FAUCET = C.Knife, C.Faucet


@dataclass(frozen=True, slots=True)
class TaskKind:
    """What the goal text says the task type is (FILM reads the same from the language)."""

    heat: bool
    cool: bool
    clean: bool
    slice: bool
    look: bool

    @classmethod
    def of(cls, goal: str) -> TaskKind:
        words = words_of(goal)
        return cls(
            heat=GOAL_WORDS.says(words, GOAL_WORDS.heat),
            cool=GOAL_WORDS.says(words, GOAL_WORDS.cool),
            clean=GOAL_WORDS.says(words, GOAL_WORDS.clean),
            slice=any(w.startswith(_SLICE_WORDS) for w in words),
            look=any(w.startswith(_LOOK_WORDS) for w in words)
            and any(w.startswith(_LIGHT_WORDS) for w in words),
        )


class _Plan:
    """The sub-goals of one step, and the progress they and the completed ones imply."""

    def __init__(self, completed: list[SubGoal], text: str) -> None:
        self.text = text
        self.out: list[SubGoal] = []
        self.holding: ObjectClass | None = None
        self.last_put: ObjectClass | None = None
        self.at: ObjectClass | None = None  # the last place walked to
        self.heated = self.cooled = self.cleaned = False
        self._chilling = False  # put into a cooler, not closed on since
        self.lit = False
        self.knife = False
        for sg in completed:
            self._track(sg)

    def _track(self, sg: SubGoal) -> None:
        if sg.action is Action.GOTO:
            self.at = sg.object
        elif sg.action is Action.PICKUP:
            self.holding = sg.object
            self.knife = has(sg.object, Cap.KNIFE)
        elif sg.action is Action.PUT:
            self.last_put = sg.object
            self.holding = None
            self.knife = False
            self._chilling = sg.receptacle is not None and has(sg.receptacle, Cap.COOLER)
        elif sg.action is Action.TOGGLE_ON:
            if has(sg.object, Cap.HEATER):
                self.heated = True
            if sg.object is _FAUCET:
                self.cleaned = True
            if has(sg.object, Cap.LIGHT):
                self.lit = True
        elif sg.action is Action.CLOSE and has(sg.object, Cap.COOLER):
            self.cooled = self.cooled or self._chilling

    def add(self, action: Action, obj: ObjectClass, receptacle: ObjectClass | None = None) -> None:
        text = subgoal_text(action, obj, receptacle)
        sg = SubGoal(action=action, object=obj, receptacle=receptacle, text=text)
        self.out.append(sg)
        self._track(sg)

    # -- the task type's chains ------------------------------------------------------------

    def take(self, obj: ObjectClass) -> None:
        if self.holding is not obj:
            self.add(Action.PICKUP, obj)

    def put_in(self, obj: ObjectClass, recep: ObjectClass) -> None:
        """FILM's place template: a container that opens is opened and closed around it."""
        closes = has(recep, Cap.OPENABLE) and not has(recep, Cap.STARTS_OPEN)
        if closes:
            self.add(Action.OPEN, recep)
        self.add(Action.PUT, obj, recep)
        if closes:
            self.add(Action.CLOSE, recep)

    def take_out(self, obj: ObjectClass, appliance: ObjectClass) -> None:
        """Back out of a closed appliance: open it, pick the object up, close it again."""
        self.add(Action.OPEN, appliance)
        self.add(Action.PICKUP, obj)
        self.add(Action.CLOSE, appliance)

    def heat(self, obj: ObjectClass, heater: ObjectClass) -> None:
        self.take(obj)
        self.put_in(obj, heater)
        self.add(Action.TOGGLE_ON, heater)
        self.add(Action.TOGGLE_OFF, heater)
        self.take_out(obj, heater)

    def cool(self, obj: ObjectClass, cooler: ObjectClass) -> None:
        self.take(obj)
        self.put_in(obj, cooler)
        self.take_out(obj, cooler)

    def clean(self, obj: ObjectClass, washer: ObjectClass) -> None:
        self.take(obj)
        self.add(Action.PUT, obj, washer)
        self.add(Action.TOGGLE_ON, _FAUCET)
        self.add(Action.TOGGLE_OFF, _FAUCET)
        self.add(Action.PICKUP, obj)

    def slice(self, obj: ObjectClass, knife: ObjectClass) -> None:
        if not self.knife:
            self.add(Action.PICKUP, knife)
        self.add(Action.SLICE, obj)


def _first(mentions: Sequence[Mention], cap: Cap) -> ObjectClass | None:
    for m in mentions:
        for c in m.candidates:
            if has(c, cap):
                return c
    return None


def _last(mentions: Sequence[Mention], cap: Cap) -> ObjectClass | None:
    for m in reversed(mentions):
        for c in m.candidates:
            if has(c, cap):
                return c
    return None


def _sliced(cls: ObjectClass, step: ParsedStep) -> ObjectClass:
    return SLICED.get(cls, cls) if step.mentions_slice else cls


def _clauses(text: str) -> list[str]:
    return [c.strip() for c in _CLAUSE_BREAK.split(text) if c.strip()]


def _clause(plan: _Plan, text: str, kind: TaskKind) -> None:
    """Adds the sub-goals one clause states (with the task type's chains)."""
    step = parse_step(text)
    verbs = step.verbs
    before = len(plan.out)
    places = [m for m in step.mentions if not m.landmark]
    things = [m for m in places if not m.inside]
    obj = _first(things, Cap.PICKUP)
    if obj is not None:
        obj = _sliced(obj, step)
    recep = _last([m for m in places if obj not in m.candidates], Cap.RECEPTACLE)
    it = obj or plan.holding or plan.last_put  # "heat it": what is in hand or just put down
    if it is not None:
        if Verb.HEAT in verbs and not plan.heated:
            plan.heat(it, _first(places, Cap.HEATER) or _DEFAULT_HEATER)
            return
        if Verb.COOL in verbs and not plan.cooled:
            plan.cool(it, _first(places, Cap.COOLER) or _DEFAULT_COOLER)
            return
        if Verb.CLEAN in verbs and not plan.cleaned:
            plan.clean(it, _first(places, Cap.WASHER) or _DEFAULT_WASHER)
            return
    if Verb.SLICE in verbs:
        target = _first(things, Cap.SLICEABLE)
        if target is not None:
            plan.slice(target, _first(step.mentions, Cap.KNIFE) or _DEFAULT_KNIFE)
        return
    light = _first(step.mentions, Cap.LIGHT)
    # The look-in-light template: with the object in hand, the lamp named is switched on.
    looking = kind.look and light is not None and not plan.lit and plan.holding is not None
    if Verb.TOGGLE_ON in verbs or looking:
        switch = light or _first(places, Cap.TOGGLE)
        if switch is not None:
            plan.add(Action.TOGGLE_ON, switch)
            return
    if Verb.TOGGLE_OFF in verbs:
        switch = light or _first(places, Cap.TOGGLE)
        if switch is not None:
            plan.add(Action.TOGGLE_OFF, switch)
            return
    if Verb.OPEN in verbs and (target := _first(places, Cap.OPENABLE)) is not None:
        plan.add(Action.OPEN, target)
    taken = obj or (None if Verb.PUT in verbs else plan.last_put)  # "take it out"
    if Verb.PICKUP in verbs and taken is not None:
        plan.take(taken)
    if Verb.PUT in verbs:
        what = plan.holding or obj
        where = recep or (plan.at if plan.at is not None and has(plan.at, Cap.RECEPTACLE) else None)
        if what is not None and where is not None and where is not what:
            if kind.heat and has(where, Cap.HEATER) and not plan.heated:
                plan.heat(what, where)
            elif kind.cool and has(where, Cap.COOLER) and not plan.cooled:
                plan.cool(what, where)
            elif kind.clean and has(where, Cap.WASHER) and not plan.cleaned:
                plan.clean(what, where)
            else:
                plan.put_in(what, where)
    if Verb.CLOSE in verbs and (target := _first(places, Cap.OPENABLE)) is not None:
        plan.add(Action.CLOSE, target)
    if (Verb.GOTO in verbs or Verb.CARRY in verbs) and len(plan.out) == before and places:
        # Only a walk was stated ("go find a set of keys": "set" is no put here). The place
        # named last is where it ends ("walk past the sink to the fridge").
        plan.add(Action.GOTO, places[-1].candidates[0])


class TemplateCompleter(InProcessCompleter):
    """Answers with the step's stated sub-goals and the task type's chains; recovers nothing."""

    name = "template"

    def answer(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        text = current_step_text(request)
        kind = TaskKind.of(request.task)
        plan = _Plan(list(request.completed), text)
        for clause in _clauses(text):
            _clause(plan, clause, kind)
        chains = [n for n in ("heat", "cool", "clean", "slice", "look") if getattr(kind, n)]
        return CompleteResponse(
            thought_chain=(
                "template (no-completer ablation): the step's stated actions"
                + (f" with the {'/'.join(chains)} template" if chains else "")
                + "; no unstated sub-goal is recovered"
            ),
            subgoals=plan.out[: request.options.max_subgoals],
            backend=self.name,
            latency_ms=(time.perf_counter() - start) * 1000,
        )
