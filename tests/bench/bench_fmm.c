/* bench_fmm.c - geodesic + MDS benchmark (make bench).
 *
 *   1. accuracy and speed of one fast-marching run against two baselines
 *      measured in the same run: Dijkstra on the mesh edges and the
 *      Kimmel-Sethian planar-front solver, on a steep developable fold
 *      (exact distances known) and on a steep terrain grid;
 *   2. the full path (FMM all-pairs + classical MDS) at N = 2,000;
 *   3. the landmark path at N = 200,000 (BENCH_FMM_BIG=0 skips it), and at
 *      N = 2,000 the landmark embedding against the full one.
 * Wall-clock timings on a shared machine are noisy: CPU seconds of the
 * process are printed beside them.  Never fails on timing.
 * GPL-2.0-or-later. */
#include "fmm.h"
#include "geo_meshgen.h"
#include "mds.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- Dijkstra on mesh edges (baseline) ------------------------------------ */
typedef struct dj_graph {
    size_t nv;
    size_t *off;
    int32_t *adj;
    double *w;
} dj_graph;

static void dj_build(const gm_mesh *g, dj_graph *d)
{
    size_t t, k, i;
    size_t *fill;
    d->nv = g->nv;
    d->off = calloc(g->nv + 1, sizeof *d->off);
    d->adj = malloc(6 * g->nt * sizeof *d->adj);
    d->w = malloc(6 * g->nt * sizeof *d->w);
    fill = malloc((g->nv + 1) * sizeof *fill);
    for (t = 0; t < g->nt; t++)
        for (k = 0; k < 3; k++)
            d->off[g->tri[3 * t + k] + 1] += 2;
    for (i = 0; i < g->nv; i++)
        d->off[i + 1] += d->off[i];
    memcpy(fill, d->off, (g->nv + 1) * sizeof *fill);
    for (t = 0; t < g->nt; t++)
        for (k = 0; k < 3; k++) {
            int32_t a = g->tri[3 * t + k], b = g->tri[3 * t + (k + 1) % 3];
            const double *p = g->xyz + 3 * (size_t)a, *q = g->xyz + 3 * (size_t)b;
            double l = sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                            (p[2] - q[2]) * (p[2] - q[2]));
            d->adj[fill[a]] = b, d->w[fill[a]++] = l;
            d->adj[fill[b]] = a, d->w[fill[b]++] = l;
        }
    free(fill);
}

/* lazy-deletion binary heap of (key, vertex) */
typedef struct hitem {
    double k;
    int32_t v;
} hitem;

static void dj_run(const dj_graph *g, int32_t src, double *dist, hitem *h)
{
    size_t n = 0, i;
    for (i = 0; i < g->nv; i++)
        dist[i] = INFINITY;
    dist[src] = 0;
    h[n++] = (hitem){0, src};
    while (n) {
        hitem top = h[0], last = h[--n];
        size_t j = 0;
        /* sift down last */
        for (;;) {
            size_t c = 2 * j + 1;
            if (c >= n)
                break;
            if (c + 1 < n && h[c + 1].k < h[c].k)
                c++;
            if (h[c].k >= last.k)
                break;
            h[j] = h[c];
            j = c;
        }
        if (n)
            h[j] = last;
        if (top.k > dist[top.v])
            continue;
        for (i = g->off[top.v]; i < g->off[top.v + 1]; i++) {
            int32_t u = g->adj[i];
            double nd = top.k + g->w[i];
            if (nd < dist[u]) {
                size_t p = n++;
                dist[u] = nd;
                while (p > 0 && h[(p - 1) / 2].k > nd) {
                    h[p] = h[(p - 1) / 2];
                    p = (p - 1) / 2;
                }
                h[p] = (hitem){nd, u};
            }
        }
    }
}

/* ---- helpers ------------------------------------------------------------------- */
typedef struct terr_map {
    double h;
} terr_map;

static void map_terr(void *u, double s, double t, double *p)
{
    terr_map *tm = u;
    double w;
    p[0] = s * tm->h;
    p[1] = t * tm->h;
    w = 0.5 * (1 + tanh((p[0] - 12) / 1.5));
    p[2] = w * (5 * sin(0.9 * p[0] + 0.4) * cos(0.55 * p[1]) + 1.5 * sin(1.7 * p[1] + 0.3 * p[0])) +
           0.05 * p[0];
}

static double mean_rel(size_t n, const double *d, const double *ex)
{
    double s = 0;
    size_t i, c = 0;
    for (i = 0; i < n; i++)
        if (ex[i] > 0) {
            s += fabs(d[i] - ex[i]) / ex[i];
            c++;
        }
    return c ? s / (double)c : 0;
}

static double procrustes_rms(size_t n, const double *a, const double *b)
{
    double ca[2] = {0, 0}, cb[2] = {0, 0}, best = INFINITY;
    size_t i;
    int refl;
    for (i = 0; i < n; i++)
        ca[0] += a[2 * i], ca[1] += a[2 * i + 1], cb[0] += b[2 * i], cb[1] += b[2 * i + 1];
    ca[0] /= (double)n, ca[1] /= (double)n, cb[0] /= (double)n, cb[1] /= (double)n;
    for (refl = 0; refl < 2; refl++) {
        double sd = 0, sc = 0, th, c, s, e = 0, f = refl ? -1 : 1;
        for (i = 0; i < n; i++) {
            double ax = a[2 * i] - ca[0], ay = f * (a[2 * i + 1] - ca[1]);
            double bx = b[2 * i] - cb[0], by = b[2 * i + 1] - cb[1];
            sd += ax * bx + ay * by, sc += ax * by - ay * bx;
        }
        th = atan2(sc, sd), c = cos(th), s = sin(th);
        for (i = 0; i < n; i++) {
            double ax = a[2 * i] - ca[0], ay = f * (a[2 * i + 1] - ca[1]);
            double rx = c * ax - s * ay - (b[2 * i] - cb[0]), ry = s * ax + c * ay - (b[2 * i + 1] - cb[1]);
            e += rx * rx + ry * ry;
        }
        e = sqrt(e / (double)n);
        if (e < best)
            best = e;
    }
    return best;
}

static double extent2d(size_t n, const double *p)
{
    double mn[2] = {INFINITY, INFINITY}, mx[2] = {-INFINITY, -INFINITY};
    size_t i;
    for (i = 0; i < n; i++) {
        mn[0] = fmin(mn[0], p[2 * i]), mx[0] = fmax(mx[0], p[2 * i]);
        mn[1] = fmin(mn[1], p[2 * i + 1]), mx[1] = fmax(mx[1], p[2 * i + 1]);
    }
    return hypot(mx[0] - mn[0], mx[1] - mn[1]);
}

/* ---- 1. single-source accuracy and speed ------------------------------------ */
static void bench_single(trs_ctx *ctx)
{
    static const double len[] = {6, 8, 10, 12, 6, 10, 8, 6};
    static const double deg[] = {0, 35, 62, 80, -80, -50, 20, 0};
    gm_mesh g;
    fmm_mesh *m = NULL;
    dj_graph dg;
    double *d, *ex, t0, tf, tp, tdj, ef, ep, edj;
    hitem *h;
    int32_t src;
    size_t v, reps = 20, r;
    gm_fold(8, len, deg, 0.25, 160, 0.225, 0.35, 5, &g); /* ~42k vertices */
    src = (int32_t)(g.nv / 3 + 80);
    d = malloc(g.nv * sizeof *d);
    ex = malloc(g.nv * sizeof *ex);
    h = malloc(6 * g.nt * sizeof *h + 16);
    for (v = 0; v < g.nv; v++)
        ex[v] = hypot(g.uv[2 * v] - g.uv[2 * src], g.uv[2 * v + 1] - g.uv[2 * src + 1]);
    t0 = trs_now_seconds();
    fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m);
    printf("fold mesh: %zu vertices, %zu triangles, fmm_mesh_create %.1f ms\n", g.nv, g.nt,
           1e3 * (trs_now_seconds() - t0));
    t0 = trs_now_seconds();
    for (r = 0; r < reps; r++)
        fmm_distances(ctx, m, 1, &src, d, 1, NULL);
    tf = (trs_now_seconds() - t0) / (double)reps;
    ef = mean_rel(g.nv, d, ex);
    printf("  one source, steep developable fold (exact geodesics by unfolding), %d runs each:\n",
           (int)reps);
    {
        fmm_mesh *mw = NULL;
        double tw, ew;
        fmm_mesh_create_ex(ctx, g.nv, g.xyz, g.nt, g.tri, FMM_MESH_WIDE, &mw);
        t0 = trs_now_seconds();
        for (r = 0; r < reps; r++)
            fmm_distances(ctx, mw, 1, &src, d, 1, NULL);
        tw = (trs_now_seconds() - t0) / (double)reps;
        ew = mean_rel(g.nv, d, ex);
        printf("    fmm point-source, wide stencils (FMM_MESH_WIDE, CLI) %7.2f ms  mean rel err "
               "%.2e\n",
               1e3 * tw, ew);
        fmm_mesh_destroy(mw);
    }
    fmm_mesh_set_solver(m, FMM_SOLVER_PLANAR);
    t0 = trs_now_seconds();
    for (r = 0; r < reps; r++)
        fmm_distances(ctx, m, 1, &src, d, 1, NULL);
    tp = (trs_now_seconds() - t0) / (double)reps;
    ep = mean_rel(g.nv, d, ex);
    dj_build(&g, &dg);
    t0 = trs_now_seconds();
    for (r = 0; r < reps; r++)
        dj_run(&dg, src, d, h);
    tdj = (trs_now_seconds() - t0) / (double)reps;
    edj = mean_rel(g.nv, d, ex);
    printf("    fmm point-source, narrow (MDS path)  %7.2f ms  mean rel err %.2e\n", 1e3 * tf, ef);
    printf("    fmm planar (K&S) solver  %7.2f ms  mean rel err %.2e\n", 1e3 * tp, ep);
    printf("    Dijkstra on edges        %7.2f ms  mean rel err %.2e\n", 1e3 * tdj, edj);
    printf("    ratios: time fmm/Dijkstra %.2f, error Dijkstra/fmm %.3g, planar/point %.3g\n",
           tf / tdj, edj / fmax(ef, 1e-300), ep / fmax(ef, 1e-300));
    fmm_mesh_destroy(m);
    free(dg.off), free(dg.adj), free(dg.w);
    free(d), free(ex), free(h);
    gm_free(&g);
}

/* ---- 2. full path at N = 2000 and landmark comparison ------------------------- */
static void bench_full(trs_ctx *ctx, int nth)
{
    terr_map tm = {0.55};
    gm_mesh g;
    fmm_mesh *m = NULL;
    double *xy_full, *xy_lm, *dall, t0, c0, tfmm, tmds, tall, cpu, tlm, e, cfmm;
    int32_t *src;
    size_t v, n;
    gm_param_grid(45, 45, 1, 2, 11, map_terr, &tm, &g, NULL); /* 2025 vertices */
    n = g.nv;
    xy_full = malloc(2 * n * sizeof *xy_full);
    xy_lm = malloc(2 * n * sizeof *xy_lm);
    dall = malloc(n * n * sizeof *dall);
    src = malloc(n * sizeof *src);
    for (v = 0; v < n; v++)
        src[v] = (int32_t)v;
    t0 = trs_now_seconds();
    c0 = cpu_now();
    fmm_mesh_create(ctx, n, g.xyz, g.nt, g.tri, &m);
    mds_embed_mesh(ctx, m, n, 0, 0, nth, xy_full, NULL);
    tall = trs_now_seconds() - t0;
    cpu = cpu_now() - c0;
    /* the two stages separately */
    t0 = trs_now_seconds();
    c0 = cpu_now();
    fmm_distances(ctx, m, n, src, dall, nth, NULL);
    tfmm = trs_now_seconds() - t0;
    cfmm = cpu_now() - c0;
    for (v = 0; v < n * n; v++)
        dall[v] *= dall[v];
    t0 = trs_now_seconds();
    mds_classical(ctx, n, dall, xy_lm);
    tmds = trs_now_seconds() - t0;
    printf("full path, steep terrain N = %zu, %d threads:\n", n, nth);
    printf("  mesh + FMM all-pairs + classical MDS: %.3f s wall (%.3f s CPU)   target < 1 s: %s\n",
           tall, cpu, tall < 1 ? "met" : "NOT met");
    printf("    FMM all pairs %.3f s wall, %.3f s CPU (%.3f us CPU per source-vertex pair); "
           "MDS (Lanczos) %.3f s\n",
           tfmm, cfmm, 1e6 * cfmm / ((double)n * (double)n), tmds);
    {
        static const size_t ks[] = {10, 20, 40};
        size_t q;
        for (q = 0; q < 3; q++) {
            t0 = trs_now_seconds();
            c0 = cpu_now();
            mds_embed_mesh(ctx, m, n, 0, ks[q], nth, xy_lm, NULL);
            tlm = trs_now_seconds() - t0;
            cpu = cpu_now() - c0;
            e = procrustes_rms(n, xy_lm, xy_full) / extent2d(n, xy_full);
            printf("  landmark MDS, %2zu landmarks, same mesh: %.3f s wall (%.3f s CPU), ratio "
                   "full/landmark %.1f (wall); embedding rms vs full %.2e of the extent\n",
                   ks[q], tlm, cpu, tall / tlm, e);
        }
    }
    fmm_mesh_destroy(m);
    free(xy_full), free(xy_lm), free(dall), free(src);
    gm_free(&g);
}

/* ---- 3. landmark path at N = 200,000 ------------------------------------------- */
static void bench_big(trs_ctx *ctx, int nth)
{
    terr_map tm = {0.06};
    gm_mesh g;
    fmm_mesh *m = NULL;
    double *xy, t0, c0, tc, tall, cpu, tone, cc, cone;
    int32_t s0 = 0;
    gm_param_grid(448, 448, 1, 2, 13, map_terr, &tm, &g, NULL); /* 200,704 vertices */
    xy = malloc(2 * g.nv * sizeof *xy);
    t0 = trs_now_seconds();
    c0 = cpu_now();
    fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m);
    tc = trs_now_seconds() - t0;
    cc = cpu_now() - c0;
    mds_embed_mesh(ctx, m, g.nv, 0, 0, nth, xy, NULL);
    tall = trs_now_seconds() - t0;
    cpu = cpu_now() - c0;
    t0 = trs_now_seconds();
    c0 = cpu_now();
    fmm_distances(ctx, m, 1, &s0, xy, 1, NULL); /* reuse xy as scratch: one row */
    tone = trs_now_seconds() - t0;
    cone = cpu_now() - c0;
    printf("landmark path, N = %zu (auto landmarks), %d threads:\n", g.nv, nth);
    printf("  fmm_mesh_create %.3f s wall (%.3f s CPU); mesh + landmark MDS %.3f s wall total "
           "(%.3f s CPU)   target < 2 s wall: %s\n",
           tc, cc, tall, cpu, tall < 2 ? "met" : "NOT met (see CPU: machine shared)");
    printf("  one FMM run %.1f ms wall, %.1f ms CPU (%.2f us CPU per vertex); full MDS would need "
           "%.0f GiB\n",
           1e3 * tone, 1e3 * cone, 1e6 * cone / (double)g.nv,
           (double)g.nv * (double)g.nv * 8 / (1 << 30));
    {
        size_t peak, held = fmm_mesh_bytes(m, &peak), ob, un;
        /* the former layout, for comparison: 56-byte update entries and
         * 56-byte staged stencils (half as many), same counts */
        double nv = (double)g.nv, ne = (double)(held - 32 * g.nv) / 32, old_held, old_peak;
        old_held = (double)held + ne * (56 - 32);
        old_peak = (double)peak + ne * (56 - 40) + ne / 2 * (56 - 48);
        fmm_mesh_stats(m, &ob, &un);
        printf("  fmm_mesh memory: %.1f MB held (%.0f bytes/vertex), %.1f MB at the peak of "
               "creation (%.0f bytes/vertex); former 56-byte layout %.0f / %.0f bytes/vertex "
               "(ratio held new/former %.2f); %zu of %zu triangles obtuse\n",
               (double)held / 1e6, (double)held / nv, (double)peak / 1e6, (double)peak / nv,
               old_held / nv, old_peak / nv, (double)held / old_held, ob, g.nt);
    }
    fmm_mesh_destroy(m);
    free(xy);
    gm_free(&g);
}

int main(void)
{
    trs_ctx *ctx = NULL;
    int nth;
    const char *big = getenv("BENCH_FMM_BIG");
    if (trs_ctx_create(&ctx))
        return 1;
    nth = trs_ctx_nthreads(ctx);
    printf("bench_fmm (timings on a shared machine are noisy; CPU time shown too)\n");
    bench_single(ctx);
    bench_full(ctx, nth);
    if (!big || strcmp(big, "0"))
        bench_big(ctx, nth);
    trs_ctx_destroy(ctx);
    return 0;
}
