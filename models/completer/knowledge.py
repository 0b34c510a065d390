"""The ``knowledge`` backend: a deterministic thought-chain reasoner (the default completer).

The reasoning lives in ``thinkbot.models.completer.reasoner``, built from skills; this
module wraps it as a backend: the same request gives the same plan, with no network and no
model, so it is also the guard's fallback for LLM answers.
"""

from __future__ import annotations

import time

from thinkbot.client.schema import CompleteRequest, CompleteResponse
from thinkbot.models.completer.base import InProcessCompleter
from thinkbot.models.completer.reasoner import KnowledgeReasoner


class KnowledgeCompleter(InProcessCompleter):
    """The default completer; also the guard's fallback for LLM answers."""

    name = "knowledge"

    def __init__(self) -> None:
        self.reasoner = KnowledgeReasoner()

    def answer(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        chain, subgoals = self.reasoner.plan(request)
        return CompleteResponse(
            thought_chain=chain,
            subgoals=subgoals,
            backend=self.name,
            latency_ms=(time.perf_counter() - start) * 1000,
        )
