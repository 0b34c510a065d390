"""Go to: walk to where the next step's interaction happens.

ALFRED's expert walks to the place of the next interaction, not to whatever the walk step
names: the receptacle that holds the next object, the put target, the appliance, the lamp.
So the walk asks the skill of the next step where to stand before it.
"""

from __future__ import annotations

from thinkbot.client.schema import Action, ObjectClass
from thinkbot.models.completer.knowledge_base import WALKED_TO_INSTEAD, Cap, has
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.naming import delivery_place, receptacles_named
from thinkbot.models.completer.reasoner.skill import Rung, Skill, StepFacts, Turn, Walk


def _takes_what_it_holds_to(f: StepFacts) -> bool:
    """ "Take the mug to the table" with the mug in hand is a walk with it."""
    return f.holding is not None and f.says(Verb.PICKUP) and "to" in f.step.words


def _walks_to_the_next_put(f: StepFacts) -> bool:
    """ "Turn left and go to the microwave. Put the cup in the microwave.", then "Put the
    cup in the microwave and shut the door": a step that walks to a place other than where
    I stand and puts there, with a put next, is the walk to that put; the put is the next
    step's. ALFRED train, such steps (walk and put verbs, first place named not where the
    last walk ended, the next step a put): 42, every one a walk in the gold plan."""
    nxt, at = f.nxt, f.progress.at
    if f.holding is None or at is None or nxt is None or Verb.PUT not in nxt.verbs:
        return False
    if not (f.says(Verb.GOTO) and f.says(Verb.PUT)):
        return False
    places = [
        m
        for m in f.step.mentions
        if not m.landmark
        and any(has(c, Cap.RECEPTACLE) and not has(c, Cap.PICKUP) for c in m.candidates)
    ]
    return bool(places) and at not in places[0].candidates


class GoTo(Skill):
    verb = Verb.GOTO
    asks = "go somewhere"

    def rungs(self) -> tuple[Rung, ...]:
        return (
            Rung(55, "walk elsewhere and put, with a put next", _walks_to_the_next_put),
            Rung(70, "carry what I hold", lambda f: f.says(Verb.CARRY) and f.holding is not None),
            Rung(90, '"take the mug to the table", mug in hand', _takes_what_it_holds_to),
            Rung(100, "a walk", lambda f: f.says(Verb.GOTO)),
            Rung(1000, "nothing else fits: a walk", lambda f: True),
        )

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        step, progress = turn.step, turn.progress
        target = self._destination(draft, turn)
        if target is None:
            named = step.classes()
            if named:
                target = draft.seen.resolve(tuple(named))
                draft.think(f"The step names the {target.value}.")
            elif progress.at is not None:
                target = progress.at
                draft.think(f"The step names no place: I stay by the {target.value}.")
            else:
                return
        if (instead := WALKED_TO_INSTEAD.get(target)) is not None:
            draft.think(f"Nobody walks to a {target.value}: I go to the {instead.value} it is on.")
            target = instead
        draft.think(f"So I go to the {draft.seen.located(target)}.")
        stated = bool(step.verbs & {Verb.GOTO, Verb.CARRY, Verb.PICKUP})
        draft.add(Action.GOTO, target, stated=stated, cell=draft.place_cell)

    @staticmethod
    def _destination(draft: PlanDraft, turn: Turn) -> ObjectClass | None:
        """Where the next step's skill wants me to stand (the walk's own place when this
        is the last step)."""
        progress, nxt = turn.progress, turn.nxt
        held = progress.holding
        named_here = [
            c
            for _, c in receptacles_named(
                turn.step, held, draft.seen, walk=True, goal_place=delivery_place(draft, held)
            )
        ]
        if nxt is None:
            return named_here[0] if named_here else None
        then = draft.skills.choose(nxt, progress, draft.goal)
        draft.think(
            f'The next step ("{nxt.text.strip()}") will {then.verb.value.replace("_", " ")}.'
        )
        return then.stand_before(draft, Walk(turn.step, progress, nxt, named_here))
