/* test_vis.c - the visibility pass (vis.c) and the single-triangle hit it
 * uses (bvh_tri_hit): against a brute-force double-precision referee over
 * every triangle, against the BVH path's images, and on frames a triangle
 * crossing the camera plane touches.  GPL-2.0-or-later. */
#include "tcheck.h"
#include "bvh.h"
#include "raycast.h"
#include "scene.h"
#include "vis.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static uint64_t rng_state = 88172645463325252ull;
static double urand(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 9007199254740992.0;
}

/* A messy terrain at UTM scale: a jittered grid of n x n cells over
 * size metres with random diagonals, a 2.5 degree slope with metre-scale
 * bumps, and about 3 % of the triangles left out (holes, a ragged hull). */
static trs_scene *messy_terrain(trs_ctx *ctx, int n, double size, double x0, double y0)
{
    size_t nv = (size_t)(n + 1) * (size_t)(n + 1), nt = 0;
    double *xyz = malloc(nv * 3 * sizeof *xyz);
    int32_t *tri = malloc(2 * (size_t)n * (size_t)n * 3 * sizeof *tri);
    trs_scene *s = NULL;
    int i, j;
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            size_t v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            double jx = i > 0 && i < n ? 0.6 * (urand() - 0.5) : 0, jy = j > 0 && j < n ? 0.6 * (urand() - 0.5) : 0;
            double x = size * (i + jx) / n, y = size * (j + jy) / n;
            xyz[3 * v] = x0 + x;
            xyz[3 * v + 1] = y0 + y;
            xyz[3 * v + 2] = 212.0 + tan(2.5 * TRS_PI / 180) * x + 3.0 * sin(x / 37.0) * cos(y / 23.0) + 0.2 * urand();
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            int32_t t6[6];
            int k;
            if (urand() < 0.5)
                t6[0] = a, t6[1] = b, t6[2] = d, t6[3] = a, t6[4] = d, t6[5] = c;
            else
                t6[0] = a, t6[1] = b, t6[2] = c, t6[3] = b, t6[4] = d, t6[5] = c;
            for (k = 0; k < 2; k++) {
                if (urand() < 0.03)
                    continue;
                memcpy(tri + 3 * nt, t6 + 3 * k, 3 * sizeof *tri);
                nt++;
            }
        }
    trs_scene_create_from_mesh(ctx, nv, xyz, nt, tri, NULL, &s);
    free(xyz);
    free(tri);
    return s;
}

/* Ray-triangle in double (Moller-Trumbore): t and the smallest barycentric
 * weight (negative outside); 0 if the ray is parallel to the plane. */
static int ref_hit(const double o[3], const double d[3], const float *a, const float *b, const float *c, double *t,
                   double *mb)
{
    double e1[3], e2[3], p[3], q[3], s[3], det, u, v;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = (double)b[k] - a[k];
        e2[k] = (double)c[k] - a[k];
        s[k] = o[k] - a[k];
    }
    p[0] = d[1] * e2[2] - d[2] * e2[1];
    p[1] = d[2] * e2[0] - d[0] * e2[2];
    p[2] = d[0] * e2[1] - d[1] * e2[0];
    det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (det == 0)
        return 0;
    u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / det;
    q[0] = s[1] * e1[2] - s[2] * e1[1];
    q[1] = s[2] * e1[0] - s[0] * e1[2];
    q[2] = s[0] * e1[1] - s[1] * e1[0];
    v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / det;
    *t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    *mb = fmin(fmin(u, v), 1 - u - v);
    return 1;
}

/* Render the tri buffer and colours with the visibility pass (rc_vis_mode
 * 2) and with the BVH alone (1); check every pixel-centre triangle against
 * the brute-force nearest of the exact double ray: equal, or a tie on an
 * edge (the referee's triangle entered by less than 1e-7 of barycentric
 * weight, ours touched within 1e-7, at the same depth). */
static void check_camera(trs_ctx *ctx, trs_scene *s, const trs_camera *cam, int W, int H, int spp, int filter,
                         int preview, int *bad, int *differ, int *colour_differ, int *hits)
{
    trs_render_opts o;
    trs_render_buffers b0, b1;
    const struct render_cache *rc;
    cam_frame cf;
    int x, y, mode;
    size_t n = (size_t)W * (size_t)H, i;
    memset(&b0, 0, sizeof b0);
    memset(&b1, 0, sizeof b1);
    b0.tri = malloc(n * sizeof *b0.tri);
    b1.tri = malloc(n * sizeof *b1.tri);
    b0.rgba = malloc(4 * n);
    b1.rgba = malloc(4 * n);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = spp, o.filter = filter, o.preview = preview;
    for (mode = 0; mode < 2; mode++) {
        rc_vis_mode = mode ? 1 : 2;
        CHECK(trs_scene_render(ctx, s, cam, &o, mode ? &b1 : &b0, NULL, NULL, NULL) == TRS_OK);
    }
    rc_vis_mode = 0;
    rc = s->rcache;
    CHECK(cam_setup(ctx, cam, s->origin, W, H, rc->hi[2], &cf) == TRS_OK);
    for (i = 0; i < n; i++) {
        *differ += b0.tri[i] != b1.tri[i];
        *colour_differ += memcmp(b0.rgba + 4 * i, b1.rgba + 4 * i, 4) != 0;
    }
    for (y = 0; y < H; y++)
        for (x = 0; x < W; x++) {
            double oo[3], d[3], best = INFINITY, mbest = 0, to = 0, mo = -1;
            int32_t ref = -1, ours = b0.tri[(size_t)y * W + x];
            size_t t;
            /* the pixel's centre ray (the preview: its 2 x 2 block's) */
            if (preview)
                cam_ray(&cf, (double)(x / 2 * 2) + 1.0, (double)(y / 2 * 2) + 1.0, oo, d);
            else
                cam_ray(&cf, x + 0.5, y + 0.5, oo, d);
            for (t = 0; t < rc->nt; t++) {
                const int32_t *tv = s->tin->tri + 3 * t;
                double tt, mb;
                if (!ref_hit(oo, d, rc->vtx + 3 * (size_t)tv[0], rc->vtx + 3 * (size_t)tv[1],
                             rc->vtx + 3 * (size_t)tv[2], &tt, &mb))
                    continue;
                if ((int32_t)t == ours)
                    to = tt, mo = mb;
                if (mb >= 0 && tt > 0 && tt < best)
                    best = tt, ref = (int32_t)t, mbest = mb;
            }
            *hits += ours >= 0;
            if (ours == ref)
                continue;
            if (ours >= 0 && ref >= 0 && mo > -1e-7 && (mbest < 1e-7 || mo < 1e-7) && fabs(to - best) <= 1e-6 * best)
                continue; /* both on a shared edge */
            if (ours < 0 && ref >= 0 && mbest < 1e-7)
                continue; /* the referee's grazes its edge */
            if (ours >= 0 && ref < 0 && mo > -1e-7 && mo < 1e-7)
                continue; /* ours touches its edge: the referee misses by rounding */
            if (*bad < 5)
                fprintf(stderr, "  pixel (%d, %d): ours %d (t %.9g, margin %.3g), referee %d (t %.9g, margin %.3g)\n",
                        x, y, (int)ours, to, mo, (int)ref, best, mbest);
            (*bad)++;
        }
    free(b0.tri);
    free(b1.tri);
    free(b0.rgba);
    free(b1.rgba);
}

static void cameras(trs_ctx *ctx, trs_scene *s, double x0, double y0, double size, trs_camera cam[4])
{
    double t1[3] = {x0 + 0.5 * size, y0 + 0.45 * size, 230};
    trs_camera_default(ctx, s, 96.0 / 64.0, &cam[0]);
    trs_camera_orbit(ctx, s, t1, 30, 62, 0.6 * size, 45, &cam[1]);
    /* low over the land (about 5 m), looking ahead and 40 degrees down
     * with a 70 degree field: the camera plane meets the ground some 5 m
     * behind the camera's foot, the view 1.5 m ahead of it, so the
     * triangles under the camera cross the plane inside the view */
    trs_camera_init(&cam[2]);
    cam[2].pos[0] = x0 + 0.41 * size, cam[2].pos[1] = y0 + 0.37 * size;
    cam[2].pos[2] = 212.0 + tan(2.5 * TRS_PI / 180) * 0.41 * size + 2.0 + 3.0;
    cam[2].look[0] = cam[2].pos[0] + 80, cam[2].look[1] = cam[2].pos[1] + 200, cam[2].look[2] = cam[2].pos[2] - 180;
    cam[2].vfov = 70;
    /* top-down-ish from high above, beyond the land's edge */
    trs_camera_init(&cam[3]);
    cam[3].pos[0] = x0 - 0.2 * size, cam[3].pos[1] = y0 + 0.5 * size, cam[3].pos[2] = 900;
    cam[3].look[0] = x0 + 0.5 * size, cam[3].look[1] = y0 + 0.5 * size, cam[3].look[2] = 230;
    cam[3].vfov = 40;
}

TEST(vis_nearest_triangle_matches_referee)
{
    rng_state = 88172645463325252ull; /* each test its own data, whatever ran before */
    const double x0 = 412345.6, y0 = 3712345.8, size = 600;
    const int W = 96, H = 64;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cam[4];
    int ci, spp, f;
    int pv;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 2);
    s = messy_terrain(ctx, 24, size, x0, y0);
    CHECK(s != NULL);
    cameras(ctx, s, x0, y0, size, cam);
    for (ci = 0; ci < 4; ci++)
        for (spp = 1; spp <= 4; spp += 3)
            for (f = 0; f < 2 + (spp == 1); f++) {
                int bad = 0, differ = 0, cdiff = 0, hits = 0;
                pv = f == 2; /* the preview (one sample per 2 x 2 pixels) */
                check_camera(ctx, s, &cam[ci], W, H, spp, f & 1, pv, &bad, &differ, &cdiff, &hits);
                CHECK_MSG(bad == 0, "camera %d spp %d filter %d: %d pixels off the referee", ci, spp, f, bad);
                /* the two paths pick the same triangle but on edges, and
                 * then shade it alike */
                CHECK_MSG(differ <= W * H / 200, "camera %d spp %d: %d pixel triangles differ", ci, spp, differ);
                CHECK_MSG(cdiff <= W * H / 100, "camera %d spp %d: %d pixel colours differ", ci, spp, cdiff);
                CHECK_MSG(hits > W * H / 4, "camera %d sees the land (%d hits)", ci, hits);
            }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* Out of memory inside the visibility pass (its plan, bins or band
 * buffers) is no reason to fail the render: the BVH path needs none of that
 * memory, so the frame is rendered through it (before, the render failed
 * with TRS_ERR_NOMEM where main's BVH-only renderer had finished).  Every
 * allocation of a warm frame fails once in turn: the render either succeeds
 * with the pass's image or the BVH's, or reports out of memory; and some of
 * those failures come back as the BVH's image. */
TEST(vis_out_of_memory_renders_through_the_bvh)
{
    rng_state = 88172645463325252ull;
    const double x0 = 412345.6, y0 = 3712345.8, size = 600;
    const int W = 96, H = 64;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cam[4];
    trs_render_opts o;
    trs_render_buffers b;
    uint8_t *ref_vis = malloc(4 * (size_t)W * H), *ref_bvh = malloc(4 * (size_t)W * H);
    long n, count;
    int oks = 0, bvh_image = 0, r;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1); /* the failure counter is per thread */
    s = messy_terrain(ctx, 24, size, x0, y0);
    CHECK(s != NULL && ref_vis && ref_bvh);
    cameras(ctx, s, x0, y0, size, cam);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 4;
    memset(&b, 0, sizeof b);
    b.rgba = malloc(4 * (size_t)W * H);
    rc_vis_mode = 1;
    CHECK(trs_scene_render(ctx, s, &cam[1], &o, &b, NULL, NULL, NULL) == TRS_OK);
    memcpy(ref_bvh, b.rgba, 4 * (size_t)W * H);
    rc_vis_mode = 2;
    CHECK(trs_scene_render(ctx, s, &cam[1], &o, &b, NULL, NULL, NULL) == TRS_OK);
    memcpy(ref_vis, b.rgba, 4 * (size_t)W * H);
    trs_debug_fail_alloc_after(-1);
    CHECK(trs_scene_render(ctx, s, &cam[1], &o, &b, NULL, NULL, NULL) == TRS_OK);
    count = trs_debug_fail_alloc_after(-1);
    CHECK(count > 2);
    for (n = 0; n < count; n++) {
        memset(b.rgba, 0, 4 * (size_t)W * H);
        trs_debug_fail_alloc_after(n);
        r = trs_scene_render(ctx, s, &cam[1], &o, &b, NULL, NULL, NULL);
        trs_debug_fail_alloc_after(-1);
        CHECK_MSG(r == TRS_OK || r == TRS_ERR_NOMEM, "allocation %ld: %d %s", n, r, trs_ctx_errmsg(ctx));
        if (r != TRS_OK)
            continue;
        oks++;
        CHECK_MSG(!memcmp(b.rgba, ref_vis, 4 * (size_t)W * H) || !memcmp(b.rgba, ref_bvh, 4 * (size_t)W * H),
                  "allocation %ld: the image is neither path's", n);
        bvh_image += !memcmp(b.rgba, ref_bvh, 4 * (size_t)W * H);
    }
    CHECK_MSG(oks > 0 && bvh_image > 0, "%d of %ld failed allocations rendered (%d the BVH's image)", oks, count,
              bvh_image);
    rc_vis_mode = 0;
    free(b.rgba);
    free(ref_vis);
    free(ref_bvh);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(vis_crossing_triangles_fall_back)
{
    /* two triangles of a 1 km square at UTM coordinates, a camera 5 m over
     * its middle looking 40 degrees down with a 70 degree field: both
     * triangles cross the camera plane and fill the view, so their cells go
     * to the BVH (and the image is the referee's); a camera exactly on a
     * corner of the land puts the whole frame there */
    const double x0 = 412000, y0 = 3712000;
    const double xyz[12] = {x0 - 500, y0 - 500, 200, x0 + 500, y0 - 500, 210,
                            x0 + 500, y0 + 500, 215, x0 - 500, y0 + 500, 205};
    const int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    const int W = 96, H = 64;
    const float off[4] = {0.5f, 0, 0, 0};
    trs_ctx *ctx = NULL;
    trs_scene *s = NULL;
    trs_camera cam, on_vertex;
    trs_render_opts o;
    trs_render_buffers b;
    cam_frame cf;
    vis_plan *v = NULL;
    size_t i, nfb = 0;
    int bad = 0, differ = 0, cdiff = 0, hits = 0;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    CHECK(trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, NULL, &s) == TRS_OK);
    trs_camera_init(&cam);
    cam.pos[0] = x0 + 3, cam.pos[1] = y0 - 7, cam.pos[2] = 207.5 + 5;
    cam.look[0] = cam.pos[0] + 80, cam.look[1] = cam.pos[1] + 200, cam.look[2] = cam.pos[2] - 180;
    cam.vfov = 70;
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 1;
    memset(&b, 0, sizeof b);
    b.rgba = malloc(4 * (size_t)W * H);
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
    CHECK(cam_setup(ctx, &cam, s->origin, W, H, s->rcache->hi[2], &cf) == TRS_OK);
    CHECK(vis_plan_build(ctx, s->rcache, s->tin->tri, &cf, W, H, 1, 1, off, 8, 2, NULL, &v) == TRS_OK);
    CHECK(v != NULL);
    if (v) {
        for (i = 0; i < (size_t)v->ncx * (size_t)v->ncy; i++)
            nfb += v->fallback[i];
        CHECK(nfb == (size_t)v->ncx * (size_t)v->ncy); /* the land fills the view */
        vis_plan_destroy(v);
    }
    check_camera(ctx, s, &cam, W, H, 1, 1, 0, &bad, &differ, &cdiff, &hits);
    CHECK_EQ_INT(bad, 0);
    CHECK_EQ_INT(differ, 0);
    CHECK_EQ_INT(hits, W * H);
    v = NULL;
    on_vertex = cam;
    for (i = 0; i < 3; i++)
        on_vertex.pos[i] = s->origin[i] + s->rcache->vtx[3 * 2 + i];
    on_vertex.look[0] = x0, on_vertex.look[1] = y0, on_vertex.look[2] = 150;
    CHECK(cam_setup(ctx, &on_vertex, s->origin, W, H, s->rcache->hi[2], &cf) == TRS_OK);
    CHECK(vis_plan_build(ctx, s->rcache, s->tin->tri, &cf, W, H, 1, 1, off, 8, 2, NULL, &v) == TRS_OK);
    CHECK(v == NULL);
    vis_plan_destroy(v);
    free(b.rgba);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(vis_tri_hit_is_the_blocks_test)
{
    rng_state = 88172645463325252ull; /* each test its own data, whatever ran before */
    /* bvh_tri_hit against bvh_tri_intersect (the block test the
     * traversals run) on random rays, exact-ray error fields and not, rays
     * aimed at corners and edges (where the double decision runs): the same
     * answer and the same bits */
    int it, same = 0, hitn = 0, n = 20000;
    for (it = 0; it < n; it++) {
        float v[3][3], of[3], df[3];
        double o[3], d[3], aim[3], l = 0;
        bvh_ray r;
        bvh_hit h1, h2;
        int k, c, r1, r2, kind = it % 4;
        for (c = 0; c < 3; c++)
            for (k = 0; k < 3; k++)
                v[c][k] = (float)(500 * (urand() - 0.5) + (k == 2 ? 0 : 1000 * (c == 1) + 300 * (urand() - 0.5)));
        double w1 = urand(), w2 = urand() * (1 - w1);
        for (k = 0; k < 3; k++) {
            if (kind == 1) /* a corner */
                aim[k] = v[0][k];
            else if (kind == 2) /* an edge */
                aim[k] = v[0][k] + w1 * ((double)v[1][k] - v[0][k]);
            else
                aim[k] = v[0][k] + w1 * ((double)v[1][k] - v[0][k]) + w2 * ((double)v[2][k] - v[0][k]);
            o[k] = 4000 * (urand() - 0.5) + (k == 2 ? 2000 : 0);
        }
        if (kind == 2)
            for (k = 0; k < 3; k++)
                aim[k] = v[0][k] + 0.37 * ((double)v[1][k] - v[0][k]);
        for (k = 0; k < 3; k++)
            l += (aim[k] - o[k]) * (aim[k] - o[k]);
        l = sqrt(l);
        for (k = 0; k < 3; k++) {
            d[k] = (aim[k] - o[k]) / l;
            of[k] = (float)o[k];
            df[k] = (float)d[k];
        }
        bvh_ray_setup(&r, of, df);
        if (it % 3)
            bvh_ray_exact(&r, o, d);
        r1 = bvh_tri_hit(&r, v[0], v[1], v[2], 7, &h1);
        r2 = bvh_tri_intersect(&r, v[0], v[1], v[2], 0.0f, INFINITY, &h2);
        if (r2)
            h2.tri = 7;
        hitn += r2;
        same += r1 == r2 && (!r1 || (!memcmp(&h1.t, &h2.t, 4) && !memcmp(&h1.b1, &h2.b1, 4) &&
                                     !memcmp(&h1.b2, &h2.b2, 4) && h1.tri == h2.tri));
    }
    CHECK_EQ_INT(same, n);
    CHECK(hitn > n / 2);
}

TEST(vis_tri_hit4_is_tri_hit_lane_by_lane)
{
    rng_state = 88172645463325252ull; /* each test its own data, whatever ran before */
    /* four rays of one origin at four triangles (corners, edges, inside,
     * misses), lanes left out, rays of another shear mixed in: each lane
     * the bits bvh_tri_hit gives */
    float vtx[12 * 3];
    int32_t tris[4 * 3];
    int it, k, l, same = 0, lanes = 0, hits = 0;
    for (it = 0; it < 5000; it++) {
        double o[3], d[3];
        float of[3], df[3];
        bvh_ray r[4];
        bvh_hit h4[4], h1;
        int32_t id[4];
        int took;
        for (k = 0; k < 36; k++)
            vtx[k] = (float)(400 * (urand() - 0.5) + (k % 3 == 2 ? 0 : 3000));
        for (k = 0; k < 12; k++)
            tris[k] = (int32_t)((k / 3) * 3 + (k % 3 == 0 ? 0 : k % 3 == 1 ? 2 : 1));
        for (k = 0; k < 3; k++) {
            o[k] = 3000 + 2000 * (urand() - 0.5) + (k == 2 ? 1500 : 0) + 0.3 * urand();
            of[k] = (float)o[k];
        }
        for (l = 0; l < 4; l++) {
            const float *a = vtx + 3 * tris[3 * l], *b = vtx + 3 * tris[3 * l + 1], *c = vtx + 3 * tris[3 * l + 2];
            double w1 = urand(), w2 = urand() * (1 - w1), aim[3], len = 0;
            int kind = (it + l) % 5;
            if (kind == 1)
                w1 = 0, w2 = 0; /* a corner */
            else if (kind == 2)
                w2 = 0; /* an edge */
            else if (kind == 3)
                w1 = 1.2, w2 = 0.3; /* outside */
            for (k = 0; k < 3; k++) {
                aim[k] = a[k] + w1 * ((double)b[k] - a[k]) + w2 * ((double)c[k] - a[k]);
                if (kind == 4 && k == 0)
                    aim[k] += 5000; /* another shear (or a miss) */
                len += (aim[k] - o[k]) * (aim[k] - o[k]);
            }
            for (k = 0; k < 3; k++) {
                d[k] = (aim[k] - o[k]) / sqrt(len);
                df[k] = (float)d[k];
            }
            bvh_ray_setup(&r[l], of, df);
            bvh_ray_exact(&r[l], o, d);
            id[l] = urand() < 0.15 ? -1 : l;
        }
        took = bvh_tri_hit4(r, vtx, tris, id, h4);
        for (l = 0; l < 4; l++) {
            int t1;
            if (id[l] < 0) {
                same += !(took >> l & 1) && h4[l].tri == -1;
                lanes++;
                continue;
            }
            t1 = bvh_tri_hit(&r[l], vtx + 3 * tris[3 * l], vtx + 3 * tris[3 * l + 1], vtx + 3 * tris[3 * l + 2], l, &h1);
            hits += t1;
            lanes++;
            same += t1 == (took >> l & 1) && (!t1 || (!memcmp(&h1.t, &h4[l].t, 4) && !memcmp(&h1.b1, &h4[l].b1, 4) &&
                                                     !memcmp(&h1.b2, &h4[l].b2, 4) && h1.tri == h4[l].tri));
        }
    }
    CHECK_EQ_INT(same, lanes);
    CHECK_MSG(hits > lanes / 5, "%d hits of %d lanes", hits, lanes);
}

/* The plan's band lists against an independent binning: every vertex
 * projected here, every triangle's sample box found by a linear scan of
 * the sample positions, listed in ascending order in each band of
 * VIS_CELL grid rows its box touches; the same lists on 1, 2 and 3
 * threads (the plan bins chunks of triangles in parallel). */
TEST(vis_plan_bands_match_independent_binning)
{
    rng_state = 0x9e3779b97f4a7c15ull;
    const double x0 = 433210.4, y0 = 3698765.2, size = 900;
    const int W = 192, H = 128;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cam[4];
    int ci, n, th;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    s = messy_terrain(ctx, 80, size, x0, y0); /* 12,800 triangles: several chunks */
    CHECK(s != NULL);
    cameras(ctx, s, x0, y0, size, cam);
    {
        /* render once so that the render cache exists */
        trs_render_opts o;
        trs_render_buffers b;
        trs_render_opts_init(&o);
        o.width = W, o.height = H, o.spp = 1;
        memset(&b, 0, sizeof b);
        b.rgba = malloc(4 * (size_t)W * H);
        CHECK(trs_scene_render(ctx, s, &cam[0], &o, &b, NULL, NULL, NULL) == TRS_OK);
        free(b.rgba);
    }
    for (ci = 0; ci < 4; ci++)
        for (n = 1; n <= 2; n++) {
            const float off1[4] = {0.5f, 0, 0, 0}, off2[4] = {0.25f, 0.75f, 0, 0};
            const struct render_cache *rc = s->rcache;
            const size_t nt = rc->nt, nv = rc->nv;
            const int brow = VIS_CELL * n;
            cam_frame cf;
            double *X = malloc(nv * sizeof *X), *Y = malloc(nv * sizeof *Y), *Wd = malloc(nv * sizeof *Wd);
            size_t v, t, total = 0, nbad = 0, ncross = 0;
            int nband = 0;
            size_t *start = NULL;
            int32_t *list = NULL, *box = malloc(nt * 4 * sizeof *box);
            vis_plan *pl = NULL;
            CHECK(cam_setup(ctx, &cam[ci], s->origin, W, H, rc->hi[2], &cf) == TRS_OK);
            /* the reference: projection and boxes */
            CHECK(vis_plan_build(ctx, rc, s->tin->tri, &cf, W, H, 1, n, n == 1 ? off1 : off2, n == 1 ? 8 : 4, 1,
                                 NULL, &pl) == TRS_OK);
            if (!pl) {
                free(X), free(Y), free(Wd), free(box);
                continue; /* a frame the pass does not take */
            }
            nband = pl->nband;
            for (v = 0; v < nv; v++) {
                const float *q = rc->vtx + 3 * v;
                double a = (double)q[0] - cf.pos[0], b = (double)q[1] - cf.pos[1], d = (double)q[2] - cf.pos[2];
                double x = a * cf.r[0] + b * cf.r[1] + d * cf.r[2];
                double y = a * cf.u[0] + b * cf.u[1] + d * cf.u[2];
                double z = a * cf.f[0] + b * cf.f[1] + d * cf.f[2];
                Wd[v] = z > 1e-6 ? 1.0 / z : -1.0;
                X[v] = Wd[v] > 0 ? (x * Wd[v] + cf.tx) * (cf.W / (2.0 * cf.tx)) : 0;
                Y[v] = Wd[v] > 0 ? (cf.ty - y * Wd[v]) * (cf.H / (2.0 * cf.ty)) : 0;
            }
            for (t = 0; t < nt; t++) {
                const int32_t *tv = s->tin->tri + 3 * t;
                double lx = INFINITY, hx = -INFINITY, ly = INFINITY, hy = -INFINITY;
                int k, c;
                int32_t *bx = box + 4 * t;
                bx[0] = 0, bx[1] = -1, bx[2] = 0, bx[3] = -1;
                if (!(Wd[tv[0]] > 0 && Wd[tv[1]] > 0 && Wd[tv[2]] > 0)) {
                    ncross++;
                    continue;
                }
                for (k = 0; k < 3; k++) {
                    lx = fmin(lx, X[tv[k]]), hx = fmax(hx, X[tv[k]]);
                    ly = fmin(ly, Y[tv[k]]), hy = fmax(hy, Y[tv[k]]);
                }
                for (c = 0; c < pl->ncol && pl->xs[c] < lx; c++)
                    ;
                bx[0] = c;
                for (c = pl->ncol - 1; c >= 0 && pl->xs[c] > hx; c--)
                    ;
                bx[1] = c;
                for (c = 0; c < pl->nrow && pl->ys[c] < ly; c++)
                    ;
                bx[2] = c;
                for (c = pl->nrow - 1; c >= 0 && pl->ys[c] > hy; c--)
                    ;
                bx[3] = c;
                if (bx[0] > bx[1] || bx[2] > bx[3])
                    bx[0] = 0, bx[1] = -1;
            }
            start = calloc((size_t)nband + 1, sizeof *start);
            for (t = 0; t < nt; t++)
                if (box[4 * t] <= box[4 * t + 1])
                    total += (size_t)(box[4 * t + 3] / brow - box[4 * t + 2] / brow + 1);
            list = malloc((total ? total : 1) * sizeof *list);
            total = 0;
            for (v = 0; v < (size_t)nband; v++) {
                start[v] = total;
                for (t = 0; t < nt; t++)
                    if (box[4 * t] <= box[4 * t + 1] && box[4 * t + 2] / brow <= (int)v && box[4 * t + 3] / brow >= (int)v)
                        list[total++] = (int32_t)t;
            }
            start[nband] = total;
            vis_plan_destroy(pl);
            CHECK_MSG(total > 0, "camera %d: %zu band entries", ci, total);
            for (th = 1; th <= 3; th++) {
                pl = NULL;
                CHECK(vis_plan_build(ctx, rc, s->tin->tri, &cf, W, H, 1, n, n == 1 ? off1 : off2, n == 1 ? 8 : 4, th,
                                     NULL, &pl) == TRS_OK);
                CHECK(pl != NULL);
                if (!pl)
                    continue;
                nbad = 0;
                CHECK_EQ_INT(pl->nband, nband);
                for (v = 0; v <= (size_t)nband && pl->nband == nband; v++)
                    nbad += pl->band_start[v] != start[v];
                for (v = 0; nbad == 0 && v < total; v++) {
                    const int32_t t2 = list[v], *bx = box + 4 * t2;
                    nbad += pl->band_tris[v] != t2;
                    nbad += pl->band_box[2 * v] != (bx[0] | (int64_t)bx[1] << 32);
                    nbad += pl->band_box[2 * v + 1] != (bx[2] | (int64_t)bx[3] << 32);
                }
                CHECK_MSG(nbad == 0, "camera %d, %d spp per axis, %d threads: %zu band entries differ (%zu crossing)",
                          ci, n, th, nbad, ncross);
                vis_plan_destroy(pl);
            }
            free(X), free(Y), free(Wd), free(box), free(start), free(list);
        }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* The messy terrain of messy_terrain (n x n cells) with extra triangles
 * after it: exact copies of some triangles (the same corners in the same
 * order: the same plane, a depth tie the lower index must win), copies
 * raised 0.4 m (they hide the original from above, wherever they are in
 * the order) and copies lowered 0.4 m (hidden). */
static trs_scene *terrain_with_copies(trs_ctx *ctx, int n, double size, double x0, double y0, size_t *ncopy)
{
    trs_scene *base = messy_terrain(ctx, n, size, x0, y0), *s = NULL;
    const tin_mesh *tin;
    size_t nv, nt, t, extra = 0, k;
    double *xyz;
    int32_t *tri;
    if (!base)
        return NULL;
    tin = base->tin;
    nv = tin->nv, nt = tin->nt;
    xyz = malloc((nv + 3 * nt) * 3 * sizeof *xyz);
    tri = malloc(2 * nt * 3 * sizeof *tri);
    for (k = 0; k < nv; k++) {
        xyz[3 * k] = tin->xyz[3 * k] + base->origin[0];
        xyz[3 * k + 1] = tin->xyz[3 * k + 1] + base->origin[1];
        xyz[3 * k + 2] = tin->xyz[3 * k + 2] + base->origin[2];
    }
    memcpy(tri, tin->tri, nt * 3 * sizeof *tri);
    for (t = 0; t < nt; t++) {
        double u = urand();
        int32_t *o = tri + 3 * (nt + extra);
        if (u < 0.06) {
            memcpy(o, tin->tri + 3 * t, 3 * sizeof *o); /* an exact tie */
            extra++;
        } else if (u < 0.12) {
            double dz = u < 0.09 ? 0.4 : -0.4;
            for (k = 0; k < 3; k++) {
                size_t q = (size_t)tin->tri[3 * t + k];
                xyz[3 * nv] = xyz[3 * q], xyz[3 * nv + 1] = xyz[3 * q + 1], xyz[3 * nv + 2] = xyz[3 * q + 2] + dz;
                o[k] = (int32_t)nv++;
            }
            extra++;
        }
    }
    trs_scene_destroy(base);
    trs_scene_create_from_mesh(ctx, nv, xyz, nt + extra, tri, NULL, &s);
    *ncopy = extra;
    free(xyz);
    free(tri);
    return s;
}

/* Every sample of every band against a brute-force referee over all the
 * triangles in front of the camera (no plan, boxes, bands, spans or
 * order): the triangles whose edge functions (from the lower vertex index,
 * as the pass defines them) are all >= 0 at the sample, the nearest by 1 /
 * depth on the triangle's plane, ties to the lower index.  Cameras from
 * above, oblique, under the camera plane and a horizon view across the
 * bumps (hidden land); 1 to 4 samples per axis with the box and the tent
 * offsets (the tent's 4 x 4 puts two samples on one position), grid scale
 * 1 and 2 (the preview).  The pass's own sample positions are checked
 * too.  (A span search that trusted a guess outside the box dropped
 * samples at 4 spp with the tent filter: the first cut of the row spans.) */
TEST(vis_band_samples_match_brute_force)
{
    rng_state = 0x243f6a8885a308d3ull;
    const double x0 = 412345.6, y0 = 3712345.8, size = 600;
    const int W = 96, H = 64;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cam[5];
    size_t ncopy = 0, checked = 0, ties = 0, hidden = 0;
    int ci, n, tent, scale;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    s = terrain_with_copies(ctx, 24, size, x0, y0, &ncopy);
    CHECK(s != NULL && ncopy > 50);
    if (!s)
        return;
    cameras(ctx, s, x0, y0, size, cam);
    /* a horizon view: 3 m over the lowest edge, looking up the slope */
    trs_camera_init(&cam[4]);
    cam[4].pos[0] = x0 + 0.02 * size, cam[4].pos[1] = y0 + 0.3 * size, cam[4].pos[2] = 212.0 + 3.0 + 3.0;
    cam[4].look[0] = x0 + 0.9 * size, cam[4].look[1] = y0 + 0.6 * size, cam[4].look[2] = 212.0 + 0.9 * size * 0.0437;
    cam[4].vfov = 30;
    {
        trs_render_opts o;
        trs_render_buffers b;
        trs_render_opts_init(&o);
        o.width = W, o.height = H, o.spp = 1;
        memset(&b, 0, sizeof b);
        b.rgba = malloc(4 * (size_t)W * H);
        CHECK(trs_scene_render(ctx, s, &cam[0], &o, &b, NULL, NULL, NULL) == TRS_OK); /* the render cache */
        free(b.rgba);
    }
    for (ci = 0; ci < 5; ci++)
        for (n = 1; n <= 4; n++)
            for (tent = 0; tent < 2; tent++)
                for (scale = 1; scale <= 2; scale++) {
                    const struct render_cache *rc = s->rcache;
                    const size_t nt = rc->nt, nv = rc->nv;
                    const int gw = (W + scale - 1) / scale, gh = (H + scale - 1) / scale, step = n == 1 ? 8 : n == 2 ? 4 : 2;
                    float off[4] = {0, 0, 0, 0};
                    double *X = malloc(nv * sizeof *X), *Y = malloc(nv * sizeof *Y), *Wd = malloc(nv * sizeof *Wd);
                    double *box = malloc(nt * 4 * sizeof *box);
                    cam_frame cf;
                    vis_plan *pl = NULL;
                    vis_band bd;
                    size_t v, t, bad = 0, badpos = 0;
                    int k, band, c, r;
                    for (k = 0; k < n; k++) {
                        /* raycast.c's offsets: the strata centres, warped by the tent */
                        float u = ((float)k + 0.5f) / (float)n;
                        off[k] = tent ? 0.5f + (u < 0.5f ? sqrtf(2.0f * u) - 1.0f : 1.0f - sqrtf(2.0f - 2.0f * u)) : u;
                    }
                    CHECK(cam_setup(ctx, &cam[ci], s->origin, W, H, rc->hi[2], &cf) == TRS_OK);
                    CHECK(vis_plan_build(ctx, rc, s->tin->tri, &cf, gw, gh, scale, n, off, step, 1, NULL, &pl) ==
                          TRS_OK);
                    if (!pl) {
                        CHECK_MSG(ci == 2, "camera %d: no plan", ci); /* only the camera under the plane may go */
                        free(X), free(Y), free(Wd), free(box);
                        continue;
                    }
                    for (c = 0; c < gw * n; c++)
                        badpos += pl->xs[c] != ((double)(c / n) + (double)off[c % n]) * scale;
                    for (r = 0; r < gh * n; r++)
                        badpos += pl->ys[r] != ((double)(r / n) + (double)off[r % n]) * scale;
                    CHECK_MSG(badpos == 0, "camera %d n %d: %zu sample positions", ci, n, badpos);
                    for (v = 0; v < nv; v++) {
                        const float *q = rc->vtx + 3 * v;
                        double a = (double)q[0] - cf.pos[0], b = (double)q[1] - cf.pos[1], d = (double)q[2] - cf.pos[2];
                        double x = a * cf.r[0] + b * cf.r[1] + d * cf.r[2];
                        double y = a * cf.u[0] + b * cf.u[1] + d * cf.u[2];
                        double z = a * cf.f[0] + b * cf.f[1] + d * cf.f[2];
                        Wd[v] = z > 1e-6 ? 1.0 / z : -1.0;
                        X[v] = Wd[v] > 0 ? (x * Wd[v] + cf.tx) * (cf.W / (2.0 * cf.tx)) : 0;
                        Y[v] = Wd[v] > 0 ? (cf.ty - y * Wd[v]) * (cf.H / (2.0 * cf.ty)) : 0;
                    }
                    for (t = 0; t < nt; t++) {
                        const int32_t *tv = s->tin->tri + 3 * t;
                        double *bx = box + 4 * t;
                        bx[0] = bx[2] = INFINITY, bx[1] = bx[3] = -INFINITY;
                        if (!(Wd[tv[0]] > 0 && Wd[tv[1]] > 0 && Wd[tv[2]] > 0))
                            continue; /* crossing the camera plane: the BVH's */
                        for (k = 0; k < 3; k++) {
                            bx[0] = fmin(bx[0], X[tv[k]]), bx[1] = fmax(bx[1], X[tv[k]]);
                            bx[2] = fmin(bx[2], Y[tv[k]]), bx[3] = fmax(bx[3], Y[tv[k]]);
                        }
                    }
                    CHECK(vis_band_alloc(pl, &bd) == TRS_OK);
                    for (band = 0; band < pl->nband; band++) {
                        vis_band_raster(pl, band, &bd);
                        for (r = bd.row0; r < bd.row0 + bd.nrow; r++)
                            for (c = 0; c < pl->ncol; c++) {
                                const double px = pl->xs[c], py = pl->ys[r];
                                double best = -INFINITY;
                                int32_t ref = -1, ours = vis_at(&bd, c, r);
                                int ncover = 0;
                                for (t = 0; t < nt; t++) {
                                    const int32_t *tv = s->tin->tri + 3 * t;
                                    const double *bx = box + 4 * t;
                                    double area, e[3], A, B, C, wv;
                                    const int32_t ia = tv[0], ib = tv[1], ic = tv[2];
                                    if (!(px >= bx[0] && px <= bx[1] && py >= bx[2] && py <= bx[3]))
                                        continue;
                                    area = (X[ib] - X[ia]) * (Y[ic] - Y[ia]) - (Y[ib] - Y[ia]) * (X[ic] - X[ia]);
                                    if (!(area != 0) || !isfinite(area))
                                        continue;
                                    for (k = 0; k < 3; k++) {
                                        int32_t p0 = tv[k], p1 = tv[(k + 1) % 3], lo = p0 < p1 ? p0 : p1,
                                                hi = p0 < p1 ? p1 : p0;
                                        double sg = (p0 < p1) == (area > 0) ? 1.0 : -1.0;
                                        e[k] = sg * ((X[hi] - X[lo]) * (py - Y[lo]) - (Y[hi] - Y[lo]) * (px - X[lo]));
                                    }
                                    if (!(e[0] >= 0 && e[1] >= 0 && e[2] >= 0))
                                        continue;
                                    A = ((Wd[ib] - Wd[ia]) * (Y[ic] - Y[ia]) - (Wd[ic] - Wd[ia]) * (Y[ib] - Y[ia])) *
                                        (1.0 / area);
                                    B = ((Wd[ic] - Wd[ia]) * (X[ib] - X[ia]) - (Wd[ib] - Wd[ia]) * (X[ic] - X[ia])) *
                                        (1.0 / area);
                                    C = Wd[ia] - A * X[ia] - B * Y[ia];
                                    wv = A * px + (B * py + C);
                                    ncover++;
                                    ties += wv == best;
                                    if (wv > best)
                                        best = wv, ref = (int32_t)t;
                                }
                                hidden += ncover > 1;
                                checked++;
                                if (ours != ref) {
                                    if (bad < 3)
                                        fprintf(stderr, "  camera %d n %d tent %d scale %d: sample (%d, %d) ours %d, referee %d\n",
                                                ci, n, tent, scale, c, r, (int)ours, (int)ref);
                                    bad++;
                                }
                            }
                    }
                    CHECK_MSG(bad == 0, "camera %d, %d x %d samples, tent %d, scale %d: %zu samples off the referee", ci, n,
                              n, tent, scale, bad);
                    vis_band_free(&bd);
                    vis_plan_destroy(pl);
                    free(X), free(Y), free(Wd), free(box);
                }
    /* the referee met the cases it is here for */
    CHECK_MSG(ties > 1000 && hidden > 10000, "%zu exact ties, %zu samples with more than one triangle", ties, hidden);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* vis_view_fraction (the renderer's choice between the pass and the BVH)
 * against the exact share: a flat 1001 x 1001 grid of vertices over a
 * 2 km square seen straight down from 500 m with a film of 800 x 450 m on
 * the ground (0.09 of the square), half of it off the land (0.045), from
 * under the land looking down (0) and orthographic (1). */
TEST(vis_view_fraction_is_the_share_in_view)
{
    const int n = 1001;
    struct render_cache rc;
    cam_frame cf;
    float *vtx = malloc((size_t)n * n * 3 * sizeof *vtx);
    int i, j;
    double f;
    CHECK(vtx != NULL);
    if (!vtx)
        return;
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            float *q = vtx + 3 * ((size_t)j * n + i);
            q[0] = (float)(-1000.0 + 2000.0 * i / (n - 1));
            q[1] = (float)(-1000.0 + 2000.0 * j / (n - 1));
            q[2] = 0.0f;
        }
    memset(&rc, 0, sizeof rc);
    rc.nv = (size_t)n * n;
    rc.vtx = vtx;
    memset(&cf, 0, sizeof cf);
    cf.pos[0] = 100, cf.pos[1] = -50, cf.pos[2] = 500;
    cf.f[2] = -1, cf.r[0] = 1, cf.u[1] = 1; /* looking down, x right, y up the film */
    cf.tx = 400.0 / 500.0, cf.ty = 225.0 / 500.0;
    cf.W = 1600, cf.H = 900;
    f = vis_view_fraction(&rc, &cf);
    CHECK_MSG(fabs(f - 0.09) < 0.01, "the film over the land: %.4f of the vertices, 0.09 in view", f);
    cf.pos[0] = 1000; /* half the film off the land's east edge */
    f = vis_view_fraction(&rc, &cf);
    CHECK_MSG(fabs(f - 0.045) < 0.008, "half off the land: %.4f, 0.045 in view", f);
    cf.pos[2] = -500; /* under the land, looking down: all behind the camera */
    f = vis_view_fraction(&rc, &cf);
    CHECK_MSG(f == 0, "behind the camera: %.4f", f);
    cf.ortho = 1;
    CHECK(vis_view_fraction(&rc, &cf) == 1.0);
    free(vtx);
}

/* The plan's first / last sample searches (the boxes of every triangle)
 * against a linear scan of the sample positions: the positions themselves,
 * the doubles next to them, points between, far outside, on 1 to 4 samples
 * per axis, box and tent offsets, grid scale 1, 2 (by formula: positions
 * (g + off) * scale) and 3 (the search over the positions). */
TEST(vis_sample_search_matches_linear_scan)
{
    rng_state = 0x13198a2e03707344ull;
    const double x0 = 412345.6, y0 = 3712345.8, size = 600;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_camera cam[4];
    int n, tent, scale, periodic = 0, searched = 0;
    size_t bad = 0, checked = 0;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, 1);
    s = messy_terrain(ctx, 8, size, x0, y0);
    CHECK(s != NULL);
    if (!s)
        return;
    cameras(ctx, s, x0, y0, size, cam);
    {
        trs_render_opts o;
        trs_render_buffers b;
        trs_render_opts_init(&o);
        o.width = 40, o.height = 24, o.spp = 1;
        memset(&b, 0, sizeof b);
        b.rgba = malloc(4 * 40 * 24);
        CHECK(trs_scene_render(ctx, s, &cam[0], &o, &b, NULL, NULL, NULL) == TRS_OK);
        free(b.rgba);
    }
    for (n = 1; n <= 4; n++)
        for (tent = 0; tent < 2; tent++)
            for (scale = 1; scale <= 3; scale++) {
                const int gw = 37, gh = 23, step = n == 1 ? 8 : n == 2 ? 4 : 2;
                float off[4] = {0, 0, 0, 0};
                cam_frame cf;
                vis_plan *pl = NULL;
                int k, axis;
                for (k = 0; k < n; k++) {
                    float u = ((float)k + 0.5f) / (float)n;
                    off[k] = tent ? 0.5f + (u < 0.5f ? sqrtf(2.0f * u) - 1.0f : 1.0f - sqrtf(2.0f - 2.0f * u)) : u;
                }
                CHECK(cam_setup(ctx, &cam[0], s->origin, gw * scale, gh * scale, s->rcache->hi[2], &cf) == TRS_OK);
                CHECK(vis_plan_build(ctx, s->rcache, s->tin->tri, &cf, gw, gh, scale, n, off, step, 1, NULL, &pl) ==
                      TRS_OK);
                CHECK(pl != NULL);
                if (!pl)
                    continue;
                periodic += pl->periodic;
                searched += !pl->periodic;
                CHECK_MSG(pl->periodic == (scale != 3), "n %d tent %d scale %d: periodic %d", n, tent, scale,
                          pl->periodic);
                for (axis = 0; axis < 2; axis++) {
                    const double *pos = axis ? pl->ys : pl->xs;
                    const int np = axis ? pl->nrow : pl->ncol;
                    int i, q;
                    for (i = -1; i <= 6 * np + 40; i++) {
                        double x;
                        int lt = 0, le = 0;
                        if (i < 0)
                            x = -1e300;
                        else if (i < 6 * np) {
                            const double p = pos[i / 6];
                            const int kind = i % 6;
                            x = kind == 0   ? p
                                : kind == 1 ? nextafter(p, INFINITY)
                                : kind == 2 ? nextafter(p, -INFINITY)
                                : kind == 3 ? p + 0.5 * (i / 6 + 1 < np ? pos[i / 6 + 1] - p : 1.0)
                                : kind == 4 ? p - 1e-9
                                            : p + 1e-9;
                        } else if (i < 6 * np + 30)
                            x = (urand() * 1.2 - 0.1) * np / pl->cn;
                        else
                            x = i % 2 ? 1e300 : -(double)(i - 6 * np) * 1e6;
                        for (q = 0; q < np; q++) {
                            lt += pos[q] < x;
                            le += pos[q] <= x;
                        }
                        checked++;
                        if (vis_first_sample(pl, axis, x) != lt || vis_last_sample(pl, axis, x) != le - 1) {
                            if (bad < 5)
                                fprintf(stderr, "  n %d tent %d scale %d axis %d x %.17g: first %d (scan %d), last %d (%d)\n",
                                        n, tent, scale, axis, x, vis_first_sample(pl, axis, x), lt,
                                        vis_last_sample(pl, axis, x), le - 1);
                            bad++;
                        }
                    }
                }
                vis_plan_destroy(pl);
            }
    CHECK_MSG(bad == 0, "%zu of %zu searches off the scan", bad, checked);
    CHECK(periodic == 16 && searched == 8);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    RUN(vis_sample_search_matches_linear_scan);
    RUN(vis_view_fraction_is_the_share_in_view);
    RUN(vis_band_samples_match_brute_force);
    RUN(vis_plan_bands_match_independent_binning);
    RUN(vis_out_of_memory_renders_through_the_bvh);
    RUN(vis_tri_hit4_is_tri_hit_lane_by_lane);
    RUN(vis_tri_hit_is_the_blocks_test);
    RUN(vis_crossing_triangles_fall_back);
    RUN(vis_nearest_triangle_matches_referee);
    return tcheck_summary("vis");
}
