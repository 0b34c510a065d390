"""The ALFRED importer and the expert replay on the shared lite data (skipped without it)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.conftest import run_on_alfred
from thinkbot.alfred.importer import (
    AlfredImportError,
    expert_walk,
    heading_of,
    import_trajectory,
    plan_path,
    replay_expert,
)
from thinkbot.alfred.reader import AlfredSource, open_alfred
from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.dynamics import step
from thinkbot.sim.perception import in_reach
from thinkbot.sim.world import Fixture, ObjectState, Pose, Scene, State

# One valid_seen trajectory per task type, plus the cases the importer infers things for.
CASES = {
    "look": "look_at_obj_in_light-AlarmClock-None-DeskLamp-323/trial_T20190909_044715_250790",
    "heat": "pick_heat_then_place_in_recep-PotatoSliced-None-SinkBasin-13/"
    "trial_T20190909_115736_122556",
    "cool": "pick_cool_then_place_in_recep-Tomato-None-CounterTop-12/trial_T20190909_063754_216554",
    "laptop_open": "look_at_obj_in_light-Laptop-None-DeskLamp-328/trial_T20190908_201550_622420",
    "spoon_in_cup": "pick_and_place_with_movable_recep-Spoon-Cup-SinkBasin-6/"
    "trial_T20190907_054459_336922",
    "split_layout": "look_at_obj_in_light-Vase-None-FloorLamp-204/trial_T20190908_133349_808774",
    "baseball_bat": "look_at_obj_in_light-BaseballBat-None-DeskLamp-303/"
    "trial_T20190907_060414_846460",
}


@pytest.fixture(scope="module")
def source(alfred_dir: Path) -> AlfredSource:
    return open_alfred(alfred_dir)


def _room(ascii_rows: list[str]) -> State:
    """'#' wall, '.' floor, 'C' a CounterTop, 'a' the agent facing north."""
    cells = {(x, y): ch for y, row in enumerate(ascii_rows) for x, ch in enumerate(row)}
    counter = tuple(c for c, ch in cells.items() if ch == "C")
    scene = Scene(
        scene_id="t",
        room_type="kitchen",
        width=len(ascii_rows[0]),
        height=len(ascii_rows),
        walls=frozenset(c for c, ch in cells.items() if ch == "#"),
        fixtures=(Fixture("CounterTop|1", "CounterTop", counter),),
    )
    agent = next(c for c, ch in cells.items() if ch == "a")
    objects = (
        ObjectState("CounterTop|1", "CounterTop", None, counter[0]),
        ObjectState("Mug|1", "Mug", "CounterTop|1", counter[0]),
    )
    return State(scene=scene, agent=Pose(agent[0], agent[1], "N"), objects=objects)


def test_heading_of() -> None:
    assert [heading_of(r) for r in (0, 90, 180, 270, 360, -90)] == ["N", "E", "S", "W", "N", "W"]
    with pytest.raises(AlfredImportError):
        heading_of(45)


def test_plan_path_shortest_and_interactable() -> None:
    state = _room(
        [
            "##########",
            "#C.......#",
            "#........#",
            "#........#",
            "#.......a#",
            "##########",
        ]
    )
    path = plan_path(state, "Mug|1")
    assert path is not None
    for a in path:
        state, res = step(state, a)
        if not res.success:
            raise AssertionError(res.message)
    assert in_reach(state, "Mug|1")
    # The mug is 7 columns west, 3 rows north. Facing west from x = 6 it is 5 cells ahead and 3
    # aside: inside the 90-degree cone and within 6 cells (25 + 9 <= 36). One turn, two moves.
    assert [a.kind for a in path] == ["RotateLeft", "MoveAhead", "MoveAhead"]


def test_plan_path_none_when_walled_off() -> None:
    state = _room(["#######", "#C#...#", "###.a.#", "#######"])
    assert plan_path(state, "Mug|1") is None


def test_imported_scene_is_valid(source: AlfredSource) -> None:
    for key in ("look", "heat", "cool", "split_layout"):
        traj = source.trajectory("valid_seen", CASES[key])
        ep = import_trajectory(source, traj)
        st = ep.state
        scene = st.scene
        assert st.agent.cell in scene.free, key
        layout = source.layout(traj.floor_plan)
        # every layout receptacle became a fixture with cells, addressable through id_map
        for rid in layout.receptacles:
            fid = ep.id_map[rid]
            assert scene.fixture_by_id[fid].cells, rid
            assert st.obj(fid).parent is None
        # the grid frame maps ALFRED's reachable points onto free cells
        for x, z in layout.reachable[::7]:
            assert ep.frame.world_to_cell(float(x), float(z)) in scene.free
        for o in st.objects:
            if o.parent is not None:
                assert st.has(o.parent) and o.cell in st.cells_of(o.parent), o.id
        # every object the plan names exists in GridHome
        for a in traj.low_actions:
            for oid in (a.object_id, a.receptacle_object_id):
                if oid:
                    assert st.has(ep.id_map[oid]), oid
        assert ep.annotations == traj.annotations
        assert [(a.goal, a.steps) for a in ep.instructions] == [
            (a.task_desc, a.high_descs) for a in traj.annotations
        ]
        assert ep.task.object_target == traj.pddl_params.object_target


def test_expert_walk_joins_split_layout(source: AlfredSource) -> None:
    # FloorPlan204's reachable points fall apart; the expert's walk proves the start connected.
    traj = source.trajectory("valid_seen", CASES["split_layout"])
    walk = expert_walk(traj)
    assert walk[0] == (traj.init_action.x, traj.init_action.z)
    assert len(walk) == 1 + sum(a.api_action == "MoveAhead" for a in traj.low_actions)
    ep = import_trajectory(source, traj)
    for x, z in walk:
        assert ep.frame.world_to_cell(x, z) in ep.state.scene.free


def test_inferred_initial_state(source: AlfredSource) -> None:
    # The plan closes the laptop before taking it: it started open.
    ep = import_trajectory(source, source.trajectory("valid_seen", CASES["laptop_open"]))
    laptops = [o for o in ep.state.objects if o.cls == "Laptop"]
    assert any(o.is_open for o in laptops)
    # The plan takes the cup and never the spoon: the spoon started in that cup.
    traj = source.trajectory("valid_seen", CASES["spoon_in_cup"])
    ep = import_trajectory(source, traj)
    cup = next(ep.id_map[a.object_id] for a in traj.low_actions if a.api_action == "PickupObject")
    assert [o.cls for o in ep.state.children(cup)] == ["Spoon"]
    # Closed containers start closed otherwise.
    fridge = next(
        o
        for o in import_trajectory(
            source, source.trajectory("valid_seen", CASES["cool"])
        ).state.objects
        if o.cls == "Fridge"
    )
    assert not fridge.is_open


@pytest.mark.parametrize(
    "key", ["look", "heat", "cool", "laptop_open", "spoon_in_cup", "split_layout"]
)
def test_replay_reaches_goal(source: AlfredSource, key: str) -> None:
    ep = import_trajectory(source, source.trajectory("valid_seen", CASES[key]))
    result = replay_expert(ep)
    assert result.ok, result.reason
    assert result.gc_satisfied == result.gc_total > 0
    assert result.state is not None and result.state.failures == 0


def test_unknown_class_is_a_clear_error(source: AlfredSource) -> None:
    # GridHome now models every class ALFRED's train and valid_seen plans use; rename the bat to
    # an ALFRED class it still lacks (Footstool) to exercise the error path.
    assert "BaseballBat" in CLASSES and "Footstool" not in CLASSES
    traj = source.trajectory("valid_seen", CASES["baseball_bat"])

    def rename(oid: str | None) -> str | None:
        return None if oid is None else oid.replace("BaseballBat", "Footstool")

    renamed = replace(
        traj,
        object_poses=[
            replace(p, name=p.name.replace("BaseballBat", "Footstool"), cls="Footstool")
            if p.cls == "BaseballBat"
            else p
            for p in traj.object_poses
        ],
        high_pddl=[
            replace(
                h,
                object_id=rename(h.object_id),
                receptacle_object_id=rename(h.receptacle_object_id),
            )
            for h in traj.high_pddl
        ],
        low_actions=[
            replace(
                a,
                object_id=rename(a.object_id),
                receptacle_object_id=rename(a.receptacle_object_id),
            )
            for a in traj.low_actions
        ],
    )
    with pytest.raises(AlfredImportError, match="Footstool"):
        import_trajectory(source, renamed)
    # The real trajectory imports and replays now that GridHome has the class.
    result = replay_expert(import_trajectory(source, traj))
    assert result.ok, result.reason


def test_cli_alfred_replay(alfred_dir: Path, tmp_path: Path) -> None:
    from thinkbot.cli.app import app

    out = tmp_path / "r.json"
    run_on_alfred(["sim", "alfred-replay"], alfred_dir, out, "--limit", "12")
    report = json.loads(out.read_text())
    s = report["summary"]
    assert s["trajectories"] == 12
    assert s["replayed_ok"] == 12 - len(report["failures"])
    assert s["rate"] == pytest.approx(s["replayed_ok"] / 12)
    assert s["rate"] >= 0.75
    bad = CliRunner().invoke(
        app, ["sim", "alfred-replay", "--alfred", str(alfred_dir), "--split", "nope"]
    )
    assert bad.exit_code == 2 and "nope" in bad.output


def test_refused_non_goal_put_is_redirected_and_reported(source: AlfredSource) -> None:
    tid = (
        "pick_and_place_with_movable_recep-AppleSliced-Plate-Fridge-13/"
        "trial_T20190919_001342_371546"
    )
    ep = import_trajectory(source, source.trajectory("valid_seen", tid))
    result = replay_expert(ep)
    assert result.ok, result.reason
    if "Knife" in CLASSES["Fridge"].accepts:
        assert result.redirects == ()
    else:
        # ALFRED parks the knife in the fridge; GridHome's table refuses it, the goal does not care.
        assert len(result.redirects) == 1 and result.redirects[0].startswith("Knife|")
        assert result.state is not None
        knife = result.state.obj(result.redirects[0].split(":")[0])
        assert (
            knife.parent is not None
            and "Knife" in CLASSES[result.state.obj(knife.parent).cls].accepts
        )
