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

GRIDHOME_EPISODES = 200  # GridHome episodes per row when --episodes is not given


def _service(url: str | None) -> AbstractContextManager[Any]:
    from thinkbot.cli import service_runner

    if url:
        return service_runner.remote(url)
    return service_runner.in_process()


def _table(summaries: list[dict[str, Any]], title: str) -> Any:
    from rich.table import Table

    # The JSON's per-episode gc is each episode's fraction; the table's GC pools conditions.
    table = Table(title=title, caption="GC: goal conditions met over all episodes' conditions")
    table.add_column("ablation")
    for key in ("SR", "GC", "PLWSR", "PLWGC", "SR_built", "hard_SR"):
        table.add_column(key, justify="right")
    table.add_column("episodes", justify="right")
    table.add_column("skipped", justify="right")
    for s in summaries:
        table.add_row(
            s["ablation"],
            *(
                f"{s[k]:.2f}" if s.get(k) is not None else "-"
                for k in ("SR", "GC", "PLWSR", "PLWGC", "SR_built", "hard_SR")
            ),
            str(s["episodes"]),
            str(s.get("skipped", 0)),
        )
    return table


def _episode_source(
    split: str,
    n: int | None,
    hard: bool,
    alfred: Path | None,
    start: int,
    console: Any,
    instructions: str = "full",
) -> tuple[list[Any], str]:
    from thinkbot.agent.episodes import gridhome_episodes
    from thinkbot.cli.alfred_episodes import alfred_episodes

    if alfred is not None:
        if hard:
            raise typer.BadParameter(
                "--hard selects a GridHome subset; on ALFRED every row says `hard`"
            )
        if instructions != "full":
            raise typer.BadParameter("--instructions rewrites GridHome's steps; ALFRED's are human")
        eps = list(alfred_episodes(alfred, split, n, start=start))
        skipped = sorted({e.trajectory for e in eps if not e.built})
        if skipped:
            console.print(
                f"{len(skipped)} ALFRED trajectories ({sum(not e.built for e in eps)} episodes) "
                "could not be built or replayed: they count as failures"
            )
        return eps, f"alfred:{split}"
    if instructions not in INSTRUCTION_MODES:
        raise typer.BadParameter(f"--instructions must be one of {', '.join(INSTRUCTION_MODES)}")
    name = f"{split}{':hard' if hard else ''}{':goal-only' if instructions != 'full' else ''}"
    count = n or GRIDHOME_EPISODES
    grid = gridhome_episodes(split, count, hard=hard, start=start, instructions=instructions)
    return list(grid), name


def rows_path(json_out: Path, ablation: str) -> Path:
    """Where an ablation row's per-episode JSON Lines go: beside ``--json``, named for the
    row (``out.json`` -> ``out.full.jsonl``; ``out.full.json`` -> ``out.full.jsonl``)."""
    stem = json_out.stem.removesuffix(f".{ablation}")
    return json_out.with_name(f"{stem}.{ablation}.jsonl")


def _failures(rows: list[tuple[dict[str, Any], list[Any]]], limit: int = 20) -> list[str]:
    """One line per failed episode, per row, with its reason (the first ``limit`` of each)."""
    lines: list[str] = []
    for summ, records in rows:
        failed = [r for r in records if not r.success]
        if not failed:
            continue
        lines.append(f"{summ['ablation']}: {len(failed)} of {len(records)} episodes failed")
        lines += [f"  {r.id} ({r.task_type}): {r.failure}" for r in failed[:limit]]
        if len(failed) > limit:
            lines.append(f"  ... and {len(failed) - limit} more (all in the per-episode rows)")
    return lines


def run_rows(
    client: Any,
    names: list[str],
    episodes: list[Any],
    split_name: str,
    console: Any,
    json_out: Path | None = None,
    record: Path | None = None,
    runner: Any = None,
) -> list[tuple[dict[str, Any], list[Any]]]:
    """Every ablation row over the same episodes, with one progress bar per row. With
    ``json_out``, each episode's row is appended to its JSON Lines file as it finishes, so
    a run stopped early keeps the episodes it did; with ``record``, each episode's trace
    goes to ``record/<ablation>/``. A ``runner`` (``distributed_eval.RowRunner``: Ray,
    ``--resume``) runs and streams the episodes instead."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from thinkbot.agent.ablations import get_ablation
    from thinkbot.agent.evaluation import evaluate, summary
    from thinkbot.agent.trace import write_trace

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

            stream = None
            if json_out is not None and runner is None:
                path = rows_path(json_out, name)
                path.parent.mkdir(parents=True, exist_ok=True)
                stream = path.open("w")

            def tick(
                rec: Any,
                task: Any = task,
                wins: list[int] = wins,
                stream: Any = stream,
                name: str = name,
            ) -> None:
                if record is not None and rec.trace is not None:
                    write_trace(rec.trace, record / name)
                wins[0] += int(rec.success)
                wins[1] += 1
                progress.update(task, advance=1, sr=100.0 * wins[0] / wins[1])
                if stream is not None:
                    stream.write(rec.row.line() + "\n")
                    stream.flush()

            try:
                if runner is None:
                    records = evaluate(client, ablation, episodes, on_episode=tick)
                else:
                    records = runner.run(client, ablation, episodes, tick)
            finally:
                if stream is not None:
                    stream.close()
            out.append((summary(records, name, split_name), records))
    return out


def _command_line(options: dict[str, Any]) -> str:
    """The command that reproduces this run, written from its parsed options (not argv,
    which a wrapper or a test runner may have rewritten)."""
    import shlex

    words = ["thinkbot", "eval"]
    for name, value in options.items():
        flag = "--json" if name == "json_out" else f"--{name.replace('_', '-')}"
        if value is None or value is False:
            continue
        words += [flag] if value is True else [flag, str(value)]
    return shlex.join(words)


def register(app: typer.Typer) -> None:
    """Adds ``eval`` and ``demo`` to ``app``."""

    @app.command("eval")
    def eval_cmd(
        split: Annotated[
            str, typer.Option(help="GridHome or ALFRED split (valid_seen: the development split).")
        ] = "valid_seen",
        hard: Annotated[
            bool, typer.Option(help="GridHome's hard subset (hidden objects).")
        ] = False,
        episodes: Annotated[
            int | None,
            typer.Option(
                min=1,
                help=f"Episodes per ablation row (default: all of ALFRED's annotations, "
                f"{GRIDHOME_EPISODES} on GridHome).",
            ),
        ] = None,
        ablation: Annotated[
            str,
            typer.Option(
                help="full, no-completer, no-completer-literal, no-localizer, no-graph, "
                "random-location, gt-location, or all (the paper's six Table 2 rows)."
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
            Path,
            typer.Option(
                "--json",
                help="Where to write the results; per-episode rows go beside it as "
                "OUT.<ablation>.jsonl.",
            ),
        ] = Path("eval.json"),
        instructions: Annotated[str, typer.Option(help=INSTRUCTIONS_HELP)] = "full",
        ray: Annotated[
            str | None,
            typer.Option(
                help="Spread episodes over Ray: 'local' (a Ray of this machine), 'auto' or "
                "HOST:PORT (a running cluster). Needs the ray extra.",
            ),
        ] = None,
        ray_workers: Annotated[
            int, typer.Option(min=1, help="Ray actors, each with its own service.")
        ] = 2,
        resume: Annotated[
            bool,
            typer.Option(help="Keep the episodes already in the .jsonl files; run the rest."),
        ] = False,
        record: Annotated[
            Path | None,
            typer.Option(help="Write one trace per episode here, for `thinkbot view`."),
        ] = None,
    ) -> None:
        """Runs episodes through the service and prints SR, GC, PLWSR, PLWGC (ALFRED's)."""
        from rich.console import Console

        from thinkbot.agent.ablations import get_ablation, table_rows
        from thinkbot.agent.evaluation import bar_chart, document, write_json

        console = Console()
        names = table_rows() if ablation == "all" else [ablation]
        for name in names:
            try:
                get_ablation(name)
            except ValueError as exc:
                raise typer.BadParameter(str(exc), param_hint="--ablation") from None
        try:
            eps, split_name = _episode_source(
                split, episodes, hard, alfred, start, console, instructions
            )
        except (FileNotFoundError, ValueError) as exc:
            raise typer.BadParameter(str(exc)) from None
        if not eps:
            raise typer.BadParameter(f"no episodes could be built for {split_name}")
        from contextlib import nullcontext

        from thinkbot.cli.distributed_eval import RayPool, RowRunner
        from thinkbot.client import ThinkBotError

        pool = None
        if ray is not None:
            import importlib.util

            if importlib.util.find_spec("ray") is None:
                raise typer.BadParameter(
                    "--ray needs the ray extra: pip install 'thinkbot[ray]'", param_hint="--ray"
                )
            if record is not None:
                raise typer.BadParameter("--record runs in this process; drop --ray for it")
            pool = RayPool(ray, ray_workers, service)
        runner = None
        if pool is not None or resume:
            runner = RowRunner(lambda name: rows_path(json_out, name), resume=resume, pool=pool)
        try:
            # Under Ray every actor makes its own service; the driver needs none.
            with _service(service) if pool is None else nullcontext() as client:
                rows = run_rows(client, names, eps, split_name, console, json_out, record, runner)
        except ThinkBotError as exc:
            # e.g. a row whose localizer has no trained weights on this service
            console.print(f"[red]the service refused a request: {exc}[/]")
            raise typer.Exit(2) from exc
        finally:
            if pool is not None:
                pool.close()
        for note in runner.notes if runner is not None else []:
            console.print(note)
        console.print(_table([s for s, _ in rows], f"ThinkBot on {split_name}"))
        for line in _failures(rows):
            console.print(line, soft_wrap=True, highlight=False, markup=False)
        command = _command_line(
            {
                "alfred": alfred,
                "split": split,
                "hard": hard,
                "episodes": episodes,
                "start": start,
                "ablation": ablation,
                "instructions": None if instructions == "full" else instructions,
                "service": service,
                "json_out": json_out,
            }
        )
        docs = [document(records, s["ablation"], split_name, command) for s, records in rows]
        for s, _ in rows:
            console.print(f"per-episode rows: {rows_path(json_out, s['ablation'])}")
        if len(rows) == 1:
            write_json(json_out, docs[0])
        else:
            write_json(json_out, {"command": command, "rows": docs})
            png = json_out.with_suffix(".png")
            bar_chart([s for s, _ in rows], png, f"ThinkBot ablations, {split_name}")
            console.print(f"chart: {png}")
        console.print(f"results: {json_out}")
        if record is not None:
            console.print(f"traces: {record}; to see them:")
            view = f"  thinkbot view {record}"
            console.print(view, soft_wrap=True, highlight=False, markup=False)

    @app.command("summarize")
    def summarize_cmd(
        rows: Annotated[
            list[Path], typer.Argument(help="Per-episode JSON Lines files (one per ablation row).")
        ],
    ) -> None:
        """Recomputes the table from per-episode rows (e.g. agent/results/*.jsonl), so every
        figure can be checked against the episodes behind it."""
        from rich.console import Console

        from thinkbot.agent.evaluation import summary
        from thinkbot.agent.records import read_jsonl

        summaries = []
        for path in rows:
            try:
                found = read_jsonl(path)
            except (OSError, ValueError) as exc:
                raise typer.BadParameter(str(exc)) from None
            if not found:
                raise typer.BadParameter(f"{path} holds no episode rows")
            names = {r.ablation for r in found}
            splits = {r.split for r in found}
            if len(names) != 1 or len(splits) != 1:
                raise typer.BadParameter(f"{path} mixes rows {sorted(names)} of {sorted(splits)}")
            summaries.append(summary(found, names.pop(), splits.pop()))
        Console().print(_table(summaries, "ThinkBot, recomputed from per-episode rows"))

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

        from thinkbot.cli.demo import run_demo

        console = Console()
        result = run_demo(episodes=episodes, split=split, out=out, console=console)
        console.print(_table([result.summary], f"ThinkBot demo ({split}, over HTTP)"))
        console.print(f"service: {result.url} (stopped)")
        console.print(f"episode GIF with heatmaps: {result.gif}")
        console.print(f"results: {result.json}")
        console.print(f"traces: {result.traces}")
        console.print("open the episodes in the viewer:", highlight=False)
        console.print(
            f"  thinkbot view {result.traces}", soft_wrap=True, highlight=False, markup=False
        )
