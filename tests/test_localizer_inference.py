"""Localizer inference: peaks, uncertainty, channel mapping, baselines, batching, dispatch."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import torch

from thinkbot.client.maps import decode_heatmap, encode_map
from thinkbot.client.schema import (
    AgentPose,
    HeatmapEncoding,
    LocalizeOptions,
    LocalizeRequest,
    LocalizerModel,
)
from thinkbot.models.localizer.base import LocalizerConfig
from thinkbot.models.localizer.baselines import (
    COLOCATION_SEEN,
    BaselineLocalizer,
    ColocationPrior,
    frontier_heatmap,
    random_heatmap,
)
from thinkbot.models.localizer.common import (
    ModelUnavailableError,
    PriorsUnavailableError,
    TargetUnknownError,
    map_channels,
    target_from_text,
    top_peaks,
    uncertainty,
)
from thinkbot.models.localizer.factory import ThinkBotLocalizer, build_localizer
from thinkbot.models.localizer.network import BASE_CHANNELS, LocalizerNet, LocalizerNetConfig

CATS = [*BASE_CHANNELS, "Fridge", "CounterTop", "Mug"]


# The tiny models here run on one torch thread (conftest's one_torch_thread says why).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def kitchen_map(h: int = 10, w: int = 12) -> np.ndarray:
    """Left half explored; a counter at the top-left, a fridge seen at the right edge."""
    g = np.zeros((len(CATS), h, w), dtype=np.float32)
    g[CATS.index("explored"), :, : w // 2] = 1
    g[CATS.index("obstacle"), 0, :] = 1
    g[CATS.index("CounterTop"), 0, 1:4] = 1
    g[CATS.index("agent"), h - 2, 2] = 1
    return g


def request(grid: np.ndarray, text: str = "Pick up the mug", **kw: object) -> LocalizeRequest:
    return LocalizeRequest(map=encode_map(grid, CATS), text=text, **kw)


def test_top_peaks_are_distinct_non_adjacent_local_maxima() -> None:
    heat = np.zeros((8, 8), dtype=np.float32)
    heat[2, 2], heat[2, 3], heat[3, 2] = 0.9, 0.85, 0.8  # one blob
    heat[6, 6] = 0.5
    heat[0, 7] = 0.4
    peaks = top_peaks(heat, 3)
    assert [(x, y) for x, y, _ in peaks] == [(2, 2), (6, 6), (7, 0)]
    for i, (x1, y1, _) in enumerate(peaks):
        for x2, y2, _ in peaks[i + 1 :]:
            assert max(abs(x1 - x2), abs(y1 - y2)) > 1
    plateau = np.ones((3, 3), dtype=np.float32)
    assert top_peaks(plateau, 5) == [(0, 0, 1.0)]
    ridge = np.zeros((5, 5), dtype=np.float32)
    ridge[2, :] = 0.7
    assert len(top_peaks(ridge, 5)) == 1


def test_uncertainty_is_normalised_entropy() -> None:
    peaked = np.zeros((4, 4))
    peaked[1, 1] = 1
    assert uncertainty(peaked) == 0.0
    assert uncertainty(np.ones((4, 4))) == pytest.approx(1.0)
    assert uncertainty(np.zeros((4, 4))) == 1.0
    two = np.zeros((4, 4))
    two[0, 0] = two[3, 3] = 0.5
    assert uncertainty(two) == pytest.approx(np.log(2) / np.log(16))


def test_map_channels_by_name_ignores_unknown_and_zero_fills_missing() -> None:
    grid = np.stack([np.full((2, 3), i, dtype=np.float32) for i in range(3)])
    out = map_channels(grid, ["Mug", "explored", "Apple"], ["obstacle", "explored", "Mug"])
    assert out.shape == (3, 2, 3)
    assert (out[0] == 0).all() and (out[1] == 1).all() and (out[2] == 0).all()
    with pytest.raises(ValueError, match="categories"):
        map_channels(grid, ["Mug"], ["Mug"])


@pytest.mark.parametrize(
    ("text", "cls"),
    [
        ("Open the fridge", "Fridge"),
        ("Pick up the butter knife", "ButterKnife"),
        ("Go to the counter", "CounterTop"),
        ("Put the mug in the fridge", "Fridge"),
        ("Take the keys", "KeyChain"),
        ("Dance a little", None),
    ],
)
def test_target_from_text(text: str, cls: str | None) -> None:
    assert target_from_text(text) == cls


def test_random_baseline_is_reproducible_and_picks_unexplored_free_cells() -> None:
    grid = kitchen_map()
    req = request(grid)
    a, b = random_heatmap(req, grid), random_heatmap(req, grid)
    assert np.array_equal(a, b)
    on = a > 0
    assert on.any()
    assert not (on & (grid[CATS.index("explored")] > 0)).any()
    assert not (on & (grid[CATS.index("obstacle")] > 0)).any()
    other = random_heatmap(request(grid, "Open the fridge"), grid)
    assert not np.array_equal(a, other)


def test_frontier_baseline_prefers_the_nearest_frontier() -> None:
    grid = kitchen_map()
    req = request(grid, agent=AgentPose(x=2, y=8))
    heat = frontier_heatmap(req, grid)
    y, x = np.unravel_index(np.argmax(heat), heat.shape)
    assert x == 5  # the explored column next to the unexplored half
    assert abs(int(y) - 8) <= 1
    far = frontier_heatmap(request(grid, agent=AgentPose(x=2, y=1)), grid)
    assert np.unravel_index(np.argmax(far), far.shape)[0] < 4


def test_colocation_scores_observed_receptacles_by_prior(tmp_path: Path) -> None:
    csv = tmp_path / "prior.csv"
    csv.write_text(
        ",object,receps,scores\n0,Mug,CounterTop,-1.0\n1,Mug,Fridge,-3.0\n"
        "2,Fridge,Fridge,-4.0\n3,Fridge,CounterTop,-2.0\n"
    )
    grid = kitchen_map()
    grid[CATS.index("Fridge"), 5, 5] = 1
    prior = ColocationPrior(csv)
    heat = prior.heatmap("Mug", grid, CATS)
    assert heat[0, 2] == pytest.approx(1.0)  # the best observed receptacle
    assert heat[5, 5] == pytest.approx(np.exp(-2.0))
    assert heat[5, 0] == 0.0  # no receptacle there
    # Strict prior: a sighting of the target itself counts for nothing.
    grid[CATS.index("Mug"), 7, 7] = 1
    assert np.array_equal(prior.heatmap("Mug", grid, CATS), heat)
    loc = BaselineLocalizer("colocation", prior)
    resp = loc.localize(request(grid, "Pick up the mug"), grid)
    assert resp.best.y == 0 and 1 <= resp.best.x <= 3  # the counter, not the mug seen at (7, 7)
    assert resp.model == "colocation"
    # A receptacle target: its own cells get the CSV's self-score like any receptacle.
    fridge = prior.heatmap("Fridge", grid, CATS)
    assert fridge[0, 2] == pytest.approx(1.0) and fridge[5, 5] == pytest.approx(np.exp(-2.0))
    with pytest.raises(TargetUnknownError):
        loc.localize(request(grid, "Dance a little"), grid)


def test_colocation_seen_variant_points_at_the_target_first(tmp_path: Path) -> None:
    csv = tmp_path / "prior.csv"
    csv.write_text(",object,receps,scores\n0,Mug,CounterTop,-1.0\n1,Mug,Fridge,-3.0\n")
    grid = kitchen_map()
    grid[CATS.index("Fridge"), 5, 5] = 1
    prior = ColocationPrior(csv)
    loc = BaselineLocalizer(COLOCATION_SEEN, prior)
    unseen = loc.heatmap(request(grid, "Pick up the mug"), grid)
    assert unseen[0, 2] == pytest.approx(0.9)  # the prior, scaled below a sighting
    assert unseen[5, 5] == pytest.approx(0.9 * np.exp(-2.0))
    grid[CATS.index("Mug"), 7, 7] = 1
    resp = loc.localize(request(grid, "Pick up the mug"), grid)
    assert (resp.best.x, resp.best.y) == (7, 7)
    assert resp.model == COLOCATION_SEEN
    with pytest.raises(PriorsUnavailableError, match="colocation\\+seen"):
        BaselineLocalizer(COLOCATION_SEEN).heatmap(request(grid, "Pick up the mug"), grid)
    with pytest.raises(ValueError):  # no LocalizerModel value: the service never offers it
        LocalizerModel(COLOCATION_SEEN)


def test_missing_prior_csv_is_a_typed_error(tmp_path: Path) -> None:
    with pytest.raises(PriorsUnavailableError, match="priors_path"):
        ColocationPrior(tmp_path / "absent.csv")
    loc = ThinkBotLocalizer(
        LocalizerConfig(
            default_model=LocalizerModel.OBSERVED_MASK,
            weights_dir=str(tmp_path),
            priors_path=str(tmp_path / "absent.csv"),
        )
    )
    grid = kitchen_map()
    with pytest.raises(PriorsUnavailableError):
        loc.localize(request(grid, options=LocalizeOptions(model=LocalizerModel.COLOCATION)), grid)
    with pytest.raises(ModelUnavailableError):
        loc.localize(request(grid, options=LocalizeOptions(model=LocalizerModel.FULL)), grid)
    resp = loc.localize(request(grid, options=LocalizeOptions(model=LocalizerModel.FRONTIER)), grid)
    assert resp.model == "frontier"
    with pytest.raises(ModelUnavailableError, match="full"):
        build_localizer(
            LocalizerConfig(default_model=LocalizerModel.FULL, weights_dir=str(tmp_path))
        )


class FakeEncoder:
    """Deterministic token features per text: the real MiniLM is tested elsewhere."""

    def encode(self, texts: list[str]) -> list[torch.Tensor]:
        out = []
        for t in texts:
            g = torch.Generator().manual_seed(sum(map(ord, t)))
            out.append(torch.randn(2 + len(t) % 3, 384, generator=g))
        return out


@pytest.mark.parametrize("invariant", [False, True])
def test_batcher_merges_concurrent_requests_and_matches_single_calls(invariant: bool) -> None:
    """Stacked (``batch_invariant=False``): fewer passes, equal up to float noise. Batch
    invariant (the default): one pass per map, bit-identical to a call made alone."""
    from thinkbot.models.localizer.inference import NetworkLocalizer, forward_heatmaps

    torch.manual_seed(0)
    cfg = LocalizerNetConfig(channels=CATS, dim=16, stem_dim=8, mid_dim=8, heads=2, name="full")
    net = LocalizerNet(cfg).eval()
    encoder = FakeEncoder()
    loc = NetworkLocalizer(net, encoder, max_batch=8, batch_wait_ms=200, batch_invariant=invariant)
    try:
        grids = [kitchen_map() for _ in range(6)]
        for i, g in enumerate(grids):
            g[CATS.index("Mug"), i, i] = 1
        grids.append(kitchen_map(7, 9))  # another shape: its own forward pass
        texts = [f"Pick up the mug {i}" for i in range(len(grids))]
        results: dict[int, np.ndarray] = {}
        barrier = threading.Barrier(len(grids))

        def call(i: int) -> None:
            req = request(grids[i], texts[i], options=LocalizeOptions(heatmap_encoding="list"))
            barrier.wait()
            resp = loc.localize(req, grids[i])
            assert resp.model == "full"
            assert resp.heatmap.encoding is HeatmapEncoding.LIST
            assert 0.0 <= resp.uncertainty <= 1.0
            results[i] = decode_heatmap(resp.heatmap)

        threads = [threading.Thread(target=call, args=(i,)) for i in range(len(grids))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(results) == len(grids)
        if invariant:
            assert loc.batches_run == len(grids)
        else:
            assert loc.batches_run <= 3  # 7 requests, 2 shapes: merged, not one pass each
        for i, g in enumerate(grids):
            single = forward_heatmaps(net, encoder, [texts[i]], [g])[0]
            if invariant:
                # What travels is the float16 heatmap; compare what the client decodes.
                alone = decode_heatmap(
                    loc.localize(
                        request(g, texts[i], options=LocalizeOptions(heatmap_encoding="list")), g
                    ).heatmap
                )
                np.testing.assert_array_equal(results[i], alone)
            np.testing.assert_allclose(results[i], single, atol=1e-5)
    finally:
        loc.close()
