/* shade.c - shading of ray hits.  Texture footprints come from ray
 * differentials (Igehy 1999, "Tracing ray differentials"): the rays one
 * sample step to the right and down are intersected with the hit
 * triangle's plane, and their barycentrics give the uv derivatives that
 * drive mip level and anisotropy (texture.c); the same barycentric
 * derivatives give the screen-space distance to parcel-boundary edges for
 * outlines.  Lighting: Lambert + ambient from a sun at azimuth/altitude, with
 * optional shadow rays.  GPL-2.0-or-later. */
#include "shade.h"

#include <math.h>

/** Colour of stretch-less triangles in the STRETCH heat map. */
static const float SHADE_NEUTRAL[3] = {0.80f, 0.77f, 0.66f};
/** Colour and opacity of parcel outlines. */
static const float SHADE_OUTLINE[3] = {0.08f, 0.08f, 0.07f};
#define SHADE_OUTLINE_ALPHA 0.85f

static inline float dotf(const float a[3], const float b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void crossf(const float a[3], const float b[3], float o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static inline void normf(float v[3])
{
    float l = dotf(v, v);
    if (l > 0) {
        l = 1.0f / sqrtf(l);
        v[0] *= l;
        v[1] *= l;
        v[2] *= l;
    }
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
    float x;
    if (!(s == s)) {
        rgb[0] = SHADE_NEUTRAL[0];
        rgb[1] = SHADE_NEUTRAL[1];
        rgb[2] = SHADE_NEUTRAL[2];
        return;
    }
    x = smax > 1.0f ? (s - 1.0f) / (smax - 1.0f) : 0.0f;
    if (x < 0)
        x = 0;
    if (x > 1)
        x = 1;
    /* blue -> cyan -> green -> yellow -> red */
    if (x < 0.25f) {
        float f = x / 0.25f;
        rgb[0] = 0.15f, rgb[1] = 0.25f + 0.55f * f, rgb[2] = 0.90f;
    } else if (x < 0.5f) {
        float f = (x - 0.25f) / 0.25f;
        rgb[0] = 0.15f, rgb[1] = 0.80f, rgb[2] = 0.90f - 0.70f * f;
    } else if (x < 0.75f) {
        float f = (x - 0.5f) / 0.25f;
        rgb[0] = 0.15f + 0.80f * f, rgb[1] = 0.80f + 0.10f * f, rgb[2] = 0.20f;
    } else {
        float f = (x - 0.75f) / 0.25f;
        rgb[0] = 0.95f, rgb[1] = 0.90f - 0.70f * f, rgb[2] = 0.20f - 0.05f * f;
    }
}

float shade_shadow(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    const int32_t *tv = e->tris + 3 * (size_t)h->tri;
    const float *v0 = rc->vtx + 3 * (size_t)tv[0], *v1 = rc->vtx + 3 * (size_t)tv[1],
                *v2 = rc->vtx + 3 * (size_t)tv[2];
    float e1[3], e2[3], ng[3], so[3];
    bvh_ray sr;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = v1[k] - v0[k];
        e2[k] = v2[k] - v0[k];
    }
    crossf(e1, e2, ng);
    normf(ng);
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
    return bvh_occluded(rc->bvh, &sr, 0.0f, INFINITY) ? 0.0f : 1.0f;
}

void shade_hit(const shade_env *e, const bvh_ray *ray, const bvh_hit *h, const shade_film *film,
               float vis, float rgb[3], uint64_t *nshadow)
{
    const struct render_cache *rc = e->rc;
    int32_t t = h->tri;
    const int32_t *tv = e->tris + 3 * (size_t)t;
    const float *v0 = rc->vtx + 3 * (size_t)tv[0], *v1 = rc->vtx + 3 * (size_t)tv[1],
                *v2 = rc->vtx + 3 * (size_t)tv[2];
    float e1[3], e2[3], ng[3], ns[3], p[3], base[3];
    float b1 = h->b1, b2 = h->b2, b0 = 1.0f - b1 - b2;
    int32_t parcel = e->tri_parcel ? e->tri_parcel[t] : 0;
    const trs_image *img = NULL;
    int k, have_d = 0, textured;
    float pdx[3], pdy[3], bx1 = 0, bx2 = 0, by1 = 0, by2 = 0;
    uint8_t emask = rc->edge_mask && e->outlines ? rc->edge_mask[t] : 0;
    for (k = 0; k < 3; k++) {
        e1[k] = v1[k] - v0[k];
        e2[k] = v2[k] - v0[k];
        p[k] = ray->o[k] + h->t * ray->d[k];
    }
    crossf(e1, e2, ng);
    normf(ng);
    if (dotf(ng, ray->d) > 0) {
        ng[0] = -ng[0];
        ng[1] = -ng[1];
        ng[2] = -ng[2];
    }
    if (e->smooth) {
        const float *n0 = rc->vn + 3 * (size_t)tv[0], *n1 = rc->vn + 3 * (size_t)tv[1],
                    *n2 = rc->vn + 3 * (size_t)tv[2];
        for (k = 0; k < 3; k++)
            ns[k] = b0 * n0[k] + b1 * n1[k] + b2 * n2[k];
        normf(ns);
        if (dotf(ns, ng) < 0) {
            ns[0] = -ns[0];
            ns[1] = -ns[1];
            ns[2] = -ns[2];
        }
    } else {
        ns[0] = ng[0];
        ns[1] = ng[1];
        ns[2] = ng[2];
    }
    if (e->mode != TRS_SHADE_STRETCH && parcel >= 0 && (size_t)parcel < e->nparcels && e->uv)
        img = e->parcel_img[parcel];
    textured = e->mode != TRS_SHADE_STRETCH && (img || parcel < 0);
    if (textured || emask) {
        /* offsets q from the hit to where the rays one sample step right and
         * down meet the triangle's plane; barycentric deltas through the
         * in-plane gradients g1, g2 of b1, b2 */
        const cam_frame *c = film->cam;
        float dn = dotf(ray->d, ng), st = (float)film->step, dc[3];
        if (!c->ortho) {
            /* the sample's unnormalised direction, in float (a footprint) */
            float fx = (float)film->fx, fy = (float)film->fy;
            for (k = 0; k < 3; k++)
                dc[k] = c->D0f[k] + fx * c->Dxf[k] + fy * c->Dyf[k];
        }
        float d00 = dotf(e1, e1), d01 = dotf(e1, e2), d11 = dotf(e2, e2);
        float den = d00 * d11 - d01 * d01;
        if (dn != 0.0f && den > 0.0f) {
            float g1[3], g2[3], inv = 1.0f / den;
            int a;
            for (k = 0; k < 3; k++) {
                g1[k] = (d11 * e1[k] - d01 * e2[k]) * inv;
                g2[k] = (d00 * e2[k] - d01 * e1[k]) * inv;
            }
            have_d = 1;
            for (a = 0; a < 2; a++) {
                float *q = a ? pdy : pdx;
                if (c->ortho) {
                    /* parallel rays: the origin moves by one step on the ground */
                    float sh[3] = {0, 0, 0}, t2;
                    if (a)
                        sh[1] = -(float)((c->ext[3] - c->ext[1]) / c->H) * st;
                    else
                        sh[0] = (float)((c->ext[2] - c->ext[0]) / c->W) * st;
                    t2 = h->t - dotf(sh, ng) / dn;
                    for (k = 0; k < 3; k++)
                        q[k] = sh[k] + (t2 - h->t) * ray->d[k];
                } else {
                    const float *D = a ? c->Dyf : c->Dxf;
                    float d2[3], dn2, t2;
                    for (k = 0; k < 3; k++)
                        d2[k] = dc[k] + st * D[k];
                    dn2 = dotf(d2, ng);
                    if (dn2 == 0.0f) {
                        have_d = 0;
                        break;
                    }
                    t2 = h->t * dn / dn2;
                    for (k = 0; k < 3; k++)
                        q[k] = t2 * d2[k] - h->t * ray->d[k];
                }
            }
            if (have_d) {
                bx1 = b1 + dotf(g1, pdx);
                bx2 = b2 + dotf(g2, pdx);
                by1 = b1 + dotf(g1, pdy);
                by2 = b2 + dotf(g2, pdy);
            }
        }
    }
    if (e->mode == TRS_SHADE_STRETCH) {
        shade_heat(e->stretch ? e->stretch[t] : NAN, e->stretch_max, base);
    } else if (img) {
        const double *q = e->uv + 6 * (size_t)t;
        double du1 = q[2] - q[0], dv1 = q[3] - q[1], du2 = q[4] - q[0], dv2 = q[5] - q[1];
        double u = q[0] + b1 * du1 + b2 * du2, v = q[1] + b1 * dv1 + b2 * dv2;
        float dx[2] = {0, 0}, dy[2] = {0, 0}, c[4];
        if (have_d) {
            dx[0] = (float)((bx1 - b1) * du1 + (bx2 - b2) * du2);
            dx[1] = (float)((bx1 - b1) * dv1 + (bx2 - b2) * dv2);
            dy[0] = (float)((by1 - b1) * du1 + (by2 - b2) * du2);
            dy[1] = (float)((by1 - b1) * dv1 + (by2 - b2) * dv2);
        }
        tex_sample(img, u, v, dx, dy, e->max_aniso, c);
        base[0] = c[0];
        base[1] = c[1];
        base[2] = c[2];
    } else if (parcel < 0 && rc->ground.rgba) {
        float s = 1.0f / e->ground_repeat, c[4];
        float dx[2] = {0, 0}, dy[2] = {0, 0};
        if (have_d) {
            dx[0] = pdx[0] * s;
            dx[1] = pdx[1] * s;
            dy[0] = pdy[0] * s;
            dy[1] = pdy[1] * s;
        }
        tex_sample(&rc->ground, (double)p[0] * s, (double)p[1] * s, dx, dy, e->max_aniso, c);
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
        if (e->shadows && vis >= 0) {
            diff *= vis;
        } else if (e->shadows && diff > 0) {
            if (dotf(ng, e->sun) <= 0) {
                diff = 0;
            } else {
                bvh_ray sr;
                float so[3];
                for (k = 0; k < 3; k++)
                    so[k] = p[k] + e->shadow_eps * ng[k];
                bvh_ray_setup(&sr, so, e->sun);
                (*nshadow)++;
                if (bvh_occluded(rc->bvh, &sr, 0.0f, INFINITY))
                    diff = 0;
            }
        }
        light = e->ambient + (1.0f - e->ambient) * diff;
        for (k = 0; k < 3; k++)
            base[k] *= light;
    }
    if (emask && have_d) {
        /* distance in pixels to the nearest boundary edge; the line's
         * coverage of the pixel is taken analytically (a box pixel across a
         * straight edge), so outlines are smooth even at 1 spp */
        float bc[3] = {b0, b1, b2};
        float bxs[3] = {1.0f - bx1 - bx2, bx1, bx2}, bys[3] = {1.0f - by1 - by2, by1, by2};
        float dmin = INFINITY, cover;
        int i;
        for (i = 0; i < 3; i++) {
            float gx, gy, g, dpx;
            if (!(emask >> i & 1))
                continue;
            gx = bxs[i] - bc[i];
            gy = bys[i] - bc[i];
            g = sqrtf(gx * gx + gy * gy);
            if (!(g > 0))
                continue;
            dpx = bc[i] * (float)film->step / g;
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
    if (e->haze_per_m > 0) {
        float f = expf(-e->haze_per_m * h->t);
        for (k = 0; k < 3; k++)
            base[k] = base[k] * f + e->sky_hor[k] * (1.0f - f);
    }
    for (k = 0; k < 3; k++)
        rgb[k] = base[k];
}
