/*
 * test_dsmc.c -- the DSMC method (RG_METHOD_DSMC, kernel/src/dsmc.c, docs/DSMC.md): parameters
 * and API, conservation, Enskog's collision frequency, Haff's law with the first Sonine
 * correction, the constant-beta ratio R/T, agreement with the event-driven method at low density,
 * the majorant through deep cooling, determinism, chunking and threads.
 * RG_TEST_QUICK=1 (make check) shortens the long runs; RG_VALIDATE=1 (make validate) lengthens
 * them and adds seeds.
 */
#include "harness.h"
#include "internal.h" /* the majorant, for the deep-cooling test */
#include "sim_helpers.h"

#define PI 3.14159265358979323846

static rg_params dsmc_params(uint32_t n, uint64_t seed)
{
    rg_params p;
    rg_params_default(&p);
    p.method = RG_METHOD_DSMC;
    p.n_particles = n;
    p.seed = seed;
    return p;
}

/*
 * The method field is validated; the DSMC range of phi is its own, both ends of it run at the
 * Enskog rate (3/4 collisions per particle per tau, within 2 %); positions are refused; the
 * facts of rg_get_info; rg_equilibrate has nothing to do and equilibration is ignored.
 */
static void test_params_and_api(void)
{
    char msg[256];
    rg_params p;
    rg_params_default(&p);
    CHECK(p.method == RG_METHOD_EDMD);
    p.method = 2;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM && names_field(msg, "method"));
    p.method = -1;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM && names_field(msg, "method"));
    /* N = 10 at phi = 0.5: no lattice for the event-driven method, fine for DSMC */
    p = dsmc_params(10, 1);
    p.volume_fraction = 0.5;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_OK);
    p.method = RG_METHOD_EDMD;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM);
    p.method = RG_METHOD_DSMC;
    p.volume_fraction = PI / 6.0 * 1.000001;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM &&
          names_field(msg, "volume_fraction"));
    p.volume_fraction = 0.0;
    CHECK(rg_params_check(&p, msg, sizeof msg) == RG_ERR_PARAM);
    /* the ends of the range run, with the same rate per unit tau (phi drops out in tau) */
    const double ends[] = {RG_DSMC_PHI_MIN, RG_DSMC_PHI_MAX};
    for (int k = 0; k < 2; k++) {
        rg_params e = dsmc_params(1000, 2);
        e.volume_fraction = ends[k];
        e.eps = 1.0;
        e.mu = 0.0;
        rg_sim *s = make(&e);
        CHECK(s != NULL);
        if (s == NULL)
            continue;
        rg_observables o;
        CHECK(rg_run_until(s, 40.0, NULL) == RG_OK && rg_observe(s, &o) == RG_OK);
        CHECK_CLOSE(o.collisions_per_particle / o.tau, 0.75, 0.02);
        CHECK_CLOSE(o.T, 1.0, 1e-10);
        rg_free(s);
    }

    /* rg_equilibrate has nothing to do: it starts the clock at once, using no event */
    p = dsmc_params(1000, 3);
    rg_sim *s = NULL;
    CHECK(rg_create(&s, &p) == RG_OK);
    rg_budget none = {.max_events = 1};
    CHECK(rg_equilibrate(s, &none) == RG_OK);
    CHECK(none.events == 0 && none.collisions == 0 && none.stop == RG_STOP_TARGET);
    rg_info info;
    CHECK(rg_get_info(s, &info) == RG_OK);
    double g = (1.0 - 0.101 / 2.0) / pow(1.0 - 0.101, 3.0);
    CHECK_CLOSE(info.contact_g, g, 1e-14);
    CHECK_CLOSE(info.nu, 16.0 / 3.0 * sqrt(PI) * (6.0 * 0.101 / PI) * g, 1e-12);
    CHECK_CLOSE(pow(info.box_length, 3.0), PI * 1000 / (6.0 * 0.101), 1e-8);
    CHECK(info.cells_per_edge == 0);
    CHECK(info.bytes <= 64 * (size_t)1000 + 2048); /* 64-byte records and the handle */
    double buf[3000];
    CHECK(rg_get_state(s, buf, NULL, NULL, 3000) == RG_ERR_ARG);
    CHECK(names_field(rg_errmsg(s), "positions"));
    CHECK(rg_get_state(s, NULL, buf, NULL, 2999) == RG_ERR_BUFFER);
    rg_observables o;
    CHECK(rg_observe(s, &o) == RG_OK);
    CHECK(o.tau == 0.0 && o.collisions == 0 && o.events == 0 && o.R == 0.0);
    CHECK_CLOSE(o.T, 1.0, 1e-14); /* Maxwell velocities rescaled to T_tr = 1 */
    CHECK(rg_run_until(s, 10.0, NULL) == RG_OK);
    CHECK(rg_observe(s, &o) == RG_OK);
    CHECK(o.tau == 10.0 && o.collisions > 0 && o.events >= o.collisions);
    CHECK(o.max_overlap == 0.0);
    CHECK(o.sliding + o.sticking + o.floored + o.tc_elastic == o.collisions);
    CHECK(rg_run_until(s, 5.0, NULL) == RG_ERR_ARG);
    rg_free(s);

    /* equilibration is ignored: Maxwell velocities are already the elastic stationary state */
    rg_params q = dsmc_params(500, 4);
    q.equilibration = 0.0;
    rg_params r = q;
    r.equilibration = 200.0;
    rg_sim *a = make(&q), *b = make(&r);
    CHECK(a != NULL && b != NULL);
    if (a != NULL && b != NULL) {
        CHECK(rg_run_until(a, 20.0, NULL) == RG_OK && rg_run_until(b, 20.0, NULL) == RG_OK);
        CHECK(same_state(a, b, 0));
    }
    rg_free(a);
    rg_free(b);
}

/*
 * eps = 1 with beta = -1 (smooth: mu = 0) and with beta = +1 (perfectly rough: mu = inf,
 * beta0 = 1) conserve the total kinetic energy in every collision (eq. Deltas), and every
 * collision conserves the momentum: over 10^6 collisions both hold to rounding (1e-10 relative
 * energy, 1e-12 of sum |v| for the momentum; check_conservation).  Smooth spheres never spin;
 * perfectly rough ones take up rotational energy.
 */
static void conservation_case(double mu, double beta0, uint64_t collisions)
{
    rg_params p = dsmc_params(1000, 7);
    p.eps = 1.0;
    p.mu = mu;
    p.beta0 = beta0;
    rg_observables o = check_conservation(&p, collisions);
    if (mu == 0.0)
        CHECK(o.R == 0.0);
    else
        CHECK(o.R > 0.3); /* perfectly rough: energy flows into rotation */
}

static void test_conservation(void)
{
    uint64_t collisions = harness_quick() ? 200000 : 1000000;
    conservation_case(0.0, 0.44, collisions);
    conservation_case(INFINITY, 1.0, collisions);
}

/*
 * The collision frequency at T = 1 is Enskog's omega_E = 4 sqrt(pi) n a^2 g(a) sqrt(T/m), which
 * with the paper's nu = (16/3) sqrt(pi/m) a^2 n g(a) is 3/4 collisions per particle per unit tau
 * (docs/DSMC.md).  Elastic smooth spheres keep T = 1 exactly; with 10^6 particles over 1.5 10^6
 * collisions the measured rate is within 0.5 % (its Poisson error is 0.08 %).  phi changes
 * nothing in units of tau: the rate per unit tau is the same at phi = 0.01 and 0.4.
 */
static void test_enskog_frequency(void)
{
    uint32_t n = harness_quick() ? 100000 : 1000000;
    double tau = harness_quick() ? 20.0 : 4.0;
    double phis[] = {0.101, 0.01, 0.4};
    for (int k = 0; k < (harness_quick() ? 1 : 3); k++) {
        rg_params p = dsmc_params(n, 11 + (uint64_t)k);
        p.volume_fraction = phis[k];
        p.eps = 1.0;
        p.mu = 0.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            return;
        CHECK(rg_run_until(s, tau, NULL) == RG_OK);
        rg_observables o;
        CHECK(rg_observe(s, &o) == RG_OK);
        double rate = o.collisions_per_particle / o.tau;
        printf("  Enskog: phi %.3f  %.5f collisions per particle per tau (theory 0.75), "
               "%llu collisions\n", phis[k], rate, (unsigned long long)o.collisions);
        CHECK_CLOSE(rate / 0.75, 1.0, 0.005);
        CHECK_CLOSE(o.T, 1.0, 1e-10);
        rg_free(s);
    }
}

/* a2 of van Noije and Ernst (1998), first Sonine approximation, d = 3 */
static double sonine_a2(double e)
{
    const double d = 3.0;
    return 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) /
           (9.0 + 24.0 * d - e * (41.0 - 8.0 * d) + 30.0 * e * e * (1.0 - e));
}

/* <v^4>/<v^2>^2 of the velocities about their mean */
static double kurtosis(const state *st)
{
    size_t n = st->len / 3;
    double mean[3] = {0.0, 0.0, 0.0};
    for (size_t k = 0; k < st->len; k++)
        mean[k % 3] += st->v[k] / (double)n;
    double m2 = 0.0, m4 = 0.0;
    for (size_t i = 0; i < n; i++) {
        double v2 = 0.0;
        for (int d = 0; d < 3; d++) {
            double c = st->v[3 * i + (size_t)d] - mean[d];
            v2 += c * c;
        }
        m2 += v2;
        m4 += v2 * v2;
    }
    return m4 * (double)n / (m2 * m2);
}

/*
 * Smooth inelastic spheres (mu = 0) in the homogeneous cooling state: the scaled velocity
 * distribution is stationary with the fourth cumulant a2, so the kurtosis <v^4>/<v^2>^2 tends to
 * (5/3)(1 + a2) (5/3 for a Maxwellian in 3D), with a2 of the first Sonine approximation of van
 * Noije and Ernst (1998),
 *     a2 = 16 (1 - e)(1 - 2 e^2) / (9 + 24 d - e (41 - 8 d) + 30 e^2 (1 - e)),   d = 3,
 * -0.0146 at e = 0.9 and +0.0525 at e = 0.5.  The kurtosis is averaged over snapshots from 10
 * collisions per particle on (a2 relaxes within a few).  The approximation neglects a2^2 and the
 * higher Sonine coefficients, a3 above all, which is of the same order as a2 at strong
 * dissipation (Brilliantov and Poeschel 2006): we allow 15 % of a2 plus three standard errors.
 * (Measured here with 8e5 particle snapshots: -0.0158 and 0.0475, +-0.0002, 8 % and 9 % off;
 * an independent Markov jump code with uniform normals and acceptance max(0, -g.n)/g_major gives
 * the same.)  A Maxwellian (a2 = 0), or collision normals drawn with a wrong law, fail.  Haff's
 * law with the Sonine-corrected cooling rate,
 *     dT/dtau = -((1 - e^2)/4)(1 + 3 a2/16) T^(3/2),
 * i.e. T = (1 + (1 - e^2)(1 + 3 a2/16) tau/8)^(-2), holds at every snapshot within 0.3 % at
 * e = 0.9 and 1 % at e = 0.5 for N = 10^5 (T of a finite system wanders by a few 0.1 %; the
 * relaxation of a2 from 0 at the start leaves T about 0.3 % high at e = 0.5), tolerances that
 * grow as 1/sqrt(N) below N = 10^5 (the quick variant).  Haff's law without the correction is
 * 0.5 % and 1.7 % off by the end.
 */
static void haff_case(double e, double haff_tolerance, uint32_t n, double per_particle, int seeds)
{
    double a2 = sonine_a2(e);
    double sum = 0.0, sum2 = 0.0, worst_haff = 0.0;
    int count = 0;
    for (int seed = 1; seed <= seeds; seed++) {
        rg_params p = dsmc_params(n, (uint64_t)seed);
        p.eps = e;
        p.mu = 0.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            return;
        for (double c = 10.0; c <= per_particle + 1e-9; c += 1.0) {
            uint64_t budget = (uint64_t)((double)n / 2.0); /* one collision per particle */
            if (c == 10.0)
                budget *= 10;
            CHECK(rg_run_until(s, 1e300, &(rg_budget){.max_collisions = budget}) == RG_PARTIAL);
            state st = grab(s, 0);
            double k = kurtosis(&st);
            drop(&st);
            sum += k;
            sum2 += k * k;
            count++;
            rg_observables o;
            CHECK(rg_observe(s, &o) == RG_OK);
            double haff = pow(1.0 + (1.0 - e * e) * (1.0 + 3.0 * a2 / 16.0) * o.tau / 8.0, -2.0);
            worst_haff = fmax(worst_haff, fabs(o.T / haff - 1.0));
            CHECK(o.R == 0.0);
        }
        rg_free(s);
    }
    double mean = sum / count;
    /* snapshots one collision per particle apart are correlated: count them as a third */
    double se = sqrt(fmax(sum2 / count - mean * mean, 0.0) / (count / 3.0));
    double measured = mean / (5.0 / 3.0) - 1.0;
    printf("  Sonine: e %.2f  kurtosis %.5f +- %.5f  -> a2 %.4f  (first Sonine approximation "
           "%.4f: kurtosis %.5f); Haff with a2 within %.3f %%\n",
           e, mean, se, measured, a2, 5.0 / 3.0 * (1.0 + a2), 100.0 * worst_haff);
    CHECK_CLOSE(measured, a2, 0.15 * fabs(a2) + 3.0 * se / (5.0 / 3.0));
    CHECK(worst_haff < haff_tolerance * sqrt(fmax(1.0, 1e5 / n)));
}

static void test_haff_sonine(void)
{
    uint32_t n = harness_quick() ? 20000 : harness_validate() ? 400000 : 100000;
    double per_particle = harness_validate() ? 60.0 : 30.0;
    haff_case(0.9, 0.003, n, per_particle, harness_validate() ? 4 : 1);
    haff_case(0.5, 0.01, n, per_particle, harness_validate() ? 4 : 1);
}

/*
 * Constant tangential restitution (mu = inf): R/T settles at k = X + sqrt(X^2 + 1), eq.
 * (asymratioMARTINx),
 *   X = q/(2 eta^2) ((1 - eps^2)/4 + eta^2 (1 - q^2)/q^2 - eta (1 - q)/q),  eta = q(1+beta0)/(2(1+q)),
 * the mu -> inf limit of the paper's f(x) = 0 (unchanged by the misprint of NOTES.md).  The
 * formula is exact for Gaussian distributions; the HCS is not Gaussian, the more so the smoother
 * the spheres (Santos, Kremer and dos Santos 2011; Megias and Santos 2023).  Averaged over
 * tau = 10^3 .. 10^4 (R/T has settled) and seeds, eps = 0.9: within 1 % at beta0 = 1 and within
 * 3 % at beta0 = 0.5 (measured: +0.1 % and -2 %; at beta0 = 0 and -0.5 the Gaussian value is
 * 4.5 % and 6 % high, docs/DSMC.md).  Without positions there is no shear instability, unlike
 * the event-driven test, so the box size plays no part.
 */
static void test_constant_beta_ratio(void)
{
    const double q = 0.4, eps = 0.9;
    const double betas[] = {1.0, 0.5}, tolerance[] = {0.01, 0.03};
    uint32_t n = harness_quick() ? 2000 : 10000;
    int seeds = harness_validate() ? 8 : 2;
    for (int b = 0; b < 2; b++) {
        double k = constant_beta_ratio(q, eps, betas[b]);
        double sum = 0.0;
        for (int seed = 1; seed <= seeds; seed++) {
            rg_params p = dsmc_params(n, (uint64_t)seed);
            p.q = q;
            p.eps = eps;
            p.mu = INFINITY;
            p.beta0 = betas[b];
            sum += mean_ratio(&p, 3.0, 4.0, 0.125);
        }
        printf("  constant beta: beta0 %+.1f  R/T %.4f, eq. (asymratioMARTINx) %.4f, ratio %.4f\n",
               betas[b], sum / seeds, k, sum / seeds / k);
        CHECK_CLOSE(sum / seeds / k, 1.0, tolerance[b]);
    }
}

/* mean and standard error of T and R at the given taus over seeds, for one method */
typedef struct band {
    double T[5], R[5], T_se[5], R_se[5];
} band;

static const double AGREE_TAUS[5] = {1.0, 3.0, 10.0, 30.0, 100.0};

static band run_band(int method, uint32_t n, int seeds)
{
    band b;
    double sT[5] = {0}, sT2[5] = {0}, sR[5] = {0}, sR2[5] = {0};
    for (int seed = 1; seed <= seeds; seed++) {
        rg_params p = dsmc_params(n, (uint64_t)(100 + seed));
        p.method = method;
        p.volume_fraction = 0.01;
        p.eps = 0.9;
        p.mu = 0.2;
        p.beta0 = 0.44;
        p.q = 0.4;
        p.equilibration = 20.0;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            break;
        for (int k = 0; k < 5; k++) {
            CHECK(rg_run_until(s, AGREE_TAUS[k], NULL) == RG_OK);
            rg_observables o;
            CHECK(rg_observe(s, &o) == RG_OK);
            sT[k] += o.T;
            sT2[k] += o.T * o.T;
            sR[k] += o.R;
            sR2[k] += o.R * o.R;
        }
        rg_free(s);
    }
    for (int k = 0; k < 5; k++) {
        b.T[k] = sT[k] / seeds;
        b.R[k] = sR[k] / seeds;
        b.T_se[k] = sqrt(fmax(sT2[k] / seeds - b.T[k] * b.T[k], 0.0) / (seeds - 1));
        b.R_se[k] = sqrt(fmax(sR2[k] / seeds - b.R[k] * b.R[k], 0.0) / (seeds - 1));
    }
    return b;
}

/*
 * At phi = 0.01 velocity correlations are weak, so the event-driven simulation follows the
 * Boltzmann-Enskog equation that DSMC solves: T(tau) and R(tau) of the two methods (eps = 0.9,
 * mu = 0.2, beta0 = 0.44, q = 0.4) agree to tau = 100 within the band of their statistical
 * errors, |T_edmd - T_dsmc| <= 3 sqrt(se_edmd^2 + se_dsmc^2) + 0.5 % (the standard errors from
 * the spread over seeds; the 0.5 % allows Enskog's own error at phi = 0.01).
 */
static void test_edmd_agreement(void)
{
    int seeds = harness_quick() ? 4 : harness_validate() ? 24 : 8;
    uint32_t n = harness_validate() ? 2000 : 1000;
    band e = run_band(RG_METHOD_EDMD, n, seeds);
    band d = run_band(RG_METHOD_DSMC, n, seeds);
    for (int k = 0; k < 5; k++) {
        double tol_T = 3.0 * hypot(e.T_se[k], d.T_se[k]) + 0.005 * d.T[k];
        double tol_R = 3.0 * hypot(e.R_se[k], d.R_se[k]) + 0.005 * d.R[k];
        printf("  EDMD vs DSMC: tau %5.0f  T %.5f vs %.5f (band %.5f)  R %.5f vs %.5f "
               "(band %.5f)\n", AGREE_TAUS[k], e.T[k], d.T[k], tol_T, e.R[k], d.R[k], tol_R);
        CHECK_CLOSE(e.T[k], d.T[k], tol_T);
        CHECK_CLOSE(e.R[k], d.R[k], tol_R);
    }
}

/* max_i |v_i|^2 of the state */
static double max_speed2(const rg_sim *s)
{
    const rg_dsmc *d = s->dsmc;
    double m = 0.0;
    for (uint32_t i = 0; i < s->n; i++) {
        const double *v = d->p[i].v;
        m = fmax(m, v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    }
    return m;
}

/*
 * The majorant stays valid and tight while the gas cools by nine decades (smooth, eps = 0.5:
 * Haff's T = (1 + 0.094 tau)^(-2) reaches 1e-9 near tau = 3.4e5).  Valid: the bound smax2 on
 * max |v_i|^2 is never below it, checked after every single collision over a stretch (budget 1)
 * and at every decade.  Tight: the acceptance ratio (collisions / candidates) over each decade
 * stays within a factor 1.5 of the first one's, where a bound fixed at the start would let it
 * fall like sqrt(T), to 3e-5.
 */
static void test_majorant_deep_cooling(void)
{
    rg_params p = dsmc_params(harness_quick() ? 2000 : 10000, 5);
    p.eps = 0.5;
    p.mu = 0.0;
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    int valid = 1;
    for (int k = 0; k < 3000; k++) {
        CHECK(rg_run_until(s, 1e300, &(rg_budget){.max_collisions = 1}) == RG_PARTIAL);
        valid &= s->dsmc->smax2 >= max_speed2(s);
    }
    CHECK(valid);
    double first = 0.0, lowest = 1.0, T = 1.0;
    for (double tau = 10.0; tau <= 1e6; tau *= 10.0) {
        rg_observables o0, o1;
        CHECK(rg_observe(s, &o0) == RG_OK);
        CHECK(rg_run_until(s, tau, NULL) == RG_OK);
        CHECK(rg_observe(s, &o1) == RG_OK);
        double ratio = (double)(o1.collisions - o0.collisions) / (double)(o1.events - o0.events);
        first = first > 0.0 ? first : ratio;
        lowest = fmin(lowest, ratio);
        CHECK(s->dsmc->smax2 >= max_speed2(s));
        CHECK(s->dsmc->smax2 <= 4.0 * max_speed2(s));
        CHECK(o1.T < T);
        T = o1.T;
        printf("  majorant: tau %8.0f  T %.3g  acceptance %.4f\n", tau, o1.T, ratio);
    }
    CHECK(T < 1e-9);
    CHECK(lowest > first / 1.5);
    rg_free(s);
}

/*
 * Determinism and chunking (check_chunking): the same parameters and seed give bit-identical
 * velocities and angular velocities; running to tau1 and then tau2, or in chunks of 97
 * collisions or of 1000 events, gives exactly the state and counters of running straight to
 * tau2.  An event chunk can end between the candidates of one collision (the chain of uniforms
 * is then kept on the handle): that happens here.
 */
static void test_determinism_and_chunking(void)
{
    rg_params p = dsmc_params(400, 5);
    p.eps = 0.8;
    p.mu = 0.2;
    p.beta0 = 0.4;
    p.t_c = 1e-3;
    check_chunking(p, 50.0, 0);
    rg_sim *s = make(&p);
    CHECK(s != NULL);
    if (s == NULL)
        return;
    rg_budget events = {.max_events = 1000};
    int inside = 0;
    while (rg_run_until(s, 50.0, &events) == RG_PARTIAL)
        inside |= s->dsmc->chain_prod < 1.0;
    CHECK(inside);
    rg_observables o = observed(s);
    CHECK(o.sliding > 0 && o.sticking > 0);
    rg_free(s);
}

/*
 * The t_c rule, as in the event-driven method: a collision is elastic when either partner's
 * previous collision is less than t_c ago.  With t_c beyond every time between collisions, only
 * collisions of two particles that have not collided before (at most N/2) follow the rule
 * itself; t_c = 0 switches the rule off.
 */
static void test_tc_rule(void)
{
    for (int mode = RG_TC_SMOOTH; mode <= RG_TC_ROUGH; mode++) {
        rg_params p = dsmc_params(300, 9);
        p.eps = 0.3;
        p.mu = 0.5;
        p.beta0 = 0.5;
        p.t_c = 1e6;
        p.tc_mode = mode;
        rg_sim *s = make(&p);
        CHECK(s != NULL);
        if (s == NULL)
            return;
        rg_observables o0, o;
        CHECK(rg_run_until(s, 20.0, NULL) == RG_OK);
        CHECK(rg_observe(s, &o0) == RG_OK);
        CHECK(o0.collisions - o0.tc_elastic <= 150 && o0.tc_elastic > 0);
        CHECK(rg_run_until(s, 40.0, NULL) == RG_OK);
        CHECK(rg_observe(s, &o) == RG_OK);
        /* every particle has collided by tau = 20: from there on every collision is elastic */
        CHECK(o.collisions - o.tc_elastic == o0.collisions - o0.tc_elastic);
        CHECK_CLOSE(o.T + o.R, o0.T + o0.R, 1e-10);
        rg_free(s);
    }
    check_tc_off(dsmc_params(300, 9));
}

/* Two DSMC runs on two threads at once give what each gives alone: no shared mutable state. */
static void test_threads(void)
{
    rg_params p[2];
    for (int k = 0; k < 2; k++) {
        p[k] = dsmc_params(5000, (uint64_t)(20 + k));
        p[k].mu = k == 0 ? 0.1 : INFINITY;
    }
    check_threads(p);
}

int main(void)
{
    RUN(test_params_and_api);
    RUN(test_conservation);
    RUN(test_enskog_frequency);
    RUN(test_haff_sonine);
    RUN(test_constant_beta_ratio);
    RUN(test_edmd_agreement);
    RUN(test_majorant_deep_cooling);
    RUN(test_determinism_and_chunking);
    RUN(test_tc_rule);
    RUN(test_threads);
    DONE();
}
