"""cffi build script of the kernel binding: ``roughgas_service._kernel`` (API, out-of-line mode).

Linkage: the extension is linked against the kernel's **static archive** ``libroughgas.a`` (built
with -fPIC by ``make kernel``), so the kernel's code lives inside the extension module itself.
Nothing has to be found at run time but the system's GSL (``-lgsl -lgslcblas -lm``, installed by
the libgsl package in the standard library path): no LD_LIBRARY_PATH, no rpath, no copy of
``libroughgas.so`` next to the package.  A clean ``pip install ./service`` or an image that only
has the installed package and libgsl works.

Where the kernel is found (first hit wins):
  * ``ROUGHGAS_KERNEL_DIR``: a folder holding ``libroughgas.a``; the header is looked for in
    ``$ROUGHGAS_KERNEL_INCLUDE``, ``$ROUGHGAS_KERNEL_DIR/include``, then the repository's
    ``kernel/include``;
  * otherwise the repository layout relative to this file: ``service/../build/libroughgas.a`` and
    ``service/../kernel/include/roughgas.h``.
Run ``make kernel`` first.  ``pip install -e ./service`` runs this script through setuptools
(``cffi_modules`` in setup.py); ``python roughgas_service/_build_kernel.py`` builds in place.

The cdef below copies the declarations of ``kernel/include/roughgas.h`` that the binding uses.
In API mode cffi compiles a C file that includes the real header, so any drift between this
copy and the header (a field renamed, moved or retyped, a changed prototype) is a compile error,
not silent memory corruption.
"""
from __future__ import annotations

import hashlib
import os
import pathlib

from cffi import FFI

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent.parent

CDEF = r"""
#define RG_MAX_PARTICLES ...
#define RG_MAX_SEED ...
static const double RG_MAX_BOX;
static const double RG_MIN_Q;
static const double RG_MAX_Q;
static const double RG_MAX_COHESION;
static const double RG_MAX_T_C;
static const double RG_MAX_EQUILIBRATION;
enum {
    RG_OK = 0, RG_PARTIAL = 1, RG_ERR_PARAM = -1, RG_ERR_NOMEM = -2, RG_ERR_ARG = -3,
    RG_ERR_BUFFER = -4, RG_ERR_STATE = -5, RG_ERR_NUMERIC = -6
};
enum { RG_STOP_TARGET = 0, RG_STOP_EVENTS = 1, RG_STOP_COLLISIONS = 2 };
enum { RG_TC_SMOOTH = 0, RG_TC_ROUGH = 1 };
enum { RG_METHOD_EDMD = 0, RG_METHOD_DSMC = 1 };

typedef struct rg_budget {
    uint64_t max_events;
    uint64_t max_collisions;
    uint64_t events;
    uint64_t collisions;
    int stop;
} rg_budget;
enum { RG_BRANCH_STICKING = 0, RG_BRANCH_SLIDING = 1, RG_BRANCH_FLOORED = 2 };

typedef struct rg_params {
    uint32_t n_particles;
    double volume_fraction;
    double q;
    double eps;
    double mu;
    double beta0;
    double beta_min;
    double cohesion;
    double t_c;
    int tc_mode;
    double equilibration;
    uint64_t seed;
    int method;
} rg_params;

typedef struct rg_observables {
    double tau;
    double T;
    double R;
    double collisions_per_particle;
    uint64_t collisions;
    uint64_t events;
    uint64_t sliding;
    uint64_t sticking;
    uint64_t floored;
    uint64_t tc_elastic;
    double max_overlap;
} rg_observables;

typedef struct rg_info {
    uint32_t n_particles;
    double box_length;
    double nu;
    double contact_g;
    uint32_t cells_per_edge;
    size_t bytes;
} rg_info;

typedef struct rg_collision {
    double gamma;
    double beta;
    int branch;
} rg_collision;

typedef struct rg_sim rg_sim;

void rg_params_default(rg_params *params);
int rg_params_check(const rg_params *params, char *msg, size_t msg_len);
int rg_volume_fraction_range(uint32_t n_particles, double *min, double *max);
int rg_create(rg_sim **sim, const rg_params *params);
void rg_free(rg_sim *sim);
int rg_equilibrate(rg_sim *sim, rg_budget *budget);
int rg_run_until(rg_sim *sim, double tau, rg_budget *budget);
int rg_observe(const rg_sim *sim, rg_observables *out);
int rg_get_info(const rg_sim *sim, rg_info *out);
int rg_get_state(const rg_sim *sim, double *positions, double *velocities, double *angular,
                 size_t len);
int rg_collide(const rg_params *params, const double n[3], double v1[3], double v2[3],
               double w1[3], double w2[3], rg_collision *info, char *msg, size_t msg_len);
const char *rg_strerror(int code);
const char *rg_errmsg(const rg_sim *sim);
const char *rg_version(void);
const char *roughgas_service_build_id(void);   /* defined in the set_source text below */
"""


def kernel_paths() -> tuple[pathlib.Path, pathlib.Path]:
    """(folder of libroughgas.a, folder of roughgas.h), or SystemExit with what is missing."""
    env = os.environ.get("ROUGHGAS_KERNEL_DIR")
    lib_dir = pathlib.Path(env).resolve() if env else REPO / "build"
    candidates = []
    if os.environ.get("ROUGHGAS_KERNEL_INCLUDE"):
        candidates.append(pathlib.Path(os.environ["ROUGHGAS_KERNEL_INCLUDE"]).resolve())
    if env:
        candidates.append(lib_dir / "include")
    candidates.append(REPO / "kernel" / "include")
    inc_dir = next((c for c in candidates if (c / "roughgas.h").is_file()), None)
    archive = lib_dir / "libroughgas.a"
    if not archive.is_file() or inc_dir is None:
        raise SystemExit(
            f"roughgas kernel not found: need {archive} and roughgas.h in one of "
            f"{[str(c) for c in candidates]}; run `make kernel` in the repository first or set "
            "ROUGHGAS_KERNEL_DIR (and ROUGHGAS_KERNEL_INCLUDE)"
        )
    return lib_dir, inc_dir


def build_id(lib_dir: pathlib.Path, inc_dir: pathlib.Path) -> str:
    """SHA-256 (first 16 hex digits) of the archive and header linked in: tells builds of the
    same RG_VERSION_STRING apart (shown by /health and in every job's summary)."""
    h = hashlib.sha256()
    for f in (lib_dir / "libroughgas.a", inc_dir / "roughgas.h"):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def make_builder() -> FFI:
    lib_dir, inc_dir = kernel_paths()
    ffi = FFI()
    ffi.cdef(CDEF)
    source = ('#include "roughgas.h"\n'
              "static const char *roughgas_service_build_id(void) "
              f'{{ return "{build_id(lib_dir, inc_dir)}"; }}\n')
    ffi.set_source(
        "roughgas_service._kernel",
        source,
        include_dirs=[str(inc_dir)],
        # the archive itself as an object file: its code is linked into the extension
        extra_objects=[str(lib_dir / "libroughgas.a")],
        libraries=["gsl", "gslcblas", "m"],
        extra_compile_args=["-O2"],
    )
    return ffi


ffibuilder = make_builder()

if __name__ == "__main__":
    # build in place: roughgas_service/_kernel.*.so beside this file
    os.chdir(HERE.parent)
    ffibuilder.compile(verbose=True)
