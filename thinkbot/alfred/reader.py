"""Reader for ALFRED data: trajectories (``traj_data.json``), scene layouts and splits.

The project's one reader of ALFRED's files: the importer (``thinkbot.alfred.importer``), the
derived priors (``thinkbot.alfred.priors``), the ALFRED episodes of ``thinkbot eval`` and the
completer and localizer benchmarks (``thinkbot.lab``) all read through it, so they see the same
trajectories in the same order.

``open_alfred(path)`` accepts:

- an ALFRED-like root holding ``json_2.1.0/``, ``layouts/`` and ``splits/`` (the unpacked lite
  data), or a real ALFRED checkout (``data/json_2.1.0``, ``gen/layouts``, ``data/splits``);
- the lite tarball ``alfred_lite.tar.gz``, or a folder that holds it (``../shared/alfred``).
  The tarball is never extracted: its members are decompressed once into a flat blob plus an
  index in a user cache folder (``$THINKBOT_CACHE`` or ``~/.cache/thinkbot``), because a gzip
  stream cannot seek backwards cheaply and trajectories are read in sorted, not archive, order.

World frame: ALFRED (AI2-THOR) is y-up, the floor is the (x, z) plane. ``GridFrame`` maps floor
points to grid cells of 0.25 m with **x = column** and **y = row**, origin at the top-left cell,
and rows growing as world z decreases: north/up on the map (heading "N", decreasing row) is +z
in the world. This is the project-wide convention of ``client/schema.py``; it keeps the map
un-mirrored (world +x is screen right, world +z is screen up).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import tarfile
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path, PurePosixPath
from typing import Any, BinaryIO

import numpy as np

__all__ = [
    "INTERACTION_ACTIONS",
    "AlfredSource",
    "Annotation",
    "GoldSubgoal",
    "GridFrame",
    "HighPddl",
    "InitAction",
    "InteractionPose",
    "Layout",
    "ObjectPose",
    "ObjectRef",
    "ObjectToggle",
    "PddlParams",
    "ThorAction",
    "Trajectory",
    "gold_subgoals",
    "open_alfred",
    "parse_object_id",
    "room_type_of",
]

CELL_M = 0.25  # ALFRED's grid step (MoveAhead_25); GridHome uses the same cell size.
JSON_DIR = "json_2.1.0"
TRAJ_FILE = "traj_data.json"

# Low-level actions that touch an object; navigation and camera actions are dropped by
# gold_subgoals because the completer's vocabulary has no counterpart for them.
INTERACTION_ACTIONS = (
    "OpenObject",
    "CloseObject",
    "PickupObject",
    "PutObject",
    "ToggleObjectOn",
    "ToggleObjectOff",
    "SliceObject",
)

# One gold sub-goal of ALFRED's plan: (action, object class, receptacle class or None).
GoldSubgoal = tuple[str, str, str | None]


# --------------------------------------------------------------------------- object ids


@dataclass(frozen=True)
class ObjectRef:
    """What an ALFRED objectId says: ``Class|x|y|z`` (world metres, y up), optionally followed
    by a part name (``|AppleSliced_1`` for a slice, ``|SinkBasin`` for a sink's basin).

    ``cls`` is the class of the thing the id names: the part's class when there is one
    (``AppleSliced``, ``SinkBasin``), else the base class. ``base_cls`` is always the first field.
    """

    cls: str
    x: float
    y: float
    z: float
    base_cls: str = ""
    part: str | None = None


_PART_SUFFIX = re.compile(r"_\d+$")


def parse_object_id(object_id: str) -> ObjectRef:
    """Parses an ALFRED objectId; raises ValueError on anything else."""
    parts = object_id.split("|")
    if len(parts) not in (4, 5) or not parts[0]:
        raise ValueError(f"not an ALFRED objectId (want 'Class|x|y|z[|Part]'): {object_id!r}")
    try:
        x, y, z = (float(p) for p in parts[1:4])
    except ValueError as exc:
        raise ValueError(f"objectId {object_id!r} has non-numeric coordinates") from exc
    part = parts[4] if len(parts) == 5 and parts[4] else None
    cls = _PART_SUFFIX.sub("", part) if part else parts[0]
    return ObjectRef(cls=cls, x=x, y=y, z=z, base_cls=parts[0], part=part)


def room_type_of(floor_plan: str) -> str:
    """AI2-THOR's room type from the floor plan number (FloorPlan1-30 kitchens, 201-230 living
    rooms, 301-330 bedrooms, 401-430 bathrooms)."""
    m = re.fullmatch(r"FloorPlan(\d+)(?:_physics)?", floor_plan)
    if m is None:
        raise ValueError(f"not an AI2-THOR floor plan name: {floor_plan!r}")
    n = int(m.group(1))
    for lo, name in ((1, "kitchen"), (201, "living_room"), (301, "bedroom"), (401, "bathroom")):
        if lo <= n < lo + 30:
            return name
    raise ValueError(f"{floor_plan}: number {n} is outside AI2-THOR's four room ranges")


# --------------------------------------------------------------------------- trajectory types


@dataclass(frozen=True)
class PddlParams:
    """ALFRED's task parameters; empty strings mean "not used by this task type"."""

    object_target: str
    parent_target: str
    toggle_target: str
    mrecep_target: str
    object_sliced: bool


@dataclass(frozen=True)
class ObjectPose:
    """One movable object's initial pose (``scene.object_poses``)."""

    name: str  # e.g. "Mug_291e6e8a"
    cls: str  # "Mug"
    x: float
    y: float
    z: float
    rotation_y: float


@dataclass(frozen=True)
class ObjectToggle:
    object_type: str
    is_on: bool


@dataclass(frozen=True)
class InitAction:
    """The agent's start pose: world (x, z) on the floor, yaw ``rotation`` in degrees
    (0 = facing +z, 90 = +x), camera ``horizon`` in degrees (positive looks down)."""

    x: float
    y: float
    z: float
    rotation: float
    horizon: float


@dataclass(frozen=True)
class InteractionPose:
    """A pose to stand at: world (x, z), yaw and camera horizon in degrees."""

    x: float
    z: float
    rotation: float
    horizon: float


@dataclass(frozen=True)
class HighPddl:
    """One high-level step. ``args`` are ALFRED's lower-case class names; ``target_cls`` is the
    first argument resolved to CamelCase (None for NoOp). ``location`` is where ALFRED's expert
    stood for a GotoLocation."""

    high_idx: int
    action: str
    args: list[str]
    target_cls: str | None = None
    object_id: str | None = None
    receptacle_object_id: str | None = None
    location: InteractionPose | None = None
    # ALFRED's "coordinateReceptacleObjectId": the class and world position of the receptacle the
    # step's object sits in (a PickupObject's source); an ObjectRef without a part.
    coordinate_receptacle: ObjectRef | None = None


@dataclass(frozen=True)
class ThorAction:
    """One of ALFRED's ``low_actions``: an AI2-THOR API call of its expert (``api_action`` is the
    action name, ``MoveAhead``, ``PickupObject``...; object ids are set for interactions). Not
    GridHome's ``thinkbot.sim.dynamics.LowAction``, which is what the grid agent does."""

    high_idx: int
    api_action: str
    object_id: str | None = None
    receptacle_object_id: str | None = None


@dataclass(frozen=True)
class Annotation:
    task_desc: str
    high_descs: list[str]


@dataclass(frozen=True)
class Trajectory:
    """One ALFRED trial (``<task folder>/<trial>``) with everything the project reads."""

    id: str
    split: str
    task_type: str
    pddl_params: PddlParams
    floor_plan: str
    object_poses: list[ObjectPose]
    object_toggles: list[ObjectToggle]
    init_action: InitAction
    high_pddl: list[HighPddl]
    low_actions: list[ThorAction]
    annotations: list[Annotation]
    dirty_and_empty: bool = False
    task_id: str = ""

    @property
    def room_type(self) -> str:
        return room_type_of(self.floor_plan)


# --------------------------------------------------------------------------- layouts


@dataclass(frozen=True)
class Layout:
    """A scene's static layout from ALFRED's ``gen/layouts``.

    ``reachable``: (N, 2) float array of (x, z) floor points on the 0.25 m grid where the agent can
    stand. ``object_types``: the classes present in the scene. ``receptacles``: every receptacle's
    objectId (which embeds its world position) -> the pose ALFRED uses to interact with it.
    """

    floor_plan: str
    reachable: np.ndarray = field(repr=False)
    object_types: tuple[str, ...]
    receptacles: dict[str, InteractionPose]


@dataclass(frozen=True)
class GridFrame:
    """World floor (x, z) <-> grid cell (col, row), 0.25 m cells, origin top-left.

    Cell centres sit exactly on ALFRED's reachable points. Column grows with world x; row grows
    as world z decreases, so the top of the map (north, heading "N") is +z.
    """

    x0: float  # world x of column 0's centre
    z0: float  # world z of row 0's centre
    width: int
    height: int
    cell_m: float = CELL_M

    @classmethod
    def from_points(
        cls, anchor: np.ndarray, extra: Iterable[tuple[float, float]] = (), margin: int = 2
    ) -> GridFrame:
        """A frame aligned to ``anchor`` (N, 2) (x, z) grid points, covering them and ``extra``
        points, plus ``margin`` cells on every side."""
        pts = np.asarray(anchor, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            raise ValueError("GridFrame needs at least one anchor point")
        if margin < 0:
            raise ValueError(f"margin must be >= 0, got {margin}")
        ox, oz = float(pts[:, 0].min()), float(pts[:, 1].max())
        extra_pts = np.asarray(list(extra), dtype=np.float64).reshape(-1, 2)
        allp = np.concatenate([pts, extra_pts], axis=0)
        cols = np.rint((allp[:, 0] - ox) / CELL_M).astype(int)
        rows = np.rint((oz - allp[:, 1]) / CELL_M).astype(int)
        c_lo, c_hi = int(cols.min()) - margin, int(cols.max()) + margin
        r_lo, r_hi = int(rows.min()) - margin, int(rows.max()) + margin
        return cls(
            x0=ox + c_lo * CELL_M,
            z0=oz - r_lo * CELL_M,
            width=c_hi - c_lo + 1,
            height=r_hi - r_lo + 1,
        )

    @classmethod
    def from_layout(cls, layout: Layout, margin: int = 2) -> GridFrame:
        """Covers the reachable points, every receptacle's position and interaction pose."""
        extra: list[tuple[float, float]] = []
        for rid, pose in layout.receptacles.items():
            ref = parse_object_id(rid)
            extra.append((ref.x, ref.z))
            extra.append((pose.x, pose.z))
        return cls.from_points(layout.reachable, extra, margin)

    def world_to_cell(self, x: float, z: float) -> tuple[int, int]:
        """(col, row) of the cell containing world point (x, z); may be out of bounds."""
        return (
            round((x - self.x0) / self.cell_m),
            round((self.z0 - z) / self.cell_m),
        )

    def cell_to_world(self, col: int, row: int) -> tuple[float, float]:
        """World (x, z) of a cell's centre."""
        return (self.x0 + col * self.cell_m, self.z0 - row * self.cell_m)

    def in_bounds(self, col: int, row: int) -> bool:
        return 0 <= col < self.width and 0 <= row < self.height

    def mask(self, points: np.ndarray) -> np.ndarray:
        """(H, W) bool mask of the cells holding the given (N, 2) (x, z) points."""
        out = np.zeros((self.height, self.width), dtype=bool)
        for x, z in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            c, r = self.world_to_cell(float(x), float(z))
            if not self.in_bounds(c, r):
                raise ValueError(f"point ({x}, {z}) falls outside the frame")
            out[r, c] = True
        return out


# --------------------------------------------------------------------------- storage


class _Storage:
    """Read-only file access under one root, by POSIX relative name."""

    def names(self) -> list[str]:
        raise NotImplementedError

    def read(self, name: str) -> bytes:
        raise NotImplementedError


class _DirStorage(_Storage):
    def __init__(self, root: Path) -> None:
        self.root = root

    def names(self) -> list[str]:
        # Only the parts the reader uses: walking a full ALFRED checkout (images, pp/) is slow.
        out: list[str] = []
        for sub in ("json_2.1.0", "data/json_2.1.0"):
            base = self.root / sub
            if base.is_dir():
                out += [
                    p.relative_to(self.root).as_posix() for p in base.glob(f"*/*/*/{TRAJ_FILE}")
                ]
        for sub in ("layouts", "gen/layouts", "splits", "data/splits"):
            base = self.root / sub
            if base.is_dir():
                out += [p.relative_to(self.root).as_posix() for p in base.iterdir() if p.is_file()]
        return out

    def read(self, name: str) -> bytes:
        return (self.root / name).read_bytes()


def _cache_dir() -> Path:
    env = os.environ.get("THINKBOT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "thinkbot"


class _TarStorage(_Storage):
    """A gzip tarball flattened once into ``<cache>/alfred/<key>.blob`` + ``.index.json``."""

    def __init__(self, tar_path: Path) -> None:
        self.tar_path = tar_path
        st = tar_path.stat()
        key = hashlib.sha1(
            f"{tar_path.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode()
        ).hexdigest()
        self._index: dict[str, tuple[int, int]]
        self._blob: Path | None = None
        self._memory: bytes | None = None
        cache = _cache_dir() / "alfred"
        blob, index = cache / f"{key[:16]}.blob", cache / f"{key[:16]}.index.json"
        if blob.is_file() and index.is_file():
            self._index = {k: (v[0], v[1]) for k, v in json.loads(index.read_text()).items()}
            self._blob = blob
            return
        try:
            cache.mkdir(parents=True, exist_ok=True)
            self._index = self._flatten(cache, blob, index)
            self._blob = blob
        except OSError:
            # Read-only home (some CI runners): keep the flattened members in memory instead.
            buf = io.BytesIO()
            self._index = self._write_members(buf)
            self._memory = buf.getvalue()

    def _write_members(self, out: BinaryIO) -> dict[str, tuple[int, int]]:
        index: dict[str, tuple[int, int]] = {}
        offset = 0
        with tarfile.open(self.tar_path, "r|gz") as tf:
            for member in tf:
                if not member.isfile():
                    continue
                fh = tf.extractfile(member)
                if fh is None:
                    continue
                data = fh.read()
                out.write(data)
                index[member.name] = (offset, len(data))
                offset += len(data)
        return index

    def _flatten(self, cache: Path, blob: Path, index_path: Path) -> dict[str, tuple[int, int]]:
        # Write to temporary names and rename: two processes may build the cache at once.
        fd, tmp_blob = tempfile.mkstemp(dir=cache, suffix=".blob.tmp")
        try:
            with os.fdopen(fd, "wb") as out:
                index = self._write_members(out)
            fd2, tmp_index = tempfile.mkstemp(dir=cache, suffix=".index.tmp")
            with os.fdopen(fd2, "w") as out2:
                json.dump(index, out2)
            os.replace(tmp_blob, blob)
            os.replace(tmp_index, index_path)
        finally:
            for tmp in (tmp_blob,):
                if os.path.exists(tmp):
                    os.unlink(tmp)
        return index

    def names(self) -> list[str]:
        return list(self._index)

    def read(self, name: str) -> bytes:
        if name not in self._index:
            raise FileNotFoundError(f"{name} is not in {self.tar_path}")
        offset, size = self._index[name]
        if self._memory is not None:
            return self._memory[offset : offset + size]
        if self._blob is None:
            raise RuntimeError("tar storage has neither a blob file nor memory")
        with self._blob.open("rb") as fh:
            fh.seek(offset)
            return fh.read(size)


# --------------------------------------------------------------------------- the source


def _str(d: dict[str, Any], key: str) -> str:
    v = d.get(key, "")
    return "" if v is None else str(v)


def _parse_location(loc: str) -> InteractionPose:
    # ALFRED writes GotoLocation targets as "loc|x/0.25|z/0.25|rotation/90|horizon".
    parts = loc.split("|")
    if len(parts) != 5 or parts[0] != "loc":
        raise ValueError(f"unexpected GotoLocation location {loc!r}")
    gx, gz, rot, hor = (int(p) for p in parts[1:])
    return InteractionPose(
        x=gx * CELL_M, z=gz * CELL_M, rotation=float(rot * 90), horizon=float(hor)
    )


def _parse_coordinate(coord: Any) -> ObjectRef:
    # [cls, [4x, 4x, 4z, 4z, 4y, 4y]]: ALFRED stores positions in quarter-metre units, x z y order.
    if not (isinstance(coord, list) and len(coord) == 2 and len(coord[1]) == 6):
        raise ValueError(f"unexpected coordinate object {coord!r}")
    cls, v = str(coord[0]), [float(c) / 4.0 for c in coord[1]]
    return ObjectRef(cls=cls, x=v[0], y=v[4], z=v[2], base_cls=cls)


def _class_names(raw: dict[str, Any]) -> dict[str, str]:
    """lower-case -> CamelCase for every class this trajectory names (to resolve high_pddl
    args, which ALFRED writes in lower case)."""
    names: set[str] = set()
    for p in raw["scene"].get("object_poses", []):
        names.add(str(p["objectName"]).split("_")[0])
    for h in raw["plan"]["high_pddl"]:
        pa = h.get("planner_action", {})
        for key in ("coordinateObjectId", "coordinateReceptacleObjectId"):
            if isinstance(pa.get(key), list) and pa[key]:
                names.add(str(pa[key][0]))
        for key in ("objectId", "receptacleObjectId"):
            if pa.get(key):
                ref = parse_object_id(pa[key])
                names.update((ref.cls, ref.base_cls))
    pp = raw.get("pddl_params", {})
    for key in ("object_target", "parent_target", "toggle_target", "mrecep_target"):
        if pp.get(key):
            names.add(str(pp[key]))
    return {n.lower(): n for n in names}


def _parse_trajectory(raw: dict[str, Any], traj_id: str, split: str) -> Trajectory:
    try:
        pp = raw["pddl_params"]
        scene = raw["scene"]
        plan = raw["plan"]
        lc = _class_names(raw)
        high: list[HighPddl] = []
        for h in plan["high_pddl"]:
            da, pa = h["discrete_action"], h.get("planner_action", {})
            args = [str(a) for a in da.get("args", [])]
            target = None
            if args:
                # Unknown lower-case names keep ALFRED's spelling rather than a guessed casing.
                target = lc.get(args[0].lower(), args[0])
            loc = pa.get("location")
            coord = pa.get("coordinateReceptacleObjectId")
            high.append(
                HighPddl(
                    high_idx=int(h["high_idx"]),
                    action=str(da["action"]),
                    args=args,
                    target_cls=target,
                    object_id=pa.get("objectId"),
                    receptacle_object_id=pa.get("receptacleObjectId"),
                    location=_parse_location(loc) if loc else None,
                    coordinate_receptacle=_parse_coordinate(coord) if coord else None,
                )
            )
        low = [
            ThorAction(
                high_idx=int(a["high_idx"]),
                api_action=str(a["api_action"]["action"]),
                object_id=a["api_action"].get("objectId"),
                receptacle_object_id=a["api_action"].get("receptacleObjectId"),
            )
            for a in plan["low_actions"]
        ]
        poses = [
            ObjectPose(
                name=str(p["objectName"]),
                cls=str(p["objectName"]).split("_")[0],
                x=float(p["position"]["x"]),
                y=float(p["position"]["y"]),
                z=float(p["position"]["z"]),
                rotation_y=float(p.get("rotation", {}).get("y", 0.0)),
            )
            for p in scene.get("object_poses", [])
        ]
        toggles = [
            ObjectToggle(object_type=str(t["objectType"]), is_on=bool(t["isOn"]))
            for t in scene.get("object_toggles", [])
        ]
        ia = scene["init_action"]
        init = InitAction(
            x=float(ia["x"]),
            y=float(ia.get("y", 0.0)),
            z=float(ia["z"]),
            rotation=float(ia.get("rotation", 0.0)),
            horizon=float(ia.get("horizon", 0.0)),
        )
        anns = [
            Annotation(task_desc=str(a["task_desc"]), high_descs=[str(s) for s in a["high_descs"]])
            for a in raw.get("turk_annotations", {}).get("anns", [])
        ]
        return Trajectory(
            id=traj_id,
            split=split,
            task_type=str(raw["task_type"]),
            pddl_params=PddlParams(
                object_target=_str(pp, "object_target"),
                parent_target=_str(pp, "parent_target"),
                toggle_target=_str(pp, "toggle_target"),
                mrecep_target=_str(pp, "mrecep_target"),
                object_sliced=bool(pp.get("object_sliced", False)),
            ),
            floor_plan=str(scene["floor_plan"]),
            object_poses=poses,
            object_toggles=toggles,
            init_action=init,
            high_pddl=high,
            low_actions=low,
            annotations=anns,
            dirty_and_empty=bool(scene.get("dirty_and_empty", False)),
            task_id=str(raw.get("task_id", "")),
        )
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{split}/{traj_id}: malformed traj_data.json ({exc!r})") from exc


class AlfredSource:
    """Trajectories, layouts and split lists of one ALFRED root; see ``open_alfred``."""

    def __init__(self, storage: _Storage, prefix: str, description: str) -> None:
        self._storage = storage
        self.description = description
        names = [n[len(prefix) :] for n in storage.names() if n.startswith(prefix)]
        self._traj: dict[str, list[str]] = {}
        self._traj_file: dict[tuple[str, str], str] = {}
        self._layout_files: dict[str, str] = {}
        self._split_files: dict[str, str] = {}
        for rel in names:
            p = PurePosixPath(rel)
            parts = p.parts
            if p.name == TRAJ_FILE and JSON_DIR in parts:
                i = parts.index(JSON_DIR)
                if len(parts) - i != 5:
                    continue
                split, task, trial = parts[i + 1 : i + 4]
                tid = f"{task}/{trial}"
                self._traj.setdefault(split, []).append(tid)
                self._traj_file[(split, tid)] = prefix + rel
            elif len(parts) >= 2 and parts[-2] == "layouts":
                self._layout_files[p.name] = prefix + rel
            elif len(parts) >= 2 and parts[-2] == "splits" and p.suffix == ".json":
                self._split_files[p.stem] = prefix + rel
        for ids in self._traj.values():
            ids.sort()
        if not self._traj:
            raise ValueError(
                f"{description}: no {JSON_DIR}/<split>/<task>/<trial>/{TRAJ_FILE} found"
            )

    def __repr__(self) -> str:
        return f"AlfredSource({self.description!r})"

    def splits(self) -> list[str]:
        return sorted(self._traj)

    def trajectory_ids(self, split: str) -> list[str]:
        return list(self._ids(split))

    def _ids(self, split: str) -> list[str]:
        if split not in self._traj:
            raise KeyError(f"split {split!r} not in {self.description} (have {self.splits()})")
        return self._traj[split]

    def trajectory(self, split: str, traj_id: str) -> Trajectory:
        """One trajectory by its id ``<task folder>/<trial>``."""
        self._ids(split)
        name = self._traj_file.get((split, traj_id))
        if name is None:
            raise KeyError(f"no trajectory {traj_id!r} in split {split!r}")
        raw = json.loads(self._storage.read(name))
        return _parse_trajectory(raw, traj_id, split)

    def trajectories(self, split: str, limit: int | None = None) -> Iterator[Trajectory]:
        """The split's trajectories sorted by id (deterministic); the first ``limit`` if given."""
        if limit is not None and limit < 0:
            raise ValueError(f"limit must be >= 0, got {limit}")
        ids = self._ids(split)
        for tid in ids if limit is None else ids[:limit]:
            yield self.trajectory(split, tid)

    def split_lists(self, name: str = "oct21") -> dict[str, list[tuple[str, int]]]:
        """ALFRED's split file: split -> [(task path, repeat_idx)] (one entry per annotation)."""
        if name not in self._split_files:
            raise KeyError(
                f"no splits/{name}.json in {self.description} (have {sorted(self._split_files)})"
            )
        raw = json.loads(self._storage.read(self._split_files[name]))
        return {s: [(str(e["task"]), int(e["repeat_idx"])) for e in v] for s, v in raw.items()}

    def floor_plans(self) -> list[str]:
        """Floor plans with a layout in this source."""
        plans = {n.rsplit("-", 1)[0] for n in self._layout_files if n.endswith("-layout.npy")}
        return sorted(plans, key=lambda s: (len(s), s))

    def layout(self, floor_plan: str) -> Layout:
        return self._layout(floor_plan)

    @lru_cache(maxsize=128)  # noqa: B019 - sources live as long as the process; layouts are small
    def _layout(self, floor_plan: str) -> Layout:
        def need(suffix: str) -> bytes:
            key = f"{floor_plan}-{suffix}"
            if key not in self._layout_files:
                raise KeyError(f"no layouts/{key} in {self.description}")
            return self._storage.read(self._layout_files[key])

        reach = np.load(io.BytesIO(need("layout.npy")), allow_pickle=False)
        reach = np.asarray(reach, dtype=np.float64).reshape(-1, 2)
        reach.setflags(write=False)
        objects = tuple(str(o) for o in json.loads(need("objects.json")))
        raw_open = json.loads(need("openable.json"))
        receps = {
            str(k): InteractionPose(
                x=float(v[0]), z=float(v[1]), rotation=float(v[2]), horizon=float(v[3])
            )
            for k, v in raw_open.items()
        }
        return Layout(
            floor_plan=floor_plan, reachable=reach, object_types=objects, receptacles=receps
        )


def _find_tarball(folder: Path) -> Path | None:
    for cand in sorted(folder.glob("*.tar.gz")):
        if cand.name.startswith("alfred"):
            return cand
    return None


def open_alfred(path: str | Path) -> AlfredSource:
    """Opens an ALFRED root, a real ALFRED checkout, the lite tarball, or a folder holding it."""
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"ALFRED data not found at {p}")
    if p.is_file():
        if not tarfile.is_tarfile(p):
            raise ValueError(f"{p} is a file but not a tar archive")
        storage: _Storage = _TarStorage(p)
        top = {n.split("/", 1)[0] for n in storage.names() if "/" in n}
        # The lite tarball unpacks to alfred_lite/; accept any single top folder, or none.
        prefix = f"{top.pop()}/" if len(top) == 1 else ""
        return AlfredSource(storage, prefix, str(p))
    for root in (p, p / "alfred_lite"):
        if (root / JSON_DIR).is_dir() or (root / "data" / JSON_DIR).is_dir():
            return AlfredSource(_DirStorage(root), "", str(root))
    tar = _find_tarball(p)
    if tar is not None:
        return open_alfred(tar)
    raise ValueError(
        f"{p}: neither an ALFRED root ({JSON_DIR}/, layouts/) nor a folder with the lite tarball"
    )


# --------------------------------------------------------------------------- gold sub-goals


def gold_subgoals(traj: Trajectory) -> list[list[GoldSubgoal]]:
    """Primitive sub-goals per high_idx: ``[("GotoLocation", target, None)]`` for a navigation
    step, else the interaction low actions under that step in order, each as (action, object
    class, receptacle class or None). PutObject's object is what is held and its receptacle is
    the receptacleObjectId's class; every other action has receptacle None. NoOp gives []."""
    by_idx: dict[int, list[ThorAction]] = {}
    for a in traj.low_actions:
        by_idx.setdefault(a.high_idx, []).append(a)
    out: list[list[GoldSubgoal]] = []
    held: str | None = None
    for h in traj.high_pddl:
        steps: list[GoldSubgoal] = []
        if h.action == "GotoLocation":
            if h.target_cls is None:
                raise ValueError(f"{traj.id}: GotoLocation at high_idx {h.high_idx} has no target")
            steps.append(("GotoLocation", h.target_cls, None))
        for a in by_idx.get(h.high_idx, []):
            if a.api_action not in INTERACTION_ACTIONS:
                continue
            if a.api_action == "PutObject":
                obj = parse_object_id(a.object_id).cls if a.object_id else held
                if obj is None or a.receptacle_object_id is None:
                    raise ValueError(
                        f"{traj.id}: PutObject at high_idx {h.high_idx} without object"
                    )
                steps.append(("PutObject", obj, parse_object_id(a.receptacle_object_id).cls))
                held = None
                continue
            if a.object_id is None:
                raise ValueError(
                    f"{traj.id}: {a.api_action} at high_idx {h.high_idx} has no objectId"
                )
            cls = parse_object_id(a.object_id).cls
            if a.api_action == "PickupObject":
                held = cls
            steps.append((a.api_action, cls, None))
        out.append(steps)
    return out
