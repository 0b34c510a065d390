"""ALFRED-like instructions written from the expert plan: a goal text and one step per high action.

As ALFRED's annotators do, a step folds the navigation into a sentence ("Turn around and walk to
the fridge."), names things with everyday synonyms, and never says open or close. When the object
to fetch is still inside a closed container, the steps name the object, not the container, so the
agent has to infer where to look: that is the hard case ThinkBot's completer and localizer target.
"""

from __future__ import annotations

import random
import re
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


def _goal_only_step(h: HighAction, obj: str, task: TaskSpec, rng: random.Random) -> str | None:
    """A transformation step that names only the put, the tool or the place (goal-only
    mode), or ``None`` for the actions written as in the full mode."""
    appliance = {"HeatObject": "Microwave", "CoolObject": "Fridge", "CleanObject": "SinkBasin"}
    if h.action in appliance:
        where = name(appliance[h.action], rng)
        return _cap(
            rng.choice(
                (
                    f"put the {obj} in the {where}.",
                    f"place the {obj} inside the {where}.",
                    f"set the {obj} in the {where}.",
                )
            )
        )
    if h.action == "SliceObject":
        knife = name("Knife", rng)
        return _cap(
            rng.choice(
                (f"use the {knife} on the {obj}.", f"use the {knife} on the {obj} where it lies.")
            )
        )
    if h.action == "ToggleObject":
        lamp = name(h.target_cls, rng)
        held = name(task.object_target, rng)
        return _cap(
            rng.choice(
                (f"hold the {held} up to the {lamp}.", f"stand with the {held} at the {lamp}.")
            )
        )
    return None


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
    if mode is InstructionMode.GOAL_ONLY:
        sparse = _goal_only_step(h, obj, task, rng)
        if sparse is not None:
            return sparse
    rec = name(h.receptacle_cls, rng) if h.receptacle_cls else ""
    if h.action == "PickupObject":
        hidden = h.target_id is not None and state.hidden(h.target_id)
        if hidden or not rec or rng.random() < 0.25:
            return _cap(rng.choice((f"pick up the {obj}.", f"take the {obj}.", f"grab {_a(obj)}.")))
        frm = "from" if h.receptacle_cls in _INSIDE else rng.choice(("from", "off"))
        return _cap(
            rng.choice(
                (
                    f"pick up the {obj} {frm} the {rec}.",
                    f"take the {obj} {frm} the {rec}.",
                    f"grab the {obj} {frm} the {rec}.",
                )
            )
        )
    if h.action == "PutObject":
        p = _prep(h.receptacle_cls or "")
        return _cap(
            rng.choice(
                (
                    f"put the {obj} {p} the {rec}.",
                    f"place the {obj} {p} the {rec}.",
                    f"set the {obj} down {p} the {rec}.",
                    f"leave the {obj} {p} the {rec}.",
                )
            )
        )
    if h.action == "HeatObject":
        oven = name("Microwave", rng)
        return _cap(
            rng.choice(
                (
                    f"heat the {obj} in the {oven}.",
                    f"warm the {obj} up in the {oven}, then take it out.",
                    f"cook the {obj} in the {oven} and take it back.",
                )
            )
        )
    if h.action == "CoolObject":
        fridge = name("Fridge", rng)
        return _cap(
            rng.choice(
                (
                    f"chill the {obj} in the {fridge}.",
                    f"cool the {obj} in the {fridge}, then take it out.",
                    f"put the {obj} in the {fridge} to cool it and take it back.",
                )
            )
        )
    if h.action == "CleanObject":
        sink = name("SinkBasin", rng)
        return _cap(
            rng.choice(
                (
                    f"rinse the {obj} in the {sink}.",
                    f"wash the {obj} off in the {sink}.",
                    f"clean the {obj} under the {name('Faucet', rng)} and take it back.",
                )
            )
        )
    if h.action == "SliceObject":
        knife = name("Knife", rng)
        return _cap(
            rng.choice(
                (
                    f"slice the {obj} with the {knife}.",
                    f"cut the {obj} into slices.",
                    f"use the {knife} to slice the {obj}.",
                )
            )
        )
    if h.action == "ToggleObject":
        lamp = name(h.target_cls, rng)
        return _cap(
            rng.choice((f"turn on the {lamp}.", f"switch the {lamp} on.", f"turn the {lamp} on."))
        )
    raise ValueError(f"no template for high action {h.action!r}")


def goal_text(task: TaskSpec, rng: random.Random) -> str:
    o = _obj(task.object_target, task.object_sliced, rng)
    p = name(task.parent_target, rng) if task.parent_target else ""
    pr = _prep(task.parent_target)
    tt = task.task_type
    opts: tuple[str, ...]
    if tt == "pick_and_place_simple":
        opts = (
            f"put {_a(o)} {pr} the {p}.",
            f"place the {o} {pr} the {p}.",
            f"move {_a(o)} to the {p}.",
            f"take the {o} and put it {pr} the {p}.",
        )
    elif tt == "look_at_obj_in_light":
        lamp = name(task.toggle_target, rng)
        opts = (
            f"examine {_a(o)} under the light of the {lamp}.",
            f"look at the {o} by the {lamp}.",
            f"pick up the {o} and turn on the {lamp}.",
            f"hold the {o} under the {lamp}.",
        )
    elif tt == "pick_clean_then_place_in_recep":
        opts = (
            f"put a clean {o} {pr} the {p}.",
            f"rinse {_a(o)} and place it {pr} the {p}.",
            f"wash the {o}, then put it {pr} the {p}.",
        )
    elif tt == "pick_heat_then_place_in_recep":
        opts = (
            f"put a heated {o} {pr} the {p}.",
            f"warm up {_a(o)} and put it {pr} the {p}.",
            f"put a hot {o} {pr} the {p}.",
        )
    elif tt == "pick_cool_then_place_in_recep":
        opts = (
            f"put a chilled {o} {pr} the {p}.",
            f"cool {_a(o)} and put it {pr} the {p}.",
            f"place a cold {o} {pr} the {p}.",
        )
    elif tt == "pick_two_obj_and_place":
        os_ = _plural(o)
        opts = (
            f"put two {os_} {pr} the {p}.",
            f"place a pair of {os_} {pr} the {p}.",
            f"move two {os_} to the {p}.",
        )
    else:
        m = name(task.mrecep_target, rng)
        opts = (
            f"put {_a(m)} with {_a(o)} in it {pr} the {p}.",
            f"place the {o} in {_a(m)} and move it to the {p}.",
            f"carry {_a(o)} in {_a(m)} to the {p}.",
        )
    return _cap(rng.choice(opts))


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
