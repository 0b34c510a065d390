"""The client stays light: a robot stack installs it without torch, FastAPI or the sim."""

from __future__ import annotations

import json
import subprocess
import sys

import thinkbot.client

HEAVY = ("torch", "fastapi", "starlette", "uvicorn", "transformers", "gymnasium")
OURS = (
    "thinkbot.sim",
    "thinkbot.service",
    "thinkbot.models",
    "thinkbot.agent",
    "thinkbot.alfred",
    "thinkbot.lab",
    "thinkbot.cli",
)


def test_importing_the_client_pulls_nothing_heavy() -> None:
    code = (
        "import sys, json, thinkbot.client, thinkbot.client.maps; "
        "print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    loaded = json.loads(out)
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    ours = [m for m in loaded if ".".join(m.split(".")[:2]) in OURS]  # not cli~client
    assert heavy == [], f"thinkbot.client imports {heavy}"
    assert ours == [], f"thinkbot.client imports {ours}"


def test_public_names_are_exported_and_private_modules_are_private() -> None:
    for name in thinkbot.client.__all__:
        assert hasattr(thinkbot.client, name), name
    assert "ThinkBotClient" in thinkbot.client.__all__
    assert "decode_map" in thinkbot.client.__all__
    assert not any(n.startswith("_") for n in thinkbot.client.__all__)
