"""The OpenAPI document is the contract: a committed snapshot (its diff is the review
point of any contract change) and schemathesis against it with zero 5xx.

Regenerate the snapshot after an intended change:
    THINKBOT_UPDATE_SNAPSHOTS=1 .venv/bin/python -m pytest tests/test_service_openapi.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
)

from thinkbot.service import Settings, create_app

SNAPSHOT = Path(__file__).parent / "snapshots" / "openapi.json"
UPDATE_SNAPSHOTS = os.environ.get("THINKBOT_UPDATE_SNAPSHOTS") == "1"


def _document() -> dict[str, Any]:
    document: dict[str, Any] = create_app(Settings()).openapi()
    return document


def test_openapi_matches_the_snapshot() -> None:
    current = json.dumps(_document(), indent=2, sort_keys=True) + "\n"
    if UPDATE_SNAPSHOTS or not SNAPSHOT.exists():
        SNAPSHOT.write_text(current)
        if not UPDATE_SNAPSHOTS:
            pytest.fail(f"wrote a new snapshot {SNAPSHOT}; commit it")
    assert current == SNAPSHOT.read_text(), (
        "the OpenAPI document changed; review the diff and regenerate with "
        "THINKBOT_UPDATE_SNAPSHOTS=1 pytest tests/test_service_openapi.py"
    )


def test_every_route_documents_its_problems() -> None:
    paths = _document()["paths"]
    assert set(paths) == {"/complete", "/localize", "/healthz", "/readyz", "/metrics"}
    for route in ("/complete", "/localize"):
        responses = paths[route]["post"]["responses"]
        assert {"200", "401", "413", "422", "500", "503"} <= set(responses)
        for status in ("401", "413", "422", "500", "503"):
            content = responses[status]["content"]
            assert list(content) == ["application/problem+json"]
            assert content["application/problem+json"]["schema"]["$ref"].endswith("/Problem")
    assert "security" not in paths["/healthz"]["get"]
    assert {"bearer": []} in paths["/complete"]["post"]["security"]


schema = schemathesis.openapi.from_dict(_document())


@pytest.mark.slow
@schema.parametrize()
@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_no_input_makes_the_service_fail(case: Any, live_server: str) -> None:
    options = case.body.get("options") if isinstance(case.body, dict) else None
    if isinstance(options, dict) and options.get("backend") == "local":
        # The in-process LLM takes up to its 30 s deadline per call on a CI core; its own
        # tests cover it. Here it would only make the run slow, not find a 5xx.
        options["backend"] = "knowledge"
    case.call_and_validate(
        base_url=live_server,
        checks=[not_a_server_error, response_schema_conformance, content_type_conformance],
    )
