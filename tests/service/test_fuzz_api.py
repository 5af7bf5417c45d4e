"""Schemathesis against the live OpenAPI document of a real ``roughgas-server`` (issue 11, "Fuzzing,
kept running"): no input may answer 5xx, and every response must be one the document promises
(a documented status code, the documented content type, a body valid against its model); an input
the document forbids must be refused.

Three clients: a server without a token (every operation), and one with ROUGHGAS_API_TOKEN set,
fuzzed without the token (the sweeps, jobs and health routes: the POSTs must answer a documented
401, the reads must still answer) and with it (the POSTs, the only routes the token guards).  The
theory routes are pure functions of their query, the same on both servers: fuzzed once.  The servers run no worker (a fuzzed sweep stays
queued: the kernel has its own fuzz), over a database that holds one finished job, id 1, with its
curve, histograms and snapshots, which the boundary value 1 of the coverage phase reaches.

Deterministic: schemathesis' deterministic mode (Hypothesis derandomized, no example database, so
no seed and no state carried from one run to the next).  ``make test`` runs a
bounded number of cases per operation; ``make fuzz-api`` runs ten times as many under a time limit
(ROUGHGAS_FUZZ_EXAMPLES, ROUGHGAS_FUZZ_MAX_S) and prints schemathesis' summary.  A failure is
reported with schemathesis' own summary: one entry per distinct failure, each with a curl line
that reproduces it.
"""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

from support.server import BIN, Server
from support.sweeps import SMALL, TOKEN, post_sweep, wait_sweep

EXAMPLES = int(os.environ.get("ROUGHGAS_FUZZ_EXAMPLES", "10"))
#: ``make fuzz-api``: a time budget per client, which schemathesis fills by repeating its fuzzing
#: and stateful phases; unset (``make test``), the run ends when the cases are done
MAX_S = os.environ.get("ROUGHGAS_FUZZ_MAX_S")
CHECKS = ("not_a_server_error", "status_code_conformance", "content_type_conformance",
          "response_schema_conformance", "response_headers_conformance",
          "negative_data_rejection")
#: a configured cap of the servers: the coverage phase posts grids of 10 000 values per field,
#: which expand into 10 000 jobs each (3 s a request) under the default cap
CAPS = {"ROUGHGAS_MAX_JOBS_PER_SWEEP": "100"}
#: client -> (server, token sent, extra checks, operations)
CLIENTS = {
    "open": ("open", False, (), ()),
    "token-server-without-token": ("token", False, (), ("--exclude-tag", "theory")),
    "token-server-with-token": ("token", True, ("ignored_auth",), ("--include-method", "POST")),
}


@pytest.fixture(scope="module")
def fuzz_servers(tmp_path_factory):
    """{"open": server, "token": server}, both without workers, over one database whose job 1 is
    done (a finished job, made first by a server with one worker)."""
    db = tmp_path_factory.mktemp("fuzz") / "roughgas.db"
    maker = Server(db, workers=1, lease_s=10.0).start()
    try:
        with maker.client() as c:
            body = dict(SMALL, eps=[0.9], mu=[0.3], beta0=[0.5], seed=1,
                        histogram_taus=[1.0], snapshot_taus=[1.0])
            created = post_sweep(c, body)
            assert created["job_ids"] == [1]
            wait_sweep(c, created["sweep"]["id"], timeout=120.0)
    finally:
        maker.stop(timeout=20.0)
        maker.kill_group()
    servers = {"open": Server(db, workers=0, env=CAPS),
               "token": Server(db, workers=0, token=TOKEN, env=CAPS)}
    try:
        for s in servers.values():
            s.start()
        yield servers
    finally:
        for s in servers.values():
            s.stop(timeout=20.0)
            s.kill_group()


def schemathesis_run(url: str, *, token: bool, checks: tuple[str, ...], options: tuple[str, ...],
                     cwd: Path) -> subprocess.CompletedProcess:
    """One deterministic ``schemathesis run`` of the live document at url."""
    command = [str(BIN / "schemathesis"), "run", url + "/openapi.json",
               "--checks", ",".join(CHECKS + checks), "--max-examples", str(EXAMPLES),
               "--generation-deterministic",
               "--workers", "1", "--request-timeout", "30", "--no-color",
               "--continue-on-failure", *options]
    if MAX_S:
        command += ["--max-time", MAX_S]
    if token:
        command += ["--header", f"Authorization: Bearer {TOKEN}"]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True,
                          timeout=int(MAX_S or 0) * 2 + 300)


def failure_report(output: str) -> str:
    """schemathesis' failure entries and summary, without its progress lines."""
    start = output.find("=== FAILURES ===")
    return output[start:] if start >= 0 else output[-20000:]


@pytest.mark.parametrize("client", CLIENTS)
def test_fuzzed_requests_get_documented_answers(fuzz_servers, client, tmp_path):
    """0 server errors and 0 schema violations over a bounded, derandomized set of cases per
    operation (every phase: coverage of the boundaries, fuzzing, stateful sequences)."""
    server, token, checks, options = CLIENTS[client]
    run = schemathesis_run(fuzz_servers[server].url, token=token, checks=checks,
                           options=options, cwd=tmp_path)
    summary = re.search(r"={5,} SUMMARY ={5,}.*", run.stdout, re.S)
    print(f"\n--- schemathesis, {client} ---\n" + (summary.group(0) if summary else run.stdout))
    assert run.returncode == 0, failure_report(run.stdout) + run.stderr[-2000:]
