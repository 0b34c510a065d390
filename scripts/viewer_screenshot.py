"""Makes the README's viewer screenshot: GridHome valid_seen hard episode 2 under the full
and no-completer rows, side by side, one step after the recovered fridge Open.

    .venv/bin/python scripts/viewer_screenshot.py agent/viewer/readme-screenshot.png
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

from thinkbot.agent.ablations import get_ablation
from thinkbot.agent.episodes import gridhome_episodes
from thinkbot.agent.evaluation import run_episode
from thinkbot.agent.executor import Executor
from thinkbot.agent.trace import write_trace
from thinkbot.agent.viewer import write_html
from thinkbot.cli.service_runner import in_process

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"]


def main(out: Path) -> None:
    episode = next(gridhome_episodes("valid_seen", 1, hard=True, start=2))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "traces"
        with in_process() as client:
            for row in ("full", "no-completer"):
                rec = run_episode(Executor(client, get_ablation(row)), episode)
                if rec.trace is not None:
                    write_trace(rec.trace, root / row)
        html, _ = write_html(root, Path(tmp) / "viewer.html")
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
            page = browser.new_page(viewport={"width": 1360, "height": 1560})
            page.goto(html.as_uri() + f"#ep={episode.id}&ablation=full&step=1")
            page.wait_for_selector("body[data-ready='1']")
            raw = Path(tmp) / "shot.png"
            page.screenshot(path=str(raw))
            browser.close()
        # A palette PNG keeps the committed picture small.
        Image.open(raw).convert("RGB").quantize(colors=256).save(out, optimize=True)
    print(f"{out}: {out.stat().st_size // 1024} kB")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("viewer.png"))
