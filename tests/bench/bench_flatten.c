/* bench_flatten.c - flattening benchmark: landmark MDS + ARAP refinement on
 * generated steep terrain (N = 200,000 vertices by default), full vs
 * landmark MDS at N ~ 2,000, and the whole sample scene through the CLI.
 * Baselines measured in the same run: plain projection, unrefined MDS.
 * Timings are wall-clock and process CPU seconds; the machine is shared,
 * so wall times are noisy.  Never fails on timing.
 *   TRS_BENCH_N=VERTICES  size of the large case (default 200000)
 * GPL-2.0-or-later. */
#include "flatten.h"
#include "metrics.h"
#include "terrascene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct mesh {
    size_t nv, nt;
    double *xyz;
    int32_t *tri;
} mesh;

/* Steep terrain on a jittered grid of side L metres: ridges and valleys
 * (slopes to ~70 degrees) whose crest lines meander, on a tilted plain. */
static mesh make_terrain(int n, double L)
{
    mesh m;
    int i, j;
    size_t k = 0;
    m.nv = (size_t)(n + 1) * (size_t)(n + 1);
    m.nt = 2 * (size_t)n * (size_t)n;
    m.xyz = malloc(3 * m.nv * sizeof(double));
    m.tri = malloc(3 * m.nt * sizeof(int32_t));
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            size_t v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            double x = L * i / n + 0.3 * L / n * sin(7.1 * i + 3.3 * j);
            double y = L * j / n + 0.3 * L / n * cos(5.3 * i - 2.7 * j);
            m.xyz[3 * v] = x;
            m.xyz[3 * v + 1] = y;
            m.xyz[3 * v + 2] = L * (0.15 * sin(2 * TRS_PI * (x + 0.03 * L * sin(2 * TRS_PI * y / L)) / (0.3 * L)) +
                                    0.1 * y / L);
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
            int32_t t1[6] = {a, b, c, a, c, d}, t2[6] = {a, b, d, b, c, d};
            memcpy(m.tri + k, (i + j) % 2 ? t1 : t2, sizeof t1);
            k += 6;
        }
    return m;
}

static double cpu_now(void) { return (double)clock() / CLOCKS_PER_SEC; }

typedef struct run {
    double wall, cpu, l2, linf;
    size_t flipped, mirrored;
    flat_stats st;
} run;

static int run_case(trs_ctx *ctx, const mesh *m, int method, int refine, size_t landmarks, run *r)
{
    trs_flatten_opts o;
    trs_distortion d;
    double *uv = malloc(2 * m->nv * sizeof(double)), w0, c0;
    int rc;
    trs_flatten_opts_init(&o);
    o.method = method;
    o.refine = refine;
    o.landmarks = landmarks;
    o.scale = TRS_SCALE_METRIC;
    w0 = trs_now_seconds();
    c0 = cpu_now();
    rc = flat_surface(ctx, m->nv, m->xyz, m->nt, m->tri, &o, 0.0, uv, NULL, &r->st);
    r->wall = trs_now_seconds() - w0;
    r->cpu = cpu_now() - c0;
    if (rc) {
        fprintf(stderr, "bench_flatten: %s\n", trs_ctx_errmsg(ctx));
        free(uv);
        return rc;
    }
    trs_mesh_distortion(ctx, m->nv, m->xyz, m->nt, m->tri, uv, &d);
    r->l2 = d.l2_stretch;
    r->linf = d.linf_stretch;
    r->flipped = d.flipped;
    r->mirrored = d.mirrored;
    free(uv);
    return TRS_OK;
}

static void print_run(const char *name, const run *r)
{
    printf("  %-28s wall %7.3f s  cpu %7.3f s  L2 %.4f  Linf %7.3f  flipped %zu  mirrored %zu\n", name, r->wall,
           r->cpu, r->l2, r->linf, r->flipped, r->mirrored);
}

/* seconds and L2 from `terrascene flatten --json` on the sample */
static int sample_scene(const char *method, double *secs, double *l2)
{
    char cmd[512], buf[4096];
    FILE *p;
    size_t n;
    const char *s;
    snprintf(cmd, sizeof cmd,
             "build/terrascene flatten --parcels samples/hilla/parcels.gpkg --elevation "
             "samples/hilla/elevation.gpkg --method %s -q --json 2>/dev/null",
             method);
    p = popen(cmd, "r");
    if (!p)
        return -1;
    n = fread(buf, 1, sizeof buf - 1, p);
    buf[n] = 0;
    if (pclose(p) != 0)
        return -1;
    s = strstr(buf, "\"seconds\": ");
    if (!s)
        return -1;
    *secs = atof(s + 11);
    s = strstr(buf, "\"l2_stretch\": ");
    *l2 = s ? atof(s + 14) : NAN;
    return 0;
}

int main(void)
{
    trs_ctx *ctx = NULL;
    const char *env = getenv("TRS_BENCH_N");
    long nbig = env ? atol(env) : 200000;
    int side;
    run proj, mds0, ref, full, lm, lmref;
    mesh m;
    trs_ctx_create(&ctx);
    printf("bench_flatten: %d worker threads; wall times on a shared 2-core machine are noisy\n",
           trs_ctx_nthreads(ctx));

    /* ---- full vs landmark MDS at ~2,000 vertices ---------------------------- */
    m = make_terrain(44, 200.0);
    printf("steep terrain %zu vertices, %zu triangles: full vs landmark MDS (unrefined)\n", m.nv, m.nt);
    if (run_case(ctx, &m, TRS_MAP_PROJECTION, 0, 0, &proj) || run_case(ctx, &m, TRS_MAP_FLATTEN, 0, 0, &full) ||
        run_case(ctx, &m, TRS_MAP_FLATTEN, 0, 64, &lm) || run_case(ctx, &m, TRS_MAP_FLATTEN, 8, 0, &ref) ||
        run_case(ctx, &m, TRS_MAP_FLATTEN, 8, 64, &lmref))
        return 1;
    print_run("projection (baseline)", &proj);
    print_run("full MDS", &full);
    print_run("landmark MDS (64)", &lm);
    print_run("full MDS + refine 8", &ref);
    print_run("landmark MDS + refine 8", &lmref);
    printf("  landmark L2 / full L2: unrefined %.4f (at most 2%% above: %s), refined %.4f (at most 2%% above: %s)\n",
           lm.l2 / full.l2, lm.l2 <= 1.02 * full.l2 ? "yes" : "NO", lmref.l2 / ref.l2,
           lmref.l2 <= 1.02 * ref.l2 ? "yes" : "NO");
    printf("  full path (FMM all pairs + MDS) %.3f s wall, %.3f s cpu (%s 1 s); landmark %.1fx faster\n",
           full.wall, full.cpu, full.wall < 1.0 ? "under" : "OVER", full.wall / lm.wall);
    free(m.xyz);
    free(m.tri);

    /* ---- landmark path + refinement at N = 200,000 --------------------------- */
    side = (int)floor(sqrt((double)nbig)) - 1;
    if (side < 4)
        side = 4;
    m = make_terrain(side, 2000.0);
    printf("steep terrain %zu vertices, %zu triangles: landmark MDS + ARAP refinement\n", m.nv, m.nt);
    if (run_case(ctx, &m, TRS_MAP_PROJECTION, 0, 0, &proj) || run_case(ctx, &m, TRS_MAP_FLATTEN, 0, 0, &mds0) ||
        run_case(ctx, &m, TRS_MAP_FLATTEN, 8, 0, &ref))
        return 1;
    print_run("projection (baseline)", &proj);
    print_run("landmark MDS, refine 0", &mds0);
    print_run("landmark MDS, refine 8", &ref);
    printf("  refinement: %d iterations, %s, %.3f s wall (setup %.3f s, iterations %.3f s, %ld CG steps)\n",
           ref.st.arap.iterations, ref.st.arap.nnz_l ? "sparse Cholesky" : "preconditioned CG", ref.st.refine_s,
           ref.st.arap.factor_s, ref.st.arap.iterate_s, ref.st.arap.cg_iterations);
    printf("  L2 reached %.4f (target <= 1.02: %s) in %.3f s wall / %.3f s cpu (target 3 s: %s)\n", ref.l2,
           ref.l2 <= 1.02 ? "yes" : "NO", ref.wall, ref.cpu, ref.wall < 3.0 ? "under" : "OVER");
    printf("  ratios: time refined / unrefined %.2f, refined / projection %.1f; L2 refined / unrefined %.4f, "
           "refined / projection %.4f\n",
           ref.wall / mds0.wall, ref.wall / proj.wall, ref.l2 / mds0.l2, ref.l2 / proj.l2);
    free(m.xyz);
    free(m.tri);

    /* ---- the sample scene through the CLI ------------------------------------ */
    {
        double sf, lf, sp, lp;
        if (sample_scene("flatten", &sf, &lf) == 0 && sample_scene("projection", &sp, &lp) == 0)
            printf("sample scene samples/hilla (CLI, flattening stage only): flatten %.3f s (%s 0.5 s), L2 %.4f; "
                   "projection %.3f s, L2 %.4f; time ratio %.1f\n",
                   sf, sf < 0.5 ? "under" : "OVER", lf, sp, lp, sp > 0 ? sf / sp : 0.0);
        else
            printf("sample scene: build/terrascene or samples/hilla not available, skipped\n");
    }
    trs_ctx_destroy(ctx);
    return 0;
}
