"""Retry policy as small pure functions.

Both ThinkBot endpoints are side-effect free (the service is stateless), so retrying a
request can never do anything twice: it is safe for ``/complete`` and ``/localize``.
"""

from __future__ import annotations

import email.utils
import random
from dataclasses import dataclass, field
from datetime import UTC, datetime

__all__ = [
    "RetryPolicy",
    "backoff_delay",
    "parse_retry_after",
    "parse_retry_after_ms",
    "retry_delay",
    "should_retry",
]

RETRY_STATUSES: frozenset[int] = frozenset({429, 502, 503, 504})


@dataclass(frozen=True)
class RetryPolicy:
    """How often and how long to wait. ``max_retries=0`` turns retrying off."""

    max_retries: int = 2
    backoff_base_s: float = 0.25
    backoff_max_s: float = 8.0
    retry_after_cap_s: float = 30.0
    statuses: frozenset[int] = field(default=RETRY_STATUSES)

    def __post_init__(self) -> None:
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")
        if self.backoff_base_s < 0 or self.backoff_max_s < 0 or self.retry_after_cap_s < 0:
            raise ValueError("backoff and Retry-After caps must be >= 0 seconds")


def should_retry(policy: RetryPolicy, attempt: int, status_code: int | None) -> bool:
    """Whether attempt number ``attempt`` (0-based) may be followed by another.

    ``status_code`` is None for a connection error or timeout, which is always retryable.
    """
    if attempt >= policy.max_retries:
        return False
    return status_code is None or status_code in policy.statuses


def backoff_delay(policy: RetryPolicy, attempt: int, rng: random.Random) -> float:
    """Exponential backoff with full jitter: uniform in [0, min(max, base * 2**attempt)].

    Full jitter spreads the retries of many clients that failed together.
    """
    ceiling = min(policy.backoff_max_s, policy.backoff_base_s * (2.0**attempt))
    return rng.uniform(0.0, ceiling)


def parse_retry_after(value: str | None, now: datetime | None = None) -> float | None:
    """Seconds to wait from a ``Retry-After`` header (delta-seconds or HTTP date), or None."""
    if value is None:
        return None
    value = value.strip()
    if not value:
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        seconds = (when - (now or datetime.now(UTC))).total_seconds()
    if seconds != seconds:  # NaN
        return None
    return max(0.0, seconds)


def parse_retry_after_ms(value: str | None) -> float | None:
    """Seconds to wait from a ``Retry-After-Ms`` header (milliseconds), or None.

    ThinkBot's 503 ``overloaded`` sends it beside ``Retry-After``, whose unit (the second) is
    far coarser than the few ms a place in the localizer's queue takes (issue 14).
    """
    if value is None:
        return None
    try:
        ms = float(value.strip())
    except ValueError:
        return None
    if ms != ms or ms in (float("inf"), float("-inf")):  # NaN or infinite
        return None
    return max(0.0, ms / 1000.0)


def retry_delay(
    policy: RetryPolicy,
    attempt: int,
    retry_after: str | None,
    rng: random.Random,
    retry_after_ms: str | None = None,
) -> float:
    """The wait before the next attempt: the server's ``Retry-After-Ms``, else its
    ``Retry-After`` (either capped), else backoff."""
    asked = parse_retry_after_ms(retry_after_ms)
    if asked is None:
        asked = parse_retry_after(retry_after)
    if asked is not None:
        return min(asked, policy.retry_after_cap_s)
    return backoff_delay(policy, attempt, rng)
