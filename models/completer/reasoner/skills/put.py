"""Put: set what I hold in or on a receptacle, opening it first when it is closed.

When the task wants the object in a state no step brought it to ("put a chilled mug on
the table" with the mug never in the fridge), the put first goes through the appliance
of every such state: each appliance skill of the table plans its own round trip.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.goal import GoalState
from thinkbot.models.completer.knowledge_base import (
    FILLED_IN_VESSEL_TASKS,
    NAMES_FOR_PUT_PLACES,
    PUT_BESIDE,
    SLICED,
    STAND_INS,
    Cap,
    has,
)
from thinkbot.models.completer.parser import (
    DESCRIPTIVE,
    Mention,
    ParsedStep,
    Verb,
    is_beside,
    put_word_at,
)
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.hiding import closed_container_holding, likely_container
from thinkbot.models.completer.reasoner.naming import (
    SHELF,
    delivery_place,
    object_acted_on,
    receptacles_named,
    searched_stand_in,
)
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.skill import Rung, Skill, Turn, Walk
from thinkbot.models.completer.reasoner.skills.take import take_object


def _stand_in(draft: PlanDraft, place: ObjectClass) -> ObjectClass:
    """The furniture a put step's ``place`` names when no ``place`` is observed.

    People call furniture by each other's names (a dresser "the side table", a shelf "the
    cabinet"), but a name is first read as its own class: an unobserved side table is
    more often a side table not seen yet than a dresser in sight. GridHome valid_seen
    shows it: taken on the name alone (d9251d8), "the night stand" led to the dresser in
    view before the agent had looked for the side table (episode 98; full SR 96.0 -> 91.0).
    So the stand-in is a fallback, taken on evidence only:

    - the agent searched for ``place`` and found none (the request's ``not_found``, which
      the executor fills when a search gives up): then an observed stand-in is what the
      step meant. The executor asks again after such a search, so the stand-in costs one
      search where the named class really is absent; ALFRED's annotations that call a
      dresser "the side table" still end at the dresser.
    - the name is no put place in the task sets at all but names another class there
      (``NAMES_FOR_PUT_PLACES``: "the TV stand" is the dresser the TV stands on): no
      search is owed for a class nothing is put on.

    The evidence lives in the request (the service keeps no memory between requests).
    """
    seen = draft.seen
    if seen.seen(place):
        return place
    named = NAMES_FOR_PUT_PLACES.get(place)
    if named is not None and seen.seen(named):
        draft.think(
            f"No {place.value} is observed, and nothing is put on one: the "
            f"{seen.located(named)} is what the step calls the {place.value}."
        )
        return named
    # Not searched for yet: look for it before reading the name as another.
    other = searched_stand_in(draft, place, STAND_INS, f"the {place.value}")
    return place if other is None else other


def _set_down(progress: Progress, cls: ObjectClass) -> bool:
    """Whether a done put set a ``cls`` down (and it was not taken again).

    The observed list leaves delivered objects out (they are not the ones to fetch), but a
    movable receptacle set down is the one the next put fills: "put the bowl on the
    shelf", "pick up the watch", "put the watch in the bowl". Without this the bowl read
    as unseen and the watch went on the shelf (ALFRED valid_seen 629, 669-671, 805-807)."""
    return any(k is cls for k, _ in progress.delivered)


def _where_the_other_went(draft: PlanDraft, progress: Progress) -> ObjectClass | None:
    """Where an instance of the held class was put and still lies, when a walk and the put
    after it name no place: "walk back to where you put the first watch", "put the watch
    to the left of the first one". The walk goes to that very receptacle (its cell)."""
    held = progress.holding
    for obj, receptacle, cell in progress.put_in:
        if obj is held:
            where = f" at {cell}" if cell is not None else ""
            draft.think(
                f"No place is named: the other {obj.value} went in/on the {receptacle.value}"
                f"{where}, so this one goes there too."
            )
            draft.place_cell = cell
            return receptacle
    return None


def _next_takes_from(nxt: ParsedStep | None, container: ObjectClass) -> bool:
    """Whether the next step takes something out of ``container`` ("put the lettuce in
    the fridge", then "grab the knife from the fridge"): it stays open for that."""
    if nxt is None or Verb.PICKUP not in nxt.verbs or Verb.PUT in nxt.verbs:
        return False
    return any(m.inside and container in m.candidates for m in nxt.mentions)


def _put_clause(
    draft: PlanDraft, step: ParsedStep, named: list[tuple[Mention, ObjectClass]]
) -> list[tuple[Mention, ObjectClass]]:
    """The receptacles of the put's own clause, when it puts into the task's vessel there.

    "Open the cabinet under the sink and put the spoon on the plate inside the cabinet",
    for "a plate with a spoon on a counter": the put's clause names the vessel and what is
    around it, and the vessel is where it goes (head noun first); the cabinet named before
    the put verb is where the agent stands. Without a vessel in the task the container is
    meant: ALFRED's expert puts "the knife on the plate in the microwave" into the
    microwave. ALFRED train, put clauses whose first place is a movable receptacle with
    another place after it: in tasks with a vessel the gold receptacle was the movable one
    2,038 times and another 152; in the other tasks never the movable one (364 times).
    The first thing the clause names is what is put ("place the bowl in the cabinet" for a
    cup called a bowl), never a place.
    """
    vessel = draft.goal.vessel
    said_at = put_word_at(step)
    if vessel is None or said_at is None:
        return named
    after = [m for m in step.mentions if m.start > said_at]
    put_object = after[0] if after else None  # "place the bowl in ...": what is put
    in_put = [(m, c) for m, c in named if m.start > said_at and m is not put_object]
    if 2 <= len(in_put) < len(named) and in_put[0][1] in vessel:
        draft.think(
            f"The put names the {in_put[0][1].value} of the task and what is around it: "
            f"it goes in/on the {in_put[0][1].value}."
        )
        return in_put
    return named


def _surface_beside(
    draft: PlanDraft, step: ParsedStep, there: list[tuple[Mention, ObjectClass]]
) -> ObjectClass | None:
    """The surface a put goes on when it names only landmarks, the first a fixture it is
    set beside ("put the candle to the left of the sink"): of ``PUT_BESIDE``'s surfaces
    for that fixture, the one observed nearest it."""
    if not there or not all(m.landmark for m, _ in there):
        return None
    mention, fixture = there[0]
    surfaces = PUT_BESIDE.get(fixture, ())
    seen = draft.seen
    if not is_beside(step, mention) or not any(seen.seen(s) for s in surfaces):
        return None
    surface = min(
        (s for s in surfaces if seen.seen(s)),
        key=lambda s: (not seen.near(fixture, s), surfaces.index(s)),
    )
    draft.think(
        f"The put names the {fixture.value} only as what it goes beside: it goes on the "
        f"{seen.located(surface)} the {fixture.value} stands on."
    )
    return surface


_BEFORE_OBJECT: Final = frozenset({"the", "a", "an", "this", "that", "your", "my"})


def _not_what_is_put(
    draft: PlanDraft,
    step: ParsedStep,
    named: list[tuple[Mention, ObjectClass]],
    held: ObjectClass,
) -> list[tuple[Mention, ObjectClass]]:
    """The places a put names, without the thing it puts: the put verb's object ("put the
    bowl in the sink" holding the cup called a bowl) is what I hold, by another name, not
    where it goes, when a place follows it. Bench: ALFRED train 108 steps fixed and 2
    broken, valid_seen 5 and 0."""
    at = put_word_at(step)
    if at is None or len(named) < 2:
        return named
    j = at + 1
    while j < len(step.words) and (step.words[j] in _BEFORE_OBJECT or step.words[j] in DESCRIPTIVE):
        j += 1
    first = named[0][0]
    if first.start != j or not any(m.start > first.start for m, _ in named[1:]):
        return named
    draft.think(
        f'"{first.phrase}" is what the step puts, the {held.value} I hold: it goes in/on '
        "what it names next."
    )
    return [(m, c) for m, c in named if m is not first]


def _the_one_handled(
    draft: PlanDraft,
    named: list[tuple[Mention, ObjectClass]],
    progress: Progress,
    held: ObjectClass,
) -> list[tuple[Mention, ObjectClass]]:
    """The movable receptacle a put names, as the class the task handled before when its
    name has several ("put the apple in the pan on the table" after the pot was set there:
    the pot, not the pan nearer), as a take reads it (``naming._class_meant``). Bench:
    ALFRED train 33 steps fixed and none broken, valid_seen 1 and 0."""
    if not named:
        return named
    mention, cls = named[0]
    usable = [c for c in mention.candidates if has(c, Cap.PICKUP) and has(c, Cap.RECEPTACLE)]
    handled = [c for c in usable if c in progress.handled and c is not held]
    if len(usable) < 2 or len(handled) != 1 or handled[0] is cls:
        return named
    draft.think(
        f'"{mention.phrase}" could name {" or ".join(c.value for c in usable)}; the '
        f"{handled[0].value} is the one handled before."
    )
    return [(mention, handled[0]), *named[1:]]


def _furniture_not_vessel(
    draft: PlanDraft,
    held: ObjectClass | None,
    named: list[tuple[Mention, ObjectClass]],
    put_step: ParsedStep,
) -> list[tuple[Mention, ObjectClass]]:
    """The furniture a put names, not the movable receptacle it names first, in a task that
    carries nothing in one (``FILLED_IN_VESSEL_TASKS``): "place the knife in the bowl on
    the table" is a put on the table; with no furniture named, on what the bowl stands."""
    if held is None or not named or named[0][1] not in FILLED_IN_VESSEL_TASKS:
        return named
    first = named[0][1]
    if draft.goal.vessel is not None or _named_later(draft, first, put_step):
        return named
    fixed = [(m, c) for m, c in named if not has(c, Cap.PICKUP)]
    under = draft.seen.nearest_receptacle(first)
    if fixed:
        place = fixed[0][1]
    elif under is not None:
        place = under
    else:
        return named
    draft.think(
        f"The task carries nothing in a {first.value}: the {held.value} goes in/on the "
        f"{place.value}."
    )
    return fixed or [(named[0][0], place)]


def _under_what_i_stand_at(draft: PlanDraft, progress: Progress) -> ObjectClass | None:
    """The furniture under the food I stand at and sliced, when a put names no place: after "slice
    the bread" (ALFRED's walk before a slice goes to the bread itself) "put the knife on the
    loaf" sets it down on the counter the loaf lies on. ALFRED train: of 49 puts the completer
    planned nothing for, 44 set a knife down on furniture by the food (a fridge or bin once
    each: no closed container is taken); the bench fixed 16 steps and broke none."""
    at = progress.at
    if at is None or at not in progress.sliced:
        return None
    under = draft.seen.nearest_receptacle(at)
    if under is None or has(under, Cap.OPENABLE):
        return None  # a knife is set down in the open, not shut away in a fridge
    draft.think(
        f"The step names no place, and I stand at the {at.value} I sliced: I set it down "
        f"on the {draft.seen.located(under)} the {at.value} lies on."
    )
    return under


def _named_later(draft: PlanDraft, cls: ObjectClass, put_step: ParsedStep) -> bool:
    """Whether a step after ``put_step`` names ``cls`` ("pick up the pan with the knife"):
    then the task carries things in it, whatever its sentence says."""
    return any(cls in m.candidates for s in draft.later if s is not put_step for m in s.mentions)


_OWN_PARTS: Final = frozenset({ObjectClass.Fridge, ObjectClass.Cart})
"""Furniture whose drawers and shelves are itself in ALFRED ("the bottom drawer of the
fridge", "the top shelf of the cart"): a put there after a walk to it goes into it (ALFRED
train: 5 of the 8 walks the drawer rule broke were fridges; the cart's shelf is the Cart 4
times of 4)."""


class Put(Skill):
    verb = Verb.PUT
    asks = "put what I hold somewhere"

    def rungs(self) -> tuple[Rung, ...]:
        return (
            Rung(
                60, "put, something in hand", lambda f: f.says(Verb.PUT) and f.holding is not None
            ),
            Rung(111, "put, said with other verbs", lambda f: f.says(Verb.PUT)),
        )

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        step, progress = turn.step, turn.progress
        held = progress.holding
        if held is None:
            held = object_acted_on(draft, step, progress)
            if held is None:
                return
            draft.think(f"I hold nothing, so I pick up the {held.value} first.")
            take_object(draft, held, progress, step, stated=False)
        target = self._receptacle(draft, step, progress, held)
        if target is None:
            draft.think("The step does not say where, and I am at no receptacle.")
            return
        progress = self._states_before_put(draft, held, target, progress)
        draft.think(f"I put the {held.value} in/on the {draft.seen.located(target)}.")
        if has(target, Cap.OPENABLE) and progress.is_closed(target):
            draft.add(Action.OPEN, target, stated=Verb.OPEN in step.verbs)
            draft.add(Action.PUT, held, target, stated=True)
            if _next_takes_from(turn.nxt, target) and Verb.CLOSE not in step.verbs:
                draft.think(
                    f"The {target.value} is closed: I open it first, and leave it open, as "
                    "the next step takes from it."
                )
                return
            draft.think(f"The {target.value} is closed: open it first, close it after.")
            draft.add(Action.CLOSE, target, stated=Verb.CLOSE in step.verbs)
            return
        if has(target, Cap.PICKUP):
            box = closed_container_holding(draft, target, progress, step)
            if box is not None:
                draft.think(f"The {target.value} is inside the {box.value}; I leave it open.")
                draft.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs)
        draft.add(Action.PUT, held, target, stated=True)

    @staticmethod
    def _receptacle(
        draft: PlanDraft, step: ParsedStep, progress: Progress, held: ObjectClass
    ) -> ObjectClass | None:
        """What ``held`` goes in or on: the receptacle the step names, or the one I am at."""
        at = progress.at
        seen = draft.seen
        named = receptacles_named(step, held, seen, at, goal_place=delivery_place(draft, held))
        named = _put_clause(draft, step, named)
        named = _not_what_is_put(draft, step, named, held)
        named = _the_one_handled(draft, named, progress, held)
        named = _furniture_not_vessel(draft, held, named, step)
        if named:
            first = named[0][1]
            if (
                has(first, Cap.OPENABLE)
                and named[0][0].inside
                and at is not None
                and at is not first
                and not has(at, Cap.OPENABLE)
                and any(at in m.candidates and m.inside for m, _ in named[1:])
            ):
                # "Put the paper in a drawer in the dresser" at the dresser: the drawer
                # is the head noun, the dresser around it only says which drawer.
                return first
            if has(first, Cap.PICKUP) and (seen.seen(first) or first is at):
                return first  # "put the pen in the mug on the desk"
            if has(first, Cap.PICKUP) and _set_down(progress, first):
                draft.think(f"The {first.value} is the one I set down before.")
                return first
            if has(first, Cap.PICKUP) and at is not None and progress.is_closed(at):
                return first  # the mug unseen, at a closed cabinet: it is inside
            if (at is not None and any(at in m.candidates for m, _ in named)) or (
                at is not None and has(at, Cap.RECEPTACLE) and not has(at, Cap.PICKUP)
            ):
                return at
            return first if has(first, Cap.PICKUP) else _stand_in(draft, first)
        if at is not None and has(at, Cap.RECEPTACLE):
            return at
        return _under_what_i_stand_at(draft, progress)

    @staticmethod
    def _states_before_put(
        draft: PlanDraft, held: ObjectClass, target: ObjectClass, progress: Progress
    ) -> Progress:
        """The goal's states the held object still lacks are recovered before its put:
        "put a chilled mug on the table" with the mug in hand and never in the fridge
        goes by the fridge first. The progress after that round trip is returned."""
        goal = draft.goal
        if not goal.is_object(held):
            return progress
        if goal.destination is not None and target not in goal.destination:
            return progress  # not the goal's last put ("put the apple slice in the pan")
        if has(target, Cap.PICKUP):
            return progress
        if GoalState.SLICED in goal.states and held in SLICED:
            return progress  # the whole is set down to be sliced: the pieces get the states
        lacking = [s for s in draft.skills.transformations if not s.reached(progress, held)]
        for skill in lacking:
            state = skill.state
            if state not in goal.states or has(target, skill.cap):
                continue
            if any(skill.stated_in(later) for later in draft.later):
                continue  # a later step does it: that is where the chain belongs
            appliance = draft.seen.with_cap(skill.cap)
            draft.think(
                f"The task wants the {held.value} {state.value}, and no step so far did it: "
                f"before the put I take it through the {draft.seen.located(appliance)}."
            )
            draft.add(Action.GOTO, appliance, stated=False)
            progress = replace(progress, at=appliance, at_cell=None)
            progress = skill.recover(draft, held, progress)
            draft.think(f"Now the {held.value} is {state.value}: back to the {target.value}.")
            draft.add(Action.GOTO, target, stated=False)
            progress = replace(progress, at=target, at_cell=None)
        return progress

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        """The put's receptacle, as the walk and the put step name it together."""
        place = self._named_place(draft, walk)
        if place is None or has(place, Cap.PICKUP):
            return place
        return _stand_in(draft, place)

    def _named_place(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        seen = draft.seen
        named_in_walk = walk.named
        held = walk.progress.holding
        there = receptacles_named(walk.then, held, seen, goal_place=delivery_place(draft, held))
        if held is not None:
            there = _not_what_is_put(draft, walk.then, there, held)
            there = _the_one_handled(draft, there, walk.progress, held)
        there = _furniture_not_vessel(draft, held, there, walk.then)
        inside = [c for c in named_in_walk if has(c, Cap.OPENABLE)]
        if there and there[0][1] is SHELF and inside and SHELF not in named_in_walk:
            # "Walk to the fridge." then "put the apple on the top shelf": its shelf.
            # The last one named is where the walk ends ("out of the microwave ... to
            # the fridge").
            draft.think(f"The shelf the next step names is the {inside[-1].value}'s.")
            return inside[-1]
        if not there:
            if named_in_walk:
                return named_in_walk[0]
            return _where_the_other_went(draft, walk.progress)
        if (beside := _surface_beside(draft, walk.then, there)) is not None:
            return beside
        first = there[0][1]
        if has(first, Cap.PICKUP) and seen.seen(first):
            draft.think(f"The next step puts it in the {seen.located(first)}.")
            return first  # a movable receptacle: go to it, not to what it stands on
        if has(first, Cap.PICKUP) and not named_in_walk:
            # "Put the fork in the mug" with no mug in sight and no place named here:
            # the mug is where mugs are kept, closed away (the put step opens it there).
            box = likely_container(draft, first, walk.then)
            if box is not None:
                return box
        # The step's own name for the place wins when it agrees with the next step.
        # Landmarks of the next step ("the cabinet under the sink") are not places.
        # The put step's own order: of the places the walk names, the one the put step
        # names first ("the drawers and shelves", then "open the top drawer below the
        # shelf": the drawer). ALFRED train, every 5th annotation: plan 0.5580 -> 0.5595.
        for mm, cls in there:
            if mm.landmark:
                continue
            for c in named_in_walk:
                if c in mm.candidates:
                    return c
            own_part = bool(_OWN_PARTS & set(named_in_walk))
            part = has(cls, Cap.OPENABLE) or (cls is SHELF and seen.seen(SHELF))
            if part and not has(cls, Cap.PICKUP) and not own_part:
                # "Put the pen in the top drawer of the desk" after "go to the desk": the
                # container is the head noun, the furniture named after it only says
                # which one (ALFRED train, walks naming that furniture: the drawer 184
                # times, the furniture 6; a cabinet 19 to 0, a safe 10 to 0). Not when
                # the walk names the fridge or cart (``_OWN_PARTS``).
                # A shelf too, where one is observed ("the bottom shelf of the desk"):
                # the Shelf 61 times, the furniture named 2.
                draft.think(f"The put names the {cls.value} first: the walk ends at it.")
                return cls
        return there[0][1]
