"""Error bodies: every error the API answers is ``{"detail": [problem, ...]}`` with a problem
``{"field", "loc", "msg", "type", "allowed"}`` (``Problem``; 409 excepted: its detail is one
sentence), and the OpenAPI document lists them, operation by operation.

One source per kind of error: an ``InputError`` raised anywhere (models, theory, binding, the
routes' 404s) is its own problem (``InputError.problem``); pydantic's own validation errors are
converted by ``problem_of``.  What is allowed, when the error does not say it, is looked up in
the tables derived from the fields' declarations (models.ALLOWED for the body,
models.QUERY_ALLOWED for query strings and path parameters).  ``StorageUnavailable`` raised
anywhere under a route (disk full, read-only or busy database...) is a 503 with Retry-After, and
so is ``Overloaded`` (an expensive read beyond ROUGHGAS_MAX_EXPENSIVE_REQUESTS).  The token
(401), the body size (413) and a body's JSON are checked before the route by gate.RequestGate.
Responses are JSON that never fails on inf or NaN (``SafeJSONResponse``).

The document (``document_errors``): each operation lists the codes its route can answer, read off
the route itself (``errors_of``): 401 for a dependency on deps.require_token, 503 for one on the
storage or the expensive-read slots, 404 and 409 when its function calls deps.found,
deps.conflict or deps.require_done, 413 and 422 for a body, 422 for any parameter.  A route added to any router
is documented the same way without declaring anything.  The bodies are documented under
FastAPI's own names for its 422 body (``HTTPValidationError``, ``ValidationError``), which now
describe the problems this API answers.
"""
from __future__ import annotations

import json
import logging
from typing import Any, Callable

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..errors import InputError, Overloaded, problem
from ..models import ALLOWED, QUERY_ALLOWED, json_float
from ..storage import StorageUnavailable
from .deps import app_storage, conflict, expensive_slots, found, require_done, require_token

log = logging.getLogger("roughgas.api")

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


#: StorageUnavailable.kind -> what a client is told (the database's path is not)
STORAGE_CAUSES = {"full": "the disk is full", "read-only": "the database is read-only",
                  "cannot-open": "the database cannot be opened",
                  "permission": "access to the database is denied",
                  "io": "an I/O error on the database",
                  "busy": "the database was locked beyond the busy timeout"}


def on_storage_unavailable(request: Request, exc: StorageUnavailable) -> SafeJSONResponse:
    """503: the storage cannot be used now; nothing was changed, the request may be sent again
    as it is after Retry-After seconds (ROUGHGAS_RETRY_AFTER_S)."""
    log.warning("%s %s answered 503: %s", request.method, request.url.path, exc)
    retry = request.app.state.settings.retry_after_s
    cause = STORAGE_CAUSES.get(exc.kind, exc.kind)
    return problems(503, problem("storage", f"storage: the service cannot use its storage now "
                                 f"({cause}); nothing was changed: retry in {retry} s",
                                 "storage_unavailable"),
                    headers={"Retry-After": str(retry)})


def on_overloaded(request: Request, exc: Overloaded) -> SafeJSONResponse:
    return problems(503, problem("server", f"server: {exc}", "overloaded",
                                 f"at most {exc.limit} at a time"),
                    headers={"Retry-After": str(exc.retry_after_s)})


#: the exception handlers create_app installs
HANDLERS = {RequestValidationError: on_validation_error, InputError: on_input_error,
            StarletteHTTPException: on_http_error, StorageUnavailable: on_storage_unavailable,
            Overloaded: on_overloaded}


# ------------------------------------------------------------------------- the document
class Problem(BaseModel):
    """One problem of an error body."""
    field: str = Field(description="the field, parameter or header it is about (\"body\" for "
                       "the body as a whole, \"path\" for a path no route serves, \"storage\" "
                       "and \"server\" for a 503)")
    loc: list[str] = Field(description="where: \"body\", \"query\" or \"path\", then the "
                           "field and the index of a list item (the field alone for a check "
                           "of the route's own)")
    msg: str = Field(description="what is wrong, beginning with the field's name")
    type: str = Field(description="the kind of problem (pydantic's error types, value_error, "
                      "json_invalid, number_too_large, storage_unavailable, overloaded...)")
    allowed: str | None = Field(description="what the field accepts, when it says something")


class Problems(BaseModel):
    """The body of every error but 409: a list of problems."""
    detail: list[Problem]


class Conflict(BaseModel):
    """The body of a 409: one sentence."""
    detail: str


#: status -> (description, body model, response headers) of every error the API answers
ERRORS: dict[int, tuple[str, type[BaseModel], dict[str, str]]] = {
    401: ("no valid 'Authorization: Bearer <token>' header (ROUGHGAS_API_TOKEN is set); "
          "checked before the body is read", Problems, {"WWW-Authenticate": "Bearer"}),
    404: ("no record of that id", Problems, {}),
    409: ("the job is not done: its results are stored when it is", Conflict, {}),
    413: ("the request body exceeds ROUGHGAS_MAX_REQUEST_BYTES", Problems, {}),
    422: ("invalid input: each problem names the field and what is allowed", Problems, {}),
    503: ("the storage is unavailable (disk full, read-only or busy database), or the server "
          "computes as many expensive reads as it allows; nothing was changed: send the request "
          "again after Retry-After seconds", Problems, {"Retry-After": "seconds to wait"}),
}
#: a route answers the error of each of these it depends on or its function calls
ERRORS_OF: dict[Callable[..., Any], int] = {require_token: 401, app_storage: 503,
                                             expensive_slots: 503, found: 404,
                                             require_done: 409, conflict: 409}


def dependency_calls(dependant) -> set[Callable[..., Any]]:
    """The callables of a FastAPI dependant and of all its dependencies."""
    calls, stack = set(), [dependant]
    while stack:
        node = stack.pop()
        if node.call is not None:
            calls.add(node.call)
        stack.extend(node.dependencies)
    return calls


def _has_parameters(dependant) -> bool:
    stack = [dependant]
    while stack:
        node = stack.pop()
        if (node.path_params or node.query_params or node.header_params or node.cookie_params
                or node.body_params):
            return True
        stack.extend(node.dependencies)
    return False


def _calls_in_function(function: Callable[..., Any]) -> list[Any]:
    """The module-level objects a function's code names (the helpers it calls)."""
    code, names = getattr(function, "__code__", None), getattr(function, "__globals__", {})
    return [names[n] for n in (code.co_names if code else ()) if n in names]


def errors_of(route: APIRoute) -> set[int]:
    """The error codes ``route`` can answer."""
    used = [*dependency_calls(route.dependant), *_calls_in_function(route.endpoint)]
    codes = {code for helper, code in ERRORS_OF.items() if any(u is helper for u in used)}
    if route.body_field is not None:
        codes |= {413, 422}
    if _has_parameters(route.dependant):
        codes.add(422)
    return codes


#: where the document keeps its schemas
REF = "#/components/schemas/"


def _error_schemas() -> dict[str, Any]:
    """Problem and Problems under FastAPI's names for its 422 body."""
    body = Problems.model_json_schema(ref_template=REF + "{model}")
    body.pop("$defs", None)
    body["properties"]["detail"]["items"] = {"$ref": REF + "ValidationError"}
    return {"ValidationError": Problem.model_json_schema(), "HTTPValidationError": body}


def _error_response(status: int) -> dict[str, Any]:
    description, model, headers = ERRORS[status]
    schema = ({"$ref": REF + "HTTPValidationError"} if model is Problems else
              model.model_json_schema())
    response: dict[str, Any] = {"description": description,
                                "content": {"application/json": {"schema": schema}}}
    if headers:
        response["headers"] = {name: {"description": text, "schema": {"type": "string"}}
                               for name, text in headers.items()}
    return response


def add_error_responses(document: dict[str, Any], routes) -> None:
    """Every operation of ``document`` lists the errors of its route (errors_of)."""
    document.setdefault("components", {}).setdefault("schemas", {}).update(_error_schemas())
    for route in routes:
        if not isinstance(route, APIRoute) or not route.include_in_schema:
            continue
        for method in route.methods:
            operation = document["paths"].get(route.path_format, {}).get(method.lower())
            if operation is None:
                continue
            responses = operation.setdefault("responses", {})
            responses.update({str(code): _error_response(code) for code in errors_of(route)})
            operation["responses"] = dict(sorted(responses.items()))


def document_errors(app: FastAPI, routes) -> None:
    """Make ``app.openapi()`` list the errors of every operation of ``routes`` (built once, on
    first use)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            add_error_responses(build(), routes)
        return app.openapi_schema

    app.openapi = openapi
