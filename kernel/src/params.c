/*
 * params.c -- parameter defaults and field-by-field validation.  Every message names the field
 * and its allowed range, so that a caller several layers up can show it as it is.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>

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

static int bad(char *msg, size_t len, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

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

/* The fields the collision rule uses: eps, mu, beta0, beta_min, cohesion, q. */
int rg_check_rule_params(const rg_params *p, char *msg, size_t len)
{
    if (!(p->q > 0.0 && p->q <= 1.0))
        return bad(msg, len, "q: must be in (0, 1], got %g", p->q);
    if (!(p->eps >= 0.0 && p->eps <= 1.0))
        return bad(msg, len, "eps: must be in [0, 1], got %g", p->eps);
    if (!(p->mu >= 0.0)) /* +inf allowed */
        return bad(msg, len, "mu: must be in [0, inf], got %g", p->mu);
    if (!(p->beta0 > -1.0 && p->beta0 <= 1.0))
        return bad(msg, len, "beta0: must be in (-1, 1], got %g", p->beta0);
    if (!(p->beta_min >= -1.0 && p->beta_min <= p->beta0))
        return bad(msg, len, "beta_min: must be in [-1, beta0] = [-1, %g], got %g", p->beta0,
                   p->beta_min);
    if (!(p->cohesion >= 0.0 && isfinite(p->cohesion)))
        return bad(msg, len, "cohesion: must be finite and >= 0, got %g", p->cohesion);
    return RG_OK;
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
    if (p->n_particles < 2 || p->n_particles > RG_MAX_PARTICLES)
        return bad(msg, len, "n_particles: must be in [2, %u], got %u", RG_MAX_PARTICLES,
                   p->n_particles);
    if (p->method != RG_METHOD_EDMD && p->method != RG_METHOD_DSMC)
        return bad(msg, len, "method: must be %d (edmd) or %d (dsmc), got %d", RG_METHOD_EDMD,
                   RG_METHOD_DSMC, p->method);
    if (p->method == RG_METHOD_DSMC) {
        if (!(p->volume_fraction > 0.0 && p->volume_fraction <= RG_DSMC_PHI_MAX))
            return bad(msg, len, "volume_fraction: must be in (0, %.6g] for the DSMC method, got %g",
                       RG_DSMC_PHI_MAX, p->volume_fraction);
    } else if (!(p->volume_fraction > 0.0 && p->volume_fraction <= rg_phi_max(p->n_particles))) {
        return bad(msg, len,
                   "volume_fraction: must be in (0, %.6g] for n_particles = %u (the initial "
                   "lattice must keep the spheres apart and the box edge must be >= 3 a), got %g",
                   rg_phi_max(p->n_particles), p->n_particles, p->volume_fraction);
    }
    int rc = rg_check_rule_params(p, msg, len);
    if (rc != RG_OK)
        return rc;
    if (!(p->t_c >= 0.0 && isfinite(p->t_c)))
        return bad(msg, len, "t_c: must be finite and >= 0, got %g", p->t_c);
    if (p->tc_mode != RG_TC_SMOOTH && p->tc_mode != RG_TC_ROUGH)
        return bad(msg, len, "tc_mode: must be %d (smooth) or %d (rough), got %d", RG_TC_SMOOTH,
                   RG_TC_ROUGH, p->tc_mode);
    if (p->seed > UINT32_MAX)
        return bad(msg, len, "seed: must be in [0, 4294967295] (mt19937 is seeded with 32 bits), "
                   "got %llu", (unsigned long long)p->seed);
    if (!(p->equilibration >= 0.0 && p->equilibration <= 1e6))
        return bad(msg, len, "equilibration: must be in [0, 1e6] collisions per particle, got %g",
                   p->equilibration);
    return RG_OK;
}
