"""``warm_start``: a trained localizer starts a new one, channels matched by name."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from thinkbot.lab.localizer_train import warm_start
from thinkbot.models.localizer.network import (
    BASE_CHANNELS,
    LocalizerNet,
    LocalizerNetConfig,
    save_model,
)

OLD = ["Fridge", "CounterTop", "Mug", "SinkBasin", "Apple"]


def _config(classes: list[str], **kw: object) -> LocalizerNetConfig:
    sizes: dict[str, object] = {"dim": 16, "stem_dim": 8, "mid_dim": 12, "heads": 2}
    return LocalizerNetConfig(channels=[*BASE_CHANNELS, *classes], **{**sizes, **kw})


def _trained(tmp_path: Path, **kw: object) -> tuple[LocalizerNet, Path]:
    torch.manual_seed(1)
    old = LocalizerNet(_config(OLD, **kw))
    with torch.no_grad():  # a trained net has every table filled, the target rows too
        for p in old.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    return old, save_model(old, tmp_path / "old")


def test_the_same_channels_give_the_same_network(tmp_path: Path) -> None:
    old, folder = _trained(tmp_path, use_graph=False)
    torch.manual_seed(2)
    new = LocalizerNet(_config(OLD, use_graph=False))
    assert warm_start(new, str(folder)) == {"whole": len(old.state_dict()), "by_channel": 0}
    grid = (torch.rand(2, len(BASE_CHANNELS) + len(OLD), 12, 12) > 0.8).float()
    text = torch.randn(2, 4, 384)
    target = torch.tensor([len(BASE_CHANNELS) + 2, -1])
    old.eval()
    new.eval()
    with torch.inference_mode():
        torch.testing.assert_close(new(grid, text, None, target), old(grid, text, None, target))


def test_a_class_added_since_keeps_its_fresh_rows(tmp_path: Path) -> None:
    old, folder = _trained(tmp_path)
    classes = [*OLD[:2], "Boots", *OLD[2:]]  # a new class, even mid-list: matched by name
    new = LocalizerNet(_config(classes, graph_prior=True))
    fresh_token = new.target_token.weight[len(BASE_CHANNELS) + 2].detach().clone()
    counts = warm_start(new, str(folder))
    assert counts["by_channel"] == 7  # both selects, the token, the stem, two graph tables
    o, n = old.state_dict(), new.state_dict()
    k0 = len(BASE_CHANNELS)
    for name in OLD:
        i, j = OLD.index(name) + k0, classes.index(name) + k0
        torch.testing.assert_close(n["target_token.weight"][j], o["target_token.weight"][i])
        torch.testing.assert_close(n["stem.0.weight"][:, j], o["stem.0.weight"][:, i])
        torch.testing.assert_close(n["graph.class_embed"][j - k0], o["graph.class_embed"][i - k0])
    torch.testing.assert_close(n["target_token.weight"][k0 + 2], fresh_token)
    c_old, c_new = len(OLD) + k0, len(classes) + k0
    extra = o["stem.0.weight"].shape[1] - c_old  # the mixes and the target's channel
    torch.testing.assert_close(
        n["stem.0.weight"][:, c_new : c_new + extra], o["stem.0.weight"][:, c_old:]
    )
    assert n["stem.0.weight"][:, c_new + extra :].abs().max() == 0  # the painted prior: off
    torch.testing.assert_close(n["down2.0.0.weight"], o["down2.0.0.weight"])
    wrong = LocalizerNet(_config(OLD, dim=32))
    with pytest.raises(ValueError, match="another shape"):
        warm_start(wrong, str(folder))
