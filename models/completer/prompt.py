"""The prompt every LLM backend sends (the paper's Figure 3), ordered as a shared prefix.

System message: the role, what the agent message holds, the primitive actions with their
preconditions, and the response format. It never changes, so llama.cpp evaluates it once and
reuses its cache for every request. Agent message, from the most to the least stable part:
the task and its steps and the observed objects (the same for every step of an episode),
the task progress (it only grows), then the in-context examples retrieved for this step
(``retrieval``), then the current step and what is held. The current step is named only at the end,
so the steps of one episode share everything up to the examples.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, Final

from thinkbot.client.schema import Action, CompleteRequest, ObjectClass
from thinkbot.models.completer.retrieval import Example

_MAX_OBSERVED_CLASSES = 60  # keeps the prompt inside a small model's context window
# A small model's thought chain is one sentence; longer ones only cost generation time.
_MAX_CHAIN_CHARS = 120

SYSTEM_PROMPT: Final[str] = """\
You are the instruction completer of a household robot. A person gave the robot a task and \
step-by-step instructions, but people leave steps out: they say "take a mug" when the mug \
is inside a closed cabinet. Your job is to recover the missing sub-goals of the current step.

The agent message holds: the task; the instructions; the observed objects with their map \
cells as (x, y), x = column, y = row; the task progress (sub-goals already done, in \
order); sometimes examples of similar steps with their answers; and the current step with \
what the robot is holding.

Primitive actions and their preconditions:
- GotoLocation <object>: walk to an object or receptacle.
- OpenObject <receptacle>: only openable receptacles (Fridge, Cabinet, Drawer, Microwave, \
Safe, Laptop), only when closed. Things inside a closed receptacle are not observed.
- CloseObject <receptacle>: only when it is open; close what you opened after use.
- PickupObject <object>: only small movable objects, with empty hands; a closed container \
must be opened first. Receptacles like CounterTop or Fridge cannot be picked up.
- PutObject <object> in <receptacle>: only the object you hold; open a closed receptacle first.
- ToggleObjectOn / ToggleObjectOff <object>: lamps, the Microwave, the Faucet.
- SliceObject <object>: only food (Apple, Bread, Lettuce, Potato, Tomato), with a Knife held.
Heating is done in the Microwave (open, put, close, toggle on, toggle off, open, pick up, \
close); cooling in the Fridge; cleaning in the SinkBasin with the Faucet on and off.

Use only object names from the observed objects or objects that are probably inside a \
closed receptacle. When examples of similar steps are given, answer the current step the \
way they answer theirs, with the objects of the current step. Answer with JSON only: \
{"subgoals": ["<Action> <Object>"]}, where a put also names its receptacle after "in"; a \
"thought_chain" of one short sentence may follow the sub-goals."""


def subgoal_text(action: str, obj: str, receptacle: str | None) -> str:
    """One sub-goal as the LLM writes it: "PickupObject Mug", "PutObject Mug in Fridge".

    Five tokens where a JSON object takes fourteen: generation time is what a small model
    on a CPU pays for, and the grammar makes the short form as exact as the long one.
    """
    return f"{action} {obj}" + (f" in {receptacle}" if receptacle else "")


def example_answer(example: Example) -> str:
    """An example's answer as the LLM should write it."""
    return json.dumps({"subgoals": [subgoal_text(a, o, r) for a, o, r in example.subgoals]})


def _held(request: CompleteRequest) -> str:
    held = None
    for sg in request.completed:
        if sg.action is Action.PICKUP:
            held = sg.object.value
        elif sg.action is Action.PUT:
            held = None
    return held or "nothing"


def agent_message(
    request: CompleteRequest, examples: Sequence[Example] = (), stated: Sequence[str] = ()
) -> str:
    """The agent message for ``request``; deterministic (sorted observed objects).

    Episode-stable lines come first (task, steps, room, observed objects), then the task
    progress (it only grows along an episode), then the ``examples`` retrieved for this step,
    then the current step and what is held, and, when given, the sub-goals the step's words
    state as the parser reads them (``stated``, as ``subgoal_text`` writes them).
    """
    steps = request.instructions or [request.task]
    current = min(request.current_step, len(steps) - 1)
    lines = [f"Task: {request.task.strip()}", "Instructions:"]
    for i, step in enumerate(steps):
        lines.append(f"{i + 1}. {step.strip()}")
    if request.room is not None:
        lines.append(f"Room: {request.room.value.replace('_', ' ')}")
    cells: dict[str, list[str]] = {}
    for o in sorted(request.observed, key=lambda o: (o.object.value, o.y, o.x)):
        cells.setdefault(o.object.value, []).append(f"({o.x}, {o.y})")
    lines.append("Observed objects:" if cells else "Observed objects: none")
    for name in list(cells)[:_MAX_OBSERVED_CLASSES]:
        lines.append(f"- {name}: {', '.join(cells[name][:4])}")
    if request.completed:
        done = "; ".join(
            f"{sg.action.value} {sg.object.value}"
            + (f" in {sg.receptacle.value}" if sg.receptacle is not None else "")
            for sg in request.completed
        )
    else:
        done = "nothing yet"
    lines.append(f"Task progress: {done}")
    if examples:
        lines.append("Examples of similar steps from other tasks, with their answers:")
        for ex in examples:
            lines.append(f"Step: {ex.step} (holding: {ex.holding or 'nothing'})")
            lines.append(f"Answer: {example_answer(ex)}")
    lines.append(
        f"Current step: {current + 1}. {steps[current].strip()} (holding: {_held(request)})"
    )
    if stated:
        lines.append(
            f"The words of the current step state: {'; '.join(stated)}. Keep these and add "
            "only what the words leave out."
        )
    lines.append("Recover the sub-goals of the current step. Answer with JSON only.")
    return "\n".join(lines)


def build_messages(
    request: CompleteRequest, examples: Sequence[Example] = (), stated: Sequence[str] = ()
) -> list[dict[str, str]]:
    """Chat messages for an OpenAI-compatible endpoint or a chat template."""
    return [
        {"role": "system", "content": SYSTEM_PROMPT},
        {"role": "user", "content": agent_message(request, examples, stated)},
    ]


def response_schema() -> dict[str, Any]:
    """JSON schema of the answer; constrained decoders (llama.cpp) follow it exactly.

    Each sub-goal is "<Action> <Object>" or "PutObject <Object> in <Receptacle>" with names
    from the wire vocabulary (a pattern the server compiles into its grammar); the thought
    chain is optional and short. With the grammar consulted only when the model's own pick
    is not allowed (``llama_server``), the 143-name alternatives cost nothing when the model
    names a real class and force a real class when it does not.
    """
    names = "|".join(c.value for c in ObjectClass)
    actions = "|".join(a.value for a in Action)
    return {
        "type": "object",
        "properties": {
            "subgoals": {
                "type": "array",
                "minItems": 1,
                "maxItems": 12,
                "items": {"type": "string", "pattern": f"^({actions}) ({names})( in ({names}))?$"},
            },
            "thought_chain": {"type": "string", "maxLength": _MAX_CHAIN_CHARS},
        },
        "required": ["subgoals"],
    }
