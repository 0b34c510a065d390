"""Clean: wash what I hold in a washer (``Cap.WASHER``) with its tap running."""

from __future__ import annotations

from dataclasses import replace

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.goal import GoalState
from thinkbot.models.completer.knowledge_base import GOAL_WORDS, Cap, has
from thinkbot.models.completer.parser import ParsedStep, Verb, parse_step
from thinkbot.models.completer.reasoner.appliances import TAP, usual_appliance
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.skill import ApplianceSkill, StateCue, Turn, Walk


class Clean(ApplianceSkill):
    verb = Verb.CLEAN
    state = GoalState.CLEANED
    goal_stems = GOAL_WORDS.clean

    def does_now(self, cue: StateCue) -> bool:
        verbs = cue.step.verbs
        at_water = (cue.place is not None and has(cue.place, self.cap)) or TAP in cue.step.classes()
        wanted = GOAL_WORDS.says(cue.goal_words, self.goal_stems)
        return not cue.progress.cleaned and (
            Verb.CLEAN in verbs or (at_water and (wanted or Verb.TOGGLE_ON in verbs))
        )

    def reached(self, progress: Progress, held: ObjectClass) -> bool:
        return progress.cleaned

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        obj = turn.progress.holding
        if obj is None:
            return
        basin = usual_appliance(Cap.WASHER)
        at = turn.progress.at
        if at is not None and has(at, Cap.WASHER):
            basin = at  # washed where I stand (a bathtub, say)
        draft.think(
            f"Cleaning means the {basin.value} with the faucet: put the {obj.value} in, "
            "run the water, stop it, take it back."
        )
        wash(draft, turn.step, obj, basin)

    def appliance_for(self, draft: PlanDraft, walk: Walk) -> ObjectClass:
        """The usual washer, unless the steps name another that is observed where the
        usual one is not (a bathroom's tub)."""
        usual = usual_appliance(Cap.WASHER)
        # Only a name whose own first sense is that washer: "the sink" may be a tub, but
        # it is a sink first, not yet seen (ALFRED valid_seen 178-180: "face the sink on
        # the left" led to the tub in sight, and the rag was never cleaned).
        named = [
            m.candidates[0]
            for m in (*walk.then.mentions, *walk.step.mentions)
            if has(m.candidates[0], Cap.WASHER)
            and m.candidates[0] is not usual
            and draft.seen.seen(m.candidates[0])
        ]
        return named[0] if named and not draft.seen.seen(usual) else usual

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        basin = self.appliance_for(draft, walk)
        draft.think(f"Cleaning is done in the {basin.value} with the faucet.")
        return basin

    def recover(self, draft: PlanDraft, held: ObjectClass, progress: Progress) -> Progress:
        basin = progress.at
        if basin is None:
            raise ValueError("recover() is planned standing at the washer")
        wash(draft, parse_step(""), held, basin)
        return replace(progress, cleaned=True)


def wash(draft: PlanDraft, step: ParsedStep, obj: ObjectClass, basin: ObjectClass) -> None:
    """ALFRED's expert cleans in a basin: put in, tap on and off, take it back."""
    said = step.verbs
    draft.add(Action.PUT, obj, basin, stated=Verb.PUT in said)
    draft.add(Action.TOGGLE_ON, TAP, stated=Verb.TOGGLE_ON in said or Verb.CLEAN in said)
    draft.add(Action.TOGGLE_OFF, TAP, stated=Verb.TOGGLE_OFF in said)
    draft.add(Action.PICKUP, obj, stated=Verb.PICKUP in said, cell=draft.seen.cell(basin))
