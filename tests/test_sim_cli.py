"""`thinkbot sim expert` and `thinkbot sim render` end to end, in process."""

from __future__ import annotations

import json
from pathlib import Path

from PIL import Image
from typer.testing import CliRunner

from thinkbot.cli.app import app

runner = CliRunner()


def test_sim_expert_writes_alfred_metrics(tmp_path: Path) -> None:
    out = tmp_path / "expert.json"
    res = runner.invoke(
        app, ["sim", "expert", "--split", "valid_unseen", "--episodes", "12", "--json", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "PLWSR" in res.output
    s = json.loads(out.read_text())["summary"]
    for key in ("SR", "GC", "PLWSR", "PLWGC"):
        assert s[key] == 100.0
    assert s["episodes"] == 12 and sum(s["task_types"].values()) == 12
    assert 0.0 <= s["hard_fraction"] <= 1.0


def test_sim_expert_hard_subset(tmp_path: Path) -> None:
    out = tmp_path / "hard.json"
    res = runner.invoke(
        app,
        ["sim", "expert", "--split", "test_seen", "--hard", "--episodes", "4", "--json", str(out)],
    )
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["summary"]["hard_fraction"] == 1.0


def test_sim_expert_rejects_unknown_split() -> None:
    res = runner.invoke(app, ["sim", "expert", "--split", "dev", "--episodes", "1"])
    assert res.exit_code != 0 and "unknown split" in res.output


def test_sim_render_png_and_gif(tmp_path: Path) -> None:
    png, gif = tmp_path / "s.png", tmp_path / "s.gif"
    res = runner.invoke(
        app,
        [
            "sim",
            "render",
            "--split",
            "train",
            "--seed",
            "3",
            "--out",
            str(png),
            "--gif",
            str(gif),
            "--cell-px",
            "8",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "goal:" in res.output
    with Image.open(png) as im:
        # getcolors, not getdata: Pillow deprecates getdata (removed in Pillow 14)
        colors = im.convert("RGB").getcolors(im.size[0] * im.size[1])
        assert im.size[0] >= 80 and colors is not None and len(colors) > 5
    with Image.open(gif) as g:
        assert getattr(g, "n_frames", 1) > 2
