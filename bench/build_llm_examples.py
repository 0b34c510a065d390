"""Rebuilds the LLM completer's in-context example index from ALFRED ``train``.

    .venv/bin/python bench/build_llm_examples.py --alfred ../shared/alfred

Every (annotation, step) of ALFRED train whose step count matches its plan is a candidate
example: the step as the person wrote it, what the robot holds before it, and the gold
sub-goals of that step. At most ``--per-plan`` examples are kept per distinct gold plan
(chosen with a fixed seed), so common plans ("GotoLocation CounterTop") do not crowd out
rare ones; the kept step texts are embedded with the shipped MiniLM encoder and written,
with the example text, to ``models/completer/data/alfred_examples.npz``. Only ALFRED train
is read: the index never sees a split the benchmark scores.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from collections import defaultdict
from pathlib import Path

from thinkbot.alfred.reader import gold_subgoals, open_alfred
from thinkbot.models.completer.retrieval import DEFAULT_INDEX, Example, holding_after, save_index
from thinkbot.vocabulary import WIRE_NAMES


def candidates(alfred: str, split: str, limit: int | None) -> list[Example]:
    source = open_alfred(alfred)
    out: list[Example] = []
    for traj in source.trajectories(split, limit):
        steps_n = sum(1 for h in traj.high_pddl if h.action != "NoOp")
        try:
            gold = gold_subgoals(traj)[:steps_n]
        except ValueError:
            continue
        if any(
            o not in WIRE_NAMES or (r is not None and r not in WIRE_NAMES)
            for g in gold
            for _, o, r in g
        ):
            continue  # a class outside the wire vocabulary cannot be an answer
        holds: list[str | None] = [None]
        for g in gold[:-1]:
            holds.append(holding_after(holds[-1], g))
        for ann in traj.annotations:
            if len(ann.high_descs) != steps_n or not all(s.strip() for s in ann.high_descs):
                continue
            for i, text in enumerate(ann.high_descs):
                out.append(
                    Example(
                        step=text.strip(),
                        holding=holds[i],
                        subgoals=[(a, o, r) for a, o, r in gold[i]],
                    )
                )
    return out


def select(examples: list[Example], per_plan: int, seed: int) -> list[Example]:
    by_plan: dict[str, list[Example]] = defaultdict(list)
    seen: set[tuple[str, str]] = set()
    for ex in examples:
        plan = json.dumps(ex.subgoals)
        key = (ex.step.lower(), plan)
        if key in seen:
            continue
        seen.add(key)
        by_plan[plan].append(ex)
    rng = random.Random(seed)
    kept: list[Example] = []
    for plan in sorted(by_plan):
        group = by_plan[plan]
        rng.shuffle(group)
        kept.extend(group[:per_plan])
    return kept


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--alfred", default="../shared/alfred")
    p.add_argument("--limit", type=int, default=None, help="first N train trajectories only")
    p.add_argument("--per-plan", type=int, default=6)  # the committed index: 4,786 steps
    p.add_argument("--seed", type=int, default=13)
    p.add_argument("--out", type=Path, default=DEFAULT_INDEX)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    found = candidates(args.alfred, "train", args.limit)
    kept = select(found, args.per_plan, args.seed)
    print(f"{len(found)} train steps, {len(kept)} kept ({time.perf_counter() - t0:.0f} s)")
    save_index(kept, args.out)
    size = args.out.stat().st_size / 1e6
    print(f"wrote {args.out} ({size:.2f} MB, {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
