"""Imports a real ALFRED trajectory into GridHome: a Scene, the initial State and the TaskSpec.

Geometry (see ``thinkbot.alfred.reader.GridFrame`` for the frame: x = column, y = row, north = +z):

- free cells are ALFRED's reachable points (``FloorPlanN-layout.npy``); every other cell of the
  frame is blocked: a fixture's cell or a wall;
- fixtures are the layout's receptacles (``-openable.json``) plus the fixtures the plan names that
  the layout lacks (ALFRED's layouts omit some GarbageCans, Toilets, CoffeeMachines, FloorLamps).
  GridHome gives every cell at most one owner, so each fixture gets an anchor cell, chosen in order:
  the first blocked cell ahead of a pose ALFRED used to interact with it, else the nearest
  untaken blocked cell next to free floor (however far), else the nearest untaken blocked cell;
  then blocked cells within ``FOOTPRINT_M`` of its position that no other fixture is nearer to
  (a counter becomes a run);
- movable objects (``object_poses``) go into their containing receptacle: the one the plan picks
  them up from (``coordinateReceptacleObjectId``, or the container opened right before the
  pickup), else the nearest fixture (3D distance) whose class accepts them; they sit on its cell
  nearest to them;
- DeskLamps and Faucets (GridHome's attached classes) sit on the nearest fixture they attach to;
- the agent starts at ``init_action`` (rotation 0/90/180/270 = N/E/S/W).

ALFRED's ``traj_data.json`` has no open/contained state, but its plan succeeded from that start,
which tells: an openable the plan closes or uses before opening it started open (laptops, boxes);
a thing the plan uses without opening anything is not in a closed container; a movable-receptacle
target the plan never picks up started inside that receptacle; a target sliced but never carried
already lay on the goal receptacle.

``replay_expert`` walks with GridHome's breadth-first walker (``sim.expert.walk_to``) to a pose
from which GridHome's own ``in_reach`` holds, then runs the plan's interaction actions with ids
mapped to GridHome's.

Classes GridHome does not model (PaperTowelRoll, BaseballBat...) are left out and listed in
``ImportedEpisode.dropped``; a trajectory that needs one cannot be replayed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from thinkbot.alfred.reader import (
    AlfredSource,
    Annotation,
    GridFrame,
    InteractionPose,
    Layout,
    ObjectPose,
    ObjectRef,
    Trajectory,
    parse_object_id,
    room_type_of,
)
from thinkbot.sim.capabilities import ATTACHED_ON, CLASSES
from thinkbot.sim.dynamics import INTERACT_KINDS, LowAction, step
from thinkbot.sim.expert import PoseKey, walk_to
from thinkbot.sim.instructions import Annotation as GridAnnotation
from thinkbot.sim.perception import INTERACT_RANGE_CELLS, in_reach
from thinkbot.sim.tasks import TaskSpec, goal_conditions, goal_satisfied
from thinkbot.sim.world import (
    CELL_M,
    HEADING_DELTA,
    Cell,
    Fixture,
    ObjectState,
    Pose,
    Scene,
    State,
)

__all__ = [
    "FOOTPRINT_M",
    "AlfredImportError",
    "ImportedEpisode",
    "ReplayResult",
    "SceneImport",
    "build_scene",
    "expert_walk",
    "heading_of",
    "import_trajectory",
    "plan_path",
    "replay_expert",
]

FOOTPRINT_M = 1.0  # blocked cells this close to a fixture's position join its footprint
# Appliances and basins are small: a wide footprint would let the agent put a cup on one end of
# a sink and fail to see the faucet sitting at the other.
COMPACT_M: dict[str, float] = {
    c: 0.3 for c in ("SinkBasin", "StoveBurner", "CoffeeMachine", "Microwave", "GarbageCan", "Safe")
}
MATCH_M = 0.05  # an objectId names an object_pose when their positions agree this closely
ALIAS_M = 0.3  # a plan's receptacle id not in the layout is the same fixture when this close


class AlfredImportError(ValueError):
    """The trajectory cannot be imported (malformed or needs a class GridHome lacks)."""


def heading_of(rotation: float) -> str:
    """AI2-THOR yaw in degrees (0 = facing +z) -> GridHome heading (N = up = +z)."""
    q = round(rotation / 90.0) % 4
    if abs(rotation - 90.0 * round(rotation / 90.0)) > 1.0:
        raise AlfredImportError(f"rotation {rotation} is not a multiple of 90 degrees")
    return ("N", "E", "S", "W")[q]


@dataclass
class _Entity:
    alfred_id: str
    ref: ObjectRef
    poses: list[InteractionPose] = field(default_factory=list)
    gid: str = ""


@dataclass(frozen=True)
class SceneImport:
    """The geometry half of an import: the initial State, its frame and the id mapping."""

    state: State
    frame: GridFrame
    id_map: dict[str, str]  # ALFRED objectId -> GridHome object id
    dropped: tuple[str, ...]  # object_poses names whose class GridHome does not model


def _dist3(a: ObjectRef, x: float, y: float, z: float) -> float:
    return math.sqrt((a.x - x) ** 2 + (a.y - y) ** 2 + (a.z - z) ** 2)


def _plan_ids(traj: Trajectory) -> list[str]:
    """Every objectId the plan names, in first-use order."""
    seen: dict[str, None] = {}
    for h in traj.high_pddl:
        for oid in (h.object_id, h.receptacle_object_id):
            if oid:
                seen.setdefault(oid, None)
    for a in traj.low_actions:
        for oid in (a.object_id, a.receptacle_object_id):
            if oid:
                seen.setdefault(oid, None)
    return list(seen)


def _interaction_poses(traj: Trajectory) -> dict[str, list[InteractionPose]]:
    """objectId -> the GotoLocation poses from which ALFRED's expert then interacted with it."""
    loc_by_idx: dict[int, InteractionPose] = {}
    last: InteractionPose | None = None
    for h in traj.high_pddl:
        if h.action == "GotoLocation" and h.location is not None:
            last = h.location
        elif last is not None:
            loc_by_idx[h.high_idx] = last
    out: dict[str, list[InteractionPose]] = {}
    for a in traj.low_actions:
        pose = loc_by_idx.get(a.high_idx)
        if pose is None:
            continue
        for oid in (a.object_id, a.receptacle_object_id):
            if oid and pose not in out.setdefault(oid, []):
                out[oid].append(pose)
    return out


def _source_receptacles(traj: Trajectory) -> dict[str, ObjectRef]:
    """Base objectId of each picked object -> the receptacle it was picked from, when the plan says:
    the container opened just before the pickup (or slicing) in the same step, else the high
    step's coordinateReceptacleObjectId (class and position, no id)."""
    out: dict[str, ObjectRef] = {}
    coord = {h.high_idx: h.coordinate_receptacle for h in traj.high_pddl}
    opened: dict[int, str] = {}
    picked: set[str] = set()
    for a in traj.low_actions:
        if a.api_action == "OpenObject" and a.object_id:
            opened[a.high_idx] = a.object_id
        if a.api_action == "SliceObject" and a.object_id and a.high_idx in opened:
            # Sliced inside an opened container (a tomato sliced in the fridge).
            base = "|".join(a.object_id.split("|")[:4])
            if base not in picked:
                picked.add(base)
                out[base] = parse_object_id(opened[a.high_idx])
        if a.api_action == "PickupObject" and a.object_id:
            base = "|".join(a.object_id.split("|")[:4])
            if base in picked:
                continue  # only the first pickup shows where the object started
            picked.add(base)
            if a.high_idx in opened:
                out[base] = parse_object_id(opened[a.high_idx])
            elif coord.get(a.high_idx) is not None:
                ref = coord[a.high_idx]
                if ref is not None:
                    out[base] = ref
        if a.api_action == "PutObject":
            opened.pop(a.high_idx, None)
    return out


def expert_walk(traj: Trajectory) -> list[tuple[float, float]]:
    """The floor points ALFRED's expert stands on, from init_action through its MoveAhead and
    Rotate actions. Some layouts' reachable points fall apart into pieces (FloorPlan204, 208, 211)
    that AI2-THOR's agent still walks between; the expert's own path proves those cells free."""
    x, z, rot = traj.init_action.x, traj.init_action.z, traj.init_action.rotation
    out = [(x, z)]
    for a in traj.low_actions:
        if a.api_action == "RotateLeft":
            rot -= 90.0
        elif a.api_action == "RotateRight":
            rot += 90.0
        elif a.api_action == "MoveAhead":
            rad = math.radians(rot)
            x, z = x + CELL_M * math.sin(rad), z + CELL_M * math.cos(rad)
            x, z = round(x / CELL_M) * CELL_M, round(z / CELL_M) * CELL_M
            out.append((x, z))
    return out


def _initially_open(
    traj: Trajectory,
    id_map: dict[str, str],
    pose_source: dict[str, ObjectRef],
    fx_ref: dict[str, ObjectRef],
) -> set[str]:
    """Openables the plan shows open at the start: ALFRED's traj_data has no open state, but a plan
    that closes something, or puts into / takes out of it, before ever opening it, found it open
    (laptops, boxes). Everything else starts closed, as in ALFRED's scene reset."""
    first: dict[str, bool] = {}  # GridHome id -> open at start?
    src_by_obj: dict[str, str] = {}
    for gid, ref in pose_source.items():
        same = [g for g, r in fx_ref.items() if r.cls == ref.cls]
        if same:
            src_by_obj[gid] = min(same, key=lambda g: (_dist3(fx_ref[g], ref.x, ref.y, ref.z), g))
    for a in traj.low_actions:
        if a.object_id is None or a.object_id not in id_map:
            continue
        gid = id_map[a.object_id]
        if a.api_action == "OpenObject":
            first.setdefault(gid, False)
        elif a.api_action == "CloseObject":
            first.setdefault(gid, True)
        elif a.api_action == "PutObject" and a.receptacle_object_id in id_map:
            first.setdefault(id_map[a.receptacle_object_id], True)
        elif a.api_action == "PickupObject" and gid in src_by_obj:
            first.setdefault(src_by_obj[gid], True)
    return {g for g, is_open in first.items() if is_open and g in id_map.values()}


def _used_without_opening(traj: Trajectory) -> set[str]:
    """Base objectIds whose first use in the plan (picked up, sliced, put into) has no
    OpenObject before it in the same step: they cannot start inside a closed container."""
    out: set[str] = set()
    seen: set[str] = set()
    opened: set[int] = set()
    for a in traj.low_actions:
        if a.api_action == "OpenObject":
            opened.add(a.high_idx)
            continue
        ids = [a.object_id] if a.api_action in ("PickupObject", "SliceObject") else []
        if a.api_action == "PutObject":
            ids = [a.receptacle_object_id]
        for oid in ids:
            if not oid:
                continue
            base = "|".join(oid.split("|")[:4])
            if base not in seen and a.high_idx not in opened:
                out.add(base)
            seen.add(base)
    return out


def _nest_in_mrecep(
    traj: Trajectory,
    objects: list[ObjectState],
    id_map: dict[str, str],
    kept: list[ObjectPose],
    obj_gid: dict[str, str],
) -> list[ObjectState]:
    """A movable-receptacle plan that never picks up the target object found it already inside
    the receptacle (a spoon in a cup): put the target nearest to that receptacle inside it."""
    pp = traj.pddl_params
    if traj.task_type != "pick_and_place_with_movable_recep" or not pp.mrecep_target:
        return objects
    picked = [
        parse_object_id(a.object_id)
        for a in traj.low_actions
        if a.api_action == "PickupObject" and a.object_id
    ]
    if any(r.base_cls == pp.object_target for r in picked):
        return objects
    mrecep = next((r for r in picked if r.cls == pp.mrecep_target), None)
    if mrecep is None:
        return objects
    mid = next((g for oid, g in id_map.items() if parse_object_id(oid) == mrecep), None)
    targets = [(i, p) for i, p in enumerate(kept) if p.cls == pp.object_target]
    if mid is None or not targets:
        return objects
    i, _ = min(targets, key=lambda ip: (math.hypot(ip[1].x - mrecep.x, ip[1].z - mrecep.z), ip[0]))
    tid = obj_gid[str(i)]
    by_id = {o.id: o for o in objects}
    host = by_id[mid]
    by_id[tid] = replace(by_id[tid], parent=mid, cell=host.cell)
    return [by_id[o.id] for o in objects]


def _ray_cell(frame: GridFrame, pose: InteractionPose, free: set[Cell]) -> Cell | None:
    """The first blocked cell straight ahead of an interaction pose (within 1.5 m)."""
    c = frame.world_to_cell(pose.x, pose.z)
    try:
        dx, dy = HEADING_DELTA[heading_of(pose.rotation)]
    except AlfredImportError:
        return None
    for k in range(1, 7):
        n = (c[0] + dx * k, c[1] + dy * k)
        if not frame.in_bounds(*n):
            return None
        if n not in free:
            return n
    return None


def _assign_cells(
    entities: list[_Entity],
    frame: GridFrame,
    free: set[Cell],
    claims: dict[str, list[tuple[float, float]]],
) -> dict[str, list[Cell]]:
    """Anchor cell per fixture, then footprints; every blocked cell has at most one owner.

    ``claims``: fixture id -> (x, z) of the objects it holds; a free-standing blocked cell under
    such an object joins that fixture, so the object can sit where ALFRED put it."""
    blocked = [
        (c, r) for r in range(frame.height) for c in range(frame.width) if (c, r) not in free
    ]
    frontier = {
        b
        for b in blocked
        if any((b[0] + dx, b[1] + dy) in free for dx, dy in HEADING_DELTA.values())
    }
    taken: dict[Cell, str] = {}
    cells: dict[str, list[Cell]] = {}

    def world_d(cell: Cell, ref: ObjectRef) -> float:
        x, z = frame.cell_to_world(*cell)
        return math.hypot(x - ref.x, z - ref.z)

    for e in entities:
        anchor: Cell | None = None
        for pose in e.poses:
            c = _ray_cell(frame, pose, free)
            if c is not None and c not in taken:
                anchor = c
                break
        if anchor is None:
            # A cell next to free floor can always be seen and reached; a farther one of those
            # beats a near one deep inside furniture, which walls or tall shelves may hide.
            pool = [b for b in frontier if b not in taken]
            if not pool:
                pool = [b for b in blocked if b not in taken]
            if not pool:
                raise AlfredImportError(f"no blocked cell left for {e.alfred_id}")
            anchor = min(pool, key=lambda b: (world_d(b, e.ref), b))
        taken[anchor] = e.gid
        cells[e.gid] = [anchor]
    for gid, pts in sorted(claims.items()):
        for x, z in pts:
            b = frame.world_to_cell(x, z)
            if frame.in_bounds(*b) and b not in free and b not in taken:
                taken[b] = gid
                cells[gid].append(b)
    # Footprints: unowned blocked cells near a fixture's position join the nearest such fixture.
    for b in blocked:
        if b in taken:
            continue
        best = min(
            ((world_d(b, e.ref), e.gid, e.ref.cls) for e in entities),
            default=None,
        )
        if best is not None and best[0] <= COMPACT_M.get(best[2], FOOTPRINT_M):
            taken[b] = best[1]
            cells[best[1]].append(b)
    return cells


def _number(classes: Iterable[tuple[str, str]]) -> dict[str, str]:
    """(key, cls) pairs -> GridHome ids ``Cls|n`` numbered per class in the given order."""
    count: dict[str, int] = {}
    out: dict[str, str] = {}
    for key, cls in classes:
        count[cls] = count.get(cls, 0) + 1
        out[key] = f"{cls}|{count[cls]}"
    return out


@dataclass(frozen=True)
class _Movables:
    """The scene's movable objects (``object_poses``) of classes GridHome models."""

    kept: list[ObjectPose]  # sorted by (name, position): ALFRED repeats a name for copies
    gid: dict[str, str]  # str(index in kept) -> GridHome id
    dropped: tuple[str, ...]  # names of the objects whose class GridHome does not model


@dataclass
class _Statics:
    """Fixtures (layout receptacles plus what the plan adds) and attached things."""

    fixtures: list[_Entity]
    attached: list[_Entity]
    by_id: dict[str, _Entity]  # every ALFRED id that names a fixture (aliases included)


def build_scene(layout: Layout, traj: Trajectory, margin: int = 2) -> SceneImport:
    """The initial GridHome State of an ALFRED trajectory on its floor plan's layout.

    Phases, in order: the movable objects and the plan's ids they answer to; the static
    entities and their GridHome ids; the host of every attached and movable thing (hosts depend
    only on classes and positions, so they are chosen before the cells); the grid, the fixtures'
    cells and the scene; the objects' initial states and the agent's start pose.
    """
    if layout.floor_plan != traj.floor_plan:
        raise AlfredImportError(
            f"layout {layout.floor_plan} is not the trajectory's {traj.floor_plan}"
        )
    room = room_type_of(traj.floor_plan)
    plan_ids = _plan_ids(traj)
    plan_poses = _interaction_poses(traj)
    movables = _movables(traj)
    id_map, unmatched = _match_movables(plan_ids, movables)
    sources = _source_receptacles(traj)
    statics = _static_entities(layout, unmatched, sources, plan_poses)
    order = _number_fixtures(statics, plan_ids, id_map)
    fx_ref = {e.gid: e.ref for e in statics.fixtures}
    if not fx_ref:
        raise AlfredImportError(f"{traj.floor_plan} has no receptacles in its layout")
    att_host = _attached_hosts(statics.attached, fx_ref, id_map)
    pose_source = {id_map[base]: ref for base, ref in sources.items() if base in id_map}
    obj_host = _movable_hosts(traj, movables, fx_ref, id_map, sources, pose_source)
    frame, free = _grid(layout, traj, statics, movables, plan_poses, margin)
    scene = _scene(traj, room, frame, free, order, statics.fixtures, movables, obj_host)
    opened = _initially_open(traj, id_map, pose_source, fx_ref)
    objects = _initial_objects(traj, scene, frame, free, att_host, movables, obj_host, opened)
    objects = _nest_in_mrecep(traj, objects, id_map, movables.kept, movables.gid)
    state = State(scene=scene, agent=_start_pose(traj, frame, scene), objects=tuple(objects))
    return SceneImport(state=state, frame=frame, id_map=id_map, dropped=movables.dropped)


def _movables(traj: Trajectory) -> _Movables:
    """The object_poses GridHome models, numbered per class. ALFRED repeats an objectName when
    it spawned copies of an object: key by position in a sorted list, not by name."""
    poses = sorted(traj.object_poses, key=lambda p: (p.name, p.x, p.y, p.z))
    kept = [p for p in poses if p.cls in CLASSES]
    return _Movables(
        kept=kept,
        gid=_number((str(i), p.cls) for i, p in enumerate(kept)),
        dropped=tuple(p.name for p in poses if p.cls not in CLASSES),
    )


def _match_movables(plan_ids: list[str], movables: _Movables) -> tuple[dict[str, str], list[str]]:
    """The plan's objectIds matched to movable objects by position: (ALFRED id -> GridHome id,
    the ids that match none, in plan order)."""
    kept = movables.kept
    id_map: dict[str, str] = {}
    unmatched: list[str] = []
    for oid in plan_ids:
        ref = parse_object_id(oid)
        near = [p for p in kept if p.cls == ref.base_cls and _dist3(ref, p.x, p.y, p.z) <= MATCH_M]
        if near:
            best = min(
                range(len(kept)),
                key=lambda i: (
                    _dist3(ref, kept[i].x, kept[i].y, kept[i].z) if kept[i] in near else math.inf
                ),
            )
            id_map[oid] = movables.gid[str(best)]
        else:
            unmatched.append(oid)
    return id_map, unmatched


def _static_entities(
    layout: Layout,
    unmatched: list[str],
    sources: dict[str, ObjectRef],
    plan_poses: dict[str, list[InteractionPose]],
) -> _Statics:
    """Layout receptacles, then the plan's other ids (aliases of a layout receptacle, new
    fixtures, attached things), then the pickup sources known only by their coordinates; each
    fixture learns the poses ALFRED's expert interacted with it from."""
    statics: list[_Entity] = [
        _Entity(rid, parse_object_id(rid), [pose])
        for rid, pose in sorted(layout.receptacles.items())
    ]
    attached: list[_Entity] = []
    by_id = {e.alfred_id: e for e in statics}
    for oid in unmatched:
        ref = parse_object_id(oid)
        if ref.cls not in CLASSES:
            raise AlfredImportError(
                f"the plan uses {ref.cls} ({oid}), a class GridHome does not model"
            )
        info = CLASSES[ref.cls]
        if oid in by_id:
            continue
        if info.fixture:
            alias = [
                e
                for e in statics
                if e.ref.cls == ref.cls and _dist3(e.ref, ref.x, ref.y, ref.z) <= ALIAS_M
            ]
            if alias:
                by_id[oid] = min(alias, key=lambda e: _dist3(e.ref, ref.x, ref.y, ref.z))
                continue
            e = _Entity(oid, ref)
            statics.append(e)
            by_id[oid] = e
        elif info.pickupable:
            raise AlfredImportError(f"the plan's {oid} matches no object in scene.object_poses")
        else:
            attached.append(_Entity(oid, ref))
    # A pickup's source receptacle that neither the layout nor the plan's ids name (a
    # HandTowelHolder) is known from its coordinates only: add it under an ALFRED-style id.
    for ref in sources.values():
        if ref.cls not in CLASSES or not CLASSES[ref.cls].fixture:
            continue
        if any(
            e.ref.cls == ref.cls and _dist3(e.ref, ref.x, ref.y, ref.z) <= ALIAS_M for e in statics
        ):
            continue
        sid = f"{ref.cls}|{ref.x:+06.2f}|{ref.y:+06.2f}|{ref.z:+06.2f}"
        if sid not in by_id:
            e = _Entity(sid, parse_object_id(sid))
            statics.append(e)
            by_id[sid] = e
    for oid, pl in plan_poses.items():
        if oid in by_id:
            ent = by_id[oid]
            ent.poses = pl + [p for p in ent.poses if p not in pl]
    return _Statics(fixtures=statics, attached=attached, by_id=by_id)


def _number_fixtures(
    statics: _Statics, plan_ids: list[str], id_map: dict[str, str]
) -> list[_Entity]:
    """GridHome ids in a deterministic order (added to ``id_map``); returns the fixtures in the
    order they pick their cells: the ones the plan touches first."""
    fx_gid = _number((e.alfred_id, e.ref.cls) for e in statics.fixtures)
    for e in statics.fixtures:
        e.gid = fx_gid[e.alfred_id]
    for oid, e in statics.by_id.items():
        id_map[oid] = e.gid
    touched = {statics.by_id[o].gid for o in plan_ids if o in statics.by_id}
    return sorted(statics.fixtures, key=lambda e: (e.gid not in touched, e.alfred_id))


def _attached_hosts(
    attached: list[_Entity], fx_ref: dict[str, ObjectRef], id_map: dict[str, str]
) -> list[tuple[_Entity, str, str]]:
    """(entity, GridHome id, host fixture) of every attached thing (DeskLamps, Faucets): the
    nearest fixture it attaches to; the ids are added to ``id_map``."""
    att_gid = _number((e.alfred_id, e.ref.cls) for e in attached)
    out: list[tuple[_Entity, str, str]] = []
    for e in attached:
        hosts = [g for g, r in fx_ref.items() if r.cls in ATTACHED_ON.get(e.ref.cls, ())]
        host = min(
            hosts or list(fx_ref), key=lambda g: (_dist3(fx_ref[g], e.ref.x, e.ref.y, e.ref.z), g)
        )
        id_map[e.alfred_id] = att_gid[e.alfred_id]
        out.append((e, att_gid[e.alfred_id], host))
    return out


def _movable_hosts(
    traj: Trajectory,
    movables: _Movables,
    fx_ref: dict[str, ObjectRef],
    id_map: dict[str, str],
    sources: dict[str, ObjectRef],
    pose_source: dict[str, ObjectRef],
) -> dict[str, str]:
    """GridHome id of each movable object -> the fixture it starts in: the one the plan takes
    it from, else the nearest (3D) that accepts it, narrowed by what the plan tells."""

    def from_openable(base: str) -> bool:
        # Taken from an openable without opening it: that one starts open (_initially_open).
        src = sources.get(base)
        return src is not None and src.cls in CLASSES and CLASSES[src.cls].openable

    carried = {
        "|".join(a.object_id.split("|")[:4])
        for a in traj.low_actions
        if a.api_action == "PickupObject" and a.object_id
    }
    settled = {
        id_map[b]
        for b in (
            "|".join(a.object_id.split("|")[:4])
            for a in traj.low_actions
            if a.api_action == "SliceObject" and a.object_id
        )
        if b in id_map and b not in carried and traj.pddl_params.parent_target
    }
    picked_in_open = {
        id_map[b] for b in _used_without_opening(traj) if b in id_map and not from_openable(b)
    }
    obj_host: dict[str, str] = {}
    for i, p in enumerate(movables.kept):
        gid = movables.gid[str(i)]
        cands = [g for g, r in fx_ref.items() if p.cls in CLASSES[r.cls].accepts]
        src = pose_source.get(gid)
        if gid in settled:
            # The plan slices the target where it lies and never carries it: it already lay on
            # the goal receptacle (ALFRED only records plans that reach the goal).
            on_goal = [g for g in cands if fx_ref[g].cls == traj.pddl_params.parent_target]
            cands = on_goal or cands
        if gid in picked_in_open:
            # The plan uses it without opening anything: it is not inside a closed container
            # (ALFRED has a floor; GridHome puts such things on the nearest open-topped fixture).
            cands = [g for g in cands if not CLASSES[fx_ref[g].cls].openable] or [
                g for g in fx_ref if not CLASSES[fx_ref[g].cls].openable
            ]
        if src is not None:
            named = [g for g in cands if fx_ref[g].cls == src.cls]
            if named:
                cands = [min(named, key=lambda g: (_dist3(fx_ref[g], src.x, src.y, src.z), g))]
        obj_host[gid] = min(
            cands or list(fx_ref), key=lambda g: (_dist3(fx_ref[g], p.x, p.y, p.z), g)
        )
    return obj_host


def _grid(
    layout: Layout,
    traj: Trajectory,
    statics: _Statics,
    movables: _Movables,
    plan_poses: dict[str, list[InteractionPose]],
    margin: int,
) -> tuple[GridFrame, set[Cell]]:
    """The frame covering the floor and everything placed or walked on, and its free cells:
    the layout's reachable points plus the expert's own walk."""
    extra = [(e.ref.x, e.ref.z) for e in statics.fixtures + statics.attached] + expert_walk(traj)
    extra += [(p.x, p.z) for p in movables.kept] + [(traj.init_action.x, traj.init_action.z)]
    for pl in plan_poses.values():
        extra += [(p.x, p.z) for p in pl]
    frame = GridFrame.from_points(layout.reachable, extra, margin)
    free = {frame.world_to_cell(float(x), float(z)) for x, z in layout.reachable}
    free |= {frame.world_to_cell(x, z) for x, z in expert_walk(traj)}
    return frame, free


def _scene(
    traj: Trajectory,
    room: str,
    frame: GridFrame,
    free: set[Cell],
    order: list[_Entity],
    fixtures: list[_Entity],
    movables: _Movables,
    obj_host: dict[str, str],
) -> Scene:
    """The fixtures' cells (``_assign_cells``, in ``order``) and the blocked rest as walls."""
    claims: dict[str, list[tuple[float, float]]] = {}
    for i, p in enumerate(movables.kept):
        claims.setdefault(obj_host[movables.gid[str(i)]], []).append((p.x, p.z))
    fx_cells = _assign_cells(order, frame, free, claims)
    placed = tuple(
        Fixture(id=e.gid, cls=e.ref.cls, cells=tuple(fx_cells[e.gid]))
        for e in sorted(fixtures, key=lambda e: e.gid)
    )
    owned = {c for f in placed for c in f.cells}
    walls = frozenset(
        (c, r)
        for r in range(frame.height)
        for c in range(frame.width)
        if (c, r) not in free and (c, r) not in owned
    )
    return Scene(
        scene_id=f"alfred:{traj.split}/{traj.id}",
        room_type=room,
        width=frame.width,
        height=frame.height,
        walls=walls,
        fixtures=placed,
        style=traj.floor_plan,
    )


def _initial_objects(
    traj: Trajectory,
    scene: Scene,
    frame: GridFrame,
    free: set[Cell],
    att_host: list[tuple[_Entity, str, str]],
    movables: _Movables,
    obj_host: dict[str, str],
    opened: set[str],
) -> list[ObjectState]:
    """Fixtures, then attached things, then movable objects, each on its host's cell nearest
    to where ALFRED has it; on/off from the scene's toggles, open as the plan shows."""

    def place(fid: str, x: float, z: float) -> Cell:
        # The host's cell nearest the object among those next to free floor, which are always
        # visible from that floor; a cell deep inside furniture may be hidden behind walls.
        cells = scene.fixture_by_id[fid].cells
        edge = [
            c
            for c in cells
            if any((c[0] + d[0], c[1] + d[1]) in free for d in HEADING_DELTA.values())
        ]
        return min(
            edge or cells,
            key=lambda c: (
                math.hypot(frame.cell_to_world(*c)[0] - x, frame.cell_to_world(*c)[1] - z),
                c,
            ),
        )

    toggled = {t.object_type: t.is_on for t in traj.object_toggles}
    objects: list[ObjectState] = [
        ObjectState(
            id=f.id,
            cls=f.cls,
            parent=None,
            cell=f.cells[0],
            is_on=toggled.get(f.cls, False),
            is_open=f.id in opened,
        )
        for f in scene.fixtures
    ]
    for e, gid, host in att_host:
        objects.append(
            ObjectState(
                id=gid,
                cls=e.ref.cls,
                parent=host,
                cell=place(host, e.ref.x, e.ref.z),
                is_on=toggled.get(e.ref.cls, False),
            )
        )
    for i, p in enumerate(movables.kept):
        gid = movables.gid[str(i)]
        host = obj_host[gid]
        objects.append(
            ObjectState(
                id=gid, cls=p.cls, parent=host, cell=place(host, p.x, p.z), is_open=gid in opened
            )
        )
    return objects


def _start_pose(traj: Trajectory, frame: GridFrame, scene: Scene) -> Pose:
    """ALFRED's init_action on the grid; the nearest free cell when it falls on a blocked one."""
    start = frame.world_to_cell(traj.init_action.x, traj.init_action.z)
    if start not in scene.free:
        start = min(scene.free, key=lambda c: ((c[0] - start[0]) ** 2 + (c[1] - start[1]) ** 2, c))
    return Pose(start[0], start[1], heading_of(traj.init_action.rotation))


@dataclass(frozen=True)
class ImportedEpisode:
    """A real ALFRED trajectory as a GridHome episode."""

    traj: Trajectory
    state: State
    task: TaskSpec
    annotations: list[Annotation]
    frame: GridFrame
    id_map: dict[str, str]
    dropped: tuple[str, ...] = ()

    @property
    def id(self) -> str:
        return self.traj.id

    @property
    def instructions(self) -> list[GridAnnotation]:
        """The human annotations in GridHome's instruction type (goal text, one step per
        high-level action), so ALFRED and generated episodes read the same way."""
        return [
            GridAnnotation(goal=a.task_desc, steps=list(a.high_descs)) for a in self.annotations
        ]


def import_trajectory(source: AlfredSource, traj: Trajectory) -> ImportedEpisode:
    """Scene + initial State + TaskSpec + the human annotations as instructions."""
    imp = build_scene(source.layout(traj.floor_plan), traj)
    pp = traj.pddl_params
    try:
        task = TaskSpec(
            task_type=traj.task_type,
            object_target=pp.object_target,
            parent_target=pp.parent_target,
            toggle_target=pp.toggle_target,
            mrecep_target=pp.mrecep_target,
            object_sliced=pp.object_sliced,
        )
    except ValueError as exc:
        raise AlfredImportError(f"GridHome has no such task: {exc}") from exc
    return ImportedEpisode(
        traj=traj,
        state=imp.state,
        task=task,
        annotations=list(traj.annotations),
        frame=imp.frame,
        id_map=imp.id_map,
        dropped=imp.dropped,
    )


# --------------------------------------------------------------------------- replay


@dataclass(frozen=True)
class ReplayResult:
    """The outcome of replaying ALFRED's expert plan in the imported scene."""

    ok: bool
    reason: str  # "" when ok
    steps: int
    gc_satisfied: int = 0
    gc_total: int = 0
    redirects: tuple[str, ...] = ()  # non-goal puts GridHome refused, moved to another fixture
    state: State | None = field(default=None, repr=False, compare=False)


def plan_path(state: State, target_id: str) -> list[LowAction] | None:
    """Shortest MoveAhead/Rotate sequence to a pose from which ``target_id`` is interactable
    (GridHome's own in_reach test), by GridHome's breadth-first walker; None if none.

    Only poses within interaction range of the target's cells are tested, which keeps the
    (costly) visibility checks to a few dozen poses."""
    targets = state.cells_of(target_id)
    if not targets:
        return None
    r = INTERACT_RANGE_CELLS

    def reaches(pose: PoseKey) -> bool:
        x, y, heading = pose
        near = any(abs(x - t[0]) <= r and abs(y - t[1]) <= r for t in targets)
        return near and in_reach(state, target_id, Pose(x, y, heading))

    kinds = walk_to(state.scene, state.agent, reaches)
    return None if kinds is None else [LowAction(kind) for kind in kinds]


def _run(state: State, actions: Iterable[LowAction]) -> tuple[State, str]:
    for a in actions:
        state, res = step(state, a)
        if not res.success:
            return (
                state,
                f"{a.kind}{'' if a.object_id is None else ' ' + a.object_id}: {res.message}",
            )
    return state, ""


def _walk_to(state: State, target_id: str, no_path: str) -> tuple[State, str]:
    """Walks to a pose that reaches ``target_id``: the state after, and "" or why it could not
    (``no_path`` when no pose reaches it, else the step that failed on the way)."""
    path = plan_path(state, target_id)
    if path is None:
        return state, no_path
    state, err = _run(state, path)
    return state, f"walking to {target_id}: {err}" if err else ""


def replay_expert(ep: ImportedEpisode) -> ReplayResult:
    """Replays ALFRED's expert: for each GotoLocation, the planner walks to a pose from which the
    next step's object is interactable; then the step's interaction low actions run with
    objectIds mapped to GridHome ids (re-planning a walk when a target is out of reach, e.g.
    because GridHome put a fixture's cell a little off ALFRED's). Success = GridHome's goal test."""
    traj = ep.traj
    state = ep.state
    by_idx: dict[int, list[Any]] = {}
    for a in traj.low_actions:
        if a.api_action in INTERACT_KINDS:
            by_idx.setdefault(a.high_idx, []).append(a)

    def target_of(a: Any) -> str:
        oid = a.receptacle_object_id if a.api_action == "PutObject" else a.object_id
        if oid is None or oid not in ep.id_map:
            raise AlfredImportError(
                f"{a.api_action} at high_idx {a.high_idx} names no known object"
            )
        return ep.id_map[oid]

    redirects: list[str] = []
    goal_classes = {ep.task.object_target, ep.task.mrecep_target} - {""}

    def fail(reason: str) -> ReplayResult:
        return ReplayResult(False, reason, state.step, redirects=tuple(redirects), state=state)

    for h in traj.high_pddl:
        if h.action == "GotoLocation":
            later = [a for hi in sorted(by_idx) if hi > h.high_idx for a in by_idx[hi]]
            if not later:
                continue
            goal = target_of(later[0])
            why = f"no path to a pose that reaches {goal} (high_idx {h.high_idx})"
            state, err = _walk_to(state, goal, why)
            if err:
                return fail(err)
            continue
        for a in by_idx.get(h.high_idx, []):
            tid = target_of(a)
            held = state.obj(state.holding) if state.holding is not None else None
            if (
                a.api_action == "PutObject"
                and held is not None
                and held.cls not in goal_classes
                and held.cls not in CLASSES[state.obj(tid).cls].accepts
            ):
                # ALFRED parks a used knife wherever it stands (in the fridge, in a pot); GridHome's
                # table refuses some of those spots. The spot is no part of the goal, so put it on
                # the nearest fixture that takes it instead, and say so in the result.
                alt = _nearest_accepting(state, held.cls)
                if alt is None:
                    return fail(f"no fixture takes {held.id} (ALFRED put it in {tid})")
                redirects.append(f"{held.id}: {tid} -> {alt[0]}")
                state, err = _run(state, [*alt[1], LowAction("PutObject", alt[0])])
                if err:
                    return fail(f"redirected put of {held.id}: {err}")
                continue
            if not in_reach(state, tid):
                why = f"no pose reaches {tid} for {a.api_action} (high_idx {h.high_idx})"
                state, err = _walk_to(state, tid, why)
                if err:
                    return fail(err)
            state, err = _run(state, [LowAction(a.api_action, tid)])
            if err:
                return fail(err)
    if ep.task.task_type == "look_at_obj_in_light" and not goal_satisfied(state, ep.task):
        # ALFRED's expert ends facing the lamp; GridHome's walker stops at the nearest pose for
        # the last pickup, which may face away. Turn to the lamp (a walk only, no interaction).
        lamps = [o.id for o in state.objects if o.cls == ep.task.toggle_target and o.is_on]
        for lamp in lamps:
            path = plan_path(state, lamp)
            if path is not None:
                state, err = _run(state, path)
                if err:
                    return fail(f"turning to {lamp}: {err}")
                break
    sat, total = goal_conditions(state, ep.task)
    reason = "" if sat == total else f"goal not satisfied ({sat}/{total} conditions)"
    return ReplayResult(sat == total, reason, state.step, sat, total, tuple(redirects), state)


def _nearest_accepting(state: State, cls: str) -> tuple[str, list[LowAction]] | None:
    """The open-topped fixture taking ``cls`` with the shortest walk, and that walk."""
    best: tuple[int, str, list[LowAction]] | None = None
    a = state.agent
    fixtures = sorted(
        (
            f
            for f in state.scene.fixtures
            if cls in CLASSES[f.cls].accepts and not CLASSES[f.cls].openable
        ),
        key=lambda f: min(abs(c[0] - a.x) + abs(c[1] - a.y) for c in f.cells),
    )
    for f in fixtures[:8]:  # the nearest few by grid distance; walking them all is slow
        path = plan_path(state, f.id)
        if path is not None and (best is None or len(path) < best[0]):
            best = (len(path), f.id, path)
    return None if best is None else (best[1], best[2])
