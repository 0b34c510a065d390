"""What sharing the GIL with a busy event loop costs a localization (issue 14).

    .venv/bin/python bench/bench_gil.py [--n 15] [--json OUT]

In one process, as the server ran it before its localizer had a process of its own: the
service's ``run_localize`` on the bench's 64-channel 64 x 64 map (and the compiled forward
alone) in a worker thread, first alone, then while the main thread runs pure Python (the
stand-in for an event loop busy reading requests and answering 503s), at the default 5 ms
GIL switch interval and at 1 ms. Prints wall and thread CPU per call (p50). A worker that
shared nothing would show the same figures both ways.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from bench_localizer import TEXT, synthetic_map

from thinkbot.client.maps import encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.base import LocalizerConfig
from thinkbot.models.localizer.factory import ThinkBotLocalizer
from thinkbot.models.localizer.fused_forward import compiled_fused_forward
from thinkbot.models.localizer.inference import NetworkLocalizer
from thinkbot.models.localizer.text import pad_text
from thinkbot.service.localize import decode_request_map, run_localize
from thinkbot.service.settings import Limits


def _in_worker(call: Callable[[], object], n: int, busy_main: bool) -> tuple[float, float]:
    """p50 (wall ms, worker thread CPU ms) of ``n`` calls in a worker thread."""
    out: list[tuple[float, float]] = []

    def work() -> None:
        for _ in range(n):
            wall, cpu = time.perf_counter(), time.thread_time()
            call()
            out.append(((time.perf_counter() - wall) * 1e3, (time.thread_time() - cpu) * 1e3))

    worker = threading.Thread(target=work)
    worker.start()
    while busy_main and worker.is_alive():
        total = 0
        for i in range(1000):  # pure Python: wants the GIL all the time, as a busy loop does
            total += i
    worker.join()
    return statistics.median(o[0] for o in out), statistics.median(o[1] for o in out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=15)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    localizer = ThinkBotLocalizer(LocalizerConfig(threads=1))
    net = localizer.model_for(None)
    if not isinstance(net, NetworkLocalizer):
        sys.exit("the shipped weights are needed")
    categories = net.model.config.channels[:64]
    grid = synthetic_map(categories, 64, np.random.default_rng(0))
    request = LocalizeRequest(map=encode_map(grid, categories), text=TEXT, target=ObjectClass.Mug)
    request = LocalizeRequest.model_validate_json(request.model_dump_json(exclude_unset=True))
    limits = Limits()
    text, mapped, target = net.prepare(request, decode_request_map(request))
    x1 = torch.from_numpy(mapped)[None]  # (1, C, H, W)
    features, mask = pad_text(net.encoder.encode([text]))
    target_t = torch.tensor([target])
    compiled = compiled_fused_forward(net.model)
    if compiled is None:
        sys.exit("TorchScript cannot compile the fused forward here")

    def forward() -> object:
        with torch.inference_mode():
            return compiled(x1, features, mask, target_t)

    calls = {"run_localize": lambda: run_localize(localizer, request, limits), "forward": forward}
    for call in calls.values():
        for _ in range(3):
            call()
    rows = []
    for interval_ms in (5.0, 1.0):
        sys.setswitchinterval(interval_ms / 1000.0)
        for name, call in calls.items():
            for busy in (False, True):
                wall, cpu = _in_worker(call, args.n, busy)
                rows.append({"switch_interval_ms": interval_ms, "call": name,
                             "busy_main_thread": busy, "wall_p50_ms": round(wall, 2),
                             "cpu_p50_ms": round(cpu, 2)})  # fmt: skip
                print(f"switch {interval_ms:g} ms, {name}, busy main thread {busy}: "
                      f"wall {wall:.1f} ms, worker CPU {cpu:.1f} ms")  # fmt: skip
    load = os.getloadavg()[0]
    print(f"load average (1 min): {load:.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps({"load_average_1m": round(load, 2), "rows": rows}) + "\n")


if __name__ == "__main__":
    main()
