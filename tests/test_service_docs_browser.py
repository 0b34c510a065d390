"""/docs renders in a real headless Chromium (Debian's ``chromium``) with no
network beyond the service itself: every request the page makes to another host is
refused and recorded, and the rendered page must still list the routes."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest


@pytest.fixture(scope="module")
def browser(launch_chromium: Callable[..., AbstractContextManager[Any]]) -> Iterator[Any]:
    with launch_chromium() as context:
        yield context


def _render(browser: Any, url: str, wait_for: str) -> tuple[Any, list[str]]:
    """Opens ``url`` with every off-service request refused; returns the page once
    ``wait_for`` (a CSS selector) is visible, and the refused URLs."""
    page = browser.new_page()
    service = urlsplit(url).netloc
    refused: list[str] = []

    def route(r: Any) -> None:
        target = urlsplit(r.request.url)
        if target.scheme in ("http", "https") and target.netloc != service:
            refused.append(r.request.url)
            r.abort()
        else:
            r.continue_()

    page.route("**/*", route)
    page.goto(url)
    page.wait_for_selector(wait_for, state="visible", timeout=60_000)
    return page, refused


@pytest.mark.slow
def test_swagger_ui_renders_offline(browser: Any, live_server: str, tmp_path: Path) -> None:
    page, refused = _render(browser, f"{live_server}/docs", ".swagger-ui .opblock")
    text = page.inner_text(".swagger-ui")
    for route in ("/complete", "/localize", "/healthz", "/readyz", "/metrics"):
        assert route in text
    assert "ThinkBot planning service" in text
    # The request body's schema is there too (read by the route itself, documented by hand).
    page.click("#operations-default-localize_localize_post .opblock-summary")
    page.wait_for_selector(".opblock-body .model-example", timeout=30_000)
    assert "LocalizeRequest" in page.inner_text(".opblock-body") or "map" in page.inner_text(
        ".opblock-body"
    )
    page.screenshot(path=str(tmp_path / "docs.png"), full_page=True)
    assert refused == [], f"/docs asked hosts other than the service: {refused}"


def test_there_is_no_redoc_page(make_client: Any) -> None:
    """ReDoc's bundle asks its maker's CDN for a logo (this file's browser test saw it), so
    the service serves Swagger UI alone; /redoc is an unknown route."""
    response = make_client().get("/redoc")
    assert response.status_code == 404
    assert response.headers["content-type"].startswith("application/problem+json")
