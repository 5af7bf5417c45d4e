"""Where the Dask executor's cluster comes from (executors/cluster.py): ``--dask-cluster local``
(distributed.LocalCluster), ``--dask-cluster jobqueue`` with dask-jobqueue's local job class
(its stand-in for a batch system) scaling from no worker, the README's SLURM setup rendered as
a job script, the checks of the settings, and the compose override of the Dask services."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from roughgas_service.errors import InputError
from roughgas_service.executors.cluster import ClusterSource, jobqueue_cluster
from roughgas_service.settings import Settings

from support.dask_cluster import dask_env, wait_dask_health
from support.sweeps import SMALL, post_sweep, wait_sweep

REPO = Path(__file__).resolve().parents[2]


def run_small_sweep(srv) -> list[dict]:
    with srv.client() as c:
        out = post_sweep(c, dict(SMALL, eps=[0.5, 0.6]))
        assert wait_sweep(c, out["sweep"]["id"], 120)["counts"]["done"] == 2
        return [c.get(f"/jobs/{j}").json() for j in out["job_ids"]]


def test_a_local_cluster_started_by_the_dispatcher(make_server, tmp_path):
    srv = make_server(db=tmp_path / "l.db", workers=1,
                      env=dask_env(dask_cluster="local", max_workers=2)).start()
    executor = wait_dask_health(srv, lambda e: e["workers"] == 2, 60, "2 Dask workers")
    assert executor["cluster"] == "local" and executor["scheduler_reachable"]
    assert executor["scheduler"].startswith("tcp://127.0.0.1:") and executor["threads"] == 2
    assert executor["dashboard"].startswith("http://127.0.0.1:")
    jobs = run_small_sweep(srv)
    assert {j["summary"]["run"]["executor"] for j in jobs} == {"dask"}
    assert all(j["summary"]["run"]["worker"].startswith("tcp://127.0.0.1:") for j in jobs)


def test_a_jobqueue_cluster_grows_from_no_worker(make_server, tmp_path):
    """dask-jobqueue's LocalCluster runs each "batch job" as a local process; its settings come
    from the user's Dask configuration (DASK_CONFIG/jobqueue.yaml), as on a real batch system."""
    config = tmp_path / "dask-config"
    config.mkdir()
    (config / "jobqueue.yaml").write_text(yaml.safe_dump({"jobqueue": {"local": {
        "cores": 1, "processes": 1, "memory": "1GB", "scheduler-options": {"host": "127.0.0.1"},
        "worker-extra-args": ["--host", "127.0.0.1"], "log-directory": str(tmp_path / "jobs")}}}))
    env = dict(dask_env(dask_cluster="jobqueue", dask_jobqueue="local", min_workers=0,
                        max_workers=2), DASK_CONFIG=str(config))
    srv = make_server(db=tmp_path / "j.db", workers=1, env=env).start()
    executor = wait_dask_health(srv, lambda e: e["scheduler_reachable"], 60, "the scheduler")
    assert executor["cluster"] == "jobqueue:local" and executor["workers"] == 0
    jobs = run_small_sweep(srv)  # the dispatcher's first tasks make the cluster grow
    assert {j["summary"]["run"]["executor"] for j in jobs} == {"dask"}
    assert all(j["summary"]["run"]["worker"].startswith("tcp://127.0.0.1:") for j in jobs)


def readme_jobqueue_yaml() -> dict:
    section = (REPO / "README.md").read_text().split("## Running on a cluster", 1)[1]
    block = re.search(r"```yaml\n(jobqueue:.*?)```", section, re.S)
    assert block, "the README's jobqueue.yaml example"
    return yaml.safe_load(block.group(1))


def test_the_readme_slurm_setup_renders_this_job_script():
    import dask

    config = readme_jobqueue_yaml()
    slurm = config["jobqueue"]["slurm"]
    with dask.config.set(config), dask.config.set(
            {"jobqueue.slurm.scheduler-options": {"host": "127.0.0.1"}}):
        cluster = jobqueue_cluster(Settings(executor="dask", dask_cluster="jobqueue",
                                            dask_jobqueue="slurm"))
        try:
            script = cluster.job_script()
            address = cluster.scheduler_address
        finally:
            cluster.close()
    lines = script.splitlines()
    assert lines[0] == "#!/usr/bin/env bash"
    assert slurm["memory"] == "32GB"  # = 29.8 GiB, which SLURM is asked for rounded up
    for directive in (f"-p {slurm['queue']}", f"-A {slurm['account']}",
                      f"--cpus-per-task={slurm['cores']}", f"-t {slurm['walltime']}",
                      "--mem=30G"):
        assert f"#SBATCH {directive}" in lines, directive
    command = next(line for line in lines if "dask_worker" in line)
    assert command.startswith(f"{slurm['python']} -m distributed.cli.dask_worker {address} ")
    per_worker = slurm["cores"] // slurm["processes"]
    assert f"--nworkers {slurm['processes']}" in command and \
        f"--nthreads {per_worker}" in command and "--nanny" in command


def test_the_settings_name_exactly_one_cluster():
    with pytest.raises(InputError, match="dask_scheduler: the Dask executor needs a cluster"):
        ClusterSource(Settings(executor="dask"))
    with pytest.raises(InputError, match="dask_scheduler: .*not both") as err:
        ClusterSource(Settings(dask_scheduler="tcp://127.0.0.1:8786", dask_cluster="local"))
    assert err.value.field == "dask_scheduler"
    with pytest.raises(InputError, match="min_workers: 5 exceeds max_workers") as err:
        ClusterSource(Settings(dask_cluster="jobqueue", min_workers=5, max_workers=2))
    assert err.value.allowed == "0 .. 2"
    with pytest.raises(ValueError, match="dask_jobqueue"):
        Settings(dask_jobqueue="torque")
    source = ClusterSource(Settings(dask_cluster="jobqueue", dask_jobqueue="pbs"))
    assert source.name == "jobqueue:pbs" and source.adaptive and source.cluster is None


def test_the_compose_override_runs_a_scheduler_and_scalable_dask_workers():
    base = yaml.safe_load((REPO / "docker" / "compose.yml").read_text())
    dask_file = yaml.safe_load((REPO / "docker" / "compose.dask.yml").read_text())
    services = dask_file["services"]
    assert set(services) - set(base["services"]) == {"scheduler", "dask-worker"}
    scheduler, worker = services["scheduler"], services["dask-worker"]
    assert scheduler["command"][:3] == ["dask", "scheduler", "--port"]
    port = scheduler["command"][3]
    assert worker["command"][:3] == ["dask", "worker", f"tcp://scheduler:{port}"]
    assert worker["deploy"]["replicas"] >= 1 and services["worker"]["deploy"]["replicas"] == 0
    for s in (scheduler, worker):  # the server's image: the same kernel everywhere
        assert s["image"] == base["services"]["server"]["image"]
        assert s["environment"]["DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES"] == "0"
    env = services["server"]["environment"]
    assert env == {"ROUGHGAS_EXECUTOR": "dask",
                   "ROUGHGAS_DASK_SCHEDULER": f"tcp://scheduler:{port}"}
