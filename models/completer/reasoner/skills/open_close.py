"""Open and close: the openable the step names (the observed one of its candidates)."""

from __future__ import annotations

from thinkbot.client.schema import Action
from thinkbot.models.completer.knowledge_base import Cap
from thinkbot.models.completer.parser import Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.naming import explain_name, mentions_with
from thinkbot.models.completer.reasoner.skill import Rung, Skill, Turn


class _OpenOrClose(Skill):
    action: Action
    rank: int  # on the ladder, among the verbs said with other verbs
    explains_name: bool  # writes down which class the phrase stands for

    def rungs(self) -> tuple[Rung, ...]:
        return (Rung(self.rank, self.verb.value, lambda f: f.says(self.verb)),)

    def plan(self, draft: PlanDraft, turn: Turn) -> None:
        for mention, cls in mentions_with(draft, turn.step, Cap.OPENABLE)[:1]:
            if self.explains_name:
                explain_name(draft, mention, cls)
            draft.add(self.action, cls, stated=True)


class Open(_OpenOrClose):
    verb, action, asks = Verb.OPEN, Action.OPEN, "open something"
    rank, explains_name = 113, True


class Close(_OpenOrClose):
    verb, action, asks = Verb.CLOSE, Action.CLOSE, "close something"
    rank, explains_name = 114, False
