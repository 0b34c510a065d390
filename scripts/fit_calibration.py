"""Fitting the localizer's calibration (``calibration.calibrate``) on train episodes.

Two steps, both on development data only (ALFRED train, GridHome train):

1. ``capture``: runs ``thinkbot eval`` in this process with the agent's ``localize`` wrapped,
   and keeps, for every /localize call, the heatmap the agent got, the map's explored and
   obstacle cells, and the simulator's true cells of the target (the cells the gt-location
   row would be handed). The heat is the shipped network's, uncalibrated: run it with the
   shipped weights.
2. ``fit``: the (mix, temperature) that maximise the mean log probability the calibrated map
   gives the true cells, over every captured call with a true cell (a grid, then a finer
   grid around its best point).

    .venv/bin/python scripts/fit_calibration.py capture OUT.pkl eval \
        --alfred ../shared/alfred --split train --start 0 --episodes 50 --ablation full ...
    .venv/bin/python scripts/fit_calibration.py fit OUT1.pkl OUT2.pkl ...

The localizer runs in a child process of the in-process service, so the capture wraps the
agent side (``Episode.localize``, through ``scripts/localize_capture.py``), which sees the
answer as the executor reads it.
It lives in ``scripts/``, outside the package, because it drives the agent and the CLI,
which ``thinkbot.models`` may not import (tests/test_package_imports.py).
"""

from __future__ import annotations

import json
import pickle
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from localize_capture import run_capturing  # scripts/localize_capture.py, beside this one

MIXES = (0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0)
TEMPERATURES = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
HEAT_FLOOR = 1e-6  # float16 on the wire rounds the faintest heat to 0; log needs a floor


@dataclass
class Call:
    heat: np.ndarray  # (H, W) float64, the answer over its peak, floored at HEAT_FLOOR
    unknown: np.ndarray  # (H, W) bool: not explored and not an obstacle
    truth: np.ndarray  # (H, W) bool: the target's true cells


def capture(out: Path, cli_args: list[str]) -> None:
    """Runs the thinkbot CLI with ``cli_args`` and pickles every localize call to ``out``."""
    calls: list[dict[str, Any]] = []

    def observe(episode: Any, text: str, cls: str) -> None:
        m = episode.beliefs.map
        if episode.heatmap is not None and episode.ground_truth is not None:
            calls.append(
                {
                    "target": cls,
                    "heat": episode.heatmap.astype(np.float16),
                    "explored": m.explored.copy(),
                    "obstacle": m.obstacle.copy(),
                    "truth": episode._oracle_cells(cls),
                }
            )

    run_capturing(out, cli_args, observe, calls)


def load(paths: list[Path]) -> list[Call]:
    """The captured calls that have a true cell (a target with no instance left has none)."""
    out = []
    for path in paths:
        for c in pickle.loads(path.read_bytes()):
            if not c["truth"]:
                continue
            truth = np.zeros(c["explored"].shape, dtype=bool)
            for x, y in c["truth"]:
                truth[y, x] = True
            heat = np.maximum(c["heat"].astype(np.float64), HEAT_FLOOR)
            out.append(Call(heat, ~c["explored"] & ~c["obstacle"], truth))
    return out


def log_likelihood(calls: list[Call], mix: float, temperature: float) -> float:
    """Mean log of the calibrated probability on the true cells (as ``calibrate`` mixes)."""
    total = 0.0
    for c in calls:
        p = c.heat**temperature
        p = p / p.sum()
        n = int(c.unknown.sum())
        if n > 0:
            p = mix * p + (1.0 - mix) * c.unknown / n
        total += float(np.log(max(float(p[c.truth].sum()), 1e-12)))
    return total / len(calls)


def fit(calls: list[Call]) -> dict[str, float]:
    """The best (mix, temperature) on the coarse grid, refined around it."""
    score, mix, temp = max((log_likelihood(calls, a, t), a, t) for t in TEMPERATURES for a in MIXES)
    fine_t = np.linspace(max(0.05, temp - 0.25), temp + 0.25, 11)
    fine_a = np.linspace(max(0.0, mix - 0.1), min(1.0, mix + 0.1), 11)
    finer = [(float(a), float(t)) for t in fine_t for a in fine_a]
    score, mix, temp = max(
        [(score, mix, temp)] + [(log_likelihood(calls, a, t), a, t) for a, t in finer]
    )
    return {
        "calls": len(calls),
        "mix": round(mix, 3),
        "temperature": round(temp, 3),
        "log_likelihood": round(score, 4),
        "log_likelihood_uncalibrated": round(log_likelihood(calls, 1.0, 1.0), 4),
        "truth_mass_uncalibrated": round(
            float(np.mean([(c.heat / c.heat.sum())[c.truth].sum() for c in calls])), 4
        ),
    }


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "capture":
        capture(Path(sys.argv[2]), sys.argv[3:])
    elif len(sys.argv) >= 3 and sys.argv[1] == "fit":
        print(json.dumps(fit(load([Path(p) for p in sys.argv[2:]])), indent=2))
    else:
        raise SystemExit(__doc__)
