/* strips.c - mixed-crop strips: a parcel whose attribute table gives
 * several vegetation types is divided into parallel bands, one per type,
 * whose plan areas are proportional to the types' areas.
 *
 * Bearing: the long side of the parcel's minimum-area bounding rectangle
 * (the rectangle has a side on an edge of the convex hull of the outer
 * rings: Freeman & Shapira, "Determining the minimum-area encasing
 * rectangle for an arbitrary closed curve", CACM 1975; every hull edge is
 * tried).  Crop rows (and the strips) run along it; the strips follow one
 * another across it, in the order of the texture table.
 *
 * Positions: the area of the parcel (outer rings minus holes) on the low
 * side of a line n . x = t is a continuous, increasing function of t;
 * each dividing line is found by bisection on it, each evaluation an exact
 * half-plane clip of every ring (the signed shoelace area of a ring
 * clipped by one half-plane is the area of its part there, concave rings
 * included).  The chords are the parts of each line inside the parcel
 * (its crossings with the rings, sorted along the line, paired).
 * Plain arrays only.  GPL-2.0-or-later. */
#include "strips.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/** A vegetation type whose share of the parcel's total area is below this
 *  gets no strip (its share goes to the others): a strip a few millimetres
 *  wide would only make slivers. */
#define STRIPS_MIN_SHARE 1e-4
/** Bisection steps for a dividing line (the interval halves each time:
 *  60 steps take a 10 km extent below 1e-14 m). */
#define STRIPS_BISECT_STEPS 60

typedef struct pv {
    double x, y;
} pv;

static int cmp_pv(const void *pa, const void *pb)
{
    const pv *a = pa, *b = pb;
    if (a->x != b->x)
        return a->x < b->x ? -1 : 1;
    return (a->y > b->y) - (a->y < b->y);
}

static double cross_pv(const pv *o, const pv *a, const pv *b)
{
    return (a->x - o->x) * (b->y - o->y) - (a->y - o->y) * (b->x - o->x);
}

/* Unit direction of the long side of the minimum-area rectangle around the
 * points (sorted and overwritten by their hull).  Returns 0 when the
 * points are collinear or fewer than three. */
static int min_rect_dir(pv *p, size_t m, pv *h, double dir[2])
{
    size_t i, k = 0, j;
    double best = INFINITY;
    if (m < 3)
        return 0;
    qsort(p, m, sizeof *p, cmp_pv);
    for (i = 0; i < m; i++) {
        while (k >= 2 && cross_pv(&h[k - 2], &h[k - 1], &p[i]) <= 0)
            k--;
        h[k++] = p[i];
    }
    for (i = m - 1, j = k + 1; i-- > 0;) {
        while (k >= j && cross_pv(&h[k - 2], &h[k - 1], &p[i]) <= 0)
            k--;
        h[k++] = p[i];
    }
    k--; /* the last equals the first */
    if (k < 3)
        return 0;
    for (i = 0; i < k; i++) {
        double dx = h[(i + 1) % k].x - h[i].x, dy = h[(i + 1) % k].y - h[i].y, l = hypot(dx, dy);
        double umin = INFINITY, umax = -INFINITY, vmin = INFINITY, vmax = -INFINITY, a;
        if (!(l > 0))
            continue;
        dx /= l, dy /= l;
        for (j = 0; j < k; j++) {
            double u = h[j].x * dx + h[j].y * dy, v = -h[j].x * dy + h[j].y * dx;
            umin = fmin(umin, u), umax = fmax(umax, u);
            vmin = fmin(vmin, v), vmax = fmax(vmax, v);
        }
        a = (umax - umin) * (vmax - vmin);
        if (a < best) {
            best = a;
            if (umax - umin >= vmax - vmin)
                dir[0] = dx, dir[1] = dy;
            else
                dir[0] = -dy, dir[1] = dx;
        }
    }
    return best < INFINITY;
}

/* Signed area of ring r clipped to n . x <= t (Sutherland-Hodgman against
 * one half-plane, shoelace on the fly). */
static double clip_area(const tin_input *in, size_t r, const double n[2], double t)
{
    size_t o = in->ring_off[r], cnt = in->ring_off[r + 1] - o, i;
    double a = 0, fx = 0, fy = 0, px = 0, py = 0;
    int have = 0;
    for (i = 0; i < cnt; i++) {
        const double *P = in->ring_xy + 2 * (o + i), *Q = in->ring_xy + 2 * (o + (i + 1) % cnt);
        double sp = n[0] * P[0] + n[1] * P[1] - t, sq = n[0] * Q[0] + n[1] * Q[1] - t;
        double ex[2][2];
        int ne = 0;
        if (sp <= 0)
            ex[ne][0] = P[0], ex[ne][1] = P[1], ne++;
        if ((sp <= 0) != (sq <= 0)) {
            double f = sp / (sp - sq);
            ex[ne][0] = P[0] + f * (Q[0] - P[0]), ex[ne][1] = P[1] + f * (Q[1] - P[1]), ne++;
        }
        for (int e = 0; e < ne; e++) {
            if (!have) {
                fx = px = ex[e][0], fy = py = ex[e][1];
                have = 1;
            } else {
                a += px * ex[e][1] - py * ex[e][0];
                px = ex[e][0], py = ex[e][1];
            }
        }
    }
    if (have)
        a += px * fy - py * fx;
    return 0.5 * a;
}

/* Plan area of the parcel's rings rl[0..nr) on the low side of t; sg: +1 /
 * -1 per ring (outer counted, holes removed, whatever their orientation). */
static double area_below(const tin_input *in, const size_t *rl, const double *sg, size_t nr, const double n[2],
                         double t)
{
    double a = 0;
    for (size_t i = 0; i < nr; i++)
        a += sg[i] * clip_area(in, rl[i], n, t);
    return a;
}

typedef struct xing {
    double u, x, y;
    int32_t ring, seg;
} xing;

static int cmp_xing(const void *pa, const void *pb)
{
    const xing *a = pa, *b = pb;
    return (a->u > b->u) - (a->u < b->u);
}

typedef struct vr {
    int32_t rank, veg;
    double share;
} vr;

static int cmp_vr(const void *pa, const void *pb)
{
    const vr *a = pa, *b = pb;
    if (a->rank != b->rank)
        return a->rank < b->rank ? -1 : 1;
    return (a->veg > b->veg) - (a->veg < b->veg);
}

void strips_free(strip_plan *p)
{
    if (!p)
        return;
    trs_mfree(p->off);
    trs_mfree(p->nrm);
    trs_mfree(p->bearing);
    trs_mfree(p->hi);
    trs_mfree(p->veg);
    trs_mfree(p->share);
    trs_mfree(p->cuts);
    memset(p, 0, sizeof *p);
}

static int grow(void **a, size_t *cap, size_t need, size_t el)
{
    void *n;
    size_t c = *cap ? *cap : 16;
    if (need <= *cap)
        return 0;
    while (c < need)
        c *= 2;
    n = trs_reallocarray(*a, c, el);
    if (!n)
        return -1;
    *a = n;
    *cap = c;
    return 0;
}

int strips_plan(trs_ctx *ctx, const tin_input *in, size_t nveg, const double *areas, const int32_t *veg_rank,
                double min_width, strip_plan *out)
{
    size_t np = in->nparcels, *roff = NULL, *rl = NULL, capcut = 0, capx = 0, capp = 0, i;
    double *sg = NULL;
    vr *vs = NULL;
    pv *pts = NULL, *hull = NULL;
    xing *xs = NULL;
    int rc = TRS_ERR_NOMEM;
    memset(out, 0, sizeof *out);
    out->nparcels = np;
    out->off = trs_calloc(np + 1, sizeof(size_t));
    out->nrm = trs_calloc(np ? 2 * np : 1, sizeof(double));
    out->bearing = trs_mallocarray(np ? np : 1, sizeof(double));
    roff = trs_calloc(np + 2, sizeof(size_t));
    rl = trs_mallocarray(in->nrings ? in->nrings : 1, sizeof(size_t));
    sg = trs_mallocarray(in->nrings ? in->nrings : 1, sizeof(double));
    vs = trs_mallocarray(nveg ? nveg : 1, sizeof *vs);
    out->hi = trs_mallocarray(np * nveg > 0 ? np * nveg : 1, sizeof(double));
    out->veg = trs_mallocarray(np * nveg > 0 ? np * nveg : 1, sizeof(int32_t));
    out->share = trs_mallocarray(np * nveg > 0 ? np * nveg : 1, sizeof(double));
    if (!out->hi || !out->veg || !out->share || !out->off || !out->nrm || !out->bearing || !roff || !rl || !sg || !vs)
        goto fail;
    /* the rings of each parcel */
    for (i = 0; i < in->nrings; i++)
        roff[in->ring_parcel[i] + 2]++;
    for (i = 0; i < np; i++)
        roff[i + 2] += roff[i + 1];
    for (i = 0; i < in->nrings; i++)
        rl[roff[in->ring_parcel[i] + 1]++] = i;
    for (size_t p = 0; p < np; p++) {
        size_t nv = 0, r0 = roff[p], nr = roff[p + 1] - r0, m = 0;
        double tot = 0, dir[2] = {1, 0}, n[2], tmin = INFINITY, tmax = -INFINITY, atot, cum = 0, lo;
        out->bearing[p] = NAN;
        out->off[p + 1] = out->off[p];
        for (size_t j = 0; j < nveg; j++) {
            double a = areas[p * nveg + j];
            if (isfinite(a) && a > 0)
                tot += a;
        }
        for (size_t j = 0; j < nveg; j++) {
            double a = areas[p * nveg + j];
            if (isfinite(a) && a > 0 && a >= STRIPS_MIN_SHARE * tot) {
                vs[m].rank = veg_rank ? veg_rank[j] : (int32_t)j;
                vs[m].veg = (int32_t)j;
                vs[m].share = a;
                m++;
            }
        }
        if (m < 2 || !nr)
            continue;
        tot = 0;
        for (size_t j = 0; j < m; j++)
            tot += vs[j].share;
        qsort(vs, m, sizeof *vs, cmp_vr);
        /* bearing: the outer rings' minimum-area rectangle */
        for (size_t k = 0; k < nr; k++) {
            size_t r = rl[r0 + k];
            if (!in->ring_hole[r])
                nv += in->ring_off[r + 1] - in->ring_off[r];
        }
        if (grow((void **)&pts, &capp, nv + 1, sizeof *pts)) {
            goto fail;
        }
        trs_mfree(hull);
        hull = trs_mallocarray(2 * nv + 2, sizeof *hull);
        if (!hull)
            goto fail;
        nv = 0;
        for (size_t k = 0; k < nr; k++) {
            size_t r = rl[r0 + k];
            if (in->ring_hole[r])
                continue;
            for (size_t q = in->ring_off[r]; q < in->ring_off[r + 1]; q++)
                pts[nv].x = in->ring_xy[2 * q], pts[nv].y = in->ring_xy[2 * q + 1], nv++;
        }
        if (!min_rect_dir(pts, nv, hull, dir))
            continue;
        {
            /* the bearing in [0, 180) degrees clockwise from grid north, dir
             * pointing that way: the strips follow one another to its left */
            double b = atan2(dir[0], dir[1]) * 180.0 / TRS_PI;
            if (b < 0 || b >= 180.0) {
                dir[0] = -dir[0], dir[1] = -dir[1];
                b = b < 0 ? b + 180.0 : b - 180.0;
            }
            out->bearing[p] = b;
        }
        n[0] = -dir[1], n[1] = dir[0];
        out->nrm[2 * p] = n[0], out->nrm[2 * p + 1] = n[1];
        for (size_t k = 0; k < nr; k++) {
            size_t r = rl[r0 + k];
            double a = clip_area(in, r, n, INFINITY); /* every vertex kept: the ring's signed area */
            sg[r0 + k] = (a < 0 ? -1.0 : 1.0) * (in->ring_hole[r] ? -1.0 : 1.0);
            for (size_t q = in->ring_off[r]; q < in->ring_off[r + 1]; q++) {
                double t = n[0] * in->ring_xy[2 * q] + n[1] * in->ring_xy[2 * q + 1];
                tmin = fmin(tmin, t), tmax = fmax(tmax, t);
            }
        }
        atot = area_below(in, rl + r0, sg + r0, nr, n, INFINITY);
        if (!(atot > 0))
            continue;
        /* the dividing lines; a type whose strip would be narrower than
         * min_width across the bearing is dropped (the narrowest first)
         * and the lines placed again */
        for (;;) {
            size_t narrow = m;
            tot = 0;
            for (size_t j = 0; j < m; j++)
                tot += vs[j].share;
            cum = 0;
            lo = tmin;
            for (size_t j = 0; j < m; j++) {
                size_t s = out->nstrips + j;
                double hi = tmax;
                out->veg[s] = vs[j].veg;
                out->share[s] = vs[j].share / tot;
                cum += vs[j].share;
                if (j + 1 < m) {
                    double target = atot * (cum / tot), a = lo, b = tmax;
                    for (int it = 0; it < STRIPS_BISECT_STEPS; it++) {
                        double mid = 0.5 * (a + b);
                        if (area_below(in, rl + r0, sg + r0, nr, n, mid) < target)
                            a = mid;
                        else
                            b = mid;
                    }
                    hi = 0.5 * (a + b);
                }
                out->hi[s] = j + 1 < m ? hi : INFINITY;
                if (hi - lo < min_width && (narrow == m || vs[j].share < vs[narrow].share))
                    narrow = j;
                lo = hi;
            }
            if (narrow == m)
                break;
            memmove(vs + narrow, vs + narrow + 1, (m - narrow - 1) * sizeof *vs);
            if (--m < 2)
                break;
        }
        if (m < 2)
            continue;
        for (size_t j = 0; j + 1 < m; j++) {
            size_t s = out->nstrips + j;
            /* the chords of this line */
            {
                size_t nx = 0;
                double t = out->hi[s];
                for (size_t k = 0; k < nr; k++) {
                    size_t r = rl[r0 + k], o = in->ring_off[r], cnt = in->ring_off[r + 1] - o;
                    for (size_t q = 0; q < cnt; q++) {
                        const double *P = in->ring_xy + 2 * (o + q), *Q = in->ring_xy + 2 * (o + (q + 1) % cnt);
                        double sp = n[0] * P[0] + n[1] * P[1] - t, sq = n[0] * Q[0] + n[1] * Q[1] - t, f;
                        if ((sp <= 0) == (sq <= 0))
                            continue;
                        if (grow((void **)&xs, &capx, nx + 1, sizeof *xs))
                            goto fail;
                        f = sp / (sp - sq);
                        xs[nx].x = P[0] + f * (Q[0] - P[0]);
                        xs[nx].y = P[1] + f * (Q[1] - P[1]);
                        xs[nx].u = dir[0] * xs[nx].x + dir[1] * xs[nx].y;
                        xs[nx].ring = (int32_t)r;
                        xs[nx].seg = (int32_t)q;
                        nx++;
                    }
                }
                qsort(xs, nx, sizeof *xs, cmp_xing);
                for (size_t k = 0; k + 1 < nx; k += 2) {
                    tin_cut *c;
                    if (grow((void **)&out->cuts, &capcut, out->ncuts + 1, sizeof *out->cuts))
                        goto fail;
                    c = &out->cuts[out->ncuts++];
                    c->a[0] = xs[k].x, c->a[1] = xs[k].y;
                    c->b[0] = xs[k + 1].x, c->b[1] = xs[k + 1].y;
                    c->ring_a = xs[k].ring, c->seg_a = xs[k].seg;
                    c->ring_b = xs[k + 1].ring, c->seg_b = xs[k + 1].seg;
                }
            }
        }
        out->nstrips += m;
        out->off[p + 1] = out->nstrips;
    }
    rc = TRS_OK;
fail:
    trs_mfree(roff);
    trs_mfree(rl);
    trs_mfree(sg);
    trs_mfree(vs);
    trs_mfree(pts);
    trs_mfree(hull);
    trs_mfree(xs);
    if (rc != TRS_OK) {
        strips_free(out);
        return trs_err(ctx, TRS_ERR_NOMEM, "tin: out of memory (mixed-crop strips)");
    }
    return TRS_OK;
}

void strips_tag(const strip_plan *p, const tin_mesh *m, int32_t *tri_veg)
{
    for (size_t t = 0; t < m->nt; t++)
        tri_veg[t] = -1;
    for (size_t q = 0; q < p->nparcels && q < m->nparcels; q++) {
        size_t s0 = p->off[q], s1 = p->off[q + 1];
        double nx = p->nrm[2 * q], ny = p->nrm[2 * q + 1];
        if (s1 <= s0)
            continue;
        for (size_t t = m->parcel_tri_start[q]; t < m->parcel_tri_start[q + 1]; t++) {
            const int32_t *v = m->tri + 3 * t;
            double cx = (m->xyz[3 * (size_t)v[0]] + m->xyz[3 * (size_t)v[1]] + m->xyz[3 * (size_t)v[2]]) / 3.0;
            double cy = (m->xyz[3 * (size_t)v[0] + 1] + m->xyz[3 * (size_t)v[1] + 1] +
                         m->xyz[3 * (size_t)v[2] + 1]) / 3.0;
            double u = nx * cx + ny * cy;
            size_t k = s0;
            while (k + 1 < s1 && !(u < p->hi[k]))
                k++;
            tri_veg[t] = p->veg[k];
        }
    }
}
