"""What the storage tests (tests/service/test_storage.py, test_schema.py) share: the parameters
of a job (``P``, ``spec``), the body of a small sweep request (``TINY``, ``BODY``) and
``raw_rows``, which reads a database with sqlite3 itself, not through the code under test."""
from __future__ import annotations

import sqlite3

from roughgas_service.jobs import JobSpec

P = {"n_particles": 300, "volume_fraction": 0.101, "q": 0.4, "eps": 0.9, "mu": 0.1,
     "beta0": 0.5, "beta_min": -1.0, "cohesion": 0.0, "t_c": 1e-5, "tc_mode": "smooth",
     "equilibration": 20.0, "tau_min": 0.01, "tau_max": 10.0, "samples": 10,
     "histogram_taus": [], "histogram_bins": 10, "snapshot_taus": []}

TINY = {"n_particles": 32, "tau_min": 0.1, "tau_max": 2.0, "samples": 4, "equilibration": 1.0}
BODY = dict(TINY, label="again", eps=[0.9, 0.95], mu=[0.1, "inf"], seed=5, replicas=2)


def spec(i: int = 0, seed: int = 1, **kw) -> JobSpec:
    """The i-th of a family of jobs (eps = 0.5 + i / 1000)."""
    return JobSpec(params=dict(P, eps=0.5 + i / 1000, **kw), seed=seed, kernel_version="0.1.0")


def raw_rows(path, sql: str) -> list[tuple]:
    """Rows read with sqlite3 itself, not through the code under test."""
    conn = sqlite3.connect(path)
    try:
        return conn.execute(sql).fetchall()
    finally:
        conn.close()
