"""Agent throughput: episodes per minute over HTTP and in process, and their ratio.

    .venv/bin/python bench/bench_agent.py --episodes 40 --split valid_seen --ablation full

Both modes run the same episodes with the same executor; only the transport differs
(a real uvicorn on 127.0.0.1 versus the ASGI app called in process), so the ratio is the
cost of HTTP. The target is a 200-episode evaluation over HTTP in at most 5 minutes on
2 cores; the script prints the extrapolated time for 200 episodes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import gridhome_episodes
from thinkbot.agent.evaluation import evaluate, summary
from thinkbot.cli.service_runner import in_process, local_server


def _timed(client: Any, name: str, episodes: list[Any], split: str) -> dict[str, Any]:
    ablation = get_ablation(name)
    evaluate(client, ablation, episodes[:1])  # warm caches (text encoder, visibility)
    start = time.perf_counter()
    records = evaluate(client, ablation, episodes)
    seconds = time.perf_counter() - start
    return {
        "seconds": round(seconds, 3),
        "episodes_per_min": round(60.0 * len(episodes) / seconds, 2),
        "summary": summary(records, name, split),
        "complete_calls": sum(r.complete_calls for r in records),
        "localize_calls": sum(r.localize_calls for r in records),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--split", default="valid_seen")
    parser.add_argument("--hard", action="store_true")
    parser.add_argument("--ablation", default="full")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    episodes = list(gridhome_episodes(args.split, args.episodes, hard=args.hard))
    with in_process() as client:
        inproc = _timed(client, args.ablation, episodes, args.split)
    with local_server() as (_, client):
        http = _timed(client, args.ablation, episodes, args.split)
    ratio = inproc["episodes_per_min"] / http["episodes_per_min"]
    result = {
        "episodes": args.episodes,
        "split": args.split + (":hard" if args.hard else ""),
        "ablation": args.ablation,
        "in_process": inproc,
        "http": http,
        "http_overhead_ratio": round(ratio, 3),
        "http_200_episodes_s": round(200 * 60.0 / http["episodes_per_min"], 1),
    }
    print(
        f"in process: {inproc['episodes_per_min']:.1f} episodes/min; "
        f"HTTP: {http['episodes_per_min']:.1f} episodes/min; in-process/HTTP = {ratio:.2f}; "
        f"200 episodes over HTTP ~ {result['http_200_episodes_s']:.0f} s (target <= 300 s)"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
