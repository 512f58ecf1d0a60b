/* test_par.c - the parallel loop (par.c) and the parcel / part scheduler
 * (flat_tin in api_flatten.c): every index run once, results identical
 * for every thread count and equal to flattening each part on its own, no
 * thread start per part, cancellation and allocation failures with
 * several workers.  GPL-2.0-or-later. */
#include "tcheck.h"
#include "flatten.h"
#include "terrascene.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

/* ---- trs_par_for ------------------------------------------------------- */

typedef struct cover_job {
    atomic_int *hits;
    atomic_int bad_worker;
    int nthreads;
} cover_job;

static void cover(void *user, size_t b, size_t e, int worker)
{
    cover_job *j = user;
    size_t i;
    if (worker < 0 || worker >= j->nthreads)
        atomic_store(&j->bad_worker, 1);
    for (i = b; i < e; i++)
        atomic_fetch_add(&j->hits[i], 1);
}

TEST(par_for_runs_every_index_once)
{
    const size_t n = 10007;
    atomic_int *hits = malloc(n * sizeof *hits);
    int nth;
    for (nth = 1; nth <= 5; nth++) {
        cover_job j;
        size_t i, wrong = 0;
        for (i = 0; i < n; i++)
            atomic_init(&hits[i], 0);
        j.hits = hits;
        j.nthreads = nth;
        atomic_init(&j.bad_worker, 0);
        trs_par_for(nth, n, 7, cover, &j);
        for (i = 0; i < n; i++)
            wrong += atomic_load(&hits[i]) != 1;
        CHECK_EQ_INT(wrong, 0);
        CHECK_EQ_INT(atomic_load(&j.bad_worker), 0);
    }
    trs_par_for(2, 0, 1, cover, NULL); /* empty: fn never called */
    free(hits);
}

/* ---- a messy multi-parcel TIN ------------------------------------------ */

typedef struct scene {
    tin_mesh tin;
    int32_t *cell_parcel; /* per cell, -1 outside */
    int n;                /* cells per side */
} scene;

static uint64_t rng = 0x9e3779b97f4a7c15ULL;
static double urand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

/* n x n cells of about 12 m on gentle land (1-4 degrees, a few ridges),
 * jittered; parcels are rectangles of random size (1..bmax cells a side),
 * every 7th parcel also owns a second, separate rectangle (two parts), a
 * band of cells is outside every parcel.  If big > 0, one more parcel of
 * big x big cells is placed in the corner. */
/* make_scene: a second big x big parcel beside the first when set */
static int g_second_big;

static scene make_scene(int n, int bmax, int big)
{
    scene s;
    size_t nv = (size_t)(n + 1) * (size_t)(n + 1), nt = 2 * (size_t)n * (size_t)n, t, k;
    int i, j, np = 0;
    size_t *cnt;
    memset(&s, 0, sizeof s);
    s.n = n;
    s.cell_parcel = malloc((size_t)n * (size_t)n * sizeof *s.cell_parcel);
    for (i = 0; i < n * n; i++)
        s.cell_parcel[i] = -1;
    if (big > 0) {
        for (j = 0; j < big; j++)
            for (i = 0; i < big; i++)
                s.cell_parcel[j * n + i] = np;
        np++;
        if (g_second_big && 2 * big + 1 <= n) {
            for (j = 0; j < big; j++)
                for (i = big + 1; i < 2 * big + 1; i++)
                    s.cell_parcel[j * n + i] = np;
            np++;
        }
    }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int w, h, a, b, ok = 1;
            if (s.cell_parcel[j * n + i] >= 0 || (i + 2 * j) % 23 == 0)
                continue;
            w = 1 + (int)(urand() * bmax);
            h = 1 + (int)(urand() * bmax);
            for (b = j; b < j + h && b < n && ok; b++)
                for (a = i; a < i + w && a < n; a++)
                    if (s.cell_parcel[b * n + a] >= 0) {
                        ok = 0;
                        break;
                    }
            if (!ok) {
                w = h = 1;
            }
            for (b = j; b < j + h && b < n; b++)
                for (a = i; a < i + w && a < n; a++)
                    s.cell_parcel[b * n + a] = np;
            np++;
        }
    /* second parts: parcel p - 1 also takes parcel p's cells when
     * p % 7 == 4 (two rectangles, often apart: two parts) */
    for (i = 0; i < n * n; i++) {
        int p = s.cell_parcel[i];
        if (p > 0 && p % 7 == 4 && big <= 0)
            s.cell_parcel[i] = p - 1;
    }
    s.tin.nv = nv;
    s.tin.nt = nt;
    s.tin.nparcels = (size_t)np;
    s.tin.xyz = malloc(3 * nv * sizeof(double));
    s.tin.tri = malloc(3 * nt * sizeof(int32_t));
    s.tin.tri_parcel = malloc(nt * sizeof(int32_t));
    s.tin.parcel_tri_start = calloc((size_t)np + 2, sizeof(size_t));
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            size_t v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            double x = 12.0 * i + 3.0 * (urand() - 0.5), y = 12.0 * j + 3.0 * (urand() - 0.5);
            s.tin.xyz[3 * v] = x;
            s.tin.xyz[3 * v + 1] = y;
            s.tin.xyz[3 * v + 2] = 0.03 * x - 0.02 * y + 6.0 * sin(x / 90.0) * cos(y / 70.0) + 0.2 * urand();
        }
    /* triangles grouped by parcel (counting sort), outside last */
    cnt = calloc((size_t)np + 2, sizeof *cnt);
    for (i = 0; i < n * n; i++) {
        int p = s.cell_parcel[i];
        cnt[(p < 0 ? np : p) + 1] += 2;
    }
    for (i = 0; i <= np; i++)
        cnt[i + 1] += cnt[i];
    memcpy(s.tin.parcel_tri_start, cnt, ((size_t)np + 2) * sizeof *cnt);
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int p = s.cell_parcel[j * n + i], q = p < 0 ? np : p;
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
            int32_t t6[6] = {a, b, c, a, c, d}, u6[6] = {a, b, d, b, c, d};
            t = cnt[q];
            cnt[q] += 2;
            memcpy(s.tin.tri + 3 * t, (i + j) % 2 ? t6 : u6, sizeof t6);
            for (k = 0; k < 2; k++)
                s.tin.tri_parcel[t + k] = p;
        }
    free(cnt);
    return s;
}

static void scene_free(scene *s)
{
    free(s->cell_parcel);
    free(s->tin.xyz);
    free(s->tin.tri);
    free(s->tin.tri_parcel);
    free(s->tin.parcel_tri_start);
}

static trs_ctx *ctx_threads(int n)
{
    trs_ctx *c = NULL;
    trs_ctx_create(&c);
    trs_ctx_set_threads(c, n);
    return c;
}

/* Flatten every part of every parcel on its own (components found here by
 * a flood fill over shared vertices) with flat_surface on one thread, and
 * compare with flat_tin's uv (within @p tol, 0: to the last bit) and
 * tri_component.  Counts the parts and the parcels of several parts. */
static size_t compare_parts(const scene *s, const flat_result *r, const trs_flatten_opts *o, double tol,
                            size_t *nparts, size_t *nmulti)
{
    const tin_mesh *tin = &s->tin;
    trs_ctx *ctx = ctx_threads(1);
    int32_t *comp = malloc(tin->nt * sizeof *comp), *loc = malloc(tin->nv * sizeof *loc);
    int32_t *vcomp = malloc(tin->nv * sizeof *vcomp), *ltri = malloc(3 * tin->nt * sizeof *ltri);
    double *lxyz = malloc(3 * tin->nv * sizeof *lxyz), *luv = malloc(2 * tin->nv * sizeof *luv);
    size_t p, t, bad = 0, v;
    *nparts = *nmulti = 0;
    for (v = 0; v < tin->nv; v++)
        loc[v] = vcomp[v] = -1;
    for (p = 0; p < tin->nparcels; p++) {
        size_t t0 = tin->parcel_tri_start[p], t1 = tin->parcel_tri_start[p + 1];
        int32_t nc = 0, c;
        int changed;
        /* components: label propagation to a fixed point (slow, simple) */
        for (t = t0; t < t1; t++)
            comp[t] = -1;
        for (t = t0; t < t1; t++) {
            if (comp[t] >= 0)
                continue;
            comp[t] = nc;
            do {
                size_t u;
                changed = 0;
                for (u = t0; u < t1; u++) {
                    int k;
                    if (comp[u] == nc)
                        for (k = 0; k < 3; k++)
                            vcomp[tin->tri[3 * u + (size_t)k]] = nc;
                }
                for (u = t0; u < t1; u++) {
                    int k, touch = 0;
                    if (comp[u] >= 0)
                        continue;
                    for (k = 0; k < 3; k++)
                        touch |= vcomp[tin->tri[3 * u + (size_t)k]] == nc;
                    if (touch) {
                        comp[u] = nc;
                        changed = 1;
                    }
                }
            } while (changed);
            nc++;
        }
        *nmulti += nc > 1;
        for (t = t0; t < t1; t++)
            for (c = 0; c < 3; c++)
                vcomp[tin->tri[3 * t + (size_t)c]] = -1;
        for (c = 0; c < nc; c++) {
            size_t nv = 0, nt = 0, j;
            double az = 0;
            for (t = t0; t < t1; t++) {
                int k;
                if (comp[t] != c)
                    continue;
                if (r->tri_component[t] != c)
                    bad++;
                for (k = 0; k < 3; k++) {
                    int32_t g = tin->tri[3 * t + (size_t)k];
                    if (loc[g] < 0) {
                        loc[g] = (int32_t)nv;
                        memcpy(lxyz + 3 * nv, tin->xyz + 3 * (size_t)g, 3 * sizeof *lxyz);
                        nv++;
                    }
                    ltri[3 * nt + (size_t)k] = loc[g];
                }
                nt++;
            }
            if (o->azimuth && isfinite(o->azimuth[p]))
                az = o->azimuth[p];
            if (flat_surface(ctx, nv, lxyz, nt, ltri, o, az, luv, NULL, NULL) != TRS_OK)
                bad++;
            for (j = 0, t = t0; t < t1; t++) {
                int k;
                if (comp[t] != c)
                    continue;
                for (k = 0; k < 3; k++) {
                    size_t lv = (size_t)ltri[3 * j + (size_t)k];
                    if (tol > 0)
                        bad += !(fabs(r->uv[6 * t + 2 * (size_t)k] - luv[2 * lv]) <= tol &&
                                 fabs(r->uv[6 * t + 2 * (size_t)k + 1] - luv[2 * lv + 1]) <= tol);
                    else
                        bad += memcmp(&r->uv[6 * t + 2 * (size_t)k], &luv[2 * lv], 2 * sizeof(double)) != 0;
                }
                j++;
            }
            for (t = t0; t < t1; t++)
                if (comp[t] == c)
                    for (j = 0; j < 3; j++)
                        loc[tin->tri[3 * t + j]] = -1;
            (*nparts)++;
        }
    }
    for (t = tin->parcel_tri_start[tin->nparcels]; t < tin->nt; t++)
        bad += r->tri_component[t] != -1;
    free(comp);
    free(loc);
    free(vcomp);
    free(ltri);
    free(lxyz);
    free(luv);
    trs_ctx_destroy(ctx);
    return bad;
}

TEST(flat_tin_same_for_every_thread_count)
{
    scene s = make_scene(40, 4, 0);
    trs_flatten_opts o;
    flat_result *r[4] = {NULL, NULL, NULL, NULL};
    double *az = malloc(s.tin.nparcels * sizeof *az);
    size_t p, nparts = 0, nmulti = 0;
    int nth;
    for (p = 0; p < s.tin.nparcels; p++)
        az[p] = p % 5 == 0 ? NAN : (double)(p * 37 % 360);
    trs_flatten_opts_init(&o);
    o.azimuth = az;
    for (nth = 1; nth <= 3; nth++) {
        trs_ctx *ctx = ctx_threads(nth);
        CHECK_EQ_INT(flat_tin(ctx, &s.tin, NULL, &o, NULL, &r[nth]), TRS_OK);
        trs_ctx_destroy(ctx);
    }
    if (r[1] && r[2] && r[3]) {
        CHECK(memcmp(r[1]->uv, r[2]->uv, 6 * s.tin.nt * sizeof(double)) == 0);
        CHECK(memcmp(r[1]->uv, r[3]->uv, 6 * s.tin.nt * sizeof(double)) == 0);
        CHECK(memcmp(r[1]->tri_component, r[3]->tri_component, s.tin.nt * sizeof(int32_t)) == 0);
        CHECK_EQ_INT(compare_parts(&s, r[2], &o, 0.0, &nparts, &nmulti), 0);
        CHECK(nmulti > 0); /* some parcels have two parts */
        printf("  %zu parcels (%zu of several parts), %zu parts, %zu triangles: uv identical for 1, 2, 3 "
               "threads and part by part\n",
               s.tin.nparcels, nmulti, nparts, s.tin.nt);
    }
    for (nth = 1; nth <= 3; nth++)
        flat_result_destroy(r[nth]);
    free(az);
    scene_free(&s);
}

/* One parcel big enough to run alone with every thread inside it, beside
 * many small ones: the same result for 1 and 2 threads. */
TEST(flat_tin_big_part_beside_small_ones)
{
    scene s = make_scene(110, 3, 101); /* 101 x 101 cells: 20,402 triangles */
    trs_flatten_opts o;
    flat_result *r1 = NULL, *r2 = NULL;
    trs_ctx *c1 = ctx_threads(1), *c2 = ctx_threads(2);
    size_t nparts = 0, nmulti = 0;
    trs_flatten_opts_init(&o);
    CHECK_EQ_INT(flat_tin(c1, &s.tin, NULL, &o, NULL, &r1), TRS_OK);
    CHECK_EQ_INT(flat_tin(c2, &s.tin, NULL, &o, NULL, &r2), TRS_OK);
    if (r1 && r2) {
        /* the big part ran with two threads inside (fast-marching sources,
         * ARAP steps): the same up to rounding (uv in [0,1]); the small
         * parts to the last bit */
        size_t i, big_end = 6 * s.tin.parcel_tri_start[1];
        double md = 0;
        for (i = 0; i < big_end; i++)
            md = fmax(md, fabs(r1->uv[i] - r2->uv[i]));
        CHECK(md <= 1e-12);
        CHECK(memcmp(r1->uv + big_end, r2->uv + big_end, (6 * s.tin.nt - big_end) * sizeof(double)) == 0);
        CHECK_EQ_INT(compare_parts(&s, r2, &o, 1e-12, &nparts, &nmulti), 0);
        CHECK_EQ_INT(compare_parts(&s, r1, &o, 0.0, &nparts, &nmulti), 0);
        printf("  big part of %zu triangles beside %zu parts: 1 vs 2 threads differ by %.1e at most\n",
               s.tin.parcel_tri_start[1], nparts - 1, md);
    }
    flat_result_destroy(r1);
    flat_result_destroy(r2);
    trs_ctx_destroy(c1);
    trs_ctx_destroy(c2);
    scene_free(&s);
}

/* As many big parts as threads: they run side by side, one thread each
 * (not one after another with every thread inside), so 1 and 2 threads
 * give the same bits, and each part the same as flattened alone. */
TEST(flat_tin_big_parts_side_by_side)
{
    scene s;
    trs_flatten_opts o;
    flat_result *r1 = NULL, *r2 = NULL;
    trs_ctx *c1 = ctx_threads(1), *c2 = ctx_threads(2);
    size_t nparts = 0, nmulti = 0;
    g_second_big = 1;
    s = make_scene(205, 3, 101); /* two parcels of 101 x 101 cells: 20,402 triangles each */
    g_second_big = 0;
    trs_flatten_opts_init(&o);
    CHECK(s.tin.parcel_tri_start[2] - s.tin.parcel_tri_start[1] >= 20000);
    CHECK_EQ_INT(flat_tin(c1, &s.tin, NULL, &o, NULL, &r1), TRS_OK);
    CHECK_EQ_INT(flat_tin(c2, &s.tin, NULL, &o, NULL, &r2), TRS_OK);
    if (r1 && r2) {
        CHECK(memcmp(r1->uv, r2->uv, 6 * s.tin.nt * sizeof(double)) == 0);
        CHECK_EQ_INT(compare_parts(&s, r2, &o, 0.0, &nparts, &nmulti), 0);
        printf("  two big parts of %zu and %zu triangles beside %zu parts: 1 and 2 threads identical\n",
               s.tin.parcel_tri_start[1], s.tin.parcel_tri_start[2] - s.tin.parcel_tri_start[1],
               nparts - 2);
    }
    flat_result_destroy(r1);
    flat_result_destroy(r2);
    trs_ctx_destroy(c1);
    trs_ctx_destroy(c2);
    scene_free(&s);
}

/* The defect of issue 13: every small part started and joined its own
 * worker threads (3-4 times), so 100k parcels made some 400,000 context
 * switches and two threads were slower than one.  Now a scene of many
 * small parcels costs a handful, whatever the parcel count. */
TEST(flat_tin_no_thread_start_per_part)
{
    scene s = make_scene(60, 2, 0);
    trs_flatten_opts o;
    flat_result *r = NULL;
    trs_ctx *ctx = ctx_threads(2);
    struct rusage u0, u1;
    long sw;
    trs_flatten_opts_init(&o);
    getrusage(RUSAGE_SELF, &u0);
    CHECK_EQ_INT(flat_tin(ctx, &s.tin, NULL, &o, NULL, &r), TRS_OK);
    getrusage(RUSAGE_SELF, &u1);
    sw = u1.ru_nvcsw - u0.ru_nvcsw;
    printf("  %zu parcels on 2 threads: %ld voluntary context switches\n", s.tin.nparcels, sw);
    CHECK_MSG(sw < (long)s.tin.nparcels / 10, "%ld context switches for %zu parcels", sw, s.tin.nparcels);
    flat_result_destroy(r);
    trs_ctx_destroy(ctx);
    scene_free(&s);
}

typedef struct log_state {
    pthread_t caller;
    int calls, off_thread, named;
} log_state;

static void log_cb(const char *msg, void *user)
{
    log_state *l = user;
    l->calls++;
    l->off_thread += !pthread_equal(pthread_self(), l->caller);
    l->named += strstr(msg, "parcel fid 77, part 0: ") == msg;
}

/* A warning raised inside a part running on a worker thread reaches the
 * context's log on the calling thread, naming the parcel by fid: a parcel
 * of two zero-area triangles (its refinement is skipped) among 60 good
 * parcels. */
TEST(flat_tin_warnings_name_the_parcel_on_the_calling_thread)
{
    scene s = make_scene(12, 2, 0);
    size_t np = s.tin.nparcels, nv = s.tin.nv, nt = s.tin.nt, i;
    int64_t *fid = malloc((np + 1) * sizeof *fid);
    trs_flatten_opts o;
    flat_result *r = NULL;
    trs_ctx *ctx = ctx_threads(2);
    log_state ls;
    int rc;
    /* append parcel np: vertices on a line, two triangles of zero area */
    s.tin.xyz = realloc(s.tin.xyz, 3 * (nv + 4) * sizeof(double));
    s.tin.tri = realloc(s.tin.tri, 3 * (nt + 2) * sizeof(int32_t));
    s.tin.tri_parcel = realloc(s.tin.tri_parcel, (nt + 2) * sizeof(int32_t));
    s.tin.parcel_tri_start = realloc(s.tin.parcel_tri_start, (np + 3) * sizeof(size_t));
    /* the outside triangles move behind the new parcel's two */
    memmove(s.tin.tri + 3 * (s.tin.parcel_tri_start[np] + 2), s.tin.tri + 3 * s.tin.parcel_tri_start[np],
            3 * (nt - s.tin.parcel_tri_start[np]) * sizeof(int32_t));
    memmove(s.tin.tri_parcel + s.tin.parcel_tri_start[np] + 2, s.tin.tri_parcel + s.tin.parcel_tri_start[np],
            (nt - s.tin.parcel_tri_start[np]) * sizeof(int32_t));
    for (i = 0; i < 4; i++) {
        s.tin.xyz[3 * (nv + i)] = 500.0 + (double)i;
        s.tin.xyz[3 * (nv + i) + 1] = 500.0;
        s.tin.xyz[3 * (nv + i) + 2] = 3.0;
    }
    {
        size_t t0 = s.tin.parcel_tri_start[np];
        int32_t d[6] = {(int32_t)nv, (int32_t)nv + 1, (int32_t)nv + 2, (int32_t)nv + 1, (int32_t)nv + 2,
                        (int32_t)nv + 3};
        memcpy(s.tin.tri + 3 * t0, d, sizeof d);
        s.tin.tri_parcel[t0] = s.tin.tri_parcel[t0 + 1] = (int32_t)np;
        s.tin.parcel_tri_start[np + 1] = t0 + 2;
        s.tin.parcel_tri_start[np + 2] = nt + 2;
    }
    s.tin.nv = nv + 4;
    s.tin.nt = nt + 2;
    s.tin.nparcels = np + 1;
    for (i = 0; i < np; i++)
        fid[i] = 1000 + (int64_t)i;
    fid[np] = 77;
    ls.caller = pthread_self();
    ls.calls = ls.off_thread = ls.named = 0;
    trs_ctx_set_log(ctx, log_cb, &ls);
    trs_flatten_opts_init(&o);
    rc = flat_tin(ctx, &s.tin, fid, &o, NULL, &r);
    CHECK_EQ_INT(rc, TRS_OK);
    CHECK_EQ_INT(ls.calls, 1);
    CHECK_EQ_INT(ls.named, 1);
    CHECK_EQ_INT(ls.off_thread, 0);
    flat_result_destroy(r);
    free(fid);
    trs_ctx_destroy(ctx);
    scene_free(&s);
}

typedef struct cancel_state {
    int left;
    int calls;
} cancel_state;

static int cancel_after(double f, const char *stage, void *user)
{
    cancel_state *c = user;
    (void)f;
    (void)stage;
    c->calls++;
    return --c->left > 0;
}

TEST(flat_tin_cancel_with_workers)
{
    scene s = make_scene(40, 3, 0);
    trs_flatten_opts o;
    flat_result *r = NULL;
    trs_ctx *ctx = ctx_threads(2);
    trs_progress prog;
    cancel_state cs = {3, 0};
    trs_flatten_opts_init(&o);
    trs_progress_init(&prog, cancel_after, &cs);
    CHECK_EQ_INT(flat_tin(ctx, &s.tin, NULL, &o, &prog, &r), TRS_ERR_CANCELLED);
    CHECK(r == NULL);
    CHECK_EQ_INT(cs.calls, 3);
    CHECK(strstr(trs_ctx_errmsg(ctx), "cancel") != NULL);
    trs_ctx_destroy(ctx);
    scene_free(&s);
}

/* Allocation failures on the calling thread (setup, worker buffers, and
 * the parts worker 0 runs) with a second worker running: each returns
 * TRS_ERR_NOMEM with no result (ASan checks that nothing leaks). */
TEST(flat_tin_alloc_failures_with_workers)
{
    scene s = make_scene(8, 2, 0);
    trs_flatten_opts o;
    trs_ctx *ctx = ctx_threads(2);
    long n;
    int rc = TRS_ERR_NOMEM, ok = 1;
    trs_flatten_opts_init(&o);
    for (n = 0; rc == TRS_ERR_NOMEM && n < 5000; n++) {
        flat_result *r = NULL;
        trs_debug_fail_alloc_after(n);
        rc = flat_tin(ctx, &s.tin, NULL, &o, NULL, &r);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM && r != NULL)
            ok = 0;
        if (rc != TRS_OK && rc != TRS_ERR_NOMEM)
            ok = 0;
        flat_result_destroy(r);
    }
    CHECK_EQ_INT(rc, TRS_OK);
    CHECK(ok);
    CHECK(n > 10);
    trs_ctx_destroy(ctx);
    scene_free(&s);
}

int main(void)
{
    RUN(par_for_runs_every_index_once);
    RUN(flat_tin_same_for_every_thread_count);
    RUN(flat_tin_big_part_beside_small_ones);
    RUN(flat_tin_big_parts_side_by_side);
    RUN(flat_tin_no_thread_start_per_part);
    RUN(flat_tin_warnings_name_the_parcel_on_the_calling_thread);
    RUN(flat_tin_cancel_with_workers);
    RUN(flat_tin_alloc_failures_with_workers);
    return tcheck_summary("par");
}
