"""What a person sees from `thinkbot demo` when its output goes to a pipe or a log: whole
lines and no third-party progress bars (transformers' "Loading weights" while the text
encoder loads); `-v` is for those."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_piped_demo_output_is_whole_lines_without_progress_bars(tmp_path: Path) -> None:
    env = {
        k: v for k, v in os.environ.items() if k not in ("COLUMNS", "HF_HUB_DISABLE_PROGRESS_BARS")
    }
    done = subprocess.run(
        [
            str(Path(sys.executable).parent / "thinkbot"),
            "demo",
            "--episodes",
            "1",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env={k: v for k, v in env.items() if not k.startswith("THINKBOT_")},
    )
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout + done.stderr
    assert "Loading weights" not in out and "it/s]" not in out, out
    # One line per episode, as long as it is (rich's 80-column fallback used to break it),
    # and the table's header row whole.
    episode = re.search(r"^  \S+ \S+: \S+, \d+ steps .* /localize$", out, re.M)
    assert episode is not None and len(episode.group(0)) > 80, out
    assert re.search(r"^┃ ablation ┃.* GC ┃.* PLWGC ┃.*┃$", out, re.M), out
