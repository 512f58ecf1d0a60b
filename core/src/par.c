/* par.c - parallel for over worker threads, progress reporting, clock.
 * GPL-2.0-or-later. */
#include "trs_internal.h"

#include <pthread.h>
#include <stdatomic.h>
#include <time.h>
#include <unistd.h>

/** Most worker threads one parallel loop starts. */
#define PAR_MAX_THREADS 64

typedef struct par_job {
    trs_par_fn fn;
    void *user;
    size_t n, grain;
    atomic_size_t next;
} par_job;

typedef struct par_arg {
    par_job *job;
    int worker;
} par_arg;

static void par_drain(par_job *job, int worker)
{
    for (;;) {
        size_t b = atomic_fetch_add(&job->next, job->grain);
        size_t e;
        if (b >= job->n)
            break;
        e = b + job->grain < job->n ? b + job->grain : job->n;
        job->fn(job->user, b, e, worker);
    }
}

static void *par_thread(void *p)
{
    par_arg *a = p;
    par_drain(a->job, a->worker);
    return NULL;
}

void trs_par_for(int nthreads, size_t n, size_t grain, trs_par_fn fn, void *user)
{
    pthread_t th[PAR_MAX_THREADS];
    par_arg args[PAR_MAX_THREADS];
    par_job job;
    int started = 0, i;
    if (n == 0)
        return;
    if (grain == 0)
        grain = 1;
    job.fn = fn;
    job.user = user;
    job.n = n;
    job.grain = grain;
    atomic_init(&job.next, 0);
    if (nthreads > PAR_MAX_THREADS)
        nthreads = PAR_MAX_THREADS;
    if ((size_t)nthreads > (n + grain - 1) / grain)
        nthreads = (int)((n + grain - 1) / grain);
    for (i = 1; i < nthreads; i++) {
        args[i].job = &job;
        args[i].worker = i;
        if (pthread_create(&th[i], NULL, par_thread, &args[i]) != 0)
            break;
        started = i;
    }
    par_drain(&job, 0);
    for (i = 1; i <= started; i++)
        pthread_join(th[i], NULL);
}

int trs_ctx_nthreads(const trs_ctx *ctx)
{
    long n;
    if (ctx && ctx->threads > 0)
        return ctx->threads;
    n = sysconf(_SC_NPROCESSORS_ONLN);
    if (n < 1)
        n = 1;
    if (n > PAR_MAX_THREADS)
        n = PAR_MAX_THREADS;
    return (int)n;
}

double trs_now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void trs_progress_init(trs_progress *p, trs_progress_fn fn, void *user)
{
    p->fn = fn;
    p->user = user;
    p->lo = 0.0;
    p->hi = 1.0;
    p->last = -1.0;
    p->cancelled = 0;
}

trs_progress trs_progress_sub(const trs_progress *parent, double lo, double hi)
{
    trs_progress p;
    double w = parent->hi - parent->lo;
    p.fn = parent->fn;
    p.user = parent->user;
    p.lo = parent->lo + lo * w;
    p.hi = parent->lo + hi * w;
    p.last = -1.0;
    p.cancelled = parent->cancelled;
    return p;
}

int trs_progress_report(trs_ctx *ctx, trs_progress *p, double frac, const char *stage)
{
    double f;
    if (!p)
        return TRS_OK;
    if (p->cancelled)
        return trs_err(ctx, TRS_ERR_CANCELLED, "%s: cancelled by the progress callback",
                       stage ? stage : "operation");
    if (!p->fn)
        return TRS_OK;
    if (frac < 0)
        frac = 0;
    if (frac > 1)
        frac = 1;
    f = p->lo + frac * (p->hi - p->lo);
    if (p->last >= 0 && f - p->last < TRS_PROGRESS_MIN_STEP && frac < 1.0)
        return TRS_OK;
    p->last = f;
    if (!p->fn(f, stage ? stage : "", p->user)) {
        p->cancelled = 1;
        return trs_err(ctx, TRS_ERR_CANCELLED, "%s: cancelled by the progress callback",
                       stage ? stage : "operation");
    }
    return TRS_OK;
}
