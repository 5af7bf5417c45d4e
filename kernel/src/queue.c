/*
 * queue.c -- allocation of the event queue (the hot operations are inline in queue.h).
 */
#include <math.h>
#include <stdlib.h>

#include "queue.h"
#include "roughgas.h"

/* slots: 3 of alignment shift, n entries, 3 pads; rounded up to whole cache lines */
static size_t slot_bytes(uint32_t n)
{
    size_t bytes = ((size_t)n + 6) * sizeof(rg_queue_slot);
    return (bytes + 63) / 64 * 64;
}

int rg_queue_init(rg_queue *q, uint32_t n)
{
    q->n = n;
    q->base = aligned_alloc(64, slot_bytes(n));
    q->pos = malloc((size_t)n * sizeof *q->pos);
    if (q->base == NULL || q->pos == NULL) {
        rg_queue_free(q);
        return RG_ERR_NOMEM;
    }
    /* children of node i start at 4 i + 1, physically at 4 (i + 1): a cache-line boundary */
    q->heap = q->base + 3;
    for (uint32_t i = 0; i < n + 3; i++) {
        q->heap[i].key = INFINITY;
        q->heap[i].id = i < n ? i : n;
        q->heap[i].pad = 0;
    }
    for (uint32_t i = 0; i < n; i++)
        q->pos[i] = i;
    return RG_OK;
}

void rg_queue_free(rg_queue *q)
{
    free(q->base);
    free(q->pos);
    q->base = q->heap = NULL;
    q->pos = NULL;
}

size_t rg_queue_bytes(uint32_t n)
{
    return slot_bytes(n) + (size_t)n * sizeof(uint32_t);
}
