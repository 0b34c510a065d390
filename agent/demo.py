"""`thinkbot demo`: a real service on loopback, a few episodes over HTTP, one GIF."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import gridhome_episodes
from thinkbot.agent.evaluation import EpisodeRecord, document, evaluate, summary, write_json
from thinkbot.agent.service_runner import local_server, localizer_available
from thinkbot.client.schema import LocalizerModel


@dataclass
class DemoResult:
    url: str
    summary: dict[str, Any]
    gif: Path
    json: Path


def episode_gif(record: EpisodeRecord, path: Path, *, fps: int = 6) -> Path:
    """The recorded frames of ``record`` with the last localizer heatmap drawn on each."""
    from thinkbot.sim.render import render_state, save_gif

    frames = record.run.frames if record.run is not None else []
    if not frames:
        raise ValueError(f"episode {record.id} was run without recording frames")
    images = [render_state(f.state, heatmap=f.heatmap) for f in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    save_gif(images, path, fps)
    return path


def run_demo(*, episodes: int, split: str, out: Path, console: Any | None = None) -> DemoResult:
    """Runs ``episodes`` under the full ThinkBot row; the GIF shows the one that localized most."""
    ablation = get_ablation("full")
    eps = list(gridhome_episodes(split, episodes))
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
            if console is not None:
                mark = "[green]success[/]" if rec.success else "[red]failed[/]"
                console.print(
                    f"  {rec.id} {rec.task_type}: {mark}, {rec.path_len} steps "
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
    gif = episode_gif(shown, out / f"{shown.id.replace('/', '_')}.gif")
    return DemoResult(url=url, summary=summ, gif=gif, json=json_path)
