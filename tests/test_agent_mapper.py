"""The agent's mapper agrees with the simulator: cells, obstacles, objects, wire encoding."""

from __future__ import annotations

import numpy as np

from thinkbot.agent.mapper import Mapper
from thinkbot.client.maps import decode_map
from thinkbot.client.schema import CompleteRequest, ObjectClass
from thinkbot.sim.dynamics import LowAction, step
from thinkbot.sim.perception import observe
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose

KITCHEN = [
    "##########",
    "#CCC....F#",
    "#........#",
    "#........#",
    "#...TT...#",
    "#........#",
    "##########",
]


def _state():  # type: ignore[no-untyped-def]
    scene = from_ascii(KITCHEN)
    return build_state(
        scene,
        Pose(5, 5, "N"),
        [Placement("Mug", "CounterTop|1"), Placement("Apple", "DiningTable|1")],
    )


def _explore(state, mapper):  # type: ignore[no-untyped-def]
    mapper.update(observe(state))
    for kind in ("RotateLeft", "RotateLeft", "RotateLeft", "MoveAhead", "MoveAhead", "RotateLeft"):
        state, _ = step(state, LowAction(kind))
        mapper.update(observe(state))
    return state


def test_map_matches_scene_where_explored() -> None:
    state = _state()
    mapper = Mapper(state.scene.width, state.scene.height)
    state = _explore(state, mapper)
    explored = mapper.explored
    assert explored.sum() > 20
    blocked = np.zeros_like(explored)
    for x, y in state.scene.blocked:
        blocked[y, x] = True
    # Every explored cell is an obstacle on the map exactly when the scene blocks it.
    assert np.array_equal(mapper.obstacle & explored, blocked & explored)
    free = mapper.known_free
    assert all((int(x), int(y)) in state.scene.free for y, x in zip(*np.nonzero(free), strict=True))
    # The agent's own cell is on the agent channel and nowhere else.
    agent = mapper.channel("agent")
    assert agent.sum() == 1 and agent[state.agent.y, state.agent.x]


def test_observed_objects_are_where_the_simulator_has_them() -> None:
    state = _state()
    mapper = Mapper(state.scene.width, state.scene.height)
    state = _explore(state, mapper)
    objects = mapper.objects()
    assert {c for c, *_ in objects} >= {"CounterTop", "DiningTable", "Fridge"}
    for cls, x, y, oid in objects:
        truth = state.obj(oid)
        assert truth.cls == cls
        assert (x, y) in state.cells_of(oid)
    wire = mapper.observed()
    assert all(isinstance(o.object, ObjectClass) for o in wire)
    # The list is what /complete accepts.
    CompleteRequest(task="Put a mug on the table.", observed=wire)


def test_semantic_map_roundtrips_through_the_wire_codec() -> None:
    state = _state()
    mapper = Mapper(state.scene.width, state.scene.height)
    _explore(state, mapper)
    wire = mapper.semantic_map()
    assert wire.categories == mapper.categories
    assert (wire.height, wire.width) == (state.scene.height, state.scene.width)
    assert np.array_equal(decode_map(wire).astype(np.uint8), mapper.grid)


def test_version_moves_only_when_the_map_grows() -> None:
    state = _state()
    mapper = Mapper(state.scene.width, state.scene.height)
    assert mapper.update(observe(state))
    v = mapper.version
    assert not mapper.update(observe(state))  # the same view again adds nothing
    assert mapper.version == v


def test_a_drawer_seen_from_elsewhere_keeps_the_cell_it_was_first_seen_at() -> None:
    """The simulator shows a long fixture at whichever of its cells is in view; the agent
    reports a container that opens and never moves at one cell, so the completer's 'opened
    in vain at (x, y)' names the same drawer the observed list does later (a drawer that
    seemed to move was proposed again, ALFRED valid_seen CreditCard-Drawer-227)."""
    room = [
        "##########",
        "#DDDDDD..#",
        "#........#",
        "#........#",
        "##########",
    ]
    state = build_state(from_ascii(room), Pose(1, 3, "N"), [])
    mapper = Mapper(state.scene.width, state.scene.height)
    mapper.update(observe(state))
    first = mapper.instances("Drawer")
    shown = set()
    for kind in ("RotateRight", "MoveAhead", "MoveAhead", "MoveAhead", "RotateLeft"):
        state, _ = step(state, LowAction(kind))
        obs = observe(state)
        mapper.update(obs)
        shown |= {(o.x, o.y) for o in obs.objects if o.cls == "Drawer"}
        assert mapper.instances("Drawer") == first
        assert [(o.x, o.y) for o in mapper.observed() if o.object.value == "Drawer"] == [
            first[0][1:]
        ]
    assert len(shown) > 1  # the simulator did show it at other cells
