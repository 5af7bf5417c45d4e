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

#include "internal.h"
#include "scan.h"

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
#pragma GCC unroll 3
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

/* The key of particle i's earliest event. */
static inline double event_key(const rg_prediction *pr)
{
    return pr->t_coll < pr->t_cross ? pr->t_coll : pr->t_cross;
}

/* schedule() at large N: the push waits one event for its list head (rg_engine_run). */
static RG_NOINLINE void schedule_later(rg_sim *s, uint32_t i)
{
    rg_queue_push_later(&s->queue, i, event_key(&s->pred[i]));
}

static inline void schedule(rg_sim *s, uint32_t i)
{
    if (s->prefetch)
        schedule_later(s, i);
    else
        rg_queue_push(&s->queue, i, event_key(&s->pred[i]));
}

/* File the outcome of a scan as the collision prediction pr, with the partner's counter. */
static inline void file_scan(const rg_sim *s, rg_prediction *pr, const rg_scan *sc)
{
    pr->t_coll = sc->best;
    pr->partner = sc->partner;
    pr->partner_ncoll = sc->partner == RG_NONE ? 0 : s->p[sc->partner].ncoll;
}

/* A fresh collision prediction for particle i over all 27 cells around it. */
static void predict_collision(rg_sim *s, uint32_t i, double now)
{
    rg_scan sc;
    scan_begin(&sc, s, i, now, INFINITY, RG_NONE);
    scan_full(&sc);
    file_scan(s, &s->pred[i], &sc);
}

static inline void advance(rg_particle *p, double t)
{
    double dt = t - p->t;
    p->x[0] += p->v[0] * dt;
    p->x[1] += p->v[1] * dt;
    p->x[2] += p->v[2] * dt;
    p->t = t;
}

/* The cell that the crossing predicted in pr enters, and the crossed dimension and direction. */
static inline void entered_cell(const rg_sim *s, const rg_prediction *pr, uint32_t c[3], int *d,
                                int *o)
{
    const uint32_t m = s->cells.m;
    int face = rg_face_of(pr);
    rg_unpack_cell(rg_cell_of(pr), c);
    *d = face >> 1;
    *o = face & 1 ? 1 : -1;
    uint32_t x = c[*d];
    c[*d] = *o > 0 ? (x + 1 == m ? 0 : x + 1) : (x == 0 ? m - 1 : x - 1);
}

/*
 * Whether particle i's collision prediction, a partner or none, stands after a crossing.  Every
 * pair of spheres in adjacent cells was tested with the velocities both have now: a pair is
 * tested whenever either sphere changes velocity (its scan of 27 cells) and whenever the two
 * become adjacent (the scan of the new layer by the one that crossed).  So i's earliest collision
 * among the cells that stay adjacent is the one it keeps, unless that partner has collided since:
 * then the tests that lost to it are lost too, and i needs a full scan.  "No collision" stands
 * like any other prediction (a partner on course that found i preferred an earlier event; when
 * it comes, that sphere scans again).
 */
static inline int prediction_stands(const rg_sim *s, const rg_prediction *pr)
{
    return pr->partner == RG_NONE || s->p[pr->partner].ncoll == pr->partner_ncoll;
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
    uint32_t old[3], c[3];
    int d, o;
    rg_unpack_cell(rg_cell_of(pr), old);
    entered_cell(s, pr, c, &d, &o);
    rg_cells_remove(cl, s->p, i, rg_cell_index(m, old));
    /* the face crossed: the lower face of the cell entered upwards, or of the cell left
       downwards (the box's far edge when that wraps) */
    pi->x[d] = o > 0 ? (double)c[d] * cl->width
                     : old[d] == 0 ? cl->box : (double)old[d] * cl->width;
    pr->place = rg_pack_cell(c);
    rg_cells_insert(cl, s->p, i, rg_cell_index(m, c));
    predict_crossing(s, i);

    if (!prediction_stands(s, pr)) {
        predict_collision(s, i, t);
    } else {
        /* only the layer of cells that has just become adjacent, against the standing
           prediction; kept as it was unless another sphere there comes earlier (the partner
           itself, moved into the layer, is tested again only to round-off) */
        rg_scan sc;
        scan_begin(&sc, s, i, t, pr->t_coll, pr->partner);
        scan_layer(&sc, d, o);
        if (sc.partner != pr->partner)
            file_scan(s, pr, &sc);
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
    s->ahead.window = UINT64_MAX; /* no window yet: the cursor starts afresh */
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
 * At large N every event's particles, partners, cells and queue nodes are cache misses, and the
 * event loop is one chain of dependent steps: each miss costs the full memory latency (190 ns on
 * the benchmark host), while the memory system serves a dozen misses at once.  So the data of the
 * events due soon are fetched ahead, in stages, each stage using what the one before brought in.
 * A cursor walks the calendar's buckets a few buckets ahead of the current one, one entry per
 * event processed (an entry's queue node is fetched one step before the cursor reads its link),
 * and keeps the entries it visited in a ring.  As an entry ages in the ring it gets, by the kind
 * of event its prediction says is next:
 *   age 0: its two records;
 *   age 1: crossing: the cell heads of the cell it leaves, of the cell it enters and of the
 *          layer beyond that its scan will read, and its partner's record (the check whether
 *          its prediction stands); collision: the partner's records and queue
 *          node, and the 27 cell heads around it;
 *   age 2: crossing: the first particle of each of those cells (the 27 around the cell entered
 *          when the partner turned out stale: their heads); collision: the first particle of
 *          each of its 27 cells, and the partner's 27 cell heads;
 *   age 3: crossing with a stale partner: the first particles of its 27 cells; collision: the
 *          first particle of each of the partner's cells, and the queue nodes the partner's
 *          unlink writes.
 * Measured: events are processed 5 to 12 steps after the cursor's visit (3 to 6 buckets ahead).
 * Prefetches are hints: a stale or already processed entry only wastes them.
 */

/*
 * Prefetch the cell heads of the cells at offsets lo[d] - 1 .. hi[d] - 1 from the cell whose
 * neighbour coordinates are nc (a layer or a block of 27), one or two per row of consecutive
 * cells (a row of 3 heads spans at most two lines); or, with records set, the records of those
 * cells' first particles (the sentinel p[N] of an empty cell is a valid address too).
 */
static inline void fetch_cells(const rg_sim *s, const uint32_t nc[3][3], const int lo[3],
                               const int hi[3], int records)
{
    const rg_cells *cl = &s->cells;
    const uint32_t m = cl->m;
    for (int z = lo[2]; z <= hi[2]; z++)
        for (int y = lo[1]; y <= hi[1]; y++) {
            const uint32_t *row = &cl->head[(nc[2][z] * m + nc[1][y]) * m];
            if (records) {
                for (int x = lo[0]; x <= hi[0]; x++)
                    RG_PREFETCH(&s->p[row[nc[0][x]]]);
            } else {
                RG_PREFETCH(&row[nc[0][lo[0]]]);
                if (hi[0] != lo[0])
                    RG_PREFETCH(&row[nc[0][hi[0]]]);
            }
        }
}

/* The 27 cells around cell c: their heads, or with records set their first particles. */
static inline void fetch_block(const rg_sim *s, const uint32_t c[3], int records)
{
    uint32_t nc[3][3];
    neighbour_coords(s->cells.m, c, nc);
    const int lo[3] = {0, 0, 0}, hi[3] = {2, 2, 2};
    fetch_cells(s, nc, lo, hi, records);
}

/* The layer of 9 cells at offset o (-1 or 1) from cell c in dimension d, likewise. */
static inline void fetch_layer(const rg_sim *s, const uint32_t c[3], int d, int o, int records)
{
    uint32_t nc[3][3];
    neighbour_coords(s->cells.m, c, nc);
    int lo[3] = {0, 0, 0}, hi[3] = {2, 2, 2};
    lo[d] = hi[d] = o + 1;
    fetch_cells(s, nc, lo, hi, records);
}

/* The prefetches of the entry k (RG_NONE: none) at its age 1, 2 or 3 in the ring. */
static void ahead_stage(const rg_sim *s, uint32_t k, int age)
{
    if (k == RG_NONE)
        return;
    const rg_prediction *pr = &s->pred[k];
    uint32_t c[3];
    if (pr->t_cross <= pr->t_coll) {
        /* a crossing scans the layer beyond the cell it enters while its collision prediction
           stands, else the 27 cells around that cell (cross_cell) */
        int d, o;
        uint32_t old[3];
        rg_unpack_cell(rg_cell_of(pr), old);
        entered_cell(s, pr, c, &d, &o);
        if (age == 1) {
            RG_PREFETCH(&s->cells.head[rg_cell_index(s->cells.m, old)]);
            RG_PREFETCH(&s->cells.head[rg_cell_index(s->cells.m, c)]);
            if (pr->partner != RG_NONE)
                RG_PREFETCH(&s->p[pr->partner]);
            fetch_layer(s, c, d, o, 0);
            return;
        }
        int stands = prediction_stands(s, pr);
        if (age == 2) {
            RG_PREFETCH(&s->p[s->cells.head[rg_cell_index(s->cells.m, old)]]);
            if (stands)
                fetch_layer(s, c, d, o, 1);
            else
                fetch_block(s, c, 0);
        } else if (!stands) {
            fetch_block(s, c, 1);
        }
        return;
    }
    uint32_t j = pr->partner;
    if (j == RG_NONE)
        return;
    if (age == 1) {
        RG_PREFETCH(&s->p[j]);
        RG_PREFETCH(&s->pred[j]);
        RG_PREFETCH(&s->queue.node[j]);
        rg_unpack_cell(rg_cell_of(pr), c);
        fetch_block(s, c, 0);
    } else if (age == 2) {
        rg_unpack_cell(rg_cell_of(pr), c);
        fetch_block(s, c, 1);
        rg_unpack_cell(rg_cell_of(&s->pred[j]), c);
        fetch_block(s, c, 0);
    } else {
        rg_unpack_cell(rg_cell_of(&s->pred[j]), c);
        fetch_block(s, c, 1);
        const rg_queue_node *nd = &s->queue.node[j];
        if (!(nd->prev & RG_QUEUE_HEAD))
            RG_PREFETCH(&s->queue.node[nd->prev]);
        if (nd->next != RG_QUEUE_NIL)
            RG_PREFETCH(&s->queue.node[nd->next]);
    }
}

/* Move the cursor to the first entry of the next non-empty bucket (a few at most), fetching
   its node for the next step. */
static inline void ahead_next_bucket(const rg_queue *q, rg_ahead *a)
{
    a->next = RG_QUEUE_NIL;
    for (int k = 0; k < 8 && a->bucket + 1 < q->nbucket; k++) {
        uint32_t h = q->head[++a->bucket];
        if (h != RG_QUEUE_NIL) {
            a->next = h;
            RG_PREFETCH(&q->node[h]);
            return;
        }
    }
}

/* One step of the cursor: visit the entry whose node was fetched last step, file it in the
   ring, and advance the entries in the ring by one stage. */
static void ahead_step(rg_sim *s)
{
    rg_ahead *a = &s->ahead;
    const rg_queue *q = &s->queue;
    uint32_t k = a->next;
    if (k == RG_QUEUE_NIL) {
        ahead_next_bucket(q, a);
        k = RG_NONE;
    } else {
        RG_PREFETCH(&s->p[k]);
        RG_PREFETCH(&s->pred[k]);
        uint32_t nx = q->node[k].next;
        if (nx != RG_QUEUE_NIL) {
            a->next = nx;
            RG_PREFETCH(&q->node[nx]);
        } else {
            ahead_next_bucket(q, a);
        }
    }
    a->pos = (a->pos + 1) & (RG_AHEAD - 1);
    a->ring[a->pos] = k;
    ahead_stage(s, a->ring[(a->pos - 1) & (RG_AHEAD - 1)], 1);
    ahead_stage(s, a->ring[(a->pos - 2) & (RG_AHEAD - 1)], 2);
    ahead_stage(s, a->ring[(a->pos - 3) & (RG_AHEAD - 1)], 3);
}

/* Buckets the cursor keeps ahead of the current one (about 2 events each) */
#define RG_AHEAD_MIN 3u
#define RG_AHEAD_MAX 6u

static void ahead_advance(rg_sim *s)
{
    rg_ahead *a = &s->ahead;
    const rg_queue *q = &s->queue;
    if (a->window != q->windows || a->bucket < q->cur) {
        a->window = q->windows;
        a->bucket = q->cur;
        a->next = RG_QUEUE_NIL;
        for (uint32_t k = 0; k < RG_AHEAD; k++)
            a->ring[k] = RG_NONE;
    }
    uint32_t lead = a->bucket - q->cur;
    int steps = lead < RG_AHEAD_MIN ? 2 : lead > RG_AHEAD_MAX ? 0 : 1;
    for (int k = 0; k < steps; k++)
        ahead_step(s);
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
        rg_queue_flush(&s->queue);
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
            ahead_advance(s);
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
    rg_queue_flush(&s->queue);
    if (*stop == RG_STOP_TARGET && isfinite(t_stop))
        s->now = t_stop;
    if (s->max_overlap > 1e-9)
        return rg_fail(s, RG_ERR_NUMERIC, "overlap of %.3g a at a collision exceeds 1e-9 a",
                       s->max_overlap);
    return RG_OK;
}
