"""Grid navigation: A* over (x, y, heading) with the agent's own actions as edges.

The planner knows only the agent's map: cells marked as obstacles are never entered,
cells known to be free are entered, and unknown cells are entered only when the caller
allows it (optimistic planning toward unexplored space). The executor re-plans after
every step whose observation changed the map, so an optimistic path through an unknown
cell that turns out to be a wall is corrected as soon as the wall is seen.

Coordinates follow the wire contract: x = column, y = row, origin top-left; heading N
faces decreasing y.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache

import numpy as np

HEADINGS: tuple[str, ...] = ("N", "E", "S", "W")  # clockwise order
DELTAS: dict[str, tuple[int, int]] = {"N": (0, -1), "E": (1, 0), "S": (0, 1), "W": (-1, 0)}

MOVE_AHEAD = "MoveAhead"
ROTATE_LEFT = "RotateLeft"
ROTATE_RIGHT = "RotateRight"


@dataclass(frozen=True, order=True)
class GridPose:
    """An agent pose on the grid: cell (x, y) and heading."""

    x: int
    y: int
    heading: str

    def __post_init__(self) -> None:
        if self.heading not in DELTAS:
            raise ValueError(f"heading must be one of N, E, S, W, not {self.heading!r}")


def rotate(heading: str, right: bool) -> str:
    """The heading after one 90-degree turn."""
    i = HEADINGS.index(heading)
    return HEADINGS[(i + (1 if right else -1)) % 4]


def ahead(pose: GridPose) -> tuple[int, int]:
    """The cell the agent faces."""
    dx, dy = DELTAS[pose.heading]
    return pose.x + dx, pose.y + dy


def facing_poses(cells: Iterable[tuple[int, int]], passable: np.ndarray) -> set[GridPose]:
    """Poses on a passable cell 4-adjacent to one of ``cells`` and facing it.

    This is how the agent gets an object "in front and within reach": it stands next to
    the object's cell and looks at it.
    """
    h, w = passable.shape
    targets = set(cells)
    poses: set[GridPose] = set()
    for tx, ty in targets:
        for heading, (dx, dy) in DELTAS.items():
            # Standing at (tx - dx, ty - dy) and facing `heading` looks at (tx, ty).
            sx, sy = tx - dx, ty - dy
            if 0 <= sx < w and 0 <= sy < h and passable[sy, sx] and (sx, sy) not in targets:
                poses.add(GridPose(sx, sy, heading))
    return poses


def plan_path(
    start: GridPose,
    goals: set[GridPose] | set[tuple[int, int]],
    passable: np.ndarray,
    *,
    max_expansions: int = 200_000,
) -> list[str] | None:
    """The shortest action sequence from ``start`` to any goal, or None when none is reachable.

    ``goals`` holds either poses (position and heading must match) or bare cells (any
    heading). ``passable`` is a (H, W) bool array; the start cell counts as passable
    (the agent stands there). Every action costs 1, as in the simulator's path length.
    """
    if passable.ndim != 2:
        raise ValueError(f"passable must be (H, W), got shape {passable.shape}")
    if not goals:
        return None
    h, w = passable.shape
    goal_poses = {g for g in goals if isinstance(g, GridPose)}
    goal_cells = {(g.x, g.y) for g in goal_poses} | {g for g in goals if isinstance(g, tuple)}
    cells_only = {g for g in goals if isinstance(g, tuple)}

    def is_goal(p: GridPose) -> bool:
        return p in goal_poses or (p.x, p.y) in cells_only

    def heuristic(p: GridPose) -> int:
        # Manhattan distance to the nearest goal cell: admissible (one move per cell).
        return min(abs(p.x - gx) + abs(p.y - gy) for gx, gy in goal_cells)

    if is_goal(start):
        return []
    counter = 0
    frontier: list[tuple[int, int, int, GridPose]] = [(heuristic(start), 0, counter, start)]
    parent: dict[GridPose, tuple[GridPose, str] | None] = {start: None}
    cost: dict[GridPose, int] = {start: 0}
    expansions = 0
    while frontier:
        _, g, _, pose = heapq.heappop(frontier)
        if g > cost.get(pose, g):
            continue
        if is_goal(pose):
            actions: list[str] = []
            node = pose
            while (link := parent[node]) is not None:
                node, action = link
                actions.append(action)
            return actions[::-1]
        expansions += 1
        if expansions > max_expansions:
            return None
        nx, ny = ahead(pose)
        successors: list[tuple[GridPose, str]] = [
            (GridPose(pose.x, pose.y, rotate(pose.heading, False)), ROTATE_LEFT),
            (GridPose(pose.x, pose.y, rotate(pose.heading, True)), ROTATE_RIGHT),
        ]
        if 0 <= nx < w and 0 <= ny < h and passable[ny, nx]:
            successors.append((GridPose(nx, ny, pose.heading), MOVE_AHEAD))
        for nxt, action in successors:
            ng = g + 1
            if ng < cost.get(nxt, 1 << 30):
                cost[nxt] = ng
                parent[nxt] = (pose, action)
                counter += 1
                heapq.heappush(frontier, (ng + heuristic(nxt), ng, counter, nxt))
    return None


def frontier_cells(known_free: np.ndarray, explored: np.ndarray) -> list[tuple[int, int]]:
    """Known free cells with at least one unexplored 4-neighbour: the edge of the known map."""
    if known_free.shape != explored.shape:
        raise ValueError(f"shape mismatch: {known_free.shape} vs {explored.shape}")
    unknown = ~explored
    h, w = unknown.shape
    padded = np.pad(unknown, 1, constant_values=False)
    near_unknown = (
        padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
    )  # (H, W)
    ys, xs = np.nonzero(known_free & near_unknown)
    del h, w
    return [(int(x), int(y)) for x, y in zip(xs, ys, strict=True)]


def path_distances(start: tuple[int, int], passable: np.ndarray) -> np.ndarray:
    """Breadth-first cell distances from ``start`` over passable cells; -1 where unreachable."""
    h, w = passable.shape
    dist = np.full((h, w), -1, dtype=np.int32)
    sx, sy = start
    if not (0 <= sx < w and 0 <= sy < h):
        raise ValueError(f"start {start} is outside the {w}x{h} grid")
    dist[sy, sx] = 0
    queue = [(sx, sy)]
    head = 0
    while head < len(queue):
        x, y = queue[head]
        head += 1
        for dx, dy in DELTAS.values():
            nx, ny = x + dx, y + dy
            if 0 <= nx < w and 0 <= ny < h and passable[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = dist[y, x] + 1
                queue.append((nx, ny))
    return dist


def pose_distances(start: GridPose, passable: np.ndarray) -> np.ndarray:
    """(4, H, W), headings in ``HEADINGS`` order: the fewest actions (turns and moves) from
    ``start`` to each pose over passable cells; -1 where unreachable. The start's cell
    counts as passable."""
    h, w = passable.shape
    dist = np.full((len(HEADINGS), h, w), -1, dtype=np.int32)
    moves = [DELTAS[hd] for hd in HEADINGS]
    i0 = HEADINGS.index(start.heading)
    dist[i0, start.y, start.x] = 0
    queue = [(i0, start.x, start.y)]
    head = 0
    while head < len(queue):
        i, x, y = queue[head]
        head += 1
        d = dist[i, y, x] + 1
        dx, dy = moves[i]
        nx, ny = x + dx, y + dy
        for j, cx, cy in ((i, nx, ny), ((i + 1) % 4, x, y), ((i + 3) % 4, x, y)):
            if 0 <= cx < w and 0 <= cy < h and dist[j, cy, cx] < 0:
                if (cx, cy) != (x, y) and not passable[cy, cx]:
                    continue
                dist[j, cy, cx] = d
                queue.append((j, cx, cy))
    return dist


def window_mass(heat: np.ndarray, radius: int) -> np.ndarray:
    """(H, W): the sum of ``heat`` over the (2r+1)^2 square around each cell (zeros outside)."""
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    k = 2 * radius + 1
    padded = np.pad(heat.astype(np.float64), radius)
    integral = np.pad(padded.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    return integral[k:, k:] - integral[:-k, k:] - integral[k:, :-k] + integral[:-k, :-k]


def likeliest_per_step(
    heat: np.ndarray, dist: np.ndarray, radius: int, walk_offset: float
) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Where to look next over the whole heatmap: (the cell to stand at, the likeliest cell
    around it), or None when no reachable cell has heat around it.

    Every reachable cell competes: its score is the heat within ``radius`` of it (what a
    look around from there shows up close) over (the steps to walk there + ``walk_offset``).
    The offset sets the trade: near 0, the nearest plausible spot wins; large, the likeliest
    region anywhere on the map. ``dist`` is ``path_distances``' output (-1 = unreachable).
    """
    if heat.shape != dist.shape:
        raise ValueError(f"heat {heat.shape} and dist {dist.shape} differ in shape")
    if walk_offset <= 0:
        raise ValueError(f"walk_offset must be > 0, got {walk_offset}")
    mass = window_mass(heat, radius)
    ok = (dist >= 0) & (mass > 0)
    if not ok.any():
        return None
    utility = np.where(ok, mass / (np.maximum(dist, 0) + walk_offset), -1.0)
    y, x = (int(v) for v in np.unravel_index(int(np.argmax(utility)), utility.shape))
    y0, x0 = max(0, y - radius), max(0, x - radius)
    window = heat[y0 : y + radius + 1, x0 : x + radius + 1]
    fy, fx = np.unravel_index(int(np.argmax(window)), window.shape)
    return (x, y), (x0 + int(fx), y0 + int(fy))


@cache
def _cone(heading: str, radius: int) -> list[tuple[int, int, tuple[tuple[int, int], ...]]]:
    """(dx, dy, the cells strictly between) for every cell of the 90-degree cone ahead of
    ``heading`` (forward distance f >= 1, lateral |l| <= f) within ``radius`` cells."""
    fx, fy = DELTAS[heading]
    sx, sy = -fy, fx  # the heading's sideways direction
    out = []
    for f in range(1, radius + 1):
        for lat in range(-f, f + 1):
            if f * f + lat * lat > radius * radius:
                continue
            n = max(f, abs(lat))
            between = tuple(
                dict.fromkeys(
                    (
                        round(f * t / n) * fx + round(lat * t / n) * sx,
                        round(f * t / n) * fy + round(lat * t / n) * sy,
                    )
                    for t in range(1, n)
                )
            )
            out.append((f * fx + lat * sx, f * fy + lat * sy, between))
    return out


def _shift(a: np.ndarray, dx: int, dy: int, fill: float | bool) -> np.ndarray:
    """``out[y, x] = a[y + dy, x + dx]``, ``fill`` where that falls outside ``a``."""
    h, w = a.shape
    out = np.full_like(a, fill)
    ys, ye = max(0, -dy), min(h, h - dy)
    xs, xe = max(0, -dx), min(w, w - dx)
    if ys < ye and xs < xe:
        out[ys:ye, xs:xe] = a[ys + dy : ye + dy, xs + dx : xe + dx]
    return out


def view_gain(heat: np.ndarray, blocked: np.ndarray, radius: int) -> np.ndarray:
    """(4, H, W), headings in ``HEADINGS`` order: the heat a look from each pose would
    cover, summed over the cells of the 90-degree cone ahead within ``radius`` cells whose
    line of sight crosses no ``blocked`` cell (the target cell itself may be blocked: a
    counter is seen). Ray-cast over the agent's own map, as a robot does: unknown cells
    do not block."""
    if heat.shape != blocked.shape:
        raise ValueError(f"heat {heat.shape} and blocked {blocked.shape} differ in shape")
    if radius < 1:
        raise ValueError(f"radius must be >= 1, got {radius}")
    heat = heat.astype(np.float64)
    clear_at: dict[tuple[int, int], np.ndarray] = {}  # offset -> 1.0 where not blocked there

    def clear(dx: int, dy: int) -> np.ndarray:
        if (dx, dy) not in clear_at:
            clear_at[dx, dy] = (~_shift(blocked, dx, dy, True)).astype(np.float64)
        return clear_at[dx, dy]

    out = np.zeros((len(HEADINGS), *heat.shape))
    for i, heading in enumerate(HEADINGS):
        for dx, dy, between in _cone(heading, radius):
            seen = _shift(heat, dx, dy, 0.0)
            for bx, by in between:
                seen *= clear(bx, by)
            out[i] += seen
    return out


def in_view(poses: np.ndarray, blocked: np.ndarray, radius: int) -> np.ndarray:
    """(H, W): the cells some look from ``poses`` ((4, H, W) bool, ``HEADINGS`` order)
    would show, by ``view_gain``'s cone and line of sight (its transpose: a cell is shown
    when a pose it lies ahead of sees it)."""
    if poses.shape[1:] != blocked.shape:
        raise ValueError(f"poses {poses.shape} and blocked {blocked.shape} differ in shape")
    shown = np.zeros(blocked.shape, dtype=bool)
    for i, heading in enumerate(HEADINGS):
        if not poses[i].any():
            continue
        for dx, dy, between in _cone(heading, radius):
            sees = poses[i].copy()
            for bx, by in between:
                sees &= ~_shift(blocked, bx, by, True)
            shown |= _shift(sees, -dx, -dy, False)
    return shown


def best_look(gain: np.ndarray, dist: np.ndarray, walk_offset: float) -> GridPose | None:
    """The pose whose look covers the most heat per action spent getting there, or None
    when no reachable pose covers any. ``gain`` is ``view_gain``'s output, ``dist``
    ``pose_distances``' (-1 = unreachable); the current pose (0 actions) is not a look."""
    if walk_offset <= 0:
        raise ValueError(f"walk_offset must be > 0, got {walk_offset}")
    if gain.shape != dist.shape:
        raise ValueError(f"gain {gain.shape} and dist {dist.shape} differ in shape")
    ok = (dist > 0) & (gain > 0)
    utility = np.where(ok, gain / (np.maximum(dist, 0) + walk_offset), -1.0)
    i, y, x = (int(v) for v in np.unravel_index(int(np.argmax(utility)), utility.shape))
    if utility[i, y, x] <= 0:
        return None
    return GridPose(x, y, HEADINGS[i])


def cone_cells(pose: GridPose, blocked: np.ndarray, radius: int) -> list[tuple[int, int]]:
    """The cells a look from ``pose`` covers under ``view_gain``'s model."""
    h, w = blocked.shape

    def clear(x: int, y: int) -> bool:
        return 0 <= x < w and 0 <= y < h and not blocked[y, x]

    return [
        (pose.x + dx, pose.y + dy)
        for dx, dy, between in _cone(pose.heading, radius)
        if 0 <= pose.x + dx < w
        and 0 <= pose.y + dy < h
        and all(clear(pose.x + bx, pose.y + by) for bx, by in between)
    ]
