/*
 * sim_helpers.h -- what the simulation tests (test_engine.c, test_dsmc.c) share: a created and
 * equilibrated handle, copies of the state, conservation of energy and momentum, the constant-beta
 * ratio R/T, determinism and chunking, the t_c rule switched off, two runs on two threads.  Include after
 * harness.h.
 */
#ifndef RG_SIM_HELPERS_H
#define RG_SIM_HELPERS_H

#include <pthread.h>

#include "roughgas.h"

/* A created and equilibrated simulation, or NULL. */
static inline rg_sim *make(const rg_params *p)
{
    rg_sim *s = NULL;
    int rc = rg_create(&s, p);
    if (rc == RG_OK)
        rc = rg_equilibrate(s, NULL);
    if (rc != RG_OK) {
        fprintf(stderr, "  rg_create, rg_equilibrate: %s: %s\n", rg_strerror(rc), rg_errmsg(s));
        rg_free(s);
        return NULL;
    }
    return s;
}

/*
 * Kinetic energy sum (m/2) v^2 + (I/2) w^2 with m = a = 1, I = q/4, and |total momentum|, of the
 * len doubles of velocities v and angular velocities w.
 */
static inline void energy_momentum(const double *v, const double *w, size_t len, double q,
                                   double *energy, double *momentum)
{
    double e = 0.0, p[3] = {0.0, 0.0, 0.0};
    for (size_t k = 0; k < len; k++) {
        e += 0.5 * v[k] * v[k] + 0.125 * q * w[k] * w[k];
        p[k % 3] += v[k];
    }
    *energy = e;
    *momentum = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
}

/*
 * The ratio R/T that constant tangential restitution (mu = inf) settles at, k = X + sqrt(X^2 + 1)
 * with eq. (asymratioMARTINx)
 *   X = q/(2 eta^2) ((1 - eps^2)/4 + eta^2 (1 - q^2)/q^2 - eta (1 - q)/q),  eta = q(1+beta0)/(2(1+q)).
 */
static inline double constant_beta_ratio(double q, double eps, double beta0)
{
    double eta = q * (1.0 + beta0) / (2.0 * (1.0 + q));
    double X = q / (2.0 * eta * eta) *
               ((1.0 - eps * eps) / 4.0 + eta * eta * (1.0 - q * q) / (q * q) - eta * (1.0 - q) / q);
    return X + sqrt(X * X + 1.0);
}

/*
 * The mean of R/T of a run with p (mu = inf) at tau = 10^from, 10^(from + step), ... 10^to; every
 * collision not made elastic by the t_c rule sticks.  NAN when the run fails.
 */
static inline double mean_ratio(const rg_params *p, double from, double to, double step)
{
    rg_sim *s = make(p);
    CHECK(s != NULL);
    if (s == NULL)
        return NAN;
    double sum = 0.0;
    int count = 0;
    for (double e = from; e <= to + 1e-9; e += step) {
        CHECK(rg_run_until(s, pow(10.0, e), NULL) == RG_OK);
        rg_observables o;
        CHECK(rg_observe(s, &o) == RG_OK);
        sum += o.R / o.T;
        count++;
        CHECK(o.sticking == o.collisions - o.tc_elastic);
    }
    rg_free(s);
    return sum / count;
}

/* A copy of the state: positions (NULL unless asked for), velocities, angular velocities. */
typedef struct state {
    double *x, *v, *w;
    size_t len; /* doubles in each, 3 N; 0 when the copy failed */
} state;

static inline state grab(const rg_sim *s, int with_positions)
{
    state st = {NULL, NULL, NULL, 0};
    rg_info info;
    if (rg_get_info(s, &info) != RG_OK)
        return st;
    size_t len = 3 * (size_t)info.n_particles;
    st.x = with_positions ? malloc(len * sizeof(double)) : NULL;
    st.v = malloc(len * sizeof(double));
    st.w = malloc(len * sizeof(double));
    if ((st.x != NULL || !with_positions) && st.v != NULL && st.w != NULL &&
        rg_get_state(s, st.x, st.v, st.w, len) == RG_OK)
        st.len = len;
    return st;
}

static inline void drop(state *st)
{
    free(st->x);
    free(st->v);
    free(st->w);
}

/*
 * 1 when a and b hold bit-identical velocities and angular velocities, and positions when
 * with_positions.
 */
static inline int same_state(const rg_sim *a, const rg_sim *b, int with_positions)
{
    state sa = grab(a, with_positions), sb = grab(b, with_positions);
    size_t bytes = sa.len * sizeof(double);
    int same = sa.len > 0 && sa.len == sb.len && memcmp(sa.v, sb.v, bytes) == 0 &&
               memcmp(sa.w, sb.w, bytes) == 0 &&
               (!with_positions || memcmp(sa.x, sb.x, bytes) == 0);
    drop(&sa);
    drop(&sb);
    return same;
}

/* the observables of s, tau = -1 when they cannot be had */
static inline rg_observables observed(const rg_sim *s)
{
    rg_observables o = {.tau = -1.0};
    CHECK(rg_observe(s, &o) == RG_OK);
    return o;
}

/* the same counters, temperatures and time */
static inline int same_observables(const rg_observables *a, const rg_observables *b)
{
    return a->collisions == b->collisions && a->events == b->events && a->T == b->T &&
           a->R == b->R && a->tau == b->tau && a->sliding == b->sliding &&
           a->sticking == b->sticking && a->floored == b->floored &&
           a->tc_elastic == b->tc_elastic;
}

/*
 * Determinism and chunking: the same parameters and seed give bit-identical states; running to
 * 3.7, again to 3.7 (a no-op), to 20 and to tau2, or to tau2 in chunks of 97 collisions or of
 * 1000 events, gives exactly the state and the counters of running straight to tau2; the counters
 * by branch add up to the collisions; another seed gives another state.
 */
static inline void check_chunking(rg_params p, double tau2, int with_positions)
{
    rg_sim *a = make(&p), *b = make(&p), *c = make(&p), *e = make(&p);
    CHECK(a != NULL && b != NULL && c != NULL && e != NULL);
    if (a != NULL && b != NULL && c != NULL && e != NULL) {
        CHECK(rg_run_until(a, tau2, NULL) == RG_OK);
        CHECK(rg_run_until(b, 3.7, NULL) == RG_OK);
        CHECK(rg_run_until(b, 3.7, NULL) == RG_OK);
        CHECK(rg_run_until(b, 20.0, NULL) == RG_OK);
        CHECK(rg_run_until(b, tau2, NULL) == RG_OK);
        rg_budget collisions = {.max_collisions = 97}, events = {.max_events = 1000};
        int rc, chunks = 0, event_chunks = 0;
        while ((rc = rg_run_until(c, tau2, &collisions)) == RG_PARTIAL)
            chunks++;
        CHECK(rc == RG_OK && chunks > 3);
        while ((rc = rg_run_until(e, tau2, &events)) == RG_PARTIAL)
            event_chunks++;
        CHECK(rc == RG_OK && event_chunks > 3);
        CHECK(same_state(a, b, with_positions));
        CHECK(same_state(a, c, with_positions));
        CHECK(same_state(a, e, with_positions));
        rg_observables oa = observed(a), ob = observed(b), oc = observed(c), oe = observed(e);
        CHECK(same_observables(&oa, &ob) && same_observables(&oa, &oc) &&
              same_observables(&oa, &oe));
        CHECK(oa.sliding + oa.sticking + oa.floored + oa.tc_elastic == oa.collisions);
        p.seed += 1;
        rg_sim *d = make(&p);
        CHECK(d != NULL);
        if (d != NULL) {
            CHECK(rg_run_until(d, tau2, NULL) == RG_OK);
            CHECK(observed(d).T != oa.T);
            rg_free(d);
        }
    }
    rg_free(a);
    rg_free(b);
    rg_free(c);
    rg_free(e);
}

/* With t_c = 0 the t_c rule is off: a run to tau = 20 makes collisions, none of them elastic by it. */
static inline void check_tc_off(rg_params p)
{
    p.t_c = 0.0;
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s != NULL) {
        CHECK(rg_run_until(s, 20.0, NULL) == RG_OK);
        rg_observables o;
        CHECK(rg_observe(s, &o) == RG_OK);
        CHECK(o.tc_elastic == 0 && o.collisions > 0);
        rg_free(s);
    }
}

/*
 * Elastic collisions (eps = 1 with beta = -1 or +1) conserve the kinetic energy, and every
 * collision the momentum (eq. Deltas): over `collisions` collisions of a run with p they hold to
 * rounding, 1e-10 relative energy (and T + R = 1) and 1e-12 of sum |v| for the momentum.
 * Returns the observables at the end for the caller's own checks.
 */
static inline rg_observables check_conservation(const rg_params *p, uint64_t collisions)
{
    rg_observables o = {.tau = -1.0};
    rg_sim *s = make(p);
    CHECK(s != NULL);
    if (s == NULL)
        return o;
    state a = grab(s, 0);
    double e0, p0;
    energy_momentum(a.v, a.w, a.len, p->q, &e0, &p0);
    CHECK(rg_run_until(s, 1e300, &(rg_budget){.max_collisions = collisions}) == RG_PARTIAL);
    o = observed(s);
    CHECK(o.collisions == collisions);
    state b = grab(s, 0);
    double e1, p1;
    energy_momentum(b.v, b.w, b.len, p->q, &e1, &p1);
    double scale = sqrt(2.0 * e0 * p->n_particles); /* sum |v| scale */
    printf("  conservation (eps %g, mu %g, beta0 %g): energy %.3g, momentum %.3g after %llu "
           "collisions\n", p->eps, p->mu, p->beta0, e1 / e0 - 1.0, p1 / scale,
           (unsigned long long)collisions);
    CHECK_CLOSE(e1 / e0, 1.0, 1e-10);
    CHECK(p0 / scale < 1e-12);
    CHECK(p1 / scale < 1e-12);
    CHECK_CLOSE(o.T + o.R, 1.0, 1e-10);
    drop(&a);
    drop(&b);
    rg_free(s);
    return o;
}

/* One run to tau = 30 and what it ends with. */
typedef struct job {
    rg_params p;
    double T, R;
    uint64_t collisions;
    int rc;
} job;

static inline void *run_job(void *arg)
{
    job *j = arg;
    rg_sim *s = make(&j->p);
    j->rc = s != NULL ? rg_run_until(s, 30.0, NULL) : RG_ERR_STATE;
    rg_observables o;
    if (j->rc == RG_OK && rg_observe(s, &o) == RG_OK) {
        j->T = o.T;
        j->R = o.R;
        j->collisions = o.collisions;
    }
    rg_free(s);
    return NULL;
}

/* Two runs on two threads at once give exactly what each gives alone: no shared mutable state. */
static inline void check_threads(const rg_params params[2])
{
    job jobs[2], alone[2];
    for (int k = 0; k < 2; k++) {
        jobs[k] = (job){.p = params[k]};
        alone[k] = jobs[k];
    }
    pthread_t th[2];
    for (int k = 0; k < 2; k++)
        CHECK(pthread_create(&th[k], NULL, run_job, &jobs[k]) == 0);
    for (int k = 0; k < 2; k++)
        pthread_join(th[k], NULL);
    for (int k = 0; k < 2; k++) {
        run_job(&alone[k]);
        CHECK(jobs[k].rc == RG_OK && alone[k].rc == RG_OK);
        CHECK(jobs[k].T == alone[k].T && jobs[k].R == alone[k].R &&
              jobs[k].collisions == alone[k].collisions);
    }
}

#endif /* RG_SIM_HELPERS_H */
