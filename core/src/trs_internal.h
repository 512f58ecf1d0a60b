/* trs_internal.h - private declarations shared by every core module.
 *
 * terrascene core, GPL-2.0-or-later.
 *
 * Nothing here is public API.  Algorithm modules (tin, fmm, mds, flatten,
 * bvh, raycast, shade, texture, metrics, select) include this header and
 * terrascene.h only; they never include GDAL, PROJ or OIIO headers.
 */
#ifndef TRS_INTERNAL_H
#define TRS_INTERNAL_H

#include "terrascene.h"

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- context ---------------------------------------------------------- */

/** Size of the per-context error buffer (bytes, including the NUL). */
#define TRS_ERRMSG_MAX 2048

struct trs_ctx {
    char errmsg[TRS_ERRMSG_MAX]; /* last error, "" when none */
    int threads;                 /* worker threads, >= 1 (0 on input = all cores) */
    size_t mem_budget;           /* bytes a single dense matrix may take */
    trs_log_fn log;              /* warnings sink, may be NULL */
    void *log_user;
    void *proj;                  /* io_crs.c private state (PROJ context + last message), lazily made */
};

/** Record an error in @p ctx and return @p code (so callers can
 *  `return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: ...", fid);`).
 *  @p ctx may be NULL (the message is then dropped). */
int trs_err(trs_ctx *ctx, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/** Append ": <detail>" style text to the current message. */
void trs_err_append(trs_ctx *ctx, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/** Emit a warning through the context's log callback (never fails). */
void trs_warn(trs_ctx *ctx, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/** Effective worker thread count of a context (>= 1). */
int trs_ctx_nthreads(const trs_ctx *ctx);

/* ---- allocation (alloc.c) ---------------------------------------------
 * Every allocation in the core goes through these.  Tests arm a failure
 * with trs_debug_fail_alloc_after() (public, documented as test-only) to
 * walk the failure point through each constructor.  They return NULL on
 * failure (or when the injected failure fires); callers report
 * TRS_ERR_NOMEM.  n == 0 returns a valid unique pointer. Overflow of
 * count*size is detected. */
void *trs_malloc(size_t size);
void *trs_calloc(size_t count, size_t size);
void *trs_realloc(void *ptr, size_t size);
void *trs_mallocarray(size_t count, size_t size);
/** Blocks of at least this many bytes from trs_malloc_big are 2 MB-aligned,
 *  rounded up to whole 2 MB and hinted to be backed by huge pages. */
#define TRS_BIG_ALLOC_BYTES ((size_t)2 << 20)
/** trs_mallocarray for a large block that is written soon after (arrays
 *  read from a scene file, shading records): memory backed by 2 MB pages
 *  where the kernel has them (madvise MADV_HUGEPAGE, a hint), so that
 *  filling 40 MB takes some 20 page faults instead of 10000 (a fault costs
 *  several microseconds in a virtual machine). */
void *trs_malloc_big(size_t count, size_t size);
/** Ask for transparent huge pages over the 2 MB-aligned inside of a buffer
 *  of at least 8 MB not yet touched (Linux, THP in "madvise" mode; a hint,
 *  nothing on failure or elsewhere): its first-touch page faults, a fifth
 *  to a third of some stages' time in a virtual machine, drop 512-fold.
 *  For buffers from malloc/calloc/realloc; trs_malloc_big does it itself. */
void trs_hint_huge(void *p, size_t bytes);
void *trs_reallocarray(void *ptr, size_t count, size_t size);
char *trs_strdup(const char *s);
void trs_mfree(void *ptr);

/* ---- progress ---------------------------------------------------------
 * A progress reporter maps a stage's local fraction [0,1] into the
 * caller's range [lo, hi] and calls the user's callback at most every
 * TRS_PROGRESS_MIN_STEP of the range (or on the final report).
 * trs_progress_report returns 0 to continue, TRS_ERR_CANCELLED to stop
 * (and records "cancelled" in ctx). */
#define TRS_PROGRESS_MIN_STEP 0.005

typedef struct trs_progress {
    trs_progress_fn fn;
    void *user;
    double lo, hi;
    double last;  /* last fraction reported, in [lo,hi] */
    int cancelled;
} trs_progress;

void trs_progress_init(trs_progress *p, trs_progress_fn fn, void *user);
/** A sub-range [lo,hi] (fractions of @p parent's range) of a parent reporter. */
trs_progress trs_progress_sub(const trs_progress *parent, double lo, double hi);
int trs_progress_report(trs_ctx *ctx, trs_progress *p, double frac, const char *stage);

/* ---- parallel for (par.c) --------------------------------------------
 * Runs fn(user, begin, end, worker) over [0, n) in chunks of @p grain,
 * on up to @p nthreads threads (the calling thread is worker 0). Chunks
 * are handed out dynamically; results must not depend on which worker
 * runs a chunk (write by index).  All threads are joined before return.
 * Returns TRS_OK, or TRS_ERR_NOMEM if threads could not be started (then
 * it runs everything on the calling thread and still returns TRS_OK, so
 * the only failure is none: it always completes). */
typedef void (*trs_par_fn)(void *user, size_t begin, size_t end, int worker);
void trs_par_for(int nthreads, size_t n, size_t grain, trs_par_fn fn, void *user);

/* ---- misc --------------------------------------------------------------- */
double trs_now_seconds(void); /* monotonic clock */
/* 64-bit hash of @p n bytes chained from @p h (start with 0; hash.c):
 * detects a damaged blob or a changed array; not cryptographic. */
uint64_t trs_hash64(uint64_t h, const void *data, size_t n);

#define TRS_MIN(a, b) ((a) < (b) ? (a) : (b))
#define TRS_MAX(a, b) ((a) > (b) ? (a) : (b))
#define TRS_UNUSED(x) ((void)(x))
#define TRS_PI 3.14159265358979323846

#ifdef __cplusplus
}
#endif

#endif /* TRS_INTERNAL_H */
