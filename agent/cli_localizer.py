"""`thinkbot` commands for the localizer (see agent/cli.py)."""

from __future__ import annotations

import typer


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Adds `train-localizer` to ``app`` and `localizer` to ``bench``."""
    del app, bench
