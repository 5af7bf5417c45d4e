"""jobs: canonical parameters, the identity hash, replica seeds, JobSpec, the rules of progress
and state, sweep identity, search filters and the health rule (no SQL, no I/O)."""
from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from roughgas_service.errors import InputError
from roughgas_service.jobs import (JOB_STATES, JobFilters, JobSort, JobSpec, ParamFilter,
                                   canonical_params, canonical_value, decode_params, job_filters,
                                   job_identity, job_progress, job_sort, param_hash, param_path,
                                   replica_seed, service_status, sweep_identity, sweep_progress,
                                   sweep_state)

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


# ------------------------------------------------------------------------- sweep identity
SPEC = {"label": "a", "eps": [0.9, 0.95], "mu": [0.1, "inf"], "replicas": 2, "seed": 7,
        "priority": 0, "force": False, "histogram_taus": [5.0, 1.0], "n_particles": 300}


def test_sweep_identity_is_the_spec_without_force_and_priority_and_the_seed():
    base = sweep_identity(SPEC, 7)
    assert base == sweep_identity(dict(SPEC, priority=9, force=True), 7)  # not content
    assert base == sweep_identity(dict(SPEC, histogram_taus=[1, 5.0, 5.0]), 7)  # a set of times
    assert base == sweep_identity(dict(reversed(list(SPEC.items()))), 7)  # key order
    assert base == sweep_identity(dict(SPEC, mu=[0.1, math.inf]), 7)  # inf as stored
    assert base != sweep_identity(SPEC, 8)  # the seed
    assert base != sweep_identity(dict(SPEC, label="b"), 7)  # the label names another sweep
    assert base != sweep_identity(dict(SPEC, eps=[0.95, 0.9]), 7)  # grid order: positions
    assert base != sweep_identity(dict(SPEC, replicas=3), 7)
    assert len(base) == 64 and int(base, 16) >= 0


def test_a_parameter_added_later_leaves_identities_alone_at_its_default():
    """``method`` came after jobs were stored (params.LATER_DEFAULTS): at "edmd" it is not part
    of the job's canonical parameters nor of the sweep's identity, so every earlier identity
    stays; "dsmc", or both methods, make other jobs and another sweep."""
    point = {"eps": 0.9, "mu": 0.1, "n_particles": 300}
    assert canonical_params(dict(point, method="edmd")) == canonical_params(point)
    assert "method" not in canonical_params(dict(point, method="edmd"))
    assert canonical_params(dict(point, method="dsmc"))["method"] == "dsmc"
    assert job_identity(dict(point, method="edmd"), 3, "k") == job_identity(point, 3, "k")
    assert job_identity(dict(point, method="dsmc"), 3, "k") != job_identity(point, 3, "k")
    base = sweep_identity(SPEC, 7)
    assert sweep_identity(dict(SPEC, method=["edmd"]), 7) == base
    assert sweep_identity(dict(SPEC, method=["dsmc"]), 7) != base
    assert sweep_identity(dict(SPEC, method=["edmd", "dsmc"]), 7) != base


# ------------------------------------------------------------------------- search filters
@pytest.mark.parametrize("name", ["eps'); DROP TABLE jobs; --", "a.b", "a[0]", "$.eps", "1eps",
                                  "", "eps ", "é", "x" * 65, 3])
def test_param_path_refuses_anything_but_a_plain_identifier(name):
    with pytest.raises(ValueError, match="plain identifier"):
        param_path(name)
    with pytest.raises(ValueError, match="plain identifier"):
        ParamFilter(name, values=(1.0,))
    with pytest.raises(ValueError, match="plain identifier"):
        JobSort(name)


def test_param_filters_are_canonical():
    f = ParamFilter("eps", values=[1, 0.9], minimum=0, maximum="inf", default=1)
    assert f.values == (1.0, 0.9) and all(isinstance(v, float) for v in f.values)
    assert (f.minimum, f.maximum, f.default) == (0.0, math.inf, 1.0)
    assert ParamFilter("mu", values=[math.inf, "inf", 0.5]).values == ("inf", "inf", 0.5)
    assert ParamFilter("histogram_taus", values=[[5, 1]]).values == ([1.0, 5.0],)
    assert ParamFilter("method", values=["edmd"], default="edmd").default == "edmd"
    assert param_path("beta_min") == "$.beta_min"
    for bad in ({"minimum": math.nan}, {"maximum": "big"}, {"minimum": True}, {"values": "0.9"},
                {"values": [math.nan]}, {}):
        with pytest.raises(ValueError):
            ParamFilter("eps", **bad)
    with pytest.raises(ValueError, match="unknown job state 'finished'"):
        JobFilters(states=("done", "finished"))
    with pytest.raises(ValueError, match="sweep id"):
        JobFilters(sweep_id="3")
    assert JobFilters(states="done", kernel_versions="0.2.0").states == ("done",)
    assert JobSort("finished_at").by_column and not JobSort("eps").by_column


#: parameters and the value their absence means (None: every job has it); "shape" is made up
KNOWN = {"eps": None, "mu": None, "beta_min": None, "tau_max": None, "tc_mode": None,
         "shape": "sphere"}


def test_job_filters_of_a_flat_query():
    f = job_filters({"eps": 0.9, "mu_min": 0.1, "mu_max": "inf", "state": ["done", "queued"],
                     "sweep": 3, "kernel_version": "0.2.0", "shape": "sphere"}, KNOWN)
    by_name = {p.name: p for p in f.params}
    assert by_name["eps"] == ParamFilter("eps", values=(0.9,))
    assert by_name["mu"] == ParamFilter("mu", minimum=0.1, maximum=math.inf)
    assert by_name["shape"] == ParamFilter("shape", values=("sphere",), default="sphere")
    assert (f.states, f.sweep_id, f.kernel_versions) == (("done", "queued"), 3, ("0.2.0",))
    # a parameter's own name wins over a range suffix: beta_min is exact, beta_min_min a range
    f = job_filters({"beta_min": -1.0, "beta_min_max": 0.0, "tau_max_min": 10}, KNOWN)
    assert {(p.name, p.values, p.minimum, p.maximum) for p in f.params} == {
        ("beta_min", (-1.0,), None, 0.0), ("tau_max", (), 10.0, None)}
    assert job_filters({}, KNOWN) == JobFilters()


def test_job_filters_name_what_is_wrong():
    with pytest.raises(InputError) as info:
        job_filters({"eps": 0.9, "epsilon": 1, "tau_maximum": 3, "beta_max": 0.1}, KNOWN)
    assert info.value.field == "epsilon"
    assert "unknown filters epsilon, tau_maximum, beta_max" in info.value.message
    assert "<parameter>_min" in info.value.allowed
    for query, field in (({"mu_min": "lots"}, "mu_min"), ({"eps": math.nan}, "eps"),
                         ({"state": "finished"}, "state"), ({"sweep": "x"}, "sweep")):
        with pytest.raises(InputError) as info:
            job_filters(query, KNOWN)
        assert info.value.field == field, query


def test_job_sort_of_a_flat_query():
    assert job_sort("id", KNOWN) == JobSort("id")
    assert job_sort("-finished_at", KNOWN) == JobSort("finished_at", descending=True)
    assert job_sort("-shape", KNOWN) == JobSort("shape", descending=True, default="sphere")
    for bad in ("energy", "-", "--eps", "params"):
        with pytest.raises(InputError) as info:
            job_sort(bad, KNOWN)
        assert info.value.field == "sort"


# ------------------------------------------------------------------------- health
@pytest.mark.parametrize("counts, workers, status", [
    ({"queued": 2}, 0, "degraded"),
    ({"running": 1}, 0, "degraded"),  # nobody left to hold the lease or requeue the job
    ({"queued": 2}, 1, "ok"),
    ({"done": 5, "failed": 1}, 0, "ok"),  # nothing waits
    ({}, 0, "ok"),
])
def test_service_status(counts, workers, status):
    assert service_status(counts, workers) == status


def test_the_stored_form_of_a_job_spec_is_its_identity_and_hash():
    spec = JobSpec(params=dict(P, eps=1, mu=math.inf, histogram_taus=[5, 1]), seed=3,
                   kernel_version="0.1.0")
    text, phash, identity = spec.stored()
    assert json.loads(text) == canonical_params(spec.params)
    assert phash == param_hash(spec.params) and identity == spec.identity
