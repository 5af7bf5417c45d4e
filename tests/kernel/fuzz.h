/*
 * fuzz.h -- one fuzz case of the kernel's public API, shared by the bounded random run of
 * test_fuzz.c (make test, make check) and the libFuzzer target fuzz_kernel.c (make fuzz-kernel).
 *
 * fuzz_one() reads parameters and a sequence of calls from its bytes: every rg_params field is
 * either an extreme value (0, -0, denormals, DBL_MIN, DBL_MAX, +-inf, NaN, 1e+-300, the edges of
 * the ranges of roughgas.h and the next double beyond them), raw bits, or a value from the
 * field's usual range.  It runs rg_params_check, rg_create, rg_equilibrate and rg_run_until with
 * random budgets and targets (tau NaN, inf, negative, 1e300 included), rg_observe, rg_get_state
 * and rg_collide, and aborts (a crash for libFuzzer, a failed test for test_fuzz) when a contract
 * of roughgas.h is broken:
 *   - rg_params_check and rg_create agree; an RG_ERR_PARAM text has the documented form
 *     "<field>: must be in <allowed>..." with a known field;
 *   - every budgeted call returns within its budget (events <= max_events, collisions <=
 *     max_collisions, stop consistent with the return code) and within fuzz_call_limit_s() of
 *     wall time (a hang detector); the return codes are the documented ones;
 *   - observables and state stay finite (T, R >= 0, positions in [0, L)) after every call;
 *   - rg_collide returns finite velocities for finite moderate inputs.
 * Under ASan and UBSan (make check, make fuzz-kernel) any memory error, leak or undefined
 * behaviour is a crash as well.
 */
#ifndef RG_FUZZ_H
#define RG_FUZZ_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "roughgas.h"

/* ---- reading the input -------------------------------------------------------------------- */
/*
 * The input's bytes, read front to back; the first one, `wild`, is the chance in 256 that a
 * value is drawn from the extremes rather than from its field's usual range (a low one lets the
 * case get past the parameter check and exercise the run).
 */
typedef struct fuzz_input {
    const uint8_t *p;
    size_t n;
    unsigned wild;
} fuzz_input;

/* The next `bytes` bytes as a little-endian integer (0 once the input is used up). */
static uint64_t fuzz_take(fuzz_input *in, int bytes)
{
    uint64_t v = 0;
    for (int i = 0; i < bytes && in->n > 0; i++, in->p++, in->n--)
        v |= (uint64_t)in->p[0] << (8 * i);
    return v;
}

static double fuzz_unit(fuzz_input *in) /* [0, 1] */
{
    return (double)fuzz_take(in, 4) / 4294967295.0;
}

/* 1 when the next value is to be wild (see fuzz_input). */
static int fuzz_wild(fuzz_input *in)
{
    return fuzz_take(in, 1) < in->wild;
}

/* A double: one in [lo, hi], or (wild) an extreme value, the field's own edges or the next
   doubles beyond them, or raw bits. */
static double fuzz_double(fuzz_input *in, const double *edges, size_t n_edges, double lo,
                          double hi)
{
    static const double extreme[] = {
        0.0,      -0.0,     5e-324, -5e-324,  DBL_MIN, DBL_MAX, -DBL_MAX, INFINITY,
        -INFINITY, NAN,     1e-300, 1e300,    1.0,     -1.0,    0.5,      1e-12,
        1e200,    1e308,    -1e-300, 4.9e-324, 1e-3,   2.0 / 3.0, 1e6,    0.101,
    };
    if (!fuzz_wild(in))
        return lo + (hi - lo) * fuzz_unit(in);
    unsigned kind = (unsigned)fuzz_take(in, 1);
    if (kind < 96)
        return extreme[kind % (sizeof extreme / sizeof extreme[0])];
    if (kind < 192 && n_edges > 0) {
        double e = edges[kind % n_edges];
        int side = (int)(kind % 3); /* the edge, or the next double on either side */
        return side == 0 ? e : nextafter(e, side == 1 ? -INFINITY : INFINITY);
    }
    uint64_t bits = fuzz_take(in, 8);
    double d;
    memcpy(&d, &bits, sizeof d);
    return d;
}

/* ---- checking ------------------------------------------------------------------------------ */
#define FUZZ_REQUIRE(cond, ...)                                                                  \
    do {                                                                                         \
        if (!(cond)) {                                                                           \
            fprintf(stderr, "fuzz: %s:%d: %s: ", __FILE__, __LINE__, #cond);                     \
            fprintf(stderr, __VA_ARGS__);                                                        \
            fputc('\n', stderr);                                                                 \
            abort();                                                                             \
        }                                                                                        \
    } while (0)

#define FUZZ_PARAMS_FMT                                                                          \
    "N=%u phi=%a q=%a eps=%a mu=%a beta0=%a beta_min=%a C=%a t_c=%a tc_mode=%d equil=%a "        \
    "seed=%llu method=%d"
#define FUZZ_PARAMS_ARGS(p)                                                                      \
    (p).n_particles, (p).volume_fraction, (p).q, (p).eps, (p).mu, (p).beta0, (p).beta_min,      \
        (p).cohesion, (p).t_c, (p).tc_mode, (p).equilibration, (unsigned long long)(p).seed,   \
        (p).method

/*
 * Wall time allowed to one call (RG_FUZZ_CALL_S, default 10 s): a hang detector.  A call is
 * bounded by its events, at most 20000 here; an event of a dense small box costs up to about
 * 7 us (the scan then covers much of the box), and ASan with UBSan make that some 20 times
 * slower on a loaded machine: 3 s measured for one call.
 */
static double fuzz_call_limit_s(void)
{
    const char *s = getenv("RG_FUZZ_CALL_S");
    return s != NULL ? atof(s) : 10.0;
}

static double fuzz_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* A parameter error text has the form of roughgas.h, naming a field of rg_params. */
static int fuzz_message_ok(const char *msg)
{
    static const char *fields[] = {"n_particles", "volume_fraction", "q", "eps", "mu",
                                   "beta0", "beta_min", "cohesion", "t_c", "tc_mode",
                                   "equilibration", "seed", "method"};
    for (size_t k = 0; k < sizeof fields / sizeof fields[0]; k++) {
        size_t n = strlen(fields[k]);
        if (strncmp(msg, fields[k], n) == 0 && strncmp(msg + n, ": must be in ", 13) == 0)
            return strchr("[({", msg[n + 13]) != NULL && strstr(msg, ", got ") != NULL;
    }
    return 0;
}

/* Counters of a fuzz run, for its summary line. */
typedef struct fuzz_stats {
    uint64_t cases, valid, created, equilibrated, calls, events, numeric;
    double slowest_s;
} fuzz_stats;

/* ---- the parameters ------------------------------------------------------------------------ */
static uint32_t fuzz_n(fuzz_input *in)
{
    static const uint32_t usual[] = {2, 3, 7, 8, 27, 28, 64, 100, 343, 500, 1000, 1001};
    static const uint32_t wild[] = {0, 1, RG_MAX_PARTICLES, RG_MAX_PARTICLES + 1u, UINT32_MAX};
    unsigned k = (unsigned)fuzz_take(in, 1);
    if (!fuzz_wild(in))
        return usual[k % (sizeof usual / sizeof usual[0])];
    return k < 128 ? wild[k % (sizeof wild / sizeof wild[0])] : (uint32_t)fuzz_take(in, 4);
}

static rg_params fuzz_params(fuzz_input *in)
{
    rg_params p;
    rg_params_default(&p);
    p.n_particles = fuzz_n(in);
    double lo = 1e-3, hi = 0.5;
    if (rg_volume_fraction_range(p.n_particles, &lo, &hi) != RG_OK) {
        lo = 1e-3;
        hi = 0.5;
    }
    const double phi_edges[] = {lo, hi};
    /* usual: log-uniform over the densest three decades (below, collisions are rare) */
    double u = fuzz_double(in, phi_edges, 2, -2.0, -1.0), usual_lo = fmax(lo, 1e-3 * hi);
    p.volume_fraction = u >= -2.0 && u <= -1.0 ? usual_lo * pow(hi / usual_lo, u + 2.0) : u;
    const double q_edges[] = {RG_MIN_Q, RG_MAX_Q, 0.4};
    p.q = fuzz_double(in, q_edges, 3, RG_MIN_Q, RG_MAX_Q);
    const double unit_edges[] = {0.0, 1.0};
    p.eps = fuzz_double(in, unit_edges, 2, 0.0, 1.0);
    const double mu_edges[] = {0.0, INFINITY, 1e305};
    p.mu = fuzz_double(in, mu_edges, 3, 0.0, 2.0);
    const double beta_edges[] = {-1.0, 1.0};
    p.beta0 = fuzz_double(in, beta_edges, 2, -0.999, 1.0);
    const double floor_edges[] = {-1.0, p.beta0};
    p.beta_min = fuzz_double(in, floor_edges, 2, -1.0, isfinite(p.beta0) ? p.beta0 : 1.0);
    const double coh_edges[] = {0.0, RG_MAX_COHESION};
    p.cohesion = fuzz_double(in, coh_edges, 2, 0.0, 2.0);
    const double tc_edges[] = {0.0, RG_MAX_T_C};
    p.t_c = fuzz_double(in, tc_edges, 2, 0.0, 1e-2);
    unsigned mode = (unsigned)fuzz_take(in, 1);
    p.tc_mode = fuzz_wild(in) ? (int)(mode % 5) - 1 : (int)(mode % 2); /* -1 .. 3, or 0, 1 */
    const double eq_edges[] = {0.0, RG_MAX_EQUILIBRATION};
    p.equilibration = fuzz_double(in, eq_edges, 2, 0.0, 2.0);
    p.seed = fuzz_wild(in) ? fuzz_take(in, 8) : fuzz_take(in, 2);
    unsigned method = (unsigned)fuzz_take(in, 1); /* a quarter DSMC; wild: -1 .. 2 */
    p.method = fuzz_wild(in) ? (int)(method % 4) - 1 : method % 4 == 0 ? RG_METHOD_DSMC
                                                                        : RG_METHOD_EDMD;
    return p;
}

/* ---- the calls ----------------------------------------------------------------------------- */
/* Observables and state of an equilibrated handle are finite. */
static void fuzz_check_state(rg_sim *s, const rg_params *p)
{
    rg_observables o;
    FUZZ_REQUIRE(rg_observe(s, &o) == RG_OK, FUZZ_PARAMS_FMT, FUZZ_PARAMS_ARGS(*p));
    FUZZ_REQUIRE(isfinite(o.tau) && o.tau >= 0.0 && isfinite(o.T) && o.T >= 0.0 &&
                     isfinite(o.R) && o.R >= 0.0 && o.max_overlap <= 1e-9 &&
                     o.sliding + o.sticking + o.floored + o.tc_elastic == o.collisions,
                 "tau %g T %g R %g: " FUZZ_PARAMS_FMT, o.tau, o.T, o.R, FUZZ_PARAMS_ARGS(*p));
    rg_info info;
    FUZZ_REQUIRE(rg_get_info(s, &info) == RG_OK, "info");
    size_t len = 3 * (size_t)p->n_particles;
    double *x = malloc(len * sizeof *x), *v = malloc(len * sizeof *v), *w = malloc(len * sizeof *w);
    FUZZ_REQUIRE(x != NULL && v != NULL && w != NULL, "no memory");
    if (p->method == RG_METHOD_DSMC) { /* no positions: refused; the loop below checks 0 */
        FUZZ_REQUIRE(rg_get_state(s, x, v, w, len) == RG_ERR_ARG, "DSMC positions");
        memset(x, 0, len * sizeof *x);
    }
    double *xs = p->method == RG_METHOD_DSMC ? NULL : x;
    FUZZ_REQUIRE(rg_get_state(s, xs, v, w, len - 1) == RG_ERR_BUFFER, "short buffer");
    FUZZ_REQUIRE(rg_get_state(s, xs, v, w, len) == RG_OK, "state");
    for (size_t i = 0; i < len; i++)
        FUZZ_REQUIRE(x[i] >= 0.0 && x[i] < info.box_length && isfinite(v[i]) && isfinite(w[i]),
                     "x %g v %g w %g (L %g): " FUZZ_PARAMS_FMT, x[i], v[i], w[i],
                     info.box_length, FUZZ_PARAMS_ARGS(*p));
    free(x);
    free(v);
    free(w);
}

/* A budget read from the input: up to 3000 events (20000 when wild), sometimes a collision
   limit too; the outputs hold garbage, which the call must overwrite. */
static rg_budget fuzz_budget(fuzz_input *in)
{
    uint64_t events = fuzz_take(in, 2);
    rg_budget b = {.max_events = 1 + events % (fuzz_wild(in) ? 20000 : 3000), .events = 7,
                   .collisions = 7, .stop = 9};
    if (fuzz_take(in, 1) < 64)
        b.max_collisions = fuzz_take(in, 1);
    return b;
}

/* One budgeted call (equilibrate when tau is NULL) within its budget and its time limit. */
static int fuzz_budgeted(rg_sim *s, const double *tau, fuzz_input *in, const rg_params *p,
                         fuzz_stats *st)
{
    rg_budget b = fuzz_budget(in);
    double t0 = fuzz_now();
    int rc = tau == NULL ? rg_equilibrate(s, &b) : rg_run_until(s, *tau, &b);
    double took = fuzz_now() - t0;
    st->calls++;
    st->events += b.events;
    st->slowest_s = took > st->slowest_s ? took : st->slowest_s;
    st->numeric += rc == RG_ERR_NUMERIC;
    FUZZ_REQUIRE(rc == RG_OK || rc == RG_PARTIAL || rc == RG_ERR_NUMERIC ||
                     (tau != NULL && rc == RG_ERR_ARG),
                 "rc %d (%s) tau %g: " FUZZ_PARAMS_FMT, rc, rg_errmsg(s), tau ? *tau : 0.0,
                 FUZZ_PARAMS_ARGS(*p));
    FUZZ_REQUIRE(b.events <= b.max_events && b.collisions <= b.events &&
                     (b.max_collisions == 0 || b.collisions <= b.max_collisions),
                 "used %llu events, %llu collisions of %llu, %llu", (unsigned long long)b.events,
                 (unsigned long long)b.collisions, (unsigned long long)b.max_events,
                 (unsigned long long)b.max_collisions);
    FUZZ_REQUIRE(rc == RG_PARTIAL ? b.stop == RG_STOP_EVENTS || b.stop == RG_STOP_COLLISIONS
                                  : b.stop == RG_STOP_TARGET,
                 "rc %d stop %d", rc, b.stop);
    FUZZ_REQUIRE(took < fuzz_call_limit_s(), "a call took %.3f s: " FUZZ_PARAMS_FMT, took,
                 FUZZ_PARAMS_ARGS(*p));
    return rc;
}

/* Equilibrate and run a created handle in a few budgeted calls, checking after each. */
static void fuzz_run(rg_sim *s, const rg_params *p, fuzz_input *in, fuzz_stats *st)
{
    double tau0 = 1.0;
    FUZZ_REQUIRE(rg_run_until(s, tau0, NULL) == RG_ERR_STATE, "run before equilibration");
    int rc = RG_PARTIAL;
    for (int k = 0; k < 6 && rc == RG_PARTIAL; k++)
        rc = fuzz_budgeted(s, NULL, in, p, st);
    if (rc != RG_OK) {
        FUZZ_REQUIRE(rc == RG_ERR_NUMERIC || rg_run_until(s, tau0, NULL) == RG_ERR_STATE,
                     "rc %d", rc);
        return;
    }
    st->equilibrated++;
    FUZZ_REQUIRE(fuzz_budgeted(s, NULL, in, p, st) == RG_OK, "equilibrate again");
    fuzz_check_state(s, p);
    const double tau_edges[] = {0.0, 1.0, 1e300};
    for (int k = 0; k < 6; k++) {
        rg_observables before;
        FUZZ_REQUIRE(rg_observe(s, &before) == RG_OK, "observe");
        double tau = fuzz_double(in, tau_edges, 3, before.tau, before.tau + 20.0);
        rc = fuzz_budgeted(s, &tau, in, p, st);
        if (rc == RG_ERR_NUMERIC)
            return;
        FUZZ_REQUIRE((rc == RG_ERR_ARG) == !(isfinite(tau) && tau >= before.tau),
                     "tau %g at tau %g: rc %d", tau, before.tau, rc);
        fuzz_check_state(s, p);
    }
}

/* rg_collide with the case's rule and vectors from the input. */
static void fuzz_collide(const rg_params *p, fuzz_input *in, int rule_ok)
{
    double v[15];
    int moderate = 1;
    for (int i = 0; i < 15; i++) {
        v[i] = fuzz_double(in, NULL, 0, -3.0, 3.0);
        moderate &= fabs(v[i]) <= 1e100;
    }
    rg_collision info;
    char msg[256];
    int rc = rg_collide(p, v, v + 3, v + 6, v + 9, v + 12, &info, msg, sizeof msg);
    FUZZ_REQUIRE(rc == RG_OK || rc == RG_ERR_PARAM || rc == RG_ERR_ARG, "collide rc %d", rc);
    FUZZ_REQUIRE(rc != RG_ERR_PARAM || fuzz_message_ok(msg), "collide message \"%s\"", msg);
    FUZZ_REQUIRE(!rule_ok || rc != RG_ERR_PARAM, "collide refused valid params: %s", msg);
    if (rc == RG_OK && moderate && fabs(v[0]) + fabs(v[1]) + fabs(v[2]) > 1e-100)
        for (int i = 3; i < 15; i++)
            FUZZ_REQUIRE(isfinite(v[i]), "collide gave %g: " FUZZ_PARAMS_FMT, v[i],
                         FUZZ_PARAMS_ARGS(*p));
}

/* Largest N a fuzz case creates (more would make each case slow, not more thorough). */
#define FUZZ_MAX_CREATE 1100u

static void fuzz_one(const uint8_t *data, size_t size, fuzz_stats *st)
{
    fuzz_input in = {data, size, 0};
    in.wild = (unsigned)fuzz_take(&in, 1);
    rg_params p = fuzz_params(&in);
    char msg[512];
    memset(msg, 'x', sizeof msg);
    int rc = rg_params_check(&p, msg, sizeof msg);
    st->cases++;
    FUZZ_REQUIRE(rc == RG_OK || rc == RG_ERR_PARAM, "check rc %d", rc);
    FUZZ_REQUIRE(memchr(msg, '\0', sizeof msg) != NULL, "message not terminated");
    FUZZ_REQUIRE(rc == RG_OK ? msg[0] == '\0' : fuzz_message_ok(msg), "message \"%s\"", msg);
    rg_params rule = p; /* rg_collide checks only the rule's fields */
    rule.n_particles = 64;
    rule.volume_fraction = 0.05;
    rule.t_c = rule.equilibration = 0.0;
    rule.tc_mode = RG_TC_SMOOTH;
    rule.seed = 1;
    fuzz_collide(&p, &in, rg_params_check(&rule, NULL, 0) == RG_OK);
    if (rc == RG_OK)
        st->valid++;
    if (rc == RG_OK && p.n_particles > FUZZ_MAX_CREATE)
        return;
    rg_sim *s = NULL;
    int rc_create = rg_create(&s, &p);
    FUZZ_REQUIRE(rc_create == rc || (rc == RG_OK && rc_create == RG_ERR_NOMEM),
                 "check %d, create %d (%s): " FUZZ_PARAMS_FMT, rc, rc_create, rg_errmsg(s),
                 FUZZ_PARAMS_ARGS(p));
    FUZZ_REQUIRE(s != NULL, "no handle");
    if (rc_create == RG_ERR_PARAM)
        FUZZ_REQUIRE(strcmp(rg_errmsg(s), msg) == 0, "create \"%s\", check \"%s\"",
                     rg_errmsg(s), msg);
    if (rc_create == RG_OK) {
        st->created++;
        fuzz_run(s, &p, &in, st);
    } else {
        rg_budget b = {.max_events = 10};
        FUZZ_REQUIRE(rg_equilibrate(s, &b) == RG_ERR_STATE && b.events == 0, "failed handle");
    }
    rg_free(s);
}

#endif /* RG_FUZZ_H */
