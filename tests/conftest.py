"""Shared pytest configuration; area fixtures live beside their tests.

Service fixtures here: ``make_client`` (the real app in process, models loaded) and
``live_server`` (``thinkbot serve`` in a subprocess on 127.0.0.1, a free port).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
# Regenerate committed snapshots (OpenAPI document, README settings table) instead of
# comparing against them: THINKBOT_UPDATE_SNAPSHOTS=1 pytest tests/test_service_openapi.py ...
UPDATE_SNAPSHOTS = os.environ.get("THINKBOT_UPDATE_SNAPSHOTS") == "1"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


def wait_ready(get: Callable[[str], Any], timeout_s: float = 120.0) -> None:
    """Polls ``/readyz`` until 200: the app loads its models in the background."""
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        try:
            response = get("/readyz")
        except OSError as exc:  # the server socket is not listening yet
            last = repr(exc)
        else:
            if response.status_code == 200:
                return
            last = response.text
        time.sleep(0.05)
    raise TimeoutError(f"service not ready after {timeout_s} s: {last}")


@pytest.fixture
def make_client() -> Iterator[Callable[..., Any]]:
    """``make_client(settings=None, **doubles)`` -> a ready ``TestClient`` on a fresh app.

    ``doubles`` (completer=..., localizer=...) are for fault injection only.
    """
    from fastapi.testclient import TestClient

    from thinkbot.service import create_app

    with ExitStack() as stack:

        def make(settings: Any = None, **doubles: Any) -> TestClient:
            client = stack.enter_context(
                TestClient(create_app(settings, **doubles), raise_server_exceptions=False)
            )
            wait_ready(client.get)
            return client

        yield make


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@pytest.fixture(scope="session")
def live_server() -> Iterator[str]:
    """``thinkbot serve`` as its own process on 127.0.0.1; yields the base URL."""
    import httpx

    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("THINKBOT_")}
    cmd = [
        sys.executable,
        "-c",
        "from thinkbot.agent.cli import main; main()",
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--log-level",
        "warning",
    ]
    # A file, not a pipe: a full pipe would block the server once its log grows.
    log = tempfile.TemporaryFile()  # noqa: SIM115 (closed in the finally below)
    proc = subprocess.Popen(cmd, cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    base_url = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base_url, timeout=5.0) as http:

            def get(path: str) -> httpx.Response:
                if proc.poll() is not None:
                    log.seek(0)
                    out = log.read().decode(errors="replace")
                    raise RuntimeError(f"thinkbot serve exited with {proc.returncode}:\n{out}")
                try:
                    return http.get(path)
                except httpx.TransportError as exc:
                    raise OSError(str(exc)) from exc

            wait_ready(get)
        yield base_url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
