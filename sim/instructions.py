"""ALFRED-like instructions written from the expert plan: a goal text and one step per high action.

As ALFRED's annotators do, a step folds the navigation into a sentence ("Turn around and walk to
the fridge."), names things with everyday synonyms, and never says open or close. When the object
to fetch is still inside a closed container, the steps name the object, not the container, so the
agent has to infer where to look: that is the hard case ThinkBot's completer and localizer target.
"""

from __future__ import annotations

import random
import re
import string
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

from thinkbot.sim.expert import ExpertPlan, HighAction
from thinkbot.sim.tasks import TaskSpec
from thinkbot.sim.world import HEADING_DELTA, State
from thinkbot.vocabulary import written_names

_INSIDE = frozenset(
    {"Fridge", "Microwave", "Cabinet", "Drawer", "SinkBasin", "GarbageCan", "Safe", "Box"}
    | {"Bowl", "Pot", "Mug", "Cup", "BathtubBasin"}
)

# Words that must never appear: ALFRED's annotators leave Open/Close implicit.
FORBIDDEN = re.compile(r"\b(open|opens|opened|opening|close|closes|closed|closing|shut)\b", re.I)


class InstructionMode(StrEnum):
    """How much the steps say.

    ``full``: as ALFRED's annotators write, a step names its transformation ("chill the
    apple in the fridge"). ``goal-only``: the steps say only where to go and what to take,
    put or use ("put the apple in the fridge"); the states the goal needs (hot, cold,
    clean, sliced, looked at in the light) are said only in the task sentence, so the
    agent has to read every step against the goal.
    """

    FULL = "full"
    GOAL_ONLY = "goal-only"


@dataclass(frozen=True)
class Annotation:
    goal: str
    steps: list[str]


def name(cls: str, rng: random.Random) -> str:
    """An everyday name for a class, drawn from its synonyms."""
    options = written_names(cls)
    return options[rng.randrange(len(options))]


def _prep(cls: str) -> str:
    return "in" if cls in _INSIDE else "on"


def _obj(cls: str, sliced: bool, rng: random.Random) -> str:
    if not sliced:
        return name(cls, rng)
    n = written_names(cls)[0]  # "slice of bread", not "slice of loaf of bread"
    return rng.choice((f"slice of {n}", f"{n} slice", f"sliced {n}"))


def _plural(text: str) -> str:
    # "set of keys" -> "sets of keys": the head noun takes the plural, before any ending
    # rule sees the "s" of "keys".
    if text.startswith(("slice of ", "set of ", "bottle of ", "bar of ", "box of ", "head of ")):
        head, _, rest = text.partition(" of ")
        return f"{_plural(head)} of {rest}"
    if text.endswith("keys"):
        return text  # already plural
    if text.endswith(("s", "sh", "ch", "x")):
        return text + "es"
    if text.endswith("y") and text[-2:-1] not in "aeiou":
        return text[:-1] + "ies"
    return text + "s"


def _a(text: str) -> str:
    return ("an " if text[:1].lower() in "aeiou" else "a ") + text


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _turn(state: State, target_id: str) -> str:
    """How the target lies from the agent's pose: a turn phrase in ALFRED's style."""
    cells = state.cells_of(target_id)
    if not cells:
        return ""
    ax, ay = state.agent.x, state.agent.y
    tx, ty = min(cells, key=lambda c: (c[0] - ax) ** 2 + (c[1] - ay) ** 2)
    fx, fy = HEADING_DELTA[state.agent.heading]
    ahead = (tx - ax) * fx + (ty - ay) * fy
    right = (tx - ax) * -fy + (ty - ay) * fx  # heading N: right is +x
    if ahead >= abs(right):
        return ""
    if -ahead >= abs(right):
        return "turn around"
    return "turn right" if right > 0 else "turn left"


def _goto(
    state: State, h: HighAction, nxt: HighAction | None, task: TaskSpec, rng: random.Random
) -> str:
    turn = _turn(state, h.target_id or "")
    # What the agent goes there for: the thing to take, or the movable receptacle to fill.
    focus: str | None = None
    if nxt is not None and nxt.action == "PickupObject":
        focus = nxt.target_id
    elif nxt is not None and nxt.action == "PutObject" and nxt.receptacle_id != h.target_id:
        focus = nxt.receptacle_id
    if focus is not None and state.hidden(focus):
        fcls = state.obj(focus).cls
        sliced = task.object_sliced and fcls == task.object_target
        what = _a(_obj(fcls, sliced, rng))
        tail = rng.choice((f"look for {what}", f"go find {what}", f"search for {what}"))
    else:
        place = name(h.target_cls, rng)
        verb = rng.choice(("walk to", "go to", "head to", "move to", "walk over to"))
        tail = f"{verb} the {place}"
        if not turn and rng.random() < 0.5:
            tail = f"walk straight ahead to the {place}"
    return _cap(f"{turn} and {tail}." if turn else f"{tail}.")


class _English(string.Formatter):
    """``str.format`` with two specs of English: ``{x:a}`` puts "a" or "an" before ``x``,
    ``{x:pl}`` makes ``x`` plural. The phrase tables say "{obj:a}" where the code would
    call ``_a(obj)``, so a sentence reads as written."""

    def format_field(self, value: object, format_spec: str) -> str:
        if format_spec == "a":
            return _a(str(value))
        if format_spec == "pl":
            return _plural(str(value))
        return str(super().format_field(value, format_spec))


_ENGLISH = _English()

# Stand-ins for a class a phrasing names that comes from the step or the task, not the table.
_TARGET = "<the step's target>"
_TASK_OBJECT = "<the task's object>"
_TOGGLE_TARGET = "<the task's lamp>"
_MRECEP = "<the task's movable receptacle>"


@dataclass(frozen=True)
class _Phrasing:
    """One way a step or a goal is written: the sentences to draw from and what they name
    besides the object, as ``(field, class)`` pairs (a class name or a stand-in above).

    The names are drawn in the order given, then the sentence: that order is part of what a
    seed writes, so reordering a phrasing's names changes every annotation after it.
    """

    sentences: tuple[str, ...]
    names: tuple[tuple[str, str], ...] = ()

    def write(
        self, rng: random.Random, classes: Mapping[str, str] | None = None, **fields: str
    ) -> str:
        """A sentence, capitalized, with ``fields`` and a drawn name for each of ``names``
        (``classes`` resolves the stand-ins)."""
        resolved = classes or {}
        named = {field: name(resolved.get(cls, cls), rng) for field, cls in self.names}
        return _cap(_ENGLISH.format(rng.choice(self.sentences), **fields, **named))


# Picking up and putting down read the same in both modes.
_PICKUP = _Phrasing(("pick up the {obj}.", "take the {obj}.", "grab {obj:a}."))
_PICKUP_FROM = _Phrasing(
    (
        "pick up the {obj} {frm} the {rec}.",
        "take the {obj} {frm} the {rec}.",
        "grab the {obj} {frm} the {rec}.",
    )
)
_PUT = _Phrasing(
    (
        "put the {obj} {prep} the {rec}.",
        "place the {obj} {prep} the {rec}.",
        "set the {obj} down {prep} the {rec}.",
        "leave the {obj} {prep} the {rec}.",
    )
)
# Goal-only: heating, cooling and cleaning are only a put into the appliance.
_PUT_INTO = (
    "put the {obj} in the {where}.",
    "place the {obj} inside the {where}.",
    "set the {obj} in the {where}.",
)

# The transformation steps, each in both modes: ``full`` names the transformation as ALFRED's
# annotators do; ``goal-only`` names only the put, the tool or the place (InstructionMode).
_TRANSFORMATIONS: dict[str, dict[InstructionMode, _Phrasing]] = {
    "HeatObject": {
        InstructionMode.FULL: _Phrasing(
            (
                "heat the {obj} in the {oven}.",
                "warm the {obj} up in the {oven}, then take it out.",
                "cook the {obj} in the {oven} and take it back.",
            ),
            (("oven", "Microwave"),),
        ),
        InstructionMode.GOAL_ONLY: _Phrasing(_PUT_INTO, (("where", "Microwave"),)),
    },
    "CoolObject": {
        InstructionMode.FULL: _Phrasing(
            (
                "chill the {obj} in the {fridge}.",
                "cool the {obj} in the {fridge}, then take it out.",
                "put the {obj} in the {fridge} to cool it and take it back.",
            ),
            (("fridge", "Fridge"),),
        ),
        InstructionMode.GOAL_ONLY: _Phrasing(_PUT_INTO, (("where", "Fridge"),)),
    },
    "CleanObject": {
        InstructionMode.FULL: _Phrasing(
            (
                "rinse the {obj} in the {sink}.",
                "wash the {obj} off in the {sink}.",
                "clean the {obj} under the {faucet} and take it back.",
            ),
            (("sink", "SinkBasin"), ("faucet", "Faucet")),
        ),
        InstructionMode.GOAL_ONLY: _Phrasing(_PUT_INTO, (("where", "SinkBasin"),)),
    },
    "SliceObject": {
        InstructionMode.FULL: _Phrasing(
            (
                "slice the {obj} with the {knife}.",
                "cut the {obj} into slices.",
                "use the {knife} to slice the {obj}.",
            ),
            (("knife", "Knife"),),
        ),
        InstructionMode.GOAL_ONLY: _Phrasing(
            ("use the {knife} on the {obj}.", "use the {knife} on the {obj} where it lies."),
            (("knife", "Knife"),),
        ),
    },
    "ToggleObject": {
        InstructionMode.FULL: _Phrasing(
            ("turn on the {lamp}.", "switch the {lamp} on.", "turn the {lamp} on."),
            (("lamp", _TARGET),),
        ),
        InstructionMode.GOAL_ONLY: _Phrasing(
            ("hold the {held} up to the {lamp}.", "stand with the {held} at the {lamp}."),
            (("lamp", _TARGET), ("held", _TASK_OBJECT)),
        ),
    },
}


def _step(
    state: State,
    h: HighAction,
    nxt: HighAction | None,
    task: TaskSpec,
    rng: random.Random,
    mode: InstructionMode = InstructionMode.FULL,
) -> str | None:
    sliced = (
        task.object_sliced
        and h.target_cls == task.object_target
        and any(o.cls == task.object_target and o.is_sliced for o in state.objects)
    )
    if h.action == "GotoLocation":
        return _goto(state, h, nxt, task, rng)
    if h.action == "NoOp":
        return None
    obj = _obj(h.target_cls, sliced, rng)
    transformation = _TRANSFORMATIONS.get(h.action)
    classes = {_TARGET: h.target_cls, _TASK_OBJECT: task.object_target}
    if transformation is not None and mode is InstructionMode.GOAL_ONLY:
        return transformation[mode].write(rng, classes, obj=obj)
    # Drawn for every step written in full, even one whose sentence has no receptacle.
    rec = name(h.receptacle_cls, rng) if h.receptacle_cls else ""
    if h.action == "PickupObject":
        hidden = h.target_id is not None and state.hidden(h.target_id)
        if hidden or not rec or rng.random() < 0.25:
            return _PICKUP.write(rng, obj=obj)
        frm = "from" if h.receptacle_cls in _INSIDE else rng.choice(("from", "off"))
        return _PICKUP_FROM.write(rng, obj=obj, frm=frm, rec=rec)
    if h.action == "PutObject":
        return _PUT.write(rng, obj=obj, prep=_prep(h.receptacle_cls or ""), rec=rec)
    if transformation is not None:
        return transformation[InstructionMode.FULL].write(rng, classes, obj=obj)
    raise ValueError(f"no template for high action {h.action!r}")


# The task sentence of each task type; ``{o}`` is the object, ``{p}`` the place it goes, ``{pr}``
# "in" or "on" as the place takes it.
_GOALS: dict[str, _Phrasing] = {
    "pick_and_place_simple": _Phrasing(
        (
            "put {o:a} {pr} the {p}.",
            "place the {o} {pr} the {p}.",
            "move {o:a} to the {p}.",
            "take the {o} and put it {pr} the {p}.",
        )
    ),
    "look_at_obj_in_light": _Phrasing(
        (
            "examine {o:a} under the light of the {lamp}.",
            "look at the {o} by the {lamp}.",
            "pick up the {o} and turn on the {lamp}.",
            "hold the {o} under the {lamp}.",
        ),
        (("lamp", _TOGGLE_TARGET),),
    ),
    "pick_clean_then_place_in_recep": _Phrasing(
        (
            "put a clean {o} {pr} the {p}.",
            "rinse {o:a} and place it {pr} the {p}.",
            "wash the {o}, then put it {pr} the {p}.",
        )
    ),
    "pick_heat_then_place_in_recep": _Phrasing(
        (
            "put a heated {o} {pr} the {p}.",
            "warm up {o:a} and put it {pr} the {p}.",
            "put a hot {o} {pr} the {p}.",
        )
    ),
    "pick_cool_then_place_in_recep": _Phrasing(
        (
            "put a chilled {o} {pr} the {p}.",
            "cool {o:a} and put it {pr} the {p}.",
            "place a cold {o} {pr} the {p}.",
        )
    ),
    "pick_two_obj_and_place": _Phrasing(
        (
            "put two {o:pl} {pr} the {p}.",
            "place a pair of {o:pl} {pr} the {p}.",
            "move two {o:pl} to the {p}.",
        )
    ),
    "pick_and_place_with_movable_recep": _Phrasing(
        (
            "put {m:a} with {o:a} in it {pr} the {p}.",
            "place the {o} in {m:a} and move it to the {p}.",
            "carry {o:a} in {m:a} to the {p}.",
        ),
        (("m", _MRECEP),),
    ),
}


def goal_text(task: TaskSpec, rng: random.Random) -> str:
    o = _obj(task.object_target, task.object_sliced, rng)
    p = name(task.parent_target, rng) if task.parent_target else ""
    classes = {_TOGGLE_TARGET: task.toggle_target, _MRECEP: task.mrecep_target}
    return _GOALS[task.task_type].write(rng, classes, o=o, p=p, pr=_prep(task.parent_target))


def write_instructions(
    plan: ExpertPlan,
    task: TaskSpec,
    state: State,
    rng: random.Random,
    n: int = 3,
    mode: InstructionMode = InstructionMode.FULL,
) -> list[Annotation]:
    """``n`` paraphrased annotations: a goal and one step per high action except the final NoOp.

    ``state`` is the episode's initial state; the plan's per-high-action states give the pose
    and container states each step is written from.
    """
    if n < 1:
        raise ValueError("n must be at least 1")
    states = (
        plan.states if len(plan.states) >= len(plan.high_pddl) else [state] * len(plan.high_pddl)
    )
    out: list[Annotation] = []
    for _ in range(n):
        steps: list[str] = []
        for i, h in enumerate(plan.high_pddl):
            nxt = plan.high_pddl[i + 1] if i + 1 < len(plan.high_pddl) else None
            text = _step(states[i], h, nxt, task, rng, mode)
            if text is not None:
                steps.append(text)
        goal = goal_text(task, rng)
        for t in (goal, *steps):
            if FORBIDDEN.search(t):
                raise ValueError(f"instruction says open/close: {t!r}")
        out.append(Annotation(goal, steps))
    return out
