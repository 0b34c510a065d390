"""Typed accessors for what the app holds (``Annotated[..., Depends(...)]``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from thinkbot.models.completer import Completer
from thinkbot.models.localizer import Localizer
from thinkbot.service.backpressure import AdmissionGate
from thinkbot.service.errors import NotReady
from thinkbot.service.metrics import Metrics
from thinkbot.service.settings import Limits, Settings
from thinkbot.service.state import LoadedModels, ModelHolder

__all__ = [
    "CompleterDep",
    "Gates",
    "GatesDep",
    "HolderDep",
    "LimitsDep",
    "LocalizerDep",
    "MetricsDep",
    "ModelsDep",
    "SettingsDep",
]

# Clients that see 503 while models load may retry after this many seconds.
RETRY_AFTER_S = "2"


# The accessors are ``async def`` although none awaits: FastAPI runs a plain ``def``
# dependency in its thread pool, a hop to a worker thread and back for each one (four per
# /localize: models, localizer, limits, metrics). py-spy of the server at concurrency 1 showed
# them (anyio's run_sync); on a loaded 2-core machine every hop waits for a CPU. An async one
# is called on the event loop directly, and these only read app.state.


def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_settings(request: Request) -> Settings:
    return _settings(request)


async def get_limits(request: Request) -> Limits:
    return _settings(request).limits


async def get_metrics(request: Request) -> Metrics:
    metrics: Metrics = request.app.state.metrics
    return metrics


@dataclass(frozen=True)
class Gates:
    """The admission gates in front of the two models (service/backpressure.py)."""

    localize: AdmissionGate
    complete: AdmissionGate


async def get_gates(request: Request) -> Gates:
    gates: Gates = request.app.state.gates
    return gates


def _holder(request: Request) -> ModelHolder:
    holder: ModelHolder = request.app.state.models
    return holder


async def get_holder(request: Request) -> ModelHolder:
    return _holder(request)


async def get_models(request: Request) -> LoadedModels:
    holder = _holder(request)
    if holder.models is None:
        if holder.error is not None:
            raise NotReady(f"model loading failed: {holder.error}")
        raise NotReady("the models are still loading", headers={"retry-after": RETRY_AFTER_S})
    return holder.models


async def get_completer(models: Annotated[LoadedModels, Depends(get_models)]) -> Completer:
    return models.completer


async def get_localizer(models: Annotated[LoadedModels, Depends(get_models)]) -> Localizer:
    return models.localizer


SettingsDep = Annotated[Settings, Depends(get_settings)]
LimitsDep = Annotated[Limits, Depends(get_limits)]
MetricsDep = Annotated[Metrics, Depends(get_metrics)]
GatesDep = Annotated[Gates, Depends(get_gates)]
HolderDep = Annotated[ModelHolder, Depends(get_holder)]
ModelsDep = Annotated[LoadedModels, Depends(get_models)]
CompleterDep = Annotated[Completer, Depends(get_completer)]
LocalizerDep = Annotated[Localizer, Depends(get_localizer)]
