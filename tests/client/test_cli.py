"""The ``roughgas`` command line against the real server: in-process through ``cli.main`` (fast,
output captured) and through the installed console script (real exit codes and streams)."""
from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import pytest

import roughgas
from roughgas import cli
from roughgas.cli import COMMANDS, build_parser, main

from .conftest import BIN, SMALL, TOKEN

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SMALL_ARGS = ["--n-particles", str(SMALL["n_particles"]), "--tau-max", str(SMALL["tau_max"]),
              "--samples", str(SMALL["samples"]), "--equilibration",
              str(SMALL["equilibration"])]


def roughgas_cmd(*args: str, env: dict[str, str] | None = None,
                 timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "roughgas"), *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture
def env(server, monkeypatch):
    """The server and token through the environment, as a user would set them."""
    monkeypatch.setenv("ROUGHGAS_URL", server.url)
    monkeypatch.setenv("ROUGHGAS_API_TOKEN", TOKEN)


@pytest.fixture(scope="module")
def cli_sweep(server, tmp_path_factory):
    """``roughgas submit ... --replicas 4 --wait``, run once: (exit code, stdout, stderr)."""
    out = roughgas_cmd("--url", server.url, "submit", "--eps", "0.97", "--mu", "0.092",
                       "--beta0", "0.44", "--replicas", "4", "--seed", "51", *SMALL_ARGS,
                       "--token", TOKEN, "--wait")
    return out


# ------------------------------------------------------------------------- help and usage
def test_help():
    out = roughgas_cmd("--help")
    assert out.returncode == 0 and out.stderr == ""
    for word in ("submit", "status", "results", "find", "plot", "theory", "cancel", "health",
                 "ROUGHGAS_URL", "ROUGHGAS_API_TOKEN", "exit codes", "--url", "--token"):
        assert word in out.stdout, word
    theory = roughgas_cmd("theory", "--help")
    assert theory.returncode == 0
    for word in ("critical", "asymptote", "curve", "phase-diagram"):
        assert word in theory.stdout
    submit = roughgas_cmd("submit", "--help")
    assert submit.returncode == 0 and "--wait" in submit.stdout and "--replicas" in submit.stdout
    assert roughgas_cmd("--version").stdout.strip() == f"roughgas {roughgas.__version__}"


# ------------------------------------------------------------------------- what a command loads
#: modules the help, a usage error and (but for the models) the help of any command need not load
HEAVY = ("numpy", "httpx", "httpcore", "matplotlib", "pandas", "tqdm", "xarray", "pyarrow",
         "pydantic", "roughgas.models", "roughgas.client", "roughgas.sweep")
#: what no command but plot, export and the theory's curves needs: arrays, figures, frames;
#: and the optional imports of httpx and httpcore the command line skips, httpx's own command
#: line and httpcore's trio backend (both installed here: the UI tests' selenium brings trio)
NOT_FOR_LISTINGS = ("numpy", "matplotlib", "pandas", "xarray", "pyarrow", "roughgas.analysis",
                    "roughgas.plotting", "roughgas.export", "httpx._main", "trio")


def loaded_by(*argv: str, env: dict[str, str] | None = None) -> set[str]:
    """The modules (and their packages) a fresh interpreter holds after ``cli.main(argv)``."""
    code = ("import json, sys\nfrom roughgas.cli import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                         timeout=120, env=env)
    return set(json.loads(out.stdout.splitlines()[-1]))


def heavy(modules: set[str], names: Sequence[str]) -> list[str]:
    return sorted(n for n in names if n in modules)


@pytest.mark.parametrize("argv", [["--help"], [], ["bogus"], ["--version"], ["status", "x"],
                                  ["status", "--help"], ["results", "--help"],
                                  ["plot", "--help"], ["theory", "--help"],
                                  ["theory", "bogus"]])
def test_help_and_usage_errors_load_nothing_heavy(argv):
    """The help, a command's help and a usage error: no httpx, numpy, matplotlib, no pydantic
    (the flags of submit, find, boltzmann and the theory queries are added only when given)."""
    modules = loaded_by(*argv)
    assert heavy(modules, HEAVY) == [] and "roughgas.cli" in modules


@pytest.mark.parametrize("argv", [["submit", "--help"], ["find", "--help"],
                                  ["boltzmann", "--help"], ["theory", "critical", "--help"],
                                  ["submit", "--eps", "x"]])
def test_the_help_of_generated_flags_loads_the_models_only(argv):
    modules = loaded_by(*argv)
    assert "roughgas.models" in modules
    assert heavy(modules, [m for m in HEAVY if "pydantic" not in m and "models" not in m]) == []


def test_listing_and_submitting_load_no_arrays_nor_httpx_extras(cli_sweep, server):
    """status, find, results, health and submit need httpx and the models, never numpy,
    matplotlib or pandas, nor httpx's command line or httpcore's trio backend."""
    env = {**os.environ, "ROUGHGAS_URL": server.url, "ROUGHGAS_API_TOKEN": TOKEN}
    sid = str(_sweep_id(cli_sweep))
    for argv in (["status"], ["status", sid], ["find", "--limit", "2"], ["results", sid],
                 ["health"], ["submit", "--eps", "0.97", "--mu", "0.092", "--beta0", "0.44",
                              "--replicas", "4", "--seed", "51", *SMALL_ARGS]):
        modules = loaded_by(*argv, env=env)
        assert "httpx" in modules and "roughgas.sweep" in modules, argv
        assert heavy(modules, NOT_FOR_LISTINGS) == [], argv
    assert "numpy" in loaded_by("theory", "curve", "--eps", "0.9", "--mu", "0.2", "--beta0",
                                "0.5", "--n", "3", env=env)


def test_the_parser_filled_on_demand_is_the_whole_parser():
    """main's parser (build_parser(lazy=True)) fills a command when it is given: its help, its
    parse and the top-level help are those of the parser built whole."""
    whole = build_parser()
    assert build_parser(lazy=True).format_help() == whole.format_help()
    commands = [[name] for name in COMMANDS] + [["theory", q] for q in cli.THEORY_QUERIES]
    for argv in commands:
        lazy, full = build_parser(lazy=True), build_parser()
        for name in argv:
            lazy, full = (next(a for a in p._actions if isinstance(a, cli.Commands)).filled(name)
                          for p in (lazy, full))
        assert lazy.format_help() == full.format_help(), argv
    argv = ["submit", "--eps", "0.9", "0.8", "--mu", "inf", "--replicas", "3", "--wait"]
    assert build_parser(lazy=True).parse_args(argv) == whole.parse_args(argv)


@pytest.mark.parametrize("argv", [[], ["bogus"], ["submit", "--replicas", "x"],
                                  ["theory", "critical", "--eps", "0.9"], ["plot", "3"],
                                  ["status", "not-a-number"]])
def test_bad_usage_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert "usage: roughgas" in captured.err and captured.out == ""


# ------------------------------------------------------------------------- the tour
def test_submit_wait(cli_sweep):
    assert cli_sweep.returncode == 0, cli_sweep.stderr
    lines = cli_sweep.stdout.splitlines()
    assert re.match(r"sweep \d+: queued, 4 jobs \(4 new, 0 reused\)", lines[0]), lines[0]
    assert re.match(r"sweep \d+: done, 4 jobs", lines[1])
    assert lines[2].split()[:5] == ["job_id", "state", "eps", "mu", "beta0"]
    rows = [ln.split() for ln in lines[3:]]
    assert len(rows) == 4 and all(r[1:5] == ["done", "0.97", "0.092", "0.44"] for r in rows)
    assert "4.0/4 jobs" in cli_sweep.stderr  # the progress bar went to stderr


def _sweep_id(cli_sweep) -> int:
    return int(re.match(r"sweep (\d+)", cli_sweep.stdout).group(1))


def test_status(cli_sweep, env, capsys):
    sid = _sweep_id(cli_sweep)
    assert main(["status"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ["id", "state", "done", "running", "failed",
                                           "progress", "label"]
    assert any(ln.split()[:3] == [str(sid), "done", "4/4"] for ln in out.splitlines())
    assert main(["status", str(sid)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"sweep {sid}: done, 4 jobs") and len(out.splitlines()) == 6
    assert main(["status", str(sid), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["sweep"]["id"] == sid and len(data["jobs"]) == 4
    assert main(["--json", "status", "--state", "done"]) == 0  # options before the command
    assert sid in [s["id"] for s in json.loads(capsys.readouterr().out)]


def test_results_csv(cli_sweep, env, tmp_path, capsys):
    sid = _sweep_id(cli_sweep)
    path = tmp_path / "out.csv"
    assert main(["results", str(sid), "--csv", str(path)]) == 0
    assert f"wrote 4 rows to {path}" in capsys.readouterr().err
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    for r in rows:
        assert (r["state"], float(r["eps"]), float(r["mu"]), float(r["beta0"])) == \
            ("done", 0.97, 0.092, 0.44)
        assert 0 < float(r["final.T"]) < 1 and r["measured"] and r["theory.paper.phase"]
    with roughgas.Client() as c:  # the same numbers as the library
        finals = sorted(res.T[-1] for res in c.sweep(sid).results())
    assert sorted(float(r["final.T"]) for r in rows) == pytest.approx(finals)
    assert main(["results", str(sid)]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 5
    assert main(["results", str(sid), "--csv", "-"]) == 0
    assert capsys.readouterr().out.startswith("job_id,sweep,sweep_ids,state,seed,kernel_version,")


def test_plot(cli_sweep, env, tmp_path, capsys):
    with roughgas.Client() as c:
        job = c.sweep(_sweep_id(cli_sweep)).jobs()[0].id
    path = tmp_path / "fig.png"
    assert main(["plot", str(job), "-o", str(path)]) == 0
    assert capsys.readouterr().out.strip() == str(path)
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000
    pdf = tmp_path / "fig.pdf"
    assert main(["plot", str(job), "-o", str(pdf), "--theory", "consistent"]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_find(cli_sweep, env, tmp_path, capsys):
    """roughgas find: the jobs of every sweep meeting the filters as a table (job, sweep,
    state, the grid axes, n_particles, seed, tau reached, tau_max), JSON or CSV."""
    sid = _sweep_id(cli_sweep)
    with roughgas.Client() as c:
        jobs = {r.id: r for r in c.find_jobs(sweep=sid)}
        final_T = {i: r.T[-1] for i, r in jobs.items()}
        other = c.submit(eps=0.97, mu=0.092, beta0=0.44, seed=52, n_particles=320, samples=20,
                         tau_max=SMALL["tau_max"], equilibration=SMALL["equilibration"])
        other.wait(progress=False, timeout=120)
    assert len(jobs) == 4
    assert main(["find", "--sweep", str(sid)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["job_id", "sweep", "state", "eps", "mu", "beta0", "beta_min",
                                "cohesion", "method", "n_particles", "seed", "tau_reached",
                                "tau_max"]
    rows = [ln.split() for ln in lines[1:]]
    assert [int(r[0]) for r in rows] == sorted(jobs)
    for r in rows:
        job = jobs[int(r[0])]
        assert r[1:6] == [str(sid), "done", "0.97", "0.092", "0.44"] and r[8] == "edmd"
        assert int(r[10]) == job.seed and float(r[11]) == float(r[12]) == SMALL["tau_max"]
    # filters across sweeps: n_particles picks the other sweep's job, ranges and lists combine
    assert main(["find", "--eps", "0.97", "--mu", "0.092", "0.1", "--n-particles-min", "310",
                 "--state", "done", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert [j["id"] for j in found] == other.job_ids and found[0]["params"]["n_particles"] == 320
    # a parameter that differs between the jobs listed gets its column; sort, limit
    assert main(["find", "--eps", "0.97", "--mu", "0.092", "--beta0", "0.44", "--tau-max", "50",
                 "--sort=-n_particles", "--limit", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = lines[0].split()
    assert header[header.index("n_particles") + 1] == "samples" and len(lines) == 3
    assert lines[1].split()[0] == str(other.job_ids[0])
    assert lines[1].split()[header.index("samples")] == "20"
    path = tmp_path / "found.csv"
    assert main(["find", "--sweep", str(sid), "--csv", str(path)]) == 0
    assert f"wrote 4 rows to {path}" in capsys.readouterr().err
    with open(path, newline="") as f:
        table = list(csv.DictReader(f))
    assert [int(r["job_id"]) for r in table] == sorted(jobs)
    assert all(float(r["final.T"]) == pytest.approx(final_T[int(r["job_id"])]) for r in table)
    assert main(["find", "--sweep", str(sid), "--eps", "0.5"]) == 0
    assert capsys.readouterr().out == "no jobs found\n"
    # bad filters: the client's own error for NaN, the server's 422 for a range, both exit 2
    assert main(["find", "--eps", "nan"]) == 2
    err = capsys.readouterr().err
    assert "invalid parameters\n" in err and "eps:" in err and "HTTP" not in err
    assert main(["find", "--eps-max", "3"]) == 2
    assert "eps_max" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["find", "--state", "finished"])
    assert info.value.code == 2


def test_theory_commands(env, tmp_path, capsys):
    with roughgas.Client() as c:
        crit = c.theory.critical(0.9, 0.5)
        curve = c.theory.curve(0.97, 0.092, 0.44, n=5)
    assert main(["theory", "critical", "--eps", "0.9", "--beta0", "0.5"]) == 0
    lines = dict(ln.split(None, 1) for ln in capsys.readouterr().out.splitlines())
    assert float(lines["mu1"]) == pytest.approx(crit.mu1, rel=1e-5)
    assert float(lines["mu2"]) == pytest.approx(crit.mu2, rel=1e-5)
    assert main(["theory", "critical", "--eps", "0.9", "--beta0", "0.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mu1"] == crit.mu1
    assert main(["theory", "asymptote", "--eps", "0.9", "--mu", "inf", "--beta0", "0.5",
                 "--json"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert a["phase"] == "rough" and a["ratio"] > 0
    path = tmp_path / "curve.csv"
    assert main(["theory", "curve", "--eps", "0.97", "--mu", "0.092", "--beta0", "0.44",
                 "--n", "5", "--csv", str(path)]) == 0
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["T"]) for r in rows] == pytest.approx(list(curve.T), rel=1e-12)
    assert main(["theory", "curve", "--eps", "0.97", "--mu", "0.092", "--beta0", "0.44",
                 "--n", "5", "--theory", "consistent"]) == 0
    assert capsys.readouterr().out.split()[:3] == ["tau", "T", "R"]
    assert main(["theory", "phase-diagram", "--beta0", "0.5", "--eps-points", "4",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["eps"]) == len(d["mu1"]) == len(d["mu2"]) == 4


def test_cancel_and_health(env, capsys, long_params):
    assert main(["health"]) == 0
    assert "2 workers alive" in capsys.readouterr().out
    assert main(["submit", "--eps", "1", "--mu", "0", "--beta0", "0.5", "--n-particles",
                 "500", "--tau-max", "1e6", "--seed", "81", "--json"]) == 0
    created = json.loads(capsys.readouterr().out)
    assert created["jobs_new"] == 1
    sid = created["sweep"]["id"]
    assert main(["cancel", str(sid)]) == 0
    assert capsys.readouterr().out.startswith(f"sweep {sid}: cancelled")


# ------------------------------------------------------------------------- errors
def test_server_errors_exit_1_and_go_to_stderr(env, capsys, port, monkeypatch):
    assert main(["status", "999999999"]) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and "sweep 999999999 not found (HTTP 404)" in captured.err
    assert main(["plot", "999999999", "-o", "x.png"]) == 1
    assert "not found" in capsys.readouterr().err
    monkeypatch.delenv("ROUGHGAS_API_TOKEN")
    assert main(["submit", "--eps", "0.9"]) == 1
    assert "Bearer" in capsys.readouterr().err
    assert main(["--url", f"http://127.0.0.1:{port}", "--retries", "0", "health"]) == 1
    captured = capsys.readouterr()
    assert "cannot reach the roughgas server" in captured.err and captured.out == ""


def test_invalid_parameters_exit_2_naming_the_field(env, capsys):
    assert main(["submit", "--eps", "2", "--n-particles", "300"]) == 2
    err = capsys.readouterr().err
    assert "invalid parameters (HTTP 422)" in err
    assert "eps: Input should be less than or equal to 1 (allowed: each value in [0, 1])" in err
    assert main(["theory", "critical", "--eps", "0.9", "--beta0", "-3"]) == 2
    assert "beta0" in capsys.readouterr().err


def test_console_script_streams_and_codes(server, port):
    ok = roughgas_cmd("theory", "critical", "--eps", "0.9", "--beta0", "0.5",
                      "--url", server.url)
    assert ok.returncode == 0 and "mu1" in ok.stdout and ok.stderr == ""
    bad = roughgas_cmd("--url", server.url, "--token", TOKEN, "submit", "--eps", "2")
    assert bad.returncode == 2 and bad.stdout == "" and "eps" in bad.stderr
    down = roughgas_cmd("--url", f"http://127.0.0.1:{port}", "--retries", "0", "status")
    assert down.returncode == 1 and down.stdout == "" and "cannot reach" in down.stderr
    env = {"ROUGHGAS_URL": server.url, "PATH": str(Path(sys.executable).parent)}
    via_env = roughgas_cmd("health", env=env)
    assert via_env.returncode == 0 and server.url in via_env.stdout


def test_boltzmann_requests_the_dsmc_reference_of_a_job(server, env, capsys):
    """``roughgas boltzmann JOB`` queues the job's DSMC reference (a sweep labelled for it) and
    waits for it; asked again it is the same sweep, its job reused; a DSMC job has none (exit
    1, the server's reason on stderr).  ``Result.request_boltzmann`` is the same call."""
    with roughgas.Client() as c:
        sweep = c.submit(eps=0.65, mu=0.3, beta0=0.5, seed=53, **SMALL)  # a rule of its own
        sweep.wait(progress=False, timeout=120)
        job = sweep.results()[0]
        assert job.boltzmann is None
        assert main(["boltzmann", str(job.id), "--n-particles", "500", "--wait",
                     "--no-progress"]) == 0
        out = capsys.readouterr().out
        assert f"'Boltzmann (DSMC) reference of job {job.id}'" in out and "1 new" in out
        assert main(["boltzmann", str(job.id), "--n-particles", "500", "--json"]) == 0
        again = json.loads(capsys.readouterr().out)
        assert again["jobs_new"] == 0 and again["jobs_reused"] == 1
        same = job.request_boltzmann(n_particles=500)
        assert same.id == again["sweep"]["id"] and same.job_ids == again["job_ids"]
        ref = job.refresh().boltzmann
        assert ref is not None and ref.job_ids == tuple(again["job_ids"])
        dsmc = again["job_ids"][0]
    assert main(["boltzmann", str(dsmc)]) == 1
    assert "itself a DSMC job" in capsys.readouterr().err
    # out of the bounds of the sweep's fields of those names: the server's 422 names the
    # field and its range (exit 2), as the flags' help does
    help_ = " ".join(subprocess.run([str(BIN / "roughgas"), "boltzmann", "--help"],
                                    capture_output=True, text=True).stdout.split())
    for flag, value, field in (("--n-particles", "1", "n_particles"),
                               ("--replicas", "0", "replicas")):
        allowed = roughgas.models.allowed(roughgas.models.SweepRequest, field)
        assert main(["boltzmann", str(job.id), flag, value]) == 2
        err = capsys.readouterr().err
        assert "invalid parameters (HTTP 422)" in err and f"{field}: " in err
        assert f"(allowed: {allowed}" in err and f"; {allowed}" in help_
