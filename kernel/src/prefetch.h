/*
 * prefetch.h -- RG_PREFETCH, the kernel's one software prefetch.
 */
#ifndef RG_PREFETCH_H
#define RG_PREFETCH_H

/*
 * Fetch the cache line at addr ahead of its use (a hint: no effect on results).  Not a plain
 * __builtin_prefetch: GCC takes that for free of side effects, so a function that only
 * prefetches (reading what it needs to find the addresses) counts as pure, and its calls are
 * deleted as dead code.  That silently removed all of the event loop's prefetching until issue
 * 16 (docs/KERNEL_PERFORMANCE.md).  A volatile asm statement is never deleted.
 */
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define RG_PREFETCH(addr) __asm__ volatile("prefetcht0 %0" : : "m"(*(const char *)(addr)))
#elif defined(__GNUC__)
#define RG_PREFETCH(addr)                                                                      \
    do {                                                                                       \
        const void *rg_prefetch_addr_ = (addr);                                                \
        __builtin_prefetch(rg_prefetch_addr_);                                                 \
        __asm__ volatile("" : : "r"(rg_prefetch_addr_));                                       \
    } while (0)
#else
#define RG_PREFETCH(addr) ((void)(addr))
#endif

#endif /* RG_PREFETCH_H */
