"""ALFRED's evaluation metrics, exactly as ``models/eval/eval_task.py`` computes them.

Per episode (``t`` = the agent's path length, ``L`` = the expert's, ``eps`` = float epsilon)::

    success          = goal satisfied (0 or 1)
    gc               = satisfied goal conditions / total goal conditions
    s_spl            = success * min(1, L / (t + eps))
    pc_spl           = gc * min(1, L / (t + eps))

Over all episodes::

    SR     = sum(success) / N
    GC     = sum(satisfied) / sum(total)               (micro-averaged over conditions)
    PLWSR  = sum(s_spl * L) / sum(L)                   (path-length weighted by L)
    PLWGC  = sum(pc_spl * L) / sum(L)

all reported in percent. Note the path-length weighting: ALFRED divides the L-weighted sum by the
total expert length, not by the number of episodes, so long tasks weigh more.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class EpisodeResult:
    success: bool
    gc_satisfied: int
    gc_total: int
    path_len: int  # low-level actions the agent took
    expert_len: int  # low-level actions in the expert demonstration

    def __post_init__(self) -> None:
        if self.gc_total <= 0 or not 0 <= self.gc_satisfied <= self.gc_total:
            raise ValueError(f"goal conditions {self.gc_satisfied}/{self.gc_total} are not valid")
        if self.path_len < 0 or self.expert_len <= 0:
            raise ValueError("path_len must be >= 0 and expert_len > 0")
        if self.success and self.gc_satisfied != self.gc_total:
            raise ValueError("a successful episode satisfies all its goal conditions")


def _weight(r: EpisodeResult) -> float:
    return min(1.0, r.expert_len / (float(r.path_len) + sys.float_info.epsilon))


def summarize(results: Iterable[EpisodeResult]) -> dict[str, float | int]:
    """SR, GC, PLWSR, PLWGC in percent (0-100) and the episode count, ALFRED's formulas."""
    rs = list(results)
    if not rs:
        raise ValueError("no episode results to summarize")
    total_len = float(sum(r.expert_len for r in rs))
    sr = sum(r.success for r in rs) / len(rs)
    gc = sum(r.gc_satisfied for r in rs) / sum(r.gc_total for r in rs)
    plwsr = sum(float(r.success) * _weight(r) * r.expert_len for r in rs) / total_len
    plwgc = sum((r.gc_satisfied / r.gc_total) * _weight(r) * r.expert_len for r in rs) / total_len
    return {
        "SR": 100.0 * sr,
        "GC": 100.0 * gc,
        "PLWSR": 100.0 * plwsr,
        "PLWGC": 100.0 * plwgc,
        "episodes": len(rs),
    }


def opens_before_first_pickup(actions: Iterable[str]) -> bool:
    """The hard-subset test on an expert's action names (ALFRED's or GridHome's): the expert
    opens a container before it first picks anything up, i.e. the object was hidden."""
    for kind in actions:
        if kind == "OpenObject":
            return True
        if kind == "PickupObject":
            return False
    return False
