/* fmm.c - geodesic distances on triangle meshes by fast marching.
 *
 * Method: R. Kimmel and J. A. Sethian, "Computing geodesic paths on
 * manifolds", PNAS 95 (1998) 8431-8435.  A vertex C is updated through each
 * incident triangle (A, B, C) from the two values T(A), T(B) by the planar
 * wave front that passes A and B at those times (a quadratic in T(C)); the
 * update is accepted only when the wave's characteristic reaches C from
 * inside the triangle (causality), else C gets the edge updates
 * T(A) + |AC|, T(B) + |BC| (Dijkstra-like).  An obtuse angle at C breaks
 * that causality argument, so it is split: the neighbouring triangles are
 * unfolded into the plane of (A, B, C) across the edge opposite C until a
 * vertex D lands inside the section of directions that make acute angles
 * with both CA and CB; C is then updated through the two virtual acute
 * triangles (A, D, C) and (D, B, C).
 *
 * Local solver.  The planar front above is available (FMM_SOLVER_PLANAR)
 * but the default is a point-source front (the update used by Novotni and
 * Klein, "Computing geodesic distances on triangular meshes", WSCG 2002):
 * the virtual source S is where the circles |S - A| = T(A), |S - B| = T(B)
 * meet beyond AB, T(C) = |S - C| when the ray S -> C crosses AB, with the
 * same edge-update fallback.  It is exact on developable surfaces and the
 * tests measured it 6x (10k sphere: 1.5e-3 vs 9.6e-3) to over 1000x (plane,
 * cone, steep folds) more accurate than the planar front.
 *
 * Stencils.  For each vertex C: one per incident triangle (A, B, C), or
 * two virtual ones when the angle at C is obtuse and unfolding succeeds;
 * with FMM_MESH_WIDE also the two through the vertex across AB when it
 * unfolds inside the angle ACB (wider baselines: more accurate on the
 * stretched triangles of steep terrain).  They are computed once in
 * fmm_mesh_create (in parallel parts, staged at 48 bytes each) and stored
 * as 32-byte update entries grouped by the vertex X whose freezing
 * triggers them (a counting sort, run in parallel over vertex ranges), so
 * a run reads them sequentially; the next heap top's entries are
 * prefetched.  Memory per vertex: see fmm.h.  The mesh is then read-only and shared by the worker
 * threads; each worker owns a binary heap with decrease-key (position
 * index) allocated once per fmm_distances call.
 *
 * fmm_subdivide refines a mesh linearly (same polyhedral surface): fast
 * marching on it converges to the exact polyhedral geodesics of the input
 * (used by `terrascene geodesic`).
 *
 * GPL-2.0-or-later. */
#include "fmm.h"

#include <math.h>
#include <stdatomic.h>
#include <string.h>

/** Most triangles unfolded to split one obtuse angle (K&S bound it by the
 *  mesh's smallest angle; 16 covers angles up to about 175 degrees). */
#define FMM_MAX_UNFOLD 16
/** An angle whose cosine is below this is treated as obtuse and split. */
#define FMM_OBTUSE_COS (-1e-9)
/** Triangles with sin(angle) below this at a corner give edge updates only. */
#define FMM_MIN_SIN 1e-10
/** Slack (relative) in the causality test of the two-point update. */
#define FMM_CAUSAL_EPS 1e-6
/** Relative slack when two distance circles just miss each other. */
#define FMM_CIRCLE_EPS 1e-9
/** Sources per parallel chunk. */
#define FMM_GRAIN 1

/* One update stencil of vertex c: known A at angle 0 and distance b, known
 * B at angle theta (cos c_, sin s_) and distance a, in the plane of C. */
typedef struct fmm_stencil {
    int32_t c, va, vb;
    int two;          /* 1: two-point update possible (non-degenerate) */
    double a, b;      /* |CB|, |CA| */
    double cs, sn;    /* cos, sin of the angle ACB */
    double il2;       /* 1 / |AB|^2 */
} fmm_stencil;

/** Precision of the stored update geometry.  double: distances exact to
 *  rounding (test_fmm's plane-wave test needs 1e-12).  float would
 *  nearly halve the entries but was measured to give 1e-7 relative
 *  errors there (the test fails): keep double. */
#ifndef FMM_REAL
#define FMM_REAL double
#endif
typedef FMM_REAL fmm_real;

/* A stencil as stored between generation and grouping (48 bytes): vb is
 * ~vb (negative) when the two-point update is not possible. */
typedef struct fmm_sten {
    int32_t c, va, vb, pad;
    fmm_real b, a;    /* |CA|, |CB| */
    fmm_real cs, sn;  /* cos, sin of the angle ACB */
} fmm_sten;

/* What a freezing vertex X needs to update C through one stencil, in the
 * frame with C at the origin and X on the +x axis (a stencil gives one
 * entry to each of its two known vertices; swapping them mirrors the
 * frame, which keeps every length and angle): 32 bytes.  Read
 * sequentially.  o is ~o (negative) when the two-point update is not
 * possible (edge updates only).  |CO| is not stored: the edge update
 * T(O) + |CO| was made by O's own entry when O froze, and the two-point
 * solvers recompute what they need (1 / |XO|^2: one division). */
typedef struct fmm_upd {
    int32_t c, o;     /* the vertex updated, the other known vertex */
    fmm_real b;       /* |CX| */
    fmm_real ox, oy;  /* O in that frame: |CO| (cos, sin) of the angle XCO, oy > 0 */
} fmm_upd;

struct fmm_mesh {
    size_t nv, nt;
    size_t ns;             /* stencils */
    size_t *upd_off;       /* nv+1: stencils to revisit when vertex X freezes */
    fmm_upd *upd;          /* update entries, grouped by X */
    size_t obtuse, unfolded; /* obtuse corners, and those split by unfolding */
    size_t peak;           /* bytes held at the peak of fmm_mesh_create */
    int planar;            /* local solver: 1 planar front (K&S), 0 point source */
    double *xyz;           /* vertex coordinates relative to their centroid */
};

/* ---- mesh preparation -------------------------------------------------- */

static double dist3(const double *p, const double *q)
{
    double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
    return sqrt(dx * dx + dy * dy + dz * dz);
}

static void stencil_set(fmm_stencil *s, int32_t c, int32_t va, int32_t vb, double b, double a,
                        double cs, int virt)
{
    (void)virt; /* 1: (A, B, C) is not a mesh triangle (unfolded vertex) */
    s->c = c;
    s->va = va;
    s->vb = vb;
    s->a = a;
    s->b = b;
    if (cs > 1)
        cs = 1;
    if (cs < -1)
        cs = -1;
    s->cs = cs;
    s->sn = sqrt(1 - cs * cs);
    s->two = (s->sn > FMM_MIN_SIN && a > 0 && b > 0 && isfinite(a) && isfinite(b));
    {
        double dx = a * cs - b, dy = a * s->sn;
        double l2 = dx * dx + dy * dy;
        s->il2 = l2 > 0 ? 1 / l2 : 0;
        if (!(l2 > 0))
            s->two = 0;
    }
}

/* The triangle other than @p not sharing edge (p, q), or -1. */
static long tri_across(const size_t *vt_off, const int32_t *vt_idx, const int32_t *tri,
                       int32_t p, int32_t q, long not)
{
    size_t k;
    for (k = vt_off[p]; k < vt_off[p + 1]; k++) {
        int32_t t = vt_idx[k];
        const int32_t *v = tri + 3 * (size_t)t;
        if (t == not)
            continue;
        if (v[0] == q || v[1] == q || v[2] == q)
            return t;
    }
    return -1;
}

/* The triangle across edge (vp, vq) from triangle cur, with the edge laid
 * out in 2D at P, Q: sets *t2, its third vertex *vr, the unit edge direction
 * e, and the foot x along PQ and height h >= 0 of vr's unfolded position.
 * Returns 1 on success, 0 at a boundary or a degenerate edge. */
static int across_edge(const double *xyz, const int32_t *tri, const size_t *vt_off,
                       const int32_t *vt_idx, long cur, int32_t vp, int32_t vq, const double *P,
                       const double *Q, long *t2, int32_t *vr, double *e, double *x, double *h)
{
    const int32_t *v;
    double d, lp, lq;
    *t2 = tri_across(vt_off, vt_idx, tri, vp, vq, cur);
    if (*t2 < 0)
        return 0;
    v = tri + 3 * (size_t)*t2;
    *vr = v[0] != vp && v[0] != vq ? v[0] : v[1] != vp && v[1] != vq ? v[1] : v[2];
    if (*vr == vp || *vr == vq)
        return 0;
    e[0] = Q[0] - P[0];
    e[1] = Q[1] - P[1];
    d = sqrt(e[0] * e[0] + e[1] * e[1]);
    if (!(d > 0))
        return 0;
    e[0] /= d;
    e[1] /= d;
    lp = dist3(xyz + 3 * (size_t)*vr, xyz + 3 * (size_t)vp);
    lq = dist3(xyz + 3 * (size_t)*vr, xyz + 3 * (size_t)vq);
    *x = (lp * lp - lq * lq + d * d) / (2 * d);
    *h = sqrt(TRS_MAX(0.0, lp * lp - *x * *x));
    return 1;
}

/* Unfold across the edge opposite the obtuse corner @p ci of triangle t.
 * On success sets *vd and its unfolded 2D position (C at the origin, A on
 * +x, B in the upper half plane) and returns 1. */
static int unfold(const double *xyz, const int32_t *tri, const size_t *vt_off,
                  const int32_t *vt_idx, long t, int32_t vc, int32_t va, int32_t vb, double b,
                  double a, double cs, int32_t *vd, double *dpos)
{
    double sn = sqrt(TRS_MAX(0.0, 1 - cs * cs));
    double A[2] = {b, 0}, B[2] = {a * cs, a * sn};
    double P[2], Q[2], prev[2] = {0, 0};
    int32_t vp = va, vq = vb;
    long cur = t;
    int k;
    /* the acute section: directions within 90 degrees of both CA and CB */
    double ua[2] = {1, 0}, ub[2] = {cs, sn};
    (void)vc;
    P[0] = A[0], P[1] = A[1];
    Q[0] = B[0], Q[1] = B[1];
    for (k = 0; k < FMM_MAX_UNFOLD; k++) {
        long t2;
        int32_t vr;
        double e[2], x, h, nrm[2], R[2], side, da, db, rl;
        if (!across_edge(xyz, tri, vt_off, vt_idx, cur, vp, vq, P, Q, &t2, &vr, e, &x, &h))
            return 0;
        nrm[0] = -e[1];
        nrm[1] = e[0];
        side = (prev[0] - P[0]) * nrm[0] + (prev[1] - P[1]) * nrm[1];
        if (side > 0)
            h = -h;
        R[0] = P[0] + x * e[0] + h * nrm[0];
        R[1] = P[1] + x * e[1] + h * nrm[1];
        rl = sqrt(R[0] * R[0] + R[1] * R[1]);
        if (!(rl > 0))
            return 0;
        da = (R[0] * ua[0] + R[1] * ua[1]) / rl; /* cos angle to CA */
        db = (R[0] * ub[0] + R[1] * ub[1]) / rl; /* cos angle to CB */
        if (da > 1e-9 && db > 1e-9 && R[1] > 0) {
            *vd = vr;
            dpos[0] = R[0];
            dpos[1] = R[1];
            return 1;
        }
        /* which side of the section R fell on: cross(A-dir, R) tells */
        if (db <= 1e-9 && R[0] * ub[1] - R[1] * ub[0] > 0) {
            /* R is on the A side (below the section): go on across (R, Q) */
            prev[0] = P[0], prev[1] = P[1];
            P[0] = R[0], P[1] = R[1];
            vp = vr;
        } else {
            /* R is on the B side: go on across (P, R) */
            prev[0] = Q[0], prev[1] = Q[1];
            Q[0] = R[0], Q[1] = R[1];
            vq = vr;
        }
        cur = t2;
    }
    return 0;
}

/* The vertex across edge AB of triangle t, unfolded into the plane of
 * (A, B, C) (C at the origin, A on +x, B above); 1 on success. */
static int unfold_once(const double *xyz, const int32_t *tri, const size_t *vt_off,
                       const int32_t *vt_idx, long t, int32_t va, int32_t vb, double b, double a,
                       double cs, int32_t *vd, double *dpos)
{
    double sn = sqrt(TRS_MAX(0.0, 1 - cs * cs));
    double P[2] = {b, 0}, Q[2] = {a * cs, a * sn}, e[2], x, h;
    long t2;
    int32_t vr;
    if (!across_edge(xyz, tri, vt_off, vt_idx, t, va, vb, P, Q, &t2, &vr, e, &x, &h))
        return 0;
    /* normal (-e1, e0) points to C's side (C = origin): go the other way */
    dpos[0] = P[0] + x * e[0] + h * e[1];
    dpos[1] = P[1] + x * e[1] - h * e[0];
    *vd = vr;
    return 1;
}

/* The stencils of triangle t's three corners into st (at most 9);
 * returns how many. */
static size_t tri_stencils(const double *loc, const int32_t *tri, const size_t *vt_off,
                           const int32_t *vt_idx, size_t t, int wide, fmm_stencil *st,
                           size_t *nob, size_t *nun)
{
    size_t n = 0;
    const int32_t *v = tri + 3 * t;
    int k;
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
        return 0;
    for (k = 0; k < 3; k++) {
        int32_t vc = v[k], va = v[(k + 1) % 3], vb = v[(k + 2) % 3];
        const double *pc = loc + 3 * (size_t)vc, *pa = loc + 3 * (size_t)va,
                     *pb = loc + 3 * (size_t)vb;
        double b = dist3(pc, pa), a = dist3(pc, pb), cs;
        double ca[3] = {pa[0] - pc[0], pa[1] - pc[1], pa[2] - pc[2]};
        double cb[3] = {pb[0] - pc[0], pb[1] - pc[1], pb[2] - pc[2]};
        cs = (a > 0 && b > 0) ? (ca[0] * cb[0] + ca[1] * cb[1] + ca[2] * cb[2]) / (a * b) : 1;
        if (cs < FMM_OBTUSE_COS && a > 0 && b > 0) {
            int32_t vd;
            double dp[2];
            (*nob)++;
            if (unfold(loc, tri, vt_off, vt_idx, (long)t, vc, va, vb, b, a, cs, &vd, dp)) {
                double dl = sqrt(dp[0] * dp[0] + dp[1] * dp[1]);
                double sn = sqrt(TRS_MAX(0.0, 1 - cs * cs));
                double c1 = dp[0] / dl;                       /* angle A C D */
                double c2 = (dp[0] * cs + dp[1] * sn) / dl;   /* angle D C B */
                stencil_set(&st[n++], vc, va, vd, b, dl, c1, 1);
                stencil_set(&st[n++], vc, vd, vb, dl, a, c2, 1);
                (*nun)++;
                continue;
            }
        }
        stencil_set(&st[n++], vc, va, vb, b, a, cs, 0);
        if (cs < FMM_OBTUSE_COS) {
            st[n - 1].two = 0; /* not causal: edge updates only */
        } else if (wide && a > 0 && b > 0) {
            /* wider stencils through the vertex across AB when it
             * unfolds inside the angle ACB */
            int32_t vd;
            double dp[2], sn = sqrt(TRS_MAX(0.0, 1 - cs * cs));
            if (unfold_once(loc, tri, vt_off, vt_idx, (long)t, va, vb, b, a, cs, &vd, dp)) {
                double dl = sqrt(dp[0] * dp[0] + dp[1] * dp[1]);
                double cra = dp[1] * b;                      /* cross(A, D) */
                double crb = dp[0] * a * sn - dp[1] * a * cs; /* cross(D, B) */
                if (dl > 0 && cra > 1e-9 * dl * b && crb > 1e-9 * dl * a) {
                    stencil_set(&st[n++], vc, va, vd, b, dl, dp[0] / dl, 1);
                    stencil_set(&st[n++], vc, vd, vb, dl, a,
                                (dp[0] * cs + dp[1] * sn) / dl, 1);
                }
            }
        }
    }
    return n;
}

typedef struct gen_job {
    const double *loc;
    const int32_t *tri;
    const size_t *vt_off;
    const int32_t *vt_idx;
    size_t nt, nparts;
    int wide;
    fmm_sten *st; /* 9 slots per triangle; part p writes from 9 * its first */
    size_t *cnt, *nob, *nun;
} gen_job;

static void gen_parts(void *user, size_t b, size_t e, int worker)
{
    gen_job *j = user;
    size_t p, t;
    (void)worker;
    for (p = b; p < e; p++) {
        size_t t0 = p * j->nt / j->nparts, t1 = (p + 1) * j->nt / j->nparts, n = 0;
        fmm_sten *out = j->st + 9 * t0;
        j->nob[p] = j->nun[p] = 0;
        for (t = t0; t < t1; t++) {
            fmm_stencil tmp[9];
            size_t q, nq = tri_stencils(j->loc, j->tri, j->vt_off, j->vt_idx, t, j->wide, tmp,
                                        &j->nob[p], &j->nun[p]);
            for (q = 0; q < nq; q++, n++) {
                const fmm_stencil *a = &tmp[q];
                fmm_sten *o = &out[n];
                o->c = a->c;
                o->va = a->va;
                o->vb = a->two ? a->vb : ~a->vb;
                o->pad = 0;
                o->b = (fmm_real)a->b;
                o->a = (fmm_real)a->a;
                o->cs = (fmm_real)a->cs;
                o->sn = (fmm_real)a->sn;
            }
        }
        j->cnt[p] = n;
    }
}

/* Counting sort of the stencils' update entries by known vertex, one
 * vertex range per call: pass 0 counts into off[x + 1], pass 1 writes
 * from fill[x]. */
typedef struct group_job {
    const fmm_sten *st;
    const size_t *cnt;
    size_t nt, nparts, nv, nranges;
    size_t *off, *fill;
    fmm_upd *upd;
    int pass;
} group_job;

static void group_ranges(void *user, size_t b, size_t e, int worker)
{
    group_job *j = user;
    size_t r, p, i;
    (void)worker;
    for (r = b; r < e; r++) {
        int32_t x0 = (int32_t)(r * j->nv / j->nranges), x1 = (int32_t)((r + 1) * j->nv / j->nranges);
        for (p = 0; p < j->nparts; p++) {
            const fmm_sten *ps = j->st + 9 * (p * j->nt / j->nparts);
            for (i = 0; i < j->cnt[p]; i++) {
                const fmm_sten *q = &ps[i];
                int two = q->vb >= 0;
                int32_t va = q->va, vb = two ? q->vb : ~q->vb;
                int ina = va >= x0 && va < x1, inb = vb >= x0 && vb < x1;
                if (j->pass == 0) {
                    if (ina)
                        j->off[va + 1]++;
                    if (inb)
                        j->off[vb + 1]++;
                    continue;
                }
                if (ina) {
                    fmm_upd *u = &j->upd[j->fill[va]++];
                    u->c = q->c;
                    u->o = two ? vb : ~vb;
                    u->b = q->b;
                    u->ox = q->a * q->cs;
                    u->oy = q->a * q->sn;
                }
                if (inb) {
                    fmm_upd *u = &j->upd[j->fill[vb]++];
                    u->c = q->c;
                    u->o = two ? va : ~va;
                    u->b = q->a;
                    u->ox = q->b * q->cs;
                    u->oy = q->b * q->sn;
                }
            }
        }
    }
}

void fmm_mesh_destroy(fmm_mesh *m)
{
    if (!m)
        return;
    trs_mfree(m->upd_off);
    trs_mfree(m->upd);
    trs_mfree(m->xyz);
    trs_mfree(m);
}

size_t fmm_mesh_vertices(const fmm_mesh *m) { return m ? m->nv : 0; }

const double *fmm_mesh_xyz(const fmm_mesh *m) { return m ? m->xyz : NULL; }

void fmm_mesh_set_solver(fmm_mesh *m, int solver)
{
    if (m)
        m->planar = solver == FMM_SOLVER_PLANAR;
}

size_t fmm_mesh_bytes(const fmm_mesh *m, size_t *peak)
{
    if (peak)
        *peak = m ? m->peak : 0;
    if (!m)
        return 0;
    return sizeof *m + (m->nv + 1) * sizeof *m->upd_off + (2 * m->ns + 1) * sizeof *m->upd +
           3 * m->nv * sizeof *m->xyz;
}

void fmm_mesh_stats(const fmm_mesh *m, size_t *obtuse, size_t *unfolded)
{
    if (obtuse)
        *obtuse = m ? m->obtuse : 0;
    if (unfolded)
        *unfolded = m ? m->unfolded : 0;
}

int fmm_mesh_create(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                    fmm_mesh **out)
{
    return fmm_mesh_create_ex(ctx, nv, xyz, nt, tri, 0, out);
}

int fmm_mesh_create_ex(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                       unsigned flags, fmm_mesh **out)
{
    fmm_mesh *m = NULL;
    size_t *vt_off = NULL, *fill = NULL;
    int32_t *vt_idx = NULL;
    double *loc = NULL;
    fmm_sten *st = NULL;
    size_t *pcnt = NULL, nparts = 1, p;
    size_t i, t, cap, ns;
    double cen[3] = {0, 0, 0};
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "geodesic mesh: out is NULL");
    *out = NULL;
    if ((nv && !xyz) || (nt && !tri))
        return trs_err(ctx, TRS_ERR_MISUSE, "geodesic mesh: NULL array");
    if (nv > (size_t)INT32_MAX || nt > (size_t)INT32_MAX / 3)
        return trs_err(ctx, TRS_ERR_INPUT, "geodesic mesh: mesh too large");
    for (t = 0; t < 3 * nt; t++)
        if (tri[t] < 0 || (size_t)tri[t] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT,
                           "geodesic mesh: triangle %zu: vertex index %ld out of range", t / 3,
                           (long)tri[t]);
    /* coordinates relative to the centroid: UTM-scale inputs lose nothing
     * in the differences below */
    for (i = 0; i < nv; i++) {
        if (!isfinite(xyz[3 * i]) || !isfinite(xyz[3 * i + 1]) || !isfinite(xyz[3 * i + 2]))
            return trs_err(ctx, TRS_ERR_INPUT, "geodesic mesh: vertex %zu: non-finite coordinate",
                           i);
        cen[0] += xyz[3 * i];
        cen[1] += xyz[3 * i + 1];
        cen[2] += xyz[3 * i + 2];
    }
    if (nv) {
        cen[0] /= (double)nv;
        cen[1] /= (double)nv;
        cen[2] /= (double)nv;
    }
    m = trs_calloc(1, sizeof *m);
    loc = trs_mallocarray(3 * nv, sizeof *loc);
    vt_off = trs_calloc(nv + 1, sizeof *vt_off);
    vt_idx = trs_mallocarray(3 * nt, sizeof *vt_idx);
    fill = trs_mallocarray(nv + 1, sizeof *fill);
    if (!m || !loc || !vt_off || !vt_idx || !fill)
        goto nomem;
    m->nv = nv;
    m->nt = nt;
    for (i = 0; i < nv; i++) {
        loc[3 * i] = xyz[3 * i] - cen[0];
        loc[3 * i + 1] = xyz[3 * i + 1] - cen[1];
        loc[3 * i + 2] = xyz[3 * i + 2] - cen[2];
    }
    /* vertex -> triangles (CSR) */
    for (t = 0; t < nt; t++) {
        const int32_t *v = tri + 3 * t;
        if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
            continue;
        vt_off[v[0] + 1]++, vt_off[v[1] + 1]++, vt_off[v[2] + 1]++;
    }
    for (i = 0; i < nv; i++)
        vt_off[i + 1] += vt_off[i];
    memcpy(fill, vt_off, (nv + 1) * sizeof *fill);
    for (t = 0; t < nt; t++) {
        const int32_t *v = tri + 3 * t;
        if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
            continue;
        vt_idx[fill[v[0]]++] = (int32_t)t;
        vt_idx[fill[v[1]]++] = (int32_t)t;
        vt_idx[fill[v[2]]++] = (int32_t)t;
    }
    /* stencils: at most 3 per triangle corner, built in parallel parts
     * (part p writes contiguously from slot 9 * its first triangle; the
     * pages of unused slots are never touched) */
    cap = 9 * nt;
    nparts = TRS_MIN((size_t)4 * (size_t)trs_ctx_nthreads(ctx), nt ? nt : 1);
    st = trs_mallocarray(cap ? cap : 1, sizeof *st);
    pcnt = trs_calloc(3 * nparts, sizeof *pcnt);
    if (!st || !pcnt)
        goto nomem;
    trs_hint_huge(st, cap * sizeof *st);
    {
        gen_job gj;
        gj.loc = loc;
        gj.tri = tri;
        gj.vt_off = vt_off;
        gj.vt_idx = vt_idx;
        gj.nt = nt;
        gj.nparts = nparts;
        gj.wide = (flags & FMM_MESH_WIDE) != 0;
        gj.st = st;
        gj.cnt = pcnt;
        gj.nob = pcnt + nparts;
        gj.nun = pcnt + 2 * nparts;
        if (nt)
            trs_par_for(trs_ctx_nthreads(ctx), nparts, 1, gen_parts, &gj);
    }
    ns = 0;
    for (p = 0; p < nparts && nt; p++) {
        ns += pcnt[p];
        m->obtuse += pcnt[nparts + p];
        m->unfolded += pcnt[2 * nparts + p];
    }
    m->ns = ns;
    /* update entries: stencil i goes to both of its known vertices,
     * grouped by vertex with a counting sort; both passes run in parallel
     * over vertex ranges (each range writes only its own counts and its
     * own contiguous run of entries, so the pages are first touched by
     * the thread that fills them) */
    m->upd_off = trs_calloc(nv + 1, sizeof *m->upd_off);
    m->upd = trs_mallocarray(2 * ns + 1, sizeof *m->upd);
    if (!m->upd_off || !m->upd)
        goto nomem;
    trs_hint_huge(m->upd, (2 * ns + 1) * sizeof *m->upd);
    if (nt) {
        group_job gj;
        int nth = trs_ctx_nthreads(ctx);
        gj.st = st;
        gj.cnt = pcnt;
        gj.nt = nt;
        gj.nparts = nparts;
        gj.nv = nv;
        gj.nranges = (size_t)(nth < 1 ? 1 : nth);
        gj.off = m->upd_off;
        gj.fill = fill;
        gj.upd = m->upd;
        gj.pass = 0;
        trs_par_for(nth, gj.nranges, 1, group_ranges, &gj);
        for (i = 0; i < nv; i++)
            m->upd_off[i + 1] += m->upd_off[i];
        memcpy(fill, m->upd_off, (nv + 1) * sizeof *fill);
        gj.pass = 1;
        trs_par_for(nth, gj.nranges, 1, group_ranges, &gj);
    }
    /* the peak: everything above plus the stencils actually written */
    m->peak = fmm_mesh_bytes(m, NULL) + ns * sizeof *st + (nv + 1) * (sizeof *vt_off + sizeof *fill) +
              3 * nt * sizeof *vt_idx;
    trs_mfree(st);
    st = NULL;
    trs_mfree(pcnt);
    pcnt = NULL;
    m->xyz = loc;
    trs_mfree(vt_off);
    trs_mfree(vt_idx);
    trs_mfree(fill);
    *out = m;
    return TRS_OK;
nomem:
    trs_mfree(st);
    trs_mfree(pcnt);
    trs_mfree(loc);
    trs_mfree(vt_off);
    trs_mfree(vt_idx);
    trs_mfree(fill);
    fmm_mesh_destroy(m);
    return trs_err(ctx, TRS_ERR_NOMEM, "geodesic mesh: out of memory (%zu vertices)", nv);
}

/* ---- one fast-marching run --------------------------------------------- */

typedef struct fmm_work {
    double *hkey;   /* heap keys */
    int32_t *hv;    /* heap vertices */
    int32_t *pos;   /* vertex -> heap slot, -1 not in heap */
    uint8_t *frozen;
    size_t hn;
} fmm_work;

static void heap_up(fmm_work *w, size_t i)
{
    double k = w->hkey[i];
    int32_t v = w->hv[i];
    while (i > 0) {
        size_t p = (i - 1) / 2;
        if (w->hkey[p] <= k)
            break;
        w->hkey[i] = w->hkey[p];
        w->hv[i] = w->hv[p];
        w->pos[w->hv[i]] = (int32_t)i;
        i = p;
    }
    w->hkey[i] = k;
    w->hv[i] = v;
    w->pos[v] = (int32_t)i;
}

static void heap_down(fmm_work *w, size_t i)
{
    double k = w->hkey[i];
    int32_t v = w->hv[i];
    size_t n = w->hn;
    for (;;) {
        size_t c = 2 * i + 1;
        if (c >= n)
            break;
        if (c + 1 < n && w->hkey[c + 1] < w->hkey[c])
            c++;
        if (w->hkey[c] >= k)
            break;
        w->hkey[i] = w->hkey[c];
        w->hv[i] = w->hv[c];
        w->pos[w->hv[i]] = (int32_t)i;
        i = c;
    }
    w->hkey[i] = k;
    w->hv[i] = v;
    w->pos[v] = (int32_t)i;
}

/* Insert or decrease key. */
static void heap_push(fmm_work *w, int32_t v, double key)
{
    int32_t p = w->pos[v];
    if (p < 0) {
        size_t i = w->hn++;
        w->hkey[i] = key;
        w->hv[i] = v;
        heap_up(w, i);
    } else if (key < w->hkey[p]) {
        w->hkey[p] = key;
        heap_up(w, (size_t)p);
    }
}

static int32_t heap_pop(fmm_work *w)
{
    int32_t v = w->hv[0];
    w->pos[v] = -1;
    if (--w->hn > 0) {
        w->hkey[0] = w->hkey[w->hn];
        w->hv[0] = w->hv[w->hn];
        heap_down(w, 0);
    }
    return v;
}

/* Planar wave front (Kimmel-Sethian): value at s.c from T(A) = ta and
 * T(B) = tb, or +inf when the front does not pass causally.  With C at
 * the origin, A = (b, 0), B = a (cos, sin), T(P) = T(C) + g.P, |g| = 1:
 * g = p - t q with p = M^-1 (0, u), q = M^-1 (1, 1), M = [A; B]. */
static double two_point_planar(const fmm_upd *s, double ta, double tb)
{
    double u = tb - ta;
    double a = sqrt(s->ox * s->ox + s->oy * s->oy), b = s->b, cs = s->ox / a, sn = s->oy / a;
    double q0 = 1 / b, q1 = (1 / a - cs / b) / sn;
    double p1 = u / (a * sn);
    double qq = q0 * q0 + q1 * q1;
    double cr = p1 * q0;
    double disc = qq - cr * cr;
    double t, gx, gy, tol;
    if (disc < 0)
        return INFINITY;
    t = (p1 * q1 + sqrt(disc)) / qq;
    if (t < u || t < 0)
        return INFINITY;
    /* the characteristic -g must lie in cone(CA, CB) */
    gx = -t * q0;
    gy = p1 - t * q1;
    tol = FMM_CAUSAL_EPS * (fabs(gx) + fabs(gy) + 1);
    if (gy > tol || gy * cs < gx * sn - tol)
        return INFINITY;
    return ta + t;
}

/* Point-source (circular) wave front: the virtual source S is where the
 * circles |S - A| = ta and |S - B| = tb meet beyond the edge AB (away from
 * C); T(C) = |S| when the ray S -> C crosses AB (S in cone(CA, CB)), else
 * +inf.  Exact for a point source on a developable surface. */
static double two_point_circular(const fmm_upd *s, double ta, double tb, double cur)
{
    /* E = B - A, N = (-Ey, Ex) points towards C; S = A + mu E - nu N */
    double b = s->b, ox = s->ox, oy = s->oy;
    double ex = ox - b, ey = oy, il2 = 1 / (ex * ex + ey * ey);
    double mu = 0.5 * ((ta - tb) * (ta + tb) * il2 + 1);
    double nu2 = ta * ta * il2 - mu * mu, nu, sx, sy, t2, tol;
    if (nu2 < 0) {
        if (nu2 < -FMM_CIRCLE_EPS * ta * ta * il2)
            return INFINITY;
        nu2 = 0;
    }
    nu = sqrt(nu2);
    /* the far side of AB only.  (Trying the near side too on unfolded
     * stencils was measured: it admits mirror-image sources and makes the
     * folds test worse.) */
    sx = b + mu * ex + nu * ey;
    sy = mu * ey - nu * ex;
    tol = FMM_CAUSAL_EPS * (fabs(sx) + fabs(sy));
    /* S in the cone: cross(A, S) >= 0 and cross(S, B) >= 0 (times |CB|,
     * for which |ox| + |oy| stands in the tolerance) */
    if (sy < -tol || sx * oy - sy * ox < -tol * (fabs(ox) + fabs(oy)))
        return INFINITY;
    t2 = sx * sx + sy * sy;
    if (t2 >= cur * cur || t2 < ta * ta || t2 < tb * tb)
        return INFINITY;
    return sqrt(t2);
}

static double two_point(const fmm_upd *s, double ta, double tb, double cur, int planar)
{
    return planar ? two_point_planar(s, ta, tb) : two_point_circular(s, ta, tb, cur);
}

static void fmm_run(const fmm_mesh *m, fmm_work *w, int32_t src, double *T)
{
    size_t i;
    for (i = 0; i < m->nv; i++) {
        T[i] = INFINITY;
        w->pos[i] = -1;
        w->frozen[i] = 0;
    }
    w->hn = 0;
    T[src] = 0;
    heap_push(w, src, 0);
    while (w->hn > 0) {
        int32_t x = heap_pop(w);
        double tx = T[x];
        size_t k;
        w->frozen[x] = 1;
#if defined(__GNUC__)
        /* the likely next vertex's entries (the new heap top): their
         * first cache lines arrive while x's are processed */
        if (w->hn > 0) {
            const char *nx = (const char *)&m->upd[m->upd_off[w->hv[0]]];
            __builtin_prefetch(nx);
            __builtin_prefetch(nx + 64);
        }
#endif
        for (k = m->upd_off[x]; k < m->upd_off[x + 1]; k++) {
            const fmm_upd *u = &m->upd[k];
            int32_t c = u->c, o = u->o, two = o >= 0;
            double cand;
            if (w->frozen[c])
                continue;
            cand = T[c];
            if (tx + u->b < cand)
                cand = tx + u->b;
            /* (T(O) + |CO| was offered by O's own entry when O froze) */
            if (two && w->frozen[o]) {
                double c2 = two_point(u, tx, T[o], cand, m->planar);
                if (c2 < cand)
                    cand = c2;
            }
            if (cand < T[c]) {
                T[c] = cand;
                heap_push(w, c, cand);
            }
        }
    }
}
/* ---- many sources in parallel ------------------------------------------ */

typedef struct fmm_job {
    const fmm_mesh *m;
    const int32_t *src;
    double *dist;
    fmm_work *work;
    size_t nsrc;
    atomic_size_t done;
    atomic_int stop;
    trs_ctx *ctx;
    trs_progress *prog;
} fmm_job;

static void fmm_par(void *user, size_t begin, size_t end, int worker)
{
    fmm_job *j = user;
    size_t s;
    for (s = begin; s < end; s++) {
        if (atomic_load(&j->stop))
            return;
        fmm_run(j->m, &j->work[worker], j->src[s], j->dist + s * j->m->nv);
        atomic_fetch_add(&j->done, 1);
        if (worker == 0 && j->prog) {
            double f = (double)atomic_load(&j->done) / (double)j->nsrc;
            if (trs_progress_report(j->ctx, j->prog, f, "geodesic distances") != TRS_OK)
                atomic_store(&j->stop, 1);
        }
    }
}

static void work_free(fmm_work *w)
{
    trs_mfree(w->hkey);
    trs_mfree(w->hv);
    trs_mfree(w->pos);
    trs_mfree(w->frozen);
}

int fmm_distances(trs_ctx *ctx, const fmm_mesh *m, size_t nsrc, const int32_t *src,
                  double *dist, int nthreads, trs_progress *prog)
{
    fmm_job job;
    fmm_work *work;
    size_t s;
    int i, nw, rc = TRS_OK;
    if (!m || (nsrc && (!src || !dist)))
        return trs_err(ctx, TRS_ERR_MISUSE, "geodesic distances: NULL argument");
    for (s = 0; s < nsrc; s++)
        if (src[s] < 0 || (size_t)src[s] >= m->nv)
            return trs_err(ctx, TRS_ERR_INPUT, "geodesic distances: source %zu: vertex %ld out of range",
                           s, (long)src[s]);
    if (nsrc == 0)
        return TRS_OK;
    nw = nthreads < 1 ? 1 : nthreads;
    if ((size_t)nw > nsrc)
        nw = (int)nsrc;
    if (nw > 64)
        nw = 64;
    work = trs_calloc((size_t)nw, sizeof *work);
    if (!work)
        return trs_err(ctx, TRS_ERR_NOMEM, "geodesic distances: out of memory");
    for (i = 0; i < nw; i++) {
        fmm_work *w = &work[i];
        w->hkey = trs_mallocarray(m->nv, sizeof *w->hkey);
        w->hv = trs_mallocarray(m->nv, sizeof *w->hv);
        w->pos = trs_mallocarray(m->nv, sizeof *w->pos);
        w->frozen = trs_malloc(m->nv);
        if (!w->hkey || !w->hv || !w->pos || !w->frozen) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "geodesic distances: out of memory (%zu vertices)", m->nv);
            goto done;
        }
    }
    job.m = m;
    job.src = src;
    job.dist = dist;
    job.work = work;
    job.nsrc = nsrc;
    atomic_init(&job.done, 0);
    atomic_init(&job.stop, 0);
    job.ctx = ctx;
    job.prog = prog;
    trs_par_for(nw, nsrc, FMM_GRAIN, fmm_par, &job);
    if (atomic_load(&job.stop))
        rc = trs_err(ctx, TRS_ERR_CANCELLED, "geodesic distances: cancelled");
done:
    for (i = 0; i < nw; i++)
        work_free(&work[i]);
    trs_mfree(work);
    return rc;
}

/* ---- linear subdivision ------------------------------------------------- */

/* Open-addressing map of undirected edges (u < v) to dense ids. */
typedef struct edge_map {
    uint64_t *key; /* (u << 32 | v) + 1, 0 = empty */
    int32_t *id;
    size_t cap, n;
} edge_map;

static int32_t edge_get(edge_map *em, int32_t u, int32_t v)
{
    uint64_t k;
    size_t h;
    if (u > v) {
        int32_t s = u;
        u = v;
        v = s;
    }
    k = ((uint64_t)(uint32_t)u << 32 | (uint32_t)v) + 1;
    h = (size_t)((k * 0x9e3779b97f4a7c15ULL) >> 17) % em->cap;
    while (em->key[h] && em->key[h] != k)
        h = h + 1 == em->cap ? 0 : h + 1;
    if (!em->key[h]) {
        em->key[h] = k;
        em->id[h] = (int32_t)em->n++;
    }
    return em->id[h];
}

int fmm_subdivide(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                  int k, size_t *nv_out, double **xyz_out, size_t *nt_out, int32_t **tri_out)
{
    edge_map em = {NULL, NULL, 0, 0};
    int32_t *eid = NULL, *eu = NULL, *lat = NULL, *t2 = NULL;
    double *x2 = NULL;
    size_t t, ni, nvt, ntt, base;
    int a, b;
    if (!nv_out || !xyz_out || !nt_out || !tri_out)
        return trs_err(ctx, TRS_ERR_MISUSE, "mesh subdivision: NULL output");
    *xyz_out = NULL;
    *tri_out = NULL;
    *nv_out = *nt_out = 0;
    if (k < 1 || k > 64)
        return trs_err(ctx, TRS_ERR_MISUSE, "mesh subdivision: factor %d out of range 1..64", k);
    for (t = 0; t < 3 * nt; t++)
        if (tri[t] < 0 || (size_t)tri[t] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT, "mesh subdivision: triangle %zu: bad vertex index",
                           t / 3);
    ni = k > 2 ? (size_t)(k - 1) * (size_t)(k - 2) / 2 : 0; /* interior points per triangle */
    em.cap = 6 * nt + 16;
    em.key = trs_calloc(em.cap, sizeof *em.key);
    em.id = trs_mallocarray(em.cap, sizeof *em.id);
    eid = trs_mallocarray(3 * nt + 1, sizeof *eid);
    eu = trs_mallocarray(3 * nt + 1, sizeof *eu); /* the smaller endpoint of each edge id */
    lat = trs_mallocarray((size_t)(k + 1) * (size_t)(k + 1), sizeof *lat);
    if (!em.key || !em.id || !eid || !eu || !lat)
        goto nomem;
    for (t = 0; t < nt; t++)
        for (a = 0; a < 3; a++) {
            int32_t u = tri[3 * t + a], v = tri[3 * t + (a + 1) % 3];
            int32_t e = edge_get(&em, u, v);
            eid[3 * t + (size_t)a] = e;
            eu[e] = u < v ? u : v;
        }
    base = nv + em.n * (size_t)(k - 1);
    nvt = base + nt * ni;
    ntt = nt * (size_t)k * (size_t)k;
    if (nvt > (size_t)INT32_MAX || ntt > (size_t)INT32_MAX / 3) {
        trs_mfree(em.key), trs_mfree(em.id), trs_mfree(eid), trs_mfree(eu), trs_mfree(lat);
        return trs_err(ctx, TRS_ERR_INPUT, "mesh subdivision: %zu vertices is too many", nvt);
    }
    x2 = trs_mallocarray(3 * nvt + 1, sizeof *x2);
    t2 = trs_mallocarray(3 * ntt + 1, sizeof *t2);
    if (!x2 || !t2)
        goto nomem;
    memcpy(x2, xyz, 3 * nv * sizeof *x2);
    /* edge points: edge e from its smaller endpoint u to v, j = 1..k-1 */
    for (t = 0; t < nt; t++)
        for (a = 0; a < 3; a++) {
            int32_t u = tri[3 * t + a], v = tri[3 * t + (a + 1) % 3], e = eid[3 * t + (size_t)a];
            int j;
            if (u != eu[e]) {
                int32_t s = u;
                u = v;
                v = s;
            }
            for (j = 1; j < k; j++) {
                double f = (double)j / k;
                double *p = x2 + 3 * (nv + (size_t)e * (size_t)(k - 1) + (size_t)(j - 1));
                for (b = 0; b < 3; b++)
                    p[b] = xyz[3 * (size_t)u + (size_t)b] +
                           f * (xyz[3 * (size_t)v + (size_t)b] - xyz[3 * (size_t)u + (size_t)b]);
            }
        }
    ntt = 0;
    for (t = 0; t < nt; t++) {
        const int32_t *v = tri + 3 * t;
        const double *A = xyz + 3 * (size_t)v[0], *B = xyz + 3 * (size_t)v[1],
                     *C = xyz + 3 * (size_t)v[2];
        size_t in = 0;
        /* lattice (i, j): A + i/k (B - A) + j/k (C - A), i + j <= k */
        for (a = 0; a <= k; a++)
            for (b = 0; a + b <= k; b++) {
                int32_t id;
                if (a == 0 && b == 0)
                    id = v[0];
                else if (a == k)
                    id = v[1];
                else if (b == k)
                    id = v[2];
                else if (b == 0 || a == 0 || a + b == k) {
                    /* on edge AB (b = 0, param a from A), CA (a = 0, param b from
                     * A, edge index 2 runs C -> A) or BC (param b from B) */
                    int32_t e, from;
                    int j;
                    if (b == 0)
                        e = eid[3 * t], from = v[0], j = a;
                    else if (a == 0)
                        e = eid[3 * t + 2], from = v[0], j = b;
                    else
                        e = eid[3 * t + 1], from = v[1], j = b;
                    if (from != eu[e])
                        j = k - j;
                    id = (int32_t)(nv + (size_t)e * (size_t)(k - 1) + (size_t)(j - 1));
                } else {
                    double fa = (double)a / k, fb = (double)b / k;
                    double *p = x2 + 3 * (base + t * ni + in);
                    int d;
                    for (d = 0; d < 3; d++)
                        p[d] = A[d] + fa * (B[d] - A[d]) + fb * (C[d] - A[d]);
                    id = (int32_t)(base + t * ni + in);
                    in++;
                }
                lat[a * (k + 1) + b] = id;
            }
        if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
            continue; /* degenerate: its points exist, no faces */
        for (a = 0; a < k; a++)
            for (b = 0; a + b < k; b++) {
                int32_t *q = t2 + 3 * ntt++;
                q[0] = lat[a * (k + 1) + b];
                q[1] = lat[(a + 1) * (k + 1) + b];
                q[2] = lat[a * (k + 1) + b + 1];
                if (a + b + 1 < k) {
                    q = t2 + 3 * ntt++;
                    q[0] = lat[(a + 1) * (k + 1) + b];
                    q[1] = lat[(a + 1) * (k + 1) + b + 1];
                    q[2] = lat[a * (k + 1) + b + 1];
                }
            }
    }
    trs_mfree(em.key), trs_mfree(em.id), trs_mfree(eid), trs_mfree(eu), trs_mfree(lat);
    *nv_out = nvt;
    *xyz_out = x2;
    *nt_out = ntt;
    *tri_out = t2;
    return TRS_OK;
nomem:
    trs_mfree(em.key), trs_mfree(em.id), trs_mfree(eid), trs_mfree(eu), trs_mfree(lat);
    trs_mfree(x2), trs_mfree(t2);
    return trs_err(ctx, TRS_ERR_NOMEM, "mesh subdivision: out of memory");
}
