/* test_dem.c - a DEM as elevation through the scene API (api_dem.c): the
 * DEM sampled in its own CRS, its messages, and allocation failures through
 * trs_scene_add_dem and trs_scene_build_tin.  Expected values are analytic:
 * a plane in longitude/latitude whose value at every TIN vertex is
 * recomputed here (vertex -> longitude/latitude by PROJ, independently of
 * the library's lattice).  GPL-2.0-or-later. */
#include "support_wkb.h"
#include "tcheck.h"
#include "terrascene.h"

#include <math.h>
#include <proj.h>
#include <stdlib.h>
#include <string.h>

#define X0 446000.0
#define Y0 3593000.0

static int64_t fids[1] = {7};
static const char *veg[1] = {"corn"};
static double areas[1] = {1};

static trs_scene *scene_with_parcel(trs_ctx *ctx, wkbbuf *w, double z_scale)
{
    trs_scene *s = NULL;
    trs_scene_opts so;
    const unsigned char *wkbs[1];
    size_t sizes[1];
    double r0[10] = {X0 + 1.3, Y0 + 2.7, X0 + 190.1, Y0 + 4.4, X0 + 195.5, Y0 + 188.8, X0 + 40, Y0 + 160, X0 + 3.3, Y0 + 191.9};
    int n5[1] = {5};
    wkb_reset(w);
    wkb_polygon(w, 1, n5, (const double *const[]){r0});
    wkbs[0] = w->p, sizes[0] = w->n;
    trs_scene_opts_init(&so);
    so.z_scale = z_scale;
    if (trs_scene_create(ctx, &so, &s) ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, wkbs, sizes, fids, 1, veg, areas, sizeof(double)))
        return NULL;
    return s;
}

/* longitude/latitude of a UTM 38N point, by PROJ */
static void to_lonlat(double x, double y, double *lon, double *lat)
{
    PJ_CONTEXT *pc = proj_context_create();
    PJ *op = proj_create_crs_to_crs(pc, "EPSG:32638", "EPSG:4326", NULL), *norm;
    PJ_COORD c;
    norm = proj_normalize_for_visualization(pc, op);
    c = proj_trans(norm, PJ_FWD, proj_coord(x, y, 0, 0));
    *lon = c.xy.x;
    *lat = c.xy.y;
    proj_destroy(norm);
    proj_destroy(op);
    proj_context_destroy(pc);
}

/* lon/lat grid over the parcel: 5e-5 degree cells (about 5 m) */
static double plane_ll(double lon, double lat) { return 100 + 2000 * (lon - 44.4) - 3000 * (lat - 32.47); }

TEST(dem_in_lonlat_is_sampled_in_its_own_crs)
{
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf w = {0};
    PJ_CONTEXT *pc = proj_context_create();
    PJ *op = proj_create_crs_to_crs(pc, "EPSG:32638", "EPSG:4326", NULL), *norm;
    PJ_COORD c;
    size_t W = 80, H = 70;
    float *z = malloc(W * H * sizeof *z);
    double gt[6], lon0, lat0;
    trs_tin_view v;
    double worst = 0;
    norm = proj_normalize_for_visualization(pc, op);
    c = proj_trans(norm, PJ_FWD, proj_coord(X0 - 60, Y0 + 250, 0, 0));
    lon0 = c.xy.x, lat0 = c.xy.y;
    gt[0] = lon0, gt[1] = 5e-5, gt[2] = 0, gt[3] = lat0, gt[4] = 0, gt[5] = -5e-5;
    for (size_t r = 0; r < H; r++)
        for (size_t q = 0; q < W; q++)
            z[r * W + q] = (float)plane_ll(gt[0] + ((double)q + 0.5) * gt[1], gt[3] + ((double)r + 0.5) * gt[5]);
    trs_ctx_create(&ctx);
    s = scene_with_parcel(ctx, &w, 1);
    CHECK(s != NULL);
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:4326", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_OK);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_OK);
    /* a plane in lon/lat is nearly a plane in UTM at this size: every vertex
     * (DEM cells, frame, parcel and Steiner vertices) within float noise of it */
    for (size_t i = 0; i < v.vertices; i++) {
        c = proj_trans(norm, PJ_FWD, proj_coord(v.xyz[3 * i] + v.origin[0], v.xyz[3 * i + 1] + v.origin[1], 0, 0));
        worst = fmax(worst, fabs(v.xyz[3 * i + 2] + v.origin[2] - plane_ll(c.xy.x, c.xy.y)));
    }
    CHECK_MSG(worst < 0.02, "worst Z error %g m", worst);
    CHECK(v.vertices < W * H / 4); /* adaptive */
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    proj_destroy(norm);
    proj_destroy(op);
    proj_context_destroy(pc);
    wkb_free(&w);
    free(z);
}

TEST(dem_messages_name_the_cause)
{
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf w = {0};
    size_t W = 60, H = 60;
    float *z = malloc(W * H * sizeof *z);
    double gt[6] = {X0 - 50, 5, 0, Y0 + 250, 0, -5}, bad[6];
    trs_ctx_create(&ctx);
    s = scene_with_parcel(ctx, &w, 1);
    for (size_t i = 0; i < W * H; i++)
        z[i] = -9999;
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "nodata") != NULL);
    for (size_t i = 0; i < W * H; i++)
        z[i] = NAN;
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, NAN, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "NaN") != NULL);
    for (size_t i = 0; i < W * H; i++)
        z[i] = 10;
    memcpy(bad, gt, sizeof bad);
    bad[1] = 0;
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), bad, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "pixel size") != NULL);
    bad[1] = NAN;
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), bad, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "pixel size") != NULL);
    memcpy(bad, gt, sizeof bad);
    bad[0] += 1e5; /* far east */
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), bad, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "does not overlap") != NULL);
    z[5] = INFINITY;
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "row 1, column 6") != NULL);
    z[5] = 10;
    /* the scene is still usable after every refusal */
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_OK);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    trs_scene_destroy(s);
    /* overflow with the z-scale */
    s = scene_with_parcel(ctx, &w, 1e308);
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:32638", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "z-scale") != NULL && strstr(trs_ctx_errmsg(ctx), "out of range") != NULL);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    wkb_free(&w);
    free(z);
}

/* Every allocation failure in add_dem (lattice, window) and build_tin (fill,
 * simplification, points, frame, check rounds) is TRS_ERR_NOMEM, leaves the
 * scene as it was and leaks nothing (ASan). */
TEST(dem_allocation_failures)
{
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf w = {0};
    size_t W = 70, H = 60;
    float *z = malloc(W * H * sizeof *z);
    double gt[6] = {0, 5e-5, 0, 0, 0, -5e-5};
    long n1, n2, nomem = 0, other = 0;
    trs_tin_view v;
    to_lonlat(X0 - 60, Y0 + 250, &gt[0], &gt[3]);
    for (size_t r = 0; r < H; r++)
        for (size_t q = 0; q < W; q++)
            z[r * W + q] = (r > 20 && r < 30 && q > 10 && q < 25) ? -9999.0f : (float)(50 + 0.3 * sin(0.3 * (double)q) * (double)r * 0.05);
    trs_ctx_create(&ctx);
    s = scene_with_parcel(ctx, &w, 1);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_scene_add_dem(ctx, s, "EPSG:4326", W, H, z, W * sizeof(float), gt, -9999, 0), TRS_OK);
    n1 = trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    n2 = trs_debug_fail_alloc_after(-1);
    trs_scene_destroy(s);
    s = scene_with_parcel(ctx, &w, 1);
    for (long k = 0; k < n1 + 1; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = trs_scene_add_dem(ctx, s, "EPSG:4326", W, H, z, W * sizeof(float), gt, -9999, 0);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_OK)
            break;
        if (rc == TRS_ERR_NOMEM)
            nomem++;
        else
            other++;
    }
    CHECK_EQ_INT(other, 0);
    CHECK(nomem >= 2);
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, NULL, NULL, NULL), TRS_OK);
    nomem = 0;
    for (long k = 0; k < n2 + 1; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = trs_scene_build_tin(ctx, s, NULL, NULL, NULL);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_ERR_NOMEM) {
            nomem++;
            CHECK_EQ_INT(trs_scene_get_tin(ctx, s, &v), TRS_OK); /* the previous TIN is kept */
        } else if (rc != TRS_OK) {
            other++;
        }
    }
    CHECK_EQ_INT(other, 0);
    CHECK(nomem >= n2 / 2);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    wkb_free(&w);
    free(z);
}

int main(void)
{
    RUN(dem_in_lonlat_is_sampled_in_its_own_crs);
    RUN(dem_messages_name_the_cause);
    RUN(dem_allocation_failures);
    return tcheck_summary("dem");
}
