"""Job identity (canonical parameters, the identity hash, replica seeds, ``JobSpec``) and the
lifecycle rules that are not queries (a job's progress, a sweep's state and progress).

Pure functions of values, no SQL and no I/O: the sweep expansion (models.py) makes ``JobSpec``s
with them, storage stores and deduplicates jobs by them, and storage and the API both report
progress and state through them.

``job_identity(params, seed, kernel_version)`` is the SHA-256 of the canonical JSON of the three
(``canonical_params``: floats as Python floats with -0.0 -> 0.0, infinity as the string "inf",
lists of times sorted and deduplicated, keys sorted).  Jobs of equal identity are one job
(DESIGN.md: the same identity is never run twice unless forced; storage applies the rule).
``param_hash`` is the SHA-256 of the canonical parameters alone: the replicas of one grid point
share it.

Progress and state (DESIGN.md, job lifecycle).  A job's progress is ln(1 + tau) / ln(1 + tau_max)
while it runs (tau reached, tau_max its end), 1 when done and 0 otherwise.  A sweep's progress
is the mean over its jobs, a finished job (done, failed or cancelled) counting 1.  A sweep's
state follows from its job counts and its cancelled flag (``sweep_state``; storage keeps the SQL
form it filters by in step with it, and a test checks both on every combination).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

# from the sweep parameters' declarations: FLOAT_PARAMS are floats even when written as integers
# (eps=1 and eps=1.0 are one point), TIME_SETS sets of times (order and repeats do not matter)
from .params import FLOAT_PARAMS, TIME_SETS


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
    """The canonical form of a job's parameters (see the module docstring); JSON-serialisable."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        if k in FLOAT_PARAMS and not isinstance(v, str) and v is not None:
            v = float(v)
        if k in TIME_SETS and v is not None:
            v = sorted({float(x) + 0.0 for x in v})
        out[k] = canonical_value(v)
    return dict(sorted(out.items()))


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def param_hash(params: dict[str, Any]) -> str:
    return hashlib.sha256(canonical_json(canonical_params(params)).encode()).hexdigest()


def job_identity(params: dict[str, Any], seed: int, kernel_version: str) -> str:
    """SHA-256 of the canonical parameters, the seed and the kernel version."""
    doc = {"params": canonical_params(params), "seed": int(seed), "kernel": str(kernel_version)}
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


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


__all__ = ["JobSpec", "canonical_value", "canonical_params", "canonical_json", "param_hash",
           "job_identity", "replica_seed", "decode_params", "job_progress", "sweep_progress",
           "sweep_state", "JOB_STATES", "FINISHED", "TIME_SETS", "FLOAT_PARAMS"]
