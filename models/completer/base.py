"""The completer interface and its configuration (no FastAPI here: the service nests these)."""

from __future__ import annotations

from typing import Protocol

from pydantic import BaseModel, Field, SecretStr

from thinkbot.client.schema import CompleterBackend, CompleteRequest, CompleteResponse


class LLMConfig(BaseModel):
    """An OpenAI-compatible chat endpoint, or the in-process model (``local`` backend)."""

    base_url: str | None = Field(
        default=None, description="e.g. http://127.0.0.1:8080/v1; the openai backend needs it."
    )
    model: str = "SmolLM2-135M-Instruct"
    api_key: SecretStr | None = None
    timeout_s: float = Field(default=20.0, gt=0)
    temperature: float = Field(default=0.0, ge=0, le=2)
    max_tokens: int = Field(default=384, ge=16, le=8192)
    local_model_path: str | None = Field(
        default=None, description="transformers folder or GGUF file; the bundled SmolLM2 if unset."
    )
    parse_hints: bool = Field(
        default=True,
        description=(
            "Tell the model what the step's words state as the parser reads them (what the "
            "guard makes it keep) and show it only examples doing the same action: SmolLM2's "
            "own answer served on 58 of 100 ALFRED steps against 27 (README, LLM backends)."
        ),
    )


class CompleterConfig(BaseModel):
    default_backend: CompleterBackend = CompleterBackend.KNOWLEDGE
    deadline_s: float = Field(
        default=30.0, gt=0, description="No request waits longer on an LLM than this."
    )
    cache_size: int = Field(default=2048, ge=0, description="LRU entries; 0 disables the cache.")


class Completer(Protocol):
    """Answers ``CompleteRequest``s; one instance serves every request (it is stateless)."""

    async def complete(self, request: CompleteRequest) -> CompleteResponse: ...

    async def aclose(self) -> None: ...


def current_step_text(request: CompleteRequest) -> str:
    """The step a request asks about: ``instructions[current_step]``, the last one when the
    index runs past them, and the task sentence itself when there are no instructions."""
    steps = request.instructions or [request.task]
    return steps[min(request.current_step, len(steps) - 1)]


class InProcessCompleter:
    """A completer that answers synchronously in process and holds nothing to close: the
    knowledge reasoner and the ablations. Subclasses give ``answer``; ``complete`` is it."""

    def answer(self, request: CompleteRequest) -> CompleteResponse:
        raise NotImplementedError

    async def complete(self, request: CompleteRequest) -> CompleteResponse:
        return self.answer(request)

    async def aclose(self) -> None:
        return None
