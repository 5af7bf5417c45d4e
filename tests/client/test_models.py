"""The drift check: the client's pydantic models against the server's OpenAPI schema.

The schema is taken from the running server (``/openapi.json``) and, when the service is
importable here, built in-process from ``roughgas_service.api.create_app`` (the client package
itself never imports the service; tests may).  For every model ``drift`` compares, field by
field: the set of names, which are required, the type (normalized: bounds, titles and
descriptions are ignored there), and, for requests and query strings, the defaults.  It also
checks coverage both ways: every schema the server publishes has a client model, every client
model a server schema, every theory endpoint a query model.  ``bound_drift`` compares the bounds
of requests and query strings (minimum, maximum, exclusive ones, list and string lengths, at
every depth: a grid axis's items, the number member of mu's "number or inf"), which the client
declares (``roughgas.models.Bounds``) for its help and its errors while the server enforces
them.  Together they prove the client's SweepRequest equal to the server's: fields, types,
bounds, defaults.  ``test_the_check_catches_drift`` and ``test_the_bound_check_catches_drift``
prove the checks fail on drifted models.

The server's response floats that may be non-finite (``SafeFloat``) are documented as
number | "inf" | "-inf" | null, as the client's ``roughgas.models.Float`` reads them.
"""
from __future__ import annotations

from typing import Any

import httpx
import pydantic
import pytest

from roughgas import models as cm

#: server schemas that are FastAPI's own error models, mirrored by cm.Problem (checked apart)
FASTAPI_ERRORS = {"HTTPValidationError", "ValidationError"}
ANY = ("any",)
#: the normalized schema of roughgas.models.Float
FLOAT_WIRE = ("union", frozenset({("number",), ("enum", frozenset({"inf", "-inf"})),
                                  ("null",)}))


# ------------------------------------------------------------------------- normalization
def norm(s: Any) -> tuple:
    """A schema as a hashable type description, ignoring bounds, titles and defaults."""
    if s is True or s == {}:
        return ANY
    if not isinstance(s, dict):
        raise TypeError(f"unexpected schema {s!r}")
    if "$ref" in s:
        return ("ref", s["$ref"].rsplit("/", 1)[-1])
    for key in ("anyOf", "oneOf"):
        if key in s:
            parts: set[tuple] = set()
            for p in s[key]:
                n = norm(p)
                parts |= set(n[1]) if n[0] == "union" else {n}
            if ANY in parts:
                return ANY
            return next(iter(parts)) if len(parts) == 1 else ("union", frozenset(parts))
    if "allOf" in s and len(s["allOf"]) == 1:
        return norm(s["allOf"][0])
    if "const" in s:
        return ("enum", frozenset([s["const"]]))
    if "enum" in s:
        return ("enum", frozenset(s["enum"]))
    t = s.get("type")
    if t is None:
        return ANY
    if isinstance(t, list):
        return norm({"anyOf": [dict(s, type=x) for x in t]})
    if t == "array":
        return ("list", norm(s.get("items", {})))
    if t == "object":
        extra = s.get("additionalProperties")
        if isinstance(extra, dict):
            return ("dict", norm(extra))
        if "properties" in s:
            return ("object", s.get("title"))
        return ("dict", ANY)
    return (t,)


def compatible(server: tuple, client: tuple) -> bool:
    """Equal types (unions compared member by member)."""
    if server == client:
        return True
    if server[0] == client[0] and server[0] in ("list", "dict"):
        return compatible(server[1], client[1])
    if server[0] == client[0] == "union":
        return (all(any(compatible(a, b) for b in client[1]) for a in server[1])
                and all(any(compatible(a, b) for a in server[1]) for b in client[1]))
    return False


def describe(t: tuple) -> str:
    if t[0] in ("list", "dict"):
        return f"{t[0]}[{describe(t[1])}]"
    if t[0] == "union":
        return " | ".join(sorted(describe(x) for x in t[1]))
    if t[0] == "enum":
        return "enum(" + ", ".join(sorted(map(str, t[1]))) + ")"
    if t[0] == "ref":
        return t[1]
    return t[0]


def compare_fields(name: str, server: dict[str, dict], server_required: set[str],
                   client: dict[str, dict], client_required: set[str],
                   defaults: bool) -> list[str]:
    """Differences between two {field: schema} maps (empty when they agree)."""
    diffs = []
    for f in sorted(set(server) - set(client)):
        diffs.append(f"{name}.{f}: in the server's schema, missing from the client's model")
    for f in sorted(set(client) - set(server)):
        diffs.append(f"{name}.{f}: in the client's model, not in the server's schema")
    for f in sorted(set(server) & set(client)):
        st, ct = norm(server[f]), norm(client[f])
        if not compatible(st, ct):
            diffs.append(f"{name}.{f}: type {describe(ct)} in the client, {describe(st)} on "
                         "the server")
        if (f in server_required) != (f in client_required):
            side = "server" if f in server_required else "client"
            diffs.append(f"{name}.{f}: required on the {side} only")
        if defaults and server[f].get("default") != client[f].get("default"):
            diffs.append(f"{name}.{f}: default {client[f].get('default')!r} in the client, "
                         f"{server[f].get('default')!r} on the server")
    return diffs


#: JSON-schema keywords that bound a value
BOUND_KEYS = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum", "minItems",
              "maxItems", "minLength", "maxLength")


def bounds(s: Any, path: str = "") -> dict[str, float]:
    """Every bound of a schema by where it sits ("items.maximum", "anyOf[number].minimum"),
    as floats (JSON numbers are doubles: the server writes 2**63 - 1 as 9.223372036854776e18)."""
    if not isinstance(s, dict):
        return {}
    out = {f"{path}{k}": float(s[k]) for k in BOUND_KEYS if k in s}
    if "items" in s:
        out.update(bounds(s["items"], f"{path}items."))
    for key in ("anyOf", "oneOf", "allOf"):
        for member in s.get(key, []):
            out.update(bounds(member, f"{path}{key}[{describe(norm(member))}]."))
    return out


def compare_bounds(name: str, server: dict[str, dict], client: dict[str, dict]) -> list[str]:
    diffs = []
    for f in sorted(set(server) & set(client)):
        sb, cb = bounds(server[f]), bounds(client[f])
        for where in sorted(set(sb) | set(cb)):
            if sb.get(where) != cb.get(where):
                diffs.append(f"{name}.{f}: bound {where} {cb.get(where)} in the client, "
                             f"{sb.get(where)} on the server")
    return diffs


def model_fields(model: type[pydantic.BaseModel]) -> tuple[dict[str, dict], set[str]]:
    schema = model.model_json_schema(mode="validation")
    return schema.get("properties", {}), set(schema.get("required", []))


def drift(openapi: dict[str, Any], request_models=cm.REQUEST_MODELS,
          response_models=cm.RESPONSE_MODELS, query_models=cm.QUERY_MODELS) -> list[str]:
    """Every difference between the client's models and ``openapi``."""
    comps = openapi["components"]["schemas"]
    diffs: list[str] = []
    mine = {m.__name__: m for m in (*request_models, *response_models)}
    for name in sorted(set(comps) - set(mine) - FASTAPI_ERRORS):
        diffs.append(f"{name}: a server schema without a client model")
    for name, model in sorted(mine.items()):
        key = name if name in comps else f"{name}-Output"
        if key not in comps:
            diffs.append(f"{name}: a client model without a server schema")
            continue
        props, required = model_fields(model)
        diffs += compare_fields(name, comps[key].get("properties", {}),
                                set(comps[key].get("required", [])), props, required,
                                defaults=model in request_models)
    # query strings of the theory endpoints
    by_path = {m.endpoint: m for m in query_models}
    theory_paths = {p for p in openapi["paths"] if p.startswith("/theory/")}
    for path in sorted(theory_paths - set(by_path)):
        diffs.append(f"{path}: a theory endpoint without a client query model")
    for path, model in sorted(by_path.items()):
        op = openapi["paths"].get(path, {}).get("get")
        if op is None:
            diffs.append(f"{model.__name__}: no GET {path} on the server")
            continue
        params = [p for p in op.get("parameters", []) if p.get("in") == "query"]
        server = {p["name"]: dict(p["schema"]) for p in params}
        required = {p["name"] for p in params if p.get("required")}
        props, creq = model_fields(model)
        diffs += compare_fields(model.__name__, server, required, props, creq, defaults=True)
    # the 422 problem: the client's Problem has every field FastAPI's ValidationError requires
    if "ValidationError" in comps:
        props, _ = model_fields(cm.Problem)
        for f in comps["ValidationError"].get("required", []):
            if f not in props:
                diffs.append(f"Problem.{f}: required by the server's ValidationError")
    return diffs


def query_schemas(openapi: dict[str, Any], path: str) -> dict[str, dict] | None:
    op = openapi["paths"].get(path, {}).get("get")
    if op is None:
        return None
    return {p["name"]: dict(p["schema"]) for p in op.get("parameters", [])
            if p.get("in") == "query"}


def bound_drift(openapi: dict[str, Any], request_models=cm.REQUEST_MODELS,
                query_models=cm.QUERY_MODELS) -> list[str]:
    """Every difference between the bounds of the client's requests and query strings and
    ``openapi``'s (fields missing on one side are ``drift``'s to report)."""
    comps = openapi["components"]["schemas"]
    diffs: list[str] = []
    for model in request_models:
        server = comps.get(model.__name__, {}).get("properties", {})
        diffs += compare_bounds(model.__name__, server, model_fields(model)[0])
    for model in query_models:
        server = query_schemas(openapi, model.endpoint) or {}
        diffs += compare_bounds(model.__name__, server, model_fields(model)[0])
    return diffs


# ------------------------------------------------------------------------- the checks
@pytest.fixture(scope="module")
def live_openapi(server) -> dict[str, Any]:
    r = httpx.get(server.url + "/openapi.json", timeout=30.0)
    r.raise_for_status()
    return r.json()


def test_client_models_match_the_live_server(live_openapi):
    assert drift(live_openapi) == []
    assert bound_drift(live_openapi) == []


def test_client_models_match_the_service_app(tmp_path):
    api = pytest.importorskip("roughgas_service.api")
    settings_mod = pytest.importorskip("roughgas_service.settings")
    app = api.create_app(settings_mod.Settings(db=str(tmp_path / "schema.db")))
    assert drift(app.openapi()) == []
    assert bound_drift(app.openapi()) == []


def test_every_endpoint_response_has_a_client_model(live_openapi):
    names = {m.__name__ for m in cm.RESPONSE_MODELS}
    for path, ops in live_openapi["paths"].items():
        for method, op in ops.items():
            for status, resp in op["responses"].items():
                if not status.startswith("2"):
                    continue
                schema = resp.get("content", {}).get("application/json", {}).get("schema", {})
                if "$ref" in schema:
                    assert schema["$ref"].rsplit("/", 1)[-1] in names, (method, path)


def test_the_check_catches_drift(live_openapi):
    def variant(base, **fields):
        return pydantic.create_model(base.__name__, __base__=base, **fields)

    def swap(model, new):
        return tuple(new if m is model else m for m in cm.RESPONSE_MODELS)

    # a field renamed on one side (the client gains one, lacks one)
    class SweepOut(pydantic.BaseModel):
        model_config = pydantic.ConfigDict(extra="allow")
        id: int
        label: str | None = None
        state: cm.State
        n_jobs: int
        counts: cm.StateCounts
        progress: cm.Float
        seed: int
        priority: int
        is_cancelled: bool
        created_at: float
        spec: dict[str, Any]

    d = drift(live_openapi, response_models=swap(cm.SweepOut, SweepOut))
    assert "SweepOut.cancelled: in the server's schema, missing from the client's model" in d
    assert "SweepOut.is_cancelled: in the client's model, not in the server's schema" in d
    # a type changed
    d = drift(live_openapi, response_models=swap(cm.JobOut, variant(cm.JobOut, seed=(str, ...))))
    assert d == ["JobOut.seed: type string in the client, integer on the server"]
    d = drift(live_openapi, response_models=swap(cm.CriticalOut,
                                                variant(cm.CriticalOut, mu1=(int, ...))))
    assert d == ["CriticalOut.mu1: type integer in the client, enum(-inf, inf) | null | number "
                 "on the server"]
    # required-ness changed
    d = drift(live_openapi, response_models=swap(cm.SweepOut,
                                                variant(cm.SweepOut, label=(str | None, ...))))
    assert d == ["SweepOut.label: required on the client only"]
    # a request default changed, a request field added
    d = drift(live_openapi, request_models=(variant(cm.SweepRequest, n_particles=(int, 1000)),
                                            cm.BoltzmannRequest))
    assert d == ["SweepRequest.n_particles: default 1000 in the client, 3250 on the server"]
    d = drift(live_openapi, request_models=(variant(cm.SweepRequest, speed=(float, 1.0)),
                                            cm.BoltzmannRequest))
    assert d == ["SweepRequest.speed: in the client's model, not in the server's schema"]
    # a query model that lost a parameter; a missing model; a server schema the client lacks
    class CriticalQuery(cm._TheoryQuery):
        endpoint = "/theory/critical"
        eps: float = 0.97

    d = drift(live_openapi, query_models=(cm.CurveQuery, CriticalQuery, cm.AsymptoteQuery,
                                          cm.PhaseDiagramQuery))
    assert d == ["CriticalQuery.beta0: in the server's schema, missing from the client's model"]
    # the job search: a filter the client lacks (GET /jobs has a filter per job parameter)
    lacking = pydantic.create_model("JobQuery", __base__=cm._JobSearch, **{
        k: v for k, v in cm._filter_fields().items() if k != "q_min"})
    d = drift(live_openapi, query_models=(*cm.QUERY_MODELS[:-1], lacking))
    assert cm.QUERY_MODELS[-1] is cm.JobQuery
    assert d == ["JobQuery.q_min: in the server's schema, missing from the client's model"]
    d = drift(live_openapi, query_models=(cm.CurveQuery, cm.AsymptoteQuery))
    assert "/theory/critical: a theory endpoint without a client query model" in d
    d = drift(live_openapi, response_models=tuple(m for m in cm.RESPONSE_MODELS
                                                  if m is not cm.WorkerOut))
    assert d == ["WorkerOut: a server schema without a client model"]


def test_the_bound_check_catches_drift(live_openapi):
    def variant(base, **fields):
        return pydantic.create_model(base.__name__, __base__=base, **fields)

    # a grid axis's item bound, a scalar's bound, a list's length, a bound only on one side
    d = bound_drift(live_openapi, request_models=(variant(
        cm.SweepRequest, eps=(cm.axis(ge=0.0, le=2.0), [0.97]),
        n_particles=(cm.integer(ge=1, le=2**28), 3250),
        histogram_taus=(cm.numbers(50, ge=0.0, le=cm.TAU_MAX), []),
        q=(cm.number(ge=0.001), 0.4)),), query_models=())
    assert d == [
        "SweepRequest.eps: bound items.maximum 2.0 in the client, 1.0 on the server",
        "SweepRequest.histogram_taus: bound maxItems 50.0 in the client, 100.0 on the server",
        "SweepRequest.n_particles: bound minimum 1.0 in the client, 2.0 on the server",
        f"SweepRequest.q: bound maximum None in the client, {2 / 3!r} on the server"]
    # mu's "number or inf" member, and a query string
    d = bound_drift(live_openapi, request_models=(variant(
        cm.SweepRequest, mu=(cm.axis(pydantic.confloat(ge=-1.0)), [0.092])),),
        query_models=(variant(cm.CurveQuery, n=(cm.integer(ge=2, le=20), 100)),))
    assert d == [
        "SweepRequest.mu: bound items.anyOf[number].minimum None in the client, 0.0 on the "
        "server",
        "SweepRequest.mu: bound items.minimum -1.0 in the client, None on the server",
        "CurveQuery.n: bound maximum 20.0 in the client, 10000.0 on the server"]


def test_every_request_field_is_described():
    """A description (for --help) on every field, and what is allowed on every sweep field
    (for --help and the client's own errors)."""
    for model in (*cm.REQUEST_MODELS, *cm.QUERY_MODELS):
        for name, field in model.model_fields.items():
            assert field.description, f"{model.__name__}.{name} has no description"
    for name in cm.SweepRequest.model_fields:
        assert cm.allowed(cm.SweepRequest, name), f"SweepRequest.{name}: nothing allowed"
    assert cm.allowed(cm.SweepRequest, "eps") == "each value in [0, 1]"
    assert cm.allowed(cm.SweepRequest, "mu") == 'each value in [0, inf) or "inf"'
    assert cm.allowed(cm.SweepRequest, "n_particles") == "integer in [2, 268435456]"
    assert cm.allowed(cm.SweepRequest, "tc_mode") == '"smooth" or "rough"'
    assert cm.allowed(cm.SweepRequest, "method") == 'each value "edmd" or "dsmc"'
    assert cm.grid_axes() == ["eps", "mu", "beta0", "beta_min", "cohesion", "method"]


def test_the_boltzmann_request_takes_what_the_sweep_fields_take():
    """BoltzmannRequest's n_particles and replicas are SweepRequest's (models.sweep_type): the
    same bounds in the schema (the drift checks compare them with the server's) and the same
    allowed text (--help, the client's own errors)."""
    sweep = cm.SweepRequest.model_json_schema()["properties"]
    body = cm.BoltzmannRequest.model_json_schema()["properties"]
    keys = ("type", "minimum", "maximum")
    assert body["n_particles"]["anyOf"] == [{k: sweep["n_particles"][k] for k in keys},
                                            {"type": "null"}]
    assert {k: body["replicas"][k] for k in keys} == {k: sweep["replicas"][k] for k in keys}
    for name in cm.BoltzmannRequest.model_fields:
        assert cm.allowed(cm.BoltzmannRequest, name) == cm.allowed(cm.SweepRequest, name)
    assert cm.allowed(cm.BoltzmannRequest, "n_particles") == "integer in [2, 268435456]"
    assert cm.allowed(cm.BoltzmannRequest, "replicas") == f"integer in [1, {cm.MAX_GRID}]"


def test_normalization():
    assert norm({"type": "array", "items": {}}) == ("list", ANY)
    assert norm({"anyOf": [{"type": "string", "maxLength": 3}, {"type": "null"}]}) == \
        ("union", frozenset({("string",), ("null",)}))
    assert norm({"anyOf": [{}, {"type": "null"}]}) == ANY
    assert norm(cm.HealthOut.model_json_schema()["properties"]["jobs"]) == ("ref", "StateCounts")
    assert norm(cm.SweepOut.model_json_schema()["properties"]["progress"]) == FLOAT_WIRE
    assert not compatible(ANY, FLOAT_WIRE) and not compatible(("number",), FLOAT_WIRE)
    assert compatible(("list", FLOAT_WIRE), ("list", FLOAT_WIRE))
    assert not compatible(("list", ("integer",)), ("list", ("number",)))


def test_models_parse_what_the_server_writes():
    """inf/-inf/null floats, "inf" for mu, numpy and scalar inputs."""
    import math

    import numpy as np
    p = cm.Progress.model_validate({"tau": "inf", "collisions": 3, "fraction": None})
    assert p.tau == math.inf and math.isnan(p.fraction)
    a = cm.AsymptoteOut.model_validate({"theory": "paper", "phase": "smooth", "zeros": [],
                                        "ratio": None, "reached": "surviving_rotation",
                                        "mu1": "-inf", "mu2": 0.2, "later": 1})
    assert a.ratio is None and a.mu1 == -math.inf and a.later == 1  # extra fields are kept
    body = cm.SweepRequest(eps=np.array([0.9, 0.7]), mu=[math.inf, "inf", 0.1],
                           beta0=np.float32(0.5)).model_dump(mode="json", exclude_unset=True)
    assert body == {"eps": [0.9, 0.7], "mu": ["inf", "inf", 0.1], "beta0": [0.5]}
    with pytest.raises(pydantic.ValidationError):
        cm.SweepRequest(speed=1.0)  # unknown fields are an error, not silently dropped
