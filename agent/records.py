"""The per-episode row of an evaluation: one small typed record, written as JSON Lines.

Every evaluated episode, run or not, becomes one ``EpisodeRow``. Its ``key`` names the episode
stably across runs, machines and ablation rows: ``<split>/<trajectory>/<annotation>``, where
``split`` is the episode source (``alfred:valid_seen``, ``valid_unseen``, ``valid_unseen:hard``),
``trajectory`` ALFRED's ``<task folder>/<trial>`` or GridHome's episode id (which encodes the
seed: split, index, hard) and ``annotation`` ALFRED's repeat index (0 for GridHome, whose
episodes are run with their first annotation). Two runs of the same command give
byte-identical lines: the rows hold no timings, and the fields are written in a fixed order.

A trajectory the importer could not build is a row too (``built`` false, ``skip_reason``
says why): ALFRED's leaderboard counts it as a failure, so do the summaries.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any


def episode_key(split: str, trajectory: str, annotation: int) -> str:
    """The stable name of one episode (the same in every ablation row)."""
    return f"{split}/{trajectory}/{annotation}"


@dataclass(frozen=True)
class EpisodeRow:
    """One scored episode; ``gc`` is ``gc_satisfied / gc_total`` (ALFRED's per-episode GC)."""

    key: str
    split: str
    trajectory: str
    annotation: int
    ablation: str
    task_type: str
    hard: bool  # the expert opens a container before its first pickup
    built: bool  # False: the importer could not build or replay it (a failure)
    skip_reason: str  # why it was not built; "" when built
    success: bool
    gc_satisfied: int
    gc_total: int
    gc: float
    path_len: int  # low-level actions the agent took
    expert_len: int  # the expert's length in the same actions (see ``thinkbot.agent.episodes``)
    complete_calls: int
    localize_calls: int
    failed_actions: int
    # One line on why it failed, from its trace (``thinkbot.agent.trace``); None on success.
    failure: str | None = None

    def __post_init__(self) -> None:
        if self.key != episode_key(self.split, self.trajectory, self.annotation):
            raise ValueError(f"row key {self.key!r} does not match its split/trajectory/annotation")
        if self.gc_total < 1 or not 0 <= self.gc_satisfied <= self.gc_total:
            raise ValueError(f"{self.key}: goal conditions {self.gc_satisfied}/{self.gc_total}")
        if self.success and self.gc_satisfied != self.gc_total:
            raise ValueError(f"{self.key}: a success meets every goal condition")
        if self.built == bool(self.skip_reason):
            raise ValueError(f"{self.key}: a row has a skip reason exactly when it was not built")
        if self.success and self.failure is not None:
            raise ValueError(f"{self.key}: a success has no failure reason")
        if self.expert_len < 1 or self.path_len < 0:
            raise ValueError(f"{self.key}: path lengths {self.path_len} / {self.expert_len}")

    def as_json(self) -> dict[str, Any]:
        return asdict(self)

    def line(self) -> str:
        """The row as one JSON line (field order fixed by the dataclass)."""
        return json.dumps(self.as_json(), separators=(",", ":"))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeRow:
        names = [f.name for f in fields(cls)]
        if set(data) != set(names):
            raise ValueError(f"an episode row has the keys {names}, got {sorted(data)}")
        row = cls(**data)
        kinds: dict[str, type | tuple[type, ...]] = {
            "int": int,
            "bool": bool,
            "float": (int, float),
            "str": str,
            "str | None": (str, type(None)),
        }
        for f in fields(cls):
            want = kinds[str(f.type)]
            value = getattr(row, f.name)
            if not isinstance(value, want) or (f.type == "int" and isinstance(value, bool)):
                raise ValueError(f"{row.key}: {f.name} must be {f.type}, got {value!r}")
        return row


def write_jsonl(path: Path, rows: Iterable[EpisodeRow]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(r.line() + "\n" for r in rows))


def read_jsonl(path: Path) -> list[EpisodeRow]:
    """Rows written by ``write_jsonl``; a malformed line raises ValueError naming it."""
    rows = []
    for n, text in enumerate(path.read_text().splitlines(), start=1):
        if not text.strip():
            continue
        try:
            rows.append(EpisodeRow.from_json(json.loads(text)))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{path}:{n}: {exc}") from exc
    return rows
