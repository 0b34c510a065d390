"""The agent's own /localize calls on train episodes, as a localizer training set.

The shipped localizer learns from maps GridHome's expert walks and random walks reveal
(``thinkbot.lab.localizer_data``); at test time it is asked on the maps the executor's own
searches reveal, with the completer's sub-goal texts. This tool records those calls on
development episodes only (ALFRED train, GridHome train) so a training run can add them
(``thinkbot train-localizer --extra-data OUT.pkl``): for every call, the map the agent sent
(in the training set's channel order), its cell, the sub-goal text and target, and the truth
the training sets use (``truth_mask``: every cell holding the target now, its receptacle's
included), read from the simulator at the moment of the call.

    .venv/bin/python scripts/agent_localize_data.py OUT.pkl eval \
        --alfred ../shared/alfred --split train --start 0 --episodes 300 --ablation full ...

Several OUT files can be given to training at once, or first merged into one:

    .venv/bin/python scripts/agent_localize_data.py merge OUT.pkl IN1.pkl IN2.pkl ...

It lives in ``scripts/`` because it drives the agent and the CLI, which ``thinkbot.lab`` does
not import; like ``scripts/fit_calibration.py`` it observes the agent's ``Episode.localize``
in this process only (``scripts/localize_capture.py``).
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np
from localize_capture import run_capturing  # scripts/localize_capture.py, beside this one


def capture(out: Path, cli_args: list[str]) -> None:
    """Runs the thinkbot CLI with ``cli_args``; pickles a ``Dataset`` of its localize calls."""
    from thinkbot.agent.gridhome import GridHomeTruth
    from thinkbot.client.maps import decode_map
    from thinkbot.lab.localizer_data import Dataset, Example, Snapshot, truth_mask
    from thinkbot.models.localizer.common import map_channels
    from thinkbot.sim.mapping import CATEGORIES

    data = Dataset(categories=list(CATEGORIES))

    def observe(episode: Any, text: str, cls: str) -> None:
        if not isinstance(episode.ground_truth, GridHomeTruth):
            return
        wire = episode.beliefs.map.semantic_map()
        grid = map_channels(decode_map(wire), wire.categories, data.categories)
        truth = truth_mask(episode.ground_truth.state, cls)
        if truth.any() and cls in data.categories:  # a class the room lacks: no truth
            data.snapshots.append(Snapshot.pack(grid, (episode.pose.x, episode.pose.y)))
            bits = np.packbits(truth.ravel())
            data.examples.append(Example(len(data.snapshots) - 1, text, cls, bits, "agent"))

    run_capturing(out, cli_args, observe, data)


def merge_files(out: Path, inputs: list[Path]) -> None:
    """One ``Dataset`` file holding every input's calls, in the order given."""
    from thinkbot.lab.localizer_data import merge
    from thinkbot.lab.localizer_train import load_extra

    data = load_extra(str(inputs[0]))
    for path in inputs[1:]:
        data = merge(data, load_extra(str(path)))
    out.write_bytes(pickle.dumps(data))
    print(f"merged {len(data)} localize calls from {len(inputs)} files -> {out}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "merge":
        merge_files(Path(sys.argv[2]), [Path(p) for p in sys.argv[3:]])
    elif len(sys.argv) >= 3:
        capture(Path(sys.argv[1]), sys.argv[2:])
    else:
        raise SystemExit(__doc__)
