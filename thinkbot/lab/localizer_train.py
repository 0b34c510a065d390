"""Training the localizer on GridHome's train split (CPU, minutes, seeded).

Budgeted by wall time *and* a step count, whichever ends first: the CPU is shared, so wall
time alone would make runs irreproducible, and steps alone could overrun the time limit.
Validation (GridHome valid_seen) picks the checkpoint that is saved; valid_unseen is never
looked at here (it is the benchmark's).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (torch convention)

from thinkbot.lab.localizer_data import Dataset, merge
from thinkbot.models.localizer.evaluate import score_heatmap, summarize
from thinkbot.models.localizer.network import LocalizerNet, LocalizerNetConfig, save_model
from thinkbot.models.localizer.text import TextEncoder, pad_text

DATA_VERSION = 1  # bump when the generator changes, so stale caches are not reused
KEEP_CHOICES = ("best", "last")  # TrainConfig.keep: which step's weights are saved


@dataclass
class TrainConfig:
    """Every knob of a training run; saved as train_config.json beside the weights."""

    out: str = "models/localizer/weights/full"
    minutes: float = 25.0  # wall budget for the whole run, data generation included
    max_steps: int = 4000
    seed: int = 0
    use_graph: bool = True
    batch_size: int = 16
    lr: float = 2e-3
    weight_decay: float = 1e-4
    pos_weight: float = 4.0  # BCE weight on true cells: they are a few percent of a map
    target_rate: float = 0.5  # share of examples that also get the target class
    # Share of each batch drawn from examples whose target is not on the map yet: the seen
    # ones are learned in a few hundred steps, the unseen ones carry the priors to learn.
    unseen_rate: float = 0.5
    augment_transpose: bool = False  # also swap rows/columns (untried: the shipped runs had it off)
    train_episodes: int = 1500
    # ALFRED train trajectories whose imported scenes join the training data (0 = GridHome
    # only; needs ``alfred``, a folder or alfred_lite.tar.gz). Train split only.
    alfred: str | None = None
    alfred_trajectories: int = 0
    # Start the graph's class-to-class table from ALFRED train's co-occurrence statistics
    # (``thinkbot/alfred/priors.py``'s placement counts) and learn it from there.
    graph_prior: bool = False
    alfred_valid: int = 150  # ALFRED valid_seen examples joining the validation set
    # Datasets pickled by scripts/agent_localize_data.py (the agent's own localize calls on
    # train episodes) joining the training data: the maps the executor's searches reveal
    # and the completer's texts, which the expert and random walks above do not give.
    extra_data: tuple[str, ...] = ()
    # A trained network (a weights folder) to start from instead of a random init
    # (``warm_start``: its weights are copied where they fit, channels matched by name).
    init: str | None = None
    valid_episodes: int = 60
    valid_examples: int = 600
    # Which weights are saved: "best", the evaluation with the highest valid_seen top1, or
    # "last", the final step's. With ALFRED scenes added, valid top1 stays within its noise
    # (0.817-0.842 over 40 evaluations of 600 examples, +-0.015) from the first one on, so
    # "best" picks a step by chance, and early ones keep a network that has barely learned
    # the new rooms (issue 12: a warm start kept step 750 of 6000).
    keep: str = "best"  # one of KEEP_CHOICES
    eval_every: int = 150
    threads: int = 2
    cache_dir: str = field(default_factory=lambda: str(Path.home() / ".cache" / "thinkbot"))


def _cached(key: str, cache_dir: str, build: Callable[[], Dataset]) -> Dataset:
    """``build()`` with an on-disk cache (a local pickle this code wrote; never shipped)."""
    from thinkbot.sim.mapping import CATEGORIES

    # The channel list is part of the key: GridHome may add map classes between runs.
    channels = hashlib.sha256("|".join(CATEGORIES).encode()).hexdigest()[:8]
    path = Path(cache_dir) / f"localizer-data-v{DATA_VERSION}-{channels}-{key}.pkl"
    if path.is_file():
        with path.open("rb") as f:
            data = pickle.load(f)
        if isinstance(data, Dataset) and data.categories == list(CATEGORIES):
            return data
    data = build()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")  # concurrent runs never share a temp file
    with tmp.open("wb") as f:
        pickle.dump(data, f, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(path)
    return data


def cached_dataset(
    split: str, n_episodes: int, seed: int, cache_dir: str, progress: Callable[[int], None] | None
) -> Dataset:
    """``make_dataset`` through the on-disk cache."""
    from thinkbot.lab.localizer_data import make_dataset

    return _cached(
        f"{split}-{n_episodes}-{seed}",
        cache_dir,
        lambda: make_dataset(split, n_episodes, seed=seed, progress=progress),
    )


def cached_alfred(path: str, n: int, seed: int, cache_dir: str) -> Dataset:
    """``alfred_train_dataset`` (ALFRED train scenes) through the same cache."""
    from thinkbot.lab.localizer_data import alfred_train_dataset

    return _cached(
        f"alfred-train-{n}-{seed}", cache_dir, lambda: alfred_train_dataset(path, n, seed)
    )


def load_extra(path: str) -> Dataset:
    """A ``Dataset`` pickled by scripts/agent_localize_data.py (a local file of this
    project's own, like the cache), refused unless its channels are GridHome's now."""
    from thinkbot.sim.mapping import CATEGORIES

    with Path(path).open("rb") as f:
        data = pickle.load(f)
    if not isinstance(data, Dataset):
        raise ValueError(f"{path} holds a {type(data).__name__}, not a localizer Dataset")
    if data.categories != list(CATEGORIES):
        raise ValueError(f"{path} was captured with other map channels; capture it again")
    return data


def cooccurrence_init(classes: list[str], floor: float = 1e-3) -> torch.Tensor:
    """(K, K) log-weights: row i = log P(an instance of class i starts in class j), from
    ALFRED train's placement counts over every room type, capped at 0; the diagonal is 0 (a
    class's own cells point at it) and pairs never seen get log(``floor``)."""
    from thinkbot.sim.capabilities import alfred_statistics

    placement: dict[str, dict[str, dict[str, int]]] = alfred_statistics()["placement"]
    counts: dict[str, dict[str, float]] = {}
    for per_room in placement.values():
        for obj, receps in per_room.items():
            row = counts.setdefault(obj, {})
            for recep, n in receps.items():
                row[recep] = row.get(recep, 0.0) + float(n)
    index = {c: j for j, c in enumerate(classes)}
    table = torch.full((len(classes), len(classes)), math.log(floor))
    for obj, row in counts.items():
        i = index.get(obj)
        total = sum(row.values())
        if i is None or total <= 0:
            continue
        for recep, share in row.items():
            j = index.get(recep)
            if j is not None:
                table[i, j] = math.log(max(share / total, floor))
    table.fill_diagonal_(0.0)
    return table


def warm_start(model: LocalizerNet, folder: str) -> dict[str, int]:
    """Copies the network in ``folder`` into ``model`` wherever it fits: every parameter of
    the same shape, and the per-channel rows of those that grow with the channel list
    (channels matched by name, so a map class added since keeps its fresh init). The
    painted co-occurrence input, absent from a network without it, starts at zero weight:
    the warm model first computes what the old one did. Returns how many parameters were
    copied whole and by channel."""
    from thinkbot.models.localizer.network import BASE_CHANNELS, load_model

    old = load_model(folder)
    oc, nc = old.config.channels, model.config.channels
    if old.config.mixes != model.config.mixes or old.config.dim != model.config.dim:
        raise ValueError(f"{folder}: a network of another shape cannot start this one")
    pairs = [(nc.index(ch), i) for i, ch in enumerate(oc) if ch in nc]
    ni = torch.tensor([n for n, _ in pairs])
    oi = torch.tensor([o for _, o in pairs])
    k0 = len(BASE_CHANNELS)
    gn, go = ni[ni >= k0] - k0, oi[ni >= k0] - k0  # graph nodes: the class channels
    m, n_old, n_new = model.config.mixes, len(oc), len(nc)
    src = old.state_dict()
    counts = {"whole": 0, "by_channel": 0}
    with torch.no_grad():
        for name, dst in model.state_dict().items():
            w = src.get(name)
            if w is None:
                continue
            if w.shape == dst.shape and oc == nc:
                dst.copy_(w)
                counts["whole"] += 1
                continue
            if name == "channel_select.weight":
                dst.view(m, n_new, -1)[:] = 0.0  # a new channel: each mix's least-chosen
                dst.view(m, n_new, -1)[:, ni] = w.view(m, n_old, -1)[:, oi]
            elif name == "channel_select.bias":
                dst.view(m, n_new)[:] = w.view(m, n_old).min(dim=1, keepdim=True).values
                dst.view(m, n_new)[:, ni] = w.view(m, n_old)[:, oi]
            elif name == "target_select.weight":
                dst.zero_()
                d3, w3 = dst.view(n_new, m, n_new), w.view(n_old, m, n_old)
                rows = w3[oi][:, :, oi]
                d3[ni[:, None, None], torch.arange(m)[None, :, None], ni[None, None, :]] = rows
            elif name == "target_token.weight":
                dst[ni] = w[oi]
            elif name == "stem.0.weight":
                dst[:, ni] = w[:, oi]
                extra = w.shape[1] - n_old  # the mixes and the target's own channel
                dst[:, n_new : n_new + extra] = w[:, n_old:]
                dst[:, n_new + extra :] = 0.0  # the painted prior, when new
            elif name == "graph.class_embed":
                dst[gn] = w[go]
            elif name == "graph.w_e.weight":
                dst[:] = 0.0  # edges to a new class start even (a small share)
                dst[gn] = w[go]
            elif w.shape == dst.shape:
                dst.copy_(w)
                counts["whole"] += 1
                continue
            else:
                raise ValueError(f"{folder}: no rule to carry {name} {tuple(w.shape)}")
            counts["by_channel"] += 1
    return counts


def target_seen(data: Dataset) -> np.ndarray:
    """(N,) bool: whether each example's target class already appears on its map."""
    index = {c: i for i, c in enumerate(data.categories)}
    seen = np.zeros(len(data), dtype=bool)
    grids: dict[int, np.ndarray] = {}
    for i, ex in enumerate(data.examples):
        if ex.snapshot not in grids:
            grids = {ex.snapshot: data.snapshots[ex.snapshot].grid()}  # examples are grouped
        k = index.get(ex.target)
        seen[i] = k is not None and bool(grids[ex.snapshot][k].any())
    return seen


def make_batch(
    data: Dataset,
    indices: list[int],
    text_features: dict[str, torch.Tensor],
    rng: np.random.Generator | None,
    target_rate: float = 1.0,
    augment_transpose: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(grid (B,C,H,W), text (B,L,384), text_mask (B,L), truth (B,H,W), valid (B,H,W),
    target (B,) channel index or -1).

    Maps of different sizes are zero-padded right and bottom to the largest; ``valid`` marks
    real cells. With ``rng``, each example is flipped at random (layouts have no preferred
    orientation; the text does not mention directions) and the target class is given with
    probability ``target_rate`` (else -1), so the network learns to work from the text alone.
    ``augment_transpose`` also swaps rows and columns at random (maps are then padded square).
    """
    items = [data.item(i) for i in indices]
    transpose = rng is not None and augment_transpose
    side = max(max(g.shape[1], g.shape[2]) for g, *_ in items)
    h = side if transpose else max(g.shape[1] for g, *_ in items)
    w = side if transpose else max(g.shape[2] for g, *_ in items)
    c = items[0][0].shape[0]
    grid = np.zeros((len(items), c, h, w), dtype=np.float32)
    truth = np.zeros((len(items), h, w), dtype=np.float32)
    valid = np.zeros((len(items), h, w), dtype=np.float32)
    for b, (g, _, t, _) in enumerate(items):
        if rng is not None:  # the 8 symmetries of the square: flips and a transpose
            if rng.random() < 0.5:
                g, t = g[:, :, ::-1], t[:, ::-1]
            if rng.random() < 0.5:
                g, t = g[:, ::-1, :], t[::-1, :]
            if transpose and rng.random() < 0.5:
                g, t = g.transpose(0, 2, 1), t.T
        gh, gw = g.shape[1:]
        grid[b, :, :gh, :gw] = g
        truth[b, :gh, :gw] = t
        valid[b, :gh, :gw] = 1
    text, mask = pad_text([text_features[it[1]] for it in items])
    channels = data.categories
    target = torch.tensor(
        [
            channels.index(ex.target)
            if ex.target in channels and (rng is None or rng.random() < target_rate)
            else -1
            for *_, ex in items
        ],
        dtype=torch.long,
    )
    return (
        torch.from_numpy(grid),
        text,
        mask,
        torch.from_numpy(truth),
        torch.from_numpy(valid),
        target,
    )


def masked_bce(
    logits: torch.Tensor, truth: torch.Tensor, valid: torch.Tensor, pos_weight: float
) -> torch.Tensor:
    """Mean BCE over real cells (paper: binary cross-entropy), true cells weighted up."""
    loss = F.binary_cross_entropy_with_logits(
        logits, truth, pos_weight=torch.tensor(pos_weight), reduction="none"
    )
    return (loss * valid).sum() / valid.sum().clamp_min(1.0)


def evaluate(
    model: LocalizerNet,
    data: Dataset,
    indices: list[int],
    text_features: dict[str, torch.Tensor],
    pos_weight: float,
    batch_size: int = 32,
    with_target: bool = True,
) -> dict[str, float]:
    """Mean loss and the benchmark's top1/top3/mean_dist_m on ``indices``.

    ``with_target`` gives the target class as the benchmark's requests do; False = text only.
    """
    model.eval()
    losses, scores = [], []
    with torch.inference_mode():
        for s in range(0, len(indices), batch_size):
            chunk = indices[s : s + batch_size]
            grid, text, mask, truth, valid, target = make_batch(data, chunk, text_features, None)
            if not with_target:
                target = torch.full_like(target, -1)
            logits = model(grid, text, mask, target)
            losses.append(float(masked_bce(logits, truth, valid, pos_weight)) * len(chunk))
            heat = torch.sigmoid(logits).numpy()
            for b, i in enumerate(chunk):
                _, _, t, _ = data.item(i)
                h, w = t.shape
                scores.append(score_heatmap(heat[b, :h, :w], t))
    model.train()
    row = summarize(scores)
    return {
        "loss": sum(losses) / max(len(indices), 1),
        "top1": float(row["top1"]),
        "top3": float(row["top3"]),
        "mean_dist_m": float(row["mean_dist_m"]),
    }


def save_curve(history: list[dict[str, float]], path: Path, title: str) -> None:
    """Training loss and validation loss/top1 against steps, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")  # no display on a server
    import matplotlib.pyplot as plt

    steps = [h["step"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=90)
    ax.plot(steps, [h["train_loss"] for h in history], label="train loss")
    ax.plot(steps, [h["valid_loss"] for h in history], label="valid_seen loss")
    ax.set_xlabel("step")
    ax.set_ylabel("BCE")
    ax2 = ax.twinx()
    ax2.plot(steps, [h["valid_top1"] for h in history], "g--", label="valid_seen top1")
    ax2.set_ylabel("top1 (1 m)")
    ax2.set_ylim(0, 1)
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [str(ln.get_label()) for ln in lines], loc="center right", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def train(cfg: TrainConfig, show_progress: bool = True) -> dict[str, object]:
    """Runs one training; writes weights, config, curve and a log into ``cfg.out``."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    if cfg.keep not in KEEP_CHOICES:
        raise ValueError(f"keep must be one of {KEEP_CHOICES}, not {cfg.keep!r}")
    extras = [load_extra(path) for path in cfg.extra_data]  # a bad file fails before any work
    t0 = time.monotonic()
    deadline = t0 + cfg.minutes * 60.0
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "full" if cfg.use_graph else "no-graph"

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[info]}"),
        disable=not show_progress,
    ) as bar:

        def gridhome_data(split: str, episodes: int) -> Dataset:
            task = bar.add_task(f"data {split}", total=episodes, info="")
            data = cached_dataset(
                split, episodes, cfg.seed, cfg.cache_dir, lambda n: bar.update(task, completed=n)
            )
            bar.update(task, completed=episodes)
            return data

        train_data = gridhome_data("train", cfg.train_episodes)
        if cfg.alfred and cfg.alfred_trajectories > 0:
            task_a = bar.add_task("data alfred train", total=None, info="")
            alfred_data = cached_alfred(
                cfg.alfred, cfg.alfred_trajectories, cfg.seed, cfg.cache_dir
            )
            train_data = merge(train_data, alfred_data)
            bar.update(task_a, total=1, completed=1, info=f"{len(alfred_data)} examples")
        for calls in extras:
            train_data = merge(train_data, calls)
        valid_data = gridhome_data("valid_seen", cfg.valid_episodes)
        if cfg.alfred and cfg.alfred_valid > 0:
            from thinkbot.lab.localizer_benchmark import alfred_dataset

            # Checkpoints are chosen on valid_seen of both sources (seed 1: not the
            # benchmark's own sample of seed 0).
            extra = alfred_dataset(cfg.alfred, "valid_seen", cfg.alfred_valid, seed=1)
            valid_data = merge(valid_data, extra)
        data_s = time.monotonic() - t0

        encoder = TextEncoder()
        texts = sorted(set(train_data.texts()) | set(valid_data.texts()))
        text_features = dict(zip(texts, encoder.encode(texts), strict=True))

        net_cfg = LocalizerNetConfig(
            channels=list(train_data.categories),
            use_graph=cfg.use_graph,
            graph_prior=cfg.graph_prior,
            name=name,
        )
        model = LocalizerNet(net_cfg)
        if model.graph is not None and model.graph.cooc is not None:
            with torch.no_grad():
                model.graph.cooc.copy_(cooccurrence_init(net_cfg.graph_classes))
        if cfg.init:
            warm_start(model, cfg.init)
        model.train()
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        warmup = 50

        reserve = 45.0  # seconds kept for the final evaluation and saving
        train_t0 = time.monotonic()
        train_s = max(deadline - reserve - train_t0, 1.0)

        def lr_at(s: int) -> float:
            # Cosine over whichever budget runs out first (steps or wall time), so a run
            # slowed by a busy CPU still ends at a low learning rate.
            if s < warmup:
                return cfg.lr * (s + 1) / warmup
            done = max(s / cfg.max_steps, (time.monotonic() - train_t0) / train_s)
            return cfg.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, done)))

        vrng = random.Random(cfg.seed)
        n_valid = min(cfg.valid_examples, len(valid_data))
        valid_idx = sorted(vrng.sample(range(len(valid_data)), n_valid))
        rng = np.random.default_rng(cfg.seed)
        unseen_pool = np.flatnonzero(~target_seen(train_data))
        history: list[dict[str, float]] = []
        best: dict[str, object] = {"top1": -1.0}
        best_state: dict[str, torch.Tensor] | None = None  # weights of the best valid step
        last_metrics: dict[str, float] = {}  # the final evaluation's (the run ends with one)
        running: list[float] = []
        step = 0
        task_t = bar.add_task(f"train {name}", total=cfg.max_steps, info="")
        while step < cfg.max_steps and time.monotonic() < deadline - reserve:
            from_unseen = rng.random(cfg.batch_size) < cfg.unseen_rate
            idx = [
                int(unseen_pool[rng.integers(len(unseen_pool))])
                if pick and len(unseen_pool)
                else int(rng.integers(len(train_data)))
                for pick in from_unseen
            ]
            grid, text, mask, truth, valid, target = make_batch(
                train_data, idx, text_features, rng, cfg.target_rate, cfg.augment_transpose
            )
            for g in opt.param_groups:
                g["lr"] = lr_at(step)
            logits = model(grid, text, mask, target)
            loss = masked_bce(logits, truth, valid, cfg.pos_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            running.append(float(loss.detach()))
            step += 1
            last = step >= cfg.max_steps or time.monotonic() >= deadline - reserve
            if step % cfg.eval_every == 0 or last:
                metrics = evaluate(model, valid_data, valid_idx, text_features, cfg.pos_weight)
                last_metrics = metrics
                history.append(
                    {
                        "step": step,
                        "minutes": (time.monotonic() - t0) / 60.0,
                        "train_loss": float(np.mean(running[-cfg.eval_every :])),
                        "valid_loss": metrics["loss"],
                        "valid_top1": metrics["top1"],
                        "valid_top3": metrics["top3"],
                        "valid_mean_dist_m": metrics["mean_dist_m"],
                    }
                )
                if metrics["top1"] > float(best["top1"]):  # type: ignore[arg-type]
                    best = {"top1": metrics["top1"], "step": step, "metrics": metrics}
                    best_state = {k: v.clone() for k, v in model.state_dict().items()}
                info = f"loss {history[-1]['train_loss']:.3f} valid top1 {metrics['top1']:.3f}"
                bar.update(task_t, info=info)
            bar.update(task_t, completed=step)

    kept_step, kept_metrics = (
        (best.get("step"), best.get("metrics")) if cfg.keep == "best" else (step, last_metrics)
    )
    if cfg.keep == "best" and best_state is not None:
        model.load_state_dict(best_state)
    text_only = evaluate(
        model, valid_data, valid_idx, text_features, cfg.pos_weight, with_target=False
    )
    model.eval()
    save_model(model, out)
    save_curve(history, out / "curve.png", f"{name}: GridHome train, valid_seen curve")
    summary: dict[str, object] = {
        "model": name,
        "steps": step,
        "best_step": best.get("step"),
        "best_valid_seen": best.get("metrics"),
        "kept": cfg.keep,  # which weights were saved (see TrainConfig.keep)
        "kept_step": kept_step,
        "kept_valid_seen": kept_metrics,
        "kept_valid_seen_text_only": text_only,
        "train_examples": len(train_data),
        "train_examples_target_unseen": len(unseen_pool),
        "train_snapshots": len(train_data.snapshots),
        "valid_examples": len(valid_idx),
        "distinct_texts": len(texts),
        "data_seconds": round(data_s, 1),
        "wall_minutes": round((time.monotonic() - t0) / 60.0, 2),
        "parameters": sum(p.numel() for p in model.parameters()),
        "history": history,
        "config": asdict(cfg),
    }
    (out / "train_log.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
