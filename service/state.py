"""The models the app holds for its lifetime, loaded once by the lifespan.

Loading runs in a worker thread while the server already answers: ``/healthz`` says the
process is alive at once and ``/readyz`` says 503 until both models are in memory (the
text encoder and an in-process LLM take seconds to load).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import anyio.to_thread

from thinkbot.models.completer import Completer, build_completer
from thinkbot.models.localizer import Localizer, build_localizer
from thinkbot.service.localize_process import ProcessLocalizer
from thinkbot.service.settings import Settings

__all__ = ["LoadedModels", "ModelHolder"]

_log = logging.getLogger("thinkbot.service")


@dataclass(frozen=True)
class LoadedModels:
    completer: Completer
    localizer: Localizer


class ModelHolder:
    """Owns the models: builds what was not injected, closes what it built."""

    def __init__(
        self, completer: Completer | None = None, localizer: Localizer | None = None
    ) -> None:
        self._injected_completer = completer
        self._injected_localizer = localizer
        self._built_completer: Completer | None = None
        self._built_localizer: Localizer | None = None
        self.models: LoadedModels | None = None
        self._error: str | None = None

    @property
    def error(self) -> str | None:
        """Why the models cannot serve: loading failed, or the localizer process exited."""
        if self._error is None and isinstance(self._built_localizer, ProcessLocalizer):
            return self._built_localizer.failure
        return self._error

    async def load(self, settings: Settings) -> None:
        try:
            completer = self._injected_completer
            if completer is None:
                completer = await anyio.to_thread.run_sync(
                    build_completer, settings.completer, settings.llm
                )
                self._built_completer = completer
            localizer = self._injected_localizer
            if localizer is None and settings.localizer_process:
                process = ProcessLocalizer(
                    settings.localizer, settings.limits, settings.localizer_processes
                )
                self._built_localizer = process
                await process.start()
                localizer = process
            elif localizer is None:
                localizer = await anyio.to_thread.run_sync(build_localizer, settings.localizer)
                self._built_localizer = localizer
        except Exception as exc:  # reported by /readyz and /healthz, not a crash loop
            _log.exception("loading the models failed")
            self._error = f"{type(exc).__name__}: {exc}"
            return
        self.models = LoadedModels(completer=completer, localizer=localizer)
        _log.info("models loaded: %s, %s", type(completer).__name__, type(localizer).__name__)

    async def close(self) -> None:
        self.models = None
        if self._built_completer is not None:
            await self._built_completer.aclose()
            self._built_completer = None
        if isinstance(self._built_localizer, ProcessLocalizer):
            await self._built_localizer.aclose()
        elif self._built_localizer is not None:
            await anyio.to_thread.run_sync(self._built_localizer.close)
        self._built_localizer = None
