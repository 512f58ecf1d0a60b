/* shade.c - shading of ray hits.  Texture footprints come from ray
 * differentials (Igehy 1999, "Tracing ray differentials"): the rays one
 * sample step to the right and down are intersected with the hit
 * triangle's plane, and their barycentrics give the uv derivatives that
 * drive mip level and anisotropy (texture.c); the same barycentric
 * derivatives give the screen-space distance to parcel-boundary edges for
 * outlines.  Lighting: Lambert + ambient from a sun at azimuth/altitude, with
 * optional shadow rays.  Per-triangle data comes from the render cache's
 * shading records (normal, barycentric gradients, uv) and, for smooth
 * normals, the corners' normals beside them; shade_hits does the geometric
 * part for eight hits in AVX2 (shade8) or four in SSE (shade4, shade_hit4)
 * with the same operations as shade_hit, then lookups (eight at once in
 * tex_sample8 for shade8, four in tex_sample4 for shade4), light, outlines
 * and haze per lane (shade_finish).  GPL-2.0-or-later. */
#include "shade.h"

#include <math.h>
#include <immintrin.h>
#include <stddef.h>
#include <string.h>

/** Colour of stretch-less triangles in the STRETCH heat map. */
static const float SHADE_NEUTRAL[3] = {0.80f, 0.77f, 0.66f};
/** Colour and opacity of parcel outlines. */
static const float SHADE_OUTLINE[3] = {0.08f, 0.08f, 0.07f};
#define SHADE_OUTLINE_ALPHA 0.85f

static inline float dotf(const float a[3], const float b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

void shade_sky(const shade_env *e, const float d[3], float rgb[3])
{
    float s = d[2] > 0 ? sqrtf(d[2]) : 0.0f;
    int k;
    for (k = 0; k < 3; k++)
        rgb[k] = e->sky_hor[k] + s * (e->sky_top[k] - e->sky_hor[k]);
}

void shade_heat(float s, float smax, float rgb[3])
{
    if (!(s == s)) {
        rgb[0] = SHADE_NEUTRAL[0];
        rgb[1] = SHADE_NEUTRAL[1];
        rgb[2] = SHADE_NEUTRAL[2];
        return;
    }
    /* the one stretch colour scale (trs_stretch_colour), its top stop at smax */
    {
        uint8_t c[3];
        trs_stretch_colour(smax > 1.0f ? 1.0 + (s - 1.0) / (smax - 1.0) : (double)s, c);
        rgb[0] = c[0] / 255.0f, rgb[1] = c[1] / 255.0f, rgb[2] = c[2] / 255.0f;
    }
}

float shade_shadow(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, uint64_t *nshadow)
{
    const rc_srec *r = e->srec + h->tri;
    float ng[3], so[3];
    bvh_ray sr;
    int k;
    ng[0] = r->nx;
    ng[1] = r->ny;
    ng[2] = r->nz;
    if (dotf(ng, ray->d) > 0) {
        ng[0] = -ng[0];
        ng[1] = -ng[1];
        ng[2] = -ng[2];
    }
    if (dotf(ng, e->sun) <= 0)
        return 0.0f;
    for (k = 0; k < 3; k++)
        so[k] = ray->o[k] + h->t * ray->d[k] + e->shadow_eps * ng[k];
    bvh_ray_setup(&sr, so, e->sun);
    (*nshadow)++;
    return bvh_occluded(e->rc->bvh, &sr, 0.0f, INFINITY) ? 0.0f : 1.0f;
}

/* Offsets from the hit to where the rays one sample step to the right (qx)
 * and down (qy) meet the hit triangle's plane (unit normal n facing the
 * ray, dn = d . n < 0).  Returns 0 when an offset ray runs parallel to the
 * plane. */
static inline int film_offsets(const shade_film *film, const bvh_ray *ray, float th, float nx, float ny, float nz,
                               float dn, float qx[3], float qy[3])
{
    const cam_frame *c = film->cam;
    float st = (float)film->step;
    int k;
    if (c->ortho) {
        /* parallel rays: the origin moves by one step on the ground */
        float sx = (float)((c->ext[2] - c->ext[0]) / c->W) * st;
        float sy = -(float)((c->ext[3] - c->ext[1]) / c->H) * st;
        float tx = -sx * nx / dn, ty = -sy * ny / dn;
        for (k = 0; k < 3; k++) {
            qx[k] = tx * ray->d[k];
            qy[k] = ty * ray->d[k];
        }
        qx[0] += sx;
        qy[1] += sy;
        return 1;
    }
    {
        /* the sample's unnormalised direction (a footprint: float) */
        float fx = (float)film->fx, fy = (float)film->fy;
        float cx = c->D0f[0] + fx * c->Dxf[0] + fy * c->Dyf[0];
        float cy = c->D0f[1] + fx * c->Dxf[1] + fy * c->Dyf[1];
        float cz = c->D0f[2] + fx * c->Dxf[2] + fy * c->Dyf[2];
        float ax = cx + st * c->Dxf[0], ay = cy + st * c->Dxf[1], az = cz + st * c->Dxf[2];
        float bx = cx + st * c->Dyf[0], by = cy + st * c->Dyf[1], bz = cz + st * c->Dyf[2];
        float dna = ax * nx + ay * ny + az * nz, dnb = bx * nx + by * ny + bz * nz, sa, sb;
        if (dna == 0.0f || dnb == 0.0f)
            return 0;
        sa = th * dn / dna;
        sb = th * dn / dnb;
        qx[0] = sa * ax - th * ray->d[0];
        qx[1] = sa * ay - th * ray->d[1];
        qx[2] = sa * az - th * ray->d[2];
        qy[0] = sb * bx - th * ray->d[0];
        qy[1] = sb * by - th * ray->d[1];
        qy[2] = sb * bz - th * ray->d[2];
        return 1;
    }
}

/* The light on a hit, shared by shade_hit and shade_hit4 (the same
 * operations for both): ambient plus the Lambert term diff (>= 0) of the
 * shading normal, in shadow when the sun visibility vis says so, or (vis <
 * 0, shadows on) when a shadow ray from the hit *p (offset along the
 * geometric normal *n facing the ray) is blocked.  n and p by pointer: read
 * only for a shadow ray. */
static inline float sun_light(const shade_env *e, float diff, float vis, const float *nx, const float *ny,
                              const float *nz, const float *px, const float *py, const float *pz, uint64_t *nshadow)
{
    if (e->shadows && vis >= 0) {
        diff *= vis;
    } else if (e->shadows && diff > 0) {
        if (*nx * e->sun[0] + *ny * e->sun[1] + *nz * e->sun[2] <= 0) {
            diff = 0;
        } else {
            bvh_ray sr;
            float so[3];
            so[0] = *px + e->shadow_eps * *nx;
            so[1] = *py + e->shadow_eps * *ny;
            so[2] = *pz + e->shadow_eps * *nz;
            bvh_ray_setup(&sr, so, e->sun);
            (*nshadow)++;
            if (bvh_occluded(e->rc->bvh, &sr, 0.0f, INFINITY))
                diff = 0;
        }
    }
    return e->ambient + (1.0f - e->ambient) * diff;
}

/* A parcel outline over the base colour: the distance in pixels to the
 * nearest boundary edge in @p emask (where the barycentric bc of the
 * opposite corner is 0; gx, gy: bc's steps per sample step right and
 * down); the line's coverage of the pixel is taken analytically (a box
 * pixel across a straight edge), so outlines are smooth even at 1 spp. */
static void outline_blend(const shade_env *e, uint8_t emask, const float bc[3], const float gx[3], const float gy[3],
                          float step, float base[3])
{
    float dmin = INFINITY, cover;
    int i, k;
    for (i = 0; i < 3; i++) {
        float g, dpx;
        if (!(emask >> i & 1))
            continue;
        g = sqrtf(gx[i] * gx[i] + gy[i] * gy[i]);
        if (!(g > 0))
            continue;
        dpx = bc[i] * step / g;
        if (dpx < dmin)
            dmin = dpx;
    }
    cover = e->outline_half + 0.5f - dmin;
    if (cover > 0) {
        if (cover > 1)
            cover = 1;
        for (k = 0; k < 3; k++)
            base[k] += cover * SHADE_OUTLINE_ALPHA * (SHADE_OUTLINE[k] - base[k]);
    }
}

/* Distance haze towards the horizon colour at hit distance t. */
static void haze_blend(const shade_env *e, float t, float base[3])
{
    float f = expf(-e->haze_per_m * t);
    int k;
    for (k = 0; k < 3; k++)
        base[k] = base[k] * f + e->sky_hor[k] * (1.0f - f);
}

void shade_hit(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, const shade_film *film,
               float vis, float rgb[3], uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    const int32_t t = h->tri;
    const rc_srec *r = e->srec + t;
    const float th = h->t, b1 = h->b1, b2 = h->b2, b0 = 1.0f - b1 - b2;
    float nx = r->nx, ny = r->ny, nz = r->nz, dn, ns[3], p[3], base[3];
    float qx[3] = {0, 0, 0}, qy[3] = {0, 0, 0};
    float db1x = 0, db2x = 0, db1y = 0, db2y = 0; /* barycentric steps per sample step */
    const int32_t parcel = r->parcel;
    const trs_image *img = NULL;
    int k, have_d = 0, textured;
    const uint8_t emask = rc->edge_mask && e->outlines ? rc->edge_mask[t] : 0;
    for (k = 0; k < 3; k++)
        p[k] = ray->o[k] + th * ray->d[k];
    dn = ray->d[0] * nx + ray->d[1] * ny + ray->d[2] * nz;
    if (dn > 0) {
        nx = -nx;
        ny = -ny;
        nz = -nz;
        dn = -dn;
    }
    if (e->smooth) {
        const int32_t *tv = e->tris + 3 * (size_t)t;
        const float *n0 = e->cnorm ? e->cnorm + 9 * (size_t)t : rc->vn + 3 * (size_t)tv[0],
                    *n1 = e->cnorm ? n0 + 3 : rc->vn + 3 * (size_t)tv[1],
                    *n2 = e->cnorm ? n0 + 6 : rc->vn + 3 * (size_t)tv[2];
        float l;
        for (k = 0; k < 3; k++)
            ns[k] = b0 * n0[k] + b1 * n1[k] + b2 * n2[k];
        l = ns[0] * ns[0] + ns[1] * ns[1] + ns[2] * ns[2];
        if (l > 0) {
            l = 1.0f / sqrtf(l);
            if (ns[0] * nx + ns[1] * ny + ns[2] * nz < 0)
                l = -l;
            ns[0] *= l;
            ns[1] *= l;
            ns[2] *= l;
        } else {
            ns[0] = nx, ns[1] = ny, ns[2] = nz;
        }
    } else {
        ns[0] = nx, ns[1] = ny, ns[2] = nz;
    }
    if (e->mode != TRS_SHADE_STRETCH && parcel >= 0 && (size_t)parcel < e->nparcels && e->has_uv)
        img = e->parcel_img[parcel];
    textured = e->mode != TRS_SHADE_STRETCH && (img || parcel < 0);
    if ((textured || emask) && dn != 0.0f && film_offsets(film, ray, th, nx, ny, nz, dn, qx, qy)) {
        have_d = 1;
        db1x = r->g1x * qx[0] + r->g1y * qx[1] + r->g1z * qx[2];
        db2x = r->g2x * qx[0] + r->g2y * qx[1] + r->g2z * qx[2];
        db1y = r->g1x * qy[0] + r->g1y * qy[1] + r->g1z * qy[2];
        db2y = r->g2x * qy[0] + r->g2y * qy[1] + r->g2z * qy[2];
    }
    if (e->mode == TRS_SHADE_STRETCH) {
        shade_heat(e->stretch ? e->stretch[t] : NAN, e->stretch_max, base);
    } else if (img) {
        float u = r->u0 + b1 * r->du1 + b2 * r->du2, v = r->v0 + b1 * r->dv1 + b2 * r->dv2, c[4];
        float dx[2], dy[2];
        dx[0] = db1x * r->du1 + db2x * r->du2;
        dx[1] = db1x * r->dv1 + db2x * r->dv2;
        dy[0] = db1y * r->du1 + db2y * r->du2;
        dy[1] = db1y * r->dv1 + db2y * r->dv2;
        tex_sample(img, u, v, dx, dy, e->max_aniso, c);
        base[0] = c[0];
        base[1] = c[1];
        base[2] = c[2];
    } else if (parcel < 0 && rc->ground.rgba) {
        float s = 1.0f / e->ground_repeat, c[4];
        float dx[2], dy[2];
        dx[0] = qx[0] * s;
        dx[1] = qx[1] * s;
        dy[0] = qy[0] * s;
        dy[1] = qy[1] * s;
        tex_sample(&rc->ground, p[0] * s, p[1] * s, dx, dy, e->max_aniso, c);
        base[0] = c[0];
        base[1] = c[1];
        base[2] = c[2];
    } else {
        base[0] = e->neutral[0];
        base[1] = e->neutral[1];
        base[2] = e->neutral[2];
    }
    if (e->mode != TRS_SHADE_UNLIT) {
        float diff = dotf(ns, e->sun), light;
        if (diff < 0)
            diff = 0;
        light = sun_light(e, diff, vis, &nx, &ny, &nz, &p[0], &p[1], &p[2], nshadow);
        for (k = 0; k < 3; k++)
            base[k] *= light;
    }
    if (emask && have_d) {
        const float bc[3] = {b0, b1, b2};
        const float gx[3] = {-db1x - db2x, db1x, db2x}, gy[3] = {-db1y - db2y, db1y, db2y};
        outline_blend(e, emask, bc, gx, gy, (float)film->step, base);
    }
    if (e->haze_per_m > 0)
        haze_blend(e, th, base);
    for (k = 0; k < 3; k++)
        rgb[k] = base[k];
}

/* ---- four or eight hits at once --------------------------------------------- */

/* shade_hit4 / shade_hit8 read a record as four rows of four floats */
_Static_assert(sizeof(rc_srec) == 64 && offsetof(rc_srec, g1x) == 12 && offsetof(rc_srec, u0) == 36 &&
                   offsetof(rc_srec, parcel) == 60,
               "rc_srec: 16 floats in the order shade_hit4 transposes");
_Static_assert(offsetof(bvh_hit, t) == 0 && offsetof(bvh_hit, b1) == 4 && offsetof(bvh_hit, b2) == 8,
               "bvh_hit: t, b1, b2 first (shade_hit4 loads them as one row)");

/** Most hits one batch shades (shade_hit8's lanes). */
#define SHADE_LANES 8

/* What the vector part of a batch leaves for its per-lane part: lane kinds
 * (0 = parcel texture, 1 = ground texture, 2 = neutral, 3 = stretch heat
 * map, 4 = a padding lane, not shaded), the texture lookups' inputs, and
 * per lane the hit point, the geometric normal facing the ray, the Lambert
 * term, the light (no shadows), the barycentrics and their steps. */
typedef struct shade_lanes {
    _Alignas(32) float tu[SHADE_LANES], tv[SHADE_LANES], tdux[SHADE_LANES], tdvx[SHADE_LANES];
    _Alignas(32) float tduy[SHADE_LANES], tdvy[SHADE_LANES];
    _Alignas(32) float px[SHADE_LANES], py[SHADE_LANES], pz[SHADE_LANES], ok[SHADE_LANES];
    _Alignas(32) float nx[SHADE_LANES], ny[SHADE_LANES], nz[SHADE_LANES], diff[SHADE_LANES];
    _Alignas(32) float light[SHADE_LANES], b[3][SHADE_LANES], db[4][SHADE_LANES];
    const trs_image *ti[SHADE_LANES];
    int kind[SHADE_LANES];
} shade_lanes;

/* Lane kinds and textures of lanes [0, nl) of which [0, nreal) are real;
 * returns how many lanes look up a texture. */
static inline int lane_kinds(const shade_env *e, const rc_srec *const *r, int nl, int nreal, shade_lanes *L)
{
    int i, ntex = 0;
    for (i = 0; i < nl; i++) {
        const int32_t parcel = r[i]->parcel;
        const trs_image *img = NULL;
        L->ti[i] = NULL;
        if (i >= nreal) {
            L->kind[i] = 4;
            continue;
        }
        if (e->mode != TRS_SHADE_STRETCH && parcel >= 0 && (size_t)parcel < e->nparcels && e->has_uv)
            img = e->parcel_img[parcel];
        if (e->mode == TRS_SHADE_STRETCH) {
            L->kind[i] = 3;
        } else if (img) {
            L->kind[i] = 0;
            L->ti[i] = img;
        } else if (parcel < 0 && e->rc->ground.rgba) {
            L->kind[i] = 1;
            L->ti[i] = &e->rc->ground;
        } else {
            L->kind[i] = 2;
        }
        ntex += L->kind[i] <= 1;
    }
    return ntex;
}

/* The texture lookups of lanes l0 .. l0 + 3: four side by side where two or
 * more look one up (tex_sample4 / tex_sample4_fast give tex_sample's colours
 * bit for bit but for texture.h's case of an image without mips or over
 * 2^29 texels beside others), one at a time otherwise.  The fast mode looks
 * up all four lanes (a padding lane repeats a real one; its colour is not
 * used). */
static void lookups4(const shade_env *e, shade_lanes *L, int l0, float tc[][4])
{
    int i, ntex = 0, first = -1, lanes = 0;
    for (i = l0; i < l0 + 4; i++)
        if (L->kind[i] <= 1) {
            ntex++;
            lanes |= 1 << (i - l0);
            if (first < 0)
                first = i;
        }
    if (ntex > 1 && (e->max_aniso == -1 || e->max_aniso > 0)) {
        if (ntex < 4)
            for (i = l0; i < l0 + 4; i++)
                if (L->kind[i] > 1) { /* defined values in the unused lanes */
                    L->ti[i] = L->ti[first];
                    L->tu[i] = L->tu[first], L->tv[i] = L->tv[first], L->tdux[i] = L->tdux[first];
                    L->tdvx[i] = L->tdvx[first], L->tduy[i] = L->tduy[first], L->tdvy[i] = L->tdvy[first];
                }
        if (e->max_aniso == -1) /* the preview's fast filtering */
            tex_sample4_fast(L->ti + l0, L->tu + l0, L->tv + l0, L->tdux + l0, L->tdvx + l0, L->tduy + l0,
                             L->tdvy + l0, tc + l0);
        else
            tex_sample4(L->ti + l0, L->tu + l0, L->tv + l0, L->tdux + l0, L->tdvx + l0, L->tduy + l0,
                        L->tdvy + l0, e->max_aniso, lanes, tc + l0);
    } else if (ntex) {
        for (i = l0; i < l0 + 4; i++)
            if (L->kind[i] <= 1) {
                float dx[2], dy[2];
                dx[0] = L->tdux[i], dx[1] = L->tdvx[i], dy[0] = L->tduy[i], dy[1] = L->tdvy[i];
                tex_sample(L->ti[i], L->tu[i], L->tv[i], dx, dy, e->max_aniso, tc[i]);
            }
    }
}

/* The texture lookups of eight lanes: eight side by side (tex_sample8, the
 * same colours bit for bit, any max_aniso) where both halves look one up,
 * four at a time (lookups4) otherwise. */
static void lookups8(const shade_env *e, shade_lanes *L, float tc[][4])
{
    int i, ntex = 0, first = -1, lanes = 0;
    for (i = 0; i < 8; i++)
        if (L->kind[i] <= 1) {
            ntex++;
            lanes |= 1 << i;
            if (first < 0)
                first = i;
        }
    if (!(lanes & 15) || !(lanes >> 4)) {
        lookups4(e, L, 0, tc);
        lookups4(e, L, 4, tc);
        return;
    }
    if (ntex < 8)
        for (i = 0; i < 8; i++)
            if (L->kind[i] > 1) { /* defined values in the unused lanes */
                L->ti[i] = L->ti[first];
                L->tu[i] = L->tu[first], L->tv[i] = L->tv[first], L->tdux[i] = L->tdux[first];
                L->tdvx[i] = L->tdvx[first], L->tduy[i] = L->tduy[first], L->tdvy[i] = L->tdvy[first];
            }
    tex_sample8(L->ti, L->tu, L->tv, L->tdux, L->tdvx, L->tduy, L->tdvy, e->max_aniso, lanes, tc);
}

/* The per-lane part of a batch of nl lanes (4 or 8), the first nreal real:
 * lookups, then light, outlines and haze lane by lane (the operations of
 * shade_hit). */
static void shade_finish(const shade_env *e, float step, const bvh_hit *hits, const int *idx, shade_lanes *L,
                         int nl, int nreal, int ntex, const float *vis, float (*rgb)[3], uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    float tc[SHADE_LANES][4];
    int i, k;
    if (ntex) {
        if (nl == 8)
            lookups8(e, L, tc);
        else
            lookups4(e, L, 0, tc);
    }
    if (e->mode == TRS_SHADE_TEXTURE && !e->shadows && !(e->outlines && rc->edge_mask) && !(e->haze_per_m > 0)) {
        /* the default: texture or neutral colour times the light (kinds 0 to
         * 2; the same products as below) */
        for (i = 0; i < nreal; i++) {
            const float *c = L->kind[i] == 2 ? e->neutral : tc[i], light = L->light[i];
            rgb[i][0] = c[0] * light, rgb[i][1] = c[1] * light, rgb[i][2] = c[2] * light;
        }
        return;
    }
    for (i = 0; i < nreal; i++) {
        const int32_t t = hits[idx[i]].tri;
        float base[3];
        if (L->kind[i] == 3) {
            shade_heat(e->stretch ? e->stretch[t] : NAN, e->stretch_max, base);
        } else if (L->kind[i] == 2) {
            base[0] = e->neutral[0], base[1] = e->neutral[1], base[2] = e->neutral[2];
        } else {
            base[0] = tc[i][0], base[1] = tc[i][1], base[2] = tc[i][2];
        }
        if (e->mode != TRS_SHADE_UNLIT) {
            float light = e->shadows ? sun_light(e, L->diff[i], vis[i], &L->nx[i], &L->ny[i], &L->nz[i], &L->px[i],
                                                 &L->py[i], &L->pz[i], nshadow)
                                     : L->light[i];
            for (k = 0; k < 3; k++)
                base[k] *= light;
        }
        if (e->outlines && rc->edge_mask && rc->edge_mask[t] && L->ok[i] != 0.0f) {
            const float bc[3] = {L->b[0][i], L->b[1][i], L->b[2][i]};
            const float gx[3] = {-L->db[0][i] - L->db[1][i], L->db[0][i], L->db[1][i]};
            const float gy[3] = {-L->db[2][i] - L->db[3][i], L->db[2][i], L->db[3][i]};
            outline_blend(e, rc->edge_mask[t], bc, gx, gy, step, base);
        }
        if (e->haze_per_m > 0)
            haze_blend(e, hits[idx[i]].t, base);
        for (k = 0; k < 3; k++)
            rgb[i][k] = base[k];
    }
}

#define V4(x) _mm_set1_ps(x)
#define ADD _mm_add_ps
#define SUB _mm_sub_ps
#define MUL _mm_mul_ps
#define DIV _mm_div_ps

/* Lanes of four 4-float rows, transposed: out[c][lane] = row[lane][c]. */
static inline void load_t4(const float *r0, const float *r1, const float *r2, const float *r3, __m128 out[4])
{
    __m128 a = _mm_loadu_ps(r0), b = _mm_loadu_ps(r1), c = _mm_loadu_ps(r2), d = _mm_loadu_ps(r3);
    _MM_TRANSPOSE4_PS(a, b, c, d);
    out[0] = a, out[1] = b, out[2] = c, out[3] = d;
}

/* a ? -x : x per lane (a: all-ones mask) */
static inline __m128 negif(__m128 x, __m128 a)
{
    return _mm_xor_ps(x, _mm_and_ps(a, _mm_set1_ps(-0.0f)));
}

static inline __m128 dot3(__m128 ax, __m128 ay, __m128 az, __m128 bx, __m128 by, __m128 bz)
{
    return ADD(ADD(MUL(ax, bx), MUL(ay, by)), MUL(az, bz));
}

/* shade_hit4 on lanes of which the first nreal are real (the others copies,
 * neither looked up nor shaded) */
static void shade4(const shade_env *e, const cam_frame *c, float step, const bvh_ray *rays, const bvh_hit *hits,
                   const int idx[4], const float fx[4], const float fy[4], const float vis[4], float rgb[4][3],
                   int nreal, uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    const rc_srec *r[4];
    shade_lanes L;
    __m128 R[16], D[4], H[4], N0[4], N1[4], N2[4];
    __m128 nx, ny, nz, dn, flip, b0, px, py, pz, sx, sy, sz, ok;
    __m128 qxx, qxy, qxz, qyx, qyy, qyz, db1x, db2x, db1y, db2y, u, v, dux, dvx, duy, dvy, diff;
    int i, k, ntex;
    for (i = 0; i < 4; i++)
        r[i] = e->srec + hits[idx[i]].tri;
    for (k = 0; k < 4; k++)
        load_t4((const float *)(const void *)r[0] + 4 * k, (const float *)(const void *)r[1] + 4 * k,
                (const float *)(const void *)r[2] + 4 * k, (const float *)(const void *)r[3] + 4 * k, R + 4 * k);
    /* R: nx ny nz g1x | g1y g1z g2x g2y | g2z u0 v0 du1 | dv1 du2 dv2 parcel */
    /* d[0..2] and inv[0] of each ray; t, b1, b2, tri of each hit */
#define RAY_D(i) (const float *)(const void *)((const char *)&rays[idx[i]] + offsetof(bvh_ray, d))
#define HIT_T(i) (const float *)(const void *)&hits[idx[i]]
    load_t4(RAY_D(0), RAY_D(1), RAY_D(2), RAY_D(3), D);
    load_t4(HIT_T(0), HIT_T(1), HIT_T(2), HIT_T(3), H);
#undef RAY_D
#undef HIT_T
    /* H: t b1 b2 tri */
    b0 = SUB(SUB(V4(1.0f), H[1]), H[2]);
    px = ADD(V4(rays[idx[0]].o[0]), MUL(H[0], D[0]));
    py = ADD(V4(rays[idx[0]].o[1]), MUL(H[0], D[1]));
    pz = ADD(V4(rays[idx[0]].o[2]), MUL(H[0], D[2]));
    dn = dot3(D[0], D[1], D[2], R[0], R[1], R[2]);
    flip = _mm_cmpgt_ps(dn, _mm_setzero_ps());
    nx = negif(R[0], flip);
    ny = negif(R[1], flip);
    nz = negif(R[2], flip);
    dn = negif(dn, flip);
    if (e->smooth) {
        __m128 l, il, neg, big;
        if (e->cnorm) {
            /* the corners' normals beside the record: three rows of four */
            const float *cn[4];
            __m128 C[12];
            for (i = 0; i < 4; i++)
                cn[i] = e->cnorm + 9 * (size_t)hits[idx[i]].tri;
            for (k = 0; k < 3; k++)
                load_t4(cn[0] + 4 * k, cn[1] + 4 * k, cn[2] + 4 * k, cn[3] + 4 * k, C + 4 * k);
            N0[0] = C[0], N0[1] = C[1], N0[2] = C[2];
            N1[0] = C[3], N1[1] = C[4], N1[2] = C[5];
            N2[0] = C[6], N2[1] = C[7], N2[2] = C[8];
        } else {
            const int32_t *tv[4];
            for (i = 0; i < 4; i++)
                tv[i] = e->tris + 3 * (size_t)hits[idx[i]].tri;
            load_t4(rc->vn + 3 * (size_t)tv[0][0], rc->vn + 3 * (size_t)tv[1][0], rc->vn + 3 * (size_t)tv[2][0],
                    rc->vn + 3 * (size_t)tv[3][0], N0);
            load_t4(rc->vn + 3 * (size_t)tv[0][1], rc->vn + 3 * (size_t)tv[1][1], rc->vn + 3 * (size_t)tv[2][1],
                    rc->vn + 3 * (size_t)tv[3][1], N1);
            load_t4(rc->vn + 3 * (size_t)tv[0][2], rc->vn + 3 * (size_t)tv[1][2], rc->vn + 3 * (size_t)tv[2][2],
                    rc->vn + 3 * (size_t)tv[3][2], N2);
        }
        sx = ADD(ADD(MUL(b0, N0[0]), MUL(H[1], N1[0])), MUL(H[2], N2[0]));
        sy = ADD(ADD(MUL(b0, N0[1]), MUL(H[1], N1[1])), MUL(H[2], N2[1]));
        sz = ADD(ADD(MUL(b0, N0[2]), MUL(H[1], N1[2])), MUL(H[2], N2[2]));
        l = dot3(sx, sy, sz, sx, sy, sz);
        big = _mm_cmpgt_ps(l, _mm_setzero_ps());
        il = DIV(V4(1.0f), _mm_sqrt_ps(l));
        neg = _mm_cmplt_ps(dot3(sx, sy, sz, nx, ny, nz), _mm_setzero_ps());
        il = negif(il, neg);
        sx = _mm_blendv_ps(nx, MUL(sx, il), big);
        sy = _mm_blendv_ps(ny, MUL(sy, il), big);
        sz = _mm_blendv_ps(nz, MUL(sz, il), big);
    } else {
        sx = nx, sy = ny, sz = nz;
    }
    {
        /* film offsets (film_offsets, pinhole) */
        __m128 fxv = _mm_loadu_ps(fx), fyv = _mm_loadu_ps(fy), st = V4(step), cx, cy, cz, ax, ay, az, bx, by, bz;
        __m128 dna, dnb, sa, sb, t = H[0];
        cx = ADD(ADD(V4(c->D0f[0]), MUL(fxv, V4(c->Dxf[0]))), MUL(fyv, V4(c->Dyf[0])));
        cy = ADD(ADD(V4(c->D0f[1]), MUL(fxv, V4(c->Dxf[1]))), MUL(fyv, V4(c->Dyf[1])));
        cz = ADD(ADD(V4(c->D0f[2]), MUL(fxv, V4(c->Dxf[2]))), MUL(fyv, V4(c->Dyf[2])));
        ax = ADD(cx, MUL(st, V4(c->Dxf[0])));
        ay = ADD(cy, MUL(st, V4(c->Dxf[1])));
        az = ADD(cz, MUL(st, V4(c->Dxf[2])));
        bx = ADD(cx, MUL(st, V4(c->Dyf[0])));
        by = ADD(cy, MUL(st, V4(c->Dyf[1])));
        bz = ADD(cz, MUL(st, V4(c->Dyf[2])));
        dna = dot3(ax, ay, az, nx, ny, nz);
        dnb = dot3(bx, by, bz, nx, ny, nz);
        ok = _mm_and_ps(_mm_cmpneq_ps(dn, _mm_setzero_ps()),
                        _mm_and_ps(_mm_cmpneq_ps(dna, _mm_setzero_ps()), _mm_cmpneq_ps(dnb, _mm_setzero_ps())));
        sa = DIV(MUL(t, dn), dna);
        sb = DIV(MUL(t, dn), dnb);
        qxx = _mm_and_ps(ok, SUB(MUL(sa, ax), MUL(t, D[0])));
        qxy = _mm_and_ps(ok, SUB(MUL(sa, ay), MUL(t, D[1])));
        qxz = _mm_and_ps(ok, SUB(MUL(sa, az), MUL(t, D[2])));
        qyx = _mm_and_ps(ok, SUB(MUL(sb, bx), MUL(t, D[0])));
        qyy = _mm_and_ps(ok, SUB(MUL(sb, by), MUL(t, D[1])));
        qyz = _mm_and_ps(ok, SUB(MUL(sb, bz), MUL(t, D[2])));
    }
    db1x = _mm_and_ps(ok, dot3(R[3], R[4], R[5], qxx, qxy, qxz));
    db2x = _mm_and_ps(ok, dot3(R[6], R[7], R[8], qxx, qxy, qxz));
    db1y = _mm_and_ps(ok, dot3(R[3], R[4], R[5], qyx, qyy, qyz));
    db2y = _mm_and_ps(ok, dot3(R[6], R[7], R[8], qyx, qyy, qyz));
    u = ADD(ADD(R[9], MUL(H[1], R[11])), MUL(H[2], R[13]));
    v = ADD(ADD(R[10], MUL(H[1], R[12])), MUL(H[2], R[14]));
    dux = ADD(MUL(db1x, R[11]), MUL(db2x, R[13]));
    dvx = ADD(MUL(db1x, R[12]), MUL(db2x, R[14]));
    duy = ADD(MUL(db1y, R[11]), MUL(db2y, R[13]));
    dvy = ADD(MUL(db1y, R[12]), MUL(db2y, R[14]));
    diff = _mm_max_ps(dot3(sx, sy, sz, V4(e->sun[0]), V4(e->sun[1]), V4(e->sun[2])), _mm_setzero_ps());
    _mm_store_ps(L.px, px);
    _mm_store_ps(L.py, py);
    _mm_store_ps(L.pz, pz);
    _mm_store_ps(L.ok, ok);
    _mm_store_ps(L.nx, nx);
    _mm_store_ps(L.ny, ny);
    _mm_store_ps(L.nz, nz);
    _mm_store_ps(L.diff, diff);
    /* sun_light without shadows: the same operations */
    _mm_store_ps(L.light, ADD(V4(e->ambient), MUL(V4(1.0f - e->ambient), diff)));
    _mm_store_ps(L.b[0], b0);
    _mm_store_ps(L.b[1], H[1]);
    _mm_store_ps(L.b[2], H[2]);
    _mm_store_ps(L.db[0], db1x);
    _mm_store_ps(L.db[1], db2x);
    _mm_store_ps(L.db[2], db1y);
    _mm_store_ps(L.db[3], db2y);
    ntex = lane_kinds(e, r, 4, nreal, &L);
    if (ntex) {
        /* the lookups' inputs in vectors: uv and its derivatives on a
         * parcel, the ground position and offsets / ground_repeat on
         * outside land (the same products as one at a time); built in
         * registers and stored whole, so tex_sample4's vector loads
         * forward from the stores */
        const __m128 g = _mm_castsi128_ps(_mm_insert_epi32(
            _mm_insert_epi32(_mm_insert_epi32(_mm_cvtsi32_si128(-(L.kind[0] == 1)), -(L.kind[1] == 1), 1),
                             -(L.kind[2] == 1), 2),
            -(L.kind[3] == 1), 3));
        const __m128 gv = V4(1.0f / e->ground_repeat);
        _mm_store_ps(L.tu, _mm_blendv_ps(u, MUL(px, gv), g));
        _mm_store_ps(L.tv, _mm_blendv_ps(v, MUL(py, gv), g));
        _mm_store_ps(L.tdux, _mm_blendv_ps(dux, MUL(qxx, gv), g));
        _mm_store_ps(L.tdvx, _mm_blendv_ps(dvx, MUL(qxy, gv), g));
        _mm_store_ps(L.tduy, _mm_blendv_ps(duy, MUL(qyx, gv), g));
        _mm_store_ps(L.tdvy, _mm_blendv_ps(dvy, MUL(qyy, gv), g));
    }
    shade_finish(e, step, hits, idx, &L, 4, nreal, ntex, vis, rgb, nshadow);
}

void shade_hit4(const shade_env *e, const cam_frame *c, float step, const bvh_ray *rays, const bvh_hit *hits,
                const int idx[4], const float fx[4], const float fy[4], const float vis[4], float rgb[4][3],
                uint64_t *nshadow)
{
    shade4(e, c, step, rays, hits, idx, fx, fy, vis, rgb, 4, nshadow);
}

#undef V4
#undef ADD
#undef SUB
#undef MUL
#undef DIV

/* ---- eight at once: the same operations in AVX2 (no FMA; -std=c11 keeps
 * contraction off), so every colour is shade_hit4's and shade_hit's ---- */

#define SHADE_AVX2 __attribute__((target("avx2")))
#define V8(x) _mm256_set1_ps(x)
#define ADD8 _mm256_add_ps
#define SUB8 _mm256_sub_ps
#define MUL8 _mm256_mul_ps
#define DIV8 _mm256_div_ps

/* Eight 4-float rows, transposed: out[c][lane] = p[lane][c]. */
static inline SHADE_AVX2 void load_t8(const float *const p[8], __m256 out[4])
{
#define PAIR(i) _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(p[i])), _mm_loadu_ps(p[(i) + 4]), 1)
    const __m256 a = PAIR(0), b = PAIR(1), c = PAIR(2), d = PAIR(3);
#undef PAIR
    const __m256 t0 = _mm256_unpacklo_ps(a, b), t1 = _mm256_unpackhi_ps(a, b);
    const __m256 t2 = _mm256_unpacklo_ps(c, d), t3 = _mm256_unpackhi_ps(c, d);
    out[0] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    out[1] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    out[2] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    out[3] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
}

static inline SHADE_AVX2 __m256 negif8(__m256 x, __m256 a)
{
    return _mm256_xor_ps(x, _mm256_and_ps(a, _mm256_set1_ps(-0.0f)));
}

static inline SHADE_AVX2 __m256 dot3_8(__m256 ax, __m256 ay, __m256 az, __m256 bx, __m256 by, __m256 bz)
{
    return ADD8(ADD8(MUL8(ax, bx), MUL8(ay, by)), MUL8(az, bz));
}

/* shade4's eight-lane twin (the first nreal lanes real) */
static SHADE_AVX2 void shade8(const shade_env *e, const cam_frame *c, float step, const bvh_ray *rays,
                              const bvh_hit *hits, const int idx[8], const float fx[8], const float fy[8],
                              const float vis[8], float rgb[8][3], int nreal, uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    const rc_srec *r[8];
    const float *p[8];
    shade_lanes L;
    const __m256 zero = _mm256_setzero_ps();
    __m256 R[16], D[4], H[4];
    __m256 nx, ny, nz, dn, flip, b0, px, py, pz, sx, sy, sz, ok;
    __m256 qxx, qxy, qxz, qyx, qyy, qyz, db1x, db2x, db1y, db2y, u, v, dux, dvx, duy, dvy, diff;
    int i, k, ntex;
    for (i = 0; i < 8; i++)
        r[i] = e->srec + hits[idx[i]].tri;
    for (k = 0; k < 4; k++) {
        for (i = 0; i < 8; i++)
            p[i] = (const float *)(const void *)r[i] + 4 * k;
        load_t8(p, R + 4 * k);
    }
    /* R: nx ny nz g1x | g1y g1z g2x g2y | g2z u0 v0 du1 | dv1 du2 dv2 parcel */
    for (i = 0; i < 8; i++)
        p[i] = rays[idx[i]].d; /* d[0..2], inv[0] */
    load_t8(p, D);
    for (i = 0; i < 8; i++)
        p[i] = (const float *)(const void *)&hits[idx[i]]; /* t, b1, b2, tri */
    load_t8(p, H);
    b0 = SUB8(SUB8(V8(1.0f), H[1]), H[2]);
    px = ADD8(V8(rays[idx[0]].o[0]), MUL8(H[0], D[0]));
    py = ADD8(V8(rays[idx[0]].o[1]), MUL8(H[0], D[1]));
    pz = ADD8(V8(rays[idx[0]].o[2]), MUL8(H[0], D[2]));
    dn = dot3_8(D[0], D[1], D[2], R[0], R[1], R[2]);
    flip = _mm256_cmp_ps(dn, zero, _CMP_GT_OS);
    nx = negif8(R[0], flip);
    ny = negif8(R[1], flip);
    nz = negif8(R[2], flip);
    dn = negif8(dn, flip);
    if (e->smooth) {
        __m256 l, il, neg, big, C[12];
        if (e->cnorm) {
            /* the corners' normals beside the record: three rows of four */
            const float *cn[8];
            for (i = 0; i < 8; i++)
                cn[i] = e->cnorm + 9 * (size_t)hits[idx[i]].tri;
            for (k = 0; k < 3; k++) {
                for (i = 0; i < 8; i++)
                    p[i] = cn[i] + 4 * k;
                load_t8(p, C + 4 * k);
            }
        } else {
            int32_t tv[8][3];
            for (i = 0; i < 8; i++)
                memcpy(tv[i], e->tris + 3 * (size_t)hits[idx[i]].tri, sizeof tv[i]);
            for (k = 0; k < 3; k++) {
                __m256 N[4];
                for (i = 0; i < 8; i++)
                    p[i] = rc->vn + 3 * (size_t)tv[i][k];
                load_t8(p, N);
                C[3 * k] = N[0], C[3 * k + 1] = N[1], C[3 * k + 2] = N[2];
            }
        }
        /* C: corner 0 x y z, corner 1 x y z, corner 2 x y z */
        sx = ADD8(ADD8(MUL8(b0, C[0]), MUL8(H[1], C[3])), MUL8(H[2], C[6]));
        sy = ADD8(ADD8(MUL8(b0, C[1]), MUL8(H[1], C[4])), MUL8(H[2], C[7]));
        sz = ADD8(ADD8(MUL8(b0, C[2]), MUL8(H[1], C[5])), MUL8(H[2], C[8]));
        l = dot3_8(sx, sy, sz, sx, sy, sz);
        big = _mm256_cmp_ps(l, zero, _CMP_GT_OS);
        il = DIV8(V8(1.0f), _mm256_sqrt_ps(l));
        neg = _mm256_cmp_ps(dot3_8(sx, sy, sz, nx, ny, nz), zero, _CMP_LT_OS);
        il = negif8(il, neg);
        sx = _mm256_blendv_ps(nx, MUL8(sx, il), big);
        sy = _mm256_blendv_ps(ny, MUL8(sy, il), big);
        sz = _mm256_blendv_ps(nz, MUL8(sz, il), big);
    } else {
        sx = nx, sy = ny, sz = nz;
    }
    {
        /* film offsets (film_offsets, pinhole) */
        __m256 fxv = _mm256_loadu_ps(fx), fyv = _mm256_loadu_ps(fy), st = V8(step), cx, cy, cz, ax, ay, az, bx, by,
               bz;
        __m256 dna, dnb, sa, sb, t = H[0];
        cx = ADD8(ADD8(V8(c->D0f[0]), MUL8(fxv, V8(c->Dxf[0]))), MUL8(fyv, V8(c->Dyf[0])));
        cy = ADD8(ADD8(V8(c->D0f[1]), MUL8(fxv, V8(c->Dxf[1]))), MUL8(fyv, V8(c->Dyf[1])));
        cz = ADD8(ADD8(V8(c->D0f[2]), MUL8(fxv, V8(c->Dxf[2]))), MUL8(fyv, V8(c->Dyf[2])));
        ax = ADD8(cx, MUL8(st, V8(c->Dxf[0])));
        ay = ADD8(cy, MUL8(st, V8(c->Dxf[1])));
        az = ADD8(cz, MUL8(st, V8(c->Dxf[2])));
        bx = ADD8(cx, MUL8(st, V8(c->Dyf[0])));
        by = ADD8(cy, MUL8(st, V8(c->Dyf[1])));
        bz = ADD8(cz, MUL8(st, V8(c->Dyf[2])));
        dna = dot3_8(ax, ay, az, nx, ny, nz);
        dnb = dot3_8(bx, by, bz, nx, ny, nz);
        ok = _mm256_and_ps(_mm256_cmp_ps(dn, zero, _CMP_NEQ_UQ),
                           _mm256_and_ps(_mm256_cmp_ps(dna, zero, _CMP_NEQ_UQ), _mm256_cmp_ps(dnb, zero, _CMP_NEQ_UQ)));
        sa = DIV8(MUL8(t, dn), dna);
        sb = DIV8(MUL8(t, dn), dnb);
        qxx = _mm256_and_ps(ok, SUB8(MUL8(sa, ax), MUL8(t, D[0])));
        qxy = _mm256_and_ps(ok, SUB8(MUL8(sa, ay), MUL8(t, D[1])));
        qxz = _mm256_and_ps(ok, SUB8(MUL8(sa, az), MUL8(t, D[2])));
        qyx = _mm256_and_ps(ok, SUB8(MUL8(sb, bx), MUL8(t, D[0])));
        qyy = _mm256_and_ps(ok, SUB8(MUL8(sb, by), MUL8(t, D[1])));
        qyz = _mm256_and_ps(ok, SUB8(MUL8(sb, bz), MUL8(t, D[2])));
    }
    db1x = _mm256_and_ps(ok, dot3_8(R[3], R[4], R[5], qxx, qxy, qxz));
    db2x = _mm256_and_ps(ok, dot3_8(R[6], R[7], R[8], qxx, qxy, qxz));
    db1y = _mm256_and_ps(ok, dot3_8(R[3], R[4], R[5], qyx, qyy, qyz));
    db2y = _mm256_and_ps(ok, dot3_8(R[6], R[7], R[8], qyx, qyy, qyz));
    u = ADD8(ADD8(R[9], MUL8(H[1], R[11])), MUL8(H[2], R[13]));
    v = ADD8(ADD8(R[10], MUL8(H[1], R[12])), MUL8(H[2], R[14]));
    dux = ADD8(MUL8(db1x, R[11]), MUL8(db2x, R[13]));
    dvx = ADD8(MUL8(db1x, R[12]), MUL8(db2x, R[14]));
    duy = ADD8(MUL8(db1y, R[11]), MUL8(db2y, R[13]));
    dvy = ADD8(MUL8(db1y, R[12]), MUL8(db2y, R[14]));
    diff = _mm256_max_ps(dot3_8(sx, sy, sz, V8(e->sun[0]), V8(e->sun[1]), V8(e->sun[2])), zero);
    _mm256_store_ps(L.px, px);
    _mm256_store_ps(L.py, py);
    _mm256_store_ps(L.pz, pz);
    _mm256_store_ps(L.ok, ok);
    _mm256_store_ps(L.nx, nx);
    _mm256_store_ps(L.ny, ny);
    _mm256_store_ps(L.nz, nz);
    _mm256_store_ps(L.diff, diff);
    _mm256_store_ps(L.light, ADD8(V8(e->ambient), MUL8(V8(1.0f - e->ambient), diff)));
    _mm256_store_ps(L.b[0], b0);
    _mm256_store_ps(L.b[1], H[1]);
    _mm256_store_ps(L.b[2], H[2]);
    _mm256_store_ps(L.db[0], db1x);
    _mm256_store_ps(L.db[1], db2x);
    _mm256_store_ps(L.db[2], db1y);
    _mm256_store_ps(L.db[3], db2y);
    ntex = lane_kinds(e, r, 8, nreal, &L);
    if (ntex) {
        /* the lookups' inputs, as shade4 */
        const __m256 g = _mm256_castsi256_ps(_mm256_setr_epi32(-(L.kind[0] == 1), -(L.kind[1] == 1), -(L.kind[2] == 1),
                                                               -(L.kind[3] == 1), -(L.kind[4] == 1), -(L.kind[5] == 1),
                                                               -(L.kind[6] == 1), -(L.kind[7] == 1)));
        const __m256 gv = V8(1.0f / e->ground_repeat);
        _mm256_store_ps(L.tu, _mm256_blendv_ps(u, MUL8(px, gv), g));
        _mm256_store_ps(L.tv, _mm256_blendv_ps(v, MUL8(py, gv), g));
        _mm256_store_ps(L.tdux, _mm256_blendv_ps(dux, MUL8(qxx, gv), g));
        _mm256_store_ps(L.tdvx, _mm256_blendv_ps(dvx, MUL8(qxy, gv), g));
        _mm256_store_ps(L.tduy, _mm256_blendv_ps(duy, MUL8(qyx, gv), g));
        _mm256_store_ps(L.tdvy, _mm256_blendv_ps(dvy, MUL8(qyy, gv), g));
    }
    shade_finish(e, step, hits, idx, &L, 8, nreal, ntex, vis, rgb, nshadow);
}

#undef V8
#undef ADD8
#undef SUB8
#undef MUL8
#undef DIV8

void shade_hits(const shade_env *e, const cam_frame *c, float step, const bvh_ray *rays, const bvh_hit *hits, int n,
                const int *idx, const float *fx, const float *fy, const float *vis, float (*rgb)[3],
                uint64_t *nshadow)
{
    const int w = tex_simd_level() >= TEX_SIMD_AVX2 ? 8 : 4;
    int q, i;
    for (q = 0; q < n; q += w) {
        const int m = n - q < w ? n - q : w;
        if (m == 8) {
            shade8(e, c, step, rays, hits, idx + q, fx + q, fy + q, vis + q, rgb + q, 8, nshadow);
            continue;
        }
        if (m == 4) {
            shade4(e, c, step, rays, hits, idx + q, fx + q, fy + q, vis + q, rgb + q, 4, nshadow);
            continue;
        }
        {
            /* the last few jobs: lanes past them repeat the first */
            int pidx[SHADE_LANES];
            _Alignas(32) float pfx[SHADE_LANES], pfy[SHADE_LANES], pvis[SHADE_LANES];
            float prgb[SHADE_LANES][3];
            const int nl = m > 4 ? 8 : 4;
            for (i = 0; i < nl; i++) {
                const int s = q + (i < m ? i : 0);
                pidx[i] = idx[s], pfx[i] = fx[s], pfy[i] = fy[s], pvis[i] = vis[s];
            }
            if (nl == 8)
                shade8(e, c, step, rays, hits, pidx, pfx, pfy, pvis, prgb, m, nshadow);
            else
                shade4(e, c, step, rays, hits, pidx, pfx, pfy, pvis, prgb, m, nshadow);
            memcpy(rgb + q, prgb, (size_t)m * sizeof *prgb);
        }
    }
}
