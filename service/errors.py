"""Typed service errors and the one place they become RFC 9457 problem+json responses."""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from http import HTTPStatus
from typing import Any, ClassVar, TypeVar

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
_E = TypeVar("_E", bound=Exception)

# Every problem type the service sends: its HTTP status and its title. The one table the
# exceptions, the HTTP fallbacks and the OpenAPI ``responses`` all read.
_PROBLEMS: dict[ProblemType, tuple[int, str]] = {
    "validation-error": (422, "The request does not match the schema"),
    "map-shape-mismatch": (422, "The map data does not match its declared shape or encoding"),
    "payload-too-large": (413, "The request exceeds a service limit"),
    "unauthorized": (401, "Missing or wrong API key"),
    "not-found": (404, "No such route"),
    "method-not-allowed": (405, "Method not allowed on this route"),
    "not-ready": (503, "The models are not loaded yet"),
    "internal-error": (500, "The service failed on this request"),
    "bad-request": (400, "The request could not be read"),
    "timeout": (504, "A model did not answer in time"),
    "model-unavailable": (503, "The requested model is not installed on this server"),
    "overloaded": (503, "The service is at capacity; retry after the Retry-After delay"),
}


class ProblemError(Exception):
    """An error with a stable slug; raised anywhere, rendered by ``install_error_handlers``.

    A subclass names its slug in its header (``class NotReady(ProblemError, slug="not-ready")``,
    so none can be declared without one); its ``status`` is the slug's row of ``_PROBLEMS``.
    """

    status: ClassVar[int] = 500
    slug: ClassVar[ProblemType] = "internal-error"

    def __init_subclass__(cls, *, slug: ProblemType) -> None:
        super().__init_subclass__()
        cls.slug = slug
        cls.status = _PROBLEMS[slug][0]

    def __init__(
        self,
        detail: str,
        *,
        errors: Sequence[FieldError] | None = None,
        headers: Mapping[str, str] | None = None,
        retry_after_ms: int | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = list(errors) if errors is not None else None
        self.headers = dict(headers or {})
        self.retry_after_ms = retry_after_ms  # the body's copy of a Retry-After-Ms header


class ValidationProblem(ProblemError, slug="validation-error"):
    """The request parsed but breaks a rule the schema cannot say (422)."""


class MapShapeMismatch(ProblemError, slug="map-shape-mismatch"):
    """The map's data does not decode to its declared shape (422)."""


class PayloadTooLarge(ProblemError, slug="payload-too-large"):
    """Past one of the service's limits: body, map size, text, list (413)."""


class Unauthorized(ProblemError, slug="unauthorized"):
    """The API key is missing or wrong (401)."""


class NotReady(ProblemError, slug="not-ready"):
    """The models are still loading, or loading them failed (503)."""


class InternalError(ProblemError, slug="internal-error"):
    """The service failed on a valid request: a model raised, or answered off contract (500)."""


class ModelUnavailable(ProblemError, slug="model-unavailable"):
    """The asked-for model is not installed here (503)."""


class Overloaded(ProblemError, slug="overloaded"):
    """The model's queue is full (service/backpressure.py); sent with ``Retry-After``,
    ``Retry-After-Ms`` and the body's ``retry_after_ms`` (503)."""


class ModelTimeout(ProblemError, slug="timeout"):
    """A model did not answer within its deadline (504)."""


def problem_body(
    status: int,
    slug: ProblemType,
    detail: str,
    request_id: str | None,
    errors: Sequence[FieldError] | None = None,
    retry_after_ms: int | None = None,
) -> bytes:
    """The serialized problem document (also used by the ASGI middlewares)."""
    problem = Problem(
        type=slug,
        title=_PROBLEMS[slug][1],
        status=status,
        detail=detail,
        request_id=request_id,
        errors=list(errors) if errors is not None else None,
        retry_after_ms=retry_after_ms,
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
    retry_after_ms: int | None = None,
) -> Response:
    body = problem_body(status, slug, detail, request_id_of(request), errors, retry_after_ms)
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


def _on_problem(request: Request, exc: ProblemError) -> Response:
    return _response(
        request, exc.status, exc.slug, exc.detail, exc.errors, exc.headers, exc.retry_after_ms
    )


def _on_validation(request: Request, exc: RequestValidationError) -> Response:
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


def _on_http(request: Request, exc: StarletteHTTPException) -> Response:
    fallback: ProblemType = "internal-error" if exc.status_code >= 500 else "bad-request"
    slug = _HTTP_SLUGS.get(exc.status_code, fallback)
    detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
    if exc.status_code == 404:
        detail = f"no route {request.url.path}; see /openapi.json for the routes"
    elif exc.status_code == 405:
        detail = f"{request.method} is not allowed on {request.url.path}"
    return _response(request, exc.status_code, slug, detail, headers=exc.headers)


def _handle(app: FastAPI, kind: type[_E], render: Callable[[Request, _E], Response]) -> None:
    """Registers ``render`` for ``kind``. Starlette types a handler's exception as any
    ``Exception``, so the check that it got a ``kind`` is made here, once for all three."""

    async def handler(request: Request, exc: Exception) -> Response:
        if not isinstance(exc, kind):
            raise TypeError(f"handler registered for {kind.__name__} got {type(exc).__name__}")
        return render(request, exc)

    app.add_exception_handler(kind, handler)


def install_error_handlers(app: FastAPI) -> None:
    """Every non-2xx the app raises becomes problem+json. Exceptions nothing handles are
    answered by ``RequestContextMiddleware`` (service/middleware.py) with a 500 problem."""
    _handle(app, ProblemError, _on_problem)
    _handle(app, RequestValidationError, _on_validation)
    _handle(app, StarletteHTTPException, _on_http)


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for a route: each status documented as a problem+json."""
    docs: dict[int | str, dict[str, Any]] = {}
    for status in statuses:
        slugs = [slug for slug, (of, _) in _PROBLEMS.items() if of == status]
        docs[status] = {
            "model": Problem,
            "description": f"{HTTPStatus(status).phrase}: type " + " or ".join(slugs),
            "content": {PROBLEM_MEDIA_TYPE: {}},
        }
        if status == 503:
            docs[status]["headers"] = _RETRY_HEADERS
    return docs


# The 503s' hints, documented so that a generated client can honour them.
_RETRY_HEADERS: dict[str, Any] = {
    "Retry-After": {
        "description": "Seconds to wait before retrying (`overloaded`, and `not-ready` while "
        "the models load); whole seconds, rounded up.",
        "schema": {"type": "integer", "minimum": 0},
    },
    "Retry-After-Ms": {
        "description": "With `overloaded`: the same hint in milliseconds (as the body's "
        "`retry_after_ms`); a client that reads it should prefer it to `Retry-After`.",
        "schema": {"type": "integer", "minimum": 0},
    },
}


def log_exception(request_id: str | None, exc: BaseException) -> None:
    _log.error("request %s failed", request_id, exc_info=exc)
