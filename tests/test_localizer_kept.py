"""Where objects are kept (``kept.where_kept``): the network's heat read against the map's
receptacles, and the network models answering through it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from thinkbot.client.maps import decode_heatmap, encode_map
from thinkbot.client.schema import LocalizeOptions, LocalizeRequest, ObjectClass
from thinkbot.models.localizer.kept import KEPT_BOOST, NEVER_KEPT, holders, where_kept
from thinkbot.models.localizer.network import BASE_CHANNELS, LocalizerNet, LocalizerNetConfig

CATS = [*BASE_CHANNELS, "Sofa", "SinkBasin", "Desk", "Fridge", "Pillow"]

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def living_room() -> np.ndarray:
    """Left half explored: a sofa (top-left), a sink basin (bottom-left), bare floor between,
    a fridge in the top corner; the right half unexplored."""
    g = np.zeros((len(CATS), 8, 10), dtype=np.float32)
    g[CATS.index("explored"), :, :5] = 1
    for name, row in (("Sofa", 0), ("SinkBasin", 7)):
        g[CATS.index("obstacle"), row, 1:4] = 1
        g[CATS.index(name), row, 1:4] = 1
    g[CATS.index("obstacle"), 0, 4] = g[CATS.index("Fridge"), 0, 4] = 1
    return g


def test_the_holder_table_is_alfred_trains_placements() -> None:
    # sim/data/alfred_priors.json: pillows start on beds, sofas, now and then arm chairs.
    pillow = holders()["Pillow"]
    assert pillow["Bed"] == 1.0 and pillow["Bed"] > pillow["Sofa"] > pillow["ArmChair"] > 0
    assert "SinkBasin" not in pillow
    # A fork started in a drawer once in ALFRED's train plans, on counters 60 times: a
    # drawer is a poor bet for it, not as good a one as the counter.
    assert holders()["Fork"]["Drawer"] < 0.05 * holders()["Fork"]["CounterTop"]
    assert "Desk" not in holders()  # a fixture nobody picks up: no row


def test_heat_on_bare_floor_goes_and_holders_outweigh_the_unknown() -> None:
    g = living_room()
    heat = np.full((8, 10), 0.5, dtype=np.float32)
    out = where_kept(heat, g, CATS, "Pillow")
    assert out[1:7, :5].max() == 0.0  # explored floor: nothing is kept there
    sofa, sink, unknown = out[0, 2], out[7, 2], out[3, 8]
    share = holders()["Pillow"]["Sofa"]
    assert sofa == pytest.approx(1.0)  # 0.5 x KEPT_BOOST x share, then scaled into [0, 1]
    assert unknown == pytest.approx(1.0 / (KEPT_BOOST * share))
    assert sink == pytest.approx(NEVER_KEPT / (KEPT_BOOST * share))
    # A pillow never starts in a fridge, but what a closed one holds is not on the map: it
    # keeps the network's own weight, as the unexplored cells do.
    assert "Fridge" not in holders()["Pillow"]
    assert out[0, 4] == pytest.approx(unknown)
    # Within a receptacle the network's ranking stands.
    heat[0, 1] = 0.9
    assert where_kept(heat, g, CATS, "Pillow")[0, 1] > where_kept(heat, g, CATS, "Pillow")[0, 2]


def test_a_sighting_weighs_as_a_holder_and_unknown_targets_pass_through() -> None:
    g = living_room()
    g[CATS.index("Pillow"), 7, 2] = 1  # seen in the basin after all: a sighting beats the table
    heat = np.full((8, 10), 0.5, dtype=np.float32)
    out = where_kept(heat, g, CATS, "Pillow")
    assert out[7, 2] == pytest.approx(1.0) and out[7, 2] > out[0, 2]
    np.testing.assert_array_equal(where_kept(heat, g, CATS, "Desk"), heat)
    np.testing.assert_array_equal(where_kept(heat, g, CATS, None), heat)


class FakeEncoder:
    def encode(self, texts: list[str]) -> list[torch.Tensor]:
        return [torch.ones(3, 384) for _ in texts]


@pytest.mark.parametrize("on", [True, False])
def test_the_network_models_answer_where_the_target_is_kept(
    on: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With ``KEPT_HEAT`` on, full and no-graph alike: the same tiny network, untrained, put
    on a map with a sofa and a sink basin seen, looks for the pillow on the sofa. Off (the
    default), it answers as the network says."""
    from thinkbot.models.localizer import kept
    from thinkbot.models.localizer.inference import NetworkLocalizer, forward_heatmaps

    monkeypatch.setattr(kept, "KEPT_HEAT", on)
    torch.manual_seed(0)
    for use_graph in (True, False):
        cfg = LocalizerNetConfig(
            channels=CATS, dim=16, stem_dim=8, mid_dim=8, heads=2, use_graph=use_graph
        )
        loc = NetworkLocalizer(LocalizerNet(cfg).eval(), FakeEncoder())
        g = living_room()
        req = LocalizeRequest(
            map=encode_map(g, CATS),
            text="Pick up the pillow",
            target=ObjectClass("Pillow"),
            options=LocalizeOptions(heatmap_encoding="list"),
        )
        resp = loc.localize(req, g)
        heat = decode_heatmap(resp.heatmap)
        if not on:
            raw = forward_heatmaps(loc.model, loc.encoder, [req.text], [g], [CATS.index("Pillow")])
            np.testing.assert_allclose(heat, raw[0], atol=1e-3)  # float16 on the wire
            assert heat[1:7, :5].max() > 0.0
            continue
        assert resp.best.y == 0 and 1 <= resp.best.x <= 3  # on the sofa
        assert heat[7, 1:4].max() < 0.1 * heat[0, 1:4].min()  # not in the basin
        assert heat[1:7, :5].max() == 0.0
