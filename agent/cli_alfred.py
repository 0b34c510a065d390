"""`thinkbot` commands for this area (see agent/cli.py)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Adds this area's commands to ``app``."""
    del app
