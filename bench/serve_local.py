"""``thinkbot serve`` as its own process for a benchmark: the command, a free port, readiness.

The benchmarks that measure through a real socket (bench_service, bench_load, bench_scale)
start the server the same way, so they share this instead of each keeping a copy.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
# The CLI through this interpreter, so the benchmark's venv serves (no PATH lookup).
THINKBOT = [sys.executable, "-c", "from thinkbot.cli.app import main; main()"]


def free_port() -> int:
    """A port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def start_server(
    port: int, env: dict[str, str] | None = None, ready_s: float = 240.0
) -> subprocess.Popen[bytes]:
    """``thinkbot serve`` on 127.0.0.1:``port`` (``env`` replaces the environment when
    given), returned once ``/readyz`` is 200; killed and raised on if it exits first or
    is not ready within ``ready_s`` (the models load in the background at start-up)."""
    cmd = [*THINKBOT, "serve", "--host", "127.0.0.1", "--port", str(port),
           "--log-level", "warning"]  # fmt: skip
    server = subprocess.Popen(cmd, cwd=ROOT, env=env)
    deadline = time.monotonic() + ready_s
    while True:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=2).status_code == 200:
                return server
        except httpx.TransportError:
            pass
        if time.monotonic() > deadline or server.poll() is not None:
            server.kill()
            raise RuntimeError("thinkbot serve did not become ready")
        time.sleep(0.3)
