"""The completer's commonsense knowledge base, as data.

What the reasoner and the guard know about the world beyond the shared vocabulary: where an
unseen object probably is, which fixtures name a spot on the counter, which appliance reaches a
state, what a name may stand in for, and which words state a goal. What each class can do
(``Cap``, ``CAPABILITIES``, ``caps``, ``has``), how people name things (``NAMES``) and what slicing
leaves (``SLICED``) are ``thinkbot.vocabulary``'s tables, re-exported here for the completer.
The reasoner (``reasoner/``, built from skills) and the guard ask these tables, not class
names; the few names left in code say why (``reasoner/appliances.py``'s ``TAP``, ``guard.py``'s
faucet beside a sink).

The capabilities follow AI2-THOR / ALFRED: a class is ``openable`` when ALFRED's expert
opens it before taking from or putting into it, ``pickupable`` when the agent can hold it,
``receptacle`` when things can be put in or on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from thinkbot.client.schema import ObjectClass as C
from thinkbot.vocabulary import CAPABILITIES, SLICED, Cap, caps, has
from thinkbot.vocabulary import PHRASES as NAMES

__all__ = [
    "APPLIANCES",
    "BESIDE_COUNTER",
    "CAPABILITIES",
    "DESCRIBED_AS",
    "FILLED_IN_VESSEL_TASKS",
    "GOAL_WORDS",
    "LAST_RESORT",
    "LIKELY_IN",
    "LOOK_ALIKES",
    "NAMES",
    "NAMES_FOR_PUT_PLACES",
    "NOT_WALKED_TO",
    "OMITTED_FIXTURES",
    "PUT_BESIDE",
    "RIMMED",
    "SLICED",
    "STAND_INS",
    "TAKEN_AT",
    "WALKED_TO_INSTEAD",
    "Cap",
    "GoalWords",
    "caps",
    "has",
    "likely_containers",
]


BESIDE_COUNTER: Final = frozenset({C.SinkBasin, C.StoveBurner, C.CoffeeMachine, C.Toaster})
"""Fixtures built into or standing on the counter: people name them to say where on the
counter something is ("walk to the sink" when the apple lies on the counter by the sink)."""

APPLIANCES: Final = (C.Microwave, C.Fridge, C.SinkBasin, C.BathtubBasin, C.Sink, C.Bathtub)
"""Where a state is reached, most usual first; the reasoner picks one by capability."""

STAND_INS: Final[dict[C, tuple[C, ...]]] = {
    C.TVStand: (C.Dresser,),  # a TV often stands on a dresser
    C.Desk: (C.DiningTable, C.SideTable, C.Dresser),  # the table people work at
    # Furniture with drawers, doors or shelves goes by each other's names.
    C.Dresser: (C.Shelf, C.Desk, C.SideTable, C.CounterTop),
    C.SideTable: (C.Dresser, C.Shelf, C.DiningTable),
    C.Cabinet: (C.Shelf, C.Dresser, C.CounterTop, C.SideTable),
    C.Drawer: (C.Dresser, C.SideTable, C.Cabinet),
    C.CounterTop: (C.Shelf, C.Dresser),
    C.Shelf: (C.Desk, C.SideTable, C.Cart, C.CounterTop),
    C.TowelHolder: (C.HandTowelHolder,),
    C.HandTowelHolder: (C.TowelHolder,),
}
"""What a name may mean when the class it names is not observed: a stand-in, only where
the observations tie it to the step (the object to take lies on it). Without that tie an
agent that has not yet seen the desk walks to a table (GridHome valid_seen full SR 95.0
-> 92.5 with stand-ins taken on the name alone). A walk before a put takes an observed
stand-in only once the agent searched for the named class and found none (the request's
``not_found``): taken on the name alone, "the side table" led to the dresser in sight
while the side table was still unseen (GridHome valid_seen full SR 96.0 -> 91.0 at
d9251d8). ``NAMES_FOR_PUT_PLACES`` lists the names that need no search. "Spoon" for a
ladle is not a stand-in but a name: ``PHRASES`` lists the Ladle as its second candidate
(ALFRED train: 214 of 738 "spoon" takes are a ladle), taken when a ladle and no spoon is
observed. Each tuple is the likeliest first, from ALFRED train walks whose named class was
searched for in vain: "the shelf" was a side table 105 times with a counter and a side table
in sight (the counter none), a cart 67 times with a cart; "the dresser" a shelf 16 times with
a desk and a shelf (train bench 0.9001 / 0.5876 -> 0.9016 / 0.5926)."""

LOOK_ALIKES: Final[dict[C, tuple[C, ...]]] = {
    C.Bowl: (C.Vase,),
    C.Pot: (C.Vase,),
}
"""What an object to take may be when the class its name says was searched for and not
found (the request's ``not_found``) and none is observed: an observed thing of a shape
people give that name. ALFRED train: of the takes of a Vase whose step does not say
"vase", 20 say "bowl" and 2 "pot" (valid_seen 97-98, "the blue bowl" on a TV stand that
holds a vase and the room no bowl). Only after the search, never on the name alone: a
bowl is usually in a closed cabinet the agent has not opened yet."""

NAMES_FOR_PUT_PLACES: Final[dict[C, C]] = {C.TVStand: C.Dresser}
"""Put places whose name, in a put step, names another class: the key is never a put
place in the task sets (ALFRED train and valid_seen put 72 trajectories on a Dresser and none
on a TVStand; GridHome's generator ends no task at a TVStand), and ALFRED's annotators call
the dresser the TV stands on "the TV stand" (valid_seen bench: 13 of 13 such walks before a
put). So the walk before the put goes to an observed value class when no key class is
observed, without searching for the key first. The other ``STAND_INS`` are names of kinds
that the task sets do put things on (side tables, dressers, cabinets, shelves): there the
named one is searched for first (``CompleteRequest.not_found``)."""

TAKEN_AT: Final[dict[C, C]] = {
    # A hand towel hangs on its holder; the holder may be missing from what is observed
    # (ALFRED's layouts often omit it) while the towel is seen at its pose.
    C.HandTowel: C.HandTowelHolder,
    # Things that stand on the floor, on no furniture: the walk ends at the thing itself.
    **{c: c for c in (C.TennisRacket, C.BasketBall, C.BaseballBat, C.Plunger)},
}
"""Where ALFRED's expert walks to take a class, whatever the steps name ("walk to the
toilet", then "pick up the plunger": the walk is to the plunger). ALFRED train, walks
before a take, by the class taken: a HandTowel at its HandTowelHolder 384 of 393 (the
counter 9), a TennisRacket / BasketBall / BaseballBat / Plunger at the thing itself 112 /
87 / 70 / 60 of as many. Not the WateringCan (itself 72 of 99, a coffee table 18, a shelf
9) nor the Box (142 of 255): a shelf or a sofa holds them too often. An object seen
beside a place the steps name lies on it (GridHome's basket ball on the dresser, its towels
on the counter): there the place stands (``skills/take.py``)."""

NOT_WALKED_TO: Final = frozenset({C.TVStand})
"""Furniture ALFRED's expert never walks to: of 67,778 walks in ALFRED train, none ends at a
TV stand, though one is observed in the room of 3,802. A walk before a take from it goes to
the object itself (207 of 260 such walks in train; the other 53 at a table or shelf nearby);
a put on it goes to the dresser (``NAMES_FOR_PUT_PLACES``)."""

OMITTED_FIXTURES: Final = frozenset(
    {
        C.GarbageCan,
        C.Toilet,
        C.ToiletPaperHanger,
        C.HandTowelHolder,
        C.CoffeeMachine,
        C.StoveBurner,
        C.SinkBasin,
    }
)
"""Fixtures whose absence from the observations says nothing: ALFRED's layouts omit them
(GridHome's importer adds one wherever the plan uses it, a pickup's source included), so
one not observed is not seen yet rather than missing. A walk before a take to a place
not observed goes to the object in sight only when the place is none of these nor a
fixture of the counter (``BESIDE_COUNTER``: "the toaster" says where on the counter);
``skills/take.py``. ALFRED train bench, walks before a take answered with a place the
room's list lacks while the object is listed: to one of these the gold walk went to
that very place 1,200 times (the pan on the burner, the towel on its holder), where
going to the object's receptacle broke 68 steps; without them 117 fixed, none broken."""

FILLED_IN_VESSEL_TASKS: Final = frozenset({C.Bowl, C.Box, C.Cup, C.Mug, C.Pan, C.Plate, C.Pot})
"""Movable receptacles ALFRED's expert puts things into only in a task that carries things
in one (``Goal.vessel``, or a later step naming the receptacle: "pick up the pan with the
knife"); elsewhere "place the knife in the bowl on the table", "put the tomato on the plate
in the microwave" are puts on the table, into the microwave. ALFRED train, gold puts per
trajectory: in tasks without a movable receptacle 9,443 on furniture and none into one of
these; in the others 1,027 into them (Bowl 153, Box 124, Cup 118, Mug 138, Pan 172, Plate
179, Pot 143) and 1,087 on furniture. Bench: train 328 steps fixed and 5 broken (mostly
"put the knife in the bowl" and walks to furniture), valid_seen 15 and 0."""

WALKED_TO_INSTEAD: Final[dict[C, C]] = {C.Toaster: C.CounterTop}
"""Fixtures ALFRED's expert never walks to, and where it walks instead: the counter a toaster
stands on (0 of 67,778 train walks end at a Toaster; of the 96 the completer sent there, 81
ended at the CounterTop)."""

PUT_BESIDE: Final[dict[C, tuple[C, ...]]] = {
    C.SinkBasin: (C.CounterTop,),
    C.CoffeeMachine: (C.CounterTop,),
    C.BathtubBasin: (C.CounterTop,),
    C.Microwave: (C.CounterTop, C.SideTable, C.DiningTable),
}
"""Where a thing put beside a fixture goes, when the put names no place but the fixture as
a landmark ("put the candle to the left of the sink", "in front of the microwave", "between
the two sinks"): on the surface it stands on, of these the one observed nearest the fixture.
ALFRED train, walks before such puts (every place named a landmark, the first one by a word
of side): beside the sink the expert went to the CounterTop 89 times and the SinkBasin 9;
beside the coffee machine the CounterTop 20 and the machine none (the 33 "under the coffee
maker" are in it); beside the tub the CounterTop 9 and the basin 2; beside the microwave
the SideTable it stands on 42 and the CounterTop 4, the microwave none. Not the stove: a
thing set by a burner goes into the pot or pan on it (34 of 56)."""

RIMMED: Final = frozenset({C.BathtubBasin})
"""Basins with a rim things stand on, which is no place ALFRED's expert walks to (the tub's
rim is not among the observed receptacles): a take "on the edge of the tub", "on the tub" is
walked to the object itself, one "from the tub", "in the tub" to the basin. ALFRED train,
walks before such takes: on the tub or its edge, ledge, rim, corner or side, the object itself
188 times and the basin 15; in it, the basin 250 and the object 43. Not the sink: with its
counter around it, "on the sink" is the counter (``BESIDE_COUNTER``)."""

FIRM_NAMES: Final = frozenset({"mug", "coffee mug", "coffee cup", "pot"})
"""Names whose first class is meant even when only another of their classes is observed:
the named one is searched for, and the other is taken only once that search gave up (the
request's ``not_found``). ALFRED train, pickup steps by the class taken: "mug" a Mug 1,247
times and a Cup 33, "coffee mug" 119 to 1, "coffee cup" 108 to 1, "pot" a Pot 638 and a Pan
29. Not "cup" (a Cup 713, a Mug 488), "pan" (895 to 278), "spoon" (524 to 164) or "towel"
(a HandTowel 315, a Cloth 88): there what is observed decides."""

DESCRIBED_AS: Final[dict[C, tuple[str, ...]]] = {
    C.Knife: ("sharp", "large", "yellow", "handle", "chef"),
    C.ButterKnife: ("silver", "gray", "grey", "butter"),
    C.Mug: ("coffee", "maker", "machine"),
    C.Cup: ("glass", "green", "orange"),
    C.Ladle: ("large", "handle", "golden"),
    C.Pan: ("fry", "sauce"),
    C.SoapBottle: ("lotion", "pump", "dispenser"),
    C.SprayBottle: ("spray", "yellow"),
    C.Glassbottle: ("glass", "clear"),
    C.WineBottle: ("wine",),
}
"""Words (stems) of a step that pick one of a name's classes when several of them are
observed: "the knife with the yellow handle" is the Knife, "the silver knife" the
ButterKnife, "the cup in the coffee machine" a Mug. A word counts only for the candidates
of the name it describes ("large" is the Knife of "knife", the Ladle of "spoon"). ALFRED
train, takes whose name has two or more of its classes observed, by the class taken:
"knife" with yellow 290 Knife / 12 ButterKnife, handle(d) 237 / 13, large 105 / 3, sharp
55 / 2, silver 1 / 61, gray 0 / 47; "cup" with coffee 125 Mug / 2 Cup, maker 53 / 1,
machine 23 / 0, green 0 / 57, orange 0 / 25, glass 2 / 22; "spoon" with large 43 Ladle /
0 Spoon, handle 23 / 0, golden 17 / 0; "pan" with fry(ing) 20 Pan / 0 Pot, sauce 19 / 0;
"bottle" with lotion 79 SoapBottle / 0, pump 31 / 0, spray 14 / 406 SprayBottle, yellow 0 /
40, wine 96 WineBottle / 0; "soap" with dispenser 65 SoapBottle / 2 SoapBar; "vase" a
Glassbottle 15 times and a Vase none ("the glass vase", "a clear vase"). The place a thing
is taken from describes it too: "the cup on the coffee maker" is a Mug (``_own_words``)."""

LAST_RESORT: Final = frozenset({C.CounterTop})
"""Classes a name covers only when nothing else it names is observed: "table" is the
counter only in a room without a table (the counter may lie nearer the object named)."""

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
