"""Observations (the embodiment protocol's) -> the semantic map the localizer reads and the
list /complete reads.

The map itself is ``thinkbot.sim.mapping.MapAccumulator``: the same class builds the
localizer's training maps, so the maps the service sees at evaluation time have exactly
the channels, order and semantics it was trained on (it reads any observation of the
protocol's shape, a robot's too). This module only adds the wire conversions and the
views navigation needs.
"""

from __future__ import annotations

import numpy as np

from thinkbot.agent.embodiment import Observation
from thinkbot.client.maps import encode_map
from thinkbot.client.schema import MapChannel, MapEncoding, ObjectClass, ObservedObject, SemanticMap
from thinkbot.sim.mapping import MapAccumulator
from thinkbot.vocabulary import WIRE_NAMES, Cap, caps


def _anchored(cls: str) -> bool:
    """A container that opens and never moves (a drawer, a cabinet, the fridge): seen
    from elsewhere it shows another of its cells, but it is one place."""
    member = ObjectClass.__members__.get(cls)
    return member is not None and (caps(member) & (Cap.OPENABLE | Cap.PICKUP)) == Cap.OPENABLE


class Mapper:
    """Accumulates observations for one episode and answers map questions about them."""

    def __init__(self, width: int, height: int) -> None:
        self._acc = MapAccumulator(width, height)  # raises on a size that is not positive
        self.width = width
        self.height = height
        self._index = {name: i for i, name in enumerate(self._acc.categories)}
        for channel in MapChannel:
            if channel.value not in self._index:
                raise ValueError(f"MapAccumulator has no {channel.value!r} channel")
        self._anchors: dict[str, tuple[int, int]] = {}  # id -> first cell seen (``_anchored``)
        self._signature = self._map_signature()
        self.version = 0  # bumped whenever a layer the plans depend on changed

    @property
    def categories(self) -> list[str]:
        return list(self._acc.categories)

    def update(self, obs: Observation) -> bool:
        """Adds one observation; True when the obstacle/explored/object layers changed.

        The agent channel moves every step; only changes the plan depends on count.
        """
        self._acc.update(obs)
        for o in obs.objects:
            if o.id not in self._anchors and _anchored(o.cls):
                self._anchors[o.id] = (o.x, o.y)
        signature = self._map_signature()
        changed = signature != self._signature
        self._signature = signature
        if changed:
            self.version += 1
        return changed

    def _map_signature(self) -> tuple[int, int, int]:
        # Cell counts only grow (explored, obstacle), so a count change is a map change.
        ob = int(self._acc.channel(MapChannel.OBSTACLE.value).sum())
        ex = int(self._acc.channel(MapChannel.EXPLORED.value).sum())
        return ob, ex, len(self._acc.observed_objects())

    @property
    def grid(self) -> np.ndarray:
        """(C, H, W) uint8 in {0, 1}, channels named by ``categories``."""
        return self._acc.grid

    def channel(self, name: str) -> np.ndarray:
        """One channel as a (H, W) bool array; a class never seen is all False."""
        if name not in self._index:
            return np.zeros((self.height, self.width), dtype=bool)
        return self._acc.channel(name).astype(bool)

    @property
    def obstacle(self) -> np.ndarray:
        return self.channel(MapChannel.OBSTACLE.value)

    @property
    def explored(self) -> np.ndarray:
        return self.channel(MapChannel.EXPLORED.value)

    @property
    def known_free(self) -> np.ndarray:
        return np.asarray(self._acc.known_free, dtype=bool)

    def passable(self, *, optimistic: bool) -> np.ndarray:
        """Cells navigation may enter: known free, plus unexplored ones when ``optimistic``."""
        free = self.known_free
        if optimistic:
            free = free | (~self.explored & ~self.obstacle)
        return free

    def objects(self) -> list[tuple[str, int, int, str]]:
        """Every instance seen so far: (class, x, y, object id), at its last seen cell; a
        container that opens and never moves at the first cell seen of it, so that every
        report of it (the container opened in vain, the observed list) names one cell."""
        out = []
        for cls, x, y, oid in self._acc.observed_objects():
            x, y = self._anchors.get(oid, (x, y))
            out.append((cls, x, y, oid))
        return out

    def instances(self, cls: str) -> list[tuple[str, int, int]]:
        """(object id, x, y) of every seen instance of ``cls`` (cells as ``objects``)."""
        return [(oid, x, y) for c, x, y, oid in self.objects() if c == cls]

    def observed(self) -> list[ObservedObject]:
        """The /complete ``observed`` list: one entry per (class, cell), wire classes only."""
        seen: set[tuple[str, int, int]] = set()
        out: list[ObservedObject] = []
        for cls, x, y, _ in self.objects():
            if cls not in WIRE_NAMES or (cls, x, y) in seen:
                continue
            seen.add((cls, x, y))
            out.append(ObservedObject(object=ObjectClass(cls), x=x, y=y))
        return out

    def semantic_map(self, encoding: MapEncoding = MapEncoding.BITS_B64) -> SemanticMap:
        """The wire map of everything observed so far."""
        return encode_map(self._acc.grid, self.categories, encoding=encoding)
