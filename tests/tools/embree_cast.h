/* embree_cast.h - the Embree side of the renderer comparison, shared by
 * tests/tools/embree_ref.c and tests/bench/bench_embree.c: float pinhole
 * ray generation and the timed loop that casts every sample ray of an image
 * with rtcIntersect1 or 4/8/16-wide packets.  Header-only (static
 * functions); include after <embree3/rtcore.h>.  GPL-2.0-or-later. */
#ifndef TRS_EMBREE_CAST_H
#define TRS_EMBREE_CAST_H

#include <math.h>
#include <stdint.h>

/* Float ray generation for the timed loops: the affine film-to-direction
 * map in float, normalised in float (what a renderer does per ray). */
typedef struct fcam {
    float o[3], D0[3], Dx[3], Dy[3];
} fcam;

/* A single ray from o along d, t in [0, inf), no hit yet. */
static inline void embree_ray1(struct RTCRayHit *rh, const float o[3], const float d[3])
{
    rh->ray.org_x = o[0], rh->ray.org_y = o[1], rh->ray.org_z = o[2];
    rh->ray.dir_x = d[0], rh->ray.dir_y = d[1], rh->ray.dir_z = d[2];
    rh->ray.tnear = 0.0f;
    rh->ray.tfar = INFINITY;
    rh->ray.time = 0.0f;
    rh->ray.mask = 0xFFFFFFFFu;
    rh->ray.id = 0;
    rh->ray.flags = 0;
    rh->hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh->hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

static inline void fcam_dir(const fcam *fc, float fx, float fy, float d[3])
{
    float il;
    d[0] = fc->D0[0] + fx * fc->Dx[0] + fy * fc->Dy[0];
    d[1] = fc->D0[1] + fx * fc->Dx[1] + fy * fc->Dy[1];
    d[2] = fc->D0[2] + fx * fc->Dx[2] + fy * fc->Dy[2];
    il = 1.0f / sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    d[0] *= il;
    d[1] *= il;
    d[2] *= il;
}

/* Packet block shape (in samples) per width. */
static void block_shape(int width, int *bw, int *bh)
{
    *bw = width >= 4 ? 4 : width == 1 ? 1 : 2;
    *bh = width / *bw;
    if (*bh < 1)
        *bh = 1;
}

/* Cast every sample ray (n x n per pixel at offsets (k + 0.5) / n): single
 * rays (@p width 1, rtcIntersect1) pixel by pixel, each pixel's samples in
 * turn; packets of @p width in 4x4 / 4x2 / 2x2 blocks of the sample grid.
 * Returns the number of hits; *nrays gets the rays cast. */
static uint64_t embree_cast_all(RTCScene sc, const fcam *fc, int W, int H, int n, int width, uint64_t *nrays)
{
    int gw = W * n, gh = H * n, bw, bh, bx, by;
    uint64_t hits = 0, rays = 0;
    float inv_n = 1.0f / (float)n;
    struct RTCIntersectContext ic;
    rtcInitIntersectContext(&ic);
    if (width > 1)
        ic.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    block_shape(width, &bw, &bh);
    if (width == 1)
        bw = bh = n; /* single rays: pixel by pixel, its n x n samples in turn */
    for (by = 0; by < gh; by += bh)
        for (bx = 0; bx < gw; bx += bw) {
            if (width == 1) {
                int sx, sy;
                for (sy = by; sy < by + bh; sy++)
                    for (sx = bx; sx < bx + bw; sx++) {
                        struct RTCRayHit rh;
                        float d[3];
                        fcam_dir(fc, ((float)sx + 0.5f) * inv_n, ((float)sy + 0.5f) * inv_n, d);
                        embree_ray1(&rh, fc->o, d);
                        rtcIntersect1(sc, &ic, &rh);
                        hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
                        rays++;
                    }
            } else {
                /* one union serves the three packet layouts */
                union {
                    struct RTCRayHit16 h16;
                    struct RTCRayHit8 h8;
                    struct RTCRayHit4 h4;
                } pk __attribute__((aligned(64)));
                struct RTCRayHit16 *p16 = &pk.h16;
                struct RTCRayHit8 *p8 = &pk.h8;
                struct RTCRayHit4 *p4 = &pk.h4;
                int valid[16] __attribute__((aligned(64)));
                int i, nv = 0;
                for (i = 0; i < width; i++) {
                    int sx = bx + i % bw, sy = by + i / bw;
                    float d[3];
                    valid[i] = (sx < gw && sy < gh) ? -1 : 0;
                    if (!valid[i]) {
                        sx = bx, sy = by;
                    }
                    fcam_dir(fc, ((float)sx + 0.5f) * inv_n, ((float)sy + 0.5f) * inv_n, d);
#define FILL(P)                                                                                             \
    do {                                                                                                    \
        (P)->ray.org_x[i] = fc->o[0], (P)->ray.org_y[i] = fc->o[1], (P)->ray.org_z[i] = fc->o[2];           \
        (P)->ray.dir_x[i] = d[0], (P)->ray.dir_y[i] = d[1], (P)->ray.dir_z[i] = d[2];                       \
        (P)->ray.tnear[i] = 0.0f, (P)->ray.tfar[i] = INFINITY, (P)->ray.time[i] = 0.0f;                     \
        (P)->ray.mask[i] = 0xFFFFFFFFu, (P)->ray.id[i] = 0, (P)->ray.flags[i] = 0;                          \
        (P)->hit.geomID[i] = RTC_INVALID_GEOMETRY_ID, (P)->hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;      \
    } while (0)
                    if (width == 16)
                        FILL(p16);
                    else if (width == 8)
                        FILL(p8);
                    else
                        FILL(p4);
#undef FILL
                    nv += valid[i] != 0;
                }
                if (width == 16) {
                    rtcIntersect16(valid, sc, &ic, p16);
                    for (i = 0; i < 16; i++)
                        hits += valid[i] && p16->hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
                } else if (width == 8) {
                    rtcIntersect8(valid, sc, &ic, p8);
                    for (i = 0; i < 8; i++)
                        hits += valid[i] && p8->hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
                } else {
                    rtcIntersect4(valid, sc, &ic, p4);
                    for (i = 0; i < 4; i++)
                        hits += valid[i] && p4->hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
                }
                rays += (uint64_t)nv;
            }
        }
    *nrays = rays;
    return hits;
}

/** Rays of one stream call (embree_cast_stream): an 8 x 8 block of samples. */
#define EMBREE_STREAM 64

/* Cast every sample ray as embree_cast_all does, as streams: the rays of
 * each 8 x 8 block of the sample grid in one rtcIntersect1M call (coherent
 * context).  Returns the number of hits; *nrays gets the rays cast. */
static inline uint64_t embree_cast_stream(RTCScene sc, const fcam *fc, int W, int H, int n, uint64_t *nrays)
{
    int gw = W * n, gh = H * n, bx, by;
    uint64_t hits = 0, rays = 0;
    float inv_n = 1.0f / (float)n;
    struct RTCIntersectContext ic;
    struct RTCRayHit rh[EMBREE_STREAM] __attribute__((aligned(64)));
    rtcInitIntersectContext(&ic);
    ic.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    for (by = 0; by < gh; by += 8)
        for (bx = 0; bx < gw; bx += 8) {
            unsigned m = 0, i;
            int sx, sy;
            for (sy = by; sy < by + 8 && sy < gh; sy++)
                for (sx = bx; sx < bx + 8 && sx < gw; sx++) {
                    float d[3];
                    fcam_dir(fc, ((float)sx + 0.5f) * inv_n, ((float)sy + 0.5f) * inv_n, d);
                    embree_ray1(&rh[m++], fc->o, d);
                }
            rtcIntersect1M(sc, &ic, rh, m, sizeof rh[0]);
            for (i = 0; i < m; i++)
                hits += rh[i].hit.geomID != RTC_INVALID_GEOMETRY_ID;
            rays += m;
        }
    *nrays = rays;
    return hits;
}

/* ---- command line ------------------------------------------------------ */

#endif
