"""Episode traces: what the recorder keeps, how small it stays, and the one-line failure
reasons that `thinkbot eval` lists (GridHome valid_seen, hard subset, episode 2: the full
row recovers the fridge's Open, the no-completer row cannot find the tomato)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import EvalEpisode, gridhome_episodes
from thinkbot.agent.evaluation import EpisodeRecord, run_episode
from thinkbot.agent.executor import Executor
from thinkbot.agent.records import read_jsonl
from thinkbot.agent.trace import (
    NAV_ACTIONS,
    decode_heat,
    plan_at_each_step,
    read_trace,
    write_trace,
)
from thinkbot.cli.service_runner import in_process
from thinkbot.client import ThinkBotClient

HARD_EPISODE = 2  # valid_seen hard: the tomato is in the closed fridge


@pytest.fixture(scope="module")
def client() -> Iterator[ThinkBotClient]:
    with in_process() as c:
        yield c


@pytest.fixture(scope="module")
def episode() -> EvalEpisode:
    return next(gridhome_episodes("valid_seen", 1, hard=True, start=HARD_EPISODE))


@pytest.fixture(scope="module")
def full(client: ThinkBotClient, episode: EvalEpisode) -> EpisodeRecord:
    return run_episode(Executor(client, get_ablation("full")), episode)


@pytest.fixture(scope="module")
def literal(client: ThinkBotClient, episode: EvalEpisode) -> EpisodeRecord:
    ex = Executor(client, get_ablation("no-completer"))
    return run_episode(ex, episode)


def test_trace_keeps_every_exchange_and_action(full: EpisodeRecord) -> None:
    trace = full.trace
    assert trace is not None and full.success
    kinds = [e["kind"] for e in trace["events"]]
    actions = [e for e in trace["events"] if e["kind"] == "action"]
    assert len(actions) == full.path_len == trace["end"]["path_len"]
    assert [a["t"] for a in actions] == list(range(1, full.path_len + 1))
    assert kinds.count("complete") == full.complete_calls
    assert kinds.count("localize") == full.localize_calls
    assert trace["episode"]["ablation"] == "full" and trace["episode"]["split"] == "valid_seen:hard"
    # The completer's recovered Open of the fridge, with its thought chain.
    recovered = [
        (e, sg)
        for e in trace["events"]
        if e["kind"] == "complete"
        for sg in e["subgoals"]
        if sg["recovered"] and sg["action"] == "OpenObject"
    ]
    assert recovered and recovered[0][1]["object"] == "Fridge"
    assert "fridge" in recovered[0][0]["thought"].lower()
    # The request as sent: the fridge was among the objects the agent had observed.
    assert any(o[0] == "Fridge" for o in recovered[0][0]["observed"])
    # The Open action changed the fridge's state, and only the objects it touched are listed.
    scene = trace["scene"]
    opens = [a for a in actions if a["action"] == "OpenObject" and a["ok"]]
    assert opens, "the fridge was never opened"
    changed = [scene["objects"][c["i"]] for c in opens[0]["changes"]]
    assert [o["cls"] for o in changed] == ["Fridge"]
    assert "o" in opens[0]["changes"][0]["flags"]
    # What was explored grows from the start.
    explored = np.array(trace["explored_at"]).reshape(scene["height"], scene["width"])
    assert (explored == 0).sum() > 0 and explored.max() <= full.path_len
    assert trace["end"]["failure"] is None and full.failure is None


def test_heatmaps_are_kept_quantised_at_localize_calls(client: ThinkBotClient) -> None:
    ep = next(gridhome_episodes("valid_seen", 1, start=1))
    rec = run_episode(Executor(client, get_ablation("full")), ep)
    assert rec.trace is not None
    scene = rec.trace["scene"]
    locs = [e for e in rec.trace["events"] if e["kind"] == "localize"]
    assert len(locs) == rec.localize_calls > 0
    for e in locs:
        heat = decode_heat(e["heat"], scene["height"], scene["width"])
        assert heat.max() == pytest.approx(1.0)  # normalised to its peak, as the GIF draws it
        assert 0.0 <= e["uncertainty"] <= 1.0 and 1 <= len(e["top_k"]) <= 5


def test_traces_stay_small_and_round_trip(
    tmp_path: Path, full: EpisodeRecord, literal: EpisodeRecord
) -> None:
    for rec in (full, literal):
        assert rec.trace is not None
        path = write_trace(rec.trace, tmp_path / rec.trace["episode"]["ablation"])
        # A failure of hundreds of actions and dozens of heatmaps stays under 150 kB (10 hard
        # valid_seen episodes: at most 136 kB): hundreds of traces fit in a folder.
        assert path.stat().st_size < 150_000, path.stat().st_size
        assert read_trace(path) == json.loads(json.dumps(rec.trace))
    bad = tmp_path / "eval.json"
    bad.write_text('{"summary": {}}')
    with pytest.raises(ValueError, match="not a ThinkBot trace"):
        read_trace(bad)


def test_failure_reason_names_the_step_that_gave_up(literal: EpisodeRecord) -> None:
    assert not literal.success and literal.trace is not None
    steps = literal.trace["episode"]["steps"]
    # The stated steps never open the fridge, so the tomato is never found.
    assert literal.failure is not None
    assert literal.failure.startswith("step 2/")
    assert f"/{len(steps)} gave up after" in literal.failure
    assert "Tomato" in literal.failure
    assert literal.trace["end"]["failure"] == literal.failure
    assert "\n" not in literal.failure and len(literal.failure) < 200


def test_failure_reason_when_the_step_budget_runs_out(
    client: ThinkBotClient, episode: EvalEpisode
) -> None:
    rec = run_episode(Executor(client, get_ablation("full"), max_steps=5), episode)
    assert not rec.success
    assert rec.failure is not None
    assert "step budget spent after 5 actions during step" in rec.failure


def test_plan_at_each_step_follows_the_sub_goals(full: EpisodeRecord) -> None:
    assert full.trace is not None
    plan = plan_at_each_step(full.trace)
    assert len(plan) == full.path_len + 1
    actions = [e for e in full.trace["events"] if e["kind"] == "action"]
    first_open = next(a for a in actions if a["action"] == "OpenObject")
    before, pointer_before = plan[first_open["t"] - 1]
    after, pointer_after = plan[first_open["t"]]
    assert before is not None and before["subgoals"][pointer_before]["action"] == "OpenObject"
    assert after is before and pointer_after == pointer_before + 1
    # Walks never move the pointer: only an interaction done moves past its sub-goal.
    for a in actions:
        if a["action"] in NAV_ACTIONS:
            assert (
                plan[a["t"]][1] == plan[a["t"] - 1][1] or plan[a["t"]][0] is not plan[a["t"] - 1][0]
            )


def test_eval_lists_failures_and_records_traces(tmp_path: Path) -> None:
    from thinkbot.cli.app import app

    traces = tmp_path / "traces"
    result = CliRunner().invoke(
        app,
        [
            "eval",
            "--split",
            "valid_seen",
            "--hard",
            "--start",
            str(HARD_EPISODE),
            "--episodes",
            "1",
            "--ablation",
            "no-completer",
            "--json",
            str(tmp_path / "eval.json"),
            "--record",
            str(traces),
        ],
        terminal_width=200,
    )
    assert result.exit_code == 0, result.output
    after_table = result.output.split("PLWGC", 1)[1]
    assert "no-completer: 1 of 1 episodes failed" in after_table
    key = "valid_seen:hard/valid_seen-000002-hard/0"
    assert f"{key} (pick_heat_then_place_in_recep): step " in after_table
    files = list((traces / "no-completer").glob("*.json"))
    assert [f.name for f in files] == ["valid_seen_hard_valid_seen-000002-hard_0.json"]
    row = json.loads((tmp_path / "eval.json").read_text())["episodes"][0]
    assert row["failure"] == read_trace(files[0])["end"]["failure"]
    # The per-episode JSON Lines row carries it too.
    (line,) = read_jsonl(tmp_path / "eval.no-completer.jsonl")
    assert line.failure == row["failure"] and line.key == key
    assert f"thinkbot view {traces}" in result.output
