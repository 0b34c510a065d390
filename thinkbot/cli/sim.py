"""`thinkbot sim expert` and `thinkbot sim render`: GridHome's expert runs and pictures."""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path
from typing import Annotated, Any

import typer


def run_expert(
    split: str, episodes: int, hard: bool = False, start: int = 0, show_progress: bool = True
) -> dict[str, Any]:
    """Plans each episode afresh with the expert, executes the plan through the dynamics, scores
    it with ALFRED's metrics and returns the report ``thinkbot sim expert`` writes."""
    from rich.progress import Progress

    from thinkbot.sim.dynamics import episode_over, step
    from thinkbot.sim.expert import expert_plan
    from thinkbot.sim.metrics import EpisodeResult, summarize
    from thinkbot.sim.splits import SPLITS, make_episode
    from thinkbot.sim.tasks import goal_conditions

    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    if episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {episodes}")
    results: list[EpisodeResult] = []
    types: Counter[str] = Counter()
    per_type: dict[str, list[EpisodeResult]] = {}
    n_hard = 0
    failures: list[dict[str, str]] = []
    plan_s = 0.0
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task(f"expert on {split}" + (" (hard)" if hard else ""), total=episodes)
        for i in range(start, start + episodes):
            ep = make_episode(split, i, hard)
            t0 = time.perf_counter()
            plan = expert_plan(ep.state, ep.task)
            plan_s += time.perf_counter() - t0
            s = ep.state
            for a in plan.low_actions:
                if episode_over(s):
                    break
                s, res = step(s, a)
                if not res.success:
                    failures.append(
                        {"id": ep.id, "reason": f"{a.kind} {a.object_id}: {res.message}"}
                    )
            sat, total = goal_conditions(s, ep.task)
            r = EpisodeResult(sat == total, sat, total, s.step, len(ep.plan.low_actions))
            results.append(r)
            types[ep.task.task_type] += 1
            per_type.setdefault(ep.task.task_type, []).append(r)
            n_hard += ep.hard
            progress.advance(bar)
    summary: dict[str, Any] = dict(summarize(results))
    summary.update(
        {
            "split": split,
            "hard_only": hard,
            "hard_fraction": n_hard / len(results),
            "task_types": dict(sorted(types.items())),
            "mean_expert_len": sum(r.expert_len for r in results) / len(results),
            "mean_plan_ms": 1000 * plan_s / len(results),
        }
    )
    by_type = {t: summarize(rs) for t, rs in sorted(per_type.items())}
    return {"summary": summary, "by_task_type": by_type, "failures": failures}


def register(app: typer.Typer) -> None:
    """Adds ``expert`` and ``render`` to the ``thinkbot sim`` group."""

    @app.command("expert")
    def expert(
        split: Annotated[
            str, typer.Option(help="train, valid_seen, valid_unseen, test_seen, test_unseen")
        ],
        episodes: Annotated[int, typer.Option(help="How many episodes to run.")] = 100,
        hard: Annotated[
            bool, typer.Option(help="Only the hard subset (target in a closed container).")
        ] = False,
        start: Annotated[int, typer.Option(help="First episode index.")] = 0,
        json_out: Annotated[
            Path | None, typer.Option("--json", help="Write the report here.")
        ] = None,
    ) -> None:
        """Runs GridHome's expert on generated episodes and scores it with ALFRED's metrics."""
        from rich.console import Console
        from rich.table import Table

        try:
            report = run_expert(split, episodes, hard, start)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from exc
        s = report["summary"]
        table = Table(title=f"GridHome expert, {split}" + (" (hard)" if hard else ""))
        for col in ("task type", "episodes", "SR", "GC", "PLWSR", "PLWGC"):
            table.add_column(col, justify="left" if col == "task type" else "right")
        for t, m in report["by_task_type"].items():
            table.add_row(
                t, str(m["episodes"]), *(f"{m[k]:.1f}" for k in ("SR", "GC", "PLWSR", "PLWGC"))
            )
        table.add_row(
            "all",
            str(s["episodes"]),
            *(f"{s[k]:.1f}" for k in ("SR", "GC", "PLWSR", "PLWGC")),
            style="bold",
        )
        console = Console()
        console.print(table)
        console.print(
            f"hard fraction {100 * s['hard_fraction']:.1f}%, mean expert length "
            f"{s['mean_expert_len']:.1f} actions, planning {s['mean_plan_ms']:.2f} ms/episode"
        )
        if json_out is not None:
            json_out.parent.mkdir(parents=True, exist_ok=True)
            json_out.write_text(json.dumps(report, indent=2) + "\n")
            console.print(f"wrote {json_out}")
        if report["failures"]:
            raise typer.Exit(code=1)

    @app.command("render")
    def render(
        split: Annotated[str, typer.Option(help="Which split the episode comes from.")],
        seed: Annotated[int, typer.Option(help="Episode index within the split.")] = 0,
        out: Annotated[Path, typer.Option(help="PNG file for the initial state.")] = Path(
            "scene.png"
        ),
        hard: Annotated[bool, typer.Option(help="Take the episode from the hard subset.")] = False,
        gif: Annotated[
            Path | None, typer.Option(help="Also write the expert's rollout as a GIF.")
        ] = None,
        cell_px: Annotated[int, typer.Option(help="Pixels per cell.")] = 16,
        fps: Annotated[float, typer.Option(help="GIF frames per second.")] = 6.0,
    ) -> None:
        """Draws an episode's initial state top-down (and optionally the expert rollout)."""
        from thinkbot.sim.dynamics import step
        from thinkbot.sim.render import render_state, save_gif
        from thinkbot.sim.splits import make_episode

        try:
            ep = make_episode(split, seed, hard)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from exc
        out.parent.mkdir(parents=True, exist_ok=True)
        render_state(ep.state, cell_px=cell_px).save(out)
        typer.echo(f"{ep.id}: {ep.task.name} in {ep.state.scene.scene_id}")
        typer.echo(f"goal: {ep.annotations[0].goal}")
        for i, text in enumerate(ep.annotations[0].steps):
            typer.echo(f"  {i + 1}. {text}")
        typer.echo(f"wrote {out}")
        if gif is not None:
            s = ep.state
            frames = [render_state(s, cell_px=cell_px)]
            for a in ep.plan.low_actions:
                s, _ = step(s, a)
                frames.append(render_state(s, cell_px=cell_px))
            save_gif(frames, gif, fps)
            typer.echo(f"wrote {gif} ({len(frames)} frames)")
