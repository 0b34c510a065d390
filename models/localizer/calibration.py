"""Calibrating the network's heat as a probability over the map (issue 12).

The network is trained per cell with a sigmoid, so its heat is a ranking, not a
probability: on ALFRED valid_seen it sat on furniture already in view (an empty fridge at
0.84 of the peak) while the object lay a turn away in cells not seen yet. The standard cure
for an over-confident model is calibration fitted on held-in data (temperature scaling,
and a mixture with an uninformed prior), and that is what ``calibrate`` does:

    p = mix * heat^temperature / Z + (1 - mix) * uniform over the unexplored free cells

``Z`` sums ``heat^temperature`` over the map; "unexplored free" are the cells not yet seen
and not known obstacles (the agent has no other knowledge of them). A temperature below 1
flattens the heat, a mix below 1 hedges it with the map's ignorance. The result is divided
by its peak, so the answer stays a heatmap in [0, 1] (the executor reads it relative to its
peak and as mass, ``agent/executor.py``).

Both numbers belong to the trained model: they live in its ``config.json``
(``calibration_mix``, ``calibration_temperature``; 1 and 1, the default, leave the heat as
it is). ``scripts/fit_calibration.py`` fits them by maximum likelihood of the true object
cells over the localize calls of train episodes. The shipped weights carry none (off): fitted on
ALFRED train and GridHome train together (1,106 calls) they are mix 1.0 and temperature
0.75 (ALFRED alone 0.55, GridHome alone 1.0: the network is over-confident on ALFRED
only), and with them ALFRED valid_seen lost 5 episodes and 0.25 PLWSR (all 820;
``models/localizer/results/README.md``). The baselines never pass through it.
"""

from __future__ import annotations

import numpy as np


def is_identity(mix: float, temperature: float) -> bool:
    """Whether ``calibrate`` with these numbers returns the heat unchanged."""
    return mix >= 1.0 and temperature == 1.0


def calibrate(
    heat: np.ndarray,
    grid: np.ndarray,
    channels: list[str],
    mix: float,
    temperature: float,
) -> np.ndarray:
    """``heat`` (H, W) in [0, 1] as the calibrated mixture above, over its peak (float32).

    ``grid`` (C, H, W) is the map in ``channels``' order (``obstacle`` and ``explored``
    among them). A map with no unexplored free cell, or no heat, keeps only the tempered
    network term (or comes back as it is).
    """
    if not 0.0 <= mix <= 1.0:
        raise ValueError(f"calibration mix must be in [0, 1], got {mix}")
    if temperature <= 0.0:
        raise ValueError(f"calibration temperature must be > 0, got {temperature}")
    if is_identity(mix, temperature):
        return heat
    q = np.power(np.clip(heat.astype(np.float64), 0.0, 1.0), temperature)  # (H, W)
    total = float(q.sum())
    if total <= 0.0:
        return heat
    p = q / total
    if mix < 1.0 and "explored" in channels and "obstacle" in channels:
        explored = grid[channels.index("explored")] > 0.5
        obstacle = grid[channels.index("obstacle")] > 0.5
        unknown = ~explored & ~obstacle
        n = int(unknown.sum())
        if n > 0:
            p = mix * p + (1.0 - mix) * unknown / n
    peak = float(p.max())
    return (p / peak).astype(np.float32)
