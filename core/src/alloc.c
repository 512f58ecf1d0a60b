/* alloc.c - the one allocator wrapper of the core.
 *
 * Every allocation goes through trs_malloc & co so tests can make the n-th
 * allocation fail (trs_debug_fail_alloc_after) and prove that every error
 * path frees what it took.  The failure counter is thread-local: it is the
 * only mutable static state of the library and is used by tests only.
 * GPL-2.0-or-later. */
#if !defined(_DEFAULT_SOURCE)
#define _DEFAULT_SOURCE 1 /* madvise */
#endif
#include "trs_internal.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

static _Thread_local long fail_countdown = -1; /* <0: disarmed */
static _Thread_local long alloc_count = 0;

static int should_fail(void)
{
    alloc_count++;
    if (fail_countdown < 0)
        return 0;
    if (fail_countdown == 0) {
        fail_countdown = -1;
        return 1;
    }
    fail_countdown--;
    return 0;
}

TRS_API long trs_debug_fail_alloc_after(long n)
{
    long c = alloc_count;
    alloc_count = 0;
    fail_countdown = n < 0 ? -1 : n;
    return c;
}

void *trs_malloc(size_t size)
{
    if (should_fail())
        return NULL;
    return malloc(size ? size : 1);
}

void *trs_calloc(size_t count, size_t size)
{
    if (should_fail())
        return NULL;
    if (count == 0 || size == 0)
        return calloc(1, 1);
    return calloc(count, size);
}

void *trs_malloc_big(size_t count, size_t size)
{
#if defined(MADV_HUGEPAGE)
    const size_t huge = (size_t)2 << 20;
    size_t n = count * size, r;
    void *p = NULL;
    if (size && count > SIZE_MAX / size)
        return NULL;
    if (n >= TRS_BIG_ALLOC_BYTES && n <= SIZE_MAX - huge) {
        /* whole 2 MB pages: aligned and rounded up, so that no part of the
         * block falls back to 4 kB pages (a block of malloc's has up to
         * 2 MB of them at each end: a thousand faults); the price is at
         * most one partly used 2 MB page resident per block */
        if (should_fail())
            return NULL;
        r = (n + huge - 1) & ~(huge - 1);
        if (posix_memalign(&p, huge, r) != 0)
            return NULL;
        madvise(p, r, MADV_HUGEPAGE); /* a hint: no error without huge pages */
        return p;
    }
#endif
    return trs_mallocarray(count, size);
}

void trs_hint_huge(void *p, size_t bytes)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const uintptr_t hp = (uintptr_t)2 << 20;
    uintptr_t a = ((uintptr_t)p + hp - 1) & ~(hp - 1), e = ((uintptr_t)p + bytes) & ~(hp - 1);
    if (p && bytes >= 4 * hp && e > a)
        (void)madvise((void *)a, (size_t)(e - a), MADV_HUGEPAGE);
#else
    (void)p;
    (void)bytes;
#endif
}

void *trs_mallocarray(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size)
        return NULL;
    return trs_malloc(count * size);
}

void *trs_realloc(void *ptr, size_t size)
{
    if (should_fail())
        return NULL;
    return realloc(ptr, size ? size : 1);
}

void *trs_reallocarray(void *ptr, size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size)
        return NULL;
    return trs_realloc(ptr, count * size);
}

char *trs_strdup(const char *s)
{
    size_t n;
    char *d;
    if (!s)
        return NULL;
    n = strlen(s) + 1;
    d = trs_malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void trs_mfree(void *ptr) { free(ptr); }

TRS_API void trs_free(void *ptr) { free(ptr); }

/* The allocator for front ends (terrascene.h): the same wrapper, so the
 * allocation-failure hook reaches what they allocate too. */
TRS_API void *trs_alloc(size_t size) { return trs_malloc(size); }

TRS_API void *trs_alloc_resize(void *ptr, size_t count, size_t size) { return trs_reallocarray(ptr, count, size); }
