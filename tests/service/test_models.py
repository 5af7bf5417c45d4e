"""Request models: bounds, mu as number or "inf", cross-field rules, caps, expansion."""
from __future__ import annotations

import hashlib
import math

import pytest
from pydantic import ValidationError

from roughgas_service import binding, params
from roughgas_service.errors import InputError
from roughgas_service.models import (ALLOWED, QUERY_ALLOWED, BoltzmannRequest, CurveQuery,
                                     SweepRequest)
from roughgas_service.settings import Settings
from roughgas_service.jobs import canonical_json, canonical_params, replica_seed


def fields_of(exc: ValidationError) -> set[str]:
    out = set()
    for e in exc.errors():
        loc = [p for p in e["loc"] if isinstance(p, str) and not p.startswith("function-")]
        out.add(loc[0] if loc else e["msg"].split(":")[0].replace("Value error, ", ""))
    return out


def test_defaults_are_the_paper_case():
    r = SweepRequest()
    assert r.eps == [0.97] and r.mu == [0.092] and r.beta0 == [0.44] and r.n_particles == 3250
    assert r.volume_fraction == 0.101 and r.tau_min == 0.01 and r.replicas == 1


@pytest.mark.parametrize("mu, want", [("inf", math.inf), ("Infinity", math.inf), (0, 0.0),
                                      (0.5, 0.5), (float("inf"), math.inf)])
def test_mu_numbers_or_inf(mu, want):
    r = SweepRequest(mu=[mu])
    assert r.mu == [want]
    dumped = r.model_dump(mode="json")["mu"]
    assert dumped == (["inf"] if want == math.inf else [want])


@pytest.mark.parametrize("body, field", [
    ({"eps": [1.2]}, "eps"), ({"eps": [math.nan]}, "eps"), ({"mu": [-0.1]}, "mu"),
    ({"mu": ["big"]}, "mu"), ({"mu": [math.nan]}, "mu"), ({"beta0": [-1.0]}, "beta0"),
    ({"beta_min": [-1.5]}, "beta_min"), ({"cohesion": [-1]}, "cohesion"),
    ({"n_particles": 1}, "n_particles"), ({"n_particles": 300.5}, "n_particles"),
    ({"n_particles": "300"}, "n_particles"), ({"n_particles": True}, "n_particles"),
    ({"volume_fraction": 0}, "volume_fraction"), ({"q": 1.5}, "q"), ({"tau_max": -1}, "tau_max"),
    ({"tau_max": math.inf}, "tau_max"), ({"samples": 1}, "samples"), ({"replicas": 0}, "replicas"),
    ({"seed": -1}, "seed"), ({"priority": 5000}, "priority"), ({"force": "yes"}, "force"),
    ({"tc_mode": "bumpy"}, "tc_mode"), ({"equilibration": 1e7}, "equilibration"),
    ({"t_c": -1}, "t_c"), ({"histogram_taus": [-1]}, "histogram_taus"),
    ({"unknown": 1}, "unknown"), ({"eps": []}, "eps"), ({"histogram_bins": 1}, "histogram_bins"),
])
def test_each_field_is_bounded(body, field):
    with pytest.raises(ValidationError) as info:
        SweepRequest(**body)
    assert field in fields_of(info.value)


@pytest.mark.parametrize("body, field", [
    ({"tau_min": 10, "tau_max": 5}, "tau_min"),
    ({"histogram_taus": [20], "tau_max": 10}, "histogram_taus"),
    ({"snapshot_taus": [20], "tau_max": 10}, "snapshot_taus"),
    ({"beta_min": [0.0], "beta0": [0.5, -0.5]}, "beta_min"),
])
def test_cross_field_rules(body, field):
    with pytest.raises(ValidationError) as info:
        SweepRequest(**body)
    assert str(info.value).count(field + ":") >= 1


def test_allowed_ranges_are_recorded():
    assert ALLOWED["eps"] == "each value in [0, 1]"
    assert ALLOWED["beta0"].startswith("each value in (-1, 1]")
    assert "inf" in ALLOWED["mu"] and ALLOWED["n_particles"].startswith("integer in [2, ")


def test_expand_grid_replicas_and_seeds():
    r = SweepRequest(eps=[0.9, 0.5], mu=[0.1, "inf"], beta0=[0.5], replicas=3, seed=9,
                     n_particles=300, priority=2)
    specs = r.expand(Settings(), "0.1.0")
    assert len(specs) == r.n_jobs() == 12
    assert {s.seed for s in specs} == {replica_seed(9, i) for i in range(3)}
    assert {(s.params["eps"], s.params["mu"]) for s in specs} == \
        {(0.9, 0.1), (0.9, math.inf), (0.5, 0.1), (0.5, math.inf)}
    assert all(s.priority == 2 and s.kernel_version == "0.1.0" for s in specs)
    assert len({s.identity for s in specs}) == 12


@pytest.mark.parametrize("body, settings, field", [
    ({"eps": [0.1 * i for i in range(10)], "mu": [0.1] * 2, "replicas": 3},
     {"max_jobs_per_sweep": 50}, "replicas"),
    ({"n_particles": 5000}, {"max_n_particles": 4000}, "n_particles"),
    ({"n_particles": 5000, "method": ["dsmc"]}, {"max_n_particles_dsmc": 4000}, "n_particles"),
    ({"n_particles": 5000, "method": ["dsmc", "edmd"]}, {"max_n_particles": 4000},
     "n_particles"),
    ({"tau_max": 1e6}, {"max_tau_max": 1e5}, "tau_max"),
    ({"samples": 500}, {"max_samples": 100}, "samples"),
    ({"snapshot_taus": [1, 2]}, {"max_snapshot_values": 5000}, "snapshot_taus"),
    ({"n_particles": 8, "volume_fraction": 0.4}, {}, "volume_fraction"),
])
def test_caps_and_kernel_check(body, settings, field):
    with pytest.raises(InputError) as info:
        SweepRequest(**body).expand(Settings(**settings), "0.1.0")
    assert info.value.field == field and field in str(info.value)


def test_dsmc_has_its_own_particle_cap_and_volume_fractions():
    """A DSMC gas has no positions (64 bytes a particle): ROUGHGAS_MAX_N_PARTICLES_DSMC (10^7
    by default) caps it instead of the event-driven cap (2 * 10^6), and its volume fraction is
    not limited by a lattice (the kernel's check, with the method, decides)."""
    dsmc = SweepRequest(method=["dsmc"], n_particles=5_000_000)
    dsmc.check_caps(Settings())
    with pytest.raises(InputError, match="MAX_N_PARTICLES_DSMC"):
        SweepRequest(method=["dsmc"], n_particles=20_000_000).check_caps(Settings())
    with pytest.raises(InputError, match=r"ROUGHGAS_MAX_N_PARTICLES\)"):
        SweepRequest(method=["edmd"], n_particles=5_000_000).check_caps(Settings())
    # 8 spheres at phi 0.4 do not fit a box for the event-driven method; DSMC takes them
    SweepRequest(method=["dsmc"], n_particles=8, volume_fraction=0.4).expand(Settings(), "k")
    specs = SweepRequest(method=["edmd", "dsmc"], eps=[0.9, 0.8]).expand(Settings(), "k")
    assert [s.params["method"] for s in specs] == ["edmd", "dsmc", "edmd", "dsmc"]
    assert len({s.identity for s in specs}) == 4


def test_the_boltzmann_body_takes_what_the_sweep_fields_take():
    """BoltzmannRequest's n_particles and replicas are the sweep's fields of those names
    (params.sweep_type): the same bounds in the schema and the same allowed text, so the table
    of body fields (ALLOWED) names their range in a 422; the DSMC cap applies to the sweep it
    makes (check_caps, with the configured number)."""
    sweep = SweepRequest.model_json_schema()["properties"]
    body = BoltzmannRequest.model_json_schema()["properties"]
    bounds = ("minimum", "maximum", "type")
    assert {k: body["replicas"][k] for k in bounds} == {k: sweep["replicas"][k] for k in bounds}
    number, none = body["n_particles"]["anyOf"]
    assert number == {k: sweep["n_particles"][k] for k in bounds} and none == {"type": "null"}
    assert number["maximum"] == params.KERNEL_MAX_PARTICLES
    for name, info in BoltzmannRequest.model_fields.items():
        assert params.allowed_text(info) == ALLOWED[name], name
    assert ALLOWED["replicas"] == f"integer in [1, {params.MAX_GRID}]"
    for bad, field in (({"n_particles": 1}, "n_particles"), ({"n_particles": 300.5},
                       "n_particles"), ({"n_particles": "300"}, "n_particles"),
                       ({"n_particles": params.KERNEL_MAX_PARTICLES + 1}, "n_particles"),
                       ({"replicas": 0}, "replicas"), ({"replicas": params.MAX_GRID + 1},
                                                       "replicas")):
        with pytest.raises(ValidationError) as info:
            BoltzmannRequest(**bad)
        assert fields_of(info.value) == {field}, bad
    assert BoltzmannRequest(n_particles=3000.0, replicas=2).n_particles == 3000
    job = SweepRequest().points()[0]
    made = BoltzmannRequest(n_particles=20_000_000).sweep(7, job, 0)
    assert made.method == ["dsmc"] and made.n_particles == 20_000_000
    with pytest.raises(InputError, match=r"\(ROUGHGAS_MAX_N_PARTICLES_DSMC\)") as info:
        made.check_caps(Settings(max_n_particles_dsmc=10_000_000))
    assert info.value.field == "n_particles"
    assert info.value.allowed == "integer in [2, 10000000] for method dsmc"


def test_theory_curve_query():
    q = CurveQuery(mu="inf", eps=0.9, beta0=0.5)
    assert q.mu == math.inf
    with pytest.raises(ValidationError):
        CurveQuery(beta_min=0.0, theory="paper")
    with pytest.raises(ValidationError):
        CurveQuery(tau_min=10, tau_max=1)
    with pytest.raises(ValidationError):
        CurveQuery(mu="nan")


#: requests and the identities of the jobs they expand into, computed with the code of commit
#: fd6ff50 (before the sweep parameters were derived from the model's fields): a regression pin,
#: so that stored jobs keep their identities.  Each entry: the request, the number of jobs, the
#: SHA-256 of their identities joined by newlines in expansion order, and the canonical JSON of
#: the first job's parameters (what to compare when the digest differs).  (The third request had
#: q = 1 until the kernel's range became q in [0.001, 2/3]; its pin for q = 0.5 was computed with
#: the same code of fd6ff50.)
IDENTITY_PINS = [
    ({}, 1, "3e4cab7939af12bde8c2494d5a3db5bd7954caa33c21f204450569779e698222",
     '{"beta0":0.44,"beta_min":-1.0,"cohesion":0.0,"eps":0.97,"equilibration":200.0,'
     '"histogram_bins":50,"histogram_taus":[],"mu":0.092,"n_particles":3250,"q":0.4,'
     '"samples":100,"snapshot_taus":[],"t_c":1e-05,"tau_max":10000.0,"tau_min":0.01,'
     '"tc_mode":"smooth","volume_fraction":0.101}'),
    ({"eps": [0.9, 1], "mu": [0.2, "inf", 0], "beta0": [0.5], "replicas": 2, "seed": 7,
      "n_particles": 300, "tau_max": 50.0, "samples": 24}, 12,
     "723017e327edf2825f30fb7692ceba5f3f03aa4c5ba4904642d8fc96d111ca27",
     '{"beta0":0.5,"beta_min":-1.0,"cohesion":0.0,"eps":0.9,"equilibration":200.0,'
     '"histogram_bins":50,"histogram_taus":[],"mu":0.2,"n_particles":300,"q":0.4,'
     '"samples":24,"snapshot_taus":[],"t_c":1e-05,"tau_max":50.0,"tau_min":0.01,'
     '"tc_mode":"smooth","volume_fraction":0.101}'),
    ({"eps": [0.7], "mu": [0.1], "beta0": [0.44, -0.5], "beta_min": [-1, -0.6],
      "cohesion": [0, 0.5], "histogram_taus": [10, 1, 10.0, 0.5], "snapshot_taus": [5],
      "tc_mode": "rough", "t_c": 0, "q": 0.5, "volume_fraction": 0.05, "equilibration": 0,
      "priority": 3, "label": "x", "force": True, "seed": 2**63 - 1, "histogram_bins": 10,
      "tau_min": 1, "tau_max": 1000}, 8,
     "7e81282aeecbd89d396fd1c4c2eae9d3a56385f90b3d86151dc2d8a15c3a4d66",
     '{"beta0":0.44,"beta_min":-1.0,"cohesion":0.0,"eps":0.7,"equilibration":0.0,'
     '"histogram_bins":10,"histogram_taus":[0.5,1.0,10.0],"mu":0.1,"n_particles":3250,'
     '"q":0.5,"samples":100,"snapshot_taus":[5.0],"t_c":0.0,"tau_max":1000.0,"tau_min":1.0,'
     '"tc_mode":"rough","volume_fraction":0.05}'),
]


@pytest.mark.parametrize("body, n_jobs, digest, first", IDENTITY_PINS)
def test_job_identities_are_pinned(body, n_jobs, digest, first):
    """The jobs a request expands into keep their identities (and their order) byte for byte:
    the same request finds the jobs an older version of the service stored."""
    specs = SweepRequest(**body).expand(Settings(), "0.1.0")
    assert canonical_json(canonical_params(specs[0].params)) == first
    assert len(specs) == n_jobs
    assert hashlib.sha256("\n".join(s.identity for s in specs).encode()).hexdigest() == digest


def test_the_grid_and_the_job_parameters_derive_from_the_fields():
    """GRID_AXES, JOB_PARAMS, KERNEL_PARAMS, FLOAT_PARAMS and TIME_SETS are read off the fields'
    roles and types; the expansion, the job count and the kernel's keywords follow them."""
    assert params.GRID_AXES == ("eps", "mu", "beta0", "beta_min", "cohesion", "method")
    sweep_only = {"label", "replicas", "seed", "priority", "force"}
    assert set(params.JOB_PARAMS) == set(SweepRequest.model_fields) - sweep_only
    assert set(params.KERNEL_PARAMS) | {"seed"} == set(binding.PARAM_FIELDS)
    assert params.KERNEL_MAX_PARTICLES == binding.MAX_PARTICLES
    assert (params.KERNEL_MIN_Q, params.KERNEL_MAX_Q) == binding.LIMITS["q"]
    assert set(params.TIME_SETS) == {"histogram_taus", "snapshot_taus"}
    assert {"eps", "mu", "tau_max", "volume_fraction"} <= set(params.FLOAT_PARAMS)
    assert not {"n_particles", "samples", "tc_mode", "histogram_taus"} & set(params.FLOAT_PARAMS)
    r = SweepRequest(eps=[0.9, 0.8, 0.7], cohesion=[0.0, 0.1], replicas=2, n_particles=300)
    points = r.points()
    assert r.n_jobs() == 12 and len(points) == 6
    assert all(set(p) == set(params.JOB_PARAMS) for p in points)
    assert [(p["eps"], p["cohesion"]) for p in points[:3]] == [(0.9, 0.0), (0.9, 0.1), (0.8, 0.0)]
    kw = params.kernel_kwargs(points[0], seed=5)
    assert set(kw) == set(params.KERNEL_PARAMS) | {"seed"} and kw["seed"] == 5
    with pytest.raises(InputError) as info:
        SweepRequest(eps=[0.5] * 200, replicas=100).check_caps(Settings())
    # the grid's axes by name, with their lengths and product, then the replicas (issue 14)
    grid = " x ".join(params.GRID_AXES)
    assert f"grid {grid} = 200 x 1 x 1 x 1 x 1 x 1 = 200 points x replicas 100 = 20000 jobs > " \
        "10000" in info.value.message and info.value.field == "replicas"
    with pytest.raises(InputError) as info:
        SweepRequest(eps=[0.5] * 200, mu=[0.1] * 60).check_caps(Settings())
    assert "= 200 x 60 x 1 x 1 x 1 x 1 = 12000 points x replicas 1 = 12000 jobs > 10000" in \
        info.value.message and info.value.field == "eps"  # the grid alone is too large


def test_every_field_is_documented_and_bounded_in_one_place():
    """Each sweep field has a description (the schema at /docs shows it) and an allowed range
    derived from its declaration; the theory queries share the sweep fields' descriptions."""
    schema = SweepRequest.model_json_schema()["properties"]
    assert set(ALLOWED) == set(schema)
    for name, prop in schema.items():
        assert prop.get("description"), name
    assert ALLOWED["tc_mode"] == '"smooth" or "rough"' and ALLOWED["force"] == "true or false"
    assert ALLOWED["tau_min"] == "(0, 1e+12] and < tau_max"
    assert ALLOWED["seed"] == f"integer in [0, {2**63 - 1}]"
    query = CurveQuery.model_json_schema()["properties"]
    assert query["eps"]["description"] == schema["eps"]["description"]
    assert query["eps"]["default"] == schema["eps"]["default"][0]
    assert QUERY_ALLOWED["eps"] == "[0, 1]" and QUERY_ALLOWED["limit"] == "integer in [1, 500]"
