"""The episode viewer: recorded traces (``thinkbot.agent.trace``) as one web page.

``page(traces)`` writes a self-contained HTML file (styles, script and every trace inline:
it opens offline, asks no network); ``ViewerSite`` serves the same page on loopback with the
traces fetched one at a time, for folders too big to inline. The page itself lives in
``static/`` (our own HTML, CSS and JavaScript, no third-party code).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thinkbot.agent.trace import Trace, find_traces, read_trace

STATIC = Path(__file__).resolve().parent / "static"


def _style() -> dict[str, Any]:
    """The GIF renderer's colours (thinkbot.sim.render): a picture and the page read alike."""
    from thinkbot.sim.render import AGENT_RGB, FLOOR_RGB, HEAT_ALPHA, HEAT_RGB, WALL_RGB

    return {
        "floor": _hex(FLOOR_RGB),
        "wall": _hex(WALL_RGB),
        "agent": _hex(AGENT_RGB),
        "heat_rgb": list(HEAT_RGB),
        "heat_alpha": HEAT_ALPHA,
    }


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


@dataclass(frozen=True)
class Loaded:
    """The traces of a folder: their table rows, and the files they came from."""

    rows: list[dict[str, Any]]
    paths: list[Path]
    skipped: list[str]  # files that were not traces, with why


def index_row(i: int, trace: Trace) -> dict[str, Any]:
    """The episode table's row for one trace."""
    ep, end = trace["episode"], trace["end"]
    return {
        "index": i,
        "id": str(ep.get("id", "")),
        "task_type": str(ep.get("task_type", "")),
        "split": str(ep.get("split", "")),
        "ablation": str(ep.get("ablation", "")),
        "success": bool(end["success"]),
        "gc_satisfied": int(end["gc"][0]),
        "gc_total": int(end["gc"][1]),
        "gc": end["gc"][0] / end["gc"][1] if end["gc"][1] else 0.0,
        "path_len": int(end["path_len"]),
        "expert_len": int(ep.get("expert_len", 0)),
        "failure": end.get("failure"),
    }


def load(root: Path) -> tuple[Loaded, list[Trace]]:
    """Every trace under ``root``; files that are not traces are listed, not fatal."""
    if not root.exists():
        raise FileNotFoundError(f"no traces at {root}: record some with --record {root}")
    rows: list[dict[str, Any]] = []
    paths: list[Path] = []
    traces: list[Trace] = []
    skipped: list[str] = []
    for path in find_traces(root):
        try:
            trace = read_trace(path)
        except ValueError as exc:
            skipped.append(str(exc))
            continue
        rows.append(index_row(len(traces), trace))
        paths.append(path)
        traces.append(trace)
    if not traces:
        raise FileNotFoundError(f"no trace files under {root} ({len(skipped)} other JSON files)")
    return Loaded(rows, paths, skipped), traces


def _classes(traces: list[Trace]) -> list[str]:
    return sorted({o["cls"] for t in traces for o in t["scene"]["objects"]})


def _script_json(doc: dict[str, Any]) -> str:
    """JSON safe inside a <script> element: no '</' can close it early."""
    return json.dumps(doc, separators=(",", ":")).replace("</", "<\\/")


def page(rows: list[dict[str, Any]], traces: list[Trace], *, inline: bool) -> str:
    """The viewer page. ``inline``: every trace inside (a file that opens offline);
    otherwise the page fetches ``trace/<i>.json`` from the server that sent it."""
    from thinkbot.sim.render import abbreviation, class_color

    data = {
        "index": rows,
        "traces": traces if inline else None,
        "colors": {c: _hex(class_color(c)) for c in _classes(traces)},
        "labels": {c: abbreviation(c) for c in _classes(traces)},
        "style": _style(),
    }
    html = (STATIC / "viewer.html").read_text()
    # The markers are replaced once each, CSS and JS first: the data may contain anything.
    html = html.replace("/*__CSS__*/", (STATIC / "viewer.css").read_text(), 1)
    html = html.replace("/*__JS__*/", (STATIC / "viewer.js").read_text(), 1)
    return html.replace("/*__DATA__*/", _script_json(data), 1)


def write_html(root: Path, out: Path) -> tuple[Path, Loaded]:
    """``thinkbot view DIR --html OUT``: one file with the page and every trace."""
    loaded, traces = load(root)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page(loaded.rows, traces, inline=True))
    return out, loaded
