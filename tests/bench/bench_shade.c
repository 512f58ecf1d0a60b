/* bench_shade.c - what shading a hit costs in a whole render (shade.c's
 * shade_hits and the render cache's corner normals), old and new in the
 * same run, interleaved: 1920x1080 renders of bench_terrain's 200k-triangle
 * terrain (TRS_BENCH_SIZES=200000,2000000 for more), oblique and horizon
 * cameras, 1 and 4 spp, textured + lit with smooth normals, 1 thread:
 *   old: smooth normals through the corner indices and three vertex
 *        normals (rc_cnorm_mode 1, the read main had);
 *   new: the corners' normals beside the shading records (the default);
 * and, as a floor for the batching, the hits shaded one at a time
 * (rc_debug_scalar_shading, shade_hit: the same colours).  Prints ms per
 * render (best of TRS_BENCH_REPEAT, default 3, per variant), the ratios,
 * and whether the three images are the same bit for bit.  Timing on a
 * shared machine is noisy: compare the ratios of one run.  Never fails on
 * timing.  GPL-2.0-or-later. */
#define _GNU_SOURCE
#include "raycast.h"
#include "bench_terrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* One render's CPU seconds with the variant v (0 old, 1 new, 2 one at a
 * time) into rgba. */
static double render_variant(trs_ctx *ctx, trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                             uint8_t *rgba, int v)
{
    trs_render_buffers b;
    double c;
    memset(&b, 0, sizeof b);
    b.rgba = rgba;
    rc_cnorm_mode = v == 0 ? 1 : 0;
    rc_debug_scalar_shading = v == 2;
    c = bench_cpu_now();
    if (trs_scene_render(ctx, s, cam, o, &b, NULL, NULL, NULL) != TRS_OK) {
        fprintf(stderr, "bench_shade: %s\n", trs_ctx_errmsg(ctx));
        c = -1;
    } else {
        c = bench_cpu_now() - c;
    }
    rc_cnorm_mode = 0;
    rc_debug_scalar_shading = 0;
    return c;
}

int main(void)
{
    const char *sizes_env = getenv("TRS_BENCH_SIZES"), *rep_env = getenv("TRS_BENCH_REPEAT");
    const int W = 1920, H = 1080, rep = rep_env && atoi(rep_env) > 0 ? atoi(rep_env) : 3;
    char sizes[256];
    char *tok, *save = NULL;
    trs_ctx *ctx = NULL;
    uint8_t *img[3];
    int k;
    snprintf(sizes, sizeof sizes, "%s", sizes_env ? sizes_env : "200000");
    if (trs_ctx_create(&ctx) != TRS_OK)
        return 1;
    trs_ctx_set_threads(ctx, 1);
    for (k = 0; k < 3; k++)
        if (!(img[k] = malloc((size_t)W * H * 4))) {
            printf("bench_shade: out of memory\n");
            return 1;
        }
    printf("bench_shade: 1920x1080 renders, textured + lit, smooth normals, 1 thread, best of %d, interleaved\n", rep);
    printf("  old: normals through the corners' vertex normals; new: corners' normals beside the shading records;\n"
           "  one-at-a-time: shade_hit per hit (the batching's floor)\n");
    for (tok = strtok_r(sizes, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        size_t ntri = (size_t)atol(tok);
        double size;
        trs_camera cams[3];
        trs_scene *s = bench_terrain(ctx, ntri, &size);
        int ci, spp;
        if (!s)
            return 1;
        bench_cameras(ctx, s, size, (double)W / H, cams);
        for (ci = 1; ci <= 2; ci++)
            for (spp = 1; spp <= 4; spp += 3) {
                trs_render_opts o;
                double best[3] = {INFINITY, INFINITY, INFINITY};
                int r, v;
                trs_render_opts_init(&o);
                o.width = W, o.height = H;
                o.spp = spp;
                /* one untimed render builds the cache (BVH, records, normals) */
                if (render_variant(ctx, s, &cams[ci], &o, img[1], 1) < 0)
                    return 1;
                for (r = 0; r < rep; r++)
                    for (v = 0; v < 3; v++) {
                        double c = render_variant(ctx, s, &cams[ci], &o, img[v], v);
                        if (c < 0)
                            return 1;
                        if (c < best[v])
                            best[v] = c;
                    }
                printf("  %zu triangles, %s, %d spp: old %.1f ms, new %.1f ms, one-at-a-time %.1f ms; "
                       "old / new %.3fx, one-at-a-time / new %.3fx; images bit-identical: %s\n",
                       ntri, ci == 1 ? "oblique" : "horizon", spp, 1e3 * best[0], 1e3 * best[1], 1e3 * best[2],
                       best[0] / best[1], best[2] / best[1],
                       !memcmp(img[0], img[1], (size_t)W * H * 4) && !memcmp(img[2], img[1], (size_t)W * H * 4)
                           ? "yes"
                           : "NO");
            }
        trs_scene_destroy(s);
    }
    for (k = 0; k < 3; k++)
        free(img[k]);
    trs_ctx_destroy(ctx);
    return 0;
}
