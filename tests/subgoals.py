"""Sub-goals as the completer tests write them, and the expert's chains, each spelled once.

A test compares plans as ``(action, object, receptacle)`` triples of plain strings, builds the
done sub-goals and observed objects of a request from short tuples and a name-to-cell dict,
and expects ALFRED's expert chains (``heat_chain`` and the rest) where a step implies one. The
chains are written out here, not taken from the completer, so a test still fails when the
completer's own chains change.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from thinkbot.client.schema import Action, ObjectClass, ObservedObject, SubGoal

# The kitchen the completer tests observe, class -> (x, y); a test adds what else it needs.
KITCHEN = {
    "Fridge": (12, 3),
    "Microwave": (9, 2),
    "Cabinet": (3, 2),
    "Drawer": (5, 6),
    "CounterTop": (7, 5),
    "SinkBasin": (6, 2),
    "Faucet": (6, 1),
    "DiningTable": (4, 9),
    "GarbageCan": (1, 9),
    "Bread": (7, 6),
    "Apple": (7, 4),
}

# (action, object, receptacle): how the tests write a sub-goal they expect.
Step = tuple[str, str, str | None]


def triples(subgoals: Iterable[SubGoal]) -> list[Step]:
    """A plan as plain triples, easy to compare and to read in a failing assert."""
    return [
        (s.action.value, s.object.value, s.receptacle.value if s.receptacle else None)
        for s in subgoals
    ]


def done_subgoals(*steps: tuple[str, str] | tuple[str, str, str]) -> list[SubGoal]:
    """Completed sub-goals from ``(action, object)`` or ``(action, object, receptacle)``."""
    return [
        SubGoal(
            action=Action(s[0]),
            object=ObjectClass(s[1]),
            receptacle=ObjectClass(s[2]) if len(s) > 2 else None,
        )
        for s in steps
    ]


def observed_at(cells: Mapping[str, tuple[int, int]]) -> list[ObservedObject]:
    """One observed object per class, at its (x, y) cell."""
    return [ObservedObject(object=ObjectClass(n), x=x, y=y) for n, (x, y) in cells.items()]


def put_inside(obj: str, container: str) -> list[Step]:
    """Into a closed container: open it, put, close it again."""
    return [
        ("OpenObject", container, None),
        ("PutObject", obj, container),
        ("CloseObject", container, None),
    ]


def take_out(obj: str, container: str) -> list[Step]:
    """Out of a closed container: open it, pick up, close it again."""
    return [
        ("OpenObject", container, None),
        ("PickupObject", obj, None),
        ("CloseObject", container, None),
    ]


def heat_chain(obj: str) -> list[Step]:
    """The expert heats in the microwave: in, on and off, out."""
    return [
        *put_inside(obj, "Microwave"),
        ("ToggleObjectOn", "Microwave", None),
        ("ToggleObjectOff", "Microwave", None),
        *take_out(obj, "Microwave"),
    ]


def cool_chain(obj: str) -> list[Step]:
    """The expert cools in the fridge: in and out again (the fridge needs no switch)."""
    return [*put_inside(obj, "Fridge"), *take_out(obj, "Fridge")]
