"""The one vocabulary every part of ThinkBot reads: classes, what they afford, how people name them.

The wire schema (``client/schema.py``), GridHome (``sim/``), the completer's knowledge base
(``models/completer/knowledge_base.py``) and the localizer read these tables; none keeps its own
list of classes, capabilities, names, CamelCase splitter or sliced pieces. A leaf: it imports
nothing of ours and nothing beyond the standard library, so the client-only install ships it.

- ``ObjectClass``: ALFRED's object and receptacle classes (AI2-THOR types) and the pieces slicing
  leaves, the wire enum.
- ``CAPABILITIES``: what each class affords *as ALFRED's expert plans with it* (``Cap`` flags),
  one row per class (scenery affords nothing). The completer reasons with this table.
- ``GRIDHOME_DIFFERS``: the one table of where GridHome knowingly differs from that, each row
  with its reason: a class it never builds, or a capability it adds or drops.
  ``gridhome_caps`` applies it; GridHome's ``sim/capabilities.py`` builds its classes from it.
- ``PHRASES``: how people name things, a lower-case phrase (and its plural) to the candidate
  classes, preferred first; ``WRITTEN_NAMES``: the names GridHome's instruction writer uses.
- ``camel_words`` (``"ButterKnife"`` -> ``"butter knife"``), ``SLICED`` and ``whole_of`` (ALFRED
  names a piece ``<Class>Sliced``, an egg's ``EggCracked``; GridHome slices in place).

``tests/test_vocabulary.py`` ties the tables: every class has a capability row, every GridHome
difference really differs, GridHome's classes are the wire classes it does not leave out, and
every phrase and written name resolves to the class it names.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Flag, StrEnum, auto
from typing import Final


class ObjectClass(StrEnum):
    """ALFRED's object and receptacle classes (AI2-THOR types), plus sliced variants."""

    AlarmClock = "AlarmClock"
    Apple = "Apple"
    AppleSliced = "AppleSliced"
    ArmChair = "ArmChair"
    BaseballBat = "BaseballBat"
    BasketBall = "BasketBall"
    Bathtub = "Bathtub"
    BathtubBasin = "BathtubBasin"
    Bed = "Bed"
    Blinds = "Blinds"
    Book = "Book"
    Boots = "Boots"
    Bowl = "Bowl"
    Box = "Box"
    Bread = "Bread"
    BreadSliced = "BreadSliced"
    ButterKnife = "ButterKnife"
    CD = "CD"
    Cabinet = "Cabinet"
    Candle = "Candle"
    Cart = "Cart"
    CellPhone = "CellPhone"
    Chair = "Chair"
    Cloth = "Cloth"
    CoffeeMachine = "CoffeeMachine"
    CoffeeTable = "CoffeeTable"
    CounterTop = "CounterTop"
    CreditCard = "CreditCard"
    Cup = "Cup"
    Curtains = "Curtains"
    Desk = "Desk"
    DeskLamp = "DeskLamp"
    DiningTable = "DiningTable"
    DishSponge = "DishSponge"
    Drawer = "Drawer"
    Dresser = "Dresser"
    Egg = "Egg"
    EggCracked = "EggCracked"
    Faucet = "Faucet"
    FloorLamp = "FloorLamp"
    Footstool = "Footstool"
    Fork = "Fork"
    Fridge = "Fridge"
    GarbageCan = "GarbageCan"
    Glassbottle = "Glassbottle"
    HandTowel = "HandTowel"
    HandTowelHolder = "HandTowelHolder"
    HousePlant = "HousePlant"
    Kettle = "Kettle"
    KeyChain = "KeyChain"
    Knife = "Knife"
    Ladle = "Ladle"
    Lamp = "Lamp"
    Laptop = "Laptop"
    LaundryHamper = "LaundryHamper"
    LaundryHamperLid = "LaundryHamperLid"
    Lettuce = "Lettuce"
    LettuceSliced = "LettuceSliced"
    LightSwitch = "LightSwitch"
    Microwave = "Microwave"
    Mirror = "Mirror"
    Mug = "Mug"
    Newspaper = "Newspaper"
    Ottoman = "Ottoman"
    Painting = "Painting"
    Pan = "Pan"
    PaperTowelRoll = "PaperTowelRoll"
    Pen = "Pen"
    Pencil = "Pencil"
    PepperShaker = "PepperShaker"
    Pillow = "Pillow"
    Plate = "Plate"
    Plunger = "Plunger"
    Poster = "Poster"
    Pot = "Pot"
    Potato = "Potato"
    PotatoSliced = "PotatoSliced"
    RemoteControl = "RemoteControl"
    Safe = "Safe"
    SaltShaker = "SaltShaker"
    ScrubBrush = "ScrubBrush"
    Shelf = "Shelf"
    ShowerCurtain = "ShowerCurtain"
    ShowerDoor = "ShowerDoor"
    ShowerGlass = "ShowerGlass"
    ShowerHead = "ShowerHead"
    SideTable = "SideTable"
    Sink = "Sink"
    SinkBasin = "SinkBasin"
    SoapBar = "SoapBar"
    SoapBottle = "SoapBottle"
    Sofa = "Sofa"
    Spatula = "Spatula"
    Spoon = "Spoon"
    SprayBottle = "SprayBottle"
    Statue = "Statue"
    StoveBurner = "StoveBurner"
    StoveKnob = "StoveKnob"
    TVStand = "TVStand"
    TeddyBear = "TeddyBear"
    Television = "Television"
    TennisRacket = "TennisRacket"
    TissueBox = "TissueBox"
    Toaster = "Toaster"
    Toilet = "Toilet"
    ToiletPaper = "ToiletPaper"
    ToiletPaperHanger = "ToiletPaperHanger"
    Tomato = "Tomato"
    TomatoSliced = "TomatoSliced"
    Towel = "Towel"
    TowelHolder = "TowelHolder"
    Vase = "Vase"
    Watch = "Watch"
    WateringCan = "WateringCan"
    Window = "Window"
    WineBottle = "WineBottle"


C = ObjectClass

WIRE_NAMES: Final = frozenset(c.value for c in ObjectClass)
"""Every class name the wire accepts (a body, a scene or a dataset may name others)."""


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
    WATER = auto()  # runs water into the basin it stands at (a faucet): the washer's tap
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
    C.Faucet: T | Cap.WATER,
    C.StoveKnob: T,
    C.LightSwitch: T,
    C.Television: T,
    # Food that slices, and the pieces it leaves.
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
    # Things that are only picked up and put down.
    **dict.fromkeys(
        (
            *(C.AlarmClock, C.BaseballBat, C.BasketBall, C.Book, C.Boots, C.CD, C.Candle),
            *(C.CellPhone, C.Cloth, C.CreditCard, C.DishSponge, C.Fork, C.Glassbottle),
            *(C.HandTowel, C.Kettle, C.KeyChain, C.Ladle, C.Newspaper, C.PaperTowelRoll, C.Pen),
            *(C.Pencil, C.PepperShaker, C.Pillow, C.Plunger, C.RemoteControl, C.SaltShaker),
            *(C.ScrubBrush, C.SoapBar, C.SoapBottle, C.Spatula, C.Spoon, C.SprayBottle),
            *(C.Statue, C.TeddyBear, C.TennisRacket, C.TissueBox, C.ToiletPaper, C.Towel),
            *(C.Vase, C.Watch, C.WateringCan, C.WineBottle),
        ),
        P,
    ),
    # Scenery: seen, never acted on.
    **dict.fromkeys(
        (
            *(C.Blinds, C.Curtains, C.HousePlant, C.LaundryHamperLid, C.Mirror, C.Painting),
            *(C.Poster, C.ShowerCurtain, C.ShowerDoor, C.ShowerGlass, C.ShowerHead, C.Window),
        ),
        Cap.NONE,
    ),
}
"""Every class's capabilities as ALFRED's expert plans with them."""


def caps(cls: C) -> Cap:
    """The capabilities of ``cls`` as ALFRED's expert plans with it."""
    return CAPABILITIES.get(cls, Cap.NONE)


def has(cls: C, cap: Cap) -> bool:
    return bool(caps(cls) & cap)


@dataclass(frozen=True, slots=True)
class Difference:
    """How GridHome knowingly differs from ALFRED on one class, and why."""

    why: str
    adds: Cap = Cap.NONE  # capabilities GridHome gives the class beyond ``CAPABILITIES``
    drops: Cap = Cap.NONE  # capabilities of ``CAPABILITIES`` GridHome does not model
    absent: bool = False  # GridHome builds no object of this class


_PIECE = "GridHome slices in place: the whole keeps its class and is marked sliced"
_SCENERY = "scenery that no plan acts on: GridHome leaves it out"
_NO_ROOM = "not modelled: no GridHome room holds one, and scenes imported from ALFRED leave it out"

GRIDHOME_DIFFERS: Final[dict[C, Difference]] = {
    C.Box: Difference(
        "GridHome's box, as AI2-THOR's, opens and closes (an ALFRED scene may start one shut); "
        "ALFRED's expert never opens or closes one, so the completer plans no such sub-goal "
        "(LID) and GridHome's executor lifts a shut lid as part of putting into the box",
        adds=OP,
        drops=Cap.LID,
    ),
    C.Egg: Difference(
        "AI2-THOR cracks a sliced egg (EggCracked); GridHome does not, and no ALFRED task "
        "slices an egg",
        drops=Cap.SLICEABLE,
    ),
    C.CoffeeMachine: Difference(
        "GridHome's coffee machine is only a place for mugs and cups: no ALFRED task switches "
        "one on",
        drops=T,
    ),
    **dict.fromkeys(
        (C.AppleSliced, C.BreadSliced, C.LettuceSliced, C.PotatoSliced, C.TomatoSliced),
        Difference(_PIECE, absent=True),
    ),
    C.EggCracked: Difference("GridHome does not crack eggs (see Egg)", absent=True),
    C.Sink: Difference(
        "GridHome has only the basin (SinkBasin), as ALFRED's plans use", absent=True
    ),
    C.Bathtub: Difference(
        "GridHome has only the basin (BathtubBasin), as ALFRED's plans use", absent=True
    ),
    C.Lamp: Difference("GridHome's lamps are a DeskLamp or a FloorLamp", absent=True),
    **dict.fromkeys(
        (C.Chair, C.Footstool, C.LaundryHamper, C.LightSwitch, C.StoveKnob, C.Television),
        Difference(_NO_ROOM, absent=True),
    ),
    C.Toaster: Difference(_NO_ROOM, absent=True),
    **dict.fromkeys(
        (
            *(C.Blinds, C.Curtains, C.HousePlant, C.LaundryHamperLid, C.Mirror, C.Painting),
            *(C.Poster, C.ShowerCurtain, C.ShowerDoor, C.ShowerGlass, C.ShowerHead, C.Window),
        ),
        Difference(_SCENERY, absent=True),
    ),
}
"""Where GridHome knowingly differs from ALFRED: one row per class, with the reason."""

GRIDHOME_CLASSES: Final = tuple(
    c for c in C if not (c in GRIDHOME_DIFFERS and GRIDHOME_DIFFERS[c].absent)
)
"""The classes GridHome builds: every wire class its difference table does not leave out."""


def gridhome_caps(cls: C) -> Cap:
    """The capabilities of ``cls`` in GridHome: ALFRED's, with the documented differences."""
    d = GRIDHOME_DIFFERS.get(cls)
    if d is not None and d.absent:
        raise KeyError(f"GridHome builds no {cls.value}: {d.why}")
    found = caps(cls)
    return found if d is None else (found | d.adds) & ~d.drops


_CAMEL = re.compile(r"(?<=[a-z])(?=[A-Z])")


def camel_words(name: str) -> str:
    """A CamelCase class name as lower-case words: ``"ButterKnife"`` -> ``"butter knife"``.

    A run of capitals stays one word (``"TVStand"`` -> ``"tvstand"``, ``"CD"`` -> ``"cd"``);
    the phrase tables name those classes themselves ("tv stand").
    """
    return _CAMEL.sub(" ", name).lower()


SLICED: Final[dict[C, C]] = {
    C.Apple: C.AppleSliced,
    C.Bread: C.BreadSliced,
    C.Lettuce: C.LettuceSliced,
    C.Potato: C.PotatoSliced,
    C.Tomato: C.TomatoSliced,
    C.Egg: C.EggCracked,
}
"""What slicing a class leaves behind (ALFRED names the pieces ``<Class>Sliced``)."""


def piece_of(cls: str) -> str:
    """The class of a piece of ``cls`` (``"Apple"`` -> ``"AppleSliced"``); KeyError if none."""
    whole = C.__members__.get(cls)
    if whole is None or whole not in SLICED:
        raise KeyError(f"slicing {cls!r} leaves no pieces")
    return SLICED[whole].value


PIECE_SUFFIXES: Final = ("Sliced", "Cracked")
"""How ALFRED's names mark a piece (``AppleSliced_2``, ``EggCracked_0``)."""


def whole_of(name: str) -> tuple[str, bool]:
    """(the whole's class, is a piece) for a class name: ``"AppleSliced"`` -> ``("Apple", True)``.

    GridHome keeps a sliced object its class (sliced in place), so a piece is counted as its
    whole. A name that is no piece comes back as it is.
    """
    for suffix in PIECE_SUFFIXES:
        whole = name.removesuffix(suffix)
        if whole != name and whole in C.__members__ and SLICED.get(C(whole)) == name:
            return whole, True
    return name, False


# How people name things. A phrase maps to candidate classes, preferred first; the reasoner
# keeps the first candidate that is observed (so "knife" is a ButterKnife when only a butter
# knife is present, and "table" is whichever table the room has).
_SAID: Final[dict[str, tuple[C, ...]]] = {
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
    # What a knife or spoon is like says which one (ALFRED train: "sharp knife" 74 Knife
    # and 0 ButterKnife, "large spoon" 25 Ladle and 0 Spoon); colours are the scene's.
    **dict.fromkeys(
        [f"{like} knife" for like in ("sharp", "large", "big", "long", "handled", "kitchen")]
        + ["chef knife", "carving knife", "serrated knife"],
        (C.Knife,),
    ),
    **dict.fromkeys(
        [f"{like} spoon" for like in ("large", "big", "serving", "soup", "measuring")],
        (C.Ladle, C.Spoon),
    ),
    "counter": (C.CounterTop,),
    "counter top": (C.CounterTop,),
    "kitchen counter": (C.CounterTop,),
    # An island in a room with a dining table is that table (ALFRED train: 335 of 359
    # gotos and puts when one is observed); else it is the counter.
    "island": (C.DiningTable, C.CounterTop),
    "table": (C.DiningTable, C.SideTable, C.CoffeeTable, C.Desk, C.CounterTop),
    "kitchen table": (C.DiningTable, C.CounterTop),
    "dining table": (C.DiningTable, C.CounterTop),
    "dinner table": (C.DiningTable, C.CounterTop),
    "side table": (C.SideTable, C.DiningTable),
    "end table": (C.SideTable, C.CoffeeTable),
    "night stand": (C.SideTable,),
    "nightstand": (C.SideTable,),
    "bedside table": (C.SideTable,),
    # The table or stool by the bed is the night stand (ALFRED train walks: "bed table" a
    # SideTable 6 of 6, "bed stool" 2 of 2; read as "table" or "bed" they went elsewhere).
    "bed table": (C.SideTable,),
    "bed stool": (C.SideTable,),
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
    # "put the box on the bench": ALFRED's benches are low shelves. ALFRED train, the walks'
    # and puts' gold places of steps that say "bench": Shelf 46, Box 7, CoffeeTable 5,
    # CounterTop 4, none above 2 else.
    "bench": (C.Shelf,),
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
    # "grab the pink bar by the sink": a bar alone is the soap. ALFRED train, steps that say
    # "bar" not followed by "of": 248, a SoapBar among the gold objects in 184, a SoapBottle
    # in 7 (the other 57 steps touch no soap: walks, mostly).
    "bar": (C.SoapBar,),
    "soap bottle": (C.SoapBottle,),
    "soap dispenser": (C.SoapBottle,),
    "bottle of soap": (C.SoapBottle,),  # not the head noun's "bottle" (a wine bottle first)
    "bottle of wine": (C.WineBottle,),
    "set of keys": (C.KeyChain,),
    "tv remote": (C.RemoteControl,),
    "roll of toilet paper": (C.ToiletPaper,),
    "cooking pot": (C.Pot,),
    "loaf of bread": (C.Bread,),
    "dispenser": (C.SoapBottle,),
    "dish soap": (C.SoapBottle,),
    "spray": (C.SprayBottle,),
    "spoon": (C.Spoon, C.Ladle),
    "cleaning spray": (C.SprayBottle,),
    "bottle of spray": (C.SprayBottle,),
    "bottle of cleaning spray": (C.SprayBottle,),
    # A pump, lotion or perfume bottle is ALFRED's SoapBottle (train: 32, 113 and 11 takes).
    "pump bottle": (C.SoapBottle,),
    "lotion": (C.SoapBottle,),
    "lotion bottle": (C.SoapBottle,),
    "bottle of lotion": (C.SoapBottle,),
    "perfume": (C.SoapBottle,),
    "perfume bottle": (C.SoapBottle,),
    # "The container" people take is a bowl when one is observed (train: 42 of 78 takes).
    "container": (C.Bowl, C.Box, C.Pot, C.Cup, C.SoapBottle),
    "vase": (C.Vase, C.Glassbottle),
    "toilet paper": (C.ToiletPaper,),
    "roll": (C.ToiletPaper, C.PaperTowelRoll),
    "toilet paper roll": (C.ToiletPaper,),
    "toilet roll": (C.ToiletPaper,),
    "toilet paper holder": (C.ToiletPaperHanger,),
    "toilet paper hanger": (C.ToiletPaperHanger,),
    # Its other names in ALFRED train (puts of toilet paper: 'the roll holder' 11 at the
    # hanger, 'paper dispenser' 5).
    "toilet paper roll holder": (C.ToiletPaperHanger,),
    "toilet roll holder": (C.ToiletPaperHanger,),
    "roll holder": (C.ToiletPaperHanger,),
    "paper holder": (C.ToiletPaperHanger,),
    "toilet paper dispenser": (C.ToiletPaperHanger,),
    "paper towel": (C.PaperTowelRoll,),
    "paper towels": (C.PaperTowelRoll,),
    # ALFRED's tasks take a HandTowel every time one is called a towel (350 of 350 in
    # train); the bath Towel stays on its holder.
    "towel": (C.HandTowel, C.Towel),
    "hand towel": (C.HandTowel, C.Towel),
    "towel rack": (C.TowelHolder, C.HandTowelHolder),
    # A rack alone is a cart or a shelf (ALFRED train: 208 puts and walks before them end
    # at a Cart, 73 at a Shelf; "the top rack" of a fridge is its shelf).
    "rack": (C.Cart, C.Shelf),
    "towel bar": (C.TowelHolder, C.HandTowelHolder),
    "towel holder": (C.TowelHolder, C.HandTowelHolder),
    "towel ring": (C.HandTowelHolder, C.TowelHolder),
    # "The (metal) ring on the wall", "the rung", "the towel hook": ALFRED train, walks
    # before takes that say "ring" (not "key ring") end at the HandTowelHolder 100 times,
    # the counter 4, a dresser once (a watch); "hook" 11 of 11, "rung" 2 of 2.
    "ring": (C.HandTowelHolder, C.TowelHolder),
    "rung": (C.HandTowelHolder, C.TowelHolder),
    "towel hook": (C.HandTowelHolder, C.TowelHolder),
    "towel hanger": (C.HandTowelHolder, C.TowelHolder),
    "hand towel holder": (C.HandTowelHolder, C.TowelHolder),
    "rag": (C.Cloth,),
    # Names ALFRED's annotators use for a class where nothing else bears the name (ALFRED
    # train, the classes taken in steps that say it): magazine 15 Book, candlestick 17
    # Candle, goblet 23 Cup, scoop 38 Ladle, grinder 16 PepperShaker (3 SaltShaker), tube
    # 61 ToiletPaper (an empty roll).
    "magazine": (C.Book, C.Newspaper),
    "candlestick": (C.Candle,),
    "goblet": (C.Cup, C.Mug),
    "scoop": (C.Ladle,),
    "grinder": (C.PepperShaker, C.SaltShaker),
    "pepper grinder": (C.PepperShaker,),
    "tube": (C.ToiletPaper,),
    # More of them, counted the same way (ALFRED train takes): textbook 5 Book (1 other),
    # handbook 2 Book, laddle 3 Ladle, media device 12 CellPhone, ipod 2 CellPhone, sprayer
    # 6 SprayBottle (2 other), cleaner 20 SprayBottle (3 other), figure 5 Statue, carafe 2
    # Glassbottle, chalice 6 Cup (1 other), plum 10 Potato, avocado 7 Potato (4 other),
    # shirt 3 Cloth, fabric 2 Cloth; a tray is a plate 40 times, a pan 7 and a pot 5.
    "textbook": (C.Book,),
    "handbook": (C.Book,),
    "laddle": (C.Ladle,),
    "media device": (C.CellPhone,),
    "ipod": (C.CellPhone,),
    "sprayer": (C.SprayBottle,),
    "cleaner": (C.SprayBottle,),
    "figure": (C.Statue,),
    "carafe": (C.Glassbottle,),
    "chalice": (C.Cup, C.Mug),
    "plum": (C.Potato,),
    "avocado": (C.Potato,),
    "shirt": (C.Cloth,),
    "fabric": (C.Cloth,),
    "tray": (C.Plate, C.Pan, C.Pot),
    # "The (green) vegetable" is a lettuce 34 times and a potato 8; a pear an apple 17 of 20.
    "vegetable": (C.Lettuce, C.Potato),
    "pear": (C.Apple,),
    "washcloth": (C.Cloth,),
    "wash cloth": (C.Cloth,),
    # Read as a name, "wash" is no cleaning verb there (ALFRED train: 11 of 11 takes Cloth).
    "wash rag": (C.Cloth,),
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


def _plural_word(word: str) -> str:
    if word.endswith("knife"):
        return word[:-2] + "ves"
    if word.endswith("y") and word[-2:-1] not in "aeiou":
        return word[:-1] + "ies"
    return word + ("es" if word.endswith(("s", "sh", "ch", "x")) else "s")


def _build_phrases() -> dict[str, tuple[C, ...]]:
    names: dict[str, tuple[C, ...]] = {}
    for cls in C:
        if cls in SLICED.values():
            continue  # pieces are named through "slice of X" in context, not by themselves
        for phrase in (camel_words(cls.value), cls.value.lower()):
            names.setdefault(phrase, (cls,))
    names.update(_SAID)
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


PHRASES: Final[dict[str, tuple[C, ...]]] = _build_phrases()
"""Lower-case phrase (and its plural) -> candidate classes, preferred first."""

# Longest first, so that "butter knife" owns its words before "knife" is looked for.
_PHRASES_LONGEST_FIRST: Final = sorted(PHRASES.items(), key=lambda kv: -len(kv[0]))


def phrases_in(
    text: str, keep: Callable[[tuple[C, ...]], bool] | None = None
) -> list[tuple[int, tuple[C, ...]]]:
    """The vocabulary's phrases found in ``text``: (where the phrase starts in the text
    padded with one space, its candidate classes), longest phrase first. Each phrase owns
    its words, so a shorter one inside it is not found again; a phrase whose classes
    ``keep`` refuses is passed over and owns nothing."""
    lowered = " " + re.sub(r"[^a-z ]+", " ", text.lower()) + " "
    taken = [False] * len(lowered)
    found: list[tuple[int, tuple[C, ...]]] = []
    for phrase, classes in _PHRASES_LONGEST_FIRST:
        if keep is not None and not keep(classes):
            continue
        for m in re.finditer(rf"(?<= ){re.escape(phrase)}(?= )", lowered):
            if any(taken[m.start() : m.end()]):
                continue
            taken[m.start() : m.end()] = [True] * (m.end() - m.start())
            found.append((m.start(), classes))
    return found


# How GridHome's instruction writer names a class: its synonyms, the plain name first (the one a
# "slice of ..." takes). A class without a row is written as its CamelCase words. The writer
# draws from these rows, so changing one changes every GridHome episode's text.
WRITTEN_NAMES: Final[dict[str, tuple[str, ...]]] = {
    C.Fridge: ("fridge", "refrigerator"),
    C.CounterTop: ("counter", "countertop", "kitchen counter"),
    C.Microwave: ("microwave", "microwave oven"),
    C.GarbageCan: ("garbage can", "trash can", "bin", "trash bin"),
    C.SinkBasin: ("sink", "sink basin"),
    C.DiningTable: ("dining table", "table", "kitchen table"),
    C.CoffeeTable: ("coffee table", "low table"),
    C.SideTable: ("side table", "night stand", "end table"),
    C.StoveBurner: ("stove", "burner", "stove top"),
    C.Cabinet: ("cabinet", "cupboard"),
    C.Drawer: ("drawer",),
    C.Desk: ("desk",),
    C.Dresser: ("dresser", "chest of drawers"),
    C.Bed: ("bed",),
    C.Sofa: ("sofa", "couch"),
    C.ArmChair: ("armchair", "chair"),
    C.Shelf: ("shelf", "shelves"),
    C.Toilet: ("toilet",),
    C.BathtubBasin: ("bathtub", "tub"),
    C.TowelHolder: ("towel rack", "towel holder"),
    C.HandTowelHolder: ("hand towel holder", "towel ring"),
    C.ToiletPaperHanger: ("toilet paper holder",),
    C.TVStand: ("TV stand", "television stand"),
    C.CoffeeMachine: ("coffee maker", "coffee machine"),
    C.Safe: ("safe",),
    C.Ottoman: ("ottoman", "footstool"),
    C.Cart: ("cart",),
    C.FloorLamp: ("floor lamp", "lamp", "standing lamp"),
    C.DeskLamp: ("desk lamp", "lamp", "table lamp"),
    C.Faucet: ("faucet", "tap"),
    C.Mug: ("mug", "coffee mug"),
    C.Cup: ("cup", "glass"),
    C.RemoteControl: ("remote", "remote control", "TV remote"),
    C.CellPhone: ("phone", "cell phone", "cellphone"),
    C.KeyChain: ("keys", "key chain", "set of keys"),
    C.CreditCard: ("credit card", "card"),
    C.AlarmClock: ("alarm clock", "clock"),
    C.Laptop: ("laptop", "computer"),
    C.SoapBottle: ("soap bottle", "bottle of soap", "soap dispenser"),
    C.SoapBar: ("bar of soap", "soap"),
    C.SprayBottle: ("spray bottle", "spray"),
    C.TissueBox: ("tissue box", "box of tissues"),
    C.ToiletPaper: ("toilet paper", "roll of toilet paper"),
    C.DishSponge: ("sponge", "dish sponge"),
    C.ButterKnife: ("butter knife", "knife"),
    C.Knife: ("knife", "kitchen knife"),
    C.WineBottle: ("wine bottle", "bottle of wine"),
    C.Glassbottle: ("glass bottle", "bottle"),
    C.Pillow: ("pillow", "cushion"),
    C.Newspaper: ("newspaper", "paper"),
    C.PepperShaker: ("pepper shaker", "pepper"),
    C.SaltShaker: ("salt shaker", "salt"),
    C.Pan: ("pan", "frying pan", "skillet"),
    C.Pot: ("pot", "cooking pot"),
    C.HandTowel: ("hand towel", "towel"),
    C.Statue: ("statue", "figurine"),
    C.CD: ("CD", "disc"),
    C.Watch: ("watch", "wristwatch"),
    C.Bread: ("bread", "loaf of bread"),
    C.Lettuce: ("lettuce", "head of lettuce"),
    C.WateringCan: ("watering can",),
}


# How the localizer's training texts name a class (``thinkbot.lab.localizer_data``), the same way.
# Kept apart from WRITTEN_NAMES: the committed localizer weights were trained on texts drawn from
# these rows, so changing one changes the training data (retrain to change it).
LOCALIZER_TRAINING_NAMES: Final[dict[str, tuple[str, ...]]] = {
    C.CounterTop: ("counter", "countertop", "kitchen counter"),
    C.StoveBurner: ("stove", "stove burner", "burner"),
    C.SinkBasin: ("sink", "sink basin"),
    C.BathtubBasin: ("bathtub", "tub"),
    C.GarbageCan: ("garbage can", "trash can", "bin"),
    C.DiningTable: ("dining table", "table"),
    C.CoffeeMachine: ("coffee machine", "coffee maker"),
    C.Fridge: ("fridge", "refrigerator"),
    C.TVStand: ("tv stand", "television stand"),
    C.RemoteControl: ("remote control", "remote"),
    C.CellPhone: ("cell phone", "phone"),
    C.SideTable: ("side table", "nightstand"),
    C.KeyChain: ("keychain", "keys"),
    C.CD: ("cd",),
}


def written_names(
    cls: str, table: Mapping[str, tuple[str, ...]] = WRITTEN_NAMES
) -> tuple[str, ...]:
    """The names ``table`` writes for ``cls``, the plain name first; its CamelCase words if none."""
    return table.get(cls) or (camel_words(cls),)
