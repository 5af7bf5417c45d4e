/*
 * test_collide.c -- rg_collide() against the collision rule of Herbst, Huthmann and Zippelius
 * (2000), section 2 (eqs. rauku4, rauku5, freddy, Deltas, betagamma, gamma0x, betax), the
 * roughness floor and the cohesion-modified Coulomb law of section 4 (shared/paper/NOTES.md).
 * Every expectation is derived here from the paper; units a = m = 1, I = q m a^2 / 4.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <float.h>

#include "harness.h"
#include "roughgas.h"
#include "collide.h" /* the folded rule, for the huge-mu test */

#define PI 3.14159265358979323846

/* ---- deterministic random numbers (splitmix64) ------------------------------------------- */
static uint64_t rng_state = 0x2545F4914F6CDD1Dull;
static uint64_t rng_next(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double u01(void) { return (double)(rng_next() >> 11) * 0x1.0p-53; } /* [0, 1) */
static double uni(double a, double b) { return a + (b - a) * u01(); }
static double gauss(void)
{
    double u = 1.0 - u01(), v = u01();
    return sqrt(-2.0 * log(u)) * cos(2.0 * PI * v);
}

/* ---- small vector helpers ----------------------------------------------------------------- */
static double dot(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
static double norm(const double a[3]) { return sqrt(dot(a, a)); }
static void cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* ---- a pair of spheres in contact ---------------------------------------------------------- */
typedef struct pair {
    double n[3], v1[3], v2[3], w1[3], w2[3];
} pair;

static void random_unit(double n[3]) /* uniform on the sphere */
{
    double len;
    do {
        n[0] = gauss(), n[1] = gauss(), n[2] = gauss();
    } while ((len = norm(n)) < 1e-3);
    n[0] /= len, n[1] /= len, n[2] /= len;
}

/* Random approaching pair: velocity and spin scales each over 4 decades, so that impact angles
 * from grazing to head-on all occur. */
static void random_pair(pair *p)
{
    random_unit(p->n);
    double sv = pow(10.0, uni(-2.0, 2.0)), sw = pow(10.0, uni(-2.0, 2.0));
    for (int d = 0; d < 3; d++) {
        p->v1[d] = sv * gauss();
        p->v2[d] = sv * gauss();
        p->w1[d] = sw * gauss();
        p->w2[d] = sw * gauss();
    }
    double v12[3] = {p->v1[0] - p->v2[0], p->v1[1] - p->v2[1], p->v1[2] - p->v2[2]};
    if (dot(p->n, v12) >= 0.0)
        for (int d = 0; d < 3; d++)
            p->n[d] = -p->n[d];
}

/* A pair with g = |g_t| t - delta |g_t| n: an impact angle pi/2 + delta (grazing). */
static void grazing_pair(pair *p, double delta)
{
    random_pair(p);
    double t[3], r[3];
    random_unit(r);
    cross(p->n, r, t);
    double tl = norm(t);
    for (int d = 0; d < 3; d++)
        t[d] /= tl;
    double gt = pow(10.0, uni(-1.0, 1.0));
    double ws[3] = {p->w1[0] + p->w2[0], p->w1[1] + p->w2[1], p->w1[2] + p->w2[2]}, nxw[3];
    cross(p->n, ws, nxw);
    for (int d = 0; d < 3; d++) /* v12 = g - (a/2) n x (w1 + w2) */
        p->v1[d] = p->v2[d] + gt * t[d] - delta * gt * p->n[d] - 0.5 * nxw[d];
}

/* g = v1 - v2 + (a/2) n x (w1 + w2) (paper, section 2) */
static void contact_velocity(const pair *p, double g[3])
{
    double ws[3] = {p->w1[0] + p->w2[0], p->w1[1] + p->w2[1], p->w1[2] + p->w2[2]}, nxw[3];
    cross(p->n, ws, nxw);
    for (int d = 0; d < 3; d++)
        g[d] = p->v1[d] - p->v2[d] + 0.5 * nxw[d];
}

/* sum of the speeds: the scale of round-off in every velocity the rule touches */
static double speed_scale(const pair *p)
{
    return norm(p->v1) + norm(p->v2) + norm(p->w1) + norm(p->w2);
}

static double energy(const pair *p, double q)
{
    return 0.5 * (dot(p->v1, p->v1) + dot(p->v2, p->v2)) +
           0.125 * q * (dot(p->w1, p->w1) + dot(p->w2, p->w2));
}

/* Random rule parameters: eps in [0,1], mu in [0,2] or 0 or inf, beta0 in (-1,1], q in
 * [RG_MIN_Q, RG_MAX_Q];
 * beta_min in [-1, beta0] when with_floor, else -1; cohesion 0 or 10^[-3,1] when with_coh. */
static rg_params random_rule(int with_floor, int with_coh)
{
    rg_params p;
    rg_params_default(&p);
    double u = u01();
    p.eps = u < 0.05 ? 0.0 : u < 0.1 ? 1.0 : u01();
    u = u01();
    p.mu = u < 0.1 ? 0.0 : u < 0.2 ? INFINITY : 2.0 * u01();
    p.beta0 = u01() < 0.05 ? 1.0 : 1.0 - 2.0 * u01();
    u = u01();
    p.q = u < 0.1 ? 0.4 : u < 0.15 ? RG_MAX_Q : RG_MAX_Q - (RG_MAX_Q - RG_MIN_Q) * u01();
    p.beta_min = -1.0;
    if (with_floor) {
        u = u01();
        p.beta_min = u < 0.1 ? p.beta0 : -1.0 + (p.beta0 + 1.0) * u01();
    }
    p.cohesion = with_coh && u01() < 0.5 ? pow(10.0, uni(-3.0, 1.0)) : 0.0;
    return p;
}

/*
 * My evaluation of beta for normal component gn = n.g < 0 and tangential speed gt = |n x g| > 0:
 *   beta* = -1 + ((1+q)/q) mu [ (1+eps) |cot gamma| + 2 C |n.g|^(-1/5) / |g x n| ]
 *         (C = 0: eq. betagamma, beta* = -1 - ((1+q)/q)(1+eps) mu cot gamma, cot gamma < 0),
 *   beta  = max(beta_min, min(beta0, beta*))  (eq. betax with the floor), mu = inf: beta = beta0.
 * *bstar gets beta* (+inf for mu = inf).
 */
static double expected_beta(const rg_params *p, double gn, double gt, int *branch, double *bstar)
{
    if (isinf(p->mu)) {
        *bstar = INFINITY;
        *branch = RG_BRANCH_STICKING;
        return p->beta0;
    }
    double cot_abs = fabs(gn) / gt; /* |cos gamma / sin gamma| */
    double b = -1.0 + (1.0 + p->q) / p->q * p->mu *
                          ((1.0 + p->eps) * cot_abs + 2.0 * p->cohesion * pow(fabs(gn), -0.2) / gt);
    *bstar = b;
    if (b >= p->beta0) {
        *branch = RG_BRANCH_STICKING;
        return p->beta0;
    }
    if (b < p->beta_min) {
        *branch = RG_BRANCH_FLOORED;
        return p->beta_min;
    }
    *branch = RG_BRANCH_SLIDING;
    return b;
}

/*
 * Round-off bound for expected_beta: n.g and |n x g| carry absolute errors of order 1e-16 S
 * (S = speed_scale); propagated through beta* + 1 = K [(1+eps)|gn|/gt + 2 C |gn|^(-1/5)/gt],
 * with a generous factor.  (|gn|^(-1/5) is ill-conditioned for grazing collisions.)
 */
static double beta_tol(const rg_params *p, double gn, double gt, double s)
{
    if (isinf(p->mu))
        return 0.0;
    double k = (1.0 + p->q) / p->q * p->mu, an = fabs(gn);
    double coh = 2.0 * p->cohesion * pow(an, -0.2) / gt;
    return 1e-14 +
           1e-15 * s * k * ((1.0 + p->eps) * (1.0 + an / gt) / gt + coh * (0.2 / an + 1.0 / gt));
}

static int shown; /* failures printed in the current test */
#define EXPECT(cond, ...)                                                                        \
    do {                                                                                         \
        if (!(cond)) {                                                                           \
            harness_failures_in_test++;                                                          \
            if (shown++ < 6) {                                                                   \
                fprintf(stderr, "  %s:%d: %s: ", __FILE__, __LINE__, #cond);                     \
                fprintf(stderr, __VA_ARGS__);                                                    \
                fputc('\n', stderr);                                                             \
            }                                                                                    \
        }                                                                                        \
    } while (0)
#define PARAMS_FMT "eps=%.17g mu=%.17g beta0=%.17g beta_min=%.17g q=%.17g C=%.17g"
#define PARAMS_ARGS(p) (p).eps, (p).mu, (p).beta0, (p).beta_min, (p).q, (p).cohesion

static long n_pairs(void) { return harness_quick() ? 10000 : 100000; }

/* Run rg_collide on a copy; returns its code, *out gets the post-collisional pair. */
static int collide(const rg_params *p, const pair *in, pair *out, rg_collision *info)
{
    *out = *in;
    return rg_collide(p, out->n, out->v1, out->v2, out->w1, out->w2, info, NULL, 0);
}

/* Draw a random rule (floor and cohesion when asked) and pair a, collide it into b. */
static rg_params random_collision(int with_floor, int with_coh, pair *a, pair *b,
                                  rg_collision *info)
{
    rg_params p = random_rule(with_floor, with_coh);
    random_pair(a);
    int rc = collide(&p, a, b, info);
    EXPECT(rc == RG_OK, "rc=%d", rc);
    return p;
}

/*
 * Conservation laws (section 2, eq. freddy): v1' + v2' = v1 + v2 (m = 1), v1' - v1 = -(v2' - v2),
 * w1' - w1 = w2' - w2; angular momentum L = sum (r - O) x v + I w (I = q/4) about an arbitrary
 * point O with r1 - r2 = a n; energy E = sum v^2/2 + I w^2/2 never increases (|beta| <= 1,
 * eps <= 1).  All parameters random, floor and cohesion included.
 */
static void test_conservation(void)
{
    shown = 0;
    for (long i = 0; i < n_pairs(); i++) {
        pair a, b;
        rg_collision info;
        rg_params p = random_collision(1, 1, &a, &b, &info);
        double s = speed_scale(&a), tol = 1e-12 * s;
        double ra[3], rb[3]; /* r1 - O (O arbitrary) and r2 - O = r1 - O - a n */
        for (int d = 0; d < 3; d++) {
            ra[d] = uni(-20.0, 20.0);
            rb[d] = ra[d] - a.n[d];
        }
        double L0[3], L1[3], c1[3], c2[3], c3[3], c4[3];
        cross(ra, a.v1, c1);
        cross(rb, a.v2, c2);
        cross(ra, b.v1, c3);
        cross(rb, b.v2, c4);
        double I = 0.25 * p.q, ltol = tol * (1.0 + norm(ra) + norm(rb));
        for (int d = 0; d < 3; d++) {
            L0[d] = c1[d] + c2[d] + I * (a.w1[d] + a.w2[d]);
            L1[d] = c3[d] + c4[d] + I * (b.w1[d] + b.w2[d]);
            EXPECT(fabs((b.v1[d] + b.v2[d]) - (a.v1[d] + a.v2[d])) <= tol, "P_%d " PARAMS_FMT, d,
                   PARAMS_ARGS(p));
            EXPECT(fabs((b.v1[d] - a.v1[d]) + (b.v2[d] - a.v2[d])) <= tol, "dv_%d", d);
            EXPECT(fabs((b.w1[d] - a.w1[d]) - (b.w2[d] - a.w2[d])) <= tol, "dw_%d", d);
            EXPECT(fabs(L1[d] - L0[d]) <= ltol, "L_%d: %.17g vs %.17g " PARAMS_FMT, d, L1[d],
                   L0[d], PARAMS_ARGS(p));
        }
        double e0 = energy(&a, p.q), e1 = energy(&b, p.q);
        EXPECT(e1 <= e0 * (1.0 + 1e-12), "E %.17g -> %.17g " PARAMS_FMT, e0, e1, PARAMS_ARGS(p));
    }
}

/*
 * Eqs. rauku4 and rauku5: n.g' = -eps n.g and n x g' = -beta n x g, with beta = info.beta equal to
 * my evaluation of eqs. betagamma / betax with floor and cohesion (expected_beta); info.gamma is
 * the impact angle, cos gamma = n.g/|g| in [pi/2, pi]; the branch is the one whose beta applies;
 * the post-collisional velocities are those of eq. Deltas written in the paper's own form,
 * dv = -((1+eps)/2)(n.v12) n - eta n x (v12 x n + (a/2) w12), dw = (2 eta/(q a)) (n x v12 +
 * (a/2) n x (n x w12)), eta = q (1+beta)/(2(1+q)), w12 = w1 + w2.
 */
static void test_restitution(void)
{
    shown = 0;
    for (long i = 0; i < n_pairs(); i++) {
        pair a, b;
        rg_collision info;
        rg_params p = random_collision(1, 1, &a, &b, &info);
        double g[3], g1[3], nxg[3], nxg1[3];
        contact_velocity(&a, g);
        contact_velocity(&b, g1);
        cross(a.n, g, nxg);
        cross(a.n, g1, nxg1);
        double gn = dot(a.n, g), gt = norm(nxg), s = speed_scale(&a);
        int branch;
        double bstar, beta = expected_beta(&p, gn, gt, &branch, &bstar);
        double btol = beta_tol(&p, gn, gt, s);
        EXPECT(fabs(info.beta - beta) <= btol, "beta %.17g, expected %.17g " PARAMS_FMT,
               info.beta, beta, PARAMS_ARGS(p));
        int edge = fabs(bstar - p.beta0) <= btol || fabs(bstar - p.beta_min) <= btol;
        EXPECT(edge || info.branch == branch, "branch %d, expected %d (beta* %.17g) " PARAMS_FMT,
               info.branch, branch, bstar, PARAMS_ARGS(p));
        double gamma = atan2(gt, gn), sg = gt / norm(g);
        EXPECT(info.gamma >= PI / 2 && info.gamma <= PI, "gamma %.17g", info.gamma);
        EXPECT(fabs(info.gamma - gamma) <= 1e-12 + fmin(1e-14 / sg, 5e-8),
               "gamma %.17g, expected %.17g", info.gamma, gamma);
        EXPECT(fabs(cos(info.gamma) - gn / norm(g)) <= 1e-13, "cos gamma");
        double tol = 1e-12 * s;
        EXPECT(fabs(dot(a.n, g1) + p.eps * gn) <= tol, "n.g' %.17g, expected %.17g " PARAMS_FMT,
               dot(a.n, g1), -p.eps * gn, PARAMS_ARGS(p));
        double v12[3], w12[3], t1[3], t2[3], nxv[3], nxw[3], nxnxw[3];
        for (int d = 0; d < 3; d++) {
            EXPECT(fabs(nxg1[d] + info.beta * nxg[d]) <= tol, "n x g'_%d " PARAMS_FMT, d,
                   PARAMS_ARGS(p));
            v12[d] = a.v1[d] - a.v2[d];
            w12[d] = a.w1[d] + a.w2[d];
        }
        /* eq. Deltas, with the beta just verified (it may differ from mine by round-off) */
        double eta = p.q * (1.0 + info.beta) / (2.0 * (1.0 + p.q));
        cross(v12, a.n, t1);
        for (int d = 0; d < 3; d++)
            t1[d] += 0.5 * w12[d];
        cross(a.n, t1, t2);
        cross(a.n, v12, nxv);
        cross(a.n, w12, nxw);
        cross(a.n, nxw, nxnxw);
        double vn = dot(a.n, v12);
        for (int d = 0; d < 3; d++) {
            double dv = -0.5 * (1.0 + p.eps) * vn * a.n[d] - eta * t2[d];
            double dw = 2.0 * eta / p.q * (nxv[d] + 0.5 * nxnxw[d]);
            double dtol = tol * (1.0 + 1.0 / p.q);
            EXPECT(fabs(b.v1[d] - (a.v1[d] + dv)) <= dtol, "v1'_%d " PARAMS_FMT, d, PARAMS_ARGS(p));
            EXPECT(fabs(b.v2[d] - (a.v2[d] - dv)) <= dtol, "v2'_%d", d);
            EXPECT(fabs(b.w1[d] - (a.w1[d] + dw)) <= dtol, "w1'_%d " PARAMS_FMT, d, PARAMS_ARGS(p));
            EXPECT(fabs(b.w2[d] - (a.w2[d] + dw)) <= dtol, "w2'_%d", d);
        }
    }
}

/*
 * Eqs. gamma0x and betax in terms of angles (cohesion 0): with
 * cot gamma0 = -(q/(1+q)) (1+beta0)/((1+eps) mu), i.e. gamma0 = pi/2 + atan((q/(1+q))(1+beta0)/
 * ((1+eps) mu)), a collision slides (or is floored) iff gamma < gamma0 and sticks iff gamma >
 * gamma0; beta = max(beta_min, min(beta0, -1 - ((1+q)/q)(1+eps) mu cot gamma)).
 */
static void test_gamma0(void)
{
    shown = 0;
    for (long i = 0; i < n_pairs(); i++) {
        pair a, b;
        rg_collision info;
        rg_params p = random_collision(1, 0, &a, &b, &info);
        double g[3], nxg[3];
        contact_velocity(&a, g);
        cross(a.n, g, nxg);
        double gamma = atan2(norm(nxg), dot(a.n, g));
        double k = (p.q / (1.0 + p.q)) * (1.0 + p.beta0) / ((1.0 + p.eps) * p.mu);
        double gamma0 = PI / 2 + atan(k); /* mu = 0: k = inf, gamma0 = pi; mu = inf: pi/2 */
        if (fabs(gamma - gamma0) > 1e-9) {
            int slides = info.branch == RG_BRANCH_SLIDING || info.branch == RG_BRANCH_FLOORED;
            EXPECT(slides == (gamma < gamma0), "gamma %.17g gamma0 %.17g branch %d " PARAMS_FMT,
                   gamma, gamma0, info.branch, PARAMS_ARGS(p));
        }
        double bstar = isinf(p.mu) ? INFINITY
                                   : -1.0 - (1.0 + p.q) / p.q * (1.0 + p.eps) * p.mu / tan(gamma);
        double beta = fmax(p.beta_min, fmin(p.beta0, bstar));
        EXPECT(fabs(info.beta - beta) <= 1e-9 * (1.0 + fabs(bstar)),
               "beta %.17g expected %.17g " PARAMS_FMT, info.beta, beta, PARAMS_ARGS(p));
    }
}

/*
 * Coulomb's law (section 2, cohesion 0, beta_min = -1): the tangential impulse obeys
 * m |dv_t| <= mu m |dv_n|, with equality on the sliding branch (that is what eq. betagamma
 * expresses); dv_n = n.(v1' - v1), dv_t = (v1' - v1) - dv_n n.
 */
static void test_coulomb(void)
{
    shown = 0;
    long sliding = 0;
    for (long i = 0; i < n_pairs(); i++) {
        pair a, b;
        rg_collision info;
        rg_params p = random_collision(0, 0, &a, &b, &info);
        double dv[3] = {b.v1[0] - a.v1[0], b.v1[1] - a.v1[1], b.v1[2] - a.v1[2]};
        double dvn = dot(a.n, dv), dvt[3];
        for (int d = 0; d < 3; d++)
            dvt[d] = dv[d] - dvn * a.n[d];
        double t = norm(dvt), lim = p.mu * fabs(dvn);
        double tol = 1e-10 * (isinf(lim) ? 0.0 : lim) + 1e-14 * speed_scale(&a);
        EXPECT(info.branch != RG_BRANCH_FLOORED, "floored with beta_min = -1");
        EXPECT(t <= lim + tol, "|dv_t| %.17g > mu |dv_n| %.17g " PARAMS_FMT, t, lim,
               PARAMS_ARGS(p));
        if (info.branch == RG_BRANCH_SLIDING) {
            sliding++;
            EXPECT(fabs(t - lim) <= tol, "sliding: |dv_t| %.17g != mu |dv_n| %.17g " PARAMS_FMT,
                   t, lim, PARAMS_ARGS(p));
        }
    }
    EXPECT(sliding > n_pairs() / 10, "only %ld sliding collisions", sliding);
}

/*
 * Elastic limits: E = sum v^2/2 + I w^2/2 is conserved to 1e-12 relative for eps = 1 with
 * beta = -1 (mu = 0, smooth spheres: beta = min(beta0, -1) = -1) and with beta = +1 (beta0 = 1,
 * mu = inf; and beta_min = beta0 = 1, any mu).
 */
static void test_elastic(void)
{
    shown = 0;
    for (int c = 0; c < 3; c++) {
        for (long i = 0; i < n_pairs(); i++) {
            rg_params p = random_rule(0, 1);
            p.eps = 1.0;
            if (c == 0) {
                p.mu = 0.0;
            } else if (c == 1) {
                p.beta0 = 1.0;
                p.mu = INFINITY;
            } else {
                p.beta0 = p.beta_min = 1.0;
                p.mu = 2.0 * u01();
            }
            pair a, b;
            random_pair(&a);
            rg_collision info;
            collide(&p, &a, &b, &info);
            double e0 = energy(&a, p.q), e1 = energy(&b, p.q);
            EXPECT(fabs(e1 - e0) <= 1e-12 * e0, "case %d: E %.17g -> %.17g " PARAMS_FMT, c, e0,
                   e1, PARAMS_ARGS(p));
            EXPECT(info.beta == (c == 0 ? -1.0 : 1.0), "case %d: beta %.17g", c, info.beta);
        }
    }
}

/*
 * Roughness floor (section 4): beta(gamma) >= beta_min for every collision; a grazing collision
 * (gamma -> pi/2, where Coulomb's beta* -> -1) gets exactly beta_min on branch FLOORED when
 * beta* < beta_min; beta_min = beta0 gives constant beta = beta0 (caption of the beta_min figure).
 */
static void test_floor(void)
{
    shown = 0;
    for (long i = 0; i < n_pairs(); i++) {
        rg_params p = random_rule(0, 1);
        p.beta_min = -1.0 + (p.beta0 + 1.0) * uni(1e-3, 1.0);
        pair a, b;
        random_pair(&a);
        rg_collision info;
        collide(&p, &a, &b, &info);
        EXPECT(info.beta >= p.beta_min, "beta %.17g < beta_min " PARAMS_FMT, info.beta,
               PARAMS_ARGS(p));
        /* grazing, cohesion off, finite mu: beta* = -1 + O(1e-12) < beta_min */
        p.cohesion = 0.0;
        p.q = uni(0.05, RG_MAX_Q);
        if (isinf(p.mu))
            p.mu = 2.0 * u01();
        grazing_pair(&a, 1e-12);
        collide(&p, &a, &b, &info);
        EXPECT(info.beta == p.beta_min && info.branch == RG_BRANCH_FLOORED,
               "grazing: beta %.17g branch %d " PARAMS_FMT, info.beta, info.branch,
               PARAMS_ARGS(p));
        EXPECT(fabs(info.gamma - PI / 2) <= 1e-11, "grazing gamma %.17g", info.gamma);
        /* beta_min = beta0: constant beta */
        p.beta_min = p.beta0;
        random_pair(&a);
        collide(&p, &a, &b, &info);
        EXPECT(info.beta == p.beta0, "beta_min = beta0: beta %.17g " PARAMS_FMT, info.beta,
               PARAMS_ARGS(p));
    }
}

/*
 * Cohesion (section 4, NOTES.md).  Integrating |F_fric| = mu(|n.F_load| + F0) over the Hertz
 * contact time dt = a c^(-4/5) |n.g|^(-1/5) gives m|n x dv| = mu(m|n.dv| + F0 dt), with
 * F0 dt/m = C |n.g|^(-1/5).  Since m|n.dv| = ((1+eps)/2)|n.g| and m|n x dv| = eta |g_t|,
 * eta = q(1+beta)/(2(1+q)):
 *     beta* = -1 + ((1+q)/q) mu [(1+eps)|cot gamma| + 2C|n.g|^(-1/5)/|g x n|].
 * Checked: the impulse law itself (equality when sliding, <= when sticking); beta against my
 * evaluation; C = 0 gives back eq. betagamma; a grazing collision keeps beta > -1 (finite
 * beta(pi/2)) with cohesion but tends to -1 without.
 */
static void test_cohesion(void)
{
    shown = 0;
    long sliding = 0;
    for (long i = 0; i < n_pairs(); i++) {
        rg_params p = random_rule(0, 0);
        p.cohesion = pow(10.0, uni(-3.0, 1.0));
        if (isinf(p.mu) || p.mu < 0.01)
            p.mu = uni(0.01, 2.0);
        pair a, b;
        random_pair(&a);
        rg_collision info;
        collide(&p, &a, &b, &info);
        double g[3], nxg[3];
        contact_velocity(&a, g);
        cross(a.n, g, nxg);
        double gn = dot(a.n, g), gt = norm(nxg), s = speed_scale(&a);
        double dv[3] = {b.v1[0] - a.v1[0], b.v1[1] - a.v1[1], b.v1[2] - a.v1[2]};
        double dvn = dot(a.n, dv), dvt[3];
        for (int d = 0; d < 3; d++)
            dvt[d] = dv[d] - dvn * a.n[d];
        double t = norm(dvt), lim = p.mu * (fabs(dvn) + p.cohesion * pow(fabs(gn), -0.2));
        /* + round-off of |n.g|^(-1/5) when n.g is small against the speeds */
        double tol = 1e-10 * lim + 1e-14 * s +
                     p.mu * p.cohesion * pow(fabs(gn), -0.2) * 0.2e-15 * s / fabs(gn);
        EXPECT(t <= lim + tol, "|dv_t| %.17g > %.17g " PARAMS_FMT, t, lim, PARAMS_ARGS(p));
        if (info.branch == RG_BRANCH_SLIDING) {
            sliding++;
            EXPECT(fabs(t - lim) <= tol, "sliding: |dv_t| %.17g != %.17g gn %g gt %g S %g "
                   PARAMS_FMT, t, lim, gn, gt, s, PARAMS_ARGS(p));
        }
        int branch;
        double bstar, beta = expected_beta(&p, gn, gt, &branch, &bstar);
        EXPECT(fabs(info.beta - beta) <= beta_tol(&p, gn, gt, s), "beta %.17g expected %.17g",
               info.beta, beta);
        /* C = 0: eq. betagamma, beta = min(beta0, -1 - ((1+q)/q)(1+eps) mu cot gamma) */
        rg_params p0 = p;
        p0.cohesion = 0.0;
        collide(&p0, &a, &b, &info);
        double b0 = fmin(p.beta0, -1.0 - (1.0 + p.q) / p.q * (1.0 + p.eps) * p.mu * gn / gt);
        EXPECT(fabs(info.beta - b0) <= beta_tol(&p0, gn, gt, s), "C=0: beta %.17g expected %.17g",
               info.beta, b0);
        /* grazing (gamma = pi/2 + 1e-6): beta(pi/2) finite with cohesion, -> -1 without */
        grazing_pair(&a, 1e-6);
        contact_velocity(&a, g);
        cross(a.n, g, nxg);
        collide(&p, &a, &b, &info);
        beta = expected_beta(&p, dot(a.n, g), norm(nxg), &branch, &bstar);
        double gtol = beta_tol(&p, dot(a.n, g), norm(nxg), speed_scale(&a));
        EXPECT(info.beta + 1.0 >= fmin(1.0 + p.beta0, 1e-5) && fabs(info.beta - beta) <= gtol,
               "grazing with C: beta %.17g expected %.17g " PARAMS_FMT, info.beta, beta,
               PARAMS_ARGS(p));
        p0.q = fmax(p0.q, 0.05);
        collide(&p0, &a, &b, &info);
        EXPECT(info.beta < -1.0 + 1e-3, "grazing without C: beta %.17g", info.beta);
    }
    EXPECT(sliding > n_pairs() / 20, "only %ld sliding collisions", sliding);
}

/* A receding or touching pair (n.g = n.v12 >= 0) is left unchanged, gamma = pi/2 (roughgas.h). */
static void test_receding(void)
{
    shown = 0;
    for (long i = 0; i < n_pairs(); i++) {
        rg_params p = random_rule(1, 1);
        pair a, b;
        random_pair(&a);
        for (int d = 0; d < 3; d++)
            a.n[d] = -a.n[d];
        if (i % 10 == 0) { /* exactly n.v12 = 0 */
            a.n[0] = a.n[1] = 0.0;
            a.n[2] = 1.0;
            a.v1[2] = a.v2[2];
        }
        rg_collision info;
        int rc = collide(&p, &a, &b, &info);
        EXPECT(rc == RG_OK && memcmp(&a, &b, sizeof a) == 0, "receding pair changed, rc %d", rc);
        EXPECT(info.gamma == PI / 2, "receding gamma %.17g", info.gamma);
    }
}

/* The unit vector check: a non-unit n (any positive multiple) gives the result of the unit one. */
static void test_normalisation(void)
{
    shown = 0;
    const double scale[] = {1e-3, 0.5, 3.7, 1e4};
    for (long i = 0; i < n_pairs() / 10; i++) {
        rg_params p = random_rule(1, 1);
        pair a, b, c;
        random_pair(&a);
        rg_collision ia, ic;
        collide(&p, &a, &b, &ia);
        double tol = 1e-13 * speed_scale(&a);
        for (int k = 0; k < 4; k++) {
            pair s = a;
            for (int d = 0; d < 3; d++)
                s.n[d] *= scale[k];
            collide(&p, &s, &c, &ic);
            EXPECT(fabs(ic.beta - ia.beta) <= 1e-10 && fabs(ic.gamma - ia.gamma) <= 1e-7,
                   "scale %g: beta %.17g vs %.17g", scale[k], ic.beta, ia.beta);
            for (int d = 0; d < 3; d++)
                EXPECT(fabs(c.v1[d] - b.v1[d]) <= tol && fabs(c.v2[d] - b.v2[d]) <= tol &&
                           fabs(c.w1[d] - b.w1[d]) <= tol * (1 + 1 / p.q) &&
                           fabs(c.w2[d] - b.w2[d]) <= tol * (1 + 1 / p.q),
                       "scale %g: velocities differ", scale[k]);
        }
    }
}


/*
 * Argument errors (roughgas.h): NULL pointers and zero n give RG_ERR_ARG; each invalid rule
 * parameter gives RG_ERR_PARAM with a message naming it; velocities are untouched on error;
 * fields the rule does not use (N, phi, t_c, ...) are not checked; info and msg may be NULL.
 */
static void test_arguments(void)
{
    rg_params p;
    rg_params_default(&p);
    double n[3] = {0, 0, 1}, v1[3] = {0, 0, -1}, v2[3] = {0, 0, 1}, w1[3] = {1, 0, 0},
           w2[3] = {0, 1, 0};
    char msg[256];
    CHECK(rg_collide(NULL, n, v1, v2, w1, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(rg_collide(&p, NULL, v1, v2, w1, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(rg_collide(&p, n, NULL, v2, w1, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(rg_collide(&p, n, v1, NULL, w1, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(rg_collide(&p, n, v1, v2, NULL, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(rg_collide(&p, n, v1, v2, w1, NULL, NULL, msg, sizeof msg) == RG_ERR_ARG);
    double zero[3] = {0, 0, 0};
    CHECK(rg_collide(&p, zero, v1, v2, w1, w2, NULL, msg, sizeof msg) == RG_ERR_ARG);
    CHECK(v1[2] == -1.0 && v2[2] == 1.0 && w1[0] == 1.0 && w2[1] == 1.0);

    struct { const char *field; double *slot; double value; } bad[] = {
        {"eps", &p.eps, -0.1}, {"eps", &p.eps, 1.1}, {"eps", &p.eps, NAN},
        {"mu", &p.mu, -1.0}, {"mu", &p.mu, NAN}, {"mu", &p.mu, -INFINITY},
        {"beta0", &p.beta0, -1.0}, {"beta0", &p.beta0, 1.1}, {"beta0", &p.beta0, NAN},
        {"beta_min", &p.beta_min, -1.5}, {"beta_min", &p.beta_min, 0.5},
        {"beta_min", &p.beta_min, NAN}, {"cohesion", &p.cohesion, -1.0},
        {"cohesion", &p.cohesion, NAN}, {"cohesion", &p.cohesion, INFINITY},
        {"q", &p.q, 0.0}, {"q", &p.q, 1.5}, {"q", &p.q, NAN},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        rg_params_default(&p); /* beta0 = 0.44, so beta_min = 0.5 > beta0 */
        *bad[k].slot = bad[k].value;
        msg[0] = '\0';
        int rc = rg_collide(&p, n, v1, v2, w1, w2, NULL, msg, sizeof msg);
        if (rc != RG_ERR_PARAM || !names_field(msg, bad[k].field)) {
            fprintf(stderr, "  %s = %g: rc %d, msg \"%s\"\n", bad[k].field, bad[k].value, rc, msg);
            harness_failures_in_test++;
        }
        CHECK(rg_collide(&p, n, v1, v2, w1, w2, NULL, NULL, 0) == RG_ERR_PARAM);
        CHECK(v1[2] == -1.0 && v2[2] == 1.0 && w1[0] == 1.0 && w2[1] == 1.0);
    }
    /* fields outside the rule are ignored; info and msg may be NULL */
    rg_params_default(&p);
    p.n_particles = 0;
    p.volume_fraction = NAN;
    p.t_c = -1.0;
    p.tc_mode = 7;
    p.equilibration = -1.0;
    rg_collision info;
    CHECK(rg_collide(&p, n, v1, v2, w1, w2, &info, msg, sizeof msg) == RG_OK);
    CHECK(v1[2] > -1.0 && info.gamma > PI / 2);
    CHECK(rg_collide(&p, n, v1, v2, w1, w2, NULL, NULL, 0) == RG_OK);
}

/*
 * Huge finite mu is the mu = inf limit (beta = beta0 always, eq. betax with beta* -> inf): for
 * mu = 1e200, 1e300, 1e308 and DBL_MAX, with and without cohesion and floor, every random pair
 * collides bit for bit as with mu = inf (same velocities, gamma, beta and branch).  Where
 * ((1+q)/q)(1+eps) mu overflows, the folded rule is the constant one and holds no inf or NaN
 * (the cohesion weight would be inf * 0 = NaN).
 */
static void test_huge_mu(void)
{
    shown = 0;
    const double mus[] = {1e200, 1e300, 1e308, DBL_MAX};
    for (long i = 0; i < n_pairs() / 4; i++) {
        rg_params p = random_rule(i % 2 == 0, i % 3 == 0);
        p.mu = INFINITY;
        pair a, ref, got;
        random_pair(&a);
        rg_collision want, info;
        EXPECT(collide(&p, &a, &ref, &want) == RG_OK, "mu = inf");
        for (size_t k = 0; k < sizeof mus / sizeof mus[0]; k++) {
            p.mu = mus[k];
            EXPECT(collide(&p, &a, &got, &info) == RG_OK, "mu = %g", mus[k]);
            EXPECT(memcmp(&got, &ref, sizeof got) == 0 && info.gamma == want.gamma &&
                       info.beta == want.beta && info.branch == want.branch,
                   "mu = %g: beta %.17g (branch %d), with mu = inf %.17g " PARAMS_FMT, mus[k],
                   info.beta, info.branch, want.beta, PARAMS_ARGS(p));
        }
    }
    const double qs[] = {RG_MIN_Q, 0.4, RG_MAX_Q};
    for (size_t k = 0; k < 3; k++) {
        for (double mu = 1e300; mu < INFINITY; mu *= 10.0) {
            rg_rule r = rg_rule_make(0.9, mu, 0.5, -1.0, 0.0, qs[k]);
            double slope = (1.0 + qs[k]) / qs[k] * 1.9 * mu;
            CHECK(r.constant == !isfinite(slope));
            CHECK(isfinite(r.coulomb) && isfinite(r.cohesive));
        }
    }
}

int main(void)
{
    RUN(test_conservation);
    RUN(test_restitution);
    RUN(test_gamma0);
    RUN(test_coulomb);
    RUN(test_elastic);
    RUN(test_floor);
    RUN(test_cohesion);
    RUN(test_receding);
    RUN(test_normalisation);
    RUN(test_arguments);
    RUN(test_huge_mu);
    DONE();
}
