"""Localizer performance on this CPU: latency, throughput, FLOPs and matmul efficiency.

    .venv/bin/python bench/bench_localizer.py [--weights DIR] [--threads N] [--json OUT]

Measures, in one run so the numbers share the machine's state:
- the fp32 matmul GFLOP/s of this machine at the same thread count (the ceiling);
- FLOPs per forward (``torch.utils.flop_counter`` on the module, multiply-add = 2 FLOPs):
  the network's arithmetic as specified, the numerator of every efficiency below;
- p50 latency of one 1 x C x 64 x 64 map, text features cached, for the module forward
  (``LocalizerNet.__call__``, the baseline row), the eager ``fused_forward`` and the
  compiled one the service runs (``compiled_fused_forward``: the same bits);
- throughput at batch 16 (maps per second) for all three, and the efficiency
  (module FLOPs / time) / matmul rate; the issue's target is >= 0.40 for the batched forward,
  checked on the serving (compiled) forward;
- p50 of the whole in-process ``localize`` call (batcher hand-off, peaks, heatmap encoding)
  and how far it sits above the forward it runs, the compiled one (target: at most 2 ms;
  ``localize_minus_fused_ms`` is the same against the eager forward, the earlier row).
The CPU is shared, so the ratios are the figures to compare between runs, not the times.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from thinkbot.client.maps import decode_map, encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS
from thinkbot.models.localizer.fused_forward import compiled_fused_forward, fused_forward
from thinkbot.models.localizer.inference import NetworkLocalizer
from thinkbot.models.localizer.network import LocalizerNet, load_model
from thinkbot.models.localizer.text import TextEncoder, pad_text

TEXT = "Pick up the mug"


def times_ms(call: Callable[[], object], n: int, warmup: int = 10) -> list[float]:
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


def paired_times_ms(
    first: Callable[[], object], second: Callable[[], object], n: int, warmup: int = 3
) -> tuple[list[float], list[float]]:
    """Times ``first`` and ``second`` alternately, so a shared CPU's drifting load falls on
    both alike (timing one after the other put a 2x load swing between them here)."""
    a, b = interleaved_times_ms([first, second], n, warmup)
    return a, b


def interleaved_times_ms(
    calls: list[Callable[[], object]], n: int, warmup: int = 3
) -> list[list[float]]:
    """``paired_times_ms`` for any number of calls: each round times every call once."""
    for _ in range(warmup):
        for call in calls:
            call()
    out: list[list[float]] = [[] for _ in calls]
    for _ in range(n):
        _time_round(calls, out)
    return out


def _time_round(calls: list[Callable[[], object]], out: list[list[float]]) -> None:
    """Times each call once, in order, appending its milliseconds to its list in ``out``."""
    for call, samples in zip(calls, out, strict=True):
        t = time.perf_counter()
        call()
        samples.append((time.perf_counter() - t) * 1000.0)


def interleaved_for_s(
    calls: list[Callable[[], object]], seconds: float, warmup: int = 1
) -> list[list[float]]:
    """``interleaved_times_ms`` for rounds started within ``seconds`` (at least 3 rounds):
    a block of known length, for baselines taken between the blocks of another measurement."""
    for _ in range(warmup):
        for call in calls:
            call()
    out: list[list[float]] = [[] for _ in calls]
    end = time.perf_counter() + seconds
    while len(out[0]) < 3 or time.perf_counter() < end:
        _time_round(calls, out)
    return out


def _p50(samples: list[float]) -> float:
    return round(statistics.median(samples), 3)


@dataclass(frozen=True)
class InProcessCalls:
    """The calls ``measure_in_process`` times, built once for ``request``: the whole
    ``localize`` call (the map decoded once, as the service does), and the three forwards at
    batch 1 and at batch 16 (sixteen different maps). Call them under ``inference_mode``."""

    flops: int
    call: Callable[[], object]
    module_1: Callable[[], object]
    fused_1: Callable[[], object]
    compiled_1: Callable[[], object]
    module_16: Callable[[], object]
    fused_16: Callable[[], object]
    compiled_16: Callable[[], object]


@contextmanager
def in_process_calls(
    model: LocalizerNet, encoder: TextEncoder, request: LocalizeRequest
) -> Iterator[InProcessCalls]:
    """``InProcessCalls`` for ``request``; the localizer they use is closed on exit."""
    grid = decode_map(request.map)
    loc = NetworkLocalizer(model, encoder, max_batch=16)
    try:
        text_, mapped, target_ = loc.prepare(request, grid)
        x1 = torch.from_numpy(mapped)[None]  # (1, C_model, H, W)
        text, mask = pad_text(encoder.encode([text_]))  # cached features (1, L, 384)
        target = torch.tensor([target_])
        # Sixteen different maps: the batch's union of classes is what the stem sees.
        rng = np.random.default_rng(0)
        x16 = torch.from_numpy(
            np.stack([synthetic_map(model.config.channels, x1.shape[-1], rng) for _ in range(16)])
        )
        t16, m16, g16 = text.repeat(16, 1, 1), mask.repeat(16, 1), target.repeat(16)
        compiled = compiled_fused_forward(model)
        if compiled is None:
            raise RuntimeError(f"model {model.config.name!r}: no compiled forward for its config")
        with torch.inference_mode(), FlopCounterMode(display=False) as counter:
            model(x1, text, mask, target)
        yield InProcessCalls(
            flops=counter.get_total_flops(),
            call=lambda: loc.localize(request, grid),
            module_1=lambda: model(x1, text, mask, target),
            fused_1=lambda: fused_forward(model, x1, text, mask, target),
            compiled_1=lambda: compiled(x1, text, mask, target),
            module_16=lambda: model(x16, t16, m16, g16),
            fused_16=lambda: fused_forward(model, x16, t16, m16, g16),
            compiled_16=lambda: compiled(x16, t16, m16, g16),
        )
    finally:
        loc.close()


def measure_in_process(
    model: LocalizerNet, encoder: TextEncoder, request: LocalizeRequest, n: int = 200
) -> dict[str, Any]:
    """The in-process figures for ``request`` (its map decoded once, as the service does)."""
    with in_process_calls(model, encoder, request) as c, torch.inference_mode():
        flops = c.flops
        module_1, fused_1, compiled_1 = interleaved_times_ms(
            [c.module_1, c.fused_1, c.compiled_1], n
        )
        module_16, fused_16, compiled_16 = interleaved_times_ms(
            [c.module_16, c.fused_16, c.compiled_16], max(n // 8, 10)
        )
        # The whole call against the forward it wraps (and the eager one), alternately too.
        call, forward_1, eager_1 = interleaved_times_ms(
            [c.call, c.compiled_1, c.fused_1], max(n // 2, 20)
        )
    gemm = matmul_gflops()
    gf = flops / 1e9

    def efficiency(ms_per_batch: float, batch: int) -> float:
        return round(gf * batch / (ms_per_batch / 1000.0) / gemm, 3)

    fused_16_ms = statistics.median(fused_16)
    compiled_16_ms = statistics.median(compiled_16)
    return {
        "threads": torch.get_num_threads(),
        "matmul_gflops": round(gemm, 1),
        "gflop_per_forward": round(gf, 4),
        "forward_module_1_p50_ms": _p50(module_1),
        "forward_fused_1_p50_ms": _p50(fused_1),
        "forward_compiled_1_p50_ms": _p50(compiled_1),
        "batch16_module_maps_per_s": round(16 / (statistics.median(module_16) / 1000.0), 1),
        "batch16_fused_maps_per_s": round(16 / (fused_16_ms / 1000.0), 1),
        "batch16_compiled_maps_per_s": round(16 / (compiled_16_ms / 1000.0), 1),
        "efficiency_module_1": efficiency(statistics.median(module_1), 1),
        "efficiency_fused_1": efficiency(statistics.median(fused_1), 1),
        "efficiency_compiled_1": efficiency(statistics.median(compiled_1), 1),
        "efficiency_module_16": efficiency(statistics.median(module_16), 16),
        "efficiency_fused_16": efficiency(fused_16_ms, 16),
        "efficiency_compiled_16": efficiency(compiled_16_ms, 16),
        "localize_call_p50_ms": _p50(call),
        "localize_minus_forward_ms": round(_p50(call) - _p50(forward_1), 3),
        "localize_minus_fused_ms": round(_p50(call) - _p50(eager_1), 3),
    }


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
    grid = synthetic_map(channels, 64, np.random.default_rng(0))
    request = LocalizeRequest(map=encode_map(grid, channels), text=TEXT, target=ObjectClass.Mug)
    figures = measure_in_process(model, TextEncoder(), request, args.n)
    report = {
        "weights": str(args.weights),
        "model": model.config.name,
        "channels": len(channels),
        "cpu_count": os.cpu_count(),
        "load_average_1m": round(os.getloadavg()[0], 2),  # a busy shared CPU inflates times
        **figures,
        "targets": {
            "efficiency_compiled_16 >= 0.40": figures["efficiency_compiled_16"] >= 0.40,
            "localize_minus_forward_ms <= 2": figures["localize_minus_forward_ms"] <= 2.0,
        },
    }
    text_out = json.dumps(report, indent=2)
    print(text_out)
    if args.json is not None:
        args.json.write_text(text_out + "\n")


if __name__ == "__main__":
    main()
