"""Where the planning service runs for an evaluation: in process, on loopback, or elsewhere.

All three give the executor the same ``ThinkBotClient``; only its transport differs:

- ``in_process()``: the FastAPI app behind Starlette's ``TestClient`` (an ``httpx.Client``
  whose transport calls the ASGI app directly), with the app's lifespan run, so the real
  routes, validation and models answer without sockets;
- ``local_server()``: a real uvicorn on a free 127.0.0.1 port in a background thread, and
  a client talking HTTP to it (what ``thinkbot demo`` and the HTTP benchmark use);
- ``remote(url)``: a client for a service someone else started.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from thinkbot.client import NotReadyError, ThinkBotClient
from thinkbot.client.schema import (
    LocalizeOptions,
    LocalizeRequest,
    LocalizerModel,
    MapChannel,
    ObjectClass,
)

READY_TIMEOUT_S = 180.0  # the localizer's text encoder loads in the background at start-up


def wait_ready(client: ThinkBotClient, timeout_s: float = READY_TIMEOUT_S) -> None:
    """Blocks until /readyz says the models are loaded; raises with the service's reason."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            client.readyz()
            return
        except NotReadyError as exc:
            if "failed" in str(exc) or time.monotonic() > deadline:
                raise RuntimeError(f"the ThinkBot service is not ready: {exc}") from exc
        time.sleep(0.1)


def _build_app(settings: Any | None = None) -> Any:
    # Imported here: the service pulls torch and FastAPI, which `thinkbot --help` must not.
    from thinkbot.service import create_app

    return create_app(settings) if settings is not None else create_app()


@contextmanager
def in_process(settings: Any | None = None) -> Iterator[ThinkBotClient]:
    """A client whose requests go straight into the app (no sockets), lifespan included."""
    from fastapi.testclient import TestClient

    app = _build_app(settings)
    with TestClient(app) as http, ThinkBotClient(http_client=http) as client:
        wait_ready(client)
        yield client


def _free_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))  # the kernel picks a free port; we keep the socket open
    return sock


@contextmanager
def local_server(
    settings: Any | None = None, *, start_timeout_s: float = 120.0
) -> Iterator[tuple[str, ThinkBotClient]]:
    """A real uvicorn on 127.0.0.1 in a background thread; yields (base URL, client)."""
    import uvicorn

    app = _build_app(settings)
    sock = _free_socket()
    port = int(sock.getsockname()[1])
    config = uvicorn.Config(app, log_level="warning", lifespan="on", access_log=False)
    server = uvicorn.Server(config)
    thread = threading.Thread(
        target=server.run, kwargs={"sockets": [sock]}, name="thinkbot-uvicorn", daemon=True
    )
    thread.start()
    deadline = time.monotonic() + start_timeout_s
    while not server.started:
        if not thread.is_alive():
            raise RuntimeError("the ThinkBot service thread exited during start-up (see its log)")
        if time.monotonic() > deadline:
            server.should_exit = True
            raise RuntimeError(f"the ThinkBot service did not start within {start_timeout_s:.0f} s")
        time.sleep(0.05)
    url = f"http://127.0.0.1:{port}"
    try:
        with ThinkBotClient(url) as client:
            wait_ready(client)
            yield url, client
    finally:
        server.should_exit = True
        thread.join(timeout=15)
        sock.close()


@contextmanager
def remote(url: str) -> Iterator[ThinkBotClient]:
    """A client for a service already running at ``url``."""
    if not url.startswith(("http://", "https://")):
        raise ValueError(f"--service must be an http(s) URL, got {url!r}")
    with ThinkBotClient(url.rstrip("/")) as client:
        wait_ready(client)
        yield client


def localizer_available(client: ThinkBotClient, model: LocalizerModel | None) -> bool:
    """Whether the service can answer /localize with ``model`` (trained weights ship
    separately from the code, so a fresh checkout may lack them)."""
    from thinkbot.client import ThinkBotError
    from thinkbot.client.maps import encode_map

    probe = encode_map(np.zeros((1, 2, 2), dtype=np.uint8), [MapChannel.EXPLORED.value])
    request = LocalizeRequest(
        map=probe,
        text="find the mug",
        target=ObjectClass.Mug,
        options=LocalizeOptions(model=model),
    )
    try:
        client.localize(request)
    except ThinkBotError:
        return False
    return True
