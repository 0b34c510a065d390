"""Shared by every localizer (network and baselines): channels, peaks, uncertainty, responses."""

from __future__ import annotations

import time
from typing import TypeVar

import numpy as np

from thinkbot.client.maps import encode_heatmap
from thinkbot.client.schema import (
    LocalizeRequest,
    LocalizeResponse,
    ScoredCell,
)
from thinkbot.vocabulary import ObjectClass, phrases_in

_Answer = TypeVar("_Answer")


def every_answer(out: list[_Answer | None]) -> list[_Answer]:
    """The answers of a batch call, in request order, once each slot holds one.

    A batch call fills one slot per request with its answer or its own error; an empty slot
    is a bug in that call (not the caller's fault), so it raises rather than drop a request.
    """
    answers = [a for a in out if a is not None]
    if len(answers) != len(out):
        raise RuntimeError(f"{len(out) - len(answers)} requests got no answer")
    return answers


class LocalizerError(Exception):
    """Base of the localizer's typed errors; the service maps each to a problem+json status."""


class PriorsUnavailableError(LocalizerError):
    """The co-location prior CSV is missing or unreadable (the service answers 503)."""


class TargetUnknownError(LocalizerError):
    """A baseline needs the target class and neither ``target`` nor the text names one (422)."""


class ModelUnavailableError(LocalizerError):
    """The requested model's weights are not installed (503)."""


def map_channels(grid: np.ndarray, categories: list[str], channels: list[str]) -> np.ndarray:
    """Reorders a (C_req, H, W) map to the model's ``channels`` by name.

    Request categories the model does not know are dropped; model channels missing from the
    request are zeros (nothing seen there), so any subset of classes is a valid input.
    """
    if grid.ndim != 3 or grid.shape[0] != len(categories):
        raise ValueError(
            f"grid has shape {grid.shape} but the map names {len(categories)} categories"
        )
    index = {name: i for i, name in enumerate(categories)}
    out = np.zeros((len(channels), grid.shape[1], grid.shape[2]), dtype=np.float32)
    for j, name in enumerate(channels):
        i = index.get(name)
        if i is not None:
            out[j] = grid[i]
    return out


def target_from_text(text: str, known: set[str] | None = None) -> str | None:
    """The class a sub-goal text names ("Open the fridge" -> "Fridge"), or None.

    With ``known``, classes outside it are skipped (e.g. only those with a map channel). The
    match that appears last wins: in "put the mug in the fridge" the destination is named last,
    and localizing the receptacle is what a put sub-goal needs.
    """

    def usable(classes: tuple[ObjectClass, ...]) -> list[str]:
        return [c.value for c in classes if known is None or c.value in known]

    found = phrases_in(text, keep=lambda classes: bool(usable(classes)))
    if not found:
        return None
    _, classes = max(found, key=lambda f: f[0])
    return usable(classes)[0]


def request_target(request: LocalizeRequest) -> str | None:
    """The target class: the request's ``target`` if given, else parsed from the text."""
    if request.target is not None:
        return request.target.value
    return target_from_text(request.text)


def uncertainty(heat: np.ndarray) -> float:
    """Entropy of the heatmap normalised to a distribution, over log(H*W), in [0, 1].

    An all-zero heatmap knows nothing: uncertainty 1.
    """
    flat = np.clip(heat.astype(np.float64).ravel(), 0.0, None)
    total = flat.sum()
    if flat.size <= 1:
        return 0.0
    if total <= 0:
        return 1.0
    p = flat[flat > 0] / total
    value = float(-(p * np.log(p)).sum() / np.log(flat.size))
    return min(max(value, 0.0), 1.0)


def top_peaks(heat: np.ndarray, k: int) -> list[tuple[int, int, float]]:
    """Up to ``k`` distinct peaks as (x, y, score), best first.

    A peak is a local maximum over its 8 neighbours; ties break by row-major order (a cell
    loses to an equal neighbour that comes before it), so a plateau or a blob yields one
    peak, never adjacent duplicates. Zero-score peaks count only when nothing scores above 0.
    Fewer than ``k`` come back when there are fewer peaks (always at least one).
    """
    if heat.ndim != 2:
        raise ValueError(f"heatmap must be (H, W), got {heat.shape}")
    if k < 1:
        raise ValueError("k must be >= 1")
    h, w = heat.shape
    if heat.dtype == np.float32 and bool(np.isfinite(heat).all()):
        # Comparisons and ordering in float32 are those of its exact float64 widening: no
        # copy is needed for the usual heatmap (the service's own, finite float32).
        v = heat
    else:
        v = np.nan_to_num(heat.astype(np.float64), nan=-np.inf)
    padded = np.pad(v, 1, constant_values=-np.inf)
    beaten = np.zeros((h, w), dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            nb = padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
            earlier = dy < 0 or (dy == 0 and dx < 0)  # neighbour precedes in row-major order
            beaten |= (nb >= v) if earlier else (nb > v)
    keep = ~beaten
    if (v > 0).any():
        keep &= v > 0  # flat zero regions are not candidates when anything scores
    ys, xs = np.nonzero(keep)
    scores = v[ys, xs]
    order = np.lexsort((ys * w + xs, -scores))[:k]  # best score first, then row-major
    return [(int(xs[i]), int(ys[i]), float(heat[ys[i], xs[i]])) for i in order]


def make_response(
    heat: np.ndarray, request: LocalizeRequest, model: str, start: float
) -> LocalizeResponse:
    """Packs an (H, W) heatmap in [0, 1] into the response; ``start`` from perf_counter."""
    heat = np.asarray(heat, dtype=np.float32)
    lo, hi = heat.min(), heat.max()  # NaN in either fails both tests below
    if not (lo >= 0.0 and hi <= 1.0):  # a heatmap already in [0, 1] would come back as it is
        heat = np.clip(np.nan_to_num(heat), 0.0, 1.0)
    peaks = top_peaks(heat, request.top_k)
    cells = [ScoredCell(x=x, y=y, score=s) for x, y, s in peaks]
    return LocalizeResponse(
        heatmap=encode_heatmap(heat, request.options.heatmap_encoding),  # the client's codec
        best=cells[0],
        top_k=cells,
        uncertainty=uncertainty(heat),
        model=model,
        latency_ms=(time.perf_counter() - start) * 1000.0,
    )
