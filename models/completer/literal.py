"""The ``literal`` backend: the instruction's own sub-goal, nothing recovered.

This is the no-completer ablation: the step is taken as stated (its first verb applied to
the first object it names), so a closed fridge stays closed unless the human said "open".
It shares the parser with the knowledge backend, so the two differ only in the reasoning.
"""

from __future__ import annotations

import time

from thinkbot.client.schema import Action, CompleteRequest, CompleteResponse, SubGoal
from thinkbot.models.completer.base import InProcessCompleter, current_step_text
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.parser import Verb, parse_step

# The verb the human used -> the one primitive it names. Chains collapse to their core.
_PRIMITIVE: dict[Verb, Action] = {
    Verb.PICKUP: Action.PICKUP,
    Verb.PUT: Action.PUT,
    Verb.OPEN: Action.OPEN,
    Verb.CLOSE: Action.CLOSE,
    Verb.TOGGLE_ON: Action.TOGGLE_ON,
    Verb.TOGGLE_OFF: Action.TOGGLE_OFF,
    Verb.SLICE: Action.SLICE,
    Verb.HEAT: Action.TOGGLE_ON,
    Verb.COOL: Action.PUT,
    Verb.CLEAN: Action.TOGGLE_ON,
    Verb.GOTO: Action.GOTO,
    Verb.CARRY: Action.GOTO,
}
_ORDER = tuple(_PRIMITIVE)


class LiteralCompleter(InProcessCompleter):
    """Answers with at most one sub-goal, never marked recovered."""

    name = "literal"

    def answer(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        text = current_step_text(request)
        step = parse_step(text)
        subgoals: list[SubGoal] = []
        verb = next((v for v in _ORDER if v in step.verbs), None)
        classes = step.classes()
        if verb is not None and classes:
            action = _PRIMITIVE[verb]
            obj = classes[0]
            receptacle = None
            if action is Action.PUT:
                places = [c for c in classes[1:] if has(c, Cap.RECEPTACLE)]
                receptacle = places[-1] if places else None
            subgoals = [SubGoal(action=action, object=obj, receptacle=receptacle, text=text)]
        return CompleteResponse(
            thought_chain=(
                "literal (no-completer ablation): the step is taken as stated, nothing is recovered"
            ),
            subgoals=subgoals,
            backend=self.name,
            latency_ms=(time.perf_counter() - start) * 1000,
        )
