"""The multimodal object localizer network (paper sec. 4.2.2, Fig. 4).

Pipeline, with shapes (B = batch, C = map channels, H x W = map, h x w = H/4 x W/4,
L = text tokens, K = object-class graph nodes, d = ``dim``)::

    text tokens (B, L, 384) --proj--> Xs (B, L, d)          frozen MiniLM, cached by the caller
    map (B, C, H, W) --CNN--> X't (B, d, h, w)               stride 4
    X't + class masks --graph--> Xt (B, d, h, w)             object correlation graph (Eq. 2-3)
    Q = Xt Wq, K = Xs Wk, V = Xs Wv --attention--> H (B, h*w, d)   map queries, text keys/values
    [Xt, H, Xt*H] --decoder (U-Net skips)--> logits (B, H, W)      sigmoid at inference

Choices where the paper is silent or ambiguous, and why:

* **Graph nodes.** One node per object-class channel of the map (the paper: "nodes are
  object categories"). A node's feature is the mean of the map features over the cells where
  that class was seen, plus a learned class embedding, so a class not seen yet still has an
  identity. This keeps the graph size fixed (K) for any map size.
* **Shape of E (Eq. 2).** ``E_t = f(X'_t W_e)`` with X'_t the (K, d) node features and
  W_e a (d, K) matrix gives E_t as (K, K): row k holds node k's edge weights to every class.
  f is a row softmax, so ``E X'`` is a convex mix of node features (a GCN step that cannot
  blow up). E is recomputed per map (the paper: "learned dynamically from the map features").
* **Back to the map (Eq. 3).** ``X_t = X'_t + E X'_t W_a`` updates node features; each map
  token then receives the update of the classes present in it (its class-mask weights) plus a
  projection of the mean over observed nodes (scene context: which room this is). Tokens
  with no class get only the context term.
* **Eq. 4's subscripts.** The text says the *map* features are the query, but Eq. 4 writes
  ``Q_s = X_s W_q`` (query from the sentence s) and ``K_t, V_t`` from the map t. We follow the
  text: Q from the map, K and V from the instruction, so the attention output has one row per
  map token (h*w, d) and can be decoded to a heatmap; with Eq. 4's literal subscripts the
  output would have one row per text token and no spatial layout to decode.
* **Early fusion.** The pooled text vector (plus, when the target class is given, a learned
  per-class row) selects ``mixes`` soft mixes of the input channels (softmax over C each) that
  enter the stem as extra channels, with the target's own channel when known. One mix can
  point at the target itself, others at where it is usually kept (a learned co-location
  prior), at full resolution from the first layer, which the stride-4 attention alone resolves
  only coarsely. It is part of the encoders, not of the graph: the no-graph ablation keeps it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
import torch.nn.functional as F  # noqa: N812 (torch convention)
from safetensors.torch import load_file, save_file
from torch import nn

BASE_CHANNELS: tuple[str, ...] = ("obstacle", "explored", "agent", "visited")
STRIDE = 4  # the map encoder's total downsampling; inputs are padded to a multiple of it
MAX_SIDE = 512  # the service's map limit per side

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


@dataclass
class LocalizerNetConfig:
    """Every hyperparameter of the network; saved as config.json beside the weights."""

    # Names of the input channels, in order: the 4 base channels, then object classes.
    channels: list[str] = field(default_factory=lambda: list(BASE_CHANNELS))
    text_dim: int = 384  # MiniLM's hidden size
    dim: int = 64  # d: width of map tokens, graph nodes and attention
    stem_dim: int = 24  # full-resolution features (the decoder's finest skip)
    mid_dim: int = 32  # half-resolution features
    heads: int = 4  # attention heads (dim must divide by it)
    use_graph: bool = True  # the object correlation graph (False = the no-graph ablation)
    early_fusion: bool = True  # text-selected channel mixes as extra stem inputs
    mixes: int = 4  # how many channel mixes early fusion feeds the stem
    use_instruction: bool = False  # append the human step to the sub-goal text
    use_target: bool = True  # read the request's target class when given (text alone works)
    # The graph's class-to-class edges also paint the target's neighbours onto the map: a
    # learned (K, K) table, started from ALFRED train's co-occurrence (where each class is
    # kept), whose row for the target weighs every class channel into one stem input.
    graph_prior: bool = False
    # Calibration of the answer (``calibration.calibrate``): heat^temperature as a
    # probability, mixed with uniform mass over the unexplored free cells at 1 - mix.
    # Fitted after training on the localize calls of train episodes; 1 and 1: none.
    calibration_mix: float = 1.0
    calibration_temperature: float = 1.0
    name: str = "full"  # model name reported in responses

    def __post_init__(self) -> None:
        if self.dim % self.heads != 0:
            raise ValueError(f"dim={self.dim} must be divisible by heads={self.heads}")
        if list(self.channels[: len(BASE_CHANNELS)]) != list(BASE_CHANNELS):
            raise ValueError(f"channels must start with {list(BASE_CHANNELS)}")
        if len(set(self.channels)) != len(self.channels):
            raise ValueError("channels must be unique")

    @property
    def graph_classes(self) -> list[str]:
        """The object classes that are graph nodes: every channel after the base ones."""
        return list(self.channels[len(BASE_CHANNELS) :])

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> LocalizerNetConfig:
        raw = json.loads(text)
        known = set(cls.__dataclass_fields__)
        unknown = set(raw) - known
        if unknown:
            raise ValueError(f"unknown localizer config keys: {sorted(unknown)}")
        return cls(**raw)


def _conv(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation),
        nn.GroupNorm(1, cout),  # batch-size independent: serving batches are 1..16
        nn.ReLU(inplace=True),
    )


class CorrelationGraph(nn.Module):
    """Object correlation graph over the K class channels (Eq. 2-3); see the module doc."""

    def __init__(self, num_classes: int, dim: int, prior: bool = False) -> None:
        super().__init__()
        self.class_embed = nn.Parameter(torch.randn(num_classes, dim) * 0.02)  # (K, d)
        # log w[i, j]: how strongly class j's cells point at class i (see ``prior_map``).
        # Zeros until training copies in the co-occurrence statistics.
        self.cooc = nn.Parameter(torch.zeros(num_classes, num_classes)) if prior else None
        self.w_e = nn.Linear(dim, num_classes, bias=False)  # W_e: (d, K)
        self.w_a = nn.Linear(dim, dim, bias=False)  # W_a: (d, d)
        self.to_tokens = nn.Linear(dim, dim)
        self.context = nn.Linear(dim, dim)

    def prior_map(self, classes: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W): each class channel weighted by its edge from the target's node.

        ``classes`` (B, K, H, W); ``target`` (B,) node index, -1 where unknown (zeros then).
        Weights are exp(log w) capped at 1, so the target's own cells (self edge 0) score 1
        and a class where it is often kept scores its share; the table is learned.
        """
        if self.cooc is None:
            raise RuntimeError("this graph was built without the co-occurrence table")
        known = (target >= 0).to(classes.dtype)  # (B,)
        weights = torch.exp(self.cooc[target.clamp_min(0)].clamp(max=0.0)) * known[:, None]
        return torch.einsum("bk,bkhw->bhw", weights, classes).unsqueeze(1)

    def forward(self, tokens: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
        """tokens (B, N, d) map features X't; masks (B, N, K) class presence per token."""
        mass = masks.sum(dim=1)  # (B, K)
        pooled = torch.einsum("bnk,bnd->bkd", masks, tokens) / (mass.unsqueeze(-1) + 1e-6)
        nodes = pooled + self.class_embed  # X't nodes (B, K, d)
        edges = torch.softmax(self.w_e(nodes), dim=-1)  # E_t = f(X't W_e): (B, K, K)
        update = self.w_a(edges @ nodes)  # E X't W_a: (B, K, d)
        enriched = nodes + update  # X_t nodes, Eq. 3
        # Each token receives the updates of the classes it holds, weighted by share.
        share = masks / (masks.sum(dim=-1, keepdim=True) + 1e-6)  # (B, N, K)
        per_token = self.to_tokens(share @ update)  # (B, N, d)
        seen = (mass > 0).to(tokens.dtype).unsqueeze(-1)  # (B, K, 1)
        scene = (enriched * seen).sum(dim=1) / (seen.sum(dim=1) + 1e-6)  # (B, d)
        return tokens + per_token + self.context(scene).unsqueeze(1)


class LocalizerNet(nn.Module):
    """Map + text token features -> heatmap logits; see the module docstring."""

    def __init__(self, config: LocalizerNetConfig) -> None:
        super().__init__()
        self.config = config
        c, d = len(config.channels), config.dim
        self.text_proj = nn.Sequential(nn.Linear(config.text_dim, d), nn.LayerNorm(d))
        extra = config.mixes + 1 if config.early_fusion else 0
        self.painted = config.use_graph and config.graph_prior and config.use_target
        extra += 1 if self.painted else 0
        if config.early_fusion:
            self.channel_select = nn.Linear(config.text_dim, config.mixes * c)
            if config.use_target:
                self.target_select = nn.Embedding(c, config.mixes * c)
                nn.init.zeros_(self.target_select.weight)  # starts as text-only
        self.stem = nn.Sequential(
            nn.Conv2d(c + extra, config.stem_dim, 1), nn.ReLU(inplace=True),
            _conv(config.stem_dim, config.stem_dim),
        )  # fmt: skip
        self.down1 = nn.Sequential(
            _conv(config.stem_dim, config.mid_dim, stride=2), _conv(config.mid_dim, config.mid_dim)
        )
        self.down2 = nn.Sequential(_conv(config.mid_dim, d, stride=2), _conv(d, d), _conv(d, d))
        if config.use_target:
            # One learned token per class, appended to the text tokens when the target is known.
            self.target_token = nn.Embedding(c, d)
        self.graph = (
            CorrelationGraph(len(config.graph_classes), d, prior=self.painted)
            if config.use_graph
            else None
        )
        self.norm_q = nn.LayerNorm(d)
        self.attn = nn.MultiheadAttention(d, config.heads, batch_first=True)
        self.fuse = nn.Sequential(_conv(3 * d, d), _conv(d, d))
        self.up1 = _conv(d + config.mid_dim, config.mid_dim)
        # Full resolution is the costly level: a 1x1 mix then a 3x3 head keep it cheap.
        self.up0 = nn.Sequential(
            nn.Conv2d(config.mid_dim + config.stem_dim, config.stem_dim, 1), nn.ReLU(inplace=True)
        )
        self.head = nn.Conv2d(config.stem_dim, 1, 3, padding=1)

    def forward(
        self,
        grid: torch.Tensor,
        text: torch.Tensor,
        text_mask: torch.Tensor | None = None,
        target: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """grid (B, C, H, W) in [0, 1]; text (B, L, 384); text_mask (B, L) True = real token.

        ``target`` (B,) long: the target's channel index, -1 where unknown (then, and when
        None, the text alone decides). With a target, the early-fusion mix is its channel and
        a learned class token joins the text tokens.

        Returns logits (B, H, W). Any H, W up to ``MAX_SIDE``: padded to the stride, cropped back.
        """
        if grid.dim() != 4 or grid.shape[1] != len(self.config.channels):
            raise ValueError(
                f"grid must be (B, {len(self.config.channels)}, H, W), got {tuple(grid.shape)}"
            )
        if text.dim() != 3 or text.shape[0] != grid.shape[0]:
            raise ValueError(
                f"text must be (B, L, {self.config.text_dim}), got {tuple(text.shape)}"
            )
        b, _, h0, w0 = grid.shape
        if max(h0, w0) > MAX_SIDE:
            raise ValueError(f"map {h0}x{w0} exceeds the {MAX_SIDE} cells per side limit")
        if text_mask is None:
            text_mask = torch.ones(text.shape[:2], dtype=torch.bool, device=text.device)
        pad_h, pad_w = (-h0) % STRIDE, (-w0) % STRIDE
        if pad_h or pad_w:
            grid = F.pad(grid, (0, pad_w, 0, pad_h))  # zeros: unexplored, no class
        weights = text_mask.to(text.dtype).unsqueeze(-1)  # (B, L, 1)
        pooled_text = (text * weights).sum(1) / weights.sum(1).clamp_min(1.0)  # (B, 384)

        x_in = grid
        if self.config.early_fusion:
            c = grid.shape[1]
            logits = self.channel_select(pooled_text).view(b, -1, c)  # (B, M, C)
            own = torch.zeros_like(grid[:, :1])  # (B, 1, H, W): the target's channel
            if target is not None and self.config.use_target:
                known = (target >= 0).to(grid.dtype)  # (B,)
                t = target.clamp_min(0)
                prior = self.target_select(t).view(b, -1, c)  # (B, M, C)
                logits = logits + prior * known[:, None, None]
                onehot = F.one_hot(t, c).to(grid.dtype) * known[:, None]  # (B, C)
                own = torch.einsum("bc,bchw->bhw", onehot, grid).unsqueeze(1)
            select = torch.softmax(logits, dim=-1)
            mix = torch.einsum("bmc,bchw->bmhw", select, grid)  # (B, M, H, W)
            x_in = torch.cat([grid, mix, own], dim=1)
        if self.painted and self.graph is not None:
            k0 = len(BASE_CHANNELS)
            node = target - k0 if target is not None else torch.full((b,), -1, device=grid.device)
            node = torch.where(node >= 0, node, torch.full_like(node, -1))
            x_in = torch.cat([x_in, self.graph.prior_map(grid[:, k0:], node)], dim=1)
        f0 = self.stem(x_in)  # (B, stem, H, W)
        f1 = self.down1(f0)  # (B, mid, H/2, W/2)
        x = self.down2(f1)  # X't (B, d, h, w)
        _, d, h, w = x.shape
        tokens = x.flatten(2).transpose(1, 2)  # (B, N=h*w, d)
        if self.graph is not None:
            classes = grid[:, len(BASE_CHANNELS) :]  # (B, K, H, W)
            masks = F.avg_pool2d(classes, STRIDE) if classes.shape[1] else classes[..., :h, :w]
            tokens = self.graph(tokens, masks.flatten(2).transpose(1, 2))  # (B, N, d)

        xs = self.text_proj(text)  # Xs (B, L, d)
        if target is not None and self.config.use_target:
            token = self.target_token(target.clamp_min(0)).unsqueeze(1)  # (B, 1, d)
            xs = torch.cat([xs, token], dim=1)  # (B, L+1, d)
            text_mask = torch.cat([text_mask, (target >= 0).unsqueeze(1)], dim=1)
        attended, _ = self.attn(
            self.norm_q(tokens), xs, xs, key_padding_mask=~text_mask, need_weights=False
        )  # H (B, N, d): map queries, text keys and values
        xt = tokens.transpose(1, 2).reshape(b, d, h, w)
        ht = attended.transpose(1, 2).reshape(b, d, h, w)
        z = self.fuse(torch.cat([xt, ht, xt * ht], dim=1))  # (B, d, h, w)
        # Nearest upsampling: exact for the padded sizes and far cheaper than bilinear on CPU.
        z = F.interpolate(z, scale_factor=2, mode="nearest")
        z = self.up1(torch.cat([z, f1], dim=1))  # (B, mid, H/2, W/2)
        z = F.interpolate(z, scale_factor=2, mode="nearest")
        z = self.up0(torch.cat([z, f0], dim=1))  # (B, stem, H, W)
        return self.head(z)[:, 0, :h0, :w0]  # (B, H, W) logits, padding cropped

    def graph_parameters(self) -> list[str]:
        """Names of the parameters that belong to the graph path (empty without it)."""
        return [n for n, _ in self.named_parameters() if n.startswith("graph.")]


def save_model(model: LocalizerNet, folder: str | Path) -> Path:
    """Writes config.json + model.safetensors into ``folder``; returns the folder."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(model.config.to_json() + "\n")
    state = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    save_file(state, str(out / WEIGHTS_FILE), metadata={"format": "pt"})
    return out


def load_model(folder: str | Path) -> LocalizerNet:
    """Rebuilds the network from its own config.json and loads its weights (eval mode)."""
    src = Path(folder)
    cfg_path, w_path = src / CONFIG_FILE, src / WEIGHTS_FILE
    if not cfg_path.is_file() or not w_path.is_file():
        raise FileNotFoundError(f"{src} must hold {CONFIG_FILE} and {WEIGHTS_FILE}")
    model = LocalizerNet(LocalizerNetConfig.from_json(cfg_path.read_text()))
    model.load_state_dict(load_file(str(w_path)), strict=True)
    model.eval()
    return model
