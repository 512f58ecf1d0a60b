/* test_limits.c - requests and values beyond what the core can hold or
 * compute, refused up front with a message that names the cause: TIN
 * refinement beyond the memory budget, non-finite or out-of-range
 * coordinates and Z. */
#include "raycast.h"
#include "scene.h"
#include "support_wkb.h"
#include "tcheck.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define E0 445000.0
#define N0 3594000.0

static int add_square(trs_ctx *ctx, trs_scene *s, int64_t fid, double side)
{
    double sq[8] = {E0, N0, E0 + side, N0, E0 + side, N0 + side, E0, N0 + side};
    wkbbuf a = {0};
    const double *r1[] = {sq};
    int n1[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    static const char *const veg[] = {"corn"};
    static const double areas[] = {1};
    int rc;
    wkb_polygon(&a, 1, n1, r1);
    w[0] = a.p;
    sz[0] = a.n;
    rc = trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 1, veg, areas, sizeof(double));
    wkb_free(&a);
    return rc;
}

/* gentle land (about 2 degrees) sampled on a jittered grid around it */
static int add_points(trs_ctx *ctx, trs_scene *s, double side, int n)
{
    double *p = malloc((size_t)n * n * 3 * sizeof *p);
    int i, j, k = 0, rc;
    uint64_t r = 88172645463325252ull;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double u, v;
            r ^= r << 13, r ^= r >> 7, r ^= r << 17;
            u = (double)(r >> 11) / 9007199254740992.0;
            r ^= r << 13, r ^= r >> 7, r ^= r << 17;
            v = (double)(r >> 11) / 9007199254740992.0;
            p[3 * k] = E0 - 10 + (side + 20) * (i + 0.3 * u) / (n - 1);
            p[3 * k + 1] = N0 - 10 + (side + 20) * (j + 0.3 * v) / (n - 1);
            p[3 * k + 2] = 30 + 0.035 * (p[3 * k] - E0);
            k++;
        }
    rc = trs_scene_add_points(ctx, s, "EPSG:32638", (size_t)k, p, 3 * sizeof(double));
    free(p);
    return rc;
}

TEST(tin_refinement_beyond_the_memory_budget_is_refused_before_refining)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    trs_tin_opts o;
    const char *msg;
    clock_t t0;
    int rc;
    trs_ctx_create(&ctx);
    trs_scene_create(ctx, NULL, &s);
    CHECK(add_square(ctx, s, 3, 300) == TRS_OK);
    CHECK(add_points(ctx, s, 300, 12) == TRS_OK);
    trs_tin_opts_init(&o);
    o.max_edge = 0.05;
    t0 = clock();
    rc = trs_scene_build_tin(ctx, s, &o, NULL, NULL);
    msg = trs_ctx_errmsg(ctx);
    CHECK_EQ_INT(rc, TRS_ERR_INPUT);
    /* the hull is at least the 300 m square: >= 90000 / (2 * 0.433 * 0.05^2)
     * = 41.6M vertices; it used to refine to 50M vertices (7.7 GB) */
    CHECK_MSG(strstr(msg, "needs at least 4") && strstr(msg, "vertices") && strstr(msg, "memory budget"), "%s",
              msg);
    {
        const char *p = strstr(msg, "needs at least ");
        double need = p ? atof(p + 15) : 0;
        CHECK_MSG(need >= 90000.0 / (2 * 0.4330127 * 0.0025) && need < 1.2 * (320.0 * 320.0) / (2 * 0.4330127 * 0.0025),
                  "%s", msg);
    }
    CHECK((double)(clock() - t0) / CLOCKS_PER_SEC < 5.0); /* refused, not refined (not a timing test: 100x slack) */
    CHECK(s->tin == NULL);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(tin_refinement_estimate_is_a_lower_bound_of_the_real_count)
{
    /* a request that fits: built, and the estimate (what the refusal
     * would have said) does not exceed the vertices the TIN really has */
    trs_ctx *ctx;
    trs_scene *s = NULL;
    trs_tin_opts o;
    trs_tin_view v;
    trs_ctx_create(&ctx);
    trs_scene_create(ctx, NULL, &s);
    CHECK(add_square(ctx, s, 3, 300) == TRS_OK);
    CHECK(add_points(ctx, s, 300, 12) == TRS_OK);
    trs_tin_opts_init(&o);
    o.max_edge = 6;
    CHECK_MSG(trs_scene_build_tin(ctx, s, &o, NULL, NULL) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK(trs_scene_get_tin(ctx, s, &v) == TRS_OK);
    CHECK_MSG((double)v.vertices >= 90000.0 / (2 * 0.4330127 * 36.0), "%zu vertices", v.vertices);
    /* the same request under a budget too small for it: refused */
    CHECK(trs_ctx_set_mem_budget(ctx, (size_t)1 << 20) == TRS_OK);
    o.max_edge = 0.9; /* >= 128k vertices: 19 MB > 1 MiB */
    CHECK_EQ_INT(trs_scene_build_tin(ctx, s, &o, NULL, NULL), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "memory budget of 1 MiB"), "%s", trs_ctx_errmsg(ctx));
    CHECK(s->tin != NULL); /* the previous TIN is kept */
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

static int add_square_at(trs_ctx *ctx, trs_scene *s, int64_t fid, double e, double n, double side)
{
    double sq[8] = {e, n, e + side, n, e + side, n + side, e, n + side};
    wkbbuf a = {0};
    const double *r1[] = {sq};
    int n1[] = {4};
    const unsigned char *w[1];
    size_t sz[1];
    static const char *const veg[] = {"corn"};
    static const double areas[] = {1};
    int rc;
    wkb_polygon(&a, 1, n1, r1);
    w[0] = a.p;
    sz[0] = a.n;
    rc = trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 1, veg, areas, sizeof(double));
    wkb_free(&a);
    return rc;
}

TEST(coordinates_out_of_range_are_named_not_collinear)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    double pts[4 * 3] = {E0, N0, 10, E0 + 100, N0, 11, E0 + 100, N0 + 100, 1e300, E0, N0 + 100, 12};
    trs_scene_opts so;
    trs_ctx_create(&ctx);
    /* a parcel at 1e300: refused at once, naming the fid (was "collinear") */
    trs_scene_create(ctx, NULL, &s);
    CHECK_EQ_INT(add_square_at(ctx, s, 42, 4.45e299, 3.59e300, 1e297), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "fid 42") && strstr(trs_ctx_errmsg(ctx), "out of range"), "%s",
              trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    s = NULL;
    /* at 1e10 m: within the input bound, beyond the working CRS's */
    trs_scene_create(ctx, NULL, &s);
    CHECK_EQ_INT(add_square_at(ctx, s, 43, 4.45e10, 3.59e10, 100), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "fid 43") && strstr(trs_ctx_errmsg(ctx), "out of range"), "%s",
              trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    s = NULL;
    /* an elevation point with Z 1e300: out of range, with its index and place */
    trs_scene_create(ctx, NULL, &s);
    CHECK(add_square(ctx, s, 3, 100) == TRS_OK);
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 4, pts, 3 * sizeof(double)), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "item 2") && strstr(trs_ctx_errmsg(ctx), "Z is out of range"), "%s",
              trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    s = NULL;
    /* a z-scale that overflows ordinary Z: "not finite after the z-scale" */
    pts[8] = 13;
    trs_scene_opts_init(&so);
    so.z_scale = 1e308;
    trs_scene_create(ctx, &so, &s);
    CHECK(add_square(ctx, s, 3, 100) == TRS_OK);
    CHECK_EQ_INT(trs_scene_add_points(ctx, s, "EPSG:32638", 4, pts, 3 * sizeof(double)), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "item 0") && strstr(trs_ctx_errmsg(ctx), "not finite after the z-scale"),
              "%s", trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    s = NULL;
    /* ordinary values pass */
    trs_scene_create(ctx, NULL, &s);
    CHECK(add_square(ctx, s, 3, 100) == TRS_OK);
    CHECK_MSG(trs_scene_add_points(ctx, s, "EPSG:32638", 4, pts, 3 * sizeof(double)) == TRS_OK, "%s",
              trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

static int setup(trs_ctx *ctx, double px, double py, double pz, double ux, double uy, double uz)
{
    trs_camera c;
    cam_frame f;
    const double origin[3] = {E0, N0, 0};
    trs_camera_init(&c);
    c.pos[0] = px, c.pos[1] = py, c.pos[2] = pz;
    c.look[0] = E0, c.look[1] = N0, c.look[2] = 0;
    c.up[0] = ux, c.up[1] = uy, c.up[2] = uz;
    c.vfov = 40;
    return cam_setup(ctx, &c, origin, 64, 48, 10, &f);
}

TEST(camera_messages_say_what_is_wrong)
{
    trs_ctx *ctx;
    trs_ctx_create(&ctx);
    /* a valid camera with a huge (or tiny) but usable up vector */
    CHECK_MSG(setup(ctx, E0 + 100, N0 - 200, 150, 0, 0, 1) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_MSG(setup(ctx, E0 + 100, N0 - 200, 150, 1e300, 1e300, 1e300) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_MSG(setup(ctx, E0 + 100, N0 - 200, 150, 0, 0, 1e-300) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    /* a position at 1e308: out of range (was "up vector is zero or parallel") */
    CHECK_EQ_INT(setup(ctx, 1e308, N0, 150, 0, 0, 1), TRS_ERR_MISUSE);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "camera position") && strstr(trs_ctx_errmsg(ctx), "out of range"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(setup(ctx, E0, N0, NAN, 0, 0, 1), TRS_ERR_MISUSE);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "camera position") && strstr(trs_ctx_errmsg(ctx), "not finite"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(setup(ctx, E0 + 1, N0, 100, INFINITY, 0, 1), TRS_ERR_MISUSE);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "camera up vector") && strstr(trs_ctx_errmsg(ctx), "not finite"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(setup(ctx, E0 + 1, N0, 100, 0, 0, 0), TRS_ERR_MISUSE);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "up vector is zero"), "%s", trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(setup(ctx, E0, N0, 100, 0, 0, 1), TRS_ERR_MISUSE); /* looking straight down, up = z */
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "parallel to the view direction"), "%s", trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(setup(ctx, E0, N0, 0, 0, 0, 1), TRS_ERR_MISUSE);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "look point equals its position"), "%s", trs_ctx_errmsg(ctx));
    trs_ctx_destroy(ctx);
}

int main(void)
{
    RUN(tin_refinement_beyond_the_memory_budget_is_refused_before_refining);
    RUN(tin_refinement_estimate_is_a_lower_bound_of_the_real_count);
    RUN(coordinates_out_of_range_are_named_not_collinear);
    RUN(camera_messages_say_what_is_wrong);
    return tcheck_summary("limits");
}
