"""Procedural room layouts, one generator family per style.

A layout is a rectangle of walls with fixtures placed along the walls (counter runs with cabinets,
drawers, sink, stove, microwave and fridge in kitchens; beds, desks, shelves... elsewhere) and
free-standing pieces (dining tables, coffee tables, islands). Styles differ in the generator
itself, so unseen splits see arrangements the training pool never had:

- ``A`` (train and the seen splits): runs on two or three adjacent walls (L and U kitchens),
  furniture against any wall;
- ``B`` (valid_unseen): galley rooms, elongated, runs on two opposite walls plus an island;
- ``C`` (test_unseen): L-shaped rooms (a walled-off corner), one long run plus a central island.

Every layout is checked: the free floor is one connected region and every fixture can be reached
from it; pieces that would break either are dropped.
"""

from __future__ import annotations

import random
from collections import deque
from functools import lru_cache

from thinkbot.sim.capabilities import ROOM_TYPES
from thinkbot.sim.expert import reach_poses
from thinkbot.sim.world import Cell, Fixture, Scene

STYLES: tuple[str, ...] = ("A", "B", "C")

# Side lengths in cells, walls included. ALFRED's floor plans (reachable area of gen/layouts
# plus the wall ring) measure, median (max): kitchens 15x16 (31x28), living rooms 23x19 (33x37),
# bedrooms 15x15 (23x31), bathrooms 11x11 (16x16).
_SIZES: dict[str, tuple[int, int]] = {
    "kitchen": (13, 22),
    "living_room": (16, 28),
    "bedroom": (12, 22),
    "bathroom": (10, 15),
}


class _Grid:
    def __init__(self, width: int, height: int, walls: set[Cell]) -> None:
        self.width, self.height = width, height
        self.walls = walls
        self.taken: dict[Cell, int] = {}
        self.items: list[tuple[str, list[Cell]]] = []

    def interior(self, c: Cell) -> bool:
        return 0 < c[0] < self.width - 1 and 0 < c[1] < self.height - 1 and c not in self.walls

    def is_open(self, c: Cell) -> bool:
        return self.interior(c) and c not in self.taken

    def free_cells(self) -> set[Cell]:
        return {
            (x, y) for y in range(self.height) for x in range(self.width) if self.is_open((x, y))
        }

    def connected(self, extra: set[Cell]) -> bool:
        """Whether the free floor stays one region (and roomy) with ``extra`` cells taken."""
        free = self.free_cells() - extra
        if len(free) < 12:
            return False
        start = next(iter(free))
        seen = {start}
        q = deque([start])
        while q:
            x, y = q.popleft()
            for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if n in free and n not in seen:
                    seen.add(n)
                    q.append(n)
        return len(seen) == len(free)

    def touches_free(self, cells: list[Cell], extra: set[Cell]) -> bool:
        free = self.free_cells() - extra
        return any(
            n in free for x, y in cells for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
        )

    def add(self, cls: str, cells: list[Cell], *, check: bool = True) -> bool:
        if not cells or any(not self.is_open(c) for c in cells):
            return False
        extra = set(cells)
        if check and not (self.connected(extra) and self.touches_free(cells, extra)):
            return False
        for c in cells:
            self.taken[c] = len(self.items)
        self.items.append((cls, cells))
        return True


def _side_cells(g: _Grid, side: str) -> list[Cell]:
    """Interior cells along one wall, clockwise (corners belong to the N and S sides), so the
    sides N, E, S, W in that order form one continuous run around the room."""
    w, h = g.width, g.height
    cells = {
        "N": [(x, 1) for x in range(1, w - 1)],
        "E": [(w - 2, y) for y in range(2, h - 2)],
        "S": [(x, h - 2) for x in range(w - 2, 0, -1)],
        "W": [(1, y) for y in range(h - 3, 1, -1)],
    }[side]
    return [c for c in cells if g.interior(c)]


def _against_wall(
    g: _Grid, rng: random.Random, cls: str, length: int, depth: int, sides: list[str]
) -> bool:
    """Places a ``length`` x ``depth`` piece with its back to one of ``sides``; False if no room."""
    options = []
    for side in sides:
        line = _side_cells(g, side)
        for i in range(len(line) - length + 1):
            base = line[i : i + length]
            inward = {"N": (0, 1), "S": (0, -1), "W": (1, 0), "E": (-1, 0)}[side]
            cells = [(x + inward[0] * d, y + inward[1] * d) for x, y in base for d in range(depth)]
            options.append(cells)
    rng.shuffle(options)
    return any(g.add(cls, cells) for cells in options[:40])


def _island(g: _Grid, rng: random.Random, cls: str, w: int, h: int, margin: int = 2) -> bool:
    options = []
    for y0 in range(1 + margin, g.height - 1 - margin - h + 1):
        for x0 in range(1 + margin, g.width - 1 - margin - w + 1):
            cells = [(x0 + dx, y0 + dy) for dy in range(h) for dx in range(w)]
            ring = {
                (x, y) for x in range(x0 - 1, x0 + w + 1) for y in range(y0 - 1, y0 + h + 1)
            } - set(cells)
            if all(g.is_open(c) for c in ring):
                options.append(cells)
    rng.shuffle(options)
    return any(g.add(cls, cells) for cells in options[:30])


def _run(g: _Grid, rng: random.Random, blocks: list[tuple[str, int]], sides: list[str]) -> None:
    """Lays a kitchen run of blocks along consecutive sides; merges nothing, checks as it goes."""
    path: list[Cell] = []
    for side in sides:
        path.extend(c for c in _side_cells(g, side) if c not in path)
    i = rng.randrange(0, 2)
    for cls, n in blocks:
        while i < len(path) and not g.is_open(path[i]):
            i += 1
        cells = path[i : i + n]
        if len(cells) < n:
            continue  # a smaller block later may still fit
        if not g.add(cls, cells):
            i += 1
            continue
        i += n
        if rng.random() < 0.08:
            i += 1  # an occasional gap of floor (a door, a bin's spot)


def _kitchen_blocks(rng: random.Random, budget: int) -> list[tuple[str, int]]:
    n_cab = rng.randint(5, 9)
    n_drawer = rng.randint(2, 5)
    n_burner = rng.choice((2, 2, 4))
    middle: list[tuple[str, int]] = [("SinkBasin", 1), ("Microwave", 1)]
    middle += [("Cabinet", 1)] * n_cab + [("Drawer", 1)] * n_drawer
    middle += [("CounterTop", rng.randint(2, 4)) for _ in range(rng.randint(2, 3))]
    if rng.random() < 0.7:
        middle.append(("CoffeeMachine", 1))
    rng.shuffle(middle)
    # The stove is a pair (or two pairs) of burners side by side, with counter beside it.
    at = rng.randrange(len(middle) + 1)
    middle[at:at] = [("StoveBurner", 1)] * n_burner + [("CounterTop", rng.randint(1, 3))]
    blocks = [("Fridge", rng.choice((1, 2))), *middle]
    total = 0
    out: list[tuple[str, int]] = []
    essential = {"Fridge", "SinkBasin", "Microwave", "StoveBurner"}
    for cls, n in blocks:
        if total + n > budget and cls not in essential:
            continue
        out.append((cls, n))
        total += n
    if rng.random() < 0.5:
        out.reverse()  # fridge at the end of the run instead of the start
    return out


def _kitchen(g: _Grid, rng: random.Random, style: str) -> None:
    sides: list[str]
    if style == "A":
        start = rng.choice(("N", "E", "S", "W"))
        order = {
            "N": ["N", "E", "S"],
            "E": ["E", "S", "W"],
            "S": ["S", "W", "N"],
            "W": ["W", "N", "E"],
        }
        sides = order[start][: rng.choice((2, 3))]
        budget = sum(len(_side_cells(g, s)) for s in sides) - 2
        _run(g, rng, _kitchen_blocks(rng, budget), sides)
        if rng.random() < 0.75:
            _island(g, rng, "DiningTable", rng.choice((2, 3)), 2)
    elif style == "B":
        pair = rng.choice((["N", "S"], ["W", "E"]))
        blocks = _kitchen_blocks(rng, sum(len(_side_cells(g, s)) for s in pair) - 2)
        half = len(blocks) // 2
        _run(g, rng, blocks[:half], [pair[0]])
        _run(g, rng, blocks[half:], [pair[1]])
        _island(g, rng, "CounterTop", rng.choice((2, 3)), 1, margin=2)
        if rng.random() < 0.5:
            _island(g, rng, "DiningTable", 2, 2)
    else:
        side = rng.choice(("N", "S", "W", "E"))
        blocks = _kitchen_blocks(rng, len(_side_cells(g, side)) + 6)
        essential = [b for b in blocks if b[0] in {"Fridge", "StoveBurner", "Microwave"}]
        rest = [b for b in blocks if b not in essential]
        _run(g, rng, essential + rest, [side, {"N": "E", "E": "S", "S": "W", "W": "N"}[side]])
        _island(g, rng, "CounterTop", 3, 2, margin=2)
        if rng.random() < 0.6:
            _island(g, rng, "DiningTable", 2, 2)
    if rng.random() < 0.8:
        _against_wall(g, rng, "GarbageCan", 1, 1, ["N", "S", "E", "W"])
    if rng.random() < 0.3:
        _against_wall(g, rng, "Shelf", 2, 1, ["N", "S", "E", "W"])
    if rng.random() < 0.12:
        _island(g, rng, "SideTable", 1, 1, margin=1)


def _furniture(
    g: _Grid, rng: random.Random, pieces: list[tuple[str, int, int, float]], sides: list[str]
) -> None:
    """Places (cls, length, depth, probability) pieces against the walls in ``sides``."""
    for cls, length, depth, p in pieces:
        if rng.random() < p:
            _against_wall(g, rng, cls, length, depth, sides) or _against_wall(
                g, rng, cls, length, depth, ["N", "S", "E", "W"]
            )


def _living_room(g: _Grid, rng: random.Random, style: str, sides: list[str]) -> None:
    _furniture(g, rng, [("Sofa", rng.choice((3, 4)), 2, 1.0), ("TVStand", 3, 1, 0.55)], sides)
    _island(g, rng, "CoffeeTable", rng.choice((2, 3)), 2, margin=2 if style != "C" else 1)
    pieces: list[tuple[str, int, int, float]] = [
        ("ArmChair", 2, 2, 0.8),
        ("ArmChair", 2, 2, 0.4),
        ("SideTable", 1, 1, 0.9),
        ("SideTable", 1, 1, 0.6),
        ("Shelf", 2, 1, 0.8),
        ("Shelf", 2, 1, 0.5),
        ("Dresser", 2, 1, 0.4),
        ("Drawer", 1, 1, 0.8),
        ("Drawer", 1, 1, 0.7),
        ("Drawer", 1, 1, 0.5),
        ("GarbageCan", 1, 1, 0.4),
        ("FloorLamp", 1, 1, 0.5),
        ("Cabinet", 1, 1, 0.4),
        ("Safe", 1, 1, 0.1),
        ("Ottoman", 1, 1, 0.15),
    ]
    _furniture(g, rng, pieces, sides)
    if rng.random() < 0.6:
        _island(g, rng, "DiningTable", 2, 3 if style != "B" else 2, margin=2)


def _bedroom(g: _Grid, rng: random.Random, style: str, sides: list[str]) -> None:
    _furniture(g, rng, [("Bed", 3, rng.choice((3, 4)), 1.0)], sides)
    pieces: list[tuple[str, int, int, float]] = [
        ("SideTable", 1, 1, 0.9),
        ("SideTable", 1, 1, 0.4),
        ("Desk", rng.choice((2, 3)), 2, 0.75),
        ("Dresser", rng.choice((2, 3)), 1, 0.6),
        ("Shelf", 2, 1, 0.9),
        ("Shelf", 2, 1, 0.6),
        ("Drawer", 1, 1, 0.9),
        ("Drawer", 1, 1, 0.8),
        ("Drawer", 1, 1, 0.7),
        ("Drawer", 1, 1, 0.5),
        ("ArmChair", 2, 2, 0.35),
        ("GarbageCan", 1, 1, 0.3),
        ("Safe", 1, 1, 0.12),
        ("FloorLamp", 1, 1, 0.3),
        ("Cabinet", 1, 1, 0.3),
    ]
    _furniture(g, rng, pieces, sides)
    if style == "B" and rng.random() < 0.5:
        _island(g, rng, "DiningTable", 2, 2, margin=2)


def _bathroom(g: _Grid, rng: random.Random, style: str, sides: list[str]) -> None:
    blocks: list[tuple[str, int]] = [("CounterTop", rng.randint(1, 2)), ("SinkBasin", 1)]
    if rng.random() < 0.4:
        blocks += [("SinkBasin", 1)]
    blocks += [("Cabinet", 1)] * rng.randint(1, 3) + [("Drawer", 1)] * rng.randint(1, 3)
    rng.shuffle(blocks)
    blocks.insert(0, ("CounterTop", 1))
    _run(g, rng, blocks, sides[:1])
    _furniture(
        g,
        rng,
        [
            ("BathtubBasin", 4, 2, 0.75),
            ("Toilet", 1, 2, 1.0),
            ("TowelHolder", 1, 1, 0.8),
            ("HandTowelHolder", 1, 1, 0.8),
            ("ToiletPaperHanger", 1, 1, 0.8),
            ("GarbageCan", 1, 1, 0.6),
            ("Shelf", 1, 1, 0.3),
        ],
        sides[1:] or sides,
    )


def _notch(g: _Grid, rng: random.Random) -> None:
    """Walls off one corner rectangle: an L-shaped room."""
    w = rng.randint(3, max(3, g.width // 3))
    h = rng.randint(3, max(3, g.height // 3))
    corner = rng.choice(("NE", "NW", "SE", "SW"))
    xs = range(g.width - 1 - w, g.width - 1) if "E" in corner else range(1, 1 + w)
    ys = range(1, 1 + h) if "N" in corner else range(g.height - 1 - h, g.height - 1)
    for x in xs:
        for y in ys:
            g.walls.add((x, y))


_ESSENTIAL: dict[str, tuple[tuple[str, int, int], ...]] = {
    "kitchen": (
        ("Fridge", 1, 1),
        ("SinkBasin", 1, 1),
        ("Microwave", 1, 1),
        ("StoveBurner", 2, 1),
        ("CounterTop", 2, 1),
        ("Cabinet", 1, 1),
    ),
    "living_room": (("Sofa", 3, 2), ("SideTable", 1, 1)),
    "bedroom": (("Bed", 3, 3), ("SideTable", 1, 1)),
    "bathroom": (("SinkBasin", 1, 1), ("Toilet", 1, 2), ("CounterTop", 1, 1)),
}


@lru_cache(maxsize=128)
def generate_scene(room_type: str, style: str, seed: int) -> Scene:
    """A deterministic layout for (room type, style, seed); cached, so treat it as immutable."""
    if room_type not in ROOM_TYPES:
        raise ValueError(f"unknown room type {room_type!r}")
    if style not in STYLES:
        raise ValueError(f"unknown layout style {style!r}; expected one of {STYLES}")
    rng = random.Random(f"layout:{room_type}:{style}:{seed}")
    lo, hi = _SIZES[room_type]
    if style == "B":
        long, short = rng.randint(hi - 3, hi), rng.randint(lo - 1, lo + 1)
        width, height = (long, short) if rng.random() < 0.5 else (short, long)
        width, height = max(width, 10), max(height, 10)
    else:
        width, height = rng.randint(lo, hi), rng.randint(lo, hi)
    walls = {
        (x, y)
        for x in range(width)
        for y in range(height)
        if x in (0, width - 1) or y in (0, height - 1)
    }
    g = _Grid(width, height, walls)
    if style == "C":
        _notch(g, rng)
    sides = ["N", "E", "S", "W"]
    rng.shuffle(sides)
    if style == "B":
        sides = rng.choice((["N", "S"], ["E", "W"]))
    {"kitchen": lambda: _kitchen(g, rng, style)}.get(
        room_type,
        lambda: {"living_room": _living_room, "bedroom": _bedroom, "bathroom": _bathroom}[
            room_type
        ](g, rng, style, sides),
    )()
    # Every room of a type has its defining fixtures (ALFRED kitchens all have a fridge, a
    # microwave and a sink): if the run had no room left for one, it goes against any wall.
    have = {cls for cls, _ in g.items}
    for cls, length, depth in _ESSENTIAL[room_type]:
        if cls not in have:
            _against_wall(g, rng, cls, length, depth, ["N", "E", "S", "W"])
    # Fixture ids numbered per class in reading order of their first cell, like "Cabinet|3".
    order = sorted(g.items, key=lambda it: (min(c[1] for c in it[1]), min(c[0] for c in it[1])))
    counts: dict[str, int] = {}
    fixtures = []
    for cls, cells in order:
        counts[cls] = counts.get(cls, 0) + 1
        fixtures.append(
            Fixture(f"{cls}|{counts[cls]}", cls, tuple(sorted(cells, key=lambda c: (c[1], c[0]))))
        )
    scene = Scene(
        f"{room_type}-{style}-{seed}",
        room_type,
        width,
        height,
        frozenset(g.walls),
        tuple(fixtures),
        style,
    )
    unreachable = [f.id for f in fixtures if not reach_poses(scene, f.cells)]
    if unreachable:
        kept = tuple(f for f in fixtures if f.id not in unreachable)
        scene = Scene(scene.scene_id, room_type, width, height, scene.walls, kept, style)
    return scene
