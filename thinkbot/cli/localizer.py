"""`thinkbot` commands for the localizer (see thinkbot/cli/app.py): training and its benchmark."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Adds `train-localizer` to ``app`` and `localizer` to ``bench``."""

    @app.command("train-localizer")
    def train_localizer(
        out: Annotated[
            Path | None,
            typer.Option(help="Folder for the weights; default weights/full or weights/no-graph."),
        ] = None,
        minutes: Annotated[
            float, typer.Option(min=0.5, max=30.0, help="Wall budget, data included.")
        ] = 25.0,
        max_steps: Annotated[int, typer.Option(min=1, help="Step budget.")] = 4000,
        seed: Annotated[int, typer.Option(help="Seed for data, init and batches.")] = 0,
        no_graph: Annotated[
            bool, typer.Option("--no-graph", help="Train the ablation without the graph.")
        ] = False,
        train_episodes: Annotated[int, typer.Option(min=1, help="GridHome train episodes.")] = 1500,
        valid_episodes: Annotated[int, typer.Option(min=1, help="valid_seen episodes.")] = 60,
        threads: Annotated[int, typer.Option(min=0, help="torch threads (0 = default).")] = 2,
        alfred: Annotated[
            Path | None, typer.Option(help="ALFRED folder or tarball: add its train scenes.")
        ] = None,
        alfred_trajectories: Annotated[
            int, typer.Option(min=0, help="ALFRED train trajectories to learn from.")
        ] = 2000,
        graph_prior: Annotated[
            bool, typer.Option(help="Start the graph from ALFRED train's co-occurrence.")
        ] = False,
        init: Annotated[
            Path | None,
            typer.Option(help="Weights folder to start from (channels matched by name)."),
        ] = None,
        lr: Annotated[float, typer.Option(min=0.0, help="Peak learning rate.")] = 2e-3,
        extra_data: Annotated[
            list[Path] | None,
            typer.Option(
                help="Agent localize calls (scripts/agent_localize_data.py) to add; repeatable."
            ),
        ] = None,
        keep: Annotated[
            str,
            typer.Option(help="Weights saved: best (valid_seen top1) or last (final step)."),
        ] = "best",
    ) -> None:
        """Train the multimodal object localizer on GridHome's train split (CPU)."""
        from thinkbot.lab.localizer_train import KEEP_CHOICES, TrainConfig, train
        from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS

        if keep not in KEEP_CHOICES:
            raise typer.BadParameter(" or ".join(KEEP_CHOICES), param_hint="--keep")
        name = "no-graph" if no_graph else "full"
        target = out if out is not None else SHIPPED_WEIGHTS / name
        cfg = TrainConfig(
            out=str(target),
            minutes=minutes,
            max_steps=max_steps,
            seed=seed,
            use_graph=not no_graph,
            train_episodes=train_episodes,
            valid_episodes=valid_episodes,
            threads=threads,
            alfred=None if alfred is None else str(alfred),
            alfred_trajectories=alfred_trajectories if alfred is not None else 0,
            graph_prior=graph_prior and not no_graph,
            init=None if init is None else str(init),
            lr=lr,
            keep=keep,
            extra_data=tuple(str(p) for p in extra_data or ()),
        )
        summary = train(cfg)
        best = summary.get("best_valid_seen")
        best_top1 = best.get("top1") if isinstance(best, dict) else None
        typer.echo(
            f"{name}: {summary['steps']} steps in {summary['wall_minutes']} min, "
            f"best valid_seen top1 {best_top1} at step {summary['best_step']}; "
            f"weights of step {summary['kept_step']} ({keep}) in {target}"
        )

    @bench.command("localizer")
    def bench_localizer(
        split: Annotated[str, typer.Option(help="GridHome split, or ALFRED's with --alfred.")],
        json_out: Annotated[Path, typer.Option("--json", help="Where to write the rows.")],
        alfred: Annotated[
            Path | None, typer.Option(help="ALFRED folder or tarball: benchmark on ALFRED maps.")
        ] = None,
        n: Annotated[int, typer.Option(min=1, help="Examples (ALFRED) or episodes.")] = 200,
        weights: Annotated[
            Path | None, typer.Option(help="Weights folder (full/, no-graph/); shipped if unset.")
        ] = None,
        priors: Annotated[Path | None, typer.Option(help="Prompter's prior CSV.")] = None,
        seed: Annotated[int, typer.Option(help="Seed of the examples.")] = 0,
    ) -> None:
        """Top-1/top-3 within 1 m and mean distance for full, no-graph and the baselines."""
        from rich.console import Console
        from rich.table import Table

        from thinkbot.lab.localizer_benchmark import alfred_dataset, run_benchmark
        from thinkbot.lab.localizer_data import make_dataset

        console = Console()
        with console.status(f"building {split} examples"):
            if alfred is not None:
                data = alfred_dataset(alfred, split, n, seed=seed)
                source = f"alfred:{split}"
            else:
                data = make_dataset(split, n, seed=seed)
                source = f"gridhome:{split}"
        if len(data) == 0:
            raise typer.BadParameter(f"no examples could be built from {source}")
        with console.status(f"scoring {len(data)} examples"):
            rows = run_benchmark(
                data,
                weights_dir=None if weights is None else str(weights),
                priors_path=None if priors is None else str(priors),
            )
        report = {"source": source, "n_examples": len(data), "seed": seed, "rows": rows}
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(report, indent=2) + "\n")
        table = Table(title=f"localizer on {source} ({len(data)} examples)")
        cols = ("top1", "top3", "mean_dist_m", "n", "top1_target_seen", "top1_target_unseen")
        for col in ("model", *cols, "ms_per_map"):
            table.add_column(col)
        for name, row in rows.items():
            if "error" in row:
                table.add_row(name, f"[red]{row['error']}[/red]")
            else:
                table.add_row(name, *(str(row.get(c)) for c in (*cols, "ms_per_map")))
        console.print(table)
