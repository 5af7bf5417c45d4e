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
 * Times are absolute simulation times (a = m = 1, T_tr(0) = 1 at preparation).  The heap has no
 * time scale, so it follows the cooling gas without retuning and without rescaling velocities
 * (which would be exact for the scale-free rule but not for cohesion and t_c).
 */
#include <math.h>

#include "internal.h"

#define COORD_BITS 10u
#define COORD_MASK ((1u << COORD_BITS) - 1u)

static inline uint32_t pack_cell(const uint32_t c[3])
{
    return c[0] | (c[1] << COORD_BITS) | (c[2] << (2 * COORD_BITS));
}

static inline void unpack_cell(uint32_t packed, uint32_t c[3])
{
    c[0] = packed & COORD_MASK;
    c[1] = (packed >> COORD_BITS) & COORD_MASK;
    c[2] = packed >> (2 * COORD_BITS);
}

static inline uint32_t cell_index(uint32_t m, const uint32_t c[3])
{
    return (c[2] * m + c[1]) * m + c[0];
}

/*
 * Earliest collision of particle i with the particles in the cells at offsets lo[d]..hi[d]
 * (each in -1..1) around its cell, at or after time now; improves *best and *partner.
 *
 * For r = x_j - x_i and u = v_j - v_i (at a common time) contact |r + u t| = a is reached at
 *     t = (r^2 - a^2) / (-b + sqrt(b^2 - u^2 (r^2 - a^2))),   b = r.u < 0,
 * the root of the quadratic written so that no cancellation occurs.  A pair already in contact or
 * overlapping by round-off (r^2 <= a^2) and approaching collides at once, except the pair that has
 * just collided with each other, whose normal speed is zero to round-off when eps = 0: treating
 * that as a new contact would repeat the collision forever.
 */
static void scan_cells(const rg_sim *s, uint32_t i, double now, const int lo[3], const int hi[3],
                       double *best, uint32_t *partner)
{
    const rg_particle *P = s->p;
    const rg_particle *pi = &P[i];
    const rg_cells *cl = &s->cells;
    const uint32_t m = cl->m;
    const double box = cl->box;
    double dt = now - pi->t;
    double xi[3] = {pi->x[0] + pi->v[0] * dt, pi->x[1] + pi->v[1] * dt, pi->x[2] + pi->v[2] * dt};
    const double vi[3] = {pi->v[0], pi->v[1], pi->v[2]};
    uint32_t c[3];
    unpack_cell(pi->cell, c);

    /* neighbour coordinates and the periodic shift of their image, per dimension */
    uint32_t nc[3][3];
    double shift[3][3];
    for (int d = 0; d < 3; d++) {
        for (int o = lo[d]; o <= hi[d]; o++) {
            int64_t k = (int64_t)c[d] + o;
            double sh = 0.0;
            if (k < 0) {
                k += m;
                sh = -box;
            } else if (k >= (int64_t)m) {
                k -= m;
                sh = box;
            }
            nc[d][o + 1] = (uint32_t)k;
            shift[d][o + 1] = sh;
        }
    }

    double tbest = *best;
    uint32_t jbest = *partner;
    uint32_t last = s->pred[i].last_partner;
    for (int oz = lo[2]; oz <= hi[2]; oz++) {
        for (int oy = lo[1]; oy <= hi[1]; oy++) {
            uint32_t row = (nc[2][oz + 1] * m + nc[1][oy + 1]) * m;
            double rz0 = shift[2][oz + 1] - xi[2];
            double ry0 = shift[1][oy + 1] - xi[1];
            for (int ox = lo[0]; ox <= hi[0]; ox++) {
                double rx0 = shift[0][ox + 1] - xi[0];
                for (uint32_t j = cl->head[row + nc[0][ox + 1]]; j != RG_NONE; j = cl->next[j]) {
                    if (j == i)
                        continue;
                    const rg_particle *pj = &P[j];
                    double dtj = now - pj->t;
                    double ux = pj->v[0] - vi[0], uy = pj->v[1] - vi[1], uz = pj->v[2] - vi[2];
                    double rx = pj->x[0] + pj->v[0] * dtj + rx0;
                    double ry = pj->x[1] + pj->v[1] * dtj + ry0;
                    double rz = pj->x[2] + pj->v[2] * dtj + rz0;
                    double b = rx * ux + ry * uy + rz * uz;
                    if (b >= 0.0)
                        continue;
                    double u2 = ux * ux + uy * uy + uz * uz;
                    double c2 = rx * rx + ry * ry + rz * rz - 1.0;
                    double t;
                    if (c2 <= 0.0) {
                        if (j == last && s->pred[j].last_partner == i)
                            continue;
                        t = now;
                    } else {
                        double disc = b * b - u2 * c2;
                        if (disc <= 0.0)
                            continue;
                        t = now + c2 / (-b + sqrt(disc));
                    }
                    if (t < tbest) {
                        tbest = t;
                        jbest = j;
                    }
                }
            }
        }
    }
    *best = tbest;
    *partner = jbest;
}

/* Time at which particle i leaves its cell, and through which face. */
static void predict_crossing(rg_sim *s, uint32_t i)
{
    const rg_particle *pi = &s->p[i];
    const double w = s->cells.width;
    uint32_t c[3];
    unpack_cell(pi->cell, c);
    double tmin = INFINITY;
    int face = 0;
    for (int d = 0; d < 3; d++) {
        double v = pi->v[d];
        double t;
        if (v > 0.0)
            t = ((double)(c[d] + 1) * w - pi->x[d]) / v;
        else if (v < 0.0)
            t = ((double)c[d] * w - pi->x[d]) / v;
        else
            continue;
        if (t < tmin) {
            tmin = t;
            face = 2 * d + (v > 0.0);
        }
    }
    rg_prediction *pr = &s->pred[i];
    pr->t_cross = pi->t + fmax(tmin, 0.0);
    pr->cross = face;
}

static inline void schedule(rg_sim *s, uint32_t i)
{
    const rg_prediction *pr = &s->pred[i];
    rg_queue_push(&s->queue, i, fmin(pr->t_coll, pr->t_cross));
}

static const int FULL_LO[3] = {-1, -1, -1};
static const int FULL_HI[3] = {1, 1, 1};

/* A fresh collision prediction for particle i over all 27 cells around it. */
static void predict_collision(rg_sim *s, uint32_t i, double now)
{
    rg_prediction *pr = &s->pred[i];
    double best = INFINITY;
    uint32_t partner = RG_NONE;
    scan_cells(s, i, now, FULL_LO, FULL_HI, &best, &partner);
    pr->t_coll = best;
    pr->partner = partner;
    pr->partner_ncoll = partner == RG_NONE ? 0 : s->p[partner].ncoll;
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
    int d = pr->cross >> 1;
    int up = pr->cross & 1;
    uint32_t c[3];
    unpack_cell(pi->cell, c);
    rg_cells_remove(cl, i, cell_index(m, c));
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
    pi->cell = pack_cell(c);
    rg_cells_insert(cl, i, cell_index(m, c));
    predict_crossing(s, i);

    int valid = pr->partner != RG_NONE && s->p[pr->partner].ncoll == pr->partner_ncoll;
    if (!valid) {
        predict_collision(s, i, t);
    } else {
        /* only the layer of cells that has just become adjacent */
        int lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
        lo[d] = hi[d] = up ? 1 : -1;
        double best = pr->t_coll;
        uint32_t partner = pr->partner;
        scan_cells(s, i, t, lo, hi, &best, &partner);
        if (partner != pr->partner) {
            pr->t_coll = best;
            pr->partner = partner;
            pr->partner_ncoll = s->p[partner].ncoll;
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

    const rg_rule *rule = s->active;
    int tc = s->t_c > 0.0 && (t - s->t_last[i] < s->t_c || t - s->t_last[j] < s->t_c);
    if (tc)
        rule = &s->rule_tc;
    double beta, cos_gamma;
    int branch = rg_rule_apply(rule, n, pi->v, pj->v, &s->w[3 * (size_t)i], &s->w[3 * (size_t)j],
                               &beta, &cos_gamma);
    if (tc)
        s->tc_elastic++;
    else if (branch == RG_BRANCH_SLIDING)
        s->sliding++;
    else if (branch == RG_BRANCH_STICKING)
        s->sticking++;
    else
        s->floored++;
    s->collisions++;
    pi->ncoll++;
    pj->ncoll++;
    s->t_last[i] = t;
    s->t_last[j] = t;
    s->pred[i].last_partner = j;
    s->pred[j].last_partner = i;

    predict_crossing(s, i);
    predict_collision(s, i, t);
    schedule(s, i);
    predict_crossing(s, j);
    predict_collision(s, j, t);
    schedule(s, j);
}

void rg_engine_start(rg_sim *s)
{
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
    s->p[i].cell = pack_cell(c);
    rg_cells_insert(&s->cells, i, idx);
}

/*
 * Process every event at or before t_stop, or until max_collisions collisions (0 = no budget),
 * whichever comes first.  *partial is set when the budget stopped the run; the clock is then at
 * the last processed event, otherwise at t_stop.
 */
int rg_engine_run(rg_sim *s, double t_stop, uint64_t max_collisions, int *partial)
{
    uint64_t target = max_collisions > 0 ? s->collisions + max_collisions : UINT64_MAX;
    *partial = 0;
    for (;;) {
        double te = rg_queue_top_key(&s->queue);
        if (!(te <= t_stop) || te == INFINITY)
            break;
        if (s->collisions >= target) {
            *partial = 1;
            break;
        }
        uint32_t i = rg_queue_top(&s->queue);
        rg_prediction *pr = &s->pred[i];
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
    if (!*partial && isfinite(t_stop))
        s->now = t_stop;
    if (s->max_overlap > 1e-9)
        return rg_fail(s, RG_ERR_NUMERIC, "overlap of %.3g a at a collision exceeds 1e-9 a",
                       s->max_overlap);
    return RG_OK;
}
