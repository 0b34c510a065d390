"""Goal conditions of ALFRED's seven task types on small hand-built states, and the metrics."""

from __future__ import annotations

from dataclasses import replace

import pytest

from thinkbot.sim.metrics import EpisodeResult, summarize
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.tasks import (
    TASK_TYPES,
    TaskSpec,
    condition_total,
    goal_conditions,
    goal_satisfied,
)
from thinkbot.sim.world import Pose, State

ROOM = [
    "###########",
    "#CCSKFMWs.#",
    "#.........#",
    "#..TT.....#",
    "#.........#",
    "###########",
]


def state(*placements: Placement) -> State:
    return build_state(from_ascii(ROOM), Pose(5, 3, "N"), list(placements))


def put(s: State, oid: str, parent: str | None, **flags: bool) -> State:
    """Moves an object by hand (goal conditions do not care how it got there)."""
    o = s.obj(oid)
    cell = None if parent is None else s.cells_of(parent)[0]
    return s.with_objects([replace(o, parent=parent, cell=cell, **flags)])


def test_pick_and_place_simple_and_sliced() -> None:
    s = state(Placement("Apple", "CounterTop|1"))
    task = TaskSpec("pick_and_place_simple", "Apple", "DiningTable")
    assert goal_conditions(s, task) == (0, 1)
    done = put(s, "Apple|1", "DiningTable|1")
    assert goal_conditions(done, task) == (1, 1) and goal_satisfied(done, task)
    sliced = TaskSpec("pick_and_place_simple", "Apple", "DiningTable", object_sliced=True)
    assert goal_conditions(done, sliced) == (0, 2)  # on the table but not a slice
    assert goal_conditions(put(s, "Apple|1", "CounterTop|1", is_sliced=True), sliced) == (1, 2)
    assert goal_conditions(put(s, "Apple|1", "DiningTable|1", is_sliced=True), sliced) == (2, 2)


def test_look_at_obj_in_light() -> None:
    s = state(Placement("Book", "SideTable|1"), Placement("DeskLamp", "Desk|1"))
    task = TaskSpec("look_at_obj_in_light", "Book", toggle_target="DeskLamp")
    assert goal_conditions(s, task) == (0, 2)
    lamp_on = s.with_objects([replace(s.obj("DeskLamp|1"), is_on=True)])
    assert goal_conditions(lamp_on, task) == (1, 2)
    held = replace(put(lamp_on, "Book|1", None), holding="Book|1")
    assert goal_conditions(held, task) == (2, 2)
    # ALFRED wants the light visible: with the lamp behind the agent it does not count.
    facing_away = replace(held, agent=Pose(5, 3, "S"))
    assert goal_conditions(facing_away, task) == (1, 2)


@pytest.mark.parametrize(
    ("task_type", "flag"),
    [
        ("pick_heat_then_place_in_recep", "is_hot"),
        ("pick_cool_then_place_in_recep", "is_cold"),
        ("pick_clean_then_place_in_recep", "is_clean"),
    ],
)
def test_transform_then_place(task_type: str, flag: str) -> None:
    s = state(Placement("Mug", "Cabinet|1"), Placement("Mug", "CounterTop|1"))
    task = TaskSpec(task_type, "Mug", "DiningTable")
    assert goal_conditions(s, task) == (0, 3)
    # Placed but untreated: 1 of 3. Treated but elsewhere: 1 of 3.
    assert goal_conditions(put(s, "Mug|1", "DiningTable|1"), task) == (1, 3)
    assert goal_conditions(put(s, "Mug|1", "Cabinet|1", **{flag: True}), task) == (1, 3)
    # One mug treated, the other placed: 2 of 3 (ALFRED's third condition wants the same one).
    two = put(put(s, "Mug|1", "Cabinet|1", **{flag: True}), "Mug|2", "DiningTable|1")
    assert goal_conditions(two, task) == (2, 3)
    assert goal_conditions(put(s, "Mug|1", "DiningTable|1", **{flag: True}), task) == (3, 3)


def test_pick_two_counts_per_receptacle() -> None:
    scene_rows = [
        "##########",
        "#CC.TT.KK#",
        "#........#",
        "##########",
    ]
    s = build_state(
        from_ascii(scene_rows, legend={"C": "CounterTop", "T": "DiningTable", "K": "Cabinet"}),
        Pose(3, 2, "N"),
        [Placement("Pen", "CounterTop|1"), Placement("Pen", "CounterTop|1")],
    )
    task = TaskSpec("pick_two_obj_and_place", "Pen", "Cabinet")
    assert goal_conditions(s, task) == (0, 2)
    assert goal_conditions(put(s, "Pen|1", "Cabinet|1"), task) == (1, 2)
    both = put(put(s, "Pen|1", "Cabinet|1"), "Pen|2", "Cabinet|1")
    assert goal_conditions(both, task) == (2, 2)


def test_movable_receptacle() -> None:
    s = state(Placement("Apple", "CounterTop|1"), Placement("Bowl", "Cabinet|1"))
    task = TaskSpec(
        "pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep_target="Bowl"
    )
    assert goal_conditions(s, task) == (0, 3)
    in_bowl = put(s, "Apple|1", "Bowl|1")
    assert goal_conditions(in_bowl, task) == (1, 3)
    bowl_on_table = put(s, "Bowl|1", "DiningTable|1")
    assert goal_conditions(bowl_on_table, task) == (1, 3)
    assert goal_conditions(put(in_bowl, "Bowl|1", "DiningTable|1"), task) == (3, 3)
    # ALFRED's third condition is one stack: the apple in one bowl and another bowl on the
    # table meets the first two conditions but not the third.
    two_bowls = build_state(
        from_ascii(ROOM),
        Pose(5, 3, "N"),
        [
            Placement("Bowl", "CounterTop|1"),
            Placement("Bowl", "Cabinet|1"),
            Placement("Apple", "Bowl|1"),
        ],
    )
    assert goal_conditions(put(two_bowls, "Bowl|2", "DiningTable|1"), task) == (2, 3)
    assert goal_conditions(put(two_bowls, "Bowl|1", "DiningTable|1"), task) == (3, 3)


def test_pick_two_needs_both_in_one_receptacle() -> None:
    """Two pens in two different cabinets are one condition of two, as ALFRED counts the
    most targets in any one parent (a rule counting targets in any parent would say 2)."""
    rows = ["##########", "#CC.KK.KK#", "#........#", "##########"]
    s = build_state(
        from_ascii(rows, legend={"C": "CounterTop", "K": "Cabinet"}),
        Pose(3, 2, "N"),
        [Placement("Pen", "CounterTop|1"), Placement("Pen", "CounterTop|1")],
    )
    task = TaskSpec("pick_two_obj_and_place", "Pen", "Cabinet")
    apart = put(put(s, "Pen|1", "Cabinet|1"), "Pen|2", "Cabinet|2")
    assert goal_conditions(apart, task) == (1, 2)


def test_look_needs_the_target_in_hand() -> None:
    """Holding something else under a lit lamp is one condition of two."""
    lamp = state(
        Placement("Book", "SideTable|1"),
        Placement("Pen", "SideTable|1"),
        Placement("DeskLamp", "Desk|1"),
    )
    lit = lamp.with_objects([replace(lamp.obj("DeskLamp|1"), is_on=True)])
    task = TaskSpec("look_at_obj_in_light", "Book", toggle_target="DeskLamp")
    pen_held = replace(put(lit, "Pen|1", None), holding="Pen|1")
    assert goal_conditions(pen_held, task) == (1, 2)


def test_condition_totals_match_goal_conditions() -> None:
    """The table of condition counts (used for trajectories the importer cannot build) says
    what ``goal_conditions`` counts, per task type, sliced or not."""
    s = state(
        Placement("Apple", "CounterTop|1"),
        Placement("Bowl", "CounterTop|1"),
        Placement("DeskLamp", "Desk|1"),
    )
    for task_type in TASK_TYPES:
        for sliced in (False, True):
            if sliced and task_type == "pick_two_obj_and_place":
                continue  # no sliced pick-two in GridHome (its count is ALFRED's, 2 + 2)
            task = TaskSpec(
                task_type,
                "Apple",
                "" if task_type == "look_at_obj_in_light" else "DiningTable",
                toggle_target="DeskLamp" if task_type == "look_at_obj_in_light" else "",
                mrecep_target="Bowl" if task_type == "pick_and_place_with_movable_recep" else "",
                object_sliced=sliced,
            )
            assert goal_conditions(s, task)[1] == condition_total(task_type, sliced)
    assert condition_total("pick_two_obj_and_place", True) == 4


def test_task_spec_validation() -> None:
    assert len(TASK_TYPES) == 7
    with pytest.raises(ValueError, match="unknown task type"):
        TaskSpec("make_coffee", "Mug", "CounterTop")
    with pytest.raises(ValueError, match="needs toggle_target"):
        TaskSpec("look_at_obj_in_light", "Book")
    with pytest.raises(ValueError, match="needs mrecep_target"):
        TaskSpec("pick_and_place_with_movable_recep", "Apple", "DiningTable")
    name = TaskSpec("pick_and_place_simple", "Apple", "DiningTable", object_sliced=True).name
    assert name == "pick_and_place_simple-AppleSliced-None-DiningTable"


def test_metrics_follow_alfred_eval_task() -> None:
    results = [
        EpisodeResult(True, 3, 3, path_len=20, expert_len=10),  # weight 0.5
        EpisodeResult(False, 1, 2, path_len=5, expert_len=30),  # weight 1
        EpisodeResult(True, 1, 1, path_len=10, expert_len=10),  # weight 1
    ]
    m = summarize(results)
    assert m["episodes"] == 3
    assert m["SR"] == pytest.approx(100 * 2 / 3)
    assert m["GC"] == pytest.approx(100 * 5 / 6)  # micro: (3 + 1 + 1) / (3 + 2 + 1)
    # L-weighted: (1 * 0.5 * 10 + 0 + 1 * 1 * 10) / 50
    assert m["PLWSR"] == pytest.approx(100 * 15 / 50)
    # (1 * 0.5 * 10 + 0.5 * 1 * 30 + 1 * 1 * 10) / 50
    assert m["PLWGC"] == pytest.approx(100 * 30 / 50)
    perfect = summarize([EpisodeResult(True, 2, 2, 7, 7)])
    assert perfect == {"SR": 100.0, "GC": 100.0, "PLWSR": 100.0, "PLWGC": 100.0, "episodes": 1}
    with pytest.raises(ValueError):
        summarize([])
    with pytest.raises(ValueError):
        EpisodeResult(True, 1, 2, 3, 3)
