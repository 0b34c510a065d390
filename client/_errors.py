"""Typed client errors: one status-to-exception map, transport errors wrapped.

Every error raised by ``ThinkBotClient`` derives from ``ThinkBotError``; httpx exceptions
never leak out (they are chained as ``__cause__``).
"""

from __future__ import annotations

from thinkbot.client.schema import Problem

__all__ = [
    "APIConnectionError",
    "APIStatusError",
    "APITimeoutError",
    "AuthenticationError",
    "InternalServerError",
    "InvalidResponseError",
    "NotFoundError",
    "NotReadyError",
    "OverloadedError",
    "PayloadTooLargeError",
    "RateLimitError",
    "ThinkBotError",
    "UnprocessableEntityError",
    "error_for_status",
]


class ThinkBotError(Exception):
    """Base class of every error the ThinkBot client raises."""


class APIConnectionError(ThinkBotError):
    """The service could not be reached (refused, reset, DNS) after all retries."""


class APITimeoutError(APIConnectionError):
    """The request timed out after all retries."""


class InvalidResponseError(ThinkBotError):
    """The service answered 2xx with a body that does not match the wire contract."""


class APIStatusError(ThinkBotError):
    """A non-2xx answer. ``problem`` is the RFC 9457 body when the service sent one."""

    def __init__(self, status_code: int, problem: Problem | None, body: str) -> None:
        self.status_code = status_code
        self.problem = problem
        self.body = body
        self.request_id = problem.request_id if problem is not None else None
        if problem is not None:
            message = f"{status_code} {problem.type}: {problem.detail}"
        else:
            message = f"{status_code}: {body[:200]}"
        super().__init__(message)


class AuthenticationError(APIStatusError):
    """401: missing or wrong API key."""


class NotFoundError(APIStatusError):
    """404: no such route (a base URL with a wrong path prefix, usually)."""


class PayloadTooLargeError(APIStatusError):
    """413: the request exceeds one of the service's limits (body, map size, text, list)."""


class UnprocessableEntityError(APIStatusError):
    """422: the request is malformed; ``problem.errors`` lists the fields."""


class RateLimitError(APIStatusError):
    """429: too many requests."""


class InternalServerError(APIStatusError):
    """5xx: the service failed on a valid request."""


class NotReadyError(InternalServerError):
    """503: the service is up but its models are not loaded yet."""


class OverloadedError(NotReadyError):
    """503 ``overloaded``: the model's queue is full. The client already waited the answer's
    ``Retry-After`` between its retries; raised when they ran out. A subclass of
    ``NotReadyError``, so code that treats every 503 alike keeps working."""


# A 503's problem type says which kind of "not now" it is.
_PROBLEM_ERRORS: dict[str, type[APIStatusError]] = {"overloaded": OverloadedError}

_STATUS_ERRORS: dict[int, type[APIStatusError]] = {
    401: AuthenticationError,
    404: NotFoundError,
    413: PayloadTooLargeError,
    422: UnprocessableEntityError,
    429: RateLimitError,
    503: NotReadyError,
}


def error_for_status(status_code: int, problem: Problem | None, body: str) -> APIStatusError:
    """The exception for a non-2xx answer (the one place statuses map to types)."""
    cls = _PROBLEM_ERRORS.get(problem.type) if problem is not None else None
    if cls is None:
        cls = _STATUS_ERRORS.get(status_code)
    if cls is None:
        cls = InternalServerError if status_code >= 500 else APIStatusError
    return cls(status_code, problem, body)
