"""The task sentence as the goal: its parse, and the chain a goal state needs recovered
before the put (the README's chilled-mug example is read from the README itself)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.subgoals import Step, cool_chain, done_subgoals, observed_at, triples
from thinkbot.client.schema import CompleteRequest, ObjectClass, SubGoal
from thinkbot.models.completer.goal import Goal, GoalState
from thinkbot.models.completer.knowledge import KnowledgeCompleter

C = ObjectClass
README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize(
    ("task", "obj", "states", "destination"),
    [
        ("Put a chilled mug on the dining table.", C.Mug, {GoalState.COOLED}, C.DiningTable),
        ("Chill a mug and put it on the table.", C.Mug, {GoalState.COOLED}, C.DiningTable),
        (
            "Place a cold, clean tomato on the counter.",
            C.Tomato,
            {GoalState.COOLED, GoalState.CLEANED},
            C.CounterTop,
        ),
        (
            "Put a knife and a microwaved apple slice in the sink.",
            C.Apple,
            {GoalState.HEATED, GoalState.SLICED},
            C.SinkBasin,
        ),
        # Names are not states: a microwave oven table, cleaning spray, the water tank.
        ("Place a knife on the microwave oven table.", C.Knife, set(), C.DiningTable),
        ("Put a cleaning spray on the toilet's water tank.", C.SprayBottle, set(), C.Toilet),
        (
            "Fill the mug with water and put it in the coffee maker.",
            C.Mug,
            {GoalState.CLEANED},
            C.CoffeeMachine,
        ),
        ("Examine a book under the lamp.", C.Book, {GoalState.LIT}, None),
    ],
)
def test_goal_parse(
    task: str, obj: ObjectClass, states: set[GoalState], destination: ObjectClass | None
) -> None:
    goal = Goal.of(task)
    assert goal.obj is not None and goal.obj[0] is obj
    assert goal.states == states
    assert (goal.destination[0] if goal.destination else None) is destination


def test_goal_count_and_vessel() -> None:
    assert Goal.of("Put two pillows on the sofa.").count == 2
    goal = Goal.of("Put a pan with a spoon in it in the sink.")
    assert goal.obj is not None and goal.obj[0] is C.Spoon
    assert goal.vessel is not None and goal.vessel[0] is C.Pan


def _readme_request() -> dict[str, object]:
    body = re.search(
        r"/complete -H 'content-type: application/json' -d '(\{.*?\})'", README.read_text(), re.S
    )
    assert body is not None, "README has no /complete example"
    return json.loads(body.group(1))


def test_readme_chilled_mug_recovers_the_fridge_chain_before_the_put() -> None:
    request = CompleteRequest.model_validate(_readme_request())
    assert "chilled" in request.task and request.current_step == 1
    answer = KnowledgeCompleter().answer(request)
    assert triples(answer.subgoals) == [
        ("GotoLocation", "Fridge", None),
        *cool_chain("Mug"),
        ("GotoLocation", "DiningTable", None),
        ("PutObject", "Mug", "DiningTable"),
    ]
    assert [sg.recovered for sg in answer.subgoals] == [True] * 8 + [False]
    assert "The task wants the Mug cooled" in answer.thought_chain
    # The README shows this very answer: the thought chain word for word, and each row.
    shown = " ".join(README.read_text().split())
    assert answer.thought_chain in shown
    for sg in answer.subgoals:
        rec = f" -> {sg.receptacle.value}" if sg.receptacle else ""
        row = (
            f"{sg.action.value} {sg.object.value}{rec} {'recovered' if sg.recovered else 'stated'}"
        )
        assert " ".join(row.split()) in shown


@pytest.mark.parametrize(
    "task", ["Put a cold mug on the dining table.", "Chill a mug and put it on the dining table."]
)
def test_other_words_for_cold_recover_the_sametriples(task: str) -> None:
    request = CompleteRequest.model_validate({**_readme_request(), "task": task})
    got = triples(KnowledgeCompleter().answer(request).subgoals)
    assert got[0] == ("GotoLocation", "Fridge", None) and got[-1] == (
        "PutObject",
        "Mug",
        "DiningTable",
    )


def test_a_later_step_that_cools_keeps_the_chain_for_itself() -> None:
    request = CompleteRequest.model_validate(
        {
            **_readme_request(),
            "instructions": [
                "Take the mug from the counter.",
                "Put it on the dining table.",
                "Chill the mug in the fridge.",
                "Put it on the dining table.",
            ],
        }
    )
    got = triples(KnowledgeCompleter().answer(request).subgoals)
    assert got == [("PutObject", "Mug", "DiningTable")]


def _ask(
    task: str,
    steps: list[str],
    current: int,
    done: list[SubGoal],
    seen: dict[str, tuple[int, int]],
    not_found: list[str] | None = None,
) -> list[Step]:
    request = CompleteRequest(
        task=task,
        instructions=steps,
        current_step=current,
        completed=done,
        observed=observed_at(seen),
        not_found=[ObjectClass(c) for c in not_found or ()],
    )
    return triples(KnowledgeCompleter().answer(request).subgoals)


# Goal-only steps name the tool or the lamp and never the state: the plan reads it from the task.
@pytest.mark.parametrize(
    ("task", "steps", "done", "seen", "expected"),
    [
        (
            "Put a slice of tomato in the fridge.",
            ["Go to the counter.", "Take the knife.", "Use the knife on the tomato."],
            done_subgoals(("GotoLocation", "CounterTop"), ("PickupObject", "Knife")),
            {"Tomato": (3, 3), "CounterTop": (3, 4), "Knife": (5, 4), "Fridge": (8, 1)},
            [("SliceObject", "Tomato", None)],
        ),
        (
            "Pick up the book and turn on the desk lamp.",
            ["Take the book.", "Go to the lamp.", "Hold the book up to the desk lamp."],
            done_subgoals(("PickupObject", "Book"), ("GotoLocation", "DeskLamp")),
            {"Book": (2, 2), "Desk": (2, 3), "DeskLamp": (4, 3)},
            [("ToggleObjectOn", "DeskLamp", None)],
        ),
    ],
    ids=["knife-slices", "lamp-lights"],
)
def test_goal_only_steps_use_the_knife_and_hold_up_to_the_lamp(
    task: str,
    steps: list[str],
    done: list[SubGoal],
    seen: dict[str, tuple[int, int]],
    expected: list[Step],
) -> None:
    assert _ask(task, steps, 2, done, seen) == expected


def test_head_noun_of_names_side_by_side() -> None:
    from thinkbot.models.completer.parser import parse_step

    step = parse_step("Pick up the glass vase from the counter.")
    assert [m.phrase for m in step.mentions] == ["vase", "counter"]
    assert step.mentions[0].candidates[0] is C.Vase
    assert parse_step("Take the bread knife.").mentions[0].candidates[0] is C.Knife


def test_a_narrower_name_in_the_task_wins_over_the_steps_vaguer_one() -> None:
    bath = {"SoapBar": (2, 2), "SoapBottle": (2, 3), "SinkBasin": (2, 4), "Toilet": (6, 6)}
    steps = ["Go to the sink.", "Pick up the soap from the sink."]
    done = done_subgoals(("GotoLocation", "SinkBasin"))
    got = _ask("Put two bars of soap on the toilet.", steps, 1, done, bath)
    assert got == [("PickupObject", "SoapBar", None)]
    got = _ask("Put two soap bottles on the toilet.", steps, 1, done, bath)
    assert got == [("PickupObject", "SoapBottle", None)]


def test_the_cabinet_under_the_sink_is_the_place_and_a_missing_desk_is_the_table() -> None:
    bath = {"SprayBottle": (1, 1), "Cabinet": (4, 5), "SinkBasin": (4, 4), "CounterTop": (4, 3)}
    got = _ask(
        "Put a spray bottle into a cabinet under the sink.",
        ["Carry the bottle to the sink.", "Put the bottle in the cabinet under the sink."],
        0,
        done_subgoals(("PickupObject", "SprayBottle")),
        bath,
    )
    assert got == [("GotoLocation", "Cabinet", None)]
    # "desk" for a table, when the mug to take lies on it; with nothing tying a table to
    # the step, the desk is one not seen yet.
    room = {"Mug": (2, 2), "DiningTable": (2, 3), "SideTable": (9, 9)}
    got = _ask(
        "Put the mug on the shelf.", ["Go to the desk.", "Take the mug on the desk."], 0, [], room
    )
    assert got == [("GotoLocation", "DiningTable", None)]
    got = _ask("Put the pen on the desk.", ["Go to the desk."], 0, [], {**room, "Pen": (9, 8)})
    assert got == [("GotoLocation", "Desk", None)]
