/*
 * init.c -- preparation as in the paper's section 3.2: spheres on a regular lattice, Maxwell-
 * Boltzmann velocities with zero total momentum rescaled to T_tr = 1 exactly (shared with the
 * DSMC method), no rotation.
 * (Equilibration, which follows, is rg_equilibrate's: sim.c, through the event loop.)
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_randist.h>

#include "internal.h"

/*
 * Maxwell-Boltzmann velocities for n particles, particle i's at v[i * stride .. i * stride + 2]:
 * three standard Gaussians each, the mean subtracted (zero total momentum) and all rescaled to
 * T_tr = 1 exactly.  Shared by both methods.
 */
void rg_draw_velocities(gsl_rng *rng, double *v, size_t stride, uint32_t n)
{
    double mean[3] = {0.0, 0.0, 0.0};
    for (uint32_t i = 0; i < n; i++) {
        double *vi = v + (size_t)i * stride;
        for (int d = 0; d < 3; d++) {
            vi[d] = gsl_ran_gaussian(rng, 1.0);
            mean[d] += vi[d];
        }
    }
    double sum2 = 0.0;
    for (int d = 0; d < 3; d++)
        mean[d] /= (double)n;
    for (uint32_t i = 0; i < n; i++) {
        double *vi = v + (size_t)i * stride;
        for (int d = 0; d < 3; d++) {
            vi[d] -= mean[d];
            sum2 += vi[d] * vi[d];
        }
    }
    /* (3/2) T_tr = (1/N) sum (m/2) v^2  =>  T_tr = sum v^2 / (3 N) */
    double scale = sqrt(3.0 * (double)n / sum2);
    for (uint32_t i = 0; i < n; i++) {
        double *vi = v + (size_t)i * stride;
        for (int d = 0; d < 3; d++)
            vi[d] *= scale;
    }
}

/*
 * Place the N spheres on N sites, chosen uniformly at random, of the smallest simple-cubic lattice
 * with k^3 >= N sites (spacing L/k >= a by validation), and draw their velocities.
 */
int rg_init_state(rg_sim *s, gsl_rng *rng)
{
    const uint32_t n = s->n;
    const uint32_t k = rg_lattice_side(n);
    const size_t sites = (size_t)k * k * k;
    const double spacing = s->cells.box / (double)k;
    uint32_t *all = malloc(sites * sizeof *all);
    uint32_t *chosen = malloc((size_t)n * sizeof *chosen);
    int rc = RG_OK;
    if (all == NULL || chosen == NULL) {
        rc = rg_fail(s, RG_ERR_NOMEM, "no memory for the %zu lattice sites", sites);
        goto out;
    }
    for (size_t i = 0; i < sites; i++)
        all[i] = (uint32_t)i;
    /* n <= sites by construction of k, as gsl_ran_choose requires */
    gsl_ran_choose(rng, chosen, n, all, sites, sizeof *all);

    for (uint32_t i = 0; i < n; i++) {
        rg_particle *p = &s->p[i];
        uint32_t site = chosen[i];
        uint32_t ix = site % k, iy = (site / k) % k, iz = site / (k * k);
        p->x[0] = ((double)ix + 0.5) * spacing;
        p->x[1] = ((double)iy + 0.5) * spacing;
        p->x[2] = ((double)iz + 0.5) * spacing;
        p->t = 0.0;
        p->ncoll = 0;
        memset(s->pred[i].w, 0, sizeof s->pred[i].w);
        s->pred[i].t_last = -INFINITY;
    }
    rg_draw_velocities(rng, s->p[0].v, sizeof s->p[0] / sizeof(double), n);
    for (uint32_t i = 0; i < n; i++)
        rg_engine_file(s, i);
out:
    free(all);
    free(chosen);
    return rc;
}
