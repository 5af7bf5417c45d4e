"""The Dask executor (executors/dispatcher.py, task.py, status.py) with real processes: a
``dask scheduler`` and two ``dask worker``s on 127.0.0.1 (tests/support/dask_cluster.py) fed by
a ``roughgas-server`` with ROUGHGAS_EXECUTOR=dask.  The same curves as the local executor, a
worker killed mid-job, cancellation, priorities, dispatcher and server restarts, the scheduler
away and back, and a worker with another kernel."""
from __future__ import annotations

import os
import signal
import sqlite3
import threading
import time

import numpy as np
import pytest

from roughgas_service.binding import kernel_version
from roughgas_service.executors.cluster import ClusterSource
from roughgas_service.executors.dispatcher import Dispatcher
from roughgas_service.executors.status import DispatcherLock
from roughgas_service.executors.task import (KernelVersionMismatch, TaskSpec, cancel_event_name,
                                             run_task, task_key)
from roughgas_service.jobs import JobSpec, decode_params
from roughgas_service.models import SweepRequest
from roughgas_service.runner import execute
from roughgas_service.settings import Settings
from roughgas_service.storage import JobQueue, SQLiteStorage

from support.dask_cluster import DaskCluster, dask_env, wait_dask_health
from support.interfaces import Only
from support.server import free_port, wait_for
from support.sweeps import (LONG, SMALL, TOKEN, post_and_wait_mid_sweep, post_sweep, wait_job,
                            wait_sweep)

#: a job of a few seconds that records everything (curves, histograms, snapshots)
RECORDING = dict(SMALL, eps=[0.9, 0.7], mu=[0.1], beta0=[0.5], histogram_taus=[1.0, 50.0],
                 snapshot_taus=[5.0], histogram_bins=20, replicas=2)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = DaskCluster(tmp_path_factory.mktemp("dask"), workers=2).start()
    yield c
    c.stop()


@pytest.fixture
def dask_server(make_server, cluster):
    def make(**kw):
        env = dask_env(dask_scheduler=cluster.address, **kw.pop("settings", {}))
        return make_server(workers=1, env=env, **kw).start()
    return make


def reference(job: dict) -> dict[str, np.ndarray]:
    """The job run in this process by the runner the local workers use."""
    return execute(decode_params(job["params"]), job["seed"], lambda *a: None).curves


def stored(db, job_id: int) -> dict[str, bytes]:
    conn = sqlite3.connect(db)
    try:
        return dict(conn.execute("SELECT name, data FROM curves WHERE job_id = ?", (job_id,)))
    finally:
        conn.close()


def test_a_sweep_on_dask_stores_what_the_local_executor_stores(make_server, dask_server,
                                                                 tmp_path):
    srv = dask_server(db=tmp_path / "dask.db", token=TOKEN)
    health = srv.health()["executor"]
    assert health["kind"] == "dask" and health["scheduler_reachable"] is True
    assert health["workers"] == 2 and health["threads"] == 2 and health["capacity"] == 4
    assert health["dashboard"].startswith("http://127.0.0.1:")
    assert srv.health()["workers"][0]["id"] == health["dispatcher_id"]
    local = make_server(db=tmp_path / "local.db", workers=2, token=TOKEN).start()
    assert local.health()["executor"] == {"kind": "local", **{k: None for k in health
                                                             if k != "kind"}}
    ids = {}
    for name, s in (("dask", srv), ("local", local)):
        with s.client() as c:
            out = post_sweep(c, RECORDING)
            assert wait_sweep(c, out["sweep"]["id"], 120)["counts"]["done"] == 4
            ids[name] = out["job_ids"]
            runs = [c.get(f"/jobs/{j}").json()["summary"]["run"] for j in out["job_ids"]]
            assert all(r.get("executor") == ("dask" if name == "dask" else None) for r in runs)
    for jd, jl in zip(ids["dask"], ids["local"]):  # byte for byte, theory curves included
        curves = stored(srv.db, jd)
        assert len(curves) == 13 and curves == stored(local.db, jl)
        for path in ("histograms", "snapshots"):
            with srv.client() as c, local.client() as lc:
                assert c.get(f"/jobs/{jd}/{path}").json()[path] == \
                    lc.get(f"/jobs/{jl}/{path}").json()[path]


def test_kill9_of_a_dask_worker_mid_job_reruns_it_with_the_same_curve(dask_server, cluster,
                                                                        tmp_path):
    """The job and an undisturbed twin (force: the same parameters and seed) run side by side;
    the worker of the first is killed; its rerun gives the twin's curve, bit for bit."""
    srv = dask_server(db=tmp_path / "k.db")
    with srv.client() as c:
        jid = post_sweep(c, LONG)["job_ids"][0]
        twin = post_sweep(c, dict(LONG, force=True))["job_ids"][0]
        wait_job(c, jid, lambda j: j["state"] == "running" and j["progress"]["tau"] > 1.0,
                 60, "the job to be running")
        pid = cluster.worker_pid(task_key(jid, 0))
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        job = wait_job(c, jid, lambda j: j["state"] == "done", 120, "the job to complete")
        assert job["attempts"] == 1 and job["summary"]["run"]["executor"] == "dask"
        undisturbed = wait_job(c, twin, lambda j: j["state"] == "done", 60, "the twin")
        assert undisturbed["attempts"] == 0 and undisturbed["seed"] == job["seed"]
    curves = stored(srv.db, jid)
    assert len(curves) == 13 and curves == stored(srv.db, twin)
    cluster.wait_workers(2)  # the nanny restarted the killed worker


def test_cancelling_a_running_job_stops_its_task_at_the_next_chunk(dask_server, cluster,
                                                                    tmp_path):
    srv = dask_server(db=tmp_path / "c.db")
    with srv.client() as c:
        jid = post_sweep(c, dict(LONG, tau_max=LONG["tau_max"] * 20))["job_ids"][0]
        wait_job(c, jid, lambda j: j["state"] == "running" and j["progress"]["tau"] > 1.0,
                 60, "the job to be running")
        key = task_key(jid, 0)
        assert any(key in keys for keys in cluster.executing().values())
        assert c.post(f"/jobs/{jid}/cancel").json()["state"] == "cancelled"
        cancelled = time.monotonic()
        wait_for(lambda: not any(key in keys for keys in cluster.executing().values()), 10,
                 0.05, "the task to stop")
        # the cancel reaches the dispatcher at its next renewal, the task at its next check
        assert time.monotonic() - cancelled < Settings().chunk_s + 2.0
        job = c.get(f"/jobs/{jid}").json()
        assert job["state"] == "cancelled" and c.get(f"/jobs/{jid}/curve").status_code == 409
    from distributed import Event
    with cluster.client() as dc:
        assert not Event(cancel_event_name(key), client=dc).is_set()  # the task cleared it


def test_priorities_order_the_claims_and_the_dask_queue(dask_server, tmp_path):
    """2 threads, up to 8 tasks in flight: a later sweep of higher priority is claimed before
    the queued jobs of the first, and its tasks start before first-sweep tasks submitted
    earlier but still waiting in Dask (a FIFO would start all of those first)."""
    srv = dask_server(db=tmp_path / "p.db", settings={"in_flight_factor": 4})
    body = dict(SMALL, tau_max=2000.0, samples=10, eps=[0.9 + 0.001 * i for i in range(12)])
    with srv.client() as c:
        low = post_sweep(c, body)
        wait_for(lambda: c.get(f"/sweeps/{low['sweep']['id']}").json()["counts"]["running"]
                 == 8, 60, 0.02, "8 jobs in flight")
        posted = time.time()
        high = post_sweep(c, dict(body, eps=[0.8, 0.81], priority=5))
        for s in (low, high):
            wait_sweep(c, s["sweep"]["id"], 120)
        jobs = {j: c.get(f"/jobs/{j}").json() for j in low["job_ids"] + high["job_ids"]}
    started = {j: job["summary"]["run"]["task_started"] for j, job in jobs.items()}
    in_flight = {j for j in low["job_ids"] if jobs[j]["started_at"] < posted}  # claimed before
    assert len(in_flight) >= 8
    later = [started[j] for j in low["job_ids"] if j not in in_flight]
    first_high, last_high = min(started[j] for j in high["job_ids"]), \
        max(started[j] for j in high["job_ids"])
    assert last_high < min(later)
    assert any(started[j] > last_high for j in in_flight)
    assert first_high > min(started[j] for j in in_flight)


def _state_of(db) -> dict[int, str]:
    conn = sqlite3.connect(db)
    try:
        return dict(conn.execute("SELECT id, state FROM jobs"))
    finally:
        conn.close()


@pytest.mark.parametrize("how", ["kill9_dispatcher", "kill9_server"])
def test_jobs_in_flight_finish_once_after_a_restart(dask_server, tmp_path, how):
    """kill9_dispatcher: the server's supervisor restarts it; kill9_server: SIGKILL of the
    server and its dispatcher, then a new server.  Either way the dispatcher, with the same id,
    hands its previous run's jobs back at once (attempts unchanged) and they finish once."""
    db = tmp_path / "r.db"
    body = dict(LONG, eps=[0.999, 0.9985, 0.998, 0.9975], tau_max=LONG["tau_max"] / 5)
    srv = dask_server(db=db)
    with srv.client() as c:
        sid, ids, before = post_and_wait_mid_sweep(c, body)
        dispatcher = srv.health()["workers"][0]["pid"]
    if how == "kill9_dispatcher":
        os.kill(dispatcher, signal.SIGKILL)
        wait_for(lambda: dispatcher not in srv.worker_pids() and srv.worker_pids(), 30,
                 what="the dispatcher to be restarted")
    else:
        srv.kill_group()
        assert "running" in _state_of(db).values()  # nobody handed them back
        srv = dask_server(db=db)
    done_before = {i for i, j in before.items() if j["state"] == "done"}
    with srv.client() as c:
        sweep = wait_sweep(c, sid, 180)
        assert sweep["counts"]["done"] == 4
        after = {j["id"]: j for j in c.get(f"/sweeps/{sid}/jobs").json()["items"]}
    for i in ids:
        assert after[i]["attempts"] == 0, (how, after[i])
        if i in done_before:  # not run again
            assert after[i]["finished_at"] == before[i]["finished_at"]
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT COUNT(*) FROM jobs").fetchone()[0] == 4
    assert conn.execute("SELECT COUNT(*) FROM curves").fetchone()[0] == 4 * 13
    conn.close()


def test_scheduler_away_jobs_stay_queued_and_resume_when_it_is_back(make_server, tmp_path):
    cl = DaskCluster(tmp_path / "dask", workers=1, port=free_port())
    srv = make_server(db=tmp_path / "u.db", workers=1,
                      env=dask_env(dask_scheduler=cl.address, dask_timeout_s=1)).start()
    try:
        away = wait_dask_health(srv, lambda e: e["error"] is not None, 30, "an error")
        assert away["scheduler_reachable"] is False and away["dispatcher_alive"] is True
        assert away["scheduler"] == cl.address
        with srv.client() as c:
            jid = post_sweep(c, SMALL)["job_ids"][0]
            time.sleep(2.0)
            job = c.get(f"/jobs/{jid}").json()
            assert (job["state"], job["attempts"], job["error"]) == ("queued", 0, None)
            assert srv.health()["status"] == "degraded"  # a job waits, nothing can run it
            cl.start()  # the scheduler comes (back): work resumes
            wait_job(c, jid, lambda j: j["state"] == "done", 60, "the job to run")
            # the scheduler goes away in the middle of a job: back to the queue, not failed
            jid = post_sweep(c, LONG)["job_ids"][0]
            wait_job(c, jid, lambda j: j["progress"]["tau"] > 1.0, 60, "progress")
            cl.stop_scheduler()  # SIGKILL: the workers outlive it (then go too)
            wait_job(c, jid, lambda j: j["state"] == "queued", 30, "the job to be requeued")
            assert wait_dask_health(srv, lambda e: not e["scheduler_reachable"], 30)
            cl.stop()
            cl.start()
            job = wait_job(c, jid, lambda j: j["state"] == "done", 120, "the job to finish")
            assert job["attempts"] == 0 and srv.health()["executor"]["scheduler_reachable"]
            assert srv.health()["status"] == "ok"
    finally:
        cl.stop()


def in_process(store, cluster, tmp_path, dispatcher_id="d1") -> Dispatcher:
    """A dispatcher in this process that sees storage through the JobQueue interface only
    (support/interfaces.Only)."""
    settings = Settings(db=str(tmp_path / "q.db"), executor="dask",
                        dask_scheduler=cluster.address, poll_s=0.01)
    return Dispatcher(Only(store, JobQueue), settings, ClusterSource(settings), dispatcher_id)


def test_the_dispatcher_needs_a_job_queue_alone_and_a_kernel_error_fails_at_once(cluster,
                                                                                 tmp_path):
    store = SQLiteStorage(tmp_path / "q.db")
    specs = SweepRequest(**dict(SMALL, eps=[0.5, 0.6, 0.7])).expand(Settings(), kernel_version())
    bad = SweepRequest(**SMALL).points()[0]
    bad["volume_fraction"] = 0.5  # beyond phi_max(300): only the kernel knows
    created = store.create_sweep({}, 1, 0, specs + [JobSpec(bad, 1, kernel_version())])
    assert in_process(store, cluster, tmp_path).run_forever(idle_exit_s=0.5) == 3
    for jid in created.job_ids[:3]:
        job = store.get_job(jid)
        assert job.state == "done" and job.summary["run"]["executor"] == "dask"
        np.testing.assert_array_equal(store.get_curve(jid)["T"],
                                      reference({"params": job.params, "seed": job.seed})["T"])
    failed = store.get_job(created.job_ids[3])
    assert failed.state == "failed" and failed.attempts == 1  # not retried
    assert failed.error.startswith("kernel error: ") and "volume_fraction: must be in [" \
        in failed.error
    assert store.workers_alive(60) == []  # deregistered
    store.close()


def test_a_stopped_dispatcher_hands_its_jobs_back_and_a_new_one_finishes_them(cluster,
                                                                              tmp_path):
    store = SQLiteStorage(tmp_path / "q.db")
    req = SweepRequest(**dict(LONG, tau_max=LONG["tau_max"] / 5))
    jid = store.create_sweep({}, 1, 0, req.expand(Settings(), kernel_version())).job_ids[0]
    first = in_process(store, cluster, tmp_path)
    thread = threading.Thread(target=first.run_forever)
    thread.start()
    try:
        wait_for(lambda: store.get_job(jid).progress_tau > 1.0, 60, what="progress")
    finally:
        first.stop_requested = True  # as SIGTERM does
        thread.join(30)
    job = store.get_job(jid)
    assert (job.state, job.attempts, job.lease_owner) == ("queued", 0, None)
    assert in_process(store, cluster, tmp_path).run_forever(idle_exit_s=0.5) == 1
    job = store.get_job(jid)
    assert (job.state, job.attempts) == ("done", 0)
    store.close()


def test_a_worker_with_another_kernel_refuses_the_task(cluster):
    req = SweepRequest(**SMALL)
    spec = req.expand(Settings(), kernel_version())[0]
    with cluster.client() as c:
        task = TaskSpec(1, 0, spec.params, spec.seed, "0.0.0-elsewhere", 0.5)
        with pytest.raises(KernelVersionMismatch, match=rf"runs kernel {kernel_version()}, but "
                           r"job 1 needs kernel 0.0.0-elsewhere: .*same roughgas installation"):
            c.submit(run_task, task, key="refused", pure=False).result(60)


def test_one_dispatcher_per_database_and_its_jobs_come_back(tmp_path):
    lock = DispatcherLock(str(tmp_path / "x.db"))
    lock.acquire()
    with pytest.raises(RuntimeError, match=rf"pid {os.getpid()}\) serves the database"):
        DispatcherLock(str(tmp_path / "x.db")).acquire()
    lock.release()
    DispatcherLock(str(tmp_path / "x.db")).acquire()
    store = SQLiteStorage(tmp_path / "x.db")
    req = SweepRequest(**dict(SMALL, eps=[0.5, 0.6, 0.7]))
    store.create_sweep({}, 1, 0, req.expand(Settings(), kernel_version()))
    held = [store.claim("d", 10.0).id, store.claim("d", 10.0).id]
    other = store.claim("w", 10.0).id
    assert store.release_owned("d") == held and store.release_owned("d") == []
    assert [store.get_job(i).state for i in held + [other]] == ["queued", "queued", "running"]
    assert all(store.get_job(i).attempts == 0 for i in held)
    store.close()
