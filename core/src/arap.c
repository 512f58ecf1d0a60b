/* arap.c - as-rigid-as-possible refinement of a planar parameterization.
 *
 * Local/global iterations after Liu, Zhang, Xu, Gotsman & Gortler, "A
 * local/global approach to mesh parameterization", SGP 2008: the local step
 * finds, per triangle, the rotation closest to the Jacobian of the current
 * map (2x2 polar decomposition in closed form, so never a reflection); the
 * global step solves the cotangent-Laplacian system L u = b, whose matrix
 * is fixed, so it is factored once (sparse Cholesky, geometric nested
 * dissection ordering after George 1973 / Lipton, Rose & Tarjan 1979,
 * up-looking numeric factorization over the elimination tree) and each
 * iteration costs two triangular solves.  GPL-2.0-or-later. */
#include "arap.h"
#include "metrics.h"

#include <math.h>
#include <string.h>

/** Nested dissection stops splitting below this many vertices. */
#define ND_LEAF 48
/** Triangle area floor, relative to the sum of its squared edge lengths,
 *  used in the cotangent weights (keeps slivers' weights finite). */
#define ARAP_AREA_FLOOR 1e-7
/** Convergence: the refinement stops when one local/global iteration
 *  lowers the ARAP energy E = sum_t A_t ||J_t - R_t||_F^2 by less than
 *  this fraction of E (Liu et al. 2008's energy, cotangent form). */
#define ARAP_ENERGY_RTOL 1e-4
/** Convergence: E below this fraction of the surface area (an isometry
 *  up to rounding: developable ground). */
#define ARAP_ENERGY_ATOL 1e-14
/** Convergence: largest vertex move below this fraction of the diameter. */
#define ARAP_TOL 1e-9
/** Step halvings tried before an iteration that flips triangles is
 *  rejected. */
#define ARAP_MAX_HALVINGS 10
/** Meshes up to this many vertices use the sparse Cholesky factor (exact
 *  global steps); larger ones Jacobi-preconditioned conjugate gradients
 *  warm-started from the previous iterate (inexact global steps, still
 *  energy-decreasing, but slow to converge: at 150k vertices 200 CG-ARAP
 *  iterations left 12x the energy that 53 exact ones reach).  The factor
 *  of a terrain mesh holds about 57 entries per vertex at 150k vertices
 *  (12 bytes each: ~0.7 kB per vertex, ~200 MB at this limit). */
#define ARAP_DIRECT_MAX 300000
/** CG iterations per global step, and the relative residual that ends
 *  them earlier. */
#define ARAP_CG_MAXIT 25
#define ARAP_CG_TOL 1e-6
/** Factor the two halves of the first nested-dissection split on two
 *  threads when each has at least this many rows. */
#define SPCHOL_PAR_MIN 4096
/** Columns factored between progress reports / cancel checks. */
#define SPCHOL_REPORT_EVERY 8192
/** What the messages of this file call the stage (the user sees them). */
#define ARAP_WHAT "flattening (ARAP refinement)"
#define SPCHOL_WHAT "flattening (ARAP refinement, sparse factorisation)"

struct spchol {
    size_t n;
    int32_t *perm;  /* new -> old */
    int32_t *iperm; /* old -> new */
    size_t *lp;     /* n + 1 column starts of L */
    int32_t *li;    /* row indices, diagonal first in each column */
    double *lx;
};

void spchol_destroy(spchol *f)
{
    if (!f)
        return;
    trs_mfree(f->perm);
    trs_mfree(f->iperm);
    trs_mfree(f->lp);
    trs_mfree(f->li);
    trs_mfree(f->lx);
    trs_mfree(f);
}

size_t spchol_nnz(const spchol *f) { return f ? f->lp[f->n] : 0; }

/* ---- geometric nested dissection ------------------------------------------ */

typedef struct nd_state {
    const int32_t *ptr, *adj;
    const double *pos;
    int32_t *order;
    uint32_t *lab;
    uint32_t stamp;
    int axis;
    size_t top_a, top_b; /* the first split: A = [0, top_a), B = [top_a, top_b),
                            separator [top_b, n); 0, 0 if none */
} nd_state;

static double nd_key(const nd_state *s, int32_t v) { return s->pos[2 * (size_t)v + (size_t)s->axis]; }

/* Partial sort order[lo..hi) so that order[k] has rank k by key
 * (quickselect with a three-way partition, so equal keys make progress). */
static void nd_select(nd_state *s, size_t lo, size_t hi, size_t k)
{
    int32_t *a = s->order;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2, lt = lo, i = lo, gt = hi;
        double x0 = nd_key(s, a[lo]), x1 = nd_key(s, a[mid]), x2 = nd_key(s, a[hi - 1]);
        double piv = x0 < x1 ? (x1 < x2 ? x1 : (x0 < x2 ? x2 : x0))
                             : (x0 < x2 ? x0 : (x1 < x2 ? x2 : x1));
        /* [lo, lt) < piv, [lt, i) == piv, [gt, hi) > piv */
        while (i < gt) {
            double x = nd_key(s, a[i]);
            int32_t t = a[i];
            if (x < piv) {
                a[i++] = a[lt];
                a[lt++] = t;
            } else if (x > piv) {
                a[i] = a[--gt];
                a[gt] = t;
            } else {
                i++;
            }
        }
        if (k < lt)
            hi = lt;
        else if (k >= gt)
            lo = gt;
        else
            return;
    }
}

static void nd_rec(nd_state *s, size_t lo, size_t hi, int depth)
{
    size_t n = hi - lo, i, mid, k;
    double bb[4];
    uint32_t la, lb;
    if (n <= ND_LEAF || depth > 60)
        return;
    bb[0] = bb[1] = INFINITY;
    bb[2] = bb[3] = -INFINITY;
    for (i = lo; i < hi; i++) {
        const double *p = s->pos + 2 * (size_t)s->order[i];
        bb[0] = fmin(bb[0], p[0]);
        bb[1] = fmin(bb[1], p[1]);
        bb[2] = fmax(bb[2], p[0]);
        bb[3] = fmax(bb[3], p[1]);
    }
    s->axis = (bb[2] - bb[0]) >= (bb[3] - bb[1]) ? 0 : 1;
    mid = lo + n / 2;
    nd_select(s, lo, hi, mid);
    la = ++s->stamp;
    lb = ++s->stamp;
    for (i = lo; i < mid; i++)
        s->lab[s->order[i]] = la;
    for (i = mid; i < hi; i++)
        s->lab[s->order[i]] = lb;
    /* separator: the B vertices with a neighbour in A, moved to the end */
    k = hi;
    i = mid;
    while (i < k) {
        int32_t v = s->order[i];
        int32_t p;
        int sep = 0;
        for (p = s->ptr[v]; p < s->ptr[v + 1]; p++)
            if (s->lab[s->adj[p]] == la) {
                sep = 1;
                break;
            }
        if (sep) {
            s->order[i] = s->order[--k];
            s->order[k] = v;
        } else {
            i++;
        }
    }
    if (depth == 0) {
        s->top_a = mid;
        s->top_b = k;
    }
    nd_rec(s, lo, mid, depth + 1);
    nd_rec(s, mid, k, depth + 1);
}

/* ---- factorization ----------------------------------------------------------- */

/* Row pattern of L(k,:) (without k) into stack[top..n), topological order. */
static size_t ereach(size_t k, const size_t *cp, const int32_t *ci, const int32_t *parent,
                     int32_t *mark, int32_t *path, int32_t *stack, size_t n)
{
    size_t top = n, p;
    mark[k] = (int32_t)k;
    for (p = cp[k]; p < cp[k + 1]; p++) {
        int32_t i = ci[p];
        size_t len = 0;
        while (mark[i] != (int32_t)k) {
            path[len++] = i;
            mark[i] = (int32_t)k;
            i = parent[i];
        }
        while (len > 0)
            stack[--top] = path[--len];
    }
    return top;
}

/* Shared state of the numeric factorization. */
typedef struct chol_num {
    size_t n;
    const size_t *cp;
    const int32_t *ci, *parent;
    const double *cx, *cd;
    int32_t *mark;
    double *x;
    size_t *cnt;
    spchol *f;
    size_t range[3];  /* rows [range[t], range[t + 1]) for task t */
    int32_t *path[2], *stack[2];
    size_t bad[2];    /* first row that was not positive definite + 1, per task */
    double pivot[2];
} chol_num;

/* Row k of L (up-looking): touches only columns in k's elimination
 * subtree, so rows of disjoint subtrees may run at once.  0 or -1 (pivot
 * <= 0, in *piv). */
static int factor_row(chol_num *c, size_t k, int32_t *path, int32_t *stack, double *piv)
{
    spchol *f = c->f;
    size_t top = ereach(k, c->cp, c->ci, c->parent, c->mark, path, stack, c->n), p;
    double d = c->cd[k];
    for (p = c->cp[k]; p < c->cp[k + 1]; p++)
        c->x[c->ci[p]] += c->cx[p];
    for (p = top; p < c->n; p++) {
        int32_t i = stack[p];
        size_t q, end = c->cnt[i];
        double lki = c->x[i] / f->lx[f->lp[i]];
        c->x[i] = 0;
        for (q = f->lp[i] + 1; q < end; q++)
            c->x[f->li[q]] -= f->lx[q] * lki;
        d -= lki * lki;
        f->li[end] = (int32_t)k;
        f->lx[end] = lki;
        c->cnt[i] = end + 1;
    }
    if (!(d > 0)) {
        *piv = d;
        return -1;
    }
    f->li[c->cnt[k]] = (int32_t)k;
    f->lx[c->cnt[k]++] = sqrt(d);
    return 0;
}

/* Tasks 0 and 1: the rows of the two halves of the first nested
 * dissection split (independent subtrees). */
static void factor_halves(void *user, size_t b, size_t e, int worker)
{
    chol_num *c = user;
    size_t t;
    TRS_UNUSED(worker);
    for (t = b; t < e; t++) {
        size_t k;
        for (k = c->range[t]; k < c->range[t + 1]; k++)
            if (factor_row(c, k, c->path[t], c->stack[t], &c->pivot[t])) {
                c->bad[t] = k + 1;
                break;
            }
    }
}

int spchol_factor(trs_ctx *ctx, size_t n, const int32_t *ptr, const int32_t *adj,
                  const double *val, const double *diag, long pinned, const double *pos,
                  int nthreads, trs_progress *prog, spchol **out)
{
    chol_num cn;
    int32_t *path2 = NULL, *stack2 = NULL;
    size_t top_a = 0, top_b = 0, k0 = 0;
    spchol *f = NULL;
    size_t *cp = NULL, *cnt = NULL;
    int32_t *ci = NULL, *parent = NULL, *anc = NULL, *mark = NULL, *path = NULL, *stack = NULL;
    double *cx = NULL, *cd = NULL, *x = NULL;
    uint32_t *lab = NULL;
    size_t j, k, nnzc = 0;
    int rc = TRS_OK;
    *out = NULL;
    if (n > (size_t)INT32_MAX - 1)
        return trs_err(ctx, TRS_ERR_INPUT, SPCHOL_WHAT ": %zu rows is too many", n);
    f = trs_calloc(1, sizeof *f);
    if (!f)
        return trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory");
    f->n = n;
    f->perm = trs_mallocarray(n + 1, sizeof *f->perm);
    f->iperm = trs_mallocarray(n + 1, sizeof *f->iperm);
    f->lp = trs_mallocarray(n + 1, sizeof *f->lp);
    cp = trs_mallocarray(n + 1, sizeof *cp);
    cnt = trs_calloc(n + 1, sizeof *cnt);
    parent = trs_mallocarray(n + 1, sizeof *parent);
    anc = trs_mallocarray(n + 1, sizeof *anc);
    mark = trs_mallocarray(n + 1, sizeof *mark);
    path = trs_mallocarray(n + 1, sizeof *path);
    stack = trs_mallocarray(n + 1, sizeof *stack);
    cd = trs_mallocarray(n + 1, sizeof *cd);
    x = trs_calloc(n + 1, sizeof *x);
    if (!f->perm || !f->iperm || !f->lp || !cp || !cnt || !parent || !anc || !mark || !path ||
        !stack || !cd || !x) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory (%zu rows)", n);
        goto done;
    }
    /* ordering */
    for (j = 0; j < n; j++)
        f->perm[j] = (int32_t)j;
    if (pos && n > ND_LEAF) {
        nd_state s;
        lab = trs_calloc(n, sizeof *lab);
        if (!lab) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory (ordering)");
            goto done;
        }
        s.ptr = ptr;
        s.adj = adj;
        s.pos = pos;
        s.order = f->perm;
        s.lab = lab;
        s.stamp = 0;
        s.axis = 0;
        s.top_a = s.top_b = 0;
        nd_rec(&s, 0, n, 0);
        top_a = s.top_a;
        top_b = s.top_b;
    }
    for (j = 0; j < n; j++)
        f->iperm[f->perm[j]] = (int32_t)j;
    /* upper triangle of P A P^T by columns */
    for (j = 0; j < n; j++) {
        int32_t v = f->perm[j], p;
        cp[j] = nnzc;
        if (v == pinned)
            continue;
        for (p = ptr[v]; p < ptr[v + 1]; p++)
            if (adj[p] != pinned && f->iperm[adj[p]] < (int32_t)j)
                nnzc++;
    }
    cp[n] = nnzc;
    ci = trs_mallocarray(nnzc + 1, sizeof *ci);
    cx = trs_mallocarray(nnzc + 1, sizeof *cx);
    if (!ci || !cx) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory (%zu entries)", nnzc);
        goto done;
    }
    for (j = 0; j < n; j++) {
        int32_t v = f->perm[j], p;
        size_t q = cp[j];
        cd[j] = v == pinned ? 1.0 : diag[v];
        if (v == pinned)
            continue;
        for (p = ptr[v]; p < ptr[v + 1]; p++)
            if (adj[p] != pinned && f->iperm[adj[p]] < (int32_t)j) {
                ci[q] = f->iperm[adj[p]];
                cx[q++] = val[p];
            }
    }
    /* elimination tree */
    for (k = 0; k < n; k++) {
        size_t p;
        parent[k] = -1;
        anc[k] = -1;
        for (p = cp[k]; p < cp[k + 1]; p++) {
            int32_t i = ci[p];
            while (i != -1 && i < (int32_t)k) {
                int32_t nx = anc[i];
                anc[i] = (int32_t)k;
                if (nx == -1)
                    parent[i] = (int32_t)k;
                i = nx;
            }
        }
    }
    /* column counts from the row patterns */
    for (k = 0; k < n; k++)
        mark[k] = -1;
    for (k = 0; k < n; k++) {
        size_t top = ereach(k, cp, ci, parent, mark, path, stack, n), p;
        cnt[k]++;
        for (p = top; p < n; p++)
            cnt[stack[p]]++;
    }
    f->lp[0] = 0;
    for (k = 0; k < n; k++)
        f->lp[k + 1] = f->lp[k] + cnt[k];
    f->li = trs_mallocarray(f->lp[n] + 1, sizeof *f->li);
    f->lx = trs_mallocarray(f->lp[n] + 1, sizeof *f->lx);
    if (!f->li || !f->lx) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory (factor of %zu entries)", f->lp[n]);
        goto done;
    }
    /* numeric, up-looking: row k of L from the rows above; the two halves
     * of the first dissection in parallel, then the separator */
    for (k = 0; k < n; k++) {
        cnt[k] = f->lp[k];
        mark[k] = -1;
    }
    memset(&cn, 0, sizeof cn);
    cn.n = n;
    cn.cp = cp;
    cn.ci = ci;
    cn.parent = parent;
    cn.cx = cx;
    cn.cd = cd;
    cn.mark = mark;
    cn.x = x;
    cn.cnt = cnt;
    cn.f = f;
    cn.path[0] = path;
    cn.stack[0] = stack;
    if (nthreads > 1 && top_a >= SPCHOL_PAR_MIN && top_b - top_a >= SPCHOL_PAR_MIN) {
        path2 = trs_mallocarray(n + 1, sizeof *path2);
        stack2 = trs_mallocarray(n + 1, sizeof *stack2);
        if (!path2 || !stack2) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, SPCHOL_WHAT ": out of memory (%zu rows)", n);
            goto done;
        }
        cn.path[1] = path2;
        cn.stack[1] = stack2;
        cn.range[0] = 0;
        cn.range[1] = top_a;
        cn.range[2] = top_b;
        trs_par_for(2, 2, 1, factor_halves, &cn);
        for (j = 0; j < 2; j++)
            if (cn.bad[j]) {
                rc = trs_err(ctx, TRS_ERR_NUMERIC,
                             SPCHOL_WHAT ": the cotangent system is not positive definite at row %zu "
                             "(pivot %g; near-degenerate triangles)", cn.bad[j] - 1,
                             cn.pivot[j]);
                goto done;
            }
        k0 = top_b;
    }
    for (k = k0; k < n; k++) {
        double piv = 0;
        if (factor_row(&cn, k, path, stack, &piv)) {
            rc = trs_err(ctx, TRS_ERR_NUMERIC,
                         SPCHOL_WHAT ": the cotangent system is not positive definite at row %zu "
                         "(pivot %g; near-degenerate triangles)", k, piv);
            goto done;
        }
        if (prog && (k + 1) % SPCHOL_REPORT_EVERY == 0) {
            rc = trs_progress_report(ctx, prog, (double)(k + 1) / (double)n, "factoring");
            if (rc)
                goto done;
        }
    }
done:
    trs_mfree(path2);
    trs_mfree(stack2);
    trs_mfree(cp);
    trs_mfree(cnt);
    trs_mfree(ci);
    trs_mfree(cx);
    trs_mfree(cd);
    trs_mfree(x);
    trs_mfree(parent);
    trs_mfree(anc);
    trs_mfree(mark);
    trs_mfree(path);
    trs_mfree(stack);
    trs_mfree(lab);
    if (rc) {
        spchol_destroy(f);
        return rc;
    }
    *out = f;
    return TRS_OK;
}

void spchol_solve2(const spchol *f, double *b, double *w)
{
    size_t n = f->n, j;
    const size_t *lp = f->lp;
    const int32_t *li = f->li;
    const double *lx = f->lx;
    for (j = 0; j < n; j++) {
        w[2 * j] = b[2 * (size_t)f->perm[j]];
        w[2 * j + 1] = b[2 * (size_t)f->perm[j] + 1];
    }
    for (j = 0; j < n; j++) {
        size_t q;
        double y0 = w[2 * j] / lx[lp[j]], y1 = w[2 * j + 1] / lx[lp[j]];
        w[2 * j] = y0;
        w[2 * j + 1] = y1;
        for (q = lp[j] + 1; q < lp[j + 1]; q++) {
            size_t r = (size_t)li[q];
            w[2 * r] -= lx[q] * y0;
            w[2 * r + 1] -= lx[q] * y1;
        }
    }
    for (j = n; j-- > 0;) {
        size_t q;
        double s0 = w[2 * j], s1 = w[2 * j + 1];
        for (q = lp[j] + 1; q < lp[j + 1]; q++) {
            size_t r = (size_t)li[q];
            s0 -= lx[q] * w[2 * r];
            s1 -= lx[q] * w[2 * r + 1];
        }
        w[2 * j] = s0 / lx[lp[j]];
        w[2 * j + 1] = s1 / lx[lp[j]];
    }
    for (j = 0; j < n; j++) {
        b[2 * (size_t)f->perm[j]] = w[2 * j];
        b[2 * (size_t)f->perm[j] + 1] = w[2 * j + 1];
    }
}

/* ---- ARAP ---------------------------------------------------------------------- */

typedef struct arap_tri {
    double c[3];  /* cotangent weight of edge k (opposite corner k), halved */
    double dx[6]; /* isometric local edge vectors: corner k+1 -> corner k+2 */
} arap_tri;

typedef struct local_job {
    size_t nt;
    const int32_t *tri;
    const arap_tri *at;
    const double *uv;
    double *rot; /* cos, sin per triangle */
    double *en;  /* per triangle: its ARAP energy at uv with that rotation */
} local_job;

/* The rotation closest to the cotangent-weighted cross-covariance
 * S = sum_k c_k d_k x_k^T (d: UV edge, x: isometric edge) is the unit
 * (cos, sin) along (s00 + s11, s10 - s01) (2x2 polar decomposition without
 * reflection; no trigonometry); the triangle's energy
 * sum_k c_k |d_k - R x_k|^2 is formed directly (not as a difference of
 * large terms, which would lose the small energies of gentle ground). */
static void local_step(void *user, size_t b, size_t e, int worker)
{
    local_job *J = user;
    size_t t;
    TRS_UNUSED(worker);
    for (t = b; t < e; t++) {
        const int32_t *tv = J->tri + 3 * t;
        const arap_tri *a = &J->at[t];
        double s00 = 0, s01 = 0, s10 = 0, s11 = 0, ca, sa, r, d[6], en = 0;
        int k;
        for (k = 0; k < 3; k++) {
            size_t i0 = (size_t)tv[(k + 1) % 3], i1 = (size_t)tv[(k + 2) % 3];
            double du0 = J->uv[2 * i1] - J->uv[2 * i0], du1 = J->uv[2 * i1 + 1] - J->uv[2 * i0 + 1];
            double c = a->c[k];
            d[2 * k] = du0;
            d[2 * k + 1] = du1;
            s00 += c * du0 * a->dx[2 * k];
            s01 += c * du0 * a->dx[2 * k + 1];
            s10 += c * du1 * a->dx[2 * k];
            s11 += c * du1 * a->dx[2 * k + 1];
        }
        ca = s00 + s11;
        sa = s10 - s01;
        r = sqrt(ca * ca + sa * sa);
        if (r > 0) {
            ca /= r;
            sa /= r;
        } else {
            ca = 1.0;
            sa = 0.0;
        }
        for (k = 0; k < 3; k++) {
            double x = a->dx[2 * k], y = a->dx[2 * k + 1];
            double ex = d[2 * k] - (ca * x - sa * y), ey = d[2 * k + 1] - (sa * x + ca * y);
            en += a->c[k] * (ex * ex + ey * ey);
        }
        J->rot[2 * t] = ca;
        J->rot[2 * t + 1] = sa;
        J->en[t] = en;
    }
}

/* Sum of the per-triangle energies in triangle order (deterministic,
 * whichever worker computed them). */
static double sum_energy(size_t nt, const double *en)
{
    double s = 0;
    size_t t;
    for (t = 0; t < nt; t++)
        s += en[t];
    return s;
}

static size_t count_flipped(size_t nt, const int32_t *tri, const double *uv)
{
    size_t t, n = 0;
    for (t = 0; t < nt; t++) {
        const double *a = uv + 2 * (size_t)tri[3 * t], *b = uv + 2 * (size_t)tri[3 * t + 1],
                     *c = uv + 2 * (size_t)tri[3 * t + 2];
        double ar = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        if (ar < 0)
            n++;
    }
    return n;
}

/* Surface area of triangle tv. */
static double area3(const double *xyz, const int32_t *tv)
{
    const double *p0 = xyz + 3 * (size_t)tv[0], *p1 = xyz + 3 * (size_t)tv[1],
                 *p2 = xyz + 3 * (size_t)tv[2];
    double e1[3], e2[3], cr[3];
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = p1[k] - p0[k];
        e2[k] = p2[k] - p0[k];
    }
    cr[0] = e1[1] * e2[2] - e1[2] * e2[1];
    cr[1] = e1[2] * e2[0] - e1[0] * e2[2];
    cr[2] = e1[0] * e2[1] - e1[1] * e2[0];
    return 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
}

static void setup_tri(const double *xyz, const int32_t *tv, arap_tri *a)
{
    const double *p0 = xyz + 3 * (size_t)tv[0], *p1 = xyz + 3 * (size_t)tv[1],
                 *p2 = xyz + 3 * (size_t)tv[2];
    double e1[3], e2[3], l1, x2, y2, cr[3], ar2, loc[6], l2sum;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = p1[k] - p0[k];
        e2[k] = p2[k] - p0[k];
    }
    cr[0] = e1[1] * e2[2] - e1[2] * e2[1];
    cr[1] = e1[2] * e2[0] - e1[0] * e2[2];
    cr[2] = e1[0] * e2[1] - e1[1] * e2[0];
    ar2 = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]); /* 2 * area */
    l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    if (l1 > 0) {
        x2 = (e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / l1;
        y2 = ar2 / l1;
    } else {
        x2 = sqrt(e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]);
        y2 = 0;
    }
    loc[0] = 0;
    loc[1] = 0;
    loc[2] = l1;
    loc[3] = 0;
    loc[4] = x2;
    loc[5] = y2;
    l2sum = 0;
    for (k = 0; k < 3; k++) {
        int i0 = (k + 1) % 3, i1 = (k + 2) % 3;
        a->dx[2 * k] = loc[2 * i1] - loc[2 * i0];
        a->dx[2 * k + 1] = loc[2 * i1 + 1] - loc[2 * i0 + 1];
        l2sum += a->dx[2 * k] * a->dx[2 * k] + a->dx[2 * k + 1] * a->dx[2 * k + 1];
    }
    ar2 = fmax(ar2, 2.0 * ARAP_AREA_FLOOR * l2sum);
    if (!(ar2 > 0)) { /* all corners coincide */
        a->c[0] = a->c[1] = a->c[2] = 0;
        return;
    }
    for (k = 0; k < 3; k++) {
        /* cot of the angle at corner k = (u . w) / (2 area), u, w the edges
         * leaving k; the edges opposite: -dx[k+2] and dx[k+1] */
        const double *u = a->dx + 2 * ((k + 2) % 3), *w = a->dx + 2 * ((k + 1) % 3);
        a->c[k] = 0.5 * (-(u[0] * w[0] + u[1] * w[1])) / ar2;
    }
}

/** Passes of flip repair over the flipped triangles. */
#define FLIP_FIX_PASSES 6

static double uv_area2(const double *uv, const int32_t *tv)
{
    const double *a = uv + 2 * (size_t)tv[0], *b = uv + 2 * (size_t)tv[1], *c = uv + 2 * (size_t)tv[2];
    return (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
}

/* Repair flipped (or zero-area) UV triangles, typically slivers whose 3D
 * angle is near 180 degrees: move one corner to where the triangle is
 * similar to its surface shape given the other two corners, if that
 * lowers the count of non-positive triangles around that vertex.
 * Returns the flipped count left. */
static size_t fix_flips(size_t nv, const double *xyz, size_t nt, const int32_t *tri, double *uv,
                        const int32_t *vtp, const int32_t *vtl)
{
    size_t t, left = 0;
    int pass;
    for (pass = 0; pass < FLIP_FIX_PASSES; pass++) {
        int changed = 0;
        left = 0;
        for (t = 0; t < nt; t++) {
            const int32_t *tv = tri + 3 * t;
            double loc[6], e1[3], e2[3], l1, cr[3], ang[3];
            int k, order[3], q;
            if (uv_area2(uv, tv) > 0)
                continue;
            {
                const double *p0 = xyz + 3 * (size_t)tv[0], *p1 = xyz + 3 * (size_t)tv[1],
                             *p2 = xyz + 3 * (size_t)tv[2];
                for (k = 0; k < 3; k++) {
                    e1[k] = p1[k] - p0[k];
                    e2[k] = p2[k] - p0[k];
                }
                cr[0] = e1[1] * e2[2] - e1[2] * e2[1];
                cr[1] = e1[2] * e2[0] - e1[0] * e2[2];
                cr[2] = e1[0] * e2[1] - e1[1] * e2[0];
                l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
                if (!(l1 > 0)) {
                    left++;
                    continue;
                }
                loc[0] = loc[1] = 0;
                loc[2] = l1;
                loc[3] = 0;
                loc[4] = (e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / l1;
                loc[5] = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]) / l1;
            }
            for (k = 0; k < 3; k++) {
                const double *a = loc + 2 * k, *b = loc + 2 * ((k + 1) % 3), *c = loc + 2 * ((k + 2) % 3);
                double ux = b[0] - a[0], uy = b[1] - a[1], wx = c[0] - a[0], wy = c[1] - a[1];
                ang[k] = atan2(ux * wy - uy * wx, ux * wx + uy * wy);
                order[k] = k;
            }
            for (k = 0; k < 2; k++) /* largest angle first */
                for (q = 0; q < 2 - k; q++)
                    if (ang[order[q]] < ang[order[q + 1]]) {
                        int tmp = order[q];
                        order[q] = order[q + 1];
                        order[q + 1] = tmp;
                    }
            for (q = 0; q < 3; q++) {
                int kk = order[q];
                size_t v = (size_t)tv[kk], a = (size_t)tv[(kk + 1) % 3], b = (size_t)tv[(kk + 2) % 3];
                const double *La = loc + 2 * ((kk + 1) % 3), *Lb = loc + 2 * ((kk + 2) % 3), *Lv = loc + 2 * kk;
                double dx = uv[2 * b] - uv[2 * a], dy = uv[2 * b + 1] - uv[2 * a + 1];
                double lx = Lb[0] - La[0], ly = Lb[1] - La[1], den = lx * lx + ly * ly;
                double mr, mi, zx, zy, old[2];
                int32_t p;
                int before = 0, after = 0;
                if (!(den > 0))
                    continue;
                /* similarity z -> Ua + (z - La) * (Ub - Ua) / (Lb - La) */
                mr = (dx * lx + dy * ly) / den;
                mi = (dy * lx - dx * ly) / den;
                zx = Lv[0] - La[0];
                zy = Lv[1] - La[1];
                for (p = vtp[v]; p < vtp[v + 1]; p++)
                    before += uv_area2(uv, tri + 3 * (size_t)vtl[p]) <= 0;
                old[0] = uv[2 * v];
                old[1] = uv[2 * v + 1];
                uv[2 * v] = uv[2 * a] + mr * zx - mi * zy;
                uv[2 * v + 1] = uv[2 * a + 1] + mi * zx + mr * zy;
                for (p = vtp[v]; p < vtp[v + 1]; p++)
                    after += uv_area2(uv, tri + 3 * (size_t)vtl[p]) <= 0;
                if (after < before) {
                    changed = 1;
                    break;
                }
                uv[2 * v] = old[0];
                uv[2 * v + 1] = old[1];
            }
            if (uv_area2(uv, tv) <= 0)
                left++;
        }
        if (!changed)
            break;
    }
    TRS_UNUSED(nv);
    return left;
}

static size_t count_nonpositive(size_t nt, const int32_t *tri, const double *uv)
{
    size_t t, n = 0;
    for (t = 0; t < nt; t++)
        n += uv_area2(uv, tri + 3 * t) <= 0;
    return n;
}

/* Symmetric adjacency with summed weights (CSR, sorted, no diagonal). */
static int build_laplacian(trs_ctx *ctx, size_t nv, size_t nt, const int32_t *tri,
                           const arap_tri *at, int32_t **ptr_out, int32_t **adj_out,
                           double **w_out, double **diag_out)
{
    int32_t *ptr = trs_calloc(nv + 1, sizeof *ptr), *adj = NULL, *fill = NULL;
    double *w = NULL, *diag = NULL;
    size_t t, v, m;
    if (!ptr)
        goto nomem;
    for (t = 0; t < nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            ptr[tri[3 * t + (k + 1) % 3] + 1]++;
            ptr[tri[3 * t + (k + 2) % 3] + 1]++;
        }
    }
    for (v = 0; v < nv; v++)
        ptr[v + 1] += ptr[v];
    m = (size_t)ptr[nv];
    adj = trs_mallocarray(m + 1, sizeof *adj);
    w = trs_mallocarray(m + 1, sizeof *w);
    fill = trs_mallocarray(nv + 1, sizeof *fill);
    diag = trs_calloc(nv + 1, sizeof *diag);
    if (!adj || !w || !fill || !diag)
        goto nomem;
    memcpy(fill, ptr, nv * sizeof *fill);
    for (t = 0; t < nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            int32_t a = tri[3 * t + (k + 1) % 3], b = tri[3 * t + (k + 2) % 3];
            double c = at[t].c[k];
            adj[fill[a]] = b;
            w[fill[a]++] = -c;
            adj[fill[b]] = a;
            w[fill[b]++] = -c;
            diag[a] += c;
            diag[b] += c;
        }
    }
    /* sort each row by column (insertion sort: rows are short), merge */
    {
        int32_t out = 0;
        for (v = 0; v < nv; v++) {
            int32_t b = ptr[v], e = ptr[v + 1], i, j;
            for (i = b + 1; i < e; i++) {
                int32_t ka = adj[i];
                double kw = w[i];
                for (j = i - 1; j >= b && adj[j] > ka; j--) {
                    adj[j + 1] = adj[j];
                    w[j + 1] = w[j];
                }
                adj[j + 1] = ka;
                w[j + 1] = kw;
            }
            ptr[v] = out;
            for (i = b; i < e; i++) {
                if (i > b && adj[i] == adj[i - 1]) {
                    w[out - 1] += w[i];
                } else {
                    adj[out] = adj[i];
                    w[out++] = w[i];
                }
            }
        }
        ptr[nv] = out;
    }
    trs_mfree(fill);
    *ptr_out = ptr;
    *adj_out = adj;
    *w_out = w;
    *diag_out = diag;
    return TRS_OK;
nomem:
    trs_mfree(ptr);
    trs_mfree(adj);
    trs_mfree(w);
    trs_mfree(fill);
    trs_mfree(diag);
    return trs_err(ctx, TRS_ERR_NOMEM, ARAP_WHAT ": out of memory (%zu vertices)", nv);
}

/* ---- conjugate gradients (large meshes) ------------------------------------- */

typedef struct spmv_job {
    const int32_t *ptr, *adj;
    const double *w, *diag, *x;
    double *y;
    long pinned;
} spmv_job;

/* y = A x for the pinned Laplacian, two interleaved columns */
static void spmv_range(void *user, size_t b, size_t e, int worker)
{
    spmv_job *J = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = b; i < e; i++) {
        double y0, y1;
        int32_t p;
        if ((long)i == J->pinned) {
            J->y[2 * i] = J->x[2 * i];
            J->y[2 * i + 1] = J->x[2 * i + 1];
            continue;
        }
        y0 = J->diag[i] * J->x[2 * i];
        y1 = J->diag[i] * J->x[2 * i + 1];
        for (p = J->ptr[i]; p < J->ptr[i + 1]; p++) {
            size_t j = (size_t)J->adj[p];
            if ((long)j == J->pinned)
                continue;
            y0 += J->w[p] * J->x[2 * j];
            y1 += J->w[p] * J->x[2 * j + 1];
        }
        J->y[2 * i] = y0;
        J->y[2 * i + 1] = y1;
    }
}

/* Jacobi-preconditioned CG on both columns, warm-started from x; at most
 * maxit iterations or until ||r|| <= tol ||b|| per column.  work: 8 n. */
static int pcg2(size_t n, const int32_t *ptr, const int32_t *adj, const double *w,
                const double *diag, long pinned, const double *b, double *x, double *work,
                int maxit, double tol, int nthreads)
{
    double *r = work, *z = work + 2 * n, *p = work + 4 * n, *q = work + 6 * n;
    double rz[2], bn[2] = {0, 0}, rn[2];
    spmv_job J;
    size_t i;
    int it, c;
    J.ptr = ptr;
    J.adj = adj;
    J.w = w;
    J.diag = diag;
    J.pinned = pinned;
    J.x = x;
    J.y = q;
    trs_par_for(nthreads, n, 8192, spmv_range, &J);
    rz[0] = rz[1] = 0;
    for (i = 0; i < 2 * n; i++) {
        double d = (long)(i / 2) == pinned ? 1.0 : diag[i / 2];
        r[i] = b[i] - q[i];
        z[i] = r[i] / d;
        p[i] = z[i];
        rz[i & 1] += r[i] * z[i];
        bn[i & 1] += b[i] * b[i];
    }
    for (it = 0; it < maxit; it++) {
        double pq[2] = {0, 0}, a[2], rz2[2] = {0, 0}, be[2];
        J.x = p;
        J.y = q;
        trs_par_for(nthreads, n, 8192, spmv_range, &J);
        for (i = 0; i < 2 * n; i++)
            pq[i & 1] += p[i] * q[i];
        for (c = 0; c < 2; c++)
            a[c] = pq[c] > 0 ? rz[c] / pq[c] : 0.0;
        rn[0] = rn[1] = 0;
        for (i = 0; i < 2 * n; i++) {
            double d = (long)(i / 2) == pinned ? 1.0 : diag[i / 2];
            x[i] += a[i & 1] * p[i];
            r[i] -= a[i & 1] * q[i];
            z[i] = r[i] / d;
            rz2[i & 1] += r[i] * z[i];
            rn[i & 1] += r[i] * r[i];
        }
        if (rn[0] <= tol * tol * bn[0] && rn[1] <= tol * tol * bn[1])
            return it + 1;
        for (c = 0; c < 2; c++) {
            be[c] = rz[c] > 0 ? rz2[c] / rz[c] : 0.0;
            rz[c] = rz2[c];
        }
        for (i = 0; i < 2 * n; i++)
            p[i] = z[i] + be[i & 1] * p[i];
    }
    return maxit;
}

double arap_energy(const double *xyz, size_t nt, const int32_t *tri, const double *uv)
{
    double e = 0;
    size_t t;
    for (t = 0; t < nt; t++) {
        arap_tri a;
        double rot[2], en;
        local_job J;
        setup_tri(xyz, tri + 3 * t, &a);
        J.nt = 1;
        J.tri = tri + 3 * t;
        J.at = &a;
        J.uv = uv;
        J.rot = rot;
        J.en = &en;
        local_step(&J, 0, 1, 0);
        e += en;
    }
    return e;
}

int arap_refine(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                double *uv, int iters, int nthreads, trs_progress *prog, arap_info *info)
{
    arap_info inf;
    arap_tri *at = NULL;
    int32_t *ptr = NULL, *adj = NULL;
    double *w = NULL, *diag = NULL, *rot = NULL, *b = NULL, *work = NULL, *old = NULL, *cgw = NULL;
    double *en = NULL;
    spchol *f = NULL;
    size_t t, v, flipped;
    double t0 = trs_now_seconds(), bb[4], diam, area = 0, e_prev;
    long pinned;
    int it, rc = TRS_OK;
    local_job J;
    memset(&inf, 0, sizeof inf);
    if (iters <= 0 || nt == 0 || nv < 3) {
        if (info)
            *info = inf;
        return TRS_OK;
    }
    inf.flipped_start = inf.flipped_end = count_flipped(nt, tri, uv);
    at = trs_mallocarray(nt, sizeof *at);
    rot = trs_mallocarray(2 * nt, sizeof *rot);
    en = trs_mallocarray(nt, sizeof *en);
    b = trs_mallocarray(2 * nv, sizeof *b);
    work = trs_mallocarray(2 * nv, sizeof *work);
    old = trs_mallocarray(2 * nv, sizeof *old);
    if (!at || !rot || !en || !b || !work || !old) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, ARAP_WHAT ": out of memory (%zu triangles)", nt);
        goto done;
    }
    for (t = 0; t < nt; t++) {
        setup_tri(xyz, tri + 3 * t, &at[t]);
        area += area3(xyz, tri + 3 * t);
    }
    rc = build_laplacian(ctx, nv, nt, tri, at, &ptr, &adj, &w, &diag);
    if (rc)
        goto done;
    pinned = tri[0];
    if (nv <= ARAP_DIRECT_MAX) {
        trs_progress sub = prog ? trs_progress_sub(prog, 0.0, 0.5) : (trs_progress){0};
        rc = spchol_factor(ctx, nv, ptr, adj, w, diag, pinned, uv, nthreads, prog ? &sub : NULL, &f);
        if (rc)
            goto done;
        inf.nnz_l = spchol_nnz(f);
    } else {
        cgw = trs_mallocarray(8 * nv, sizeof *cgw);
        if (!cgw) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, ARAP_WHAT ": out of memory (%zu vertices)", nv);
            goto done;
        }
    }
    inf.factor_s = trs_now_seconds() - t0;
    t0 = trs_now_seconds();
    bb[0] = bb[1] = INFINITY;
    bb[2] = bb[3] = -INFINITY;
    for (v = 0; v < nv; v++) {
        bb[0] = fmin(bb[0], uv[2 * v]);
        bb[1] = fmin(bb[1], uv[2 * v + 1]);
        bb[2] = fmax(bb[2], uv[2 * v]);
        bb[3] = fmax(bb[3], uv[2 * v + 1]);
    }
    diam = hypot(bb[2] - bb[0], bb[3] - bb[1]);
    flipped = inf.flipped_start;
    J.nt = nt;
    J.tri = tri;
    J.at = at;
    J.rot = rot;
    J.en = en;
    /* local step at the start: rotations for the first global step and the
     * starting energy */
    J.uv = uv;
    trs_par_for(nthreads, nt, 4096, local_step, &J);
    inf.energy_start = inf.energy_end = e_prev = sum_energy(nt, en);
    if (!(e_prev > ARAP_ENERGY_ATOL * area))
        inf.converged = 1;
    for (it = 0; it < iters && !inf.converged; it++) {
        double maxmove2 = 0, sc, e;
        size_t nf;
        int h;
        memset(b, 0, 2 * nv * sizeof *b);
        for (t = 0; t < nt; t++) {
            const int32_t *tv = tri + 3 * t;
            double cs = rot[2 * t], sn = rot[2 * t + 1];
            int k;
            for (k = 0; k < 3; k++) {
                size_t i0 = (size_t)tv[(k + 1) % 3], i1 = (size_t)tv[(k + 2) % 3];
                double c = at[t].c[k], dx = at[t].dx[2 * k], dy = at[t].dx[2 * k + 1];
                double r0 = c * (cs * dx - sn * dy), r1 = c * (sn * dx + cs * dy);
                b[2 * i1] += r0;
                b[2 * i1 + 1] += r1;
                b[2 * i0] -= r0;
                b[2 * i0 + 1] -= r1;
            }
        }
        {
            int32_t p;
            for (p = ptr[pinned]; p < ptr[pinned + 1]; p++) {
                size_t i = (size_t)adj[p];
                b[2 * i] -= w[p] * uv[2 * pinned];
                b[2 * i + 1] -= w[p] * uv[2 * pinned + 1];
            }
            b[2 * pinned] = uv[2 * pinned];
            b[2 * pinned + 1] = uv[2 * pinned + 1];
        }
        if (f) {
            spchol_solve2(f, b, work);
        } else {
            /* warm start from the current iterate: b becomes the solution */
            memcpy(work, b, 2 * nv * sizeof *b);
            memcpy(b, uv, 2 * nv * sizeof *b);
            inf.cg_iterations += pcg2(nv, ptr, adj, w, diag, pinned, work, b, cgw, ARAP_CG_MAXIT,
                                      ARAP_CG_TOL, nthreads);
        }
        /* the global step minimises E over uv for fixed rotations, and E is
         * convex there: any step towards its solution lowers E, so the flip
         * guard may shorten the step without losing the descent */
        memcpy(old, uv, 2 * nv * sizeof *uv);
        sc = 1.0;
        for (h = 0;; h++) {
            for (v = 0; v < 2 * nv; v++)
                uv[v] = old[v] + sc * (b[v] - old[v]);
            nf = count_flipped(nt, tri, uv);
            if (nf <= flipped || h >= ARAP_MAX_HALVINGS)
                break;
            sc *= 0.5;
            inf.backtracks++;
        }
        if (nf > flipped) { /* reject the iteration and stop */
            memcpy(uv, old, 2 * nv * sizeof *uv);
            inf.stopped_on_flip = 1;
            break;
        }
        flipped = nf;
        inf.iterations++;
        /* local step: the next rotations and the energy of this iterate */
        trs_par_for(nthreads, nt, 4096, local_step, &J);
        e = sum_energy(nt, en);
        for (v = 0; v < nv; v++) {
            double dx = uv[2 * v] - old[2 * v], dy = uv[2 * v + 1] - old[2 * v + 1];
            if (dx * dx + dy * dy > maxmove2)
                maxmove2 = dx * dx + dy * dy;
        }
        inf.energy_end = e;
        if (e_prev - e <= ARAP_ENERGY_RTOL * e_prev || e <= ARAP_ENERGY_ATOL * area ||
            maxmove2 <= ARAP_TOL * diam * ARAP_TOL * diam)
            inf.converged = 1;
        e_prev = e;
        if (prog) {
            trs_progress sub = trs_progress_sub(prog, 0.5, 1.0);
            rc = trs_progress_report(ctx, &sub, (double)(it + 1) / iters, "refining");
            if (rc)
                goto done;
        }
    }
    inf.flipped_end = flipped;
    if (flipped > 0 || count_nonpositive(nt, tri, uv) > 0) {
        int32_t *vtp = trs_calloc(nv + 1, sizeof *vtp), *vtl = trs_mallocarray(3 * nt, sizeof *vtl);
        if (!vtp || !vtl) {
            trs_mfree(vtp);
            trs_mfree(vtl);
            rc = trs_err(ctx, TRS_ERR_NOMEM, ARAP_WHAT ": out of memory (flip repair)");
            goto done;
        }
        for (t = 0; t < 3 * nt; t++)
            vtp[tri[t] + 1]++;
        for (v = 0; v < nv; v++)
            vtp[v + 1] += vtp[v];
        for (t = 0; t < 3 * nt; t++)
            vtl[vtp[tri[t]]++] = (int32_t)(t / 3);
        for (v = nv; v > 0; v--)
            vtp[v] = vtp[v - 1];
        vtp[0] = 0;
        inf.flipped_end = fix_flips(nv, xyz, nt, tri, uv, vtp, vtl);
        trs_mfree(vtp);
        trs_mfree(vtl);
        inf.energy_end = arap_energy(xyz, nt, tri, uv);
    }
    inf.iterate_s = trs_now_seconds() - t0;
done:
    if (info)
        *info = inf;
    spchol_destroy(f);
    trs_mfree(at);
    trs_mfree(ptr);
    trs_mfree(adj);
    trs_mfree(w);
    trs_mfree(diag);
    trs_mfree(rot);
    trs_mfree(en);
    trs_mfree(b);
    trs_mfree(work);
    trs_mfree(old);
    trs_mfree(cgw);
    return rc;
}
