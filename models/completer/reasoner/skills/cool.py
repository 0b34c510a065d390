"""Cool: take what I hold through the cooler (``Cap.COOLER``): in, wait, out."""

from __future__ import annotations

from dataclasses import replace

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.goal import GoalState
from thinkbot.models.completer.knowledge_base import GOAL_WORDS, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.skill import RoundTripSkill, StateCue


class Cool(RoundTripSkill):
    verb = Verb.COOL
    state = GoalState.COOLED
    goal_stems = GOAL_WORDS.cool
    switched = False
    chain_words = "open it, put the {obj} in, close it, wait, open it, take it back and close it"

    def does_now(self, cue: StateCue) -> bool:
        verbs = cue.step.verbs
        # "put it in the fridge, then take it out": the step spells the chain out itself.
        round_trip = Verb.PUT in verbs and Verb.PICKUP in verbs
        into_cooler = cue.place is not None and has(cue.place, self.cap)
        wanted = GOAL_WORDS.says(cue.goal_words, self.goal_stems)
        return not cue.progress.cooled and (
            Verb.COOL in verbs or (into_cooler and (wanted or round_trip))
        )

    def reached(self, progress: Progress, held: ObjectClass) -> bool:
        # Taken from the fridge in the first place counts: people call it cold.
        return progress.cooled or held in progress.from_cooler

    def with_state(self, progress: Progress) -> Progress:
        return replace(progress, cooled=True)
