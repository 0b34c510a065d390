"""The one prompt every LLM backend sends (the paper's Figure 3).

System message: the role, what the agent message holds, the primitive actions with their
preconditions, and the response format (a thought chain, then the sub-goals, as JSON).
Agent message: the human instruction with its neighbouring steps and the current one
marked, the task progress, and the observed objects with their map cells.
"""

from __future__ import annotations

from typing import Any, Final

from thinkbot.client.schema import Action, CompleteRequest

_MAX_OBSERVED_CLASSES = 60  # keeps the prompt inside a small model's context window

SYSTEM_PROMPT: Final[str] = """\
You are the instruction completer of a household robot. A person gave the robot a task and \
step-by-step instructions, but people leave steps out: they say "take a mug" when the mug \
is inside a closed cabinet. Your job is to recover the missing sub-goals of the current step.

The agent message holds: the task; the instructions, with the current step marked ">>"; \
the task progress (sub-goals already done, in order); and the observed objects with their \
map cells as (x, y), x = column, y = row.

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
closed receptacle. Answer with JSON only, in this format:
{"thought_chain": "<your reasoning, step by step>", "subgoals": [{"action": "OpenObject", \
"object": "Fridge"}, {"action": "PutObject", "object": "Mug", "receptacle": "Fridge"}]}"""


def agent_message(request: CompleteRequest) -> str:
    """The agent message for ``request``; deterministic (sorted observed objects)."""
    steps = request.instructions or [request.task]
    current = min(request.current_step, len(steps) - 1)
    lines = [f"Task: {request.task.strip()}", "Instructions:"]
    for i, step in enumerate(steps):
        mark = ">>" if i == current else "  "
        lines.append(f"{mark} {i + 1}. {step.strip()}")
    lines.append(f"Current step: {current + 1}. {steps[current].strip()}")
    if request.completed:
        done = "; ".join(
            f"{sg.action.value} {sg.object.value}"
            + (f" in {sg.receptacle.value}" if sg.receptacle is not None else "")
            for sg in request.completed
        )
    else:
        done = "nothing yet"
    lines.append(f"Task progress: {done}")
    if request.room is not None:
        lines.append(f"Room: {request.room.value.replace('_', ' ')}")
    cells: dict[str, list[str]] = {}
    for o in sorted(request.observed, key=lambda o: (o.object.value, o.y, o.x)):
        cells.setdefault(o.object.value, []).append(f"({o.x}, {o.y})")
    lines.append("Observed objects:" if cells else "Observed objects: none")
    for name in list(cells)[:_MAX_OBSERVED_CLASSES]:
        lines.append(f"- {name}: {', '.join(cells[name][:4])}")
    lines.append("Recover the sub-goals of the current step. Answer with JSON only.")
    return "\n".join(lines)


def build_messages(request: CompleteRequest) -> list[dict[str, str]]:
    """Chat messages for an OpenAI-compatible endpoint or a chat template."""
    return [
        {"role": "system", "content": SYSTEM_PROMPT},
        {"role": "user", "content": agent_message(request)},
    ]


def response_schema() -> dict[str, Any]:
    """JSON schema of the answer; constrained decoders (llama.cpp) follow it exactly."""
    return {
        "type": "object",
        "properties": {
            "thought_chain": {"type": "string"},
            "subgoals": {
                "type": "array",
                "maxItems": 12,
                "items": {
                    "type": "object",
                    "properties": {
                        "action": {"type": "string", "enum": [a.value for a in Action]},
                        # Free strings, not a 120-name enum: a grammar that large makes
                        # llama.cpp's constrained sampling crawl on a CPU, and the guard
                        # checks (and repairs) every name anyway.
                        "object": {"type": "string", "maxLength": 40},
                        "receptacle": {"type": "string", "maxLength": 40},
                    },
                    "required": ["action", "object"],
                },
            },
        },
        "required": ["thought_chain", "subgoals"],
    }
