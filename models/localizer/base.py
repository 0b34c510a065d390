"""The localizer interface and its configuration (no FastAPI here: the service nests these)."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from pydantic import BaseModel, Field

from thinkbot.client.schema import LocalizeRequest, LocalizeResponse, LocalizerModel


class LocalizerConfig(BaseModel):
    default_model: LocalizerModel = LocalizerModel.FULL
    weights_dir: str | None = Field(
        default=None,
        description=(
            "Folder holding one sub-folder per trained model (full/, no-graph/), each with "
            "config.json + model.safetensors; the shipped weights if unset."
        ),
    )
    priors_path: str | None = Field(
        default=None,
        description=(
            "Prompter's prompter_mlmscore_gpt.csv for the colocation baseline; "
            "../shared/alfred/priors/ beside the repository if unset."
        ),
    )
    max_batch: int = Field(default=16, ge=1, le=256)
    batch_invariant: bool = Field(
        default=True,
        description=(
            "Run each request's forward pass on its own, so an answer never depends on what "
            "else was in flight (a batched pass changes the last bits of the heatmap, and "
            "near-tied cells then swap). False stacks concurrent maps: faster, not reproducible."
        ),
    )
    batch_wait_ms: float = Field(
        default=0.0,
        ge=0,
        le=1000,
        description="Extra wait for more jobs once a batch has started; 0 batches what "
        "queued while the previous forward ran, so a lone request never waits.",
    )
    threads: int = Field(default=0, ge=0, description="torch threads; 0 leaves torch's default.")


class Localizer(Protocol):
    """Answers ``LocalizeRequest``s; ``grid`` is the decoded map, float32 (C, H, W) in [0, 1]."""

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse: ...

    def close(self) -> None: ...
