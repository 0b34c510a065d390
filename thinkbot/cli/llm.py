"""`thinkbot llm-server`: llama.cpp's OpenAI-compatible server on the bundled SmolLM2, started
only after the llama.cpp check, so a missing or crashing build is reported with its fix
(see thinkbot/cli/app.py and models/completer/llama_cpp_check.py)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    """Adds ``llm-server`` to ``app``."""

    @app.command("llm-server")
    def llm_server(
        host: Annotated[str, typer.Option(help="Interface to bind.")] = "127.0.0.1",
        port: Annotated[int, typer.Option(min=1, max=65535, help="TCP port.")] = 8080,
        model: Annotated[
            Path | None, typer.Option(help="A GGUF file; the bundled SmolLM2 if omitted.")
        ] = None,
        n_ctx: Annotated[int, typer.Option(min=256, help="Context size in tokens.")] = 2048,
        threads: Annotated[int, typer.Option(min=0, help="CPU threads; 0: llama.cpp's.")] = 0,
    ) -> None:
        """llama.cpp's server for the openai backend (THINKBOT_LLM__BASE_URL=.../v1)."""
        from thinkbot.models.completer.llama_cpp_check import (
            LlamaCppUnavailable,
            check_llama_cpp,
            explain_exit,
        )
        from thinkbot.models.completer.llm import bundled_gguf

        try:
            path = model if model is not None else bundled_gguf()
            if not path.is_file():
                raise FileNotFoundError(f"no GGUF file at {path}")
            check_llama_cpp(model=path)
        except (FileNotFoundError, LlamaCppUnavailable) as exc:
            typer.echo(f"cannot start llama.cpp: {exc}", err=True)
            raise typer.Exit(2) from exc
        # h13b's wrapper of llama_cpp.server: same arguments, grammar consulted lazily
        cmd = [sys.executable, "-m", "thinkbot.models.completer.llama_server", "--model", str(path)]
        cmd += ["--host", host, "--port", str(port), "--n_ctx", str(n_ctx)]
        cmd += ["--n_threads", str(threads)] if threads else []
        typer.echo(f"llama.cpp on {path.name}: THINKBOT_LLM__BASE_URL=http://{host}:{port}/v1")
        server = subprocess.Popen(cmd)
        # A supervisor's SIGTERM stops the server too (Ctrl-C reaches both by itself).
        signal.signal(signal.SIGTERM, lambda *_: server.terminate())
        try:
            code = server.wait()
        except KeyboardInterrupt:
            code = server.wait()
        if code not in (0, -signal.SIGINT, -signal.SIGTERM):
            typer.echo(explain_exit(code, "", sys.executable), err=True)
            raise typer.Exit(1)
