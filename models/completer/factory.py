"""Builds the completer the service holds for its lifetime.

``build_completer`` returns one ``ThinkBotCompleter``: it picks the backend per request
(``options.backend``, else ``CompleterConfig.default_backend``), serves repeated requests from
an LRU cache, and builds the LLM backends lazily on first use, so a service configured for
the knowledge backend never needs an LLM.
"""

from __future__ import annotations

import time

from thinkbot.client.schema import (
    CompleterBackend,
    CompleteRequest,
    CompleteResponse,
    Fallback,
)
from thinkbot.models.completer.base import Completer, CompleterConfig, LLMConfig
from thinkbot.models.completer.cache import ResponseCache
from thinkbot.models.completer.knowledge import KnowledgeCompleter
from thinkbot.models.completer.literal import LiteralCompleter
from thinkbot.models.completer.llm import LocalCompleter, OpenAICompleter, Usage
from thinkbot.models.completer.retrieval import ExampleIndex, shared_index
from thinkbot.models.completer.template import TemplateCompleter

__all__ = ["LiteralCompleter", "ThinkBotCompleter", "build_completer"]


class ThinkBotCompleter:
    """Routes each request to its backend, through the cache."""

    def __init__(self, config: CompleterConfig, llm: LLMConfig) -> None:
        self.config = config
        self.llm = llm
        self.knowledge = KnowledgeCompleter()
        self.literal = LiteralCompleter()
        self.template = TemplateCompleter()
        self._openai: OpenAICompleter | None = None
        self._local: LocalCompleter | None = None
        self.cache = ResponseCache(config.cache_size)
        if config.default_backend in (CompleterBackend.OPENAI, CompleterBackend.LOCAL):
            # The service builds this while loading: the example encoder loads now, so the
            # first LLM request does not spend its deadline on it.
            index = self._examples()
            if index is not None:
                index.warm()

    def _examples(self) -> ExampleIndex | None:
        """The ALFRED train example index for the LLM backends' prompts (one per process)."""
        return shared_index()

    def _backend(self, which: CompleterBackend) -> Completer:
        if which is CompleterBackend.KNOWLEDGE:
            return self.knowledge
        if which is CompleterBackend.LITERAL:
            return self.literal
        if which is CompleterBackend.TEMPLATE:
            return self.template
        if which is CompleterBackend.OPENAI:
            if self._openai is None:
                self._openai = OpenAICompleter(
                    self.config, self.llm, self.knowledge, examples=self._examples()
                )
            return self._openai
        if which is CompleterBackend.LOCAL:
            if self._local is None:
                self._local = LocalCompleter(
                    self.config, self.llm, self.knowledge, examples=self._examples()
                )
            return self._local
        raise ValueError(f"unknown completer backend {which!r}")

    def usage(self) -> Usage:
        """LLM token counts over both LLM backends (for the benchmark)."""
        total = Usage()
        for b in (self._openai, self._local):
            if b is not None:
                total.calls += b.usage.calls
                total.prompt_tokens += b.usage.prompt_tokens
                total.completion_tokens += b.usage.completion_tokens
        return total

    async def complete(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        which = CompleterBackend(request.options.backend or self.config.default_backend)
        key = self.cache.key(request, which.value)
        hit = self.cache.get(key)
        if hit is not None:
            return hit.model_copy(
                update={"cached": True, "latency_ms": (time.perf_counter() - start) * 1000}
            )
        if which is CompleterBackend.OPENAI and not self.llm.base_url:
            # Misconfiguration is reported in the answer, not as a 5xx.
            answer = self.knowledge.answer(request)
            return answer.model_copy(
                update={
                    "fallback": Fallback(
                        used=True, reason="openai backend: no LLM base_url configured"
                    )
                }
            )
        response = await self._backend(which).complete(request)
        # Fallbacks are not cached: the LLM may answer the same question next time.
        if not response.fallback.used:
            self.cache.put(key, response)
        return response

    async def aclose(self) -> None:
        for b in (self._openai, self._local):
            if b is not None:
                await b.aclose()


def build_completer(config: CompleterConfig, llm: LLMConfig) -> ThinkBotCompleter:
    """The completer for ``config``: every backend, chosen per request, behind one cache."""
    return ThinkBotCompleter(config, llm)
