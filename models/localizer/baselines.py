"""Baseline localizers: random, nearest frontier, co-location prior, observed mask.

Each one reads the request's own map (C, H, W) by category name and returns a heatmap in
[0, 1]; none of them learns anything. Their answers name them ("random", "frontier", ...).
"""

from __future__ import annotations

import csv
import hashlib
import math
import time
from collections import deque
from pathlib import Path

import numpy as np

from thinkbot.client.schema import LocalizeRequest, LocalizeResponse
from thinkbot.models.localizer.common import (
    PriorsUnavailableError,
    TargetUnknownError,
    make_response,
    request_target,
)


def _channel(grid: np.ndarray, categories: list[str], name: str) -> np.ndarray:
    """The (H, W) boolean channel ``name``, all False when the map lacks it."""
    if name in categories:
        return grid[categories.index(name)] > 0.5
    return np.zeros(grid.shape[1:], dtype=bool)


def agent_cell(request: LocalizeRequest, grid: np.ndarray) -> tuple[int, int] | None:
    """(x, y) of the agent: the request's pose, else the agent channel's first cell."""
    if request.agent is not None:
        return request.agent.x, request.agent.y
    cells = np.argwhere(_channel(grid, request.map.categories, "agent"))
    if len(cells):
        return int(cells[0][1]), int(cells[0][0])
    return None


def _request_seed(request: LocalizeRequest) -> int:
    """A seed from the request's content, so the same request gets the same random answer."""
    digest = hashlib.sha256()
    digest.update(request.text.encode())
    digest.update(str(request.target).encode())
    data = request.map.data
    digest.update(data.encode() if isinstance(data, str) else repr(data).encode())
    digest.update(f"{request.map.height}x{request.map.width}".encode())
    return int.from_bytes(digest.digest()[:8], "little")


def random_heatmap(request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
    """Random scores over unexplored free cells (all non-obstacle cells if none)."""
    cats = request.map.categories
    free = ~_channel(grid, cats, "obstacle")
    candidates = free & ~_channel(grid, cats, "explored")
    if not candidates.any():
        candidates = free if free.any() else np.ones_like(free)
    rng = np.random.default_rng(_request_seed(request))
    scores = rng.random(grid.shape[1:]).astype(np.float32)
    return np.where(candidates, scores, 0.0).astype(np.float32)


def _bfs_distances(passable: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """4-connected step distances from ``start`` (x, y) over ``passable``; inf if unreachable."""
    h, w = passable.shape
    dist = np.full((h, w), np.inf)
    sx, sy = start
    if not (0 <= sx < w and 0 <= sy < h):
        return dist
    dist[sy, sx] = 0
    queue: deque[tuple[int, int]] = deque([(sx, sy)])
    while queue:
        x, y = queue.popleft()
        nd = dist[y, x] + 1
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < w and 0 <= ny < h and passable[ny, nx] and dist[ny, nx] > nd:
                dist[ny, nx] = nd
                queue.append((nx, ny))
    return dist


def frontier_heatmap(request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
    """Frontier cells (explored, free, next to unexplored) scored by nearness to the agent.

    Distance is the walking distance over explored free cells; frontiers it cannot reach
    fall back to straight-line distance. The nearest frontier scores 1.
    """
    cats = request.map.categories
    explored = _channel(grid, cats, "explored")
    free = explored & ~_channel(grid, cats, "obstacle")
    unexplored = ~explored
    near_unexplored = np.zeros_like(unexplored)
    near_unexplored[1:, :] |= unexplored[:-1, :]
    near_unexplored[:-1, :] |= unexplored[1:, :]
    near_unexplored[:, 1:] |= unexplored[:, :-1]
    near_unexplored[:, :-1] |= unexplored[:, 1:]
    frontier = free & near_unexplored
    if not frontier.any():
        frontier = unexplored & ~_channel(grid, cats, "obstacle")
    if not frontier.any():
        return np.zeros(grid.shape[1:], dtype=np.float32)
    start = agent_cell(request, grid)
    h, w = frontier.shape
    ys, xs = np.mgrid[0:h, 0:w]
    if start is None:
        start = (w // 2, h // 2)
    walk = _bfs_distances(free | frontier, start)
    straight = np.hypot(xs - start[0], ys - start[1])
    dist = np.where(np.isfinite(walk), walk, straight + h + w)  # unreachable ranks after
    heat = np.zeros(frontier.shape, dtype=np.float32)
    heat[frontier] = 1.0 / (1.0 + dist[frontier] - dist[frontier].min())
    return heat


class ColocationPrior:
    """Prompter's object-receptacle log-scores: score[target][receptacle] (CSV, MIT)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            with self.path.open(newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError as exc:
            raise PriorsUnavailableError(
                f"co-location prior {self.path} cannot be read ({exc.strerror}); "
                "set the localizer's priors_path to Prompter's prompter_mlmscore_gpt.csv"
            ) from exc
        self.scores: dict[str, dict[str, float]] = {}
        for i, row in enumerate(rows):
            try:
                obj, recep, score = row["object"], row["receps"], float(row["scores"])
            except (KeyError, TypeError, ValueError) as exc:
                raise PriorsUnavailableError(
                    f"{self.path} row {i + 2} is not (object, receps, scores): {row}"
                ) from exc
            self.scores.setdefault(obj, {})[recep] = score
        if not self.scores:
            raise PriorsUnavailableError(f"{self.path} holds no scores")

    def heatmap(
        self, target: str, grid: np.ndarray, categories: list[str], *, with_seen: bool = False
    ) -> np.ndarray:
        """Each observed receptacle's cells scored by exp(its log-score for ``target`` - best).

        This is the issue's co-location prior and nothing else: every receptacle class in
        the CSV's row for ``target`` that has cells on the map, including the CSV's own
        self-score when the target is itself a receptacle (that number is part of the
        prior, not a sighting). exp(. - best) keeps the ranking of the log-scores and maps
        them into (0, 1]. A target with no observed receptacle gets an all-zero map.

        ``with_seen`` is the stronger ``colocation+seen`` variant (a benchmark row only):
        the prior scaled below 1, then the target's own observed cells set to 1, so a
        target already on the map is answered from the map.
        """
        h, w = grid.shape[1:]
        heat = np.zeros((h, w), dtype=np.float32)
        row = self.scores.get(target, {})
        present = [(r, s) for r, s in row.items() if _channel(grid, categories, r).any()]
        if present:
            best = max(s for _, s in present)
            for recep, score in present:
                cells = _channel(grid, categories, recep)
                heat = np.maximum(heat, np.where(cells, math.exp(score - best), 0.0))
        if with_seen:
            heat *= 0.9  # below a direct sighting of the target itself
            heat[_channel(grid, categories, target)] = 1.0
        return heat.astype(np.float32)


def observed_heatmap(request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
    """Cells where the target class was already seen (zeros when unseen or unknown)."""
    target = request_target(request)
    if target is None:
        return np.zeros(grid.shape[1:], dtype=np.float32)
    return _channel(grid, request.map.categories, target).astype(np.float32)


BASELINES = ("random", "frontier", "colocation", "observed-mask")
# Benchmark-only: not a LocalizerModel value, so the service never offers it.
COLOCATION_SEEN = "colocation+seen"


class BaselineLocalizer:
    """Answers with one named baseline; ``prior`` is needed only for the colocation ones.

    ``colocation+seen`` (the prior plus the target's own observed cells first) is accepted
    for the benchmark's comparison row; the service's factory builds only ``BASELINES``.
    """

    def __init__(self, name: str, prior: ColocationPrior | None = None) -> None:
        if name not in (*BASELINES, COLOCATION_SEEN):
            raise ValueError(f"unknown baseline {name!r}")
        self.name = name
        self.prior = prior

    def heatmap(self, request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
        if self.name == "random":
            return random_heatmap(request, grid)
        if self.name == "frontier":
            return frontier_heatmap(request, grid)
        if self.name == "observed-mask":
            return observed_heatmap(request, grid)
        if self.prior is None:
            raise PriorsUnavailableError(
                f"the {self.name} baseline needs Prompter's prior CSV, which is not installed"
            )
        target = request_target(request)
        if target is None:
            raise TargetUnknownError(
                f"{self.name} needs a target class: set 'target' or name one in {request.text!r}"
            )
        return self.prior.heatmap(
            target, grid, request.map.categories, with_seen=self.name == COLOCATION_SEEN
        )

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        start = time.perf_counter()
        return make_response(self.heatmap(request, grid), request, self.name, start)

    def close(self) -> None:
        return None
