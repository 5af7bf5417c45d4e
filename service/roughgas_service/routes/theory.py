"""/theory/*: the HCS theory as pure functions of the query string (theory.py); a bad argument
is an InputError, answered as a 422 problem by the app's handler."""
from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Query

from .. import theory
from ..models import (AsymptoteOut, AsymptoteQuery, CriticalOut, CriticalQuery, CurveQuery,
                      PhaseDiagramOut, PhaseDiagramQuery, TheoryCurveOut)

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
def theory_phase_diagram(p: Annotated[PhaseDiagramQuery, Query()]):
    grid = np.linspace(p.eps_min, p.eps_max, p.eps_points)
    d = theory.phase_diagram(beta0=p.beta0, eps=grid, q=p.q, theory=p.theory)
    return {"theory": p.theory, "beta0": p.beta0, "eps": d.eps.tolist(),
            "mu1": d.mu1.tolist(), "mu2": d.mu2.tolist()}
