/* bench_flatten.c - flattening benchmark: landmark MDS + ARAP refinement on
 * generated steep terrain (N = 200,000 vertices by default), full vs
 * landmark MDS at N ~ 2,000, the whole sample scene through the CLI, and
 * scenes through the parcel / part scheduler (flat_tin) with 1 and 2
 * threads: 300k and 1M parcel triangles in 4 large parcels, 100k small
 * parcels over 5M triangles (gentle land) and 10k small parcels on steep
 * land, each with its extra peak heap memory per TIN vertex (the result's
 * 52 bytes per triangle included).  Baselines measured in the same run:
 * plain projection, unrefined MDS, one thread, landmark MDS forced on
 * every part (the start path before the MDS skip of gentle land), CGAL's
 * ARAP_parameterizer_3 (tests/tools/cgal_arap_ref) on the same steep
 * terrain at 2,500 and 40,000 vertices.  Timings are wall-clock and process CPU seconds; the machine is
 * shared, so wall times are noisy.  Never fails on timing.
 *   TRS_BENCH_N=VERTICES        size of the large terrain case (default 200000)
 *   TRS_BENCH_PARCELS=N         small parcels of the scene case (default 100000)
 *   TRS_BENCH_STEEP_PARCELS=N   small parcels of the steep scene case (default 10000;
 *                               heights x 5, where MDS is still computed)
 *   TRS_BENCH_SCENE_TRIS=T,T..  triangles of the large-parcel cases (default 300000,1000000)
 *   TRS_BENCH_CGAL=N,N..        vertices of the CGAL ARAP comparisons (default 2500,40000;
 *                               needs build/tools/cgal_arap_ref, else skipped)
 * GPL-2.0-or-later. */
#define _DEFAULT_SOURCE 1 /* usleep, mallinfo2 */
#include "flatten.h"
#include "metrics.h"
#include "terrascene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <malloc.h>
#include <pthread.h>
#include <stdatomic.h>
#include <sys/wait.h>
#include <unistd.h>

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

/* ---- against CGAL ARAP (build/tools/cgal_arap_ref) --------------------------- */

/* CGAL's uv of mesh m (2 per vertex) and the seconds of its parameterize()
 * call; -1 when the tool is missing or fails. */
static int cgal_arap(const mesh *m, double *uv, double *secs)
{
    char in[] = "/tmp/bench_flatten_XXXXXX", out[64], cmd[256], buf[512], line[256];
    FILE *f, *p;
    size_t i, n = 0;
    int fd = mkstemp(in);
    const char *s;
    if (access("build/tools/cgal_arap_ref", X_OK) != 0 || fd < 0)
        return -1;
    f = fdopen(fd, "w");
    for (i = 0; i < m->nv; i++)
        fprintf(f, "v %.17g %.17g %.17g\n", m->xyz[3 * i], m->xyz[3 * i + 1], m->xyz[3 * i + 2]);
    for (i = 0; i < m->nt; i++)
        fprintf(f, "f %d %d %d\n", m->tri[3 * i] + 1, m->tri[3 * i + 1] + 1, m->tri[3 * i + 2] + 1);
    fclose(f);
    snprintf(out, sizeof out, "%s.out.obj", in);
    snprintf(cmd, sizeof cmd, "build/tools/cgal_arap_ref %s %s", in, out);
    p = popen(cmd, "r");
    buf[0] = 0;
    if (p) {
        size_t k = fread(buf, 1, sizeof buf - 1, p);
        buf[k] = 0;
        if (pclose(p) != 0)
            buf[0] = 0;
    }
    remove(in);
    s = strstr(buf, "\"seconds\": ");
    if (!s) {
        remove(out);
        return -1;
    }
    *secs = atof(s + 11);
    f = fopen(out, "r");
    while (f && fgets(line, sizeof line, f))
        if (line[0] == 'v' && line[1] == 't' && n < m->nv && sscanf(line + 2, "%lf %lf", &uv[2 * n], &uv[2 * n + 1]) == 2)
            n++;
    if (f)
        fclose(f);
    remove(out);
    return n == m->nv ? 0 : -1;
}

/* terrascene's default flattening vs CGAL ARAP on steep terrain of about
 * nv vertices: L2 of both (trs_mesh_distortion), times, ratio */
static void cgal_case(trs_ctx *ctx, int side)
{
    mesh m = make_terrain(side, 10.0 * side);
    double *uv = malloc(2 * m.nv * sizeof(double)), cs = 0;
    run ours;
    trs_distortion d;
    printf("steep terrain %zu vertices, %zu triangles: terrascene (default options) vs CGAL ARAP_parameterizer_3 "
           "(CGAL defaults: lambda 1000, 50 iterations)\n",
           m.nv, m.nt);
    if (run_case(ctx, &m, TRS_MAP_FLATTEN, 8, 0, &ours) == TRS_OK)
        print_run("terrascene", &ours);
    if (cgal_arap(&m, uv, &cs) != 0) {
        printf("  CGAL ARAP: build/tools/cgal_arap_ref not built or failed (needs libcgal-dev, libeigen3-dev), "
               "skipped\n");
    } else if (trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &d) == TRS_OK) {
        printf("  %-28s wall %7.3f s                  L2 %.4f  Linf %7.3f  flipped %zu\n", "CGAL ARAP", cs,
               d.l2_stretch, d.linf_stretch, d.flipped);
        printf("  time ratio terrascene / CGAL ARAP %.3f (%s); L2 terrascene - CGAL %+.2e (at most 1e-4: %s)\n",
               ours.wall / cs, ours.wall <= cs ? "no slower" : "SLOWER", ours.l2 - d.l2_stretch,
               ours.l2 <= d.l2_stretch + 1e-4 ? "yes" : "NO");
    }
    free(uv);
    free(m.xyz);
    free(m.tri);
}

/* ---- scenes through flat_tin ---------------------------------------------- */

/* A TIN of G x G parcels of b x b cells (about 10 m, jittered) on gentle
 * land (1-4 degree slopes, long swells; heights times zk: 5 gives slopes
 * of about 10-20 degrees), every triangle in a parcel, triangles grouped
 * by parcel as tin_build leaves them. */
static tin_mesh make_parcel_tin(int G, int b, double zk)
{
    tin_mesh m;
    int n = G * b, i, j, p;
    size_t k = 0;
    memset(&m, 0, sizeof m);
    m.nv = (size_t)(n + 1) * (size_t)(n + 1);
    m.nt = 2 * (size_t)n * (size_t)n;
    m.nparcels = (size_t)G * (size_t)G;
    m.xyz = malloc(3 * m.nv * sizeof(double));
    m.tri = malloc(3 * m.nt * sizeof(int32_t));
    m.tri_parcel = malloc(m.nt * sizeof(int32_t));
    m.parcel_tri_start = malloc((m.nparcels + 2) * sizeof(size_t));
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            size_t v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            double x = 10.0 * i + 2.0 * sin(7.1 * i + 3.3 * j), y = 10.0 * j + 2.0 * cos(5.3 * i - 2.7 * j);
            m.xyz[3 * v] = x;
            m.xyz[3 * v + 1] = y;
            m.xyz[3 * v + 2] = zk * (0.03 * x - 0.01 * y + 25.0 * sin(x / 700.0) * cos(y / 900.0) +
                                     0.3 * sin(0.7 * x + 0.3 * y));
        }
    for (p = 0; p < G * G; p++) {
        int pi = p % G, pj = p / G, ci, cj;
        m.parcel_tri_start[p] = k;
        for (cj = 0; cj < b; cj++)
            for (ci = 0; ci < b; ci++) {
                int32_t ii = pi * b + ci, jj = pj * b + cj;
                int32_t a = jj * (n + 1) + ii, bb = a + 1, c = a + n + 2, d = a + n + 1;
                int32_t t1[6] = {a, bb, c, a, c, d}, t2[6] = {a, bb, d, bb, c, d};
                memcpy(m.tri + 3 * k, (ii + jj) % 2 ? t1 : t2, sizeof t1);
                m.tri_parcel[k] = m.tri_parcel[k + 1] = p;
                k += 2;
            }
    }
    m.parcel_tri_start[m.nparcels] = m.parcel_tri_start[m.nparcels + 1] = k;
    return m;
}

static void free_parcel_tin(tin_mesh *m)
{
    free(m->xyz);
    free(m->tri);
    free(m->tri_parcel);
    free(m->parcel_tri_start);
}

/* Heap bytes in use (glibc mallinfo2: arenas + mmapped blocks).  The
 * sandbox this was written on reports no RSS (VmRSS, ru_maxrss stay flat),
 * so the peak is sampled from the allocator by a thread every
 * PEAK_SAMPLE_US while the call runs. */
#define PEAK_SAMPLE_US 1000

static size_t heap_bytes(void)
{
    struct mallinfo2 mi = mallinfo2();
    return mi.uordblks + mi.hblkhd;
}

typedef struct peak_sampler {
    atomic_int stop;
    size_t peak;
} peak_sampler;

static void *peak_thread(void *p)
{
    peak_sampler *ps = p;
    while (!atomic_load(&ps->stop)) {
        size_t b = heap_bytes();
        if (b > ps->peak)
            ps->peak = b;
        usleep(PEAK_SAMPLE_US);
    }
    return NULL;
}

typedef struct scene_run {
    double wall, cpu, l2, linf;
    long extra_kb; /* peak RSS above the RSS before the call, -1 unknown */
    int rc;
} scene_run;

static scene_run run_scene_here(const tin_mesh *m, int threads, size_t landmarks)
{
    scene_run r;
    trs_ctx *ctx = NULL;
    trs_flatten_opts o;
    flat_result *res = NULL;
    trs_distortion d;
    peak_sampler ps;
    pthread_t th;
    size_t before;
    int sampling;
    double w0, c0;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, threads);
    trs_flatten_opts_init(&o);
    o.landmarks = landmarks;
    before = heap_bytes();
    atomic_init(&ps.stop, 0);
    ps.peak = before;
    sampling = pthread_create(&th, NULL, peak_thread, &ps) == 0;
    w0 = trs_now_seconds();
    c0 = cpu_now();
    r.rc = flat_tin(ctx, m, NULL, &o, NULL, &res);
    r.wall = trs_now_seconds() - w0;
    r.cpu = cpu_now() - c0;
    if (sampling) {
        atomic_store(&ps.stop, 1);
        pthread_join(th, NULL);
    }
    r.extra_kb = sampling ? (long)((ps.peak - before) / 1024) : -1;
    r.l2 = r.linf = NAN;
    if (r.rc)
        fprintf(stderr, "bench_flatten: %s\n", trs_ctx_errmsg(ctx));
    else if (flat_distortion(ctx, m, res, (size_t)-1, &d) == TRS_OK) {
        r.l2 = d.l2_stretch;
        r.linf = d.linf_stretch;
    }
    flat_result_destroy(res);
    trs_ctx_destroy(ctx);
    return r;
}

/* in a child process, so that each run's peak memory is its own (memory
 * freed by an earlier run stays in the heap) */
static scene_run run_scene(const tin_mesh *m, int threads, size_t landmarks)
{
    scene_run r;
    int fd[2];
    pid_t pid;
    memset(&r, 0, sizeof r);
    r.rc = -1;
    fflush(stdout);
    if (pipe(fd) != 0)
        return run_scene_here(m, threads, landmarks);
    pid = fork();
    if (pid < 0) {
        close(fd[0]);
        close(fd[1]);
        return run_scene_here(m, threads, landmarks);
    }
    if (pid == 0) {
        scene_run c = run_scene_here(m, threads, landmarks);
        ssize_t w = write(fd[1], &c, sizeof c);
        _exit(w == (ssize_t)sizeof c ? 0 : 1);
    }
    close(fd[1]);
    if (read(fd[0], &r, sizeof r) != (ssize_t)sizeof r)
        r.rc = -1;
    close(fd[0]);
    waitpid(pid, NULL, 0);
    return r;
}

/* one scene, 1 thread then 2 threads; prints both and the ratio; then 2
 * threads with landmark MDS forced (landmarks 16: fast marching + MDS for
 * every part, the start the default took before it skipped MDS on
 * near-isometric projections) as the baseline of that skip */
static void scene_case(const char *name, int G, int b, double zk)
{
    tin_mesh m = make_parcel_tin(G, b, zk);
    scene_run r1, r2, rm;
    printf("scene %s: %zu parcels, %zu triangles, %zu vertices (flat_tin, default options)\n", name, m.nparcels,
           m.nt, m.nv);
    r1 = run_scene(&m, 1, 0);
    r2 = run_scene(&m, 2, 0);
    rm = run_scene(&m, 2, 16);
    if (!r1.rc && !r2.rc) {
        printf("  1 thread : wall %7.3f s  cpu %7.3f s  L2 %.5f  extra heap peak %6.1f MB (%.0f bytes per vertex)\n",
               r1.wall, r1.cpu, r1.l2, r1.extra_kb / 1024.0, r1.extra_kb * 1024.0 / (double)m.nv);
        printf("  2 threads: wall %7.3f s  cpu %7.3f s  L2 %.5f  extra heap peak %6.1f MB (%.0f bytes per vertex)\n",
               r2.wall, r2.cpu, r2.l2, r2.extra_kb / 1024.0, r2.extra_kb * 1024.0 / (double)m.nv);
        printf("  speed-up 2 threads / 1 thread: wall %.2fx, cpu per triangle %.2f us (1 thread); same L2: %s\n",
               r1.wall / r2.wall, 1e6 * r1.cpu / (double)m.nt, r1.l2 == r2.l2 ? "yes" : "NO");
    }
    if (!r2.rc && !rm.rc)
        printf("  2 threads, MDS forced (landmarks 16, baseline): wall %7.3f s  cpu %7.3f s  L2 %.9f  Linf %.6f; "
               "default: L2 %.9f  Linf %.6f; time default / forced: wall %.2f, cpu %.2f\n",
               rm.wall, rm.cpu, rm.l2, rm.linf, r2.l2, r2.linf, r2.wall / rm.wall, r2.cpu / rm.cpu);
    free_parcel_tin(&m);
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

    /* ---- against CGAL ARAP at 2,500 and 40,000 vertices ------------------------- */
    {
        const char *cv = getenv("TRS_BENCH_CGAL");
        char list[256], *tok, *save = NULL;
        snprintf(list, sizeof list, "%s", cv ? cv : "2500,40000");
        for (tok = strtok_r(list, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
            long n = atol(tok);
            if (n >= 9)
                cgal_case(ctx, (int)floor(sqrt((double)n)) - 1);
        }
    }

    /* ---- scenes through the parcel / part scheduler --------------------------- */
    {
        const char *ev = getenv("TRS_BENCH_SCENE_TRIS");
        const char *pv = getenv("TRS_BENCH_PARCELS");
        const char *sv = getenv("TRS_BENCH_STEEP_PARCELS");
        long sp = sv ? atol(sv) : 10000;
        char list[256], *tok, *save = NULL;
        long np = pv ? atol(pv) : 100000;
        snprintf(list, sizeof list, "%s", ev ? ev : "300000,1000000");
        for (tok = strtok_r(list, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
            long nt = atol(tok);
            int b = (int)floor(sqrt((double)nt / 8.0) + 0.5); /* 4 parcels of b x b cells */
            char name[64];
            if (b < 2)
                continue;
            snprintf(name, sizeof name, "%ldk triangles in 4 large parcels", nt / 1000);
            scene_case(name, 2, b, 1.0);
        }
        if (np > 0) {
            int G = (int)floor(sqrt((double)np) + 0.5);
            char name[64];
            snprintf(name, sizeof name, "%dk small parcels of 50 triangles", G * G / 1000);
            scene_case(name, G, 5, 1.0);
        }
        if (sp > 0) {
            int G = (int)floor(sqrt((double)sp) + 0.5);
            char name[80];
            snprintf(name, sizeof name, "%dk small parcels of 50 triangles on steep land (z x 5)", G * G / 1000);
            scene_case(name, G, 5, 5.0);
        }
    }
    trs_ctx_destroy(ctx);
    return 0;
}
