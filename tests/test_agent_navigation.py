"""A* over (x, y, heading), frontiers and distances on small ASCII grids."""

from __future__ import annotations

import numpy as np
import pytest

from thinkbot.agent.navigation import (
    MOVE_AHEAD,
    GridPose,
    ahead,
    best_look,
    cone_cells,
    facing_poses,
    frontier_cells,
    likeliest_per_step,
    path_distances,
    plan_path,
    pose_distances,
    rotate,
    view_gain,
    window_mass,
)

# '#' blocked, '.' free.
ROOM = """
#######
#.....#
#.###.#
#.#...#
#.#.###
#.....#
#######
"""


def grid(text: str) -> np.ndarray:
    rows = [r for r in text.strip().splitlines()]
    return np.array([[c != "#" for c in r] for r in rows], dtype=bool)


def simulate(start: GridPose, actions: list[str], passable: np.ndarray) -> GridPose:
    pose = start
    for a in actions:
        if a == MOVE_AHEAD:
            x, y = ahead(pose)
            if not passable[y, x]:
                raise AssertionError(f"plan walks into a wall at {(x, y)}")
            pose = GridPose(x, y, pose.heading)
        else:
            pose = GridPose(pose.x, pose.y, rotate(pose.heading, a == "RotateRight"))
    return pose


def test_rotation_cycle() -> None:
    assert rotate("N", True) == "E" and rotate("N", False) == "W"
    h = "S"
    for _ in range(4):
        h = rotate(h, True)
    assert h == "S"


def test_plan_reaches_goal_without_walls_and_is_shortest() -> None:
    passable = grid(ROOM)
    start = GridPose(1, 1, "E")
    goal = GridPose(3, 3, "N")
    plan = plan_path(start, {goal}, passable)
    assert plan is not None
    assert simulate(start, plan, passable) == goal
    # Shortest route: east 4, turn S, south 2, turn W, west 2, turn right to N = 4+1+2+1+2+1.
    assert len(plan) == 11


def test_cell_goals_accept_any_heading() -> None:
    passable = grid(ROOM)
    plan = plan_path(GridPose(1, 1, "S"), {(1, 5)}, passable)
    assert plan == [MOVE_AHEAD] * 4


def test_unreachable_goal_is_none() -> None:
    passable = grid(ROOM)
    passable[3, 3] = False  # wall off the cell (3, 4) from above and below
    passable[5, 3] = False
    assert plan_path(GridPose(1, 1, "E"), {(3, 4)}, passable) is None
    assert plan_path(GridPose(1, 1, "E"), set(), passable) is None


def test_facing_poses_look_at_the_target() -> None:
    passable = grid(ROOM)
    poses = facing_poses([(3, 2)], passable)  # a wall cell inside the room
    assert poses == {GridPose(3, 1, "S"), GridPose(3, 3, "N")}
    for p in poses:
        assert ahead(p) == (3, 2)


def test_frontier_is_free_cells_next_to_unexplored() -> None:
    free = grid(ROOM)
    explored = np.zeros_like(free)
    explored[:, :4] = True
    cells = set(frontier_cells(free & explored, explored))
    assert cells == {(3, 1), (3, 3), (3, 4), (3, 5)}


def test_path_distances_bfs() -> None:
    passable = grid(ROOM)
    dist = path_distances((1, 1), passable)
    assert dist[1, 1] == 0 and dist[5, 1] == 4 and dist[3, 3] == 8
    assert dist[0, 0] == -1
    with pytest.raises(ValueError, match="outside"):
        path_distances((99, 0), passable)


def test_bad_heading_is_rejected() -> None:
    with pytest.raises(ValueError, match="heading"):
        GridPose(0, 0, "up")


def test_window_mass_sums_the_square_around_each_cell() -> None:
    heat = np.zeros((5, 6))
    heat[2, 3] = 1.0
    heat[0, 0] = 0.5
    mass = window_mass(heat, 1)
    assert mass.shape == heat.shape
    assert mass[2, 3] == mass[1, 2] == mass[3, 4] == 1.0
    assert mass[2, 1] == 0.0  # two columns away
    assert mass[1, 1] == 0.5 and mass[0, 0] == 0.5
    np.testing.assert_allclose(window_mass(heat, 0), heat)
    with pytest.raises(ValueError):
        window_mass(heat, -1)


def test_likeliest_per_step_trades_heat_against_walking() -> None:
    passable = grid(ROOM)
    dist = path_distances((1, 1), passable)  # the agent in the top-left corner
    heat = np.zeros(passable.shape)
    heat[2, 2] = 0.3  # a wall-side spot next to the agent, fairly likely
    heat[5, 5] = 1.0  # the likeliest cell, eight steps away
    near = likeliest_per_step(heat, dist, 1, walk_offset=1.0)
    assert near is not None and near[1] == (2, 2)
    assert near[0] in {(1, 1), (2, 1), (1, 2), (1, 3), (3, 1)}  # stands right beside it
    far = likeliest_per_step(heat, dist, 1, walk_offset=50.0)
    assert far is not None and far[1] == (5, 5)
    assert dist[far[0][1], far[0][0]] >= 0 and max(abs(far[0][0] - 5), abs(far[0][1] - 5)) <= 1
    # Heat adds up around a standing cell: a cluster outweighs a lone peak.
    heat[5, 5] = 0.0
    heat[5, 1] = heat[4, 1] = heat[5, 2] = 0.6
    cluster = likeliest_per_step(heat, dist, 1, walk_offset=50.0)
    assert cluster is not None and cluster[0] in {(1, 4), (1, 5), (2, 5)}
    assert likeliest_per_step(np.zeros(passable.shape), dist, 1, walk_offset=1.0) is None
    with pytest.raises(ValueError):
        likeliest_per_step(heat, dist, 1, walk_offset=0.0)


def test_view_gain_sums_the_cone_ahead_and_walls_block_it() -> None:
    blocked = ~grid(ROOM)
    heat = np.zeros(blocked.shape)
    heat[5, 3] = 1.0  # bottom corridor
    gain = view_gain(heat, blocked, 3)
    n, e, s, w = range(4)  # HEADINGS order
    assert gain[e, 5, 1] == 1.0  # two cells ahead along the corridor
    assert gain[w, 5, 1] == 0.0 and gain[n, 5, 1] == 0.0  # behind, and beside
    assert gain[s, 3, 3] == 1.0  # straight down over the free cell between
    assert gain[e, 5, 5] == 0.0  # facing away
    assert gain[e, 5, 0] == 1.0  # three cells ahead, at the range's edge
    heat[3, 3] = 0.5  # behind the wall below the top corridor
    gain = view_gain(heat, blocked, 3)
    assert gain[s, 1, 3] == 0.0  # two cells down, but the wall (3, 2) is between
    assert gain[s, 3, 3] == 1.0 and gain[n, 4, 3] == 0.5
    far = view_gain(heat, blocked, 1)
    assert far[e, 5, 1] == 0.0 and far[e, 5, 2] == 1.0  # range 1 reaches only the next cell
    with pytest.raises(ValueError):
        view_gain(heat, blocked, 0)
    assert set(cone_cells(GridPose(1, 5, "E"), blocked, 2)) >= {(2, 5), (3, 5)}
    assert (3, 3) not in cone_cells(GridPose(3, 1, "S"), blocked, 3)  # behind the wall


def test_best_look_trades_covered_heat_against_actions() -> None:
    passable = grid(ROOM)
    blocked = ~passable
    here = GridPose(1, 1, "N")
    dist = pose_distances(here, passable)
    assert dist[0, 1, 1] == 0 and dist[1, 1, 1] == 1 and dist[2, 1, 1] == 2  # N, E, S here
    assert dist[1, 1, 2] == 2 and dist[2, 2, 1] == 3  # E: turn, move; S: 2 turns, move
    assert dist[0, 2, 2] == -1  # a wall
    heat = np.zeros(passable.shape)
    heat[1, 3] = 0.3  # along the top corridor: a turn right sees it
    heat[5, 5] = 1.0  # the likeliest cell, far
    gain = view_gain(heat, blocked, 3)
    assert best_look(gain, dist, walk_offset=1.0) == GridPose(1, 1, "E")
    far = best_look(gain, dist, walk_offset=100.0)
    assert far is not None and gain[2, far.y, far.x] + gain[1, far.y, far.x] >= 1.0
    assert best_look(np.zeros_like(gain), dist, walk_offset=1.0) is None
    # The pose the agent is in is no look: it has seen that already.
    only_here = np.zeros_like(gain)
    only_here[0, 1, 1] = 5.0
    assert best_look(only_here, dist, walk_offset=1.0) is None
    with pytest.raises(ValueError):
        best_look(gain, dist, walk_offset=0.0)
