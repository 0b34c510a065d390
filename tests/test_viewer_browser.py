"""The episode viewer in a real browser: Debian's chromium, driven by Playwright.

Three recorded GridHome episodes (the hard one under full and no-completer, one more under
full) are shown both as the self-contained file (`thinkbot view DIR --html OUT`, opened from
disk with every network request refused) and as served by `thinkbot view DIR` on 127.0.0.1.
Screenshots are kept under build/viewer-screenshots/ (the path is printed).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import httpx
import pytest

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import gridhome_episodes
from thinkbot.agent.evaluation import run_episode
from thinkbot.agent.executor import Executor
from thinkbot.agent.trace import Trace, write_trace
from thinkbot.cli.service_runner import in_process

SHOTS = Path(__file__).resolve().parent.parent / "build" / "viewer-screenshots"
HARD = next(gridhome_episodes("valid_seen", 1, hard=True, start=2))  # tomato in the fridge
PLAIN = next(gridhome_episodes("valid_seen", 1, start=1))


@pytest.fixture(scope="module")
def traces(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Trace]]:
    root = tmp_path_factory.mktemp("traces")
    out: list[Trace] = []
    with in_process() as client:
        for ep, row in ((HARD, "full"), (HARD, "no-completer"), (PLAIN, "full")):
            rec = run_episode(Executor(client, get_ablation(row)), ep)
            assert rec.trace is not None
            write_trace(rec.trace, root / row)
            out.append(rec.trace)
    return root, out


@pytest.fixture(scope="module")
def browser(launch_chromium: Callable[..., AbstractContextManager[Any]]) -> Iterator[Any]:
    with launch_chromium(viewport={"width": 1600, "height": 1200}) as context:
        yield context


class Page:
    """A page with its console errors and network requests collected."""

    def __init__(self, context: Any, *, offline: bool) -> None:
        self.page = context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        if offline:
            # Anything but the file itself would be the network: refuse it, and see it.
            self.page.route(
                "**/*",
                lambda route: (
                    route.continue_() if route.request.url.startswith("file:") else route.abort()
                ),
            )

    def open(self, url: str) -> Any:
        self.page.goto(url)
        self.page.wait_for_selector("body[data-ready='1']", timeout=20_000)
        return self.page

    def shot(self, name: str) -> Path:
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / name
        self.page.screenshot(path=str(path), full_page=True)
        print(f"viewer screenshot: {path}")
        return path


def _canvas_colours(page: Any, index: int = 0) -> int:
    """Distinct colours on a player's map canvas (a blank canvas has one or none)."""
    return int(
        page.evaluate(
            """(i) => {
                const c = document.querySelectorAll('canvas.map')[i];
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                const seen = new Set();
                for (let k = 0; k < d.length; k += 16) seen.add(d[k] << 16 | d[k+1] << 8 | d[k+2]);
                return seen.size;
            }""",
            index,
        )
    )


def _canvas_hash(page: Any) -> int:
    return int(
        page.evaluate(
            """() => {
                const c = document.querySelector('canvas.map');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let h = 0;
                for (let k = 0; k < d.length; k += 4) h = (h * 31 + d[k] + d[k+1] + d[k+2]) | 0;
                return h;
            }"""
        )
    )


def _exchange_at(trace: Trace, step: int) -> dict[str, Any]:
    """The /complete exchange the viewer must show at ``step``: the last one made so far."""
    found = None
    for e in trace["events"]:
        if e["kind"] == "complete" and not e["peek"] and e["t"] <= step:
            found = e
    assert found is not None
    return found


def test_offline_file_plays_the_hard_episode(
    tmp_path: Path, traces: tuple[Path, list[Trace]], browser: Any
) -> None:
    from typer.testing import CliRunner

    from thinkbot.cli.app import app

    root, recorded = traces
    html = tmp_path / "viewer.html"
    result = CliRunner().invoke(app, ["view", str(root), "--html", str(html)])
    assert result.exit_code == 0, result.output
    assert "3 episodes" in result.output
    text = html.read_text()
    assert "http://" not in text.split("<script id=")[0] and "<script src" not in text

    full = recorded[0]
    p = Page(browser, offline=True)
    page = p.open(html.as_uri() + f"#ep={full['episode']['id']}&ablation=full&step=0")
    # Full beside no-completer: the same episode under both rows.
    players = page.locator(".player")
    assert players.count() == 2
    assert [players.nth(i).get_attribute("data-ablation") for i in range(2)] == [
        "full",
        "no-completer",
    ]
    assert _canvas_colours(page, 0) > 8 and _canvas_colours(page, 1) > 8

    # A known step's thought chain and its sub-goals, the recovered Open marked.
    first = players.nth(0)
    expected = _exchange_at(full, 0)
    assert first.locator(".thought").inner_text() == expected["thought"]
    recovered = first.locator(".subgoals li.recovered")
    assert any("OpenObject Fridge" in t for t in recovered.all_inner_texts())
    assert first.locator(".steps li.current").count() == 1
    p.shot("viewer-hard-episode.png")

    # The scrubber changes the step: keyboard on the slider, then a value set directly.
    before = _canvas_hash(page)
    first.locator(".scrubber").focus()
    page.keyboard.press("ArrowRight")
    assert first.locator(".step-label").inner_text().startswith("step 1 / ")
    last = full["end"]["path_len"]
    first.locator(".scrubber").fill(str(last))
    assert first.locator(".step-label").inner_text().startswith(f"step {last} / {last}")
    assert _canvas_hash(page) != before
    assert first.locator(".thought").inner_text() == _exchange_at(full, last)["thought"]
    assert f"step={last}" in page.url

    assert p.errors == [], p.errors
    assert all(u.startswith("file:") for u in p.requests), p.requests


def test_failure_filter_and_sorting(traces: tuple[Path, list[Trace]], browser: Any) -> None:
    from thinkbot.agent.viewer.server import make_server

    root, recorded = traces
    failed = [t for t in recorded if not t["end"]["success"]]
    assert len(failed) == 1  # no-completer on the hard episode

    server = make_server(root, port=0)
    server.start()
    try:
        assert httpx.get(server.url + "nope").status_code == 404
        p = Page(browser, offline=False)
        page = p.open(server.url)
        rows = page.locator("#episode-table tbody tr")
        assert rows.count() == 3
        # Failures first, with their one-line reason.
        assert rows.nth(0).locator("td").nth(4).inner_text() == "no"
        assert failed[0]["end"]["failure"] in rows.nth(0).inner_text()
        page.select_option("#filter-outcome", "failed")
        assert rows.count() == 1 and "no-completer" in rows.nth(0).inner_text()
        page.select_option("#filter-outcome", "succeeded")
        assert rows.count() == 2
        assert all(rows.nth(i).locator("td").nth(4).inner_text() == "yes" for i in range(2))
        # Opening a row fetches its trace from the server and plays it.
        page.locator("#episode-table tbody tr", has_text="valid_seen-000001 ").click()
        page.wait_for_function(
            "document.querySelector('.player .title').textContent.includes('valid_seen-000001')"
        )
        assert page.locator(".player").count() == 1  # no second row recorded for it
        assert _canvas_colours(page) > 8
        p.shot("viewer-served-table.png")
        assert p.errors == [], p.errors
        assert all(u.startswith(server.url) for u in p.requests), p.requests
    finally:
        server.shutdown()
        server.server_close()
