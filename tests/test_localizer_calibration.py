"""Calibration of the network's heat (``calibration.calibrate``): a tempered heatmap mixed
with uniform mass over the unexplored free cells, and the network models answering through
it as their config says."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from thinkbot.client.maps import decode_heatmap, encode_map
from thinkbot.client.schema import LocalizeOptions, LocalizeRequest, ObjectClass
from thinkbot.models.localizer.calibration import calibrate
from thinkbot.models.localizer.network import BASE_CHANNELS, LocalizerNet, LocalizerNetConfig

CATS = [*BASE_CHANNELS, "Fridge", "Apple"]

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def kitchen() -> np.ndarray:
    """Left half explored (a fridge in the top-left corner, bare floor), a wall along the
    bottom row seen; the right half unexplored."""
    g = np.zeros((len(CATS), 6, 8), dtype=np.float32)
    g[CATS.index("explored"), :, :4] = 1
    g[CATS.index("obstacle"), 0, 0] = g[CATS.index("Fridge"), 0, 0] = 1
    g[CATS.index("explored"), 5, :] = g[CATS.index("obstacle"), 5, :] = 1
    return g


def over_confident() -> np.ndarray:
    """A network sure of the fridge in view: 1.0 there, 0.01 everywhere else."""
    heat = np.full((6, 8), 0.01, dtype=np.float32)
    heat[0, 0] = 1.0
    return heat


def test_the_mixture_puts_mass_on_the_unexplored_cells() -> None:
    g, heat = kitchen(), over_confident()
    out = calibrate(heat, g, CATS, mix=0.5, temperature=1.0)
    assert out.max() == pytest.approx(1.0) and out[0, 0] == pytest.approx(1.0)
    # 0.5 of the mass is spread over the 20 unexplored free cells (rows 0-4, columns 4-7):
    # each gets 0.5 / 20 on top of its share of the network's, against the fridge's share.
    z = 1.0 + 0.01 * 47
    fridge = 0.5 * 1.0 / z
    unexplored = 0.5 * 0.01 / z + 0.5 / 20
    assert out[2, 6] == pytest.approx(unexplored / fridge, rel=1e-5)
    assert out[2, 2] == pytest.approx(0.5 * 0.01 / z / fridge, rel=1e-5)  # explored floor
    assert out[5, 6] == pytest.approx(out[2, 2])  # a seen wall gets no uniform share
    # Unexplored mass per cell is now well above the raw map's 0.01 of the peak.
    assert out[2, 6] > 5 * heat[2, 6]


def test_the_temperature_flattens_and_one_and_one_leave_the_heat() -> None:
    g, heat = kitchen(), over_confident()
    flat = calibrate(heat, g, CATS, mix=1.0, temperature=0.5)
    assert flat[0, 0] == pytest.approx(1.0) and flat[2, 6] == pytest.approx(0.1, rel=1e-4)
    assert np.array_equal(np.argsort(flat, axis=None), np.argsort(heat, axis=None))
    assert calibrate(heat, g, CATS, mix=1.0, temperature=1.0) is heat
    with pytest.raises(ValueError, match="mix"):
        calibrate(heat, g, CATS, mix=1.5, temperature=1.0)
    with pytest.raises(ValueError, match="temperature"):
        calibrate(heat, g, CATS, mix=0.5, temperature=0.0)


class FakeEncoder:
    def encode(self, texts: list[str]) -> list[torch.Tensor]:
        return [torch.ones(3, 384) for _ in texts]


def test_the_network_models_answer_through_their_calibration() -> None:
    """The same tiny network with and without calibration numbers in its config: with them
    the answer is the raw one calibrated (full and no-graph alike)."""
    from thinkbot.models.localizer.inference import NetworkLocalizer

    g = kitchen()
    req = LocalizeRequest(
        map=encode_map(g, CATS),
        text="Pick up the apple",
        target=ObjectClass("Apple"),
        options=LocalizeOptions(heatmap_encoding="list"),
    )
    for use_graph in (True, False):
        sizes = dict(channels=CATS, dim=16, stem_dim=8, mid_dim=8, heads=2, use_graph=use_graph)
        torch.manual_seed(0)
        raw_net = LocalizerNet(LocalizerNetConfig(**sizes)).eval()
        cal_cfg = LocalizerNetConfig(
            **sizes,
            calibration_mix=0.4,
            calibration_temperature=0.5,
        )
        cal_net = LocalizerNet(cal_cfg).eval()
        cal_net.load_state_dict(raw_net.state_dict())
        raw = decode_heatmap(NetworkLocalizer(raw_net, FakeEncoder()).localize(req, g).heatmap)
        got = decode_heatmap(NetworkLocalizer(cal_net, FakeEncoder()).localize(req, g).heatmap)
        want = calibrate(raw, g, CATS, mix=0.4, temperature=0.5)
        np.testing.assert_allclose(got, want, atol=2e-3)  # float16 on the wire
        assert not np.allclose(got, raw, atol=1e-2)
