/* bench_render.c - renderer throughput: Mrays per CPU-second and per
 * wall-second at 1920x1080, 1 and 4 spp, 1 and 2 threads, on 20k, 200k and
 * 2M-triangle terrains, the default (whole scene), a frame-filling oblique
 * and a horizon camera, textured and lit; BVH
 * build time; the 960x540 preview; and the ratio to a brute-force baseline
 * (every triangle tested per ray) measured in the same run on a few rays.
 *
 * Environment: TRS_BENCH_SIZES=20000,200000 (triangle counts), TRS_BENCH_REPEAT=N
 * (best of N, default 2).  Timings on a shared machine are noisy: compare
 * the per-CPU-second figures.  Never fails on timing.  GPL-2.0-or-later. */
#define _GNU_SOURCE
#include "bvh.h"
#include "raycast.h"
#include "scene.h"
#include "bench_terrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>



typedef struct result {
    double wall_s, cpu_s;
    uint64_t rays;
    double coverage; /* share of pixels showing terrain */
} result;

static int render_once(trs_ctx *ctx, trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                       trs_render_buffers *b, int repeat, result *res)
{
    int r;
    res->wall_s = res->cpu_s = INFINITY;
    for (r = 0; r < repeat; r++) {
        trs_render_stats st;
        double c0 = bench_cpu_now(), w0 = trs_now_seconds(), c, w;
        if (trs_scene_render(ctx, s, cam, o, b, &st, NULL, NULL) != TRS_OK) {
            fprintf(stderr, "bench_render: %s\n", trs_ctx_errmsg(ctx));
            return -1;
        }
        w = trs_now_seconds() - w0;
        c = bench_cpu_now() - c0;
        if (w < res->wall_s) {
            res->wall_s = w;
            res->cpu_s = c;
        }
        res->rays = st.rays;
    }
    if (b->rgba) {
        size_t i, n = (size_t)o->width * (size_t)o->height, c = 0;
        for (i = 0; i < n; i++)
            c += b->rgba[4 * i + 3] != 0;
        res->coverage = (double)c / (double)n;
    }
    return 0;
}

/* Brute force: every triangle per ray (the same watertight test). */
static double brute_rays_per_s(const struct render_cache *rc, const int32_t *tris, const cam_frame *cf,
                               int W, int H, int nrays)
{
    double t0 = bench_cpu_now();
    int k, hits = 0;
    size_t i;
    for (k = 0; k < nrays; k++) {
        double o[3], d[3];
        float of[3], df[3];
        bvh_ray r;
        bvh_hit h, best;
        int c;
        cam_ray(cf, (k * 7919 % W) + 0.5, (k * 104729 % H) + 0.5, o, d);
        for (c = 0; c < 3; c++) {
            of[c] = (float)o[c];
            df[c] = (float)d[c];
        }
        bvh_ray_setup(&r, of, df);
        best.t = INFINITY;
        best.tri = -1;
        for (i = 0; i < rc->nt; i++)
            if (bvh_tri_intersect(&r, rc->vtx + 3 * tris[3 * i], rc->vtx + 3 * tris[3 * i + 1],
                                  rc->vtx + 3 * tris[3 * i + 2], 0, best.t, &h))
                best = h;
        hits += best.tri >= 0 || h.tri >= 0;
    }
    (void)hits;
    return nrays / (bench_cpu_now() - t0);
}

int main(void)
{
    size_t sizes[8] = {20000, 200000, 2000000};
    int nsizes = 3, repeat = 2, si;
    const char *env = getenv("TRS_BENCH_SIZES");
    trs_ctx *ctx = NULL;
    const int W = 1920, H = 1080;
    trs_render_buffers b;
    double brute_rps = 0, t_start = trs_now_seconds();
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
    if (getenv("TRS_BENCH_REPEAT"))
        repeat = atoi(getenv("TRS_BENCH_REPEAT")) > 0 ? atoi(getenv("TRS_BENCH_REPEAT")) : 1;
    trs_ctx_create(&ctx);
    memset(&b, 0, sizeof b);
    b.rgba = malloc((size_t)W * H * 4);
    printf("bench_render: %dx%d, textured + lit (smooth normals, mipmapped checker, sun 315/45),\n"
           "best of %d; machine shared: per-CPU-second figures are the ones to compare\n",
           W, H, repeat);
    printf("%-9s %-8s %4s %3s %3s %9s %9s %11s %11s %9s\n", "tris", "camera", "hit%", "spp", "thr", "wall_ms",
           "cpu_ms", "Mray/cpu-s", "Mray/wall-s", "vs brute");
    for (si = 0; si < nsizes; si++) {
        double size, build_ms;
        trs_scene *s = bench_terrain(ctx, sizes[si], &size);
        trs_camera cams[3];
        trs_render_opts o;
        int ci, spp, thr;
        result r4[3]; /* 4 spp, 2 threads, per camera */
        if (!s)
            return 1;
        trs_ctx_set_threads(ctx, 2);
        trs_render_opts_init(&o);
        o.width = W, o.height = H;
        {
            /* the render cache (vertices, normals, BVH), best of 3 builds
             * (the first one also pays for page faults and cold caches) */
            double best_w = INFINITY, best_c = INFINITY, first_w = 0;
            int rep;
            for (rep = 0; rep < 3; rep++) {
                double c0 = bench_cpu_now(), w0 = trs_now_seconds(), w;
                render_cache_destroy(s->rcache);
                s->rcache = NULL;
                scene_render_cache(ctx, s, 1.0, &build_ms);
                w = trs_now_seconds() - w0;
                if (rep == 0)
                    first_w = w;
                if (w < best_w) {
                    best_w = w;
                    best_c = bench_cpu_now() - c0;
                }
            }
            printf("# %zu triangles: BVH build (render cache) %.1f ms wall (%.1f ms CPU), %.3f s per million "
                   "triangles, 2 threads, best of 3 (first %.3f s/M); %zu nodes, %zu leaf blocks\n",
                   s->tin->nt, 1000 * best_w, 1000 * best_c, best_w / (s->tin->nt / 1e6), first_w / (s->tin->nt / 1e6),
                   s->rcache->bvh->nnodes, s->rcache->bvh->nblocks);
        }
        {
            /* shading records, mipmaps, procedural textures: built by the
             * first render of a mapping, kept out of the timed renders */
            double w0 = trs_now_seconds();
            scene_render_prepare(ctx, s, 1.0, &o, &build_ms);
            printf("#   shading records + textures (first render only): %.1f ms wall\n",
                   1000 * (trs_now_seconds() - w0));
        }
        bench_cameras(ctx, s, size, (double)W / H, cams);
        if (si == 0) {
            cam_frame cf;
            cam_setup(ctx, &cams[0], s->origin, W, H, s->rcache->hi[2], &cf);
            brute_rps = brute_rays_per_s(s->rcache, s->tin->tri, &cf, W, H, 300);
            printf("# brute force baseline: %.4f Mrays per CPU-second on %zu triangles (300 rays),\n"
                   "#   scaled by triangle count for the other sizes\n",
                   brute_rps / 1e6, s->tin->nt);
        }
        for (ci = 0; ci < 3; ci++)
            for (spp = 1; spp <= 4; spp += 3)
                for (thr = 1; thr <= 2; thr++) {
                    result r;
                    double mcpu, mwall, brute_here;
                    trs_ctx_set_threads(ctx, thr);
                    o.spp = spp;
                    if (render_once(ctx, s, &cams[ci], &o, &b, repeat, &r))
                        return 1;
                    if (spp == 4 && thr == 2)
                        r4[ci] = r;
                    mcpu = r.rays / r.cpu_s / 1e6;
                    mwall = r.rays / r.wall_s / 1e6;
                    brute_here = brute_rps * (double)sizes[0] / (double)s->tin->nt;
                    printf("%-9zu %-8s %4.0f %3d %3d %9.1f %9.1f %11.2f %11.2f %8.0fx\n", s->tin->nt,
                           ci == 0 ? "default" : ci == 1 ? "oblique" : "horizon", 100 * r.coverage, spp, thr,
                           1000 * r.wall_s, 1000 * r.cpu_s, mcpu, mwall, mcpu * 1e6 / brute_here);
                    fflush(stdout);
                }
        if (s->tin->nt >= 150000 && s->tin->nt <= 300000) {
            result r;
            trs_render_opts p = o;
            trs_ctx_set_threads(ctx, 2);
            p.width = 960 * 2, p.height = 540 * 2; /* preview: half of this, 1 spp */
            p.preview = 1;
            for (ci = 0; ci < 2; ci++) {
                /* the preview beside a plain 960x540 1-spp render of the
                 * same rays (issue 19 item 4), and that render without
                 * shadows (the preview casts none), interleaved */
                trs_render_opts h = o, hn;
                result rh, rn;
                int rep;
                h.width = 960, h.height = 540, h.spp = 1;
                hn = h;
                hn.shadows = 0;
                memset(&rh, 0, sizeof rh);
                r = rn = rh;
                r.cpu_s = rh.cpu_s = rn.cpu_s = INFINITY;
                for (rep = 0; rep < (repeat < 3 ? 3 : repeat); rep++) {
                    result t;
                    render_once(ctx, s, &cams[ci], &p, &b, 1, &t);
                    if (t.cpu_s < r.cpu_s)
                        r = t;
                    render_once(ctx, s, &cams[ci], &h, &b, 1, &t);
                    if (t.cpu_s < rh.cpu_s)
                        rh = t;
                    render_once(ctx, s, &cams[ci], &hn, &b, 1, &t);
                    if (t.cpu_s < rn.cpu_s)
                        rn = t;
                }
                printf("# preview 960x540 1 spp (no shadows), %zu tris, 2 threads, %s camera: %.1f ms wall, "
                       "%.1f ms CPU (target < 40 ms on 2 cores)\n",
                       s->tin->nt, ci ? "oblique" : "default", 1000 * r.wall_s, 1000 * r.cpu_s);
                printf("#   plain 960x540 1 spp: %.1f ms CPU (%.2fx the preview); without shadows %.1f ms CPU "
                       "(%.2fx: the rest is the texture filter, one probe per sample in the preview, anisotropic otherwise)\n",
                       1000 * rh.cpu_s, rh.cpu_s / r.cpu_s, 1000 * rn.cpu_s, rn.cpu_s / r.cpu_s);
            }
        }
        if (s->tin->nt >= 1500000)
            for (ci = 0; ci < 2; ci++)
                printf("# 1920x1080 4 spp, %zu tris, 2 threads, %s camera: %.2f s wall, %.2f s CPU (target < 1.5 s "
                       "on 2 cores)\n",
                       s->tin->nt, ci ? "oblique" : "default", r4[ci].wall_s, r4[ci].cpu_s);
        trs_scene_destroy(s);
    }
    printf("# total %.1f s\n", trs_now_seconds() - t_start);
    free(b.rgba);
    trs_ctx_destroy(ctx);
    return 0;
}
