"""Builds the completer the service holds for its lifetime."""

from __future__ import annotations

import re
import time

from thinkbot.client.schema import (
    Action,
    CompleteRequest,
    CompleteResponse,
    ObjectClass,
    SubGoal,
)
from thinkbot.models.completer.base import Completer, CompleterConfig, LLMConfig

# Stand-in until the knowledge backend lands: the instruction's own sub-goal, nothing
# recovered. Its answers say backend="literal" so nobody mistakes it for ThinkBot.
_VERBS: tuple[tuple[str, Action], ...] = (
    (r"\b(pick|take|grab|get)\b", Action.PICKUP),
    (r"\b(put|place|set|drop)\b", Action.PUT),
    (r"\b(open)\b", Action.OPEN),
    (r"\b(close|shut)\b", Action.CLOSE),
    (r"\b(turn on|switch on)\b", Action.TOGGLE_ON),
    (r"\b(turn off|switch off)\b", Action.TOGGLE_OFF),
    (r"\b(slice|cut)\b", Action.SLICE),
    (r"\b(go|walk|move|head|turn)\b", Action.GOTO),
)
_CLASS_WORDS = {c.value.lower(): c for c in ObjectClass}


class LiteralCompleter:
    async def complete(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        steps = request.instructions or [request.task]
        text = steps[min(request.current_step, len(steps) - 1)]
        lowered = text.lower()
        words = re.findall(r"[a-z]+", lowered.replace(" ", ""))
        found = [c for w, c in _CLASS_WORDS.items() if w in "".join(words)]
        subgoals: list[SubGoal] = []
        for pattern, action in _VERBS:
            if re.search(pattern, lowered) and found:
                subgoals = [SubGoal(action=action, object=found[0], text=text)]
                break
        return CompleteResponse(
            thought_chain="literal stand-in: the step is taken as stated, nothing recovered",
            subgoals=subgoals,
            backend="literal",
            latency_ms=(time.perf_counter() - start) * 1000,
        )

    async def aclose(self) -> None:
        return None


def build_completer(config: CompleterConfig, llm: LLMConfig) -> Completer:
    """The completer for ``config``; backends not built yet are answered by the stand-in."""
    del config, llm
    return LiteralCompleter()
