"""Expert, splits and instructions: every generated task is solvable, deterministically."""

from __future__ import annotations

import re

import pytest

from tests.conftest import last_line_per_hash_seed
from thinkbot.sim.dynamics import step
from thinkbot.sim.expert import expert_plan
from thinkbot.sim.instructions import FORBIDDEN
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.splits import LAYOUT_POOLS, SPLITS, Episode, episodes, make_episode
from thinkbot.sim.tasks import TASK_TYPES, TaskSpec, goal_conditions, goal_satisfied
from thinkbot.sim.world import Pose, Scene, State

PER_TYPE = 2  # episodes per (split, task type); the hard subset adds as many again


def _replay(ep: Episode) -> State:
    s = ep.state
    for a in ep.plan.low_actions:
        s, res = step(s, a)
        assert res.success, f"{ep.id}: {a} failed: {res.message}"
    return s


@pytest.mark.parametrize("split", SPLITS)
def test_expert_solves_every_task_type(split: str) -> None:
    for tt in TASK_TYPES:
        for hard in (False, True):
            for ep in episodes(split, PER_TYPE, hard=hard, task_type=tt):
                assert ep.task.task_type == tt and ep.split == split
                assert not goal_satisfied(ep.state, ep.task)
                final = _replay(ep)
                sat, total = goal_conditions(final, ep.task)
                assert sat == total > 0, f"{ep.id} {ep.task.name}: {sat}/{total}"
                assert len(ep.plan.high_idx) == len(ep.plan.low_actions)
                assert ep.plan.high_pddl[-1].action == "NoOp"
                if hard:
                    assert ep.hard
                    targets = [o for o in ep.state.objects if o.cls == ep.task.object_target]
                    assert targets and all(ep.state.hidden(o.id) for o in targets)
                    kinds = [sg.action for sg in ep.plan.subgoals]
                    assert "OpenObject" in kinds and "CloseObject" in kinds


def test_subgoals_include_open_and_close_around_hidden_pickups() -> None:
    ep = make_episode("train", 0, hard=True, task_type="pick_and_place_simple")
    kinds = [sg.action for sg in ep.plan.subgoals]
    i = kinds.index("PickupObject")
    assert kinds[0] == "GotoLocation"
    assert kinds[i - 1] == "OpenObject" and kinds[i + 1] == "CloseObject"
    opened = ep.plan.subgoals[i - 1].object_id
    assert ep.state.obj(ep.plan.subgoals[i].object_id).parent == opened


def test_episodes_are_deterministic_and_splits_differ() -> None:
    a, b = make_episode("valid_seen", 7), make_episode("valid_seen", 7)
    assert a.state.objects == b.state.objects and a.state.agent == b.state.agent
    assert a.task == b.task and a.plan.low_actions == b.plan.low_actions
    assert a.annotations == b.annotations
    c = make_episode("train", 7)
    assert (c.task, c.state.objects) != (a.task, a.state.objects)
    # Lock-step: two rollouts of the same actions from the same seed stay identical.
    sa, sb = a.state, b.state
    for act in a.plan.low_actions:
        sa, ra = step(sa, act)
        sb, rb = step(sb, act)
        assert ra == rb and sa.objects == sb.objects and sa.agent == sb.agent


def _geometry(scene: Scene) -> tuple[object, ...]:
    """A layout as it is walked and seen: size, walls and where each class of fixture
    stands. Not the scene id, which carries the style letter and so would differ between
    splits even if their rooms were the same."""
    return (
        scene.room_type,
        scene.width,
        scene.height,
        scene.walls,
        frozenset((f.cls, f.cells) for f in scene.fixtures),
    )


def test_unseen_splits_use_layouts_never_used_for_training() -> None:
    train_style = LAYOUT_POOLS["train"][0]
    assert LAYOUT_POOLS["valid_seen"][0] == LAYOUT_POOLS["test_seen"][0] == train_style
    styles = {LAYOUT_POOLS[s][0] for s in ("valid_unseen", "test_unseen")}
    assert train_style not in styles and len(styles) == 2
    train = {_geometry(ep.state.scene) for ep in episodes("train", 40)}
    for split in ("valid_unseen", "test_unseen"):
        unseen = {_geometry(ep.state.scene) for ep in episodes(split, 10)}
        assert not unseen & train, f"{split} walks a training room"
    seen = {_geometry(ep.state.scene) for ep in episodes("valid_seen", 20)}
    assert seen & train  # seen splits reuse the training layouts


def test_natural_hard_fraction_and_type_coverage() -> None:
    eps = list(episodes("train", 120))
    hard = sum(ep.hard for ep in eps) / len(eps)
    assert 0.18 <= hard <= 0.5, hard
    assert {ep.task.task_type for ep in eps} == set(TASK_TYPES)
    assert {ep.state.scene.room_type for ep in eps} == {
        "kitchen",
        "living_room",
        "bedroom",
        "bathroom",
    }


def test_instructions_follow_alfred_conventions() -> None:
    synonyms = set()
    for ep in episodes("train", 60):
        assert len(ep.annotations) == 3
        n_steps = len(ep.plan.high_pddl) - 1  # one per high action but the final NoOp
        for ann in ep.annotations:
            assert len(ann.steps) == n_steps
            for text in (ann.goal, *ann.steps):
                assert text and text[0].isupper() and text.endswith(".")
                assert not FORBIDDEN.search(text), text
            synonyms.update(
                re.findall(r"\b(fridge|refrigerator|counter|countertop)\b", " ".join(ann.steps))
            )
        for i, h in enumerate(ep.plan.high_pddl[1:], start=1):
            after_walk = ep.plan.high_pddl[i - 1].action == "GotoLocation"
            if (
                after_walk
                and h.action == "PickupObject"
                and ep.plan.states[i].hidden(h.target_id or "")
            ):
                # A hidden target: the walk there names what to find, not its container.
                walk = ep.annotations[0].steps[i - 1]
                assert re.search(r"look for|find|search for", walk, re.I), walk
    assert {"fridge", "refrigerator", "counter", "countertop"} <= synonyms


def test_bad_split_and_index_raise() -> None:
    with pytest.raises(ValueError, match="unknown split"):
        make_episode("test", 0)
    with pytest.raises(ValueError, match="index"):
        make_episode("train", -1)
    with pytest.raises(ValueError, match="task type"):
        make_episode("train", 0, task_type="dance")


def test_expert_fills_a_box_and_carries_it() -> None:
    scene = from_ascii(
        [
            "##########",
            "#OOO..cc.#",
            "#........#",
            "#.s......#",
            "#........#",
            "##########",
        ],
        room_type="living_room",
    )
    state = build_state(
        scene,
        Pose(5, 4, "W"),
        [Placement("Box", "Sofa|1"), Placement("KeyChain", "SideTable|1")],
    )
    task = TaskSpec(
        "pick_and_place_with_movable_recep", "KeyChain", "CoffeeTable", mrecep_target="Box"
    )
    plan = expert_plan(state, task)
    kinds = [(sg.action, sg.object_cls) for sg in plan.subgoals if sg.action != "GotoLocation"]
    assert kinds == [
        ("PickupObject", "KeyChain"),
        ("OpenObject", "Box"),
        ("PutObject", "KeyChain"),
        ("CloseObject", "Box"),
        ("PickupObject", "Box"),
        ("PutObject", "Box"),
    ]
    assert [h.action for h in plan.high_pddl].count("GotoLocation") == 3


def test_episodes_do_not_depend_on_the_hash_seed() -> None:
    """Set iteration order changes with PYTHONHASHSEED; episodes must not."""
    code = (
        "import hashlib\n"
        "from thinkbot.sim.splits import make_episode, SPLITS\n"
        "h = hashlib.sha256()\n"
        "for sp in SPLITS:\n"
        "    for i in range(4):\n"
        "        ep = make_episode(sp, i, i % 2 == 0)\n"
        "        h.update(repr((ep.state.objects, ep.state.agent, ep.state.scene.fixtures,\n"
        "                       ep.task, ep.plan.low_actions, ep.annotations)).encode())\n"
        "print(h.hexdigest())\n"
    )
    assert len(last_line_per_hash_seed(code, ("1", "2"))) == 1


def test_target_already_on_goal_receptacle_is_still_cooled() -> None:
    """ALFRED's "cool the apple and put it on the counter" with the apple on the counter."""
    scene = from_ascii(
        [
            "##########",
            "#CCCC...F#",
            "#.......F#",
            "#........#",
            "##########",
        ]
    )
    state = build_state(scene, Pose(4, 3, "W"), [Placement("Apple", "CounterTop|1", cell=(2, 1))])
    task = TaskSpec("pick_cool_then_place_in_recep", "Apple", "CounterTop")
    assert not goal_satisfied(state, task)
    plan = expert_plan(state, task)
    final = plan.states[-1]
    assert goal_satisfied(final, task) and final.obj("Apple|1").is_cold
    assert [h.action for h in plan.high_pddl if h.action != "GotoLocation"] == [
        "PickupObject",
        "CoolObject",
        "PutObject",
        "NoOp",
    ]


def test_clean_stands_where_the_faucet_is_in_view() -> None:
    """A long basin with its faucet at the far end (build_state puts it on the basin's first
    cell): the nearest pose reaching the basin does not see the faucet, so the expert walks on
    to a pose reaching both."""
    scene = from_ascii(
        [
            "##########",
            "#SSSSSS..#",
            "#........#",
            "#C......T#",
            "##########",
        ]
    )
    state = build_state(scene, Pose(7, 2, "E"), [Placement("Apple", "DiningTable|1")])
    assert state.obj("Faucet|1").cell == (1, 1)
    task = TaskSpec("pick_clean_then_place_in_recep", "Apple", "CounterTop")
    plan = expert_plan(state, task)
    assert goal_satisfied(plan.states[-1], task) and plan.states[-1].obj("Apple|1").is_clean
    toggles = [sg.object_id for sg in plan.subgoals if sg.action == "ToggleObjectOn"]
    assert toggles == ["Faucet|1"]
