"""The localizer network: shapes, save/load, overfitting, and what the no-graph option changes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from thinkbot.models.localizer.network import (
    BASE_CHANNELS,
    LocalizerNet,
    LocalizerNetConfig,
    load_model,
    save_model,
)

CLASSES = ["Fridge", "CounterTop", "Mug", "SinkBasin", "Apple"]


# The tiny models here run on one torch thread (conftest's one_torch_thread says why).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def tiny_config(**overrides: object) -> LocalizerNetConfig:
    kwargs: dict[str, object] = {
        "channels": [*BASE_CHANNELS, *CLASSES],
        "dim": 16,
        "stem_dim": 8,
        "mid_dim": 12,
        "heads": 2,
    }
    kwargs.update(overrides)
    return LocalizerNetConfig(**kwargs)


def random_batch(b: int, h: int, w: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    grid = (torch.rand(b, len(BASE_CHANNELS) + len(CLASSES), h, w, generator=g) > 0.8).float()
    text = torch.randn(b, 6, 384, generator=g)
    return grid, text


@pytest.mark.parametrize(("h", "w"), [(1, 1), (5, 7), (16, 16), (37, 51), (64, 64), (130, 3)])
def test_output_shape_matches_any_map_size(h: int, w: int) -> None:
    model = LocalizerNet(tiny_config()).eval()
    grid, text = random_batch(2, h, w)
    with torch.inference_mode():
        out = model(grid, text)
    assert out.shape == (2, h, w)
    assert torch.isfinite(out).all()


def test_text_padding_mask_ignores_padded_tokens() -> None:
    torch.manual_seed(0)
    model = LocalizerNet(tiny_config()).eval()
    grid, text = random_batch(1, 12, 12)
    mask = torch.tensor([[True, True, True, False, False, False]])
    garbage = text.clone()
    garbage[:, 3:] = 100.0
    with torch.inference_mode():
        a = model(grid, text, mask)
        b = model(grid, garbage, mask)
        c = model(grid, text[:, :3])
    torch.testing.assert_close(a, b)
    torch.testing.assert_close(a, c)


def test_bad_inputs_raise_clear_errors() -> None:
    model = LocalizerNet(tiny_config())
    grid, text = random_batch(1, 8, 8)
    with pytest.raises(ValueError, match="grid must be"):
        model(grid[:, :3], text)
    with pytest.raises(ValueError, match="exceeds"):
        model(torch.zeros(1, grid.shape[1], 513, 4), text)
    with pytest.raises(ValueError, match="divisible"):
        tiny_config(dim=10, heads=4)
    with pytest.raises(ValueError, match="start with"):
        tiny_config(channels=["Fridge", *BASE_CHANNELS])


def test_save_load_gives_identical_outputs(tmp_path: Path) -> None:
    torch.manual_seed(1)
    model = LocalizerNet(tiny_config(name="full")).eval()
    save_model(model, tmp_path / "m")
    saved = json.loads((tmp_path / "m" / "config.json").read_text())
    assert saved["channels"] == [*BASE_CHANNELS, *CLASSES]
    loaded = load_model(tmp_path / "m")
    assert loaded.config == model.config
    grid, text = random_batch(3, 20, 13)
    with torch.inference_mode():
        torch.testing.assert_close(model(grid, text), loaded(grid, text), rtol=0, atol=0)


def test_load_rejects_unknown_config_keys(tmp_path: Path) -> None:
    save_model(LocalizerNet(tiny_config()), tmp_path)
    raw = json.loads((tmp_path / "config.json").read_text())
    raw["dropout_typo"] = 0.1
    (tmp_path / "config.json").write_text(json.dumps(raw))
    with pytest.raises(ValueError, match="dropout_typo"):
        load_model(tmp_path)


def test_no_graph_changes_only_the_graph_path() -> None:
    torch.manual_seed(2)
    full = LocalizerNet(tiny_config())
    ablated = LocalizerNet(tiny_config(use_graph=False, name="no-graph"))
    full_keys, ablated_keys = set(full.state_dict()), set(ablated.state_dict())
    extra = full_keys - ablated_keys
    assert ablated_keys <= full_keys
    assert extra and all(k.startswith("graph.") for k in extra)
    assert set(full.graph_parameters()) == {k for k in extra}
    assert ablated.graph_parameters() == []
    # Sharing every non-graph weight, the two differ exactly by the graph's contribution:
    # with the graph's outputs zeroed, they agree; with them on, they do not.
    ablated.load_state_dict({k: v for k, v in full.state_dict().items() if k in ablated_keys})
    full.eval()
    ablated.eval()
    grid, text = random_batch(2, 24, 24)
    with torch.inference_mode():
        differ = (full(grid, text) - ablated(grid, text)).abs().max()
        assert full.graph is not None
        for lin in (full.graph.to_tokens, full.graph.context):
            lin.weight.zero_()
            lin.bias.zero_()
        torch.testing.assert_close(full(grid, text), ablated(grid, text))
    assert differ > 1e-4


def test_graph_edges_are_a_row_stochastic_k_by_k_matrix() -> None:
    model = LocalizerNet(tiny_config())
    graph = model.graph
    assert graph is not None
    nodes = torch.randn(2, len(CLASSES), 16)
    edges = torch.softmax(graph.w_e(nodes), dim=-1)
    assert edges.shape == (2, len(CLASSES), len(CLASSES))
    torch.testing.assert_close(edges.sum(-1), torch.ones(2, len(CLASSES)))


def test_tiny_config_overfits_a_handful_of_examples() -> None:
    torch.manual_seed(3)
    rng = np.random.default_rng(3)
    model = LocalizerNet(tiny_config())
    n, h, w = 5, 12, 12
    grid = torch.zeros(n, len(BASE_CHANNELS) + len(CLASSES), h, w)
    target = torch.zeros(n, h, w)
    texts = torch.randn(len(CLASSES), 4, 384)
    text = torch.zeros(n, 4, 384)
    for i in range(n):
        for k in range(len(CLASSES)):  # every class somewhere; the text says which one
            y, x = rng.integers(0, h - 2), rng.integers(0, w - 2)
            grid[i, len(BASE_CHANNELS) + k, y : y + 2, x : x + 2] = 1
        k = i % len(CLASSES)
        target[i] = grid[i, len(BASE_CHANNELS) + k]
        text[i] = texts[k]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=torch.tensor(5.0))
    first = None
    for _ in range(120):
        opt.zero_grad()
        loss = loss_fn(model(grid, text), target)
        loss.backward()
        opt.step()
        first = first if first is not None else float(loss.detach())
    model.eval()
    with torch.inference_mode():
        logits = model(grid, text)
    best = logits.flatten(1).argmax(1)
    hits = target.flatten(1).gather(1, best[:, None]).squeeze(1)
    assert first is not None and float(loss.detach()) < 0.3 * first
    assert hits.sum() == n


def test_graph_prior_paints_the_classes_the_target_is_kept_in() -> None:
    model = LocalizerNet(tiny_config(graph_prior=True))
    graph = model.graph
    assert graph is not None and graph.cooc is not None
    mug, sink, fridge = (CLASSES.index(c) for c in ("Mug", "SinkBasin", "Fridge"))
    with torch.no_grad():
        graph.cooc.fill_(-30.0)
        graph.cooc.fill_diagonal_(0.0)
        graph.cooc[mug, sink] = math.log(0.5)
        graph.cooc[mug, fridge] = 3.0  # capped at weight 1: no class outranks a sighting
    classes = torch.zeros(2, len(CLASSES), 4, 4)
    classes[:, sink, 1, 1] = 1.0
    classes[:, mug, 2, 2] = 1.0
    classes[:, fridge, 3, 3] = 1.0
    painted = graph.prior_map(classes, torch.tensor([mug, -1]))
    assert painted.shape == (2, 1, 4, 4)
    assert painted[0, 0, 1, 1].item() == pytest.approx(0.5)
    assert painted[0, 0, 2, 2].item() == pytest.approx(1.0)
    assert painted[0, 0, 3, 3].item() == pytest.approx(1.0)
    assert painted[0, 0, 0, 0].item() == 0.0
    assert painted[1].abs().max().item() == 0.0  # unknown target: nothing painted


def test_no_graph_with_the_graph_prior_is_the_same_network_minus_the_graph() -> None:
    torch.manual_seed(4)
    full = LocalizerNet(tiny_config(graph_prior=True))
    ablated = LocalizerNet(tiny_config(use_graph=False, graph_prior=True, name="no-graph"))
    state = full.state_dict()
    stem_key = "stem.0.weight"
    assert state[stem_key].shape[1] == ablated.state_dict()[stem_key].shape[1] + 1
    # The painted channel is the stem's last input; without it and the graph's outputs
    # the full network computes exactly what the ablation does.
    shared = {k: v for k, v in state.items() if k in ablated.state_dict()}
    shared[stem_key] = state[stem_key][:, :-1]
    ablated.load_state_dict(shared)
    full.eval()
    ablated.eval()
    grid, text = random_batch(2, 16, 16)
    target = torch.tensor([len(BASE_CHANNELS) + 2, -1])
    with torch.inference_mode():
        before = full(grid, text, None, target) - ablated(grid, text, None, target)
        assert before.abs().max() > 1e-4
        assert full.graph is not None
        for lin in (full.graph.to_tokens, full.graph.context):
            lin.weight.zero_()
            lin.bias.zero_()
        full.stem[0].weight[:, -1].zero_()
        after = ablated(grid, text, None, target)
        torch.testing.assert_close(full(grid, text, None, target), after)
