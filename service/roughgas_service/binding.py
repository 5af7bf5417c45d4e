"""The roughgas kernel as a Python object: ``Simulation``, ``collide`` (``collide_many`` for M
pairs as arrays) and ``kernel_version``.

The only module that touches cffi's compiled module ``roughgas_service._kernel``, which is built by
``_build_kernel.py`` with the kernel's static archive linked in (see there): importing this module
needs nothing at run time but the system's GSL.  Usable on its own, e.g. in a notebook::

    from roughgas_service.binding import Simulation
    with Simulation(n_particles=500, eps=0.9, mu=0.2, beta0=0.5, seed=3) as sim:
        sim.run_until(10.0)
        obs = sim.observe()          # frozen dataclass: tau, T, R, collisions, sliding, ...
        v = sim.velocities()         # numpy (N, 3), a copy

Creation equilibrates by default (``Simulation(**params)`` is ready to run at tau = 0).  With
``equilibrate=False`` the equilibration is left to budgeted calls, as the worker does to stay
responsive::

    sim = Simulation(n_particles=100_000, equilibrate=False)
    while not sim.equilibrate(max_events=200_000):   # True once tau = 0 has started
        ...                                          # renew a lease, check for a cancel

Units are the kernel's (``roughgas.h``): sphere diameter 1, mass 1, T_tr(0) = 1, the reduced time
tau.  Kernel errors raise ``KernelError`` carrying the kernel's code and detail text; RG_ERR_PARAM
raises ``KernelParamError``, which is also the service's ``InputError`` (a ``ValueError``) with
``field`` and ``allowed`` set here, from the kernel's message contract (``param_error``).

The kernel releases the GIL during calls (cffi does so for every call), so distinct
``Simulation`` objects may run in distinct threads; one object must not be used from two threads
at once.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._kernel import ffi, lib
from .errors import InputError

_MSG_LEN = 512

TC_MODES = {"smooth": lib.RG_TC_SMOOTH, "rough": lib.RG_TC_ROUGH}
METHODS = {"edmd": lib.RG_METHOD_EDMD, "dsmc": lib.RG_METHOD_DSMC}
#: the rg_params fields that are C enums: field -> {name: value}
ENUM_FIELDS = {"tc_mode": TC_MODES, "method": METHODS}
BRANCHES = {lib.RG_BRANCH_STICKING: "sticking", lib.RG_BRANCH_SLIDING: "sliding",
            lib.RG_BRANCH_FLOORED: "floored"}
MAX_PARTICLES = int(lib.RG_MAX_PARTICLES)
#: the fixed bounds of the kernel's parameter ranges (roughgas.h); volume_fraction's depend on
#: n_particles (volume_fraction_range), beta_min's on beta0 ([-1, beta0]); beta0's lower bound
#: -1 is excluded, mu may be inf
LIMITS: dict[str, tuple[float, float]] = {
    "n_particles": (2, MAX_PARTICLES), "q": (lib.RG_MIN_Q, lib.RG_MAX_Q), "eps": (0.0, 1.0),
    "mu": (0.0, math.inf), "beta0": (-1.0, 1.0), "beta_min": (-1.0, 1.0),
    "cohesion": (0.0, lib.RG_MAX_COHESION), "t_c": (0.0, lib.RG_MAX_T_C),
    "equilibration": (0.0, lib.RG_MAX_EQUILIBRATION), "seed": (0, int(lib.RG_MAX_SEED))}
#: the largest box edge (units of a) that volume_fraction_range's lower bound allows
MAX_BOX = float(lib.RG_MAX_BOX)

#: the rg_params fields, in the order of the C struct, with the kernel's defaults filled in below
PARAM_FIELDS = ("n_particles", "volume_fraction", "q", "eps", "mu", "beta0", "beta_min",
                "cohesion", "t_c", "tc_mode", "equilibration", "seed", "method")


STOPS = {lib.RG_STOP_TARGET: "target", lib.RG_STOP_EVENTS: "events",
         lib.RG_STOP_COLLISIONS: "collisions"}


class KernelError(RuntimeError):
    """An error returned by the kernel: ``code`` (RG_ERR_*), ``name`` and the detail ``message``."""

    def __init__(self, code: int, message: str):
        self.code = int(code)
        self.name = ffi.string(lib.rg_strerror(self.code)).decode()
        self.message = message or self.name
        super().__init__(f"{self.name}: {self.message}" if message else self.name)

    def __reduce__(self):  # picklable across processes
        return (kernel_error, (self.code, self.message))


class KernelParamError(KernelError, InputError):
    """RG_ERR_PARAM: a parameter is out of range.  ``field`` names it, ``allowed`` is its range
    (None when the message states none) and ``message`` is the kernel's full text, which starts
    with "<field>: "; ``str()`` is that text, as for any InputError."""

    def __init__(self, code: int, message: str, field: str, allowed: str | None = None):
        KernelError.__init__(self, code, message)
        self.field, self.allowed, self.status = field, allowed, 422
        Exception.__init__(self, self.message)

    def __reduce__(self):
        return (KernelParamError, (self.code, self.message, self.field, self.allowed))


#: roughgas.h's contract for every RG_ERR_PARAM detail text:
#: "<field>: must be in <allowed>[ <qualification>], got <value>[; <reason>]"
_PARAM_MESSAGE = re.compile(r"(?P<field>\w+): (?:must be in (?P<allowed>[\[({][^\])}]*[\])}]))?")


def param_error(message: str) -> KernelParamError:
    """The KernelParamError of an RG_ERR_PARAM detail text: the one place that reads the kernel's
    message contract (roughgas.h) for the field and its allowed range."""
    m = _PARAM_MESSAGE.match(message)
    field = m.group("field") if m else "params"
    return KernelParamError(lib.RG_ERR_PARAM, message, field, m.group("allowed") if m else None)


def kernel_error(code: int, message: str) -> KernelError:
    """The exception for a kernel return code: KernelParamError for RG_ERR_PARAM."""
    return param_error(message) if code == lib.RG_ERR_PARAM else KernelError(code, message)


def kernel_version() -> str:
    """The kernel library's version string (RG_VERSION_STRING of the linked build)."""
    return ffi.string(lib.rg_version()).decode()


def kernel_build() -> str:
    """A fingerprint of the kernel archive linked into this binding (changes with every kernel
    rebuild, even when the version string does not)."""
    return ffi.string(lib.roughgas_service_build_id()).decode()


def default_params() -> dict[str, Any]:
    """The kernel's defaults (rg_params_default) as keyword arguments of ``Simulation``."""
    p = ffi.new("rg_params *")
    lib.rg_params_default(p)
    out = {f: getattr(p, f) for f in PARAM_FIELDS}
    for name, names in ENUM_FIELDS.items():
        out[name] = {v: k for k, v in names.items()}[out[name]]
    return out


INTEGER_FIELDS = ("n_particles", "seed")


def _integer(name: str, value: Any) -> int:
    """value as an integer within the field's range, or KernelParamError (the C field could not
    even hold some of them)."""
    lo, hi = LIMITS[name]
    allowed = f"[{lo}, {hi}]"
    try:
        iv = int(value)
    except (TypeError, ValueError, OverflowError):
        iv = None
    if iv is None or iv != value or not lo <= iv <= hi:
        raise KernelParamError(lib.RG_ERR_PARAM, f"{name}: must be in {allowed} (an integer), "
                               f"got {value!r}", name, allowed)
    return iv


def _real(name: str, value: Any) -> float:
    """value as a double for the kernel to check: an integer too large for one is +-inf (which
    the kernel refuses, except mu = inf, the limit such a mu approaches); KernelParamError with
    the kernel's range for what is no number at all."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf
    except (TypeError, ValueError):
        p = ffi.new("rg_params *")
        lib.rg_params_default(p)
        setattr(p, name, math.nan)  # the kernel states the field's range
        msg = ffi.new("char[]", _MSG_LEN)
        lib.rg_params_check(p, msg, _MSG_LEN)
        allowed = param_error(ffi.string(msg).decode()).allowed
        raise KernelParamError(lib.RG_ERR_PARAM, f"{name}: must be in {allowed} (a number), "
                               f"got {value!r}", name, allowed) from None


def _enum(name: str, value: Any) -> int:
    """An enum field (ENUM_FIELDS) given by its name ("smooth", "dsmc") or its C value (the
    kernel checks the value's range)."""
    names = ENUM_FIELDS[name]
    if isinstance(value, str):
        if value not in names:
            allowed = "{" + ", ".join(repr(k) for k in names) + "}"
            raise KernelParamError(lib.RG_ERR_PARAM, f"{name}: must be in {allowed}, got "
                                   f"{value!r}", name, allowed)
        return int(names[value])
    return int(value)


def _fill_params(kwargs: dict[str, Any]):
    unknown = set(kwargs) - set(PARAM_FIELDS)
    if unknown:
        raise TypeError(f"unknown parameter(s): {', '.join(sorted(unknown))}; "
                        f"known: {', '.join(PARAM_FIELDS)}")
    p = ffi.new("rg_params *")
    lib.rg_params_default(p)
    for name, value in kwargs.items():
        if value is None:
            continue
        if name in ENUM_FIELDS:
            setattr(p, name, _enum(name, value))
        elif name in INTEGER_FIELDS:
            setattr(p, name, _integer(name, value))
        else:
            setattr(p, name, _real(name, value))
    return p


def volume_fraction_range(n_particles: int) -> tuple[float, float]:
    """[phi_min, phi_max] for n_particles, exactly as the kernel applies them
    (rg_volume_fraction_range); KernelParamError if n_particles is out of range."""
    lo, hi = ffi.new("double *"), ffi.new("double *")
    rc = lib.rg_volume_fraction_range(_integer("n_particles", n_particles), lo, hi)
    if rc != lib.RG_OK:
        raise kernel_error(rc, f"n_particles: must be in [2, {MAX_PARTICLES}], got {n_particles}")
    return float(lo[0]), float(hi[0])


def check_params(**kwargs) -> None:
    """Validate parameters exactly as the kernel does (rg_params_check); KernelParamError if not."""
    p = _fill_params(kwargs)
    msg = ffi.new("char[]", _MSG_LEN)
    rc = lib.rg_params_check(p, msg, _MSG_LEN)
    if rc != lib.RG_OK:
        raise kernel_error(rc, ffi.string(msg).decode())


@dataclass(frozen=True)
class Observables:
    """rg_observables: the state at the current time; counters count collisions since tau = 0."""
    tau: float
    T: float
    R: float
    collisions_per_particle: float
    collisions: int
    events: int
    sliding: int
    sticking: int
    floored: int
    tc_elastic: int
    max_overlap: float


@dataclass(frozen=True)
class Info:
    """rg_info: fixed facts about a handle."""
    n_particles: int
    box_length: float
    nu: float
    contact_g: float
    cells_per_edge: int
    bytes: int


@dataclass(frozen=True)
class CollisionInfo:
    """rg_collision: impact angle gamma in [pi/2, pi], the beta applied and the branch name."""
    gamma: float
    beta: float
    branch: str


@dataclass(frozen=True)
class BudgetUse:
    """rg_budget's outputs after a budgeted call: the ``events`` and ``collisions`` it processed
    and why it returned, ``stop``: "target" (reached), "events" or "collisions" (a budget)."""
    events: int
    collisions: int
    stop: str


class Simulation:
    """One kernel handle (rg_sim).  Keyword arguments mirror rg_params; omitted ones take the
    kernel's defaults (``default_params()``).  ``mu`` may be ``math.inf`` (constant beta0),
    ``tc_mode`` is "smooth" or "rough", ``method`` "edmd" (event-driven) or "dsmc" (particles
    without positions).  Creation raises KernelParamError naming the field for an invalid
    parameter.  With ``equilibrate=True`` (the default) creation also equilibrates, so the
    clock stands at tau = 0; with ``equilibrate=False`` call ``equilibrate(max_events)`` until it
    returns True before ``run_until`` or ``observe`` (both raise KernelError RG_ERR_STATE before)."""

    def __init__(self, *, equilibrate: bool = True, **params):
        self.params = dict(default_params(), **{k: v for k, v in params.items() if v is not None})
        p = _fill_params(params)
        handle = ffi.new("rg_sim **")
        rc = lib.rg_create(handle, p)
        self._sim = handle[0]
        if rc != lib.RG_OK:
            message = ffi.string(lib.rg_errmsg(self._sim)).decode() if self._sim != ffi.NULL else ""
            self.close()
            raise kernel_error(rc, message)
        self._obs = ffi.new("rg_observables *")
        self._budget = ffi.new("rg_budget *")
        self.equilibrated = False
        self.last_budget = BudgetUse(0, 0, "target")
        info = ffi.new("rg_info *")
        self._check(lib.rg_get_info(self._sim, info))
        self.info = Info(int(info.n_particles), float(info.box_length), float(info.nu),
                         float(info.contact_g), int(info.cells_per_edge), int(info.bytes))
        self.n_particles = self.info.n_particles
        if equilibrate:
            try:
                self.equilibrate()
            except KernelError:
                self.close()
                raise

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        """Release the handle (idempotent); the object is unusable afterwards."""
        if getattr(self, "_sim", ffi.NULL) != ffi.NULL:
            lib.rg_free(self._sim)
            self._sim = ffi.NULL

    @property
    def closed(self) -> bool:
        return self._sim == ffi.NULL

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass

    def __repr__(self) -> str:
        state = ("closed" if self.closed else f"tau={self.tau:g}" if self.equilibrated
                 else "equilibrating")
        return f"Simulation(n_particles={self.params['n_particles']}, {state})"

    # -- running ----------------------------------------------------------------------------
    def _handle(self):
        if self._sim == ffi.NULL:
            raise KernelError(lib.RG_ERR_STATE, "the simulation is closed")
        return self._sim

    def _check(self, rc: int) -> int:
        if rc < 0:
            raise kernel_error(rc, ffi.string(lib.rg_errmsg(self._sim)).decode())
        return rc

    def _budgeted(self, call, max_events: int, max_collisions: int) -> bool:
        """Run a budgeted kernel call (rg_equilibrate, rg_run_until) with an rg_budget; True when
        it reached its target (RG_OK), False when a budget stopped it (RG_PARTIAL)."""
        for name, value in (("max_events", max_events), ("max_collisions", max_collisions)):
            if not 0 <= value < 2**64:
                raise ValueError(f"{name}: must be in [0, 2^64 - 1] (0: no limit), got {value}")
        b = self._budget
        b.max_events, b.max_collisions = int(max_events), int(max_collisions)
        rc = self._check(call(b))
        self.last_budget = BudgetUse(int(b.events), int(b.collisions), STOPS[b.stop])
        return rc == lib.RG_OK

    def equilibrate(self, max_events: int = 0, max_collisions: int = 0) -> bool:
        """Go on with the equilibration (rg_equilibrate) for at most ``max_events`` events (every
        event counts: collisions, cell crossings, stale predictions) and ``max_collisions``
        collisions, 0 = no limit.  True once the equilibration is finished and tau = 0 has
        started (at once, doing nothing, when it already was); False when a budget stopped it.
        ``last_budget`` tells what the call used.  Any sequence of calls gives the same state."""
        sim = self._handle()
        self.equilibrated = self._budgeted(lambda b: lib.rg_equilibrate(sim, b), max_events,
                                           max_collisions)
        return self.equilibrated

    def _running(self):
        """The handle, once equilibrated (RG_ERR_STATE before: the kernel's const calls leave no
        detail text, so it is written here)."""
        sim = self._handle()
        if not self.equilibrated:
            raise KernelError(lib.RG_ERR_STATE, "equilibration is not finished: call "
                              "equilibrate() until it returns True")
        return sim

    def run_until(self, tau: float, max_events: int = 0, max_collisions: int = 0) -> bool:
        """Advance to reduced time ``tau`` (rg_run_until) for at most ``max_events`` events
        (every event counts: collisions, cell crossings, stale predictions, so the call returns
        within it however cold or dilute the gas) and ``max_collisions`` collisions, 0 = no
        limit.  Returns True when tau was reached, False when a budget stopped it (call again to
        go on); ``last_budget`` tells what the call used and why it stopped.  Stopping never
        perturbs the trajectory: any sequence of calls ending at tau gives bit-identical state."""
        sim, tau = self._running(), float(tau)
        return self._budgeted(lambda b: lib.rg_run_until(sim, tau, b), max_events, max_collisions)

    def observe(self) -> Observables:
        """The observables at the current time (O(N))."""
        self._check(lib.rg_observe(self._running(), self._obs))
        o = self._obs
        return Observables(o.tau, o.T, o.R, o.collisions_per_particle, int(o.collisions),
                           int(o.events), int(o.sliding), int(o.sticking), int(o.floored),
                           int(o.tc_elastic), o.max_overlap)

    @property
    def tau(self) -> float:
        return self.observe().tau

    # -- state ------------------------------------------------------------------------------
    def _state(self, which: str) -> np.ndarray:
        n = self.n_particles
        out = np.empty((n, 3), dtype=np.float64)
        buf = ffi.cast("double *", ffi.from_buffer(out))
        args = [ffi.NULL, ffi.NULL, ffi.NULL]
        args[("positions", "velocities", "angular").index(which)] = buf
        self._check(lib.rg_get_state(self._handle(), args[0], args[1], args[2], 3 * n))
        return out

    def positions(self) -> np.ndarray:
        """Positions at the current time, (N, 3) float64 in [0, box_length), a copy."""
        return self._state("positions")

    def velocities(self) -> np.ndarray:
        """Velocities at the current time, (N, 3) float64 in sqrt(T_tr(0)/m), a copy."""
        return self._state("velocities")

    def angular_velocities(self) -> np.ndarray:
        """Angular velocities at the current time, (N, 3) float64 in sqrt(T_tr(0)/m)/a, a copy."""
        return self._state("angular")

    @property
    def has_positions(self) -> bool:
        """Whether particles have positions: not under DSMC (a homogeneous gas)."""
        return self.params["method"] not in ("dsmc", lib.RG_METHOD_DSMC)

    def state(self) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """(positions, velocities, angular velocities), each (N, 3), from one rg_get_state call;
        positions None when the method has none (``has_positions``)."""
        n = self.n_particles
        arrays = [np.empty((n, 3), dtype=np.float64) if i or self.has_positions else None
                  for i in range(3)]
        bufs = [ffi.NULL if a is None else ffi.cast("double *", ffi.from_buffer(a))
                for a in arrays]
        self._check(lib.rg_get_state(self._handle(), bufs[0], bufs[1], bufs[2], 3 * n))
        return arrays[0], arrays[1], arrays[2]


def _vec(name: str, x) -> np.ndarray:
    a = np.array(x, dtype=np.float64)  # a fresh copy: the caller's arrays are never touched
    if a.ndim not in (1, 2) or a.shape[-1] != 3:
        raise ValueError(f"{name}: must have shape (3,) or (M, 3), got {a.shape}")
    return a


def collide(n, v1, v2, w1, w2, *, eps: float, mu: float, beta0: float, q: float = 0.4,
            beta_min: float = -1.0, cohesion: float = 0.0):
    """Walton's rule (rg_collide) for one pair, or for M pairs given as (M, 3) arrays.

    ``n`` points from sphere 2 to sphere 1 (normalised by the kernel).  Pure: the inputs are not
    modified.  Returns ``(v1', v2', w1', w2', info)`` with arrays shaped like the inputs and
    ``info`` a CollisionInfo (one pair) or a list of them (M pairs).  A pair that is not
    approaching is returned unchanged with gamma = pi/2."""
    arrays = [_vec(k, x) for k, x in zip(("n", "v1", "v2", "w1", "w2"), (n, v1, v2, w1, w2))]
    single = all(a.ndim == 1 for a in arrays)
    m = max(1 if a.ndim == 1 else a.shape[0] for a in arrays)
    arrays = [np.ascontiguousarray(np.broadcast_to(a, (m, 3))).copy() for a in arrays]
    p = _fill_params({"eps": eps, "mu": mu, "beta0": beta0, "q": q, "beta_min": beta_min,
                      "cohesion": cohesion})
    info = ffi.new("rg_collision *")
    msg = ffi.new("char[]", _MSG_LEN)
    bufs = [ffi.cast("double *", ffi.from_buffer(a)) for a in arrays]
    infos = []
    for i in range(m):
        o = 3 * i
        rc = lib.rg_collide(p, bufs[0] + o, bufs[1] + o, bufs[2] + o, bufs[3] + o, bufs[4] + o,
                            info, msg, _MSG_LEN)
        if rc != lib.RG_OK:
            raise kernel_error(rc, ffi.string(msg).decode())
        infos.append(CollisionInfo(float(info.gamma), float(info.beta),
                                   BRANCHES.get(info.branch, str(info.branch))))
    _, v1o, v2o, w1o, w2o = arrays
    if single:
        return v1o[0], v2o[0], w1o[0], w2o[0], infos[0]
    return v1o, v2o, w1o, w2o, infos


@dataclass(frozen=True, eq=False)
class Collisions:
    """rg_collision of M pairs as arrays: impact angles ``gamma`` and the ``beta`` applied
    (float64, (M,)) and ``branch`` (int32 RG_BRANCH_* codes, (M,); names in ``BRANCHES``)."""
    gamma: np.ndarray
    beta: np.ndarray
    branch: np.ndarray


#: numpy view of the C struct rg_collision (offsets and size from the compiled module)
_COLLISION_DTYPE = np.dtype({"names": ["gamma", "beta", "branch"],
                             "formats": ["<f8", "<f8", "<i4"],
                             "offsets": [ffi.offsetof("rg_collision", f)
                                         for f in ("gamma", "beta", "branch")],
                             "itemsize": ffi.sizeof("rg_collision")})


def collide_many(n, v1, v2, w1, w2, *, eps: float, mu: float, beta0: float, q: float = 0.4,
                 beta_min: float = -1.0, cohesion: float = 0.0):
    """``collide`` for M pairs at once, for Monte Carlo averages of the kernel's own rule.

    Inputs are (M, 3) arrays (a (3,) input is broadcast to every pair); the outputs
    ``(v1', v2', w1', w2', Collisions)`` are (M, 3) float64 arrays and one ``Collisions`` of
    arrays instead of M CollisionInfo objects.  Bit-identical to ``collide`` pair by pair (the
    same rg_collide call on contiguous float64 buffers, ffi.from_buffer, no per-pair Python
    objects: about 1 us a pair).  Pure: the inputs are not modified."""
    arrays = [_vec(k, x) for k, x in zip(("n", "v1", "v2", "w1", "w2"), (n, v1, v2, w1, w2))]
    m = max(1 if a.ndim == 1 else a.shape[0] for a in arrays)
    arrays = [np.ascontiguousarray(np.broadcast_to(a, (m, 3)), dtype=np.float64).copy()
              for a in arrays]
    p = _fill_params({"eps": eps, "mu": mu, "beta0": beta0, "q": q, "beta_min": beta_min,
                      "cohesion": cohesion})
    out = np.zeros(m, dtype=_COLLISION_DTYPE)
    info = ffi.cast("rg_collision *", ffi.from_buffer(out))
    msg = ffi.new("char[]", _MSG_LEN)
    bn, b1, b2, c1, c2 = (ffi.cast("double *", ffi.from_buffer(a)) for a in arrays)
    call = lib.rg_collide
    for i in range(m):
        o = 3 * i
        rc = call(p, bn + o, b1 + o, b2 + o, c1 + o, c2 + o, info + i, msg, _MSG_LEN)
        if rc != lib.RG_OK:
            raise kernel_error(rc, ffi.string(msg).decode())
    _, v1o, v2o, w1o, w2o = arrays
    return v1o, v2o, w1o, w2o, Collisions(out["gamma"].copy(), out["beta"].copy(),
                                          out["branch"].astype(np.int32))


__all__ = ["Simulation", "Observables", "Info", "BudgetUse", "CollisionInfo", "Collisions",
           "KernelError", "KernelParamError", "param_error", "collide", "collide_many",
           "check_params", "volume_fraction_range", "default_params", "kernel_version",
           "kernel_build", "TC_MODES", "METHODS", "BRANCHES", "STOPS", "MAX_PARTICLES", "LIMITS", "MAX_BOX"]
