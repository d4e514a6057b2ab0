"""Big request and response bodies, kept off the event loop.

FastAPI parses a declared body model and encodes a returned value in the event loop; for a
20,000-position import or a 10,000-position list that is tens to hundreds of milliseconds
during which no state frame goes out and no E-stop is answered. These helpers read a body
with a size cap (413 before reading past it), validate it in a worker thread, and render big
JSON answers in a worker thread, in chunks (the C JSON encoder keeps the GIL for one call).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, TypeVar

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import BaseModel, ValidationError
from starlette.concurrency import run_in_threadpool

from .errors import Refusal

M = TypeVar("M", bound=BaseModel)
CHUNK = 200  # list items per json.dumps call (each keeps the GIL throughout)


def too_large(what: str, max_bytes: int) -> Refusal:
    return Refusal(
        "too_large",
        f"the {what} body is larger than {max_bytes} bytes ({max_bytes / 2**20:g} MiB); "
        "split it into smaller requests",
        allowed={"max_bytes": max_bytes},
        status=413,
    )


async def read_capped(request: Request, max_bytes: int, what: str) -> bytes:
    """The raw body; 413 from the Content-Length alone, or as soon as the stream passes it."""
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > max_bytes:
        raise too_large(what, max_bytes)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > max_bytes:
            raise too_large(what, max_bytes)
        chunks.append(chunk)
    return b"".join(chunks)


async def parse_body(request: Request, model: type[M], max_bytes: int, what: str) -> M:
    """Read (capped) and validate a JSON body against ``model`` in a worker thread; errors
    are the API's usual 422."""
    raw = await read_capped(request, max_bytes, what)

    def parse() -> M:
        return model.model_validate_json(raw or b"{}")

    try:
        return await run_in_threadpool(parse)
    except ValidationError as exc:
        errors = [{**e, "loc": ("body", *e.get("loc", ()))} for e in exc.errors(include_url=False)]
        raise RequestValidationError(errors) from None


def body_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``openapi_extra`` for a route that reads its body itself: the schema still shows
    (nested models inlined, since ``#/$defs`` does not resolve inside an OpenAPI document)."""
    schema = model.model_json_schema()
    defs = schema.pop("$defs", {})

    def inline(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/"):
                return inline(defs[ref.removeprefix("#/$defs/")])
            return {k: inline(v) for k, v in node.items()}
        if isinstance(node, list):
            return [inline(v) for v in node]
        return node

    return {
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": inline(schema)}},
        }
    }


def dumps(value: Any) -> str:
    """``json.dumps`` that encodes long lists a chunk at a time (lets other threads run)."""
    if isinstance(value, list) and len(value) > CHUNK:
        parts = [json.dumps(value[i : i + CHUNK])[1:-1] for i in range(0, len(value), CHUNK)]
        return "[" + ",".join(p for p in parts if p) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{json.dumps(str(k))}:{dumps(v)}" for k, v in value.items()) + "}"
    return json.dumps(value)


async def json_off_loop(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Response:
    """Run ``fn`` in a worker thread and render its result there as a JSON response."""

    def work() -> bytes:
        return dumps(fn(*args, **kwargs)).encode()

    return Response(await run_in_threadpool(work), media_type="application/json")
