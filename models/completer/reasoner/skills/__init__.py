"""The skill table: one row per skill, the only place a skill is registered.

The order of the rows matters in one way only: the appliance skills (heat, cool, clean)
are asked in it whether a step does their state now and which states to recover before a
put, as ALFRED's expert heats before it cools. Which skill a step means is decided by the
ranks of the skills' rungs, not by this order.
"""

from __future__ import annotations

from typing import Final

from thinkbot.models.completer.reasoner.skill import Skill
from thinkbot.models.completer.reasoner.skills.clean import Clean
from thinkbot.models.completer.reasoner.skills.cool import Cool
from thinkbot.models.completer.reasoner.skills.goto import GoTo
from thinkbot.models.completer.reasoner.skills.heat import Heat
from thinkbot.models.completer.reasoner.skills.light import LookInLight
from thinkbot.models.completer.reasoner.skills.open_close import Close, Open
from thinkbot.models.completer.reasoner.skills.put import Put
from thinkbot.models.completer.reasoner.skills.slice import Slice
from thinkbot.models.completer.reasoner.skills.take import Take
from thinkbot.models.completer.reasoner.skills.toggle import SwitchOff, SwitchOn

SKILLS: Final[tuple[Skill, ...]] = (
    GoTo(),
    Take(),
    Put(),
    Open(),
    Close(),
    SwitchOn(),
    SwitchOff(),
    LookInLight(),
    Slice(),
    Heat(),
    Cool(),
    Clean(),
)
