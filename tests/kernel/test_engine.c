/*
 * test_engine.c -- the event engine: conservation laws, no overlaps, Enskog's collision frequency,
 * Haff's law, deep cooling, the constant-beta asymptotic ratio, determinism, chunking and thread
 * safety.
 * RG_TEST_QUICK=1 (make check) shortens the long runs; RG_VALIDATE=1 (make validate) lengthens
 * them and adds seeds.
 */
#include <float.h>
#include <time.h>

#include "harness.h"
#include "internal.h" /* the calendar's bucket width, for the deep-cooling test */

#include "sim_helpers.h"

#define PI 3.14159265358979323846

static rg_params base(uint32_t n, double phi, uint64_t seed)
{
    rg_params p;
    rg_params_default(&p);
    p.n_particles = n;
    p.volume_fraction = phi;
    p.seed = seed;
    return p;
}

/*
 * Elastic smooth spheres (eps = 1, mu = 0) conserve the kinetic energy and the momentum in every
 * collision (eq. Deltas with eta = 0): 10^6 collisions keep them to 1e-10 and 1e-12 relative.
 * Elastic perfectly rough spheres (eps = 1, beta0 = 1, mu = inf) conserve the total energy
 * (check_conservation).  No overlap.
 */
static void conservation_case(double eps, double mu, double beta0, uint64_t collisions)
{
    rg_params p = base(1000, 0.1, 7);
    p.eps = eps;
    p.mu = mu;
    p.beta0 = beta0;
    p.equilibration = 10.0;
    rg_observables o = check_conservation(&p, collisions);
    CHECK(o.max_overlap < 1e-9);
}

static void test_conservation_smooth(void)
{
    conservation_case(1.0, 0.0, 0.5, harness_quick() ? 100000 : 1000000);
}

static void test_conservation_rough(void)
{
    conservation_case(1.0, INFINITY, 1.0, harness_quick() ? 50000 : 300000);
}

/* All pairs (minimum image) at distance >= a (1 - 1e-9): no pair ever overlaps beyond 1e-9 a. */
static double min_distance(const state *st, double box)
{
    double dmin = INFINITY;
    size_t n = st->len / 3;
    for (size_t i = 0; i < n; i++) {
        for (size_t j = i + 1; j < n; j++) {
            double r2 = 0.0;
            for (int d = 0; d < 3; d++) {
                double x = st->x[3 * i + (size_t)d] - st->x[3 * j + (size_t)d];
                x -= box * rint(x / box);
                r2 += x * x;
            }
            dmin = fmin(dmin, sqrt(r2));
        }
    }
    return dmin;
}

static void overlap_case(uint32_t n, double phi, double eps, double mu, double tau_max)
{
    rg_params p = base(n, phi, 3);
    p.eps = eps;
    p.mu = mu;
    p.beta0 = 0.5;
    p.equilibration = 20.0;
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    rg_info info;
    CHECK(rg_get_info(s, &info) == RG_OK);
    double worst = INFINITY;
    for (double tau = 0.0; tau <= tau_max; tau = tau * 1.37 + 0.013) {
        CHECK(rg_run_until(s, tau, NULL) == RG_OK);
        state st = grab(s, 1);
        CHECK(st.len == 3 * (size_t)n);
        for (size_t k = 0; k < st.len; k++)
            CHECK(st.x[k] >= 0.0 && st.x[k] < info.box_length);
        worst = fmin(worst, min_distance(&st, info.box_length));
        drop(&st);
    }
    CHECK(worst >= 1.0 - 1e-9);
    rg_observables o;
    CHECK(rg_observe(s, &o) == RG_OK);
    CHECK(o.max_overlap < 1e-9);
    CHECK(o.collisions > 0);
    rg_free(s);
}

/* Brute-force O(N^2) overlap check at sampled times, dilute to dense, elastic and inelastic. */
static void test_no_overlaps(void)
{
    overlap_case(200, 0.1, 0.5, 0.3, 200.0);
    overlap_case(125, 0.45, 1.0, 0.0, 20.0);
    overlap_case(64, 0.3, 0.0, INFINITY, 50.0); /* eps = 0: zero normal speed after contact */
    overlap_case(27, 0.5, 0.2, 0.1, 20.0);
}

/*
 * In elastic equilibrium the collision frequency per particle is Enskog's
 * omega_E = 4 sqrt(pi) n a^2 g(a) sqrt(T/m); with nu = (16/3) sqrt(pi/m) a^2 n g(a) (the paper's
 * time scale) that is 3/4 collisions per particle per unit tau.  Within 3 % at phi = 0.101.
 */
static void test_enskog_frequency(void)
{
    rg_params p = base(3250, 0.101, 11);
    p.eps = 1.0;
    p.mu = 0.0;
    p.equilibration = harness_quick() ? 20.0 : 100.0;
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    double tau = harness_quick() ? 10.0 : 40.0;
    CHECK(rg_run_until(s, tau, NULL) == RG_OK);
    rg_observables o;
    CHECK(rg_observe(s, &o) == RG_OK);
    double rate = o.collisions_per_particle / o.tau;
    printf("  Enskog: %.4f collisions per particle per tau (theory 0.75)\n", rate);
    CHECK_CLOSE(rate / 0.75, 1.0, 0.03);
    rg_info info;
    CHECK(rg_get_info(s, &info) == RG_OK);
    double g = (1.0 - 0.101 / 2.0) / pow(1.0 - 0.101, 3.0);
    CHECK_CLOSE(info.contact_g, g, 1e-14);
    CHECK_CLOSE(info.nu, 16.0 / 3.0 * sqrt(PI) * (6.0 * 0.101 / PI) * g, 1e-12);
    CHECK_CLOSE(pow(info.box_length, 3.0), PI * 3250 / (6.0 * 0.101), 1e-8);
    rg_free(s);
}

/*
 * Smooth inelastic spheres (mu = 0) follow Haff's law, the mu = 0 limit of eq. (dgl1):
 * dT/dtau = -T^(3/2) (1 - eps^2)/4, so T = (1 + (1 - eps^2) tau/8)^(-2).  Within 3 % up to
 * tau = 100 at eps = 0.9 (mean over seeds), and R stays 0.
 */
static void test_haff(void)
{
    int seeds = harness_quick() ? 1 : harness_validate() ? 8 : 2;
    double taus[] = {1.0, 3.0, 10.0, 30.0, 100.0};
    double mean[5] = {0};
    for (int seed = 1; seed <= seeds; seed++) {
        rg_params p = base(3250, 0.101, (uint64_t)seed);
        p.eps = 0.9;
        p.mu = 0.0;
        p.equilibration = harness_quick() ? 20.0 : 200.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            return;
        for (int k = 0; k < 5; k++) {
            CHECK(rg_run_until(s, taus[k], NULL) == RG_OK);
            rg_observables o;
            CHECK(rg_observe(s, &o) == RG_OK);
            mean[k] += o.T / seeds;
            CHECK(o.R == 0.0);
            CHECK(o.sliding + o.tc_elastic == o.collisions); /* mu = 0: beta* = -1 always */
        }
        rg_free(s);
    }
    for (int k = 0; k < 5; k++) {
        double haff = pow(1.0 + (1.0 - 0.81) * taus[k] / 8.0, -2.0);
        printf("  Haff: tau %6.1f  T %.5f  law %.5f  ratio %.4f\n", taus[k], mean[k], haff,
               mean[k] / haff);
        CHECK_CLOSE(mean[k] / haff, 1.0, 0.03);
    }
}

/*
 * The deep cooling: soda-lime glass (eps = 0.97, mu = 0.092, beta0 = 0.44) cools to about
 * T = 1e-9 by tau = 1e6 (measured 1.02e-9 here) and below it by tau = 1.1e6, while the event rate
 * falls by four decades.  T falls at every decade of tau, no pair ever overlaps, and the calendar
 * queue has followed the rate: over the last stretch (tau 1e6 to 1.1e6, where the rate changes by
 * 10 %) its bucket width holds RG_QUEUE_PER_BUCKET events within a factor of 2, where a width
 * tuned once at the start would hold 10^-4 of that.
 */
static void test_deep_cooling(void)
{
    rg_params p = base(500, 0.101, 7);
    p.equilibration = harness_quick() ? 20.0 : 200.0;
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    double previous = 1.0, per_bucket = 0.0;
    double taus[] = {10.0, 100.0, 1e3, 1e4, 1e5, 1e6, 1.1e6};
    for (int k = 0; k < 7; k++) {
        uint64_t events = s->events;
        double now = s->now;
        CHECK(rg_run_until(s, taus[k], NULL) == RG_OK);
        rg_observables o;
        CHECK(rg_observe(s, &o) == RG_OK);
        CHECK(o.T < previous);
        previous = o.T;
        double rate = (double)(s->events - events) / (s->now - now);
        per_bucket = s->queue.width * rate;
        printf("  deep cooling: tau %8.0f  T %.3g  R %.3g  events per unit time %.3g\n", taus[k],
               o.T, o.R, rate);
    }
    printf("  deep cooling: events per bucket at the end %.2f, aimed at %.1f\n", per_bucket,
           RG_QUEUE_PER_BUCKET);
    CHECK(previous < 1e-9);
    CHECK(per_bucket > RG_QUEUE_PER_BUCKET / 2.0 && per_bucket < RG_QUEUE_PER_BUCKET * 2.0);
    rg_free(s);
}

/*
 * Run the parameters p twice from one start, with the prefetching (and the deferred pushes) on
 * and off, to tau under budget (expecting the return code rc): the same events and the
 * bit-identical state, after at least min_windows calendar windows.  automatic: whether the
 * engine switches the prefetching on by itself at this N.
 */
static void check_prefetch_changes_nothing(const rg_params *p, int automatic, double tau,
                                           const rg_budget *budget, int rc, uint64_t min_windows)
{
    rg_sim *on = make(p), *off = make(p);
    CHECK(on != NULL && off != NULL);
    if (on == NULL || off == NULL) {
        rg_free(on);
        rg_free(off);
        return;
    }
    CHECK(on->prefetch == automatic && off->prefetch == automatic);
    on->prefetch = 1;
    off->prefetch = 0;
    rg_budget b_on = budget != NULL ? *budget : (rg_budget){0}, b_off = b_on;
    CHECK(rg_run_until(on, tau, budget != NULL ? &b_on : NULL) == rc);
    CHECK(rg_run_until(off, tau, budget != NULL ? &b_off : NULL) == rc);
    printf("  prefetching on and off, N = %u: %llu calendar windows, T %.3g\n", p->n_particles,
           (unsigned long long)on->queue.windows, observed(on).T);
    CHECK(on->queue.windows >= min_windows);
    CHECK(on->events == off->events && on->collisions == off->collisions);
    CHECK(same_state(on, off, 1));
    rg_free(on);
    rg_free(off);
}

/*
 * At N >= 20000 the engine prefetches the data of the events due next (the calendar cursor and
 * its staged prefetches) and defers each calendar push by one event.  Neither may change
 * anything: the same run with both switched off ends in the bit-identical state, through 2 (7
 * without RG_TEST_QUICK) calendar windows.  (Under make check this also runs that code under
 * ASan and UBSan.)
 */
static void test_prefetch_changes_nothing(void)
{
    rg_params p = base(20000, 0.101, 3);
    p.equilibration = 2.0;
    rg_budget chunk = {.max_collisions = harness_quick() ? 20000 : 100000};
    check_prefetch_changes_nothing(&p, 1, 1e300, &chunk, RG_PARTIAL, 2);
}

/*
 * The same with the prefetching forced on in a small box cooling by 4 to 8 decades (eps 0.5,
 * mu 0.3): 24 calendar windows (50 without RG_TEST_QUICK), so the cursor restarts often
 * and deferred pushes meet every window change.  Bit-identical to the run without.
 */
static void test_prefetch_changes_nothing_deep_cooling(void)
{
    rg_params p = base(500, 0.101, 5);
    p.eps = 0.5;
    p.mu = 0.3;
    p.equilibration = 10.0;
    check_prefetch_changes_nothing(&p, 0, harness_quick() ? 1e3 : 1e5, NULL, RG_OK, 20);
}

/*
 * Constant tangential restitution (mu = inf, eps = 0.9, beta0 = 0.5) settles at the ratio
 * R/T = X + sqrt(X^2 + 1) of eq. (asymratioMARTINx),
 *   X = q/(2 eta^2) ((1 - eps^2)/4 + eta^2 (1 - q^2)/q^2 - eta (1 - q)/q),  eta = q(1+beta0)/(2(1+q)),
 * within 5 % over tau = 100 .. 1000 (mean over seeds and times).  The box is small (N = 500,
 * L = 13.8 a) because at eps = 0.9 a larger one (N = 3250, L = 25.6 a) develops the shear
 * instability of the homogeneous cooling state by tau ~ 300 and its ratio drifts away (measured:
 * 0.78 at tau = 1000 for N = 3250, 0.65 for N = 20000): that is physics, not the HCS.
 */
static void test_constant_beta_ratio(void)
{
    const double q = 0.4, eps = 0.9, beta0 = 0.5;
    double k = constant_beta_ratio(q, eps, beta0);
    int seeds = harness_quick() ? 2 : harness_validate() ? 16 : 6;
    double sum = 0.0;
    for (int seed = 1; seed <= seeds; seed++) {
        rg_params p = base(500, 0.1, (uint64_t)seed);
        p.eps = eps;
        p.mu = INFINITY;
        p.beta0 = beta0;
        p.equilibration = 50.0;
        sum += mean_ratio(&p, 2.0, 3.0, 0.25); /* the same number of times from every seed */
    }
    printf("  constant beta: R/T %.4f, eq. (asymratioMARTINx) %.4f\n", sum / seeds, k);
    CHECK_CLOSE(sum / seeds / k, 1.0, 0.05);
}

/*
 * Determinism and chunking (check_chunking): the same parameters and seed give bit-identical
 * states; running to tau1 and then tau2, or in collision-budget or event-budget chunks, gives
 * exactly the state of running straight to tau2.
 */
static void test_determinism_and_chunking(void)
{
    rg_params p = base(400, 0.15, 5);
    p.eps = 0.8;
    p.mu = 0.2;
    p.beta0 = 0.4;
    p.equilibration = 30.0;
    check_chunking(p, 50.0, 1);
}

/* Two simulations on two threads at once give what each gives alone: no shared mutable state. */
static void test_threads(void)
{
    rg_params p[2];
    for (int k = 0; k < 2; k++) {
        p[k] = base(500, 0.1, (uint64_t)(20 + k));
        p[k].equilibration = 20.0;
        p[k].mu = k == 0 ? 0.1 : INFINITY;
    }
    check_threads(p);
}

/* The t_c rule: with t_c larger than any time between collisions every collision is elastic. */
static void test_tc_rule(void)
{
    for (int mode = RG_TC_SMOOTH; mode <= RG_TC_ROUGH; mode++) {
        rg_params p = base(300, 0.1, 9);
        p.eps = 0.3;
        p.mu = 0.5;
        p.beta0 = 0.5;
        p.t_c = 1e6;
        p.tc_mode = mode;
        p.equilibration = 5.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            return;
        CHECK(rg_run_until(s, 20.0, NULL) == RG_OK);
        rg_observables o;
        CHECK(rg_observe(s, &o) == RG_OK);
        /* each particle's first collision after tau = 0 still follows a pre-tau-0 one */
        CHECK(o.tc_elastic == o.collisions);
        CHECK_CLOSE(o.T + o.R, 1.0, 1e-10); /* elastic, smooth or perfectly rough */
        if (mode == RG_TC_SMOOTH)
            CHECK(o.R == 0.0);
        else
            CHECK(o.R > 0.01);
        rg_free(s);
    }
    /* t_c = 0 switches the rule off */
    check_tc_off(base(300, 0.1, 9));
}

/*
 * Huge finite mu runs as the mu = inf limit: the same seed with mu = 1e200, 1e308 and DBL_MAX
 * ends in the bit-identical state of mu = inf, with no sliding collision.
 */
static void test_huge_mu_is_the_limit(void)
{
    const double mus[] = {INFINITY, 1e200, 1e308, DBL_MAX};
    state ref = {0};
    for (int k = 0; k < 4; k++) {
        rg_params p = base(300, 0.1, 13);
        p.mu = mus[k];
        p.eps = 0.8;
        p.beta0 = 0.3;
        p.equilibration = 5.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            break;
        rg_observables o;
        CHECK(rg_run_until(s, 10.0, NULL) == RG_OK && rg_observe(s, &o) == RG_OK);
        CHECK(o.sliding == 0 && o.collisions > 300 && o.sticking + o.tc_elastic == o.collisions);
        state st = grab(s, 1);
        if (k == 0) {
            ref = st;
        } else {
            size_t bytes = st.len * sizeof(double);
            CHECK(st.len == ref.len && memcmp(st.x, ref.x, bytes) == 0 &&
                  memcmp(st.v, ref.v, bytes) == 0 && memcmp(st.w, ref.w, bytes) == 0);
            drop(&st);
        }
        rg_free(s);
    }
    drop(&ref);
}

static double seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/*
 * Budgets count every event (roughgas.h, rg_budget), and a call returns within its budget where
 * collisions are rare and cell crossings are not.  The two hangs:
 * - two spheres at phi = 1e-12 (box 1.0e4 a; now refused, so at the smallest phi accepted, box
 *   2048 a): a collision needs some 1e6 crossings; each call of rg_equilibrate returns after
 *   exactly its 10^4 events, RG_STOP_EVENTS, in well under a second;
 * - rg_run_until(1e300) with 20000 events once T has fallen below 1e-30 (N = 100, eps = 0.5:
 *   inelastic collapse, then the gas drifts as a whole with the round-off momentum, T ~ 1e-34 and
 *   crossings outnumber collisions by orders of magnitude): every call returns within its 20000
 *   events.
 */
static void test_budget_counts_every_event(void)
{
    double phi_min, phi_max;
    CHECK(rg_volume_fraction_range(2, &phi_min, &phi_max) == RG_OK);
    rg_params p = base(2, phi_min, 1);
    rg_sim *s = NULL;
    CHECK(rg_create(&s, &p) == RG_OK);
    for (int k = 0; k < 5 && s != NULL; k++) {
        rg_budget budget = {.max_events = 10000};
        double t0 = seconds();
        CHECK(rg_equilibrate(s, &budget) == RG_PARTIAL);
        CHECK(seconds() - t0 < 1.0);
        CHECK(budget.events == 10000 && budget.stop == RG_STOP_EVENTS && budget.collisions < 10);
    }
    rg_free(s);

    p = base(100, 0.101, 1);
    p.eps = 0.5;
    p.mu = 0.0;
    p.equilibration = 5.0;
    s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    rg_observables o = {.T = 1.0};
    int calls = 0, cold_calls = 0;
    uint64_t cold_events = 0, cold_collisions = 0;
    while (calls < 200 && cold_calls < 40) {
        rg_budget budget = {.max_events = 20000};
        double t0 = seconds();
        int rc = rg_run_until(s, 1e300, &budget);
        double elapsed = seconds() - t0;
        calls++;
        if (rc != RG_PARTIAL || budget.events != 20000 || budget.stop != RG_STOP_EVENTS ||
            !(elapsed < 1.0)) {
            fprintf(stderr, "  call %d: rc %d (%s), %llu events, stop %d, %.3f s\n", calls, rc,
                    rg_errmsg(s), (unsigned long long)budget.events, budget.stop, elapsed);
            harness_failures_in_test++;
            break;
        }
        if (o.T < 1e-30) {
            cold_calls++;
            cold_events += budget.events;
            cold_collisions += budget.collisions;
        }
        CHECK(rg_observe(s, &o) == RG_OK);
    }
    printf("  budget: %d calls, T %.3g at tau %.3g; below T = 1e-30: %llu events for %llu "
           "collisions\n", calls, o.T, o.tau, (unsigned long long)cold_events,
           (unsigned long long)cold_collisions);
    CHECK(cold_calls == 40 && cold_collisions * 10 < cold_events);
    rg_free(s);
}

int main(void)
{
    RUN(test_conservation_smooth);
    RUN(test_conservation_rough);
    RUN(test_no_overlaps);
    RUN(test_enskog_frequency);
    RUN(test_haff);
    RUN(test_deep_cooling);
    RUN(test_prefetch_changes_nothing);
    RUN(test_prefetch_changes_nothing_deep_cooling);
    RUN(test_constant_beta_ratio);
    RUN(test_determinism_and_chunking);
    RUN(test_threads);
    RUN(test_tc_rule);
    RUN(test_budget_counts_every_event);
    RUN(test_huge_mu_is_the_limit);
    DONE();
}
