"""The thin HTTP layer: one route per endpoint, all logic in complete.py / localize.py."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from thinkbot import __version__
from thinkbot.client.schema import (
    CompleteRequest,
    CompleteResponse,
    HealthStatus,
    LocalizeRequest,
    LocalizeResponse,
)
from thinkbot.service.body import json_body_doc, read_body
from thinkbot.service.complete import run_complete
from thinkbot.service.deps import (
    RETRY_AFTER_S,
    CompleterDep,
    HolderDep,
    LimitsDep,
    LocalizerDep,
    MetricsDep,
    SettingsDep,
)
from thinkbot.service.errors import NotReady, problem_responses
from thinkbot.service.localize import run_localize
from thinkbot.service.localize_process import ProcessLocalizer
from thinkbot.service.metrics import CONTENT_TYPE_LATEST

__all__ = ["router"]

router = APIRouter()


def _json(model: BaseModel) -> Response:
    # pydantic-core writes the JSON bytes in one step; a returned Response also skips
    # FastAPI's re-validation and dict round trip of the response model.
    return Response(content=model.model_dump_json(), media_type="application/json")


@router.post(
    "/complete",
    response_model=CompleteResponse,
    summary="Complete a sparse instruction",
    description="A thought chain and the ordered sub-goals for the current step, including "
    "the ones the instruction leaves out (`recovered: true`). Side-effect free: safe to retry. "
    "503 `overloaded` (with `Retry-After`) when the completer's queue is full.",
    responses=problem_responses(400, 401, 413, 422, 500, 503, 504),
    openapi_extra=json_body_doc(CompleteRequest),
)
async def complete(
    raw: Request, completer: CompleterDep, settings: SettingsDep, metrics: MetricsDep
) -> Response:
    # Admitted by AdmissionMiddleware (the completer's gate) before the body was read.
    request = await read_body(raw, CompleteRequest)
    limits, deadline_s = settings.limits, settings.completer.deadline_s
    response = await run_complete(completer, request, limits, deadline_s)
    metrics.completer_responses.labels(backend=response.backend).inc()
    if response.fallback.used:
        metrics.completer_fallbacks.labels(backend=response.backend).inc()
    return _json(response)


@router.post(
    "/localize",
    response_model=LocalizeResponse,
    summary="Localize a sub-goal's object on a semantic map",
    description="A heatmap over the map's cells of where the object probably is, the best "
    "cell and the top-k cells (x = column, y = row, origin top-left). Side-effect free: "
    "safe to retry. 503 `overloaded` (with `Retry-After`) when the localizer's queue is full.",
    responses=problem_responses(400, 401, 413, 422, 500, 503),
    openapi_extra=json_body_doc(LocalizeRequest),
)
async def localize(
    raw: Request, localizer: LocalizerDep, limits: LimitsDep, metrics: MetricsDep
) -> Response:
    # Admitted by AdmissionMiddleware (the localizer's gate) before the body was read.
    request = await read_body(raw, LocalizeRequest)
    if isinstance(localizer, ProcessLocalizer):
        # Validated here (a 422 is answered here); checked, decoded and answered as
        # run_localize does, the network's forward in the localizer's own process.
        content, model = await localizer.localize_json(await raw.body(), request)
        metrics.localizer_responses.labels(model=model).inc()
        return Response(content=content, media_type="application/json")
    # CPU-bound (map decoding and the network): off the event loop.
    response = await run_in_threadpool(run_localize, localizer, request, limits)
    metrics.localizer_responses.labels(model=response.model).inc()
    return _json(response)


@router.get(
    "/healthz",
    response_model=HealthStatus,
    summary="Liveness",
    description="200 while the process can serve; 503 when loading the models failed (restart "
    "it). Never needs the API key.",
    responses=problem_responses(503),
)
async def healthz(holder: HolderDep) -> HealthStatus:
    if holder.error is not None:
        raise NotReady(f"model loading failed: {holder.error}")
    return HealthStatus(status="ok", version=__version__)


@router.get(
    "/readyz",
    response_model=HealthStatus,
    summary="Readiness",
    description="200 once both models are loaded, 503 until then. Never needs the API key.",
    responses=problem_responses(503),
)
async def readyz(holder: HolderDep) -> HealthStatus:
    if holder.models is None:
        if holder.error is not None:
            raise NotReady(f"model loading failed: {holder.error}")
        raise NotReady("the models are still loading", headers={"retry-after": RETRY_AFTER_S})
    return HealthStatus(status="ready", version=__version__)


@router.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    responses={
        200: {"content": {CONTENT_TYPE_LATEST.split(";")[0]: {"schema": {"type": "string"}}}},
        **problem_responses(401),
    },
)
async def metrics_route(metrics: MetricsDep) -> Response:
    return Response(content=metrics.render(), media_type=CONTENT_TYPE_LATEST)
