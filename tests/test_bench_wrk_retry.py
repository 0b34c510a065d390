"""bench/wrk_retry.lua against a real uvicorn: it records every response's status and latency,
and it waits each 503's Retry-After-Ms before that connection's next request (bench_load's
"wrk" rows stand for a client that honours the hint; hey's resend at once)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import uvicorn

from tests.test_service_backpressure import SlowLocalizer, _body
from thinkbot.service import Settings, create_app
from thinkbot.service.settings import Backpressure

SCRIPT = Path(__file__).resolve().parent.parent / "bench" / "wrk_retry.lua"

pytestmark = pytest.mark.skipif(
    shutil.which("wrk") is None, reason="needs wrk: apt-get install wrk (scripts/system_deps.sh)"
)


@pytest.fixture
def slow_server() -> Iterator[str]:
    """A real uvicorn whose localizer takes 0.5 s a map (fault injection), so two at once
    fill its queue and the second is shed with a hint of about a second."""
    settings = Settings(backpressure=Backpressure(localize_max_wait_ms=100))
    app = create_app(settings, localizer=SlowLocalizer(0.5))
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
        time.sleep(0.05)
    url = f"http://127.0.0.1:{port}/localize"
    while httpx.get(f"http://127.0.0.1:{port}/readyz").status_code != 200:
        assert time.monotonic() < deadline, "never ready"
        time.sleep(0.05)
    # One answer first: the gate learns 0.5 s a map, so a second request in flight is shed.
    assert httpx.post(url, content=json.dumps(_body()), timeout=10).status_code == 200
    try:
        yield url
    finally:
        server.should_exit = True
        thread.join(timeout=15)
        sock.close()


def test_wrk_records_each_response_and_waits_the_hint(slow_server: str, tmp_path: Path) -> None:
    body = tmp_path / "body.json"
    body.write_text(json.dumps(_body()))
    records = tmp_path / "records.txt"
    env = {**os.environ, "WRK_BODY": str(body), "WRK_OUT": str(records)}
    cmd = ["wrk", "-t2", "-c2", "-d3s", "--timeout", "10s", "-s", str(SCRIPT), slow_server]
    subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=60)
    lines = records.read_text().splitlines()
    assert lines[0] == "errors 0 0 0 0"
    rows = [line.split() for line in lines[1:]]
    statuses = [int(status) for status, _ in rows]
    micros = [int(us) for _, us in rows]
    ok = [us for s, us in zip(statuses, micros, strict=True) if s == 200]
    shed = [us for s, us in zip(statuses, micros, strict=True) if s == 503]
    assert ok and shed, statuses
    assert all(us >= 450_000 for us in ok)  # each answer took the localizer's half second
    assert all(us < 450_000 for us in shed)  # a refusal comes at once
    # The shed connection waits its hint (0.9 s: 1 s of work against a 0.1 s bound) before each
    # retry: a handful of 503s in 3 s.
    # Resending at once, as hey does, it would have sent hundreds.
    assert len(shed) <= 12, len(shed)
