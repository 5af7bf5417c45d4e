"""``RequestGate``: what the API checks before a route sees a request, in this order.

1. The token (401): a request to a route that depends on ``deps.require_token`` without
   ``Authorization: Bearer <ROUGHGAS_API_TOKEN>`` is refused before its body is read, whatever
   the body is (malformed, huge, invalid).
2. The size (413): the body of a route that takes one is read here, up to
   ROUGHGAS_MAX_REQUEST_BYTES, whether its length is declared (Content-Length) or not (chunked);
   past the cap the request is refused without reading the rest.
3. The JSON (422): a JSON body that does not parse, or that holds a number no float can hold
   (an integer of 310 digits, 1e400), is refused with a problem naming the field.  Python's
   json reads such numbers as ints of any size or as inf, which pydantic and the validators
   then take for a valid float, an overflow (OverflowError: a 500) or a parse failure (a 400):
   refused here, they never reach a route.

The body read is then handed to the route unchanged.  Requests to paths no route serves, or to
routes without a body, pass through untouched (their bodies are never read).
"""
from __future__ import annotations

import json
import math
from typing import Any, NamedTuple

from fastapi.routing import APIRoute
from starlette.routing import Match

from ..errors import problem
from .deps import CHALLENGE, require_token, token_problem
from .problems import ALLOWED, BODY_ALLOWED, dependency_calls, problems


# ------------------------------------------------------------------------- routes
class _Route(NamedTuple):
    route: APIRoute
    guarded: bool  # depends on deps.require_token
    takes_body: bool


def _routes(routes: tuple[APIRoute, ...]) -> tuple[_Route, ...]:
    return tuple(_Route(r, require_token in dependency_calls(r.dependant),
                        r.body_field is not None) for r in routes)


def _route_of(routes: tuple[_Route, ...], scope: dict[str, Any]) -> _Route | None:
    """The route the app will pick for scope (the first full match), if any."""
    return next((r for r in routes if r.route.matches(scope)[0] is Match.FULL), None)


def _header(scope: dict[str, Any], name: bytes) -> str | None:
    for key, value in scope.get("headers", []):
        if key == name:
            return value.decode("latin-1")
    return None


# ------------------------------------------------------------------------- JSON numbers
class _Unrepresentable:
    """A JSON number literal beyond the float range, as read by json.loads' hooks."""

    def __init__(self, text: str):
        self.text = text

    def shown(self) -> str:
        """The literal, cut short when long: "1000000000... (311 digits)"."""
        digits = sum(c.isdigit() for c in self.text)
        return self.text if len(self.text) <= 24 else f"{self.text[:12]}... ({digits} digits)"


def _integer(text: str) -> int | _Unrepresentable:
    if len(text) > 400:  # beyond 1e308 by far, and beyond Python's int parsing limit
        return _Unrepresentable(text)
    value = int(text)
    try:
        float(value)
    except OverflowError:
        return _Unrepresentable(text)
    return value


def _real(text: str) -> float | _Unrepresentable:
    value = float(text)
    return _Unrepresentable(text) if math.isinf(value) else value


def _unrepresentable(body: Any) -> tuple[list[str], _Unrepresentable] | None:
    """The path and literal of the first number beyond the float range in parsed JSON."""
    stack: list[tuple[list[str], Any]] = [([], body)]
    while stack:
        path, node = stack.pop()
        if isinstance(node, _Unrepresentable):
            return path, node
        items = node.items() if isinstance(node, dict) else (
            enumerate(node) if isinstance(node, list) else ())
        stack.extend(([*path, str(k)], v) for k, v in reversed(list(items)))
    return None


def json_problem(body: bytes) -> dict[str, Any] | None:
    """The 422 problem of a JSON body that does not parse or holds a number no float holds
    (None when it is fine)."""
    try:
        parsed = json.loads(body, parse_int=_integer, parse_float=_real)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, bad UTF-8, deep nesting
        message = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        return problem("body", f"body: invalid JSON: {message}", "json_invalid", BODY_ALLOWED,
                       ["body"])
    found = _unrepresentable(parsed)
    if found is None:
        return None
    path, number = found
    field = path[0] if path else "body"
    return problem(field, f"{field}: {number.shown()} is beyond the range of a number (a "
                   "magnitude of at most 1.8e308)", "number_too_large",
                   ALLOWED.get(field, BODY_ALLOWED), ["body", *path])


def _is_json(content_type: str | None) -> bool:
    """A body FastAPI reads as JSON: application/json, application/*+json (or no type)."""
    if content_type is None:
        return True
    kind = content_type.split(";", 1)[0].strip().lower()
    return kind == "application/json" or (kind.startswith("application/")
                                           and kind.endswith("+json"))


# ------------------------------------------------------------------------- the gate
class _ClientGone(Exception):
    pass


class RequestGate:
    """ASGI middleware: the token, the size (at most ``limit`` bytes) and the JSON of a request
    to one of ``routes``, before that route."""

    def __init__(self, app, limit: int, routes: tuple[APIRoute, ...]):
        self.app, self.limit, self.routes = app, limit, _routes(routes)

    async def __call__(self, scope, receive, send):
        route = _route_of(self.routes, scope) if scope["type"] == "http" else None
        if route is None:
            return await self.app(scope, receive, send)
        if route.guarded:
            found = token_problem(scope["app"].state.settings,
                                  _header(scope, b"authorization"))
            if found is not None:
                return await problems(401, found, headers=CHALLENGE)(scope, receive, send)
        if not route.takes_body:
            return await self.app(scope, receive, send)
        try:
            body = await self._read(scope, receive)
        except _ClientGone:
            return
        if body is None:
            return await self._too_large()(scope, receive, send)
        if _is_json(_header(scope, b"content-type")) and body:
            found = json_problem(body)
            if found is not None:
                return await problems(422, found)(scope, receive, send)
        await self.app(scope, _replay(body, receive), send)

    async def _read(self, scope, receive) -> bytes | None:
        """The whole body, or None past the cap (declared or streamed); _ClientGone if the
        client disconnects first."""
        declared = _header(scope, b"content-length")
        if declared is not None and declared.strip().isdigit() and int(declared) > self.limit:
            return None
        chunks, seen = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                raise _ClientGone()
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > self.limit:
                return None
            chunks.append(chunk)
            if not message.get("more_body", False):
                return b"".join(chunks)

    def _too_large(self):
        return problems(413, problem(
            "body", f"body: request body exceeds {self.limit} bytes (ROUGHGAS_MAX_REQUEST_BYTES)",
            allowed=f"at most {self.limit} bytes"))


def _replay(body: bytes, receive):
    """A receive that gives the body read, then what the client sends next (a disconnect)."""
    sent = False

    async def replayed():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replayed
