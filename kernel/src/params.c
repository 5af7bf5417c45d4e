/*
 * params.c -- parameter defaults and field-by-field validation.  Every message names the field
 * and its allowed range, so that a caller several layers up can show it as it is.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "internal.h"

void rg_params_default(rg_params *p)
{
    p->n_particles = 3250;
    p->volume_fraction = 0.101;
    p->q = 0.4;
    p->eps = 0.97;
    p->mu = 0.092;
    p->beta0 = 0.44;
    p->beta_min = -1.0;
    p->cohesion = 0.0;
    p->t_c = 1e-5;
    p->tc_mode = RG_TC_SMOOTH;
    p->equilibration = 200.0;
    p->seed = 1;
    p->method = RG_METHOD_EDMD;
}

/* Carnahan-Starling pair correlation at contact, g(a) = (1 - phi/2)/(1 - phi)^3. */
double rg_contact_g(double phi)
{
    double h = 1.0 - phi;
    return (1.0 - 0.5 * phi) / (h * h * h);
}

/* Edge of the cube holding n spheres of diameter 1 at volume fraction phi = (pi/6) n / V. */
double rg_box_length(uint32_t n, double phi)
{
    return cbrt(RG_PI * (double)n / (6.0 * phi));
}

/* The side k of the smallest simple-cubic lattice with k^3 >= n sites. */
uint32_t rg_lattice_side(uint32_t n)
{
    uint32_t k = (uint32_t)cbrt((double)n);
    while ((uint64_t)k * k * k < n)
        k++;
    while (k > 1 && (uint64_t)(k - 1) * (k - 1) * (k - 1) >= n)
        k--;
    return k;
}

/*
 * The largest volume fraction for n spheres: the lattice spacing L/k must be >= a (spheres apart)
 * and the box edge L >= 3 a (three cells per edge, so that each neighbour cell is one image).
 */
double rg_phi_max(uint32_t n)
{
    double k = (double)rg_lattice_side(n);
    double k_eff = fmax(k, 3.0);
    return RG_PI * (double)n / (6.0 * k_eff * k_eff * k_eff);
}

/* The smallest volume fraction for n spheres: the box edge L <= RG_MAX_BOX (roughgas.h). */
static double phi_min(uint32_t n)
{
    return RG_PI * (double)n / (6.0 * RG_MAX_BOX * RG_MAX_BOX * RG_MAX_BOX);
}

static int valid_n(uint32_t n) { return n >= 2 && n <= RG_MAX_PARTICLES; }

int rg_volume_fraction_range(uint32_t n, double *min, double *max)
{
    if (min == NULL || max == NULL)
        return RG_ERR_ARG;
    int ok = valid_n(n);
    *min = ok ? phi_min(n) : NAN;
    *max = ok ? rg_phi_max(n) : NAN;
    return ok ? RG_OK : RG_ERR_PARAM;
}

static int bad(char *msg, size_t len, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Write the detail text (the form of roughgas.h: "<field>: must be in <allowed>..., got ..."). */
static int bad(char *msg, size_t len, const char *fmt, ...)
{
    if (msg != NULL && len > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, len, fmt, ap);
        va_end(ap);
    }
    return RG_ERR_PARAM;
}

/*
 * x with 6 significant digits into buf, rounded towards the inside of the range it bounds (up
 * for a lower bound, down for an upper one), so that the number shown is itself accepted.
 * Rounding moves a value by at most 5e-6 of itself, so one step of that size inwards suffices.
 */
static const char *inward(char buf[32], double x, int lower)
{
    snprintf(buf, 32, "%.6g", x);
    double shown = strtod(buf, NULL);
    if (lower ? shown < x : shown > x)
        snprintf(buf, 32, "%.6g", x * (lower ? 1.0 + 5e-6 : 1.0 - 5e-6));
    return buf;
}

/* The fields the collision rule uses: eps, mu, beta0, beta_min, cohesion, q. */
int rg_check_rule_params(const rg_params *p, char *msg, size_t len)
{
    if (!(p->q >= RG_MIN_Q && p->q <= RG_MAX_Q))
        return bad(msg, len, "q: must be in [0.001, 2/3], got %g; q = 4 I/(m a^2) is 0.4 for a "
                   "homogeneous sphere and 2/3 for a thin shell", p->q);
    if (!(p->eps >= 0.0 && p->eps <= 1.0))
        return bad(msg, len, "eps: must be in [0, 1], got %g", p->eps);
    if (!(p->mu >= 0.0)) /* +inf allowed */
        return bad(msg, len, "mu: must be in [0, inf], got %g; inf means beta = beta0 always",
                   p->mu);
    if (!(p->beta0 > -1.0 && p->beta0 <= 1.0))
        return bad(msg, len, "beta0: must be in (-1, 1], got %g", p->beta0);
    if (!(p->beta_min >= -1.0 && p->beta_min <= p->beta0))
        return bad(msg, len, "beta_min: must be in [-1, %.15g] (that is [-1, beta0]), got %.15g",
                   p->beta0, p->beta_min);
    if (!(p->cohesion >= 0.0 && p->cohesion <= RG_MAX_COHESION))
        return bad(msg, len, "cohesion: must be in [0, 1e6], got %g", p->cohesion);
    return RG_OK;
}

static int check_volume_fraction(const rg_params *p, char *msg, size_t len)
{
    char a[32], b[32];
    if (p->method == RG_METHOD_DSMC) {
        if (p->volume_fraction >= RG_DSMC_PHI_MIN && p->volume_fraction <= RG_DSMC_PHI_MAX)
            return RG_OK;
        return bad(msg, len,
                   "volume_fraction: must be in [%s, %s] for method = %d (dsmc), got %g; the "
                   "range of the event-driven method over all N (DSMC places nothing)",
                   inward(a, RG_DSMC_PHI_MIN, 1), inward(b, RG_DSMC_PHI_MAX, 0), RG_METHOD_DSMC,
                   p->volume_fraction);
    }
    double lo = phi_min(p->n_particles), hi = rg_phi_max(p->n_particles);
    if (p->volume_fraction >= lo && p->volume_fraction <= hi)
        return RG_OK;
    return bad(msg, len,
               "volume_fraction: must be in [%s, %s] for n_particles = %u, got %g; the box edge "
               "(pi N/(6 phi))^(1/3) must lie in [3 a, %g a] and the initial lattice must keep "
               "the spheres apart", inward(a, lo, 1), inward(b, hi, 0), p->n_particles,
               p->volume_fraction, RG_MAX_BOX);
}

int rg_params_check(const rg_params *p, char *msg, size_t len)
{
    if (msg != NULL && len > 0)
        msg[0] = '\0';
    if (p == NULL) {
        if (msg != NULL && len > 0)
            snprintf(msg, len, "params: NULL");
        return RG_ERR_ARG;
    }
    if (!valid_n(p->n_particles))
        return bad(msg, len, "n_particles: must be in [2, %u], got %u", RG_MAX_PARTICLES,
                   p->n_particles);
    if (p->method != RG_METHOD_EDMD && p->method != RG_METHOD_DSMC)
        return bad(msg, len, "method: must be in {%d, %d} (%d = edmd, %d = dsmc), got %d",
                   RG_METHOD_EDMD, RG_METHOD_DSMC, RG_METHOD_EDMD, RG_METHOD_DSMC, p->method);
    int rc = check_volume_fraction(p, msg, len);
    if (rc != RG_OK)
        return rc;
    rc = rg_check_rule_params(p, msg, len);
    if (rc != RG_OK)
        return rc;
    if (!(p->t_c >= 0.0 && p->t_c <= RG_MAX_T_C))
        return bad(msg, len, "t_c: must be in [0, 1e6], got %g", p->t_c);
    if (p->tc_mode != RG_TC_SMOOTH && p->tc_mode != RG_TC_ROUGH)
        return bad(msg, len, "tc_mode: must be in {%d, %d} (%d = smooth, %d = rough), got %d",
                   RG_TC_SMOOTH, RG_TC_ROUGH, RG_TC_SMOOTH, RG_TC_ROUGH, p->tc_mode);
    if (p->seed > RG_MAX_SEED)
        return bad(msg, len, "seed: must be in [0, %u], got %llu; mt19937 is seeded with 32 bits",
                   RG_MAX_SEED, (unsigned long long)p->seed);
    if (!(p->equilibration >= 0.0 && p->equilibration <= RG_MAX_EQUILIBRATION))
        return bad(msg, len, "equilibration: must be in [0, 1e6] collisions per particle, got %g",
                   p->equilibration);
    return RG_OK;
}
