"""Snapshot of the one prompt every LLM backend sends (the paper's Figure 3)."""

from __future__ import annotations

import hashlib
import json

from thinkbot.client.schema import Action, CompleteRequest
from thinkbot.models.completer.prompt import (
    SYSTEM_PROMPT,
    agent_message,
    build_messages,
    response_schema,
)

REQUEST = CompleteRequest(
    task="Put a chilled mug on the table.",
    instructions=[
        "Walk to the fridge.",
        "Take the mug.",
        "Go to the table.",
        "Put the mug on the table.",
    ],
    current_step=1,
    completed=[{"action": "GotoLocation", "object": "Fridge"}],
    observed=[
        {"object": "Fridge", "x": 12, "y": 3},
        {"object": "DiningTable", "x": 4, "y": 8},
        {"object": "Cabinet", "x": 5, "y": 2},
        {"object": "Cabinet", "x": 2, "y": 2},
    ],
    room="kitchen",
)

AGENT_MESSAGE = """\
Task: Put a chilled mug on the table.
Instructions:
1. Walk to the fridge.
2. Take the mug.
3. Go to the table.
4. Put the mug on the table.
Room: kitchen
Observed objects:
- Cabinet: (2, 2), (5, 2)
- DiningTable: (4, 8)
- Fridge: (12, 3)
Task progress: GotoLocation Fridge
Current step: 2. Take the mug. (holding: nothing)
Recover the sub-goals of the current step. Answer with JSON only."""

# Changing the system prompt changes every LLM answer: update this digest on purpose only,
# and re-run the openai benchmark.
SYSTEM_SHA256 = "fc863f9743587493efbf6791ebfba973acc630e16e73ed4f8502b9149a4fe16c"


def test_agent_message_snapshot() -> None:
    assert agent_message(REQUEST) == AGENT_MESSAGE


def test_system_message_snapshot_and_content() -> None:
    assert hashlib.sha256(SYSTEM_PROMPT.encode()).hexdigest() == SYSTEM_SHA256
    # Figure 3's parts: the role, the message definition, the actions, the response format.
    assert SYSTEM_PROMPT.startswith("You are the instruction completer of a household robot.")
    assert "The agent message holds" in SYSTEM_PROMPT
    for action in Action:
        assert action.value in SYSTEM_PROMPT
    assert '"thought_chain"' in SYSTEM_PROMPT and '"subgoals"' in SYSTEM_PROMPT


def test_messages_and_schema() -> None:
    messages = build_messages(REQUEST)
    assert [m["role"] for m in messages] == ["system", "user"]
    assert messages[1]["content"] == AGENT_MESSAGE
    schema = response_schema()
    assert schema["required"] == ["subgoals"]
    pattern = schema["properties"]["subgoals"]["items"]["pattern"]
    for action in Action:
        assert action.value in pattern
    json.dumps(schema)  # serialisable for response_format


def test_no_progress_and_no_observations_are_said() -> None:
    text = agent_message(CompleteRequest(task="Get a mug."))
    assert "Task progress: nothing yet" in text
    assert "Observed objects: none" in text
    assert "Current step: 1. Get a mug. (holding: nothing)" in text
