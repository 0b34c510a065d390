"""The hallucination guard: every LLM answer is parsed and checked before it is served.

Checks, in order, for each proposed sub-goal:
1. vocabulary: the action and object names must map to ``Action`` / ``ObjectClass``; a
   close miss is repaired ("refrigerator" -> Fridge, "pickup" -> PickupObject);
2. the world: the object must be observed, named by the person, or plausibly inside an
   observed closed container (else it is invented and dropped);
3. preconditions, simulated along the plan from the task progress: pick up only movable
   objects with empty hands, open only closed openables, put only what is held into a
   receptacle (a closed one is opened first), slice only food with a knife in hand.
What cannot be repaired is dropped, with the reason recorded. The caller falls back to the
knowledge backend when nothing valid remains.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Any

from thinkbot.client.schema import Action, CompleteRequest, ObjectClass, SubGoal
from thinkbot.models.completer.knowledge_base import NAMES, SLICED, Cap, has, likely_containers
from thinkbot.models.completer.parser import Verb, parse_step
from thinkbot.vocabulary import camel_words

_ACTION_NAMES: dict[str, Action] = {a.value.lower(): a for a in Action}
_ACTION_NAMES.update(
    {
        "goto": Action.GOTO,
        "go": Action.GOTO,
        "gotolocation": Action.GOTO,
        "navigate": Action.GOTO,
        "walk": Action.GOTO,
        "pickup": Action.PICKUP,
        "pick": Action.PICKUP,
        "take": Action.PICKUP,
        "grab": Action.PICKUP,
        "put": Action.PUT,
        "place": Action.PUT,
        "open": Action.OPEN,
        "close": Action.CLOSE,
        "toggleon": Action.TOGGLE_ON,
        "turnon": Action.TOGGLE_ON,
        "switchon": Action.TOGGLE_ON,
        "toggleoff": Action.TOGGLE_OFF,
        "turnoff": Action.TOGGLE_OFF,
        "switchoff": Action.TOGGLE_OFF,
        "slice": Action.SLICE,
        "cut": Action.SLICE,
    }
)
_CLASS_NAMES: dict[str, ObjectClass] = {c.value.lower(): c for c in ObjectClass}


class AnswerError(ValueError):
    """The LLM's text is not the JSON answer the prompt asked for."""


@dataclass(frozen=True, slots=True)
class RawAnswer:
    thought_chain: str
    items: list[dict[str, Any]]


def parse_answer(text: str) -> RawAnswer:
    """The JSON object in ``text`` (code fences and chatter around it are tolerated)."""
    start, end = text.find("{"), text.rfind("}")
    if start < 0 or end <= start:
        raise AnswerError(f"no JSON object in the answer: {text[:80]!r}")
    try:
        data = json.loads(text[start : end + 1])
    except json.JSONDecodeError as exc:
        raise AnswerError(f"invalid JSON in the answer ({exc.msg} at {exc.pos})") from exc
    if not isinstance(data, dict):
        raise AnswerError("the answer is not a JSON object")
    items = data.get("subgoals")
    if not isinstance(items, list):
        raise AnswerError("the answer has no 'subgoals' list")
    chain = data.get("thought_chain", "")
    return RawAnswer(
        thought_chain=chain if isinstance(chain, str) else json.dumps(chain),
        items=[i if isinstance(i, dict) else _item(i) for i in items if isinstance(i, dict | str)],
    )


def _item(text: str) -> dict[str, Any]:
    """ "PutObject Mug in Fridge" -> the dict form (the short form the prompt asks for)."""
    head, _, receptacle = text.strip().partition(" in ")
    action, _, obj = head.strip().partition(" ")
    out: dict[str, Any] = {"action": action, "object": obj.strip()}
    if receptacle.strip():
        out["receptacle"] = receptacle.strip()
    return out


def _norm(name: Any) -> str:
    return re.sub(r"[^a-z ]", "", str(name).lower()).strip()


def _action(name: Any) -> tuple[Action | None, bool]:
    """(action, repaired) for an LLM's action name; (None, False) when unknown."""
    if isinstance(name, str) and name in Action._value2member_map_:
        return Action(name), False
    key = _norm(name).replace(" ", "")
    found = _ACTION_NAMES.get(key) or _ACTION_NAMES.get(key.removesuffix("object"))
    return found, found is not None


def _object(name: Any) -> tuple[ObjectClass | None, bool]:
    """(class, repaired) for an LLM's object name, through the synonym table."""
    if isinstance(name, str) and name in ObjectClass._value2member_map_:
        return ObjectClass(name), False
    spaced = _norm(camel_words(str(name)))
    found = _CLASS_NAMES.get(spaced.replace(" ", ""))
    if found is None and spaced in NAMES:
        found = NAMES[spaced][0]
    return found, found is not None


@dataclass(slots=True)
class _World:
    """What the plan has done so far: simulated along the checked sub-goals."""

    holding: ObjectClass | None
    open_now: set[ObjectClass]
    observed: set[ObjectClass]
    named: set[ObjectClass]
    sliced: set[ObjectClass] = field(default_factory=set)

    def plausible(self, cls: ObjectClass) -> bool:
        if cls in self.observed or cls in self.named or cls is self.holding:
            return True
        whole = next((w for w, piece in SLICED.items() if piece is cls), None)
        if whole is not None and (whole in self.sliced or whole in self.observed):
            return True
        if cls is ObjectClass.Faucet:
            return bool({ObjectClass.SinkBasin, ObjectClass.Sink} & self.observed)
        # Only movable things hide inside containers; a Toilet nobody saw is invented.
        return has(cls, Cap.PICKUP) and any(c in self.observed for c in likely_containers(cls))


@dataclass(slots=True)
class GuardResult:
    subgoals: list[SubGoal]
    problems: list[str]
    repairs: list[str]


def check(request: CompleteRequest, answer: RawAnswer) -> GuardResult:
    """The valid, repaired sub-goals of ``answer`` for ``request``, and what was wrong."""
    from thinkbot.models.completer.reasoner.progress import Progress  # one progress reader

    progress = Progress.of(request.completed)
    steps = request.instructions or [request.task]
    named: set[ObjectClass] = set()
    for text in [request.task, *steps]:
        named.update(parse_step(text).classes())
    world = _World(
        holding=progress.holding,
        open_now=set(progress.open_now),
        observed={o.object for o in request.observed},
        named=named,
        sliced=set(progress.sliced),
    )
    out: list[SubGoal] = []
    problems: list[str] = []
    repairs: list[str] = []
    for n, item in enumerate(answer.items):
        where = f"sub-goal {n + 1}"
        action, fixed_a = _action(item.get("action"))
        obj, fixed_o = _object(item.get("object"))
        if action is None:
            problems.append(f"{where}: unknown action {item.get('action')!r}")
            continue
        if obj is None:
            problems.append(f"{where}: unknown object {item.get('object')!r}")
            continue
        if fixed_a or fixed_o:
            repairs.append(f"{where}: {item.get('action')} {item.get('object')} -> {action} {obj}")
        receptacle = None
        if item.get("receptacle") not in (None, ""):
            receptacle, _ = _object(item.get("receptacle"))
            if receptacle is None:
                problems.append(f"{where}: unknown receptacle {item.get('receptacle')!r}")
                continue
        if not world.plausible(obj):
            problems.append(f"{where}: {obj.value} is neither observed nor plausibly hidden")
            continue
        out.extend(_apply(action, obj, receptacle, world, where, problems, repairs))
    stated = parse_step(steps[min(request.current_step, len(steps) - 1)]).verbs
    for sg in out:
        sg.recovered = not (_STATED_BY[sg.action] & stated)
    return GuardResult(subgoals=out, problems=problems, repairs=repairs)


_STATED_BY: dict[Action, frozenset[Verb]] = {
    Action.GOTO: frozenset({Verb.GOTO, Verb.CARRY}),
    Action.PICKUP: frozenset({Verb.PICKUP}),
    Action.PUT: frozenset({Verb.PUT, Verb.COOL}),
    Action.OPEN: frozenset({Verb.OPEN}),
    Action.CLOSE: frozenset({Verb.CLOSE}),
    Action.TOGGLE_ON: frozenset({Verb.TOGGLE_ON, Verb.HEAT, Verb.CLEAN}),
    Action.TOGGLE_OFF: frozenset({Verb.TOGGLE_OFF}),
    Action.SLICE: frozenset({Verb.SLICE}),
}
"""Which of the person's verbs state each action (the rest is recovered)."""


def _sg(action: Action, obj: ObjectClass, receptacle: ObjectClass | None = None) -> SubGoal:
    return SubGoal(action=action, object=obj, receptacle=receptacle, recovered=True)


def _apply(
    action: Action,
    obj: ObjectClass,
    receptacle: ObjectClass | None,
    world: _World,
    where: str,
    problems: list[str],
    repairs: list[str],
) -> list[SubGoal]:
    """Checks one sub-goal's preconditions and updates ``world``; [] when it is dropped."""
    if action is Action.GOTO:
        return [_sg(action, obj)]
    if action in (Action.OPEN, Action.CLOSE):
        if not (has(obj, Cap.OPENABLE) or has(obj, Cap.LID)):
            problems.append(f"{where}: {obj.value} cannot be opened or closed")
            return []
        if action is Action.OPEN:
            if obj in world.open_now:
                problems.append(f"{where}: {obj.value} is already open")
                return []
            world.open_now.add(obj)
        else:
            if obj not in world.open_now and not has(obj, Cap.STARTS_OPEN):
                problems.append(f"{where}: {obj.value} is not open")
                return []
            world.open_now.discard(obj)
        return [_sg(action, obj)]
    if action is Action.PICKUP:
        if not has(obj, Cap.PICKUP):
            problems.append(f"{where}: {obj.value} cannot be picked up")
            return []
        if world.holding is not None:
            problems.append(f"{where}: hands are full ({world.holding.value})")
            return []
        world.holding = obj
        return [_sg(action, obj)]
    if action is Action.PUT:
        if world.holding is None:
            problems.append(f"{where}: nothing is held to put down")
            return []
        held = world.holding
        if receptacle is None and has(obj, Cap.RECEPTACLE) and obj is not held:
            receptacle, obj = obj, held
            repairs.append(f"{where}: PutObject {receptacle.value} -> put the {held.value} there")
        if obj is not held:
            repairs.append(f"{where}: put the {held.value} (held), not the {obj.value}")
            obj = held
        if receptacle is None or not has(receptacle, Cap.RECEPTACLE):
            name = receptacle.value if receptacle else "nothing"
            problems.append(f"{where}: {name} is not a receptacle")
            return []
        added: list[SubGoal] = []
        if has(receptacle, Cap.OPENABLE) and receptacle not in world.open_now:
            repairs.append(f"{where}: opened the closed {receptacle.value} first")
            world.open_now.add(receptacle)
            added.append(_sg(Action.OPEN, receptacle))
        world.holding = None
        return [*added, _sg(action, obj, receptacle)]
    if action in (Action.TOGGLE_ON, Action.TOGGLE_OFF):
        if not has(obj, Cap.TOGGLE):
            problems.append(f"{where}: {obj.value} cannot be switched")
            return []
        return [_sg(action, obj)]
    if action is Action.SLICE:
        if not has(obj, Cap.SLICEABLE):
            problems.append(f"{where}: {obj.value} cannot be sliced")
            return []
        if world.holding is None or not has(world.holding, Cap.KNIFE):
            problems.append(f"{where}: slicing the {obj.value} needs a knife in hand")
            return []
        world.sliced.add(obj)
        return [_sg(action, obj)]
    raise ValueError(f"unhandled action {action}")  # every Action is handled above


def unchecked(answer: RawAnswer) -> list[SubGoal]:
    """The answer taken as is (guard off): only names that are exactly in the vocabulary."""
    out = []
    for item in answer.items:
        a, o, r = (str(item.get(k)) for k in ("action", "object", "receptacle"))
        if a in Action._value2member_map_ and o in ObjectClass._value2member_map_:
            rec = ObjectClass(r) if r in ObjectClass._value2member_map_ else None
            out.append(SubGoal(action=Action(a), object=ObjectClass(o), receptacle=rec))
    return out
