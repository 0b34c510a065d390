"""Pure ASGI middlewares: request id + metrics + last-resort 500, API key, admission
(backpressure), body limit.

They are plain ASGI (not ``BaseHTTPMiddleware``) so a body over the limit is refused while
it streams in, before FastAPI buffers or parses it, so a request the model's queue cannot
take is refused before its body is read or any route code runs, and so that an exception
escaping a route becomes a problem+json answer instead of a dropped connection.
"""

from __future__ import annotations

import hmac
import re
import time
import uuid
from collections.abc import Iterable, Mapping
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from thinkbot.client.schema import ProblemType
from thinkbot.service.backpressure import AdmissionGate
from thinkbot.service.errors import PROBLEM_MEDIA_TYPE, Overloaded, log_exception, problem_body
from thinkbot.service.metrics import Metrics

__all__ = [
    "AdmissionMiddleware",
    "ApiKeyMiddleware",
    "BodyLimitMiddleware",
    "RequestContextMiddleware",
]

# A caller's id is echoed only when it is short and plain, so it is safe in logs and headers.
_SANE_REQUEST_ID = re.compile(r"[A-Za-z0-9._:\-]{1,128}")


def _request_id(scope: Scope) -> str | None:
    value = scope.get("state", {}).get("request_id")
    return value if isinstance(value, str) else None


async def send_problem(
    scope: Scope,
    send: Send,
    status: int,
    slug: ProblemType,
    detail: str,
    headers: Iterable[tuple[bytes, bytes]] = (),
    retry_after_ms: int | None = None,
) -> None:
    """Answers with a problem+json straight from a middleware."""
    body = problem_body(status, slug, detail, _request_id(scope), retry_after_ms=retry_after_ms)
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                (b"content-length", str(len(body)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class RequestContextMiddleware:
    """Outermost: assigns the request id, stamps ``x-request-id``, records metrics, and turns
    any exception that escaped the app into a 500 problem (the process never goes down)."""

    def __init__(self, app: ASGIApp, metrics: Metrics, known_paths: frozenset[str]) -> None:
        self.app = app
        self.metrics = metrics
        self.known_paths = known_paths

    def _route_label(self, scope: Scope) -> str:
        # The route template, never the raw path: raw paths would make label cardinality
        # unbounded (every 404 probe a new series).
        route = scope.get("route")
        path = getattr(route, "path", None)
        if isinstance(path, str):
            return path
        raw = scope.get("path", "")
        return raw if raw in self.known_paths else "unmatched"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        incoming = None
        for name, value in scope.get("headers", []):
            if name == b"x-request-id":
                incoming = value.decode("latin-1")
                break
        request_id = (
            incoming
            if incoming is not None and _SANE_REQUEST_ID.fullmatch(incoming)
            else uuid.uuid4().hex
        )
        scope.setdefault("state", {})["request_id"] = request_id
        started = time.perf_counter()
        status_holder: dict[str, Any] = {"status": None}

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                status_holder["status"] = message["status"]
                headers = [(k, v) for k, v in message.get("headers", []) if k != b"x-request-id"]
                headers.append((b"x-request-id", request_id.encode()))
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        except Exception as exc:  # a bug in a model or in the service: answer, do not crash
            log_exception(request_id, exc)
            if status_holder["status"] is None:
                await send_problem(
                    scope,
                    send_with_id,
                    500,
                    "internal-error",
                    f"unexpected {type(exc).__name__}; request id {request_id} is in the log",
                )
        finally:
            status = status_holder["status"] or 500
            self.metrics.observe_request(
                self._route_label(scope),
                scope.get("method", ""),
                status,
                time.perf_counter() - started,
            )


class ApiKeyMiddleware:
    """When a key is set, everything but the open probes needs ``Authorization: Bearer <key>``.

    Checked before the body is read, so an unauthenticated caller cannot make the service
    buffer a large body.
    """

    OPEN_PATHS = frozenset({"/healthz", "/readyz"})

    def __init__(self, app: ASGIApp, api_key: str | None) -> None:
        self.app = app
        self.expected = f"Bearer {api_key}".encode() if api_key else None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self.expected is None or scope.get("path") in self.OPEN_PATHS:
            await self.app(scope, receive, send)
            return
        given = b""
        for name, value in scope.get("headers", []):
            if name == b"authorization":
                given = value
                break
        # compare_digest takes the same time wherever the first differing byte is.
        if not hmac.compare_digest(given, self.expected):
            detail = (
                "this service needs an API key: send 'Authorization: Bearer <key>'"
                if not given
                else "the bearer token is not this service's API key"
            )
            await send_problem(
                scope, send, 401, "unauthorized", detail, [(b"www-authenticate", b"Bearer")]
            )
            return
        await self.app(scope, receive, send)


class AdmissionMiddleware:
    """The admission gates (service/backpressure.py) in front of the model routes.

    A ``POST`` to a gated path is admitted or refused here, before its body is read and
    before FastAPI routes it: a refused request is answered at once with 503 ``overloaded``
    and ``Retry-After``, at the cost of a header scan (py-spy of a shedding server at
    concurrency 64: refusing inside the route, after the body, the dependencies and the
    exception handlers, cost about 1 ms of event-loop time and GIL per refusal, taken
    from the forwards the admitted requests wait for). An admitted request is released
    when its response is sent; it teaches the gate the model's pace only when it
    succeeded (a fast 4xx says nothing about the model's cost).
    """

    def __init__(self, app: ASGIApp, gates: Mapping[str, AdmissionGate]) -> None:
        self.app = app
        self.gates = dict(gates)  # path -> the gate of its POST route

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        gate = None
        if scope["type"] == "http" and scope.get("method") == "POST":
            gate = self.gates.get(scope.get("path", ""))
        if gate is None:
            await self.app(scope, receive, send)
            return
        try:
            ticket = gate.admit()
        except Overloaded as exc:
            headers = [(k.encode("latin-1"), v.encode("latin-1")) for k, v in exc.headers.items()]
            await send_problem(
                scope, send, exc.status, exc.slug, exc.detail, headers, exc.retry_after_ms
            )
            return
        status = 0

        async def send_seen(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        ok = False
        try:
            await self.app(scope, receive, send_seen)
            ok = 200 <= status < 400
        finally:
            gate.release(ticket, ok)


class BodyLimitMiddleware:
    """Refuses bodies over ``max_bytes`` with a 413, by ``content-length`` when given and by
    counting streamed bytes otherwise (chunked uploads), before the app sees any of it."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    def _too_large(self, size: str) -> str:
        return (
            f"the body holds {size} bytes; this service accepts at most {self.max_bytes} "
            "(THINKBOT_LIMITS__MAX_BODY_BYTES)"
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    await send_problem(
                        scope, send, 400, "bad-request", "content-length is not a number"
                    )
                    return
                if declared > self.max_bytes:
                    await send_problem(
                        scope, send, 413, "payload-too-large", self._too_large(str(declared))
                    )
                    return
        # Buffer the body (FastAPI reads it whole anyway) while counting, then replay it.
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                # The client went away before sending the body; nothing to answer.
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await send_problem(
                    scope, send, 413, "payload-too-large", self._too_large(f"more than {size - 1}")
                )
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)
