/* api_compare.c - the comparison stage (flattening vs. projection) and the
 * one stretch colour scale: per parcel each method's distortion (the
 * metrics module), slopes, the TIN-artefact flag (triangles steeper than
 * the source data's steepest facet), the winner of L2 and Linf; per
 * triangle each method's L2 stretch; the scene's robust figures (totals,
 * medians, area-weighted means, clean / artefact split) and a verdict that
 * agrees with the per-parcel majority or says it does not.
 * GPL-2.0-or-later. */
#include "trs_internal.h"
#include "compare_synth.h"
#include "flatten.h"
#include "io.h"
#include "metrics.h"
#include "scene.h"
#include "tin.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

struct trs_compare {
    size_t nparcels, nt;
    trs_compare_parcel *parcel;
    double *tri_l2[2];
    uint8_t *tri_steep;
    trs_compare_summary sum;
};

/* ---- the stretch colour scale ---------------------------------------------
 * L2 = 1 is no stretch.  Stops are closer together near 1 so the small
 * stretch of flattening (1.00-1.02) and the large one of projection on steep
 * slopes (1.1-2) are both readable; a diverging blue-yellow-red ramp
 * (ColorBrewer RdYlBu colours). */
static const double SCALE_STOPS[TRS_STRETCH_STOPS] = {1.00, 1.02, 1.05, 1.10, 1.25, 1.50, 2.00};
static const uint8_t SCALE_RGB[TRS_STRETCH_STOPS][3] = {
    {49, 54, 149}, {69, 117, 180}, {116, 173, 209}, {254, 224, 144},
    {253, 174, 97}, {244, 109, 67}, {165, 0, 38}};
static const uint8_t SCALE_INVALID[3] = {0, 0, 0};

static uint8_t lerp8(uint8_t a, uint8_t b, double f)
{
    double v = a + f * ((double)b - (double)a);
    return (uint8_t)lround(fmin(255.0, fmax(0.0, v)));
}

TRS_API void trs_stretch_colour(double l2, uint8_t rgb[3])
{
    int i;
    if (!rgb)
        return;
    if (!isfinite(l2)) {
        memcpy(rgb, SCALE_INVALID, 3);
        return;
    }
    if (l2 <= SCALE_STOPS[0]) {
        memcpy(rgb, SCALE_RGB[0], 3);
        return;
    }
    for (i = 0; i + 1 < TRS_STRETCH_STOPS; i++)
        if (l2 < SCALE_STOPS[i + 1]) {
            double f = (l2 - SCALE_STOPS[i]) / (SCALE_STOPS[i + 1] - SCALE_STOPS[i]);
            rgb[0] = lerp8(SCALE_RGB[i][0], SCALE_RGB[i + 1][0], f);
            rgb[1] = lerp8(SCALE_RGB[i][1], SCALE_RGB[i + 1][1], f);
            rgb[2] = lerp8(SCALE_RGB[i][2], SCALE_RGB[i + 1][2], f);
            return;
        }
    memcpy(rgb, SCALE_RGB[TRS_STRETCH_STOPS - 1], 3);
}

TRS_API double trs_stretch_scale_stop(int i, uint8_t rgb[3])
{
    if (i < 0 || i >= TRS_STRETCH_STOPS)
        return NAN;
    if (rgb)
        memcpy(rgb, SCALE_RGB[i], 3);
    return SCALE_STOPS[i];
}

TRS_API void trs_stretch_invalid_colour(uint8_t rgb[3])
{
    if (rgb)
        memcpy(rgb, SCALE_INVALID, 3);
}

/* ---- the comparison ------------------------------------------------------- */

TRS_API void trs_compare_opts_init(trs_compare_opts *opts)
{
    if (!opts)
        return;
    memset(opts, 0, sizeof *opts);
    opts->tie_tolerance = TRS_COMPARE_TIE;
    opts->steep_margin_deg = TRS_COMPARE_STEEP_MARGIN;
}

/* Slope of a triangle (degrees from horizontal), and its 3D area. */
static double tri_slope(const double *a, const double *b, const double *c, double *area)
{
    double e1[3], e2[3], n[3], nn;
    int k;
    for (k = 0; k < 3; k++)
        e1[k] = b[k] - a[k], e2[k] = c[k] - a[k];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (area)
        *area = 0.5 * nn;
    if (!(nn > 0))
        return NAN;
    return acos(fmin(1.0, fabs(n[2]) / nn)) * 180.0 / TRS_PI;
}

static int cmp_xy(const void *pa, const void *pb)
{
    const double *a = pa, *b = pb;
    if (a[0] != b[0])
        return a[0] < b[0] ? -1 : 1;
    if (a[1] != b[1])
        return a[1] < b[1] ? -1 : 1;
    return 0;
}

static int has_xy(const double *sorted, size_t n, double x, double y)
{
    size_t lo = 0, hi = n;
    double key[2] = {x, y};
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        int c = cmp_xy(sorted + 2 * mid, key);
        if (!c)
            return 1;
        if (c < 0)
            lo = mid + 1;
        else
            hi = mid;
    }
    return 0;
}

static int cmp_double(const void *pa, const void *pb)
{
    double a = *(const double *)pa, b = *(const double *)pb;
    return a < b ? -1 : a > b ? 1 : 0;
}

static double median(double *v, size_t n)
{
    if (!n)
        return NAN;
    qsort(v, n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/** Facets of the points counted as source data: longest plan edge at most
 *  this times the median (the TIN's coverage rule, tin.h). */
#define SOURCE_COVER_K 3.0

static double longest_plan_edge(const tin_mesh *m, const int32_t *v)
{
    double l = 0;
    int k;
    for (k = 0; k < 3; k++) {
        const double *a = m->xyz + 3 * (size_t)v[k], *b = m->xyz + 3 * (size_t)v[(k + 1) % 3];
        l = fmax(l, hypot(b[0] - a[0], b[1] - a[1]));
    }
    return l;
}

/* The steepest facet of the source data (degrees; NaN when unknown). */
static int source_max_slope(trs_ctx *ctx, const trs_scene *s, double *out)
{
    const tin_mesh *m = s->tin;
    double best = -INFINITY;
    size_t t, i;
    if (s->from_mesh) {
        for (t = 0; t < m->nt; t++) {
            const int32_t *v = m->tri + 3 * t;
            double sl = tri_slope(m->xyz + 3 * (size_t)v[0], m->xyz + 3 * (size_t)v[1],
                                  m->xyz + 3 * (size_t)v[2], NULL);
            if (sl > best)
                best = sl;
        }
    }
    for (t = 0; t < s->ntin_in; t++) {
        const double *q = s->tin_in + 9 * t;
        double sl = tri_slope(q, q + 3, q + 6, NULL);
        if (sl > best)
            best = sl;
    }
    if (s->dem) {
        /* the cells' two triangles, in metres of the working CRS: the
         * DEM's own units may be degrees (a geographic DEM gave 90 degrees
         * for 2 degree land, so no TIN triangle could be an artefact) */
        const scene_dem *d = s->dem;
        double ec[2], er[2];
        size_t r, c;
        if (!dem_cell_axes(s, ec, er)) {
            ec[0] = hypot(d->gt[1], d->gt[4]), ec[1] = 0;
            er[0] = 0, er[1] = hypot(d->gt[2], d->gt[5]);
        }
        for (r = d->r0; r + 1 < d->r0 + d->ch && r + 1 < d->h; r++)
            for (c = d->c0; c + 1 < d->c0 + d->cw && c + 1 < d->w; c++) {
                double za = d->z[r * d->w + c], zb = d->z[r * d->w + c + 1];
                double zc = d->z[(r + 1) * d->w + c], zd = d->z[(r + 1) * d->w + c + 1];
                double o[3] = {0, 0, 0}, pc[3] = {ec[0], ec[1], 0}, pr[3] = {er[0], er[1], 0};
                double pd[3] = {ec[0] + er[0], ec[1] + er[1], 0}, sl;
                if (isfinite(za) && isfinite(zb) && isfinite(zc)) {
                    o[2] = za, pc[2] = zb, pr[2] = zc;
                    sl = tri_slope(o, pc, pr, NULL);
                    if (sl > best)
                        best = sl;
                }
                if (isfinite(zb) && isfinite(zc) && isfinite(zd)) {
                    pc[2] = zb, pr[2] = zc, pd[2] = zd;
                    sl = tri_slope(pc, pd, pr, NULL);
                    if (sl > best)
                        best = sl;
                }
            }
    }
    if (s->npoints >= 3) {
        /* the points' own facets: TIN triangles whose three corners are
         * elevation points (parcel boundaries and fill vertices split the
         * rest; a facet split by a boundary keeps its slope) */
        double *xy = trs_mallocarray(2 * s->npoints, sizeof *xy);
        uint8_t *isp = trs_calloc(m->nv ? m->nv : 1, 1);
        if (!xy || !isp) {
            trs_mfree(xy), trs_mfree(isp);
            return trs_err(ctx, TRS_ERR_NOMEM, "comparison: out of memory (%zu elevation points)",
                           s->npoints);
        }
        for (i = 0; i < s->npoints; i++)
            xy[2 * i] = s->pts[3 * i], xy[2 * i + 1] = s->pts[3 * i + 1];
        qsort(xy, s->npoints, 2 * sizeof *xy, cmp_xy);
        for (i = 0; i < m->nv; i++)
            isp[i] = (uint8_t)has_xy(xy, s->npoints, m->xyz[3 * i], m->xyz[3 * i + 1]);
        /* the points' coverage (as the TIN's rule, tin.h): facets whose
         * longest plan edge is at most 3 x the median one; long hull slivers
         * beyond it have any slope at all */
        {
            size_t nd = 0;
            double *le = trs_mallocarray(m->nt ? m->nt : 1, sizeof *le), lmed;
            if (!le) {
                trs_mfree(xy), trs_mfree(isp);
                return trs_err(ctx, TRS_ERR_NOMEM, "comparison: out of memory (%zu triangles)",
                               m->nt);
            }
            for (t = 0; t < m->nt; t++) {
                const int32_t *v = m->tri + 3 * t;
                if (isp[v[0]] && isp[v[1]] && isp[v[2]])
                    le[nd++] = longest_plan_edge(m, v);
            }
            lmed = nd ? median(le, nd) : 0;
            for (t = 0; t < m->nt; t++) {
                const int32_t *v = m->tri + 3 * t;
                double sl;
                if (!isp[v[0]] || !isp[v[1]] || !isp[v[2]] ||
                    longest_plan_edge(m, v) > SOURCE_COVER_K * lmed)
                    continue;
                sl = tri_slope(m->xyz + 3 * (size_t)v[0], m->xyz + 3 * (size_t)v[1],
                               m->xyz + 3 * (size_t)v[2], NULL);
                if (sl > best)
                    best = sl;
            }
            trs_mfree(le);
        }
        trs_mfree(xy), trs_mfree(isp);
    }
    *out = isfinite(best) ? best : NAN;
    return TRS_OK;
}

static int winner(double f, double p, double tol)
{
    double m = fmax(fabs(f), fabs(p));
    if (!isfinite(f) && !isfinite(p))
        return TRS_WIN_TIE;
    if (!isfinite(f))
        return TRS_WIN_PROJECTION;
    if (!isfinite(p))
        return TRS_WIN_FLATTEN;
    if (fabs(f - p) <= tol * m)
        return TRS_WIN_TIE;
    return f < p ? TRS_WIN_FLATTEN : TRS_WIN_PROJECTION;
}

static void tally_add(trs_compare_tally *t, int w)
{
    if (w == TRS_WIN_FLATTEN)
        t->flatten++;
    else if (w == TRS_WIN_PROJECTION)
        t->projection++;
    else
        t->ties++;
}

/* Figures of method @p mth over the parcels whose artefact flag is @p want
 * (-1: all).  scratch: 2 * nparcels doubles; parts: nparcels. */
static void figures(const trs_compare *c, int mth, int want, double *scratch,
                    trs_distortion *parts, trs_compare_figures *out)
{
    size_t i, n = 0;
    double w = 0, wl2 = 0;
    double *l2 = scratch, *linf = scratch + c->nparcels;
    for (i = 0; i < c->nparcels; i++) {
        const trs_compare_parcel *p = &c->parcel[i];
        const trs_distortion *d = &p->method[mth];
        if (!p->triangles || (want >= 0 && (p->artefact != 0) != want))
            continue;
        parts[n] = *d;
        if (isfinite(d->l2_stretch) && d->surface_area > 0) {
            w += d->surface_area;
            wl2 += d->surface_area * d->l2_stretch;
        }
        l2[n] = isfinite(d->l2_stretch) ? d->l2_stretch : INFINITY;
        linf[n] = isfinite(d->linf_stretch) ? d->linf_stretch : INFINITY;
        n++;
    }
    metrics_combine(n, parts, &out->total);
    out->area_mean_l2 = w > 0 ? wl2 / w : NAN;
    out->median_l2 = median(l2, n);
    out->median_linf = median(linf, n);
}

static int verdict(double ftot, double ptot, const trs_compare_tally *t, double tol)
{
    int tw = winner(ftot, ptot, tol);
    int mw = t->flatten > t->projection   ? TRS_WIN_FLATTEN
             : t->projection > t->flatten ? TRS_WIN_PROJECTION
                                          : TRS_WIN_TIE;
    if (tw == mw || mw == TRS_WIN_TIE)
        return tw;
    if (tw == TRS_WIN_TIE)
        return mw;
    return TRS_WIN_MIXED; /* opposite signs */
}

TRS_API int trs_compare_run(trs_ctx *ctx, const trs_scene *scene, const trs_compare_opts *opts,
                            trs_compare **out)
{
    trs_compare_opts o;
    trs_compare *c = NULL;
    const tin_mesh *m;
    double *sv = NULL, *scratch = NULL, smax_src = NAN;
    trs_distortion *parts = NULL;
    uint32_t *stamp = NULL;
    size_t p, t;
    int mth, rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (out)
        *out = NULL;
    if (!scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_run: NULL scene or out");
    if (opts)
        o = *opts;
    else
        trs_compare_opts_init(&o);
    if (!(o.tie_tolerance >= 0 && o.tie_tolerance < 1))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_run: tie_tolerance %g must be in [0, 1)",
                       o.tie_tolerance);
    if (!(o.steep_margin_deg >= 0 && o.steep_margin_deg <= 90))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_run: steep_margin_deg %g must be in [0, 90]",
                       o.steep_margin_deg);
    m = scene->tin;
    if (!m || !scene->uv[0] || !scene->uv[1])
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "comparison: needs the TIN and both mappings (flatten and projection) "
                       "computed first");
    c = trs_calloc(1, sizeof *c);
    if (!c)
        return trs_err(ctx, TRS_ERR_NOMEM, "comparison: out of memory");
    c->nparcels = m->nparcels;
    c->nt = m->nt;
    c->parcel = trs_calloc(c->nparcels ? c->nparcels : 1, sizeof *c->parcel);
    c->tri_l2[0] = trs_mallocarray(c->nt ? c->nt : 1, sizeof(double));
    c->tri_l2[1] = trs_mallocarray(c->nt ? c->nt : 1, sizeof(double));
    c->tri_steep = trs_calloc(c->nt ? c->nt : 1, 1);
    sv = trs_mallocarray(2 * (c->nt ? c->nt : 1), sizeof(double));
    scratch = trs_mallocarray(2 * (c->nparcels ? c->nparcels : 1), sizeof(double));
    parts = trs_mallocarray(c->nparcels ? c->nparcels : 1, sizeof *parts);
    stamp = trs_calloc(m->nv ? m->nv : 1, sizeof *stamp);
    if (!c->parcel || !c->tri_l2[0] || !c->tri_l2[1] || !c->tri_steep || !sv || !scratch ||
        !parts || !stamp) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "comparison: out of memory (%zu triangles)", c->nt);
        goto fail;
    }
    for (t = 0; t < c->nt; t++)
        c->tri_l2[0][t] = c->tri_l2[1][t] = NAN;
    if ((rc = source_max_slope(ctx, scene, &smax_src)) != TRS_OK)
        goto fail;
    c->sum.source_max_slope_deg = smax_src;
    for (p = 0; p < c->nparcels; p++) {
        trs_compare_parcel *P = &c->parcel[p];
        size_t a = m->parcel_tri_start[p], b = m->parcel_tri_start[p + 1];
        double w = 0, s = 0;
        P->fid = scene->fid ? scene->fid[p] : 0;
        P->triangles = b - a;
        P->mean_slope_deg = P->max_slope_deg = NAN;
        for (t = a; t < b; t++) {
            const int32_t *v = m->tri + 3 * t;
            double ar, sl = tri_slope(m->xyz + 3 * (size_t)v[0], m->xyz + 3 * (size_t)v[1],
                                      m->xyz + 3 * (size_t)v[2], &ar);
            int k;
            for (k = 0; k < 3; k++)
                if (stamp[v[k]] != (uint32_t)p + 1) {
                    stamp[v[k]] = (uint32_t)p + 1;
                    P->vertices++;
                }
            if (!isfinite(sl))
                continue;
            w += ar;
            s += ar * sl;
            if (!(sl <= P->max_slope_deg))
                P->max_slope_deg = sl;
            if (isfinite(smax_src) && sl > smax_src + o.steep_margin_deg) {
                c->tri_steep[t] = 1;
                P->steep_triangles++;
                P->steep_area += ar;
            }
        }
        P->surface_area = w;
        P->mean_slope_deg = w > 0 ? s / w : NAN;
        P->artefact = P->steep_triangles > 0;
        for (mth = 0; mth < 2; mth++) {
            const flat_result *fr = scene->uv[mth];
            trs_distortion chk;
            if ((rc = flat_distortion(ctx, m, fr, p, &P->method[mth])) != TRS_OK)
                goto fail;
            if (b == a)
                continue;
            if ((rc = metrics_distortion(ctx, m->xyz, b - a, m->tri + 3 * a, fr->uv + 6 * a,
                                         fr->tri_component + a, &chk, sv + 2 * a)) != TRS_OK)
                goto fail;
            for (t = a; t < b; t++)
                c->tri_l2[mth][t] =
                    sqrt(0.5 * (sv[2 * t] * sv[2 * t] + sv[2 * t + 1] * sv[2 * t + 1]));
        }
        if (!P->triangles)
            continue;
        P->l2_winner = winner(P->method[0].l2_stretch, P->method[1].l2_stretch, o.tie_tolerance);
        P->linf_winner =
            winner(P->method[0].linf_stretch, P->method[1].linf_stretch, o.tie_tolerance);
        c->sum.parcels++;
        if (P->artefact)
            c->sum.artefact_parcels++;
        tally_add(&c->sum.l2_all, P->l2_winner);
        tally_add(&c->sum.linf_all, P->linf_winner);
        if (!P->artefact) {
            tally_add(&c->sum.l2_clean, P->l2_winner);
            tally_add(&c->sum.linf_clean, P->linf_winner);
        }
    }
    for (mth = 0; mth < 2; mth++) {
        figures(c, mth, -1, scratch, parts, &c->sum.all[mth]);
        figures(c, mth, 1, scratch, parts, &c->sum.artefact[mth]);
        if (c->sum.artefact_parcels < c->sum.parcels)
            figures(c, mth, 0, scratch, parts, &c->sum.clean[mth]);
        else
            c->sum.clean[mth] = c->sum.all[mth];
    }
    if (c->sum.artefact_parcels == c->sum.parcels) {
        /* everything flagged: judge on all parcels rather than on none */
        c->sum.l2_clean = c->sum.l2_all;
        c->sum.linf_clean = c->sum.linf_all;
    }
    c->sum.l2_verdict = verdict(c->sum.clean[0].total.l2_stretch, c->sum.clean[1].total.l2_stretch,
                                &c->sum.l2_clean, o.tie_tolerance);
    c->sum.linf_verdict =
        verdict(c->sum.clean[0].total.linf_stretch, c->sum.clean[1].total.linf_stretch,
                &c->sum.linf_clean, o.tie_tolerance);
    trs_mfree(sv), trs_mfree(scratch), trs_mfree(parts), trs_mfree(stamp);
    *out = c;
    return TRS_OK;
fail:
    trs_mfree(sv), trs_mfree(scratch), trs_mfree(parts), trs_mfree(stamp);
    trs_compare_destroy(c);
    return rc;
}

TRS_API void trs_compare_destroy(trs_compare *c)
{
    if (!c)
        return;
    trs_mfree(c->parcel);
    trs_mfree(c->tri_l2[0]);
    trs_mfree(c->tri_l2[1]);
    trs_mfree(c->tri_steep);
    trs_mfree(c);
}

TRS_API int trs_compare_get_summary(trs_ctx *ctx, const trs_compare *c, trs_compare_summary *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!c || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_get_summary: NULL comparison or out");
    *out = c->sum;
    return TRS_OK;
}

TRS_API size_t trs_compare_parcel_count(const trs_compare *c)
{
    return c ? c->nparcels : 0;
}

TRS_API int trs_compare_get_parcel(trs_ctx *ctx, const trs_compare *c, size_t i,
                                   trs_compare_parcel *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!c || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_get_parcel: NULL comparison or out");
    if (i >= c->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_get_parcel: parcel %zu out of range (%zu parcels)",
                       i, c->nparcels);
    *out = c->parcel[i];
    return TRS_OK;
}

TRS_API const double *trs_compare_triangle_l2(const trs_compare *c, int method, size_t *count)
{
    if (!c || (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION))
        return NULL;
    if (count)
        *count = c->nt;
    return c->tri_l2[method];
}

TRS_API const uint8_t *trs_compare_triangle_steep(const trs_compare *c, size_t *count)
{
    if (!c)
        return NULL;
    if (count)
        *count = c->nt;
    return c->tri_steep;
}

/* ---- synthetic surfaces and the similarity fit (compare_synth.c) ------------ */

TRS_API const char *trs_synth_name(size_t i)
{
    size_t k;
    for (k = 0; synth_names[k]; k++)
        if (k == i)
            return synth_names[k];
    return NULL;
}

TRS_API int trs_synth_make(trs_ctx *ctx, const char *name, trs_synth_surface *out)
{
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_synth_make: NULL out");
    rc = synth_make(name, out);
    if (rc == TRS_ERR_MISUSE)
        return trs_err(ctx, rc, "synthetic surface: unknown name '%s' (ridge, cylinder, cone, "
                                "three-triangles)",
                       name ? name : "(null)");
    if (rc)
        return trs_err(ctx, rc, "synthetic surface '%s': out of memory", name);
    return TRS_OK;
}

TRS_API void trs_synth_free(trs_synth_surface *s)
{
    synth_mesh_free(s);
}

TRS_API int trs_fit_similarity(size_t n, const double *src, const double *dst, const double *w,
                               double sim[4])
{
    if (!sim)
        return -1;
    if (!src || !dst) {
        sim[0] = 1, sim[1] = sim[2] = sim[3] = 0;
        return -1;
    }
    return compare_fit_similarity(n, src, dst, w, sim);
}

TRS_API void trs_apply_similarity(const double sim[4], size_t n, const double *in, double *out)
{
    if (sim && in && out)
        compare_apply_similarity(sim, n, in, out);
}

/* ---- the SNR protocol's alignment --------------------------------------------- */

static double tri_area_of(const tin_mesh *m, size_t t)
{
    const int32_t *v = m->tri + 3 * t;
    double a;
    tri_slope(m->xyz + 3 * (size_t)v[0], m->xyz + 3 * (size_t)v[1], m->xyz + 3 * (size_t)v[2], &a);
    return a;
}

TRS_API int trs_compare_align(trs_ctx *ctx, const trs_scene *scene, double *reference, size_t n,
                              const double *const *uv, double *const *aligned, double *first_sim,
                              size_t *surfaces)
{
    const tin_mesh *m;
    const int32_t *comp;
    double *src = NULL, *dst = NULL, *w = NULL;
    size_t *idx = NULL, np, p, t, k, nsurf = 0, mth;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !reference || (n && (!uv || !aligned)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_align: NULL scene, reference or maps");
    for (mth = 0; mth < n; mth++)
        if (!uv[mth] || !aligned[mth])
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_align: map %zu is NULL", mth);
    m = scene->tin;
    if (!m || !scene->uv[TRS_MAP_FLATTEN])
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_compare_align: needs the TIN and the flattening (its surfaces)");
    comp = scene->uv[TRS_MAP_FLATTEN]->tri_component;
    np = m->parcel_tri_start[m->nparcels];
    src = trs_mallocarray(6 * (np ? np : 1), sizeof(double));
    dst = trs_mallocarray(6 * (np ? np : 1), sizeof(double));
    w = trs_mallocarray(3 * (np ? np : 1), sizeof(double));
    idx = trs_mallocarray(np ? np : 1, sizeof(size_t));
    if (!src || !dst || !w || !idx) {
        trs_mfree(src), trs_mfree(dst), trs_mfree(w), trs_mfree(idx);
        return trs_err(ctx, TRS_ERR_NOMEM, "alignment: out of memory (%zu triangles)", np);
    }
    for (p = 0; p < m->nparcels; p++) {
        size_t a = m->parcel_tri_start[p], b = m->parcel_tri_start[p + 1];
        int32_t c, ncomp = 0;
        for (t = a; t < b; t++)
            if (comp[t] + 1 > ncomp)
                ncomp = comp[t] + 1;
        for (c = 0; c < ncomp; c++) {
            size_t cnt = 0, j;
            double lo[2] = {INFINITY, INFINITY}, a3 = 0, auv = 0, side;
            for (t = a; t < b; t++)
                if (comp[t] == c)
                    idx[cnt++] = t;
            if (!cnt)
                continue;
            nsurf++;
            for (j = 0; j < cnt; j++) {
                const double *g = reference + 6 * idx[j];
                for (k = 0; k < 3; k++)
                    lo[0] = fmin(lo[0], g[2 * k]), lo[1] = fmin(lo[1], g[2 * k + 1]);
                a3 += tri_area_of(m, idx[j]);
                auv += 0.5 * fabs((g[2] - g[0]) * (g[5] - g[1]) - (g[4] - g[0]) * (g[3] - g[1]));
            }
            /* metres: the reference's UV area scaled to the surface area */
            side = auv > 0 && a3 > 0 ? sqrt(auv / a3) : 1.0;
            for (j = 0; j < cnt; j++) {
                double ar = tri_area_of(m, idx[j]);
                for (k = 0; k < 3; k++) {
                    double *g = reference + 6 * idx[j] + 2 * k;
                    g[0] = (g[0] - lo[0]) / side;
                    g[1] = (g[1] - lo[1]) / side;
                    dst[6 * j + 2 * k] = g[0];
                    dst[6 * j + 2 * k + 1] = g[1];
                    w[3 * j + k] = ar / 3.0;
                }
            }
            for (mth = 0; mth < n; mth++) {
                double sim[4];
                for (j = 0; j < cnt; j++)
                    memcpy(src + 6 * j, uv[mth] + 6 * idx[j], 6 * sizeof(double));
                compare_fit_similarity(3 * cnt, src, dst, w, sim);
                compare_apply_similarity(sim, 3 * cnt, src, src);
                for (j = 0; j < cnt; j++)
                    memcpy(aligned[mth] + 6 * idx[j], src + 6 * j, 6 * sizeof(double));
                if (nsurf == 1 && first_sim)
                    memcpy(first_sim + 4 * mth, sim, sizeof sim);
            }
        }
    }
    trs_mfree(src), trs_mfree(dst), trs_mfree(w), trs_mfree(idx);
    if (surfaces)
        *surfaces = nsurf;
    return TRS_OK;
}

/* ---- one view of the SNR protocol ------------------------------------------------ */

/** SNR renders: pixels one texel spans at least (texture magnified), and the
 *  smallest cosine of the view angle taken into account for that. */
#define SNR_TEXEL_PIXELS 1.5
#define SNR_GRAZING 0.25

/* Ground metres per texture repeat for the renders of a view: the texture
 * is magnified everywhere in view, so that the renders differ by the
 * mapping and not by texture-filter decisions (mip level, anisotropic
 * taps) that jump with tiny changes of the texture coordinates. */
static double view_metres_per_repeat(const tin_mesh *m, const double origin[3], size_t np,
                                     const trs_snr_view *v)
{
    const trs_camera *cam = &v->camera;
    double f[3], rr[3], u[3], nf, nr, tx, ty, alpha, worst = 0;
    size_t t;
    int k;
    for (k = 0; k < 3; k++)
        f[k] = cam->look[k] - cam->pos[k];
    nf = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (k = 0; k < 3; k++)
        f[k] /= nf;
    rr[0] = f[1] * cam->up[2] - f[2] * cam->up[1];
    rr[1] = f[2] * cam->up[0] - f[0] * cam->up[2];
    rr[2] = f[0] * cam->up[1] - f[1] * cam->up[0];
    nr = sqrt(rr[0] * rr[0] + rr[1] * rr[1] + rr[2] * rr[2]);
    for (k = 0; k < 3; k++)
        rr[k] /= nr;
    u[0] = rr[1] * f[2] - rr[2] * f[1];
    u[1] = rr[2] * f[0] - rr[0] * f[2];
    u[2] = rr[0] * f[1] - rr[1] * f[0];
    ty = tan(0.5 * cam->vfov * TRS_PI / 180.0);
    tx = ty * v->width / v->height;
    alpha = 2.0 * ty / v->height; /* radians per pixel, near the centre */
    for (t = 0; t < np; t++) {
        const int32_t *tv = m->tri + 3 * t;
        const double *q0 = m->xyz + 3 * (size_t)tv[0], *q1 = m->xyz + 3 * (size_t)tv[1],
                     *q2 = m->xyz + 3 * (size_t)tv[2];
        double e1[3], e2[3], n[3], c[3], d[3], a, z, dist, cs;
        for (k = 0; k < 3; k++)
            e1[k] = q1[k] - q0[k], e2[k] = q2[k] - q0[k];
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        a = 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(a > 0))
            continue;
        for (k = 0; k < 3; k++) {
            c[k] = (q0[k] + q1[k] + q2[k]) / 3.0 + origin[k];
            d[k] = c[k] - cam->pos[k];
        }
        z = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
        if (z <= 0 || fabs(d[0] * rr[0] + d[1] * rr[1] + d[2] * rr[2]) > tx * z ||
            fabs(d[0] * u[0] + d[1] * u[1] + d[2] * u[2]) > ty * z)
            continue;
        dist = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        cs = fabs(d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / (dist * 2.0 * a);
        worst = fmax(worst, dist * alpha / fmax(cs, SNR_GRAZING));
    }
    if (!(worst > 0))
        worst = 1.0;
    return worst * SNR_TEXEL_PIXELS * (double)v->tex_w;
}

/* Render the parcel triangles with per-corner uv6 * scale, unlit. */
static int render_uv(trs_ctx *ctx, const tin_mesh *m, const double origin[3], size_t np,
                     const trs_snr_view *v, const double *uv6, double scale, uint8_t *rgba,
                     int32_t *tri)
{
    size_t t;
    int k, d, rc;
    double *xyz = trs_mallocarray(9 * (np ? np : 1), sizeof(double));
    double *uv = trs_mallocarray(6 * (np ? np : 1), sizeof(double));
    int32_t *ix = trs_mallocarray(3 * (np ? np : 1), sizeof(int32_t));
    trs_scene *s = NULL;
    int64_t id = 1;
    const char *veg = "compare", *path = v->texture_name ? v->texture_name : "texture";
    trs_render_opts ro;
    trs_render_buffers b;
    if (!xyz || !uv || !ix) {
        trs_mfree(xyz), trs_mfree(uv), trs_mfree(ix);
        return trs_err(ctx, TRS_ERR_NOMEM, "SNR renders: out of memory (%zu triangles)", np);
    }
    /* corners duplicated per triangle: each surface has its own uv */
    for (t = 0; t < np; t++)
        for (k = 0; k < 3; k++) {
            const double *q = m->xyz + 3 * (size_t)m->tri[3 * t + (size_t)k];
            for (d = 0; d < 3; d++)
                xyz[9 * t + 3 * (size_t)k + (size_t)d] = q[d] + origin[d];
            uv[6 * t + 2 * (size_t)k] = scale * uv6[6 * t + 2 * (size_t)k];
            uv[6 * t + 2 * (size_t)k + 1] = scale * uv6[6 * t + 2 * (size_t)k + 1];
            ix[3 * t + (size_t)k] = (int32_t)(3 * t + (size_t)k);
        }
    rc = trs_scene_create_from_mesh(ctx, 3 * np, xyz, np, ix, uv, &s);
    trs_mfree(xyz), trs_mfree(uv), trs_mfree(ix);
    if (rc)
        return rc;
    if ((rc = trs_scene_set_textures(ctx, s, 1, &id, &veg, &path)) != TRS_OK ||
        (rc = trs_scene_set_texture_rgba(ctx, s, 0, (size_t)v->tex_w, (size_t)v->tex_h, v->texture,
                                         4 * (size_t)v->tex_w)) != TRS_OK) {
        trs_scene_destroy(s);
        return rc;
    }
    trs_render_opts_init(&ro);
    ro.width = v->width;
    ro.height = v->height;
    ro.spp = v->spp;
    ro.method = TRS_MAP_FLATTEN;
    ro.shade = TRS_SHADE_UNLIT;
    memset(&b, 0, sizeof b);
    b.rgba = rgba;
    b.tri = tri;
    rc = trs_scene_render(ctx, s, &v->camera, &ro, &b, NULL, NULL, NULL);
    trs_scene_destroy(s);
    return rc;
}

static double luma(const uint8_t *p)
{
    return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

TRS_API int trs_compare_snr(trs_ctx *ctx, const trs_scene *scene, const trs_snr_view *view,
                            const double *reference, size_t n, const double *const *maps,
                            double *snr, int *identical, size_t *pixels, double *parcel_sums,
                            size_t *parcel_pixels, uint8_t *const *rgba)
{
    trs_tin_view tv;
    const tin_mesh *m;
    size_t npx, i, p, t, np, mth, count = 0;
    int32_t *tri = NULL, *tpar = NULL;
    uint8_t *mask = NULL, *img = NULL;
    double *yr = NULL, L;
    int rc = TRS_OK;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !view || !reference || (n && (!maps || !snr || !identical)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_snr: NULL scene, view, reference or maps");
    if (view->width < 1 || view->height < 1 || !view->texture || view->tex_w < 1 || view->tex_h < 1)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_snr: empty render size or texture");
    if ((rc = trs_scene_get_tin(ctx, scene, &tv)) != TRS_OK)
        return rc;
    m = scene->tin;
    np = m->parcel_tri_start[m->nparcels];
    npx = (size_t)view->width * (size_t)view->height;
    tri = trs_mallocarray(npx, sizeof *tri);
    mask = trs_mallocarray(npx, 1);
    yr = trs_mallocarray(npx, sizeof(double));
    tpar = trs_mallocarray(np ? np : 1, sizeof *tpar);
    img = rgba ? NULL : trs_mallocarray(npx, 4);
    if (!tri || !mask || !yr || !tpar || (!rgba && !img)) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "SNR renders: out of memory (%d x %d pixels)", view->width,
                     view->height);
        goto done;
    }
    for (p = 0; p < m->nparcels; p++)
        for (t = m->parcel_tri_start[p]; t < m->parcel_tri_start[p + 1]; t++)
            tpar[t] = (int32_t)p;
    L = view_metres_per_repeat(m, tv.origin, np, view);
    {
        uint8_t *ref_rgba = rgba ? rgba[0] : img;
        if ((rc = render_uv(ctx, m, tv.origin, np, view, reference, 1.0 / L, ref_rgba, tri)))
            goto done;
        for (i = 0; i < npx; i++) {
            mask[i] = tri[i] >= 0 && (size_t)tri[i] < np && ref_rgba[4 * i + 3] == 255;
            count += mask[i];
            yr[i] = luma(ref_rgba + 4 * i);
            if (mask[i] && parcel_sums)
                parcel_sums[(1 + n) * (size_t)tpar[tri[i]]] += yr[i] * yr[i];
            if (mask[i] && parcel_pixels)
                parcel_pixels[tpar[tri[i]]]++;
        }
    }
    /* tri keeps the reference's hits: every map renders the same triangles */
    for (mth = 0; mth < n; mth++) {
        uint8_t *im = rgba ? rgba[1 + mth] : img;
        double num = 0, den = 0;
        if ((rc = render_uv(ctx, m, tv.origin, np, view, maps[mth], 1.0 / L, im, NULL)))
            goto done;
        for (i = 0; i < npx; i++) {
            double dd;
            if (!mask[i])
                continue;
            dd = yr[i] - luma(im + 4 * i);
            num += yr[i] * yr[i];
            den += dd * dd;
            if (parcel_sums)
                parcel_sums[(1 + n) * (size_t)tpar[tri[i]] + 1 + mth] += dd * dd;
        }
        /* identical 8-bit renders: the bound for one luma level of
         * difference in one pixel (SNR >= it), flagged */
        identical[mth] = !(den > 0);
        snr[mth] = den > 0 ? sqrt(num / den) : sqrt(num);
    }
done:
    trs_mfree(tri), trs_mfree(mask), trs_mfree(yr), trs_mfree(tpar), trs_mfree(img);
    if (pixels)
        *pixels = count;
    return rc;
}

/* ---- the SNR protocol's rules: reference, which parcels count, pooling,
 * the close-up camera ------------------------------------------------------ */

TRS_API int trs_compare_reference(trs_ctx *ctx, trs_scene *scene,
                                  const struct trs_synth_surface *exact, int refine,
                                  trs_progress_fn progress, void *user, double *ref,
                                  double *ref_l2, double *parcel_l2)
{
    const tin_mesh *m;
    trs_distortion d;
    size_t t, p, n;
    int k, rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !ref)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_reference: NULL scene or ref");
    m = scene->tin;
    if (!m)
        return trs_err(ctx, TRS_ERR_MISUSE, "SNR reference: needs the TIN built first");
    n = m->parcel_tri_start[m->nparcels];
    if (exact) {
        if (!exact->tri || !exact->uv_exact || !exact->xyz || exact->nt != n ||
            exact->nv != m->nv)
            return trs_err(ctx, TRS_ERR_MISUSE,
                           "SNR reference: surface '%s' (%zu triangles) is not the scene's "
                           "mesh (%zu parcel triangles)",
                           exact->name ? exact->name : "?", exact->nt, n);
        for (t = 0; t < n; t++)
            for (k = 0; k < 3; k++) {
                int32_t v = exact->tri[3 * t + (size_t)k];
                ref[6 * t + 2 * (size_t)k] = exact->uv_exact[2 * (size_t)v];
                ref[6 * t + 2 * (size_t)k + 1] = exact->uv_exact[2 * (size_t)v + 1];
            }
        rc = trs_mesh_distortion(ctx, exact->nv, exact->xyz, exact->nt, exact->tri,
                                 exact->uv_exact, &d);
        if (rc)
            return rc;
        if (ref_l2)
            *ref_l2 = d.l2_stretch;
        if (parcel_l2)
            parcel_l2[0] = d.l2_stretch;
        return TRS_OK;
    }
    {
        trs_flatten_opts fo;
        trs_uv_view uv;
        trs_flatten_opts_init(&fo);
        fo.method = TRS_MAP_FLATTEN;
        if (refine >= 0)
            fo.refine = refine;
        if ((rc = trs_scene_flatten(ctx, scene, &fo, progress, user)) != TRS_OK)
            return rc;
        if ((rc = trs_scene_get_uv(ctx, scene, TRS_MAP_FLATTEN, &uv)) != TRS_OK)
            return rc;
        memcpy(ref, uv.uv, 6 * n * sizeof(double));
        if (ref_l2) {
            if ((rc = trs_scene_get_distortion(ctx, scene, TRS_MAP_FLATTEN, (size_t)-1, &d)))
                return rc;
            *ref_l2 = d.l2_stretch;
        }
        if (parcel_l2)
            for (p = 0; p < m->nparcels; p++) {
                if ((rc = trs_scene_get_distortion(ctx, scene, TRS_MAP_FLATTEN, p, &d)))
                    return rc;
                parcel_l2[p] = d.l2_stretch;
            }
    }
    return TRS_OK;
}

TRS_API int trs_compare_snr_counts(const trs_compare *cmp, size_t p, const double *ref_parcel_l2)
{
    int mth;
    if (!cmp || p >= cmp->nparcels)
        return 0;
    if (!ref_parcel_l2)
        return 1;
    if (!cmp->parcel[p].triangles || !isfinite(ref_parcel_l2[p]))
        return 0;
    for (mth = 0; mth < 2; mth++)
        if (!(ref_parcel_l2[p] < cmp->parcel[p].method[mth].l2_stretch))
            return 0;
    return 1;
}

TRS_API size_t trs_compare_steepest_parcel(const trs_compare *cmp)
{
    size_t p, best = 0;
    if (!cmp)
        return 0;
    for (p = 1; p < cmp->nparcels; p++)
        if (cmp->parcel[p].mean_slope_deg > cmp->parcel[best].mean_slope_deg ||
            !isfinite(cmp->parcel[best].mean_slope_deg))
            best = p;
    return best;
}

/* sqrt(num / den); identical renders (den 0) give the bound sqrt(num) with
 * *identical = 1 */
static double snr_bounded(double num, double den, int *identical)
{
    double v = den > 0 ? sqrt(num / den) : num > 0 ? INFINITY : NAN;
    *identical = isinf(v);
    return *identical ? sqrt(num) : v;
}

TRS_API int trs_compare_snr_pool(trs_ctx *ctx, const trs_compare *cmp, const double *ref_parcel_l2,
                                 const double *parcel_sums, const size_t *parcel_pixels,
                                 const double view_snr[2], const int view_identical[2],
                                 size_t view_pixels, trs_snr_pool *out)
{
    size_t np, p;
    int mth;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!cmp || !parcel_sums || !parcel_pixels || !view_snr || !view_identical || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_snr_pool: NULL argument");
    memset(out, 0, sizeof *out);
    np = cmp->nparcels;
    out->snr[0] = out->snr[1] = NAN;
    out->snr_steep[0] = out->snr_steep[1] = NAN;
    out->steep_quarter_min_slope_deg = NAN;
    /* the steepest quarter of the parcels (by mean slope), pooled */
    if (np > 1) {
        size_t *order = trs_mallocarray(np, sizeof *order), q = (np + 3) / 4, k;
        double num = 0, den[2] = {0, 0};
        if (!order)
            return trs_err(ctx, TRS_ERR_NOMEM, "SNR: out of memory (%zu parcels)", np);
        for (p = 0; p < np; p++)
            order[p] = p;
        for (k = 0; k < q; k++) { /* partial selection sort: q is small */
            size_t best = k, j;
            for (j = k + 1; j < np; j++)
                if (cmp->parcel[order[j]].mean_slope_deg >
                        cmp->parcel[order[best]].mean_slope_deg ||
                    !isfinite(cmp->parcel[order[best]].mean_slope_deg))
                    best = j;
            p = order[k], order[k] = order[best], order[best] = p;
            if (!trs_compare_snr_counts(cmp, order[k], ref_parcel_l2))
                continue;
            num += parcel_sums[3 * order[k]];
            den[0] += parcel_sums[3 * order[k] + 1];
            den[1] += parcel_sums[3 * order[k] + 2];
        }
        out->steep_quarter = q;
        out->steep_quarter_min_slope_deg = cmp->parcel[order[q - 1]].mean_slope_deg;
        for (mth = 0; mth < 2; mth++)
            if (num > 0)
                out->snr_steep[mth] = snr_bounded(num, den[mth], &out->steep_identical[mth]);
        trs_mfree(order);
    }
    if (!ref_parcel_l2) {
        /* an exact reference: every parcel counts, the whole view's figures */
        out->parcels = np;
        out->pixels = view_pixels;
        for (mth = 0; mth < 2; mth++)
            out->snr[mth] = view_snr[mth], out->identical[mth] = view_identical[mth];
    } else {
        double num = 0, den[2] = {0, 0};
        for (p = 0; p < np; p++) {
            if (!cmp->parcel[p].triangles)
                continue;
            for (mth = 0; mth < 2; mth++)
                if (!(ref_parcel_l2[p] < cmp->parcel[p].method[mth].l2_stretch))
                    out->ref_beaten[mth]++;
            if (!trs_compare_snr_counts(cmp, p, ref_parcel_l2))
                continue;
            out->parcels++;
            out->pixels += parcel_pixels[p];
            num += parcel_sums[3 * p];
            den[0] += parcel_sums[3 * p + 1];
            den[1] += parcel_sums[3 * p + 2];
        }
        if (out->pixels)
            for (mth = 0; mth < 2; mth++)
                out->snr[mth] = snr_bounded(num, den[mth], &out->identical[mth]);
    }
    return TRS_OK;
}

TRS_API int trs_compare_parcel_camera(trs_ctx *ctx, const trs_scene *scene, size_t p, int width,
                                      int height, trs_camera *cam, int *ok)
{
    const tin_mesh *m;
    size_t t, a, b;
    double c[3] = {0, 0, 0}, nrm[3] = {0, 0, 0}, w = 0, rad = 0, az;
    const double pi = 3.14159265358979323846;
    int k, rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (ok)
        *ok = 0;
    if (!scene || !cam || !ok || width < 1 || height < 1)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_compare_parcel_camera: NULL argument or bad size");
    m = scene->tin;
    if (!m || p >= m->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "close-up camera: no TIN or no parcel %zu", p);
    a = m->parcel_tri_start[p], b = m->parcel_tri_start[p + 1];
    if (b == a)
        return TRS_OK;
    for (t = a; t < b; t++) {
        const int32_t *v = m->tri + 3 * t;
        double q[9], e1[3], e2[3], n[3], ar;
        for (k = 0; k < 9; k++)
            q[k] = m->xyz[3 * (size_t)v[k / 3] + (size_t)(k % 3)];
        for (k = 0; k < 3; k++)
            e1[k] = q[3 + k] - q[k], e2[k] = q[6 + k] - q[k];
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        ar = 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (k = 0; k < 3; k++) {
            c[k] += ar * (q[k] + q[3 + k] + q[6 + k]) / 3.0;
            nrm[k] += n[k];
        }
        w += ar;
    }
    if (!(w > 0))
        return TRS_OK;
    for (k = 0; k < 3; k++)
        c[k] /= w;
    for (t = a; t < b; t++)
        for (k = 0; k < 3; k++) {
            const double *q = m->xyz + 3 * (size_t)m->tri[3 * t + (size_t)k];
            double d = sqrt((q[0] - c[0]) * (q[0] - c[0]) + (q[1] - c[1]) * (q[1] - c[1]) +
                            (q[2] - c[2]) * (q[2] - c[2]));
            rad = fmax(rad, d);
        }
    /* stand on the downhill side (where the mean normal leans), look uphill */
    az = hypot(nrm[0], nrm[1]) > 1e-9 * fabs(nrm[2]) ? atan2(nrm[0], nrm[1]) * 180.0 / pi : 200.0;
    if (az < 0)
        az += 360.0;
    for (k = 0; k < 3; k++)
        c[k] += scene->origin[k];
    rc = trs_camera_orbit(ctx, scene, c, az, TRS_COMPARE_CLOSE_TILT,
                          TRS_COMPARE_CLOSE_MARGIN * rad /
                              sin(0.5 * TRS_COMPARE_CLOSE_VFOV * pi / 180.0) *
                              fmax(1.0, (double)height / width),
                          TRS_COMPARE_CLOSE_VFOV, cam);
    if (rc)
        return rc;
    *ok = 1;
    return TRS_OK;
}

/* ---- the built-in texture of the SNR renders -------------------------------- */

static uint32_t tex_hash2(uint32_t x, uint32_t y)
{
    uint32_t h = x * 0x8da6b343u ^ y * 0xd8163841u ^ 0x9e3779b9u;
    h ^= h >> 15;
    h *= 0x2c1b3c6du;
    h ^= h >> 12;
    h *= 0x297a2d39u;
    h ^= h >> 15;
    return h;
}

TRS_API void trs_compare_texture(uint8_t *rgba)
{
    const int n = TRS_COMPARE_TEXTURE_SIDE;
    const double pi = 3.14159265358979323846;
    int x, y;
    if (!rgba)
        return;
    for (y = 0; y < n; y++)
        for (x = 0; x < n; x++) {
            double v = ((x / 64 + y / 64) & 1) ? 165.0 : 95.0;
            uint8_t *p = rgba + 4 * ((size_t)y * (size_t)n + (size_t)x);
            v += 35.0 * sin(2.0 * pi * (x + 0.25 * y) / 32.0);
            v += (double)(tex_hash2((uint32_t)(x / 4) & 127u, (uint32_t)(y / 4) & 127u) % 51u) -
                 25.0;
            v = fmin(255.0, fmax(0.0, v));
            p[0] = (uint8_t)lround(0.85 * v);
            p[1] = (uint8_t)lround(v);
            p[2] = (uint8_t)lround(0.55 * v);
            p[3] = 255;
        }
}
