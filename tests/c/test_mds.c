/* test_mds.c - classical and landmark MDS (core/src/mds.c).
 *
 * Ground truth: (1) points with known planar coordinates (their distance
 * matrix is Euclidean, so classical MDS must recover them up to a rigid
 * motion); (2) the top eigenpairs of B = -1/2 J D2 J from an independent
 * dense cyclic-Jacobi solve written here (the library uses Lanczos);
 * (3) developable meshes whose exact unfolding is known.
 * GPL-2.0-or-later. */
#include "fmm.h"
#include "geo_meshgen.h"
#include "mds.h"
#include "tcheck.h"
#include "terrascene.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Dense symmetric eigen solver (cyclic Jacobi), eigenvalues only +
 * vectors; independent of the library's Lanczos. */
static void dense_eig(size_t n, double *a, double *w, double *v)
{
    size_t i, j, k;
    int sweep;
    for (i = 0; i < n * n; i++)
        v[i] = 0;
    for (i = 0; i < n; i++)
        v[i * n + i] = 1;
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0;
        for (i = 0; i < n; i++)
            for (j = i + 1; j < n; j++)
                off += a[i * n + j] * a[i * n + j];
        if (off < 1e-26)
            break;
        for (i = 0; i < n; i++)
            for (j = i + 1; j < n; j++) {
                double apq = a[i * n + j], th, t, c, s;
                if (apq == 0)
                    continue;
                th = (a[j * n + j] - a[i * n + i]) / (2 * apq);
                t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1));
                c = 1 / sqrt(t * t + 1);
                s = t * c;
                for (k = 0; k < n; k++) {
                    double x = a[k * n + i], y = a[k * n + j];
                    a[k * n + i] = c * x - s * y;
                    a[k * n + j] = s * x + c * y;
                }
                for (k = 0; k < n; k++) {
                    double x = a[i * n + k], y = a[j * n + k];
                    a[i * n + k] = c * x - s * y;
                    a[j * n + k] = s * x + c * y;
                }
                for (k = 0; k < n; k++) {
                    double x = v[k * n + i], y = v[k * n + j];
                    v[k * n + i] = c * x - s * y;
                    v[k * n + j] = s * x + c * y;
                }
            }
    }
    for (i = 0; i < n; i++)
        w[i] = a[i * n + i];
}

/* RMS distance between a and b (n 2D points) after the best rigid motion
 * (rotation and translation, reflection allowed). */
static double procrustes_rms(size_t n, const double *a, const double *b)
{
    double ca[2] = {0, 0}, cb[2] = {0, 0}, best = INFINITY;
    size_t i;
    int refl;
    for (i = 0; i < n; i++) {
        ca[0] += a[2 * i], ca[1] += a[2 * i + 1];
        cb[0] += b[2 * i], cb[1] += b[2 * i + 1];
    }
    ca[0] /= (double)n, ca[1] /= (double)n, cb[0] /= (double)n, cb[1] /= (double)n;
    for (refl = 0; refl < 2; refl++) {
        double sd = 0, sc = 0, th, c, s, e = 0;
        for (i = 0; i < n; i++) {
            double ax = a[2 * i] - ca[0], ay = (a[2 * i + 1] - ca[1]) * (refl ? -1 : 1);
            double bx = b[2 * i] - cb[0], by = b[2 * i + 1] - cb[1];
            sd += ax * bx + ay * by;
            sc += ax * by - ay * bx;
        }
        th = atan2(sc, sd);
        c = cos(th), s = sin(th);
        for (i = 0; i < n; i++) {
            double ax = a[2 * i] - ca[0], ay = (a[2 * i + 1] - ca[1]) * (refl ? -1 : 1);
            double bx = b[2 * i] - cb[0], by = b[2 * i + 1] - cb[1];
            double rx = c * ax - s * ay, ry = s * ax + c * ay;
            e += (rx - bx) * (rx - bx) + (ry - by) * (ry - by);
        }
        e = sqrt(e / (double)n);
        if (e < best)
            best = e;
    }
    return best;
}

static double diameter2d(size_t n, const double *p)
{
    double mn[2] = {INFINITY, INFINITY}, mx[2] = {-INFINITY, -INFINITY};
    size_t i;
    for (i = 0; i < n; i++) {
        mn[0] = fmin(mn[0], p[2 * i]), mx[0] = fmax(mx[0], p[2 * i]);
        mn[1] = fmin(mn[1], p[2 * i + 1]), mx[1] = fmax(mx[1], p[2 * i + 1]);
    }
    return hypot(mx[0] - mn[0], mx[1] - mn[1]);
}

typedef struct terr_map {
    double h;
} terr_map;

static void map_terr(void *u, double s, double t, double *p)
{
    terr_map *tm = u;
    p[0] = s * tm->h;
    p[1] = t * tm->h;
    p[2] = 4.0 * sin(0.9 * p[0] + 0.4) * cos(0.55 * p[1]) + 2.0 * sin(1.3 * p[1]);
}

TEST(mds_classical_recovers_planar_points)
{
    size_t n = 150, i, j;
    double *p = malloc(2 * n * sizeof *p), *d2 = malloc(n * n * sizeof *d2),
           *xy = malloc(2 * n * sizeof *xy);
    uint64_t seed = 42;
    trs_ctx *ctx = NULL;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    for (i = 0; i < n; i++) {
        p[2 * i] = 400000 + 300 * gm_unif(&seed); /* UTM-like values */
        p[2 * i + 1] = 3600000 + 100 * gm_unif(&seed);
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double dx = p[2 * i] - p[2 * j], dy = p[2 * i + 1] - p[2 * j + 1];
            d2[i * n + j] = dx * dx + dy * dy;
        }
    CHECK_EQ_INT(mds_classical(ctx, n, d2, xy), TRS_OK);
    {
        double e = procrustes_rms(n, xy, p);
        printf("  planar points: rms after rigid fit %.3e m (extent 300 m)\n", e);
        CHECK(e < 1e-6);
    }
    trs_ctx_destroy(ctx);
    free(p), free(d2), free(xy);
}

TEST(mds_lanczos_matches_dense_eigensolver)
{
    /* non-Euclidean distances (geodesics on a sphere cap): B has negative
     * eigenvalues too; the top two must match the dense solve */
    gm_mesh g;
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    size_t n, i, j;
    int32_t *src;
    double *d, *d2, *b, *w, *v, *xy, rm, gm;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    {
        /* 15 x 15 steep terrain: generic spectrum with a clear gap */
        static terr_map tm = {1.0};
        gm_param_grid(15, 15, 1, 2, 9, map_terr, &tm, &g, NULL);
    }
    n = g.nv;
    src = malloc(n * sizeof *src);
    d = malloc(n * n * sizeof *d);
    d2 = malloc(n * n * sizeof *d2);
    b = malloc(n * n * sizeof *b);
    w = malloc(n * sizeof *w);
    v = malloc(n * n * sizeof *v);
    xy = malloc(2 * n * sizeof *xy);
    for (i = 0; i < n; i++)
        src[i] = (int32_t)i;
    CHECK_EQ_INT(fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m), TRS_OK);
    CHECK_EQ_INT(fmm_distances(ctx, m, n, src, d, 2, NULL), TRS_OK);
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double s = 0.5 * (d[i * n + j] + d[j * n + i]);
            d2[i * n + j] = s * s;
        }
    /* independent double centring + dense eigen */
    gm = 0;
    for (i = 0; i < n * n; i++)
        gm += d2[i];
    gm /= (double)(n * n);
    for (i = 0; i < n; i++) {
        rm = 0;
        for (j = 0; j < n; j++)
            rm += d2[i * n + j];
        w[i] = rm / (double)n;
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            b[i * n + j] = -0.5 * (d2[i * n + j] - w[i] - w[j] + gm);
    {
        double *bb = malloc(n * n * sizeof *bb), l1 = -INFINITY, l2 = -INFINITY, lneg = 0;
        size_t i1 = 0, i2 = 0;
        memcpy(bb, b, n * n * sizeof *bb);
        dense_eig(n, bb, w, v);
        for (i = 0; i < n; i++) {
            if (w[i] > l1)
                l2 = l1, i2 = i1, l1 = w[i], i1 = i;
            else if (w[i] > l2)
                l2 = w[i], i2 = i;
            if (w[i] < lneg)
                lneg = w[i];
        }
        CHECK(lneg < 0); /* really non-Euclidean */
        CHECK_EQ_INT(mds_classical(ctx, n, d2, xy), TRS_OK);
        /* eigenvalues from the embedding: lambda_k = sum xy_k^2 */
        {
            double s1 = 0, s2 = 0, c1 = 0, c2 = 0;
            for (i = 0; i < n; i++) {
                s1 += xy[2 * i] * xy[2 * i];
                s2 += xy[2 * i + 1] * xy[2 * i + 1];
                c1 += xy[2 * i] * v[i * n + i1];
                c2 += xy[2 * i + 1] * v[i * n + i2];
            }
            printf("  lanczos: lambda %.10g %.10g, dense: %.10g %.10g (most negative %.4g)\n", s1, s2,
                   l1, l2, lneg);
            CHECK_NEAR(s1, l1, 1e-8 * l1);
            CHECK_NEAR(s2, l2, 1e-8 * l1);
            /* eigenvectors agree up to sign */
            CHECK_NEAR(fabs(c1), sqrt(l1), 1e-6 * sqrt(l1));
            CHECK_NEAR(fabs(c2), sqrt(l2), 1e-5 * sqrt(l1));
        }
        free(bb);
    }
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    gm_free(&g);
    free(src), free(d), free(d2), free(b), free(w), free(v), free(xy);
}

TEST(mds_dense_eigensolver_residuals)
{
    /* A v = lambda v and V^T V = I, checked directly, on random symmetric
     * matrices, the identity (every eigenvalue repeated), zero, rank 2
     * (a double eigenvalue 0 of multiplicity n - 2) and near-diagonal
     * ones, n = 1..33; and the spectrum of the path graph's Laplacian-like
     * matrix tridiag(-1, 2, -1), lambda_k = 2 - 2 cos(k pi / (n + 1)) */
    static double a[33 * 33], a0[33 * 33], w[33], v[33 * 33], work[33];
    double worst = 0, worst_orth = 0, worst_spec = 0;
    size_t n, i, j, k;
    int trial;
    unsigned seed = 12345;
    for (trial = 0; trial < 600; trial++) {
        int kind = trial % 6;
        double scale = 0, p[33], q[33];
        n = 1 + (size_t)trial % 33;
        for (i = 0; i < n; i++) {
            seed = seed * 1103515245u + 12345u;
            p[i] = (double)(seed >> 8) / 8388608.0 - 1.0;
            seed = seed * 1103515245u + 12345u;
            q[i] = (double)(seed >> 8) / 8388608.0 - 1.0;
        }
        for (i = 0; i < n; i++)
            for (j = 0; j <= i; j++) {
                double x;
                seed = seed * 1103515245u + 12345u;
                x = (double)(seed >> 8) / 8388608.0 - 1.0;
                if (kind == 1)
                    x = i == j;
                else if (kind == 2)
                    x = 0;
                else if (kind == 3)
                    x = p[i] * p[j] + q[i] * q[j];
                else if (kind == 4)
                    x = i == j ? 1.0 + 1e-9 * (double)i : 1e-12 * x;
                else if (kind == 5)
                    x = i == j ? 2.0 : (i == j + 1 ? -1.0 : 0.0);
                a[i * n + j] = a[j * n + i] = x;
            }
        memcpy(a0, a, n * n * sizeof *a);
        for (i = 0; i < n * n; i++)
            scale = scale > fabs(a0[i]) ? scale : fabs(a0[i]);
        mds_sym_eigen(n, a, w, v, work);
        for (k = 0; k < n; k++) {
            double r = 0;
            for (i = 0; i < n; i++) {
                double s = -w[k] * v[i * n + k];
                for (j = 0; j < n; j++)
                    s += a0[i * n + j] * v[j * n + k];
                r += s * s;
            }
            if (scale > 0 && sqrt(r) / scale > worst)
                worst = sqrt(r) / scale;
            for (j = 0; j < n; j++) {
                double s = 0;
                for (i = 0; i < n; i++)
                    s += v[i * n + k] * v[i * n + j];
                s -= k == j;
                worst_orth = fabs(s) > worst_orth ? fabs(s) : worst_orth;
            }
        }
        if (kind == 5) { /* every analytic eigenvalue is found */
            for (k = 1; k <= n; k++) {
                double want = 2 - 2 * cos((double)k * 3.14159265358979323846 / (double)(n + 1)), best = 1e300;
                for (i = 0; i < n; i++)
                    best = fabs(w[i] - want) < best ? fabs(w[i] - want) : best;
                worst_spec = best > worst_spec ? best : worst_spec;
            }
        }
    }
    printf("  dense eigensolver: residual %.2e, orthonormality %.2e, path spectrum %.2e\n", worst,
           worst_orth, worst_spec);
    CHECK(worst < 1e-12);
    CHECK(worst_orth < 1e-12);
    CHECK(worst_spec < 1e-12);
}

TEST(mds_degenerate_inputs)
{
    trs_ctx *ctx = NULL;
    double d2[9] = {0, 4, 16, 4, 0, 4, 16, 4, 0}, xy[6];
    double one[1] = {0};
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    /* three collinear points: second coordinate 0 */
    CHECK_EQ_INT(mds_classical(ctx, 3, d2, xy), TRS_OK);
    CHECK_NEAR(fabs(xy[0] - xy[4]), 4, 1e-9);
    CHECK_NEAR(xy[1], 0, 1e-6);
    CHECK_NEAR(xy[5], 0, 1e-6);
    CHECK_EQ_INT(mds_classical(ctx, 1, one, xy), TRS_OK);
    CHECK(xy[0] == 0 && xy[1] == 0);
    /* identical points */
    memset(d2, 0, sizeof d2);
    CHECK_EQ_INT(mds_classical(ctx, 3, d2, xy), TRS_OK);
    CHECK(fabs(xy[0]) + fabs(xy[2]) + fabs(xy[4]) < 1e-12);
    d2[1] = INFINITY;
    CHECK_EQ_INT(mds_classical(ctx, 3, d2, xy), TRS_ERR_INPUT);
    trs_ctx_destroy(ctx);
}

static void fold_mesh(gm_mesh *g, double ds)
{
    static const double len[] = {4, 6, 6, 4};
    static const double deg[] = {0, 40, -40, 0};
    gm_fold(4, len, deg, ds, (size_t)llround(12 / ds), ds, 0.3, 77, g);
}

static void embed_check(const char *what, size_t mem_budget, size_t landmarks, double ds,
                        double tol_frac, double *rel_out)
{
    gm_mesh g;
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    double *xy, e, diam;
    double t0;
    fold_mesh(&g, ds);
    xy = malloc(2 * g.nv * sizeof *xy);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m), TRS_OK);
    t0 = trs_now_seconds();
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, g.nv, mem_budget, landmarks, 2, xy, NULL), TRS_OK);
    t0 = trs_now_seconds() - t0;
    e = procrustes_rms(g.nv, xy, g.uv);
    diam = diameter2d(g.nv, g.uv);
    printf("  %s: %zu vertices, rms vs exact unfolding %.3e of the diameter (%.3f s)\n", what,
           g.nv, e / diam, t0);
    CHECK_MSG(e / diam < tol_frac, "%s: %g", what, e / diam);
    if (rel_out)
        *rel_out = e / diam;
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(xy);
    gm_free(&g);
}

TEST(mds_embed_full_matches_exact_unfolding)
{
    embed_check("full", 0, MDS_LANDMARKS_FULL, 0.5, 0.01, NULL);
}

TEST(mds_embed_landmark_matches_exact_unfolding)
{
    /* a budget too small for n x n forces landmarks automatically */
    embed_check("landmark (auto, small budget)", (size_t)1 << 20, 0, 0.25, 0.01, NULL);
    embed_check("landmark (forced 12)", 0, 12, 0.5, 0.01, NULL);
}

/* Steep jittered terrain like bench_flatten's (ridges with slopes to ~70
 * degrees whose crests meander): side L metres, n x n cells. */
static void steep_terrain(int n, double L, size_t *nv, double **xyz, size_t *nt, int32_t **tri)
{
    int i, j;
    size_t k = 0;
    *nv = (size_t)(n + 1) * (size_t)(n + 1);
    *nt = 2 * (size_t)n * (size_t)n;
    *xyz = malloc(3 * *nv * sizeof **xyz);
    *tri = malloc(3 * *nt * sizeof **tri);
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            double *p = *xyz + 3 * ((size_t)j * (size_t)(n + 1) + (size_t)i);
            double x = L * i / n + 0.3 * L / n * sin(7.1 * i + 3.3 * j);
            double y = L * j / n + 0.3 * L / n * cos(5.3 * i - 2.7 * j);
            p[0] = x;
            p[1] = y;
            p[2] = L * (0.15 * sin(2 * TRS_PI * (x + 0.03 * L * sin(2 * TRS_PI * y / L)) / (0.3 * L)) +
                        0.1 * y / L);
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
            int32_t t1[6] = {a, b, c, a, c, d}, t2[6] = {a, b, d, b, c, d};
            memcpy(*tri + k, (i + j) % 2 ? t1 : t2, sizeof t1);
            k += 6;
        }
}

/* L2 stretch of an embedding, mirrored first if it is mirrored as a whole
 * (as flatten does) */
static double embed_l2(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                       double *xy, size_t *flipped)
{
    trs_distortion d;
    double a = 0;
    size_t t, v;
    for (t = 0; t < nt; t++) {
        const int32_t *q = tri + 3 * t;
        a += (xy[2 * q[1]] - xy[2 * q[0]]) * (xy[2 * q[2] + 1] - xy[2 * q[0] + 1]) -
             (xy[2 * q[2]] - xy[2 * q[0]]) * (xy[2 * q[1] + 1] - xy[2 * q[0] + 1]);
    }
    if (a < 0)
        for (v = 0; v < nv; v++)
            xy[2 * v] = -xy[2 * v];
    CHECK_EQ_INT(trs_mesh_distortion(ctx, nv, xyz, nt, tri, xy, &d), TRS_OK);
    *flipped = d.flipped;
    return d.l2_stretch;
}

TEST(mds_full_path_on_steep_terrain_is_the_true_top_pair)
{
    /* The full path's folds on steep terrain (bench_flatten: 4 flipped
     * triangles at 2k) are not an eigensolver artefact: on the same kind
     * of surface the embedding's columns are eigenvectors of B (computed
     * here independently: own symmetrisation and double centring) to
     * 1e-10, orthogonal, and no other eigenvalue comes near lambda_2
     * (bounded through the Frobenius norm of B). */
    trs_ctx *ctx = NULL;
    fmm_mesh *m = NULL;
    size_t nv, nt, i, j;
    double *xyz, *d, *d2, *b, *xy, *x3, lam[2], l3 = 0, c12 = 0, rm_g = 0;
    int32_t *tri, *src;
    int k;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    steep_terrain(30, 150.0, &nv, &xyz, &nt, &tri);
    src = malloc(nv * sizeof *src);
    d = malloc(nv * nv * sizeof *d);
    d2 = malloc(nv * nv * sizeof *d2);
    b = malloc(nv * nv * sizeof *b);
    xy = malloc(2 * nv * sizeof *xy);
    x3 = malloc(nv * sizeof *x3);
    for (i = 0; i < nv; i++)
        src[i] = (int32_t)i;
    CHECK_EQ_INT(fmm_mesh_create(ctx, nv, xyz, nt, tri, &m), TRS_OK);
    CHECK_EQ_INT(fmm_distances(ctx, m, nv, src, d, 2, NULL), TRS_OK);
    for (i = 0; i < nv; i++)
        for (j = 0; j < nv; j++) {
            double s = 0.5 * (d[i * nv + j] + d[j * nv + i]);
            d2[i * nv + j] = s * s;
        }
    for (i = 0; i < nv; i++) {
        double s = 0;
        for (j = 0; j < nv; j++)
            s += d2[i * nv + j];
        x3[i] = s / (double)nv; /* row means */
        rm_g += x3[i];
    }
    rm_g /= (double)nv;
    for (i = 0; i < nv; i++)
        for (j = 0; j < nv; j++)
            b[i * nv + j] = -0.5 * (d2[i * nv + j] - x3[i] - x3[j] + rm_g);
    CHECK_EQ_INT(mds_classical(ctx, nv, d2, xy), TRS_OK);
    for (k = 0; k < 2; k++) {
        double nn = 0, r = 0;
        for (i = 0; i < nv; i++)
            nn += xy[2 * i + k] * xy[2 * i + k];
        lam[k] = nn; /* |sqrt(lambda) v|^2 */
        for (i = 0; i < nv; i++) {
            double s = 0;
            for (j = 0; j < nv; j++)
                s += b[i * nv + j] * xy[2 * j + k];
            r += (s - nn * xy[2 * i + k]) * (s - nn * xy[2 * i + k]);
        }
        printf("  steep terrain %zu vertices: lambda_%d %.8g, residual |Bx - lambda x| / "
               "(lambda_1 |x|) %.2e\n",
               nv, k + 1, nn, sqrt(r / nn) / lam[0]);
        CHECK(sqrt(r / nn) <= 1e-10 * lam[0]);
    }
    for (i = 0; i < nv; i++)
        c12 += xy[2 * i] * xy[2 * i + 1];
    CHECK(fabs(c12) <= 1e-10 * sqrt(lam[0] * lam[1]));
    /* every other eigenvalue: lambda_i^2 <= |B|_F^2 - lambda_1^2 - lambda_2^2 */
    {
        double f2 = 0;
        for (i = 0; i < nv * nv; i++)
            f2 += b[i] * b[i];
        l3 = sqrt(fmax(0, f2 - lam[0] * lam[0] - lam[1] * lam[1]));
    }
    printf("  any other |eigenvalue| <= %.4g = %.2e lambda_2 (Frobenius bound)\n", l3, l3 / lam[1]);
    CHECK(l3 < 0.5 * lam[1]);
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(xyz), free(tri), free(src), free(d), free(d2), free(b), free(xy), free(x3);
}

TEST(mds_landmark_l2_within_2pc_of_full_on_steep_terrain)
{
    /* issue: landmark L2 within 2% of the full path where both run (the
     * full path validated against an independent eigen-decomposition just
     * above); landmark MDS may do better: its few distance fields have
     * fewer cut-locus creases than all n of them */
    trs_ctx *ctx = NULL;
    fmm_mesh *m = NULL;
    size_t nv, nt, ff, fl;
    double *xyz, *xy, lf, ll;
    int32_t *tri;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    steep_terrain(30, 150.0, &nv, &xyz, &nt, &tri);
    xy = malloc(2 * nv * sizeof *xy);
    CHECK_EQ_INT(fmm_mesh_create(ctx, nv, xyz, nt, tri, &m), TRS_OK);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, nv, 0, MDS_LANDMARKS_FULL, 2, xy, NULL), TRS_OK);
    lf = embed_l2(ctx, nv, xyz, nt, tri, xy, &ff);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, nv, 0, 16, 2, xy, NULL), TRS_OK);
    ll = embed_l2(ctx, nv, xyz, nt, tri, xy, &fl);
    printf("  steep terrain %zu vertices, unrefined: full L2 %.4f (%zu flipped), landmark (16) "
           "L2 %.4f (%zu flipped), ratio %.4f\n",
           nv, lf, ff, ll, fl, ll / lf);
    CHECK(ll <= 1.02 * lf);
    CHECK(fl <= ff);
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(xyz), free(tri), free(xy);
}

TEST(mds_embed_rejects_disconnected)
{
    double xyz[18] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 5, 0, 6, 5, 0, 5, 6, 0};
    int32_t tri[6] = {0, 1, 2, 3, 4, 5};
    double xy[12];
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, 6, xyz, 2, tri, &m), TRS_OK);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, 6, 0, 0, 1, xy, NULL), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "connected") != NULL);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, 5, 0, 0, 1, xy, NULL), TRS_ERR_MISUSE);
    fmm_mesh_destroy(m);
    /* one triangle: exact */
    CHECK_EQ_INT(fmm_mesh_create(ctx, 3, xyz, 1, tri, &m), TRS_OK);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, 3, 0, 0, 1, xy, NULL), TRS_OK);
    /* (fmm stores single-precision geometry: ~1e-7 relative) */
    CHECK_NEAR(hypot(xy[0] - xy[2], xy[1] - xy[3]), 1, 1e-6);
    CHECK_NEAR(hypot(xy[0] - xy[4], xy[1] - xy[5]), 1, 1e-6);
    CHECK_NEAR(hypot(xy[2] - xy[4], xy[3] - xy[5]), sqrt(2.0), 1e-6);
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
}

static int cancel_at(double f, const char *s, void *u)
{
    (void)s;
    (void)u;
    return f < 0.2;
}

TEST(mds_auto_is_full_up_to_32_vertices_then_landmarks)
{
    /* auto (landmarks 0): the exact full path on tiny surfaces, landmark
     * MDS (16) above MDS_AUTO_FULL_MAX = 32 vertices, where the full path's
     * n fast marchings and its Lanczos cost more (169 vertices: 13 ms
     * against 2.4 ms; ARAP refines either start) */
    size_t sides[2] = {4, 14}, i;
    for (i = 0; i < 2; i++) {
        trs_ctx *ctx = NULL;
        fmm_mesh *m = NULL;
        size_t nv, nt, v;
        double *xyz, *xa, *xf, *xl, dfull = 0, dlm = 0;
        int32_t *tri;
        CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
        steep_terrain((int)sides[i], 150.0, &nv, &xyz, &nt, &tri);
        xa = malloc(2 * nv * sizeof *xa);
        xf = malloc(2 * nv * sizeof *xf);
        xl = malloc(2 * nv * sizeof *xl);
        CHECK_EQ_INT(fmm_mesh_create(ctx, nv, xyz, nt, tri, &m), TRS_OK);
        CHECK_EQ_INT(mds_embed_mesh(ctx, m, nv, 0, 0, 1, xa, NULL), TRS_OK);
        CHECK_EQ_INT(mds_embed_mesh(ctx, m, nv, 0, MDS_LANDMARKS_FULL, 1, xf, NULL), TRS_OK);
        CHECK_EQ_INT(mds_embed_mesh(ctx, m, nv, 0, 16, 1, xl, NULL), TRS_OK);
        for (v = 0; v < 2 * nv; v++) {
            dfull = fmax(dfull, fabs(xa[v] - xf[v]));
            dlm = fmax(dlm, fabs(xa[v] - xl[v]));
        }
        printf("  %zu vertices: auto vs full max diff %.3g m, vs 16 landmarks %.3g m\n", nv, dfull, dlm);
        if (nv <= 32)
            CHECK_MSG(dfull == 0, "%zu vertices: auto should be the full path", nv);
        else
            CHECK_MSG(dlm == 0 && dfull > 0, "%zu vertices: auto should be 16 landmarks", nv);
        fmm_mesh_destroy(m);
        trs_ctx_destroy(ctx);
        free(xyz);
        free(tri);
        free(xa);
        free(xf);
        free(xl);
    }
}

TEST(mds_embed_cancel)
{
    gm_mesh g;
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    trs_progress p;
    double *xy;
    fold_mesh(&g, 0.5);
    xy = malloc(2 * g.nv * sizeof *xy);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m), TRS_OK);
    trs_progress_init(&p, cancel_at, NULL);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, g.nv, 0, MDS_LANDMARKS_FULL, 1, xy, &p), TRS_ERR_CANCELLED);
    trs_progress_init(&p, cancel_at, NULL);
    CHECK_EQ_INT(mds_embed_mesh(ctx, m, g.nv, 0, 20, 1, xy, &p), TRS_ERR_CANCELLED);
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(xy);
    gm_free(&g);
}

TEST(mds_allocation_failures_are_clean)
{
    gm_mesh g;
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    double *xy;
    int pass;
    fold_mesh(&g, 1.0);
    xy = malloc(2 * g.nv * sizeof *xy);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m), TRS_OK);
    for (pass = 0; pass < 2; pass++) {
        size_t lm = pass ? 8 : 0;
        long n, i;
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(mds_embed_mesh(ctx, m, g.nv, 0, lm, 1, xy, NULL), TRS_OK);
        n = trs_debug_fail_alloc_after(-1);
        CHECK(n > 3);
        for (i = 0; i < n; i++) {
            int rc;
            trs_debug_fail_alloc_after(i);
            rc = mds_embed_mesh(ctx, m, g.nv, 0, lm, 1, xy, NULL);
            trs_debug_fail_alloc_after(-1);
            CHECK_MSG(rc == TRS_ERR_NOMEM, "pass %d allocation %ld: rc %d", pass, i, rc);
        }
    }
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(xy);
    gm_free(&g);
}

int main(void)
{
    RUN(mds_classical_recovers_planar_points);
    RUN(mds_lanczos_matches_dense_eigensolver);
    RUN(mds_dense_eigensolver_residuals);
    RUN(mds_degenerate_inputs);
    RUN(mds_embed_full_matches_exact_unfolding);
    RUN(mds_embed_landmark_matches_exact_unfolding);
    RUN(mds_full_path_on_steep_terrain_is_the_true_top_pair);
    RUN(mds_landmark_l2_within_2pc_of_full_on_steep_terrain);
    RUN(mds_auto_is_full_up_to_32_vertices_then_landmarks);
    RUN(mds_embed_rejects_disconnected);
    RUN(mds_embed_cancel);
    RUN(mds_allocation_failures_are_clean);
    return tcheck_summary("mds");
}
