"""reproduce.data reads through the Catalog interface alone: a Store over a view that hides
everything else reads the sweeps, points, curves, histograms and snapshots of a stored database
(tests/service/data/roughgas-pre-split.db), and ``Store.open`` opens a file read-only; a
point's DSMC reference is the API's; the fast-spinner counts of figure 9 on constructed angular
velocities.

No ``__init__.py`` here on purpose (see test_reproduce.py)."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from roughgas_service import boltzmann  # noqa: E402
from roughgas_service.jobs import JobSpec  # noqa: E402
from roughgas_service.params import JOB_DEFAULTS  # noqa: E402
from roughgas_service.storage import Catalog, JobResult, SQLiteStorage  # noqa: E402

from reproduce.data import (SHARE_FRACTIONS, Store, gauss_half, gauss_share,  # noqa: E402
                            spinner_counts)
from support.interfaces import Only  # noqa: E402

DB = ROOT / "tests" / "service" / "data" / "roughgas-pre-split.db"


@pytest.fixture
def db_copy(tmp_path):
    path = tmp_path / "stored.db"
    shutil.copy(DB, path)
    return path


def test_a_store_reads_through_the_catalog_alone(db_copy):
    store = Store(Only(SQLiteStorage(db_copy), Catalog))
    data = store.sweep("pre-split A")
    assert data.sweep_id == 1 and data.n_jobs == 4
    assert data.counts == {"queued": 0, "running": 0, "done": 3, "failed": 1, "cancelled": 0}
    assert sorted((p.eps, p.mu) for p in data.points) == [(0.9, 0.1), (0.9, float("inf")),
                                                          (0.95, 0.1)]
    point = data.point(eps=0.9, mu=0.1)
    (run,) = point.runs
    assert run.tau[0] == 0.0 and run.tau[-1] == 2.0 and run.T[0] == pytest.approx(1.0)
    assert [h.quantity for h in run.histograms()] == ["ln_w", "v"]
    assert run.snapshots()[0].v.shape == (32, 3)
    assert store.sweep("pre-split B").points == []  # none of its jobs is done
    assert store.sweep("no such label") is None
    store.close()


def test_store_open_reads_a_file_without_writing_it(db_copy):
    before = db_copy.read_bytes()
    store = Store.open(str(db_copy))
    assert len(store.sweep("pre-split A").points) == 3
    store.close()
    assert db_copy.read_bytes() == before  # read-only: not even migrated


#: an event-driven job: every parameter its default but these
P = dict(JOB_DEFAULTS, eps=0.9, mu=0.1, n_particles=300, tau_max=2.0, samples=3)


def test_the_dsmc_reference_of_a_point_is_the_apis(tmp_path):
    """Store.dsmc finds a point's DSMC runs by the service's reference search
    (boltzmann.candidates): of every sweep, the done DSMC jobs of the collision rule, the
    preferred ones (the largest N) -- the jobs of the API's boltzmann block; with n_particles,
    those of one N (figure 9's DSMC at the event-driven N)."""
    s = SQLiteStorage(tmp_path / "rg.db")
    dsmc = dict(P, method="dsmc")
    sweeps = [("edmd", [JobSpec(P, 1, "0.1.0")]),
              ("big", [JobSpec(dict(dsmc, n_particles=10**5), k, "0.1.0") for k in (1, 2)]),
              ("same N", [JobSpec(dsmc, 1, "0.1.0")]),
              ("other rule", [JobSpec(dict(dsmc, eps=0.8, n_particles=10**6), 1, "0.1.0")])]
    ids = {label: s.create_sweep({"label": label}, 1, 0, specs).job_ids
           for label, specs in sweeps}
    for k, jid in enumerate(j for label, _ in sweeps for j in ids[label]):
        assert s.claim("w", 30.0).id == jid
        assert s.complete(jid, "w", JobResult(curves={
            "tau": np.arange(3.0), "T": np.full(3, 1.0 + k), "R": np.zeros(3)}))
    store = Store(Only(s, Catalog))
    (point,) = store.sweep("edmd").points
    assert [r.job_id for r in point.dsmc.runs] == ids["big"]
    assert point.dsmc.params["n_particles"] == 10**5
    block = boltzmann.reference_block(s, s.get_job(point.runs[0].job_id), point.runs[0].curves, {})
    assert block["job_ids"] == ids["big"]
    np.testing.assert_allclose(point.boltzmann["T"], block["T"])
    same = store.dsmc(point, n_particles=300)
    assert [r.job_id for r in same.runs] == ids["same N"]
    assert store.dsmc(point, n_particles=1000) is None
    s.close()


# --- the fast spinners of figure 9 (reproduce.data.spinner_counts) ------------------------------
def constructed_spins(n_bulk: int = 995, n_fast: int = 5, fast: float = 10.0):
    """n_fast particles spinning at |w| = fast, n_bulk at |w| = 1, in shuffled order and
    varied directions (the count must not depend on either)."""
    rng = np.random.default_rng(7)
    mag = np.r_[np.full(n_fast, fast), np.ones(n_bulk)]
    d = rng.normal(size=(mag.size, 3))
    w = d / np.linalg.norm(d, axis=1)[:, None] * mag[:, None]
    return w[rng.permutation(mag.size)]


def test_spinner_counts_on_a_constructed_array():
    # R is proportional to sum |w|^2: 5 x 100 + 995 x 1 = 1495
    c = spinner_counts(constructed_spins(), top=5, fracs=(0.01, 0.005))
    assert c["n"] == 1000
    assert c["top"] == pytest.approx(500 / 1495)
    assert c["frac"][0.005] == pytest.approx(500 / 1495)      # the 5 fastest
    assert c["frac"][0.01] == pytest.approx(505 / 1495)       # the 10 fastest
    # half of 1495 is 747.5: the 5 fast ones (500) and 248 slow ones (748)
    assert c["half"] == 253
    curve = dict(zip(SHARE_FRACTIONS, c["curve"]))
    assert np.isnan(c["curve"][SHARE_FRACTIONS < 1e-3]).all()  # fewer than one particle
    assert curve[1.0] == pytest.approx(1.0)
    assert curve[SHARE_FRACTIONS[np.argmin(abs(SHARE_FRACTIONS - 0.01))]] == pytest.approx(
        505 / 1495, rel=0.05)


def test_spinner_counts_follow_the_fast_ones():
    # one particle holding more than half: it alone holds half of R
    assert spinner_counts(constructed_spins(n_fast=1, fast=40.0))["half"] == 1
    # a Gaussian (Maxwell) w: the fraction holding half is gauss_half's
    w = np.random.default_rng(3).normal(size=(200_000, 3))
    assert spinner_counts(w)["half"] / 200_000 == pytest.approx(
        gauss_half(200_000) / 200_000, rel=0.02)
    assert spinner_counts(w, fracs=(0.05,))["frac"][0.05] == pytest.approx(gauss_share(0.05),
                                                                          rel=0.02)


def test_spinner_counts_without_rotation():
    c = spinner_counts(np.zeros((10, 3)))
    assert c["half"] == 0 and np.isnan(c["top"])
