/* shade.h - surface shading of ray hits (shade.c): texture lookup with ray
 * differentials, Lambert + ambient sun light, shadow rays, parcel outlines,
 * haze and sky.  GPL-2.0-or-later. */
#ifndef TRS_SHADE_H
#define TRS_SHADE_H

#include "raycast.h"

/** Everything shading needs, resolved once per render (read-only). */
typedef struct shade_env {
    const struct render_cache *rc;
    const int32_t *tris;          /* 3 per triangle */
    const rc_srec *srec;          /* per triangle: normal, gradients, uv, parcel */
    const float *cnorm;           /* per triangle its corners' vertex normals (9 floats,
                                     render_cache.cnorm: one or two cache lines beside
                                     the record instead of the corner indices and three
                                     vertex normals found through them; 1920x1080, 1
                                     thread: 2-5 % faster renders at 200k and 2M
                                     triangles), or NULL: from tris and rc->vn */
    int has_uv;                   /* the mapping exists (else no parcel textures) */
    const trs_image *const *parcel_img; /* per parcel, NULL entry: neutral colour */
    size_t nparcels;
    int mode;                     /* enum trs_shade_mode */
    int smooth;
    float sun[3];                 /* unit vector towards the sun */
    float ambient;
    int shadows;
    float shadow_eps;             /* metres: shadow ray start offset */
    int outlines;
    float outline_half;           /* pixels */
    float haze_per_m;
    float sky_top[3], sky_hor[3];
    const float *stretch;         /* STRETCH: per triangle L2 stretch */
    float stretch_max;
    float ground_repeat;          /* metres per repeat of the ground texture */
    float neutral[3];             /* colour of parcels without a texture */
    int max_aniso;                /* texture probes along the footprint (1 = isotropic; < 0: fast, tex_sample) */
} shade_env;

/** Ask for what shading triangle @p tri reads beyond the traversal's data:
 *  its shading record and, with smooth normals, its corners' normals
 *  beside the records (or, without those, its corner indices: then
 *  shade_prefetch_corners), issued hit by hit as the jobs are gathered
 *  (1920x1080, 2M triangles, 1 spp: renders without these prefetches took
 *  7-8 % longer).  always_inline: GCC finds a
 *  function of prefetches alone free of side effects and drops its calls
 *  before inlining it. */
static inline __attribute__((always_inline)) void shade_prefetch(const shade_env *e, int32_t tri)
{
    __builtin_prefetch(e->srec + tri);
    if (e->smooth && e->cnorm) {
        __builtin_prefetch(e->cnorm + 9 * (size_t)tri);
        __builtin_prefetch(e->cnorm + 9 * (size_t)tri + 8); /* a record may straddle two lines */
    } else if (e->smooth) {
        __builtin_prefetch(e->tris + 3 * (size_t)tri);
    }
}

/** After shade_prefetch of the jobs' triangles hits[idx[q]].tri, q < n:
 *  with smooth normals and no corners' normals beside the records, ask
 *  for the vertex normals of their corners. */
static inline __attribute__((always_inline)) void shade_prefetch_corners(const shade_env *e, const bvh_hit *hits, const int *idx, int n)
{
    int q, k;
    if (e->smooth && !e->cnorm)
        for (q = 0; q < n; q++) {
            const int32_t *tv = e->tris + 3 * (size_t)hits[idx[q]].tri;
            for (k = 0; k < 3; k++)
                __builtin_prefetch(e->rc->vn + 3 * (size_t)tv[k]);
        }
}

/** Where a sample came from, for ray differentials (offset rays step pixels
 *  to the right and down). */
typedef struct shade_film {
    const cam_frame *cam;
    double fx, fy, step;
} shade_film;

/** Colour of a hit (rgb in [0, 1]); adds the shadow rays cast to *nshadow.
 *  @p vis: sun visibility in [0, 1] found by the caller (shade_shadow), or
 *  negative to cast the shadow ray here (when shadows are on). */
void shade_hit(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, const shade_film *film,
               float vis, float rgb[3], uint64_t *nshadow);
/** Shade four hits of one pinhole camera at once (SSE, structure of arrays).
 *  Lane i: ray rays[idx[i]], hit hits[idx[i]] (a hit), film point (fx[i],
 *  fy[i]), sample step @p step, sun visibility vis[i] as for shade_hit
 *  (negative: cast the shadow ray here when shadows are on); colours to
 *  rgb[i].  The same operations in the same order as shade_hit, so each
 *  colour is bit for bit shade_hit's.  Callers fill unused lanes with a
 *  copy of a used one. */
void shade_hit4(const shade_env *e, const cam_frame *cam, float step, const bvh_ray *rays, const bvh_hit *hits,
                const int idx[4], const float fx[4], const float fy[4], const float vis[4], float rgb[4][3],
                uint64_t *nshadow);
/** Shade @p n jobs of one pinhole camera, job q as lane q of shade_hit4
 *  (ray rays[idx[q]], hit hits[idx[q]], film point (fx[q], fy[q]), sun
 *  visibility vis[q]; colour to rgb[q]): eight at a time in AVX2 where
 *  tex_simd_level() says AVX2 (so TRS_TEX_SIMD=sse and tex_simd_force pick
 *  the SSE path here too), four at a time in SSE otherwise; a short last
 *  batch is padded inside (the arrays need only n entries) and its padding
 *  lanes are neither shaded nor cast shadow rays, nor looked up but in the
 *  preview's fast filter (tex_sample4_fast takes all four lanes; the
 *  padding's colours are dropped).  The same
 *  operations in the same order as shade_hit in both paths: every colour
 *  is bit for bit shade_hit's. */
void shade_hits(const shade_env *e, const cam_frame *cam, float step, const bvh_ray *rays, const bvh_hit *hits, int n,
                const int *idx, const float *fx, const float *fy, const float *vis, float (*rgb)[3],
                uint64_t *nshadow);
/** Sun visibility (0 or 1) of a hit by a shadow ray (counted in *nshadow);
 *  0 without a ray where the surface faces away from the sun. */
float shade_shadow(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, uint64_t *nshadow);
/** Sky colour seen along unit direction @p d. */
void shade_sky(const shade_env *e, const float d[3], float rgb[3]);
/** Heat-map colour of a stretch value: trs_stretch_colour with L2 =
 *  stretch_max at the scale's top stop (2.00); NaN: neutral. */
void shade_heat(float s, float smax, float rgb[3]);

#endif
