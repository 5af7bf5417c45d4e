"""Summary statistics of a simulated cooling curve, and the theory beside it.  Pure functions of
numpy arrays (no I/O).

What a job records (``CURVE_FIELDS``) and the theory beside it are defined here once: the worker
computes both theories on the job's sample grid (``cached_theory_curves``), summarises the run
against them (``summarize``) and stores them beside its curve (``theory_columns``); the API
serves the stored ones (``stored_theory``), never a recomputation, so that the curve and the
summary's deviations come from the same arrays.

Late-time exponents.  ``late_exponent(tau, y)`` is the least-squares slope of ln y against ln tau
over the last decade of the run, tau in [tau_end / 10, tau_end] (at least 3 samples with y > 0,
otherwise None).  A summary fits them over that decade without its part before tau = 1
(``LATE_TAU_MIN``): the first collisions, before about one collision per particle, are the
transient from the elastic initial state, not the asymptotic behaviour.

Measured asymptotic behaviour (``classify``), from a_T = d ln T/d ln tau and a_R = d ln R/d ln tau
over that decade, with d = a_R - a_T = d ln(R/T)/d ln tau:
  * "undetermined" when an exponent is missing or the gas is not yet cooling algebraically
    (a_T > -0.5; Haff's law has a_T = -2);
  * "constant_ratio" when |d| <= 0.25 |a_T|: R/T changes by less than a quarter of the rate at
    which T decays (both decay with Haff's law, R/T tends to a constant);
  * "surviving_rotation" when d >= 0.5 |a_T|: R decays at most half as fast as T on a log scale
    (the smooth phase, where R tends to a constant: a_R -> 0, d -> |a_T|);
  * "undetermined" in between or when d < -0.25 |a_T| (rotation dying faster than T: a transient).
The thresholds leave a gap on purpose: a run that ends in the middle of a crossover is not forced
into either class.

Agreement (``AGREES_CRITERION``, the ``agrees`` of each theory in a summary): the measured class
against the class the theory predicts from R(0) = 0 (``reached``).  The summary's ``verdict`` is
the agreement with one theory, ``DEFAULT_THEORY`` ("consistent": the simulations follow it where
the homogeneous cooling state holds, docs/REPRODUCTION.md) unless summarize is told another.

Deviation from theory: (simulation - theory) / theory at every sample with tau >= tau_min where the
theory's value is > 0; the summary keeps the value at the last sample and the largest magnitude.
The theory is not applicable with cohesion > 0 (neither variant models it) and, for the "paper"
variant, with a roughness floor beta_min > -1; its entry then carries an ``error`` instead.  The
t_c rule is ignored by the theory (it changes a negligible fraction of collisions in a dilute gas;
the count is in the summary).
"""
from __future__ import annotations

import functools

import math
from typing import Any, Mapping

import numpy as np

from . import theory as th

THEORIES = ("paper", "consistent")
#: the theory a summary's verdict and the API's defaults pick: the one the evidence supports
DEFAULT_THEORY = "consistent"
#: the late-time fits of a summary ignore tau below this: about one collision per particle
LATE_TAU_MIN = 1.0
CONSTANT_RATIO_TOL = 0.25
SURVIVING_MIN = 0.5
COOLING_MIN = -0.5
#: what a summary's ``agrees`` says (shown in the API's schema too)
AGREES_CRITERION = (
    "agrees: true when the measured late behaviour (\"constant_ratio\" or "
    "\"surviving_rotation\") is the one the theory predicts from R(0) = 0 (its \"reached\"), "
    "false when it is the other, null when the measurement is \"undetermined\" or the theory "
    "does not apply. The measurement fits a_T = d ln T/d ln tau and a_R = d ln R/d ln tau over "
    f"the last decade of the run without tau < {LATE_TAU_MIN:g} (the first collisions, before "
    "about one collision per particle, are ignored): tau in [max(tau_end/10, "
    f"{LATE_TAU_MIN:g}), tau_end], at least 3 samples. \"constant_ratio\" when "
    f"|a_R - a_T| <= {CONSTANT_RATIO_TOL:g} |a_T|, \"surviving_rotation\" when a_R - a_T >= "
    f"{SURVIVING_MIN:g} |a_T|, \"undetermined\" otherwise, with too few samples, or while "
    f"a_T > {COOLING_MIN:g} (not yet cooling algebraically; Haff's law has a_T = -2).")
#: the cumulative collision counters a job records (binding.Observables' fields of these names)
COUNT_FIELDS = ("collisions", "sliding", "sticking", "floored", "tc_elastic")
#: the columns a job records at each sample time, in order: tau, then the observables of the same
#: names (binding.Observables); the worker writes them, storage keeps them, the API serves them
CURVE_FIELDS = ("tau", "T", "R", "collisions_per_particle", *COUNT_FIELDS)


def late_exponent(tau: np.ndarray, y: np.ndarray, decades: float = 1.0,
                  tau_from: float = 0.0) -> float | None:
    """d ln y / d ln tau over the last ``decades`` decades, without tau < ``tau_from`` (least
    squares); None if < 3 points."""
    tau = np.asarray(tau, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = (tau > 0) & (y > 0) & np.isfinite(y)
    if not ok.any():
        return None
    end = tau[ok].max()
    sel = ok & (tau >= max(end / 10.0**decades, tau_from))
    if sel.sum() < 3:
        return None
    x, z = np.log(tau[sel]), np.log(y[sel])
    if np.ptp(x) == 0.0:
        return None
    slope = np.polyfit(x, z, 1)[0]
    return float(slope)


def classify(a_T: float | None, a_R: float | None) -> str:
    """"constant_ratio", "surviving_rotation" or "undetermined" (criterion in the module doc)."""
    if a_T is None or a_R is None or not (math.isfinite(a_T) and math.isfinite(a_R)):
        return "undetermined"
    if a_T > COOLING_MIN:
        return "undetermined"
    d = a_R - a_T
    if abs(d) <= CONSTANT_RATIO_TOL * abs(a_T):
        return "constant_ratio"
    if d >= SURVIVING_MIN * abs(a_T):
        return "surviving_rotation"
    return "undetermined"


def histogram(values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, int]:
    """(edges, counts, excluded): ``bins`` equal bins spanning the finite values (a unit-wide
    range around them when they are all equal); non-finite values are excluded and counted."""
    values = np.asarray(values, dtype=float).ravel()
    finite = values[np.isfinite(values)]
    excluded = int(values.size - finite.size)
    if finite.size == 0:
        lo, hi = 0.0, 1.0
    else:
        lo, hi = float(finite.min()), float(finite.max())
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
    counts, edges = np.histogram(finite, bins=int(bins), range=(lo, hi))
    return edges.astype(float), counts.astype(float), excluded


def ln_abs_w_histogram(w: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Histogram of ln |w| over particles; particles with w = 0 (no logarithm) are excluded."""
    mag = np.linalg.norm(np.asarray(w, dtype=float).reshape(-1, 3), axis=1)
    with np.errstate(divide="ignore"):
        return histogram(np.where(mag > 0, np.log(np.where(mag > 0, mag, 1.0)), -np.inf), bins)


def speed_histogram(v: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Histogram of |v| over particles."""
    return histogram(np.linalg.norm(np.asarray(v, dtype=float).reshape(-1, 3), axis=1), bins)


def relative_deviation(sim: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """(sim - ref) / ref where ref > 0, NaN elsewhere."""
    sim, ref = np.asarray(sim, dtype=float), np.asarray(ref, dtype=float)
    out = np.full(sim.shape, np.nan)
    ok = ref > 0
    out[ok] = (sim[ok] - ref[ok]) / ref[ok]
    return out


def _theory_args(params: Mapping[str, Any]) -> dict[str, Any]:
    mu = params["mu"]
    mu = math.inf if mu in ("inf", math.inf) else float(mu)
    return {"eps": float(params["eps"]), "mu": mu, "beta0": float(params["beta0"]),
            "q": float(params.get("q", 0.4)), "beta_min": float(params.get("beta_min", -1.0))}


def theory_applicable(params: Mapping[str, Any], theory: str) -> str | None:
    """None if the theory variant models these parameters, else the reason it does not."""
    if float(params.get("cohesion", 0.0)) > 0.0:
        return "the HCS theory does not model cohesion (cohesion > 0)"
    if theory == "paper" and float(params.get("beta_min", -1.0)) > -1.0:
        return "the paper's theory has no roughness floor (beta_min > -1); use 'consistent'"
    return None


def theory_curves(params: Mapping[str, Any], tau: np.ndarray) -> dict[str, dict[str, Any]]:
    """For each theory: {"T": array, "R": array} on the grid tau from T(0) = 1, R(0) = 0 (the
    kernel's initial state), or {"error": reason}."""
    args = _theory_args(params)
    tau = np.asarray(tau, dtype=float)
    out: dict[str, dict[str, Any]] = {}
    for name in THEORIES:
        reason = theory_applicable(params, name)
        if reason:
            out[name] = {"error": reason}
            continue
        try:
            kw = dict(args)
            if name == "paper":
                kw.pop("beta_min")
            c = th.curve(tau=tau, R0=0.0, theory=name, **kw)
            out[name] = {"T": np.asarray(c.T, dtype=float), "R": np.asarray(c.R, dtype=float)}
        except (ValueError, RuntimeError) as exc:
            out[name] = {"error": str(exc)}
    return out


#: the parameters the theory curves depend on
THEORY_PARAMS = ("eps", "mu", "beta0", "q", "beta_min", "cohesion")


@functools.lru_cache(maxsize=256)
def _theory_curves_of(point: tuple, tau_bytes: bytes) -> dict[str, dict[str, Any]]:
    return theory_curves(dict(point), np.frombuffer(tau_bytes, dtype=float))


def cached_theory_curves(params: Mapping[str, Any],
                         tau: np.ndarray) -> dict[str, dict[str, Any]]:
    """theory_curves, remembered for the last 256 (parameter point, tau grid) pairs: the curves
    are pure functions of both, and replicas of a sweep share them.  The arrays returned are
    shared with the cache: read them, do not modify them."""
    point = tuple((k, params[k]) for k in THEORY_PARAMS if k in params)
    return _theory_curves_of(point, np.ascontiguousarray(tau, dtype=float).tobytes())


def theory_column(theory: str, quantity: str) -> str:
    """The name under which a theory's T or R is stored beside a job's curve."""
    return f"theory.{theory}.{quantity}"


def theory_columns(theory: Mapping[str, dict[str, Any]]) -> dict[str, np.ndarray]:
    """The columns to store beside a job's curve for ``theory_curves``' result (the theories
    that have curves; an inapplicable one leaves its reason in the summary)."""
    return {theory_column(name, k): np.asarray(entry[k], dtype=np.float64)
            for name, entry in theory.items() for k in ("T", "R") if k in entry}


def stored_theory(curve: Mapping[str, np.ndarray],
                  summary: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    """Both theories beside a stored curve: {"T", "R"} from the columns the worker stored, or
    {"error": reason}: the summary's reason (the theory does not model these parameters, or the
    analysis failed), else that the job has none stored."""
    summary = summary or {}
    out: dict[str, dict[str, Any]] = {}
    for name in THEORIES:
        T, R = (curve.get(theory_column(name, k)) for k in ("T", "R"))
        if T is not None and R is not None:
            out[name] = {"T": T, "R": R}
            continue
        reason = summary.get("theory", {}).get(name, {}).get("error") or summary.get("error")
        out[name] = {"error": reason or "no theory curve was stored with this job"}
    return out


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def max_abs_finite(a: np.ndarray) -> float | None:
    """The largest magnitude among the finite values of a, None if there are none."""
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else None


def last_finite(a: np.ndarray) -> float | None:
    """The last finite value of a, None if there is none."""
    a = a[np.isfinite(a)]
    return float(a[-1]) if a.size else None


def summarize(curves: Mapping[str, np.ndarray], params: Mapping[str, Any],
              theory: Mapping[str, dict[str, Any]] | None = None,
              reference: str = DEFAULT_THEORY) -> dict[str, Any]:
    """The summary of a finished job from its recorded curves (keys CURVE_FIELDS) and its
    parameters (eps, mu, beta0, q, beta_min, cohesion, tau_min); ``theory`` is
    ``theory_curves(params, tau)`` when the caller has it already.

    ``exponents`` and ``measured`` come from the last decade of the run without tau <
    LATE_TAU_MIN; ``theory.<name>`` holds, per theory, its predicted phase and class
    (``reached``), ``agrees`` (AGREES_CRITERION: the measured class is the predicted one; the
    first collisions, tau < 1, are ignored) and the relative deviations from tau_min on.
    ``verdict`` is the agreement with the ``reference`` theory (DEFAULT_THEORY, "consistent",
    unless told "paper"): {"theory", "agrees", "measured", "reached"} (and "error" when that
    theory does not apply)."""
    if reference not in THEORIES:
        raise ValueError(f"reference must be one of {', '.join(THEORIES)}, got {reference!r}")
    tau, T, R = (np.asarray(curves[k], dtype=float) for k in ("tau", "T", "R"))
    a_T, a_R = (late_exponent(tau, y, tau_from=LATE_TAU_MIN) for y in (T, R))
    measured = classify(a_T, a_R)
    end = float(tau.max()) if tau.size else 0.0
    summary: dict[str, Any] = {
        "final": {"tau": float(tau[-1]), "T": float(T[-1]), "R": float(R[-1]),
                  "R_over_T": float(R[-1] / T[-1]) if T[-1] > 0 else None,
                  "collisions_per_particle": float(curves["collisions_per_particle"][-1])},
        "counts": {k: int(curves[k][-1]) for k in COUNT_FIELDS if k in curves},
        "exponents": {"T": a_T, "R": a_R, "window": [max(end / 10.0, LATE_TAU_MIN), end]},
        "measured": measured,
        "theory": {},
    }
    late = tau >= float(params.get("tau_min", 0.0))
    curves_th = theory if theory is not None else theory_curves(params, tau)
    for name in THEORIES:
        if "error" in curves_th[name]:
            summary["theory"][name] = dict(curves_th[name])
            continue
        entry = _asymptote_entry(params, name, measured)
        tT, tR = curves_th[name]["T"], curves_th[name]["R"]
        dT = relative_deviation(T[late], tT[late])
        dR = relative_deviation(R[late], tR[late])
        entry.update(final_T=float(tT[-1]), final_R=float(tR[-1]),
                     deviation={"T_final": last_finite(dT), "R_final": last_finite(dR),
                                "T_max_abs": max_abs_finite(dT),
                                "R_max_abs": max_abs_finite(dR)})
        summary["theory"][name] = entry
    picked = summary["theory"][reference]
    summary["verdict"] = {"theory": reference, "agrees": picked.get("agrees"),
                          "measured": measured, "reached": picked.get("reached"),
                          **({"error": picked["error"]} if "error" in picked else {})}
    return summary


def _asymptote_entry(params: Mapping[str, Any], name: str, measured: str) -> dict[str, Any]:
    """What theory ``name`` predicts for these parameters from R(0) = 0 (phase, the class it
    reaches, the ratio, mu1 and mu2) and whether ``measured`` agrees (AGREES_CRITERION)."""
    args = _theory_args(params)
    try:
        a = th.asymptote(eps=args["eps"], mu=args["mu"], beta0=args["beta0"], q=args["q"],
                         theory=name, R0=0.0)
    except (ValueError, RuntimeError) as exc:
        return {"asymptote_error": str(exc)}
    entry: dict[str, Any] = dict(
        phase=a.phase, reached=a.reached, ratio=_finite(a.ratio),
        zeros=[float(z) for z in a.zeros], mu1=_finite(a.mu1), mu2=_finite(a.mu2),
        agrees=(measured == a.reached) if measured != "undetermined" else None)
    if args["beta_min"] > -1.0:
        entry["note"] = "phase and ratio ignore the roughness floor"
    return entry
