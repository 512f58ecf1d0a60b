/* bench_embree.c - our renderer beside Intel Embree 3, in one run, on one
 * thread, at 1920x1080, on the 200k-triangle terrain and the default /
 * oblique / horizon cameras of bench_render.c plus a top-down one (tilt 0,
 * the whole terrain framed):
 *   ours:   trs_scene_render, textured + lit (the defaults: smooth normals,
 *           mipmapped checker, sun 315/45), 4 spp and 1 spp;
 *   Embree: rtcIntersect1 and the widest natively supported packet call
 *           (rtcIntersect16/8/4), intersection only, no shading, over the
 *           same n x n stratified sample rays per pixel (offsets (k+0.5)/n:
 *           0.25/0.75 at 4 spp), generated in float like ours, on the same
 *           float vertices (relative to the scene origin), scene built with
 *           RTC_BUILD_QUALITY_HIGH, default scene flags.
 * Ours three ways, interleaved: the default ("ours"), the BVH's packets
 * alone ("o-bvh", rc_vis_mode 1) and the visibility pass of vis.c always
 * ("o-vis", rc_vis_mode 2), with vis/bv the ratio of the last two.
 * Also Embree at its default build quality (medium) and streams
 * (rtcIntersect1M of 8 x 8 samples), on the 200k and 2M terrains, and the
 * BVH build times (ours: the render cache; one thread, CPU) beside Embree's
 * default and high quality builds.
 * Prints Mrays per CPU-second, the ratios ours / Embree packets and streams
 * per camera (issue 19's target: >= 1.1) and, as a check, the share of
 * pixels whose pixel-centre triangle is the same in both (same-tri%: exact
 * index, so a ray through a shared edge that picks the neighbour counts as
 * a difference here; tests/cli/test_embree_cli.py applies the full rule).
 *
 * Built by `make bench` with -DTRS_HAVE_EMBREE -lembree3 when
 * /usr/include/embree3/rtcore.h exists; otherwise it prints that Embree is
 * not installed and exits 0.  Environment: TRS_BENCH_TRIS=N[,N...] (default
 * 200000,2000000), TRS_BENCH_REPEAT=N (best of N, default 2).  Timings on a shared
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

/* An Embree scene over the render cache's float vertices at @p quality;
 * *ms gets its build time (CPU ms, one thread). */
static RTCScene embree_scene(RTCDevice dev, const struct render_cache *rc, const int32_t *tri,
                             enum RTCBuildQuality quality, double *ms)
{
    double c0 = bench_cpu_now();
    RTCScene sc = rtcNewScene(dev);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), rc->nv);
    unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), rc->nt);
    if (!vb || !ib)
        return NULL;
    memcpy(vb, rc->vtx, rc->nv * 3 * sizeof(float));
    memcpy(ib, tri, rc->nt * 3 * sizeof(unsigned));
    rtcSetGeometryBuildQuality(g, quality);
    rtcCommitGeometry(g);
    rtcAttachGeometry(sc, g);
    rtcReleaseGeometry(g);
    rtcSetSceneBuildQuality(sc, quality);
    rtcCommitScene(sc);
    *ms = 1000 * (bench_cpu_now() - c0);
    return sc;
}

/* CPU seconds of casting every sample ray: single (@p width 1), packets
 * (4/8/16) or streams (@p width 0). */
static double embree_mode_time(RTCScene sc, const fcam *fc, int W, int H, int n, int width, uint64_t *rays,
                               double *hit_share)
{
    double c;
    uint64_t hits;
    if (width)
        return embree_time(sc, fc, W, H, n, width, rays, hit_share);
    c = bench_cpu_now();
    hits = embree_cast_stream(sc, fc, W, H, n, rays);
    c = bench_cpu_now() - c;
    *hit_share = (double)hits / (double)*rays;
    return c;
}

int main(void)
{
    static const int widths[3] = {16, 8, 4};
    static const char *const cam_name[4] = {"default", "oblique", "horizon", "top-down"};
    static const enum RTCDeviceProperty native[3] = {RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED,
                                                     RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED,
                                                     RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED};
    const int W = 1920, H = 1080;
    size_t sizes[8] = {200000, 2000000};
    int nsizes = 2, si;
    int repeat = 2, pw = 0, ci, k;
    double t_start = trs_now_seconds(), worst_pkt = INFINITY, worst_stream = INFINITY;
    RTCDevice dev;
    if (getenv("TRS_BENCH_TRIS") && *getenv("TRS_BENCH_TRIS")) {
        const char *p = getenv("TRS_BENCH_TRIS");
        nsizes = 0;
        while (*p && nsizes < 8) {
            char *e;
            long v = strtol(p, &e, 10);
            if (e == p)
                break;
            if (v > 0)
                sizes[nsizes++] = (size_t)v;
            p = *e == ',' ? e + 1 : e;
        }
    }
    if (getenv("TRS_BENCH_REPEAT") && atoi(getenv("TRS_BENCH_REPEAT")) > 0)
        repeat = atoi(getenv("TRS_BENCH_REPEAT"));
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
    printf("bench_embree: %dx%d, 1 thread; ours = trs_scene_render textured + lit (defaults);\n"
           "Embree %d.%d.%d = intersection only (no shading), packets rtcIntersect%d%s, streams rtcIntersect1M of\n"
           "%d rays (8 x 8 samples), at build quality medium (Embree's default, 'dflt') and high;\n"
           "the same n x n sample rays per pixel; best of %d, interleaved; Mrays per CPU-second (machine shared: noisy)\n",
           W, H, RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH, pw ? pw : 1,
           pw ? "" : " (no native packets: single rays only)", EMBREE_STREAM, repeat);
    for (si = 0; si < nsizes; si++) {
        trs_ctx *ctx = NULL;
        trs_scene *s;
        trs_camera cams[4];
        trs_render_opts o;
        trs_render_buffers b;
        struct render_cache *rc;
        RTCScene sc[2];
        double size, our_ms = INFINITY, bvh_ms = INFINITY, emb_ms[2] = {INFINITY, INFINITY};
        int q, rep;
        trs_ctx_create(&ctx);
        trs_ctx_set_threads(ctx, 1);
        s = bench_terrain(ctx, sizes[si], &size);
        if (!s)
            return 1;
        for (rep = 0; rep < 2; rep++) {
            /* our render cache (BVH, normals), one thread, CPU time */
            double c0 = bench_cpu_now(), ms;
            render_cache_destroy(s->rcache);
            s->rcache = NULL;
            scene_render_cache(ctx, s, 1.0, &ms);
            ms = 1000 * (bench_cpu_now() - c0);
            our_ms = ms < our_ms ? ms : our_ms;
        }
        rc = s->rcache;
        for (rep = 0; rep < 2; rep++) {
            /* the BVH alone over the same float vertices (what Embree builds) */
            double c0 = bench_cpu_now(), ms;
            bvh *bb = NULL;
            if (bvh_build(ctx, rc->vtx, rc->nv, s->tin->tri, rc->nt, 1, &bb) != TRS_OK)
                return 1;
            ms = 1000 * (bench_cpu_now() - c0);
            bvh_destroy(bb);
            bvh_ms = ms < bvh_ms ? ms : bvh_ms;
        }
        for (q = 0; q < 2; q++)
            for (rep = 0; rep < 2; rep++) {
                double ms;
                RTCScene t = embree_scene(dev, rc, s->tin->tri, q ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM,
                                          &ms);
                if (!t)
                    return 1;
                emb_ms[q] = ms < emb_ms[q] ? ms : emb_ms[q];
                if (rep == 0)
                    sc[q] = t;
                else
                    rtcReleaseScene(t);
            }
        trs_render_opts_init(&o);
        o.width = W, o.height = H;
        bench_cameras(ctx, s, size, (double)W / H, cams);
        /* the fourth view: straight down on the whole terrain */
        if (trs_camera_frame(ctx, s, (double)W / H, 200, 0, &cams[3]) != TRS_OK) {
            fprintf(stderr, "bench_embree: %s\n", trs_ctx_errmsg(ctx));
            return 1;
        }
        printf("# %zu triangles: build, 1 thread, CPU, best of 2: ours BVH %.1f ms (%.3f s/M; render cache with "
               "normals %.1f ms), Embree dflt %.1f ms (%.3f s/M), high %.1f ms (%.3f s/M); ours BVH / Embree dflt "
               "%.2f (target <= 1)\n",
               rc->nt, bvh_ms, bvh_ms / 1e3 / (rc->nt / 1e6), our_ms, emb_ms[0], emb_ms[0] / 1e3 / (rc->nt / 1e6),
               emb_ms[1], emb_ms[1] / 1e3 / (rc->nt / 1e6), bvh_ms / emb_ms[0]);
        printf("%-9s %-8s %4s %3s | %6s %6s %6s %6s | %6s %6s %6s | %6s %6s | %8s %8s %8s %8s | %8s\n", "tris",
               "camera", "hit%", "spp", "ours", "o-bvh", "o-vis", "vis/bv", "E1-hi", "Epk-hi", "Est-hi", "Epk-df", "Est-df", "/Epk-hi", "/Est-hi", "/Epk-df",
               "/Est-df", "same-tri%");
        memset(&b, 0, sizeof b);
        b.rgba = malloc((size_t)W * H * 4);
        for (ci = 0; ci < 4; ci++) {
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
                agree = centre_agreement(sc[1], &cf, tri, W, H);
            }
            for (spp = 4; spp >= 1; spp -= 3) {
                /* the six measurements interleaved, best of repeat each, so
                 * that a change of load on a shared machine hits all of them:
                 * 0 ours, 1 E single (high), 2/3 E packets / streams (high),
                 * 4/5 E packets / streams (default) */
                int n = spp == 4 ? 2 : 1, r, m;
                double hit = 0, t, best[8], mr[8];
                uint64_t rays[8] = {0, 0, 0, 0, 0, 0, 0, 0};
                for (m = 0; m < 8; m++)
                    best[m] = INFINITY, mr[m] = 0;
                o.spp = spp;
                for (r = 0; r < repeat; r++) {
                    t = ours_time(ctx, s, &cams[ci], &o, &b, &rays[0]);
                    if (t < 0)
                        return 1;
                    best[0] = t < best[0] ? t : best[0];
                    /* 6 / 7: ours through the BVH alone (rc_vis_mode 1)
                     * and through the visibility pass always (2): the
                     * default takes the second where it is the faster */
                    for (m = 6; m < 8; m++) {
                        rc_vis_mode = m == 6 ? 1 : 2;
                        t = ours_time(ctx, s, &cams[ci], &o, &b, &rays[m]);
                        rc_vis_mode = 0;
                        if (t < 0)
                            return 1;
                        best[m] = t < best[m] ? t : best[m];
                    }
                    for (m = 1; m < 6; m++) {
                        int width = m == 1 ? 1 : (m == 2 || m == 4) ? pw : 0;
                        if (m != 1 && m % 2 == 0 && !pw)
                            continue;
                        t = embree_mode_time(sc[m <= 3 ? 1 : 0], &fc, W, H, n, width, &rays[m], &hit);
                        best[m] = t < best[m] ? t : best[m];
                    }
                }
                for (m = 0; m < 8; m++)
                    mr[m] = rays[m] ? (double)rays[m] / best[m] / 1e6 : 0;
                for (m = 2; m < 6; m++)
                    if (mr[m] > 0) {
                        double ratio = mr[0] / mr[m];
                        if (m % 2 == 0)
                            worst_pkt = ratio < worst_pkt ? ratio : worst_pkt;
                        else
                            worst_stream = ratio < worst_stream ? ratio : worst_stream;
                    }
                printf("%-9zu %-8s %4.0f %3d | %6.2f %6.2f %6.2f %5.2fx | %6.2f %6.2f %6.2f | %6.2f %6.2f | %7.2fx "
                       "%7.2fx %7.2fx %7.2fx | %8.3f\n",
                       rc->nt, cam_name[ci], 100 * hit, spp, mr[0], mr[6],
                       mr[7], mr[6] > 0 ? mr[7] / mr[6] : 0.0, mr[1],
                       mr[2], mr[3], mr[4], mr[5], mr[2] > 0 ? mr[0] / mr[2] : 0.0, mr[0] / mr[3],
                       mr[4] > 0 ? mr[0] / mr[4] : 0.0, mr[0] / mr[5], 100 * agree);
                fflush(stdout);
            }
            free(tri);
        }
        rtcReleaseScene(sc[0]);
        rtcReleaseScene(sc[1]);
        free(b.rgba);
        trs_scene_destroy(s);
        trs_ctx_destroy(ctx);
    }
    printf("# ours / Embree, worst over sizes, cameras, spp and build qualities: packets %.2fx, streams %.2fx "
           "(issue 19's target: >= 1.1x both, shading included on our side only); total %.1f s\n",
           worst_pkt, worst_stream, trs_now_seconds() - t_start);
    rtcReleaseDevice(dev);
    return 0;
}
#endif
