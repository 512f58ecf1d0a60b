/* flatten.c - per-parcel texture coordinates.
 *
 * Surface flattening as in the seed method: geodesic distances by fast
 * marching (Kimmel & Sethian 1998, fmm.c), a planar embedding by classical
 * or landmark MDS (Torgerson 1952; de Silva & Tenenbaum 2004, mds.c), then
 * local/global ARAP refinement (Liu et al. 2008, arap.c).  The embedding is
 * made orientation-preserving (reflected when MDS returns the mirror
 * image), then placed on the surface's horizontal coordinates by the best
 * rotation + translation (weighted orthogonal Procrustes without
 * reflection, Kabsch 1976 in 2D) so that map north points to texture +v.
 * The baseline is top-down projection (u, v from x, y).
 * GPL-2.0-or-later. */
#include "flatten.h"
#include "fmm.h"
#include "mds.h"
#include "metrics.h"

#include <math.h>
#include <string.h>


/** Refined L2 stretch above which (or any flipped triangle left) the
 *  refinement is also run from the projection and the better kept. */
#define FLAT_RETRY_L2 1.02

void flat_result_destroy(flat_result *r)
{
    if (!r)
        return;
    trs_mfree(r->uv);
    trs_mfree(r->tri_component);
    trs_mfree(r);
}

/* Twice the signed area of triangle t in a 2D array (stride 2) or in the
 * x, y of a 3D array (stride 3). */
static double area2(const double *c, size_t stride, const int32_t *tv)
{
    const double *a = c + stride * (size_t)tv[0], *b = c + stride * (size_t)tv[1],
                 *d = c + stride * (size_t)tv[2];
    return (b[0] - a[0]) * (d[1] - a[1]) - (d[0] - a[0]) * (b[1] - a[1]);
}

static double area3d(const double *xyz, const int32_t *tv)
{
    const double *a = xyz + 3 * (size_t)tv[0], *b = xyz + 3 * (size_t)tv[1],
                 *c = xyz + 3 * (size_t)tv[2];
    double e1[3], e2[3], x, y, z;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = b[k] - a[k];
        e2[k] = c[k] - a[k];
    }
    x = e1[1] * e2[2] - e1[2] * e2[1];
    y = e1[2] * e2[0] - e1[0] * e2[2];
    z = e1[0] * e2[1] - e1[1] * e2[0];
    return 0.5 * sqrt(x * x + y * y + z * z);
}

/* Oriented UV area (relative to each triangle's winding seen from above). */
static double oriented_area(size_t nt, const int32_t *tri, const double *xyz, const double *uv)
{
    double s = 0;
    size_t t;
    for (t = 0; t < nt; t++) {
        double a = area2(uv, 2, tri + 3 * t);
        s += area2(xyz, 3, tri + 3 * t) < 0 ? -a : a;
    }
    return s;
}

/* Exact isometric layout of a single triangle (CCW). */
static void layout_triangle(const double *xyz, const int32_t *tv, double *uv)
{
    const double *p0 = xyz + 3 * (size_t)tv[0], *p1 = xyz + 3 * (size_t)tv[1],
                 *p2 = xyz + 3 * (size_t)tv[2];
    double e1[3], e2[3], l1, d, a2;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = p1[k] - p0[k];
        e2[k] = p2[k] - p0[k];
    }
    l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    d = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
    a2 = 2.0 * area3d(xyz, tv);
    memset(uv, 0, 6 * sizeof *uv);
    uv[2 * tv[1]] = l1;
    if (l1 > 0) {
        uv[2 * tv[2]] = d / l1;
        uv[2 * tv[2] + 1] = a2 / l1;
    }
}

/* Move uv (2 per vertex) by the best rotation + translation onto the x, y
 * of xyz, weighting vertices by their share of the surface area. */
static int procrustes_to_xy(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                            const int32_t *tri, double *uv)
{
    double *w = trs_calloc(nv, sizeof *w);
    double ws = 0, ce[2] = {0, 0}, cq[2] = {0, 0}, sd = 0, sx = 0, th, cs, sn;
    size_t t, v;
    if (!w)
        return trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
    for (t = 0; t < nt; t++) {
        double a = area3d(xyz, tri + 3 * t) / 3.0;
        int k;
        for (k = 0; k < 3; k++)
            w[tri[3 * t + k]] += a;
    }
    for (v = 0; v < nv; v++)
        ws += w[v];
    if (!(ws > 0)) {
        for (v = 0; v < nv; v++)
            w[v] = 1.0;
        ws = (double)nv;
    }
    for (v = 0; v < nv; v++) {
        ce[0] += w[v] * uv[2 * v];
        ce[1] += w[v] * uv[2 * v + 1];
        cq[0] += w[v] * xyz[3 * v];
        cq[1] += w[v] * xyz[3 * v + 1];
    }
    ce[0] /= ws;
    ce[1] /= ws;
    cq[0] /= ws;
    cq[1] /= ws;
    for (v = 0; v < nv; v++) {
        double ex = uv[2 * v] - ce[0], ey = uv[2 * v + 1] - ce[1];
        double qx = xyz[3 * v] - cq[0], qy = xyz[3 * v + 1] - cq[1];
        sd += w[v] * (ex * qx + ey * qy);
        sx += w[v] * (ex * qy - ey * qx);
    }
    th = (sd == 0 && sx == 0) ? 0.0 : atan2(sx, sd);
    cs = cos(th);
    sn = sin(th);
    for (v = 0; v < nv; v++) {
        double ex = uv[2 * v] - ce[0], ey = uv[2 * v + 1] - ce[1];
        uv[2 * v] = cs * ex - sn * ey + cq[0];
        uv[2 * v + 1] = sn * ex + cs * ey + cq[1];
    }
    trs_mfree(w);
    return TRS_OK;
}

static void rotate_and_scale(size_t nv, double *uv, double azimuth, const trs_flatten_opts *o)
{
    size_t v;
    if (isfinite(azimuth) && azimuth != 0) {
        /* counter-clockwise by the azimuth: the ground direction of bearing
         * azimuth, (sin a, cos a), becomes +v */
        double a = azimuth * (TRS_PI / 180.0), cs = cos(a), sn = sin(a);
        for (v = 0; v < nv; v++) {
            double x = uv[2 * v], y = uv[2 * v + 1];
            uv[2 * v] = cs * x - sn * y;
            uv[2 * v + 1] = sn * x + cs * y;
        }
    }
    if (o->scale == TRS_SCALE_METRIC) {
        double k = 1.0 / o->metres_per_repeat;
        for (v = 0; v < 2 * nv; v++)
            uv[v] *= k;
    } else {
        double bb[4] = {INFINITY, INFINITY, -INFINITY, -INFINITY}, w, h, s;
        for (v = 0; v < nv; v++) {
            bb[0] = fmin(bb[0], uv[2 * v]);
            bb[1] = fmin(bb[1], uv[2 * v + 1]);
            bb[2] = fmax(bb[2], uv[2 * v]);
            bb[3] = fmax(bb[3], uv[2 * v + 1]);
        }
        w = bb[2] - bb[0];
        h = bb[3] - bb[1];
        s = fmax(w, h);
        s = s > 0 ? 1.0 / s : 0.0;
        for (v = 0; v < nv; v++) {
            uv[2 * v] = (uv[2 * v] - bb[0]) * s + 0.5 * (1.0 - w * s);
            uv[2 * v + 1] = (uv[2 * v + 1] - bb[1]) * s + 0.5 * (1.0 - h * s);
        }
    }
}

int flat_surface(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                 const trs_flatten_opts *opts, double azimuth, double *uv, trs_progress *prog,
                 flat_stats *st)
{
    flat_stats s;
    double *p = NULL, c[3] = {0, 0, 0}, bb[6];
    size_t v, t;
    int rc = TRS_OK, nth = trs_ctx_nthreads(ctx);
    memset(&s, 0, sizeof s);
    if (nv == 0)
        goto out;
    if (opts->method == TRS_MAP_PROJECTION || nt == 0) {
        for (v = 0; v < nv; v++) {
            uv[2 * v] = xyz[3 * v];
            uv[2 * v + 1] = xyz[3 * v + 1];
        }
        goto place;
    }
    /* work centred on the bounding box for precision */
    p = trs_mallocarray(3 * nv, sizeof *p);
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
    bb[0] = bb[1] = bb[2] = INFINITY;
    bb[3] = bb[4] = bb[5] = -INFINITY;
    for (v = 0; v < nv; v++) {
        int k;
        for (k = 0; k < 3; k++) {
            bb[k] = fmin(bb[k], xyz[3 * v + k]);
            bb[3 + k] = fmax(bb[3 + k], xyz[3 * v + k]);
        }
    }
    for (v = 0; v < 3; v++)
        c[v] = 0.5 * (bb[v] + bb[3 + v]);
    for (v = 0; v < nv; v++) {
        p[3 * v] = xyz[3 * v] - c[0];
        p[3 * v + 1] = xyz[3 * v + 1] - c[1];
        p[3 * v + 2] = xyz[3 * v + 2] - c[2];
    }
    if (nt == 1 && nv == 3) {
        layout_triangle(p, tri, uv);
        s.embedding = 2;
        if (oriented_area(nt, tri, p, uv) < 0) {
            for (v = 0; v < nv; v++)
                uv[2 * v] = -uv[2 * v];
            s.reflected = 1;
        }
    } else {
        fmm_mesh *m = NULL;
        double t0 = trs_now_seconds(), a3 = 0, auv, k;
        trs_progress sub = prog ? trs_progress_sub(prog, 0.0, 0.6) : (trs_progress){0};
        rc = fmm_mesh_create(ctx, nv, p, nt, tri, &m);
        if (!rc)
            rc = mds_embed_mesh(ctx, m, nv, ctx->mem_budget, opts->landmarks, nth, uv,
                                prog ? &sub : NULL);
        fmm_mesh_destroy(m);
        s.mds_s = trs_now_seconds() - t0;
        if (rc == TRS_ERR_NUMERIC || rc == TRS_ERR_INPUT) {
            trs_warn(ctx, "flatten: MDS failed (%s); starting from the projection", ctx->errmsg);
            ctx->errmsg[0] = 0;
            rc = TRS_OK;
            for (v = 0; v < nv; v++) {
                uv[2 * v] = p[3 * v];
                uv[2 * v + 1] = p[3 * v + 1];
            }
            s.embedding = 3;
        } else if (rc) {
            goto out;
        } else {
            s.embedding = 1;
        }
        for (v = 0; v < 2 * nv; v++)
            if (!isfinite(uv[v])) { /* unreachable vertex: should not happen on a connected surface */
                rc = trs_err(ctx, TRS_ERR_NUMERIC, "flatten: non-finite embedding at vertex %zu",
                             v / 2);
                goto out;
            }
        if (oriented_area(nt, tri, p, uv) < 0) {
            for (v = 0; v < nv; v++)
                uv[2 * v] = -uv[2 * v];
            s.reflected = 1;
        }
        /* scale so that the UV area equals the surface area (MDS shrinks) */
        for (t = 0; t < nt; t++)
            a3 += area3d(p, tri + 3 * t);
        auv = fabs(oriented_area(nt, tri, p, uv)) * 0.5;
        k = auv > 0 && a3 > 0 ? sqrt(a3 / auv) : 1.0;
        for (v = 0; v < 2 * nv; v++)
            uv[v] *= k;
        if (opts->refine > 0) {
            trs_progress sub2 = prog ? trs_progress_sub(prog, 0.6, 1.0) : (trs_progress){0};
            t0 = trs_now_seconds();
            rc = arap_refine(ctx, nv, p, nt, tri, uv, opts->refine, nth, prog ? &sub2 : NULL,
                             &s.arap);
            s.refine_s = trs_now_seconds() - t0;
            if (rc == TRS_ERR_NUMERIC) { /* degenerate surface: keep the embedding */
                trs_warn(ctx, "flatten: refinement skipped (%s)", ctx->errmsg);
                ctx->errmsg[0] = 0;
                rc = TRS_OK;
            } else if (!rc && (s.arap.flipped_end > 0 || !(s.arap.l2_end <= FLAT_RETRY_L2))) {
                /* MDS folded the surface and ARAP could not unfold it:
                 * refine from the projection too (flip-free on a TIN, whose
                 * triangles are counter-clockwise seen from above) and keep
                 * the better result */
                double *alt = trs_mallocarray(2 * nv, sizeof *alt);
                arap_info ai;
                if (!alt) {
                    rc = trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
                    goto out;
                }
                for (v = 0; v < nv; v++) {
                    alt[2 * v] = p[3 * v];
                    alt[2 * v + 1] = p[3 * v + 1];
                }
                rc = arap_refine(ctx, nv, p, nt, tri, alt, opts->refine, nth, NULL, &ai);
                if (rc == TRS_ERR_NUMERIC) {
                    ctx->errmsg[0] = 0;
                    rc = TRS_OK;
                } else if (!rc && (ai.flipped_end < s.arap.flipped_end ||
                                   (ai.flipped_end == s.arap.flipped_end && ai.l2_end < s.arap.l2_end))) {
                    memcpy(uv, alt, 2 * nv * sizeof *uv);
                    s.arap = ai;
                    s.embedding = 4;
                }
                trs_mfree(alt);
                s.refine_s = trs_now_seconds() - t0;
            }
            if (rc)
                goto out;
        }
    }
    rc = procrustes_to_xy(ctx, nv, p, nt, tri, uv);
    if (rc)
        goto out;
    for (v = 0; v < nv; v++) {
        uv[2 * v] += c[0];
        uv[2 * v + 1] += c[1];
    }
place:
    rotate_and_scale(nv, uv, azimuth, opts);
out:
    trs_mfree(p);
    if (st)
        *st = s;
    return rc;
}

/* ---- scenes ----------------------------------------------------------------
 * flat_tin (the parcel / part scheduler) lives in api_flatten.c. */

int flat_distortion(trs_ctx *ctx, const tin_mesh *tin, const flat_result *r, size_t parcel,
                    trs_distortion *out)
{
    trs_distortion *parts;
    size_t p;
    int rc = TRS_OK;
    if (parcel != (size_t)-1) {
        size_t t0 = tin->parcel_tri_start[parcel], t1 = tin->parcel_tri_start[parcel + 1];
        return metrics_distortion(ctx, tin->xyz, t1 - t0, tin->tri + 3 * t0, r->uv + 6 * t0,
                                  r->tri_component + t0, out, NULL);
    }
    parts = trs_calloc(tin->nparcels + 1, sizeof *parts);
    if (!parts)
        return trs_err(ctx, TRS_ERR_NOMEM, "distortion: out of memory");
    for (p = 0; p < tin->nparcels && !rc; p++)
        rc = flat_distortion(ctx, tin, r, p, &parts[p]);
    if (!rc)
        metrics_combine(tin->nparcels, parts, out);
    trs_mfree(parts);
    return rc;
}
