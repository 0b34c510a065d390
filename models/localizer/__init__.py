"""Multimodal object localizer: where an object not yet seen probably is.

The service builds one ``Localizer`` in its lifespan with ``build_localizer`` and calls
``localize`` (CPU-bound, off the event loop) per request.
"""

from thinkbot.models.localizer.base import Localizer, LocalizerConfig
from thinkbot.models.localizer.factory import build_localizer

__all__ = ["Localizer", "LocalizerConfig", "build_localizer"]
