"""Runs the thinkbot CLI in this process with the agent's ``Episode.localize`` observed.

Shared by ``scripts/fit_calibration.py`` and ``scripts/agent_localize_data.py``: each gives
what to keep from a call (``observe``, run after the agent has its answer, so the episode's
heatmap is that answer and its map and pose are what it sent) and the collection it keeps
it in, which is pickled to ``out`` when the process exits (the CLI may end it with
SystemExit). Lives in ``scripts/`` because it drives the agent and the CLI.
"""

from __future__ import annotations

import atexit
import pickle
import sys
from collections.abc import Callable, Sized
from pathlib import Path
from typing import Any


def run_capturing(
    out: Path, cli_args: list[str], observe: Callable[[Any, str, str], None], collected: Sized
) -> None:
    """``thinkbot *cli_args`` with ``observe(episode, text, cls)`` after every localize call;
    ``collected`` pickled to ``out`` at exit."""
    import thinkbot.agent.executor as ex

    inner = ex.Episode.localize

    def localize(self: ex.Episode, text: str, cls: str, instruction: str) -> list[ex.Cell]:
        cells = inner(self, text, cls, instruction)
        observe(self, text, cls)
        return cells

    # One process's wrapper around the agent's method (a one-off tool, not the agent's code
    # path), hence the method assignment mypy otherwise refuses.
    ex.Episode.localize = localize  # type: ignore[method-assign]

    def dump() -> None:
        out.write_bytes(pickle.dumps(collected))
        print(f"captured {len(collected)} localize calls -> {out}", file=sys.stderr)

    atexit.register(dump)
    from thinkbot.cli.app import main

    sys.argv = ["thinkbot", *cli_args]
    main()
