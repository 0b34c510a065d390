#!/usr/bin/env bash
# Installs ThinkBot, starts the service on 127.0.0.1, sends it one /complete and one
# /localize request with the client library, prints the answers, and stops it.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck source=scripts/setup.sh
source "$ROOT/scripts/setup.sh" service,sim

PORT="${THINKBOT_DEMO_PORT:-$("$PY" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}"
LOG="$(mktemp)"
"$VENV/bin/thinkbot" serve --host 127.0.0.1 --port "$PORT" --log-level warning >"$LOG" 2>&1 &
SERVER=$!
trap 'kill "$SERVER" 2>/dev/null || true; wait "$SERVER" 2>/dev/null || true; rm -f "$LOG"' EXIT

THINKBOT_BASE_URL="http://127.0.0.1:$PORT" "$PY" - <<'PYEOF'
import time

import numpy as np

from thinkbot.client import (
    CompleteRequest, LocalizeRequest, NotReadyError, ObjectClass, ObservedObject,
    ThinkBotClient, ThinkBotError, encode_map,
)

with ThinkBotClient() as tb:
    deadline = time.monotonic() + 180
    while True:  # the service loads its models in the background
        try:
            tb.readyz()
            break
        except (NotReadyError, ThinkBotError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
    print(f"ThinkBot service ready at {tb.base_url}\n")

    done = tb.complete(CompleteRequest(
        task="Put a chilled mug on the dining table.",
        instructions=["Take the mug from the counter.", "Put it on the dining table."],
        observed=[ObservedObject(object=ObjectClass.Mug, x=2, y=5),
                  ObservedObject(object=ObjectClass.Fridge, x=8, y=1)],
    ))
    print(f"POST /complete  backend={done.backend}  {done.latency_ms:.1f} ms")
    print(f"  thought chain: {done.thought_chain}")
    for g in done.subgoals:
        print(f"  - {g.action.value} {g.object.value}{' (recovered)' if g.recovered else ''}")

    grid = np.zeros((4, 10, 12), dtype=np.float32)  # (C, H, W): obstacle, explored, Mug, Fridge
    grid[0, 0, :] = 1
    grid[1, :6, :] = 1
    grid[2, 5, 2] = 1
    grid[3, 1, 8] = 1
    found = tb.localize(LocalizeRequest(
        map=encode_map(grid, ["obstacle", "explored", "Mug", "Fridge"]),
        text="Pick up the mug", target=ObjectClass.Mug,
    ))
    print(f"\nPOST /localize  model={found.model}  {found.latency_ms:.1f} ms")
    print(f"  best cell x={found.best.x} y={found.best.y} score={found.best.score:.3f}, "
          f"uncertainty={found.uncertainty:.3f}")
PYEOF
