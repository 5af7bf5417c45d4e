/*
 * run.c -- `make run` before the service exists: one paper case (soda-lime glass, eps = 0.97,
 * mu = 0.092, beta0 = 0.44, N = 3250, phi = 0.101) from tau = 0 to 1e4, printing T(tau), R(tau)
 * and the collision counts at log-spaced times.  Optional arguments: eps mu beta0 tau_max seed.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "roughgas.h"

int main(int argc, char **argv)
{
    rg_params p;
    rg_params_default(&p);
    double tau_max = 1e4;
    if (argc > 1) p.eps = atof(argv[1]);
    if (argc > 2) p.mu = atof(argv[2]);
    if (argc > 3) p.beta0 = atof(argv[3]);
    if (argc > 4) tau_max = atof(argv[4]);
    if (argc > 5) p.seed = (uint64_t)atoll(argv[5]);
    rg_sim *sim = NULL;
    int rc = rg_create(&sim, &p);
    if (rc == RG_OK)
        rc = rg_equilibrate(sim, NULL);
    if (rc != RG_OK) {
        fprintf(stderr, "rg_create, rg_equilibrate: %s: %s\n", rg_strerror(rc), rg_errmsg(sim));
        rg_free(sim);
        return 1;
    }
    printf("# roughgas %s  N=%u phi=%g eps=%g mu=%g beta0=%g\n", rg_version(), p.n_particles,
           p.volume_fraction, p.eps, p.mu, p.beta0);
    printf("# %12s %14s %14s %12s %10s %10s %10s\n", "tau", "T", "R", "coll/part", "sliding",
           "sticking", "tc_elastic");
    for (double e = -2.0; e <= log10(tau_max) + 1e-9; e += 0.25) {
        rc = rg_run_until(sim, pow(10.0, e), NULL);
        if (rc != RG_OK) {
            fprintf(stderr, "rg_run_until: %s: %s\n", rg_strerror(rc), rg_errmsg(sim));
            rg_free(sim);
            return 1;
        }
        rg_observables o;
        if (rg_observe(sim, &o) != RG_OK)
            break;
        printf("  %12.5g %14.6e %14.6e %12.2f %10llu %10llu %10llu\n", o.tau, o.T, o.R,
               o.collisions_per_particle, (unsigned long long)o.sliding,
               (unsigned long long)o.sticking, (unsigned long long)o.tc_elastic);
    }
    rg_free(sim);
    return 0;
}
