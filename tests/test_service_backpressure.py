"""Backpressure: the admission gate's rule, the service's 503 ``overloaded`` answers, and
the client waiting the ``Retry-After`` they carry."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from thinkbot.client import (
    LocalizeRequest,
    LocalizeResponse,
    OverloadedError,
    RetryPolicy,
    ThinkBotClient,
    encode_map,
)
from thinkbot.models.localizer.baselines import BaselineLocalizer
from thinkbot.service import Settings
from thinkbot.service.backpressure import AdmissionGate
from thinkbot.service.errors import Overloaded
from thinkbot.service.settings import Backpressure

MakeClient = Callable[..., TestClient]


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_lone_request_is_always_admitted() -> None:
    gate = AdmissionGate("localizer", max_wait_ms=1, max_queue=1, clock=FakeClock())
    for _ in range(3):
        gate.release(gate.admit())
    assert gate.shed == 0


def test_the_gate_sheds_once_the_predicted_wait_passes_the_bound() -> None:
    clock = FakeClock()
    gate = AdmissionGate("localizer", max_wait_ms=100, max_queue=64, clock=clock)
    first = gate.admit()
    clock.now += 0.030  # one answer in 30 ms: 30 ms a place
    gate.release(first)
    assert gate.seconds_per_answer == pytest.approx(0.030)
    tickets = [gate.admit(), gate.admit(), gate.admit()]  # waits 30, 60, 90 ms: admitted
    assert gate.predicted_wait_s() == pytest.approx(0.120)
    with pytest.raises(Overloaded) as shed:
        gate.admit()  # would wait 120 ms > 100 ms
    assert shed.value.status == 503 and shed.value.slug == "overloaded"
    assert shed.value.headers["retry-after"] == "1"  # whole seconds, at least one
    # 120 ms of work against a 100 ms bound: back in 20 ms, no sooner than one answer (30).
    assert shed.value.headers["retry-after-ms"] == "30" and shed.value.retry_after_ms == 30
    assert "3 requests in flight" in shed.value.detail
    assert gate.shed == 1 and gate.in_flight == 3
    # A batch answers all three at once after 45 ms: 15 ms a place now.
    clock.now += 0.045
    for t in tickets:
        gate.release(t)
    assert gate.seconds_per_answer == pytest.approx(0.045 / 3)


def test_the_queue_bound_holds_whatever_the_estimate() -> None:
    gate = AdmissionGate("completer", max_wait_ms=0, max_queue=2, clock=FakeClock())
    gate.admit(), gate.admit()
    with pytest.raises(Overloaded, match="queues at most 2"):
        gate.admit()


def test_shed_requests_are_told_to_come_back_one_answer_apart() -> None:
    """The ms hints are a schedule: a burst of refusals gets places a service time apart
    (so clients that honour them return as answers free places, not all at once), capped at
    ``max_queue`` service times ahead (a client that ignores them cannot push it forever)."""
    clock = FakeClock()
    gate = AdmissionGate("localizer", max_wait_ms=55, max_queue=8, clock=clock)
    first = gate.admit()
    clock.now += 0.010
    gate.release(first)  # 10 ms an answer
    held = [gate.admit() for _ in range(5)]  # waits 10..50 ms: admitted
    hints = []
    for _ in range(12):
        with pytest.raises(Overloaded) as shed:
            gate.admit()
        hints.append(shed.value.retry_after_ms)
    # 60 ms predicted against 55: the first back in 10 ms (no sooner than an answer), then
    # one answer (10 ms) apart...
    assert hints[:8] == [10, 20, 30, 40, 50, 60, 70, 80]
    assert hints[8:] == [80, 80, 80, 80]  # ...until 8 answers (max_queue) ahead
    clock.now += 0.050  # the five answered, and time went on: the schedule starts from now
    for t in held:
        gate.release(t)
    again = [gate.admit() for _ in range(5)]
    with pytest.raises(Overloaded) as shed:
        gate.admit()
    assert shed.value.retry_after_ms == 40  # the next free place: 90 ms after the burst
    assert len(again) == 5


def test_failures_do_not_teach_the_gate_and_idle_time_is_not_work() -> None:
    clock = FakeClock()
    gate = AdmissionGate("localizer", max_wait_ms=100, max_queue=64, clock=clock)
    t = gate.admit()
    clock.now += 5.0
    gate.release(t, ok=False)  # a 422 after 5 s (say): not the model's cost
    assert gate.seconds_per_answer is None
    t = gate.admit()
    clock.now += 0.010
    gate.release(t)
    clock.now += 60.0  # idle for a minute
    t = gate.admit()
    clock.now += 0.020
    gate.release(t)
    assert gate.seconds_per_answer == pytest.approx(0.020)  # the gap did not count


class SlowLocalizer:
    """Fault injection: the frontier baseline (a real localizer) made slow by a sleep, so a
    few concurrent requests fill the queue on any machine."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.inner = BaselineLocalizer("frontier", None)

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        time.sleep(self.seconds)
        return self.inner.localize(request, grid)

    def close(self) -> None:
        self.inner.close()


def _body() -> dict[str, Any]:
    grid = np.zeros((3, 8, 8), dtype=np.float32)
    grid[1, :, :4] = 1
    semantic_map = encode_map(grid, ["obstacle", "explored", "Fridge"])
    return {"map": semantic_map.model_dump(mode="json"), "text": "Open the fridge"}


def test_the_service_sheds_at_once_with_retry_after(make_client: MakeClient) -> None:
    settings = Settings(backpressure=Backpressure(localize_max_wait_ms=150))
    # A second a map: a margin for a loaded machine, where a thread can wait a few hundred ms
    # for a CPU (at load 8 a 0.4 s localizer let a late thread find the queue empty).
    client = make_client(settings, localizer=SlowLocalizer(1.0))
    assert client.post("/localize", json=_body()).status_code == 200  # teaches 1 s a place
    answers: list[tuple[int, float, httpx.Headers, dict[str, Any]]] = []
    lock = threading.Lock()
    barrier = threading.Barrier(6)

    def call() -> None:
        barrier.wait()
        start = time.perf_counter()
        response = client.post("/localize", json=_body())
        with lock:
            answers.append(
                (response.status_code, time.perf_counter() - start, response.headers,
                 response.json())
            )  # fmt: skip

    threads = [threading.Thread(target=call) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    ok = [a for a in answers if a[0] == 200]
    shed = [a for a in answers if a[0] == 503]
    assert len(ok) + len(shed) == 6
    assert len(ok) == 1, [a[0] for a in answers]  # one in flight already predicts 2 s > 0.15
    for _, seconds, headers, problem in shed:
        assert problem["type"] == "overloaded"
        assert headers["content-type"].startswith("application/problem+json")
        assert int(headers["retry-after"]) >= 1
        assert int(headers["retry-after-ms"]) == problem["retry_after_ms"] >= 1
        assert seconds < 1.0  # refused before any model work, not after a forward
    metrics = client.get("/metrics").text
    assert 'thinkbot_shed_requests_total{gate="localizer"} 5.0' in metrics


def test_the_client_waits_retry_after_then_succeeds(monkeypatch: pytest.MonkeyPatch) -> None:
    waits: list[float] = []
    monkeypatch.setattr(time, "sleep", waits.append)
    overloaded = {"type": "overloaded", "title": "busy", "status": 503, "detail": "queue full"}
    calls = 0

    def handler(request: httpx.Request) -> httpx.Response:
        nonlocal calls
        calls += 1
        if calls == 1:
            return httpx.Response(503, headers={"retry-after": "2"}, json=overloaded)
        return httpx.Response(200, json=GOOD_ANSWER)

    http = httpx.Client(transport=httpx.MockTransport(handler))
    client = ThinkBotClient("http://127.0.0.1:9", http_client=http, retry=RetryPolicy())
    answer = client.localize(LocalizeRequest.model_validate(_body()))
    assert answer.best.x == 1 and calls == 2
    assert waits == [2.0]  # the server's Retry-After, not the client's own backoff


def test_the_client_waits_the_ms_hint_when_there_is_one(monkeypatch: pytest.MonkeyPatch) -> None:
    waits: list[float] = []
    monkeypatch.setattr(time, "sleep", waits.append)
    overloaded = {"type": "overloaded", "title": "busy", "status": 503, "detail": "queue full"}
    answers = iter(
        [
            httpx.Response(
                503, headers={"retry-after": "1", "retry-after-ms": "25"}, json=overloaded
            ),
            httpx.Response(200, json=GOOD_ANSWER),
        ]
    )
    http = httpx.Client(transport=httpx.MockTransport(lambda _: next(answers)))
    client = ThinkBotClient("http://127.0.0.1:9", http_client=http, retry=RetryPolicy())
    client.localize(LocalizeRequest.model_validate(_body()))
    assert waits == [0.025]  # 25 ms, not the header's rounded-up second


def test_overloaded_after_the_last_retry_is_its_own_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(time, "sleep", lambda _: None)
    overloaded = {"type": "overloaded", "title": "busy", "status": 503, "detail": "queue full"}
    http = httpx.Client(
        transport=httpx.MockTransport(
            lambda _: httpx.Response(503, headers={"retry-after": "1"}, json=overloaded)
        )
    )
    client = ThinkBotClient(
        "http://127.0.0.1:9", http_client=http, retry=RetryPolicy(max_retries=1)
    )
    with pytest.raises(OverloadedError, match="overloaded: queue full"):
        client.localize(LocalizeRequest.model_validate(_body()))


GOOD_ANSWER = {
    "heatmap": {"height": 1, "width": 1, "encoding": "list", "data": [[0.5]]},
    "best": {"x": 1, "y": 0, "score": 0.5},
    "top_k": [{"x": 1, "y": 0, "score": 0.5}],
    "uncertainty": 0.0,
    "model": "frontier",
    "latency_ms": 1.0,
}
