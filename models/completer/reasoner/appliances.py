"""Appliances and tools found by what they can do, not by their names.

A step that says "heat the mug" names no heater; the knowledge base says which classes
heat (``Cap.HEATER``), and the observations say which of them this room has. Only what
no capability can say is named here, each with its reason.
"""

from __future__ import annotations

from typing import Final

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import APPLIANCES, CAPABILITIES, Cap, has

TAP: Final = ObjectClass.Faucet
"""What runs the water of a washer (``Cap.WASHER``): ALFRED's expert cleans by switching the
Faucet beside the basin, a switch with no capability of its own, so it is named."""


def classes_with(cap: Cap) -> tuple[ObjectClass, ...]:
    """Every class with ``cap``, in the knowledge base's order (the usual one first)."""
    return tuple(c for c in CAPABILITIES if has(c, cap))


def usual_appliance(cap: Cap) -> ObjectClass:
    """The usual appliance with ``cap`` (where ALFRED's expert goes when nothing says
    otherwise), observed or not."""
    usual = [c for c in APPLIANCES if has(c, cap)]
    if not usual:
        raise ValueError(f"no appliance in knowledge_base.APPLIANCES has {cap}")
    return usual[0]
