"""``fused_forward`` computes the network's own function: equal to ``LocalizerNet.forward``
on random networks of every configuration, map size and target case; its compiled form
(``compiled_fused_forward``, what the service runs) gives the same bits."""

from __future__ import annotations

import pytest
import torch

from thinkbot.models.localizer.fused_forward import compiled_fused_forward, fused_forward
from thinkbot.models.localizer.network import BASE_CHANNELS, LocalizerNet, LocalizerNetConfig

CLASSES = ["Fridge", "CounterTop", "Mug", "Cabinet", "SinkBasin", "Apple"]


def _net(seed: int, **overrides: object) -> LocalizerNet:
    torch.manual_seed(seed)
    cfg = LocalizerNetConfig(
        channels=[*BASE_CHANNELS, *CLASSES], dim=16, stem_dim=8, mid_dim=8, heads=2,
        **overrides,  # type: ignore[arg-type]
    )  # fmt: skip
    net = LocalizerNet(cfg).eval()
    with torch.no_grad():
        for p in net.parameters():  # trained-looking weights: the zero inits hide terms
            p.add_(torch.randn_like(p) * 0.3)
    return net


def _maps(b: int, h: int, w: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    grid = (torch.rand(b, 4 + len(CLASSES), h, w, generator=g) > 0.85).float()
    grid[:, 4 + 3] = 0  # a class no map of the batch holds: the compaction path
    grid[0, 4 + 1] = 0.5 * grid[0, 4 + 1]  # confidences, not only bits
    return grid


CONFIGS = [
    {},
    {"use_graph": False},
    {"early_fusion": False},
    {"use_target": False},
    {"early_fusion": False, "use_graph": False, "use_target": False},
]


@pytest.mark.parametrize("overrides", CONFIGS, ids=lambda o: ",".join(o) or "full")
@pytest.mark.parametrize(("h", "w"), [(16, 16), (13, 10), (4, 4), (1, 7)])
def test_fused_forward_equals_the_module(overrides: dict[str, object], h: int, w: int) -> None:
    net = _net(1, **overrides)
    b = 3
    grid = _maps(b, h, w, seed=h * 100 + w)
    text = torch.randn(b, 5, 384)
    mask = torch.tensor([[1, 1, 1, 1, 1], [1, 1, 0, 0, 0], [1, 0, 0, 0, 0]], dtype=torch.bool)
    with torch.inference_mode():
        for target in (torch.tensor([4, -1, 9]), None):
            want = net(grid, text, mask, target)
            got = fused_forward(net, grid, text, mask, target)
            assert got.shape == want.shape == (b, h, w)
            torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)


def test_an_empty_map_and_a_missing_mask() -> None:
    net = _net(2)
    grid = torch.zeros(2, 4 + len(CLASSES), 8, 8)  # nothing seen: no active channel at all
    text = torch.randn(2, 3, 384)
    with torch.inference_mode():
        torch.testing.assert_close(
            fused_forward(net, grid, text), net(grid, text), rtol=1e-4, atol=1e-4
        )


def test_fused_forward_checks_shapes_as_the_module_does() -> None:
    net = _net(3)
    with pytest.raises(ValueError, match="grid must be"):
        fused_forward(net, torch.zeros(1, 3, 8, 8), torch.zeros(1, 2, 384))
    with pytest.raises(ValueError, match="text must be"):
        fused_forward(net, torch.zeros(2, 10, 8, 8), torch.zeros(1, 2, 384))
    with pytest.raises(ValueError, match="exceeds"):
        fused_forward(net, torch.zeros(1, 10, 4, 600), torch.zeros(1, 2, 384))


@pytest.mark.parametrize("overrides", CONFIGS, ids=lambda o: ",".join(o) or "full")
def test_the_compiled_forward_gives_the_same_bits(overrides: dict[str, object]) -> None:
    net = _net(4, **overrides)
    compiled = compiled_fused_forward(net)
    assert compiled is not None
    text = torch.randn(3, 5, 384)
    mask = torch.tensor([[1, 1, 1, 1, 1], [1, 1, 0, 0, 0], [1, 0, 0, 0, 0]], dtype=torch.bool)
    with torch.inference_mode():
        for h, w in [(16, 16), (13, 10), (1, 7)]:
            for b in (1, 3):
                grid = _maps(b, h, w, seed=h * 10 + w + b)
                for target in (torch.tensor([4, -1, 9][:b]), torch.tensor([-1, -1, -1][:b])):
                    want = fused_forward(net, grid, text[:b], mask[:b], target)
                    got = compiled(grid, text[:b], mask[:b], target)
                    assert torch.equal(got, want), float((got - want).abs().max())
        empty = torch.zeros(2, 4 + len(CLASSES), 8, 8)  # no active channel at all
        target = torch.tensor([5, -1])
        want = fused_forward(net, empty, text[:2], mask[:2], target)
        assert torch.equal(compiled(empty, text[:2], mask[:2], target), want)
        with pytest.raises(ValueError, match="grid must be"):
            compiled(torch.zeros(1, 3, 8, 8), text[:1], mask[:1], target[:1])
