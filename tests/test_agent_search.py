"""The look policy over a heatmap: where a search for an unseen object looks next.

A stub localizer answers a fixed heatmap, so each test pins what the policy does with it:
turn around in place when the heat lies right behind, walk to a far likely place when the
heat there outweighs the walk, and never try the same look again after it showed nothing.
"""

from __future__ import annotations

import numpy as np

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.executor import Episode, Executor
from thinkbot.agent.gridhome import GridHomeBody
from thinkbot.agent.navigation import GridPose
from thinkbot.agent.trace import NO_OBSERVER
from thinkbot.client.maps import encode_heatmap
from thinkbot.client.schema import (
    CompleteRequest,
    CompleteResponse,
    LocalizeRequest,
    LocalizeResponse,
    ScoredCell,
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


def _episode(heat: np.ndarray, pose: Pose) -> tuple[Episode, FixedHeat]:
    state = build_state(from_ascii(ROOM), pose, [Placement("KeyChain", "SideTable|1")])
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
