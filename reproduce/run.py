"""Reproduce the paper through roughgas's front door: ``python -m reproduce.run [--quick]``.

1. Unless ROUGHGAS_URL is set, start ``roughgas-server`` (API + worker processes) on its own
   database (``data/reproduction.db``; ``data/reproduction-quick.db`` with ``--quick``), with
   ROUGHGAS_MAX_SNAPSHOT_VALUES raised to what the plan's largest snapshots need (figure 9's
   DSMC run at N = 10^6; a server given by ROUGHGAS_URL must allow as much).
2. Submit every figure's sweeps with the client (``reproduce.figures.sweeps``); jobs the database
   already holds are reused, not rerun, so a second run only redraws.
3. Wait for them with progress bars, stop the server we started.
4. Draw the figures and write the report from the database alone (``reproduce.report``).

With ROUGHGAS_URL set, ``--db`` must name that server's database file (the report reads it).
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

import roughgas
from roughgas_service.settings import Settings

from . import figures, report

#: the server's default cap on n_particles x len(snapshot_taus)
SNAPSHOT_DEFAULT = int(Settings.model_fields["max_snapshot_values"].default)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """A roughgas-server subprocess in its own session (stopped by its own pid/group)."""

    def __init__(self, db: Path, workers: int, port: int | None = None, log: Path | None = None,
                 env: dict[str, str] | None = None):
        self.db, self.workers, self.env = db, workers, dict(env or {})
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = log or db.with_suffix(".server.log")
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 60.0) -> "Server":
        exe = Path(sys.executable).parent / "roughgas-server"
        cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else
               ["-m", "roughgas_service.server"]), "--db", str(self.db), "--port",
               str(self.port), "--workers", str(self.workers)]
        env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
        env["ROUGHGAS_LOG_LEVEL"] = "warning"
        env.update(self.env)
        self.db.parent.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        end = time.monotonic() + timeout
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"roughgas-server exited with {self.proc.returncode}; "
                                   f"see {self.log_path}")
            try:
                h = httpx.get(self.url + "/health", timeout=2.0).json()
                if h.get("workers_alive", 0) >= self.workers:
                    return self
            except (httpx.HTTPError, ValueError):
                pass
            if time.monotonic() > end:
                self.stop()
                raise RuntimeError(f"roughgas-server not up after {timeout:g}s; see "
                                   f"{self.log_path}")
            time.sleep(0.1)

    def stop(self, timeout: float = 20.0) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        try:  # workers of this server that outlived it (its own process group only)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self._log.close()
        self.proc = None


def submit_all(client: roughgas.Client, mode: figures.Mode, progress: bool = True) -> dict:
    plan = figures.sweeps(mode)
    submitted = {}
    for key, kw in plan.items():
        sweep = client.submit(**kw)
        submitted[key] = sweep
        print(f"{key:6s} sweep {sweep.id}: {sweep.n_jobs} jobs ({sweep.jobs_new} new, "
              f"{sweep.jobs_reused} reused)", file=sys.stderr, flush=True)
    failed = 0
    for key, sweep in submitted.items():
        sweep.wait(progress=progress)
        c = sweep.counts
        if c["failed"] or c["cancelled"]:
            failed += c["failed"] + c["cancelled"]
            print(f"{key}: {c['failed']} failed, {c['cancelled']} cancelled jobs",
                  file=sys.stderr)
    return {"sweeps": {k: s.id for k, s in submitted.items()}, "failed": failed,
            "new": sum(s.jobs_new or 0 for s in submitted.values()),
            "reused": sum(s.jobs_reused or 0 for s in submitted.values())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m reproduce.run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="small N, short tau, 2 replicas (a few minutes at most)")
    ap.add_argument("--out", help="output folder of the figures (default docs/reproduction, "
                    "quick: docs/reproduction-quick)")
    ap.add_argument("--report", help="the report's path (default docs/REPRODUCTION.md; quick: "
                    "OUT/REPRODUCTION.md)")
    ap.add_argument("--db", help="database (default data/reproduction.db, quick: "
                    "data/reproduction-quick.db)")
    ap.add_argument("--workers", type=int, default=int(os.environ.get("ROUGHGAS_WORKERS", 2)),
                    help="worker processes of the server we start (default 2)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)

    mode = figures.QUICK if args.quick else figures.FULL
    out, md, db = report.locations(args.quick, args.out, args.report, args.db)
    t0 = time.time()
    url = os.environ.get("ROUGHGAS_URL")
    server = None
    try:
        if not url:
            need = figures.snapshot_values(figures.sweeps(mode))
            server = Server(db.resolve(), args.workers, env={
                "ROUGHGAS_MAX_SNAPSHOT_VALUES": str(max(need, SNAPSHOT_DEFAULT))}).start()
            url = server.url
            print(f"roughgas-server on {url} (db {db}, {args.workers} workers), started in "
                  f"{time.time() - t0:.1f}s", file=sys.stderr, flush=True)
        elif not args.db:
            print("ROUGHGAS_URL is set: pass --db with that server's database file for the "
                  "report", file=sys.stderr)
            return 2
        with roughgas.Client(url) as client:
            res = submit_all(client, mode, progress=not args.no_progress)
    finally:
        if server is not None:
            server.stop()
    t1 = time.time()
    print(f"simulations: {res['new']} new jobs, {res['reused']} reused, {t1 - t0:.1f}s",
          file=sys.stderr, flush=True)
    report.generate(str(db), mode, out, md)
    print(f"report: {md}, figures in {out} ({time.time() - t1:.1f}s; total "
          f"{time.time() - t0:.1f}s)", file=sys.stderr)
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
