"""The embodiment protocol: all the executor needs from a body, simulated or real.

A body reports what any robot can report, and nothing of the world's hidden state:

- an ``Observation`` after every action: its own pose, what it holds, the grid cells in
  view (floor, wall, or a fixture's cell with the fixture's id) and the objects in view,
  each at its cell, with the open / on / sliced state as the camera sees it;
- the ``ActionResult`` of every action it was told to take: succeeded, or failed with a
  reason (as a ROS action server answers succeeded / aborted);
- its ``BodySpec``: the grid its map covers, how far it can act on a thing it sees, how
  close it must be to see small things, and the room type when it knows it;
- its sensor model (``view_from``): which cells a pose would see, and how far away (a
  robot ray-casts over its own map; GridHome answers with its visibility test).

Everything else the executor knows it keeps itself (``thinkbot.agent.beliefs``): where it
saw what, what its own actions did (a container it opened is open, a heater it switched on
with the apple inside heated the apple).

Every type here is plain data or a ``typing.Protocol``: nothing imports the simulator.
``thinkbot.agent.gridhome`` is GridHome's implementation; ``thinkbot.agent``'s package
docstring sketches a robot's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

from thinkbot.agent.navigation import GridPose

Cell = tuple[int, int]  # (x, y): x = column, y = row, origin top-left (the wire contract's)

# ALFRED's evaluation limits on one episode: 1000 actions, 10 failed ones.
ALFRED_MAX_ACTIONS = 1000
ALFRED_MAX_FAILURES = 10


class CellKind(StrEnum):
    """What occupies a cell in view."""

    FLOOR = "floor"
    WALL = "wall"
    FIXTURE = "fixture"  # furniture or an appliance: ``SeenCell.object_id`` names which


@dataclass(frozen=True, slots=True)
class SeenCell:
    """One grid cell in view."""

    x: int
    y: int
    kind: str  # a CellKind value
    cls: str | None = None  # the fixture's class (ALFRED's CamelCase) when kind is "fixture"
    object_id: str | None = None  # the fixture's id when kind is "fixture"


@dataclass(frozen=True, slots=True)
class SeenObject:
    """An object in view (fixtures included) at the cell it is seen at; for a fixture, its
    nearest cell in view. States are as seen; None where the body cannot tell."""

    id: str  # stable across observations (a tracker's id on a robot)
    cls: str  # ALFRED's CamelCase class as detected
    x: int
    y: int
    parent: str | None = None  # the fixture or object it is seen in or on
    is_open: bool | None = None
    is_on: bool | None = None
    is_sliced: bool | None = None

    @property
    def cell(self) -> Cell:
        return (self.x, self.y)


@dataclass(frozen=True, slots=True)
class Observation:
    """What the body perceives now, and its own pose and hands."""

    pose: GridPose
    cells: tuple[SeenCell, ...]
    objects: tuple[SeenObject, ...]
    holding: str | None = None  # the id of the object in hand
    holding_cls: str | None = None


@dataclass(frozen=True, slots=True)
class ActionResult:
    """The outcome of one action: succeeded, or failed with a reason a person can read."""

    success: bool
    reason: str = ""


@dataclass(frozen=True)
class BodySpec:
    """What the body says about itself once, before the episode."""

    map_width: int  # the grid (cells) its map covers
    map_height: int
    reach_cells: int  # it can act on a thing in view at most this far away (squared: r^2)
    close_range_cells: int  # small things are seen only this close
    room: str | None = None  # the room type (ALFRED's: Kitchen, Bedroom, ...), when known


class Embodiment(Protocol):
    """A body the executor can drive. Actions are ALFRED's names: ``MoveAhead``,
    ``RotateLeft``, ``RotateRight`` (one cell, 90 degrees), and the interactions
    ``PickupObject``, ``PutObject``, ``OpenObject``, ``CloseObject``, ``ToggleObjectOn``,
    ``ToggleObjectOff``, ``SliceObject`` on an object id it has seen."""

    @property
    def spec(self) -> BodySpec: ...

    def observe(self) -> Observation:
        """What it perceives now."""
        ...

    def act(self, kind: str, object_id: str | None = None) -> ActionResult:
        """Takes one action; a legal action that fails in the world is a failed result."""
        ...

    def view_from(self, pose: GridPose) -> Mapping[Cell, int]:
        """Its sensor model: the cells it would see from ``pose``, each with its squared
        distance in cells. The executor picks standing poses with it."""
        ...

    def world_record(self) -> object:
        """What observers may record about the world now (GridHome: its true state, for
        the viewer and GIFs; a robot may return its own log entry or None). The executor
        passes it on and never reads it."""
        ...


class GroundTruth(Protocol):
    """An evaluation tool, not a sense: the true cells of every instance of a class. Only
    the gt-location row (the paper's oracle) asks it; a robot has none."""

    def instance_cells(self, cls: str) -> list[tuple[str, tuple[Cell, ...]]]:
        """(object id, its cells) of every instance of ``cls``, held ones with no cells."""
        ...
