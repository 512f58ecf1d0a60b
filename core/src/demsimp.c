/* demsimp.c - adaptive triangulation of a height grid by greedy insertion.
 *
 * Garland & Heckbert, "Fast polygonal approximation of terrains and height
 * fields" (CMU-CS-95-181, 1995), the variant without data-dependent
 * triangulation: the mesh is the Delaunay triangulation of the points
 * chosen so far (starting from a coarse lattice of grid points, see
 * DS_START_CELLS) (Lawson's flips after each insertion); every triangle keeps
 * its worst grid point (largest |plane - z|) as its candidate; a max-heap
 * over the triangles whose candidate exceeds the tolerance gives the next
 * point; after an insertion only the triangles that were created or flipped
 * are rescanned.  Grid coordinates are integers, so orientation and
 * in-circle tests are exact (64/128-bit integers).  Rows are scanned as
 * spans between the triangle's edges, so thin triangles cost their area,
 * not their bounding box.
 *
 * Memory: about 44 bytes per triangle (at most 2 w h triangles) plus 12 per
 * vertex; the fill's pyramid is 8/3 bytes per cell.  GPL-2.0-or-later. */
#include "demsimp.h"

#include <math.h>
#include <string.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

__extension__ typedef __int128 ds_i128;

/** Slack (grid units) when a row's span is rounded to grid columns, so
 *  that points on an edge are scanned by both of its triangles. */
#define DS_SPAN_EPS 1e-9
/** The insertion starts from a lattice of about DS_START_CELLS x
 *  DS_START_CELLS rectangles (two triangles each) instead of the grid's
 *  two corner triangles: the first insertions, each rescanning most of the
 *  grid, are skipped (21% fewer instructions at 2049 x 2049, 0.15% more
 *  triangles).  Lattice spacing at least DS_START_MIN_SPACING cells, so
 *  grids under 128 cells start from their corners and smooth DEMs keep
 *  few triangles. */
#define DS_START_CELLS 32
#define DS_START_MIN_SPACING 64

typedef struct ds_state {
    const float *z, *zv;
    int64_t w, h;
    double tol;
    /* vertices */
    uint32_t nv, cv;
    uint32_t *vidx;
    int32_t *vx, *vy;
    /* triangles: tv[3t+k] vertex, th[3t+k] opposite half-edge (-1: hull) */
    uint32_t nt, ct;
    uint32_t *tv;
    int32_t *th;
    uint32_t *cand; /* grid index of the worst point */
    float *cerr;    /* its error */
    int32_t *hpos;  /* position in the heap, -1 when not in it */
    uint32_t *stamp;
    uint32_t *heap;
    uint32_t nh;
    /* work lists */
    int32_t *stack;
    uint32_t nstack, cstack;
    uint32_t *pend;
    uint32_t npend, cpend;
    uint32_t round;
} ds_state;

static int64_t orient(const ds_state *s, uint32_t a, uint32_t b, uint32_t c)
{
    return ((int64_t)s->vx[b] - s->vx[a]) * ((int64_t)s->vy[c] - s->vy[a]) -
           ((int64_t)s->vy[b] - s->vy[a]) * ((int64_t)s->vx[c] - s->vx[a]);
}

/* > 0 when d lies strictly inside the circle through a, b, c (CCW). */
static int incircle(const ds_state *s, uint32_t a, uint32_t b, uint32_t c, uint32_t d)
{
    int64_t adx = s->vx[a] - s->vx[d], ady = s->vy[a] - s->vy[d];
    int64_t bdx = s->vx[b] - s->vx[d], bdy = s->vy[b] - s->vy[d];
    int64_t cdx = s->vx[c] - s->vx[d], cdy = s->vy[c] - s->vy[d];
    int64_t ad = adx * adx + ady * ady, bd = bdx * bdx + bdy * bdy, cd = cdx * cdx + cdy * cdy;
    ds_i128 det = (ds_i128)(bdx * cdy - bdy * cdx) * ad - (ds_i128)(adx * cdy - ady * cdx) * bd +
                  (ds_i128)(adx * bdy - ady * bdx) * cd;
    return det > 0;
}

/* ---- heap (max on cerr) ---- */
static void heap_swap(ds_state *s, uint32_t i, uint32_t j)
{
    uint32_t a = s->heap[i], b = s->heap[j];
    s->heap[i] = b;
    s->heap[j] = a;
    s->hpos[b] = (int32_t)i;
    s->hpos[a] = (int32_t)j;
}

static void heap_up(ds_state *s, uint32_t i)
{
    while (i > 0) {
        uint32_t p = (i - 1) / 2;
        if (!(s->cerr[s->heap[i]] > s->cerr[s->heap[p]]))
            break;
        heap_swap(s, i, p);
        i = p;
    }
}

static void heap_down(ds_state *s, uint32_t i)
{
    for (;;) {
        uint32_t l = 2 * i + 1, r = l + 1, m = i;
        if (l < s->nh && s->cerr[s->heap[l]] > s->cerr[s->heap[m]])
            m = l;
        if (r < s->nh && s->cerr[s->heap[r]] > s->cerr[s->heap[m]])
            m = r;
        if (m == i)
            break;
        heap_swap(s, i, m);
        i = m;
    }
}

static void heap_remove(ds_state *s, uint32_t t)
{
    int32_t p = s->hpos[t];
    if (p < 0)
        return;
    s->hpos[t] = -1;
    s->nh--;
    if ((uint32_t)p != s->nh) {
        uint32_t last = s->heap[s->nh];
        s->heap[p] = last;
        s->hpos[last] = p;
        heap_up(s, (uint32_t)p);
        heap_down(s, (uint32_t)s->hpos[last]);
    }
}

/* What a row scan of one triangle needs (see scan_row). */
typedef struct ds_scan {
    const float *z;
    int64_t w, ax, ay;
    double gx, gy;
    float za, g;
#ifdef __SSE2__
    __m128 zav, ramp, g4, absmask;
#endif
} ds_scan;

#if defined(__GNUC__)
#define DS_INLINE static inline __attribute__((always_inline))
#else
#define DS_INLINE static inline
#endif

/* Worst point of row y between columns xl..xr (reals, rounded inwards
 * with DS_SPAN_EPS of slack).  The search runs in float relative to the
 * triangle's first vertex (|plane - z| is found to ~1e-6 m); the caller
 * recomputes the winner's error in double. */
DS_INLINE void scan_row(const ds_scan *q, int64_t y, double xl, double xr, float *best, uint32_t *bi)
{
    int64_t xa, xb, x;
    const float *zr = q->z + y * q->w;
    float b = *best, p0;
    if (xl > xr) {
        double t = xl;
        xl = xr;
        xr = t;
    }
    xa = (int64_t)ceil(xl - DS_SPAN_EPS);
    xb = (int64_t)floor(xr + DS_SPAN_EPS);
    p0 = (float)(q->gx * (double)(xa - q->ax) + q->gy * (double)(y - q->ay)); /* plane - za at xa */
    x = xa;
#ifdef __SSE2__
    {
        __m128 bv = _mm_set1_ps(b), pv = _mm_add_ps(_mm_set1_ps(p0), q->ramp);
        int mk;
        for (; x + 3 <= xb; x += 4, pv = _mm_add_ps(pv, q->g4)) {
            __m128 e = _mm_and_ps(_mm_sub_ps(pv, _mm_sub_ps(_mm_loadu_ps(zr + x), q->zav)), q->absmask);
            mk = _mm_movemask_ps(_mm_cmpgt_ps(e, bv)); /* NaN (no data) compares false */
            if (mk) {
                float ev[4];
                _mm_storeu_ps(ev, e);
                for (int i = 0; i < 4; i++)
                    if (ev[i] > b) {
                        b = ev[i];
                        *bi = (uint32_t)(y * q->w + x + i);
                    }
                bv = _mm_set1_ps(b);
            }
        }
        /* the last 1-3 points as one masked block when the row has room */
        if (x <= xb && x + 3 < q->w) {
            __m128 e = _mm_and_ps(_mm_sub_ps(pv, _mm_sub_ps(_mm_loadu_ps(zr + x), q->zav)), q->absmask);
            mk = _mm_movemask_ps(_mm_cmpgt_ps(e, bv)) & ((1 << (xb - x + 1)) - 1);
            if (mk) {
                float ev[4];
                _mm_storeu_ps(ev, e);
                for (int i = 0; i <= xb - x; i++)
                    if (ev[i] > b) {
                        b = ev[i];
                        *bi = (uint32_t)(y * q->w + x + i);
                    }
            }
            x = xb + 1;
        }
    }
#endif
    for (; x <= xb; x++) {
        float e = fabsf(p0 + q->g * (float)(x - xa) - (zr[x] - q->za));
        if (e > b) {
            b = e;
            *bi = (uint32_t)(y * q->w + x);
        }
    }
    *best = b;
}

/* Rescan triangle t: its worst grid point and error; (re)place it in the
 * heap when that error exceeds the tolerance.  Rows are spans between the
 * long edge (top to bottom vertex) and the two short ones. */
static void scan_triangle(ds_state *s, uint32_t t)
{
    uint32_t a = s->tv[3 * t], b = s->tv[3 * t + 1], c = s->tv[3 * t + 2], v[3], tmp;
    int64_t ax = s->vx[a], ay = s->vy[a], bx = s->vx[b], by = s->vy[b], cx = s->vx[c], cy = s->vy[c];
    double za = s->zv[s->vidx[a]], zb = s->zv[s->vidx[b]], zc = s->zv[s->vidx[c]];
    double det = (double)((bx - ax) * (cy - ay) - (by - ay) * (cx - ax));
    double gx = ((zb - za) * (double)(cy - ay) - (zc - za) * (double)(by - ay)) / det;
    double gy = ((zc - za) * (double)(bx - ax) - (zb - za) * (double)(cx - ax)) / det;
    double x0, x1, x2, sl, s01, s12, best;
    float fbest = -1;
    int64_t y0, y1, y2, y;
    uint32_t bi = s->vidx[a];
    ds_scan q;
    q.z = s->z;
    q.w = s->w;
    q.ax = ax;
    q.ay = ay;
    q.gx = gx;
    q.gy = gy;
    q.za = (float)za;
    q.g = (float)gx;
#ifdef __SSE2__
    q.zav = _mm_set1_ps(q.za);
    q.ramp = _mm_mul_ps(_mm_set1_ps(q.g), _mm_set_ps(3, 2, 1, 0));
    q.g4 = _mm_set1_ps(4 * q.g);
    q.absmask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
#endif
    v[0] = a;
    v[1] = b;
    v[2] = c;
    /* sort by row */
    if (s->vy[v[1]] < s->vy[v[0]])
        tmp = v[0], v[0] = v[1], v[1] = tmp;
    if (s->vy[v[2]] < s->vy[v[1]])
        tmp = v[1], v[1] = v[2], v[2] = tmp;
    if (s->vy[v[1]] < s->vy[v[0]])
        tmp = v[0], v[0] = v[1], v[1] = tmp;
    x0 = s->vx[v[0]], x1 = s->vx[v[1]], x2 = s->vx[v[2]];
    y0 = s->vy[v[0]], y1 = s->vy[v[1]], y2 = s->vy[v[2]];
    sl = (x2 - x0) / (double)(y2 - y0); /* y2 > y0: the triangle is not degenerate */
    s01 = y1 > y0 ? (x1 - x0) / (double)(y1 - y0) : 0;
    s12 = y2 > y1 ? (x2 - x1) / (double)(y2 - y1) : 0;
    for (y = y0; y < y1; y++)
        scan_row(&q, y, x0 + sl * (double)(y - y0), x0 + s01 * (double)(y - y0), &fbest, &bi);
    if (y2 > y1) {
        for (y = y1; y <= y2; y++)
            scan_row(&q, y, x0 + sl * (double)(y - y0), x1 + s12 * (double)(y - y1), &fbest, &bi);
    } else {
        scan_row(&q, y2, x2, x1, &fbest, &bi); /* flat bottom */
    }
    /* the winner's error in double (float found it) */
    best = fbest < 0 ? 0
                     : fabs(za + gx * (double)((int64_t)(bi % (uint32_t)s->w) - ax) +
                            gy * (double)((int64_t)(bi / (uint32_t)s->w) - ay) - (double)s->z[bi]);
    if (isnan(best))
        best = 0;
    s->cand[t] = bi;
    s->cerr[t] = (float)best;
    if (best > s->tol) {
        if (s->hpos[t] < 0) {
            s->heap[s->nh] = t;
            s->hpos[t] = (int32_t)s->nh;
            s->nh++;
            heap_up(s, s->nh - 1);
        } else {
            heap_up(s, (uint32_t)s->hpos[t]);
            heap_down(s, (uint32_t)s->hpos[t]);
        }
    } else {
        heap_remove(s, t);
    }
}

static int grow_to(ds_state *s, uint32_t cv, uint32_t ct);
static int grow(ds_state *s)
{
    return grow_to(s, s->nv + 1 > s->cv ? s->cv * 2 : s->cv, s->nt + 2 > s->ct ? s->ct * 2 : s->ct);
}

static int grow_to(ds_state *s, uint32_t cv, uint32_t ct)
{
    if (cv > s->cv) {
        uint32_t n = cv;
        void *p;
        if (!(p = trs_reallocarray(s->vidx, n, sizeof *s->vidx)))
            return -1;
        s->vidx = p;
        if (!(p = trs_reallocarray(s->vx, n, sizeof *s->vx)))
            return -1;
        s->vx = p;
        if (!(p = trs_reallocarray(s->vy, n, sizeof *s->vy)))
            return -1;
        s->vy = p;
        s->cv = n;
    }
    if (ct > s->ct) {
        uint32_t n = ct;
        void *p;
        if (!(p = trs_reallocarray(s->tv, n, 3 * sizeof *s->tv)))
            return -1;
        s->tv = p;
        if (!(p = trs_reallocarray(s->th, n, 3 * sizeof *s->th)))
            return -1;
        s->th = p;
        if (!(p = trs_reallocarray(s->cand, n, sizeof *s->cand)))
            return -1;
        s->cand = p;
        if (!(p = trs_reallocarray(s->cerr, n, sizeof *s->cerr)))
            return -1;
        s->cerr = p;
        if (!(p = trs_reallocarray(s->hpos, n, sizeof *s->hpos)))
            return -1;
        s->hpos = p;
        if (!(p = trs_reallocarray(s->stamp, n, sizeof *s->stamp)))
            return -1;
        s->stamp = p;
        if (!(p = trs_reallocarray(s->heap, n, sizeof *s->heap)))
            return -1;
        s->heap = p;
        s->ct = n;
    }
    return 0;
}

static int push_list(void **arr, uint32_t *n, uint32_t *cap, size_t elem, const void *v)
{
    if (*n == *cap) {
        uint32_t nc = *cap ? *cap * 2 : 64;
        void *p = trs_reallocarray(*arr, nc, elem);
        if (!p)
            return -1;
        *arr = p;
        *cap = nc;
    }
    memcpy((char *)*arr + (size_t)*n * elem, v, elem);
    (*n)++;
    return 0;
}

static int pend(ds_state *s, uint32_t t)
{
    if (s->stamp[t] == s->round)
        return 0;
    s->stamp[t] = s->round;
    return push_list((void **)&s->pend, &s->npend, &s->cpend, sizeof(uint32_t), &t);
}

static int push_edge(ds_state *s, int32_t e)
{
    return push_list((void **)&s->stack, &s->nstack, &s->cstack, sizeof(int32_t), &e);
}

static void set_tri(ds_state *s, uint32_t t, uint32_t a, uint32_t b, uint32_t c, int32_t h0, int32_t h1,
                    int32_t h2)
{
    s->tv[3 * t] = a;
    s->tv[3 * t + 1] = b;
    s->tv[3 * t + 2] = c;
    s->th[3 * t] = h0;
    s->th[3 * t + 1] = h1;
    s->th[3 * t + 2] = h2;
    if (h0 >= 0)
        s->th[h0] = (int32_t)(3 * t);
    if (h1 >= 0)
        s->th[h1] = (int32_t)(3 * t + 1);
    if (h2 >= 0)
        s->th[h2] = (int32_t)(3 * t + 2);
}

static uint32_t new_tri(ds_state *s)
{
    uint32_t t = s->nt++;
    s->hpos[t] = -1;
    s->stamp[t] = 0;
    return t;
}

#define NEXT(e) ((e) - (e) % 3 + ((e) % 3 + 1) % 3)
#define PREV(e) ((e) - (e) % 3 + ((e) % 3 + 2) % 3)

/* Lawson flips from the edges on the stack (each has the new point opposite
 * it in its own triangle). */
static int legalize(ds_state *s)
{
    while (s->nstack) {
        int32_t e = s->stack[--s->nstack], o = s->th[e];
        uint32_t t, u, a, b, c, d;
        int32_t oca, obc, oad, odb;
        if (o < 0)
            continue;
        t = (uint32_t)e / 3;
        u = (uint32_t)o / 3;
        a = s->tv[e];
        b = s->tv[NEXT(e)];
        c = s->tv[PREV(e)];
        d = s->tv[PREV(o)];
        if (!incircle(s, a, b, c, d))
            continue;
        oca = s->th[PREV(e)];
        obc = s->th[NEXT(e)];
        oad = s->th[NEXT(o)];
        odb = s->th[PREV(o)];
        set_tri(s, t, c, a, d, oca, oad, -1);
        set_tri(s, u, d, b, c, odb, obc, (int32_t)(3 * t + 2));
        if (pend(s, t) || pend(s, u) || push_edge(s, (int32_t)(3 * t + 1)) || push_edge(s, (int32_t)(3 * u)))
            return -1;
    }
    return 0;
}

static int insert(ds_state *s, uint32_t t, uint32_t gi)
{
    uint32_t p = s->nv++;
    int k, on = -1;
    s->vidx[p] = gi;
    s->vx[p] = (int32_t)(gi % (uint32_t)s->w);
    s->vy[p] = (int32_t)(gi / (uint32_t)s->w);
    for (k = 0; k < 3; k++)
        if (orient(s, s->tv[3 * t + k], s->tv[3 * t + (k + 1) % 3], p) == 0)
            on = k;
    s->round++;
    if (on < 0) {
        uint32_t a = s->tv[3 * t], b = s->tv[3 * t + 1], c = s->tv[3 * t + 2];
        int32_t o0 = s->th[3 * t], o1 = s->th[3 * t + 1], o2 = s->th[3 * t + 2];
        uint32_t t1 = new_tri(s), t2 = new_tri(s);
        set_tri(s, t, a, b, p, o0, -1, -1);
        set_tri(s, t1, b, c, p, o1, -1, (int32_t)(3 * t + 1));
        set_tri(s, t2, c, a, p, o2, (int32_t)(3 * t + 2), (int32_t)(3 * t1 + 1));
        if (pend(s, t) || pend(s, t1) || pend(s, t2) || push_edge(s, (int32_t)(3 * t)) ||
            push_edge(s, (int32_t)(3 * t1)) || push_edge(s, (int32_t)(3 * t2)))
            return -1;
    } else {
        uint32_t e = 3 * t + (uint32_t)on;
        uint32_t a = s->tv[e], b = s->tv[NEXT(e)], c = s->tv[PREV(e)];
        int32_t oab = s->th[e], obc = s->th[NEXT(e)], oca = s->th[PREV(e)];
        uint32_t tb = new_tri(s);
        if (oab < 0) {
            set_tri(s, t, a, p, c, -1, -1, oca);
            set_tri(s, tb, p, b, c, -1, obc, (int32_t)(3 * t + 1));
            if (pend(s, t) || pend(s, tb) || push_edge(s, (int32_t)(3 * t + 2)) ||
                push_edge(s, (int32_t)(3 * tb + 1)))
                return -1;
        } else {
            uint32_t u = (uint32_t)oab / 3, d = s->tv[PREV((uint32_t)oab)], td;
            int32_t oad = s->th[NEXT((uint32_t)oab)], odb = s->th[PREV((uint32_t)oab)];
            td = new_tri(s);
            set_tri(s, t, a, p, c, -1, -1, oca);
            set_tri(s, tb, p, b, c, -1, obc, (int32_t)(3 * t + 1));
            set_tri(s, u, b, p, d, (int32_t)(3 * tb), -1, odb);
            set_tri(s, td, p, a, d, (int32_t)(3 * t), oad, (int32_t)(3 * u + 1));
            if (pend(s, t) || pend(s, tb) || pend(s, u) || pend(s, td) || push_edge(s, (int32_t)(3 * t + 2)) ||
                push_edge(s, (int32_t)(3 * tb + 1)) || push_edge(s, (int32_t)(3 * u + 2)) ||
                push_edge(s, (int32_t)(3 * td + 1)))
                return -1;
        }
    }
    if (legalize(s))
        return -1;
    for (uint32_t i = 0; i < s->npend; i++)
        scan_triangle(s, s->pend[i]);
    s->npend = 0;
    return 0;
}

static void state_free(ds_state *s)
{
    trs_mfree(s->vidx);
    trs_mfree(s->vx);
    trs_mfree(s->vy);
    trs_mfree(s->tv);
    trs_mfree(s->th);
    trs_mfree(s->cand);
    trs_mfree(s->cerr);
    trs_mfree(s->hpos);
    trs_mfree(s->stamp);
    trs_mfree(s->heap);
    trs_mfree(s->stack);
    trs_mfree(s->pend);
}

int demsimp_run(trs_ctx *ctx, const float *z, const float *zv, size_t w, size_t h, double tol,
                size_t max_points, demsimp_result *out)
{
    ds_state s;
    uint32_t W, H;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "demsimp_run: out is NULL");
    memset(out, 0, sizeof *out);
    if (!z || !zv || w < 2 || h < 2 || w > 65536 || h > 65536 || (uint64_t)w * h >= ((uint64_t)1 << 32) ||
        !(tol > 0))
        return trs_err(ctx, TRS_ERR_MISUSE, "demsimp_run: bad arguments");
    memset(&s, 0, sizeof s);
    s.z = z;
    s.zv = zv;
    s.w = (int64_t)w;
    s.h = (int64_t)h;
    s.tol = tol;
    s.cv = 1024;
    s.ct = 2048;
    s.vidx = trs_mallocarray(s.cv, sizeof *s.vidx);
    s.vx = trs_mallocarray(s.cv, sizeof *s.vx);
    s.vy = trs_mallocarray(s.cv, sizeof *s.vy);
    s.tv = trs_mallocarray(s.ct, 3 * sizeof *s.tv);
    s.th = trs_mallocarray(s.ct, 3 * sizeof *s.th);
    s.cand = trs_mallocarray(s.ct, sizeof *s.cand);
    s.cerr = trs_mallocarray(s.ct, sizeof *s.cerr);
    s.hpos = trs_mallocarray(s.ct, sizeof *s.hpos);
    s.stamp = trs_mallocarray(s.ct, sizeof *s.stamp);
    s.heap = trs_mallocarray(s.ct, sizeof *s.heap);
    if (!s.vidx || !s.vx || !s.vy || !s.tv || !s.th || !s.cand || !s.cerr || !s.hpos || !s.stamp || !s.heap)
        goto nomem;
    W = (uint32_t)w - 1;
    H = (uint32_t)h - 1;
    {
        /* the starting lattice (see DS_START_CELLS) */
        uint32_t S = ((W > H ? W : H) + DS_START_CELLS - 1) / DS_START_CELLS, nx, ny, i, j;
        S = S < DS_START_MIN_SPACING ? DS_START_MIN_SPACING : S;
        nx = W / S > 0 ? W / S : 1;
        ny = H / S > 0 ? H / S : 1;
        if (max_points && (size_t)(nx + 1) * (ny + 1) > max_points)
            nx = ny = 1; /* the cap wins: start from the corners */
        while ((nx + 1) * (ny + 1) > s.cv || 2 * nx * ny > s.ct)
            if (grow_to(&s, 2 * s.cv, 2 * s.ct))
                goto nomem;
        for (j = 0; j <= ny; j++)
            for (i = 0; i <= nx; i++) {
                uint32_t v = j * (nx + 1) + i, cx = (uint32_t)(((uint64_t)i * W + nx / 2) / nx),
                         cy = (uint32_t)(((uint64_t)j * H + ny / 2) / ny);
                s.vidx[v] = cy * (uint32_t)w + cx;
                s.vx[v] = (int32_t)cx;
                s.vy[v] = (int32_t)cy;
            }
        s.nv = (nx + 1) * (ny + 1);
        s.nt = 2 * nx * ny;
        for (j = 0; j < ny; j++)
            for (i = 0; i < nx; i++) {
                uint32_t k = j * nx + i, t0 = 2 * k, t1 = 2 * k + 1;
                uint32_t va = j * (nx + 1) + i, vb = va + 1, vc = va + nx + 2, vd = va + nx + 1;
                s.tv[3 * t0] = va, s.tv[3 * t0 + 1] = vb, s.tv[3 * t0 + 2] = vc;
                s.tv[3 * t1] = va, s.tv[3 * t1 + 1] = vc, s.tv[3 * t1 + 2] = vd;
                s.th[3 * t0] = j ? (int32_t)(3 * (2 * (k - nx) + 1) + 1) : -1;
                s.th[3 * t0 + 1] = i + 1 < nx ? (int32_t)(3 * (2 * (k + 1) + 1) + 2) : -1;
                s.th[3 * t0 + 2] = (int32_t)(3 * t1);
                s.th[3 * t1] = (int32_t)(3 * t0 + 2);
                s.th[3 * t1 + 1] = j + 1 < ny ? (int32_t)(3 * (2 * (k + nx))) : -1;
                s.th[3 * t1 + 2] = i ? (int32_t)(3 * (2 * (k - 1)) + 1) : -1;
                s.hpos[t0] = s.hpos[t1] = -1;
                s.stamp[t0] = s.stamp[t1] = 0;
            }
        for (uint32_t t = 0; t < s.nt; t++)
            scan_triangle(&s, t);
    }
    while (s.nh && !(max_points && s.nv >= max_points)) {
        uint32_t t = s.heap[0];
        if (grow(&s) || insert(&s, t, s.cand[t]))
            goto nomem;
    }
    out->capped = s.nh != 0;
    out->max_error = 0;
    for (uint32_t t = 0; t < s.nt; t++)
        if (s.cerr[t] > out->max_error)
            out->max_error = s.cerr[t];
    out->npts = s.nv;
    out->idx = s.vidx;
    out->ntri = s.nt;
    out->tri = s.tv;
    s.vidx = NULL;
    s.tv = NULL;
    state_free(&s);
    return TRS_OK;
nomem:
    state_free(&s);
    return trs_err(ctx, TRS_ERR_NOMEM, "DEM simplification: out of memory (%zux%zu grid)", w, h);
}

void demsimp_result_free(demsimp_result *r)
{
    if (!r)
        return;
    trs_mfree(r->idx);
    trs_mfree(r->tri);
    memset(r, 0, sizeof *r);
}

int demsimp_fill(const float *z, size_t w, size_t h, float *out)
{
    /* level k: lw[k] x lh[k] values v[k] and weights wt[k] (level 0: out and
     * the data mask) */
    enum { MAXL = 40 };
    float *v[MAXL] = {0}, *wt[MAXL] = {0};
    size_t lw[MAXL], lh[MAXL];
    int nl = 1, k, rc = TRS_OK;
    size_t x, y;
    if (out != z)
        memcpy(out, z, w * h * sizeof *out);
    lw[0] = w;
    lh[0] = h;
    v[0] = out;
    while (lw[nl - 1] > 1 || lh[nl - 1] > 1) {
        size_t pw = (lw[nl - 1] + 1) / 2, ph = (lh[nl - 1] + 1) / 2;
        lw[nl] = pw;
        lh[nl] = ph;
        v[nl] = trs_mallocarray(pw * ph, sizeof(float));
        wt[nl] = trs_mallocarray(pw * ph, sizeof(float));
        if (!v[nl] || !wt[nl]) {
            nl++;
            rc = TRS_ERR_NOMEM;
            goto done;
        }
        for (y = 0; y < ph; y++)
            for (x = 0; x < pw; x++) {
                double sw = 0, sv = 0;
                for (int d = 0; d < 4; d++) {
                    size_t cx = 2 * x + (size_t)(d & 1), cy = 2 * y + (size_t)(d >> 1);
                    double cw, cvv;
                    if (cx >= lw[nl - 1] || cy >= lh[nl - 1])
                        continue;
                    cvv = v[nl - 1][cy * lw[nl - 1] + cx];
                    cw = nl == 1 ? (isnan(cvv) ? 0 : 1) : wt[nl - 1][cy * lw[nl - 1] + cx];
                    if (cw > 0) {
                        sw += cw;
                        sv += cw * cvv;
                    }
                }
                wt[nl][y * pw + x] = (float)(sw > 1 ? 1 : sw);
                v[nl][y * pw + x] = sw > 0 ? (float)(sv / sw) : 0.0f;
            }
        nl++;
    }
    for (k = nl - 2; k >= 0; k--)
        for (y = 0; y < lh[k]; y++)
            for (x = 0; x < lw[k]; x++) {
                float *c = &v[k][y * lw[k] + x];
                double pv = v[k + 1][(y / 2) * lw[k + 1] + x / 2];
                double cw = k == 0 ? (isnan(*c) ? 0 : 1) : wt[k][y * lw[k] + x];
                if (cw < 1)
                    *c = (float)(cw > 0 ? cw * *c + (1 - cw) * pv : pv);
            }
done:
    for (k = 1; k < nl; k++) {
        trs_mfree(v[k]);
        trs_mfree(wt[k]);
    }
    return rc;
}
