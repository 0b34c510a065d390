"""``TrainConfig.keep``: the weights a training saves are the best evaluation's or the last
step's, and the log says which (a tiny real run: 3 GridHome train episodes, 4 steps)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from thinkbot.lab.localizer_train import TrainConfig, train


def _run(tmp_path: Path, keep: str) -> tuple[dict[str, object], dict[str, torch.Tensor]]:
    out = tmp_path / keep
    cfg = TrainConfig(
        out=str(out),
        minutes=10.0,
        max_steps=4,
        eval_every=1,
        train_episodes=3,
        valid_episodes=2,
        valid_examples=16,
        threads=1,
        keep=keep,
        cache_dir=str(tmp_path / "cache"),
    )
    summary = train(cfg, show_progress=False)
    return summary, load_file(str(out / "model.safetensors"))


def test_last_saves_the_final_step_and_best_the_best_evaluation(
    tmp_path: Path, one_torch_thread: None
) -> None:
    # ``train`` sets torch's thread count (threads=1); the fixture restores it.
    best, best_weights = _run(tmp_path, "best")
    last, last_weights = _run(tmp_path, "last")
    history = last["history"]
    assert isinstance(history, list) and [h["step"] for h in history] == [1, 2, 3, 4]
    assert last["kept"] == "last" and last["kept_step"] == 4
    kept = last["kept_valid_seen"]
    assert isinstance(kept, dict) and kept["top1"] == history[-1]["valid_top1"]
    assert kept["loss"] == history[-1]["valid_loss"]
    assert best["kept"] == "best" and best["kept_step"] == best["best_step"]
    # Same seed, same data, same steps: the two runs differ only in what they saved.
    if best["best_step"] != 4:
        assert any(not torch.equal(best_weights[k], last_weights[k]) for k in best_weights)
    else:
        assert all(torch.equal(best_weights[k], last_weights[k]) for k in best_weights)


def test_an_unknown_keep_is_refused_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="keep must be one of"):
        train(TrainConfig(out=str(tmp_path / "x"), keep="newest"), show_progress=False)
    assert not (tmp_path / "x").exists()
