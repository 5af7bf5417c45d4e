"""/theory/*: the HCS theory as pure functions of the query string (theory.py); a bad argument
is an InputError, answered as a 422 problem by the app's handler.

The phase diagram is the one expensive read (about 10 ms a point): its size is capped
(ROUGHGAS_MAX_PHASE_DIAGRAM_POINTS), its results are cached by their validated query (a pure
function: the same query is the same answer), and at most ROUGHGAS_MAX_EXPENSIVE_REQUESTS are
computed at once; one more answers 503 with Retry-After at once (deps.Slots), a cached one is
answered whatever the load.
"""
from __future__ import annotations

import functools
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query

from .. import theory
from ..errors import InputError
from ..models import (AsymptoteOut, AsymptoteQuery, CriticalOut, CriticalQuery, CurveQuery,
                      PhaseDiagramOut, PhaseDiagramQuery, TheoryCurveOut)
from .deps import SettingsDep, Slots, SlotsDep

router = APIRouter(prefix="/theory", tags=["theory"])


@router.get("/curve", response_model=TheoryCurveOut)
def theory_curve(p: Annotated[CurveQuery, Query()]):
    c = theory.curve(eps=p.eps, mu=p.mu, beta0=p.beta0, q=p.q, theory=p.theory, R0=p.R0,
                     n=p.n, tau_min=p.tau_min, tau_max=p.tau_max, beta_min=p.beta_min)
    return {"theory": p.theory, "tau": c.tau.tolist(), "T": c.T.tolist(), "R": c.R.tolist()}


@router.get("/critical", response_model=CriticalOut)
def theory_critical(p: Annotated[CriticalQuery, Query()]):
    return {"theory": p.theory, "eps": p.eps, "beta0": p.beta0, "q": p.q,
            "mu1": theory.mu1(eps=p.eps, beta0=p.beta0, q=p.q, theory=p.theory),
            "mu2": theory.mu2(eps=p.eps, theory=p.theory)}


@router.get("/asymptote", response_model=AsymptoteOut)
def theory_asymptote(p: Annotated[AsymptoteQuery, Query()]):
    a = theory.asymptote(eps=p.eps, mu=p.mu, beta0=p.beta0, q=p.q, theory=p.theory, R0=p.R0)
    return {"theory": p.theory, "phase": a.phase, "zeros": list(a.zeros), "ratio": a.ratio,
            "reached": a.reached, "mu1": a.mu1, "mu2": a.mu2}


@router.get("/phase-diagram", response_model=PhaseDiagramOut)
def theory_phase_diagram(p: Annotated[PhaseDiagramQuery, Query()], settings: SettingsDep,
                         slots: SlotsDep):
    most = settings.max_phase_diagram_points
    if p.eps_points > most:
        raise InputError("eps_points", f"{p.eps_points} exceeds the cap {most} "
                         "(ROUGHGAS_MAX_PHASE_DIAGRAM_POINTS)", f"integer in [2, {most}]")
    return phase_diagram(slots, p.theory, p.beta0, p.q, p.eps_min, p.eps_max, p.eps_points)


@functools.lru_cache(maxsize=256)
def phase_diagram(slots: Slots, theory_name: str, beta0: float, q: float, eps_min: float,
                  eps_max: float, eps_points: int) -> dict[str, Any]:
    """The phase diagram's body, computed in one of ``slots`` (Overloaded when none is free;
    an error is not cached)."""
    with slots.taken("phase diagrams"):
        grid = np.linspace(eps_min, eps_max, eps_points)
        d = theory.phase_diagram(beta0=beta0, eps=grid, q=q, theory=theory_name)
    return {"theory": theory_name, "beta0": beta0, "eps": d.eps.tolist(),
            "mu1": d.mu1.tolist(), "mu2": d.mu2.tolist()}
