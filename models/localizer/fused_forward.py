"""The localizer's forward pass for serving: the same function as ``LocalizerNet.forward``,
computed with the network's own parameters in fewer, larger matrix products.

Profiling the module forward (py-spy and torch.profiler, batch 16, 64x64 maps, 85 channels)
showed half the time in four places that do little arithmetic: the full-resolution 1x1 stem
over ``[grid, mix, own]`` (90 mostly-zero channels, concatenated first), the 2x2 average
pooling of the 81 class channels, the full-resolution 1x1 of ``up0`` over an upsampled,
concatenated tensor, and the 3x3 head with one output channel (oneDNN runs that at a few
GFLOP/s). Each has an exact rewrite:

* **Stem.** The early-fusion mixes and the target channel are linear in the map, so
  ``W [grid; S grid; o grid] = (W_g + W_m S + w_o o^T) grid``: one per-map (stem, C) weight,
  then a batched matmul over only the channels that are non-zero somewhere in the batch
  (a zero channel adds nothing). A map names a dozen classes, not 81.
* **Graph masks.** Pooled over the non-zero class channels only; the others are zeros.
* **up0.** Nearest upsampling commutes with a 1x1 convolution, so the upsampled half of the
  input is mixed at half resolution and added by broadcasting: no cat, no 4x tensor.
* **Head.** A 3x3 convolution to one channel is a (9, stem) matmul followed by nine shifted
  adds of single planes.

No parameter, state-dict key or trained value changes: the module stays the source of truth,
and ``tests/test_localizer_fused.py`` holds the two forwards equal on random networks of
every configuration (graph on/off, early fusion on/off, with and without a target).

The rewrite is one module, ``_FusedForward``, written in the subset of Python TorchScript
compiles. ``fused_forward`` runs it eagerly; ``compiled_fused_forward(net)`` runs it as a
TorchScript module, which the service does. Both call the same ATen ops in the same order,
so the compiled logits are bit for bit the eager ones (the tests check ``torch.equal``), but
the ~150 ops of a forward
are dispatched from C++ with the GIL released for the whole call: measured here (64x64
map, one thread, CPU time, 120 interleaved calls) 9.9 ms -> 8.0 ms p50, and the service's
event loop (which needs the GIL to parse and answer requests, refused ones included) no
longer takes turns with the forward at every op. It runs without the graph executor's
optimization passes (``torch.jit.optimized_execution(False)``, a per-thread flag): they
gained nothing measurable here (7.92 vs 7.96 ms p50), cost 0.65 s on the first call, and
are the one place a fusion could change the arithmetic. ``torch.jit.script`` is deprecated
in favour of ``torch.compile``/``torch.export``, but neither does this job: compile's
fused kernels change the bits, and an exported program runs op by op from Python again. A
torch that can no longer script the module gets None (and a log line), so the service
falls back to the eager ``fused_forward``, same bits, slower.
"""

from __future__ import annotations

import logging
import threading
import warnings
import weakref
from collections.abc import Callable

import torch
import torch.nn.functional as F  # noqa: N812 (torch convention)
from torch import nn

from thinkbot.models.localizer.network import BASE_CHANNELS, MAX_SIDE, STRIDE, LocalizerNet

__all__ = ["compiled_fused_forward", "fused_forward"]

_log = logging.getLogger(__name__)

# The signature both forwards share: (grid, text, text_mask, target) -> logits (B, H, W).
Forward = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def _conv(module: nn.Module) -> nn.Conv2d:
    """The convolution the rewrite reads weights from; a changed layout fails loudly here."""
    if not isinstance(module, nn.Conv2d):
        raise TypeError(f"fused_forward expects a Conv2d here, got {module!r}")
    if module.bias is None:
        raise TypeError(f"fused_forward expects a Conv2d with bias, got {module!r}")
    return module


def _check_inputs(net: LocalizerNet, grid: torch.Tensor, text: torch.Tensor) -> None:
    """``LocalizerNet.forward``'s argument checks."""
    cfg = net.config
    if grid.dim() != 4 or grid.shape[1] != len(cfg.channels):
        raise ValueError(f"grid must be (B, {len(cfg.channels)}, H, W), got {tuple(grid.shape)}")
    if text.dim() != 3 or text.shape[0] != grid.shape[0]:
        raise ValueError(f"text must be (B, L, {cfg.text_dim}), got {tuple(text.shape)}")
    h0, w0 = grid.shape[-2:]
    if max(h0, w0) > MAX_SIDE:
        raise ValueError(f"map {h0}x{w0} exceeds the {MAX_SIDE} cells per side limit")


def _active_channels(grid: torch.Tensor) -> torch.Tensor:
    """Indices of the channels that are non-zero anywhere in the batch: (A,) long, sorted."""
    b, c = grid.shape[0], grid.shape[1]
    # Reduce the contiguous inner axis first: an (H*W)-long reduction per (map, channel) is
    # several times faster than one over the batch and cell axes at once.
    per_map = grid.reshape(b * c, -1).abs().amax(dim=1).view(b, c)
    return torch.nonzero(per_map.amax(dim=0) != 0).flatten()


def _conv1x1(weight: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """A bias-free 1x1 convolution as one matmul: weight (O, I), x (B, I, H, W) -> (B, O, H, W)."""
    b, i, h, w = x.shape
    return torch.matmul(weight, x.reshape(b, i, h * w)).view(b, -1, h, w)


class _Absent(nn.Module):
    """Stands in for a submodule the network's configuration leaves out (TorchScript needs
    a module in every slot; the flags keep it from being called)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


class _NoGraph(nn.Module):
    """Stands in for the graph of a no-graph network."""

    def forward(self, tokens: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
        return tokens


class _FusedForward(nn.Module):
    """The rewrite (see the module docstring) over the network's own submodules: no copies,
    every weight read at call time, so it is always the trained network's function.

    TorchScript-compilable: shapes and flags are plain attributes, absent submodules are
    ``_Absent``/``_NoGraph`` stand-ins the flags never call.
    """

    def __init__(self, net: LocalizerNet) -> None:
        super().__init__()
        cfg = net.config
        self.channels = len(cfg.channels)
        self.mixes = cfg.mixes
        self.classes = len(cfg.graph_classes)
        self.base = len(BASE_CHANNELS)
        self.stride = STRIDE
        self.early_fusion = cfg.early_fusion
        self.use_target = cfg.use_target
        self.has_graph = net.graph is not None
        self.stem_in = _conv(net.stem[0])
        self.stem_conv = net.stem[2]  # the 3x3 conv block, as the module runs it
        self.channel_select = net.channel_select if cfg.early_fusion else _Absent()
        self.target_select = net.target_select if cfg.early_fusion and cfg.use_target else _Absent()
        self.down1 = net.down1
        self.down2 = net.down2
        self.graph = net.graph if net.graph is not None else _NoGraph()
        self.text_proj = net.text_proj
        self.target_token = net.target_token if cfg.use_target else _Absent()
        self.norm_q = net.norm_q
        self.attn = net.attn
        self.fuse = net.fuse
        self.up1 = net.up1
        self.up0_conv = _conv(net.up0[0])
        self.head = _conv(net.head)

    def _stem_input_weight(
        self, pooled_text: torch.Tensor, target: torch.Tensor | None, c: int
    ) -> torch.Tensor:
        """The stem's first 1x1 weight folded over the early-fusion inputs: (B, stem, C)."""
        weight = self.stem_in.weight[:, :, 0, 0]  # (S, C + extra)
        b = pooled_text.shape[0]
        w_grid = weight[:, :c].unsqueeze(0)  # (1, S, C)
        if not self.early_fusion:
            return w_grid.expand(b, -1, -1)
        m = self.mixes
        logits = self.channel_select(pooled_text).view(b, m, c)  # (B, M, C)
        onehot: torch.Tensor | None = None
        if target is not None and self.use_target:
            known = (target >= 0).to(pooled_text.dtype)  # (B,)
            t = target.clamp_min(0)
            prior = self.target_select(t).view(b, m, c)  # (B, M, C)
            logits = logits + prior * known[:, None, None]
            onehot = F.one_hot(t, c).to(pooled_text.dtype) * known[:, None]  # (B, C)
        select = torch.softmax(logits, dim=-1)  # (B, M, C)
        w_mix = weight[:, c : c + m]  # (S, M)
        folded = w_grid + torch.matmul(w_mix, select)  # (B, S, C)
        if onehot is not None:
            w_own = weight[:, c + m]  # (S,)
            folded = folded + w_own[None, :, None] * onehot[:, None, :]
        return folded

    def _stem(
        self,
        dense: torch.Tensor,
        active: torch.Tensor,
        pooled_text: torch.Tensor,
        target: torch.Tensor | None,
    ) -> torch.Tensor:
        """The stem on the (fused) stem input, from the map's non-zero channels ``dense``
        (B, A, H, W) at model channels ``active`` (A,): (B, stem, H, W)."""
        b, _, h, w = dense.shape
        folded = self._stem_input_weight(pooled_text, target, self.channels)  # (B, S, C)
        bias = self.stem_in.bias
        assert bias is not None  # _conv checked it; TorchScript needs the refinement here
        s = folded.shape[1]
        if active.numel() == 0:
            first = bias.view(1, s, 1).expand(b, s, h * w).contiguous()
        else:
            flat = dense.reshape(b, -1, h * w)  # (B, A, HW)
            first = torch.baddbmm(bias.view(1, s, 1), folded.index_select(2, active), flat)
        first = torch.relu_(first.view(b, s, h, w))
        out: torch.Tensor = self.stem_conv(first)
        return out

    def _class_masks(
        self, dense: torch.Tensor, active: torch.Tensor, h: int, w: int
    ) -> torch.Tensor:
        """Per-token class shares, as the module's avg_pool2d of the class channels:
        (B, K, h, w). Only the non-zero class channels are pooled; the others are zeros."""
        masks = dense.new_zeros(dense.shape[0], self.classes, h, w)
        first_class = int((active < self.base).sum())  # ``active`` is sorted: base first
        if first_class < active.numel():
            pooled = F.avg_pool2d(dense[:, first_class:], self.stride)  # (B, A_classes, h, w)
            masks.index_copy_(1, active[first_class:] - self.base, pooled)
        return masks

    def _up0(self, z: torch.Tensor, f0: torch.Tensor) -> torch.Tensor:
        """``net.up0(cat([upsample2(z), f0]))`` without the upsampled tensor or the cat."""
        weight = self.up0_conv.weight[:, :, 0, 0]  # (S, mid + stem)
        bias = self.up0_conv.bias
        assert bias is not None
        mid = z.shape[1]
        out = _conv1x1(weight[:, mid:], f0)  # (B, S, H, W)
        out += bias.view(1, -1, 1, 1)
        low = _conv1x1(weight[:, :mid], z)  # (B, S, H/2, W/2)
        b, s, h2, w2 = low.shape
        # Nearest upsampling by 2 is "each low cell covers a 2x2 block": a broadcast add.
        out.view(b, s, h2, 2, w2, 2).add_(low.view(b, s, h2, 1, w2, 1))
        return torch.relu_(out)

    def _head(self, z: torch.Tensor) -> torch.Tensor:
        """``net.head(z)[:, 0]``, the 3x3 convolution to one channel: (B, H, W) logits."""
        b, s, h, w = z.shape
        taps = self.head.weight[0].permute(1, 2, 0).reshape(9, s)  # (9, S), tap = dy * 3 + dx
        planes = torch.matmul(taps, z.reshape(b, s, h * w)).view(b, 3, 3, h, w)
        planes = F.pad(planes, [1, 1, 1, 1])  # zero padding of the convolution
        bias = self.head.bias
        assert bias is not None
        out = bias.view(1, 1, 1).expand(b, h, w).clone()
        for dy in range(3):
            for dx in range(3):
                # Output (y, x) reads input (y + dy - 1, x + dx - 1) through tap (dy, dx), which
                # sits at (y + dy, x + dx) in the padded planes.
                out += planes[:, dy, dx, dy : dy + h, dx : dx + w]
        return out

    def forward(
        self,
        grid: torch.Tensor,
        text: torch.Tensor,
        text_mask: torch.Tensor | None,
        target: torch.Tensor | None,
    ) -> torch.Tensor:
        """``fused_forward``'s logits (B, H, W); the caller has checked the arguments."""
        b, _, h0, w0 = grid.shape
        if text_mask is None:
            text_mask = torch.ones(text.shape[:2], dtype=torch.bool, device=text.device)
        pad_h, pad_w = (-h0) % self.stride, (-w0) % self.stride
        if pad_h != 0 or pad_w != 0:
            grid = F.pad(grid, [0, pad_w, 0, pad_h])  # zeros: unexplored, no class
        weights = text_mask.to(text.dtype).unsqueeze(-1)  # (B, L, 1)
        pooled_text = (text * weights).sum(1) / weights.sum(1).clamp_min(1.0)  # (B, 384)

        active = _active_channels(grid)  # (A,)
        dense = grid.index_select(1, active)  # (B, A, H, W): the channels that hold anything
        f0 = self._stem(dense, active, pooled_text, target)  # (B, stem, H, W)
        f1 = self.down1(f0)  # (B, mid, H/2, W/2)
        x = self.down2(f1)  # X't (B, d, h, w)
        _, d, h, w = x.shape
        tokens = x.flatten(2).transpose(1, 2)  # (B, N, d)
        if self.has_graph:
            masks = self._class_masks(dense, active, h, w)  # (B, K, h, w)
            tokens = self.graph(tokens, masks.flatten(2).transpose(1, 2))

        xs = self.text_proj(text)  # (B, L, d)
        if target is not None and self.use_target:
            token = self.target_token(target.clamp_min(0)).unsqueeze(1)  # (B, 1, d)
            xs = torch.cat([xs, token], dim=1)
            text_mask = torch.cat([text_mask, (target >= 0).unsqueeze(1)], dim=1)
        attended, _ = self.attn(
            self.norm_q(tokens), xs, xs, key_padding_mask=~text_mask, need_weights=False
        )  # (B, N, d)
        xt = tokens.transpose(1, 2).reshape(b, d, h, w)
        ht = attended.transpose(1, 2).reshape(b, d, h, w)
        z = self.fuse(torch.cat([xt, ht, xt * ht], dim=1))  # (B, d, h, w)
        z = F.interpolate(z, scale_factor=2.0, mode="nearest")
        z = self.up1(torch.cat([z, f1], dim=1))  # (B, mid, H/2, W/2)
        z = self._up0(z, f0)  # (B, stem, H, W)
        return self._head(z)[:, :h0, :w0]


# Per network, while it lives (the modules hold its submodules, not the network itself).
_eager: weakref.WeakKeyDictionary[LocalizerNet, _FusedForward] = weakref.WeakKeyDictionary()
_compiled: weakref.WeakKeyDictionary[LocalizerNet, torch.jit.ScriptModule | None] = (
    weakref.WeakKeyDictionary()
)
_lock = threading.Lock()


def _module(net: LocalizerNet) -> _FusedForward:
    with _lock:
        module = _eager.get(net)
        if module is None:
            module = _eager[net] = _FusedForward(net)
        return module


def fused_forward(
    net: LocalizerNet,
    grid: torch.Tensor,
    text: torch.Tensor,
    text_mask: torch.Tensor | None = None,
    target: torch.Tensor | None = None,
) -> torch.Tensor:
    """Logits (B, H, W), equal to ``net(grid, text, text_mask, target)`` up to float rounding.

    Same arguments and checks as ``LocalizerNet.forward``; meant for inference (no training
    through it is tested).
    """
    _check_inputs(net, grid, text)
    out: torch.Tensor = _module(net)(grid, text, text_mask, target)
    return out


def _script(module: _FusedForward) -> torch.jit.ScriptModule | None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # see the module docstring
        try:
            scripted: torch.jit.ScriptModule = torch.jit.script(module)
        except Exception:  # a torch without TorchScript: the eager forward serves
            _log.warning("TorchScript cannot compile the fused forward", exc_info=True)
            return None
    return scripted


def compiled_fused_forward(net: LocalizerNet) -> Forward | None:
    """``fused_forward(net, ...)`` compiled with TorchScript (compiled once per network and
    kept while the network lives), or None where TorchScript cannot compile it. Takes
    ``(grid, text, text_mask, target)``, all four given (target -1 where unknown); checks
    them as ``LocalizerNet.forward`` does."""
    eager = _module(net)
    with _lock:
        if net not in _compiled:
            _compiled[net] = _script(eager)
        module = _compiled[net]
    if module is None:
        return None
    scripted = module

    def forward(
        grid: torch.Tensor, text: torch.Tensor, text_mask: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        _check_inputs(net, grid, text)
        with torch.jit.optimized_execution(False):  # per thread: no fusion passes
            out: torch.Tensor = scripted(grid, text, text_mask, target)
        return out

    return forward
