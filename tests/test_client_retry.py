"""The retry policy (pure functions) and the client's retry loop, errors and config.

The HTTP faults here come from ``httpx.MockTransport``: fault injection only; the real
client against the real app is in test_service_client.py.
"""

from __future__ import annotations

import random
from datetime import UTC, datetime, timedelta
from email.utils import format_datetime

import httpx
import pytest

from thinkbot.client import (
    APIConnectionError,
    APITimeoutError,
    AsyncThinkBotClient,
    AuthenticationError,
    CompleteRequest,
    InvalidResponseError,
    NotReadyError,
    RateLimitError,
    RetryPolicy,
    ThinkBotClient,
    UnprocessableEntityError,
)
from thinkbot.client._retry import (
    backoff_delay,
    parse_retry_after,
    parse_retry_after_ms,
    retry_delay,
    should_retry,
)

FAST = RetryPolicy(max_retries=3, backoff_base_s=0.001, backoff_max_s=0.002, retry_after_cap_s=0.01)
OK_BODY = {
    "thought_chain": "t",
    "subgoals": [],
    "backend": "test-double",
    "latency_ms": 0.1,
}
PROBLEM = {
    "type": "validation-error",
    "title": "bad",
    "status": 422,
    "detail": "task: too short",
    "request_id": "abc",
    "errors": [{"loc": ["body", "task"], "msg": "too short", "type": "string_too_short"}],
}


def test_which_attempts_are_retried() -> None:
    policy = RetryPolicy(max_retries=2)
    for status in (429, 502, 503, 504, None):
        assert should_retry(policy, 0, status)
        assert should_retry(policy, 1, status)
        assert not should_retry(policy, 2, status)
    for status in (200, 400, 401, 404, 413, 422, 500):
        assert not should_retry(policy, 0, status)
    assert not should_retry(RetryPolicy(max_retries=0), 0, 503)


def test_backoff_grows_exponentially_with_full_jitter_and_a_cap() -> None:
    policy = RetryPolicy(backoff_base_s=0.5, backoff_max_s=3.0)
    rng = random.Random(0)
    for attempt, ceiling in [(0, 0.5), (1, 1.0), (2, 2.0), (3, 3.0), (10, 3.0)]:
        delays = [backoff_delay(policy, attempt, rng) for _ in range(300)]
        assert all(0.0 <= d <= ceiling for d in delays)
        # Full jitter: the draws spread over the whole interval, not bunched at the top.
        assert min(delays) < 0.1 * ceiling
        assert max(delays) > 0.9 * ceiling


def test_retry_after_seconds_dates_and_garbage() -> None:
    now = datetime(2026, 12, 13, 12, 0, tzinfo=UTC)
    assert parse_retry_after("7") == 7.0
    assert parse_retry_after(" 1.5 ") == 1.5
    assert parse_retry_after(format_datetime(now + timedelta(seconds=90)), now=now) == 90.0
    assert parse_retry_after(format_datetime(now - timedelta(seconds=5)), now=now) == 0.0
    assert parse_retry_after("-3") == 0.0
    for junk in (None, "", "soon", "nan"):
        assert parse_retry_after(junk) is None


def test_retry_after_wins_over_backoff_but_is_capped() -> None:
    policy = RetryPolicy(backoff_base_s=100.0, backoff_max_s=100.0, retry_after_cap_s=5.0)
    rng = random.Random(1)
    assert retry_delay(policy, 0, "2", rng) == 2.0
    assert retry_delay(policy, 0, "3600", rng) == 5.0
    assert 0.0 <= retry_delay(policy, 0, "whenever", rng) <= 100.0


def test_retry_after_ms_wins_over_retry_after_and_is_capped_too() -> None:
    policy = RetryPolicy(backoff_base_s=100.0, backoff_max_s=100.0, retry_after_cap_s=5.0)
    rng = random.Random(1)
    assert parse_retry_after_ms("37") == pytest.approx(0.037)
    for junk in (None, "", "soon", "nan", "inf"):
        assert parse_retry_after_ms(junk) is None
    assert parse_retry_after_ms("-4") == 0.0
    # The server rounds Retry-After up to a whole second; the ms hint is the one to wait.
    assert retry_delay(policy, 0, "1", rng, "37") == pytest.approx(0.037)
    assert retry_delay(policy, 0, "1", rng, "garbage") == 1.0  # a bad ms hint: the seconds
    assert retry_delay(policy, 0, None, rng, "600000") == 5.0


def test_policy_rejects_negative_values() -> None:
    with pytest.raises(ValueError, match="max_retries"):
        RetryPolicy(max_retries=-1)


def _client(handler: httpx.MockTransport, retry: RetryPolicy = FAST) -> ThinkBotClient:
    http = httpx.Client(transport=handler)
    return ThinkBotClient("http://127.0.0.1:9", http_client=http, retry=retry, seed=0)


def test_503_then_success_is_retried_with_one_request_id() -> None:
    seen: list[httpx.Request] = []

    def handle(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        if len(seen) < 3:
            return httpx.Response(503, headers={"retry-after": "0"}, json=PROBLEM | {"status": 503})
        return httpx.Response(200, json=OK_BODY)

    response = _client(httpx.MockTransport(handle)).complete(CompleteRequest(task="Chill a mug."))
    assert response.backend == "test-double"
    assert len(seen) == 3
    assert len({r.headers["x-request-id"] for r in seen}) == 1
    assert seen[0].url == "http://127.0.0.1:9/complete"


def test_422_is_not_retried_and_carries_the_problem() -> None:
    calls = 0

    def handle(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        return httpx.Response(
            422, json=PROBLEM, headers={"content-type": "application/problem+json"}
        )

    with pytest.raises(UnprocessableEntityError) as info:
        _client(httpx.MockTransport(handle)).complete(CompleteRequest(task="x"))
    assert calls == 1
    err = info.value
    assert err.status_code == 422
    assert err.problem is not None and err.problem.type == "validation-error"
    assert err.problem.errors is not None and err.problem.errors[0].loc == ["body", "task"]
    assert err.request_id == "abc"
    assert "task: too short" in str(err)


def test_status_map() -> None:
    for status, cls in [(401, AuthenticationError), (429, RateLimitError), (503, NotReadyError)]:
        transport = httpx.MockTransport(lambda r, s=status: httpx.Response(s, text="plain text"))
        with pytest.raises(cls) as info:
            _client(transport, retry=RetryPolicy(max_retries=0)).healthz()
        assert info.value.problem is None
        assert info.value.body == "plain text"


def test_connection_errors_are_retried_then_wrapped() -> None:
    calls = 0

    def handle(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        raise httpx.ConnectError("refused", request=request)

    with pytest.raises(APIConnectionError) as info:
        _client(httpx.MockTransport(handle)).complete(CompleteRequest(task="x"))
    assert calls == FAST.max_retries + 1
    assert isinstance(info.value.__cause__, httpx.ConnectError)


def test_timeouts_become_api_timeout_error() -> None:
    def handle(request: httpx.Request) -> httpx.Response:
        raise httpx.ReadTimeout("slow", request=request)

    with pytest.raises(APITimeoutError):
        _client(httpx.MockTransport(handle)).complete(CompleteRequest(task="x"))


def test_a_2xx_body_off_contract_is_an_invalid_response() -> None:
    transport = httpx.MockTransport(lambda r: httpx.Response(200, json={"nope": 1}))
    with pytest.raises(InvalidResponseError, match=r"/complete answered 200.*CompleteResponse"):
        _client(transport).complete(CompleteRequest(task="x"))


def test_base_url_and_key_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[httpx.Request] = []

    def handle(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return httpx.Response(200, json={"status": "ok", "version": "0"})

    monkeypatch.setenv("THINKBOT_BASE_URL", "http://127.0.0.1:7001/")
    monkeypatch.setenv("THINKBOT_API_KEY", "s3cret")
    client = ThinkBotClient(http_client=httpx.Client(transport=httpx.MockTransport(handle)))
    client.healthz()
    assert str(seen[0].url) == "http://127.0.0.1:7001/healthz"
    assert seen[0].headers["authorization"] == "Bearer s3cret"
    # Arguments win over the environment.
    client = ThinkBotClient(
        "http://127.0.0.1:7002",
        api_key="other",
        http_client=httpx.Client(transport=httpx.MockTransport(handle)),
    )
    client.healthz()
    assert str(seen[1].url) == "http://127.0.0.1:7002/healthz"
    assert seen[1].headers["authorization"] == "Bearer other"


def test_bad_base_url() -> None:
    with pytest.raises(ValueError, match="must start with http"):
        ThinkBotClient("127.0.0.1:8000")


async def test_async_client_retries_too() -> None:
    calls = 0

    def handle(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        if calls == 1:
            return httpx.Response(429, headers={"retry-after": "0"})
        return httpx.Response(200, json=OK_BODY)

    async with AsyncThinkBotClient(
        "http://127.0.0.1:9", transport=httpx.MockTransport(handle), retry=FAST
    ) as client:
        response = await client.complete(CompleteRequest(task="x"))
    assert response.backend == "test-double"
    assert calls == 2
