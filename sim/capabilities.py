"""What every GridHome class can do, as data in one table.

Dynamics, perception, the expert and the scene generator ask this table (``CLASSES[cls].openable``),
never the class name, so a new class is one row here. Class names are ALFRED's CamelCase names.

``PLACEMENT_PRIORS`` (where each class usually starts, per room type) mixes counts derived from
ALFRED's *train* trajectories (``sim/data/alfred_priors.json``, made by ``thinkbot.alfred.priors``)
with a small hand-written fallback for classes ALFRED's train plans never pick up; the fallback
weighs 10% so the measured statistics dominate wherever they exist.

``accepts`` (what a receptacle holds) is one table too: the hand-written rows below merged with
every (object, receptacle) pair ALFRED's own train plans show, a ``PutObject`` or a starting
placement (``alfred_priors.json``'s ``accepts``; a hand towel in a bathtub, a watch in a bowl, a
knife parked in the fridge). Whatever ALFRED's simulator let its expert do, GridHome allows.

Sliced pick_two (ALFRED's "put two apple slices in the fridge"): not supported. ALFRED slices one
apple into several ``AppleSliced`` objects and places two of them; GridHome slices in place (one
object, ``is_sliced``), so two slices would need dynamics that spawn pieces and a goal test over
them (``tasks.TaskSpec`` refuses the variant). That is 22 of ALFRED's 6,574 train trajectories and
1 of valid_seen's 251.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from typing import Any

from thinkbot.vocabulary import Cap, ObjectClass, gridhome_caps

ROOM_TYPES: tuple[str, ...] = ("kitchen", "living_room", "bedroom", "bathroom")


@dataclass(frozen=True)
class ClassInfo:
    """Capabilities of one class. ``fixture`` classes occupy grid cells and block walking."""

    name: str
    pickupable: bool = False
    receptacle: bool = False
    openable: bool = False
    toggleable: bool = False
    sliceable: bool = False
    heat_source: bool = False  # toggling it on heats what is inside (Microwave)
    cold_source: bool = False  # closing it cools what is inside (Fridge)
    water_source: bool = False  # toggling it on cleans what is in its basin (Faucet)
    light_source: bool = False
    slicer: bool = False  # holding it allows SliceObject
    heatable: bool = False
    coolable: bool = False
    cleanable: bool = False
    small: bool = False  # seen only at close range
    movable_receptacle: bool = False  # a pickupable receptacle (ALFRED's mrecep)
    fixture: bool = False  # occupies cells on the grid
    tall: bool = False  # blocks the line of sight
    accepts: frozenset[str] = field(default_factory=frozenset)


# Pickupable objects: (name, GridHome's own flags). Flags: s=small h=heatable c=coolable
# w=cleanable (washable). What a class affords (pickup, open, toggle, slice, ...) is the
# vocabulary's (``thinkbot.vocabulary.gridhome_caps``), not repeated here.
_OBJECTS: dict[str, str] = {
    "AlarmClock": "",
    "Apple": "hcw",
    "Book": "",
    "Bowl": "cw",
    "Box": "",
    "Bread": "hc",
    "ButterKnife": "sw",
    "CD": "s",
    "Candle": "",
    "CellPhone": "s",
    "Cloth": "w",
    "CreditCard": "s",
    "Cup": "hcw",
    "DishSponge": "sw",
    "Egg": "shcw",
    "Fork": "sw",
    "Glassbottle": "",
    "HandTowel": "",
    "Kettle": "w",
    "KeyChain": "s",
    "Knife": "sw",
    "Ladle": "w",
    "Laptop": "",
    "Lettuce": "cw",
    "Mug": "hcw",
    "Newspaper": "",
    "Pan": "cw",
    "Pen": "s",
    "Pencil": "s",
    "PepperShaker": "s",
    "Pillow": "",
    "Plate": "hcw",
    "Plunger": "",
    "Pot": "cw",
    "Potato": "hcw",
    "RemoteControl": "s",
    "SaltShaker": "s",
    "SoapBar": "sw",
    "SoapBottle": "",
    "Spatula": "w",
    "Spoon": "sw",
    "SprayBottle": "",
    "Statue": "",
    "TissueBox": "",
    "ToiletPaper": "",
    "Tomato": "hcw",
    "Towel": "",
    "Vase": "",
    "Watch": "s",
    "WateringCan": "",
    "WineBottle": "c",
}

# Classes added after the first semantic-map layout: they get the *last* map channels (see
# MAP_CLASSES), so a localizer trained before them keeps its channel order. Sports gear and toys
# stand on furniture and floors in ALFRED; none of them fits a drawer.
_LATER_OBJECTS: dict[str, str] = {
    "BaseballBat": "",
    "BasketBall": "",
    "TennisRacket": "",
    "TeddyBear": "",
    "Boots": "",
    "PaperTowelRoll": "",
    "ScrubBrush": "",
}
_ALL_OBJECTS: dict[str, str] = {**_OBJECTS, **_LATER_OBJECTS}

_FOOD = frozenset({"Apple", "Bread", "Egg", "Lettuce", "Potato", "Tomato"})
_DISHES = frozenset({"Bowl", "Cup", "Mug", "Plate", "Pan", "Pot", "Kettle"})
_UTENSILS = frozenset({"ButterKnife", "Fork", "Knife", "Ladle", "Spatula", "Spoon"})
_SMALL_THINGS = frozenset(n for n, f in _ALL_OBJECTS.items() if "s" in f)
_ALL_PICKUPABLE = frozenset(_ALL_OBJECTS)
_SOFT_SEAT = frozenset(
    {"Pillow", "Laptop", "Book", "CellPhone", "CreditCard", "KeyChain", "RemoteControl"}
    | {"Newspaper", "Box", "Cloth", "Watch", "CD", "Pen", "Pencil"}
)
_BATH = frozenset({"SoapBar", "SoapBottle", "Cloth", "DishSponge", "SprayBottle", "Candle"})
_BULKY = frozenset({"BaseballBat", "BasketBall", "TennisRacket", "TeddyBear", "Boots"})
_NOT_IN_DRAWER = frozenset(
    {"Pillow", "Laptop", "Pot", "Pan", "Kettle", "Lettuce", "WateringCan", "PaperTowelRoll"}
    | _BULKY
)
_SURFACE = _ALL_PICKUPABLE

# Fixtures: name -> (GridHome's own flags, accepted classes). Flags: T=tall (occludes). What a
# fixture affords (open, toggle, heat, cool) is the vocabulary's.
_FIXTURES: dict[str, tuple[str, frozenset[str]]] = {
    "CounterTop": ("", _SURFACE),
    "DiningTable": ("", _SURFACE),
    "SideTable": ("", _SURFACE),
    "Desk": ("", _SURFACE),
    "Dresser": ("", _SURFACE),
    "CoffeeTable": ("", _SURFACE),
    "TVStand": ("", _SURFACE),
    "Cart": ("", _SURFACE),
    "Ottoman": ("", _SOFT_SEAT),
    "Shelf": ("T", _SURFACE - {"Pillow"}),
    "Fridge": ("T", _FOOD | _DISHES - {"Kettle"} | {"WineBottle", "Glassbottle"}),
    "Microwave": ("", _FOOD - {"Lettuce"} | {"Mug", "Cup", "Bowl", "Plate"}),
    "Cabinet": ("", _ALL_PICKUPABLE - {"Pillow", "Laptop"}),
    "Drawer": ("", _ALL_PICKUPABLE - _NOT_IN_DRAWER - _FOOD),
    "Safe": ("", _SMALL_THINGS | {"Statue", "Vase", "Watch"}),
    "SinkBasin": ("", _FOOD | _DISHES | _UTENSILS | {"Cloth", "DishSponge", "SoapBar"}),
    "StoveBurner": ("", frozenset({"Pan", "Pot", "Kettle"})),
    "CoffeeMachine": ("", frozenset({"Mug", "Cup"})),
    "GarbageCan": (
        "",
        _FOOD
        | {"CD", "Newspaper", "Pen", "Pencil", "SoapBottle", "SprayBottle", "ToiletPaper"}
        | {"TissueBox", "DishSponge", "Cloth", "CreditCard", "SoapBar", "Glassbottle"},
    ),
    "Sofa": ("", _SOFT_SEAT | {"TeddyBear"}),
    "ArmChair": ("", _SOFT_SEAT | {"TeddyBear"}),
    "Bed": ("", _SOFT_SEAT | _BULKY | {"TissueBox", "AlarmClock"}),
    "Toilet": ("", _BATH | {"ToiletPaper", "TissueBox", "ScrubBrush"}),
    "BathtubBasin": ("", _BATH | {"ScrubBrush"}),
    "TowelHolder": ("", frozenset({"Towel"})),
    "HandTowelHolder": ("", frozenset({"HandTowel"})),
    "ToiletPaperHanger": ("", frozenset({"ToiletPaper"})),
    "FloorLamp": ("", frozenset()),
}

# Non-pickupable things that sit on a fixture: lamps on furniture, the faucet at a sink basin.
_ATTACHED: tuple[str, ...] = ("DeskLamp", "Faucet")

# What a movable receptacle holds.
_MRECEP_ACCEPTS: dict[str, frozenset[str]] = {
    "Bowl": _FOOD | {"Spoon", "Fork", "ButterKnife", "Knife", "Egg", "KeyChain", "CellPhone"},
    "Plate": _FOOD | _UTENSILS | {"Cup", "Mug", "Bowl"},
    "Pan": _FOOD - {"Lettuce"} | {"Spatula", "Ladle", "Spoon", "Fork"},
    "Pot": _FOOD | {"Ladle", "Spoon", "Spatula"},
    "Mug": frozenset({"Pen", "Pencil", "Spoon", "Fork", "ButterKnife", "Knife"}),
    "Cup": frozenset({"Pen", "Pencil", "Spoon", "Fork", "ButterKnife", "Knife"}),
    "Box": _SMALL_THINGS - _UTENSILS | {"Book", "Candle", "Statue", "Vase", "TissueBox"},
}


@cache
def _derived() -> dict[str, Any]:
    text = resources.files("thinkbot.sim").joinpath("data/alfred_priors.json").read_text()
    data: dict[str, Any] = json.loads(text)
    return data


def _alfred_accepts(receptacle: str) -> frozenset[str]:
    """The object classes ALFRED's train plans put into or take out of ``receptacle``."""
    seen: dict[str, int] = _derived()["accepts"].get(receptacle, {})
    return frozenset(o for o in seen if o in _ALL_OBJECTS)


def _afforded(name: str) -> ClassInfo:
    """A class with what it affords in GridHome, from the vocabulary; nothing of its own yet."""
    cap = gridhome_caps(ObjectClass(name))
    return ClassInfo(
        name,
        pickupable=bool(cap & Cap.PICKUP),
        receptacle=bool(cap & Cap.RECEPTACLE),
        openable=bool(cap & Cap.OPENABLE),
        toggleable=bool(cap & Cap.TOGGLE),
        sliceable=bool(cap & Cap.SLICEABLE),
        heat_source=bool(cap & Cap.HEATER),
        cold_source=bool(cap & Cap.COOLER),
        water_source=bool(cap & Cap.WATER),
        light_source=bool(cap & Cap.LIGHT),
        slicer=bool(cap & Cap.KNIFE),
        movable_receptacle=bool(cap & Cap.PICKUP) and bool(cap & Cap.RECEPTACLE),
    )


def _build() -> dict[str, ClassInfo]:
    table: dict[str, ClassInfo] = {}
    for name, flags in _ALL_OBJECTS.items():
        base = _afforded(name)
        accepts = _MRECEP_ACCEPTS.get(name, frozenset())
        if base.movable_receptacle:
            accepts |= _alfred_accepts(name)
        table[name] = replace(
            base,
            small="s" in flags,
            heatable="h" in flags,
            coolable="c" in flags,
            cleanable="w" in flags,
            accepts=accepts,
        )
    for name, (flags, hand) in _FIXTURES.items():
        accepts = hand | _alfred_accepts(name) if hand else hand
        table[name] = replace(_afforded(name), tall="T" in flags, fixture=True, accepts=accepts)
    for name in _ATTACHED:
        table[name] = _afforded(name)
    return table


CLASSES: dict[str, ClassInfo] = _build()

# Receptacle classes that are part of the fixed layout and hold objects.
FIXTURE_CLASSES: tuple[str, ...] = tuple(n for n, c in CLASSES.items() if c.fixture)
PICKUPABLE_CLASSES: tuple[str, ...] = tuple(n for n, c in CLASSES.items() if c.pickupable)

# One semantic-map channel per class, in this fixed order (fixtures first, then objects, then the
# classes added later, in the order they were added). Trained localizers map channels by position:
# append new classes at the end, never insert, reorder or remove.
MAP_CLASSES: tuple[str, ...] = (
    *sorted(FIXTURE_CLASSES),
    *sorted(_ATTACHED),
    *sorted(_OBJECTS),
    *_LATER_OBJECTS,
)

# Where lamps and faucets sit.
ATTACHED_ON: dict[str, tuple[str, ...]] = {
    "DeskLamp": ("Desk", "SideTable", "Dresser"),
    "Faucet": ("SinkBasin",),
}

# Hand-written fallback: where a class is found when ALFRED's train plans never picked it up in
# that room type. Weighted 10% against the measured counts.
_FALLBACK: dict[str, tuple[str, ...]] = {
    "AlarmClock": ("SideTable", "Desk", "Dresser", "Shelf"),
    "Apple": ("CounterTop", "DiningTable", "Fridge"),
    "Book": ("Shelf", "Desk", "CoffeeTable", "Bed", "SideTable"),
    "Bowl": ("Cabinet", "CounterTop", "DiningTable", "Shelf"),
    "Box": ("Shelf", "CoffeeTable", "Sofa", "Dresser"),
    "Bread": ("CounterTop", "DiningTable"),
    "ButterKnife": ("Drawer", "CounterTop", "DiningTable"),
    "CD": ("Shelf", "Drawer", "Desk", "TVStand"),
    "Candle": ("Shelf", "CounterTop", "Toilet", "CoffeeTable"),
    "CellPhone": ("Bed", "Desk", "SideTable", "Sofa", "Drawer"),
    "Cloth": ("CounterTop", "Cabinet", "BathtubBasin"),
    "CreditCard": ("Drawer", "Desk", "SideTable", "CoffeeTable", "Dresser"),
    "Cup": ("Cabinet", "CounterTop", "DiningTable"),
    "DishSponge": ("SinkBasin", "CounterTop", "Cabinet"),
    "Egg": ("Fridge", "CounterTop", "DiningTable"),
    "Fork": ("Drawer", "CounterTop", "DiningTable"),
    "Glassbottle": ("Cabinet", "CounterTop", "Shelf"),
    "HandTowel": ("HandTowelHolder",),
    "Kettle": ("StoveBurner", "CounterTop", "Cabinet"),
    "KeyChain": ("Drawer", "SideTable", "Dresser", "CoffeeTable", "Desk"),
    "Knife": ("Drawer", "CounterTop", "DiningTable"),
    "Ladle": ("Drawer", "CounterTop"),
    "Laptop": ("Desk", "Bed", "CoffeeTable", "Sofa", "DiningTable"),
    "Lettuce": ("Fridge", "CounterTop", "DiningTable"),
    "Mug": ("Cabinet", "CounterTop", "CoffeeMachine", "Shelf", "Desk"),
    "Newspaper": ("CoffeeTable", "Sofa", "SideTable", "DiningTable"),
    "Pan": ("StoveBurner", "Cabinet", "CounterTop"),
    "Pen": ("Desk", "Drawer", "SideTable", "Shelf"),
    "Pencil": ("Desk", "Drawer", "SideTable", "Shelf"),
    "PepperShaker": ("CounterTop", "Cabinet", "DiningTable"),
    "Pillow": ("Bed", "Sofa", "ArmChair"),
    "Plate": ("Cabinet", "CounterTop", "DiningTable"),
    "Plunger": ("Toilet", "Cabinet"),
    "Pot": ("StoveBurner", "Cabinet", "CounterTop"),
    "Potato": ("CounterTop", "Fridge", "DiningTable"),
    "RemoteControl": ("CoffeeTable", "Sofa", "SideTable", "TVStand", "ArmChair"),
    "SaltShaker": ("CounterTop", "Cabinet", "DiningTable"),
    "SoapBar": ("CounterTop", "Toilet", "BathtubBasin", "Cabinet"),
    "SoapBottle": ("CounterTop", "Cabinet", "Toilet"),
    "Spatula": ("Drawer", "CounterTop"),
    "Spoon": ("Drawer", "CounterTop", "DiningTable"),
    "SprayBottle": ("Cabinet", "Toilet", "CounterTop"),
    "Statue": ("Shelf", "CoffeeTable", "SideTable", "Dresser"),
    "TissueBox": ("SideTable", "Dresser", "CoffeeTable", "Toilet"),
    "ToiletPaper": ("ToiletPaperHanger", "Toilet", "Cabinet"),
    "Tomato": ("CounterTop", "Fridge", "DiningTable"),
    "Towel": ("TowelHolder",),
    "Vase": ("Shelf", "SideTable", "CoffeeTable", "DiningTable"),
    "Watch": ("Dresser", "SideTable", "Desk", "Drawer"),
    "WateringCan": ("Shelf", "SideTable"),
    "WineBottle": ("Fridge", "CounterTop", "Cabinet"),
}

# Which small objects belong in which room (others are not generated there).
ROOM_OBJECTS: dict[str, frozenset[str]] = {
    "kitchen": _FOOD
    | _DISHES
    | _UTENSILS
    | {"DishSponge", "PepperShaker", "SaltShaker", "SoapBottle", "WineBottle", "Glassbottle"}
    | {"CreditCard", "Cloth", "SprayBottle", "Vase", "Statue", "Book", "CellPhone"},
    "living_room": frozenset(
        {"Book", "Box", "CellPhone", "CreditCard", "KeyChain", "Laptop", "Newspaper", "Pillow"}
        | {"RemoteControl", "Statue", "Vase", "Watch", "WateringCan", "Candle", "TissueBox"}
        | {"Bowl", "Plate", "Cup", "Mug"}
    ),
    "bedroom": frozenset(
        {"AlarmClock", "Book", "Box", "CD", "CellPhone", "CreditCard", "KeyChain", "Laptop"}
        | {"Pen", "Pencil", "Pillow", "Watch", "Mug", "Bowl", "Cup", "TissueBox", "Vase"}
        | {"RemoteControl", "Statue"}
    ),
    "bathroom": frozenset(
        {"Candle", "Cloth", "DishSponge", "HandTowel", "Plunger", "SoapBar", "SoapBottle"}
        | {"SprayBottle", "TissueBox", "ToiletPaper", "Towel"}
    ),
}

_FALLBACK_WEIGHT = 0.1


def alfred_statistics() -> dict[str, Any]:
    """The raw statistics derived from ALFRED train (see ``thinkbot/alfred/priors.py``)."""
    return _derived()


def _build_priors() -> dict[str, dict[str, tuple[tuple[str, float], ...]]]:
    derived = _derived()["placement"]
    priors: dict[str, dict[str, tuple[tuple[str, float], ...]]] = {}
    for room in ROOM_TYPES:
        room_priors: dict[str, tuple[tuple[str, float], ...]] = {}
        for obj in sorted(ROOM_OBJECTS[room]):
            weights: dict[str, float] = {}
            counts = {
                r: float(n)
                for r, n in derived.get(room, {}).get(obj, {}).items()
                if r in CLASSES and obj in CLASSES[r].accepts
            }
            total = sum(counts.values())
            if total > 0:
                for r, n in counts.items():
                    weights[r] = (1 - _FALLBACK_WEIGHT) * n / total
            fallback = [r for r in _FALLBACK[obj] if obj in CLASSES[r].accepts]
            share = _FALLBACK_WEIGHT if total > 0 else 1.0
            for r in fallback:
                weights[r] = weights.get(r, 0.0) + share / len(fallback)
            norm = sum(weights.values())
            room_priors[obj] = tuple(
                sorted(((r, w / norm) for r, w in weights.items()), key=lambda rw: -rw[1])
            )
        priors[room] = room_priors
    return priors


PLACEMENT_PRIORS: dict[str, dict[str, tuple[tuple[str, float], ...]]] = _build_priors()


def info(cls: str) -> ClassInfo:
    """The capabilities of ``cls``; raises KeyError with the class name if unknown."""
    try:
        return CLASSES[cls]
    except KeyError:
        raise KeyError(f"unknown GridHome class {cls!r}") from None
