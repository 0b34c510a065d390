"""Contract tests per route: happy paths, every problem slug, every limit, auth on and off.

They run against whatever ``build_completer`` / ``build_localizer`` return, so they assert
only what holds for the stand-ins and the real models alike.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from thinkbot.client import (
    CompleteResponse,
    LocalizeResponse,
    Problem,
    decode_heatmap,
    encode_map,
)
from thinkbot.service import Limits, Settings

MakeClient = Callable[..., TestClient]
CATS = ["obstacle", "explored", "Fridge", "Mug"]


@pytest.fixture
def client(make_client: MakeClient) -> TestClient:
    return make_client(Settings())


def problem(response: Any, status: int, slug: str) -> Problem:
    """The response is a problem+json of ``status`` and ``slug`` with a request id."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = Problem.model_validate_json(response.content)
    assert body.type == slug
    assert body.status == status
    assert body.detail
    assert body.request_id == response.headers["x-request-id"]
    return body


def map_body(h: int = 12, w: int = 10, encoding: str = "bits-b64", **extra: Any) -> dict[str, Any]:
    grid = np.zeros((len(CATS), h, w), dtype=np.float32)
    grid[0, 0, :] = 1  # a wall along the top row
    grid[1, : h // 2, :] = 1  # the upper half explored
    grid[2, min(3, h - 1), min(7, w - 1)] = 1  # a Fridge seen at x=7, y=3 (if it fits)
    m = encode_map(grid, CATS, encoding)
    return {"map": m.model_dump(mode="json"), "text": "Open the fridge", **extra}


COMPLETE = {
    "task": "Put a chilled mug on the dining table.",
    "instructions": ["Take the mug from the counter.", "Put it on the table."],
    "current_step": 0,
    "observed": [{"object": "Mug", "x": 2, "y": 5}, {"object": "Fridge", "x": 7, "y": 3}],
    "room": "kitchen",
}


# --- /complete ------------------------------------------------------------------------


def test_complete_answers_the_schema(client: TestClient) -> None:
    response = client.post("/complete", json=COMPLETE)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/json"
    body = CompleteResponse.model_validate_json(response.content)
    assert isinstance(body.backend, str) and body.backend
    assert body.latency_ms >= 0
    assert len(body.subgoals) <= 16
    assert len(response.headers["x-request-id"]) >= 16


def test_request_ids_are_echoed_when_sane_and_replaced_otherwise(client: TestClient) -> None:
    ok = client.post("/complete", json=COMPLETE, headers={"x-request-id": "robot-7.step:12"})
    assert ok.headers["x-request-id"] == "robot-7.step:12"
    odd = client.post("/complete", json=COMPLETE, headers={"x-request-id": "a b\tc" + "x" * 200})
    assert odd.headers["x-request-id"] != "a b\tc" + "x" * 200
    assert odd.headers["x-request-id"].isalnum()
    # Problems carry one too, and it is the same one as in the body.
    bad = client.post("/complete", json={}, headers={"x-request-id": "req-42"})
    assert problem(bad, 422, "validation-error").request_id == "req-42"


@pytest.mark.parametrize(
    ("body", "loc"),
    [
        ({}, ["body", "task"]),
        ({"task": ""}, ["body", "task"]),
        ({"task": "x", "colour": "red"}, ["body", "colour"]),
        (
            {"task": "x", "observed": [{"object": "Fridgee", "x": 1, "y": 1}]},
            ["body", "observed", 0, "object"],
        ),
        (
            {"task": "x", "observed": [{"object": "Mug", "x": -1, "y": 1}]},
            ["body", "observed", 0, "x"],
        ),
        (
            {"task": "x", "completed": [{"action": "Teleport", "object": "Mug"}]},
            ["body", "completed", 0, "action"],
        ),
        ({"task": "x", "instructions": ["  "]}, ["body", "instructions"]),
        ({"task": "x", "current_step": -1}, ["body", "current_step"]),
        ({"task": "x", "room": "garage"}, ["body", "room"]),
        ({"task": "x", "options": {"max_subgoals": 0}}, ["body", "options", "max_subgoals"]),
    ],
)
def test_complete_validation_errors_name_the_field(
    client: TestClient, body: dict[str, Any], loc: list[str | int]
) -> None:
    p = problem(client.post("/complete", json=body), 422, "validation-error")
    assert p.errors is not None
    assert loc in [e.loc for e in p.errors], p.errors


def test_current_step_past_the_instructions_is_a_422(client: TestClient) -> None:
    body = {**COMPLETE, "current_step": 2}
    p = problem(client.post("/complete", json=body), 422, "validation-error")
    assert "current_step is 2 but there are only 2 instructions" in p.detail


def test_invalid_json_is_a_422(client: TestClient) -> None:
    response = client.post(
        "/complete", content=b'{"task": ', headers={"content-type": "application/json"}
    )
    problem(response, 422, "validation-error")


@pytest.fixture
def small_limits(make_client: MakeClient) -> TestClient:
    limits = Limits(
        max_body_bytes=4096,
        max_map_height=16,
        max_map_width=16,
        max_map_channels=4,
        max_text_chars=50,
        max_list_items=3,
    )
    return make_client(Settings(limits=limits))


# Each limit of ``small_limits``, one past it, on the route that reads it; the detail names it.
@pytest.mark.parametrize(
    ("route", "body", "needle"),
    [
        ("/complete", {"task": "x" * 51}, "task holds 51 characters; the limit is 50"),
        (
            "/complete",
            {"task": "x", "instructions": ["go"] * 4},
            "instructions holds 4 items; the limit is 3",
        ),
        (
            "/complete",
            {"task": "x", "instructions": ["y" * 51]},
            "instructions[0] holds 51 characters",
        ),
        (
            "/complete",
            {"task": "x", "observed": [{"object": "Mug", "x": 1, "y": 1}] * 4},
            "observed holds 4",
        ),
        (
            "/complete",
            {"task": "x", "completed": [{"action": "PickupObject", "object": "Mug"}] * 4},
            "completed holds 4",
        ),
        ("/localize", map_body(h=17, w=4), "map.height is 17; the limit is 16"),
        ("/localize", map_body(h=4, w=17), "map.width is 17; the limit is 16"),
        ("/localize", map_body(h=4, w=4, text="x" * 51), "text is 51; the limit is 50"),
        ("/localize", map_body(h=4, w=4, instruction="x" * 51), "instruction is 51"),
    ],
)
def test_limits_are_413(
    small_limits: TestClient, route: str, body: dict[str, Any], needle: str
) -> None:
    p = problem(small_limits.post(route, json=body), 413, "payload-too-large")
    assert needle in p.detail


def test_body_limit_by_content_length(small_limits: TestClient) -> None:
    body = b'{"task": "' + b"x" * 5000 + b'"}'
    p = problem(
        small_limits.post("/complete", content=body, headers={"content-type": "application/json"}),
        413,
        "payload-too-large",
    )
    assert "at most 4096" in p.detail


def test_body_limit_for_a_chunked_body(small_limits: TestClient) -> None:
    def chunks() -> Iterator[bytes]:
        yield b'{"task": "'
        for _ in range(10):
            yield b"x" * 1000
        yield b'"}'

    response = small_limits.post(
        "/complete", content=chunks(), headers={"content-type": "application/json"}
    )
    problem(response, 413, "payload-too-large")
    # The service is still fine afterwards.
    assert small_limits.post("/complete", json={"task": "Chill a mug."}).status_code == 200


# --- /localize ------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", ["bits-b64", "uint8-b64", "list"])
@pytest.mark.parametrize("heatmap_encoding", ["float16-b64", "list"])
def test_localize_answers_the_schema(
    client: TestClient, encoding: str, heatmap_encoding: str
) -> None:
    body = map_body(
        encoding=encoding, target="Fridge", top_k=4, options={"heatmap_encoding": heatmap_encoding}
    )
    response = client.post("/localize", json=body)
    assert response.status_code == 200, response.text
    out = LocalizeResponse.model_validate_json(response.content)
    assert isinstance(out.model, str) and out.model
    heat = decode_heatmap(out.heatmap)
    assert heat.shape == (12, 10)
    assert np.isfinite(heat).all() and heat.min() >= 0 and heat.max() <= 1 + 1e-3
    assert 0.0 <= out.uncertainty <= 1.0
    assert 1 <= len(out.top_k) <= 4
    scores = [c.score for c in out.top_k]
    assert scores == sorted(scores, reverse=True)
    assert all(0 <= c.x < 10 and 0 <= c.y < 12 for c in out.top_k)


def test_a_seen_target_is_found_where_it_was_seen(client: TestClient) -> None:
    out = LocalizeResponse.model_validate_json(
        client.post("/localize", json=map_body(target="Fridge")).content
    )
    assert (out.best.x, out.best.y) == (7, 3)


def test_map_shape_mismatch(client: TestClient) -> None:
    body = map_body()
    body["map"]["height"] = 13
    p = problem(client.post("/localize", json=body), 422, "map-shape-mismatch")
    assert "bits-b64 of 4x13x10 needs 65" in p.detail
    assert p.errors is not None and p.errors[0].loc == ["body", "map", "data"]


def test_list_map_with_an_out_of_range_value(client: TestClient) -> None:
    body = map_body(h=2, w=2, encoding="list")
    body["map"]["data"][1][0][1] = 3.0
    p = problem(client.post("/localize", json=body), 422, "map-shape-mismatch")
    assert "3.0 at index (1, 0, 1)" in p.detail


def test_nan_in_a_list_map(client: TestClient) -> None:
    body = map_body(h=2, w=2, encoding="list")
    text = json.dumps(body).replace("1.0", "NaN", 1)
    response = client.post(
        "/localize", content=text.encode(), headers={"content-type": "application/json"}
    )
    assert response.status_code == 422
    assert Problem.model_validate_json(response.content).type in {
        "map-shape-mismatch",
        "validation-error",
    }


@pytest.mark.parametrize(
    ("mutate", "loc"),
    [
        (
            lambda b: b["map"].update(categories=["obstacle", "explored", "Fridgee", "Mug"]),
            ["body", "map", "categories"],
        ),
        (
            lambda b: b["map"].update(categories=["obstacle", "obstacle", "Fridge", "Mug"]),
            ["body", "map", "categories"],
        ),
        (lambda b: b["map"].update(height=-3), ["body", "map", "height"]),
        (lambda b: b["map"].update(width=0), ["body", "map", "width"]),
        (lambda b: b["map"].update(height=2.5), ["body", "map", "height"]),
        (lambda b: b["map"].update(encoding="png"), ["body", "map", "encoding"]),
        (lambda b: b.update(target="Fridgee"), ["body", "target"]),
        (lambda b: b.update(text=""), ["body", "text"]),
        (lambda b: b.update(top_k=0), ["body", "top_k"]),
        (lambda b: b.update(agent={"x": 1, "y": 1, "heading": "NE"}), ["body", "agent", "heading"]),
    ],
)
def test_localize_validation_errors(
    client: TestClient, mutate: Callable[[dict[str, Any]], None], loc: list[str | int]
) -> None:
    body = map_body()
    mutate(body)
    p = problem(client.post("/localize", json=body), 422, "validation-error")
    assert p.errors is not None
    assert any(e.loc[: len(loc)] == loc for e in p.errors), p.errors


def test_agent_off_the_map(client: TestClient) -> None:
    body = map_body(agent={"x": 10, "y": 0})
    p = problem(client.post("/localize", json=body), 422, "validation-error")
    assert "outside the 10x12 map" in p.detail


def test_too_many_channels_is_413(small_limits: TestClient) -> None:
    grid = np.zeros((5, 2, 2), dtype=np.float32)
    m = encode_map(grid, ["obstacle", "explored", "agent", "visited", "Mug"])
    body = {"map": m.model_dump(mode="json"), "text": "Find the mug"}
    p = problem(small_limits.post("/localize", json=body), 413, "payload-too-large")
    assert "map.categories is 5; the limit is 4" in p.detail


def test_a_huge_declared_map_is_refused_before_decoding(client: TestClient) -> None:
    body = map_body(h=2, w=2)
    body["map"].update(height=100_000, width=100_000)
    problem(client.post("/localize", json=body), 413, "payload-too-large")


# --- other routes, 404/405 ------------------------------------------------------------


def test_health_probes(client: TestClient) -> None:
    assert client.get("/healthz").json()["status"] == "ok"
    ready = client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["status"] == "ready"


def test_unknown_route_and_wrong_method(client: TestClient) -> None:
    assert "/nowhere" in problem(client.get("/nowhere"), 404, "not-found").detail
    assert (
        "GET is not allowed" in problem(client.get("/complete"), 405, "method-not-allowed").detail
    )


def test_metrics_count_requests_backends_and_models(client: TestClient) -> None:
    completed = client.post("/complete", json=COMPLETE).json()
    localized = client.post("/localize", json=map_body(target="Fridge")).json()
    client.post("/complete", json={})
    text = client.get("/metrics").text
    assert 'thinkbot_http_requests_total{method="POST",route="/complete",status="200"} 1.0' in text
    assert 'thinkbot_http_requests_total{method="POST",route="/complete",status="422"} 1.0' in text
    assert f'thinkbot_completer_responses_total{{backend="{completed["backend"]}"}} 1.0' in text
    assert f'thinkbot_localizer_responses_total{{model="{localized["model"]}"}} 1.0' in text
    assert 'thinkbot_http_request_duration_seconds_count{route="/localize"} 1.0' in text


def test_metrics_are_per_app(make_client: MakeClient) -> None:
    first, second = make_client(Settings()), make_client(Settings())
    first.post("/complete", json=COMPLETE)
    assert 'route="/complete"' in first.get("/metrics").text
    assert 'route="/complete"' not in second.get("/metrics").text


# --- auth -----------------------------------------------------------------------------


def test_api_key_on(make_client: MakeClient) -> None:
    client = make_client(Settings(api_key="k-123"))
    p = problem(client.post("/complete", json=COMPLETE), 401, "unauthorized")
    assert "needs an API key" in p.detail
    wrong = client.post("/complete", json=COMPLETE, headers={"authorization": "Bearer k-124"})
    assert "not this service's API key" in problem(wrong, 401, "unauthorized").detail
    assert wrong.headers["www-authenticate"] == "Bearer"
    problem(client.post("/localize", json=map_body()), 401, "unauthorized")
    problem(client.get("/metrics"), 401, "unauthorized")
    problem(client.get("/nowhere"), 401, "unauthorized")  # no probing for routes either
    good = {"authorization": "Bearer k-123"}
    assert client.post("/complete", json=COMPLETE, headers=good).status_code == 200
    assert client.post("/localize", json=map_body(), headers=good).status_code == 200
    assert client.get("/metrics", headers=good).status_code == 200
    assert client.get("/healthz").status_code == 200
    assert client.get("/readyz").status_code == 200


def test_api_key_off(client: TestClient) -> None:
    assert client.post("/complete", json=COMPLETE).status_code == 200
    assert (
        client.post(
            "/complete", json=COMPLETE, headers={"authorization": "Bearer anything"}
        ).status_code
        == 200
    )


# --- settings -------------------------------------------------------------------------


def test_settings_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("THINKBOT_LLM__BASE_URL", "http://127.0.0.1:8080/v1")
    monkeypatch.setenv("THINKBOT_LLM__TIMEOUT_S", "3.5")
    monkeypatch.setenv("THINKBOT_LIMITS__MAX_MAP_HEIGHT", "64")
    monkeypatch.setenv("THINKBOT_COMPLETER__DEFAULT_BACKEND", "literal")
    monkeypatch.setenv("THINKBOT_API_KEY", "")
    settings = Settings()
    assert settings.llm.base_url == "http://127.0.0.1:8080/v1"
    assert settings.llm.timeout_s == 3.5
    assert settings.limits.max_map_height == 64
    assert settings.completer.default_backend.value == "literal"
    assert settings.api_key is None  # blank means unset


def test_bad_settings_fail_at_start_up(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("THINKBOT_LIMITS__MAX_BODY_BYTES", "-1")
    with pytest.raises(ValueError, match="max_body_bytes"):
        Settings()


@pytest.mark.parametrize("literal", ["NaN", "-Infinity", "1e400"])
def test_non_finite_map_sizes_are_a_422(client: TestClient, literal: str) -> None:
    # JSON itself has no NaN, but Python's parser (and many clients) accept these literals.
    text = json.dumps(map_body()).replace('"height": 12', f'"height": {literal}')
    assert literal in text
    response = client.post(
        "/localize", content=text.encode(), headers={"content-type": "application/json"}
    )
    p = problem(response, 422, "validation-error")
    assert p.errors is not None and any(e.loc[:3] == ["body", "map", "height"] for e in p.errors)


def test_typos_in_settings_are_reported() -> None:
    from thinkbot.service.settings import unknown_variables

    environ = {
        "THINKBOT_LIMIT__MAX_BODY_BYTES": "1",  # LIMIT, not LIMITS
        "THINKBOT_LLM__BASE_URL": "http://127.0.0.1:8080/v1",
        "THINKBOT_BASE_URL": "http://127.0.0.1:8000",  # the client's
        "PATH": "/usr/bin",
    }
    assert unknown_variables(environ) == ["THINKBOT_LIMIT__MAX_BODY_BYTES"]


def test_every_problem_slug_has_a_title_and_a_status() -> None:
    from typing import get_args

    from thinkbot.client.schema import ProblemType
    from thinkbot.service import errors

    slugs = set(get_args(ProblemType))
    assert slugs == set(errors._PROBLEMS)
    kinds = [cls.slug for cls in errors.ProblemError.__subclasses__()]
    assert len(kinds) == len(set(kinds)), "two exception classes share a slug"
    # A plain HTTP error is sent as the problem type of its status.
    for status, slug in errors._HTTP_SLUGS.items():
        assert errors._PROBLEMS[slug][0] == status, slug
