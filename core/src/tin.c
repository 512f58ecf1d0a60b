/* tin.c - constrained Delaunay TIN with parcel tags.
 *
 * Algorithms (own implementation, after the literature):
 *  - points: incremental Bowyer-Watson insertion (Bowyer 1981, Watson 1981)
 *    in Hilbert-curve order with a stochastic visibility walk for point
 *    location (Devillers, Pion & Teillaud, "Walking in a triangulation",
 *    2002); a "ghost" triangle per convex-hull edge joins an infinite vertex
 *    so every vertex has a closed star (the convention of CGAL / Shewchuk's
 *    Triangle);
 *  - exact orientation / in-circle predicates with a floating-point filter
 *    (predicates.c, after Shewchuk 1997);
 *  - terrain: the points-only triangulation's edges become breaklines
 *    before any parcel vertex is inserted, so every later vertex lies in
 *    one terrain triangle or on one terrain edge and each segment's
 *    crossings of terrain edges become Steiner vertices (split_crossing):
 *    the final mesh refines the terrain and has exactly its surface;
 *  - constraints: each parcel-ring segment is walked from one end to the
 *    other; vertices on (or, for ring vertices, within the snap tolerance of)
 *    the segment split it, crossings of earlier constraints insert their
 *    intersection point; the crossed edges are then removed by Sloan's
 *    flipping (Sloan, "A fast algorithm for generating constrained Delaunay
 *    triangulations", 1993) and the constrained Delaunay property restored
 *    by Lawson flips;
 *  - refinement: Ruppert / Chew style (Ruppert, "A Delaunay refinement
 *    algorithm for quality 2-dimensional mesh generation", 1995):
 *    circumcentres of bad triangles, encroached segments split at their
 *    midpoints, bounded by a vertex budget;
 *  - tags: flood fill across unconstrained edges; crossing a constraint
 *    toggles the membership of every parcel whose ring owns that edge (ring
 *    parity), so the parcels covering each region are known without point
 *    in polygon tests.  The region goes to the covering parcel that comes
 *    first (overlaps are warned about); no cover = "outside".
 *
 * Rules (also in tin.h):
 *  - duplicate elevation points (same x, y, or within the snap tolerance
 *    of an earlier one): one vertex with the mean Z;
 *  - ring vertices within the snap tolerance of an earlier ring vertex
 *    become that vertex; a ring vertex within the tolerance of another
 *    ring's segment splits that segment (the segment bends through it);
 *    elevation points are never moved, but one exactly on a segment splits
 *    it;
 *  - Z of vertices that are not elevation points: zfunc (DEM) when given and
 *    finite, else the input TIN triangle that contains it, else linear
 *    interpolation in the triangulation of the elevation points alone
 *    inside its coverage (triangles with no edge over TIN_COVER_K local
 *    spacings at both its ends; an alpha-shape-like rule on edge length, cf. Edelsbrunner,
 *    Kirkpatrick & Seidel 1983); elsewhere fill vertices (a refinement of
 *    the uncovered part) and a smooth extrapolation: the least-squares
 *    plane of the bordering data (across a nearly straight border, the
 *    slope of all the data's plane) plus a harmonic fill of the residual
 *    (the discrete Dirichlet problem, minimising the membrane energy with
 *    1/length edge weights; harmonic interpolation as in e.g. Pinkall &
 *    Polthier 1993 with positive weights), solved by preconditioned
 *    conjugate gradients.  Parcels with extrapolated area are warned
 *    about, with m^2 and %.
 *
 * Indices are 32-bit.  Vertex 0 is the infinite vertex.  Edge i of triangle
 * t is opposite its corner i and runs from corner i+1 to corner i+2;
 * tn[3t+i] is the twin half-edge, encoded (t' << 2) | i'.
 * GPL-2.0-or-later. */
#include "tin.h"
#include "predicates.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/** Point-insertion steps between progress reports / cancel checks. */
#define TIN_PROGRESS_EVERY 65536u
/** Upper bound of constraint-insertion steps per ring segment (guards
 *  against pathological loops in degenerate input). */
#define TIN_SEGMENT_STEP_LIMIT 20000000
/** A parcel vertex this close to an existing vertex (an elevation point)
 *  becomes that vertex (metres; the snap tolerance if smaller): absorbs
 *  reprojection noise without moving boundaries measurably. */
#define TIN_POINT_SNAP 1e-4
/** Refinement: at most this many Steiner points per input vertex (plus
 *  TIN_REFINE_EXTRA), so refinement always terminates. */
#define TIN_REFINE_PER_VERTEX 8
#define TIN_REFINE_EXTRA 200000u
/** ... and never more than this many in all (a max_edge budget may ask for
 *  more than the per-vertex bound, up to this). */
#define TIN_REFINE_MAX 50000000u
/** Refinement never splits a segment shorter than this fraction of the
 *  data's extent (metres relative). */
#define TIN_REFINE_MIN_SEG 1e-7
/** A crossing vertex of another segment within the snap tolerance of a
 *  segment splits it only if it lies within this sine of the segment's
 *  direction seen from the nearer end (the two run along each other). */
#define TIN_STEINER_SNAP_SIN 0.01
/** A segment crossing an edge this close to the edge's end (metres) goes
 *  through that end: the resolution of coordinates at UTM scale (a double
 *  near 1e7 m has a 2e-9 m step), so no two vertices print the same, and
 *  far below what moves an area by 1e-9. */
#define TIN_CROSS_SNAP 1e-8
/** Refinement (and the fill) never makes a triangle of a plan area below
 *  this (m^2) with a vertex of its own: such an insertion is skipped. */
#define TIN_REFINE_MIN_AREA 1e-4
/** Coverage: a triangle of the elevation points' own Delaunay triangulation
 *  is inside the data's coverage when each of its edges is at most
 *  TIN_COVER_K times the local spacing at one of its ends (cover_mark; an
 *  alpha-shape-like rule on edge length: long hull slivers and holes in
 *  the data are outside, sparse but even data is not).  Z is linearly
 *  interpolated only there. */
#define TIN_COVER_K 3.0
/** Points sampled for the median local spacing (the fill's edge length). */
#define TIN_COVER_SAMPLES 200000u
/** Outside the coverage, fill vertices carry the extrapolated surface: the
 *  uncovered part is refined to edges of at most this many median edges
 *  (or the points' mean spacing over their extent, if larger) and angles
 *  of at least TIN_FILL_MIN_ANGLE degrees (0: edge length only) ... */
#define TIN_FILL_K 2.0
#define TIN_FILL_MIN_ANGLE 0.0
/** The extrapolation's trend plane: where the data bordering the gap are
 *  elongated (their spread across is under this fraction of their spread
 *  along: a straight edge of the data, such as a DEM tile's side or a
 *  survey's straight hull), the plane's slope across them is fitted from
 *  small offsets and can be anything (50 degrees seen on 2 degree land);
 *  there the slope across comes from the plane of all the data instead. */
#define TIN_TREND_ASPECT 0.25
/** The fill splits a segment at the foot of an elevation point closer to
 *  it than this fraction of the fill's edge length (and a quarter of the
 *  segment); the foot takes the point's Z, so no sliver joins the data to
 *  an extrapolated segment a few millimetres away. */
#define TIN_FILL_NEAR 0.05
/** ... with at most this many fill vertices per elevation point (+
 *  TIN_FILL_EXTRA) */
#define TIN_FILL_PER_POINT 2.0
#define TIN_FILL_EXTRA 100000.0
/** Harmonic fill: conjugate-gradient iterations at most, and the stop:
 *  largest Z change per iteration below this (metres). */
#define TIN_HARM_MAXIT 20000
#define TIN_HARM_TOL 1e-9

/* CPU time of the calling thread (the phase timings of tin_mesh.seconds) */
static double cpu_seconds(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts))
        return trs_now_seconds();
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define TIN_DEGEN (-1) /* internal: insertion would make a degenerate triangle */

/* the point-location walks' random state at the start of a build (and of
 * zpoints_rebuild: the same triangulation again) */
#define TIN_RNG_SEED 0x2545F4914F6CDD1Dull

/* cdt.mark: a triangle in the cavity being built / tested and outside it */
enum { MARK_IN = 1, MARK_OUT = 2 };

/* VK_CROSS: where a segment crosses a constrained (terrain) edge; like
 * points and ring vertices a corner for refinement's concentric shells */
enum { VK_DEAD = 0, VK_POINT = 1, VK_RING = 2, VK_STEINER = 3, VK_CROSS = 4 };

static const int NXT[3] = {1, 2, 0};
static const int PRV[3] = {2, 0, 1};

typedef struct bedge {
    int32_t a, b, he, cons;
    uint8_t cls; /* coverage class of the cavity triangle it bounded */
} bedge;

typedef struct pairq {
    int32_t *d; /* 2 per entry */
    size_t head, n, cap;
} pairq;

typedef struct cdt {
    trs_ctx *ctx;
    /* vertices */
    uint32_t nv, capv;
    double *xy;     /* 2 per vertex, relative to the origin */
    double *zs;     /* sum of Z (points) / final Z */
    uint8_t *vk;    /* VK_* */
    uint8_t *vext;  /* 1: Z extrapolated (outside the data) */
    int32_t *vtri;  /* a triangle incident to the vertex (cdt_insert also links its cavity through it) */
    /* triangles */
    uint32_t nt, capt;
    int32_t *tv, *tn, *tc; /* tc: constraint owner set per half-edge, -1 none; NULL before */
    uint8_t *mark;         /* cdt_insert's MARK_IN / MARK_OUT, 0 between insertions */
    int32_t last;
    /* scratch */
    int32_t *cav;
    uint32_t capcav;
    bedge *bnd;
    uint32_t capbnd;
    uint64_t rng;
    /* constraint owner sets: set s = {own_ring[s]} u set(own_next[s]) */
    int32_t *own_ring, *own_next;
    uint32_t nown, capown;
    /* points-only triangulation for Z (a copy; NULL in a lean build between
     * the ring vertices and zpoints_rebuild: points_for_z) */
    int32_t *ztv, *ztn;
    uint32_t znt, znv;
    int32_t zlast;
    uint8_t *zcov;      /* per points-only triangle: 1 = inside the data's coverage (NULL: all) */
    uint8_t *tcov;      /* per live triangle: 1 = outside the coverage (kept through insertions
                         * and flips: the coverage's boundary stays constrained) */
    double cov_len;     /* coverage: longest edge of a covered triangle (metres; 0 = no test) */
    int32_t *nearz;     /* fill vertices at the foot of an elevation point: (vertex, point) pairs */
    uint32_t nnear, capnear;
    /* queues */
    pairq q1, q2;
    int32_t *segst; /* segment stack, 2 per entry */
    size_t nsegst, capsegst;
    double tol;
    uint32_t nnew;      /* triangles made by the last cdt_insert (in cav[]) */
    uint32_t ncav_m, nbnd_m; /* entries of cav[] / bnd[] whose triangles cavity() marked */
    int32_t zv2, zv3;   /* the points' first triangle: vertices 1, zv2, zv3 (insert_points) */
    uint64_t zhash;     /* lean builds: tri_hash of the copy (zpoints_rebuild checks against it) */
    double psnap;       /* insert_vertex: an existing corner this close counts as a duplicate */
    double pmerge;      /* insert_points: elevation points this close are one (the snap
                         * tolerance; 0 for an input TIN's corners, whose short edges are
                         * its own) */
    int zdirect;        /* terrain = the points' triangulation: ring and crossing vertices get
                         * their Z when inserted (VK_RING / VK_CROSS skip the Z pass) */
    double min_area;    /* refinement: no new triangle of a smaller plan area (m^2; 0 = any) */
    /* chains of the parcel segments inserted so far (a shared segment is
     * inserted once; its neighbour marks the same chain of edges) */
    int chain_rec;      /* insert_segment appends the far end of each piece it marks */
    int32_t *chain;     /* pool of chain vertices */
    size_t nchain, capchain;
    double seconds[4];
} cdt;

#define PXY(c, v) (&(c)->xy[2 * (size_t)(v)])

static int grow_arr(void **p, size_t *cap, size_t need, size_t elsize)
{
    size_t nc;
    void *np;
    if (need <= *cap)
        return TRS_OK;
    nc = *cap ? *cap : 16;
    while (nc < need)
        nc = nc + nc / 2 + 16;
    np = trs_reallocarray(*p, nc, elsize);
    if (!np)
        return TRS_ERR_NOMEM;
    *p = np;
    *cap = nc;
    return TRS_OK;
}

static int reserve_tris(cdt *c, size_t need)
{
    size_t nc;
    void *p;
    if (need <= c->capt)
        return TRS_OK;
    if (need > (size_t)INT32_MAX / 4)
        return TRS_ERR_NOMEM;
    nc = c->capt + c->capt / 2 + 64;
    if (nc < need)
        nc = need;
    if (nc > (size_t)INT32_MAX / 4)
        nc = (size_t)INT32_MAX / 4;
    p = trs_reallocarray(c->tv, nc, 3 * sizeof(int32_t));
    if (!p)
        return TRS_ERR_NOMEM;
    c->tv = p;
    trs_hint_huge(p, nc * 3 * sizeof(int32_t));
    p = trs_reallocarray(c->tn, nc, 3 * sizeof(int32_t));
    if (!p)
        return TRS_ERR_NOMEM;
    c->tn = p;
    trs_hint_huge(p, nc * 3 * sizeof(int32_t));
    if (c->tc) {
        p = trs_reallocarray(c->tc, nc, 3 * sizeof(int32_t));
        if (!p)
            return TRS_ERR_NOMEM;
        c->tc = p;
        trs_hint_huge(p, nc * 3 * sizeof(int32_t));
    }
    if (c->tcov) {
        p = trs_reallocarray(c->tcov, nc, 1);
        if (!p)
            return TRS_ERR_NOMEM;
        c->tcov = p;
    }
    p = trs_reallocarray(c->mark, nc, 1);
    if (!p)
        return TRS_ERR_NOMEM;
    c->mark = p;
    memset(c->mark + c->capt, 0, nc - c->capt);
    c->capt = (uint32_t)nc;
    return TRS_OK;
}

static int reserve_verts(cdt *c, size_t need)
{
    size_t nc;
    void *p;
    if (need <= c->capv)
        return TRS_OK;
    if (need > (size_t)INT32_MAX / 2)
        return TRS_ERR_NOMEM;
    nc = c->capv + c->capv / 2 + 64;
    if (nc < need)
        nc = need;
#define RV_(field, el)                                                                   \
    p = trs_reallocarray(c->field, nc, el);                                              \
    if (!p)                                                                              \
        return TRS_ERR_NOMEM;                                                            \
    trs_hint_huge(p, nc * (el));                                                         \
    c->field = p;
    RV_(xy, 2 * sizeof(double));
    RV_(zs, sizeof(double));
    RV_(vk, 1);
    RV_(vext, 1);
    RV_(vtri, sizeof(int32_t));
#undef RV_
    c->capv = (uint32_t)nc;
    return TRS_OK;
}

static uint32_t new_vertex(cdt *c, double x, double y, uint8_t kind)
{
    uint32_t v = c->nv++;
    c->xy[2 * (size_t)v] = x;
    c->xy[2 * (size_t)v + 1] = y;
    c->zs[v] = 0.0;
    c->vk[v] = kind;
    c->vext[v] = 0;
    c->vtri[v] = -1;
    return v;
}

static inline uint64_t rng_next(uint64_t *s)
{
    uint64_t x = *s;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    *s = x;
    return x;
}

static inline int is_ghost(const int32_t *tv, int32_t t)
{
    const int32_t *v = &tv[3 * (size_t)t];
    return v[0] == 0 || v[1] == 0 || v[2] == 0;
}

/* p strictly between u and w, given that the three are collinear */
static int strictly_between(const double *u, const double *w, const double *p)
{
    if (u[0] != w[0])
        return (p[0] > u[0] && p[0] < w[0]) || (p[0] < u[0] && p[0] > w[0]);
    return (p[1] > u[1] && p[1] < w[1]) || (p[1] < u[1] && p[1] > w[1]);
}

/* Is p inside the circumcircle of t (for a ghost: in the open half-plane
 * outside its hull edge, or on the open edge)? */
static int incircle_tri(const cdt *c, int32_t t, const double *p)
{
    const int32_t *v = &c->tv[3 * (size_t)t];
    if (v[0] && v[1] && v[2])
        return pred_incircle(PXY(c, v[0]), PXY(c, v[1]), PXY(c, v[2]), p) > 0;
    {
        int k = v[0] == 0 ? 0 : (v[1] == 0 ? 1 : 2);
        const double *u = PXY(c, v[NXT[k]]), *w = PXY(c, v[PRV[k]]);
        double o = pred_orient2d(u, w, p);
        if (o > 0)
            return 1;
        if (o < 0)
            return 0;
        return strictly_between(u, w, p);
    }
}

/* Walk from triangle t to the triangle containing p (closed), or to a ghost
 * triangle whose open half-plane contains p. */
static int32_t locate(const double *xy, const int32_t *tv, const int32_t *tn, int32_t t,
                      const double *p, uint64_t *rng)
{
    for (;;) {
        const int32_t *v = &tv[3 * (size_t)t];
        int r, i, k;
        if (v[0] == 0 || v[1] == 0 || v[2] == 0)
            return t;
        r = (int)(rng_next(rng) % 3u);
        for (k = 0; k < 3; k++) {
            i = (r + k) % 3;
            if (pred_orient2d(&xy[2 * (size_t)v[NXT[i]]], &xy[2 * (size_t)v[PRV[i]]], p) < 0) {
                t = tn[3 * (size_t)t + i] >> 2;
                break;
            }
        }
        if (k == 3)
            return t;
    }
}

static int push_bnd(cdt *c, uint32_t *n, int32_t a, int32_t b, int32_t he, int32_t cons, uint8_t cls)
{
    if (*n >= c->capbnd) {
        size_t cap = c->capbnd;
        if (grow_arr((void **)&c->bnd, &cap, (size_t)*n + 1, sizeof(bedge)))
            return TRS_ERR_NOMEM;
        c->capbnd = (uint32_t)cap;
    }
    c->bnd[*n].a = a;
    c->bnd[*n].b = b;
    c->bnd[*n].he = he;
    c->bnd[*n].cons = cons;
    c->bnd[*n].cls = cls;
    (*n)++;
    return TRS_OK;
}

static int push_cav(cdt *c, uint32_t *n, int32_t t)
{
    if (*n >= c->capcav) {
        size_t cap = c->capcav;
        if (grow_arr((void **)&c->cav, &cap, (size_t)*n + 1, sizeof(int32_t)))
            return TRS_ERR_NOMEM;
        c->capcav = (uint32_t)cap;
    }
    c->cav[(*n)++] = t;
    return TRS_OK;
}

/* Bowyer-Watson insertion of vertex p.  The cavity is seeded with t0 (which
 * contains p) and, when split_i >= 0, the triangle across t0's edge split_i
 * (a constrained edge that p splits: both halves keep its owners).  The
 * cavity never crosses a constrained edge.  With validate, checks that
 * every new triangle is counter-clockwise first and returns TIN_DEGEN
 * (nothing changed) if not. */
static int cavity(cdt *c, int32_t p, int32_t t0, int split_i, int validate);
static void unmark(cdt *c);

static int cdt_insert(cdt *c, int32_t p, int32_t t0, int split_i, int validate)
{
    int rc = cavity(c, p, t0, split_i, validate);
    unmark(c);
    return rc;
}

/* Clear the marks cavity() left (the cavity's triangles and those across its
 * boundary: every marked triangle is in one of the two lists). */
static void unmark(cdt *c)
{
    for (uint32_t k = 0; k < c->ncav_m; k++)
        c->mark[c->cav[k]] = 0;
    for (uint32_t j = 0; j < c->nbnd_m; j++)
        c->mark[c->bnd[j].he >> 2] = 0;
    c->ncav_m = c->nbnd_m = 0;
}

static int cavity(cdt *c, int32_t p, int32_t t0, int split_i, int validate)
{
    const double *pp = PXY(c, p);
    const uint8_t in = MARK_IN, out = MARK_OUT;
    uint32_t ncav = 0, nbnd = 0, k, j;
    int32_t split_own = -1, su = -1, sw = -1;
    size_t need;

    c->ncav_m = c->nbnd_m = 0;
    if (push_cav(c, &ncav, t0))
        return TRS_ERR_NOMEM;
    c->mark[t0] = in;
    c->ncav_m = ncav;
    if (split_i >= 0) {
        int32_t he = c->tn[3 * (size_t)t0 + split_i];
        if (push_cav(c, &ncav, he >> 2))
            return TRS_ERR_NOMEM;
        c->mark[he >> 2] = in;
        c->ncav_m = ncav;
        split_own = c->tc[3 * (size_t)t0 + split_i];
        su = c->tv[3 * (size_t)t0 + NXT[split_i]];
        sw = c->tv[3 * (size_t)t0 + PRV[split_i]];
    }
    for (k = 0; k < ncav; k++) {
        int32_t t = c->cav[k];
        for (int i = 0; i < 3; i++) {
            int32_t he = c->tn[3 * (size_t)t + i], tt = he >> 2;
            int32_t cons = c->tc ? c->tc[3 * (size_t)t + i] : -1;
            if (c->mark[tt] == in)
                continue;
            if (cons < 0 && c->mark[tt] != out) {
                if (incircle_tri(c, tt, pp)) {
                    if (push_cav(c, &ncav, tt))
                        return TRS_ERR_NOMEM;
                    c->mark[tt] = in;
                    c->ncav_m = ncav;
                    continue;
                }
                /* (marked before it is listed: a failing push_bnd leaves
                 * one mark unlisted, but then the build fails and frees) */
                c->mark[tt] = out;
            }
            if (push_bnd(c, &nbnd, c->tv[3 * (size_t)t + NXT[i]], c->tv[3 * (size_t)t + PRV[i]], he,
                         cons, c->tcov ? c->tcov[t] : 0))
                return TRS_ERR_NOMEM;
            c->nbnd_m = nbnd;
        }
    }
    if (c->tc || validate)
        for (j = 0; j < nbnd; j++)
            if (c->mark[c->bnd[j].he >> 2] == in)
                return TIN_DEGEN; /* a constrained edge inside the cavity */
    if (validate)
        for (j = 0; j < nbnd; j++) {
            const bedge *e = &c->bnd[j];
            if (e->a && e->b && pred_orient2d(pp, PXY(c, e->a), PXY(c, e->b)) <= 0)
                return TIN_DEGEN;
            if (c->min_area > 0 && e->a && e->b) {
                const double *a = PXY(c, e->a), *b = PXY(c, e->b);
                if (0.5 * ((a[0] - pp[0]) * (b[1] - pp[1]) - (a[1] - pp[1]) * (b[0] - pp[0])) < c->min_area)
                    return TIN_DEGEN; /* refinement: no sliver of its own */
            }
        }
    if (nbnd != ncav + 2)
        return TIN_DEGEN; /* not a disk: cannot happen with exact predicates */
    need = (size_t)c->nt + (nbnd - ncav);
    if (reserve_tris(c, need))
        return TRS_ERR_NOMEM;
    for (j = ncav; j < nbnd; j++)
        if (push_cav(c, &ncav, (int32_t)c->nt++))
            return TRS_ERR_NOMEM;
    c->ncav_m = ncav; /* (the new slots are unmarked: clearing them is harmless) */
    /* ncav == nbnd now */
    for (j = 0; j < nbnd; j++) {
        const bedge *e = &c->bnd[j];
        int32_t T = c->cav[j];
        int32_t *v = &c->tv[3 * (size_t)T];
        v[0] = p;
        v[1] = e->a;
        v[2] = e->b;
        c->tn[3 * (size_t)T] = e->he;
        c->tn[3 * (size_t)(e->he >> 2) + (e->he & 3)] = T << 2;
        if (c->tc)
            c->tc[3 * (size_t)T] = e->cons;
        if (c->tcov)
            c->tcov[T] = e->cls; /* the side of (a, b): one class (its bounds are constrained) */
        /* vtri as scratch: the new triangle that starts at a.  The loop
         * below reads vtri[b] before it writes vtri[a] and vtri[b]; each
         * vertex is the start of one boundary edge and the end of one, so
         * an entry is only overwritten with its own value or after its
         * read; the final vtri is what that loop writes */
        c->vtri[e->a] = T;
    }
    for (j = 0; j < nbnd; j++) {
        const bedge *e = &c->bnd[j];
        int32_t T = c->cav[j], T2 = c->vtri[e->b];
        c->tn[3 * (size_t)T + 1] = (T2 << 2) | 2;
        c->tn[3 * (size_t)T2 + 2] = (T << 2) | 1;
        if (c->tc) {
            c->tc[3 * (size_t)T + 1] = (split_own >= 0 && (e->b == su || e->b == sw)) ? split_own : -1;
            c->tc[3 * (size_t)T + 2] = (split_own >= 0 && (e->a == su || e->a == sw)) ? split_own : -1;
        }
        c->vtri[e->a] = T;
        c->vtri[e->b] = T;
        if (e->a && e->b)
            c->last = T;
    }
    c->vtri[p] = c->cav[0];
    c->nnew = nbnd;
    return TRS_OK;
}

/* Find the half-edge a->b: triangle *t, edge *i (corner i+1 = a, i+2 = b). */
static int find_edge(const cdt *c, int32_t a, int32_t b, int32_t *t_out, int *i_out)
{
    int32_t t = c->vtri[a], start;
    int k;
    const int32_t *v = &c->tv[3 * (size_t)t];
    k = v[0] == a ? 0 : (v[1] == a ? 1 : 2);
    start = t;
    do {
        int32_t he;
        v = &c->tv[3 * (size_t)t];
        if (v[NXT[k]] == b) {
            *t_out = t;
            *i_out = PRV[k];
            return 1;
        }
        he = c->tn[3 * (size_t)t + PRV[k]];
        t = he >> 2;
        k = PRV[he & 3];
    } while (t != start);
    return 0;
}

/* Flip the edge i of t1 (both sides real, quad convex: caller checks). */
static void flip(cdt *c, int32_t t1, int i)
{
    int32_t he = c->tn[3 * (size_t)t1 + i], t2 = he >> 2;
    int j = he & 3;
    int32_t *v1 = &c->tv[3 * (size_t)t1], *v2 = &c->tv[3 * (size_t)t2];
    int32_t x = v1[i], u = v1[NXT[i]], w = v1[PRV[i]], y = v2[j];
    int32_t A = c->tn[3 * (size_t)t1 + NXT[i]], B = c->tn[3 * (size_t)t1 + PRV[i]];
    int32_t C = c->tn[3 * (size_t)t2 + NXT[j]], D = c->tn[3 * (size_t)t2 + PRV[j]];
    int32_t cA = -1, cB = -1, cC = -1, cD = -1;
    if (c->tc) {
        cA = c->tc[3 * (size_t)t1 + NXT[i]];
        cB = c->tc[3 * (size_t)t1 + PRV[i]];
        cC = c->tc[3 * (size_t)t2 + NXT[j]];
        cD = c->tc[3 * (size_t)t2 + PRV[j]];
    }
    /* t1 = (x, u, y): e0 = C, e1 = diag, e2 = B;  t2 = (y, w, x): e0 = A, e1 = diag, e2 = D */
    v1[0] = x, v1[1] = u, v1[2] = y;
    v2[0] = y, v2[1] = w, v2[2] = x;
    c->tn[3 * (size_t)t1 + 0] = C;
    c->tn[3 * (size_t)t1 + 1] = (t2 << 2) | 1;
    c->tn[3 * (size_t)t1 + 2] = B;
    c->tn[3 * (size_t)t2 + 0] = A;
    c->tn[3 * (size_t)t2 + 1] = (t1 << 2) | 1;
    c->tn[3 * (size_t)t2 + 2] = D;
    c->tn[3 * (size_t)(C >> 2) + (C & 3)] = (t1 << 2) | 0;
    c->tn[3 * (size_t)(B >> 2) + (B & 3)] = (t1 << 2) | 2;
    c->tn[3 * (size_t)(A >> 2) + (A & 3)] = (t2 << 2) | 0;
    c->tn[3 * (size_t)(D >> 2) + (D & 3)] = (t2 << 2) | 2;
    if (c->tc) {
        c->tc[3 * (size_t)t1 + 0] = cC;
        c->tc[3 * (size_t)t1 + 1] = -1;
        c->tc[3 * (size_t)t1 + 2] = cB;
        c->tc[3 * (size_t)t2 + 0] = cA;
        c->tc[3 * (size_t)t2 + 1] = -1;
        c->tc[3 * (size_t)t2 + 2] = cD;
    }
    c->vtri[x] = t1;
    c->vtri[u] = t1;
    c->vtri[y] = t1;
    c->vtri[w] = t2;
    if (x && u && y)
        c->last = t1;
}

/* ---- queues of vertex pairs ---------------------------------------------- */

static int pq_push(pairq *q, int32_t a, int32_t b)
{
    if (q->n + 1 > q->cap) {
        /* linearise then grow */
        size_t nc = q->cap ? q->cap * 2 : 64, i;
        int32_t *nd = trs_mallocarray(nc, 2 * sizeof(int32_t));
        if (!nd)
            return TRS_ERR_NOMEM;
        for (i = 0; i < q->n; i++) {
            size_t s = (q->head + i) % q->cap;
            nd[2 * i] = q->d[2 * s];
            nd[2 * i + 1] = q->d[2 * s + 1];
        }
        trs_mfree(q->d);
        q->d = nd;
        q->cap = nc;
        q->head = 0;
    }
    {
        size_t s = (q->head + q->n) % q->cap;
        q->d[2 * s] = a;
        q->d[2 * s + 1] = b;
        q->n++;
    }
    return TRS_OK;
}

static void pq_pop_front(pairq *q, int32_t *a, int32_t *b)
{
    *a = q->d[2 * q->head];
    *b = q->d[2 * q->head + 1];
    q->head = (q->head + 1) % q->cap;
    q->n--;
}

static void pq_pop_back(pairq *q, int32_t *a, int32_t *b)
{
    size_t s = (q->head + q->n - 1) % q->cap;
    *a = q->d[2 * s];
    *b = q->d[2 * s + 1];
    q->n--;
}

/* ---- Hilbert order ------------------------------------------------------------ */

static uint32_t hilbert_key(uint32_t x, uint32_t y, int bits)
{
    uint32_t d = 0, mask = (1u << bits) - 1u;
    for (uint32_t s = 1u << (bits - 1); s > 0; s >>= 1) {
        uint32_t rx = (x & s) ? 1u : 0u, ry = (y & s) ? 1u : 0u;
        d += s * s * ((3u * rx) ^ ry);
        if (ry == 0) {
            uint32_t t;
            if (rx == 1) {
                x = mask - x;
                y = mask - y;
            }
            t = x;
            x = y;
            y = t;
        }
    }
    return d;
}

/** Radix digit width of the Hilbert sort (bits). */
#define TIN_RADIX_BITS 11

typedef struct hkeys {
    const double *xyz;
    uint64_t *a;
    double xmin, ymin, sx, sy, side;
    int bits;
} hkeys;

/* keys of the points [b, e): (Hilbert index << 32) | point index */
static void hkeys_chunk(void *user, size_t b, size_t e, int worker)
{
    const hkeys *h = user;
    (void)worker;
    for (size_t i = b; i < e; i++) {
        uint32_t ix = (uint32_t)((h->xyz[3 * i] - h->xmin) * h->sx);
        uint32_t iy = (uint32_t)((h->xyz[3 * i + 1] - h->ymin) * h->sy);
        if (ix > (uint32_t)h->side)
            ix = (uint32_t)h->side;
        if (iy > (uint32_t)h->side)
            iy = (uint32_t)h->side;
        h->a[i] = ((uint64_t)hilbert_key(ix, iy, h->bits) << 32) | (uint64_t)i;
    }
}

/** Points per chunk of the parallel Hilbert keys. */
#define TIN_HKEY_GRAIN 65536u

/* order[] = point indices sorted along a Hilbert curve on a grid of about
 * 4 cells per point (LSD radix sort of the keys; keys on nthreads) */
static int hilbert_order(const double *xyz, size_t n, uint32_t *order, int nthreads)
{
    double xmin = INFINITY, ymin = INFINITY, xmax = -INFINITY, ymax = -INFINITY, sx, sy, side;
    uint64_t *a = trs_mallocarray(n ? n : 1, sizeof(uint64_t));
    uint64_t *b = trs_mallocarray(n ? n : 1, sizeof(uint64_t));
    size_t i, *cnt;
    int bits = 1, passes;
    if (!a || !b) {
        trs_mfree(a);
        trs_mfree(b);
        return TRS_ERR_NOMEM;
    }
    trs_hint_huge(a, n * sizeof(uint64_t));
    trs_hint_huge(b, n * sizeof(uint64_t));
    while (bits < 16 && ((size_t)1 << (2 * bits)) < 4 * n)
        bits++;
    side = (double)((1u << bits) - 1u);
    passes = (2 * bits + TIN_RADIX_BITS - 1) / TIN_RADIX_BITS;
    for (i = 0; i < n; i++) {
        double x = xyz[3 * i], y = xyz[3 * i + 1];
        xmin = x < xmin ? x : xmin;
        xmax = x > xmax ? x : xmax;
        ymin = y < ymin ? y : ymin;
        ymax = y > ymax ? y : ymax;
    }
    sx = xmax > xmin ? side / (xmax - xmin) : 0.0;
    sy = ymax > ymin ? side / (ymax - ymin) : 0.0;
    {
        hkeys h = {xyz, a, xmin, ymin, sx, sy, side, bits};
        if (nthreads > 1 && n > 2 * TIN_HKEY_GRAIN)
            trs_par_for(nthreads, n, TIN_HKEY_GRAIN, hkeys_chunk, &h);
        else
            hkeys_chunk(&h, 0, n, 0);
    }
    cnt = trs_calloc((size_t)1 << TIN_RADIX_BITS, sizeof(size_t));
    if (!cnt) {
        trs_mfree(a);
        trs_mfree(b);
        return TRS_ERR_NOMEM;
    }
    for (int pass = 0; pass < passes; pass++) {
        int sh = 32 + TIN_RADIX_BITS * pass;
        uint64_t dm = ((uint64_t)1 << TIN_RADIX_BITS) - 1;
        memset(cnt, 0, ((size_t)1 << TIN_RADIX_BITS) * sizeof(size_t));
        for (i = 0; i < n; i++)
            cnt[(a[i] >> sh) & dm]++;
        for (size_t s = 0, k = 0; k < ((size_t)1 << TIN_RADIX_BITS); k++) {
            size_t t = cnt[k];
            cnt[k] = s;
            s += t;
        }
        for (i = 0; i < n; i++)
            b[cnt[(a[i] >> sh) & dm]++] = a[i];
        {
            uint64_t *t = a;
            a = b;
            b = t;
        }
    }
    for (i = 0; i < n; i++)
        order[i] = (uint32_t)(a[i] & 0xFFFFFFFFu);
    trs_mfree(cnt);
    trs_mfree(a);
    trs_mfree(b);
    return TRS_OK;
}

/* ---- initial triangle ------------------------------------------------------- */

static void link_initial(cdt *c)
{
    /* brute-force twin matching among the first 4 triangles */
    for (int t = 0; t < 4; t++)
        for (int i = 0; i < 3; i++) {
            int32_t a = c->tv[3 * t + NXT[i]], b = c->tv[3 * t + PRV[i]];
            for (int s = 0; s < 4; s++)
                for (int j = 0; j < 3; j++)
                    if (c->tv[3 * s + NXT[j]] == b && c->tv[3 * s + PRV[j]] == a)
                        c->tn[3 * t + i] = (s << 2) | j;
        }
}

static void make_initial(cdt *c, int32_t a, int32_t b, int32_t d)
{
    int32_t v[3] = {a, b, d};
    if (pred_orient2d(PXY(c, a), PXY(c, b), PXY(c, d)) < 0) {
        v[1] = d;
        v[2] = b;
    }
    c->tv[0] = v[0], c->tv[1] = v[1], c->tv[2] = v[2];
    for (int i = 0; i < 3; i++) {
        int32_t *g = &c->tv[3 * (i + 1)];
        g[0] = v[PRV[i]];
        g[1] = v[NXT[i]];
        g[2] = 0;
    }
    c->nt = 4;
    link_initial(c);
    for (int i = 0; i < 3; i++)
        c->vtri[v[i]] = 0;
    c->vtri[0] = 1;
    c->last = 0;
}

/* Insert vertex p (coordinates set) into the current triangulation.
 * *dup receives the existing vertex with the same coordinates, or -1.
 * With a constrained triangulation (c->tc), p on a constrained edge splits
 * it.  Returns TRS_OK, TIN_DEGEN, TRS_ERR_NOMEM. */
static int insert_vertex(cdt *c, int32_t p, int32_t *dup, int validate)
{
    const double *pp = PXY(c, p);
    int32_t t = locate(c->xy, c->tv, c->tn, c->last, pp, &c->rng);
    const int32_t *v = &c->tv[3 * (size_t)t];
    int split_i = -1;
    *dup = -1;
    if (c->psnap > 0) {
        /* the nearest corner of t, or of a triangle across one of its
         * edges (a vertex that close just across an edge), within psnap;
         * t may be a hull triangle (corner 0, the infinite vertex) */
        double best = c->psnap * c->psnap;
        int hull = !v[0] || !v[1] || !v[2];
        for (int i = 0; i < 6; i++) {
            int32_t w = v[i % 3];
            if (i >= 3) {
                int32_t tw = c->tn[3 * (size_t)t + (i - 3)];
                if (tw < 0)
                    continue;
                if (!hull) {
                    /* across edge i only when p is within psnap of it */
                    const double *ea = PXY(c, v[NXT[i - 3]]), *eb = PXY(c, v[PRV[i - 3]]);
                    double ex = eb[0] - ea[0], ey = eb[1] - ea[1];
                    double cr = ex * (pp[1] - ea[1]) - ey * (pp[0] - ea[0]);
                    if (cr * cr > c->psnap * c->psnap * (ex * ex + ey * ey))
                        continue;
                }
                w = c->tv[3 * (size_t)(tw >> 2) + (tw & 3)];
            }
            if (!w)
                continue;
            const double *q = PXY(c, w);
            double dx = q[0] - pp[0], dy = q[1] - pp[1];
            if (dx * dx + dy * dy <= best) {
                best = dx * dx + dy * dy;
                *dup = w;
            }
        }
        if (*dup >= 0)
            return TRS_OK;
    }
    if (v[0] && v[1] && v[2]) {
        for (int i = 0; i < 3; i++) {
            const double *q = PXY(c, v[i]);
            if (q[0] == pp[0] && q[1] == pp[1]) {
                *dup = v[i];
                return TRS_OK;
            }
        }
        if (c->tc)
            for (int i = 0; i < 3; i++)
                if (c->tc[3 * (size_t)t + i] >= 0 &&
                    pred_orient2d(PXY(c, v[NXT[i]]), PXY(c, v[PRV[i]]), pp) == 0) {
                    split_i = i;
                    break;
                }
    } else if (c->tc) {
        /* on a constrained hull edge? */
        int k = v[0] == 0 ? 0 : (v[1] == 0 ? 1 : 2);
        if (c->tc[3 * (size_t)t + k] >= 0 &&
            pred_orient2d(PXY(c, v[NXT[k]]), PXY(c, v[PRV[k]]), pp) == 0)
            split_i = k;
    }
    return cdt_insert(c, p, t, split_i, validate);
}

/* ---- Z from the points-only triangulation ----------------------------------- */

static double seg_dist2(const double *u, const double *w, const double *p, double *s_out)
{
    double dx = w[0] - u[0], dy = w[1] - u[1], l2 = dx * dx + dy * dy, s = 0.0, ex, ey;
    if (l2 > 0)
        s = ((p[0] - u[0]) * dx + (p[1] - u[1]) * dy) / l2;
    s = s < 0 ? 0 : (s > 1 ? 1 : s);
    ex = u[0] + s * dx - p[0];
    ey = u[1] + s * dy - p[1];
    *s_out = s;
    return ex * ex + ey * ey;
}

/* squared distance within which p counts as on an edge: its coordinates'
 * rounding (Steiner vertices on an edge are off it by a few ulps) */
static double on_edge2(const double *p)
{
    double e = 1e-12 * (fabs(p[0]) + fabs(p[1]) + 1.0);
    return e * e;
}

/* Z at p in the points-only triangulation; *ext = 1 if p is outside its
 * hull.  *zlast: the walk's start (updated), *rng: its random state (one
 * per thread: read-only on c). */
static double z_points(const cdt *c, const double *p, int *ext, int32_t *zlast, uint64_t *rng)
{
    int32_t t = locate(c->xy, c->ztv, c->ztn, *zlast, p, rng);
    const int32_t *v = &c->ztv[3 * (size_t)t];
    if (v[0] && v[1] && v[2]) {
        const double *a = PXY(c, v[0]), *b = PXY(c, v[1]), *d = PXY(c, v[2]);
        double det = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]);
        double l1 = ((p[0] - a[0]) * (d[1] - a[1]) - (p[1] - a[1]) * (d[0] - a[0])) / det;
        double l2 = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / det;
        *zlast = t;
        *ext = c->zcov && !c->zcov[t];
        if (*ext) /* on an edge of a covered neighbour: the data's own edge */
            for (int i = 0; i < 3 && *ext; i++) {
                double s;
                if (c->zcov[c->ztn[3 * (size_t)t + i] >> 2] &&
                    seg_dist2(PXY(c, v[NXT[i]]), PXY(c, v[PRV[i]]), p, &s) <= on_edge2(p))
                    *ext = 0;
            }
        return c->zs[v[0]] + l1 * (c->zs[v[1]] - c->zs[v[0]]) + l2 * (c->zs[v[2]] - c->zs[v[0]]);
    }
    /* outside the hull: slide along the hull to the nearest edge */
    {
        int k = v[0] == 0 ? 0 : (v[1] == 0 ? 1 : 2);
        int32_t u = v[NXT[k]], w = v[PRV[k]];
        double s, d = seg_dist2(PXY(c, u), PXY(c, w), p, &s);
        for (int guard = 0; guard < 1 << 30; guard++) {
            int moved = 0;
            for (int side = 0; side < 2 && !moved; side++) {
                /* the ghost across the edge (w -> INF) or (INF -> u) */
                const int32_t *vv = &c->ztv[3 * (size_t)t];
                int kk = vv[0] == 0 ? 0 : (vv[1] == 0 ? 1 : 2);
                int e = side == 0 ? NXT[kk] : PRV[kk];
                int32_t t2 = c->ztn[3 * (size_t)t + e] >> 2;
                const int32_t *v2 = &c->ztv[3 * (size_t)t2];
                int k2 = v2[0] == 0 ? 0 : (v2[1] == 0 ? 1 : 2);
                int32_t u2 = v2[NXT[k2]], w2 = v2[PRV[k2]];
                double s2, d2 = seg_dist2(PXY(c, u2), PXY(c, w2), p, &s2);
                if (d2 < d) {
                    d = d2, s = s2, t = t2, u = u2, w = w2;
                    moved = 1;
                }
            }
            if (!moved)
                break;
        }
        {
            /* on the hull edge of a covered triangle (up to rounding): data */
            const int32_t *vv = &c->ztv[3 * (size_t)t];
            int kk = vv[0] == 0 ? 0 : (vv[1] == 0 ? 1 : 2);
            *ext = !(c->zcov && c->zcov[c->ztn[3 * (size_t)t + kk] >> 2] && d <= on_edge2(p));
        }
        return c->zs[u] + s * (c->zs[w] - c->zs[u]);
    }
}

/* ---- constraints ---------------------------------------------------------------- */

static int32_t own_add(cdt *c, int32_t ring, int32_t parent)
{
    if (c->nown >= c->capown) {
        size_t cap = c->capown, cap2 = c->capown;
        if (grow_arr((void **)&c->own_ring, &cap, (size_t)c->nown + 1, sizeof(int32_t)) ||
            grow_arr((void **)&c->own_next, &cap2, (size_t)c->nown + 1, sizeof(int32_t)))
            return -1;
        c->capown = (uint32_t)(cap < cap2 ? cap : cap2);
    }
    c->own_ring[c->nown] = ring;
    c->own_next[c->nown] = parent;
    return (int32_t)c->nown++;
}

static int mark_edge(cdt *c, int32_t t, int i, int32_t ring)
{
    int32_t s, he;
    if (ring < 0 && c->tc[3 * (size_t)t + i] >= 0)
        return TRS_OK; /* a breakline on an edge that is already a constraint */
    s = own_add(c, ring, c->tc[3 * (size_t)t + i]);
    if (s < 0)
        return TRS_ERR_NOMEM;
    he = c->tn[3 * (size_t)t + i];
    c->tc[3 * (size_t)t + i] = s;
    c->tc[3 * (size_t)(he >> 2) + (he & 3)] = s;
    return TRS_OK;
}

/* Is x a ring / Steiner vertex within the snap tolerance of the open segment ab? */
static int near_seg(const cdt *c, int32_t x, const double *A, const double *B)
{
    const double *X;
    double dx, dy, l2, s, cr;
    if (c->tol <= 0 || x == 0 || c->vk[x] == VK_POINT)
        return 0;
    X = PXY(c, x);
    dx = B[0] - A[0];
    dy = B[1] - A[1];
    l2 = dx * dx + dy * dy;
    s = (X[0] - A[0]) * dx + (X[1] - A[1]) * dy;
    if (s <= 0 || s >= l2)
        return 0;
    cr = dx * (X[1] - A[1]) - dy * (X[0] - A[0]);
    if (cr * cr > c->tol * c->tol * l2)
        return 0;
    if (c->vk[x] != VK_RING) {
        /* a vertex made on another segment (a crossing): only when that
         * segment runs along this one (within TIN_STEINER_SNAP_SIN of the
         * direction seen from the nearer end), never the Steiner vertices
         * of a neighbour meeting this segment at a corner */
        double da2 = (X[0] - A[0]) * (X[0] - A[0]) + (X[1] - A[1]) * (X[1] - A[1]);
        double db2 = (X[0] - B[0]) * (X[0] - B[0]) + (X[1] - B[1]) * (X[1] - B[1]);
        double d2 = cr * cr / l2; /* squared distance to the line */
        if (d2 > TIN_STEINER_SNAP_SIN * TIN_STEINER_SNAP_SIN * TRS_MIN(da2, db2))
            return 0;
    }
    return 1;
}

static int seg_push(cdt *c, int32_t a, int32_t b)
{
    size_t cap = c->capsegst;
    if (c->nsegst + 2 > cap) {
        if (grow_arr((void **)&c->segst, &cap, c->nsegst + 2, sizeof(int32_t)))
            return TRS_ERR_NOMEM;
        c->capsegst = cap;
    }
    c->segst[c->nsegst++] = a;
    c->segst[c->nsegst++] = b;
    return TRS_OK;
}

/* The new segment ab crosses the constrained edge e of t: insert the
 * crossing point (splitting that edge) and return it in *x; if that would
 * be degenerate, return the endpoint of the edge nearer to ab instead. */
static int split_crossing(cdt *c, int32_t t, int e, double ax, double ay, double bx, double by,
                          int32_t *x)
{
    int32_t u = c->tv[3 * (size_t)t + NXT[e]], w = c->tv[3 * (size_t)t + PRV[e]];
    double ux = c->xy[2 * (size_t)u], uy = c->xy[2 * (size_t)u + 1];
    double wx = c->xy[2 * (size_t)w], wy = c->xy[2 * (size_t)w + 1];
    double dx = bx - ax, dy = by - ay, ex = wx - ux, ey = wy - uy;
    double den = dx * ey - dy * ex, s, qx, qy, du, dw;
    int rc;
    if (den != 0.0) {
        double r2 = TIN_CROSS_SNAP * TIN_CROSS_SNAP;
        s = ((ux - ax) * ey - (uy - ay) * ex) / den;
        qx = ax + s * dx;
        qy = ay + s * dy;
        /* a boundary bends through the edge's end only when the crossing
         * is that end to the coordinates' resolution (TIN_CROSS_SNAP) or
         * cannot be inserted (degenerate) */
        if ((qx - ux) * (qx - ux) + (qy - uy) * (qy - uy) <= r2 || (qx - wx) * (qx - wx) + (qy - wy) * (qy - wy) <= r2)
            goto snap;
        if (reserve_verts(c, (size_t)c->nv + 1))
            return TRS_ERR_NOMEM;
        {
            int32_t q = (int32_t)new_vertex(c, qx, qy, VK_CROSS);
            rc = cdt_insert(c, q, t, e, 1);
            if (rc == TRS_OK) {
                /* every edge of the mesh lies in one terrain triangle, so
                 * the terrain along it is linear between its ends: Z of q
                 * linear along the crossed edge.  Ends whose Z is not known
                 * yet or extrapolated: the Z pass decides (VK_STEINER). */
                int ku = c->vk[u], kw = c->vk[w];
                if (c->zdirect && (ku == VK_POINT || ku == VK_RING || ku == VK_CROSS) &&
                    (kw == VK_POINT || kw == VK_RING || kw == VK_CROSS) && !c->vext[u] && !c->vext[w]) {
                    double l2 = ex * ex + ey * ey, f = l2 > 0 ? ((qx - ux) * ex + (qy - uy) * ey) / l2 : 0.0;
                    f = f < 0 ? 0 : (f > 1 ? 1 : f);
                    c->zs[q] = c->zs[u] + f * (c->zs[w] - c->zs[u]);
                } else {
                    c->vk[q] = VK_STEINER;
                }
                *x = q;
                return TRS_OK;
            }
            c->nv--;
            if (rc != TIN_DEGEN)
                return rc;
        }
    }
snap:
    du = fabs(dx * (uy - ay) - dy * (ux - ax));
    dw = fabs(dx * (wy - ay) - dy * (wx - ax));
    *x = du <= dw ? u : w;
    return TRS_OK;
}

/* Does the constraint owner set s hold ring r? */
static int owns_ring(const cdt *c, int32_t s, int32_t r)
{
    for (; s >= 0; s = c->own_next[s])
        if (c->own_ring[s] == r)
            return 1;
    return 0;
}

/* The vertex where a chord on the line (A, B) meets ring r's segment from
 * mesh vertex u0 to w0 (its ends): the chain of ring r's constrained edges
 * is walked from u0 towards w0 and the piece the line crosses is split
 * there (split_crossing); an end on the line is that end.  If the line
 * misses the segment (snapping moved an end), the end nearer the line. */
static int cut_end(cdt *c, int32_t u0, int32_t w0, int32_t r, const double *A, const double *B, int32_t *out)
{
    double fu, fw, dx, dy;
    int32_t cur = u0, prev = -1;
    long steps = 0;
    *out = u0;
    if (u0 == w0)
        return TRS_OK;
    fu = pred_orient2d(A, B, PXY(c, u0));
    fw = pred_orient2d(A, B, PXY(c, w0));
    if (fu == 0 || fw == 0 || (fu > 0) == (fw > 0)) {
        *out = fabs(fu) <= fabs(fw) ? u0 : w0;
        return TRS_OK;
    }
    dx = c->xy[2 * (size_t)w0] - c->xy[2 * (size_t)u0];
    dy = c->xy[2 * (size_t)w0 + 1] - c->xy[2 * (size_t)u0 + 1];
    while (cur != w0 && steps++ < TIN_SEGMENT_STEP_LIMIT) {
        int32_t t = c->vtri[cur], start = t, best = -1;
        double bcos = -2, fx;
        int k = c->tv[3 * (size_t)t] == cur ? 0 : (c->tv[3 * (size_t)t + 1] == cur ? 1 : 2), i;
        do {
            const int32_t *v = &c->tv[3 * (size_t)t];
            int32_t x = v[NXT[k]], he;
            if (x && x != prev && owns_ring(c, c->tc[3 * (size_t)t + PRV[k]], r)) {
                double ex = c->xy[2 * (size_t)x] - c->xy[2 * (size_t)cur];
                double ey = c->xy[2 * (size_t)x + 1] - c->xy[2 * (size_t)cur + 1], l = hypot(ex, ey);
                double cs = l > 0 ? (ex * dx + ey * dy) / l : -2;
                if (cs > bcos)
                    bcos = cs, best = x;
            }
            he = c->tn[3 * (size_t)t + PRV[k]];
            t = he >> 2;
            k = PRV[he & 3];
        } while (t != start);
        if (best < 0 || bcos <= 0)
            break;
        fx = pred_orient2d(A, B, PXY(c, best));
        if (fx == 0) {
            *out = best;
            return TRS_OK;
        }
        if ((fx > 0) != (fu > 0)) {
            if (!find_edge(c, cur, best, &t, &i))
                break;
            return split_crossing(c, t, i, A[0], A[1], B[0], B[1], out);
        }
        prev = cur;
        cur = best;
    }
    *out = fabs(fu) <= fabs(fw) ? u0 : w0;
    return TRS_OK;
}

static int sloan_flips(cdt *c, int32_t a, int32_t b)
{
    double A[2] = {c->xy[2 * (size_t)a], c->xy[2 * (size_t)a + 1]};
    double B[2] = {c->xy[2 * (size_t)b], c->xy[2 * (size_t)b + 1]};
    size_t limit = 64 + 8 * c->q1.n * c->q1.n, guard = 0;
    c->q2.n = 0;
    c->q2.head = 0;
    while (c->q1.n) {
        int32_t u, w, t, t2, x, y, he;
        int i, j;
        pq_pop_front(&c->q1, &u, &w);
        if (!find_edge(c, u, w, &t, &i))
            return trs_err(c->ctx, TRS_ERR_INTERNAL, "tin: lost a crossing edge");
        he = c->tn[3 * (size_t)t + i];
        t2 = he >> 2;
        j = he & 3;
        x = c->tv[3 * (size_t)t + i];
        y = c->tv[3 * (size_t)t2 + j];
        if (x && y && pred_orient2d(PXY(c, x), PXY(c, u), PXY(c, y)) > 0 &&
            pred_orient2d(PXY(c, y), PXY(c, w), PXY(c, x)) > 0) {
            double ox, oy;
            flip(c, t, i);
            ox = pred_orient2d(A, B, PXY(c, x));
            oy = pred_orient2d(A, B, PXY(c, y));
            if ((ox > 0 && oy < 0) || (ox < 0 && oy > 0)) {
                if (pq_push(&c->q1, x, y))
                    return TRS_ERR_NOMEM;
            } else if (pq_push(&c->q2, x, y)) {
                return TRS_ERR_NOMEM;
            }
        } else if (pq_push(&c->q1, u, w)) {
            return TRS_ERR_NOMEM;
        }
        if (++guard > limit)
            return trs_err(c->ctx, TRS_ERR_NUMERIC, "tin: constraint flipping did not converge");
    }
    return TRS_OK;
}

/* Lawson flips from the edges in q2 until every unconstrained edge is
 * locally Delaunay. */
static int lawson(cdt *c)
{
    while (c->q2.n) {
        int32_t x, y, t, t2, he, o, apex, u, w;
        int i, j;
        pq_pop_back(&c->q2, &x, &y);
        if (!find_edge(c, x, y, &t, &i))
            continue;
        if (c->tc && c->tc[3 * (size_t)t + i] >= 0)
            continue;
        he = c->tn[3 * (size_t)t + i];
        t2 = he >> 2;
        j = he & 3;
        if (is_ghost(c->tv, t) || is_ghost(c->tv, t2))
            continue;
        o = c->tv[3 * (size_t)t2 + j];
        apex = c->tv[3 * (size_t)t + i];
        u = c->tv[3 * (size_t)t + NXT[i]];
        w = c->tv[3 * (size_t)t + PRV[i]];
        if (pred_incircle(PXY(c, apex), PXY(c, u), PXY(c, w), PXY(c, o)) > 0) {
            flip(c, t, i);
            if (pq_push(&c->q2, u, o) || pq_push(&c->q2, o, w) || pq_push(&c->q2, w, apex) ||
                pq_push(&c->q2, apex, u))
                return TRS_ERR_NOMEM;
        }
    }
    return TRS_OK;
}

static int chain_push(cdt *c, int32_t v)
{
    if (!c->chain_rec)
        return TRS_OK;
    if (grow_arr((void **)&c->chain, &c->capchain, c->nchain + 1, sizeof(int32_t)))
        return TRS_ERR_NOMEM;
    c->chain[c->nchain++] = v;
    return TRS_OK;
}

static int insert_segment(cdt *c, int32_t a0, int32_t b0, int32_t ring)
{
    long steps = 0;
    int rc;
    c->nsegst = 0;
    if ((rc = seg_push(c, a0, b0)))
        return rc;
    while (c->nsegst) {
        int32_t a = c->segst[c->nsegst - 2], b = c->segst[c->nsegst - 1];
        int32_t t, start, found = -1, split = -1, u = 0, w = 0;
        int i, k, fk = 0;
        double A[2], B[2];
        c->nsegst -= 2;
        if (a == b)
            continue;
        if (++steps > TIN_SEGMENT_STEP_LIMIT)
            return trs_err(c->ctx, TRS_ERR_NUMERIC, "tin: constraint insertion did not converge");
        if (find_edge(c, a, b, &t, &i)) {
            if ((rc = mark_edge(c, t, i, ring)) || (rc = chain_push(c, b)))
                return rc;
            continue;
        }
        A[0] = c->xy[2 * (size_t)a], A[1] = c->xy[2 * (size_t)a + 1];
        B[0] = c->xy[2 * (size_t)b], B[1] = c->xy[2 * (size_t)b + 1];
        t = start = c->vtri[a];
        k = c->tv[3 * (size_t)t] == a ? 0 : (c->tv[3 * (size_t)t + 1] == a ? 1 : 2);
        do {
            const int32_t *v = &c->tv[3 * (size_t)t];
            int32_t he;
            u = v[NXT[k]];
            w = v[PRV[k]];
            if (u && w) {
                const double *U = PXY(c, u), *W = PXY(c, w);
                double ou = pred_orient2d(A, U, B), ow;
                if (ou == 0 && (U[0] - A[0]) * (B[0] - A[0]) + (U[1] - A[1]) * (B[1] - A[1]) > 0) {
                    split = u;
                    break;
                }
                ow = pred_orient2d(A, W, B);
                if (ow == 0 && (W[0] - A[0]) * (B[0] - A[0]) + (W[1] - A[1]) * (B[1] - A[1]) > 0) {
                    split = w;
                    break;
                }
                if (ou > 0 && ow < 0) {
                    found = t;
                    fk = k;
                    break;
                }
            }
            he = c->tn[3 * (size_t)t + PRV[k]];
            t = he >> 2;
            k = PRV[he & 3];
        } while (t != start);
        if (split < 0 && found < 0)
            return trs_err(c->ctx, TRS_ERR_INTERNAL, "tin: segment leaves the triangulation");
        if (split < 0) {
            if (near_seg(c, u, A, B))
                split = u;
            else if (near_seg(c, w, A, B))
                split = w;
        }
        if (split < 0) {
            int e = fk;
            t = found;
            c->q1.n = 0;
            c->q1.head = 0;
            for (;;) {
                int32_t he, t2, x;
                int j;
                double ox;
                if (c->tc[3 * (size_t)t + e] >= 0) {
                    if ((rc = split_crossing(c, t, e, A[0], A[1], B[0], B[1], &split)))
                        return rc;
                    break;
                }
                if ((rc = pq_push(&c->q1, u, w)))
                    return rc;
                he = c->tn[3 * (size_t)t + e];
                t2 = he >> 2;
                j = he & 3;
                x = c->tv[3 * (size_t)t2 + j];
                if (x == b)
                    break;
                if (x == 0)
                    return trs_err(c->ctx, TRS_ERR_INTERNAL, "tin: segment walk left the hull");
                ox = pred_orient2d(A, B, PXY(c, x));
                if (ox == 0 || near_seg(c, x, A, B)) {
                    split = x;
                    break;
                }
                t = t2;
                if (ox > 0) {
                    e = NXT[j];
                    w = x;
                } else {
                    e = PRV[j];
                    u = x;
                }
            }
        }
        if (split >= 0) {
            if ((rc = seg_push(c, split, b)) || (rc = seg_push(c, a, split)))
                return rc;
            continue;
        }
        if ((rc = sloan_flips(c, a, b)))
            return rc;
        if (!find_edge(c, a, b, &t, &i))
            return trs_err(c->ctx, TRS_ERR_INTERNAL, "tin: segment missing after flips");
        if ((rc = mark_edge(c, t, i, ring)) || (rc = chain_push(c, b)))
            return rc;
        if ((rc = lawson(c)))
            return rc;
    }
    return TRS_OK;
}

/* ---- Z from an input TIN (uniform grid over its triangles) ------------------ */

typedef struct zgrid {
    size_t ntri;
    const double *tri; /* 9 per triangle */
    double x0, y0, cell;
    size_t nx, ny;
    uint32_t *start; /* nx*ny + 1 */
    uint32_t *items;
} zgrid;

static void zgrid_free(zgrid *g)
{
    trs_mfree(g->start);
    trs_mfree(g->items);
}

static void zgrid_cells(const zgrid *g, const double *t, size_t *i0, size_t *i1, size_t *j0,
                        size_t *j1)
{
    double xmin = TRS_MIN(t[0], TRS_MIN(t[3], t[6])), xmax = TRS_MAX(t[0], TRS_MAX(t[3], t[6]));
    double ymin = TRS_MIN(t[1], TRS_MIN(t[4], t[7])), ymax = TRS_MAX(t[1], TRS_MAX(t[4], t[7]));
    double fx0 = floor((xmin - g->x0) / g->cell), fx1 = floor((xmax - g->x0) / g->cell);
    double fy0 = floor((ymin - g->y0) / g->cell), fy1 = floor((ymax - g->y0) / g->cell);
    *i0 = fx0 < 0 ? 0 : (size_t)fx0;
    *i1 = fx1 < 0 ? 0 : (size_t)fx1;
    *j0 = fy0 < 0 ? 0 : (size_t)fy0;
    *j1 = fy1 < 0 ? 0 : (size_t)fy1;
    if (*i1 >= g->nx)
        *i1 = g->nx - 1;
    if (*i0 > *i1)
        *i0 = *i1;
    if (*j1 >= g->ny)
        *j1 = g->ny - 1;
    if (*j0 > *j1)
        *j0 = *j1;
}

static int zgrid_build(zgrid *g, const double *tri, size_t ntri)
{
    double xmin = INFINITY, ymin = INFINITY, xmax = -INFINITY, ymax = -INFINITY, area = 0;
    size_t i, total = 0, nc;
    memset(g, 0, sizeof *g);
    g->tri = tri;
    g->ntri = ntri;
    for (i = 0; i < 3 * ntri; i++) {
        double x = tri[3 * i], y = tri[3 * i + 1];
        xmin = TRS_MIN(xmin, x), xmax = TRS_MAX(xmax, x);
        ymin = TRS_MIN(ymin, y), ymax = TRS_MAX(ymax, y);
    }
    area = (xmax - xmin) * (ymax - ymin);
    g->cell = area > 0 ? sqrt(area / (double)ntri) * 1.5 : 1.0;
    if (!(g->cell > 0))
        g->cell = 1.0;
    g->x0 = xmin;
    g->y0 = ymin;
    g->nx = (size_t)((xmax - xmin) / g->cell) + 1;
    g->ny = (size_t)((ymax - ymin) / g->cell) + 1;
    while (g->nx * g->ny > 4 * ntri + 16) {
        g->cell *= 1.5;
        g->nx = (size_t)((xmax - xmin) / g->cell) + 1;
        g->ny = (size_t)((ymax - ymin) / g->cell) + 1;
    }
    nc = g->nx * g->ny;
    g->start = trs_calloc(nc + 1, sizeof(uint32_t));
    if (!g->start)
        return TRS_ERR_NOMEM;
    for (i = 0; i < ntri; i++) {
        size_t i0, i1, j0, j1;
        zgrid_cells(g, tri + 9 * i, &i0, &i1, &j0, &j1);
        for (size_t jj = j0; jj <= j1; jj++)
            for (size_t ii = i0; ii <= i1; ii++)
                g->start[jj * g->nx + ii + 1]++;
    }
    for (i = 0; i < nc; i++)
        g->start[i + 1] += g->start[i];
    total = g->start[nc];
    g->items = trs_mallocarray(total ? total : 1, sizeof(uint32_t));
    if (!g->items)
        return TRS_ERR_NOMEM;
    {
        uint32_t *fill = trs_mallocarray(nc, sizeof(uint32_t));
        if (!fill)
            return TRS_ERR_NOMEM;
        memcpy(fill, g->start, nc * sizeof(uint32_t));
        for (i = 0; i < ntri; i++) {
            size_t i0, i1, j0, j1;
            zgrid_cells(g, tri + 9 * i, &i0, &i1, &j0, &j1);
            for (size_t jj = j0; jj <= j1; jj++)
                for (size_t ii = i0; ii <= i1; ii++)
                    g->items[fill[jj * g->nx + ii]++] = (uint32_t)i;
        }
        trs_mfree(fill);
    }
    return TRS_OK;
}

/* Z at (x, y) in the input TIN; NaN if no triangle contains it. */
static double zgrid_z(const zgrid *g, double x, double y)
{
    double fx = floor((x - g->x0) / g->cell), fy = floor((y - g->y0) / g->cell);
    size_t ci, cj, c;
    if (fx < 0 || fy < 0 || fx >= (double)g->nx || fy >= (double)g->ny)
        return NAN;
    ci = (size_t)fx;
    cj = (size_t)fy;
    c = cj * g->nx + ci;
    for (uint32_t k = g->start[c]; k < g->start[c + 1]; k++) {
        const double *t = g->tri + 9 * (size_t)g->items[k];
        double det = (t[3] - t[0]) * (t[7] - t[1]) - (t[4] - t[1]) * (t[6] - t[0]);
        double l1, l2, tolr = 1e-12;
        if (det == 0)
            continue;
        l1 = ((x - t[0]) * (t[7] - t[1]) - (y - t[1]) * (t[6] - t[0])) / det;
        l2 = ((t[3] - t[0]) * (y - t[1]) - (t[4] - t[1]) * (x - t[0])) / det;
        if (l1 >= -tolr && l2 >= -tolr && l1 + l2 <= 1 + tolr)
            return t[2] + l1 * (t[5] - t[2]) + l2 * (t[8] - t[2]);
    }
    return NAN;
}

/* ---- tagging ---------------------------------------------------------------------- */

typedef struct tagger {
    int32_t *region;          /* per triangle */
    uint32_t *cov_off, *cov_len;
    size_t nreg, capreg;
    int32_t *pool;
    size_t npool, cappool;
    int32_t *front;           /* half-edges (t << 2 | i) across which a region ends at a parcel edge:
                               * the triangle beyond, the region of t and the owner set tc follow */
    size_t nfront, capfront, hfront;
    int32_t *stk;
    size_t capstk;
    int32_t *tmp;
    size_t captmp;
} tagger;

static void tagger_free(tagger *g)
{
    trs_mfree(g->region);
    trs_mfree(g->cov_off);
    trs_mfree(g->cov_len);
    trs_mfree(g->pool);
    trs_mfree(g->front);
    trs_mfree(g->stk);
    trs_mfree(g->tmp);
}

static int flood(cdt *c, tagger *g, int32_t seed, int32_t r)
{
    size_t n = 0;
    if (grow_arr((void **)&g->stk, &g->capstk, 1, sizeof(int32_t)))
        return TRS_ERR_NOMEM;
    g->region[seed] = r;
    g->stk[n++] = seed;
    while (n) {
        int32_t t = g->stk[--n];
        for (int i = 0; i < 3; i++) {
            int32_t tt = c->tn[3 * (size_t)t + i] >> 2, cons = c->tc[3 * (size_t)t + i];
            if (g->region[tt] >= 0)
                continue;
            if (cons >= 0 && c->own_ring[cons] < 0 && c->own_next[cons] < 0)
                cons = -1; /* a breakline only: same region */
            if (cons >= 0) {
                if (grow_arr((void **)&g->front, &g->capfront, g->nfront + 1, sizeof(int32_t)))
                    return TRS_ERR_NOMEM;
                g->front[g->nfront++] = (t << 2) | i;
            } else {
                g->region[tt] = r;
                if (grow_arr((void **)&g->stk, &g->capstk, n + 1, sizeof(int32_t)))
                    return TRS_ERR_NOMEM;
                g->stk[n++] = tt;
            }
        }
    }
    return TRS_OK;
}

static int cmp_i32(const void *a, const void *b)
{
    int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
    return (x > y) - (x < y);
}

static int new_region(tagger *g, const int32_t *cov, size_t n)
{
    if (g->nreg + 1 > g->capreg) {
        size_t cap = g->capreg, cap2 = g->capreg;
        if (grow_arr((void **)&g->cov_off, &cap, g->nreg + 1, sizeof(uint32_t)) ||
            grow_arr((void **)&g->cov_len, &cap2, g->nreg + 1, sizeof(uint32_t)))
            return TRS_ERR_NOMEM;
        g->capreg = TRS_MIN(cap, cap2);
    }
    if (grow_arr((void **)&g->pool, &g->cappool, g->npool + n + 1, sizeof(int32_t)))
        return TRS_ERR_NOMEM;
    if (n)
        memcpy(g->pool + g->npool, cov, n * sizeof(int32_t));
    g->cov_off[g->nreg] = (uint32_t)g->npool;
    g->cov_len[g->nreg] = (uint32_t)n;
    g->npool += n;
    g->nreg++;
    return TRS_OK;
}

/* Region of every triangle and the parcels covering each region (seed: a
 * ghost triangle, in the outside region 0). */
static int tag_regions(cdt *c, const int32_t *ring_parcel, int32_t seed, tagger *g)
{
    int rc;
    memset(g, 0, sizeof *g);
    g->region = trs_mallocarray(c->nt, sizeof(int32_t));
    if (!g->region)
        return TRS_ERR_NOMEM;
    trs_hint_huge(g->region, (size_t)c->nt * sizeof(int32_t));
    for (uint32_t t = 0; t < c->nt; t++)
        g->region[t] = -1;
    if ((rc = new_region(g, NULL, 0)))
        return rc;
    if ((rc = flood(c, g, seed, 0)))
        return rc;
    while (g->hfront < g->nfront) {
        int32_t he = g->front[g->hfront], t0 = he >> 2, e0 = he & 3;
        int32_t tt = c->tn[3 * (size_t)t0 + e0] >> 2, fr = g->region[t0], s = c->tc[3 * (size_t)t0 + e0];
        size_t nt = 0, nf, nout = 0, a = 0, b = 0;
        g->hfront++;
        if (g->region[tt] >= 0)
            continue;
        /* toggles: parcels of the owning rings, pairs cancel */
        for (int32_t q = s; q >= 0; q = c->own_next[q]) {
            if (c->own_ring[q] < 0)
                continue; /* an input-TIN edge (breakline): no parcel boundary */
            if (grow_arr((void **)&g->tmp, &g->captmp, nt + 1, sizeof(int32_t)))
                return TRS_ERR_NOMEM;
            g->tmp[nt++] = ring_parcel[c->own_ring[q]];
        }
        qsort(g->tmp, nt, sizeof(int32_t), cmp_i32);
        nf = 0;
        for (size_t i = 0; i < nt;) {
            size_t j = i;
            while (j < nt && g->tmp[j] == g->tmp[i])
                j++;
            if ((j - i) & 1)
                g->tmp[nf++] = g->tmp[i];
            i = j;
        }
        /* symmetric difference with the cover of the region we come from */
        {
            size_t flen = g->cov_len[fr], need = nf + flen;
            int32_t *res;
            if (grow_arr((void **)&g->tmp, &g->captmp, nf + need + 1, sizeof(int32_t)))
                return TRS_ERR_NOMEM;
            res = g->tmp + nf;
            {
                const int32_t *fc = g->pool + g->cov_off[fr];
                while (a < flen || b < nf) {
                    if (b >= nf || (a < flen && fc[a] < g->tmp[b]))
                        res[nout++] = fc[a++];
                    else if (a >= flen || g->tmp[b] < fc[a])
                        res[nout++] = g->tmp[b++];
                    else
                        a++, b++;
                }
            }
            if ((rc = new_region(g, res, nout)))
                return rc;
        }
        if ((rc = flood(c, g, tt, (int32_t)(g->nreg - 1))))
            return rc;
    }
    return TRS_OK;
}

/* ---- refinement ---------------------------------------------------------------- */

static int tri_bad(const cdt *c, int32_t t, double maxe2, double cosmin, double minlen2)
{
    const int32_t *v = &c->tv[3 * (size_t)t];
    const double *a, *b, *d;
    double la, lb, lc, lmin, lmax;
    if (!v[0] || !v[1] || !v[2])
        return 0;
    a = PXY(c, v[0]), b = PXY(c, v[1]), d = PXY(c, v[2]);
    la = (b[0] - d[0]) * (b[0] - d[0]) + (b[1] - d[1]) * (b[1] - d[1]);
    lb = (a[0] - d[0]) * (a[0] - d[0]) + (a[1] - d[1]) * (a[1] - d[1]);
    lc = (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]);
    lmin = TRS_MIN(la, TRS_MIN(lb, lc));
    lmax = TRS_MAX(la, TRS_MAX(lb, lc));
    if (lmin < minlen2)
        return 0;
    if (maxe2 > 0 && lmax > maxe2)
        return 1;
    if (cosmin < 1.0) {
        /* the smallest angle is opposite the shortest edge */
        double o1, o2, cs;
        int k;
        if (lmin == la)
            o1 = lb, o2 = lc, k = 0;
        else if (lmin == lb)
            o1 = la, o2 = lc, k = 1;
        else
            o1 = la, o2 = lb, k = 2;
        cs = (o1 + o2 - lmin) / (2.0 * sqrt(o1 * o2));
        /* an angle between two constrained edges (a terrain triangle's, or
         * where a boundary crosses a terrain edge) cannot be enlarged:
         * refining it only cascades (Shewchuk's rule in Triangle) */
        if (cs > cosmin && !(c->tc[3 * (size_t)t + NXT[k]] >= 0 && c->tc[3 * (size_t)t + PRV[k]] >= 0))
            return 1;
    }
    return 0;
}

static int push_tri(int32_t **q, size_t *n, size_t *cap, int32_t t)
{
    if (grow_arr((void **)q, cap, *n + 1, sizeof(int32_t)))
        return TRS_ERR_NOMEM;
    (*q)[(*n)++] = t;
    return TRS_OK;
}

/* Split edge i of t (a constrained or hull edge) at its midpoint.  With
 * near2 > 0 (the fill): at the foot of an elevation point closer than
 * sqrt(near2) to it (see below). */
static int split_mid(cdt *c, int32_t t, int i, double minlen2, double near2, int *done)
{
    int32_t near_from = -1;
    int32_t u = c->tv[3 * (size_t)t + NXT[i]], w = c->tv[3 * (size_t)t + PRV[i]];
    double mx, my, dx, dy;
    int rc, cons;
    int32_t p, dup;
    *done = 0;
    dx = c->xy[2 * (size_t)w] - c->xy[2 * (size_t)u];
    dy = c->xy[2 * (size_t)w + 1] - c->xy[2 * (size_t)u + 1];
    if (dx * dx + dy * dy < 4 * minlen2)
        return TRS_OK;
    mx = 0.5 * (c->xy[2 * (size_t)u] + c->xy[2 * (size_t)w]);
    my = 0.5 * (c->xy[2 * (size_t)u + 1] + c->xy[2 * (size_t)w + 1]);
    {
        /* concentric shells (Ruppert; Shewchuk's Triangle): a segment with
         * one corner end (where segments meet at possibly small angles) is
         * split at a power-of-two distance from that corner, so splits of
         * neighbouring segments around a small angle line up instead of
         * encroaching on each other forever */
        int cu = c->vk[u] != VK_STEINER, cw = c->vk[w] != VK_STEINER;
        if (cu != cw) {
            double len = sqrt(dx * dx + dy * dy), d = exp2(floor(log2(0.5 * len) + 0.5)), f;
            f = d / len;
            if (f > 0.25 && f < 0.75) {
                if (!cu)
                    f = 1.0 - f;
                mx = c->xy[2 * (size_t)u] + f * dx;
                my = c->xy[2 * (size_t)u + 1] + f * dy;
            }
        }
    }
    if (near2 > 0) {
        /* the fill: an elevation point close to the segment (an apex of
         * either side) splits it at its foot, which takes the point's Z
         * (no sliver between the data and an extrapolated segment) */
        int32_t t2 = c->tn[3 * (size_t)t + i] >> 2, best = -1;
        double l2 = dx * dx + dy * dy, bd = INFINITY, bf = 0;
        for (int k = 0; k < 2; k++) {
            int32_t tt = k ? t2 : t, q = -1;
            for (int j = 0; j < 3; j++) {
                int32_t v = c->tv[3 * (size_t)tt + j];
                if (v != u && v != w)
                    q = v;
            }
            if (q > 0 && c->vk[q] == VK_POINT) {
                double f = ((c->xy[2 * (size_t)q] - c->xy[2 * (size_t)u]) * dx +
                            (c->xy[2 * (size_t)q + 1] - c->xy[2 * (size_t)u + 1]) * dy) / l2;
                double ex = c->xy[2 * (size_t)u] + f * dx - c->xy[2 * (size_t)q];
                double ey = c->xy[2 * (size_t)u + 1] + f * dy - c->xy[2 * (size_t)q + 1];
                double d2 = ex * ex + ey * ey;
                if (f > 0.1 && f < 0.9 && d2 < l2 / 16 && d2 < near2 && d2 < bd)
                    bd = d2, bf = f, best = q;
            }
        }
        if (best > 0) {
            mx = c->xy[2 * (size_t)u] + bf * dx;
            my = c->xy[2 * (size_t)u + 1] + bf * dy;
            near_from = best;
        }
    }
    if (reserve_verts(c, (size_t)c->nv + 1))
        return TRS_ERR_NOMEM;
    p = (int32_t)new_vertex(c, mx, my, VK_STEINER);
    cons = c->tc[3 * (size_t)t + i] >= 0;
    if (cons) {
        rc = cdt_insert(c, p, t, i, 1);
    } else {
        c->last = is_ghost(c->tv, t) ? c->tn[3 * (size_t)t + i] >> 2 : t;
        rc = insert_vertex(c, p, &dup, 1);
        if (rc == TRS_OK && dup >= 0)
            rc = TIN_DEGEN;
    }
    if (rc == TIN_DEGEN) {
        c->nv--;
        return TRS_OK;
    }
    if (rc)
        return rc;
    if (near_from > 0) {
        if (c->nnear >= c->capnear) {
            size_t cap = c->capnear;
            if (grow_arr((void **)&c->nearz, &cap, 2 * ((size_t)c->nnear + 1), sizeof(int32_t)))
                return TRS_ERR_NOMEM;
            c->capnear = (uint32_t)(cap / 2);
        }
        c->nearz[2 * (size_t)c->nnear] = p;
        c->nearz[2 * (size_t)c->nnear + 1] = near_from;
        c->nnear++;
    }
    *done = 1;
    return TRS_OK;
}

/* 1 if triangle t of the mesh lies outside the data's coverage (its
 * centroid in an uncovered or ghost triangle of the points'
 * triangulation: the coverage's boundary is constrained, so a mesh triangle
 * is wholly on one side) */
static int tri_uncovered(cdt *c, int32_t t)
{
    const int32_t *v = &c->tv[3 * (size_t)t];
    double g[2];
    int32_t z;
    const int32_t *zv;
    if (!v[0] || !v[1] || !v[2])
        return 0;
    if (c->tcov)
        return c->tcov[t];
    g[0] = (c->xy[2 * (size_t)v[0]] + c->xy[2 * (size_t)v[1]] + c->xy[2 * (size_t)v[2]]) / 3.0;
    g[1] = (c->xy[2 * (size_t)v[0] + 1] + c->xy[2 * (size_t)v[1] + 1] + c->xy[2 * (size_t)v[2] + 1]) / 3.0;
    z = locate(c->xy, c->ztv, c->ztn, c->zlast, g, &c->rng);
    zv = &c->ztv[3 * (size_t)z];
    if (!zv[0] || !zv[1] || !zv[2])
        return 1;
    c->zlast = z;
    return c->zcov ? !c->zcov[z] : 0; /* no coverage test (a DEM's cells): inside the hull is data */
}

/* with uncov: only triangles outside the data's coverage are refined */
static int refine_bad(cdt *c, int32_t t, double maxe2, double cosmin, double minlen2, int uncov)
{
    return tri_bad(c, t, maxe2, cosmin, minlen2) && (!uncov || tri_uncovered(c, t));
}

static int refine(cdt *c, double max_edge, double min_angle, size_t budget, double minlen,
                  trs_progress *prog, size_t *added, int uncov)
{
    int32_t *q = NULL;
    size_t nq = 0, cap = 0, head = 0, start_nv = c->nv;
    double maxe2 = max_edge > 0 ? max_edge * max_edge : 0;
    double cosmin = min_angle > 0 ? cos(TRS_MIN(min_angle, 34.0) * TRS_PI / 180.0) : 2.0;
    double minlen2 = minlen * minlen;
    int rc = TRS_OK;
    unsigned long iter = 0;
    c->min_area = TIN_REFINE_MIN_AREA;
    for (uint32_t t = 0; t < c->nt; t++)
        if (refine_bad(c, (int32_t)t, maxe2, cosmin, minlen2, uncov) && (rc = push_tri(&q, &nq, &cap, (int32_t)t)))
            goto done;
    while (head < nq) {
        int32_t t = q[head++], cur;
        const int32_t *v;
        double g[2], cc[2], ax, ay, bx, by, dx, dy, d;
        int inserted = 0, hit_i = -1, guard;
        if (head > (1u << 20) && head * 2 > nq) { /* compact the queue */
            memmove(q, q + head, (nq - head) * sizeof(int32_t));
            nq -= head;
            head = 0;
        }
        if (!refine_bad(c, t, maxe2, cosmin, minlen2, uncov))
            continue;
        if (c->nv - start_nv >= budget) {
            if (!uncov)
                trs_warn(c->ctx, "tin: refinement stopped at its budget of %zu new vertices", budget);
            break;
        }
        if ((++iter & 1023u) == 0 &&
            (rc = trs_progress_report(c->ctx, prog, (double)(c->nv - start_nv) / (double)budget, "tin: refining")))
            goto done;
        v = &c->tv[3 * (size_t)t];
        ax = c->xy[2 * (size_t)v[1]] - c->xy[2 * (size_t)v[0]];
        ay = c->xy[2 * (size_t)v[1] + 1] - c->xy[2 * (size_t)v[0] + 1];
        bx = c->xy[2 * (size_t)v[2]] - c->xy[2 * (size_t)v[0]];
        by = c->xy[2 * (size_t)v[2] + 1] - c->xy[2 * (size_t)v[0] + 1];
        d = 2.0 * (ax * by - ay * bx);
        if (d == 0)
            continue;
        dx = (by * (ax * ax + ay * ay) - ay * (bx * bx + by * by)) / d;
        dy = (ax * (bx * bx + by * by) - bx * (ax * ax + ay * ay)) / d;
        cc[0] = c->xy[2 * (size_t)v[0]] + dx;
        cc[1] = c->xy[2 * (size_t)v[0] + 1] + dy;
        g[0] = (c->xy[2 * (size_t)v[0]] + c->xy[2 * (size_t)v[1]] + c->xy[2 * (size_t)v[2]]) / 3.0;
        g[1] = (c->xy[2 * (size_t)v[0] + 1] + c->xy[2 * (size_t)v[1] + 1] + c->xy[2 * (size_t)v[2] + 1]) / 3.0;
        /* straight walk from the centroid to the circumcentre; stop at a
         * constrained or hull edge */
        cur = t;
        for (guard = 0; guard < 1 << 20; guard++) {
            const int32_t *w = &c->tv[3 * (size_t)cur];
            int exit_i = -1;
            for (int i = 0; i < 3; i++) {
                const double *U = PXY(c, w[NXT[i]]), *W = PXY(c, w[PRV[i]]);
                if (pred_orient2d(U, W, cc) < 0) {
                    if (exit_i < 0)
                        exit_i = i;
                    if (pred_orient2d(g, cc, U) <= 0 && pred_orient2d(g, cc, W) >= 0) {
                        exit_i = i;
                        break;
                    }
                }
            }
            if (exit_i < 0)
                break; /* cc in cur */
            {
                int32_t nb = c->tn[3 * (size_t)cur + exit_i] >> 2;
                if (c->tc[3 * (size_t)cur + exit_i] >= 0 || is_ghost(c->tv, nb)) {
                    hit_i = exit_i;
                    break;
                }
                cur = nb;
            }
        }
        if (hit_i < 0) {
            /* encroachment of nearby segments by cc */
            for (int k = 0; k < 4 && hit_i < 0; k++) {
                int32_t tt = k == 0 ? cur : c->tn[3 * (size_t)cur + (k - 1)] >> 2;
                if (is_ghost(c->tv, tt))
                    continue;
                for (int i = 0; i < 3; i++) {
                    const double *U, *W;
                    if (c->tc[3 * (size_t)tt + i] < 0 && !is_ghost(c->tv, c->tn[3 * (size_t)tt + i] >> 2))
                        continue;
                    U = PXY(c, c->tv[3 * (size_t)tt + NXT[i]]);
                    W = PXY(c, c->tv[3 * (size_t)tt + PRV[i]]);
                    if ((cc[0] - U[0]) * (cc[0] - W[0]) + (cc[1] - U[1]) * (cc[1] - W[1]) < 0) {
                        cur = tt;
                        hit_i = i;
                        break;
                    }
                }
            }
        }
        if (hit_i >= 0 && uncov && is_ghost(c->tv, c->tn[3 * (size_t)cur + hit_i] >> 2))
            continue; /* the fill never splits the hull (slivers along it) */
        if (hit_i >= 0) {
            if ((rc = split_mid(c, cur, hit_i, minlen2, uncov ? maxe2 * TIN_FILL_NEAR * TIN_FILL_NEAR : 0, &inserted)))
                goto done;
        } else {
            int32_t p, dup;
            if ((rc = reserve_verts(c, (size_t)c->nv + 1)))
                goto done;
            p = (int32_t)new_vertex(c, cc[0], cc[1], VK_STEINER);
            c->last = cur;
            rc = insert_vertex(c, p, &dup, 1);
            if (rc == TIN_DEGEN || (rc == TRS_OK && dup >= 0)) {
                c->nv--;
                rc = TRS_OK;
            } else if (rc) {
                goto done;
            } else {
                inserted = 1;
                if (uncov)
                    c->vext[p] = 2; /* a fill vertex, inside the uncovered part */
            }
        }
        if (inserted) {
            /* the new triangles are in c->cav[0 .. ] (cdt_insert leaves them there) */
            uint32_t nn = c->nnew;
            for (uint32_t k = 0; k < nn; k++) {
                int32_t tt = c->cav[k];
                if (refine_bad(c, tt, maxe2, cosmin, minlen2, uncov) && (rc = push_tri(&q, &nq, &cap, tt)))
                    goto done;
            }
            if (hit_i >= 0 && refine_bad(c, t, maxe2, cosmin, minlen2, uncov) && (rc = push_tri(&q, &nq, &cap, t)))
                goto done;
        }
    }
done:
    c->min_area = 0;
    *added = c->nv - start_nv;
    trs_mfree(q);
    return rc;
}

/* ---- Z pass (parallel: every vertex by index, read-only triangulation) ---- */

/** Vertices per chunk of the parallel Z pass. */
#define TIN_ZPASS_GRAIN 16384u

typedef struct zpass {
    cdt *c;
    const tin_input *in;
    const zgrid *zg;
} zpass;

/* Z of the vertices [b, e) that are not elevation points.  Each chunk
 * starts its walks from the same triangle with a random state derived from
 * b, so the result does not depend on which thread runs it. */
static void zpass_chunk(void *user, size_t b, size_t e, int worker)
{
    const zpass *zp = user;
    cdt *c = zp->c;
    int32_t zlast = c->zlast;
    uint64_t rng = 0x9E3779B97F4A7C15ull ^ ((uint64_t)b * 0xD1B54A32D192ED03ull);
    (void)worker;
    if (!rng)
        rng = 1;
    for (size_t v = b ? b : 1; v < e; v++) {
        double z = NAN;
        int ext = 0;
        if (c->vk[v] == VK_DEAD || c->vk[v] == VK_POINT ||
            (c->zdirect && (c->vk[v] == VK_RING || c->vk[v] == VK_CROSS)))
            continue;
        if (zp->in->zfunc) {
            z = zp->in->zfunc(zp->in->zuser, c->xy[2 * v], c->xy[2 * v + 1]);
            if (!isfinite(z))
                ext = 1;
        }
        if (c->vext[v] == 2 && !isfinite(z)) {
            /* a fill vertex: outside the coverage by construction; the
             * harmonic fill sets Z (no point location) */
            c->zs[v] = NAN;
            c->vext[v] = 1;
            continue;
        }
        if (!isfinite(z) && zp->zg) {
            z = zgrid_z(zp->zg, c->xy[2 * v], c->xy[2 * v + 1]);
            if (!isfinite(z))
                ext = 1;
        }
        if (!isfinite(z)) {
            int e2 = 0;
            z = z_points(c, PXY(c, v), &e2, &zlast, &rng);
            ext |= e2;
        }
        c->zs[v] = z;
        c->vext[v] = (uint8_t)ext;
    }
}

/* ---- coverage of the elevation data and the smooth extrapolation ---------- */


static int cmp_dbl(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Mark the points-only triangles (c->tv, before any constraint) inside the
 * coverage: every edge at most TIN_COVER_K x the local spacing of one of its
 * ends, the local spacing of a point being sqrt(2 A / n) for the n
 * triangles of area A around it (the edge of an equilateral triangle of
 * that mean area, times 0.93: the spacing of the data there; long hull
 * slivers have little area, so they do not stretch it).  Sets c->zcov (one
 * flag per triangle) and c->cov_len (TIN_COVER_K x the median local
 * spacing, for the fill). */
static int cover_mark(cdt *c)
{
    size_t nt = c->nt, nv = c->nv, nmed = 0, step = nv / TIN_COVER_SAMPLES + 1;
    double *sp = NULL, *med = NULL;
    uint32_t *cnt = NULL;
    int rc = TRS_OK;
    c->zcov = trs_mallocarray(nt ? nt : 1, 1);
    sp = trs_calloc(nv ? nv : 1, sizeof(double));
    cnt = trs_calloc(nv ? nv : 1, sizeof(uint32_t));
    med = trs_mallocarray(TIN_COVER_SAMPLES + 1, sizeof(double));
    if (!c->zcov || !sp || !cnt || !med) {
        rc = TRS_ERR_NOMEM;
        goto done;
    }
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = &c->tv[3 * t];
        const double *a, *b, *d;
        double ar;
        if (!v[0] || !v[1] || !v[2])
            continue;
        a = PXY(c, v[0]), b = PXY(c, v[1]), d = PXY(c, v[2]);
        ar = 0.5 * fabs((b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]));
        for (int i = 0; i < 3; i++)
            sp[v[i]] += ar, cnt[v[i]]++;
    }
    for (size_t v = 1; v < nv; v++) {
        sp[v] = cnt[v] ? sqrt(2.0 * sp[v] / (double)cnt[v]) : 0.0;
        if (cnt[v] && v % step == 0 && nmed <= TIN_COVER_SAMPLES)
            med[nmed++] = sp[v];
    }
    if (nmed) {
        qsort(med, nmed, sizeof(double), cmp_dbl);
        c->cov_len = TIN_COVER_K * med[nmed / 2];
    }
    for (size_t t = 0; t < nt; t++) {
        const int32_t *v = &c->tv[3 * t];
        int ok = v[0] && v[1] && v[2];
        for (int i = 0; i < 3 && ok; i++) {
            int32_t ia = v[NXT[i]], ib = v[PRV[i]];
            const double *a = PXY(c, ia), *b = PXY(c, ib);
            ok = hypot(b[0] - a[0], b[1] - a[1]) <= TIN_COVER_K * TRS_MAX(sp[ia], sp[ib]);
        }
        c->zcov[t] = (uint8_t)ok;
    }
done:
    trs_mfree(sp);
    trs_mfree(cnt);
    trs_mfree(med);
    return rc;
}

/* Least-squares plane z = g0 (x - cx) + g1 (y - cy) + g2 of the data
 * vertices (elevation points, not extrapolated): its gradient to g[0..1].
 * 0 when the data are collinear. */
static int data_plane_gradient(const cdt *c, double g[2])
{
    double n = 0, cx = 0, cy = 0, sxx = 0, sxy = 0, syy = 0, sxz = 0, syz = 0, sz = 0;
    for (uint32_t v = 1; v < c->nv; v++)
        if (c->vk[v] == VK_POINT && !c->vext[v] && isfinite(c->zs[v]))
            cx += c->xy[2 * (size_t)v], cy += c->xy[2 * (size_t)v + 1], sz += c->zs[v], n++;
    if (n < 3)
        return 0;
    cx /= n, cy /= n, sz /= n;
    for (uint32_t v = 1; v < c->nv; v++)
        if (c->vk[v] == VK_POINT && !c->vext[v] && isfinite(c->zs[v])) {
            double x = c->xy[2 * (size_t)v] - cx, y = c->xy[2 * (size_t)v + 1] - cy, z = c->zs[v] - sz;
            sxx += x * x, sxy += x * y, syy += y * y, sxz += x * z, syz += y * z;
        }
    {
        double det = sxx * syy - sxy * sxy;
        if (!(det > 1e-12 * (sxx + syy) * (sxx + syy)))
            return 0;
        g[0] = (sxz * syy - syz * sxy) / det;
        g[1] = (syz * sxx - sxz * sxy) / det;
    }
    return 1;
}

/* The trend over an elongated border (TIN_TREND_ASPECT): S, Sz the sums of
 * harmonic_fill's border fit (x, y centred on trend[3], trend[4]); the slope
 * along the border's long axis is fitted to it, the slope across is the
 * data plane's.  Leaves trend as it is for a border spread both ways. */
static void trend_across_elongated_border(const cdt *c, const double S[6], const double Sz[3], double trend[5])
{
    double n = S[5], mx = S[2] / n, my = S[4] / n;
    double cxx = S[0] / n - mx * mx, cxy = S[1] / n - mx * my, cyy = S[3] / n - my * my;
    double tr = cxx + cyy, dif = sqrt(TRS_MAX(0.0, 0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy));
    double l1 = 0.5 * tr + dif, l2 = 0.5 * tr - dif, ux, uy, len, g[2] = {0, 0}, suu = 0, suz = 0, zm, b, cw;
    if (!(l1 > 0) || l2 >= TIN_TREND_ASPECT * TIN_TREND_ASPECT * l1)
        return;
    /* u: the long axis (eigenvector of l1), w = (-uy, ux) across */
    if (fabs(cxy) > 1e-300 * TRS_MAX(1.0, tr))
        ux = l1 - cyy, uy = cxy;
    else if (cxx >= cyy)
        ux = 1, uy = 0;
    else
        ux = 0, uy = 1;
    len = hypot(ux, uy);
    ux /= len, uy /= len;
    if (!data_plane_gradient(c, g))
        g[0] = g[1] = 0;
    cw = -uy * g[0] + ux * g[1];
    /* z = zm + b u + cw w about the border's mean point: b by least squares
     * on the border once cw is fixed (sums of u u and u (z - cw w)) */
    zm = Sz[2] / n;
    suu = ux * ux * (S[0] - n * mx * mx) + 2 * ux * uy * (S[1] - n * mx * my) + uy * uy * (S[3] - n * my * my);
    {
        double sxz = Sz[0] - mx * Sz[2], syz = Sz[1] - my * Sz[2];
        double sxw = -uy * (S[0] - n * mx * mx) + ux * (S[1] - n * mx * my);  /* sum x' w' */
        double syw = -uy * (S[1] - n * mx * my) + ux * (S[3] - n * my * my);  /* sum y' w' */
        suz = ux * (sxz - cw * sxw) + uy * (syz - cw * syw);
    }
    b = suu > 0 ? suz / suu : 0;
    trend[0] = b * ux - cw * uy;
    trend[1] = b * uy + cw * ux;
    trend[3] += mx;
    trend[4] += my;
    trend[2] = zm;
}

/* Harmonic fill of the residual from the trend (the discrete Laplace
 * equation, as in harmonic interpolation / membrane fill): Z = P + r, P
 * the least-squares plane through the data vertices bordering the
 * extrapolated part (trend_across_elongated_border: across a nearly
 * straight border the data plane's slope), r minimising sum w_ij (r_i - r_j)^2 over the mesh
 * edges with w_ij = 1 / |edge| in plan, the data's vertices held fixed
 * (r = z - P there): r of every extrapolated vertex (c->vext) is the
 * weighted mean of its neighbours'.  Smooth, exact on planar land (r = 0),
 * the residual within its range around the data (maximum principle: no
 * walls, no overshoot of the detail), in one dimension exactly linear
 * interpolation.  Solved by conjugate gradients with a diagonal
 * preconditioner, started from the nearest-data values. */
static int harmonic_fill(cdt *c)
{
    uint32_t nv = c->nv, nu = 0;
    int32_t *ui = NULL, *col = NULL;
    size_t *off = NULL, nnz = 0;
    double *w = NULL, *diag = NULL, *b = NULL, *x = NULL, *r = NULL, *zz = NULL, *pp = NULL, *q = NULL;
    double trend[5]; /* z = t0 (x - t3) + t1 (y - t4) + t2 */
    int rc = TRS_OK;
#define TREND(v) (trend[0] * (c->xy[2 * (size_t)(v)] - trend[3]) + trend[1] * (c->xy[2 * (size_t)(v) + 1] - trend[4]) + trend[2])
    for (uint32_t v = 1; v < nv; v++)
        if (c->vk[v] != VK_DEAD && c->vk[v] != VK_POINT && c->vext[v])
            nu++;
    if (!nu)
        return TRS_OK;
    ui = trs_mallocarray(nv, sizeof(int32_t));
    off = trs_calloc((size_t)nu + 1, sizeof(size_t));
    if (!ui || !off) {
        rc = TRS_ERR_NOMEM;
        goto done;
    }
    nu = 0;
    for (uint32_t v = 0; v < nv; v++)
        ui[v] = (v && c->vk[v] != VK_DEAD && c->vk[v] != VK_POINT && c->vext[v]) ? (int32_t)nu++ : -1;
    /* rows: one entry per half-edge a->b leaving an unknown a (ghost
     * triangles included, so hull edges count from both sides) */
    for (uint32_t t = 0; t < c->nt; t++)
        for (int i = 0; i < 3; i++) {
            int32_t a = c->tv[3 * (size_t)t + NXT[i]], bb = c->tv[3 * (size_t)t + PRV[i]];
            if (a && bb && ui[a] >= 0)
                off[ui[a] + 1]++;
        }
    for (uint32_t k = 0; k < nu; k++)
        off[k + 1] += off[k];
    nnz = off[nu];
    /* the trend: least-squares plane through the data vertices that border
     * the extrapolated part (once per bordering edge); across an elongated
     * border, the slope of all the data's plane (TIN_TREND_ASPECT) */
    {
        double S[6] = {0}, Sz[3] = {0}, n = 0, cx = 0, cy = 0;
        for (int pass = 0; pass < 2; pass++)
            for (uint32_t t = 0; t < c->nt; t++)
                for (int i = 0; i < 3; i++) {
                    int32_t a = c->tv[3 * (size_t)t + NXT[i]], bb = c->tv[3 * (size_t)t + PRV[i]];
                    if (a && bb && ui[a] >= 0 && ui[bb] < 0) {
                        double x0 = c->xy[2 * (size_t)bb], y0 = c->xy[2 * (size_t)bb + 1], z0 = c->zs[bb];
                        if (pass == 0) {
                            cx += x0, cy += y0, n++;
                            continue;
                        }
                        x0 -= cx, y0 -= cy;
                        S[0] += x0 * x0, S[1] += x0 * y0, S[2] += x0, S[3] += y0 * y0, S[4] += y0, S[5] += 1;
                        Sz[0] += x0 * z0, Sz[1] += y0 * z0, Sz[2] += z0;
                    }
                    if (pass == 0 && t + 1 == c->nt && i == 2 && n > 0)
                        cx /= n, cy /= n;
                }
        trend[0] = 0, trend[1] = 0, trend[2] = S[5] > 0 ? Sz[2] / S[5] : 0, trend[3] = cx, trend[4] = cy;
        {
            /* 3x3 normal equations by Cramer's rule; a degenerate border
             * (collinear) keeps the constant mean */
            double a11 = S[0], a12 = S[1], a13 = S[2], a22 = S[3], a23 = S[4], a33 = S[5];
            double det = a11 * (a22 * a33 - a23 * a23) - a12 * (a12 * a33 - a23 * a13) + a13 * (a12 * a23 - a22 * a13);
            double scale = (a11 + a22) * (a11 + a22) * a33;
            if (S[5] >= 3 && scale > 0 && fabs(det) > 1e-12 * scale) {
                double b1 = Sz[0], b2 = Sz[1], b3 = Sz[2];
                trend[0] = (b1 * (a22 * a33 - a23 * a23) - a12 * (b2 * a33 - a23 * b3) + a13 * (b2 * a23 - a22 * b3)) / det;
                trend[1] = (a11 * (b2 * a33 - a23 * b3) - b1 * (a12 * a33 - a23 * a13) + a13 * (a12 * b3 - b2 * a13)) / det;
                trend[2] = (a11 * (a22 * b3 - b2 * a23) - a12 * (a12 * b3 - b2 * a13) + b1 * (a12 * a23 - a22 * a13)) / det;
            }
        }
        if (S[5] >= 2)
            trend_across_elongated_border(c, S, Sz, trend);
    }
    col = trs_mallocarray(nnz ? nnz : 1, sizeof(int32_t));
    w = trs_mallocarray(nnz ? nnz : 1, sizeof(double));
    diag = trs_calloc(nu, sizeof(double));
    b = trs_calloc(nu, sizeof(double));
    x = trs_mallocarray(nu, sizeof(double));
    r = trs_mallocarray(nu, sizeof(double));
    zz = trs_mallocarray(nu, sizeof(double));
    pp = trs_mallocarray(nu, sizeof(double));
    q = trs_mallocarray(nu, sizeof(double));
    if (!col || !w || !diag || !b || !x || !r || !zz || !pp || !q) {
        rc = TRS_ERR_NOMEM;
        goto done;
    }
    {
        size_t *cur = off; /* fill with off[k] as a cursor, restored below */
        for (uint32_t t = 0; t < c->nt; t++)
            for (int i = 0; i < 3; i++) {
                int32_t a = c->tv[3 * (size_t)t + NXT[i]], bb = c->tv[3 * (size_t)t + PRV[i]];
                if (a && bb && ui[a] >= 0) {
                    const double *pa = PXY(c, a), *pb = PXY(c, bb);
                    double l = hypot(pb[0] - pa[0], pb[1] - pa[1]);
                    double ww = 1.0 / TRS_MAX(l, 1e-9);
                    size_t k = cur[ui[a]]++;
                    diag[ui[a]] += ww;
                    if (ui[bb] >= 0) {
                        col[k] = ui[bb];
                        w[k] = ww;
                    } else {
                        col[k] = -1;
                        w[k] = 0;
                        b[ui[a]] += ww * (c->zs[bb] - TREND(bb));
                    }
                }
            }
        for (uint32_t k = nu; k > 0; k--)
            off[k] = off[k - 1];
        off[0] = 0;
    }
    /* CG on A x = b, A = diag - W (symmetric, positive definite: every
     * component of unknowns touches a known vertex) */
    {
        double rz = 0, rz1;
        for (uint32_t v = 1; v < nv; v++)
            if (ui[v] >= 0)
                x[ui[v]] = isfinite(c->zs[v]) ? c->zs[v] - TREND(v) : 0.0;
        for (uint32_t k = 0; k < nu; k++) {
            double ax = diag[k] * x[k];
            for (size_t e = off[k]; e < off[k + 1]; e++)
                if (col[e] >= 0)
                    ax -= w[e] * x[col[e]];
            r[k] = b[k] - ax;
            zz[k] = r[k] / diag[k];
            pp[k] = zz[k];
            rz += r[k] * zz[k];
        }
        for (int it = 0; it < TIN_HARM_MAXIT && rz > 0; it++) {
            double pq = 0, alpha, dmax = 0;
            for (uint32_t k = 0; k < nu; k++) {
                double a = diag[k] * pp[k];
                for (size_t e = off[k]; e < off[k + 1]; e++)
                    if (col[e] >= 0)
                        a -= w[e] * pp[col[e]];
                q[k] = a;
                pq += pp[k] * a;
            }
            if (!(pq > 0))
                break;
            alpha = rz / pq;
            rz1 = 0;
            for (uint32_t k = 0; k < nu; k++) {
                double dx = alpha * pp[k];
                x[k] += dx;
                dmax = TRS_MAX(dmax, fabs(dx));
                r[k] -= alpha * q[k];
                zz[k] = r[k] / diag[k];
                rz1 += r[k] * zz[k];
            }
            if (dmax < TIN_HARM_TOL)
                break;
            for (uint32_t k = 0; k < nu; k++)
                pp[k] = zz[k] + (rz1 / rz) * pp[k];
            rz = rz1;
        }
        for (uint32_t v = 1; v < nv; v++)
            if (ui[v] >= 0)
                c->zs[v] = x[ui[v]] + TREND(v);
    }
done:
    trs_mfree(ui);
    trs_mfree(off);
    trs_mfree(col);
    trs_mfree(w);
    trs_mfree(diag);
    trs_mfree(b);
    trs_mfree(x);
    trs_mfree(r);
    trs_mfree(zz);
    trs_mfree(pp);
    trs_mfree(q);
    return rc;
#undef TREND
}

/* ---- build -------------------------------------------------------------------- */

static void cdt_free(cdt *c)
{
    trs_mfree(c->xy);
    trs_mfree(c->zs);
    trs_mfree(c->vk);
    trs_mfree(c->vext);
    trs_mfree(c->zcov);
    trs_mfree(c->tcov);
    trs_mfree(c->nearz);
    trs_mfree(c->chain);
    trs_mfree(c->vtri);
    trs_mfree(c->tv);
    trs_mfree(c->tn);
    trs_mfree(c->tc);
    trs_mfree(c->mark);
    trs_mfree(c->cav);
    trs_mfree(c->bnd);
    trs_mfree(c->own_ring);
    trs_mfree(c->own_next);
    trs_mfree(c->ztv);
    trs_mfree(c->ztn);
    trs_mfree(c->q1.d);
    trs_mfree(c->q2.d);
    trs_mfree(c->segst);
}

/* Are vertices a and b more than the point merge distance (c->pmerge; 0:
 * distinct) apart? */
static int apart(const cdt *c, uint32_t a, uint32_t b)
{
    double dx = c->xy[2 * (size_t)a] - c->xy[2 * (size_t)b], dy = c->xy[2 * (size_t)a + 1] - c->xy[2 * (size_t)b + 1];
    return dx * dx + dy * dy > c->pmerge * c->pmerge;
}

/* Delaunay triangulation of the elevation points (vertices 1 .. c->nv - 1,
 * in insertion order), started from the first three non-collinear ones
 * (kept in c->zv2 / c->zv3).  first = 1: the build's own run (duplicates
 * merged: their Z summed into the first, then the mean taken, the others
 * VK_DEAD and in vdup when given); first = 0: the same triangulation made
 * again on the same vertices for Z (zpoints_rebuild): the same steps from
 * the same random state, duplicates skipped.  Points within c->pmerge (the
 * snap tolerance) of a vertex are its duplicates too (insert_vertex's psnap). */
static int insert_points(cdt *c, int first, trs_progress *prog, int32_t *vdup)
{
    trs_ctx *ctx = c->ctx;
    int32_t v1 = 1, v2 = -1, v3 = -1, *dl = NULL;
    size_t ndl = 0, capdl = 0;
    uint32_t npv = c->nv;
    int rc = TRS_OK;
    /* elevation points within the snap tolerance of an earlier one are
     * that point (the mean Z): a point recorded twice a few micrometres to
     * millimetres apart, each with its own survey noise, otherwise makes a
     * needle of up to 90 degrees (both passes: the same triangulation) */
    c->psnap = c->pmerge;
    if (first) {
        for (uint32_t v = 2; v < c->nv && v2 < 0; v++)
            if (apart(c, 1, v))
                v2 = (int32_t)v;
        for (uint32_t v = 2; v2 > 0 && v < c->nv && v3 < 0; v++)
            if (pred_orient2d(PXY(c, v1), PXY(c, v2), PXY(c, v)) != 0 && apart(c, 1, v) && apart(c, (uint32_t)v2, v))
                v3 = (int32_t)v;
        if (v3 < 0)
            return trs_err(ctx, TRS_ERR_INPUT,
                           "tin: the elevation points are all collinear (need three non-collinear points)");
        c->zv2 = v2;
        c->zv3 = v3;
    } else {
        v2 = c->zv2;
        v3 = c->zv3;
    }
    make_initial(c, v1, v2, v3);
    for (uint32_t v = 2; v < npv; v++) {
        int32_t dup;
        if ((int32_t)v == v2 || (int32_t)v == v3)
            continue;
        rc = insert_vertex(c, (int32_t)v, &dup, 0);
        if (rc == TIN_DEGEN)
            rc = trs_err(ctx, TRS_ERR_INTERNAL, "tin: degenerate point insertion");
        if (rc)
            goto done;
        if (dup >= 0 && first) {
            c->zs[dup] += c->zs[v];
            c->vk[v] = VK_DEAD;
            if (vdup)
                vdup[v] = dup;
            if ((rc = grow_arr((void **)&dl, &capdl, ndl + 1, sizeof(int32_t))))
                goto done;
            dl[ndl++] = dup;
        }
        if (first && (v & (TIN_PROGRESS_EVERY - 1)) == 0 &&
            (rc = trs_progress_report(ctx, prog, 0.6 * (double)v / (double)npv, "tin: points")))
            goto done;
    }
    /* the mean Z of merged points: the sum over the count (one list entry
     * per merged duplicate; a vertex without any keeps its Z, z / 1) */
    if (ndl) {
        qsort(dl, ndl, sizeof(int32_t), cmp_i32);
        for (size_t i = 0, j; i < ndl; i = j) {
            for (j = i + 1; j < ndl && dl[j] == dl[i]; j++)
                ;
            c->zs[dl[i]] /= (double)(j - i + 1);
        }
    }
done:
    c->psnap = 0;
    trs_mfree(dl);
    return rc;
}

/* hash of the corners and twins of n triangles (zpoints_rebuild's check) */
static uint64_t tri_hash(const int32_t *tv, const int32_t *tn, uint32_t n)
{
    return trs_hash64(trs_hash64(0, tv, 3 * (size_t)n * sizeof *tv), tn, 3 * (size_t)n * sizeof *tn);
}

/* Lean builds (no copy of the points' triangulation through the
 * constraints): if a vertex left for the Z pass needs the points'
 * triangulation (a Steiner vertex of a refinement or fill, a crossing of an
 * edge whose ends have no Z yet), make it again as c->ztv / c->ztn: the same
 * vertices in the same order from the same random state give the same
 * triangles in the same slots, so Z is what the copy gave. */
static int zpoints_rebuild(cdt *c)
{
    cdt z;
    int rc, need = 0;
    for (uint32_t v = 1; v < c->nv && !need; v++)
        need = c->vk[v] != VK_DEAD && c->vk[v] != VK_POINT &&
               !(c->zdirect && (c->vk[v] == VK_RING || c->vk[v] == VK_CROSS)) && c->vext[v] != 2;
    if (!need)
        return TRS_OK;
    memset(&z, 0, sizeof z);
    z.ctx = c->ctx;
    z.rng = TIN_RNG_SEED;
    z.xy = c->xy; /* borrowed: only read */
    z.nv = z.capv = c->znv;
    z.pmerge = c->pmerge;
    z.zv2 = c->zv2;
    z.zv3 = c->zv3;
    z.vtri = trs_mallocarray(c->znv, sizeof(int32_t));
    rc = z.vtri ? reserve_tris(&z, c->znt) : TRS_ERR_NOMEM;
    if (!rc)
        rc = insert_points(&z, 0, NULL, NULL);
    if (!rc && (z.nt != c->znt || tri_hash(z.tv, z.tn, z.nt) != c->zhash))
        rc = trs_err(c->ctx, TRS_ERR_INTERNAL, "tin: the points' triangulation made again differs (%u triangles, %u before)",
                     z.nt, c->znt);
    if (!rc) {
        c->ztv = z.tv;
        c->ztn = z.tn;
        z.tv = z.tn = NULL;
    }
    trs_mfree(z.tv);
    trs_mfree(z.tn);
    trs_mfree(z.mark);
    trs_mfree(z.vtri);
    trs_mfree(z.cav);
    trs_mfree(z.bnd);
    return rc;
}

void tin_opts_defaults(trs_tin_opts *o)
{
    o->snap_tolerance = 0.01;
    o->max_edge = 0.0;
    o->min_angle = 0.0;
    o->use_parcel_z = 0;
    o->mix = TRS_MIX_DOMINANT;
}

/* Ring vertices snapped to the first earlier ring vertex within tol:
 * rep[i] = representative index (rep[i] == i for representatives). */
static int snap_ring_vertices(const double *xy, size_t n, double tol, uint32_t *rep)
{
    size_t nb = 16, i;
    uint32_t *head, *next;
    if (!(tol > 0)) {
        for (i = 0; i < n; i++)
            rep[i] = (uint32_t)i;
        return TRS_OK;
    }
    while (nb < 2 * n)
        nb <<= 1;
    head = trs_mallocarray(nb, sizeof(uint32_t));
    next = trs_mallocarray(n ? n : 1, sizeof(uint32_t));
    if (!head || !next) {
        trs_mfree(head);
        trs_mfree(next);
        return TRS_ERR_NOMEM;
    }
    memset(head, 0xFF, nb * sizeof(uint32_t));
#define CELLHASH_(ix, iy) ((size_t)(((uint64_t)(ix) * 0x9E3779B97F4A7C15ull ^ (uint64_t)(iy) * 0xC2B2AE3D27D4EB4Full) >> 20) & (nb - 1))
    for (i = 0; i < n; i++) {
        double x = xy[2 * i], y = xy[2 * i + 1];
        double fx = floor(x / tol), fy = floor(y / tol);
        int64_t ix, iy;
        fx = fx < -4e18 ? -4e18 : (fx > 4e18 ? 4e18 : fx); /* huge / tiny tol: no overflow */
        fy = fy < -4e18 ? -4e18 : (fy > 4e18 ? 4e18 : fy);
        ix = (int64_t)fx;
        iy = (int64_t)fy;
        uint32_t found = UINT32_MAX;
        double best = tol * tol;
        for (int64_t dy = -1; dy <= 1; dy++)
            for (int64_t dx = -1; dx <= 1; dx++) {
                size_t h = CELLHASH_(ix + dx, iy + dy);
                for (uint32_t k = head[h]; k != UINT32_MAX; k = next[k]) {
                    double ex = xy[2 * (size_t)k] - x, ey = xy[2 * (size_t)k + 1] - y;
                    double d2 = ex * ex + ey * ey;
                    if (d2 <= best && (found == UINT32_MAX || d2 < best || k < found)) {
                        best = d2;
                        found = k;
                    }
                }
            }
        if (found != UINT32_MAX) {
            rep[i] = found;
        } else {
            size_t h = CELLHASH_(ix, iy);
            rep[i] = (uint32_t)i;
            next[i] = head[h];
            head[h] = (uint32_t)i;
        }
    }
#undef CELLHASH_
    trs_mfree(head);
    trs_mfree(next);
    return TRS_OK;
}

/* One warning: the parcels whose Z is partly extrapolated, each with the
 * extrapolated area (its triangles outside the data's coverage or where
 * the DEM has no data) in m^2 and % of the parcel, the source named. */
static void warn_extrapolated(trs_ctx *ctx, const tin_input *in, const double *parea)
{
    char buf[1400];
    size_t len = 0, cnt = 0;
    int kind = in->src_kind != TIN_SRC_AUTO ? in->src_kind
               : in->zfunc                ? TIN_SRC_DEM
               : in->ntri_in              ? TIN_SRC_TIN
                                          : TIN_SRC_POINTS;
    const char *what = kind == TIN_SRC_DEM ? "the DEM (nodata or outside it)"
                       : kind == TIN_SRC_TIN ? "the input TIN"
                                             : "the elevation points' coverage";
    buf[0] = 0;
    for (size_t p = 0; p < in->nparcels; p++) {
        double a = parea[2 * p], e = parea[2 * p + 1];
        if (!(e > 0))
            continue;
        if (cnt < 30 && len + 64 < sizeof buf)
            len += (size_t)snprintf(buf + len, sizeof buf - len, "%sfid %lld: %.1f m^2 (%.1f %%)", cnt ? ", " : "",
                                    (long long)(in->fid ? in->fid[p] : (int64_t)p), e,
                                    a > 0 ? 100.0 * e / a : 100.0);
        cnt++;
    }
    if (cnt)
        trs_warn(ctx,
                 "tin: %zu parcel(s) lie partly outside %s; Z there is extrapolated smoothly from the "
                 "nearest data (harmonic fill); extrapolated area: %s%s",
                 cnt, what, buf, cnt > 30 ? ", ..." : "");
}

/* Parcel segments inserted so far, by their end vertices (unordered):
 * open addressing, key 0 = empty. */
typedef struct seg_map {
    uint64_t *key;
    size_t *off, *len, cap;
} seg_map;

static int seg_map_init(seg_map *m, size_t n)
{
    size_t cap = 16;
    while (cap < 2 * n + 16)
        cap *= 2;
    m->cap = cap;
    m->key = trs_calloc(cap, sizeof(uint64_t));
    m->off = trs_mallocarray(cap, sizeof(size_t));
    m->len = trs_mallocarray(cap, sizeof(size_t));
    return m->key && m->off && m->len ? TRS_OK : TRS_ERR_NOMEM;
}

static void seg_map_free(seg_map *m)
{
    trs_mfree(m->key);
    trs_mfree(m->off);
    trs_mfree(m->len);
}

static uint64_t seg_key(int32_t a, int32_t b)
{
    uint64_t lo = (uint64_t)(uint32_t)TRS_MIN(a, b), hi = (uint64_t)(uint32_t)TRS_MAX(a, b);
    return lo << 32 | hi; /* never 0: vertex 0 is the infinite vertex */
}

/* the slot of segment (a, b): its entry, or the empty slot for it */
static size_t seg_map_slot(const seg_map *m, int32_t a, int32_t b)
{
    uint64_t k = seg_key(a, b);
    size_t i = (size_t)((k * 0x9E3779B97F4A7C15ull) >> 20) & (m->cap - 1);
    while (m->key[i] && m->key[i] != k)
        i = (i + 1) & (m->cap - 1);
    return i;
}

static void seg_map_put(seg_map *m, size_t slot, int32_t a, int32_t b, size_t off, size_t len)
{
    m->key[slot] = seg_key(a, b);
    m->off[slot] = off;
    m->len[slot] = len;
}

/* Mark ring r on the chain v[0..n) of a segment inserted before; a piece
 * split since (by a crossing) is inserted again, piece by piece. */
static int mark_chain(cdt *c, const int32_t *v, size_t n, int32_t r)
{
    int rc;
    for (size_t k = 0; k + 1 < n; k++) {
        int32_t t, u = v[k], w = v[k + 1];
        int i;
        if (find_edge(c, u, w, &t, &i) && c->tc[3 * (size_t)t + i] >= 0)
            rc = mark_edge(c, t, i, r);
        else
            rc = insert_segment(c, u, w, r);
        if (rc)
            return rc;
    }
    return TRS_OK;
}

static int cmp_pair(const void *a, const void *b)
{
    const int32_t *x = a, *y = b;
    if (x[0] != y[0])
        return (x[0] > y[0]) - (x[0] < y[0]);
    return (x[1] > y[1]) - (x[1] < y[1]);
}

/* ---- tin_build, phase by phase ------------------------------------------------
 * One struct carries what the phases hand each other; each phase frees what
 * no later phase reads (the build's peak memory is the constraint phase's
 * mesh plus what is alive beside it). */

typedef struct bld {
    trs_ctx *ctx;
    const tin_input *in;
    trs_tin_opts opts;
    trs_progress *prog;
    cdt c;
    size_t nrv;          /* ring vertices */
    size_t np;           /* elevation points (finite, all sources) */
    size_t nst_est;      /* expected crossing vertices (reserve) */
    double t0, tp;       /* CPU seconds at the start, at the constraints' start */
    double ext_scale;    /* largest |x|, |y| of the points (refinement's shortest segment) */
    int lean;            /* no copy of the points' triangulation (points_for_z) */
    /* gather_points .. load_points */
    double *pts;         /* the gathered copy, or NULL (src = in->pts) */
    const double *src;
    uint32_t *order;     /* Hilbert order of src */
    int32_t *tcg, *ginv, *vdup; /* input-TIN corners -> gathered points -> vertices */
    /* ring_vertices .. cut_chords */
    uint32_t *rep;       /* ring vertex -> the earlier one it snaps to */
    int32_t *rvert;      /* ring vertex -> mesh vertex */
    seg_map sm;
    /* z_pass .. mark_extrapolated */
    zgrid zg;
    int have_zg;
    int32_t flood_seed;  /* a ghost triangle (tag_regions starts there) */
    uint8_t *textr;      /* per triangle: 1 = outside the data */
    /* tags, mesh, warnings */
    tagger tg;
    int32_t *vmap;       /* vertex -> mesh vertex, -1 none */
    double *parea;       /* per parcel: area, extrapolated area (m^2) */
    tin_mesh *m;
} bld;

static void bld_free(bld *b)
{
    tin_mesh_destroy(b->m);
    trs_mfree(b->pts);
    trs_mfree(b->order);
    trs_mfree(b->tcg);
    trs_mfree(b->ginv);
    trs_mfree(b->vdup);
    trs_mfree(b->rep);
    trs_mfree(b->rvert);
    trs_mfree(b->textr);
    trs_mfree(b->vmap);
    trs_mfree(b->parea);
    tagger_free(&b->tg);
    zgrid_free(&b->zg);
    seg_map_free(&b->sm);
    cdt_free(&b->c);
}

static int finite3(const double *p)
{
    return isfinite(p[0]) && isfinite(p[1]) && isfinite(p[2]);
}

/* The elevation points: in->pts, or a copy when there is more than one
 * source (input-TIN corners, parcel Z) or a non-finite value; then their
 * Hilbert order. */
static int gather_points(bld *b)
{
    const tin_input *in = b->in;
    size_t i, np = in->npts + 3 * in->ntri_in;
    int direct;
    if (b->opts.use_parcel_z && in->ring_z)
        for (i = 0; i < b->nrv; i++)
            np += isfinite(in->ring_z[i]) ? 1 : 0;
    direct = np == in->npts;
    for (i = 0; direct && i < in->npts; i++)
        direct = finite3(in->pts + 3 * i);
    b->order = trs_mallocarray(np ? np : 1, sizeof(uint32_t));
    if (!b->order)
        return TRS_ERR_NOMEM;
    if (direct) {
        b->src = in->pts;
    } else {
        size_t k = 0;
        double *pts = b->pts = trs_mallocarray(np ? np : 1, 3 * sizeof(double));
        if (!pts)
            return TRS_ERR_NOMEM;
        for (i = 0; i < in->npts; i++)
            if (finite3(in->pts + 3 * i)) {
                memcpy(pts + 3 * k, in->pts + 3 * i, 3 * sizeof(double));
                k++;
            }
        if (in->ntri_in && !(b->tcg = trs_mallocarray(3 * in->ntri_in, sizeof(int32_t))))
            return TRS_ERR_NOMEM;
        for (i = 0; i < 3 * in->ntri_in; i++)
            if (finite3(in->tri_xyz + 3 * i)) {
                memcpy(pts + 3 * k, in->tri_xyz + 3 * i, 3 * sizeof(double));
                b->tcg[i] = (int32_t)k;
                k++;
            } else {
                b->tcg[i] = -1;
            }
        if (b->opts.use_parcel_z && in->ring_z)
            for (i = 0; i < b->nrv; i++)
                if (isfinite(in->ring_z[i])) {
                    pts[3 * k] = in->ring_xy[2 * i];
                    pts[3 * k + 1] = in->ring_xy[2 * i + 1];
                    pts[3 * k + 2] = in->ring_z[i];
                    k++;
                }
        np = k;
        b->src = pts;
    }
    b->np = np;
    if (np < 3)
        return trs_err(b->ctx, TRS_ERR_INPUT, "tin: fewer than three elevation points (%zu)", np);
    return hilbert_order(b->src, np, b->order, trs_ctx_nthreads(b->ctx));
}

/* Reserve the mesh from known counts.  Steiner vertices where boundaries
 * cross terrain edges: a segment of length L crosses about 2.2 L
 * sqrt(density) Delaunay edges of uniform points (measured on the
 * benchmark; shared boundaries count twice in the sum below, once in the
 * mesh): reserving them up front avoids regrowth copies (untouched reserve
 * costs no RSS). */
static int reserve_mesh(bld *b)
{
    const tin_input *in = b->in;
    size_t nst = 0, np = b->np, nrv = b->nrv;
    int rc;
    if (!in->ntri_in && nrv) {
        double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY, len = 0, area;
        for (size_t i = 0; i < np; i += 1 + np / 4096) {
            const double *p = b->src + 3 * i;
            xmin = TRS_MIN(xmin, p[0]), xmax = TRS_MAX(xmax, p[0]);
            ymin = TRS_MIN(ymin, p[1]), ymax = TRS_MAX(ymax, p[1]);
        }
        for (size_t r = 0; r < in->nrings; r++) {
            size_t o = in->ring_off[r], n = in->ring_off[r + 1] - o;
            for (size_t k = 0; k < n; k++) {
                const double *a = in->ring_xy + 2 * (o + k), *q = in->ring_xy + 2 * (o + (k + 1) % n);
                len += hypot(q[0] - a[0], q[1] - a[1]);
            }
        }
        area = (xmax - xmin) * (ymax - ymin);
        if (area > 0 && isfinite(len)) {
            double e = 1.25 * len * sqrt((double)np / area);
            nst = e < (double)np ? (size_t)e : np;
        }
    }
    b->nst_est = nst;
    if ((rc = reserve_verts(&b->c, 1 + np + nrv + nrv / 8 + nst + 64)))
        return rc;
    return reserve_tris(&b->c, 2 * (np + nrv + nst) + nrv / 4 + 64);
}

/* The points become vertices 1 .. np in Hilbert order (0 is the infinite
 * vertex); the gathered copy and the order go. */
static int load_points(bld *b)
{
    cdt *c = &b->c;
    size_t i, np = b->np;
    new_vertex(c, 0, 0, VK_DEAD); /* the infinite vertex */
    for (i = 0; i < np; i++) {
        const double *p = b->src + 3 * (size_t)b->order[i];
        uint32_t v = new_vertex(c, p[0], p[1], VK_POINT);
        c->zs[v] = p[2];
        b->ext_scale = TRS_MAX(b->ext_scale, TRS_MAX(fabs(p[0]), fabs(p[1])));
    }
    trs_mfree(b->pts);
    b->pts = NULL;
    b->src = NULL;
    if (b->tcg) {
        b->ginv = trs_mallocarray(np, sizeof(int32_t));
        b->vdup = trs_mallocarray((size_t)c->nv, sizeof(int32_t));
        if (!b->ginv || !b->vdup)
            return TRS_ERR_NOMEM;
        for (i = 0; i < np; i++)
            b->ginv[b->order[i]] = (int32_t)(i + 1);
        for (i = 0; i < c->nv; i++)
            b->vdup[i] = -1;
    }
    trs_mfree(b->order);
    b->order = NULL;
    return TRS_OK;
}

/* The data's coverage, then a copy of the points-only triangulation for Z.
 * Coverage: not for an input TIN (its triangles are the terrain), not for a
 * DEM's chosen cells (their triangulation is checked against the DEM cell
 * by cell, and sparse flat land is not a gap).  Points with parcels and no
 * refinement (lean): the copy goes after the ring vertices have their Z
 * (ring_vertices), so the parcel segments (the peak of the build) run
 * without it; crossings take Z from their edge, and if the Z pass has
 * vertices left that need the triangulation, it is made again
 * (zpoints_rebuild, checked against the copy's hash).  Otherwise the copy
 * stays (an input TIN or DEM may need it for any vertex; refinement reads
 * it while it inserts). */
static int points_for_z(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    int rc;
    if (!in->ntri_in && in->src_kind != TIN_SRC_DEM && (rc = cover_mark(c)))
        return rc;
    c->znt = c->nt;
    c->znv = c->nv;
    c->zlast = c->last;
    c->zdirect = !in->zfunc && !in->ntri_in;
    b->lean = c->zdirect && in->nrings && c->zcov && !(b->opts.max_edge > 0) && !(b->opts.min_angle > 0);
    c->ztv = trs_mallocarray(c->nt, 3 * sizeof(int32_t));
    c->ztn = trs_mallocarray(c->nt, 3 * sizeof(int32_t));
    if (!c->ztv || !c->ztn)
        return TRS_ERR_NOMEM;
    trs_hint_huge(c->ztv, (size_t)c->nt * 3 * sizeof(int32_t));
    trs_hint_huge(c->ztn, (size_t)c->nt * 3 * sizeof(int32_t));
    memcpy(c->ztv, c->tv, (size_t)c->nt * 3 * sizeof(int32_t));
    memcpy(c->ztn, c->tn, (size_t)c->nt * 3 * sizeof(int32_t));
    if (b->lean)
        c->zhash = tri_hash(c->ztv, c->ztn, c->znt);
    return TRS_OK;
}

/* The terrain's edges become breaklines (constraints of no parcel) before
 * any parcel vertex goes in: every later vertex lands inside one terrain
 * triangle (or on one terrain edge, which it splits), and a parcel segment
 * crossing a terrain edge gets a Steiner vertex there, so every triangle of
 * the final mesh lies in one triangle of the terrain and the mesh has
 * exactly the terrain's surface: boundaries are draped on it, never cut
 * through it.  Terrain: edges of the coverage (outside it the points'
 * triangles are no surface: the fill decides).  With an input TIN its own
 * edges are the terrain (tin_breaklines), not the points-only
 * triangulation of its corners. */
static int terrain_breaklines(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    c->tc = trs_mallocarray(c->capt, 3 * sizeof(int32_t));
    if (!c->tc)
        return TRS_ERR_NOMEM;
    trs_hint_huge(c->tc, (size_t)c->capt * 3 * sizeof(int32_t));
    memset(c->tc, 0xFF, (size_t)c->nt * 3 * sizeof(int32_t)); /* new triangles set theirs */
    if (!in->ntri_in && (in->nrings || b->opts.max_edge > 0 || b->opts.min_angle > 0)) {
        int32_t s0 = own_add(c, -1, -1);
        if (s0 < 0)
            return TRS_ERR_NOMEM;
        if (c->zcov) { /* coverage classes of the live triangles (tri_uncovered) */
            c->tcov = trs_mallocarray(c->capt, 1);
            if (!c->tcov)
                return TRS_ERR_NOMEM;
            for (uint32_t t = 0; t < c->nt; t++)
                c->tcov[t] = (uint8_t)!c->zcov[t];
        }
        for (size_t k = 0; k < 3 * (size_t)c->nt; k++) {
            size_t t = k / 3;
            int e = (int)(k - 3 * t);
            if (c->tv[3 * t + NXT[e]] && c->tv[3 * t + PRV[e]] &&
                (!c->zcov || c->zcov[t] || c->zcov[c->tn[k] >> 2]))
                c->tc[k] = s0;
        }
    }
    return TRS_OK;
}

/* The input TIN's edges are breaklines (constraints of no parcel), so the
 * mesh keeps the input's surface between its vertices. */
static int tin_breaklines(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    int rc;
    for (size_t t = 0; b->tcg && t < in->ntri_in; t++) {
        for (int k = 0; k < 3; k++) {
            int32_t ga = b->tcg[3 * t + k], gb = b->tcg[3 * t + (k + 1) % 3], va, vb;
            if (ga < 0 || gb < 0)
                continue;
            va = b->ginv[ga];
            vb = b->ginv[gb];
            if (b->vdup[va] >= 0)
                va = b->vdup[va];
            if (b->vdup[vb] >= 0)
                vb = b->vdup[vb];
            if (va == vb)
                continue;
            if ((rc = insert_segment(c, va, vb, -1))) {
                if (rc != TRS_ERR_NOMEM && rc != TRS_ERR_CANCELLED)
                    trs_err_append(b->ctx, " (input TIN triangle %zu)", t);
                return rc;
            }
        }
        if ((t & 4095) == 0 &&
            (rc = trs_progress_report(b->ctx, b->prog, 0.6 + 0.05 * (double)t / (double)in->ntri_in,
                                      "tin: constraints")))
            return rc;
    }
    return TRS_OK;
}

/* The ring vertices: snapped to earlier ones within the tolerance, then
 * inserted (one within TIN_POINT_SNAP of an elevation point becomes it);
 * with the points' triangulation as the terrain they get their Z now
 * (split_crossing reads it).  Lean builds: then the copy of the points'
 * triangulation goes. */
static int ring_vertices(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    size_t nrv = b->nrv;
    int rc;
    b->rep = trs_mallocarray(nrv ? nrv : 1, sizeof(uint32_t));
    b->rvert = trs_mallocarray(nrv ? nrv : 1, sizeof(int32_t));
    if (!b->rep || !b->rvert)
        return TRS_ERR_NOMEM;
    if ((rc = snap_ring_vertices(in->ring_xy, nrv, c->tol, b->rep)))
        return rc;
    c->psnap = TRS_MIN(c->tol, TIN_POINT_SNAP);
    for (size_t i = 0; i < nrv; i++) {
        int32_t dup, v;
        if (b->rep[i] != i) {
            b->rvert[i] = b->rvert[b->rep[i]];
            continue;
        }
        if ((rc = reserve_verts(c, (size_t)c->nv + 1)))
            return rc;
        v = (int32_t)new_vertex(c, in->ring_xy[2 * i], in->ring_xy[2 * i + 1], VK_RING);
        rc = insert_vertex(c, v, &dup, 0);
        if (rc == TIN_DEGEN)
            rc = trs_err(b->ctx, TRS_ERR_INTERNAL, "tin: degenerate ring vertex insertion");
        if (rc)
            return rc;
        if (dup >= 0) {
            c->nv--;
            b->rvert[i] = dup;
        } else {
            b->rvert[i] = v;
            if (c->zdirect) {
                int ext = 0;
                c->zs[v] = z_points(c, PXY(c, v), &ext, &c->zlast, &c->rng);
                c->vext[v] = (uint8_t)ext;
            }
        }
    }
    c->psnap = 0;
    if (b->lean) { /* no later phase reads the copy before the Z pass */
        trs_mfree(c->ztv);
        trs_mfree(c->ztn);
        c->ztv = c->ztn = NULL;
    }
    return trs_progress_report(b->ctx, b->prog, 0.65, "tin: constraints");
}

/* The parcel segments, ring by ring.  A segment shared by neighbours (same
 * two end vertices) is inserted once; the neighbour's ring marks the same
 * chain of edges. */
static int parcel_segments(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    int rc;
    {
        /* one owner set per constraint edge marked: reserve for the
         * segments and the expected crossings (no regrowth copies) */
        size_t want = (size_t)c->nown + 2 * b->nrv + 2 * b->nst_est + 64, cap = c->capown, cap2 = c->capown;
        if (grow_arr((void **)&c->own_ring, &cap, want, sizeof(int32_t)) ||
            grow_arr((void **)&c->own_next, &cap2, want, sizeof(int32_t)))
            return TRS_ERR_NOMEM;
        c->capown = (uint32_t)TRS_MIN(cap, cap2);
    }
    if ((rc = seg_map_init(&b->sm, b->nrv)))
        return rc;
    for (size_t r = 0; r < in->nrings; r++) {
        size_t o = in->ring_off[r], n = in->ring_off[r + 1] - o;
        for (size_t k = 0; k < n; k++) {
            int32_t va = b->rvert[o + k], vb = b->rvert[o + (k + 1) % n];
            size_t slot;
            if (va == vb)
                continue;
            slot = seg_map_slot(&b->sm, va, vb);
            if (b->sm.key[slot]) {
                /* inserted before (a shared boundary): mark its chain */
                rc = mark_chain(c, c->chain + b->sm.off[slot], b->sm.len[slot], (int32_t)r);
            } else {
                size_t c0 = c->nchain;
                c->chain_rec = 1;
                rc = chain_push(c, va);
                if (!rc)
                    rc = insert_segment(c, va, vb, (int32_t)r);
                c->chain_rec = 0;
                if (!rc)
                    seg_map_put(&b->sm, slot, va, vb, c0, c->nchain - c0);
            }
            if (rc) {
                if (rc != TRS_ERR_NOMEM && rc != TRS_ERR_CANCELLED)
                    trs_err_append(b->ctx, " (parcel fid %lld)",
                                   (long long)(in->fid ? in->fid[in->ring_parcel[r]] : (int64_t)in->ring_parcel[r]));
                return rc;
            }
        }
        if ((r & 255) == 0 &&
            (rc = trs_progress_report(b->ctx, b->prog, 0.65 + 0.2 * (double)r / (double)in->nrings,
                                      "tin: constraints")))
            return rc;
    }
    /* the chains and their map are not read again */
    seg_map_free(&b->sm);
    memset(&b->sm, 0, sizeof b->sm);
    trs_mfree(c->chain);
    c->chain = NULL;
    c->nchain = c->capchain = 0;
    return TRS_OK;
}

/* Chords dividing parcels (mixed-crop strips): breaklines of no parcel
 * whose ends split the boundary segments they meet. */
static int cut_chords(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    int rc = TRS_OK;
    for (size_t k = 0; k < in->ncuts && !rc; k++) {
        const tin_cut *ct = &in->cuts[k];
        int32_t qa, qb;
        size_t oa = in->ring_off[ct->ring_a], na = in->ring_off[ct->ring_a + 1] - oa;
        size_t ob = in->ring_off[ct->ring_b], nb = in->ring_off[ct->ring_b + 1] - ob;
        rc = cut_end(c, b->rvert[oa + (size_t)ct->seg_a], b->rvert[oa + ((size_t)ct->seg_a + 1) % na], ct->ring_a,
                     ct->a, ct->b, &qa);
        if (!rc)
            rc = cut_end(c, b->rvert[ob + (size_t)ct->seg_b], b->rvert[ob + ((size_t)ct->seg_b + 1) % nb],
                         ct->ring_b, ct->a, ct->b, &qb);
        if (!rc && qa != qb)
            rc = insert_segment(c, qa, qb, -1);
        if (rc && rc != TRS_ERR_NOMEM && rc != TRS_ERR_CANCELLED)
            trs_err_append(b->ctx, " (mixed-crop strips of parcel fid %lld)",
                           (long long)(in->fid ? in->fid[in->ring_parcel[ct->ring_a]]
                                               : (int64_t)in->ring_parcel[ct->ring_a]));
    }
    trs_mfree(b->rep);
    trs_mfree(b->rvert);
    b->rep = NULL;
    b->rvert = NULL;
    return rc;
}

/* Fill vertices outside the data's coverage: a quality refinement (edges <=
 * TIN_FILL_K median edges, angles >= TIN_FILL_MIN_ANGLE) of the uncovered
 * part only, so the extrapolated surface has vertices of its own instead of
 * long thin triangles between far data. */
static int fill_uncovered(bld *b)
{
    cdt *c = &b->c;
    double h, xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    size_t added = 0, budget;
    if (b->in->ntri_in || !c->zcov || !(c->cov_len > 0) || !b->nrv)
        return TRS_OK;
    h = TIN_FILL_K * c->cov_len / TIN_COVER_K;
    /* at least the mean spacing of the points over their extent (clustered
     * data: a tiny median must not make the fill dense) */
    for (uint32_t v = 1; v < c->znv; v++)
        if (c->vk[v] == VK_POINT) {
            xmin = TRS_MIN(xmin, c->xy[2 * v]), xmax = TRS_MAX(xmax, c->xy[2 * v]);
            ymin = TRS_MIN(ymin, c->xy[2 * v + 1]), ymax = TRS_MAX(ymax, c->xy[2 * v + 1]);
        }
    if (xmax > xmin && ymax > ymin)
        h = TRS_MAX(h, sqrt((xmax - xmin) * (ymax - ymin) / (double)b->np));
    budget = (size_t)(TIN_FILL_PER_POINT * (double)b->np + TIN_FILL_EXTRA);
    return refine(c, h, TIN_FILL_MIN_ANGLE, budget, TRS_MAX(b->ext_scale, 1.0) * TIN_REFINE_MIN_SEG, NULL, &added,
                  1);
}

/* The user's refinement (max_edge, min_angle). */
static int refinement(bld *b)
{
    cdt *c = &b->c;
    const trs_tin_opts *o = &b->opts;
    size_t budget, added = 0;
    trs_progress sub;
    int rc;
    if (!(o->max_edge > 0) && !(o->min_angle > 0))
        return TRS_OK;
    if (o->min_angle > 0 && c->nown && c->own_ring[0] < 0 && !b->in->ntri_in) {
        /* Quality refinement cannot keep the terrain's edges: their own
         * small angles would make Ruppert's splitting cascade without end.
         * Release them (edges that are terrain only, set 0) and restore the
         * constrained Delaunay property; every vertex stays on the terrain
         * (its Z is interpolated there), boundaries keep their vertices
         * where they cross terrain edges. */
        c->q2.n = 0;
        c->q2.head = 0;
        for (size_t k = 0; k < 3 * (size_t)c->nt; k++)
            if (c->tc[k] == 0) {
                size_t t = k / 3;
                int e = (int)(k - 3 * t);
                c->tc[k] = -1;
                if ((rc = pq_push(&c->q2, c->tv[3 * t + NXT[e]], c->tv[3 * t + PRV[e]])))
                    return rc;
            }
        if ((rc = lawson(c)))
            return rc;
        /* the coverage's boundary may be flipped away: the classes of the
         * live triangles are no longer kept (point location) */
        trs_mfree(c->tcov);
        c->tcov = NULL;
    }
    budget = (size_t)TIN_REFINE_PER_VERTEX * c->nv + TIN_REFINE_EXTRA;
    if (o->max_edge > 0) {
        /* enough for equilateral triangles of side max_edge over the extent */
        double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY, want;
        for (uint32_t v = 1; v < c->nv; v++) {
            xmin = TRS_MIN(xmin, c->xy[2 * v]), xmax = TRS_MAX(xmax, c->xy[2 * v]);
            ymin = TRS_MIN(ymin, c->xy[2 * v + 1]), ymax = TRS_MAX(ymax, c->xy[2 * v + 1]);
        }
        want = 2.0 * (xmax - xmin) * (ymax - ymin) / (0.433 * o->max_edge * o->max_edge);
        if (want > (double)budget)
            budget = want < (double)TIN_REFINE_MAX ? (size_t)want : (size_t)TIN_REFINE_MAX;
    }
    sub = b->prog ? trs_progress_sub(b->prog, 0.85, 0.9) : (trs_progress){0};
    return refine(c, o->max_edge, o->min_angle, budget, TRS_MAX(b->ext_scale, 1.0) * TIN_REFINE_MIN_SEG,
                  b->prog ? &sub : NULL, &added, 0);
}

/* Z of the vertices that are not elevation points (in parallel), then the
 * feet of elevation points on segments take the point's Z (data) and the
 * smooth Z outside the data (harmonic fill).  Runs after the tags, on the
 * corners alone (tv): the adjacency and the constraints are gone, so a
 * lean build's second points' triangulation (zpoints_rebuild) is not
 * beside them. */
static int z_pass(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    int rc;
    if (in->ntri_in && (rc = zgrid_build(&b->zg, in->tri_xyz, in->ntri_in)))
        return rc;
    b->have_zg = in->ntri_in > 0;
    if (b->lean && (rc = zpoints_rebuild(c)))
        return rc;
    {
        zpass zp = {c, in, b->have_zg ? &b->zg : NULL};
        /* the DEM callback is not known to be thread-safe: one thread */
        int nth = in->zfunc ? 1 : trs_ctx_nthreads(b->ctx);
        if (nth > 1 && c->nv > 2 * TIN_ZPASS_GRAIN)
            trs_par_for(nth, c->nv, TIN_ZPASS_GRAIN, zpass_chunk, &zp);
        else /* the same chunks (bit-identical Z, whatever the thread count) */
            for (size_t b0 = 0; b0 < c->nv; b0 += TIN_ZPASS_GRAIN)
                zpass_chunk(&zp, b0, TRS_MIN(b0 + TIN_ZPASS_GRAIN, (size_t)c->nv), 0);
    }
    for (uint32_t k = 0; k < c->nnear; k++) {
        int32_t q = c->nearz[2 * (size_t)k], pt = c->nearz[2 * (size_t)k + 1];
        if (c->vext[q]) {
            c->zs[q] = c->zs[pt];
            c->vext[q] = 0;
        }
    }
    return harmonic_fill(c);
}

/* Which triangles lie outside the data (for the warning's areas): outside
 * the coverage (whose boundary is constrained, so a triangle is wholly on
 * one side), or where zfunc has no data at the centroid.  Then the points'
 * triangulation and the coverage classes go. */
static int mark_extrapolated(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    uint8_t *textr = b->textr = trs_calloc(c->nt ? c->nt : 1, 1);
    if (!textr)
        return TRS_ERR_NOMEM;
    for (uint32_t t = 0; t < c->nt; t++) {
        const int32_t *tv = &c->tv[3 * (size_t)t];
        if (!tv[0] || !tv[1] || !tv[2] ||
            !(c->vext[tv[0]] | c->vext[tv[1]] | c->vext[tv[2]] | (c->tcov != NULL)))
            continue; /* (without the classes: triangles with an extrapolated corner) */
        if (c->zcov && tri_uncovered(c, (int32_t)t))
            textr[t] = 1;
        else if (in->zfunc) {
            double gx = (c->xy[2 * (size_t)tv[0]] + c->xy[2 * (size_t)tv[1]] + c->xy[2 * (size_t)tv[2]]) / 3.0;
            double gy = (c->xy[2 * (size_t)tv[0] + 1] + c->xy[2 * (size_t)tv[1] + 1] + c->xy[2 * (size_t)tv[2] + 1]) / 3.0;
            textr[t] = !isfinite(in->zfunc(in->zuser, gx, gy));
        } else if (!c->zcov && c->vext[tv[0]] + c->vext[tv[1]] + c->vext[tv[2]] >= 2) {
            textr[t] = 1; /* input TIN: outside its triangles */
        }
    }
    trs_mfree(c->ztv);
    trs_mfree(c->ztn);
    trs_mfree(c->zcov);
    trs_mfree(c->tcov);
    c->ztv = c->ztn = NULL;
    c->zcov = c->tcov = NULL;
    return TRS_OK;
}

/* Tags (tag_regions).  Nothing is inserted from here on: the marks and
 * vertex links go first; after the tags the constraint flags, the owner
 * sets, the adjacency and the flood's scratch (the rest is made from tv). */
static int tags(bld *b)
{
    cdt *c = &b->c;
    int rc;
    b->flood_seed = c->vtri[0];
    trs_mfree(c->mark);
    trs_mfree(c->vtri);
    c->mark = NULL;
    c->vtri = NULL;
    if ((rc = tag_regions(c, b->in->ring_parcel, b->flood_seed, &b->tg)))
        return rc;
    trs_mfree(b->tg.front);
    trs_mfree(b->tg.stk);
    trs_mfree(b->tg.tmp);
    b->tg.front = b->tg.stk = b->tg.tmp = NULL;
    b->tg.capfront = b->tg.capstk = b->tg.captmp = 0;
    trs_mfree(c->tc);
    trs_mfree(c->tn);
    trs_mfree(c->own_ring);
    trs_mfree(c->own_next);
    c->tc = c->tn = c->own_ring = c->own_next = NULL;
    c->nown = c->capown = 0;
    return TRS_OK;
}

/* tag of triangle t: the first parcel covering its region, -1 outside */
static int32_t tri_tag(const tagger *g, uint32_t t)
{
    int32_t r = g->region[t];
    return (r >= 0 && g->cov_len[r]) ? g->pool[g->cov_off[r]] : -1;
}

/* The mesh: live vertices renumbered in order, triangles grouped by tag
 * (counting sort, outside last), and each parcel's area and extrapolated
 * area.  The vertices are copied first and the cdt's vertex arrays freed
 * (the areas are computed from the copies: the same doubles). */
static int make_mesh(bld *b)
{
    cdt *c = &b->c;
    const tin_input *in = b->in;
    size_t np1 = in->nparcels, *cnt, *cur;
    tin_mesh *m = b->m = trs_calloc(1, sizeof *m);
    int32_t *vmap = b->vmap = trs_mallocarray(c->nv, sizeof(int32_t));
    if (!m || !vmap)
        return TRS_ERR_NOMEM;
    m->nparcels = in->nparcels;
    for (uint32_t v = 0; v < c->nv; v++)
        vmap[v] = (v == 0 || c->vk[v] == VK_DEAD) ? -1 : (int32_t)m->nv++;
    for (uint32_t t = 0; t < c->nt; t++)
        if (!is_ghost(c->tv, (int32_t)t))
            m->nt++;
    m->xyz = trs_mallocarray(m->nv ? m->nv : 1, 3 * sizeof(double));
    if (!m->xyz)
        return TRS_ERR_NOMEM;
    trs_hint_huge(m->xyz, m->nv * 3 * sizeof(double));
    for (uint32_t v = 1; v < c->nv; v++) {
        if (vmap[v] >= 0) {
            double *o = m->xyz + 3 * (size_t)vmap[v];
            o[0] = c->xy[2 * v];
            o[1] = c->xy[2 * v + 1];
            o[2] = c->zs[v];
        }
        if (c->vk[v] == VK_POINT)
            m->nv_points++;
    }
    trs_mfree(c->xy);
    trs_mfree(c->zs);
    trs_mfree(c->vk);
    trs_mfree(c->vext);
    c->xy = c->zs = NULL;
    c->vk = c->vext = NULL;
    m->tri = trs_mallocarray(m->nt ? m->nt : 1, 3 * sizeof(int32_t));
    m->tri_parcel = trs_mallocarray(m->nt ? m->nt : 1, sizeof(int32_t));
    m->parcel_tri_start = trs_calloc(in->nparcels + 2, sizeof(size_t));
    b->parea = trs_calloc(in->nparcels ? 2 * in->nparcels : 1, sizeof(double));
    cur = trs_mallocarray(np1 + 1, sizeof(size_t));
    if (!m->tri || !m->tri_parcel || !m->parcel_tri_start || !b->parea || !cur) {
        trs_mfree(cur);
        return TRS_ERR_NOMEM;
    }
    trs_hint_huge(m->tri, m->nt * 3 * sizeof(int32_t));
    trs_hint_huge(m->tri_parcel, m->nt * sizeof(int32_t));
    cnt = m->parcel_tri_start;
    for (uint32_t t = 0; t < c->nt; t++) {
        int32_t tag;
        if (is_ghost(c->tv, (int32_t)t))
            continue;
        tag = tri_tag(&b->tg, t);
        cnt[(tag < 0 ? np1 : (size_t)tag) + 1]++;
    }
    for (size_t p = 0; p <= np1; p++)
        cnt[p + 1] += cnt[p];
    /* cnt[p] is now the start of p; fill using a moving cursor */
    memcpy(cur, cnt, (np1 + 1) * sizeof(size_t));
    for (uint32_t t = 0; t < c->nt; t++) {
        int32_t tag, *o;
        size_t slot;
        if (is_ghost(c->tv, (int32_t)t))
            continue;
        tag = tri_tag(&b->tg, t);
        slot = cur[tag < 0 ? np1 : (size_t)tag]++;
        o = m->tri + 3 * slot;
        o[0] = vmap[c->tv[3 * (size_t)t]];
        o[1] = vmap[c->tv[3 * (size_t)t + 1]];
        o[2] = vmap[c->tv[3 * (size_t)t + 2]];
        m->tri_parcel[slot] = tag;
        if (tag >= 0) {
            const double *a = m->xyz + 3 * (size_t)o[0], *q = m->xyz + 3 * (size_t)o[1], *d = m->xyz + 3 * (size_t)o[2];
            double ar = 0.5 * fabs((q[0] - a[0]) * (d[1] - a[1]) - (q[1] - a[1]) * (d[0] - a[0]));
            b->parea[2 * (size_t)tag] += ar;
            if (b->textr[t])
                b->parea[2 * (size_t)tag + 1] += ar;
        }
    }
    trs_mfree(cur);
    return TRS_OK;
}

/* Warnings: overlapping parcels (the (first, other) fid pairs of regions
 * with more than one cover) and the extrapolated areas. */
static int warn_build(bld *b)
{
    const tin_input *in = b->in;
    const tagger *tg = &b->tg;
    int32_t *pairs = NULL;
    size_t npairs = 0, cappairs = 0;
    for (size_t r = 0; r < tg->nreg; r++) {
        const int32_t *cv = tg->pool + tg->cov_off[r];
        for (uint32_t k = 1; k < tg->cov_len[r]; k++) {
            if (grow_arr((void **)&pairs, &cappairs, 2 * (npairs + 1), sizeof(int32_t))) {
                trs_mfree(pairs);
                return TRS_ERR_NOMEM;
            }
            pairs[2 * npairs] = cv[0];
            pairs[2 * npairs + 1] = cv[k];
            npairs++;
        }
    }
    if (npairs) {
        char buf[1024];
        size_t len = 0, nu = 0;
        qsort(pairs, npairs, 2 * sizeof(int32_t), cmp_pair);
        for (size_t i = 0; i < npairs; i++) {
            if (i && pairs[2 * i] == pairs[2 * i - 2] && pairs[2 * i + 1] == pairs[2 * i - 1])
                continue;
            if (nu < 30 && len + 48 < sizeof buf)
                len += (size_t)snprintf(buf + len, sizeof buf - len, "%s(%lld, %lld)", nu ? ", " : "",
                                        (long long)(in->fid ? in->fid[pairs[2 * i]] : pairs[2 * i]),
                                        (long long)(in->fid ? in->fid[pairs[2 * i + 1]] : pairs[2 * i + 1]));
            nu++;
        }
        trs_warn(b->ctx, "tin: %zu pair(s) of overlapping parcels; each overlap goes to the first "
                         "parcel of the pair (fids): %s%s", nu, buf, nu > 30 ? ", ..." : "");
    }
    trs_mfree(pairs);
    warn_extrapolated(b->ctx, in, b->parea);
    return TRS_OK;
}

int tin_build(trs_ctx *ctx, const tin_input *in, const trs_tin_opts *opts_in, trs_progress *prog,
              tin_mesh **out)
{
    bld bb, *b = &bb;
    cdt *c = &b->c;
    double tr, tz;
    int rc;

    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "tin_build: out is NULL");
    *out = NULL;
    if (!in)
        return trs_err(ctx, TRS_ERR_MISUSE, "tin_build: input is NULL");
    memset(b, 0, sizeof *b);
    b->t0 = cpu_seconds();
    b->ctx = ctx;
    b->in = in;
    b->prog = prog;
    if (opts_in)
        b->opts = *opts_in;
    else
        tin_opts_defaults(&b->opts);
    b->nrv = in->nrings ? in->ring_off[in->nrings] : 0;
    c->ctx = ctx;
    c->rng = TIN_RNG_SEED;
    c->tol = b->opts.snap_tolerance > 0 ? b->opts.snap_tolerance : 0;
    c->pmerge = in->ntri_in ? 0 : c->tol;

    /* points: the elevation's Delaunay triangulation, its coverage */
    if ((rc = gather_points(b)) || (rc = reserve_mesh(b)) || (rc = load_points(b)) ||
        (rc = insert_points(c, 1, prog, b->vdup)) || (rc = points_for_z(b)))
        goto fail;
    /* constraints: terrain, input TIN, parcel rings, strips, the fill */
    b->tp = cpu_seconds();
    if ((rc = terrain_breaklines(b)) || (rc = tin_breaklines(b)) || (rc = ring_vertices(b)) ||
        (rc = parcel_segments(b)) || (rc = cut_chords(b)) || (rc = fill_uncovered(b)))
        goto fail;
    c->seconds[1] = cpu_seconds() - b->tp;
    c->seconds[0] = b->tp - b->t0;
    /* refinement */
    tr = cpu_seconds();
    if ((rc = refinement(b)))
        goto fail;
    if (b->opts.max_edge > 0 || b->opts.min_angle > 0)
        c->seconds[2] = cpu_seconds() - tr;
    /* tags, Z, the mesh, warnings */
    tz = cpu_seconds();
    if ((rc = tags(b)) || (rc = z_pass(b)) || (rc = mark_extrapolated(b)) || (rc = make_mesh(b)) ||
        (rc = warn_build(b)))
        goto fail;
    c->seconds[3] = cpu_seconds() - tz;
    memcpy(b->m->seconds, c->seconds, sizeof b->m->seconds);
    if ((rc = trs_progress_report(ctx, prog, 1.0, "tin")))
        goto fail;
    *out = b->m;
    b->m = NULL;
fail:
    if (rc == TRS_ERR_NOMEM)
        trs_err(ctx, TRS_ERR_NOMEM, "tin: out of memory");
    bld_free(b);
    return rc;
}

void tin_mesh_destroy(tin_mesh *m)
{
    if (!m)
        return;
    trs_mfree(m->xyz);
    trs_mfree(m->tri);
    trs_mfree(m->tri_parcel);
    trs_mfree(m->parcel_tri_start);
    trs_mfree(m);
}
