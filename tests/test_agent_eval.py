"""Every ablation row runs end to end, `thinkbot eval` writes the documented JSON, and
`thinkbot demo` serves over HTTP and writes its GIF."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from thinkbot.agent.ablations import ABLATIONS, LocationSource, get_ablation
from thinkbot.agent.episodes import EvalEpisode, alfred_episodes
from thinkbot.agent.evaluation import evaluate, validate_document
from thinkbot.agent.service_runner import in_process
from thinkbot.client import ThinkBotClient, ThinkBotError
from thinkbot.client.schema import LocalizeRequest


@pytest.fixture(scope="module")
def client() -> Iterator[ThinkBotClient]:
    with in_process() as c:
        yield c


@pytest.fixture(scope="module")
def alfred_pair(alfred_dir: Path) -> list[EvalEpisode]:
    return list(alfred_episodes(alfred_dir, "valid_seen", 2))


def _model_available(client: ThinkBotClient, name: str) -> bool:
    """Whether the service can answer with this row's localizer (trained weights land
    separately from the code)."""
    row = get_ablation(name)
    if row.location is not LocationSource.LOCALIZER:
        return True
    from thinkbot.agent.mapper import Mapper

    probe = Mapper(4, 4).semantic_map()
    try:
        client.localize(
            LocalizeRequest.model_validate(
                {
                    "map": probe.model_dump(),
                    "text": "find the mug",
                    "target": "Mug",
                    "options": {"model": row.model},
                }
            )
        )
    except ThinkBotError:
        return False
    return True


@pytest.mark.parametrize("name", list(ABLATIONS))
def test_each_ablation_runs(
    client: ThinkBotClient, alfred_pair: list[EvalEpisode], name: str
) -> None:
    if not _model_available(client, name):
        pytest.skip(f"the service has no weights for the {name} row's localizer yet")
    row = get_ablation(name)
    records = evaluate(client, row, alfred_pair)
    assert [r.id for r in records] == [e.id for e in alfred_pair]
    for rec in records:
        assert rec.path_len > 0 and rec.complete_calls > 0
        assert 0.0 <= rec.gc <= 1.0
        assert rec.expert_len > 0
        if row.location is not LocationSource.LOCALIZER:
            assert rec.localize_calls == 0  # frontier and oracle rows never ask /localize


def test_eval_command_writes_the_documented_json(tmp_path: Path, alfred_dir: Path) -> None:
    from thinkbot.agent.cli import app

    out = tmp_path / "eval.json"
    result = CliRunner().invoke(
        app,
        [
            "eval",
            "--alfred",
            str(alfred_dir),
            "--split",
            "valid_seen",
            "--episodes",
            "3",
            "--ablation",
            "gt-location",
            "--json",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    validate_document(doc)
    rows = doc["episodes"]
    assert doc["summary"]["ablation"] == "gt-location"
    assert doc["summary"]["split"] == "alfred:valid_seen"
    assert doc["summary"]["SR"] == pytest.approx(
        100.0 * sum(r["success"] for r in rows) / len(rows), abs=0.01
    )
    assert "SR" in result.output and "PLWGC" in result.output


def test_validate_document_rejects_a_broken_row() -> None:
    good = {
        "summary": {
            "SR": 50.0,
            "GC": 60.0,
            "PLWSR": 40.0,
            "PLWGC": 45.0,
            "episodes": 1,
            "ablation": "full",
            "split": "valid_seen",
        },
        "episodes": [
            {
                "id": "a",
                "task_type": "pick_and_place_simple",
                "success": True,
                "gc": 1.0,
                "path_len": 10,
                "expert_len": 8,
                "complete_calls": 3,
                "localize_calls": 1,
                "failed_actions": 0,
            }
        ],
    }
    validate_document(good)
    bad = json.loads(json.dumps(good))
    bad["episodes"][0]["gc"] = 2.0
    with pytest.raises(ValueError, match="gc"):
        validate_document(bad)
    bad = json.loads(json.dumps(good))
    del bad["summary"]["PLWSR"]
    with pytest.raises(ValueError, match="summary keys"):
        validate_document(bad)


def test_unknown_ablation_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="no-graph"):
        get_ablation("no-such-row")


def test_demo_serves_over_http_and_writes_a_gif(tmp_path: Path) -> None:
    pytest.importorskip("thinkbot.sim.splits", reason="GridHome splits not installed yet")
    pytest.importorskip("thinkbot.sim.render", reason="GridHome renderer not installed yet")
    from PIL import Image

    from thinkbot.agent.cli import app

    result = CliRunner().invoke(app, ["demo", "--episodes", "2", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "http://127.0.0.1:" in result.output
    gifs = list(tmp_path.glob("*.gif"))
    assert len(gifs) == 1
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames > 5
    validate_document(json.loads((tmp_path / "demo.json").read_text()))


def test_bar_chart_is_a_png(tmp_path: Path) -> None:
    from PIL import Image

    from thinkbot.agent.evaluation import bar_chart

    rows = [
        {"ablation": name, "SR": 10.0 * i, "GC": 12.0 * i, "PLWSR": 8.0 * i, "PLWGC": 9.0 * i}
        for i, name in enumerate(ABLATIONS, start=1)
    ]
    out = tmp_path / "table2.png"
    bar_chart(rows, out, "test")
    with Image.open(out) as png:
        assert png.format == "PNG" and png.size[0] > 400
