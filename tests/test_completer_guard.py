"""The guard: invented objects and impossible actions are dropped, near misses repaired."""

from __future__ import annotations

import json

import pytest

from tests.subgoals import KITCHEN, done_subgoals, observed_at, triples
from thinkbot.client.schema import (
    Action,
    CompleteRequest,
    ObjectClass,
)
from thinkbot.models.completer.guard import AnswerError, RawAnswer, check, parse_answer, unchecked

A, C = Action, ObjectClass


def _request(
    done: list[tuple[str, str]] | None = None, step: str = "Take the mug."
) -> CompleteRequest:
    return CompleteRequest(
        task="Put a chilled mug on the table.",
        instructions=["Go to the fridge.", step],
        current_step=1,
        completed=done_subgoals(*(done or [])),
        observed=observed_at({**KITCHEN, "Sofa": (1, 1)}),
    )


def _items(*triples: tuple[str, str] | tuple[str, str, str]) -> RawAnswer:
    items = []
    for t in triples:
        item = {"action": t[0], "object": t[1]}
        if len(t) > 2:
            item["receptacle"] = t[2]
        items.append(item)
    return RawAnswer(thought_chain="...", items=items)


def test_a_valid_plan_passes_unchanged() -> None:
    result = check(
        _request([("GotoLocation", "Fridge")]),
        _items(("OpenObject", "Fridge"), ("PickupObject", "Mug"), ("CloseObject", "Fridge")),
    )
    assert result.problems == [] and result.repairs == []
    assert triples(result.subgoals) == [
        ("OpenObject", "Fridge", None),
        ("PickupObject", "Mug", None),
        ("CloseObject", "Fridge", None),
    ]
    # The person said "take": only the pickup is theirs.
    assert [s.recovered for s in result.subgoals] == [True, False, True]


def test_invented_objects_are_dropped() -> None:
    # A Toilet in this kitchen is neither observed, named, nor plausibly hidden.
    result = check(_request(), _items(("GotoLocation", "Toilet"), ("PickupObject", "Mug")))
    assert triples(result.subgoals) == [("PickupObject", "Mug", None)]
    assert any("Toilet" in p and "neither observed" in p for p in result.problems)


def test_names_outside_the_vocabulary_are_dropped_or_repaired() -> None:
    result = check(
        _request(),
        _items(("open", "refrigerator"), ("Teleport", "Fridge"), ("PickupObject", "Unicorn")),
    )
    assert triples(result.subgoals) == [("OpenObject", "Fridge", None)]
    assert any("refrigerator" in r for r in result.repairs)
    assert any("Teleport" in p for p in result.problems)
    assert any("Unicorn" in p for p in result.problems)


@pytest.mark.parametrize(
    ("item", "why"),
    [
        (("PickupObject", "CounterTop"), "cannot be picked up"),
        (("OpenObject", "Sofa"), "cannot be opened"),
        (("SliceObject", "Apple"), "needs a knife"),
        (("SliceObject", "Fridge"), "cannot be sliced"),
        (("ToggleObjectOn", "Apple"), "cannot be switched"),
        (("CloseObject", "Fridge"), "is not open"),
        (("PutObject", "Mug", "Fridge"), "nothing is held"),
    ],
)
def test_impossible_actions_are_dropped(item: tuple[str, str], why: str) -> None:
    result = check(_request(), _items(item))
    assert result.subgoals == []
    assert any(why in p for p in result.problems), result.problems


def test_preconditions_follow_the_plan_itself() -> None:
    # Opening twice and picking up with full hands are caught along the simulated plan.
    result = check(
        _request([("GotoLocation", "Fridge")]),
        _items(
            ("OpenObject", "Fridge"),
            ("OpenObject", "Fridge"),
            ("PickupObject", "Mug"),
            ("PickupObject", "Apple"),
        ),
    )
    assert triples(result.subgoals) == [
        ("OpenObject", "Fridge", None),
        ("PickupObject", "Mug", None),
    ]
    assert any("already open" in p for p in result.problems)
    assert any("hands are full" in p for p in result.problems)


def test_put_is_repaired_to_the_held_object_and_a_closed_receptacle_is_opened() -> None:
    result = check(
        _request([("GotoLocation", "CounterTop"), ("PickupObject", "Apple")], "Chill the apple."),
        _items(("PutObject", "Fridge")),
    )
    assert triples(result.subgoals) == [
        ("OpenObject", "Fridge", None),
        ("PutObject", "Apple", "Fridge"),
    ]
    assert len(result.repairs) == 2


def test_parse_answer_tolerates_chatter_and_rejects_garbage() -> None:
    answer = '{"thought_chain": "t", "subgoals": [{"action": "OpenObject", "object": "Fridge"}]}'
    text = f"Sure! ```json\n{answer}\n```"
    raw = parse_answer(text)
    assert raw.items == [{"action": "OpenObject", "object": "Fridge"}]
    for bad in ("no json here", '{"thought_chain": "t"}', '{"subgoals": [1, 2', "[1, 2]"):
        with pytest.raises(AnswerError):
            parse_answer(bad)


def test_unchecked_keeps_only_exact_vocabulary() -> None:
    raw = RawAnswer(
        "t",
        json.loads(
            '[{"action": "OpenObject", "object": "Fridge"}, {"action": "open", "object": "Fridge"},'
            ' {"action": "PickupObject", "object": "CounterTop"}]'
        ),
    )
    # Guard off: the impossible pickup stays, the misspelt action cannot be represented.
    assert triples(unchecked(raw)) == [
        ("OpenObject", "Fridge", None),
        ("PickupObject", "CounterTop", None),
    ]


def test_the_short_form_of_a_sub_goal_parses_like_the_long_one() -> None:
    # The prompt asks for "<Action> <Object>" / "PutObject <Object> in <Receptacle>".
    short = parse_answer('{"subgoals": ["OpenObject Fridge", "PutObject Mug in Fridge"]}')
    assert short.items == [
        {"action": "OpenObject", "object": "Fridge"},
        {"action": "PutObject", "object": "Mug", "receptacle": "Fridge"},
    ]
    assert short.thought_chain == ""
    held = check(_request([("PickupObject", "Mug")], "Chill the mug."), short)
    assert [(s.action, s.object, s.receptacle) for s in held.subgoals] == [
        (A.OPEN, C.Fridge, None),
        (A.PUT, C.Mug, C.Fridge),
    ]
