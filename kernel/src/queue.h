/*
 * queue.h -- the event queue.  Every particle has exactly one entry, the time of its earliest
 * predicted event, so the interface is:
 *
 *   rg_queue_init / rg_queue_free   one entry per particle id in [0, n), all keys +inf
 *   rg_queue_push(q, id, key)       (re)schedule particle id at key; its previous entry is
 *                                   invalidated (replaced), so no stale entry is ever popped
 *   rg_queue_top(q) / top_key(q)    the particle with the earliest key, and that key
 *   rg_queue_push_later(q, id, key) the same, but a key beyond the next bucket is linked only at
 *                                   the next rg_queue_flush, due before the next top (the
 *                                   engine's mode at large N: it flushes once per event)
 *
 * Popping is pushing the top particle's next event.  Stale *predictions* (a partner that has
 * collided since) are detected by the engine with collision counters, not here.
 *
 * The implementation is a calendar queue after Paul (J. Comput. Phys. 221, 615, 2007): a window
 * of 2n buckets of equal width in time, each a doubly linked list, plus a "far" list for keys
 * beyond the window and a "never" list for +inf.  A push unlinks and links in O(1); the top is the
 * earliest key of the first non-empty bucket, found by a scan of that bucket (it holds about
 * RG_QUEUE_PER_BUCKET entries) and cached.  When the window is used up, the far list is spread
 * over a new window that starts at its earliest key, with a bucket width measured from the event
 * rate of the window just finished: the calendar follows the cooling gas (events become rarer by
 * many orders of magnitude) with O(n) work once per ~n events, never O(n) per event.  A bucket
 * crowded by a wrong width (a sudden change of rate) starts a new, narrower window at once.
 */
#ifndef RG_QUEUE_H
#define RG_QUEUE_H

#include <stddef.h>
#include <stdint.h>

#include "prefetch.h"

typedef struct rg_queue_node {
    double key;
    uint32_t next; /* next node of the list, RG_QUEUE_NIL at its end                  */
    uint32_t prev; /* previous node, or RG_QUEUE_HEAD | list for the first node       */
} rg_queue_node;

/* Deferred pushes at most (an event pushes one or two entries) */
#define RG_QUEUE_PENDING_MAX 4u

typedef struct rg_queue {
    rg_queue_node *node;  /* n nodes, one per particle                                    */
    uint32_t *head;       /* nbucket window buckets, then the far and the never list       */
    uint32_t n, nbucket;
    uint32_t cur;         /* the first bucket that may hold entries; all before are empty  */
    uint32_t top_id;      /* the cached earliest entry, valid when top_valid               */
    int top_valid;
    double top_key;
    double t0;            /* start of the window                                           */
    double width, inv_width;
    uint64_t pops;        /* entries popped (the top rescheduled) in the current window    */
    uint64_t windows;     /* windows laid out so far (a window's bucket indices are its own) */
    uint32_t npend;       /* pushes waiting for rg_queue_flush (rg_queue_push_later): their
                             nodes and lists                                                */
    uint32_t pend_id[RG_QUEUE_PENDING_MAX], pend_list[RG_QUEUE_PENDING_MAX];
} rg_queue;

#define RG_QUEUE_NIL UINT32_MAX
#define RG_QUEUE_HEAD 0x80000000u /* prev of a list's first node: this bit | the list */
#define RG_QUEUE_WAITING (RG_QUEUE_NIL - 1u) /* prev of a node whose push is deferred */
#define RG_QUEUE_PER_BUCKET 2.0   /* the mean number of events per bucket aimed at      */

int rg_queue_init(rg_queue *q, uint32_t n);
void rg_queue_free(rg_queue *q);
size_t rg_queue_bytes(uint32_t n); /* a queue of n entries */

/* Find the earliest entry (and, when the window is used up, lay out the next window). */
void rg_queue_find_top(rg_queue *q);

static inline uint32_t rg_queue_top(rg_queue *q)
{
    if (!q->top_valid)
        rg_queue_find_top(q);
    return q->top_id;
}

static inline double rg_queue_top_key(rg_queue *q)
{
    if (!q->top_valid)
        rg_queue_find_top(q);
    return q->top_key;
}

/* Drop the deferred push of id, keeping the others in the order they were made. */
static inline void rg_queue_unwait(rg_queue *q, uint32_t id)
{
    uint32_t k = 0;
    while (q->pend_id[k] != id)
        k++;
    q->npend--;
    for (; k < q->npend; k++) {
        q->pend_id[k] = q->pend_id[k + 1];
        q->pend_list[k] = q->pend_list[k + 1];
    }
}

/* Take id out of its list (never a node whose push waits: see rg_queue_push_later). */
static inline void rg_queue_unlink(rg_queue *q, uint32_t id)
{
    rg_queue_node *nd = q->node;
    uint32_t nx = nd[id].next, pv = nd[id].prev;
    if (pv & RG_QUEUE_HEAD)
        q->head[pv & ~RG_QUEUE_HEAD] = nx;
    else
        nd[pv].next = nx;
    if (nx != RG_QUEUE_NIL)
        nd[nx].prev = pv;
}

static inline void rg_queue_link(rg_queue *q, uint32_t id, uint32_t list)
{
    rg_queue_node *nd = q->node;
    uint32_t h = q->head[list];
    nd[id].next = h;
    nd[id].prev = RG_QUEUE_HEAD | list;
    if (h != RG_QUEUE_NIL)
        nd[h].prev = id;
    q->head[list] = id;
}

/* The list a key belongs in: its window bucket (never one before cur), far, or never; without
   branches, since whether a key lands beyond the window is unpredictable. */
static inline uint32_t rg_queue_list(const rg_queue *q, double key)
{
    const double nb = (double)q->nbucket;
    double off = (key - q->t0) * q->inv_width;
    off = off < nb ? off : nb;   /* minsd: +inf and the far future give nbucket */
    off = off > 0.0 ? off : 0.0; /* maxsd */
    uint32_t b = (uint32_t)off;
    b = b < q->cur ? q->cur : b;
    return b + (uint32_t)(key == (double)INFINITY); /* never = nbucket + 1 */
}

/* The cached top after id was (re)linked into list at key. */
static inline void rg_queue_retop(rg_queue *q, uint32_t id, double key, uint32_t list)
{
    if (q->top_valid) {
        if (id == q->top_id) {
            q->pops++;
            if (list == q->cur && key <= q->top_key)
                q->top_key = key;
            else
                q->top_valid = 0;
        } else if (list == q->cur && key < q->top_key) {
            q->top_id = id;
            q->top_key = key;
        }
    }
}

/* Link the pushes that wait (rg_queue_push_later) into their lists, in the order they were made. */
static inline void rg_queue_flush(rg_queue *q)
{
    for (uint32_t k = 0; k < q->npend; k++)
        rg_queue_link(q, q->pend_id[k], q->pend_list[k]);
    q->npend = 0;
}

static inline void rg_queue_push(rg_queue *q, uint32_t id, double key)
{
    rg_queue_unlink(q, id);
    q->node[id].key = key;
    uint32_t list = rg_queue_list(q, key);
    rg_queue_link(q, id, list);
    rg_queue_retop(q, id, key, list);
}

/*
 * rg_queue_push, except that a key whose list lies beyond the next bucket waits: its list head,
 * a cache miss at large N, is prefetched now and written at the next rg_queue_flush, which must
 * come before the next rg_queue_top or rg_queue_push (so no waiting entry is ever due, and no
 * other push meets one).  The order of the entries within every list is the order without
 * waiting, because all pushes to a list beyond the next bucket wait alike until the flush.
 */
static inline void rg_queue_push_later(rg_queue *q, uint32_t id, double key)
{
    if (q->node[id].prev == RG_QUEUE_WAITING)
        rg_queue_unwait(q, id);
    else
        rg_queue_unlink(q, id);
    q->node[id].key = key;
    uint32_t list = rg_queue_list(q, key);
    if (list > q->cur + 1 && list < q->nbucket) {
        if (q->npend == RG_QUEUE_PENDING_MAX)
            rg_queue_flush(q);
        RG_PREFETCH(&q->head[list]);
        q->node[id].prev = RG_QUEUE_WAITING;
        q->pend_id[q->npend] = id;
        q->pend_list[q->npend] = list;
        q->npend++;
    } else {
        rg_queue_link(q, id, list);
    }
    rg_queue_retop(q, id, key, list);
}

#endif /* RG_QUEUE_H */
