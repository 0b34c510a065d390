"""``thinkbot view DIR``: the viewer page on loopback, traces sent one at a time.

The standard library's threading HTTP server is enough: one person, one browser, a few
hundred small JSON files read once at start-up.
"""

from __future__ import annotations

import json
import re
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from thinkbot.agent.trace import Trace
from thinkbot.agent.viewer import Loaded, load, page

_TRACE_PATH = re.compile(r"^/trace/(\d+)\.json$")


class ViewerServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address: tuple[str, int], loaded: Loaded, traces: list[Trace]) -> None:
        super().__init__(address, _Handler)
        self.loaded = loaded
        self.traces = traces
        self.html = page(loaded.rows, traces, inline=False).encode()

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host!s}:{port}/"

    def start(self) -> threading.Thread:
        """Serves in a background thread (tests, and a CLI that prints then waits)."""
        thread = threading.Thread(target=self.serve_forever, name="thinkbot-view", daemon=True)
        thread.start()
        return thread


class _Handler(BaseHTTPRequestHandler):
    server: ViewerServer

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0].split("#", 1)[0]
        if path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, "text/html; charset=utf-8", self.server.html)
            return
        m = _TRACE_PATH.match(path)
        if m and int(m.group(1)) < len(self.server.traces):
            body = json.dumps(self.server.traces[int(m.group(1))], separators=(",", ":"))
            self._send(HTTPStatus.OK, "application/json", body.encode())
            return
        self._send(
            HTTPStatus.NOT_FOUND,
            "text/plain; charset=utf-8",
            f"no such page: {path} (the viewer is at /)\n".encode(),
        )

    def _send(self, status: HTTPStatus, ctype: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:
        pass  # a quiet terminal: the CLI prints the one line that matters (the URL)


def make_server(root: Path, host: str = "127.0.0.1", port: int = 8765) -> ViewerServer:
    """A server for the traces under ``root`` (port 0 picks a free one)."""
    loaded, traces = load(root)
    return ViewerServer((host, port), loaded, traces)
