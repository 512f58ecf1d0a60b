/* test_tin.c - constrained TIN: invariants on random and adversarial inputs.
 *
 * The checks are independent of tin.c's own bookkeeping: they recompute
 * everything from the output arrays (edge maps, exact orientation /
 * in-circle, shoelace areas of the input polygons, brute-force point
 * location for interpolated Z).  GPL-2.0-or-later. */
#include "tcheck.h"
#include "tin.h"
#include "strips.h"
#include "predicates.h"
#include "scene.h"
#include "support_wkb.h"

#include <stdint.h>
#include <stdlib.h>

/* ---- input builder ----------------------------------------------------------- */

typedef struct inb {
    double *pts;
    size_t npts, cappts;
    size_t *ring_off;
    double *ring_xy;
    int32_t *ring_parcel, *ring_part;
    uint8_t *ring_hole;
    size_t nrings, nrv, caprings, caprv;
    size_t nparcels;
    int64_t fid[4096];
} inb;

static uint64_t rs = 88172645463325252ull;
static double urand(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (double)(rs >> 11) * (1.0 / 9007199254740992.0);
}

static void inb_point(inb *b, double x, double y, double z)
{
    if (b->npts == b->cappts) {
        b->cappts = b->cappts ? 2 * b->cappts : 1024;
        b->pts = realloc(b->pts, b->cappts * 3 * sizeof(double));
    }
    b->pts[3 * b->npts] = x;
    b->pts[3 * b->npts + 1] = y;
    b->pts[3 * b->npts + 2] = z;
    b->npts++;
}

/* add ring (n vertices, not closed) to parcel p (p == nparcels: new parcel) */
static void inb_ring(inb *b, size_t p, const double *xy, size_t n, int hole)
{
    if (p >= b->nparcels) {
        b->fid[b->nparcels] = 1000 + (int64_t)b->nparcels;
        b->nparcels = p + 1;
    }
    if (b->nrings + 2 > b->caprings) {
        b->caprings = b->caprings ? 2 * b->caprings : 64;
        b->ring_off = realloc(b->ring_off, (b->caprings + 1) * sizeof(size_t));
        b->ring_parcel = realloc(b->ring_parcel, b->caprings * sizeof(int32_t));
        b->ring_part = realloc(b->ring_part, b->caprings * sizeof(int32_t));
        b->ring_hole = realloc(b->ring_hole, b->caprings);
    }
    while (b->nrv + n > b->caprv) {
        b->caprv = b->caprv ? 2 * b->caprv : 1024;
        b->ring_xy = realloc(b->ring_xy, b->caprv * 2 * sizeof(double));
    }
    b->ring_off[b->nrings] = b->nrv;
    memcpy(b->ring_xy + 2 * b->nrv, xy, n * 2 * sizeof(double));
    b->nrv += n;
    b->ring_parcel[b->nrings] = (int32_t)p;
    b->ring_part[b->nrings] = 0;
    b->ring_hole[b->nrings] = (uint8_t)hole;
    b->nrings++;
    b->ring_off[b->nrings] = b->nrv;
}

static void inb_rect(inb *b, size_t p, double x0, double y0, double x1, double y1, int hole)
{
    double r[8] = {x0, y0, x1, y0, x1, y1, x0, y1};
    inb_ring(b, p, r, 4, hole);
}

static tin_input inb_input(const inb *b)
{
    tin_input in;
    memset(&in, 0, sizeof in);
    in.pts = b->pts;
    in.npts = b->npts;
    in.nrings = b->nrings;
    in.ring_off = b->ring_off;
    in.ring_xy = b->ring_xy;
    in.ring_parcel = b->ring_parcel;
    in.ring_part = b->ring_part;
    in.ring_hole = b->ring_hole;
    in.nparcels = b->nparcels;
    in.fid = b->fid;
    return in;
}

static void inb_free(inb *b)
{
    free(b->pts);
    free(b->ring_off);
    free(b->ring_xy);
    free(b->ring_parcel);
    free(b->ring_part);
    free(b->ring_hole);
    memset(b, 0, sizeof *b);
}

/* ---- edge map (open addressing) -------------------------------------------------- */

typedef struct emap {
    size_t cap;
    uint64_t *key; /* (min << 32 | max) + 1, 0 empty */
    int32_t *t[2]; /* triangles using the edge */
    int32_t *dir;  /* +1 for the first use a<b */
    int *cnt;
} emap;

static uint64_t ekey(int32_t a, int32_t b)
{
    uint32_t lo = (uint32_t)(a < b ? a : b), hi = (uint32_t)(a < b ? b : a);
    return (((uint64_t)lo << 32) | hi) + 1;
}

static size_t emap_find(const emap *m, uint64_t k)
{
    size_t h = (size_t)((k * 0x9E3779B97F4A7C15ull) >> 17) & (m->cap - 1);
    while (m->key[h] && m->key[h] != k)
        h = (h + 1) & (m->cap - 1);
    return h;
}

static void emap_build(emap *m, const tin_mesh *t)
{
    m->cap = 16;
    while (m->cap < 4 * t->nt + 16)
        m->cap <<= 1;
    m->key = calloc(m->cap, sizeof(uint64_t));
    m->t[0] = calloc(m->cap, sizeof(int32_t));
    m->t[1] = calloc(m->cap, sizeof(int32_t));
    m->cnt = calloc(m->cap, sizeof(int));
    m->dir = calloc(m->cap, sizeof(int32_t));
    for (size_t i = 0; i < t->nt; i++)
        for (int e = 0; e < 3; e++) {
            int32_t a = t->tri[3 * i + e], b = t->tri[3 * i + (e + 1) % 3];
            uint64_t k = ekey(a, b);
            size_t h = emap_find(m, k);
            if (!m->key[h])
                m->key[h] = k;
            if (m->cnt[h] < 2)
                m->t[m->cnt[h]][h] = (int32_t)i;
            m->dir[h] += a < b ? 1 : -1;
            m->cnt[h]++;
        }
}

static void emap_free(emap *m)
{
    free(m->key);
    free(m->t[0]);
    free(m->t[1]);
    free(m->cnt);
    free(m->dir);
}

/* ---- checks ---------------------------------------------------------------------- */

static double tri_area(const double *a, const double *b, const double *c)
{
    return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
}

static double ring_area(const double *xy, size_t n)
{
    /* shoelace relative to the first vertex (exact differences at UTM scale) */
    double s = 0;
    for (size_t i = 1; i + 1 < n; i++)
        s += (xy[2 * i] - xy[0]) * (xy[2 * i + 3] - xy[1]) - (xy[2 * i + 1] - xy[1]) * (xy[2 * i + 2] - xy[0]);
    return 0.5 * s;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct vsort {
    double x, y;
    int32_t i;
} vsort;

static int cmp_vs(const void *a, const void *b)
{
    const vsort *p = a, *q = b;
    if (p->x != q->x)
        return (p->x > q->x) - (p->x < q->x);
    if (p->y != q->y)
        return (p->y > q->y) - (p->y < q->y);
    return 0;
}

/* find vertex by exact coordinates (binary search in sorted list) */
static int32_t vfind(const vsort *vs, size_t n, double x, double y)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (vs[mid].x < x || (vs[mid].x == x && vs[mid].y < y))
            lo = mid + 1;
        else
            hi = mid;
    }
    if (lo < n && vs[lo].x == x && vs[lo].y == y)
        return vs[lo].i;
    return -1;
}

typedef struct checkopt {
    int exact_rings;     /* rings are clean: check area 1e-9, Euler, constraints */
    int check_z;         /* compare Z of non-point vertices with the points-only mesh */
    const tin_mesh *zref; /* the points-only mesh */
    double area_rel;
} checkopt;

static int on_seg_param(const double *a, const double *b, const double *p, double *s)
{
    double d[2] = {b[0] - a[0], b[1] - a[1]};
    double l2 = d[0] * d[0] + d[1] * d[1], t;
    if (pred_orient2d(a, b, p) != 0)
        return 0;
    t = ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2;
    if (t <= 0 || t >= 1)
        return 0;
    *s = t;
    return 1;
}

/* Does the mesh edge ab lie on an edge of the reference (points-only)
 * triangulation?  Such pieces of the terrain's edges are breaklines of the
 * constrained TIN (tin.h), so they need not pass the empty-circle test. */
static int on_ref_edge(const tin_mesh *ref, const double *a, const double *b)
{
    for (size_t k = 0; ref && k < ref->nt; k++)
        for (int e = 0; e < 3; e++) {
            const double *p = ref->xyz + 3 * ref->tri[3 * k + e], *q = ref->xyz + 3 * ref->tri[3 * k + (e + 1) % 3];
            double dx = q[0] - p[0], dy = q[1] - p[1], l2 = dx * dx + dy * dy, l = sqrt(l2), tol = 1e-7;
            double sa = ((a[0] - p[0]) * dx + (a[1] - p[1]) * dy) / l2, sb = ((b[0] - p[0]) * dx + (b[1] - p[1]) * dy) / l2;
            double da = fabs(dx * (a[1] - p[1]) - dy * (a[0] - p[0])) / l, db = fabs(dx * (b[1] - p[1]) - dy * (b[0] - p[0])) / l;
            if (da <= tol && db <= tol && sa >= -1e-9 && sa <= 1 + 1e-9 && sb >= -1e-9 && sb <= 1 + 1e-9)
                return 1;
        }
    return 0;
}

/* Z of the mesh's surface at (x, y) by brute-force point location (closed
 * triangles); NaN outside.  *tri_out = the triangle. */
static double surf_z(const tin_mesh *m, const double *p, size_t *tri_out)
{
    for (size_t k = 0; k < m->nt; k++) {
        const double *a = m->xyz + 3 * m->tri[3 * k], *b = m->xyz + 3 * m->tri[3 * k + 1],
                     *c = m->xyz + 3 * m->tri[3 * k + 2];
        if (pred_orient2d(a, b, p) >= 0 && pred_orient2d(b, c, p) >= 0 && pred_orient2d(c, a, p) >= 0) {
            double det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            double l1 = ((p[0] - a[0]) * (c[1] - a[1]) - (p[1] - a[1]) * (c[0] - a[0])) / det;
            double l2 = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / det;
            if (tri_out)
                *tri_out = k;
            return a[2] + l1 * (b[2] - a[2]) + l2 * (c[2] - a[2]);
        }
    }
    return NAN;
}

/* slope of triangle k in degrees */
static double tri_slope(const tin_mesh *m, size_t k)
{
    const double *a = m->xyz + 3 * m->tri[3 * k], *b = m->xyz + 3 * m->tri[3 * k + 1], *c = m->xyz + 3 * m->tri[3 * k + 2];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    return acos(fmin(1.0, fabs(n[2]) / sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]))) * 180.0 / 3.14159265358979323846;
}

/* The data's coverage, recomputed here from the documented rule (tin.h):
 * a triangle of the points' own Delaunay triangulation is covered when
 * every edge of it is at most 3 x the local spacing of one of its ends,
 * sqrt(2 A / n) for the n triangles of total area A around the vertex.
 * Returns one flag per triangle of ref. */
static double elen(const tin_mesh *m, size_t a, size_t b)
{
    return hypot(m->xyz[3 * b] - m->xyz[3 * a], m->xyz[3 * b + 1] - m->xyz[3 * a + 1]);
}

static uint8_t *cover_flags(const tin_mesh *ref)
{
    double *sp = calloc(ref->nv, sizeof(double));
    int *cnt = calloc(ref->nv, sizeof(int));
    uint8_t *f = malloc(ref->nt ? ref->nt : 1);
    for (size_t k = 0; k < ref->nt; k++) {
        const int32_t *v = ref->tri + 3 * k;
        double ar = tri_area(ref->xyz + 3 * v[0], ref->xyz + 3 * v[1], ref->xyz + 3 * v[2]);
        for (int i = 0; i < 3; i++)
            sp[v[i]] += ar, cnt[v[i]]++;
    }
    for (size_t v = 0; v < ref->nv; v++)
        sp[v] = cnt[v] ? sqrt(2 * sp[v] / cnt[v]) : 0;
    for (size_t k = 0; k < ref->nt; k++) {
        f[k] = 1;
        for (int i = 0; i < 3; i++) {
            size_t a = (size_t)ref->tri[3 * k + i], b = (size_t)ref->tri[3 * k + (i + 1) % 3];
            if (elen(ref, a, b) > 3.0 * fmax(sp[a], sp[b]))
                f[k] = 0;
        }
    }
    free(sp);
    free(cnt);
    return f;
}

/* The constrained TIN has the terrain's surface: at random points inside
 * the reference's triangles the two surfaces agree (1e-9 relative), and no
 * triangle is steeper than the reference's steepest (parcel boundaries are
 * draped on the terrain, not straight 3D lines through hills). */
static void check_terrain_surface(const tin_mesh *t, const tin_mesh *ref, int nsamples, int check_slope, double rel,
                                  double rel_ext)
{
    size_t bad = 0, missing = 0;
    double smax_ref = 0, smax = 0;
    /* uniform over the hull's area: the triangle by cumulative area */
    double *cum = malloc(ref->nt * sizeof(double)), tot = 0, ext = 0, worst = 0;
    uint8_t *cov = cover_flags(ref);
    int nskip = 0;
    {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t v = 0; v < ref->nv; v++)
            for (int d = 0; d < 3; d++)
                lo[d] = fmin(lo[d], ref->xyz[3 * v + d]), hi[d] = fmax(hi[d], ref->xyz[3 * v + d]);
        ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
    }
    for (size_t k = 0; k < ref->nt; k++) {
        const int32_t *v = ref->tri + 3 * k;
        tot += tri_area(ref->xyz + 3 * v[0], ref->xyz + 3 * v[1], ref->xyz + 3 * v[2]);
        cum[k] = tot;
    }
    for (int s = 0; s < nsamples; s++) {
        double u = urand() * tot;
        size_t lo = 0, hi = ref->nt - 1, k;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (cum[mid] < u)
                lo = mid + 1;
            else
                hi = mid;
        }
        k = lo;
        double r1 = urand(), r2 = urand(), p[2], zr, zt;
        if (!cov[k]) { /* outside the data's coverage: extrapolated, not the terrain */
            nskip++;
            continue;
        }
        const double *a = ref->xyz + 3 * ref->tri[3 * k], *b = ref->xyz + 3 * ref->tri[3 * k + 1],
                     *c = ref->xyz + 3 * ref->tri[3 * k + 2];
        if (r1 + r2 > 1)
            r1 = 1 - r1, r2 = 1 - r2;
        p[0] = a[0] + r1 * (b[0] - a[0]) + r2 * (c[0] - a[0]);
        p[1] = a[1] + r1 * (b[1] - a[1]) + r2 * (c[1] - a[1]);
        zr = surf_z(ref, p, NULL);
        zt = surf_z(t, p, NULL);
        if (!isfinite(zt) || !isfinite(zr))
            missing++;
        else if ((worst = fmax(worst, fabs(zt - zr) / ext)), fabs(zt - zr) > rel * (1 + fabs(zr)) + rel_ext * ext) {
            if (getenv("TIN_DEBUG")) {
                size_t kt;
                surf_z(t, p, &kt);
                fprintf(stderr, "p %.17g %.17g zr %.17g zt %.17g\n", p[0], p[1], zr, zt);
                for (int e = 0; e < 3; e++) {
                    const double *v = t->xyz + 3 * t->tri[3 * kt + e];
                    double bd = 1e300, bz = NAN;
                    for (size_t k2 = 0; k2 < ref->nt; k2++)
                        for (int e2 = 0; e2 < 3; e2++) {
                            const double *P = ref->xyz + 3 * ref->tri[3 * k2 + e2], *Q = ref->xyz + 3 * ref->tri[3 * k2 + (e2 + 1) % 3];
                            double dx = Q[0] - P[0], dy = Q[1] - P[1], l2 = dx * dx + dy * dy;
                            double ss = ((v[0] - P[0]) * dx + (v[1] - P[1]) * dy) / l2, ex, ey;
                            ss = ss < 0 ? 0 : (ss > 1 ? 1 : ss);
                            ex = P[0] + ss * dx - v[0], ey = P[1] + ss * dy - v[1];
                            if (ex * ex + ey * ey < bd)
                                bd = ex * ex + ey * ey, bz = P[2] + ss * (Q[2] - P[2]);
                        }
                    fprintf(stderr, "  v %.17g %.17g %.17g ref %.17g nearest edge d %.3g z %.17g\n", v[0], v[1], v[2], surf_z(ref, v, NULL), sqrt(bd), bz);
                }
            }
            bad++;
        }
    }
    free(cum);
    if (getenv("TIN_DEBUG"))
        fprintf(stderr, "terrain check: worst |dz| / extent %.3g\n", worst);
    CHECK_MSG(check_slope == 2 || nskip < nsamples / 2, "%d of %d samples outside the coverage", nskip, nsamples);
    CHECK_MSG(missing == 0, "%zu of %d sample points not located", missing, nsamples);
    CHECK_MSG(bad == 0, "%zu of %d sample points: the TIN's surface differs from the terrain's", bad, nsamples);
    if (check_slope) {
        /* inside the coverage the surface is the terrain's (checked above);
         * outside it the smooth fill.  In the parcels: the covered
         * terrain's steepest + 2 degrees (issue 12's bound); outside them
         * (the points' own hull slivers stay): the whole terrain's steepest */
        double smax_all = 0, smax_out = 0;
        for (size_t k = 0; k < ref->nt; k++) {
            if (cov[k])
                smax_ref = fmax(smax_ref, tri_slope(ref, k));
            smax_all = fmax(smax_all, tri_slope(ref, k));
        }
        if (check_slope == 2)
            smax_ref = smax_all; /* adversarial data: the coverage is a few clusters */
        for (size_t k = 0; k < t->nt; k++) {
            if (t->tri_parcel[k] < 0) {
                smax_out = fmax(smax_out, tri_slope(t, k));
                continue;
            }
            if (getenv("TIN_DEBUG") && tri_slope(t, k) > smax_ref + 2.0)
                for (int e = 0; e < 3; e++) {
                    const double *v = t->xyz + 3 * t->tri[3 * k + e];
                    size_t kz = 0;
                    double zr = surf_z(ref, v, &kz);
                    fprintf(stderr, "steep %zu: %.6f %.6f %.6f tag %d ref %.6f cov %d\n", k, v[0], v[1], v[2],
                            t->tri_parcel[k], zr, isfinite(zr) ? cov[kz] : -1);
                }
            smax = fmax(smax, tri_slope(t, k));
        }
        CHECK_MSG(smax <= smax_ref + 2.0, "steepest in-parcel triangle %.9f deg, covered terrain's steepest %.9f deg",
                  smax, smax_ref);
        /* adversarial clusters: the fill around 1 mm clusters of data
         * (the "coverage") gets 5 degrees beyond the data's own steepest */
        CHECK_MSG(smax_out <= smax_all + (check_slope == 2 ? 5.0 : 1e-9), "steepest outside triangle %.9f deg, terrain's steepest %.9f deg",
                  smax_out, smax_all);
    }
    free(cov);
}

/* all invariants; returns the number of failures */
static void check_mesh(const tin_input *in, const tin_mesh *t, const checkopt *co)
{
    emap em;
    vsort *vs;
    size_t nbound = 0, bad_orient = 0, bad_manifold = 0, bad_delaunay = 0, i;
    uint8_t *cons_edge;
    double *pxy = NULL;

    CHECK(t->nv > 0 && t->nt > 0);
    CHECK_EQ_INT(t->parcel_tri_start[0], 0);
    for (size_t p = 0; p < t->nparcels; p++) {
        CHECK(t->parcel_tri_start[p] <= t->parcel_tri_start[p + 1]);
        for (size_t k = t->parcel_tri_start[p]; k < t->parcel_tri_start[p + 1]; k++)
            if (t->tri_parcel[k] != (int32_t)p) {
                CHECK_MSG(0, "triangle %zu in range of parcel %zu has tag %d", k, p, t->tri_parcel[k]);
                break;
            }
    }
    for (size_t k = t->parcel_tri_start[t->nparcels]; k < t->nt; k++)
        if (t->tri_parcel[k] != -1) {
            CHECK_MSG(0, "outside range triangle %zu has tag %d", k, t->tri_parcel[k]);
            break;
        }
    /* CCW, non-degenerate */
    for (i = 0; i < t->nt; i++) {
        const int32_t *v = t->tri + 3 * i;
        if (v[0] < 0 || v[1] < 0 || v[2] < 0 || (size_t)v[0] >= t->nv || (size_t)v[1] >= t->nv ||
            (size_t)v[2] >= t->nv) {
            bad_orient++;
            continue;
        }
        if (pred_orient2d(t->xyz + 3 * v[0], t->xyz + 3 * v[1], t->xyz + 3 * v[2]) <= 0)
            bad_orient++;
    }
    CHECK_MSG(bad_orient == 0, "%zu triangles not CCW / degenerate", bad_orient);
    /* edges: each used by 1 or 2 triangles, opposite directions when 2 */
    emap_build(&em, t);
    for (i = 0; i < em.cap; i++) {
        if (!em.key[i])
            continue;
        if (em.cnt[i] > 2 || (em.cnt[i] == 2 && em.dir[i] != 0))
            bad_manifold++;
        if (em.cnt[i] == 1)
            nbound++;
    }
    CHECK_MSG(bad_manifold == 0, "%zu non-manifold / inconsistently oriented edges", bad_manifold);
    /* Euler of the whole mesh: a disk (V - E + F = 1) => no overlaps, one boundary */
    {
        size_t ne = 0;
        for (i = 0; i < em.cap; i++)
            ne += em.key[i] != 0;
        CHECK_EQ_INT((long long)t->nv - (long long)ne + (long long)t->nt, 1);
    }
    /* vertices unique */
    vs = malloc(t->nv * sizeof *vs);
    for (i = 0; i < t->nv; i++) {
        vs[i].x = t->xyz[3 * i];
        vs[i].y = t->xyz[3 * i + 1];
        vs[i].i = (int32_t)i;
    }
    qsort(vs, t->nv, sizeof *vs, cmp_vs);
    {
        size_t dups = 0;
        for (i = 1; i < t->nv; i++)
            dups += vs[i].x == vs[i - 1].x && vs[i].y == vs[i - 1].y;
        CHECK_MSG(dups == 0, "%zu duplicate vertex coordinates", dups);
    }
    /* every elevation point is a vertex */
    {
        size_t miss = 0;
        for (i = 0; i < in->npts; i++)
            if (vfind(vs, t->nv, in->pts[3 * i], in->pts[3 * i + 1]) < 0)
                miss++;
        CHECK_MSG(miss == 0, "%zu elevation points are not vertices", miss);
    }
    /* constraints: every ring segment is a chain of mesh edges */
    cons_edge = calloc(em.cap, 1);
    if (co->exact_rings) {
        size_t missing = 0;
        double *par = malloc((t->nv + 2) * sizeof(double));
        int32_t *pid = malloc((t->nv + 2) * sizeof(int32_t));
        for (size_t r = 0; r < in->nrings; r++) {
            size_t o = in->ring_off[r], n = in->ring_off[r + 1] - o;
            for (size_t k = 0; k < n; k++) {
                const double *a = in->ring_xy + 2 * (o + k), *b = in->ring_xy + 2 * (o + (k + 1) % n);
                double xmin = fmin(a[0], b[0]), xmax = fmax(a[0], b[0]);
                double ymin = fmin(a[1], b[1]), ymax = fmax(a[1], b[1]);
                size_t np = 0;
                int32_t va = vfind(vs, t->nv, a[0], a[1]), vb = vfind(vs, t->nv, b[0], b[1]);
                if (va < 0 || vb < 0) {
                    if (missing < 3)
                        fprintf(stderr, "ring %zu vertex missing (%.17g %.17g) %d %d\n", r, a[0], a[1], va, vb);
                    missing++;
                    continue;
                }
                /* vertices on the open segment: scan the x-range of the sorted list */
                {
                    size_t lo = 0, hi = t->nv;
                    while (lo < hi) {
                        size_t mid = (lo + hi) / 2;
                        if (vs[mid].x < xmin)
                            lo = mid + 1;
                        else
                            hi = mid;
                    }
                    for (size_t q = lo; q < t->nv && vs[q].x <= xmax; q++) {
                        double s, p[2] = {vs[q].x, vs[q].y};
                        if (p[1] < ymin || p[1] > ymax)
                            continue;
                        if (on_seg_param(a, b, p, &s)) {
                            par[np] = s;
                            pid[np] = vs[q].i;
                            np++;
                        }
                    }
                }
                /* sort by parameter (insertion sort, few) */
                for (size_t x = 1; x < np; x++)
                    for (size_t y = x; y > 0 && par[y - 1] > par[y]; y--) {
                        double td = par[y];
                        int32_t ti = pid[y];
                        par[y] = par[y - 1], pid[y] = pid[y - 1];
                        par[y - 1] = td, pid[y - 1] = ti;
                    }
                {
                    int32_t prev = va;
                    for (size_t x = 0; x <= np; x++) {
                        int32_t cur = x < np ? pid[x] : vb;
                        size_t h = emap_find(&em, ekey(prev, cur));
                        if (!em.key[h]) {
                            if (missing < 3)
                                fprintf(stderr, "missing ring %zu seg %zu piece %zu/%zu: %d-%d (%.17g,%.17g)-(%.17g,%.17g)\n", r, k, x, np, prev, cur,
                                        t->xyz[3*prev], t->xyz[3*prev+1], t->xyz[3*cur], t->xyz[3*cur+1]);
                            missing++;
                        }
                        else
                            cons_edge[h] = 1;
                        prev = cur;
                    }
                }
            }
        }
        CHECK_MSG(missing == 0, "%zu constraint pieces missing", missing);
        free(par);
        free(pid);
    }
    /* empty circle on every interior non-constraint edge */
    if (co->exact_rings) {
        for (i = 0; i < em.cap; i++) {
            int32_t t1, t2, a, b, o2 = -1;
            if (!em.key[i] || em.cnt[i] != 2 || cons_edge[i])
                continue;
            t1 = em.t[0][i];
            t2 = em.t[1][i];
            a = (int32_t)((em.key[i] - 1) >> 32);
            b = (int32_t)((em.key[i] - 1) & 0xFFFFFFFFu);
            for (int e = 0; e < 3; e++) {
                int32_t v = t->tri[3 * t2 + e];
                if (v != a && v != b)
                    o2 = v;
            }
            if (pred_incircle(t->xyz + 3 * t->tri[3 * t1], t->xyz + 3 * t->tri[3 * t1 + 1],
                              t->xyz + 3 * t->tri[3 * t1 + 2], t->xyz + 3 * o2) > 0 &&
                !on_ref_edge(co->zref, t->xyz + 3 * a, t->xyz + 3 * b))
                bad_delaunay++;
        }
        CHECK_MSG(bad_delaunay == 0, "%zu non-constraint edges fail the empty-circle test", bad_delaunay);
    }
    /* per-parcel area and Euler characteristic */
    if (co->exact_rings) {
        for (size_t p = 0; p < in->nparcels; p++) {
            double want = 0, got = 0;
            long holes = 0, parts = 0;
            for (size_t r = 0; r < in->nrings; r++) {
                if (in->ring_parcel[r] != (int32_t)p)
                    continue;
                double a = fabs(ring_area(in->ring_xy + 2 * in->ring_off[r], in->ring_off[r + 1] - in->ring_off[r]));
                want += in->ring_hole[r] ? -a : a;
                holes += in->ring_hole[r];
                parts += !in->ring_hole[r];
            }
            for (size_t k = t->parcel_tri_start[p]; k < t->parcel_tri_start[p + 1]; k++) {
                const int32_t *v = t->tri + 3 * k;
                got += tri_area(t->xyz + 3 * v[0], t->xyz + 3 * v[1], t->xyz + 3 * v[2]);
            }
            CHECK_MSG(fabs(got - want) <= co->area_rel * fabs(want), "parcel %zu area %.15g want %.15g", p, got, want);
            {
                /* V - E + F of the submesh */
                emap sm;
                tin_mesh sub = *t;
                size_t ne = 0, nvv = 0;
                uint8_t *used = calloc(t->nv, 1);
                sub.nt = t->parcel_tri_start[p + 1] - t->parcel_tri_start[p];
                sub.tri = t->tri + 3 * t->parcel_tri_start[p];
                emap_build(&sm, &sub);
                for (i = 0; i < sm.cap; i++)
                    ne += sm.key[i] != 0;
                for (i = 0; i < 3 * sub.nt; i++)
                    if (!used[sub.tri[i]])
                        used[sub.tri[i]] = 1, nvv++;
                CHECK_MSG((long)nvv - (long)ne + (long)sub.nt == parts - holes,
                          "parcel %zu Euler %ld want %ld", p, (long)nvv - (long)ne + (long)sub.nt, parts - holes);
                emap_free(&sm);
                free(used);
            }
        }
    }
    /* Z: non-point vertices = linear interpolation in the points-only mesh */
    if (co->check_z && co->zref) {
        const tin_mesh *z = co->zref;
        size_t bad = 0, checked = 0;
        vsort *pv = malloc(in->npts * sizeof *pv);
        size_t npv = in->npts;
        uint8_t *cov = cover_flags(z);
        for (i = 0; i < npv; i++)
            pv[i].x = in->pts[3 * i], pv[i].y = in->pts[3 * i + 1], pv[i].i = 0;
        qsort(pv, npv, sizeof *pv, cmp_vs);
        for (i = 0; i < t->nv && checked < 400; i++) {
            const double *p = t->xyz + 3 * i;
            if (vfind(pv, npv, p[0], p[1]) >= 0)
                continue; /* an elevation point */
            for (size_t k = 0; k < z->nt; k++) {
                const double *a = z->xyz + 3 * z->tri[3 * k], *b = z->xyz + 3 * z->tri[3 * k + 1],
                             *c = z->xyz + 3 * z->tri[3 * k + 2];
                if (pred_orient2d(a, b, p) >= 0 && pred_orient2d(b, c, p) >= 0 && pred_orient2d(c, a, p) >= 0) {
                    double det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
                    double l1 = ((p[0] - a[0]) * (c[1] - a[1]) - (p[1] - a[1]) * (c[0] - a[0])) / det;
                    double l2 = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / det;
                    double zz = a[2] + l1 * (b[2] - a[2]) + l2 * (c[2] - a[2]);
                    if (!cov[k])
                        break; /* outside the coverage: extrapolated */
                    if (fabs(zz - p[2]) > 1e-9 * (1 + fabs(zz)))
                        bad++;
                    checked++;
                    break;
                }
            }
        }
        CHECK_MSG(bad == 0, "%zu of %zu interpolated Z values differ", bad, checked);
        free(pv);
        free(cov);
    }
    free(pxy);
    free(cons_edge);
    free(vs);
    emap_free(&em);
    (void)cmp_d;
    (void)nbound;
}

/* ---- scenarios ---------------------------------------------------------------- */

static double zfun(double x, double y) { return 10 + 0.01 * x - 0.02 * y + 5 * sin(x * 0.01) * cos(y * 0.013); }

/* rows x cols adjacent square parcels over [x0, x0+w] x [y0, y0+h]; every
 * 7th parcel has a hole filled by another parcel */
static void grid_parcels(inb *b, double x0, double y0, double w, double h, int rows, int cols)
{
    double dx = w / cols, dy = h / rows;
    for (int r = 0; r < rows; r++)
        for (int c = 0; c < cols; c++) {
            size_t p = b->nparcels;
            /* outer ring with an extra vertex mid-edge on the bottom side
             * (T-junction free: the neighbour below gets the same vertex) */
            double xa = x0 + c * dx, xb = x0 + (c + 1) * dx, ya = y0 + r * dy, yb = y0 + (r + 1) * dy;
            double ring[12] = {xa, ya, 0.5 * (xa + xb), ya, xb, ya, xb, yb, 0.5 * (xa + xb), yb, xa, yb};
            inb_ring(b, p, ring, 6, 0);
            if ((r * cols + c) % 7 == 3) {
                double hx0 = xa + 0.3 * dx, hx1 = xa + 0.6 * dx, hy0 = ya + 0.25 * dy, hy1 = ya + 0.7 * dy;
                double hole[8] = {hx0, hy0, hx0, hy1, hx1, hy1, hx1, hy0}; /* CW */
                inb_ring(b, p, hole, 4, 1);
                inb_rect(b, b->nparcels, hx0, hy0, hx1, hy1, 0);
            }
        }
}

static tin_mesh *build(const tin_input *in, const trs_tin_opts *o, trs_ctx *ctx)
{
    tin_mesh *m = NULL;
    int rc = tin_build(ctx, in, o, NULL, &m);
    CHECK_MSG(rc == TRS_OK, "tin_build rc %d: %s", rc, trs_ctx_errmsg(ctx));
    return m;
}

static void run_scenario_opts(inb *b, int check_z, double area_rel, int check_slope, const trs_tin_opts *o)
{
    trs_ctx *ctx;
    tin_input in = inb_input(b), pin = in;
    tin_mesh *m, *z = NULL;
    checkopt co = {1, check_z, NULL, area_rel};
    trs_ctx_create(&ctx);
    m = build(&in, o, ctx);
    /* the reference terrain: tin_build without rings (no constraint code) */
    pin.nrings = 0;
    pin.nparcels = 0;
    z = build(&pin, o, ctx);
    co.zref = z;
    if (m)
        check_mesh(&in, m, &co);
    if (m && z)
        check_terrain_surface(m, z, 300, check_slope, 1e-9, 0);
    tin_mesh_destroy(m);
    tin_mesh_destroy(z);
    trs_ctx_destroy(ctx);
}
static void run_scenario_(inb *b, int check_z, double area_rel, int check_slope)
{
    run_scenario_opts(b, check_z, area_rel, check_slope, NULL);
}
#define run_scenario(b, check_z, area_rel) run_scenario_(b, check_z, area_rel, 1)

TEST(tin_random_points_grid_parcels)
{
    inb b = {0};
    for (int i = 0; i < 3000; i++) {
        double x = urand() * 1000, y = urand() * 1000;
        inb_point(&b, x, y, zfun(x, y));
    }
    grid_parcels(&b, 100, 120, 800, 700, 6, 7);
    run_scenario(&b, 1, 1e-9);
    inb_free(&b);
}

/* The parallel Z pass gives the same mesh, bit for bit, on 1 and 2
 * threads (chunks start from a fixed state, whoever runs them). */
TEST(tin_threads_same_result)
{
    inb b = {0};
    tin_input in;
    tin_mesh *m[2] = {NULL, NULL};
    for (int i = 0; i < 20000; i++) {
        double x = urand() * 1000, y = urand() * 1000;
        inb_point(&b, 4e5 + x, 3.6e6 + y, zfun(x, y));
    }
    grid_parcels(&b, 4e5 + 10, 3.6e6 + 20, 980, 960, 20, 20);
    in = inb_input(&b);
    for (int k = 0; k < 2; k++) {
        trs_ctx *ctx;
        trs_ctx_create(&ctx);
        trs_ctx_set_threads(ctx, k + 1);
        m[k] = build(&in, NULL, ctx);
        trs_ctx_destroy(ctx);
    }
    if (m[0] && m[1]) {
        CHECK(m[0]->nv > 2 * 16384); /* large enough for the parallel pass */
        CHECK_EQ_INT(m[0]->nv, m[1]->nv);
        CHECK_EQ_INT(m[0]->nt, m[1]->nt);
        if (m[0]->nv == m[1]->nv && m[0]->nt == m[1]->nt) {
            CHECK(memcmp(m[0]->xyz, m[1]->xyz, m[0]->nv * 3 * sizeof(double)) == 0);
            CHECK(memcmp(m[0]->tri, m[1]->tri, m[0]->nt * 3 * sizeof(int32_t)) == 0);
        }
    }
    tin_mesh_destroy(m[0]);
    tin_mesh_destroy(m[1]);
    inb_free(&b);
}

TEST(tin_utm_offsets)
{
    inb b = {0};
    double X = 4.0e5, Y = 3.6e6;
    for (int i = 0; i < 3000; i++) {
        double x = urand() * 1000, y = urand() * 1000;
        inb_point(&b, X + x, Y + y, zfun(x, y));
    }
    grid_parcels(&b, X + 100, Y + 120, 800, 700, 5, 6);
    run_scenario(&b, 1, 1e-9);
    inb_free(&b);
}

TEST(tin_grid_points_cocircular)
{
    inb b = {0};
    for (int i = 0; i <= 40; i++)
        for (int j = 0; j <= 40; j++)
            inb_point(&b, i * 25.0, j * 25.0, zfun(i * 25.0, j * 25.0));
    /* parcels on grid lines (constraints through points) and off them */
    grid_parcels(&b, 100, 100, 800, 800, 4, 4);
    grid_parcels(&b, 0, 0, 0, 0, 0, 0);
    run_scenario(&b, 1, 1e-9);
    inb_free(&b);
}

TEST(tin_clusters_collinear_duplicates)
{
    inb b = {0};
    for (int k = 0; k < 8; k++) {
        double cx = urand() * 1000, cy = urand() * 1000;
        for (int i = 0; i < 200; i++) {
            double x = cx + (urand() - 0.5) * 1e-3, y = cy + (urand() - 0.5) * 1e-3;
            inb_point(&b, x, y, zfun(x, y));
        }
    }
    for (int i = 0; i < 500; i++) /* collinear runs */
        inb_point(&b, 2.0 * i, 0.5 * 2.0 * i + 3, 1.0), inb_point(&b, 500.0, 1.7 * i, 2.0);
    for (int i = 0; i < 300; i++) { /* duplicates with different Z */
        double x = urand() * 1000, y = urand() * 1000;
        inb_point(&b, x, y, 1.0);
        inb_point(&b, x, y, 3.0);
    }
    inb_point(&b, 0, 0, 0), inb_point(&b, 1000, 0, 0), inb_point(&b, 1000, 1000, 0), inb_point(&b, 0, 1000, 0);
    grid_parcels(&b, 50, 60, 900, 870, 5, 5);
    {
        /* snap 0: every point stays a vertex (the clusters of 200 points
         * within 1 mm exercise the predicates; with the default 1 cm snap
         * each cluster would be one vertex) */
        trs_tin_opts o;
        tin_opts_defaults(&o);
        o.snap_tolerance = 0;
        run_scenario_opts(&b, 0, 1e-9, 2, &o);
    }
    inb_free(&b);
}

TEST(tin_duplicate_points_mean_z)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    inb_point(&b, 0, 0, 0);
    inb_point(&b, 10, 0, 0);
    inb_point(&b, 0, 10, 0);
    inb_point(&b, 3, 3, 1);
    inb_point(&b, 3, 3, 2);
    inb_point(&b, 3, 3, 6);
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    m = build(&in, NULL, ctx);
    if (m) {
        CHECK_EQ_INT(m->nv, 4);
        CHECK_EQ_INT(m->nt, 3);
        for (size_t i = 0; i < m->nv; i++)
            if (m->xyz[3 * i] == 3)
                CHECK_NEAR(m->xyz[3 * i + 2], 3.0, 1e-12);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* Steepest triangle of a mesh (degrees). */
static double max_slope_deg(const tin_mesh *m)
{
    double worst = 0;
    for (size_t k = 0; k < m->nt; k++) {
        const double *a = m->xyz + 3 * m->tri[3 * k], *b = m->xyz + 3 * m->tri[3 * k + 1],
                     *c = m->xyz + 3 * m->tri[3 * k + 2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (len > 0)
            worst = fmax(worst, acos(fmin(1.0, fabs(n[2]) / len)) * 180 / 3.14159265358979);
    }
    return worst;
}

/* A survey point recorded twice (re-surveyed, or two files merged after a
 * reprojection): the same point 1e-7 to 5 mm apart, each copy with its own
 * Z (5 cm apart).  Kept as two vertices, they made needles of up to 90
 * degrees on 2 degree land.  Within the snap tolerance (default 1 cm) they
 * are one vertex with the mean Z, as exact duplicates are; snap 0 keeps
 * every point. */
TEST(tin_near_duplicate_points_merge_within_the_snap_tolerance)
{
    const double X = 4.0e5, Y = 3.6e6, W = 500, offs[4] = {1e-7, 1e-5, 1e-3, 5e-3};
    inb plain = {0}, twice = {0};
    trs_ctx *ctx;
    double *p;
    int n = 1500, ncopy = 200;
    trs_ctx_create(&ctx);
    for (int i = 0; i < n; i++) {
        double x = X + urand() * W, y = Y + urand() * W;
        double z = 40 + 0.03 * (x - X) + 0.02 * (y - Y); /* 2.1 degrees */
        inb_point(&plain, x, y, z);
        inb_point(&twice, x, y, z);
    }
    for (int i = 0; i < ncopy; i++) {
        double a = urand() * 2 * 3.14159265358979, d = offs[i % 4];
        p = plain.pts + 3 * (size_t)(i * 7);
        inb_point(&twice, p[0] + d * cos(a), p[1] + d * sin(a), p[2] + 0.05);
    }
    {
        double r[8] = {X + 100, Y + 100, X + 400, Y + 100, X + 400, Y + 400, X + 100, Y + 400};
        inb_ring(&plain, 0, r, 4, 0);
        inb_ring(&twice, 0, r, 4, 0);
    }
    {
        tin_input ip = inb_input(&plain), it = inb_input(&twice);
        tin_mesh *mp = build(&ip, NULL, ctx), *mt = build(&it, NULL, ctx), *m0;
        trs_tin_opts o;
        if (mp && mt) {
            size_t merged = 0;
            CHECK_EQ_INT(mt->nv, mp->nv);
            CHECK_EQ_INT(mt->nt, mp->nt);
            /* the 2.5 cm bumps of the mean Z next to a parcel vertex a few
             * decimetres away tilt a triangle by a few degrees; a needle
             * of two copies is 60-90 degrees */
            CHECK_MSG(max_slope_deg(mt) < 15.0, "steepest triangle %.2f deg on 2.1 degree land", max_slope_deg(mt));
            /* each pair: one vertex, at one of the two places, Z the mean */
            for (int i = 0; i < ncopy; i++) {
                const double *q = plain.pts + 3 * (size_t)(i * 7), *c = twice.pts + 3 * (size_t)(n + i);
                int found = 0;
                for (size_t v = 0; v < mt->nv; v++) {
                    const double *w = mt->xyz + 3 * v;
                    if ((w[0] == q[0] && w[1] == q[1]) || (w[0] == c[0] && w[1] == c[1])) {
                        found++;
                        CHECK_NEAR(w[2], 0.5 * (q[2] + c[2]), 1e-9);
                    }
                }
                CHECK_MSG(found == 1, "copy %d (%.0e m away): %d vertices", i, offs[i % 4], found);
                merged += found == 1;
            }
            CHECK_EQ_INT(merged, ncopy);
        }
        /* snap 0: every point is a vertex (and the needles are there) */
        tin_opts_defaults(&o);
        o.snap_tolerance = 0;
        m0 = build(&it, &o, ctx);
        if (m0 && mp) {
            CHECK(m0->nv >= mp->nv + (size_t)ncopy); /* (and crossings of the ring's edges) */
            CHECK(max_slope_deg(m0) > 60.0);
        }
        tin_mesh_destroy(mp);
        tin_mesh_destroy(mt);
        tin_mesh_destroy(m0);
    }
    trs_ctx_destroy(ctx);
    inb_free(&plain);
    inb_free(&twice);
}

TEST(tin_rejects_collinear_points)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m = (tin_mesh *)1;
    for (int i = 0; i < 10; i++)
        inb_point(&b, i, 2 * i, 0);
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(tin_build(ctx, &in, NULL, NULL, &m), TRS_ERR_INPUT);
    CHECK(m == NULL);
    inb_free(&b);
    inb_point(&b, 0, 0, 0);
    in = inb_input(&b);
    CHECK_EQ_INT(tin_build(ctx, &in, NULL, NULL, &m), TRS_ERR_INPUT);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}


/* ---- more scenarios ------------------------------------------------------------ */

typedef struct logbuf {
    char text[8192];
} logbuf;

static void log_cb(const char *msg, void *user)
{
    logbuf *l = user;
    size_t n = strlen(l->text);
    snprintf(l->text + n, sizeof l->text - n, "%s\n", msg);
}

static double parcel_area(const tin_mesh *m, size_t p)
{
    double a = 0;
    for (size_t k = m->parcel_tri_start[p]; k < m->parcel_tri_start[p + 1]; k++) {
        const int32_t *v = m->tri + 3 * k;
        a += tri_area(m->xyz + 3 * v[0], m->xyz + 3 * v[1], m->xyz + 3 * v[2]);
    }
    return a;
}

static void random_points(inb *b, int n, double x0, double y0, double w)
{
    for (int i = 0; i < n; i++) {
        double x = urand() * w, y = urand() * w;
        inb_point(b, x0 + x, y0 + y, zfun(x, y));
    }
}

TEST(tin_crossing_overlaps_first_parcel_wins)
{
    inb b = {0};
    trs_ctx *ctx;
    logbuf lb = {""};
    tin_input in;
    tin_mesh *m;
    checkopt co = {0, 0, NULL, 1e-9};
    random_points(&b, 2000, 0, 0, 1000);
    inb_rect(&b, 0, 200, 200, 600, 600, 0);             /* fid 1000 */
    inb_rect(&b, 1, 400, 300, 800, 500, 0);             /* fid 1001: crosses 1000 */
    {
        double tri[6] = {100, 700, 900, 650, 500, 950}; /* fid 1002, apart */
        inb_ring(&b, 2, tri, 3, 0);
    }
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    trs_ctx_set_log(ctx, log_cb, &lb);
    m = build(&in, NULL, ctx);
    if (m) {
        check_mesh(&in, m, &co);
        CHECK_NEAR(parcel_area(m, 0), 400.0 * 400, 1e-9 * 160000);
        CHECK_NEAR(parcel_area(m, 1), 400.0 * 200 - 200.0 * 200, 1e-9 * 80000);
        CHECK_NEAR(parcel_area(m, 2), fabs(ring_area(b.ring_xy + 2 * b.ring_off[2], 3)), 1e-9 * 1e5);
        CHECK_MSG(strstr(lb.text, "(1000, 1001)") != NULL, "warning: %s", lb.text);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

TEST(tin_snaps_near_coincident_neighbours_and_keeps_wide_gaps)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    checkopt co = {0, 0, NULL, 0};
    random_points(&b, 1500, -50, -50, 400);
    inb_rect(&b, 0, 0, 0, 100, 100, 0);
    {
        /* neighbour 4 mm to the right, with a T-junction vertex 3 mm off the
         * shared edge: both snap (default tolerance 1 cm) */
        double r[10] = {100.004, 0.002, 200, 0, 200, 100, 100.004, 100.001, 100.003, 50};
        inb_ring(&b, 1, r, 5, 0);
    }
    inb_rect(&b, 2, 200.05, 0, 300, 100, 0); /* 5 cm gap: kept, "outside" */
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    m = build(&in, NULL, ctx);
    if (m) {
        size_t sliver = 0, gap = 0, shared = 0;
        check_mesh(&in, m, &co);
        for (size_t k = m->parcel_tri_start[m->nparcels]; k < m->nt; k++) {
            const int32_t *v = m->tri + 3 * k;
            double cx = (m->xyz[3 * v[0]] + m->xyz[3 * v[1]] + m->xyz[3 * v[2]]) / 3;
            double cy = (m->xyz[3 * v[0] + 1] + m->xyz[3 * v[1] + 1] + m->xyz[3 * v[2] + 1]) / 3;
            if (cx > 99.99 && cx < 100.01 && cy > 0.01 && cy < 99.99)
                sliver++;
            if (cx > 200.0 && cx < 200.05 && cy > 0.01 && cy < 99.99)
                gap++;
        }
        CHECK_EQ_INT(sliver, 0);
        CHECK(gap > 0);
        /* the T-junction vertex is used by both parcels 0 and 1 */
        for (size_t i = 0; i < m->nv; i++)
            if (m->xyz[3 * i] == 100.003 && m->xyz[3 * i + 1] == 50) {
                int in0 = 0, in1 = 0;
                for (size_t k = 0; k < m->parcel_tri_start[2]; k++)
                    for (int e = 0; e < 3; e++)
                        if ((size_t)m->tri[3 * k + e] == i)
                            *(m->tri_parcel[k] == 0 ? &in0 : &in1) = 1;
                shared = in0 && in1;
            }
        CHECK(shared);
        CHECK_NEAR(parcel_area(m, 0) + parcel_area(m, 1), 20000, 1.0);
        CHECK_NEAR(parcel_area(m, 2), 99.95 * 100, 1e-9 * 1e4);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

TEST(tin_refinement_bounds_edges_and_angles)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    trs_tin_opts o;
    checkopt co = {1, 0, NULL, 1e-9};
    size_t small = 0;
    double lmax = 0;
    for (int i = 0; i < 400; i++) {
        double x = urand() * 1000, y = urand() * 1000;
        inb_point(&b, x, y, zfun(x, y));
    }
    inb_point(&b, 0, 0, 0), inb_point(&b, 1000, 0, 0), inb_point(&b, 1000, 1000, 0), inb_point(&b, 0, 1000, 0);
    grid_parcels(&b, 100, 100, 800, 800, 3, 3);
    in = inb_input(&b);
    tin_opts_defaults(&o);
    o.max_edge = 40;
    o.min_angle = 20;
    trs_ctx_create(&ctx);
    m = build(&in, &o, ctx);
    if (m) {
        check_mesh(&in, m, &co);
        for (size_t k = 0; k < m->nt; k++) {
            const double *p[3];
            double l[3], mn;
            for (int e = 0; e < 3; e++)
                p[e] = m->xyz + 3 * m->tri[3 * k + e];
            for (int e = 0; e < 3; e++)
                l[e] = hypot(p[(e + 1) % 3][0] - p[(e + 2) % 3][0], p[(e + 1) % 3][1] - p[(e + 2) % 3][1]);
            lmax = fmax(lmax, fmax(l[0], fmax(l[1], l[2])));
            /* smallest angle via the law of cosines, opposite the shortest edge */
            {
                int s = l[0] <= l[1] && l[0] <= l[2] ? 0 : (l[1] <= l[2] ? 1 : 2);
                double a = l[s], bb = l[(s + 1) % 3], cc = l[(s + 2) % 3];
                mn = acos(fmin(1, (bb * bb + cc * cc - a * a) / (2 * bb * cc))) * 180 / 3.14159265358979;
            }
            small += mn < 20 - 1e-9;
        }
        CHECK_MSG(lmax <= 40 + 1e-9, "longest edge %g", lmax);
        CHECK_MSG(small * 100 <= m->nt, "%zu of %zu triangles below 20 degrees", small, m->nt);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

static double plane_z(void *user, double x, double y)
{
    (void)user;
    return 3 + 0.25 * x - 0.125 * y;
}

TEST(tin_zfunc_gives_ring_vertex_z)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    for (int i = 0; i <= 10; i++)
        for (int j = 0; j <= 10; j++)
            inb_point(&b, i * 10.0, j * 10.0, plane_z(NULL, i * 10.0, j * 10.0));
    inb_rect(&b, 0, 3.3, 4.4, 55.5, 66.6, 0);
    in = inb_input(&b);
    in.zfunc = plane_z;
    trs_ctx_create(&ctx);
    m = build(&in, NULL, ctx);
    if (m)
        for (size_t i = 0; i < m->nv; i++)
            CHECK_NEAR(m->xyz[3 * i + 2], plane_z(NULL, m->xyz[3 * i], m->xyz[3 * i + 1]), 1e-9);
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

TEST(tin_input_triangles_define_z_between_their_vertices)
{
    /* a kite whose given diagonal is NOT the Delaunay one: Z inside must come
     * from the given triangles */
    double tri[18] = {0, 0, 0, 100, 0, 0, 50, 10, 40, /* (0,0) (100,0) (50,10) */
                      0, 0, 0, 50, 10, 40, 50, -10, 0}; /* unused shape below */
    double quad[18] = {0, 0, 0, 100, 0, 0, 50, 40, 10, 0, 0, 0, 50, 40, 10, -50, 40, 0};
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    (void)tri;
    inb_rect(&b, 0, 10, 5, 40, 20, 0);
    in = inb_input(&b);
    in.tri_xyz = quad;
    in.ntri_in = 2;
    trs_ctx_create(&ctx);
    m = build(&in, NULL, ctx);
    if (m) {
        for (size_t i = 0; i < m->nv; i++) {
            double x = m->xyz[3 * i], y = m->xyz[3 * i + 1], z = m->xyz[3 * i + 2], want;
            if (!(x == 10 || x == 40))
                continue;
            /* which given triangle contains (x, y): both contain points with y <= 40 x/50 ... */
            {
                const double *t = (y * 50 <= 40 * x && y * 50 <= 40 * (100 - x)) ? quad : quad + 9;
                double det = (t[3] - t[0]) * (t[7] - t[1]) - (t[4] - t[1]) * (t[6] - t[0]);
                double l1 = ((x - t[0]) * (t[7] - t[1]) - (y - t[1]) * (t[6] - t[0])) / det;
                double l2 = ((t[3] - t[0]) * (y - t[1]) - (t[4] - t[1]) * (x - t[0])) / det;
                want = t[2] + l1 * (t[5] - t[2]) + l2 * (t[8] - t[2]);
            }
            CHECK_NEAR(z, want, 1e-9);
        }
    }
    tin_mesh_destroy(m);
    m = NULL;
    /* a larger input TIN (a jittered grid split along the NON-Delaunay
     * diagonals): the output surface must be the input's surface */
    {
        enum { G = 12 };
        double *tri2 = malloc(2 * G * G * 9 * sizeof(double)), gx[G + 1][G + 1], gy[G + 1][G + 1], gz[G + 1][G + 1];
        size_t nt = 0, bad = 0, checked = 0;
        for (int i = 0; i <= G; i++)
            for (int j = 0; j <= G; j++) {
                gx[i][j] = i * 10 + (i > 0 && i < G ? (urand() - 0.5) * 3 : 0);
                gy[i][j] = j * 10 + (j > 0 && j < G ? (urand() - 0.5) * 3 : 0);
                gz[i][j] = 5 * urand();
            }
        for (int i = 0; i < G; i++)
            for (int j = 0; j < G; j++) {
                int q[4][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}};
                int sp = (i + j) & 1; /* alternate diagonals */
                int t0[3] = {0, 1, 2 + sp}, t1[3] = {sp ? 1 : 0, 2, 3};
                if (sp)
                    t0[0] = 0, t0[1] = 1, t0[2] = 3;
                for (int k = 0; k < 3; k++) {
                    tri2[9 * nt + 3 * k] = gx[q[t0[k]][0]][q[t0[k]][1]];
                    tri2[9 * nt + 3 * k + 1] = gy[q[t0[k]][0]][q[t0[k]][1]];
                    tri2[9 * nt + 3 * k + 2] = gz[q[t0[k]][0]][q[t0[k]][1]];
                }
                nt++;
                for (int k = 0; k < 3; k++) {
                    tri2[9 * nt + 3 * k] = gx[q[t1[k]][0]][q[t1[k]][1]];
                    tri2[9 * nt + 3 * k + 1] = gy[q[t1[k]][0]][q[t1[k]][1]];
                    tri2[9 * nt + 3 * k + 2] = gz[q[t1[k]][0]][q[t1[k]][1]];
                }
                nt++;
            }
        in.tri_xyz = tri2;
        in.ntri_in = nt;
        m = build(&in, NULL, ctx);
        for (size_t k = 0; m && k < m->nt; k++) {
            const double *a = m->xyz + 3 * m->tri[3 * k], *bb = m->xyz + 3 * m->tri[3 * k + 1],
                         *cc = m->xyz + 3 * m->tri[3 * k + 2];
            double cx = (a[0] + bb[0] + cc[0]) / 3, cy = (a[1] + bb[1] + cc[1]) / 3, cz = (a[2] + bb[2] + cc[2]) / 3;
            for (size_t t = 0; t < nt; t++) {
                const double *T = tri2 + 9 * t;
                double det = (T[3] - T[0]) * (T[7] - T[1]) - (T[4] - T[1]) * (T[6] - T[0]);
                double l1 = ((cx - T[0]) * (T[7] - T[1]) - (cy - T[1]) * (T[6] - T[0])) / det;
                double l2 = ((T[3] - T[0]) * (cy - T[1]) - (T[4] - T[1]) * (cx - T[0])) / det;
                if (l1 > 1e-9 && l2 > 1e-9 && l1 + l2 < 1 - 1e-9) {
                    checked++;
                    bad += fabs(T[2] + l1 * (T[5] - T[2]) + l2 * (T[8] - T[2]) - cz) > 1e-9;
                    break;
                }
            }
        }
        CHECK(m && checked == m->nt && m->nt > nt);
        CHECK_MSG(bad == 0, "%zu of %zu output triangles leave the input TIN's surface", bad, checked);
        if (m)
            CHECK_NEAR(parcel_area(m, 0), 30.0 * 15, 1e-9 * 450);
        free(tri2);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

static int cancel_cb(double f, const char *stage, void *user)
{
    (void)stage;
    (void)user;
    return f < 0.5;
}

TEST(tin_cancel_and_allocation_failures)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m = NULL;
    trs_progress prog;
    trs_tin_opts o;
    long nalloc, k, nomem = 0, ok = 0, other = 0;
    random_points(&b, 600, 0, 0, 1000);
    grid_parcels(&b, 100, 100, 800, 800, 3, 3);
    inb_rect(&b, b.nparcels, 150, 150, 420, 420, 0); /* overlaps and crosses */
    in = inb_input(&b);
    tin_opts_defaults(&o);
    o.max_edge = 120;
    trs_ctx_create(&ctx);
    trs_progress_init(&prog, cancel_cb, NULL);
    CHECK_EQ_INT(tin_build(ctx, &in, &o, &prog, &m), TRS_ERR_CANCELLED);
    CHECK(m == NULL);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(tin_build(ctx, &in, &o, NULL, &m), TRS_OK);
    nalloc = trs_debug_fail_alloc_after(-1);
    tin_mesh_destroy(m);
    CHECK(nalloc > 10);
    for (k = 0; k < nalloc + 2; k++) {
        int rc;
        m = NULL;
        trs_debug_fail_alloc_after(k);
        rc = tin_build(ctx, &in, &o, NULL, &m);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM) {
            nomem++;
            CHECK(m == NULL);
        } else if (rc == TRS_OK) {
            ok++;
            tin_mesh_destroy(m);
        } else {
            other++;
        }
    }
    CHECK_MSG(other == 0, "%ld failures that were not NOMEM", other);
    CHECK(nomem >= nalloc - 1);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* the public API through a scene at UTM coordinates */
TEST(tin_scene_api_utm)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    trs_tin_view v;
    trs_tin_opts o;
    wkbbuf w[3];
    const unsigned char *wkbs[3];
    size_t sizes[3];
    int64_t fids[3] = {7, 9, 12};
    const char *veg[1] = {"corn"};
    double areas[3] = {1, 1, 1};
    double X = 446000, Y = 3593000;
    double r0[8] = {X, Y, X + 100, Y, X + 100, Y + 100, X, Y + 100};
    double r1[8] = {X + 100, Y, X + 250, Y, X + 250, Y + 100, X + 100, Y + 100};
    double h1[8] = {X + 150, Y + 20, X + 150, Y + 60, X + 190, Y + 60, X + 190, Y + 20};
    double r2[8] = {X + 150, Y + 20, X + 190, Y + 20, X + 190, Y + 60, X + 150, Y + 60};
    const double *rings1[2] = {r1, h1};
    int n4[2] = {4, 4};
    double *pts = malloc(3000 * 3 * sizeof(double));
    memset(w, 0, sizeof w);
    wkb_polygon(&w[0], 1, n4, (const double *const[]){r0});
    wkb_polygon(&w[1], 2, n4, rings1);
    wkb_polygon(&w[2], 1, n4, (const double *const[]){r2});
    for (int i = 0; i < 3; i++)
        wkbs[i] = w[i].p, sizes[i] = w[i].n;
    for (int i = 0; i < 3000; i++) {
        pts[3 * i] = X - 20 + urand() * 300;
        pts[3 * i + 1] = Y - 20 + urand() * 140;
        pts[3 * i + 2] = 30 + urand();
    }
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(trs_scene_create(ctx, NULL, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 3, wkbs, sizes, fids, 1, veg, areas,
                                           sizeof(double)), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_ERR_MISUSE); /* no elevation */
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 3000, pts, 3 * sizeof(double)), TRS_OK);
    trs_tin_opts_init(&o);
    o.min_angle = 45;
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, &o, NULL, NULL), TRS_ERR_MISUSE);
    trs_tin_opts_init(&o);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, &o, NULL, NULL), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_OK);
    CHECK(v.parcels == 3 && v.vertices > 3000 && v.origin[0] > 4e5 && v.origin[1] > 3e6);
    {
        double want[3] = {10000, 15000 - 1600, 1600}, got[3] = {0, 0, 0};
        int badfid = 0;
        for (size_t p = 0; p < 3; p++)
            for (size_t k = v.parcel_tri_start[p]; k < v.parcel_tri_start[p + 1]; k++) {
                const int32_t *t = v.tris + 3 * k;
                got[p] += tri_area(v.xyz + 3 * t[0], v.xyz + 3 * t[1], v.xyz + 3 * t[2]);
                badfid += v.tri_fid[k] != fids[p] || v.tri_parcel[k] != (int32_t)p;
            }
        for (size_t k = v.parcel_tri_start[3]; k < v.triangles; k++)
            badfid += v.tri_fid[k] != TRS_FID_OUTSIDE || v.tri_parcel[k] != -1;
        CHECK_EQ_INT(badfid, 0);
        for (int p = 0; p < 3; p++)
            CHECK_NEAR(got[p], want[p], 1e-9 * want[p]);
        for (size_t i = 0; i < v.vertices; i++)
            CHECK(fabs(v.xyz[3 * i]) < 1000 && fabs(v.xyz[3 * i + 1]) < 1000);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    for (int i = 0; i < 3; i++)
        wkb_free(&w[i]);
    free(pts);
}

/* messy layers: random overlapping / crossing polygons, shared edges with
 * extra vertices on one side, repeated vertices, near-duplicates, points
 * on segments, parcels partly outside the points */
TEST(tin_fuzz_messy_layers)
{
    int fails = 0;
    for (int round = 0; round < (getenv("TIN_FUZZ") ? atoi(getenv("TIN_FUZZ")) : 40); round++) {
        inb b = {0};
        trs_ctx *ctx;
        tin_input in;
        tin_mesh *m = NULL;
        checkopt co = {0, 0, NULL, 0};
        int rc, np = 50 + (int)(urand() * 400);
        double S = (round & 1) ? 1.0 : 1e-3; /* metres or millimetres scale */
        double OX = (round & 2) ? 4e5 : 0, OY = (round & 2) ? 3.6e6 : 0;
        for (int i = 0; i < np; i++) {
            double x = urand() * 1000, y = urand() * 1000;
            if (round % 5 == 0) /* a lattice: many exact collinearities with the rings */
                x = floor(x / 50) * 50, y = floor(y / 50) * 50;
            inb_point(&b, OX + x * S, OY + y * S, zfun(x, y));
        }
        for (int q = 0; q < 12; q++) {
            double r[24];
            int n = 3 + (int)(urand() * 6);
            double cx = urand() * 1100 - 50, cy = urand() * 1100 - 50, rad = 30 + urand() * 300;
            for (int k = 0; k < n; k++) {
                double a = 2 * 3.14159265358979 * (k + 0.3 * urand()) / n;
                double x = cx + rad * cos(a), y = cy + rad * sin(a);
                if (round % 5 == 0)
                    x = floor(x / 25) * 25, y = floor(y / 25) * 25;
                r[2 * k] = OX + x * S;
                r[2 * k + 1] = OY + y * S;
            }
            if (q % 4 == 3 && b.nrings) {
                /* copy part of the previous ring (shared edge) with an extra
                 * vertex on it and a repeated vertex */
                size_t o = b.ring_off[b.nrings - 1];
                double *pr = b.ring_xy + 2 * o;
                double e[10] = {pr[2], pr[3], 0.5 * (pr[0] + pr[2]), 0.5 * (pr[1] + pr[3]), pr[0], pr[1], pr[0], pr[1],
                                pr[0] + (pr[0] - pr[2]) * 0.5 + 20 * S, pr[1] - (pr[3] - pr[1]) * 0.5 + 25 * S};
                inb_ring(&b, b.nparcels, e, 5, 0);
                continue;
            }
            inb_ring(&b, b.nparcels, r, (size_t)n, 0);
            if (q % 3 == 1) { /* a near-duplicate of a vertex of it, 3 mm away */
                double t[6] = {r[0] + 0.003 * (S == 1.0), r[1], r[0] + 40 * S, r[1] - 60 * S, r[0] + 80 * S, r[1] + 5 * S};
                inb_ring(&b, b.nparcels, t, 3, 0);
            }
            if (q % 5 == 2) /* an elevation point exactly on a segment */
                inb_point(&b, 0.5 * (r[0] + r[2]), 0.5 * (r[1] + r[3]), 1.0);
        }
        in = inb_input(&b);
        trs_ctx_create(&ctx);
        trs_tin_opts o;
        {
            tin_opts_defaults(&o);
            o.snap_tolerance = 0.01 * S;
            if (round % 4 == 1)
                o.max_edge = 80 * S, o.min_angle = 15;
            if (round % 4 == 3)
                o.max_edge = 60 * S; /* max_edge alone keeps the terrain's edges */
            rc = tin_build(ctx, &in, &o, NULL, &m);
        }
        if (rc != TRS_OK) {
            fails++;
            fprintf(stderr, "fuzz round %d: rc %d %s\n", round, rc, trs_ctx_errmsg(ctx));
        } else {
            check_mesh(&in, m, &co);
            if (round % 4 != 1) {
                /* the surface inside the points' hull is the points-only
                 * TIN's (rings reach outside the hull here: no slope bound
                 * on the extrapolated part) */
                tin_input pin = in;
                tin_mesh *z = NULL;
                trs_tin_opts po;
                tin_opts_defaults(&po);
                po.snap_tolerance = o.snap_tolerance; /* the same points merged */
                pin.nrings = pin.nparcels = 0;
                /* 1e-9 relative (of Z and of the extent), except at
                 * millimetre scale with UTM offsets: there a Steiner vertex
                 * on a terrain edge is off that edge by its coordinates'
                 * rounding (4e5 * 2^-52, a few 1e-10 m, i.e. 1e-10 of the
                 * 1 m extent), the terrain is 1000x steeper (zfun of
                 * unscaled x: ~100 m/m) and slivers along boundaries
                 * magnify that: worst seen 9e-8 of the extent in 1000
                 * rounds (TIN_FUZZ=1000 TIN_DEBUG=1) */
                if (tin_build(ctx, &pin, &po, NULL, &z) == TRS_OK)
                    check_terrain_surface(m, z, 200, 0, 1e-9, (S < 1 && OX != 0) ? 1e-6 : 1e-9);
                else
                    CHECK_MSG(0, "fuzz round %d: points-only reference failed", round);
                tin_mesh_destroy(z);
            }
        }
        tin_mesh_destroy(m);
        trs_ctx_destroy(ctx);
        inb_free(&b);
    }
    CHECK_EQ_INT(fails, 0);
}

TEST(tin_parcel_vertex_at_reprojection_noise_from_a_point_merges)
{
    inb b = {0};
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m;
    double X = 4.0e5, Y = 3.6e6;
    random_points(&b, 500, X, Y, 300);
    inb_point(&b, X + 100, Y + 100, 7.0);
    inb_point(&b, X + 200, Y + 100, 8.0);
    {
        double r[8] = {X + 100 + 3e-9, Y + 100 - 2e-9, X + 200 - 1e-9, Y + 100, X + 200, Y + 200, X + 100, Y + 200};
        inb_ring(&b, 0, r, 4, 0);
    }
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    m = build(&in, NULL, ctx);
    if (m) {
        size_t close = 0;
        for (size_t i = 0; i < m->nv; i++)
            for (size_t j = i + 1; j < m->nv; j++)
                close += hypot(m->xyz[3 * i] - m->xyz[3 * j], m->xyz[3 * i + 1] - m->xyz[3 * j + 1]) < 1e-6;
        CHECK_EQ_INT(close, 0);
        CHECK_NEAR(parcel_area(m, 0), 10000, 1e-9 * 1e4 + 1e-5);
    }
    tin_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* DEM through the scene: plane sampled at cell centres, Z of every vertex
 * must be the plane (bilinear is exact on planes); allocation failures in
 * trs_scene_build_tin leave the scene usable and leak nothing */
TEST(tin_scene_dem_plane_and_alloc_walk)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    trs_tin_view v;
    wkbbuf w = {0};
    const unsigned char *wkbs[1];
    size_t sizes[1];
    int64_t fids[1] = {3};
    const char *veg[1] = {"corn"};
    double areas[1] = {1};
    double X = 446000, Y = 3593000, gt[6] = {X - 50, 2.0, 0, Y + 150, 0, -2.0};
    double r0[10] = {X + 1.3, Y + 2.7, X + 90.1, Y + 4.4, X + 95.5, Y + 88.8, X + 40, Y + 60, X + 3.3, Y + 91.9};
    int n5[1] = {5};
    size_t W = 120, H = 110;
    float *z = malloc(W * H * sizeof(float));
    long nalloc, nomem = 0, other = 0;
    for (size_t r = 0; r < H; r++)
        for (size_t c = 0; c < W; c++) {
            double x = gt[0] + (c + 0.5) * gt[1], y = gt[3] + (r + 0.5) * gt[5];
            z[r * W + c] = (float)(16 + 0.125 * (x - X) - 0.0625 * (y - Y));
        }
    wkb_polygon(&w, 1, n5, (const double *const[]){r0});
    wkbs[0] = w.p, sizes[0] = w.n;
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(trs_scene_create(ctx, NULL, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, wkbs, sizes, fids, 1, veg, areas,
                                           sizeof(double)), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, -9999, 2000), TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    nalloc = trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_OK);
    {
        double worst = 0;
        for (size_t i = 0; i < v.vertices; i++) {
            double x = v.xyz[3 * i] + v.origin[0], y = v.xyz[3 * i + 1] + v.origin[1];
            worst = fmax(worst, fabs(v.xyz[3 * i + 2] + v.origin[2] - (16 + 0.125 * (x - X) - 0.0625 * (y - Y))));
        }
        CHECK_MSG(worst < 1e-4, "worst DEM Z error %g", worst);
        CHECK(v.vertices < 2000 + 100);
    }
    for (long k = 0; k < nalloc + 1; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = trs_scene_build_tin(ctx, s, NULL, NULL, NULL);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM) {
            nomem++;
            CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_OK); /* the previous TIN is kept */
        } else if (rc != TRS_OK) {
            other++;
        }
    }
    CHECK_EQ_INT(other, 0);
    CHECK(nomem >= nalloc - 1);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    wkb_free(&w);
    free(z);
}

/* ---- issue 12: no walls where the elevation data end ------------------------ */

/* steepest in-parcel triangle of m (degrees) */
static double parcel_slope_max(const tin_mesh *m)
{
    double s = 0;
    for (size_t k = 0; k < m->parcel_tri_start[m->nparcels]; k++)
        s = fmax(s, tri_slope(m, k));
    return s;
}

/* the "fid F: A m^2 (P %)" entry of the extrapolation warning; 0 if absent */
static int warn_entry(const char *text, long long fid, double *area, double *pct)
{
    char key[64];
    const char *p;
    snprintf(key, sizeof key, "fid %lld: ", fid);
    p = strstr(text, key);
    if (!p)
        return 0;
    return sscanf(p + strlen(key), "%lf m^2 (%lf %%)", area, pct) == 2;
}

static double gentle_z(double x, double y) /* 1-4 degree land with a low swell */
{
    return 100 + 0.03 * x + 0.04 * y + 2.0 * sin(x / 150) * cos(y / 170);
}

/* Random survey points in a block with a ragged lobe (bays between its
 * fingers) whose convex hull lies inside the outer parcels, at UTM scale
 * (the old linear Z along the long hull triangles made walls where points
 * a few decimetres inside differ by decimetres to metres): in-parcel
 * triangles are never steeper than the points' own Delaunay triangles
 * with no edge over 3x the median edge, + 2 degrees (issue 12's check);
 * Z stays within the data's range (the fill has no overshoot); the warning
 * names the elevation points and gives each parcel's extrapolated area. */
TEST(tin_points_hull_inside_parcels_no_walls)
{
    inb b = {0};
    double X = 4.1e5, Y = 3.6e6;
    trs_ctx *ctx;
    logbuf lb;
    tin_input in, pin;
    tin_mesh *m, *z;
    lb.text[0] = 0;
    for (int i = 0; i < 5000; i++) { /* a survey over a 780 x 740 m block */
        double x = urand() * 780 - 400, y = urand() * 740 - 380, zz = gentle_z(x, y) + 0.002 * (urand() - 0.5);
        inb_point(&b, X + x, Y + y, zz);
    }
    for (int i = 0; i < 1500; i++) { /* and a ragged lobe beyond it (bays between its fingers) */
        double a = urand() * 3.14159265358979, r = 380 + urand() * 60 * (0.5 + 0.5 * sin(7 * a));
        double x = r * cos(a), y = r * sin(a), zz = gentle_z(x, y) + 0.002 * (urand() - 0.5);
        if (y > 360)
            inb_point(&b, X + x, Y + y, zz);
    }
    grid_parcels(&b, X - 500, Y - 500, 1000, 1000, 8, 8);
    in = inb_input(&b);
    pin = in;
    pin.nrings = pin.nparcels = 0;
    trs_ctx_create(&ctx);
    trs_ctx_set_log(ctx, log_cb, &lb);
    m = build(&in, NULL, ctx);
    z = build(&pin, NULL, ctx);
    if (m && z) {
        uint8_t *cov = cover_flags(z);
        double sref = 0, smax = parcel_slope_max(m), area, pct, *len = malloc(3 * z->nt * sizeof(double)), lim;
        size_t nbad = 0;
        /* issue 12's reference: the points' Delaunay triangles with no edge
         * longer than 3 x the median edge */
        for (size_t k = 0; k < z->nt; k++)
            for (int e = 0; e < 3; e++)
                len[3 * k + e] = elen(z, (size_t)z->tri[3 * k + e], (size_t)z->tri[3 * k + (e + 1) % 3]);
        qsort(len, 3 * z->nt, sizeof(double), cmp_d);
        lim = 3.0 * len[3 * z->nt / 2];
        for (size_t k = 0; k < z->nt; k++) {
            int ok = 1;
            for (int e = 0; e < 3; e++)
                ok &= elen(z, (size_t)z->tri[3 * k + e], (size_t)z->tri[3 * k + (e + 1) % 3]) <= lim;
            if (ok)
                sref = fmax(sref, tri_slope(z, k));
        }
        free(len);
        for (size_t k = 0; k < m->parcel_tri_start[m->nparcels]; k++) {
            nbad += tri_slope(m, k) > sref + 2.0;
            if (getenv("TIN_DEBUG") && tri_slope(m, k) > sref + 2.0)
                for (int e = 0; e < 3; e++) {
                    const double *v = m->xyz + 3 * m->tri[3 * k + e];
                    size_t kz = 0;
                    double zr = surf_z(z, v, &kz);
                    fprintf(stderr, "steep %zu: %.6f %.6f %.6f tag %d  ref z %.6f cov %d\n", k, v[0] - X, v[1] - Y, v[2],
                            m->tri_parcel[k], zr, isfinite(zr) ? cov[kz] : -1);
                }
        }
        if (getenv("TIN_DEBUG"))
            fprintf(stderr, "in-parcel steepest %.3f deg, the data's (issue 12's rule) %.3f deg\n", smax, sref);
        CHECK_MSG(nbad == 0, "%zu in-parcel triangles steeper than %.3f + 2 deg (steepest %.3f)", nbad, sref, smax);
        /* the extrapolation stays near the land's own continuation (the
         * swell is 2 m; noise 3 cm; the trend plane continues it) */
        for (size_t v = 0; v < m->nv; v++) {
            double zz = m->xyz[3 * v + 2], zt = gentle_z(m->xyz[3 * v] - X, m->xyz[3 * v + 1] - Y);
            CHECK_MSG(isfinite(zz) && fabs(zz - zt) < 4.0, "vertex %zu Z %g, the land's %g", v, zz, zt);
            if (!(isfinite(zz) && fabs(zz - zt) < 4.0))
                break;
        }
        /* the corner parcel (first of grid_parcels, 125 m square at
         * (-500, -500)) lies outside the data but for at most 25 x 5 m
         * (the block starts at (-400, -380); its hull is a bit smaller) */
        CHECK_MSG(strstr(lb.text, "outside the elevation points' coverage") != NULL, "warning: %s", lb.text);
        CHECK_MSG(warn_entry(lb.text, b.fid[0], &area, &pct), "no entry for fid %lld: %s", (long long)b.fid[0], lb.text);
        CHECK_MSG(area >= 125.0 * 125.0 - 125.0 - 0.05 && area <= 125.0 * 125.0 + 0.05, "area %.1f", area);
        CHECK_MSG(pct >= 99.2 - 0.05 && pct <= 100.0 + 0.05, "share %.1f %%", pct);
        /* a parcel at the centre lies in the data: not listed */
        for (size_t p = 0; p < b.nparcels; p++) {
            double cx = 0, cy = 0;
            size_t r0 = 0;
            for (size_t r = 0; r < b.nrings; r++)
                if ((size_t)b.ring_parcel[r] == p && !b.ring_hole[r]) {
                    r0 = r;
                    break;
                }
            for (size_t k = b.ring_off[r0]; k < b.ring_off[r0 + 1]; k++)
                cx += b.ring_xy[2 * k] - X, cy += b.ring_xy[2 * k + 1] - Y;
            cx /= (double)(b.ring_off[r0 + 1] - b.ring_off[r0]);
            cy /= (double)(b.ring_off[r0 + 1] - b.ring_off[r0]);
            if (hypot(cx, cy) < 150)
                CHECK_MSG(!warn_entry(lb.text, b.fid[p], &area, &pct), "central parcel fid %lld listed: %s",
                          (long long)b.fid[p], lb.text);
        }
        free(cov);
    }
    tin_mesh_destroy(m);
    tin_mesh_destroy(z);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* The lean build (points + parcels, no refinement: the copy of the points'
 * triangulation goes after the ring vertices and the Z pass makes it again
 * when a vertex needs it): at UTM scale, parcels reaching past the points'
 * hull (their crossings near extrapolated ring vertices and the fill's
 * vertices need the points' triangulation in the Z pass).  Every vertex
 * strictly inside a covered triangle of the points' own Delaunay
 * triangulation (built without parcels, interpolated here) has exactly
 * that linear Z (1e-9 m); and every allocation failing on the way is
 * TRS_ERR_NOMEM with nothing leaked. */
TEST(tin_lean_build_z_is_the_points_interpolation_and_survives_allocation_failures)
{
    inb b = {0};
    double X = 6.2e5, Y = 4.1e6;
    trs_ctx *ctx;
    tin_input in, pin;
    tin_mesh *m, *z;
    long nalloc, k, nomem = 0, other = 0;
    size_t nchk = 0, nbad = 0;
    for (int i = 0; i < 1500; i++) { /* a 500 m survey block under 700 m of parcels */
        double x = urand() * 500 - 250, y = urand() * 500 - 250;
        inb_point(&b, X + x, Y + y, gentle_z(x, y));
    }
    grid_parcels(&b, X - 350, Y - 350, 700, 700, 6, 6);
    in = inb_input(&b);
    pin = in;
    pin.nrings = pin.nparcels = 0;
    trs_ctx_create(&ctx);
    trs_ctx_set_log(ctx, NULL, NULL);
    m = build(&in, NULL, ctx);
    z = build(&pin, NULL, ctx);
    if (m && z) {
        uint8_t *cov = cover_flags(z);
        for (size_t v = 0; v < m->nv; v++) {
            const double *p = m->xyz + 3 * v;
            size_t kz = 0;
            double zr = surf_z(z, p, &kz);
            int corner = 0;
            if (!isfinite(zr) || !cov[kz])
                continue;
            for (int e = 0; e < 3; e++)
                corner |=
                           hypot(z->xyz[3 * z->tri[3 * kz + e]] - p[0], z->xyz[3 * z->tri[3 * kz + e] + 1] - p[1]) < 1e-6;
            if (corner)
                continue; /* an elevation point (its own Z) */
            nchk++; /* ring vertices inside, crossings on the points' edges (linear along them) */
            nbad += fabs(p[2] - zr) > 1e-9;
        }
        free(cov);
        CHECK_MSG(nchk > 500, "only %zu vertices inside covered triangles", nchk);
        CHECK_MSG(nbad == 0, "%zu of %zu vertices off the points' linear interpolation", nbad, nchk);
    }
    tin_mesh_destroy(m);
    tin_mesh_destroy(z);
    trs_debug_fail_alloc_after(-1);
    m = build(&in, NULL, ctx);
    nalloc = trs_debug_fail_alloc_after(-1);
    tin_mesh_destroy(m);
    CHECK(nalloc > 10);
    for (k = 0; k < nalloc + 2; k++) {
        int rc;
        m = NULL;
        trs_debug_fail_alloc_after(k);
        rc = tin_build(ctx, &in, NULL, NULL, &m);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM) {
            nomem++;
            CHECK(m == NULL);
        } else if (rc == TRS_OK) {
            tin_mesh_destroy(m);
        } else {
            other++;
        }
    }
    CHECK_MSG(other == 0, "%ld failures that were not NOMEM", other);
    CHECK(nomem >= nalloc - 1);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* A DEM-like Z source (tin_input.zfunc) with nodata: a plane of ~3 degrees
 * inside a disc, NaN outside it and in a hole; the points are its grid
 * nodes that have data (as the DEM glue passes them).  The contract: NaN
 * means "no data here"; such vertices are extrapolated smoothly from the
 * vertices with data, exactly like the points' uncovered land.  Planar
 * land is extrapolated as that plane: every vertex, with data or not, has
 * the plane's Z (1e-9 m), and the warning names the DEM. */
static double disc_dem(void *user, double x, double y)
{
    (void)user;
    if (hypot(x, y) > 300 || hypot(x - 100, y - 50) < 60)
        return NAN;
    return 50 + 0.04 * x - 0.03 * y;
}

TEST(tin_zfunc_nan_means_no_data_and_is_filled_smoothly)
{
    for (int kind = 0; kind < 2; kind++) {
        inb b = {0};
        trs_ctx *ctx;
        logbuf lb;
        tin_input in;
        tin_mesh *m;
        double splane = atan(hypot(0.04, 0.03)) * 180 / 3.14159265358979323846;
        lb.text[0] = 0;
        for (int i = -40; i <= 40; i++)
            for (int j = -40; j <= 40; j++) {
                double x = i * 10.0, y = j * 10.0, zz = disc_dem(NULL, x, y);
                if (isfinite(zz))
                    inb_point(&b, x, y, zz);
            }
        grid_parcels(&b, -397, -403, 800, 790, 6, 6);
        in = inb_input(&b);
        in.zfunc = disc_dem;
        in.src_kind = kind ? TIN_SRC_DEM : TIN_SRC_AUTO;
        trs_ctx_create(&ctx);
        trs_ctx_set_log(ctx, log_cb, &lb);
        m = build(&in, NULL, ctx);
        if (m) {
            size_t bad = 0, nbad = 0;
            for (size_t v = 0; v < m->nv; v++) {
                const double *p = m->xyz + 3 * v;
                double zz = 50 + 0.04 * p[0] - 0.03 * p[1];
                if (!isfinite(p[2]) || fabs(zz - p[2]) > 1e-6) {
                    if (getenv("TIN_DEBUG") && bad < 5)
                        fprintf(stderr, "dem v %.6f %.6f z %.9f plane %.9f\n", p[0], p[1], p[2], zz);
                    bad++;
                }
            }
            CHECK_MSG(bad == 0, "%zu vertices with a wrong Z", bad);
            for (size_t k = 0; k < m->parcel_tri_start[m->nparcels]; k++) {
                nbad += tri_slope(m, k) > splane + 2.0;
                if (getenv("TIN_DEBUG") && tri_slope(m, k) > splane + 2.0)
                    for (int e = 0; e < 3; e++) {
                        const double *v = m->xyz + 3 * m->tri[3 * k + e];
                        fprintf(stderr, "steep %zu: %.6f %.6f %.6f dem %.6f\n", k, v[0], v[1], v[2], disc_dem(NULL, v[0], v[1]));
                    }
            }
            CHECK_MSG(nbad == 0, "%zu in-parcel triangles steeper than the plane's %.3f + 2 deg (steepest %.3f)", nbad,
                      splane, parcel_slope_max(m));
            CHECK_MSG(strstr(lb.text, "outside the DEM") != NULL && strstr(lb.text, "elevation points") == NULL,
                      "warning: %s", lb.text);
        }
        tin_mesh_destroy(m);
        trs_ctx_destroy(ctx);
        inb_free(&b);
    }
}

/* Inside the data's coverage refinement keeps the terrain's surface
 * exactly; outside it the harmonic fill is recomputed on the refined mesh
 * and may come out a little steeper (seen with other random streams,
 * TIN_FUZZ=90 / 300: up to 0.2 deg at 3.6 deg): allowed 0.5 deg.  Before
 * the coverage rule the refinement made walls 1.3 deg steeper than the
 * unrefined TIN's steepest (83.9 against 82.7) and in-parcel triangles far
 * over issue 12's bound (checked too). */
#define TIN_REFINE_SLOPE_SLACK 0.5

/* Issue 12 item 4: refinement never makes the terrain worse.  On the
 * survey block whose hull lies inside the outer parcels (UTM scale), with
 * --min-angle 25 --max-edge 20, --max-edge 20 alone and --min-angle 25
 * alone: no triangle steeper than the unrefined TIN's steepest (in the
 * parcels and outside them), and no triangle with a vertex the refinement
 * added (one the unrefined TIN lacks) of plan area below 1e-4 m^2. */
TEST(tin_refinement_never_makes_the_terrain_worse)
{
    inb b = {0};
    double X = 4.1e5, Y = 3.6e6;
    trs_ctx *ctx;
    tin_input in;
    tin_mesh *m0, *zr;
    for (int i = 0; i < 4000; i++) {
        double x = urand() * 470 + 60, y = urand() * 500 + 40;
        inb_point(&b, X + x, Y + y, gentle_z(x, y) + 0.002 * (urand() - 0.5));
    }
    grid_parcels(&b, X, Y, 600, 600, 6, 6);
    /* small features real layers have: a point 3 mm from a boundary, a
     * parcel corner 5 mm from a neighbour's boundary (kept at --snap
     * 0.001), a 4 mm gap between two parcels */
    inb_point(&b, X + 250, Y + 300.003, gentle_z(250, 300));
    {
        double t1[6] = {X + 130, Y + 200.005, X + 170, Y + 260, X + 110, Y + 250};
        double t2[8] = {X + 330, Y + 330, X + 350, Y + 330, X + 350, Y + 350, X + 330, Y + 350};
        double t3[8] = {X + 350.004, Y + 330, X + 370, Y + 330, X + 370, Y + 350, X + 350.004, Y + 350};
        inb_ring(&b, b.nparcels, t1, 3, 0);
        inb_ring(&b, b.nparcels, t2, 4, 0);
        inb_ring(&b, b.nparcels, t3, 4, 0);
    }
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    {
        tin_input pin = in;
        pin.nrings = pin.nparcels = 0;
        zr = build(&pin, NULL, ctx);
    }
    {
        trs_tin_opts o0;
        tin_opts_defaults(&o0);
        o0.snap_tolerance = 0.001;
        m0 = build(&in, &o0, ctx);
    }
    for (int mode = 0; m0 && zr && mode < 3; mode++) {
        trs_tin_opts o;
        tin_mesh *m;
        vsort *vs = malloc(m0->nv * sizeof *vs);
        double s0 = 0, s1 = 0, amin = INFINITY;
        size_t nsteep = 0, nsmall = 0;
        tin_opts_defaults(&o);
        o.snap_tolerance = 0.001;
        o.min_angle = mode == 1 ? 0 : 25;
        o.max_edge = mode == 2 ? 0 : 20;
        m = build(&in, &o, ctx);
        if (!m) {
            free(vs);
            break;
        }
        for (size_t k = 0; k < m0->nt; k++)
            s0 = fmax(s0, tri_slope(m0, k));
        for (size_t v = 0; v < m0->nv; v++)
            vs[v].x = m0->xyz[3 * v], vs[v].y = m0->xyz[3 * v + 1], vs[v].i = 0;
        qsort(vs, m0->nv, sizeof *vs, cmp_vs);
        for (size_t k = 0; k < m->nt; k++) {
            const int32_t *t = m->tri + 3 * k;
            double s = tri_slope(m, k), ar;
            int added = 0;
            s1 = fmax(s1, s);
            nsteep += s > s0 + TIN_REFINE_SLOPE_SLACK;
            for (int e = 0; e < 3; e++)
                added |= vfind(vs, m0->nv, m->xyz[3 * t[e]], m->xyz[3 * t[e] + 1]) < 0;
            ar = tri_area(m->xyz + 3 * t[0], m->xyz + 3 * t[1], m->xyz + 3 * t[2]);
            if (added) {
                amin = fmin(amin, ar);
                nsmall += ar < 1e-4;
            }
        }
        if (getenv("TIN_DEBUG"))
            fprintf(stderr, "refine mode %d: unrefined steepest %.4f, refined %.4f, smallest added %.3g m^2, nt %zu -> %zu\n", mode, s0, s1, amin, m0->nt, m->nt);
        {
            /* issue 12's bound on the refined TIN's in-parcel triangles */
            double lim, sref = 0, *len = malloc(3 * zr->nt * sizeof(double));
            size_t nover = 0;
            for (size_t k = 0; k < zr->nt; k++)
                for (int e = 0; e < 3; e++)
                    len[3 * k + e] = elen(zr, (size_t)zr->tri[3 * k + e], (size_t)zr->tri[3 * k + (e + 1) % 3]);
            qsort(len, 3 * zr->nt, sizeof(double), cmp_d);
            lim = 3.0 * len[3 * zr->nt / 2];
            for (size_t k = 0; k < zr->nt; k++) {
                int ok = 1;
                for (int e = 0; e < 3; e++)
                    ok &= elen(zr, (size_t)zr->tri[3 * k + e], (size_t)zr->tri[3 * k + (e + 1) % 3]) <= lim;
                if (ok)
                    sref = fmax(sref, tri_slope(zr, k));
            }
            free(len);
            for (size_t k = 0; k < m->parcel_tri_start[m->nparcels]; k++)
                nover += tri_slope(m, k) > sref + 2.0;
            CHECK_MSG(nover == 0, "mode %d: %zu in-parcel triangles over the data's %.3f + 2 deg", mode, nover, sref);
        }
        CHECK_MSG(nsteep == 0, "mode %d: %zu triangles steeper than the unrefined TIN's %.4f deg + 0.5 (steepest %.4f)", mode,
                  nsteep, s0, s1);
        CHECK_MSG(nsmall == 0, "mode %d: %zu triangles of the refinement under 1e-4 m^2 (smallest %.3g)", mode, nsmall,
                  amin);
        CHECK(m->nt > m0->nt);
        tin_mesh_destroy(m);
        free(vs);
    }
    tin_mesh_destroy(m0);
    tin_mesh_destroy(zr);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* Issue 12 item 7: shared boundaries stay shared.  A jittered lattice of
 * quadrilateral parcels (UTM scale): neighbours share their corners bit
 * for bit (and so their edges), the shared edges run at every angle, and
 * random elevation points put Steiner vertices on both sides of them.  With
 * --snap 0, 0.01 and 0.1: no overlap warning, and every parcel's tagged
 * area equals its shoelace area to 1e-9 relative. */
TEST(tin_shared_boundaries_stay_shared_at_any_snap)
{
    enum { NX = 9, NY = 8 };
    inb b = {0};
    double X = 4.3e5, Y = 3.61e6, gx[NX + 1][NY + 1], gy[NX + 1][NY + 1], want[NX * NY];
    for (int i = 0; i <= NX; i++)
        for (int j = 0; j <= NY; j++) {
            gx[i][j] = X + 60.0 * i + (i && i < NX ? 25.0 * (urand() - 0.5) : 0) + 0.123456789 * j;
            gy[i][j] = Y + 55.0 * j + (j && j < NY ? 25.0 * (urand() - 0.5) : 0) + 0.0987654321 * i;
        }
    for (int i = 0; i < 30000; i++) {
        double x = urand() * 620 - 30, y = urand() * 520 - 30;
        inb_point(&b, X + x, Y + y, gentle_z(x, y));
    }
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            double r[8] = {gx[i][j], gy[i][j], gx[i + 1][j], gy[i + 1][j], gx[i + 1][j + 1], gy[i + 1][j + 1], gx[i][j + 1], gy[i][j + 1]};
            want[b.nparcels] = fabs(ring_area(r, 4));
            inb_ring(&b, b.nparcels, r, 4, 0);
        }
    for (int s = 0; s < 3; s++) {
        trs_ctx *ctx;
        logbuf lb;
        trs_tin_opts o;
        tin_input in = inb_input(&b);
        tin_mesh *m;
        lb.text[0] = 0;
        tin_opts_defaults(&o);
        o.snap_tolerance = s == 0 ? 0 : (s == 1 ? 0.01 : 0.1);
        trs_ctx_create(&ctx);
        trs_ctx_set_log(ctx, log_cb, &lb);
        m = build(&in, &o, ctx);
        if (m) {
            double worst = 0;
            size_t nzero = 0;
            CHECK_MSG(strstr(lb.text, "overlapping") == NULL, "snap %g: %s", o.snap_tolerance, lb.text);
            for (size_t p = 0; p < b.nparcels; p++)
                worst = fmax(worst, fabs(parcel_area(m, p) - want[p]) / want[p]);
            CHECK_MSG(worst <= 1e-9, "snap %g: tagged areas off by up to %.3g relative", o.snap_tolerance, worst);
            for (size_t k = 0; k < m->nt; k++) {
                const int32_t *t = m->tri + 3 * k;
                nzero += !(tri_area(m->xyz + 3 * t[0], m->xyz + 3 * t[1], m->xyz + 3 * t[2]) > 0);
            }
            CHECK_MSG(nzero == 0, "snap %g: %zu triangles of zero area", o.snap_tolerance, nzero);
        }
        tin_mesh_destroy(m);
        trs_ctx_destroy(ctx);
    }
    inb_free(&b);
}

/* Mixed-crop strips (strips.c + tin_build's cuts): on a rotated square with
 * a hole, a concave L and a one-crop parcel, each strip's tagged plan area
 * is its vegetation's share of the parcel (the chords are edges, so the
 * split is exact up to the bisection), every triangle of a strip lies in
 * its band across the bearing, and the one-crop parcel has no strip. */
TEST(tin_mixed_strips_split_areas_exactly)
{
    inb b = {0};
    double sq[8], hole[8], L[12] = {300, -100, 520, -100, 520, -40, 380, -40, 380, 120, 300, 120};
    double one[8] = {-300, -250, -150, -250, -150, -120, -300, -120};
    double areas[3 * 3] = {3.0, 2.0, 1.0, /* p0 */ 1.0, NAN, 1.0, /* p1 */ 0.0, 4.0, NAN /* p2 */};
    double a = 20.0 * TRS_PI / 180.0, c = cos(a), s = sin(a);
    double base[8] = {-100, -100, 100, -100, 100, 100, -100, 100};
    double hb[8] = {-50, -20, -50, 40, 10, 40, 10, -20};
    trs_ctx *ctx;
    strip_plan sp;
    tin_input in;
    tin_mesh *m;
    for (int k = 0; k < 4; k++) {
        sq[2 * k] = c * base[2 * k] - s * base[2 * k + 1];
        sq[2 * k + 1] = s * base[2 * k] + c * base[2 * k + 1];
        hole[2 * k] = c * hb[2 * k] - s * hb[2 * k + 1];
        hole[2 * k + 1] = s * hb[2 * k] + c * hb[2 * k + 1];
    }
    for (int i = 0; i < 6000; i++) {
        double x = urand() * 900 - 350, y = urand() * 450 - 280;
        inb_point(&b, x, y, gentle_z(x, y));
    }
    inb_ring(&b, 0, sq, 4, 0);
    inb_ring(&b, 0, hole, 4, 1);
    inb_ring(&b, 1, L, 6, 0);
    inb_ring(&b, 2, one, 4, 0);
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(strips_plan(ctx, &in, 3, areas, NULL, 0.1, &sp), TRS_OK);
    CHECK(sp.off[1] - sp.off[0] == 3 && sp.off[2] - sp.off[1] == 2 && sp.off[3] == sp.off[2]);
    /* the square's bearing is one of its sides (20 or 110 degrees) */
    CHECK_MSG(fabs(fmod(sp.bearing[0] - 70.0 + 180.0, 90.0)) < 1e-9 ||
                  fabs(fmod(sp.bearing[0] - 70.0 + 180.0, 90.0) - 90.0) < 1e-9,
              "bearing %.12g", sp.bearing[0]);
    in.cuts = sp.cuts;
    in.ncuts = sp.ncuts;
    m = build(&in, NULL, ctx);
    CHECK(m != NULL);
    if (m) {
        int32_t *tv = malloc(m->nt * sizeof *tv);
        strips_tag(&sp, m, tv);
        for (size_t p = 0; p < 3; p++) {
            double tot = parcel_area(m, p), sum = 0, wsum = 0, share[3] = {0, 0, 0};
            size_t s0 = sp.off[p], s1 = sp.off[p + 1];
            for (size_t k = 0; k < 3; k++) {
                double w = areas[3 * p + k];
                wsum += isfinite(w) && w > 0 ? w : 0;
            }
            for (size_t t = m->parcel_tri_start[p]; t < m->parcel_tri_start[p + 1]; t++) {
                const int32_t *v = m->tri + 3 * t;
                double ar = tri_area(m->xyz + 3 * v[0], m->xyz + 3 * v[1], m->xyz + 3 * v[2]);
                if (s1 == s0) {
                    CHECK(tv[t] == -1);
                    continue;
                }
                CHECK(tv[t] >= 0 && tv[t] < 3);
                share[tv[t]] += ar;
                sum += ar;
                /* in its band: every corner between the strip's lines */
                for (size_t k = s0; k < s1; k++)
                    if (sp.veg[k] == tv[t])
                        for (int q = 0; q < 3; q++) {
                            const double *x = m->xyz + 3 * v[q];
                            double u = sp.nrm[2 * p] * x[0] + sp.nrm[2 * p + 1] * x[1];
                            double lo = k > s0 ? sp.hi[k - 1] : -INFINITY;
                            CHECK_MSG(u >= lo - 1e-6 && u <= sp.hi[k] + 1e-6, "parcel %zu strip %zu: %.9g not in [%.9g, %.9g]",
                                      p, k, u, lo, sp.hi[k]);
                        }
            }
            if (s1 == s0)
                continue;
            CHECK_NEAR(sum, tot, 1e-9 * tot);
            for (size_t k = 0; k < 3; k++) {
                double w = areas[3 * p + k], want = isfinite(w) && w > 0 ? w / wsum : 0;
                CHECK_MSG(fabs(share[k] / tot - want) <= 1e-9, "parcel %zu type %zu: share %.12g, want %.12g", p, k,
                          share[k] / tot, want);
            }
        }
        free(tv);
    }
    tin_mesh_destroy(m);
    strips_free(&sp);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* A type whose strip would be narrower than min_width gets none (a 2 cm
 * strip on a 100 m field was snapped into the boundary at the default
 * 1 cm snap: its share came out 5 % of the asked one); the others keep
 * their proportions. */
TEST(tin_mixed_strips_drop_types_too_narrow_to_draw)
{
    inb b = {0};
    double areas[2 * 3] = {0.9998, 0.0002, NAN, /* p0: two types, one too narrow */
                           0.6, 0.3998, 0.0002 /* p1: three */};
    trs_ctx *ctx;
    strip_plan sp;
    tin_input in;
    inb_rect(&b, 0, 0, 0, 100, 100, 0);
    inb_rect(&b, 1, 200, 0, 300, 100, 0);
    in = inb_input(&b);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(strips_plan(ctx, &in, 3, areas, NULL, 0.1, &sp), TRS_OK);
    CHECK_EQ_INT((int)(sp.off[1] - sp.off[0]), 0);
    CHECK_EQ_INT((int)(sp.off[2] - sp.off[1]), 2);
    if (sp.off[2] - sp.off[1] == 2) {
        CHECK_NEAR(sp.share[sp.off[1]], 0.6 / 0.9998, 1e-12);
        CHECK_NEAR(sp.share[sp.off[1] + 1], 0.3998 / 0.9998, 1e-12);
    }
    strips_free(&sp);
    /* with no width limit the narrow strips are planned */
    CHECK_EQ_INT(strips_plan(ctx, &in, 3, areas, NULL, 0.0, &sp), TRS_OK);
    CHECK_EQ_INT((int)(sp.off[1] - sp.off[0]), 2);
    CHECK_EQ_INT((int)(sp.off[2] - sp.off[1]), 3);
    strips_free(&sp);
    trs_ctx_destroy(ctx);
    inb_free(&b);
}

/* The bearing is in [0, 180) degrees and the strips follow one another to
 * its left: nrm = (-cos b, sin b) for every orientation of the parcel. */
TEST(tin_mixed_strips_follow_to_the_left_of_the_bearing)
{
    int bad = 0;
    for (int deg = 0; deg < 360; deg += 7) {
        inb b = {0};
        double a = deg * TRS_PI / 180.0, r[8], base[8] = {0, 0, 30, 0, 30, 100, 0, 100};
        double areas[2] = {1.0, 1.0};
        trs_ctx *ctx;
        strip_plan sp;
        tin_input in;
        for (int k = 0; k < 4; k++) {
            r[2 * k] = cos(a) * base[2 * k] - sin(a) * base[2 * k + 1];
            r[2 * k + 1] = sin(a) * base[2 * k] + cos(a) * base[2 * k + 1];
        }
        inb_ring(&b, 0, r, 4, 0);
        in = inb_input(&b);
        trs_ctx_create(&ctx);
        if (strips_plan(ctx, &in, 2, areas, NULL, 0.1, &sp) == TRS_OK) {
            double be = sp.bearing[0] * TRS_PI / 180.0;
            /* the long side is the base's y axis turned by deg */
            double want = fmod(fmod(-(double)deg, 180.0) + 180.0, 180.0);
            CHECK_MSG(sp.bearing[0] >= 0 && sp.bearing[0] < 180.0, "deg %d: bearing %g", deg, sp.bearing[0]);
            CHECK_MSG(fabs(sp.bearing[0] - want) < 1e-9 || fabs(fabs(sp.bearing[0] - want) - 180.0) < 1e-9,
                      "deg %d: bearing %.12g, want %.12g", deg, sp.bearing[0], want);
            bad += fabs(sp.nrm[0] + cos(be)) > 1e-12 || fabs(sp.nrm[1] - sin(be)) > 1e-12;
            strips_free(&sp);
        }
        trs_ctx_destroy(ctx);
        inb_free(&b);
    }
    CHECK_MSG(bad == 0, "%d orientations with the strips to the right of the bearing", bad);
}

int main(void)
{
    RUN(tin_duplicate_points_mean_z);
    RUN(tin_rejects_collinear_points);
    RUN(tin_random_points_grid_parcels);
    RUN(tin_threads_same_result);
    RUN(tin_utm_offsets);
    RUN(tin_grid_points_cocircular);
    RUN(tin_clusters_collinear_duplicates);
    RUN(tin_near_duplicate_points_merge_within_the_snap_tolerance);
    RUN(tin_crossing_overlaps_first_parcel_wins);
    RUN(tin_snaps_near_coincident_neighbours_and_keeps_wide_gaps);
    RUN(tin_refinement_bounds_edges_and_angles);
    RUN(tin_zfunc_gives_ring_vertex_z);
    RUN(tin_input_triangles_define_z_between_their_vertices);
    RUN(tin_cancel_and_allocation_failures);
    RUN(tin_scene_api_utm);
    RUN(tin_parcel_vertex_at_reprojection_noise_from_a_point_merges);
    RUN(tin_scene_dem_plane_and_alloc_walk);
    RUN(tin_fuzz_messy_layers);
    RUN(tin_points_hull_inside_parcels_no_walls);
    RUN(tin_lean_build_z_is_the_points_interpolation_and_survives_allocation_failures);
    RUN(tin_zfunc_nan_means_no_data_and_is_filled_smoothly);
    RUN(tin_refinement_never_makes_the_terrain_worse);
    RUN(tin_shared_boundaries_stay_shared_at_any_snap);
    RUN(tin_mixed_strips_split_areas_exactly);
    RUN(tin_mixed_strips_drop_types_too_narrow_to_draw);
    RUN(tin_mixed_strips_follow_to_the_left_of_the_bearing);
    return tcheck_summary("tin");
}
