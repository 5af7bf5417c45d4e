"""The sweep parameters, declared once.

``SweepParameters`` declares every grid axis and common setting of a sweep: its type, bounds,
default, a ``description`` (shown in ``/openapi.json`` and ``/docs``) and its role, a ``Param``
marker in the field's metadata.  Everything else derives from those fields:

* ``GRID_AXES``: the fields that take a list of values and span the grid, in product order;
* ``JOB_PARAMS``: a job's parameters (the grid axes and the common settings), from which
  jobs.py computes the job's canonical parameters and identity; the fields without a ``Param``
  (label, replicas, seed, priority, force) belong to the sweep only;
* ``KERNEL_PARAMS`` and ``kernel_kwargs``: the job parameters the kernel takes (rg_params);
* ``FLOAT_PARAMS`` and ``TIME_SETS``: how jobs.canonical_params writes them (floats even when
  written as integers; sets of times sorted and deduplicated);
* ``LATER_DEFAULTS``: the job parameters added after jobs were first stored (``method``), with
  the value their absence means: jobs.canonical_params and jobs.sweep_identity leave such a
  parameter out while it has that value, so every earlier identity stays what it was;
* ``ALLOWED``: field -> the allowed range as text (for error bodies), from the bounds and an
  ``Allowed`` marker where the bounds cannot say it all ("and < tau_max");
* ``SweepParameters.points()`` and ``n_jobs()``: the grid expansion.

Numbers are strict (a JSON string or boolean where a number belongs is a type error; an
integral float where an integer belongs, 3250.0, is that integer, as JSON Schema has it); ``mu``
takes numbers >= 0 or the string "inf" (also accepted: JSON's Infinity) and is written back as
"inf" (the ``Mu`` type, used by the theory queries too).  NaN is rejected everywhere.

A pure module (pydantic and the error type only: no kernel, no storage, no HTTP), so that
jobs.py, which the storage uses, can import it; models.py adds the caps and the kernel's check.
"""
from __future__ import annotations

import itertools
import math
import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types as at
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PlainSerializer,
                      model_validator)
from pydantic.fields import FieldInfo

from .errors import InputError, interval

#: the kernel's largest number of particles (RG_MAX_PARTICLES of roughgas.h; a test checks that
#: the binding agrees): the bound of n_particles, below the configured ROUGHGAS_MAX_N_PARTICLES
KERNEL_MAX_PARTICLES = 268_435_456
#: the kernel's range of q = 4 I/(m a^2) (RG_MIN_Q, RG_MAX_Q: a thin spherical shell has 2/3,
#: nothing more is a sphere; the same test checks them)
KERNEL_MIN_Q, KERNEL_MAX_Q = 0.001, 2.0 / 3.0
#: the most values one grid axis takes
MAX_GRID = 10_000


# ------------------------------------------------------------------------- markers
@dataclass(frozen=True)
class Param:
    """The role of a sweep field that is a job parameter: ``axis``, a list of values spanning
    one axis of the grid; ``kernel``, passed to the kernel as the rg_params field of the same
    name; ``times``, a set of times (order and repeats do not matter); ``later``, added after
    jobs were first stored (see LATER_DEFAULTS).  A field without a Param belongs to the sweep,
    not to its jobs."""
    axis: bool = False
    kernel: bool = False
    times: bool = False
    later: bool = False


AXIS = Param(axis=True, kernel=True)
KERNEL = Param(kernel=True)
JOB = Param()
TIMES = Param(times=True)


@dataclass(frozen=True)
class Allowed:
    """What a field accepts beyond what its bounds say: ``text`` replaces the text derived from
    the type and bounds, ``note`` is appended to it (a rule across fields or a configured cap)."""
    text: str | None = None
    note: str = ""


def _marker(metadata: list[Any], kind: type, default: Any = None) -> Any:
    return next((m for m in metadata if isinstance(m, kind)), default)


# ------------------------------------------------------------------------- value types
def real(lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False,
         strict: bool = True) -> Any:
    """A finite float in the interval from lo to hi (closed unless said open); ``strict``: a
    JSON string or boolean is a type error (query strings are text: not strict)."""
    low = {"gt" if lo_open else "ge": lo}
    high = {} if hi == math.inf else {"lt" if hi_open else "le": hi}
    return Annotated[float, Field(strict=strict, allow_inf_nan=False, **low, **high)]


def _integral(v: Any) -> Any:
    """An integral float (3250.0) as the int it is: JSON Schema's "integer" includes it."""
    return int(v) if isinstance(v, float) and v.is_integer() else v


def integer(lo: int, hi: int, *, strict: bool = True) -> Any:
    """An int in [lo, hi]; ``strict``: a string, a boolean or a float with a fractional part is
    a type error (an integral float such as 3250.0 is the integer it is)."""
    return Annotated[int, Field(strict=strict, ge=lo, le=hi), BeforeValidator(_integral)]


MU_TEXT = 'a number in [0, inf) or "inf"'
#: the JSON schema of one mu value
MU_SCHEMA = {"anyOf": [{"type": "number", "minimum": 0}, {"const": "inf"}]}
#: the words for an infinite mu
INF_WORDS = ("inf", "infinity", "+inf")


def _shown(v: Any) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return type(v).__name__
    return "NaN" if math.isnan(v) else f"{v:g}"


def mu_value(v: Any) -> float:
    """mu from JSON: a number >= 0, or "inf" (also "Infinity", "+inf"); InputError otherwise."""
    if isinstance(v, str) and v.strip().lower() in INF_WORDS:
        return math.inf
    if isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0:  # NaN is not >= 0
        return float(v)
    raise InputError("mu", f'mu must be a number >= 0 or "inf", got {_shown(v)}')


def mu_out(v: float) -> float | str:
    """mu as the API writes it: "inf" for infinity."""
    return "inf" if v == math.inf else v


#: mu: a number >= 0 or "inf", written back as "inf"
Mu = Annotated[float, BeforeValidator(mu_value),
               PlainSerializer(mu_out, return_type=Any, when_used="always"),
               Field(json_schema_extra=MU_SCHEMA), Allowed(text=MU_TEXT)]


def axis(item: Any, description: str, note: str = "", role: Param = AXIS) -> Any:
    """A grid axis: a list of ``item`` values (a single value is refused, as the schema says)."""
    return Annotated[list[item], role,
                     Field(min_length=1, max_length=MAX_GRID, description=description),
                     Allowed(note=note)]


def setting(kind: Any, role: Param | None, description: str, note: str = "") -> Any:
    """A setting common to every job of the sweep (``role`` None: of the sweep only)."""
    metadata = ([role] if role else []) + [Field(description=description), Allowed(note=note)]
    return Annotated[(kind, *metadata)]


Time = real(0.0, 1e12)


# ------------------------------------------------------------------------- the parameters
class SweepParameters(BaseModel):
    """The parameters of a sweep.  Grid axes take a list of values; the grid is their
    cross product, times ``replicas``; the other settings are common to all jobs."""

    model_config = ConfigDict(extra="forbid")

    label: Annotated[str | None, Field(max_length=200, description="a name for the sweep, "
                                       "shown in listings")] = None
    # the grid axes, in the order of the product
    eps: axis(real(0.0, 1.0), "normal coefficient of restitution") = [0.97]
    mu: axis(Mu, 'Coulomb friction coefficient; "inf" for a constant tangential restitution '
             "beta0") = [0.092]
    beta0: axis(real(-1.0, 1.0, lo_open=True), "tangential restitution of sticking contacts"
                ) = [0.44]
    beta_min: axis(real(-1.0, 1.0), "roughness floor: beta >= beta_min in every collision; "
                   "-1 = off", note=" and <= every beta0") = [-1.0]
    cohesion: axis(real(0.0, 1e6), "cohesion C = F0 a c^(-4/5) / m in units of "
                   "velocity^(6/5) (paper section 4); 0 = off") = [0.0]
    method: axis(Literal["edmd", "dsmc"], "simulation method: event-driven molecular dynamics "
                 "(edmd), or direct simulation Monte Carlo of the homogeneous Boltzmann-Enskog "
                 'equation with the same collision rule (dsmc, docs/DSMC.md); ["edmd", "dsmc"] '
                 "runs both on every point", role=Param(axis=True, kernel=True, later=True)
                 ) = ["edmd"]
    # common to all jobs
    n_particles: setting(integer(2, KERNEL_MAX_PARTICLES), KERNEL, "number of spheres N",
                         " and <= ROUGHGAS_MAX_N_PARTICLES (edmd) or "
                         "ROUGHGAS_MAX_N_PARTICLES_DSMC (dsmc)") = 3250
    volume_fraction: setting(real(0.0, math.pi / 6, lo_open=True), KERNEL,
                             "volume fraction phi = (pi/6) N / V",
                             " and within the kernel's range for n_particles: box edge <= "
                             "2048 a, lattice spheres apart (phi_max)") = 0.101
    q: setting(real(KERNEL_MIN_Q, KERNEL_MAX_Q), KERNEL,
               "4 I / (m a^2), the moment of inertia; 0.4 for homogeneous spheres") = 0.4
    tau_min: setting(real(0.0, 1e12, lo_open=True), JOB,
                     "first of the log-spaced sample times (reduced time tau)",
                     " and < tau_max") = 0.01
    tau_max: setting(real(0.0, 1e12, lo_open=True), JOB, "last sample time: the run's end",
                     " and <= ROUGHGAS_MAX_TAU_MAX") = 1e4
    samples: setting(integer(2, 100_000), JOB,
                     "number of log-spaced sample times from tau_min to tau_max (tau = 0 is "
                     "recorded too)", " and <= ROUGHGAS_MAX_SAMPLES") = 100
    histogram_taus: setting(Annotated[list[Time], Field(max_length=100)], TIMES,
                            "times at which histograms of ln|w| and |v| are recorded",
                            " and <= tau_max") = []
    histogram_bins: setting(integer(2, 10_000), JOB, "bins of each histogram") = 50
    snapshot_taus: setting(Annotated[list[Time], Field(max_length=20)], TIMES,
                           "times at which v and w of every particle are recorded",
                           " and <= tau_max") = []
    t_c: setting(real(0.0, 1e6), KERNEL,
                 "the t_c rule against inelastic collapse (units of tau): a collision is "
                 "elastic when either partner's previous one is less than t_c ago") = 1e-5
    tc_mode: setting(Literal["smooth", "rough"], KERNEL,
                     "how the t_c rule makes a collision elastic: beta = -1 (smooth) or "
                     "+1 (rough)") = "smooth"
    equilibration: setting(real(0.0, 1e6), KERNEL, "collisions per particle of smooth "
                           "elastic equilibration before tau = 0") = 200.0
    # of the sweep only
    replicas: setting(integer(1, MAX_GRID), None, "independent runs of every grid point, with "
                      "seeds derived from seed") = 1
    seed: setting(integer(0, 2**63 - 1), None,
                  "the sweep's seed; replica r runs with jobs.replica_seed(seed, r)") = 1
    priority: setting(integer(-1000, 1000), None, "jobs of higher priority run first") = 0
    force: setting(Annotated[bool, Field(strict=True)], None,
                   "create new jobs even where jobs of the same identity exist") = False

    @model_validator(mode="after")
    def _cross(self) -> "SweepParameters":
        if not self.tau_min < self.tau_max:
            raise InputError("tau_min", f"must be < tau_max = {self.tau_max:g}, got "
                             f"{self.tau_min:g}", f"(0, tau_max) = (0, {self.tau_max:g})")
        for name in TIME_SETS:
            bad = [t for t in getattr(self, name) if t > self.tau_max]
            if bad:
                raise InputError(name, f"every value must be <= tau_max = {self.tau_max:g}, "
                                 f"got {bad[0]:g}", f"each value in [0, {self.tau_max:g}]")
        if max(self.beta_min) > min(self.beta0):
            raise InputError("beta_min", f"every value must be in [-1, beta0] for every beta0 "
                             f"of the grid; got beta_min {max(self.beta_min):g} > beta0 "
                             f"{min(self.beta0):g}", f"each value in [-1, {min(self.beta0):g}]")
        return self

    # -- expansion ----------------------------------------------------------------------
    def n_jobs(self) -> int:
        """The number of jobs: the product of the axes' lengths, times replicas."""
        return math.prod(len(getattr(self, a)) for a in GRID_AXES) * self.replicas

    def points(self) -> list[dict[str, Any]]:
        """The grid points as job parameters (without the seed): every JOB_PARAMS field, one
        value of each axis, in the order of the product of GRID_AXES."""
        common = {k: getattr(self, k) for k in JOB_PARAMS if k not in GRID_AXES}
        values = itertools.product(*(getattr(self, a) for a in GRID_AXES))
        return [dict(common, **dict(zip(GRID_AXES, point))) for point in values]


# ------------------------------------------------------------------------- derived facts
def _role(name: str) -> Param | None:
    return _marker(SweepParameters.model_fields[name].metadata, Param)


def _strip_optional(annotation: Any) -> Any:
    if get_origin(annotation) in (Union, types.UnionType):
        rest = [a for a in get_args(annotation) if a is not type(None)]
        return rest[0] if len(rest) == 1 else annotation
    return annotation


def scalar_type(info: FieldInfo) -> Any:
    """The type of one value of a field: the item type of a grid axis, else the field's type
    (int, float, bool, str or a Literal), without None."""
    annotation = _strip_optional(info.annotation)
    if get_origin(annotation) is list and _marker(info.metadata, Param, JOB).axis:
        annotation = FieldInfo.from_annotation(get_args(annotation)[0]).annotation
    return annotation


def sweep_type(name: str, allowed: bool = True) -> Any:
    """The type of the sweep field ``name`` with its bounds (and, if ``allowed``, its Allowed
    marker), without its role: for a field elsewhere that takes the same values
    (models.BoltzmannRequest; the filters of GET /jobs)."""
    drop = (Param,) if allowed else (Param, Allowed)
    kept = [m for m in SweepParameters.model_fields[name].metadata if not isinstance(m, drop)]
    annotation = SweepParameters.model_fields[name].annotation
    return Annotated[(annotation, *kept)] if kept else annotation


def _names(keep) -> tuple[str, ...]:
    return tuple(n for n, f in SweepParameters.model_fields.items()
                 if _role(n) is not None and keep(_role(n), f))


JOB_PARAMS = _names(lambda role, f: True)
GRID_AXES = _names(lambda role, f: role.axis)
KERNEL_PARAMS = _names(lambda role, f: role.kernel)
TIME_SETS = _names(lambda role, f: role.times)
FLOAT_PARAMS = _names(lambda role, f: not role.times and scalar_type(f) is float)


def _job_default(name: str) -> Any:
    """A job parameter's default: the field's default, its single value for a grid axis."""
    default = SweepParameters.model_fields[name].default
    return default[0] if _role(name).axis else default


#: job parameter -> its default (a grid axis's first value): in a search, the value a job
#: stored without the parameter has
JOB_DEFAULTS = {n: _job_default(n) for n in JOB_PARAMS}
#: the parameters added later (module docstring) -> the value their absence means
LATER_DEFAULTS = {n: JOB_DEFAULTS[n] for n in _names(lambda role, f: role.later)}


def kernel_kwargs(params: Mapping[str, Any], seed: int | None = None) -> dict[str, Any]:
    """The kernel's keyword arguments (binding.Simulation, binding.check_params) for a job's
    parameters: its KERNEL_PARAMS, and ``seed`` when given."""
    kw = {k: params[k] for k in KERNEL_PARAMS if k in params}
    if seed is not None:
        kw["seed"] = int(seed)
    return kw


# ------------------------------------------------------------------------- allowed ranges
def _interval(metadata: list[Any]) -> str:
    lo, hi, lo_open, hi_open = -math.inf, math.inf, True, True
    for m in metadata:
        if isinstance(m, (at.Ge, at.Gt)):
            lo, lo_open = (m.ge, False) if isinstance(m, at.Ge) else (m.gt, True)
        elif isinstance(m, (at.Le, at.Lt)):
            hi, hi_open = (m.le, False) if isinstance(m, at.Le) else (m.lt, True)
    return interval(lo, hi, lo_open, hi_open)


def _type_text(annotation: Any, metadata: list[Any], each: bool) -> str:
    marker = _marker(metadata, Allowed, Allowed())
    if marker.text:
        return marker.text
    annotation = _strip_optional(annotation)
    if get_origin(annotation) is list:
        item = FieldInfo.from_annotation(get_args(annotation)[0])
        return "each value " + _type_text(item.annotation, item.metadata, each=True)
    if get_origin(annotation) is Literal:
        words = [f'"{a}"' for a in get_args(annotation)]
        return " or ".join(words) if len(words) == 2 else "one of " + ", ".join(words)
    if annotation is bool:
        return "true or false"
    if annotation is str:
        longest = _marker(metadata, at.MaxLen)
        return f"a string of at most {longest.max_length} characters" if longest else "a string"
    kind = "integer in " if annotation is int else ("in " if each else "")
    return kind + _interval(metadata)


def _unwrapped(annotation: Any, metadata: list[Any]) -> tuple[Any, list[Any]]:
    """An optional type with its bounds inside, Annotated[X, ...] | None, as X and the
    metadata inside (then ``metadata``); any other type as it is."""
    inner = _strip_optional(annotation)
    if get_origin(inner) is not Annotated:
        return annotation, metadata
    info = FieldInfo.from_annotation(inner)
    return info.annotation, [*info.metadata, *metadata]


def allowed_text(info: FieldInfo) -> str:
    """What a field accepts, as text: "each value in [0, 1]", "integer in [2, 100000] and
    <= ROUGHGAS_MAX_SAMPLES", '"smooth" or "rough"'... from its type, bounds and Allowed."""
    annotation, metadata = _unwrapped(info.annotation, info.metadata)
    return (_type_text(annotation, metadata, each=False)
            + _marker(metadata, Allowed, Allowed()).note)


def allowed_table(*models: type[BaseModel]) -> dict[str, str]:
    """field -> allowed_text for the fields of ``models`` (the first model naming a field
    wins)."""
    table: dict[str, str] = {}
    for model in models:
        for name, info in model.model_fields.items():
            table.setdefault(name, allowed_text(info))
    return table


#: what each sweep field accepts, as text
ALLOWED = allowed_table(SweepParameters)

__all__ = ["SweepParameters", "Param", "Allowed", "Mu", "MU_TEXT", "MU_SCHEMA", "INF_WORDS",
           "mu_value", "mu_out", "real",
           "integer", "axis", "setting", "scalar_type", "sweep_type", "kernel_kwargs",
           "allowed_text",
           "allowed_table", "ALLOWED", "GRID_AXES", "JOB_PARAMS", "KERNEL_PARAMS", "JOB_DEFAULTS", "LATER_DEFAULTS",
           "FLOAT_PARAMS", "TIME_SETS", "KERNEL_MAX_PARTICLES", "KERNEL_MIN_Q", "KERNEL_MAX_Q", "MAX_GRID"]
