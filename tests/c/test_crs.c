/* test_crs.c - io_crs.c (PROJ edge) against independently computed values.
 *
 * The expected UTM coordinates are computed here with the Krüger series of
 * the transverse Mercator projection (Krüger 1912, in the form of Karney,
 * "Transverse Mercator with an accuracy of a few nanometers", J. Geodesy
 * 2011, eqs. 7-11 and 35, to order n^4), not with PROJ.  Near the central
 * meridian that series is accurate to far below a millimetre.
 * GPL-2.0-or-later. */
#include "io.h"
#include "support_wkb.h"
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
    CHECK_MSG(strstr(trs_ctx_errmsg(c), "point 2 of 2") != NULL, "message: %s", trs_ctx_errmsg(c));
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

/* ---- scale error and the working CRS (issue 12 item 5) ---------------- */

/* Web Mercator's scale factors measured on the WGS 84 ellipsoid: x = a lon,
 * y = a ln tan(pi/4 + lat/2) with the geodetic latitude, so along the
 * parallel k = a / (N cos lat) and along the meridian h = a / (M cos lat)
 * (N, M: the ellipsoid's radii of curvature).  At 36.6 N: 1.2441, 1.2495
 * (the sphere's 1/cos(lat) = 1.2456 lies between). */
static void web_mercator_hk(double lat_deg, double *h, double *k)
{
    double e2 = WGS84_F * (2.0 - WGS84_F), phi = lat_deg * TRS_PI / 180.0;
    double w = 1.0 - e2 * sin(phi) * sin(phi);
    *k = sqrt(w) / cos(phi);
    *h = pow(w, 1.5) / ((1.0 - e2) * cos(phi));
}

TEST(crs_scale_web_mercator_matches_ellipsoidal_formulas)
{
    trs_ctx *c = new_ctx();
    io_crs_scale sc;
    double lat = 36.6, p[2] = {-4.5, lat}, h, k;
    web_mercator_hk(lat, &h, &k);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:3857", 1, p, 2), TRS_OK);
    CHECK_EQ_INT(io_crs_scale_at(c, "EPSG:3857", p[0], p[1], &sc), TRS_OK);
    CHECK(sc.known);
    CHECK_NEAR(sc.lat, lat, 1e-9);
    CHECK_NEAR(sc.lon, -4.5, 1e-9);
    CHECK_NEAR(sc.parallel, k, 1e-7);
    CHECK_NEAR(sc.meridional, h, 1e-7);
    CHECK_NEAR(sc.worst, h, 1e-7);
    CHECK_NEAR(sc.areal, h * k, 1e-6);
    CHECK_NEAR(sqrt(h * k), 1.246, 1e-3); /* the figure, 1/cos(36.6) */
    CHECK(sc.error > TRS_CRS_MAX_SCALE_ERROR);
    trs_ctx_destroy(c);
}

TEST(crs_scale_utm_is_k0_on_the_central_meridian)
{
    /* Transverse Mercator: k = k0 = 0.9996 on the central meridian (45 E
     * for zone 38); off it, k = k0 (1 + (dlon cos lat)^2 / 2 ...) to first
     * order on the sphere: 3 degrees east at 32.5 N about 1.000578. */
    trs_ctx *c = new_ctx();
    io_crs_scale sc;
    double p[2] = {45.0, 32.5}, q[2] = {48.0, 32.5};
    double b = (3.0 * TRS_PI / 180.0) * cos(32.5 * TRS_PI / 180.0);
    double k_off = 0.9996 * (1.0 + b * b / 2.0);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:32638", 1, p, 2), TRS_OK);
    CHECK_EQ_INT(io_crs_scale_at(c, "EPSG:32638", p[0], p[1], &sc), TRS_OK);
    CHECK(sc.known);
    CHECK_NEAR(sc.parallel, 0.9996, 1e-9);
    CHECK_NEAR(sc.meridional, 0.9996, 1e-9);
    CHECK(sc.error <= TRS_CRS_MAX_SCALE_ERROR);
    CHECK_EQ_INT(io_crs_transform(c, "EPSG:4326", "EPSG:32638", 1, q, 2), TRS_OK);
    CHECK_EQ_INT(io_crs_scale_at(c, "EPSG:32638", q[0], q[1], &sc), TRS_OK);
    CHECK_NEAR(sc.parallel, k_off, 2e-5); /* first-order spherical formula */
    /* geographic: nothing to measure */
    CHECK_EQ_INT(io_crs_scale_at(c, "EPSG:4326", 44.0, 32.0, &sc), TRS_OK);
    CHECK(!sc.known);
    trs_ctx_destroy(c);
}

static void warn_sink(const char *msg, void *user)
{
    char *buf = user;
    size_t len = strlen(buf);
    snprintf(buf + len, 4096 - len, "%s\n", msg);
}

/* A scene with one 200 m square parcel centred on (lon, lat), given in
 * @p layer_crs (transformed here from lon/lat with PROJ). */
static int scene_square(trs_ctx *c, const char *layer_crs, const char *working, double lon,
                        double lat, trs_scene **out)
{
    trs_scene_opts o;
    trs_scene *s = NULL;
    double ctr[2] = {lon, lat}, xy[8];
    const double *rings[1] = {xy};
    int np = 4, rc, k;
    double d = 100.0;
    wkbbuf b = {0};
    const unsigned char *w[1];
    size_t ws[1];
    int64_t fid = 1;
    const char *veg[1] = {"corn"};
    double area = 1.0;
    *out = NULL;
    if (io_crs_transform(c, "EPSG:4326", layer_crs, 1, ctr, 2) != TRS_OK)
        return -1;
    if (strstr(layer_crs, "4326"))
        d = 0.001;
    for (k = 0; k < 4; k++) {
        xy[2 * k] = ctr[0] + ((k == 1 || k == 2) ? d : -d);
        xy[2 * k + 1] = ctr[1] + (k >= 2 ? d : -d);
    }
    wkb_polygon(&b, 1, &np, rings);
    w[0] = b.p;
    ws[0] = b.n;
    trs_scene_opts_init(&o);
    o.working_crs = working;
    rc = trs_scene_create(c, &o, &s);
    if (rc == TRS_OK)
        rc = trs_scene_add_parcels_wkb(c, s, layer_crs, 1, w, ws, &fid, 1, veg, &area,
                                       sizeof(double));
    wkb_free(&b);
    if (rc != TRS_OK) {
        trs_scene_destroy(s);
        return rc;
    }
    *out = s;
    return TRS_OK;
}

TEST(crs_parcels_in_web_mercator_get_utm_with_warning)
{
    trs_ctx *c = new_ctx();
    trs_scene *s = NULL;
    trs_crs_report r;
    char warn[4096] = "";
    trs_ctx_set_log(c, warn_sink, warn);
    CHECK_EQ_INT(scene_square(c, "EPSG:3857", NULL, -4.5, 36.6, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_crs_report(c, s, &r), TRS_OK);
    CHECK_MSG(!strcmp(r.crs, "EPSG:32630"), "crs %s", r.crs); /* 4.5 W: zone 30 */
    CHECK_EQ_INT(r.choice, TRS_CRS_FROM_UTM);
    CHECK(!strcmp(r.choice_name, "utm"));
    CHECK(!strcmp(r.reason, "scale error"));
    CHECK(!strcmp(r.parcels_crs, "EPSG:3857"));
    {
        double h, k;
        web_mercator_hk(36.6, &h, &k);
        CHECK_NEAR(r.parcels_scale_factor, h, 1e-6);
    }
    CHECK_NEAR(r.scale_factor, 0.9996 * (1.0 + pow(1.5 * TRS_PI / 180.0 * cos(36.6 * TRS_PI / 180.0), 2) / 2.0), 2e-5);
    CHECK_NEAR(r.centre_lonlat[0], -4.5, 1e-6);
    CHECK_NEAR(r.centre_lonlat[1], 36.6, 1e-6);
    CHECK_MSG(strstr(warn, "EPSG:3857") && strstr(warn, "1.2441") && strstr(warn, "1.2495") && strstr(warn, "EPSG:32630"),
              "warning: %s", warn);
    trs_scene_destroy(s);
    trs_ctx_destroy(c);
}

TEST(crs_explicit_web_mercator_is_an_error_naming_its_scale)
{
    trs_ctx *c = new_ctx();
    trs_scene *s = NULL;
    const char *m;
    CHECK_EQ_INT(scene_square(c, "EPSG:32630", "EPSG:3857", -4.5, 36.6, &s), TRS_ERR_CRS);
    CHECK(s == NULL);
    m = trs_ctx_errmsg(c);
    CHECK_MSG(strstr(m, "EPSG:3857") && strstr(m, "1.2441") && strstr(m, "1.2495") && strstr(m, "EPSG:32630") &&
                  !strstr(m, "io_crs"),
              "message: %s", m);
    /* a working CRS within the threshold is kept as given */
    CHECK_EQ_INT(scene_square(c, "EPSG:3857", "EPSG:32630", -4.5, 36.6, &s), TRS_OK);
    if (s) {
        trs_crs_report r;
        CHECK_EQ_INT(trs_scene_get_crs_report(c, s, &r), TRS_OK);
        CHECK(!strcmp(r.crs, "EPSG:32630"));
        CHECK_EQ_INT(r.choice, TRS_CRS_FROM_OPTION);
        CHECK(!strcmp(r.reason, ""));
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(c);
}

TEST(crs_parcels_in_utm_are_kept)
{
    trs_ctx *c = new_ctx();
    trs_scene *s = NULL;
    trs_crs_report r;
    char warn[4096] = "";
    trs_ctx_set_log(c, warn_sink, warn);
    /* also a neighbouring zone's CRS 2 degrees past its edge at 32 N:
     * k about 1.0038, within 0.5 %: kept */
    CHECK_EQ_INT(scene_square(c, "EPSG:32638", NULL, 44.42, 32.46, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_crs_report(c, s, &r), TRS_OK);
    CHECK(!strcmp(r.crs, "EPSG:32638"));
    CHECK_EQ_INT(r.choice, TRS_CRS_FROM_PARCELS);
    CHECK(!strcmp(r.reason, ""));
    CHECK_NEAR(r.scale_factor, r.parcels_scale_factor, 0.0);
    trs_scene_destroy(s);
    /* 9 degrees from zone 38's meridian (54 E), k about 1.0096: too far */
    CHECK_EQ_INT(scene_square(c, "EPSG:32638", NULL, 54.0, 32.0, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_crs_report(c, s, &r), TRS_OK);
    CHECK_MSG(!strcmp(r.crs, "EPSG:32640"), "crs %s", r.crs);
    CHECK(!strcmp(r.reason, "scale error"));
    CHECK(r.parcels_scale_factor > 1.0 + TRS_CRS_MAX_SCALE_ERROR);
    CHECK(warn[0] != '\0');
    trs_scene_destroy(s);
    trs_ctx_destroy(c);
}

TEST(crs_geographic_layer_with_metre_coordinates_names_the_cause)
{
    /* A layer said to be EPSG:4326 whose coordinates are UTM metres (a
     * GeoJSON without "crs"): no internal name, the coordinates and the
     * CRS named. */
    trs_ctx *c = new_ctx();
    trs_scene *s = NULL;
    trs_scene_opts o;
    double xy[8] = {445950, 3590000, 446050, 3590000, 446050, 3590100, 445950, 3590100};
    const double *rings[1] = {xy};
    int np = 4;
    wkbbuf b = {0};
    const unsigned char *w[1];
    size_t ws[1];
    int64_t fid = 1;
    const char *veg[1] = {"corn"};
    double area = 1.0;
    const char *m;
    wkb_polygon(&b, 1, &np, rings);
    w[0] = b.p;
    ws[0] = b.n;
    trs_scene_opts_init(&o);
    CHECK_EQ_INT(trs_scene_create(c, &o, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(c, s, "EPSG:4326", 1, w, ws, &fid, 1, veg, &area,
                                           sizeof(double)),
                 TRS_ERR_CRS);
    m = trs_ctx_errmsg(c);
    CHECK_MSG(!strstr(m, "io_crs") && strstr(m, "EPSG:4326") && strstr(m, "446050") &&
                  strstr(m, "longitude/latitude"),
              "message: %s", m);
    wkb_free(&b);
    trs_scene_destroy(s);
    /* the UTM chooser itself names no function either */
    {
        char u[32];
        CHECK_EQ_INT(io_crs_utm_for(c, 305.0, 435.0, u, sizeof u), TRS_ERR_CRS);
        CHECK_MSG(!strstr(trs_ctx_errmsg(c), "io_crs"), "message: %s", trs_ctx_errmsg(c));
    }
    trs_ctx_destroy(c);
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
    RUN(crs_scale_web_mercator_matches_ellipsoidal_formulas);
    RUN(crs_scale_utm_is_k0_on_the_central_meridian);
    RUN(crs_parcels_in_web_mercator_get_utm_with_warning);
    RUN(crs_explicit_web_mercator_is_an_error_naming_its_scale);
    RUN(crs_parcels_in_utm_are_kept);
    RUN(crs_geographic_layer_with_metre_coordinates_names_the_cause);
    return tcheck_summary("crs");
}
