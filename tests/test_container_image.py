"""The container image, really built and run: scripts/container.sh build + smoke.

A pytest test rather than a step of scripts/test.sh, so that `pytest -k container` runs it
alone, its time is reported with the other slow tests, and a machine with no usable engine
shows one skip line naming the package instead of a failed CI run. The script builds
offline (a host wheelhouse, `--no-index` in the image) and runs the image with no network.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NO_ENGINE = 3  # scripts/container.sh's exit status when no engine can be used here


@pytest.mark.slow
# Cold (no cached base, wheels or layers): 9 min on this 2-core host at load 12 to 15 (README
# "Container" has the stages); warm, about 4 min.
@pytest.mark.timeout(1800)
def test_the_image_builds_offline_and_answers_without_network(tmp_path: Path) -> None:
    env = {**os.environ, "THINKBOT_IMAGE": "thinkbot:ci-smoke"}
    out = subprocess.run(
        ["bash", str(ROOT / "scripts" / "container.sh"), "all"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=1750,
    )  # fmt: skip
    if out.returncode == NO_ENGINE:
        pytest.skip(f"no container engine here: {out.stderr.strip().splitlines()[-1]}")
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    log = out.stdout + out.stderr
    assert "/readyz 200" in log and "/complete 200" in log and "/localize 200" in log
    assert "no network" in log and " MB" in log
    assert "(uid 0)" not in log
