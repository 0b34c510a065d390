"""Runs episodes through the executor and scores them as ALFRED does.

Every episode gives one ``thinkbot.agent.records.EpisodeRow`` (JSON Lines on disk). The
output document (``--json``) is::

    {"command": "thinkbot eval ...",
     "summary": {"SR", "GC", "PLWSR", "PLWGC", "episodes", "skipped", "SR_built",
                 "hard_episodes", "hard_SR", "ablation", "split"},
     "skipped": [{"trajectory", "annotations", "reason"}],
     "episodes": [EpisodeRow, ...]}

SR, GC, PLWSR and PLWGC are percentages from ``thinkbot.sim.metrics.summarize`` over every
episode: one the importer could not build is a failure (0 goal conditions met, its expert
length in the denominators), as on ALFRED's leaderboard. ``SR_built`` is SR over the built
episodes only, ``hard_SR`` SR over the hard ones (the expert opens a container before its
first pickup); both are null when there are none. Each row's ``failure`` is the one-line
reason its trace gives (``thinkbot.agent.trace``), or why it was not built.

The summary's GC pools the conditions of all episodes (met over total, as ALFRED does), so
it is not the mean of the per-episode ``gc`` fractions: an episode with five conditions
weighs more than one with two.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import Ablation
from thinkbot.agent.episodes import EvalEpisode
from thinkbot.agent.executor import EpisodeRun, Executor, PlanningService
from thinkbot.agent.gridhome import run_in_gridhome
from thinkbot.agent.records import EpisodeRow
from thinkbot.agent.trace import Trace, TraceRecorder

SUMMARY_KEYS = (
    "SR",
    "GC",
    "PLWSR",
    "PLWGC",
    "episodes",
    "skipped",
    "SR_built",
    "hard_episodes",
    "hard_SR",
    "ablation",
    "split",
)
DOCUMENT_KEYS = ("command", "summary", "skipped", "episodes")


@dataclass
class EpisodeRecord:
    """One scored episode: its row, plus the run (for GIFs and debugging; None when the
    episode could not be built)."""

    row: EpisodeRow
    run: EpisodeRun | None
    trace: Trace | None = None  # kept only while the caller needs it (to write or show it)

    @property
    def id(self) -> str:
        return self.row.key

    @property
    def task_type(self) -> str:
        return self.row.task_type

    @property
    def success(self) -> bool:
        return self.row.success

    @property
    def gc(self) -> float:
        return self.row.gc

    @property
    def path_len(self) -> int:
        return self.row.path_len

    @property
    def expert_len(self) -> int:
        return self.row.expert_len

    @property
    def complete_calls(self) -> int:
        return self.row.complete_calls

    @property
    def localize_calls(self) -> int:
        return self.row.localize_calls

    @property
    def failure(self) -> str | None:
        return self.row.failure

    def as_json(self) -> dict[str, Any]:
        return self.row.as_json()


def _row(
    episode: EvalEpisode, ablation: str, run: EpisodeRun | None, failure: str | None
) -> EpisodeRow:
    satisfied = run.gc_satisfied if run is not None else 0
    total = run.gc_total if run is not None else episode.gc_total
    return EpisodeRow(
        key=episode.key,
        split=episode.split,
        trajectory=episode.trajectory,
        annotation=episode.annotation,
        ablation=ablation,
        task_type=episode.task_type,
        hard=episode.hard,
        built=episode.built,
        skip_reason=episode.skip_reason,
        success=run.success if run is not None else False,
        gc_satisfied=satisfied,
        gc_total=total,
        gc=round(satisfied / total, 6),
        path_len=run.path_len if run is not None else 0,
        expert_len=episode.expert_len,
        complete_calls=run.complete_calls if run is not None else 0,
        localize_calls=run.localize_calls if run is not None else 0,
        failed_actions=run.failed_actions if run is not None else 0,
        failure=failure,
    )


def run_episode(executor: Executor, episode: EvalEpisode) -> EpisodeRecord:
    """Runs one episode (a failure row, without running, when it was not built). The
    record carries the episode's trace, whose failure reason goes into the row."""
    name = executor.ablation.name
    if not episode.built:
        return EpisodeRecord(_row(episode, name, None, f"not built: {episode.skip_reason}"), None)
    recorder = TraceRecorder(
        {
            "id": episode.key,
            "trajectory": episode.trajectory,
            "annotation": episode.annotation,
            "split": episode.split,
            "ablation": name,
            "task_type": episode.task_type,
            "hard": episode.hard,
            "expert_len": episode.expert_len,
            "goal": episode.goal,
        }
    )
    run = run_in_gridhome(
        executor, episode.state, episode.task, episode.goal, list(episode.steps), observer=recorder
    )
    if recorder.trace is None:
        raise RuntimeError(f"episode {episode.key} ended without a trace")
    row = _row(episode, name, run, recorder.trace["end"]["failure"])
    return EpisodeRecord(row, run, recorder.trace)


def evaluate(
    service: PlanningService,
    ablation: Ablation,
    episodes: Iterable[EvalEpisode],
    *,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
    record: bool = False,
) -> list[EpisodeRecord]:
    """Every episode under one ablation row, in order. ``on_episode`` sees each record with
    its trace (to write it); only ``record`` keeps traces and frames past that call."""
    executor = Executor(service, ablation, record=record)
    records: list[EpisodeRecord] = []
    for episode in episodes:
        rec = run_episode(executor, episode)
        if not record and rec.run is not None:
            rec.run.frames.clear()
        records.append(rec)
        if on_episode is not None:
            on_episode(rec)
        if not record:
            rec.trace = None  # hundreds of episodes need not stay in memory
    return records


def _rows(items: Iterable[EpisodeRecord | EpisodeRow]) -> list[EpisodeRow]:
    return [i.row if isinstance(i, EpisodeRecord) else i for i in items]


def _sr(rows: Sequence[EpisodeRow]) -> float | None:
    return round(100.0 * sum(r.success for r in rows) / len(rows), 2) if rows else None


def summary(
    records: Iterable[EpisodeRecord | EpisodeRow], ablation: str, split: str
) -> dict[str, Any]:
    """The ``summary`` object: ALFRED's four metrics in percent plus what was run."""
    rows = _rows(records)
    if not rows:
        raise ValueError("no episodes were run; nothing to summarize")
    from thinkbot.sim.metrics import EpisodeResult, summarize

    metrics = summarize(
        EpisodeResult(r.success, r.gc_satisfied, r.gc_total, r.path_len, r.expert_len) for r in rows
    )
    out: dict[str, Any] = {k: round(float(metrics[k]), 2) for k in ("SR", "GC", "PLWSR", "PLWGC")}
    hard = [r for r in rows if r.hard]
    out.update(
        episodes=len(rows),
        skipped=sum(not r.built for r in rows),
        SR_built=_sr([r for r in rows if r.built]),
        hard_episodes=len(hard),
        hard_SR=_sr(hard),
        ablation=ablation,
        split=split,
    )
    return out


def skipped_list(records: Iterable[EpisodeRecord | EpisodeRow]) -> list[dict[str, Any]]:
    """The trajectories that were not built, with how many episodes each cost and why."""
    out: dict[str, dict[str, Any]] = {}
    for r in _rows(records):
        if not r.built:
            entry = out.setdefault(
                r.trajectory, {"trajectory": r.trajectory, "annotations": 0, "reason": ""}
            )
            entry["annotations"] += 1
            entry["reason"] = entry["reason"] or r.skip_reason
    return list(out.values())


def document(
    records: Iterable[EpisodeRecord | EpisodeRow], ablation: str, split: str, command: str = ""
) -> dict[str, Any]:
    rows = _rows(records)
    return {
        "command": command,
        "summary": summary(rows, ablation, split),
        "skipped": skipped_list(rows),
        "episodes": [r.as_json() for r in rows],
    }


def write_json(path: Path, doc: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")


def validate_document(doc: dict[str, Any]) -> None:
    """Raises ValueError when ``doc`` does not follow the output schema (used by tests and
    by anyone consuming a file written by another version)."""
    if set(doc) != set(DOCUMENT_KEYS):
        raise ValueError(f"top-level keys must be {DOCUMENT_KEYS}, got {sorted(doc)}")
    summ = doc["summary"]
    if set(summ) != set(SUMMARY_KEYS):
        raise ValueError(f"summary keys must be {SUMMARY_KEYS}, got {sorted(summ)}")
    for key in ("SR", "GC", "PLWSR", "PLWGC", "SR_built", "hard_SR"):
        if summ[key] is not None and not 0.0 <= float(summ[key]) <= 100.0:
            raise ValueError(f"summary.{key} = {summ[key]} is not a percentage")
    rows = [EpisodeRow.from_json(row) for row in doc["episodes"]]
    if summ["episodes"] != len(rows):
        raise ValueError("summary.episodes does not match the number of episode rows")
    if summ["skipped"] != sum(not r.built for r in rows):
        raise ValueError("summary.skipped does not match the rows that were not built")
    if len({r.key for r in rows}) != len(rows):
        raise ValueError("two episode rows share a key")
    recomputed = summary(rows, summ["ablation"], summ["split"])
    if recomputed != summ:
        raise ValueError(f"summary does not follow from the rows: {recomputed} != {summ}")


def bar_chart(summaries: list[dict[str, Any]], path: Path, title: str) -> None:
    """A Table-2-style grouped bar chart: one group per metric, one bar per ablation row."""
    import matplotlib

    matplotlib.use("Agg")  # no display on a server
    import matplotlib.pyplot as plt
    import numpy as np

    metrics = ("SR", "GC", "PLWSR", "PLWGC")  # the paper's Table 2 order
    rows = [s["ablation"] for s in summaries]
    x = np.arange(len(metrics))
    width = 0.8 / max(len(rows), 1)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i, s in enumerate(summaries):
        values = [float(s[m]) for m in metrics]
        bars = ax.bar(x + (i - (len(rows) - 1) / 2) * width, values, width, label=s["ablation"])
        ax.bar_label(bars, fmt="%.0f", fontsize=7)
    ax.set_xticks(x, metrics)
    ax.set_ylabel("percent")
    ax.set_ylim(0, 108)
    ax.set_title(title)
    # Below the axes: inside, the legend would cover the tallest bars' labels.
    ax.legend(fontsize=8, ncol=len(rows), loc="upper center", bbox_to_anchor=(0.5, -0.08))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def take(episodes: Iterable[EvalEpisode], n: int) -> Iterator[EvalEpisode]:
    for i, ep in enumerate(episodes):
        if i >= n:
            return
        yield ep
