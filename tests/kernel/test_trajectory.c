/*
 * test_trajectory.c -- the kernel's trajectories against a stored fixture, bit for bit.
 *
 * tests/kernel/data/trajectories.txt was written by this program (RG_FIXTURE_WRITE=path) with
 * kernel 0.3.0 (since a cell crossing keeps a prediction of no collision, issue 16).  For each
 * case (smooth, Coulomb friction, constant beta with the rough t_c rule, cohesion with the
 * roughness floor, no equilibration) it holds T, R, the collision and event counters and a digest
 * of the full state (positions, velocities, angular velocities: FNV-1a 64 over their bytes, as
 * rg_get_state lays them out) at tau = 0 (just after equilibration) and at tau = 1, 10, 100.
 * Floats are written as hex floats, so the comparison is exact.
 *
 * The check reproduces every line exactly, and reproduces it again when the run is cut into small
 * chunks, which must not perturb the trajectory.
 *
 * Line format (one "case" line, then its "at" lines):
 *   case NAME n_particles volume_fraction q eps mu beta0 beta_min cohesion t_c tc_mode
 *        equilibration seed
 *   at NAME tau T R collisions events sliding sticking floored tc_elastic digest
 */
#include <inttypes.h>

#include "harness.h"
#include "roughgas.h"

#define FIXTURE "tests/kernel/data/trajectories.txt"
#define MAX_CASES 8
#define MAX_TAUS 4

static const double TAUS[MAX_TAUS] = {0.0, 1.0, 10.0, 100.0};

typedef struct fixture_case {
    char name[32];
    rg_params p;
} fixture_case;

typedef struct point {
    double tau, T, R;
    uint64_t collisions, events, sliding, sticking, floored, tc_elastic, digest;
} point;

static rg_params make_case(uint32_t n, double phi, double eps, double mu, double beta0,
                           double beta_min, double cohesion, double t_c, int tc_mode,
                           double equilibration, uint64_t seed)
{
    rg_params p;
    rg_params_default(&p);
    p.n_particles = n;
    p.volume_fraction = phi;
    p.eps = eps;
    p.mu = mu;
    p.beta0 = beta0;
    p.beta_min = beta_min;
    p.cohesion = cohesion;
    p.t_c = t_c;
    p.tc_mode = tc_mode;
    p.equilibration = equilibration;
    p.seed = seed;
    return p;
}

static size_t builtin_cases(fixture_case *out)
{
    const fixture_case cases[] = {
        {"smooth", make_case(500, 0.101, 0.9, 0.0, 0.44, -1.0, 0.0, 1e-5, RG_TC_SMOOTH, 20, 1)},
        {"coulomb",
         make_case(500, 0.101, 0.97, 0.092, 0.44, -1.0, 0.0, 1e-5, RG_TC_SMOOTH, 20, 2)},
        {"rough",
         make_case(500, 0.2, 0.9, INFINITY, 0.5, -1.0, 0.0, 1e-3, RG_TC_ROUGH, 20, 3)},
        {"cohesive", make_case(500, 0.101, 0.9, 0.3, 0.5, -0.5, 0.3, 0.0, RG_TC_SMOOTH, 20, 4)},
        {"cold_start", make_case(64, 0.3, 0.5, 0.2, 0.3, -1.0, 0.0, 1e-5, RG_TC_SMOOTH, 0, 5)},
    };
    size_t n = sizeof cases / sizeof cases[0];
    memcpy(out, cases, sizeof cases);
    return n;
}

static uint64_t fnv1a(uint64_t h, const void *data, size_t bytes)
{
    const unsigned char *b = data;
    for (size_t i = 0; i < bytes; i++) {
        h ^= b[i];
        h *= 1099511628211ull;
    }
    return h;
}

/* The observables and the state digest of s at its current time. */
static int measure(const rg_sim *s, uint32_t n, point *pt)
{
    rg_observables o;
    size_t len = 3 * (size_t)n;
    double *x = malloc(len * sizeof *x), *v = malloc(len * sizeof *v), *w = malloc(len * sizeof *w);
    int rc = x == NULL || v == NULL || w == NULL ? RG_ERR_NOMEM : rg_observe(s, &o);
    if (rc == RG_OK)
        rc = rg_get_state(s, x, v, w, len);
    if (rc == RG_OK) {
        uint64_t h = 14695981039346656037ull;
        h = fnv1a(h, x, len * sizeof *x);
        h = fnv1a(h, v, len * sizeof *v);
        h = fnv1a(h, w, len * sizeof *w);
        *pt = (point){o.tau,        o.T,       o.R,        o.collisions, o.events, o.sliding,
                      o.sticking,   o.floored, o.tc_elastic, h};
    }
    free(x);
    free(v);
    free(w);
    return rc;
}

/*
 * Run case p to each of TAUS, equilibrating in chunks of `chunk` events and running in chunks of
 * `chunk` collisions (0: in one call each), and measure at each.  Returns RG_OK or the first error.
 */
static int run_case(const rg_params *p, uint64_t chunk, point pts[MAX_TAUS])
{
    rg_sim *s = NULL;
    int rc = rg_create(&s, p);
    rg_budget budget = {.max_events = chunk}, run_budget = {.max_collisions = chunk};
    if (rc == RG_OK)
        while ((rc = rg_equilibrate(s, &budget)) == RG_PARTIAL)
            ;
    for (int k = 0; k < MAX_TAUS && rc == RG_OK; k++) {
        while ((rc = rg_run_until(s, TAUS[k], &run_budget)) == RG_PARTIAL)
            ;
        if (rc == RG_OK)
            rc = measure(s, p->n_particles, &pts[k]);
    }
    if (rc != RG_OK)
        fprintf(stderr, "  %s: %s\n", rg_strerror(rc), rg_errmsg(s));
    rg_free(s);
    return rc;
}

/* The fixture to read: RG_FIXTURE_WRITE when writing one, else RG_FIXTURE, else the stored one. */
static const char *fixture_path(void)
{
    const char *write = getenv("RG_FIXTURE_WRITE"), *read = getenv("RG_FIXTURE");
    return write != NULL ? write : read != NULL ? read : FIXTURE;
}

/* RG_FIXTURE_WRITE=path: run the built-in cases and write what they give to path. */
static void test_write_fixture(void)
{
    const char *path = fixture_path();
    fixture_case cases[MAX_CASES];
    size_t nc = builtin_cases(cases);
    FILE *f = fopen(path, "w");
    CHECK(f != NULL);
    if (f == NULL)
        return;
    fprintf(f, "# roughgas trajectory fixture, written by tests/kernel/test_trajectory.c with "
               "kernel %s; see there for the format\n", rg_version());
    for (size_t c = 0; c < nc; c++) {
        const rg_params *p = &cases[c].p;
        fprintf(f, "case %s %" PRIu32 " %a %a %a %a %a %a %a %a %d %a %" PRIu64 "\n",
                cases[c].name, p->n_particles, p->volume_fraction, p->q, p->eps, p->mu, p->beta0,
                p->beta_min, p->cohesion, p->t_c, p->tc_mode, p->equilibration, p->seed);
        point pts[MAX_TAUS];
        CHECK(run_case(p, 0, pts) == RG_OK);
        for (int k = 0; k < MAX_TAUS; k++)
            fprintf(f, "at %s %a %a %a %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64
                       " %" PRIu64 " %016" PRIx64 "\n",
                    cases[c].name, pts[k].tau, pts[k].T, pts[k].R, pts[k].collisions,
                    pts[k].events, pts[k].sliding, pts[k].sticking, pts[k].floored,
                    pts[k].tc_elastic, pts[k].digest);
    }
    CHECK(fclose(f) == 0);
    printf("  fixture written to %s\n", path);
}

/* The fixture's cases and points; returns the number of cases (0 on a parse error). */
static size_t read_fixture(const char *path, fixture_case cases[MAX_CASES],
                           point pts[MAX_CASES][MAX_TAUS])
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "  cannot open %s\n", path);
        return 0;
    }
    char line[1024], name[32];
    size_t nc = 0;
    int k = 0, ok = 1;
    while (ok && fgets(line, sizeof line, f) != NULL) {
        if (line[0] == '#')
            continue;
        if (strncmp(line, "case ", 5) == 0 && nc < MAX_CASES) {
            rg_params *p = &cases[nc].p;
            rg_params_default(p);
            ok = sscanf(line, "case %31s %" SCNu32 " %la %la %la %la %la %la %la %la %d %la %" SCNu64,
                        cases[nc].name, &p->n_particles, &p->volume_fraction, &p->q, &p->eps,
                        &p->mu, &p->beta0, &p->beta_min, &p->cohesion, &p->t_c, &p->tc_mode,
                        &p->equilibration, &p->seed) == 13;
            nc++;
            k = 0;
        } else if (strncmp(line, "at ", 3) == 0 && nc > 0 && k < MAX_TAUS) {
            point *pt = &pts[nc - 1][k++];
            ok = sscanf(line, "at %31s %la %la %la %" SCNu64 " %" SCNu64 " %" SCNu64 " %" SCNu64
                              " %" SCNu64 " %" SCNu64 " %" SCNx64,
                        name, &pt->tau, &pt->T, &pt->R, &pt->collisions, &pt->events,
                        &pt->sliding, &pt->sticking, &pt->floored, &pt->tc_elastic,
                        &pt->digest) == 11 &&
                 strcmp(name, cases[nc - 1].name) == 0;
        } else {
            ok = 0;
        }
    }
    fclose(f);
    if (!ok)
        fprintf(stderr, "  %s: cannot parse \"%s\"\n", path, line);
    return ok ? nc : 0;
}

static int same_point(const point *a, const point *b)
{
    return a->tau == b->tau && a->T == b->T && a->R == b->R && a->collisions == b->collisions &&
           a->events == b->events && a->sliding == b->sliding && a->sticking == b->sticking &&
           a->floored == b->floored && a->tc_elastic == b->tc_elastic && a->digest == b->digest;
}

/* Every case of the fixture, run straight and in chunks of 37 collisions, bit for bit. */
static void test_fixture(void)
{
    fixture_case cases[MAX_CASES], builtin[MAX_CASES];
    point want[MAX_CASES][MAX_TAUS];
    size_t nc = read_fixture(fixture_path(), cases, want);
    CHECK(nc > 0 && nc == builtin_cases(builtin));
    for (size_t c = 0; c < nc; c++) {
        for (int chunked = 0; chunked < 2; chunked++) {
            point got[MAX_TAUS];
            if (run_case(&cases[c].p, chunked ? 37 : 0, got) != RG_OK) {
                harness_failures_in_test++;
                continue;
            }
            for (int k = 0; k < MAX_TAUS; k++) {
                if (!same_point(&got[k], &want[c][k])) {
                    fprintf(stderr, "  %s%s at tau %g: T %a R %a collisions %" PRIu64
                            " digest %016" PRIx64 ", fixture T %a R %a collisions %" PRIu64
                            " digest %016" PRIx64 "\n", cases[c].name, chunked ? " (chunked)" : "",
                            TAUS[k], got[k].T, got[k].R, got[k].collisions, got[k].digest,
                            want[c][k].T, want[c][k].R, want[c][k].collisions, want[c][k].digest);
                    harness_failures_in_test++;
                }
            }
        }
    }
}

int main(void)
{
#if defined(__AVX2__)
    printf("scan: AVX2 (candidates in vector lanes)\n");
#else
    printf("scan: scalar\n");
#endif
    if (getenv("RG_FIXTURE_WRITE") != NULL)
        RUN(test_write_fixture);
    RUN(test_fixture);
    DONE();
}
