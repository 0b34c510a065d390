"""Look in light: hold the object up to a lamp, which means switching the lamp on.

ALFRED's look-at-object-in-light task is done when the lamp is on with the object in hand.
"Hold the mug up to the lamp", standing at a lamp that is off, is that switch even though
no switch word is said; the plan is the switch-on's.
"""

from __future__ import annotations

from thinkbot.models.completer.goal import GoalState
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.skill import Rung, StepFacts
from thinkbot.models.completer.reasoner.skills.toggle import SwitchOn


def _held_up_to_unlit_lamp(f: StepFacts) -> bool:
    at = f.progress.at
    return (
        f.progress.holding is not None
        and GoalState.LIT in f.goal.states
        and at is not None
        and has(at, Cap.LIGHT)
        and at not in f.progress.on_now
        and any(has(c, Cap.LIGHT) for c in f.step.classes())
        and Verb.GOTO not in f.step.verbs
    )


class LookInLight(SwitchOn):
    def rungs(self) -> tuple[Rung, ...]:
        return (Rung(40, "an object held up to the unlit lamp I stand at", _held_up_to_unlit_lamp),)
