/*
 * interleave.c -- compare builds of the kernel on one workload, alternated in short slices in one
 * thread (`make bench-ab`).  On a shared host the rate of a whole run drifts by up to 45 % from
 * one run to the next (other guests), so runs one after the other cannot resolve a few per cent;
 * slices of a few milliseconds alternated in one thread see the same interference, and the
 * median of the per-slice time ratios resolves about 1 %.
 *
 * Usage: rg-interleave [-w WORKLOAD] [-n N] [-p COLLISIONS_PER_PARTICLE] [-e EQUILIBRATION]
 *                      [-s SEEDS] [-c SLICE_COLLISIONS] LIB.so LIB.so ...
 * Each library is a build of libroughgas.so (dlopen'ed with RTLD_LOCAL, so builds of the same
 * symbols stay apart).  The workload is one of rg-bench's (workloads.h; smooth2916 unless -w
 * names another), its N, collisions per particle, equilibration and seeds adjustable.  Each seed
 * runs every build from its own equilibrated state, SLICE collisions at a time in rotated order;
 * the thread's CPU
 * time of each slice is recorded.  Printed per build: collisions per CPU second over all slices,
 * and the quartiles of (first build's slice time) / (its slice time): > 1 is faster.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "roughgas.h"
#include "workloads.h"

#define MAX_LIBS 8

typedef struct build {
    const char *path;
    void (*params_default)(rg_params *);
    int (*create)(rg_sim **, const rg_params *);
    int (*equilibrate)(rg_sim *, rg_budget *);
    int (*run_until)(rg_sim *, double, rg_budget *);
    const char *(*errmsg)(const rg_sim *);
    void (*free)(rg_sim *);
    double cpu_s;
    double *ratios;
} build;

static double thread_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Resolve one library's entry points; 0 on success. */
static int load(build *b, const char *path)
{
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        fprintf(stderr, "rg-interleave: %s\n", dlerror());
        return 1;
    }
    b->path = path;
    *(void **)&b->params_default = dlsym(h, "rg_params_default");
    *(void **)&b->create = dlsym(h, "rg_create");
    *(void **)&b->equilibrate = dlsym(h, "rg_equilibrate");
    *(void **)&b->run_until = dlsym(h, "rg_run_until");
    *(void **)&b->errmsg = dlsym(h, "rg_errmsg");
    *(void **)&b->free = dlsym(h, "rg_free");
    if (!b->params_default || !b->create || !b->equilibrate || !b->run_until || !b->errmsg ||
        !b->free) {
        fprintf(stderr, "rg-interleave: %s is not a build of libroughgas\n", path);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    workload w = *find_workload("smooth2916");
    long slice = 20000;
    int opt;
    while ((opt = getopt(argc, argv, "w:n:p:e:s:c:")) != -1) {
        switch (opt) {
        case 'w': {
            const workload *named = find_workload(optarg);
            if (named == NULL) {
                fprintf(stderr, "rg-interleave: no workload %s (kernel/bench/workloads.h)\n",
                        optarg);
                return 2;
            }
            w = *named;
            break;
        }
        case 'n': w.n = (uint32_t)strtoul(optarg, NULL, 10); break;
        case 'p': w.per_particle = strtod(optarg, NULL); break;
        case 'e': w.equilibration = strtod(optarg, NULL); break;
        case 's': w.seeds = atoi(optarg); break;
        case 'c': slice = atol(optarg); break;
        default: return 2;
        }
    }
    int nb = argc - optind;
    if (nb < 2 || nb > MAX_LIBS || w.n < 8 || w.seeds < 1 || slice < 1 ||
        !(w.per_particle > 0.0)) {
        fprintf(stderr, "usage: rg-interleave [-w workload] [-n N] [-p per_particle] "
                        "[-e equilibration] [-s seeds] [-c slice] LIB.so LIB.so ... (2 to %d; "
                        "a workload run to a tau needs -p)\n", MAX_LIBS);
        return 2;
    }
    const uint32_t n = w.n;
    const int seeds = w.seeds;
    build b[MAX_LIBS];
    memset(b, 0, sizeof b);
    const long per_seed = (long)(w.per_particle * n / 2.0);
    const long max_slices = seeds * (per_seed / slice + 1);
    for (int k = 0; k < nb; k++) {
        if (load(&b[k], argv[optind + k]))
            return 1;
        b[k].ratios = calloc((size_t)max_slices, sizeof(double));
        if (b[k].ratios == NULL)
            return 1;
    }
    long nslices = 0, collisions = 0;
    for (int seed = 1; seed <= seeds; seed++) {
        rg_sim *sim[MAX_LIBS] = {NULL};
        for (int k = 0; k < nb; k++) {
            rg_params p;
            b[k].params_default(&p);
            workload_params(&w, (uint64_t)seed, &p);
            if (b[k].create(&sim[k], &p) != RG_OK || b[k].equilibrate(sim[k], NULL) != RG_OK) {
                fprintf(stderr, "rg-interleave: %s: %s\n", b[k].path, b[k].errmsg(sim[k]));
                return 1;
            }
        }
        for (long done = 0; done < per_seed; done += slice, nslices++) {
            double t[MAX_LIBS];
            for (int q = 0; q < nb; q++) {
                int k = (int)((q + nslices) % nb);
                rg_budget budget = {.max_collisions = (uint64_t)slice};
                double c0 = thread_cpu_s();
                if (b[k].run_until(sim[k], 1e300, &budget) < 0) {
                    fprintf(stderr, "rg-interleave: %s: %s\n", b[k].path, b[k].errmsg(sim[k]));
                    return 1;
                }
                t[k] = thread_cpu_s() - c0;
                b[k].cpu_s += t[k];
            }
            for (int k = 0; k < nb; k++)
                b[k].ratios[nslices] = t[0] / t[k];
            collisions += slice;
        }
        for (int k = 0; k < nb; k++)
            b[k].free(sim[k]);
    }
    printf("%s: N %u, %g collisions per particle, %d seeds, %ld slices of %ld collisions\n",
           w.name, n, w.per_particle, seeds, nslices, slice);
    for (int k = 0; k < nb; k++) {
        qsort(b[k].ratios, (size_t)nslices, sizeof(double), by_value);
        printf("%-44s %9.0f collisions/CPU s   speed vs first: median %.3f (quartiles %.3f to "
               "%.3f)\n", b[k].path, (double)collisions / b[k].cpu_s,
               b[k].ratios[nslices / 2], b[k].ratios[nslices / 4], b[k].ratios[3 * nslices / 4]);
        free(b[k].ratios);
    }
    return 0;
}
