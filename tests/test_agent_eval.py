"""Every ablation row runs end to end, `thinkbot eval` writes the documented JSON, and
`thinkbot demo` serves over HTTP and writes its GIF."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.conftest import run_on_alfred
from thinkbot.agent.ablations import ABLATIONS, LocationSource, get_ablation
from thinkbot.agent.episodes import EvalEpisode
from thinkbot.agent.evaluation import document, evaluate, summary, validate_document
from thinkbot.agent.records import EpisodeRow, read_jsonl
from thinkbot.cli.alfred_episodes import alfred_episodes
from thinkbot.cli.service_runner import in_process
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
    from thinkbot.cli.app import app

    out = tmp_path / "eval.json"
    result = run_on_alfred(
        ["eval"], alfred_dir, out, "--episodes", "3", "--ablation", "gt-location"
    )
    doc = json.loads(out.read_text())
    validate_document(doc)
    rows = doc["episodes"]
    summ = doc["summary"]
    assert summ["ablation"] == "gt-location"
    assert summ["split"] == "alfred:valid_seen"
    assert summ["SR"] == pytest.approx(
        100.0 * sum(r["success"] for r in rows) / len(rows), abs=0.01
    )
    assert {"skipped", "SR_built", "hard_SR", "hard_episodes"} <= set(summ)
    assert doc["command"].startswith("thinkbot eval --alfred")
    # The same rows as JSON Lines beside the document, one per episode.
    lines = read_jsonl(tmp_path / "eval.gt-location.jsonl")
    assert [r.as_json() for r in lines] == rows
    # The table can be recomputed from the rows alone.
    again = CliRunner().invoke(
        app, ["summarize", str(tmp_path / "eval.gt-location.jsonl")], env={"COLUMNS": "200"}
    )
    assert again.exit_code == 0, again.output
    assert f"{summ['SR']:.2f}" in again.output and "gt-location" in again.output
    assert "SR" in result.output and "PLWGC" in result.output


def _row(**change: object) -> EpisodeRow:
    base: dict[str, object] = dict(
        key="alfred:valid_seen/t/0",
        split="alfred:valid_seen",
        trajectory="t",
        annotation=0,
        ablation="full",
        task_type="pick_and_place_simple",
        hard=False,
        built=True,
        skip_reason="",
        success=True,
        gc_satisfied=1,
        gc_total=1,
        gc=1.0,
        path_len=10,
        expert_len=8,
        complete_calls=3,
        localize_calls=1,
        failed_actions=0,
    )
    base.update(change)
    return EpisodeRow(**base)  # type: ignore[arg-type]


def test_validate_document_rejects_a_broken_row() -> None:
    rows = [
        _row(),
        _row(key="alfred:valid_seen/t/1", annotation=1, success=False, gc_satisfied=0, gc=0.0),
    ]
    good = document(rows, "full", "alfred:valid_seen", "thinkbot eval")
    validate_document(good)
    bad = json.loads(json.dumps(good))
    bad["episodes"][0]["gc_satisfied"] = 2
    with pytest.raises(ValueError, match="goal conditions"):
        validate_document(bad)
    bad = json.loads(json.dumps(good))
    del bad["summary"]["PLWSR"]
    with pytest.raises(ValueError, match="summary keys"):
        validate_document(bad)
    bad = json.loads(json.dumps(good))
    bad["summary"]["SR"] = 100.0  # does not follow from the rows
    with pytest.raises(ValueError, match="does not follow"):
        validate_document(bad)


def test_a_skipped_trajectory_is_a_failure_in_every_metric() -> None:
    """ALFRED's leaderboard: a trajectory the importer could not build counts as failed;
    SR_built is the SR of the built ones only."""
    built = _row()
    hard = _row(key="alfred:valid_seen/u/0", trajectory="u", hard=True)
    skipped = _row(
        key="alfred:valid_seen/v/0",
        trajectory="v",
        built=False,
        skip_reason="import: no such task",
        success=False,
        gc_satisfied=0,
        gc_total=2,
        gc=0.0,
        path_len=0,
        expert_len=30,
        complete_calls=0,
        localize_calls=0,
    )
    s = summary([built, hard, skipped], "full", "alfred:valid_seen")
    assert s["SR"] == pytest.approx(100 * 2 / 3, abs=0.01)
    assert s["SR_built"] == 100.0 and s["skipped"] == 1
    assert s["GC"] == pytest.approx(100 * 2 / 4)  # the skipped one's 2 conditions are unmet
    # Its expert length stays in the denominator: (8*0.8 + 8*0.8) / (8 + 8 + 30).
    assert s["PLWSR"] == pytest.approx(100 * 12.8 / 46, abs=0.01)
    assert (s["hard_episodes"], s["hard_SR"]) == (1, 100.0)
    listed = document([built, skipped], "full", "alfred:valid_seen")["skipped"]
    assert listed == [{"trajectory": "v", "annotations": 1, "reason": "import: no such task"}]


def test_alfred_valid_seen_is_every_annotation_of_every_trajectory(alfred_dir: Path) -> None:
    """820 (trajectory, annotation) episodes over 251 trajectories; the few the importer
    cannot build are there as failures with their reason, and the expert lengths are in grid
    actions (shorter than ALFRED's own count, which has 0.25 m steps and camera tilts)."""
    from thinkbot.alfred.reader import open_alfred

    source = open_alfred(alfred_dir)
    eps = list(alfred_episodes(alfred_dir, "valid_seen"))
    ids = source.trajectory_ids("valid_seen")
    want = {(t, i) for t in ids for i in range(len(source.trajectory("valid_seen", t).annotations))}
    assert len(eps) == len(want) == 820
    assert {(e.trajectory, e.annotation) for e in eps} == want
    assert len({e.key for e in eps}) == len(eps)
    skipped = [e for e in eps if not e.built]
    assert all(e.skip_reason and e.state is None for e in skipped)
    assert len(skipped) < 20
    built = [e for e in eps if e.built]
    assert sum(e.hard for e in built) > 20  # 39 in the lite data
    lengths = {e.trajectory: e.expert_len for e in built}
    alfred_len = {
        t: sum(
            a.api_action not in ("LookUp", "LookDown")
            for a in source.trajectory("valid_seen", t).low_actions
        )
        for t in list(lengths)[:40]
    }
    assert all(0 < lengths[t] < alfred_len[t] for t in alfred_len)
    # Any prefix mixes the task types (ALFRED's ids sort by type).
    assert len({e.task_type for e in eps[:120]}) == 7
    assert list(alfred_episodes(alfred_dir, "valid_seen", 5, start=3)) == eps[3:8]


def test_the_oracle_cannot_beat_the_experts_length(client: ThinkBotClient) -> None:
    """On a scripted kitchen, the ground-truth-location row walks at least the expert's
    path in the same actions, so its path weight is at most 1."""
    from thinkbot.sim.expert import expert_plan
    from thinkbot.sim.metrics import EpisodeResult, summarize
    from thinkbot.sim.scenes import Placement, build_state, from_ascii
    from thinkbot.sim.tasks import TaskSpec, goal_conditions
    from thinkbot.sim.world import Pose

    rows = [
        "##########",
        "#CCC..SS.#",
        "#........#",
        "#........#",
        "#.....TT.#",
        "#.....TT.#",
        "##########",
    ]
    state = build_state(from_ascii(rows), Pose(1, 4, "E"), [Placement("Apple", "CounterTop|1")])
    task = TaskSpec("pick_and_place_simple", "Apple", "DiningTable")
    expert = len(expert_plan(state, task).low_actions)
    episode = EvalEpisode(
        split="scripted",
        trajectory="apple-to-table",
        annotation=0,
        task_type=task.task_type,
        goal="Put an apple on the table.",
        steps=(
            "Walk to the counter.",
            "Pick up the apple.",
            "Go to the table.",
            "Put the apple on the table.",
        ),
        expert_len=expert,
        hard=False,
        gc_total=goal_conditions(state, task)[1],
        state=state,
        task=task,
    )
    (rec,) = evaluate(client, get_ablation("gt-location"), [episode])
    assert rec.success, rec.run.log if rec.run else ""
    assert rec.path_len >= rec.expert_len > 0
    m = summarize([EpisodeResult(True, 1, 1, rec.path_len, rec.expert_len)])
    assert m["PLWSR"] <= m["SR"]


def test_no_completer_is_the_template_row_and_literal_is_kept_apart() -> None:
    """Table 2's "w/o Instruction Completer" is FILM's template planner; the one-action
    literal backend is a separate, clearly named row outside ``--ablation all``."""
    from thinkbot.agent.ablations import table_rows
    from thinkbot.client.schema import CompleterBackend

    assert get_ablation("no-completer").backend is CompleterBackend.TEMPLATE
    assert get_ablation("no-completer-literal").backend is CompleterBackend.LITERAL
    assert table_rows() == [
        "full",
        "no-completer",
        "no-localizer",
        "no-graph",
        "random-location",
        "gt-location",
    ]


def test_unknown_ablation_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="no-graph"):
        get_ablation("no-such-row")


def test_demo_serves_over_http_and_writes_a_gif(tmp_path: Path) -> None:
    pytest.importorskip("thinkbot.sim.splits", reason="GridHome splits not installed yet")
    pytest.importorskip("thinkbot.sim.render", reason="GridHome renderer not installed yet")
    from PIL import Image

    from thinkbot.cli.app import app

    result = CliRunner().invoke(app, ["demo", "--episodes", "2", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "http://127.0.0.1:" in result.output
    gifs = list(tmp_path.glob("*.gif"))
    assert len(gifs) == 1
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames > 5
    validate_document(json.loads((tmp_path / "demo.json").read_text()))
    # It ends with the command that opens its episodes in the viewer.
    traces = tmp_path / "traces"
    assert len(list(traces.rglob("*.json"))) == 2
    assert result.output.rstrip().splitlines()[-1].strip() == f"thinkbot view {traces}"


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
