"""pydantic v2 models of the HTTP API: the sweep request, responses and query strings.

``SweepRequest`` is ``params.SweepParameters`` (where every sweep field is declared, once) with
the configurable caps (jobs per sweep, n_particles, tau_max, samples, snapshot size) and the
kernel's own check of every grid point (``binding.check_params``: volume_fraction against
n_particles, beta_min against beta0); ``expand`` turns a valid request into job specs.  Every
problem is an ``InputError`` naming the field and what is allowed.

``ALLOWED`` (body fields) and ``QUERY_ALLOWED`` (query strings and path parameters) say, per
field, what is accepted; they are derived from the fields' declarations (params.allowed_text)
and the API puts them beside pydantic's own messages.  Non-finite floats in responses are
written by one rule, ``json_float``.
"""
from __future__ import annotations

import functools
import math
from typing import Annotated, Any, Literal

from fastapi import Path, Query
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer,
                      WithJsonSchema, create_model, field_validator, model_validator)
from pydantic.fields import FieldInfo

from . import binding
from .analysis import CURVE_FIELDS
from .errors import InputError, number_text
from .jobs import JobSpec, replica_seed
from .params import (ALLOWED, GRID_AXES, INF_WORDS, MU_SCHEMA, MU_TEXT, Allowed,
                     SweepParameters, allowed_table, allowed_text, integer, kernel_kwargs,
                     mu_out, mu_value, real)
from .settings import Settings


def _cap(field: str, value: float, cap: float, env: str, allowed: str) -> InputError:
    return InputError(field, f"{number_text(value)} exceeds the cap {number_text(cap)} "
                      f"(ROUGHGAS_{env})", allowed)


def _check_point(point: dict[str, Any]) -> None:
    """The kernel's own check of one grid point (rg_params_check)."""
    try:
        binding.check_params(**kernel_kwargs(point))
    except binding.KernelParamError as exc:  # until the binding raises InputError itself
        field, _, message = exc.message.partition(": ")
        raise InputError(field if field in ALLOWED else "params", message) from None


class SweepRequest(SweepParameters):
    """POST /sweeps.  Grid axes take a list of values; the grid is their cross product,
    times ``replicas``; the other settings are common to all jobs."""

    def check_caps(self, settings: Settings) -> None:
        """InputError if the request exceeds a configured cap (ROUGHGAS_MAX_*)."""
        n, most = self.n_jobs(), settings.max_jobs_per_sweep
        if n > most:
            grid = " x ".join(f"len({a})" for a in GRID_AXES)
            raise InputError("replicas", f"too many jobs: {grid} x replicas = {n} > {most} "
                             "(ROUGHGAS_MAX_JOBS_PER_SWEEP)", f"at most {most} jobs per sweep")
        if self.n_particles > settings.max_n_particles:
            raise _cap("n_particles", self.n_particles, settings.max_n_particles,
                       "MAX_N_PARTICLES", f"integer in [2, {settings.max_n_particles}]")
        if self.tau_max > settings.max_tau_max:
            raise _cap("tau_max", self.tau_max, settings.max_tau_max, "MAX_TAU_MAX",
                       f"(0, {settings.max_tau_max:g}]")
        if self.samples > settings.max_samples:
            raise _cap("samples", self.samples, settings.max_samples, "MAX_SAMPLES",
                       f"integer in [2, {settings.max_samples}]")
        values = self.n_particles * len(set(self.snapshot_taus))
        most = settings.max_snapshot_values
        if values > most:
            raise InputError("snapshot_taus", f"n_particles x len(snapshot_taus) = {values} "
                             f"exceeds the cap {most} (ROUGHGAS_MAX_SNAPSHOT_VALUES)",
                             f"n_particles x len(snapshot_taus) <= {most}")

    def expand(self, settings: Settings, kernel_version: str) -> list[JobSpec]:
        """Job specs for every grid point and replica (replica seeds: jobs.replica_seed),
        after the caps and the kernel's parameter check; InputError if anything is out."""
        self.check_caps(settings)
        points = self.points()
        for p in points:
            _check_point(p)
        seeds = [replica_seed(self.seed, r) for r in range(self.replicas)]
        return [JobSpec(params=p, seed=s, kernel_version=kernel_version, priority=self.priority)
                for p in points for s in seeds]


# ------------------------------------------------------------------------- JSON floats
def json_float(v: float) -> float | str | None:
    """A float as the API writes it: finite as it is, inf -> "inf", -inf -> "-inf", NaN -> null."""
    if not isinstance(v, float) or math.isfinite(v):
        return v
    return None if math.isnan(v) else ("inf" if v > 0 else "-inf")


#: a response float that may be non-finite: documented as number | "inf" | "-inf" | null
SafeFloat = Annotated[float, PlainSerializer(json_float, return_type=Any, when_used="json"),
                      WithJsonSchema({"anyOf": [{"type": "number"},
                                                {"enum": ["inf", "-inf"]},
                                                {"type": "null"}]}, mode="serialization")]
JobState = Literal["queued", "running", "done", "failed", "cancelled"]


# ------------------------------------------------------------------------- responses
class StateCounts(BaseModel):
    queued: int = 0
    running: int = 0
    done: int = 0
    failed: int = 0
    cancelled: int = 0


class SweepOut(BaseModel):
    id: int
    label: str | None = None
    state: JobState
    n_jobs: int
    counts: StateCounts
    progress: SafeFloat = Field(description="fraction done: finished jobs plus the log-time "
                                "progress of running ones, over n_jobs")
    seed: int
    priority: int
    cancelled: bool
    created_at: float
    spec: dict[str, Any]


class SweepCreatedOut(BaseModel):
    sweep: SweepOut
    jobs_new: int
    jobs_reused: int
    job_ids: list[int]


class Page(BaseModel):
    total: int
    limit: int
    offset: int


class SweepPage(Page):
    items: list[SweepOut]


class Progress(BaseModel):
    tau: SafeFloat
    collisions: int
    fraction: SafeFloat


class JobOut(BaseModel):
    id: int
    identity: str
    state: JobState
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


class TheoryPair(BaseModel):
    T: list[SafeFloat] | None = None
    R: list[SafeFloat] | None = None
    error: str | None = None


#: the columns of a job's curve after tau (analysis.CURVE_FIELDS, the one list of them)
SimulationCurve = create_model(
    "SimulationCurve", __doc__="A job's recorded curve on its tau grid.",
    **{name: (list[SafeFloat], ...) for name in CURVE_FIELDS[1:]})


class CurveOut(BaseModel):
    job_id: int
    tau: list[SafeFloat]
    simulation: SimulationCurve
    theory: dict[str, TheoryPair]


class HistogramOut(BaseModel):
    tau: SafeFloat
    quantity: Literal["ln_w", "v"]
    edges: list[SafeFloat]
    counts: list[SafeFloat]
    excluded: int


class HistogramsOut(BaseModel):
    job_id: int
    histograms: list[HistogramOut]


class SnapshotOut(BaseModel):
    tau: SafeFloat
    v: list[list[SafeFloat]]
    w: list[list[SafeFloat]]


class SnapshotsOut(BaseModel):
    job_id: int
    snapshots: list[SnapshotOut]


class WorkerOut(BaseModel):
    id: str
    pid: int
    host: str
    last_seen: float
    job_id: int | None


class HealthOut(BaseModel):
    status: Literal["ok"]
    version: str
    kernel_version: str
    kernel_build: str = Field(description="fingerprint of the kernel build linked in")
    schema_version: int
    workers_alive: int
    workers: list[WorkerOut]
    queue_depth: int = Field(description="jobs queued")
    jobs: StateCounts
    auth: Literal["token", "none"] | None = Field(
        None, description='"token": submitting and cancelling need the bearer token; "none": '
        "they do not (ROUGHGAS_API_TOKEN unset or empty)")


# ------------------------------------------------------------------------- theory queries
TheoryName = Literal["paper", "consistent"]
_SWEEP = SweepParameters.model_fields
#: numbers from a query string (text, so not strict)
qreal, qint = functools.partial(real, strict=False), functools.partial(integer, strict=False)


def _like(name: str, kind: Any) -> Any:
    """A query field meaning what the sweep field ``name`` means (its description), as one
    value of ``kind``."""
    return Annotated[kind, Field(description=_SWEEP[name].description)]


def _default(name: str) -> Any:
    """The sweep field's default (its first value for a grid axis): the paper's case."""
    default = _SWEEP[name].default
    return default[0] if isinstance(default, list) else default


def _mu_query(v: Any) -> Any:
    """mu from a query string: a number, or "inf" (a number beyond the float range, 1e400, is
    refused as it is in a JSON body: infinity is "inf")."""
    if isinstance(v, str) and v.strip().lower() not in INF_WORDS:
        shown = v if len(v) <= 24 else v[:12] + "..."
        try:
            v = float(v)
        except ValueError:
            raise InputError("mu", f'mu must be a number >= 0 or "inf", got {shown!r}') from None
        if math.isinf(v):
            raise InputError("mu", f'mu must be a number >= 0 or "inf", got {shown!r}, beyond '
                             "the range of a number") from None
    return mu_value(v)


MuQuery = Annotated[float, BeforeValidator(_mu_query),
                    PlainSerializer(mu_out, return_type=Any, when_used="always"),
                    WithJsonSchema({**MU_SCHEMA, "default": _default("mu")}),
                    Allowed(text=MU_TEXT)]


class _TheoryQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")
    theory: Annotated[TheoryName, Field(description="the variant of the HCS theory")] = "paper"
    q: _like("q", qreal(0.0, 1.0, lo_open=True)) = _default("q")


class CriticalQuery(_TheoryQuery):
    eps: _like("eps", qreal(0.0, 1.0)) = _default("eps")
    beta0: _like("beta0", qreal(-1.0, 1.0, lo_open=True)) = _default("beta0")


class AsymptoteQuery(CriticalQuery):
    mu: _like("mu", MuQuery) = _default("mu")
    R0: Annotated[qreal(0.0, math.inf), Field(description="R(0)/T(0), the initial ratio")
                  ] = 0.0


class CurveQuery(AsymptoteQuery):
    beta_min: _like("beta_min", qreal(-1.0, 1.0)) = _default("beta_min")
    tau_min: _like("tau_min", qreal(0.0, 1e12, lo_open=True)) = _default("tau_min")
    tau_max: _like("tau_max", qreal(0.0, 1e12, lo_open=True)) = _default("tau_max")
    n: Annotated[qint(2, 10_000), Field(description="number of log-spaced times")] = 100

    @model_validator(mode="after")
    def _cross(self) -> "CurveQuery":
        if not self.tau_min < self.tau_max:
            raise InputError("tau_min", f"must be < tau_max = {self.tau_max:g}, got "
                             f"{self.tau_min:g}", f"(0, {self.tau_max:g})")
        if self.beta_min > self.beta0:
            raise InputError("beta_min", f"must be in [-1, beta0] = [-1, {self.beta0:g}], "
                             f"got {self.beta_min:g}", f"[-1, {self.beta0:g}]")
        if self.beta_min > -1.0 and self.theory != "consistent":
            raise InputError("beta_min", "a roughness floor > -1 needs theory=consistent",
                             "-1 unless theory=consistent")
        return self


class PhaseDiagramQuery(_TheoryQuery):
    beta0: _like("beta0", qreal(-1.0, 1.0, lo_open=True)) = 0.5
    eps_min: Annotated[qreal(0.0, 1.0), Field(description="smallest eps")] = 0.01
    eps_max: Annotated[qreal(0.0, 1.0), Allowed(note=" and >= eps_min"),
                       Field(description="largest eps")] = 0.99
    eps_points: Annotated[qint(2, 1000), Allowed(note=" and <= ROUGHGAS_MAX_PHASE_DIAGRAM_POINTS"),
                          Field(description="number of eps values")] = 50

    @field_validator("eps_max")
    @classmethod
    def _order(cls, v: float, info) -> float:
        lo = info.data.get("eps_min")
        if lo is not None and v < lo:
            raise InputError("eps_max", f"must be >= eps_min = {lo:g}, got {v:g}",
                             f"[{lo:g}, 1]")
        return v


# ------------------------------------------------------------------------- listings, ids
class ListQuery(BaseModel):
    """The query string of a listing: a state to keep, and a page."""
    state: Annotated[JobState | None, Field(description="only items in this state")] = None
    limit: Annotated[qint(1, 500), Field(description="page size")] = 50
    offset: Annotated[qint(0, 2**62), Field(description="items to skip")] = 0


CurveFormat = Annotated[Literal["json", "csv"], Query(description="json or csv")]
JobId = Annotated[int, Path(ge=1, le=2**63 - 1, description="job id")]
SweepId = Annotated[int, Path(ge=1, le=2**63 - 1, description="sweep id")]

#: what each query-string and path parameter accepts, as text
QUERY_ALLOWED = {**allowed_table(CurveQuery, PhaseDiagramQuery, ListQuery),
                 **{name: allowed_text(FieldInfo.from_annotation(kind)) for name, kind in
                    (("format", CurveFormat), ("job_id", JobId), ("sweep_id", SweepId))}}


class TheoryCurveOut(BaseModel):
    theory: TheoryName
    tau: list[SafeFloat]
    T: list[SafeFloat]
    R: list[SafeFloat]


class CriticalOut(BaseModel):
    theory: TheoryName
    eps: float
    beta0: float
    q: float
    mu1: SafeFloat
    mu2: SafeFloat


class AsymptoteOut(BaseModel):
    theory: TheoryName
    phase: Literal["rough", "intermediate", "smooth"]
    zeros: list[SafeFloat]
    ratio: SafeFloat | None
    reached: Literal["constant_ratio", "surviving_rotation"]
    mu1: SafeFloat
    mu2: SafeFloat


class PhaseDiagramOut(BaseModel):
    theory: TheoryName
    beta0: float
    eps: list[SafeFloat]
    mu1: list[SafeFloat]
    mu2: list[SafeFloat]
