"""`thinkbot demo`: a real service on loopback, a few episodes over HTTP, traces and a GIF.

The GIF is meant to be read without the viewer: large cells with full names, a caption band
(the task, the step, the human step and the sub-goal being worked on) and a legend.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import gridhome_episodes
from thinkbot.agent.evaluation import EpisodeRecord, document, evaluate, summary, write_json
from thinkbot.agent.trace import plan_at_each_step, write_trace
from thinkbot.cli.service_runner import local_server, localizer_available
from thinkbot.client.schema import LocalizerModel

GIF_CELL_PX = 28  # a 24-cell room is ~670 px wide: names read at 100 %
GIF_MAX_FRAMES = 240  # longer episodes are sampled evenly (first and last frames kept)


@dataclass
class DemoResult:
    url: str
    summary: dict[str, Any]
    gif: Path
    json: Path
    traces: Path


def _caption(record: EpisodeRecord, step: int, plan: list[tuple[Any, int]]) -> list[str]:
    trace = record.trace
    if trace is None:
        raise ValueError(f"episode {record.id} has no trace")
    goal = str(trace["episode"]["goal"])
    steps: list[str] = trace["episode"]["steps"]
    exchange, pointer = plan[min(step, len(plan) - 1)]
    lines = [_fit(f"Task: {goal}")]
    total = record.path_len
    if exchange is None:
        lines.append(f"step {step}/{total}")
        lines.append("sub-goal: (asking the completer)")
        return lines
    k = int(exchange["step"])
    lines.append(_fit(f"step {step}/{total} · human step {k + 1}/{len(steps)}: {steps[k]}"))
    subgoals = exchange["subgoals"]
    if pointer < len(subgoals):
        sg = subgoals[pointer]
        what = f"{sg['action']} {sg['object']}" + (
            f" -> {sg['receptacle']}" if sg["receptacle"] else ""
        )
        more = f"  ({pointer + 1} of {len(subgoals)})"
        lines.append(_fit(f"sub-goal: {what}{' [recovered]' if sg['recovered'] else ''}{more}"))
    else:
        lines.append("sub-goal: this step's sub-goals are done")
    return lines


def _fit(text: str, limit: int = 96) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def episode_gif(record: EpisodeRecord, path: Path, *, fps: int = 6) -> Path:
    """The recorded frames of ``record``, captioned, with the latest localizer heatmap."""
    from thinkbot.sim.render import captioned, render_state, save_gif

    frames = record.run.frames if record.run is not None else []
    if not frames:
        raise ValueError(f"episode {record.id} was run without recording frames")
    if record.trace is None:
        raise ValueError(f"episode {record.id} has no trace to caption the GIF from")
    plan = plan_at_each_step(record.trace)
    named = {
        name
        for e in record.trace["events"]
        if e["kind"] == "complete"
        for sg in e["subgoals"]
        for name in (sg["object"], sg["receptacle"])
        if name
    }
    legend = sorted({o.cls for o in frames[0].state.objects})
    picks = list(range(len(frames)))
    if len(picks) > GIF_MAX_FRAMES:
        stride = (len(frames) - 1) / (GIF_MAX_FRAMES - 1)
        picks = sorted({round(i * stride) for i in range(GIF_MAX_FRAMES)})
    images = [
        captioned(
            render_state(
                frames[i].state, heatmap=frames[i].heatmap, cell_px=GIF_CELL_PX, names=named
            ),
            _caption(record, i, plan),
            legend,
        )
        for i in picks
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    save_gif(images, path, fps)
    return path


def run_demo(*, episodes: int, split: str, out: Path, console: Any | None = None) -> DemoResult:
    """Runs ``episodes`` under the full ThinkBot row; the GIF shows the one that localized most."""
    ablation = get_ablation("full")
    eps = list(gridhome_episodes(split, episodes))
    traces = out / "traces"
    with local_server() as (url, client):
        if console is not None:
            console.print(f"ThinkBot service listening on {url}")
        if not localizer_available(client, ablation.model):
            # A checkout without trained weights still demonstrates the loop, and says so.
            ablation = replace(ablation, name="full+colocation", model=LocalizerModel.COLOCATION)
            if console is not None:
                console.print(
                    "[yellow]no trained localizer weights in this service: the demo uses "
                    "the co-location baseline as its localizer[/]"
                )

        def show(rec: EpisodeRecord) -> None:
            if rec.trace is not None:
                write_trace(rec.trace, traces / ablation.name)
            if console is not None:
                mark = "[green]success[/]" if rec.success else f"[red]failed[/] ({rec.failure})"
                console.print(
                    f"  {rec.row.trajectory} {rec.task_type}: {mark}, {rec.path_len} steps "
                    f"(expert {rec.expert_len}), {rec.complete_calls} /complete, "
                    f"{rec.localize_calls} /localize"
                )

        # Every episode records its frames (a demo runs only a handful), so the GIF can show
        # the one that asked the localizer most: an episode that never called /localize
        # would have no heatmap to draw.
        records = evaluate(client, ablation, eps, on_episode=show, record=True)
    summ = summary(records, ablation.name, split)
    json_path = out / "demo.json"
    write_json(json_path, document(records, ablation.name, split))
    shown = max(records, key=lambda r: r.localize_calls)  # the first one on ties
    gif = episode_gif(shown, out / f"{shown.row.trajectory.replace('/', '_')}.gif")
    return DemoResult(url=url, summary=summ, gif=gif, json=json_path, traces=traces)
