/* test_metrics.c - distortion metrics and SNR_rms against hand-computed
 * values.  GPL-2.0-or-later. */
#include "tcheck.h"
#include "metrics.h"
#include "terrascene.h"

#include <math.h>
#include <stdlib.h>

/* A unit right triangle in the plane z = 0 and its image under the linear
 * map uv = M (x, y).  The map uv -> surface is M^-1, whose singular values
 * are 1/sigma_i(M). */
TEST(metrics_linear_map_singular_values)
{
    double p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    /* M = diag(2, 0.5): uv -> surface has singular values 2 (from 0.5) and 0.5 */
    double q[6] = {0, 0, 2, 0, 0, 0.5};
    double smax, smin, auv, a3;
    metrics_tri_sv(p, q, &smax, &smin, &auv, &a3);
    CHECK_NEAR(smax, 2.0, 1e-12);
    CHECK_NEAR(smin, 0.5, 1e-12);
    CHECK_NEAR(auv, 0.5, 1e-12);
    CHECK_NEAR(a3, 0.5, 1e-12);
    /* a rotation by 30 degrees and a shear-free scale: sv = 1/3 both */
    {
        double c = cos(TRS_PI / 6), s = sin(TRS_PI / 6), q2[6];
        q2[0] = 0; q2[1] = 0;
        q2[2] = 3 * c; q2[3] = 3 * s;
        q2[4] = -3 * s; q2[5] = 3 * c;
        metrics_tri_sv(p, q2, &smax, &smin, &auv, &a3);
        CHECK_NEAR(smax, 1.0 / 3, 1e-12);
        CHECK_NEAR(smin, 1.0 / 3, 1e-12);
        CHECK_NEAR(auv, 4.5, 1e-12);
    }
    /* shear M = [[1, 1], [0, 1]]: singular values of M are phi, 1/phi
     * (phi = golden ratio), so those of M^-1 as well */
    {
        double q3[6] = {0, 0, 1, 0, 1, 1}, phi = 0.5 * (1 + sqrt(5.0));
        metrics_tri_sv(p, q3, &smax, &smin, &auv, &a3);
        CHECK_NEAR(smax, phi, 1e-12);
        CHECK_NEAR(smin, 1 / phi, 1e-12);
    }
}

/* A triangle tilted 40 degrees about the x axis, mapped by projection:
 * stretch 1/cos 40 along the slope, 1 across. */
TEST(metrics_projection_of_a_slope)
{
    double a = 40 * TRS_PI / 180, p[9] = {0, 0, 0, 1, 0, 0, 0, cos(a), sin(a)};
    double q[6] = {0, 0, 1, 0, 0, cos(a)};
    double smax, smin, auv, a3;
    metrics_tri_sv(p, q, &smax, &smin, &auv, &a3);
    CHECK_NEAR(smax, 1 / cos(a), 1e-12);
    CHECK_NEAR(smin, 1.0, 1e-12);
    CHECK_NEAR(a3, 0.5, 1e-12);
}

TEST(metrics_distortion_scales_area_and_counts)
{
    /* two triangles of a unit square, uv = 3 * (x, y): after area scaling
     * isometric */
    double xyz[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    double uv[12], c[12];
    trs_distortion d;
    int i, k;
    for (i = 0; i < 4; i++) {
        uv[2 * i] = 3 * xyz[3 * i];
        uv[2 * i + 1] = 3 * xyz[3 * i + 1];
    }
    for (i = 0; i < 2; i++)
        for (k = 0; k < 3; k++) {
            c[6 * i + 2 * k] = uv[2 * tri[3 * i + k]];
            c[6 * i + 2 * k + 1] = uv[2 * tri[3 * i + k] + 1];
        }
    CHECK_EQ_INT(metrics_distortion(NULL, xyz, 2, tri, c, NULL, &d, NULL), TRS_OK);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-12);
    CHECK_NEAR(d.linf_stretch, 1.0, 1e-12);
    CHECK_NEAR(d.angle_distortion, 1.0, 1e-12);
    CHECK_NEAR(d.area_distortion, 1.0, 1e-12);
    CHECK_NEAR(d.surface_area, 1.0, 1e-12);
    CHECK_EQ_INT(d.flipped, 0);
    CHECK_EQ_INT(d.mirrored, 0);
    CHECK_EQ_INT(d.triangles, 2);
    /* mirror: u -> -u: both mirrored, none flipped */
    for (i = 0; i < 6; i++)
        c[2 * i] = -c[2 * i];
    CHECK_EQ_INT(metrics_distortion(NULL, xyz, 2, tri, c, NULL, &d, NULL), TRS_OK);
    CHECK_EQ_INT(d.mirrored, 2);
    CHECK_EQ_INT(d.flipped, 0);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-12);
}

/* Non-uniform map: u = 2x, v = y on a unit square (two triangles).  The
 * uv -> surface singular values are 1/2 and 1; UV area 2, so scaling by
 * 1/sqrt 2 makes them sqrt2/2 and sqrt2: L2 = sqrt((2 + 1/2)/2), angle
 * distortion (2 + 1/2)/2, area distortion 1. */
TEST(metrics_anisotropic_map)
{
    double xyz[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    double uv[8] = {0, 0, 2, 0, 2, 1, 0, 1};
    trs_ctx *ctx;
    trs_distortion d;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(trs_mesh_distortion(ctx, 4, xyz, 2, tri, uv, &d), TRS_OK);
    CHECK_NEAR(d.l2_stretch, sqrt(1.25), 1e-12);
    CHECK_NEAR(d.linf_stretch, sqrt(2.0), 1e-12);
    CHECK_NEAR(d.angle_distortion, 1.25, 1e-12);
    CHECK_NEAR(d.area_distortion, 1.0, 1e-12);
    /* one flipped triangle: move vertex 2 across the diagonal */
    {
        double uv2[8] = {0, 0, 2, 0, -0.5, 0.5, 0, 1};
        CHECK_EQ_INT(trs_mesh_distortion(ctx, 4, xyz, 2, tri, uv2, &d), TRS_OK);
        CHECK_EQ_INT(d.flipped, 1);
        CHECK_EQ_INT(d.mirrored, 0);
    }
    CHECK_EQ_INT(trs_mesh_distortion(ctx, 4, xyz, 2, tri, NULL, &d), TRS_ERR_MISUSE);
    {
        int32_t bad[6] = {0, 1, 2, 0, 2, 4};
        CHECK_EQ_INT(trs_mesh_distortion(ctx, 4, xyz, 2, bad, uv, &d), TRS_ERR_INPUT);
    }
    trs_ctx_destroy(ctx);
}

TEST(metrics_per_surface_scaling_and_combine)
{
    /* two unit squares as two surfaces, the second at UV scale 10: each is
     * scaled on its own, so both are isometric */
    double xyz[24] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 5, 0, 0, 6, 0, 0, 6, 1, 0, 5, 1, 0};
    int32_t tri[12] = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7};
    int32_t comp[4] = {0, 0, 1, 1};
    double c[24];
    trs_distortion d, parts[2], all;
    int t, k;
    for (t = 0; t < 4; t++)
        for (k = 0; k < 3; k++) {
            double s = t < 2 ? 1.0 : 10.0;
            c[6 * t + 2 * k] = s * xyz[3 * tri[3 * t + k]];
            c[6 * t + 2 * k + 1] = s * xyz[3 * tri[3 * t + k] + 1];
        }
    CHECK_EQ_INT(metrics_distortion(NULL, xyz, 4, tri, c, comp, &d, NULL), TRS_OK);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-12);
    /* combine: parcels with L2 1 (area 1) and 2 (area 3) */
    memset(parts, 0, sizeof parts);
    parts[0].l2_stretch = 1;
    parts[0].linf_stretch = 1.5;
    parts[0].angle_distortion = 1;
    parts[0].area_distortion = 1;
    parts[0].surface_area = 1;
    parts[0].triangles = 2;
    parts[1] = parts[0];
    parts[1].l2_stretch = 2;
    parts[1].linf_stretch = 3;
    parts[1].angle_distortion = 2;
    parts[1].surface_area = 3;
    parts[1].flipped = 1;
    metrics_combine(2, parts, &all);
    CHECK_NEAR(all.l2_stretch, sqrt((1 + 3 * 4) / 4.0), 1e-12);
    CHECK_NEAR(all.linf_stretch, 3, 0);
    CHECK_NEAR(all.angle_distortion, 7.0 / 4, 1e-12);
    CHECK_NEAR(all.surface_area, 4, 0);
    CHECK_EQ_INT(all.flipped, 1);
    CHECK_EQ_INT(all.triangles, 4);
}

TEST(metrics_degenerate_uv_triangle_is_infinite)
{
    double p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, q[6] = {0, 0, 1, 1, 2, 2};
    double smax, smin, auv, a3;
    metrics_tri_sv(p, q, &smax, &smin, &auv, &a3);
    CHECK(isinf(smax) && isinf(smin));
    CHECK_NEAR(auv, 0, 0);
}

TEST(snr_rms_hand_values)
{
    double ref[4] = {1, 2, 3, 4}, test[4] = {1, 2, 3, 5};
    uint8_t mask[4] = {1, 1, 1, 0};
    double s;
    trs_ctx *ctx;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(trs_snr_rms(ctx, 4, ref, test, NULL, &s), TRS_OK);
    CHECK_NEAR(s, sqrt(30.0), 1e-12); /* sum ref^2 = 30, sum diff^2 = 1 */
    CHECK_EQ_INT(trs_snr_rms(ctx, 4, ref, test, mask, &s), TRS_OK);
    CHECK(isinf(s) && s > 0);
    CHECK_EQ_INT(trs_snr_rms(ctx, 4, NULL, test, NULL, &s), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_snr_rms(NULL, 4, ref, test, NULL, &s), TRS_ERR_MISUSE);
    trs_ctx_destroy(ctx);
}

TEST(metrics_alloc_failure_many_surfaces)
{
    /* 100 single-triangle surfaces: the accumulators leave the stack */
    enum { N = 100 };
    static double xyz[9 * N], c[6 * N];
    static int32_t tri[3 * N], comp[N];
    trs_distortion d;
    int t, k;
    for (t = 0; t < N; t++) {
        double p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
        for (k = 0; k < 9; k++)
            xyz[9 * t + k] = p[k] + (k % 3 == 0 ? 2.0 * t : 0);
        for (k = 0; k < 3; k++) {
            tri[3 * t + k] = 3 * t + k;
            c[6 * t + 2 * k] = xyz[9 * t + 3 * k];
            c[6 * t + 2 * k + 1] = xyz[9 * t + 3 * k + 1];
        }
        comp[t] = t;
    }
    trs_debug_fail_alloc_after(0);
    CHECK_EQ_INT(metrics_distortion(NULL, xyz, N, tri, c, comp, &d, NULL), TRS_ERR_NOMEM);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(metrics_distortion(NULL, xyz, N, tri, c, comp, &d, NULL), TRS_OK);
    CHECK_NEAR(d.l2_stretch, 1.0, 1e-12);
}

int main(void)
{
    RUN(metrics_linear_map_singular_values);
    RUN(metrics_projection_of_a_slope);
    RUN(metrics_distortion_scales_area_and_counts);
    RUN(metrics_anisotropic_map);
    RUN(metrics_per_surface_scaling_and_combine);
    RUN(metrics_degenerate_uv_triangle_is_infinite);
    RUN(snr_rms_hand_values);
    RUN(metrics_alloc_failure_many_surfaces);
    return tcheck_summary("metrics");
}
