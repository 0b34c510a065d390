"""POST /localize, the logic: limits, map decoding, the localizer call, answer checks.

No FastAPI here; ``routes.py`` is the thin HTTP layer. The localizer is CPU-bound, so
``run_localize`` is synchronous and the route runs it in a worker thread.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from thinkbot.client.maps import MapDecodeError, decode_map
from thinkbot.client.schema import FieldError, LocalizeRequest, LocalizeResponse
from thinkbot.models.localizer import Localizer
from thinkbot.models.localizer.common import (
    ModelUnavailableError,
    PriorsUnavailableError,
    TargetUnknownError,
    every_answer,
    make_response,
)
from thinkbot.service.errors import (
    InternalError,
    MapShapeMismatch,
    ModelUnavailable,
    PayloadTooLarge,
    ProblemError,
    ValidationProblem,
)
from thinkbot.service.settings import Limits

__all__ = [
    "answer_heatmap",
    "check_localize_request",
    "decode_request_map",
    "run_localize",
    "run_localize_many",
]

_log = logging.getLogger("thinkbot.service")


def check_localize_request(request: LocalizeRequest, limits: Limits) -> None:
    """Limits (413) before anything is decoded, then consistency (422)."""
    m = request.map
    checks = (
        ("map.height", m.height, limits.max_map_height, "MAX_MAP_HEIGHT"),
        ("map.width", m.width, limits.max_map_width, "MAX_MAP_WIDTH"),
        ("map.categories", len(m.categories), limits.max_map_channels, "MAX_MAP_CHANNELS"),
        ("text", len(request.text), limits.max_text_chars, "MAX_TEXT_CHARS"),
        ("instruction", len(request.instruction or ""), limits.max_text_chars, "MAX_TEXT_CHARS"),
    )
    for where, size, limit, env in checks:
        if size > limit:
            raise PayloadTooLarge(
                f"{where} is {size}; the limit is {limit} (THINKBOT_LIMITS__{env})"
            )
    if request.agent is not None and (request.agent.x >= m.width or request.agent.y >= m.height):
        msg = (
            f"agent is at (x={request.agent.x}, y={request.agent.y}), outside the "
            f"{m.width}x{m.height} map (x < width, y < height)"
        )
        raise ValidationProblem(
            msg, errors=[FieldError(loc=["body", "agent"], msg=msg, type="out_of_range")]
        )


def decode_request_map(request: LocalizeRequest) -> np.ndarray:
    """The map as float32 (C, H, W); a mismatch is a 422 ``map-shape-mismatch``."""
    try:
        return decode_map(request.map)
    except MapDecodeError as exc:
        raise MapShapeMismatch(
            f"map: {exc}",
            errors=[FieldError(loc=["body", "map", "data"], msg=str(exc), type="map_shape")],
        ) from exc


def _check_answer(response: object, h: int, w: int) -> LocalizeResponse:
    if not isinstance(response, LocalizeResponse):
        raise InternalError(
            f"the localizer returned a {type(response).__name__}, not a LocalizeResponse"
        )
    if (response.heatmap.height, response.heatmap.width) != (h, w):
        raise InternalError(
            f"the localizer returned a {response.heatmap.height}x{response.heatmap.width} "
            f"heatmap for a {h}x{w} map"
        )
    for cell in (response.best, *response.top_k):
        if not (0 <= cell.x < w and 0 <= cell.y < h):
            raise InternalError(f"the localizer scored cell ({cell.x}, {cell.y}) off the map")
    if not response.model:
        raise InternalError("the localizer's answer names no model")
    return response


def _problem(exc: Exception) -> ProblemError:
    """The problem a localizer's exception is for the client."""
    if isinstance(exc, ModelUnavailableError | PriorsUnavailableError):
        # A valid request for a model this server does not have (weights or priors absent).
        return ModelUnavailable(str(exc))
    if isinstance(exc, TargetUnknownError):
        return ValidationProblem(
            str(exc), errors=[FieldError(loc=["body", "target"], msg=str(exc), type="target")]
        )
    _log.error("the localizer failed", exc_info=exc)
    return InternalError(f"the localizer failed ({type(exc).__name__})")


def run_localize(
    localizer: Localizer, request: LocalizeRequest, limits: Limits
) -> LocalizeResponse:
    """Checks, decodes and localizes; a failing localizer becomes a 500 problem."""
    check_localize_request(request, limits)
    return _localize_decoded(localizer, request, decode_request_map(request))


def _localize_decoded(
    localizer: Localizer, request: LocalizeRequest, grid: np.ndarray
) -> LocalizeResponse:
    try:
        # No autograd bookkeeping on the serving path; inference_mode is per thread.
        with torch.inference_mode():
            response = localizer.localize(request, grid)
    except Exception as exc:
        raise _problem(exc) from exc
    return _check_answer(response, request.map.height, request.map.width)


def answer_heatmap(
    heat: np.ndarray, request: LocalizeRequest, model: str, start: float
) -> LocalizeResponse:
    """The answer a network's ``localize`` builds from its heatmap (peaks, uncertainty,
    encoding), checked as ``run_localize`` checks it: for a heatmap the localizer's own
    process computed (``localize_process``), the problems are those of ``run_localize``."""
    try:
        response = make_response(heat, request, model, start)
    except Exception as exc:
        raise _problem(exc) from exc
    return _check_answer(response, request.map.height, request.map.width)


def run_localize_many(
    localizer: Localizer, requests: list[LocalizeRequest], limits: Limits
) -> list[LocalizeResponse | ProblemError]:
    """``run_localize`` for several requests at once, each with its own answer or problem.

    A localizer with ``localize_many`` (``ThinkBotLocalizer``) answers the valid ones in
    one call, the network stacking their maps (each answer the bits it gets alone); any
    other answers them one by one.
    """
    out: list[LocalizeResponse | ProblemError | None] = [None] * len(requests)
    ready: list[tuple[int, np.ndarray]] = []
    for i, request in enumerate(requests):
        try:
            check_localize_request(request, limits)
            ready.append((i, decode_request_map(request)))
        except ProblemError as exc:
            out[i] = exc
    many = getattr(localizer, "localize_many", None)
    if many is None or len(ready) == 1:
        for i, grid in ready:
            try:
                out[i] = _localize_decoded(localizer, requests[i], grid)
            except ProblemError as exc:
                out[i] = exc
    elif ready:
        try:
            with torch.inference_mode():
                answers = many([requests[i] for i, _ in ready], [g for _, g in ready])
        except Exception as exc:  # the call itself failed: every request gets it
            answers = [exc] * len(ready)
        for (i, _), answer in zip(ready, answers, strict=True):
            request = requests[i]
            try:
                if isinstance(answer, Exception):
                    raise _problem(answer) from answer
                out[i] = _check_answer(answer, request.map.height, request.map.width)
            except ProblemError as exc:
                out[i] = exc
    return every_answer(out)
