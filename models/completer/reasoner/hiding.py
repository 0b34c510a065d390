"""Where an object that is not in the open must be: inside which closed container.

An object on an open surface would have been observed, so an unobserved one is inside a
container: the closed one the agent stands at, the one the step names, the one it was
last seen in, or the one where such objects are usually kept.
"""

from __future__ import annotations

from thinkbot.client.schema import ObjectClass
from thinkbot.models.completer.knowledge_base import SLICED, Cap, has, likely_containers
from thinkbot.models.completer.parser import ParsedStep, Verb
from thinkbot.models.completer.reasoner.draft import PlanDraft
from thinkbot.models.completer.reasoner.progress import Progress


def likely_container(draft: PlanDraft, obj: ObjectClass, step: ParsedStep) -> ObjectClass | None:
    """The observed container an unobserved ``obj`` is most likely kept in (the step's
    own, when it names one), skipping every instance already opened and found empty."""
    options = [c for c in likely_containers(obj) if draft.seen.unsearched(c)]
    done = [c for c in likely_containers(obj) if draft.seen.seen(c) and c not in options]
    if done:
        draft.think(
            f"Every {', '.join(c.value for c in done)} I observe was opened without the "
            f"{obj.value}: I try the next likely place."
        )
    named = [c for c in step.classes() if c in options]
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
