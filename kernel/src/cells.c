/*
 * cells.c -- the periodic cell grid.  Cells have edge w >= a (with a small margin against
 * round-off), so that two spheres can touch only when they sit in the same or in adjacent cells;
 * with at least three cells per edge each adjacent cell stands for exactly one periodic image.
 */
#include <math.h>
#include <stdlib.h>

#include "internal.h"

/* The cell edge is at least a (1 + RG_CELL_MARGIN). */
#define RG_CELL_MARGIN 1e-6

uint32_t rg_cells_per_edge(uint32_t n, double box)
{
    double m = floor(box / (1.0 + RG_CELL_MARGIN));
    if (m < 3.0)
        m = 3.0; /* the box is >= 3 a by validation; 3 cells of edge L/3 >= a */
    /* At low density cap the grid at 8 cells per particle: more empty cells cost memory and save
       nothing.  Below the cap the smallest cells (edge a) are the fastest: a scan's pair tests
       cost more than the cell crossings that larger cells would save (measured: cells of 1.11 a
       were 10 % slower than cells of 1.0 a at phi = 0.1).  Coordinates are packed in 9 bits. */
    double cap = fmin(fmax(3.0, floor(cbrt(8.0 * (double)n))), (double)(1u << RG_COORD_BITS));
    if (m > cap)
        m = cap;
    return (uint32_t)m;
}

int rg_cells_init(rg_cells *c, uint32_t n, double box)
{
    c->m = rg_cells_per_edge(n, box);
    double m = (double)c->m;
    c->box = box;
    c->width = box / m;
    size_t ncell = (size_t)c->m * c->m * c->m;
    c->none = n;
    c->head = rg_alloc_array(ncell * sizeof *c->head);
    if (c->head == NULL)
        return RG_ERR_NOMEM;
    for (size_t i = 0; i < ncell; i++)
        c->head[i] = n;
    return RG_OK;
}

void rg_cells_free(rg_cells *c)
{
    free(c->head);
    c->head = NULL;
}

size_t rg_cells_bytes(uint32_t m)
{
    return (size_t)m * m * m * sizeof(uint32_t);
}

uint32_t rg_cells_locate(const rg_cells *c, const double x[3])
{
    uint32_t idx[3];
    for (int d = 0; d < 3; d++) {
        double k = floor(x[d] / c->width);
        if (k < 0.0)
            k = 0.0;
        if (k > (double)(c->m - 1))
            k = (double)(c->m - 1);
        idx[d] = (uint32_t)k;
    }
    return (idx[2] * c->m + idx[1]) * c->m + idx[0];
}

void rg_cells_insert(rg_cells *c, rg_particle *p, uint32_t i, uint32_t cell)
{
    p[i].next = c->head[cell];
    c->head[cell] = i;
}

/* Unlink i from its cell's list, found by a walk from the head: lists are short (a cell of edge
   about a holds one sphere or none at low density), and the walk reads records that the scans
   touch anyway, where a back link would be one more cache line per move. */
void rg_cells_remove(rg_cells *c, rg_particle *p, uint32_t i, uint32_t cell)
{
    uint32_t *link = &c->head[cell];
    while (*link != i)
        link = &p[*link].next;
    *link = p[i].next;
}
