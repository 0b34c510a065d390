"""In-context examples for the LLM backends, retrieved per request by text similarity.

LLM-Planner's dynamic example retrieval, per step: the current step's text is embedded
with the shipped MiniLM encoder (mean of its token features, unit length) and the ``k``
most similar ALFRED train steps are shown to the LLM with their gold sub-goals. The index
(``data/alfred_examples.npz``) holds the example texts and int8 embeddings; it is built
from ALFRED train only by ``bench/build_llm_examples.py``.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_INDEX = Path(__file__).with_name("data") / "alfred_examples.npz"
_SCALE = 127.0  # int8 quantization of unit vectors: cosine error well under 0.01
_BATCH = 128

Gold = tuple[str, str, str | None]


@dataclass(frozen=True, slots=True)
class Example:
    """One human step, what the robot held before it, and its gold sub-goals."""

    step: str
    holding: str | None
    subgoals: list[Gold]

    def as_json(self) -> dict[str, Any]:
        return {"step": self.step, "holding": self.holding, "subgoals": self.subgoals}


def holding_after(held: str | None, subgoals: list[Gold]) -> str | None:
    """What is in hand after ``subgoals`` starting with ``held`` (pickups and puts)."""
    for action, obj, _ in subgoals:
        if action == "PickupObject":
            held = obj
        elif action == "PutObject":
            held = None
    return held


class _Embedder:
    """Sentence vectors from the localizer's frozen MiniLM (one model in the process)."""

    def __init__(self) -> None:
        from thinkbot.models.localizer.text import TextEncoder

        self._encoder = TextEncoder(cache_size=_BATCH)

    def __call__(self, texts: list[str]) -> np.ndarray:
        out = []
        for i in range(0, len(texts), _BATCH):
            for feats in self._encoder.encode(texts[i : i + _BATCH]):
                v = feats.mean(dim=0).numpy()
                out.append(v / max(float(np.linalg.norm(v)), 1e-9))
        return np.stack(out).astype(np.float32)  # (N, 384)


def save_index(examples: list[Example], path: Path) -> None:
    """Embeds ``examples`` and writes the index (int8 vectors + the examples as JSON)."""
    vectors = _Embedder()([e.step for e in examples])
    quant = np.clip(np.round(vectors * _SCALE), -127, 127).astype(np.int8)
    blob = json.dumps([e.as_json() for e in examples], separators=(",", ":")).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, vectors=quant, examples=np.frombuffer(blob, dtype=np.uint8))


class ExampleIndex:
    """The ``k`` examples most similar to a step; loads the encoder lazily, thread-safe."""

    def __init__(self, path: Path = DEFAULT_INDEX) -> None:
        if not path.exists():
            raise FileNotFoundError(
                f"example index not found: {path} (bench/build_llm_examples.py rebuilds it)"
            )
        with np.load(path) as data:
            self._vectors = data["vectors"].astype(np.float32) / _SCALE  # (N, 384)
            raw = json.loads(data["examples"].tobytes().decode())
        self.examples = [
            Example(e["step"], e["holding"], [tuple(g) for g in e["subgoals"]]) for e in raw
        ]
        self._embed: _Embedder | None = None
        self._lock = threading.Lock()
        self._loader: threading.Thread | None = None
        self._doing: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.examples)

    def warm(self) -> None:
        """Loads the encoder now (the service does it while loading, not on a request)."""
        self.embed("warm up")

    @property
    def loaded(self) -> bool:
        return self._embed is not None

    def load_in_background(self) -> None:
        """Starts loading the encoder once, on a daemon thread; returns at once."""
        with self._lock:
            if self._loader is None and self._embed is None:
                self._loader = threading.Thread(target=self.warm, daemon=True)
                self._loader.start()

    def embed(self, text: str) -> np.ndarray:
        with self._lock:
            if self._embed is None:
                self._embed = _Embedder()
            return self._embed([text])[0]

    def doing(self, action: str) -> np.ndarray:
        """Which examples' gold does ``action`` (a bool mask, computed once per action)."""
        mask = self._doing.get(action)
        if mask is None:  # two threads may both compute it: same value, no lock needed
            mask = np.fromiter(
                (any(a == action for a, _, _ in e.subgoals) for e in self.examples),
                bool,
                len(self.examples),
            )
            self._doing[action] = mask
        return mask

    def nearest(self, step: str, k: int, action: str | None = None) -> list[tuple[float, Example]]:
        """(cosine, example) for the ``k`` nearest (of those whose gold does ``action``,
        when given), most similar first."""
        scores = self._vectors @ self.embed(step)  # (N,)
        if action is not None:
            mask = self.doing(action)
            if mask.any():  # nothing of the kind: the nearest of all rather than none
                scores = np.where(mask, scores, -np.inf)
                k = min(k, int(mask.sum()))
        k = min(k, len(scores))
        top = np.argpartition(-scores, k - 1)[:k]
        top = top[np.argsort(-scores[top], kind="stable")]
        return [(float(scores[i]), self.examples[i]) for i in top]


@cache
def shared_index() -> ExampleIndex | None:
    """The committed index, loaded once per process; None when the file is not there."""
    return ExampleIndex(DEFAULT_INDEX) if DEFAULT_INDEX.exists() else None
