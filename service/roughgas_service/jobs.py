"""Job identity (canonical parameters, the identity hash, replica seeds, ``JobSpec``) and the
lifecycle rules that are not queries (a job's progress, a sweep's state and progress).

Pure functions of values, no SQL and no I/O: the sweep expansion (models.py) makes ``JobSpec``s
with them, storage stores and deduplicates jobs by them, and storage and the API both report
progress and state through them.

``job_identity(params, seed, kernel_version)`` is the SHA-256 of the canonical JSON of the three
(``canonical_params``: floats as Python floats with -0.0 -> 0.0, infinity as the string "inf",
lists of times sorted and deduplicated, keys sorted, a parameter added later (params.py's
LATER_DEFAULTS: ``method``) left out while it has its default).  Jobs of equal identity are one job
(DESIGN.md: the same identity is never run twice unless forced; storage applies the rule).
``param_hash`` is the SHA-256 of the canonical parameters alone: the replicas of one grid point
share it.

Progress and state (DESIGN.md, job lifecycle).  A job's progress is ln(1 + tau) / ln(1 + tau_max)
while it runs (tau reached, tau_max its end), 1 when done and 0 otherwise.  A sweep's progress
is the mean over its jobs, a finished job (done, failed or cancelled) counting 1.  A sweep's
state follows from its job counts and its cancelled flag (``sweep_state``; storage keeps the SQL
form it filters by in step with it, and a test checks both on every combination).

Sweep identity.  ``sweep_identity(spec, seed)`` is the SHA-256 of the canonical spec (the request
as stored, sets of times sorted) without ``force`` and ``priority`` (nor a parameter added later
while it has only its default: ``"method": ["edmd"]``), and of the seed.  ``force`` is
an instruction (make new jobs), not content; ``priority`` is a scheduling setting that the latest
post of a sweep may change.  The label is part of it: a sweep posted under another label is
another sweep (its jobs are reused all the same).  Storage returns the existing sweep to a post of
the same identity that would hold exactly its jobs (``Catalog.create_sweep``).

Search.  ``JobFilters`` (``ParamFilter`` on any job parameter, states, sweep, kernel versions,
the collision rule's reference key)
and ``JobSort`` say what ``Catalog.find_jobs`` returns; ``job_filters`` and ``job_sort`` build
them from a flat query (``eps=0.9``, ``mu_min=0.1``, ``sort=-finished_at``).  A parameter added
after jobs were first stored (``method``) is absent from their rows: a filter or a sort on it
carries the ``default`` that the absence means, and storage compares such rows as if they had it.

Health.  ``service_status``: "degraded" when jobs wait and no worker is alive.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Mapping

import numpy as np

from .errors import InputError
# from the sweep parameters' declarations: FLOAT_PARAMS are floats even when written as integers
# (eps=1 and eps=1.0 are one point), TIME_SETS sets of times (order and repeats do not matter)
from .params import FLOAT_PARAMS, LATER_DEFAULTS, TIME_SETS


#: the states of a job, in lifecycle order (queued -> running -> done | failed | cancelled)
JOB_STATES = ("queued", "running", "done", "failed", "cancelled")
#: the states in which a job no longer changes
FINISHED = ("done", "failed", "cancelled")


def canonical_value(v: Any, nan_ok: bool = False) -> Any:
    """JSON-ready value: infinities as "inf"/"-inf"; NaN an error (parameters) or None
    (``nan_ok``, for summaries)."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            if nan_ok:
                return None
            raise ValueError("NaN is not a valid parameter value")
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return 0.0 if x == 0.0 else x
    if isinstance(v, (list, tuple, np.ndarray)):
        return [canonical_value(x, nan_ok) for x in v]
    if isinstance(v, dict):
        return {str(k): canonical_value(x, nan_ok) for k, x in v.items()}
    raise TypeError(f"cannot canonicalise {type(v).__name__}")


def canonical_params(params: dict[str, Any]) -> dict[str, Any]:
    """The canonical form of a job's parameters (see the module docstring); JSON-serialisable.
    A parameter added later is left out while it has the value its absence means
    (params.LATER_DEFAULTS: ``method`` "edmd"), so earlier jobs keep their identity."""
    return {k: canonical_param(k, v) for k, v in sorted(params.items())
            if not (k in LATER_DEFAULTS and v == LATER_DEFAULTS[k])}


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def param_hash(params: dict[str, Any]) -> str:
    return _sha256(canonical_json(canonical_params(params)))


def job_identity(params: dict[str, Any], seed: int, kernel_version: str) -> str:
    """SHA-256 of the canonical parameters, the seed and the kernel version."""
    return _identity(canonical_params(params), seed, kernel_version)


def _identity(canonical: dict[str, Any], seed: int, kernel_version: str) -> str:
    """job_identity of parameters already canonical."""
    return _sha256(canonical_json({"params": canonical, "seed": int(seed),
                                   "kernel": str(kernel_version)}))


def replica_seed(sweep_seed: int, replica: int) -> int:
    """The kernel seed of replica r of a sweep with seed s: 1 + (the first 8 bytes, little-endian,
    of SHA-256 of the ASCII text "roughgas-replica:{s}:{r}") mod (2^32 - 1).  It lies in
    [1, 2^32 - 1] because the kernel's mt19937 uses 32 bits of its seed (and replaces 0).  The
    same (s, r) gives the same seed at every grid point of the sweep (common random numbers: the
    points of one replica start from the same initial state when N, phi and equilibration agree)."""
    digest = hashlib.sha256(f"roughgas-replica:{int(sweep_seed)}:{int(replica)}".encode()).digest()
    return 1 + int.from_bytes(digest[:8], "little") % (2**32 - 1)


def decode_params(params: dict[str, Any]) -> dict[str, Any]:
    """Stored parameters back to Python values ("inf" -> math.inf)."""
    return {k: (math.inf if v == "inf" else -math.inf if v == "-inf" else v)
            for k, v in params.items()}


@dataclass
class JobSpec:
    """One job to create: canonical parameters, seed, the kernel version it is for, priority."""
    params: dict[str, Any]
    seed: int
    kernel_version: str
    priority: int = 0

    @property
    def identity(self) -> str:
        return job_identity(self.params, self.seed, self.kernel_version)

    def stored(self) -> tuple[str, str, str]:
        """What storage keeps of the job: (its canonical parameters as JSON, param_hash,
        identity), canonicalising once (a sweep of 10k jobs spends most of its posting here)."""
        canonical = canonical_params(self.params)
        text = canonical_json(canonical)
        return text, _sha256(text), _identity(canonical, self.seed, self.kernel_version)


# ------------------------------------------------------------------------- sweep identity
#: request fields outside a sweep's identity (the module docstring)
SWEEP_IDENTITY_EXCLUDES = ("force", "priority", "seed")


def sweep_identity(spec: Mapping[str, Any], seed: int) -> str:
    """SHA-256 of the canonical JSON of the spec without SWEEP_IDENTITY_EXCLUDES (the sets of
    times in TIME_SETS sorted and deduplicated, as job identity has them) and of the seed."""
    content = {k: v for k, v in spec.items() if k not in SWEEP_IDENTITY_EXCLUDES
               and not (k in LATER_DEFAULTS and list(v or ()) == [LATER_DEFAULTS[k]])}
    for k in TIME_SETS:
        if isinstance(content.get(k), (list, tuple)):
            content[k] = sorted({float(x) + 0.0 for x in content[k]})
    return _sha256(canonical_json({"spec": canonical_value(content), "seed": int(seed)}))


# ------------------------------------------------------------------------- progress and state
def job_progress(state: str, progress_tau: float, tau_max: float | None) -> float:
    """Fraction of a job done, in [0, 1]: 1 when done; ln(1 + tau) / ln(1 + tau_max) (at most 1)
    while running, tau the time reached; 0 in any other state.  ``tau_max`` None (parameters
    without it) counts as 1."""
    if state == "done":
        return 1.0
    if state != "running":
        return 0.0
    horizon = 1.0 if tau_max is None else float(tau_max)
    return min(1.0, math.log1p(max(float(progress_tau), 0.0)) / math.log1p(horizon))


def sweep_progress(counts: Mapping[str, int], running: Iterable[float]) -> float:
    """Fraction of a sweep done, in [0, 1]: (finished jobs + the ``job_progress`` of each running
    job) / all jobs; ``counts`` maps each state of JOB_STATES to its number of jobs (0 if
    absent), ``running`` the fractions of its running jobs."""
    total = sum(counts.get(s, 0) for s in JOB_STATES)
    finished = sum(counts.get(s, 0) for s in FINISHED)
    return (finished + sum(running)) / max(1, total)


def sweep_state(counts: Mapping[str, int], cancelled: bool) -> str:
    """A sweep's state from the counts of its jobs by state (0 if absent) and its cancelled flag,
    the first rule that holds: "done" when every job is done (even if the sweep was
    cancelled); "cancelled" when cancelled; "running" when a job runs or some but not all
    are queued; "queued" when all are; "failed" when a job failed (and none is queued or
    running); "cancelled" otherwise (only done and cancelled jobs)."""
    total = sum(counts.get(s, 0) for s in JOB_STATES)
    queued, running = counts.get("queued", 0), counts.get("running", 0)
    if counts.get("done", 0) == total:
        return "done"
    if cancelled:
        return "cancelled"
    if running > 0 or 0 < queued < total:
        return "running"
    if queued == total:
        return "queued"
    if counts.get("failed", 0) > 0:
        return "failed"
    return "cancelled"


# ------------------------------------------------------------------------- search
#: the job columns a search may sort by, besides any parameter
JOB_SORT_COLUMNS = ("id", "created_at", "started_at", "finished_at")
#: the filters of a flat query that are not parameters (``job_filters``)
JOB_FILTER_KEYS = ("state", "sweep", "kernel_version")
_PLAIN_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")


def param_path(name: str) -> str:
    """The JSON path of parameter ``name`` in a job's stored parameters ("$.eps"); ValueError
    unless ``name`` is a plain identifier (ASCII letters, digits and underscores, not starting
    with a digit, at most 64 characters), so that no name reaches into nested values or SQL."""
    if not isinstance(name, str) or not _PLAIN_IDENTIFIER.fullmatch(name):
        raise ValueError(f"a parameter name must be a plain identifier, got {name!r}")
    return "$." + name


def canonical_param(name: str, value: Any) -> Any:
    """``value`` of parameter ``name`` as canonical_params stores it (eps=1 -> 1.0, inf -> "inf",
    a set of times sorted)."""
    if name in FLOAT_PARAMS and not isinstance(value, str) and value is not None:
        value = float(value)
    if name in TIME_SETS and value is not None:
        value = sorted({float(x) + 0.0 for x in value})
    return canonical_value(value)


def _bound(name: str, x: Any) -> float | None:
    """A range bound as a float: numbers, or "inf"/"-inf"; NaN and anything else refused."""
    if x is None:
        return None
    if isinstance(x, str) and x in ("inf", "-inf"):
        return math.inf if x == "inf" else -math.inf
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) \
            or math.isnan(x):
        raise ValueError(f"a range bound on {name} must be a number or \"inf\", got {x!r}")
    return float(x)


@dataclass(frozen=True)
class ParamFilter:
    """A condition on job parameter ``name``: equal to one of ``values`` (compared as job
    identity compares them, canonical_param: eps=1 finds eps 1.0, mu=math.inf or "inf" finds
    "inf"), and within [``minimum``, ``maximum``] (numbers only; the string "inf" above every
    number, "-inf" below).  Jobs stored without the parameter have ``default`` instead (None:
    they never match)."""
    name: str
    values: tuple[Any, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    default: Any = None

    def __post_init__(self) -> None:
        param_path(self.name)
        values = self.values
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise ValueError(f"values of the filter on {self.name} must be a sequence")
        object.__setattr__(self, "values", tuple(canonical_param(self.name, v) for v in values))
        object.__setattr__(self, "minimum", _bound(self.name, self.minimum))
        object.__setattr__(self, "maximum", _bound(self.name, self.maximum))
        if self.default is not None:
            object.__setattr__(self, "default", canonical_param(self.name, self.default))
        if not self.values and self.minimum is None and self.maximum is None:
            raise ValueError(f"the filter on {self.name} has no condition")


@dataclass(frozen=True)
class JobSort:
    """The order of a search: by ``key`` (a column of JOB_SORT_COLUMNS or a parameter's name;
    numbers in numeric order, "inf" above them, strings after), then by id, ascending unless
    ``descending``; jobs without a value (not finished, or without the parameter and no
    ``default``) last in either direction."""
    key: str = "id"
    descending: bool = False
    default: Any = None

    def __post_init__(self) -> None:
        if not self.by_column:
            param_path(self.key)
            if self.default is not None:
                object.__setattr__(self, "default", canonical_param(self.key, self.default))

    @property
    def by_column(self) -> bool:
        return self.key in JOB_SORT_COLUMNS


@dataclass(frozen=True)
class JobFilters:
    """What a search keeps: jobs meeting every ParamFilter, in one of ``states`` (any when
    empty), held by sweep ``sweep_id`` (when given), of one of ``kernel_versions`` (any when
    empty), of the collision rule ``reference_key`` (boltzmann.reference_key, when given)."""
    params: tuple[ParamFilter, ...] = ()
    states: tuple[str, ...] = ()
    sweep_id: int | None = None
    kernel_versions: tuple[str, ...] = ()
    reference_key: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(self.params))
        object.__setattr__(self, "states", _states(self.states))
        object.__setattr__(self, "sweep_id", _sweep_id(self.sweep_id))
        object.__setattr__(self, "kernel_versions", _as_tuple(self.kernel_versions))


def _as_tuple(v: Any) -> tuple[Any, ...]:
    return tuple(v) if isinstance(v, (list, tuple)) else (v,)


def _states(v: Any) -> tuple[str, ...]:
    states = _as_tuple(v)
    bad = [s for s in states if s not in JOB_STATES]
    if bad:
        raise ValueError(f"unknown job state {bad[0]!r}; one of {', '.join(JOB_STATES)}")
    return states


def _sweep_id(v: Any) -> int | None:
    if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))):
        raise ValueError(f"a sweep id must be an integer, got {v!r}")
    return None if v is None else int(v)


def _query_param(key: str, params: Mapping[str, Any]) -> tuple[str, str] | None:
    """(parameter, "values" | "minimum" | "maximum") of a flat query key, None if unknown.  A
    parameter's own name wins over a range suffix (beta_min is the parameter beta_min)."""
    if key in params:
        return key, "values"
    for suffix, part in (("_min", "minimum"), ("_max", "maximum")):
        if key.endswith(suffix) and key[:-len(suffix)] in params:
            return key[:-len(suffix)], part
    return None


def job_filters(query: Mapping[str, Any], params: Mapping[str, Any]) -> JobFilters:
    """JobFilters of a flat query (GET /jobs without limit, offset and sort): ``<parameter>`` a
    value or a list (any of them), ``<parameter>_min`` and ``<parameter>_max`` numbers (or
    "inf"), ``state`` a state or a list, ``sweep`` a sweep id, ``kernel_version`` a version or a
    list.  ``params`` maps every parameter a filter may name to the value its absence means in
    jobs stored before it existed (None for a parameter every job has).  InputError naming the
    keys that are none of these, or the key of a bad value."""
    unknown = [k for k in query if k not in JOB_FILTER_KEYS and _query_param(k, params) is None]
    if unknown:
        raise InputError(unknown[0], f"unknown filter{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(unknown)}", allowed="a job parameter, <parameter>_min, "
                         f"<parameter>_max, {', '.join(JOB_FILTER_KEYS)}")
    parts: dict[str, dict[str, Any]] = {}
    for key, value in query.items():
        if key in JOB_FILTER_KEYS:
            continue
        name, part = _query_param(key, params)  # type: ignore[misc]
        with _named(key):
            parts.setdefault(name, {})[part] = (
                tuple(canonical_param(name, v) for v in _as_tuple(value)) if part == "values"
                else _bound(name, value))
    filters = tuple(ParamFilter(name, default=params[name], **p) for name, p in parts.items())
    with _named("state"):
        states = _states(query.get("state", ()))
    with _named("sweep"):
        sweep_id = _sweep_id(query.get("sweep"))
    return JobFilters(params=filters, states=states, sweep_id=sweep_id,
                      kernel_versions=_as_tuple(query.get("kernel_version", ())))


@contextmanager
def _named(key: str) -> Iterator[None]:
    """ValueError and TypeError of the block as InputError of ``key``."""
    try:
        yield
    except (ValueError, TypeError) as exc:
        raise InputError(key, str(exc)) from None


def job_sort(text: str, params: Mapping[str, Any]) -> JobSort:
    """JobSort of ``sort=KEY`` (ascending) or ``sort=-KEY`` (descending), KEY a column of
    JOB_SORT_COLUMNS or a parameter of ``params`` (as in job_filters); InputError otherwise."""
    key, descending = (text[1:], True) if text.startswith("-") else (text, False)
    if key not in JOB_SORT_COLUMNS and key not in params:
        raise InputError("sort", f"cannot sort by {key!r}", allowed=f"[-]KEY, KEY one of "
                         f"{', '.join(JOB_SORT_COLUMNS)} or a job parameter")
    return JobSort(key, descending, None if key in JOB_SORT_COLUMNS else params[key])


# ------------------------------------------------------------------------- health
def service_status(counts: Mapping[str, int], workers_alive: int) -> str:
    """"degraded" when jobs wait (queued, or running: a dead worker's lease is requeued only by
    a live worker) and no worker is alive; "ok" otherwise.  ``counts``: jobs by state."""
    waiting = counts.get("queued", 0) + counts.get("running", 0)
    return "degraded" if waiting > 0 and workers_alive == 0 else "ok"


__all__ = ["JobSpec", "canonical_value", "canonical_params", "canonical_json", "param_hash",
           "job_identity", "replica_seed", "decode_params", "job_progress", "sweep_progress",
           "sweep_state", "sweep_identity", "service_status", "param_path", "canonical_param",
           "ParamFilter", "JobFilters", "JobSort", "job_filters", "job_sort", "JOB_STATES",
           "FINISHED", "TIME_SETS", "FLOAT_PARAMS", "SWEEP_IDENTITY_EXCLUDES",
           "JOB_SORT_COLUMNS", "JOB_FILTER_KEYS"]
