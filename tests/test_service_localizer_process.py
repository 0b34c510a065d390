"""The localizer in its own process (THINKBOT_LOCALIZER_PROCESS, the default): the service
answers from a child process, with the same bytes and the same problems as in a worker thread,
and says so when the child is gone."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from thinkbot.client.maps import encode_map
from thinkbot.service import Settings
from thinkbot.service.localize_process import ProcessLocalizer

MakeClient = Any


def _body(size: int = 48) -> dict[str, Any]:
    # 48 x 48 cells: the compiled fused forward serves it, as it does the bench's 64 x 64 map.
    rng = np.random.default_rng(3)
    grid = np.zeros((4, size, size), dtype=np.float32)
    grid[0, 0, :] = grid[0, -1, :] = 1
    grid[1, :, : size // 2] = 1
    grid[2, rng.integers(1, size - 1), rng.integers(1, size - 1)] = 1
    grid[3, 5:7, 30:32] = 1
    m = encode_map(grid, ["obstacle", "explored", "Fridge", "Mug"], encoding="bits-b64")
    return {"map": m.model_dump(mode="json"), "text": "Pick up the mug", "target": "Mug"}


def _process_of(client: Any) -> ProcessLocalizer:
    localizer = client.app.state.models.models.localizer
    assert isinstance(localizer, ProcessLocalizer)
    return localizer


def _without_latency(answer: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in answer.items() if k != "latency_ms"}


def test_the_default_service_localizes_in_a_child_process(make_client: MakeClient) -> None:
    client = make_client(Settings())
    child = _process_of(client)
    assert child.pid is not None and child.pid != os.getpid()
    assert Path(f"/proc/{child.pid}").exists()
    answers = [client.post("/localize", json=_body()) for _ in range(3)]
    assert all(a.status_code == 200 for a in answers), answers[0].text
    assert 'thinkbot_localizer_responses_total{model="full"} 3.0' in client.get("/metrics").text
    # The same bytes as the localizer in a worker thread of the server's own process.
    threaded = make_client(Settings(localizer_process=False))
    assert not isinstance(threaded.app.state.models.models.localizer, ProcessLocalizer)
    in_thread = threaded.post("/localize", json=_body())
    assert in_thread.status_code == 200
    for answer in answers:
        assert _without_latency(answer.json()) == _without_latency(in_thread.json())


def _variant(size: int, encoding: str = "bits-b64", model: str | None = None) -> dict[str, Any]:
    body = _body(size)
    grid = np.zeros((4, size, size), dtype=np.float32)
    grid[0, 0, :] = grid[1, :, : size // 2] = 1
    grid[3, 2:4, 3:5] = 0.5 if encoding != "bits-b64" else 1
    m = encode_map(grid, ["obstacle", "explored", "Fridge", "Mug"], encoding=encoding)
    body["map"] = m.model_dump(mode="json")
    if model is not None:
        body["options"] = {"model": model}
    return body


def test_the_parent_prepares_a_networks_map_and_the_answer_is_the_same(
    make_client: MakeClient, monkeypatch: Any
) -> None:
    # A network's map is checked, decoded and put in its channel order by the parent (the
    # child only runs the forward); a baseline's request, and a map too big to decode on the
    # event loop, go to the child as JSON. Every answer is the in-process one.
    from thinkbot.service import localize_process

    processed, threaded = make_client(Settings()), make_client(Settings(localizer_process=False))
    child = _process_of(processed).children[0]
    cases = [
        (_body(), True),  # 48 x 48 bits: channels of whole bytes, remapped still packed
        (_variant(45), True),  # 2,025 cells a channel: decoded, then packed
        (_variant(48, "uint8-b64"), True),  # not 0/1: sent as float32
        (_variant(20), True),  # below the fused forward's size: the module forward, alone
        (_variant(48, model="no-graph"), True),
        (_variant(48, model="frontier"), False),  # a baseline: the child reads the JSON
    ]
    for body, prepared in cases:
        before = child.prepared
        a, b = processed.post("/localize", json=body), threaded.post("/localize", json=body)
        assert a.status_code == b.status_code == 200, a.text
        assert _without_latency(a.json()) == _without_latency(b.json())
        assert child.prepared == before + prepared, body["map"]["encoding"]
    monkeypatch.setattr(localize_process, "PARENT_DECODE_MAX_CELLS", 85 * 48 * 48 - 1)
    before = child.prepared
    a, b = processed.post("/localize", json=_body()), threaded.post("/localize", json=_body())
    assert _without_latency(a.json()) == _without_latency(b.json())
    assert child.prepared == before


def test_packed_channels_are_the_decoded_map_in_the_models_order() -> None:
    from thinkbot.client.schema import LocalizeRequest
    from thinkbot.models.localizer.common import map_channels
    from thinkbot.service.localize import decode_request_map
    from thinkbot.service.localize_process import _packed_channels

    channels = ["agent", "Mug", "obstacle", "Bowl", "Fridge"]  # Fridge and Bowl: not in the map
    rng = np.random.default_rng(5)
    for h, w in ((8, 16), (64, 64), (3, 8)):
        cats = ["obstacle", "Apple", "Mug", "explored"]  # Apple, explored: not in the model
        grid = (rng.random((4, h, w)) < 0.4).astype(np.float32)
        request = LocalizeRequest(map=encode_map(grid, cats), text="x")
        mapped = map_channels(decode_request_map(request), cats, channels)
        assert _packed_channels(request, channels) == np.packbits(mapped != 0).tobytes()
    odd = LocalizeRequest(map=encode_map(np.ones((1, 5, 5), np.float32), ["Mug"]), text="x")
    assert _packed_channels(odd, channels) is None  # 25 cells a channel: not whole bytes
    short = odd.model_copy(update={"map": odd.map.model_copy(update={"data": "AAAA"})})
    assert _packed_channels(short, channels) is None  # decode_request_map says what is wrong


def test_problems_cross_the_process_boundary_unchanged(make_client: MakeClient) -> None:
    processed, threaded = make_client(Settings()), make_client(Settings(localizer_process=False))
    _process_of(processed)
    agent_off_map = {**_body(), "agent": {"x": 60, "y": 1}}  # checked by run_localize (422)
    short = _body()
    short["map"]["data"] = short["map"]["data"][:40]  # map-shape-mismatch (422)
    too_big = Settings(limits={"max_map_height": 32})  # payload-too-large (413)
    small = make_client(too_big)
    for client, other, body in (
        (processed, threaded, agent_off_map),
        (processed, threaded, short),
        (small, make_client(Settings(localizer_process=False, limits={"max_map_height": 32})),
         _body()),
    ):  # fmt: skip
        a, b = client.post("/localize", json=body), other.post("/localize", json=body)
        assert a.status_code == b.status_code and a.status_code in (413, 422), a.text
        pa, pb = a.json(), b.json()
        assert pa["type"] == pb["type"] and pa["detail"] == pb["detail"]
        assert pa.get("errors") == pb.get("errors")
        assert a.headers["content-type"].startswith("application/problem+json")


def test_two_children_share_the_requests_and_answer_the_same_bytes(
    make_client: MakeClient,
) -> None:
    # No shedding by wait: the bursts are about where requests go, not about the gate.
    client = make_client(Settings(localizer_processes=2, backpressure={"localize_max_wait_ms": 0}))
    pool = _process_of(client)
    assert len(set(pool.pids)) == 2 and os.getpid() not in pool.pids
    answers: list[Any] = []
    lock = threading.Lock()

    def send() -> None:
        answer = client.post("/localize", json=_body())
        with lock:
            answers.append(answer)

    for _ in range(3):  # bursts of six at once: the second child gets the overflow
        threads = [threading.Thread(target=send) for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert all(a.status_code == 200 for a in answers), [a.text for a in answers][:1]
    assert all(child.answered > 0 for child in pool.children), [c.answered for c in pool.children]
    first = _without_latency(answers[0].json())
    assert all(_without_latency(a.json()) == first for a in answers)


def test_a_child_that_died_is_reported(make_client: MakeClient) -> None:
    client = make_client(Settings())
    child = _process_of(client)
    assert child.pid is not None
    os.kill(child.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while child.failure is None:
        assert time.monotonic() < deadline, "the child's exit was never noticed"
        time.sleep(0.02)
    answer = client.post("/localize", json=_body())
    assert answer.status_code == 503 and answer.json()["type"] == "not-ready"
    assert "exited" in answer.json()["detail"]
    health = client.get("/healthz")
    assert health.status_code == 503 and "localizer process exited" in health.json()["detail"]


def test_a_child_that_cannot_load_says_why(tmp_path: Path) -> None:
    from fastapi.testclient import TestClient

    from thinkbot.service import create_app

    settings = Settings(localizer={"weights_dir": str(tmp_path)})  # no weights there
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        deadline = time.monotonic() + 60
        while "failed" not in client.get("/readyz").text:
            assert time.monotonic() < deadline, "the failed load was never reported"
            time.sleep(0.05)
        ready = client.get("/readyz").json()
        assert "did not start" in ready["detail"] and "no trained weights" in ready["detail"]
        assert json.loads(client.get("/healthz").text)["status"] == 503


def test_shutdown_stops_the_child() -> None:
    from fastapi.testclient import TestClient

    from thinkbot.service import create_app

    with TestClient(create_app(Settings())) as client:
        deadline = time.monotonic() + 120
        while client.get("/readyz").status_code != 200:
            assert time.monotonic() < deadline, "never ready"
            time.sleep(0.05)
        child = _process_of(client)
        pid = child.pid
        assert pid is not None and Path(f"/proc/{pid}").exists()
    assert child.pid is None  # joined
    assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text()


def test_a_child_that_cannot_be_spawned_reports_that_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Fault injection: the spawn context's ``Process.start`` raises (as it does in a script
    without an ``if __name__ == "__main__":`` guard). That error reaches the caller, not the
    AssertionError of closing down a process that never started."""
    import asyncio
    import multiprocessing

    from thinkbot.models.localizer.base import LocalizerConfig
    from thinkbot.service.settings import Limits

    real = multiprocessing.get_context

    class _Refusing:
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            pass

        def start(self) -> None:
            raise RuntimeError("spawn refused (fault injected by the test)")

        def join(self, timeout: float | None = None) -> None:  # as multiprocessing's does
            raise AssertionError("can only join a started process")

    class _Context:
        def __init__(self, method: str) -> None:
            self._real = real(method)
            self.Process = _Refusing

        def Pipe(self, duplex: bool = True) -> Any:  # noqa: N802 (multiprocessing's name)
            return self._real.Pipe(duplex=duplex)

    monkeypatch.setattr(multiprocessing, "get_context", _Context)
    localizer = ProcessLocalizer(LocalizerConfig(), Limits())
    with pytest.raises(RuntimeError, match="fault injected"):
        asyncio.run(localizer.start())
    assert all(child.pid is None for child in localizer.children)
    asyncio.run(localizer.aclose())  # closing again is harmless
