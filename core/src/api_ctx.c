/* api_ctx.c - the context stage: contexts, their error message, thread
 * count, memory budget and log callback; the allocator and clock helpers
 * for C front ends.  Validates its public arguments (like every
 * api_<stage>.c).  GPL-2.0-or-later. */
#include "trs_internal.h"
#include "io.h"

#include <string.h>

/** Default memory budget for one dense matrix (bytes). */
#define TRS_DEFAULT_MEM_BUDGET ((size_t)512 << 20)

/* ---- context ----------------------------------------------------------- */

TRS_API int trs_ctx_create(trs_ctx **out)
{
    trs_ctx *c;
    if (!out)
        return TRS_ERR_MISUSE;
    *out = NULL;
    c = trs_calloc(1, sizeof *c);
    if (!c)
        return TRS_ERR_NOMEM;
    c->threads = 0;
    c->mem_budget = TRS_DEFAULT_MEM_BUDGET;
    *out = c;
    return TRS_OK;
}

TRS_API void trs_ctx_destroy(trs_ctx *ctx)
{
    if (!ctx)
        return;
    io_crs_ctx_release(ctx);
    trs_mfree(ctx);
}

TRS_API const char *trs_ctx_errmsg(const trs_ctx *ctx) { return ctx ? ctx->errmsg : ""; }

TRS_API int trs_ctx_set_threads(trs_ctx *ctx, int n)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (n < 0 || n > 1024)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_ctx_set_threads: thread count %d out of range 0..1024", n);
    ctx->threads = n;
    return TRS_OK;
}

TRS_API int trs_ctx_set_mem_budget(trs_ctx *ctx, size_t bytes)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (bytes < ((size_t)1 << 20))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_ctx_set_mem_budget: %zu bytes is below the 1 MiB minimum", bytes);
    ctx->mem_budget = bytes;
    return TRS_OK;
}

TRS_API int trs_ctx_set_log(trs_ctx *ctx, trs_log_fn fn, void *user)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    ctx->log = fn;
    ctx->log_user = user;
    return TRS_OK;
}

/* ---- helpers for C front ends: allocator, clock ----------------------------- */

TRS_API void *trs_alloc_array(size_t count, size_t size)
{
    return trs_mallocarray(count, size);
}

TRS_API void *trs_alloc_zero(size_t count, size_t size)
{
    return trs_calloc(count, size);
}

TRS_API double trs_clock_seconds(void)
{
    return trs_now_seconds();
}
