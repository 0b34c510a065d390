"""CPU per answer of ``thinkbot serve`` configurations side by side (issue 14).

    .venv/bin/python bench/bench_cpu_per_answer.py [--rounds 2] [--json OUT]

Starts one server per configuration (the localizer in its own process, the default, and in a
worker thread of the server, ``THINKBOT_LOCALIZER_PROCESS=false``), all with one torch thread
and the admission gate off (every request is answered, so the answers are comparable), then
drives them in turns with ``hey`` (``-n`` requests at concurrency 1 and 32, the bench's
64-channel 64 x 64 map), so a shared CPU's drifting load falls on each alike. Per answer: the
CPU of every thread of the server and of its children (``/proc/*/task/*/schedstat``), the
event loop's (the server's main thread) apart, how many times the work threads moved between
CPUs, the p50 latency and the answered rate.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_localizer import TEXT, synthetic_map
from serve_local import free_port, start_server

from thinkbot.client.maps import encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS
from thinkbot.models.localizer.network import load_model

CONFIGS = {"process": {}, "thread": {"THINKBOT_LOCALIZER_PROCESS": "false"}}
LEVELS = ((1, 150), (32, 600))  # (concurrency, requests)


def _pids(root: int) -> list[int]:
    out = [root]
    for task in Path(f"/proc/{root}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return out


def _threads(root: int) -> dict[int, tuple[int, int]]:
    """Thread id -> (CPU ns, migrations), for the server and its children."""
    out = {}
    for pid in _pids(root):
        for task in Path(f"/proc/{pid}/task").iterdir():
            try:
                ns = int((task / "schedstat").read_text().split()[0])
                sched = (task / "sched").read_text().splitlines()
            except OSError:
                continue
            moves = next(int(s.split()[-1]) for s in sched if s.startswith("se.nr_migrations"))
            out[int(task.name)] = (ns, moves)
    return out


def _drive(url: str, body: Path, concurrency: int, n: int, root: int) -> dict[str, Any]:
    before, start = _threads(root), time.perf_counter()
    cmd = ["hey", "-n", str(n), "-c", str(concurrency), "-m", "POST", "-T", "application/json",
           "-D", str(body), "-o", "csv", url]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=900)
    wall, after = time.perf_counter() - start, _threads(root)
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    ok = [float(r["response-time"]) * 1000 for r in rows if r["status-code"] == "200"]
    k = max(len(ok), 1)
    used = {t: ((v[0] - before.get(t, (0, 0))[0]) / 1e6 / k, v[1] - before.get(t, (0, 0))[1])
            for t, v in after.items()}  # fmt: skip
    work = [(ms, moves) for t, (ms, moves) in used.items() if t != root and ms > 0.1]
    return {
        "concurrency": concurrency,
        "answered": len(ok),
        "answered_per_s": round(len(ok) / wall, 1),
        "p50_ms": round(statistics.median(ok), 1) if ok else None,
        "cpu_ms_per_answer": round(sum(ms for ms, _ in used.values()), 2),
        "event_loop_cpu_ms_per_answer": round(used.get(root, (0.0, 0))[0], 2),
        "work_threads_cpu_ms_per_answer": round(sum(ms for ms, _ in work), 2),
        "work_threads": len(work),
        "migrations_per_answer": round(sum(m for _, m in work) / k, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    model = load_model(SHIPPED_WEIGHTS / "full")
    categories = model.config.channels[:64]
    grid = synthetic_map(categories, 64, np.random.default_rng(0))
    request = LocalizeRequest(map=encode_map(grid, categories), text=TEXT, target=ObjectClass.Mug)
    base = {**os.environ, "THINKBOT_LOCALIZER__THREADS": "1",
            "THINKBOT_BACKPRESSURE__LOCALIZE_MAX_WAIT_MS": "0",
            "THINKBOT_BACKPRESSURE__LOCALIZE_MAX_QUEUE": "64"}  # fmt: skip
    servers = {}
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        body = Path(tmp) / "localize.json"
        body.write_bytes(request.model_dump_json(exclude_unset=True).encode())
        try:
            for name, env in CONFIGS.items():
                port = free_port()
                server = start_server(port, {**base, **env})
                servers[name] = (server, f"http://127.0.0.1:{port}/localize")
                _drive(servers[name][1], body, 8, 200, server.pid)  # warm-up
            for r in range(args.rounds):
                for concurrency, n in LEVELS:
                    for name, (server, url) in servers.items():
                        row = {"round": r, "config": name,
                               **_drive(url, body, concurrency, n, server.pid),
                               "load_1m": round(os.getloadavg()[0], 2)}  # fmt: skip
                        rows.append(row)
                        print(json.dumps(row), flush=True)
        finally:
            for server, _ in servers.values():
                server.terminate()
                server.wait(timeout=30)
    if args.json is not None:
        args.json.write_text(json.dumps({"rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
