/* bench_vis.c - wall time of the renderer's two primary-visibility paths at
 * 1 and 2 threads (users render on 2 by default): the BVH's packets
 * (rc_vis_mode 1), the visibility pass by rasterisation (rc_vis_mode 2) and
 * the default choice (rc_vis_mode 0), interleaved (one round renders each
 * path once, best of TRS_BENCH_REPEAT rounds, default 3), 1920x1080,
 * textured + lit, on the 200k and 2M-triangle terrains (TRS_BENCH_SIZES),
 * three cameras, 1 and 4 spp.  Also the visibility plan alone (the part
 * before the bands are drawn).  "def/best" is the default path's wall time
 * over the faster path's: above 1 means the default chose the slower one.
 * "bands_ms": the plan's bands rasterised alone, one after the other into
 * one band buffer (1 thread, best of the rounds: vis_band_raster's share).
 * TRS_BENCH_DUMP=DIR: each case's image of the visibility pass written there
 * as raw RGBA (to cmp two builds' images).  TRS_BENCH_PLAN=N: the plan alone, best of N (no renders).
 * TRS_BENCH_THREADS=2 / TRS_BENCH_SPP=4 / TRS_BENCH_CAMERA=2: only that
 * thread count / spp / camera (0 default, 1 oblique, 2 horizon).
 * Never fails on timing.  GPL-2.0-or-later. */
#define _GNU_SOURCE
#include "raycast.h"
#include "scene.h"
#include "vis.h"
#include "bench_terrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static double render_wall(trs_ctx *ctx, trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                          trs_render_buffers *b, double *cpu)
{
    trs_render_stats st;
    double c0 = bench_cpu_now(), w0 = trs_now_seconds();
    if (trs_scene_render(ctx, s, cam, o, b, &st, NULL, NULL) != TRS_OK) {
        fprintf(stderr, "bench_vis: %s\n", trs_ctx_errmsg(ctx));
        return -1;
    }
    *cpu = bench_cpu_now() - c0;
    return trs_now_seconds() - w0;
}

int main(void)
{
    size_t sizes[8] = {200000, 2000000};
    int nsizes = 2, repeat = 3, si;
    const char *env = getenv("TRS_BENCH_SIZES");
    trs_ctx *ctx = NULL;
    const int W = 1920, H = 1080;
    trs_render_buffers b;
    if (env) {
        char *e = (char *)env;
        nsizes = 0;
        while (*e && nsizes < 8) {
            sizes[nsizes++] = (size_t)strtoull(e, &e, 10);
            if (*e == ',')
                e++;
            else
                break;
        }
    }
    if (getenv("TRS_BENCH_REPEAT") && atoi(getenv("TRS_BENCH_REPEAT")) > 0)
        repeat = atoi(getenv("TRS_BENCH_REPEAT"));
    trs_ctx_create(&ctx);
    memset(&b, 0, sizeof b);
    b.rgba = malloc((size_t)W * H * 4);
    printf("bench_vis: %dx%d textured + lit, wall ms, best of %d interleaved rounds\n", W, H, repeat);
    printf("%-8s %-8s %3s %3s %9s %9s %9s %9s %8s %9s\n", "tris", "camera", "spp", "thr", "bvh_ms", "vis_ms",
           "def_ms", "plan_ms", "def/best", "bands_ms");
    for (si = 0; si < nsizes; si++) {
        double size, build_ms;
        trs_scene *s = bench_terrain(ctx, sizes[si], &size);
        trs_camera cams[3];
        trs_render_opts o;
        int ci, spp, thr;
        if (!s)
            return 1;
        trs_render_opts_init(&o);
        o.width = W, o.height = H;
        scene_render_prepare(ctx, s, 1.0, &o, &build_ms);
        bench_cameras(ctx, s, size, (double)W / H, cams);
        for (ci = 0; ci < 3; ci++)
            for (spp = 1; spp <= 4; spp += 3)
                for (thr = 1; thr <= 2; thr++) {
                    double best[3] = {INFINITY, INFINITY, INFINITY}, plan = INFINITY, bands = INFINITY, cpu;
                    vis_scratch sc; /* kept between plans, as the render cache's */
                    int rep, m;
                    memset(&sc, 0, sizeof sc);
                    if ((getenv("TRS_BENCH_THREADS") && atoi(getenv("TRS_BENCH_THREADS")) != thr) ||
                        (getenv("TRS_BENCH_SPP") && atoi(getenv("TRS_BENCH_SPP")) != spp) ||
                        (getenv("TRS_BENCH_CAMERA") && atoi(getenv("TRS_BENCH_CAMERA")) != ci))
                        continue;
                    trs_ctx_set_threads(ctx, thr);
                    o.spp = spp;
                    const int plan_only = getenv("TRS_BENCH_PLAN") && atoi(getenv("TRS_BENCH_PLAN")) > 0;
                    for (rep = 0; rep < (plan_only ? atoi(getenv("TRS_BENCH_PLAN")) : repeat); rep++) {
                        for (m = 0; m < (plan_only ? 0 : 3); m++) {
                            double w;
                            rc_vis_mode = m == 0 ? 1 : m == 1 ? 2 : 0;
                            w = render_wall(ctx, s, &cams[ci], &o, &b, &cpu);
                            if (w < 0)
                                return 1;
                            if (w < best[m])
                                best[m] = w;
                            if (m == 1 && rep == 0 && getenv("TRS_BENCH_DUMP")) {
                                char path[512];
                                FILE *f;
                                snprintf(path, sizeof path, "%s/vis_%zu_%d_%d_%d.rgba", getenv("TRS_BENCH_DUMP"),
                                         s->tin->nt, ci, spp, thr);
                                f = fopen(path, "wb");
                                if (f) {
                                    fwrite(b.rgba, 4, (size_t)W * H, f);
                                    fclose(f);
                                }
                            }
                        }
                        rc_vis_mode = 0;
                        {
                            /* the plan alone (sample offsets at the strata centres),
                             * its memory kept from the previous round */
                            cam_frame cf;
                            vis_plan *v = NULL;
                            const struct render_cache *rc = s->rcache;
                            int n = spp == 4 ? 2 : 1;
                            const float off1[4] = {0.5f}, off2[4] = {0.25f, 0.75f};
                            double w0 = trs_now_seconds();
                            if (cam_setup(ctx, &cams[ci], s->origin, W, H, rc->hi[2], &cf) == TRS_OK &&
                                vis_plan_build(ctx, rc, s->tin->tri, &cf, W, H, 1, n, n == 1 ? off1 : off2, n == 1 ? 8 : 4,
                                               thr, &sc, &v) == TRS_OK) {
                                double w = trs_now_seconds() - w0;
                                vis_band bd;
                                if (v && w < plan)
                                    plan = w;
                                if (v && vis_band_alloc(v, &bd) == TRS_OK) {
                                    int band;
                                    w0 = trs_now_seconds();
                                    for (band = 0; band < v->nband; band++)
                                        vis_band_raster(v, band, &bd);
                                    w = trs_now_seconds() - w0;
                                    if (w < bands)
                                        bands = w;
                                    vis_band_free(&bd);
                                }
                            }
                            vis_plan_destroy(v);
                        }
                    }
                    vis_scratch_free(&sc);
                    printf("%-8zu %-8s %3d %3d %9.1f %9.1f %9.1f %9.1f %8.2f %9.1f\n", s->tin->nt,
                           ci == 0 ? "default" : ci == 1 ? "oblique" : "horizon", spp, thr, 1000 * best[0],
                           1000 * best[1], 1000 * best[2], isfinite(plan) ? 1000 * plan : -1.0,
                           best[2] / (best[0] < best[1] ? best[0] : best[1]), isfinite(bands) ? 1000 * bands : -1.0);
                    fflush(stdout);
                }
        trs_scene_destroy(s);
    }
    free(b.rgba);
    trs_ctx_destroy(ctx);
    return 0;
}
