"""Benchmarks of the service (issue 4); one JSON line per workload on stdout.

    python service/bench/bench_service.py [--quick] [--only paper|scaling|theory|reference|curves]
                                          [--repeats R]

1. ``paper_end_to_end``: the paper's workload (N = 3250, phi = 0.101, soda-lime glass eps = 0.97,
   mu = 0.092, beta0 = 0.44, 100 samples to tau_max = 1e5 and 1e6, the paper's range) submitted
   to a real roughgas-server with one worker, waited for and fetched (job, curve with both
   theories, histograms), against the bare kernel through the binding doing the same run
   (create, the same 101 stops, observe at each), alternately, R times (default 5): medians of
   each and the median of the R ratios.  Target: ratio <= 1.15.
2. ``sweep_scaling``: a 16-job sweep on 2 workers against 1 worker (separate databases), jobs per
   second from submission to the last job done.  Target: speedup >= 1.8 (needs >= 2 free cores).
3. ``theory_latency``: p50/p90 of GET /theory/critical and /theory/curve (100 points) over 200
   requests with parameters varied at random (no two alike), and over 200 identical requests.
   Target: p50 < 30 ms.
4. ``reference_lookup``: the Boltzmann reference of an event-driven job's curve (the search of
   the done DSMC jobs of its collision rule and the read of their T and R,
   ``boltzmann.reference_block``) in a store of --reference-jobs done jobs (default 20 000; a
   quarter as many collision rules, each with two EDMD and two DSMC replicas): p50/p90 over 50
   jobs drawn at random.  The cost must not grow with the store (the search is an index lookup).
5. ``sweep_curves``: GET /sweeps/{id}/curves (JSON and Parquet) of one done sweep of --curves-jobs
   small jobs (default 2000: 200 points of 10 replicas, 21 samples each, both theories stored
   beside each curve as the worker stores them): p50/p90 over 9 requests after one to warm up.
Each server is a subprocess on a free loopback port with a temporary database.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from roughgas_service import analysis, boltzmann
from roughgas_service.binding import Simulation, kernel_version
from roughgas_service.jobs import JobSpec
from roughgas_service.models import SweepRequest
from roughgas_service.params import JOB_DEFAULTS
from roughgas_service.runner import sample_times
from roughgas_service.settings import Settings
from roughgas_service.storage import JobResult, SQLiteStorage

#: the workloads of --only (module docstring), in the order they run
WORKLOADS = ("paper", "scaling", "theory", "reference", "curves")
PAPER = {"n_particles": 3250, "volume_fraction": 0.101, "eps": [0.97], "mu": [0.092],
         "beta0": [0.44], "samples": 100, "tau_min": 0.01}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A roughgas-server subprocess with ``workers`` workers (or the dispatcher, with
    ROUGHGAS_EXECUTOR=dask in ``env``), up when that many are alive."""

    def __init__(self, workers: int, folder: str, env: dict[str, str] | None = None,
                 db: Path | None = None):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")} | (env or {})
        env["ROUGHGAS_LOG_LEVEL"] = "warning"
        self.log = open(Path(folder) / f"server-{self.port}.log", "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "roughgas_service.server", "--db",
             str(db or Path(folder) / f"bench-{self.port}.db"), "--port", str(self.port),
             "--workers", str(workers)], env=env, stdout=self.log, stderr=subprocess.STDOUT,
            start_new_session=True)
        end = time.monotonic() + 60
        while True:
            try:
                if httpx.get(self.url + "/health").json()["workers_alive"] >= workers:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > end or self.proc.poll() is not None:
                raise RuntimeError("server did not start")
            time.sleep(0.1)

    def close(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.log.close()


def wait_done(c: httpx.Client, sweep_id: int, poll: float, fine: float = 0.002) -> None:
    """Poll the sweep until it is finished, every ``poll`` s at most, closing in on the end: the
    progress (log tau reached, about linear in wall time after equilibration) gives a rate, and
    the next poll comes after half the predicted remaining time (at least ``fine`` s), and every
    ``fine`` s once the progress is 1 (only the summary and the final write are left).  So the
    benchmark's own polling neither loads the server during the run nor adds ~poll/2 at the end."""
    start: tuple[float, float] | None = None  # (time, progress) of the first poll with progress
    while True:
        sweep = c.get(f"/sweeps/{sweep_id}").json()
        now, progress = time.perf_counter(), sweep["progress"]
        if sweep["state"] in ("done", "failed", "cancelled"):
            return
        wait = poll
        if progress >= 1.0 - 1e-9:
            wait = fine
        elif start is None and progress > 0.0:
            start = (now, progress)
        elif start is not None and progress > start[1]:
            rate = (progress - start[1]) / (now - start[0])
            wait = min(poll, max(fine, 0.5 * (1.0 - progress) / rate))
        time.sleep(wait)


def bare_kernel(tau_max: float, seed: int) -> float:
    t0 = time.perf_counter()
    with Simulation(n_particles=3250, volume_fraction=0.101, eps=0.97, mu=0.092, beta0=0.44,
                    seed=seed) as sim:
        for tau in sample_times(0.01, tau_max, 100):
            sim.run_until(tau)
            sim.observe()
    return time.perf_counter() - t0


def paper_end_to_end(folder: str, tau_max: float, repeats: int) -> dict:
    srv = Server(1, folder)
    try:
        with httpx.Client(base_url=srv.url, timeout=120) as c:
            service, bare = [], []
            for r in range(repeats):
                t0 = time.perf_counter()
                out = c.post("/sweeps", json=dict(PAPER, tau_max=tau_max, seed=r + 1,
                                                  histogram_taus=[tau_max])).json()
                wait_done(c, out["sweep"]["id"], 0.05)
                jid = out["job_ids"][0]
                job = c.get(f"/jobs/{jid}").json()
                c.get(f"/jobs/{jid}/curve")
                c.get(f"/jobs/{jid}/histograms")
                service.append(time.perf_counter() - t0)
                seed = job["seed"]
                bare.append(bare_kernel(tau_max, seed))
    finally:
        srv.close()
    s, b = statistics.median(service), statistics.median(bare)
    pairs = statistics.median(x / y for x, y in zip(service, bare))
    return {"workload": "paper_end_to_end", "tau_max": tau_max, "repeats": repeats,
            "service_s": round(s, 3), "bare_kernel_s": round(b, 3), "ratio": round(s / b, 3),
            "ratio_median_of_pairs": round(pairs, 3), "target": "ratio <= 1.15"}


def sweep_scaling(folder: str, tau_max: float) -> dict:
    body = dict(PAPER, n_particles=2000, eps=[0.97 - 0.001 * i for i in range(16)],
                tau_max=tau_max, samples=50)
    rates = {}
    for workers in (1, 2):
        srv = Server(workers, folder)
        try:
            with httpx.Client(base_url=srv.url, timeout=120) as c:
                t0 = time.perf_counter()
                out = c.post("/sweeps", json=body).json()
                wait_done(c, out["sweep"]["id"], 0.1)
                rates[workers] = 16 / (time.perf_counter() - t0)
        finally:
            srv.close()
    return {"workload": "sweep_scaling", "jobs": 16, "cores": os.cpu_count(),
            "jobs_per_s_1_worker": round(rates[1], 3), "jobs_per_s_2_workers": round(rates[2], 3),
            "speedup": round(rates[2] / rates[1], 3), "target": "speedup >= 1.8"}


def theory_latency(folder: str, n: int) -> list[dict]:
    srv = Server(0, folder)
    rng = random.Random(7)
    out = []
    try:
        with httpx.Client(base_url=srv.url, timeout=60) as c:
            c.get("/theory/critical")  # warm up
            for path, make in (
                    ("/theory/critical", lambda: {"eps": rng.uniform(0.05, 0.99),
                                                  "beta0": rng.uniform(-0.9, 0.9)}),
                    ("/theory/curve", lambda: {"eps": rng.uniform(0.5, 0.99),
                                               "mu": rng.uniform(0.01, 1.0),
                                               "beta0": rng.uniform(-0.5, 0.9), "n": 100})):
                for mode in ("varied", "identical"):
                    fixed = make()
                    times = []
                    for _ in range(n):
                        params = make() if mode == "varied" else fixed
                        t0 = time.perf_counter()
                        r = c.get(path, params=params)
                        times.append(time.perf_counter() - t0)
                        assert r.status_code == 200, r.text
                    ms = np.array(times) * 1e3
                    out.append({"workload": "theory_latency", "path": path, "params": mode,
                                "requests": n, "p50_ms": round(float(np.median(ms)), 2),
                                "p90_ms": round(float(np.percentile(ms, 90)), 2),
                                "target": "p50 < 30 ms"})
    finally:
        srv.close()
    return out


def reference_store(path: Path, n_jobs: int) -> list[int]:
    """A store of n_jobs done jobs: n_jobs / 4 collision rules (eps and mu on a grid), each with
    two EDMD and two DSMC replicas of 20-point curves; the ids of the EDMD jobs."""
    store = SQLiteStorage(path)
    specs = []
    for k in range(n_jobs // 4):
        rule = dict(JOB_DEFAULTS, eps=0.5 + 0.49 * (k % 1000) / 1000, mu=0.01 + k // 1000 / 100)
        specs += [JobSpec(dict(rule, method=m), seed, "bench") for m in ("edmd", "dsmc")
                  for seed in (1, 2)]
    ids = store.create_sweep({"label": "reference bench"}, 1, 0, specs).job_ids
    tau = np.logspace(-2, 3, 20)
    curve = {"tau": tau, "T": (1 + tau / 10) ** -2.0, "R": 0.5 * (1 + tau / 10) ** -2.0}
    while (job := store.claim("bench", 60.0)) is not None:
        store.complete(job.id, "bench", JobResult(curves=curve))
    store.close()
    return [i for i, s in zip(ids, specs) if s.params["method"] == "edmd"]


def reference_lookup(folder: str, n_jobs: int, lookups: int = 50) -> dict:
    path = Path(folder) / "reference.db"
    t0 = time.perf_counter()
    edmd = reference_store(path, n_jobs)
    built = time.perf_counter() - t0
    store = SQLiteStorage(path)
    times = []
    for job_id in random.Random(3).sample(edmd, lookups):
        job = store.get_job(job_id)
        curve = store.get_curve(job_id)
        t0 = time.perf_counter()
        block = boltzmann.reference_block(store, job, curve, {})
        times.append(time.perf_counter() - t0)
        assert block is not None and len(block["job_ids"]) == 2, block
    store.close()
    ms = np.array(times) * 1e3
    return {"workload": "reference_lookup", "jobs": n_jobs, "lookups": lookups,
            "p50_ms": round(float(np.median(ms)), 2), "p90_ms": round(float(np.percentile(ms, 90)), 2),
            "store_built_s": round(built, 1)}


def curves_store(path: Path, n_jobs: int) -> int:
    """A store of one done sweep of n_jobs jobs (n_jobs / 10 points, eps on a grid, 10
    replicas of 21 samples), each curve with both theories beside it (analysis.theory_columns,
    as the worker stores them) and the theory's T and R as its own; the sweep's id."""
    req = SweepRequest(eps=[0.5 + 0.49 * k / (n_jobs // 10) for k in range(n_jobs // 10)],
                       mu=[0.2], beta0=[0.5], n_particles=200, tau_max=100.0, samples=20,
                       replicas=10, label="curves bench")
    store = SQLiteStorage(path)
    sweep_id = store.create_sweep(req.model_dump(mode="json"), req.seed, 0,
                                  req.expand(Settings(), kernel_version())).sweep.id
    tau = sample_times(req.tau_min, req.tau_max, req.samples)
    while (job := store.claim("bench", 60.0)) is not None:
        theory = analysis.cached_theory_curves(job.params, tau)
        curve = {"tau": tau, "T": theory["consistent"]["T"], "R": theory["consistent"]["R"],
                 "collisions_per_particle": tau / 2, **analysis.theory_columns(theory)}
        store.complete(job.id, "bench", JobResult(curves=curve))
    store.close()
    return sweep_id


def sweep_curves(folder: str, n_jobs: int, requests: int = 9) -> list[dict]:
    path = Path(folder) / "curves.db"
    t0 = time.perf_counter()
    sweep_id = curves_store(path, n_jobs)
    built = time.perf_counter() - t0
    srv = Server(0, folder, db=path)
    out = []
    try:
        with httpx.Client(base_url=srv.url, timeout=600) as c:
            for fmt in ("json", "parquet"):
                times = []
                for k in range(requests + 1):  # the first warms up
                    t0 = time.perf_counter()
                    r = c.get(f"/sweeps/{sweep_id}/curves", params={"format": fmt})
                    if k:
                        times.append(time.perf_counter() - t0)
                    assert r.status_code == 200 and r.headers["x-roughgas-jobs-left-out"] == "0"
                ms = np.array(times) * 1e3
                out.append({"workload": "sweep_curves", "jobs": n_jobs, "format": fmt,
                            "requests": requests, "bytes": len(r.content),
                            "p50_ms": round(float(np.median(ms)), 1),
                            "p90_ms": round(float(np.percentile(ms, 90)), 1),
                            "store_built_s": round(built, 1)})
    finally:
        srv.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    ap.add_argument("--only", choices=WORKLOADS, action="append",
                    help="run only these workloads (repeatable)")
    ap.add_argument("--repeats", type=int, default=5,
                    help="repeats of the paper workload (medians are reported; default 5)")
    ap.add_argument("--reference-jobs", type=int, default=20_000,
                    help="done jobs in the reference_lookup store (default 20 000)")
    ap.add_argument("--curves-jobs", type=int, default=2000,
                    help="jobs of the sweep_curves sweep (default 2000)")
    args = ap.parse_args()
    only = set(args.only or WORKLOADS)
    with tempfile.TemporaryDirectory(prefix="roughgas-bench-") as folder:
        if "paper" in only:
            for tau_max in ((1e3,) if args.quick else (1e5, 1e6)):
                emit(paper_end_to_end(folder, tau_max, 1 if args.quick else args.repeats))
        if "scaling" in only:
            emit(sweep_scaling(folder, 1e2 if args.quick else 1e4))
        if "theory" in only:
            for line in theory_latency(folder, 20 if args.quick else 200):
                emit(line)
        if "reference" in only:
            emit(reference_lookup(folder, 2000 if args.quick else args.reference_jobs))
        if "curves" in only:
            for line in sweep_curves(folder, 200 if args.quick else args.curves_jobs):
                emit(line)
    return 0


def emit(line: dict) -> None:
    line["load_avg_1m"] = round(os.getloadavg()[0], 2)  # other work on the machine skews it
    print(json.dumps(line), flush=True)


if __name__ == "__main__":
    sys.exit(main())
