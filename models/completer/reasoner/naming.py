"""What the words of a step name here: each mention fitted to the observed objects.

A phrase has candidate classes, preferred first ("knife": Knife, ButterKnife); which one a
step means depends on what is observed, where the agent stands and what the task sentence
says. Every choice that is not the obvious one is written into the thought chain.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import (
    DESCRIBED_AS,
    FIRM_NAMES,
    LAST_RESORT,
    LOOK_ALIKES,
    Cap,
    has,
)
from thinkbot.models.completer.parser import Mention, ParsedStep, Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.seen import SeenObjects

_APPLIANCE_CAPS: Final = (Cap.HEATER, Cap.COOLER, Cap.WASHER)

SHELF: Final = ObjectClass.Shelf
"""ALFRED's class for a free-standing shelf, and also what people call the shelves inside a
fridge or cabinet ("put the apple on the top shelf" standing at the fridge)."""


def mentions_with(
    draft: PlanDraft, step: ParsedStep, cap: Cap
) -> list[tuple[Mention, ObjectClass]]:
    """Mentions with a candidate that has ``cap``, each resolved against the scene."""
    out = []
    for m in step.mentions:
        usable = tuple(c for c in m.candidates if has(c, cap))
        if usable:
            out.append((m, draft.seen.resolve(usable)))
    return out


def explain_name(draft: PlanDraft, mention: Mention, cls: ObjectClass) -> None:
    """Writes down which class a phrase stands for, when the phrase is not its name."""
    said = mention.phrase.replace(" ", "")
    if cls.value.lower() in (said, said.rstrip("s")):
        return
    why = " (the one observed)" if draft.seen.seen(cls) and len(mention.candidates) > 1 else ""
    draft.think(f'"{mention.phrase}" means the {cls.value}{why}.')


def object_acted_on(
    draft: PlanDraft, step: ParsedStep, progress: Progress, *, slicing: bool = False
) -> ObjectClass | None:
    """The object a pickup or slice step is about (the task sentence's, when the step
    names none)."""
    slices = slicing or Verb.SLICE in step.verbs
    mention = _object_mention(draft, step, slices)
    if slices and (mention is None or not any(has(c, Cap.SLICEABLE) for c in mention.candidates)):
        food = _food_stood_at(draft, progress)
        if food is not None:
            return food
    if mention is None:
        return _the_one_sliced(draft, progress) or _second_of_two(draft, progress)
    return _class_meant(draft, step, mention, progress)


def _food_stood_at(draft: PlanDraft, progress: Progress) -> ObjectClass | None:
    """The food I walked to, when a slice names none I know ("cut the round fruit in the
    sink with the knife" at the potato): ALFRED's walk before a slice goes to the food
    itself. Bench: ALFRED train 49 steps fixed and none broken, valid_seen 1 and 0."""
    at = progress.at
    if at is None or not has(at, Cap.SLICEABLE) or at in progress.sliced:
        return None
    draft.think(f"The step names no food I know; I stand at the {at.value}: I slice it.")
    return at


def _the_one_sliced(draft: PlanDraft, progress: Progress) -> ObjectClass | None:
    """The food sliced before, when it is the only one and the step names nothing I know to
    take ("pick up a slice of the pear", "take a piece of the fruit"): its piece is taken.
    Bench: ALFRED train 26 steps fixed and 1 broken (a walk), valid_seen none either way."""
    if len(progress.sliced) != 1 or progress.holding is not None:
        return None
    food = next(iter(progress.sliced))
    draft.think(f"The step names nothing I know; the {food.value} is what I sliced.")
    return food


def _second_of_two(draft: PlanDraft, progress: Progress) -> ObjectClass | None:
    """The class of the first of two, when a task that moves two things takes again and
    neither the step nor the task sentence names anything to take: "put two items on a
    desk", "pick up the yellow object" after the first was put there (the same instance
    kind to the end). Bench: ALFRED train 10 steps fixed and 1 broken (a walk the take
    after it now sends to the object), valid_seen 3 and 0."""
    if draft.goal.count != 2 or progress.holding is not None or not progress.put_in:
        return None
    first = progress.put_in[0][0]
    draft.think(
        f"The step names nothing I know, and the task moves two: I take the second "
        f"{first.value}, as the first one I put."
    )
    return first


def _object_mention(draft: PlanDraft, step: ParsedStep, slicing: bool) -> Mention | None:
    """The mention of something to take: a food when slicing, else the first that is
    not a landmark ("the apple next to the bowl")."""
    found = [m for m in step.mentions if any(has(c, Cap.PICKUP) for c in m.candidates)]
    if not found:
        found = [
            m for m in draft.goal.parsed.mentions if any(has(c, Cap.PICKUP) for c in m.candidates)
        ]
    if not found:
        return None
    if slicing:
        food = [m for m in found if any(has(c, Cap.SLICEABLE) for c in m.candidates)]
        return (food or found)[0]
    return sorted(found, key=lambda m: m.landmark)[0]


def _class_meant(
    draft: PlanDraft, step: ParsedStep, mention: Mention, progress: Progress
) -> ObjectClass:
    """Which of the mention's movable candidates it means here."""
    seen = draft.seen
    at = progress.at
    usable = tuple(c for c in mention.candidates if has(c, Cap.PICKUP))
    sliced = [c for c in usable if c in progress.sliced]
    by_goal = _narrower_goal_name(draft, mention, usable)
    handled = [c for c in usable if c in progress.handled]
    if sliced:
        cls = sliced[0]
    elif len(usable) > 1 and len(handled) == 1:
        # The same instance to the end: of a name's classes, the one the task already
        # handled (put the apple into, took before) is the one meant again.
        draft.think(
            f'"{mention.phrase}" could name {" or ".join(c.value for c in usable)}; the '
            f"{handled[0].value} is the one handled before."
        )
        return handled[0]
    elif by_goal is not None:
        draft.think(
            f'"{mention.phrase}" could name {" or ".join(c.value for c in usable)}; '
            f"the task sentence names the {by_goal.value}."
        )
        return by_goal
    elif (described := _described(draft, step, mention, usable)) is not None:
        return described
    elif (
        len(usable) > 1
        and mention.phrase in FIRM_NAMES
        and not seen.searched_in_vain(usable[0])
        and (seen.seen(usable[0]) or any(seen.seen(c) for c in usable[1:]))
    ):
        # "The coffee mug" with a cup in sight, nearer than the mug or alone: the mug.
        other = seen.resolve(usable[1:], at)
        draft.think(
            f'"{mention.phrase}" names a {usable[0].value}, not the {other.value} in sight'
            + ("." if seen.seen(usable[0]) else "; none is observed yet, so I look for one.")
        )
        return usable[0]
    elif (alike := _look_alike(draft, mention, usable)) is not None:
        return alike
    elif at is not None and progress.is_closed(at) and not any(seen.near(c, at) for c in usable):
        cls = usable[0]  # it is inside the closed container: the usual name wins
    else:
        near_at = [c for c in usable if at is not None and seen.near(c, at)]
        cls = near_at[0] if near_at else seen.resolve(usable, at)
    explain_name(draft, mention, cls)
    return cls


def _described(
    draft: PlanDraft, step: ParsedStep, mention: Mention, usable: tuple[ObjectClass, ...]
) -> ObjectClass | None:
    """The one observed candidate the words around the mention describe (``DESCRIBED_AS``),
    when two or more of the name's classes are observed: "the knife with the yellow handle"
    with a knife and a butter knife in sight is the Knife. Only the mention's own words
    count, up to the next thing named: in "the cup next to the coffee maker" the coffee
    maker is a landmark, no word about the cup (ALFRED train, counting the whole step:
    164 steps fixed and 13 broken, 7 of them by a landmark's words)."""
    seen_here = [c for c in usable if draft.seen.seen(c)]
    if len(seen_here) < 2 or mention not in step.mentions:
        return None
    words = _own_words(step, mention)
    fits = [c for c in seen_here if any(w.startswith(DESCRIBED_AS.get(c, ())) for w in words)]
    if len(fits) != 1:
        return None
    said = next(w for w in words if w.startswith(DESCRIBED_AS[fits[0]]))
    draft.think(
        f'"{said}" describes the {fits[0].value} of the '
        f"{' and '.join(c.value for c in seen_here)} in sight."
    )
    return fits[0]


def _own_words(step: ParsedStep, mention: Mention) -> tuple[str, ...]:
    """The mention's words and those before it since the thing named before, the ones
    after it up to the next thing named when they start with "with" ("the knife with the
    yellow handle"), and the name of the place it is taken from ("the cup on the coffee
    maker"). A landmark's words are left out: "the knife next to the silver bowl" says
    nothing of the knife. ALFRED train, the place's name read with the "vase" and yellow
    "bottle" rows: 12 steps fixed, 0 broken (valid_seen 10 and 0)."""
    lo = max((m.end for m in step.mentions if m.end <= mention.start), default=0)
    after = [m for m in step.mentions if m.start >= mention.end]
    nxt = min(after, key=lambda m: m.start, default=None)
    hi = mention.end
    if step.words[hi : hi + 1] == ("with",):
        hi = nxt.start if nxt is not None else len(step.words)
    place = step.words[nxt.start : nxt.end] if nxt is not None and not nxt.landmark else ()
    return step.words[lo:hi] + place


def _look_alike(
    draft: PlanDraft, mention: Mention, usable: tuple[ObjectClass, ...]
) -> ObjectClass | None:
    """An observed look-alike (``LOOK_ALIKES``) of the named class, once every class the
    name can mean was searched for in vain: "the blue bowl" on the TV stand is the vase
    there when the room has no bowl."""
    if not usable or not all(draft.seen.searched_in_vain(c) for c in usable):
        return None
    for c in usable:
        alike = searched_stand_in(draft, c, LOOK_ALIKES, f'"{mention.phrase}"')
        if alike is not None:
            return alike
    return None


def searched_stand_in(
    draft: PlanDraft,
    cls: ObjectClass,
    table: Mapping[ObjectClass, tuple[ObjectClass, ...]],
    called: str,
) -> ObjectClass | None:
    """The first observed class of ``table[cls]`` once ``cls`` was searched for and not
    found (the request's ``not_found``), said in the thought chain; else None.

    The one evidence rule behind every name read as another class (``LOOK_ALIKES`` for
    objects, ``STAND_INS`` for furniture, in takes and puts): a name is its own class
    until a search for it gave up. ``called`` is how the step named it.
    """
    seen = draft.seen
    if not seen.searched_in_vain(cls):
        return None
    other = next((o for o in table.get(cls, ()) if seen.seen(o)), None)
    if other is not None:
        draft.think(
            f"No {cls.value} was found where I searched; the {seen.located(other)} is "
            f"what the step calls {called}."
        )
    return other


def _narrower_goal_name(
    draft: PlanDraft, mention: Mention, usable: tuple[ObjectClass, ...]
) -> ObjectClass | None:
    """The class the task sentence gives a step's vaguer name: "soap" is the SoapBar
    when the task says "two bars of soap", "knife" the ButterKnife of "a butter
    knife", observed or not: a soap bottle in sight is no bar of soap, and the search
    goes on for one (ALFRED valid_seen first 200 episodes: SR 81.5 -> 82.5, 135-136; GridHome
    valid_seen 97.0 -> 98.0, 18 and 160; none lost)."""
    if len(usable) < 2:
        return None
    for named in (draft.goal.obj, draft.goal.vessel):
        if not named or len(named) >= len(mention.candidates):
            continue  # only a narrower name in the task says more than the step
        cls = named[0]
        if cls in usable:
            return cls
    return None


def receptacles_named(
    step: ParsedStep,
    exclude: ObjectClass | None,
    seen: SeenObjects | None,
    anchor: ObjectClass | None = None,
    *,
    walk: bool = False,
    goal_place: tuple[ObjectClass, ...] | None = None,
) -> list[tuple[Mention, ObjectClass]]:
    """Receptacles named in the step, places first and landmarks last (each resolved
    against ``seen`` nearest ``anchor``, or its first candidate without ``seen``).

    ``goal_place`` is the task sentence's destination, given where the step delivers the
    goal object: a vaguer name of the step ("the table") then means the class the task
    names ("the coffee table"), when one is observed (``goal_place_meant``).

    In a ``walk`` the places come last named first: a walk tells the way and ends where
    it ends ("walk to the end of the white table, then turn left and walk to the coffee
    maker"). ALFRED train, walks naming two different places: the expert stood at the
    last one 3,677 times and at the first 1,946."""
    out = []
    mentions = step.mentions[::-1] if walk else step.mentions
    for m in sorted(mentions, key=lambda m: m.landmark):
        if exclude is not None and _names_held(m, exclude, seen):
            continue  # "carry the pan to the table": this mention is the held pan
        usable = tuple(c for c in m.candidates if has(c, Cap.RECEPTACLE))
        if not usable:
            continue
        if seen is None or _unseen_inside(step, m, usable, seen):
            out.append((m, usable[0]))
        elif (by_goal := goal_place_meant(m, usable, seen, goal_place)) is not None:
            out.append((m, by_goal))
        else:
            out.append((m, seen.resolve(usable, anchor)))
    return out


def delivery_place(draft: PlanDraft, held: ObjectClass | None) -> tuple[ObjectClass, ...] | None:
    """The task's destination when ``held`` is what the task delivers (the goal object, or
    the vessel that carries it), else ``None``: a knife set down is no delivery."""
    goal = draft.goal
    if held is None:
        return None
    if goal.is_object(held) or (goal.vessel is not None and held in goal.vessel):
        return goal.destination
    return None


def goal_place_meant(
    mention: Mention,
    usable: tuple[ObjectClass, ...],
    seen: SeenObjects,
    goal_place: tuple[ObjectClass, ...] | None,
) -> ObjectClass | None:
    """The task sentence's destination, when the step names the same place more vaguely:
    "put two boxes on the coffee table", then "put the box on the table" with a dining
    table nearer is the coffee table. Only a narrower name in the task says more than
    the step, and only an observed one (else the step's name is looked for as it is).
    An appliance's name is left alone: "the sink" of a rinse is no tub of the task; so is
    a name's last resort ("table" is the counter only where no table is seen).
    ALFRED train, put steps whose place name has several classes, one of them the task's
    narrower destination (not the counter): the gold receptacle was the task's class 207
    times, another 17."""
    if not goal_place or mention.landmark or len(goal_place) >= len(usable):
        return None
    if any(has(c, cap) for c in usable for cap in _APPLIANCE_CAPS):
        return None
    cls = goal_place[0]
    if cls in LAST_RESORT:
        return None
    return cls if cls in usable and seen.seen(cls) else None


def _unseen_inside(
    step: ParsedStep, mention: Mention, usable: tuple[ObjectClass, ...], seen: SeenObjects
) -> bool:
    """Whether the step puts a movable receptacle inside a container ("the pan in the
    fridge") where none of its candidates is observed: then it is hidden in there, and
    the usual name is meant (the pan), not the other class the name allows that stands in
    sight elsewhere (the pot on the counter). ALFRED valid_seen 175-177
    (Ladle-Pan-SinkBasin-4): the ladle went into the pot on the counter, the pan stayed
    in the fridge. As ``_class_meant`` reads a take at a closed container."""
    if not has(usable[0], Cap.PICKUP) or len(usable) < 2:
        return False
    i = step.mentions.index(mention)
    box = step.mentions[i + 1] if i + 1 < len(step.mentions) else None
    if box is None or not box.inside:
        return False
    holders = [c for c in box.candidates if has(c, Cap.OPENABLE) and not has(c, Cap.PICKUP)]
    return bool(holders) and not any(seen.near(c, h) for c in usable for h in holders)


def _names_held(mention: Mention, held: ObjectClass, seen: SeenObjects | None) -> bool:
    """Whether the mention names the held object: by one of its candidates, or by a class
    searched for in vain that the held one was taken as a look-alike of ("the bowl in
    hand" once the vase was taken for it, ``LOOK_ALIKES``)."""
    if held in mention.candidates:
        return True
    return seen is not None and any(
        held in LOOK_ALIKES.get(c, ()) and seen.searched_in_vain(c) for c in mention.candidates
    )


def fixed_places_named(
    draft: PlanDraft,
    step: ParsedStep,
    exclude: ObjectClass | None,
    anchor: ObjectClass | None = None,
    landmarks: bool = True,
    *,
    walk: bool = False,
) -> list[ObjectClass]:
    """Fixed receptacles (not movable ones) named in the step, places first."""
    return [
        c
        for m, c in receptacles_named(step, exclude, draft.seen, anchor, walk=walk)
        if not has(c, Cap.PICKUP) and (landmarks or not m.landmark)
    ]
