"""Replicas behind one address: `thinkbot serve --workers 2`, and one killed under load.

Everything is real: the `thinkbot serve` command, uvicorn's worker processes on one socket,
the ThinkBot client with its default retry policy. The only addition is a transport wrapper
that counts what the client had to retry, so the test can show the kill was felt.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.conftest import free_port, stop_process_group
from thinkbot.cli.serve import worker_threads
from thinkbot.cli.service_runner import wait_ready
from thinkbot.client import (
    CompleteRequest,
    LocalizeRequest,
    ObjectClass,
    ObservedObject,
    ThinkBotClient,
    encode_map,
)

pytestmark = pytest.mark.slow

REQUESTS = 160
THREADS = 6
KILL_AFTER = 40  # answered requests before one replica is killed


def test_worker_threads_split_the_cores() -> None:
    assert worker_threads(cores=2, workers=2) == 1
    assert worker_threads(cores=16, workers=4) == 4
    assert worker_threads(cores=2, workers=8) == 1  # never zero: 0 means torch's default


def _wait_listening(port: int, server: subprocess.Popen[bytes], timeout_s: float = 180) -> None:
    import socket

    deadline = time.monotonic() + timeout_s
    while True:
        assert server.poll() is None, "thinkbot serve exited during start-up"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            assert time.monotonic() < deadline, "thinkbot serve never listened"
            time.sleep(0.2)


def _children(pid: int) -> list[int]:
    """uvicorn's worker processes: the spawned children of its supervisor."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and "spawn_main" in cmdline:
            found.append(int(entry.name))
    return sorted(found)


def _connections(pid: int, port: int) -> int:
    """Established TCP connections that process ``pid`` holds on local ``port``."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    count = 0
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local_port = int(fields[1].split(":")[1], 16)
        if local_port == port and fields[3] == "01" and fields[9] in inodes:
            count += 1
    return count


class CountingTransport(httpx.BaseTransport):
    """The real HTTP transport, counting connection errors and 5xx answers (retries)."""

    def __init__(self) -> None:
        self._inner = httpx.HTTPTransport()
        self._lock = threading.Lock()
        self.failures = 0

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        try:
            response = self._inner.handle_request(request)
        except httpx.TransportError:
            with self._lock:
                self.failures += 1
            raise
        if response.status_code >= 500:
            with self._lock:
                self.failures += 1
        return response

    def close(self) -> None:
        self._inner.close()


@pytest.fixture
def replicas(tmp_path: Path) -> Iterator[tuple[str, int, subprocess.Popen[bytes]]]:
    port = free_port()
    log = (tmp_path / "serve.log").open("wb")
    server = subprocess.Popen(
        [sys.executable, "-c", "from thinkbot.cli.app import main; main()", "serve",
         "--workers", "2", "--port", str(port), "--log-level", "warning"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        yield f"http://127.0.0.1:{port}", port, server
    finally:
        stop_process_group(server)
        log.close()


def _requests() -> tuple[CompleteRequest, LocalizeRequest]:
    grid = np.zeros((4, 12, 12), dtype=np.float32)  # obstacle, explored, Mug, Fridge
    grid[0, 0, :] = 1
    grid[1, :7, :] = 1
    grid[2, 5, 2] = 1
    grid[3, 1, 8] = 1
    complete = CompleteRequest(
        task="Put a chilled mug on the dining table.",
        instructions=["Take the mug from the counter.", "Put it on the dining table."],
        observed=[
            ObservedObject(object=ObjectClass.Mug, x=2, y=5),
            ObservedObject(object=ObjectClass.Fridge, x=8, y=1),
        ],
    )
    localize = LocalizeRequest(
        map=encode_map(grid, ["obstacle", "explored", "Mug", "Fridge"]),
        text="Pick up the mug",
        target=ObjectClass.Mug,
    )
    return complete, localize


def test_a_killed_replica_loses_no_request(
    replicas: tuple[str, int, subprocess.Popen[bytes]],
) -> None:
    url, port, server = replicas
    transport = CountingTransport()
    _wait_listening(port, server)
    with ThinkBotClient(http_client=httpx.Client(base_url=url, transport=transport)) as client:
        wait_ready(client)
        deadline = time.monotonic() + 120
        while len(_children(server.pid)) < 2:
            assert time.monotonic() < deadline, "uvicorn did not start 2 workers"
            time.sleep(0.2)
        workers = _children(server.pid)
        complete, localize = _requests()
        # The answers every replica must give (the service is deterministic).
        want_steps = client.complete(complete).subgoals
        want_best = client.localize(localize).best

        answered = 0
        lock = threading.Lock()
        killed: list[int] = []

        def one(i: int) -> bool:
            nonlocal answered
            if i % 2:
                ok = client.complete(complete).subgoals == want_steps
            else:
                best = client.localize(localize).best
                ok = (best.x, best.y) == (want_best.x, want_best.y)
            with lock:
                answered += 1
                if answered == KILL_AFTER:
                    # The replica holding the most client connections, so the kill is felt.
                    victim = max(workers, key=lambda pid: _connections(pid, port))
                    os.kill(victim, signal.SIGKILL)
                    killed.append(victim)
            return ok

        with ThreadPoolExecutor(THREADS) as pool:
            results = list(pool.map(one, range(REQUESTS)))

    assert killed, "the load run ended before a replica was killed"
    # Every request came back (a lost one would have raised out of pool.map), and right.
    assert len(results) == REQUESTS and all(results), "a replica gave a wrong answer"
    assert transport.failures >= 1, "the kill was never felt by the client (nothing retried)"
    # uvicorn's supervisor replaces the dead worker.
    deadline = time.monotonic() + 60
    while True:
        now = _children(server.pid)
        if len(now) == 2 and killed[0] not in now:
            break
        assert time.monotonic() < deadline, f"no replacement worker: {now}"
        time.sleep(0.5)
