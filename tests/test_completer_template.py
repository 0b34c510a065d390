"""The ``template`` backend (Table 2's "w/o Instruction Completer"): every action a step
states, the task type's heat/cool/clean/slice/look chains, and nothing the words leave out."""

from __future__ import annotations

import asyncio

from tests.subgoals import Step, done_subgoals, heat_chain, observed_at, put_inside, triples
from thinkbot.client.schema import (
    Action,
    CompleteOptions,
    CompleterBackend,
    CompleteRequest,
    ObjectClass,
)
from thinkbot.models.completer import CompleterConfig, LLMConfig, build_completer
from thinkbot.models.completer.template import TemplateCompleter

A = Action


def plan(task: str, steps: list[str], step: int = 0, holding: str | None = None) -> list[Step]:
    """The template's plan for ``steps[step]``, with ``holding`` picked up before it."""
    completed = done_subgoals(("PickupObject", holding)) if holding else []
    answer = TemplateCompleter().answer(
        CompleteRequest(task=task, instructions=steps, current_step=step, completed=completed)
    )
    assert answer.backend == "template"
    return triples(answer.subgoals)


def test_a_stated_heat_is_the_whole_microwave_chain() -> None:
    steps = ["Pick up the egg.", "Heat the egg in the microwave."]
    got = plan("Put a hot egg in the bin.", steps, 1, holding="Egg")
    assert got == heat_chain("Egg")


def test_the_task_type_fills_a_chain_the_step_leaves_short() -> None:
    """A heating task whose step only says "put it in the microwave" still heats: the
    chain comes from the task type, as FILM's template does."""
    got = plan(
        "Warm up a mug and put it away.", ["Put the mug in the microwave."], 0, holding="Mug"
    )
    assert ("ToggleObjectOn", "Microwave", None) in got
    # The same words in a plain placement task are a put into a container: open, put, close.
    plain = plan("Put a mug in the microwave.", ["Put the mug in the microwave."], 0, holding="Mug")
    assert plain == put_inside("Mug", "Microwave")


def test_clean_cool_slice_and_look_chains() -> None:
    clean = plan("Rinse a cup.", ["Wash the cup in the sink."], 0, holding="Cup")
    assert clean == [
        ("PutObject", "Cup", "SinkBasin"),
        ("ToggleObjectOn", "Faucet", None),
        ("ToggleObjectOff", "Faucet", None),
        ("PickupObject", "Cup", None),
    ]
    cool = plan("Chill an apple.", ["Cool the apple in the fridge."], 0, holding="Apple")
    assert cool[0] == ("OpenObject", "Fridge", None) and cool[-1] == ("CloseObject", "Fridge", None)
    assert ("PickupObject", "Apple", None) in cool
    sliced = plan("Put a sliced apple on the table.", ["Cut the apple."])
    assert sliced == [("PickupObject", "Knife", None), ("SliceObject", "Apple", None)]
    steps = ["Look at the book in the light of the lamp."]
    look = plan("Look at a book under the lamp.", steps, 0, holding="Book")
    assert look in ([("ToggleObjectOn", "FloorLamp", None)], [("ToggleObjectOn", "DeskLamp", None)])


def test_nothing_unstated_is_recovered() -> None:
    """A mug nobody has seen, in a closed cabinet for all anyone knows: the template takes
    the step as said. It opens nothing to look inside and walks nowhere unnamed (the
    knowledge completer recovers exactly these)."""
    request = CompleteRequest(
        task="Put a mug on the table.",
        instructions=["Take the mug.", "Put it on the table."],
        observed=observed_at({"Cabinet": (2, 1)}),
    )
    got = TemplateCompleter().answer(request).subgoals
    assert [(s.action, s.object) for s in got] == [(A.PICKUP, ObjectClass.Mug)]
    assert not any(s.recovered for s in got)
    walk = plan("Put a mug on the table.", ["Turn left and go find a mug."])
    assert walk == [("GotoLocation", "Mug", None)]
    put = plan("Put a mug on the table.", ["Put it on the table."], 0, holding="Mug")
    assert put == [("PutObject", "Mug", "DiningTable")]


def test_the_service_factory_serves_the_template_backend() -> None:
    completer = build_completer(CompleterConfig(), LLMConfig())
    request = CompleteRequest(
        task="Put a mug on the table.",
        instructions=["Take the mug."],
        options=CompleteOptions(backend=CompleterBackend.TEMPLATE),
    )
    answer = asyncio.run(completer.complete(request))
    assert answer.backend == "template"
    assert [s.action for s in answer.subgoals] == [A.PICKUP]
