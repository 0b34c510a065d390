"""How `thinkbot eval` runs an ablation row: in this process or over a Ray cluster, streaming
each finished episode to its JSON Lines file, and resuming from that file after a kill.

- Streaming: every finished episode is appended to ``OUT.<ablation>.jsonl`` at once (one
  line, flushed), in the order episodes finish; when the row is done the file is rewritten in
  episode order, so a finished run writes the same file with or without Ray.
- Resume: rows already in that file are kept and their episodes not run again (the row key
  names an episode stably, see ``thinkbot.agent.records``); a line cut short by the kill is
  dropped and its episode runs again.
- Ray (``--ray ADDRESS``): one actor per worker, each holding its own planning service (the
  models in process, or a client for ``--service URL``) and running whole episodes; the
  driver hands each idle actor the next episode. Episodes are self-contained (the initial
  state travels with them), so workers need neither the ALFRED files nor the driver's state.
  ``local`` starts a Ray of this machine's own (``ray.init()``); ``auto`` or ``HOST:PORT``
  joins a running cluster (``ray start --head`` / ``ray start --address``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import Ablation, get_ablation
from thinkbot.agent.episodes import EvalEpisode
from thinkbot.agent.evaluation import EpisodeRecord, evaluate, run_episode
from thinkbot.agent.executor import Executor
from thinkbot.agent.records import EpisodeRow, write_jsonl

LOCAL = "local"
# A shared 24 GB machine: Ray's default object store takes 30% of memory; episodes and rows
# are kilobytes, so a small store is plenty.
OBJECT_STORE_BYTES = 200 * 1024 * 1024


def finished_rows(path: Path) -> dict[str, EpisodeRow]:
    """The rows a previous run streamed to ``path``, by key. A last line cut short (the run
    was killed while writing it) is dropped; a malformed line elsewhere raises ValueError."""
    if not path.exists():
        return {}
    lines = path.read_text().split("\n")
    done: dict[str, EpisodeRow] = {}
    for n, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            row = EpisodeRow.from_json(json.loads(text))
        except (ValueError, TypeError) as exc:
            if n == len(lines):  # no newline after it: the write was interrupted
                break
            raise ValueError(f"{path}:{n}: {exc} (delete the file to start over)") from exc
        done[row.key] = row
    return done


class _Stream:
    """Appends rows to the JSON Lines file as they finish (flushed: a kill loses at most the
    line being written)."""

    def __init__(self, path: Path, keep: bool) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        if keep and path.exists():
            # Drop a cut-short last line so that appended rows start on a line of their own.
            text = path.read_text()
            if text and not text.endswith("\n"):
                path.write_text(text[: text.rfind("\n") + 1])
        self._file = path.open("a" if keep else "w")

    def write(self, row: EpisodeRow) -> None:
        self._file.write(row.line() + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class _EpisodeWorker:
    """Inside a Ray actor: one planning service, one executor per ablation row."""

    def __init__(self, service_url: str | None) -> None:
        from thinkbot.cli import service_runner

        self._stack = ExitStack()
        context = service_runner.remote(service_url) if service_url else service_runner.in_process()
        self._client = self._stack.enter_context(context)
        self._executors: dict[str, Executor] = {}

    def ready(self) -> int:
        return os.getpid()

    def run(self, ablation: str, episode: EvalEpisode) -> str:
        """The episode's row as its JSON line (plain data: no simulator objects travel back)."""
        executor = self._executors.get(ablation)
        if executor is None:
            executor = self._executors[ablation] = Executor(self._client, get_ablation(ablation))
        return run_episode(executor, episode).row.line()


@dataclass
class RayPool:
    """Actors on a Ray cluster that run episodes; made once for all rows of a command."""

    address: str
    workers: int
    service_url: str | None
    _actors: list[Any] = field(default_factory=list)

    def start(self) -> None:
        import ray

        if not ray.is_initialized():
            # The actors build their services from the driver's THINKBOT_* settings and
            # thread count. The torch thread count changes the localizer's heatmaps in the
            # last bits (up to 4e-7 here: MKL's sgemm, and oneDNN takes 1x1 convolutions
            # only with more than one thread), though no row changed in 140 episodes
            # (GridHome valid_seen 60 + hard 40 + ALFRED valid_seen 40, 1 vs 2 threads).
            # Each worker's own string-hash seed does not matter: the agent never follows a
            # set's order (tests/test_agent_determinism.py).
            env = {
                k: v
                for k, v in os.environ.items()
                if k.startswith("THINKBOT_") or k == "OMP_NUM_THREADS"
            }
            if self.address == LOCAL:
                ray.init(
                    num_cpus=self.workers,
                    object_store_memory=OBJECT_STORE_BYTES,
                    include_dashboard=False,
                    runtime_env={"env_vars": env},
                    log_to_driver=False,
                )
            else:
                ray.init(address=self.address, runtime_env={"env_vars": env}, log_to_driver=False)
        actor = ray.remote(num_cpus=1)(_EpisodeWorker)
        self._actors = [actor.remote(self.service_url) for _ in range(self.workers)]
        ray.get([a.ready.remote() for a in self._actors])  # fail here if a service cannot start

    def run(
        self, ablation: str, episodes: Sequence[EvalEpisode], on_row: Callable[[EpisodeRow], None]
    ) -> list[EpisodeRow]:
        """Runs ``episodes``; calls ``on_row`` as each finishes; returns rows in input order."""
        import ray

        if not self._actors:
            self.start()
        rows: dict[int, EpisodeRow] = {}
        pending: dict[Any, tuple[Any, int]] = {}
        queue = list(range(len(episodes)))[::-1]
        for actor in self._actors:
            if queue:
                i = queue.pop()
                pending[actor.run.remote(ablation, episodes[i])] = (actor, i)
        while pending:
            [ref], _ = ray.wait(list(pending), num_returns=1)
            actor, i = pending.pop(ref)
            row = EpisodeRow.from_json(json.loads(ray.get(ref)))
            rows[i] = row
            on_row(row)
            if queue:
                j = queue.pop()
                pending[actor.run.remote(ablation, episodes[j])] = (actor, j)
        return [rows[i] for i in range(len(episodes))]

    def close(self) -> None:
        import ray

        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        ray.shutdown()


@dataclass
class RowRunner:
    """Runs one ablation row for `thinkbot eval`: where (this process or ``pool``), streamed
    to ``path_for(ablation name)``, resuming from it when ``resume``."""

    path_for: Callable[[str], Path]
    resume: bool = False
    pool: RayPool | None = None
    notes: list[str] = field(default_factory=list)

    def run(
        self,
        client: Any,
        ablation: Ablation,
        episodes: Sequence[EvalEpisode],
        on_episode: Callable[[EpisodeRecord], None],
    ) -> list[EpisodeRecord]:
        path = self.path_for(ablation.name)
        done = finished_rows(path) if self.resume else {}
        wanted = {e.key for e in episodes}
        kept = {k: r for k, r in done.items() if k in wanted}
        if self.resume:
            self.notes.append(
                f"{ablation.name}: resuming, {len(kept)} of {len(episodes)} episodes already "
                f"in {path}"
            )
        todo = [e for e in episodes if e.key not in kept]
        for e in episodes:
            if e.key in kept:
                on_episode(EpisodeRecord(kept[e.key], None))
        stream = _Stream(path, keep=self.resume)
        # The stream keeps only the rows of this run's episodes (a resumed file may hold
        # others); everything is in episode order once the row is done.
        new: dict[str, EpisodeRow] = {}
        try:
            if self.pool is None:

                def local(rec: EpisodeRecord) -> None:
                    stream.write(rec.row)
                    new[rec.row.key] = rec.row
                    on_episode(rec)

                evaluate(client, ablation, todo, on_episode=local)
            else:

                def remote(row: EpisodeRow) -> None:
                    stream.write(row)
                    new[row.key] = row
                    on_episode(EpisodeRecord(row, None))

                self.pool.run(ablation.name, todo, remote)
        finally:
            stream.close()
        rows = [kept.get(e.key) or new[e.key] for e in episodes]
        write_jsonl(path, rows)
        return [EpisodeRecord(r, None) for r in rows]
