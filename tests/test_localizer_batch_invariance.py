"""Batch invariance on the shipped weights (issue 14): a map's heatmap from a stacked forward
is bit for bit the one it gets alone, whatever else is in the stack, so the localizer child
may take every waiting request into one forward and each answer stays the same bytes.

Before the fix, the compiled forward's batches of 2-16 gave a 64x64 map bits up to 5.7e-6
away from batch 1 (oneDNN's 3x3 kernels at 16x16 and the small-M linears choose by batch
size; a longer padded text changed the attention), so these tests fail on it."""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from thinkbot.client.maps import encode_map
from thinkbot.client.schema import LocalizeRequest, ObjectClass
from thinkbot.models.localizer.factory import SHIPPED_WEIGHTS
from thinkbot.models.localizer.fused_forward import compiled_fused_forward
from thinkbot.models.localizer.inference import NetworkLocalizer
from thinkbot.models.localizer.network import LocalizerNet, load_model
from thinkbot.models.localizer.text import TextEncoder, pad_text

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from bench_localizer import synthetic_map  # the bench's map, not a copy

# One torch thread, the service's setting (the bench measures the same), restored after: a
# count left at 1 changed the bits of later tests that compare with a child at torch's default.
pytestmark = pytest.mark.usefixtures("one_torch_thread")

TEXTS = [
    "pick up the mug",
    "open the fridge",
    "put the washed apple into the small white bowl on the counter",
    "go to the sink",
    "take the knife",
]


@pytest.fixture(scope="module")
def encoder() -> TextEncoder:
    return TextEncoder()


@pytest.fixture(scope="module", params=["full", "no-graph"])
def net(request: pytest.FixtureRequest) -> LocalizerNet:
    return load_model(SHIPPED_WEIGHTS / request.param).eval()


def _maps(net: LocalizerNet, h: int, w: int, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(h * 1000 + w)
    side = max(h, w)
    return [synthetic_map(net.config.channels, side, rng)[:, :h, :w].copy() for _ in range(n)]


@pytest.mark.parametrize(("h", "w"), [(64, 64), (40, 40), (37, 53), (96, 96)])
def test_every_map_of_a_stack_gets_the_bits_it_gets_alone(
    net: LocalizerNet, encoder: TextEncoder, h: int, w: int
) -> None:
    forward = compiled_fused_forward(net)
    assert forward is not None
    maps = _maps(net, h, w, 16)
    feats = encoder.encode([TEXTS[i % len(TEXTS)] for i in range(16)])  # lengths 4 to 14
    channels = len(net.config.channels)
    targets = [-1 if i % 3 == 0 else 4 + (7 * i) % (channels - 4) for i in range(16)]
    with torch.inference_mode():
        alone = []
        for i in range(16):
            text, mask = pad_text([feats[i]])
            grid = torch.from_numpy(maps[i])[None]
            alone.append(forward(grid, text, mask, torch.tensor([targets[i]]))[0])
        for b in (2, 3, 5, 16):
            for first in sorted({0, 16 - b}):  # each map at the head and at the tail of a stack
                idx = range(first, first + b)
                text, mask = pad_text([feats[i] for i in idx])
                grid = torch.from_numpy(np.stack([maps[i] for i in idx]))
                out = forward(grid, text, mask, torch.tensor([targets[i] for i in idx]))
                for j, i in enumerate(idx):
                    diff = float((out[j] - alone[i]).abs().max())
                    assert torch.equal(out[j], alone[i]), f"batch {b}, map {i}: off by {diff}"


def _request(grid: np.ndarray, channels: list[str], text: str, target: str) -> LocalizeRequest:
    keep = [i for i, _ in enumerate(channels) if i < 4 or grid[i].any()]  # what a robot sends
    encoded = encode_map(grid[keep], [channels[i] for i in keep], encoding="bits-b64")
    return LocalizeRequest(map=encoded, text=text, target=ObjectClass(target), top_k=20)


def _answer(response: Any) -> str:
    return str(response.model_dump_json(include={"heatmap", "best", "top_k", "uncertainty"}))


def test_localize_many_answers_each_request_as_it_is_answered_alone(
    net: LocalizerNet, encoder: TextEncoder
) -> None:
    loc = NetworkLocalizer(net, encoder, max_batch=16)
    channels = net.config.channels
    maps = _maps(net, 64, 64, 6) + _maps(net, 20, 20, 2)  # 20x20: the module forward, alone
    classes = ["Fridge", "Mug", "Apple", "CounterTop", "Bowl", "Cabinet", "Sink", "Knife"]
    requests = [
        _request(m, channels, TEXTS[i % len(TEXTS)], classes[i]) for i, m in enumerate(maps)
    ]
    grids = [
        np.stack([m[channels.index(c)] for c in r.map.categories])
        for m, r in zip(maps, requests, strict=True)
    ]
    try:
        alone = [_answer(loc.localize(r, g)) for r, g in zip(requests, grids, strict=True)]
        before = loc.batches_run
        many = loc.localize_many(requests, grids)
        assert loc.batches_run - before == 3  # the six 64x64 maps stacked, the two small alone
        assert [_answer(a) for a in many] == alone
        # Another order, another company: the same answers.
        order = [7, 3, 0, 5, 1]
        again = loc.localize_many([requests[i] for i in order], [grids[i] for i in order])
        assert [_answer(a) for a in again] == [alone[i] for i in order]
    finally:
        loc.close()


def test_the_localizer_child_stacks_waiting_requests_into_the_same_answers() -> None:
    from thinkbot.models.localizer.base import LocalizerConfig
    from thinkbot.service.localize_process import ProcessLocalizer
    from thinkbot.service.settings import Limits

    net = load_model(SHIPPED_WEIGHTS / "full")
    channels = net.config.channels
    maps = _maps(net, 64, 64, 4)
    bodies = [
        _request(m, channels, TEXTS[i], ["Fridge", "Mug", "Apple", "Bowl"][i])
        .model_dump_json(exclude_unset=True)
        .encode()
        for i, m in enumerate(maps)
    ]

    def strip(raw: bytes) -> dict[str, Any]:
        answer: dict[str, Any] = json.loads(raw)
        answer.pop("latency_ms")
        return answer

    async def run() -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]], int]:
        pool = ProcessLocalizer(LocalizerConfig(threads=1), Limits())
        await pool.start()
        try:
            alone = [strip((await pool.localize_json(b))[0]) for b in bodies]
            rounds = []
            for _ in range(3):  # sixteen at once: the child finds them waiting in its pipe
                sent = [bodies[i % 4] for i in range(16)]
                got = await asyncio.gather(*(pool.localize_json(b) for b in sent))
                rounds.append([strip(raw) for raw, _ in got])
            return alone, rounds, pool.children[0].largest_stack
        finally:
            await pool.aclose()

    alone, rounds, largest = asyncio.run(run())
    assert largest > 1  # the child did stack them
    for answers in rounds:
        assert answers == [alone[i % 4] for i in range(16)]
