"""GridHome dynamics: a pure ``step(state, action) -> (state, result)``.

A legal action that fails in the world (blocked, out of reach, closed container) returns the state
with ``failures`` incremented and ``ActionResult(False, reason)``, as ai2thor's
``lastActionSuccess``. A malformed call (unknown action kind, unknown object id, missing id, a step
after the episode ended) raises. State changes follow ALFRED's env: closing a cold source cools what
is inside, switching on a heat source heats what is inside, switching on a water source cleans what
is in its basin, slicing needs a slicer in hand.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from thinkbot.sim.capabilities import CLASSES
from thinkbot.sim.perception import in_reach, visibility
from thinkbot.sim.world import HEADING_DELTA, HEADINGS, Cell, ObjectState, Pose, State

MAX_STEPS = 1000
MAX_FAILURES = 10

NAV_KINDS: tuple[str, ...] = ("MoveAhead", "RotateLeft", "RotateRight")
INTERACT_KINDS: tuple[str, ...] = (
    "PickupObject",
    "PutObject",
    "OpenObject",
    "CloseObject",
    "ToggleObjectOn",
    "ToggleObjectOff",
    "SliceObject",
)
KINDS: tuple[str, ...] = NAV_KINDS + INTERACT_KINDS


@dataclass(frozen=True, slots=True)
class LowAction:
    kind: str
    object_id: str | None = None


@dataclass(frozen=True, slots=True)
class ActionResult:
    success: bool
    message: str = ""


_OK = ActionResult(True, "")


def episode_over(state: State) -> bool:
    """ALFRED's limits: 1000 steps or 10 failed actions."""
    return state.step >= MAX_STEPS or state.failures >= MAX_FAILURES


def interactable(state: State, object_id: str) -> bool:
    """Visible, within 1.5 m and in the 90 degree cone ahead. Raises KeyError for unknown ids."""
    state.obj(object_id)
    return in_reach(state, object_id)


def _fail(state: State, reason: str) -> tuple[State, ActionResult]:
    return state.evolve(step=state.step + 1, failures=state.failures + 1), ActionResult(
        False, reason
    )


def _nearest_cell(state: State, cells: tuple[Cell, ...]) -> Cell:
    """The nearest cell of a receptacle that the agent sees (where a put object lands)."""
    vis = visibility(state.scene, state.agent)
    seen = [c for c in cells if c in vis]
    return min(seen or cells, key=lambda c: (vis.get(c, 1 << 30), c))


def _move_tree(state: State, root_id: str, cell: Cell | None) -> list[ObjectState]:
    """The objects inside ``root_id`` (recursively) moved to ``cell``."""
    return [replace(o, cell=cell) for o in state.descendants(root_id)]


def step(state: State, action: LowAction) -> tuple[State, ActionResult]:
    """Applies one low-level action. Pure: the input state is never modified."""
    kind = action.kind
    if episode_over(state):
        raise RuntimeError(
            f"episode is over (step {state.step}, {state.failures} failures): reset before stepping"
        )
    if kind == "MoveAhead":
        dx, dy = HEADING_DELTA[state.agent.heading]
        nxt = (state.agent.x + dx, state.agent.y + dy)
        if nxt not in state.scene.free:
            what = state.scene.owner.get(nxt, "a wall")
            return _fail(state, f"blocked by {what}")
        return replace(
            state, agent=Pose(nxt[0], nxt[1], state.agent.heading), step=state.step + 1
        ), _OK
    if kind in ("RotateLeft", "RotateRight"):
        i = HEADINGS.index(state.agent.heading) + (1 if kind == "RotateRight" else -1)
        pose = Pose(state.agent.x, state.agent.y, HEADINGS[i % 4])
        return state.evolve(agent=pose, step=state.step + 1), _OK
    if kind not in INTERACT_KINDS:
        raise ValueError(f"unknown action kind {kind!r}; expected one of {', '.join(KINDS)}")
    if action.object_id is None:
        raise ValueError(f"{kind} needs an object_id")
    target = state.obj(action.object_id)  # raises KeyError for unknown ids
    ci = CLASSES[target.cls]
    if target.id == state.holding:
        return _fail(state, f"{target.id} is in hand")
    if not in_reach(state, target.id):
        return _fail(state, f"{target.id} is not visible within 1.5 m in front")
    done = state.evolve(step=state.step + 1)

    if kind == "PickupObject":
        if not ci.pickupable:
            return _fail(state, f"{target.id} cannot be picked up")
        if state.holding is not None:
            return _fail(state, f"hands are full ({state.holding})")
        moved = [replace(target, parent=None, cell=None), *_move_tree(state, target.id, None)]
        return done.with_objects(moved, holding=target.id), _OK

    if kind == "PutObject":
        if state.holding is None:
            return _fail(state, "nothing in hand to put")
        held = state.obj(state.holding)
        if not ci.receptacle:
            return _fail(state, f"{target.id} is not a receptacle")
        if held.cls not in ci.accepts:
            return _fail(state, f"{target.id} does not hold a {held.cls}")
        if ci.openable and not target.is_open:
            return _fail(state, f"{target.id} is closed")
        cells = state.cells_of(target.id)
        cell = _nearest_cell(state, cells)
        placed = replace(held, parent=target.id, cell=cell)
        moved = [placed, *_move_tree(state, held.id, cell)]
        new = done.with_objects(moved, holding=None)
        return _apply_running_sources(new, target.id), _OK

    if kind in ("OpenObject", "CloseObject"):
        opening = kind == "OpenObject"
        if not ci.openable:
            return _fail(state, f"{target.id} cannot be opened or closed")
        if target.is_open == opening:
            return _fail(state, f"{target.id} is already {'open' if opening else 'closed'}")
        if opening and ci.heat_source and target.is_on:
            return _fail(state, f"{target.id} is running: switch it off first")
        new = done.with_objects([replace(target, is_open=opening)])
        if not opening and ci.cold_source:
            new = new.with_objects(
                [
                    replace(o, is_cold=True)
                    for o in new.descendants(target.id)
                    if CLASSES[o.cls].coolable
                ]
            )
        return new, _OK

    if kind in ("ToggleObjectOn", "ToggleObjectOff"):
        on = kind == "ToggleObjectOn"
        if not ci.toggleable:
            return _fail(state, f"{target.id} cannot be toggled")
        if target.is_on == on:
            return _fail(state, f"{target.id} is already {'on' if on else 'off'}")
        if on and ci.heat_source and ci.openable and target.is_open:
            return _fail(state, f"{target.id} is open: close it first")
        new = done.with_objects([replace(target, is_on=on)])
        if on:
            new = _apply_source(new, target.id)
        return new, _OK

    # SliceObject
    if not ci.sliceable:
        return _fail(state, f"{target.id} cannot be sliced")
    if target.is_sliced:
        return _fail(state, f"{target.id} is already sliced")
    if state.holding is None or not CLASSES[state.obj(state.holding).cls].slicer:
        return _fail(state, "slicing needs a knife in hand")
    return done.with_objects([replace(target, is_sliced=True)]), _OK


def _apply_source(state: State, source_id: str) -> State:
    """Effects of switching ``source_id`` on: heat what is inside, clean what is in the basin."""
    src = state.obj(source_id)
    ci = CLASSES[src.cls]
    if ci.heat_source:
        return state.with_objects(
            [replace(o, is_hot=True) for o in state.descendants(src.id) if CLASSES[o.cls].heatable]
        )
    if ci.water_source and src.parent is not None:
        return state.with_objects(
            [
                replace(o, is_clean=True)
                for o in state.descendants(src.parent)
                if CLASSES[o.cls].cleanable
            ]
        )
    return state


def _apply_running_sources(state: State, receptacle_id: str) -> State:
    """Putting something into a basin whose water runs cleans it at once."""
    for o in state.objects:
        if o.parent == receptacle_id and o.is_on and CLASSES[o.cls].water_source:
            return _apply_source(state, o.id)
    return state
