/* bench_dem.c - adaptive DEM triangulation (demsimp.c) against Delatin.
 *
 * A generated 2049 x 2049 DEM-like surface of 5 m cells (a 10 km tile:
 * regional slope, swells of 200 m - 3 km, fields' small relief and 2 cm
 * noise; slopes of 1-6 degrees) is simplified to a maximum vertical error of
 * 0.5 m by demsimp_run (one thread) and, when node is installed, by Delatin
 * (npm delatin 0.2.0, Garland & Heckbert's greedy insertion in JavaScript,
 * installed on first use with `npm install --prefix build/npm
 * delatin@0.2.0`; a bench-only reference, never a product dependency), on
 * the same grid (written once to a temporary raw float32 file).  Printed:
 * triangles, vertices, max error (ours checked here by rescanning every
 * grid point in its triangle), wall and CPU seconds (the machine may be
 * shared: CPU time is the fairer figure), peak RSS, and the ratios
 * triangles(ours)/triangles(Delatin) (goal <= 1.1) and
 * time(Delatin)/time(ours) (goal >= 4).  Ours runs in forked children
 * (once before and twice after Delatin, to see the machine's drift; the
 * best of three counts), so its peak RSS (wait4 ru_maxrss) is its own: the
 * grid (16 MiB, the parent's, shared) plus the triangulation.
 * Then the whole DEM -> TIN stage (trs_scene_build_tin: window, greedy
 * insertion, constrained TIN with 400 parcels, check of every cell centre
 * inside them) on the same DEM.  TRS_BENCH_QUICK=1: a 1025 x 1025 grid.
 * Timing never fails; compare ratios within one run.  GPL-2.0-or-later. */
#define _DEFAULT_SOURCE 1 /* wait4 */
#include "demsimp.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define CELL 5.0       /* metres */
#define TOL 0.5        /* metres */
#define X0 440000.0    /* UTM 38N */
#define Y0 3590000.0
#define DELATIN_JS "build/npm/node_modules/delatin/index.js"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double cpu_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static uint64_t rs = 0x243F6A8885A308D3ull;
static double urand(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (double)(rs >> 11) * (1.0 / 9007199254740992.0);
}

static float *make_grid(size_t n)
{
    float *z = malloc(n * n * sizeof *z);
    enum { NW = 24 };
    double kx[NW], ky[NW], ph[NW], amp[NW];
    rs = 0x243F6A8885A308D3ull;
    for (int k = 0; k < NW; k++) {
        double wl = 3000.0 * pow(0.78, k), a = urand() * 2 * M_PI; /* 3 km .. 10 m */
        kx[k] = 2 * M_PI / wl * cos(a);
        ky[k] = 2 * M_PI / wl * sin(a);
        ph[k] = urand() * 2 * M_PI;
        amp[k] = 0.018 * wl / (2 * M_PI) * (0.5 + urand()); /* slope ~ 1 % per octave */
    }
    for (size_t r = 0; r < n; r++)
        for (size_t c = 0; c < n; c++) {
            double x = (double)c * CELL, y = (double)r * CELL, v = 40 + 0.012 * x - 0.007 * y;
            for (int k = 0; k < NW; k++)
                v += amp[k] * sin(kx[k] * x + ky[k] * y + ph[k]);
            v += 0.02 * (urand() - 0.5); /* 2 cm sensor noise */
            z[r * n + c] = (float)v;
        }
    return z;
}

/* max |plane - z| over every grid point, each in (one of) its triangles,
 * recomputed here by barycentric coordinates; also checks that the
 * triangles tile the grid (total area). */
static double check_error(const float *z, size_t n, const demsimp_result *R, double *area)
{
    double worst = 0, a = 0;
    for (size_t t = 0; t < R->ntri; t++) {
        double x[3], y[3], zz[3], det;
        long x0, x1, y0, y1;
        for (int k = 0; k < 3; k++) {
            uint32_t g = R->idx[R->tri[3 * t + k]];
            x[k] = (double)(g % n);
            y[k] = (double)(g / n);
            zz[k] = z[g];
        }
        det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
        a += 0.5 * fabs(det);
        x0 = (long)fmin(x[0], fmin(x[1], x[2]));
        x1 = (long)fmax(x[0], fmax(x[1], x[2]));
        y0 = (long)fmin(y[0], fmin(y[1], y[2]));
        y1 = (long)fmax(y[0], fmax(y[1], y[2]));
        for (long py = y0; py <= y1; py++)
            for (long px = x0; px <= x1; px++) {
                double l1 = (((double)px - x[0]) * (y[2] - y[0]) - ((double)py - y[0]) * (x[2] - x[0])) / det;
                double l2 = ((x[1] - x[0]) * ((double)py - y[0]) - (y[1] - y[0]) * ((double)px - x[0])) / det;
                if (l1 < -1e-12 || l2 < -1e-12 || l1 + l2 > 1 + 1e-12)
                    continue;
                worst = fmax(worst, fabs(zz[0] + l1 * (zz[1] - zz[0]) + l2 * (zz[2] - zz[0]) - z[py * (long)n + px]));
            }
    }
    *area = a;
    return worst;
}

typedef struct figures {
    double tri, vert, err, sec, cpu, rss_mb;
} figures;

/* Ours in a forked child; the child prints its figures on a pipe. */
static int run_ours(size_t n, const float *zg, figures *f)
{
    int fd[2];
    pid_t pid;
    struct rusage ru;
    int st;
    FILE *in;
    if (pipe(fd))
        return -1;
    pid = fork();
    if (pid == 0) {
        trs_ctx *ctx;
        demsimp_result R;
        const float *z = zg; /* the parent's grid, shared copy-on-write */
        double t0, t1, c0, c1, err, area;
        close(fd[0]);
        trs_ctx_create(&ctx);
        t0 = now();
        c0 = cpu_now();
        if (demsimp_run(ctx, z, z, n, n, TOL, 0, &R) != TRS_OK)
            _exit(2);
        c1 = cpu_now();
        t1 = now();
        err = check_error(z, n, &R, &area);
        if (fabs(area - (double)(n - 1) * (double)(n - 1)) > 1e-6 * area)
            fprintf(stderr, "bench_dem: triangles cover %.0f cells of %zu\n", area, (n - 1) * (n - 1));
        dprintf(fd[1], "%zu %zu %.9g %.6f %.6f\n", R.ntri, R.npts, fmax(err, R.max_error), t1 - t0, c1 - c0);
        demsimp_result_free(&R);
        trs_ctx_destroy(ctx);
        _exit(0);
    }
    close(fd[1]);
    in = fdopen(fd[0], "r");
    if (!in || fscanf(in, "%lf %lf %lf %lf %lf", &f->tri, &f->vert, &f->err, &f->sec, &f->cpu) != 5) {
        if (in)
            fclose(in);
        wait4(pid, &st, 0, &ru);
        return -1;
    }
    fclose(in);
    wait4(pid, &st, 0, &ru);
    f->rss_mb = (double)ru.ru_maxrss / 1024.0;
    return 0;
}

static int run_delatin(size_t n, const float *z, figures *f)
{
    char path[] = "/tmp/bench_dem_XXXXXX", cmd[1024], line[256];
    struct stat sb;
    FILE *p;
    int fd, got = 0;
    if (system("command -v node >/dev/null 2>&1") != 0) {
        printf("  Delatin: node is not installed; no reference this run\n");
        return -1;
    }
    if (stat(DELATIN_JS, &sb) != 0 &&
        system("npm install --prefix build/npm delatin@0.2.0 >/dev/null 2>&1") != 0) {
        printf("  Delatin: `npm install --prefix build/npm delatin@0.2.0` failed (offline?); no reference\n");
        return -1;
    }
    fd = mkstemp(path);
    if (fd < 0)
        return -1;
    if (write(fd, z, n * n * sizeof *z) != (ssize_t)(n * n * sizeof *z)) {
        close(fd);
        unlink(path);
        return -1;
    }
    close(fd);
    snprintf(cmd, sizeof cmd, "node tests/bench/delatin_run.mjs %s %s %zu %zu %g", DELATIN_JS, path, n, n, TOL);
    p = popen(cmd, "r");
    if (p) {
        while (fgets(line, sizeof line, p)) {
            got += sscanf(line, "triangles %lf", &f->tri) == 1;
            got += sscanf(line, "vertices %lf", &f->vert) == 1;
            got += sscanf(line, "max_error %lf", &f->err) == 1;
            got += sscanf(line, "seconds %lf", &f->sec) == 1;
            got += sscanf(line, "rss_mb %lf", &f->rss_mb) == 1;
            got += sscanf(line, "cpu_seconds %lf", &f->cpu) == 1;
        }
        pclose(p);
    }
    unlink(path);
    if (got != 6) {
        printf("  Delatin: the node run gave no figures\n");
        return -1;
    }
    return 0;
}

static void put_u32(unsigned char *p, uint32_t v) { memcpy(p, &v, 4); }

/* The whole stage: 20 x 20 square parcels over the middle of the tile. */
static void run_stage(size_t n, const float *z)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    enum { G = 20 };
    unsigned char *wkb[G * G];
    size_t sz[G * G];
    int64_t fid[G * G];
    double area[G * G];
    const char *veg[1] = {"corn"};
    double side = (double)(n - 1) * CELL * 0.8 / G, gt[6];
    double ox = X0 + (double)(n - 1) * CELL * 0.1, oy = Y0 + (double)(n - 1) * CELL * 0.1;
    trs_tin_opts o;
    trs_tin_view v;
    double t0, t1;
    for (int j = 0; j < G; j++)
        for (int i = 0; i < G; i++) {
            int k = j * G + i;
            double pts[10] = {ox + i * side, oy + j * side, ox + (i + 1) * side, oy + j * side,
                              ox + (i + 1) * side, oy + (j + 1) * side, ox + i * side, oy + (j + 1) * side,
                              ox + i * side, oy + j * side};
            unsigned char *w = malloc(1 + 4 + 4 + 4 + 5 * 16);
            w[0] = 1;
            put_u32(w + 1, 3);
            put_u32(w + 5, 1);
            put_u32(w + 9, 5);
            memcpy(w + 13, pts, sizeof pts);
            wkb[k] = w;
            sz[k] = 13 + sizeof pts;
            fid[k] = k + 1;
            area[k] = 1;
        }
    /* north-up grid whose top-left corner is (X0, Y0 + extent) */
    gt[0] = X0 - 0.5 * CELL;
    gt[1] = CELL;
    gt[2] = 0;
    gt[3] = Y0 + (double)(n - 1) * CELL + 0.5 * CELL;
    gt[4] = 0;
    gt[5] = -CELL;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    if (trs_scene_create(ctx, NULL, &s) ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", G * G, (const unsigned char *const *)wkb, sz, fid, 1,
                                  veg, area, sizeof(double)) ||
        trs_scene_add_dem(ctx, s, "EPSG:32638", n, n, z, n * sizeof(float), gt, -9999, 0)) {
        printf("  stage: %s\n", trs_ctx_errmsg(ctx));
        goto out;
    }
    trs_tin_opts_init(&o);
    o.dem_tolerance = TOL;
    t0 = now();
    if (trs_scene_build_tin(ctx, s, &o, NULL, NULL) || trs_scene_get_tin(ctx, s, &v)) {
        printf("  stage: %s\n", trs_ctx_errmsg(ctx));
        goto out;
    }
    t1 = now();
    {
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        printf("  stage trs_scene_build_tin (DEM %zux%zu, 400 parcels, tolerance %.2g m, 1 thread): %zu vertices, "
               "%zu triangles, %.3f s wall; peak RSS of this process (grid, scene's DEM copy, TIN) %.0f MiB\n",
               n, n, TOL, v.vertices, v.triangles, t1 - t0, (double)ru.ru_maxrss / 1024.0);
    }
out:
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    for (int k = 0; k < G * G; k++)
        free(wkb[k]);
}

int main(void)
{
    size_t n = getenv("TRS_BENCH_QUICK") ? 1025 : 2049;
    figures a, b, d;
    int have_d, k;
    float *z = make_grid(n);
    printf("bench_dem: greedy-insertion DEM triangulation, %zux%zu grid of %.0f m cells, max error %.2g m\n", n, n,
           CELL, TOL);
    if (run_ours(n, z, &a)) {
        printf("  ours: failed\n");
        free(z);
        return 1;
    }
    printf("  ours     %8.0f triangles %8.0f vertices  max error %.6f m  %.3f s wall %.3f s CPU  peak RSS %.0f MiB\n",
           a.tri, a.vert, a.err, a.sec, a.cpu, a.rss_mb);
    have_d = run_delatin(n, z, &d) == 0;
    if (have_d)
        printf("  Delatin  %8.0f triangles %8.0f vertices  max error %.6f m  %.3f s wall %.3f s CPU  RSS %.0f MiB (node)\n",
               d.tri, d.vert, d.err, d.sec, d.cpu, d.rss_mb);
    for (k = 0; k < 2; k++)
        if (run_ours(n, z, &b) == 0) {
            printf("  ours     %8.0f triangles %8.0f vertices  max error %.6f m  %.3f s wall %.3f s CPU  peak RSS %.0f "
                   "MiB (again)\n",
                   b.tri, b.vert, b.err, b.sec, b.cpu, b.rss_mb);
            a.sec = fmin(a.sec, b.sec);
            a.cpu = fmin(a.cpu, b.cpu);
        }
    printf("  peak RSS is the whole process: the grid (%.0f MiB) + the triangulation\n",
           (double)(n * n * sizeof(float)) / 1048576.0);
    if (have_d)
        printf("  ratios: triangles ours/Delatin %.3f (goal <= 1.1), time Delatin/ours %.2fx wall, %.2fx CPU "
               "(goal >= 4; best of ours' three runs)\n",
               a.tri / d.tri, d.sec / a.sec, d.cpu / a.cpu);
    run_stage(n, z);
    free(z);
    return 0;
}
