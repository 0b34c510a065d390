"""`thinkbot bench completer` (see thinkbot/cli/app.py): the instruction completer's benchmark.

On ALFRED's real human instructions with ``--alfred``, else on GridHome's generated ones.
The protocol and the scores live in ``thinkbot.lab.completer_benchmark``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from thinkbot.agent.episodes import INSTRUCTION_MODES, INSTRUCTIONS_HELP

_BACKENDS = ("knowledge", "literal", "template", "openai", "local")


def register(app: typer.Typer) -> None:
    """Adds `completer` to the ``thinkbot bench`` group ``app``."""

    @app.command("completer")
    def bench_completer(
        json_out: Annotated[Path, typer.Option("--json", help="Where to write the results.")],
        alfred: Annotated[
            Path | None,
            typer.Option(help="ALFRED root or alfred_lite.tar.gz; GridHome when omitted."),
        ] = None,
        split: Annotated[
            str | None,
            typer.Option(help="Split (default: valid_seen, the development split)."),
        ] = None,
        backend: Annotated[
            str, typer.Option(help=f"Completer backend: {', '.join(_BACKENDS)}.")
        ] = "knowledge",
        limit: Annotated[
            int | None,
            typer.Option(
                min=1,
                help="ALFRED: N annotations spread over the split; GridHome: N tasks (100).",
            ),
        ] = None,
        no_guard: Annotated[
            bool, typer.Option("--no-guard", help="Serve LLM answers unchecked (ablation).")
        ] = False,
        llm_url: Annotated[
            str | None,
            typer.Option(help="OpenAI-compatible base URL, e.g. http://127.0.0.1:8080/v1."),
        ] = None,
        llm_model: Annotated[str, typer.Option(help="Model name sent to the endpoint.")] = (
            "SmolLM2-135M-Instruct"
        ),
        llm_timeout: Annotated[float, typer.Option(min=0.1, help="LLM timeout, seconds.")] = 120.0,
        max_tokens: Annotated[int, typer.Option(min=16, help="LLM answer budget.")] = 256,
        instructions: Annotated[str, typer.Option(help=INSTRUCTIONS_HELP)] = "full",
    ) -> None:
        """Open recall/precision, step and plan exact match, and latency per request."""
        from rich.console import Console
        from rich.progress import Progress
        from rich.table import Table

        from thinkbot.client.schema import CompleterBackend
        from thinkbot.lab.completer_benchmark import (
            alfred_episodes,
            gridhome_episodes,
            run_sync,
        )
        from thinkbot.models.completer import CompleterConfig, LLMConfig, build_completer

        if instructions not in INSTRUCTION_MODES:
            raise typer.BadParameter(
                f"--instructions must be one of {', '.join(INSTRUCTION_MODES)}"
            )
        if alfred is not None and instructions != "full":
            raise typer.BadParameter("--instructions rewrites GridHome's steps; ALFRED's are human")
        if backend not in _BACKENDS:
            raise typer.BadParameter(f"--backend must be one of {', '.join(_BACKENDS)}")
        if backend == "openai" and not llm_url:
            raise typer.BadParameter("--backend openai needs --llm-url")
        console = Console()
        source = "alfred" if alfred is not None else "gridhome"
        chosen = split or "valid_seen"  # the development split; others are checks
        with console.status(f"reading {source} {chosen}"):
            try:
                if alfred is not None:
                    episodes = list(alfred_episodes(alfred, chosen))
                    if limit is not None and limit < len(episodes):
                        # Spread over the split (it is sorted by task type), not its head.
                        stride = len(episodes) / limit
                        episodes = [episodes[int(i * stride)] for i in range(limit)]
                else:
                    episodes = list(
                        gridhome_episodes(chosen, limit or 100, instructions=instructions)
                    )
            except (FileNotFoundError, ValueError) as exc:
                raise typer.BadParameter(str(exc)) from exc
        if not episodes:
            raise typer.BadParameter(f"no annotations in {source} {chosen}")
        completer = build_completer(
            # The benchmark asks every question once; a cache would only hide the latency.
            CompleterConfig(cache_size=0, deadline_s=llm_timeout),
            LLMConfig(
                base_url=llm_url, model=llm_model, timeout_s=llm_timeout, max_tokens=max_tokens
            ),
        )
        with Progress(console=console, transient=True) as bar:
            task = bar.add_task(f"{backend} on {source} {chosen}", total=len(episodes))
            result = run_sync(
                completer,
                episodes,
                backend=CompleterBackend(backend),
                guard=not no_guard,
                progress=lambda: bar.advance(task),
            )
        usage = completer.usage()
        summary = result["summary"]
        if usage.calls:
            summary["llm_calls"] = usage.calls
            summary["prompt_tokens_per_call"] = round(usage.prompt_tokens / usage.calls, 1)
            summary["completion_tokens_per_call"] = round(usage.completion_tokens / usage.calls, 1)
        result["config"] = {
            "source": source,
            "split": chosen,
            "backend": backend,
            "guard": not no_guard,
            "limit": limit,
            "instructions": instructions if alfred is None else "human",
            "llm_url": llm_url,
            "llm_model": llm_model if backend in ("openai", "local") else None,
        }
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(result, indent=1))
        mode = f" ({instructions} instructions)" if alfred is None else ""
        table = Table(title=f"completer {backend} on {source} {chosen}{mode}")
        table.add_column("metric")
        table.add_column("value", justify="right")
        for key, value in summary.items():
            table.add_row(key, f"{value}")
        console.print(table)
        console.print(f"wrote {json_out}")
