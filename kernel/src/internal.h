/*
 * internal.h -- the handle's layout and the functions the kernel's source files share.
 * Nothing here is part of the public API.
 */
#ifndef RG_INTERNAL_H
#define RG_INTERNAL_H

#include <stdint.h>
#include <stdio.h>

#include <gsl/gsl_rng.h>

#include "roughgas.h"
#include "collide.h"
#include "dsmc.h"
#include "queue.h"

#define RG_MSG_LEN 256
#define RG_PI 3.14159265358979323846

/*
 * The hot data of one sphere: position at its own time stamp t (Lubachevsky's delayed update: the
 * true position at time s is x + v (s - t)), velocity, the next particle of its cell's list and
 * its collision counter, which marks predictions made with its old velocity as stale.  64 bytes,
 * one cache line: a neighbourhood scan reads one line per candidate, its link included.
 */
typedef struct rg_particle {
    double x[3];
    double v[3];
    double t;
    uint32_t next;  /* next particle in the same cell, or the sentinel n */
    uint32_t ncoll;
} rg_particle;

/*
 * A particle's predictions, and the state that only its own events touch (angular velocity,
 * time of its previous collision): one 64-byte line beside the hot record, so that an event
 * touches two lines of its particle and never a third.  Only the earliest event of each particle
 * is queued (its key is min(t_coll, t_cross)); the collision prediction is kept across cell
 * crossings so that a crossing only has to look into the newly adjacent cells.
 */
typedef struct rg_prediction {
    double t_coll;          /* predicted collision time, INFINITY if none            */
    double t_cross;         /* time of the next cell-boundary crossing               */
    uint32_t partner;       /* the collision partner                                 */
    uint32_t partner_ncoll; /* the partner's counter when predicted (stale if changed) */
    uint32_t place;         /* its cell (rg_pack_cell) | the face of the next crossing,
                               dimension * 2 + (1 if upward), << RG_CELL_BITS          */
    uint32_t last_partner;  /* partner of the particle's previous collision          */
    double w[3];            /* angular velocity                                      */
    double t_last;          /* time of the previous collision (t_c rule)             */
} rg_prediction;

_Static_assert(sizeof(rg_particle) == 64, "the hot record is one cache line");
_Static_assert(sizeof(rg_prediction) == 64, "the side record is one cache line");

/*
 * The periodic cell grid: cells of edge >= a, singly linked lists of their particles threaded
 * through the particles' records (rg_particle.next; the record of the sentinel n links to itself).
 */
typedef struct rg_cells {
    uint32_t m;          /* cells per edge (>= 3)        */
    double width;        /* cell edge, >= a              */
    double box;          /* box edge L                   */
    uint32_t none;       /* the sentinel id n: end of list, empty cell */
    uint32_t *head;      /* m^3 list heads                */
} rg_cells;

#define RG_NONE UINT32_MAX /* no collision partner */

/* A particle's cell is filed as its three coordinates packed 9 bits each (m <= 512), beside the
   face of its next crossing (rg_prediction.place). */
#define RG_COORD_BITS 9u
#define RG_COORD_MASK ((1u << RG_COORD_BITS) - 1u)
#define RG_CELL_BITS (3u * RG_COORD_BITS)
#define RG_CELL_MASK ((1u << RG_CELL_BITS) - 1u)

static inline uint32_t rg_pack_cell(const uint32_t c[3])
{
    return c[0] | (c[1] << RG_COORD_BITS) | (c[2] << (2 * RG_COORD_BITS));
}

static inline void rg_unpack_cell(uint32_t packed, uint32_t c[3])
{
    c[0] = packed & RG_COORD_MASK;
    c[1] = (packed >> RG_COORD_BITS) & RG_COORD_MASK;
    c[2] = packed >> (2 * RG_COORD_BITS);
}

static inline uint32_t rg_cell_of(const rg_prediction *pr) { return pr->place & RG_CELL_MASK; }

static inline int rg_face_of(const rg_prediction *pr) { return (int)(pr->place >> RG_CELL_BITS); }

static inline uint32_t rg_cell_index(uint32_t m, const uint32_t c[3])
{
    return (c[2] * m + c[1]) * m + c[0];
}

/*
 * A cursor that walks the calendar a few buckets ahead of the current one, entry by entry, and
 * the ring of the entries it visited last: the engine fetches each entry's data in stages as the
 * entry ages in the ring (engine.c).  Prefetching only: nothing here affects a result.
 */
#define RG_AHEAD 8u /* ring length, a power of 2 */

typedef struct rg_ahead {
    uint64_t window;           /* the calendar window the cursor walks                     */
    uint32_t bucket;           /* the cursor's bucket                                      */
    uint32_t next;             /* the entry it visits next (its node fetched), or none      */
    uint32_t pos;              /* ring position of the entry visited last                  */
    uint32_t ring[RG_AHEAD];   /* entries visited, RG_NONE for a step that found none      */
} rg_ahead;

struct rg_sim {
    int status;                 /* RG_OK, or the error of a failed creation              */
    int equilibrating;          /* 1 from rg_create until rg_equilibrate has finished    */
    uint64_t equilibration_collisions; /* the collisions equilibration makes            */
    char msg[RG_MSG_LEN];       /* detail text of the last error                         */
    rg_params params;
    uint32_t n;

    rg_particle *p;             /* N hot records, and the cell lists' sentinel's (p[N])   */
    rg_prediction *pred;        /* N predictions and angular velocities                  */
    rg_cells cells;
    rg_queue queue;

    rg_rule rule;               /* the requested collision rule                          */
    rg_rule rule_elastic;       /* smooth elastic: equilibration, and t_c when smooth     */
    rg_rule rule_tc;            /* the t_c rule (smooth or rough elastic)                */
    const rg_rule *active;      /* rule in force: rule_elastic during equilibration      */
    double t_c;                 /* t_c in simulation time units; < 0 during equilibration */

    double now;                 /* current simulation time                               */
    double t_zero;              /* simulation time of tau = 0                            */
    double tau;                 /* reduced time reached                                  */
    double tau_per_t;           /* nu sqrt(T_tr(0))                                      */
    double t_tr0;               /* T_tr at tau = 0                                       */
    double nu;
    double contact_g;
    double max_overlap;
    int prefetch;               /* fetch the data of events due soon (large N)           */
    rg_ahead ahead;             /* the calendar entries due soon, for prefetching        */
    rg_dsmc *dsmc;              /* RG_METHOD_DSMC: its state (p, pred, cells, queue unused);
                                   NULL for RG_METHOD_EDMD                                 */

    uint64_t collisions, events, sliding, sticking, floored, tc_elastic;
};

/* Set the handle's detail text (printf-style) and return code. */
int rg_fail(rg_sim *sim, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/*
 * One collision of spheres i and j at time t, the same for both methods: the rule in force, or
 * the t_c rule when either sphere's previous collision (*t_last_i, *t_last_j) is less than t_c
 * ago; the collision is counted by its branch and both times of previous collision become t.
 * n is the unit vector from j to i (rg_rule_apply).
 */
static inline void rg_sim_collide(rg_sim *s, const double n[3], double t, double vi[3],
                                  double vj[3], double wi[3], double wj[3], double *t_last_i,
                                  double *t_last_j)
{
    const rg_rule *rule = s->active;
    int tc = s->t_c > 0.0 && (t - *t_last_i < s->t_c || t - *t_last_j < s->t_c);
    if (tc)
        rule = &s->rule_tc;
    double beta, cos_gamma;
    int branch = rg_rule_apply(rule, n, vi, vj, wi, wj, &beta, &cos_gamma);
    if (tc)
        s->tc_elastic++;
    else if (branch == RG_BRANCH_SLIDING)
        s->sliding++;
    else if (branch == RG_BRANCH_STICKING)
        s->sticking++;
    else
        s->floored++;
    s->collisions++;
    *t_last_i = t;
    *t_last_j = t;
}

/* Keep a function out of line (a rare or large-N-only path that would bloat its callers). */
#if defined(__GNUC__)
#define RG_NOINLINE __attribute__((noinline))
#else
#define RG_NOINLINE
#endif

/* Always inline a small function whose arguments are constants at every call (the compiler's
   size heuristics would otherwise keep it out of line and the constants with it). */
#if defined(__GNUC__)
#define RG_INLINE inline __attribute__((always_inline))
#else
#define RG_INLINE inline
#endif

/* count + budget, saturated; a budget of 0 is no limit */
static inline uint64_t rg_budget_target(uint64_t count, uint64_t budget)
{
    return budget == 0 || budget > UINT64_MAX - count ? UINT64_MAX : count + budget;
}

/* memory.c: a 64-byte aligned array, 2 MiB aligned on huge pages when it is that large; free() it */
void *rg_alloc_array(size_t bytes);

/* params.c */
double rg_contact_g(double phi);
double rg_box_length(uint32_t n, double phi);
uint32_t rg_lattice_side(uint32_t n);
double rg_phi_max(uint32_t n);
int rg_check_rule_params(const rg_params *p, char *msg, size_t len);

/* cells.c */
uint32_t rg_cells_per_edge(uint32_t n, double box);
int rg_cells_init(rg_cells *c, uint32_t n, double box);
void rg_cells_free(rg_cells *c);
uint32_t rg_cells_locate(const rg_cells *c, const double x[3]);
void rg_cells_insert(rg_cells *c, rg_particle *p, uint32_t i, uint32_t cell);
void rg_cells_remove(rg_cells *c, rg_particle *p, uint32_t i, uint32_t cell);
size_t rg_cells_bytes(uint32_t m); /* heads of m^3 cells */

/* init.c */
int rg_init_state(rg_sim *sim, gsl_rng *rng);
void rg_draw_velocities(gsl_rng *rng, double *v, size_t stride, uint32_t n);

/* engine.c */
void rg_engine_file(rg_sim *sim, uint32_t i);
void rg_engine_start(rg_sim *sim);
int rg_engine_run(rg_sim *sim, double t_stop, uint64_t max_events, uint64_t max_collisions,
                  int *stop);

#endif /* RG_INTERNAL_H */
