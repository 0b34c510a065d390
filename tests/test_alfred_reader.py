"""The ALFRED reader on the shared lite data (skipped without it: tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.subgoals import heat_chain
from thinkbot.alfred.reader import (
    AlfredSource,
    GridFrame,
    gold_subgoals,
    open_alfred,
    parse_object_id,
    room_type_of,
)

HEAT_SLICED = (
    "pick_heat_then_place_in_recep-AppleSliced-None-CounterTop-13/trial_T20190907_085559_213102"
)


@pytest.fixture(scope="module")
def source(alfred_dir: Path) -> AlfredSource:
    return open_alfred(alfred_dir)


def test_parse_object_id_plain_sliced_and_part() -> None:
    ref = parse_object_id("Mug|+01.25|+00.90|-02.50")
    assert (ref.cls, ref.x, ref.y, ref.z) == ("Mug", 1.25, 0.9, -2.5)
    sliced = parse_object_id("Apple|-04.16|+00.84|+03.41|AppleSliced_1")
    assert (sliced.cls, sliced.base_cls, sliced.z) == ("AppleSliced", "Apple", 3.41)
    basin = parse_object_id("Sink|-04.19|+00.92|+03.28|SinkBasin")
    assert basin.cls == "SinkBasin" and basin.base_cls == "Sink"
    for bad in ("Mug", "Mug|a|b|c", "|1|2|3", "Mug|1|2"):
        with pytest.raises(ValueError):
            parse_object_id(bad)


def test_room_type_ranges() -> None:
    assert room_type_of("FloorPlan30") == "kitchen"
    assert room_type_of("FloorPlan201") == "living_room"
    assert room_type_of("FloorPlan323") == "bedroom"
    assert room_type_of("FloorPlan430") == "bathroom"
    for bad in ("FloorPlan31", "FloorPlan500", "Kitchen1"):
        with pytest.raises(ValueError):
            room_type_of(bad)


def test_grid_frame_round_trip_and_orientation() -> None:
    pts = np.array([[0.0, 0.0], [0.25, 0.0], [0.0, 0.5], [-0.5, -0.25]])
    frame = GridFrame.from_points(pts, margin=1)
    cells = [frame.world_to_cell(float(x), float(z)) for x, z in pts]
    for (x, z), (c, r) in zip(pts, cells, strict=True):
        assert frame.in_bounds(c, r)
        assert frame.cell_to_world(c, r) == pytest.approx((x, z))
    # x = column grows with world x; row grows as world z decreases (north/up is +z).
    assert cells[1][0] == cells[0][0] + 1 and cells[1][1] == cells[0][1]
    assert cells[2][1] == cells[0][1] - 2
    # a 4 x 4 cell bounding box plus a margin of 1 on each side
    assert (frame.width, frame.height) == (6, 6)
    assert frame.mask(pts).sum() == 4


def test_splits_and_sorted_deterministic(source: AlfredSource) -> None:
    assert source.splits() == ["train", "valid_seen"]
    ids = [t.id for t in source.trajectories("valid_seen", limit=5)]
    assert ids == sorted(ids) and len(ids) == 5
    assert ids == [t.id for t in source.trajectories("valid_seen", limit=5)]
    assert len(source.trajectory_ids("valid_seen")) == 251
    with pytest.raises(KeyError):
        list(source.trajectories("test_unseen"))


def test_trajectory_fields(source: AlfredSource) -> None:
    t = source.trajectory("train", HEAT_SLICED)
    assert t.split == "train" and t.task_type == "pick_heat_then_place_in_recep"
    assert t.pddl_params.object_target == "Apple" and t.pddl_params.object_sliced
    assert t.pddl_params.parent_target == "CounterTop"
    assert t.floor_plan == "FloorPlan13" and t.room_type == "kitchen"
    assert t.object_poses and all(p.cls and "_" in p.name for p in t.object_poses)
    assert t.init_action.rotation in (0.0, 90.0, 180.0, 270.0)
    assert [h.high_idx for h in t.high_pddl] == list(range(len(t.high_pddl)))
    assert t.high_pddl[0].action == "GotoLocation" and t.high_pddl[0].location is not None
    assert t.high_pddl[0].target_cls == "CounterTop"
    assert t.high_pddl[-1].action == "NoOp"
    assert {a.high_idx for a in t.low_actions} <= {h.high_idx for h in t.high_pddl}
    assert t.annotations and all(len(a.high_descs) >= 1 and a.task_desc for a in t.annotations)


def test_gold_subgoals_heat_sliced(source: AlfredSource) -> None:
    g = gold_subgoals(source.trajectory("train", HEAT_SLICED))
    assert g == [
        [("GotoLocation", "CounterTop", None)],
        [("PickupObject", "ButterKnife", None)],
        [("GotoLocation", "Apple", None)],
        [("SliceObject", "Apple", None)],
        [("PutObject", "ButterKnife", "SinkBasin")],
        [("PickupObject", "AppleSliced", None)],
        [("GotoLocation", "Microwave", None)],
        heat_chain("AppleSliced"),
        [("GotoLocation", "CounterTop", None)],
        [("PutObject", "AppleSliced", "CounterTop")],
        [],
    ]


def test_layout_and_frame_cover_receptacles(source: AlfredSource) -> None:
    layout = source.layout("FloorPlan13")
    assert layout.reachable.ndim == 2 and layout.reachable.shape[1] == 2
    assert np.allclose(layout.reachable / 0.25, np.rint(layout.reachable / 0.25))
    assert "Fridge" in layout.object_types
    assert any(parse_object_id(r).cls == "Fridge" for r in layout.receptacles)
    frame = GridFrame.from_layout(layout)
    free = frame.mask(layout.reachable)
    assert free.sum() == len({(round(x * 4), round(z * 4)) for x, z in layout.reachable})
    for rid in layout.receptacles:
        ref = parse_object_id(rid)
        assert frame.in_bounds(*frame.world_to_cell(ref.x, ref.z))
    with pytest.raises(KeyError):
        source.layout("FloorPlan9999")


def test_open_unpacked_root_matches_tarball(
    source: AlfredSource, alfred_tarball: Path, tmp_path: Path
) -> None:
    """An unpacked tree reads as the tarball does: the valid_seen split (every trajectory),
    one train trajectory and the layouts, unpacked here from the tarball itself."""
    import tarfile

    keep = ("alfred_lite/json_2.1.0/valid_seen/", f"alfred_lite/json_2.1.0/train/{HEAT_SLICED}/")
    with tarfile.open(alfred_tarball) as tar:
        members = [
            m
            for m in tar.getmembers()
            if m.isfile() and (m.name.startswith(keep) or "/layouts/FloorPlan13-" in m.name)
        ]
        tar.extractall(tmp_path, members=members, filter="data")
    unpacked = open_alfred(tmp_path / "alfred_lite")
    assert unpacked.splits() == source.splits()
    ids = source.trajectory_ids("valid_seen")
    assert unpacked.trajectory_ids("valid_seen") == ids and len(ids) > 200
    for tid in ids[:: len(ids) // 5]:
        assert unpacked.trajectory("valid_seen", tid) == source.trajectory("valid_seen", tid)
    assert unpacked.trajectory("train", HEAT_SLICED) == source.trajectory("train", HEAT_SLICED)
    a, b = unpacked.layout("FloorPlan13"), source.layout("FloorPlan13")
    assert np.array_equal(a.reachable, b.reachable)
    assert (a.object_types, a.receptacles) == (b.object_types, b.receptacles)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError):
        open_alfred(tmp_path / "empty")


def test_reads_a_real_checkout_layout(
    source: AlfredSource, alfred_tarball: Path, tmp_path: Path
) -> None:
    """A real ALFRED checkout keeps trajectories in data/json_2.1.0 and layouts in gen/layouts."""
    import tarfile

    traj_rel = f"json_2.1.0/train/{HEAT_SLICED}/traj_data.json"
    want = {
        f"alfred_lite/{traj_rel}": f"data/{traj_rel}",
        **{
            f"alfred_lite/layouts/FloorPlan13-{s}": f"gen/layouts/FloorPlan13-{s}"
            for s in ("layout.npy", "objects.json", "openable.json")
        },
    }
    with tarfile.open(alfred_tarball, "r|gz") as tf:
        for member in tf:
            if member.name in want:
                fh = tf.extractfile(member)
                assert fh is not None
                dest = tmp_path / want[member.name]
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(fh.read())
    checkout = open_alfred(tmp_path)
    assert checkout.splits() == ["train"]
    assert checkout.trajectory_ids("train") == [HEAT_SLICED]
    assert checkout.trajectory("train", HEAT_SLICED) == source.trajectory("train", HEAT_SLICED)
    got, ref = checkout.layout("FloorPlan13"), source.layout("FloorPlan13")
    assert np.array_equal(got.reachable, ref.reachable) and got.receptacles == ref.receptacles


def test_tarball_cache_built_once_and_memory_fallback(
    source: AlfredSource, alfred_tarball: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    tar_path = alfred_tarball
    monkeypatch.setenv("THINKBOT_CACHE", str(tmp_path / "cache"))
    fresh = open_alfred(tar_path)
    blobs = list((tmp_path / "cache" / "alfred").glob("*.blob"))
    assert len(blobs) == 1 and len(list(blobs[0].parent.glob("*.index.json"))) == 1
    assert not list(blobs[0].parent.glob("*.tmp"))
    again = open_alfred(tar_path)  # reads the cache
    t = source.trajectory("train", HEAT_SLICED)
    assert fresh.trajectory("train", HEAT_SLICED) == t == again.trajectory("train", HEAT_SLICED)
    # A cache location that cannot be created (a file in the way): members stay in memory.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("THINKBOT_CACHE", str(blocker))
    in_memory = open_alfred(tar_path)
    assert in_memory.trajectory("train", HEAT_SLICED) == t
