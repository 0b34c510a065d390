"""Episode sources: GridHome's generated splits and ALFRED trajectories in imported scenes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

GRIDHOME_SPLITS = ("train", "valid_seen", "valid_unseen", "test_seen", "test_unseen")


def gridhome_episodes(split: str, n: int, *, hard: bool = False, start: int = 0) -> Iterator[Any]:
    """``n`` deterministic GridHome episodes of ``split`` (its hard subset when ``hard``)."""
    from thinkbot.sim.splits import SPLITS, make_episode

    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; GridHome splits are {', '.join(SPLITS)}")
    if n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    for i in range(start, start + n):
        yield make_episode(split, i, hard=hard)


def default_alfred_path(repo_root: Path) -> Path:
    """Where the project keeps ALFRED data: ``../shared/alfred`` beside the checkout."""
    return repo_root.parent / "shared" / "alfred"


def alfred_episodes(path: Path, split: str, n: int, *, start: int = 0) -> Iterator[Any]:
    """``n`` ALFRED trajectories of ``split`` as GridHome episodes (the importer's scenes,
    the real human instructions); trajectories the importer cannot build are skipped."""
    from thinkbot.sim.alfred import open_alfred
    from thinkbot.sim.alfred_import import import_episode

    if n < 1:
        raise ValueError(f"--episodes must be at least 1, got {n}")
    if not path.exists():
        raise FileNotFoundError(f"no ALFRED data at {path}")
    source = open_alfred(path)
    if split not in source.splits():
        raise ValueError(
            f"ALFRED split {split!r} is not in {path}; it has {', '.join(source.splits())}"
        )
    made = 0
    for traj_id in source.trajectory_ids(split)[start:]:
        if made >= n:
            return
        episode = import_episode(source, split, traj_id)
        if episode is None:
            continue
        made += 1
        yield episode
