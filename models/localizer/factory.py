"""Builds the localizer the service holds for its lifetime."""

from __future__ import annotations

import base64
import time

import numpy as np

from thinkbot.client.schema import (
    Heatmap,
    HeatmapEncoding,
    LocalizeRequest,
    LocalizeResponse,
    ScoredCell,
)
from thinkbot.models.localizer.base import Localizer, LocalizerConfig


class ObservedMaskLocalizer:
    """Stand-in until the trained network lands: the cells where the target was seen.

    Answers say model="observed-mask"; it knows nothing about unseen objects.
    """

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        start = time.perf_counter()
        _, h, w = grid.shape
        heat = np.zeros((h, w), dtype=np.float32)
        if request.target is not None and request.target.value in request.map.categories:
            heat = grid[request.map.categories.index(request.target.value)].astype(np.float32)
        flat = heat.ravel()
        order = np.argsort(-flat, kind="stable")[: request.top_k]
        cells = [ScoredCell(x=int(i % w), y=int(i // w), score=float(flat[i])) for i in order]
        total = float(flat.sum())
        if total > 0:
            p = flat[flat > 0] / total
            uncertainty = float(-(p * np.log(p)).sum() / np.log(h * w)) if h * w > 1 else 0.0
        else:
            uncertainty = 1.0
        if request.options.heatmap_encoding is HeatmapEncoding.LIST:
            data: str | list[list[float]] = heat.tolist()
        else:
            data = base64.b64encode(heat.astype("<f2").tobytes()).decode()
        return LocalizeResponse(
            heatmap=Heatmap(height=h, width=w, encoding=request.options.heatmap_encoding, data=data),
            best=cells[0],
            top_k=cells,
            uncertainty=min(max(uncertainty, 0.0), 1.0),
            model="observed-mask",
            latency_ms=(time.perf_counter() - start) * 1000,
        )

    def close(self) -> None:
        return None


def build_localizer(config: LocalizerConfig) -> Localizer:
    """The localizer for ``config``; models not built yet are answered by the stand-in."""
    del config
    return ObservedMaskLocalizer()
