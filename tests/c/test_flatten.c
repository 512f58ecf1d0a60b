/* test_flatten.c - surface flattening and projection against developable
 * surfaces whose exact unfolding is known, orientation, scale modes,
 * multi-part / holed parcels, precision at UTM scale, the sparse solver.
 * GPL-2.0-or-later. */
#include "tcheck.h"
#include "support_wkb.h"
#include "arap.h"
#include "flatten.h"
#include "metrics.h"
#include "terrascene.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG (TRS_PI / 180.0)

typedef struct mesh {
    size_t nv, nt;
    double *xyz;   /* 3 per vertex */
    double *exact; /* exact unfolding, 2 per vertex */
    int32_t *tri;
} mesh;

static void mesh_free(mesh *m)
{
    free(m->xyz);
    free(m->exact);
    free(m->tri);
}

/* Grid of (nu+1) x (nw+1) parameter samples; f maps (s, t) in [0,1]^2 to a
 * point and its exact unfolding; triangles CCW in (s, t). */
typedef void (*surf_fn)(double s, double t, const double *prm, double p[3], double e[2]);

static mesh make_grid(int nu, int nw, surf_fn f, const double *prm)
{
    mesh m;
    int i, j;
    size_t k = 0;
    m.nv = (size_t)(nu + 1) * (size_t)(nw + 1);
    m.nt = 2 * (size_t)nu * (size_t)nw;
    m.xyz = malloc(3 * m.nv * sizeof(double));
    m.exact = malloc(2 * m.nv * sizeof(double));
    m.tri = malloc(3 * m.nt * sizeof(int32_t));
    for (j = 0; j <= nw; j++)
        for (i = 0; i <= nu; i++) {
            size_t v = (size_t)j * (size_t)(nu + 1) + (size_t)i;
            f((double)i / nu, (double)j / nw, prm, m.xyz + 3 * v, m.exact + 2 * v);
        }
    for (j = 0; j < nw; j++)
        for (i = 0; i < nu; i++) {
            int32_t a = j * (nu + 1) + i, b = a + 1, c = a + nu + 2, d = a + nu + 1;
            /* alternate the diagonal to avoid a directional bias */
            if ((i + j) % 2) {
                int32_t t1[6] = {a, b, c, a, c, d};
                memcpy(m.tri + k, t1, sizeof t1);
            } else {
                int32_t t2[6] = {a, b, d, b, c, d};
                memcpy(m.tri + k, t2, sizeof t2);
            }
            k += 6;
        }
    return m;
}

/* cylinder section: axis x, radius R = prm[0], angle +-prm[1], length prm[2] */
static void cyl(double s, double t, const double *prm, double p[3], double e[2])
{
    double R = prm[0], th = (2 * t - 1) * prm[1], L = prm[2];
    p[0] = s * L;
    p[1] = R * sin(th);
    p[2] = R * cos(th);
    e[0] = s * L;
    e[1] = R * th;
}

/* ridge along x: two faces at slope prm[0] meeting at y = 0 */
static void ridge(double s, double t, const double *prm, double p[3], double e[2])
{
    double W = prm[1], L = prm[2], y = (2 * t - 1) * W;
    p[0] = s * L;
    p[1] = y;
    p[2] = (W - fabs(y)) * tan(prm[0]);
    e[0] = s * L;
    e[1] = y / cos(prm[0]);
}

/* cone sector: half-angle prm[0], generator length from prm[1] to prm[2],
 * angular range prm[3]; apex up */
static void cone(double s, double t, const double *prm, double p[3], double e[2])
{
    double a = prm[0], rho = prm[1] + s * (prm[2] - prm[1]), psi = t * prm[3];
    double phi = psi * sin(a);
    p[0] = rho * sin(a) * cos(psi);
    p[1] = rho * sin(a) * sin(psi);
    p[2] = -rho * cos(a);
    e[0] = rho * cos(phi);
    e[1] = rho * sin(phi);
}

/* steep terrain: sum of bumps, size prm[0], height factor prm[1] (1:
 * slopes to about 60 degrees, 2: to about 75) */
static void terrain(double s, double t, const double *prm, double p[3], double e[2])
{
    double L = prm[0], x = s * L, y = t * L;
    p[0] = x;
    p[1] = y;
    p[2] = prm[1] * (0.25 * L * sin(2.1 * x / L * TRS_PI) * cos(1.3 * y / L * TRS_PI) +
                     0.12 * L * sin(4.7 * (x + 0.3 * y) / L));
    e[0] = e[1] = 0;
}

/* Max distance between uv and exact after the best rigid motion (no
 * reflection), and the patch diameter. */
static double rigid_error(size_t n, const double *uv, const double *ex, double *diam)
{
    double ca[2] = {0, 0}, cb[2] = {0, 0}, sd = 0, sx = 0, th, cs, sn, err = 0, bb[4];
    size_t v;
    for (v = 0; v < n; v++) {
        ca[0] += uv[2 * v] / n;
        ca[1] += uv[2 * v + 1] / n;
        cb[0] += ex[2 * v] / n;
        cb[1] += ex[2 * v + 1] / n;
    }
    for (v = 0; v < n; v++) {
        double ax = uv[2 * v] - ca[0], ay = uv[2 * v + 1] - ca[1];
        double bx = ex[2 * v] - cb[0], by = ex[2 * v + 1] - cb[1];
        sd += ax * bx + ay * by;
        sx += ax * by - ay * bx;
    }
    th = atan2(sx, sd);
    cs = cos(th);
    sn = sin(th);
    bb[0] = bb[1] = INFINITY;
    bb[2] = bb[3] = -INFINITY;
    for (v = 0; v < n; v++) {
        double ax = uv[2 * v] - ca[0], ay = uv[2 * v + 1] - ca[1];
        double rx = cs * ax - sn * ay + cb[0], ry = sn * ax + cs * ay + cb[1];
        err = fmax(err, hypot(rx - ex[2 * v], ry - ex[2 * v + 1]));
        bb[0] = fmin(bb[0], ex[2 * v]);
        bb[1] = fmin(bb[1], ex[2 * v + 1]);
        bb[2] = fmax(bb[2], ex[2 * v]);
        bb[3] = fmax(bb[3], ex[2 * v + 1]);
    }
    *diam = hypot(bb[2] - bb[0], bb[3] - bb[1]);
    return err;
}

static trs_ctx *new_ctx(void)
{
    trs_ctx *c = NULL;
    trs_ctx_create(&c);
    trs_ctx_set_threads(c, 2);
    return c;
}

static void check_developable(const char *name, mesh *m)
{
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    trs_distortion d;
    double *uv = malloc(2 * m->nv * sizeof *uv), diam, err;
    trs_flatten_opts_init(&o);
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 1.0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m->nv, m->xyz, m->nt, m->tri, &o, uv), TRS_OK);
    err = rigid_error(m->nv, uv, m->exact, &diam);
    CHECK_MSG(err < 0.01 * diam, "%s: max error %g vs diameter %g", name, err, diam);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, m->nv, m->xyz, m->nt, m->tri, uv, &d), TRS_OK);
    CHECK_MSG(d.l2_stretch < 1.01, "%s: L2 %g", name, d.l2_stretch);
    CHECK_EQ_INT(d.flipped, 0);
    CHECK_EQ_INT(d.mirrored, 0);
    printf("  %s: %zu vertices, max error %.3g%% of diameter, L2 %.5f, Linf %.4f\n", name,
           m->nv, 100 * err / diam, d.l2_stretch, d.linf_stretch);
    free(uv);
    trs_ctx_destroy(ctx);
}

TEST(flatten_cylinder_section_matches_unrolling)
{
    double prm[3] = {10.0, 70 * DEG, 30.0};
    mesh m = make_grid(30, 30, cyl, prm);
    check_developable("cylinder", &m);
    mesh_free(&m);
}

TEST(flatten_ridge_40deg_matches_unfolding)
{
    double prm[3] = {40 * DEG, 10.0, 20.0};
    mesh m = make_grid(20, 20, ridge, prm);
    check_developable("ridge", &m);
    mesh_free(&m);
}

TEST(flatten_cone_sector_matches_development)
{
    double prm[4] = {50 * DEG, 5.0, 25.0, 120 * DEG};
    mesh m = make_grid(24, 32, cone, prm);
    check_developable("cone", &m);
    mesh_free(&m);
}

/* Projection on the 40-degree faces: singular values 1/cos 40 along the
 * slope and 1 across, on every triangle. */
TEST(projection_on_40deg_faces_stretches_by_1_over_cos40)
{
    double prm[3] = {40 * DEG, 10.0, 20.0};
    mesh m = make_grid(10, 10, ridge, prm);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    double *uv = malloc(2 * m.nv * sizeof *uv);
    size_t t;
    int ok = 1;
    trs_distortion d;
    trs_flatten_opts_init(&o);
    o.method = TRS_MAP_PROJECTION;
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 1.0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
    for (t = 0; t < m.nt; t++) {
        double p[9], q[6], smax, smin, auv, a3;
        int k, c;
        for (k = 0; k < 3; k++) {
            for (c = 0; c < 3; c++)
                p[3 * k + c] = m.xyz[3 * (size_t)m.tri[3 * t + k] + c];
            q[2 * k] = uv[2 * (size_t)m.tri[3 * t + k]];
            q[2 * k + 1] = uv[2 * (size_t)m.tri[3 * t + k] + 1];
        }
        metrics_tri_sv(p, q, &smax, &smin, &auv, &a3);
        if (fabs(smax - 1 / cos(40 * DEG)) > 1e-9 || fabs(smin - 1) > 1e-9)
            ok = 0;
    }
    CHECK(ok);
    CHECK_NEAR(1 / cos(40 * DEG), 1.3054, 1e-4);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &d), TRS_OK);
    CHECK(d.l2_stretch > 1.01);
    CHECK_EQ_INT(d.flipped, 0);
    free(uv);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* On the symmetric ridge, north must map to +v: vertices on one x share u;
 * and the flattened v span is the unfolded width 2W / cos 40. */
TEST(flatten_north_is_plus_v)
{
    double prm[3] = {40 * DEG, 10.0, 20.0};
    mesh m = make_grid(20, 20, ridge, prm);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    double *uv = malloc(2 * m.nv * sizeof *uv);
    size_t south = 5, north = 20 * 21 + 5; /* same column i = 5 */
    trs_flatten_opts_init(&o);
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 1.0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
    CHECK_NEAR(uv[2 * north] - uv[2 * south], 0.0, 0.01 * 20);
    CHECK_NEAR(uv[2 * north + 1] - uv[2 * south + 1], 20 / cos(40 * DEG), 0.01 * 26);
    /* east (vertex i = 20) has larger u than west (i = 0) */
    CHECK(uv[2 * 20] - uv[0] > 19.5);
    free(uv);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

TEST(flatten_azimuth_rotates_texture)
{
    /* flat square: projection and flatten agree; azimuth 90: east -> +v */
    double xyz[12] = {0, 0, 0, 4, 0, 0, 4, 2, 0, 0, 2, 0}, uv[8];
    int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    trs_flatten_opts o;
    trs_ctx *ctx = new_ctx();
    flat_stats st;
    int m;
    trs_flatten_opts_init(&o);
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 2.0;
    for (m = 0; m < 2; m++) {
        o.method = m;
        CHECK_EQ_INT(flat_surface(ctx, 4, xyz, 2, tri, &o, 90.0, uv, NULL, &st), TRS_OK);
        /* east edge (0 -> 1) along +v, north edge (0 -> 3) along -u */
        CHECK_NEAR(uv[2] - uv[0], 0, 1e-9);
        CHECK_NEAR(uv[3] - uv[1], 2.0, 1e-9);
        CHECK_NEAR(uv[6] - uv[0], -1.0, 1e-9);
        CHECK_NEAR(uv[7] - uv[1], 0, 1e-9);
    }
    trs_ctx_destroy(ctx);
}

TEST(flatten_fit_fills_unit_square_aspect_kept)
{
    double prm[3] = {10.0, 60 * DEG, 40.0};
    mesh m = make_grid(16, 8, cyl, prm);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    double *uv = malloc(2 * m.nv * sizeof *uv), bb[4] = {1e9, 1e9, -1e9, -1e9};
    size_t v;
    int meth;
    trs_flatten_opts_init(&o);
    for (meth = 0; meth < 2; meth++) {
        o.method = meth;
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
        bb[0] = bb[1] = 1e9;
        bb[2] = bb[3] = -1e9;
        for (v = 0; v < m.nv; v++) {
            bb[0] = fmin(bb[0], uv[2 * v]);
            bb[1] = fmin(bb[1], uv[2 * v + 1]);
            bb[2] = fmax(bb[2], uv[2 * v]);
            bb[3] = fmax(bb[3], uv[2 * v + 1]);
        }
        CHECK(bb[0] >= -1e-12 && bb[1] >= -1e-12 && bb[2] <= 1 + 1e-12 && bb[3] <= 1 + 1e-12);
        CHECK_NEAR(fmax(bb[2] - bb[0], bb[3] - bb[1]), 1.0, 1e-12);
        /* aspect: length 40 along x, arc 2 * 10 * 60deg = 20.9 (flatten) or
         * chord 2 * 10 * sin 60 = 17.3 (projection) across */
        CHECK_NEAR(bb[2] - bb[0], 1.0, 1e-9);
        CHECK_NEAR(bb[3] - bb[1], meth == 0 ? 20 * 60 * DEG / 40 : 20 * sin(60 * DEG) / 40, 0.01);
    }
    free(uv);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

TEST(flatten_three_vertex_parcel)
{
    double xyz[9] = {0, 0, 0, 3, 0, 4, 0, 2, 0}, uv[6];
    int32_t tri[3] = {0, 1, 2};
    trs_flatten_opts o;
    trs_ctx *ctx = new_ctx();
    trs_distortion d;
    trs_flatten_opts_init(&o);
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 1.0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 1, tri, &o, uv), TRS_OK);
    CHECK_NEAR(hypot(uv[2] - uv[0], uv[3] - uv[1]), 5.0, 1e-9);
    CHECK_NEAR(hypot(uv[4] - uv[0], uv[5] - uv[1]), 2.0, 1e-9);
    CHECK_NEAR(hypot(uv[4] - uv[2], uv[5] - uv[3]), sqrt(9 + 4 + 16), 1e-9);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, 3, xyz, 1, tri, uv, &d), TRS_OK);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-9);
    CHECK_EQ_INT(d.mirrored, 0);
    trs_ctx_destroy(ctx);
}

TEST(flatten_same_at_utm_scale)
{
    double prm[2] = {60.0, 1.0};
    mesh m = make_grid(24, 24, terrain, prm);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    double *uv0 = malloc(2 * m.nv * sizeof(double)), *uv1 = malloc(2 * m.nv * sizeof(double));
    double *shifted = malloc(3 * m.nv * sizeof(double)), maxd = 0;
    size_t v;
    int meth;
    for (v = 0; v < m.nv; v++) {
        shifted[3 * v] = m.xyz[3 * v] + 412345.678;
        shifted[3 * v + 1] = m.xyz[3 * v + 1] + 3612345.678;
        shifted[3 * v + 2] = m.xyz[3 * v + 2] + 31.0;
    }
    trs_flatten_opts_init(&o);
    for (meth = 0; meth < 2; meth++) {
        o.method = meth;
        maxd = 0;
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv0), TRS_OK);
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, shifted, m.nt, m.tri, &o, uv1), TRS_OK);
        for (v = 0; v < 2 * m.nv; v++)
            maxd = fmax(maxd, fabs(uv0[v] - uv1[v]));
        CHECK_MSG(maxd < 1e-6, "method %d: max uv difference %g", meth, maxd);
    }
    free(uv0);
    free(uv1);
    free(shifted);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* Steep terrain: refinement brings L2 to <= 1.02, far below projection. */
TEST(flatten_steep_terrain_refined)
{
    double prm[2] = {100.0, 1.5};
    mesh m = make_grid(30, 30, terrain, prm);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    trs_distortion df, dp, d0;
    double *uv = malloc(2 * m.nv * sizeof(double));
    trs_flatten_opts_init(&o);
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &df), TRS_OK);
    o.refine = 0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &d0), TRS_OK);
    o.method = TRS_MAP_PROJECTION;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &dp), TRS_OK);
    printf("  steep terrain %zu vertices: L2 refined %.4f, unrefined %.4f, projection %.4f\n",
           m.nv, df.l2_stretch, d0.l2_stretch, dp.l2_stretch);
    CHECK(df.l2_stretch <= 1.02);
    CHECK(df.l2_stretch < dp.l2_stretch);
    CHECK(dp.l2_stretch > 1.1);
    CHECK_EQ_INT(df.flipped, 0);
    CHECK_EQ_INT(df.mirrored, 0);
    free(uv);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* A TIN with: parcel 0 = two separate patches (MultiPolygon), parcel 1 a
 * patch with a hole, and outside triangles. */
TEST(flatten_tin_multipart_and_holed_parcels)
{
    enum { G = 9 };
    double prm[2] = {40.0, 1.0};
    mesh m = make_grid(G - 1, G - 1, terrain, prm);
    /* reorder triangles: cells x < 3 -> parcel 0 part A if y < 3, part B
     * if y > 5; cells 4 <= x <= 7 ring around (5..6, 3..4) hole -> parcel 1;
     * everything else outside */
    int32_t *tri = malloc(3 * m.nt * sizeof(int32_t)), *tp = malloc(m.nt * sizeof(int32_t));
    size_t start[3], t, k = 0;
    int pass, i, j;
    tin_mesh tin;
    flat_result *r = NULL;
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    trs_distortion d;
    for (pass = 0; pass < 3; pass++) {
        start[pass < 2 ? pass : 2] = k;
        for (t = 0; t < m.nt; t++) {
            int cell = (int)(t / 2), ci = cell % (G - 1), cj = cell / (G - 1), p;
            if (ci < 3 && (cj < 3 || cj > 4))
                p = 0;
            else if (ci >= 4 && ci <= 7 && cj >= 2 && cj <= 6 && !(ci >= 5 && ci <= 6 && cj >= 4 && cj <= 4))
                p = 1;
            else
                p = 2;
            if (p != pass)
                continue;
            memcpy(tri + 3 * k, m.tri + 3 * t, 3 * sizeof(int32_t));
            tp[k] = p < 2 ? p : -1;
            k++;
        }
    }
    {
        size_t pts[3] = {start[0], start[1], start[2]};
        tin.nv = m.nv;
        tin.xyz = m.xyz;
        tin.nt = m.nt;
        tin.tri = tri;
        tin.tri_parcel = tp;
        tin.nparcels = 2;
        tin.parcel_tri_start = pts;
        trs_flatten_opts_init(&o);
        CHECK_EQ_INT(flat_tin(ctx, &tin, NULL, &o, NULL, &r), TRS_OK);
        if (r) {
            int maxc0 = -1, maxc1 = -1, out_ok = 1, in_ok = 1;
            for (t = 0; t < m.nt; t++) {
                if (t < pts[1])
                    maxc0 = r->tri_component[t] > maxc0 ? r->tri_component[t] : maxc0;
                else if (t < pts[2])
                    maxc1 = r->tri_component[t] > maxc1 ? r->tri_component[t] : maxc1;
                else if (r->tri_component[t] != -1)
                    out_ok = 0;
                if (t < pts[2])
                    for (j = 0; j < 6; j++)
                        if (!(r->uv[6 * t + (size_t)j] >= -1e-9 && r->uv[6 * t + (size_t)j] <= 1 + 1e-9))
                            in_ok = 0;
            }
            CHECK_EQ_INT(maxc0, 1);
            CHECK_EQ_INT(maxc1, 0);
            CHECK(out_ok);
            CHECK(in_ok);
            for (i = 0; i < 2; i++) {
                CHECK_EQ_INT(flat_distortion(ctx, &tin, r, (size_t)i, &d), TRS_OK);
                CHECK_EQ_INT(d.flipped, 0);
                CHECK_EQ_INT(d.mirrored, 0);
                CHECK(d.l2_stretch < 1.05);
            }
            CHECK_EQ_INT(flat_distortion(ctx, &tin, r, (size_t)-1, &d), TRS_OK);
            CHECK_EQ_INT(d.triangles, pts[2]);
            flat_result_destroy(r);
        }
        /* allocation failures walk through flat_tin */
        {
            long n;
            int rc = TRS_ERR_NOMEM, nomem_ok = 1;
            for (n = 0; rc == TRS_ERR_NOMEM && n < 2000; n++) {
                r = NULL;
                trs_debug_fail_alloc_after(n);
                rc = flat_tin(ctx, &tin, NULL, &o, NULL, &r);
                trs_debug_fail_alloc_after(-1);
                if (rc == TRS_ERR_NOMEM && r != NULL)
                    nomem_ok = 0;
                flat_result_destroy(r);
            }
            CHECK_EQ_INT(rc, TRS_OK);
            CHECK(nomem_ok);
        }
    }
    free(tri);
    free(tp);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* ---- never worse than projection; convergence (issue 13) ------------------- */

/* Land as a height field z(x, y) on a jittered grid of side L at UTM-scale
 * coordinates: kind 0 gentle (1.5 degree tilt + 2 m undulation, slopes
 * under 4 degrees), kind 1 near-flat DEM-like (15 m over L = 10 km, long
 * triangles), kind 2 steep ridges (the bench terrain: slopes to ~60
 * degrees), kind 3 the same on bench_flatten's own jittered grid. */
static mesh make_land(int n, double L, int kind, unsigned seed)
{
    mesh m = make_grid(n, n, terrain, (double[2]){L, 0.0});
    size_t v;
    srand(seed);
    for (v = 0; v < m.nv; v++) {
        double x = m.xyz[3 * v], y = m.xyz[3 * v + 1], z;
        int i = (int)(v % (size_t)(n + 1)), j = (int)(v / (size_t)(n + 1));
        if (kind == 3) { /* bench_flatten's jitter: deterministic, the border too */
            x = L * i / n + 0.3 * L / n * sin(7.1 * i + 3.3 * j);
            y = L * j / n + 0.3 * L / n * cos(5.3 * i - 2.7 * j);
        } else if (i > 0 && i < n && j > 0 && j < n) { /* jitter inside, keep the border straight */
            x += 0.2 * L / n * (2.0 * rand() / RAND_MAX - 1.0);
            y += 0.2 * L / n * (2.0 * rand() / RAND_MAX - 1.0);
        }
        if (kind == 0)
            z = 0.026 * x + 0.004 * y + 2.0 * sin(x / 37.0) * cos(y / 53.0);
        else if (kind == 1)
            z = 300.0 + 9.0 * sin(x / 2100.0) * cos(y / 2700.0) + 5.0 * sin((x + y) / 1300.0);
        else
            z = L * (0.15 * sin(2 * TRS_PI * (x + 0.03 * L * sin(2 * TRS_PI * y / L)) / (0.3 * L)) +
                     0.1 * y / L);
        m.xyz[3 * v] = x + 431000.0;
        m.xyz[3 * v + 1] = y + 3581000.0;
        m.xyz[3 * v + 2] = z;
    }
    return m;
}

/* Rule 1 of issue 13 through the public API: default flattening is no
 * worse than top-down projection in L2 and Linf stretch, and folds
 * nothing, on gentle, near-flat and steep land.  Before the fix the
 * refinement stopped after 2 iterations (an L2 gain under 1e-4 of L2 ended
 * it, while on gentle land the whole excess over 1 is ~1e-5) and started
 * from the MDS map: on the near-flat DEM-like case flatten had L2
 * 1.000000145 against 1.000000000 and Linf 1.00496 against 1.000035. */
TEST(flatten_never_worse_than_projection_on_land)
{
    static const struct { int n, kind; double L; } cases[] = {
        {16, 0, 400.0}, {24, 0, 900.0}, {20, 1, 10000.0}, {22, 2, 2000.0}, {30, 2, 2000.0}};
    size_t c;
    trs_ctx *ctx = new_ctx();
    for (c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        mesh m = make_land(cases[c].n, cases[c].L, cases[c].kind, 7u + (unsigned)c);
        trs_flatten_opts o;
        trs_distortion df, dp;
        double *uv = malloc(2 * m.nv * sizeof(double));
        trs_flatten_opts_init(&o);
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &df), TRS_OK);
        o.method = TRS_MAP_PROJECTION;
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &dp), TRS_OK);
        printf("  land kind %d, %zu vertices: flatten L2 %.9f Linf %.6f, projection L2 %.9f Linf %.6f\n",
               cases[c].kind, m.nv, df.l2_stretch, df.linf_stretch, dp.l2_stretch, dp.linf_stretch);
        CHECK_MSG(df.l2_stretch <= dp.l2_stretch + 1e-9, "case %zu: L2 %.9f > projection %.9f", c,
                  df.l2_stretch, dp.l2_stretch);
        CHECK_MSG(df.linf_stretch <= dp.linf_stretch + 1e-9, "case %zu: Linf %.9f > projection %.9f", c,
                  df.linf_stretch, dp.linf_stretch);
        CHECK_EQ_INT(df.flipped, 0);
        CHECK_EQ_INT(df.mirrored, 0);
        free(uv);
        mesh_free(&m);
    }
    trs_ctx_destroy(ctx);
}

/* The refinement stops on its energy tolerance, not on the cap: the same
 * iteration count under a larger cap, energy never rising from one cap to
 * the next, and a cap below the need reported as not converged. */
TEST(flatten_refinement_converges_on_energy_tolerance)
{
    int kind;
    trs_ctx *ctx = new_ctx();
    for (kind = 0; kind < 3; kind += 2) {
        mesh m = make_land(20, kind ? 2000.0 : 600.0, kind, 3u);
        trs_flatten_opts o;
        flat_stats st, st2;
        double *uv = malloc(2 * m.nv * sizeof(double)), prev = INFINITY;
        int k;
        trs_flatten_opts_init(&o);
        o.scale = TRS_SCALE_METRIC;
        CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &st), TRS_OK);
        printf("  kind %d: %d iterations, converged %d, start %s, energy %.4g -> %.4g m^2, guard %d\n", kind,
               st.arap.iterations, st.arap.converged, st.start ? "projection" : "mds", st.arap.energy_start,
               st.arap.energy_end, st.guard);
        CHECK_EQ_INT(st.arap.converged, 1);
        CHECK(st.arap.iterations > 1 && st.arap.iterations < o.refine);
        CHECK(st.arap.energy_end < st.arap.energy_start);
        o.refine = st.arap.iterations + 40;
        CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &st2), TRS_OK);
        CHECK_EQ_INT(st2.arap.iterations, st.arap.iterations);
        CHECK_EQ_INT(st2.arap.converged, 1);
        for (k = 1; k <= 4; k++) {
            o.refine = k;
            CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &st2), TRS_OK);
            CHECK_EQ_INT(st2.arap.iterations, k);
            CHECK_EQ_INT(st2.arap.converged, 0);
            CHECK_MSG(st2.arap.energy_end <= prev * (1 + 1e-12), "cap %d: energy %.6g rose from %.6g", k,
                      st2.arap.energy_end, prev);
            prev = st2.arap.energy_end;
        }
        free(uv);
        mesh_free(&m);
    }
    trs_ctx_destroy(ctx);
}

/* Surface area of a mesh (independent of flatten.c's helpers). */
static double mesh_area(const mesh *m)
{
    double a = 0;
    size_t t;
    for (t = 0; t < m->nt; t++) {
        const double *p = m->xyz + 3 * (size_t)m->tri[3 * t], *q = m->xyz + 3 * (size_t)m->tri[3 * t + 1],
                     *r = m->xyz + 3 * (size_t)m->tri[3 * t + 2];
        double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]}, w[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
        double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2], cz = u[0] * w[1] - u[1] * w[0];
        a += 0.5 * sqrt(cx * cx + cy * cy + cz * cz);
    }
    return a;
}

/* Issue 13 item 4 (speed): on gentle and near-flat land, whose projection
 * is within 1e-5 (mean ||J - R||^2) of an isometry, the default (auto
 * landmarks) skips fast marching + MDS and refines from the projection;
 * its final ARAP energy is at most 1e-5 x area above the one reached with
 * MDS forced (landmarks 16, the old path), and its L2 / Linf no worse than
 * that run's by more than 1e-6.  Steep land still computes MDS.  Before
 * the change every case took MDS (embedding 1). */
TEST(flatten_gentle_land_skips_mds_within_its_bound)
{
    static const struct { int n, kind; double L; int mds; } cases[] = {
        {16, 0, 400.0, 0}, {24, 0, 900.0, 0}, {20, 1, 10000.0, 0}, {22, 2, 2000.0, 1}};
    size_t c;
    trs_ctx *ctx = new_ctx();
    for (c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        mesh m = make_land(cases[c].n, cases[c].L, cases[c].kind, 11u + (unsigned)c);
        trs_flatten_opts o;
        flat_stats sa, sm;
        trs_distortion da, dm;
        double *uv = malloc(2 * m.nv * sizeof(double)), area = mesh_area(&m);
        trs_flatten_opts_init(&o);
        o.scale = TRS_SCALE_METRIC;
        CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &sa), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &da), TRS_OK);
        o.landmarks = 16;
        CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &sm), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &dm), TRS_OK);
        printf("  kind %d, %zu vertices: auto embedding %d energy %.6g (L2 %.9f Linf %.6f), "
               "MDS forced energy %.6g (L2 %.9f Linf %.6f), bound 1e-5 x area %.6g m^2\n",
               cases[c].kind, m.nv, sa.embedding, sa.arap.energy_end, da.l2_stretch, da.linf_stretch,
               sm.arap.energy_end, dm.l2_stretch, dm.linf_stretch, 1e-5 * area);
        CHECK_EQ_INT(sm.embedding, 1);
        CHECK_EQ_INT(sa.embedding, cases[c].mds ? 1 : 0);
        if (!cases[c].mds) {
            CHECK_EQ_INT(sa.start, 1);
            CHECK_MSG(sa.arap.energy_end <= sm.arap.energy_end + 1e-5 * area, "case %zu: energy %.6g > %.6g + bound",
                      c, sa.arap.energy_end, sm.arap.energy_end);
            CHECK(da.l2_stretch <= dm.l2_stretch + 1e-6);
            CHECK(da.linf_stretch <= dm.linf_stretch + 1e-6);
            CHECK_EQ_INT(da.flipped, 0);
        }
        free(uv);
        mesh_free(&m);
    }
    trs_ctx_destroy(ctx);
}

/* The projection guard.  On very steep, coarse terrain (slopes to ~60
 * degrees over 140 m cells) the converged ARAP map is far better than the
 * projection in L2 but has a triangle more stretched than the projection's
 * worst (ARAP's energy barely weighs a small, steep triangle); the guard
 * moves that neighbourhood towards the projection and the result meets
 * both bounds, checked by the metrics code path (trs_mesh_distortion)
 * against the projection's; without it Linf would be the refined map's. */
TEST(flatten_guard_bounds_steep_coarse_terrain_by_projection)
{
    static const int sides[] = {14, 22};
    size_t c;
    int needed = 0;
    trs_ctx *ctx = new_ctx();
    for (c = 0; c < sizeof sides / sizeof sides[0]; c++) {
        mesh m = make_land(sides[c], 2000.0, 3, 11u);
        trs_flatten_opts o;
        flat_stats st;
        trs_distortion df, dp;
        double *uv = malloc(2 * m.nv * sizeof(double));
        trs_flatten_opts_init(&o);
        CHECK_EQ_INT(flat_surface(ctx, m.nv, m.xyz, m.nt, m.tri, &o, 0.0, uv, NULL, &st), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &df), TRS_OK);
        o.method = TRS_MAP_PROJECTION;
        CHECK_EQ_INT(trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv), TRS_OK);
        CHECK_EQ_INT(trs_mesh_distortion(ctx, m.nv, m.xyz, m.nt, m.tri, uv, &dp), TRS_OK);
        printf("  %zu vertices: refined L2 %.6f Linf %.4f; projection L2 %.6f Linf %.4f; guard %d after %d "
               "rounds, %zu vertices moved; result L2 %.6f Linf %.4f\n",
               m.nv, st.l2_refined, st.linf_refined, st.l2_projection, st.linf_projection, st.guard,
               st.guard_rounds, st.guard_moved, df.l2_stretch, df.linf_stretch);
        CHECK(st.guard >= 0);
        if (st.linf_refined > st.linf_projection || st.l2_refined > st.l2_projection) {
            needed++;
            CHECK(st.guard >= 1);
        }
        CHECK_NEAR(st.l2_projection, dp.l2_stretch, 1e-9);
        CHECK_NEAR(st.linf_projection, dp.linf_stretch, 1e-9);
        CHECK(df.l2_stretch <= dp.l2_stretch + 1e-9);
        CHECK(df.linf_stretch <= dp.linf_stretch + 1e-9);
        CHECK_EQ_INT(df.flipped, 0);
        free(uv);
        mesh_free(&m);
    }
    CHECK_MSG(needed > 0, "no case where the refined map alone broke the bound: the test tests nothing");
    trs_ctx_destroy(ctx);
}

/* Allocation failures walked through the whole flattening of a surface
 * whose guard acts (steep coarse terrain): every failure point gives
 * TRS_ERR_NOMEM (never a crash or leak: run under ASan), then it works. */
TEST(flatten_alloc_failures_walked)
{
    mesh m = make_land(14, 2000.0, 3, 11u);
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    double *uv = malloc(2 * m.nv * sizeof(double));
    int k, rc = TRS_ERR_NOMEM, nomem = 0;
    trs_flatten_opts_init(&o);
    for (k = 0; k < 400 && rc == TRS_ERR_NOMEM; k++) {
        trs_debug_fail_alloc_after(k);
        rc = trs_mesh_flatten(ctx, m.nv, m.xyz, m.nt, m.tri, &o, uv);
        trs_debug_fail_alloc_after(-1);
        nomem += rc == TRS_ERR_NOMEM;
        CHECK_MSG(rc == TRS_OK || rc == TRS_ERR_NOMEM, "failure point %d: status %d", k, rc);
    }
    printf("  %d allocation failure points, then TRS_OK\n", nomem);
    CHECK_EQ_INT(rc, TRS_OK);
    CHECK(nomem > 20);
    free(uv);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* ARAP energy against closed forms on one right triangle of area 1/2:
 * sum area * ||J - R||_F^2, R the rotation closest to J. */
TEST(arap_energy_matches_closed_form)
{
    const double xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const int32_t tri[3] = {0, 1, 2};
    double uv[6];
    double c = cos(0.7), s = sin(0.7);
    /* a rotation: 0 */
    uv[0] = 5;
    uv[1] = -2;
    uv[2] = 5 + c;
    uv[3] = -2 + s;
    uv[4] = 5 - s;
    uv[5] = -2 + c;
    CHECK_NEAR(arap_energy(xyz, 1, tri, uv), 0.0, 1e-15);
    /* uniform scale 2: J = 2R, ||J - R||^2 = 2 */
    uv[0] = uv[1] = 0;
    uv[2] = 2 * c;
    uv[3] = 2 * s;
    uv[4] = -2 * s;
    uv[5] = 2 * c;
    CHECK_NEAR(arap_energy(xyz, 1, tri, uv), 0.5 * 2.0, 1e-12);
    /* stretch 3 along x: J = diag(3, 1), R = I, ||J - R||^2 = 4 */
    uv[2] = 3;
    uv[3] = 0;
    uv[4] = 0;
    uv[5] = 1;
    CHECK_NEAR(arap_energy(xyz, 1, tri, uv), 0.5 * 4.0, 1e-12);
    /* shear: J = [[1, 1], [0, 1]]; polar rotation angle atan(1/2) */
    uv[2] = 1;
    uv[3] = 0;
    uv[4] = 1;
    uv[5] = 1;
    {
        double th = atan2(-1.0, 2.0), ct = cos(th), st = sin(th);
        /* ||J - R||^2 with R = [[ct, -st], [st, ct]] */
        double e = (1 - ct) * (1 - ct) + (1 + st) * (1 + st) + st * st + (1 - ct) * (1 - ct);
        CHECK_NEAR(arap_energy(xyz, 1, tri, uv), 0.5 * e, 1e-12);
    }
}

static int cancel_cb(double f, const char *stage, void *user)
{
    (void)f;
    (void)stage;
    return --*(int *)user > 0;
}

TEST(flatten_tin_cancel)
{
    double prm[2] = {40.0, 1.0};
    mesh m = make_grid(8, 8, terrain, prm);
    size_t pts[2] = {0, m.nt};
    int32_t *tp = calloc(m.nt, sizeof(int32_t));
    tin_mesh tin;
    flat_result *r = NULL;
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    trs_progress prog;
    int left = 1;
    tin.nv = m.nv;
    tin.xyz = m.xyz;
    tin.nt = m.nt;
    tin.tri = m.tri;
    tin.tri_parcel = tp;
    tin.nparcels = 1;
    tin.parcel_tri_start = pts;
    trs_flatten_opts_init(&o);
    trs_progress_init(&prog, cancel_cb, &left);
    CHECK_EQ_INT(flat_tin(ctx, &tin, NULL, &o, &prog, &r), TRS_ERR_CANCELLED);
    CHECK(r == NULL);
    free(tp);
    mesh_free(&m);
    trs_ctx_destroy(ctx);
}

TEST(flatten_rejects_bad_input)
{
    double xyz[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 5, 5, 0}, uv[8];
    int32_t tri[3] = {0, 1, 2}, two[6] = {0, 1, 2, 0, 1, 2};
    trs_flatten_opts o;
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts_init(&o);
    CHECK_EQ_INT(o.refine, 100);
    CHECK_EQ_INT(o.method, TRS_MAP_FLATTEN);
    CHECK_EQ_INT(o.scale, TRS_SCALE_FIT);
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 4, xyz, 1, tri, &o, uv), TRS_ERR_INPUT); /* unused vertex */
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 1, tri, &o, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 2, two, &o, uv), TRS_OK);
    o.scale = TRS_SCALE_METRIC;
    o.metres_per_repeat = 0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 1, tri, &o, uv), TRS_ERR_MISUSE);
    o.metres_per_repeat = 1;
    o.method = 7;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 1, tri, &o, uv), TRS_ERR_MISUSE);
    o.method = 0;
    o.refine = -1;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, 3, xyz, 1, tri, &o, uv), TRS_ERR_MISUSE);
    CHECK(strlen(trs_ctx_errmsg(ctx)) > 0);
    trs_ctx_destroy(ctx);
}

/* The sparse Cholesky against a dense check: A x = b for a mesh Laplacian
 * plus identity, random right-hand sides. */
/* Solve (graph Laplacian + I) x = b on a side x side terrain grid with
 * nthreads; x (2 n) returned, malloc'ed. */
static double *spchol_check(int side, int nthreads, size_t *nout)
{
    double prm[2] = {10.0, 1.0};
    mesh m = make_grid(side, side, terrain, prm);
    size_t n = m.nv, t, i;
    int32_t *ptr = calloc(n + 1, sizeof(int32_t)), *adj, *fill;
    double *val, *diag = calloc(n, sizeof(double)), *b = malloc(2 * n * sizeof(double)),
                 *x = malloc(2 * n * sizeof(double)), *w = malloc(2 * n * sizeof(double)),
                 *pos = malloc(2 * n * sizeof(double)), res = 0, bn = 0;
    spchol *f = NULL;
    /* graph Laplacian with unit weights (duplicates summed) + identity */
    for (t = 0; t < m.nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            ptr[m.tri[3 * t + k] + 1] += 2;
        }
    }
    for (i = 0; i < n; i++)
        ptr[i + 1] += ptr[i];
    adj = malloc((size_t)ptr[n] * sizeof(int32_t));
    val = malloc((size_t)ptr[n] * sizeof(double));
    fill = malloc(n * sizeof(int32_t));
    memcpy(fill, ptr, n * sizeof(int32_t));
    for (t = 0; t < m.nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            int32_t a = m.tri[3 * t + k], c = m.tri[3 * t + (k + 1) % 3];
            adj[fill[a]] = c;
            val[fill[a]++] = -0.5;
            adj[fill[c]] = a;
            val[fill[c]++] = -0.5;
            diag[a] += 0.5;
            diag[c] += 0.5;
        }
    }
    for (i = 0; i < n; i++) {
        diag[i] += 1.0;
        pos[2 * i] = m.xyz[3 * i];
        pos[2 * i + 1] = m.xyz[3 * i + 1];
    }
    srand(7);
    for (i = 0; i < 2 * n; i++)
        x[i] = b[i] = (double)rand() / RAND_MAX - 0.5;
    CHECK_EQ_INT(spchol_factor(NULL, n, ptr, adj, val, diag, -1, pos, nthreads, NULL, &f), TRS_OK);
    if (f) {
        spchol_solve2(f, x, w);
        for (i = 0; i < n; i++) {
            int32_t p;
            double r0 = diag[i] * x[2 * i] - b[2 * i], r1 = diag[i] * x[2 * i + 1] - b[2 * i + 1];
            for (p = ptr[i]; p < ptr[i + 1]; p++) {
                r0 += val[p] * x[2 * (size_t)adj[p]];
                r1 += val[p] * x[2 * (size_t)adj[p] + 1];
            }
            res = fmax(res, fmax(fabs(r0), fabs(r1)));
            bn = fmax(bn, fabs(b[2 * i]));
        }
        CHECK_MSG(res < 1e-10 * bn, "residual %g", res);
        spchol_destroy(f);
    }
    /* a singular matrix (pure Laplacian, nothing pinned) is refused or
     * pinned works */
    for (i = 0; i < n; i++)
        diag[i] -= 1.0;
    f = NULL;
    CHECK_EQ_INT(spchol_factor(NULL, n, ptr, adj, val, diag, 0, pos, nthreads, NULL, &f), TRS_OK);
    spchol_destroy(f);
    free(ptr);
    free(adj);
    free(val);
    free(fill);
    free(diag);
    free(b);
    free(w);
    free(pos);
    mesh_free(&m);
    *nout = n;
    return x;
}

TEST(spchol_solves_mesh_laplacian)
{
    size_t n, n1, n2, i;
    double *x = spchol_check(30, 1, &n), *x1, *x2;
    int same = 1;
    free(x);
    /* 17k rows: the two halves of the first dissection (over 4,096 rows
     * each) factor on two threads; the factor is the same bit for bit */
    x1 = spchol_check(130, 1, &n1);
    x2 = spchol_check(130, 2, &n2);
    CHECK_EQ_INT(n1, n2);
    for (i = 0; i < 2 * n1; i++)
        same &= x1[i] == x2[i];
    CHECK_MSG(same, "two-thread factor differs from one-thread");
    free(x1);
    free(x2);
}

static int stop_now(double f, const char *stage, void *user)
{
    (void)f;
    (void)stage;
    (void)user;
    return 0;
}

/* Through the public scene API at UTM coordinates: a holed parcel, a
 * two-part MultiPolygon and a small triangle on a 38-degree slope. */
TEST(scene_flatten_real_tin_utm)
{
    const double X = 412000, Y = 3612000;
    double a0[8] = {X, Y, X + 100, Y, X + 100, Y + 100, X, Y + 100};
    double ah[8] = {X + 40, Y + 40, X + 40, Y + 60, X + 60, Y + 60, X + 60, Y + 40};
    double b0[8] = {X + 150, Y, X + 200, Y, X + 200, Y + 50, X + 150, Y + 50};
    double b1[8] = {X + 150, Y + 60, X + 200, Y + 60, X + 200, Y + 100, X + 150, Y + 100};
    double c0[6] = {X + 220, Y, X + 240, Y, X + 230, Y + 15};
    const double *ra[2] = {a0, ah};
    int n4[2] = {4, 4}, n3[1] = {3};
    wkbbuf w[3];
    const unsigned char *wkbs[3];
    size_t sizes[3], np = 0, p, t;
    int64_t fids[3] = {10, 20, 30};
    const char *veg[1] = {"corn"};
    double areas[3] = {1, 1, 1}, *pts = malloc(60 * 30 * 3 * sizeof(double));
    trs_ctx *ctx = new_ctx();
    trs_scene *s = NULL;
    trs_flatten_opts o;
    trs_uv_view uf, up;
    trs_distortion df, dp, all;
    int i, j, m;
    memset(w, 0, sizeof w);
    wkb_polygon(&w[0], 2, n4, ra);
    wkb_u8(&w[1], 1);
    wkb_u32(&w[1], 6);
    wkb_u32(&w[1], 2);
    wkb_polygon(&w[1], 1, n4, (const double *const[]){b0});
    wkb_polygon(&w[1], 1, n4, (const double *const[]){b1});
    wkb_polygon(&w[2], 1, n3, (const double *const[]){c0});
    for (i = 0; i < 3; i++) {
        wkbs[i] = w[i].p;
        sizes[i] = w[i].n;
    }
    for (j = 0; j < 30; j++)
        for (i = 0; i < 60; i++) {
            double x = -10 + 4.5 * i + 0.7 * sin(3.1 * i + j), y = -10 + 4.2 * j + 0.6 * cos(1.7 * i - j);
            pts[3 * np] = X + x;
            pts[3 * np + 1] = Y + y;
            pts[3 * np + 2] = 30 + 0.8 * x + 10 * sin(y / 15);
            np++;
        }
    CHECK_EQ_INT(trs_scene_create(ctx, NULL, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 3, wkbs, sizes, fids, 1, veg, areas,
                                           sizeof(double)), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", np, pts, 3 * sizeof(double)), TRS_OK);
    trs_flatten_opts_init(&o);
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &o, NULL, NULL), TRS_ERR_MISUSE); /* no TIN yet */
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_FLATTEN, &uf), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &o, NULL, NULL), TRS_OK);
    o.method = TRS_MAP_PROJECTION;
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &o, NULL, NULL), TRS_OK);
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &o, stop_now, NULL), TRS_ERR_CANCELLED);
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_FLATTEN, &uf), TRS_OK);   /* both kept */
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_PROJECTION, &up), TRS_OK); /* kept after cancel */
    {
        trs_tin_view tv;
        int32_t maxc[3] = {-1, -1, -1};
        int in01 = 1;
        CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &tv), TRS_OK);
        CHECK_EQ_INT(uf.triangles, tv.triangles);
        for (p = 0; p < 3; p++)
            for (t = tv.parcel_tri_start[p]; t < tv.parcel_tri_start[p + 1]; t++) {
                maxc[p] = uf.tri_component[t] > maxc[p] ? uf.tri_component[t] : maxc[p];
                for (m = 0; m < 6; m++)
                    in01 &= uf.uv[6 * t + (size_t)m] >= -1e-9 && uf.uv[6 * t + (size_t)m] <= 1 + 1e-9;
            }
        CHECK_EQ_INT(maxc[0], 0);
        CHECK_EQ_INT(maxc[1], 1);
        CHECK_EQ_INT(maxc[2], 0);
        CHECK(in01);
        for (t = tv.parcel_tri_start[3]; t < tv.triangles; t++)
            CHECK(uf.tri_component[t] == -1);
    }
    for (p = 0; p < 3; p++) {
        CHECK_EQ_INT(trs_scene_get_distortion(ctx, s, TRS_MAP_FLATTEN, p, &df), TRS_OK);
        CHECK_EQ_INT(trs_scene_get_distortion(ctx, s, TRS_MAP_PROJECTION, p, &dp), TRS_OK);
        CHECK_MSG(df.l2_stretch <= 1.02 && df.l2_stretch < dp.l2_stretch, "parcel %zu: L2 %g vs projection %g",
                  p, df.l2_stretch, dp.l2_stretch);
        CHECK_EQ_INT(df.flipped, 0);
        CHECK_EQ_INT(df.mirrored, 0);
        CHECK_EQ_INT(dp.mirrored, 0);
    }
    CHECK_EQ_INT(trs_scene_get_distortion(ctx, s, TRS_MAP_FLATTEN, (size_t)-1, &all), TRS_OK);
    CHECK(all.l2_stretch <= 1.02);
    CHECK_EQ_INT(trs_scene_get_distortion(ctx, s, TRS_MAP_FLATTEN, 3, &all), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_get_distortion(ctx, s, 5, 0, &all), TRS_ERR_MISUSE);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    for (i = 0; i < 3; i++)
        wkb_free(&w[i]);
    free(pts);
}

/* A vertical wall (zero area seen from above) flattens isometrically; a
 * mesh collapsed onto a line does not fail. */
TEST(flatten_vertical_wall_and_degenerate)
{
    enum { N = 6 };
    double xyz[3 * (N + 1) * (N + 1)], uv[2 * (N + 1) * (N + 1)];
    int32_t tri[6 * N * N];
    trs_ctx *ctx = new_ctx();
    trs_flatten_opts o;
    trs_distortion d;
    int i, j, k = 0;
    for (j = 0; j <= N; j++)
        for (i = 0; i <= N; i++) {
            int v = j * (N + 1) + i;
            xyz[3 * v] = i * 2.0;
            xyz[3 * v + 1] = 5.0;
            xyz[3 * v + 2] = j * 3.0;
        }
    for (j = 0; j < N; j++)
        for (i = 0; i < N; i++) {
            int32_t a = j * (N + 1) + i, b = a + 1, c = a + N + 2, e = a + N + 1;
            int32_t t1[6] = {a, b, c, a, c, e};
            memcpy(tri + k, t1, sizeof t1);
            k += 6;
        }
    trs_flatten_opts_init(&o);
    CHECK_EQ_INT(trs_mesh_flatten(ctx, (N + 1) * (N + 1), xyz, 2 * N * N, tri, &o, uv), TRS_OK);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, (N + 1) * (N + 1), xyz, 2 * N * N, tri, uv, &d), TRS_OK);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-6);
    CHECK_EQ_INT(d.flipped, 0);
    for (i = 0; i < (N + 1) * (N + 1); i++) /* collapse onto the x axis */
        xyz[3 * i + 2] = 0;
    CHECK_EQ_INT(trs_mesh_flatten(ctx, (N + 1) * (N + 1), xyz, 2 * N * N, tri, &o, uv), TRS_OK);
    for (i = 0; i < 2 * (N + 1) * (N + 1); i++)
        CHECK(isfinite(uv[i]));
    trs_ctx_destroy(ctx);
}

int main(void)
{
    RUN(flatten_cylinder_section_matches_unrolling);
    RUN(flatten_ridge_40deg_matches_unfolding);
    RUN(flatten_cone_sector_matches_development);
    RUN(projection_on_40deg_faces_stretches_by_1_over_cos40);
    RUN(flatten_north_is_plus_v);
    RUN(flatten_azimuth_rotates_texture);
    RUN(flatten_fit_fills_unit_square_aspect_kept);
    RUN(flatten_three_vertex_parcel);
    RUN(flatten_same_at_utm_scale);
    RUN(flatten_steep_terrain_refined);
    RUN(flatten_tin_multipart_and_holed_parcels);
    RUN(flatten_tin_cancel);
    RUN(flatten_rejects_bad_input);
    RUN(spchol_solves_mesh_laplacian);
    RUN(scene_flatten_real_tin_utm);
    RUN(flatten_vertical_wall_and_degenerate);
    RUN(flatten_never_worse_than_projection_on_land);
    RUN(flatten_refinement_converges_on_energy_tolerance);
    RUN(flatten_gentle_land_skips_mds_within_its_bound);
    RUN(arap_energy_matches_closed_form);
    RUN(flatten_alloc_failures_walked);
    RUN(flatten_guard_bounds_steep_coarse_terrain_by_projection);
    return tcheck_summary("flatten");
}
