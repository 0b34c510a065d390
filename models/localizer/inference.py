"""Serving the trained network: channel mapping, cached text, and a micro-batcher.

The service calls ``localize`` from several worker threads at once. Each call hands its job
to one batcher thread, which waits up to ``batch_wait_ms`` for up to ``max_batch`` jobs,
groups them by map shape and runs each group as one forward pass under
``torch.inference_mode``. Batching amortises the per-call overhead of the small network.

A stacked pass is not bit-identical to a single one (the kernels block the work differently
by batch size), and the agent ranks near-tied heatmap cells, so a batched answer would
depend on which other requests happened to be in flight. ``batch_invariant`` (the default)
therefore still collects jobs in the one batcher thread but runs each map on its own.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import defaultdict
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
import torch

from thinkbot.client.schema import LocalizeRequest, LocalizeResponse
from thinkbot.models.localizer.common import make_response, map_channels
from thinkbot.models.localizer.network import LocalizerNet
from thinkbot.models.localizer.text import TextEncoder, pad_text


def model_text(text: str, instruction: str | None, use_instruction: bool) -> str:
    """What the text encoder reads: the sub-goal, plus the human step if the model uses it."""
    if use_instruction and instruction:
        return f"{text} [SEP] {instruction}"
    return text


def target_index(model: LocalizerNet, target: str | None) -> int:
    """The target's channel in ``model`` (-1 when unknown or not given: text alone)."""
    channels = model.config.channels
    return channels.index(target) if target is not None and target in channels else -1


def forward_heatmaps(
    model: LocalizerNet,
    encoder: TextEncoder,
    texts: list[str],
    grids: list[np.ndarray],
    targets: list[int] | None = None,
) -> list[np.ndarray]:
    """Sigmoid heatmaps (H, W) for maps already in the model's channel order.

    ``targets`` are channel indices (-1 = unknown); maps of equal shape go through one
    forward pass per group; order is preserved.
    """
    if len(texts) != len(grids):
        raise ValueError(f"{len(texts)} texts for {len(grids)} maps")
    if targets is None:
        targets = [-1] * len(grids)
    if len(targets) != len(grids):
        raise ValueError(f"{len(targets)} targets for {len(grids)} maps")
    features = encoder.encode(texts)
    groups: dict[tuple[int, ...], list[int]] = defaultdict(list)
    for i, g in enumerate(grids):
        groups[tuple(g.shape)].append(i)
    out: list[np.ndarray | None] = [None] * len(grids)
    with torch.inference_mode():
        for idx in groups.values():
            batch = torch.from_numpy(np.stack([grids[i] for i in idx])).float()  # (B, C, H, W)
            text, mask = pad_text([features[i] for i in idx])  # (B, L, 384), (B, L)
            target = torch.tensor([targets[i] for i in idx], dtype=torch.long)  # (B,)
            heat = torch.sigmoid(model(batch, text, mask, target)).numpy()  # (B, H, W)
            for j, i in enumerate(idx):
                out[i] = heat[j]
    return [h for h in out if h is not None]


@dataclass
class _Job:
    text: str
    grid: np.ndarray  # (C_model, H, W) float32
    target: int  # channel index, -1 = unknown
    future: Future[np.ndarray] = field(default_factory=Future)


class NetworkLocalizer:
    """The trained network behind ``Localizer``; answers name it (``model.config.name``)."""

    def __init__(
        self,
        model: LocalizerNet,
        encoder: TextEncoder,
        max_batch: int = 16,
        batch_wait_ms: float = 2.0,
        *,
        batch_invariant: bool = True,
    ) -> None:
        if max_batch < 1:
            raise ValueError("max_batch must be >= 1")
        self.model = model.eval()
        self.encoder = encoder
        self.name = model.config.name
        self.max_batch = max_batch
        self.batch_wait_s = batch_wait_ms / 1000.0
        self.batch_invariant = batch_invariant
        self.batches_run = 0  # forward passes so far (tests check that batching happens)
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self._closed = False
        self._thread = threading.Thread(target=self._serve, name=f"localizer-{self.name}")
        self._thread.daemon = True  # never keeps the interpreter alive on exit
        self._thread.start()

    def prepare(self, request: LocalizeRequest, grid: np.ndarray) -> tuple[str, np.ndarray, int]:
        """The model's text, its (C_model, H, W) map and the target index for ``request``."""
        cfg = self.model.config
        mapped = map_channels(grid, request.map.categories, cfg.channels)
        target = target_index(self.model, None if request.target is None else request.target.value)
        text = model_text(request.text, request.instruction, cfg.use_instruction)
        return text, mapped, target

    def heatmap(self, request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
        """The (H, W) heatmap, computed in the batcher together with concurrent calls."""
        if self._closed:
            raise RuntimeError(f"localizer {self.name!r} is closed")
        job = _Job(*self.prepare(request, grid))
        self._jobs.put(job)
        return job.future.result()

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        start = time.perf_counter()
        return make_response(self.heatmap(request, grid), request, self.name, start)

    def _collect(self, first: _Job) -> list[_Job]:
        jobs = [first]
        deadline = time.monotonic() + self.batch_wait_s
        while len(jobs) < self.max_batch:
            remaining = deadline - time.monotonic()
            try:
                if remaining > 0:
                    job = self._jobs.get(timeout=remaining)
                else:
                    job = self._jobs.get_nowait()
            except queue.Empty:
                break
            if job is None:  # close() while collecting: finish this batch, then stop
                self._jobs.put(None)
                break
            jobs.append(job)
        return jobs

    def _serve(self) -> None:
        while True:
            first = self._jobs.get()
            if first is None:
                return
            jobs = self._collect(first)
            groups = [[j] for j in jobs] if self.batch_invariant else [jobs]
            try:
                heats = []
                for group in groups:
                    heats += forward_heatmaps(
                        self.model,
                        self.encoder,
                        [j.text for j in group],
                        [j.grid for j in group],
                        [j.target for j in group],
                    )
                    self.batches_run += len({j.grid.shape for j in group})
            except Exception as exc:  # every waiting caller gets the error, the thread lives on
                for j in jobs:
                    j.future.set_exception(exc)
                continue
            for j, h in zip(jobs, heats, strict=True):
                j.future.set_result(h)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._jobs.put(None)
            self._thread.join(timeout=5)
