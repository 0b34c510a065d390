"""The ``knowledge`` backend: a deterministic thought-chain reasoner (the default completer).

Per request it reads the task progress (what is held, what is open, what was sliced, where
the agent went last), parses the current human step and fits it to the observed objects
with the knowledge base. Each conclusion is written down as a line of the thought chain,
and each sub-goal the human did not state is marked ``recovered``.

It follows ALFRED's expert, one high-level step at a time: a GotoLocation step goes to the
place of the next interaction (the receptacle holding the next object, the put target, the
appliance, the lamp, or the object itself when it must be sliced); taking from or putting
into a closed container opens it first and closes it after; heating, cooling and cleaning
are the expert's fixed chains.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field, replace

from thinkbot.client.schema import (
    Action,
    CompleteRequest,
    CompleteResponse,
    ObjectClass,
    ObservedObject,
    Point,
    SubGoal,
)
from thinkbot.models.completer.base import InProcessCompleter
from thinkbot.models.completer.goal import APPLIANCE_FOR, Goal, GoalState
from thinkbot.models.completer.knowledge_base import (
    APPLIANCES,
    BESIDE_COUNTER,
    GOAL_WORDS,
    LAST_RESORT,
    SLICED,
    STAND_INS,
    Cap,
    has,
    likely_containers,
)
from thinkbot.models.completer.parser import Mention, ParsedStep, Verb, parse_step

C = ObjectClass
_NEAR_CELLS = 1.5  # an object this close to a receptacle's cell is on or in it


@dataclass(slots=True)
class Progress:
    """What the completed sub-goals say about the world now."""

    holding: ObjectClass | None = None
    open_now: set[ObjectClass] = field(default_factory=set)
    closed_once: set[ObjectClass] = field(default_factory=set)  # closed at least once
    sliced: set[ObjectClass] = field(default_factory=set)
    on_now: set[ObjectClass] = field(default_factory=set)  # switched on, not off since
    heated: bool = False
    cooled: bool = False
    cleaned: bool = False
    at: ObjectClass | None = None  # the last GotoLocation target
    at_cell: tuple[int, int] | None = None  # its instance's cell, when reported
    open_cells: set[tuple[int, int]] = field(default_factory=set)  # instances open now
    # Per instance, from the cells the agent reports on its done sub-goals (optional):
    emptied: set[tuple[ObjectClass, tuple[int, int]]] = field(default_factory=set)
    closed_at: dict[tuple[int, int], ObjectClass] = field(default_factory=dict)
    delivered: list[tuple[ObjectClass, tuple[int, int]]] = field(default_factory=list)
    searched_here: bool = False  # the container gone to was opened and closed empty
    from_cooler: set[ObjectClass] = field(default_factory=set)  # taken from a fridge

    @classmethod
    def of(cls, completed: list[SubGoal]) -> Progress:
        p = cls()
        chilling: ObjectClass | None = None
        # Containers open now, by cell: (class, whether anything was taken or put since).
        opening: dict[tuple[int, int], tuple[ObjectClass, bool]] = {}
        for sg in completed:
            obj = sg.object
            pos = (sg.position.x, sg.position.y) if sg.position is not None else None
            if sg.action is Action.GOTO:
                p.at = obj
                p.at_cell = pos
                p.searched_here = False
            elif sg.action is Action.PICKUP:
                p.holding = obj
                opening = {c: (k, True) for c, (k, _) in opening.items()}
                if pos is not None:
                    # Taken again (out of the microwave, the fridge, the sink): not delivered.
                    p.delivered = [(k, c) for k, c in p.delivered if not (k is obj and c == pos)]
                if obj is chilling:
                    p.cooled = True  # taken back out of the fridge: the cooling chain is done
                # Taken from the fridge in the first place: people call it cold, so a goal
                # that says cold needs no round trip recovered (a step may still ask one).
                if p.at is not None and has(p.at, Cap.COOLER):
                    p.from_cooler.add(obj)
            elif sg.action is Action.PUT:
                where = sg.receptacle or obj
                chilling = obj if has(where, Cap.COOLER) else None
                p.holding = None
                opening = {c: (k, True) for c, (k, _) in opening.items()}
                if pos is not None:
                    p.delivered.append((obj, pos))
            elif sg.action is Action.OPEN:
                p.open_now.add(obj)
                if pos is not None:
                    p.open_cells.add(pos)
                    opening[pos] = (obj, False)
                    p.closed_at.pop(pos, None)
            elif sg.action is Action.CLOSE:
                p.open_now.discard(obj)
                p.closed_once.add(obj)
                if pos is not None:
                    p.open_cells.discard(pos)
                    p.closed_at[pos] = obj
                    was = opening.pop(pos, None)
                    if was is not None and not was[1]:
                        # Opened and closed with nothing taken: whatever is wanted and
                        # unseen is not in there (it would have been seen when open).
                        p.emptied.add((obj, pos))
                        p.searched_here = p.searched_here or obj is p.at
            elif sg.action is Action.TOGGLE_OFF:
                p.on_now.discard(obj)
            elif sg.action is Action.TOGGLE_ON:
                p.on_now.add(obj)
                if has(obj, Cap.HEATER):
                    p.heated = True
                elif obj is C.Faucet:
                    p.cleaned = True
            elif sg.action is Action.SLICE:
                p.sliced.add(obj)
        return p

    def is_closed(self, cls: ObjectClass) -> bool:
        """Openable and not open now (laptops start open: closed only once closed).

        Per instance for the one the agent stands at when cells are reported: another
        cabinet left open does not make this one open."""
        if not has(cls, Cap.OPENABLE):
            return False
        if has(cls, Cap.STARTS_OPEN):
            return cls in self.closed_once and cls not in self.open_now
        if cls is self.at and self.at_cell is not None:
            return self.at_cell not in self.open_cells
        return cls not in self.open_now

    def is_open(self, cls: ObjectClass) -> bool:
        """Opened and not closed since (the instance stood at, when cells are reported)."""
        if cls is self.at and self.at_cell is not None and not has(cls, Cap.STARTS_OPEN):
            return self.at_cell in self.open_cells
        return cls in self.open_now


class Scene:
    """The observed objects, indexed by class.

    With a ``progress`` that carries cells, objects already delivered are left out (they
    are not the ones to fetch), and containers opened and found empty are remembered so
    that the next instance, or the next likely class, is proposed instead.
    """

    def __init__(self, observed: list[ObservedObject], progress: Progress | None = None) -> None:
        self.cells: dict[ObjectClass, list[tuple[int, int]]] = {}
        gone = set(progress.delivered) if progress is not None else set()
        for o in observed:
            if (o.object, (o.x, o.y)) in gone:
                continue
            self.cells.setdefault(o.object, []).append((o.x, o.y))
        self.emptied = set(progress.emptied) if progress is not None else set()
        self.closed_at = dict(progress.closed_at) if progress is not None else {}

    def unsearched(self, cls: ObjectClass) -> list[tuple[int, int]]:
        """Observed cells of ``cls`` not opened and found empty."""
        return [c for c in self.cells.get(cls, []) if (cls, c) not in self.emptied]

    def enclosing(self, cls: ObjectClass) -> tuple[ObjectClass, tuple[int, int]] | None:
        """The closed container every observed ``cls`` was last seen inside, if any: seen
        while it was open, the object is out of reach once it is closed again."""
        cells = self.cells.get(cls, [])
        if not cells or not self.closed_at:
            return None
        found: tuple[ObjectClass, tuple[int, int]] | None = None
        for c in cells:
            inside = [
                (box, pos)
                for pos, box in self.closed_at.items()
                if box is not cls and _dist(c, pos) <= (_NEAR_CELLS if box is C.Fridge else 0.0)
            ]
            if not inside:
                return None  # one instance lies in the open
            found = found or inside[0]
        return found

    def seen(self, cls: ObjectClass) -> bool:
        return cls in self.cells

    def with_cap(self, cap: Cap) -> ObjectClass:
        """The appliance with ``cap`` in this room: an observed one, else the usual one."""
        usual = [c for c in APPLIANCES if has(c, cap)]
        seen = [c for c in usual if self.seen(c)]
        return (seen or usual)[0]

    def resolve(
        self, candidates: tuple[ObjectClass, ...], anchor: ObjectClass | None = None
    ) -> ObjectClass:
        """The observed candidate (nearest to ``anchor`` when several are), else the first."""
        seen = [c for c in candidates if c in self.cells]
        if not seen:
            stand = [
                s
                for c in candidates
                for s in STAND_INS.get(c, ())
                if anchor is not None and (self.near(anchor, s) or self.near(s, anchor))
            ]
            return stand[0] if stand else candidates[0]
        seen = [c for c in seen if c not in LAST_RESORT] or seen
        if anchor is None or anchor not in self.cells or len(seen) == 1:
            return seen[0]
        anchors = self.cells[anchor]
        return min(
            seen,
            key=lambda c: (
                min(_dist(a, b) for a in anchors for b in self.cells[c]),
                candidates.index(c),
            ),
        )

    def position(self, cls: ObjectClass, near: ObjectClass | None = None) -> Point | None:
        """Where ``cls`` is: the instance nearest to ``near``'s instances when given."""
        cells = self.cells.get(cls)
        if not cells:
            return None
        cells = self.unsearched(cls) or cells
        if near is not None and near in self.cells and near is not cls:
            anchors = self.cells[near]
            cells = sorted(cells, key=lambda c: min(_dist(c, a) for a in anchors))
        return Point(x=cells[0][0], y=cells[0][1])

    def near(self, cls: ObjectClass, anchor: ObjectClass) -> bool:
        """Whether an observed ``cls`` lies on or beside an observed ``anchor``."""
        a_cells = self.cells.get(anchor, [])
        return any(_dist(c, a) <= _NEAR_CELLS for c in self.cells.get(cls, []) for a in a_cells)

    def nearest_receptacle(self, cls: ObjectClass) -> ObjectClass | None:
        """The observed open receptacle closest to an observed ``cls`` (what it lies on)."""
        best: tuple[float, ObjectClass] | None = None
        for c in self.cells.get(cls, []):
            for rcls, rcells in self.cells.items():
                if rcls is cls or not has(rcls, Cap.RECEPTACLE) or has(rcls, Cap.PICKUP):
                    continue
                d = min(_dist(c, r) for r in rcells)
                if best is None or d < best[0]:
                    best = (d, rcls)
        return best[1] if best is not None and best[0] <= 2 * _NEAR_CELLS else None


_VERB_WORDS: dict[Verb, str] = {
    Verb.GOTO: "go somewhere",
    Verb.PICKUP: "pick something up",
    Verb.PUT: "put what I hold somewhere",
    Verb.OPEN: "open something",
    Verb.CLOSE: "close something",
    Verb.TOGGLE_ON: "switch something on",
    Verb.TOGGLE_OFF: "switch something off",
    Verb.SLICE: "slice something",
    Verb.HEAT: "heat what I hold",
    Verb.COOL: "cool what I hold",
    Verb.CLEAN: "clean what I hold",
    Verb.CARRY: "carry what I hold somewhere",
}


_STATE_VERB: dict[GoalState, Verb] = {
    GoalState.HEATED: Verb.HEAT,
    GoalState.COOLED: Verb.COOL,
    GoalState.CLEANED: Verb.CLEAN,
}


def _says_state(step: ParsedStep, state: GoalState, cap: Cap) -> bool:
    """Whether ``step`` does ``state`` itself: its verb, or the appliance named."""
    return _STATE_VERB[state] in step.verbs or any(has(c, cap) for c in step.classes())


def _dist(a: tuple[int, int], b: tuple[int, int]) -> float:
    return float(((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5)


@dataclass(slots=True)
class _Plan:
    """Sub-goals with the thought chain that led to them."""

    scene: Scene
    step: ParsedStep
    goal: Goal
    later: list[ParsedStep] = field(default_factory=list)  # the steps after this one
    thoughts: list[str] = field(default_factory=list)
    subgoals: list[SubGoal] = field(default_factory=list)
    box_at: tuple[int, int] | None = None  # the cell of the container found to hold it

    def think(self, line: str) -> None:
        self.thoughts.append(line)

    def add(
        self,
        action: Action,
        obj: ObjectClass,
        receptacle: ObjectClass | None = None,
        *,
        stated: bool,
        near: ObjectClass | None = None,
        cell: tuple[int, int] | None = None,
    ) -> None:
        where = receptacle if action is Action.PUT and receptacle is not None else obj
        position = Point(x=cell[0], y=cell[1]) if cell else self.scene.position(where, near)
        self.subgoals.append(
            SubGoal(
                action=action,
                object=obj,
                receptacle=receptacle,
                text=_describe(action, obj, receptacle),
                recovered=not stated,
                position=position,
            )
        )


def _describe(action: Action, obj: ObjectClass, receptacle: ObjectClass | None) -> str:
    verb = {
        Action.GOTO: "go to the",
        Action.PICKUP: "pick up the",
        Action.PUT: "put the",
        Action.OPEN: "open the",
        Action.CLOSE: "close the",
        Action.TOGGLE_ON: "turn on the",
        Action.TOGGLE_OFF: "turn off the",
        Action.SLICE: "slice the",
    }[action]
    text = f"{verb} {obj.value}"
    if action is Action.PUT and receptacle is not None:
        text += f" in/on the {receptacle.value}"
    return text


def _cell(scene: Scene, cls: ObjectClass) -> tuple[int, int] | None:
    """Where an observed ``cls`` is, as a cell (what is put in it is taken back there)."""
    pos = scene.position(cls)
    return (pos.x, pos.y) if pos is not None else None


def _fmt(scene: Scene, cls: ObjectClass) -> str:
    pos = scene.position(cls)
    return f"{cls.value} at ({pos.x}, {pos.y})" if pos else f"{cls.value} (not observed)"


class KnowledgeReasoner:
    """Plans one step; pure and deterministic (the same request gives the same plan)."""

    def plan(self, request: CompleteRequest) -> tuple[str, list[SubGoal]]:
        steps = request.instructions or [request.task]
        index = min(request.current_step, len(steps) - 1)
        step = parse_step(steps[index])
        nxt = parse_step(steps[index + 1]) if index + 1 < len(steps) else None
        progress = Progress.of(request.completed)
        scene = Scene(request.observed, progress)
        the_goal = Goal.of(request.task)
        goal = the_goal.parsed
        later = [parse_step(s) for s in steps[index + 1 :]]
        plan = _Plan(scene=scene, step=step, goal=the_goal, later=later)
        plan.think(the_goal.describe())
        plan.think(f'Current step {index + 1}/{len(steps)}: "{step.text.strip()}".')
        if progress.holding is not None:
            plan.think(f"I am holding the {progress.holding.value}.")
        if progress.at is not None:
            plan.think(f"I am at the {progress.at.value}.")
        verb = self._step_verb(step, progress, goal, the_goal)
        plan.think(f"The step asks me to {_VERB_WORDS[verb]}.")
        handler = getattr(self, f"_do_{verb.value}")
        handler(plan, step, progress, goal, nxt)
        self._then_chain(plan, step, progress, goal, nxt, verb)
        if not plan.subgoals:
            plan.think("I find nothing in this step that I can act on.")
        subgoals = plan.subgoals[: request.options.max_subgoals]
        return " ".join(plan.thoughts), subgoals

    def _then_chain(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
        verb: Verb,
    ) -> None:
        """ "Clean the cup and take it back" before the cup is in hand (it was not where
        the last step looked): take it first, then the chain the step names."""
        if verb is not Verb.PICKUP or progress.holding is not None:
            return
        if not step.verbs & {Verb.HEAT, Verb.COOL, Verb.CLEAN}:
            return
        taken = [sg.object for sg in plan.subgoals if sg.action is Action.PICKUP]
        if not taken:
            return
        after = replace(progress, holding=taken[-1], at=None, at_cell=None)
        chain = self._chain_kind(step, after, goal)
        if chain is None:
            return
        plan.think(f"With the {taken[-1].value} in hand, the step goes on: {chain.value}.")
        getattr(self, f"_do_{chain.value}")(plan, step, after, goal, nxt)

    # -- what the step asks -------------------------------------------------------------

    def _chain_kind(self, step: ParsedStep, progress: Progress, goal: ParsedStep) -> Verb | None:
        """Heat / cool / clean when the step does the goal's transformation now."""
        held = progress.holding
        if held is None:
            return None
        knife_goal = any(w in goal.words for w in ("knife", "knives"))
        if has(held, Cap.KNIFE) and Verb.CLEAN not in step.verbs and not knife_goal:
            return None  # a slicing task's knife is put down anywhere, fridge included
        words = GOAL_WORDS
        gw = goal.words
        places = [
            c for _, c in self._receptacle_mentions(step, held, None) if not has(c, Cap.PICKUP)
        ]
        first = places[0] if places else None
        if first is C.Shelf and progress.at is not None and has(progress.at, Cap.OPENABLE):
            first = progress.at  # "put the apple on the top shelf" standing at the fridge
        verbs = step.verbs
        # "put it in the fridge, then take it out": the step spells the chain out itself.
        round_trip = Verb.PUT in verbs and Verb.PICKUP in verbs
        if not progress.heated and (
            Verb.HEAT in verbs
            or (
                first is C.Microwave
                and (words.says(gw, words.heat) or (Verb.PUT in verbs and Verb.TOGGLE_ON in verbs))
            )
        ):
            return Verb.HEAT
        if not progress.cooled and (
            Verb.COOL in verbs or (first is C.Fridge and (words.says(gw, words.cool) or round_trip))
        ):
            return Verb.COOL
        sink = first in (C.SinkBasin, C.BathtubBasin) or C.Faucet in step.classes()
        if not progress.cleaned and (
            Verb.CLEAN in verbs
            or (sink and (words.says(gw, words.clean) or Verb.TOGGLE_ON in verbs))
        ):
            return Verb.CLEAN
        return None

    def _step_verb(
        self,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        the_goal: Goal | None = None,
    ) -> Verb:
        verbs = step.verbs
        holding = progress.holding is not None
        lamp = any(has(c, Cap.LIGHT) for c in step.classes())
        if Verb.TOGGLE_ON in verbs and (lamp or not (verbs & {Verb.PICKUP, Verb.PUT, Verb.GOTO})):
            return Verb.TOGGLE_ON
        chain = self._chain_kind(step, progress, goal)
        if chain is not None and (chain in verbs or verbs & {Verb.PUT, Verb.OPEN}):
            return chain
        held = progress.holding
        named = step.classes()
        if (
            held is not None
            and has(held, Cap.KNIFE)
            and "use" in step.words
            and any(has(c, Cap.SLICEABLE) and c not in progress.sliced for c in named)
        ):
            return Verb.SLICE  # "use the knife on the apple": a knife on food slices it
        if (
            held is not None
            and the_goal is not None
            and GoalState.LIT in the_goal.states
            and progress.at is not None
            and has(progress.at, Cap.LIGHT)
            and progress.at not in progress.on_now
            and any(has(c, Cap.LIGHT) for c in named)
            and Verb.GOTO not in verbs
        ):
            return Verb.TOGGLE_ON  # "hold the mug up to the lamp", standing at the lamp
        if (
            Verb.SLICE in verbs
            and progress.holding is not None
            and has(progress.holding, Cap.KNIFE)
        ):
            return Verb.SLICE
        if holding and Verb.PUT in verbs:
            return Verb.PUT
        if Verb.CARRY in verbs and holding:
            return Verb.GOTO
        if not holding and Verb.PICKUP in verbs:
            return Verb.PICKUP
        if holding and Verb.PICKUP in verbs and "to" in step.words:
            return Verb.GOTO  # "take the mug to the table" is a walk with the mug
        if Verb.GOTO in verbs:
            return Verb.GOTO
        for verb in (Verb.PICKUP, Verb.PUT, Verb.SLICE, Verb.OPEN, Verb.CLOSE, Verb.TOGGLE_OFF):
            if verb in verbs:
                return verb
        if chain is not None:
            return chain
        return Verb.GOTO

    # -- resolving names ----------------------------------------------------------------

    def _objects(
        self, plan: _Plan, step: ParsedStep, cap: Cap
    ) -> list[tuple[Mention, ObjectClass]]:
        """Mentions with a candidate that has ``cap``, each resolved against the scene."""
        out = []
        for m in step.mentions:
            usable = tuple(c for c in m.candidates if has(c, cap))
            if usable:
                out.append((m, plan.scene.resolve(usable)))
        return out

    def _say_synonym(self, plan: _Plan, mention: Mention, cls: ObjectClass) -> None:
        said = mention.phrase.replace(" ", "")
        if cls.value.lower() in (said, said.rstrip("s")):
            return
        why = " (the one observed)" if plan.scene.seen(cls) and len(mention.candidates) > 1 else ""
        plan.think(f'"{mention.phrase}" means the {cls.value}{why}.')

    def _target(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        say: bool = True,
        slicing: bool = False,
    ) -> ObjectClass | None:
        """The object a pickup or slice step is about."""
        scene = plan.scene
        at = progress.at
        found = [m for m in step.mentions if any(has(c, Cap.PICKUP) for c in m.candidates)]
        if not found:
            found = [m for m in goal.mentions if any(has(c, Cap.PICKUP) for c in m.candidates)]
        if not found:
            return None
        if Verb.SLICE in step.verbs or slicing:
            food = [m for m in found if any(has(c, Cap.SLICEABLE) for c in m.candidates)]
            found = food or found
        else:
            # Prefer what is not a landmark ("the apple next to the bowl").
            found = sorted(found, key=lambda m: m.landmark)
        mention = found[0]
        usable = tuple(c for c in mention.candidates if has(c, Cap.PICKUP))
        sliced = [c for c in usable if c in progress.sliced]
        by_goal = self._goal_names(plan, mention, usable)
        if sliced:
            cls = sliced[0]
        elif by_goal is not None:
            cls = by_goal
            if say:
                plan.think(
                    f'"{mention.phrase}" could name {" or ".join(c.value for c in usable)}; '
                    f"the task sentence names the {cls.value}, and one is observed."
                )
            return cls
        elif (
            at is not None and progress.is_closed(at) and not any(scene.near(c, at) for c in usable)
        ):
            cls = usable[0]  # it is inside the closed container: the usual name wins
        else:
            near_at = [c for c in usable if at is not None and scene.near(c, at)]
            cls = near_at[0] if near_at else scene.resolve(usable, at)
        if say:
            self._say_synonym(plan, mention, cls)
        return cls

    @staticmethod
    def _goal_names(
        plan: _Plan, mention: Mention, usable: tuple[ObjectClass, ...]
    ) -> ObjectClass | None:
        """The class the task sentence gives a step's vaguer name: "soap" is the SoapBar
        when the task says "two bars of soap", "knife" the ButterKnife of "a butter
        knife", provided one is observed."""
        if len(usable) < 2:
            return None
        for named in (plan.goal.obj, plan.goal.vessel):
            if not named or len(named) >= len(mention.candidates):
                continue  # only a narrower name in the task says more than the step
            cls = named[0]
            if cls in usable and plan.scene.seen(cls):
                return cls
        return None

    def _receptacle_mentions(
        self,
        step: ParsedStep,
        exclude: ObjectClass | None,
        scene: Scene | None,
        anchor: ObjectClass | None = None,
    ) -> list[tuple[Mention, ObjectClass]]:
        """Receptacles named in the step, places first and landmarks last."""
        out = []
        for m in sorted(step.mentions, key=lambda m: m.landmark):
            if exclude is not None and exclude in m.candidates:
                continue  # "carry the pan to the table": this mention is the held pan
            usable = tuple(c for c in m.candidates if has(c, Cap.RECEPTACLE))
            if usable:
                out.append((m, scene.resolve(usable, anchor) if scene else usable[0]))
        return out

    def _places(
        self,
        plan: _Plan,
        step: ParsedStep,
        exclude: ObjectClass | None,
        anchor: ObjectClass | None = None,
        landmarks: bool = True,
    ) -> list[ObjectClass]:
        """Fixed receptacles (not movable ones) named in the step, places first."""
        return [
            c
            for m, c in self._receptacle_mentions(step, exclude, plan.scene, anchor)
            if not has(c, Cap.PICKUP) and (landmarks or not m.landmark)
        ]

    # -- step handlers ------------------------------------------------------------------

    def _do_goto(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        target = self._goto_target(plan, step, progress, goal, nxt)
        if target is None:
            named = step.classes()
            if named:
                target = plan.scene.resolve(tuple(named))
                plan.think(f"The step names the {target.value}.")
            elif progress.at is not None:
                target = progress.at
                plan.think(f"The step names no place: I stay by the {target.value}.")
            else:
                return
        plan.think(f"So I go to the {_fmt(plan.scene, target)}.")
        stated = bool(step.verbs & {Verb.GOTO, Verb.CARRY, Verb.PICKUP})
        plan.add(Action.GOTO, target, stated=stated)

    def _goto_target(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> ObjectClass | None:
        scene = plan.scene
        holding = progress.holding
        here_any = [c for _, c in self._receptacle_mentions(step, holding, scene)]
        if nxt is None:
            return here_any[0] if here_any else None
        nverb = self._step_verb(nxt, progress, goal, plan.goal)
        plan.think(f'The next step ("{nxt.text.strip()}") will {nverb.value.replace("_", " ")}.')
        if nverb is Verb.HEAT:
            plan.think("Heating is done in the Microwave.")
            return C.Microwave
        if nverb is Verb.COOL:
            plan.think("Cooling is done in the Fridge.")
            return C.Fridge
        if nverb is Verb.CLEAN:
            tub = C.BathtubBasin in nxt.classes() + step.classes() and scene.seen(C.BathtubBasin)
            basin = C.BathtubBasin if tub and not scene.seen(C.SinkBasin) else C.SinkBasin
            plan.think(f"Cleaning is done in the {basin.value} with the faucet.")
            return basin
        if nverb in (Verb.TOGGLE_ON, Verb.TOGGLE_OFF):
            lamps = [c for c in nxt.classes() + step.classes() if has(c, Cap.LIGHT)]
            lamp = scene.resolve(tuple(lamps) if lamps else (C.DeskLamp, C.FloorLamp))
            plan.think(f"To light the way I need the {lamp.value}.")
            return lamp
        if nverb is Verb.SLICE:
            obj = self._target(plan, nxt, progress, goal, slicing=True)
            if obj is not None:
                plan.think(f"I slice the {obj.value} where it lies, so I go to it.")
            return obj
        if nverb is Verb.PUT:
            there = self._receptacle_mentions(nxt, holding, scene)
            inside = [c for c in here_any if has(c, Cap.OPENABLE)]
            if there and there[0][1] is C.Shelf and inside and C.Shelf not in here_any:
                # "Walk to the fridge." then "put the apple on the top shelf": its shelf.
                # The last one named is where the walk ends ("out of the microwave ... to
                # the fridge").
                plan.think(f"The shelf the next step names is the {inside[-1].value}'s.")
                return inside[-1]
            if there:
                first = there[0][1]
                if has(first, Cap.PICKUP) and scene.seen(first):
                    plan.think(f"The next step puts it in the {_fmt(scene, first)}.")
                    return first  # a movable receptacle: go to it, not to what it stands on
                if has(first, Cap.PICKUP) and not here_any:
                    # "Put the fork in the mug" with no mug in sight and no place named
                    # here: the mug is where mugs are kept, closed away (the put step
                    # opens it there).
                    box = self._likely_container(plan, first, nxt)
                    if box is not None:
                        return box
                # The step's own name for the place wins when it agrees with the next step.
                # Landmarks of the next step ("the cabinet under the sink") are not places.
                named = {cc for mm, _ in there if not mm.landmark for cc in mm.candidates}
                for c in here_any:
                    if c in named:
                        return c
                return there[0][1]
            return here_any[0] if here_any else None
        if nverb is Verb.PICKUP:
            obj = self._target(plan, nxt, progress, goal)
            named_next = self._places(plan, nxt, obj, obj, landmarks=False)
            if named_next:
                what = obj.value if obj else "object"
                plan.think(f"The next step says the {what} is at the {named_next[0].value}.")
                return named_next[0]
            here = self._places(plan, step, obj, obj)
            if here:
                place = here[0]
                exact = re.sub(r"(?<=[a-z])(?=[A-Z])", " ", place.value).lower()
                said_exactly = exact in " ".join(step.words)  # "the sink basin", not "sink"
                if (
                    obj is not None
                    and place in BESIDE_COUNTER
                    and not said_exactly
                    and scene.seen(C.CounterTop)
                ):
                    # The next step does not say the sink: the sink only names the spot.
                    plan.think(
                        f"The {place.value} stands in the counter: the {obj.value} is on the "
                        "CounterTop beside it."
                    )
                    return C.CounterTop
                return place
            if obj is None:
                return None
            if scene.seen(obj):
                rec = scene.nearest_receptacle(obj)
                if rec is not None:
                    plan.think(f"The {obj.value} is observed beside the {_fmt(scene, rec)}.")
                    return rec
                return obj
            box = self._likely_container(plan, obj, step)
            return box if box is not None else obj
        return here_any[0] if here_any else None

    def _likely_container(
        self, plan: _Plan, obj: ObjectClass, step: ParsedStep
    ) -> ObjectClass | None:
        options = [c for c in likely_containers(obj) if plan.scene.unsearched(c)]
        done = [c for c in likely_containers(obj) if plan.scene.seen(c) and c not in options]
        if done:
            plan.think(
                f"Every {', '.join(c.value for c in done)} I observe was opened without the "
                f"{obj.value}: I try the next likely place."
            )
        named = [c for c in step.classes() if c in options]
        choice = (named or options)[0] if (named or options) else None
        if choice is not None:
            plan.think(
                f"The {obj.value} is not observed; {obj.value}s are often kept in the "
                f"{choice.value}, and I observe the {_fmt(plan.scene, choice)}."
            )
        return choice

    def _do_pickup(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        obj = self._target(plan, step, progress, goal)
        if obj is None:
            return
        self._take(plan, obj, progress, step, stated=True)

    def _take(
        self,
        plan: _Plan,
        obj: ObjectClass,
        progress: Progress,
        step: ParsedStep,
        *,
        stated: bool,
    ) -> None:
        scene = plan.scene
        at = progress.at
        if obj in progress.sliced and obj in SLICED:
            plan.think(f"The {obj.value} was sliced, so I take a piece: {SLICED[obj].value}.")
            obj = SLICED[obj]
        box: ObjectClass | None = None
        close_after: ObjectClass | None = None
        if has(obj, Cap.STARTS_OPEN) and obj not in progress.closed_once:
            plan.think(f"A {obj.value} stands open; it must be closed before it is carried.")
            plan.add(Action.CLOSE, obj, stated=Verb.CLOSE in step.verbs)
        elif at is not None and progress.is_open(at) and not scene.near(obj, at):
            plan.think(f"The {at.value} is still open: I take the {obj.value} and close it.")
            close_after = at
        else:
            box = close_after = self._hidden_in(plan, obj, progress, step)
            if box is not None and (box is not at or plan.box_at) and at is not obj:
                plan.add(Action.GOTO, box, stated=False, cell=plan.box_at)
        if box is not None:
            plan.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs, cell=plan.box_at)
        plan.add(Action.PICKUP, obj, stated=stated, near=box or at)
        if close_after is not None:
            plan.think(f"ALFRED's expert closes what it opened: close the {close_after.value}.")
            plan.add(Action.CLOSE, close_after, stated=Verb.CLOSE in step.verbs)

    def _hidden_in(
        self,
        plan: _Plan,
        obj: ObjectClass,
        progress: Progress,
        step: ParsedStep,
        slicing: bool = False,
    ) -> ObjectClass | None:
        """The closed container ``obj`` must be inside, if it must be inside one."""
        scene = plan.scene
        at = progress.at
        if (
            at is not None
            and at is not obj
            and progress.is_closed(at)
            and not progress.searched_here
        ):
            plan.think(
                f"I am at the {at.value}, which is closed: the {obj.value} must be inside, "
                f"so I open the {at.value} first."
            )
            return at
        said_open = Verb.OPEN in step.verbs  # "open the fridge and take the egg"
        named = [
            c
            for m in step.mentions
            if m.inside or (said_open and not m.landmark)
            for c in m.candidates[:1]
            if has(c, Cap.OPENABLE) and progress.is_closed(c) and c is not obj
        ]
        if named:
            plan.think(
                f"The step says the {obj.value} is in the {named[0].value}, which is closed: "
                "I open it first."
            )
            return named[0]
        inside = scene.enclosing(obj)
        if inside is not None:
            box_cls = inside[0]
            plan.box_at = inside[1]
            plan.think(
                f"I saw the {obj.value} inside the {box_cls.value} at "
                f"({inside[1][0]}, {inside[1][1]}), which is closed again: I open it."
            )
            return box_cls
        if scene.seen(obj) or obj in SLICED.values() or obj in progress.sliced:
            return None
        if (
            at is not None
            and (at is obj or has(at, Cap.RECEPTACLE))
            and not slicing
            and not progress.searched_here
        ):
            return None  # I went where it is: it is there under another name
        box = self._likely_container(plan, obj, step)
        return box if box is not None and progress.is_closed(box) else None

    def _do_put(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        held = progress.holding
        if held is None:
            held = self._target(plan, step, progress, goal)
            if held is None:
                return
            plan.think(f"I hold nothing, so I pick up the {held.value} first.")
            self._take(plan, held, progress, step, stated=False)
        at = progress.at
        scene = plan.scene
        named = self._receptacle_mentions(step, held, scene, at)
        target: ObjectClass | None = None
        if named:
            first = named[0][1]
            if has(first, Cap.PICKUP) and (scene.seen(first) or first is at):
                target = first  # "put the pen in the mug on the desk"
            elif has(first, Cap.PICKUP) and at is not None and progress.is_closed(at):
                target = first  # the mug unseen, at a closed cabinet: it is inside
            elif (at is not None and any(at in m.candidates for m, _ in named)) or (
                at is not None and has(at, Cap.RECEPTACLE) and not has(at, Cap.PICKUP)
            ):
                target = at
            else:
                target = first
        elif at is not None and has(at, Cap.RECEPTACLE):
            target = at
        if target is None:
            plan.think("The step does not say where, and I am at no receptacle.")
            return
        progress = self._states_before_put(plan, held, target, progress)
        plan.think(f"I put the {held.value} in/on the {_fmt(scene, target)}.")
        if has(target, Cap.OPENABLE) and progress.is_closed(target):
            plan.think(f"The {target.value} is closed: open it first, close it after.")
            plan.add(Action.OPEN, target, stated=Verb.OPEN in step.verbs)
            plan.add(Action.PUT, held, target, stated=True)
            plan.add(Action.CLOSE, target, stated=Verb.CLOSE in step.verbs)
            return
        if has(target, Cap.PICKUP):
            box = self._hidden_in(plan, target, progress, step)
            if box is not None:
                plan.think(f"The {target.value} is inside the {box.value}; I leave it open.")
                plan.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs)
        plan.add(Action.PUT, held, target, stated=True)

    def _states_before_put(
        self, plan: _Plan, held: ObjectClass, target: ObjectClass, progress: Progress
    ) -> Progress:
        """The goal's states the held object still lacks are recovered before its put:
        "put a chilled mug on the table" with the mug in hand and never in the fridge
        goes by the fridge first. The progress after that round trip is returned."""
        goal = plan.goal
        if not goal.is_object(held):
            return progress
        if goal.destination is not None and target not in goal.destination:
            return progress  # not the goal's last put ("put the apple slice in the pan")
        if has(target, Cap.PICKUP):
            return progress
        if GoalState.SLICED in goal.states and held in SLICED:
            return progress  # the whole is set down to be sliced: the pieces get the states
        done = {
            GoalState.HEATED: progress.heated,
            GoalState.COOLED: progress.cooled or held in progress.from_cooler,
            GoalState.CLEANED: progress.cleaned,
        }
        nothing_said = parse_step("")
        for state, cap in APPLIANCE_FOR.items():
            if state not in goal.states or done[state] or has(target, cap):
                continue
            if any(_says_state(later, state, cap) for later in plan.later):
                continue  # a later step does it: that is where the chain belongs
            appliance = plan.scene.with_cap(cap)
            plan.think(
                f"The task wants the {held.value} {state.value}, and no step so far did it: "
                f"before the put I take it through the {_fmt(plan.scene, appliance)}."
            )
            plan.add(Action.GOTO, appliance, stated=False)
            progress = replace(progress, at=appliance, at_cell=None)
            if state is GoalState.CLEANED:
                self._wash(plan, nothing_said, held, appliance)
                progress = replace(progress, cleaned=True)
            else:
                switch = False if state is GoalState.HEATED else None
                self._through(
                    plan,
                    progress,
                    nothing_said,
                    held,
                    appliance,
                    put_said=False,
                    switch_said=switch,
                )
                progress = replace(
                    progress,
                    heated=progress.heated or state is GoalState.HEATED,
                    cooled=progress.cooled or state is GoalState.COOLED,
                    open_now=progress.open_now - {appliance},
                    closed_once=progress.closed_once | {appliance},
                )
            plan.think(f"Now the {held.value} is {state.value}: back to the {target.value}.")
            plan.add(Action.GOTO, target, stated=False)
            progress = replace(progress, at=target, at_cell=None)
        return progress

    def _do_heat(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        obj = progress.holding
        if obj is None:
            return
        oven = C.Microwave
        plan.think(
            f"Heating means the {oven.value}: open it, put the {obj.value} in, close it, "
            "switch it on and off, open it, take the food back and close it."
        )
        said = step.verbs
        self._through(
            plan,
            progress,
            step,
            obj,
            oven,
            put_said=Verb.PUT in said,
            switch_said=Verb.HEAT in said or Verb.TOGGLE_ON in said,
        )

    def _do_cool(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        obj = progress.holding
        if obj is None:
            return
        fridge = C.Fridge
        plan.think(
            f"Cooling means the {fridge.value}: open it, put the {obj.value} in, close it, "
            "wait, open it, take it back and close it."
        )
        said = step.verbs
        self._through(
            plan,
            progress,
            step,
            obj,
            fridge,
            put_said=Verb.PUT in said or Verb.COOL in said,
            switch_said=None,
        )

    @staticmethod
    def _through(
        plan: _Plan,
        progress: Progress,
        step: ParsedStep,
        obj: ObjectClass,
        appliance: ObjectClass,
        *,
        put_said: bool,
        switch_said: bool | None,
    ) -> None:
        """ALFRED's expert heats and cools alike: open, put in, close, (switch on and off
        when ``switch_said`` is not None), open, take it back, close."""
        said = step.verbs
        if progress.is_closed(appliance):
            plan.add(Action.OPEN, appliance, stated=Verb.OPEN in said)
        plan.add(Action.PUT, obj, appliance, stated=put_said)
        plan.add(Action.CLOSE, appliance, stated=Verb.CLOSE in said)
        if switch_said is not None:
            plan.add(Action.TOGGLE_ON, appliance, stated=switch_said)
            plan.add(Action.TOGGLE_OFF, appliance, stated=Verb.TOGGLE_OFF in said)
        plan.add(Action.OPEN, appliance, stated=False)
        plan.add(Action.PICKUP, obj, stated=Verb.PICKUP in said, cell=_cell(plan.scene, appliance))
        plan.add(Action.CLOSE, appliance, stated=False)

    def _do_clean(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        obj = progress.holding
        if obj is None:
            return
        basin = C.SinkBasin
        if progress.at in (C.BathtubBasin, C.SinkBasin):
            basin = progress.at
        plan.think(
            f"Cleaning means the {basin.value} with the faucet: put the {obj.value} in, "
            "run the water, stop it, take it back."
        )
        self._wash(plan, step, obj, basin)

    @staticmethod
    def _wash(plan: _Plan, step: ParsedStep, obj: ObjectClass, basin: ObjectClass) -> None:
        """ALFRED's expert cleans in a basin: put in, faucet on and off, take it back."""
        said = step.verbs
        plan.add(Action.PUT, obj, basin, stated=Verb.PUT in said)
        plan.add(Action.TOGGLE_ON, C.Faucet, stated=Verb.TOGGLE_ON in said or Verb.CLEAN in said)
        plan.add(Action.TOGGLE_OFF, C.Faucet, stated=Verb.TOGGLE_OFF in said)
        plan.add(Action.PICKUP, obj, stated=Verb.PICKUP in said, cell=_cell(plan.scene, basin))

    def _do_slice(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        obj = self._target(plan, step, progress, goal, slicing=True)
        if obj is None or not has(obj, Cap.SLICEABLE):
            plan.think("Nothing sliceable is named.")
            return
        held = progress.holding
        if held is None or not has(held, Cap.KNIFE):
            knife = plan.scene.resolve((C.Knife, C.ButterKnife))
            plan.think(f"Slicing needs a knife in hand: I take the {knife.value} first.")
            plan.add(Action.PICKUP, knife, stated=False)
        at = progress.at
        # ALFRED goes to the food itself before slicing, even when it is in the fridge.
        box = self._hidden_in(plan, obj, progress, step, slicing=True)
        if box is not None:
            plan.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs)
        plan.add(Action.SLICE, obj, stated=True, near=at)
        if box is not None:
            plan.add(Action.CLOSE, box, stated=False)

    def _do_toggle_on(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        toggles = [c for c in step.classes() if has(c, Cap.TOGGLE)]
        if progress.at is not None and has(progress.at, Cap.TOGGLE):
            target = progress.at
        elif toggles:
            target = plan.scene.resolve(tuple(toggles))
        else:
            target = plan.scene.resolve((C.DeskLamp, C.FloorLamp))
        plan.think(f"I switch on the {_fmt(plan.scene, target)}.")
        plan.add(Action.TOGGLE_ON, target, stated=True)

    def _do_toggle_off(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        toggles = [c for c in step.classes() if has(c, Cap.TOGGLE)]
        if not toggles:
            return
        at = progress.at
        target = at if at is not None and at in toggles else plan.scene.resolve(tuple(toggles))
        if has(target, Cap.LIGHT) and target not in progress.on_now:
            plan.think(
                f"The {target.value} was never switched on, so it is off: switching it means "
                "turning it on."
            )
            plan.add(Action.TOGGLE_ON, target, stated=False)
            return
        plan.add(Action.TOGGLE_OFF, target, stated=True)

    def _do_open(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        for m, cls in self._objects(plan, step, Cap.OPENABLE):
            self._say_synonym(plan, m, cls)
            plan.add(Action.OPEN, cls, stated=True)
            return

    def _do_close(
        self,
        plan: _Plan,
        step: ParsedStep,
        progress: Progress,
        goal: ParsedStep,
        nxt: ParsedStep | None,
    ) -> None:
        for _, cls in self._objects(plan, step, Cap.OPENABLE):
            plan.add(Action.CLOSE, cls, stated=True)
            return


class KnowledgeCompleter(InProcessCompleter):
    """The default completer; also the guard's fallback for LLM answers."""

    name = "knowledge"

    def __init__(self) -> None:
        self.reasoner = KnowledgeReasoner()

    def answer(self, request: CompleteRequest) -> CompleteResponse:
        start = time.perf_counter()
        chain, subgoals = self.reasoner.plan(request)
        return CompleteResponse(
            thought_chain=chain,
            subgoals=subgoals,
            backend=self.name,
            latency_ms=(time.perf_counter() - start) * 1000,
        )
