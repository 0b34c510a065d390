"""The service answers /localize with the shipped trained weights (and every baseline)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from thinkbot.client.maps import decode_heatmap, encode_map
from thinkbot.client.schema import LocalizeResponse
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS

pytestmark = pytest.mark.skipif(
    not (SHIPPED_WEIGHTS / "full" / "model.safetensors").is_file(),
    reason="trained localizer weights are not installed",
)


def kitchen_body(model: str | None = None) -> dict[str, Any]:
    from thinkbot.sim.mapping import CATEGORIES

    cats = list(CATEGORIES)
    g = np.zeros((len(cats), 16, 20), dtype=np.float32)
    g[cats.index("obstacle"), 0, :] = 1
    g[cats.index("explored"), :, :12] = 1
    g[cats.index("obstacle"), 1, 2:8] = 1
    g[cats.index("CounterTop"), 1, 2:8] = 1  # a counter along the top wall
    g[cats.index("obstacle"), 8:10, 4:6] = 1
    g[cats.index("Fridge"), 8:10, 4:6] = 1
    g[cats.index("agent"), 12, 6] = 1
    body: dict[str, Any] = {
        "map": encode_map(g, cats).model_dump(mode="json"),
        "text": "Open the fridge",
        "agent": {"x": 6, "y": 12, "heading": "N"},
        "top_k": 3,
    }
    if model is not None:
        body["options"] = {"model": model}
    return body


@pytest.fixture
def client(make_client: Callable[..., Any]) -> Any:
    from thinkbot.client.schema import LocalizerModel
    from thinkbot.models.localizer import LocalizerConfig
    from thinkbot.service.settings import Settings

    return make_client(Settings(localizer=LocalizerConfig(default_model=LocalizerModel.FULL)))


def test_localize_serves_the_trained_model_by_default(client: Any) -> None:
    response = client.post("/localize", json=kitchen_body())
    assert response.status_code == 200, response.text
    answer = LocalizeResponse.model_validate(response.json())
    assert answer.model == "full"
    heat = decode_heatmap(answer.heatmap)
    assert heat.shape == (16, 20)
    assert heat.min() >= 0.0 and heat.max() <= 1.0
    # The fridge is in plain sight: the trained model must point at it, from the text alone.
    assert 8 <= answer.best.y <= 9 and 4 <= answer.best.x <= 5
    assert 1 <= len(answer.top_k) <= 3
    assert 0.0 <= answer.uncertainty <= 1.0


@pytest.mark.parametrize("model", ["no-graph", "random", "frontier", "observed-mask"])
def test_localize_answers_with_each_requested_model(client: Any, model: str) -> None:
    response = client.post("/localize", json=kitchen_body(model))
    assert response.status_code == 200, response.text
    assert response.json()["model"] == model


def test_bench_localizer_command_writes_every_row(tmp_path: Any) -> None:
    import json

    from typer.testing import CliRunner

    from thinkbot.cli.app import app

    out = tmp_path / "bench.json"
    result = CliRunner().invoke(
        app, ["bench", "localizer", "--split", "valid_seen", "--n", "2", "--json", str(out)]
    )
    assert result.exit_code == 0, result.output
    report = json.loads(out.read_text())
    assert set(report["rows"]) == {
        "full",
        "no-graph",
        "random",
        "frontier",
        "colocation",
        "colocation+seen",
    }
    for name, row in report["rows"].items():
        if name.startswith("colocation") and "error" in row:  # no prior CSV on this machine
            assert "PriorsUnavailableError" in row["error"]
            continue
        assert 0.0 <= row["top1"] <= row["top3"] <= 1.0
        assert row["n"] == report["n_examples"] > 0
        assert row["mean_dist_m"] >= 0.0
        # The split by "target already on the map" covers every example exactly once.
        assert row["seen_n"] + row["unseen_n"] == row["n"]
        assert 0.0 <= row["unseen_top1"] <= row["unseen_top3"] <= 1.0
        mixed = row["seen_top1"] * row["seen_n"] + row["unseen_top1"] * row["unseen_n"]
        assert mixed == pytest.approx(row["top1"] * row["n"], abs=1e-3 * row["n"])
