/*
 * queue.h -- the event queue.  Every particle has exactly one entry, the time of its earliest
 * predicted event, so the interface is:
 *
 *   rg_queue_init / rg_queue_free   one entry per particle id in [0, n), all keys +inf
 *   rg_queue_push(q, id, key)       (re)schedule particle id at key; its previous entry is
 *                                   invalidated (replaced), so no stale entry is ever popped
 *   rg_queue_top(q) / top_key(q)    the particle with the earliest key, and that key
 *
 * Popping is pushing the top particle's next event.  Stale *predictions* (a partner that has
 * collided since) are detected by the engine with collision counters, not here.
 *
 * The implementation is an implicit 4-ary min-heap with keys stored beside the ids (16-byte
 * slots) and a position index per particle.  The four children of a node fill one 64-byte cache
 * line (the array is aligned and shifted by three slots), so a sift touches one line per level
 * and half as many levels as a binary heap: at N = 10^6 that is what the heap costs.  It has no
 * time scale to tune: its cost does not change as the gas cools by many orders of magnitude.
 * Swapping it for a calendar queue means reimplementing these five functions.
 */
#ifndef RG_QUEUE_H
#define RG_QUEUE_H

#include <stddef.h>
#include <stdint.h>

typedef struct rg_queue_slot {
    double key;
    uint32_t id;
    uint32_t pad;
} rg_queue_slot;

typedef struct rg_queue {
    rg_queue_slot *base; /* the allocation, 64-byte aligned                                 */
    rg_queue_slot *heap; /* base + 3: heap[0] is the earliest; heap[n..n+2] are +inf pads    */
    uint32_t *pos;       /* pos[id] = index of id in heap                                   */
    uint32_t n;
} rg_queue;

#define RG_QUEUE_ARITY 4u

int rg_queue_init(rg_queue *q, uint32_t n);
void rg_queue_free(rg_queue *q);
size_t rg_queue_bytes(uint32_t n); /* a queue of n entries */

static inline uint32_t rg_queue_top(const rg_queue *q) { return q->heap[0].id; }
static inline double rg_queue_top_key(const rg_queue *q) { return q->heap[0].key; }

static inline void rg_queue_push(rg_queue *q, uint32_t id, double key)
{
    rg_queue_slot *h = q->heap;
    uint32_t *pos = q->pos;
    uint32_t i = pos[id];
    if (key < h[i].key) {
        while (i > 0) {
            uint32_t parent = (i - 1) / RG_QUEUE_ARITY;
            if (!(key < h[parent].key))
                break;
            h[i] = h[parent];
            pos[h[i].id] = i;
            i = parent;
        }
    } else {
        /* the pads at +inf let the last node's missing children be compared without a check;
           the smallest of the four is chosen without branches */
        const uint32_t n = q->n;
        for (;;) {
            uint32_t c = RG_QUEUE_ARITY * i + 1;
            if (c >= n)
                break;
            uint32_t a = c + (uint32_t)(h[c + 1].key < h[c].key);
            uint32_t b = c + 2 + (uint32_t)(h[c + 3].key < h[c + 2].key);
            uint32_t child = h[b].key < h[a].key ? b : a;
            if (!(h[child].key < key))
                break;
            h[i] = h[child];
            pos[h[i].id] = i;
            i = child;
        }
    }
    h[i].key = key;
    h[i].id = id;
    pos[id] = i;
}

#endif /* RG_QUEUE_H */
