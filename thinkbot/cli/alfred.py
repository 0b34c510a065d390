"""`thinkbot sim alfred-replay`: replays ALFRED's expert plans in GridHome scenes built by the
importer (``thinkbot.alfred.importer``) and checks GridHome's goal conditions."""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path
from typing import Annotated, Any

import typer


def _reason_group(reason: str) -> str:
    """A failure reason with object ids and numbers blanked, to count failures by kind."""
    text = re.sub(r"\b[A-Za-z]+\|[-+\d.|A-Za-z_]+", "<id>", reason)
    return re.sub(r"\d+", "N", text)


def replay_split(
    alfred: Path, split: str, limit: int | None = None, show_progress: bool = True
) -> dict[str, Any]:
    """Replays every trajectory of ``split`` (the first ``limit``, evenly spread, if given) and
    returns the report written by ``alfred-replay``."""
    from rich.progress import Progress

    from thinkbot.alfred.importer import import_trajectory, replay_expert
    from thinkbot.alfred.reader import open_alfred

    source = open_alfred(alfred)
    ids = source.trajectory_ids(split)
    if limit is not None:
        if limit < 1:
            raise ValueError(f"--limit must be at least 1, got {limit}")
        # Evenly spread: ALFRED's ids sort by task type, so a prefix would be one type only.
        stride = max(1, len(ids) // limit)
        ids = ids[::stride][:limit]
    failures: list[dict[str, str]] = []
    redirected = 0
    steps: list[int] = []
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task(f"replaying {split}", total=len(ids))
        for tid in ids:
            try:
                result = replay_expert(import_trajectory(source, source.trajectory(split, tid)))
                if result.ok:
                    steps.append(result.steps)
                    redirected += bool(result.redirects)
                else:
                    failures.append({"id": tid, "reason": result.reason})
            except (ValueError, KeyError) as exc:  # AlfredImportError is a ValueError
                failures.append({"id": tid, "reason": f"import: {exc}"})
            progress.advance(bar)
    n = len(ids)
    ok = n - len(failures)
    groups = Counter(_reason_group(f["reason"]) for f in failures)
    return {
        "summary": {
            "trajectories": n,
            "replayed_ok": ok,
            "rate": ok / n if n else 0.0,
            "split": split,
            # Successful replays where a non-goal put (a used knife parked in the fridge) was
            # moved to another fixture because GridHome's receptacle table refused ALFRED's spot.
            "ok_with_redirected_puts": redirected,
            "mean_steps_ok": sum(steps) / len(steps) if steps else 0.0,
            "failure_kinds": dict(groups.most_common()),
        },
        "failures": failures,
    }


def register(app: typer.Typer) -> None:
    """Adds ``alfred-replay`` to the ``thinkbot sim`` group."""

    @app.command("alfred-replay")
    def alfred_replay(
        alfred: Annotated[
            Path,
            typer.Option(
                help="ALFRED root (json_2.1.0/, layouts/), a real checkout, the lite tarball, "
                "or the folder holding it."
            ),
        ] = Path("../shared/alfred"),
        split: Annotated[str, typer.Option(help="ALFRED split, e.g. train or valid_seen.")] = (
            "valid_seen"
        ),
        json_out: Annotated[
            Path | None, typer.Option("--json", help="Write the report here as JSON.")
        ] = None,
        limit: Annotated[
            int | None, typer.Option(help="Replay only this many, evenly spread over the split.")
        ] = None,
    ) -> None:
        """Replay ALFRED's expert plans in imported GridHome scenes and check the goals."""
        from rich.console import Console
        from rich.table import Table

        console = Console()
        try:
            report = replay_split(alfred, split, limit)
        except (FileNotFoundError, KeyError, ValueError) as exc:
            console.print(f"[red]error:[/red] {exc}")
            raise typer.Exit(2) from exc
        s = report["summary"]
        console.print(
            f"{split}: {s['replayed_ok']}/{s['trajectories']} replayed to the goal "
            f"({100 * s['rate']:.1f}%); {s['ok_with_redirected_puts']} of them with a "
            "redirected non-goal put"
        )
        if s["failure_kinds"]:
            table = Table("failures", "kind")
            for kind, count in s["failure_kinds"].items():
                table.add_row(str(count), kind)
            console.print(table)
        if json_out is not None:
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(json.dumps(report, indent=2) + "\n")
            console.print(f"report written to {json_out}")
