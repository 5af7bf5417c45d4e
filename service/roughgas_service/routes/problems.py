"""Error bodies: every error the API answers is ``{"detail": [problem, ...]}`` with a problem
``{"field", "loc", "msg", "type", "allowed"}`` (409 excepted: its detail is one sentence).

One source per kind of error: an ``InputError`` raised anywhere (models, theory, binding, the
routes' 404s) is its own problem (``InputError.problem``); pydantic's own validation errors are
converted by ``problem_of``.  What is allowed, when the error does not say it, is looked up in
the tables derived from the fields' declarations (models.ALLOWED for the body,
models.QUERY_ALLOWED for query strings and path parameters).  A request body over ROUGHGAS_MAX_REQUEST_BYTES is refused with 413 by
``BodyLimit``.  Responses are JSON that never fails on inf or NaN (``SafeJSONResponse``).
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np
from fastapi import Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..errors import InputError
from ..models import ALLOWED, QUERY_ALLOWED, json_float

#: where pydantic's loc says a value came from
_PLACES = ("body", "query", "path")
BODY_ALLOWED = "a JSON object with the fields of the schema at /docs"
UNKNOWN_ALLOWED = "no such field; see the schema at /docs"


# ------------------------------------------------------------------------- JSON
def _sanitize(obj: Any) -> Any:
    if isinstance(obj, float):
        return json_float(obj)
    if isinstance(obj, dict):
        return {k: _sanitize(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_sanitize(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _sanitize(obj.tolist())
    if isinstance(obj, np.generic):
        return _sanitize(obj.item())
    return obj


class SafeJSONResponse(JSONResponse):
    """JSON that never fails on non-finite floats: +-inf as "inf"/"-inf", NaN as null."""

    def render(self, content: Any) -> bytes:
        try:
            text = json.dumps(content, ensure_ascii=False, allow_nan=False,
                              separators=(",", ":"))
        except (ValueError, TypeError):
            text = json.dumps(_sanitize(content), ensure_ascii=False, allow_nan=False,
                              separators=(",", ":"))
        return text.encode("utf-8")


def problems(status: int, *found: dict[str, Any], headers: dict[str, str] | None = None
             ) -> SafeJSONResponse:
    return SafeJSONResponse({"detail": list(found)}, status_code=status, headers=headers)


# ------------------------------------------------------------------------- conversion
def input_problem(exc: InputError, table: dict[str, str] = ALLOWED,
                  loc: list[str] | None = None) -> dict[str, Any]:
    """An InputError as a problem; without an ``allowed`` of its own it takes the field's
    documented range from ``table``."""
    problem = exc.problem()
    if problem["allowed"] is None:
        problem["allowed"] = table.get(exc.field)
    if loc is not None:
        problem["loc"] = loc if exc.field in loc else [*loc, exc.field]
    return problem


def problem_of(err: dict[str, Any]) -> dict[str, Any]:
    """One of pydantic's validation errors as a problem: the InputError it wraps, or the field
    its loc names with pydantic's message and the field's allowed range."""
    loc = [str(p) for p in err.get("loc", ())]
    table = ALLOWED if loc[:1] == ["body"] else QUERY_ALLOWED
    cause = (err.get("ctx") or {}).get("error")
    if isinstance(cause, InputError):
        return input_problem(cause, table, loc)
    names = [p for p in err.get("loc", ()) if p not in _PLACES and not isinstance(p, int)]
    field = str(names[0]) if names else "body"
    kind = str(err.get("type"))
    msg = f"invalid JSON: {err.get('msg')}" if kind == "json_invalid" else err.get("msg")
    allowed = (UNKNOWN_ALLOWED if kind == "extra_forbidden" else
               BODY_ALLOWED if field == "body" else table.get(field))
    return {"field": field, "loc": loc, "msg": f"{field}: {msg}", "type": kind,
            "allowed": allowed}


# ------------------------------------------------------------------------- handlers
def on_validation_error(request: Request, exc: RequestValidationError) -> SafeJSONResponse:
    return problems(422, *(problem_of(e) for e in exc.errors()))


def on_input_error(request: Request, exc: InputError) -> SafeJSONResponse:
    return problems(exc.status, input_problem(exc))


async def on_http_error(request: Request, exc: StarletteHTTPException):
    """A path nothing is served at (no route, no static file) is a 404 problem like an unknown
    id; other HTTP errors as raised."""
    if exc.status_code == 404 and not isinstance(exc.detail, list):
        return problems(404, InputError("path", f"nothing is served at {request.url.path}",
                                        status=404).problem())
    return await http_exception_handler(request, exc)


#: the exception handlers create_app installs
HANDLERS = {RequestValidationError: on_validation_error, InputError: on_input_error,
            StarletteHTTPException: on_http_error}


# ------------------------------------------------------------------------- body size
class _TooLarge(Exception):
    pass


class BodyLimit:
    """ASGI middleware: 413 for request bodies over ``limit`` bytes (Content-Length or
    streamed)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = False
                if too_big:
                    return await self._reject(send)
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge()
            return message

        try:
            await self.app(scope, limited, send)
        except _TooLarge:
            await self._reject(send)

    async def _reject(self, send):
        body = json.dumps({"detail": [InputError(
            "body", f"request body exceeds {self.limit} bytes (ROUGHGAS_MAX_REQUEST_BYTES)",
            f"at most {self.limit} bytes", status=413).problem()]}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
