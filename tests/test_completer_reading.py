"""Reading steps by evidence (issue 13): each rule the error analysis of ALFRED train and
valid_seen found, on a small scene of its own; every test fails without its rule."""

from __future__ import annotations

from tests.test_completer_goal import _ask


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
