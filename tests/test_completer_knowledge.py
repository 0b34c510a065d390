"""The knowledge backend: recovered opens, the expert's chains, synonyms, literal, cache."""

from __future__ import annotations

import asyncio

import pytest

from tests.subgoals import (
    KITCHEN,
    Step,
    cool_chain,
    done_subgoals,
    heat_chain,
    observed_at,
    put_inside,
    take_out,
    triples,
)
from thinkbot.client.schema import (
    Action,
    CompleteOptions,
    CompleterBackend,
    CompleteRequest,
    ObjectClass,
    ObservedObject,
    Point,
    SubGoal,
)
from thinkbot.models.completer import CompleterConfig, LLMConfig, build_completer
from thinkbot.models.completer.knowledge import KnowledgeCompleter
from thinkbot.models.completer.literal import LiteralCompleter
from thinkbot.models.completer.parser import Verb, parse_step

A = Action
C = ObjectClass


def plan(
    steps: list[str],
    current: int,
    done: list[SubGoal] | None = None,
    task: str = "Do the task.",
    observed: dict[str, tuple[int, int]] | None = None,
) -> list[tuple[str, str, str | None]]:
    request = CompleteRequest(
        task=task,
        instructions=steps,
        current_step=current,
        completed=done or [],
        observed=observed_at(KITCHEN if observed is None else observed),
    )
    return triples(KnowledgeCompleter().answer(request).subgoals)


# ------------------------------------------------------------------ closed containers


@pytest.mark.parametrize(
    ("container", "obj"),
    [
        ("Fridge", "Egg"),
        ("Cabinet", "Mug"),
        ("Microwave", "Potato"),
        ("Drawer", "Spoon"),
        ("Safe", "CreditCard"),
    ],
)
def test_recovers_open_and_close_around_a_pickup_from_a_closed_container(
    container: str, obj: str
) -> None:
    seen = {**KITCHEN, "Safe": (10, 8)}
    got = plan(
        [f"Go to the {container.lower()}.", f"Take the {obj.lower()}."],
        1,
        done_subgoals(("GotoLocation", container)),
        observed=seen,
    )
    assert got == take_out(obj, container)


def test_no_open_when_the_container_was_opened_and_the_object_lies_outside() -> None:
    # The apple is observed on the counter and the agent stands at the counter.
    got = plan(
        ["Walk to the counter.", "Pick up the apple."],
        1,
        done_subgoals(("GotoLocation", "CounterTop")),
    )
    assert got == [("PickupObject", "Apple", None)]


def test_an_opened_container_is_not_opened_twice_but_closed_after() -> None:
    got = plan(
        ["Open the fridge.", "Take the egg and close the door."],
        1,
        done_subgoals(("GotoLocation", "Fridge"), ("OpenObject", "Fridge")),
    )
    assert got == [("PickupObject", "Egg", None), ("CloseObject", "Fridge", None)]


def test_unobserved_object_goes_to_the_plausible_closed_container_first() -> None:
    # Nothing says where the mug is; mugs are kept in cabinets, and a cabinet is observed.
    answer = KnowledgeCompleter().answer(
        CompleteRequest(
            task="Get a mug.", instructions=["Take a mug."], observed=observed_at(KITCHEN)
        )
    )
    got = [(sg.action, sg.object) for sg in answer.subgoals]
    assert got == [
        (A.GOTO, C.Cabinet),
        (A.OPEN, C.Cabinet),
        (A.PICKUP, C.Mug),
        (A.CLOSE, C.Cabinet),
    ]
    assert [sg.recovered for sg in answer.subgoals] == [True, True, False, True]
    assert answer.subgoals[0].position is not None
    assert (answer.subgoals[0].position.x, answer.subgoals[0].position.y) == KITCHEN["Cabinet"]
    assert "not observed" in answer.thought_chain and "Cabinet" in answer.thought_chain


def test_put_into_a_closed_container_opens_and_closes_it() -> None:
    got = plan(
        ["Take the apple.", "Walk to the fridge.", "Put the apple in the fridge."],
        2,
        done_subgoals(("PickupObject", "Apple"), ("GotoLocation", "Fridge")),
    )
    assert got == [
        ("OpenObject", "Fridge", None),
        ("PutObject", "Apple", "Fridge"),
        ("CloseObject", "Fridge", None),
    ]


def test_goto_step_goes_to_the_receptacle_of_the_next_interaction() -> None:
    steps = ["Turn around and walk over there.", "Put the apple in the trash."]
    got = plan(steps, 0, done_subgoals(("PickupObject", "Apple")))
    assert got == [("GotoLocation", "GarbageCan", None)]


# ------------------------------------------------------------------ the expert's chains


# The goal words decide the chain: the same "put it in the fridge" step cools the mug only
# when the task says chilled.
@pytest.mark.parametrize(
    ("task", "steps", "held", "at", "expected"),
    [
        (
            "Put a heated apple on the table.",
            ["Go to the microwave.", "Heat the apple in the microwave."],
            "Apple",
            "Microwave",
            heat_chain("Apple"),
        ),
        (
            "Put a chilled mug on the table.",
            ["Go to the fridge.", "Put the mug in the fridge, then take it out."],
            "Mug",
            "Fridge",
            cool_chain("Mug"),
        ),
        (
            "Put a mug in the fridge.",
            ["Go to the fridge.", "Put the mug in the fridge."],
            "Mug",
            "Fridge",
            put_inside("Mug", "Fridge"),
        ),
        (
            "Put a clean plate on the table.",
            ["Go to the sink.", "Rinse the plate in the sink."],
            "Plate",
            "SinkBasin",
            [
                ("PutObject", "Plate", "SinkBasin"),
                ("ToggleObjectOn", "Faucet", None),
                ("ToggleObjectOff", "Faucet", None),
                ("PickupObject", "Plate", None),
            ],
        ),
    ],
    ids=["heat", "cool-from-the-goal-words", "fridge-without-cooling-is-a-put", "clean"],
)
def test_chain_at_the_appliance(
    task: str, steps: list[str], held: str, at: str, expected: list[Step]
) -> None:
    done = done_subgoals(("PickupObject", held), ("GotoLocation", at))
    assert plan(steps, 1, done, task=task) == expected


def test_slice_chain_takes_a_knife_first_when_none_is_held() -> None:
    seen = {**KITCHEN, "Knife": (7, 7)}
    got = plan(["Slice the bread."], 0, done_subgoals(("GotoLocation", "Bread")), observed=seen)
    assert got == [("PickupObject", "Knife", None), ("SliceObject", "Bread", None)]


def test_slice_with_a_held_knife_then_take_a_piece() -> None:
    done = done_subgoals(("PickupObject", "Knife"), ("GotoLocation", "Bread"))
    assert plan(["Cut the bread."], 0, done) == [("SliceObject", "Bread", None)]
    done += done_subgoals(("SliceObject", "Bread"), ("PutObject", "Knife", "CounterTop"))
    done += done_subgoals(("GotoLocation", "CounterTop"))
    got = plan(["Cut the bread.", "Pick up a slice of bread."], 1, done)
    assert got == [("PickupObject", "BreadSliced", None)]


def test_light_chain_holds_the_object_and_switches_the_lamp_on() -> None:
    bedroom = {"Desk": (3, 3), "DeskLamp": (3, 2), "AlarmClock": (8, 8), "Dresser": (8, 9)}
    steps = ["Pick up the clock.", "Walk to the desk.", "Turn on the lamp."]
    done = done_subgoals(("GotoLocation", "Dresser"), ("PickupObject", "AlarmClock"))
    assert plan(steps, 1, done, observed=bedroom) == [("GotoLocation", "DeskLamp", None)]
    done += done_subgoals(("GotoLocation", "DeskLamp"))
    assert plan(steps, 2, done, observed=bedroom) == [("ToggleObjectOn", "DeskLamp", None)]


# ------------------------------------------------------------------ synonyms


@pytest.mark.parametrize(
    ("phrase", "cls"),
    [
        ("refrigerator", "Fridge"),
        ("oven", "Microwave"),
        ("trash can", "GarbageCan"),
        ("garbage", "GarbageCan"),
        ("counter", "CounterTop"),
        ("cupboard", "Cabinet"),
        ("coffee maker", "CoffeeMachine"),
        ("couch", "Sofa"),
    ],
)
def test_synonyms_name_the_receptacle(phrase: str, cls: str) -> None:
    got = plan(
        [f"Walk to the {phrase}."],
        0,
        observed={**KITCHEN, "CoffeeMachine": (8, 1), "Sofa": (2, 12)},
    )
    assert got == [("GotoLocation", cls, None)]


def test_knife_means_butter_knife_when_only_a_butter_knife_is_observed() -> None:
    only_butter = {**KITCHEN, "ButterKnife": (7, 5)}
    done = done_subgoals(("GotoLocation", "CounterTop"))
    assert plan(["Pick up the knife."], 0, done, observed=only_butter) == [
        ("PickupObject", "ButterKnife", None)
    ]
    both = {**only_butter, "Knife": (7, 6)}
    assert plan(["Pick up the knife."], 0, done, observed=both) == [("PickupObject", "Knife", None)]


def test_landmarks_are_not_places() -> None:
    step = parse_step("Pick up the apple next to the sink on the counter.")
    by_phrase = {m.phrase: m.landmark for m in step.mentions}
    assert by_phrase == {"apple": False, "sink": True, "counter": False}
    assert Verb.PICKUP in step.verbs


# ------------------------------------------------------------------ literal, routing, cache


def _take_the_mug_at_the_fridge() -> CompleteRequest:
    """A step whose one stated action is the pickup: what each backend then does differs."""
    return CompleteRequest(
        task="Get a mug.",
        instructions=["Go to the fridge.", "Take the mug."],
        current_step=1,
        completed=done_subgoals(("GotoLocation", "Fridge")),
        observed=observed_at(KITCHEN),
    )


def test_literal_backend_takes_the_step_as_stated() -> None:
    answer = LiteralCompleter().answer(_take_the_mug_at_the_fridge())
    assert answer.backend == "literal"
    assert [(sg.action, sg.object, sg.recovered) for sg in answer.subgoals] == [
        (A.PICKUP, C.Mug, False)
    ]


def test_router_defaults_to_knowledge_and_caches_identical_requests() -> None:
    completer = build_completer(CompleterConfig(cache_size=4), LLMConfig())
    request = _take_the_mug_at_the_fridge()

    async def run() -> None:
        first = await completer.complete(request)
        again = await completer.complete(request)
        literal = await completer.complete(
            request.model_copy(
                update={"options": CompleteOptions(backend=CompleterBackend.LITERAL)}
            )
        )
        assert first.backend == "knowledge" and not first.cached
        assert again.cached and again.subgoals == first.subgoals
        assert literal.backend == "literal" and not literal.cached
        # Another progress is another question.
        other = request.model_copy(update={"completed": []})
        assert not (await completer.complete(other)).cached
        await completer.aclose()

    asyncio.run(run())
    assert completer.cache.hits == 1


def test_cache_evicts_the_least_recently_used() -> None:
    completer = build_completer(CompleterConfig(cache_size=2), LLMConfig())

    def req(i: int) -> CompleteRequest:
        return CompleteRequest(task=f"Task {i}.", instructions=["Take the apple."])

    async def run() -> list[bool]:
        out = []
        for i in (0, 1, 0, 2, 1, 0):
            out.append((await completer.complete(req(i))).cached)
        return out

    # 0, 1 miss; 0 hit; 2 evicts 1; 1 misses and evicts 0; 0 misses.
    assert asyncio.run(run()) == [False, False, True, False, False, False]


def test_openai_without_a_base_url_falls_back_with_the_reason() -> None:
    completer = build_completer(CompleterConfig(), LLMConfig(base_url=None))
    request = CompleteRequest(
        task="Get a mug.",
        instructions=["Take the mug."],
        options=CompleteOptions(backend=CompleterBackend.OPENAI),
    )
    answer = asyncio.run(completer.complete(request))
    assert answer.fallback.used and "base_url" in (answer.fallback.reason or "")
    assert answer.backend == "knowledge" and answer.subgoals


# ------------------------------------------------------------------ per-instance progress


def _at(action: str, obj: str, x: int, y: int, receptacle: str | None = None) -> SubGoal:
    """A done sub-goal with the cell the agent reports for it."""
    return SubGoal(
        action=A(action),
        object=C(obj),
        receptacle=C(receptacle) if receptacle else None,
        position=Point(x=x, y=y),
    )


def _answer(
    steps: list[str],
    done: list[SubGoal],
    observed: dict[str, list[tuple[int, int]]],
    not_found: tuple[C, ...] = (),
    task: str = "Put a mug in the sink.",
    current_step: int = 0,
) -> list[SubGoal]:
    request = CompleteRequest(
        task=task,
        instructions=steps,
        current_step=current_step,
        completed=done,
        observed=[
            ObservedObject(object=C(n), x=x, y=y) for n, cs in observed.items() for x, y in cs
        ],
        not_found=list(not_found),
    )
    return list(KnowledgeCompleter().answer(request).subgoals)


def test_a_cabinet_opened_empty_is_not_proposed_again() -> None:
    seen = {"Cabinet": [(3, 2), (9, 2)], "Fridge": [(12, 3)], "SinkBasin": [(6, 2)]}
    steps = ["Take a mug.", "Put it in the sink."]
    emptied_one = [
        SubGoal(action=A.GOTO, object=C.Cabinet),
        _at("OpenObject", "Cabinet", 3, 2),
        _at("CloseObject", "Cabinet", 3, 2),
    ]
    # One likely container opened in vain: the agent's search (the heatmap) says where to
    # look next, not the next container on the list.
    out = _answer(steps, emptied_one, seen)
    assert [(sg.action, sg.object) for sg in out] == [(A.PICKUP, C.Mug)], out
    # Once that search gave up on the mug, the list goes on: the other cabinet.
    out = _answer(steps, emptied_one, seen, not_found=(C.Mug,))
    opens = [sg for sg in out if sg.action is A.OPEN]
    assert opens and opens[0].object is C.Cabinet, out
    assert opens[0].position is not None and (opens[0].position.x, opens[0].position.y) == (9, 2)
    # Both cabinets searched: the next likely class, not a third "open the cabinet".
    emptied_both = [
        *emptied_one,
        _at("OpenObject", "Cabinet", 9, 2),
        _at("CloseObject", "Cabinet", 9, 2),
    ]
    out = _answer(steps, emptied_both, seen, not_found=(C.Mug,))
    assert [sg.object for sg in out if sg.action is A.OPEN] == [C.Fridge], out
    # After a second one in vain the list goes on without waiting for the search.
    out = _answer(steps, emptied_both, seen)
    assert [sg.object for sg in out if sg.action is A.OPEN] == [C.Fridge], out
    # The plain progress (no cells) keeps proposing the class as before.
    plain = [
        SubGoal(action=A.GOTO, object=C.Cabinet),
        *done_subgoals(("OpenObject", "Cabinet"), ("CloseObject", "Cabinet")),
    ]
    assert [sg.object for sg in _answer(steps, plain, seen) if sg.action is A.OPEN] == [C.Cabinet]


def test_a_delivered_object_is_not_the_one_to_fetch() -> None:
    steps = ["Pick up another apple.", "Put it on the table."]
    done = [
        _at("PickupObject", "Apple", 7, 4),
        _at("PutObject", "Apple", 4, 9, "DiningTable"),
    ]
    seen = {"DiningTable": [(4, 9)], "Fridge": [(12, 3)], "Apple": [(4, 9)]}
    out = _answer(steps, done, seen)
    # The only apple seen is the delivered one: the second is looked for in the fridge.
    assert [sg.object for sg in out if sg.action is A.OPEN] == [C.Fridge], out
    seen["Apple"] = [(4, 9), (2, 7)]
    out = _answer(steps, done, seen)
    picks = [sg for sg in out if sg.action is A.PICKUP]
    assert picks and picks[0].position is not None, out
    assert (picks[0].position.x, picks[0].position.y) == (2, 7)


def test_an_object_seen_in_a_closed_again_drawer_needs_the_open() -> None:
    steps = ["Pick up the plate.", "Put it in the sink."]
    done = [
        SubGoal(action=A.GOTO, object=C.Drawer),
        _at("OpenObject", "Drawer", 5, 6),
        _at("CloseObject", "Drawer", 5, 6),
        SubGoal(action=A.GOTO, object=C.CounterTop),
    ]
    seen = {"Drawer": [(5, 6), (8, 6)], "CounterTop": [(7, 5)], "Plate": [(5, 6)]}
    out = _answer(steps, done, seen)
    acts = [(sg.action, sg.object) for sg in out]
    assert acts[:3] == [(A.GOTO, C.Drawer), (A.OPEN, C.Drawer), (A.PICKUP, C.Plate)], out
    assert out[1].position is not None and (out[1].position.x, out[1].position.y) == (5, 6)
    # Left open, it is in reach as it is.
    still_open = done[:2] + done[3:]
    out = _answer(steps, still_open, seen)
    assert not [sg for sg in out if sg.action is A.OPEN and sg.object is C.Drawer], out


def test_the_cabinet_stood_at_is_closed_though_another_is_open() -> None:
    """Open/closed is per instance when cells are reported: a cabinet left open across
    the kitchen does not make the one the agent now stands at open."""
    steps = ["Take a mug.", "Put it in the sink."]
    seen = {"Cabinet": [(3, 2), (9, 2)], "SinkBasin": [(6, 2)]}
    done = [_at("OpenObject", "Cabinet", 3, 2), _at("GotoLocation", "Cabinet", 9, 2)]
    out = _answer(steps, done, seen)
    opens = [sg for sg in out if sg.action is A.OPEN]
    assert opens and opens[0].object is C.Cabinet, out
    # Without cells the class-level view stays: one cabinet is open, none to open.
    plain = [*done_subgoals(("OpenObject", "Cabinet")), SubGoal(action=A.GOTO, object=C.Cabinet)]
    assert not [sg for sg in _answer(steps, plain, seen) if sg.action is A.OPEN]


def test_a_chain_step_reached_before_the_pickup_takes_the_object_then_does_the_chain() -> None:
    """ "Clean the cup and take it back" while the cup is still to be found (the last
    step looked in the wrong place): take it first, then the whole cleaning chain."""
    steps = ["Go to the sink.", "Clean the cup under the faucet and take it back."]
    out = plan(steps, 1, done_subgoals(("GotoLocation", "SinkBasin")), task="Put a clean cup away.")
    acts = [(a, o) for a, o, _ in out]
    assert ("PickupObject", "Cup") in acts, out
    start = acts.index(("PickupObject", "Cup"))
    assert acts[start + 1 :] == [
        ("PutObject", "Cup"),
        ("ToggleObjectOn", "Faucet"),
        ("ToggleObjectOff", "Faucet"),
        ("PickupObject", "Cup"),
    ], out


@pytest.mark.parametrize(
    ("text", "slices"),
    [
        ("Search for a potato slice.", False),
        ("Grab the tomato slices.", False),
        ("Slice the potato with the knife.", True),
        ("Use the knife to slice the apple.", True),
    ],
)
def test_slice_after_a_foods_name_is_the_piece(text: str, slices: bool) -> None:
    assert (Verb.SLICE in parse_step(text).verbs) is slices


def test_a_bowl_searched_for_in_vain_is_the_vase_on_the_place_named() -> None:
    """ "The blue bowl" on the TV stand of a room with no bowl is the vase there (ALFRED
    valid_seen Vase-None-CoffeeTable-207), but only once the search for a bowl gave up:
    before, the bowl may still be in a cabinet not yet opened. Then "the bowl" of the
    put is the vase in hand, not a bowl to put it into."""
    seen = {"Vase": [(3, 2)], "TVStand": [(3, 2)], "CoffeeTable": [(8, 6)], "Cabinet": [(1, 1)]}
    steps = ["Pick up the blue bowl from the TV stand.", "Put the bowl on the coffee table."]
    before = _answer(steps, [], seen)
    assert [(sg.action, sg.object) for sg in before if sg.action is A.PICKUP] == [
        (A.PICKUP, C.Bowl)
    ], before
    after = _answer(steps, [], seen, not_found=(C.Bowl,))
    assert [(sg.action, sg.object) for sg in after] == [(A.PICKUP, C.Vase)], after
    request = CompleteRequest(
        task="Put a bowl on the coffee table.",
        instructions=steps,
        current_step=1,
        completed=[_at("PickupObject", "Vase", 3, 2)],
        observed=[ObservedObject(object=C(n), x=x, y=y) for n, cs in seen.items() for x, y in cs],
        not_found=[C.Bowl],
    )
    put = list(KnowledgeCompleter().answer(request).subgoals)
    assert [(sg.action, sg.object, sg.receptacle) for sg in put][-1] == (
        A.PUT,
        C.Vase,
        C.CoffeeTable,
    ), put


def test_the_pan_in_the_closed_fridge_is_a_pan_not_the_pot_in_sight() -> None:
    """ "Put the spoon in the pan in the fridge" with the fridge shut and a pot on the
    counter: "pan" may name a pot, but the one meant is inside the fridge, unseen, so it
    is the usual name's class (ALFRED valid_seen Ladle-Pan-SinkBasin-4: the ladle went
    into the pot on the counter). A pot seen in the open fridge is that pot."""
    steps = ["Pick up the spoon.", "Put the spoon in the pan in the fridge."]
    done = [_at("PickupObject", "Ladle", 2, 6)]
    seen = {"Pot": [(2, 7)], "Fridge": [(9, 1)], "CounterTop": [(2, 7)]}

    def put_into(observed: dict[str, list[tuple[int, int]]]) -> C | None:
        answer = _answer(
            steps, done, observed, task="Put a ladle in a pan in the sink.", current_step=1
        )
        puts = [s for s in answer if s.action is A.PUT]
        return puts[0].receptacle if puts else None

    assert put_into(seen) is C.Pan
    assert put_into({**seen, "Pot": [(2, 7), (9, 1)]}) is C.Pot
