/*
 * queue.c -- allocation of the event queue (the hot operations are inline in queue.h).
 */
#include <math.h>
#include <stdlib.h>

#include "queue.h"
#include "roughgas.h"

int rg_queue_init(rg_queue *q, uint32_t n)
{
    q->n = n;
    q->heap = malloc(((size_t)n + 1) * sizeof *q->heap);
    q->pos = malloc((size_t)n * sizeof *q->pos);
    if (q->heap == NULL || q->pos == NULL) {
        rg_queue_free(q);
        return RG_ERR_NOMEM;
    }
    for (uint32_t i = 0; i < n; i++) {
        q->heap[i].key = INFINITY;
        q->heap[i].id = i;
        q->heap[i].pad = 0;
        q->pos[i] = i;
    }
    q->heap[n].key = INFINITY;
    q->heap[n].id = n;
    q->heap[n].pad = 0;
    return RG_OK;
}

void rg_queue_free(rg_queue *q)
{
    free(q->heap);
    free(q->pos);
    q->heap = NULL;
    q->pos = NULL;
}

size_t rg_queue_bytes(const rg_queue *q)
{
    return ((size_t)q->n + 1) * sizeof *q->heap + (size_t)q->n * sizeof *q->pos;
}
