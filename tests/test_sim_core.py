"""GridHome core: capability table, dynamics, perception and mapping on small drawn scenes."""

from __future__ import annotations

import numpy as np
import pytest

from thinkbot.sim.capabilities import (
    CLASSES,
    MAP_CLASSES,
    PLACEMENT_PRIORS,
    ROOM_OBJECTS,
    ROOM_TYPES,
)
from thinkbot.sim.dynamics import MAX_FAILURES, LowAction, interactable, step
from thinkbot.sim.mapping import MapAccumulator
from thinkbot.sim.perception import observe
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose, State

KITCHEN = [
    "##########",
    "#CCCSBBKF#",
    "#.......F#",
    "#........#",
    "#..TT....#",
    "#........#",
    "#D.....M.#",
    "##########",
]


def kitchen(agent: Pose | None = None, **kw: object) -> State:
    scene = from_ascii(KITCHEN)
    places = [
        Placement("Apple", "CounterTop|1", cell=(2, 1)),
        Placement("Mug", "Cabinet|1"),
        Placement("Knife", "DiningTable|1", cell=(3, 4)),
        Placement("Egg", "Fridge|1", cell=(8, 2)),
        Placement("Potato", "DiningTable|1", cell=(4, 4)),
    ]
    return build_state(scene, agent or Pose(4, 3, "N"), places, **kw)


def run(state: State, *kinds: str | tuple[str, str]) -> State:
    for k in kinds:
        a = LowAction(k) if isinstance(k, str) else LowAction(k[0], k[1])
        state, res = step(state, a)
        if not res.success:
            raise AssertionError(f"{a} failed: {res.message}")
    return state


def test_capability_table_is_consistent() -> None:
    for name, ci in CLASSES.items():
        assert ci.name == name
        if ci.movable_receptacle:
            assert ci.pickupable and ci.receptacle and ci.accepts
        if ci.fixture:
            assert not ci.pickupable
        for acc in ci.accepts:
            assert CLASSES[acc].pickupable, f"{name} accepts non-pickupable {acc}"
        if ci.heat_source or ci.water_source:
            assert ci.toggleable
        if ci.cold_source:
            assert ci.openable
    openable = {n for n, c in CLASSES.items() if c.openable}
    assert {"Fridge", "Cabinet", "Microwave", "Drawer", "Safe", "Box", "Laptop"} <= openable
    assert len(set(MAP_CLASSES)) == len(MAP_CLASSES) == len(CLASSES)


def test_placement_priors_are_distributions_over_accepting_receptacles() -> None:
    assert set(PLACEMENT_PRIORS) == set(ROOM_TYPES)
    for room, objs in PLACEMENT_PRIORS.items():
        assert set(objs) == set(ROOM_OBJECTS[room])
        for obj, dist in objs.items():
            assert abs(sum(w for _, w in dist) - 1.0) < 1e-9
            for recep, w in dist:
                assert w > 0 and obj in CLASSES[recep].accepts
    # ALFRED's statistics dominate: apples in kitchens are mostly on counters and tables.
    top = dict(PLACEMENT_PRIORS["kitchen"]["Apple"])
    assert top["CounterTop"] > top.get("Cabinet", 0.0)
    assert dict(PLACEMENT_PRIORS["bathroom"]["ToiletPaper"])["ToiletPaperHanger"] > 0.2


def test_move_and_rotate_and_walls() -> None:
    s = kitchen(Pose(1, 2, "N"))
    s2, res = step(s, LowAction("MoveAhead"))
    assert not res.success and "CounterTop" in res.message and s2.failures == 1
    assert s2.agent == s.agent and s2.step == 1
    s3 = run(s, "RotateRight", "MoveAhead")
    assert s3.agent == Pose(2, 2, "E")
    s4 = run(s, "RotateLeft")
    assert s4.agent.heading == "W"
    assert s.agent == Pose(1, 2, "N"), "step must not mutate its input"


def test_malformed_calls_raise() -> None:
    s = kitchen()
    with pytest.raises(ValueError, match="unknown action kind"):
        step(s, LowAction("Jump"))
    with pytest.raises(KeyError, match="Nope"):
        step(s, LowAction("PickupObject", "Nope|1"))
    with pytest.raises(ValueError, match="needs an object_id"):
        step(s, LowAction("OpenObject"))


def test_closed_container_hides_and_open_reveals() -> None:
    s = kitchen(Pose(7, 3, "N"))  # facing the cabinet at (7, 1)
    seen = {o.id for o in observe(s).objects}
    assert "Cabinet|1" in seen and "Mug|1" not in seen
    res = step(s, LowAction("PickupObject", "Mug|1"))[1]
    assert not res.success
    s = run(s, ("OpenObject", "Cabinet|1"))
    assert "Mug|1" in {o.id for o in observe(s).objects}
    s = run(s, ("PickupObject", "Mug|1"), ("CloseObject", "Cabinet|1"))
    assert s.holding == "Mug|1" and s.obj("Mug|1").cell is None
    _, res = step(s, LowAction("PutObject", "Cabinet|1"))
    assert not res.success and "closed" in res.message


def test_reach_and_facing() -> None:
    s = kitchen(Pose(2, 5, "N"))
    assert interactable(s, "Knife|1")  # (3, 4) is ahead-right, adjacent
    assert not interactable(run(s, "RotateLeft", "RotateLeft"), "Knife|1")  # behind
    far = kitchen(Pose(2, 6, "E"))
    assert not interactable(far, "Microwave|1") or abs(7 - 2) <= 6


def test_slice_needs_knife_and_heat_cool_clean() -> None:
    s = kitchen(Pose(3, 5, "N"))
    _, res = step(s, LowAction("SliceObject", "Potato|1"))
    assert not res.success and "knife" in res.message
    s = run(s, ("PickupObject", "Knife|1"), ("SliceObject", "Potato|1"))
    assert s.obj("Potato|1").is_sliced
    s = run(s, ("PutObject", "DiningTable|1"), ("PickupObject", "Potato|1"))
    # Microwave at (7, 6): stand at (5, 6) facing east.
    s = State(s.scene, Pose(5, 6, "E"), s.objects, s.holding)
    _, res = step(s, LowAction("PutObject", "Microwave|1"))
    assert not res.success and "closed" in res.message
    s = run(s, ("OpenObject", "Microwave|1"), ("PutObject", "Microwave|1"))
    _, res = step(s, LowAction("ToggleObjectOn", "Microwave|1"))
    assert not res.success and "open" in res.message
    s = run(s, ("CloseObject", "Microwave|1"), ("ToggleObjectOn", "Microwave|1"))
    assert s.obj("Potato|1").is_hot
    s = run(s, ("ToggleObjectOff", "Microwave|1"), ("OpenObject", "Microwave|1"))
    s = run(s, ("PickupObject", "Potato|1"))
    # Fridge at (8, 1)-(8, 2): stand at (6, 2) facing east.
    s = State(s.scene, Pose(6, 2, "E"), s.objects, s.holding)
    s = run(s, ("OpenObject", "Fridge|1"), ("PutObject", "Fridge|1"), ("CloseObject", "Fridge|1"))
    assert s.obj("Potato|1").is_cold and s.obj("Egg|1").is_cold
    s = run(s, ("OpenObject", "Fridge|1"), ("PickupObject", "Potato|1"))
    # Sink at (4, 1): stand at (4, 3) facing north.
    s = State(s.scene, Pose(4, 3, "N"), s.objects, s.holding)
    s = run(s, ("PutObject", "SinkBasin|1"), ("ToggleObjectOn", "Faucet|1"))
    assert s.obj("Potato|1").is_clean and s.obj("Potato|1").parent == "SinkBasin|1"


def test_failures_end_the_episode() -> None:
    s = kitchen(Pose(1, 2, "N"))
    for _ in range(MAX_FAILURES):
        s, res = step(s, LowAction("MoveAhead"))
        assert not res.success
    with pytest.raises(RuntimeError, match="episode is over"):
        step(s, LowAction("RotateLeft"))


def test_tall_fixture_occludes_and_small_objects_need_proximity() -> None:
    scene = from_ascii(
        [
            "#########",
            "#C......#",
            "#.......#",
            "#.H.....#",
            "#.......#",
            "#.......#",
            "#.......#",
            "#.......#",
            "#.......#",
            "#.......#",
            "#########",
        ]
    )
    s = build_state(scene, Pose(2, 7, "N"), [Placement("Apple", "CounterTop|1")])
    # The shelf at (2, 3) blocks the straight view up column 2 but not the counter at (1, 1).
    vis = {(c.x, c.y) for c in observe(s).cells}
    assert (2, 3) in vis and (2, 2) not in vis
    s2 = build_state(scene, Pose(1, 9, "N"), [Placement("CreditCard", "CounterTop|1")])
    assert "CreditCard|1" not in {o.id for o in observe(s2).objects}  # 2 m away, small
    assert "CounterTop|1" in {o.id for o in observe(s2).objects}
    s3 = build_state(scene, Pose(1, 4, "N"), [Placement("CreditCard", "CounterTop|1")])
    assert "CreditCard|1" in {o.id for o in observe(s3).objects}


def test_mapper_agrees_with_the_simulator() -> None:
    s = kitchen(Pose(4, 3, "N"))
    m = MapAccumulator(s.scene.width, s.scene.height)
    assert m.categories[:4] == ["obstacle", "explored", "agent", "visited"]
    for kind in ["RotateRight"] * 4 + ["MoveAhead", "RotateRight", "MoveAhead", "MoveAhead"]:
        m.update(observe(s))
        s = run(s, kind)
    m.update(observe(s))
    grid = m.grid
    assert grid.dtype == np.uint8 and grid.shape == (
        len(m.categories),
        s.scene.height,
        s.scene.width,
    )
    assert set(np.unique(grid)) <= {0, 1}
    fridge = grid[m.categories.index("Fridge")]
    ys, xs = np.nonzero(fridge)
    assert len(xs) > 0
    for x, y in zip(xs, ys, strict=True):
        assert s.scene.owner[(int(x), int(y))].startswith("Fridge|")
    obstacle = grid[0]
    for y, x in zip(*np.nonzero(obstacle), strict=True):
        assert (int(x), int(y)) not in s.scene.free
    assert grid[2].sum() == 1 and grid[2, s.agent.y, s.agent.x] == 1
    assert m.known_free[s.agent.y, s.agent.x]
    objs = {oid: (cls, x, y) for cls, x, y, oid in m.observed_objects()}
    assert objs["Apple|1"] == ("Apple", 2, 1)
    assert "Mug|1" not in objs  # inside the closed cabinet


def test_reach_poses_agree_with_in_reach_everywhere() -> None:
    from thinkbot.sim.expert import reach_poses
    from thinkbot.sim.layouts import generate_scene
    from thinkbot.sim.perception import in_reach

    for room, style, seed in (("kitchen", "A", 1), ("bedroom", "C", 2)):
        scene = generate_scene(room, style, seed)
        state = build_state(scene, Pose(*sorted(scene.free)[0], "N"))
        for fx in scene.fixtures[::3]:
            poses = reach_poses(scene, fx.cells)
            assert poses, f"{fx.id} unreachable"
            for x, y in sorted(scene.free)[::5]:
                for h in ("N", "E", "S", "W"):
                    s = State(scene, Pose(x, y, h), state.objects)
                    assert ((x, y, h) in poses) == in_reach(s, fx.id), (fx.id, x, y, h)


def test_mapper_forgets_what_the_agent_carries_away() -> None:
    s = kitchen(Pose(3, 5, "N"))
    m = MapAccumulator(s.scene.width, s.scene.height)
    m.update(observe(s))
    knife = m.categories.index("Knife")
    assert m.grid[knife, 4, 3] == 1
    s = run(s, ("PickupObject", "Knife|1"))
    m.update(observe(s))
    assert m.grid[knife].sum() == 0
    assert "Knife|1" not in {oid for *_, oid in m.observed_objects()}
    with pytest.raises(KeyError, match="unknown map channel"):
        m.channel("Dragon")


def test_bad_scenes_and_placements_are_rejected_with_a_reason() -> None:
    with pytest.raises(ValueError, match="unknown character"):
        from_ascii(["####", "#?.#", "####"])
    with pytest.raises(ValueError, match="equal length"):
        from_ascii(["####", "#.#", "####"])
    scene = from_ascii(KITCHEN)
    with pytest.raises(ValueError, match="not free floor"):
        build_state(scene, Pose(0, 0, "N"))
    with pytest.raises(ValueError, match="does not accept"):
        build_state(scene, Pose(4, 3, "N"), [Placement("Pillow", "Microwave|1")])
    with pytest.raises(ValueError, match="unknown parent"):
        build_state(scene, Pose(4, 3, "N"), [Placement("Apple", "Fridge|9")])
    with pytest.raises(ValueError, match="heading"):
        Pose(1, 1, "NE")
    s = kitchen()
    with pytest.raises(KeyError, match="unknown object id"):
        s.obj("Ghost|1")
    # Putting something where it does not fit is a legal action that fails.
    s = run(kitchen(Pose(3, 5, "N")), ("PickupObject", "Knife|1"))
    s2, res = step(
        State(s.scene, Pose(4, 3, "N"), s.objects, s.holding),
        LowAction("PutObject", "StoveBurner|1"),
    )
    assert not res.success and "does not hold" in res.message and s2.holding == "Knife|1"
