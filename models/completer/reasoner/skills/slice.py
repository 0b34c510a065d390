"""Slice: cut a food where it lies, with a knife (``Cap.KNIFE``) in hand."""

from __future__ import annotations

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.knowledge_base import Cap, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.appliances import classes_with
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.hiding import closed_container_holding
from thinkbot.models.completer.reasoner.naming import object_acted_on
from thinkbot.models.completer.reasoner.skill import Rung, Skill, StepFacts, Turn, Walk


def _holds_knife(f: StepFacts) -> bool:
    return f.progress.holding is not None and has(f.progress.holding, Cap.KNIFE)


def _knife_used_on_food(f: StepFacts) -> bool:
    """ "Use the knife on the apple": a knife on food slices it."""
    return (
        _holds_knife(f)
        and "use" in f.step.words
        and any(has(c, Cap.SLICEABLE) and c not in f.progress.sliced for c in f.step.classes())
    )


class Slice(Skill):
    verb = Verb.SLICE
    asks = "slice something"

    def rungs(self) -> tuple[Rung, ...]:
        return (
            Rung(30, "a knife in hand used on a food", _knife_used_on_food),
            Rung(
                50,
                "slice, with a knife in hand",
                lambda f: Verb.SLICE in f.step.verbs and _holds_knife(f),
            ),
            Rung(112, "slice, said with other verbs", lambda f: Verb.SLICE in f.step.verbs),
        )

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        step, progress = turn.step, turn.progress
        obj = object_acted_on(draft, step, progress, slicing=True)
        if obj is None or not has(obj, Cap.SLICEABLE):
            draft.think("Nothing sliceable is named.")
            return
        held = progress.holding
        if held is None or not has(held, Cap.KNIFE):
            knife = draft.seen.resolve(classes_with(Cap.KNIFE))
            draft.think(f"Slicing needs a knife in hand: I take the {knife.value} first.")
            draft.add(Action.PICKUP, knife, stated=False)
        at = progress.at
        # ALFRED goes to the food itself before slicing, even when it is in the fridge.
        box = closed_container_holding(draft, obj, progress, step, slicing=True)
        if box is not None:
            draft.add(Action.OPEN, box, stated=Verb.OPEN in step.verbs)
        draft.add(Action.SLICE, obj, stated=True, near=at)
        if box is not None:
            draft.add(Action.CLOSE, box, stated=False)

    def stand_before(self, draft: PlanDraft, walk: Walk) -> ObjectClass | None:
        obj = object_acted_on(draft, walk.then, walk.progress, slicing=True)
        if obj is not None:
            draft.think(f"I slice the {obj.value} where it lies, so I go to it.")
        return obj
