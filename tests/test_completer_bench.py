"""The completer benchmark on real ALFRED annotations and on GridHome, and its CLI."""

from __future__ import annotations

import asyncio
import itertools
import json
from pathlib import Path

from typer.testing import CliRunner

from tests.conftest import run_on_alfred
from thinkbot.cli.app import app
from thinkbot.client.schema import CompleterBackend, ObjectClass
from thinkbot.lab.completer_benchmark import (
    alfred_episodes,
    gridhome_episodes,
    in_alfred_conventions,
    requests_of,
    run_sync,
)
from thinkbot.models.completer import CompleterConfig, LLMConfig, build_completer

KEYS = {
    "annotations",
    "steps",
    "open_recall",
    "open_precision",
    "open_recall_unsaid",
    "step_exact",
    "plan_exact",
    "p50_ms",
}


def _score(episodes: list, backend: CompleterBackend) -> dict:
    completer = build_completer(CompleterConfig(cache_size=0), LLMConfig())
    return run_sync(completer, episodes, backend=backend)["summary"]


def test_alfred_protocol_hides_what_the_expert_takes_from_closed_containers(
    alfred_dir: Path,
) -> None:
    # The first valid_seen annotations with an Open in their gold.
    episodes = list(itertools.islice(alfred_episodes(alfred_dir, "valid_seen"), 400))
    with_open = [
        (ep, i)
        for ep in episodes
        for i, gold in enumerate(ep.gold)
        if gold and gold[0][0] == "OpenObject" and gold[1][0] == "PickupObject"
    ]
    assert with_open, "valid_seen has pickups from closed containers"
    beside = 0
    for ep, i in with_open:
        taken, container = ep.gold[i][1][1], ep.gold[i][0][1]
        cells = {(o.x, o.y) for o in ep.observed if o.object.value == container}
        assert cells, f"{ep.id}: the {container} is a receptacle, so it is observed"
        # The taken instance is hidden; another one of its class may be in view elsewhere.
        beside += any(
            o.object.value == taken and abs(o.x - x) + abs(o.y - y) <= 1
            for o in ep.observed
            for x, y in cells
        )
    assert beside <= 0.2 * len(with_open), f"{beside}/{len(with_open)} taken objects in view"
    # Gold of a navigation step is exactly one GotoLocation.
    for ep in episodes[:50]:
        for gold in ep.gold:
            if gold[0][0] == "GotoLocation":
                assert len(gold) == 1


def test_knowledge_beats_literal_on_alfred_opens_and_steps(alfred_dir: Path) -> None:
    episodes = list(itertools.islice(alfred_episodes(alfred_dir, "valid_seen"), 0, 800, 8))
    knowledge = _score(episodes, CompleterBackend.KNOWLEDGE)
    literal = _score(episodes, CompleterBackend.LITERAL)
    assert set(knowledge) >= KEYS
    assert knowledge["annotations"] == len(episodes) > 50
    # Targets of issue 4 hold on this sample with some slack for its size.
    assert knowledge["open_recall"] >= 0.9 and knowledge["open_precision"] >= 0.85
    assert knowledge["step_exact"] >= 0.75
    # The literal ablation never opens what the person did not name.
    assert literal["open_recall_unsaid"] == 0.0
    assert knowledge["step_exact"] > literal["step_exact"] + 0.3


def test_gridhome_protocol_runs_and_recovers_opens() -> None:
    episodes = list(gridhome_episodes("valid_seen", 6))
    assert episodes and all(len(ep.steps) == len(ep.gold) for ep in episodes)
    knowledge = _score(episodes, CompleterBackend.KNOWLEDGE)
    literal = _score(episodes, CompleterBackend.LITERAL)
    assert knowledge["step_exact"] > literal["step_exact"]
    if knowledge["open_recall"] is not None:  # some task opens a container
        assert knowledge["open_recall"] > literal["open_recall"]


def test_gridhome_gold_takes_alfreds_naming_of_gotos_and_lids() -> None:
    goto = "GotoLocation"
    gold = [
        [(goto, "CounterTop", None)],
        [("SliceObject", "Tomato", None)],
        [(goto, "Sofa", None)],
        [("OpenObject", "Box", None), ("PutObject", "Watch", "Box"), ("CloseObject", "Box", None)],
        [(goto, "CounterTop", None)],
        [("PickupObject", "Mug", None)],
        [(goto, "Fridge", None)],
        [("OpenObject", "Fridge", None), ("PutObject", "Mug", "Fridge")],
    ]
    assert in_alfred_conventions(gold) == [
        [(goto, "Tomato", None)],  # the thing sliced, not where it lies
        [("SliceObject", "Tomato", None)],
        [(goto, "Box", None)],  # the movable receptacle put into
        [("PutObject", "Watch", "Box")],  # ALFRED's expert never lifts a box's lid
        [(goto, "CounterTop", None)],  # before a pickup: where it lies, as in ALFRED
        [("PickupObject", "Mug", None)],
        [(goto, "Fridge", None)],  # a fixture put into keeps its name, and its Open
        [("OpenObject", "Fridge", None), ("PutObject", "Mug", "Fridge")],
    ]


def test_the_requests_name_the_furniture_the_room_lacks_as_not_found(alfred_dir: Path) -> None:
    """The bench observes rooms whole, so its requests say which furniture is not there:
    the night stand of an annotation in a room without one is the dresser (ALFRED
    valid_seen, the two alarm clocks "to the night stand"), as the agent reads it after a
    search for a side table gave up."""
    completer = build_completer(CompleterConfig(cache_size=0), LLMConfig())
    ep = next(
        e
        for e in alfred_episodes(alfred_dir, "valid_seen")
        if e.id.startswith("pick_two_obj_and_place-AlarmClock-None-Dresser-305/")
        and "night stand" in e.steps[2]
    )
    requests = list(requests_of(ep, None, True))
    here = {o.object for o in ep.observed}
    absent = requests[2].not_found
    assert ObjectClass.SideTable in absent and ObjectClass.Dresser in here
    assert absent and not here & set(absent)
    answer = asyncio.run(completer.complete(requests[2]))
    assert [(s.action.value, s.object.value) for s in answer.subgoals] == [
        ("GotoLocation", "Dresser")
    ]
    # Without that evidence the walk looks for the side table the step names.
    nothing = requests[2].model_copy(update={"not_found": []})
    answer = asyncio.run(completer.complete(nothing))
    assert [(s.action.value, s.object.value) for s in answer.subgoals] == [
        ("GotoLocation", "SideTable")
    ]


def test_cli_writes_the_summary(tmp_path: Path, alfred_dir: Path) -> None:
    out = tmp_path / "bench.json"
    run_on_alfred(
        ["bench", "completer"], alfred_dir, out, "--backend", "knowledge", "--limit", "12"
    )
    data = json.loads(out.read_text())
    assert set(data["summary"]) >= KEYS
    assert data["summary"]["annotations"] == 12
    assert 0.0 <= data["summary"]["step_exact"] <= 1.0
    assert data["config"]["backend"] == "knowledge"


def test_cli_rejects_openai_without_a_url(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["bench", "completer", "--backend", "openai", "--json", str(tmp_path / "x.json")]
    )
    assert result.exit_code != 0
    assert "--llm-url" in result.output
