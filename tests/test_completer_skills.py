"""The reasoner's skill table: the guide's worked example, the ladder, capabilities."""

from __future__ import annotations

import textwrap

from thinkbot.client.schema import (
    Action,
    CompleteRequest,
    ObjectClass,
    ObservedObject,
    SubGoal,
)
from thinkbot.models.completer import reasoner
from thinkbot.models.completer.reasoner import SKILLS, KnowledgeReasoner, Skill, SkillBook

A = Action
C = ObjectClass

KITCHEN = {
    C.CounterTop: (7, 5),
    C.CoffeeMachine: (8, 5),
    C.Mug: (7, 5),
    C.Fridge: (12, 3),
    C.SinkBasin: (6, 2),
}


def _request(
    steps: list[str],
    current: int,
    done: list[SubGoal],
    observed: dict[ObjectClass, tuple[int, int]],
    task: str = "Make a coffee.",
) -> CompleteRequest:
    return CompleteRequest(
        task=task,
        instructions=steps,
        current_step=current,
        completed=done,
        observed=[ObservedObject(object=c, x=x, y=y) for c, (x, y) in observed.items()],
    )


def _plan(reasoner_: KnowledgeReasoner, request: CompleteRequest) -> list[tuple[str, str]]:
    _, subgoals = reasoner_.plan(request)
    return [(sg.action.value, sg.object.value) for sg in subgoals]


def _guide_skill() -> Skill:
    """The ``Brew`` skill exactly as the package docstring's guide writes it."""
    doc = reasoner.__doc__ or ""
    start = doc.index("1. Write ``skills/brew.py``::") + len("1. Write ``skills/brew.py``::")
    code = textwrap.dedent(doc[start : doc.index("2. Add one row")])
    namespace: dict[str, object] = {}
    exec(compile(code, "skills/brew.py (the guide)", "exec"), namespace)
    brew = namespace["Brew"]
    assert isinstance(brew, type) and issubclass(brew, Skill)
    return brew()


HOLDING_MUG = [SubGoal(action=A.PICKUP, object=C.Mug)]
STEPS = ["Walk to the counter.", "Brew a coffee with the mug in the coffee machine."]


def test_the_guides_skill_plans_with_one_row_added() -> None:
    with_brew = KnowledgeReasoner(SkillBook((*SKILLS, _guide_skill())))
    request = _request(STEPS, 1, HOLDING_MUG, KITCHEN)
    assert _plan(with_brew, request) == [
        ("PutObject", "Mug"),
        ("ToggleObjectOn", "CoffeeMachine"),
        ("ToggleObjectOff", "CoffeeMachine"),
        ("PickupObject", "Mug"),
    ]
    # Without the row the same step is a walk: the row is the whole change.
    assert _plan(KnowledgeReasoner(), request) == [("GotoLocation", "CoffeeMachine")]


def test_the_walk_before_a_new_skill_asks_it_where_to_stand() -> None:
    request = _request(STEPS, 0, HOLDING_MUG, KITCHEN)
    with_brew = KnowledgeReasoner(SkillBook((*SKILLS, _guide_skill())))
    chain, _ = with_brew.plan(request)
    assert _plan(with_brew, request) == [("GotoLocation", "CoffeeMachine")]
    assert "will toggle on" in chain
    assert _plan(KnowledgeReasoner(), request) == [("GotoLocation", "CounterTop")]


def test_the_ladder_is_the_documented_one() -> None:
    book = SkillBook(SKILLS)
    ladder = [(rung.rank, type(skill).__name__) for rung, skill in book.ladder]
    assert ladder == [
        (10, "SwitchOn"),
        (20, "Heat"),
        (20, "Cool"),
        (20, "Clean"),
        (30, "Slice"),
        (40, "LookInLight"),
        (50, "Slice"),
        (55, "GoTo"),
        (60, "Put"),
        (70, "GoTo"),
        (80, "Take"),
        (90, "GoTo"),
        (100, "GoTo"),
        (110, "Take"),
        (111, "Put"),
        (112, "Slice"),
        (113, "Open"),
        (114, "Close"),
        (115, "SwitchOff"),
        (120, "Heat"),
        (120, "Cool"),
        (120, "Clean"),
        (1000, "GoTo"),
    ]
    assert [type(s).__name__ for s in book.transformations] == ["Heat", "Cool", "Clean"]


def test_a_lamp_is_found_by_what_it_does() -> None:
    """Switching on with no lamp named takes the observed light, whatever its class."""
    room = {C.Lamp: (3, 3), C.SideTable: (3, 4), C.Book: (3, 4)}
    request = _request(["Switch it on."], 0, [], room, task="Read a book by the light.")
    assert _plan(KnowledgeReasoner(), request) == [("ToggleObjectOn", "Lamp")]


def test_washing_happens_in_the_washer_stood_at() -> None:
    done = [
        SubGoal(action=A.PICKUP, object=C.Cloth),
        SubGoal(action=A.GOTO, object=C.BathtubBasin),
    ]
    room = {C.BathtubBasin: (2, 2), C.SinkBasin: (9, 9), C.Faucet: (2, 1)}
    request = _request(["Rinse the cloth."], 0, done, room, task="Put a clean cloth away.")
    assert _plan(KnowledgeReasoner(), request) == [
        ("PutObject", "Cloth"),
        ("ToggleObjectOn", "Faucet"),
        ("ToggleObjectOff", "Faucet"),
        ("PickupObject", "Cloth"),
    ]
    _, subgoals = KnowledgeReasoner().plan(request)
    assert subgoals[0].receptacle is C.BathtubBasin
