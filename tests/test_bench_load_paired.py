"""bench_load's paired rounds: each wrk block against the in-process blocks on either side.

The issue-14 targets are judged on these ratios, so the arithmetic is held here: which
baseline a round divides by, which round is the worst, and that the blocks alternate.
No server: the wrk and in-process blocks are stand-ins that record their order.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import bench_load  # the bench's own module, not a copy


def _stand_ins(
    monkeypatch: pytest.MonkeyPatch, baselines: list[float], http: list[dict[str, float]]
) -> list[str]:
    order: list[str] = []
    blocks, rows = iter(baselines), iter(http)

    def block(calls: Any, concurrency: int, seconds: float) -> float:
        order.append("in-process")
        return next(blocks)

    def wrk(url: str, body: Path, concurrency: int, seconds: int) -> dict[str, float]:
        order.append("wrk")
        return next(rows)

    monkeypatch.setattr(bench_load, "_in_process_block", block)
    monkeypatch.setattr(bench_load, "run_wrk", wrk)
    return order


def test_c64_round_divides_by_the_mean_of_its_neighbours(monkeypatch: pytest.MonkeyPatch) -> None:
    order = _stand_ins(
        monkeypatch,
        [200.0, 100.0, 300.0, 200.0],
        [{"ok_per_s": 120.0, "p50_ms": 1.0}, {"ok_per_s": 160.0}, {"ok_per_s": 200.0}],
    )
    out = bench_load.run_paired("u", Path("b"), None, 64, 3, 0.1, 1)
    assert order == ["in-process", "wrk"] * 3 + ["in-process"]
    # 120 / mean(200, 100), 160 / mean(100, 300), 200 / mean(300, 200)
    assert out["ratios"] == [0.8, 0.8, 0.8]
    assert [r["in_process_before"] for r in out["rounds"]] == [200.0, 100.0, 300.0]
    assert [r["in_process_after"] for r in out["rounds"]] == [100.0, 300.0, 200.0]
    assert out["median"] == 0.8 and out["worst"] == 0.8


def test_worst_round_is_the_fewest_answers_at_c64_and_the_slowest_at_c1(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _stand_ins(
        monkeypatch,
        [100.0] * 4,
        [{"ok_per_s": 90.0}, {"ok_per_s": 60.0}, {"ok_per_s": 80.0}],
    )
    c64 = bench_load.run_paired("u", Path("b"), None, 64, 3, 0.1, 1)
    assert (c64["median"], c64["worst"]) == (0.8, 0.6)
    _stand_ins(
        monkeypatch,
        [10.0, 10.0, 5.0, 5.0],
        [{"p50_ms": 11.0}, {"p50_ms": 15.0}, {"p50_ms": 6.0}],
    )
    c1 = bench_load.run_paired("u", Path("b"), None, 1, 3, 0.1, 1)
    # 11 / 10, 15 / 7.5, 6 / 5: the worst at c=1 is the largest ratio.
    assert c1["ratios"] == [1.1, 2.0, 1.2]
    assert (c1["median"], c1["worst"], c1["baseline"]) == (1.2, 2.0, "localize_call_p50_ms")
