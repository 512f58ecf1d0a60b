/* bench_tin.c - constrained TIN speed and memory.
 *
 * N random points with 10,000 adjacent parcels (a 100 x 100 grid of
 * jittered quadrilaterals sharing boundary vertices, every 50th with a
 * hole), built with tin_build (constraints and tags included) on one core.
 * Baseline in the same run: GDAL's OGR_G_DelaunayTriangulation (GEOS) on
 * the same points at a size where it finishes quickly (100k by default).
 * Each size runs in a forked child so the peak RSS (wait4 ru_maxrss) is
 * that run's own.  Sizes: 100k, 1M and 4M (TRS_BENCH_QUICK=1: without 4M).
 * One thread unless said (the 1M size also runs on two threads: tin_build's
 * Z pass is parallel).  Boundary segments get a vertex at every crossing of
 * a terrain edge (draped on the terrain), so the mesh has ~40% more
 * vertices than points at 1M with these parcels.
 * At 1M points, CGAL's constrained Delaunay triangulation (build/tools/
 * cgal_cdt_ref, where libcgal-dev is installed) on the same scene, with the
 * time and peak-memory ratios (TRS_BENCH_CGAL_ALL=1: at every size;
 * TRS_BENCH_TIN_N=n: size n alone with CGAL, no GDAL, no thread runs),
 * and the peak RSS of an idle child (what every child holds before any
 * work: this bench's libraries and GDAL's drivers, part of our peak).
 * Timings on a shared machine are noisy: compare ratios from one run.
 * GPL-2.0-or-later. */
#define _DEFAULT_SOURCE 1 /* wait4 */
#include "tin.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#include <ogr_api.h>
#include <cpl_conv.h>
#pragma GCC diagnostic pop

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define GRID 100        /* parcels per side */
#define EXTENT 10000.0  /* metres */

static uint64_t rs = 0x9E3779B97F4A7C15ull;
static double urand(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (double)(rs >> 11) * (1.0 / 9007199254740992.0);
}

static double *make_points(size_t n)
{
    double *p = malloc(n * 3 * sizeof(double));
    for (size_t i = 0; i < n; i++) {
        double x = urand() * EXTENT, y = urand() * EXTENT;
        p[3 * i] = x;
        p[3 * i + 1] = y;
        p[3 * i + 2] = 50 + 0.002 * x + 10 * sin(y * 0.001);
    }
    return p;
}

typedef struct parcels {
    size_t nrings, nparcels;
    size_t *off;
    double *xy;
    int32_t *rp, *part;
    uint8_t *hole;
    int64_t *fid;
} parcels;

static void node(int i, int j, double *x, double *y)
{
    double d = EXTENT * 0.9 / GRID, o = EXTENT * 0.05;
    /* deterministic jitter of interior nodes (shared by all neighbours) */
    uint64_t h = ((uint64_t)i * 73856093u) ^ ((uint64_t)j * 19349663u);
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    *x = o + i * d + ((i > 0 && i < GRID) ? ((double)(h & 1023) / 1023.0 - 0.5) * 0.3 * d : 0);
    *y = o + j * d + ((j > 0 && j < GRID) ? ((double)((h >> 10) & 1023) / 1023.0 - 0.5) * 0.3 * d : 0);
}

static parcels make_parcels(void)
{
    parcels P;
    size_t cap = GRID * GRID * 2 + 8, rv = 0;
    memset(&P, 0, sizeof P);
    P.off = malloc((cap + 1) * sizeof(size_t));
    P.xy = malloc(cap * 8 * 2 * sizeof(double));
    P.rp = malloc(cap * sizeof(int32_t));
    P.part = calloc(cap, sizeof(int32_t));
    P.hole = calloc(cap, 1);
    P.fid = malloc(cap * sizeof(int64_t));
    for (int j = 0; j < GRID; j++)
        for (int i = 0; i < GRID; i++) {
            int ii[4] = {i, i + 1, i + 1, i}, jj[4] = {j, j, j + 1, j + 1};
            size_t p = P.nparcels++;
            P.fid[p] = (int64_t)p + 1;
            P.off[P.nrings] = rv;
            P.rp[P.nrings] = (int32_t)p;
            for (int k = 0; k < 4; k++) {
                node(ii[k], jj[k], &P.xy[2 * rv], &P.xy[2 * rv + 1]);
                rv++;
            }
            P.nrings++;
            if ((i + j * GRID) % 50 == 7) {
                double cx = 0, cy = 0;
                for (int k = 0; k < 4; k++)
                    cx += P.xy[2 * (rv - 4 + k)] / 4, cy += P.xy[2 * (rv - 4 + k) + 1] / 4;
                P.off[P.nrings] = rv;
                P.rp[P.nrings] = (int32_t)p;
                P.hole[P.nrings] = 1;
                for (int k = 0; k < 4; k++) {
                    double a = -k * 1.5707963267948966;
                    P.xy[2 * rv] = cx + 15 * cos(a);
                    P.xy[2 * rv + 1] = cy + 15 * sin(a);
                    rv++;
                }
                P.nrings++;
            }
        }
    P.off[P.nrings] = rv;
    return P;
}

/* CPU seconds of this process (the child runs one thing): robust against
 * the other users of a shared machine, unlike wall time */
static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double wall(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (double)tv.tv_sec + 1e-6 * (double)tv.tv_usec;
}

/* what a child reports back */
typedef struct result {
    double seconds, wall, phase[4];
    size_t nv, nt;
    int rc;
} result;

/* kind 0: points only, 1: with parcels, one thread; 3: with parcels, two threads */
static void run_ours(size_t n, int with_parcels, int threads, result *r)
{
    double *pts = make_points(n);
    parcels P = make_parcels();
    tin_input in;
    tin_mesh *m = NULL;
    trs_ctx *ctx;
    double t0;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, threads);
    memset(&in, 0, sizeof in);
    in.pts = pts;
    in.npts = n;
    if (with_parcels) {
        in.nrings = P.nrings;
        in.ring_off = P.off;
        in.ring_xy = P.xy;
        in.ring_parcel = P.rp;
        in.ring_part = P.part;
        in.ring_hole = P.hole;
        in.nparcels = P.nparcels;
        in.fid = P.fid;
    }
    t0 = now();
    r->wall = wall();
    r->rc = tin_build(ctx, &in, NULL, NULL, &m);
    r->seconds = now() - t0;
    r->wall = wall() - r->wall;
    if (m) {
        r->nv = m->nv;
        r->nt = m->nt;
        memcpy(r->phase, m->seconds, sizeof r->phase);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(pts);
}

static void run_gdal(size_t n, result *r)
{
    double *pts = make_points(n);
    OGRGeometryH mp = OGR_G_CreateGeometry(wkbMultiPoint), tri;
    double t0;
    for (size_t i = 0; i < n; i++) {
        OGRGeometryH p = OGR_G_CreateGeometry(wkbPoint);
        OGR_G_SetPoint_2D(p, 0, pts[3 * i], pts[3 * i + 1]);
        OGR_G_AddGeometryDirectly(mp, p);
    }
    t0 = now();
    r->wall = wall();
    tri = OGR_G_DelaunayTriangulation(mp, 0.0, FALSE);
    r->seconds = now() - t0;
    r->wall = wall() - r->wall;
    r->rc = tri ? 0 : 1;
    r->nt = tri ? (size_t)OGR_G_GetGeometryCount(tri) : 0;
    if (tri)
        OGR_G_DestroyGeometry(tri);
    OGR_G_DestroyGeometry(mp);
    free(pts);
}

/* kind 4: write the points and rings for the CGAL reference (a child, so
 * the parent's random state stays that of the other children) */
static void write_scene(size_t n, const char *path, result *r)
{
    double *pts = make_points(n);
    parcels P = make_parcels();
    FILE *f = fopen(path, "wb");
    uint64_t u = n, nr = P.nrings;
    r->rc = 1;
    if (!f) {
        free(pts);
        return;
    }
    fwrite(&u, 8, 1, f);
    for (size_t i = 0; i < n; i++)
        fwrite(pts + 3 * i, 8, 2, f);
    fwrite(&nr, 8, 1, f);
    for (size_t k = 0; k <= P.nrings; k++) {
        u = P.off[k];
        fwrite(&u, 8, 1, f);
    }
    fwrite(P.xy, 8, 2 * P.off[P.nrings], f);
    r->rc = fclose(f) ? 1 : 0;
    free(pts);
}

/* CGAL's constrained Delaunay triangulation of the same scene
 * (build/tools/cgal_cdt_ref, built where libcgal-dev is installed): CPU
 * seconds and peak RSS (MB) as the tool reports them; 0 when absent */
static int run_cgal(size_t n, double *sec, double *mb);

/* run in a child; returns peak RSS in MB */
static double in_child(int kind, size_t n, result *r)
{
    int fd[2];
    pid_t pid;
    struct rusage ru;
    int st;
    memset(r, 0, sizeof *r);
    if (pipe(fd))
        return -1;
    pid = fork();
    if (pid == 0) {
        result rr;
        memset(&rr, 0, sizeof rr);
        close(fd[0]);
        if (kind == 2)
            run_gdal(n, &rr);
        else if (kind == 4)
            write_scene(n, getenv("TRS_BENCH_SCENE"), &rr);
        else if (kind == 5)
            ; /* nothing: the child's own RSS before any work */
        else
            run_ours(n, kind == 1 || kind == 3, kind == 3 ? 2 : 1, &rr);
        if (write(fd[1], &rr, sizeof rr) != (ssize_t)sizeof rr)
            _exit(1);
        _exit(0);
    }
    close(fd[1]);
    if (read(fd[0], r, sizeof *r) != (ssize_t)sizeof *r)
        r->rc = -1;
    close(fd[0]);
    wait4(pid, &st, 0, &ru);
    return (double)ru.ru_maxrss / 1024.0;
}

static int run_cgal(size_t n, double *sec, double *mb)
{
    const char *tool = getenv("TRS_CGAL_CDT_REF") ? getenv("TRS_CGAL_CDT_REF") : "build/tools/cgal_cdt_ref";
    char path[256], cmd[600], line[512];
    result r;
    FILE *p;
    long kb = 0;
    size_t nv = 0, nf = 0, nin = 0;
    int ok = 0;
    if (access(tool, X_OK))
        return 0;
    snprintf(path, sizeof path, "/tmp/bench_tin_cgal_%ld.bin", (long)getpid());
    setenv("TRS_BENCH_SCENE", path, 1);
    in_child(4, n, &r);
    if (r.rc) {
        unlink(path);
        return 0;
    }
    snprintf(cmd, sizeof cmd, "%s %s", tool, path);
    p = popen(cmd, "r");
    while (p && fgets(line, sizeof line, p))
        if (sscanf(line, "cgal_cdt_ref: vertices %zu faces %zu in_parcels %zu seconds %lf peak_kb %ld", &nv, &nf, &nin,
                   sec, &kb) == 5)
            ok = 1;
    if (p)
        pclose(p);
    unlink(path);
    *mb = (double)kb / 1024.0;
    return ok;
}

int main(void)
{
    size_t sizes[3] = {100000, 1000000, 4000000};
    int nsizes = getenv("TRS_BENCH_QUICK") ? 2 : 3, only = getenv("TRS_BENCH_TIN_N") != NULL;
    size_t gdal_n = getenv("TRS_BENCH_GDAL_N") ? (size_t)atol(getenv("TRS_BENCH_GDAL_N")) : 100000;
    result r, rg, rp;
    double mem, memg;
    setvbuf(stdout, NULL, _IOLBF, 0);
    OGRRegisterAll();
    printf("bench_tin: %d x %d = %d adjacent parcels (every 50th with a hole), random points, one core\n",
           GRID, GRID, GRID * GRID);
    printf("(times are CPU seconds of the single-threaded run, wall in brackets; on a shared\n"
           " machine both are noisy; ratios are from the same run)\n");
    if (only) { /* TRS_BENCH_TIN_N=n: that size alone, with the CGAL reference, no GDAL */
        sizes[0] = (size_t)atol(getenv("TRS_BENCH_TIN_N"));
        nsizes = 1;
        setenv("TRS_BENCH_CGAL_ALL", "1", 1);
    }
    for (int s = 0; s < nsizes; s++) {
        size_t n = sizes[s];
        mem = in_child(1, n, &r);
        if (n <= 1000000)
            in_child(0, n, &rp);
        if (r.rc) {
            printf("  n=%zu: tin_build failed (%d)\n", n, r.rc);
            continue;
        }
        printf("  n=%8zu  CDT+tags %.3f s [wall %.3f] (points %.3f, constraints %.3f, Z+tags+mesh %.3f)  "
               "%.2f Mpoints/s  peak RSS %.0f MB  [%zu vertices, %zu triangles]\n",
               n, r.seconds, r.wall, r.phase[0], r.phase[1], r.phase[3], n / r.seconds / 1e6, mem, r.nv, r.nt);
        if (n <= 1000000)
            printf("             points-only Delaunay %.3f s (%.2f Mpoints/s)\n", rp.seconds,
                   n / rp.seconds / 1e6);
        if (n == 1000000 && !only) {
            /* two threads (the Z pass is parallel): wall time against a
             * one-thread run made right after, best of 3 each */
            result r2, r1;
            double w2 = 1e30, w1 = 1e30;
            for (int k = 0; k < 3; k++) {
                in_child(3, n, &r2);
                in_child(1, n, &r1);
                if (!r2.rc && r2.wall < w2)
                    w2 = r2.wall;
                if (!r1.rc && r1.wall < w1)
                    w1 = r1.wall;
            }
            printf("             two threads: wall %.3f s, one thread %.3f s (best of 3, back to back): %.2fx\n", w2,
                   w1, w1 / w2);
        }
        if (n == 1000000 || getenv("TRS_BENCH_CGAL_ALL")) {
            /* CGAL's CDT (points, constraints, parity tags) on the same
             * scene, then ours again right after (noise) */
            double cs = 0, cmb = 0, m2;
            result r3;
            if (run_cgal(n, &cs, &cmb)) {
                result r0;
                double m0;
                m2 = in_child(1, n, &r3);
                m0 = in_child(5, 0, &r0);
                printf("             CGAL CDT (points, constraints, tags) %.3f s, peak RSS %.0f MB; terrascene %.3f s, "
                       "peak %.0f MB: time ratio %.2fx, memory ratio %.2fx (terrascene / CGAL)\n",
                       cs, cmb, r3.seconds, m2, r3.seconds / cs, m2 / cmb);
                printf("             (the terrascene peak includes %.0f MB that an idle child of this bench holds: "
                       "its libraries and GDAL's drivers; CGAL's process holds its own)\n", m0);
            } else {
                printf("             CGAL CDT reference not built (libcgal-dev missing)\n");
            }
        }
    }
    if (only)
        return 0;
    memg = in_child(2, gdal_n, &rg);
    in_child(0, gdal_n, &rp);
    in_child(1, gdal_n, &r);
    if (rg.rc == 0) {
        printf("  GDAL OGR_G_DelaunayTriangulation n=%zu: %.3f s (%.3f Mpoints/s), peak %.0f MB (incl. the geometry)\n",
               gdal_n, rg.seconds, gdal_n / rg.seconds / 1e6, memg);
        printf("  ratio GDAL / terrascene at n=%zu: %.1fx (points only), %.1fx (terrascene with 10k parcels, constraints and tags)\n",
               gdal_n, rg.seconds / rp.seconds, rg.seconds / r.seconds);
    } else {
        printf("  GDAL OGR_G_DelaunayTriangulation failed (GEOS missing?)\n");
    }
    return 0;
}
