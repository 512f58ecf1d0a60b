/* bench_scenefile.c - scene files: what `render --scene` adds to the ray
 * casting.  A terrain of TRS_BENCH_POINTS jittered elevation points
 * (default 250000: about 500k TIN triangles) under a 10 x 10 grid of
 * parcels is built (selection-free, projection mapping), saved, and loaded
 * back; the baseline, measured in the same run, is the ray casting alone on
 * the built scene (render state preparation + one 1280 x 800, 4 spp
 * render).  Prints save, load, prepare and render seconds, the scene file's
 * size, and load / ray casting; the target is load <= 10 % of the ray
 * casting + 0.2 s.  Never fails on timing.  GPL-2.0-or-later. */
#define _GNU_SOURCE
#include "support_wkb.h"
#include "terrascene.h"
#include "trs_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static const double E0 = 446000.0, N0 = 3593000.0;

static double now(void) { return trs_now_seconds(); }

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int raycast(trs_ctx *ctx, trs_scene *s, double *prep_s, double *render_s)
{
    trs_render_opts ro;
    trs_camera cam;
    trs_render_buffers b;
    double t0 = now();
    int rc;
    if ((rc = trs_scene_prepare_render(ctx, s, TRS_MAP_PROJECTION)) != TRS_OK)
        return rc;
    *prep_s = now() - t0;
    trs_render_opts_init(&ro);
    ro.method = TRS_MAP_PROJECTION;
    if ((rc = trs_camera_default(ctx, s, (double)ro.width / ro.height, &cam)) != TRS_OK)
        return rc;
    memset(&b, 0, sizeof b);
    b.rgba = malloc((size_t)ro.width * (size_t)ro.height * 4);
    if (!b.rgba)
        return TRS_ERR_NOMEM;
    t0 = now();
    rc = trs_scene_render(ctx, s, &cam, &ro, &b, NULL, NULL, NULL);
    *render_s = now() - t0;
    free(b.rgba);
    return rc;
}

int main(void)
{
    const char *env = getenv("TRS_BENCH_POINTS");
    size_t npts = env ? (size_t)strtoul(env, NULL, 10) : 250000, i;
    static const char *const veg[] = {"corn"};
    double side = 2000.0, *pts = NULL, *areas = NULL;
    unsigned seed = 7;
    trs_ctx *ctx = NULL;
    trs_scene *s = NULL, *l = NULL;
    trs_run_opts run;
    wkbbuf wb[100];
    const unsigned char *w[100];
    size_t sz[100];
    int64_t fid[100];
    char dir[] = "/tmp/trs_bench_scenefile_XXXXXX", path[300];
    double t0, save_s, load_s, p0, r0, p1, r1;
    struct stat st;
    int k, rc = 1;
    if (npts < 1000)
        npts = 1000;
    if (!mkdtemp(dir))
        return 1;
    snprintf(path, sizeof path, "%s/scene.gpkg", dir);
    memset(wb, 0, sizeof wb);
    trs_ctx_create(&ctx);
    for (k = 0; k < 100; k++) { /* 10 x 10 parcels of 180 m with 20 m lanes */
        double x0 = E0 + 100 + 180.0 * (k % 10), y0 = N0 + 100 + 180.0 * (k / 10);
        double q[8] = {x0, y0, x0 + 160, y0, x0 + 160, y0 + 160, x0, y0 + 160};
        const double *r[1] = {q};
        int n[1] = {4};
        wkb_polygon(&wb[k], 1, n, r);
        w[k] = wb[k].p;
        sz[k] = wb[k].n;
        fid[k] = k + 1;
    }
    areas = calloc(100, sizeof *areas);
    pts = malloc(npts * 3 * sizeof *pts);
    if (!areas || !pts || trs_scene_create(ctx, NULL, &s) != TRS_OK ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 100, w, sz, fid, 1, veg, areas, sizeof(double)) != TRS_OK)
        goto fail;
    for (i = 0; i < npts; i++) {
        double u, v;
        seed = seed * 1103515245u + 12345u;
        u = (double)(seed >> 8 & 0xffffff) / 16777215.0;
        seed = seed * 1103515245u + 12345u;
        v = (double)(seed >> 8 & 0xffffff) / 16777215.0;
        pts[3 * i] = E0 + side * u;
        pts[3 * i + 1] = N0 + side * v;
        pts[3 * i + 2] = 30 + 0.02 * side * u + 3 * sin(side * v / 90.0) * cos(side * u / 130.0);
    }
    if (trs_scene_add_points(ctx, s, "EPSG:32638", npts, pts, 3 * sizeof(double)) != TRS_OK)
        goto fail;
    trs_run_opts_init(&run);
    run.select = 0;
    run.methods = 1u << TRS_MAP_PROJECTION;
    run.prepare = 0;
    if (trs_scene_run(ctx, s, &run, NULL, NULL) != TRS_OK)
        goto fail;
    t0 = now();
    if (trs_scene_save(ctx, s, path, NULL) != TRS_OK)
        goto fail;
    save_s = now() - t0;
    /* interleaved, best of 3: baseline, load, ray casting on the loaded
     * scene (a shared machine is noisy; CPU seconds are steadier) */
    {
        double bl = INFINITY, bl_cpu = INFINITY, bb = INFINITY, bp = 0, br = 0, lb = INFINITY, lp = 0, lr = 0;
        trs_scene_info info;
        int rep;
        for (rep = 0; rep < 3; rep++) {
            double c0;
            trs_flatten_opts fo;
            trs_scene_destroy(l);
            l = NULL;
            trs_flatten_opts_init(&fo);
            fo.method = TRS_MAP_PROJECTION;
            if (trs_scene_flatten(ctx, s, &fo, NULL, NULL) != TRS_OK) /* drops the render state */
                goto fail;
            if (raycast(ctx, s, &p0, &r0) != TRS_OK)
                goto fail;
            if (p0 + r0 < bb) {
                bb = p0 + r0;
                bp = p0;
                br = r0;
            }
            t0 = now();
            c0 = cpu_now();
            if (trs_scene_load(ctx, path, NULL, &l) != TRS_OK)
                goto fail;
            load_s = now() - t0;
            if (load_s < bl) {
                bl = load_s;
                bl_cpu = cpu_now() - c0;
            }
            if (raycast(ctx, l, &p1, &r1) != TRS_OK)
                goto fail;
            if (p1 + r1 < lb) {
                lb = p1 + r1;
                lp = p1;
                lr = r1;
            }
        }
        trs_scene_get_info(ctx, s, &info);
        stat(path, &st);
        printf("scene file, %zu points, %zu triangles: save %.3f s (%.1f MB); load %.3f s wall, %.3f s CPU (best of "
               "3)\n", npts, info.tin_triangles, save_s, (double)st.st_size / 1e6, bl, bl_cpu);
        printf("  ray casting on the built scene: prepare %.3f s + render %.3f s = %.3f s\n", bp, br, bb);
        printf("  ray casting on the loaded scene: prepare %.3f s + render %.3f s = %.3f s\n", lp, lr, lb);
        printf("  load / ray casting: %.3f (target: load <= 0.1 x ray casting + 0.2 s: %s)\n", bl / bb,
               bl <= 0.1 * bb + 0.2 ? "met" : "NOT met");
    }
    rc = 0;
    goto done;
fail:
    fprintf(stderr, "bench_scenefile: %s\n", trs_ctx_errmsg(ctx));
done:
    unlink(path);
    rmdir(dir);
    for (k = 0; k < 100; k++)
        wkb_free(&wb[k]);
    free(pts);
    free(areas);
    trs_scene_destroy(l);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    return rc;
}
