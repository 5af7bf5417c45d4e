/*
 * bench.c -- the kernel benchmark behind `make bench`.  One JSON line per workload with the keys
 * workload, n_particles, volume_fraction, collisions, events, wall_s, collisions_per_s,
 * events_per_s, bytes_per_particle (plus seeds, setup_s and peak_rss_mb, the process's peak
 * resident memory so far).  Wall time is one core's, measured
 * around rg_run_until only: creation and equilibration are excluded (reported as setup_s).
 * cpu_s and collisions_per_cpu_s count the process's CPU time over the same stretch: on a loaded
 * machine they say what the wall time cannot (the time the process was not running is left out;
 * what other processes do to the caches is not).  The
 * dsmc workloads run the DSMC method, whose events are its candidate pairs.
 *
 * Usage: rg-bench [WORKLOAD ...]   (default: all workloads but the on-demand n1e7)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <sys/resource.h>

#include "roughgas.h"
#include "workloads.h"

static double clock_s(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now_s(void) { return clock_s(CLOCK_MONOTONIC); }

/* The process's peak resident memory so far, in bytes (0 if unknown). */
static double peak_rss(void)
{
    struct rusage ru;
    return getrusage(RUSAGE_SELF, &ru) == 0 ? (double)ru.ru_maxrss * 1024.0 : 0.0;
}

static int run(const workload *w)
{
    uint64_t collisions = 0, events = 0;
    double wall = 0.0, cpu = 0.0, setup = 0.0, bytes = 0.0;
    for (int seed = 1; seed <= w->seeds; seed++) {
        rg_params p;
        rg_params_default(&p);
        workload_params(w, (uint64_t)seed, &p);
        rg_sim *sim = NULL;
        double t0 = now_s();
        int rc = rg_create(&sim, &p);
        if (rc == RG_OK)
            rc = rg_equilibrate(sim, NULL);
        if (rc != RG_OK) {
            fprintf(stderr, "%s: rg_create, rg_equilibrate: %s\n", w->name, rg_errmsg(sim));
            rg_free(sim);
            return 1;
        }
        double t1 = now_s(), c1 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        if (w->per_particle > 0.0) {
            uint64_t budget = (uint64_t)(w->per_particle * w->n / 2.0);
            rc = rg_run_until(sim, 1e300, &(rg_budget){.max_collisions = budget});
        } else {
            rc = rg_run_until(sim, w->tau, NULL);
        }
        double t2 = now_s(), c2 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        if (rc < 0) {
            fprintf(stderr, "%s: rg_run_until: %s\n", w->name, rg_errmsg(sim));
            rg_free(sim);
            return 1;
        }
        rg_observables o;
        rg_info info;
        if (rg_observe(sim, &o) != RG_OK || rg_get_info(sim, &info) != RG_OK) {
            rg_free(sim);
            return 1;
        }
        collisions += o.collisions;
        events += o.events;
        setup += t1 - t0;
        wall += t2 - t1;
        cpu += c2 - c1;
        bytes = (double)info.bytes / (double)w->n;
        rg_free(sim);
    }
    printf("{\"workload\": \"%s\", \"n_particles\": %u, \"volume_fraction\": %g, "
           "\"collisions\": %llu, \"events\": %llu, \"wall_s\": %.4f, "
           "\"collisions_per_s\": %.0f, \"events_per_s\": %.0f, \"bytes_per_particle\": %.1f, "
           "\"seeds\": %d, \"setup_s\": %.3f, \"cpu_s\": %.4f, \"collisions_per_cpu_s\": %.0f, "
           "\"peak_rss_mb\": %.1f}\n",
           w->name, w->n, w->phi, (unsigned long long)collisions, (unsigned long long)events,
           wall, (double)collisions / wall, (double)events / wall, bytes, w->seeds, setup, cpu,
           (double)collisions / cpu, peak_rss() / 1048576.0);
    fflush(stdout);
    return 0;
}

int main(int argc, char **argv)
{
    int status = 0;
    for (size_t i = 0; i < N_WORKLOADS; i++) {
        int wanted = argc < 2 && !WORKLOADS[i].on_demand;
        for (int a = 1; a < argc; a++)
            wanted |= strcmp(argv[a], WORKLOADS[i].name) == 0;
        if (wanted)
            status |= run(&WORKLOADS[i]);
    }
    return status;
}
