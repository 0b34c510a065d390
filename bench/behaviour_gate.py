"""Behaviour gate for refactors: record per-episode results, then show what changed.

A structural change (moving modules, splitting the reasoner into skills, the executor's embodiment
protocol) must not change behaviour by accident. This script records the rows that say so and
compares two recordings row by row:

    .venv/bin/python bench/behaviour_gate.py record DIR [--alfred ../shared/alfred]
    .venv/bin/python bench/behaviour_gate.py compare BEFORE_DIR AFTER_DIR

``record`` runs ``thinkbot eval`` for the rows full, no-completer and no-localizer on GridHome
valid_seen, its hard subset and ALFRED valid_seen (200 episodes each), and ``thinkbot bench
completer`` on ALFRED valid_seen; every per-episode JSON Lines file lands in DIR. ``compare``
prints, per row, SR before and after, the number of episodes whose record differs, and each changed
episode's key with the fields that changed; it exits 1 when any row differs, so a step that is
meant to keep behaviour can be checked by its exit code. Development splits only: the gate is
for refactors, not a check split.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ABLATIONS = ("full", "no-completer", "no-localizer")
EPISODES = 200


def datasets(alfred: Path | None) -> dict[str, list[str]]:
    """Dataset name -> the eval arguments that select it."""
    rows = {
        "gridhome_valid_seen": ["--split", "valid_seen"],
        "gridhome_valid_seen_hard": ["--split", "valid_seen", "--hard"],
    }
    if alfred is not None:
        rows["alfred_valid_seen"] = ["--alfred", str(alfred), "--split", "valid_seen"]
    return rows


def thinkbot(*args: str) -> None:
    # The console script beside this interpreter: it survives the CLI moving between packages.
    cmd = [str(Path(sys.executable).with_name("thinkbot")), *args]
    print("+ thinkbot " + " ".join(args), flush=True)
    # One string-hash seed for every recording: an order that still followed the process's hash
    # seed would otherwise show up as a change the refactor did not make.
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)


def record(out: Path, alfred: Path | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, select in datasets(alfred).items():
        for ablation in ABLATIONS:
            thinkbot(
                "eval",
                *select,
                "--episodes",
                str(EPISODES),
                "--ablation",
                ablation,
                "--json",
                str(out / f"{name}.{ablation}.summary.json"),
            )
    if alfred is not None:
        thinkbot(
            "bench",
            "completer",
            "--alfred",
            str(alfred),
            "--json",
            str(out / "completer_alfred_valid_seen.json"),
        )


def rows(path: Path) -> dict[str, dict[str, Any]]:
    return {r["key"]: r for r in map(json.loads, path.read_text().splitlines()) if r}


def changed_fields(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    return sorted(f for f in set(old) | set(new) if old.get(f) != new.get(f))


def compare(before: Path, after: Path) -> int:
    changed_rows = 0
    for old_file in sorted(before.glob("*.jsonl")):
        new_file = after / old_file.name
        if not new_file.exists():
            print(f"{old_file.name}: missing after")
            changed_rows += 1
            continue
        old, new = rows(old_file), rows(new_file)
        missing = [key for key in old if key not in new]
        diffs = {key: changed_fields(row, new[key]) for key, row in old.items() if key in new}
        diffs = {k: v for k, v in diffs.items() if v}
        sr_old = 100 * sum(r["success"] for r in old.values()) / max(len(old), 1)
        sr_new = 100 * sum(r["success"] for r in new.values()) / max(len(new), 1)
        print(f"{old_file.name}: SR {sr_old:.1f} -> {sr_new:.1f}, {len(diffs)}/{len(old)} differ")
        if missing:
            print(f"  {len(missing)} episodes missing after (an unfinished or shorter run)")
        for key, fields in diffs.items():
            o, n = old[key], new[key]
            print(f"  {key}: " + ", ".join(f"{f} {o.get(f)!r} -> {n.get(f)!r}" for f in fields))
        changed_rows += bool(diffs) or set(new) != set(old)
    old_bench, new_bench = (
        before / "completer_alfred_valid_seen.json",
        after / "completer_alfred_valid_seen.json",
    )
    if old_bench.exists():
        o, n = json.loads(old_bench.read_text()), json.loads(new_bench.read_text())
        # Latencies are the only fields allowed to move between two recordings.
        keys = sorted(k for k in set(o["summary"]) | set(n["summary"]) if not k.endswith("_ms"))
        moved = [k for k in keys if o["summary"].get(k) != n["summary"].get(k)]
        same = not moved and o["misses"] == n["misses"]
        print(f"completer bench: {'identical' if same else 'DIFFERS'}")
        for k in moved:
            print(f"  {k}: {o['summary'].get(k)} -> {n['summary'].get(k)}")
        changed_rows += not same
    return 1 if changed_rows else 0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out", type=Path)
    r.add_argument("--alfred", type=Path, default=None)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    a = p.parse_args()
    if a.cmd == "record":
        record(a.out, a.alfred)
    else:
        sys.exit(compare(a.before, a.after))


if __name__ == "__main__":
    main()
