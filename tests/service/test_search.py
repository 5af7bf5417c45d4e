"""Catalog.find_jobs (storage/search.py): filters on parameters (exact values as job identity
compares them, ranges with "inf" above every number, the default of a parameter old jobs lack),
states, sweeps and kernel versions; sorting by columns and parameters; pages and totals; and
every value bound, no name but a plain identifier.  Each answer is checked against the job
records filtered in Python."""
from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest

from roughgas_service.binding import kernel_version
from roughgas_service.jobs import JobFilters, JobSort, JobSpec, ParamFilter, decode_params
from roughgas_service.models import SweepRequest
from roughgas_service.settings import Settings
from roughgas_service.storage import JobResult, SQLiteStorage, search
from roughgas_service.worker import Worker

P = {"n_particles": 300, "volume_fraction": 0.101, "q": 0.4, "eps": 0.9, "mu": 0.1,
     "beta0": 0.5, "beta_min": -1.0, "cohesion": 0.0, "t_c": 1e-5, "tc_mode": "smooth",
     "equilibration": 20.0, "tau_min": 0.01, "tau_max": 10.0, "samples": 10,
     "histogram_taus": [], "histogram_bins": 10, "snapshot_taus": []}
EPS = (0.8, 0.9, 0.95, 1.0)
MU = (0.0, 0.1, 2.0, math.inf)


@pytest.fixture
def store(tmp_path):
    """16 jobs (eps x mu) of sweep 1, kernel 0.1.0, in every state (13 queued in all); sweep 2
    (kernel 0.2.0, all queued): two jobs of 1's first point with a made-up parameter "shape"
    and one without it."""
    s = SQLiteStorage(tmp_path / "rg.db")
    grid = [JobSpec(dict(P, eps=e, mu=m), 1, "0.1.0") for e in EPS for m in MU]
    first = s.create_sweep({"label": "grid"}, 1, 0, grid)
    s.create_sweep({"label": "shapes"}, 1, 0, [
        JobSpec(dict(P, eps=0.8, mu=0.0, shape="cube"), 2, "0.2.0"),
        JobSpec(dict(P, eps=0.8, mu=0.0, shape="sphere"), 2, "0.2.0"),
        JobSpec(dict(P, eps=0.8, mu=0.0), 2, "0.2.0")])
    ids = first.job_ids
    for jid in ids[:3]:  # jobs 1-3 done, 4 failed, 5 running, 6 cancelled, the rest queued
        assert s.claim("w", 30.0).id == jid
        assert s.complete(jid, "w", JobResult(curves={"tau": np.zeros(2)}))
    s.fail(s.claim("w", 30.0).id, "w", "boom")
    s.claim("w", 30.0)
    s.cancel_job(ids[5])
    yield s
    s.close()


def every_job(s: SQLiteStorage) -> list:
    jobs, total = s.find_jobs(limit=1000)
    assert total == len(jobs) == 19
    return jobs


def ids(found: tuple[list, int]) -> list[int]:
    jobs, total = found
    assert total == len(jobs)  # every test page holds all matches
    return [j.id for j in jobs]


def where(s, keep) -> list[int]:
    """The ids of the jobs for which keep(parameters decoded, record) holds, in id order."""
    return [j.id for j in every_job(s) if keep(decode_params(j.params), j)]


def find(s, *filters: ParamFilter, **kw) -> list[int]:
    return ids(s.find_jobs(JobFilters(params=filters, **kw), limit=1000))


def test_exact_values_compare_as_job_identity_does(store):
    assert find(store, ParamFilter("eps", (0.9,))) == where(store, lambda p, j: p["eps"] == 0.9)
    assert len(find(store, ParamFilter("eps", (0.9,)))) == 4
    assert find(store, ParamFilter("eps", (1,))) == where(store, lambda p, j: p["eps"] == 1.0)
    assert find(store, ParamFilter("eps", (0.8, 0.95))) == \
        where(store, lambda p, j: p["eps"] in (0.8, 0.95))
    assert find(store, ParamFilter("mu", (math.inf,))) == find(store, ParamFilter("mu", ("inf",)))
    assert find(store, ParamFilter("mu", ("inf",))) == \
        where(store, lambda p, j: p["mu"] == math.inf)
    # a float that is not a short binary fraction still matches exactly, all 19 jobs
    assert len(find(store, ParamFilter("volume_fraction", (0.101,)))) == 19
    assert find(store, ParamFilter("volume_fraction", (0.1010000000000001,))) == []
    assert len(find(store, ParamFilter("tc_mode", ("smooth",)))) == 19
    assert len(find(store, ParamFilter("histogram_taus", ([],)))) == 19  # a list, as stored
    assert find(store, ParamFilter("histogram_taus", ([1.0],))) == []
    both = find(store, ParamFilter("eps", (0.9,)), ParamFilter("mu", (0.1,)))
    assert both == where(store, lambda p, j: (p["eps"], p["mu"]) == (0.9, 0.1)) and len(both) == 1


@pytest.mark.parametrize("lo, hi, expect", [
    (0.1, None, {0.1, 2.0, math.inf}),  # "inf" lies above every number
    (3.0, None, {math.inf}),
    ("inf", None, {math.inf}),
    (None, 2.0, {0.0, 0.1, 2.0}),  # and not below any
    (None, "inf", set(MU)),
    (0.05, 2.0, {0.1, 2.0}),
    (-math.inf, 0.0, {0.0}),
    (2.5, 1e300, set()),
])
def test_ranges_on_mu_order_inf_above_every_number(store, lo, hi, expect):
    got = find(store, ParamFilter("mu", minimum=lo, maximum=hi))
    assert got == where(store, lambda p, j: p["mu"] in expect)
    assert {decode_params(store.get_job(i).params)["mu"] for i in got} == expect


def test_ranges_on_other_numbers_and_strings(store):
    assert find(store, ParamFilter("eps", minimum=0.9, maximum=0.95)) == \
        where(store, lambda p, j: 0.9 <= p["eps"] <= 0.95)
    assert len(find(store, ParamFilter("eps", minimum=0.9, maximum=0.95))) == 8
    assert len(find(store, ParamFilter("n_particles", minimum=300, maximum=300))) == 19
    assert find(store, ParamFilter("tc_mode", minimum=-math.inf)) == []  # strings: no range
    assert find(store, ParamFilter("eps", (0.9, 1.0), minimum=0.95)) == \
        where(store, lambda p, j: p["eps"] == 1.0)


def test_state_sweep_and_kernel_version(store):
    for state in ("done", "failed", "running", "cancelled", "queued"):
        assert find(store, states=(state,)) == where(store, lambda p, j: j.state == state)
    assert len(find(store, states=("done",))) == 3 and len(find(store, states=("queued",))) == 13
    assert find(store, states=("done", "failed")) == \
        where(store, lambda p, j: j.state in ("done", "failed"))
    assert find(store, sweep_id=2) == where(store, lambda p, j: 2 in j.sweep_ids)
    assert len(find(store, sweep_id=2)) == 3 and find(store, sweep_id=99) == []
    assert find(store, kernel_versions=("0.2.0",)) == find(store, sweep_id=2)
    assert find(store, kernel_versions=("0.1.0", "0.2.0")) == [j.id for j in every_job(store)]
    got = find(store, ParamFilter("mu", minimum=0.1), states=("queued",), sweep_id=1,
               kernel_versions=("0.1.0",))
    assert got == where(store, lambda p, j: p["mu"] >= 0.1 and j.state == "queued" and
                        j.sweep_ids == [1]) and len(got) == 8
    assert store.find_jobs(JobFilters(sweep_id=1), limit=1)[0][0].sweep_ids == [1]


def test_a_parameter_old_jobs_lack_is_compared_as_its_default(store):
    """A parameter added later ("shape", made up) is absent from the jobs stored before it: a
    filter carrying its default finds them as if they had it."""
    sphere = ParamFilter("shape", ("sphere",), default="sphere")
    assert find(store, sphere) == where(store, lambda p, j: p.get("shape", "sphere") == "sphere")
    assert len(find(store, sphere)) == 18  # 16 + 1 without "shape", + 1 "sphere"
    assert len(find(store, ParamFilter("shape", ("cube",), default="sphere"))) == 1
    assert len(find(store, ParamFilter("shape", ("sphere",)))) == 1  # no default: absent
    assert len(find(store, ParamFilter("shape", ("sphere", "cube"), default="sphere"))) == 19
    # a number added later: ranges take the default too
    assert len(find(store, ParamFilter("restitution_model", minimum=1, default=2))) == 19
    assert find(store, ParamFilter("restitution_model", minimum=1)) == []


def sort_key(j, key: str, default=None):
    """The order jobs.JobSort documents: numbers ("inf" as infinity) before strings; None
    (absent) last in either direction, ties by id."""
    v = getattr(j, key) if key in ("id", "created_at", "started_at", "finished_at") else \
        decode_params(j.params).get(key, default)
    return (v is None, isinstance(v, str), v if v is not None else 0)


@pytest.mark.parametrize("key, default", [("id", None), ("created_at", None), ("eps", None),
                                          ("mu", None), ("tc_mode", None), ("shape", None),
                                          ("shape", "sphere")])
@pytest.mark.parametrize("descending", [False, True])
def test_sorted_by_a_column_or_a_parameter(store, key, default, descending):
    got = ids(store.find_jobs(sort=JobSort(key, descending, default), limit=1000))
    jobs = every_job(store)
    present = [j for j in jobs if sort_key(j, key, default)[0] is False]
    absent = [j for j in jobs if sort_key(j, key, default)[0] is True]
    expect = sorted(present, key=lambda j: (sort_key(j, key, default), j.id), reverse=descending)
    expect += sorted(absent, key=lambda j: j.id, reverse=descending)  # absent last
    assert got == [j.id for j in expect]
    if key == "mu":
        first = decode_params(store.get_job(got[0]).params)["mu"]
        assert first == (math.inf if descending else 0.0)


def test_pages_are_slices_of_the_whole_order(store):
    sort = JobSort("mu", descending=True)
    whole = ids(store.find_jobs(sort=sort, limit=1000))
    pages = []
    for offset in range(0, 19, 4):
        page, total = store.find_jobs(sort=sort, limit=4, offset=offset)
        assert total == 19 and len(page) == min(4, 19 - offset)
        pages += [j.id for j in page]
    assert pages == whole
    page, total = store.find_jobs(JobFilters(states=("queued",)), limit=5, offset=10)
    assert total == 13 and len(page) == 3
    assert store.find_jobs(JobFilters(states=("queued",)), limit=5, offset=100) == ([], 13)
    assert store.find_jobs(JobFilters(states=("done",)), limit=3) == (store.find_jobs(
        JobFilters(states=("done",)))[0], 3)


def test_done_jobs_by_finish_time_come_from_an_index(store):
    """Schema 3's index (state, finished_at) serves the done jobs newest first, without a sort
    of every matching row (the plan SQLite chooses, without statistics)."""
    args: dict = {}
    where = search.where_clause(JobFilters(states=("done",)), args)
    order = search.order_clause(JobSort("finished_at", descending=True), args)
    plan = " ".join(r[3] for r in store._conn().execute(
        f"EXPLAIN QUERY PLAN SELECT id FROM jobs WHERE {where} ORDER BY {order} LIMIT 50", args))
    assert "INDEX jobs_state_finished" in plan and "TEMP B-TREE" not in plan, plan


def test_sorted_by_finish_time_of_real_runs(tmp_path):
    """Three tiny jobs run by a real Worker finish in the order claimed; unfinished jobs come
    last in both directions."""
    s = SQLiteStorage(tmp_path / "rg.db")
    req = SweepRequest(n_particles=32, tau_min=0.1, tau_max=2.0, samples=4, equilibration=1.0,
                       eps=[0.9, 0.95], mu=[0.1, "inf"])
    created = s.create_sweep(req.model_dump(mode="json"), req.seed, req.priority,
                             req.expand(Settings(), kernel_version()))
    assert Worker(s, Settings(lease_s=10.0), "w").run_forever(max_jobs=3) == 3
    done = ids(s.find_jobs(JobFilters(states=("done",)), JobSort("finished_at")))
    assert done == created.job_ids[:3]
    finished = [s.get_job(i).finished_at for i in done]
    assert finished == sorted(finished) and s.get_curve(done[0])["tau"][-1] == 2.0
    assert ids(s.find_jobs(sort=JobSort("finished_at"))) == created.job_ids
    assert ids(s.find_jobs(sort=JobSort("finished_at", descending=True))) == \
        created.job_ids[2::-1] + created.job_ids[3:]
    slow = JobFilters(params=(ParamFilter("mu", maximum=1.0),), states=("done",))
    assert ids(s.find_jobs(slow, JobSort("started_at", descending=True))) == \
        [created.job_ids[2], created.job_ids[0]]  # mu = 0.1 at both eps
    s.close()


def test_every_value_is_bound_and_names_are_plain_identifiers(store):
    hostile = "smooth' OR '1'='1"
    assert find(store, ParamFilter("tc_mode", (hostile,))) == []
    assert find(store, ParamFilter("tc_mode", ("x",), default="'); DROP TABLE jobs; --")) == []
    assert find(store, kernel_versions=("0.1.0' OR 1=1 --",)) == []
    assert len(every_job(store)) == 19  # the table is intact
    # storage checks the name itself, even of a filter changed after it was made
    forged = ParamFilter("eps", (0.9,))
    object.__setattr__(forged, "name", "eps') IS NOT NULL OR (1")
    with pytest.raises(ValueError, match="plain identifier"):
        store.find_jobs(JobFilters(params=(forged,)))
    forged_sort = JobSort("eps")
    object.__setattr__(forged_sort, "key", "eps; DROP TABLE jobs")
    with pytest.raises(ValueError, match="plain identifier"):
        store.find_jobs(sort=forged_sort)
    assert len(every_job(store)) == 19


def test_the_boltzmann_reference_search_finds_the_done_dsmc_jobs_of_the_same_rule(tmp_path):
    """boltzmann.reference_filters through find_jobs: done DSMC jobs of the EDMD job's collision
    rule, whatever their N, phi and equilibration; not the EDMD jobs (one stored before
    ``method`` existed, so without it), not another eps, not one still queued.  get_curves reads
    the columns asked for, of several jobs in one call.  reference_block looks the rule up by
    the job's stored reference key (JobRecord.reference_key), not by its parameters."""
    from roughgas_service import boltzmann
    s = SQLiteStorage(tmp_path / "rg.db")
    dsmc = dict(P, method="dsmc")
    specs = [JobSpec(P, 1, "0.1.0"),                                            # 1 EDMD, old
             JobSpec(dict(P, method="edmd", n_particles=400), 1, "0.1.0"),      # 2 EDMD
             JobSpec(dict(dsmc, n_particles=10**5, volume_fraction=0.2,
                          equilibration=0.0), 1, "0.1.0"),                      # 3 matches
             JobSpec(dsmc, 2, "0.1.0"),                                         # 4 matches
             JobSpec(dict(dsmc, eps=0.8), 1, "0.1.0"),                          # 5 other rule
             JobSpec(dsmc, 3, "0.1.0")]                                         # 6 stays queued
    ids_ = s.create_sweep({}, 1, 0, specs).job_ids
    for k, jid in enumerate(ids_[:5]):
        assert s.claim("w", 30.0).id == jid
        assert s.complete(jid, "w", JobResult(curves={
            "tau": np.arange(3.0), "T": np.full(3, float(k)), "R": np.zeros(3),
            "collisions": np.ones(3)}))
    found, total = s.find_jobs(boltzmann.reference_filters(s.get_job(ids_[0]).reference_key))
    assert [j.id for j in found] == [ids_[2], ids_[3]] and total == 2
    curves = s.get_curves([ids_[2], ids_[3], ids_[5]], boltzmann.CURVE_COLUMNS)
    assert sorted(curves) == [ids_[2], ids_[3]]  # the queued job has no curve
    assert sorted(curves[ids_[3]]) == ["R", "T", "tau"]
    np.testing.assert_array_equal(curves[ids_[3]]["T"], [3.0, 3.0, 3.0])
    assert sorted(s.get_curves([ids_[0]])[ids_[0]]) == ["R", "T", "collisions", "tau"]
    assert s.get_curves([]) == {}
    job, curve = s.get_job(ids_[0]), s.get_curve(ids_[0])
    assert job.reference_key == boltzmann.reference_key(job.params)  # computed when stored
    block = boltzmann.reference_block(s, job, curve, {})
    assert block["job_ids"] == [ids_[2]]  # of the two found, the one of the largest N
    conn = sqlite3.connect(tmp_path / "rg.db")  # the key moved behind the store's back
    with conn:
        conn.execute("UPDATE jobs SET reference_key = 'another rule' WHERE id = ?", (job.id,))
    conn.close()
    moved = s.get_job(ids_[0])
    assert moved.reference_key == "another rule" and moved.params == job.params
    assert boltzmann.reference_block(s, moved, curve, {}) is None  # read, not recomputed
    # the EDMD filter finds the job stored without a method too
    edmd, _ = s.find_jobs(JobFilters(params=(ParamFilter("method", ("edmd",), default="edmd"),)))
    assert [j.id for j in edmd] == ids_[:2]
    s.close()
