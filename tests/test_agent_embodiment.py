"""The executor reaches the world only through the embodiment protocol.

- (which agent modules may import the simulator: tests/test_package_imports.py's ONLY_FROM);
- GridHome's adapter reports what a camera sees and nothing hidden;
- the executor's limits are ALFRED's, as GridHome enforces them;
- the executor drives a scripted robot written here from the protocol alone;
- the beliefs learn what the agent's own actions did (hot, cold, clean; open, closed).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.beliefs import Beliefs
from thinkbot.agent.embodiment import (
    ALFRED_MAX_ACTIONS,
    ALFRED_MAX_FAILURES,
    ActionResult,
    BodySpec,
    CellKind,
    Observation,
    SeenCell,
    SeenObject,
)
from thinkbot.agent.executor import Executor
from thinkbot.agent.gridhome import GridHomeBody
from thinkbot.agent.navigation import DELTAS, HEADINGS, GridPose
from thinkbot.client import ThinkBotClient
from thinkbot.sim.dynamics import MAX_FAILURES, MAX_STEPS
from thinkbot.sim.perception import observe
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose


def test_limits_are_the_ones_gridhome_enforces() -> None:
    assert (ALFRED_MAX_ACTIONS, ALFRED_MAX_FAILURES) == (MAX_STEPS, MAX_FAILURES)


def test_gridhome_reports_what_is_seen_and_nothing_hidden() -> None:
    scene = from_ascii(["#######", "#CC..F#", "#.....#", "#.....#", "#######"])
    state = build_state(scene, Pose(3, 3, "N"), [Placement("Apple", "CounterTop|1")])
    body = GridHomeBody(state)
    obs = body.observe()
    raw = observe(state)
    assert {o.id for o in obs.objects} == {o.id for o in raw.objects}
    assert [(c.x, c.y, c.kind) for c in obs.cells] == [(c.x, c.y, c.kind) for c in raw.cells]
    hidden = {"is_hot", "is_cold", "is_clean"}
    assert not hidden & set(SeenObject.__slots__), "a camera does not see hot, cold or clean"
    fridge = next(o for o in obs.objects if o.cls == "Fridge")
    apple = next(o for o in obs.objects if o.cls == "Apple")
    assert fridge.is_open is False and apple.is_open is None  # only what can open says so
    assert body.act("OpenObject", "Fridge|1").success
    assert next(o for o in body.observe().objects if o.id == "Fridge|1").is_open is True
    again = body.act("OpenObject", "Fridge|1")
    assert not again.success and "already open" in again.reason


# -- a robot that is not GridHome -----------------------------------------------------------

ROOM = [
    "#########",
    "#CC...TT#",
    "#.......#",
    "#.......#",
    "#.......#",
    "#########",
]
FIXTURES = {"C": ("CounterTop|1", "CounterTop"), "T": ("DiningTable|1", "DiningTable")}
TURNS = {"RotateLeft": -1, "RotateRight": 1}


class ScriptedRobot:
    """A fake for this test: a scripted robot in a room drawn above, written here from the
    protocol alone (no simulator), to show that the embodiment protocol is all the executor
    needs. Its camera sees a 90 degree cone out to 6 cells, small things within 4; it acts
    on what it sees within 2 cells. One apple lies on the counter."""

    def __init__(self) -> None:
        self.x, self.y, self.heading = 4, 4, "N"
        self.apple: tuple[int, int] | None = (2, 1)  # None: in the gripper
        self.apple_on: str | None = "CounterTop|1"
        self.spec = BodySpec(9, 6, reach_cells=2, close_range_cells=4, room="Kitchen")
        self.log: list[str] = []

    def _cell(self, x: int, y: int) -> SeenCell:
        ch = ROOM[y][x]
        if ch == "#":
            return SeenCell(x, y, CellKind.WALL)
        if ch in FIXTURES:
            oid, cls = FIXTURES[ch]
            return SeenCell(x, y, CellKind.FIXTURE, cls, oid)
        return SeenCell(x, y, CellKind.FLOOR)

    def view_from(self, pose: GridPose) -> dict[tuple[int, int], int]:
        fx, fy = DELTAS[pose.heading]
        view = {}
        for y, row in enumerate(ROOM):
            for x in range(len(row)):
                dx, dy = x - pose.x, y - pose.y
                forward, lateral = dx * fx + dy * fy, abs(dx * fy - dy * fx)
                if forward >= 1 and lateral <= forward and dx * dx + dy * dy <= 36:
                    view[(x, y)] = dx * dx + dy * dy
        return view

    def observe(self) -> Observation:
        pose = GridPose(self.x, self.y, self.heading)
        view = self.view_from(pose)
        cells = tuple(self._cell(x, y) for x, y in view)
        nearest: dict[str, tuple[int, tuple[int, int]]] = {}
        for c in cells:
            if c.object_id is not None:
                d2 = view[(c.x, c.y)]
                if c.object_id not in nearest or d2 < nearest[c.object_id][0]:
                    nearest[c.object_id] = (d2, (c.x, c.y))
        objects = [
            SeenObject(oid, oid.split("|")[0], cell[0], cell[1])
            for oid, (_, cell) in nearest.items()
        ]
        if self.apple is not None and view.get(self.apple, 99) <= 16:
            objects.append(SeenObject("Apple|1", "Apple", *self.apple, parent=self.apple_on))
        held = "Apple|1" if self.apple is None else None
        return Observation(pose, cells, tuple(objects), held, "Apple" if held else None)

    def _in_reach(self, object_id: str) -> bool:
        view = self.view_from(GridPose(self.x, self.y, self.heading))
        if object_id == "Apple|1":
            cells = [] if self.apple is None else [self.apple]
        else:
            cells = [(x, y) for y, row in enumerate(ROOM) for x, ch in enumerate(row)
                     if ch in FIXTURES and FIXTURES[ch][0] == object_id]  # fmt: skip
        return any(view.get(c, 99) <= 4 for c in cells)

    def act(self, kind: str, object_id: str | None = None) -> ActionResult:
        self.log.append(f"{kind} {object_id or ''}".strip())
        if kind == "MoveAhead":
            dx, dy = DELTAS[self.heading]
            if ROOM[self.y + dy][self.x + dx] != ".":
                return ActionResult(False, "bumper pressed")
            self.x, self.y = self.x + dx, self.y + dy
            return ActionResult(True)
        if kind in TURNS:
            self.heading = HEADINGS[(HEADINGS.index(self.heading) + TURNS[kind]) % 4]
            return ActionResult(True)
        if object_id is None or not self._in_reach(object_id):
            return ActionResult(False, f"{object_id} is out of reach")
        if kind == "PickupObject" and object_id == "Apple|1" and self.apple is not None:
            self.apple, self.apple_on = None, None
            return ActionResult(True)
        if kind == "PutObject" and self.apple is None and object_id in ("DiningTable|1",):
            view = self.view_from(GridPose(self.x, self.y, self.heading))
            self.apple = min((c for c in view if ROOM[c[1]][c[0]] == "T"), key=view.__getitem__)
            self.apple_on = object_id
            return ActionResult(True)
        return ActionResult(False, f"the gripper cannot {kind} {object_id}")

    def world_record(self) -> object:
        return None


def test_the_executor_drives_a_robot_through_the_protocol_alone(
    make_client: Callable[..., Any],
) -> None:
    robot = ScriptedRobot()
    with ThinkBotClient(http_client=make_client()) as client:
        run = Executor(client, get_ablation("full")).execute(
            robot,
            "Put an apple on the table.",
            [
                "Go to the counter.",
                "Pick up the apple.",
                "Go to the table.",
                "Put the apple on the table.",
            ],
        )
    assert robot.apple_on == "DiningTable|1", (robot.log, run.log)
    done = [(s.action.value, s.object.value) for s in run.subgoals_done]
    assert ("PickupObject", "Apple") in done and ("PutObject", "Apple") in done, done
    assert run.path_len == len(robot.log) and run.failed_actions == 0, run.log


def test_beliefs_learn_what_the_agents_own_actions_did() -> None:
    """No camera sees hot, cold or clean: the beliefs know them from the appliances the
    agent ran with the thing inside, and open or closed from what it saw and did."""
    beliefs = Beliefs(BodySpec(8, 8, reach_cells=2, close_range_cells=4))
    ok, failed = ActionResult(True), ActionResult(False, "out of reach")
    fixtures = (
        SeenObject("Microwave|1", "Microwave", 1, 1, is_open=True, is_on=False),
        SeenObject("SinkBasin|1", "SinkBasin", 3, 1),
        SeenObject("Faucet|1", "Faucet", 3, 1, parent="SinkBasin|1", is_on=False),
        SeenObject("Fridge|1", "Fridge", 5, 1, is_open=False),
    )
    pose = GridPose(3, 3, "N")
    cells = (SeenCell(5, 1, CellKind.FIXTURE, "Fridge", "Fridge|1"),)

    def holding(oid: str | None, *seen: SeenObject) -> None:
        ids = {o.id for o in seen}
        objects = tuple(o for o in fixtures if o.id not in ids) + seen
        beliefs.take_in(Observation(pose, cells, objects, oid, oid and oid.split("|")[0]))

    holding("Apple|1")
    assert beliefs.closed_containers_at((5, 1)) == [("Fridge|1", "Fridge")]
    beliefs.learn_from("PutObject", "Microwave|1", ok)
    holding(None, SeenObject("Apple|1", "Apple", 1, 1, parent="Microwave|1"))
    beliefs.learn_from("CloseObject", "Microwave|1", ok)
    assert beliefs.is_open("Microwave|1") is False and beliefs.hidden("Apple|1")
    assert beliefs.condition("Apple|1") == (False, False, False)
    beliefs.learn_from("ToggleObjectOn", "Microwave|1", failed)  # a failure teaches nothing
    assert beliefs.condition("Apple|1") == (False, False, False)
    beliefs.learn_from("ToggleObjectOn", "Microwave|1", ok)
    assert beliefs.condition("Apple|1") == (True, False, False)

    holding("Mug|1")
    beliefs.learn_from("PutObject", "SinkBasin|1", ok)
    beliefs.learn_from("ToggleObjectOn", "Faucet|1", ok)  # the faucet runs into its basin
    assert beliefs.condition("Mug|1") == (False, False, True)
    running = SeenObject("Faucet|1", "Faucet", 3, 1, parent="SinkBasin|1", is_on=True)
    holding("Cup|1", running)  # the camera now sees the water run
    assert beliefs.is_on("Faucet|1")
    beliefs.learn_from("PutObject", "SinkBasin|1", ok)  # into running water: washed at once
    assert beliefs.condition("Cup|1") == (False, False, True)


def test_beliefs_keep_where_the_agent_looked_from_close_range() -> None:
    """Small things show only up close: ``close_seen`` holds the cells seen within the
    body's close range, and ``closed_containers`` the shut boxes that may still hide one
    (``surface_cells``: what lies on an open receptacle shows)."""
    beliefs = Beliefs(BodySpec(10, 3, reach_cells=2, close_range_cells=3))
    cells = (
        *(SeenCell(x, 1, CellKind.FLOOR) for x in range(1, 9)),
        SeenCell(9, 1, CellKind.FIXTURE, "Fridge", "Fridge|1"),
    )
    fridge = SeenObject("Fridge|1", "Fridge", 9, 1, is_open=False)
    beliefs.take_in(Observation(GridPose(0, 1, "E"), cells, (fridge,)))
    assert beliefs.close_seen[1].tolist() == [False, True, True, True] + [False] * 6
    assert beliefs.map.explored[1, 1:].all()  # the map has them all, near or far
    assert beliefs.closed_containers() == [("Fridge|1", "Fridge")]
    assert beliefs.known_cells("Fridge|1") == [(9, 1)]
    assert beliefs.surface_cells() == set()  # the fridge is shut
    beliefs.take_in(Observation(GridPose(6, 1, "E"), cells[5:], (fridge,)))
    assert beliefs.close_seen[1].tolist() == [False] + [True] * 3 + [False, False] + [True] * 4


def test_beliefs_know_which_instance_went_through_the_chain() -> None:
    """The faucet washes every egg in the basin, but the one the agent put there is the
    chain's (``chained``): the other eggs were just near."""
    beliefs = Beliefs(BodySpec(8, 8, reach_cells=2, close_range_cells=4))
    ok = ActionResult(True)
    pose = GridPose(3, 3, "N")
    sink = (
        SeenObject("SinkBasin|1", "SinkBasin", 3, 1),
        SeenObject("Faucet|1", "Faucet", 3, 1, parent="SinkBasin|1", is_on=False),
        SeenObject("Egg|2", "Egg", 3, 1, parent="SinkBasin|1"),
        SeenObject("Egg|3", "Egg", 4, 1, parent="SinkBasin|1"),
    )
    beliefs.take_in(Observation(pose, (), sink, "Egg|1", "Egg"))
    beliefs.learn_from("PutObject", "SinkBasin|1", ok)
    beliefs.record_put("Egg|1", beliefs.condition("Egg|1"))
    put = SeenObject("Egg|1", "Egg", 3, 1, parent="SinkBasin|1")
    beliefs.take_in(Observation(pose, (), (*sink, put)))
    assert beliefs.chained("Egg") is None  # in the sink, not yet washed
    beliefs.learn_from("ToggleObjectOn", "Faucet|1", ok)
    assert all(beliefs.condition(f"Egg|{i}")[2] for i in (1, 2, 3))  # all washed
    assert beliefs.chained("Egg") == "Egg|1"
    assert beliefs.parent_of("Egg|1") == "SinkBasin|1"

    beliefs.take_in(Observation(pose, (), (*sink, put), "Knife|1", "Knife"))
    beliefs.learn_from("SliceObject", "Egg|3", ok)  # slicing is a chain of its own
    assert beliefs.chained("Egg") == "Egg|3"
