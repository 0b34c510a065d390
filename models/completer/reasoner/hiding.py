"""Where an object that is not in the open must be: inside which closed container.

An object on an open surface would have been observed, so an unobserved one is inside a
container: the closed one the agent stands at, the one the step names, the one it was
last seen in, or the one where such objects are usually kept. Once one such usual place
was opened in vain, the next is the agent's search's to find (``CASCADE_AFTER_SEARCH``).
"""

from __future__ import annotations

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import SLICED, Cap, has, likely_containers
from thinkbot.models.completer.parser import ParsedStep, Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.progress import Progress

# After the first likely container was opened in vain for an unobserved object, the next
# place to look is the agent's search's to choose once (the localizer's heatmap over the
# whole map, closed containers included, asked again after each look), not the next
# container on the knowledge base's list; after a second in vain, or once that search gave
# up (the request's ``not_found``), the list goes on. ALFRED valid_seen, where few objects
# are hidden: the list sent the agent through drawer after drawer while the knife lay on
# the counter (PotatoSliced-Microwave-18). Deferring at every later container too cost
# GridHome's hard subset, where they are hidden, 2.7 PLWSR (models/localizer/results/).
CASCADE_AFTER_SEARCH = True
DEFER_LIMIT = 1  # the search chooses after 1 to this many likely containers in vain


def likely_container(draft: PlanDraft, obj: ObjectClass, step: ParsedStep) -> ObjectClass | None:
    """The observed container an unobserved ``obj`` is most likely kept in (the step's
    own, when it names one), skipping every instance already opened and found empty."""
    options = [c for c in likely_containers(obj) if draft.seen.unsearched(c)]
    done = [c for c in likely_containers(obj) if draft.seen.seen(c) and c not in options]
    named = [c for c in step.classes() if c in options]
    if CASCADE_AFTER_SEARCH and not named and _searching(draft, obj):
        return None
    if done:
        draft.think(
            f"Every {', '.join(c.value for c in done)} I observe was opened without the "
            f"{obj.value}: I try the next likely place."
        )
    choice = (named or options)[0] if (named or options) else None
    if choice is not None:
        draft.think(
            f"The {obj.value} is not observed; {obj.value}s are often kept in the "
            f"{choice.value}, and I observe the {draft.seen.located(choice)}."
        )
    return choice


def closed_container_holding(
    draft: PlanDraft,
    obj: ObjectClass,
    progress: Progress,
    step: ParsedStep,
    slicing: bool = False,
) -> ObjectClass | None:
    """The closed container ``obj`` must be inside, if it must be inside one."""
    known = _container_known_to_hold(draft, obj, progress, step)
    if known is not None:
        return known
    if _in_the_open(draft, obj, progress, slicing):
        return None
    box = likely_container(draft, obj, step)
    return box if box is not None and progress.is_closed(box) else None


def _container_known_to_hold(
    draft: PlanDraft, obj: ObjectClass, progress: Progress, step: ParsedStep
) -> ObjectClass | None:
    """The closed container I stand at, the one the step puts ``obj`` in, or the one I
    saw it inside (which sets ``draft.container_cell``)."""
    at = progress.at
    if at is not None and at is not obj and progress.is_closed(at) and not progress.searched_here:
        draft.think(
            f"I am at the {at.value}, which is closed: the {obj.value} must be inside, "
            f"so I open the {at.value} first."
        )
        return at
    said_open = Verb.OPEN in step.verbs  # "open the fridge and take the egg"
    named = [
        c
        for m in step.mentions
        if m.inside or (said_open and not m.landmark)
        for c in m.candidates[:1]
        if has(c, Cap.OPENABLE) and progress.is_closed(c) and c is not obj
    ]
    if named:
        draft.think(
            f"The step says the {obj.value} is in the {named[0].value}, which is closed: "
            "I open it first."
        )
        return named[0]
    inside = draft.seen.enclosing(obj)
    if inside is None:
        return None
    box_cls, box_cell = inside
    draft.container_cell = box_cell
    draft.think(
        f"I saw the {obj.value} inside the {box_cls.value} at "
        f"({box_cell[0]}, {box_cell[1]}), which is closed again: I open it."
    )
    return box_cls


def _in_the_open(draft: PlanDraft, obj: ObjectClass, progress: Progress, slicing: bool) -> bool:
    """Whether ``obj`` needs no container opened: it is observed, it is a piece of a
    sliced food, or I went where it is (it is there under another name)."""
    if draft.seen.seen(obj) or obj in SLICED.values() or obj in progress.sliced:
        return True
    at = progress.at
    return (
        at is not None
        and (at is obj or has(at, Cap.RECEPTACLE))
        and not slicing
        and not progress.searched_here
    )


def _searching(draft: PlanDraft, obj: ObjectClass) -> bool:
    """Whether 1 to DEFER_LIMIT likely containers were opened in vain for ``obj`` and the
    agent has not searched the room for it and given up: then its search decides where to
    look next."""
    if draft.seen.searched_in_vain(obj):
        return False
    likely = likely_containers(obj)
    tried = [c for c, _ in draft.seen.emptied if c in likely]
    if not 1 <= len(tried) <= DEFER_LIMIT:
        return False
    draft.think(
        f"A likely container was opened without the {obj.value}: I search the room for it "
        "before I open the next one."
    )
    return True
