/*
 * scan.h -- the neighbourhood scan: the earliest collision of one particle with the particles of
 * the cells around it (all 27, or the layer of 9 that a cell crossing has just made adjacent).
 * Private to engine.c.
 *
 * A scan runs in two phases so that its hot loops carry few unpredictable branches: gather the
 * ids in the cells (cells mostly hold 0 or 1 particles, so walking the lists branch by branch
 * would mispredict at every cell), then test the candidates with straight-line arithmetic, four
 * at a time in vector lanes where the machine has AVX2, and pick the earliest in candidate order.
 * Both ways of testing compute every candidate's time with the same operations in the same
 * order, so they agree bit for bit (the kernel is built with -ffp-contract=off).
 */
#ifndef RG_SCAN_H
#define RG_SCAN_H

#include <math.h>
#include <string.h>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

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
#define RG_LANES 4 /* candidates tested at once; the last group is padded */

typedef struct rg_scan {
    const rg_sim *s;
    uint32_t i;
    uint32_t last;        /* partner of i's previous collision */
    double now;
    double vi[3];         /* i's velocity */
    double base[3][3];    /* base[d][o + 1] = periodic shift of offset o in dimension d - x_i[d] at
                             time now */
    uint32_t part[3][3];  /* part[d][o + 1] = the cell coordinate at offset o in dimension d
                             times m^d: a cell's index is the sum of its three parts */
    double best;
    uint32_t partner;
    uint32_t k;           /* candidates gathered */
    uint32_t cand[RG_BATCH + RG_LANES];
    uint8_t code[RG_BATCH + RG_LANES]; /* its cell: (ox + 1) | (oy + 1) << 2 | (oz + 1) << 4 */
    double t[RG_BATCH + RG_LANES];     /* its collision time */
} rg_scan;

/* nc[d][o + 1] = the cell coordinate at offset o (-1, 0, 1) from c[d], periodic in m cells (the
   scan's cells, and the engine's prefetches of them) */
static inline void neighbour_coords(uint32_t m, const uint32_t c[3], uint32_t nc[3][3])
{
    for (int d = 0; d < 3; d++) {
        nc[d][0] = c[d] == 0 ? m - 1 : c[d] - 1;
        nc[d][1] = c[d];
        nc[d][2] = c[d] + 1 == m ? 0 : c[d] + 1;
    }
}

/* Start a scan of particle i at time now, with the earliest collision so far at best (partner). */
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
    uint32_t c[3], nc[3][3];
    rg_unpack_cell(rg_cell_of(&s->pred[i]), c);
    neighbour_coords(m, c, nc);
    uint32_t stride = 1;
#pragma GCC unroll 3
    for (int d = 0; d < 3; d++) {
        double x = pi->x[d] + pi->v[d] * dt;
        sc->vi[d] = pi->v[d];
        /* the neighbours across the box's faces are periodic images */
        sc->base[d][0] = (c[d] == 0 ? -box : 0.0) - x;
        sc->base[d][1] = -x;
        sc->base[d][2] = (c[d] + 1 == m ? box : 0.0) - x;
#pragma GCC unroll 3
        for (int o = 0; o < 3; o++)
            sc->part[d][o] = nc[d][o] * stride;
        stride *= m;
    }
}

/* Whether candidate q is the partner of i's previous collision, which had i as its own. */
static inline int scan_spare_last(const rg_scan *sc, uint32_t q)
{
    uint32_t j = sc->cand[q];
    return j == sc->last && sc->s->pred[j].last_partner == sc->i;
}

/*
 * The collision time of candidate q.  For r = x_j - x_i and u = v_j - v_i at time now, contact
 * |r + u t| = a is reached at
 *     t = (r^2 - a^2) / (-b + sqrt(b^2 - u^2 (r^2 - a^2))),   b = r.u < 0,
 * the root of the quadratic written so that no cancellation occurs.  A pair already in contact or
 * overlapping by round-off (r^2 <= a^2) and approaching collides at once (t = 0), except the pair
 * that has just collided with each other, whose normal speed is zero to round-off when eps = 0:
 * taking that for a new contact would repeat the collision forever.  INFINITY when the two do
 * not meet.
 */
static inline double candidate_time(const rg_scan *sc, uint32_t q)
{
    const rg_particle *pj = &sc->s->p[sc->cand[q]];
    const unsigned o = sc->code[q];
    const double now = sc->now;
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
    if (c2 <= 0.0 && scan_spare_last(sc, q))
        hit = 0;
    return now + select_double(hit, dt, INFINITY);
}

#if defined(__AVX2__)
/* candidate_time of candidates q .. q + 3, into sc->t; their records are read as two rows of 4
   doubles each (x, v_x | v_y, v_z, t, link) and transposed into lanes, their cells' shifts are
   gathered from base by their codes. */
static RG_INLINE void candidate_times4(rg_scan *sc, uint32_t q)
{
    const rg_particle *P = sc->s->p;
    const double *r0 = P[sc->cand[q]].x, *r1 = P[sc->cand[q + 1]].x;
    const double *r2 = P[sc->cand[q + 2]].x, *r3 = P[sc->cand[q + 3]].x;
    __m256d a0 = _mm256_load_pd(r0), a1 = _mm256_load_pd(r1);
    __m256d a2 = _mm256_load_pd(r2), a3 = _mm256_load_pd(r3);
    __m256d lo01 = _mm256_unpacklo_pd(a0, a1), hi01 = _mm256_unpackhi_pd(a0, a1);
    __m256d lo23 = _mm256_unpacklo_pd(a2, a3), hi23 = _mm256_unpackhi_pd(a2, a3);
    __m256d x0 = _mm256_permute2f128_pd(lo01, lo23, 0x20);
    __m256d x1 = _mm256_permute2f128_pd(hi01, hi23, 0x20);
    __m256d x2 = _mm256_permute2f128_pd(lo01, lo23, 0x31);
    __m256d v0 = _mm256_permute2f128_pd(hi01, hi23, 0x31);
    a0 = _mm256_load_pd(r0 + 4);
    a1 = _mm256_load_pd(r1 + 4);
    a2 = _mm256_load_pd(r2 + 4);
    a3 = _mm256_load_pd(r3 + 4);
    lo01 = _mm256_unpacklo_pd(a0, a1);
    hi01 = _mm256_unpackhi_pd(a0, a1);
    lo23 = _mm256_unpacklo_pd(a2, a3);
    hi23 = _mm256_unpackhi_pd(a2, a3);
    __m256d v1 = _mm256_permute2f128_pd(lo01, lo23, 0x20);
    __m256d v2 = _mm256_permute2f128_pd(hi01, hi23, 0x20);
    __m256d tj = _mm256_permute2f128_pd(lo01, lo23, 0x31);

    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
    const __m256d now = _mm256_set1_pd(sc->now);
    __m256d dtj = _mm256_sub_pd(now, tj);
    __m256d ux = _mm256_sub_pd(v0, _mm256_set1_pd(sc->vi[0]));
    __m256d uy = _mm256_sub_pd(v1, _mm256_set1_pd(sc->vi[1]));
    __m256d uz = _mm256_sub_pd(v2, _mm256_set1_pd(sc->vi[2]));
    uint32_t codes;
    memcpy(&codes, &sc->code[q], sizeof codes);
    const __m128i o = _mm_cvtepu8_epi32(_mm_cvtsi32_si128((int)codes)), three = _mm_set1_epi32(3);
    const double *base = &sc->base[0][0];
    __m256d sx = _mm256_i32gather_pd(base, _mm_and_si128(o, three), 8);
    __m256d sy = _mm256_i32gather_pd(base + 3, _mm_and_si128(_mm_srli_epi32(o, 2), three), 8);
    __m256d sz = _mm256_i32gather_pd(base + 6, _mm_srli_epi32(o, 4), 8);
    __m256d rx = _mm256_add_pd(_mm256_add_pd(x0, _mm256_mul_pd(v0, dtj)), sx);
    __m256d ry = _mm256_add_pd(_mm256_add_pd(x1, _mm256_mul_pd(v1, dtj)), sy);
    __m256d rz = _mm256_add_pd(_mm256_add_pd(x2, _mm256_mul_pd(v2, dtj)), sz);
    __m256d b = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(rx, ux), _mm256_mul_pd(ry, uy)),
                              _mm256_mul_pd(rz, uz));
    __m256d u2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ux, ux), _mm256_mul_pd(uy, uy)),
                               _mm256_mul_pd(uz, uz));
    __m256d c2 = _mm256_sub_pd(
        _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(rx, rx), _mm256_mul_pd(ry, ry)),
                      _mm256_mul_pd(rz, rz)),
        one);
    __m256d disc = _mm256_sub_pd(_mm256_mul_pd(b, b), _mm256_mul_pd(u2, c2));
    __m256d meets = _mm256_cmp_pd(disc, zero, _CMP_GT_OQ);
    __m256d root = _mm256_sqrt_pd(_mm256_and_pd(meets, disc));
    __m256d dt = _mm256_div_pd(c2, _mm256_sub_pd(root, b));
    dt = _mm256_and_pd(_mm256_cmp_pd(dt, zero, _CMP_GT_OQ), dt);
    __m256d hit = _mm256_and_pd(meets, _mm256_cmp_pd(b, zero, _CMP_LT_OQ));
    __m256d t = _mm256_add_pd(now, _mm256_blendv_pd(_mm256_set1_pd(INFINITY), dt, hit));
    _mm256_storeu_pd(&sc->t[q], t);
    /* in contact: the pair that has just collided (candidate_time), among the lanes in use */
    uint32_t used = sc->k - q >= RG_LANES ? 15u : (1u << (sc->k - q)) - 1u;
    uint32_t close = (uint32_t)_mm256_movemask_pd(_mm256_cmp_pd(c2, zero, _CMP_LE_OQ)) & used;
    if (close)
        for (uint32_t l = 0; l < RG_LANES; l++)
            if ((close >> l & 1u) && scan_spare_last(sc, q + l))
                sc->t[q + l] = INFINITY;
}
#endif

/* Test the gathered candidates: the earliest collision, the first in candidate order on a tie,
   replaces best when it is earlier. */
static inline void scan_test(rg_scan *sc)
{
    const uint32_t k = sc->k;
#if defined(__AVX2__)
    /* pad the last group with the sentinel's record (never chosen) */
    _mm_storeu_si128((__m128i *)(void *)&sc->cand[k], _mm_set1_epi32((int)sc->s->cells.none));
    memset(&sc->code[k], 0, RG_LANES);
    for (uint32_t q = 0; q < k; q += RG_LANES)
        candidate_times4(sc, q);
#else
    for (uint32_t q = 0; q < k; q++)
        sc->t[q] = candidate_time(sc, q);
#endif
    double tbest = sc->best;
    uint32_t jbest = sc->partner;
    for (uint32_t q = 0; q < k; q++) {
        double t = sc->t[q];
        jbest = t < tbest ? sc->cand[q] : jbest;
        tbest = t < tbest ? t : tbest;
    }
    sc->best = tbest;
    sc->partner = jbest;
    sc->k = 0;
}

/* What a gather reads on every cell, in locals: the compiler cannot tell that the candidate
   stores leave them alone. */
typedef struct rg_gather {
    const uint32_t *head;
    const rg_particle *p;
    uint32_t none, i;
    uint32_t part[3][3];
} rg_gather;

static RG_INLINE rg_gather gather_begin(const rg_scan *sc)
{
    rg_gather g = {sc->s->cells.head, sc->s->p, sc->s->cells.none, sc->i, {{0}}};
    memcpy(g.part, sc->part, sizeof g.part);
    return g;
}

/*
 * Append the particles of the cell at offsets (ox, oy, oz) to the k candidates, i excluded, and
 * return their new count.  A scan visits at most 27 cells, so keeping 27 free slots whenever a
 * list walk appends lets the first particle of each cell be appended without a check.
 */
static RG_INLINE uint32_t scan_cell(rg_scan *sc, const rg_gather *g, uint32_t k, uint32_t idx,
                                    uint8_t code)
{
    uint32_t j = g->head[idx];
    sc->cand[k] = j;
    sc->code[k] = code;
    k += (uint32_t)((j != g->none) & (j != g->i));
    j = g->p[j].next; /* the sentinel's next is itself */
    while (j != g->none) {
        if (k + 28 > RG_BATCH) {
            sc->k = k;
            scan_test(sc);
            k = 0;
        }
        sc->cand[k] = j;
        sc->code[k] = code;
        k += (uint32_t)(j != g->i);
        j = g->p[j].next;
    }
    return k;
}

/* All 27 cells around i. */
static inline void scan_full(rg_scan *sc)
{
    const rg_gather g = gather_begin(sc);
    uint32_t k = 0;
#pragma GCC unroll 3
    for (int oz = -1; oz <= 1; oz++)
#pragma GCC unroll 3
        for (int oy = -1; oy <= 1; oy++)
#pragma GCC unroll 3
            for (int ox = -1; ox <= 1; ox++)
                k = scan_cell(sc, &g, k,
                              g.part[0][ox + 1] + g.part[1][oy + 1] + g.part[2][oz + 1],
                              (uint8_t)((unsigned)(ox + 1) | (unsigned)(oy + 1) << 2 |
                                        (unsigned)(oz + 1) << 4));
    sc->k = k;
    scan_test(sc);
}

/* The 9 cells at offset o in dimension d: the layer that a crossing has just made adjacent,
   walked over the other two dimensions e < f (one code path for all d: which face a crossing
   takes is unpredictable). */
static inline void scan_layer(rg_scan *sc, int d, int o)
{
    const rg_gather g = gather_begin(sc);
    const unsigned e = d == 0 ? 1u : 0u, f = d == 2 ? 1u : 2u;
    const uint32_t idx0 = g.part[d][o + 1];
    const unsigned code0 = (unsigned)(o + 1) << (2 * d);
    uint32_t k = 0;
#pragma GCC unroll 3
    for (unsigned a = 0; a < 3; a++)
#pragma GCC unroll 3
        for (unsigned b = 0; b < 3; b++)
            k = scan_cell(sc, &g, k, idx0 + g.part[e][a] + g.part[f][b],
                          (uint8_t)(code0 | a << (2 * e) | b << (2 * f)));
    sc->k = k;
    scan_test(sc);
}

#endif /* RG_SCAN_H */
