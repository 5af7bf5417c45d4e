/*
 * sim.c -- the handle: create and free, run, observables, snapshots, error text.
 */
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "internal.h"

int rg_fail(rg_sim *sim, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(sim->msg, sizeof sim->msg, fmt, ap);
    va_end(ap);
    return code;
}

const char *rg_strerror(int code)
{
    switch (code) {
    case RG_OK: return "ok";
    case RG_PARTIAL: return "stopped at the budget";
    case RG_ERR_PARAM: return "invalid parameter";
    case RG_ERR_NOMEM: return "out of memory";
    case RG_ERR_ARG: return "invalid argument";
    case RG_ERR_BUFFER: return "buffer too short";
    case RG_ERR_STATE: return "call refused in the handle's state";
    case RG_ERR_NUMERIC: return "numerical consistency check failed";
    default: return "unknown error code";
    }
}

const char *rg_version(void) { return RG_VERSION_STRING; }

const char *rg_errmsg(const rg_sim *sim)
{
    return sim == NULL ? "no handle (allocation of the handle failed)" : sim->msg;
}

void rg_free(rg_sim *sim)
{
    if (sim == NULL)
        return;
    free(sim->p);
    free(sim->pred);
    rg_dsmc_free(sim->dsmc);
    rg_cells_free(&sim->cells);
    rg_queue_free(&sim->queue);
    free(sim);
}

/*
 * Where the velocities and angular velocities live: particle i's at v[i * stride] and
 * w[i * stride] (both methods keep them in 64-byte records).
 */
static size_t vectors(const rg_sim *s, const double **v, const double **w)
{
    if (s->dsmc != NULL) {
        *v = s->dsmc->p[0].v;
        *w = s->dsmc->p[0].w;
        return sizeof(rg_dsmc_particle) / sizeof(double);
    }
    *v = s->p[0].v;
    *w = s->pred[0].w;
    return sizeof(rg_particle) / sizeof(double); /* == sizeof(rg_prediction) / sizeof(double) */
}

/* sum over particles of |x_i|^2, particle i's vector at x[i * stride] */
static double sum_squares(const double *x, size_t stride, uint32_t n)
{
    double sum = 0.0;
    for (uint32_t i = 0; i < n; i++, x += stride)
        sum += x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
    return sum;
}

/* Translational temperature T_tr = sum m v^2 / (3 N) (m = 1). */
static double translational(const rg_sim *s)
{
    const double *v, *w;
    size_t stride = vectors(s, &v, &w);
    return sum_squares(v, stride, s->n) / (3.0 * (double)s->n);
}

/* Rotational temperature T_rot = sum I w^2 / (3 N), I = q m a^2 / 4. */
static double rotational(const rg_sim *s)
{
    const double *v, *w;
    size_t stride = vectors(s, &v, &w);
    return 0.25 * s->params.q * sum_squares(w, stride, s->n) / (3.0 * (double)s->n);
}

/* Heap memory a handle of n particles on an m^3 cell grid holds (rg_get_info's bytes). */
static size_t handle_bytes(int method, uint32_t n, uint32_t m)
{
    if (method == RG_METHOD_DSMC)
        return sizeof(rg_sim) + rg_dsmc_bytes(n);
    return sizeof(rg_sim) + ((size_t)n + 1) * sizeof(rg_particle) + (size_t)n * sizeof(rg_prediction) +
           rg_cells_bytes(m) + rg_queue_bytes(n);
}

/* Heap memory creating that handle takes: the handle plus the preparation's lattice indices. */
static double bytes_needed(const rg_params *p)
{
    uint32_t n = p->n_particles;
    if (p->method == RG_METHOD_DSMC)
        return (double)handle_bytes(p->method, n, 0);
    uint32_t m = rg_cells_per_edge(n, rg_box_length(n, p->volume_fraction));
    double k = (double)rg_lattice_side(n);
    return (double)handle_bytes(p->method, n, m) +
           (k * k * k + (double)n) * (double)sizeof(uint32_t);
}

/*
 * N too large for this machine: refuse it up front, because with memory overcommit a huge
 * allocation may succeed and the process be killed later when the memory is touched.
 */
static int check_memory(rg_sim *s, const rg_params *p)
{
    long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || page <= 0)
        return RG_OK;
    double physical = (double)pages * (double)page;
    double need = bytes_needed(p);
    if (need <= 0.9 * physical)
        return RG_OK;
    double n_max = floor(0.9 * physical / (need / (double)p->n_particles));
    return rg_fail(s, RG_ERR_PARAM,
                   "n_particles: must be in [2, about %.0f] on this machine, got %u; %u particles "
                   "need %.3g GiB, more than 90 %% of its %.3g GiB",
                   n_max, p->n_particles, p->n_particles, need / 1073741824.0,
                   physical / 1073741824.0);
}

static int allocate(rg_sim *s)
{
    if (s->params.method == RG_METHOD_DSMC)
        return rg_dsmc_create(s);
    const size_t n = s->n;
    /* both per-particle records are one cache line each, so align them to one; p[n] is the
       cell lists' sentinel, which links to itself so that a list walk may read its link */
    s->p = rg_alloc_array((n + 1) * sizeof *s->p);
    s->pred = rg_alloc_array(n * sizeof *s->pred);
    if (s->p == NULL || s->pred == NULL)
        return RG_ERR_NOMEM;
    memset(&s->p[n], 0, sizeof s->p[n]);
    s->p[n].next = s->n;
    if (rg_cells_init(&s->cells, s->n, rg_box_length(s->n, s->params.volume_fraction)) != RG_OK)
        return RG_ERR_NOMEM;
    if (rg_queue_init(&s->queue, s->n) != RG_OK)
        return RG_ERR_NOMEM;
    return RG_OK;
}

/*
 * The random generator is assembled by hand from GSL's public struct instead of gsl_rng_alloc,
 * whose allocation failure would reach GSL's default error handler and abort the caller's process.
 */
int rg_create(rg_sim **out, const rg_params *params)
{
    if (out == NULL)
        return RG_ERR_ARG;
    rg_sim *s = calloc(1, sizeof *s);
    *out = s;
    if (s == NULL)
        return RG_ERR_NOMEM;
    s->status = RG_ERR_STATE;
    gsl_rng rng = {gsl_rng_mt19937, NULL};
    int rc;
    if (params == NULL) {
        rc = rg_fail(s, RG_ERR_ARG, "params: NULL");
        goto out;
    }
    rc = rg_params_check(params, s->msg, sizeof s->msg);
    if (rc != RG_OK)
        goto out;
    rc = check_memory(s, params);
    if (rc != RG_OK)
        goto out;
    s->params = *params;
    s->n = params->n_particles;
    rc = allocate(s);
    if (rc != RG_OK) {
        rc = rg_fail(s, rc, "n_particles: no memory for %u particles (%.3g GiB)", s->n,
                     bytes_needed(params) / 1073741824.0);
        goto out;
    }
    rng.state = malloc(gsl_rng_mt19937->size);
    if (rng.state == NULL) {
        rc = rg_fail(s, RG_ERR_NOMEM, "no memory for the random generator");
        goto out;
    }
    gsl_rng_set(&rng, (unsigned long)params->seed);

    const rg_params *p = params;
    s->rule = rg_rule_of(p);
    s->rule_elastic = rg_rule_smooth_elastic(p->q);
    s->rule_tc = p->tc_mode == RG_TC_ROUGH ? rg_rule_rough_elastic(p->q) : s->rule_elastic;
    s->contact_g = rg_contact_g(p->volume_fraction);
    double number_density = 6.0 * p->volume_fraction / RG_PI;
    s->nu = 16.0 / 3.0 * sqrt(RG_PI) * number_density * s->contact_g;

    if (s->dsmc != NULL) {
        /* Maxwell velocities at T_tr = 1, R = 0 are already the stationary state of the smooth
           elastic equilibration, so rg_equilibrate has nothing to do (docs/DSMC.md) */
        rg_dsmc_init_state(s, &rng);
    } else {
        rc = rg_init_state(s, &rng);
        if (rc != RG_OK)
            goto out;
        /* ready for rg_equilibrate: smooth elastic spheres, no t_c rule */
        s->active = &s->rule_elastic;
        s->t_c = 0.0;
        rg_engine_start(s);
        s->equilibration_collisions = (uint64_t)ceil(p->equilibration * (double)s->n / 2.0);
    }
    s->equilibrating = 1;
    s->status = RG_OK;
    s->msg[0] = '\0';
out:
    free(rng.state);
    if (rc != RG_OK)
        s->status = rc;
    return rc;
}

/* The end of equilibration: switch the requested collision rule on and start the clock at tau = 0. */
static void start_clock(rg_sim *s)
{
    s->active = &s->rule;
    s->t_zero = s->now;
    s->tau = 0.0;
    s->t_tr0 = translational(s);
    s->tau_per_t = s->nu * sqrt(s->t_tr0);
    s->t_c = s->params.t_c / s->tau_per_t;
    s->collisions = s->events = s->sliding = s->sticking = s->floored = s->tc_elastic = 0;
    if (s->dsmc != NULL)
        rg_dsmc_start(s);
    s->equilibrating = 0;
}

/*
 * Run the event loop to t_stop within max_collisions (0: no limit) and *budget (NULL: none);
 * fill the budget's outputs and *stop.
 */
static int run_budgeted(rg_sim *s, double t_stop, uint64_t max_collisions, rg_budget *budget,
                        int *stop)
{
    uint64_t events = s->events, collisions = s->collisions;
    uint64_t max_events = budget != NULL ? budget->max_events : 0;
    if (budget != NULL && budget->max_collisions > 0 &&
        (max_collisions == 0 || budget->max_collisions < max_collisions))
        max_collisions = budget->max_collisions;
    int rc = s->dsmc != NULL ? rg_dsmc_run(s, t_stop, max_events, max_collisions, stop)
                             : rg_engine_run(s, t_stop, max_events, max_collisions, stop);
    if (budget != NULL) {
        budget->events = s->events - events;
        budget->collisions = s->collisions - collisions;
        budget->stop = rc == RG_OK ? *stop : RG_STOP_TARGET;
    }
    return rc;
}

/* The outputs of a budget before a call has done anything. */
static void budget_clear(rg_budget *budget)
{
    if (budget != NULL) {
        budget->events = budget->collisions = 0;
        budget->stop = RG_STOP_TARGET;
    }
}

int rg_equilibrate(rg_sim *s, rg_budget *budget)
{
    budget_clear(budget);
    if (s == NULL)
        return RG_ERR_ARG;
    if (s->status != RG_OK)
        return RG_ERR_STATE;
    if (!s->equilibrating)
        return RG_OK;
    uint64_t left = s->equilibration_collisions - s->collisions;
    if (left > 0) {
        int stop;
        int rc = run_budgeted(s, INFINITY, left, budget, &stop);
        if (rc != RG_OK)
            return rc;
        /* done when the collisions are made, or when no event is left (stop = target) */
        if (s->collisions < s->equilibration_collisions && stop != RG_STOP_TARGET)
            return RG_PARTIAL;
        if (budget != NULL)
            budget->stop = RG_STOP_TARGET;
    }
    start_clock(s);
    return RG_OK;
}

int rg_run_until(rg_sim *s, double tau, rg_budget *budget)
{
    budget_clear(budget);
    if (s == NULL)
        return RG_ERR_ARG;
    if (s->status != RG_OK)
        return RG_ERR_STATE;
    if (s->equilibrating)
        return rg_fail(s, RG_ERR_STATE, "equilibration is not finished: call rg_equilibrate until "
                       "it returns RG_OK");
    if (!(isfinite(tau) && tau >= s->tau))
        return rg_fail(s, RG_ERR_ARG, "tau: must be finite and >= the current tau %.17g, got %.17g",
                       s->tau, tau);
    double t_stop = s->t_zero + tau / s->tau_per_t;
    if (t_stop < s->now) /* tau == now_tau up to the rounding of the conversion */
        t_stop = s->now;
    int stop;
    int rc = run_budgeted(s, t_stop, 0, budget, &stop);
    if (rc != RG_OK)
        return rc;
    int partial = stop != RG_STOP_TARGET;
    /* the clock reads the tau asked for, not its round trip through simulation time, so that
       asking for the same tau again is a no-op */
    double reached = (s->now - s->t_zero) * s->tau_per_t;
    s->tau = partial ? fmax(s->tau, fmin(reached, tau)) : tau;
    return partial ? RG_PARTIAL : RG_OK;
}

int rg_observe(const rg_sim *s, rg_observables *out)
{
    if (s == NULL || out == NULL)
        return RG_ERR_ARG;
    if (s->status != RG_OK || s->equilibrating)
        return RG_ERR_STATE;
    out->tau = s->tau;
    out->T = translational(s) / s->t_tr0;
    out->R = rotational(s) / s->t_tr0;
    out->collisions = s->collisions;
    out->collisions_per_particle = 2.0 * (double)s->collisions / (double)s->n;
    out->events = s->events;
    out->sliding = s->sliding;
    out->sticking = s->sticking;
    out->floored = s->floored;
    out->tc_elastic = s->tc_elastic;
    out->max_overlap = s->max_overlap;
    return RG_OK;
}

int rg_get_info(const rg_sim *s, rg_info *out)
{
    if (s == NULL || out == NULL)
        return RG_ERR_ARG;
    if (s->status != RG_OK)
        return RG_ERR_STATE;
    out->n_particles = s->n;
    out->box_length = s->dsmc != NULL ? rg_box_length(s->n, s->params.volume_fraction)
                                      : s->cells.box;
    out->nu = s->nu;
    out->contact_g = s->contact_g;
    out->cells_per_edge = s->cells.m;
    out->bytes = handle_bytes(s->params.method, s->n, s->cells.m);
    return RG_OK;
}

int rg_get_state(const rg_sim *s, double *positions, double *velocities, double *angular,
                 size_t len)
{
    if (s == NULL)
        return RG_ERR_ARG;
    if (s->status != RG_OK)
        return RG_ERR_STATE;
    if (positions != NULL && s->dsmc != NULL)
        /* the detail text is the one field of a handle that a const call may write */
        return rg_fail((rg_sim *)s, RG_ERR_ARG,
                       "positions: the DSMC method has no positions; pass NULL");
    if (len < 3 * (size_t)s->n)
        return RG_ERR_BUFFER;
    const double box = s->cells.box;
    const double *v, *w;
    size_t stride = vectors(s, &v, &w);
    for (uint32_t i = 0; i < s->n; i++, v += stride, w += stride) {
        for (int d = 0; d < 3; d++) {
            size_t k = 3 * (size_t)i + (size_t)d;
            if (positions != NULL) {
                const rg_particle *p = &s->p[i];
                double x = fmod(p->x[d] + p->v[d] * (s->now - p->t), box);
                if (x < 0.0)
                    x += box;
                positions[k] = x < box ? x : 0.0;
            }
            if (velocities != NULL)
                velocities[k] = v[d];
            if (angular != NULL)
                angular[k] = w[d];
        }
    }
    return RG_OK;
}
