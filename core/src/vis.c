/* vis.c - primary visibility of a pinhole frame by rasterisation: every
 * vertex projected once in double, every triangle in front of the camera
 * binned to the bands (rows of tiles) it touches, then each band drawn over
 * the renderer's sample grid into a worker's band buffer with edge
 * functions in double (Pineda's edge functions; wide boxes row by row over
 * the span the edges leave, checked with the same functions) and a depth
 * test on 1 / depth (affine over the screen), just before its tiles are
 * shaded.  Triangles crossing the camera
 * plane mark the cells their part inside the view frustum covers: the
 * renderer sends those to the BVH.  The renderer intersects each sample's
 * ray with its triangle only (bvh_tri_hit: the BVH's own arithmetic).
 * GPL-2.0-or-later. */
#include "vis.h"

#include <emmintrin.h>
#include <math.h>
#include <string.h>

/** Vertices nearer the camera plane than this (metres, along the view)
 *  make their triangles go through the crossing path. */
#define VIS_ZNEAR 1e-6
/** Widening of the frustum the crossing triangles are clipped to (and 4
 *  film pixels each side). */
#define VIS_FRUSTUM_WIDEN 1.01

struct vis_pt {
    double X, Y, w; /* film position; w = 1 / depth, 0 behind the camera plane, -1 on it */
};

/* First index whose position is >= x, last whose is <= x (positions
 * ascending; g: a guess). */
static inline int first_ge(const double *xs, int nx, double x, int g)
{
    if (g < 0)
        g = 0;
    if (g > nx)
        g = nx;
    while (g < nx && xs[g] < x)
        g++;
    while (g > 0 && xs[g - 1] >= x)
        g--;
    return g;
}
static inline int last_le(const double *xs, int nx, double x, int g)
{
    if (g < -1)
        g = -1;
    if (g > nx - 1)
        g = nx - 1;
    while (g >= 0 && xs[g] > x)
        g--;
    while (g + 1 < nx && xs[g + 1] <= x)
        g++;
    return g;
}
/* The index a film position x falls near (positions about (i + 1/2) / cn),
 * clamped to [lo, hi] (NaN: lo). */
static inline int guess_in(double x, double cn, int lo, int hi)
{
    double g = x * cn - 0.5;
    g = g > (double)lo ? g : (double)lo;
    g = g < (double)hi ? g : (double)hi;
    return (int)g;
}

/* first_ge and last_le without the data-dependent walk: the guess moved
 * by at most one each way without branches (xp has -inf at xp[-1] and
 * +inf at xp[nx]), checked, and the walk only where the guess was off by
 * more (the check is the definition of the answer, so the result is
 * first_ge's / last_le's whatever the guess). */
static inline int first_ge_fast(const double *xp, int nx, double x, double cn)
{
    int g = guess_in(x, cn, 0, nx);
    g += xp[g] < x;
    g -= xp[g - 1] >= x;
    if (__builtin_expect(!(xp[g - 1] < x && xp[g] >= x), 0))
        g = first_ge(xp, nx, x, g);
    return g;
}
static inline int last_le_fast(const double *xp, int nx, double x, double cn)
{
    int g = guess_in(x, cn, 0, nx); /* g: first index whose position is > x */
    g += xp[g] <= x;
    g -= xp[g - 1] > x;
    if (__builtin_expect(!(xp[g - 1] <= x && xp[g] > x), 0))
        return last_le(xp, nx, x, g - 1);
    return g - 1;
}

static inline double dmin(double a, double b) { return a < b ? a : b; }
static inline double dmax(double a, double b) { return a > b ? a : b; }

/** Distance from an integer (in grid pixels) below which count_before and
 *  count_upto check their rounded count against the exact positions: far
 *  above the rounding of u - off (under 2^-24 while |u| < 2^30; beyond, the
 *  count is clamped to an end and checked). */
#define VIS_COUNT_GAP 0x1p-20

/* first_ge and last_le where sample g * n + s of an axis of ng grid
 * pixels is at (g + off[s]) * scale exactly, scale a power of 2
 * (vis_plan.periodic): the positions before x are, for each stratum s,
 * the g in [0, ng) with g + off[s] < u = x / scale (exact but for
 * underflow), ceil(u - off[s]) of them; that difference is rounded, so
 * where it falls within VIS_COUNT_GAP of an integer the count is moved by
 * one where the exact positions (g + off[s]) * scale next to it say so.
 * Those at or before x: floor(u - off[s]) + 1, the same way.  Ascending
 * positions (sample_axis) make the count the first index >= x.  No loads,
 * and only the rare check branches. */
static inline int count_before(const vis_plan *v, int ng, double x)
{
    const double u = x * v->iscale, top = (double)ng;
    double sum = 0;
    int s;
    for (s = 0; s < v->n; s++) {
        const double o = v->offd[s], t = u - o;
        double g = ceil(t);
        const double d = g - t;
        g = g > 0 ? g : 0;
        g = g < top ? g : top;
        if (__builtin_expect(!(d >= VIS_COUNT_GAP && d <= 1 - VIS_COUNT_GAP), 0)) {
            if (g > 0 && (g - 1 + o) * v->scale >= x)
                g--;
            else if (g < top && (g + o) * v->scale < x)
                g++;
        }
        sum += g;
    }
    return (int)sum;
}
static inline int count_upto(const vis_plan *v, int ng, double x)
{
    const double u = x * v->iscale, top = (double)ng;
    double sum = 0;
    int s;
    for (s = 0; s < v->n; s++) {
        const double o = v->offd[s], t = u - o;
        double g = floor(t);
        const double d = t - g;
        g += 1;
        g = g > 0 ? g : 0;
        g = g < top ? g : top;
        if (__builtin_expect(!(d >= VIS_COUNT_GAP && d <= 1 - VIS_COUNT_GAP), 0)) {
            if (g > 0 && (g - 1 + o) * v->scale > x)
                g--;
            else if (g < top && (g + o) * v->scale <= x)
                g++;
        }
        sum += g;
    }
    return (int)sum;
}

/* The first sample column (rows: row) whose position is >= x, and the
 * last whose position is <= x. */
static inline int axis_first(const vis_plan *v, int rows, double x)
{
    if (v->periodic)
        return count_before(v, rows ? v->ngy : v->ngx, x);
    return rows ? first_ge_fast(v->ys, v->nrow, x, v->cn) : first_ge_fast(v->xs, v->ncol, x, v->cn);
}
static inline int axis_last(const vis_plan *v, int rows, double x)
{
    if (v->periodic)
        return count_upto(v, rows ? v->ngy : v->ngx, x) - 1;
    return rows ? last_le_fast(v->ys, v->nrow, x, v->cn) : last_le_fast(v->xs, v->ncol, x, v->cn);
}
int vis_first_sample(const vis_plan *v, int rows, double x) { return axis_first(v, rows, x); }
int vis_last_sample(const vis_plan *v, int rows, double x) { return axis_last(v, rows, x); }

/* The samples a triangle's bounding box holds: columns [c0, c1], rows
 * [r0, r1]; 0 if none. */
static inline int sample_box(const vis_plan *v, const struct vis_pt *a, const struct vis_pt *b,
                             const struct vis_pt *c, int box[4])
{
    double Y0 = dmin(dmin(a->Y, b->Y), c->Y), Y1 = dmax(dmax(a->Y, b->Y), c->Y);
    double X0, X1;
    box[2] = axis_first(v, 1, Y0);
    box[3] = axis_last(v, 1, Y1);
    if (!v->periodic && box[2] > box[3])
        return 0; /* (the searches cost more than the test) */
    X0 = dmin(dmin(a->X, b->X), c->X);
    X1 = dmax(dmax(a->X, b->X), c->X);
    box[0] = axis_first(v, 0, X0);
    box[1] = axis_last(v, 0, X1);
    return box[0] <= box[1] && box[2] <= box[3];
}

/* Clip the camera-space polygon p (m corners) to a*z + s*p[ax] >= 0;
 * returns the corners left (at most m + 1). */
static int clip_plane(double p[][3], int m, int ax, double a, double s, double out[][3])
{
    int i, k = 0;
    for (i = 0; i < m; i++) {
        const double *u = p[i], *q = p[(i + 1) % m];
        double du = a * u[2] + s * u[ax], dq = a * q[2] + s * q[ax];
        if (du >= 0)
            memcpy(out[k++], u, sizeof(double) * 3);
        if ((du >= 0) != (dq >= 0)) {
            double t = du / (du - dq);
            int c;
            for (c = 0; c < 3; c++)
                out[k][c] = u[c] + t * (q[c] - u[c]);
            k++;
        }
    }
    return k;
}

/* A triangle crossing the camera plane: mark the cells its part inside
 * the (widened) frustum covers; 1 (the whole frame to the BVH) when that
 * part reaches the camera plane. */
static int mark_crossing(vis_plan *v, const cam_frame *c, const int32_t *tv, int scale, int gw, int gh)
{
    double p[8][3], q[8][3], X0 = INFINITY, X1 = -INFINITY, Y0 = INFINITY, Y1 = -INFINITY;
    const double a = c->tx * (VIS_FRUSTUM_WIDEN + 8.0 / c->W), b = c->ty * (VIS_FRUSTUM_WIDEN + 8.0 / c->H);
    const double sx = c->W / (2.0 * c->tx), sy = c->H / (2.0 * c->ty);
    int m = 3, i, k, gx0, gx1, gy0, gy1, cx, cy;
    for (i = 0; i < 3; i++) {
        const float *s = v->rc->vtx + 3 * (size_t)tv[i];
        double d[3];
        for (k = 0; k < 3; k++)
            d[k] = (double)s[k] - c->pos[k];
        p[i][0] = d[0] * c->r[0] + d[1] * c->r[1] + d[2] * c->r[2];
        p[i][1] = d[0] * c->u[0] + d[1] * c->u[1] + d[2] * c->u[2];
        p[i][2] = d[0] * c->f[0] + d[1] * c->f[1] + d[2] * c->f[2];
    }
    m = clip_plane(p, m, 0, a, -1.0, q);
    m = clip_plane(q, m, 0, a, 1.0, p);
    m = clip_plane(p, m, 1, b, -1.0, q);
    m = clip_plane(q, m, 1, b, 1.0, p);
    if (m == 0)
        return 0; /* outside the view */
    for (i = 0; i < m; i++) {
        double X, Y;
        if (!(p[i][2] > VIS_ZNEAR))
            return 1;
        X = (p[i][0] / p[i][2] + c->tx) * sx;
        Y = (c->ty - p[i][1] / p[i][2]) * sy;
        X0 = X < X0 ? X : X0, X1 = X > X1 ? X : X1;
        Y0 = Y < Y0 ? Y : Y0, Y1 = Y > Y1 ? Y : Y1;
    }
    /* grid pixels, one more each side (samples up to a pixel off theirs) */
    gx0 = (int)fmax(0.0, floor(X0 / scale) - 1), gx1 = (int)fmin((double)(gw - 1), floor(X1 / scale) + 1);
    gy0 = (int)fmax(0.0, floor(Y0 / scale) - 1), gy1 = (int)fmin((double)(gh - 1), floor(Y1 / scale) + 1);
    if (gx0 > gx1 || gy0 > gy1)
        return 0;
    for (cy = gy0 / VIS_CELL; cy <= gy1 / VIS_CELL; cy++)
        for (cx = gx0 / VIS_CELL; cx <= gx1 / VIS_CELL; cx++)
            v->fallback[(size_t)cy * (size_t)v->ncx + (size_t)cx] = 1;
    return 0;
}

typedef struct proj_job_t {
    const struct render_cache *rc;
    const cam_frame *cam;
    struct vis_pt *p;
} proj_job_t;

static void proj_job(void *user, size_t begin, size_t end, int worker)
{
    proj_job_t *j = user;
    const cam_frame *c = j->cam;
    const double sx = c->W / (2.0 * c->tx), sy = c->H / (2.0 * c->ty);
    size_t i;
    (void)worker;
    for (i = begin; i < end; i++) {
        const float *q = j->rc->vtx + 3 * i;
        double a = (double)q[0] - c->pos[0], b = (double)q[1] - c->pos[1], d = (double)q[2] - c->pos[2];
        double x = a * c->r[0] + b * c->r[1] + d * c->r[2];
        double y = a * c->u[0] + b * c->u[1] + d * c->u[2];
        double z = a * c->f[0] + b * c->f[1] + d * c->f[2];
        struct vis_pt *o = &j->p[i];
        if (z > VIS_ZNEAR) {
            double iz = 1.0 / z;
            o->w = iz;
            o->X = (x * iz + c->tx) * sx;
            o->Y = (c->ty - y * iz) * sy;
        } else {
            o->X = o->Y = 0;
            o->w = z > 0 ? -1.0 : 0.0;
        }
    }
}

/* Film positions of the samples along one axis of ng grid pixels; 0 if
 * they do not ascend with their index. */
static int sample_axis(int ng, int n, int scale, int step, const float off[4], double *pos)
{
    int g, s;
    for (g = 0; g < ng; g++)
        for (s = 0; s < n; s++)
            pos[g * n + s] = ((double)(g - g % step) + ((double)(g % step) + (double)off[s])) * scale;
    for (g = 1; g < ng * n; g++)
        if (!(pos[g] >= pos[g - 1]))
            return 0;
    return 1;
}

/* Slot @p slot of the scratch memory, at least @p bytes (grown when
 * smaller), or a new block without scratch; NULL: out of memory. */
static void *scratch_get(vis_scratch *sc, int slot, size_t bytes)
{
    if (!sc)
        return trs_malloc_big(bytes ? bytes : 1, 1);
    if (sc->cap[slot] < bytes || !sc->mem[slot]) {
        trs_mfree(sc->mem[slot]);
        sc->mem[slot] = trs_malloc_big(bytes ? bytes : 1, 1);
        sc->cap[slot] = sc->mem[slot] ? bytes : 0;
    }
    return sc->mem[slot];
}
static void scratch_put(const vis_scratch *sc, void *p)
{
    if (!sc)
        trs_mfree(p);
}

void vis_scratch_free(vis_scratch *sc)
{
    int i;
    if (!sc)
        return;
    for (i = 0; i < 4; i++) {
        trs_mfree(sc->mem[i]);
        sc->mem[i] = NULL;
        sc->cap[i] = 0;
    }
}

void vis_plan_destroy(vis_plan *v)
{
    if (!v)
        return;
    scratch_put(v->sc, v->p);
    scratch_put(v->sc, v->band_tris);
    scratch_put(v->sc, v->band_box);
    trs_mfree(v->xs ? v->xs - 1 : NULL);
    trs_mfree(v->ys ? v->ys - 1 : NULL);
    trs_mfree(v->band_start);
    trs_mfree(v->fallback);
    trs_mfree(v);
}

/** Chunks of triangles the plan's box, count and fill passes split into
 *  (per chunk a count per band, so that the chunks fill their bands in
 *  parallel and each band still lists its triangles in ascending order). */
#define VIS_CHUNKS 64

typedef struct box_job_t {
    const vis_plan *v;
    int32_t *range;
    size_t nt, nchunk;
    int brow;
    const int32_t *rowband; /* the band of each sample row, [-1, nrow] (the ends clamped) */
    size_t *cnt;     /* nchunk * nband: entries of chunk c in band b, then their first index */
    size_t *ncross;  /* nchunk: triangles crossing the camera plane */
} box_job_t;

static inline size_t chunk_lo(const box_job_t *j, size_t c) { return (size_t)((uint64_t)j->nt * c / j->nchunk); }

/* Each triangle's sample box of chunks [begin, end) (c0 > c1: none; c0
 * -2: it crosses the camera plane, for the serial pass to mark), and each
 * chunk's entries per band. */
static void box_job(void *user, size_t begin, size_t end, int worker)
{
    box_job_t *j = user;
    const vis_plan *v = j->v;
    size_t ch, t;
    (void)worker;
    for (ch = begin; ch < end; ch++) {
        size_t *cnt = j->cnt + ch * (size_t)v->nband, ncross = 0;
        for (t = chunk_lo(j, ch); t < chunk_lo(j, ch + 1); t++) {
            const int32_t *tv = v->tri + 3 * t;
            const struct vis_pt *a = &v->p[tv[0]], *bb = &v->p[tv[1]], *c = &v->p[tv[2]];
            int *box = j->range + 4 * t, b;
            box[0] = 0, box[1] = -1;
            if (!(a->w > 0 && bb->w > 0 && c->w > 0)) {
                if (a->w != 0 || bb->w != 0 || c->w != 0)
                    box[0] = -2, ncross++;
                continue;
            }
            {
                /* counted without a branch on whether the box holds a
                 * sample (about half the triangles of a 2M-triangle
                 * frame at 1 spp hold none) or on whether it spans one
                 * band or two */
                const size_t in = (size_t)sample_box(v, a, bb, c, box);
                const int b0 = j->rowband[box[2]], b1 = j->rowband[box[3]];
                box[1] = in ? box[1] : box[0] - 1; /* covers no sample */
                cnt[b0] += in;
                cnt[b1] += in & (b1 != b0);
                if (__builtin_expect(in && b1 > b0 + 1, 0))
                    for (b = b0 + 1; b < b1; b++)
                        cnt[b]++;
            }
        }
        j->ncross[ch] = ncross;
    }
}

/* Chunks [begin, end) list their triangles in the bands (from each
 * chunk's first index per band). */
static void fill_job(void *user, size_t begin, size_t end, int worker)
{
    box_job_t *j = user;
    vis_plan *v = (vis_plan *)(uintptr_t)j->v;
    size_t ch, t;
    (void)worker;
    for (ch = begin; ch < end; ch++) {
        size_t *fill = j->cnt + ch * (size_t)v->nband;
        for (t = chunk_lo(j, ch); t < chunk_lo(j, ch + 1); t++) {
            const int32_t *box = j->range + 4 * t;
            int b;
            if (box[0] > box[1])
                continue;
            for (b = j->rowband[box[2]]; b <= j->rowband[box[3]]; b++) {
                size_t e = fill[b]++;
                v->band_tris[e] = (int32_t)t;
                v->band_box[2 * e] = box[0] | (int64_t)box[1] << 32;
                v->band_box[2 * e + 1] = box[2] | (int64_t)box[3] << 32;
            }
        }
    }
}

int vis_plan_build(trs_ctx *ctx, const struct render_cache *rc, const int32_t *tri, const cam_frame *cam, int gw,
                   int gh, int scale, int n, const float off[4], int step, int nthreads, vis_scratch *sc,
                   vis_plan **out)
{
    box_job_t bj;
    vis_plan *v;
    int32_t *range = NULL; /* per triangle: its sample box (c0, c1, r0, r1), c0 > c1: none */
    int32_t *rowband = NULL;
    size_t t, ch, nt = rc->nt, total;
    const int brow = VIS_CELL * n; /* sample rows per band */
    int b, r = TRS_OK;
    proj_job_t pj;
    *out = NULL;
    bj.cnt = NULL;
    bj.ncross = NULL;
    if (cam->ortho || gw <= 0 || gh <= 0 || n < 1 || n > 4 || nt > (size_t)INT32_MAX)
        return TRS_OK;
    v = trs_calloc(1, sizeof *v);
    if (!v)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (visibility)");
    v->rc = rc;
    v->tri = tri;
    v->sc = sc;
    v->n = n;
    v->ncol = gw * n;
    v->nrow = gh * n;
    v->cn = (double)n / (double)scale;
    v->ncx = (gw + VIS_CELL - 1) / VIS_CELL;
    v->ncy = (gh + VIS_CELL - 1) / VIS_CELL;
    v->nband = v->ncy;
    v->p = scratch_get(sc, 0, rc->nv * sizeof *v->p);
    v->xs = trs_mallocarray((size_t)v->ncol + 2, sizeof *v->xs);
    v->ys = trs_mallocarray((size_t)v->nrow + 2, sizeof *v->ys);
    if (v->xs) /* -inf before the first position and +inf after the last (first_ge_fast) */
        v->xs[0] = -INFINITY, v->xs[v->ncol + 1] = INFINITY, v->xs++;
    if (v->ys)
        v->ys[0] = -INFINITY, v->ys[v->nrow + 1] = INFINITY, v->ys++;
    v->band_start = trs_calloc((size_t)v->nband + 1, sizeof *v->band_start);
    v->fallback = trs_calloc((size_t)v->ncx * (size_t)v->ncy, 1);
    range = scratch_get(sc, 1, nt * 4 * sizeof *range);
    rowband = trs_mallocarray((size_t)v->nrow + 2, sizeof *rowband);
    if (!v->p || !v->xs || !v->ys || !v->band_start || !v->fallback || !range || !rowband) {
        r = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (visibility, %zu triangles)", nt);
        goto done;
    }
    if (!sample_axis(gw, n, scale, step, off, v->xs) || !sample_axis(gh, n, scale, step, off, v->ys))
        goto done; /* no plan: the BVH */
    {
        /* positions (g + off[s]) * scale with scale a power of 2 (the
         * renderer's: exact in double): sample_box counts instead of
         * searching */
        int e, i;
        v->periodic = frexp((double)scale, &e) == 0.5;
        v->iscale = 1.0 / (double)scale;
        v->scale = (double)scale;
        v->ngx = gw, v->ngy = gh;
        for (i = 0; i < n; i++)
            v->offd[i] = (double)off[i];
        for (i = 0; v->periodic && i < v->ncol; i++)
            v->periodic = v->xs[i] == ((double)(i / n) + v->offd[i % n]) * v->scale;
        for (i = 0; v->periodic && i < v->nrow; i++)
            v->periodic = v->ys[i] == ((double)(i / n) + v->offd[i % n]) * v->scale;
    }
    pj.rc = rc;
    pj.cam = cam;
    pj.p = v->p;
    trs_par_for(nthreads, rc->nv, 65536, proj_job, &pj);
    bj.v = v;
    bj.range = range;
    bj.nt = nt;
    bj.nchunk = nt < VIS_CHUNKS * 4096 ? (nt + 4095) / 4096 : VIS_CHUNKS;
    bj.nchunk = bj.nchunk ? bj.nchunk : 1;
    bj.brow = brow;
    for (b = -1; b <= v->nrow; b++)
        rowband[b + 1] = TRS_MIN(TRS_MAX(b, 0), v->nrow - 1) / brow;
    bj.rowband = rowband + 1;
    bj.cnt = trs_calloc(bj.nchunk * (size_t)v->nband, sizeof *bj.cnt);
    bj.ncross = trs_calloc(bj.nchunk, sizeof *bj.ncross);
    if (!bj.cnt || !bj.ncross) {
        r = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (visibility, %zu triangles)", nt);
        goto done;
    }
    trs_par_for(nthreads, bj.nchunk, 1, box_job, &bj);
    /* the crossing triangles marked (serially: they share cells) */
    for (ch = 0; ch < bj.nchunk; ch++) {
        if (!bj.ncross[ch])
            continue;
        for (t = chunk_lo(&bj, ch); t < chunk_lo(&bj, ch + 1); t++) {
            int *box = range + 4 * t;
            if (box[0] != -2)
                continue;
            box[0] = 0, box[1] = -1;
            if (mark_crossing(v, cam, tri + 3 * t, scale, gw, gh))
                goto done; /* a triangle reaches the camera: the BVH for the frame */
        }
    }
    /* each band's entries, chunk by chunk (ascending triangle index) */
    total = 0;
    for (b = 0; b < v->nband; b++) {
        v->band_start[b] = total;
        for (ch = 0; ch < bj.nchunk; ch++) {
            size_t *c = bj.cnt + ch * (size_t)v->nband + (size_t)b, k = *c;
            *c = total;
            total += k;
        }
    }
    v->band_start[v->nband] = total;
    v->band_tris = scratch_get(sc, 2, total * sizeof *v->band_tris);
    v->band_box = scratch_get(sc, 3, total * 2 * sizeof *v->band_box);
    if (!v->band_tris || !v->band_box) {
        r = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (visibility, %zu entries)", total);
        goto done;
    }
    trs_par_for(nthreads, bj.nchunk, 1, fill_job, &bj);
    *out = v;
    v = NULL;
done: /* *out set: the plan; else none (r: why, or TRS_OK for the BVH) */
    trs_mfree(bj.cnt);
    trs_mfree(bj.ncross);
    trs_mfree(rowband);
    vis_plan_destroy(v);
    scratch_put(sc, range);
    return r;
}

/** Every how many vertices vis_view_fraction projects (prime: no beat with
 *  the row length of a grid's vertices). */
#define VIS_VIEW_STRIDE 61

double vis_view_fraction(const struct render_cache *rc, const cam_frame *c)
{
    size_t i, in = 0, all = 0;
    if (c->ortho || rc->nv == 0)
        return 1.0;
    for (i = 0; i < rc->nv; i += VIS_VIEW_STRIDE) {
        /* proj_job's projection */
        const float *q = rc->vtx + 3 * i;
        double a = (double)q[0] - c->pos[0], b = (double)q[1] - c->pos[1], d = (double)q[2] - c->pos[2];
        double x = a * c->r[0] + b * c->r[1] + d * c->r[2];
        double y = a * c->u[0] + b * c->u[1] + d * c->u[2];
        double z = a * c->f[0] + b * c->f[1] + d * c->f[2];
        all++;
        in += z > VIS_ZNEAR && fabs(x) <= c->tx * z && fabs(y) <= c->ty * z;
    }
    return (double)in / (double)all;
}

int vis_band_alloc(const vis_plan *v, vis_band *b)
{
    size_t m = (size_t)v->ncol * (size_t)(VIS_CELL * v->n);
    b->ncol = v->ncol;
    b->row0 = b->nrow = 0;
    b->tri = trs_mallocarray(m, sizeof *b->tri);
    b->w = trs_mallocarray(m, sizeof *b->w);
    if (!b->tri || !b->w) {
        vis_band_free(b);
        return TRS_ERR_NOMEM;
    }
    return TRS_OK;
}

void vis_band_free(vis_band *b)
{
    trs_mfree(b->tri);
    trs_mfree(b->w);
    b->tri = NULL;
    b->w = NULL;
}

/** Boxes of at least this many sample columns are drawn row by row over
 *  the span the edges leave (found from the crossing estimates and
 *  checked with the edge functions themselves); narrower ones test every
 *  sample of the box. */
#define VIS_SPAN_MIN 8
/** Entries of a band whose corners are fetched ahead of drawing them. */
#define VIS_PREFETCH 8

/* The edge functions of one triangle at film position px of a row:
 * sg * ((ex * (py - oy)) - ey * (px - ox)) for the edge from its lower
 * vertex index (ox, oy) by (ex, ey), the same expression for both triangles
 * of a shared edge, sg = +-1 orienting it.  Kept as k - ey' (px - ox) with
 * ex' = sg ex, ey' = sg ey and k = ex' (py - oy) once per row: multiplying
 * by +-1 is exact and rounding is symmetric, so the value is the same but
 * perhaps for the sign of a zero (the same decision, >= 0), at one
 * multiplication less.  Each is monotone in px as evaluated (px - ox, the
 * product and the difference are each rounded monotonically), so along a
 * row the samples an edge keeps are a prefix or a suffix of the row. */
typedef struct vis_edges {
    double ex[3], ey[3], ox[3], oy[3], k[3]; /* ex, ey: times sg */
    double iey[3]; /* 1 / ey */
    int inc[3], ninc, dec[3], ndec, cst[3], ncst; /* edges increasing / decreasing / constant along a row */
} vis_edges;

static inline double edge_at(const vis_edges *E, int e, double px)
{
    return E->k[e] - E->ey[e] * (px - E->ox[e]);
}
/* All edges of list l (n of them) keep the sample at px. */
static inline int edges_keep(const vis_edges *E, const int *l, int n, double px)
{
    int i;
    for (i = 0; i < n; i++)
        if (!(edge_at(E, l[i], px) >= 0))
            return 0;
    return 1;
}

/* 1 / depth as an affine function A X + B Y + C of the film position
 * (set up for the triangles that cover a sample only). */
static inline void vis_plane(const struct vis_pt *a, const struct vis_pt *b, const struct vis_pt *c, double area,
                             double *A, double *B, double *C)
{
    double ia = 1.0 / area;
    *A = ((b->w - a->w) * (c->Y - a->Y) - (c->w - a->w) * (b->Y - a->Y)) * ia;
    *B = ((c->w - a->w) * (b->X - a->X) - (b->w - a->w) * (c->X - a->X)) * ia;
    *C = a->w - *A * a->X - *B * a->Y;
}

void vis_band_raster(const vis_plan *v, int band, vis_band *bd)
{
    const struct vis_pt *P = v->p;
    const double *xs = v->xs, *ys = v->ys;
    const int ncol = v->ncol, brow = VIS_CELL * v->n;
    const int rlo = band * brow, rhi = TRS_MIN(rlo + brow, v->nrow); /* rows [rlo, rhi) */
    const double cn = v->cn;
    const size_t kend = v->band_start[band + 1];
    size_t i, k, m;
    bd->row0 = rlo;
    bd->nrow = rhi - rlo;
    m = (size_t)bd->nrow * (size_t)ncol;
    memset(bd->tri, 0xff, m * sizeof *bd->tri); /* -1 */
    {
        const __m128d ninf = _mm_set1_pd(-INFINITY);
        for (i = 0; i + 2 <= m; i += 2)
            _mm_storeu_pd(bd->w + i, ninf);
        for (; i < m; i++)
            bd->w[i] = -INFINITY;
    }
    for (k = v->band_start[band]; k < kend; k++) {
        /* a band's triangles are spread over the mesh (a row of the screen
         * crosses many rows of a height field): their corners fetched
         * ahead, VIS_PREFETCH entries before they are drawn, their
         * indices twice as far */
        if (k + 2 * VIS_PREFETCH < kend)
            __builtin_prefetch(v->tri + 3 * (size_t)v->band_tris[k + 2 * VIS_PREFETCH]);
        if (k + VIS_PREFETCH < kend) {
            const int32_t *tq = v->tri + 3 * (size_t)v->band_tris[k + VIS_PREFETCH];
            __builtin_prefetch(&P[tq[0]]);
            __builtin_prefetch(&P[tq[1]]);
            __builtin_prefetch(&P[tq[2]]);
        }
        const int32_t t = v->band_tris[k], *tv = v->tri + 3 * (size_t)t;
        const struct vis_pt *a = &P[tv[0]], *b = &P[tv[1]], *c = &P[tv[2]];
        double area, A = 0, B = 0, C = 0;
        vis_edges E;
        const int64_t bx = v->band_box[2 * k], by = v->band_box[2 * k + 1];
        const int c0 = (int)(int32_t)(bx & 0xffffffff), c1 = (int)(bx >> 32);
        int r0 = TRS_MAX(rlo, (int)(int32_t)(by & 0xffffffff)), r1 = TRS_MIN(rhi - 1, (int)(by >> 32)), r, e, plane = 0;
        const int wide = c1 - c0 + 1 >= VIS_SPAN_MIN;
        area = (b->X - a->X) * (c->Y - a->Y) - (b->Y - a->Y) * (c->X - a->X);
        if (!(area != 0) || !isfinite(area))
            continue; /* edge-on: its neighbours cover it */
        /* edges from the lower vertex index, so that both triangles of a
         * shared edge evaluate the same expression; sg orients each to be
         * >= 0 inside */
        for (e = 0; e < 3; e++) {
            int32_t ia = tv[e], ib = tv[e == 2 ? 0 : e + 1];
            const struct vis_pt *lo = &P[ia < ib ? ia : ib], *hi = &P[ia < ib ? ib : ia];
            const double sg = (ia < ib) == (area > 0) ? 1.0 : -1.0;
            E.ox[e] = lo->X, E.oy[e] = lo->Y;
            E.ex[e] = sg * (hi->X - lo->X), E.ey[e] = sg * (hi->Y - lo->Y);
        }
        if (wide) {
            /* k - ey' (px - ox) rises along a row where ey' < 0 */
            E.ninc = E.ndec = E.ncst = 0;
            for (e = 0; e < 3; e++) {
                if (E.ey[e] == 0)
                    E.cst[E.ncst++] = e;
                else if (E.ey[e] < 0)
                    E.inc[E.ninc++] = e;
                else
                    E.dec[E.ndec++] = e;
                E.iey[e] = E.ey[e] != 0 ? 1.0 / E.ey[e] : 0;
            }
        }
        for (r = r0; r <= r1; r++) {
            const double py = ys[r];
            int32_t *tr = bd->tri + (size_t)(r - rlo) * (size_t)ncol;
            double *wrow = bd->w + (size_t)(r - rlo) * (size_t)ncol;
            int cc, L, R;
            for (e = 0; e < 3; e++)
                E.k[e] = E.ex[e] * (py - E.oy[e]);
            if (!wide) {
                /* a narrow box: every sample tested */
                for (cc = c0; cc <= c1; cc++) {
                    const double px = xs[cc];
                    if (edge_at(&E, 0, px) >= 0 && edge_at(&E, 1, px) >= 0 && edge_at(&E, 2, px) >= 0) {
                        double wv;
                        if (!plane) {
                            vis_plane(a, b, c, area, &A, &B, &C);
                            plane = 1;
                        }
                        wv = A * px + (B * py + C);
                        if (wv > wrow[cc]) {
                            wrow[cc] = wv;
                            tr[cc] = t;
                        }
                    }
                }
                continue;
            } else {
                double lx = -INFINITY, rx = INFINITY;
                if (E.ncst && !edges_keep(&E, E.cst, E.ncst, xs[c0]))
                    continue; /* an edge along the row leaves it out */
                for (i = 0; i < (size_t)E.ninc; i++) {
                    const int q = E.inc[i];
                    lx = dmax(lx, E.ox[q] + E.k[q] * E.iey[q]);
                }
                for (i = 0; i < (size_t)E.ndec; i++) {
                    const int q = E.dec[i];
                    rx = dmin(rx, E.ox[q] + E.k[q] * E.iey[q]);
                }
                /* the first sample the rising edges keep, the last the
                 * falling ones keep: estimated, then walked to with the
                 * edge functions (monotone, so the walk ends there; a
                 * guess past the box walks back into it) */
                L = E.ninc ? guess_in(lx, cn, c0, c1 + 1) : c0;
                if (E.ninc) {
                    if (L > c1 || edges_keep(&E, E.inc, E.ninc, xs[L])) {
                        while (L > c0 && edges_keep(&E, E.inc, E.ninc, xs[L - 1]))
                            L--;
                    } else {
                        while (L <= c1 && !edges_keep(&E, E.inc, E.ninc, xs[L]))
                            L++;
                    }
                }
                R = E.ndec ? guess_in(rx, cn, c0 - 1, c1) : c1;
                if (E.ndec) {
                    if (R < c0 || edges_keep(&E, E.dec, E.ndec, xs[R])) {
                        while (R < c1 && edges_keep(&E, E.dec, E.ndec, xs[R + 1]))
                            R++;
                    } else {
                        while (R >= c0 && !edges_keep(&E, E.dec, E.ndec, xs[R]))
                            R--;
                    }
                }
            }
            if (L > R)
                continue;
            if (!plane) {
                vis_plane(a, b, c, area, &A, &B, &C);
                plane = 1;
            }
            {
                const double bc = B * py + C;
                for (cc = L; cc <= R; cc++) {
                    const double wv = A * xs[cc] + bc;
                    if (wv > wrow[cc]) {
                        wrow[cc] = wv;
                        tr[cc] = t;
                    }
                }
            }
        }
    }
}
