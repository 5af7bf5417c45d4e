/*
 * dsmc.c -- direct simulation Monte Carlo of the homogeneous Boltzmann-Enskog equation for rough
 * spheres (RG_METHOD_DSMC), with the event-driven method's collision rule (rg_sim_collide).
 *
 * The N particles carry velocities and angular velocities only.  Each unordered pair {i, j}
 * collides along the unit vector n (from j to i) at the rate density
 *     lambda max(0, -g_ij.n) d^2n,   lambda = (N/V) g(a) a^2 / (N - 1),   g_ij = v_i - v_j,
 * which makes the pair's rate lambda pi |g_ij| and each particle's mean collision frequency, summed
 * over its N - 1 partners, n g(a) a^2 pi <|g|>: Enskog's omega_E = 4 sqrt(pi) n a^2 g(a) sqrt(T/m)
 * for Maxwell velocities, the frequency of the theory's tau = nu sqrt(T_tr(0)) t (docs/DSMC.md).
 *
 * Sampling is exact in time (a Markov jump process, no time step): candidates arrive as a Poisson
 * process of rate Lambda = lambda pi g_major N (N - 1)/2 = 3 N phi g(a) g_major (a = m = 1), each a
 * pair drawn uniformly; a candidate is accepted with probability |g_ij| / g_major (thinning), and
 * an accepted pair collides along n drawn from the density 2 c on c = -g^.n in [0, 1] (uniform in
 * azimuth), which together give the rate density above.  g_major = 2 sqrt(smax2) bounds every
 * |g_ij| <= |v_i| + |v_j| because smax2 >= max_i |v_i|^2 always: it is raised after every collision
 * that produces a faster particle and recomputed exactly every N/2 collisions, so that it follows
 * the cooling gas down through any number of decades (a bound fixed once would leave the
 * acceptance ratio falling like sqrt(T)).
 *
 * Between two accepted collisions the state does not change, so the waiting time to the next one
 * is the sum of the candidates' exponential waiting times: -log(U_1 U_2 ... U_K) / Lambda, one
 * logarithm per collision instead of one per candidate.  The next collision (pair and time) is
 * drawn once and kept on the handle until it falls due, so stopping at any tau and going on
 * changes nothing: a run in chunks is bit-identical to a run in one go.
 */
#include <math.h>
#include <stdlib.h>

#include "internal.h"

/*
 * xoshiro256+ (Blackman and Vigna, ACM TOMS 47, 36, 2021): four 64-bit words of state, seeded
 * from the handle's GSL mt19937 stream.  Inline in the hot loop, where a call through GSL's
 * function pointer per number would cost more than the rest of a candidate (docs/DSMC.md).  Only
 * the high bits are used (its lowest bits are weak).
 */
typedef struct rg_xo {
    uint64_t s0, s1, s2, s3;
} rg_xo;

static inline uint64_t xo_next(rg_xo *x)
{
    uint64_t result = x->s0 + x->s3;
    uint64_t t = x->s1 << 17;
    x->s2 ^= x->s0;
    x->s3 ^= x->s1;
    x->s1 ^= x->s2;
    x->s0 ^= x->s3;
    x->s2 ^= t;
    x->s3 = (x->s3 << 45) | (x->s3 >> 19);
    return result;
}

/* uniform in [0, 1) on 53 bits */
static inline double xo_uniform(rg_xo *x) { return (double)(xo_next(x) >> 11) * 0x1p-53; }

/* uniform in (0, 1] on 53 bits: a factor of the waiting-time product, never 0 */
static inline double xo_uniform_pos(rg_xo *x)
{
    return (double)((xo_next(x) >> 11) + 1) * 0x1p-53;
}

/* uniform integer in [0, n), n < 2^53: u n with u < 1 on 53 bits rounds below n */
static inline uint32_t xo_below(rg_xo *x, uint32_t n)
{
    return (uint32_t)(xo_uniform(x) * (double)n);
}

static inline rg_xo xo_load(const uint64_t s[4]) { return (rg_xo){s[0], s[1], s[2], s[3]}; }

static inline void xo_store(const rg_xo *x, uint64_t s[4])
{
    s[0] = x->s0;
    s[1] = x->s1;
    s[2] = x->s2;
    s[3] = x->s3;
}

/* a uniformly chosen unordered pair i != j */
static inline void draw_pair(rg_xo *x, uint32_t n, uint32_t *i, uint32_t *j)
{
    uint32_t a = xo_below(x, n), b = xo_below(x, n - 1);
    *i = a;
    *j = b + (b >= a);
}

size_t rg_dsmc_bytes(uint32_t n) { return sizeof(rg_dsmc) + (size_t)n * sizeof(rg_dsmc_particle); }

int rg_dsmc_create(rg_sim *s)
{
    s->dsmc = calloc(1, sizeof *s->dsmc);
    if (s->dsmc == NULL)
        return RG_ERR_NOMEM;
    s->dsmc->p = rg_alloc_array((size_t)s->n * sizeof *s->dsmc->p);
    return s->dsmc->p == NULL ? RG_ERR_NOMEM : RG_OK;
}

void rg_dsmc_free(rg_dsmc *d)
{
    if (d == NULL)
        return;
    free(d->p);
    free(d);
}

void rg_dsmc_init_state(rg_sim *s, gsl_rng *rng)
{
    rg_dsmc *d = s->dsmc;
    for (uint32_t i = 0; i < s->n; i++) {
        rg_dsmc_particle *p = &d->p[i];
        p->w[0] = p->w[1] = p->w[2] = 0.0;
        p->t_last = -INFINITY;
        p->pad = 0.0;
    }
    rg_draw_velocities(rng, d->p[0].v, sizeof d->p[0] / sizeof(double), s->n);
    uint64_t any = 0;
    for (int k = 0; k < 4; k++) {
        uint64_t hi = gsl_rng_get(rng), lo = gsl_rng_get(rng); /* mt19937: 32 bits each */
        d->rng[k] = hi << 32 | lo;
        any |= d->rng[k];
    }
    if (any == 0) /* the one state xoshiro must not start from */
        d->rng[0] = 1;
    rg_xo x = xo_load(d->rng);
    for (uint32_t k = 0; k < RG_DSMC_AHEAD; k++)
        draw_pair(&x, s->n, &d->ahead_i[k], &d->ahead_j[k]);
    xo_store(&x, d->rng);
    d->ahead_pos = 0;
}

/* g_major and the candidate rate from smax2 */
static void set_bound(rg_dsmc *d)
{
    d->gmaj2 = 4.0 * d->smax2;
    d->lambda = d->rate_unit * 2.0 * sqrt(d->smax2);
}

/* smax2 = max_i |v_i|^2 exactly: O(N), once per refresh_every collisions */
static void refresh_bound(rg_dsmc *d, uint32_t n)
{
    double m = 0.0;
    for (uint32_t i = 0; i < n; i++) {
        const double *v = d->p[i].v;
        double v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        m = v2 > m ? v2 : m;
    }
    d->smax2 = m;
    set_bound(d);
    d->until_refresh = d->refresh_every;
}

void rg_dsmc_start(rg_sim *s)
{
    rg_dsmc *d = s->dsmc;
    /* Lambda = lambda pi g_major N (N - 1)/2 with lambda = (N/V) g(a)/(N - 1), N/V = 6 phi/pi */
    d->rate_unit = 3.0 * (double)s->n * s->params.volume_fraction * s->contact_g;
    d->refresh_every = s->n / 2 > 0 ? s->n / 2 : 1;
    refresh_bound(d, s->n);
    d->t_base = s->now;
    d->chain_log = 0.0;
    d->chain_prod = 1.0;
    d->pending = 0;
}

/*
 * Draw candidates until one is accepted and file it as the pending collision with its time:
 * returns 1.  Returns 0 (nothing filed) when the candidate rate is 0 (every particle at rest),
 * and -1 when the event count reaches event_target first; the chain goes on at the next call.
 */
static int draw_collision(rg_sim *s, rg_dsmc *d, uint64_t event_target)
{
    if (!(d->lambda > 0.0))
        return 0;
    if (s->events >= event_target)
        return -1;
    const uint64_t allowed = event_target - s->events;
    const rg_dsmc_particle *P = d->p;
    const uint32_t n = s->n;
    const double gmaj2 = d->gmaj2;
    rg_xo x = xo_load(d->rng);
    double prod = d->chain_prod, flushed = d->chain_log;
    uint32_t pos = d->ahead_pos, i, j;
    uint64_t candidates = 0;
    int accepted = 0;
    while (candidates < allowed) {
        /* the candidate drawn RG_DSMC_AHEAD candidates ago; its records are in cache by now */
        i = d->ahead_i[pos];
        j = d->ahead_j[pos];
        draw_pair(&x, n, &d->ahead_i[pos], &d->ahead_j[pos]);
        RG_PREFETCH(&P[d->ahead_i[pos]]);
        RG_PREFETCH(&P[d->ahead_j[pos]]);
        pos = (pos + 1) % RG_DSMC_AHEAD;
        candidates++;
        prod *= xo_uniform_pos(&x);
        if (prod < 0x1p-600) { /* keep the product of uniforms clear of underflow */
            flushed -= log(prod);
            prod = 1.0;
        }
        const double *vi = P[i].v, *vj = P[j].v;
        double gx = vi[0] - vj[0], gy = vi[1] - vj[1], gz = vi[2] - vj[2];
        double g2 = gx * gx + gy * gy + gz * gz;
        double u = xo_uniform(&x);
        if (u * u * gmaj2 < g2) { /* accept with probability |g| / g_major */
            accepted = 1;
            break;
        }
    }
    xo_store(&x, d->rng);
    d->ahead_pos = pos;
    s->events += candidates;
    if (!accepted) {
        d->chain_prod = prod;
        d->chain_log = flushed;
        return -1;
    }
    d->t_pending = d->t_base + (flushed - log(prod)) / d->lambda;
    d->pend_i = i;
    d->pend_j = j;
    d->pending = 1;
    d->chain_log = 0.0;
    d->chain_prod = 1.0;
    return 1;
}

/*
 * The collision normal of an accepted pair: n with density proportional to max(0, -g.n) on the
 * unit sphere.  n = (-g^ + u)/|-g^ + u| with u uniform on the sphere has exactly that density
 * (the cosine law: a point uniform on the unit sphere through the origin centred at -g^, seen
 * from the origin), and u comes from Marsaglia's method (Ann. Math. Stat. 43, 645, 1972).
 */
static inline void draw_normal(rg_xo *x, const double g[3], double g2, double n[3])
{
    double gabs = sqrt(g2), m[3], m2;
    for (;;) {
        double a = 2.0 * xo_uniform(x) - 1.0, b = 2.0 * xo_uniform(x) - 1.0;
        double s = a * a + b * b;
        if (s >= 1.0)
            continue;
        double r = 2.0 * sqrt(1.0 - s);
        /* m = |g| (-g^ + u), scaled by |g| to spare a division */
        m[0] = gabs * a * r - g[0];
        m[1] = gabs * b * r - g[1];
        m[2] = gabs * (1.0 - 2.0 * s) - g[2];
        m2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
        if (m2 > 1e-24 * g2) /* u = g^ (grazing, measure zero) has no direction */
            break;
    }
    double inv = 1.0 / sqrt(m2);
    n[0] = m[0] * inv;
    n[1] = m[1] * inv;
    n[2] = m[2] * inv;
}

/* Apply the pending collision and keep the bound valid. */
static void apply_collision(rg_sim *s, rg_dsmc *d)
{
    rg_dsmc_particle *a = &d->p[d->pend_i], *b = &d->p[d->pend_j];
    const double t = d->t_pending;
    double g[3] = {a->v[0] - b->v[0], a->v[1] - b->v[1], a->v[2] - b->v[2]};
    double g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
    double n[3];
    rg_xo x = xo_load(d->rng);
    draw_normal(&x, g, g2, n);
    xo_store(&x, d->rng);
    rg_sim_collide(s, n, t, a->v, b->v, a->w, b->w, &a->t_last, &b->t_last);
    double a2 = a->v[0] * a->v[0] + a->v[1] * a->v[1] + a->v[2] * a->v[2];
    double b2 = b->v[0] * b->v[0] + b->v[1] * b->v[1] + b->v[2] * b->v[2];
    double m = a2 > b2 ? a2 : b2;
    if (m > d->smax2) {
        d->smax2 = m;
        set_bound(d);
    }
    d->t_base = t;
    s->now = t;
    d->pending = 0;
    if (--d->until_refresh == 0)
        refresh_bound(d, s->n);
}

int rg_dsmc_run(rg_sim *s, double t_stop, uint64_t max_events, uint64_t max_collisions,
                int *stop)
{
    rg_dsmc *d = s->dsmc;
    const uint64_t collision_target = rg_budget_target(s->collisions, max_collisions);
    const uint64_t event_target = rg_budget_target(s->events, max_events);
    *stop = RG_STOP_TARGET;
    for (;;) {
        if (!d->pending) {
            int drawn = draw_collision(s, d, event_target);
            if (drawn == 0)
                break;
            if (drawn < 0) {
                *stop = RG_STOP_EVENTS;
                break;
            }
        }
        if (!(d->t_pending <= t_stop))
            break;
        if (s->collisions >= collision_target) {
            *stop = RG_STOP_COLLISIONS;
            break;
        }
        apply_collision(s, d);
    }
    if (*stop == RG_STOP_TARGET && isfinite(t_stop))
        s->now = t_stop;
    return RG_OK;
}
