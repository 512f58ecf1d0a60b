/* api_flatten.c - public entry points of the texture-coordinate stage
 * (flattening / projection) and the distortion metrics: argument
 * validation, then flatten.c / metrics.c; and the parcel / part scheduler
 * flat_tin (declared in flatten.h), which runs the parts on the worker
 * threads.  GPL-2.0-or-later. */
#include "trs_internal.h"
#include "flatten.h"
#include "mds.h"
#include "metrics.h"
#include "scene.h"

#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/** Default cap on ARAP iterations.  The refinement stops earlier when
 *  converged (relative energy tolerance, arap.h): 20-55 iterations on
 *  the generated corpus (tests/cli/test_flatten_corpus.py) and on steep
 *  terrain of 2k-150k vertices. */
#define FLAT_DEFAULT_REFINE 100
/** Default METRIC scale: ground metres per texture repeat. */
#define FLAT_DEFAULT_METRES 25.0
/** Most ARAP iterations accepted. */
#define FLAT_MAX_REFINE 10000

TRS_API void trs_flatten_opts_init(trs_flatten_opts *opts)
{
    if (!opts)
        return;
    memset(opts, 0, sizeof *opts);
    opts->method = TRS_MAP_FLATTEN;
    opts->scale = TRS_SCALE_FIT;
    opts->metres_per_repeat = FLAT_DEFAULT_METRES;
    opts->refine = FLAT_DEFAULT_REFINE;
    opts->azimuth = NULL;
    opts->landmarks = 0;
}

static int check_opts(trs_ctx *ctx, const char *fn, const trs_flatten_opts *o)
{
    if (o->method != TRS_MAP_FLATTEN && o->method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: method %d is not TRS_MAP_FLATTEN or TRS_MAP_PROJECTION", fn,
                       o->method);
    if (o->scale != TRS_SCALE_FIT && o->scale != TRS_SCALE_METRIC)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: scale %d is not TRS_SCALE_FIT or TRS_SCALE_METRIC", fn,
                       o->scale);
    if (o->scale == TRS_SCALE_METRIC && !(o->metres_per_repeat > 0 && isfinite(o->metres_per_repeat)))
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: metres_per_repeat %g must be positive and finite", fn,
                       o->metres_per_repeat);
    if (o->refine < 0 || o->refine > FLAT_MAX_REFINE)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: refine %d out of range 0..%d", fn, o->refine,
                       FLAT_MAX_REFINE);
    return TRS_OK;
}

static int check_mesh(trs_ctx *ctx, const char *fn, size_t nv, const double *xyz, size_t nt,
                      const int32_t *tris)
{
    size_t i;
    if (!xyz || !tris)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: NULL xyz or tris", fn);
    if (nv < 3 || nt < 1)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: need at least 3 vertices and 1 triangle (got %zu, %zu)",
                       fn, nv, nt);
    if (nv > (size_t)INT32_MAX)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: %zu vertices is too many", fn, nv);
    for (i = 0; i < 3 * nv; i++)
        if (!isfinite(xyz[i]))
            return trs_err(ctx, TRS_ERR_INPUT, "%s: vertex %zu has a non-finite coordinate", fn, i / 3);
    for (i = 0; i < 3 * nt; i++)
        if (tris[i] < 0 || (size_t)tris[i] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT, "%s: triangle %zu has vertex index %ld out of range 0..%zu",
                           fn, i / 3, (long)tris[i], nv - 1);
    return TRS_OK;
}

TRS_API int trs_scene_flatten(trs_ctx *ctx, trs_scene *scene, const trs_flatten_opts *opts,
                              trs_progress_fn progress, void *user)
{
    trs_flatten_opts o;
    trs_progress prog;
    flat_result *r = NULL;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_flatten: NULL scene");
    if (opts)
        o = *opts;
    else
        trs_flatten_opts_init(&o);
    rc = check_opts(ctx, "trs_scene_flatten", &o);
    if (rc)
        return rc;
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_flatten: the scene has no TIN yet (trs_scene_build_tin)");
    if (o.azimuth && scene->tin->nparcels > scene->nparcels && !scene->from_mesh)
        return trs_err(ctx, TRS_ERR_INTERNAL, "trs_scene_flatten: TIN has more parcels than the scene");
    if (o.azimuth) {
        size_t i;
        for (i = 0; i < scene->tin->nparcels; i++)
            if (isinf(o.azimuth[i]))
                return trs_err(ctx, TRS_ERR_INPUT, "trs_scene_flatten: parcel %zu: infinite azimuth", i);
    }
    trs_progress_init(&prog, progress, user);
    rc = flat_tin(ctx, scene->tin,
                  scene->tin->nparcels <= scene->nparcels ? scene->fid : NULL, &o, &prog, &r);
    if (rc)
        return rc;
    rc = trs_progress_report(ctx, &prog, 1.0, "flattening");
    if (rc) {
        flat_result_destroy(r);
        return rc;
    }
    scene_drop_derived(scene, 3);
    flat_result_destroy(scene->uv[o.method]);
    scene->uv[o.method] = r;
    return TRS_OK;
}

/* ---- the parcel / part scheduler (flat_tin) ------------------------------
 *
 * Every parcel is cut into its connected parts (triangles joined through
 * shared vertices); each part is flattened on its own by flat_surface.
 * Scheduling (the cause of "two threads slower than one": the old loop ran
 * the parts one after another and let each small part start and join its
 * own worker threads three or four times, in fast marching's stencil
 * build, its grouping and its sources, so 100k small parcels cost some
 * 400,000 thread starts and context switches):
 *   - big parts (FLAT_BIG_TRIS triangles or more, or whose full MDS matrix
 *     would take more than its share of the memory budget) run one after
 *     another on the calling thread, each with all the context's threads
 *     inside (fast marching sources, ARAP steps) and its own progress;
 *     but when there are at least as many parts of FLAT_BIG_TRIS triangles
 *     as threads they join the parallel loop below (part_is_big);
 *   - all other parts run in one parallel loop over parts, largest first,
 *     one part per worker at a time, one thread inside each part.
 * A part's result does not depend on which worker ran it nor on the
 * thread count (flat_surface is deterministic for any inner thread count;
 * tests/c/test_par.c checks it bit for bit).  Progress and cancellation are
 * handled on the calling thread only (worker 0 of trs_par_for); warnings
 * raised inside parts are collected and replayed on the calling thread in
 * part order, each naming its parcel.  The first failing part (in part
 * order among those that ran) gives the error, naming its parcel's fid.
 * Extra memory: 4 bytes per parcel triangle (part lists), 24 bytes per
 * part, and per worker 4 bytes per TIN vertex plus the largest part's
 * local copy. */

/** Parts with at least this many triangles run alone, with every worker
 *  thread inside them, and report their own progress. */
#define FLAT_BIG_TRIS 20000

typedef struct flat_part {
    size_t parcel;  /* parcel index */
    size_t off;     /* first entry in the part triangle list */
    size_t nt, nv;  /* triangles, vertices */
    int32_t comp;   /* component index within the parcel */
    int32_t pad;
} flat_part;

typedef struct flat_warn {
    size_t part;
    char *msg;
} flat_warn;

typedef struct flat_worker {
    trs_ctx wc;         /* copy of the caller's settings; own message and log */
    int32_t *loc;       /* TIN vertex -> local id, -1 (nv of the TIN) */
    int32_t *glob, *ltri;
    double *lxyz, *luv;
    size_t cur;         /* part being run (for warnings) */
    size_t err_part;    /* first failing part, (size_t)-1 none */
    int err_rc;
    char err_msg[TRS_ERRMSG_MAX];
    flat_warn *warn;
    size_t nwarn, capwarn;
    int warn_nomem;
} flat_worker;

typedef struct flat_sched {
    trs_ctx *ctx;
    const tin_mesh *tin;
    const trs_flatten_opts *opts;
    flat_result *r;
    const flat_part *parts;
    const int32_t *ptri;    /* triangles of each part, contiguous */
    const size_t *order;    /* small parts, largest first */
    flat_worker *w;
    trs_progress *prog;
    size_t total;           /* parcel triangles */
    atomic_size_t done;     /* triangles flattened */
    atomic_int stop;
    int cancel_rc;          /* set by worker 0 when the progress callback stops */
} flat_sched;

static void worker_log(const char *message, void *user)
{
    flat_worker *w = user;
    if (w->nwarn == w->capwarn) {
        size_t cap = w->capwarn ? 2 * w->capwarn : 8;
        flat_warn *nw = trs_reallocarray(w->warn, cap, sizeof *nw);
        if (!nw) {
            w->warn_nomem = 1;
            return;
        }
        w->warn = nw;
        w->capwarn = cap;
    }
    w->warn[w->nwarn].part = w->cur;
    w->warn[w->nwarn].msg = trs_strdup(message);
    if (!w->warn[w->nwarn].msg) {
        w->warn_nomem = 1;
        return;
    }
    w->nwarn++;
}

static int warn_cmp(const void *a, const void *b)
{
    const flat_warn *x = a, *y = b;
    return x->part < y->part ? -1 : x->part > y->part ? 1 : 0;
}

/* Flatten part k with worker w (its context set to nthreads inner threads). */
static int run_part(flat_sched *S, flat_worker *w, size_t k, trs_progress *prog)
{
    const flat_part *pt = &S->parts[k];
    const tin_mesh *tin = S->tin;
    const int32_t *tl = S->ptri + pt->off;
    size_t nv = 0, j;
    double az = 0;
    flat_stats st;
    int rc, c;
    if (S->opts->azimuth && isfinite(S->opts->azimuth[pt->parcel]))
        az = S->opts->azimuth[pt->parcel];
    for (j = 0; j < pt->nt; j++)
        for (c = 0; c < 3; c++) {
            int32_t g = tin->tri[3 * (size_t)tl[j] + (size_t)c];
            if (w->loc[g] < 0) {
                w->loc[g] = (int32_t)nv;
                w->glob[nv] = g;
                memcpy(w->lxyz + 3 * nv, tin->xyz + 3 * (size_t)g, 3 * sizeof *w->lxyz);
                nv++;
            }
            w->ltri[3 * j + (size_t)c] = w->loc[g];
        }
    for (j = 0; j < nv; j++)
        w->loc[w->glob[j]] = -1;
    w->cur = k;
    w->wc.errmsg[0] = 0;
    rc = flat_surface(&w->wc, nv, w->lxyz, pt->nt, w->ltri, S->opts, az, w->luv, prog, &st);
    if (rc)
        return rc;
    {
        /* the part's refinement record (parts are numbered parcel by parcel,
         * component by component, as r->part_start counts them) */
        trs_flatten_part *fp = &S->r->parts[k];
        memset(fp, 0, sizeof *fp);
        fp->iterations = st.arap.iterations;
        fp->converged = st.arap.converged;
        fp->energy = st.arap.energy_end;
        fp->energy_start = st.arap.energy_start;
        fp->start = st.start;
        fp->guard = st.guard;
        fp->triangles = pt->nt;
    }
    for (j = 0; j < pt->nt; j++) {
        size_t t = (size_t)tl[j];
        for (c = 0; c < 3; c++) {
            size_t lv = (size_t)w->ltri[3 * j + (size_t)c];
            S->r->uv[6 * t + 2 * (size_t)c] = w->luv[2 * lv];
            S->r->uv[6 * t + 2 * (size_t)c + 1] = w->luv[2 * lv + 1];
        }
    }
    return TRS_OK;
}

static void part_failed(flat_worker *w, size_t k, int rc)
{
    if (w->err_part == (size_t)-1 || k < w->err_part) {
        w->err_part = k;
        w->err_rc = rc;
        snprintf(w->err_msg, sizeof w->err_msg, "%s", w->wc.errmsg);
    }
}

static void small_parts(void *user, size_t b, size_t e, int worker)
{
    flat_sched *S = user;
    flat_worker *w = &S->w[worker];
    size_t i;
    for (i = b; i < e; i++) {
        size_t k = S->order[i], d;
        int rc;
        if (atomic_load(&S->stop))
            return;
        rc = run_part(S, w, k, NULL);
        if (rc) {
            part_failed(w, k, rc);
            atomic_store(&S->stop, 1);
            return;
        }
        d = atomic_fetch_add(&S->done, S->parts[k].nt) + S->parts[k].nt;
        if (worker == 0 && S->prog && S->total) {
            rc = trs_progress_report(S->ctx, S->prog, (double)d / (double)S->total, "flattening");
            if (rc) {
                S->cancel_rc = rc;
                atomic_store(&S->stop, 1);
                return;
            }
        }
    }
}

/* qsort has no user pointer: sort (size, index) keys instead */
typedef struct part_key {
    size_t nt, k;
} part_key;

static int key_cmp(const void *a, const void *b)
{
    const part_key *x = a, *y = b;
    if (x->nt != y->nt)
        return x->nt > y->nt ? -1 : 1;
    return x->k < y->k ? -1 : x->k > y->k ? 1 : 0;
}

static int32_t uf_find(int32_t *par, int32_t x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

/* A part whose full MDS matrix would take more than its share of the
 * budget runs alone; so does one of FLAT_BIG_TRIS triangles or more, unless
 * there are at least as many such parts as threads (@p many_big): then they
 * run side by side, one thread each, which beats one after another with
 * all threads inside (ARAP's factorisation is mostly serial: 1M triangles
 * in 4 parcels, 2 threads, 6.6 s one after another). */
static int part_is_big(const flat_part *pt, int nth, size_t budget, int many_big, int full_mds)
{
    /* the n x n matrix exists only on the forced full path (auto mode takes
     * landmark MDS above a few dozen vertices, mds.h) */
    return (pt->nt >= FLAT_BIG_TRIS && !many_big) ||
           (full_mds && nth > 1 && budget && pt->nv > 0 &&
            pt->nv > budget / (size_t)nth / sizeof(double) / pt->nv);
}

/* The parts of a scene and the order they run in (flat_tin's plan). */
typedef struct flat_plan {
    flat_part *parts;
    size_t nparts;
    int32_t *ptri;    /* triangles of each part, contiguous (parts[k].off) */
    size_t *order;    /* small parts, largest first */
    size_t nsmall;
    size_t max_t, max_v;           /* largest part (worker 0 also runs the big ones) */
    size_t max_small_t, max_small_v;
    int many_big;
} flat_plan;

static void plan_free(flat_plan *pl)
{
    trs_mfree(pl->parts);
    trs_mfree(pl->ptri);
    trs_mfree(pl->order);
    memset(pl, 0, sizeof *pl);
}

/* Pass 1: the connected components of every parcel (r->tri_component, -1
 * outside parcels), their vertex and triangle counts into pl->parts,
 * numbered parcel by parcel, component by component (r->part_start).
 * loc: TIN vertex -> -1 on entry and on return. */
static int plan_components(const tin_mesh *tin, int32_t *loc, flat_result *r, flat_plan *pl)
{
    int32_t *par = NULL, *glob = NULL, *cmap = NULL;
    size_t *cnv = NULL, maxt = 0, p, t, capparts = 0;
    int rc = TRS_ERR_NOMEM;
    for (t = 0; t < tin->nt; t++)
        r->tri_component[t] = -1;
    for (p = 0; p < tin->nparcels; p++)
        maxt = TRS_MAX(maxt, tin->parcel_tri_start[p + 1] - tin->parcel_tri_start[p]);
    par = trs_mallocarray(3 * maxt + 1, sizeof *par);
    glob = trs_mallocarray(3 * maxt + 1, sizeof *glob);
    cmap = trs_mallocarray(3 * maxt + 1, sizeof *cmap);
    cnv = trs_calloc(3 * maxt + 1, sizeof *cnv);
    if (!par || !glob || !cmap || !cnv)
        goto done;
    for (p = 0; p < tin->nparcels; p++) {
        size_t t0 = tin->parcel_tri_start[p], t1 = tin->parcel_tri_start[p + 1];
        size_t nl = 0, j, ncomp = 0;
        for (t = t0; t < t1; t++) {
            int c;
            for (c = 0; c < 3; c++) {
                int32_t g = tin->tri[3 * t + (size_t)c];
                if (loc[g] < 0) {
                    loc[g] = (int32_t)nl;
                    glob[nl] = g;
                    par[nl] = (int32_t)nl;
                    nl++;
                }
            }
            {
                int32_t a = uf_find(par, loc[tin->tri[3 * t]]);
                int32_t b = uf_find(par, loc[tin->tri[3 * t + 1]]);
                int32_t c2 = uf_find(par, loc[tin->tri[3 * t + 2]]);
                par[b] = a;
                par[uf_find(par, c2)] = a;
            }
        }
        for (j = 0; j < nl; j++)
            cmap[j] = -1;
        for (t = t0; t < t1; t++) {
            int32_t root = uf_find(par, loc[tin->tri[3 * t]]);
            if (cmap[root] < 0)
                cmap[root] = (int32_t)ncomp++;
            r->tri_component[t] = cmap[root];
        }
        for (j = 0; j < ncomp; j++)
            cnv[j] = 0;
        for (j = 0; j < nl; j++)
            cnv[cmap[uf_find(par, (int32_t)j)]]++;
        for (j = 0; j < nl; j++)
            loc[glob[j]] = -1;
        if (pl->nparts + ncomp > capparts) { /* geometric growth: no quadratic copying */
            size_t cap = TRS_MAX(TRS_MAX(2 * capparts, pl->nparts + ncomp), (size_t)16);
            flat_part *np = trs_reallocarray(pl->parts, cap, sizeof *np);
            if (!np)
                goto done;
            pl->parts = np;
            capparts = cap;
        }
        for (j = 0; j < ncomp; j++) {
            flat_part *pt = &pl->parts[pl->nparts + j];
            pt->parcel = p;
            pt->comp = (int32_t)j;
            pt->nv = cnv[j];
            pt->nt = 0;
            pt->pad = 0;
        }
        for (t = t0; t < t1; t++)
            pl->parts[pl->nparts + (size_t)r->tri_component[t]].nt++;
        pl->nparts += ncomp;
        r->part_start[p + 1] = pl->nparts;
    }
    rc = TRS_OK;
done:
    trs_mfree(par);
    trs_mfree(glob);
    trs_mfree(cmap);
    trs_mfree(cnv);
    return rc;
}

/* Pass 2: the triangle list of every part (in triangle order). */
static int plan_triangles(const tin_mesh *tin, const flat_result *r, flat_plan *pl)
{
    size_t *fill = trs_mallocarray(pl->nparts + 1, sizeof *fill), k, t, p, base = 0;
    pl->ptri = trs_mallocarray(tin->parcel_tri_start[tin->nparcels] + 1, sizeof *pl->ptri);
    if (!pl->ptri || !fill) {
        trs_mfree(fill);
        return TRS_ERR_NOMEM;
    }
    for (k = 0, t = 0; k < pl->nparts; k++) {
        pl->parts[k].off = t;
        fill[k] = t;
        t += pl->parts[k].nt;
    }
    for (p = 0; p < tin->nparcels; p++) {
        size_t t0 = tin->parcel_tri_start[p], t1 = tin->parcel_tri_start[p + 1];
        int32_t nc = -1;
        for (t = t0; t < t1; t++) {
            pl->ptri[fill[base + (size_t)r->tri_component[t]]++] = (int32_t)t;
            nc = TRS_MAX(nc, r->tri_component[t]);
        }
        base += (size_t)(nc + 1);
    }
    trs_mfree(fill);
    return TRS_OK;
}

/* Which parts are small (the parallel loop, pl->order, largest first) and
 * the sizes the workers' buffers need. */
static int plan_order(flat_plan *pl, int nth, size_t budget, int full_mds)
{
    part_key *keys = trs_mallocarray(pl->nparts + 1, sizeof *keys);
    size_t k, nbig = 0;
    pl->order = trs_mallocarray(pl->nparts + 1, sizeof *pl->order);
    if (!keys || !pl->order) {
        trs_mfree(keys);
        return TRS_ERR_NOMEM;
    }
    for (k = 0; k < pl->nparts; k++)
        nbig += pl->parts[k].nt >= FLAT_BIG_TRIS && !part_is_big(&pl->parts[k], nth, budget, 1, full_mds);
    pl->many_big = nth > 1 && nbig >= (size_t)nth;
    pl->nsmall = 0;
    for (k = 0; k < pl->nparts; k++) {
        const flat_part *pt = &pl->parts[k];
        pl->max_t = TRS_MAX(pl->max_t, pt->nt);
        pl->max_v = TRS_MAX(pl->max_v, pt->nv);
        if (!part_is_big(pt, nth, budget, pl->many_big, full_mds)) {
            keys[pl->nsmall].nt = pt->nt;
            keys[pl->nsmall].k = k;
            pl->nsmall++;
            pl->max_small_t = TRS_MAX(pl->max_small_t, pt->nt);
            pl->max_small_v = TRS_MAX(pl->max_small_v, pt->nv);
        }
    }
    qsort(keys, pl->nsmall, sizeof *keys, key_cmp);
    for (k = 0; k < pl->nsmall; k++)
        pl->order[k] = keys[k].k;
    trs_mfree(keys);
    return TRS_OK;
}

static void workers_destroy(flat_worker *w, int nw)
{
    int i;
    if (!w)
        return;
    for (i = 0; i < nw; i++) {
        size_t m;
        trs_mfree(w[i].loc);
        trs_mfree(w[i].glob);
        trs_mfree(w[i].ltri);
        trs_mfree(w[i].lxyz);
        trs_mfree(w[i].luv);
        for (m = 0; m < w[i].nwarn; m++)
            trs_mfree(w[i].warn[m].msg);
        trs_mfree(w[i].warn);
    }
    trs_mfree(w);
}

/* nw workers, each with a copy of ctx's settings (one inner thread, its
 * own message and warning log) and buffers for the largest part it may
 * run: worker 0 (the calling thread) any, the others the small ones.
 * Worker 0 takes loc0 (a TIN vertex map, all -1) as its own; it is freed
 * with the workers, or here on failure. */
static flat_worker *workers_create(const trs_ctx *ctx, const tin_mesh *tin, const flat_plan *pl, int nw,
                                   int32_t *loc0)
{
    flat_worker *w = trs_calloc((size_t)nw, sizeof *w);
    int i;
    if (!w) {
        trs_mfree(loc0);
        return NULL;
    }
    w[0].loc = loc0;
    for (i = 0; i < nw; i++) {
        size_t mt = i == 0 ? pl->max_t : pl->max_small_t, mv = i == 0 ? pl->max_v : pl->max_small_v, t;
        w[i].wc = *ctx;
        w[i].wc.errmsg[0] = 0;
        w[i].wc.threads = 1;
        w[i].wc.proj = NULL;
        w[i].wc.log = ctx->log ? worker_log : NULL; /* no sink: nothing to collect */
        w[i].wc.log_user = &w[i];
        w[i].err_part = (size_t)-1;
        if (i > 0) {
            w[i].loc = trs_mallocarray(tin->nv + 1, sizeof *w[i].loc);
            if (w[i].loc)
                for (t = 0; t < tin->nv; t++)
                    w[i].loc[t] = -1;
        }
        w[i].glob = trs_mallocarray(mv + 1, sizeof *w[i].glob);
        w[i].ltri = trs_mallocarray(3 * mt + 1, sizeof *w[i].ltri);
        w[i].lxyz = trs_mallocarray(3 * mv + 1, sizeof *w[i].lxyz);
        w[i].luv = trs_mallocarray(2 * mv + 1, sizeof *w[i].luv);
        if (!w[i].loc || !w[i].glob || !w[i].ltri || !w[i].lxyz || !w[i].luv) {
            workers_destroy(w, i + 1);
            return NULL;
        }
    }
    return w;
}

/* The big parts, one after another on the calling thread (worker 0), every
 * thread inside, each with its own slice of the progress. */
static int run_big_parts(flat_sched *S, const flat_plan *pl, int nth, size_t budget, int full_mds)
{
    flat_worker *w0 = &S->w[0];
    size_t k;
    int rc = TRS_OK;
    w0->wc.threads = nth;
    for (k = 0; k < pl->nparts && !rc; k++) {
        const flat_part *pt = &pl->parts[k];
        trs_progress sub;
        size_t d;
        if (!part_is_big(pt, nth, budget, pl->many_big, full_mds))
            continue;
        d = atomic_load(&S->done);
        if (S->prog && S->total)
            sub = trs_progress_sub(S->prog, (double)d / (double)S->total,
                                   (double)(d + pt->nt) / (double)S->total);
        rc = run_part(S, w0, k, S->prog && pt->nt >= FLAT_BIG_TRIS ? &sub : NULL);
        if (rc) {
            part_failed(w0, k, rc);
            break;
        }
        atomic_fetch_add(&S->done, pt->nt);
        if (S->prog && S->total)
            rc = trs_progress_report(S->ctx, S->prog, (double)(d + pt->nt) / (double)S->total, "flattening");
    }
    w0->wc.threads = 1;
    return rc;
}

/* The first failing part in part order among those that ran (any worker)
 * gives the error, naming its parcel's fid; rc if none failed. */
static int first_failure(trs_ctx *ctx, const flat_worker *w, int nw, const flat_plan *pl, const int64_t *fid,
                         int rc)
{
    size_t fk = (size_t)-1;
    int fw = -1, i;
    for (i = 0; i < nw; i++)
        if (w[i].err_part != (size_t)-1 && (fk == (size_t)-1 || w[i].err_part < fk)) {
            fk = w[i].err_part;
            fw = i;
        }
    if (fw < 0)
        return rc;
    rc = trs_err(ctx, w[fw].err_rc, "%s", w[fw].err_msg);
    if (fid)
        trs_err_append(ctx, " (parcel fid %lld)", (long long)fid[pl->parts[fk].parcel]);
    return rc;
}

/* The warnings raised inside parts, in part order, on the calling thread,
 * each naming its parcel. */
static void replay_warnings(trs_ctx *ctx, const flat_worker *w, int nw, const flat_plan *pl, const int64_t *fid)
{
    size_t nwarn = 0, m = 0;
    flat_warn *all;
    int lost = 0, i;
    if (!ctx->log)
        return;
    for (i = 0; i < nw; i++) {
        nwarn += w[i].nwarn;
        lost |= w[i].warn_nomem;
    }
    all = nwarn ? trs_mallocarray(nwarn, sizeof *all) : NULL;
    if (all) {
        for (i = 0; i < nw; i++)
            if (w[i].nwarn) {
                memcpy(all + m, w[i].warn, w[i].nwarn * sizeof *all);
                m += w[i].nwarn;
            }
        qsort(all, nwarn, sizeof *all, warn_cmp);
        for (m = 0; m < nwarn; m++) {
            const flat_part *pt = &pl->parts[all[m].part];
            if (fid)
                trs_warn(ctx, "parcel fid %lld, part %d: %s", (long long)fid[pt->parcel], (int)pt->comp,
                         all[m].msg);
            else
                trs_warn(ctx, "parcel %zu, part %d: %s", pt->parcel, (int)pt->comp, all[m].msg);
        }
        trs_mfree(all);
    }
    if (lost || (nwarn && !all))
        trs_warn(ctx, "flatten: some warnings were lost (out of memory)");
}

int flat_tin(trs_ctx *ctx, const tin_mesh *tin, const int64_t *fid,
             const trs_flatten_opts *opts, trs_progress *prog, flat_result **out)
{
    flat_result *r = NULL;
    int32_t *loc = NULL;
    flat_plan pl;
    flat_worker *w = NULL;
    flat_sched S;
    size_t budget = ctx->mem_budget, i;
    int rc = TRS_OK, nth = trs_ctx_nthreads(ctx), nw = 0;
    int full_mds = opts->landmarks == MDS_LANDMARKS_FULL;
    memset(&pl, 0, sizeof pl);
    *out = NULL;
    r = trs_calloc(1, sizeof *r);
    if (!r)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_flatten: out of memory");
    r->nt = tin->nt;
    r->opts = *opts;
    r->opts.azimuth = NULL;
    r->uv = trs_calloc(6 * tin->nt + 1, sizeof *r->uv);
    if (r->uv)
        trs_hint_huge(r->uv, (6 * tin->nt + 1) * sizeof *r->uv);
    r->tri_component = trs_mallocarray(tin->nt + 1, sizeof *r->tri_component);
    r->part_start = trs_calloc(tin->nparcels + 1, sizeof *r->part_start);
    loc = trs_mallocarray(tin->nv + 1, sizeof *loc);
    if (!r->uv || !r->tri_component || !r->part_start || !loc)
        goto nomem;
    for (i = 0; i < tin->nv; i++)
        loc[i] = -1;
    /* plan: parts, their triangles, the big ones and the small ones' order */
    if (plan_components(tin, loc, r, &pl) || plan_triangles(tin, r, &pl) ||
        plan_order(&pl, nth, budget, full_mds))
        goto nomem;
    r->parts = trs_calloc(pl.nparts + 1, sizeof *r->parts);
    if (!r->parts)
        goto nomem;
    /* workers: worker 0 (the calling thread, owning loc now) also runs the
     * big parts */
    nw = pl.nsmall > 1 ? (int)TRS_MIN((size_t)nth, pl.nsmall) : 1;
    w = workers_create(ctx, tin, &pl, nw, loc);
    loc = NULL;
    if (!w)
        goto nomem;
    S.ctx = ctx;
    S.tin = tin;
    S.opts = opts;
    S.r = r;
    S.parts = pl.parts;
    S.ptri = pl.ptri;
    S.order = pl.order;
    S.w = w;
    S.prog = prog;
    S.total = tin->parcel_tri_start[tin->nparcels];
    atomic_init(&S.done, 0);
    atomic_init(&S.stop, 0);
    S.cancel_rc = TRS_OK;
    rc = run_big_parts(&S, &pl, nth, budget, full_mds);
    /* small parts, in parallel over parts */
    if (!rc && w[0].err_part == (size_t)-1) {
        trs_par_for(nw, pl.nsmall, 1, small_parts, &S);
        rc = S.cancel_rc;
    }
    rc = first_failure(ctx, w, nw, &pl, fid, rc);
    replay_warnings(ctx, w, nw, &pl, fid);
    goto done;
nomem:
    rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_flatten: out of memory (%zu triangles)", tin->nt);
done:
    workers_destroy(w, nw);
    trs_mfree(loc);
    plan_free(&pl);
    if (rc) {
        flat_result_destroy(r);
        return rc;
    }
    *out = r;
    return TRS_OK;
}

TRS_API int trs_scene_get_uv(trs_ctx *ctx, const trs_scene *scene, int method, trs_uv_view *out)
{
    const flat_result *r;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: NULL scene or out");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: method %d is not a trs_mapping", method);
    r = scene->uv[method];
    if (!r)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: no texture coordinates for method %d yet (trs_scene_flatten)",
                       method);
    out->triangles = r->nt;
    out->uv = r->uv;
    out->tri_component = r->tri_component;
    return TRS_OK;
}

TRS_API int trs_scene_get_distortion(trs_ctx *ctx, const trs_scene *scene, int method,
                                     size_t parcel, trs_distortion *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: NULL scene or out");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: method %d is not a trs_mapping", method);
    if (!scene->tin || !scene->uv[method])
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: no texture coordinates for method %d yet",
                       method);
    if (parcel != (size_t)-1 && parcel >= scene->tin->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: parcel %zu out of range (%zu parcels)",
                       parcel, scene->tin->nparcels);
    return flat_distortion(ctx, scene->tin, scene->uv[method], parcel, out);
}

TRS_API int trs_scene_get_flatten_parts(trs_ctx *ctx, const trs_scene *scene, int method,
                                        size_t parcel, size_t *count,
                                        const trs_flatten_part **parts)
{
    const flat_result *r;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !count || !parts)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: NULL scene, count or parts");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: method %d is not a trs_mapping",
                       method);
    r = scene->uv[method];
    if (!scene->tin || !r || !r->part_start)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_get_flatten_parts: no texture coordinates for method %d yet", method);
    if (parcel >= scene->tin->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: parcel %zu out of range (%zu parcels)",
                       parcel, scene->tin->nparcels);
    *count = r->part_start[parcel + 1] - r->part_start[parcel];
    *parts = r->parts + r->part_start[parcel];
    return TRS_OK;
}

static int32_t uf_root(int32_t *par, int32_t x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

TRS_API int trs_mesh_flatten(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                             const int32_t *tris, const trs_flatten_opts *opts, double *uv)
{
    trs_flatten_opts o;
    double *p = NULL, bb[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
    int32_t *par = NULL;
    size_t i, roots = 0;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (opts)
        o = *opts;
    else
        trs_flatten_opts_init(&o);
    o.azimuth = NULL;
    rc = check_opts(ctx, "trs_mesh_flatten", &o);
    if (!rc)
        rc = check_mesh(ctx, "trs_mesh_flatten", nv, xyz, nt, tris);
    if (!rc && !uv)
        rc = trs_err(ctx, TRS_ERR_MISUSE, "trs_mesh_flatten: NULL uv");
    if (rc)
        return rc;
    /* connected, and every vertex used */
    par = trs_mallocarray(nv, sizeof *par);
    p = trs_mallocarray(3 * nv, sizeof *p);
    if (!par || !p) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_mesh_flatten: out of memory (%zu vertices)", nv);
        goto done;
    }
    for (i = 0; i < nv; i++)
        par[i] = -1;
    for (i = 0; i < nt; i++) {
        int k;
        for (k = 0; k < 3; k++)
            if (par[tris[3 * i + k]] < 0)
                par[tris[3 * i + k]] = tris[3 * i + k];
    }
    for (i = 0; i < nv; i++)
        if (par[i] < 0) {
            rc = trs_err(ctx, TRS_ERR_INPUT, "trs_mesh_flatten: vertex %zu is in no triangle", i);
            goto done;
        }
    for (i = 0; i < nt; i++) {
        int32_t a = uf_root(par, tris[3 * i]), b = uf_root(par, tris[3 * i + 1]);
        par[b] = a;
        par[uf_root(par, tris[3 * i + 2])] = a;
    }
    for (i = 0; i < nv; i++)
        if (uf_root(par, (int32_t)i) == (int32_t)i)
            roots++;
    if (roots != 1) {
        rc = trs_err(ctx, TRS_ERR_INPUT, "trs_mesh_flatten: the mesh has %zu connected parts (flatten each)",
                     roots);
        goto done;
    }
    /* relative to the bounding-box centre, so results do not depend on
     * where the mesh lies */
    for (i = 0; i < nv; i++) {
        int k;
        for (k = 0; k < 3; k++) {
            bb[k] = fmin(bb[k], xyz[3 * i + (size_t)k]);
            bb[3 + k] = fmax(bb[3 + k], xyz[3 * i + (size_t)k]);
        }
    }
    for (i = 0; i < nv; i++) {
        int k;
        for (k = 0; k < 3; k++)
            p[3 * i + (size_t)k] = xyz[3 * i + (size_t)k] - 0.5 * (bb[k] + bb[3 + k]);
    }
    rc = flat_surface(ctx, nv, p, nt, tris, &o, 0.0, uv, NULL, NULL);
done:
    trs_mfree(par);
    trs_mfree(p);
    return rc;
}

TRS_API int trs_mesh_distortion(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                                const int32_t *tris, const double *uv, trs_distortion *out)
{
    double *c;
    size_t t;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    rc = check_mesh(ctx, "trs_mesh_distortion", nv, xyz, nt, tris);
    if (rc)
        return rc;
    if (!uv || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_mesh_distortion: NULL uv or out");
    c = trs_mallocarray(6 * nt, sizeof *c);
    if (!c)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_mesh_distortion: out of memory (%zu triangles)", nt);
    for (t = 0; t < nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            c[6 * t + 2 * (size_t)k] = uv[2 * (size_t)tris[3 * t + k]];
            c[6 * t + 2 * (size_t)k + 1] = uv[2 * (size_t)tris[3 * t + k] + 1];
        }
    }
    rc = metrics_distortion(ctx, xyz, nt, tris, c, NULL, out, NULL);
    trs_mfree(c);
    return rc;
}

TRS_API int trs_snr_rms(trs_ctx *ctx, size_t n, const double *reference, const double *test,
                        const uint8_t *mask, double *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || (n && (!reference || !test)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_snr_rms: NULL reference, test or out");
    *out = metrics_snr_rms(n, reference, test, mask);
    return TRS_OK;
}
