"""The worker: what a job records, determinism under chunking, cancellation, graceful stop,
kernel errors (in process); and fault tolerance against a real server: kill -9 of a worker in
the middle of a job, and a whole-server stop and restart in the middle of a sweep."""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import threading
import time

import numpy as np
import pytest

from roughgas_service.binding import kernel_version
from roughgas_service.jobs import JobSpec, decode_params
from roughgas_service.models import SweepRequest
from roughgas_service.settings import Settings
from roughgas_service.storage import SQLiteStorage, StorageUnavailable
from roughgas_service.runner import sample_times
from roughgas_service.worker import PatientQueue, Worker

from support.server import BIN, wait_for
from support.sweeps import (LONG, SMALL, post_and_wait_mid_sweep, post_sweep, wait_job,
                            wait_sweep)


@pytest.fixture
def store(tmp_path):
    s = SQLiteStorage(tmp_path / "w.db")
    yield s
    s.close()


def submit(store, **body):
    req = SweepRequest(**body)
    return store.create_sweep(req.model_dump(mode="json"), req.seed, req.priority,
                              req.expand(Settings(), kernel_version()), force=req.force)


def run_one(store, settings=None, wid="w", **kw):
    w = Worker(store, settings or Settings(lease_s=10.0), wid, **kw)
    job = store.claim(w.id, w.settings.lease_s, w.kernel_version)
    assert job is not None
    return w.run_job(job), job.id


def test_sample_times():
    t = sample_times(0.01, 100.0, 5)
    assert t[0] == 0.0 and t[1] == 0.01 and t[-1] == 100.0 and len(t) == 6
    np.testing.assert_allclose(t[1:], [0.01, 0.1, 1, 10, 100])


def test_job_records_everything_and_a_chunked_rerun_is_identical(store):
    body = dict(SMALL, eps=[0.9], mu=[0.1], beta0=[0.5], histogram_taus=[1.0, 50.0],
                snapshot_taus=[5.0], histogram_bins=20)
    created = submit(store, **body)
    state, jid = run_one(store)
    assert state == "done"
    job = store.get_job(jid)
    curve = store.get_curve(jid)
    assert len(curve["tau"]) == SMALL["samples"] + 1 and curve["tau"][0] == 0.0
    assert curve["tau"][-1] == SMALL["tau_max"] and curve["T"][0] == pytest.approx(1.0)
    assert np.all(np.diff(curve["collisions"]) >= 0)
    for name in ("theory.paper.T", "theory.paper.R", "theory.consistent.T",
                 "theory.consistent.R"):  # both theories stored on the same grid
        assert curve[name].shape == curve["tau"].shape and curve[name][0] == pytest.approx(
            1.0 if name.endswith("T") else 0.0)
    assert curve["sliding"][-1] + curve["sticking"][-1] + curve["floored"][-1] + \
        curve["tc_elastic"][-1] == curve["collisions"][-1]
    hists = store.get_histograms(jid)
    assert [(h.tau, h.quantity) for h in hists] == [(1.0, "ln_w"), (1.0, "v"), (50.0, "ln_w"),
                                                    (50.0, "v")]
    assert all(h.counts.sum() + h.excluded == 300 and len(h.edges) == 21 for h in hists)
    snaps = store.get_snapshots(jid)
    assert len(snaps) == 1 and snaps[0].v.shape == (300, 3) and snaps[0].w.shape == (300, 3)
    s = job.summary
    for key in ("final", "counts", "exponents", "measured", "theory", "run"):
        assert key in s
    assert set(s["theory"]) == {"paper", "consistent"}
    assert "deviation" in s["theory"]["consistent"] and s["final"]["T"] == curve["T"][-1]

    # the same job again (force), in chunks of a few collisions: bit-identical results
    again = submit(store, **dict(body, force=True))
    assert again.new == 1
    tiny = Settings(lease_s=10.0, chunk_s=1e-4)
    state, jid2 = run_one(store, tiny, initial_budget=7, min_budget=7)
    assert state == "done" and jid2 != jid
    assert store.get_job(jid2).summary["run"]["chunks"] > 2 * job.summary["run"]["chunks"]
    curve2 = store.get_curve(jid2)
    for k in curve:
        np.testing.assert_array_equal(curve[k], curve2[k])
    np.testing.assert_array_equal(store.get_snapshots(jid2)[0].w, snaps[0].w)
    assert created.job_ids != again.job_ids


def test_a_dsmc_job_records_velocities_without_positions(store):
    """method "dsmc" runs through the same worker and runner: curves (T decays from 1, the
    collision counters add up), histograms and velocity snapshots; a chunked rerun is
    bit-identical, and the job differs from the event-driven one of the same point."""
    body = dict(SMALL, eps=[0.9], mu=[0.1], beta0=[0.5], method=["dsmc"], n_particles=2000,
                histogram_taus=[1.0], snapshot_taus=[5.0], histogram_bins=20)
    submit(store, **body)
    state, jid = run_one(store)
    assert state == "done", store.get_job(jid).error
    curve = store.get_curve(jid)
    assert curve["T"][0] == pytest.approx(1.0) and curve["T"][-1] < 0.5
    assert curve["sliding"][-1] + curve["sticking"][-1] + curve["floored"][-1] + \
        curve["tc_elastic"][-1] == curve["collisions"][-1]
    assert [h.quantity for h in store.get_histograms(jid)] == ["ln_w", "v"]
    snap = store.get_snapshots(jid)[0]
    assert snap.v.shape == (2000, 3) and np.all(np.isfinite(snap.w))
    assert store.get_job(jid).params["method"] == "dsmc"
    submit(store, **dict(body, force=True))
    state, jid2 = run_one(store, Settings(lease_s=10.0, chunk_s=1e-4), initial_budget=97,
                          min_budget=97)
    assert state == "done"
    for k, column in store.get_curve(jid2).items():
        np.testing.assert_array_equal(column, curve[k])
    edmd = submit(store, **dict(body, method=["edmd"]))
    assert edmd.new == 1


def _long_job(store):
    submit(store, **dict(LONG))
    w = Worker(store, Settings(lease_s=10.0), "w")
    job = store.claim(w.id, 10.0, w.kernel_version)
    return w, job


def _cancel_when(store, w, job, ready) -> tuple[str, float]:
    """Run the claimed job and cancel it from another thread once ready() is true: its end
    state and the seconds from the cancel to run_job's return."""
    marks = {}

    def cancel():
        wait_for(ready, 60, what="the moment to cancel")
        marks["cancel"] = time.monotonic()
        store.cancel_job(job.id)

    t = threading.Thread(target=cancel)
    t.start()
    state = w.run_job(job)
    stopped = time.monotonic()
    t.join()
    return state, stopped - marks["cancel"]


def _spy_renewals(store, monkeypatch) -> list[tuple[float, float]]:
    """(time, progress tau) of every lease renewal from now on."""
    renewals: list[tuple[float, float]] = []
    renew = store.renew
    monkeypatch.setattr(store, "renew", lambda *a: renewals.append((time.monotonic(), a[3])) or
                        renew(*a))
    return renewals


def test_cancellation_stops_within_one_chunk(store):
    w, job = _long_job(store)
    state, took = _cancel_when(store, w, job, lambda: store.get_job(job.id).progress_tau > 1.0)
    assert state == "cancelled"
    assert took < w.settings.chunk_s + 0.5
    j = store.get_job(job.id)
    assert j.state == "cancelled" and j.progress_tau < LONG["tau_max"]
    assert store.get_curve(job.id) is None


def test_equilibration_runs_in_chunks_that_renew_the_lease(store, monkeypatch):
    """Equilibration is chunked like the run (no helper thread): the lease is renewed with
    progress 0 again and again before tau = 0, never more than a lease apart."""
    submit(store, **dict(SMALL, n_particles=2000, equilibration=300.0, tau_max=1.0))
    renewals = _spy_renewals(store, monkeypatch)
    state, _ = run_one(store, Settings(lease_s=2.0, chunk_s=0.02))
    assert state == "done"
    before_tau0 = [t for t, tau in renewals if tau == 0.0]
    assert len(before_tau0) > 5, len(before_tau0)
    assert max(np.diff([t for t, _ in renewals])) < 2.0


#: a job whose equilibration lasts about a minute here (3e7 collisions of 3e5 particles)
BIG = dict(SMALL, n_particles=300_000, equilibration=200.0, tau_max=1.0, samples=4)


def test_cancel_during_equilibration_stops_within_two_seconds(store, monkeypatch):
    """A job cancelled while it equilibrates stops at the next chunk, not at the end of the
    equilibration (before the chunked equilibration a 2M-particle job kept its worker 154 s)."""
    submit(store, **BIG)
    w = Worker(store, Settings(lease_s=10.0), "w")
    job = store.claim(w.id, 10.0, w.kernel_version)
    renewals = _spy_renewals(store, monkeypatch)
    state, took = _cancel_when(store, w, job, lambda: len(renewals) >= 3)
    assert state == "cancelled" and {tau for _, tau in renewals} == {0.0}  # still equilibrating
    assert took < 2.0 + w.settings.chunk_s
    assert store.get_job(job.id).state == "cancelled"


def test_sigterm_stops_a_worker_process_promptly(tmp_path):
    """SIGTERM to a real roughgas-worker in the middle of an equilibration: the job goes back to
    the queue unchanged and the process exits within a chunk or so, long before the
    supervisor's 10 s grace period would SIGKILL it."""
    db = tmp_path / "sigterm.db"
    store = SQLiteStorage(db)
    jid = submit(store, **BIG).job_ids[0]
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROUGHGAS_")}
    proc = subprocess.Popen([str(BIN / "roughgas-worker"), "--db", str(db), "--lease-s", "30"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for(lambda: store.get_job(jid).state == "running", 60, what="the job to start")
        time.sleep(1.5)  # well into the equilibration (about a minute)
        assert store.get_job(jid).progress_tau == 0.0
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=20)
        took = time.monotonic() - sent
    finally:
        proc.kill()
        proc.wait()
    assert rc == 0, proc.stderr.read().decode()
    assert took < 3.0, took
    j = store.get_job(jid)
    assert j.state == "queued" and j.attempts == 0 and j.lease_owner is None
    store.close()


def test_graceful_stop_releases_the_job(store):
    w, job = _long_job(store)

    def stop():
        wait_for(lambda: store.get_job(job.id).progress_tau > 1.0, 60, what="progress")
        w.stop_requested = True

    t = threading.Thread(target=stop)
    t.start()
    assert w.run_job(job) == "released"
    t.join()
    j = store.get_job(job.id)
    assert j.state == "queued" and j.attempts == 0 and j.lease_owner is None


def test_kernel_error_fails_the_job_with_the_kernel_message(store):
    p = SweepRequest(**SMALL).points()[0]
    p["volume_fraction"] = 0.5  # beyond phi_max(300): only the kernel knows
    store.create_sweep({}, 1, 0, [JobSpec(p, 1, kernel_version())])
    state, jid = run_one(store)
    j = store.get_job(jid)
    assert state == "failed" and j.state == "failed" and j.attempts == 1
    assert "volume_fraction: must be in [" in j.error


def test_worker_loop_runs_the_queue(store):
    submit(store, **dict(SMALL, eps=[0.5, 0.6, 0.7]))
    w = Worker(store, Settings(lease_s=10.0, poll_s=0.01))
    assert w.run_forever(idle_exit_s=0.2) == 3
    assert store.queue_depth()["done"] == 3 and store.workers_alive(60) == []


def test_idle_worker_wakes_on_a_new_sweep_well_before_its_poll_interval(store, tmp_path):
    w = Worker(store, Settings(lease_s=10.0, poll_s=30.0))
    claims = []
    claim = store.claim
    store.claim = lambda *a, **k: claims.append(time.monotonic()) or claim(*a, **k)
    t = threading.Thread(target=w.run_forever, kwargs={"max_jobs": 1}, daemon=True)
    other = SQLiteStorage(tmp_path / "w.db")
    t.start()
    try:
        wait_for(lambda: len(claims) >= 1, 10, what="the first claim")
        time.sleep(0.2)
        assert len(claims) == 1  # idle: no claim (no write lock, no query) without a commit
        submit(other, **SMALL)
        posted = time.monotonic()
        t.join(60)
        assert not t.is_alive() and claims[1] - posted < 1.0  # not poll_s = 30 s later
        assert store.queue_depth()["done"] == 1
    finally:
        w.stop_requested = True
        t.join(10)
        other.close()


def test_theory_is_computed_once_per_parameter_point(store, monkeypatch):
    from roughgas_service import analysis
    analysis._theory_curves_of.cache_clear()  # other tests may have computed these points
    calls = []
    real = analysis.theory_curves
    monkeypatch.setattr(analysis, "theory_curves", lambda p, tau: calls.append(1) or real(p, tau))
    submit(store, **dict(SMALL, replicas=2))
    submit(store, **dict(SMALL, eps=[0.8]))
    w = Worker(store, Settings(lease_s=10.0, poll_s=0.01))
    assert w.run_forever(idle_exit_s=0.2) == 3
    assert len(calls) == 2  # the two replicas share one theory
    ids = [j.id for j in store.list_sweep_jobs(1)[0]] + [j.id for j in store.list_sweep_jobs(2)[0]]
    curves = [store.get_curve(i) for i in ids]
    np.testing.assert_array_equal(curves[0]["theory.paper.T"], curves[1]["theory.paper.T"])
    assert not np.array_equal(curves[0]["theory.paper.T"], curves[2]["theory.paper.T"])
    ref = real(decode_params(store.get_job(ids[2]).params), curves[2]["tau"])
    np.testing.assert_array_equal(curves[2]["theory.consistent.R"], ref["consistent"]["R"])


# ----------------------------------------------------------------------------- fault tolerance
def test_kill9_worker_mid_job_completes_with_the_same_curve(make_server, tmp_path):
    srv = make_server(workers=2, lease_s=2.0).start()
    with srv.client() as c:
        out = post_sweep(c, LONG)
        jid = out["job_ids"][0]
        wait_job(c, jid, lambda j: j["state"] == "running" and j["progress"]["tau"] > 1.0,
                 60, "the job to be running")
        pid = next(w["pid"] for w in srv.health()["workers"] if w["job_id"] == jid)
        os.kill(pid, signal.SIGKILL)
        job = wait_job(c, jid, lambda j: j["state"] == "done", 120, "the job to complete")
        assert job["attempts"] == 1 and "expired" not in (job["error"] or "")
        assert job["summary"]["run"]["worker"].split(":")[1] != str(pid)
        curve = c.get(f"/jobs/{jid}/curve").json()
        # the supervisor restarted the killed worker
        wait_for(lambda: srv.health()["workers_alive"] == 2 and pid not in srv.worker_pids(),
                 30, what="the worker to be restarted")
    # an uninterrupted run of the same job, in this process
    ref_store = SQLiteStorage(tmp_path / "ref.db")
    submit(ref_store, **LONG)
    state, rid = run_one(ref_store)
    assert state == "done"
    ref = ref_store.get_curve(rid)
    ref_store.close()
    assert curve["tau"] == ref["tau"].tolist()
    assert curve["simulation"]["T"] == ref["T"].tolist()
    assert curve["simulation"]["R"] == ref["R"].tolist()
    assert curve["simulation"]["collisions"] == ref["collisions"].tolist()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("how", ["sigterm", "kill9_server", "kill9_all"])
def test_server_stop_and_restart_mid_sweep_loses_nothing(make_server, tmp_path, how):
    """sigterm: graceful (workers hand their jobs back); kill9_server: SIGKILL of the server
    process alone (its workers get SIGTERM from the kernel and hand their jobs back);
    kill9_all: SIGKILL of the server and its workers (their leases expire, attempts + 1)."""
    db = tmp_path / "restart.db"
    # kill9_all needs a job still running at the kill: its jobs are 5 times longer (seconds
    # each), so the one seen running has most of its run ahead when the signal lands
    body = dict(LONG, eps=[0.999, 0.9985, 0.998, 0.9975],
                tau_max=LONG["tau_max"] / (1 if how == "kill9_all" else 5))
    lease = 2.0 if how == "kill9_all" else 30.0
    srv = make_server(db=db, workers=2, lease_s=lease).start()
    with srv.client() as c:
        sid, ids, before = post_and_wait_mid_sweep(c, body)
        workers = srv.worker_pids()
    if how == "sigterm":
        assert srv.stop(signal.SIGTERM, timeout=30) == 0
    elif how == "kill9_server":
        os.kill(srv.proc.pid, signal.SIGKILL)
        srv.proc.wait()
    else:
        srv.kill_group()
    wait_for(lambda: not any(_pid_alive(p) for p in workers), 20, what="the workers to exit")
    # what the jobs were at the stop, read from the database now that nothing runs: a job seen
    # running above may have finished (or a queued one started) before the signal landed
    conn = sqlite3.connect(db)
    at_stop = {i: (state, finished) for i, state, finished in conn.execute(
        "SELECT id, state, finished_at FROM jobs").fetchall()}
    conn.close()
    states = {i: state for i, (state, _) in at_stop.items()}
    if how != "kill9_all":  # handed back to the queue, not left to expire
        assert "running" not in states.values()
    else:  # the case under test: a job killed mid-run, left for its lease to expire
        assert "running" in states.values(), states
    done_before = {i for i, state in states.items() if state == "done"}
    assert done_before >= {i for i, j in before.items() if j["state"] == "done"}
    running_before = {i for i, state in states.items() if state == "running"}

    srv2 = make_server(db=db, workers=2, lease_s=lease).start()
    with srv2.client() as c:
        sweep = wait_sweep(c, sid, 180)
        assert sweep["counts"] == {"queued": 0, "running": 0, "done": 4, "failed": 0,
                                   "cancelled": 0}
        after = {j["id"]: j for j in c.get(f"/sweeps/{sid}/jobs").json()["items"]}
        assert sorted(after) == sorted(ids)
        for i in done_before:  # finished jobs were not run again
            assert after[i]["finished_at"] == pytest.approx(at_stop[i][1], abs=1e-6)
            assert after[i]["attempts"] == 0
        for i in set(ids) - done_before:
            want = 1 if how == "kill9_all" and i in running_before else 0
            assert after[i]["attempts"] == want, (how, i, after[i])
        assert c.get("/health").json()["jobs"]["done"] == 4
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT COUNT(*) FROM jobs").fetchone()[0] == 4
    assert conn.execute("SELECT COUNT(DISTINCT job_id) FROM curves").fetchone()[0] == 4
    conn.close()


class _Outage:
    """A JobQueue over a real store whose named calls raise StorageUnavailable ``times`` times
    each before they go through (what a full disk does: nothing is written, the call can be
    retried as it is)."""

    def __init__(self, store, calls: tuple[str, ...], times: int):
        self.store, self.left = store, {name: times for name in calls}
        self.refused: dict[str, int] = {name: 0 for name in calls}

    def __getattr__(self, name):
        method = getattr(self.store, name)
        if name not in self.left:
            return method

        def maybe(*args, **kwargs):
            if self.left[name] > 0:
                self.left[name] -= 1
                self.refused[name] += 1
                raise StorageUnavailable(str(self.store.path), "full", "database or disk is full")
            return method(*args, **kwargs)
        return maybe


def test_a_storage_outage_is_waited_out_without_spending_attempts(store):
    """Issue 11, item 6: claim, renew, heartbeat and complete refused 3 times each (a full
    disk); the worker waits and retries, and the job ends done on its first attempt."""
    created = submit(store, **SMALL)
    outage = _Outage(store, ("claim", "renew", "heartbeat", "complete"), times=3)
    worker = Worker(outage, Settings(lease_s=10.0), "patient")
    worker.storage.first_wait_s = 0.01
    assert worker.run_forever(max_jobs=1) == 1
    job = store.get_job(created.job_ids[0])
    assert job.state == "done" and job.attempts == 0 and job.error is None
    assert outage.refused == {"claim": 3, "renew": 3, "heartbeat": 3, "complete": 3}


def test_a_stop_during_an_outage_gives_up_the_call():
    calls = []

    def refuse():
        calls.append(1)
        raise StorageUnavailable("db", "read-only", "attempt to write a readonly database")

    class Queue:
        renew = staticmethod(refuse)

    stop = {"now": False}
    patient = PatientQueue(Queue(), lambda: stop["now"], first_wait_s=0.001)
    stop["now"] = True
    with pytest.raises(StorageUnavailable):
        patient.renew()
    assert calls == [1]
