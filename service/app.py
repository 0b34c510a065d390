"""``create_app(settings)``: the FastAPI application, with no module-level state."""

from __future__ import annotations

import asyncio
import contextlib
import sys
from collections.abc import AsyncIterator
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi_offline import FastAPIOffline

from thinkbot import __version__
from thinkbot.client.schema import CompleteRequest, LocalizeRequest
from thinkbot.models.completer import Completer
from thinkbot.models.localizer import Localizer
from thinkbot.service.backpressure import AdmissionGate
from thinkbot.service.deps import Gates
from thinkbot.service.errors import PROBLEM_MEDIA_TYPE, install_error_handlers
from thinkbot.service.metrics import Metrics
from thinkbot.service.middleware import (
    AdmissionMiddleware,
    ApiKeyMiddleware,
    BodyLimitMiddleware,
    RequestContextMiddleware,
)
from thinkbot.service.routes import router
from thinkbot.service.settings import Limits, Settings
from thinkbot.service.state import ModelHolder

__all__ = ["create_app"]

_DESCRIPTION = """\
ThinkBot plans for embodied agents that follow sparse human instructions: `POST /complete`
recovers the missing sub-goals with a thought chain, `POST /localize` predicts where an
unseen object is on a top-down semantic map. Coordinates: x = column, y = row, origin
top-left. Every non-2xx answer is RFC 9457 `application/problem+json` with a stable `type`
slug and the `request_id` (also sent as `x-request-id`); unknown routes answer 404
`not-found` and wrong methods 405 `method-not-allowed`.
"""


def _problem_media_type(operation: dict[str, Any]) -> None:
    """Error responses are served as application/problem+json; say so in the document
    (FastAPI files a response ``model`` under application/json)."""
    for status, response in operation.get("responses", {}).items():
        content = response.get("content", {})
        if int(status) >= 400 and "application/json" in content:
            response["content"] = {PROBLEM_MEDIA_TYPE: content["application/json"]}


def _add_body_schemas(schemas: dict[str, Any], limits: Limits) -> None:
    """The request models the routes read themselves (service/body.py), with the models
    they refer to, as FastAPI would have listed them, and this server's limits stated
    in them (so a schema-valid request is within the limits; past one is a 413)."""
    for model in (CompleteRequest, LocalizeRequest):
        doc = model.model_json_schema(ref_template="#/components/schemas/{model}")
        for name, sub in doc.pop("$defs", {}).items():
            schemas.setdefault(name, sub)
        schemas[model.__name__] = doc
    for (schema, field), bound in _limit_bounds(limits).items():
        prop = schemas[schema]["properties"][field]
        for part in prop.get("anyOf", [prop]):  # an optional field: bound its non-null arm
            if part.get("type") == "string":
                part["maxLength"] = bound
            elif part.get("type") == "integer":
                part["maximum"] = bound
            elif part.get("type") == "array":
                part["maxItems"] = bound
                if part.get("items", {}).get("type") == "string":
                    part["items"]["maxLength"] = limits.max_text_chars


def _limit_bounds(limits: Limits) -> dict[tuple[str, str], int]:
    """Which schema property each limit bounds (a string's length, a number, a list's size)."""
    text, items = limits.max_text_chars, limits.max_list_items
    return {
        ("SemanticMap", "height"): limits.max_map_height,
        ("SemanticMap", "width"): limits.max_map_width,
        ("SemanticMap", "categories"): limits.max_map_channels,
        ("LocalizeRequest", "text"): text,
        ("LocalizeRequest", "instruction"): text,
        ("CompleteRequest", "task"): text,
        ("CompleteRequest", "instructions"): items,
        ("CompleteRequest", "completed"): items,
        ("CompleteRequest", "observed"): items,
        ("CompleteRequest", "not_found"): items,
        ("SubGoal", "text"): text,
    }


def create_app(
    settings: Settings | None = None,
    *,
    completer: Completer | None = None,
    localizer: Localizer | None = None,
) -> FastAPI:
    """The service. ``completer`` / ``localizer`` replace the built models, for fault
    injection in tests only; by default both come from the models' factories."""
    settings = settings if settings is not None else Settings()
    holder = ModelHolder(completer=completer, localizer=localizer)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # Process-wide, so set when the server starts, not when an app object is made.
        sys.setswitchinterval(settings.gil_switch_interval_ms / 1000.0)
        loading = asyncio.create_task(holder.load(settings), name="thinkbot-load-models")
        if settings.load_before_serving:
            # uvicorn accepts connections only after the lifespan starts up, so a replica
            # that shares its socket joins once it can answer (a restarted one included);
            # alone, the service listens at once and says 503 not-ready while it loads.
            await asyncio.shield(loading)
        try:
            yield
        finally:
            # A thread that is building a model cannot be interrupted; wait for it so
            # that whatever it built gets closed.
            await asyncio.shield(loading)
            await holder.close()

    # /docs with Swagger UI served from the fastapi-offline package's own copy (under
    # /static-offline-docs), not a CDN, so it renders on an offline robot. No /redoc: the
    # bundled ReDoc still fetches its logo from its maker's CDN (seen in Chromium).
    app = FastAPIOffline(
        redoc_url=None,
        title="ThinkBot planning service",
        version=__version__,
        description=_DESCRIPTION,
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.metrics = Metrics()
    app.state.models = holder
    bp, shed = settings.backpressure, app.state.metrics.shed
    app.state.gates = Gates(
        localize=AdmissionGate(
            "localizer", bp.localize_max_wait_ms, bp.localize_max_queue,
            on_shed=shed.labels(gate="localizer").inc,
        ),
        complete=AdmissionGate(
            "completer", bp.complete_max_wait_ms, bp.complete_max_queue,
            on_shed=shed.labels(gate="completer").inc,
        ),
    )  # fmt: skip
    app.include_router(router)
    install_error_handlers(app)

    key = settings.api_key.get_secret_value() if settings.api_key is not None else None
    # Added inner to outer: the request context wraps everything, so even a 401, 503
    # overloaded or 413 from the others carries an x-request-id and is counted; the key is
    # checked before admission, and admission before the body is read.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.limits.max_body_bytes)
    gates = app.state.gates
    app.add_middleware(
        AdmissionMiddleware, gates={"/localize": gates.localize, "/complete": gates.complete}
    )
    app.add_middleware(ApiKeyMiddleware, api_key=key)
    paths = frozenset(getattr(r, "path", "") for r in app.routes)
    app.add_middleware(RequestContextMiddleware, metrics=app.state.metrics, known_paths=paths)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
            )
            components = schema.setdefault("components", {})
            _add_body_schemas(components.setdefault("schemas", {}), settings.limits)
            components["securitySchemes"] = {
                "bearer": {
                    "type": "http",
                    "scheme": "bearer",
                    "description": "Needed only when the service sets THINKBOT_API_KEY.",
                }
            }
            for path, ops in schema.get("paths", {}).items():
                for op in ops.values():
                    _problem_media_type(op)
                    # Optional by design: the document is the same whether or not a key is set.
                    if path not in ApiKeyMiddleware.OPEN_PATHS:
                        op["security"] = [{}, {"bearer": []}]
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app
