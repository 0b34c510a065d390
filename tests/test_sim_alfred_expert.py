"""GridHome's own expert on real ALFRED scenes (imported by thinkbot/alfred/importer.py).

The cases are valid_seen trajectories GridHome's expert or table used to fail: targets already
lying on the goal receptacle, a faucet out of view from the nearest pose at the sink, puts the
hand-written receptacle table refused, and classes GridHome lacked. Skipped without the data."""

from __future__ import annotations

from pathlib import Path

import pytest

from thinkbot.alfred.importer import import_trajectory, replay_expert
from thinkbot.alfred.reader import AlfredSource, open_alfred
from thinkbot.sim.dynamics import step
from thinkbot.sim.expert import expert_plan
from thinkbot.sim.tasks import goal_conditions, goal_satisfied

CASES = {
    "on_goal_cool": "pick_cool_then_place_in_recep-Bread-None-CounterTop-7/"
    "trial_T20190909_045605_307949",
    "on_goal_sliced_heat": "pick_heat_then_place_in_recep-AppleSliced-None-DiningTable-17/"
    "trial_T20190918_205656_000147",
    "on_goal_clean": "pick_clean_then_place_in_recep-Ladle-None-CounterTop-14/"
    "trial_T20190909_113844_191747",
    "faucet_kitchen": "pick_clean_then_place_in_recep-Fork-None-CounterTop-23/"
    "trial_T20190908_233922_171295",
    "faucet_bathroom": "pick_clean_then_place_in_recep-SoapBar-None-Cabinet-402/"
    "trial_T20190908_055221_984342",
    "towel_in_tub": "pick_and_place_simple-HandTowel-None-BathtubBasin-408/"
    "trial_T20190908_053502_505422",
    "watch_in_bowl": "pick_and_place_with_movable_recep-Watch-Bowl-Shelf-326/"
    "trial_T20190909_031836_927615",
    "sponge_in_pot": "pick_and_place_with_movable_recep-DishSponge-Pot-SinkBasin-1/"
    "trial_T20190908_103955_680867",
    "tennis_racket": "look_at_obj_in_light-TennisRacket-None-DeskLamp-324/"
    "trial_T20190907_065522_867032",
}


@pytest.fixture(scope="module")
def source(alfred_dir: Path) -> AlfredSource:
    return open_alfred(alfred_dir)


@pytest.mark.parametrize("key", sorted(CASES))
def test_gridhome_expert_solves_imported_scene(source: AlfredSource, key: str) -> None:
    ep = import_trajectory(source, source.trajectory("valid_seen", CASES[key]))
    assert not goal_satisfied(ep.state, ep.task)
    plan = expert_plan(ep.state, ep.task)
    # Re-run the plan from the start: every action succeeds and the goal holds at the end.
    s = ep.state
    for a in plan.low_actions:
        s, res = step(s, a)
        assert res.success, f"{a} failed: {res.message}"
    sat, total = goal_conditions(s, ep.task)
    assert sat == total > 0
    assert plan.high_pddl[-1].action == "NoOp"
    # ALFRED's own plan replays too, with no put redirected for lack of a table row.
    replay = replay_expert(ep)
    assert replay.ok, replay.reason
    assert replay.redirects == ()


def test_target_on_goal_receptacle_is_picked_up_and_put_back(source: AlfredSource) -> None:
    ep = import_trajectory(source, source.trajectory("valid_seen", CASES["on_goal_cool"]))
    breads = [o for o in ep.state.objects if o.cls == "Bread"]
    assert breads and all(ep.state.obj(o.parent or "").cls == "CounterTop" for o in breads)
    actions = [sg.action for sg in expert_plan(ep.state, ep.task).subgoals]
    assert actions.count("PickupObject") >= 2 and "CloseObject" in actions
