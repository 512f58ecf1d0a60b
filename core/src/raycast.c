/* raycast.c - the render cache (float vertices relative to the origin with
 * vertical exaggeration, smooth normals, BVH, outline masks, stretch, and a
 * 64-byte shading record per triangle and mapping, the corners' normals)
 * and the tiled renderer:
 * n x n stratified supersampling (box, or tent by filter importance
 * sampling: Ernst et al. 2006).  Tiles of 16 x 16 pixels go to the workers
 * of trs_par_for in runs of consecutive tiles; within a tile, groups of up
 * to 64 samples (8 x 8 pixels at 1 spp) are traced as one packet, then
 * their (pixel, triangle) shading jobs are shaded in batches (shade_hits:
 * eight or four at a time); on the visibility pass (vis.c) a group's samples
 * are grouped by their triangle there first and only what is shaded gets a
 * ray (render_group_vis, render_group1).  Each pixel is computed independently, so the image does
 * not depend on the thread count; progress and cancel from the calling
 * thread (worker 0).  GPL-2.0-or-later. */
#include "raycast.h"
#include "metrics.h"
#include "shade.h"
#include "vis.h"

#include <math.h>
#include <smmintrin.h>
#include <stdatomic.h>
#include <string.h>

/** Texture probes in preview mode: one "brilinear" probe (texture.c) at the
 *  mip level of the footprint's major axis (speed over sharpness: softer at
 *  grazing angles, never aliased). */
#define RC_PREVIEW_ANISO 1
/** Tile side in render-grid pixels. */
#define RC_TILE 16
/** Metres per repeat of the neutral ground texture of "outside" land. */
#define RC_GROUND_REPEAT 40.0f
/** Side of the procedural textures (texels). */
#define RC_PROC_TEX 256
/** Colour of untextured meshes and of parcels without a texture. */
static const float RC_MESH_GREY[3] = {0.72f, 0.72f, 0.72f};
static const float RC_PARCEL_NEUTRAL[3] = {0.80f, 0.77f, 0.66f};
/** The visibility pass (vis.c) is the default for frames of at least this
 *  many samples per triangle in the view (triangles counted by the share of
 *  the vertices in the view frustum, vis_view_fraction): below, planning
 *  costs what it saves on the BVH's packets.  1 thread, 1920x1080, 2M
 *  triangles at 1 spp (CPU time, best of 3-5, interleaved rounds on a busy
 *  machine, 2026-12-22 00:40-01:20 UTC): the default camera, 1.04 samples
 *  per triangle in view, the pass 1.05-1.08x the BVH path's rays per
 *  CPU-second; the oblique one, 1.77, 1.06-1.09x; the horizon one, 1.34,
 *  0.92-0.99x (its far triangles are planned but cover no sample; the
 *  share in view does not see that); 4 spp and 200k triangles (4 and more
 *  per triangle) 1.02-1.14x. */
#define RC_VIS_MIN_SPT 1.0
/** Cells per side of the built-in checker. */
#define RC_CHECKER_CELLS 8

void render_cache_destroy(struct render_cache *rc)
{
    if (!rc)
        return;
    trs_mfree(rc->vtx);
    trs_mfree(rc->vn);
    bvh_destroy(rc->bvh);
    trs_mfree(rc->edge_mask);
    trs_mfree(rc->stretch[0]);
    trs_mfree(rc->stretch[1]);
    trs_mfree(rc->srec_mem[0]);
    trs_mfree(rc->srec_mem[1]);
    trs_mfree(rc->cnorm);
    trs_image_clear(&rc->checker);
    trs_image_clear(&rc->ground);
    vis_scratch_free(rc->vis_scratch);
    trs_mfree(rc->vis_scratch);
    trs_mfree(rc);
}

int rc_prepare(trs_ctx *ctx, const rc_input *m, double exag, struct render_cache **cache, double *build_ms)
{
    struct render_cache *rc;
    size_t i;
    double zsum = 0, t0 = trs_now_seconds();
    int rc_code, k;
    *build_ms = 0;
    if (*cache && (*cache)->exag == exag)
        return TRS_OK;
    rc = trs_calloc(1, sizeof *rc);
    if (!rc)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
    rc->exag = exag;
    rc->nv = m->nv;
    rc->nt = m->nt;
    rc->vtx = trs_malloc_big(m->nv ? m->nv : 1, 3 * sizeof(float)); /* 2 MB pages: fewer faults */
    rc->vn = trs_malloc_big(m->nv + 1, 3 * sizeof(float)); /* + 1: 4-float loads (shade.c) */
    if (rc->vn)
        memset(rc->vn, 0, (m->nv + 1) * 3 * sizeof(float));
    if (!rc->vtx || !rc->vn) {
        render_cache_destroy(rc);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (%zu vertices)", m->nv);
    }
    for (i = 0; i < m->nv; i++)
        zsum += m->xyz[3 * i + 2];
    rc->zref = m->nv ? zsum / (double)m->nv : 0.0;
    for (k = 0; k < 3; k++) {
        rc->lo[k] = INFINITY;
        rc->hi[k] = -INFINITY;
    }
    for (i = 0; i < m->nv; i++) {
        double p[3];
        p[0] = m->xyz[3 * i];
        p[1] = m->xyz[3 * i + 1];
        p[2] = rc->zref + (m->xyz[3 * i + 2] - rc->zref) * exag;
        for (k = 0; k < 3; k++) {
            rc->vtx[3 * i + (size_t)k] = (float)p[k];
            if (p[k] < rc->lo[k])
                rc->lo[k] = p[k];
            if (p[k] > rc->hi[k])
                rc->hi[k] = p[k];
        }
    }
    /* area-weighted vertex normals, oriented up where the face faces up */
    for (i = 0; i < m->nt; i++) {
        const float *a = rc->vtx + 3 * (size_t)m->tri[3 * i], *b = rc->vtx + 3 * (size_t)m->tri[3 * i + 1],
                    *c = rc->vtx + 3 * (size_t)m->tri[3 * i + 2];
        float e1[3], e2[3], n[3];
        int c3;
        for (k = 0; k < 3; k++) {
            e1[k] = b[k] - a[k];
            e2[k] = c[k] - a[k];
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        for (c3 = 0; c3 < 3; c3++)
            for (k = 0; k < 3; k++)
                rc->vn[3 * (size_t)m->tri[3 * i + (size_t)c3] + (size_t)k] += n[k];
    }
    for (i = 0; i < m->nv; i++) {
        float *n = rc->vn + 3 * i;
        float l = sqrtf(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (l > 0) {
            n[0] /= l;
            n[1] /= l;
            n[2] /= l;
        } else {
            n[2] = 1;
        }
    }
    if (m->prebuilt && *m->prebuilt && m->prebuilt_exag == exag && (*m->prebuilt)->ntris == m->nt) {
        rc->bvh = *m->prebuilt; /* a scene file's tree of these triangles (bvh_io.c) */
        *m->prebuilt = NULL;
        rc_code = TRS_OK;
    } else {
        rc_code = bvh_build(ctx, rc->vtx, m->nv, m->tri, m->nt, trs_ctx_nthreads(ctx), &rc->bvh);
    }
    if (rc_code != TRS_OK) {
        render_cache_destroy(rc);
        return rc_code;
    }
    render_cache_destroy(*cache);
    *cache = rc;
    *build_ms = 1000.0 * (trs_now_seconds() - t0);
    return TRS_OK;
}

/* Parcel-boundary edges: an edge whose neighbour across it has another
 * parcel tag (or, for scenes from parcels, none). */
static int build_edge_mask(trs_ctx *ctx, const rc_input *m, struct render_cache *rc)
{
    size_t nv = m->nv, nt = m->nt, i;
    size_t *start = trs_calloc(nv + 1, sizeof *start);
    int32_t *inc = trs_mallocarray(3 * nt + 1, sizeof *inc);
    uint8_t *mask = trs_calloc(nt + 1, 1);
    if (!start || !inc || !mask) {
        trs_mfree(start);
        trs_mfree(inc);
        trs_mfree(mask);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (outlines)");
    }
    for (i = 0; i < 3 * nt; i++)
        start[m->tri[i] + 1]++;
    for (i = 0; i < nv; i++)
        start[i + 1] += start[i];
    {
        size_t *fill = trs_mallocarray(nv + 1, sizeof *fill);
        if (!fill) {
            trs_mfree(start);
            trs_mfree(inc);
            trs_mfree(mask);
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (outlines)");
        }
        memcpy(fill, start, (nv + 1) * sizeof *fill);
        for (i = 0; i < nt; i++) {
            int c;
            for (c = 0; c < 3; c++)
                inc[fill[m->tri[3 * i + (size_t)c]]++] = (int32_t)i;
        }
        trs_mfree(fill);
    }
    for (i = 0; i < nt; i++) {
        int32_t p = m->tri_parcel ? m->tri_parcel[i] : 0;
        int c;
        for (c = 0; c < 3; c++) {
            int32_t a = m->tri[3 * i + (size_t)(c + 1) % 3], b = m->tri[3 * i + (size_t)(c + 2) % 3];
            size_t j;
            int32_t nb = -1;
            for (j = start[a]; j < start[a + 1]; j++) {
                int32_t t2 = inc[j];
                if ((size_t)t2 == i)
                    continue;
                if (m->tri[3 * (size_t)t2] == b || m->tri[3 * (size_t)t2 + 1] == b ||
                    m->tri[3 * (size_t)t2 + 2] == b) {
                    nb = t2;
                    break;
                }
            }
            if (nb < 0) {
                if (!m->from_mesh && p >= 0)
                    mask[i] |= (uint8_t)(1u << c);
            } else if ((m->tri_parcel ? m->tri_parcel[nb] : 0) != p) {
                mask[i] |= (uint8_t)(1u << c);
            }
        }
    }
    trs_mfree(start);
    trs_mfree(inc);
    rc->edge_mask = mask;
    return TRS_OK;
}

static int build_stretch(trs_ctx *ctx, const rc_input *m, struct render_cache *rc, int method)
{
    const double *uv = m->uv[method];
    const int32_t *comp = m->tri_component[method];
    double *sv;
    float *st;
    size_t p, i;
    if (!uv)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_render: STRETCH shading needs the %s texture coordinates (trs_scene_flatten)",
                       method == TRS_MAP_PROJECTION ? "projection" : "flattening");
    sv = trs_mallocarray(2 * m->nt + 1, sizeof *sv);
    st = trs_mallocarray(m->nt + 1, sizeof *st);
    if (!sv || !st) {
        trs_mfree(sv);
        trs_mfree(st);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (stretch)");
    }
    for (i = 0; i < m->nt; i++)
        st[i] = NAN;
    for (p = 0; p < m->nparcels; p++) {
        size_t a = m->parcel_tri_start[p], b = m->parcel_tri_start[p + 1];
        trs_distortion d;
        int rc_code;
        if (b <= a)
            continue;
        rc_code = metrics_distortion(ctx, m->xyz, b - a, m->tri + 3 * a, uv + 6 * a, comp ? comp + a : NULL, &d,
                                     sv + 2 * a);
        if (rc_code != TRS_OK) {
            trs_mfree(sv);
            trs_mfree(st);
            return rc_code;
        }
        for (i = a; i < b; i++)
            st[i] = (float)sqrt(0.5 * (sv[2 * i] * sv[2 * i] + sv[2 * i + 1] * sv[2 * i + 1]));
    }
    trs_mfree(sv);
    rc->stretch[method] = st;
    return TRS_OK;
}

typedef struct srec_job {
    const struct render_cache *rc;
    const int32_t *tri, *tri_parcel;
    const double *uv; /* 6 per triangle, or NULL */
    rc_srec *out;
    /* mixed-crop strips (tinmix): per triangle its strip's vegetation field
     * (-1 none) and per field its texture row (-1 none); such a triangle's
     * image slot is nparcels + row (the texture rows follow the parcels in
     * shade_env.parcel_img) */
    const int32_t *tri_veg, *veg_row;
    size_t nparcels;
} srec_job;

static void srec_range(void *user, size_t begin, size_t end, int worker)
{
    const srec_job *j = user;
    size_t t;
    (void)worker;
    for (t = begin; t < end; t++) {
        const float *a = j->rc->vtx + 3 * (size_t)j->tri[3 * t], *b = j->rc->vtx + 3 * (size_t)j->tri[3 * t + 1],
                    *c = j->rc->vtx + 3 * (size_t)j->tri[3 * t + 2];
        double e1[3], e2[3], n[3], ln, d00, d01, d11, den;
        rc_srec *r = j->out + t;
        int k;
        for (k = 0; k < 3; k++) {
            e1[k] = (double)b[k] - a[k];
            e2[k] = (double)c[k] - a[k];
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        ln = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        d00 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2];
        d01 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
        d11 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
        den = d00 * d11 - d01 * d01;
        memset(r, 0, sizeof *r);
        if (ln > 0 && den > 0) {
            r->nx = (float)(n[0] / ln);
            r->ny = (float)(n[1] / ln);
            r->nz = (float)(n[2] / ln);
            r->g1x = (float)((d11 * e1[0] - d01 * e2[0]) / den);
            r->g1y = (float)((d11 * e1[1] - d01 * e2[1]) / den);
            r->g1z = (float)((d11 * e1[2] - d01 * e2[2]) / den);
            r->g2x = (float)((d00 * e2[0] - d01 * e1[0]) / den);
            r->g2y = (float)((d00 * e2[1] - d01 * e1[1]) / den);
            r->g2z = (float)((d00 * e2[2] - d01 * e1[2]) / den);
        }
        if (j->uv) {
            const double *q = j->uv + 6 * t;
            double fu = floor(q[0]), fv = floor(q[1]);
            r->u0 = (float)(q[0] - fu);
            r->v0 = (float)(q[1] - fv);
            r->du1 = (float)(q[2] - q[0]);
            r->dv1 = (float)(q[3] - q[1]);
            r->du2 = (float)(q[4] - q[0]);
            r->dv2 = (float)(q[5] - q[1]);
        }
        r->parcel = j->tri_parcel ? j->tri_parcel[t] : 0;
        if (j->tri_veg && j->tri_veg[t] >= 0 && j->veg_row[j->tri_veg[t]] >= 0)
            r->parcel = (int32_t)(j->nparcels + (size_t)j->veg_row[j->tri_veg[t]]);
    }
}

/* The shading records of one mapping, 64-byte aligned (one cache line per
 * triangle). */
static int build_srec(trs_ctx *ctx, const rc_input *s, struct render_cache *rc, int method)
{
    srec_job j;
    uintptr_t a;
    void *mem = trs_malloc_big(rc->nt + 2, sizeof(rc_srec));
    if (!mem)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (%zu triangles)", rc->nt);
    a = ((uintptr_t)mem + 63) & ~(uintptr_t)63;
    j.rc = rc;
    j.tri = s->tri;
    j.tri_parcel = s->tri_parcel;
    j.uv = s->uv[method];
    j.out = (rc_srec *)a;
    j.tri_veg = s->veg_row ? s->tri_veg : NULL;
    j.veg_row = s->veg_row;
    j.nparcels = s->nparcels;
    trs_par_for(trs_ctx_nthreads(ctx), rc->nt, 4096, srec_range, &j);
    rc->srec_mem[method] = mem;
    rc->srec[method] = j.out;
    return TRS_OK;
}

/* Renders of @p o with smooth normals read the corners' normals beside the
 * shading records (render_cache.cnorm) unless rc_cnorm_mode says never. */
int rc_cnorm_mode = 0;

static int rc_wants_cnorm(const trs_render_opts *o)
{
    return o->smooth_normals && rc_cnorm_mode != 1;
}

typedef struct cnorm_job {
    const float *vn;
    const int32_t *tri;
    float *out;
} cnorm_job;

static void cnorm_range(void *user, size_t begin, size_t end, int worker)
{
    const cnorm_job *j = user;
    size_t t;
    int k;
    (void)worker;
    for (t = begin; t < end; t++)
        for (k = 0; k < 3; k++)
            memcpy(j->out + 9 * t + 3 * (size_t)k, j->vn + 3 * (size_t)j->tri[3 * t + (size_t)k], 3 * sizeof(float));
}

/* The corners' normals per triangle (render_cache.cnorm: 36 bytes per
 * triangle, whatever the mapping). */
static int build_cnorm(trs_ctx *ctx, const rc_input *s, struct render_cache *rc)
{
    cnorm_job j;
    float *cn = trs_malloc_big(9 * rc->nt + 3, sizeof(float));
    if (!cn)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (%zu triangles)", rc->nt);
    memset(cn + 9 * rc->nt, 0, 3 * sizeof(float));
    j.vn = rc->vn;
    j.tri = s->tri;
    j.out = cn;
    trs_par_for(trs_ctx_nthreads(ctx), rc->nt, 8192, cnorm_range, &j);
    rc->cnorm = cn;
    return TRS_OK;
}

int rc_prepare_extras(trs_ctx *ctx, struct render_cache *rc, const rc_input *s, const trs_render_opts *o)
{
    int r;
    int method = o->method == TRS_MAP_PROJECTION ? TRS_MAP_PROJECTION : TRS_MAP_FLATTEN;
    if (o->outlines && !rc->edge_mask && (r = build_edge_mask(ctx, s, rc)) != TRS_OK)
        return r;
    if (o->shade == TRS_SHADE_STRETCH && !rc->stretch[method] &&
        (r = build_stretch(ctx, s, rc, method)) != TRS_OK)
        return r;
    if (!rc->srec[method] && (r = build_srec(ctx, s, rc, method)) != TRS_OK)
        return r;
    if (!rc->cnorm && rc_wants_cnorm(o) && (r = build_cnorm(ctx, s, rc)) != TRS_OK)
        return r;
    if (!rc->ground.rgba) {
        if (tex_make_ground(&rc->ground, RC_PROC_TEX) != TRS_OK ||
            tex_build_mips(&rc->ground) != TRS_OK)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
    }
    if (s->from_mesh && s->uv[method] && (!s->parcel_img || !s->parcel_img[0]) && !rc->checker.rgba) {
        if (tex_make_checker(&rc->checker, RC_PROC_TEX, RC_CHECKER_CELLS) != TRS_OK ||
            tex_build_mips(&rc->checker) != TRS_OK)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
    }
    return TRS_OK;
}

/* ---- the tiled renderer ------------------------------------------------------ */

int rc_debug_scalar_shading = 0;
int rc_debug_all_samples = 0;
int rc_vis_mode = 0;

typedef struct rjob {
    trs_ctx *ctx;
    trs_progress *prog;
    const rc_input *s;
    const bvh *bvh;
    const cam_frame *cam;
    const shade_env *env;
    const trs_render_buffers *bufs;
    size_t rgba_stride;
    int W, H, gw, gh, scale, n, tent, composite, want_centre;
    int ox, oy;   /* trs_render_opts.window origin, grid pixels: rays are the full frame's */
    int ntx;
    size_t ntiles;
    float off[4]; /* sample offsets within a grid pixel, per stratum (n <= 4) */
    int step;     /* a group is step x step grid pixels (8, 4 or 2) */
    int step_log2;
    int centre_ray; /* the pixel-centre ray is not a sample: cast it apart */
    struct rsample *pattern; /* a group's samples relative to its corner pixel */
    int8_t rep4[16]; /* 2 x 2 samples: rep_of each set of a pixel's samples */
    vis_plan *vis;  /* primary visibility by rasterisation (vis.c), or NULL: the BVH */
    vis_band *bands; /* per worker: the band of tiles it renders */
    atomic_int cancel;
    atomic_size_t done;
    atomic_uint_fast64_t shadow;
} rjob;

static float tent_warp(float u)
{
    /* inverse CDF of the tent on [-1, 1], shifted to pixel units [-0.5, 1.5) */
    float x = u < 0.5f ? sqrtf(2.0f * u) - 1.0f : 1.0f - sqrtf(2.0f - 2.0f * u);
    return 0.5f + x;
}

/* Four colour values in [0, 1] to bytes, packed in memory order: NaN and
 * v <= 0 give 0, v >= 1 gives 255, else v * 255 + 0.5 truncated. */
static inline uint32_t to8x4(__m128 v)
{
    __m128i q;
    v = _mm_min_ps(_mm_max_ps(v, _mm_setzero_ps()), _mm_set1_ps(1.0f)); /* max: NaN gives 0 */
    q = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(v, _mm_set1_ps(255.0f)), _mm_set1_ps(0.5f)));
    q = _mm_packus_epi16(_mm_packs_epi32(q, q), q);
    return (uint32_t)_mm_cvtsi128_si32(q);
}

static int64_t fid_of(const rc_input *s, int32_t tri)
{
    int32_t p;
    if (tri < 0)
        return TRS_FID_MISS;
    if (s->tri_fid)
        return s->tri_fid[tri];
    p = s->tri_parcel ? s->tri_parcel[tri] : 0;
    if (p < 0)
        return TRS_FID_OUTSIDE;
    return s->parcel_fid && (size_t)p < s->nparcel_fid ? s->parcel_fid[p] : 0;
}

static void ray_at(const rjob *j, double fx, double fy, bvh_ray *ray)
{
    const cam_frame *c = j->cam;
    double o[3], d[3];
    float of[3], df[3];
    int k;
    /* the double ray, rounded to float (the traversal's float ray), and
     * kept as the exact ray the hits are decided on */
    cam_ray(c, fx, fy, o, d);
    for (k = 0; k < 3; k++) {
        of[k] = (float)o[k];
        df[k] = (float)d[k];
    }
    bvh_ray_setup(ray, of, df);
    bvh_ray_exact(ray, o, d);
}

/** Most samples traced together as one packet: 8x8 pixels at 1 spp, 4x4
 *  at 4 spp, 2x2 at 9 and 16. */
#define RC_GROUP BVH_PACKET_MAX
/** Most pixels of one group. */
#define RC_GROUP_PIX 64

typedef struct rsample {
    double fx, fy;
    int centre;    /* the pixel-centre sample of its pixel */
    int col, row;  /* the pattern: stratum; a group's samples: column and row of the sample grid */
} rsample;

/* The nearest hits of rays whose visibility-pass triangle is id[i] (-1:
 * none, a miss): each ray's triangle intersected alone with the BVH's own
 * test (so the hit is bit for bit the one the BVH gives when it picks that
 * triangle); a ray that the test does not take (a sample on an edge,
 * decided the other way in float) goes through the BVH. */
static void trace_ids(const rjob *j, const bvh_ray *rays, const int32_t *ids, int ns, bvh_hit *hits)
{
    const float *vtx = j->env->rc->vtx;
    const int32_t *tris = j->s->tri;
    int i, l;
    for (i = 0; i < ns; i += 4) {
        int32_t id[4];
        int took, nl = TRS_MIN(4, ns - i);
        bvh_ray pad[4];
        bvh_hit h4[4];
        const bvh_ray *r4 = rays + i;
        for (l = 0; l < 4; l++)
            id[l] = l < nl ? ids[i + l] : -1;
        if (nl < 4) {
            /* the group's last rays: lanes past it repeat the first */
            for (l = 0; l < 4; l++)
                pad[l] = rays[i + (l < nl ? l : 0)];
            r4 = pad;
        }
        took = bvh_tri_hit4(r4, vtx, tris, id, h4);
        for (l = 0; l < nl; l++) {
            if (took >> l & 1) {
                hits[i + l] = h4[l];
            } else if (id[l] < 0) {
                hits[i + l].t = INFINITY;
                hits[i + l].b1 = hits[i + l].b2 = 0;
                hits[i + l].tri = -1;
            } else {
                bvh_intersect(j->bvh, &rays[i + l], 0.0f, INFINITY, &hits[i + l]);
            }
        }
    }
}

/* The nearest hits of a group's rays from the visibility pass (trace_ids
 * on each sample's triangle in the band). */
static void trace_vis(const rjob *j, const vis_band *v, const rsample *smp, const bvh_ray *rays, int ns,
                      bvh_hit *hits)
{
    int32_t ids[RC_GROUP];
    int i;
    for (i = 0; i < ns; i++)
        ids[i] = vis_at(v, smp[i].col, smp[i].row);
    trace_ids(j, rays, ids, ns, hits);
}

/* The rays of a group: each the double pixel ray of ray_at (the same
 * double operations, so the double and float rays are bit for bit ray_at's),
 * its float rounding set up four at a time in SSE.  The error fields are
 * the bound bvh_ray_rounded_err gives for every ray of the origin, not
 * ray_at's per-ray ones (bvh_ray_exact): a hit decided near that bound may
 * differ from ray_at's in the last bit of t. */
static void rays_of_group(const rjob *j, const rsample *smp, int ns, bvh_ray *rays)
{
    const cam_frame *c = j->cam;
    float d[3][RC_GROUP], iv[3][RC_GROUP];
    double dd[RC_GROUP][3];
    const __m128 one = _mm_set1_ps(1.0f), eps = _mm_set1_ps(BVH_DIR_EPS), neps = _mm_set1_ps(-BVH_DIR_EPS);
    const __m128 zero = _mm_setzero_ps(), absm = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    int i, k, n4 = (ns + 3) & ~3;
    float of[3];
    bvh_ray_err err;
    if (c->ortho) {
        for (i = 0; i < ns; i++)
            ray_at(j, smp[i].fx, smp[i].fy, &rays[i]);
        return;
    }
    for (i = 0; i < n4; i += 2) {
        /* two rays at a time in SSE2 double: the operations of cam_ray */
        int q0 = i < ns ? i : ns - 1, q1 = i + 1 < ns ? i + 1 : ns - 1;
        __m128d fx = _mm_set_pd(smp[q1].fx, smp[q0].fx), fy = _mm_set_pd(smp[q1].fy, smp[q0].fy), v[3], l;
        _Alignas(16) double t[2];
        for (k = 0; k < 3; k++)
            v[k] = _mm_add_pd(_mm_add_pd(_mm_set1_pd(c->D0[k]), _mm_mul_pd(fx, _mm_set1_pd(c->Dx[k]))),
                              _mm_mul_pd(fy, _mm_set1_pd(c->Dy[k])));
        l = _mm_add_pd(_mm_add_pd(_mm_mul_pd(v[0], v[0]), _mm_mul_pd(v[1], v[1])), _mm_mul_pd(v[2], v[2]));
        l = _mm_div_pd(_mm_set1_pd(1.0), _mm_sqrt_pd(l));
        for (k = 0; k < 3; k++) {
            _mm_store_pd(t, _mm_mul_pd(v[k], l));
            dd[i][k] = t[0], dd[i + 1][k] = t[1];
            d[k][i] = (float)t[0], d[k][i + 1] = (float)t[1];
        }
    }
    for (i = 0; i < n4; i += 4) {
        for (k = 0; k < 3; k++) {
            __m128 v = _mm_loadu_ps(d[k] + i), guard, g;
            guard = _mm_blendv_ps(eps, neps, _mm_cmplt_ps(v, zero));
            g = _mm_blendv_ps(v, guard, _mm_cmplt_ps(_mm_and_ps(v, absm), eps));
            _mm_storeu_ps(iv[k] + i, _mm_div_ps(one, g));
        }
    }
    for (k = 0; k < 3; k++)
        of[k] = (float)c->pos[k];
    err = bvh_ray_rounded_err(c->pos, of);
    for (i = 0; i < ns; i++) {
        bvh_ray *r = &rays[i];
        float ad0, ad1, ad2;
        int kz, kx, ky;
        for (k = 0; k < 3; k++) {
            r->o[k] = of[k];
            r->d[k] = d[k][i];
            r->inv[k] = iv[k][i];
        }
        ad0 = fabsf(r->d[0]);
        ad1 = fabsf(r->d[1]);
        ad2 = fabsf(r->d[2]);
        kz = ad1 > ad0 ? 1 : 0;
        if (ad2 > (kz ? ad1 : ad0))
            kz = 2;
        kx = kz == 2 ? 0 : kz + 1;
        ky = kx == 2 ? 0 : kx + 1;
        if (r->d[kz] < 0) {
            int t = kx;
            kx = ky;
            ky = t;
        }
        r->kx = kx, r->ky = ky, r->kz = kz;
        r->sz = r->inv[kz];
        r->sx = r->d[kx] * r->sz;
        r->sy = r->d[ky] * r->sz;
        for (k = 0; k < 3; k++) {
            r->od[k] = c->pos[k];
            r->dd[k] = dd[i][k];
        }
        r->eo = err.eo, r->ed = err.ed, r->pe = err.pe, r->pd = err.pd;
    }
}

/* Sample order within a pixel: 2x2 sub-blocks first (compact clusters). */
static void stratum_of(int n, int i, int *sx, int *sy)
{
    if (n == 2 || n == 4) {
        int q = i / 4, r = i % 4;
        *sx = 2 * (q % (n / 2)) + (r & 1);
        *sy = 2 * (q / (n / 2)) + (r >> 1);
    } else {
        *sx = i % n;
        *sy = i / n;
    }
}

/* What one group shades: a triangle hit by some samples of one pixel,
 * shaded once at its representative sample and weighted by the count. */
typedef struct rshade {
    int idx[RC_GROUP + 3];          /* representative sample */
    int pix[RC_GROUP + 3];          /* pixel of the group (several samples per pixel) */
    int cnt[RC_GROUP + 3];          /* samples it stands for (several per pixel) */
    float fx[RC_GROUP + 3], fy[RC_GROUP + 3], vis[RC_GROUP + 3];
    float rgb[RC_GROUP + 3][3];
    int n;
} rshade;

/* The representative of the samples @p mask (bit q: stratum q of a pixel,
 * in the pattern's order) of one pixel hit by one triangle: the sample
 * nearest the mean of their positions (the first of equals), on the
 * pattern's offsets within the pixel (the same choice in every pixel; on a
 * pixel's film coordinates it is the same whenever those are exact, i.e.
 * below 2^20 pixels).  2 x 2 samples: from the table rjob.rep4. */
static int rep_of_slow(const rjob *j, uint32_t mask)
{
    double mx = 0, my = 0, bd = INFINITY;
    int cnt = 0, q, rep = 0;
    uint32_t b;
    for (b = mask; b; b &= b - 1) {
        q = __builtin_ctz(b);
        mx += (double)j->off[j->pattern[q].col];
        my += (double)j->off[j->pattern[q].row];
        cnt++;
    }
    mx /= cnt;
    my /= cnt;
    for (b = mask; b; b &= b - 1) {
        double dx, dy, dd;
        q = __builtin_ctz(b);
        dx = (double)j->off[j->pattern[q].col] - mx;
        dy = (double)j->off[j->pattern[q].row] - my;
        dd = dx * dx + dy * dy;
        if (dd < bd) {
            bd = dd;
            rep = q;
        }
    }
    return rep;
}
static inline int rep_of(const rjob *j, uint32_t mask)
{
    return j->n == 2 ? j->rep4[mask & 15] : rep_of_slow(j, mask);
}

/* The shading jobs of one pixel's samples smp[i0 .. i0 + nn): with one
 * sample per pixel, the hit itself; with several, once per triangle hit (at
 * its representative, rep_of: the pixel's footprint drives texture
 * filtering), weighted by its samples, shadows per sample so their edges
 * stay smooth.  Misses see the sky per sample (into all_rgb). */
static void pixel_jobs(const rjob *j, const rsample *smp, const bvh_ray *rays, const bvh_hit *hits, int i0, int nn,
                       int p, rshade *sh, float all_rgb[3], bvh_hit *centre, uint64_t *nshadow)
{
    uint32_t done = 0;
    int i, k, m = sh->n;
    const int want_vis = j->env->shadows && j->env->mode != TRS_SHADE_UNLIT && nn > 1;
    for (i = i0; i < i0 + nn; i++) {
        int cnt = 0, q, rep = i;
        float vis = -1.0f;
        if (smp[i].centre)
            *centre = hits[i];
        if (done >> (i - i0) & 1)
            continue;
        if (hits[i].tri < 0) {
            float c[3];
            if (!j->composite)
                continue; /* the sky shows only when composited */
            shade_sky(j->env, rays[i].d, c);
            for (k = 0; k < 3; k++)
                all_rgb[k] += c[k];
            continue;
        }
        if (nn > 1) {
            uint32_t mask = 0;
            for (q = i; q < i0 + nn; q++)
                if (!(done >> (q - i0) & 1) && hits[q].tri == hits[i].tri) {
                    mask |= 1u << (q - i0);
                    cnt++;
                    if (want_vis)
                        vis = (vis < 0 ? 0.0f : vis) + shade_shadow(j->env, &rays[q], &hits[q], nshadow);
                }
            done |= mask;
            rep = i0 + rep_of(j, mask);
            if (vis >= 0)
                vis /= (float)cnt;
        } else {
            cnt = 1;
        }
        sh->idx[m] = rep;
        sh->pix[m] = p;
        sh->cnt[m] = cnt;
        sh->fx[m] = (float)smp[rep].fx;
        sh->fy[m] = (float)smp[rep].fy;
        sh->vis[m] = vis;
        m++;
    }
    sh->n = m;
}

/* Colours of the group's jobs: in batches for a pinhole camera
 * (shade_hits: eight or four at a time), one at a time otherwise
 * (shade_hit, the same colours). */
static void shade_jobs(const rjob *j, const rsample *smp, const bvh_ray *rays, const bvh_hit *hits, rshade *sh,
                       uint64_t *nshadow)
{
    int q, n = sh->n;
    if (!n)
        return;
    if (!j->cam->ortho && !rc_debug_scalar_shading) {
        shade_hits(j->env, j->cam, (float)j->scale, rays, hits, n, sh->idx, sh->fx, sh->fy, sh->vis, sh->rgb, nshadow);
    } else {
        shade_film film;
        film.cam = j->cam;
        film.step = (double)j->scale;
        for (q = 0; q < n; q++) {
            int i = sh->idx[q];
            film.fx = smp[i].fx;
            film.fy = smp[i].fy;
            shade_hit(j->env, &rays[i], &hits[i], &film, sh->vis[q], sh->rgb[q], nshadow);
        }
    }
}

/* Store a pixel's colour and centre-ray buffers over its scale x scale
 * image pixels (clipped to the image). */
static inline __attribute__((always_inline)) void put_pixel(const rjob *j, int gx, int gy, const uint8_t px8[4], const bvh_hit *centre)
{
    int x = gx * j->scale, y = gy * j->scale, bw, bh, bx, by;
    bw = TRS_MIN(j->scale, j->W - x);
    bh = TRS_MIN(j->scale, j->H - y);
    if (j->bufs->rgba) {
        uint8_t *o = j->bufs->rgba + (size_t)y * j->rgba_stride + 4 * (size_t)x;
        if (bw == 1 && bh == 1) {
            memcpy(o, px8, 4);
        } else if (bw == 2 && bh == 2) { /* the preview */
            uint8_t two[8];
            memcpy(two, px8, 4);
            memcpy(two + 4, px8, 4);
            memcpy(o, two, 8);
            memcpy(o + j->rgba_stride, two, 8);
        } else {
            for (by = 0; by < bh; by++)
                for (bx = 0; bx < bw; bx++)
                    memcpy(o + (size_t)by * j->rgba_stride + 4 * (size_t)bx, px8, 4);
        }
    }
    if (j->want_centre) {
        float cdepth = centre->tri >= 0 ? (float)(centre->t + (j->cam->ortho ? j->cam->tshift : 0.0)) : INFINITY;
        int64_t fid = fid_of(j->s, centre->tri);
        for (by = 0; by < bh; by++) {
            size_t pi = (size_t)(y + by) * (size_t)j->W + (size_t)x;
            for (bx = 0; bx < bw; bx++) {
                if (j->bufs->depth)
                    j->bufs->depth[pi + (size_t)bx] = cdepth;
                if (j->bufs->tri)
                    j->bufs->tri[pi + (size_t)bx] = centre->tri;
                if (j->bufs->fid)
                    j->bufs->fid[pi + (size_t)bx] = fid;
            }
        }
    }
}

/* Ask for the output lines of the group of grid pixels [px, x1) x [py, y1)
 * (for writing) while the group is traced and shaded: the image is larger
 * than the caches, and each row of a group touches its own line. */
static void prefetch_out(const rjob *j, int px, int py, int x1, int y1)
{
    const int sc = j->scale, x = px * sc, w = TRS_MIN((x1 - px) * sc, j->W - x) - 1;
    int y, ye = TRS_MIN(y1 * sc, j->H);
    for (y = py * sc; y < ye; y++) {
        if (j->bufs->rgba) {
            const uint8_t *o = j->bufs->rgba + (size_t)y * j->rgba_stride + 4 * (size_t)x;
            __builtin_prefetch(o, 1);
            __builtin_prefetch(o + 4 * w, 1);
        }
        if (j->want_centre) {
            size_t pi = (size_t)y * (size_t)j->W + (size_t)x;
            if (j->bufs->depth)
                __builtin_prefetch(j->bufs->depth + pi, 1), __builtin_prefetch(j->bufs->depth + pi + w, 1);
            if (j->bufs->tri)
                __builtin_prefetch(j->bufs->tri + pi, 1), __builtin_prefetch(j->bufs->tri + pi + w, 1);
            if (j->bufs->fid)
                __builtin_prefetch(j->bufs->fid + pi, 1), __builtin_prefetch(j->bufs->fid + pi + w, 1);
        }
    }
}

/* Sky colours of the samples at film points (fx[i], fy[i]) (pinhole,
 * n <= RC_GROUP): the direction of rays_of_group's double operations (the
 * same bits as its rays' d), two at a time, without a ray. */
static void sky_rgb(const rjob *j, const double *fx, const double *fy, int n, float (*rgb)[4])
{
    const cam_frame *c = j->cam;
    int i, k, l;
    for (i = 0; i < n; i += 2) {
        int q1 = i + 1 < n ? i + 1 : i;
        __m128d vx = _mm_set_pd(fx[q1], fx[i]), vy = _mm_set_pd(fy[q1], fy[i]), v[3], len;
        _Alignas(16) double t[3][2];
        for (k = 0; k < 3; k++)
            v[k] = _mm_add_pd(_mm_add_pd(_mm_set1_pd(c->D0[k]), _mm_mul_pd(vx, _mm_set1_pd(c->Dx[k]))),
                              _mm_mul_pd(vy, _mm_set1_pd(c->Dy[k])));
        len = _mm_add_pd(_mm_add_pd(_mm_mul_pd(v[0], v[0]), _mm_mul_pd(v[1], v[1])), _mm_mul_pd(v[2], v[2]));
        len = _mm_div_pd(_mm_set1_pd(1.0), _mm_sqrt_pd(len));
        for (k = 0; k < 3; k++)
            _mm_store_pd(t[k], _mm_mul_pd(v[k], len));
        for (l = 0; l < 2 && i + l < n; l++) {
            float d[3];
            for (k = 0; k < 3; k++)
                d[k] = (float)t[k][l];
            shade_sky(j->env, d, rgb[i + l]);
        }
    }
}

/* One group at 1 spp (the preview's and the 1-spp path): each sample is
 * its pixel's centre ray; hits are shaded four at a time.  The same values
 * as the general path of render_tile with n = 1.  From the visibility pass
 * only the samples on a triangle get a ray (the others see the sky along
 * their direction, sky_rgb). */
static void render_group1(rjob *j, int px, int py, int x1, int y1, const vis_band *vb, uint64_t *nshadow)
{
    const shade_env *e = j->env;
    const int step = j->step;
    rsample smp[RC_GROUP];
    bvh_ray rays[RC_GROUP];
    bvh_hit hits[RC_GROUP], th[RC_GROUP];
    rshade sh;
    _Alignas(16) float rgb[RC_GROUP][4], srgb[RC_GROUP][4];
    int32_t tid[RC_GROUP];
    double mfx[RC_GROUP], mfy[RC_GROUP];
    int gx[RC_GROUP], gy[RC_GROUP], ti[RC_GROUP], mi[RC_GROUP], ns = 0, nt = 0, nm = 0, i, k, q;
    prefetch_out(j, px, py, TRS_MIN(px + step, x1), TRS_MIN(py + step, y1));
    for (i = 0; i < step * step; i++) {
        int qx = px + (i & (step - 1)), qy = py + (i >> j->step_log2);
        if (qx >= x1 || qy >= y1)
            continue;
        gx[ns] = qx;
        gy[ns] = qy;
        smp[ns].fx = ((double)(px + j->ox) + j->pattern[i].fx) * j->scale;
        smp[ns].fy = ((double)(py + j->oy) + j->pattern[i].fy) * j->scale;
        smp[ns].centre = 1;
        smp[ns].col = qx;
        smp[ns].row = qy;
        ns++;
    }
    if (vb) {
        /* the samples on a triangle traced (their ray ti[k] -> sample), the
         * rest the sky */
        for (i = 0; i < ns; i++) {
            const int32_t t = vis_at(vb, smp[i].col, smp[i].row);
            if (t >= 0) {
                smp[nt].fx = smp[i].fx, smp[nt].fy = smp[i].fy; /* nt <= i: in place */
                tid[nt] = t;
                ti[nt++] = i;
            } else {
                mfx[nm] = smp[i].fx, mfy[nm] = smp[i].fy;
                mi[nm++] = i;
                hits[i].t = INFINITY;
                hits[i].b1 = hits[i].b2 = 0;
                hits[i].tri = -1;
            }
        }
        if (nm && j->composite) { /* the sky shows only when composited */
            sky_rgb(j, mfx, mfy, nm, srgb);
            for (q = 0; q < nm; q++)
                memcpy(rgb[mi[q]], srgb[q], sizeof srgb[q]);
        }
        if (nt) {
            rays_of_group(j, smp, nt, rays);
            trace_ids(j, rays, tid, nt, th);
        }
    } else {
        rays_of_group(j, smp, ns, rays);
        bvh_intersect_packet(j->bvh, rays, ns, 0.0f, th);
        nt = ns;
        for (i = 0; i < ns; i++)
            ti[i] = i;
    }
    /* traced k: ray rays[k], hit th[k], sample ti[k] (film point smp[k]) */
    sh.n = 0;
    for (k = 0; k < nt; k++) {
        i = ti[k];
        hits[i] = th[k];
        if (th[k].tri < 0) {
            if (j->composite)
                shade_sky(e, rays[k].d, rgb[i]);
            continue;
        }
        shade_prefetch(e, th[k].tri);
        sh.idx[sh.n] = k;
        sh.fx[sh.n] = (float)smp[k].fx;
        sh.fy[sh.n] = (float)smp[k].fy;
        sh.vis[sh.n] = -1.0f;
        sh.n++;
    }
    shade_prefetch_corners(e, th, sh.idx, sh.n);
    shade_jobs(j, smp, rays, th, &sh, nshadow);
    for (q = 0; q < sh.n; q++)
        for (k = 0; k < 3; k++)
            rgb[ti[sh.idx[q]]][k] = sh.rgb[q][k];
    if (ns == step * step && j->scale == 1 && j->bufs->rgba && !j->want_centre) {
        /* a whole group of colours only: its rows of step pixels stored
         * whole (fewer stores waiting on the image's lines) */
        uint32_t row[8];
        for (k = 0; k < step; k++) {
            uint8_t *o = j->bufs->rgba + (size_t)(py + k) * j->rgba_stride + 4 * (size_t)px;
            for (q = 0; q < step; q++) {
                i = k * step + q;
                row[q] = j->composite || hits[i].tri >= 0 ? to8x4(_mm_load_ps(rgb[i])) | 0xff000000u : 0u;
            }
            memcpy(o, row, 4 * (size_t)step);
        }
        return;
    }
    for (i = 0; i < ns; i++) {
        uint8_t px8[4] = {0, 0, 0, 0};
        if (j->bufs->rgba && (j->composite || hits[i].tri >= 0)) {
            uint32_t c = to8x4(_mm_load_ps(rgb[i])) | 0xff000000u; /* alpha 255 (little-endian) */
            memcpy(px8, &c, 4);
        }
        put_pixel(j, gx[i], gy[i], px8, &hits[i]);
    }
}

/* One group of n x n samples per pixel (n > 1): step x step pixels, their
 * samples and what the pixels accumulate. */
typedef struct rgroup {
    rsample smp[RC_GROUP];
    int np, ns;
    int gx[RC_GROUP_PIX], gy[RC_GROUP_PIX], nhit[RC_GROUP_PIX];
    _Alignas(16) float hit_rgb[RC_GROUP_PIX][4];
    _Alignas(16) float all_rgb[RC_GROUP_PIX][4];
    bvh_hit centre[RC_GROUP_PIX];
} rgroup;

/* The group at grid pixel (px, py), clipped to (x1, y1): step x step pixels
 * of n x n samples each, from the pattern of sample offsets within a group. */
static void group_samples(const rjob *j, int px, int py, int x1, int y1, rgroup *g)
{
    const int n = j->n, nn = n * n, step = j->step;
    int i, q, k, np = 0, ns = 0;
    for (i = 0; i < step * step; i++) {
        int qx = px + (i & (step - 1)), qy = py + (i >> j->step_log2);
        if (qx >= x1 || qy >= y1)
            continue;
        g->gx[np] = qx;
        g->gy[np] = qy;
        for (q = 0; q < nn; q++) {
            const rsample *t = &j->pattern[i * nn + q];
            g->smp[ns].fx = ((double)(px + j->ox) + t->fx) * j->scale;
            g->smp[ns].fy = ((double)(py + j->oy) + t->fy) * j->scale;
            g->smp[ns].centre = t->centre;
            g->smp[ns].col = qx * n + t->col;
            g->smp[ns].row = qy * n + t->row;
            ns++;
        }
        g->nhit[np] = 0;
        g->centre[np].tri = -1;
        g->centre[np].t = INFINITY;
        for (k = 0; k < 3; k++)
            g->hit_rgb[np][k] = g->all_rgb[np][k] = 0.0f;
        np++;
    }
    g->np = np;
    g->ns = ns;
}

/* The rest of a group once its jobs are known: shade them (rays, hits and
 * samples @p tsm indexed by sh->idx), weight them into their pixels, cast
 * the centre rays the buffers need and store the pixels. */
static void group_finish(const rjob *j, rgroup *g, const rsample *tsm, const bvh_ray *rays, const bvh_hit *hits,
                         rshade *sh, uint64_t *nshadow)
{
    const shade_env *e = j->env;
    const float inv = 1.0f / (float)(j->n * j->n);
    int p, q, k;
    /* shading reads per-triangle data the traversal did not touch (the
     * shading record, then the corners' normals): ask for it for all the
     * group's jobs first so the misses overlap */
    for (q = 0; q < sh->n; q++)
        shade_prefetch(e, hits[sh->idx[q]].tri);
    shade_prefetch_corners(e, hits, sh->idx, sh->n);
    shade_jobs(j, tsm, rays, hits, sh, nshadow);
    for (q = 0; q < sh->n; q++) {
        float w = (float)sh->cnt[q];
        p = sh->pix[q];
        g->nhit[p] += sh->cnt[q];
        for (k = 0; k < 3; k++) {
            g->hit_rgb[p][k] += w * sh->rgb[q][k];
            g->all_rgb[p][k] += w * sh->rgb[q][k];
        }
    }
    if (j->centre_ray && j->want_centre && g->np) {
        /* the pixel-centre rays the buffers need, not samples (n even):
         * ray_at's rays (their own error bounds), traced as one packet (the
         * hits bvh_intersect gives them) */
        bvh_ray cr[RC_GROUP_PIX];
        for (p = 0; p < g->np; p++)
            ray_at(j, ((double)(g->gx[p] + j->ox) + 0.5) * j->scale, ((double)(g->gy[p] + j->oy) + 0.5) * j->scale,
                   &cr[p]);
        bvh_intersect_packet(j->bvh, cr, g->np, 0.0f, g->centre);
    }
    if (g->np == j->step * j->step && j->scale == 1 && j->bufs->rgba && !j->want_centre) {
        /* a whole group of colours only: its rows stored whole (fewer
         * stores waiting on the image's lines); the colours of the loop
         * below */
        const int step = j->step, px = g->gx[0], py = g->gy[0];
        uint32_t row[8];
        int r;
        for (r = 0; r < step; r++) {
            for (k = 0; k < step; k++) {
                uint32_t c = 0;
                p = r * step + k;
                if (j->composite) {
                    c = to8x4(_mm_mul_ps(_mm_load_ps(g->all_rgb[p]), _mm_set1_ps(inv))) | 0xff000000u;
                } else if (g->nhit[p]) {
                    float in = 1.0f / (float)g->nhit[p];
                    __m128 v = _mm_insert_ps(_mm_load_ps(g->hit_rgb[p]), _mm_set_ss((float)g->nhit[p]), 0x30);
                    c = to8x4(_mm_mul_ps(v, _mm_setr_ps(in, in, in, inv)));
                }
                row[k] = c;
            }
            memcpy(j->bufs->rgba + (size_t)(py + r) * j->rgba_stride + 4 * (size_t)px, row, 4 * (size_t)step);
        }
        return;
    }
    for (p = 0; p < g->np; p++) {
        uint8_t px8[4] = {0, 0, 0, 0};
        if (j->bufs->rgba) {
            uint32_t c = 0;
            if (j->composite) {
                c = to8x4(_mm_mul_ps(_mm_load_ps(g->all_rgb[p]), _mm_set1_ps(inv))) | 0xff000000u;
            } else if (g->nhit[p]) {
                /* colour times 1 / nhit, alpha nhit / nn */
                float in = 1.0f / (float)g->nhit[p];
                __m128 v = _mm_insert_ps(_mm_load_ps(g->hit_rgb[p]), _mm_set_ss((float)g->nhit[p]), 0x30);
                c = to8x4(_mm_mul_ps(v, _mm_setr_ps(in, in, in, inv)));
            }
            memcpy(px8, &c, 4);
        }
        put_pixel(j, g->gx[p], g->gy[p], px8, &g->centre[p]);
    }
}

/* Sky colours of the samples at film points (fx[i], fy[i]) (pinhole)
 * added to their pixels' all_rgb (in the order given). */
static void sky_add(const rjob *j, const double *fx, const double *fy, const int *pix, int n, rgroup *g)
{
    _Alignas(16) float rgb[RC_GROUP][4];
    int i, k;
    if (!j->composite)
        return; /* all_rgb is read only when the sky is composited */
    sky_rgb(j, fx, fy, n, rgb);
    for (i = 0; i < n; i++)
        for (k = 0; k < 3; k++)
            g->all_rgb[pix[i]][k] += rgb[i][k];
}

/* A group of several samples per pixel from the visibility pass, when no
 * sample needs a hit of its own (no shadows): each pixel's samples grouped
 * by their triangle in the band first (coverage from the pass's exact
 * double edge functions), and only each group's representative (rep_of,
 * as pixel_jobs picks it) gets a ray and a hit, plus the pixel-centre
 * sample (n odd) when the centre buffers are asked.  A representative the
 * float test does not take goes to the BVH, as in trace_ids; when the BVH
 * finds no hit for it, its group's samples see the sky.  The same colours
 * as tracing every sample (render_tile's general path, rc_debug_all_samples)
 * but in pixels where a sample lies on an edge within float rounding
 * (there the float test sends it to the BVH, which may count it for the
 * triangle across the edge). */
static void render_group_vis(const rjob *j, int px, int py, int x1, int y1, const vis_band *vb, uint64_t *nshadow)
{
    const int n = j->n, nn = n * n, step = j->step, odd_centre = (n & 1) && j->want_centre;
    const uint32_t full = (uint32_t)((1u << nn) - 1u);
    const double X = (double)(px + j->ox), Y = (double)(py + j->oy), sc = (double)j->scale;
    rgroup g;
    rsample tsm[RC_GROUP];
    int32_t tid[RC_GROUP];
    bvh_ray rays[RC_GROUP];
    bvh_hit hits[RC_GROUP];
    uint32_t jmask[RC_GROUP];
    double mfx[RC_GROUP], mfy[RC_GROUP];
    int mpix[RC_GROUP], ctr[RC_GROUP_PIX];
    rshade sh;
    int i, p, q, k, m = 0, nt = 0, nm = 0, np = 0;
    prefetch_out(j, px, py, TRS_MIN(px + step, x1), TRS_MIN(py + step, y1));
    for (i = 0; i < step * step; i++) {
        const int qx = px + (i & (step - 1)), qy = py + (i >> j->step_log2);
        const rsample *pat = &j->pattern[i * nn];
        int32_t id[16];
        uint32_t left = full;
        if (qx >= x1 || qy >= y1)
            continue;
        p = np++;
        g.gx[p] = qx;
        g.gy[p] = qy;
        g.nhit[p] = 0;
        g.centre[p].tri = -1;
        g.centre[p].t = INFINITY;
        for (k = 0; k < 3; k++)
            g.hit_rgb[p][k] = g.all_rgb[p][k] = 0.0f;
        ctr[p] = -1;
        {
            /* the pixel's samples in the band (vis_at) */
            const int32_t *b0 = vb->tri + (size_t)(qy * n - vb->row0) * (size_t)vb->ncol + (size_t)(qx * n);
            if (nn == 4) {
                /* 2 x 2: strata in the order (0,0) (1,0) (0,1) (1,1)
                 * (stratum_of) */
                id[0] = b0[0], id[1] = b0[1];
                id[2] = b0[vb->ncol], id[3] = b0[vb->ncol + 1];
                if (id[0] >= 0 && id[0] == id[1] && id[0] == id[2] && id[0] == id[3]) {
                    /* one triangle under the pixel: one job for its four
                     * samples (what the loop below gives them) */
                    const int rep = j->rep4[15];
                    tsm[nt].fx = (X + pat[rep].fx) * sc;
                    tsm[nt].fy = (Y + pat[rep].fy) * sc;
                    tid[nt] = id[0];
                    sh.idx[m] = nt;
                    sh.pix[m] = p;
                    sh.cnt[m] = 4;
                    sh.fx[m] = (float)tsm[nt].fx;
                    sh.fy[m] = (float)tsm[nt].fy;
                    sh.vis[m] = -1.0f;
                    jmask[m] = 15;
                    nt++;
                    m++;
                    continue;
                }
            } else {
                for (q = 0; q < nn; q++)
                    id[q] = b0[(size_t)pat[q].row * (size_t)vb->ncol + (size_t)pat[q].col];
            }
        }
        /* misses in sample order (their sky into all_rgb before the jobs'
         * colours, as pixel_jobs adds them), jobs in order of their first
         * sample */
        while (left) {
            const int q0 = __builtin_ctz(left);
            const int32_t t = id[q0];
            uint32_t mask = 0;
            int rep, cnt;
            if (t < 0) {
                mfx[nm] = (X + pat[q0].fx) * sc;
                mfy[nm] = (Y + pat[q0].fy) * sc;
                mpix[nm++] = p;
                left &= left - 1;
                continue;
            }
            for (q = q0; q < nn; q++)
                mask |= (uint32_t)(id[q] == t) << q;
            mask &= left;
            left &= ~mask;
            rep = rep_of(j, mask);
            cnt = __builtin_popcount(mask);
            tsm[nt].fx = (X + pat[rep].fx) * sc;
            tsm[nt].fy = (Y + pat[rep].fy) * sc;
            tid[nt] = t;
            sh.idx[m] = nt;
            sh.pix[m] = p;
            sh.cnt[m] = cnt;
            sh.fx[m] = (float)tsm[nt].fx;
            sh.fy[m] = (float)tsm[nt].fy;
            sh.vis[m] = -1.0f;
            jmask[m] = mask;
            if (odd_centre && pat[rep].centre)
                ctr[p] = nt;
            nt++;
            m++;
        }
        if (odd_centre && ctr[p] < 0) {
            /* the centre sample is not its group's representative: its own
             * hit (none on a miss) */
            for (q = 0; q < nn && !pat[q].centre; q++)
                ;
            if (q < nn && id[q] >= 0) {
                tsm[nt].fx = (X + pat[q].fx) * sc;
                tsm[nt].fy = (Y + pat[q].fy) * sc;
                tid[nt] = id[q];
                ctr[p] = nt++;
            }
        }
    }
    g.np = np;
    g.ns = 0;
    sh.n = m;
    if (nm)
        sky_add(j, mfx, mfy, mpix, nm, &g);
    if (nt) {
        rays_of_group(j, tsm, nt, rays);
        trace_ids(j, rays, tid, nt, hits);
    }
    if (odd_centre)
        for (p = 0; p < np; p++)
            if (ctr[p] >= 0)
                g.centre[p] = hits[ctr[p]];
    /* a representative the BVH finds no hit for: its samples see the sky */
    for (q = 0; q < sh.n && hits[sh.idx[q]].tri >= 0; q++)
        ;
    for (m = q, nm = 0; q < sh.n; q++) {
        if (hits[sh.idx[q]].tri < 0) {
            uint32_t b;
            int gi;
            p = sh.pix[q];
            gi = (g.gy[p] - py) * step + (g.gx[p] - px);
            for (b = jmask[q]; b; b &= b - 1) {
                const rsample *t = &j->pattern[gi * nn + __builtin_ctz(b)];
                mfx[nm] = (X + t->fx) * sc;
                mfy[nm] = (Y + t->fy) * sc;
                mpix[nm++] = p;
            }
            continue;
        }
        sh.idx[m] = sh.idx[q];
        sh.pix[m] = sh.pix[q];
        sh.cnt[m] = sh.cnt[q];
        sh.fx[m] = sh.fx[q];
        sh.fy[m] = sh.fy[q];
        sh.vis[m] = sh.vis[q];
        m++;
    }
    sh.n = m;
    if (nm)
        sky_add(j, mfx, mfy, mpix, nm, &g);
    group_finish(j, &g, tsm, rays, hits, &sh, nshadow);
}

/* One tile; its hits from the band buffer @p vb (the visibility pass) or,
 * NULL, from the BVH. */
static void render_tile(rjob *j, size_t tile, const vis_band *vb, uint64_t *nshadow)
{
    int tx = (int)(tile % (size_t)j->ntx), ty = (int)(tile / (size_t)j->ntx);
    int x0 = tx * RC_TILE, y0 = ty * RC_TILE;
    int x1 = TRS_MIN(x0 + RC_TILE, j->gw), y1 = TRS_MIN(y0 + RC_TILE, j->gh);
    int n = j->n, nn = n * n, px, py, step = j->step;
    if (n == 1) {
        for (py = y0; py < y1; py += step)
            for (px = x0; px < x1; px += step)
                render_group1(j, px, py, x1, y1, vb, nshadow);
        return;
    }
    if (vb && !(j->env->shadows && j->env->mode != TRS_SHADE_UNLIT) && !rc_debug_all_samples) {
        for (py = y0; py < y1; py += step)
            for (px = x0; px < x1; px += step)
                render_group_vis(j, px, py, x1, y1, vb, nshadow);
        return;
    }
    for (py = y0; py < y1; py += step)
        for (px = x0; px < x1; px += step) {
            rgroup g;
            bvh_ray rays[RC_GROUP];
            bvh_hit hits[RC_GROUP];
            rshade sh;
            int p;
            prefetch_out(j, px, py, TRS_MIN(px + step, x1), TRS_MIN(py + step, y1));
            group_samples(j, px, py, x1, y1, &g);
            rays_of_group(j, g.smp, g.ns, rays);
            if (vb)
                trace_vis(j, vb, g.smp, rays, g.ns, hits);
            else
                bvh_intersect_packet(j->bvh, rays, g.ns, 0.0f, hits);
            sh.n = 0;
            for (p = 0; p < g.np; p++)
                pixel_jobs(j, g.smp, rays, hits, p * nn, nn, p, &sh, g.all_rgb[p], &g.centre[p], nshadow);
            group_finish(j, &g, g.smp, rays, hits, &sh, nshadow);
        }
}

static void tile_job(void *user, size_t begin, size_t end, int worker)
{
    rjob *j = user;
    size_t t;
    uint64_t nshadow = 0;
    for (t = begin; t < end; t++) {
        if (!atomic_load(&j->cancel))
            render_tile(j, t, NULL, &nshadow);
        atomic_fetch_add(&j->done, 1);
        if (worker == 0 && j->prog && j->prog->fn && !atomic_load(&j->cancel)) {
            double f = (double)atomic_load(&j->done) / (double)j->ntiles;
            if (trs_progress_report(j->ctx, j->prog, f, "render") != TRS_OK)
                atomic_store(&j->cancel, 1);
        }
    }
    atomic_fetch_add(&j->shadow, nshadow);
}

/* Rows of tiles with the visibility pass: each row's band rasterised into
 * the worker's buffer, then its tiles shaded from it (cells a triangle
 * crossing the camera plane covers from the BVH). */
static void band_job(void *user, size_t begin, size_t end, int worker)
{
    rjob *j = user;
    size_t row, t;
    uint64_t nshadow = 0;
    vis_band *vb = &j->bands[worker];
    for (row = begin; row < end; row++) {
        if (!atomic_load(&j->cancel)) {
            vis_band_raster(j->vis, (int)row, vb);
            for (t = row * (size_t)j->ntx; t < (row + 1) * (size_t)j->ntx; t++) {
                int x0 = (int)(t % (size_t)j->ntx) * RC_TILE;
                render_tile(j, t, vis_fallback(j->vis, x0, (int)row * RC_TILE) ? NULL : vb, &nshadow);
            }
        }
        atomic_fetch_add(&j->done, (size_t)j->ntx);
        if (worker == 0 && j->prog && j->prog->fn && !atomic_load(&j->cancel)) {
            double f = (double)atomic_load(&j->done) / (double)j->ntiles;
            if (trs_progress_report(j->ctx, j->prog, f, "render") != TRS_OK)
                atomic_store(&j->cancel, 1);
        }
    }
    atomic_fetch_add(&j->shadow, nshadow);
}

int rc_render(trs_ctx *ctx, const struct render_cache *rc, const rc_input *s, const trs_camera *cam,
              const trs_render_opts *o, const trs_render_buffers *bufs, trs_render_stats *stats,
              trs_progress *prog)
{
    cam_frame cf;
    shade_env env;
    rjob *j;
    const trs_image **pimg = NULL;
    rsample pattern[RC_GROUP];
    int method = o->method == TRS_MAP_PROJECTION ? TRS_MAP_PROJECTION : TRS_MAP_FLATTEN;
    int r, k, spp, n, threads = trs_ctx_nthreads(ctx), rendered = 0;
    double t0, az, alt, diag;
    size_t i;
    r = cam_setup(ctx, cam, s->origin, o->width, o->height, rc->hi[2] > rc->lo[2] ? rc->hi[2] : 0.0, &cf);
    if (r != TRS_OK)
        return r;
    memset(&env, 0, sizeof env);
    env.rc = rc;
    env.tris = s->tri;
    env.srec = rc->srec[method];
    env.cnorm = rc_wants_cnorm(o) ? rc->cnorm : NULL;
    env.has_uv = s->uv[method] != NULL;
    env.nparcels = s->nimg ? s->nimg : s->nparcels; /* strips: texture rows follow */
    if (env.nparcels) {
        /* the parcels' textures; a mesh without one shows the checker */
        pimg = trs_calloc(env.nparcels, sizeof *pimg);
        if (!pimg)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
        for (i = 0; i < env.nparcels; i++) {
            const trs_image *img = s->parcel_img ? s->parcel_img[i] : NULL;
            if (!img && s->from_mesh)
                img = &rc->checker;
            if (img && !img->rgba)
                img = NULL;
            pimg[i] = img;
        }
    }
    env.parcel_img = pimg;
    env.mode = o->shade;
    env.smooth = o->smooth_normals;
    az = o->sun_azimuth * TRS_PI / 180.0;
    alt = o->sun_altitude * TRS_PI / 180.0;
    env.sun[0] = (float)(sin(az) * cos(alt));
    env.sun[1] = (float)(cos(az) * cos(alt));
    env.sun[2] = (float)sin(alt);
    env.ambient = (float)o->ambient;
    env.shadows = o->shadows && !o->preview;
    diag = 0;
    for (k = 0; k < 3; k++)
        if (rc->hi[k] > rc->lo[k])
            diag += (rc->hi[k] - rc->lo[k]) * (rc->hi[k] - rc->lo[k]);
    diag = sqrt(diag);
    env.shadow_eps = (float)(1e-3 + 2e-5 * diag);
    env.outlines = o->outlines;
    env.outline_half = (float)(0.5 * o->outline_width);
    env.haze_per_m = (float)(o->haze / 1000.0);
    for (k = 0; k < 3; k++) {
        env.sky_top[k] = (float)o->sky_top[k] / 255.0f;
        env.sky_hor[k] = (float)o->sky_horizon[k] / 255.0f;
    }
    env.stretch = rc->stretch[method];
    env.stretch_max = (float)o->stretch_max;
    env.ground_repeat = RC_GROUND_REPEAT;
    env.max_aniso = o->preview ? -RC_PREVIEW_ANISO : TEX_MAX_ANISO; /* preview: fast filtering */
    for (k = 0; k < 3; k++)
        env.neutral[k] = s->from_mesh ? RC_MESH_GREY[k] : RC_PARCEL_NEUTRAL[k];

    j = trs_calloc(1, sizeof *j);
    if (!j) {
        trs_mfree(pimg);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
    }
    j->ctx = ctx;
    j->prog = prog;
    j->s = s;
    j->bvh = rc->bvh;
    j->cam = &cf;
    j->env = &env;
    j->bufs = bufs;
    j->scale = o->preview ? 2 : 1;
    /* a window of the full frame (checked in api_render.c): the buffers are
     * its size, the rays those of the full frame's pixels */
    j->W = o->window[2] > 0 ? o->window[2] : o->width;
    j->H = o->window[2] > 0 ? o->window[3] : o->height;
    j->ox = o->window[2] > 0 ? o->window[0] / j->scale : 0;
    j->oy = o->window[2] > 0 ? o->window[1] / j->scale : 0;
    j->rgba_stride = bufs->rgba_stride ? bufs->rgba_stride : 4 * (size_t)j->W;
    j->gw = (j->W + j->scale - 1) / j->scale;
    j->gh = (j->H + j->scale - 1) / j->scale;
    spp = o->preview ? 1 : o->spp;
    n = spp >= 16 ? 4 : spp >= 9 ? 3 : spp >= 4 ? 2 : 1;
    j->n = n;
    j->tent = o->filter == TRS_FILTER_TENT;
    j->composite = o->composite_sky;
    j->want_centre = bufs->depth || bufs->fid || bufs->tri;
    for (k = 0; k < n; k++) {
        float u = ((float)k + 0.5f) / (float)n;
        j->off[k] = j->tent ? tent_warp(u) : u;
    }
    j->step = n == 1 ? 8 : n == 2 ? 4 : 2;
    j->step_log2 = n == 1 ? 3 : n == 2 ? 2 : 1;
    j->centre_ray = n % 2 == 0;
    {
        const int cidx = n & 1 ? n / 2 : -1;
        int g, q, sx, sy;
        for (g = 0; g < j->step * j->step; g++)
            for (q = 0; q < n * n; q++) {
                rsample *t = &pattern[g * n * n + q];
                stratum_of(n, q, &sx, &sy);
                t->fx = (double)(g % j->step) + j->off[sx];
                t->fy = (double)(g / j->step) + j->off[sy];
                t->centre = n == 1 || (sx == cidx && sy == cidx);
                t->col = sx;
                t->row = sy;
            }
        j->pattern = pattern;
        if (n == 2)
            for (g = 0; g < 16; g++)
                j->rep4[g] = (int8_t)rep_of_slow(j, (uint32_t)g);
    }
    j->ntx = (j->gw + RC_TILE - 1) / RC_TILE;
    j->ntiles = (size_t)j->ntx * (size_t)((j->gh + RC_TILE - 1) / RC_TILE);
    atomic_init(&j->cancel, 0);
    atomic_init(&j->done, 0);
    atomic_init(&j->shadow, 0);
    t0 = trs_now_seconds();
    if (!cf.ortho && o->window[2] <= 0 &&
        (rc_vis_mode == 2 ||
         (rc_vis_mode == 0 && ((double)j->gw * (double)j->gh * (double)(n * n) >= RC_VIS_MIN_SPT * (double)rc->nt ||
                               (double)j->gw * (double)j->gh * (double)(n * n) >=
                                   RC_VIS_MIN_SPT * (double)rc->nt * vis_view_fraction(rc, &cf))))) {
        /* primary visibility by rasterisation for a full pinhole frame
         * (windows and orthographic frames keep the BVH) */
        int nw = TRS_MAX(1, TRS_MIN(threads, 64)), w, mine = 0;
        /* the cache's scratch memory when no other render holds it (the
         * cache is otherwise only read: its pages, not its contents, are
         * what the next frame reuses) */
        struct render_cache *mrc = (struct render_cache *)(uintptr_t)rc;
        int expect = 0;
        vis_scratch *sc = NULL;
        if (atomic_compare_exchange_strong(&mrc->vis_busy, &expect, 1)) {
            mine = 1;
            if (!mrc->vis_scratch)
                mrc->vis_scratch = trs_calloc(1, sizeof *mrc->vis_scratch);
            sc = mrc->vis_scratch;
        }
        r = vis_plan_build(ctx, rc, s->tri, &cf, j->gw, j->gh, j->scale, n, j->off, j->step, threads, sc, &j->vis);
        if (r == TRS_OK && j->vis) {
            j->bands = trs_calloc((size_t)nw, sizeof *j->bands);
            for (w = 0; r == TRS_OK && w < nw; w++)
                if (!j->bands || vis_band_alloc(j->vis, &j->bands[w]) != TRS_OK)
                    r = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (visibility bands)");
        }
        if (r == TRS_OK && j->vis) {
            trs_par_for(threads, (size_t)j->vis->nband, 1, band_job, j);
            rendered = 1;
        }
        if (j->bands)
            for (w = 0; w < nw; w++)
                vis_band_free(&j->bands[w]);
        trs_mfree(j->bands);
        vis_plan_destroy(j->vis);
        j->vis = NULL;
        if (mine)
            atomic_store(&mrc->vis_busy, 0);
        if (r == TRS_ERR_NOMEM && !rendered)
            r = TRS_OK; /* the BVH path needs none of the pass's memory: the frame goes through it */
        if (r != TRS_OK) {
            trs_mfree(j);
            trs_mfree(pimg);
            return r;
        }
    }
    /* runs of consecutive tiles (up to a row of tiles) per worker, at least
     * 8 runs per thread for balance: interleaving single tiles between
     * threads cost 20% more CPU (caches and shared lines) */
    {
        size_t grain = j->ntiles / (8 * (size_t)(threads > 0 ? threads : 1));
        grain = TRS_MAX((size_t)1, TRS_MIN((size_t)j->ntx, grain));
        if (!rendered)
            trs_par_for(threads, j->ntiles, grain, tile_job, j);
    }
    if (stats) {
        stats->render_ms = 1000.0 * (trs_now_seconds() - t0);
        stats->rays = (uint64_t)j->gw * (uint64_t)j->gh * (uint64_t)(n * n);
        stats->shadow_rays = (uint64_t)atomic_load(&j->shadow);
        stats->threads = threads;
        stats->triangles = rc->nt;
    }
    r = atomic_load(&j->cancel) ? TRS_ERR_CANCELLED : TRS_OK;
    trs_mfree(j);
    trs_mfree(pimg);
    if (r == TRS_OK && prog)
        r = trs_progress_report(ctx, prog, 1.0, "render");
    return r;
}
