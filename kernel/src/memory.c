/*
 * memory.c -- allocation of the kernel's large arrays.
 *
 * At N = 10^5 and beyond the per-particle arrays are far larger than what the TLB maps with 4 KiB
 * pages, and every event touches a few random particles: without huge pages most of those touches
 * also miss the TLB.  Arrays of 2 MiB and more are therefore aligned to 2 MiB and advised as huge
 * pages where the system allows it (Linux's transparent huge pages in "madvise" mode); elsewhere,
 * or when the advice is refused, they are ordinary memory and only slower.
 */
#define _DEFAULT_SOURCE /* madvise */
#include <stdlib.h>
#include <sys/mman.h>

#include "internal.h"

#define RG_HUGE_PAGE ((size_t)2 << 20)

void *rg_alloc_array(size_t bytes)
{
    size_t align = bytes >= RG_HUGE_PAGE ? RG_HUGE_PAGE : 64;
    size_t size = (bytes + align - 1) / align * align;
    if (size == 0)
        size = align;
    void *mem = aligned_alloc(align, size);
#if defined(MADV_HUGEPAGE)
    if (mem != NULL && align == RG_HUGE_PAGE)
        (void)madvise(mem, size, MADV_HUGEPAGE); /* advice only: refusal leaves 4 KiB pages */
#endif
    return mem;
}
