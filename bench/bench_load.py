"""Load and soak: a real ``thinkbot serve`` driven by ``hey`` and ``wrk`` (Debian's) on 127.0.0.1.

    .venv/bin/python bench/bench_load.py [--threads N] [--scale F] [--soak N] [--json OUT]

In one run, so every figure shares the machine's state:
1. the in-process figures (bench_localizer.measure_in_process) for the same request: the
   forward, the batched throughput, the ``localize`` call and the matmul rate, before the
   HTTP runs and again after them (the ratios use the mean of the two);
2. ``thinkbot serve`` on a free port with the same torch thread count, a warm-up, then
   ``hey`` POSTing a 64-channel 64 x 64 ``bits-b64`` map (a 44 KB body) to ``/localize`` at
   concurrency 1, 8, 32 and 64: requests/s of answered (200) requests, p50/p99 of the
   answered ones, how many were shed (503 ``overloaded``) and how fast the shed answers came;
   hey resends a shed request at once (it ignores ``Retry-After``), a retry storm;
2b. the same levels with ``wrk`` and bench/wrk_retry.lua, which waits each 503's
   ``Retry-After-Ms`` before that connection's next request, as the issue's client (and
   ours) does; ``--wrk-seconds`` per level; both tables are printed, neither replaces the
   other. Each row also gives the load generator's own CPU per request (it shares the CPUs);
3. a soak of ``--soak`` more requests at concurrency 32, with the server's RSS (its
   localizer process's included) before the load, after the table and after the soak, and
   the error count (anything but 200 or 503 overloaded, and every transport error hey saw);
4. the ratios the issue asks for: HTTP at concurrency 64 over the in-process batched rate
   (the faster of the eager and the compiled forward at batch 16; target >= 0.8), HTTP p50
   at concurrency 1 over the in-process ``localize`` call (target <= 1.3), the batched
   forward's efficiency (the served, compiled forward; target >= 0.40 of matmul; the eager
   one's is printed beside it), the ``localize`` call above the forward it runs (target
   <= 2 ms), and accepted p99 at concurrency 64 (target <= 250 ms); the HTTP ones for each
   generator (``*_wrk`` for wrk's);
5. an added row, not a replacement: the in-process figures once more at the end, with the
   bench's own process keeping freed memory as the service's localizer does
   (``keep_freed_memory``, set last since it cannot be undone), and the two HTTP ratios
   against them (``*_kept_memory``), so the gain the allocator setting gives the model
   itself is not counted as HTTP keeping up;
6. the paired ratios (``paired`` in the JSON; ``--rounds``, 0 skips them), for wrk at
   concurrency 1 and 64: with the server up and idle, an in-process block
   (``--paired-in-process-seconds``), a wrk block (``--paired-http-seconds``), an in-process
   block, a wrk block, ... ending on an in-process block; each round's ratio divides its wrk
   block by the mean of the in-process blocks on either side of it. The in-process blocks
   time what 1. times, in the bench's process, the same calls interleaved the same way: the
   ``localize`` call (with the forwards it alternates with) for c=1, batch 16 (the faster of
   the eager and the compiled forward, with the module's beside them) for c=64; the wrk
   blocks are the wrk levels of 2b, shorter. The median round and the worst round are
   reported, and every round is in the JSON.
   Why (issue 14): this VM's speed drifts by up to 30% within one run, over tens of seconds,
   and 1. measures the in-process rate once minutes before the HTTP levels and once minutes
   after, so a slow minute on either side moved the ratio (c=64 0.67-1.02 for one code in
   one evening). A baseline taken seconds from its HTTP block is the brief's "baseline
   measured in the same run" read closely, with the drift of the minutes between them left
   out. The issue's c=64 and c=1 targets are judged on the median paired round (the
   ``*_paired`` targets); the single-shot ratios of 4. stay, unchanged, beside them.
The CPU is shared: compare ratios between runs, and report the load average printed with them.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import torch
from bench_localizer import (
    TEXT,
    InProcessCalls,
    in_process_calls,
    interleaved_for_s,
    measure_in_process,
    synthetic_map,
)
from serve_local import free_port, start_server

from thinkbot.client.maps import encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS
from thinkbot.models.localizer.malloc import keep_freed_memory
from thinkbot.models.localizer.network import load_model
from thinkbot.models.localizer.text import TextEncoder

ROOT = Path(__file__).resolve().parent.parent
CONCURRENCY = (1, 8, 32, 64)
BASE_REQUESTS = {1: 300, 8: 800, 32: 1600, 64: 2000}


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with contextlib.suppress(OSError):
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def rss_mb(pid: int) -> float:
    """The server's RSS with its children's (the localizer's own process, by default)."""
    total = 0
    for p in [pid, *_children(pid)]:
        for line in Path(f"/proc/{p}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1])
                break
        else:
            raise RuntimeError(f"no VmRSS for pid {p}")
    return round(total / 1024.0, 1)


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    return float(np.percentile(np.asarray(values), q))


def run_hey(url: str, body: Path, concurrency: int, requests: int) -> dict[str, Any]:
    """One hey run; latencies per status from its CSV (hey's summary mixes 200s and 503s)."""
    cmd = ["hey", "-n", str(requests), "-c", str(concurrency), "-m", "POST", "-t", "30",
           "-T", "application/json", "-D", str(body), "-o", "csv", url]  # fmt: skip
    sent = (requests // concurrency) * concurrency  # hey gives each worker n // c requests
    cpu_before = _children_cpu_s()
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=900)
    wall = time.perf_counter() - start
    generator_cpu_s = _children_cpu_s() - cpu_before
    ok: list[float] = []
    shed: list[float] = []
    other = 0
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    for row in rows:
        seconds, status = float(row["response-time"]), int(row["status-code"])
        if status == 200:
            ok.append(seconds * 1000.0)
        elif status == 503:
            shed.append(seconds * 1000.0)
        else:
            other += 1
    transport_errors = sent - len(rows)  # hey writes no CSV row for a failed request
    return _row("hey", concurrency, sent, wall, ok, shed, other + transport_errors, generator_cpu_s)


def _children_cpu_s() -> float:
    """User + system CPU of the waited-for children so far (the load generator's runs)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _row(
    generator: str,
    concurrency: int,
    sent: int,
    wall: float,
    ok: list[float],
    shed: list[float],
    errors: int,
    generator_cpu_s: float,
) -> dict[str, Any]:
    return {
        "generator": generator,
        "concurrency": concurrency,
        "requests": sent,
        "ok": len(ok),
        "ok_per_s": round(len(ok) / wall, 1),
        "p50_ms": round(_pct(ok, 50), 1),
        "p99_ms": round(_pct(ok, 99), 1),
        "shed": len(shed),
        "shed_p50_ms": round(_pct(shed, 50), 1) if shed else None,
        "errors": errors,
        "generator_cpu_ms_per_request": round(generator_cpu_s * 1000.0 / max(sent, 1), 3),
    }


WRK_SCRIPT = Path(__file__).resolve().parent / "wrk_retry.lua"


def run_wrk(url: str, body: Path, concurrency: int, seconds: int) -> dict[str, Any]:
    """One wrk run of ``seconds`` that honours each 503's ``Retry-After-Ms`` (wrk_retry.lua);
    one wrk thread per connection, so each connection's hint delays its own next request.
    Latencies per status from the script's records."""
    with tempfile.TemporaryDirectory() as tmp:
        records = Path(tmp) / "records.txt"
        env = {**os.environ, "WRK_BODY": str(body), "WRK_OUT": str(records)}
        cmd = ["wrk", f"-t{concurrency}", f"-c{concurrency}", f"-d{seconds}s",
               "--timeout", "30s", "-s", str(WRK_SCRIPT), url]  # fmt: skip
        cpu_before = _children_cpu_s()
        start = time.perf_counter()
        subprocess.run(cmd, capture_output=True, text=True, check=True, env=env, timeout=900)
        wall = time.perf_counter() - start
        generator_cpu_s = _children_cpu_s() - cpu_before
        lines = records.read_text().splitlines()
    if not lines or not lines[0].startswith("errors "):
        raise RuntimeError(f"wrk_retry.lua wrote no records to {records}")
    transport_errors = sum(int(n) for n in lines[0].split()[1:])  # connect, read, write, timeout
    ok: list[float] = []
    shed: list[float] = []
    other = 0
    for line in lines[1:]:
        status, micros = line.split()
        if status == "200":
            ok.append(int(micros) / 1000.0)
        elif status == "503":
            shed.append(int(micros) / 1000.0)
        else:
            other += 1
    sent = len(lines) - 1 + transport_errors
    return _row("wrk", concurrency, sent, wall, ok, shed, other + transport_errors, generator_cpu_s)


def _in_process_block(calls: InProcessCalls, concurrency: int, seconds: float) -> float:
    """One in-process baseline block for a wrk level: for c=1 the ``localize`` call's p50 in
    ms (alternating with the forwards, as ``measure_in_process`` times it), for c=64 the
    batch-16 maps/s (the faster of the eager and the compiled forward, as the target takes
    it, alternating with the module's as there)."""
    with torch.inference_mode():
        if concurrency == 1:
            call, _, _ = interleaved_for_s([calls.call, calls.compiled_1, calls.fused_1], seconds)
            return round(statistics.median(call), 3)
        _, fused, compiled = interleaved_for_s(
            [calls.module_16, calls.fused_16, calls.compiled_16], seconds
        )
    return round(16 / (min(statistics.median(fused), statistics.median(compiled)) / 1000.0), 1)


def run_paired(
    url: str,
    body: Path,
    calls: InProcessCalls,
    concurrency: int,
    rounds: int,
    in_process_s: float,
    http_s: int,
) -> dict[str, Any]:
    """``rounds`` wrk blocks at ``concurrency``, each between two in-process blocks (6. in
    the module doc); each round's ratio is wrk's answered/s (c=64) or p50 (c=1) over the
    mean of the blocks on either side. The server must be idle during the in-process ones."""
    baselines = [_in_process_block(calls, concurrency, in_process_s)]
    out = []
    for _ in range(rounds):
        row = run_wrk(url, body, concurrency, http_s)
        baselines.append(_in_process_block(calls, concurrency, in_process_s))
        baseline = (baselines[-2] + baselines[-1]) / 2
        http = row["p50_ms"] if concurrency == 1 else row["ok_per_s"]
        out.append({
            "in_process_before": baselines[-2],
            "in_process_after": baselines[-1],
            "ratio": round(http / baseline, 3),
            "http": row,
        })  # fmt: skip
    ratios = [r["ratio"] for r in out]
    # The worst round: the slowest answer at c=1, the fewest answers at c=64.
    worst = max(ratios) if concurrency == 1 else min(ratios)
    return {
        "concurrency": concurrency,
        "baseline": "localize_call_p50_ms" if concurrency == 1 else "batch16_maps_per_s",
        "in_process_s": in_process_s,
        "http_s": http_s,
        "median": round(statistics.median(ratios), 3),
        "worst": worst,
        "ratios": ratios,
        "rounds": out,
    }


def _check_ok(url: str, body: bytes) -> None:
    answer = httpx.post(url, content=body, headers={"content-type": "application/json"})
    if answer.status_code != 200:
        raise RuntimeError(f"the bench request is refused: {answer.status_code} {answer.text}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads, both sides")
    parser.add_argument("--scale", type=float, default=1.0, help="x the requests per level")
    parser.add_argument("--soak", type=int, default=5000, help="soak requests at c=32")
    parser.add_argument(
        "--stacked",
        action="store_true",
        help="THINKBOT_LOCALIZER__BATCH_INVARIANT=false: stack concurrent maps in one forward "
        "(the default runs each map alone, so an answer never depends on its neighbours)",
    )
    parser.add_argument(
        "--thread-localizer",
        action="store_true",
        help="THINKBOT_LOCALIZER_PROCESS=false: the localizer in a worker thread of the server "
        "(sharing the event loop's GIL), as before its own process was the default",
    )
    parser.add_argument(
        "--processes",
        type=int,
        default=1,
        help="THINKBOT_LOCALIZER_PROCESSES: localizer child processes, each stacking the "
        "requests waiting in its pipe (batch-invariant)",
    )
    parser.add_argument(
        "--no-keep-freed-memory",
        action="store_true",
        help="THINKBOT_LOCALIZER__KEEP_FREED_MEMORY=false: freed blocks go back to the kernel "
        "in the server's localizer (glibc's default), for an A/B",
    )
    parser.add_argument(
        "--wrk-seconds", type=int, default=8, help="seconds per concurrency level for wrk"
    )
    parser.add_argument(
        "--rounds", type=int, default=5, help="paired rounds per wrk level (6.); 0 skips them"
    )
    parser.add_argument("--paired-in-process-seconds", type=float, default=2.5)
    parser.add_argument("--paired-http-seconds", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    for tool in ("hey", "wrk"):
        if shutil.which(tool) is None:
            sys.exit(f"bench_load needs {tool}: apt-get install {tool} (scripts/system_deps.sh)")
    torch.set_num_threads(args.threads)

    model = load_model(SHIPPED_WEIGHTS / "full")
    categories = model.config.channels[:64]  # 4 base channels + 60 classes the model knows
    grid = synthetic_map(categories, 64, np.random.default_rng(0))
    request = LocalizeRequest(map=encode_map(grid, categories), text=TEXT, target=ObjectClass.Mug)
    body_bytes = request.model_dump_json(exclude_unset=True).encode()
    load_1m_start = os.getloadavg()[0]
    encoder = TextEncoder()
    before = measure_in_process(model, encoder, request)

    env = {
        **os.environ,
        "THINKBOT_LOCALIZER__THREADS": str(args.threads),
        "THINKBOT_LOCALIZER__BATCH_INVARIANT": "false" if args.stacked else "true",
        "THINKBOT_LOCALIZER_PROCESS": "false" if args.thread_localizer else "true",
        "THINKBOT_LOCALIZER_PROCESSES": str(args.processes),
        "THINKBOT_LOCALIZER__KEEP_FREED_MEMORY": "false" if args.no_keep_freed_memory else "true",
    }
    port = free_port()
    url = f"http://127.0.0.1:{port}/localize"
    server = start_server(port, env)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            body = Path(tmp) / "localize.json"
            body.write_bytes(body_bytes)
            _check_ok(url, body_bytes)
            rss_start = rss_mb(server.pid)
            run_hey(url, body, 8, 100)  # warm-up: thread pool, allocator, text cache
            table = [
                run_hey(url, body, c, max(c, int(BASE_REQUESTS[c] * args.scale)))
                for c in CONCURRENCY
            ]
            wrk_table = [run_wrk(url, body, c, args.wrk_seconds) for c in CONCURRENCY]
            rss_after_table = rss_mb(server.pid)
            soak = run_hey(url, body, 32, args.soak) if args.soak else None
            rss_after_soak = rss_mb(server.pid)
            after = measure_in_process(model, encoder, request)  # the server idle
            paired: dict[str, Any] = {}
            if args.rounds:
                with in_process_calls(model, encoder, request) as calls:
                    for c in (1, 64):
                        paired[f"c{c}"] = run_paired(
                            url, body, calls, c, args.rounds,
                            args.paired_in_process_seconds, args.paired_http_seconds,
                        )  # fmt: skip
    finally:
        server.terminate()
        server.wait(timeout=30)
    keep_freed_memory()  # for the added row only, after every figure the targets divide by
    kept = measure_in_process(model, encoder, request)
    # The load of a shared CPU drifts over the minutes of the HTTP runs: the ratios use the
    # mean of the in-process figures taken just before and just after them.
    in_process = {
        k: round((before[k] + after[k]) / 2, 3) if k != "threads" else before[k] for k in before
    }

    by_c = {row["concurrency"]: row for row in table}
    wrk_by_c = {row["concurrency"]: row for row in wrk_table}
    # The in-process batched rate: the faster of the eager and the compiled (served) forward
    # at batch 16, stacked. Since the fused forward is batch-invariant (issue 14) that is
    # also what the localizer child runs with stacks of up to max_batch requests.
    batched = max(in_process["batch16_fused_maps_per_s"], in_process["batch16_compiled_maps_per_s"])
    call = in_process["localize_call_p50_ms"]
    kept_batched = max(kept["batch16_fused_maps_per_s"], kept["batch16_compiled_maps_per_s"])
    ratios = {
        "http_c64_over_in_process_batched": round(by_c[64]["ok_per_s"] / batched, 3),
        "http_c1_p50_over_localize_call": round(by_c[1]["p50_ms"] / call, 3),
        "forward_batched_efficiency_vs_matmul": in_process["efficiency_compiled_16"],
        "forward_batched_efficiency_vs_matmul_eager": in_process["efficiency_fused_16"],
        "localize_call_minus_forward_ms": in_process["localize_minus_forward_ms"],
        "c64_accepted_p99_ms": by_c[64]["p99_ms"],
        "http_c64_over_in_process_batched_wrk": round(wrk_by_c[64]["ok_per_s"] / batched, 3),
        "http_c1_p50_over_localize_call_wrk": round(wrk_by_c[1]["p50_ms"] / call, 3),
        "c64_accepted_p99_ms_wrk": wrk_by_c[64]["p99_ms"],
        # Added rows (5. above): against the in-process figures with freed memory kept.
        "http_c64_over_in_process_batched_kept_memory": round(
            by_c[64]["ok_per_s"] / kept_batched, 3
        ),
        "http_c1_p50_over_localize_call_kept_memory": round(
            by_c[1]["p50_ms"] / kept["localize_call_p50_ms"], 3
        ),
        "http_c64_over_in_process_batched_kept_memory_wrk": round(
            wrk_by_c[64]["ok_per_s"] / kept_batched, 3
        ),
        "http_c1_p50_over_localize_call_kept_memory_wrk": round(
            wrk_by_c[1]["p50_ms"] / kept["localize_call_p50_ms"], 3
        ),
        # Beside the target's baseline, not instead of it: one localize call at a time, the
        # ceiling of a service that runs each map alone (as it did before stacking).
        "http_c64_over_in_process_one_at_a_time": round(by_c[64]["ok_per_s"] * call / 1000, 3),
        "http_c64_over_in_process_one_at_a_time_wrk": round(
            wrk_by_c[64]["ok_per_s"] * call / 1000, 3
        ),
    }
    if paired:  # 6.: the median round and the worst, each round's baseline beside it
        ratios |= {
            "http_c64_over_in_process_batched_wrk_paired": paired["c64"]["median"],
            "http_c64_over_in_process_batched_wrk_paired_worst": paired["c64"]["worst"],
            "http_c1_p50_over_localize_call_wrk_paired": paired["c1"]["median"],
            "http_c1_p50_over_localize_call_wrk_paired_worst": paired["c1"]["worst"],
        }
    targets = {
        "http_c64_over_in_process_batched >= 0.8": ratios["http_c64_over_in_process_batched"]
        >= 0.8,
        "http_c1_p50_over_localize_call <= 1.3": ratios["http_c1_p50_over_localize_call"] <= 1.3,
        "forward_batched_efficiency_vs_matmul >= 0.40": ratios[
            "forward_batched_efficiency_vs_matmul"
        ]
        >= 0.40,
        "localize_call_minus_forward_ms <= 2": ratios["localize_call_minus_forward_ms"] <= 2.0,
        "c64_accepted_p99_ms <= 250": ratios["c64_accepted_p99_ms"] <= 250.0,
        "http_c64_over_in_process_batched_wrk >= 0.8": ratios[
            "http_c64_over_in_process_batched_wrk"
        ]
        >= 0.8,
        "http_c1_p50_over_localize_call_wrk <= 1.3": ratios["http_c1_p50_over_localize_call_wrk"]
        <= 1.3,
        "c64_accepted_p99_ms_wrk <= 250": ratios["c64_accepted_p99_ms_wrk"] <= 250.0,
    }
    if paired:
        targets |= {
            "http_c64_over_in_process_batched_wrk_paired >= 0.8": paired["c64"]["median"] >= 0.8,
            "http_c1_p50_over_localize_call_wrk_paired <= 1.3": paired["c1"]["median"] <= 1.3,
            # Not the target's reading, a stricter one beside it: every round met.
            "every paired round: c=64 >= 0.8": paired["c64"]["worst"] >= 0.8,
            "every paired round: c=1 <= 1.3": paired["c1"]["worst"] <= 1.3,
        }
    paired_rows = [r["http"] for level in paired.values() for r in level["rounds"]]
    errors = sum(row["errors"] for row in [*table, *wrk_table, *paired_rows])
    errors += soak["errors"] if soak else 0
    report = {
        "body_bytes": len(body_bytes),
        "map": f"{len(categories)}x64x64 bits-b64",
        "threads": args.threads,
        "batch_invariant": not args.stacked,
        "server_settings": {k: v for k, v in sorted(env.items()) if k.startswith("THINKBOT_")},
        "load_average_1m": {"start": round(load_1m_start, 2), "end": round(os.getloadavg()[0], 2)},
        "in_process": in_process,
        "in_process_before": before,
        "in_process_after": after,
        "in_process_kept_memory": kept,
        "http": table,
        "http_wrk": wrk_table,
        "paired": paired,
        "soak": soak,
        "rss_mb": {
            "start": rss_start,
            "after_table": rss_after_table,
            "after_soak": rss_after_soak,
        },
        "errors": errors,
        "ratios": ratios,
        "targets": targets,
    }
    load = report["load_average_1m"]
    print(f"map {report['map']}, body {len(body_bytes)} B, torch threads {args.threads}, "
          f"batch_invariant {not args.stacked}, load average {load}")  # fmt: skip
    print("| generator | concurrency | answered/s | p50 ms | p99 ms | shed (503) | shed p50 ms "
          "| errors | generator CPU ms/request |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    soak_rows = [{**soak, "concurrency": "32 (soak)"}] if soak else []
    for row in [*table, *soak_rows, *wrk_table]:
        shed = f"{row['shed']} of {row['requests']}"
        cells = [row["generator"], row["concurrency"], row["ok_per_s"], row["p50_ms"]]
        cells += [row["p99_ms"], shed, row["shed_p50_ms"], row["errors"]]
        cells += [row["generator_cpu_ms_per_request"]]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print(f"in process, before the HTTP runs: {json.dumps(before)}")
    print(f"in process, after the HTTP runs: {json.dumps(after)}")
    print(f"in process, freed memory kept (added row): {json.dumps(kept)}")
    for level in paired.values():
        print(f"paired wrk c={level['concurrency']} against {level['baseline']}: rounds "
              f"{level['ratios']}, median {level['median']}, worst {level['worst']}")  # fmt: skip
    print(f"RSS MB: {report['rss_mb']}; errors: {errors}")
    for name, value in ratios.items():
        print(f"{name}: {value}")
    for name, met in targets.items():
        print(f"target {name}: {'met' if met else 'NOT met'}")
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
