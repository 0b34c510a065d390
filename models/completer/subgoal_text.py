"""The words a sub-goal is written in, shared by the backends that write their own."""

from __future__ import annotations

from typing import Final

from thinkbot.client.schema import Action, ObjectClass

_VERB_TEXT: Final[dict[Action, str]] = {
    Action.GOTO: "go to the",
    Action.PICKUP: "pick up the",
    Action.PUT: "put the",
    Action.OPEN: "open the",
    Action.CLOSE: "close the",
    Action.TOGGLE_ON: "turn on the",
    Action.TOGGLE_OFF: "turn off the",
    Action.SLICE: "slice the",
}


def subgoal_text(action: Action, obj: ObjectClass, receptacle: ObjectClass | None = None) -> str:
    """ "put the Apple in/on the Fridge": the sub-goal as a person would read it."""
    text = f"{_VERB_TEXT[action]} {obj.value}"
    if action is Action.PUT and receptacle is not None:
        text += f" in/on the {receptacle.value}"
    return text
