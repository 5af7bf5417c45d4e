/*
 * queue.c -- the calendar queue's allocation and its slow paths: finding the earliest entry and
 * laying out a new window (the pushes are inline in queue.h).
 */
#include <math.h>
#include <stdlib.h>

#include "internal.h"

/* A bucket with more entries than this, of different keys, means the width is far too large. */
#define RG_QUEUE_CROWDED 64u

static uint32_t bucket_count(uint32_t n)
{
    return n < 8 ? 16 : 2 * n;
}

int rg_queue_init(rg_queue *q, uint32_t n)
{
    q->n = n;
    q->nbucket = bucket_count(n);
    q->node = rg_alloc_array((size_t)n * sizeof *q->node);
    q->head = rg_alloc_array(((size_t)q->nbucket + 2) * sizeof *q->head);
    if (q->node == NULL || q->head == NULL) {
        rg_queue_free(q);
        return RG_ERR_NOMEM;
    }
    for (uint32_t b = 0; b < q->nbucket + 2; b++)
        q->head[b] = RG_QUEUE_NIL;
    /* all keys +inf, all in the never list; the window is empty and used up */
    q->t0 = 0.0;
    q->width = q->inv_width = 1.0;
    q->cur = q->nbucket;
    q->pops = 0;
    q->windows = 0;
    q->npend = 0;
    q->top_valid = 0;
    for (uint32_t i = n; i-- > 0;) {
        q->node[i].key = INFINITY;
        rg_queue_link(q, i, q->nbucket + 1);
    }
    return RG_OK;
}

void rg_queue_free(rg_queue *q)
{
    free(q->node);
    free(q->head);
    q->node = NULL;
    q->head = NULL;
}

size_t rg_queue_bytes(uint32_t n)
{
    return (size_t)n * sizeof(rg_queue_node) + ((size_t)bucket_count(n) + 2) * sizeof(uint32_t);
}

/* Move every entry of list `from` to the list its key belongs in under the current window. */
static void spread(rg_queue *q, uint32_t from)
{
    uint32_t i = q->head[from];
    while (i != RG_QUEUE_NIL) {
        uint32_t next = q->node[i].next;
        uint32_t list = rg_queue_list(q, q->node[i].key);
        if (list != from) {
            rg_queue_unlink(q, i);
            rg_queue_link(q, i, list);
        }
        i = next;
    }
}

/*
 * Lay out a new window starting at the earliest key of the far list.  Its bucket width aims at
 * RG_QUEUE_PER_BUCKET events per bucket: measured from the events popped in the window just
 * finished when there were enough of them, otherwise (the first window, or a narrowed one)
 * estimated from the far keys, whose density near the earliest is about count / mean offset.
 * `width` > 0 imposes the width instead.
 */
static void new_window(rg_queue *q, double width)
{
    const uint32_t far = q->nbucket;
    double kmin = INFINITY, sum = 0.0;
    uint32_t count = 0;
    for (uint32_t i = q->head[far]; i != RG_QUEUE_NIL; i = q->node[i].next) {
        double k = q->node[i].key;
        kmin = k < kmin ? k : kmin;
        sum += k;
        count++;
    }
    if (!(width > 0.0)) {
        if (q->pops >= 32 && q->cur == q->nbucket)
            width = RG_QUEUE_PER_BUCKET * q->width * (double)q->nbucket / (double)q->pops;
        else if (count > 0)
            width = RG_QUEUE_PER_BUCKET * (sum / count - kmin) / (double)count;
    }
    if (!(width > 0.0) || !isfinite(width))
        width = fmax(fabs(kmin), 1.0) * 1e-6; /* all keys equal: any width will do */
    q->t0 = kmin;
    q->width = width;
    q->inv_width = 1.0 / width;
    q->cur = 0;
    q->pops = 0;
    q->windows++;
    spread(q, far);
}

void rg_queue_find_top(rg_queue *q)
{
    for (;;) {
        while (q->cur < q->nbucket && q->head[q->cur] == RG_QUEUE_NIL)
            q->cur++;
        if (q->cur == q->nbucket) {
            if (q->head[q->nbucket] == RG_QUEUE_NIL) {
                /* nothing but +inf: no event at all */
                q->top_id = q->head[q->nbucket + 1];
                q->top_key = INFINITY;
                q->top_valid = 1;
                return;
            }
            new_window(q, 0.0);
            continue;
        }
        uint32_t best = q->head[q->cur], count = 0;
        double kmin = q->node[best].key, kmax = kmin;
        for (uint32_t i = best; i != RG_QUEUE_NIL; i = q->node[i].next) {
            double k = q->node[i].key;
            best = k < kmin ? i : best;
            kmin = k < kmin ? k : kmin;
            kmax = k > kmax ? k : kmax;
            count++;
        }
        if (count > RG_QUEUE_CROWDED && kmax > kmin) {
            /* far too wide: gather the window back into the far list and narrow it */
            for (uint32_t b = q->cur; b < q->nbucket; b++)
                while (q->head[b] != RG_QUEUE_NIL) {
                    uint32_t i = q->head[b];
                    rg_queue_unlink(q, i);
                    rg_queue_link(q, i, q->nbucket);
                }
            new_window(q, RG_QUEUE_PER_BUCKET * (kmax - kmin) / (double)count);
            continue;
        }
        q->top_id = best;
        q->top_key = kmin;
        q->top_valid = 1;
        return;
    }
}
