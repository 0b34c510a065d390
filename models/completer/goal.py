"""The task sentence read once as the goal every step is read against.

"Put a chilled mug on the dining table." says what is moved (a mug), the state it must
reach first (cold), where it goes (the dining table), what carries it (nothing here; "a
pan with a spoon in it" carries the spoon in a pan) and how many (one). A step that only
says "put it on the dining table" is then read as the last part of that goal, and the
cooling nobody stated is recovered before the put.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import SLICED, Cap, has
from thinkbot.models.completer.parser import Mention, ParsedStep, Verb, parse_step


class GoalState(StrEnum):
    """A state the goal object must be in (ALFRED's goal conditions other than placement)."""

    HEATED = "heated"
    COOLED = "cooled"
    CLEANED = "cleaned"
    SLICED = "sliced"
    LIT = "looked at in the light"


# Words that put a state in the goal, verbs and adjectives alike ("chill a mug", "a chilled
# mug", "a cold mug"). Whole words, and never inside an object's name: "the microwave oven
# table" is a place, "cleaning spray" a bottle, "the water tank" a toilet.
_STATE_WORDS: Final[dict[GoalState, re.Pattern[str]]] = {
    GoalState.HEATED: re.compile(
        r"(heat|heated|heating|warm|warmed|warming|hot|cook|cooked|microwaved|microwaving|"
        r"bake|baked|toasted|nuke|nuked)"
    ),
    GoalState.COOLED: re.compile(
        r"(cool|cooled|cooling|chill|chilled|chilling|cold|refrigerate|refrigerated|"
        r"frozen|freeze|froze|iced)"
    ),
    GoalState.CLEANED: re.compile(
        r"(clean|cleaned|wash|washed|rinse|rinsed|scrub|scrubbed|wet|damp|soaked|fill|filled)"
    ),
    GoalState.SLICED: re.compile(r"(slice|sliced|slices|cut|chopped|piece|pieces)"),
    GoalState.LIT: re.compile(
        r"(examine|examining|inspect|look|looking|view|read|check|observe|study|see)"
    ),
}
_HOLD_WORDS: Final = frozenset({"hold", "holding", "holds"})
_TWO_WORDS: Final = frozenset({"two", "both", "pair", "couple"})
_CHANGES: Final = frozenset({GoalState.HEATED, GoalState.COOLED, GoalState.CLEANED})

APPLIANCE_FOR: Final[dict[GoalState, Cap]] = {
    GoalState.HEATED: Cap.HEATER,
    GoalState.COOLED: Cap.COOLER,
    GoalState.CLEANED: Cap.WASHER,
}
"""The capability a state's appliance has: the reasoner asks the scene for one."""


@dataclass(frozen=True, slots=True)
class Goal:
    """What the task sentence asks for; ``None`` where it does not say."""

    text: str
    parsed: ParsedStep
    obj: tuple[ObjectClass, ...] | None  # candidates of the object acted on
    states: frozenset[GoalState]
    destination: tuple[ObjectClass, ...] | None  # candidates of the fixed receptacle
    vessel: tuple[ObjectClass, ...] | None  # a movable receptacle that carries the object
    count: int

    @classmethod
    def of(cls, task: str) -> Goal:
        parsed = parse_step(task)
        words = parsed.words
        named = {i for m in parsed.mentions for i in range(m.start, m.end)}
        said: dict[GoalState, int] = {}  # each state and the first word that says it
        for i, w in enumerate(words):
            verb_microwave = w == "microwave" and (i == 0 or words[i - 1] in ("and", "then"))
            if i in named and not verb_microwave:
                continue
            for state, pattern in _STATE_WORDS.items():
                if state not in said and (
                    pattern.fullmatch(w) or (verb_microwave and state is GoalState.HEATED)
                ):
                    said[state] = i
        lamp = any(has(c, Cap.LIGHT) for m in parsed.mentions for c in m.candidates)
        if not lamp and not {"light", "lamp"} & set(words):
            said.pop(GoalState.LIT, None)
        elif lamp and Verb.TOGGLE_ON in parsed.verbs:
            said.setdefault(GoalState.LIT, len(words))  # "take the pen and turn on the lamp"
        elif lamp and _HOLD_WORDS & set(words):
            said.setdefault(GoalState.LIT, len(words))  # "hold the disc under the lamp"
        movable = [m for m in parsed.mentions if any(has(c, Cap.PICKUP) for c in m.candidates)]
        vessel: Mention | None = None
        if len(movable) >= 2:
            holders = [m for m in movable if _holds(m)]
            vessel = holders[0] if holders else None
        things = [m for m in movable if m is not vessel] or movable
        # The object a state word is about comes after it ("a knife and a microwaved apple
        # slice": the apple is heated, the knife is not).
        changed = [i for s, i in said.items() if s in _CHANGES]
        after = [m for m in things if changed and m.start > min(changed)]
        chosen = after or things
        obj = chosen[0] if chosen else None
        fixed = [
            m
            for m in parsed.mentions
            if m is not obj
            and m is not vessel
            and not m.landmark
            and any(has(c, Cap.RECEPTACLE) and not has(c, Cap.PICKUP) for c in m.candidates)
        ]
        dest = fixed[-1] if fixed else None
        count = 2 if _TWO_WORDS & set(words) or "2" in task.split() else 1
        return cls(
            text=task,
            parsed=parsed,
            obj=obj.candidates if obj is not None else None,
            states=frozenset(said),
            destination=_fixed(dest.candidates) if dest is not None else None,
            vessel=vessel.candidates if vessel is not None else None,
            count=count,
        )

    def is_object(self, cls: ObjectClass) -> bool:
        """Whether ``cls`` (or its pieces) is what the goal acts on."""
        if self.obj is None:
            return False
        return any(cls is c or cls is SLICED.get(c) for c in self.obj)

    def describe(self) -> str:
        """The goal in the words of the thought chain."""
        what = self.obj[0].value if self.obj else "something"
        parts = [f"The task's goal: {'two ' if self.count == 2 else ''}{what}"]
        if self.states:
            parts.append(" " + " and ".join(s.value for s in sorted(self.states)))
        if self.vessel:
            parts.append(f" in a {self.vessel[0].value}")
        if self.destination:
            parts.append(f", in/on the {self.destination[0].value}")
        return "".join(parts) + "."


def _holds(m: Mention) -> bool:
    return any(has(c, Cap.PICKUP) and has(c, Cap.RECEPTACLE) for c in m.candidates)


def _fixed(candidates: tuple[ObjectClass, ...]) -> tuple[ObjectClass, ...]:
    return tuple(c for c in candidates if not has(c, Cap.PICKUP)) or candidates
