/*
 * engine.c -- the event loop: predict, pop, advance, collide, re-predict.
 *
 * Each particle keeps its position at its own time stamp (Lubachevsky's delayed update), so an
 * event touches only its own particles.  Each particle has one queue entry, its earliest event:
 * a collision with a partner (valid while the partner's collision counter is unchanged: lazy
 * invalidation) or the crossing of a cell boundary.  A collision re-predicts its two particles
 * over the 27 cells around them; a crossing keeps the particle's collision prediction and looks
 * only into the 9 newly adjacent cells.  Nothing here is O(N).
 *
 * Times are absolute simulation times (a = m = 1, T_tr(0) = 1 at preparation).  The calendar
 * queue measures its bucket width from the event rate at every new window (queue.h), so it
 * follows the cooling gas without rescaling velocities (which would be exact for the scale-free
 * rule but not for cohesion and t_c).
 */
#include <math.h>
#include <string.h>

#include "internal.h"

/* cond ? a : b on the bits, so that the compiler cannot turn it into a branch */
static inline double select_double(int cond, double a, double b)
{
    uint64_t ia, ib, mask = (uint64_t)0 - (uint64_t)(cond != 0);
    memcpy(&ia, &a, sizeof ia);
    memcpy(&ib, &b, sizeof ib);
    uint64_t r = (ia & mask) | (ib & ~mask);
    double out;
    memcpy(&out, &r, sizeof out);
    return out;
}

/* Candidates are gathered from the cells first and tested afterwards, in batches of this size. */
#define RG_BATCH 128

/*
 * A neighbourhood scan of particle i at time now, in two phases so that the hot loops carry few
 * unpredictable branches: gather the ids in the neighbour cells (cells mostly hold 0 or 1
 * particles, so walking the lists branch by branch would mispredict at every cell), then test each
 * candidate with straight-line arithmetic and a conditional select of the earliest.
 */
typedef struct rg_scan {
    const rg_sim *s;
    uint32_t i;
    uint32_t last;        /* partner of i's previous collision */
    double now;
    double xi[3], vi[3];  /* i at time now */
    uint32_t c[3];        /* i's cell */
    double base[3][3];    /* base[d][o + 1] = periodic shift of offset o in dimension d - xi[d] */
    uint32_t nc[3][3];    /* nc[d][o + 1] = cell coordinate at offset o */
    uint32_t row[3][3];   /* row[oz + 1][oy + 1] = index of the cell (0, y, z) */
    double best;
    uint32_t partner;
    uint32_t k;
    uint32_t cand[RG_BATCH];
    uint8_t code[RG_BATCH]; /* (ox + 1) | (oy + 1) << 2 | (oz + 1) << 4 */
} rg_scan;

/* nc[d][o + 1] = the cell coordinate at offset o (-1, 0, 1) from c[d], periodic in m cells */
static inline void neighbour_coords(uint32_t m, const uint32_t c[3], uint32_t nc[3][3])
{
    for (int d = 0; d < 3; d++) {
        nc[d][0] = c[d] == 0 ? m - 1 : c[d] - 1;
        nc[d][1] = c[d];
        nc[d][2] = c[d] + 1 == m ? 0 : c[d] + 1;
    }
}

/* row[z][y] = the index of cell (0, nc[1][y], nc[2][z]) on the m^3 grid */
static inline void neighbour_rows(uint32_t m, const uint32_t nc[3][3], uint32_t row[3][3])
{
    for (int z = 0; z < 3; z++)
        for (int y = 0; y < 3; y++)
            row[z][y] = (nc[2][z] * m + nc[1][y]) * m;
}

static inline void scan_begin(rg_scan *sc, const rg_sim *s, uint32_t i, double now, double best,
                              uint32_t partner)
{
    const rg_particle *pi = &s->p[i];
    const uint32_t m = s->cells.m;
    const double box = s->cells.box;
    sc->s = s;
    sc->i = i;
    sc->last = s->pred[i].last_partner;
    sc->now = now;
    sc->best = best;
    sc->partner = partner;
    sc->k = 0;
    double dt = now - pi->t;
    rg_unpack_cell(rg_cell_of(&s->pred[i]), sc->c);
    neighbour_coords(m, sc->c, sc->nc);
    for (int d = 0; d < 3; d++) {
        sc->vi[d] = pi->v[d];
        sc->xi[d] = pi->x[d] + pi->v[d] * dt;
        uint32_t c = sc->c[d];
        sc->base[d][0] = (c == 0 ? -box : 0.0) - sc->xi[d];
        sc->base[d][1] = -sc->xi[d];
        sc->base[d][2] = (c + 1 == m ? box : 0.0) - sc->xi[d];
    }
    neighbour_rows(m, sc->nc, sc->row);
}

/*
 * Test the gathered candidates.  For r = x_j - x_i and u = v_j - v_i at time now, contact
 * |r + u t| = a is reached at
 *     t = (r^2 - a^2) / (-b + sqrt(b^2 - u^2 (r^2 - a^2))),   b = r.u < 0,
 * the root of the quadratic written so that no cancellation occurs.  A pair already in contact or
 * overlapping by round-off (r^2 <= a^2) and approaching collides at once (t = 0), except the pair
 * that has just collided with each other, whose normal speed is zero to round-off when eps = 0:
 * taking that for a new contact would repeat the collision forever.
 */
static inline void scan_test(rg_scan *sc)
{
    const rg_sim *s = sc->s;
    const rg_particle *P = s->p;
    const double now = sc->now;
    double tbest = sc->best;
    uint32_t jbest = sc->partner;
    for (uint32_t q = 0; q < sc->k; q++) {
        uint32_t j = sc->cand[q];
        unsigned o = sc->code[q];
        const rg_particle *pj = &P[j];
        double dtj = now - pj->t;
        double ux = pj->v[0] - sc->vi[0], uy = pj->v[1] - sc->vi[1], uz = pj->v[2] - sc->vi[2];
        double rx = pj->x[0] + pj->v[0] * dtj + sc->base[0][o & 3u];
        double ry = pj->x[1] + pj->v[1] * dtj + sc->base[1][(o >> 2) & 3u];
        double rz = pj->x[2] + pj->v[2] * dtj + sc->base[2][o >> 4];
        double b = rx * ux + ry * uy + rz * uz;
        double u2 = ux * ux + uy * uy + uz * uz;
        double c2 = rx * rx + ry * ry + rz * rz - 1.0;
        double disc = b * b - u2 * c2;
        double root = sqrt(select_double(disc > 0.0, disc, 0.0));
        double dt = c2 / (root - b);
        dt = dt > 0.0 ? dt : 0.0;
        int hit = (b < 0.0) & (disc > 0.0);
        if (j == sc->last && c2 <= 0.0 && s->pred[j].last_partner == sc->i)
            hit = 0;
        double t = now + select_double(hit, dt, INFINITY);
        jbest = t < tbest ? j : jbest;
        tbest = t < tbest ? t : tbest;
    }
    sc->best = tbest;
    sc->partner = jbest;
    sc->k = 0;
}

/*
 * Append the particles of the cell at offsets (ox, oy, oz) to the candidates, i excluded.  A scan
 * visits at most 27 cells, so keeping 27 free slots whenever a list walk appends lets the first
 * particle of each cell be appended without a check.
 */
static inline void scan_cell(rg_scan *sc, int ox, int oy, int oz)
{
    const rg_cells *cl = &sc->s->cells;
    const uint32_t none = cl->none, i = sc->i;
    uint32_t idx = sc->row[oz + 1][oy + 1] + sc->nc[0][ox + 1];
    uint8_t code = (uint8_t)((unsigned)(ox + 1) | (unsigned)(oy + 1) << 2 | (unsigned)(oz + 1) << 4);
    uint32_t j = cl->head[idx];
    sc->cand[sc->k] = j;
    sc->code[sc->k] = code;
    sc->k += (uint32_t)((j != none) & (j != i));
    const rg_particle *P = sc->s->p;
    j = P[j].next; /* the sentinel's next is itself */
    while (j != none) {
        if (sc->k + 28 > RG_BATCH)
            scan_test(sc);
        sc->cand[sc->k] = j;
        sc->code[sc->k] = code;
        sc->k += (uint32_t)(j != i);
        j = P[j].next;
    }
}

/* All 27 cells around i. */
static inline void scan_full(rg_scan *sc)
{
#pragma GCC unroll 3
    for (int oz = -1; oz <= 1; oz++)
#pragma GCC unroll 3
        for (int oy = -1; oy <= 1; oy++)
#pragma GCC unroll 3
            for (int ox = -1; ox <= 1; ox++)
                scan_cell(sc, ox, oy, oz);
    scan_test(sc);
}

/* The 9 cells at offset o in dimension d: the layer that a crossing has just made adjacent. */
static inline void scan_layer(rg_scan *sc, int d, int o)
{
#pragma GCC unroll 3
    for (int a = -1; a <= 1; a++)
#pragma GCC unroll 3
        for (int b = -1; b <= 1; b++) {
            if (d == 0)
                scan_cell(sc, o, a, b);
            else if (d == 1)
                scan_cell(sc, a, o, b);
            else
                scan_cell(sc, a, b, o);
        }
    scan_test(sc);
}

/*
 * Time at which particle i leaves its cell, and through which face.  The face is the dimension of
 * least gap_d / |v_d| (gap_d >= 0: distance to the wall ahead), found by comparing the fractions
 * crosswise, so that only the winner is divided; a dimension with v_d = 0 never wins.
 */
static void predict_crossing(rg_sim *s, uint32_t i)
{
    const rg_particle *pi = &s->p[i];
    rg_prediction *pr = &s->pred[i];
    const double w = s->cells.width;
    uint32_t c[3];
    rg_unpack_cell(rg_cell_of(pr), c);
    double gap = 1.0, speed = 0.0; /* the earliest so far: gap / speed (speed 0: none) */
    int face = 0;
    for (int d = 0; d < 3; d++) {
        double v = pi->v[d];
        int up = v > 0.0;
        double g = ((double)(c[d] + (uint32_t)up) * w - pi->x[d]) * (up ? 1.0 : -1.0);
        g = g > 0.0 ? g : 0.0; /* past the wall by round-off: crossing at once */
        double a = fabs(v);
        int better = g * speed < gap * a;
        face = better ? 2 * d + up : face;
        gap = better ? g : gap;
        speed = better ? a : speed;
    }
    pr->t_cross = speed > 0.0 ? pi->t + gap / speed : INFINITY;
    pr->place = rg_cell_of(pr) | (uint32_t)face << RG_CELL_BITS;
}

static inline void schedule(rg_sim *s, uint32_t i)
{
    const rg_prediction *pr = &s->pred[i];
    rg_queue_push(&s->queue, i, pr->t_coll < pr->t_cross ? pr->t_coll : pr->t_cross);
}

/* A fresh collision prediction for particle i over all 27 cells around it. */
static void predict_collision(rg_sim *s, uint32_t i, double now)
{
    rg_prediction *pr = &s->pred[i];
    rg_scan sc;
    scan_begin(&sc, s, i, now, INFINITY, RG_NONE);
    scan_full(&sc);
    pr->t_coll = sc.best;
    pr->partner = sc.partner;
    pr->partner_ncoll = sc.partner == RG_NONE ? 0 : s->p[sc.partner].ncoll;
}

static inline void advance(rg_particle *p, double t)
{
    double dt = t - p->t;
    p->x[0] += p->v[0] * dt;
    p->x[1] += p->v[1] * dt;
    p->x[2] += p->v[2] * dt;
    p->t = t;
}

/*
 * Move particle i across the face of its cell predicted by predict_crossing, at time t.  The
 * crossed coordinate is set exactly onto the face (wrapped through the periodic boundary), so
 * round-off never lets a particle drift away from the cell it is filed under.
 */
static void cross_cell(rg_sim *s, uint32_t i, double t)
{
    rg_particle *pi = &s->p[i];
    rg_prediction *pr = &s->pred[i];
    rg_cells *cl = &s->cells;
    const uint32_t m = cl->m;
    advance(pi, t);
    const int face = rg_face_of(pr);
    int d = face >> 1;
    int up = face & 1;
    uint32_t c[3];
    rg_unpack_cell(rg_cell_of(pr), c);
    rg_cells_remove(cl, s->p, i, rg_cell_index(m, c));
    if (up) {
        c[d] = c[d] + 1 == m ? 0 : c[d] + 1;
        pi->x[d] = (double)c[d] * cl->width;
    } else {
        pi->x[d] = (double)c[d] * cl->width;
        if (c[d] == 0) {
            c[d] = m - 1;
            pi->x[d] = cl->box;
        } else {
            c[d] -= 1;
        }
    }
    pr->place = rg_pack_cell(c);
    rg_cells_insert(cl, s->p, i, rg_cell_index(m, c));
    predict_crossing(s, i);

    int valid = pr->partner != RG_NONE && s->p[pr->partner].ncoll == pr->partner_ncoll;
    if (!valid) {
        predict_collision(s, i, t);
    } else {
        /* only the layer of cells that has just become adjacent */
        rg_scan sc;
        scan_begin(&sc, s, i, t, pr->t_coll, pr->partner);
        scan_layer(&sc, d, up ? 1 : -1);
        if (sc.partner != pr->partner) {
            pr->t_coll = sc.best;
            pr->partner = sc.partner;
            pr->partner_ncoll = s->p[sc.partner].ncoll;
        }
    }
    schedule(s, i);
}

/* Collide particles i and j, both due at time t. */
static void collide(rg_sim *s, uint32_t i, uint32_t j, double t)
{
    rg_particle *pi = &s->p[i], *pj = &s->p[j];
    advance(pi, t);
    advance(pj, t);
    const double box = s->cells.box, half = 0.5 * box;
    double r[3], r2 = 0.0;
    for (int d = 0; d < 3; d++) {
        double x = pi->x[d] - pj->x[d];
        if (x > half)
            x -= box;
        else if (x < -half)
            x += box;
        r[d] = x;
        r2 += x * x;
    }
    double dist = sqrt(r2);
    if (1.0 - dist > s->max_overlap)
        s->max_overlap = 1.0 - dist;
    double n[3] = {r[0] / dist, r[1] / dist, r[2] / dist};

    rg_prediction *qi = &s->pred[i], *qj = &s->pred[j];
    rg_sim_collide(s, n, t, pi->v, pj->v, qi->w, qj->w, &qi->t_last, &qj->t_last);
    pi->ncoll++;
    pj->ncoll++;
    qi->last_partner = j;
    qj->last_partner = i;

    predict_crossing(s, i);
    predict_collision(s, i, t);
    schedule(s, i);
    predict_crossing(s, j);
    predict_collision(s, j, t);
    schedule(s, j);
}

/* Beyond this N the hot data outgrow the core's caches and prefetching pays. */
#define RG_PREFETCH_N 20000u

void rg_engine_start(rg_sim *s)
{
    s->prefetch = s->n >= RG_PREFETCH_N;
    for (uint32_t i = 0; i < s->n; i++) {
        s->pred[i].last_partner = RG_NONE;
        predict_crossing(s, i);
    }
    for (uint32_t i = 0; i < s->n; i++) {
        predict_collision(s, i, s->now);
        schedule(s, i);
    }
}

void rg_engine_file(rg_sim *s, uint32_t i)
{
    uint32_t c[3];
    uint32_t idx = rg_cells_locate(&s->cells, s->p[i].x);
    uint32_t m = s->cells.m;
    c[0] = idx % m;
    c[1] = (idx / m) % m;
    c[2] = idx / (m * m);
    s->pred[i].place = rg_pack_cell(c);
    rg_cells_insert(&s->cells, s->p, i, idx);
}

/*
 * At large N every event's particles, partners and cells are cache misses, and the event loop is
 * one chain of dependent steps.  The queue knows which particles are due soon, so their data are
 * fetched a few events ahead, in three stages, each using what the one before has brought in:
 * three buckets ahead, the particle's two records; two buckets ahead, its neighbourhood's cell
 * heads, its partner's records and its queue node; one bucket ahead, the first particle of each
 * neighbour cell (its record holds its cell link).  Visiting every entry of those buckets, and
 * fetching exactly the cells that each kind of event scans, measured no better
 * (docs/KERNEL_PERFORMANCE.md).
 */
/* The neighbour coordinates and rows of particle i's cell. */
static inline void neighbourhood(const rg_sim *s, uint32_t i, uint32_t nc[3][3], uint32_t row[3][3])
{
    uint32_t c[3];
    rg_unpack_cell(rg_cell_of(&s->pred[i]), c);
    neighbour_coords(s->cells.m, c, nc);
    neighbour_rows(s->cells.m, nc, row);
}

static inline void prefetch_soon(const rg_sim *s)
{
    const rg_cells *cl = &s->cells;
    uint32_t nc[3][3], row[3][3];
    uint32_t a = rg_queue_soon(&s->queue, 3);
    if (a != RG_QUEUE_NIL) {
        RG_PREFETCH(&s->p[a]);
        RG_PREFETCH(&s->pred[a]);
    }
    uint32_t b = rg_queue_soon(&s->queue, 2);
    if (b != RG_QUEUE_NIL) {
        neighbourhood(s, b, nc, row);
        for (int z = 0; z < 3; z++)
            for (int y = 0; y < 3; y++)
                RG_PREFETCH(&cl->head[row[z][y] + nc[0][0]]);
        uint32_t partner = s->pred[b].partner;
        if (partner != RG_NONE) {
            RG_PREFETCH(&s->p[partner]);
            RG_PREFETCH(&s->pred[partner]);
        }
        RG_PREFETCH(&s->queue.node[b]);
    }
    uint32_t d = rg_queue_soon(&s->queue, 1);
    if (d != RG_QUEUE_NIL) {
        neighbourhood(s, d, nc, row);
        for (int z = 0; z < 3; z++)
            for (int y = 0; y < 3; y++)
                for (int x = 0; x < 3; x++) /* j = n, the sentinel, is a valid address too */
                    RG_PREFETCH(&s->p[cl->head[row[z][y] + nc[0][x]]]);
    }
}

/*
 * Process every event at or before t_stop, or until max_events events or max_collisions
 * collisions (0 = no limit), whichever comes first.  *stop gets RG_STOP_TARGET when t_stop was
 * reached (or no event is left), else the budget that stopped the run; the clock is then at the
 * last processed event, otherwise at t_stop.
 */
int rg_engine_run(rg_sim *s, double t_stop, uint64_t max_events, uint64_t max_collisions,
                  int *stop)
{
    const uint64_t collision_target = rg_budget_target(s->collisions, max_collisions);
    const uint64_t event_target = rg_budget_target(s->events, max_events);
    *stop = RG_STOP_TARGET;
    for (;;) {
        double te = rg_queue_top_key(&s->queue);
        if (!(te <= t_stop) || te == INFINITY)
            break;
        if (s->collisions >= collision_target) {
            *stop = RG_STOP_COLLISIONS;
            break;
        }
        if (s->events >= event_target) {
            *stop = RG_STOP_EVENTS;
            break;
        }
        uint32_t i = rg_queue_top(&s->queue);
        rg_prediction *pr = &s->pred[i];
        if (s->prefetch)
            prefetch_soon(s);
        s->now = te;
        s->events++;
        if (pr->t_cross <= pr->t_coll) {
            cross_cell(s, i, te);
        } else {
            uint32_t j = pr->partner;
            if (s->p[j].ncoll == pr->partner_ncoll) {
                collide(s, i, j, te);
            } else {
                predict_collision(s, i, te);
                schedule(s, i);
            }
        }
    }
    if (*stop == RG_STOP_TARGET && isfinite(t_stop))
        s->now = t_stop;
    if (s->max_overlap > 1e-9)
        return rg_fail(s, RG_ERR_NUMERIC, "overlap of %.3g a at a collision exceeds 1e-9 a",
                       s->max_overlap);
    return RG_OK;
}
