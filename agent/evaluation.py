"""Runs episodes through the executor and scores them as ALFRED does.

The output document (``--json``) is::

    {"summary": {"SR", "GC", "PLWSR", "PLWGC", "episodes", "ablation", "split"},
     "episodes": [{"id", "task_type", "success", "gc", "path_len", "expert_len",
                   "complete_calls", "localize_calls", "failed_actions"}]}

SR, GC, PLWSR and PLWGC are percentages from ``thinkbot.sim.metrics.summarize``;
``gc`` per episode is the fraction of goal conditions met, in [0, 1].
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import Ablation
from thinkbot.agent.episodes import EvalEpisode
from thinkbot.agent.executor import EpisodeRun, Executor, PlanningService

SUMMARY_KEYS = ("SR", "GC", "PLWSR", "PLWGC", "episodes", "ablation", "split")
EPISODE_KEYS = (
    "id",
    "task_type",
    "success",
    "gc",
    "path_len",
    "expert_len",
    "complete_calls",
    "localize_calls",
    "failed_actions",
)


@dataclass
class EpisodeRecord:
    """One scored episode: the JSON row plus the run (for GIFs and debugging)."""

    id: str
    task_type: str
    success: bool
    gc: float
    path_len: int
    expert_len: int
    complete_calls: int
    localize_calls: int
    failed_actions: int
    run: EpisodeRun

    def as_json(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in EPISODE_KEYS}

    def as_result(self) -> Any:
        """The row as ``thinkbot.sim.metrics.EpisodeResult``."""
        from thinkbot.sim.metrics import EpisodeResult

        return EpisodeResult(
            success=self.success,
            gc_satisfied=self.run.gc_satisfied,
            gc_total=self.run.gc_total,
            path_len=self.path_len,
            expert_len=self.expert_len,
        )


def run_episode(executor: Executor, episode: EvalEpisode, *, annotation: int = 0) -> EpisodeRecord:
    """Runs one episode with its ``annotation``-th human instructions and scores it."""
    if not episode.instructions:
        raise ValueError(f"episode {episode.id} has no instructions")
    goal, steps = episode.instructions[annotation % len(episode.instructions)]
    run = executor.run(episode.state, episode.task, goal, list(steps))
    gc = run.gc_satisfied / run.gc_total if run.gc_total else 0.0
    return EpisodeRecord(
        id=episode.id,
        task_type=episode.task_type,
        success=run.success,
        gc=round(gc, 6),
        path_len=run.path_len,
        expert_len=episode.expert_len,
        complete_calls=run.complete_calls,
        localize_calls=run.localize_calls,
        failed_actions=run.failed_actions,
        run=run,
    )


def evaluate(
    service: PlanningService,
    ablation: Ablation,
    episodes: Iterable[EvalEpisode],
    *,
    on_episode: Callable[[EpisodeRecord], None] | None = None,
    record: bool = False,
) -> list[EpisodeRecord]:
    """Every episode under one ablation row, in order."""
    executor = Executor(service, ablation, record=record)
    records: list[EpisodeRecord] = []
    for episode in episodes:
        rec = run_episode(executor, episode)
        if not record:
            rec.run.frames.clear()
        records.append(rec)
        if on_episode is not None:
            on_episode(rec)
    return records


def summary(records: list[EpisodeRecord], ablation: str, split: str) -> dict[str, Any]:
    """The ``summary`` object: ALFRED's four metrics in percent plus what was run."""
    if not records:
        raise ValueError("no episodes were run; nothing to summarize")
    from thinkbot.sim.metrics import summarize

    metrics = summarize([r.as_result() for r in records])
    out: dict[str, Any] = {k: round(float(metrics[k]), 2) for k in ("SR", "GC", "PLWSR", "PLWGC")}
    out.update(episodes=len(records), ablation=ablation, split=split)
    return out


def document(records: list[EpisodeRecord], ablation: str, split: str) -> dict[str, Any]:
    return {
        "summary": summary(records, ablation, split),
        "episodes": [r.as_json() for r in records],
    }


def write_json(path: Path, doc: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")


def validate_document(doc: dict[str, Any]) -> None:
    """Raises ValueError when ``doc`` does not follow the output schema (used by tests and
    by anyone consuming a file written by another version)."""
    if set(doc) != {"summary", "episodes"}:
        raise ValueError(f"top-level keys must be summary and episodes, got {sorted(doc)}")
    summ = doc["summary"]
    if set(summ) != set(SUMMARY_KEYS):
        raise ValueError(f"summary keys must be {SUMMARY_KEYS}, got {sorted(summ)}")
    for key in ("SR", "GC", "PLWSR", "PLWGC"):
        if not 0.0 <= float(summ[key]) <= 100.0:
            raise ValueError(f"summary.{key} = {summ[key]} is not a percentage")
    if summ["episodes"] != len(doc["episodes"]):
        raise ValueError("summary.episodes does not match the number of episode rows")
    for i, row in enumerate(doc["episodes"]):
        if set(row) != set(EPISODE_KEYS):
            raise ValueError(f"episodes[{i}] keys must be {EPISODE_KEYS}, got {sorted(row)}")
        if not isinstance(row["success"], bool):
            raise ValueError(f"episodes[{i}].success must be a bool")
        if not 0.0 <= float(row["gc"]) <= 1.0:
            raise ValueError(f"episodes[{i}].gc = {row['gc']} is outside [0, 1]")
        for key in ("path_len", "expert_len", "complete_calls", "localize_calls", "failed_actions"):
            if not isinstance(row[key], int) or row[key] < 0:
                raise ValueError(f"episodes[{i}].{key} must be a non-negative int")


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
