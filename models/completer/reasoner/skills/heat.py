"""Heat: take what I hold through the heater (``Cap.HEATER``), switched on and off."""

from __future__ import annotations

from dataclasses import replace

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.goal import GoalState
from thinkbot.models.completer.knowledge_base import GOAL_WORDS, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.skill import RoundTripSkill, StateCue


class Heat(RoundTripSkill):
    verb = Verb.HEAT
    state = GoalState.HEATED
    goal_stems = GOAL_WORDS.heat
    switched = True
    chain_words = (
        "open it, put the {obj} in, close it, switch it on and off, open it, "
        "take the food back and close it"
    )

    def does_now(self, cue: StateCue) -> bool:
        verbs = cue.step.verbs
        into_heater = cue.place is not None and has(cue.place, self.cap)
        wanted = GOAL_WORDS.says(cue.goal_words, self.goal_stems)
        put_and_switch = Verb.PUT in verbs and Verb.TOGGLE_ON in verbs
        return not cue.progress.heated and (
            Verb.HEAT in verbs or (into_heater and (wanted or put_and_switch))
        )

    def reached(self, progress: Progress, held: ObjectClass) -> bool:
        return progress.heated

    def with_state(self, progress: Progress) -> Progress:
        return replace(progress, heated=True)
