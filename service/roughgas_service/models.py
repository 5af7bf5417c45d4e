"""pydantic v2 models of the HTTP API: requests with bounds on every field, and responses.

Every bounded field is declared through ``_num``/``_int`` so that its allowed range is written
once and recorded in ``ALLOWED`` (field name -> text such as "[0, 1]"), which the API's 422
handler puts beside pydantic's message.  Numbers are strict (a JSON string or boolean where a
number belongs is a type error); ``mu`` takes numbers >= 0 or the string "inf" (also accepted:
JSON's Infinity), and is written back as "inf".  NaN is rejected everywhere.

``SweepRequest.expand`` turns a validated request into job specs: the cross product
eps x mu x beta0 x beta_min x cohesion x replicas, after the configurable caps (jobs per sweep,
n_particles, tau_max, snapshot size) and the kernel's own check of every point
(``binding.check_params``: volume_fraction against n_particles, beta_min against beta0).
Problems are raised as ``FieldProblem``s naming the field, which the API answers with 422.
"""
from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer,
                      WithJsonSchema, field_validator, model_validator)

from . import binding
from .jobs import JobSpec, replica_seed
from .settings import Settings

ALLOWED: dict[str, str] = {}


def _interval(lo, hi, lo_open=False, hi_open=False) -> str:
    def f(x):
        return "inf" if x == math.inf else f"{x:g}"
    return f"{'(' if lo_open else '['}{f(lo)}, {f(hi)}{')' if hi_open else ']'}"


def _num(name: str, lo: float, hi: float, *, lo_open=False, hi_open=False, each=False,
         allow_inf=False, note: str = ""):
    text = ("each value in " if each else "") + _interval(lo, hi, lo_open, hi_open) + note
    ALLOWED.setdefault(name, text)
    bounds: dict[str, Any] = {"gt" if lo_open else "ge": lo}
    if hi != math.inf:
        bounds["lt" if hi_open else "le"] = hi
    return Annotated[float, Field(strict=True, allow_inf_nan=allow_inf, **bounds)]


def _int(name: str, lo: int, hi: int, note: str = ""):
    ALLOWED.setdefault(name, f"integer in [{lo}, {hi}]{note}")
    return Annotated[int, Field(strict=True, ge=lo, le=hi)]


def _listify(v: Any) -> Any:
    return [v] if not isinstance(v, (list, tuple)) else v


def _mu_in(v: Any) -> Any:
    if isinstance(v, str):
        if v.strip().lower() in ("inf", "infinity", "+inf"):
            return math.inf
        raise ValueError(f"mu must be a number >= 0 or \"inf\", got {v!r}")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"mu must be a number >= 0 or \"inf\", got {type(v).__name__}")
    if math.isnan(v):
        raise ValueError("mu must be a number >= 0 or \"inf\", got NaN")
    if v < 0:
        raise ValueError(f"mu must be a number >= 0 or \"inf\", got {v:g}")
    return float(v)


def _mu_out(v: float) -> float | str:
    return "inf" if v == math.inf else v


ALLOWED["mu"] = "each value a number in [0, inf) or \"inf\""
Mu = Annotated[float, BeforeValidator(_mu_in),
               PlainSerializer(_mu_out, return_type=Any, when_used="always"),
               Field(json_schema_extra={"anyOf": [{"type": "number", "minimum": 0},
                                                  {"const": "inf"}]})]


def _float_out(v: float) -> float | str | None:
    """Non-finite floats in responses: inf -> "inf", -inf -> "-inf", NaN -> null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


#: a response float that may be non-finite: documented as number | "inf" | "-inf" | null
SafeFloat = Annotated[float, PlainSerializer(_float_out, return_type=Any, when_used="json"),
                      WithJsonSchema({"anyOf": [{"type": "number"},
                                                {"enum": ["inf", "-inf"]},
                                                {"type": "null"}]}, mode="serialization")]

Eps = _num("eps", 0.0, 1.0, each=True)
Beta0 = _num("beta0", -1.0, 1.0, lo_open=True, each=True)
BetaMin = _num("beta_min", -1.0, 1.0, each=True, note=" and <= every beta0")
Cohesion = _num("cohesion", 0.0, 1e6, each=True)
Tau = _num("histogram_taus", 0.0, 1e12, each=True, note=" and <= tau_max")
ALLOWED["snapshot_taus"] = ALLOWED["histogram_taus"]

MAX_GRID = 10_000


class FieldProblem(ValueError):
    """A request problem found after pydantic validation: names the field, says what is allowed."""

    def __init__(self, field: str, message: str, allowed: str | None = None, status: int = 422):
        self.field, self.message, self.status = field, message, status
        self.allowed = allowed if allowed is not None else ALLOWED.get(field)
        super().__init__(f"{field}: {message}")


class SweepRequest(BaseModel):
    """POST /sweeps.  Grid fields take a list (or one value); the rest is common to all jobs."""

    model_config = ConfigDict(extra="forbid")

    label: Annotated[str | None, Field(max_length=200)] = None
    eps: Annotated[list[Eps], BeforeValidator(_listify),
                   Field(min_length=1, max_length=MAX_GRID)] = [0.97]
    mu: Annotated[list[Mu], BeforeValidator(_listify),
                  Field(min_length=1, max_length=MAX_GRID)] = [0.092]
    beta0: Annotated[list[Beta0], BeforeValidator(_listify),
                     Field(min_length=1, max_length=MAX_GRID)] = [0.44]
    beta_min: Annotated[list[BetaMin], BeforeValidator(_listify),
                        Field(min_length=1, max_length=MAX_GRID)] = [-1.0]
    cohesion: Annotated[list[Cohesion], BeforeValidator(_listify),
                        Field(min_length=1, max_length=MAX_GRID)] = [0.0]
    n_particles: _int("n_particles", 2, binding.MAX_PARTICLES,
                      " and <= ROUGHGAS_MAX_N_PARTICLES") = 3250
    volume_fraction: _num("volume_fraction", 0.0, math.pi / 6, lo_open=True,
                          note=" and <= phi_max(n_particles)") = 0.101
    q: _num("q", 0.0, 1.0, lo_open=True) = 0.4
    tau_min: _num("tau_min", 0.0, 1e12, lo_open=True, note=" and < tau_max") = 0.01
    tau_max: _num("tau_max", 0.0, 1e12, lo_open=True, note=" and <= ROUGHGAS_MAX_TAU_MAX") = 1e4
    samples: _int("samples", 2, 100_000, " and <= ROUGHGAS_MAX_SAMPLES") = 100
    histogram_taus: Annotated[list[Tau], Field(max_length=100)] = []
    histogram_bins: _int("histogram_bins", 2, 10_000) = 50
    snapshot_taus: Annotated[list[Tau], Field(max_length=20)] = []
    t_c: _num("t_c", 0.0, 1e6) = 1e-5
    tc_mode: Literal["smooth", "rough"] = "smooth"
    equilibration: _num("equilibration", 0.0, 1e6) = 200.0
    replicas: _int("replicas", 1, MAX_GRID) = 1
    seed: _int("seed", 0, 2**63 - 1) = 1
    priority: _int("priority", -1000, 1000) = 0
    force: Annotated[bool, Field(strict=True)] = False

    @model_validator(mode="after")
    def _cross(self) -> "SweepRequest":
        if not self.tau_min < self.tau_max:
            raise ValueError(f"tau_min: must be < tau_max = {self.tau_max:g}, got {self.tau_min:g}")
        for name in ("histogram_taus", "snapshot_taus"):
            bad = [t for t in getattr(self, name) if t > self.tau_max]
            if bad:
                raise ValueError(f"{name}: every value must be <= tau_max = {self.tau_max:g}, "
                                 f"got {bad[0]:g}")
        if max(self.beta_min) > min(self.beta0):
            raise ValueError(f"beta_min: every value must be in [-1, beta0] for every beta0 of "
                             f"the grid; got beta_min {max(self.beta_min):g} > beta0 "
                             f"{min(self.beta0):g}")
        return self

    # -- expansion ----------------------------------------------------------------------
    def n_jobs(self) -> int:
        return (len(self.eps) * len(self.mu) * len(self.beta0) * len(self.beta_min)
                * len(self.cohesion) * self.replicas)

    def check_caps(self, settings: Settings) -> None:
        n = self.n_jobs()
        if n > settings.max_jobs_per_sweep:
            raise FieldProblem(
                "replicas", f"too many jobs: len(eps) x len(mu) x len(beta0) x len(beta_min) x "
                f"len(cohesion) x replicas = {n} > {settings.max_jobs_per_sweep} "
                "(ROUGHGAS_MAX_JOBS_PER_SWEEP)", allowed=f"at most {settings.max_jobs_per_sweep} "
                "jobs per sweep", status=422)
        if self.n_particles > settings.max_n_particles:
            raise FieldProblem("n_particles", f"{self.n_particles} exceeds the cap "
                               f"{settings.max_n_particles} (ROUGHGAS_MAX_N_PARTICLES)",
                               allowed=f"integer in [2, {settings.max_n_particles}]")
        if self.tau_max > settings.max_tau_max:
            raise FieldProblem("tau_max", f"{self.tau_max:g} exceeds the cap "
                               f"{settings.max_tau_max:g} (ROUGHGAS_MAX_TAU_MAX)",
                               allowed=f"(0, {settings.max_tau_max:g}]")
        if self.samples > settings.max_samples:
            raise FieldProblem("samples", f"{self.samples} exceeds the cap {settings.max_samples}"
                               " (ROUGHGAS_MAX_SAMPLES)",
                               allowed=f"integer in [2, {settings.max_samples}]")
        values = self.n_particles * len(set(self.snapshot_taus))
        if values > settings.max_snapshot_values:
            raise FieldProblem("snapshot_taus", f"n_particles x len(snapshot_taus) = {values} "
                               f"exceeds the cap {settings.max_snapshot_values} "
                               "(ROUGHGAS_MAX_SNAPSHOT_VALUES)")

    def points(self) -> list[dict[str, Any]]:
        """The grid points as job parameters (without the seed), in a fixed order."""
        common = {"n_particles": self.n_particles, "volume_fraction": self.volume_fraction,
                  "q": self.q, "t_c": self.t_c, "tc_mode": self.tc_mode,
                  "equilibration": self.equilibration, "tau_min": self.tau_min,
                  "tau_max": self.tau_max, "samples": self.samples,
                  "histogram_taus": self.histogram_taus, "histogram_bins": self.histogram_bins,
                  "snapshot_taus": self.snapshot_taus}
        return [dict(common, eps=e, mu=m, beta0=b, beta_min=bm, cohesion=c)
                for e, m, b, bm, c in itertools.product(self.eps, self.mu, self.beta0,
                                                        self.beta_min, self.cohesion)]

    def expand(self, settings: Settings, kernel_version: str) -> list[JobSpec]:
        """Job specs for every grid point and replica (replica seeds: jobs.replica_seed),
        after the caps and the kernel's parameter check; FieldProblem if anything is out."""
        self.check_caps(settings)
        points = self.points()
        for p in points:
            try:
                binding.check_params(**{k: p[k] for k in binding.PARAM_FIELDS if k in p})
            except binding.KernelParamError as exc:
                field = exc.message.split(":", 1)[0].strip()
                raise FieldProblem(field if field in ALLOWED else "params", exc.message) from None
        seeds = [replica_seed(self.seed, r) for r in range(self.replicas)]
        return [JobSpec(params=p, seed=s, kernel_version=kernel_version, priority=self.priority)
                for p in points for s in seeds]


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
    state: Literal["queued", "running", "done", "failed", "cancelled"]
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
    state: Literal["queued", "running", "done", "failed", "cancelled"]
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


class SimulationCurve(BaseModel):
    T: list[SafeFloat]
    R: list[SafeFloat]
    collisions_per_particle: list[SafeFloat]
    collisions: list[SafeFloat]
    sliding: list[SafeFloat]
    sticking: list[SafeFloat]
    floored: list[SafeFloat]
    tc_elastic: list[SafeFloat]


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
    status: Literal["ok"]
    version: str
    kernel_version: str
    kernel_build: str = Field(description="fingerprint of the kernel build linked in")
    schema_version: int
    workers_alive: int
    workers: list[WorkerOut]
    queue_depth: int = Field(description="jobs queued")
    jobs: StateCounts
    executor: ExecutorOut


# ------------------------------------------------------------------------- theory queries
TheoryName = Literal["paper", "consistent"]


class _TheoryQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")
    theory: TheoryName = "paper"
    q: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] = 0.4


def _mu_query(v: Any) -> Any:
    if isinstance(v, str) and v.strip().lower() not in ("inf", "infinity", "+inf"):
        try:
            v = float(v)
        except ValueError:
            raise ValueError(f"mu must be a number >= 0 or \"inf\", got {v!r}") from None
    return _mu_in(v)


MuQuery = Annotated[float, BeforeValidator(_mu_query),
                    PlainSerializer(_mu_out, return_type=Any, when_used="always"),
                    WithJsonSchema({"anyOf": [{"type": "number", "minimum": 0},
                                              {"const": "inf"}], "default": 0.092})]
Finite = dict(allow_inf_nan=False)
for _n, _t in (("theory", "\"paper\" or \"consistent\""), ("R0", "[0, inf)"),
               ("n", "integer in [2, 10000]"), ("eps_points", "integer in [2, 1000]")):
    ALLOWED.setdefault(_n, _t)


class CriticalQuery(_TheoryQuery):
    eps: Annotated[float, Field(ge=0.0, le=1.0, **Finite)] = 0.97
    beta0: Annotated[float, Field(gt=-1.0, le=1.0, **Finite)] = 0.44


class AsymptoteQuery(CriticalQuery):
    mu: MuQuery = 0.092
    R0: Annotated[float, Field(ge=0.0, **Finite)] = 0.0


class CurveQuery(AsymptoteQuery):
    beta_min: Annotated[float, Field(ge=-1.0, le=1.0, **Finite)] = -1.0
    tau_min: Annotated[float, Field(gt=0.0, le=1e12, **Finite)] = 0.01
    tau_max: Annotated[float, Field(gt=0.0, le=1e12, **Finite)] = 1e4
    n: Annotated[int, Field(ge=2, le=10_000)] = 100

    @model_validator(mode="after")
    def _cross(self) -> "CurveQuery":
        if not self.tau_min < self.tau_max:
            raise ValueError(f"tau_min: must be < tau_max = {self.tau_max:g}, got {self.tau_min:g}")
        if self.beta_min > self.beta0:
            raise ValueError(f"beta_min: must be in [-1, beta0] = [-1, {self.beta0:g}], "
                             f"got {self.beta_min:g}")
        if self.beta_min > -1.0 and self.theory != "consistent":
            raise ValueError("beta_min: a roughness floor > -1 needs theory=consistent")
        return self


class PhaseDiagramQuery(_TheoryQuery):
    beta0: Annotated[float, Field(gt=-1.0, le=1.0, **Finite)] = 0.5
    eps_min: Annotated[float, Field(ge=0.0, le=1.0, **Finite)] = 0.01
    eps_max: Annotated[float, Field(ge=0.0, le=1.0, **Finite)] = 0.99
    eps_points: Annotated[int, Field(ge=2, le=1000)] = 50

    @field_validator("eps_max")
    @classmethod
    def _order(cls, v: float, info) -> float:
        lo = info.data.get("eps_min")
        if lo is not None and v < lo:
            raise ValueError(f"eps_max must be >= eps_min = {lo:g}")
        return v


for _n, _t in (("eps_min", "[0, 1]"), ("eps_max", "[eps_min, 1]"),
               ("tc_mode", "\"smooth\" or \"rough\""), ("force", "true or false"),
               ("label", "a string of at most 200 characters or null"),
               ("limit", "integer in [1, 500]"), ("offset", "integer >= 0"),
               ("state", "one of queued, running, done, failed, cancelled"),
               ("format", "\"json\" or \"csv\""), ("body", "a JSON object"),
               ("job_id", "integer >= 1"), ("sweep_id", "integer >= 1")):
    ALLOWED.setdefault(_n, _t)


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
