"""GridHome's class table: ALFRED-derived receptacle pairs merged in, appended map channels."""

from __future__ import annotations

from thinkbot.sim.capabilities import (
    CLASSES,
    MAP_CLASSES,
    PICKUPABLE_CLASSES,
    ROOM_OBJECTS,
    alfred_statistics,
)

# The semantic-map channel order trained localizers were built on (81 classes). Channels are
# matched by position, so this prefix must never change; new classes go after it.
MAP_CLASSES_V1 = (
    *("ArmChair", "BathtubBasin", "Bed", "Cabinet", "Cart", "CoffeeMachine", "CoffeeTable"),
    *("CounterTop", "Desk", "DiningTable", "Drawer", "Dresser", "FloorLamp", "Fridge"),
    *("GarbageCan", "HandTowelHolder", "Microwave", "Ottoman", "Safe", "Shelf", "SideTable"),
    *("SinkBasin", "Sofa", "StoveBurner", "TVStand", "Toilet", "ToiletPaperHanger"),
    *("TowelHolder", "DeskLamp", "Faucet", "AlarmClock", "Apple", "Book", "Bowl", "Box"),
    *("Bread", "ButterKnife", "CD", "Candle", "CellPhone", "Cloth", "CreditCard", "Cup"),
    *("DishSponge", "Egg", "Fork", "Glassbottle", "HandTowel", "Kettle", "KeyChain", "Knife"),
    *("Ladle", "Laptop", "Lettuce", "Mug", "Newspaper", "Pan", "Pen", "Pencil", "PepperShaker"),
    *("Pillow", "Plate", "Plunger", "Pot", "Potato", "RemoteControl", "SaltShaker", "SoapBar"),
    *("SoapBottle", "Spatula", "Spoon", "SprayBottle", "Statue", "TissueBox", "ToiletPaper"),
    *("Tomato", "Towel", "Vase", "Watch", "WateringCan", "WineBottle"),
)
ADDED = ("BaseballBat", "BasketBall", "TennisRacket", "TeddyBear", "Boots", "PaperTowelRoll")


def test_map_channels_only_grow_at_the_end() -> None:
    assert MAP_CLASSES[: len(MAP_CLASSES_V1)] == MAP_CLASSES_V1
    assert set(ADDED) <= set(MAP_CLASSES[len(MAP_CLASSES_V1) :])
    assert set(MAP_CLASSES) == set(CLASSES)


def test_every_pair_alfred_uses_is_accepted() -> None:
    derived = alfred_statistics()["accepts"]
    checked = 0
    for recep, objs in derived.items():
        for obj in objs:
            if recep in CLASSES and obj in CLASSES:
                assert CLASSES[recep].receptacle, f"ALFRED puts into {recep}, not a receptacle"
                assert obj in CLASSES[recep].accepts, f"{recep} refuses {obj}"
                checked += 1
    assert checked > 400  # the derivation saw ALFRED's puts, not an empty file
    # The puts ALFRED's expert performs that the hand-written table used to refuse.
    for obj, recep in [
        ("HandTowel", "BathtubBasin"),
        ("HandTowel", "SinkBasin"),
        ("HandTowel", "Toilet"),
        ("Watch", "Bowl"),
        ("DishSponge", "Pot"),
        ("Pencil", "Bowl"),
        ("Pen", "Bowl"),
        ("Spatula", "Bowl"),
        ("TissueBox", "Plate"),
        ("Knife", "Fridge"),
    ]:
        assert obj in CLASSES[recep].accepts, (obj, recep)


def test_hand_written_rows_still_hold_and_still_refuse() -> None:
    # Merging widened the table; it did not flatten it.
    assert "Apple" in CLASSES["CounterTop"].accepts and "Towel" in CLASSES["TowelHolder"].accepts
    assert CLASSES["TowelHolder"].accepts == frozenset({"Towel"})
    assert "Pillow" not in CLASSES["Microwave"].accepts
    assert "Laptop" not in CLASSES["Fridge"].accepts
    assert not CLASSES["FloorLamp"].receptacle


def test_added_classes() -> None:
    for name in (*ADDED, "ScrubBrush"):
        ci = CLASSES[name]
        assert ci.pickupable and not ci.receptacle and not ci.fixture
        assert name in PICKUPABLE_CLASSES
        assert name in CLASSES["Shelf"].accepts
        # Not drawn as clutter in generated rooms (only as targets of ALFRED's task templates).
        assert all(name not in objs for objs in ROOM_OBJECTS.values())
    for name in ("BaseballBat", "BasketBall", "TennisRacket"):
        assert name in CLASSES["Bed"].accepts and name not in CLASSES["Drawer"].accepts
    assert "ScrubBrush" in CLASSES["Toilet"].accepts
