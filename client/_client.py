"""``ThinkBotClient`` and ``AsyncThinkBotClient``: typed calls over httpx with retries."""

from __future__ import annotations

import asyncio
import os
import random
import time
import uuid
from collections.abc import Mapping
from types import TracebackType
from typing import Protocol, Self, TypeVar

import httpx
from pydantic import BaseModel, ValidationError

from thinkbot.client._errors import (
    APIConnectionError,
    APITimeoutError,
    InvalidResponseError,
    error_for_status,
)
from thinkbot.client._retry import RetryPolicy, retry_delay, should_retry
from thinkbot.client.schema import (
    CompleteRequest,
    CompleteResponse,
    HealthStatus,
    LocalizeRequest,
    LocalizeResponse,
    Problem,
)

__all__ = [
    "DEFAULT_BASE_URL",
    "AsyncHTTPClient",
    "AsyncThinkBotClient",
    "SyncHTTPClient",
    "ThinkBotClient",
]

DEFAULT_BASE_URL = "http://127.0.0.1:8000"
_ResponseT = TypeVar("_ResponseT", bound=BaseModel)


class _HTTPResponse(Protocol):
    """What the client reads from a response: httpx's, or an httpx-compatible one such as
    the response of Starlette's ``TestClient`` (built on the httpx2 fork here)."""

    @property
    def status_code(self) -> int: ...
    @property
    def headers(self) -> Mapping[str, str]: ...
    @property
    def content(self) -> bytes: ...
    @property
    def text(self) -> str: ...
    @property
    def is_success(self) -> bool: ...


class SyncHTTPClient(Protocol):
    def request(
        self, method: str, url: str, *, content: bytes | None = ..., headers: dict[str, str]
    ) -> _HTTPResponse: ...

    def close(self) -> None: ...


class AsyncHTTPClient(Protocol):
    async def request(
        self, method: str, url: str, *, content: bytes | None = ..., headers: dict[str, str]
    ) -> _HTTPResponse: ...

    async def aclose(self) -> None: ...


def _resolve_base_url(base_url: str | None) -> str:
    url = base_url or os.environ.get("THINKBOT_BASE_URL") or DEFAULT_BASE_URL
    if not url.startswith(("http://", "https://")):
        raise ValueError(f"base URL must start with http:// or https://, got {url!r}")
    return url.rstrip("/")


def _headers(api_key: str | None) -> dict[str, str]:
    key = api_key if api_key is not None else os.environ.get("THINKBOT_API_KEY")
    headers = {"accept": "application/json"}
    if key:
        headers["authorization"] = f"Bearer {key}"
    return headers


def _problem(response: _HTTPResponse) -> Problem | None:
    try:
        return Problem.model_validate_json(response.content)
    except ValidationError:
        return None


def _parse(response: _HTTPResponse, model: type[_ResponseT], path: str) -> _ResponseT:
    try:
        return model.model_validate_json(response.content)
    except ValidationError as exc:
        raise InvalidResponseError(
            f"{path} answered {response.status_code} with a body that is "
            f"not a {model.__name__}: {exc}"
        ) from exc


def _raise_for_status(response: _HTTPResponse) -> None:
    if response.is_success:
        return
    raise error_for_status(response.status_code, _problem(response), response.text)


def _wrap_transport(exc: httpx.TransportError, url: str) -> APIConnectionError:
    if isinstance(exc, httpx.TimeoutException):
        return APITimeoutError(f"request to {url} timed out: {exc!r}")
    return APIConnectionError(f"could not reach {url}: {exc!r}")


def _body(request: BaseModel) -> bytes:
    # exclude_unset keeps requests small and lets the server apply its own defaults.
    return request.model_dump_json(exclude_unset=True).encode()


class _Base:
    def __init__(
        self, base_url: str | None, api_key: str | None, retry: RetryPolicy | None, seed: int | None
    ) -> None:
        self.base_url = _resolve_base_url(base_url)
        self._headers = _headers(api_key)
        self.retry = retry if retry is not None else RetryPolicy()
        self._rng = random.Random(seed)

    def _request_headers(self, has_body: bool, request_id: str | None) -> dict[str, str]:
        # One id for every attempt of a call, so retries show up together in the server log.
        headers = {**self._headers, "x-request-id": request_id or uuid.uuid4().hex}
        if has_body:
            headers["content-type"] = "application/json"
        return headers


class ThinkBotClient(_Base):
    """Blocking client. Pass ``http_client`` to reuse an ``httpx.Client`` (e.g. a TestClient).

    Base URL and API key come from the arguments or ``THINKBOT_BASE_URL`` /
    ``THINKBOT_API_KEY``. Calls are retried per ``retry`` (safe: both endpoints are pure).
    """

    def __init__(
        self,
        base_url: str | None = None,
        *,
        api_key: str | None = None,
        timeout: float = 60.0,
        retry: RetryPolicy | None = None,
        http_client: SyncHTTPClient | None = None,
        seed: int | None = None,
    ) -> None:
        if http_client is not None and base_url is None:
            # A TestClient carries its own base URL (http://testserver).
            base_url = str(getattr(http_client, "base_url", "")) or None
        super().__init__(base_url, api_key, retry, seed)
        self._owns_http = http_client is None
        self._http: SyncHTTPClient = (
            http_client if http_client is not None else httpx.Client(timeout=timeout)
        )

    def _send(
        self, method: str, path: str, body: bytes | None, request_id: str | None = None
    ) -> _HTTPResponse:
        url = f"{self.base_url}{path}"
        headers = self._request_headers(body is not None, request_id)
        attempt = 0
        while True:
            try:
                response = self._http.request(method, url, content=body, headers=headers)
            except httpx.TransportError as exc:
                if not should_retry(self.retry, attempt, None):
                    raise _wrap_transport(exc, url) from exc
                time.sleep(retry_delay(self.retry, attempt, None, self._rng))
            else:
                if not should_retry(self.retry, attempt, response.status_code):
                    return response
                hints = response.headers
                delay = retry_delay(
                    self.retry,
                    attempt,
                    hints.get("retry-after"),
                    self._rng,
                    hints.get("retry-after-ms"),
                )
                time.sleep(delay)
            attempt += 1

    def _call(
        self, path: str, request: BaseModel, model: type[_ResponseT], request_id: str | None
    ) -> _ResponseT:
        response = self._send("POST", path, _body(request), request_id)
        _raise_for_status(response)
        return _parse(response, model, path)

    def complete(
        self, request: CompleteRequest, *, request_id: str | None = None
    ) -> CompleteResponse:
        """The thought chain and the sub-goals for the current step (POST /complete).

        ``request_id`` (letters, digits, ``._:-``, at most 128) is sent as ``x-request-id``
        and echoed in the answer and the server log; a random one is used when omitted.
        """
        return self._call("/complete", request, CompleteResponse, request_id)

    def localize(
        self, request: LocalizeRequest, *, request_id: str | None = None
    ) -> LocalizeResponse:
        """Where the target probably is on the map (POST /localize); ``request_id`` as for
        ``complete``."""
        return self._call("/localize", request, LocalizeResponse, request_id)

    def healthz(self) -> HealthStatus:
        """Liveness; raises ``NotReadyError`` when the service could not load its models."""
        response = self._send("GET", "/healthz", None)
        _raise_for_status(response)
        return _parse(response, HealthStatus, "/healthz")

    def readyz(self) -> HealthStatus:
        """Readiness; raises ``NotReadyError`` while the models load."""
        response = self._send("GET", "/readyz", None)
        _raise_for_status(response)
        return _parse(response, HealthStatus, "/readyz")

    def close(self) -> None:
        if self._owns_http:
            self._http.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class AsyncThinkBotClient(_Base):
    """The asyncio twin of ``ThinkBotClient``; pass ``transport=httpx.ASGITransport(app)``
    (or an ``http_client``) to talk to an app in process."""

    def __init__(
        self,
        base_url: str | None = None,
        *,
        api_key: str | None = None,
        timeout: float = 60.0,
        retry: RetryPolicy | None = None,
        http_client: AsyncHTTPClient | None = None,
        transport: httpx.AsyncBaseTransport | None = None,
        seed: int | None = None,
    ) -> None:
        if http_client is not None and transport is not None:
            raise ValueError("pass either http_client or transport, not both")
        super().__init__(base_url, api_key, retry, seed)
        self._owns_http = http_client is None
        self._http: AsyncHTTPClient = (
            http_client
            if http_client is not None
            else httpx.AsyncClient(timeout=timeout, transport=transport)
        )

    async def _send(
        self, method: str, path: str, body: bytes | None, request_id: str | None = None
    ) -> _HTTPResponse:
        url = f"{self.base_url}{path}"
        headers = self._request_headers(body is not None, request_id)
        attempt = 0
        while True:
            try:
                response = await self._http.request(method, url, content=body, headers=headers)
            except httpx.TransportError as exc:
                if not should_retry(self.retry, attempt, None):
                    raise _wrap_transport(exc, url) from exc
                await asyncio.sleep(retry_delay(self.retry, attempt, None, self._rng))
            else:
                if not should_retry(self.retry, attempt, response.status_code):
                    return response
                hints = response.headers
                delay = retry_delay(
                    self.retry,
                    attempt,
                    hints.get("retry-after"),
                    self._rng,
                    hints.get("retry-after-ms"),
                )
                await asyncio.sleep(delay)
            attempt += 1

    async def _call(
        self, path: str, request: BaseModel, model: type[_ResponseT], request_id: str | None
    ) -> _ResponseT:
        response = await self._send("POST", path, _body(request), request_id)
        _raise_for_status(response)
        return _parse(response, model, path)

    async def complete(
        self, request: CompleteRequest, *, request_id: str | None = None
    ) -> CompleteResponse:
        """The thought chain and the sub-goals for the current step (POST /complete).

        ``request_id`` (letters, digits, ``._:-``, at most 128) is sent as ``x-request-id``
        and echoed in the answer and the server log; a random one is used when omitted.
        """
        return await self._call("/complete", request, CompleteResponse, request_id)

    async def localize(
        self, request: LocalizeRequest, *, request_id: str | None = None
    ) -> LocalizeResponse:
        """Where the target probably is on the map (POST /localize); ``request_id`` as for
        ``complete``."""
        return await self._call("/localize", request, LocalizeResponse, request_id)

    async def healthz(self) -> HealthStatus:
        """Liveness; raises ``NotReadyError`` when the service could not load its models."""
        response = await self._send("GET", "/healthz", None)
        _raise_for_status(response)
        return _parse(response, HealthStatus, "/healthz")

    async def readyz(self) -> HealthStatus:
        """Readiness; raises ``NotReadyError`` while the models load."""
        response = await self._send("GET", "/readyz", None)
        _raise_for_status(response)
        return _parse(response, HealthStatus, "/readyz")

    async def aclose(self) -> None:
        if self._owns_http:
            await self._http.aclose()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.aclose()
