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
    max_batch: int = Field(
        default=6,
        ge=1,
        le=256,
        description=(
            "Most maps in one stacked forward. 6: per map as fast as 8 and faster than 16 "
            "(one torch thread, 64x64 maps, ms per map at batch 1/2/4/6/8/16: "
            "7.4/6.7/6.6/6.1/6.2/7.0), and a request that just missed a stack waits for "
            "fewer maps (the c=64 accepted p99 was 297 ms at 16, 241-245 ms at 8)."
        ),
    )
    batch_invariant: bool = Field(
        default=True,
        description=(
            "Every answer the bits it gets alone, whatever else was in flight: maps stack "
            "only in the batch-invariant fused forward (40x40 cells and up); smaller ones run "
            "alone. False stacks every map: not reproducible (a stack of the module forward "
            "changes the last bits of the heatmap, and near-tied cells then swap)."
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
    keep_freed_memory: bool = Field(
        default=True,
        description=(
            "Freed blocks stay in the localizer's process (glibc's mmap threshold fixed, no "
            "heap trimming; models/localizer/malloc.py) instead of going back to the kernel and "
            "faulting in again on the next forward: a stack of six 64x64 maps took 2,952 page "
            "faults and 5.53 ms a map without it, 0 and 4.81 ms with it. Costs the heap's "
            "high-water mark in RSS."
        ),
    )


class Localizer(Protocol):
    """Answers ``LocalizeRequest``s; ``grid`` is the decoded map, float32 (C, H, W) in [0, 1]."""

    def localize(self, request: LocalizeRequest, grid: np.ndarray) -> LocalizeResponse: ...

    def close(self) -> None: ...
