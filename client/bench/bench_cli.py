"""The start-up of the ``roughgas`` command line; one JSON line per workload on stdout.

    python client/bench/bench_cli.py [--repeats R] [--no-server]

Each workload runs the installed console script (the ``roughgas`` beside this Python) R times
(default 9) as a user types it, and reports the median, the minimum and the maximum wall time
from the start of the process to its exit, and the median CPU time (user + system) of the
process, which other load on the machine disturbs less:

* ``python``: ``python -c pass``, the floor (the interpreter and site);
* ``import``: ``python -c "import roughgas"``, the library's import;
* ``help``, ``submit_help``, ``status_help``, ``usage_error``: ``roughgas --help``,
  ``roughgas submit --help``, ``roughgas status --help`` and ``roughgas status x`` (exit 2),
  which need no server;
* against a ``roughgas-server`` with one worker on a free loopback port and a temporary
  database holding one small finished sweep (unless --no-server): ``health``, ``status`` (every
  sweep), ``status_sweep`` (``status 1``: the sweep and its jobs), ``submit`` (the same small
  sweep again: the server finds it, nothing runs), ``find`` and ``theory_critical``.

The client's modules are byte-compiled first (``compileall``), as an installed package has them:
with PYTHONDONTWRITEBYTECODE set and no ``__pycache__``, every run would compile them anew.

A line: ``{"workload", "argv", "repeats", "median_s", "min_s", "max_s", "cpu_median_s"}``.
"""
from __future__ import annotations

import argparse
import compileall
import importlib.util
import json
import os
import resource
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
SMALL = ["--eps", "0.9", "--mu", "0.2", "--beta0", "0.5", "--n-particles", "300",
         "--tau-max", "20", "--samples", "10", "--equilibration", "20"]
OFFLINE = {
    "python": [sys.executable, "-c", "pass"],
    "import": [sys.executable, "-c", "import roughgas"],
    "help": ["--help"],
    "submit_help": ["submit", "--help"],
    "status_help": ["status", "--help"],
    "usage_error": ["status", "x"],
}
ONLINE = {
    "health": ["health"],
    "status": ["status"],
    "status_sweep": ["status", "1"],
    "submit": ["submit", *SMALL],
    "find": ["find", "--limit", "5"],
    "theory_critical": ["theory", "critical", "--eps", "0.9", "--beta0", "0.5"],
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def command(argv: list[str]) -> list[str]:
    return argv if argv[0] == sys.executable else [str(BIN / "roughgas"), *argv]


def cpu() -> float:
    """The CPU time (user + system) of this process's finished children so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(argv: list[str], env: dict[str, str], repeats: int
          ) -> tuple[list[float], list[float]]:
    """Wall and CPU times of ``repeats`` runs of ``argv``."""
    wall, used = [], []
    for _ in range(repeats):
        c0, t0 = cpu(), time.perf_counter()
        subprocess.run(command(argv), env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=False)
        wall.append(time.perf_counter() - t0)
        used.append(cpu() - c0)
    return wall, used


def report(name: str, argv: list[str], times: tuple[list[float], list[float]]) -> None:
    wall, used = times
    print(json.dumps({"workload": name, "argv": argv, "repeats": len(wall),
                      "median_s": round(statistics.median(wall), 4),
                      "min_s": round(min(wall), 4), "max_s": round(max(wall), 4),
                      "cpu_median_s": round(statistics.median(used), 4)}), flush=True)


def start_server(folder: str) -> tuple[subprocess.Popen, str]:
    """A roughgas-server with one worker, once it answers with its worker alive."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    env["ROUGHGAS_LOG_LEVEL"] = "warning"
    log = open(Path(folder) / "server.log", "wb")
    proc = subprocess.Popen([str(BIN / "roughgas-server"), "--db", str(Path(folder) / "b.db"),
                             "--port", str(port), "--workers", "1"], env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    end = time.monotonic() + 60
    while subprocess.run(command(["health", "--url", url, "--retries", "0"]), env=env,
                         capture_output=True, text=True).stdout.find("1 workers") < 0:
        if time.monotonic() > end or proc.poll() is not None:
            raise RuntimeError(f"the server did not start (log: {log.name})")
        time.sleep(0.2)
    return proc, url


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--no-server", action="store_true", help="only the offline workloads")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    for folder in importlib.util.find_spec("roughgas").submodule_search_locations:
        compileall.compile_dir(folder, quiet=1)
    for name, argv in OFFLINE.items():
        report(name, argv, timed(argv, env, args.repeats))
    if args.no_server:
        return
    with tempfile.TemporaryDirectory() as folder:
        proc, url = start_server(folder)
        try:
            env["ROUGHGAS_URL"] = url
            made = subprocess.run(command(["submit", *SMALL, "--wait", "--no-progress"]),
                                  env=env, capture_output=True, text=True)
            if made.returncode != 0:
                raise RuntimeError(f"the sweep failed: {made.stderr}")
            for name, argv in ONLINE.items():
                report(name, argv, timed(argv, env, args.repeats))
        finally:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(30)


if __name__ == "__main__":
    main()
