"""The real client against the real app: in process (TestClient, ASGI transport) and over
a real socket to ``thinkbot serve`` on 127.0.0.1."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterator

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from thinkbot.client import (
    APIConnectionError,
    AsyncThinkBotClient,
    AuthenticationError,
    CompleteRequest,
    LocalizeRequest,
    MapEncoding,
    ObjectClass,
    ObservedObject,
    PayloadTooLargeError,
    RetryPolicy,
    ThinkBotClient,
    UnprocessableEntityError,
    decode_heatmap,
    encode_map,
)
from thinkbot.service import Limits, Settings, create_app

MakeClient = Callable[..., TestClient]
NO_RETRY = RetryPolicy(max_retries=0)


def _requests(
    encoding: MapEncoding = MapEncoding.BITS_B64,
) -> tuple[CompleteRequest, LocalizeRequest]:
    complete = CompleteRequest(
        task="Put a chilled mug on the dining table.",
        instructions=["Take the mug from the counter."],
        observed=[ObservedObject(object=ObjectClass.Mug, x=4, y=2)],
    )
    grid = np.zeros((3, 8, 9), dtype=np.float32)
    grid[0, 7, :] = 1
    grid[2, 2, 4] = 1  # the Mug at x=4, y=2
    semantic_map = encode_map(grid, ["obstacle", "explored", "Mug"], encoding)
    localize = LocalizeRequest(map=semantic_map, text="Pick up the mug", target=ObjectClass.Mug)
    return complete, localize


def test_sync_client_in_process(make_client: MakeClient) -> None:
    http = make_client(Settings())
    complete, localize = _requests()
    with ThinkBotClient(http_client=http, retry=NO_RETRY) as client:
        assert client.healthz().status == "ok"
        assert client.readyz().status == "ready"
        completion = client.complete(complete)
        assert completion.backend
        located = client.localize(localize)
        assert (located.best.x, located.best.y) == (4, 2)
        assert decode_heatmap(located.heatmap).shape == (8, 9)
        bad = localize.model_copy(update={"map": localize.map.model_copy(update={"width": 10})})
        with pytest.raises(UnprocessableEntityError) as info:
            client.localize(bad)
        assert info.value.problem is not None
        assert info.value.problem.type == "map-shape-mismatch"
        assert info.value.request_id


def test_sync_client_auth_and_limits(make_client: MakeClient) -> None:
    http = make_client(Settings(api_key="k", limits=Limits(max_map_height=4)))
    complete, localize = _requests()
    with pytest.raises(AuthenticationError):
        ThinkBotClient(http_client=http, api_key="", retry=NO_RETRY).complete(complete)
    client = ThinkBotClient(http_client=http, api_key="k", retry=NO_RETRY)
    assert client.complete(complete).backend
    with pytest.raises(PayloadTooLargeError, match=r"map\.height is 8; the limit is 4"):
        client.localize(localize)


async def test_async_client_over_the_asgi_transport() -> None:
    app = create_app(Settings())
    complete, localize = _requests(MapEncoding.UINT8_B64)
    # httpx's ASGITransport does not run the lifespan: run it here, as a server would.
    async with (
        app.router.lifespan_context(app),
        AsyncThinkBotClient(
            "http://127.0.0.1", transport=httpx.ASGITransport(app=app), retry=NO_RETRY
        ) as client,
    ):
        deadline = time.monotonic() + 60
        while True:
            try:
                await client.readyz()
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.05)
        completion = await client.complete(complete)
        assert completion.backend
        located = await client.localize(localize)
        assert (located.best.x, located.best.y) == (4, 2)


def test_sync_client_against_thinkbot_serve(live_server: str) -> None:
    complete, localize = _requests(MapEncoding.LIST)
    with ThinkBotClient(live_server, retry=NO_RETRY) as client:
        assert client.readyz().status == "ready"
        assert client.complete(complete).backend
        located = client.localize(localize)
        assert (located.best.x, located.best.y) == (4, 2)


async def test_async_client_against_thinkbot_serve(live_server: str) -> None:
    complete, localize = _requests()
    async with AsyncThinkBotClient(live_server, retry=NO_RETRY) as client:
        assert (await client.complete(complete)).backend
        assert (await client.localize(localize)).model


def test_serve_survives_bad_input_and_limits(live_server: str) -> None:
    def chunks() -> Iterator[bytes]:
        yield b'{"task": "'
        for _ in range(20):
            yield b"x" * (1024 * 1024)  # 20 MiB streamed without content-length
        yield b'"}'

    with httpx.Client(base_url=live_server, timeout=30) as http:
        too_big = http.post(
            "/complete", content=chunks(), headers={"content-type": "application/json"}
        )
        assert too_big.status_code == 413
        assert too_big.json()["type"] == "payload-too-large"
        assert (
            http.post(
                "/complete", content=b"\xff\xfe", headers={"content-type": "application/json"}
            ).status_code
            == 422
        )
        assert http.post("/localize", json={"map": {"height": "NaN"}}).status_code == 422
        assert http.get("/nope").json()["type"] == "not-found"
        assert http.get("/healthz").status_code == 200
        assert http.post("/complete", json={"task": "Chill a mug."}).status_code == 200


def test_connection_refused_is_wrapped() -> None:
    from tests.conftest import free_port

    client = ThinkBotClient(
        f"http://127.0.0.1:{free_port()}",
        retry=RetryPolicy(max_retries=1, backoff_base_s=0.001),
    )
    with pytest.raises(APIConnectionError, match="could not reach"):
        client.healthz()


def test_a_callers_request_id_reaches_the_problem(make_client: MakeClient) -> None:
    http = make_client(Settings())
    _, localize = _requests()
    bad = localize.model_copy(update={"map": localize.map.model_copy(update={"height": 9})})
    with pytest.raises(UnprocessableEntityError) as info:
        ThinkBotClient(http_client=http, retry=NO_RETRY).localize(bad, request_id="ep3-step17")
    assert info.value.request_id == "ep3-step17"
