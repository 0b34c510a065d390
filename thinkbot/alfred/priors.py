"""Derives GridHome's placement and task priors from ALFRED *train* data.

Run once; the output is committed as ``sim/data/alfred_priors.json`` so GridHome needs no ALFRED
checkout at run time::

    python -m thinkbot.alfred.priors ../shared/alfred/alfred_lite.tar.gz \
        sim/data/alfred_priors.json

It reads only the ``train`` split (never valid or test) and counts, per room type:

- ``placement``: for each object class, which receptacle class it starts in (the receptacle of
  the first ``PickupObject`` of that object in the expert plan, ALFRED's
  ``coordinateReceptacleObjectId``);
- ``receptacles``: how many receptacles of each class a floor plan has (``layouts/*-openable.json``,
  whose keys are the receptacles' objectIds), averaged over the train floor plans;
- ``tasks``: how often each (task_type, object_target, mrecep_target, parent_target, toggle_target,
  object_sliced) combination occurs;
- ``accepts`` (all room types together): for each receptacle class, which object classes ALFRED
  itself has in it: every ``PutObject`` of the low-level plans (objectId into receptacleObjectId,
  goal puts and the knives the expert parks alike) plus every starting placement the plans show
  (the ``coordinateReceptacleObjectId`` of a ``PickupObject``). Slices count as their whole class
  (``AppleSliced_2`` is an Apple), as GridHome slices in place. GridHome's capability table merges
  these pairs with its hand-written ones.
"""

from __future__ import annotations

import json
import sys
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

from thinkbot.alfred.reader import open_alfred, room_type_of
from thinkbot.vocabulary import whole_of


def class_of(object_id: str) -> str:
    """``Sink|x|y|z|SinkBasin`` names the basin; otherwise the class is the first field."""
    parts = object_id.split("|")
    return parts[4] if len(parts) == 5 else parts[0]


def whole_class_of(object_id: str) -> str:
    """The class of an object, a slice counted as its whole (``Apple|..|AppleSliced_2`` -> Apple,
    ``Egg|..|EggCracked_0`` -> Egg), since GridHome slices in place."""
    return whole_of(class_of(object_id).split("_")[0])[0]


def derive(root: Path) -> dict[str, Any]:
    placement: dict[str, dict[str, Counter[str]]] = defaultdict(lambda: defaultdict(Counter))
    tasks: dict[str, Counter[tuple[str, str, str, str, str, bool]]] = defaultdict(Counter)
    accepts: dict[str, Counter[str]] = defaultdict(Counter)
    source = open_alfred(root)
    train_plans: set[str] = set()
    for traj in source.trajectories("train"):
        train_plans.add(traj.floor_plan)
        room = traj.room_type
        p = traj.pddl_params
        tasks[room][
            (
                traj.task_type,
                p.object_target,
                p.mrecep_target,
                p.parent_target,
                p.toggle_target,
                p.object_sliced,
            )
        ] += 1
        for low in traj.low_actions:
            if low.api_action == "PutObject" and low.receptacle_object_id is not None:
                accepts[class_of(low.receptacle_object_id)][
                    whole_class_of(low.object_id or "")
                ] += 1
        seen: set[str] = set()
        for high in traj.high_pddl:
            source_recep = high.coordinate_receptacle
            if high.action != "PickupObject" or source_recep is None:
                continue
            oid = high.object_id or ""
            # Every pickup shows where that object lay (a slice counts as its whole class).
            accepts[source_recep.cls][whole_class_of(oid)] += 1
            if oid in seen or whole_of(class_of(oid).split("_")[0])[1]:  # a piece
                continue
            seen.add(oid)
            placement[room][class_of(oid)][source_recep.cls] += 1
    recep_totals: dict[str, Counter[str]] = defaultdict(Counter)
    plans_per_room: Counter[str] = Counter()
    for floor_plan in source.floor_plans():
        if floor_plan not in train_plans:
            continue
        room = room_type_of(floor_plan)
        plans_per_room[room] += 1
        recep_totals[room].update(class_of(oid) for oid in source.layout(floor_plan).receptacles)
    return {
        "source": "ALFRED json_2.1.0 train split and gen/layouts of its floor plans",
        "placement": {
            # Ties broken by name, so a tarball and an unpacked tree give the same file.
            room: {
                obj: dict(sorted(c.items(), key=lambda kv: (-kv[1], kv[0])))
                for obj, c in sorted(objs.items())
            }
            for room, objs in sorted(placement.items())
        },
        "receptacles": {
            room: {
                cls: round(n / plans_per_room[room], 3)
                for cls, n in sorted(recep_totals[room].items())
            }
            for room in sorted(recep_totals)
        },
        "tasks": {
            room: [[*key, n] for key, n in sorted(c.items())] for room, c in sorted(tasks.items())
        },
        "accepts": {
            recep: dict(sorted(c.items(), key=lambda kv: (-kv[1], kv[0])))
            for recep, c in sorted(accepts.items())
        },
    }


def main(argv: list[str]) -> None:
    if len(argv) != 2:
        raise SystemExit("usage: python -m thinkbot.alfred.priors ALFRED_ROOT_OR_TARBALL OUT.json")
    out = derive(Path(argv[0]))
    Path(argv[1]).write_text(json.dumps(out, indent=1, sort_keys=False) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
