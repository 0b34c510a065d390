"""Scale-out benchmarks: /localize throughput at 1 vs 2 replicas, and eval episodes per minute
at 1 vs 2 Ray workers. Both rows of a table are measured in the same run, and the ratio to
the first row is what to read (absolute figures on a shared machine are noise).

    .venv/bin/python bench/bench_scale.py replicas [--seconds 20] [--threads 4] [--json F]
    .venv/bin/python bench/bench_scale.py ray [--episodes 16] [--json F]

replicas: `thinkbot serve --workers N` on 127.0.0.1 for N = 1, 2 (each worker gets
cores / N torch threads, what `serve` picks by default), ``--threads`` client threads send
/localize (a 16 x 64 x 64 bits-b64 map) for ``--seconds`` after a warm-up; requests per
second. ray: `thinkbot eval --ray` on a local Ray cluster with 1 and 2 workers, the models
in process in each worker; episodes per minute, and whether the rows equal.
``--json`` keeps every request's latency (replicas) or every episode row (ray).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from serve_local import THINKBOT, free_port

from thinkbot.client import (
    APIConnectionError,
    LocalizeRequest,
    NotReadyError,
    ObjectClass,
    RetryPolicy,
    ThinkBotClient,
    encode_map,
)

ROOT = Path(__file__).resolve().parent.parent
CATEGORIES = ["obstacle", "explored", "agent", "visited", "Fridge", "Mug", "CounterTop",
              "Cabinet", "Sink", "Microwave", "Toaster", "Apple", "Bread", "Knife", "Cup",
              "Pan"]  # fmt: skip


def _wait_ready(client: ThinkBotClient, server: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 240
    while True:
        try:
            client.readyz()
            return
        except (NotReadyError, APIConnectionError):
            if server.poll() is not None or time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _replica_row(workers: int, seconds: float, threads: int) -> dict[str, Any]:
    port = free_port()
    server = subprocess.Popen(
        [*THINKBOT, "serve", "--port", str(port), "--workers", str(workers),
         "--log-level", "warning"],
        cwd=ROOT, start_new_session=True,
    )  # fmt: skip
    try:
        # No retries: a failed request is counted, not hidden.
        client = ThinkBotClient(f"http://127.0.0.1:{port}", retry=RetryPolicy(max_retries=0))
        _wait_ready(client, server)
        grid = (np.random.default_rng(0).random((len(CATEGORIES), 64, 64)) > 0.9).astype(np.float32)
        request = LocalizeRequest(
            map=encode_map(grid, CATEGORIES), text="Pick up the mug", target=ObjectClass.Mug
        )
        # Warm-up until every worker answers (each loads its own models): a few seconds
        # of successful calls from all threads.
        warm_until = time.monotonic() + 5
        with ThreadPoolExecutor(threads) as pool:
            while time.monotonic() < warm_until:
                list(pool.map(lambda _: _try(client, request), range(threads * 2)))

            stop = time.monotonic() + seconds

            def worker(_: int) -> list[tuple[float, bool]]:
                out = []
                while time.monotonic() < stop:
                    start = time.perf_counter()
                    ok = _try(client, request)
                    out.append(((time.perf_counter() - start) * 1000, ok))
                return out

            wall = time.perf_counter()
            samples = [s for part in pool.map(worker, range(threads)) for s in part]
            wall = time.perf_counter() - wall
        client.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    ok = [ms for ms, good in samples if good]
    return {
        "replicas": workers,
        "requests": len(samples),
        "failed": len(samples) - len(ok),
        "req_per_s": len(ok) / wall,
        "p50_ms": statistics.median(ok) if ok else None,
        "latencies_ms": [round(ms, 3) for ms, _ in samples],
    }


def _try(client: ThinkBotClient, request: LocalizeRequest) -> bool:
    try:
        client.localize(request)
    except Exception:  # counted as a failure of the row, never hidden
        return False
    return True


def replicas(args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = [_replica_row(n, args.seconds, args.threads) for n in (1, 2)]
    base = rows[0]["req_per_s"]
    print(f"/localize throughput, {args.threads} client threads, {args.seconds:.0f} s per row "
          f"({os.cpu_count()} cores)")  # fmt: skip
    print(f"{'replicas':>8} {'req/s':>8} {'ratio':>6} {'p50 ms':>8} {'failed':>6}")
    for row in rows:
        print(f"{row['replicas']:>8} {row['req_per_s']:>8.1f} {row['req_per_s'] / base:>6.2f} "
              f"{row['p50_ms'] or float('nan'):>8.1f} {row['failed']:>6}")  # fmt: skip
    return rows


def _ray_row(workers: int, episodes: int, out: Path) -> dict[str, Any]:
    """One `thinkbot eval --ray local` run; episodes per minute from when each row streamed
    to the .jsonl (first to last row, so the actors' model loading is left out)."""
    from thinkbot.cli.evaluate import rows_path

    stream = rows_path(out, "full")
    cmd = [*THINKBOT, "eval", "--episodes", str(episodes), "--ray", "local",
           "--ray-workers", str(workers), "--json", str(out)]  # fmt: skip
    driver = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, start_new_session=True)
    seen: list[float] = []
    while driver.poll() is None:
        lines = stream.read_text().count("\n") if stream.exists() else 0
        seen += [time.monotonic()] * (lines - len(seen))
        time.sleep(0.05)
    if driver.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {driver.returncode}")
    span = seen[-1] - seen[0] if len(seen) > 1 else float("nan")
    return {
        "workers": workers,
        "episodes": episodes,
        "episodes_per_min": 60.0 * (len(seen) - 1) / span,
        "rows": stream.read_text().splitlines(),
    }


def ray_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    tmp = Path(tempfile.mkdtemp(prefix="bench-ray-"))
    rows = [_ray_row(n, args.episodes, tmp / f"ray{n}.json") for n in (1, 2)]
    base = rows[0]["episodes_per_min"]
    same = rows[0]["rows"] == rows[1]["rows"]
    print(f"thinkbot eval --ray local, GridHome valid_seen, {args.episodes} episodes per row "
          f"({os.cpu_count()} cores); rows identical across runs: {same}")  # fmt: skip
    print(f"{'workers':>7} {'episodes/min':>12} {'ratio':>6}")
    for row in rows:
        print(f"{row['workers']:>7} {row['episodes_per_min']:>12.1f} "
              f"{row['episodes_per_min'] / base:>6.2f}")  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    rep = sub.add_parser("replicas", help="/localize throughput at 1 vs 2 replicas")
    rep.add_argument("--seconds", type=float, default=20.0)
    rep.add_argument("--threads", type=int, default=4)
    rep.add_argument("--json", type=Path)
    ray = sub.add_parser("ray", help="eval episodes per minute at 1 vs 2 Ray workers")
    ray.add_argument("--episodes", type=int, default=16)
    ray.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = replicas(args) if args.what == "replicas" else ray_rows(args)
    if args.json:
        args.json.write_text(json.dumps({"command": " ".join(sys.argv), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
