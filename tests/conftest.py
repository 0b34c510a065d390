"""Shared pytest configuration; area fixtures live beside their tests.

Service fixtures here: ``make_client`` (the real app in process, models loaded) and
``live_server`` (``thinkbot serve`` in a subprocess on 127.0.0.1, a free port).

ALFRED data: every test that reads it takes the ``alfred_dir`` fixture (or ``alfred_tarball``
for the few that read the lite tarball itself), so all of them find it the same way
(``$THINKBOT_ALFRED``, else ``../shared/alfred`` beside the checkout) and skip with the same
message, which says where the data comes from (README "ALFRED data").
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, ExitStack, contextmanager
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
# Regenerate committed snapshots (OpenAPI document, README settings table) instead of
# comparing against them: THINKBOT_UPDATE_SNAPSHOTS=1 pytest tests/test_service_openapi.py ...
UPDATE_SNAPSHOTS = os.environ.get("THINKBOT_UPDATE_SNAPSHOTS") == "1"

ALFRED_ENV = "THINKBOT_ALFRED"
ALFRED_JSON = "json_2.1.0"


def alfred_path() -> Path:
    """Where the tests look for ALFRED: ``$THINKBOT_ALFRED``, else ``../shared/alfred``."""
    configured = os.environ.get(ALFRED_ENV)
    return Path(configured).expanduser() if configured else REPO_ROOT.parent / "shared" / "alfred"


def alfred_skip_reason(path: Path) -> str:
    """The one skip message of every ALFRED test: what is missing and how to provide it."""
    return (
        f"no ALFRED data at {path}: set {ALFRED_ENV} to a folder holding {ALFRED_JSON}/, "
        "layouts/ and splits/ (or alfred_lite.tar.gz); README.md 'ALFRED data' says where "
        "ALFRED's JSON comes from"
    )


def _has_alfred(path: Path) -> bool:
    # The layouts open_alfred accepts: an ALFRED-like root, a real checkout (data/...), the
    # unpacked lite folder, the lite tarball, or a folder that holds the tarball.
    if path.is_file():
        return path.name.endswith(".tar.gz")
    roots = (path, path / "data", path / "alfred_lite")
    return any((r / ALFRED_JSON).is_dir() for r in roots) or any(path.glob("alfred*.tar.gz"))


@pytest.fixture(scope="session")
def alfred_skip_message() -> Callable[[Path], str]:
    """``alfred_skip_reason``, for the test that holds the README to the same words."""
    return alfred_skip_reason


@pytest.fixture(scope="session")
def alfred_dir() -> Path:
    """The ALFRED data the tests read (any layout ``open_alfred`` accepts), or a skip."""
    path = alfred_path()
    if not _has_alfred(path):
        pytest.skip(alfred_skip_reason(path))
    return path


@pytest.fixture(scope="session")
def alfred_tarball(alfred_dir: Path) -> Path:
    """``alfred_lite.tar.gz`` itself, for the tests of the tarball reader and its cache."""
    if alfred_dir.is_file():
        return alfred_dir
    found = sorted(alfred_dir.glob("alfred*.tar.gz"))
    if not found:
        pytest.skip(
            f"{alfred_dir} holds ALFRED unpacked; this test reads the lite tarball "
            f"(alfred_lite.tar.gz): point {ALFRED_ENV} at the folder that holds it"
        )
    return found[0]


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """Tiny models gain nothing from threads, and on a busy shared CPU they lose a lot: the
    localizer tests run theirs on one torch thread and restore the count after."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(autouse=True)
def torch_threads_unchanged() -> Iterator[None]:
    """Every test ends with torch's thread count it started with, or fails at teardown.

    Why: the localizer's bits depend on the count (a 48x48 map's top-k scores are 6e-8 apart
    between 1 and 2 threads), and the service tests compare a child process's answer (torch's
    default count) with the parent's. A test that left the parent's count changed made a later
    one fail by test order (test_localizer_batch_invariance left it at 1, and
    test_service_localizer_process's byte comparison failed after it). Failing here names the
    test that leaked; the count is restored first, so the tests after it are not affected.
    Only checked once torch is imported: importing it here would slow every other test."""
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    yield
    if torch is None or before is None:
        return
    after = torch.get_num_threads()
    if after != before:
        torch.set_num_threads(before)
        pytest.fail(
            f"the test left torch's thread count at {after} (it started at {before}): "
            "use the one_torch_thread fixture, which restores it"
        )


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


def last_line_per_hash_seed(
    code: str, seeds: tuple[str, ...], timeout_s: float = 300.0
) -> set[str]:
    """The last line ``python -c code`` prints, once per ``PYTHONHASHSEED`` in ``seeds``:
    one element when nothing the code prints follows a set's iteration order."""
    lines = set()
    for seed in seeds:
        out = subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "PYTHONHASHSEED": seed},
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        lines.add(out.stdout.strip().splitlines()[-1])
    return lines


def run_on_alfred(command: list[str], alfred_dir: Path, json_out: Path, *options: str) -> Any:
    """``thinkbot COMMAND --alfred DIR --split valid_seen OPTIONS --json OUT`` in process, as
    the CLI tests of the ALFRED commands (eval, bench completer, sim alfred-replay) run them;
    asserts it exits 0 and returns typer's result for its output."""
    from typer.testing import CliRunner

    from thinkbot.cli.app import app

    alfred = ["--alfred", str(alfred_dir), "--split", "valid_seen"]
    result = CliRunner().invoke(app, [*command, *alfred, *options, "--json", str(json_out)])
    assert result.exit_code == 0, result.output
    return result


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


def stop_process(proc: subprocess.Popen[bytes], timeout_s: float = 15.0) -> None:
    """Stops a server the tests started: SIGTERM, then SIGKILL if it has not exited after
    ``timeout_s``; always reaped, so no zombie outlives the test."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def stop_process_group(proc: subprocess.Popen[bytes]) -> None:
    """Stops a process started with ``start_new_session=True`` and everything it started
    (uvicorn's workers, a Ray node's daemons): SIGTERM to its group, SIGKILL after 30 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@contextmanager
def serve_process(args: list[str], settings: dict[str, str] | None = None) -> Iterator[str]:
    """Runs ``args``, a ``thinkbot serve`` command line with ``{port}`` where its port goes
    (a free one on 127.0.0.1), as its own process without the caller's THINKBOT_* settings
    (``settings``, THINKBOT_* variables, replace them); yields the base URL once ``/readyz``
    is 200, and stops the process after."""
    import httpx

    port = free_port()
    args = [a.replace("{port}", str(port)) for a in args]

    env = {k: v for k, v in os.environ.items() if not k.startswith("THINKBOT_")}
    env.update(settings or {})
    # A file, not a pipe: a full pipe would block the server once its log grows.
    log = tempfile.TemporaryFile()  # noqa: SIM115 (closed in the finally below)
    proc = subprocess.Popen(args, cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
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
        stop_process(proc)
        log.close()


@pytest.fixture(scope="session")
def start_server() -> Callable[[list[str]], AbstractContextManager[str]]:
    """``start_server(args)``: ``serve_process`` for tests that start their own server."""
    return serve_process


# ``thinkbot serve`` on 127.0.0.1 at the free port ``serve_process`` fills in.
SERVE_ARGS = [
    sys.executable,
    "-c",
    "from thinkbot.cli.app import main; main()",
    "serve",
    "--host",
    "127.0.0.1",
    "--port",
    "{port}",
    "--log-level",
    "warning",
]


@pytest.fixture(scope="session")
def live_server() -> Iterator[str]:
    """``thinkbot serve`` as its own process on 127.0.0.1; yields the base URL."""
    with serve_process(SERVE_ARGS) as base_url:
        yield base_url


# Headless chromium flags that work in this sandboxed, offline container as root.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="session")
def launch_chromium() -> Callable[..., AbstractContextManager[Any]]:
    """Debian's chromium under Playwright: ``with launch_chromium(**options) as context`` gives
    a persistent context on a fresh profile. Skips, naming what to install, when either is
    missing: the browser tests (docs page, viewer) share this one way to start it."""
    import shutil

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(chromium).exists():
        pytest.skip("needs Debian's chromium: apt-get install chromium (scripts/system_deps.sh)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="needs playwright: pip install -e '.[dev]'"
    )

    @contextmanager
    def launch(**options: Any) -> Iterator[Any]:
        with tempfile.TemporaryDirectory() as profile, sync_api.sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=chromium, headless=True, args=CHROMIUM_FLAGS, **options
            )
            try:
                yield context
            finally:
                context.close()

    return launch
