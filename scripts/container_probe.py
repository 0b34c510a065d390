"""Smoke probe run INSIDE the ThinkBot container by scripts/container.sh smoke.

The container has no network (not even a published port), so the probe talks to the
service on the container's own loopback with the standard library only: it checks the
wire as any client would see it, independent of thinkbot.client. Exit status 0 = healthy.
"""

from __future__ import annotations

import json
import os
import sys
import time
import urllib.error
import urllib.request

BASE = "http://127.0.0.1:8000"
READY_TIMEOUT_S = 240.0  # the text encoder loads in the background at start-up


def _call(method: str, path: str, body: dict[str, object] | None = None) -> tuple[int, dict]:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(
        BASE + path, data=data, method=method, headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"{}")


def _wait_ready() -> float:
    start = time.monotonic()
    while True:
        try:
            status, body = _call("GET", "/readyz")
        except (urllib.error.URLError, ConnectionError):
            status, body = 0, {}  # uvicorn is not listening yet
        if status == 200:
            return time.monotonic() - start
        if time.monotonic() - start > READY_TIMEOUT_S:
            sys.exit(f"/readyz still {status} after {READY_TIMEOUT_S:.0f} s: {body}")
        time.sleep(0.5)


def main() -> None:
    uid = os.getuid()
    if uid == 0:
        sys.exit("the service runs as root inside the image")
    ready_s = _wait_ready()
    print(f"/readyz 200 after {ready_s:.1f} s (uid {uid})")

    status, done = _call(
        "POST",
        "/complete",
        {
            "task": "Put a chilled mug on the dining table.",
            "instructions": ["Take the mug from the counter.", "Put it on the dining table."],
            "observed": [{"object": "Mug", "x": 2, "y": 5}, {"object": "Fridge", "x": 8, "y": 1}],
        },
    )
    if status != 200 or not done.get("subgoals"):
        sys.exit(f"/complete answered {status}: {done}")
    steps = ", ".join(f"{g['action']} {g['object']}" for g in done["subgoals"])
    print(f"/complete 200 ({done['backend']}): {steps}")

    # (C, H, W) = (obstacle, explored, Mug) on a 6 x 8 grid, the mug seen at x=2, y=4.
    height, width = 6, 8
    obstacle = [[1.0 if y == 0 else 0.0 for _ in range(width)] for y in range(height)]
    explored = [[1.0] * width for _ in range(height)]
    mug = [[1.0 if (x, y) == (2, 4) else 0.0 for x in range(width)] for y in range(height)]
    status, found = _call(
        "POST",
        "/localize",
        {
            "map": {
                "categories": ["obstacle", "explored", "Mug"],
                "height": height,
                "width": width,
                "encoding": "list",
                "data": [obstacle, explored, mug],
            },
            "text": "Pick up the mug",
            "target": "Mug",
        },
    )
    if status != 200 or "best" not in found:
        sys.exit(f"/localize answered {status}: {found}")
    best = found["best"]
    print(f"/localize 200 ({found['model']}): best cell x={best['x']} y={best['y']}")


if __name__ == "__main__":
    main()
