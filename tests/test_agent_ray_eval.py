"""`thinkbot eval --ray` on a real two-node Ray cluster on 127.0.0.1: the same rows as the
single-process run, streamed as episodes finish, and resumed after the driver is killed."""

from __future__ import annotations

import importlib.util
import json
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import free_port, stop_process_group
from thinkbot.agent.records import EpisodeRow, read_jsonl
from thinkbot.cli.distributed_eval import finished_rows
from thinkbot.cli.evaluate import rows_path

EPISODES = 6
THINKBOT = [sys.executable, "-c", "from thinkbot.cli.app import main; main()"]
RAY = Path(sys.executable).parent / "ray"


def _row(i: int) -> EpisodeRow:
    return EpisodeRow(
        key=f"valid_seen/ep{i}/0", split="valid_seen", trajectory=f"ep{i}", annotation=0,
        ablation="full", task_type="pick_and_place_simple", hard=False, built=True,
        skip_reason="", success=True, gc_satisfied=1, gc_total=1, gc=1.0, path_len=3,
        expert_len=3, complete_calls=1, localize_calls=0, failed_actions=0,
    )  # fmt: skip


def test_a_line_cut_short_by_a_kill_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "eval.full.jsonl"
    path.write_text(_row(0).line() + "\n" + _row(1).line() + "\n" + _row(2).line()[:40])
    assert list(finished_rows(path)) == ["valid_seen/ep0/0", "valid_seen/ep1/0"]
    path.write_text(_row(0).line() + "\n{not json}\n" + _row(2).line() + "\n")
    with pytest.raises(ValueError, match=r"eval\.full\.jsonl:2"):
        finished_rows(path)
    assert rows_path(tmp_path / "out.json", "no-graph") == tmp_path / "out.no-graph.jsonl"


@pytest.fixture
def ray_cluster(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """A head and a second node, 1 CPU and a 100 MB object store each, on 127.0.0.1. Each
    node is a `ray start --block` in its own process group, stopped by that group (never
    `ray stop`, which would stop every Ray on this shared machine).

    Recent Ray (2.5x and later) turns token authentication on by default, and a head without
    a token refuses to start; the cluster gets a fresh token of its own through
    RAY_AUTH_TOKEN, which every process of the test inherits (nodes, probes and the eval
    driver), as a real cluster's machines would share theirs. Older Ray ignores it."""
    if importlib.util.find_spec("ray") is None or not RAY.exists():
        pytest.skip("Ray is not installed: pip install 'thinkbot[ray]'")
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    port = free_port()
    address = f"127.0.0.1:{port}"
    # Ray puts sockets under its temp dir, and a socket path may be at most 107 bytes.
    temp = tempfile.mkdtemp(prefix="tbray", dir="/tmp")
    common = ["--block", "--num-cpus=1", "--object-store-memory=100000000",
              "--node-ip-address=127.0.0.1", "--disable-usage-stats"]  # fmt: skip
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    head = [str(RAY), "start", "--head", f"--port={port}", "--include-dashboard=false"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    nodes = [
        subprocess.Popen(
            [*head, f"--temp-dir={temp}", *common], env=env, start_new_session=True, **quiet
        )
    ]
    try:
        _wait_nodes(address, 1)
        second = [str(RAY), "start", f"--address={address}", *common]
        nodes.append(subprocess.Popen(second, env=env, start_new_session=True, **quiet))
        _wait_nodes(address, 2)
        yield address
    finally:
        for node in reversed(nodes):
            stop_process_group(node)


def _wait_nodes(address: str, count: int, timeout_s: float = 180) -> None:
    deadline = time.monotonic() + timeout_s
    script = (
        "import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False); "
        "print(sum(n['Alive'] for n in ray.nodes()))"
    )
    while True:
        out = subprocess.run(
            [sys.executable, "-c", script, address], capture_output=True, text=True, timeout=120
        )
        if out.returncode == 0 and out.stdout.strip().splitlines()[-1:] == [str(count)]:
            return
        assert time.monotonic() < deadline, f"Ray cluster did not reach {count} nodes: {out}"
        time.sleep(1)


def _eval(out: Path, *extra: str) -> list[str]:
    return [*THINKBOT, "eval", "--episodes", str(EPISODES), "--json", str(out), *extra]


@pytest.mark.slow
def test_ray_rows_equal_the_single_process_rows_and_resume_after_a_kill(
    ray_cluster: str, tmp_path: Path
) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    base = tmp_path / "base.json"
    done = subprocess.run(_eval(base), capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    want = read_jsonl(rows_path(base, "full"))
    assert len(want) == EPISODES

    # Killed while running: rows stream to the .jsonl as episodes finish.
    out = tmp_path / "ray.json"
    stream = rows_path(out, "full")
    driver = subprocess.Popen(
        _eval(out, "--ray", ray_cluster, "--ray-workers", "2"),
        env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )  # fmt: skip
    deadline = time.monotonic() + 400
    while len(finished_rows(stream)) < 2:
        assert driver.poll() is None, "the Ray evaluation exited before it was killed"
        assert time.monotonic() < deadline, "no episode streamed to the .jsonl"
        time.sleep(0.1)
    os.killpg(driver.pid, signal.SIGKILL)
    driver.wait()
    streamed = finished_rows(stream)
    assert 2 <= len(streamed) < EPISODES, "kill came too late to test resuming"
    assert not out.exists(), "the document is written only when every row is done"
    by_key = {r.key: r for r in want}
    assert all(by_key[k] == r for k, r in streamed.items())

    resumed = subprocess.run(
        _eval(out, "--ray", ray_cluster, "--ray-workers", "2", "--resume"),
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming, {len(streamed)} of {EPISODES} episodes already" in " ".join(
        resumed.stdout.split()
    )
    # Identical per episode and in the same order; the same summary.
    assert stream.read_text() == rows_path(base, "full").read_text()
    got, ref = json.loads(out.read_text()), json.loads(base.read_text())
    assert got["summary"] == ref["summary"] and got["episodes"] == ref["episodes"]
