/*
 * test_params.c -- parameter defaults and validation, handle life cycle and argument errors of
 * the public API (kernel/include/roughgas.h).  Expected ranges come from the header's table and
 * NOTES.md (phi = (pi/6) a^3 N/V; the initial simple-cubic lattice with k = ceil(N^(1/3)) sites
 * per edge must keep the spheres apart, L/k >= a, and the box edge must be L >= 3 a).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <unistd.h>

#include "harness.h"
#include "roughgas.h"

#define PI 3.14159265358979323846

/* a range is stated: an interval or a bound, with a number */
static int states_range(const char *msg)
{
    return (strpbrk(msg, "[(") != NULL || strstr(msg, ">=") != NULL) &&
           strpbrk(msg, "0123456789") != NULL;
}

static void set_field(rg_params *p, const char *field, double value)
{
    if (!strcmp(field, "n_particles")) p->n_particles = (uint32_t)value;
    else if (!strcmp(field, "volume_fraction")) p->volume_fraction = value;
    else if (!strcmp(field, "q")) p->q = value;
    else if (!strcmp(field, "eps")) p->eps = value;
    else if (!strcmp(field, "mu")) p->mu = value;
    else if (!strcmp(field, "beta0")) p->beta0 = value;
    else if (!strcmp(field, "beta_min")) p->beta_min = value;
    else if (!strcmp(field, "cohesion")) p->cohesion = value;
    else if (!strcmp(field, "t_c")) p->t_c = value;
    else if (!strcmp(field, "tc_mode")) p->tc_mode = (int)value;
    else if (!strcmp(field, "equilibration")) p->equilibration = value;
    else if (!strcmp(field, "seed")) p->seed = (uint64_t)value;
    else {
        fprintf(stderr, "  set_field: unknown field %s\n", field);
        abort();
    }
}

static rg_params small_params(void)
{
    rg_params p;
    rg_params_default(&p);
    p.n_particles = 64;
    p.volume_fraction = 0.05;
    return p;
}

/* The documented defaults (roughgas.h), and they pass the check. */
static void test_defaults(void)
{
    rg_params p;
    memset(&p, 0xff, sizeof p);
    rg_params_default(&p);
    CHECK(p.n_particles == 3250);
    CHECK(p.volume_fraction == 0.101);
    CHECK(p.q == 0.4);
    CHECK(p.eps == 0.97);
    CHECK(p.mu == 0.092);
    CHECK(p.beta0 == 0.44);
    CHECK(p.beta_min == -1.0);
    CHECK(p.cohesion == 0.0);
    CHECK(p.t_c == 1e-5);
    CHECK(p.tc_mode == RG_TC_SMOOTH);
    CHECK(p.equilibration == 200.0);
    CHECK(p.seed == 1);
    char msg[256];
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_OK);
    CHECK(rg_params_check(&p, NULL, 0) == RG_OK);
    CHECK(rg_params_check(NULL, msg, sizeof msg) == RG_ERR_ARG);
}

/* Every call on handle s (a failed one, or NULL) answers `code`. */
static void every_call_refused(rg_sim *s, int code)
{
    rg_observables o;
    rg_info info;
    double buf[6];
    rg_budget budget = {.max_events = 10};
    CHECK(rg_equilibrate(s, NULL) == code);
    CHECK(rg_equilibrate(s, &budget) == code && budget.events == 0);
    CHECK(rg_run_until(s, 1.0, NULL) == code);
    CHECK(rg_observe(s, &o) == code);
    CHECK(rg_get_info(s, &info) == code);
    CHECK(rg_get_state(s, buf, NULL, NULL, 6) == code);
    CHECK(rg_get_state(s, buf, buf, buf, 6) == code);
}

/* A failed handle: the check's text from rg_errmsg, RG_ERR_STATE from everything, freeable. */
static void check_failed_create(const rg_params *p, int code, const char *msg, const char *what)
{
    rg_sim *s = NULL;
    int rc = rg_create(&s, p);
    if (rc != code || s == NULL) {
        fprintf(stderr, "  %s: rg_create gave %d (handle %p), expected %d\n", what, rc,
                (void *)s, code);
        harness_failures_in_test++;
        rg_free(s);
        return;
    }
    if (msg != NULL && strcmp(rg_errmsg(s), msg) != 0) {
        fprintf(stderr, "  %s: rg_errmsg \"%s\" != check's \"%s\"\n", what, rg_errmsg(s), msg);
        harness_failures_in_test++;
    }
    every_call_refused(s, RG_ERR_STATE);
    rg_free(s);
}

/*
 * Invalid values, one field at a time (the ranges of roughgas.h): RG_ERR_PARAM from
 * rg_params_check and from rg_create, with a message naming the field and stating its range.
 * phi_max(N) = (pi/6) N / max(k, 3)^3 with k^3 the smallest cube >= N:
 * N = 2: pi/81 = 0.038785; N = 28: 28 pi/384 = 0.22907; N = 1001: 1001 pi/7986 = 0.39379.
 */
static void test_invalid(void)
{
    const struct {
        const char *field;
        double value;
        uint32_t n; /* n_particles for the case, 0 = default */
    } bad[] = {
        {"n_particles", 0, 0},
        {"n_particles", 1, 0},
        {"n_particles", (double)RG_MAX_PARTICLES + 1.0, 0},
        {"volume_fraction", 0.0, 0},
        {"volume_fraction", -0.1, 0},
        {"volume_fraction", NAN, 0},
        {"volume_fraction", 0.6, 0},
        {"volume_fraction", INFINITY, 0},
        {"volume_fraction", PI / 81.0 * (1.0 + 1e-9), 2},
        {"volume_fraction", PI * 8.0 / 162.0 * (1.0 + 1e-9), 8},
        {"volume_fraction", 0.2291, 28},
        {"volume_fraction", 0.3938, 1001},
        {"q", 0.0, 0},
        {"q", 1.5, 0},
        {"q", 1.0, 0},
        {"q", 5e-324, 0},
        {"volume_fraction", 5e-324, 0},
        {"volume_fraction", 1e-12, 2},
        {"volume_fraction", 1e-300, RG_MAX_PARTICLES},
        {"cohesion", 1e300, 0},
        {"t_c", 1e300, 0},
        {"q", NAN, 0},
        {"q", -0.4, 0},
        {"eps", -0.1, 0},
        {"eps", 1.1, 0},
        {"eps", NAN, 0},
        {"mu", -1.0, 0},
        {"mu", NAN, 0},
        {"mu", -INFINITY, 0},
        {"beta0", -1.0, 0},
        {"beta0", 1.1, 0},
        {"beta0", NAN, 0},
        {"beta_min", -1.0 - 1e-12, 0},
        {"beta_min", 0.44 + 1e-12, 0}, /* > beta0 = 0.44 */
        {"beta_min", NAN, 0},
        {"cohesion", -1.0, 0},
        {"cohesion", NAN, 0},
        {"cohesion", INFINITY, 0},
        {"t_c", -1.0, 0},
        {"t_c", NAN, 0},
        {"t_c", INFINITY, 0},
        {"tc_mode", 2, 0},
        {"tc_mode", -1, 0},
        {"equilibration", -1.0, 0},
        {"equilibration", NAN, 0},
        {"equilibration", 2e6, 0},
        {"equilibration", INFINITY, 0},
        {"seed", 4294967296.0, 0}, /* mt19937 takes 32 bits: a larger seed would alias */
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        rg_params p;
        rg_params_default(&p);
        if (bad[k].n != 0)
            p.n_particles = bad[k].n;
        set_field(&p, bad[k].field, bad[k].value);
        char what[96], msg[512];
        snprintf(what, sizeof what, "%s = %.17g (N = %u)", bad[k].field, bad[k].value,
                 p.n_particles);
        memset(msg, 'x', sizeof msg);
        int rc = rg_params_check(&p, msg, sizeof msg);
        if (rc != RG_ERR_PARAM || memchr(msg, '\0', sizeof msg) == NULL ||
            !names_field(msg, bad[k].field) || !states_range(msg)) {
            fprintf(stderr, "  %s: rg_params_check gave %d, \"%.200s\"\n", what, rc, msg);
            harness_failures_in_test++;
            continue;
        }
        CHECK(rg_params_check(&p, NULL, 0) == RG_ERR_PARAM);
        char shortmsg[8];
        memset(shortmsg, 'x', sizeof shortmsg);
        CHECK(rg_params_check(&p, shortmsg, sizeof shortmsg) == RG_ERR_PARAM);
        CHECK(memchr(shortmsg, '\0', sizeof shortmsg) != NULL &&
              strncmp(shortmsg, msg, strlen(shortmsg)) == 0);
        if (bad[k].n == 2) /* the message states the limit pi/81 = 0.0387850 */
            CHECK(strstr(msg, "0.03878") != NULL);
        check_failed_create(&p, RG_ERR_PARAM, msg, what);
    }
}

/* The limits themselves and values just below them pass the check (phi_max as above; N = 1000:
 * k = 10, phi_max = pi/6 = 0.5236; the largest N with the default phi). */
static void test_valid_limits(void)
{
    const struct {
        uint32_t n;
        double phi;
    } ok[] = {
        {2, PI / 81.0 * (1.0 - 1e-12)}, {8, PI * 8.0 / 162.0 * (1.0 - 1e-12)},
        {28, 0.2290},                   {1000, 0.5235},
        {1001, 0.3937},                 {27, 0.5235},
        {RG_MAX_PARTICLES, 0.101},      {3250, 1e-6},
    };
    for (size_t k = 0; k < sizeof ok / sizeof ok[0]; k++) {
        rg_params p;
        rg_params_default(&p);
        p.n_particles = ok[k].n;
        p.volume_fraction = ok[k].phi;
        char msg[512] = "";
        int rc = rg_params_check(&p, msg, sizeof msg);
        if (rc != RG_OK) {
            fprintf(stderr, "  N = %u, phi = %.17g rejected: %s\n", ok[k].n, ok[k].phi, msg);
            harness_failures_in_test++;
        }
    }
}

/*
 * The allowed text of msg by the contract of roughgas.h ("<field>: must be in <allowed>...",
 * <allowed> an interval or a set) into out; 0 if msg does not follow it.
 */
static int allowed_of(const char *msg, const char *field, char out[64])
{
    size_t n = strlen(field);
    if (strncmp(msg, field, n) != 0 || strncmp(msg + n, ": must be in ", 13) != 0)
        return 0;
    const char *a = msg + n + 13, *b = strpbrk(a, "])}");
    if (strchr("[({", a[0]) == NULL || b == NULL || (size_t)(b - a + 1) >= 64)
        return 0;
    memcpy(out, a, (size_t)(b - a + 1));
    out[b - a + 1] = '\0';
    return 1;
}

/* value in field (on the defaults, N = n when n > 0): accepted (want_ok) or refused with the
   contract's message stating `allowed` (NULL: not compared). */
static void edge_case(const char *field, double value, uint32_t n, int want_ok,
                      const char *allowed)
{
    rg_params p;
    rg_params_default(&p);
    if (n > 0)
        p.n_particles = n;
    set_field(&p, field, value);
    double lo, hi; /* N = 2 needs a smaller phi than the default's */
    if (!strcmp(field, "n_particles") && rg_volume_fraction_range(p.n_particles, &lo, &hi) == 0)
        p.volume_fraction = fmin(p.volume_fraction, hi);
    char msg[512] = "", got[64] = "";
    int rc = rg_params_check(&p, msg, sizeof msg);
    int ok = want_ok ? rc == RG_OK
                     : rc == RG_ERR_PARAM && allowed_of(msg, field, got) &&
                           (allowed == NULL || strcmp(got, allowed) == 0) && strstr(msg, ", got ");
    if (!ok) {
        fprintf(stderr, "  %s = %.17g (N = %u): %s expected, got %d \"%s\"\n", field, value,
                p.n_particles, want_ok ? "accepted" : allowed, rc, msg);
        harness_failures_in_test++;
    }
}

/*
 * Each range of roughgas.h at its edges: the bound itself accepted, the next double beyond it
 * refused with a message in the contract's form naming the field and stating the range.
 */
static void test_range_edges(void)
{
    const struct {
        const char *field;
        double lo, hi;
        int lo_open;
        const char *allowed;
    } r[] = {
        {"q", RG_MIN_Q, RG_MAX_Q, 0, "[0.001, 2/3]"},
        {"eps", 0.0, 1.0, 0, "[0, 1]"},
        {"mu", 0.0, INFINITY, 0, "[0, inf]"},
        {"beta0", -1.0, 1.0, 1, "(-1, 1]"},
        {"beta_min", -1.0, 0.44, 0, "[-1, 0.44]"},
        {"cohesion", 0.0, RG_MAX_COHESION, 0, "[0, 1e6]"},
        {"t_c", 0.0, RG_MAX_T_C, 0, "[0, 1e6]"},
        {"equilibration", 0.0, RG_MAX_EQUILIBRATION, 0, "[0, 1e6]"},
    };
    for (size_t k = 0; k < sizeof r / sizeof r[0]; k++) {
        edge_case(r[k].field, r[k].lo, 0, !r[k].lo_open, r[k].allowed);
        edge_case(r[k].field, nextafter(r[k].lo, -INFINITY), 0, 0, r[k].allowed);
        if (r[k].lo_open)
            edge_case(r[k].field, nextafter(r[k].lo, INFINITY), 0, 1, NULL);
        edge_case(r[k].field, r[k].hi, 0, 1, NULL);
        if (isfinite(r[k].hi))
            edge_case(r[k].field, nextafter(r[k].hi, INFINITY), 0, 0, r[k].allowed);
        edge_case(r[k].field, NAN, 0, 0, r[k].allowed);
    }
    CHECK(RG_MAX_Q == 2.0 / 3.0 && RG_MIN_Q == 0.001);
    edge_case("n_particles", 2, 0, 1, NULL);
    edge_case("n_particles", 1, 0, 0, "[2, 268435456]");
    edge_case("n_particles", RG_MAX_PARTICLES, 0, 1, NULL);
    edge_case("n_particles", RG_MAX_PARTICLES + 1.0, 0, 0, "[2, 268435456]");
    edge_case("tc_mode", RG_TC_SMOOTH, 0, 1, NULL);
    edge_case("tc_mode", RG_TC_ROUGH, 0, 1, NULL);
    edge_case("tc_mode", 2, 0, 0, "{0, 1}");
    edge_case("seed", 0, 0, 1, NULL);
    edge_case("seed", RG_MAX_SEED, 0, 1, NULL);
    edge_case("seed", RG_MAX_SEED + 1.0, 0, 0, "[0, 4294967295]");

    /* volume_fraction in [pi N/(6 2048^3), phi_max(N)]; the numbers shown are accepted */
    const uint32_t ns[] = {2, 8, 27, 28, 3250, 1000000, RG_MAX_PARTICLES};
    for (size_t k = 0; k < sizeof ns / sizeof ns[0]; k++) {
        double lo = NAN, hi = NAN;
        CHECK(rg_volume_fraction_range(ns[k], &lo, &hi) == RG_OK);
        CHECK(lo == PI * ns[k] / (6.0 * 2048.0 * 2048.0 * 2048.0) && lo < hi && hi <= PI / 6.0);
        CHECK_CLOSE(cbrt(PI * ns[k] / (6.0 * lo)), RG_MAX_BOX, 1e-9);
        edge_case("volume_fraction", lo, ns[k], 1, NULL);
        edge_case("volume_fraction", hi, ns[k], 1, NULL);
        edge_case("volume_fraction", nextafter(lo, 0.0), ns[k], 0, NULL);
        edge_case("volume_fraction", nextafter(hi, 1.0), ns[k], 0, NULL);
        rg_params p;
        rg_params_default(&p);
        p.n_particles = ns[k];
        p.volume_fraction = 0.9;
        char msg[512], allowed[64];
        CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM);
        double a = NAN, b = NAN;
        CHECK(allowed_of(msg, "volume_fraction", allowed) &&
              sscanf(allowed, "[%lf, %lf]", &a, &b) == 2);
        CHECK(lo <= a && a <= lo * (1.0 + 1e-5) && b <= hi && b >= hi * (1.0 - 1e-5));
    }
    double lo, hi;
    CHECK(rg_volume_fraction_range(1, &lo, &hi) == RG_ERR_PARAM && isnan(lo) && isnan(hi));
    CHECK(rg_volume_fraction_range(RG_MAX_PARTICLES + 1u, &lo, &hi) == RG_ERR_PARAM);
    CHECK(rg_volume_fraction_range(2, NULL, &hi) == RG_ERR_ARG);
}

/*
 * The most extreme accepted values give finite numbers: the most dilute box (2048 a) and the
 * densest, the smallest q, the largest cohesion, the largest t_c, denormal eps and mu, each
 * created, equilibrated and run within an event budget: T and R finite, no NaN in the state.
 */
static void test_extremes_stay_finite(void)
{
    const struct {
        const char *field;
        double value;
    } ext[] = {{"q", RG_MIN_Q}, {"cohesion", RG_MAX_COHESION}, {"t_c", RG_MAX_T_C},
               {"eps", 5e-324}, {"mu", 5e-324}, {"mu", 1e308}, {"beta0", nextafter(-1.0, 0.0)},
               {"volume_fraction", -1.0}, {"volume_fraction", -2.0}};
    for (size_t k = 0; k < sizeof ext / sizeof ext[0]; k++) {
        rg_params p = small_params();
        p.equilibration = 5.0;
        double lo, hi;
        CHECK(rg_volume_fraction_range(p.n_particles, &lo, &hi) == RG_OK);
        if (ext[k].value == -1.0)
            p.volume_fraction = lo;
        else if (ext[k].value == -2.0)
            p.volume_fraction = hi;
        else
            set_field(&p, ext[k].field, ext[k].value);
        rg_sim *s = NULL;
        rg_budget budget = {.max_events = 100000};
        rg_observables o = {0};
        double x[192], v[192], w[192], sum = 0.0;
        int rc = rg_create(&s, &p);
        int rc_eq = rc == RG_OK ? rg_equilibrate(s, &budget) : rc;
        if (rc_eq == RG_PARTIAL) /* the dilute box equilibrates slowly: start from the lattice */
            p.equilibration = 0.0;
        if (rc_eq == RG_PARTIAL) {
            rg_free(s);
            rc = rg_create(&s, &p);
            rc_eq = rc == RG_OK ? rg_equilibrate(s, &budget) : rc;
        }
        int rc_run = rc_eq == RG_OK ? rg_run_until(s, 1.0, &budget) : rc_eq;
        int rc_obs = rc_run >= 0 ? rg_observe(s, &o) : rc_run;
        int rc_st = rc_obs == RG_OK ? rg_get_state(s, x, v, w, 192) : rc_obs;
        for (int i = 0; i < 192 && rc_st == RG_OK; i++)
            sum += x[i] + v[i] + w[i];
        if (rc_st != RG_OK || !isfinite(o.T) || !isfinite(o.R) || !isfinite(sum) ||
            !isfinite(o.tau)) {
            fprintf(stderr, "  %s = %g: create %d equilibrate %d run %d: T %g R %g state sum %g: "
                    "%s\n", ext[k].field, p.volume_fraction, rc, rc_eq, rc_run, o.T, o.R, sum,
                    rg_errmsg(s));
            harness_failures_in_test++;
        }
        rg_free(s);
    }
}

/* NULL arguments of rg_create; rg_free(NULL); rg_errmsg(NULL). */
static void test_null_arguments(void)
{
    rg_params p;
    rg_params_default(&p);
    CHECK(rg_create(NULL, &p) == RG_ERR_ARG);
    rg_sim *s = NULL;
    CHECK(rg_create(&s, NULL) == RG_ERR_ARG);
    rg_free(s);
    rg_free(NULL);
    CHECK(rg_errmsg(NULL) != NULL);
    every_call_refused(NULL, RG_ERR_ARG);
}

/* rg_strerror: non-empty, distinct names for every code; rg_version = RG_VERSION_STRING. */
static void test_strings(void)
{
    const int codes[] = {RG_OK,         RG_PARTIAL,   RG_ERR_PARAM, RG_ERR_NOMEM,
                         RG_ERR_ARG,    RG_ERR_BUFFER, RG_ERR_STATE, RG_ERR_NUMERIC};
    const size_t nc = sizeof codes / sizeof codes[0];
    for (size_t i = 0; i < nc; i++) {
        const char *a = rg_strerror(codes[i]);
        CHECK(a != NULL && a[0] != '\0');
        for (size_t j = 0; j < i; j++)
            CHECK(a != NULL && strcmp(a, rg_strerror(codes[j])) != 0);
    }
    CHECK(rg_strerror(12345) != NULL);
    CHECK(rg_version() != NULL && strcmp(rg_version(), RG_VERSION_STRING) == 0);
    char v[32];
    snprintf(v, sizeof v, "%d.%d.%d", RG_VERSION_MAJOR, RG_VERSION_MINOR, RG_VERSION_PATCH);
    CHECK(strcmp(v, RG_VERSION_STRING) == 0);
}

/*
 * Valid edge values, one at a time on N = 64, phi = 0.05: accepted by the check and by rg_create,
 * and the simulation runs to tau = 1 (RG_OK, clock at 1, finite temperatures, collisions).
 * Elastic cases conserve the energy: T + R = 1 (units of roughgas.h: (3/2)(T + R) is the kinetic
 * energy per particle over T_tr(0)); smooth elastic spheres (mu = 0) keep R = 0.
 */
static void test_valid_edges(void)
{
    const struct {
        const char *field;
        double value;
    } edge[] = {
        {"mu", INFINITY},  {"mu", 0.0},       {"eps", 0.0},          {"eps", 1.0},
        {"beta0", 1.0},    {"beta_min", 0.44}, {"beta_min", -1.0},    {"q", 2.0 / 3.0},
        {"t_c", 0.0},      {"equilibration", 0.0}, {"tc_mode", RG_TC_ROUGH},
        {"cohesion", 0.5}, {"beta0", -0.999},  {"q", 1e-3},           {"cohesion", 1e6},
        {"mu", 1e308},     {"eps", 5e-324},    {"mu", 5e-324},        {"t_c", 5e-324},
    };
    for (size_t k = 0; k < sizeof edge / sizeof edge[0] + 2; k++) {
        rg_params p = small_params();
        int elastic = 0;
        if (k < sizeof edge / sizeof edge[0]) {
            set_field(&p, edge[k].field, edge[k].value);
        } else if (k == sizeof edge / sizeof edge[0]) { /* smooth elastic */
            p.eps = 1.0;
            p.mu = 0.0;
            elastic = 1;
        } else { /* perfectly rough elastic */
            p.eps = 1.0;
            p.beta0 = 1.0;
            p.mu = INFINITY;
            elastic = 2;
        }
        char msg[512] = "";
        CHECK(rg_params_check(&p, msg, sizeof msg) == RG_OK);
        rg_sim *s = NULL;
        int rc = rg_create(&s, &p);
        if (rc == RG_OK)
            rc = rg_equilibrate(s, NULL);
        rg_observables o = {0};
        int rc_run = rc == RG_OK ? rg_run_until(s, 1.0, NULL) : rc;
        int rc_obs = rc == RG_OK ? rg_observe(s, &o) : rc;
        if (rc != RG_OK || rc_run != RG_OK || rc_obs != RG_OK || !(fabs(o.tau - 1.0) <= 1e-12) ||
            !(o.T > 0.0 && isfinite(o.T)) || !(o.R >= 0.0 && isfinite(o.R)) ||
            o.collisions == 0 || rg_errmsg(s)[0] != '\0') {
            fprintf(stderr,
                    "  case %zu: create %d run %d observe %d tau %.17g T %g R %g coll %llu: %s\n",
                    k, rc, rc_run, rc_obs, o.tau, o.T, o.R, (unsigned long long)o.collisions,
                    rg_errmsg(s));
            harness_failures_in_test++;
        }
        if (elastic)
            CHECK_CLOSE(o.T + o.R, 1.0, 1e-9);
        if (elastic == 1)
            CHECK(o.R == 0.0);
        rg_free(s);
    }
}

/*
 * rg_run_until: tau NaN, -inf or before the current time give RG_ERR_ARG and leave the handle
 * usable; the same tau is fine; a collision budget gives RG_PARTIAL after exactly that many
 * collisions.  rg_get_info follows roughgas.h: L = (pi N/(6 phi))^(1/3),
 * g(a) = (1 - phi/2)/(1 - phi)^3, nu = (16/3) sqrt(pi) n g(a) (a = m = 1).  rg_get_state needs
 * 3 N doubles (RG_ERR_BUFFER below), accepts NULL buffers, positions in [0, L).
 */
static void test_run_and_state(void)
{
    rg_params p = small_params();
    rg_sim *s = NULL;
    CHECK(rg_create(&s, &p) == RG_OK);
    if (s == NULL)
        return;
    CHECK(rg_equilibrate(s, NULL) == RG_OK);
    rg_observables o;
    CHECK(rg_run_until(s, 0.5, NULL) == RG_OK);
    CHECK(rg_run_until(s, 0.25, NULL) == RG_ERR_ARG);
    CHECK(rg_run_until(s, NAN, NULL) == RG_ERR_ARG);
    CHECK(rg_run_until(s, -INFINITY, NULL) == RG_ERR_ARG);
    CHECK(rg_observe(s, &o) == RG_OK);
    CHECK_CLOSE(o.tau, 0.5, 1e-12);
    CHECK(rg_observe(s, NULL) == RG_ERR_ARG);
    CHECK(rg_run_until(s, 1.0, NULL) == RG_OK);
    CHECK(rg_observe(s, &o) == RG_OK && o.collisions > 0);
    CHECK_CLOSE(o.tau, 1.0, 1e-12);
    uint64_t c0 = o.collisions;
    CHECK(rg_run_until(s, 1e3, &(rg_budget){.max_collisions = 10}) == RG_PARTIAL);
    CHECK(rg_observe(s, &o) == RG_OK && o.collisions == c0 + 10 && o.tau >= 1.0 && o.tau < 1e3);

    rg_info info;
    CHECK(rg_get_info(s, &info) == RG_OK);
    CHECK(rg_get_info(s, NULL) == RG_ERR_ARG);
    double phi = p.volume_fraction, n = 6.0 * phi / PI; /* number density, a = 1 */
    double g = (1.0 - phi / 2.0) / pow(1.0 - phi, 3.0);
    CHECK(info.n_particles == 64);
    CHECK_CLOSE(info.box_length, cbrt(PI * 64.0 / (6.0 * phi)), 1e-12);
    CHECK_CLOSE(info.contact_g, g, 1e-12);
    CHECK_CLOSE(info.nu, 16.0 / 3.0 * sqrt(PI) * n * g, 1e-12);
    CHECK(info.cells_per_edge >= 3 && info.bytes > 0);

    double x[192], v[192], w[192];
    CHECK(rg_get_state(s, x, v, w, 191) == RG_ERR_BUFFER);
    CHECK(rg_get_state(s, x, NULL, NULL, 0) == RG_ERR_BUFFER);
    CHECK(rg_get_state(s, x, v, w, 192) == RG_OK);
    CHECK(rg_get_state(s, NULL, v, NULL, 192) == RG_OK);
    CHECK(rg_get_state(s, NULL, NULL, NULL, 192) == RG_OK);
    int inside = 1;
    double e = 0.0;
    for (int i = 0; i < 192; i++) {
        inside &= x[i] >= 0.0 && x[i] < info.box_length;
        e += v[i] * v[i] + 0.25 * p.q * w[i] * w[i];
    }
    CHECK(inside);
    CHECK_CLOSE(e / 192.0, o.T + o.R, 1e-12); /* T + R = sum (v^2 + I w^2) / (3 N) */
    /* still usable after the errors */
    CHECK(rg_run_until(s, o.tau + 0.5, NULL) == RG_OK);
    rg_free(s);
}

/*
 * rg_run_until stops exactly at the requested tau (roughgas.h), so the clock then reads that tau
 * and asking for the same tau again is not "before the current time": RG_OK, not RG_ERR_ARG.
 * With the default equilibration (simulation clock far from 0 at tau = 0) and without it.
 */
static void test_same_tau_again(void)
{
    for (int e = 0; e < 2; e++) {
        rg_params p = small_params();
        p.equilibration = e == 0 ? 200.0 : 0.0;
        rg_sim *s = NULL;
        CHECK(rg_create(&s, &p) == RG_OK);
        if (s == NULL)
            return;
        CHECK(rg_equilibrate(s, NULL) == RG_OK);
        const double taus[] = {0.5, 0.7, 1.0, 1.3};
        for (int k = 0; k < 4; k++) {
            rg_observables o = {0};
            int rc1 = rg_run_until(s, taus[k], NULL);
            int rco = rg_observe(s, &o);
            int rc2 = rg_run_until(s, taus[k], NULL);
            if (rc1 != RG_OK || rco != RG_OK || rc2 != RG_OK) {
                fprintf(stderr, "  equilibration %g: run to %g: %d, clock reads %.17g, same tau "
                        "again: %d (%s)\n", p.equilibration, taus[k], rc1, o.tau, rc2,
                        rg_errmsg(s));
                harness_failures_in_test++;
            }
        }
        rg_free(s);
    }
}

/*
 * The life cycle (roughgas.h): after rg_create the handle is equilibrating; rg_run_until refuses it
 * with RG_ERR_STATE and a detail text naming rg_equilibrate, rg_observe refuses it, rg_get_info
 * and rg_get_state accept it.  rg_equilibrate with an event budget returns RG_PARTIAL, having
 * used no more than the budget and reporting RG_STOP_EVENTS, until the equilibration's
 * ceil(equilibration N / 2) collisions are made; then RG_OK (RG_STOP_TARGET), the clock at
 * tau = 0, and again RG_OK at once, using nothing.  A collision budget stops it the same way.
 * With equilibration = 0 the first call finishes at once.
 */
static void test_lifecycle(void)
{
    rg_params p = small_params();
    p.equilibration = 10.0; /* 320 collisions at N = 64 */
    rg_sim *s = NULL;
    CHECK(rg_create(&s, &p) == RG_OK);
    if (s == NULL)
        return;
    rg_observables o;
    rg_info info;
    double x[192];
    CHECK(rg_run_until(s, 1.0, NULL) == RG_ERR_STATE);
    CHECK(strstr(rg_errmsg(s), "rg_equilibrate") != NULL);
    CHECK(rg_observe(s, &o) == RG_ERR_STATE);
    CHECK(rg_get_info(s, &info) == RG_OK && info.n_particles == 64);
    CHECK(rg_get_state(s, x, NULL, NULL, 192) == RG_OK);
    uint64_t events = 0, collisions = 0;
    int rc, partial = 0;
    rg_budget budget = {.max_events = 50};
    while ((rc = rg_equilibrate(s, &budget)) == RG_PARTIAL) {
        CHECK(budget.events == 50 && budget.stop == RG_STOP_EVENTS);
        events += budget.events;
        collisions += budget.collisions;
        partial++;
    }
    CHECK(rc == RG_OK && budget.stop == RG_STOP_TARGET && budget.events <= 50);
    collisions += budget.collisions;
    CHECK(partial > 3 && collisions == 320);
    CHECK(rg_observe(s, &o) == RG_OK && o.tau == 0.0 && o.collisions == 0 && o.T == 1.0);
    budget = (rg_budget){.max_events = 50, .events = 7, .collisions = 7, .stop = 7};
    CHECK(rg_equilibrate(s, &budget) == RG_OK);
    CHECK(budget.events == 0 && budget.collisions == 0 && budget.stop == RG_STOP_TARGET);
    CHECK(rg_run_until(s, 1.0, NULL) == RG_OK);
    rg_free(s);

    CHECK(rg_create(&s, &p) == RG_OK);
    budget = (rg_budget){.max_collisions = 100};
    CHECK(rg_equilibrate(s, &budget) == RG_PARTIAL);
    CHECK(budget.collisions == 100 && budget.stop == RG_STOP_COLLISIONS);
    CHECK(rg_equilibrate(s, NULL) == RG_OK);
    rg_free(s);

    p.equilibration = 0.0;
    CHECK(rg_create(&s, &p) == RG_OK);
    CHECK(rg_run_until(s, 1.0, NULL) == RG_ERR_STATE);
    budget = (rg_budget){.max_events = 1};
    CHECK(rg_equilibrate(s, &budget) == RG_OK && budget.events == 0);
    CHECK(rg_run_until(s, 1.0, NULL) == RG_OK);
    rg_free(s);
}

/*
 * N too large for the machine's memory is refused up front with a message naming n_particles and
 * the largest N that fits (the largest N the API allows needs about 45 GiB at phi = 0.1).
 */
static void test_too_large_for_memory(void)
{
    double physical = (double)sysconf(_SC_PHYS_PAGES) * (double)sysconf(_SC_PAGESIZE);
    if (!(physical > 0.0 && physical < 40.0 * 1073741824.0)) {
        printf("  skipped: this machine has %.3g GiB\n", physical / 1073741824.0);
        return;
    }
    rg_params p;
    rg_params_default(&p);
    p.n_particles = RG_MAX_PARTICLES;
    p.volume_fraction = 0.1;
    p.equilibration = 0.0;
    rg_sim *s = NULL;
    CHECK(rg_create(&s, &p) == RG_ERR_PARAM);
    CHECK(names_field(rg_errmsg(s), "n_particles"));
    CHECK(strstr(rg_errmsg(s), "must be in [2, about") != NULL);
    rg_free(s);
}

int main(void)
{
    RUN(test_defaults);
    RUN(test_invalid);
    RUN(test_valid_limits);
    RUN(test_range_edges);
    RUN(test_extremes_stay_finite);
    RUN(test_null_arguments);
    RUN(test_strings);
    RUN(test_valid_edges);
    RUN(test_run_and_state);
    RUN(test_same_tau_again);
    RUN(test_lifecycle);
    RUN(test_too_large_for_memory);
    DONE();
}
