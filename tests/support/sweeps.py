"""Helpers of the service tests that talk to a running server over HTTP, and their standard
jobs.  Parameters are small (N of a few hundred, short tau) and seeds fixed, so that the whole
service suite runs in a few minutes on two cores."""
from __future__ import annotations

import os
from typing import Any, Callable

import httpx

from support.server import wait_for

TOKEN = "test-token-0123456789"
#: a short job (well under a second)
SMALL = {"n_particles": 300, "tau_max": 50.0, "samples": 24, "equilibration": 20.0}
#: a job lasting a few seconds: smooth spheres (mu = 0) with eps near 1 cool slowly by Haff's
#: law and keep colliding (about 3.5 s for N = 500 to tau = 1e5); scaled by ROUGHGAS_TEST_LONG_TAU
LONG = {"n_particles": 500, "eps": [0.999], "mu": [0.0], "beta0": [0.5],
        "tau_max": float(os.environ.get("ROUGHGAS_TEST_LONG_TAU", "1e5")), "samples": 40,
        "equilibration": 20.0}


def post_sweep(c: httpx.Client, body: dict[str, Any], status: int = 201) -> dict[str, Any]:
    r = c.post("/sweeps", json=body)
    assert r.status_code == status, r.text
    return r.json()


def wait_sweep(c: httpx.Client, sweep_id: int, timeout: float = 60.0,
               states=("done",)) -> dict[str, Any]:
    return wait_for(lambda: (lambda s: s if s["state"] in states else None)(
        c.get(f"/sweeps/{sweep_id}").json()), timeout, 0.1, f"sweep {sweep_id} in {states}")


def wait_job(c: httpx.Client, job_id: int, pred: Callable[[dict], bool], timeout: float = 60.0,
             what: str = "job condition") -> dict[str, Any]:
    return wait_for(lambda: (lambda j: j if pred(j) else None)(c.get(f"/jobs/{job_id}").json()),
                    timeout, 0.05, what)


def post_and_wait_mid_sweep(c: httpx.Client, body: dict[str, Any]
                            ) -> tuple[int, list[int], dict[int, dict[str, Any]]]:
    """Post a sweep and wait until one of its jobs is done and another running: the sweep id,
    its job ids and its jobs then (by id)."""
    out = post_sweep(c, body)
    sid = out["sweep"]["id"]
    wait_for(lambda: (lambda s: s["counts"]["done"] >= 1 and s["counts"]["running"] >= 1)(
        c.get(f"/sweeps/{sid}").json()), 120, what="one job done, one running")
    return sid, out["job_ids"], {j["id"]: j for j in c.get(f"/sweeps/{sid}/jobs").json()["items"]}
