"""Request bodies, read straight from the bytes in one parse.

FastAPI's own body handling runs ``json.loads`` and then validates the Python objects.
Reading the bytes with ``model_validate_json`` skips the intermediate Python objects: for a
44 KB map it is about 20x faster (0.02 ms against 0.4 ms, measured here). The request
models' field types (``JsonInt``, ``JsonBool``, ``JsonFloat`` in client/schema.py) hold the
JSON types the OpenAPI states: a ``boolean`` is ``true``/``false``, an ``integer`` an
integral number, never a string. Errors are FastAPI's ``RequestValidationError``, so they
render as every other 422.
"""

from __future__ import annotations

from typing import Any, TypeVar

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

__all__ = ["json_body_doc", "read_body"]

_ModelT = TypeVar("_ModelT", bound=BaseModel)


async def read_body(request: Request, model: type[_ModelT]) -> _ModelT:
    """The body as ``model``; a 422 ``validation-error`` (with each field's ``loc`` under
    ``body``) when it is not valid JSON of that schema."""
    raw = await request.body()
    try:
        return model.model_validate_json(raw or b"null")
    except ValidationError as exc:
        errors = [{**e, "loc": ("body", *e.get("loc", ()))} for e in exc.errors()]
        raise RequestValidationError(errors) from None


def json_body_doc(model: type[BaseModel]) -> dict[str, Any]:
    """``openapi_extra`` for a route that reads ``model`` with ``read_body``: the request body
    as FastAPI would document it (the schema itself is added by ``create_app``)."""
    return {
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {"schema": {"$ref": f"#/components/schemas/{model.__name__}"}}
            },
        }
    }
