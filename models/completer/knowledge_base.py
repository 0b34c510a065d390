"""The completer's commonsense knowledge base, as data.

Everything the reasoner and the guard know about the world lives in these tables: what
each class can do (its capabilities), where an unseen object probably is, and how people
name things. The reasoner and the guard ask the tables; neither switches on class names.

The capabilities follow AI2-THOR / ALFRED: a class is ``openable`` when ALFRED's expert
opens it before taking from or putting into it, ``pickupable`` when the agent can hold it,
``receptacle`` when things can be put in or on it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Flag, auto
from typing import Final

from thinkbot.client.schema import ObjectClass as C


class Cap(Flag):
    """What a class affords."""

    NONE = 0
    PICKUP = auto()
    RECEPTACLE = auto()
    OPENABLE = auto()  # closed until opened; the expert opens before take/put, closes after
    TOGGLE = auto()  # can be switched on and off
    SLICEABLE = auto()
    KNIFE = auto()  # slices things when held
    LIGHT = auto()  # a lamp: "look at X in the light" switches it on
    HEATER = auto()  # heats what is put inside and switched on
    COOLER = auto()  # cools what is put inside
    WASHER = auto()  # cleans what is put in it with the faucet running
    STARTS_OPEN = auto()  # openable but open in ALFRED's scenes (a laptop): closed before pickup
    LID = auto()  # has a lid the expert leaves open (a box): may be opened, need not be


P, R, OP, T = Cap.PICKUP, Cap.RECEPTACLE, Cap.OPENABLE, Cap.TOGGLE

CAPABILITIES: Final[dict[C, Cap]] = {
    # Containers the expert opens and closes.
    C.Fridge: R | OP | Cap.COOLER,
    C.Microwave: R | OP | T | Cap.HEATER,
    C.Cabinet: R | OP,
    C.Drawer: R | OP,
    C.Safe: R | OP,
    C.Box: P | R | Cap.LID,
    C.Laptop: P | OP | T | Cap.STARTS_OPEN,
    # Receptacles that are always open.
    C.CounterTop: R,
    C.DiningTable: R,
    C.SideTable: R,
    C.CoffeeTable: R,
    C.Desk: R,
    C.Dresser: R,
    C.Shelf: R,
    C.Sofa: R,
    C.ArmChair: R,
    C.Bed: R,
    C.Ottoman: R,
    C.Chair: R,
    C.TVStand: R,
    C.GarbageCan: R,
    C.SinkBasin: R | Cap.WASHER,
    C.Sink: R | Cap.WASHER,
    C.BathtubBasin: R | Cap.WASHER,
    C.Bathtub: R | Cap.WASHER,
    C.Toilet: R,
    C.ToiletPaperHanger: R,
    C.TowelHolder: R,
    C.HandTowelHolder: R,
    C.Cart: R,
    C.StoveBurner: R,
    C.CoffeeMachine: R | T,
    C.Toaster: R | T,
    C.LaundryHamper: R,
    C.Footstool: R,
    # Movable receptacles: held, and things can be put in them.
    C.Bowl: P | R,
    C.Plate: P | R,
    C.Mug: P | R,
    C.Cup: P | R,
    C.Pot: P | R,
    C.Pan: P | R,
    # Switches.
    C.DeskLamp: T | Cap.LIGHT,
    C.FloorLamp: T | Cap.LIGHT,
    C.Lamp: T | Cap.LIGHT,
    C.Faucet: T,
    C.StoveKnob: T,
    C.LightSwitch: T,
    C.Television: T,
    # Food that slices.
    C.Apple: P | Cap.SLICEABLE,
    C.Bread: P | Cap.SLICEABLE,
    C.Lettuce: P | Cap.SLICEABLE,
    C.Potato: P | Cap.SLICEABLE,
    C.Tomato: P | Cap.SLICEABLE,
    C.Egg: P | Cap.SLICEABLE,
    C.AppleSliced: P,
    C.BreadSliced: P,
    C.LettuceSliced: P,
    C.PotatoSliced: P,
    C.TomatoSliced: P,
    C.EggCracked: P,
    C.Knife: P | Cap.KNIFE,
    C.ButterKnife: P | Cap.KNIFE,
}
for _small in [
    "AlarmClock",
    "BaseballBat",
    "BasketBall",
    "Book",
    "Boots",
    "CD",
    "Candle",
    "CellPhone",
    "Cloth",
    "CreditCard",
    "DishSponge",
    "Fork",
    "Glassbottle",
    "HandTowel",
    "Kettle",
    "KeyChain",
    "Ladle",
    "Newspaper",
    "PaperTowelRoll",
    "Pen",
    "Pencil",
    "PepperShaker",
    "Pillow",
    "Plunger",
    "RemoteControl",
    "SaltShaker",
    "ScrubBrush",
    "SoapBar",
    "SoapBottle",
    "Spatula",
    "Spoon",
    "SprayBottle",
    "Statue",
    "TeddyBear",
    "TennisRacket",
    "TissueBox",
    "ToiletPaper",
    "Towel",
    "Vase",
    "Watch",
    "WateringCan",
    "WineBottle",
]:
    CAPABILITIES.setdefault(C(_small), P)


def caps(cls: C) -> Cap:
    """The capabilities of ``cls`` (``Cap.NONE`` for scenery like Window or Painting)."""
    return CAPABILITIES.get(cls, Cap.NONE)


def has(cls: C, cap: Cap) -> bool:
    return bool(caps(cls) & cap)


BESIDE_COUNTER: Final = frozenset({C.SinkBasin, C.StoveBurner, C.CoffeeMachine, C.Toaster})
"""Fixtures built into or standing on the counter: people name them to say where on the
counter something is ("walk to the sink" when the apple lies on the counter by the sink)."""

APPLIANCES: Final = (C.Microwave, C.Fridge, C.SinkBasin, C.BathtubBasin, C.Sink, C.Bathtub)
"""Where a state is reached, most usual first; the reasoner picks one by capability."""

STAND_INS: Final[dict[C, tuple[C, ...]]] = {
    C.TVStand: (C.Dresser,),  # a TV often stands on a dresser
    C.Desk: (C.DiningTable, C.SideTable, C.Dresser),  # the table people work at
}
"""What a name may mean when the class it names is not observed: a stand-in, only where
the observations tie it to the step (the object to take lies on it). Without that tie an
agent that has not yet seen the desk walks to a table (GridHome valid_seen full SR 95.0
-> 92.5 with stand-ins taken on the name alone). Not "spoon" for a ladle: a spoon still
unseen in a drawer is not the ladle on the counter."""

LAST_RESORT: Final = frozenset({C.CounterTop})
"""Classes a name covers only when nothing else it names is observed: "table" is the
counter only in a room without a table (the counter may lie nearer the object named)."""

SLICED: Final[dict[C, C]] = {
    C.Apple: C.AppleSliced,
    C.Bread: C.BreadSliced,
    C.Lettuce: C.LettuceSliced,
    C.Potato: C.PotatoSliced,
    C.Tomato: C.TomatoSliced,
    C.Egg: C.EggCracked,
}
"""What slicing a class leaves behind (ALFRED names the pieces ``<Class>Sliced``)."""

# Where an unobserved object probably is, most likely first. Only closed containers matter
# for the reasoner (an object on an open surface would have been observed); the open
# surfaces are listed too so the guard can call an unobserved object plausible.
LIKELY_IN: Final[dict[C, tuple[C, ...]]] = {}
_FOOD = (C.Fridge, C.Microwave, C.Cabinet, C.CounterTop, C.DiningTable)
_DISH = (C.Cabinet, C.Fridge, C.Microwave, C.Drawer, C.CounterTop, C.DiningTable, C.SinkBasin)
_CUTLERY = (C.Drawer, C.Cabinet, C.CounterTop, C.DiningTable, C.SinkBasin)
_SMALL = (C.Drawer, C.Cabinet, C.Safe, C.Box, C.SideTable, C.Desk, C.Dresser, C.Shelf)
_BATH = (C.Cabinet, C.Drawer, C.CounterTop, C.Toilet, C.Shelf, C.BathtubBasin)
for _cls, _where in {
    **dict.fromkeys((C.Apple, C.Tomato, C.Lettuce, C.Potato, C.Egg, C.Bread), _FOOD),
    **dict.fromkeys(
        (C.AppleSliced, C.TomatoSliced, C.LettuceSliced, C.PotatoSliced, C.BreadSliced), _FOOD
    ),
    **dict.fromkeys((C.Mug, C.Cup, C.Bowl, C.Plate, C.Pot, C.Pan, C.Kettle), _DISH),
    **dict.fromkeys((C.Knife, C.ButterKnife, C.Fork, C.Spoon, C.Spatula, C.Ladle), _CUTLERY),
    **dict.fromkeys(
        (C.SaltShaker, C.PepperShaker, C.Glassbottle, C.WineBottle), (C.Cabinet, *_FOOD[3:])
    ),
    **dict.fromkeys(
        (C.DishSponge, C.SoapBottle, C.SprayBottle, C.Cloth, C.PaperTowelRoll), (C.Cabinet, *_BATH)
    ),
    **dict.fromkeys(
        (C.SoapBar, C.ToiletPaper, C.ScrubBrush, C.Plunger, C.HandTowel, C.Towel, C.Candle),
        _BATH,
    ),
    **dict.fromkeys(
        (
            C.CD,
            C.CreditCard,
            C.KeyChain,
            C.CellPhone,
            C.Watch,
            C.Pen,
            C.Pencil,
            C.RemoteControl,
            C.AlarmClock,
            C.Book,
            C.TissueBox,
            C.Newspaper,
            C.Statue,
            C.Vase,
        ),
        _SMALL,
    ),
}.items():
    LIKELY_IN[_cls] = _where


def likely_containers(cls: C) -> tuple[C, ...]:
    """Closed containers where an unobserved ``cls`` probably is, most likely first."""
    return tuple(r for r in LIKELY_IN.get(cls, _SMALL) if has(r, Cap.OPENABLE))


# How people name things. A phrase maps to candidate classes, preferred first; the reasoner
# keeps the first candidate that is observed (so "knife" is a ButterKnife when only a butter
# knife is present, and "table" is whichever table the room has).
_EXTRA_NAMES: Final[dict[str, tuple[C, ...]]] = {
    "refrigerator": (C.Fridge,),
    "fridge": (C.Fridge,),
    "freezer": (C.Fridge,),
    "icebox": (C.Fridge,),
    "oven": (C.Microwave,),
    "microwave oven": (C.Microwave,),
    "micro wave": (C.Microwave,),
    "trash": (C.GarbageCan,),
    "trash can": (C.GarbageCan,),
    "trashcan": (C.GarbageCan,),
    "trash bin": (C.GarbageCan,),
    "garbage": (C.GarbageCan,),
    "garbage bin": (C.GarbageCan,),
    "bin": (C.GarbageCan,),
    "waste basket": (C.GarbageCan,),
    "wastebasket": (C.GarbageCan,),
    "recycling bin": (C.GarbageCan,),
    "knife": (C.Knife, C.ButterKnife),
    "butter knife": (C.ButterKnife,),
    "counter": (C.CounterTop,),
    "counter top": (C.CounterTop,),
    "kitchen counter": (C.CounterTop,),
    "island": (C.CounterTop,),
    "table": (C.DiningTable, C.SideTable, C.CoffeeTable, C.Desk, C.CounterTop),
    "kitchen table": (C.DiningTable, C.CounterTop),
    "dining table": (C.DiningTable, C.CounterTop),
    "dinner table": (C.DiningTable, C.CounterTop),
    "side table": (C.SideTable, C.DiningTable),
    "end table": (C.SideTable, C.CoffeeTable),
    "night stand": (C.SideTable,),
    "nightstand": (C.SideTable,),
    "bedside table": (C.SideTable,),
    "stand": (C.SideTable, C.TVStand),
    "small table": (C.SideTable, C.CoffeeTable, C.DiningTable),
    "little table": (C.SideTable, C.CoffeeTable, C.DiningTable),
    # Said exactly, it is that table even before it is seen (the room is mapped as the
    # agent walks; a side table in view does not make an unseen coffee table absent).
    "coffee table": (C.CoffeeTable,),
    "low table": (C.CoffeeTable, C.SideTable),
    "couch": (C.Sofa,),
    "sofa": (C.Sofa,),
    "loveseat": (C.Sofa,),
    "love seat": (C.Sofa,),
    "arm chair": (C.ArmChair,),
    "chair": (C.ArmChair, C.Chair),
    "recliner": (C.ArmChair,),
    "lamp": (C.DeskLamp, C.FloorLamp),
    "light": (C.DeskLamp, C.FloorLamp),
    "desk lamp": (C.DeskLamp, C.FloorLamp),
    "table lamp": (C.DeskLamp, C.FloorLamp),
    "floor lamp": (C.FloorLamp, C.DeskLamp),
    "standing lamp": (C.FloorLamp, C.DeskLamp),
    "tall lamp": (C.FloorLamp, C.DeskLamp),
    "sink": (C.SinkBasin, C.BathtubBasin),
    "basin": (C.SinkBasin, C.BathtubBasin),
    "tub": (C.BathtubBasin,),
    "bathtub": (C.BathtubBasin,),
    "bath tub": (C.BathtubBasin,),
    "bath": (C.BathtubBasin,),
    "stove": (C.StoveBurner,),
    "stove top": (C.StoveBurner,),
    "stovetop": (C.StoveBurner,),
    "burner": (C.StoveBurner,),
    "range": (C.StoveBurner,),
    "coffee maker": (C.CoffeeMachine,),
    "coffeemaker": (C.CoffeeMachine,),
    "coffee machine": (C.CoffeeMachine,),
    "cupboard": (C.Cabinet,),
    "cabinet": (C.Cabinet,),
    "dresser": (C.Dresser,),
    "chest of drawers": (C.Dresser,),
    "bureau": (C.Dresser,),
    "shelves": (C.Shelf,),
    "shelving": (C.Shelf,),
    "bookshelf": (C.Shelf,),
    "tv stand": (C.TVStand,),
    "television stand": (C.TVStand,),
    "entertainment center": (C.TVStand,),
    "tv": (C.Television,),
    "remote": (C.RemoteControl,),
    "controller": (C.RemoteControl,),
    "clicker": (C.RemoteControl,),
    "phone": (C.CellPhone,),
    "cell phone": (C.CellPhone,),
    "cellphone": (C.CellPhone,),
    "smartphone": (C.CellPhone,),
    "smart phone": (C.CellPhone,),
    "card": (C.CreditCard,),
    "key": (C.KeyChain,),
    "keys": (C.KeyChain,),
    "key chain": (C.KeyChain,),
    "key ring": (C.KeyChain,),
    "clock": (C.AlarmClock,),
    "disc": (C.CD,),
    "disk": (C.CD,),
    "computer": (C.Laptop,),
    "mug": (C.Mug, C.Cup),
    "coffee mug": (C.Mug, C.Cup),
    "coffee cup": (C.Mug, C.Cup),
    "cup": (C.Cup, C.Mug),
    "glass": (C.Cup, C.Mug),
    "dish": (C.Plate, C.Bowl),
    "frying pan": (C.Pan,),
    "skillet": (C.Pan,),
    "pan": (C.Pan, C.Pot),
    "pot": (C.Pot, C.Pan),
    "tea kettle": (C.Kettle,),
    "teapot": (C.Kettle, C.WateringCan),
    "tea pot": (C.Kettle, C.WateringCan),
    "sponge": (C.DishSponge,),
    "soap": (C.SoapBar, C.SoapBottle),
    "bar of soap": (C.SoapBar,),
    "soap bar": (C.SoapBar,),
    "soap bottle": (C.SoapBottle,),
    "soap dispenser": (C.SoapBottle,),
    "dispenser": (C.SoapBottle,),
    "dish soap": (C.SoapBottle,),
    "spray": (C.SprayBottle,),
    "toilet paper": (C.ToiletPaper,),
    "roll": (C.ToiletPaper, C.PaperTowelRoll),
    "toilet paper roll": (C.ToiletPaper,),
    "toilet roll": (C.ToiletPaper,),
    "toilet paper holder": (C.ToiletPaperHanger,),
    "toilet paper hanger": (C.ToiletPaperHanger,),
    "paper towel": (C.PaperTowelRoll,),
    "paper towels": (C.PaperTowelRoll,),
    "towel": (C.Towel, C.HandTowel),
    "hand towel": (C.HandTowel, C.Towel),
    "towel rack": (C.TowelHolder, C.HandTowelHolder),
    "towel bar": (C.TowelHolder, C.HandTowelHolder),
    "towel holder": (C.TowelHolder, C.HandTowelHolder),
    "towel ring": (C.HandTowelHolder, C.TowelHolder),
    "hand towel holder": (C.HandTowelHolder, C.TowelHolder),
    "rag": (C.Cloth,),
    "washcloth": (C.Cloth,),
    "wash cloth": (C.Cloth,),
    "cloth": (C.Cloth,),
    "brush": (C.ScrubBrush,),
    "toilet brush": (C.ScrubBrush,),
    "salt": (C.SaltShaker,),
    "salt shaker": (C.SaltShaker,),
    "pepper": (C.PepperShaker,),
    "pepper shaker": (C.PepperShaker,),
    "shaker": (C.SaltShaker, C.PepperShaker),
    "loaf": (C.Bread,),
    "wine": (C.WineBottle,),
    "bottle": (C.WineBottle, C.Glassbottle, C.SoapBottle, C.SprayBottle),
    "glass bottle": (C.Glassbottle,),
    "figurine": (C.Statue,),
    "sculpture": (C.Statue,),
    "statue": (C.Statue,),
    "cardboard box": (C.Box,),
    "ball": (C.BasketBall,),
    "bat": (C.BaseballBat,),
    "racket": (C.TennisRacket,),
    "racquet": (C.TennisRacket,),
    "tennis racquet": (C.TennisRacket,),
    "teddy": (C.TeddyBear,),
    "bear": (C.TeddyBear,),
    "stuffed animal": (C.TeddyBear,),
    "paper": (C.Newspaper,),
    "tissues": (C.TissueBox,),
    "box of tissues": (C.TissueBox,),
    "box of tissue": (C.TissueBox,),
    "tissue box": (C.TissueBox,),
    "kleenex box": (C.TissueBox,),
    "tissue": (C.TissueBox,),
    "kleenex": (C.TissueBox,),
    "wristwatch": (C.Watch,),
    "cushion": (C.Pillow,),
    "trophy": (C.Statue,),
    "cabbage": (C.Lettuce,),
    "head of lettuce": (C.Lettuce,),
    "lettuce head": (C.Lettuce,),
    "foot stool": (C.Footstool, C.Ottoman),
    "footstool": (C.Footstool, C.Ottoman),
    "plant": (C.HousePlant,),
    "toaster": (C.Toaster,),
    "can": (C.GarbageCan, C.WateringCan),
    "watering can": (C.WateringCan,),
    "faucet": (C.Faucet,),
    "tap": (C.Faucet,),
    "water": (C.Faucet,),
}

_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])")


def _class_phrases(cls: C) -> list[str]:
    spaced = _CAMEL.sub(" ", cls.value).lower()
    return [spaced, cls.value.lower()]


def _plural_word(word: str) -> str:
    if word.endswith("knife"):
        return word[:-2] + "ves"
    if word.endswith("y") and word[-2:-1] not in "aeiou":
        return word[:-1] + "ies"
    return word + ("es" if word.endswith(("s", "sh", "ch", "x")) else "s")


def _build_names() -> dict[str, tuple[C, ...]]:
    names: dict[str, tuple[C, ...]] = {}
    for cls in C:
        if cls in SLICED.values():
            continue  # pieces are named through "slice of X" in context, not by themselves
        for phrase in _class_phrases(cls):
            names.setdefault(phrase, (cls,))
    names.update(_EXTRA_NAMES)
    plurals: dict[str, tuple[C, ...]] = {}
    for phrase, classes in names.items():
        head, of, rest = phrase.partition(" of ")
        if of and " " not in head:
            plural = f"{_plural_word(head)} of {rest}"  # "bars of soap"
        else:
            *before, last = phrase.split()
            plural = " ".join([*before, _plural_word(last)])
        plurals.setdefault(plural, classes)
    for plural, classes in plurals.items():
        names.setdefault(plural, classes)
    return names


NAMES: Final[dict[str, tuple[C, ...]]] = _build_names()
"""Lower-case phrase (and its plural) -> candidate classes, preferred first."""


@dataclass(frozen=True, slots=True)
class GoalWords:
    """Word stems that say a goal transforms its object (ALFRED's task types).

    Only adjectives and verbs count: "put a mug in the fridge" is a placement, "put a
    chilled mug on the table" is a cooling task.
    """

    heat: tuple[str, ...] = ("heat", "warm", "hot", "cook", "microwaved", "bake", "toast")
    cool: tuple[str, ...] = ("cool", "chill", "cold", "refrigerated", "frozen", "froze")
    clean: tuple[str, ...] = ("clean", "wash", "rinse", "scrub")

    def says(self, words: tuple[str, ...], stems: tuple[str, ...]) -> bool:
        return any(w.startswith(s) for w in words for s in stems)


GOAL_WORDS: Final = GoalWords()
