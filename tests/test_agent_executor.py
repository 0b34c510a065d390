"""The executor solves scripted scenes through the real service, in process.

Each scene hides what the sparse instruction needs behind a step nobody says: a mug in
a closed fridge, a key chain in one of several closed drawers, an apple to heat in a
closed microwave. The loop must recover the missing steps (/complete), find the
objects (/localize or the map) and act; goal conditions come from GridHome's tasks.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from thinkbot.agent.ablations import Ablation, get_ablation
from thinkbot.agent.executor import Executor
from thinkbot.agent.gridhome import execute_in_gridhome, run_in_gridhome
from thinkbot.cli.service_runner import in_process
from thinkbot.client import ThinkBotClient
from thinkbot.client.schema import (
    Action,
    CompleteOptions,
    CompleterBackend,
    CompleteRequest,
    CompleteResponse,
    LocalizeRequest,
    LocalizeResponse,
    ObjectClass,
    SubGoal,
)
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.tasks import TaskSpec, goal_satisfied
from thinkbot.sim.world import Pose, State

KITCHEN = [
    "#############",
    "#CCCC....FF.#",
    "#.........FF#",
    "#...........#",
    "#...TT......#",
    "#...TT......#",
    "#...........#",
    "#dd.DD.M....#",
    "#############",
]


@pytest.fixture(scope="module")
def client() -> Iterator[ThinkBotClient]:
    with in_process() as c:
        answer = c.complete(
            CompleteRequest(
                task="Put a mug on the table.",
                options=CompleteOptions(backend=CompleterBackend.KNOWLEDGE),
            )
        )
        if answer.backend != CompleterBackend.KNOWLEDGE.value:
            pytest.skip(f"the service answers knowledge requests with {answer.backend!r} so far")
        yield c


def _in(rows: list[str], pose: Pose, *placements: Placement) -> State:
    """A state in the kitchen drawn by ``rows``, with the agent at ``pose``."""
    return build_state(from_ascii(rows), pose, list(placements))


def _run(
    client: ThinkBotClient,
    ablation: Ablation,
    state: State,
    goal: str,
    steps: list[str],
    task: TaskSpec,
):  # type: ignore[no-untyped-def]
    run = run_in_gridhome(Executor(client, ablation), state, task, goal, steps)
    return run


# A mug in the closed fridge; nobody says to open it.
MUG_STEPS = ["Walk to the fridge.", "Take the mug.", "Go to the table.", "Put the mug on the table"]
MUG_TASK = TaskSpec("pick_and_place_simple", "Mug", "DiningTable")


def _mug_in_the_fridge() -> State:
    return _in(KITCHEN, Pose(6, 5, "W"), Placement("Mug", "Fridge|1"))


def test_mug_in_a_closed_fridge(client: ThinkBotClient) -> None:
    state, steps, task = _mug_in_the_fridge(), MUG_STEPS, MUG_TASK
    run = _run(client, get_ablation("gt-location"), state, "Put a mug on the table.", steps, task)
    assert run.success, run.log
    opened = [s for s in run.subgoals_done if s.action.value == "OpenObject"]
    assert opened and opened[0].object.value == "Fridge" and opened[0].recovered
    assert run.complete_calls >= 4


def test_literal_completer_cannot_open_the_fridge(client: ThinkBotClient) -> None:
    state, steps, task = _mug_in_the_fridge(), MUG_STEPS, MUG_TASK
    run = _run(client, get_ablation("no-completer"), state, "Put a mug on the table.", steps, task)
    assert not run.success
    assert not any(s.action.value == "OpenObject" for s in run.subgoals_done)


def test_key_chain_in_one_of_several_drawers(client: ThinkBotClient) -> None:
    state = _in(KITCHEN, Pose(6, 4, "W"), Placement("KeyChain", "Drawer|2"))
    task = TaskSpec("pick_and_place_simple", "KeyChain", "DiningTable")
    steps = [
        "Go to the drawers.",
        "Take the keys out of the drawer.",
        "Turn to the table.",
        "Put the keys on the table.",
    ]
    run = _run(client, get_ablation("full"), state, "Put the keys on the table.", steps, task)
    assert run.success, run.log
    assert run.localize_calls + run.complete_calls > 4


def test_microwave_heat_chain(client: ThinkBotClient) -> None:
    state = _in(KITCHEN, Pose(8, 3, "N"), Placement("Apple", "CounterTop|1"))
    task = TaskSpec("pick_heat_then_place_in_recep", "Apple", "DiningTable")
    steps = [
        "Go to the counter.",
        "Pick up the apple.",
        "Go to the microwave.",
        "Heat the apple in the microwave.",
        "Go to the table.",
        "Put the apple on the table.",
    ]
    run = _run(client, get_ablation("full"), state, "Put a hot apple on the table.", steps, task)
    assert run.success, run.log
    actions = [(s.action.value, s.object.value) for s in run.subgoals_done]
    for needed in (
        ("OpenObject", "Microwave"),
        ("ToggleObjectOn", "Microwave"),
        ("ToggleObjectOff", "Microwave"),
        ("PutObject", "Apple"),
    ):
        assert needed in actions, actions


def test_done_subgoals_carry_the_instance_cells(client: ThinkBotClient) -> None:
    """Open/Close/Pickup/Put are reported at the cell of the instance acted on, so the
    completer can reason per container (opened empty) and per object (delivered)."""
    state, steps = _mug_in_the_fridge(), MUG_STEPS
    ex = Executor(client, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put a mug on the table.", steps)
    fridge = set(final.cells_of("Fridge|1"))
    by_action = {s.action.value: s for s in run.subgoals_done}
    for name in ("OpenObject", "CloseObject"):
        pos = by_action[name].position
        assert pos is not None and (pos.x, pos.y) in fridge, run.subgoals_done
    put = by_action["PutObject"].position
    assert put is not None and (put.x, put.y) in set(final.cells_of("Mug|1")), run.subgoals_done


def test_searches_the_room_once_the_likely_drawers_are_empty(client: ThinkBotClient) -> None:
    """A disc hidden where the completer does not guess (GridHome valid_seen 3, hard): the
    drawer it guesses is opened empty, the completer then asks for a plain pickup, and the
    executor searches the room for it instead of refusing the pickup. Where the search looks
    first is the heat's choice: the other drawer with the weights of 2026-12-13, a box's lid
    with those of 2026-12-25 (the disc is in a third drawer)."""
    from thinkbot.agent.episodes import gridhome_episodes
    from thinkbot.agent.evaluation import run_episode

    ep = next(gridhome_episodes("valid_seen", 1, hard=True, start=3))
    record = run_episode(Executor(client, get_ablation("full")), ep)
    run = record.run
    opened = [s.object.value for s in run.subgoals_done if s.action.value == "OpenObject"]
    assert opened[0] == "Drawer", run.log
    log = [line.split("] ", 1)[1] for line in run.log]
    empty = log.index("not found: CD is not in Drawer|1")
    assert log[empty + 1] == "complete step 1: PickupObject CD", run.log
    assert log[empty + 2].startswith("search CD at "), run.log
    assert record.success, run.log


SINK_KITCHEN = [
    "#############",
    "#CCCC..SS.FF#",
    "#.........FF#",
    "#...........#",
    "#...TT......#",
    "#...TT......#",
    "#...........#",
    "#KK..KK..KK.#",
    "#############",
]


def _two_to_place(cls: str, first: str, second: str, receptacle: str) -> tuple[State, TaskSpec]:
    """A pick-two task in the sink kitchen: a ``cls`` in ``first``, another in ``second``."""
    state = _in(SINK_KITCHEN, Pose(6, 3, "N"), Placement(cls, first), Placement(cls, second))
    return state, TaskSpec("pick_two_obj_and_place", cls, receptacle)


def test_a_search_that_ends_at_a_closed_cabinet_hands_it_to_the_completer(
    client: ThinkBotClient,
) -> None:
    """The oracle points into the cabinet the mug is in; the executor stands at it and
    reports it (a recovered GotoLocation at its cell) rather than opening it on its own;
    the completer then opens that very cabinet."""
    state = _in(SINK_KITCHEN, Pose(6, 3, "N"), Placement("Mug", "Cabinet|3"))
    steps = ["Find a mug.", "Take the mug.", "Go to the table.", "Put the mug on the table."]
    ex = Executor(client, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put a mug on the table.", steps)
    cabinet = set(final.cells_of("Cabinet|3"))
    done = run.subgoals_done
    reported = [
        i
        for i, s in enumerate(done)
        if s.action.value == "GotoLocation"
        and s.recovered
        and s.position is not None
        and (s.position.x, s.position.y) in cabinet
    ]
    assert reported, run.log
    opened_after = [
        s
        for s in done[reported[0] :]
        if s.action.value == "OpenObject"
        and s.position is not None
        and (s.position.x, s.position.y) in cabinet
    ]
    assert opened_after, run.log
    assert any("closed container" in line for line in run.log), run.log
    held_mug = [s for s in done if s.action.value == "PickupObject" and s.object.value == "Mug"]
    assert held_mug and final.obj("Mug|1").parent == "DiningTable|1", run.log


def test_pick_two_does_not_take_the_first_one_back_out_of_the_sink(
    client: ThinkBotClient,
) -> None:
    """The first apple goes into the sink (a basin with a faucet, which changes what is
    washed in it); walking on for the second must not fetch the first one again."""
    state, task = _two_to_place("Apple", "CounterTop|1", "DiningTable|1", "SinkBasin")
    steps = [
        "Go to the counter.",
        "Pick up the apple.",
        "Go to the sink.",
        "Put the apple in the sink.",
        "Go to the table.",
        "Pick up the apple.",
        "Go to the sink.",
        "Put the apple in the sink.",
    ]
    run = _run(
        client, get_ablation("gt-location"), state, "Put two apples in the sink.", steps, task
    )
    assert run.success, run.log
    picked = [s for s in run.subgoals_done if s.action.value == "PickupObject"]
    assert len(picked) == 2 and picked[0].position != picked[1].position, run.log


def test_a_closed_box_is_opened_to_put_into_it(client: ThinkBotClient) -> None:
    state = _in(
        SINK_KITCHEN,
        Pose(6, 3, "N"),
        Placement("Box", "DiningTable|1"),
        Placement("Pen", "CounterTop|1"),
    )
    steps = ["Go to the counter.", "Pick up the pen.", "Go to the box.", "Put the pen in the box."]
    final, run = execute_in_gridhome(
        Executor(client, get_ablation("gt-location")), state, "Put a pen in the box.", steps
    )
    assert final.obj("Pen|1").parent == "Box|1", run.log
    opened = [s for s in run.subgoals_done if s.action.value == "OpenObject"]
    assert opened and opened[0].object.value == "Box" and opened[0].recovered, run.log
    assert run.failed_actions == 0, run.log


class _Scripted:
    """The real service, except that /complete answers some steps with the plan given
    here (every ask, or only the first one): a completer, an LLM's say, whose plan
    leaves something out."""

    def __init__(
        self,
        service: ThinkBotClient,
        plans: dict[int, list[SubGoal]],
        first_ask_only: dict[int, list[SubGoal]],
    ) -> None:
        self.service = service
        self.plans = plans
        self.first_ask_only = dict(first_ask_only)

    def complete(self, request: CompleteRequest) -> CompleteResponse:
        answer = self.service.complete(request)
        step = request.current_step
        plan = self.first_ask_only.pop(step, None) or self.plans.get(step)
        return answer if plan is None else answer.model_copy(update={"subgoals": plan})

    def localize(self, request: LocalizeRequest) -> LocalizeResponse:
        return self.service.localize(request)


# The sink kitchen with a counter and a microwave where its middle and right cabinets are.
CHAIN_KITCHEN = [*SINK_KITCHEN[:7], "#KK..CCM....#", *SINK_KITCHEN[8:]]


def test_the_egg_washed_among_other_eggs_is_the_one_heated_and_delivered(
    client: ThinkBotClient,
) -> None:
    """An egg is washed in a sink that holds another egg, then heated in the microwave,
    beside which a third egg lies. The plan for taking it out forgets that the microwave
    is closed: the egg that went through the chain is not swapped for the one in reach;
    the executor stands at the microwave, reports it, and the completer opens it."""
    state = _in(
        CHAIN_KITCHEN,
        Pose(6, 5, "W"),
        Placement("Egg", "DiningTable|1"),
        Placement("Egg", "SinkBasin|1"),
        Placement("Egg", "CounterTop|2"),
    )
    steps = [
        "Pick up the egg on the table.",
        "Go to the sink.",
        "Rinse the egg in the sink.",
        "Go to the microwave.",
        "Heat the egg in the microwave.",
        "Take the egg out of the microwave.",
        "Go to the table.",
        "Put the egg on the table.",
    ]

    def sg(action: Action, obj: str, receptacle: str | None = None) -> SubGoal:
        recep = None if receptacle is None else ObjectClass(receptacle)
        return SubGoal(action=action, object=ObjectClass(obj), receptacle=recep)

    heat = [
        sg(Action.OPEN, "Microwave"),
        sg(Action.PUT, "Egg", "Microwave"),
        sg(Action.CLOSE, "Microwave"),
        sg(Action.TOGGLE_ON, "Microwave"),
        sg(Action.TOGGLE_OFF, "Microwave"),
    ]
    service = _Scripted(client, {4: heat}, first_ask_only={5: [sg(Action.PICKUP, "Egg")]})
    ex = Executor(service, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put a hot egg on the table.", steps)
    delivered = [o for o in final.objects if o.cls == "Egg" and o.parent == "DiningTable|1"]
    assert len(delivered) == 1, run.log
    egg = delivered[0]
    assert egg.is_hot and egg.is_clean, (egg, run.log)
    assert any("closed container" in line for line in run.log), run.log


def test_pick_two_puts_the_second_mug_in_the_cabinet_the_first_went_into(
    client: ThinkBotClient,
) -> None:
    """The second mug is taken out of another cabinet (the search ends at it, so the
    executor's focus moves there); it still goes into the first mug's cabinet: ALFRED
    counts both in one receptacle instance. The take-out and the put are scripted, so
    the test reads the executor's choice of instance, not the completer's plans."""
    state, task = _two_to_place("Mug", "CounterTop|1", "Cabinet|3", "Cabinet")
    to_cabinet = ["Go to the cabinet.", "Put the mug in the cabinet."]
    fetch = ["Go to the cabinet on the right.", "Take the mug out of the cabinet."]
    steps = ["Go to the counter.", "Pick up the mug.", *to_cabinet, *fetch, *to_cabinet]
    cabinet = ObjectClass("Cabinet")

    def through(cabinet_action: SubGoal) -> list[SubGoal]:
        close = SubGoal(action=Action.CLOSE, object=cabinet)
        return [SubGoal(action=Action.OPEN, object=cabinet), cabinet_action, close]

    take = through(SubGoal(action=Action.PICKUP, object=ObjectClass("Mug")))
    put = through(SubGoal(action=Action.PUT, object=ObjectClass("Mug"), receptacle=cabinet))
    service = _Scripted(client, {5: take, 7: put}, first_ask_only={})
    ex = Executor(service, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put two mugs in a cabinet.", steps)
    parents = {final.obj(m).parent for m in ("Mug|1", "Mug|2")}
    assert len(parents) == 1, (parents, run.log)
    assert goal_satisfied(final, task), run.log


LIVING_ROOM = [
    "#############",
    "#OOO....OOO.#",
    "#...........#",
    "#...........#",
    "#.....cc....#",
    "#...........#",
    "#A.........A#",
    "#...........#",
    "#############",
]


def test_pick_two_puts_both_pillows_on_one_sofa(client: ThinkBotClient) -> None:
    """Two sofas; the second pillow lies on the other one. Both end on one sofa (this
    already held through the executor's focus; it guards the destination rule)."""
    state = build_state(
        from_ascii(LIVING_ROOM, room_type="living_room"),
        Pose(6, 5, "N"),
        [Placement("Pillow", "ArmChair|1"), Placement("Pillow", "Sofa|1")],
    )
    task = TaskSpec("pick_two_obj_and_place", "Pillow", "Sofa")
    steps = [
        "Go to the armchair.",
        "Pick up the pillow.",
        "Go to the sofa on the right.",
        "Put the pillow on the sofa.",
        "Go to the other sofa.",
        "Pick up the pillow.",
        "Go back to the first sofa.",
        "Put the pillow on the sofa.",
    ]
    ex = Executor(client, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put two pillows on a sofa.", steps)
    parents = {final.obj(p).parent for p in ("Pillow|1", "Pillow|2")}
    assert len(parents) == 1, (parents, run.log)
    assert goal_satisfied(final, task), run.log


def test_pick_two_leaves_the_first_lettuce_in_the_fridge(client: ThinkBotClient) -> None:
    """Closing the fridge on the first lettuce cools it, as any put away in a fridge
    does; once the agent has walked on, that lettuce is delivered, not a chain to take
    back out (GridHome valid_seen hard 161 took it out again and put it back)."""
    state, task = _two_to_place("Lettuce", "CounterTop|1", "Cabinet|3", "Fridge")
    first = ["Go to the counter.", "Pick up the lettuce.", "Go to the fridge."]
    put = "Put the lettuce in the fridge."
    look = "Turn right and look for a head of lettuce."
    steps = [*first, put, look, "Take the lettuce.", "Go back to the fridge.", put]
    ex = Executor(client, get_ablation("gt-location"))
    final, run = execute_in_gridhome(ex, state, "Put two heads of lettuce in the fridge.", steps)
    assert goal_satisfied(final, task), run.log


class _Heard:
    """The real service; keeps every /complete request the executor sent."""

    def __init__(self, service: ThinkBotClient) -> None:
        self.service = service
        self.heard: list[tuple[CompleteRequest, CompleteResponse]] = []

    def complete(self, request: CompleteRequest) -> CompleteResponse:
        answer = self.service.complete(request)
        self.heard.append((request, answer))
        return answer

    def localize(self, request: LocalizeRequest) -> LocalizeResponse:
        return self.service.localize(request)


def test_the_night_stand_is_searched_for_not_read_as_the_dresser_in_sight(
    client: ThinkBotClient,
) -> None:
    """GridHome valid_seen 98: the key chain is taken off the dresser and goes to the side
    table ("the end table", "the night stand"), not seen yet. The walk looks for it
    rather than going back to the dresser in sight (d9251d8 put it on the dresser)."""
    from thinkbot.agent.episodes import gridhome_episodes
    from thinkbot.agent.evaluation import run_episode

    ep = next(gridhome_episodes("valid_seen", 1, start=98))
    assert ep.task.parent_target == "SideTable"  # the episode this test is about
    record = run_episode(Executor(client, get_ablation("full")), ep)
    assert record.success, record.run.log


BEDROOM = [
    "#############",
    "#RRR........#",
    "#...........#",
    "#...........#",
    "#.......ZZZ.#",
    "#.......ZZZ.#",
    "#.......ZZZ.#",
    "#dd.........#",
    "#############",
]


def test_a_night_stand_searched_for_in_vain_is_the_dresser(client: ThinkBotClient) -> None:
    """A room with no side table, where the steps call the dresser "the night stand" (as
    ALFRED's annotators do): the walk first searches for a side table; once that search
    gives up, the executor says so (``not_found``) and the completer takes the dresser."""
    state = build_state(
        from_ascii(BEDROOM, room_type="bedroom"),
        Pose(6, 3, "N"),
        [Placement("KeyChain", "Dresser|1")],
    )
    task = TaskSpec("pick_and_place_simple", "KeyChain", "Dresser")
    steps = [
        "Go to the dresser.",
        "Take the keys.",
        "Walk over to the night stand.",
        "Put the keys on the night stand.",
    ]
    service = _Heard(client)
    ex = Executor(service, get_ablation("full"))
    final, run = execute_in_gridhome(ex, state, "Put the keys on the night stand.", steps)
    assert goal_satisfied(final, task), run.log
    walks = [(r, a) for r, a in service.heard if r.current_step == 2]
    first, _ = walks[0]
    assert first.not_found == [], run.log  # no search yet: nothing known absent
    assert [(s.action, s.object) for s in walks[0][1].subgoals] == [
        (Action.GOTO, ObjectClass.SideTable)
    ]
    # The search gives up; the walk asked again with that evidence goes to the dresser
    # (not the put step, standing wherever the walk's asks ran out).
    assert any("not found: SideTable" in line for line in run.log), run.log
    again, answer = walks[1]
    assert again.not_found == [ObjectClass.SideTable], run.log
    assert [(s.action, s.object) for s in answer.subgoals] == [(Action.GOTO, ObjectClass.Dresser)]
    assert len(walks) == 2, run.log


def test_a_search_that_ends_at_a_closed_box_lifts_its_lid(client: ThinkBotClient) -> None:
    """The keys lie in a shut box on the table. A box is no container the completer opens
    (ALFRED's expert never opens one: the wire's Box is not openable), so the executor
    lifts the lid where its search ends, as it does to put into a box, instead of handing
    the box to the completer, which read it as open and sent the search back to it until
    the asks ran out (GridHome valid_seen 10, 52, 78, 190)."""
    state = _in(
        SINK_KITCHEN,
        Pose(6, 3, "N"),
        Placement("Box", "DiningTable|1"),
        Placement("KeyChain", "Box|1"),
    )
    task = TaskSpec("pick_and_place_simple", "KeyChain", "CounterTop")
    steps = ["Go to the table.", "Take the keys.", "Go to the counter.", "Put the keys down."]
    final, run = execute_in_gridhome(
        Executor(client, get_ablation("gt-location")), state, "Put the keys on the counter.", steps
    )
    assert goal_satisfied(final, task), run.log
    opened = [s for s in run.subgoals_done if s.action is Action.OPEN]
    assert [s.object.value for s in opened] == ["Box"] and opened[0].recovered, run.log
    assert not any("closed container" in line for line in run.log), run.log


def test_the_heatmaps_way_through_closed_containers_does_not_run_out_of_asks(
    client: ThinkBotClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """GridHome valid_seen hard 32: the mug is in one of many cabinets. With the search
    choosing every next container (the completer defers to it after each one opened in
    vain), each container costs a report (the search ended at it, closed) and an open in
    vain: two re-asks where the completer's own list costs one. The report's re-ask spends
    no free ask, so the asks last through the cabinets (they ran out after 12)."""
    from thinkbot.agent.episodes import gridhome_episodes
    from thinkbot.agent.evaluation import run_episode
    from thinkbot.models.completer.reasoner import hiding

    monkeypatch.setattr(hiding, "DEFER_LIMIT", 99)
    ep = next(gridhome_episodes("valid_seen", 1, hard=True, start=32))
    record = run_episode(Executor(client, get_ablation("full")), ep)
    assert record.success, record.run.log
    assert record.run.complete_calls > 12  # more asks than the bound on counted ones


# Two sinks far apart; only the far one has a tap (as in an ALFRED bathroom imported with
# the one faucet its plan used), too far to be seen from the table and the near sink.
TWO_SINK_ROOM = [
    "####################",
    "#S.................#",
    "#..................#",
    "#..................#",
    "#............TT....#",
    "#............TT....#",
    "#..................#",
    "#...............SS.#",
    "####################",
]


@pytest.mark.parametrize("ablation", ["gt-location", "full"])
def test_a_wash_runs_the_tap_that_waters_the_basin_holding_the_object(
    client: ThinkBotClient, ablation: str
) -> None:
    """The nearest sink has no tap; the soap put there is moved under the one tap there
    is before the water runs, so the soap is washed (ALFRED valid_seen
    SoapBar-None-Toilet-428: switching on the other sink's tap left the soap dirty)."""
    state = build_state(
        from_ascii(TWO_SINK_ROOM),
        Pose(15, 5, "W"),
        [Placement("Faucet", "SinkBasin|1"), Placement("SoapBar", "DiningTable|1")],
        faucets=False,
    )
    task = TaskSpec("pick_clean_then_place_in_recep", "SoapBar", "DiningTable")
    steps = [
        "Pick up the soap on the table.",
        "Go to the sink.",
        "Put the soap in the sink, turn the water on, turn the water off, and take the soap.",
        "Go to the table.",
        "Put the soap on the table.",
    ]
    final, run = execute_in_gridhome(
        Executor(client, get_ablation(ablation)), state, "Put a clean soap on the table.", steps
    )
    soap = final.obj("SoapBar|1")
    assert soap.is_clean and soap.parent == "DiningTable|1", run.log
    assert goal_satisfied(final, task), run.log


def _sg(action: Action, obj: str, receptacle: str | None = None) -> SubGoal:
    recep = None if receptacle is None else ObjectClass(receptacle)
    return SubGoal(action=action, object=ObjectClass(obj), receptacle=recep)


def _planned(
    client: ThinkBotClient,
    state: State,
    plans: dict[int, list[SubGoal]],
    goal: str,
    steps: list[str],
):  # type: ignore[no-untyped-def]
    """(final state, run) of ``steps`` whose sub-goals are ``plans`` (every ask), found
    by the oracle: the execution alone is under test."""
    ex = Executor(_Scripted(client, plans, {}), get_ablation("gt-location"))
    return execute_in_gridhome(ex, state, goal, steps)


def _in_sink_kitchen(*placements: tuple[str, str]) -> State:
    return _in(SINK_KITCHEN, Pose(6, 3, "W"), *(Placement(c, p) for c, p in placements))


def test_a_put_the_fridge_refuses_goes_into_the_cup_on_its_shelf(client: ThinkBotClient) -> None:
    """ "Put the fork in the glass in the fridge" read as a put into the fridge, which
    holds no fork: the refused put goes into the cup seen inside it (ALFRED valid_seen
    Fork-Cup-DiningTable-23: four refused puts, then the step's asks were spent)."""
    state = _in(
        SINK_KITCHEN,
        Pose(8, 3, "N"),
        Placement("Fork", "CounterTop|1"),
        Placement("Cup", "Fridge|1"),
    )
    plans = {
        0: [_sg(Action.PICKUP, "Fork")],
        1: [
            _sg(Action.GOTO, "Fridge"),
            _sg(Action.OPEN, "Fridge"),
            _sg(Action.PUT, "Fork", "Fridge"),
        ],
    }
    steps = ["Take the fork.", "Put the fork in the glass in the fridge."]
    final, run = _planned(client, state, plans, "Put a fork in a glass.", steps)
    assert final.obj("Fork|1").parent == "Cup|1", run.log
    assert run.failed_actions == 1, run.log  # the one refusal, no retries


def test_a_put_the_mug_refuses_goes_on_the_table_it_stands_on(client: ThinkBotClient) -> None:
    """ "Set the spoon down in front of the mug" read as a put into the mug, which holds
    no ladle: the refused put goes on the table the mug stands on (ALFRED valid_seen
    Ladle-None-DiningTable-27)."""
    state = _in_sink_kitchen(("Ladle", "CounterTop|1"), ("Mug", "DiningTable|1"))
    plans = {
        0: [_sg(Action.PICKUP, "Ladle")],
        1: [_sg(Action.GOTO, "Mug"), _sg(Action.PUT, "Ladle", "Mug")],
    }
    steps = ["Take the spoon.", "Set the spoon down in front of the mug."]
    final, run = _planned(client, state, plans, "Put a spoon on the table.", steps)
    assert final.obj("Ladle|1").parent == "DiningTable|1", run.log
    assert goal_satisfied(final, TaskSpec("pick_and_place_simple", "Ladle", "DiningTable"))


def test_hands_full_at_a_pickup_set_the_knife_down_where_the_slice_lies(
    client: ThinkBotClient,
) -> None:
    """The plan takes the slice with the knife still in hand ("lay the knife down on the
    table" read as a walk): the knife is set down on the table the apple lies on, the
    completer hears of it as a recovered put, and the slice is taken (ALFRED valid_seen
    TomatoSliced-None-SinkBasin-4: four "hands are full" failures)."""
    state = _in_sink_kitchen(("Knife", "CounterTop|1"), ("Apple", "DiningTable|1"))
    plans = {
        0: [_sg(Action.PICKUP, "Knife")],
        1: [_sg(Action.SLICE, "Apple")],
        2: [_sg(Action.GOTO, "DiningTable")],
        3: [_sg(Action.PICKUP, "AppleSliced")],
    }
    steps = [
        "Take the knife.",
        "Slice the apple.",
        "Lay the knife down on the table.",
        "Take a slice.",
    ]
    final, run = _planned(client, state, plans, "Slice an apple.", steps)
    assert final.holding == "Apple|1" and final.obj("Apple|1").is_sliced, run.log
    assert final.obj("Knife|1").parent == "DiningTable|1", run.log
    set_down = [s for s in run.subgoals_done if s.action is Action.PUT]
    assert [(s.object.value, s.recovered) for s in set_down] == [("Knife", True)], run.log
    assert run.failed_actions == 0, run.log


def test_a_piece_put_down_is_the_one_taken_up_again(client: ThinkBotClient) -> None:
    """The slice was put down and the agent walked on; taking a slice again takes that
    one (the body keeps a sliced whole one object), not a search of the room for
    another (ALFRED valid_seen TomatoSliced-None-Microwave-20)."""
    state = _in_sink_kitchen(("Knife", "CounterTop|1"), ("Apple", "DiningTable|1"))
    plans = {
        0: [
            _sg(Action.PICKUP, "Knife"),
            _sg(Action.SLICE, "Apple"),
            _sg(Action.PUT, "Knife", "DiningTable"),
        ],
        1: [
            _sg(Action.PICKUP, "AppleSliced"),
            _sg(Action.GOTO, "SinkBasin"),
            _sg(Action.PUT, "AppleSliced", "SinkBasin"),
        ],
        2: [_sg(Action.GOTO, "Fridge")],
        3: [_sg(Action.PICKUP, "AppleSliced")],
    }
    steps = ["Slice the apple.", "Put a slice in the sink.", "Go to the fridge.", "Take the slice."]
    final, run = _planned(client, state, plans, "Chill an apple slice.", steps)
    assert final.holding == "Apple|1", run.log
    assert not any("search Apple" in line for line in run.log), run.log


def test_an_opened_cabinet_is_looked_into_where_its_cells_lie_apart(
    client: ThinkBotClient,
) -> None:
    """An imported cabinet's cells lie apart: the one ahead, and one beside the agent
    that holds the mug. Opened from where only the cells ahead are in view, the agent
    turns toward what it has not seen before it calls the cabinet empty (ALFRED
    valid_seen Cloth-None-BathtubBasin-405: five cabinets opened in vain)."""
    from thinkbot.sim.world import Fixture, Scene

    drawn = from_ascii(
        [
            "#########",
            "#.......#",
            "#.......#",
            "#K......#",
            "#.......#",
            "#..K.K..#",
            "#########",
        ]
    )
    cells = tuple(sorted(c for f in drawn.fixtures for c in f.cells))
    scene = Scene(
        drawn.scene_id, drawn.room_type, drawn.width, drawn.height, drawn.walls,
        (Fixture("Cabinet|1", "Cabinet", cells),),
    )  # fmt: skip
    state = build_state(scene, Pose(4, 3, "S"), [Placement("Mug", "Cabinet|1", cell=(1, 3))])
    plans = {
        0: [_sg(Action.OPEN, "Cabinet"), _sg(Action.PICKUP, "Mug"), _sg(Action.CLOSE, "Cabinet")]
    }
    steps = ["Open the cabinet and take the mug."]
    final, run = _planned(client, state, plans, "Take the mug.", steps)
    assert final.holding == "Mug|1", run.log
    assert not any("not found" in line for line in run.log), run.log
