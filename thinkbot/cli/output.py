"""How the ``thinkbot`` commands print: whole lines when piped, no third-party progress bars.

Set through environment variables before any command runs (thinkbot/cli/app.py), so it holds for
every ``rich`` console the commands create and for transformers, which reads its setting
when it is imported. The width is set only by the real entry point (``main``), not for a
command invoked in process (a test's CliRunner), whose process keeps its own width.
"""

from __future__ import annotations

import os
import sys

# Piped (CI logs, `| tee`, `| less`), rich cannot ask the terminal and falls back to 80
# columns, wrapping the per-episode lines and tables mid-row. Wide enough for the longest.
PIPED_COLUMNS = 200


def widen_when_piped() -> None:
    """Whole lines when stdout is not a terminal (an explicit COLUMNS wins)."""
    if not sys.stdout.isatty():
        os.environ.setdefault("COLUMNS", str(PIPED_COLUMNS))


def quiet_third_party(*, verbose: bool) -> None:
    """Third-party progress bars only with ``verbose``."""
    if verbose:
        return
    # transformers draws a "Loading weights" bar for every model it loads (the text encoder
    # in `serve`, `demo` and `eval`); it takes this switch from huggingface_hub at import.
    os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")
    os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")
    if "transformers" in sys.modules:  # imported already (a test runner, an embedding app)
        from transformers.utils import logging as hf_logging

        hf_logging.disable_progress_bar()
