/* metrics.c - texture distortion metrics and SNR_rms.
 *
 * Texture stretch follows Sander, Snyder, Gortler & Hoppe, "Texture
 * mapping progressive meshes", SIGGRAPH 2001: for the affine map S from
 * texture space to the surface on a triangle, with singular values
 * Gamma >= gamma, L2 = sqrt((Gamma^2 + gamma^2) / 2) and Linf = Gamma;
 * the mesh's L2 is the square root of the surface-area-weighted mean of
 * the triangles' squared L2, after scaling the texture so that its area
 * equals the surface area (so 1 means isometric).  Angle distortion is
 * (Gamma/gamma + gamma/Gamma)/2 (1 = conformal), area distortion
 * (Gamma*gamma + 1/(Gamma*gamma))/2 (1 = area-preserving).
 * SNR_rms as in the seed paper: sqrt(sum ref^2 / sum (ref - test)^2).
 * GPL-2.0-or-later. */
#include "metrics.h"

#include <math.h>
#include <string.h>

/** Surfaces (components) whose accumulators live on the stack. */
#define METRICS_STACK_COMPS 64

void metrics_tri_sv(const double p[9], const double q[6], double *smax, double *smin,
                    double *uv_area, double *area3d)
{
    double s1 = q[0], t1 = q[1], s2 = q[2], t2 = q[3], s3 = q[4], t3 = q[5];
    double a2 = (s2 - s1) * (t3 - t1) - (s3 - s1) * (t2 - t1); /* 2 * signed area */
    double e1[3], e2[3], cr[3], ss[3], st[3], a, b, c, disc;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = p[3 + k] - p[k];
        e2[k] = p[6 + k] - p[k];
    }
    cr[0] = e1[1] * e2[2] - e1[2] * e2[1];
    cr[1] = e1[2] * e2[0] - e1[0] * e2[2];
    cr[2] = e1[0] * e2[1] - e1[1] * e2[0];
    *area3d = 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
    *uv_area = 0.5 * a2;
    if (a2 == 0.0 || !isfinite(a2)) {
        *smax = *smin = INFINITY;
        return;
    }
    for (k = 0; k < 3; k++) {
        ss[k] = (p[k] * (t2 - t3) + p[3 + k] * (t3 - t1) + p[6 + k] * (t1 - t2)) / a2;
        st[k] = (p[k] * (s3 - s2) + p[3 + k] * (s1 - s3) + p[6 + k] * (s2 - s1)) / a2;
    }
    a = ss[0] * ss[0] + ss[1] * ss[1] + ss[2] * ss[2];
    b = ss[0] * st[0] + ss[1] * st[1] + ss[2] * st[2];
    c = st[0] * st[0] + st[1] * st[1] + st[2] * st[2];
    disc = sqrt((a - c) * (a - c) + 4.0 * b * b);
    *smax = sqrt(0.5 * (a + c + disc));
    *smin = sqrt(fmax(0.0, 0.5 * (a + c - disc)));
}

static void tri_corners(const double *xyz, const int32_t *t, double p[9])
{
    int k, d;
    for (k = 0; k < 3; k++)
        for (d = 0; d < 3; d++)
            p[3 * k + d] = xyz[3 * (size_t)t[k] + d];
}

/* Signed area of the triangle seen from above (+z), times 2. */
static double xy_area2(const double p[9])
{
    return (p[3] - p[0]) * (p[7] - p[1]) - (p[6] - p[0]) * (p[4] - p[1]);
}

int metrics_distortion(trs_ctx *ctx, const double *xyz, size_t nt, const int32_t *tri,
                       const double *uv, const int32_t *comp, trs_distortion *out,
                       double *tri_sv)
{
    double stack_acc[3 * METRICS_STACK_COMPS];
    double *acc = stack_acc; /* per surface: surface area, |uv area|, oriented uv area */
    size_t ncomp = 1, t;
    double wsum = 0, l2sum = 0, angsum = 0, arsum = 0, linf = 0;
    memset(out, 0, sizeof *out);
    out->triangles = nt;
    if (comp)
        for (t = 0; t < nt; t++)
            if (comp[t] >= 0 && (size_t)comp[t] + 1 > ncomp)
                ncomp = (size_t)comp[t] + 1;
    if (ncomp > METRICS_STACK_COMPS) {
        acc = trs_calloc(3 * ncomp, sizeof *acc);
        if (!acc)
            return trs_err(ctx, TRS_ERR_NOMEM, "distortion metrics: out of memory (%zu surfaces)", ncomp);
    } else {
        memset(stack_acc, 0, sizeof stack_acc);
    }
    /* pass 1: per-surface areas and orientation */
    for (t = 0; t < nt; t++) {
        double p[9], smax, smin, auv, a3;
        size_t c = comp && comp[t] >= 0 ? (size_t)comp[t] : 0;
        tri_corners(xyz, tri + 3 * t, p);
        metrics_tri_sv(p, uv + 6 * t, &smax, &smin, &auv, &a3);
        acc[3 * c] += a3;
        acc[3 * c + 1] += fabs(auv);
        acc[3 * c + 2] += xy_area2(p) < 0 ? -auv : auv;
    }
    /* pass 2: scaled singular values */
    for (t = 0; t < nt; t++) {
        double p[9], smax, smin, auv, a3, k, o, l2sq;
        size_t c = comp && comp[t] >= 0 ? (size_t)comp[t] : 0;
        int mirrored = acc[3 * c + 2] < 0;
        tri_corners(xyz, tri + 3 * t, p);
        metrics_tri_sv(p, uv + 6 * t, &smax, &smin, &auv, &a3);
        o = xy_area2(p) < 0 ? -auv : auv;
        if (mirrored)
            out->mirrored++;
        if (mirrored ? o >= 0 : o <= 0)
            out->flipped++;
        k = acc[3 * c] > 0 && acc[3 * c + 1] > 0 ? sqrt(acc[3 * c + 1] / acc[3 * c]) : 1.0;
        smax *= k;
        smin *= k;
        if (tri_sv) {
            tri_sv[2 * t] = smax;
            tri_sv[2 * t + 1] = smin;
        }
        if (a3 <= 0)
            continue;
        l2sq = 0.5 * (smax * smax + smin * smin);
        wsum += a3;
        l2sum += a3 * l2sq;
        angsum += a3 * (smin > 0 ? 0.5 * (smax / smin + smin / smax) : INFINITY);
        arsum += a3 * (smin > 0 ? 0.5 * (smax * smin + 1.0 / (smax * smin)) : INFINITY);
        if (!(smax <= linf))
            linf = smax;
    }
    out->surface_area = wsum;
    if (wsum > 0) {
        out->l2_stretch = sqrt(l2sum / wsum);
        out->angle_distortion = angsum / wsum;
        out->area_distortion = arsum / wsum;
        out->linf_stretch = linf;
    } else {
        out->l2_stretch = out->angle_distortion = out->area_distortion = NAN;
        out->linf_stretch = NAN;
    }
    if (acc != stack_acc)
        trs_mfree(acc);
    return TRS_OK;
}

void metrics_combine(size_t n, const trs_distortion *parts, trs_distortion *out)
{
    double w = 0, l2 = 0, ang = 0, ar = 0, linf = 0;
    size_t i;
    memset(out, 0, sizeof *out);
    for (i = 0; i < n; i++) {
        const trs_distortion *d = &parts[i];
        out->flipped += d->flipped;
        out->mirrored += d->mirrored;
        out->triangles += d->triangles;
        if (!(d->surface_area > 0))
            continue;
        w += d->surface_area;
        l2 += d->surface_area * d->l2_stretch * d->l2_stretch;
        ang += d->surface_area * d->angle_distortion;
        ar += d->surface_area * d->area_distortion;
        if (!(d->linf_stretch <= linf))
            linf = d->linf_stretch;
    }
    out->surface_area = w;
    if (w > 0) {
        out->l2_stretch = sqrt(l2 / w);
        out->angle_distortion = ang / w;
        out->area_distortion = ar / w;
        out->linf_stretch = linf;
    } else {
        out->l2_stretch = out->angle_distortion = out->area_distortion = NAN;
        out->linf_stretch = NAN;
    }
}

double metrics_snr_rms(size_t n, const double *ref, const double *test, const uint8_t *mask)
{
    double num = 0, den = 0;
    size_t i;
    for (i = 0; i < n; i++) {
        double d;
        if (mask && !mask[i])
            continue;
        d = ref[i] - test[i];
        num += ref[i] * ref[i];
        den += d * d;
    }
    if (den == 0)
        return INFINITY;
    return sqrt(num / den);
}
