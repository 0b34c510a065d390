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


def _text_length(mask: torch.Tensor) -> int:
    """The tokens a text holds in a (L,) mask row: up to its last real one (all L when none
    is real); ``pad_text`` of that text alone gives this length."""
    real = torch.nonzero(mask)
    if real.numel() == 0:
        return int(mask.shape[0])
    return int(real.max()) + 1


def _conv1x1(weight: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """A bias-free 1x1 convolution as one matmul: weight (O, I), x (B, I, H, W) -> (B, O, H, W)."""
    b, i, h, w = x.shape
    return torch.matmul(weight, x.reshape(b, i, h * w)).view(b, -1, h, w)


class _ConvBlock(nn.Module):
    """The network's ``_conv`` block (3x3 conv, GroupNorm(1), ReLU), batch-invariant: each
    map of a batch gets the bits it gets alone.

    Why: oneDNN picks a convolution's kernel by the whole input shape, the batch size
    included. Measured here (one thread): the 64->64 convolutions at 16x16 and smaller, and
    the 32-channel ones at 20x20, give one answer for a map alone and another, the same for
    every batch of 2 to 16, in a batch (up to 2e-5 apart); the ones on larger planes give the
    same bits at every batch size. Which shapes differ is oneDNN's choice and this CPU's, so
    the block does not guess: the first time it meets a batch shape (B >= 2) it runs the
    batch both ways, batched and map by map, keeps the map-by-map answer, and remembers
    whether the two were equal. Afterwards a shape that was equal runs batched (the fast
    way); one that was not runs map by map, each map as the alone case does. GroupNorm(1)
    and ReLU are per map anyway. Reads the block's own parameters at call time.
    """

    def __init__(self, block: nn.Module) -> None:
        super().__init__()
        if not isinstance(block, nn.Sequential) or len(block) != 3:
            raise TypeError(f"fused_forward expects a conv block, got {block!r}")
        if not isinstance(block[1], nn.GroupNorm) or not isinstance(block[2], nn.ReLU):
            raise TypeError(f"fused_forward expects conv, GroupNorm, ReLU, got {block!r}")
        self.conv = _conv(block[0])
        self.norm = block[1]
        # Batch shape -> whether the batched conv gave each map its alone bits. The "" entry
        # (no shape's key) lets TorchScript infer the type: with postponed annotations it
        # cannot read a class-level one.
        self.batched_is_alone: dict[str, bool] = {"": False}

    def _alone(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.conv(x[i : i + 1]) for i in range(x.shape[0])])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # One layout whatever the batch: a cat of transposed token views comes out
        # channels-last for B >= 2 and not for B = 1, and oneDNN's bits follow the layout.
        x = x.contiguous()
        b = x.shape[0]
        if b == 1:
            y = self.conv(x)
        else:
            key = f"{b}x{x.shape[1]}x{x.shape[2]}x{x.shape[3]}"
            known = self.batched_is_alone.get(key)
            if known is None:
                y = self._alone(x)
                self.batched_is_alone[key] = bool(torch.equal(self.conv(x), y))
            elif known:
                y = self.conv(x)
            else:
                y = self._alone(x)
        return torch.relu_(self.norm(y))


class _Blocks(nn.Module):
    """A ``nn.Sequential`` of conv blocks, each as ``_ConvBlock``."""

    def __init__(self, blocks: nn.Module) -> None:
        super().__init__()
        if not isinstance(blocks, nn.Sequential):
            raise TypeError(f"fused_forward expects a Sequential of conv blocks, got {blocks!r}")
        self.blocks = nn.ModuleList([_ConvBlock(b) for b in blocks])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for block in self.blocks:
            x = block(x)
        return x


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
        self.stem_conv = _ConvBlock(net.stem[2])
        self.channel_select = net.channel_select if cfg.early_fusion else _Absent()
        self.target_select = net.target_select if cfg.early_fusion and cfg.use_target else _Absent()
        self.down1 = _Blocks(net.down1)
        self.down2 = _Blocks(net.down2)
        self.graph = net.graph if net.graph is not None else _NoGraph()
        self.text_proj = net.text_proj
        self.target_token = net.target_token if cfg.use_target else _Absent()
        self.norm_q = net.norm_q
        self.attn = net.attn
        self.fuse = _Blocks(net.fuse)
        self.up1 = _ConvBlock(net.up1)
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

    def _stem_first(
        self,
        dense: torch.Tensor,
        active: torch.Tensor,
        pooled_text: torch.Tensor,
        target: torch.Tensor | None,
    ) -> torch.Tensor:
        """The stem's first 1x1 layer and its ReLU on the (fused) stem input, from the map's
        non-zero channels ``dense`` (B, A, H, W) at model channels ``active`` (A,):
        (B, stem, H, W). ``forward`` calls it per map (B = 1), on that map's own channels."""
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
        return torch.relu_(first.view(b, s, h, w))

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
        # Batch invariance: every op whose arithmetic for one map could depend on the rest
        # of the batch runs per map, on that map's own tensors, as it runs for the map alone.
        # Measured culprits: the small-M linears (channel_select on the pooled text, the
        # graph's scene context: a GEMM picks its kernel by M), the union of the batch's
        # non-zero channels (the stem's matmul would sum over a different K), and the text
        # padding (a longer key axis for the attention). The convolutions are ``_ConvBlock``s
        # (one GEMM per map) and run batched; the rest is elementwise or per-map reductions.
        hq, wq = grid.shape[2] // self.stride, grid.shape[3] // self.stride
        firsts: list[torch.Tensor] = []
        class_masks: list[torch.Tensor] = []
        keys: list[torch.Tensor] = []
        key_masks: list[torch.Tensor] = []
        for i in range(b):
            one = grid[i : i + 1]
            length = _text_length(text_mask[i])
            t = text[
                i : i + 1, :length
            ]  # (1, L_i, 384): this map's text as pad_text gives it alone
            tm = text_mask[i : i + 1, :length]
            tg: torch.Tensor | None = None if target is None else target[i : i + 1]
            weights = tm.to(t.dtype).unsqueeze(-1)  # (1, L_i, 1)
            pooled = (t * weights).sum(1) / weights.sum(1).clamp_min(1.0)  # (1, 384)
            active = _active_channels(one)  # (A_i,)
            dense = one.index_select(1, active)  # (1, A_i, H, W): the channels that hold anything
            firsts.append(self._stem_first(dense, active, pooled, tg))
            if self.has_graph:
                class_masks.append(self._class_masks(dense, active, hq, wq))  # (1, K, h, w)
            xs = self.text_proj(t)  # (1, L_i, d)
            if tg is not None and self.use_target:
                token = self.target_token(tg.clamp_min(0)).unsqueeze(1)  # (1, 1, d)
                xs = torch.cat([xs, token], dim=1)
                tm = torch.cat([tm, (tg >= 0).unsqueeze(1)], dim=1)
            keys.append(xs)
            key_masks.append(tm)
        f0 = self.stem_conv(torch.cat(firsts))  # (B, stem, H, W)
        f1 = self.down1(f0)  # (B, mid, H/2, W/2)
        x = self.down2(f1)  # X't (B, d, h, w)
        _, d, h, w = x.shape
        all_tokens = x.flatten(2).transpose(1, 2)  # (B, N, d)
        token_rows: list[torch.Tensor] = []
        attended_rows: list[torch.Tensor] = []
        for i in range(b):
            tokens_i = all_tokens[i : i + 1]  # (1, N, d)
            if self.has_graph:
                tokens_i = self.graph(tokens_i, class_masks[i].flatten(2).transpose(1, 2))
            attended_i, _unused = self.attn(
                self.norm_q(tokens_i),
                keys[i],
                keys[i],
                key_padding_mask=~key_masks[i],
                need_weights=False,
            )  # (1, N, d)
            token_rows.append(tokens_i)
            attended_rows.append(attended_i)
        tokens = torch.cat(token_rows)  # (B, N, d)
        attended = torch.cat(attended_rows)  # (B, N, d)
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
