"""Multimodal object localizer: where an object not yet seen probably is.

The service builds one ``Localizer`` in its lifespan with ``build_localizer`` and calls
``localize`` (CPU-bound, off the event loop) per request. Typed errors, all ``LocalizerError``:
``PriorsUnavailableError`` and ``ModelUnavailableError`` (the asked-for model cannot run here:
503), ``TargetUnknownError`` (a baseline needs a target class the request does not name: 422).
"""

from thinkbot.models.localizer.base import Localizer, LocalizerConfig
from thinkbot.models.localizer.common import (
    LocalizerError,
    ModelUnavailableError,
    PriorsUnavailableError,
    TargetUnknownError,
)
from thinkbot.models.localizer.factory import build_localizer

__all__ = [
    "Localizer",
    "LocalizerConfig",
    "LocalizerError",
    "ModelUnavailableError",
    "PriorsUnavailableError",
    "TargetUnknownError",
    "build_localizer",
]
