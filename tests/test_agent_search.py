"""The look policy over a heatmap: where a search for an unseen object looks next.

A stub localizer answers a fixed heatmap, so each test pins what the policy does with it:
turn around in place when the heat lies right behind, walk to a far likely place when the
heat there outweighs the walk, and never try the same look again after it showed nothing.
"""

from __future__ import annotations

import numpy as np
import pytest

from thinkbot.agent import executor
from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.executor import Episode, Executor
from thinkbot.agent.gridhome import GridHomeBody
from thinkbot.agent.navigation import GridPose
from thinkbot.agent.subgoal_handlers import HANDLERS, AtClosedContainer, NotFound, SubGoalJob
from thinkbot.agent.trace import NO_OBSERVER
from thinkbot.client.maps import encode_heatmap
from thinkbot.client.schema import (
    Action,
    CompleteRequest,
    CompleteResponse,
    LocalizeRequest,
    LocalizeResponse,
    ObjectClass,
    ScoredCell,
    SubGoal,
)
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose

ROOM = [
    "###################",
    "#.................#",
    "#.................#",
    "#.s...............#",
    "#.................#",
    "#.................#",
    "###################",
]


class FixedHeat:
    """A planning service whose /localize always answers ``heat``."""

    def __init__(self, heat: np.ndarray) -> None:
        self.heat = heat
        self.calls = 0

    def complete(self, request: CompleteRequest) -> CompleteResponse:
        raise AssertionError("the search asks no completer")

    def localize(self, request: LocalizeRequest) -> LocalizeResponse:
        self.calls += 1
        y, x = np.unravel_index(int(np.argmax(self.heat)), self.heat.shape)
        best = ScoredCell(x=int(x), y=int(y), score=float(self.heat.max()))
        return LocalizeResponse(
            heatmap=encode_heatmap(self.heat),
            best=best,
            top_k=[best],
            uncertainty=0.5,
            model="stub",
            latency_ms=0.0,
        )


def _episode(
    heat: np.ndarray, pose: Pose, room: list[str] = ROOM, where: str = "SideTable|1"
) -> tuple[Episode, FixedHeat]:
    state = build_state(from_ascii(room), pose, [Placement("KeyChain", where)])
    service = FixedHeat(heat)
    ex = Executor(service, get_ablation("full"))  # type: ignore[arg-type]
    ep = Episode(ex, GridHomeBody(state), "Find the key chain.", [], NO_OBSERVER, None)
    return ep, service


def test_heat_right_behind_is_looked_at_by_turning_around() -> None:
    heat = np.zeros((7, 19), dtype=np.float32)
    heat[3, 2:5] = 0.6  # behind the agent: the side table and the floor before it
    heat[3, 16] = 1.0  # the peak, far ahead
    ep, _ = _episode(heat, Pose(6, 3, "E"))
    target = ep._search_target("pick up the key chain", "KeyChain", "")
    assert target is not None
    pose, focus = target
    assert pose == GridPose(6, 3, "W"), target  # two turns, no walking
    assert focus in {(2, 3), (3, 3), (4, 3)}


def test_a_far_peak_that_outweighs_the_walk_is_walked_to() -> None:
    heat = np.zeros((7, 19), dtype=np.float32)
    heat[3, 2] = 0.05  # a trace behind
    heat[1:6, 14:17] = 1.0  # a likely region far ahead
    ep, _ = _episode(heat, Pose(6, 3, "W"))
    target = ep._search_target("pick up the key chain", "KeyChain", "")
    assert target is not None
    pose, focus = target
    assert isinstance(pose, GridPose) and pose.x >= 9 and pose.heading == "E", target
    assert focus[0] >= 14


def test_a_look_that_showed_nothing_is_not_tried_again() -> None:
    heat = np.zeros((7, 19), dtype=np.float32)
    heat[1:6, 14:17] = 1.0  # nothing there
    heat[3, 2] = 0.1  # where the key chain is, behind the agent: unlikely, says the map
    ep, service = _episode(heat, Pose(6, 3, "E"))
    found = ep.reach("KeyChain", "pick up the key chain", "")
    assert ep.beliefs.class_of(found) == "KeyChain"
    looks = [line for line in ep.run.log if "search KeyChain" in line]
    poses = [line.split(" at ")[1].split(" (likeliest")[0] for line in looks]
    assert len(poses) == len(set(poses)) >= 2, ep.run.log  # looked elsewhere after the peak
    assert service.calls == len(looks)  # asked again after each look (closed loop)


HALL = [
    "##############################",
    "#............................#",
    "#D...........................#",
    "#............................#",
    "#.........########...........#",
    "#............................#",
    "#............................#",
    "##############################",
]


def test_a_closed_drawer_is_opened_for_its_heat_not_for_a_look_that_found_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The heat lies on a drawer behind the agent, not yet seen. The look there shows it
    closed: a look shows no drawer's inside, so the search does not end there (it used
    to, and the completer then opened drawer after drawer: ALFRED valid_seen
    PotatoSliced-Microwave-18, CreditCard-Drawer-227). The drawer then competes as a
    closed container: its heat per action (the walk, opening and closing it) wins here,
    and that search ends standing at it for the completer to open (``BOX_OPTIONS``, off
    by default)."""
    monkeypatch.setattr(executor, "BOX_OPTIONS", True)
    heat = np.zeros((8, 30), dtype=np.float32)
    heat[2, 1] = 1.0  # on the drawer
    ep, _ = _episode(heat, Pose(4, 2, "E"), HALL, "Drawer|1")
    assert not ep.beliefs.instances("Drawer")
    look = ep._search_target("pick up the key chain", "KeyChain", "")
    assert look == (GridPose(4, 2, "W"), (1, 2)), look  # turn around
    ep._search_at(*look, "KeyChain")  # shows the drawer, closed: no AtClosedContainer
    assert ep.beliefs.is_open("Drawer|1") is False
    box = ep._search_target("pick up the key chain", "KeyChain", "")
    assert box is not None and box[0] == ep.box_look == GridPose(2, 2, "W"), box
    with pytest.raises(AtClosedContainer):
        ep._search_at(*box, "KeyChain")


def test_one_more_container_for_an_object_is_looked_for_briefly() -> None:
    """Every drawer seen was opened in vain for the key chain and the plan asks for one
    more: two looks for an unseen drawer, then back to the completer (a combing of the
    room for drawers took 143 actions in ALFRED valid_seen Watch-Dresser-205)."""
    ep, _ = _episode(np.ones((8, 30), dtype=np.float32), Pose(3, 2, "W"), HALL, "Drawer|1")
    assert [oid for oid, _, _ in ep.beliefs.instances("Drawer")] == ["Drawer|1"]
    ep.beliefs.note_emptied("KeyChain", "Drawer|1")
    with pytest.raises(NotFound):
        ep.reach("Drawer", "open the Drawer", "", hint="KeyChain")
    assert len([line for line in ep.run.log if "search Drawer" in line]) == 2, ep.run.log


def test_heat_on_a_drawer_under_an_open_top_is_looked_at_first(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A dresser's drawers share its cells: the heat there may be the top's, which a look
    shows. So a drawer cell that is also an open surface's counts for a look (once), and
    the look, cheaper than opening, comes first (``BOX_OPTIONS``, off by default)."""
    monkeypatch.setattr(executor, "BOX_OPTIONS", True)
    heat = np.zeros((8, 30), dtype=np.float32)
    heat[2, 1] = 1.0  # on the drawer
    ep, _ = _episode(heat, Pose(3, 2, "E"), HALL, "Drawer|1")
    ep._search_at(GridPose(3, 2, "W"), (1, 2), "KeyChain")  # the drawer seen, closed
    ep.covered[:] = False
    ep.beliefs.close_seen[:] = False  # nothing looked at up close yet
    box = ep._search_target("pick up the key chain", "KeyChain", "")
    assert box is not None and box[0] == ep.box_look, box  # a drawer alone: open it
    ep.box_look = None
    ep.beliefs.surface_cells = lambda: {(1, 2)}  # type: ignore[method-assign]
    look = ep._search_target("pick up the key chain", "KeyChain", "")
    assert look is not None and ep.box_look is None, look
    assert look[1] == (1, 2)


DRESSER_ROOM = [
    "###########",
    "#.........#",
    "#.s.....R.#",
    "#.........#",
    "#.D.......#",
    "###########",
]


def test_a_pickup_after_a_drawer_opened_in_vain_asks_again_with_one_delivered() -> None:
    """The first watch is on the dresser, the second is nowhere in sight; the completer
    sent the agent to a drawer for it, which is empty. The pickup asks again (and the
    drawer is closed on the spot) instead of taking the delivered watch for the one
    wanted and searching on with the drawer open (ALFRED valid_seen Watch-Dresser-205:
    the agent walked 25 actions back to close it after finding the watch elsewhere)."""
    state = build_state(
        from_ascii(DRESSER_ROOM), Pose(3, 2, "W"), [Placement("KeyChain", "SideTable|1")]
    )
    ex = Executor(FixedHeat(np.ones((6, 11), dtype=np.float32)), get_ablation("full"))  # type: ignore[arg-type]
    ep = Episode(
        ex, GridHomeBody(state), "Put two key chains on the dresser.", [], NO_OBSERVER, None
    )

    def do(action: Action, obj: str, later: list[SubGoal] | None = None) -> bool:
        sg = SubGoal(action=action, object=ObjectClass(obj))
        ok = HANDLERS[action](ep, SubGoalJob(0, sg, later or [], ""))
        if ok:
            ep.run.subgoals_done.append(ep._where_done(sg))
        return ok

    assert do(Action.PICKUP, "KeyChain")
    assert do(Action.GOTO, "Dresser")
    assert do(Action.PUT, "Dresser")
    assert do(Action.GOTO, "Drawer")  # walked on: the first key chain is delivered
    assert ep.delivered()
    pickup = SubGoal(action=Action.PICKUP, object=ObjectClass.KeyChain)
    assert do(Action.OPEN, "Drawer", [pickup])
    assert ep.beliefs.emptied_for("KeyChain")
    with pytest.raises(NotFound, match="not in Drawer"):
        do(Action.PICKUP, "KeyChain")


def test_in_view_is_the_transpose_of_view_gain() -> None:
    """A cell is in view of some pose exactly when a heat there is some pose's gain."""
    from thinkbot.agent.navigation import in_view, view_gain

    rng = np.random.default_rng(7)
    blocked = rng.random((9, 11)) < 0.3
    poses = (rng.random((4, 9, 11)) < 0.05) & ~blocked[None]
    shown = in_view(poses, blocked, 4)
    assert shown.any() and not shown.all()
    assert (view_gain((~shown).astype(np.float64), blocked, 4)[poses] == 0).all()
    for y, x in zip(*np.nonzero(shown), strict=True):
        one = np.zeros(blocked.shape)
        one[y, x] = 1.0
        assert view_gain(one, blocked, 4)[poses].max() > 0


def _absent_vase_search(monkeypatch: pytest.MonkeyPatch, miss_stop: float) -> list[str]:
    """Searches the hall for a vase it does not hold; the heat lies all over it."""
    monkeypatch.setattr(executor, "MISS_STOP", miss_stop)
    heat = np.ones((8, 30), dtype=np.float32)
    ep, _ = _episode(heat, Pose(3, 2, "E"), HALL, "Drawer|1")
    with pytest.raises(NotFound) as raised:
        ep.reach("Vase", "pick up the vase", "")
    ep.note(f"not found: {raised.value}")
    return ep.run.log


def test_a_search_gives_up_once_its_looks_showed_the_likely_places(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The looks showed most of the heat any look could show and no vase: the room most
    likely has none, so the search ends (``MISS_STOP``) where it used to spend every look
    (ALFRED valid_seen, full row: 27% of all steps went into searches for a class the
    room lacks)."""
    log = _absent_vase_search(monkeypatch, 0.3)
    looks = [line for line in log if "search Vase" in line]
    assert "of the heat left" in looks[0], looks
    assert "its likely places looked at" in log[-1], log
    assert len(looks) < executor.MAX_LOOKS
    unbounded = _absent_vase_search(monkeypatch, 0.0)
    assert len([line for line in unbounded if "search Vase" in line]) > len(looks), unbounded


LAMP_ROOM = [
    "###################",
    "#.................#",
    "#.L...............#",
    "#...............s.#",
    "###################",
]


@pytest.mark.parametrize("watched", [True, False])
def test_another_kind_the_words_may_mean_coming_into_view_asks_again(
    monkeypatch: pytest.MonkeyPatch, watched: bool
) -> None:
    """Go to "the lamp": the completer guessed a desk lamp, which the room lacks; the
    floor lamp behind the agent comes into view on the first look, and that is what the
    words meant, so the walk stops and the completer is asked again (ALFRED valid_seen
    CreditCard-None-FloorLamp-227 walked 64 steps past a floor lamp in view)."""
    from thinkbot.agent import subgoal_handlers
    from thinkbot.agent.subgoal_handlers import Surprise

    monkeypatch.setattr(subgoal_handlers, "ALTERNATIVES_WATCHED", watched)
    heat = np.zeros((5, 19), dtype=np.float32)
    heat[1:4, 1:4] = 1.0  # behind the agent, around the floor lamp
    ep, _ = _episode(heat, Pose(8, 2, "E"), LAMP_ROOM, "SideTable|1")
    assert not ep.beliefs.instances("FloorLamp")
    sg = SubGoal(action=Action.GOTO, object=ObjectClass.DeskLamp)
    job = SubGoalJob(0, sg, [], "Turn around and go to the lamp in the corner.")
    if watched:
        with pytest.raises(Surprise, match="FloorLamp came into view"):
            HANDLERS[Action.GOTO](ep, job)
    else:
        with pytest.raises(NotFound):
            HANDLERS[Action.GOTO](ep, job)
    assert ep.beliefs.instances("FloorLamp")


def test_named_alternatives_follow_the_phrase_that_names_the_class() -> None:
    from thinkbot.agent.subgoal_handlers import named_alternatives

    assert named_alternatives("DeskLamp", "go to the lamp in the corner") == ["FloorLamp"]
    assert named_alternatives("DiningTable", "walk to face small table") == [
        "SideTable",
        "CoffeeTable",
    ]
    assert named_alternatives("Fridge", "go to the lamp") == []  # not what the words name


def test_no_look_covering_any_heat_leaves_nowhere_to_search(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """When no reachable look covers any heat left, the search ends there: walking to
    the likeliest cells instead (the old fallback) found 1 object in 559 such searches on
    ALFRED valid_seen and cost 6,458 steps."""
    heat = np.zeros((7, 19), dtype=np.float32)
    heat[1:6, 14:17] = 1.0
    ep, _ = _episode(heat, Pose(6, 3, "E"))
    assert ep._search_target("pick up the key chain", "KeyChain", "") is not None
    monkeypatch.setattr(type(ep), "_best_look", lambda *args: None)
    assert ep._search_target("pick up the key chain", "KeyChain", "") is None


def test_heat_on_a_closed_container_counts_as_still_to_be_checked() -> None:
    """A third of the heat lies on a drawer seen closed ahead of the agent, the rest on
    the floor behind it. The look there (turning around) shows none of the drawer's
    inside, so its share is of all that is still to check, the drawer's heat included
    (0.49 here; 0.65 with the drawer left out), and looks elsewhere do not rule the object
    out before the drawer is opened (leaving it out cost GridHome valid_seen hard 2 of its
    200 episodes in a first version of the rule: 94.0 against 95.0 SR)."""
    heat = np.zeros((8, 30), dtype=np.float32)
    heat[2, 1] = 0.5  # on the drawer
    heat[1:4, 5:7] = 0.15  # on the floor behind the agent
    ep, _ = _episode(heat, Pose(3, 2, "W"), HALL, "Drawer|1")
    assert ep.beliefs.is_open("Drawer|1") is False
    target = ep._search_target("pick up the key chain", "KeyChain", "")
    assert target is not None and target[0] == GridPose(3, 2, "E"), target
    assert ep.look_share is not None and 0.3 < ep.look_share < 0.55, ep.look_share
