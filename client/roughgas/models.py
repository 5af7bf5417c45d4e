"""pydantic v2 models of the roughgas HTTP API, mirroring the server's OpenAPI schema.

The client imports nothing from the service: these models are written from the schema the server
publishes at ``/openapi.json``, and ``tests/client/test_models.py`` compares them with it (field
names, types, required-ness, and the defaults of requests), so the two cannot drift apart
silently.  Every class here has the name of the server's schema it mirrors.

Three groups:

* ``REQUEST_MODELS``: bodies the client sends (``SweepRequest``).  They carry the server's types
  and defaults but **not** its bounds: the server is the one authority on what is allowed (its
  caps are configurable), and its 422 answer names the field and the allowed range.  Locally they
  only normalize: one value where a list belongs becomes a list, numpy arrays become lists,
  ``mu`` takes ``math.inf`` or ``"inf"`` and is sent as ``"inf"``.
* ``QUERY_MODELS``: query strings of the theory endpoints (``endpoint`` names the path).
* ``RESPONSE_MODELS``: what the server answers.  Floats the server may write as ``"inf"``,
  ``"-inf"`` or ``null`` (NaN) are read back as float (``Float``).  Unknown extra fields are kept
  (``extra="allow"``), so a newer server does not break an older client.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, PlainSerializer, WithJsonSchema

__all__ = ["Float", "State", "TheoryName", "SweepRequest", "StateCounts", "SweepOut",
           "SweepCreatedOut", "SweepPage", "Progress", "JobOut", "JobPage", "TheoryPair",
           "SimulationCurve", "CurveOut", "HistogramOut", "HistogramsOut", "SnapshotOut",
           "SnapshotsOut", "WorkerOut", "ExecutorOut", "HealthOut", "TheoryCurveOut",
           "CriticalOut", "AsymptoteOut", "PhaseDiagramOut", "CriticalQuery", "AsymptoteQuery", "CurveQuery",
           "PhaseDiagramQuery", "Problem", "REQUEST_MODELS", "QUERY_MODELS", "RESPONSE_MODELS",
           "parse_float"]

_INF = ("inf", "+inf", "infinity", "+infinity")


# ------------------------------------------------------------------------- value types
def parse_float(v: Any) -> Any:
    """A float as the server writes it: "inf"/"-inf" for infinities, null for NaN."""
    if v is None:
        return math.nan
    if isinstance(v, str):
        s = v.strip().lower()
        if s in _INF:
            return math.inf
        if s in ("-inf", "-infinity"):
            return -math.inf
        if s == "nan":
            return math.nan
    return v


#: a response float: a JSON number, "inf", "-inf", or null (NaN)
Float = Annotated[float, BeforeValidator(parse_float),
                  WithJsonSchema({"anyOf": [{"type": "number"}, {"enum": ["inf", "-inf"]},
                                            {"type": "null"}]})]


def _listify(v: Any) -> Any:
    """One value -> [value]; numpy arrays, tuples, ranges... -> list."""
    if isinstance(v, (str, bytes, dict)):
        return [v]
    if hasattr(v, "tolist"):  # numpy array or numpy scalar
        v = v.tolist()
    if isinstance(v, (list, tuple, set, frozenset, range)):
        return list(v)
    return [v]


def _mu_in(v: Any) -> Any:
    if isinstance(v, str):
        s = v.strip().lower()
        if s in _INF:
            return math.inf
        try:
            return float(s)
        except ValueError:
            raise ValueError(f'mu must be a number >= 0 or "inf", got {v!r}') from None
    if hasattr(v, "item"):  # numpy scalar
        v = v.item()
    return v


def _mu_out(v: float) -> float | str:
    return "inf" if v == math.inf else v


#: mu in a request body: a number, math.inf or "inf"; sent as "inf" when infinite
MuValue = Annotated[float, BeforeValidator(_mu_in),
                    PlainSerializer(_mu_out, return_type=Any, when_used="always"),
                    WithJsonSchema({"anyOf": [{"type": "number"}, {"const": "inf"}]})]
#: mu in a query string: the same conversion and schema as in a request body
MuQuery = MuValue
FloatList = Annotated[list[float], BeforeValidator(_listify)]
MuList = Annotated[list[MuValue], BeforeValidator(_listify)]
State = Literal["queued", "running", "done", "failed", "cancelled"]
TheoryName = Literal["paper", "consistent"]


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Out(BaseModel):
    model_config = ConfigDict(extra="allow")


# ------------------------------------------------------------------------- requests
class SweepRequest(_Request):
    """POST /sweeps.  The grid is eps x mu x beta0 x beta_min x cohesion x replicas; every other
    field is common to all jobs.  Defaults are the server's (the paper's soda-lime glass)."""

    label: str | None = None
    eps: FloatList = [0.97]
    mu: MuList = [0.092]
    beta0: FloatList = [0.44]
    beta_min: FloatList = [-1.0]
    cohesion: FloatList = [0.0]
    n_particles: int = 3250
    volume_fraction: float = 0.101
    q: float = 0.4
    tau_min: float = 0.01
    tau_max: float = 1e4
    samples: int = 100
    histogram_taus: FloatList = []
    histogram_bins: int = 50
    snapshot_taus: FloatList = []
    t_c: float = 1e-5
    tc_mode: Literal["smooth", "rough"] = "smooth"
    equilibration: float = 200.0
    replicas: int = 1
    seed: int = 1
    priority: int = 0
    force: bool = False


class _TheoryQuery(_Request):
    endpoint: ClassVar[str] = ""
    theory: TheoryName = "paper"
    q: float = 0.4


class CriticalQuery(_TheoryQuery):
    """GET /theory/critical: the critical friction coefficients mu1 < mu2."""
    endpoint: ClassVar[str] = "/theory/critical"
    eps: float = 0.97
    beta0: float = 0.44


class AsymptoteQuery(CriticalQuery):
    """GET /theory/asymptote: the phase and the asymptotic R/T."""
    endpoint: ClassVar[str] = "/theory/asymptote"
    mu: MuQuery = 0.092
    R0: float = 0.0


class CurveQuery(AsymptoteQuery):
    """GET /theory/curve: T(tau) and R(tau) on a log grid."""
    endpoint: ClassVar[str] = "/theory/curve"
    beta_min: float = -1.0
    tau_min: float = 0.01
    tau_max: float = 1e4
    n: int = 100


class PhaseDiagramQuery(_TheoryQuery):
    """GET /theory/phase-diagram: mu1(eps) and mu2(eps) at fixed beta0."""
    endpoint: ClassVar[str] = "/theory/phase-diagram"
    beta0: float = 0.5
    eps_min: float = 0.01
    eps_max: float = 0.99
    eps_points: int = 50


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


class _Page(_Out):
    total: int
    limit: int
    offset: int


class SweepPage(_Page):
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


class JobPage(_Page):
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


class CurveOut(_Out):
    job_id: int
    tau: list[Float]
    simulation: SimulationCurve
    theory: dict[str, TheoryPair]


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
    status: Literal["ok"]
    version: str
    kernel_version: str
    kernel_build: str
    schema_version: int
    workers_alive: int
    workers: list[WorkerOut]
    queue_depth: int
    jobs: StateCounts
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


REQUEST_MODELS: tuple[type[BaseModel], ...] = (SweepRequest,)
QUERY_MODELS: tuple[type[_TheoryQuery], ...] = (CurveQuery, CriticalQuery, AsymptoteQuery,
                                                PhaseDiagramQuery)
RESPONSE_MODELS: tuple[type[BaseModel], ...] = (
    StateCounts, SweepOut, SweepCreatedOut, SweepPage, Progress, JobOut, JobPage, TheoryPair,
    SimulationCurve, CurveOut, HistogramOut, HistogramsOut, SnapshotOut, SnapshotsOut, WorkerOut,
    ExecutorOut, HealthOut, TheoryCurveOut, CriticalOut, AsymptoteOut, PhaseDiagramOut)
