"""Localizer performance on this CPU: latency, throughput, FLOPs and matmul efficiency.

    .venv/bin/python bench/bench_localizer.py [--weights DIR] [--threads N] [--json OUT]

Measures, in one run so the numbers share the machine's state:
- p50 / p90 forward latency for one 1 x C x 64 x 64 map with the text features cached
  (target <= 10 ms), and p50 of the whole ``localize`` call (batcher, peaks, encoding);
- throughput at batch 16 (maps per second);
- FLOPs per forward (``torch.utils.flop_counter``, multiply-add = 2 FLOPs) and the achieved
  GFLOP/s over the machine's measured fp32 matmul GFLOP/s.
The CPU is shared, so run it when the machine is quiet and report the spread.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from thinkbot.client.maps import encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS
from thinkbot.models.localizer.inference import NetworkLocalizer
from thinkbot.models.localizer.network import load_model
from thinkbot.models.localizer.text import TextEncoder, pad_text


def _times_ms(call: Callable[[], object], n: int, warmup: int = 10) -> list[float]:
    for _ in range(warmup):
        call()
    out = []
    for _ in range(n):
        t = time.perf_counter()
        call()
        out.append((time.perf_counter() - t) * 1000.0)
    return out


def matmul_gflops(size: int = 512, reps: int = 20) -> float:
    """Best-of-3 fp32 matmul GFLOP/s on this machine at the current thread count."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    for _ in range(3):
        a @ b
    best = 0.0
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(reps):
            a @ b
        dt = time.perf_counter() - t
        best = max(best, 2 * size**3 * reps / dt / 1e9)
    return best


def synthetic_map(channels: list[str], size: int, rng: np.random.Generator) -> np.ndarray:
    """A plausible partial map: walls round the edge, a third explored, a few classes."""
    g = np.zeros((len(channels), size, size), dtype=np.float32)
    g[0, 0, :] = g[0, -1, :] = g[0, :, 0] = g[0, :, -1] = 1
    g[1, :, : size // 3] = 1
    g[2, size // 2, size // 6] = 1
    for k in rng.choice(np.arange(4, len(channels)), size=8, replace=False):
        y, x = rng.integers(1, size - 3, 2)
        g[k, y : y + 2, x : x + 2] = 1
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=Path, default=SHIPPED_WEIGHTS / "full")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = default)")
    parser.add_argument("--n", type=int, default=200, help="timed forwards per figure")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    model = load_model(args.weights)
    channels = model.config.channels
    encoder = TextEncoder()
    rng = np.random.default_rng(0)
    grid = synthetic_map(channels, 64, rng)
    x1 = torch.from_numpy(grid)[None]  # (1, C, 64, 64)
    text, mask = pad_text(encoder.encode(["Pick up the mug"]))  # cached features (1, L, 384)
    x16 = x1.repeat(16, 1, 1, 1)
    t16, m16 = text.repeat(16, 1, 1), mask.repeat(16, 1)

    with torch.inference_mode():
        with FlopCounterMode(display=False) as counter:
            model(x1, text, mask)
        flops = counter.get_total_flops()
        lat = _times_ms(lambda: model(x1, text, mask), args.n)
        batch = _times_ms(lambda: model(x16, t16, m16), max(args.n // 8, 10), warmup=3)
    gemm = matmul_gflops()

    loc = NetworkLocalizer(model, encoder, max_batch=16, batch_wait_ms=0.0)
    request = LocalizeRequest(
        map=encode_map(grid, channels), text="Pick up the mug", target=ObjectClass.Mug
    )
    try:
        e2e = _times_ms(lambda: loc.localize(request, grid), max(args.n // 2, 20))
    finally:
        loc.close()

    p50 = statistics.median(lat)
    report = {
        "weights": str(args.weights),
        "model": model.config.name,
        "channels": len(channels),
        "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "load_average_1m": round(os.getloadavg()[0], 2),  # a busy shared CPU inflates p50
        "forward_1x64x64_ms": {
            "p50": round(p50, 2),
            "p90": round(float(np.percentile(lat, 90)), 2),
            "min": round(min(lat), 2),
        },
        "localize_call_p50_ms": round(statistics.median(e2e), 2),
        "batch16_maps_per_s": round(16 / (statistics.median(batch) / 1000.0), 1),
        "gflop_per_forward": round(flops / 1e9, 4),
        "achieved_gflops": round(flops / 1e9 / (p50 / 1000.0), 2),
        "matmul_gflops": round(gemm, 1),
        "efficiency_vs_matmul": round(flops / 1e9 / (p50 / 1000.0) / gemm, 3),
        "target_p50_ms": 10.0,
        "meets_target": p50 <= 10.0,
    }
    text_out = json.dumps(report, indent=2)
    print(text_out)
    if args.json is not None:
        args.json.write_text(text_out + "\n")


if __name__ == "__main__":
    main()
