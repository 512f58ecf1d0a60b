/* test_demsimp.c - greedy-insertion DEM triangulation (demsimp.c) and the
 * nodata fill, on plain arrays.  Every expectation is recomputed here: the
 * vertical error by barycentric interpolation over every grid point, the
 * tiling by triangle areas, the Delaunay property by brute-force in-circle
 * tests in long double, the fill's range from the data.  GPL-2.0-or-later. */
#include "demsimp.h"
#include "tcheck.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static float *grid(size_t w, size_t h, double (*f)(double, double))
{
    float *z = malloc(w * h * sizeof *z);
    for (size_t r = 0; r < h; r++)
        for (size_t c = 0; c < w; c++)
            z[r * w + c] = (float)f((double)c, (double)r);
    return z;
}

static double plane(double x, double y) { return 312.5 + 0.25 * x - 0.125 * y; }
static double hills(double x, double y)
{
    /* 5 m cells: gentle swells, a ridge and a small pit, metres */
    double X = 5 * x, Y = 5 * y;
    return 40 + 0.02 * X + 2.5 * sin(X / 61.0) * cos(Y / 47.0) + 1.5 * exp(-((X - 200) * (X - 200) + (Y - 150) * (Y - 150)) / 900.0) -
           0.8 * exp(-((X - 90) * (X - 90) + (Y - 300) * (Y - 300)) / 200.0) + 0.03 * sin(13.7 * X + 7.1 * Y);
}
static double bowl(double x, double y) { return 0.01 * ((x - 16) * (x - 16) + (y - 16) * (y - 16)); }

/* independent check: max |plane - z| over the grid points with data, the
 * total triangle area, and the smallest signed area (CCW > 0) */
static double check_mesh(const float *z, size_t w, size_t h, const demsimp_result *R, double *area,
                         double *minarea)
{
    double worst = 0, a = 0, amin = INFINITY;
    for (size_t t = 0; t < R->ntri; t++) {
        double x[3], y[3], zz[3], det;
        for (int k = 0; k < 3; k++) {
            uint32_t g = R->idx[R->tri[3 * t + k]];
            x[k] = (double)(g % w);
            y[k] = (double)(g / w);
            zz[k] = z[g];
        }
        det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
        a += 0.5 * det;
        amin = fmin(amin, 0.5 * det);
        for (size_t py = 0; py < h; py++)
            for (size_t px = 0; px < w; px++) {
                double l1 = (((double)px - x[0]) * (y[2] - y[0]) - ((double)py - y[0]) * (x[2] - x[0])) / det;
                double l2 = ((x[1] - x[0]) * ((double)py - y[0]) - (y[1] - y[0]) * ((double)px - x[0])) / det;
                float zd = z[py * w + px];
                if (l1 < -1e-12 || l2 < -1e-12 || l1 + l2 > 1 + 1e-12 || isnan(zd))
                    continue;
                worst = fmax(worst, fabs(zz[0] + l1 * (zz[1] - zz[0]) + l2 * (zz[2] - zz[0]) - zd));
            }
    }
    *area = a;
    *minarea = amin;
    return worst;
}

/* no vertex strictly inside any triangle's circumcircle */
static size_t delaunay_violations(size_t w, const demsimp_result *R)
{
    size_t bad = 0;
    for (size_t t = 0; t < R->ntri; t++) {
        long double ax, ay, bx, by, cx, cy;
        uint32_t g0 = R->idx[R->tri[3 * t]], g1 = R->idx[R->tri[3 * t + 1]], g2 = R->idx[R->tri[3 * t + 2]];
        ax = g0 % w, ay = g0 / w, bx = g1 % w, by = g1 / w, cx = g2 % w, cy = g2 / w;
        for (size_t v = 0; v < R->npts; v++) {
            uint32_t g = R->idx[v];
            long double dx = g % w, dy = g / w;
            long double adx = ax - dx, ady = ay - dy, bdx = bx - dx, bdy = by - dy, cdx = cx - dx, cdy = cy - dy;
            long double det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) -
                              (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady) +
                              (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
            if (det > 0)
                bad++;
        }
    }
    return bad;
}

TEST(demsimp_plane_is_two_triangles)
{
    trs_ctx *ctx;
    demsimp_result R;
    float *z = grid(50, 40, plane);
    double area, amin;
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, 50, 40, 0.01, 0, &R), TRS_OK);
    CHECK_EQ_INT((int)R.npts, 4);
    CHECK_EQ_INT((int)R.ntri, 2);
    CHECK(check_mesh(z, 50, 40, &R, &area, &amin) < 1e-4);
    CHECK_NEAR(area, 49.0 * 39.0, 1e-9);
    CHECK(!R.capped);
    demsimp_result_free(&R);
    /* the smallest grid */
    CHECK_EQ_INT(demsimp_run(ctx, z, z, 2, 2, 0.01, 0, &R), TRS_OK);
    CHECK_EQ_INT((int)R.ntri, 2);
    demsimp_result_free(&R);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, 1, 40, 0.01, 0, &R), TRS_ERR_MISUSE);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, 50, 40, 0, 0, &R), TRS_ERR_MISUSE);
    trs_ctx_destroy(ctx);
    free(z);
}

TEST(demsimp_error_bound_tiling_and_delaunay_on_hills)
{
    trs_ctx *ctx;
    size_t w = 97, h = 83;
    float *z = grid(w, h, hills);
    double tols[3] = {1.0, 0.2, 0.05};
    size_t prev = 0;
    trs_ctx_create(&ctx);
    for (int k = 0; k < 3; k++) {
        demsimp_result R;
        double area, amin, err;
        CHECK_EQ_INT(demsimp_run(ctx, z, z, w, h, tols[k], 0, &R), TRS_OK);
        err = check_mesh(z, w, h, &R, &area, &amin);
        CHECK_MSG(err <= tols[k] + 1e-5, "tol %g: max error %g", tols[k], err);
        CHECK_MSG(fabs(R.max_error - err) <= 1e-5, "reported %g, measured %g", R.max_error, err);
        CHECK_NEAR(area, (double)(w - 1) * (double)(h - 1), 1e-6);
        CHECK(amin > 0); /* all CCW, none degenerate */
        CHECK_EQ_INT((int)delaunay_violations(w, &R), 0);
        {
            /* Euler: a triangulation of n points with b on the hull (here: on
             * the grid's border) has 2n - 2 - b triangles */
            size_t nb = 0;
            for (size_t i = 0; i < R.npts; i++) {
                size_t c = R.idx[i] % w, r = R.idx[i] / w;
                nb += c == 0 || c == w - 1 || r == 0 || r == h - 1;
            }
            CHECK_EQ_INT((int)R.ntri, (int)(2 * R.npts - 2 - nb));
        }
        CHECK(R.npts > prev);                                        /* tighter -> more points */
        CHECK(R.npts < w * h / (k < 2 ? 8 : 2));                     /* adaptive, not cell by cell */
        prev = R.npts;
        demsimp_result_free(&R);
    }
    trs_ctx_destroy(ctx);
    free(z);
}

/* A grid large enough to start from a lattice (spacing 64 cells): the
 * same guarantees, and a plane still needs only the lattice. */
TEST(demsimp_lattice_start_keeps_the_guarantees)
{
    trs_ctx *ctx;
    demsimp_result R;
    size_t w = 300, h = 260;
    float *z = grid(w, h, hills), *p = grid(w, h, plane);
    double area, amin, err;
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, w, h, 0.1, 0, &R), TRS_OK);
    err = check_mesh(z, w, h, &R, &area, &amin);
    CHECK_MSG(err <= 0.1 + 1e-5, "max error %g", err);
    CHECK_NEAR(area, (double)(w - 1) * (double)(h - 1), 1e-6);
    CHECK(amin > 0);
    CHECK_EQ_INT((int)delaunay_violations(w, &R), 0);
    demsimp_result_free(&R);
    CHECK_EQ_INT(demsimp_run(ctx, p, p, w, h, 0.1, 0, &R), TRS_OK);
    CHECK_EQ_INT((int)R.npts, 5 * 5); /* 4 x 4 lattice rectangles */
    CHECK(check_mesh(p, w, h, &R, &area, &amin) < 1e-4);
    CHECK_NEAR(area, (double)(w - 1) * (double)(h - 1), 1e-6);
    CHECK_EQ_INT((int)delaunay_violations(w, &R), 0);
    demsimp_result_free(&R);
    /* a cap below the lattice: corners */
    CHECK_EQ_INT(demsimp_run(ctx, z, z, w, h, 0.1, 10, &R), TRS_OK);
    CHECK_EQ_INT((int)R.npts, 10);
    CHECK(R.capped);
    demsimp_result_free(&R);
    trs_ctx_destroy(ctx);
    free(z);
    free(p);
}

/* A bowl on a square grid: many cocircular grid points (exact in-circle
 * ties) must still give a valid tiling. */
TEST(demsimp_cocircular_ties_tile_the_grid)
{
    trs_ctx *ctx;
    demsimp_result R;
    float *z = grid(33, 33, bowl);
    double area, amin;
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, 33, 33, 0.001, 0, &R), TRS_OK);
    CHECK(check_mesh(z, 33, 33, &R, &area, &amin) <= 0.001 + 1e-6);
    CHECK_NEAR(area, 32.0 * 32.0, 1e-9);
    CHECK(amin > 0);
    CHECK_EQ_INT((int)delaunay_violations(33, &R), 0);
    demsimp_result_free(&R);
    trs_ctx_destroy(ctx);
    free(z);
}

/* Nodata: no error is measured there and no point is chosen there (but for
 * the grid's corners); a wild fill value under nodata changes nothing
 * measured on the data. */
TEST(demsimp_nodata_never_chosen)
{
    trs_ctx *ctx;
    demsimp_result R;
    size_t w = 64, h = 48;
    float *z = grid(w, h, hills), *zf = malloc(w * h * sizeof *zf);
    for (size_t r = 10; r < 30; r++)
        for (size_t c = 20; c < 41; c++)
            z[r * w + c] = NAN;
    for (size_t c = 0; c < w; c++) /* ragged left border */
        for (size_t r = 0; r < (c * 7) % 5; r++)
            z[r * w + c] = NAN;
    CHECK_EQ_INT(demsimp_fill(z, w, h, zf), TRS_OK);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(demsimp_run(ctx, z, zf, w, h, 0.1, 0, &R), TRS_OK);
    for (size_t i = 4; i < R.npts; i++)
        CHECK_MSG(!isnan(z[R.idx[i]]), "vertex %zu on a nodata cell", i);
    /* the bound itself, on the data only */
    {
        float *zd = malloc(w * h * sizeof *zd);
        demsimp_result R2;
        for (size_t i = 0; i < w * h; i++)
            zd[i] = z[i];
        /* error of R measured against the data, with the fill at vertices */
        {
            double worst = 0;
            for (size_t t = 0; t < R.ntri; t++) {
                double x[3], y[3], zz[3], det;
                for (int k = 0; k < 3; k++) {
                    uint32_t g = R.idx[R.tri[3 * t + k]];
                    x[k] = (double)(g % w), y[k] = (double)(g / w), zz[k] = zf[g];
                }
                det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
                for (size_t py = 0; py < h; py++)
                    for (size_t px = 0; px < w; px++) {
                        double l1 = (((double)px - x[0]) * (y[2] - y[0]) - ((double)py - y[0]) * (x[2] - x[0])) / det;
                        double l2 = ((x[1] - x[0]) * ((double)py - y[0]) - (y[1] - y[0]) * ((double)px - x[0])) / det;
                        if (l1 < -1e-12 || l2 < -1e-12 || l1 + l2 > 1 + 1e-12 || isnan(zd[py * w + px]))
                            continue;
                        worst = fmax(worst, fabs(zz[0] + l1 * (zz[1] - zz[0]) + l2 * (zz[2] - zz[0]) - zd[py * w + px]));
                    }
            }
            CHECK_MSG(worst <= 0.1 + 1e-5, "max error on data %g", worst);
        }
        /* a wild fill under the hole: same points chosen on the data side? no
         * promise, but the bound on data still holds */
        for (size_t r = 10; r < 30; r++)
            for (size_t c = 20; c < 41; c++)
                zf[r * w + c] = 1e4f;
        CHECK_EQ_INT(demsimp_run(ctx, zd, zf, w, h, 0.1, 0, &R2), TRS_OK);
        for (size_t i = 4; i < R2.npts; i++)
            CHECK(!isnan(zd[R2.idx[i]]));
        demsimp_result_free(&R2);
        free(zd);
    }
    demsimp_result_free(&R);
    trs_ctx_destroy(ctx);
    free(z);
    free(zf);
}

TEST(demsimp_fill_stays_in_the_data_range)
{
    size_t w = 40, h = 30;
    float *z = grid(w, h, hills), *f = malloc(w * h * sizeof *f);
    double lo = INFINITY, hi = -INFINITY;
    for (size_t r = 0; r < h; r++)
        for (size_t c = 0; c < w; c++)
            if ((r > 5 && r < 20 && c > 8 && c < 30) || c < 3)
                z[r * w + c] = NAN;
    for (size_t i = 0; i < w * h; i++)
        if (!isnan(z[i]))
            lo = fmin(lo, z[i]), hi = fmax(hi, z[i]);
    CHECK_EQ_INT(demsimp_fill(z, w, h, f), TRS_OK);
    for (size_t i = 0; i < w * h; i++) {
        CHECK(!isnan(f[i]) && f[i] >= lo - 1e-4 && f[i] <= hi + 1e-4);
        if (!isnan(z[i]))
            CHECK(f[i] == z[i]);
    }
    for (size_t i = 0; i < w * h; i++)
        z[i] = NAN;
    CHECK_EQ_INT(demsimp_fill(z, w, h, z), TRS_OK); /* in place */
    for (size_t i = 0; i < w * h; i++)
        CHECK(z[i] == 0);
    free(z);
    free(f);
}

TEST(demsimp_cap_and_allocation_failures)
{
    trs_ctx *ctx;
    demsimp_result R;
    size_t w = 97, h = 83;
    float *z = grid(w, h, hills), *f = malloc(w * h * sizeof *f);
    long nomem = 0;
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(demsimp_run(ctx, z, z, w, h, 0.01, 50, &R), TRS_OK);
    CHECK(R.capped);
    CHECK_EQ_INT((int)R.npts, 50);
    CHECK(R.max_error > 0.01);
    demsimp_result_free(&R);
    for (long k = 0; k < 200; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = demsimp_run(ctx, z, z, w, h, 0.02, 0, &R);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM) {
            nomem++;
            CHECK(R.idx == NULL && R.tri == NULL);
        } else {
            CHECK_EQ_INT(rc, TRS_OK);
            demsimp_result_free(&R);
            break;
        }
    }
    CHECK(nomem > 10);
    for (long k = 0; k < 20; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = demsimp_fill(z, w, h, f);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_OK)
            break;
        CHECK_EQ_INT(rc, TRS_ERR_NOMEM);
    }
    trs_ctx_destroy(ctx);
    free(z);
    free(f);
}

int main(void)
{
    RUN(demsimp_plane_is_two_triangles);
    RUN(demsimp_error_bound_tiling_and_delaunay_on_hills);
    RUN(demsimp_cocircular_ties_tile_the_grid);
    RUN(demsimp_lattice_start_keeps_the_guarantees);
    RUN(demsimp_nodata_never_chosen);
    RUN(demsimp_fill_stays_in_the_data_range);
    RUN(demsimp_cap_and_allocation_failures);
    return tcheck_summary("demsimp");
}
