/* mds.c - classical and landmark multidimensional scaling.
 *
 * Classical MDS (Torgerson 1952, Gower 1966): B = -1/2 J D2 J with
 * J = I - 11^T/n; the embedding is sqrt(lambda_k) v_k for the two largest
 * eigenpairs of B, found by Lanczos iteration with full
 * reorthogonalisation (one O(n^2) product per step) and Rayleigh-Ritz on
 * the tridiagonal matrix (implicit symmetric QR).
 *
 * Landmark MDS (V. de Silva and J. B. Tenenbaum, "Sparse multidimensional
 * scaling using landmark points", 2004): classical MDS of k landmarks
 * chosen by farthest-point sampling on the geodesic distances (the fast
 * marching from each landmark gives the next), then every vertex is placed
 * by distance-based triangulation y = -1/2 L# (delta_x - delta_mean).
 * Memory O(kn).  Landmarks are picked in batches of the thread count so
 * the fast-marching runs go in parallel: the first of a batch is the exact
 * farthest point, the others are farthest with the batch's earlier picks
 * counted by their 3D (lower-bound) distance.
 *
 * Quality on steep terrain.  Unrefined embeddings of both paths can fold
 * a few triangles (bench_flatten: full path 4 of 3,872 at 2k; landmark
 * path 52 of 397,832 at 200k).  That is not the eigensolver (test_mds:
 * residual 1e-12 against an independent centring, other eigenvalues a few
 * percent of lambda_2) but the geodesics themselves: a distance field is
 * creased along its source's cut locus (geodesics round a ridge from
 * both sides), and an embedding linear in d^2 folds there.  Measured at
 * 200k with 8 and 16 farthest-point landmarks: 93-96% of the flipped
 * triangles straddle a crease of some landmark's field (|grad d| < 0.9
 * across the triangle) against 1.5-2.3% of all triangles; more landmarks
 * (more creases) or more accurate distances (sharper creases) do not
 * help.  Flattening's ARAP refinement removes them.
 *
 * GPL-2.0-or-later. */
#include "mds.h"

#include <float.h>
#include <math.h>
#include <string.h>

/** Most Lanczos steps (Krylov dimension) for the top two eigenpairs. */
#define MDS_LANCZOS_MAX 120
/** Lanczos stops when both Ritz residuals are below this times |lambda_1|. */
#define MDS_LANCZOS_TOL 1e-10
/** Steps between convergence checks. */
#define MDS_LANCZOS_CHECK 4
/** Landmarks used when the caller passes 0 ("auto"). */
#define MDS_DEFAULT_LANDMARKS 16
/** Fewest landmarks for a 2D landmark embedding. */
#define MDS_MIN_LANDMARKS 3
/** Auto mode uses the full path (all n fast marchings, Lanczos with a
 *  dense tridiagonal solve per check) up to this many vertices (twice
 *  the default landmark count); above, landmark MDS
 *  (MDS_DEFAULT_LANDMARKS fast marchings).  The full embedding is exact
 *  but only a start for the ARAP refinement, which reaches the same
 *  optimum from either (identical L2 after refinement at 961 and 2,025
 *  vertices; full path 13 ms against 2.4 ms at 169 vertices, 0.79 s
 *  against 0.013 s at 2,025). */
#define MDS_AUTO_FULL_MAX 32
/** Default dense-matrix budget (bytes) when neither caller nor ctx sets one. */
#define MDS_DEFAULT_BUDGET ((size_t)512 << 20)
/** Rows per chunk of the parallel matrix-vector product. */
#define MDS_MATVEC_GRAIN 64

/* ---- small dense symmetric eigen solvers ------------------------------------
 * Householder reduction to tridiagonal form, then the implicit symmetric
 * QR step with Wilkinson's shift (Golub & Van Loan, Matrix Computations,
 * 4th ed., algorithms 8.3.1 and 8.3.2), rotations accumulated into the
 * eigenvectors: about 9 n^3 flops against ~50 n^3 for the cyclic Jacobi
 * this replaced (the 16 x 16 landmark problem of every small parcel was a
 * fifth of flattening 100k small parcels). */

/* Eigen-decomposition of the symmetric tridiagonal matrix with diagonal
 * d[0..n) and off-diagonal e[0..n-1) (e[i] couples i and i+1); z (n x n,
 * row-major) holds an orthogonal matrix on entry and is multiplied on the
 * right by the rotations, so with z = I its columns end as the
 * eigenvectors.  On return d holds the eigenvalues (unsorted). */
static void tridiag_qr(size_t n, double *d, double *e, double *z)
{
    size_t m = n ? n - 1 : 0, i, k, l, steps = 0, cap = 64 * (n + 1);
    while (m > 0) {
        double dd, em, mu, x, zz;
        if (fabs(e[m - 1]) <= DBL_EPSILON * (fabs(d[m - 1]) + fabs(d[m])) ||
            fabs(e[m - 1]) < DBL_MIN || steps >= cap) {
            e[m - 1] = 0;
            m--;
            continue;
        }
        l = m - 1;
        while (l > 0 && fabs(e[l - 1]) > DBL_EPSILON * (fabs(d[l - 1]) + fabs(d[l])) &&
               fabs(e[l - 1]) >= DBL_MIN)
            l--;
        steps++;
        /* Wilkinson's shift: the eigenvalue of the trailing 2 x 2 nearer d[m] */
        dd = 0.5 * (d[m - 1] - d[m]);
        em = e[m - 1];
        mu = d[m] - em * em / (dd + copysign(hypot(dd, em), dd));
        x = d[l] - mu;
        zz = e[l];
        for (k = l; k < m; k++) {
            /* sqrt, not hypot: glibc's overflow-safe hypot cost ~3% of
             * flattening small steep parcels (a 16 x 16 landmark problem
             * per part); x, zz are squared metres, far from overflow */
            double r = sqrt(x * x + zz * zz), c, s, a, b, dk1, cc, ss, cs;
            if (r == 0) {
                c = 1;
                s = 0;
            } else {
                c = x / r;
                s = -zz / r;
            }
            if (k > l)
                e[k - 1] = r; /* the bulge is gone from column k - 1 */
            a = d[k];
            b = e[k];
            dk1 = d[k + 1];
            cc = c * c;
            ss = s * s;
            cs = c * s;
            d[k] = a * cc - 2 * b * cs + dk1 * ss;
            d[k + 1] = a * ss + 2 * b * cs + dk1 * cc;
            e[k] = (a - dk1) * cs + b * (cc - ss);
            if (k + 1 < m) { /* the rotation moves the bulge to (k + 2, k) */
                x = e[k];
                zz = -s * e[k + 1];
                e[k + 1] *= c;
            }
            for (i = 0; i < n; i++) {
                double zi = z[i * n + k], zj = z[i * n + k + 1];
                z[i * n + k] = c * zi - s * zj;
                z[i * n + k + 1] = s * zi + c * zj;
            }
        }
    }
}

/* a: n x n row-major symmetric (destroyed: it ends as scratch); w: the n
 * eigenvalues (unsorted); v: n x n, column j = eigenvector j (row-major:
 * v[i*n + j]).  Needs n doubles of scratch in work. */
void mds_sym_eigen(size_t n, double *a, double *w, double *v, double *work)
{
    size_t i, j, k, r;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            v[i * n + j] = i == j ? 1.0 : 0.0;
    /* Householder: column k below the subdiagonal is zeroed by
     * H = I - beta u u^T, u = x - alpha e_0 (x that column's tail), applied
     * on both sides of the trailing block and accumulated into v */
    for (k = 0; k + 2 < n; k++) {
        size_t m = n - k - 1, o = k + 1;
        double sigma = 0, alpha, beta, kk = 0, *u = work, *p = w;
        for (i = 0; i < m; i++) {
            u[i] = a[(o + i) * n + k];
            sigma += u[i] * u[i];
        }
        if (sigma < DBL_MIN)
            continue;
        alpha = -copysign(sqrt(sigma), u[0]);
        beta = 1.0 / (sigma - alpha * u[0]); /* 2 / (u^T u) */
        u[0] -= alpha;
        for (i = 0; i < m; i++) {
            double sum = 0;
            for (j = 0; j < m; j++)
                sum += a[(o + i) * n + o + j] * u[j];
            p[i] = beta * sum;
            kk += u[i] * p[i];
        }
        kk *= 0.5 * beta;
        for (i = 0; i < m; i++)
            p[i] -= kk * u[i]; /* w = p - K u */
        for (i = 0; i < m; i++)
            for (j = 0; j < m; j++)
                a[(o + i) * n + o + j] -= u[i] * p[j] + p[i] * u[j];
        a[o * n + k] = a[k * n + o] = alpha;
        for (i = 1; i < m; i++)
            a[(o + i) * n + k] = a[k * n + o + i] = 0;
        for (r = 0; r < n; r++) {
            double t = 0;
            for (j = 0; j < m; j++)
                t += v[r * n + o + j] * u[j];
            t *= beta;
            for (j = 0; j < m; j++)
                v[r * n + o + j] -= t * u[j];
        }
    }
    for (i = 0; i < n; i++) {
        w[i] = a[i * n + i];
        work[i] = i + 1 < n ? a[(i + 1) * n + i] : 0;
    }
    tridiag_qr(n, w, work, v);
}

/* Indices of the two largest of w[0..n). */
static void top_two(size_t n, const double *w, size_t *i1, size_t *i2)
{
    size_t i;
    *i1 = 0;
    *i2 = n > 1 ? 1 : 0;
    if (n > 1 && w[1] > w[0])
        *i1 = 1, *i2 = 0;
    for (i = 2; i < n; i++) {
        if (w[i] > w[*i1]) {
            *i2 = *i1;
            *i1 = i;
        } else if (w[i] > w[*i2]) {
            *i2 = i;
        }
    }
}

/* ---- classical MDS ------------------------------------------------------ */

typedef struct matvec_job {
    const double *b;
    const double *x;
    double *y;
    size_t n;
} matvec_job;

static void matvec_rows(void *user, size_t r0, size_t r1, int worker)
{
    matvec_job *j = user;
    size_t r, c, n = j->n;
    (void)worker;
    for (r = r0; r < r1; r++) {
        const double *row = j->b + r * n;
        double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
        for (c = 0; c + 4 <= n; c += 4) {
            s0 += row[c] * j->x[c];
            s1 += row[c + 1] * j->x[c + 1];
            s2 += row[c + 2] * j->x[c + 2];
            s3 += row[c + 3] * j->x[c + 3];
        }
        for (; c < n; c++)
            s0 += row[c] * j->x[c];
        j->y[r] = (s0 + s1) + (s2 + s3);
    }
}

static double dot(size_t n, const double *a, const double *b)
{
    double s = 0;
    size_t i;
    for (i = 0; i < n; i++)
        s += a[i] * b[i];
    return s;
}

/* Top two eigenpairs of the symmetric n x n matrix b by Lanczos; writes
 * sqrt(max(lambda,0)) * v into xy (2 per point). */
static int lanczos_top2(trs_ctx *ctx, size_t n, const double *b, double *xy, int nthreads)
{
    size_t mmax = TRS_MIN(n, (size_t)MDS_LANCZOS_MAX), m = 0, i, j, k;
    double *q = NULL, *w = NULL, *alpha = NULL, *beta = NULL, *t = NULL, *ev = NULL, *ew = NULL;
    double lam[2] = {0, 0};
    size_t sel[2] = {0, 0};
    int rc = TRS_OK, converged = 0;
    matvec_job mj;
    uint64_t seed = 0x243f6a8885a308d3ULL;
    q = trs_mallocarray((mmax + 1) * n, sizeof *q);
    w = trs_mallocarray(n, sizeof *w);
    alpha = trs_mallocarray(mmax + 1, sizeof *alpha);
    beta = trs_mallocarray(mmax + 2, sizeof *beta);
    t = trs_mallocarray(mmax * mmax, sizeof *t);
    ev = trs_mallocarray(mmax * mmax, sizeof *ev);
    ew = trs_mallocarray(mmax, sizeof *ew);
    if (!q || !w || !alpha || !beta || !t || !ev || !ew) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "flattening (classical MDS): out of memory (n = %zu)", n);
        goto done;
    }
    /* deterministic pseudo-random start vector */
    {
        double nr;
        for (i = 0; i < n; i++) {
            uint64_t z = (seed += 0x9e3779b97f4a7c15ULL);
            z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
            z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
            z ^= z >> 31;
            q[i] = (double)(z >> 11) / 9007199254740992.0 - 0.5;
        }
        nr = sqrt(dot(n, q, q));
        for (i = 0; i < n; i++)
            q[i] /= nr;
    }
    mj.b = b;
    mj.n = n;
    beta[0] = 0;
    for (j = 0; j < mmax; j++) {
        double *qj = q + j * n, nb;
        mj.x = qj;
        mj.y = w;
        trs_par_for(nthreads, n, MDS_MATVEC_GRAIN, matvec_rows, &mj);
        alpha[j] = dot(n, qj, w);
        /* full reorthogonalisation, twice (Kahan's "twice is enough") */
        for (k = 0; k < 2; k++)
            for (i = 0; i <= j; i++) {
                double c = dot(n, q + i * n, w);
                double *qi = q + i * n;
                size_t r;
                for (r = 0; r < n; r++)
                    w[r] -= c * qi[r];
            }
        nb = sqrt(dot(n, w, w));
        beta[j + 1] = nb;
        m = j + 1;
        if ((m % MDS_LANCZOS_CHECK == 0) || m == mmax || nb <= 1e-13 * fabs(alpha[0]) + 1e-300) {
            double scale, r1, r2;
            for (i = 0; i < m; i++) {
                size_t c2;
                ew[i] = alpha[i];
                t[i] = i + 1 < m ? beta[i + 1] : 0;
                for (c2 = 0; c2 < m; c2++)
                    ev[i * m + c2] = i == c2 ? 1.0 : 0.0;
            }
            tridiag_qr(m, ew, t, ev);
            top_two(m, ew, &sel[0], &sel[1]);
            lam[0] = ew[sel[0]];
            lam[1] = m > 1 ? ew[sel[1]] : 0;
            scale = TRS_MAX(fabs(lam[0]), 1e-300);
            r1 = nb * fabs(ev[(m - 1) * m + sel[0]]);
            r2 = m > 1 ? nb * fabs(ev[(m - 1) * m + sel[1]]) : 0;
            if ((r1 <= MDS_LANCZOS_TOL * scale && r2 <= MDS_LANCZOS_TOL * scale) ||
                nb <= 1e-13 * fabs(alpha[0]) + 1e-300) {
                converged = 1;
                break;
            }
        }
        if (j + 1 < mmax)
            for (i = 0; i < n; i++)
                q[(j + 1) * n + i] = w[i] / nb;
    }
    if (!converged && m < 2) {
        rc = trs_err(ctx, TRS_ERR_NUMERIC, "flattening (classical MDS): the Lanczos eigensolver did not converge");
        goto done;
    }
    /* Ritz vectors: xy[:,d] = sqrt(lambda_d) * Q s_d */
    for (k = 0; k < 2; k++) {
        double sc = (k < m && lam[k] > 0) ? sqrt(lam[k]) : 0;
        for (i = 0; i < n; i++) {
            double s = 0;
            if (k < m)
                for (j = 0; j < m; j++)
                    s += q[j * n + i] * ev[j * m + sel[k]];
            xy[2 * i + k] = sc * s;
        }
    }
done:
    trs_mfree(q);
    trs_mfree(w);
    trs_mfree(alpha);
    trs_mfree(beta);
    trs_mfree(t);
    trs_mfree(ev);
    trs_mfree(ew);
    return rc;
}

/* Symmetrise and double-centre in place: B = -1/2 J D2 J. */
static int double_centre(trs_ctx *ctx, size_t n, double *d2)
{
    double *rm = trs_mallocarray(n, sizeof *rm), g = 0;
    size_t i, j;
    if (!rm)
        return trs_err(ctx, TRS_ERR_NOMEM, "flattening (classical MDS): out of memory (n = %zu)", n);
    for (i = 0; i < n; i++)
        for (j = i + 1; j < n; j++) {
            double s = 0.5 * (d2[i * n + j] + d2[j * n + i]);
            d2[i * n + j] = d2[j * n + i] = s;
        }
    for (i = 0; i < n; i++) {
        double s = 0;
        d2[i * n + i] = 0;
        for (j = 0; j < n; j++)
            s += d2[i * n + j];
        rm[i] = s / (double)n;
        g += rm[i];
    }
    g /= (double)n;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            d2[i * n + j] = -0.5 * (d2[i * n + j] - rm[i] - rm[j] + g);
    trs_mfree(rm);
    return TRS_OK;
}

static int classical_threads(trs_ctx *ctx, size_t n, double *d2, double *xy, int nthreads)
{
    size_t i;
    int rc;
    if (!d2 || !xy)
        return trs_err(ctx, TRS_ERR_MISUSE, "mds_classical: NULL array");
    if (n == 0)
        return TRS_OK;
    for (i = 0; i < n * n; i++)
        if (!isfinite(d2[i]))
            return trs_err(ctx, TRS_ERR_INPUT, "flattening (classical MDS): geodesic distance %zu-%zu is not finite",
                           i / n, i % n);
    if (n == 1) {
        xy[0] = xy[1] = 0;
        return TRS_OK;
    }
    rc = double_centre(ctx, n, d2);
    if (rc)
        return rc;
    return lanczos_top2(ctx, n, d2, xy, nthreads);
}

int mds_classical(trs_ctx *ctx, size_t n, double *d2, double *xy)
{
    return classical_threads(ctx, n, d2, xy, trs_ctx_nthreads(ctx));
}

/* ---- mesh embedding ------------------------------------------------------ */

static int full_path(trs_ctx *ctx, const fmm_mesh *m, size_t nv, int nthreads, double *xy,
                     trs_progress *prog)
{
    double *d = trs_mallocarray(nv * nv, sizeof *d);
    int32_t *src = trs_mallocarray(nv, sizeof *src);
    trs_progress sub = {0};
    size_t i;
    int rc;
    if (!d || !src) {
        trs_mfree(d);
        trs_mfree(src);
        return trs_err(ctx, TRS_ERR_NOMEM, "flattening (MDS): out of memory (%zu x %zu distances)",
                       nv, nv);
    }
    for (i = 0; i < nv; i++)
        src[i] = (int32_t)i;
    if (prog)
        sub = trs_progress_sub(prog, 0.0, 0.9);
    rc = fmm_distances(ctx, m, nv, src, d, nthreads, prog ? &sub : NULL);
    trs_mfree(src);
    if (rc) {
        trs_mfree(d);
        return rc;
    }
    for (i = 0; i < nv * nv; i++) {
        if (!isfinite(d[i])) {
            trs_mfree(d);
            return trs_err(ctx, TRS_ERR_INPUT,
                           "flattening (MDS): the surface is not connected (vertex %zu cannot reach %zu)",
                           i / nv, i % nv);
        }
        d[i] *= d[i];
    }
    rc = classical_threads(ctx, nv, d, xy, nthreads);
    trs_mfree(d);
    if (!rc && prog)
        rc = trs_progress_report(ctx, prog, 1.0, "embedding");
    return rc;
}

typedef struct lmds_place {
    const double *rows; /* k x nv distances */
    const double *lsharp; /* 2 x k */
    const double *dmean;  /* k */
    size_t k, nv;
    double *xy;
} lmds_place;

static void place_points(void *user, size_t b, size_t e, int worker)
{
    lmds_place *p = user;
    size_t v, j;
    (void)worker;
    for (v = b; v < e; v++) {
        double y0 = 0, y1 = 0;
        for (j = 0; j < p->k; j++) {
            double d = p->rows[j * p->nv + v];
            double dd = d * d - p->dmean[j];
            y0 += p->lsharp[j] * dd;
            y1 += p->lsharp[p->k + j] * dd;
        }
        p->xy[2 * v] = -0.5 * y0;
        p->xy[2 * v + 1] = -0.5 * y1;
    }
}

static int landmark_path(trs_ctx *ctx, const fmm_mesh *m, size_t nv,
                         size_t k, int nthreads, double *xy, trs_progress *prog)
{
    double *rows = NULL, *mind = NULL, *lb = NULL, *bk = NULL, *ev = NULL, *ew = NULL;
    double lsharp[2 * 1024], *dmean = NULL;
    int32_t *lm = NULL, batch[64];
    size_t nl = 0, i, j, v;
    int rc = TRS_OK, nb, b;
    const double *xyz = fmm_mesh_xyz(m);
    if (k > 1024)
        k = 1024;
    rows = trs_mallocarray(k * nv, sizeof *rows);
    mind = trs_mallocarray(nv, sizeof *mind);
    lb = trs_mallocarray(nv, sizeof *lb);
    lm = trs_mallocarray(k, sizeof *lm);
    bk = trs_mallocarray(k * k, sizeof *bk);
    ev = trs_mallocarray(k * k, sizeof *ev);
    ew = trs_mallocarray(2 * k, sizeof *ew); /* eigenvalues, then the solver's scratch */
    dmean = trs_mallocarray(k, sizeof *dmean);
    if (!rows || !mind || !lb || !lm || !bk || !ev || !ew || !dmean) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "flattening (landmark MDS): out of memory (%zu landmarks x %zu)", k,
                     nv);
        goto done;
    }
    /* first landmark: the farthest vertex from vertex 0 */
    batch[0] = 0;
    rc = fmm_distances(ctx, m, 1, batch, rows, 1, NULL);
    if (rc)
        goto done;
    {
        size_t best = 0;
        for (v = 0; v < nv; v++) {
            if (!isfinite(rows[v])) {
                rc = trs_err(ctx, TRS_ERR_INPUT,
                             "flattening (MDS): the surface is not connected (vertex 0 cannot reach %zu)",
                             v);
                goto done;
            }
            if (rows[v] > rows[best])
                best = v;
        }
        lm[0] = (int32_t)best;
    }
    rc = fmm_distances(ctx, m, 1, lm, rows, 1, NULL);
    if (rc)
        goto done;
    nl = 1;
    for (v = 0; v < nv; v++)
        mind[v] = rows[v];
    nb = nthreads < 1 ? 1 : TRS_MIN(nthreads, 64);
    while (nl < k) {
        /* a batch of up to nb new landmarks */
        int want = (int)TRS_MIN((size_t)nb, k - nl);
        for (v = 0; v < nv; v++)
            lb[v] = mind[v];
        for (b = 0; b < want; b++) {
            size_t best = 0;
            for (v = 0; v < nv; v++)
                if (lb[v] > lb[best])
                    best = v;
            if (!(lb[best] > 0))
                break; /* every vertex is a landmark (or coincides with one) */
            batch[b] = (int32_t)best;
            lb[best] = 0;
            /* later picks of this batch count this one by the 3D distance,
             * a lower bound of the geodesic one */
            if (b + 1 < want) {
                const double *pb = xyz + 3 * best;
                for (v = 0; v < nv; v++) {
                    const double *pv = xyz + 3 * v;
                    double dx = pv[0] - pb[0], dy = pv[1] - pb[1], dz = pv[2] - pb[2];
                    double e = sqrt(dx * dx + dy * dy + dz * dz);
                    if (e < lb[v])
                        lb[v] = e;
                }
            }
        }
        if (b == 0)
            break;
        rc = fmm_distances(ctx, m, (size_t)b, batch, rows + nl * nv, nthreads, NULL);
        if (rc)
            goto done;
        for (i = 0; i < (size_t)b; i++) {
            const double *r = rows + (nl + i) * nv;
            lm[nl + i] = batch[i];
            for (v = 0; v < nv; v++)
                if (r[v] < mind[v])
                    mind[v] = r[v];
        }
        nl += (size_t)b;
        if (prog) {
            rc = trs_progress_report(ctx, prog, 0.9 * (double)nl / (double)k, "landmark distances");
            if (rc)
                goto done;
        }
    }
    if (nl < MDS_MIN_LANDMARKS) {
        /* (nearly) all vertices coincide with the landmarks found: a 1D
         * embedding along the first landmark's distances is exact enough */
        for (v = 0; v < nv; v++) {
            xy[2 * v] = rows[v];
            xy[2 * v + 1] = 0;
        }
        goto done;
    }
    /* classical MDS of the landmarks */
    for (i = 0; i < nl; i++)
        for (j = 0; j < nl; j++) {
            double a = rows[i * nv + lm[j]], c = rows[j * nv + lm[i]];
            bk[i * nl + j] = 0.25 * (a + c) * (a + c);
        }
    for (j = 0; j < nl; j++) {
        double s = 0;
        for (i = 0; i < nl; i++)
            s += bk[i * nl + j];
        dmean[j] = s / (double)nl;
    }
    rc = double_centre(ctx, nl, bk);
    if (rc)
        goto done;
    mds_sym_eigen(nl, bk, ew, ev, ew + k);
    {
        size_t s1, s2, d;
        top_two(nl, ew, &s1, &s2);
        for (d = 0; d < 2; d++) {
            size_t s = d == 0 ? s1 : s2;
            double l = ew[s];
            for (j = 0; j < nl; j++)
                lsharp[d * nl + j] = l > 0 ? ev[j * nl + s] / sqrt(l) : 0;
        }
    }
    {
        lmds_place p;
        p.rows = rows;
        p.lsharp = lsharp;
        p.dmean = dmean;
        p.k = nl;
        p.nv = nv;
        p.xy = xy;
        trs_par_for(nthreads, nv, 4096, place_points, &p);
    }
    if (prog)
        rc = trs_progress_report(ctx, prog, 1.0, "embedding");
done:
    trs_mfree(rows);
    trs_mfree(mind);
    trs_mfree(lb);
    trs_mfree(lm);
    trs_mfree(bk);
    trs_mfree(ev);
    trs_mfree(ew);
    trs_mfree(dmean);
    return rc;
}

int mds_embed_mesh(trs_ctx *ctx, const fmm_mesh *m, size_t nv, size_t mem_budget,
                   size_t landmarks, int nthreads, double *xy, trs_progress *prog)
{
    size_t budget = mem_budget ? mem_budget : (ctx && ctx->mem_budget ? ctx->mem_budget
                                                                      : MDS_DEFAULT_BUDGET);
    int full;
    if (!m || !xy)
        return trs_err(ctx, TRS_ERR_MISUSE, "mds_embed_mesh: NULL argument");
    if (nv != fmm_mesh_vertices(m))
        return trs_err(ctx, TRS_ERR_MISUSE, "mds_embed_mesh: nv %zu does not match the mesh (%zu)",
                       nv, fmm_mesh_vertices(m));
    if (nthreads < 1)
        nthreads = 1;
    if (nv == 0)
        return TRS_OK;
    if (nv == 1) {
        xy[0] = xy[1] = 0;
        return TRS_OK;
    }
    full = (landmarks == MDS_LANDMARKS_FULL || (landmarks == 0 && nv <= MDS_AUTO_FULL_MAX)) &&
           nv <= budget / sizeof(double) / nv;
    if (landmarks == MDS_LANDMARKS_FULL)
        landmarks = 0;
    if (!full && nv <= 2 * TRS_MAX(landmarks ? landmarks : (size_t)MDS_DEFAULT_LANDMARKS,
                                   (size_t)MDS_MIN_LANDMARKS) &&
        nv <= budget / sizeof(double) / nv)
        full = 1; /* fewer vertices than landmarks would need: exact is cheaper */
    if (full)
        return full_path(ctx, m, nv, nthreads, xy, prog);
    {
        size_t k = landmarks ? landmarks : MDS_DEFAULT_LANDMARKS;
        size_t kmax = budget / sizeof(double) / nv;
        if (k > kmax)
            k = kmax;
        if (k > nv)
            k = nv;
        if (k < MDS_MIN_LANDMARKS)
            k = TRS_MIN((size_t)MDS_MIN_LANDMARKS, nv);
        return landmark_path(ctx, m, nv, k, nthreads, xy, prog);
    }
}
