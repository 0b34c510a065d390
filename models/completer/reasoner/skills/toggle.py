"""Switch on and switch off: a toggleable the step names, the one I stand at, or a lamp."""

from __future__ import annotations

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.appliances import classes_with
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.skill import Rung, Skill, StepFacts, Turn, Walk


def _switch_on_said(f: StepFacts) -> bool:
    """ "Turn on the lamp", or a switch-on with no take, put or walk beside it."""
    verbs = f.step.verbs
    lamp = any(has(c, Cap.LIGHT) for c in f.step.classes())
    return Verb.TOGGLE_ON in verbs and (lamp or not (verbs & {Verb.PICKUP, Verb.PUT, Verb.GOTO}))


class _Switch(Skill):
    """What switching on and off share: the walk before them ends at a lamp."""

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        """The lamp either step names, else any lamp observed (``Cap.LIGHT``)."""
        lamps = [c for c in walk.then.classes() + walk.step.classes() if has(c, Cap.LIGHT)]
        lamp = draft.seen.resolve(tuple(lamps) if lamps else classes_with(Cap.LIGHT))
        draft.think(f"To light the way I need the {lamp.value}.")
        return lamp


class SwitchOn(_Switch):
    verb = Verb.TOGGLE_ON
    asks = "switch something on"

    def rungs(self) -> tuple[Rung, ...]:
        return (Rung(10, "switch on", _switch_on_said),)

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        progress = turn.progress
        toggles = [c for c in turn.step.classes() if has(c, Cap.TOGGLE)]
        if progress.at is not None and has(progress.at, Cap.TOGGLE):
            target = progress.at
        elif toggles:
            target = draft.seen.resolve(tuple(toggles))
        else:
            target = draft.seen.resolve(classes_with(Cap.LIGHT))
        draft.think(f"I switch on the {draft.seen.located(target)}.")
        draft.add(Action.TOGGLE_ON, target, stated=True)


class SwitchOff(_Switch):
    verb = Verb.TOGGLE_OFF
    asks = "switch something off"

    def rungs(self) -> tuple[Rung, ...]:
        return (Rung(115, "switch off", lambda f: Verb.TOGGLE_OFF in f.step.verbs),)

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        progress = turn.progress
        toggles = [c for c in turn.step.classes() if has(c, Cap.TOGGLE)]
        if not toggles:
            return
        at = progress.at
        target = at if at is not None and at in toggles else draft.seen.resolve(tuple(toggles))
        if has(target, Cap.LIGHT) and target not in progress.on_now:
            draft.think(
                f"The {target.value} was never switched on, so it is off: switching it means "
                "turning it on."
            )
            draft.add(Action.TOGGLE_ON, target, stated=False)
            return
        draft.add(Action.TOGGLE_OFF, target, stated=True)
