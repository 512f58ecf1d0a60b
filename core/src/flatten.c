/* flatten.c - per-parcel texture coordinates.
 *
 * Surface flattening as in the seed method: geodesic distances by fast
 * marching (Kimmel & Sethian 1998, fmm.c), a planar embedding by classical
 * or landmark MDS (Torgerson 1952; de Silva & Tenenbaum 2004, mds.c), then
 * local/global ARAP refinement (Liu et al. 2008, arap.c) to convergence
 * (relative energy tolerance; opts->refine caps the iterations), started
 * from the MDS map or the top-down projection, whichever has the lower
 * ARAP energy.  Where the projection is a valid map (a TIN seen from
 * above) it bounds the result: guard_projection keeps the refined map
 * where it is no worse than the projection in Sander L2 and Linf and
 * blends the offending neighbourhoods back towards it otherwise.
 *
 * Why the plain path lost to projection on gentle land (issue 13, measured
 * on the generated corpus, tests/cli/test_flatten_corpus.py): ARAP stopped
 * when an iteration gained less than 1e-4 of the L2 stretch, i.e. after 2
 * iterations wherever L2 - 1 is ~1e-5, and stopped at once (0 iterations)
 * when the first step raised L2 from a folded MDS map (Linf 24 on a
 * near-flat district); on gentle land the projection is nearly isometric
 * already and a far better start than MDS; and Linf, a maximum over
 * triangles, is not what ARAP's area-weighted energy controls (a small
 * steep triangle may end compressed at little cost), hence the guard.
 *
 * The embedding is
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


/** Rounds of the projection guard (guard_projection) before it falls
 *  back to the projection itself. */
#define FLAT_GUARD_ROUNDS 40
/** Passes over the triangles that grade the guard's blend factors. */
#define FLAT_GUARD_GRADE 2
/** In auto landmark mode, a valid projection whose ARAP energy is at most
 *  this fraction of the surface area (a mean ||J - R||^2 of 1e-5: about
 *  0.3% stretch, slopes up to ~5 degrees) is the refinement's start and
 *  MDS is not computed.  The refinement only lowers the energy and the
 *  energy is >= 0 whatever the start, so the result ends at most this
 *  fraction of the area above the one any other start could reach (and
 *  Sander's L2, >= 1 for every map, within a few 1e-5 of 1: inside issue
 *  13's 1e-4 against CGAL ARAP).  The fast marching + MDS took about half
 *  of the flattening time on gentle land and lost the start comparison on
 *  9,983 of 10,000 small gentle parcels (bench_flatten's scene); results
 *  there are unchanged to 9 digits (tests/c/test_flatten.c,
 *  flatten_gentle_land_skips_mds_within_its_bound). */
#define FLAT_SKIP_MDS_RTOL 1e-5

void flat_result_destroy(flat_result *r)
{
    if (!r)
        return;
    trs_mfree(r->uv);
    trs_mfree(r->tri_component);
    trs_mfree(r->part_start);
    trs_mfree(r->parts);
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

/* Stretch of uv (2 per vertex) as metrics_distortion measures it for one
 * surface: UV area scaled to the surface area, L2 over triangles of
 * positive area, Linf their largest scaled singular value; *nonpos: UV
 * triangles of non-positive area; tri_smax (nt, optional): each
 * triangle's scaled Linf (0 for triangles of zero area). */
static void surface_stretch(const double *xyz, size_t nt, const int32_t *tri, const double *uv,
                            double *l2, double *linf, size_t *nonpos, double *tri_smax)
{
    double a3s = 0, auvs = 0, s2 = 0, mx = 0, k;
    size_t t, np = 0;
    int pass;
    for (pass = 0; pass < 2; pass++) {
        k = pass && a3s > 0 && auvs > 0 ? sqrt(auvs / a3s) : 1.0;
        for (t = 0; t < nt; t++) {
            double pp[9], q[6], smax, smin, auv, a3;
            int j, d;
            for (j = 0; j < 3; j++) {
                for (d = 0; d < 3; d++)
                    pp[3 * j + d] = xyz[3 * (size_t)tri[3 * t + j] + (size_t)d];
                q[2 * j] = uv[2 * (size_t)tri[3 * t + j]];
                q[2 * j + 1] = uv[2 * (size_t)tri[3 * t + j] + 1];
            }
            metrics_tri_sv(pp, q, &smax, &smin, &auv, &a3);
            if (!pass) {
                a3s += a3;
                auvs += fabs(auv);
                np += auv <= 0;
                continue;
            }
            if (tri_smax)
                tri_smax[t] = a3 > 0 ? smax * k : 0.0;
            if (a3 <= 0)
                continue;
            s2 += a3 * 0.5 * (smax * k * smax * k + smin * k * smin * k);
            if (!(smax * k <= mx))
                mx = smax * k;
        }
    }
    *l2 = a3s > 0 ? sqrt(s2 / a3s) : INFINITY;
    *linf = mx;
    *nonpos = np;
}

/* The projection guard.  ARAP minimises an L2-type energy; Sander's L2
 * stretch is close to it but not the same, and Linf (a maximum over
 * triangles) is not controlled by it at all: a small sliver may end
 * compressed across while costing almost no energy.  On a height field
 * the projection P (x, y) is a valid map, so it bounds what the result
 * may cost: the refined map A (aligned onto x, y) is kept where it is no
 * worse than P in L2 and Linf and folds nothing; otherwise the result is
 * P + s (A - P) with a per-vertex s in [0, 1], starting at 1, halved at
 * the corners of every triangle above P's Linf or folded (and everywhere
 * when L2 is above P's), for up to FLAT_GUARD_ROUNDS rounds; s = 0 (P)
 * meets the bounds by construction, so the result always does.  Only the
 * offending neighbourhoods move back towards P. */
static int guard_projection(trs_ctx *ctx, size_t nv, const double *p, size_t nt,
                            const int32_t *tri, double *uv, flat_stats *st)
{
    double *pr = NULL, *a = NULL, *sv = NULL, *tsm = NULL;
    double l2p, linfp, l2, linf;
    size_t npp, np, v, t;
    int round, ok;
    surface_stretch(p, nt, tri, uv, &l2, &linf, &np, NULL);
    pr = trs_mallocarray(2 * nv, sizeof *pr);
    if (!pr)
        return trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
    for (v = 0; v < nv; v++) {
        pr[2 * v] = p[3 * v];
        pr[2 * v + 1] = p[3 * v + 1];
    }
    surface_stretch(p, nt, tri, pr, &l2p, &linfp, &npp, NULL);
    st->l2_projection = l2p;
    st->linf_projection = linfp;
    st->l2_refined = l2;
    st->linf_refined = linf;
    st->guard = 0;
    if (np == 0 && l2 <= l2p && linf <= linfp) {
        trs_mfree(pr);
        return TRS_OK;
    }
    a = trs_mallocarray(2 * nv, sizeof *a);
    sv = trs_mallocarray(nv, sizeof *sv);
    tsm = trs_mallocarray(nt, sizeof *tsm);
    if (!a || !sv || !tsm) {
        trs_mfree(pr);
        trs_mfree(a);
        trs_mfree(sv);
        trs_mfree(tsm);
        return trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
    }
    memcpy(a, uv, 2 * nv * sizeof *a);
    for (v = 0; v < nv; v++)
        sv[v] = 1.0;
    ok = 0;
    for (round = 0; round < FLAT_GUARD_ROUNDS; round++) {
        int all;
        surface_stretch(p, nt, tri, uv, &l2, &linf, &np, tsm);
        if (np == 0 && l2 <= l2p && linf <= linfp) {
            ok = 1;
            break;
        }
        all = !(l2 <= l2p);

        /* mark with a negative sign, then halve once per marked vertex */
        for (t = 0; t < nt; t++) {
            const int32_t *tv = tri + 3 * t;
            if (all || !(tsm[t] <= linfp) || area2(uv, 2, tv) <= 0) {
                int j;
                for (j = 0; j < 3; j++)
                    if (sv[tv[j]] > 0)
                        sv[tv[j]] = -sv[tv[j]];
            }
        }
        for (v = 0; v < nv; v++)
            if (sv[v] < 0)
                sv[v] = round + 1 < FLAT_GUARD_ROUNDS - 1 ? -0.5 * sv[v] : 0.0;
        /* grade the blend: a vertex keeps at most (1 + s) / 2 of the
         * refined map next to a vertex that keeps s, so that neighbouring
         * corners blend alike and each triangle's Jacobian stays close to
         * a convex combination of the two maps' (an abrupt change of s
         * across a triangle would distort it on its own) */
        for (t = 0; t < FLAT_GUARD_GRADE * nt; t++) {
            const int32_t *tv = tri + 3 * (t % nt);
            double mn = fmin(sv[tv[0]], fmin(sv[tv[1]], sv[tv[2]])), cap = 0.5 * (1.0 + mn);
            int j;
            for (j = 0; j < 3; j++)
                if (sv[tv[j]] > cap)
                    sv[tv[j]] = cap;
        }
        for (v = 0; v < nv; v++) {
            uv[2 * v] = pr[2 * v] + sv[v] * (a[2 * v] - pr[2 * v]);
            uv[2 * v + 1] = pr[2 * v + 1] + sv[v] * (a[2 * v + 1] - pr[2 * v + 1]);
        }
        st->guard_rounds++;
    }
    if (!ok) {
        surface_stretch(p, nt, tri, uv, &l2, &linf, &np, NULL);
        ok = np == 0 && l2 <= l2p && linf <= linfp;
    }
    if (!ok) /* the projection itself */
        memcpy(uv, pr, 2 * nv * sizeof *uv);
    st->guard = ok ? 1 : 2;
    for (v = 0; v < nv; v++)
        st->guard_moved += sv[v] < 1.0;
    trs_mfree(pr);
    trs_mfree(a);
    trs_mfree(sv);
    trs_mfree(tsm);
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

/* ARAP refinement of uv (the last 40% of the progress range); a
 * degenerate surface (TRS_ERR_NUMERIC) keeps uv with a warning. */
static int refine_map(trs_ctx *ctx, size_t nv, const double *p, size_t nt, const int32_t *tri,
                      double *uv, const trs_flatten_opts *opts, int nth, trs_progress *prog,
                      flat_stats *s)
{
    trs_progress sub = prog ? trs_progress_sub(prog, 0.6, 1.0) : (trs_progress){0};
    double t0 = trs_now_seconds();
    int rc = arap_refine(ctx, nv, p, nt, tri, uv, opts->refine, nth, prog ? &sub : NULL, &s->arap);
    s->refine_s = trs_now_seconds() - t0;
    if (rc == TRS_ERR_NUMERIC) { /* degenerate surface: keep the embedding */
        trs_warn(ctx, "flatten: refinement skipped (%s)", ctx->errmsg);
        ctx->errmsg[0] = 0;
        rc = TRS_OK;
    }
    return rc;
}

/* Fills pr (2 per vertex) with the projection of p and says whether its
 * ARAP energy (into *ep) is at most FLAT_SKIP_MDS_RTOL times the surface
 * area. */
static int projection_near_isometric(size_t nv, const double *p, size_t nt, const int32_t *tri,
                                     double *pr, double *ep)
{
    double a3 = 0;
    size_t v, t;
    for (v = 0; v < nv; v++) {
        pr[2 * v] = p[3 * v];
        pr[2 * v + 1] = p[3 * v + 1];
    }
    for (t = 0; t < nt; t++)
        a3 += area3d(p, tri + 3 * t);
    *ep = arap_energy(p, nt, tri, pr);
    return a3 > 0 && *ep <= FLAT_SKIP_MDS_RTOL * a3;
}

int flat_surface(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                 const trs_flatten_opts *opts, double azimuth, double *uv, trs_progress *prog,
                 flat_stats *st)
{
    flat_stats s;
    double *p = NULL, *pr = NULL, c[3] = {0, 0, 0}, bb[6], ep = -1.0;
    size_t v, t;
    int rc = TRS_OK, nth = trs_ctx_nthreads(ctx), proj_valid = 0;
    memset(&s, 0, sizeof s);
    s.guard = -1;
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
    pr = trs_mallocarray(2 * nv, sizeof *pr);
    if (!p || !pr) {
        trs_mfree(p);
        trs_mfree(pr);
        return trs_err(ctx, TRS_ERR_NOMEM, "flatten: out of memory (%zu vertices)", nv);
    }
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
    proj_valid = 1;
    for (t = 0; t < nt && proj_valid; t++)
        proj_valid = area2(p, 3, tri + 3 * t) > 0;
    if (nt == 1 && nv == 3) {
        layout_triangle(p, tri, uv);
        s.embedding = 2;
        if (oriented_area(nt, tri, p, uv) < 0) {
            for (v = 0; v < nv; v++)
                uv[2 * v] = -uv[2 * v];
            s.reflected = 1;
        }
    } else if (proj_valid && opts->refine > 0 && opts->landmarks == 0 &&
               projection_near_isometric(nv, p, nt, tri, pr, &ep)) {
        /* the projection is within FLAT_SKIP_MDS_RTOL of an isometry: no
         * start can end more than that below it, so MDS is not computed */
        memcpy(uv, pr, 2 * nv * sizeof *uv);
        s.embedding = 0;
        s.start = 1;
        rc = refine_map(ctx, nv, p, nt, tri, uv, opts, nth, prog, &s);
        if (rc)
            goto out;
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
        /* start from the better candidate map: the projection is one too
         * where it is valid (every triangle counter-clockwise seen from
         * above, as on a TIN); it wins over the MDS map if that has the
         * higher ARAP energy (usual on gentle land, where the projection is
         * nearly isometric already).  A triangle MDS folded counts through
         * its energy only: ARAP unfolds a few such from an otherwise good
         * start (steep terrain), which the projection's high energy there
         * cannot match */
        if (proj_valid && opts->refine > 0 && s.embedding == 1) {
            double em = arap_energy(p, nt, tri, uv);
            for (v = 0; v < nv; v++) {
                pr[2 * v] = p[3 * v];
                pr[2 * v + 1] = p[3 * v + 1];
            }
            if (ep < 0) /* not computed by the skip test */
                ep = arap_energy(p, nt, tri, pr);
            if (!(em < ep)) {
                memcpy(uv, pr, 2 * nv * sizeof *uv);
                s.start = 1;
            }
        }
        if (opts->refine > 0) {
            rc = refine_map(ctx, nv, p, nt, tri, uv, opts, nth, prog, &s);
            if (rc)
                goto out;
        }
    }
    rc = procrustes_to_xy(ctx, nv, p, nt, tri, uv);
    if (rc)
        goto out;
    if (proj_valid && opts->method == TRS_MAP_FLATTEN && opts->refine > 0) {
        rc = guard_projection(ctx, nv, p, nt, tri, uv, &s);
        if (rc)
            goto out;
    }
    for (v = 0; v < nv; v++) {
        uv[2 * v] += c[0];
        uv[2 * v + 1] += c[1];
    }
place:
    rotate_and_scale(nv, uv, azimuth, opts);
out:
    trs_mfree(p);
    trs_mfree(pr);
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
