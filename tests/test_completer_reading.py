"""Reading steps by evidence (issue 13): each rule the error analysis of ALFRED train and
valid_seen found, on a small scene of its own; every test fails without its rule."""

from __future__ import annotations

import pytest

from tests.subgoals import KITCHEN, done_subgoals, take_out
from tests.test_completer_goal import _ask
from thinkbot.client.schema import ObjectClass as C


def test_a_place_not_observed_is_the_furniture_the_object_stands_on() -> None:
    # "the cabinet" in a bathroom that has none: the spray bottle stands on the shelf.
    bath = {"SprayBottle": (2, 2), "Shelf": (2, 3), "Toilet": (8, 8)}
    steps = ["Go to the cabinet past the sink.", "Pick up the spray bottle on the cabinet."]
    got = _ask("Put a spray bottle on the toilet.", steps, 0, [], bath)
    assert got == [("GotoLocation", "Shelf", None)]
    # A bin is no shelf: the name stands, however near the object lies to something else.
    office = {"CD": (2, 2), "Desk": (2, 3), "Safe": (8, 8)}
    steps = ["Walk to the bin under the mirror.", "Take the CD from the bin."]
    got = _ask("Put a CD in the safe.", steps, 0, [], office)
    assert got == [("GotoLocation", "GarbageCan", None)]


def test_a_put_place_not_observed_is_the_furniture_called_by_its_name() -> None:
    # No TV stand in the room: the TV stands on the dresser.
    room = {"Dresser": (2, 3), "Sofa": (8, 8), "Watch": (8, 7)}
    steps = ["Walk to the TV stand.", "Put the watch on the TV stand."]
    done = [{"action": "PickupObject", "object": "Watch"}]
    got = _ask("Put a watch on the TV stand.", steps, 0, done, room)
    assert got == [("GotoLocation", "Dresser", None)]
    # With a TV stand in sight, it is the TV stand.
    got = _ask("Put a watch on the TV stand.", steps, 0, done, {**room, "TVStand": (5, 5)})
    assert got == [("GotoLocation", "TVStand", None)]


def test_a_put_place_not_observed_is_searched_for_before_another_stands_in() -> None:
    # GridHome valid_seen 98: the key chain taken off the dresser, the night stand not seen
    # yet. The dresser in sight is no side table until a search for one has failed.
    bedroom = {"Dresser": (11, 1), "Drawer": (1, 3), "Shelf": (1, 5), "Bowl": (10, 1)}
    steps = [
        "Head to the chest of drawers.",
        "Grab the key chain off the chest of drawers.",
        "Turn around and move to the end table.",
        "Leave the keys on the night stand.",
    ]
    done = done_subgoals(("GotoLocation", "Dresser"), ("PickupObject", "KeyChain"))
    task = "Put a key chain on the side table."
    assert _ask(task, steps, 2, done, bedroom) == [("GotoLocation", "SideTable", None)]
    # The put step, asked without a walk to stand at, names the side table too.
    assert _ask(task, steps[2:], 1, done[1:], bedroom) == [("PutObject", "KeyChain", "SideTable")]
    # Searched for and not found: the dresser is what the steps call the side table.
    walk = _ask(task, steps, 2, done, bedroom, not_found=["SideTable"])
    assert walk == [("GotoLocation", "Dresser", None)]
    put = _ask(task, steps[2:], 1, done[1:], bedroom, not_found=["SideTable"])
    assert put == [("PutObject", "KeyChain", "Dresser")]
    # A side table in view wins over what the request says was not found.
    seen = {**bedroom, "SideTable": (3, 9)}
    walk = _ask(task, steps, 2, done, seen, not_found=["SideTable"])
    assert walk == [("GotoLocation", "SideTable", None)]
    # Another class not found is no evidence about side tables.
    walk = _ask(task, steps, 2, done, bedroom, not_found=["Desk"])
    assert walk == [("GotoLocation", "SideTable", None)]


def test_a_walk_that_searches_looks_in_a_closed_container_not_at_the_egg_in_sight() -> None:
    kitchen = {"Egg": (2, 2), "SinkBasin": (2, 3), "Fridge": (8, 1), "GarbageCan": (9, 9)}
    steps = ["Turn around and go find an egg.", "Take the egg."]
    got = _ask("Put a hot egg in the trash bin.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "Fridge", None)]
    steps = ["Turn around and walk to the sink.", "Take the egg."]
    got = _ask("Put a hot egg in the trash bin.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "SinkBasin", None)]


def test_holding_an_object_under_a_lamp_is_looking_at_it_in_the_light() -> None:
    room = {"CD": (2, 2), "Desk": (2, 3), "DeskLamp": (4, 3)}
    steps = ["Take the CD.", "Head to the lamp.", "Hold the disc up to the desk lamp."]
    done = [
        {"action": "PickupObject", "object": "CD"},
        {"action": "GotoLocation", "object": "DeskLamp"},
    ]
    got = _ask("Hold the disc under the table lamp.", steps, 2, done, room)
    assert got == [("ToggleObjectOn", "DeskLamp", None)]


def test_taking_the_pot_out_of_the_fridge_left_open_closes_the_fridge() -> None:
    kitchen = {"Pot": (2, 6), "Fridge": (2, 6), "DishSponge": (5, 5), "SinkBasin": (9, 9)}
    done = [
        {"action": "PickupObject", "object": "DishSponge"},
        {"action": "GotoLocation", "object": "Pot"},
        {"action": "OpenObject", "object": "Fridge"},
        {"action": "PutObject", "object": "DishSponge", "receptacle": "Pot"},
    ]
    steps = ["Put the sponge in the pot in the fridge.", "Pick up the pot with the sponge in it."]
    got = _ask("Put a pot with a sponge in the sink.", steps, 1, done, kitchen)
    assert got == [("PickupObject", "Pot", None), ("CloseObject", "Fridge", None)]


def test_another_cabinet_left_open_does_not_open_the_one_i_stand_at() -> None:
    """The executor opened the first cabinet in vain and walked to another (cells reported):
    taking the mug out of this one still opens it first."""
    first, other = {"x": 2, "y": 7}, {"x": 10, "y": 7}
    done = [
        {"action": "GotoLocation", "object": "Cabinet", "position": first},
        {"action": "OpenObject", "object": "Cabinet", "position": first},
        {"action": "GotoLocation", "object": "Cabinet", "position": other},
    ]
    steps = ["Go to the cabinet on the right.", "Take the mug out of the cabinet."]
    got = _ask("Put two mugs in a cabinet.", steps, 1, done, {"Cabinet": (10, 7)})
    assert got == take_out("Mug", "Cabinet")


@pytest.mark.parametrize(
    ("step", "seen", "meant"),
    [
        # Only a ladle lies on the counter: "the spoon" is the ladle.
        ("Pick up the spoon.", "Ladle", "Ladle"),
        ("Pick up the glass vase.", "Glassbottle", "Glassbottle"),
        ("Pick up the container.", "Bowl", "Bowl"),
        ("Pick up the pump bottle.", "SoapBottle", "SoapBottle"),
        ("Pick up the bottle of lotion.", "SoapBottle", "SoapBottle"),
        ("Pick up the bottle of cleaning spray.", "SprayBottle", "SprayBottle"),
        # Names no class bears (thinkbot.vocabulary: ALFRED train takes by the class taken).
        ("Pick up the textbook from the bed.", "Book", "Book"),
        ("Pick up the media device on the bed.", "CellPhone", "CellPhone"),
        ("Grab the green cleaner on the toilet.", "SprayBottle", "SprayBottle"),
        ("Pick up the laddle from the table.", "Ladle", "Ladle"),
        ("Pick up the plum from the sink.", "Potato", "Potato"),
        ("Pick up the tray on the stove.", "Pan", "Pan"),
        ("Pick up the tray on the shelf.", "Plate", "Plate"),
        ("Pick up the green wash rag on the counter.", "Cloth", "Cloth"),
        ("Pick up the green vegetable closest to the wine.", "Lettuce", "Lettuce"),
        ("Pick up the pear on the counter.", "Apple", "Apple"),
    ],
)
def test_a_name_means_the_class_observed_where_i_stand(step: str, seen: str, meant: str) -> None:
    room = {seen: (2, 2), "CounterTop": (2, 3), "SoapBar": (2, 2), "WineBottle": (2, 2)}
    done = [{"action": "GotoLocation", "object": "CounterTop"}]
    got = _ask("Put it in the sink.", [step], 0, done, room)
    assert got == [("PickupObject", meant, None)]


def test_an_island_is_the_dining_table_when_the_room_has_one() -> None:
    kitchen = {"Apple": (2, 2), "DiningTable": (2, 3), "CounterTop": (8, 8), "Fridge": (9, 1)}
    steps = ["Walk to the kitchen island.", "Put the apple on the island."]
    done = [{"action": "PickupObject", "object": "Apple"}]
    got = _ask("Put an apple on the island.", steps, 0, done, kitchen)
    assert got == [("GotoLocation", "DiningTable", None)]
    del kitchen["DiningTable"]
    # Not in sight: a dining table is looked for first; once none is found, the counter.
    got = _ask("Put an apple on the island.", steps, 0, done, kitchen)
    assert got == [("GotoLocation", "DiningTable", None)]
    got = _ask("Put an apple on the island.", steps, 0, done, kitchen, ["DiningTable"])
    assert got == [("GotoLocation", "CounterTop", None)]


def test_wetting_is_rinsing_and_a_wash_cloth_is_no_washing() -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    assert Verb.CLEAN in parse_step("Wet the sponge in the sink.").verbs
    assert Verb.CLEAN in parse_step("Get the soap wet in the sink.").verbs
    assert Verb.CLEAN not in parse_step("Place the wet soap on the toilet.").verbs
    assert Verb.CLEAN not in parse_step("Pick up the purple wash cloth.").verbs


def test_a_last_put_into_an_appliance_delivers_and_a_next_take_keeps_it_open() -> None:
    kitchen = {"Tomato": (2, 2), "CounterTop": (2, 3), "Microwave": (5, 5), "Fridge": (8, 8)}
    done = [
        {"action": "PickupObject", "object": "Tomato"},
        {"action": "GotoLocation", "object": "Microwave"},
    ]
    steps = ["Take the tomato.", "Put the tomato in the microwave."]
    got = _ask("Cook a tomato in the microwave.", steps, 1, done, kitchen)
    assert got == [
        ("OpenObject", "Microwave", None),
        ("PutObject", "Tomato", "Microwave"),
        ("CloseObject", "Microwave", None),
    ]
    done = [
        {"action": "PickupObject", "object": "Lettuce"},
        {"action": "GotoLocation", "object": "Fridge"},
    ]
    steps = ["Put the lettuce in the fridge.", "Take the knife from the fridge."]
    got = _ask("Put lettuce and a knife in the fridge.", steps, 0, done, kitchen)
    assert got == [("OpenObject", "Fridge", None), ("PutObject", "Lettuce", "Fridge")]


# Each case: the task, its one step, what was done ("action object"), the objects lying
# at (2, 2) beside the place gone to or held, and the sub-goal expected.
@pytest.mark.parametrize(
    ("task", "step", "done", "lying", "expected"),
    [
        # A towel is the HandTowel when both hang there.
        ("Put a towel in the tub.", "Take the towel.", "GotoLocation TowelHolder",
         "Towel HandTowel", "PickupObject HandTowel"),
        # Turning off an unlit lamp to look at the keys is switching it on, not a walk.
        ("Examine the keys by the light of the floor lamp.", "Turn off the floor lamp by the sofa.",
         "PickupObject KeyChain", "Sofa FloorLamp", "ToggleObjectOn FloorLamp"),
        ("Put a clean cloth in the tub.", "Pick up the wash cloth.", "GotoLocation CounterTop",
         "Cloth SinkBasin", "PickupObject Cloth"),
        # What a knife or spoon is like says which one, where both kinds lie.
        ("Put a knife in the sink.", "Pick up the sharp knife.", "GotoLocation CounterTop",
         "Knife ButterKnife", "PickupObject Knife"),
        ("Put the big spoon in the sink.", "Pick up the large spoon.", "GotoLocation CounterTop",
         "Ladle Spoon", "PickupObject Ladle"),
    ],
    ids=[
        "towel-is-the-hand-towel",
        "turn-off-an-unlit-lamp",
        "a-wash-cloth-is-taken-not-washed",
        "a-sharp-knife-is-the-knife",
        "a-large-spoon-is-the-ladle",
    ],
)  # fmt: skip
def test_one_step_read_by_evidence(
    task: str, step: str, done: str, lying: str, expected: str
) -> None:
    action, place = done.split()
    room = {name: (2, 2) for name in lying.split()} | {place: (2, 3)}
    got = _ask(task, [step], 0, [{"action": action, "object": place}], room)
    assert got == [(*expected.split(), None)]


def test_the_walk_names_which_of_the_next_steps_places_is_meant() -> None:
    # GridHome valid_seen 2: "the low table" may be a coffee table or a side table; the walk
    # that leads there says "coffee table", so the keys are fetched from the coffee table even
    # though the ones beside the side table lie nearer it.
    room = {"CoffeeTable": (4, 3), "SideTable": (12, 1), "KeyChain": (12, 1), "ArmChair": (8, 8)}
    room_keys = {**room, "Vase": (4, 4)}
    take = "Take the set of keys off the low table."
    task = "Put a key chain on the armchair."
    got = _ask(task, ["Go to the coffee table.", take], 0, [], room_keys)
    assert got == [("GotoLocation", "CoffeeTable", None)]
    # "Past the side table" only locates the walk: the low table stays as the keys say.
    got = _ask(task, ["Walk past the side table to the low table.", take], 0, [], room_keys)
    assert got == [("GotoLocation", "SideTable", None)]


def test_a_colour_between_a_size_word_and_a_noun_keeps_the_name() -> None:
    # "the small black table" is the "small table": a side table, with a dining table in view.
    room = {"SideTable": (2, 2), "DiningTable": (8, 8), "Apple": (5, 5)}
    steps = ["Walk to the small black table.", "Put the apple on the table."]
    done = [{"action": "PickupObject", "object": "Apple"}]
    assert _ask("Put an apple on a table.", steps, 0, done, room) == [
        ("GotoLocation", "SideTable", None)
    ]
    # Without the size word the colour names nothing: "table" is the dining table.
    steps = ["Walk to the black table.", "Put the apple on the table."]
    assert _ask("Put an apple on a table.", steps, 0, done, room) == [
        ("GotoLocation", "DiningTable", None)
    ]


def test_a_take_said_on_the_sink_is_from_the_counter_when_the_object_lies_away() -> None:
    kitchen = {"SinkBasin": (5, 5), "CounterTop": (5, 9), "Knife": (5, 9), "Fridge": (1, 1)}
    steps = ["Walk to the sink.", "Pick up the knife on the sink."]
    got = _ask("Put a knife in the fridge.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "CounterTop", None)]
    # Seen at the basin, or said to be in it, the knife is in the sink.
    at_sink = {**kitchen, "Knife": (5, 6)}
    assert _ask("Put a knife in the fridge.", steps, 0, [], at_sink) == [
        ("GotoLocation", "SinkBasin", None)
    ]
    inside = ["Walk to the sink.", "Pick up the knife in the sink."]
    assert _ask("Put a knife in the fridge.", inside, 0, [], kitchen) == [
        ("GotoLocation", "SinkBasin", None)
    ]


def test_a_walk_ends_at_the_last_place_it_names() -> None:
    kitchen = {"DiningTable": (2, 2), "CoffeeMachine": (9, 9), "CounterTop": (9, 8)}
    kitchen["Mug"] = (9, 9)
    steps = [
        "Walk to the end of the white table, then turn left and walk to the coffee maker.",
        "Put the mug down.",
    ]
    done = [{"action": "PickupObject", "object": "Mug"}]
    got = _ask("Put a mug in the coffee maker.", steps, 0, done, kitchen)
    assert got == [("GotoLocation", "CoffeeMachine", None)]


def test_what_a_place_is_with_or_below_is_a_landmark() -> None:
    # "the table with the plate on it": the table, not the plate.
    room = {"DiningTable": (2, 2), "Plate": (2, 3), "Pan": (8, 8), "StoveBurner": (8, 8)}
    steps = [
        "Carry the pan to the table with the plate on it.",
        "Put the pan on the table on the edge of the plate.",
    ]
    done = [{"action": "PickupObject", "object": "Pan"}]
    assert _ask("Put a pan on the table.", steps, 0, done, room) == [
        ("GotoLocation", "DiningTable", None)
    ]
    # "the cabinets below the right side sink": side words do not hide the "below".
    bath = {"Cabinet": (2, 2), "SinkBasin": (2, 1), "SprayBottle": (8, 8), "Toilet": (8, 9)}
    steps = ["Face the cabinets below the right side sink.", "Open the door, put the bottle in."]
    done = [{"action": "PickupObject", "object": "SprayBottle"}]
    assert _ask("Put a spray bottle in the cabinet.", steps, 0, done, bath) == [
        ("GotoLocation", "Cabinet", None)
    ]


def test_the_pan_with_the_apple_in_it_is_the_pot_the_apple_went_into() -> None:
    kitchen = {"Pan": (3, 3), "Pot": (17, 11), "Fridge": (1, 9), "CounterTop": (4, 4)}
    steps = ["Put the apple in the pan.", "Pick up the pan with the apple in it."]
    done = done_subgoals(("PutObject", "AppleSliced", "Pot"), ("GotoLocation", "CounterTop"))
    got = _ask("Put a pan with an apple in it in the fridge.", steps, 1, done, kitchen)
    assert got == [("PickupObject", "Pot", None)]
    # Nothing handled yet: "pan" is the Pan.
    got = _ask("Put a pan in the fridge.", ["Pick up the pan."], 0, [], kitchen)
    assert got == [("PickupObject", "Pan", None)]


def test_a_take_place_searched_for_in_vain_is_the_furniture_in_sight() -> None:
    # No desk in the room (searched for, not found): "the desk" is the table in sight.
    room = {"DiningTable": (5, 5), "Sofa": (9, 9)}
    steps = ["Walk to the desk.", "Pick up the watch on the desk."]
    task = "Put a watch on the sofa."
    got = _ask(task, steps, 0, [], room, not_found=["Desk"])
    assert got == [("GotoLocation", "DiningTable", None)]
    # Not searched for yet: the desk is looked for first.
    assert _ask(task, steps, 0, [], room) == [("GotoLocation", "Desk", None)]


def test_walking_to_the_sink_is_to_the_basin_when_the_object_lies_in_it() -> None:
    kitchen = {"SinkBasin": (11, 12), "CounterTop": (8, 12), "Egg": (10, 12), "Fridge": (1, 1)}
    steps = ["Turn left and go to the sink.", "Pick up the egg from behind the knife."]
    # Beside the basin: the egg is on the counter the sink stands in.
    assert _ask("Put an egg in the fridge.", steps, 0, [], kitchen) == [
        ("GotoLocation", "CounterTop", None)
    ]
    # On the basin's own cell: it is in the sink.
    in_basin = {**kitchen, "Egg": (11, 12)}
    assert _ask("Put an egg in the fridge.", steps, 0, [], in_basin) == [
        ("GotoLocation", "SinkBasin", None)
    ]


def test_the_part_of_a_place_keeps_the_preposition_before_it() -> None:
    # "in the middle of the sink": in the sink, though the knife lies away from the basin.
    kitchen = {"SinkBasin": (5, 5), "CounterTop": (5, 9), "Knife": (5, 9), "Fridge": (1, 1)}
    steps = ["Walk to the sink.", "Pick up the knife in the middle of the sink."]
    assert _ask("Put a knife in the fridge.", steps, 0, [], kitchen) == [
        ("GotoLocation", "SinkBasin", None)
    ]


def test_the_sink_not_yet_seen_is_not_the_tub_in_sight() -> None:
    # ALFRED valid_seen 178: the rag taken from the tub, the sink not yet seen. "The sink"
    # is a sink first: the walk goes to the sink, not back to the tub.
    bath = {"BathtubBasin": (7, 14), "Toilet": (8, 8)}
    steps = [
        "Cross the room to face the sink on the left.",
        "Put the cloth in the sink, turn the water on and off and pick the cloth up again.",
    ]
    done = done_subgoals(("GotoLocation", "BathtubBasin"), ("PickupObject", "Cloth"))
    got = _ask("Put a clean cloth on the toilet.", steps, 0, done, bath)
    assert got == [("GotoLocation", "SinkBasin", None)]
    # The tub named as the tub is the tub.
    steps = ["Walk to the tub.", "Rinse the cloth in the tub."]
    got = _ask("Put a clean cloth on the toilet.", steps, 0, done, bath)
    assert got == [("GotoLocation", "BathtubBasin", None)]


def test_the_walk_ends_where_the_put_step_puts_among_the_places_it_names() -> None:
    # "the drawers and shelves", then "open the top drawer below the black shelf, put the
    # card inside": the drawer, the put's own place, not the shelf the walk named last.
    room = {"Drawer": (4, 3), "Shelf": (3, 2), "DiningTable": (9, 9)}
    steps = [
        "Walk to the drawers and shelves that are built into the wall.",
        "Open the top drawer, the one directly below the black empty shelf space, and place"
        " the credit card inside.",
    ]
    done = [{"action": "PickupObject", "object": "CreditCard"}]
    got = _ask("Place a credit card into a drawer.", steps, 0, done, room)
    assert got == [("GotoLocation", "Drawer", None)]


def test_a_rack_is_the_cart_in_a_bathroom_that_has_one() -> None:
    bath = {"Cart": (12, 12), "Shelf": (8, 4), "SoapBar": (8, 4)}
    steps = ["Turn around and walk to the rack.", "Place the soap on the middle rack."]
    done = done_subgoals(("GotoLocation", "Shelf"), ("PickupObject", "SoapBar"))
    assert _ask("Put the soap on the rack.", steps, 0, done, bath) == [
        ("GotoLocation", "Cart", None)
    ]


@pytest.mark.parametrize(
    ("said", "meant"),
    [
        ("magazine", "Book"),
        ("candlestick", "Candle"),
        ("scoop", "Ladle"),
        ("grinder", "PepperShaker"),
    ],
)
def test_names_annotators_give_that_no_class_bears(said: str, meant: str) -> None:
    room = {meant: (3, 3), "CounterTop": (3, 4), "Fridge": (9, 9)}
    done = [{"action": "GotoLocation", "object": "CounterTop"}]
    got = _ask(f"Put the {said} in the fridge.", [f"Pick up the {said}."], 0, done, room)
    assert got == [("PickupObject", meant, None)]


def test_the_task_sentences_narrower_name_wins_over_another_class_in_sight() -> None:
    # "two bars of soap": the soap bottle in the sink is not what "the soap" means.
    bath = {"SoapBottle": (3, 5), "SinkBasin": (3, 5), "Toilet": (13, 13)}
    done = [{"action": "GotoLocation", "object": "SinkBasin"}]
    task = "Place two bars of soap on the back of the toilet."
    got = _ask(task, ["Pick up the soap in the sink."], 0, done, bath)
    assert got == [("PickupObject", "SoapBar", None)]


def _put(obj: str, receptacle: str, x: int, y: int) -> dict[str, object]:
    """A done put with the receptacle's cell, as the agent reports it."""
    return {
        "action": "PutObject",
        "object": obj,
        "receptacle": receptacle,
        "position": {"x": x, "y": y},
    }


def test_the_put_goes_into_the_movable_receptacle_set_down_before() -> None:
    # The bowl went on the shelf; the observed list leaves a delivered object out, yet it
    # is the bowl the watch goes into (ALFRED valid_seen 805-807).
    room = {"Bowl": (20, 8), "Shelf": (20, 8), "Desk": (5, 5)}
    done = [
        {"action": "PickupObject", "object": "Bowl", "position": {"x": 5, "y": 5}},
        {"action": "GotoLocation", "object": "Shelf", "position": {"x": 20, "y": 8}},
        _put("Bowl", "Shelf", 20, 8),
        {"action": "PickupObject", "object": "Watch", "position": {"x": 21, "y": 8}},
    ]
    task = "Place a bowl with a watch on a shelf."
    got = _ask(task, ["Put the watch inside the gray bowl on the shelf."], 0, done, room)
    assert got == [("PutObject", "Watch", "Bowl")]


_PICK_TWO = [
    "Pick up the watch on the table.",
    "Walk to the tv stand.",
    "Put the watch on the tv stand.",
    "Walk to the table.",
    "Pick up the watch on the table.",
    "Walk back to where you put the first watch.",
    "Put the watch to the left of the first one.",
]


def test_the_walk_back_to_where_the_first_one_went_is_no_put() -> None:
    room = {"Dresser": (20, 4), "DiningTable": (10, 20), "Watch": (10, 21), "Sofa": (14, 14)}
    done = [
        {"action": "PickupObject", "object": "Watch", "position": {"x": 10, "y": 21}},
        {"action": "GotoLocation", "object": "Dresser", "position": {"x": 20, "y": 4}},
        _put("Watch", "Dresser", 20, 4),
        {"action": "GotoLocation", "object": "DiningTable", "position": {"x": 10, "y": 20}},
        {"action": "PickupObject", "object": "Watch", "position": {"x": 11, "y": 21}},
    ]
    task = "Put two watches on the tv stand."
    # Not a put at the table: a walk back to the dresser the first watch went on.
    assert _ask(task, _PICK_TWO, 5, done, room) == [("GotoLocation", "Dresser", None)]
    # Without cells (the benchmark's progress) the same: taken elsewhere, another watch.
    plain = [{k: v for k, v in sg.items() if k != "position"} for sg in done]
    assert _ask(task, _PICK_TWO, 5, plain, room) == [("GotoLocation", "Dresser", None)]
    # A watch taken back from where it went (rinsed, chilled) is the same one: no rule.
    back = [*plain[:3], {"action": "PickupObject", "object": "Watch"}]
    assert _ask(task, _PICK_TWO, 5, back, room) != [("GotoLocation", "Dresser", None)]


@pytest.mark.parametrize(
    ("text", "puts"),
    [
        ("Walk back to where you put the first watch.", False),
        ("Put the egg on the plate you just put in there.", True),
        ("Open the cabinet in front of you, place the knife inside.", True),
    ],
)
def test_a_put_told_of_is_not_the_steps_verb(text: str, puts: bool) -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    assert (Verb.PUT in parse_step(text).verbs) is puts


@pytest.mark.parametrize(
    ("seen", "not_found", "meant"),
    [
        ({"Cup": (4, 12), "Mug": (4, 15)}, [], "Mug"),  # the cup nearer: still the mug
        ({"Cup": (4, 12)}, [], "Mug"),  # no mug in sight: look for one
        ({"Cup": (4, 12)}, ["Mug"], "Cup"),  # searched for in vain: the cup is meant
    ],
)
def test_a_mug_is_a_mug_unless_none_is_found(
    seen: dict[str, tuple[int, int]], not_found: list[str], meant: str
) -> None:
    room = {"CoffeeMachine": (4, 11), "CounterTop": (4, 12), "Microwave": (9, 3), **seen}
    done = [{"action": "GotoLocation", "object": "CoffeeMachine"}]
    task = "Put a heated mug on the coffee machine."
    got = _ask(task, ["Pick up the mug on the coffee machine."], 0, done, room, not_found)
    assert got == [("PickupObject", meant, None)]


def test_a_drawer_in_the_dresser_is_the_drawer() -> None:
    room = {"Dresser": (16, 3), "Drawer": (17, 4), "Sofa": (5, 9)}
    done = [
        {"action": "PickupObject", "object": "Newspaper"},
        {"action": "GotoLocation", "object": "Dresser"},
    ]
    got = _ask(
        "Put a paper in a drawer.", ["Put the paper in a drawer in the dresser."], 0, done, room
    )
    assert ("PutObject", "Newspaper", "Drawer") in got


@pytest.mark.parametrize(
    ("task", "meant"),
    [
        ("Put two boxes on the coffee table.", "CoffeeTable"),  # the task's narrower name
        ("Put two boxes on a table.", "DiningTable"),  # no narrower name: the step's
        ("Put two boxes on the counter.", "DiningTable"),  # "table" is a counter last
    ],
)
def test_the_tasks_destination_names_the_steps_vaguer_place(task: str, meant: str) -> None:
    # ALFRED valid_seen, Box-None-CoffeeTable-213: "the long, short brown table" was the
    # dining table in sight, not the coffee table of the task sentence.
    room = {"DiningTable": (3, 3), "CoffeeTable": (9, 9), "CounterTop": (2, 2), "Sofa": (8, 1)}
    steps = ["Take the box from the sofa.", "Walk to the table.", "Put the box on the table."]
    done = done_subgoals(("PickupObject", "Box"))
    assert _ask(task, steps, 1, done, room) == [("GotoLocation", meant, None)]
    # A box that is no delivery (the task moves something else) keeps the step's reading.
    got = _ask("Put a watch on the coffee table.", steps, 1, done, room)
    assert got == [("GotoLocation", "DiningTable", None)]


def test_a_bar_is_soap_and_a_bench_a_shelf() -> None:
    from thinkbot.models.completer.parser import parse_step

    assert parse_step("grab the pink bar by the sink").mentions[0].candidates == (C.SoapBar,)
    assert parse_step("Put the box on the bench.").mentions[1].candidates == (C.Shelf,)
    # The towel bar keeps its own, longer name.
    assert parse_step("Hang the towel on the towel bar.").mentions[-1].candidates[0] is (
        C.TowelHolder
    )
    bath = {"SoapBar": (2, 2), "SinkBasin": (2, 3), "BathtubBasin": (8, 8)}
    done = done_subgoals(("GotoLocation", "SinkBasin"))
    task = "wash the pink bar by the sink, put the pink bar in the tub"
    got = _ask(task, ["walk to the sink", "grab the pink bar by the sink"], 1, done, bath)
    assert got == [("PickupObject", "SoapBar", None)]


def test_the_put_clause_that_names_the_tasks_vessel_goes_into_it() -> None:
    # ALFRED valid_seen, Ladle-Plate-CounterTop-4: the spoon went into the cabinet, not onto
    # the plate inside it; then the plate was taken without the spoon.
    room = {"Cabinet": (4, 5), "SinkBasin": (4, 4), "CounterTop": (6, 3)}
    done = done_subgoals(("PickupObject", "Spoon"), ("GotoLocation", "Cabinet"))
    step = (
        "Open the lower left cabinet under the sink and put the spoon on the black plate "
        "inside the cabinet."
    )
    steps = ["Walk to the sink.", step, "Pick up the plate from the cabinet."]
    got = _ask("Place a plate with a spoon on a counter.", steps, 1, done, room)
    assert got == [("OpenObject", "Cabinet", None), ("PutObject", "Spoon", "Plate")]
    # With no vessel in the task, the container is where it goes (ALFRED's expert puts the
    # knife "on the plate in the microwave" into the microwave).
    done = done_subgoals(("PickupObject", "Knife"), ("GotoLocation", "Microwave"))
    step = "Open the microwave and place the knife on the plate in the microwave."
    got = _ask("Put a knife in the microwave.", ["Walk to it.", step], 1, done, KITCHEN)
    assert ("PutObject", "Knife", "Microwave") in got


def test_a_walk_said_with_a_put_before_a_put_is_the_walk() -> None:
    # ALFRED valid_seen, Cup-None-Microwave-17: "go to the microwave. Put the cup in the
    # microwave." at the fridge put the cup back in the fridge.
    done = done_subgoals(("PickupObject", "Cup"), ("GotoLocation", "Fridge"))
    steps = [
        "Turn left and go to the microwave. Put the cup in the microwave.",
        "Put the cup in the microwave and shut the microwave door.",
    ]
    task = "Take the cup out of the microwave, put it in the fridge, back in the microwave."
    assert _ask(task, steps, 0, done, KITCHEN) == [("GotoLocation", "Microwave", None)]
    # The last step, or one with no put after it, is read as the put itself.
    got = _ask(task, steps[:1], 0, done, KITCHEN)
    assert "PutObject" in [action for action, _, _ in got]


def test_the_counter_is_a_table_only_once_no_table_is_found() -> None:
    # ALFRED valid_seen, Fork-Mug-DiningTable-18: "the table" with only the counter in
    # sight was the counter; the dining table was not looked for.
    room = {"CounterTop": (4, 4), "CoffeeMachine": (4, 5), "SinkBasin": (6, 4)}
    done = done_subgoals(("PickupObject", "Mug"))
    steps = ["Head towards the table on the left.", "Place the cup on the table."]
    got = _ask("Place the cup with the fork on the table.", steps, 0, done, room)
    assert got == [("GotoLocation", "DiningTable", None)]
    every_table = ["DiningTable", "SideTable", "CoffeeTable", "Desk"]
    got = _ask("Place the cup with the fork on the table.", steps, 0, done, room, every_table)
    assert got == [("GotoLocation", "CounterTop", None)]


def test_the_gerund_of_a_state_verb_does_the_state() -> None:
    # ALFRED valid_seen, AppleSliced-None-GarbageCan-25: "after cooling it" never cooled.
    from tests.subgoals import cool_chain
    from thinkbot.models.completer.parser import Verb, parse_step

    assert Verb.HEAT in parse_step("Take the mug out after heating it.").verbs
    assert Verb.CLEAN in parse_step("Turn off the water after rinsing the fork.").verbs
    done = done_subgoals(("PickupObject", "AppleSliced"), ("GotoLocation", "Fridge"))
    step = "Remove the apple after cooling it on the top shelf in the refrigerator."
    got = _ask("Throw out a chilled piece of apple.", [step], 0, done, KITCHEN)
    assert got == cool_chain("AppleSliced")


def test_the_walk_to_take_a_floor_thing_or_a_hand_towel_ends_where_it_is_kept() -> None:
    # A plunger stands on the floor by the toilet: the walk is to the plunger itself, though
    # the step names the toilet (ALFRED train: 60 of 60 such walks).
    bath = {"Plunger": (4, 7), "Toilet": (4, 4), "CounterTop": (8, 8)}
    steps = ["Turn left and walk to the toilet.", "Pick up the plunger next to the toilet."]
    got = _ask("Put a plunger in the cabinet.", steps, 0, [], bath)
    assert got == [("GotoLocation", "Plunger", None)]
    # A hand towel hangs on its holder, even where the holder was not observed and the step
    # calls it the towel rack (the TowelHolder first): ALFRED train 384 of 393.
    bath = {"HandTowel": (4, 7), "CounterTop": (4, 4), "Toilet": (8, 8)}
    steps = ["Turn right to face the mirror.", "Take the towel from the towel rack."]
    got = _ask("Put a towel on the toilet.", steps, 0, [], bath)
    assert got == [("GotoLocation", "HandTowelHolder", None)]
    # Seen lying on the place the steps name, it is taken there (GridHome's towels on the
    # counter, its basket ball on the dresser).
    bath = {"HandTowel": (4, 4), "CounterTop": (4, 4), "Toilet": (8, 8)}
    steps = ["Turn around and go to the countertop.", "Grab a towel."]
    got = _ask("Put a towel on the toilet.", steps, 0, [], bath)
    assert got == [("GotoLocation", "CounterTop", None)]
    # Another object to take keeps the place the step names.
    bath = {"SoapBar": (4, 5), "Toilet": (4, 4), "CounterTop": (8, 8)}
    steps = ["Turn left and walk to the toilet.", "Pick up the soap on the toilet."]
    got = _ask("Put a bar of soap in the cabinet.", steps, 0, [], bath)
    assert got == [("GotoLocation", "Toilet", None)]


@pytest.mark.parametrize(
    ("named", "room", "meant"),
    [
        # ALFRED train, walks before a put on "the shelf" where none was found: a side table
        # 105 times with a counter and a side table in sight, a cart 67 with a cart.
        ("shelf", "CounterTop SideTable", "SideTable"),
        ("shelf", "CounterTop Cart", "Cart"),
        ("shelf", "CounterTop", "CounterTop"),
        # "The dresser" with none found: the shelf 16 times with a desk and a shelf in sight.
        ("dresser", "Desk Shelf", "Shelf"),
        ("dresser", "Desk SideTable", "Desk"),
    ],
)
def test_a_put_place_searched_for_in_vain_is_its_likeliest_stand_in(
    named: str, room: str, meant: str
) -> None:
    cells = {cls: (2 + 3 * i, 5) for i, cls in enumerate(room.split())} | {"Watch": (9, 9)}
    steps = [f"Walk to the {named}.", f"Put the watch on the {named}."]
    done = [{"action": "PickupObject", "object": "Watch"}]
    got = _ask(f"Put a watch on the {named}.", steps, 0, done, cells, not_found=[named.title()])
    assert got == [("GotoLocation", meant, None)]


def test_a_take_on_the_rim_of_the_tub_walks_to_the_object_itself() -> None:
    # The tub's rim is no receptacle ALFRED's expert walks to: "on the edge of the tub" is
    # walked to the soap itself (train 188 of 203), "in the tub" to the basin.
    bath = {"SoapBar": (4, 5), "BathtubBasin": (4, 4), "Toilet": (8, 8)}
    walk = "Turn left and walk to the bath tub."
    for take, meant in [
        ("Pick up the soap on the edge of the tub.", "SoapBar"),
        ("Pick up the soap from the side of the tub.", "SoapBar"),
        ("Pick up the soap in the tub.", "BathtubBasin"),
    ]:
        got = _ask("Put a bar of soap on the toilet.", [walk, take], 0, [], bath)
        assert got == [("GotoLocation", meant, None)], take


def test_a_take_from_the_tv_stand_walks_to_the_object_on_it() -> None:
    # ALFRED's expert never walks to a TV stand (0 of 67,778 train walks): the walk before
    # "take the keys from the TV stand" is to the keys; from the table, to the table.
    room = {"KeyChain": (4, 5), "TVStand": (4, 4), "CoffeeTable": (6, 5), "Sofa": (9, 9)}
    walk = "Turn left and walk to the TV stand."
    got = _ask("Put the keys on the sofa.", [walk, "Take the keys from the TV stand."], 0, [], room)
    assert got == [("GotoLocation", "KeyChain", None)]
    take = "Take the keys from the coffee table."
    got = _ask("Put the keys on the sofa.", [walk, take], 0, [], room)
    assert got == [("GotoLocation", "CoffeeTable", None)]


def test_a_walk_to_the_toaster_ends_at_the_counter_it_stands_on() -> None:
    # ALFRED's expert never walks to a toaster (0 of 67,778 train walks): to its counter.
    kitchen = {"Knife": (4, 4), "Toaster": (4, 4), "CounterTop": (5, 5), "Fridge": (9, 9)}
    steps = ["Walk to the toaster.", "Pick up the knife next to the toaster."]
    got = _ask("Put a knife in the fridge.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "CounterTop", None)]


def test_to_microwave_is_a_walk_unless_an_object_follows() -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    # "walk forward to microwave": the place; "to microwave the egg": the verb.
    assert Verb.HEAT not in parse_step("turn right, walk forward to microwave").verbs
    assert Verb.HEAT in parse_step("Go to the counter to microwave the egg.").verbs
    assert Verb.HEAT in parse_step("Microwave the potato.").verbs
    kitchen = {"Microwave": (4, 4), "Fridge": (8, 8), "CounterTop": (5, 5)}
    done = [{"action": "PickupObject", "object": "Potato"}]
    steps = ["turn right, walk forward to microwave", "put potato in microwave"]
    got = _ask("cook a chilled potato", steps, 0, done, kitchen)
    assert got == [("GotoLocation", "Microwave", None)]


@pytest.mark.parametrize(
    ("step", "lying", "meant"),
    [
        ("Pick up the silver knife.", "Knife ButterKnife", "ButterKnife"),
        ("Pick up the spoon with the long handle.", "Spoon Ladle", "Ladle"),
        ("Pick up the cup with coffee in it.", "Cup Mug", "Mug"),
        ("Pick up the cup from the coffee maker.", "Cup Mug CoffeeMachine", "Mug"),
        ("Pick up a yellow bottle.", "SoapBottle SprayBottle", "SprayBottle"),
        ("Pick up the glass vase.", "Vase Glassbottle", "Glassbottle"),
        # A word about the landmark says nothing of the thing taken.
        ("Pick up the knife next to the silver bowl.", "Knife ButterKnife Bowl", "Knife"),
    ],
)
def test_words_of_the_mention_pick_one_of_the_classes_in_sight(
    step: str, lying: str, meant: str
) -> None:
    room = {name: (2, 2) for name in lying.split()} | {"CounterTop": (2, 3)}
    done = [{"action": "GotoLocation", "object": "CounterTop"}]
    got = _ask("Put it in the sink.", [step], 0, done, room)
    assert got == [("PickupObject", meant, None)]


@pytest.mark.parametrize(
    ("put", "scene", "surface"),
    [
        ("Put the candle to the left of the sink.", {"SinkBasin": (4, 4)}, "CounterTop"),
        ("Place the towel between the two sinks.", {"SinkBasin": (4, 4)}, "CounterTop"),
        ("Set the candle in front of the coffee maker.", {"CoffeeMachine": (4, 4)}, "CounterTop"),
        # The microwave stands on a side table: the thing goes beside it there.
        ("Put it next to the microwave.", {"Microwave": (8, 8), "SideTable": (8, 9)}, "SideTable"),
        # Under the sink is no place beside it: the landmark's own class stands.
        ("Put the soap under the sink.", {"SinkBasin": (4, 4)}, "SinkBasin"),
    ],
)
def test_a_put_beside_a_fixture_goes_on_the_surface_it_stands_on(
    put: str, scene: dict[str, tuple[int, int]], surface: str
) -> None:
    # PUT_BESIDE: ALFRED train, beside the sink the CounterTop 89 times and the basin 9.
    room = {"CounterTop": (5, 5), "Fridge": (9, 9), **scene}
    done = [{"action": "PickupObject", "object": "Candle"}]
    got = _ask("Put a candle on the counter.", ["Walk to the sink.", put], 0, done, room)
    assert got == [("GotoLocation", surface, None)]


def test_a_counter_passed_on_the_way_does_not_say_which_table() -> None:
    # The walk ends at the last place it names: the counter is only passed.
    kitchen = {"Kettle": (2, 8), "DiningTable": (2, 9), "CounterTop": (7, 2), "Fridge": (9, 9)}
    steps = [
        "Turn around, turn left at the counter, turn left at the window to face the table.",
        "Pick up the kettle from the table.",
    ]
    got = _ask("Put a kettle in the fridge.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "DiningTable", None)]
    # Named last, the counter is where the walk ends ("the table" may be the counter).
    steps = ["Walk past the table to the counter.", "Pick up the kettle from the table."]
    kitchen = {**kitchen, "Kettle": (7, 3)}
    got = _ask("Put a kettle in the fridge.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "CounterTop", None)]


def test_a_put_goes_into_a_movable_receptacle_only_in_a_task_that_carries_things_in_one() -> None:
    # ALFRED valid_seen AppleSliced-None-DiningTable-1: "place the knife in the bowl on the
    # table" after slicing is, for ALFRED's expert, a put on the table (FILLED_IN_VESSEL_TASKS).
    room = {"Bowl": (3, 3), "DiningTable": (3, 4), "Apple": (4, 4), "Microwave": (9, 1)}
    done = done_subgoals(
        ("GotoLocation", "DiningTable"), ("PickupObject", "Knife"), ("SliceObject", "Apple")
    )
    steps = [
        "Go to the table.",
        "Pick up the knife.",
        "Slice the apple.",
        "Place the knife in the bowl on the table.",
        "Pick up a slice of apple.",
        "Heat the apple slice in the microwave and put it on the table.",
    ]
    task = "Put a heated apple slice on the table."
    assert _ask(task, steps, 3, done, room) == [("PutObject", "Knife", "DiningTable")]
    # With no furniture named, the table the bowl stands on.
    bare = [*steps[:3], "Put the knife in the bowl.", *steps[4:]]
    assert _ask(task, bare, 3, done, room) == [("PutObject", "Knife", "DiningTable")]
    # A later step that takes the bowl: the task carries things in it.
    later = [*steps[:4], "Pick up the bowl with the apple slice.", *steps[5:]]
    assert _ask(task, later, 3, done, room) == [("PutObject", "Knife", "Bowl")]
    # A task that names the bowl as its vessel: the knife goes into it.
    vessel = "Put a bowl with a knife and an apple slice on the table."
    assert _ask(vessel, steps, 3, done, room) == [("PutObject", "Knife", "Bowl")]
    # Any held thing: "on the plate in the microwave" of a placing task is the microwave.
    kitchen = {"Plate": (9, 1), "Microwave": (9, 1), "Tomato": (2, 2), "CounterTop": (2, 3)}
    heat = ["Pick up the tomato.", "Place the tomato on the plate in the microwave."]
    done = done_subgoals(("PickupObject", "Tomato"), ("GotoLocation", "Microwave"))
    got = _ask("Put a tomato in the microwave.", heat, 1, done, kitchen)
    assert got == [
        ("OpenObject", "Microwave", None),
        ("PutObject", "Tomato", "Microwave"),
        ("CloseObject", "Microwave", None),
    ]


def test_take_a_left_and_get_to_are_walks_not_takes() -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    for walk in (
        "Turn right, take a left at the wall and walk to the counter.",
        "Take another right and stop at the table.",
        "Walk forward until you get to the counter.",
    ):
        assert Verb.PICKUP not in parse_step(walk).verbs, walk
    # The verbs still take: "take the apple", "get the knife".
    assert Verb.PICKUP in parse_step("Take the apple to the left of the sink.").verbs
    assert Verb.PICKUP in parse_step("Get the knife from the drawer.").verbs
    kitchen = {"Apple": (4, 4), "CounterTop": (4, 5), "Fridge": (9, 9)}
    steps = ["Turn right and take a left to get to the counter.", "Pick up the apple."]
    got = _ask("Put an apple in the fridge.", steps, 0, [], kitchen)
    assert got == [("GotoLocation", "CounterTop", None)]


def test_a_put_naming_no_place_after_a_slice_sets_down_on_what_the_food_lies_on() -> None:
    # ALFRED's walk before a slice goes to the food itself; "put the knife on the loaf" then
    # names no receptacle: the knife goes on the counter the loaf lies on.
    room = {"Bread": (3, 3), "CounterTop": (3, 4), "Fridge": (8, 8), "Microwave": (9, 1)}
    done = done_subgoals(
        ("GotoLocation", "CounterTop"),
        ("PickupObject", "Knife"),
        ("GotoLocation", "Bread"),
        ("SliceObject", "Bread"),
    )
    steps = ["Go to the counter.", "Take the knife.", "Go to the bread.", "Slice the bread."]
    steps += ["Put the knife on the loaf.", "Take a slice of bread."]
    task = "Put a cold slice of bread in the microwave."
    assert _ask(task, steps, 4, done, room) == [("PutObject", "Knife", "CounterTop")]
    # Standing at a food not sliced, or with only a closed container under it: nothing.
    assert _ask(task, steps, 4, done[:3], room) == []
    shut = {"Bread": (3, 3), "Fridge": (3, 4), "Microwave": (9, 1)}
    assert _ask(task, steps, 4, done, shut) == []


def test_turn_left_towards_the_lamp_on_the_desk_switches_nothing() -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    # "turn" then a direction is a walk's turn; "on" later is where the lamp stands.
    assert Verb.TOGGLE_ON not in parse_step("Turn left towards the lamp on the desk.").verbs
    assert Verb.TOGGLE_ON in parse_step("Turn around and turn on the lamp.").verbs
    assert Verb.TOGGLE_ON in parse_step("Turn the lamp on.").verbs
    room = {"DeskLamp": (4, 4), "Desk": (4, 5), "Bed": (9, 9)}
    done = [{"action": "PickupObject", "object": "Book"}]
    steps = ["Turn left towards the lamp on the desk.", "Turn on the lamp."]
    got = _ask("Look at a book by the light of the lamp.", steps, 0, done, room)
    assert got == [("GotoLocation", "DeskLamp", None)]


def test_sink_and_microwave_is_a_place_not_the_verb() -> None:
    from thinkbot.models.completer.parser import Verb, parse_step

    walk = "Turn around to face the counter between the sink and microwave."
    assert Verb.HEAT not in parse_step(walk).verbs
    assert Verb.HEAT in parse_step("Put the egg in and microwave it.").verbs
    assert Verb.HEAT in parse_step("Then microwave the potato.").verbs


def test_the_second_of_two_unnamed_things_is_of_the_class_of_the_first() -> None:
    # ALFRED valid_seen Vase-None-Desk-204: "put two items on a desk", then "pick the
    # yellow object up off the TV stand" after the first vase was put on the desk.
    room = {"Vase": (2, 2), "TVStand": (2, 3), "Desk": (8, 8), "Statue": (2, 2)}
    done = done_subgoals(
        ("GotoLocation", "Shelf"),
        ("PickupObject", "Vase"),
        ("GotoLocation", "Desk"),
        ("PutObject", "Vase", "Desk"),
        ("GotoLocation", "TVStand"),
    )
    steps = ["Go to the shelf.", "Pick up the blue object.", "Go to the desk."]
    steps += ["Put it on the desk.", "Go to the TV stand.", "Pick the yellow object up."]
    assert _ask("Put two items on a desk.", steps, 5, done, room) == [
        ("PickupObject", "Vase", None)
    ]
    # A task that moves one thing: nothing is known to take.
    assert _ask("Put an item on a desk.", steps, 5, done, room) == []


def test_a_take_naming_nothing_known_after_one_slice_takes_a_piece_of_it() -> None:
    # ALFRED train: "pick up a slice of the pear" (a pear is no class; the apple was sliced).
    room = {"Apple": (2, 2), "CounterTop": (2, 3), "Microwave": (8, 8)}
    done = done_subgoals(("PickupObject", "Knife"), ("SliceObject", "Apple"))
    done += done_subgoals(("PutObject", "Knife", "CounterTop"))
    steps = ["Take the knife.", "Slice the pear.", "Put the knife down.", "Pick up a slice."]
    task = "Put a heated slice of fruit on the counter."
    assert _ask(task, steps, 3, done, room) == [("PickupObject", "AppleSliced", None)]
    # Nothing sliced yet: nothing is known to take.
    assert _ask(task, steps, 3, done[:1] + done[2:], room) == []


def test_what_a_put_puts_is_not_where_it_goes() -> None:
    # ALFRED valid_seen Spoon-Cup-SinkBasin-6: holding the cup called a bowl, "put the bowl
    # and the spoon in the sink" puts the cup in the sink, not into a bowl in sight.
    room = {"Bowl": (2, 2), "SinkBasin": (5, 5), "CounterTop": (5, 6)}
    done = done_subgoals(("PickupObject", "Spoon"), ("PutObject", "Spoon", "Cup"))
    done += done_subgoals(("PickupObject", "Cup"), ("GotoLocation", "SinkBasin"))
    steps = ["Pick up the spoon.", "Put it in the bowl.", "Pick up the bowl."]
    steps += ["Go to the sink.", "Put the bowl and the spoon in the sink."]
    task = "Move the bowl with the spoon into the sink."
    assert _ask(task, steps, 4, done, room) == [("PutObject", "Cup", "SinkBasin")]
    # The walk before it goes to the sink too, not to the bowl the put step names first.
    walk = ["Pick up the spoon.", "Put it in the bowl.", "Pick up the bowl.", "Walk left."]
    walk += ["Put the bowl and the spoon in the sink."]
    assert _ask(task, walk, 3, done[:3], room) == [("GotoLocation", "SinkBasin", None)]
    # "Put the spoon in the bowl" names the bowl after what is put: it is the place.
    done = done_subgoals(("PickupObject", "Spoon"), ("GotoLocation", "Bowl"))
    assert _ask(task, ["Take the spoon.", "Put the spoon in the bowl."], 1, done, room) == [
        ("PutObject", "Spoon", "Bowl")
    ]


def test_a_put_into_a_name_of_two_classes_means_the_one_handled_before() -> None:
    # ALFRED train Apple-Pot-Fridge-26: the pot was put in the fridge; "put the apple in
    # the pan in the fridge" means it, not the pan in sight.
    room = {"Pot": (3, 3), "Pan": (8, 8), "Fridge": (3, 2), "Apple": (5, 5)}
    done = done_subgoals(
        ("PickupObject", "Pot"), ("PutObject", "Pot", "Fridge"), ("PickupObject", "Apple")
    )
    steps = ["Pick up the pan.", "Put it in the fridge.", "Pick up the apple."]
    steps += ["Put the apple in the pan in the fridge."]
    task = "Put an apple in a pan in the fridge."
    got = _ask(task, steps, 3, done, room)
    assert got == [("OpenObject", "Fridge", None), ("PutObject", "Apple", "Pot")]


def test_a_ring_on_the_wall_is_the_towel_holder_and_a_roll_holder_the_paper_hanger() -> None:
    bath = {"Cloth": (2, 2), "HandTowelHolder": (2, 3), "CounterTop": (5, 5), "SinkBasin": (5, 5)}
    steps = ["Walk to the sink.", "Take the wash cloth off of the metal ring on the wall."]
    got = _ask("Put a cloth in the tub.", steps, 0, [], bath)
    assert got == [("GotoLocation", "HandTowelHolder", None)]
    toilet = {"Toilet": (3, 3), "ToiletPaperHanger": (3, 5), "CounterTop": (8, 8)}
    done = [{"action": "PickupObject", "object": "ToiletPaper"}]
    steps = ["Walk to the toilet.", "Put the toilet paper on the roll holder."]
    got = _ask("Put toilet paper on the hanger.", steps, 0, done, toilet)
    assert got == [("GotoLocation", "ToiletPaperHanger", None)]


def test_a_pot_a_cell_from_the_burner_named_by_the_walk_is_on_the_burner() -> None:
    # A thing on a burner maps up to a cell away; by the sink it would be the counter.
    kitchen = {"Pot": (4, 4), "StoveBurner": (4, 5), "CounterTop": (6, 6), "Fridge": (9, 9)}
    got = _ask(
        "Put a pot in the fridge.", ["Walk to the stove.", "Pick up the pot."], 0, [], kitchen
    )
    assert got == [("GotoLocation", "StoveBurner", None)]
    far = {**kitchen, "Pot": (4, 2)}
    got = _ask("Put a pot in the fridge.", ["Walk to the stove.", "Pick up the pot."], 0, [], far)
    assert got == [("GotoLocation", "CounterTop", None)]


@pytest.mark.parametrize(
    ("step", "expected"),
    [
        ("Stand the bat up on the bed.", [("PutObject", "BaseballBat", "Bed")]),
        ("Lay the bat down on the bed.", [("PutObject", "BaseballBat", "Bed")]),
        ("Lean the bat on the bed.", [("PutObject", "BaseballBat", "Bed")]),
        # "Stand up" and then no object is a walk.
        ("Stand up and walk to the bed.", [("GotoLocation", "Bed", None)]),
    ],
)
def test_a_step_that_opens_with_stand_lay_or_lean_and_an_object_puts_it(
    step: str, expected: list[tuple[str, str, str | None]]
) -> None:
    room = {"Bed": (5, 5), "Desk": (1, 1)}
    done = done_subgoals(("PickupObject", "BaseballBat"), ("GotoLocation", "Bed"))
    assert _ask("Put a bat on the bed.", [step], 0, done, room) == expected


@pytest.mark.parametrize("step", ["Pickup the soap in the trash.", "picks up the soap"])
def test_pickup_and_picks_are_take_verbs(step: str) -> None:
    room = {"SoapBar": (2, 2), "GarbageCan": (2, 2), "Toilet": (6, 6)}
    done = done_subgoals(("GotoLocation", "GarbageCan"))
    assert _ask("Put a clean bar of soap on the toilet.", [step], 0, done, room) == [
        ("PickupObject", "SoapBar", None)
    ]


def test_a_pull_takes_a_movable_thing_and_opens_no_take_of_furniture() -> None:
    room = {"Tomato": (2, 2), "GarbageCan": (2, 2), "Fridge": (6, 6), "Drawer": (4, 4)}
    done = done_subgoals(("GotoLocation", "GarbageCan"))
    task = "Put a cold tomato in the garbage can."
    got = _ask(task, ["Pull out the tomato that is in the garbage bin."], 0, done, room)
    assert got == [("PickupObject", "Tomato", None)]
    # "Pull out the drawer" takes nothing.
    got = _ask(task, ["Pull out the drawer."], 0, done_subgoals(("GotoLocation", "Drawer")), room)
    assert ("PickupObject", "Tomato", None) not in got


def test_a_slice_naming_no_food_i_know_slices_the_food_i_walked_to() -> None:
    # "Cut the round fruit in the sink with the knife" after the walk to the potato.
    room = {"Potato": (2, 2), "SinkBasin": (2, 2), "Apple": (6, 6)}
    done = done_subgoals(("PickupObject", "Knife"), ("GotoLocation", "Potato"))
    step = "Cut the round fruit in the sink with the knife."
    task = "Put a slice of something in the fridge."
    assert _ask(task, ["Take the knife.", step], 1, done, room) == [("SliceObject", "Potato", None)]


def test_a_walk_to_the_desk_before_a_put_in_its_drawer_ends_at_the_drawer() -> None:
    office = {"Desk": (4, 4), "Drawer": (4, 5), "Bed": (9, 9)}
    done = [{"action": "PickupObject", "object": "Pen"}]
    steps = ["Turn right and go to the desk.", "Put the pen in the top drawer of the desk."]
    got = _ask("Put a pen in a drawer.", steps, 0, done, office)
    assert got == [("GotoLocation", "Drawer", None)]
    # Put on the desk: the desk, as the walk says.
    steps = ["Turn right and go to the desk.", "Put the pen on the desk by the drawer."]
    got = _ask("Put a pen on the desk.", steps, 0, done, office)
    assert got == [("GotoLocation", "Desk", None)]
    # "The drawer of the fridge" after a walk to the fridge: its inside.
    kitchen = {"Fridge": (4, 4), "Drawer": (4, 6), "CounterTop": (8, 8)}
    done = [{"action": "PickupObject", "object": "Apple"}]
    steps = ["Walk to the fridge.", "Put the apple in the bottom drawer of the fridge."]
    got = _ask("Put a chilled apple in the microwave.", steps, 0, done, kitchen)
    assert got == [("GotoLocation", "Fridge", None)]
    # A shelf of the desk, with a shelf in sight: the Shelf; the cart's shelf is the cart.
    office = {"Desk": (4, 4), "Shelf": (4, 5), "Cart": (8, 2), "Bed": (9, 9)}
    done = [{"action": "PickupObject", "object": "Book"}]
    for furniture, meant in (("desk", "Shelf"), ("cart", "Cart")):
        steps = [f"Go to the {furniture}.", f"Put the book on the top shelf of the {furniture}."]
        got = _ask("Put a book away.", steps, 0, done, office)
        assert got == [("GotoLocation", meant, None)], furniture


def test_the_bed_table_and_the_bed_stool_are_the_night_stand() -> None:
    # No side table in the room (searched for in vain): the dresser stands in for it.
    bedroom = {"Desk": (3, 3), "Dresser": (8, 8), "Bed": (8, 5)}
    done = [{"action": "PickupObject", "object": "AlarmClock"}]
    steps = ["Turn right and head towards the bed table.", "Drop the clock on the table."]
    got = _ask("Put a clock on the dresser.", steps, 0, done, bedroom, not_found=["SideTable"])
    assert got == [("GotoLocation", "Dresser", None)]
    room = {"SideTable": (2, 2), "Book": (2, 2), "Bed": (5, 5), "Desk": (9, 9)}
    steps = ["Turn around towards the bed stool.", "Pick up the book."]
    got = _ask("Put a book on the desk.", steps, 0, [], room)
    assert got == [("GotoLocation", "SideTable", None)]


def test_a_take_place_searched_for_in_vain_walks_to_the_object_in_sight() -> None:
    # ALFRED valid_seen 559: no table in the room; the ladle is in sight on the counter,
    # with a drawer below it that maps nearer than the counter.
    kitchen = {
        "Ladle": (5, 14),
        "Drawer": (6, 14),
        "CounterTop": (7, 12),
        "Fridge": (17, 6),
        "SinkBasin": (12, 18),
    }
    steps = ["Walk to face small table.", "Pick up ladle from table."]
    task = "Put a clean ladle on the counter."
    # Not searched for yet: the table is looked for first.
    assert _ask(task, steps, 0, [], kitchen) == [("GotoLocation", "DiningTable", None)]
    # The dining table searched for in vain, or the side table the name may mean next:
    # the walk goes to the counter the ladle lies on, not to the drawer nor another table.
    for searched in ("DiningTable", "SideTable"):
        got = _ask(task, steps, 0, [], kitchen, not_found=[searched])
        assert got == [("GotoLocation", "CounterTop", None)]
    # A burner a layout omits is not seen yet, not missing: the pan is taken off the stove.
    stove = {"Pan": (5, 14), "CounterTop": (6, 14), "Fridge": (17, 6)}
    steps = ["Go to the stove.", "Take the pan from the stove."]
    got = _ask("Put a cold pan on the counter.", steps, 0, [], stove, not_found=["StoveBurner"])
    assert got == [("GotoLocation", "StoveBurner", None)]
