"""The README's "five-minute tour", run end to end as a user runs it: its Python block with the
venv's Python, then every command of its shell block, in order, from a directory with the venv
at ``.venv`` (as the repository's root has it), against a fresh server without a token (as
``make run`` starts it).  Only the server's address is put in (the user's would differ too): in
the Python block's URL, in ``ROUGHGAS_URL`` for the CLI, and in the curl commands.  The checks:
what the blocks print (ids, reuse, the found jobs, the theory's numbers the comments quote),
the files they write (the soda-lime picture is the plot of the soda-lime job, not of the last
job of the loop; the Parquet files hold the jobs they should), and that every id a command
uses is one a command before it printed."""
from __future__ import annotations

import csv
import json
import os
import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from roughgas.export import read_provenance

from .conftest import BIN

README = Path(__file__).resolve().parents[2] / "README.md"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: the address the README's blocks use
README_URL, README_HOST = "http://127.0.0.1:8000", "localhost:8000"


def tour_blocks() -> tuple[str, str, str]:
    """The tour's text, its Python block and its shell block."""
    text = README.read_text()
    section = text.split("## A five-minute tour", 1)[1].split("\n## ", 1)[0]
    python = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    shell = re.findall(r"```sh\n(.*?)```", section, flags=re.S)
    assert len(python) == 1 and len(shell) == 1, "the tour has one Python and one shell block"
    return section, python[0], shell[0]


def shell_commands(block: str) -> list[str]:
    """The commands of a shell block: continuation lines joined, comments dropped."""
    commands = []
    for line in block.replace("\\\n", " ").splitlines():
        line = re.sub(r"(^|\s+)#(\s.*)?$", "", line).strip()
        if line:
            commands.append(line)
    return commands


def png(path: Path) -> bytes:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000, path
    return data


@pytest.fixture
def tour_dir(tmp_path) -> Path:
    """A directory with the venv at .venv, as the repository's root has it."""
    (tmp_path / ".venv").symlink_to(BIN.parent, target_is_directory=True)
    return tmp_path


def test_the_readme_tour_runs_as_written(make_server, tour_dir):
    section, python, shell = tour_blocks()
    server = make_server(workers=2).start()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    env.update(MPLBACKEND="Agg", ROUGHGAS_URL=server.url)

    def run(argv: list[str], what: str) -> str:
        out = subprocess.run(argv, cwd=tour_dir, env=env, capture_output=True, text=True,
                             timeout=600)
        assert out.returncode == 0, f"{what}\n{out.stdout}\n{out.stderr}"
        return out.stdout

    # ---------------------------------------------------------------- the Python block
    assert README_URL in python
    out = run([".venv/bin/python", "-c", python.replace(README_URL, server.url)], "python")
    lines = out.splitlines()
    m = re.match(r"sweep (\d+) jobs \[([\d, ]+)\] \((\d+) new, (\d+) reused\)", lines[0])
    assert m, lines[0]
    sweep_id, job_ids = int(m.group(1)), [int(x) for x in m.group(2).split(", ")]
    assert (int(m.group(3)), int(m.group(4))) == (4, 0)
    said = re.search(r"this is sweep (\d+) with jobs \[([\d, ]+)\]", " ".join(section.split()))
    assert said and int(said.group(1)) == sweep_id
    assert [int(x) for x in said.group(2).split(", ")] == job_ids
    results = [ln.split() for ln in lines[1:5]]
    assert [int(r[0]) for r in results] == job_ids
    mu = {int(r[0]): float(r[1]) for r in results}
    assert [mu[j] for j in job_ids] == [0.092, 0.092, float("inf"), float("inf")]
    soda = [j for j in job_ids if mu[j] == 0.092]
    # the picture is the soda-lime job's plot, byte for byte, and not the last job's
    ref = "from roughgas import Client\nimport sys\n" \
          "Client(sys.argv[1]).result(int(sys.argv[2])).plot().figure.savefig(sys.argv[3])"
    for job in (soda[0], job_ids[-1]):
        run([".venv/bin/python", "-c", ref, server.url, str(job), f"ref-{job}.png"], "ref")
    picture = png(tour_dir / "soda-lime.png")
    assert picture == png(tour_dir / f"ref-{soda[0]}.png")
    assert picture != png(tour_dir / f"ref-{job_ids[-1]}.png")
    png(tour_dir / "sweep.png")
    curves = pd.read_parquet(tour_dir / "curves.parquet")
    assert sorted(curves.job_id.unique()) == job_ids
    assert read_provenance(tour_dir / "curves.parquet")["sweep"]["id"] == sweep_id
    found = [ln.split() for ln in lines if ln.startswith("found job")]
    assert [(int(f[2]), int(f[5])) for f in found] == [(j, sweep_id) for j in soda]
    critical = lines[-1]
    quoted = re.search(r"# mu1 = ([\d.]+), mu2 = ([\d.]+) \(consistent\)", python)
    assert "theory='consistent'" in critical and quoted
    for name, value in zip(("mu1", "mu2"), quoted.groups()):
        got = float(re.search(rf"{name}=([\d.e-]+)", critical).group(1))
        assert round(got, len(value.split(".")[1])) == float(value), (name, critical)

    # ---------------------------------------------------------------- the shell block
    commands = shell_commands(shell)
    outputs: list[tuple[str, str]] = []
    for command in commands:
        outputs.append((command, run(["bash", "-c", command.replace(
            README_HOST, server.url.removeprefix("http://"))], command)))

    def output(prefix: str) -> str:
        return next(o for c, o in outputs if c.startswith(prefix))

    def used(pattern: str) -> set[int]:
        return {int(x) for c in commands for x in re.findall(pattern, c)}

    submitted = output(".venv/bin/roughgas submit").splitlines()
    m = re.match(r"sweep (\d+): \w+, 4 jobs \((\d) new, (\d) reused\)", submitted[0])
    assert m, submitted[0]
    cli_sweep = int(m.group(1))
    assert (int(m.group(2)), int(m.group(3))) == (2, 2)  # the soda-lime replicas reused
    cli_jobs = [int(row.split()[0]) for row in submitted[3:]]
    assert set(soda) < set(cli_jobs) and len(cli_jobs) == 4
    claim = re.search(r"sweep (\d+): .*jobs (\d+) and (\d+) of sweep (\d+) and the new (\d+) "
                      r"and (\d+)", shell)
    assert claim and [int(x) for x in claim.groups()] == [cli_sweep, *soda, sweep_id,
                                                         *sorted(set(cli_jobs) - set(soda))]
    # every id a command uses is one printed before it
    assert used(r"roughgas (?:status|results|export) (\d+)") | used(r"--sweep (\d+)") == \
        {cli_sweep}
    assert used(r"--job (\d+)") <= set(cli_jobs) - set(soda)
    assert used(r"/sweeps/(\d+)") == {sweep_id} and used(r"/jobs/(\d+)/") <= set(job_ids)
    assert output(f".venv/bin/roughgas status {cli_sweep}").startswith(
        f"sweep {cli_sweep}: done, 4 jobs")
    with open(tour_dir / "out.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(int(r["job_id"]) for r in rows) == cli_jobs and {r["state"] for r in rows} \
        == {"done"}
    png(tour_dir / "fig.png")
    png(tour_dir / "job.png")
    assert sorted(pd.read_parquet(tour_dir / "curves2.parquet").job_id.unique()) == cli_jobs
    found_cli = [int(ln.split()[0]) for ln in output(".venv/bin/roughgas find").splitlines()[1:]]
    assert found_cli == cli_jobs
    assert re.search(r"every sweep's: jobs " + ", ".join(map(str, cli_jobs[:-1])) +
                     f" and {cli_jobs[-1]}", shell)
    assert "mu1" in output(".venv/bin/roughgas theory critical")
    assert output(".venv/bin/roughgas theory asymptote").split()[:2] == ["theory", "paper"]
    again = json.loads(output("curl -s -X POST"))
    assert again["sweep"]["id"] == sweep_id and again["existing"] and again["jobs_new"] == 0
    assert sorted(again["job_ids"]) == job_ids
    assert json.loads(output(f"curl -s localhost:8000/sweeps/{sweep_id}"))["state"] == "done"
    assert output("curl -s 'localhost:8000/jobs/").splitlines()[0].startswith("tau,T,R,")
    search = json.loads(output("curl -s 'localhost:8000/jobs?"))
    assert search["total"] == len(set(job_ids) | set(cli_jobs)) and len(search["items"]) == 2
    assert all(j["state"] == "done" and j["params"]["mu"] in (0.092, "inf")
               for j in search["items"])
    assert json.loads(output("curl -s 'localhost:8000/theory/critical"))["theory"] == "paper"
