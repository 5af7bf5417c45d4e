"""The Boltzmann-level reference of an event-driven run, and the split of its deviation from
theory.  Pure functions of parameters and numpy arrays (no I/O, no SQL).

A DSMC job (method "dsmc", docs/DSMC.md) solves the homogeneous Boltzmann-Enskog equation with
the collision rule of the event-driven method (EDMD).  Its T(tau) and R(tau) carry the theory's
molecular chaos but not its Gaussian closure; the EDMD run has neither assumption.  So, at every
sample time, the deviation of a simulation from a theory factors exactly as

    T_sim / T_theory - 1 = (1 + closure) (1 + spatial) - 1,
    closure = T_dsmc / T_theory - 1   (theory against DSMC: the Gaussian closure's error),
    spatial = T_sim / T_dsmc - 1      (DSMC against EDMD: velocity correlations, clustering),

and the same for R.  ``split`` returns both parts, with the DSMC curve's standard error.

Which DSMC jobs are the reference of an EDMD job (``match_key``): those of the same collision
rule, every kernel parameter equal except the ones the homogeneous Boltzmann-Enskog T(tau) does
not depend on (``UNMATCHED``): the method itself, the number of particles (only the noise
depends on it), the volume fraction (tau counts Enskog collision times, which absorb the
Enskog factor chi(phi)) and the equilibration (DSMC starts from the Maxwellian equilibrium that
the EDMD equilibration produces).  The replicas of the preferred matching DSMC jobs are combined
(``reference``): the mean of T and R at each of the EDMD job's sample times, interpolated
linearly in log tau - log T where a DSMC grid differs, with the standard error of that mean.
Of the matching runs, ``preferred`` keeps those that reach the EDMD run's end (if any do) and,
of these, the ones of the largest N.  ``reference_filters`` is the search
(``Catalog.find_jobs``) that finds those jobs in a store: done, method "dsmc", of the same
``reference_key`` (the hash of match_key, computed when a job is stored and kept in an indexed
column of the store: ``JobRecord.reference_key``); ``candidates`` reads them with their curves,
for the API's ``boltzmann`` block (``reference_block``) and for the reproduction
(``reproduce.data.Store.dsmc``), each applying ``preferred``.
"""
from __future__ import annotations

import hashlib
import math
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .storage import Catalog, JobRecord

from .analysis import LATE_TAU_MIN, last_finite, max_abs_finite, relative_deviation
from .jobs import JobFilters, ParamFilter, canonical_json, canonical_param
from .params import JOB_DEFAULTS, KERNEL_PARAMS

#: kernel parameters a DSMC reference need not share with the EDMD job (module docstring)
UNMATCHED = ("method", "n_particles", "volume_fraction", "equilibration")
#: the parameters a DSMC reference shares with the EDMD job: the collision rule
MATCHED = tuple(p for p in KERNEL_PARAMS if p not in UNMATCHED)
#: the reference's curves are combined from these columns
QUANTITIES = ("T", "R")
#: the stored columns of a DSMC job that a reference reads
CURVE_COLUMNS = ("tau", *QUANTITIES)
#: the most DSMC jobs one reference combines (the first found, by id)
MAX_RUNS = 500


def is_dsmc(params: Mapping[str, Any]) -> bool:
    """A job of method "dsmc" (a reference itself); one stored without a method is "edmd"."""
    return params.get("method", JOB_DEFAULTS["method"]) == "dsmc"


def match_key(params: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    """The parameters a DSMC reference must share with a job (MATCHED), canonical (eps=1 is 1.0,
    mu inf is "inf"; one a job was stored without has its default, params.JOB_DEFAULTS): two
    jobs are each other's reference when their keys are equal and their methods differ."""
    return tuple((name, canonical_param(name, params.get(name, JOB_DEFAULTS[name])))
                 for name in MATCHED)


def reference_key(params: Mapping[str, Any]) -> str:
    """match_key as one string, the SHA-256 of its canonical JSON: storage computes it once,
    when it stores a job (or migrates a job stored before schema v4), keeps it in an indexed
    column and reads it back as ``JobRecord.reference_key``, so that the search for a reference
    is an index lookup however many jobs the store holds.  Stored keys follow MATCHED: changing
    it needs a schema step that computes them again."""
    return hashlib.sha256(canonical_json(dict(match_key(params))).encode()).hexdigest()


def reference_filters(key: str) -> JobFilters:
    """The search for the reference of a job of reference key ``key`` (its stored
    JobRecord.reference_key): done jobs of method "dsmc" with that key (a job stored before
    ``method`` existed has its default, "edmd")."""
    method = ParamFilter("method", values=("dsmc",), default=JOB_DEFAULTS["method"])
    return JobFilters(params=(method,), states=("done",), reference_key=key)


def _on_grid(tau: np.ndarray, tau_ref: np.ndarray, y_ref: np.ndarray) -> np.ndarray:
    """y_ref (given at the increasing times tau_ref) at the times tau: the value itself at a
    time of tau_ref, otherwise linear in (ln tau, ln y) between the neighbouring samples with
    tau > 0 (in (ln tau, y) where some y <= 0); NaN outside them."""
    out = np.full(tau.shape, np.nan)
    positive = tau_ref > 0
    t_ref, y_pos = tau_ref[positive], y_ref[positive]
    if t_ref.size:
        inside = (tau >= t_ref[0]) & (tau <= t_ref[-1])
        x = np.log(tau[inside])
        out[inside] = (np.exp(np.interp(x, np.log(t_ref), np.log(y_pos))) if np.all(y_pos > 0)
                       else np.interp(x, np.log(t_ref), y_pos))
    exact = np.isin(tau, tau_ref)
    out[exact] = y_ref[np.searchsorted(tau_ref, tau[exact])]
    return out


def reference(tau: Sequence[float], runs: Sequence[Mapping[str, Sequence[float]]]
              ) -> dict[str, Any] | None:
    """The DSMC reference on the sample times ``tau`` from the curves of the matching DSMC jobs
    (each with "tau", "T", "R"): {"tau", "T", "R", "T_se", "R_se", "replicas"}; T and R the mean
    over the runs, *_se the standard error of that mean (NaN with one run), NaN where no run
    covers a time.  None without runs."""
    if not runs:
        return None
    grid = np.asarray(tau, dtype=float)
    out: dict[str, Any] = {"tau": grid, "replicas": len(runs)}
    for q in QUANTITIES:
        values = np.array([_on_grid(grid, np.asarray(r["tau"], dtype=float),
                                    np.asarray(r[q], dtype=float)) for r in runs])
        out[q] = values.mean(axis=0)
        out[f"{q}_se"] = (values.std(axis=0, ddof=1) / math.sqrt(len(runs)) if len(runs) > 1
                          else np.full(grid.shape, np.nan))
    return out


def _final_and_max(d: np.ndarray) -> dict[str, float | None]:
    return {"final": last_finite(d), "max_abs": max_abs_finite(d)}


def split(curve: Mapping[str, Sequence[float]], ref: Mapping[str, Any],
          theory: Mapping[str, Mapping[str, Any]], tau_from: float) -> dict[str, Any]:
    """The split of a simulation's deviation from each theory (module docstring) at the
    samples with tau >= ``tau_from``: per theory of ``theory`` (theory name -> {"T", "R"} on the
    curve's grid, or {"error"}), per quantity, {"closure": {"final", "max_abs"}, "spatial":
    {...}, "total": {...}}; "spatial" once more at the top level with the DSMC reference's
    relative standard error at the last sample ("reference_se_final": how much of a spatial
    part is noise).  The values at "final" are those of the last sample where all three exist."""
    tau = np.asarray(curve["tau"], dtype=float)
    late = tau >= tau_from
    out: dict[str, Any] = {"replicas": int(ref["replicas"]), "spatial": {}, "theory": {}}
    late_of: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # q -> sim, dsmc, spatial
    for q in QUANTITIES:
        sim, dsmc = np.asarray(curve[q], dtype=float)[late], np.asarray(ref[q])[late]
        spatial = relative_deviation(sim, dsmc)
        late_of[q] = sim, dsmc, spatial
        rel_se = np.asarray(ref[f"{q}_se"])[late] / np.where(dsmc > 0, dsmc, np.nan)
        both = np.isfinite(spatial)
        out["spatial"][q] = dict(_final_and_max(spatial), reference_se_final=(
            float(rel_se[both][-1]) if both.any() and np.isfinite(rel_se[both][-1]) else None))
    for name, entry in theory.items():
        if "error" in entry:
            out["theory"][name] = {"error": entry["error"]}
            continue
        parts: dict[str, Any] = {}
        for q in QUANTITIES:
            sim, dsmc, spatial = late_of[q]
            th = np.asarray(entry[q], dtype=float)[late]
            closure, total = relative_deviation(dsmc, th), relative_deviation(sim, th)
            common = np.isfinite(closure) & np.isfinite(spatial) & np.isfinite(total)
            parts[q] = {k: _final_and_max(np.where(common, d, np.nan)) for k, d in
                        (("closure", closure), ("spatial", spatial), ("total", total))}
        out["theory"][name] = parts
    return out


def preferred(runs: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]],
              tau_end: float) -> list[int]:
    """Which of the matching DSMC runs, (params, curve) pairs, a reference combines (their
    indices): those whose curve reaches ``tau_end`` (the EDMD run's last time) if any do, since
    a shorter run leaves the reference undefined there; of these, the ones with the largest
    n_particles (the least noisy; replicas of one N, so the standard error is that of one
    ensemble)."""
    if not runs:
        return []
    covering = [i for i, (_, c) in enumerate(runs)
                if np.max(c["tau"]) >= tau_end * (1 - 1e-9)]
    chosen = covering or list(range(len(runs)))
    most = max(int(runs[i][0]["n_particles"]) for i in chosen)
    return [i for i in chosen if int(runs[i][0]["n_particles"]) == most]


def candidates(catalog: "Catalog", key: str, columns: Sequence[str] | None = CURVE_COLUMNS
               ) -> list[tuple["JobRecord", dict[str, np.ndarray]]]:
    """The DSMC jobs that may be the reference of a job whose stored reference key is ``key``,
    read from ``catalog``: the done DSMC jobs of its collision rule (one search,
    reference_filters; at most MAX_RUNS, by id) with their curves (one read, the ``columns``
    given; all with None), in the order of their ids; ``preferred`` picks the reference among
    them.  The one definition of that search, for the API's block and the reproduction alike."""
    found, _ = catalog.find_jobs(reference_filters(key), limit=MAX_RUNS)
    curves = catalog.get_curves([j.id for j in found], columns)
    return [(j, curves[j.id]) for j in found if j.id in curves]


def reference_block(catalog: "Catalog", job: "JobRecord", curve: Mapping[str, np.ndarray],
                    theory: Mapping[str, Mapping[str, Any]]) -> dict[str, Any] | None:
    """The Boltzmann-level reference of an event-driven ``job`` (its stored ``curve`` and
    ``theory`` columns) read from ``catalog``: the ``candidates`` of its stored reference key
    (their T and R), the ``preferred`` of them combined on the job's grid (``reference``),
    their ``job_ids``, and the ``split`` from tau_from = max(tau_min, analysis.LATE_TAU_MIN)
    on.  None for a DSMC job or without a reference.  The only function here that reads a
    store."""
    if is_dsmc(job.params):
        return None
    found = candidates(catalog, job.reference_key)
    chosen = [found[i] for i in preferred([(j.params, c) for j, c in found],
                                          float(np.max(curve["tau"])))]
    ref = reference(curve["tau"], [c for _, c in chosen])
    if ref is None:
        return None
    tau_from = max(float(job.params.get("tau_min", 0.0)), LATE_TAU_MIN)
    return {**ref, "job_ids": [j.id for j, _ in chosen],
            "split": {"tau_from": tau_from, **split(curve, ref, theory, tau_from)}}


__all__ = ["UNMATCHED", "MATCHED", "QUANTITIES", "CURVE_COLUMNS", "MAX_RUNS", "is_dsmc",
           "match_key", "reference_key", "reference_filters", "reference", "split", "preferred",
           "candidates", "reference_block"]
