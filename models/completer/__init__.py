"""Instruction completer: recovers the sub-goals a sparse human instruction leaves out.

The service builds one ``Completer`` in its lifespan with ``build_completer`` and awaits
``complete`` per request.
"""

from thinkbot.models.completer.base import Completer, CompleterConfig, LLMConfig
from thinkbot.models.completer.factory import build_completer

__all__ = ["Completer", "CompleterConfig", "LLMConfig", "build_completer"]
