/*
 * test_queue.c -- the calendar event queue (kernel/src/queue.h) against a brute-force minimum:
 * an event-loop-like sequence of pops and reschedules whose time scale falls and rises by orders
 * of magnitude (the cooling gas), +inf keys, equal keys, a sudden crowding of one bucket, and
 * deferred pushes.
 */
#include <stdint.h>

#include "harness.h"
#include "internal.h"

/* a small deterministic generator (xorshift64*), uniform in (0, 1) */
static double uniform(uint64_t *state)
{
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    return ((double)((*state * 2685821657736338717ull) >> 11) + 0.5) / 9007199254740992.0;
}

/* the earliest key (ties: any holder of it) by brute force */
static double brute_min(const double *keys, uint32_t n)
{
    double m = INFINITY;
    for (uint32_t i = 0; i < n; i++)
        m = keys[i] < m ? keys[i] : m;
    return m;
}

/* key rounded up to a multiple of grain (grain > 0: many equal keys), never below itself */
static double tick(double key, double grain)
{
    return grain > 0.0 ? ceil(key / grain) * grain : key;
}

/*
 * Pop and reschedule `steps` times; the popped particle's next key is now + an exponential
 * variate of mean `scale(step)`, plus a random other particle rescheduled (a collision partner).
 * Returns the number of mismatches between the queue's top and the brute-force minimum; when
 * width_ratio is given, it receives the final bucket width over the one aimed at (about
 * RG_QUEUE_PER_BUCKET pops per bucket, at n / scale pops per unit time).
 */
static int drive_queue(uint32_t n, uint32_t steps, double (*scale)(uint32_t), double inf_fraction,
                       double grain, int defer, double *width_ratio, uint64_t *trace)
{
    rg_queue q;
    CHECK(rg_queue_init(&q, n) == RG_OK);
    uint64_t order = 1469598103934665603ull; /* FNV-1a of the popped ids, in order */
    double *keys = malloc(n * sizeof *keys);
    uint64_t rng = 0x9e3779b97f4a7c15ull;
    int mismatches = 0;
    CHECK(rg_queue_top_key(&q) == INFINITY);
    for (uint32_t i = 0; i < n; i++) {
        keys[i] = uniform(&rng) < inf_fraction ? INFINITY : -scale(0) * log(uniform(&rng));
        rg_queue_push(&q, i, keys[i]);
    }
    void (*push)(rg_queue *, uint32_t, double) = defer ? rg_queue_push_later : rg_queue_push;
    for (uint32_t s = 0; s < steps; s++) {
        rg_queue_flush(&q);
        double now = rg_queue_top_key(&q);
        uint32_t top = rg_queue_top(&q);
        order = (order ^ top) * 1099511628211ull;
        if (now != brute_min(keys, n) || keys[top] != now)
            mismatches++;
        if (now == INFINITY)
            break;
        keys[top] = tick(now - scale(s) * log(uniform(&rng)), grain);
        push(&q, top, keys[top]);
        uint32_t other = (uint32_t)(uniform(&rng) * n);
        keys[other] = uniform(&rng) < inf_fraction ? INFINITY
                                                   : tick(now - scale(s) * log(uniform(&rng)), grain);
        push(&q, other, keys[other]);
    }
    if (width_ratio != NULL)
        *width_ratio = q.width / (RG_QUEUE_PER_BUCKET * scale(steps) / (double)n);
    if (trace != NULL)
        *trace = order;
    free(keys);
    rg_queue_free(&q);
    return mismatches;
}

static int drive_width(uint32_t n, uint32_t steps, double (*scale)(uint32_t), double inf_fraction,
                       double *width_ratio)
{
    return drive_queue(n, steps, scale, inf_fraction, 0.0, 0, width_ratio, NULL);
}

static int drive(uint32_t n, uint32_t steps, double (*scale)(uint32_t), double inf_fraction)
{
    return drive_width(n, steps, scale, inf_fraction, NULL);
}

static double steady(uint32_t s) { (void)s; return 1.0; }
/* the event rate falls by 10^6 over the run, then would rise again */
static double cooling(uint32_t s) { return pow(10.0, 6.0 * (double)s / 200000.0); }
static double heating(uint32_t s) { return pow(10.0, -6.0 * (double)s / 200000.0); }
/* a sudden 10^4-fold jump of the event rate halfway */
static double jump(uint32_t s) { return s < 50000 ? 1.0 : 1e-4; }

static void test_order_steady(void)
{
    CHECK(drive(1000, 200000, steady, 0.0) == 0);
    CHECK(drive(2, 10000, steady, 0.0) == 0);
    CHECK(drive(7, 10000, steady, 0.0) == 0);
}

static void test_order_cooling_and_heating(void)
{
    /* The order stays exact, and the bucket width follows the rate over 6 decades both ways.
       A window is set from the rate of the one before, and here the rate changes 2.3-fold per
       window (6000 buckets of 2 pops): the width lags by that much cooling (measured 0.62),
       a little more heating (measured 9.6; the crowding guard only acts at 32 per bucket). */
    double ratio = 0.0;
    CHECK(drive_width(3000, 200000, cooling, 0.0, &ratio) == 0);
    CHECK(ratio > 0.25 && ratio < 4.0);
    CHECK(drive_width(3000, 200000, heating, 0.0, &ratio) == 0);
    CHECK(ratio > 0.25 && ratio < 16.0);
    CHECK(drive(3000, 100000, jump, 0.0) == 0);
}

static void test_infinite_keys(void)
{
    CHECK(drive(500, 50000, steady, 0.3) == 0);
    /* all keys +inf: no event, and the top says so */
    rg_queue q;
    CHECK(rg_queue_init(&q, 10) == RG_OK);
    for (uint32_t i = 0; i < 10; i++)
        rg_queue_push(&q, i, INFINITY);
    CHECK(rg_queue_top_key(&q) == INFINITY);
    CHECK(rg_queue_top(&q) < 10);
    rg_queue_push(&q, 4, 2.5);
    CHECK(rg_queue_top(&q) == 4 && rg_queue_top_key(&q) == 2.5);
    rg_queue_free(&q);
}

/*
 * Deferred pushes (rg_queue_push_later, the engine's mode at large N: a push beyond the next
 * bucket is linked at the next rg_queue_flush) keep the order exact and pop the very same sequence of entries as
 * immediate pushes, ties among equal keys included (the order within a bucket decides them),
 * through cooling, heating and +inf keys.
 */
static void test_deferred_pushes_change_nothing(void)
{
    double (*scales[])(uint32_t) = {steady, cooling, heating, jump};
    for (int k = 0; k < 4; k++)
        for (int tied = 0; tied < 2; tied++) {
            /* tied: keys on a grid of 1/3000 of the mean interval, so that many are equal */
            double grain = tied ? 1.0 / 3000.0 : 0.0;
            uint64_t now_order = 0, deferred_order = 1;
            CHECK(drive_queue(3000, 100000, scales[k], 0.1, grain, 0, NULL, &now_order) == 0);
            CHECK(drive_queue(3000, 100000, scales[k], 0.1, grain, 1, NULL, &deferred_order) == 0);
            CHECK(now_order == deferred_order);
        }
}

/* many entries at one key, and one bucket crowded far beyond its share */
static void test_equal_and_crowded_keys(void)
{
    rg_queue q;
    const uint32_t n = 2000;
    CHECK(rg_queue_init(&q, n) == RG_OK);
    for (uint32_t i = 0; i < n; i++)
        rg_queue_push(&q, i, i < n / 2 ? 1.0 : 1.0 + (double)i);
    CHECK(rg_queue_top_key(&q) == 1.0);
    /* pop the n/2 equal keys one by one, each rescheduled far away */
    for (uint32_t k = 0; k < n / 2; k++) {
        CHECK(rg_queue_top_key(&q) == 1.0);
        rg_queue_push(&q, rg_queue_top(&q), 1e9 + (double)k);
    }
    CHECK(rg_queue_top_key(&q) == 1.0 + (double)(n / 2));
    /* now crowd the current bucket with distinct keys packed into a tiny interval */
    double now = rg_queue_top_key(&q);
    for (uint32_t i = 0; i < n / 2; i++)
        rg_queue_push(&q, i, now + 1e-9 * (double)(n / 2 - i));
    double last = now;
    for (uint32_t k = 0; k < n; k++) {
        double key = rg_queue_top_key(&q);
        CHECK(key >= last);
        last = key;
        rg_queue_push(&q, rg_queue_top(&q), INFINITY);
    }
    CHECK(rg_queue_top_key(&q) == INFINITY);
    rg_queue_free(&q);
}

int main(void)
{
    RUN(test_order_steady);
    RUN(test_order_cooling_and_heating);
    RUN(test_infinite_keys);
    RUN(test_equal_and_crowded_keys);
    RUN(test_deferred_pushes_change_nothing);
    DONE();
}
