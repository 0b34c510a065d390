"""Typed service errors and the one place they become RFC 9457 problem+json responses."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from http import HTTPStatus
from typing import Any, ClassVar

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from thinkbot.client.schema import FieldError, Problem, ProblemType

__all__ = [
    "PROBLEM_MEDIA_TYPE",
    "InternalError",
    "MapShapeMismatch",
    "ModelTimeout",
    "ModelUnavailable",
    "NotReady",
    "Overloaded",
    "PayloadTooLarge",
    "ProblemError",
    "Unauthorized",
    "ValidationProblem",
    "install_error_handlers",
    "log_exception",
    "problem_body",
    "problem_responses",
    "request_id_of",
]

PROBLEM_MEDIA_TYPE = "application/problem+json"
_log = logging.getLogger("thinkbot.service")

_TITLES: dict[str, str] = {
    "validation-error": "The request does not match the schema",
    "map-shape-mismatch": "The map data does not match its declared shape or encoding",
    "payload-too-large": "The request exceeds a service limit",
    "unauthorized": "Missing or wrong API key",
    "not-found": "No such route",
    "method-not-allowed": "Method not allowed on this route",
    "not-ready": "The models are not loaded yet",
    "internal-error": "The service failed on this request",
    "bad-request": "The request could not be read",
    "timeout": "A model did not answer in time",
    "model-unavailable": "The requested model is not installed on this server",
    "overloaded": "The service is at capacity; retry after the Retry-After delay",
}


class ProblemError(Exception):
    """An error with a stable slug; raised anywhere, rendered by ``install_error_handlers``."""

    status: ClassVar[int] = 500
    slug: ClassVar[ProblemType] = "internal-error"

    def __init__(
        self,
        detail: str,
        *,
        errors: Sequence[FieldError] | None = None,
        headers: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = list(errors) if errors is not None else None
        self.headers = dict(headers or {})


class ValidationProblem(ProblemError):
    status = 422
    slug = "validation-error"


class MapShapeMismatch(ProblemError):
    status = 422
    slug = "map-shape-mismatch"


class PayloadTooLarge(ProblemError):
    status = 413
    slug = "payload-too-large"


class Unauthorized(ProblemError):
    status = 401
    slug = "unauthorized"


class NotReady(ProblemError):
    status = 503
    slug = "not-ready"


class InternalError(ProblemError):
    status = 500
    slug = "internal-error"


class ModelUnavailable(ProblemError):
    status = 503
    slug = "model-unavailable"


class Overloaded(ProblemError):
    """The model's queue is full (service/backpressure.py); sent with ``Retry-After``."""

    status = 503
    slug = "overloaded"


class ModelTimeout(ProblemError):
    status = 504
    slug = "timeout"


def problem_body(
    status: int,
    slug: ProblemType,
    detail: str,
    request_id: str | None,
    errors: Sequence[FieldError] | None = None,
) -> bytes:
    """The serialized problem document (also used by the ASGI middlewares)."""
    problem = Problem(
        type=slug,
        title=_TITLES.get(slug, HTTPStatus(status).phrase),
        status=status,
        detail=detail,
        request_id=request_id,
        errors=list(errors) if errors is not None else None,
    )
    return problem.model_dump_json(exclude_none=True).encode()


def request_id_of(request: Request) -> str | None:
    state = request.scope.get("state") or {}
    value = state.get("request_id")
    return value if isinstance(value, str) else None


def _response(
    request: Request,
    status: int,
    slug: ProblemType,
    detail: str,
    errors: Sequence[FieldError] | None = None,
    headers: Mapping[str, str] | None = None,
) -> Response:
    body = problem_body(status, slug, detail, request_id_of(request), errors)
    return Response(
        content=body, status_code=status, headers=dict(headers or {}), media_type=PROBLEM_MEDIA_TYPE
    )


def _loc(parts: Sequence[Any]) -> list[str | int]:
    return [p if isinstance(p, int) else str(p) for p in parts]


def _validation_detail(errors: list[FieldError]) -> str:
    first = errors[0]
    where = ".".join(str(p) for p in first.loc) or "body"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{where}: {first.msg}{more}"


async def _on_problem(request: Request, exc: Exception) -> Response:
    if not isinstance(exc, ProblemError):
        raise TypeError(f"handler registered for ProblemError got {type(exc).__name__}")
    return _response(request, exc.status, exc.slug, exc.detail, exc.errors, exc.headers)


async def _on_validation(request: Request, exc: Exception) -> Response:
    if not isinstance(exc, RequestValidationError):
        raise TypeError(f"handler registered for RequestValidationError got {type(exc).__name__}")
    errors = [
        FieldError(loc=_loc(e.get("loc", ())), msg=str(e.get("msg", "")), type=str(e.get("type")))
        for e in exc.errors()
    ]
    if not errors:
        errors = [FieldError(loc=["body"], msg="invalid request", type="value_error")]
    return _response(request, 422, "validation-error", _validation_detail(errors), errors)


_HTTP_SLUGS: dict[int, ProblemType] = {
    400: "bad-request",
    401: "unauthorized",
    404: "not-found",
    405: "method-not-allowed",
    413: "payload-too-large",
    422: "validation-error",
    503: "not-ready",
}


async def _on_http(request: Request, exc: Exception) -> Response:
    if not isinstance(exc, StarletteHTTPException):
        raise TypeError(f"handler registered for HTTPException got {type(exc).__name__}")
    fallback: ProblemType = "internal-error" if exc.status_code >= 500 else "bad-request"
    slug = _HTTP_SLUGS.get(exc.status_code, fallback)
    detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
    if exc.status_code == 404:
        detail = f"no route {request.url.path}; see /openapi.json for the routes"
    elif exc.status_code == 405:
        detail = f"{request.method} is not allowed on {request.url.path}"
    return _response(request, exc.status_code, slug, detail, headers=exc.headers)


def install_error_handlers(app: FastAPI) -> None:
    """Every non-2xx the app raises becomes problem+json. Exceptions nothing handles are
    answered by ``RequestContextMiddleware`` (service/middleware.py) with a 500 problem."""
    app.add_exception_handler(ProblemError, _on_problem)
    app.add_exception_handler(RequestValidationError, _on_validation)
    app.add_exception_handler(StarletteHTTPException, _on_http)


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for a route: each status documented as a problem+json."""
    docs: dict[int | str, dict[str, Any]] = {}
    for status in statuses:
        slugs = [s for s, t in _TITLES.items() if _status_of(s) == status]
        docs[status] = {
            "model": Problem,
            "description": f"{HTTPStatus(status).phrase}: type " + " or ".join(slugs),
            "content": {PROBLEM_MEDIA_TYPE: {}},
        }
    return docs


_SLUG_STATUS: dict[str, int] = {
    "validation-error": 422,
    "map-shape-mismatch": 422,
    "payload-too-large": 413,
    "unauthorized": 401,
    "not-found": 404,
    "method-not-allowed": 405,
    "not-ready": 503,
    "internal-error": 500,
    "bad-request": 400,
    "timeout": 504,
    "model-unavailable": 503,
    "overloaded": 503,
}


def _status_of(slug: str) -> int:
    return _SLUG_STATUS[slug]


def log_exception(request_id: str | None, exc: BaseException) -> None:
    _log.error("request %s failed", request_id, exc_info=exc)
