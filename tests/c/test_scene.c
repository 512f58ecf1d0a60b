/* test_scene.c - scene inputs: WKB parsing, validation, origin, selection
 * through the public API, allocation-failure walk. */
#include "scene.h"
#include "support_wkb.h"
#include "tcheck.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define E0 446000.0
#define N0 3594000.0

static const double sq[] = {E0, N0, E0 + 100, N0, E0 + 100, N0 + 50, E0, N0 + 50};
static const double hole[] = {E0 + 10, N0 + 10, E0 + 10, N0 + 20, E0 + 20, N0 + 20, E0 + 20, N0 + 10};
static const double sq2[] = {E0 + 100, N0, E0 + 200, N0, E0 + 200, N0 + 50, E0 + 100, N0 + 50};
static const char *const veg[] = {"corn", "wheat", "barley", "unused"};

static trs_scene *new_scene(trs_ctx *ctx)
{
    trs_scene *s = NULL;
    CHECK(trs_scene_create(ctx, NULL, &s) == TRS_OK);
    return s;
}

/* two parcels: a square with a hole (fid 11), and a neighbour (fid 12) */
static int add_two(trs_ctx *ctx, trs_scene *s, const double *areas)
{
    wkbbuf a = {0}, b = {0};
    const double *r1[] = {sq, hole}, *r2[] = {sq2};
    int n1[] = {4, 4}, n2[] = {4};
    const unsigned char *w[2];
    size_t sz[2];
    int64_t fid[2] = {11, 12};
    int rc;
    wkb_polygon(&a, 2, n1, r1);
    wkb_polygon(&b, 1, n2, r2);
    w[0] = a.p;
    w[1] = b.p;
    sz[0] = a.n;
    sz[1] = b.n;
    rc = trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 2, w, sz, fid, 4, veg, areas, 4 * sizeof(double));
    wkb_free(&a);
    wkb_free(&b);
    return rc;
}

static const double areas2[] = {100, 4800, 0, 0, 0, 0, 0, 0};

TEST(scene_parses_polygon_with_hole_relative_to_origin)
{
    trs_ctx *ctx;
    trs_scene *s;
    trs_scene_info info;
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK_MSG(add_two(ctx, s, areas2) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(s->nrings, 3);
    CHECK_EQ_INT(s->ring_hole[0], 0);
    CHECK_EQ_INT(s->ring_hole[1], 1);
    CHECK_EQ_INT(s->ring_parcel[2], 1);
    CHECK_EQ_INT(s->ring_off[1], 4); /* closing vertex dropped */
    CHECK_EQ_INT(s->ring_off[3], 12);
    /* origin: centre of the extent (E0..E0+200, N0..N0+50), rounded */
    CHECK_NEAR(s->origin[0], E0 + 100, 0);
    CHECK_NEAR(s->origin[1], N0 + 25, 0);
    CHECK_NEAR(s->ring_xy[0], -100, 0);
    CHECK_NEAR(s->ring_xy[1], -25, 0);
    CHECK(trs_scene_get_info(ctx, s, &info) == TRS_OK);
    CHECK_EQ_INT(info.parcels, 2);
    CHECK_EQ_INT(info.parts, 2);
    CHECK(strcmp(info.crs, "EPSG:32638") == 0);
    CHECK_NEAR(info.extent[0], E0, 0);
    CHECK_NEAR(info.extent[3], N0 + 50, 0);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_rejects_non_polygon_and_names_fid)
{
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf b = {0};
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 7;
    double ar[4] = {1, 0, 0, 0};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    wkb_u8(&b, 1);
    wkb_u32(&b, 1001); /* Point Z */
    wkb_f64(&b, E0);
    wkb_f64(&b, N0);
    wkb_f64(&b, 3);
    w[0] = b.p;
    sz[0] = b.n;
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 4, veg, ar, 32), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "fid 7") != NULL);
    CHECK(strstr(trs_ctx_errmsg(ctx), "Point") != NULL);
    CHECK_EQ_INT(s->nparcels, 0);
    wkb_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_rejects_self_intersecting_ring)
{
    static const double bow[] = {E0, N0, E0 + 10, N0 + 10, E0 + 10, N0, E0, N0 + 5};
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf b = {0};
    const double *r[] = {bow};
    int n[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 42;
    double ar[4] = {1, 0, 0, 0};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    wkb_polygon(&b, 1, n, r);
    w[0] = b.p;
    sz[0] = b.n;
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 4, veg, ar, 32), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "fid 42") && strstr(trs_ctx_errmsg(ctx), "self-intersects"));
    /* a symmetric bow-tie (zero signed area) is reported as self-intersecting too */
    {
        static const double sym[] = {E0, N0, E0 + 10, N0 + 10, E0 + 10, N0, E0, N0 + 10};
        const double *r2[] = {sym};
        wkb_reset(&b);
        wkb_polygon(&b, 1, n, r2);
        w[0] = b.p;
        sz[0] = b.n;
        CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 4, veg, ar, 32),
                     TRS_ERR_INPUT);
        CHECK(strstr(trs_ctx_errmsg(ctx), "self-intersects") != NULL);
    }
    wkb_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_rejects_truncated_and_unclosed_wkb)
{
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf b = {0};
    const double *r[] = {sq};
    int n[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 5;
    double ar[4] = {1, 0, 0, 0};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    wkb_polygon(&b, 1, n, r);
    w[0] = b.p;
    sz[0] = b.n - 3;
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 4, veg, ar, 32), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "fid 5") != NULL);
    /* unclosed: overwrite the closing point's x */
    {
        double bad = E0 + 1;
        memcpy(b.p + b.n - 16, &bad, 8);
    }
    sz[0] = b.n;
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 4, veg, ar, 32), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "not closed") != NULL);
    wkb_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_rejects_negative_and_infinite_areas_naming_field)
{
    trs_ctx *ctx;
    trs_scene *s;
    double a[8] = {1, 2, 3, 4, 1, -2, 0, 0};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK_EQ_INT(add_two(ctx, s, a), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "fid 12") && strstr(trs_ctx_errmsg(ctx), "'wheat'") &&
          strstr(trs_ctx_errmsg(ctx), "negative"));
    a[5] = INFINITY;
    CHECK_EQ_INT(add_two(ctx, s, a), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "infinite") != NULL);
    a[5] = NAN; /* NULL is fine */
    CHECK_EQ_INT(add_two(ctx, s, a), TRS_OK);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_points_reject_nan_and_are_relative)
{
    trs_ctx *ctx;
    trs_scene *s;
    double p[6] = {E0 + 1, N0 + 2, 30, E0, N0, NAN};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 1, p, 24), TRS_ERR_MISUSE); /* parcels first */
    CHECK(add_two(ctx, s, areas2) == TRS_OK);
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 2, p, 24), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "item 1") && strstr(trs_ctx_errmsg(ctx), "NaN"));
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 1, p, 24), TRS_OK);
    CHECK_NEAR(s->pts[0], 1 - 100, 1e-9);
    CHECK_NEAR(s->pts[1], 2 - 25, 1e-9);
    CHECK_NEAR(s->pts[2], 30, 0);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_missing_crs_is_an_error_unless_assumed)
{
    trs_ctx *ctx;
    trs_scene *s;
    trs_scene_opts o;
    wkbbuf b = {0};
    const double *r[] = {sq};
    int n[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 1;
    double ar[4] = {1, 0, 0, 0};
    trs_ctx_create(&ctx);
    wkb_polygon(&b, 1, n, r);
    w[0] = b.p;
    sz[0] = b.n;
    s = new_scene(ctx);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, NULL, 1, w, sz, &fid, 4, veg, ar, 32), TRS_ERR_CRS);
    CHECK(strstr(trs_ctx_errmsg(ctx), "assume-crs") != NULL);
    trs_scene_destroy(s);
    trs_scene_opts_init(&o);
    o.assume_crs = "EPSG:32638";
    CHECK(trs_scene_create(ctx, &o, &s) == TRS_OK);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb(ctx, s, NULL, 1, w, sz, &fid, 4, veg, ar, 32), TRS_OK);
    trs_scene_destroy(s);
    wkb_free(&b);
    trs_ctx_destroy(ctx);
}

TEST(scene_geographic_parcels_get_utm_zone)
{
    /* a 0.001 x 0.001 degree square at Hilla (44.43 E, 32.48 N): UTM 38N */
    static const double g[] = {44.43, 32.48, 44.431, 32.48, 44.431, 32.481, 44.43, 32.481};
    trs_ctx *ctx;
    trs_scene *s;
    wkbbuf b = {0};
    const double *r[] = {g};
    int n[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 1;
    double ar[4] = {1, 0, 0, 0};
    trs_ctx_create(&ctx);
    wkb_polygon(&b, 1, n, r);
    w[0] = b.p;
    sz[0] = b.n;
    s = new_scene(ctx);
    CHECK_MSG(trs_scene_add_parcels_wkb(ctx, s, "EPSG:4326", 1, w, sz, &fid, 4, veg, ar, 32) == TRS_OK, "%s",
              trs_ctx_errmsg(ctx));
    CHECK(s->crs && strcmp(s->crs, "EPSG:32638") == 0);
    /* easting of 44.43E in zone 38 (CM 45E) is below 500 km, northing ~3.59e6 */
    CHECK(s->origin[0] > 440000 && s->origin[0] < 450000);
    CHECK(s->origin[1] > 3590000 && s->origin[1] < 3600000);
    trs_scene_destroy(s);
    wkb_free(&b);
    trs_ctx_destroy(ctx);
}

TEST(scene_select_lists_every_missing_texture_at_once)
{
    trs_ctx *ctx;
    trs_scene *s;
    trs_select_opts so;
    int64_t ids[2] = {1, 2};
    const char *tv[2] = {"corn", "barley"}, *tp[2] = {"/nonexistent/a.png", "/nonexistent/b.png"};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK(add_two(ctx, s, areas2) == TRS_OK);
    CHECK(trs_scene_set_textures(ctx, s, 2, ids, tv, tp) == TRS_OK);
    trs_select_opts_init(&so);
    CHECK_EQ_INT(trs_scene_select_textures(ctx, s, &so), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "'wheat'") && strstr(trs_ctx_errmsg(ctx), "'unused'"));
    CHECK(strstr(trs_ctx_errmsg(ctx), "a.png") && strstr(trs_ctx_errmsg(ctx), "b.png"));
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_select_through_api_with_in_memory_images)
{
    trs_ctx *ctx;
    trs_scene *s;
    trs_select_opts so;
    int64_t ids[4] = {1, 2, 3, 4};
    const char *tv[4] = {"wheat", "corn", "barley", "unused"};
    const char *tp[4] = {"w.png", "c.png", "b.png", "u.png"};
    uint8_t px[4] = {1, 2, 3, 255};
    double a[8] = {100, 100, 0, 0, 0, 0, 0, 0}; /* tie corn/wheat -> wheat (row 0); all zero */
    size_t row, i;
    const char *v;
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK(add_two(ctx, s, a) == TRS_OK);
    CHECK(trs_scene_set_textures(ctx, s, 4, ids, tv, tp) == TRS_OK);
    for (i = 0; i < 4; i++)
        CHECK(trs_scene_set_texture_rgba(ctx, s, i, 1, 1, px, 0) == TRS_OK);
    trs_select_opts_init(&so);
    CHECK_MSG(trs_scene_select_textures(ctx, s, &so) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK(trs_scene_parcel_texture(ctx, s, 0, &row, &v) == TRS_OK);
    CHECK_EQ_INT(row, 0);
    CHECK(strcmp(v, "wheat") == 0);
    CHECK(trs_scene_parcel_texture(ctx, s, 1, &row, &v) == TRS_OK);
    CHECK_EQ_INT(row, 3);
    CHECK(strcmp(v, "unused") == 0);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_texture_table_rejects_duplicates_listing_them)
{
    trs_ctx *ctx;
    trs_scene *s;
    int64_t ids[3] = {1, 2, 3};
    const char *tv[3] = {"corn", "wheat", "corn"}, *tp[3] = {"a", "b", "c"};
    trs_ctx_create(&ctx);
    s = new_scene(ctx);
    CHECK_EQ_INT(trs_scene_set_textures(ctx, s, 3, ids, tv, tp), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "'corn' (rows 1 and 3)") != NULL);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(api_misuse_never_crashes)
{
    trs_ctx *ctx;
    trs_scene *s = (trs_scene *)1;
    CHECK_EQ_INT(trs_ctx_create(NULL), TRS_ERR_MISUSE);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(trs_scene_create(ctx, NULL, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_add_points(ctx, NULL, NULL, 0, NULL, 24), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_get_info(ctx, NULL, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_ctx_set_threads(ctx, -1), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_ctx_set_mem_budget(ctx, 10), TRS_ERR_MISUSE);
    {
        trs_scene_opts o;
        trs_scene_opts_init(&o);
        o.z_scale = -1;
        CHECK_EQ_INT(trs_scene_create(ctx, &o, &s), TRS_ERR_MISUSE);
        CHECK(s == NULL);
    }
    trs_scene_destroy(NULL);
    trs_ctx_destroy(NULL);
    CHECK(strcmp(trs_errstr(TRS_OK), "success") == 0);
    CHECK(strcmp(trs_errstr(99), "unknown status") == 0);
    CHECK(strstr(trs_errstr(TRS_ERR_NOMEM), "memory") != NULL);
    trs_ctx_destroy(ctx);
}

TEST(scene_allocation_failures_free_everything)
{
    /* Walk the failure point through scene creation, parcels, points,
     * texture table and selection: every step either succeeds or reports
     * NOMEM, and ASan/valgrind see no leak. */
    long total, k;
    int ok_seen = 0;
    for (k = 0;; k++) {
        trs_ctx *ctx = NULL;
        trs_scene *s = NULL;
        int rc;
        double p[3] = {E0 + 1, N0 + 2, 30};
        int64_t ids[4] = {1, 2, 3, 4};
        const char *tv[4] = {"corn", "wheat", "barley", "unused"}, *tp[4] = {"c", "w", "b", "u"};
        uint8_t px[4] = {1, 2, 3, 255};
        size_t i;
        trs_debug_fail_alloc_after(k);
        rc = trs_ctx_create(&ctx);
        if (rc == TRS_OK)
            rc = trs_scene_create(ctx, NULL, &s);
        if (rc == TRS_OK)
            rc = add_two(ctx, s, areas2);
        if (rc == TRS_OK)
            rc = trs_scene_add_points(ctx, s, "EPSG:32638", 1, p, 24);
        if (rc == TRS_OK)
            rc = trs_scene_set_textures(ctx, s, 4, ids, tv, tp);
        for (i = 0; rc == TRS_OK && i < 4; i++)
            rc = trs_scene_set_texture_rgba(ctx, s, i, 1, 1, px, 0);
        if (rc == TRS_OK)
            rc = trs_scene_select_textures(ctx, s, NULL);
        total = trs_debug_fail_alloc_after(-1);
        CHECK_MSG(rc == TRS_OK || rc == TRS_ERR_NOMEM, "step %ld: rc %d (%s)", k, rc, trs_ctx_errmsg(ctx));
        trs_scene_destroy(s);
        trs_ctx_destroy(ctx);
        if (rc == TRS_OK) {
            ok_seen = 1;
            break;
        }
        if (k > 10000)
            break;
    }
    (void)total;
    CHECK(ok_seen);
    CHECK(k > 10); /* the walk really went through many allocations */
}

int main(void)
{
    RUN(scene_parses_polygon_with_hole_relative_to_origin);
    RUN(scene_rejects_non_polygon_and_names_fid);
    RUN(scene_rejects_self_intersecting_ring);
    RUN(scene_rejects_truncated_and_unclosed_wkb);
    RUN(scene_rejects_negative_and_infinite_areas_naming_field);
    RUN(scene_points_reject_nan_and_are_relative);
    RUN(scene_missing_crs_is_an_error_unless_assumed);
    RUN(scene_geographic_parcels_get_utm_zone);
    RUN(scene_select_lists_every_missing_texture_at_once);
    RUN(scene_select_through_api_with_in_memory_images);
    RUN(scene_texture_table_rejects_duplicates_listing_them);
    RUN(api_misuse_never_crashes);
    RUN(scene_allocation_failures_free_everything);
    return tcheck_summary("scene");
}
