/* raycast.c - the render cache (float vertices relative to the origin with
 * vertical exaggeration, smooth normals, BVH, outline masks, stretch, and a
 * 64-byte shading record per triangle and mapping) and the tiled renderer:
 * n x n stratified supersampling (box, or tent by filter importance
 * sampling: Ernst et al. 2006).  Tiles of 16 x 16 pixels go to the workers
 * of trs_par_for in runs of consecutive tiles; within a tile, groups of up
 * to 64 samples (8 x 8 pixels at 1 spp) are traced as one packet, then
 * their (pixel, triangle) shading jobs are shaded four at a time
 * (shade_hit4).  Each pixel is computed independently, so the image does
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
    rc->vn = trs_malloc_big(m->nv + 1, 3 * sizeof(float)); /* + 1: 4-float loads (shade_hit4) */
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
    int step;     /* a group is step x step grid pixels */
    int centre_ray; /* the pixel-centre ray is not a sample: cast it apart */
    struct rsample *pattern; /* a group's samples relative to its corner pixel */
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

static uint8_t to8(float v)
{
    if (!(v > 0))
        return 0;
    if (v >= 1)
        return 255;
    return (uint8_t)(v * 255.0f + 0.5f);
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

/* The nearest hits of a group's rays from the visibility pass: each
 * sample's triangle intersected alone with the BVH's own test (so the hit
 * is bit for bit the one the BVH gives when it picks that triangle); a
 * ray that the test does not take (a sample on an edge, decided the other
 * way in float) goes through the BVH. */
static void trace_vis(const rjob *j, const vis_band *v, const rsample *smp, const bvh_ray *rays, int ns,
                      bvh_hit *hits)
{
    const float *vtx = j->env->rc->vtx;
    const int32_t *tris = j->s->tri;
    int i, l;
    for (i = 0; i < ns; i += 4) {
        int32_t id[4];
        int took, nl = TRS_MIN(4, ns - i);
        bvh_ray pad[4];
        const bvh_ray *r4 = rays + i;
        for (l = 0; l < 4; l++)
            id[l] = l < nl ? vis_at(v, smp[i + l].col, smp[i + l].row) : -1;
        if (nl < 4) {
            /* the group's last rays: lanes past it repeat the first */
            for (l = 0; l < 4; l++)
                pad[l] = rays[i + (l < nl ? l : 0)];
            r4 = pad;
        }
        {
            bvh_hit h4[4];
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
}

/* The rays of a group: each the double pixel ray of ray_at (the same
 * double operations, so the rays are bit for bit ray_at's), its float
 * rounding set up four at a time in SSE. */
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

/* The shading jobs of one pixel's samples smp[i0 .. i0 + nn): with one
 * sample per pixel, the hit itself; with several, once per triangle hit (at
 * the sample nearest the mean of its samples: the pixel's footprint drives
 * texture filtering), weighted by its samples, shadows per sample so their
 * edges stay smooth.  Misses see the sky per sample (into all_rgb). */
static void pixel_jobs(const rjob *j, const rsample *smp, const bvh_ray *rays, const bvh_hit *hits, int i0, int nn,
                       int p, rshade *sh, float all_rgb[3], bvh_hit *centre, uint64_t *nshadow)
{
    uint8_t done[16];
    int i, k, m = sh->n;
    const int want_vis = j->env->shadows && j->env->mode != TRS_SHADE_UNLIT && nn > 1;
    memset(done, 0, sizeof done);
    for (i = i0; i < i0 + nn; i++) {
        double mx = 0, my = 0, bd = INFINITY;
        int cnt = 0, q, rep = i;
        float vis = -1.0f;
        if (smp[i].centre)
            *centre = hits[i];
        if (done[i - i0])
            continue;
        if (hits[i].tri < 0) {
            float c[3];
            shade_sky(j->env, rays[i].d, c);
            for (k = 0; k < 3; k++)
                all_rgb[k] += c[k];
            continue;
        }
        if (nn > 1) {
            for (q = i; q < i0 + nn; q++)
                if (!done[q - i0] && hits[q].tri == hits[i].tri) {
                    mx += smp[q].fx;
                    my += smp[q].fy;
                    cnt++;
                }
            mx /= cnt;
            my /= cnt;
            for (q = i; q < i0 + nn; q++)
                if (!done[q - i0] && hits[q].tri == hits[i].tri) {
                    double dd = (smp[q].fx - mx) * (smp[q].fx - mx) + (smp[q].fy - my) * (smp[q].fy - my);
                    if (dd < bd) {
                        bd = dd;
                        rep = q;
                    }
                    done[q - i0] = 1;
                    if (want_vis)
                        vis = (vis < 0 ? 0.0f : vis) + shade_shadow(j->env, &rays[q], &hits[q], nshadow);
                }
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

/* Colours of the group's jobs: four at a time for a pinhole camera
 * (shade_hit4), one at a time otherwise (shade_hit, the same colours). */
static void shade_jobs(const rjob *j, const rsample *smp, const bvh_ray *rays, const bvh_hit *hits, rshade *sh,
                       uint64_t *nshadow)
{
    int q, n = sh->n;
    if (!n)
        return;
    if (!j->cam->ortho && !rc_debug_scalar_shading) {
        for (q = n; q < ((n + 3) & ~3); q++) {
            sh->idx[q] = sh->idx[n - 1];
            sh->fx[q] = sh->fx[n - 1];
            sh->fy[q] = sh->fy[n - 1];
            sh->vis[q] = sh->vis[n - 1];
        }
        for (q = 0; q < n; q += 4)
            shade_hit4(j->env, j->cam, (float)j->scale, rays, hits, sh->idx + q, sh->fx + q, sh->fy + q,
                       sh->vis + q, sh->rgb + q, nshadow);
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

/* One group at 1 spp (the preview's and the 1-spp path): each sample is
 * its pixel's centre ray; hits are shaded four at a time.  The same values
 * as the general path of render_tile with n = 1. */
static void render_group1(rjob *j, int px, int py, int x1, int y1, const vis_band *vb, uint64_t *nshadow)
{
    const shade_env *e = j->env;
    const int step = j->step;
    rsample smp[RC_GROUP];
    bvh_ray rays[RC_GROUP];
    bvh_hit hits[RC_GROUP];
    rshade sh;
    float rgb[RC_GROUP][3];
    int gx[RC_GROUP], gy[RC_GROUP], ns = 0, i, k, q;
    for (i = 0; i < step * step; i++) {
        int qx = px + i % step, qy = py + i / step;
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
    rays_of_group(j, smp, ns, rays);
    if (vb)
        trace_vis(j, vb, smp, rays, ns, hits);
    else
        bvh_intersect_packet(j->bvh, rays, ns, 0.0f, hits);
    sh.n = 0;
    for (i = 0; i < ns; i++) {
        if (hits[i].tri < 0) {
            shade_sky(e, rays[i].d, rgb[i]);
            continue;
        }
        __builtin_prefetch(e->srec + hits[i].tri);
        if (e->smooth)
            __builtin_prefetch(e->tris + 3 * (size_t)hits[i].tri);
        sh.idx[sh.n] = i;
        sh.fx[sh.n] = (float)smp[i].fx;
        sh.fy[sh.n] = (float)smp[i].fy;
        sh.vis[sh.n] = -1.0f;
        sh.n++;
    }
    if (e->smooth)
        for (q = 0; q < sh.n; q++) {
            const int32_t *tv = e->tris + 3 * (size_t)hits[sh.idx[q]].tri;
            for (k = 0; k < 3; k++)
                __builtin_prefetch(e->rc->vn + 3 * (size_t)tv[k]);
        }
    shade_jobs(j, smp, rays, hits, &sh, nshadow);
    for (q = 0; q < sh.n; q++)
        for (k = 0; k < 3; k++)
            rgb[sh.idx[q]][k] = sh.rgb[q][k];
    for (i = 0; i < ns; i++) {
        uint8_t px8[4] = {0, 0, 0, 0};
        if (j->bufs->rgba && (j->composite || hits[i].tri >= 0)) {
            for (k = 0; k < 3; k++)
                px8[k] = to8(rgb[i][k]);
            px8[3] = 255;
        }
        put_pixel(j, gx[i], gy[i], px8, &hits[i]);
    }
}

/* One tile; its hits from the band buffer @p vb (the visibility pass) or,
 * NULL, from the BVH. */
static void render_tile(rjob *j, size_t tile, const vis_band *vb, uint64_t *nshadow)
{
    int tx = (int)(tile % (size_t)j->ntx), ty = (int)(tile / (size_t)j->ntx);
    int x0 = tx * RC_TILE, y0 = ty * RC_TILE;
    int x1 = TRS_MIN(x0 + RC_TILE, j->gw), y1 = TRS_MIN(y0 + RC_TILE, j->gh);
    int n = j->n, nn = n * n, px, py, k, step = j->step;
    const float inv = 1.0f / (float)nn;
    if (n == 1) {
        for (py = y0; py < y1; py += step)
            for (px = x0; px < x1; px += step)
                render_group1(j, px, py, x1, y1, vb, nshadow);
        return;
    }
    for (py = y0; py < y1; py += step)
        for (px = x0; px < x1; px += step) {
            rsample smp[RC_GROUP];
            bvh_ray rays[RC_GROUP];
            bvh_hit hits[RC_GROUP];
            rshade sh;
            float hit_rgb[RC_GROUP_PIX][3], all_rgb[RC_GROUP_PIX][3];
            int nhit[RC_GROUP_PIX], gx[RC_GROUP_PIX], gy[RC_GROUP_PIX], np = 0, ns = 0, i, p, q;
            bvh_hit centre[RC_GROUP_PIX];
            /* the group: step x step pixels of n x n samples each, from the
             * pattern of sample offsets within a group */
            for (i = 0; i < step * step; i++) {
                int qx = px + i % step, qy = py + i / step;
                if (qx >= x1 || qy >= y1)
                    continue;
                gx[np] = qx;
                gy[np] = qy;
                for (q = 0; q < nn; q++) {
                    const rsample *t = &j->pattern[i * nn + q];
                    smp[ns].fx = ((double)(px + j->ox) + t->fx) * j->scale;
                    smp[ns].fy = ((double)(py + j->oy) + t->fy) * j->scale;
                    smp[ns].centre = t->centre;
                    smp[ns].col = qx * n + t->col;
                    smp[ns].row = qy * n + t->row;
                    ns++;
                }
                nhit[np] = 0;
                centre[np].tri = -1;
                centre[np].t = INFINITY;
                for (k = 0; k < 3; k++)
                    hit_rgb[np][k] = all_rgb[np][k] = 0.0f;
                np++;
            }
            rays_of_group(j, smp, ns, rays);
            if (vb)
                trace_vis(j, vb, smp, rays, ns, hits);
            else
                bvh_intersect_packet(j->bvh, rays, ns, 0.0f, hits);
            sh.n = 0;
            for (p = 0; p < np; p++)
                pixel_jobs(j, smp, rays, hits, p * nn, nn, p, &sh, all_rgb[p], &centre[p], nshadow);
            {
                /* shading reads per-triangle data the traversal did not
                 * touch (the shading record, then the corners' normals): ask
                 * for it for all the group's jobs first so the misses overlap */
                const shade_env *e = j->env;
                for (q = 0; q < sh.n; q++) {
                    __builtin_prefetch(e->srec + hits[sh.idx[q]].tri);
                    if (e->smooth)
                        __builtin_prefetch(e->tris + 3 * (size_t)hits[sh.idx[q]].tri);
                }
                if (e->smooth)
                    for (q = 0; q < sh.n; q++) {
                        const int32_t *tv = e->tris + 3 * (size_t)hits[sh.idx[q]].tri;
                        for (k = 0; k < 3; k++)
                            __builtin_prefetch(e->rc->vn + 3 * (size_t)tv[k]);
                    }
            }
            shade_jobs(j, smp, rays, hits, &sh, nshadow);
            for (q = 0; q < sh.n; q++) {
                float w = (float)sh.cnt[q];
                p = sh.pix[q];
                nhit[p] += sh.cnt[q];
                for (k = 0; k < 3; k++) {
                    hit_rgb[p][k] += w * sh.rgb[q][k];
                    all_rgb[p][k] += w * sh.rgb[q][k];
                }
            }
            for (p = 0; p < np; p++) {
                uint8_t px8[4] = {0, 0, 0, 0};
                if (j->centre_ray && j->want_centre) {
                    bvh_ray ray;
                    ray_at(j, ((double)(gx[p] + j->ox) + 0.5) * j->scale, ((double)(gy[p] + j->oy) + 0.5) * j->scale,
                           &ray);
                    bvh_intersect(j->bvh, &ray, 0.0f, INFINITY, &centre[p]);
                }
                if (j->bufs->rgba) {
                    if (j->composite) {
                        for (k = 0; k < 3; k++)
                            px8[k] = to8(all_rgb[p][k] * inv);
                        px8[3] = 255;
                    } else if (nhit[p]) {
                        float in = 1.0f / (float)nhit[p];
                        for (k = 0; k < 3; k++)
                            px8[k] = to8(hit_rgb[p][k] * in);
                        px8[3] = to8((float)nhit[p] * inv);
                    }
                }
                put_pixel(j, gx[p], gy[p], px8, &centre[p]);
            }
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
