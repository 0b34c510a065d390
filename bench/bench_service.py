"""Service latency through the real client and a real socket.

Run: ``.venv/bin/python bench/bench_service.py [--requests N] [--size H] [--concurrency K]``.
Starts ``thinkbot serve`` on 127.0.0.1 (a free port), waits for /readyz, then times N
sequential /complete and /localize calls (an ``size`` x ``size`` map with 16 channels, bits-b64),
and N /localize calls spread over K threads. Prints p50/p95 in ms, and which backend/model
answered (the numbers belong to those implementations).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from serve_local import free_port, start_server

from thinkbot.client import (
    CompleteRequest,
    LocalizeRequest,
    ObjectClass,
    RetryPolicy,
    ThinkBotClient,
    encode_map,
)

CATEGORIES = [
    "obstacle",
    "explored",
    "agent",
    "visited",
    "Fridge",
    "Mug",
    "CounterTop",
    "Cabinet",
    "Sink",
    "Microwave",
    "Toaster",
    "Apple",
    "Bread",
    "Knife",
    "Cup",
    "Pan",
]


def _pct(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _report(name: str, samples: list[float]) -> None:
    print(
        f"{name:<28} n={len(samples):4d}  p50={_pct(samples, 0.5):8.2f} ms  "
        f"p95={_pct(samples, 0.95):8.2f} ms  mean={statistics.fmean(samples):8.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--concurrency", type=int, default=4)
    args = parser.parse_args()

    port = free_port()
    server = start_server(port)
    try:
        client = ThinkBotClient(f"http://127.0.0.1:{port}", retry=RetryPolicy(max_retries=0))
        rng = np.random.default_rng(0)
        grid = (rng.random((len(CATEGORIES), args.size, args.size)) > 0.9).astype(np.float32)
        localize = LocalizeRequest(
            map=encode_map(grid, CATEGORIES), text="Pick up the mug", target=ObjectClass.Mug
        )
        complete = CompleteRequest(
            task="Put a chilled mug on the dining table.",
            instructions=["Take the mug from the counter.", "Put it on the dining table."],
        )
        first_c, first_l = client.complete(complete), client.localize(localize)  # warm-up
        print(
            f"completer backend={first_c.backend}  localizer model={first_l.model}  "
            f"map={len(CATEGORIES)}x{args.size}x{args.size} bits-b64"
        )

        def timed(call: Callable[[], object]) -> float:
            start = time.perf_counter()
            call()
            return (time.perf_counter() - start) * 1000

        _report(
            "/complete sequential",
            [timed(lambda: client.complete(complete)) for _ in range(args.requests)],
        )
        _report(
            "/localize sequential",
            [timed(lambda: client.localize(localize)) for _ in range(args.requests)],
        )
        with ThreadPoolExecutor(args.concurrency) as pool:
            wall = time.perf_counter()
            samples = list(
                pool.map(lambda _: timed(lambda: client.localize(localize)), range(args.requests))
            )
            wall = time.perf_counter() - wall
        _report(f"/localize x{args.concurrency} threads", samples)
        print(
            f"/localize throughput with {args.concurrency} threads: "
            f"{args.requests / wall:.1f} req/s"
        )
        client.close()
    finally:
        server.terminate()
        server.wait(timeout=15)


if __name__ == "__main__":
    main()
