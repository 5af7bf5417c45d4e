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
 * The implementation is an implicit binary min-heap with keys stored beside the ids (one 16-byte
 * slot per entry, so that sifting touches one array) and a position index per particle.  It has
 * no time scale to tune: its cost does not change as the gas cools by many orders of magnitude.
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
    rg_queue_slot *heap; /* heap[0] is the earliest; heap[n] a sentinel at +inf */
    uint32_t *pos;       /* pos[id] = index of id in heap */
    uint32_t n;
} rg_queue;

int rg_queue_init(rg_queue *q, uint32_t n);
void rg_queue_free(rg_queue *q);
size_t rg_queue_bytes(const rg_queue *q);

static inline uint32_t rg_queue_top(const rg_queue *q) { return q->heap[0].id; }
static inline double rg_queue_top_key(const rg_queue *q) { return q->heap[0].key; }

static inline void rg_queue_push(rg_queue *q, uint32_t id, double key)
{
    rg_queue_slot *h = q->heap;
    uint32_t *pos = q->pos;
    uint32_t i = pos[id];
    double old = h[i].key;
    if (key < old) {
        while (i > 0) {
            uint32_t parent = (i - 1) >> 1;
            if (!(key < h[parent].key))
                break;
            h[i] = h[parent];
            pos[h[i].id] = i;
            i = parent;
        }
    } else {
        /* heap[n] is a sentinel with key +inf, so the right child needs no bounds check and the
           smaller child is chosen without a branch */
        uint32_t n = q->n;
        for (;;) {
            uint32_t child = 2 * i + 1;
            if (child >= n)
                break;
            child += (uint32_t)(h[child + 1].key < h[child].key);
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
