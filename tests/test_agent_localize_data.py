"""scripts/agent_localize_data.py records the agent's own localize calls on train episodes as
a localizer training set, and ``train-localizer --extra-data`` learns from it (real runs:
two GridHome train episodes through the in-process service, then a 2-step training)."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from thinkbot.lab.localizer_data import Dataset
from thinkbot.lab.localizer_train import TrainConfig, load_extra, train
from thinkbot.sim.mapping import CATEGORIES

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def captured(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("capture")
    out = tmp / "calls.pkl"
    args = ["eval", "--split", "train", "--hard", "--episodes", "2", "--ablation", "full"]
    args += ["--json", str(tmp / "eval.json")]
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "agent_localize_data.py"), str(out), *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "captured" in run.stderr
    return out


def test_every_call_is_kept_with_its_map_text_and_truth(captured: Path) -> None:
    data = load_extra(str(captured))
    assert len(data) > 0 and data.categories == list(CATEGORIES)
    rows = [ln for ln in (captured.parent / "eval.full.jsonl").read_text().splitlines() if ln]
    calls = sum(int(json.loads(ln)["localize_calls"]) for ln in rows)
    assert len(data) <= calls  # the calls with a truth (a class the room has), no more
    for i in range(len(data)):
        grid, text, truth, ex = data.item(i)
        assert grid.shape[0] == len(CATEGORIES) and truth.shape == grid.shape[1:]
        assert truth.any(), "a call whose target the room lacks has no truth to learn"
        assert ex.source == "agent" and ex.target in CATEGORIES
        assert ex.target.lower() in text.replace(" ", "").lower()  # "pick up the Mug"
        x, y = data.snapshots[ex.snapshot].agent
        assert grid[CATEGORIES.index("explored"), y, x] == 1  # the agent stands on its map


def test_training_adds_the_captured_calls(
    captured: Path, tmp_path: Path, one_torch_thread: None
) -> None:
    def run(extra: tuple[str, ...]) -> dict[str, object]:
        cfg = TrainConfig(
            out=str(tmp_path / f"w{len(extra)}"),
            minutes=10.0,
            max_steps=2,
            eval_every=2,
            train_episodes=3,
            valid_episodes=2,
            valid_examples=8,
            threads=1,
            extra_data=extra,
            cache_dir=str(tmp_path / "cache"),
        )
        return train(cfg, show_progress=False)

    base, more = run(()), run((str(captured),))
    assert more["train_examples"] == base["train_examples"] + len(load_extra(str(captured)))
    config = more["config"]
    assert isinstance(config, dict) and list(config["extra_data"]) == [str(captured)]


def test_merged_files_hold_every_call_in_order(captured: Path, tmp_path: Path) -> None:
    out = tmp_path / "both.pkl"
    script = str(ROOT / "scripts" / "agent_localize_data.py")
    run = subprocess.run(
        [sys.executable, script, "merge", str(out), str(captured), str(captured)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    one, both = load_extra(str(captured)), load_extra(str(out))
    assert len(both) == 2 * len(one) and len(both.snapshots) == 2 * len(one.snapshots)
    for i in (0, len(one) - 1):
        a, b = one.item(i), both.item(len(one) + i)
        assert a[1] == b[1] and (a[0] == b[0]).all() and (a[2] == b[2]).all()


def test_a_file_of_another_kind_or_other_channels_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "other.pkl"
    other.write_bytes(pickle.dumps({"not": "a dataset"}))
    with pytest.raises(ValueError, match="not a localizer Dataset"):
        load_extra(str(other))
    stale = tmp_path / "stale.pkl"
    stale.write_bytes(pickle.dumps(Dataset(categories=["obstacle", "explored"])))
    with pytest.raises(ValueError, match="other map channels"):
        load_extra(str(stale))
