"""Serving the trained network: channel mapping, cached text, and a micro-batcher.

The service calls ``localize`` from several worker threads at once. Each call queues its
job; whichever caller holds the leader lock runs every queued job (up to ``max_batch``;
waiting ``batch_wait_ms`` more only when that is configured) grouped by map shape, one
forward pass per group under ``torch.inference_mode`` (``serving_forward``: for batches of
40x40 cells or more ``fused_forward``, the network's own function in fewer, larger matrix
products, compiled with TorchScript to the same bits; the module's forward below that). A
lone request so never waits for company, and under load the batches grow by themselves:
jobs pile up while the previous forward runs.

A stacked pass of the module forward is not bit-identical to a single one (the kernels
block the work differently by batch size), and the agent ranks near-tied heatmap cells, so
a batched answer would depend on which other requests happened to be in flight.
``fused_forward`` is batch-invariant (issue 14: each map of a stack gets the bits it gets
alone; see ``fused_forward._ConvBlock`` and its ``forward``), so ``batch_invariant`` (the
default) stacks the maps that go through it and runs each smaller map (below
``FUSED_MIN_CELLS``, where the module forward serves) on its own; set it off to stack every
map, small ones too, for throughput without that guarantee.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
import torch

from thinkbot.client.schema import LocalizeRequest, LocalizeResponse
from thinkbot.models.localizer import kept
from thinkbot.models.localizer.calibration import calibrate, is_identity
from thinkbot.models.localizer.common import every_answer, make_response, map_channels
from thinkbot.models.localizer.fused_forward import compiled_fused_forward, fused_forward
from thinkbot.models.localizer.network import LocalizerNet
from thinkbot.models.localizer.text import TextEncoder, pad_text


def model_text(text: str, instruction: str | None, use_instruction: bool) -> str:
    """What the text encoder reads: the sub-goal, plus the human step if the model uses it."""
    if use_instruction and instruction:
        return f"{text} [SEP] {instruction}"
    return text


def target_index(model: LocalizerNet, target: str | None) -> int:
    """The target's channel in ``model`` (-1 when unknown or not given: text alone)."""
    return channel_index(model.config.channels, target)


def channel_index(channels: list[str], target: str | None) -> int:
    """The target's index in ``channels`` (-1 when unknown or not given: text alone)."""
    return channels.index(target) if target is not None and target in channels else -1


# Below this many map cells in a batch the module forward is the faster of the two: the
# fused one's extra small ops (the non-zero channel scan, gathers, nine shifted adds) cost
# more than they save. Measured here (one torch thread, interleaved): 1x21x14 module 15.6 ms
# vs fused 19.7, 1x32x32 4.7 vs 6.0; 1x48x48 17.9 vs 11.1, 16x21x14 53.1 vs 40.7.
FUSED_MIN_CELLS = 40 * 40


def serving_forward(
    model: LocalizerNet,
    grid: torch.Tensor,
    text: torch.Tensor,
    text_mask: torch.Tensor,
    target: torch.Tensor,
) -> torch.Tensor:
    """Logits (B, H, W) by whichever of the two equal forwards is faster for this batch.

    The fused one runs compiled (``compiled_fused_forward``: the same bits, compiled on the
    first call for this network, about a second) where the network's configuration allows.
    """
    b, _, h, w = grid.shape
    if b * h * w >= FUSED_MIN_CELLS:  # a batch-invariant caller stacks only h * w >= it
        compiled = compiled_fused_forward(model)
        if compiled is not None:
            return compiled(grid, text, text_mask, target)
        return fused_forward(model, grid, text, text_mask, target)
    out: torch.Tensor = model(grid, text, text_mask, target)
    return out


def map_groups(grids: list[np.ndarray], *, invariant: bool = True) -> list[list[int]]:
    """The forward passes ``forward_heatmaps`` runs: indices into ``grids``, one list a pass.
    Maps of one shape share a pass; with ``invariant`` a map below ``FUSED_MIN_CELLS`` runs
    alone (the module forward serves it, and a stack of those is not batch-invariant)."""
    return shape_groups([g.shape for g in grids], invariant=invariant)


def shape_groups(shapes: Sequence[tuple[int, ...]], *, invariant: bool = True) -> list[list[int]]:
    """``map_groups`` by the maps' shapes alone (the service's localizer child stacks maps
    it has not built yet)."""
    groups: dict[tuple[int, ...], list[int]] = defaultdict(list)
    for i, shape in enumerate(shapes):
        alone = invariant and shape[-2] * shape[-1] < FUSED_MIN_CELLS
        groups[(i,) if alone else tuple(shape)].append(i)
    return list(groups.values())


def forward_stack(
    model: LocalizerNet, features: list[torch.Tensor], batch: torch.Tensor, targets: list[int]
) -> np.ndarray:
    """Sigmoid heatmaps (B, H, W) of one stacked pass: ``batch`` (B, C_model, H, W) float32,
    each map's cached text features and target channel (-1 = unknown); with
    ``kept.KEPT_HEAT`` on, each read against the receptacles on its map (``kept.where_kept``);
    then calibrated as the model's config says (``calibration.calibrate``)."""
    text, mask = pad_text(features)  # (B, L, 384), (B, L)
    target = torch.tensor(targets, dtype=torch.long)  # (B,)
    with torch.inference_mode():
        logits = serving_forward(model, batch, text, mask, target)  # (B, H, W)
        heat: np.ndarray = torch.sigmoid(logits).numpy()
    cfg = model.config
    mix, temperature = cfg.calibration_mix, cfg.calibration_temperature
    if not kept.KEPT_HEAT and is_identity(mix, temperature):
        return heat
    channels = cfg.channels
    grids = batch.numpy()
    out = []
    for j, t in enumerate(targets):
        h = heat[j]
        if kept.KEPT_HEAT:
            h = kept.where_kept(h, grids[j], channels, channels[t] if t >= 0 else None)
        out.append(calibrate(h, grids[j], channels, mix, temperature))
    return np.stack(out)


def forward_heatmaps(
    model: LocalizerNet,
    encoder: TextEncoder,
    texts: list[str],
    grids: list[np.ndarray],
    targets: list[int] | None = None,
    *,
    invariant: bool = True,
) -> list[np.ndarray]:
    """Sigmoid heatmaps (H, W) for maps already in the model's channel order (with
    ``kept.KEPT_HEAT`` on, read against the receptacles on each map: ``kept.where_kept``).

    ``targets`` are channel indices (-1 = unknown); order is preserved. Maps of equal shape
    go through one forward pass per group; with ``invariant`` (each map's heatmap the bits
    it gets alone) only the shapes the batch-invariant fused forward serves are grouped,
    smaller maps run one by one.
    """
    if len(texts) != len(grids):
        raise ValueError(f"{len(texts)} texts for {len(grids)} maps")
    if targets is None:
        targets = [-1] * len(grids)
    if len(targets) != len(grids):
        raise ValueError(f"{len(targets)} targets for {len(grids)} maps")
    features = encoder.encode(texts)
    out: list[np.ndarray | None] = [None] * len(grids)
    for idx in map_groups(grids, invariant=invariant):
        # One map (the batch-invariant default) is a view, not a 1-map copy of the stack.
        stacked = grids[idx[0]][None] if len(idx) == 1 else np.stack([grids[i] for i in idx])
        batch = torch.from_numpy(stacked).float()  # (B, C, H, W)
        heat = forward_stack(model, [features[i] for i in idx], batch, [targets[i] for i in idx])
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
    """The trained network behind ``Localizer``; answers name it (``model.config.name``).

    Batching without a batcher thread (leader/follower): a caller queues its job and takes
    the leader lock; the leader runs the queued jobs (its own among them, oldest first, up
    to ``max_batch``) as one batch and answers each job's future. Callers whose job a leader
    answered while they waited for the lock just return. A lone request so runs its forward
    in its own thread, with no hand-off to wake another (on a busy shared CPU each wake-up
    costs a scheduling delay), and under load one forward serves everyone queued.
    """

    def __init__(
        self,
        model: LocalizerNet,
        encoder: TextEncoder,
        max_batch: int = 16,
        batch_wait_ms: float = 0.0,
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
        self._pending: deque[_Job] = deque()
        self._arrived = threading.Condition()  # guards _pending; notified on each new job
        self._leader = threading.Lock()
        self._closed = False

    def prepare(self, request: LocalizeRequest, grid: np.ndarray) -> tuple[str, np.ndarray, int]:
        """The model's text, its (C_model, H, W) map and the target index for ``request``."""
        cfg = self.model.config
        mapped = map_channels(grid, request.map.categories, cfg.channels)
        target = target_index(self.model, None if request.target is None else request.target.value)
        text = model_text(request.text, request.instruction, cfg.use_instruction)
        return text, mapped, target

    def heatmap(self, request: LocalizeRequest, grid: np.ndarray) -> np.ndarray:
        """The (H, W) heatmap, computed in one batch with the calls queued beside it."""
        if self._closed:
            raise RuntimeError(f"localizer {self.name!r} is closed")
        job = _Job(*self.prepare(request, grid))
        with self._arrived:
            self._pending.append(job)
            if self.batch_wait_s > 0:  # only a leader waiting for company listens
                self._arrived.notify()
        while not job.future.done():
            with self._leader:
                if not job.future.done():
                    self._run(self._take())
        return job.future.result()

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse:
        start = time.perf_counter()
        return make_response(self.heatmap(request, grid), request, self.name, start)

    def _take(self) -> list[_Job]:
        """The oldest queued jobs, up to ``max_batch``; with ``batch_wait_ms`` > 0 it also
        waits that long for more (a fixed wait is pure latency for a lone request)."""
        deadline = time.monotonic() + self.batch_wait_s
        jobs: list[_Job] = []
        with self._arrived:
            while True:
                while self._pending and len(jobs) < self.max_batch:
                    jobs.append(self._pending.popleft())
                remaining = deadline - time.monotonic()
                if len(jobs) >= self.max_batch or remaining <= 0:
                    return jobs
                self._arrived.wait(remaining)

    def _forward(self, jobs: list[_Job]) -> list[np.ndarray]:
        """The jobs' heatmaps, stacked as ``forward_heatmaps`` allows (``batch_invariant``)."""
        heats = forward_heatmaps(
            self.model,
            self.encoder,
            [j.text for j in jobs],
            [j.grid for j in jobs],
            [j.target for j in jobs],
            invariant=self.batch_invariant,
        )
        self.batches_run += len(map_groups([j.grid for j in jobs], invariant=self.batch_invariant))
        return heats

    def _run(self, jobs: list[_Job]) -> None:
        """The jobs' forward passes (``_forward``); every job gets its heatmap or the error."""
        try:
            heats = self._forward(jobs)
        except Exception as exc:  # every waiting caller gets the error
            for j in jobs:
                j.future.set_exception(exc)
            return
        for j, h in zip(jobs, heats, strict=True):
            j.future.set_result(h)

    def heatmaps_stacked(
        self, texts: list[str], batch: torch.Tensor, targets: list[int]
    ) -> np.ndarray:
        """(B, H, W) heatmaps of one pass over maps the caller put in the model's channel
        order and stacked (the service's localizer child: its parent decodes and maps them).
        The caller groups them as ``shape_groups`` does, so each is the bits it gets alone."""
        if self._closed:
            raise RuntimeError(f"localizer {self.name!r} is closed")
        with self._leader:  # one forward at a time, as the batcher runs them
            heat = forward_stack(self.model, self.encoder.encode(texts), batch, targets)
            self.batches_run += 1
        return heat

    def localize_many(
        self, requests: list[LocalizeRequest], grids: list[np.ndarray]
    ) -> list[LocalizeResponse | Exception]:
        """Several requests at once, in ``max_batch`` stacks (the service's localizer child
        takes every request waiting in its pipe): each answer is the one ``localize`` gives
        alone (``batch_invariant``), or the exception its request raised."""
        if self._closed:
            raise RuntimeError(f"localizer {self.name!r} is closed")
        start = time.perf_counter()
        out: list[LocalizeResponse | Exception | None] = [None] * len(requests)
        jobs: list[tuple[int, _Job]] = []
        for i, (request, grid) in enumerate(zip(requests, grids, strict=True)):
            try:
                jobs.append((i, _Job(*self.prepare(request, grid))))
            except Exception as exc:  # this request's own fault; the others go on
                out[i] = exc
        with self._leader:  # one forward at a time, as the batcher runs them
            for s in range(0, len(jobs), self.max_batch):
                chunk = jobs[s : s + self.max_batch]
                try:
                    heats = self._forward([j for _, j in chunk])
                except Exception as exc:
                    for i, _ in chunk:
                        out[i] = exc
                    continue
                for (i, _), heat in zip(chunk, heats, strict=True):
                    try:
                        out[i] = make_response(heat, requests[i], self.name, start)
                    except Exception as exc:
                        out[i] = exc
        return every_answer(out)

    def close(self) -> None:
        """Refuses new calls; nothing runs in the background, so nothing to stop."""
        self._closed = True
