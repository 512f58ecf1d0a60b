/* bench_embree.c - our renderer beside Intel Embree 3, in one run, on one
 * thread, at 1920x1080, on the 200k-triangle terrain and the default /
 * oblique / horizon cameras of bench_render.c:
 *   ours:   trs_scene_render, textured + lit (the defaults: smooth normals,
 *           mipmapped checker, sun 315/45), 4 spp and 1 spp;
 *   Embree: rtcIntersect1 and the widest natively supported packet call
 *           (rtcIntersect16/8/4), intersection only, no shading, over the
 *           same n x n stratified sample rays per pixel (offsets (k+0.5)/n:
 *           0.25/0.75 at 4 spp), generated in float like ours, on the same
 *           float vertices (relative to the scene origin), scene built with
 *           RTC_BUILD_QUALITY_HIGH, default scene flags.
 * Prints Mrays per CPU-second, the ratio ours / Embree single-ray per camera
 * (the target is >= 1 at 4 spp) and, as a check, the share of
 * pixels whose pixel-centre triangle is the same in both (same-tri%: exact
 * index, so a ray through a shared edge that picks the neighbour counts as
 * a difference here; tests/cli/test_embree_cli.py applies the full rule).
 *
 * Built by `make bench` with -DTRS_HAVE_EMBREE -lembree3 when
 * /usr/include/embree3/rtcore.h exists; otherwise it prints that Embree is
 * not installed and exits 0.  Environment: TRS_BENCH_TRIS=N (default
 * 200000), TRS_BENCH_REPEAT=N (best of N, default 2).  Timings on a shared
 * machine are noisy; the figures of one run are the ones to compare.
 * Never fails on timing.  GPL-2.0-or-later. */
#define _GNU_SOURCE
#include <stdio.h>

#ifndef TRS_HAVE_EMBREE
int main(void)
{
    printf("bench_embree: Embree not installed (/usr/include/embree3/rtcore.h missing; "
           "apt-get install libembree-dev): no comparison\n");
    return 0;
}
#else

#include "bvh.h"
#include "raycast.h"
#include "scene.h"
#include "bench_terrain.h"

#include <embree3/rtcore.h>

#include "../tools/embree_cast.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>



/* ---- Embree side ---------------------------------------------------------- */

static void on_error(void *user, enum RTCError code, const char *str)
{
    (void)user;
    fprintf(stderr, "bench_embree: Embree error %d: %s\n", (int)code, str ? str : "");
}

/* CPU seconds of one embree_cast_all; *rays, *hit_share get its figures. */
static double embree_time(RTCScene sc, const fcam *fc, int W, int H, int n, int width, uint64_t *rays,
                          double *hit_share)
{
    double c = bench_cpu_now();
    uint64_t hits = embree_cast_all(sc, fc, W, H, n, width, rays);
    c = bench_cpu_now() - c;
    *hit_share = (double)hits / (double)*rays;
    return c;
}

/* CPU seconds of one trs_scene_render (-1 on failure); *rays gets its rays. */
static double ours_time(trs_ctx *ctx, trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                        const trs_render_buffers *b, uint64_t *rays)
{
    trs_render_stats st;
    double c = bench_cpu_now();
    if (trs_scene_render(ctx, s, cam, o, b, &st, NULL, NULL) != TRS_OK) {
        fprintf(stderr, "bench_embree: %s\n", trs_ctx_errmsg(ctx));
        return -1;
    }
    *rays = st.rays;
    return bench_cpu_now() - c;
}

/* Share of pixels whose pixel-centre ray hits the same triangle (or both
 * miss) in our tri buffer and in Embree (rays from cam_ray, in double). */
static double centre_agreement(RTCScene sc, const cam_frame *cf, const int32_t *ours, int W, int H)
{
    struct RTCIntersectContext ic;
    size_t same = 0;
    int x, y;
    rtcInitIntersectContext(&ic);
    for (y = 0; y < H; y++)
        for (x = 0; x < W; x++) {
            struct RTCRayHit rh;
            double o[3], d[3];
            int32_t t;
            cam_ray(cf, x + 0.5, y + 0.5, o, d);
            memset(&rh, 0, sizeof rh);
            rh.ray.org_x = (float)o[0];
            rh.ray.org_y = (float)o[1];
            rh.ray.org_z = (float)o[2];
            rh.ray.dir_x = (float)d[0];
            rh.ray.dir_y = (float)d[1];
            rh.ray.dir_z = (float)d[2];
            rh.ray.tfar = INFINITY;
            rh.ray.mask = 0xFFFFFFFFu;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(sc, &ic, &rh);
            t = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : (int32_t)rh.hit.primID;
            same += ours[(size_t)y * (size_t)W + (size_t)x] == t;
        }
    return (double)same / ((double)W * (double)H);
}

int main(void)
{
    static const int widths[3] = {16, 8, 4};
    static const enum RTCDeviceProperty native[3] = {RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED,
                                                     RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED,
                                                     RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED};
    const int W = 1920, H = 1080;
    size_t ntri = 200000;
    int repeat = 2, pw = 0, ci, k;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cams[3];
    trs_render_opts o;
    trs_render_buffers b;
    double size, our_build_ms, emb_build_ms, t_start = trs_now_seconds();
    RTCDevice dev;
    RTCScene sc;
    RTCGeometry g;
    struct render_cache *rc;
    float *vb;
    unsigned *ib;
    if (getenv("TRS_BENCH_TRIS") && atol(getenv("TRS_BENCH_TRIS")) > 0)
        ntri = (size_t)atol(getenv("TRS_BENCH_TRIS"));
    if (getenv("TRS_BENCH_REPEAT") && atoi(getenv("TRS_BENCH_REPEAT")) > 0)
        repeat = atoi(getenv("TRS_BENCH_REPEAT"));

    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    s = bench_terrain(ctx, ntri, &size);
    if (!s)
        return 1;
    scene_render_cache(ctx, s, 1.0, &our_build_ms);
    rc = s->rcache;
    trs_render_opts_init(&o);
    o.width = W, o.height = H;
    bench_cameras(ctx, s, size, (double)W / H, cams);

    /* Embree: one thread, the same float vertices and triangles */
    dev = rtcNewDevice("threads=1");
    if (!dev) {
        printf("bench_embree: rtcNewDevice failed (Embree error %d): no comparison\n", (int)rtcGetDeviceError(NULL));
        return 0;
    }
    rtcSetDeviceErrorFunction(dev, on_error, NULL);
    for (k = 0; k < 3; k++)
        if (rtcGetDeviceProperty(dev, native[k])) {
            pw = widths[k];
            break;
        }
    {
        double c0 = bench_cpu_now();
        sc = rtcNewScene(dev);
        g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), rc->nv);
        ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), rc->nt);
        if (!vb || !ib)
            return 1;
        memcpy(vb, rc->vtx, rc->nv * 3 * sizeof(float));
        memcpy(ib, s->tin->tri, rc->nt * 3 * sizeof(unsigned));
        rtcSetGeometryBuildQuality(g, RTC_BUILD_QUALITY_HIGH);
        rtcCommitGeometry(g);
        rtcAttachGeometry(sc, g);
        rtcReleaseGeometry(g);
        rtcSetSceneBuildQuality(sc, RTC_BUILD_QUALITY_HIGH);
        rtcCommitScene(sc);
        emb_build_ms = 1000 * (bench_cpu_now() - c0);
    }

    printf("bench_embree: %dx%d, 1 thread, %zu triangles; ours = trs_scene_render textured + lit (defaults);\n"
           "Embree %d.%d.%d = intersection only (no shading), build quality high, packets rtcIntersect%d%s;\n"
           "the same n x n sample rays per pixel; best of %d, interleaved; Mrays per CPU-second (machine shared: noisy)\n"
           "# BVH build, 1 thread: ours %.1f ms wall, Embree %.1f ms CPU\n",
           W, H, rc->nt, RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH, pw ? pw : 1,
           pw ? "" : " (no native packets: single rays only)", repeat, our_build_ms, emb_build_ms);
    printf("%-8s %4s %3s | %8s | %8s %8s | %11s %11s | %9s\n", "camera", "hit%", "spp", "ours", "E-ray1",
           pw == 16 ? "E-ray16" : pw == 8 ? "E-ray8" : "E-ray4", "ours/E-ray1", "ours/E-pkt", "same-tri%");
    memset(&b, 0, sizeof b);
    b.rgba = malloc((size_t)W * H * 4);
    for (ci = 0; ci < 3; ci++) {
        cam_frame cf;
        fcam fc;
        int spp;
        double agree;
        int32_t *tri = malloc((size_t)W * H * sizeof *tri);
        if (cam_setup(ctx, &cams[ci], s->origin, W, H, rc->hi[2], &cf) != TRS_OK) {
            fprintf(stderr, "bench_embree: %s\n", trs_ctx_errmsg(ctx));
            return 1;
        }
        for (k = 0; k < 3; k++) {
            fc.o[k] = (float)cf.pos[k];
            fc.D0[k] = cf.D0f[k];
            fc.Dx[k] = cf.Dxf[k];
            fc.Dy[k] = cf.Dyf[k];
        }
        {
            /* untimed: our pixel-centre triangle buffer against Embree */
            trs_render_buffers tb;
            trs_render_opts o1 = o;
            memset(&tb, 0, sizeof tb);
            tb.tri = tri;
            o1.spp = 1;
            trs_scene_render(ctx, s, &cams[ci], &o1, &tb, NULL, NULL, NULL);
            agree = centre_agreement(sc, &cf, tri, W, H);
        }
        for (spp = 4; spp >= 1; spp -= 3) {
            /* the three measurements interleaved, best of repeat each, so
             * that a change of load on a shared machine hits all of them */
            int n = spp == 4 ? 2 : 1, r;
            double ours, e1, ep = 0, hit = 0, t, best[3] = {INFINITY, INFINITY, INFINITY};
            uint64_t rays[3] = {0, 0, 0};
            o.spp = spp;
            for (r = 0; r < repeat; r++) {
                t = ours_time(ctx, s, &cams[ci], &o, &b, &rays[0]);
                if (t < 0)
                    return 1;
                best[0] = t < best[0] ? t : best[0];
                t = embree_time(sc, &fc, W, H, n, 1, &rays[1], &hit);
                best[1] = t < best[1] ? t : best[1];
                if (pw) {
                    t = embree_time(sc, &fc, W, H, n, pw, &rays[2], &hit);
                    best[2] = t < best[2] ? t : best[2];
                }
            }
            ours = (double)rays[0] / best[0] / 1e6;
            e1 = (double)rays[1] / best[1] / 1e6;
            if (pw)
                ep = (double)rays[2] / best[2] / 1e6;
            printf("%-8s %4.0f %3d | %8.2f | %8.2f %8.2f | %10.2fx %10.2fx | %9.3f\n",
                   ci == 0 ? "default" : ci == 1 ? "oblique" : "horizon", 100 * hit, spp, ours, e1, ep, ours / e1,
                   ep > 0 ? ours / ep : 0.0, 100 * agree);
            fflush(stdout);
        }
        free(tri);
    }
    printf("# ours/E-ray1 >= 1 at 4 spp is the issue's throughput target (\"at least Embree's single-ray "
           "rate\"); total %.1f s\n",
           trs_now_seconds() - t_start);
    rtcReleaseScene(sc);
    rtcReleaseDevice(dev);
    free(b.rgba);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    return 0;
}
#endif
