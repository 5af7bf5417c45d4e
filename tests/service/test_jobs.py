"""jobs: canonical parameters, the identity hash, replica seeds, JobSpec, and the rules of
progress and state (no SQL, no I/O)."""
from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from roughgas_service.jobs import (JOB_STATES, JobSpec, canonical_params, canonical_value,
                                   decode_params, job_identity, job_progress, param_hash,
                                   replica_seed, sweep_progress, sweep_state)

P = {"n_particles": 300, "volume_fraction": 0.101, "q": 0.4, "eps": 0.9, "mu": 0.1,
     "beta0": 0.5, "beta_min": -1.0, "cohesion": 0.0, "t_c": 1e-5, "tc_mode": "smooth",
     "equilibration": 20.0, "tau_min": 0.01, "tau_max": 10.0, "samples": 10,
     "histogram_taus": [], "histogram_bins": 10, "snapshot_taus": []}


def test_canonical_params_and_identity():
    a = canonical_params(dict(P, eps=1, mu=math.inf, histogram_taus=[5, 1.0, 5.0]))
    assert a["eps"] == 1.0 and isinstance(a["eps"], float) and a["mu"] == "inf"
    assert a["histogram_taus"] == [1.0, 5.0] and list(a) == sorted(a)
    assert math.copysign(1.0, canonical_params(dict(P, cohesion=-0.0))["cohesion"]) == 1.0
    i1 = job_identity(dict(P, eps=1), 3, "0.1.0")
    assert i1 == job_identity(dict(P, eps=1.0), 3, "0.1.0")
    assert i1 != job_identity(dict(P, eps=1.0), 4, "0.1.0")
    assert i1 != job_identity(dict(P, eps=1.0), 3, "0.2.0")
    assert i1 != job_identity(dict(P, eps=0.9999999999), 3, "0.1.0")
    with pytest.raises(ValueError):
        canonical_params(dict(P, eps=math.nan))


def test_param_hash_spec_identity_and_decode():
    assert param_hash(dict(P, eps=1)) == param_hash(dict(P, eps=1.0))
    assert param_hash(P) != param_hash(dict(P, eps=0.8))
    spec = JobSpec(params=dict(P, mu=math.inf), seed=3, kernel_version="0.1.0")
    assert spec.identity == job_identity(spec.params, 3, "0.1.0") and spec.priority == 0
    back = decode_params(canonical_params(dict(P, mu=math.inf)))
    assert back["mu"] == math.inf and back["eps"] == 0.9
    assert canonical_value({"x": np.float64(math.nan), "y": [np.int64(2), -math.inf]},
                           nan_ok=True) == {"x": None, "y": [2, "-inf"]}
    with pytest.raises(TypeError):
        canonical_value(object())


def test_replica_seeds():
    seeds = [replica_seed(1, r) for r in range(1000)]
    assert len(set(seeds)) == 1000 and all(1 <= s < 2**32 for s in seeds)
    assert seeds[:3] == [replica_seed(1, 0), replica_seed(1, 1), replica_seed(1, 2)]
    assert replica_seed(2, 0) != replica_seed(1, 0)
    assert replica_seed(1, 0) == 1 + int.from_bytes(
        hashlib.sha256(b"roughgas-replica:1:0").digest()[:8], "little") % (2**32 - 1)


def test_job_progress_is_log_time_while_running():
    assert job_progress("running", 1.0, 10.0) == pytest.approx(math.log(2) / math.log(11))
    assert job_progress("running", 0.0, 10.0) == 0.0
    assert job_progress("running", -3.0, 10.0) == 0.0  # no negative progress
    assert job_progress("running", 1e9, 10.0) == 1.0  # at most 1
    assert job_progress("running", 1.0, None) == 1.0  # no tau_max: counted as 1
    assert job_progress("done", 0.0, 10.0) == 1.0
    for state in ("queued", "failed", "cancelled"):
        assert job_progress(state, 5.0, 10.0) == 0.0


def test_sweep_progress_counts_finished_jobs_whole():
    counts = {"queued": 1, "running": 2, "done": 3, "failed": 1, "cancelled": 1}
    assert sweep_progress(counts, [0.5, 0.25]) == pytest.approx((5 + 0.75) / 8)
    assert sweep_progress({"queued": 4}, []) == 0.0
    assert sweep_progress({}, []) == 0.0  # no jobs: no division by zero


@pytest.mark.parametrize("counts, cancelled, state", [
    ({"done": 3}, False, "done"),
    ({"done": 3}, True, "done"),  # every job done: done even if the sweep was cancelled
    ({"queued": 2, "done": 1}, True, "cancelled"),
    ({"queued": 3}, False, "queued"),
    ({"queued": 2, "done": 1}, False, "running"),  # some but not all queued
    ({"running": 1, "failed": 2}, False, "running"),
    ({"done": 2, "failed": 1}, False, "failed"),
    ({"failed": 1, "cancelled": 1}, False, "failed"),
    ({"done": 2, "cancelled": 1}, False, "cancelled"),
])
def test_sweep_state_rules(counts, cancelled, state):
    assert sweep_state(dict.fromkeys(JOB_STATES, 0) | counts, cancelled) == state
    assert sweep_state(counts, cancelled) == state  # absent states count 0


def test_jobs_module_has_no_sql():
    """DESIGN.md: only storage speaks SQL."""
    import roughgas_service.jobs as jobs
    text = open(jobs.__file__).read()
    assert "sqlite" not in text.lower() and "SELECT" not in text
