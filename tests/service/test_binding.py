"""The cffi binding: Simulation, collide, collide_many, errors, snapshots, chunking, determinism."""
from __future__ import annotations

import math
import pickle
import time
from pathlib import Path

import numpy as np
import pytest

from roughgas_service import binding
from roughgas_service.binding import (KernelError, KernelParamError, Simulation, check_params,
                                      collide, collide_many, default_params, kernel_version)
from roughgas_service.errors import InputError

SMALL = dict(n_particles=300, equilibration=20.0, seed=7)


def test_kernel_version_and_defaults():
    header = (Path(__file__).parents[2] / "kernel/include/roughgas.h").read_text()
    assert f'#define RG_VERSION_STRING "{kernel_version()}"' in header
    d = default_params()
    assert d["n_particles"] == 3250 and d["volume_fraction"] == 0.101 and d["tc_mode"] == "smooth"
    assert d["mu"] == 0.092 and d["beta0"] == 0.44 and d["beta_min"] == -1.0


@pytest.mark.parametrize("kw, field", [
    ({"eps": 1.5}, "eps"), ({"q": 0.0}, "q"), ({"mu": -1.0}, "mu"), ({"beta0": -1.0}, "beta0"),
    ({"beta_min": 0.9}, "beta_min"), ({"n_particles": 1}, "n_particles"),
    ({"volume_fraction": 0.6}, "volume_fraction"), ({"t_c": -1.0}, "t_c"),
    ({"equilibration": 2e6}, "equilibration"), ({"cohesion": math.inf}, "cohesion"),
    ({"tc_mode": "bumpy"}, "tc_mode"), ({"eps": math.nan}, "eps"),
])
def test_errors_carry_the_kernel_message(kw, field):
    with pytest.raises(KernelParamError) as info:
        Simulation(**dict(SMALL, **kw))
    err = info.value
    assert isinstance(err, ValueError) and isinstance(err, KernelError)
    assert err.code == -1 and err.name == "invalid parameter"
    assert err.message.startswith(field + ":"), err.message
    assert field in str(err)
    with pytest.raises(KernelParamError):
        check_params(**dict(SMALL, **kw))
    clone = pickle.loads(pickle.dumps(err))
    assert type(clone) is KernelParamError and clone.message == err.message


def test_param_errors_are_input_errors_with_field_and_range():
    """KernelParamError is the service's InputError, with the field and the allowed range set by
    the binding (from the kernel's message contract, roughgas.h), not left to the caller."""
    with pytest.raises(KernelParamError) as info:
        check_params(eps=1.5)
    err = info.value
    assert isinstance(err, InputError) and err.status == 422
    assert err.field == "eps" and err.allowed == "[0, 1]"
    assert err.problem() == {"field": "eps", "loc": ["eps"], "msg": str(err),
                             "type": "value_error", "allowed": "[0, 1]"}
    assert str(err) == err.message and str(err).startswith("eps: must be in [0, 1]")
    for kw, field, allowed in [({"tc_mode": "bumpy"}, "tc_mode", "{'smooth', 'rough'}"),
                               ({"n_particles": 2.5}, "n_particles", f"[2, {binding.MAX_PARTICLES}]"),
                               ({"seed": 2**70}, "seed", "[0, 4294967295]"),
                               ({"seed": math.nan}, "seed", "[0, 4294967295]")]:
        with pytest.raises(KernelParamError) as info:
            check_params(**kw)
        assert (info.value.field, info.value.allowed) == (field, allowed)
        clone = pickle.loads(pickle.dumps(info.value))
        assert (clone.field, clone.allowed, clone.message) == (field, allowed, info.value.message)


def test_numbers_beyond_a_double():
    """An integer too large for a double is +-inf: the mu -> inf limit for mu, out of range (with
    the kernel's message) for every other field; a non-number names its field."""
    check_params(mu=10**310)
    with pytest.raises(KernelParamError) as info:
        check_params(eps=10**310)
    assert info.value.field == "eps" and info.value.allowed == "[0, 1]"
    with pytest.raises(KernelParamError) as info:
        check_params(q="abc")
    assert info.value.field == "q" and info.value.allowed == "[0.001, 2/3]"


def test_volume_fraction_message_names_the_range():
    with pytest.raises(KernelParamError, match=r"volume_fraction: must be in \[") as info:
        Simulation(n_particles=8, volume_fraction=0.3)
    lo, hi = binding.volume_fraction_range(8)
    a, b = (float(x) for x in info.value.allowed.strip("[]").split(","))
    assert lo <= a < lo * (1 + 1e-5) and hi * (1 - 1e-5) < b <= hi  # rounded inwards
    for phi in (a, b):
        check_params(n_particles=8, volume_fraction=phi)


@pytest.mark.parametrize("field, edge, beyond", [
    ("q", 2 / 3, math.nextafter(2 / 3, 1)), ("q", 1e-3, math.nextafter(1e-3, 0)),
    ("cohesion", 1e6, math.nextafter(1e6, math.inf)), ("t_c", 1e6, math.nextafter(1e6, math.inf)),
    ("equilibration", 1e6, 1e6 + 1), ("seed", 2**32 - 1, 2**32),
    ("volume_fraction", "min", "below"), ("volume_fraction", "max", "above"),
])
def test_ranges_edges_and_limits(field, edge, beyond):
    """The kernel's ranges (roughgas.h, also binding.LIMITS and volume_fraction_range): the edge
    accepted, the next value beyond refused with field and range; q = 5e-324 and
    volume_fraction = 5e-324 (NaN state and a segfault before) are refused."""
    if field == "volume_fraction":
        lo, hi = binding.volume_fraction_range(SMALL["n_particles"])
        assert (lo, hi) == (math.pi * 300 / (6 * binding.MAX_BOX**3), binding.volume_fraction_range(
            300)[1]) and binding.MAX_BOX == 2048.0
        edge = lo if edge == "min" else hi
        beyond = math.nextafter(edge, 0.0 if beyond == "below" else 1.0)
    else:
        assert binding.LIMITS[field][1] == edge or binding.LIMITS[field][0] == edge
    check_params(**dict(SMALL, **{field: edge}))
    with pytest.raises(KernelParamError) as info:
        check_params(**dict(SMALL, **{field: beyond}))
    assert info.value.field == field and info.value.allowed.startswith(("[", "("))
    for tiny in ("q", "volume_fraction"):
        with pytest.raises(KernelParamError) as info:
            Simulation(**dict(SMALL, **{tiny: 5e-324}))
        assert info.value.field == tiny


def test_unknown_parameter_is_a_type_error():
    with pytest.raises(TypeError, match="unknown parameter"):
        Simulation(n_particles=300, temperature=2.0)


def test_run_until_errors_and_close():
    sim = Simulation(**SMALL)
    assert sim.run_until(1.0)
    with pytest.raises(KernelError) as info:
        sim.run_until(0.5)  # in the past
    assert info.value.code == -3 and "tau" in info.value.message
    assert not isinstance(info.value, ValueError)
    sim.close()
    sim.close()  # idempotent
    assert sim.closed
    with pytest.raises(KernelError, match="closed"):
        sim.observe()


def test_observe_info_and_state_shapes():
    with Simulation(**SMALL) as sim:
        o0 = sim.observe()
        assert o0.tau == 0.0 and o0.collisions == 0 and abs(o0.T - 1.0) < 1e-12 and o0.R == 0.0
        info = sim.info
        assert info.n_particles == 300 and info.box_length > 3 and info.nu > 0
        sim.run_until(2.0)
        o = sim.observe()
        with pytest.raises(Exception):
            o.T = 3.0  # frozen
        assert o.collisions > 0 and o.sliding + o.sticking + o.floored + o.tc_elastic == \
            o.collisions
        assert o.collisions_per_particle == pytest.approx(2 * o.collisions / 300)
        x, v, w = sim.positions(), sim.velocities(), sim.angular_velocities()
        for a in (x, v, w):
            assert a.shape == (300, 3) and a.dtype == np.float64 and a.flags.c_contiguous
        assert np.all((x >= 0) & (x < info.box_length))
        # T and R from the arrays agree with the kernel's observables (m = 1, I = q/4)
        assert np.sum(v * v) / (3 * 300) == pytest.approx(o.T, rel=1e-12)
        assert 0.25 * 0.4 * np.sum(w * w) / (3 * 300) == pytest.approx(o.R, rel=1e-12)
        x2, v2, w2 = sim.state()
        np.testing.assert_array_equal(x, x2)
        np.testing.assert_array_equal(v, v2)
        np.testing.assert_array_equal(w, w2)
        v[:] = 0.0  # a copy: the kernel's state is untouched
        assert sim.observe().T == o.T


def test_chunked_run_is_bit_identical_to_a_straight_run():
    kw = dict(SMALL, eps=0.9, mu=0.2, beta0=0.5)
    with Simulation(**kw) as straight:
        straight.run_until(30.0)
        ref = straight.state(), straight.observe()
    with Simulation(**kw) as chunked:
        partial = 0
        for tau in list(np.logspace(-2, math.log10(30.0), 17)[:-1]) + [30.0]:
            while not chunked.run_until(tau, max_collisions=97):
                partial += 1
        got = chunked.state(), chunked.observe()
    assert partial > 10
    for a, b in zip(ref[0], got[0]):
        np.testing.assert_array_equal(a, b)
    assert got[1].collisions == ref[1].collisions and got[1].T == ref[1].T
    assert got[1].R == ref[1].R


def test_budgeted_equilibration_is_the_constructor_s():
    """Simulation(equilibrate=False) plus equilibrate(max_events) in chunks gives the state that
    Simulation() gives (which equilibrates in its constructor); before the end run_until and
    observe are refused, state and info are not; each chunk stays within its event budget."""
    kw = dict(SMALL, eps=0.9, mu=0.2, beta0=0.5)
    with Simulation(**kw) as ref:
        ref.run_until(3.0)
        want = ref.state()
    with Simulation(equilibrate=False, **kw) as sim:
        assert not sim.equilibrated and "equilibrating" in repr(sim)
        with pytest.raises(KernelError) as info:
            sim.run_until(1.0)
        assert info.value.code == binding.lib.RG_ERR_STATE and "equilibrate" in info.value.message
        with pytest.raises(KernelError, match="equilibrate"):
            sim.observe()
        assert sim.positions().shape == (300, 3) and sim.info.n_particles == 300
        chunks, collisions = 0, 0
        while not sim.equilibrate(max_events=500):
            assert sim.last_budget.events == 500 and sim.last_budget.stop == "events"
            collisions += sim.last_budget.collisions
            chunks += 1
        collisions += sim.last_budget.collisions
        assert sim.last_budget.stop == "target" and sim.last_budget.events <= 500
        assert chunks > 5 and collisions == 20 * 300 // 2  # equilibration collisions per particle
        assert sim.equilibrate(max_events=1) and sim.last_budget.events == 0  # done: no-op
        assert sim.observe().tau == 0.0
        sim.run_until(3.0)
        got = sim.state()
    for a, b in zip(want, got):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="max_events"):
        Simulation(equilibrate=False, **SMALL).equilibrate(max_events=-1)


def test_budgets_count_every_event():
    """Every budgeted call returns within its event budget (rg_budget), where the old collision
    budget never ran out: the equilibration of two spheres in the most dilute box (a collision
    takes some 1e6 cell crossings), and run_until(1e300, 20000) once the gas is colder than T = 1e-30
    (N = 100, eps = 0.5: T ~ 1e-34, crossings outnumber collisions 100 to 1)."""
    with pytest.raises(KernelParamError, match="volume_fraction"):  # box 1e4 a: now refused
        Simulation(n_particles=2, volume_fraction=1e-12)
    phi_min, _ = binding.volume_fraction_range(2)  # the most dilute box accepted: 2048 a
    with Simulation(n_particles=2, volume_fraction=phi_min, equilibrate=False) as sim:
        for _ in range(3):
            t0 = time.perf_counter()
            assert not sim.equilibrate(max_events=10_000)
            assert time.perf_counter() - t0 < 1.0
            assert sim.last_budget.events == 10_000 and sim.last_budget.stop == "events"
    with Simulation(n_particles=100, eps=0.5, mu=0.0, equilibration=5.0, seed=1) as sim:
        cold = []
        while len(cold) < 20:
            t0 = time.perf_counter()
            assert not sim.run_until(1e300, 20000)
            assert time.perf_counter() - t0 < 1.0
            use = sim.last_budget
            assert use.events == 20000 and use.stop == "events"
            if sim.observe().T < 1e-30:
                cold.append(use.collisions)
        assert sum(cold) * 10 < 20 * 20000
    with Simulation(**SMALL) as sim:  # a collision budget alone stops at exactly that many
        assert not sim.run_until(1e3, max_collisions=10)
        assert sim.last_budget.collisions == 10 and sim.last_budget.stop == "collisions"
        assert sim.observe().collisions == 10
        assert sim.run_until(sim.tau) and sim.last_budget.stop == "target"


FIXTURE = Path(__file__).parents[1] / "kernel/data/trajectories.txt"


def _fixture():
    """The cases of tests/kernel/data/trajectories.txt (format: tests/kernel/test_trajectory.c),
    written by kernel 0.3.0."""
    names = ("n_particles", "volume_fraction", "q", "eps", "mu", "beta0", "beta_min", "cohesion",
             "t_c", "tc_mode", "equilibration", "seed")
    cases: dict[str, tuple[dict, list]] = {}
    for line in FIXTURE.read_text().splitlines():
        kind, name, *fields = line.split()
        if kind == "case":
            params = {k: (int(v) if k in ("n_particles", "tc_mode", "seed") else float.fromhex(v))
                      for k, v in zip(names, fields)}
            params["tc_mode"] = "rough" if params["tc_mode"] == binding.TC_MODES["rough"] else \
                "smooth"
            cases[name] = (params, [])
        elif kind == "at":
            cases[name][1].append([float.fromhex(v) for v in fields[:3]] +
                                  [int(v) for v in fields[3:9]] + [int(fields[9], 16)])
    return cases


def _digest(sim) -> int:
    """FNV-1a 64 over the bytes of positions, velocities and angular velocities."""
    h = 14695981039346656037
    for a in sim.state():
        for byte in a.tobytes():
            h = ((h ^ byte) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.mark.parametrize("name", ["smooth", "coulomb", "rough", "cohesive", "cold_start"])
@pytest.mark.parametrize("chunked", [False, True])
def test_trajectories_match_the_stored_fixture(name, chunked):
    """The kernel through the binding reproduces the stored trajectories bit for bit: T, R, every
    counter and the digest of the full state at tau = 0, 1, 10, 100; equilibrated by the
    constructor, or in event-budget chunks with the run in collision-budget chunks."""
    params, points = _fixture()[name]
    with Simulation(equilibrate=not chunked, **params) as sim:
        while not sim.equilibrate(max_events=41):
            pass
        for tau, *want in points:
            while not sim.run_until(tau, max_collisions=53 if chunked else 0):
                pass
            o = sim.observe()
            got = [o.T, o.R, o.collisions, o.events, o.sliding, o.sticking, o.floored,
                   o.tc_elastic, _digest(sim)]
            assert o.tau == tau and got == want, (name, tau)


def test_same_seed_same_run_other_seed_other_run():
    def final(seed):
        with Simulation(**dict(SMALL, seed=seed)) as s:
            s.run_until(5.0)
            return s.velocities()
    np.testing.assert_array_equal(final(11), final(11))
    assert not np.array_equal(final(11), final(12))


@pytest.mark.parametrize("mu", [1e200, 1e308, 1.7976931348623157e308])
def test_huge_finite_mu_is_the_infinite_mu_limit(mu):
    """The kernel treats a huge finite mu as the mu -> inf limit (beta = beta0 always): the run
    and the collision rule are bit-identical to mu = inf's."""
    kw = dict(SMALL, eps=0.8, beta0=0.3)
    runs = []
    for m in (math.inf, mu):
        with Simulation(**dict(kw, mu=m)) as s:
            s.run_until(5.0)
            runs.append((s.state(), s.observe()))
    assert runs[1][1].sliding == 0 and runs[1][1].collisions == runs[0][1].collisions
    for a, b in zip(runs[0][0], runs[1][0]):
        np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(3)
    n, v1, v2, w1, w2 = rng.normal(size=(5, 200, 3))
    for cohesion in (0.0, 0.5):
        want = collide_many(n, v1, v2, w1, w2, eps=0.9, mu=math.inf, beta0=0.4, cohesion=cohesion)
        got = collide_many(n, v1, v2, w1, w2, eps=0.9, mu=mu, beta0=0.4, cohesion=cohesion)
        for a, b in zip(want[:4], got[:4]):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(want[4].beta, got[4].beta)


def test_infinite_mu_and_rough_tc_mode():
    with Simulation(**dict(SMALL, mu=math.inf, tc_mode="rough", t_c=1e-3)) as s:
        s.run_until(5.0)
        o = s.observe()
        assert o.sliding == 0 and o.sticking + o.tc_elastic == o.collisions
    assert Simulation(**SMALL).params["mu"] == 0.092


# ----------------------------------------------------------------------------- collide
Q = 0.4


def numpy_rule(n, v1, v2, w1, w2, eps, mu, beta0, beta_min=-1.0, cohesion=0.0, q=Q):
    """Eq. (Deltas) with beta(gamma) of eqs. (betagamma), (betax), the roughness floor and the
    cohesion law (NOTES.md), transcribed as in test_theory.py's Monte Carlo, a = m = 1."""
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    v12 = v1 - v2
    vn = np.einsum("ij,ij->i", n, v12)
    g = v12 + 0.5 * np.cross(n, w1 + w2)
    gn = np.einsum("ij,ij->i", n, g)
    gt = g - gn[:, None] * n
    gt_abs = np.linalg.norm(gt, axis=1)
    cot = gn / gt_abs
    if math.isinf(mu):
        b = np.full(len(n), beta0)
    else:
        b_star = -1 - (1 + q) / q * mu * ((1 + eps) * cot
                                          - 2 * cohesion * np.abs(gn) ** -0.2 / gt_abs)
        b = np.maximum(beta_min, np.minimum(beta0, b_star))
    eta = (q * (1 + b) / (2 * (1 + q)))[:, None]
    dv = -(1 + eps) / 2 * vn[:, None] * n - eta * gt
    dw = 2 * eta / q * np.cross(n, g)
    approaching = (vn < 0)[:, None]
    return (np.where(approaching, v1 + dv, v1), np.where(approaching, v2 - dv, v2),
            np.where(approaching, w1 + dw, w1), np.where(approaching, w2 + dw, w2), b)


@pytest.mark.parametrize("eps, mu, beta0, beta_min, cohesion", [
    (0.9, 0.1, 0.5, -1.0, 0.0), (0.3, 0.2, 0.5, -0.5, 0.0), (0.97, 0.092, 0.44, -1.0, 0.0),
    (0.8, 0.05, 1.0, -0.7, 0.0), (0.9, math.inf, 0.44, -1.0, 0.0), (0.7, 0.3, 0.2, -1.0, 0.3),
    (1.0, 0.0, -0.9, -1.0, 0.0),
])
def test_collide_matches_numpy_transcription(eps, mu, beta0, beta_min, cohesion):
    rng = np.random.default_rng(42)
    m = 2000
    n = rng.normal(size=(m, 3))
    v1, v2 = rng.normal(0, 1.0, (2, m, 3))
    w1, w2 = rng.normal(0, 2.0, (2, m, 3))
    kw = dict(eps=eps, mu=mu, beta0=beta0, beta_min=beta_min, cohesion=cohesion)
    got = collide(n, v1, v2, w1, w2, **kw)
    want = numpy_rule(n, v1, v2, w1, w2, **kw)
    for a, b in zip(got[:4], want[:4]):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-12)
    infos = got[4]
    approaching = np.einsum("ij,ij->i", n, v1 - v2) < 0
    betas = np.array([i.beta for i in infos])
    np.testing.assert_allclose(betas[approaching], want[4][approaching], rtol=1e-12, atol=1e-12)
    branches = {i.branch for i, a in zip(infos, approaching) if a}
    assert branches <= {"sticking", "sliding", "floored"}
    if beta_min > -1.0:
        assert "floored" in branches
    gammas = np.array([i.gamma for i in infos])
    assert np.all((gammas >= math.pi / 2) & (gammas <= math.pi))
    np.testing.assert_allclose(gammas[~approaching], math.pi / 2)


def test_collide_conserves_momentum_and_is_pure():
    rng = np.random.default_rng(1)
    n, v1, v2, w1, w2 = rng.normal(size=(5, 3))
    v1 = -n + 0.1 * v1  # approaching
    copies = [a.copy() for a in (n, v1, v2, w1, w2)]
    a1, a2, b1, b2, info = collide(n, v1, v2, w1, w2, eps=0.8, mu=0.3, beta0=0.5)
    for a, b in zip(copies, (n, v1, v2, w1, w2)):
        np.testing.assert_array_equal(a, b)  # inputs untouched
    np.testing.assert_allclose(a1 + a2, v1 + v2, atol=1e-14)
    assert a1.shape == (3,) and isinstance(info, binding.CollisionInfo)
    # angular momentum about the contact point: I (w1 + w2) + r x m v, with r = +-n/2
    nn = n / np.linalg.norm(n)
    L = lambda va, vb, wa, wb: 0.1 * (wa + wb) + np.cross(0.5 * nn, va) + np.cross(-0.5 * nn, vb)
    np.testing.assert_allclose(L(a1, a2, b1, b2), L(v1, v2, w1, w2), atol=1e-13)
    # n.g' = -eps n.g  (eq. rauku4)
    g = lambda va, vb, wa, wb: va - vb + 0.5 * np.cross(nn, wa + wb)
    assert nn @ g(a1, a2, b1, b2) == pytest.approx(-0.8 * (nn @ g(v1, v2, w1, w2)))


def test_collide_errors():
    z = np.zeros(3)
    with pytest.raises(KernelParamError, match="eps"):
        collide([1, 0, 0], z, z, z, z, eps=2.0, mu=0.1, beta0=0.5)
    with pytest.raises(KernelError, match="n: must be"):
        collide([0, 0, 0], z, z, z, z, eps=0.5, mu=0.1, beta0=0.5)
    with pytest.raises(ValueError, match="shape"):
        collide([1, 0], z, z, z, z, eps=0.5, mu=0.1, beta0=0.5)


@pytest.mark.parametrize("eps, mu, beta0, beta_min, cohesion", [
    (0.9, 0.1, 0.5, -1.0, 0.0), (0.3, 0.2, 0.5, -0.5, 0.0), (0.7, 0.3, 0.2, -1.0, 0.3),
    (0.9, math.inf, 0.44, -1.0, 0.0),
])
def test_collide_many_is_collide_pair_by_pair(eps, mu, beta0, beta_min, cohesion):
    """collide_many gives bit-identical velocities, gamma, beta and branch to collide, pair by
    pair, and leaves its inputs untouched; a (3,) input is broadcast."""
    rng = np.random.default_rng(5)
    m = 500
    n = rng.normal(size=(m, 3))
    v1, v2 = rng.normal(0, 1.0, (2, m, 3))
    w1, w2 = rng.normal(0, 2.0, (2, m, 3))
    copies = [a.copy() for a in (n, v1, v2, w1, w2)]
    kw = dict(eps=eps, mu=mu, beta0=beta0, beta_min=beta_min, cohesion=cohesion)
    *vel, col = collide_many(n, v1, v2, w1, w2, **kw)
    for a, b in zip(copies, (n, v1, v2, w1, w2)):
        np.testing.assert_array_equal(a, b)
    assert col.gamma.shape == col.beta.shape == col.branch.shape == (m,)
    for i in range(m):
        *one, info = collide(n[i], v1[i], v2[i], w1[i], w2[i], **kw)
        for a, b in zip(vel, one):
            np.testing.assert_array_equal(a[i], b)
        assert (col.gamma[i], col.beta[i]) == (info.gamma, info.beta)
        assert binding.BRANCHES[int(col.branch[i])] == info.branch
    *_, c0 = collide_many([0.0, 0.0, 1.0], v1, v2, w1, w2, **kw)  # broadcast n
    approaching = (v1 - v2)[:, 2] < 0
    np.testing.assert_array_equal(c0.gamma[~approaching], math.pi / 2)
    with pytest.raises(KernelParamError, match="eps"):
        collide_many(n, v1, v2, w1, w2, eps=2.0, mu=0.1, beta0=0.5)
