/*
 * workloads.h -- the kernel benchmark's workloads, shared by rg-bench (bench.c) and
 * rg-interleave (interleave.c), so that both run exactly the same parameters.
 */
#ifndef RG_BENCH_WORKLOADS_H
#define RG_BENCH_WORKLOADS_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "roughgas.h"

typedef struct workload {
    const char *name;
    uint32_t n;
    double phi, eps, mu, beta0;
    double tau;              /* run to this tau, or ...                        */
    double per_particle;     /* ... this many collisions per particle (tau = 0) */
    int seeds;
    double equilibration;
    int method;
    int on_demand;           /* run only when named (it takes minutes)          */
} workload;

static const workload WORKLOADS[] = {
    {"paper", 3250, 0.101, 0.97, 0.092, 0.44, 1e5, 0.0, 4, 200.0, RG_METHOD_EDMD, 0},
    {"smooth2916", 2916, 0.1, 0.9, 0.0, 0.5, 0.0, 300.0, 3, 200.0, RG_METHOD_EDMD, 0},
    {"rough2916", 2916, 0.1, 0.9, INFINITY, 0.5, 0.0, 300.0, 3, 200.0, RG_METHOD_EDMD, 0},
    /* large systems: 20 collisions per particle of equilibration keep setup short while
       mixing the initial lattice order over some 20 cells */
    {"n1e5", 100000, 0.101, 0.97, 0.092, 0.44, 0.0, 20.0, 1, 20.0, RG_METHOD_EDMD, 0},
    {"n1e6", 1000000, 0.101, 0.97, 0.092, 0.44, 0.0, 20.0, 1, 20.0, RG_METHOD_EDMD, 0},
    /* the workloads of Smallenburg's EDMD benchmark (smooth, eps 0.9, phi 0.1, N = 4 k^3 as its
       FCC start needs; here the kernel's own preparation), equilibration + measured collisions
       per particle 4 + 40 and 2 + 4: docs/KERNEL_PERFORMANCE.md runs that code beside these */
    {"sb1e5", 97556, 0.1, 0.9, 0.0, 0.5, 0.0, 40.0, 1, 4.0, RG_METHOD_EDMD, 0},
    {"sb1e6", 1000188, 0.1, 0.9, 0.0, 0.5, 0.0, 4.0, 1, 2.0, RG_METHOD_EDMD, 0},
    /* 10^7 particles in at most 2 GB: on demand only (make bench-n1e7) */
    {"n1e7", 10000000, 0.101, 0.97, 0.092, 0.44, 0.0, 2.0, 1, 2.0, RG_METHOD_EDMD, 1},
    /* DSMC of the homogeneous Boltzmann-Enskog equation, soda-lime glass: accepted collisions
       per second (events are candidates) */
    {"dsmc1e4", 10000, 0.101, 0.97, 0.092, 0.44, 0.0, 400.0, 3, 0.0, RG_METHOD_DSMC, 0},
    {"dsmc1e6", 1000000, 0.101, 0.97, 0.092, 0.44, 0.0, 20.0, 1, 0.0, RG_METHOD_DSMC, 0},
};

#define N_WORKLOADS (sizeof WORKLOADS / sizeof WORKLOADS[0])

/* The workload called name, or NULL. */
static inline const workload *find_workload(const char *name)
{
    for (size_t i = 0; i < N_WORKLOADS; i++)
        if (strcmp(WORKLOADS[i].name, name) == 0)
            return &WORKLOADS[i];
    return NULL;
}

/* The workload's physical parameters and method on p (defaults first, from the library that
   will run them) with the given seed. */
static inline void workload_params(const workload *w, uint64_t seed, rg_params *p)
{
    p->n_particles = w->n;
    p->volume_fraction = w->phi;
    p->eps = w->eps;
    p->mu = w->mu;
    p->beta0 = w->beta0;
    p->equilibration = w->equilibration;
    p->method = w->method;
    p->seed = seed;
}

#endif /* RG_BENCH_WORKLOADS_H */
