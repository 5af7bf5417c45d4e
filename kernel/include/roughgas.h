/*
 * roughgas.h -- the public C API of libroughgas, an event-driven simulation kernel for the free
 * cooling of inelastic rough spheres with Coulomb friction (Walton's collision model), after
 * Herbst, Huthmann and Zippelius (2000), "Dynamics of inelastically colliding spheres with Coulomb
 * friction: relaxation of translational and rotational energy".
 *
 * Units.  The sphere diameter a = 1, the mass m = 1 and the initial translational temperature
 * T_tr(0) = 1 (the velocity unit is sqrt(T_tr(0)/m)).  Reported times are the paper's reduced time
 * tau = nu sqrt(T_tr(0)) t with nu = (16/3) sqrt(pi/m) a^2 n g(a), n = N/V, and the Carnahan-Starling
 * contact value g(a) = (1 - phi/2)/(1 - phi)^3.  Reported temperatures are T = T_tr/T_tr(0) and
 * R = T_rot/T_tr(0), where (3/2) T_tr and (3/2) T_rot are the translational and rotational kinetic
 * energies per particle.  The volume fraction is phi = (pi/6) a^3 N/V (the paper's formula is
 * misprinted; see shared/paper/NOTES.md).
 *
 * Threads.  The library has no global or static mutable state.  Distinct handles may be used from
 * distinct threads at the same time; one handle must not be used from two threads at once.
 *
 * Life cycle (after msprime's alloc/initialise/run).  rg_create validates the parameters, allocates
 * and places the spheres; rg_equilibrate, called until it returns RG_OK, runs the smooth elastic
 * equilibration in budgeted steps and then starts the clock at tau = 0; rg_run_until, also in
 * budgeted steps, advances the clock.  rg_free releases the handle at any point.
 *
 * Errors.  Functions return RG_OK (0) or a negative RG_ERR_* code; rg_strerror() names the code and
 * rg_errmsg() returns the detail text of the last error on a handle (for parameter errors it names
 * the field and its allowed range).  Every call that can fail is marked RG_NODISCARD.
 */
#ifndef ROUGHGAS_H
#define ROUGHGAS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RG_VERSION_MAJOR 0
#define RG_VERSION_MINOR 3
#define RG_VERSION_PATCH 0
#define RG_VERSION_STRING "0.3.0"

/* RG_NODISCARD: the compiler warns when the result of a call that can fail is ignored. */
#if defined(__cplusplus) && __cplusplus >= 201703L
#define RG_NODISCARD [[nodiscard]]
#elif !defined(__cplusplus) && defined(__STDC_VERSION__) && __STDC_VERSION__ >= 202311L
#define RG_NODISCARD [[nodiscard]]
#elif defined(__GNUC__) || defined(__clang__)
#define RG_NODISCARD __attribute__((warn_unused_result))
#elif defined(_MSC_VER) && defined(_Check_return_) /* <sal.h> */
#define RG_NODISCARD _Check_return_
#else
#define RG_NODISCARD
#endif

/* Return codes.  RG_PARTIAL is not an error: a budgeted call stopped at its budget (rg_budget). */
enum {
    RG_OK = 0,
    RG_PARTIAL = 1,
    RG_ERR_PARAM = -1,   /* a parameter is out of range; the detail text names it        */
    RG_ERR_NOMEM = -2,   /* memory could not be allocated                                  */
    RG_ERR_ARG = -3,     /* a function argument is invalid (NULL handle, tau in the past)  */
    RG_ERR_BUFFER = -4,  /* a caller buffer is too short                                   */
    RG_ERR_STATE = -5,   /* the handle's state refuses the call: its creation failed, or
                            its equilibration is not finished                              */
    RG_ERR_NUMERIC = -6  /* an internal consistency check failed (overlap beyond 1e-9 a)   */
};

/* Why a budgeted call (rg_equilibrate, rg_run_until) returned: rg_budget.stop. */
enum {
    RG_STOP_TARGET = 0,     /* its target was reached (RG_OK)                               */
    RG_STOP_EVENTS = 1,     /* max_events events were processed (RG_PARTIAL)                */
    RG_STOP_COLLISIONS = 2  /* max_collisions collisions were processed (RG_PARTIAL)        */
};

/*
 * The budget of one call of rg_equilibrate or rg_run_until, and what the call used of it.
 *   in   max_events      at most this many events: every event counts (collisions, cell
 *                        crossings, stale predictions), so the call's duration is bounded by
 *                        about max_events times the cost of one event; 0 = no limit
 *   in   max_collisions  at most this many collisions; 0 = no limit
 *   out  events          events the call processed
 *   out  collisions      collisions the call processed
 *   out  stop            RG_STOP_*: why the call returned (RG_STOP_TARGET on errors)
 * A call stops between two events, never inside one, so cutting a run into budgeted calls never
 * changes its trajectory.
 */
typedef struct rg_budget {
    uint64_t max_events;
    uint64_t max_collisions;
    uint64_t events;
    uint64_t collisions;
    int stop;
} rg_budget;

/* How a collision that falls under the t_c rule is made elastic (see rg_params.t_c). */
enum { RG_TC_SMOOTH = 0, RG_TC_ROUGH = 1 };

/*
 * The simulation method (rg_params.method).
 *   RG_METHOD_EDMD  event-driven molecular dynamics of N spheres in a periodic box (the default).
 *   RG_METHOD_DSMC  direct simulation Monte Carlo of the homogeneous Boltzmann-Enskog equation:
 *                   N particles carry velocities and angular velocities only, pairs collide at
 *                   the Enskog rate (relative normal speed times g(a) of the volume fraction)
 *                   with the same collision rule; no positions, no spatial correlations.  See
 *                   docs/DSMC.md.
 */
enum { RG_METHOD_EDMD = 0, RG_METHOD_DSMC = 1 };

/* The fixed bounds of the parameter ranges below. */
#define RG_MAX_PARTICLES 268435456u /* indices are 32-bit                                */
#define RG_MAX_BOX 2048.0           /* largest box edge L, units of a                    */
#define RG_MIN_Q 1e-3
#define RG_MAX_Q (2.0 / 3.0)        /* a thin spherical shell                            */
#define RG_MAX_COHESION 1e6
#define RG_MAX_T_C 1e6
#define RG_MAX_EQUILIBRATION 1e6
#define RG_MAX_SEED 4294967295u     /* mt19937 is seeded with 32 bits                    */

/* The volume fractions of the DSMC method: every value the event-driven method allows for some N,
   [phi_min(2), pi/6] (it has no box; phi enters only through g(a) and nu, see rg_params). */
#define RG_DSMC_PHI_MIN (3.14159265358979323846 / (3.0 * RG_MAX_BOX * RG_MAX_BOX * RG_MAX_BOX))
#define RG_DSMC_PHI_MAX (3.14159265358979323846 / 6.0)

/*
 * Simulation parameters.  Fill with rg_params_default() and change what you need.  Every value
 * in these ranges gives finite numbers throughout (no overflow, no NaN); rg_params_check refuses
 * every other value, NaN and infinities included (but mu = inf).
 *
 *   n_particles      N, number of spheres, [2, RG_MAX_PARTICLES = 2^28] (and what the
 *                    machine's memory holds: rg_create)                                  (3250)
 *   volume_fraction  phi = (pi/6) N / V, [phi_min(N), phi_max(N)] (rg_volume_fraction_range):
 *                    phi_min = pi N / (6 RG_MAX_BOX^3), a box edge of at most 2048 a
 *                    (twice the largest cell grid, 1024 cells per side, the 10-bit packed
 *                    cell coordinates: a cell is never wider than 2 a where the grid is at
 *                    its limit; positions keep a round-off of 2^-41 a, far below the 1e-9 a
 *                    overlap tolerance; and a dilute gas's cell crossings per collision stay
 *                    bounded); phi_max the largest value for which the initial simple-cubic
 *                    lattice (the smallest with >= N sites) keeps the spheres apart and the
 *                    box edge is >= 3 a.  DSMC: [RG_DSMC_PHI_MIN, RG_DSMC_PHI_MAX] =
 *                    [1.2191e-10, pi/6] whatever N; it enters only through g(a) and nu    (0.101)
 *   q                4 I/(m a^2), [RG_MIN_Q = 0.001, RG_MAX_Q = 2/3]: 0.4 for a homogeneous
 *                    sphere, 2/3 for a thin shell, the most a sphere's mass can be spread
 *                    out; below 0.001 the rotational energy (of order q) is negligible and
 *                    the folded constants ((1 + q)/q) lose their meaning                 (0.4)
 *   eps              normal restitution, [0, 1]                                          (0.97)
 *   mu               Coulomb friction coefficient, [0, inf]; INFINITY = constant beta0; a
 *                    finite mu so large that the Coulomb slope overflows is that limit  (0.092)
 *   beta0            tangential restitution of sticking contacts, (-1, 1]               (0.44)
 *   beta_min         roughness floor, beta(gamma) >= beta_min, [-1, beta0]; -1 = off     (-1)
 *   cohesion         C = F0 a c^(-4/5)/m in units of velocity^(6/5), [0, RG_MAX_COHESION =
 *                    1e6]; 0 = off; see the cohesion-modified Coulomb law in collide.h
 *                    (paper section 4)                                                     (0)
 *   t_c              the t_c model against inelastic collapse, in units of tau,
 *                    [0, RG_MAX_T_C = 1e6]: a collision is elastic (eps = 1, beta = -1 or +1
 *                    by tc_mode) when either partner's previous collision is less than t_c
 *                    ago; 0 = off                                                       (1e-5)
 *   tc_mode          RG_TC_SMOOTH (beta = -1) or RG_TC_ROUGH (beta = +1)          (SMOOTH)
 *   equilibration    collisions per particle of smooth elastic equilibration before
 *                    tau = 0 (rg_equilibrate), [0, RG_MAX_EQUILIBRATION = 1e6]; DSMC ignores
 *                    it: its initial state, Maxwell velocities at T_tr = 1 exactly, is already
 *                    the stationary state of smooth elastic collisions                   (200)
 *   seed             seed of the GSL mt19937 generator, [0, RG_MAX_SEED = 2^32 - 1]
 *                    (GSL replaces 0 by its default seed 4357)                             (1)
 *   method           {RG_METHOD_EDMD, RG_METHOD_DSMC}                                    (EDMD)
 *
 * Parameter errors.  Every RG_ERR_PARAM detail text (rg_params_check's and rg_collide's msg,
 * rg_errmsg after rg_create) reads
 *     <field>: must be in <allowed>[ <qualification>], got <value>[; <reason>]
 * where <field> is the rg_params field and <allowed> its range given the other fields, an
 * interval "[a, b]", "(a, b]" or a set "{a, b}", e.g.
 *     volume_fraction: must be in [1.2191e-10, 0.0387849] for n_particles = 2, got 0.5; ...
 * Numbers in <allowed> are rounded inwards: each one shown is itself accepted.
 */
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

/* Observables at the handle's current time.  Counters count collisions since tau = 0. */
typedef struct rg_observables {
    double tau;                    /* reduced time reached                                 */
    double T;                      /* T_tr / T_tr(0)                                       */
    double R;                      /* T_rot / T_tr(0)                                      */
    double collisions_per_particle;/* 2 * collisions / N since tau = 0                     */
    uint64_t collisions;           /* collisions since tau = 0                             */
    uint64_t events;               /* all events since tau = 0 (collisions, cell crossings,
                                      stale predictions; DSMC: candidate pairs drawn,
                                      those of the next, pending collision included)       */
    uint64_t sliding;              /* collisions on the Coulomb branch beta = beta*        */
    uint64_t sticking;             /* collisions with beta = beta0                         */
    uint64_t floored;              /* collisions raised to beta_min (counted apart from
                                      sliding and sticking)                                */
    uint64_t tc_elastic;           /* collisions made elastic by the t_c rule              */
    double max_overlap;            /* largest overlap 1 - |r1 - r2| / a met at a collision
                                      since creation (0 if none), units of a               */
} rg_observables;

/* Fixed facts about a handle, set at creation. */
typedef struct rg_info {
    uint32_t n_particles;
    double box_length;       /* edge of the periodic cube, units of a (DSMC: the cube that
                                holds N spheres at the volume fraction; nothing is placed)    */
    double nu;               /* nu of the reduced time, tau = nu sqrt(T_tr(0)) t                 */
    double contact_g;        /* Carnahan-Starling g(a)                                           */
    uint32_t cells_per_edge; /* cell-list resolution (0 for DSMC: no cells)                      */
    size_t bytes;            /* heap memory held by the handle                                   */
} rg_info;

/* The outcome of one collision, from rg_collide(). */
typedef struct rg_collision {
    double gamma;  /* impact angle in [pi/2, pi]: cos(gamma) = n.g/|g|                           */
    double beta;   /* tangential restitution applied                                             */
    int branch;    /* RG_BRANCH_* below                                                          */
} rg_collision;

enum { RG_BRANCH_STICKING = 0, RG_BRANCH_SLIDING = 1, RG_BRANCH_FLOORED = 2 };

typedef struct rg_sim rg_sim;

/*
 * Fill *params with the defaults listed above (soda-lime glass, N = 3250, phi = 0.101).
 * params must not be NULL.
 */
void rg_params_default(rg_params *params);

/*
 * Check every field of *params.  Returns RG_OK, or RG_ERR_PARAM for the first invalid field with a
 * message naming the field and its allowed range written to msg (NUL-terminated, truncated to
 * msg_len bytes; msg may be NULL when msg_len is 0; the form is stated above the struct).
 * RG_ERR_ARG if params is NULL.
 */
RG_NODISCARD int rg_params_check(const rg_params *params, char *msg, size_t msg_len);

/*
 * The volume fractions allowed for n_particles, exactly as rg_params_check applies them to the
 * event-driven method: [*min, *max] = [phi_min(N), phi_max(N)] (see rg_params; the DSMC method's
 * range is [RG_DSMC_PHI_MIN, RG_DSMC_PHI_MAX] for every N).  Returns RG_OK, RG_ERR_PARAM when
 * n_particles is out of [2, RG_MAX_PARTICLES] (then *min and *max are NaN), RG_ERR_ARG (NULL).
 */
RG_NODISCARD int rg_volume_fraction_range(uint32_t n_particles, double *min, double *max);

/*
 * Create a simulation: validate params, allocate, place the spheres on the lattice and draw
 * Maxwell-Boltzmann velocities (zero total momentum, T_tr = 1 exactly, zero angular velocities).
 * The handle is then equilibrating: rg_equilibrate must return RG_OK before rg_run_until and
 * rg_observe accept it (rg_get_info and rg_get_state accept it at once).
 *
 * *sim receives a handle in every case but allocation failure of the handle itself (then *sim is
 * NULL and RG_ERR_NOMEM is returned).  On failure the handle holds the detail text (rg_errmsg) and
 * accepts only rg_errmsg and rg_free.  The caller owns the handle and releases it with rg_free.
 * Returns RG_OK, RG_ERR_PARAM, RG_ERR_NOMEM, RG_ERR_ARG (NULL arguments).
 */
RG_NODISCARD int rg_create(rg_sim **sim, const rg_params *params);

/* Release a handle and all it holds.  NULL-safe; valid after a failed rg_create. */
void rg_free(rg_sim *sim);

/*
 * Equilibrate: smooth elastic collisions (eps = 1, beta = -1, no t_c rule) until
 * ceil(params->equilibration N / 2) collisions have been made since rg_create, that is
 * params->equilibration collisions per particle.  Then switch the requested collision rule on and
 * start the clock at tau = 0 (T_tr(0) is measured there).
 *
 * budget (may be NULL: no limit) bounds this call (rg_budget); the equilibration goes on where
 * the previous call stopped, so any sequence of calls gives the bit-identical state.  Returns
 * RG_PARTIAL while the equilibration is not finished, RG_OK once it is (and at once, using
 * nothing, on an equilibrated handle), RG_ERR_ARG (NULL handle), RG_ERR_STATE (failed handle),
 * RG_ERR_NUMERIC.  DSMC: there is nothing to equilibrate (its Maxwell velocities at T_tr = 1 are
 * the stationary state of smooth elastic collisions), so the first call starts the clock and
 * returns RG_OK, using nothing.
 */
RG_NODISCARD int rg_equilibrate(rg_sim *sim, rg_budget *budget);

/*
 * Advance the simulation to reduced time tau, processing every event at or before it, and stop
 * exactly there (no particle state is touched at the stop, so running to tau1 and then to tau2 is
 * bit-identical to running straight to tau2).  budget (may be NULL: no limit) bounds the call
 * (rg_budget): when it is used up the call returns RG_PARTIAL with the clock at the last
 * processed event (tau in between); call again to go on.  With max_events > 0 the call returns
 * within that many events however cold or dilute the gas, even where the clock barely advances.
 * Returns RG_OK (tau reached), RG_PARTIAL, RG_ERR_ARG (tau NaN or before the current time),
 * RG_ERR_STATE (failed handle, or equilibration not finished: see rg_errmsg), RG_ERR_NUMERIC.
 */
RG_NODISCARD int rg_run_until(rg_sim *sim, double tau, rg_budget *budget);

/*
 * Copy the observables at the current time into *out.  O(N).  RG_OK, RG_ERR_ARG, RG_ERR_STATE
 * (failed handle, or equilibration not finished; the detail text is not updated by this call).
 */
RG_NODISCARD int rg_observe(const rg_sim *sim, rg_observables *out);

/* Copy the handle's fixed facts into *out.  RG_OK, RG_ERR_ARG, RG_ERR_STATE (failed handle). */
RG_NODISCARD int rg_get_info(const rg_sim *sim, rg_info *out);

/*
 * Copy the state at the current time into caller buffers of len doubles each, laid out
 * x0 y0 z0 x1 ... (3 N doubles).  Positions lie in [0, box_length), velocities are in units of
 * sqrt(T_tr(0)/m) and angular velocities in sqrt(T_tr(0)/m)/a (during equilibration T_tr(0) is
 * the preparation's, 1).  Any of the three pointers may be NULL to skip it.  The DSMC method has
 * no positions: positions must be NULL there (RG_ERR_ARG, detail text naming "positions").
 * Returns RG_OK, RG_ERR_BUFFER when len < 3 N, RG_ERR_ARG, RG_ERR_STATE (failed handle).
 */
RG_NODISCARD int rg_get_state(const rg_sim *sim, double *positions, double *velocities,
                              double *angular, size_t len);

/*
 * Apply Walton's collision rule (paper eqs. Deltas, betagamma, gamma0x, betax, with the roughness
 * floor and the cohesion law) to one pair: a pure function of its arguments.  n is the unit vector
 * from sphere 2 to sphere 1 (normalised here; it must not be zero); v1, v2, w1, w2 (3 doubles
 * each) are updated in place with the post-collisional velocities.  Only eps, mu, beta0,
 * beta_min, cohesion and q of params are used, and they are checked as in rg_params_check.  When
 * the pair is not approaching (n.g >= 0) the velocities are left unchanged and *info->gamma is
 * set to pi/2.  info may be NULL.  Returns RG_OK, RG_ERR_PARAM (msg as in rg_params_check),
 * RG_ERR_ARG (NULL or zero n).
 */
RG_NODISCARD int rg_collide(const rg_params *params, const double n[3], double v1[3],
                            double v2[3], double w1[3], double w2[3], rg_collision *info,
                            char *msg, size_t msg_len);

/* The static name of a return code, e.g. "invalid parameter".  Never NULL. */
const char *rg_strerror(int code);

/*
 * The detail text of the last error on sim ("" if none); owned by the handle, valid until the next
 * call on it.  NULL-safe (returns a static message for NULL).
 */
const char *rg_errmsg(const rg_sim *sim);

/* The library version, RG_VERSION_STRING of the build.  Never NULL. */
const char *rg_version(void);

#ifdef __cplusplus
}
#endif

#endif /* ROUGHGAS_H */
