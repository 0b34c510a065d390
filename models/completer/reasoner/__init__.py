"""The knowledge reasoner, built from skills.

Per request it reads the task progress (``progress``: what is held, open, sliced, where
the agent went last), fits the words of the current step to the observed objects
(``seen``, ``naming``, ``hiding``) and asks the skill table (``skills``) which skill the
step means; that skill plans the sub-goals and writes each conclusion as a line of the
thought chain. Sub-goals the human did not state are marked ``recovered``.

Modules:

- ``planner``: ``KnowledgeReasoner``, the loop that never grows.
- ``skill``: ``Skill``, ``ApplianceSkill`` and ``RoundTripSkill``, what they are given
  (``Turn``, ``Walk``, ``StepFacts``, ``StateCue``), ``Rung`` and ``SkillBook`` (the table
  and its ladder of rungs).
- ``skills/``: one module per skill; ``skills/__init__.py`` holds the one table.
- ``progress``, ``seen``, ``naming``, ``hiding``, ``appliances``, ``draft``: what the
  skills read and write.

How a step picks its skill: every skill lists rungs, readings of a step with a rank
("take, with empty hands", rank 80). The table asks all rungs from the lowest rank up;
the first that applies picks its skill. Today's ladder: 10 switch on, 20 heat / cool /
clean done now with a put or open, 30 a knife used on a food, 40 an object held up to an
unlit lamp, 50 slice with a knife in hand, 55 a walk elsewhere said with a put, the put
next, 60 put with something in hand, 70 carry, 80 take with empty hands, 90 "take it to
...", 100 walk, 110-115 take / put / slice / open /
close / switch off said with other verbs, 120 heat / cool / clean done now, 1000 walk.

Adding a new task type = one module plus one row
------------------------------------------------
Say tasks start asking to brew coffee: "Brew a coffee with the mug in the coffee
machine", with the mug in hand. ALFRED's expert would put the mug in the machine, switch
it on and off, and take the mug back.

1. Write ``skills/brew.py``::

       from thinkbot.client.schema import Action
       from thinkbot.models.completer.knowledge_base import Cap, has
       from thinkbot.models.completer.parser import Verb
       from thinkbot.models.completer.reasoner.skill import Rung, Skill


       def _brewer(step):  # found by capability: a switchable receptacle the step names
           return next((c for c in step.classes()
                        if has(c, Cap.RECEPTACLE) and has(c, Cap.TOGGLE)
                        and not has(c, Cap.OPENABLE)), None)


       class Brew(Skill):
           verb = Verb.TOGGLE_ON          # "the next step will toggle on"
           asks = "brew in a machine"     # "The step asks me to brew in a machine."

           def rungs(self):               # the words that state it
               return (Rung(15, "brew, with a cup in hand",
                            lambda f: "brew" in f.step.words
                            and f.progress.holding is not None
                            and _brewer(f.step) is not None),)

           def stand_before(self, draft, walk):   # walk to the machine, not the counter
               return _brewer(walk.then)          # walk.then: the brew step

           def plan(self, draft, turn):           # turn: the step, progress, next step
               cup, machine = turn.progress.holding, _brewer(turn.step)
               draft.think(f"I brew in the {draft.seen.located(machine)}.")
               draft.add(Action.PUT, cup, machine, stated=True)
               draft.add(Action.TOGGLE_ON, machine, stated=False)
               draft.add(Action.TOGGLE_OFF, machine, stated=False)
               draft.add(Action.PICKUP, cup, stated=False, cell=draft.seen.cell(machine))

2. Add one row, ``Brew(),`` to ``SKILLS`` in ``skills/__init__.py``.

Nothing else changes: the planner, the walk (which asks the next step's skill where to
stand) and every other skill stay as they are. Pick the rank by asking which readings must
win over yours (rank 10, "turn on the lamp", still does) and which yours must win over (a
walk, 100). ``tests/test_completer_skills.py`` plans with exactly this skill added to a
copy of the table. A state the goal sentence names (heated, cooled, cleaned) is an
``ApplianceSkill``: it also says when a step does it now (``does_now``), whether the held
object has it (``reached``) and how to recover it before a put (``recover``). If the
appliance is new, give its class a capability in the knowledge base instead of naming it.
"""

from thinkbot.models.completer.reasoner.planner import KnowledgeReasoner
from thinkbot.models.completer.reasoner.progress import Progress
from thinkbot.models.completer.reasoner.seen import SeenObjects
from thinkbot.models.completer.reasoner.skill import ApplianceSkill, Rung, Skill, SkillBook
from thinkbot.models.completer.reasoner.skills import SKILLS

__all__ = [
    "SKILLS",
    "ApplianceSkill",
    "KnowledgeReasoner",
    "Progress",
    "Rung",
    "SeenObjects",
    "Skill",
    "SkillBook",
]
