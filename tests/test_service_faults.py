"""Fault injection: broken or slow models, slow or failing start-up. The service answers
with problem+json and stays up; /localize never blocks the event loop."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from thinkbot.client import (
    CompleteRequest,
    CompleteResponse,
    LocalizeRequest,
    LocalizeResponse,
    Problem,
    encode_map,
)
from thinkbot.models.completer import CompleterConfig
from thinkbot.models.localizer import build_localizer
from thinkbot.models.localizer.common import (
    ModelUnavailableError,
    PriorsUnavailableError,
    TargetUnknownError,
)
from thinkbot.service import Settings, create_app
from thinkbot.service import state as service_state

MakeClient = Callable[..., TestClient]
COMPLETE = {"task": "Put a chilled mug on the table.", "instructions": ["Take the mug."]}


def _localize_body() -> dict[str, Any]:
    grid = np.zeros((2, 6, 6), dtype=np.float32)
    grid[1, 2, 3] = 1
    m = encode_map(grid, ["obstacle", "Mug"])
    return {"map": m.model_dump(mode="json"), "text": "Pick up the mug", "target": "Mug"}


class RaisingCompleter:
    async def complete(self, request: CompleteRequest) -> CompleteResponse:
        raise RuntimeError("model bug")

    async def aclose(self) -> None:
        return None


class RaisingLocalizer:
    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        raise ZeroDivisionError("model bug")

    def close(self) -> None:
        return None


class WrongShapeLocalizer:
    """Delegates to the real localizer, then answers for the wrong map size."""

    def __init__(self) -> None:
        self.inner = build_localizer(Settings().localizer)

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        response = self.inner.localize(request, grid)
        heat = response.heatmap.model_copy(update={"height": response.heatmap.height + 1})
        return response.model_copy(update={"heatmap": heat})

    def close(self) -> None:
        self.inner.close()


class SlowLocalizer:
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.inner = build_localizer(Settings().localizer)

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        time.sleep(self.seconds)  # a blocking call, like a CPU-bound forward pass
        return self.inner.localize(request, grid)

    def close(self) -> None:
        self.inner.close()


def _is_problem(response: Any, status: int, slug: str) -> Problem:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = Problem.model_validate_json(response.content)
    assert body.type == slug
    return body


def test_a_raising_completer_is_a_500_and_the_service_stays_up(make_client: MakeClient) -> None:
    client = make_client(Settings(), completer=RaisingCompleter())
    for _ in range(3):
        p = _is_problem(client.post("/complete", json=COMPLETE), 500, "internal-error")
        assert "completer failed (RuntimeError)" in p.detail
        assert "model bug" not in p.detail  # internals stay in the log
    assert client.post("/localize", json=_localize_body()).status_code == 200
    assert client.get("/healthz").status_code == 200
    text = client.get("/metrics").text
    assert 'route="/complete",status="500"} 3.0' in text


def test_a_raising_localizer_is_a_500(make_client: MakeClient) -> None:
    client = make_client(Settings(), localizer=RaisingLocalizer())
    p = _is_problem(client.post("/localize", json=_localize_body()), 500, "internal-error")
    assert "localizer failed (ZeroDivisionError)" in p.detail
    assert client.post("/complete", json=COMPLETE).status_code == 200


def test_a_localizer_answer_off_the_map_is_a_500(make_client: MakeClient) -> None:
    client = make_client(Settings(), localizer=WrongShapeLocalizer())
    p = _is_problem(client.post("/localize", json=_localize_body()), 500, "internal-error")
    assert "7x6 heatmap for a 6x6 map" in p.detail


def test_a_slow_localize_does_not_block_the_event_loop(make_client: MakeClient) -> None:
    client = make_client(Settings(), localizer=SlowLocalizer(1.5))
    results: dict[str, Any] = {}

    def slow_call() -> None:
        results["localize"] = client.post("/localize", json=_localize_body())

    worker = threading.Thread(target=slow_call)
    worker.start()
    time.sleep(0.2)  # the localize request is now inside the slow model
    started = time.perf_counter()
    health = client.get("/healthz")
    completed = client.post("/complete", json=COMPLETE)
    elapsed = time.perf_counter() - started
    worker.join(timeout=10)
    assert health.status_code == 200 and completed.status_code == 200
    assert elapsed < 1.0, f"other requests waited {elapsed:.2f} s behind /localize"
    assert results["localize"].status_code == 200


def test_readyz_is_503_until_the_models_are_loaded(monkeypatch: pytest.MonkeyPatch) -> None:
    release = threading.Event()

    def slow_build(config: Any) -> Any:
        if not release.wait(timeout=30):
            raise TimeoutError("test never released the build")
        return build_localizer(config)

    monkeypatch.setattr(service_state, "build_localizer", slow_build)
    # The build this test slows down is the in-process one (the child process builds its own).
    with TestClient(create_app(Settings(localizer_process=False))) as client:
        ready = client.get("/readyz")
        p = _is_problem(ready, 503, "not-ready")
        assert "still loading" in p.detail
        assert ready.headers["retry-after"] == "2"
        _is_problem(client.post("/complete", json=COMPLETE), 503, "not-ready")
        assert client.get("/healthz").status_code == 200  # alive while loading
        release.set()
        deadline = time.monotonic() + 10
        while client.get("/readyz").status_code != 200:
            if time.monotonic() > deadline:
                pytest.fail("never became ready")
            time.sleep(0.02)
        assert client.post("/localize", json=_localize_body()).status_code == 200


def test_a_replica_that_loads_before_serving_starts_up_ready(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """THINKBOT_LOAD_BEFORE_SERVING (what `thinkbot serve --workers N` sets): the lifespan
    start-up, and so uvicorn's accept, waits for the slow build; the first request is served."""
    built = threading.Event()

    def slow_build(config: Any) -> Any:
        time.sleep(0.5)
        localizer = build_localizer(config)
        built.set()
        return localizer

    monkeypatch.setattr(service_state, "build_localizer", slow_build)
    monkeypatch.setenv("THINKBOT_LOAD_BEFORE_SERVING", "true")
    with TestClient(create_app(Settings(localizer_process=False))) as client:
        assert built.is_set()
        assert client.get("/readyz").status_code == 200
        assert client.post("/localize", json=_localize_body()).status_code == 200


def test_a_failed_load_is_reported_by_both_probes(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken_build(config: Any) -> Any:
        raise FileNotFoundError("weights/full/model.safetensors")

    monkeypatch.setattr(service_state, "build_localizer", broken_build)
    with TestClient(create_app(Settings(localizer_process=False))) as client:
        deadline = time.monotonic() + 10
        while "failed" not in client.get("/readyz").text:
            if time.monotonic() > deadline:
                pytest.fail("the load failure was never reported")
            time.sleep(0.02)
        p = _is_problem(client.get("/readyz"), 503, "not-ready")
        assert "FileNotFoundError: weights/full/model.safetensors" in p.detail
        _is_problem(client.get("/healthz"), 503, "not-ready")
        _is_problem(client.post("/localize", json=_localize_body()), 503, "not-ready")


def test_shutdown_closes_what_the_app_built(monkeypatch: pytest.MonkeyPatch) -> None:
    closed: list[str] = []

    class Tracked:
        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
            result: LocalizeResponse = self.inner.localize(request, grid)
            return result

        def close(self) -> None:
            closed.append("localizer")
            self.inner.close()

    monkeypatch.setattr(service_state, "build_localizer", lambda c: Tracked(build_localizer(c)))
    injected = RaisingCompleter()
    app = create_app(Settings(localizer_process=False), completer=injected)  # built here
    with TestClient(app) as client:
        while client.get("/readyz").status_code != 200:
            time.sleep(0.02)
        assert closed == []
    assert closed == ["localizer"]


def test_an_exception_escaping_a_route_becomes_a_500_problem() -> None:
    # A route with a bug outside the model calls (which the logic wraps itself): only the
    # request middleware stands between it and a dropped connection.
    async def boom() -> None:
        raise KeyError("escaped")

    app = create_app(Settings())
    app.add_api_route("/boom", boom)
    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/boom", headers={"x-request-id": "rid-1"})
        p = _is_problem(response, 500, "internal-error")
        assert p.request_id == "rid-1"
        assert response.headers["x-request-id"] == "rid-1"
        assert "unexpected KeyError" in p.detail
        assert client.get("/healthz").status_code == 200


class HangingCompleter:
    async def complete(self, request: CompleteRequest) -> CompleteResponse:
        await asyncio.sleep(3600)
        raise AssertionError("unreachable")

    async def aclose(self) -> None:
        return None


def test_a_hanging_completer_is_a_504_after_its_deadline(make_client: MakeClient) -> None:
    settings = Settings(completer=CompleterConfig(deadline_s=0.05))
    client = make_client(settings, completer=HangingCompleter())
    started = time.perf_counter()
    p = _is_problem(client.post("/complete", json=COMPLETE), 504, "timeout")
    elapsed = time.perf_counter() - started
    assert "did not answer within 1.05 s" in p.detail
    assert 1.0 <= elapsed < 3.0
    assert client.get("/healthz").status_code == 200


class UnavailableLocalizer:
    """Raises the localizer's own typed errors, as the real one does for a missing model."""

    def __init__(self, error: Exception) -> None:
        self.error = error

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        raise self.error

    def close(self) -> None:
        return None


@pytest.mark.parametrize(
    ("error", "status", "slug"),
    [
        (ModelUnavailableError("no trained weights for 'no-graph'"), 503, "model-unavailable"),
        (PriorsUnavailableError("prompter_mlmscore_gpt.csv is missing"), 503, "model-unavailable"),
        (TargetUnknownError("the text names no object class"), 422, "validation-error"),
    ],
)
def test_the_localizers_typed_errors_keep_their_meaning(
    make_client: MakeClient, error: Exception, status: int, slug: str
) -> None:
    client = make_client(Settings(), localizer=UnavailableLocalizer(error))
    p = _is_problem(client.post("/localize", json=_localize_body()), status, slug)
    assert str(error) in p.detail
