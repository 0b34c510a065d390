"""POST /complete, the logic: limits, the completer call, and what the answer must be.

No FastAPI here; ``routes.py`` is the thin HTTP layer.
"""

from __future__ import annotations

import asyncio
import logging

from thinkbot.client.schema import CompleteRequest, CompleteResponse, FieldError
from thinkbot.models.completer import Completer
from thinkbot.service.errors import (
    InternalError,
    ModelTimeout,
    PayloadTooLarge,
    ValidationProblem,
)
from thinkbot.service.settings import Limits

__all__ = ["check_complete_request", "run_complete"]

_log = logging.getLogger("thinkbot.service")

# The completer keeps its own deadline (and falls back when an LLM is slow); this margin
# over it is the service's last guard against a backend that hangs anyway.
DEADLINE_GRACE_S = 1.0


def _check_text(where: str, text: str, limits: Limits) -> None:
    if len(text) > limits.max_text_chars:
        raise PayloadTooLarge(
            f"{where} holds {len(text)} characters; the limit is {limits.max_text_chars} "
            "(THINKBOT_LIMITS__MAX_TEXT_CHARS)"
        )


def _check_list(where: str, size: int, limits: Limits) -> None:
    if size > limits.max_list_items:
        raise PayloadTooLarge(
            f"{where} holds {size} items; the limit is {limits.max_list_items} "
            "(THINKBOT_LIMITS__MAX_LIST_ITEMS)"
        )


def check_complete_request(request: CompleteRequest, limits: Limits) -> None:
    """Raises ``PayloadTooLarge`` (413) past a limit, ``ValidationProblem`` (422) when the
    request is well-formed but inconsistent."""
    _check_text("task", request.task, limits)
    _check_list("instructions", len(request.instructions), limits)
    _check_list("completed", len(request.completed), limits)
    _check_list("observed", len(request.observed), limits)
    _check_list("not_found", len(request.not_found), limits)
    for i, step in enumerate(request.instructions):
        _check_text(f"instructions[{i}]", step, limits)
    for i, done in enumerate(request.completed):
        _check_text(f"completed[{i}].text", done.text, limits)
    if request.instructions and request.current_step >= len(request.instructions):
        msg = (
            f"current_step is {request.current_step} but there are only "
            f"{len(request.instructions)} instructions (indices 0..{len(request.instructions) - 1})"
        )
        raise ValidationProblem(
            msg,
            errors=[FieldError(loc=["body", "current_step"], msg=msg, type="out_of_range")],
        )


async def run_complete(
    completer: Completer, request: CompleteRequest, limits: Limits, deadline_s: float
) -> CompleteResponse:
    """The completer's answer, checked; a failing completer becomes a 500 problem and one
    that does not answer within ``deadline_s`` plus a grace a 504."""
    check_complete_request(request, limits)
    budget = deadline_s + DEADLINE_GRACE_S
    try:
        response = await asyncio.wait_for(completer.complete(request), timeout=budget)
    except TimeoutError as exc:
        _log.error("the completer did not answer within %.1f s", budget)
        raise ModelTimeout(f"the completer did not answer within {budget:g} s") from exc
    except Exception as exc:
        _log.exception("the completer failed")
        raise InternalError(f"the completer failed ({type(exc).__name__})") from exc
    if not isinstance(response, CompleteResponse):
        raise InternalError(
            f"the completer returned a {type(response).__name__}, not a CompleteResponse"
        )
    if not response.backend:
        raise InternalError("the completer's answer names no backend")
    return response
