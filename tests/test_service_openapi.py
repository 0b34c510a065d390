"""The OpenAPI document is the contract: a committed snapshot (its diff is the review
point of any contract change) and schemathesis against it with every check it has, at
least 1,000 cases, zero failures.

Regenerate the snapshot after an intended change:
    THINKBOT_UPDATE_SNAPSHOTS=1 .venv/bin/python -m pytest tests/test_service_openapi.py
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import checks
from schemathesis.config import SchemathesisConfig

from tests.conftest import SERVE_ARGS, serve_process
from thinkbot.client.maps import encode_map
from thinkbot.models.localizer.factory import default_priors_path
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
        assert {"200", "400", "401", "413", "422", "500", "503"} <= set(responses)
        for status in ("400", "401", "413", "422", "500", "503"):
            content = responses[status]["content"]
            assert list(content) == ["application/problem+json"]
            assert content["application/problem+json"]["schema"]["$ref"].endswith("/Problem")
    assert "security" not in paths["/healthz"]["get"]
    assert {"bearer": []} in paths["/complete"]["post"]["security"]


# Every check schemathesis has (what `schemathesis run --checks all` runs), in both
# generation modes: schema-valid requests must be answered 2xx, schema-invalid ones 4xx, and
# every answer must match its documented status, media type, headers and schema.
ALL_CHECKS = [
    checks.not_a_server_error,
    checks.status_code_conformance,
    checks.content_type_conformance,
    checks.response_headers_conformance,
    checks.response_schema_conformance,
    checks.negative_data_rejection,
    checks.positive_data_acceptance,
    checks.missing_required_header,
    checks.unsupported_method,
    checks.allow_header_conformance,
    checks.use_after_free,
    checks.ensure_resource_availability,
    checks.ignored_auth,
]
# Per operation and generation phase (schemathesis adds its coverage phase's boundary cases);
# the two POST routes carry the 1,000 (the GET routes have few distinct cases).
EXAMPLES = 80
MIN_CASES = 1000
_cases: list[str] = []

schema = schemathesis.openapi.from_dict(
    _document(),
    config=SchemathesisConfig.from_dict(
        {
            "checks": {
                # schemathesis' own list plus 413: a body past a stated limit is refused as
                # 413 Payload Too Large, which is a rejection too.
                "negative_data_rejection": {
                    "expected-statuses": [
                        *["400", "401", "403", "404", "405", "406", "409", "413", "415", "422"],
                        *["428", "429", "5xx"],
                    ],
                }
            }
        }
    ),
)


def make_consistent(body: dict[str, Any]) -> None:
    """Meets, in a schema-valid body, the rules that relate fields to each other, which JSON
    Schema cannot state (the routes' descriptions state them): map ``data`` of the declared
    shape, the agent inside the map, ``current_step`` inside ``instructions``, and a target
    for the baselines that need one. Values the generator chose for each field alone stay."""
    semantic_map = body.get("map")
    if isinstance(semantic_map, dict):
        # int(): JSON Schema's integers include 7.0, which the generator sends too.
        c = len(semantic_map["categories"])
        h, w = int(semantic_map["height"]), int(semantic_map["width"])
        rng = np.random.default_rng(c * 7919 + h * 31 + w)
        grid = (rng.random((c, h, w)) > 0.8).astype(np.float32)
        encoding = semantic_map.get("encoding", "bits-b64")
        semantic_map["data"] = encode_map(grid, semantic_map["categories"], encoding).data
        agent = body.get("agent")
        if isinstance(agent, dict):
            agent["x"], agent["y"] = min(int(agent["x"]), w - 1), min(int(agent["y"]), h - 1)
        model = (body.get("options") or {}).get("model")
        if model in ("colocation", "observed-mask") and body.get("target") is None:
            body["target"] = "Fridge"
    if body.get("instructions"):
        last = len(body["instructions"]) - 1
        body["current_step"] = min(int(body.get("current_step", 0)), last)


HAS_PRIORS = default_priors_path().is_file()


@pytest.fixture(scope="module")
def contract_server() -> Iterator[str]:
    """``thinkbot serve`` with one torch thread: the cases come one at a time, and on a
    shared 2-core machine a second thread mostly waits for the first (measured: the run
    took several times longer with torch's default of one thread per core)."""
    with serve_process(SERVE_ARGS, {"THINKBOT_LOCALIZER__THREADS": "1"}) as base_url:
        yield base_url


@pytest.mark.slow
@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,  # the same cases on every run: a failure reproduces
    database=None,
)
def test_the_contract_holds_under_all_checks(case: Any, contract_server: str) -> None:
    body = case.body if isinstance(case.body, dict) else None
    if body is not None:
        options = body.get("options")
        if isinstance(options, dict) and options.get("backend") == "local":
            # The in-process LLM takes up to its 30 s deadline per call on a CI core; its own
            # tests cover it. Here it would only make the run slow, not find a fault.
            options["backend"] = "knowledge"
        if isinstance(options, dict) and options.get("model") == "colocation" and not HAS_PRIORS:
            # Without Prompter's priors (a clone with nothing beside it) the colocation
            # baseline is a documented 503 model-unavailable, which not_a_server_error counts
            # as a fault; ask the shipped model instead. With the priors, colocation is tested.
            options["model"] = "full"
        if case.meta is not None and case.meta.generation.mode.is_positive:
            make_consistent(body)
    _cases.append(case.operation.label)
    case.call_and_validate(base_url=contract_server, checks=ALL_CHECKS)


@pytest.mark.slow
def test_the_contract_run_covered_enough_cases() -> None:
    """Runs after the parametrized test above (file order): at least MIN_CASES were sent."""
    if not _cases:
        pytest.skip("the schemathesis test was deselected")
    assert len(_cases) >= MIN_CASES, {op: _cases.count(op) for op in set(_cases)}
