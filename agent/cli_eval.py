"""`thinkbot eval` and `thinkbot demo`: episodes through the service, scored as ALFRED does.

Heavy imports (the simulator, the service, matplotlib) happen inside the commands so
`thinkbot --help` stays fast on a client-only install.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from pathlib import Path
from typing import Annotated, Any

import typer

from thinkbot.agent.episodes import INSTRUCTION_MODES, INSTRUCTIONS_HELP

REPO_ROOT = Path(__file__).resolve().parent.parent


def _service(url: str | None) -> AbstractContextManager[Any]:
    from thinkbot.agent import service_runner

    if url:
        return service_runner.remote(url)
    return service_runner.in_process()


def _table(summaries: list[dict[str, Any]], title: str) -> Any:
    from rich.table import Table

    table = Table(title=title)
    table.add_column("ablation")
    for key in ("SR", "GC", "PLWSR", "PLWGC"):
        table.add_column(key, justify="right")
    table.add_column("episodes", justify="right")
    for s in summaries:
        table.add_row(
            s["ablation"],
            *(f"{s[k]:.2f}" for k in ("SR", "GC", "PLWSR", "PLWGC")),
            str(s["episodes"]),
        )
    return table


def _episode_source(
    split: str,
    n: int,
    hard: bool,
    alfred: Path | None,
    start: int,
    console: Any,
    instructions: str = "full",
) -> tuple[list[Any], str]:
    from thinkbot.agent.episodes import AlfredSkips, alfred_episodes, gridhome_episodes

    if alfred is not None:
        if hard:
            raise typer.BadParameter("--hard selects a GridHome subset; it has no ALFRED meaning")
        if instructions != "full":
            raise typer.BadParameter("--instructions rewrites GridHome's steps; ALFRED's are human")
        skips = AlfredSkips({})
        eps = list(alfred_episodes(alfred, split, n, start=start, skips=skips))
        if skips.reasons:
            console.print(
                f"{len(skips.reasons)} ALFRED trajectories skipped (the importer could not "
                "build or replay them)"
            )
        return eps, f"alfred:{split}"
    if instructions not in INSTRUCTION_MODES:
        raise typer.BadParameter(f"--instructions must be one of {', '.join(INSTRUCTION_MODES)}")
    name = f"{split}{':hard' if hard else ''}{':goal-only' if instructions != 'full' else ''}"
    grid = gridhome_episodes(split, n, hard=hard, start=start, instructions=instructions)
    return list(grid), name


def run_rows(
    client: Any, names: list[str], episodes: list[Any], split_name: str, console: Any
) -> list[tuple[dict[str, Any], list[Any]]]:
    """Every ablation row over the same episodes, with one progress bar per row."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from thinkbot.agent.ablations import get_ablation
    from thinkbot.agent.evaluation import evaluate, summary

    out: list[tuple[dict[str, Any], list[Any]]] = []
    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        "SR {task.fields[sr]:.1f}",
        TimeElapsedColumn(),
        console=console,
        transient=False,
    ) as progress:
        for name in names:
            ablation = get_ablation(name)
            task = progress.add_task(f"{name:<16}", total=len(episodes), sr=0.0)
            wins = [0, 0]

            def tick(rec: Any, task: Any = task, wins: list[int] = wins) -> None:
                wins[0] += int(rec.success)
                wins[1] += 1
                progress.update(task, advance=1, sr=100.0 * wins[0] / wins[1])

            records = evaluate(client, ablation, episodes, on_episode=tick)
            out.append((summary(records, name, split_name), records))
    return out


def register(app: typer.Typer) -> None:
    """Adds ``eval`` and ``demo`` to ``app``."""

    @app.command("eval")
    def eval_cmd(
        split: Annotated[str, typer.Option(help="GridHome or ALFRED split.")] = "valid_unseen",
        hard: Annotated[
            bool, typer.Option(help="GridHome's hard subset (hidden objects).")
        ] = False,
        episodes: Annotated[int, typer.Option(min=1, help="Episodes per ablation row.")] = 200,
        ablation: Annotated[
            str,
            typer.Option(
                help="full, no-completer, no-localizer, no-graph, "
                "random-location, gt-location, or all."
            ),
        ] = "full",
        service: Annotated[
            str | None, typer.Option(help="Service URL; without it the app runs in process.")
        ] = None,
        alfred: Annotated[
            Path | None, typer.Option(help="ALFRED data (folder or alfred_lite.tar.gz).")
        ] = None,
        start: Annotated[int, typer.Option(min=0, help="Index of the first episode.")] = 0,
        json_out: Annotated[
            Path, typer.Option("--json", help="Where to write the results.")
        ] = Path("eval.json"),
        instructions: Annotated[str, typer.Option(help=INSTRUCTIONS_HELP)] = "full",
    ) -> None:
        """Runs episodes through the service and prints SR, GC, PLWSR, PLWGC (ALFRED's)."""
        from rich.console import Console

        from thinkbot.agent.ablations import ABLATIONS, get_ablation
        from thinkbot.agent.evaluation import bar_chart, document, write_json

        console = Console()
        names = list(ABLATIONS) if ablation == "all" else [ablation]
        for name in names:
            try:
                get_ablation(name)
            except ValueError as exc:
                raise typer.BadParameter(str(exc), param_hint="--ablation") from None
        eps, split_name = _episode_source(
            split, episodes, hard, alfred, start, console, instructions
        )
        if not eps:
            raise typer.BadParameter(f"no episodes could be built for {split_name}")
        from thinkbot.client import ThinkBotError

        try:
            with _service(service) as client:
                rows = run_rows(client, names, eps, split_name, console)
        except ThinkBotError as exc:
            # e.g. a row whose localizer has no trained weights on this service
            console.print(f"[red]the service refused a request: {exc}[/]")
            raise typer.Exit(2) from exc
        console.print(_table([s for s, _ in rows], f"ThinkBot on {split_name}"))
        if len(rows) == 1:
            summ, records = rows[0]
            write_json(json_out, document(records, summ["ablation"], split_name))
        else:
            doc = {"rows": [document(records, s["ablation"], split_name) for s, records in rows]}
            # Each row also gets its own schema-exact file beside OUT.
            for s, records in rows:
                row_path = json_out.with_name(f"{json_out.stem}.{s['ablation']}{json_out.suffix}")
                write_json(row_path, document(records, s["ablation"], split_name))
            write_json(json_out, doc)
            png = json_out.with_suffix(".png")
            bar_chart([s for s, _ in rows], png, f"ThinkBot ablations, {split_name}")
            console.print(f"chart: {png}")
        console.print(f"results: {json_out}")

    @app.command("demo")
    def demo_cmd(
        episodes: Annotated[int, typer.Option(min=1, help="Episodes to run.")] = 5,
        split: Annotated[str, typer.Option(help="GridHome split.")] = "valid_seen",
        out: Annotated[Path, typer.Option(help="Folder for the GIF and results.")] = Path(
            "thinkbot-demo"
        ),
    ) -> None:
        """Starts the service on 127.0.0.1, runs a few episodes over HTTP, writes a GIF."""
        from rich.console import Console

        from thinkbot.agent.demo import run_demo

        console = Console()
        result = run_demo(episodes=episodes, split=split, out=out, console=console)
        console.print(_table([result.summary], f"ThinkBot demo ({split}, over HTTP)"))
        console.print(f"service: {result.url} (stopped)")
        console.print(f"episode GIF with heatmaps: {result.gif}")
        console.print(f"results: {result.json}")
