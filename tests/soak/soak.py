"""``make soak``: crash safety and load of a real ``roughgas-server`` (issue 11), with figures.

1. Kills.  A sweep of small jobs with fixed seeds runs on a server with 2 workers while KILLS
   random ``kill -9`` hit a worker (its supervisor starts a new one) or the server itself
   (restarted on the same port and database, as a user would).  Then every job of the sweep must
   be done, and done exactly once (once a job is seen done, it stays done with the same
   finished_at), and every curve, as CSV, must be byte-identical to the same sweep's run on a
   second database with no kill.  A job killed three times fails by design (max_attempts = 3),
   so no kill is aimed at a job on its last attempt: every job not done is a job lost.
2. Load.  CLIENTS threads, each its own HTTP client, for LOAD_S seconds (and at most
   MAX_REQUESTS each) against one server with 2 workers and a token: a realistic mix of sweep
   and job listings, job reads and curves, theory queries and small sweeps posted.  Any transport
   error, 5xx or unexpected status is an error.

Loopback only, bounded in kills, requests and time; the process stops by itself.  Prints the
figures (kills done, jobs lost, curves identical, requests/s, errors, latency median and p99)
and one JSON line; exits 1 if a job was lost, a curve differs or a request failed.

It lives beside the tests because it is a pass/fail check built on their server fixture
(tests/support/server.py), not a benchmark; pytest does not collect it (minutes long).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from support.server import Server, free_port, wait_for  # noqa: E402

TOKEN = "soak-token-0123456789"
#: the sweep of the kill phase: 2 x 3 x 2 points x 8 replicas = 96 jobs of one or two seconds
#: each, so that most kills land in a running job and the sweep outlasts the kills
KILL_SWEEP = {"n_particles": 2000, "eps": [0.95, 0.8], "mu": [0.0, 0.2, "inf"],
              "beta0": [0.5, -0.5], "replicas": 8, "tau_max": 1e4, "samples": 30,
              "equilibration": 50.0, "seed": 2026, "label": "soak kills"}
#: the sweeps the load's clients post: tiny, and mostly already known (jobs reused)
LOAD_SWEEP = {"n_particles": 100, "eps": [0.9], "mu": [0.3], "beta0": [0.5], "tau_max": 20.0,
              "samples": 10, "equilibration": 5.0, "label": "soak load"}
SERVER_SHARE = 0.3  # fraction of the kills aimed at the server rather than a worker
LEASE_S = 3.0
KILL_PHASE_MAX_S = 900.0  # the kills stop here even if fewer than asked were done


# ----------------------------------------------------------------------------- helpers
def start_server(db: Path, port: int | None = None, token: str | None = None) -> Server:
    return Server(db, workers=2, lease_s=LEASE_S, token=token, port=port,
                  log_level="warning").start(timeout=60.0)


def sweep_jobs(c: httpx.Client, sweep_id: int) -> list[dict[str, Any]]:
    page = c.get(f"/sweeps/{sweep_id}/jobs", params={"limit": 500})
    page.raise_for_status()
    return page.json()["items"]


def curves_by_identity(c: httpx.Client, jobs: list[dict[str, Any]]) -> dict[str, bytes]:
    out = {}
    for job in jobs:
        r = c.get(f"/jobs/{job['id']}/curve", params={"format": "csv"})
        out[job["identity"]] = r.content if r.status_code == 200 else b""
    return out


def is_child(pid: int, parent: int) -> bool:
    """True if pid is a live child of parent (a worker of our server, never a reused pid)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return int(stat.rsplit(")", 1)[1].split()[1]) == parent


def wait_done(c: httpx.Client, sweep_id: int, timeout: float) -> dict[str, Any]:
    return wait_for(lambda: (lambda s: s if s["state"] in ("done", "failed", "cancelled")
                             else None)(c.get(f"/sweeps/{sweep_id}").json()),
                    timeout, 0.5, f"sweep {sweep_id} to finish")


# ----------------------------------------------------------------------------- kills
@dataclass
class KillLog:
    """What the kill phase did and saw."""

    worker_kills: int = 0
    server_kills: int = 0
    first_finish: dict[int, float] = field(default_factory=dict)
    finished_twice: set[int] = field(default_factory=set)

    @property
    def kills(self) -> int:
        return self.worker_kills + self.server_kills

    def observe(self, jobs: list[dict[str, Any]]) -> None:
        """Record each job's first finished_at; a job that leaves 'done' or finishes again
        finished twice."""
        for job in jobs:
            seen = self.first_finish.get(job["id"])
            if job["state"] == "done":
                if seen is None:
                    self.first_finish[job["id"]] = job["finished_at"]
                elif seen != job["finished_at"]:
                    self.finished_twice.add(job["id"])
            elif seen is not None:
                self.finished_twice.add(job["id"])


def kill_targets(c: httpx.Client, server: Server) -> tuple[list[int], bool]:
    """(worker pids that may be killed, whether the server may be): never a kill of a job on its
    last attempt, which would fail it by design rather than test recovery."""
    health = c.get("/health").json()
    last_attempt = set()
    for w in health["workers"]:
        if w["job_id"] is not None:
            job = c.get(f"/jobs/{w['job_id']}").json()
            if job["attempts"] >= 2:
                last_attempt.add(w["pid"])
    assert server.proc is not None
    pids = [w["pid"] for w in health["workers"]
            if w["pid"] not in last_attempt and is_child(w["pid"], server.proc.pid)]
    return pids, not last_attempt


def kill_one(server: Server, rng: random.Random, log: KillLog) -> bool:
    """One kill -9 of the server (restarted; its workers follow it by PDEATHSIG), with
    probability SERVER_SHARE, or else of a worker; False, and no kill, while no worker may be
    aimed at (none registered yet after a restart, or every job on its last attempt)."""
    try:
        with server.client() as c:
            pids, server_ok = kill_targets(c, server)
    except (httpx.HTTPError, ValueError, KeyError):
        return False
    if not pids:
        return False
    if server_ok and rng.random() < SERVER_SHARE:
        assert server.proc is not None
        os.kill(server.proc.pid, signal.SIGKILL)
        server.proc.wait()
        server.start(timeout=60.0)
        log.server_kills += 1
        return True
    try:
        os.kill(rng.choice(pids), signal.SIGKILL)
    except ProcessLookupError:
        return False
    log.worker_kills += 1
    return True


def run_with_kills(db: Path, kills: int, seed: int) -> tuple[KillLog, list[dict], dict, float]:
    """The kill phase: (log, final jobs, curves by identity, seconds)."""
    rng, log = random.Random(seed), KillLog()
    server = start_server(db)
    start = time.monotonic()
    try:
        with server.client() as c:
            sweep_id = c.post("/sweeps", json=KILL_SWEEP).json()["sweep"]["id"]
        deadline = start + KILL_PHASE_MAX_S
        while log.kills < kills and time.monotonic() < deadline:
            time.sleep(rng.uniform(0.2, 1.2))
            with server.client() as c:
                jobs = sweep_jobs(c, sweep_id)
            log.observe(jobs)
            if all(j["state"] == "done" for j in jobs):
                break
            kill_one(server, rng, log)
        with server.client() as c:
            wait_done(c, sweep_id, timeout=600.0)
            jobs = sweep_jobs(c, sweep_id)
            log.observe(jobs)
            curves = curves_by_identity(c, jobs)
        return log, jobs, curves, time.monotonic() - start
    finally:
        server.stop(timeout=30.0)
        server.kill_group()


def run_undisturbed(db: Path) -> tuple[dict, float]:
    server = start_server(db)
    start = time.monotonic()
    try:
        with server.client() as c:
            sweep_id = c.post("/sweeps", json=KILL_SWEEP).json()["sweep"]["id"]
            wait_done(c, sweep_id, timeout=600.0)
            return curves_by_identity(c, sweep_jobs(c, sweep_id)), time.monotonic() - start
    finally:
        server.stop(timeout=30.0)
        server.kill_group()


def kill_phase(workdir: Path, kills: int, seed: int) -> dict[str, Any]:
    log, jobs, curves, seconds = run_with_kills(workdir / "killed.db", kills, seed)
    reference, ref_seconds = run_undisturbed(workdir / "undisturbed.db")
    done = [j for j in jobs if j["state"] == "done"]
    identical = sum(1 for k, v in reference.items() if v and curves.get(k) == v)
    return {"jobs": len(jobs), "kills": log.kills, "worker_kills": log.worker_kills,
            "server_kills": log.server_kills, "jobs_lost": len(jobs) - len(done),
            "finished_twice": len(log.finished_twice),
            "attempts_lost": sum(j["attempts"] for j in jobs),
            "curves_identical": identical, "curves_compared": len(reference),
            "seconds_killed": round(seconds, 1), "seconds_undisturbed": round(ref_seconds, 1)}


# ----------------------------------------------------------------------------- load
@dataclass
class LoadClient:
    """One client of the load: its own connection, random mix, latencies and errors."""

    url: str
    rng: random.Random
    job_ids: list[int]
    sweep_ids: list[int]
    latencies: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def request(self, c: httpx.Client) -> tuple[str, str, dict[str, Any]]:
        """(method, path, keyword arguments) of the next request of the mix."""
        r = self.rng.random()
        theory = {"eps": round(self.rng.uniform(0.5, 0.99), 3),
                  "beta0": round(self.rng.uniform(-0.9, 0.9), 3)}
        if r < 0.15:
            return "GET", "/sweeps", {"params": {"limit": 20}}
        if r < 0.25:
            return "GET", f"/sweeps/{self.rng.choice(self.sweep_ids)}/jobs", {}
        if r < 0.45:
            return "GET", f"/jobs/{self.rng.choice(self.job_ids)}", {}
        if r < 0.60:
            return "GET", f"/jobs/{self.rng.choice(self.job_ids)}/curve", {}
        if r < 0.75:
            mu = self.rng.choice([0.05, 0.1, 0.3, 1.0, "inf"])
            return "GET", "/theory/asymptote", {"params": dict(theory, mu=mu)}
        if r < 0.82:
            return "GET", "/theory/critical", {"params": theory}
        if r < 0.94:
            return "GET", "/theory/curve", {"params": dict(theory, mu=0.3, n=50)}
        if r < 0.97:
            return "GET", "/health", {}
        body = dict(LOAD_SWEEP, seed=self.rng.randrange(20))
        return "POST", "/sweeps", {"json": body}

    def run(self, deadline: float, max_requests: int) -> None:
        headers = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=self.url, headers=headers, timeout=30.0) as c:
            for _ in range(max_requests):
                if time.monotonic() >= deadline:
                    return
                method, path, kw = self.request(c)
                t0 = time.perf_counter()
                try:
                    status = c.request(method, path, **kw).status_code
                except httpx.HTTPError as exc:
                    status, detail = 0, type(exc).__name__
                else:
                    detail = str(status)
                self.latencies.append(time.perf_counter() - t0)
                if status not in (200, 201):
                    self.errors.append(f"{method} {path}: {detail}")


def load_phase(workdir: Path, clients: int, seconds: float, max_requests: int,
               seed: int) -> dict[str, Any]:
    server = start_server(workdir / "load.db", token=TOKEN)
    try:
        with server.client() as c:
            first = c.post("/sweeps", json=dict(LOAD_SWEEP, seed=1, replicas=8)).json()
            wait_done(c, first["sweep"]["id"], timeout=300.0)
        load = [LoadClient(server.url, random.Random(seed * 1000 + i), first["job_ids"],
                           [first["sweep"]["id"]]) for i in range(clients)]
        deadline = time.monotonic() + seconds
        threads = [threading.Thread(target=lc.run, args=(deadline, max_requests)) for lc in load]
        start = time.monotonic()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.monotonic() - start
    finally:
        server.stop(timeout=30.0)
        server.kill_group()
    latencies = np.array([x for lc in load for x in lc.latencies])
    errors = [e for lc in load for e in lc.errors]
    return {"clients": clients, "seconds": round(elapsed, 1), "requests": int(latencies.size),
            "requests_per_s": round(latencies.size / elapsed, 1), "errors": len(errors),
            "error_examples": sorted(set(errors))[:10],
            "latency_median_ms": round(float(np.median(latencies)) * 1e3, 1),
            "latency_p99_ms": round(float(np.percentile(latencies, 99)) * 1e3, 1)}


# ----------------------------------------------------------------------------- main
def report(kills: dict[str, Any], load: dict[str, Any]) -> bool:
    """Print the figures; True if the soak passed."""
    print(f"kills: {kills['kills']} kill -9 ({kills['worker_kills']} workers, "
          f"{kills['server_kills']} server) over a sweep of {kills['jobs']} jobs in "
          f"{kills['seconds_killed']} s (undisturbed: {kills['seconds_undisturbed']} s)")
    print(f"  jobs lost {kills['jobs_lost']}, finished twice {kills['finished_twice']}, "
          f"attempts spent on kills {kills['attempts_lost']}, curves identical "
          f"{kills['curves_identical']}/{kills['curves_compared']}")
    print(f"load: {load['clients']} clients, {load['requests']} requests in {load['seconds']} s"
          f" = {load['requests_per_s']} requests/s, errors {load['errors']}, latency median "
          f"{load['latency_median_ms']} ms, p99 {load['latency_p99_ms']} ms")
    for example in load["error_examples"]:
        print(f"  error: {example}")
    print(json.dumps({"kills": kills, "load": load}))
    return (kills["jobs_lost"] == 0 and kills["finished_twice"] == 0
            and kills["curves_identical"] == kills["curves_compared"] and load["errors"] == 0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=50)
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--load-s", type=float, default=60.0)
    parser.add_argument("--max-requests", type=int, default=5000, help="per client")
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="roughgas-soak-") as tmp:
        kills = kill_phase(Path(tmp), args.kills, args.seed)
        load = load_phase(Path(tmp), args.clients, args.load_s, args.max_requests, args.seed)
        return 0 if report(kills, load) else 1


if __name__ == "__main__":
    sys.exit(main())
