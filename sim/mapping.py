"""Accumulates observations into the top-down semantic map the localizer reads.

The same class serves the localizer's training-data generator and the agent, so maps in training
and serving are built the same way by construction. Channels: ``obstacle``, ``explored``, ``agent``,
``visited`` (thinkbot.client.schema.MapChannel's values) then one per class in ``MAP_CLASSES``.
Arrays are (C, H, W) uint8 in {0, 1}, indexed [channel, y, x].
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from thinkbot.sim.capabilities import MAP_CLASSES

BASE_CHANNELS: tuple[str, ...] = ("obstacle", "explored", "agent", "visited")
CATEGORIES: tuple[str, ...] = (*BASE_CHANNELS, *MAP_CLASSES)
_CHANNEL = {name: i for i, name in enumerate(CATEGORIES)}


class _Point(Protocol):
    @property
    def x(self) -> int: ...
    @property
    def y(self) -> int: ...


class _Cell(_Point, Protocol):
    @property
    def kind(self) -> str: ...  # "floor", "wall" or "fixture"
    @property
    def cls(self) -> str | None: ...


class _Object(_Point, Protocol):
    @property
    def id(self) -> str: ...
    @property
    def cls(self) -> str: ...


class MapObservation(Protocol):
    """What the map reads of an observation: GridHome's ``perception.Observation`` and the
    agent's embodiment protocol both have this shape, so a robot's observations build the
    very map the localizer was trained on."""

    @property
    def pose(self) -> _Point: ...
    @property
    def cells(self) -> Sequence[_Cell]: ...
    @property
    def objects(self) -> Sequence[_Object]: ...
    @property
    def holding(self) -> str | None: ...


class MapAccumulator:
    """A semantic map grown from egocentric observations."""

    def __init__(self, width: int, height: int) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"map size must be positive, got {width}x{height}")
        self.width = width
        self.height = height
        self._grid = np.zeros((len(CATEGORIES), height, width), dtype=np.uint8)  # (C, H, W)
        # Last seen cell of every object instance: id -> (cls, x, y).
        self._objects: dict[str, tuple[str, int, int]] = {}
        self._agent: tuple[int, int] | None = None

    @property
    def categories(self) -> list[str]:
        return list(CATEGORIES)

    @property
    def grid(self) -> np.ndarray:
        """(C, H, W) uint8 in {0, 1}; a copy, so callers cannot corrupt the accumulator."""
        return self._grid.copy()

    @property
    def known_free(self) -> np.ndarray:
        """(H, W) bool: explored cells that are not obstacles (safe to plan paths over)."""
        g = self._grid
        return (g[_CHANNEL["explored"]] == 1) & (g[_CHANNEL["obstacle"]] == 0)

    def channel(self, name: str) -> np.ndarray:
        """(H, W) view of one channel by name (read-only copy)."""
        if name not in _CHANNEL:
            raise KeyError(f"unknown map channel {name!r}")
        return self._grid[_CHANNEL[name]].copy()

    def observed_objects(self) -> list[tuple[str, int, int, str]]:
        """(cls, x, y, object id) of every instance seen so far, at its last seen cell."""
        return [(cls, x, y, oid) for oid, (cls, x, y) in sorted(self._objects.items())]

    def update(self, obs: MapObservation) -> None:
        g = self._grid
        x, y = obs.pose.x, obs.pose.y
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ValueError(f"agent cell ({x}, {y}) outside the {self.width}x{self.height} map")
        explored, obstacle = g[_CHANNEL["explored"]], g[_CHANNEL["obstacle"]]
        for c in obs.cells:
            if not (0 <= c.x < self.width and 0 <= c.y < self.height):
                raise ValueError(f"observed cell ({c.x}, {c.y}) outside the map")
            explored[c.y, c.x] = 1
            if c.kind != "floor":
                obstacle[c.y, c.x] = 1
                if c.cls is not None and c.cls in _CHANNEL:
                    g[_CHANNEL[c.cls], c.y, c.x] = 1
        if self._agent is not None:
            g[_CHANNEL["agent"], self._agent[1], self._agent[0]] = 0
        g[_CHANNEL["agent"], y, x] = 1
        g[_CHANNEL["visited"], y, x] = 1
        explored[y, x] = 1
        self._agent = (x, y)
        for o in obs.objects:
            old = self._objects.get(o.id)
            self._objects[o.id] = (o.cls, o.x, o.y)
            if old is not None and (old[1], old[2]) != (o.x, o.y):
                self._clear_if_unused(old)
            if o.cls in _CHANNEL:
                g[_CHANNEL[o.cls], o.y, o.x] = 1
        if obs.holding is not None and obs.holding in self._objects:
            # What the agent carries is no longer where it was seen.
            self._clear_if_unused(self._objects.pop(obs.holding))

    def _clear_if_unused(self, entry: tuple[str, int, int]) -> None:
        cls, x, y = entry
        if cls not in _CHANNEL:
            return
        if not any(v == entry for v in self._objects.values()):
            self._grid[_CHANNEL[cls], y, x] = 0
