"""pydantic v2 models of the HTTP API: the sweep request, responses and query strings.

``SweepRequest`` is ``params.SweepParameters`` (where every sweep field is declared, once) with
the configurable caps (jobs per sweep, n_particles, tau_max, samples, snapshot size) and the
kernel's own check of every grid point (``binding.check_params``: volume_fraction against
n_particles, beta_min against beta0); ``expand`` turns a valid request into job specs.  Every
problem is an ``InputError`` naming the field and what is allowed.

Every query string is a ``QueryModel``, which forbids what it does not declare: an unknown query
parameter is a 422 naming it, on every route alike.  ``JobQuery`` (GET /jobs) is made from the
job parameters of params.py: a filter ``<name>`` for each (any of the values given) and
``<name>_min``, ``<name>_max`` for the numbers, every value validated by the parameter's own
type and bounds, so that a new parameter is a new, documented filter.

``ALLOWED`` (body fields) and ``QUERY_ALLOWED`` (query strings and path parameters) say, per
field, what is accepted; they are derived from the fields' declarations (params.allowed_text)
and the API puts them beside pydantic's own messages.  Non-finite floats in responses are
written by one rule, ``json_float``.
"""
from __future__ import annotations

import functools
import json
import math
from typing import Annotated, Any, Literal, get_args

from fastapi import Path
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer,
                      ValidationError, WithJsonSchema, WrapValidator, create_model,
                      field_validator, model_validator)
from pydantic.fields import FieldInfo

from . import binding
from .analysis import AGREES_CRITERION, CURVE_FIELDS, DEFAULT_THEORY, LATE_TAU_MIN
from .boltzmann import MAX_RUNS as BOLTZMANN_MAX_RUNS
from .errors import InputError, number_text
from .jobs import (JOB_SORT_COLUMNS, JobFilters, JobSort, JobSpec, job_filters, job_sort,
                   replica_seed)
from .params import (ALLOWED, GRID_AXES, INF_WORDS, JOB_DEFAULTS, JOB_PARAMS, KERNEL_MAX_Q,
                     KERNEL_MIN_Q, MU_SCHEMA, MU_TEXT, TIME_SETS, Allowed, SweepParameters,
                     allowed_table, allowed_text, integer, kernel_kwargs, mu_out, mu_value, real,
                     scalar_type, sweep_type)
from .settings import Settings


def _cap(field: str, value: float, cap: float, env: str, allowed: str) -> InputError:
    return InputError(field, f"{number_text(value)} exceeds the cap {number_text(cap)} "
                      f"(ROUGHGAS_{env})", allowed)


def _check_point(point: dict[str, Any]) -> None:
    """The kernel's own check of one grid point (rg_params_check)."""
    binding.check_params(**kernel_kwargs(point))  # KernelParamError is an InputError


class SweepRequest(SweepParameters):
    """POST /sweeps.  Grid axes take a list of values; the grid is their cross product,
    times ``replicas``; the other settings are common to all jobs."""

    def check_caps(self, settings: Settings) -> None:
        """InputError if the request exceeds a configured cap (ROUGHGAS_MAX_*)."""
        if self.n_jobs() > settings.max_jobs_per_sweep:
            raise self._too_many_jobs(settings.max_jobs_per_sweep)
        caps = {"edmd": (settings.max_n_particles, "MAX_N_PARTICLES"),
                "dsmc": (settings.max_n_particles_dsmc, "MAX_N_PARTICLES_DSMC")}
        for method in self.method:
            most, env = caps[method]
            if self.n_particles > most:
                raise _cap("n_particles", self.n_particles, most, env,
                           f"integer in [2, {most}] for method {method}")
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

    def _too_many_jobs(self, most: int) -> InputError:
        """The error of a sweep over the cap of ``most`` jobs: the grid axes with their lengths
        and product, times the replicas ("grid eps x mu x beta0 x beta_min x cohesion x method =
        3 x 2 x 1 x 1 x 1 x 1 = 6 points x replicas 4 = 24 jobs > 20").  It names the longest
        axis when the grid alone is over the cap, else ``replicas`` (with the most this grid
        allows)."""
        lengths = {a: len(getattr(self, a)) for a in GRID_AXES}
        points = math.prod(lengths.values())
        message = (f"too many jobs: grid {' x '.join(lengths)} = "
                   f"{' x '.join(map(str, lengths.values()))} = {points} points x replicas "
                   f"{self.replicas} = {points * self.replicas} jobs > {most} "
                   "(ROUGHGAS_MAX_JOBS_PER_SWEEP)")
        if points > most:
            return InputError(max(lengths, key=lengths.get), message,
                              f"at most {most} grid points (and jobs) per sweep")
        return InputError("replicas", message, f"integer in [1, {most // points}] for this grid "
                          f"of {points} points (at most {most} jobs per sweep)")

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


class BoltzmannRequest(BaseModel):
    """POST /jobs/{id}/boltzmann (the body is optional): queue the Boltzmann-level reference of
    an event-driven job, a sweep of DSMC jobs with the job's parameters but method "dsmc".
    ``n_particles`` and ``replicas`` take what the sweep's fields of those names take
    (params.sweep_type: the same bounds, and so the same 422 ``allowed`` texts); the sweep's
    caps then apply to its jobs (SweepRequest.check_caps: ROUGHGAS_MAX_N_PARTICLES_DSMC)."""
    model_config = ConfigDict(extra="forbid")

    n_particles: Annotated[sweep_type("n_particles") | None, Field(
        description="particles of each DSMC job (default: the job's own); DSMC takes many more "
                    "than the event-driven method, up to ROUGHGAS_MAX_N_PARTICLES_DSMC")] = None
    replicas: Annotated[sweep_type("replicas"), Field(
        description="independent DSMC runs, with seeds derived from the sweep seed 1")] = 1

    def sweep(self, job_id: int, params: dict[str, Any], priority: int) -> SweepRequest:
        """The sweep of the reference of job ``job_id`` (its stored ``params`` and
        ``priority``): one grid point, the job's, with method "dsmc", labelled "Boltzmann
        (DSMC) reference of job <id>", seed 1 (the default), so that posting it again finds
        the same sweep (Catalog.create_sweep)."""
        body = {k: [v] if k in GRID_AXES else v for k, v in params.items() if k in JOB_PARAMS}
        body.update(method=["dsmc"], replicas=self.replicas, priority=priority,
                    label=f"Boltzmann (DSMC) reference of job {job_id}")
        if self.n_particles is not None:
            body["n_particles"] = self.n_particles
        return SweepRequest(**body)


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
TheoryName = Literal["paper", "consistent"]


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
    existing: bool = Field(description="true when the same sweep (same spec and seed) was "
                           "posted before and is returned with its jobs (status 200, not 201)")


class SweepCancelOut(SweepOut):
    """The sweep after POST /sweeps/{id}/cancel, and what the call did."""
    changed: bool = Field(description="false when the sweep had finished (done, failed or "
                          "cancelled) and nothing changed")
    jobs_cancelled: int = Field(description="jobs this call cancelled (the others had finished "
                                "or are still held by another sweep)")
    message: str = Field(description="what happened, in words")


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


SUMMARY_TEXT = (
    "the summary of a done job (null before): final values, collision counts, the late "
    "exponents with their window (exponents.window), the measured behaviour (measured), per "
    "theory (theory.paper, theory.consistent) the predicted phase and class (reached), agrees "
    "and the relative deviations, and verdict: {theory, agrees, measured, reached} for the "
    f"{DEFAULT_THEORY} theory. " + AGREES_CRITERION)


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
    summary: dict[str, Any] | None = Field(description=SUMMARY_TEXT)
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


class BoltzmannPart(BaseModel):
    """One part of a deviation, a relative one (0.01 is 1 %), from tau_from on."""
    final: SafeFloat | None = Field(description="at the last sample where the simulation, the "
                                    "DSMC reference and the theory all have a value > 0")
    max_abs: SafeFloat | None = Field(description="the largest magnitude over those samples")


class BoltzmannSpatialPart(BoltzmannPart):
    reference_se_final: SafeFloat | None = Field(
        description="the DSMC reference's relative standard error at the last sample (null "
                    "with one DSMC replica): how much of a spatial part is noise")


class BoltzmannQuantitySplit(BaseModel):
    """The deviation of the simulation from one theory in one quantity, factored:
    1 + total = (1 + closure)(1 + spatial) at every sample."""
    closure: BoltzmannPart = Field(description="DSMC / theory - 1: the error of the theory's "
                                   "Gaussian closure (DSMC has the theory's molecular chaos, "
                                   "not its closure)")
    spatial: BoltzmannPart = Field(description="simulation / DSMC - 1: what the homogeneous "
                                   "Boltzmann-Enskog level misses (velocity correlations, "
                                   "clustering, vortices)")
    total: BoltzmannPart = Field(description="simulation / theory - 1")


class BoltzmannTheorySplit(BaseModel):
    T: BoltzmannQuantitySplit | None = None
    R: BoltzmannQuantitySplit | None = None
    error: str | None = Field(None, description="why this theory has no curve for the job")


class BoltzmannSpatialSplit(BaseModel):
    """simulation / DSMC - 1, whatever the theory."""
    T: BoltzmannSpatialPart
    R: BoltzmannSpatialPart


class BoltzmannSplit(BaseModel):
    """The split of the job's deviation from each theory into closure (theory vs DSMC) and
    spatial (DSMC vs the event-driven simulation) parts (docs/DSMC.md)."""
    tau_from: SafeFloat = Field(description="the samples from this tau on: max(tau_min, "
                                f"{LATE_TAU_MIN:g}), the first collisions left out as in the "
                                "summary's late fits")
    replicas: int = Field(ge=1, description="DSMC runs in the reference")
    spatial: BoltzmannSpatialSplit
    theory: dict[TheoryName, BoltzmannTheorySplit]


class BoltzmannOut(BaseModel):
    """The Boltzmann-level reference of an event-driven job: the mean of the done DSMC jobs of
    its collision rule (boltzmann.match_key: every kernel parameter but the method,
    n_particles, volume_fraction and equilibration), on the job's own tau grid, and the split
    of its deviation from theory.  Computed when read, from the DSMC jobs done by then."""
    tau: list[SafeFloat] = Field(description="the job's own sample times")
    T: list[SafeFloat] = Field(description="the DSMC mean of T; null where no DSMC run covers "
                               "the time")
    R: list[SafeFloat] = Field(description="the DSMC mean of R")
    T_se: list[SafeFloat] = Field(description="the standard error of T's mean (null with one "
                                  "replica)")
    R_se: list[SafeFloat] = Field(description="the standard error of R's mean")
    replicas: int = Field(ge=1, le=BOLTZMANN_MAX_RUNS, description="DSMC runs combined (at "
                          f"most {BOLTZMANN_MAX_RUNS})")
    job_ids: list[int] = Field(min_length=1, description="the DSMC jobs combined")
    split: BoltzmannSplit


class CurveOut(BaseModel):
    job_id: int
    tau: list[SafeFloat]
    simulation: SimulationCurve
    theory: dict[str, TheoryPair]
    boltzmann: BoltzmannOut | None = Field(
        None, description="the Boltzmann-level (DSMC) reference and the split of the deviation "
        "from theory; null for a DSMC job, until a done DSMC job of the same collision rule "
        "exists (POST /jobs/{id}/boltzmann queues one), and when asked without it "
        "(boltzmann=false)")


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


class ExecutorOut(BaseModel):
    """Where jobs run (executors/status.py); the fields after ``kind`` are the Dask executor's."""
    kind: Literal["local", "dask"]
    dispatcher_alive: bool | None = None
    dispatcher_id: str | None = None
    cluster: str | None = Field(None, description="the scheduler address given, local or "
                                "jobqueue:<class>")
    scheduler: str | None = None
    scheduler_reachable: bool | None = None
    dashboard: str | None = Field(None, description="the Dask dashboard")
    workers: int | None = Field(None, description="Dask workers")
    threads: int | None = Field(None, description="threads of the Dask workers")
    in_flight: int | None = Field(None, description="Dask tasks submitted and not finished")
    capacity: int | None = Field(None, description="tasks in flight at most")
    error: str | None = Field(None, description="why the scheduler is unreachable")


class HealthOut(BaseModel):
    status: Literal["ok", "degraded"] = Field(description='"degraded" when jobs are queued or '
                                              'running and no worker is alive, else "ok"')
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
    executor: ExecutorOut


# ------------------------------------------------------------------------- theory queries
_SWEEP = SweepParameters.model_fields
#: numbers from a query string (text, so not strict)
qreal, qint = functools.partial(real, strict=False), functools.partial(integer, strict=False)


def _like(name: str, kind: Any) -> Any:
    """A query field meaning what the sweep field ``name`` means (its description), as one
    value of ``kind``."""
    return Annotated[kind, Field(description=_SWEEP[name].description)]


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
                    WithJsonSchema({**MU_SCHEMA, "default": JOB_DEFAULTS["mu"]}),
                    Allowed(text=MU_TEXT)]


class QueryModel(BaseModel):
    """A query string.  Every route's query parameters are one QueryModel: a parameter the
    model does not declare is refused (422 naming it), on every route alike."""
    model_config = ConfigDict(extra="forbid")


#: the query parameter of a route that picks one theory
TheoryChoice = Annotated[TheoryName, Field(
    description='the variant of the HCS theory: "consistent" (the corrected equations, which '
                'the simulations follow where the homogeneous cooling state holds: the '
                'default) or "paper" (as printed)')]


class _TheoryQuery(QueryModel):
    theory: TheoryChoice = DEFAULT_THEORY
    q: _like("q", qreal(KERNEL_MIN_Q, KERNEL_MAX_Q)) = JOB_DEFAULTS["q"]  # what a sphere allows


class CriticalQuery(_TheoryQuery):
    eps: _like("eps", qreal(0.0, 1.0)) = JOB_DEFAULTS["eps"]
    beta0: _like("beta0", qreal(-1.0, 1.0, lo_open=True)) = JOB_DEFAULTS["beta0"]


class AsymptoteQuery(CriticalQuery):
    mu: _like("mu", MuQuery) = JOB_DEFAULTS["mu"]
    R0: Annotated[qreal(0.0, math.inf), Field(description="R(0)/T(0), the initial ratio")
                  ] = 0.0


class CurveQuery(AsymptoteQuery):
    beta_min: _like("beta_min", qreal(-1.0, 1.0)) = JOB_DEFAULTS["beta_min"]
    tau_min: _like("tau_min", qreal(0.0, 1e12, lo_open=True)) = JOB_DEFAULTS["tau_min"]
    tau_max: _like("tau_max", qreal(0.0, 1e12, lo_open=True)) = JOB_DEFAULTS["tau_max"]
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
class PageQuery(QueryModel):
    """A page of a listing."""
    limit: Annotated[qint(1, 500), Field(description="page size")] = 50
    offset: Annotated[qint(0, 2**62), Field(description="items to skip")] = 0


class ListQuery(PageQuery):
    """The query string of a listing: a state to keep, and a page."""
    state: Annotated[JobState | None, Field(description="only items in this state")] = None


class JobCurveQuery(QueryModel):
    format: Annotated[Literal["json", "csv"], Field(description="json or csv")] = "json"
    boltzmann: Annotated[bool, Field(
        description="with the Boltzmann-level (DSMC) reference (JSON only: one search and one "
                    "read of the DSMC jobs of the job's collision rule); false leaves it out "
                    "(null), as the dashboard does for every replica of a point but one: they "
                    "share the collision rule and the tau grid, so the reference's T and R")] = True


class SweepCurvesQuery(QueryModel):
    format: Annotated[Literal["json", "csv", "parquet"], Field(
        description="json (columns), csv (a first line '# roughgas: <provenance JSON>', then "
                    "the header) or parquet (the provenance in the schema's metadata, key "
                    "'roughgas')")] = "json"
    theory: Annotated[TheoryName, Field(
        description="the theory the columns T_deviation and R_deviation compare with: "
                    '"consistent" (the default) or "paper"; both theories\' T and R are '
                    "columns whichever it is")] = DEFAULT_THEORY


JobId = Annotated[int, Path(ge=1, le=2**63 - 1, description="job id")]
SweepId = Annotated[int, Path(ge=1, le=2**63 - 1, description="sweep id")]


# ------------------------------------------------------------------------- job search
SORT_TEXT = (f"KEY or -KEY (descending), KEY one of {', '.join(JOB_SORT_COLUMNS)} or a job "
             f"parameter ({', '.join(JOB_PARAMS)}); then by id; jobs without a value last")


def _query_value(v: Any) -> Any:
    """A query-string value as the body would carry it: an integer, a number, a JSON value
    (true, a list) or, failing those, the text itself ("inf", "smooth")."""
    if not isinstance(v, str):
        return v
    for read in (int, float, json.loads):
        try:
            return read(v)
        except ValueError:
            pass
    return v


def _query_field(kind: Any, field: str) -> Any:
    """``kind`` read from a query string (_query_value) and validated as the body validates
    it, an InputError of the value naming the query field (mu_min, not mu)."""
    def read(v: Any, handler: Any) -> Any:
        try:
            return handler(_query_value(v))
        except ValidationError as exc:
            cause = (exc.errors()[0].get("ctx") or {}).get("error")
            if isinstance(cause, InputError) and cause.field != field:
                raise InputError(field, cause.message, cause.allowed) from None
            raise
    return Annotated[kind, WrapValidator(read)]


def _param_value(name: str) -> Any:
    """One value of job parameter ``name`` as its sweep field declares it: the item type of a
    grid axis, else the field's type, with its bounds (without the sweep's markers)."""
    if name in GRID_AXES:
        return get_args(_SWEEP[name].annotation)[0]
    kind = sweep_type(name, allowed=False)
    if name in TIME_SETS:  # a set of times: one value is a JSON list
        each = allowed_text(FieldInfo.from_annotation(kind))
        return Annotated[kind, Allowed(text=f"a JSON list, {each}")]
    return kind


def _filter_fields() -> dict[str, Any]:
    """The filters of GET /jobs, from the sweep fields that are job parameters: ``<name>``
    (exact values, repeated for any of several) and, for numbers, ``<name>_min`` and
    ``<name>_max`` (a parameter's own name wins over a range of another)."""
    fields: dict[str, Any] = {}
    for name in JOB_PARAMS:
        kind, about = _param_value(name), _SWEEP[name].description
        fields[name] = (list[_query_field(kind, name)], Field(
            None, description=f"{about}: only jobs with this value (repeat for any of several)"))
        if scalar_type(_SWEEP[name]) not in (int, float):
            continue
        for end, word in (("min", "at least"), ("max", "at most")):
            key = f"{name}_{end}"
            if key not in JOB_PARAMS:
                fields[key] = (_query_field(kind, key), Field(
                    None, description=f"only jobs with {name} {word} this"))
    return fields


class _JobSearch(PageQuery):
    """The filters that are not parameters, the sort and the page.  A filter left out is None
    (never validated: a query string cannot say None)."""
    state: Annotated[list[JobState], Field(
        description="only jobs in one of these states (repeat for several)")] = None
    sweep: Annotated[qint(1, 2**63 - 1), Field(
        description="only the jobs of this sweep")] = None
    kernel_version: Annotated[list[Annotated[str, Field(max_length=100)]], Field(
        description="only jobs run by one of these kernel versions")] = None
    sort: Annotated[str, Field(max_length=100, description=SORT_TEXT),
                    Allowed(text=SORT_TEXT)] = "id"

    @field_validator("sort")
    @classmethod
    def _sortable(cls, v: str) -> str:
        job_sort(v, JOB_DEFAULTS)
        return v

    def search(self) -> tuple[JobFilters, JobSort]:
        """The filters and the order for Catalog.find_jobs (jobs.job_filters, jobs.job_sort)."""
        flat = self.model_dump(exclude_none=True, exclude={"limit", "offset", "sort"})
        return job_filters(flat, JOB_DEFAULTS), job_sort(self.sort, JOB_DEFAULTS)


#: GET /jobs: a filter on every job parameter (from params.py: a new parameter is a new
#: filter), state, sweep, kernel_version, a sort and a page
JobQuery = create_model(
    "JobQuery", __base__=_JobSearch, __doc__="The query string of GET /jobs: filters (all must "
    "hold), a sort and a page.", **_filter_fields())

#: what each query-string and path parameter accepts, as text
QUERY_ALLOWED = {**allowed_table(CurveQuery, PhaseDiagramQuery, ListQuery, JobQuery,
                                 SweepCurvesQuery, JobCurveQuery),
                 **{name: allowed_text(FieldInfo.from_annotation(kind)) for name, kind in
                    (("job_id", JobId), ("sweep_id", SweepId))}}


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


class SweepCurvesOut(BaseModel):
    """GET /sweeps/{id}/curves?format=json: the curves of the sweep's done jobs in long format,
    one row per (job, tau) in the order of the sweep's grid, as columns (name -> values):
    ``job_id``, ``point`` (the index of the grid point, in the order of the product of the grid
    axes), ``replica`` (0 to replicas - 1), ``seed``, every job parameter (mu = inf as "inf";
    the sets of times as lists), ``tau``, ``T``, ``R``, ``R_over_T``,
    ``collisions_per_particle``, ``T_paper``, ``R_paper``, ``T_consistent``, ``R_consistent``
    (null where the theory does not apply), ``T_deviation`` and ``R_deviation`` (simulation /
    theory - 1 against ``theory``; null where that theory has no value > 0)."""
    sweep_id: int
    theory: TheoryName = Field(description="the theory of T_deviation and R_deviation")
    n_rows: int
    columns: dict[str, list[Any]]
    provenance: dict[str, Any] = Field(description="what made the data: versions, host, times, "
                                       "the sweep and every job (seeds, times, worker, kernel "
                                       "build), the jobs left out (not done) and the export time")
