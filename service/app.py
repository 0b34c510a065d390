"""``create_app(settings)``: the FastAPI application, with no module-level state."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from thinkbot import __version__
from thinkbot.models.completer import Completer
from thinkbot.models.localizer import Localizer
from thinkbot.service.errors import PROBLEM_MEDIA_TYPE, install_error_handlers
from thinkbot.service.metrics import Metrics
from thinkbot.service.middleware import (
    ApiKeyMiddleware,
    BodyLimitMiddleware,
    RequestContextMiddleware,
)
from thinkbot.service.routes import router
from thinkbot.service.settings import Settings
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
        loading = asyncio.create_task(holder.load(settings), name="thinkbot-load-models")
        try:
            yield
        finally:
            # A thread that is building a model cannot be interrupted; wait for it so
            # that whatever it built gets closed.
            await asyncio.shield(loading)
            await holder.close()

    app = FastAPI(
        title="ThinkBot planning service",
        version=__version__,
        description=_DESCRIPTION,
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.metrics = Metrics()
    app.state.models = holder
    app.include_router(router)
    install_error_handlers(app)

    key = settings.api_key.get_secret_value() if settings.api_key is not None else None
    # Added inner to outer: the request context wraps everything, so even a 401 or 413
    # from the other two carries an x-request-id and is counted.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.limits.max_body_bytes)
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
            schema.setdefault("components", {})["securitySchemes"] = {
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
