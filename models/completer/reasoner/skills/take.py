"""Take: pick an object up, opening the closed container it must be in first.

Taking from a closed container opens it before and closes it after (ALFRED's expert closes
what it opened); a laptop stands open and is closed before it is carried; a sliced food
is taken as a piece. "Clean the cup and take it back" before the cup is in hand takes it
first and then goes on with the state the step names.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.knowledge_base import (
    BESIDE_COUNTER,
    NOT_WALKED_TO,
    OMITTED_FIXTURES,
    RIMMED,
    SLICED,
    STAND_INS,
    TAKEN_AT,
    Cap,
    has,
)
from thinkbot.models.completer.parser import ParsedStep, Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.hiding import closed_container_holding, likely_container
from thinkbot.models.completer.reasoner.naming import (
    fixed_places_named,
    object_acted_on,
    searched_stand_in,
)
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.skill import Rung, Skill, Turn, Walk
from thinkbot.vocabulary import camel_words

COUNTER: Final = ObjectClass.CounterTop
"""The counter the fixtures of ``BESIDE_COUNTER`` stand in (the sink, the stove)."""


class Take(Skill):
    verb = Verb.PICKUP
    asks = "pick something up"

    def rungs(self) -> tuple[Rung, ...]:
        return (
            Rung(80, "take, with empty hands", lambda f: f.says(Verb.PICKUP) and f.holding is None),
            Rung(110, "take, said with other verbs", lambda f: f.says(Verb.PICKUP)),
        )

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        obj = object_acted_on(draft, turn.step, turn.progress)
        if obj is not None:
            take_object(draft, obj, turn.progress, turn.step, stated=True)
        self._then_its_state(draft, turn)

    @staticmethod
    def _then_its_state(draft: PlanDraft, turn: Turn) -> None:
        """ "Clean the cup and take it back" before the cup is in hand (it was not where
        the last step looked): take it first, then the chain the step names."""
        step, progress = turn.step, turn.progress
        if progress.holding is not None:
            return
        if not any(s.verb in step.verbs for s in draft.skills.transformations):
            return
        taken = [sg.object for sg in draft.subgoals if sg.action is Action.PICKUP]
        if not taken:
            return
        after = replace(progress, holding=taken[-1], at=None, at_cell=None)
        chain = draft.skills.chained(step, after, draft.goal)
        if chain is None:
            return
        draft.think(f"With the {taken[-1].value} in hand, the step goes on: {chain.verb.value}.")
        chain.plan(draft, Turn(step, after, turn.nxt))

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        """Where the object lies (``_lies_at``), or the object itself where that is a
        place ALFRED's expert never walks to (``NOT_WALKED_TO``)."""
        obj = object_acted_on(draft, walk.then, walk.progress)
        place = self._lies_at(draft, walk, obj)
        if obj is not None and place is not None and place in NOT_WALKED_TO:
            draft.think(f"Nobody walks to a {place.value}: I go to the {obj.value} on it.")
            return obj
        return place

    @staticmethod
    def _lies_at(draft: PlanDraft, walk: Walk, obj: ObjectClass | None) -> ObjectClass | None:
        """Where the object lies: the place either step names, what it is seen on, or
        the container it is likely kept in."""
        seen = draft.seen
        named_next = fixed_places_named(draft, walk.then, obj, obj, landmarks=False)
        kept_at = _where_kept(draft, obj, walk, named_next)
        if kept_at is not None:
            return kept_at
        if named_next:
            what = obj.value if obj else "object"
            place = _as_the_walk_says(walk, named_next[0])
            if place is not named_next[0]:
                draft.think(
                    f"The next step's place could be the {named_next[0].value}; this step "
                    f"says the {place.value}."
                )
            draft.think(f"The next step says the {what} is at the {place.value}.")
            place = _where_seen(draft, obj, place)
            if obj is not None and _on_the_rim(walk.then, place):
                draft.think(
                    f"The {obj.value} lies on the rim of the {place.value}, not in it: "
                    f"I go to the {obj.value} itself."
                )
                return obj
            if (instead := _in_sight_instead(draft, walk, obj, place)) is not None:
                return instead
            return _counter_beside(draft, obj, place, walk.then) or place
        here = fixed_places_named(draft, walk.step, obj, obj, walk=True)
        if here:
            place = _where_seen(draft, obj, here[0])
            if (instead := _in_sight_instead(draft, walk, obj, place)) is not None:
                return instead
            # "the sink basin", not "sink"
            said_exactly = camel_words(place.value) in " ".join(walk.step.words)
            if (
                obj is not None
                and place in BESIDE_COUNTER
                and not said_exactly
                and seen.seen(COUNTER)
                and not _on_its_cell(draft, obj, place)
            ):
                # The next step does not say the sink: the sink only names the spot.
                draft.think(
                    f"The {place.value} stands in the counter: the {obj.value} is on the "
                    f"{COUNTER.value} beside it."
                )
                return COUNTER
            return place
        if obj is None:
            return None
        if walk.step.searches and obj not in walk.progress.sliced:
            box = likely_container(draft, obj, walk.step)
            if box is not None:
                draft.think(
                    f"The walk searches for the {obj.value}: not one in sight, so I look "
                    f"in the {box.value}."
                )
                return box
        if seen.seen(obj):
            rec = seen.nearest_receptacle(obj)
            if rec is not None:
                draft.think(f"The {obj.value} is observed beside the {seen.located(rec)}.")
                return rec
            return obj
        box = likely_container(draft, obj, walk.step)
        return box if box is not None else obj


def _where_kept(
    draft: PlanDraft, obj: ObjectClass | None, walk: Walk, named_next: list[ObjectClass]
) -> ObjectClass | None:
    """Where ``TAKEN_AT`` says ``obj`` is taken (a plunger on the floor, a hand towel on
    its holder), unless the object is seen on the very cell of a place the walk or the
    take names, or beside a place the take says it lies on: then it lies there ("take the
    basket ball off the dresser"; "the plunger next to the toilet" is no such place)."""
    seen = draft.seen
    at = TAKEN_AT.get(obj) if obj is not None else None
    if obj is None or at is None or not seen.seen(obj):
        return None
    walked_to = fixed_places_named(draft, walk.step, obj, obj, walk=True)
    lies_on = next((c for c in [*named_next, *walked_to] if seen.near(obj, c)), None)
    if lies_on is not None:
        draft.think(f"The {obj.value} is observed on the {lies_on.value} the steps name.")
        return None
    draft.think(
        f"The {obj.value} stands on the floor: I go to the {obj.value} itself."
        if at is obj
        else f"A {obj.value} hangs on its {at.value}: I go there."
    )
    return at


def _on_the_rim(step: ParsedStep, basin: ObjectClass) -> bool:
    """Whether a take says its object lies on the rim of a ``RIMMED`` basin ("the soap on
    the edge of the tub", "the candle on the tub"), not in it ("from the tub")."""
    if basin not in RIMMED:
        return False
    for m in step.mentions:
        if basin in m.candidates and not m.landmark:
            edge = bool(_RIM_WORDS & set(step.words[max(0, m.start - 4) : m.start]))
            return edge or not m.inside
    return False


_RIM_WORDS: Final = frozenset({"edge", "ledge", "rim", "corner", "side"})


def _as_the_walk_says(walk: Walk, place: ObjectClass) -> ObjectClass:
    """ "Go to the coffee table", then "take the keys off the low table": a name the walk
    gives for one class settles which of the next step's candidates its words meant."""
    for m in walk.then.mentions:
        if place not in m.candidates or len(m.candidates) < 2:
            continue
        # The walk ends at the last place it names ("turn left at the counter ... to face
        # the white table"): only that one says which table; one passed on the way does not.
        for said in reversed(walk.step.mentions):
            if said.landmark or not set(said.candidates) & set(m.candidates):
                continue  # "past the counter"
            return said.candidates[0] if len(said.candidates) == 1 else place
    return place


def _where_seen(draft: PlanDraft, obj: ObjectClass | None, place: ObjectClass) -> ObjectClass:
    """The place a step names, unless no such place is observed and the object is, on a
    piece of furniture people call by that name (``STAND_INS``): then that is the place the
    words meant ("the desk" for the table the mug stands on, "the cabinet" for a shelf)."""
    seen = draft.seen
    # Searched for and not found: an observed stand-in is what the words meant, as for a put.
    other = searched_stand_in(draft, place, STAND_INS, f"the {place.value}")
    if other is not None:
        return other
    if obj is None or seen.seen(place) or not seen.seen(obj):
        return place
    rec = seen.nearest_receptacle(obj)
    if rec is None or rec not in STAND_INS.get(place, ()):
        return place
    draft.think(
        f"No {place.value} is observed, and the {obj.value} is observed on the "
        f"{seen.located(rec)}: that is the place the step means."
    )
    return rec


def _in_sight_instead(
    draft: PlanDraft, walk: Walk, obj: ObjectClass | None, place: ObjectClass
) -> ObjectClass | None:
    """Where the object in sight lies, when the place the steps name is not observed and
    a class its name may mean was searched for in vain: the annotator's table or lamp may
    not be in the room at all, while the thing to take is seen elsewhere (ALFRED
    valid_seen 559: "walk to face small table", "pick up ladle from table"; the dining,
    side and coffee tables searched for in turn, 298 steps, with the ladle in sight on the
    counter from the first). Its receptacle, an open surface before a drawer or cabinet
    that maps nearer, as a take that names no place is walked to; the object itself when
    it lies on none. Not a place a layout omits (``OMITTED_FIXTURES``), nor an object
    ``TAKEN_AT`` its own place. ALFRED train bench: 117 steps fixed, none broken
    (valid_seen none either way). Only after a search gave up, as every name read as
    another class: fired while the place was merely not seen yet, ALFRED valid_seen
    ``full`` lost 4 of 820 episodes (a watch in sight on a shelf taken, the bowl of the
    next steps on the desk not yet seen) for PLWSR 58.63 -> 59.07; after a search, SR
    84.02 kept and PLWSR 58.80."""
    seen = draft.seen
    if obj is None or seen.seen(place) or not seen.seen(obj) or obj in TAKEN_AT:
        return None
    if place in OMITTED_FIXTURES or place in BESIDE_COUNTER:
        return None
    if not _name_searched_in_vain(draft, walk, place):
        return None
    rec = seen.nearest_receptacle(obj, surface=True) or seen.nearest_receptacle(obj)
    draft.think(
        f"No {place.value} is observed, and the {obj.value} is: I go to where it lies, "
        f"the {seen.located(rec or obj)}."
    )
    return rec or obj


def _name_searched_in_vain(draft: PlanDraft, walk: Walk, place: ObjectClass) -> bool:
    """Whether a class the steps' name for ``place`` may mean was searched for and not
    found ("the table": the dining table searched in vain, now the side table)."""
    seen = draft.seen
    return any(
        place in m.candidates and any(seen.searched_in_vain(c) for c in m.candidates)
        for m in (*walk.step.mentions, *walk.then.mentions)
    )


def _counter_beside(
    draft: PlanDraft, obj: ObjectClass | None, place: ObjectClass, step: ParsedStep
) -> ObjectClass | None:
    """The counter, when a take names the basin built into it ("the knife on the sink")
    but the object is observed away from the basin: people name the sink for the counter
    around it. Not when the step says the object is inside ("from the sink", "in the
    sink"): then it is in the basin. Only a basin: what stands in it maps onto its cell,
    while a pan on the stove maps cells away from the burner it stands on (valid_seen: 15
    stove walks broke when burners were read this way too). ALFRED train, walks before a
    take that names the sink with "on": the expert went to the counter 148 times and the
    basin 93; with the object more than a cell from the basin, 126 and 12."""
    seen = draft.seen
    if (
        obj is None
        or place not in BESIDE_COUNTER
        or not has(place, Cap.WASHER)
        or not seen.seen(obj)
        or not seen.seen(COUNTER)
        or _said_in(step, place)
        or seen.near(obj, place)
    ):
        return None
    draft.think(
        f"The {obj.value} is observed away from the {place.value}: it is on the "
        f"{COUNTER.value} around it."
    )
    return COUNTER


def _on_its_cell(draft: PlanDraft, obj: ObjectClass, place: ObjectClass) -> bool:
    """Whether ``obj`` is observed on the very cell of ``place`` (a basin's contents map
    onto it): then "walk to the sink" is to the basin, not to the counter beside it.
    ALFRED train, walks that name the sink where the next step does not: with the object
    on the basin's cell the expert went to the basin 18 times and to the counter 4."""
    cells = draft.seen.cells
    if place in _BURNERS:
        # A pot or pan on a burner maps up to a cell away from it (ALFRED train, walks
        # naming the stove before a take that names no place: with the object within a
        # cell of a burner the expert went to the burner 11 times and the counter never).
        return draft.seen.near(obj, place, within=1.0)
    return bool(set(cells.get(obj, ())) & set(cells.get(place, ())))


_BURNERS: Final = frozenset({ObjectClass.StoveBurner})


def _said_in(step: ParsedStep, container: ObjectClass) -> bool:
    """Whether the step says the object is in ``container`` ("the pot in the fridge"):
    then it is taken out of it, however near the fridge's outside it was seen."""
    return any(m.inside and container in m.candidates for m in step.mentions)


def _open_around(step: ParsedStep, progress: Progress) -> ObjectClass | None:
    """The container still open that the object is in: the one the step names ("the pot
    in the fridge"), or the only one open when I stand at a movable receptacle (the pot
    I just put the sponge in, inside the fridge). ``is_open`` reads the instance I stand
    at when cells are reported: another cabinet left open does not open this one."""
    named = [c for c in progress.open_now if progress.is_open(c) and _said_in(step, c)]
    if named:
        return named[0]
    at = progress.at
    if at is not None and has(at, Cap.PICKUP) and len(progress.open_now) == 1:
        return next(iter(progress.open_now))
    return None


def take_object(
    draft: PlanDraft,
    obj: ObjectClass,
    progress: Progress,
    step: ParsedStep,
    *,
    stated: bool,
) -> None:
    """Plans picking ``obj`` up: a piece when it was sliced, closing what stands open,
    opening (and closing after) the container it is in."""
    seen = draft.seen
    at = progress.at
    if obj in progress.sliced and obj in SLICED:
        draft.think(f"The {obj.value} was sliced, so I take a piece: {SLICED[obj].value}.")
        obj = SLICED[obj]
    box: ObjectClass | None = None
    close_after: ObjectClass | None = None
    if has(obj, Cap.STARTS_OPEN) and obj not in progress.closed_once:
        draft.think(f"A {obj.value} stands open; it must be closed before it is carried.")
        draft.add(Action.CLOSE, obj, stated=Verb.CLOSE in step.verbs)
    elif at is not None and progress.is_open(at) and (not seen.near(obj, at) or _said_in(step, at)):
        draft.think(f"The {at.value} is still open: I take the {obj.value} and close it.")
        close_after = at
    elif (around := _open_around(step, progress)) is not None:
        draft.think(
            f"The {around.value} is still open and the {obj.value} is in it: I take it and "
            f"close the {around.value}."
        )
        close_after = around
    else:
        box = close_after = closed_container_holding(draft, obj, progress, step)
        if box is not None and (box is not at or draft.container_cell) and at is not obj:
            draft.add(Action.GOTO, box, stated=False, cell=draft.container_cell)
    if box is not None:
        draft.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs, cell=draft.container_cell)
    draft.add(Action.PICKUP, obj, stated=stated, near=box or at)
    if close_after is not None:
        draft.think(f"ALFRED's expert closes what it opened: close the {close_after.value}.")
        draft.add(Action.CLOSE, close_after, stated=Verb.CLOSE in step.verbs)
