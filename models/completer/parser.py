"""The instruction parser shared by the knowledge and literal backends (and the guard).

It turns one human step into words, the object mentions in it (each with its candidate
classes, preferred first) and the verbs it uses. It decides nothing about the world: that
is the reasoner's job, with the task progress and the observed objects at hand.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum
from functools import lru_cache
from typing import Final

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import NAMES, Cap, has

_MAX_PHRASE_WORDS = max(len(p.split()) for p in NAMES)
_WORD = re.compile(r"[a-z]+")


class Verb(StrEnum):
    """What a step asks for, before the reasoner fits it to the world."""

    GOTO = "goto"
    PICKUP = "pickup"
    PUT = "put"
    OPEN = "open"
    CLOSE = "close"
    TOGGLE_ON = "toggle_on"
    TOGGLE_OFF = "toggle_off"
    SLICE = "slice"
    HEAT = "heat"
    COOL = "cool"
    CLEAN = "clean"
    CARRY = "carry"  # "take the mug to the table": a walk while holding


_VERB_WORDS: dict[Verb, frozenset[str]] = {
    Verb.GOTO: frozenset(
        [
            "go",
            "goes",
            "walk",
            "walking",
            "turn",
            "head",
            "move",
            "proceed",
            "face",
            "step",
            "travel",
            "approach",
            "continue",
            "come",
            "navigate",
            "veer",
            "hang",
            "look",
        ]
    ),
    Verb.CARRY: frozenset(["carry", "bring", "bringing", "carrying"]),
    # "pickup" and "picks" too: ALFRED train, steps that say them take 17 of 17 and 8 of 9.
    Verb.PICKUP: frozenset(
        [
            "pick",
            "picking",
            "pickup",
            "picks",
            "take",
            "taking",
            "grab",
            "grabbing",
            "get",
            "remove",
            "lift",
            "retrieve",
            "collect",
            "obtain",
            "hold",
        ]
    ),
    Verb.PUT: frozenset(
        [
            "put",
            "putting",
            "place",
            "placing",
            "set",
            "drop",
            "leave",
            "insert",
            "deposit",
            "throw",
            "toss",
            "return",
            "rest",
            "dispose",
            "discard",
            "stick",
        ]
    ),
    Verb.OPEN: frozenset(["open"]),
    Verb.CLOSE: frozenset(["close", "shut"]),
    Verb.SLICE: frozenset(["cut", "chop", "dice"]),
    # The gerunds too ("remove the apple after cooling it"): ALFRED train, steps saying
    # "cooling" whose gold plan goes through the fridge 22 of 22, "heating" the microwave
    # 21 of 24, "rinsing" the tap 2 of 2 ("washing" 6 of 9 and "cleaning" 0 of 12 stay out).
    Verb.HEAT: frozenset(["heat", "heating", "warm", "cook", "bake", "nuke", "zap"]),
    Verb.COOL: frozenset(["cool", "cooling", "chill", "chilling", "refrigerate", "freeze"]),
    Verb.CLEAN: frozenset(["clean", "wash", "rinse", "rinsing", "scrub"]),
}
_WET_WORDS = frozenset(["wet", "soak", "dampen", "moisten"])


def _wets(words: tuple[str, ...], i: int) -> bool:
    """Whether the wet word at ``i`` is a verb ("wet the soap", "get it wet"), not the
    state of a thing ("the wet soap")."""
    before = words[i - 1] if i > 0 else ""
    after = words[i + 1] if i + 1 < len(words) else ""
    if before in ("the", "a", "an", "that", "this"):
        return False  # "put the wet soap": an adjective
    return (
        i == 0
        or before in ("and", "then", "to")
        or after in ("the", "a", "it", "them")
        or any(w in ("get", "make", "gets") for w in words[max(0, i - 5) : i])
    )


_SEARCH_WORDS = frozenset(["find", "search", "searching", "seek", "locate"])
_SWITCH_WORDS = frozenset(["turn", "switch", "flip", "click", "power", "press", "light"])
_SLICE_NOUN_BEFORE = frozenset(
    [
        *("a", "the", "one", "another", "of", "some", "two", "slice", "piece", "sliced"),
        # "search for a potato slice": after the food's name it is the piece.
        *("apple", "bread", "lettuce", "potato", "tomato"),
    ]
)


@dataclass(frozen=True, slots=True)
class Mention:
    """An object named in the text: its word span, the phrase and its candidate classes."""

    start: int
    end: int
    phrase: str
    candidates: tuple[ObjectClass, ...]
    landmark: bool = False  # "next to the sink": a reference point, not the place itself
    inside: bool = False  # "in the fridge", "from the drawer": the object is within it


@dataclass(frozen=True, slots=True)
class ParsedStep:
    text: str
    words: tuple[str, ...]
    mentions: tuple[Mention, ...]
    verbs: frozenset[Verb]
    mentions_slice: bool  # "a slice of bread", "the sliced apple": the pieces, not the whole

    def classes(self) -> list[ObjectClass]:
        """Every candidate class of every mention, in text order (duplicates removed)."""
        out: list[ObjectClass] = []
        for m in self.mentions:
            out.extend(c for c in m.candidates if c not in out)
        return out

    def has_word(self, *stems: str) -> bool:
        return any(w.startswith(s) for w in self.words for s in stems)

    @property
    def searches(self) -> bool:
        """ "Go find an egg", "search for a plate", "look for the tomato": the step looks
        for something not in sight, so not for one already observed."""
        w = self.words
        return any(
            word in _SEARCH_WORDS or (word == "look" and w[i + 1 : i + 2] == ("for",))
            for i, word in enumerate(w)
        )


def words_of(text: str) -> tuple[str, ...]:
    return tuple(_WORD.findall(text.lower()))


_LANDMARK_WORDS = frozenset(
    [
        "near",
        "beside",
        "by",
        "next",
        "left",
        "right",
        "front",
        "behind",
        "between",
        "past",
        "above",
        "below",
        "beneath",
        "under",
        "underneath",
        "across",
        "facing",
        "toward",
        "towards",
        "beyond",
        "besides",
        "opposite",
        "with",  # "the table with the plate on it": the plate tells which table
    ]
)
_PLACE_WORDS = frozenset(
    ["from", "on", "off", "in", "inside", "into", "onto", "at", "out", "top", "within"]
)


_SIDE_WORDS = frozenset(["left", "right", "front", "side", "back", "top", "bottom"])
_PART_WORDS = frozenset(["side", "middle", "center", "centre", "bottom", "back", "corner", "end"])


def _before(words: tuple[str, ...], start: int) -> list[str]:
    """The (up to 3) words before a mention, nearest first, without adjectives of side:
    "the left cabinet" keeps nothing of "left", "left of the sink" keeps "left"."""
    out: list[str] = []
    j = start - 1
    while j >= 0:
        w = words[j]
        if w == "of" and j > 0 and words[j - 1] in _PART_WORDS:
            # "in the middle of the sink", "on the left side of the table": the part is of
            # the thing, so the word before the part says where the thing is.
            j -= 2
            while j >= 0 and words[j] in ("the", "a", *_SIDE_WORDS):
                j -= 1
            continue
        j -= 1
        if w in _DESCRIPTIVE:
            continue  # "below the black shelf" reads "below"
        if w in _SIDE_WORDS and (j + 2 >= len(words) or words[j + 2] != "of"):
            continue  # not counted: "below the right side sink" still reads "below"
        out.append(w)
        if len(out) == 3:
            break
    return out


def _is_landmark(words: tuple[str, ...], start: int) -> bool:
    """Whether the words just before a mention make it a reference point."""
    for w in _before(words, start):
        if w in _PLACE_WORDS:
            return False
        if w in _LANDMARK_WORDS:
            return True
    return False


_BESIDE_WORDS: Final = frozenset(
    ["near", "beside", "besides", "by", "next", "left", "right", "front", "behind", "between"]
)


def is_beside(step: ParsedStep, mention: Mention) -> bool:
    """Whether a landmark is named as what something stands beside ("to the left of the
    sink", "in front of the microwave", "between the sinks"), not above, below or past it
    ("under the sink" is the cabinet there)."""
    if not mention.landmark:
        return False
    for w in _before(step.words, mention.start):
        if w in _BESIDE_WORDS:
            return True
        if w in _LANDMARK_WORDS:
            return False
    return False


_INSIDE_WORDS = frozenset(["in", "inside", "into", "from", "within", "out"])


def _is_inside(words: tuple[str, ...], start: int) -> bool:
    """Whether the nearest preposition before a mention puts something within it."""
    for w in _before(words, start):
        if w in _INSIDE_WORDS:
            return True
        if w in _PLACE_WORDS or w in _LANDMARK_WORDS:
            return False
    return False


_DESCRIPTIVE: Final = frozenset(
    [
        *("black", "white", "red", "blue", "green", "yellow", "brown", "grey", "gray"),
        *("pink", "purple", "orange", "silver", "golden", "beige", "tan", "dark"),
        *("wooden", "wood", "metal", "metallic", "plastic", "ceramic", "marble", "granite"),
        *("round", "square", "rectangular", "oval", "circular"),
    ]
)
"""Colours, materials and shapes: they describe a thing and never name one, so a name is
read across them. "The small black table" is the "small table" (a side table), "the big
wooden spoon" the "big spoon" (a ladle): the size word that makes the name stays, the
description between it and the noun does not break it. Size words are not here: they are
part of names ("small table", "large knife", "tall lamp")."""


DESCRIPTIVE: Final = _DESCRIPTIVE  # for the reasoner: words read across within a name


def find_mentions(words: tuple[str, ...]) -> tuple[Mention, ...]:
    """Longest-first phrase matches over the words, left to right, non-overlapping.

    Matching reads past ``_DESCRIPTIVE`` words between the words of a name (never at its
    start: "black" alone names nothing); the mention's span covers them."""
    found: list[Mention] = []
    core = [j for j, w in enumerate(words) if w not in _DESCRIPTIVE]
    k = 0
    n = len(core)
    while k < n:
        for size in range(min(_MAX_PHRASE_WORDS, n - k), 0, -1):
            phrase = " ".join(words[j] for j in core[k : k + size])
            classes = NAMES.get(phrase)
            if classes is not None:
                i, end = core[k], core[k + size - 1] + 1
                found.append(
                    Mention(i, end, phrase, classes, _is_landmark(words, i), _is_inside(words, i))
                )
                k += size
                break
        else:
            k += 1
    return _heads(words, found)


def _heads(words: tuple[str, ...], found: list[Mention]) -> tuple[Mention, ...]:
    """Keeps the head noun of names written side by side: in "the glass vase", "the bread
    knife", "the computer desk" the last name is the thing, the one before it a modifier.
    The head takes the modifier's span, so "from the glass vase" still reads as inside."""
    out: list[Mention] = []
    for m in found:
        if out and out[-1].end == m.start:
            first = out.pop()
            m = Mention(
                first.start,
                m.end,
                m.phrase,
                m.candidates,
                _is_landmark(words, first.start),
                _is_inside(words, first.start),
            )
        out.append(m)
    return tuple(out)


_EARLIER_WORDS: Final = frozenset(["just", "had", "have", "already", "previously", "first"])
_BEFORE_YOU_ENDS: Final = frozenset(
    ["of", "to", "behind", "near", "by", "beside", "before", "at", "for", "with", "around"]
)


def _after_you(words: tuple[str, ...], i: int) -> bool:
    """Whether the word at ``i`` follows "you" ("where you put", "the plate you just put
    in the fridge"): it tells of a put already done, which locates a thing; the step's
    own verb is elsewhere. ALFRED train has 174 such steps in 141,278, mostly the walk
    back of a pick-two task ("walk back to where you put the first bar of soap")."""
    j = i - 1
    while j >= 0 and words[j] in _EARLIER_WORDS:
        j -= 1
    if j < 0 or words[j] != "you":
        return False
    # "in front of you, place the knife inside": "you" ends a clause there (the comma is
    # gone from the words), and the put is the step's own.
    return j == 0 or words[j - 1] not in _BEFORE_YOU_ENDS


_OBJECT_AFTER_VERB: Final = frozenset(["the", "it", "a", "an", "them", "this", "that", "your"])


def _microwave_as_verb(words: tuple[str, ...], i: int) -> bool:
    """Whether "microwave" at ``i`` is the verb ("microwave the egg", "and microwave it"),
    not the place: after "to" it is a verb only before its object ("to microwave the egg";
    "walk forward to microwave" is a walk). ALFRED train: such steps read as heating sent
    walks through the heating chain."""
    before = words[i - 1] if i > 0 else ""
    if i == 0 or before == "then":
        return True
    # "and microwave it", but "the counter between the sink and microwave": a place.
    return (
        before in ("to", "and")
        and words[i + 1 : i + 2] != ()
        and words[i + 1] in _OBJECT_AFTER_VERB
    )


_TURNED_TO: Final = frozenset(["left", "right", "around", "towards", "toward", "to", "back"])
_TURN_WORDS: Final = frozenset(["left", "right", "turn", "u"])
_GET_TO_WORDS: Final = frozenset(["to", "there", "near", "close", "closer"])


def _walks_by_phrase(words: tuple[str, ...], i: int) -> bool:
    """Whether a pickup verb at ``i`` is part of a walk: "take a left", "take a sharp
    right", "take a u turn"; "get to the sink", "when you get there". ALFRED train: read as
    takes, such walks planned a pickup; read as walks, 250 steps were fixed and 5 broken."""
    word = words[i]
    after = words[i + 1 : i + 4]
    if word in ("take", "taking"):
        rest = [w for w in after if w not in ("a", "an", "another", "sharp", "quick", "slight")]
        return bool(rest) and rest[0] in _TURN_WORDS
    if word in ("get", "gets", "getting"):
        return bool(after) and after[0] in _GET_TO_WORDS
    return False


_PUT_WHEN_FIRST: Final = frozenset(
    ["stand", "lay", "sit", "lean", "trash", "placed", "places", "pace", "plant", "stab", "prop"]
)
"""Words that put when they open a step before its object ("stand the bat on the bed",
"lay the towel over the tank", "trash the paper", "pace the knife in the pan"); elsewhere
they are no put ("stand in front of the sink", "the night stand"). ALFRED train, steps that
open with one and then "the", "a", "it" ... (or "up" / "down" and then one): 124 of 124
put (53 "stand", 20 "lay", 20 "trash", 8 "sit", 6 "lean"); "stand up and turn" is a walk."""


def _puts_first(words: tuple[str, ...]) -> bool:
    """Whether the step opens with a ``_PUT_WHEN_FIRST`` word and then its object."""
    if len(words) < 2 or words[0] not in _PUT_WHEN_FIRST:
        return False
    nxt = 2 if words[1] in ("up", "down") else 1
    return words[nxt : nxt + 1] != () and words[nxt] in _OBJECT_AFTER_VERB


def _verbs(words: tuple[str, ...], names: frozenset[int] = frozenset()) -> frozenset[Verb]:
    """The verbs of a step; ``names`` are the positions of words inside a name of two or
    more words ("wash cloth", "cleaning spray"), which are no verbs."""
    verbs: set[Verb] = {Verb.PUT} if _puts_first(words) else set()
    for i, word in enumerate(words):
        if i in names:
            continue
        if word in _WET_WORDS and _wets(words, i):
            verbs.add(Verb.CLEAN)  # "wet the sponge", "get the soap wet": rinsing it
            continue
        if word == "return" and i + 1 < len(words) and words[i + 1] in ("to", "back"):
            verbs.add(Verb.GOTO)  # "return to the stove" is a walk, not a put
            continue
        if word == "take" and any(w in ("step", "steps") for w in words[i + 1 : i + 4]):
            verbs.add(Verb.GOTO)  # "take two steps forward" is a walk
            continue
        if _walks_by_phrase(words, i):
            verbs.add(Verb.GOTO)  # "take a left", "when you get to the sink": walks
            continue
        if word in _VERB_WORDS[Verb.PUT] and _after_you(words, i):
            continue  # "walk back to where you put the first watch": a place, not a put
        for verb, vocab in _VERB_WORDS.items():
            if word in vocab:
                verbs.add(verb)
        if word == "microwave" and _microwave_as_verb(words, i):
            verbs.add(Verb.HEAT)  # "microwave the egg": the noun used as a verb
        verb_position = i == 0 or words[i - 1] not in _SLICE_NOUN_BEFORE
        not_noun = i + 1 >= len(words) or words[i + 1] != "of"
        if word in ("slice", "slices") and verb_position and not_noun:
            verbs.add(Verb.SLICE)
    # "turn on the lamp", "switch the light on", "turn the lamp off".
    # The particle must follow the switch word in the same clause: "turn around and walk to
    # the lamp on the desk" is not a switch.
    for i, word in enumerate(words):
        if word in _SWITCH_WORDS:
            if word == "turn" and words[i + 1 : i + 2] != () and words[i + 1] in _TURNED_TO:
                continue  # "turn left towards the lamp on the desk": a walk, no switch
            after = []
            for w in words[i + 1 : i + 8]:
                if w in ("and", "then") or w in _VERB_WORDS[Verb.GOTO]:
                    break  # "turn left and walk on": another clause
                after.append(w)
            if "on" in after:
                verbs.add(Verb.TOGGLE_ON)
            if "off" in after:
                verbs.add(Verb.TOGGLE_OFF)
    # "turn" alone is a walk ("turn left"); "turn on" is not.
    walk_words = (_VERB_WORDS[Verb.GOTO] - {"turn"}) | {"left", "right", "around"}
    if verbs & {Verb.TOGGLE_ON, Verb.TOGGLE_OFF} and not walk_words & set(words):
        verbs.discard(Verb.GOTO)
    return frozenset(verbs)


def put_word_at(step: ParsedStep) -> int | None:
    """Where the step's (first) put verb stands ("open the cabinet and put the spoon on
    the plate in it": 5), or ``None``; a put told of as done ("where you put it") is none."""
    if _puts_first(step.words):
        return 0
    for i, word in enumerate(step.words):
        if word in _VERB_WORDS[Verb.PUT] and not _after_you(step.words, i):
            if word == "return" and step.words[i + 1 : i + 2] in (("to",), ("back",)):
                continue  # "return to the stove": a walk
            return i
    return None


_PULL_WORDS: Final = frozenset(["pull", "pulls", "pulling"])


def _pulls(words: tuple[str, ...], mentions: tuple[Mention, ...]) -> frozenset[Verb]:
    """ "Pull out the bar of soap" takes it; "pull out the drawer" opens no take. A pull is
    a take when the first thing named after it can be carried. ALFRED train, steps that
    say "pull" and no take verb: with a movable thing next 60 of 62 take it, with a fixed
    one 3 of 32."""
    at = next((i for i, w in enumerate(words) if w in _PULL_WORDS), None)
    if at is None:
        return frozenset()
    nxt = next((m for m in mentions if m.start > at), None)
    if nxt is None or not has(nxt.candidates[0], Cap.PICKUP):
        return frozenset()
    return frozenset({Verb.PICKUP})


@lru_cache(maxsize=4096)
def parse_step(text: str) -> ParsedStep:
    """Parses one human step; cached because an episode asks about the same steps often."""
    words = words_of(text)
    slice_noun = any(w in ("slice", "slices", "sliced", "piece", "pieces") for w in words) and not (
        len(words) > 0 and words[0] in ("slice", "cut")
    )
    mentions = find_mentions(words)
    names = frozenset(
        i
        for m in mentions
        if len(m.phrase.split()) > 1
        for i in range(m.end - len(m.phrase.split()), m.end)
    )
    return ParsedStep(
        text=text,
        words=words,
        mentions=mentions,
        verbs=_verbs(words, names) | _pulls(words, mentions),
        mentions_slice=slice_noun,
    )
