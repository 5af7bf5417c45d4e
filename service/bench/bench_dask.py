"""Benchmarks of the Dask executor (issue 13); one JSON line per workload on stdout.

    python service/bench/bench_dask.py [--quick] [--repeats R]

1. ``dask_throughput``: 16 paper jobs (N = 3250, phi = 0.101, eps = 0.97 - 0.001 i, mu = 0.092,
   beta0 = 0.44, 100 samples from tau = 0.01 to the paper's tau_max = 1e5) on 2 Dask workers
   (a roughgas-server with ROUGHGAS_EXECUTOR=dask and --dask-cluster local: a LocalCluster of 2
   one-thread worker processes) against a roughgas-server with 2 local workers, alternately, R
   times (default 3) with a new seed each time (the same seed on both): jobs per second from
   the POST to the last job done, medians, and the median of the R ratios (Dask / local); and
   each executor's utilization of its 2 workers (the jobs' run times over 2 x the wall time)
   and CPU seconds per job (the whole server's process tree), which load from elsewhere on the
   machine skews less than the rates.  Target: ratio >= 0.95.
2. ``dask_dispatch_overhead``: with one job in flight (1 Dask worker, in_flight_factor 1, so no
   task waits for a thread), per job: (task start on the Dask worker - claim) + (commit - task
   end).  The claim and the commit are the job's ``started_at`` and ``finished_at`` (written by
   the dispatcher's claim and complete), the task's start and end the times ``run_task`` records
   in the summary (``run.task_started``, ``run.task_finished``; the same machine's clock).  It
   covers the submission, the scheduling, moving the parameters to the worker and the results
   back, and the commit of the results.  Median and p90 over 16 paper jobs (tau_max = 100).
   Target: median < 50 ms.
Each server is a subprocess on a free loopback port with a temporary database; both warm up (a
small sweep) before they are timed.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time

import httpx
import numpy as np
import psutil  # a dependency of distributed

from bench_service import PAPER, Server, emit, wait_done

JOBS = 16


def dask_server(folder: str, workers: int, factor: float = 2.0) -> Server:
    srv = Server(1, folder, env={"ROUGHGAS_EXECUTOR": "dask", "ROUGHGAS_DASK_CLUSTER": "local",
                                 "ROUGHGAS_MAX_WORKERS": str(workers),
                                 "ROUGHGAS_IN_FLIGHT_FACTOR": str(factor)})
    end = time.monotonic() + 120
    while httpx.get(srv.url + "/health").json()["executor"]["workers"] != workers:
        if time.monotonic() > end:
            raise RuntimeError("the Dask workers did not start")
        time.sleep(0.1)
    return srv


def sweep(c: httpx.Client, body: dict) -> list[dict]:
    """Post, wait until done, return the jobs."""
    out = c.post("/sweeps", json=body).json()
    wait_done(c, out["sweep"]["id"], 0.05)
    jobs = [c.get(f"/jobs/{j}").json() for j in out["job_ids"]]
    assert all(j["state"] == "done" for j in jobs), [j["error"] for j in jobs]
    return jobs


def warm_up(c: httpx.Client) -> None:
    sweep(c, dict(PAPER, n_particles=300, eps=[0.5, 0.6], tau_max=10.0, seed=999))


def paper_sweep(tau_max: float, seed: int) -> dict:
    return dict(PAPER, eps=[0.97 - 0.001 * i for i in range(JOBS)], tau_max=tau_max, seed=seed)


def cpu_seconds(pid: int) -> float:
    """CPU time (user + system) of a process and all its descendants so far."""
    root = psutil.Process(pid)
    total = 0.0
    for p in [root, *root.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


def throughput(folder: str, tau_max: float, repeats: int) -> dict:
    """Jobs per second of each executor; its workers' utilization: the jobs' own run time
    (summary run.wall_s, summed) over 2 workers x the sweep's wall time, which other load on
    the machine stretches alike and which dispatch gaps lower; and the CPU seconds a job costs
    the whole server (API, workers or dispatcher, scheduler and Dask workers), which that load
    leaves alone: on a machine of its own the throughput ratio is about the inverse ratio."""
    servers = {"dask": dask_server(folder, 2), "local": Server(2, folder)}
    rates: dict[str, list[float]] = {"dask": [], "local": []}
    busy: dict[str, list[float]] = {"dask": [], "local": []}
    cpu: dict[str, list[float]] = {"dask": [], "local": []}
    try:
        clients = {k: httpx.Client(base_url=s.url, timeout=120) for k, s in servers.items()}
        for c in clients.values():
            warm_up(c)
        for r in range(repeats):
            for kind in ("dask", "local") if r % 2 == 0 else ("local", "dask"):
                t0, cpu0 = time.perf_counter(), cpu_seconds(servers[kind].proc.pid)
                jobs = sweep(clients[kind], paper_sweep(tau_max, seed=r + 1))
                wall = time.perf_counter() - t0
                cpu[kind].append((cpu_seconds(servers[kind].proc.pid) - cpu0) / JOBS)
                rates[kind].append(JOBS / wall)
                busy[kind].append(sum(j["summary"]["run"]["wall_s"] for j in jobs) / (2 * wall))
    finally:
        for s in servers.values():
            s.close()
    ratios = [d / loc for d, loc in zip(rates["dask"], rates["local"])]
    return {"workload": "dask_throughput", "jobs": JOBS, "n_particles": PAPER["n_particles"],
            "tau_max": tau_max, "repeats": repeats,
            "jobs_per_s_dask": round(statistics.median(rates["dask"]), 4),
            "jobs_per_s_local": round(statistics.median(rates["local"]), 4),
            "ratio": round(statistics.median(ratios), 3),
            "ratios": [round(x, 3) for x in ratios],
            "utilization_dask": round(statistics.median(busy["dask"]), 3),
            "utilization_local": round(statistics.median(busy["local"]), 3),
            "utilization_ratio": round(statistics.median(busy["dask"]) /
                                       statistics.median(busy["local"]), 3),
            "cpu_s_per_job_dask": round(statistics.median(cpu["dask"]), 3),
            "cpu_s_per_job_local": round(statistics.median(cpu["local"]), 3),
            "cpu_ratio_local_over_dask": round(statistics.median(cpu["local"]) /
                                               statistics.median(cpu["dask"]), 3),
            "target": "ratio >= 0.95"}


def dispatch_overhead(folder: str, tau_max: float) -> dict:
    srv = dask_server(folder, 1, factor=1.0)
    try:
        with httpx.Client(base_url=srv.url, timeout=120) as c:
            warm_up(c)
            jobs = sweep(c, paper_sweep(tau_max, seed=101))
    finally:
        srv.close()
    to_start, to_commit = [], []
    for j in jobs:
        run = j["summary"]["run"]
        to_start.append(run["task_started"] - j["started_at"])
        to_commit.append(j["finished_at"] - run["task_finished"])
    total = np.array(to_start) + np.array(to_commit)
    ms = lambda a: round(float(a) * 1e3, 2)  # noqa: E731
    return {"workload": "dask_dispatch_overhead", "jobs": len(jobs), "tau_max": tau_max,
            "overhead_ms_median": ms(np.median(total)),
            "overhead_ms_p90": ms(np.percentile(total, 90)),
            "claim_to_task_start_ms_median": ms(np.median(to_start)),
            "task_end_to_commit_ms_median": ms(np.median(to_commit)),
            "target": "median < 50 ms"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="repeats of the throughput comparison (default 3)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="roughgas-bench-dask-") as folder:
        emit(throughput(folder, 1e2 if args.quick else 1e5, 1 if args.quick else args.repeats))
        emit(dispatch_overhead(folder, 10.0 if args.quick else 1e2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
