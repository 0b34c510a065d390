"""Completer latency: the knowledge backend in process, and the LLM backends with SmolLM2.

    python bench/bench_completer.py                    # knowledge p50/p95 (target p50 <= 1 ms)
    python bench/bench_completer.py --llm 5            # + openai (llama.cpp) and local, 5 requests
    python bench/bench_completer.py --llm 5 --llm-url http://127.0.0.1:8080/v1  # your server

Requests are the benchmark's own (ALFRED valid_seen when ../shared/alfred is there, else
GridHome valid_seen), so the latencies are for realistic prompts. The cache is off.
Without --llm-url a llama.cpp server on the bundled SmolLM2 GGUF is started on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from thinkbot.client.schema import CompleteOptions, CompleterBackend, CompleteRequest
from thinkbot.lab.completer_benchmark import alfred_episodes, gridhome_episodes, requests_of
from thinkbot.models.completer import CompleterConfig, LLMConfig, build_completer

ALFRED = Path(__file__).resolve().parents[1].parent / "shared" / "alfred"


def _requests(n: int, alfred: Path | None) -> tuple[str, list[CompleteRequest]]:
    if alfred is not None and alfred.exists():
        source = "ALFRED valid_seen"
        episodes = alfred_episodes(alfred, "valid_seen")
    else:
        source = "GridHome valid_seen"
        episodes = gridhome_episodes("valid_seen", max(1, n // 20))
    reqs = itertools.chain.from_iterable(requests_of(ep, None, True) for ep in episodes)
    return source, list(itertools.islice(reqs, n))


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * (len(ordered) - 1)))]


async def _time(
    backend: CompleterBackend, reqs: list[CompleteRequest], llm: LLMConfig, deadline: float
) -> dict[str, float | int | str]:
    completer = build_completer(CompleterConfig(cache_size=0, deadline_s=deadline), llm)
    lat: list[float] = []
    fallbacks = 0
    try:
        for r in reqs:
            r = r.model_copy(update={"options": CompleteOptions(backend=backend)})
            t0 = time.perf_counter()
            answer = await completer.complete(r)
            lat.append((time.perf_counter() - t0) * 1000)
            fallbacks += answer.fallback.used
    finally:
        await completer.aclose()
    usage = completer.usage()
    row: dict[str, float | int | str] = {
        "backend": backend.value,
        "requests": len(lat),
        "p50_ms": round(statistics.median(lat), 3),
        "p95_ms": round(_pct(lat, 0.95), 3),
        "mean_ms": round(statistics.mean(lat), 3),
        "fallbacks": fallbacks,
    }
    if usage.calls:
        row["prompt_tokens_per_request"] = round(usage.prompt_tokens / usage.calls, 1)
        row["completion_tokens_per_request"] = round(usage.completion_tokens / usage.calls, 1)
    return row


def _start_llama() -> tuple[subprocess.Popen[bytes], str]:
    from thinkbot.models.completer.llama_server import start
    from thinkbot.models.completer.llm import bundled_gguf

    log = tempfile.NamedTemporaryFile(prefix="llama-", suffix=".log", delete=False)  # noqa: SIM115
    return start(bundled_gguf(), Path(log.name), threads=2, n_ctx=2048, ready_s=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=2000, help="knowledge requests")
    parser.add_argument("--llm", type=int, default=0, help="LLM requests per backend (0: none)")
    parser.add_argument("--llm-url", default=None, help="use this server instead of starting one")
    parser.add_argument("--alfred", type=Path, default=ALFRED)
    parser.add_argument("--max-tokens", type=int, default=256)
    parser.add_argument(
        "--llm-backends", default="openai,local", help="which LLM backends to time with --llm"
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args()

    source, reqs = _requests(max(args.n, args.llm), args.alfred)
    rows = []
    row = asyncio.run(_time(CompleterBackend.KNOWLEDGE, reqs[: args.n], LLMConfig(), 30))
    row["target_p50_ms"] = 1.0
    rows.append(row)
    which = {b.strip() for b in args.llm_backends.split(",")}
    if args.llm and "openai" in which:
        proc = None
        url = args.llm_url
        if url is None:
            proc, url = _start_llama()
        try:
            llm = LLMConfig(base_url=url, timeout_s=300, max_tokens=args.max_tokens)
            rows.append(asyncio.run(_time(CompleterBackend.OPENAI, reqs[: args.llm], llm, 300)))
        finally:
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=15)
    if args.llm and "local" in which:
        t0 = time.perf_counter()
        local = LLMConfig(max_tokens=args.max_tokens)
        row = asyncio.run(_time(CompleterBackend.LOCAL, reqs[: args.llm], local, 600))
        # The first request includes loading the model (lazy, once).
        row["wall_incl_model_load_s"] = round(time.perf_counter() - t0, 1)
        rows.append(row)
    print(f"completer latency on {source} requests (in process, cache off)")
    for r in rows:
        print("  " + ", ".join(f"{k}={v}" for k, v in r.items()))
    if args.json is not None:
        args.json.write_text(json.dumps({"source": source, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
