"""GridHome's world as plain frozen data: scenes (the fixed layout) and states (what changes).

Coordinates: a cell is ``(x, y)`` with x = column and y = row, origin top-left; heading ``N`` faces
decreasing y. One cell is ``CELL_M`` = 0.25 m, ALFRED's step size.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from thinkbot.sim.capabilities import CLASSES

CELL_M = 0.25
HEADINGS: tuple[str, ...] = ("N", "E", "S", "W")
# Unit step per heading, as (dx, dy).
HEADING_DELTA: dict[str, tuple[int, int]] = {"N": (0, -1), "E": (1, 0), "S": (0, 1), "W": (-1, 0)}

Cell = tuple[int, int]


@dataclass(frozen=True, slots=True)
class Pose:
    x: int
    y: int
    heading: str

    def __post_init__(self) -> None:
        if self.heading not in HEADING_DELTA:
            raise ValueError(f"heading must be one of N, E, S, W, not {self.heading!r}")

    @property
    def cell(self) -> Cell:
        return (self.x, self.y)


@dataclass(frozen=True)
class Fixture:
    """A receptacle or piece of furniture occupying one or more cells (a counter is a run)."""

    id: str
    cls: str
    cells: tuple[Cell, ...]


@dataclass(frozen=True)
class Scene:
    """The fixed layout of one room. Walls and fixtures block walking; the rest is free floor.

    Derived lookups (``owner``, ``free``, ``occluding``) are computed once; ``cache`` holds
    per-scene visibility tables filled lazily by perception (never compared or hashed).
    """

    scene_id: str
    room_type: str
    width: int
    height: int
    walls: frozenset[Cell]
    fixtures: tuple[Fixture, ...]
    style: str = ""
    owner: Mapping[Cell, str] = field(init=False, compare=False, repr=False)
    free: frozenset[Cell] = field(init=False, compare=False, repr=False)
    occluding: frozenset[Cell] = field(init=False, compare=False, repr=False)
    fixture_by_id: Mapping[str, Fixture] = field(init=False, compare=False, repr=False)
    cache: dict[Any, Any] = field(
        init=False, compare=False, repr=False, hash=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        if not (4 <= self.width <= 64 and 4 <= self.height <= 64):
            raise ValueError(f"scene size {self.width}x{self.height} outside 4..64")
        owner: dict[Cell, str] = {}
        by_id: dict[str, Fixture] = {}
        occluding = set(self.walls)
        for fx in self.fixtures:
            if fx.cls not in CLASSES or not CLASSES[fx.cls].fixture:
                raise ValueError(f"{fx.id}: {fx.cls!r} is not a fixture class")
            if fx.id in by_id:
                raise ValueError(f"duplicate fixture id {fx.id}")
            if not fx.cells:
                raise ValueError(f"{fx.id} occupies no cell")
            by_id[fx.id] = fx
            for c in fx.cells:
                if not self.in_bounds(c):
                    raise ValueError(
                        f"{fx.id} cell {c} outside the {self.width}x{self.height} grid"
                    )
                if c in owner or c in self.walls:
                    raise ValueError(f"{fx.id} cell {c} already taken by {owner.get(c, 'a wall')}")
                owner[c] = fx.id
                if CLASSES[fx.cls].tall:
                    occluding.add(c)
        free = frozenset(
            (x, y)
            for y in range(self.height)
            for x in range(self.width)
            if (x, y) not in owner and (x, y) not in self.walls
        )
        object.__setattr__(self, "owner", owner)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "occluding", frozenset(occluding))
        object.__setattr__(self, "fixture_by_id", by_id)

    def in_bounds(self, c: Cell) -> bool:
        return 0 <= c[0] < self.width and 0 <= c[1] < self.height

    @property
    def blocked(self) -> frozenset[Cell]:
        return frozenset(self.walls | set(self.owner))


@dataclass(frozen=True, slots=True)
class ObjectState:
    """One object instance (fixtures too: their open/on state changes).

    ``parent`` is the receptacle it sits in or on (None for fixtures and for the held object);
    ``cell`` is where it is (None while held, or inside a held receptacle).
    """

    id: str
    cls: str
    parent: str | None
    cell: Cell | None
    is_open: bool = False
    is_on: bool = False
    is_sliced: bool = False
    is_hot: bool = False
    is_cold: bool = False
    is_clean: bool = False


@dataclass(frozen=True)
class State:
    """Everything that changes during an episode. Cheap to copy: tuples plus a shared index."""

    scene: Scene
    agent: Pose
    objects: tuple[ObjectState, ...]
    holding: str | None = None
    step: int = 0
    failures: int = 0
    index: Mapping[str, int] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not self.index:
            object.__setattr__(self, "index", {o.id: i for i, o in enumerate(self.objects)})
        if len(self.index) != len(self.objects):
            raise ValueError("object ids must be unique")

    def evolve(self, **changes: Any) -> State:
        """``dataclasses.replace`` without re-running validation: for the dynamics' hot path,
        which only changes the pose, counters, holding or objects of a valid state."""
        new = object.__new__(State)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    def obj(self, object_id: str) -> ObjectState:
        """The object with this id; raises KeyError naming it if unknown."""
        try:
            return self.objects[self.index[object_id]]
        except KeyError:
            raise KeyError(f"unknown object id {object_id!r}") from None

    def has(self, object_id: str) -> bool:
        return object_id in self.index

    def with_objects(self, changed: Iterable[ObjectState], **fields: Any) -> State:
        """A copy with some objects replaced (matched by id) and other fields changed."""
        objs = list(self.objects)
        for o in changed:
            objs[self.index[o.id]] = o
        return self.evolve(objects=tuple(objs), **fields)

    def children(self, object_id: str) -> list[ObjectState]:
        return [o for o in self.objects if o.parent == object_id]

    def descendants(self, object_id: str) -> list[ObjectState]:
        out: list[ObjectState] = []
        stack = [object_id]
        while stack:
            pid = stack.pop()
            for o in self.objects:
                if o.parent == pid:
                    out.append(o)
                    stack.append(o.id)
        return out

    def hidden(self, object_id: str) -> bool:
        """True when some container around the object is closed (so it cannot be seen)."""
        o = self.obj(object_id)
        while o.parent is not None:
            p = self.obj(o.parent)
            if CLASSES[p.cls].openable and not p.is_open:
                return True
            o = p
        return False

    def cells_of(self, object_id: str) -> tuple[Cell, ...]:
        """The cells an object occupies: all its cells for a fixture, its one cell otherwise."""
        fx = self.scene.fixture_by_id.get(object_id)
        if fx is not None:
            return fx.cells
        c = self.obj(object_id).cell
        return () if c is None else (c,)


def replace_object(o: ObjectState, **fields: Any) -> ObjectState:
    return replace(o, **fields)
