/* ring.c - is a polygon ring simple?  A sweep-line test for "any
 * intersection" after M. I. Shamos and D. Hoey, "Geometric intersection
 * problems", 17th IEEE FOCS (1976), pp. 208-215 (also de Berg et al.,
 * Computational Geometry, ch. 2): segments are inserted at their left
 * endpoint and removed at their right endpoint (lexicographic (x, y)
 * order, so vertical segments need no special case); each new pair of
 * neighbours in the y-ordered status is tested; the first intersection, if
 * any, is found before the status order can become inconsistent.  The
 * status is a treap (random-priority binary search tree) with parent
 * links, so removal needs no search.  Every decision uses the exact
 * orientation predicate (predicates.h) or exact comparisons.
 *
 * Degenerate cases, all exact: a vertex used twice (found by the sort);
 * a vertex in another segment's interior (found when that vertex's
 * segment is inserted: the orientation against an active segment is 0);
 * two segments leaving one vertex collinearly in the same direction (a
 * fold-back, found by the same comparison or the neighbour test).
 * GPL-2.0-or-later. */
#include "ring.h"
#include "predicates.h"

#include <stdlib.h>
#include <string.h>

#define NIL ((size_t)-1)

/* One segment: its endpoints in sweep order and its treap links (64 bytes:
 * what a comparison reads is one cache line). */
typedef struct seg {
    double l[2], r[2];
    size_t lc, rc, par;
    uint32_t prio, l_is_first; /* l is vertex i (else vertex i+1) */
} seg;

typedef struct sweep {
    const double *xy;
    size_t n;
    seg *g;
    size_t root;
    int hit;
} sweep;

static const double *P(const sweep *s, size_t v)
{
    return s->xy + 2 * v;
}

/* Lexicographic order of two points. */
static int pt_less(const double *a, const double *b)
{
    return a[0] < b[0] || (a[0] == b[0] && a[1] < b[1]);
}

static size_t seg_next(const sweep *s, size_t i)
{
    return i + 1 == s->n ? 0 : i + 1;
}

/* Left and right endpoint (vertex index) of segment i (i -> i+1). */
static size_t seg_l(const sweep *s, size_t i)
{
    return s->g[i].l_is_first ? i : seg_next(s, i);
}

static size_t seg_r(const sweep *s, size_t i)
{
    return s->g[i].l_is_first ? seg_next(s, i) : i;
}

/* pred_orient2d with the axis-parallel cases first: when one of the two
 * products has an exactly zero factor, the sign of the other product is
 * exact (a difference of doubles is zero only when they are equal, and a
 * rounded non-zero product keeps its sign), so no expansion is needed;
 * the comb-shaped and surveyed (axis-aligned) rings that make this check
 * expensive are mostly such cases. */
static double orient(const double *a, const double *b, const double *c)
{
    double ax = a[0] - c[0], by = b[1] - c[1], ay = a[1] - c[1], bx = b[0] - c[0];
    if (ax == 0 || by == 0) {
        double d = ay * bx;
        if (d != 0 || ay == 0 || bx == 0)
            return -d;
    } else if (ay == 0 || bx == 0) {
        double d = ax * by;
        if (d != 0)
            return d;
    }
    return pred_orient2d(a, b, c);
}

static int sgn(double v)
{
    return (v > 0) - (v < 0);
}

/* p, known collinear with segment a-b, lies on the closed segment. */
static int on_seg(const double *a, const double *b, const double *p)
{
    return (a[0] < b[0] ? a[0] <= p[0] && p[0] <= b[0] : b[0] <= p[0] && p[0] <= a[0]) &&
           (a[1] < b[1] ? a[1] <= p[1] && p[1] <= b[1] : b[1] <= p[1] && p[1] <= a[1]);
}

/* u and w, collinear with v and distinct from it, are on the same side of
 * v (the segments v-u and v-w overlap). */
static int same_dir(const double *v, const double *u, const double *w)
{
    if (u[0] != v[0])
        return sgn(u[0] - v[0]) == sgn(w[0] - v[0]);
    return sgn(u[1] - v[1]) == sgn(w[1] - v[1]);
}

/* Do segments i and j (i != j) make the ring not simple? */
static int pair_hit(const sweep *s, size_t i, size_t j)
{
    size_t i2 = seg_next(s, i), j2 = seg_next(s, j);
    const double *a = P(s, i), *b = P(s, i2), *c = P(s, j), *d = P(s, j2);
    int o1, o2, o3, o4;
    if (i2 == j || j2 == i) { /* neighbours: only a fold-back is bad */
        const double *v = i2 == j ? b : a, *u = i2 == j ? a : b, *w = i2 == j ? d : c;
        return orient(u, v, w) == 0 && same_dir(v, u, w);
    }
    o1 = sgn(orient(a, b, c));
    o2 = sgn(orient(a, b, d));
    o3 = sgn(orient(c, d, a));
    o4 = sgn(orient(c, d, b));
    if (o1 * o2 < 0 && o3 * o4 < 0)
        return 1;
    return (o1 == 0 && on_seg(a, b, c)) || (o2 == 0 && on_seg(a, b, d)) || (o3 == 0 && on_seg(c, d, a)) ||
           (o4 == 0 && on_seg(c, d, b));
}

/* Order of segment t (being inserted at its left endpoint p) against the
 * active segment e: > 0 if t is above e just right of p.  Sets s->hit when
 * p lies on e (then the order does not matter). */
static int cmp_insert(sweep *s, size_t t, size_t e)
{
    const seg *ge = &s->g[e];
    const double *p = s->g[t].l;
    double o;
    if (ge->l[0] == p[0] && ge->l[1] == p[1]) { /* both leave p (ring neighbours): by direction */
        o = orient(p, ge->r, s->g[t].r);
        if (o == 0)
            s->hit = 1; /* collinear, both to the right: a fold-back */
        return o > 0 ? 1 : -1;
    }
    /* e is active: left(e) < p < right(e), so o == 0 puts p inside e */
    o = orient(ge->l, ge->r, p);
    if (o == 0)
        s->hit = 1;
    return o > 0 ? 1 : -1;
}

#define LC(x) s->g[x].lc
#define RC(x) s->g[x].rc
#define PAR(x) s->g[x].par
#define PRIO(x) s->g[x].prio

static void rotate_up(sweep *s, size_t x)
{
    size_t p = PAR(x), g = PAR(p);
    if (LC(p) == x) {
        LC(p) = RC(x);
        if (RC(x) != NIL)
            PAR(RC(x)) = p;
        RC(x) = p;
    } else {
        RC(p) = LC(x);
        if (LC(x) != NIL)
            PAR(LC(x)) = p;
        LC(x) = p;
    }
    PAR(p) = x;
    PAR(x) = g;
    if (g == NIL)
        s->root = x;
    else if (LC(g) == p)
        LC(g) = x;
    else
        RC(g) = x;
}

static size_t t_next(const sweep *s, size_t x)
{
    size_t p;
    if (RC(x) != NIL) {
        x = RC(x);
        while (LC(x) != NIL)
            x = LC(x);
        return x;
    }
    p = PAR(x);
    while (p != NIL && RC(p) == x) {
        x = p;
        p = PAR(p);
    }
    return p;
}

static size_t t_prev(const sweep *s, size_t x)
{
    size_t p;
    if (LC(x) != NIL) {
        x = LC(x);
        while (RC(x) != NIL)
            x = RC(x);
        return x;
    }
    p = PAR(x);
    while (p != NIL && LC(p) == x) {
        x = p;
        p = PAR(p);
    }
    return p;
}

/* Insert segment t; test it against its new neighbours. */
static void t_insert(sweep *s, size_t t)
{
    size_t x = s->root, parent = NIL, a, b;
    int c = 0;
    LC(t) = RC(t) = NIL;
    while (x != NIL) {
        parent = x;
        c = cmp_insert(s, t, x);
        if (s->hit)
            return;
        x = c > 0 ? RC(x) : LC(x);
    }
    PAR(t) = parent;
    if (parent == NIL)
        s->root = t;
    else if (c > 0)
        RC(parent) = t;
    else
        LC(parent) = t;
    while (PAR(t) != NIL && PRIO(t) > PRIO(PAR(t)))
        rotate_up(s, t);
    a = t_prev(s, t);
    b = t_next(s, t);
    if ((a != NIL && pair_hit(s, a, t)) || (b != NIL && pair_hit(s, t, b)))
        s->hit = 1;
}

/* Remove segment x; test the neighbours it separated. */
static void t_remove(sweep *s, size_t x)
{
    size_t a = t_prev(s, x), b = t_next(s, x), p;
    while (LC(x) != NIL || RC(x) != NIL) {
        size_t c;
        if (LC(x) == NIL)
            c = RC(x);
        else if (RC(x) == NIL)
            c = LC(x);
        else
            c = PRIO(LC(x)) > PRIO(RC(x)) ? LC(x) : RC(x);
        rotate_up(s, c);
    }
    p = PAR(x);
    if (p == NIL)
        s->root = NIL;
    else if (LC(p) == x)
        LC(p) = NIL;
    else
        RC(p) = NIL;
    if (a != NIL && b != NIL && pair_hit(s, a, b))
        s->hit = 1;
}

/* qsort context: qsort has none, so the vertices are sorted as (x, y, index)
 * records. */
typedef struct vrec {
    double x, y;
    size_t i;
} vrec;

static int cmp_vrec(const void *pa, const void *pb)
{
    const vrec *a = pa, *b = pb;
    if (a->x != b->x)
        return a->x < b->x ? -1 : 1;
    if (a->y != b->y)
        return a->y < b->y ? -1 : 1;
    return (a->i > b->i) - (a->i < b->i);
}

int ring_self_intersects(trs_ctx *ctx, const double *xy, size_t n, trs_progress *prog)
{
    sweep s;
    vrec *ord;
    size_t k;
    int rc = 0;
    if (n < 3)
        return 1;
    memset(&s, 0, sizeof s);
    s.xy = xy;
    s.n = n;
    s.root = NIL;
    ord = trs_mallocarray(n, sizeof *ord);
    s.g = trs_mallocarray(n, sizeof *s.g);
    if (!ord || !s.g) {
        rc = -1;
        goto done;
    }
    for (k = 0; k < n; k++) {
        uint64_t h = (uint64_t)k * 0x9E3779B97F4A7C15ull; /* fixed priorities: same run, same tree */
        const double *a = xy + 2 * k, *b = xy + 2 * (k + 1 == n ? 0 : k + 1);
        seg *g = &s.g[k];
        h ^= h >> 29;
        h *= 0xBF58476D1CE4E5B9ull;
        g->prio = (uint32_t)(h >> 32);
        g->l_is_first = pt_less(a, b);
        memcpy(g->l, g->l_is_first ? a : b, sizeof g->l);
        memcpy(g->r, g->l_is_first ? b : a, sizeof g->r);
        g->lc = g->rc = g->par = NIL;
        ord[k].x = xy[2 * k];
        ord[k].y = xy[2 * k + 1];
        ord[k].i = k;
    }
    qsort(ord, n, sizeof *ord, cmp_vrec);
    for (k = 1; k < n; k++)
        if (ord[k].x == ord[k - 1].x && ord[k].y == ord[k - 1].y) {
            rc = 1; /* a vertex used twice: the ring touches itself there */
            goto done;
        }
    for (k = 0; k < n && !s.hit; k++) {
        size_t v = ord[k].i, sin = v == 0 ? n - 1 : v - 1, sout = v, e[2] = {sin, sout};
        int m;
        if (prog && k % RING_PROGRESS_EVERY == RING_PROGRESS_EVERY - 1 &&
            trs_progress_report(ctx, prog, (double)k / (double)n, "parcels: ring check") != TRS_OK) {
            rc = -2;
            goto done;
        }
        /* first the segments that end at v, then those that start there */
        for (m = 0; m < 2 && !s.hit; m++)
            if (seg_r(&s, e[m]) == v)
                t_remove(&s, e[m]);
        for (m = 0; m < 2 && !s.hit; m++)
            if (seg_l(&s, e[m]) == v)
                t_insert(&s, e[m]);
    }
    rc = s.hit;
done:
    trs_mfree(ord);
    trs_mfree(s.g);
    return rc;
}

double ring_area2(const double *xy, size_t n)
{
    double a = 0, x0, y0;
    size_t i;
    if (n < 3)
        return 0;
    x0 = xy[0];
    y0 = xy[1];
    for (i = 1; i + 1 < n; i++)
        a += (xy[2 * i] - x0) * (xy[2 * i + 3] - y0) - (xy[2 * i + 2] - x0) * (xy[2 * i + 1] - y0);
    return a;
}
