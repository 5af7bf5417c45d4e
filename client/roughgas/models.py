"""pydantic v2 models of the roughgas HTTP API, mirroring the server's OpenAPI schema.

The client imports nothing from the service: these models are written from the schema the server
publishes at ``/openapi.json``, and ``tests/client/test_models.py`` compares them with it (field
names, types, required-ness, bounds, and the defaults of requests and queries), so the two cannot
drift apart silently.  Every class here has the name of the server's schema it mirrors.

Three groups:

* ``REQUEST_MODELS``: bodies the client sends.  :class:`SweepRequest` is the client's one source
  of the sweep parameters: each field carries its type, the server's bounds (:class:`Bounds`),
  its default and a description, and ``roughgas submit``'s flags are generated from them
  (adding a parameter is adding a field here).  Locally the models check types and refuse what
  JSON cannot carry (NaN, and infinities where a field takes none); finite values out of range
  are left to the server, the one authority on what is allowed (its caps are configurable, its
  cross-field rules live there): its 422 answer names the field and the allowed range.  They
  also normalize: one value where a list belongs becomes a list, numpy arrays become lists,
  ``mu`` takes ``math.inf`` or ``"inf"`` and is sent as ``"inf"``.
* ``QUERY_MODELS``: query strings of the theory endpoints and of the job search (``endpoint``
  names the path), built the same way.  :data:`JobQuery` (``GET /jobs``) is made from
  SweepRequest: every field not marked ``SWEEP_ONLY`` is a job parameter (:func:`job_params`)
  and a filter ``<name>`` (one value or a list), with ``<name>_min`` and ``<name>_max`` for
  numbers, as the server makes its own from its parameters; a field added to SweepRequest is a
  filter, a flag of ``roughgas find`` and a keyword of ``Client.find_jobs``.
* ``RESPONSE_MODELS``: what the server answers.  Floats the server may write as ``"inf"``,
  ``"-inf"`` or ``null`` (NaN) are read back as float (``Float``).  Unknown extra fields are kept
  (``extra="allow"``), so a newer server does not break an older client.

Infinity and NaN go through :mod:`roughgas.encoding` in both directions.  Every model builds
its validator at its first use (pydantic's ``defer_build``): a command uses a few of them.
"""
from __future__ import annotations

import json
import math
import types
import typing
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Iterable, Literal

from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field,
                      FiniteFloat, PlainSerializer, WithJsonSchema, create_model)
from pydantic.fields import FieldInfo

from .encoding import decode_float, encode_float, plain

__all__ = ["Bounds", "GRID_AXIS", "Float", "State", "TheoryName", "SweepRequest", "StateCounts",
           "SweepOut", "SweepCreatedOut", "SweepCancelOut", "SweepCurvesOut", "Page", "SweepPage", "Progress", "JobOut", "JobPage",
           "TheoryPair", "SimulationCurve", "BoltzmannRequest", "BoltzmannPart",
           "BoltzmannSpatialPart", "BoltzmannQuantitySplit", "BoltzmannTheorySplit",
           "BoltzmannSpatialSplit", "BoltzmannSplit", "BoltzmannOut", "CurveOut", "HistogramOut", "HistogramsOut",
           "SnapshotOut", "SnapshotsOut", "WorkerOut", "ExecutorOut", "HealthOut",
           "TheoryCurveOut", "CriticalOut", "AsymptoteOut", "PhaseDiagramOut", "CriticalQuery",
           "AsymptoteQuery",
           "CurveQuery", "PhaseDiagramQuery", "Problem", "REQUEST_MODELS", "QUERY_MODELS",
           "RESPONSE_MODELS", "allowed", "grid_axes", "job_params", "sweep_type", "JobQuery",
           "SWEEP_ONLY",
           "PAGE_FIELDS", "PARAM_FILTERS"]


# ------------------------------------------------------------------------- bounds
@dataclass(frozen=True)
class Bounds:
    """The server's allowed range of a number (``ge``/``gt``/``le``/``lt``; ``inf``: the string
    "inf" is allowed too) or length of a list or string (``min_length``/``max_length``).

    It is declared here, not enforced: it goes into the model's JSON schema (where the drift
    test compares it with the server's), into ``--help`` and into the ``allowed`` text of the
    client's own validation errors.  The server enforces it."""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    inf: bool = False
    min_length: int | None = None
    max_length: int | None = None

    def __get_pydantic_json_schema__(self, core_schema: Any, handler: Any) -> dict[str, Any]:
        return self._apply(handler(core_schema))

    def _apply(self, schema: dict[str, Any]) -> dict[str, Any]:
        if "anyOf" in schema:
            return dict(schema, anyOf=[self._apply(s) for s in schema["anyOf"]])
        kind = schema.get("type")
        keys: dict[str, Any] = {}
        if kind in ("number", "integer"):
            keys = {"minimum": self.ge, "exclusiveMinimum": self.gt, "maximum": self.le,
                    "exclusiveMaximum": self.lt}
        elif kind in ("array", "string"):
            unit = "Items" if kind == "array" else "Length"
            keys = {"min" + unit: self.min_length, "max" + unit: self.max_length}
        schema = dict(schema, **{k: v for k, v in keys.items() if v is not None})
        if self.inf and kind == "number":
            return {"anyOf": [schema, {"const": "inf"}]}
        return schema

    def text(self) -> str | None:
        """The range as the server writes it: "[0, 1]", "(0, 1e+12]", '[0, inf) or "inf"'."""
        def f(x: float) -> str:
            return str(x) if isinstance(x, int) else f"{x:g}"
        if any(b is not None for b in (self.ge, self.gt, self.le, self.lt)):
            lo = (f"[{f(self.ge)}" if self.ge is not None else
                  f"({f(self.gt)}" if self.gt is not None else "(-inf")
            hi = (f"{f(self.le)}]" if self.le is not None else
                  f"{f(self.lt)})" if self.lt is not None else "inf)")
            return f"{lo}, {hi}" + (' or "inf"' if self.inf else "")
        if self.max_length is not None:
            return f"at most {self.max_length} characters"
        return None


class _GridAxis:
    """Marks a field as a grid axis: one value or several; the sweep runs every combination."""

    def __repr__(self) -> str:
        return "GRID_AXIS"


GRID_AXIS = _GridAxis()
MAX_GRID = 10_000  # values per axis, and replicas


class _SweepOnly:
    """Marks a field of the sweep that is no parameter of its jobs (label, replicas, seed,
    priority, force): the jobs cannot be searched by it.  Every other field is a job
    parameter (:func:`job_params`), and so a filter of ``GET /jobs`` (:data:`JobQuery`)."""

    def __repr__(self) -> str:
        return "SWEEP_ONLY"


SWEEP_ONLY = _SweepOnly()


# ------------------------------------------------------------------------- value types
#: a response float: a JSON number, "inf", "-inf", or null (NaN)
Float = Annotated[float, BeforeValidator(decode_float),
                  WithJsonSchema({"anyOf": [{"type": "number"}, {"enum": ["inf", "-inf"]},
                                            {"type": "null"}]})]


def _listify(v: Any) -> Any:
    """One value -> [value]; numpy arrays, tuples, ranges, generators... -> list."""
    v = plain(v)
    if isinstance(v, (str, bytes, dict)) or not isinstance(v, Iterable):
        return [v]
    return list(v)


def _mu_in(v: Any) -> Any:
    return decode_float(plain(v)) if isinstance(v, str) or hasattr(v, "tolist") else v


def _sendable_mu(v: float) -> float:
    """mu as the encoder can send it: a number, or +inf as "inf"; not NaN (null), not -inf."""
    if encode_float(v) in (None, "-inf"):
        raise ValueError('must be a number or "inf" (JSON carries neither NaN nor -inf)')
    return v


def number(**bounds: Any) -> Any:
    """A finite float within the server's ``bounds``."""
    return Annotated[FiniteFloat, BeforeValidator(plain), Bounds(**bounds)]


def integer(**bounds: Any) -> Any:
    """An integer within the server's ``bounds``."""
    return Annotated[int, BeforeValidator(plain), Bounds(**bounds)]


#: mu: a number >= 0, math.inf or "inf"; sent as "inf" when infinite
Mu = Annotated[float, BeforeValidator(_mu_in), AfterValidator(_sendable_mu),
               PlainSerializer(encode_float, return_type=Any, when_used="always"),
               Bounds(ge=0.0, inf=True)]


def numbers(max_length: int, **bounds: Any) -> Any:
    """A list of finite floats (one value is a list of one), each within ``bounds``."""
    return Annotated[list[number(**bounds)], BeforeValidator(_listify),
                     Bounds(max_length=max_length)]


def axis(item: Any = None, **bounds: Any) -> Any:
    """A grid axis: a non-empty list of ``item`` (default: finite floats within ``bounds``)."""
    return Annotated[list[item if item is not None else number(**bounds)],
                     BeforeValidator(_listify), GRID_AXIS, Bounds(min_length=1,
                                                                  max_length=MAX_GRID)]


State = Literal["queued", "running", "done", "failed", "cancelled"]
TheoryName = Literal["paper", "consistent"]
TAU_MAX = 1e12


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid", defer_build=True)


class _Out(BaseModel):
    model_config = ConfigDict(extra="allow", defer_build=True)


# ------------------------------------------------------------------------- requests
class SweepRequest(_Request):
    """POST /sweeps: the sweep parameters.  The grid is the product of the grid axes (eps x mu x
    beta0 x beta_min x cohesion x method) times ``replicas``; every other field is common to
    all jobs.
    Defaults are the server's (the paper's soda-lime glass).  Time is tau, in units of the
    initial mean collision time."""

    label: Annotated[str | None, Bounds(max_length=200), SWEEP_ONLY] = Field(
        None, description="a name for the sweep, shown in listings")
    eps: axis(ge=0.0, le=1.0) = Field(
        [0.97], description="normal coefficient of restitution")
    mu: axis(Mu) = Field(
        [0.092], description='Coulomb friction coefficient; "inf": perfectly rough spheres')
    beta0: axis(gt=-1.0, le=1.0) = Field(
        [0.44], description="tangential coefficient of restitution of sticking contacts")
    beta_min: axis(ge=-1.0, le=1.0) = Field(
        [-1.0], description="roughness floor of the tangential restitution, at most every "
        "beta0 (-1: no floor)")
    cohesion: axis(ge=0.0, le=1e6) = Field(
        [0.0], description="cohesion of the cohesion-modified Coulomb law (0: none)")
    method: axis(Literal["edmd", "dsmc"]) = Field(
        ["edmd"], description="simulation method: edmd (event-driven molecular dynamics) or "
        "dsmc (Monte Carlo of the homogeneous Boltzmann-Enskog equation); both: every point "
        "with each")
    n_particles: integer(ge=2, le=2**28) = Field(
        3250, description="spheres per run (the server may cap it lower)")
    volume_fraction: number(gt=0.0, le=math.pi / 6) = Field(
        0.101, description="packing fraction phi, at most what the initial lattice allows for "
        "n_particles")
    q: number(ge=0.001, le=2.0 / 3.0) = Field(
        0.4, description="reduced moment of inertia 4I/(m a^2) (0.4: homogeneous spheres)")
    tau_min: number(gt=0.0, le=TAU_MAX) = Field(
        0.01, description="first sample time, below tau_max")
    tau_max: number(gt=0.0, le=TAU_MAX) = Field(
        1e4, description="end of the run (the server may cap it lower)")
    samples: integer(ge=2, le=100_000) = Field(
        100, description="log-spaced samples of T and R between tau_min and tau_max")
    histogram_taus: numbers(100, ge=0.0, le=TAU_MAX) = Field(
        [], description="times of the velocity histograms, at most tau_max")
    histogram_bins: integer(ge=2, le=10_000) = Field(
        50, description="bins per histogram")
    snapshot_taus: numbers(20, ge=0.0, le=TAU_MAX) = Field(
        [], description="times of the velocity snapshots, at most tau_max")
    t_c: number(ge=0.0, le=1e6) = Field(
        1e-5, description="the t_c rule against inelastic collapse: a collision is elastic "
        "when either sphere collided less than t_c ago")
    tc_mode: Literal["smooth", "rough"] = Field(
        "smooth", description="how the t_c rule makes a collision elastic (smooth: beta = -1, "
        "rough: beta = +1)")
    equilibration: number(ge=0.0, le=1e6) = Field(
        200.0, description="collisions per sphere of smooth elastic equilibration before "
        "tau = 0")
    replicas: Annotated[integer(ge=1, le=MAX_GRID), SWEEP_ONLY] = Field(
        1, description="runs of every grid point, with seeds derived from seed")
    seed: Annotated[integer(ge=0, le=2**63 - 1), SWEEP_ONLY] = Field(
        1, description="base seed of the replicas")
    priority: Annotated[integer(ge=-1000, le=1000), SWEEP_ONLY] = Field(
        0, description="queue priority (higher runs first)")
    force: Annotated[bool, SWEEP_ONLY] = Field(
        False, description="rerun jobs the server already has")


def _declared(field: FieldInfo) -> Any:
    """A field's type with its bounds, without its role (SWEEP_ONLY)."""
    kept = [m for m in field.metadata if m is not SWEEP_ONLY]
    return Annotated[(field.annotation, *kept)] if kept else field.annotation


def sweep_type(name: str) -> Any:
    """The type of SweepRequest's field ``name`` (not a grid axis) with its bounds: for a field
    of another request that takes the same values."""
    return _declared(SweepRequest.model_fields[name])


class BoltzmannRequest(_Request):
    """POST /jobs/{id}/boltzmann (optional): the DSMC reference of an event-driven job, a sweep
    of DSMC jobs with the job's parameters but method "dsmc".  ``n_particles`` and ``replicas``
    take what SweepRequest's fields of those names take (:func:`sweep_type`), as on the
    server."""
    n_particles: sweep_type("n_particles") | None = Field(
        None, description="particles of each DSMC job (default: the job's own; the server "
        "caps it at ROUGHGAS_MAX_N_PARTICLES_DSMC, 10^7 by default)")
    replicas: sweep_type("replicas") = Field(1, description="independent DSMC runs")


# ------------------------------------------------------------------------- theory queries
class _Query(_Request):
    """A query string; ``endpoint`` is the path it is sent to."""
    endpoint: ClassVar[str] = ""


class _TheoryQuery(_Query):
    theory: TheoryName = Field(
        "consistent", description="the self-consistent variant (the default: the simulations "
        "follow it where the HCS holds), or the paper's equations as printed")
    q: number(ge=0.001, le=2.0 / 3.0) = Field(0.4, description="reduced moment of inertia")


class CriticalQuery(_TheoryQuery):
    """GET /theory/critical: the critical friction coefficients mu1 < mu2."""
    endpoint: ClassVar[str] = "/theory/critical"
    eps: number(ge=0.0, le=1.0) = Field(0.97, description="normal restitution")
    beta0: number(gt=-1.0, le=1.0) = Field(0.44, description="tangential restitution")


class AsymptoteQuery(CriticalQuery):
    """GET /theory/asymptote: the phase and the asymptotic R/T."""
    endpoint: ClassVar[str] = "/theory/asymptote"
    mu: Mu = Field(0.092, description='friction coefficient, or "inf"')
    R0: number(ge=0.0) = Field(0.0, description="initial R/T")


class CurveQuery(AsymptoteQuery):
    """GET /theory/curve: T(tau) and R(tau) on a log grid."""
    endpoint: ClassVar[str] = "/theory/curve"
    beta_min: number(ge=-1.0, le=1.0) = Field(
        -1.0, description="roughness floor (> -1 needs theory consistent)")
    tau_min: number(gt=0.0, le=TAU_MAX) = Field(0.01, description="first time")
    tau_max: number(gt=0.0, le=TAU_MAX) = Field(1e4, description="last time")
    n: integer(ge=2, le=10_000) = Field(100, description="points")


class PhaseDiagramQuery(_TheoryQuery):
    """GET /theory/phase-diagram: mu1(eps) and mu2(eps) at fixed beta0."""
    endpoint: ClassVar[str] = "/theory/phase-diagram"
    beta0: number(gt=-1.0, le=1.0) = Field(0.5, description="tangential restitution")
    eps_min: number(ge=0.0, le=1.0) = Field(0.01, description="smallest eps")
    eps_max: number(ge=0.0, le=1.0) = Field(0.99, description="largest eps")
    eps_points: integer(ge=2, le=1000) = Field(50, description="values of eps")


# ------------------------------------------------------------------------- responses
class StateCounts(_Out):
    queued: int = 0
    running: int = 0
    done: int = 0
    failed: int = 0
    cancelled: int = 0


class SweepOut(_Out):
    id: int
    label: str | None = None
    state: State
    n_jobs: int
    counts: StateCounts
    progress: Float
    seed: int
    priority: int
    cancelled: bool
    created_at: float
    spec: dict[str, Any]


class SweepCreatedOut(_Out):
    sweep: SweepOut
    jobs_new: int
    jobs_reused: int
    job_ids: list[int]
    existing: bool  # the same spec and seed were posted before: this is that sweep


class SweepCancelOut(SweepOut):
    """The sweep after a cancel, and what the call did (nothing, if it had finished)."""
    changed: bool
    jobs_cancelled: int
    message: str


class SweepCurvesOut(_Out):
    """The long-format curves of a sweep's done jobs as columns, with their provenance."""
    sweep_id: int
    theory: TheoryName
    n_rows: int
    columns: dict[str, list[Any]]
    provenance: dict[str, Any]


class Page(_Out):
    """One page of a listing: ``items`` from ``offset``, ``total`` in all."""
    total: int
    limit: int
    offset: int


class SweepPage(Page):
    items: list[SweepOut]


class Progress(_Out):
    tau: Float
    collisions: int
    fraction: Float


class JobOut(_Out):
    id: int
    identity: str
    state: State
    params: dict[str, Any]
    seed: int
    kernel_version: str
    attempts: int
    priority: int
    progress: Progress
    error: str | None
    summary: dict[str, Any] | None
    created_at: float
    started_at: float | None
    finished_at: float | None
    sweep_ids: list[int]


class JobPage(Page):
    items: list[JobOut]


class TheoryPair(_Out):
    T: list[Float] | None = None
    R: list[Float] | None = None
    error: str | None = None


class SimulationCurve(_Out):
    T: list[Float]
    R: list[Float]
    collisions_per_particle: list[Float]
    collisions: list[Float]
    sliding: list[Float]
    sticking: list[Float]
    floored: list[Float]
    tc_elastic: list[Float]


class BoltzmannPart(_Out):
    """One part of a relative deviation from tau_from on: at the last common sample, and its
    largest magnitude."""
    final: Float | None
    max_abs: Float | None


class BoltzmannSpatialPart(BoltzmannPart):
    reference_se_final: Float | None  # the DSMC mean's relative standard error at the end


class BoltzmannQuantitySplit(_Out):
    """1 + total = (1 + closure)(1 + spatial): closure = DSMC/theory - 1, spatial =
    simulation/DSMC - 1, total = simulation/theory - 1."""
    closure: BoltzmannPart
    spatial: BoltzmannPart
    total: BoltzmannPart


class BoltzmannTheorySplit(_Out):
    T: BoltzmannQuantitySplit | None = None
    R: BoltzmannQuantitySplit | None = None
    error: str | None = None


class BoltzmannSpatialSplit(_Out):
    T: BoltzmannSpatialPart
    R: BoltzmannSpatialPart


class BoltzmannSplit(_Out):
    """The split of a job's deviation from each theory (closure, spatial, total)."""
    tau_from: Float
    replicas: int
    spatial: BoltzmannSpatialSplit
    theory: dict[TheoryName, BoltzmannTheorySplit]


class BoltzmannOut(_Out):
    """The Boltzmann-level (DSMC) reference of an event-driven job on its tau grid."""
    tau: list[Float]
    T: list[Float]
    R: list[Float]
    T_se: list[Float]
    R_se: list[Float]
    replicas: int
    job_ids: list[int]
    split: BoltzmannSplit


class CurveOut(_Out):
    job_id: int
    tau: list[Float]
    simulation: SimulationCurve
    theory: dict[str, TheoryPair]
    boltzmann: BoltzmannOut | None = None  # null for a DSMC job, or before a reference is done


class HistogramOut(_Out):
    tau: Float
    quantity: Literal["ln_w", "v"]
    edges: list[Float]
    counts: list[Float]
    excluded: int


class HistogramsOut(_Out):
    job_id: int
    histograms: list[HistogramOut]


class SnapshotOut(_Out):
    tau: Float
    v: list[list[Float]]
    w: list[list[Float]]


class SnapshotsOut(_Out):
    job_id: int
    snapshots: list[SnapshotOut]


class WorkerOut(_Out):
    id: str
    pid: int
    host: str
    last_seen: float
    job_id: int | None


class ExecutorOut(_Out):
    """Where the server runs jobs: local worker processes or a Dask cluster (its fields)."""
    kind: Literal["local", "dask"]
    dispatcher_alive: bool | None = None
    dispatcher_id: str | None = None
    cluster: str | None = None
    scheduler: str | None = None
    scheduler_reachable: bool | None = None
    dashboard: str | None = None
    workers: int | None = None
    threads: int | None = None
    in_flight: int | None = None
    capacity: int | None = None
    error: str | None = None


class HealthOut(_Out):
    status: Literal["ok", "degraded"]
    version: str
    kernel_version: str
    kernel_build: str
    schema_version: int
    workers_alive: int
    workers: list[WorkerOut]
    queue_depth: int
    jobs: StateCounts
    auth: Literal["token", "none"] | None = None
    executor: ExecutorOut


class TheoryCurveOut(_Out):
    theory: TheoryName
    tau: list[Float]
    T: list[Float]
    R: list[Float]


class CriticalOut(_Out):
    theory: TheoryName
    eps: float
    beta0: float
    q: float
    mu1: Float
    mu2: Float


class AsymptoteOut(_Out):
    theory: TheoryName
    phase: Literal["rough", "intermediate", "smooth"]
    zeros: list[Float]
    ratio: Float | None
    reached: Literal["constant_ratio", "surviving_rotation"]
    mu1: Float
    mu2: Float


class PhaseDiagramOut(_Out):
    theory: TheoryName
    beta0: float
    eps: list[Float]
    mu1: list[Float]
    mu2: list[Float]


class Problem(_Out):
    """One entry of a 422 ``detail``: the field, pydantic's message and what is allowed.  The
    server documents it as FastAPI's ``ValidationError`` (loc, msg, type) and adds ``field`` and
    ``allowed``."""
    loc: list[str | int]
    msg: str
    type: str
    field: str | None = None
    allowed: str | None = None


# ------------------------------------------------------------------------- field facts
def _bounds(metadata: Iterable[Any]) -> Bounds | None:
    return next((m for m in metadata if isinstance(m, Bounds)), None)


def list_item(annotation: Any) -> Any:
    """The item type of a list annotation (Optional unwrapped), or None."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is list:
        return args[0]
    if len(args) == 1 and typing.get_origin(annotation) is not Literal:
        return list_item(args[0])
    return None


def _item_text(item: Any) -> str | None:
    """What one value of a list allows: 'in [0, 1]', '"done" or "failed"', 'at most 100
    characters', 'a JSON list of at most 100 values in [0, 1e+12]' (a set of times)."""
    if typing.get_origin(item) is Literal:
        return " or ".join(f'"{c}"' for c in typing.get_args(item))
    base, meta = ((typing.get_args(item)[0], typing.get_args(item)[1:])
                  if typing.get_origin(item) is Annotated else (item, ()))
    bounds = _bounds(meta)
    inner = list_item(base)
    if inner is not None:
        most = f" of at most {bounds.max_length}" if bounds and bounds.max_length else ""
        each = _item_text(inner)
        return f"a JSON list{most} values" + (f" {each}" if each else "")
    text = bounds.text() if bounds is not None else None
    if text is None:
        return None
    return text if text.startswith("at most") else f"in {text}"


def allowed(model: type[BaseModel], name: str) -> str | None:
    """What the server allows for ``model``'s field ``name``, in its words ("each value in
    [0, 1]", "integer in [2, 10000]", '"smooth" or "rough"'); None if nothing is known."""
    field = model.model_fields.get(name)
    if field is None:
        return None
    item = list_item(field.annotation)
    if item is not None:
        text = _item_text(item)
        return f"each value {text}" if text else None
    if typing.get_origin(field.annotation) is Literal:
        return " or ".join(f'"{c}"' for c in typing.get_args(field.annotation))
    if field.annotation is bool:
        return "true or false"
    kind, metadata = _unwrapped(field.annotation, field.metadata)
    bounds = _bounds(metadata)
    text = bounds.text() if bounds is not None else None
    return f"integer in {text}" if text and kind is int else text


def _unwrapped(annotation: Any, metadata: Iterable[Any]) -> tuple[Any, list[Any]]:
    """An optional type with its bounds inside, Annotated[X, ...] | None, as X and the
    metadata inside (then ``metadata``); any other type as it is."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if (typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1
            and typing.get_origin(args[0]) is Annotated):
        kind, *inner = typing.get_args(args[0])
        return kind, [*inner, *metadata]
    return annotation, list(metadata)


def grid_axes(model: type[BaseModel] = SweepRequest) -> list[str]:
    """The names of the model's grid axes, in field order."""
    return [n for n, f in model.model_fields.items() if GRID_AXIS in f.metadata]


# ------------------------------------------------------------------------- the job search
def job_params(model: type[BaseModel] = SweepRequest) -> list[str]:
    """The sweep's fields that are job parameters (every field not marked SWEEP_ONLY), in
    field order: the grid axes and the common settings."""
    return [n for n, f in model.model_fields.items() if SWEEP_ONLY not in f.metadata]


def _value_type(field: FieldInfo) -> Any:
    """One value of a job parameter as its sweep field declares it: the item type of a grid
    axis, else the field's own type with its bounds (a set of times: a list)."""
    if GRID_AXIS in field.metadata:
        return list_item(field.annotation)
    return _declared(field)


def _is_number(kind: Any) -> bool:
    while typing.get_origin(kind) is Annotated:
        kind = typing.get_args(kind)[0]
    return kind in (int, float)


def _sets(v: Any) -> Any:
    """The values of a set-of-times filter: one set (a list of times, or its JSON text) is a
    list of one set; a list of sets stays as it is."""
    v = plain(v)
    if isinstance(v, str) or not isinstance(v, Iterable):
        return [v]
    v = list(v)
    return v if v and all(isinstance(x, (list, tuple, str)) or hasattr(x, "tolist")
                          for x in v) else [v]


def _json_list(v: Any) -> Any:
    return json.loads(v) if isinstance(v, str) else plain(v)


def _filter_fields(model: type[BaseModel] = SweepRequest) -> dict[str, Any]:
    """The filters of GET /jobs from the job parameters of ``model``, as the server makes them
    from its own: ``<name>`` (one value or a list: any of them; a set of times is one JSON
    list) and, for numbers, ``<name>_min`` and ``<name>_max`` (a parameter's own name wins over
    a range of another)."""
    names = job_params(model)
    fields: dict[str, Any] = {}
    for name in names:
        info = model.model_fields[name]
        kind = _value_type(info)
        if GRID_AXIS not in info.metadata and list_item(info.annotation) is not None:  # times
            one = Annotated[kind, BeforeValidator(_json_list),
                            PlainSerializer(lambda v: json.dumps(v), return_type=str)]
            values: Any = Annotated[list[one], BeforeValidator(_sets)]
        else:
            values = Annotated[list[kind], BeforeValidator(_listify)]
        fields[name] = (values, Field(None, description=f"{info.description}: only jobs with "
                                      "this value (a list: any of them)"))
        if not _is_number(kind):
            continue
        for end, word in (("min", "at least"), ("max", "at most")):
            if f"{name}_{end}" not in names:
                fields[f"{name}_{end}"] = (kind, Field(
                    None, description=f"only jobs with {name} {word} this"))
    return fields


class _JobSearch(_Query):
    """The filters of GET /jobs that are not job parameters, the sort and the page.  A filter
    left out (None) is not sent."""
    endpoint: ClassVar[str] = "/jobs"
    limit: integer(ge=1, le=500) = Field(50, description="page size")
    offset: integer(ge=0, le=2**62) = Field(0, description="jobs to skip")
    state: Annotated[list[State], BeforeValidator(_listify)] = Field(
        None, description="only jobs in one of these states")
    sweep: integer(ge=1, le=2**63 - 1) = Field(None, description="only the jobs of this sweep")
    kernel_version: Annotated[list[Annotated[str, Bounds(max_length=100)]],
                              BeforeValidator(_listify)] = Field(
        None, description="only jobs run by one of these kernel versions")
    sort: Annotated[str, Bounds(max_length=100)] = Field(
        "id", description="KEY or -KEY (descending), KEY one of id, created_at, started_at, "
        "finished_at or a job parameter; then by id; jobs without a value last")


#: GET /jobs: a filter per job parameter of SweepRequest (a new parameter is a new filter),
#: state, sweep, kernel_version, the sort and the page
_PARAM_FILTERS = _filter_fields()
JobQuery = create_model(
    "JobQuery", __base__=_JobSearch, __doc__="The query string of GET /jobs: filters (all must "
    "hold), a sort and a page.", **_PARAM_FILTERS)
#: the filters on job parameters (``eps``, ``eps_min``, ``eps_max``, ``mu``, ...), in order
PARAM_FILTERS = tuple(_PARAM_FILTERS)
#: the page of JobQuery (Client.pages sets it)
PAGE_FIELDS = ("limit", "offset")


REQUEST_MODELS: tuple[type[BaseModel], ...] = (SweepRequest, BoltzmannRequest)
QUERY_MODELS: tuple[type[_Query], ...] = (CurveQuery, CriticalQuery, AsymptoteQuery,
                                          PhaseDiagramQuery, JobQuery)
RESPONSE_MODELS: tuple[type[BaseModel], ...] = (
    StateCounts, SweepOut, SweepCreatedOut, SweepCancelOut, SweepCurvesOut, SweepPage, Progress,
    JobOut, JobPage, TheoryPair, SimulationCurve, BoltzmannPart, BoltzmannSpatialPart,
    BoltzmannQuantitySplit, BoltzmannTheorySplit, BoltzmannSpatialSplit, BoltzmannSplit,
    BoltzmannOut, CurveOut, HistogramOut, HistogramsOut, SnapshotOut, SnapshotsOut, WorkerOut,
    ExecutorOut, HealthOut, TheoryCurveOut, CriticalOut, AsymptoteOut, PhaseDiagramOut)
