/* test_crs.c - io_crs.c (PROJ edge) against independently computed values.
 *
 * The expected UTM coordinates are computed here with the Krüger series of
 * the transverse Mercator projection (Krüger 1912, in the form of Karney,
 * "Transverse Mercator with an accuracy of a few nanometers", J. Geodesy
 * 2011, eqs. 7-11 and 35, to order n^4), not with PROJ.  Near the central
 * meridian that series is accurate to far below a millimetre.
 * GPL-2.0-or-later. */
#include "io.h"
#include "tcheck.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* WGS 84 */
#define WGS84_A 6378137.0
#define WGS84_F (1.0 / 298.257223563)

/* Forward UTM by the Krüger series; lon0 = central meridian (degrees). */
static void kruger_utm(double lon, double lat, double lon0, int south, double *e, double *nn)
{
    const double k0 = 0.9996, fe = 500000.0, fn = south ? 10000000.0 : 0.0;
    double f = WGS84_F, n = f / (2.0 - f), n2 = n * n, n3 = n2 * n, n4 = n3 * n;
    double A = WGS84_A / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0);
    double alpha[5];
    double phi = lat * TRS_PI / 180.0, dl = (lon - lon0) * TRS_PI / 180.0;
    double ecc = 2.0 * sqrt(n) / (1.0 + n);
    double t, xi, eta, x, y;
    int j;
    alpha[1] = n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0;
    alpha[2] = 13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0;
    alpha[3] = 61.0 * n3 / 240.0 - 103.0 * n4 / 140.0;
    alpha[4] = 49561.0 * n4 / 161280.0;
    /* conformal latitude via t = tan(chi) */
    t = sinh(atanh(sin(phi)) - ecc * atanh(ecc * sin(phi)));
    xi = atan2(t, cos(dl));
    eta = atanh(sin(dl) / sqrt(1.0 + t * t));
    x = eta;
    y = xi;
    for (j = 1; j <= 4; j++) {
        x += alpha[j] * cos(2.0 * j * xi) * sinh(2.0 * j * eta);
        y += alpha[j] * sin(2.0 * j * xi) * cosh(2.0 * j * eta);
    }
    *e = fe + k0 * A * x;
    *nn = fn + k0 * A * y;
}

static trs_ctx *new_ctx(void)
{
    trs_ctx *c = NULL;
    if (trs_ctx_create(&c) != TRS_OK)
        abort();
    return c;
}

TEST(crs_hilla_wgs84_to_utm38_matches_kruger)
{
    /* Hilla (Iraq) and points around it, lon/lat, stride 3 (third slot untouched). */
    double pts[4][3] = {{44.4217, 32.4637, 7.0},
                        {44.3000, 32.3000, 7.0},
                        {44.9500, 32.9000, 7.0},
                        {43.2000, 31.8000, 7.0}};
    double orig[4][3];
    trs_ctx *c = new_ctx();
    int i;
    memcpy(orig, pts, sizeof pts);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:32638", 4, &pts[0][0], 3), TRS_OK);
    for (i = 0; i < 4; i++) {
        double e, n;
        kruger_utm(orig[i][0], orig[i][1], 45.0, 0, &e, &n);
        CHECK_NEAR(pts[i][0], e, 1e-3); /* metres */
        CHECK_NEAR(pts[i][1], n, 1e-3);
        CHECK(pts[i][2] == 7.0);
    }
    /* sanity: Hilla is about 4.43e5 E, 3.59e6 N */
    CHECK(pts[0][0] > 4.3e5 && pts[0][0] < 4.5e5);
    CHECK(pts[0][1] > 3.58e6 && pts[0][1] < 3.60e6);
    trs_ctx_destroy(c);
}

TEST(crs_southern_hemisphere_utm_matches_kruger)
{
    double p[2] = {-70.65, -33.45}; /* Santiago de Chile, zone 19 south */
    double e, n;
    char utm[32];
    trs_ctx *c = new_ctx();
    CHECK_EQ_INT(io_crs_utm_for(c, p[0], p[1], utm, sizeof utm), TRS_OK);
    CHECK(!strcmp(utm, "EPSG:32719"));
    kruger_utm(p[0], p[1], -69.0, 1, &e, &n);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", utm, 1, p, 2), TRS_OK);
    CHECK_NEAR(p[0], e, 1e-3);
    CHECK_NEAR(p[1], n, 1e-3);
    trs_ctx_destroy(c);
}

TEST(crs_roundtrip_utm_to_geographic)
{
    double p[2] = {443000.25, 3592000.75};
    trs_ctx *c = new_ctx();
    double e, n;
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:32638", "EPSG:4326", 1, p, 2), TRS_OK);
    /* lon first (x = east) even though EPSG:4326 is lat-first */
    CHECK(p[0] > 44.0 && p[0] < 45.0);
    CHECK(p[1] > 32.0 && p[1] < 33.0);
    kruger_utm(p[0], p[1], 45.0, 0, &e, &n);
    CHECK_NEAR(e, 443000.25, 1e-3);
    CHECK_NEAR(n, 3592000.75, 1e-3);
    trs_ctx_destroy(c);
}

TEST(crs_web_mercator_matches_spherical_formula)
{
    double p[2] = {44.4217, 32.4637};
    const double R = 6378137.0;
    double ex = R * p[0] * TRS_PI / 180.0;
    double ey = R * log(tan(TRS_PI / 4.0 + p[1] * TRS_PI / 360.0));
    trs_ctx *c = new_ctx();
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:3857", 1, p, 2), TRS_OK);
    CHECK_NEAR(p[0], ex, 1e-6);
    CHECK_NEAR(p[1], ey, 1e-6);
    trs_ctx_destroy(c);
}

TEST(crs_same_crs_is_exact_noop)
{
    double p[2] = {443000.123456789, 3592000.987654321};
    trs_ctx *c = new_ctx();
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:32638", "EPSG:32638", 1, p, 2), TRS_OK);
    CHECK(p[0] == 443000.123456789 && p[1] == 3592000.987654321);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:32638", "EPSG:4326", 0, NULL, 2), TRS_OK);
    trs_ctx_destroy(c);
}

TEST(crs_describe_kinds_and_units)
{
    trs_ctx *c = new_ctx();
    char *name = NULL;
    int proj = -1, m = -1;
    CHECK_EQ_INT(io_crs_describe(c, "EPSG:32638", &name, &proj, &m), TRS_OK);
    CHECK(name && !strcmp(name, "EPSG:32638"));
    CHECK(proj == 1 && m == 1);
    trs_mfree(name);
    CHECK_EQ_INT(io_crs_describe(c, "EPSG:4326", &name, &proj, &m), TRS_OK);
    CHECK(name && !strcmp(name, "EPSG:4326"));
    CHECK(proj == 0 && m == 0);
    trs_mfree(name);
    /* NAD83 / California zone 5 (ftUS): projected, not metres */
    CHECK_EQ_INT(io_crs_describe(c, "EPSG:2229", &name, &proj, &m), TRS_OK);
    CHECK(proj == 1 && m == 0);
    trs_mfree(name);
    /* a PROJ string without +type=crs */
    CHECK_EQ_INT(io_crs_describe(c, "+proj=utm +zone=38 +datum=WGS84 +units=m +no_defs", &name,
                                 &proj, &m),
                 TRS_OK);
    CHECK(name != NULL);
    CHECK(proj == 1 && m == 1);
    trs_mfree(name);
    /* NULL out-parameters are allowed */
    CHECK_EQ_INT(io_crs_describe(c, "EPSG:32638", NULL, NULL, NULL), TRS_OK);
    trs_ctx_destroy(c);
}

TEST(crs_describe_identifies_wkt_without_id)
{
    static const char wkt[] =
        "PROJCS[\"WGS 84 / UTM zone 38N\",GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\","
        "SPHEROID[\"WGS 84\",6378137,298.257223563]],PRIMEM[\"Greenwich\",0],"
        "UNIT[\"degree\",0.0174532925199433]],PROJECTION[\"Transverse_Mercator\"],"
        "PARAMETER[\"latitude_of_origin\",0],PARAMETER[\"central_meridian\",45],"
        "PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\",500000],"
        "PARAMETER[\"false_northing\",0],UNIT[\"metre\",1],AXIS[\"Easting\",EAST],"
        "AXIS[\"Northing\",NORTH]]";
    trs_ctx *c = new_ctx();
    char *name = NULL;
    int proj = 0, m = 0;
    CHECK_EQ_INT(io_crs_describe(c, wkt, &name, &proj, &m), TRS_OK);
    CHECK_MSG(name && !strcmp(name, "EPSG:32638"), "got %s", name ? name : "(null)");
    CHECK(proj == 1 && m == 1);
    trs_mfree(name);
    trs_ctx_destroy(c);
}

TEST(crs_bad_crs_is_crs_error_with_proj_message)
{
    trs_ctx *c = new_ctx();
    char *name = (char *)1;
    double p[2] = {1, 2};
    CHECK_EQ_INT(io_crs_describe(c, "EPSG:999999", &name, NULL, NULL), TRS_ERR_CRS);
    CHECK(name == NULL);
    CHECK(strstr(trs_ctx_errmsg(c), "EPSG:999999") != NULL);
    CHECK_MSG(strstr(trs_ctx_errmsg(c), "PROJ:") != NULL, "message: %s", trs_ctx_errmsg(c));
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "not a crs", 1, p, 2), TRS_ERR_CRS);
    CHECK(strstr(trs_ctx_errmsg(c), "not a crs") != NULL);
    CHECK_EQ_INT(io_crs_describe(c, "", &name, NULL, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:32638", 1, p, 1), TRS_ERR_MISUSE);
    trs_ctx_destroy(c);
}

TEST(crs_untransformable_point_is_reported)
{
    trs_ctx *c = new_ctx();
    double p[4] = {44.0, 32.0, 44.0, 95.0}; /* second point: latitude 95 */
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:32638", 2, p, 2), TRS_ERR_CRS);
    CHECK_MSG(strstr(trs_ctx_errmsg(c), "point 1") != NULL, "message: %s", trs_ctx_errmsg(c));
    trs_ctx_destroy(c);
}

TEST(crs_utm_zone_rules)
{
    trs_ctx *c = new_ctx();
    char b[32];
    CHECK_EQ_INT(io_crs_utm_for(c, 44.42, 32.46, b, sizeof b), TRS_OK);
    CHECK(!strcmp(b, "EPSG:32638"));
    CHECK_EQ_INT(io_crs_utm_for(c, 5.3, 60.4, b, sizeof b), TRS_OK); /* Bergen */
    CHECK(!strcmp(b, "EPSG:32632"));
    CHECK_EQ_INT(io_crs_utm_for(c, 15.6, 78.2, b, sizeof b), TRS_OK); /* Svalbard */
    CHECK(!strcmp(b, "EPSG:32633"));
    CHECK_EQ_INT(io_crs_utm_for(c, 180.0, 10.0, b, sizeof b), TRS_OK);
    CHECK(!strcmp(b, "EPSG:32601"));
    CHECK_EQ_INT(io_crs_utm_for(c, -180.0, -10.0, b, sizeof b), TRS_OK);
    CHECK(!strcmp(b, "EPSG:32701"));
    CHECK_EQ_INT(io_crs_utm_for(c, 179.99, 0.0, b, sizeof b), TRS_OK);
    CHECK(!strcmp(b, "EPSG:32660"));
    CHECK_EQ_INT(io_crs_utm_for(c, NAN, 0.0, b, sizeof b), TRS_ERR_CRS);
    CHECK_EQ_INT(io_crs_utm_for(c, 0.0, 91.0, b, sizeof b), TRS_ERR_CRS);
    CHECK_EQ_INT(io_crs_utm_for(c, 0.0, 0.0, b, 4), TRS_ERR_MISUSE);
    trs_ctx_destroy(c);
}

TEST(crs_allocation_failures_free_everything)
{
    /* Walk the failure point through a fresh context's first describe
     * (PROJ state creation + canonical name) and transform. */
    long k;
    int ok_desc = 0, ok_tr = 0;
    for (k = 0; k < 50 && !(ok_desc && ok_tr); k++) {
        trs_ctx *c = new_ctx();
        char *name = NULL;
        double p[2] = {44.4, 32.4};
        int st;
        trs_debug_fail_alloc_after(k);
        st = io_crs_describe(c, "EPSG:32638", &name, NULL, NULL);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK) {
            CHECK(name && !strcmp(name, "EPSG:32638"));
            ok_desc = 1;
        } else {
            CHECK(name == NULL);
        }
        trs_mfree(name);
        trs_ctx_destroy(c);
        c = new_ctx();
        trs_debug_fail_alloc_after(k);
        st = io_crs_transform(c, "+proj=longlat +datum=WGS84", "EPSG:32638", 1, p, 2);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK)
            ok_tr = 1;
        trs_ctx_destroy(c);
    }
    CHECK(ok_desc && ok_tr);
}

int main(void)
{
    RUN(crs_hilla_wgs84_to_utm38_matches_kruger);
    RUN(crs_southern_hemisphere_utm_matches_kruger);
    RUN(crs_roundtrip_utm_to_geographic);
    RUN(crs_web_mercator_matches_spherical_formula);
    RUN(crs_same_crs_is_exact_noop);
    RUN(crs_describe_kinds_and_units);
    RUN(crs_describe_identifies_wkt_without_id);
    RUN(crs_bad_crs_is_crs_error_with_proj_message);
    RUN(crs_untransformable_point_is_reported);
    RUN(crs_utm_zone_rules);
    RUN(crs_allocation_failures_free_everything);
    return tcheck_summary("crs");
}
