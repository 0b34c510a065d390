"""One handler per sub-goal action, in one table (``HANDLERS``): how the executor carries
out a GotoLocation, a PutObject, a PickupObject, and the state changes (open, close,
toggle, slice) on an instance in reach.

A handler returns whether the sub-goal was done; it raises ``NotFound`` (or
``AtClosedContainer``) when no instance could be reached and ``Surprise`` when the plan
went stale on the way. It asks the episode's beliefs, never the world.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

from thinkbot.agent.beliefs import Beliefs, affords
from thinkbot.agent.navigation import HEADINGS, GridPose
from thinkbot.client.schema import Action, SubGoal
from thinkbot.vocabulary import Cap, phrases_in, whole_of

if TYPE_CHECKING:
    from thinkbot.agent.embodiment import Cell
    from thinkbot.agent.executor import Episode


def whole_class(cls: str) -> tuple[str, bool]:
    """(the class to look for, a piece is wanted): a body keeps a sliced object its class
    and says it is sliced, so an ``AppleSliced`` is an apple seen sliced."""
    return whole_of(cls)


class Surprise(Exception):
    """Something the plan assumed unseen came into view: the plan may be stale."""


class NotFound(Exception):
    """No instance of a sub-goal's object could be found or reached."""


class AtClosedContainer(NotFound):
    """The search ended in front of a closed container where the object was expected.

    The executor does not open it on its own: opening is a sub-goal nobody stated, so
    recovering it is the completer's job. The executor reports where it now stands (a
    GotoLocation of the container) and asks again.
    """

    def __init__(self, cls: str, container_id: str) -> None:
        super().__init__(f"{cls} not in view; it may be inside {container_id}, which is closed")
        self.container_id = container_id


@dataclass(frozen=True)
class SightingAlarm:
    """Set while walking to where the completer guessed an unseen object is: once more
    instances of a watched class are seen than before (``watch``: class -> instances
    seen when it was set), the guess may be stale."""

    watch: tuple[tuple[str, int], ...]

    @classmethod
    def on(cls, beliefs: Beliefs, classes: Iterable[str]) -> SightingAlarm | None:
        """An alarm for ``classes`` as seen now; None when there are none."""
        watch = tuple((c, len(beliefs.instances(c))) for c in dict.fromkeys(classes))
        return cls(watch) if watch else None

    def rung(self, beliefs: Beliefs) -> str | None:
        """The first watched class with more instances in view than before, or None."""
        return next((c for c, n in self.watch if len(beliefs.instances(c)) > n), None)


def named_alternatives(cls: str, words: str) -> list[str]:
    """The other classes that the words naming ``cls`` in ``words`` (a human step) could
    mean, in the vocabulary's order: "go to the lamp in the corner" names a DeskLamp or
    a FloorLamp. Each phrase owns its words, longest first (``phrases_in``)."""
    out: list[str] = []
    for _, classes in phrases_in(words):
        names = [c.value for c in classes]
        if cls in names:
            out += [c for c in names if c != cls and c not in out]
    return out


@dataclass(frozen=True)
class SubGoalJob:
    """One sub-goal to carry out, with what the step still holds after it."""

    step_idx: int
    subgoal: SubGoal
    later: list[SubGoal]  # the step's remaining sub-goals
    instruction: str  # the human step's words

    @property
    def text(self) -> str:
        sg = self.subgoal
        return sg.text or f"{sg.action.value} {sg.object.value}"


Handler = Callable[["Episode", SubGoalJob], bool]


def wanted_next(later: list[SubGoal]) -> str | None:
    """The next object to pick up among the step's remaining sub-goals."""
    for sg in later:
        if sg.action is Action.PICKUP:
            return sg.object.value
        if sg.action is Action.PUT:
            return None
    return None


def destination(ep: Episode, cls: str) -> str | None:
    """The ``cls`` instance a held object goes to when another of its class was already
    put in one: the first such put's receptacle, where that one still is. Pick-two is
    scored per receptacle instance (ALFRED's goal: both in one ``?r``), so the second goes
    where the first went, not to the nearest of the class or the focused one (the
    cabinet the second was taken out of). None when nothing says so, or a put into that
    receptacle already failed."""
    held, held_cls = ep.beliefs.holding, ep.beliefs.holding_cls
    if held is None or held_cls is None:
        return None
    base = whole_class(cls)[0]
    for oid in ep.beliefs.deliveries():  # in the order first put
        if oid == held or ep.beliefs.class_of(oid) != held_cls:
            continue
        where = ep.beliefs.parent_of(oid)
        if (
            where is not None
            and ep.beliefs.class_of(where) == base
            and not ep.beliefs.put_refused(where)
        ):
            return where
    return None


# Whether a walk to an unseen thing watches for the other kinds its words may mean (see
# ``go_to``); a switch for tests and A/B runs.
ALTERNATIVES_WATCHED = True


def go_to(ep: Episode, job: SubGoalJob) -> bool:
    cls = job.subgoal.object.value
    prefer = destination(ep, cls)
    hint = wanted_next(job.later)
    if hint is None and prefer is None:  # where it goes is known: no instance to choose
        hint = _peek_wanted(ep, job.step_idx, job.subgoal)
    watch = []
    if hint is not None and hint != cls and not ep.beliefs.instances(whole_class(hint)[0]):
        # Walking to where the completer guessed the object is: if it shows up
        # elsewhere on the way, the guess is stale and the completer should know.
        watch.append(whole_class(hint)[0])
    if ALTERNATIVES_WATCHED and not affords(cls, Cap.RECEPTACLE) and not ep.beliefs.instances(cls):
        # The step's words may mean another kind than the completer's guess ("the lamp":
        # a desk lamp or a floor lamp): one of those coming into view while this one is
        # searched for is what the words meant, and the completer should know. Unwatched,
        # ALFRED valid_seen's full row spent 1,413 steps searching for a DeskLamp in rooms
        # with only a FloorLamp, often past it in view (CreditCard-None-FloorLamp-227: 64
        # steps). Only
        # for a thing walked to for itself (a lamp to switch on), not for a receptacle:
        # "the sink" the towel goes in is not the bathtub that came into view first
        # (GridHome valid_seen hard 81 put it there).
        alternatives = named_alternatives(cls, job.instruction)
        watch += [c for c in alternatives if not ep.beliefs.instances(c)]
    ep.alarm = SightingAlarm.on(ep.beliefs, watch)
    ep.beliefs.begin_walk()  # counted when tried: a walk that fails has still moved on
    ep.last_target = ep.reach(cls, job.text, job.instruction, hint=hint, prefer=prefer)
    return True


def put(ep: Episode, job: SubGoalJob) -> bool:
    sg = job.subgoal
    where = sg.receptacle.value if sg.receptacle is not None else sg.object.value
    held, held_cls = ep.beliefs.holding, ep.beliefs.holding_cls
    if held is None or held_cls is None:
        ep.note(f"PutObject {where}: nothing in hand")
        return False
    prefer = destination(ep, where)
    if prefer is None and _runs_water(job.later):
        # A wash follows: the basin must be one whose tap the agent has seen, or the
        # water it turns on runs into another basin (a bathroom's second sink).
        prefer = _watered(ep, where)
    oid = ep.reach(where, job.text, job.instruction, prefer=prefer)
    # A lid (a box's): ALFRED's expert leaves it open, so no completer plans to open one
    # (the vocabulary's GRIDHOME_DIFFERS names this); a lid seen shut is lifted as part
    # of putting in, not a sub-goal.
    lid = affords(ep.class_of(oid), Cap.LID)
    if lid and ep.beliefs.is_open(oid) is False and ep.act("OpenObject", oid):
        ep.report(Action.OPEN, oid)
    before = ep.beliefs.condition(held)
    ok = ep.act("PutObject", oid)
    if not ok:
        ep.beliefs.note_put_refused(oid)
        if ep.beliefs.is_open(oid) is not False:  # refused what it was given, not shut
            taken = _put_nearby(ep, oid, _nested_receptacles(ep, oid, held))
            ok, oid = taken is not None, taken or oid
    if ok:
        ep.last_target = held  # reported at the delivered object's cell
        ep.beliefs.record_put(held, before)
        # It is in there now: that container is no longer one opened in vain.
        ep.beliefs.note_filled(held_cls, oid)
    return ok


# Receptacles tried when the one the plan names refuses what is held (one failed action
# each, of ALFRED's ten).
MAX_OTHER_RECEPTACLES = 2


def _could_take_a_put(b: Beliefs, oid: str | None, *besides: str) -> bool:
    """Whether ``oid`` is a receptacle worth a put of what is held: not one of ``besides``
    (the held object, the one wanted next), not believed shut, not one that refused."""
    return (
        oid is not None
        and oid not in besides
        and affords(b.class_of(oid), Cap.RECEPTACLE)
        and b.is_open(oid) is not False
        and not b.put_refused(oid)
    )


def _nested_receptacles(ep: Episode, refused: str, held: str) -> list[str]:
    """Where a put the ``refused`` receptacle would not take goes instead: where an
    earlier one of the held class went (pick-two's one receptacle), the movable
    receptacles seen in or on it, nearest first, then what it stands in or on. People
    name the furniture for the thing on it ("put the fork in the fridge", meaning the
    cup on its shelf; "the slice in the stove", meaning the pan on the burner) and the
    thing for the furniture ("the spoon in front of the mug" on the table, "the second
    book between the lamp and the mug" on the desk the first went to); the world's
    refusal says which one was not meant. On ALFRED valid_seen (main at b6dbf13) 7 of
    the 14 "does not hold" failures had such a receptacle in sight (35, 106, 244, 393,
    415, 565, 599)."""
    b = ep.beliefs

    inner = [
        oid
        for oid in b.contents(refused)
        if b.parent_of(oid) == refused
        and affords(b.class_of(oid), Cap.PICKUP)
        and _could_take_a_put(b, oid, held)
        and b.seen_cell(oid) is not None
    ]
    out: list[str] = []
    for oid in b.deliveries():  # in the order first put
        where = b.parent_of(oid)
        if where is None or where in out or oid == held or b.class_of(oid) != b.holding_cls:
            continue
        if _could_take_a_put(b, where, held):
            out.append(where)
    while inner:
        nearest = ep.nearest(inner)
        out.append(nearest)
        inner.remove(nearest)
    outer = b.parent_of(refused)
    if outer is not None and _could_take_a_put(b, outer, held):
        out.append(outer)
    return out


def _put_nearby(ep: Episode, refused: str, options: list[str]) -> str | None:
    """Puts what is held into the first of ``options`` that takes it (at most
    MAX_OTHER_RECEPTACLES tries); its id, or None when none did."""
    for oid in options[:MAX_OTHER_RECEPTACLES]:
        if not ep.approach(oid):
            continue
        ep.note(f"{refused} would not take the {ep.beliefs.holding_cls}: trying {oid}")
        if ep.act("PutObject", oid):
            return oid
        ep.beliefs.note_put_refused(oid)
    return None


def pick_up(ep: Episode, job: SubGoalJob) -> bool:
    cls = job.subgoal.object.value
    base, piece = whole_class(cls)
    if ep.beliefs.holding is not None and ep.beliefs.holding_cls == base:
        return True  # a re-ask repeated a pickup that already happened
    opened = ep.beliefs.opened_for(base)
    done = ep.run.subgoals_done
    # A piece asked for again is the one put down before: the body keeps a sliced whole
    # one object (its pieces are that object), so there is no second piece to take, and
    # no task delivers two (GridHome has no sliced pick-two).
    delivered = set() if piece else ep.delivered()
    if (
        # Only right after opening a container for it: once the completer has
        # no container left to propose, a plain pickup means search the room.
        done
        and done[-1].action is Action.OPEN
        and opened
        and opened <= ep.beliefs.emptied_for(base)
        # One already delivered (the first of two watches) is not the one to take: the
        # search would leave the drawer open and walk back to close it after the pickup.
        and not [oid for oid, _, _ in ep.beliefs.instances(base) if oid not in delivered]
    ):
        # The completer sent us to a container for it and it is not inside: ask
        # again rather than search the room for something believed to be in there.
        raise NotFound(f"{cls} is not in {', '.join(sorted(opened))}")
    # The instance that went through the chain (heated, cooled, washed, sliced) is the
    # one to take on, not another of its class nearer by.
    chained = ep.beliefs.chained(base)
    prefer = chained if chained is not None and chained not in delivered else None
    oid = ep.reach(cls, job.text, job.instruction, exclude=delivered, prefer=prefer)
    if ep.beliefs.holding is not None and _set_aside(ep, oid) and not ep.beliefs.in_reach(oid):
        ep.approach(oid)
    ok = ep.act("PickupObject", oid)
    if ok:
        ep.last_target = oid
        ep.beliefs.forget_opened_for(base)
    elif ep.beliefs.focus(base) == oid:
        ep.beliefs.drop_focus(base)
    return ok


def _set_aside(ep: Episode, wanted: str) -> bool:
    """Hands full at a pickup: puts what is held down first, where the ``wanted`` object
    lies (the counter the knife sliced the tomato on), else on a receptacle in reach, as
    a person sets the knife down to take a slice. The plan skipped the put ("pick up a
    slice" with the knife in hand), or said it in words the completer did not read as one
    ("lay the knife down on the table"). Reported to the completer as a recovered put,
    so that its progress has empty hands; not a delivery (the object may be taken up
    again). On ALFRED valid_seen (main at b6dbf13) 11 episodes failed on "hands are full".
    True when the hands are empty now."""
    b = ep.beliefs
    held, held_cls = b.holding, b.holding_cls
    if held is None or held_cls is None:
        return True

    parent = b.parent_of(wanted)
    options = [parent] if parent is not None and _could_take_a_put(b, parent, held, wanted) else []
    # Else furniture in reach (a movable receptacle would carry it along), nearest first.
    options += [
        oid
        for oid in b.in_reach_now()
        if _could_take_a_put(b, oid, held, wanted)
        and oid not in options
        and not affords(b.class_of(oid), Cap.PICKUP)
    ]
    for oid in options[:MAX_OTHER_RECEPTACLES]:
        if not b.in_reach(oid):
            continue
        ep.note(f"hands full ({held}) to take {wanted}: setting it down in {oid}")
        if ep.act("PutObject", oid):
            ep.report_put(held_cls, oid, held)
            return True
        b.note_put_refused(oid)
    return False


# Re-asks may repeat an Open/Close/Toggle/Slice that already holds; acting again would
# only be a failed action. Each reads the target's state as the agent believes it.
_ALREADY_DONE: dict[Action, Callable[[Beliefs, str], bool]] = {
    Action.OPEN: lambda b, oid: bool(b.is_open(oid)),
    Action.CLOSE: lambda b, oid: not b.is_open(oid),
    Action.TOGGLE_ON: lambda b, oid: bool(b.is_on(oid)),
    Action.TOGGLE_OFF: lambda b, oid: not b.is_on(oid),
    Action.SLICE: lambda b, oid: bool(b.is_sliced(oid)),
}


_TOGGLES = frozenset({Action.TOGGLE_ON, Action.TOGGLE_OFF})


def _runs_water(later: list[SubGoal]) -> bool:
    """Whether the step's remaining sub-goals switch on a water source (a wash)."""
    return any(
        sg.action is Action.TOGGLE_ON and affords(whole_class(sg.object.value)[0], Cap.WATER)
        for sg in later
    )


def _watered(ep: Episode, cls: str) -> str | None:
    """The ``cls`` instance (a basin) to put into before a wash: the focused one when a
    water source was seen at it, else the nearest that has one; None when no instance
    has one in sight yet (then nothing is known against the usual choice)."""
    base = whole_class(cls)[0]
    watered = [
        oid
        for oid, _, _ in ep.beliefs.instances(base)
        if ep.beliefs.water_source_at(oid) is not None and not ep.beliefs.put_refused(oid)
    ]
    if not watered:
        return None
    focused = ep.beliefs.focus(base)
    return focused if focused in watered else ep.nearest(watered)


def _tap_for_last_put(ep: Episode, cls: str) -> str | None:
    """The ``cls`` instance (a faucet) seen at the basin holding what was put last: the
    tap that waters it, not the nearest tap of another sink."""
    last = ep.beliefs.last_put()
    basin = ep.beliefs.parent_of(last) if last is not None else None
    tap = ep.beliefs.water_source_at(basin) if basin is not None else None
    if tap is None or ep.beliefs.class_of(tap) != whole_class(cls)[0]:
        return None
    return tap


def _under_the_tap(ep: Episode, tap: str) -> None:
    """Before a wash: when what was put last lies in a basin no tap was seen at, and
    ``tap`` (the one found) runs into another basin of that kind, the object is moved
    there. The put came before the tap was in sight (a bathroom's second sink, whose own
    tap the robot never sees); the water this tap runs would miss it. A move that fails
    puts the object back: the toggle goes ahead."""
    b = ep.beliefs
    obj = b.last_put()
    basin = b.parent_of(obj) if obj is not None else None
    watered = b.parent_of(tap)
    if (
        obj is None
        or basin is None
        or watered is None
        or watered == basin
        or b.holding is not None
        or b.class_of(watered) != b.class_of(basin)
        or b.water_source_at(basin) is not None
        or b.put_refused(watered)
    ):
        return
    ep.note(f"{obj} lies in {basin}, which {tap} does not water: moving it to {watered}")
    if not (ep.approach(obj) and ep.act("PickupObject", obj)):
        return
    held_before = b.condition(obj)
    if ep.approach(watered) and ep.act("PutObject", watered):
        b.record_put(obj, held_before)
    elif ep.approach(basin) and ep.act("PutObject", basin):
        b.record_put(obj, held_before)  # back where the plan put it
    if ep.approach(tap):
        ep.last_target = tap


def change_state(ep: Episode, job: SubGoalJob) -> bool:
    """Open, close, toggle or slice an instance in reach."""
    action = job.subgoal.action
    wanted = wanted_next(job.later)
    cls = job.subgoal.object.value
    prefer = destination(ep, cls)  # opening the cabinet the first of two went into
    if prefer is None and action in _TOGGLES and affords(whole_class(cls)[0], Cap.WATER):
        prefer = _tap_for_last_put(ep, cls)
    oid = ep.reach(cls, job.text, job.instruction, hint=wanted, prefer=prefer)
    ep.last_target = oid
    if _ALREADY_DONE[action](ep.beliefs, oid):
        return True
    if action is Action.TOGGLE_ON and affords(ep.class_of(oid), Cap.WATER):
        _under_the_tap(ep, oid)
    ok = ep.act(action.value, oid)
    if ok and action is Action.OPEN and wanted is not None:
        base = whole_class(wanted)[0]
        ep.beliefs.note_opened_for(base, oid)
        _look_inside(ep, oid, wanted)
        if not _seen_in(ep, wanted, oid):
            ep.beliefs.note_emptied(base, oid)
    return ok


HANDLERS: dict[Action, Handler] = {
    Action.GOTO: go_to,
    Action.PUT: put,
    Action.PICKUP: pick_up,
    Action.OPEN: change_state,
    Action.CLOSE: change_state,
    Action.TOGGLE_ON: change_state,
    Action.TOGGLE_OFF: change_state,
    Action.SLICE: change_state,
}


def _peek_wanted(ep: Episode, step_idx: int, goto: SubGoal) -> str | None:
    """What the next step will pick up once here: a hint for which instance to go to.

    The service is stateless, so asking about the next step with this GotoLocation
    counted as done is a plain question; only worth it when the choice matters.
    """
    if step_idx + 1 >= len(ep.steps):
        return None
    cls = goto.object.value
    if not affords(whole_class(cls)[0], Cap.RECEPTACLE) or len(ep.beliefs.instances(cls)) == 1:
        return None
    nxt = ep.ask(step_idx + 1, completed=[*ep.run.subgoals_done, goto])
    return wanted_next(nxt)


def _look_inside(ep: Episode, container_id: str, wanted: str) -> None:
    """Looks at every cell of an opened container until ``wanted`` shows up: a big
    fixture (a fridge) can hide its own far cells from where it was opened. The cells are
    the ones seen of it, then the unexplored cells next to them (more of it may lie
    there), as they come into view."""
    close = ep.beliefs.spec.close_range_cells
    r2 = close * close
    looked: set[Cell] = set()
    facing: str | None = None  # the heading the last look at its cells ended at
    turned: set[str] = set()
    while not _seen_in(ep, wanted, container_id):
        todo = [c for c in _cells_it_may_cover(ep, container_id) if c not in looked]
        if not todo:
            if not _lies_apart(ep.beliefs.known_cells(container_id)):
                return
            facing = facing or ep.pose.heading
            if not _turn_to_unseen(ep, facing, turned, r2):
                return
            continue
        cell = todo[0]
        looked.add(cell)
        if ep.body.view_from(ep.pose).get(cell, r2 + 1) <= r2:
            continue
        goals = ep.poses_near(
            [cell], ep.beliefs.map.passable(optimistic=False), partial(ep.sees_any, [cell], r2)
        )
        if goals:
            ep.walk(partial(set, goals), stop=lambda: _seen_in(ep, wanted, container_id))


def _lies_apart(cells: list[Cell]) -> bool:
    """Whether the cells are more than one 4-connected run: a container seen in pieces
    (an imported cabinet) may have more of them out of view; one seen whole as a run (a
    drawer, a fridge) has its far side covered by ``_cells_it_may_cover``."""
    if not cells:
        return False
    todo, run = set(cells), [cells[0]]
    todo.discard(cells[0])
    while run:
        x, y = run.pop()
        for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if n in todo:
                todo.discard(n)
                run.append(n)
    return bool(todo)


def _turn_to_unseen(ep: Episode, facing: str, turned: set[str], r2: int) -> bool:
    """Turns in place to the side (a quarter turn from ``facing``, the heading the look
    at the container's cells ended at; not yet ``turned`` to) whose close view holds
    more cells never seen; False when neither side holds any. The cells of a container
    seen so far are not all of it: an imported cabinet's cells lie apart (``_lies_apart``),
    and what it holds may lie at one beside the agent that the camera's cone missed
    (ALFRED valid_seen 453-458: the cloth at a cabinet cell one turn away, while the look
    went over the cells seen ahead). Not behind: the container was opened in front, and
    turning around sent the next search elsewhere (valid_seen 738-743, a pick-two of
    knives, were lost)."""
    here = ep.pose
    explored = ep.beliefs.map.explored
    best: tuple[int, str] | None = None
    i = HEADINGS.index(facing)
    for heading in (HEADINGS[(i + 1) % 4], HEADINGS[(i - 1) % 4]):
        if heading in turned:
            continue
        view = ep.body.view_from(GridPose(here.x, here.y, heading))
        unseen = sum(1 for (x, y), d2 in view.items() if d2 <= r2 and not explored[y, x])
        if unseen > 0 and (best is None or unseen > best[0]):
            best = (unseen, heading)
    if best is None:
        return False
    heading = best[1]
    turned.add(heading)
    right = (HEADINGS.index(heading) - HEADINGS.index(here.heading)) % 4 <= 2
    while ep.pose.heading != heading:
        ep.act("RotateRight" if right else "RotateLeft")
    return True


def _cells_it_may_cover(ep: Episode, container_id: str) -> list[Cell]:
    """The container's cells seen so far, then the unexplored cells just beyond them as
    seen from here (a tall fixture hides its own far side)."""
    known = ep.beliefs.known_cells(container_id)
    explored = ep.beliefs.map.explored
    h, w = explored.shape
    px, py = ep.pose.x, ep.pose.y
    beyond = sorted(
        {
            (x + dx, y + dy)
            for x, y in known
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if dx * (x - px) + dy * (y - py) > 0  # a step away from the agent
            and 0 < x + dx < w - 1  # the map's edge is the room's outline, not inside it
            and 0 < y + dy < h - 1
            and not explored[y + dy, x + dx]
        }
    )
    return known + beyond


def _seen_in(ep: Episode, wanted: str, container_id: str) -> bool:
    base, _ = whole_class(wanted)
    cells = set(ep.beliefs.known_cells(container_id))
    return any((x, y) in cells for _, x, y in ep.beliefs.instances(base))
