"""Localization metrics: is the best cell (or one of the top 3 peaks) within 1 m of the truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from thinkbot.models.localizer.common import top_peaks

CELL_M = 0.25  # GridHome's and ALFRED's grid step
HIT_RADIUS_M = 1.0


def distance_to_truth_m(x: int, y: int, truth: np.ndarray) -> float:
    """Straight-line distance in metres from cell (x, y) to the nearest true cell."""
    cells = np.argwhere(truth)  # (n, 2) as (y, x)
    if len(cells) == 0:
        raise ValueError("truth mask is empty: nothing to localize")
    d = np.hypot(cells[:, 1] - x, cells[:, 0] - y).min()
    return float(d) * CELL_M


@dataclass
class Score:
    top1: bool
    top3: bool
    dist_m: float


def score_heatmap(heat: np.ndarray, truth: np.ndarray) -> Score:
    """Top-1 / top-3 hits within ``HIT_RADIUS_M`` and the best cell's distance."""
    if heat.shape != truth.shape:
        raise ValueError(f"heatmap {heat.shape} and truth {truth.shape} differ in shape")
    peaks = top_peaks(heat, 3)
    dists = [distance_to_truth_m(x, y, truth) for x, y, _ in peaks]
    return Score(dists[0] <= HIT_RADIUS_M, min(dists) <= HIT_RADIUS_M, dists[0])


def summarize(scores: list[Score]) -> dict[str, float | int]:
    """The benchmark row: top1, top3 (fractions), mean_dist_m and n."""
    n = len(scores)
    if n == 0:
        return {"top1": 0.0, "top3": 0.0, "mean_dist_m": 0.0, "n": 0}
    return {
        "top1": round(sum(s.top1 for s in scores) / n, 4),
        "top3": round(sum(s.top3 for s in scores) / n, 4),
        "mean_dist_m": round(sum(s.dist_m for s in scores) / n, 3),
        "n": n,
    }
