/* test_render.c - the renderer against analytic ground truth: camera
 * convention on a single triangle, textured checker plane from above and at
 * an angle, watertightness, thread-count independence, parcel ids, box
 * shadow, UTM-scale precision, misuse, cancel and allocation failures.
 * GPL-2.0-or-later. */
#include "tcheck.h"

#include "raycast.h"
#include "scene.h"
#include "shade.h"
#include "texture.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

/* ---- independent camera model (the documented convention) ---------------- */

typedef struct tcam {
    double pos[3], f[3], r[3], u[3], t;
    int W, H;
} tcam;

static void tnorm(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    v[0] /= l, v[1] /= l, v[2] /= l;
}

static void tcross(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static void tcam_make(tcam *c, const trs_camera *cam, int W, int H)
{
    int k;
    for (k = 0; k < 3; k++) {
        c->pos[k] = cam->pos[k];
        c->f[k] = cam->look[k] - cam->pos[k];
    }
    tnorm(c->f);
    tcross(c->f, cam->up, c->r);
    tnorm(c->r);
    tcross(c->r, c->f, c->u);
    c->t = tan(cam->vfov * TRS_PI / 360.0);
    c->W = W;
    c->H = H;
}

static void tcam_dir(const tcam *c, double fx, double fy, double d[3])
{
    double sx = (2 * fx / c->W - 1) * c->t * c->W / c->H, sy = (1 - 2 * fy / c->H) * c->t;
    int k;
    for (k = 0; k < 3; k++)
        d[k] = c->f[k] + sx * c->r[k] + sy * c->u[k];
    tnorm(d);
}

/* Ray / plane z = z0: ground point and t; 0 if no forward hit. */
static int hit_plane(const tcam *c, const double d[3], double z0, double *x, double *y, double *t)
{
    if (!(d[2] < 0) && !(d[2] > 0))
        return 0;
    *t = (z0 - c->pos[2]) / d[2];
    if (*t <= 0)
        return 0;
    *x = c->pos[0] + *t * d[0];
    *y = c->pos[1] + *t * d[1];
    return 1;
}

/* ---- scenes ------------------------------------------------------------------ */

static trs_ctx *mkctx(int threads)
{
    trs_ctx *ctx = NULL;
    trs_ctx_create(&ctx);
    trs_ctx_set_threads(ctx, threads);
    return ctx;
}

/* Height-field terrain: (n+1)^2 vertices over [x0, x0+size] x [y0, y0+size]. */
static trs_scene *terrain(trs_ctx *ctx, int n, double size, double x0, double y0, int with_uv)
{
    size_t nv = (size_t)(n + 1) * (size_t)(n + 1), nt = 2 * (size_t)n * (size_t)n;
    double *xyz = malloc(nv * 3 * sizeof *xyz), *uv = malloc(nv * 2 * sizeof *uv);
    int32_t *tri = malloc(nt * 3 * sizeof *tri);
    trs_scene *s = NULL;
    int i, j;
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            size_t v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            double fx = (double)i / n, fy = (double)j / n;
            xyz[3 * v] = x0 + size * fx;
            xyz[3 * v + 1] = y0 + size * fy;
            xyz[3 * v + 2] = 100 + 0.12 * size * sin(6 * fx) * cos(5 * fy);
            uv[2 * v] = 4 * fx;
            uv[2 * v + 1] = 4 * fy;
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            int32_t *t = tri + 6 * ((size_t)j * (size_t)n + (size_t)i);
            t[0] = a, t[1] = b, t[2] = d;
            t[3] = a, t[4] = d, t[5] = c;
        }
    trs_scene_create_from_mesh(ctx, nv, xyz, nt, tri, with_uv ? uv : NULL, &s);
    free(xyz);
    free(uv);
    free(tri);
    return s;
}

static void bufs_alloc(trs_render_buffers *b, int W, int H)
{
    size_t n = (size_t)W * (size_t)H;
    memset(b, 0, sizeof *b);
    b->rgba = malloc(4 * n);
    b->depth = malloc(n * sizeof(float));
    b->fid = malloc(n * sizeof(int64_t));
    b->tri = malloc(n * sizeof(int32_t));
}

static void bufs_free(trs_render_buffers *b)
{
    free(b->rgba);
    free(b->depth);
    free(b->fid);
    free(b->tri);
}

/* ---- tests ------------------------------------------------------------------- */

TEST(render_single_triangle_camera_convention)
{
    /* triangle in z = 0, oblique camera, non-square image: every pixel-centre
     * ray hits or misses exactly as the documented convention predicts */
    const double xyz[9] = {0, 0, 0, 4, 1, 0, 1, 3, 0};
    const int32_t tri[3] = {0, 1, 2};
    const int W = 96, H = 64;
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    tcam tc;
    int x, y, bad = 0, checked = 0, hits = 0, badt = 0;
    CHECK(trs_scene_create_from_mesh(ctx, 3, xyz, 1, tri, NULL, &s) == TRS_OK);
    trs_camera_init(&cam);
    cam.pos[0] = 1.5, cam.pos[1] = -4, cam.pos[2] = 5;
    cam.look[0] = 1.8, cam.look[1] = 1.2, cam.look[2] = 0;
    cam.vfov = 50;
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 1;
    bufs_alloc(&b, W, H);
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
    tcam_make(&tc, &cam, W, H);
    for (y = 0; y < H; y++)
        for (x = 0; x < W; x++) {
            double d[3], px, py, t, e0, e1, e2, m;
            int inside;
            tcam_dir(&tc, x + 0.5, y + 0.5, d);
            if (!hit_plane(&tc, d, 0, &px, &py, &t))
                continue;
            /* signed distances to the three edges (CCW triangle) */
            e0 = ((4 - 0) * (py - 0) - (1 - 0) * (px - 0)) / sqrt(17.0);
            e1 = ((1 - 4) * (py - 1) - (3 - 1) * (px - 4)) / sqrt(13.0);
            e2 = ((0 - 1) * (py - 3) - (0 - 3) * (px - 1)) / sqrt(10.0);
            m = fmin(e0, fmin(e1, e2));
            if (fabs(m) < 1e-4)
                continue; /* on an edge: either answer is right */
            inside = m > 0;
            checked++;
            if ((b.tri[y * W + x] == 0) != inside)
                bad++;
            if (inside) {
                hits++;
                if (fabs(b.depth[y * W + x] - t) > 1e-5 * t)
                    badt++;
                if (b.fid[y * W + x] != 0)
                    bad++;
                if (b.rgba[4 * (y * W + x) + 3] != 255)
                    bad++;
            } else {
                if (!isinf(b.depth[y * W + x]) || b.fid[y * W + x] != TRS_FID_MISS ||
                    b.rgba[4 * (y * W + x) + 3] != 0)
                    bad++;
            }
        }
    CHECK(checked > W * H / 2);
    CHECK(hits > 300);
    CHECK_EQ_INT(bad, 0);
    CHECK_EQ_INT(badt, 0);
    bufs_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* Checker plane [0,10]^2 at z = 0, uv = (x, y) / 10 (one texture over the
 * square), texture cells x cells; expected colour from the analytic hit. */
static void checker_plane_case(const trs_camera *cam, int W, int H, int *checked, int *bad)
{
    const double xyz[12] = {0, 0, 0, 10, 0, 0, 10, 10, 0, 0, 10, 0};
    const double uv[8] = {0, 0, 1, 0, 1, 1, 0, 1};
    const int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    const int TS = 256, CELLS = 8;
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    trs_render_opts o;
    trs_render_buffers b;
    uint8_t *tex = malloc((size_t)TS * TS * 4);
    int64_t id = 1;
    const char *veg = "checker", *path = "/nonexistent.png";
    tcam tc;
    int x, y, i;
    for (y = 0; y < TS; y++)
        for (x = 0; x < TS; x++) {
            int on = ((x * CELLS / TS) + (y * CELLS / TS)) & 1;
            uint8_t *p = tex + 4 * ((size_t)y * TS + (size_t)x);
            p[0] = on ? 240 : 20;
            p[1] = on ? 30 : 200;
            p[2] = 90;
            p[3] = 255;
        }
    CHECK(trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, uv, &s) == TRS_OK);
    CHECK(trs_scene_set_textures(ctx, s, 1, &id, &veg, &path) == TRS_OK);
    CHECK(trs_scene_set_texture_rgba(ctx, s, 0, TS, TS, tex, TS * 4) == TRS_OK);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 1;
    o.shade = TRS_SHADE_UNLIT;
    bufs_alloc(&b, W, H);
    {
        int r = trs_scene_render(ctx, s, cam, &o, &b, NULL, NULL, NULL);
        CHECK_MSG(r == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    }
    tcam_make(&tc, cam, W, H);
    *checked = *bad = 0;
    for (y = 1; y < H - 1; y++)
        for (x = 1; x < W - 1; x++) {
            double d[3], px, py, t, qx[2], qy[2], foot = 0, u, v, du, dv;
            int k, on;
            const uint8_t *p = b.rgba + 4 * ((size_t)y * W + (size_t)x);
            tcam_dir(&tc, x + 0.5, y + 0.5, d);
            if (!hit_plane(&tc, d, 0, &px, &py, &t) || px < 0.3 || py < 0.3 || px > 9.7 || py > 9.7)
                continue;
            /* footprint: ground distance to the neighbours' hits */
            for (k = 0; k < 2; k++) {
                double dd[3], tt;
                tcam_dir(&tc, x + 0.5 + (k == 0), y + 0.5 + (k == 1), dd);
                if (!hit_plane(&tc, dd, 0, &qx[k], &qy[k], &tt)) {
                    foot = 1e9;
                    break;
                }
                foot = fmax(foot, hypot(qx[k] - px, qy[k] - py));
            }
            /* distance (metres) from the hit to the nearest cell boundary */
            u = px / 10 * CELLS, v = py / 10 * CELLS;
            du = fabs(u - floor(u + 0.5)) * 10 / CELLS;
            dv = fabs(v - floor(v + 0.5)) * 10 / CELLS;
            if (fmin(du, dv) < 1.5 * foot + 0.02)
                continue;
            /* texture rows run top to bottom, v up */
            {
                int tx = (int)floor(px / 10 * TS), ty = (int)floor((1 - py / 10) * TS);
                on = ((tx * CELLS / TS) + (ty * CELLS / TS)) & 1;
            }
            (*checked)++;
            i = on ? 0 : 1;
            if (abs(p[0] - (i ? 20 : 240)) > 3 || abs(p[1] - (i ? 200 : 30)) > 3 || abs(p[2] - 90) > 3)
                (*bad)++;
        }
    bufs_free(&b);
    free(tex);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_checker_plane_from_above)
{
    trs_camera cam;
    int checked, bad;
    trs_camera_init(&cam);
    cam.pos[0] = 5, cam.pos[1] = 5, cam.pos[2] = 14;
    cam.look[0] = 5, cam.look[1] = 5, cam.look[2] = 0;
    cam.up[0] = 0, cam.up[1] = 1, cam.up[2] = 0;
    cam.vfov = 40;
    checker_plane_case(&cam, 128, 128, &checked, &bad);
    CHECK(checked > 4000);
    CHECK_EQ_INT(bad, 0);
}

TEST(render_checker_plane_at_an_angle)
{
    trs_camera cam;
    int checked, bad;
    trs_camera_init(&cam);
    cam.pos[0] = -3, cam.pos[1] = -6, cam.pos[2] = 5;
    cam.look[0] = 5, cam.look[1] = 5, cam.look[2] = 0;
    cam.vfov = 45;
    checker_plane_case(&cam, 320, 240, &checked, &bad);
    CHECK_MSG(checked > 2500, "%d pixels checked", checked);
    CHECK_MSG(bad == 0, "%d of %d pixels off the analytic checker colour", bad, checked);
}

TEST(render_watertight_fan)
{
    /* a fan of 11 thin triangles around a vertex and a ring around it;
     * every ray whose analytic hit lies inside the convex fan hits it */
    enum { NF = 11 };
    double xyz[3 * (NF + 1)];
    int32_t tri[3 * NF];
    const int W = 300, H = 300;
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    tcam tc;
    int i, x, y, miss = 0, inside = 0, pass;
    xyz[0] = 0.123, xyz[1] = -0.071, xyz[2] = 0;
    for (i = 0; i < NF; i++) {
        double a = 2 * TRS_PI * i / NF + 0.1 * sin(3.0 * i);
        xyz[3 * (i + 1)] = 3 * cos(a);
        xyz[3 * (i + 1) + 1] = 3 * sin(a);
        xyz[3 * (i + 1) + 2] = 0;
        tri[3 * i] = 0;
        tri[3 * i + 1] = 1 + i;
        tri[3 * i + 2] = 1 + (i + 1) % NF;
    }
    CHECK(trs_scene_create_from_mesh(ctx, NF + 1, xyz, NF, tri, NULL, &s) == TRS_OK);
    for (pass = 0; pass < 2; pass++) {
        trs_camera_init(&cam);
        cam.pos[0] = pass ? -2.0 : 0.123;
        cam.pos[1] = pass ? -5.0 : -0.071 - 1e-9;
        cam.pos[2] = pass ? 4.0 : 8.0;
        cam.look[0] = 0.123, cam.look[1] = -0.071, cam.look[2] = 0;
        cam.vfov = 30;
        trs_render_opts_init(&o);
        o.width = W, o.height = H, o.spp = 1;
        bufs_alloc(&b, W, H);
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
        tcam_make(&tc, &cam, W, H);
        for (y = 0; y < H; y++)
            for (x = 0; x < W; x++) {
                double d[3], px, py, t, r;
                tcam_dir(&tc, x + 0.5, y + 0.5, d);
                if (!hit_plane(&tc, d, 0, &px, &py, &t))
                    continue;
                r = hypot(px, py);
                if (r > 2.5) /* inside the inscribed circle of the fan (r ~ 2.7+) */
                    continue;
                inside++;
                if (b.tri[y * W + x] < 0)
                    miss++;
            }
        bufs_free(&b);
    }
    CHECK(inside > 20000);
    CHECK_EQ_INT(miss, 0);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_ortho_grid_through_vertices)
{
    /* ortho rays through exact vertices and edges of a flat grid */
    enum { N = 8 };
    double xyz[3 * (N + 1) * (N + 1)];
    int32_t tri[6 * N * N];
    trs_ctx *ctx = mkctx(1);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    double ext[4] = {-0.25, -0.25, N + 0.25, N + 0.25};
    int i, j, miss = 0;
    for (j = 0; j <= N; j++)
        for (i = 0; i <= N; i++) {
            double *p = xyz + 3 * (j * (N + 1) + i);
            p[0] = i, p[1] = j, p[2] = 0;
        }
    for (j = 0; j < N; j++)
        for (i = 0; i < N; i++) {
            int32_t a = j * (N + 1) + i, bb = a + 1, c = a + N + 1, d = c + 1, *t = tri + 6 * (j * N + i);
            t[0] = a, t[1] = bb, t[2] = d, t[3] = a, t[4] = d, t[5] = c;
        }
    CHECK(trs_scene_create_from_mesh(ctx, (N + 1) * (N + 1), xyz, 2 * N * N, tri, NULL, &s) == TRS_OK);
    CHECK(trs_camera_ortho(ctx, s, ext, &cam) == TRS_OK);
    trs_render_opts_init(&o);
    o.width = o.height = 4 * N + 2; /* pixel size 0.25: centres on quarter points */
    o.spp = 1;
    bufs_alloc(&b, o.width, o.height);
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
    for (j = 0; j < o.height; j++)
        for (i = 0; i < o.width; i++) {
            double gx = ext[0] + (i + 0.5) * 0.25, gy = ext[3] - (j + 0.5) * 0.25;
            if (gx < 0 || gy < 0 || gx > N || gy > N)
                continue;
            if (b.tri[j * o.width + i] < 0)
                miss++;
            CHECK_NEAR(b.depth[j * o.width + i], cam.pos[2] - 0.0, 1e-4);
        }
    CHECK_EQ_INT(miss, 0);
    bufs_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

static void render_terrain(int threads, trs_render_buffers *b, int W, int H, int spp, int preview)
{
    trs_ctx *ctx = mkctx(threads);
    trs_scene *s = terrain(ctx, 60, 500, 0, 0, 1);
    trs_camera cam;
    trs_render_opts o;
    trs_camera_default(ctx, s, (double)W / H, &cam);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = spp;
    o.shadows = 1;
    o.outlines = 1;
    o.haze = 0.5;
    o.preview = preview;
    bufs_alloc(b, W, H);
    CHECK(trs_scene_render(ctx, s, &cam, &o, b, NULL, NULL, NULL) == TRS_OK);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_bit_identical_across_threads)
{
    const int W = 173, H = 101;
    trs_render_buffers b1, b2, b7;
    size_t n = (size_t)W * H;
    int pv;
    for (pv = 0; pv < 2; pv++) {
        render_terrain(1, &b1, W, H, 4, pv);
        render_terrain(2, &b2, W, H, 4, pv);
        render_terrain(7, &b7, W, H, 4, pv);
        CHECK(!memcmp(b1.rgba, b2.rgba, 4 * n) && !memcmp(b1.rgba, b7.rgba, 4 * n));
        CHECK(!memcmp(b1.depth, b2.depth, 4 * n) && !memcmp(b1.depth, b7.depth, 4 * n));
        CHECK(!memcmp(b1.tri, b2.tri, 4 * n) && !memcmp(b1.tri, b7.tri, 4 * n));
        CHECK(!memcmp(b1.fid, b2.fid, 8 * n) && !memcmp(b1.fid, b7.fid, 8 * n));
        bufs_free(&b1);
        bufs_free(&b2);
        bufs_free(&b7);
    }
}

typedef struct prepared_job {
    const trs_scene *s;
    const trs_camera *cam;
    const trs_render_opts *o;
    trs_render_buffers b;
    int rc;
} prepared_job;

static void *prepared_thread(void *user)
{
    prepared_job *j = user;
    trs_ctx *ctx = mkctx(1);
    j->rc = trs_scene_render_prepared(ctx, j->s, j->cam, j->o, &j->b, NULL, NULL, NULL);
    trs_ctx_destroy(ctx);
    return NULL;
}

/* A prepared scene renders through the const call from several threads at
 * once, each image bit for bit trs_scene_render's; an unprepared one (or
 * other options than prepared) is refused by name. */
TEST(render_prepared_const_from_threads)
{
    const int W = 120, H = 80;
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = terrain(ctx, 40, 500, 400000, 3600000, 1), *s2 = terrain(ctx, 10, 100, 0, 0, 1);
    trs_camera cam;
    trs_render_opts o, oe;
    trs_render_buffers ref;
    prepared_job jobs[3];
    pthread_t th[3];
    size_t n = (size_t)W * H;
    int i;
    trs_camera_default(ctx, s, (double)W / H, &cam);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 4, o.outlines = 1;
    /* not prepared: refused */
    bufs_alloc(&ref, W, H);
    CHECK_EQ_INT(trs_scene_render_prepared(ctx, s2, &cam, &o, &ref, NULL, NULL, NULL), TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "not prepared") != NULL);
    CHECK_EQ_INT(trs_scene_prepare_render(ctx, s, TRS_MAP_FLATTEN), TRS_OK);
    oe = o;
    oe.exaggeration = 2;
    CHECK_EQ_INT(trs_scene_render_prepared(ctx, s, &cam, &oe, &ref, NULL, NULL, NULL), TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "exaggeration") != NULL);
    for (i = 0; i < 3; i++) {
        jobs[i].s = s;
        jobs[i].cam = &cam;
        jobs[i].o = &o;
        jobs[i].rc = -1;
        bufs_alloc(&jobs[i].b, W, H);
        CHECK(pthread_create(&th[i], NULL, prepared_thread, &jobs[i]) == 0);
    }
    for (i = 0; i < 3; i++)
        pthread_join(th[i], NULL);
    CHECK_EQ_INT(trs_scene_render(ctx, s, &cam, &o, &ref, NULL, NULL, NULL), TRS_OK);
    for (i = 0; i < 3; i++) {
        CHECK_EQ_INT(jobs[i].rc, TRS_OK);
        CHECK(!memcmp(jobs[i].b.rgba, ref.rgba, 4 * n));
        CHECK(!memcmp(jobs[i].b.depth, ref.depth, 4 * n));
        CHECK(!memcmp(jobs[i].b.tri, ref.tri, 4 * n));
        CHECK(!memcmp(jobs[i].b.fid, ref.fid, 8 * n));
        bufs_free(&jobs[i].b);
    }
    /* prepared for other options by trs_scene_prepare_render_opts (the
     * bindings' Scene.render path): then the const render from threads is
     * trs_scene_render's image with those options, and nothing is left to
     * build (neither for a second prepare nor for trs_scene_render) */
    {
        double ms = -1;
        trs_render_stats st;
        CHECK_EQ_INT(trs_scene_prepare_render_opts(ctx, s, NULL, &ms), TRS_ERR_MISUSE);
        CHECK_EQ_INT(trs_scene_prepare_render_opts(ctx, s, &oe, &ms), TRS_OK);
        CHECK(ms > 0); /* the BVH for exaggeration 2 */
        CHECK_EQ_INT(trs_scene_prepare_render_opts(ctx, s, &oe, &ms), TRS_OK);
        CHECK(ms == 0);
        for (i = 0; i < 3; i++) {
            jobs[i].o = &oe;
            jobs[i].rc = -1;
            bufs_alloc(&jobs[i].b, W, H);
            CHECK(pthread_create(&th[i], NULL, prepared_thread, &jobs[i]) == 0);
        }
        for (i = 0; i < 3; i++)
            pthread_join(th[i], NULL);
        CHECK_EQ_INT(trs_scene_render(ctx, s, &cam, &oe, &ref, &st, NULL, NULL), TRS_OK);
        CHECK(st.build_ms == 0);
        for (i = 0; i < 3; i++) {
            CHECK_EQ_INT(jobs[i].rc, TRS_OK);
            CHECK(!memcmp(jobs[i].b.rgba, ref.rgba, 4 * n));
            CHECK(!memcmp(jobs[i].b.depth, ref.depth, 4 * n));
            CHECK(!memcmp(jobs[i].b.tri, ref.tri, 4 * n));
            CHECK(!memcmp(jobs[i].b.fid, ref.fid, 8 * n));
            bufs_free(&jobs[i].b);
        }
    }
    bufs_free(&ref);
    trs_scene_destroy(s);
    trs_scene_destroy(s2);
    trs_ctx_destroy(ctx);
}

/* A pinhole camera's hits are shaded in batches (shade_hits: eight at a
 * time in AVX2, four in SSE); every colour must be bit for bit the one
 * shade_hit gives, in every shading variant, at 1 spp, in preview and with
 * several samples per pixel, with the corners' normals beside the shading
 * records or through the vertex normals. */
TEST(render_batched_shading_matches_scalar)
{
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = terrain(ctx, 40, 400, 400000, 3600000, 1);
    tin_mesh *m = s->tin;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b1, b2;
    const int W = 150, H = 97;
    size_t i, n = (size_t)W * H;
    int v, differ = 0, hit = 0;
    uint64_t sums[40];
    m->nparcels = 2;
    trs_mfree(m->parcel_tri_start);
    m->parcel_tri_start = trs_calloc(3, sizeof(size_t));
    for (i = 0; i < m->nt; i++)
        m->tri_parcel[i] = (int32_t)((i / 5) % 3) - 1; /* outside (ground texture), 0, 1 */
    trs_mfree(s->tri_fid);
    s->tri_fid = NULL;
    {
        double t[3] = {400200, 3600200, 120};
        trs_camera_orbit(ctx, s, t, 30, 70, 350, 45, &cam);
    }
    /* both texture paths of shade_hit4 (tex_sample4: SSE, AVX2 where the
     * CPU has it) against shade_hit's one-at-a-time lookups */
    for (v = 0; v < 80; v++) {
        const int prev = tex_simd_force(v % 40 < 20 ? TEX_SIMD_SSE : TEX_SIMD_AVX2);
        /* smooth normals from the corners' normals beside the shading
         * records, then from the vertex normals through the corners */
        rc_cnorm_mode = v < 40 ? 0 : 1;
        trs_render_opts_init(&o);
        o.width = W, o.height = H;
        o.spp = v % 20 / 4 == 3 ? 4 : v % 20 / 4 == 4 ? 9 : 1;
        o.smooth_normals = v & 1;
        if (v & 2) {
            o.shadows = 1;
            o.outlines = 1;
            o.haze = 2;
        }
        o.shade = v % 20 / 4 == 0 ? TRS_SHADE_TEXTURE : v % 20 / 4 == 1 ? TRS_SHADE_UNLIT : TRS_SHADE_TEXTURE;
        o.preview = v % 20 / 4 == 2;
        bufs_alloc(&b1, W, H);
        bufs_alloc(&b2, W, H);
        rc_debug_scalar_shading = 0;
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b1, NULL, NULL, NULL) == TRS_OK);
        rc_debug_scalar_shading = 1;
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b2, NULL, NULL, NULL) == TRS_OK);
        rc_debug_scalar_shading = 0;
        if (memcmp(b1.rgba, b2.rgba, 4 * n))
            differ++;
        {
            /* and the same image from either source of the normals */
            uint64_t h = 1469598103934665603u;
            for (i = 0; i < 4 * n; i++)
                h = (h ^ b1.rgba[i]) * 1099511628211u;
            if (v < 40)
                sums[v] = h;
            else if (sums[v - 40] != h)
                differ++;
        }
        for (i = 0; i < n; i++)
            hit += b1.tri[i] >= 0;
        bufs_free(&b1);
        bufs_free(&b2);
        tex_simd_force(prev);
    }
    rc_cnorm_mode = 0;
    CHECK_EQ_INT(differ, 0);
    CHECK(hit > (int)(n * 80 / 2)); /* the camera sees mostly terrain */
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* With shadows on, a 1-spp pinhole render casts exactly one shadow ray per
 * pixel whose hit faces the sun (every hit of a level plane under a sun
 * 45 degrees up): the count is the number of pixels that hit, whatever
 * the batches the hits are shaded in (a short last batch pads its lanes;
 * padding lanes cast none).  Frames where the plane's edge cuts groups
 * into odd job counts, at UTM-scale coordinates. */
TEST(render_shadow_rays_one_per_sunlit_hit)
{
    static const double xyz[] = {400000, 3600000, 50, 400400, 3600000, 50, 400400, 3600400, 50, 400000, 3600400, 50};
    static const int32_t tri[] = {0, 1, 2, 0, 2, 3};
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    int v, simd;
    CHECK(trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, NULL, &s) == TRS_OK);
    for (simd = 0; simd < 2; simd++)
        for (v = 0; v < 4; v++) {
            const int prev = tex_simd_force(simd ? TEX_SIMD_AVX2 : TEX_SIMD_SSE);
            const int W = 97 + 30 * v, H = 61 + 17 * v;
            double t[3] = {400000 + 37.0 * v, 3600000 + 23.0 * v, 50};
            trs_camera cam;
            trs_render_opts o;
            trs_render_buffers b;
            trs_render_stats st;
            uint64_t nhit = 0;
            size_t i;
            trs_camera_orbit(ctx, s, t, 30 + 40 * v, 50 + 5 * v, 300, 45, &cam);
            trs_render_opts_init(&o);
            o.width = W, o.height = H;
            o.spp = 1;
            o.shadows = 1;
            o.smooth_normals = v & 1;
            o.sun_azimuth = 120;
            o.sun_altitude = 45;
            bufs_alloc(&b, W, H);
            CHECK(trs_scene_render(ctx, s, &cam, &o, &b, &st, NULL, NULL) == TRS_OK);
            for (i = 0; i < (size_t)W * H; i++)
                nhit += b.tri[i] >= 0;
            CHECK(nhit > (uint64_t)W * H / 8 && nhit < (uint64_t)W * H); /* the plane's edge is in the frame */
            CHECK_MSG(st.shadow_rays == nhit, "%llu shadow rays for %llu sunlit hits (simd %d, view %d)",
                      (unsigned long long)st.shadow_rays, (unsigned long long)nhit, simd, v);
            bufs_free(&b);
            tex_simd_force(prev);
        }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_fid_is_tin_tag)
{
    /* tag the terrain's triangles with three parcels and outside land */
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = terrain(ctx, 30, 300, 0, 0, 0);
    tin_mesh *m = s->tin;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    const int W = 120, H = 90;
    size_t i, seen[4] = {0, 0, 0, 0};
    int bad = 0, pass;
    trs_mfree(s->fid);
    s->fid = trs_calloc(3, sizeof *s->fid);
    s->fid[0] = 101, s->fid[1] = 202, s->fid[2] = 9000000000LL;
    s->nparcels = 3;
    m->nparcels = 3;
    trs_mfree(m->parcel_tri_start);
    m->parcel_tri_start = trs_calloc(4, sizeof(size_t));
    for (i = 0; i < m->nt; i++) {
        int32_t p = (int32_t)((i / 7) % 4) - 1; /* -1 = outside */
        m->tri_parcel[i] = p;
        s->tri_fid[i] = p < 0 ? TRS_FID_OUTSIDE : s->fid[p];
    }
    trs_camera_default(ctx, s, (double)W / H, &cam);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 4, o.outlines = 1;
    for (pass = 0; pass < 2; pass++) {
        if (pass == 1) { /* the same through the parcel table when tri_fid is absent */
            trs_mfree(s->tri_fid);
            s->tri_fid = NULL;
        }
        bufs_alloc(&b, W, H);
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
        for (i = 0; i < (size_t)W * H; i++) {
            int32_t t = b.tri[i];
            int64_t want = t < 0 ? TRS_FID_MISS : m->tri_parcel[t] < 0 ? TRS_FID_OUTSIDE : s->fid[m->tri_parcel[t]];
            if (b.fid[i] != want)
                bad++;
            if (t >= 0)
                seen[m->tri_parcel[t] + 1]++;
        }
        bufs_free(&b);
    }
    CHECK_EQ_INT(bad, 0);
    CHECK(seen[0] && seen[1] && seen[2] && seen[3]);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_box_shadow_where_geometry_says)
{
    /* ground 20 x 20 at z = 0 and a 2 x 2 x 2 box at [9, 11]^2; sun from the
     * east (azimuth 90) at 45 degrees: the shadow covers x in [7, 9],
     * y in [9, 11] on the ground */
    static const double xyz[] = {0, 0, 0, 20, 0, 0, 20, 20, 0, 0, 20, 0,
                                 9, 9, 0, 11, 9, 0, 11, 11, 0, 9, 11, 0,
                                 9, 9, 2, 11, 9, 2, 11, 11, 2, 9, 11, 2};
    static const int32_t tri[] = {0, 1, 2, 0, 2, 3,                         /* ground */
                                  8, 9, 10, 8, 10, 11,                      /* top */
                                  4, 5, 9, 4, 9, 8, 5, 6, 10, 5, 10, 9,     /* south, east */
                                  6, 7, 11, 6, 11, 10, 7, 4, 8, 7, 8, 11};  /* north, west */
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    double ext[4] = {0, 0, 20, 20};
    int i, j, nin = 0, nout = 0, bad = 0, pass;
    uint8_t dark = 0, lit = 0;
    CHECK(trs_scene_create_from_mesh(ctx, 12, xyz, 12, tri, NULL, &s) == TRS_OK);
    CHECK(trs_camera_ortho(ctx, s, ext, &cam) == TRS_OK);
    trs_render_opts_init(&o);
    o.width = o.height = 200;
    o.spp = 1;
    o.shadows = 1;
    o.smooth_normals = 0;
    o.sun_azimuth = 90;
    o.sun_altitude = 45;
    o.composite_sky = 1;
    for (pass = 0; pass < 2; pass++) {
        o.spp = pass ? 4 : 1; /* 4 spp: shaded once per pixel, shadow rays per sample */
        bufs_alloc(&b, o.width, o.height);
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
        /* expected levels: grey * ambient, grey * (ambient + (1 - ambient) sin 45) */
        dark = (uint8_t)(0.72 * 0.35 * 255 + 0.5);
        lit = (uint8_t)(0.72 * (0.35 + 0.65 * sin(TRS_PI / 4)) * 255 + 0.5);
        for (j = 0; j < o.height; j++)
            for (i = 0; i < o.width; i++) {
                double gx = (i + 0.5) * 0.1, gy = 20 - (j + 0.5) * 0.1;
                int k = j * o.width + i, in_shadow, on_ground = b.tri[k] >= 0 && b.tri[k] < 2;
                uint8_t g = b.rgba[4 * k];
                if (!on_ground)
                    continue;
                if (gx > 7.1 && gx < 8.9 && gy > 9.1 && gy < 10.9)
                    in_shadow = 1;
                else if (gx < 6.9 || gx > 11.1 || gy < 8.9 || gy > 11.1)
                    in_shadow = 0;
                else
                    continue;
                if (in_shadow) {
                    nin++;
                    bad += abs(g - dark) > 2;
                } else {
                    nout++;
                    bad += abs(g - lit) > 2;
                }
            }
        bufs_free(&b);
    }
    CHECK(nin > 500);
    CHECK(nout > 40000);
    CHECK_MSG(bad == 0, "%d ground pixels off the expected shadow/lit level", bad);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_utm_scale_same_image_as_near_origin)
{
    const int W = 160, H = 100;
    trs_ctx *ctx = mkctx(2);
    trs_scene *a = terrain(ctx, 50, 800, -400, -400, 1);
    trs_scene *u = terrain(ctx, 50, 800, 400000 - 400, 3600000 - 400, 1);
    trs_camera ca, cu;
    trs_render_opts o;
    trs_render_buffers ba, bu;
    size_t i, n = (size_t)W * H, same_tri = 0, maxd = 0;
    trs_camera_default(ctx, a, (double)W / H, &ca);
    cu = ca;
    cu.pos[0] += 400000, cu.look[0] += 400000;
    cu.pos[1] += 3600000, cu.look[1] += 3600000;
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.spp = 4, o.shadows = 1;
    bufs_alloc(&ba, W, H);
    bufs_alloc(&bu, W, H);
    CHECK(trs_scene_render(ctx, a, &ca, &o, &ba, NULL, NULL, NULL) == TRS_OK);
    CHECK(trs_scene_render(ctx, u, &cu, &o, &bu, NULL, NULL, NULL) == TRS_OK);
    for (i = 0; i < n; i++) {
        int k;
        same_tri += ba.tri[i] == bu.tri[i];
        for (k = 0; k < 4; k++) {
            size_t d = (size_t)abs(ba.rgba[4 * i + k] - bu.rgba[4 * i + k]);
            maxd = d > maxd ? d : maxd;
        }
    }
    CHECK_MSG(same_tri >= n - n / 1000, "%zu of %zu triangle ids agree", same_tri, n);
    CHECK_MSG(maxd <= 2, "max channel difference %zu", maxd);
    bufs_free(&ba);
    bufs_free(&bu);
    trs_scene_destroy(a);
    trs_scene_destroy(u);
    trs_ctx_destroy(ctx);
}

TEST(render_orbit_convention)
{
    /* azimuth = bearing from target to camera, tilt from straight down */
    trs_ctx *ctx = mkctx(1);
    trs_camera c;
    double t[3] = {10, 20, 5};
    CHECK(trs_camera_orbit(ctx, NULL, t, 90, 90, 100, 45, &c) == TRS_OK);
    CHECK_NEAR(c.pos[0], 110, 1e-9);
    CHECK_NEAR(c.pos[1], 20, 1e-9);
    CHECK_NEAR(c.pos[2], 5, 1e-9);
    CHECK(trs_camera_orbit(ctx, NULL, t, 0, 0, 50, 45, &c) == TRS_OK);
    CHECK_NEAR(c.pos[0], 10, 1e-9);
    CHECK_NEAR(c.pos[1], 20, 1e-9);
    CHECK_NEAR(c.pos[2], 55, 1e-9);
    CHECK(trs_camera_orbit(ctx, NULL, t, 180, 45, 10, 45, &c) == TRS_OK);
    CHECK_NEAR(c.pos[1], 20 - 10 * sin(TRS_PI / 4), 1e-9);
    CHECK_NEAR(c.pos[2], 5 + 10 * cos(TRS_PI / 4), 1e-9);
    CHECK(trs_camera_orbit(ctx, NULL, t, 0, 45, -1, 45, &c) == TRS_ERR_MISUSE);
    CHECK(trs_camera_orbit(ctx, NULL, NULL, 0, 45, 1, 45, &c) == TRS_ERR_MISUSE);
    trs_ctx_destroy(ctx);
}

/* Project absolute point p with the documented convention: film (fx, fy);
 * 0 if behind the camera. */
static int tcam_project(const tcam *c, const double p[3], double *fx, double *fy)
{
    double q[3], x = 0, y = 0, z = 0;
    int k;
    for (k = 0; k < 3; k++)
        q[k] = p[k] - c->pos[k];
    for (k = 0; k < 3; k++) {
        x += q[k] * c->r[k];
        y += q[k] * c->u[k];
        z += q[k] * c->f[k];
    }
    if (!(z > 0))
        return 0;
    *fx = 0.5 * c->W * (1 + x / z / (c->t * c->W / c->H));
    *fy = 0.5 * c->H * (1 - y / z / c->t);
    return 1;
}

/* Corners of box (lo, hi) on the film: all inside; returns the smallest gap
 * to the image border over the corners and sides, relative to the side. */
static double frame_gap(const trs_camera *cam, int W, int H, const double lo[3], const double hi[3],
                        int *inside)
{
    tcam c;
    double gap = INFINITY;
    int k;
    tcam_make(&c, cam, W, H);
    *inside = 1;
    for (k = 0; k < 8; k++) {
        double p[3], fx, fy;
        p[0] = k & 1 ? hi[0] : lo[0];
        p[1] = k & 2 ? hi[1] : lo[1];
        p[2] = k & 4 ? hi[2] : lo[2];
        if (!tcam_project(&c, p, &fx, &fy) || fx < 0 || fx > W || fy < 0 || fy > H) {
            *inside = 0;
            continue;
        }
        gap = fmin(gap, fmin(fmin(fx, W - fx) / W, fmin(fy, H - fy) / H));
    }
    return gap;
}

/* How far off-centre the box's image is: the larger of |left gap - right
 * gap| / W and |top gap - bottom gap| / H over the projected corners. */
static double frame_imbalance(const trs_camera *cam, int W, int H, const double lo[3], const double hi[3])
{
    tcam c;
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    int k;
    tcam_make(&c, cam, W, H);
    for (k = 0; k < 8; k++) {
        double p[3], fx, fy;
        p[0] = k & 1 ? hi[0] : lo[0];
        p[1] = k & 2 ? hi[1] : lo[1];
        p[2] = k & 4 ? hi[2] : lo[2];
        if (!tcam_project(&c, p, &fx, &fy))
            return INFINITY;
        x0 = fmin(x0, fx), x1 = fmax(x1, fx), y0 = fmin(y0, fy), y1 = fmax(y1, fy);
    }
    return fmax(fabs(x0 - (W - x1)) / W, fabs(y0 - (H - y1)) / H);
}

TEST(render_default_camera_frames_the_parcels)
{
    /* a terrain at UTM scale whose parcels cover a corner of it: the default
     * camera frames the parcels' extent (at the terrain heights within it)
     * tightly, not the whole terrain; a mesh scene frames the whole mesh */
    trs_ctx *ctx = mkctx(1);
    const double X0 = 400000, Y0 = 3600000, SZ = 1000;
    trs_scene *s = terrain(ctx, 40, SZ, X0, Y0, 0);
    const int W = 1280, H = 800;
    double lo[3] = {X0 + 100, Y0 + 250, INFINITY}, hi[3] = {X0 + 450, Y0 + 500, -INFINITY};
    double mlo[3] = {INFINITY, INFINITY, INFINITY}, mhi[3] = {-INFINITY, -INFINITY, -INFINITY}, gap;
    trs_camera cam;
    size_t i;
    int inside, k, a;
    /* whole mesh first */
    for (i = 0; i < s->tin->nv; i++)
        for (k = 0; k < 3; k++) {
            double v = s->tin->xyz[3 * i + (size_t)k] + s->origin[k];
            mlo[k] = fmin(mlo[k], v);
            mhi[k] = fmax(mhi[k], v);
        }
    for (a = 0; a < 2; a++) {
        double asp = a ? 0.6 : (double)W / H;
        int h = (int)(W / asp + 0.5);
        CHECK(trs_camera_default(ctx, s, asp, &cam) == TRS_OK);
        gap = frame_gap(&cam, W, h, mlo, mhi, &inside);
        CHECK(inside);
        CHECK(gap < 0.03);
        CHECK_NEAR(cam.vfov, 45, 1e-12);
    }
    /* parcels over a part of it */
    s->from_mesh = 0;
    s->nparcels = 1;
    s->pextent[0] = lo[0], s->pextent[1] = lo[1], s->pextent[2] = hi[0], s->pextent[3] = hi[1];
    for (i = 0; i < s->tin->nv; i++) {
        double x = s->tin->xyz[3 * i] + s->origin[0], y = s->tin->xyz[3 * i + 1] + s->origin[1];
        double z = s->tin->xyz[3 * i + 2] + s->origin[2];
        if (x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1]) {
            lo[2] = fmin(lo[2], z);
            hi[2] = fmax(hi[2], z);
        }
    }
    for (a = 0; a < 2; a++) {
        double asp = a ? 0.6 : (double)W / H, az, tl, d[3];
        int h = (int)(W / asp + 0.5);
        CHECK(trs_camera_default(ctx, s, asp, &cam) == TRS_OK);
        gap = frame_gap(&cam, W, h, lo, hi, &inside);
        CHECK(inside);
        CHECK(gap < 0.03);
        CHECK(frame_imbalance(&cam, W, h, lo, hi) < 1e-6);
        /* still azimuth 200, tilt 55 */
        for (k = 0; k < 3; k++)
            d[k] = cam.pos[k] - cam.look[k];
        az = atan2(d[0], d[1]) * 180 / TRS_PI;
        tl = atan2(hypot(d[0], d[1]), d[2]) * 180 / TRS_PI;
        CHECK_NEAR(az < 0 ? az + 360 : az, 200, 1e-9);
        CHECK_NEAR(tl, 55, 1e-9);
        /* the whole terrain does not fit any more: it was framed loosely */
        frame_gap(&cam, W, h, mlo, mhi, &inside);
        CHECK(!inside);
    }
    /* the same framing from other viewpoints (trs_camera_frame) */
    for (a = 0; a < 3; a++) {
        const double az = a == 0 ? 100 : a == 1 ? 350 : 30, tl = a == 0 ? 40 : a == 1 ? 70 : 0;
        CHECK(trs_camera_frame(ctx, s, (double)W / H, az, tl, &cam) == TRS_OK);
        gap = frame_gap(&cam, W, H, lo, hi, &inside);
        CHECK(inside);
        CHECK(gap < 0.03);
        /* centred on the film both ways (a low view is not pushed up) */
        CHECK(frame_imbalance(&cam, W, H, lo, hi) < 1e-6);
    }
    CHECK(trs_camera_frame(ctx, s, (double)W / H, 0, 90, &cam) == TRS_ERR_MISUSE);
    s->nparcels = 0;
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_view_request_policy)
{
    /* trs_view_camera: nothing asked = trs_camera_default exactly; an angle
     * alone = trs_camera_frame exactly; any vfov frames the parcels (checked
     * by projecting the parcels' box with the test's own camera model);
     * distance / zoom / target act about the framed target; the inverse
     * reads an orbit camera back; bad fields are named */
    trs_ctx *ctx = mkctx(1);
    const double X0 = 400000, Y0 = 3600000, SZ = 1000;
    trs_scene *s = terrain(ctx, 40, SZ, X0, Y0, 0);
    const int W = 1280, H = 800;
    double lo[3] = {X0 + 100, Y0 + 250, INFINITY}, hi[3] = {X0 + 450, Y0 + 500, -INFINITY}, gap;
    trs_camera cam, ref;
    trs_view v, back;
    size_t i;
    int inside, k, a;
    s->from_mesh = 0;
    s->nparcels = 1;
    s->pextent[0] = lo[0], s->pextent[1] = lo[1], s->pextent[2] = hi[0], s->pextent[3] = hi[1];
    for (i = 0; i < s->tin->nv; i++) {
        double x = s->tin->xyz[3 * i] + s->origin[0], y = s->tin->xyz[3 * i + 1] + s->origin[1];
        double z = s->tin->xyz[3 * i + 2] + s->origin[2];
        if (x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1]) {
            lo[2] = fmin(lo[2], z);
            hi[2] = fmax(hi[2], z);
        }
    }
    trs_view_init(&v);
    CHECK(isnan(v.azimuth) && isnan(v.tilt) && isnan(v.target[0]) && v.zoom == 1 && !v.has_pos);
    CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
    CHECK(trs_camera_default(ctx, s, (double)W / H, &ref) == TRS_OK);
    CHECK(!memcmp(&cam, &ref, sizeof cam));
    for (a = 0; a < 4; a++) {
        v.azimuth = 90.0 * a;
        CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
        CHECK(trs_camera_frame(ctx, s, (double)W / H, 90.0 * a, 55, &ref) == TRS_OK);
        CHECK(!memcmp(&cam, &ref, sizeof cam));
        gap = frame_gap(&cam, W, H, lo, hi, &inside);
        CHECK(inside && gap < 0.03);
        CHECK(frame_imbalance(&cam, W, H, lo, hi) < 1e-6);
    }
    /* a narrower or wider field of view still frames the parcels tightly */
    trs_view_init(&v);
    for (a = 0; a < 2; a++) {
        v.vfov = a ? 70 : 25;
        v.tilt = 35;
        CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
        CHECK_NEAR(cam.vfov, v.vfov, 0);
        gap = frame_gap(&cam, W, H, lo, hi, &inside);
        CHECK(inside && gap < 0.03);
    }
    /* zoom scales the framed distance about the framed target */
    trs_view_init(&v);
    v.azimuth = 20;
    CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &ref) == TRS_OK);
    v.zoom = 0.5;
    CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
    for (k = 0; k < 3; k++) {
        CHECK_NEAR(cam.look[k], ref.look[k], 1e-6);
        CHECK_NEAR(cam.pos[k] - cam.look[k], 0.5 * (ref.pos[k] - ref.look[k]), 1e-6);
    }
    /* the inverse: the orbit request of a camera gives that camera back */
    CHECK(trs_view_from_camera(ctx, &cam, &back) == TRS_OK);
    CHECK_NEAR(back.azimuth, 20, 1e-9);
    CHECK_NEAR(back.tilt, 55, 1e-9);
    CHECK(trs_view_camera(ctx, s, &back, (double)W / H, &ref) == TRS_OK);
    for (k = 0; k < 3; k++) {
        CHECK_NEAR(ref.pos[k], cam.pos[k], 1e-6);
        CHECK_NEAR(ref.look[k], cam.look[k], 1e-6);
    }
    /* straight down (tilt 0): the azimuth comes back from the up vector
     * (it read 0 before, which turned the dock's view on its first pan) */
    for (a = 0; a < 4; a++) {
        trs_view_init(&v);
        v.tilt = 0;
        v.azimuth = 37 + 90.0 * a;
        CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
        CHECK(trs_view_from_camera(ctx, &cam, &back) == TRS_OK);
        CHECK_NEAR(back.tilt, 0, 1e-6);
        CHECK_NEAR(back.azimuth, v.azimuth, 1e-6);
        CHECK(trs_view_camera(ctx, s, &back, (double)W / H, &ref) == TRS_OK);
        for (k = 0; k < 3; k++)
            CHECK_NEAR(ref.up[k], cam.up[k], 1e-9);
    }
    /* a horizontal view has no framing: about the scene's centre */
    trs_view_init(&v);
    v.tilt = 90;
    v.azimuth = 0;
    CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
    CHECK_NEAR(cam.pos[2], cam.look[2], 1e-6);
    CHECK(cam.pos[1] > cam.look[1]);
    /* explicit position; misuse names the field and its range */
    trs_view_init(&v);
    v.has_pos = 1;
    v.pos[0] = X0, v.pos[1] = Y0 - 500, v.pos[2] = 400;
    v.look[0] = X0 + 500, v.look[1] = Y0 + 500, v.look[2] = 0;
    CHECK(trs_view_camera(ctx, s, &v, (double)W / H, &cam) == TRS_OK);
    CHECK(cam.pos[1] == Y0 - 500 && cam.look[0] == X0 + 500 && cam.up[2] == 1 && cam.vfov == 45);
    trs_view_init(&v);
    v.tilt = 200;
    CHECK(trs_view_camera(ctx, s, &v, 1.0, &cam) == TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "tilt") && strstr(trs_ctx_errmsg(ctx), "[0, 180)"));
    trs_view_init(&v);
    v.zoom = 0;
    CHECK(trs_view_camera(ctx, s, &v, 1.0, &cam) == TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "zoom") != NULL);
    trs_view_init(&v);
    v.target[0] = X0;
    CHECK(trs_view_camera(ctx, s, &v, 1.0, &cam) == TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "target") != NULL);
    CHECK(trs_view_camera(ctx, s, NULL, 1.0, &cam) == TRS_ERR_MISUSE);
    s->nparcels = 0;
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_exaggeration_scales_about_mean_height)
{
    /* top-down ortho over a slope: depth at the centre pixel is unchanged
     * (mean height), at the edges it scales by the exaggeration */
    const double xyz[12] = {0, 0, 0, 10, 0, 0, 10, 10, 10, 0, 10, 10};
    const int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    trs_ctx *ctx = mkctx(1);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    double ext[4] = {0, 0, 10, 10};
    float d1[2], d3[2];
    int pass;
    CHECK(trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, NULL, &s) == TRS_OK);
    CHECK(trs_camera_ortho(ctx, s, ext, &cam) == TRS_OK);
    cam.pos[2] = 100;
    trs_render_opts_init(&o);
    o.width = o.height = 10;
    o.spp = 1;
    for (pass = 0; pass < 2; pass++) {
        trs_render_stats st;
        o.exaggeration = pass ? 3 : 1;
        bufs_alloc(&b, 10, 10);
        CHECK(trs_scene_render(ctx, s, &cam, &o, &b, &st, NULL, NULL) == TRS_OK);
        CHECK(st.build_ms > 0); /* rebuilt for each exaggeration */
        (pass ? d3 : d1)[0] = b.depth[0 * 10 + 5];  /* y = 9.5 */
        (pass ? d3 : d1)[1] = b.depth[9 * 10 + 5];  /* y = 0.5 */
        bufs_free(&b);
    }
    CHECK_NEAR(d1[0], 100 - 9.5, 1e-3);
    CHECK_NEAR(d1[1], 100 - 0.5, 1e-3);
    CHECK_NEAR(d3[0], 100 - (5 + 3 * 4.5), 1e-3);
    CHECK_NEAR(d3[1], 100 - (5 - 3 * 4.5), 1e-3);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(texture_mips_average)
{
    trs_image img;
    float dx[2] = {0, 0}, dy[2] = {0, 0}, c[4];
    CHECK(tex_make_checker(&img, 64, 8) == TRS_OK);
    CHECK(tex_build_mips(&img) == TRS_OK);
    /* a footprint covering the whole texture gives the mean colour */
    dx[0] = 1, dy[1] = 1;
    tex_sample(&img, 0.3, 0.6, dx, dy, TEX_MAX_ANISO, c);
    CHECK_NEAR(c[0], (235 + 60) / 2.0 / 255, 0.01);
    CHECK_NEAR(c[2], (225 + 95) / 2.0 / 255, 0.01);
    /* magnified: texel centre exact; repeat wrap */
    dx[0] = dy[1] = 1e-4f;
    tex_sample(&img, 0.5 / 64, 1 - 0.5 / 64, dx, dy, TEX_MAX_ANISO, c);
    CHECK_NEAR(c[0], 60 / 255.0, 1e-4);
    tex_sample(&img, 3 + 0.5 / 64, -2 - 0.5 / 64 + 1, dx, dy, TEX_MAX_ANISO, c);
    CHECK_NEAR(c[0], 60 / 255.0, 1e-4);
    /* NaN or infinite coordinates read in bounds (as u, v = 0: the corner
     * texels' mean under ASan) in every mode, four lanes at a time too */
    {
        const float bad[3] = {NAN, INFINITY, -INFINITY};
        int b, mode;
        for (b = 0; b < 3; b++)
            for (mode = 0; mode < 3; mode++) {
                const int aniso = mode == 0 ? 1 : mode == 1 ? TEX_MAX_ANISO : -1;
                float d2x[2] = {0.02f, 0.001f}, d2y[2] = {0.0f, 0.005f}, c0[4];
                tex_sample(&img, bad[b], 0.25f, d2x, d2y, aniso, c);
                tex_sample(&img, 0.0f, 0.25f, d2x, d2y, aniso, c0);
                CHECK(c[0] == c0[0] && c[1] == c0[1] && c[2] == c0[2]);
            }
        {
            const trs_image *im4[4] = {&img, &img, &img, &img};
            const float u4[4] = {NAN, 0.0f, INFINITY, 0.5f}, v4[4] = {0.25f, 0.25f, 0.25f, NAN};
            const float dux[4] = {0.02f, 0.02f, 0.02f, 0.02f}, dz[4] = {0, 0, 0, 0}, dvy[4] = {0.005f, 0.005f, 0.005f, 0.005f};
            float o4[4][4], one[4];
            float ddx[2] = {0.02f, 0.0f}, ddy[2] = {0.0f, 0.005f};
            int l;
            tex_sample4_fast(im4, u4, v4, dux, dz, dz, dvy, o4);
            for (l = 0; l < 4; l++) {
                tex_sample(&img, u4[l], v4[l], ddx, ddy, -1, one);
                CHECK(o4[l][0] == one[0] && o4[l][1] == one[1] && o4[l][2] == one[2] && o4[l][3] == one[3]);
            }
        }
    }
    trs_image_clear(&img);
    CHECK(img.rgba == NULL && img.mips == NULL);
}

/* tex_sample4 on instruction-set path @p level (TEX_SIMD_*) against
 * tex_sample (one lookup at a time: lane 0 of the same path, so a lane's
 * colour must not depend on the other lanes); test_texture.c checks both
 * against the filter's definition */
static void sample4_vs_single(int level)
{
    /* tex_sample4 is tex_sample lane by lane, bit for bit: random
     * footprints from magnified to a whole texture, anisotropic up to 40:1
     * at any angle, coordinates far outside [0, 1), a non-square random
     * RGBA texture and a checker, random lane masks, and NaN / infinite
     * lanes among good ones */
    trs_image img[2];
    uint32_t seed = 12345u;
    int k, trial, bad = 0, bad_fast = 0, lanes_seen = 0, prev = tex_simd_force(level);
    img[0].w = 40, img[0].h = 24, img[0].mips = NULL;
    img[0].rgba = malloc((size_t)img[0].w * (size_t)img[0].h * 4);
    for (k = 0; k < img[0].w * img[0].h * 4; k++) {
        seed = seed * 1664525u + 1013904223u;
        img[0].rgba[k] = (uint8_t)(seed >> 24);
    }
    CHECK(tex_build_mips(&img[0]) == TRS_OK);
    CHECK(tex_make_checker(&img[1], 64, 8) == TRS_OK);
    CHECK(tex_build_mips(&img[1]) == TRS_OK);
#define RND() (seed = seed * 1664525u + 1013904223u, (float)(seed >> 8) / 16777216.0f)
    for (trial = 0; trial < 20000; trial++) {
        const trs_image *im4[4];
        float u[4], v[4], dux[4], dvx[4], duy[4], dvy[4], o4[4][4], one[4];
        const int aniso = trial & 1 ? TEX_MAX_ANISO : 1 + trial % TEX_MAX_ANISO;
        int lanes = 1 + (int)(RND() * 15.0f), l;
        for (l = 0; l < 4; l++) {
            float size = powf(10.0f, -5.0f + 5.3f * RND()), ratio = 1.0f + 39.0f * RND() * RND();
            float ang = 6.2831853f * RND(), c = cosf(ang), sn = sinf(ang);
            im4[l] = &img[RND() < 0.5f ? 0 : 1];
            u[l] = -50.0f + 100.0f * RND();
            v[l] = -50.0f + 100.0f * RND();
            dux[l] = size * c, dvx[l] = size * sn;
            duy[l] = -size / ratio * sn, dvy[l] = size / ratio * c;
            if (RND() < 0.5f) { /* the other axis the major one */
                float t = dux[l];
                dux[l] = duy[l], duy[l] = t;
                t = dvx[l], dvx[l] = dvy[l], dvy[l] = t;
            }
            if (RND() < 0.02f)
                u[l] = RND() < 0.5f ? NAN : INFINITY;
            if (RND() < 0.02f)
                dux[l] = RND() < 0.5f ? NAN : -INFINITY;
            if (RND() < 0.02f)
                duy[l] = dvy[l] = 0.0f; /* a zero minor axis */
        }
        tex_sample4(im4, u, v, dux, dvx, duy, dvy, aniso, lanes, o4);
        for (l = 0; l < 4; l++) {
            float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
            if (!(lanes >> l & 1))
                continue;
            lanes_seen++;
            tex_sample(im4[l], u[l], v[l], dx, dy, aniso, one);
            bad += memcmp(o4[l], one, sizeof one) != 0;
        }
        /* the preview's fast mode, all four lanes */
        tex_sample4_fast(im4, u, v, dux, dvx, duy, dvy, o4);
        for (l = 0; l < 4; l++) {
            float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
            tex_sample(im4[l], u[l], v[l], dx, dy, -1, one);
            bad_fast += memcmp(o4[l], one, sizeof one) != 0;
        }
    }
#undef RND
    CHECK(lanes_seen > 30000);
    CHECK_EQ_INT(bad, 0);
    CHECK_EQ_INT(bad_fast, 0);
    trs_image_clear(&img[0]);
    trs_image_clear(&img[1]);
    tex_simd_force(prev);
}

TEST(texture_sample4_matches_single_lookups)
{
    sample4_vs_single(TEX_SIMD_SSE);
}

/* The AVX2 path (where the CPU has it; this machine and CI's do) gives
 * tex_sample's colours too, and TRS_TEX_SIMD=sse / tex_simd_force select
 * the SSE path that a CPU without AVX2 takes. */
TEST(texture_sample4_wide_path_matches_single_lookups)
{
    int prev;
    __builtin_cpu_init();
    prev = tex_simd_force(TEX_SIMD_SSE);
    CHECK_EQ_INT(tex_simd_level(), TEX_SIMD_SSE);
    tex_simd_force(TEX_SIMD_AVX2);
    CHECK_EQ_INT(tex_simd_level(), __builtin_cpu_supports("avx2") ? TEX_SIMD_AVX2 : TEX_SIMD_SSE);
    tex_simd_force(prev);
    sample4_vs_single(TEX_SIMD_AVX2);
}

TEST(render_preview_covers_2x2)
{
    const int W = 61, H = 40; /* odd width: the last column of blocks is cut */
    trs_render_buffers b;
    int x, y, bad = 0;
    render_terrain(2, &b, W, H, 16, 1);
    for (y = 0; y < H; y++)
        for (x = 0; x < W; x++) {
            int bx = x & ~1, by = y & ~1, k = y * W + x, k0 = by * W + bx;
            bad += b.tri[k] != b.tri[k0] || memcmp(&b.depth[k], &b.depth[k0], sizeof(float)) ||
                   memcmp(b.rgba + 4 * k, b.rgba + 4 * k0, 4);
        }
    CHECK_EQ_INT(bad, 0);
    bufs_free(&b);
}

TEST(render_stretch_heat_map)
{
    /* uv = (2x, y) / 10 on a flat square: after the area scaling the
     * singular values are sqrt(2) and 1/sqrt(2), L2 = sqrt(5/4) */
    const double xyz[12] = {0, 0, 0, 10, 0, 0, 10, 10, 0, 0, 10, 0};
    const double uv[8] = {0, 0, 2, 0, 2, 1, 0, 1};
    const int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    trs_ctx *ctx = mkctx(1);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    double ext[4] = {0, 0, 10, 10};
    float want[3];
    int k;
    CHECK(trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, uv, &s) == TRS_OK);
    CHECK(trs_camera_ortho(ctx, s, ext, &cam) == TRS_OK);
    trs_render_opts_init(&o);
    o.width = o.height = 8;
    o.spp = 1;
    o.shade = TRS_SHADE_STRETCH;
    o.ambient = 1; /* light = 1: the heat colour itself */
    bufs_alloc(&b, 8, 8);
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
    CHECK_NEAR(s->rcache->stretch[0][0], sqrt(1.25), 1e-6);
    CHECK_NEAR(s->rcache->stretch[0][1], sqrt(1.25), 1e-6);
    shade_heat((float)sqrt(1.25), 2.0f, want);
    for (k = 0; k < 3; k++)
        CHECK(abs(b.rgba[4 * (3 * 8 + 3) + k] - (int)(want[k] * 255 + 0.5f)) <= 1);
    bufs_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

static int cancel_cb(double f, const char *stage, void *user)
{
    (void)stage;
    (*(int *)user)++;
    return f < 0.3;
}

TEST(render_misuse_and_cancel)
{
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = terrain(ctx, 20, 100, 0, 0, 1), *empty = NULL;
    trs_camera cam;
    trs_render_opts o;
    trs_render_buffers b;
    int calls = 0;
    trs_camera_default(ctx, s, 1.0, &cam);
    trs_render_opts_init(&o);
    o.width = o.height = 64;
    bufs_alloc(&b, 64, 64);
    CHECK(trs_scene_render(NULL, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_ERR_MISUSE);
    CHECK(trs_scene_render(ctx, NULL, &cam, &o, &b, NULL, NULL, NULL) == TRS_ERR_MISUSE);
    o.spp = 3;
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "spp") != NULL);
    o.spp = 4;
    cam.look[0] = cam.pos[0], cam.look[1] = cam.pos[1], cam.look[2] = cam.pos[2];
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_ERR_MISUSE);
    trs_camera_default(ctx, s, 1.0, &cam);
    CHECK(trs_scene_create(ctx, NULL, &empty) == TRS_OK);
    CHECK(trs_scene_render(ctx, empty, &cam, &o, &b, NULL, NULL, NULL) == TRS_ERR_MISUSE);
    trs_scene_destroy(empty);
    o.width = 512, o.height = 512;
    bufs_free(&b);
    bufs_alloc(&b, 512, 512);
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, cancel_cb, &calls) == TRS_ERR_CANCELLED);
    CHECK(calls >= 1);
    /* the scene stays usable */
    CHECK(trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL) == TRS_OK);
    CHECK(trs_scene_create_from_mesh(ctx, 0, NULL, 0, NULL, NULL, &empty) == TRS_ERR_MISUSE);
    bufs_free(&b);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_allocation_failures)
{
    const double xyz[12] = {0, 0, 0, 10, 0, 0, 10, 10, 1, 0, 10, 0};
    const double uv[8] = {0, 0, 1, 0, 1, 1, 0, 1};
    const int32_t tri[6] = {0, 1, 2, 0, 2, 3};
    trs_ctx *ctx = mkctx(1);
    trs_render_buffers b;
    long n;
    int ok = 0;
    bufs_alloc(&b, 16, 16);
    for (n = 0; n < 200 && !ok; n++) {
        trs_scene *s = NULL;
        trs_camera cam;
        trs_render_opts o;
        int r;
        trs_debug_fail_alloc_after(n);
        r = trs_scene_create_from_mesh(ctx, 4, xyz, 2, tri, uv, &s);
        if (r == TRS_OK) {
            trs_camera_default(ctx, s, 1.0, &cam);
            trs_render_opts_init(&o);
            o.width = o.height = 16;
            o.outlines = 1;
            r = trs_scene_render(ctx, s, &cam, &o, &b, NULL, NULL, NULL);
            ok = r == TRS_OK;
        } else {
            CHECK(s == NULL);
        }
        CHECK(r == TRS_OK || r == TRS_ERR_NOMEM);
        trs_debug_fail_alloc_after(-1);
        trs_scene_destroy(s);
    }
    CHECK(ok);
    bufs_free(&b);
    trs_ctx_destroy(ctx);
}
/* ---- transparent textures (issue 12 item 6) ------------------------------- */

TEST(texture_alpha_composites_over_ground_once)
{
    /* 300 x 3 texels (wider than the 256-texel ground: the ground tiles):
     * alpha 0 (RGB black), 128 (red), 255 (blue).  Expected per texel from
     * the straight-alpha formula against the documented base (the ground
     * texture at x mod 256, y mod 256). */
    trs_image img, g;
    tex_alpha_stats st;
    int w = 300, h = 3, x, y, k, bad = 0;
    memset(&img, 0, sizeof img);
    img.w = w;
    img.h = h;
    img.rgba = trs_mallocarray((size_t)w * (size_t)h, 4);
    CHECK(img.rgba != NULL);
    if (!img.rgba)
        return;
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            uint8_t *p = img.rgba + 4 * ((size_t)y * (size_t)w + (size_t)x);
            p[0] = y == 1 ? 200 : 0;
            p[1] = 0;
            p[2] = y == 2 ? 220 : 0;
            p[3] = y == 0 ? 0 : y == 1 ? 128 : 255;
        }
    CHECK_EQ_INT(tex_make_ground(&g, TEX_GROUND_SIDE), TRS_OK);
    CHECK_EQ_INT(tex_composite_over_ground(&img, &st), TRS_OK);
    CHECK(st.texels == 900 && st.clear == 300 && st.partial == 300);
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            const uint8_t *p = img.rgba + 4 * ((size_t)y * (size_t)w + (size_t)x);
            const uint8_t *q = g.rgba + 4 * ((size_t)(y % TEX_GROUND_SIDE) * TEX_GROUND_SIDE +
                                             (size_t)(x % TEX_GROUND_SIDE));
            double a = y == 0 ? 0.0 : y == 1 ? 128.0 / 255.0 : 1.0;
            double src[3] = {y == 1 ? 200.0 : 0.0, 0.0, y == 2 ? 220.0 : 0.0};
            for (k = 0; k < 3; k++) {
                double want = a * src[k] + (1.0 - a) * q[k];
                if (fabs(p[k] - want) > 0.5 + 1e-9)
                    bad++;
            }
            if (p[3] != 255)
                bad++;
            if (y == 0 && p[0] + p[1] + p[2] < 3 * 60) /* never black */
                bad++;
        }
    CHECK_EQ_INT(bad, 0);
    /* opaque now: a second pass finds nothing and changes nothing */
    CHECK_EQ_INT(tex_composite_over_ground(&img, &st), TRS_OK);
    CHECK(st.clear == 0 && st.partial == 0);
    trs_image_clear(&g);
    trs_image_clear(&img);
}

TEST(texture_alpha_opaque_image_untouched_and_nomem_leaves_it)
{
    trs_image img;
    tex_alpha_stats st;
    uint8_t ref[64];
    int i;
    long k;
    memset(&img, 0, sizeof img);
    img.w = img.h = 4;
    img.rgba = trs_mallocarray(16, 4);
    CHECK(img.rgba != NULL);
    if (!img.rgba)
        return;
    for (i = 0; i < 64; i++)
        img.rgba[i] = (uint8_t)((i % 4) == 3 ? 255 : i * 3);
    memcpy(ref, img.rgba, 64);
    CHECK_EQ_INT(tex_composite_over_ground(&img, &st), TRS_OK);
    CHECK(memcmp(ref, img.rgba, 64) == 0);
    img.rgba[3] = 0;
    ref[3] = 0;
    for (k = 0; k < 4; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = tex_composite_over_ground(&img, &st);
        trs_debug_fail_alloc_after(-1);
        if (rc == TRS_OK)
            break;
        CHECK_EQ_INT(rc, TRS_ERR_NOMEM);
        CHECK(memcmp(ref, img.rgba, 64) == 0); /* unchanged on failure */
    }
    CHECK(img.rgba[3] == 255);
    trs_image_clear(&img);
}

/* ---- representatives of a pixel's samples (render_group_vis) -------------- */

static uint64_t rep_rng = 0x9E3779B97F4A7C15ull;
static double rep_urand(void)
{
    rep_rng ^= rep_rng << 13;
    rep_rng ^= rep_rng >> 7;
    rep_rng ^= rep_rng << 17;
    return (double)(rep_rng >> 11) / 9007199254740992.0;
}

/* Exact-ray test against one triangle in double (Moller-Trumbore): t, the
 * weights of corners 1 and 2 and the smallest weight (negative outside). */
static int rep_tri(const double o[3], const double d[3], const double *a, const double *b, const double *c,
                   double *t, double *u, double *v, double *mb)
{
    double e1[3], e2[3], p[3], q[3], s[3], det;
    int k;
    for (k = 0; k < 3; k++) {
        e1[k] = b[k] - a[k];
        e2[k] = c[k] - a[k];
        s[k] = o[k] - a[k];
    }
    tcross(d, e2, p);
    det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (det == 0)
        return 0;
    *u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / det;
    tcross(s, e1, q);
    *v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / det;
    *t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    *mb = fmin(fmin(*u, *v), 1 - *u - *v);
    return 1;
}

/* Several samples per pixel shade each triangle a pixel's samples see once,
 * at its representative (the sample nearest the mean of that triangle's
 * samples, the first in row order among equals), weighted by its samples;
 * with the visibility pass only the representatives are traced.  Against a
 * reference computed here in double: a bumpy untextured mesh at UTM scale
 * (holes, a ragged hull, steep facets so the smooth normal turns across a
 * pixel), lit, box filter; per sample the nearest triangle of the exact ray
 * by brute force, per pixel the grey times Lambert + ambient of the smooth
 * normal (area-weighted vertex normals) at each representative's hit,
 * alpha the covered fraction, at 4, 9 and 16 spp.  Every pixel none of
 * whose samples lies within 1e-5 (barycentric) of an edge matches within
 * 1/255, on the visibility pass and on the BVH; the centre-sample triangle
 * buffer (9 spp) is the
 * referee's there.  And the documented rule between tracing every sample
 * (rc_debug_all_samples) and the representatives only: the same image but
 * in such edge pixels. */
TEST(render_representatives_match_exact_reference)
{
    const int n = 20, W = 80, H = 56;
    const double x0 = 512345.25, y0 = 4212345.75, size = 200, cell = size / n;
    size_t nv = (size_t)(n + 1) * (size_t)(n + 1), nt = 0, i;
    double *xyz = malloc(nv * 3 * sizeof *xyz), *vn = calloc(nv * 3, sizeof *vn), sun[3], org[3];
    int32_t *tri = malloc(2 * (size_t)n * (size_t)n * 3 * sizeof *tri);
    int32_t *rtri = malloc((size_t)W * H * 16 * sizeof *rtri);
    double *rb = malloc((size_t)W * H * 16 * 3 * sizeof *rb);
    uint8_t *edge = calloc((size_t)W * H, 1), *ref = malloc(4 * (size_t)W * H), *img0 = malloc(4 * (size_t)W * H);
    trs_ctx *ctx = mkctx(2);
    trs_scene *s = NULL;
    trs_camera cam;
    trs_render_opts o;
    tcam tc;
    int a, b, spp, mode;
    rep_rng = 0x9E3779B97F4A7C15ull;
    for (b = 0; b <= n; b++)
        for (a = 0; a <= n; a++) {
            size_t v = (size_t)b * (size_t)(n + 1) + (size_t)a;
            xyz[3 * v] = x0 + cell * (a + (a > 0 && a < n ? 0.5 * (rep_urand() - 0.5) : 0));
            xyz[3 * v + 1] = y0 + cell * (b + (b > 0 && b < n ? 0.5 * (rep_urand() - 0.5) : 0));
            /* 2 degrees of slope and facets up to about 30 degrees steep */
            xyz[3 * v + 2] = 90.0 + 0.035 * cell * a + 0.6 * cell * (rep_urand() - 0.5);
        }
    for (b = 0; b < n; b++)
        for (a = 0; a < n; a++) {
            int32_t p = b * (n + 1) + a, q = p + 1, r = p + n + 1, t = r + 1, k;
            int32_t t6[6] = {p, q, t, p, t, r};
            if (rep_urand() < 0.5)
                t6[0] = p, t6[1] = q, t6[2] = r, t6[3] = q, t6[4] = t, t6[5] = r;
            for (k = 0; k < 2; k++)
                if (rep_urand() >= 0.04) /* holes */
                    memcpy(tri + 3 * nt++, t6 + 3 * k, 3 * sizeof *tri);
        }
    CHECK(trs_scene_create_from_mesh(ctx, nv, xyz, nt, tri, NULL, &s) == TRS_OK);
    if (!s)
        return;
    /* vertex normals: the sum of the faces' e1 x e2 (area-weighted), unit */
    for (i = 0; i < nt; i++) {
        const double *p0 = xyz + 3 * tri[3 * i], *p1 = xyz + 3 * tri[3 * i + 1], *p2 = xyz + 3 * tri[3 * i + 2];
        double e1[3], e2[3], fn[3];
        int c, k;
        for (k = 0; k < 3; k++)
            e1[k] = p1[k] - p0[k], e2[k] = p2[k] - p0[k];
        tcross(e1, e2, fn);
        for (c = 0; c < 3; c++)
            for (k = 0; k < 3; k++)
                vn[3 * tri[3 * i + c] + k] += fn[k];
    }
    for (i = 0; i < nv; i++)
        if (vn[3 * i] != 0 || vn[3 * i + 1] != 0 || vn[3 * i + 2] != 0)
            tnorm(vn + 3 * i);
    trs_camera_init(&cam);
    cam.pos[0] = x0 + 0.5 * size, cam.pos[1] = y0 - 0.25 * size, cam.pos[2] = 90 + 0.8 * size;
    cam.look[0] = x0 + 0.5 * size, cam.look[1] = y0 + 0.45 * size, cam.look[2] = 95;
    cam.vfov = 50;
    tcam_make(&tc, &cam, W, H);
    trs_render_opts_init(&o);
    o.width = W, o.height = H, o.filter = TRS_FILTER_BOX, o.shade = TRS_SHADE_TEXTURE;
    sun[0] = sin(o.sun_azimuth * TRS_PI / 180) * cos(o.sun_altitude * TRS_PI / 180);
    sun[1] = cos(o.sun_azimuth * TRS_PI / 180) * cos(o.sun_altitude * TRS_PI / 180);
    sun[2] = sin(o.sun_altitude * TRS_PI / 180);
    memcpy(org, tc.pos, sizeof org);
    for (spp = 4; spp <= 16; spp = spp == 4 ? 9 : spp == 9 ? 16 : 17) {
        const int m = spp == 4 ? 2 : spp == 9 ? 3 : 4, mm = m * m;
        int x, y, nedge = 0, ncov = 0;
        /* the reference */
        for (y = 0; y < H; y++)
            for (x = 0; x < W; x++) {
                size_t pi = (size_t)y * W + (size_t)x;
                double rgb[3] = {0, 0, 0};
                int q, nh = 0, k;
                uint32_t left = (1u << mm) - 1;
                for (q = 0; q < mm; q++) {
                    double d[3], best = INFINITY, bu = 0, bv = 0, mbest = 1;
                    int32_t bt = -1;
                    tcam_dir(&tc, x + (q % m + 0.5) / m, y + (q / m + 0.5) / m, d);
                    for (i = 0; i < nt; i++) {
                        double t, u, v, mb;
                        if (!rep_tri(org, d, xyz + 3 * tri[3 * i], xyz + 3 * tri[3 * i + 1], xyz + 3 * tri[3 * i + 2],
                                     &t, &u, &v, &mb) || t <= 0)
                            continue;
                        if (fabs(mb) < 1e-5)
                            edge[pi] = 1; /* on an edge (or a hull's): either side may take it */
                        if (mb >= 0 && t < best)
                            best = t, bt = (int32_t)i, bu = u, bv = v, mbest = mb;
                    }
                    (void)mbest;
                    rtri[pi * 16 + (size_t)q] = bt;
                    rb[(pi * 16 + (size_t)q) * 3] = bu;
                    rb[(pi * 16 + (size_t)q) * 3 + 1] = bv;
                    if (bt < 0)
                        left &= ~(1u << q);
                }
                nedge += edge[pi];
                while (left) {
                    int q0 = __builtin_ctz(left), rep = -1, cnt = 0;
                    int32_t t0 = rtri[pi * 16 + (size_t)q0];
                    double mx = 0, my = 0, bd = INFINITY, ns[3], l, ng[3], e1[3], e2[3], df, dd[3];
                    const int32_t *tv = tri + 3 * t0;
                    uint32_t mask = 0;
                    for (q = q0; q < mm; q++)
                        if ((left >> q & 1) && rtri[pi * 16 + (size_t)q] == t0)
                            mask |= 1u << q, mx += q % m, my += q / m, cnt++;
                    mx /= cnt, my /= cnt;
                    for (q = 0; q < mm; q++)
                        if ((mask >> q & 1) && (q % m - mx) * (q % m - mx) + (q / m - my) * (q / m - my) < bd - 1e-12)
                            bd = (q % m - mx) * (q % m - mx) + (q / m - my) * (q / m - my), rep = q;
                    left &= ~mask;
                    nh += cnt;
                    {
                        const double u = rb[(pi * 16 + (size_t)rep) * 3], v = rb[(pi * 16 + (size_t)rep) * 3 + 1];
                        for (k = 0; k < 3; k++) {
                            ns[k] = (1 - u - v) * vn[3 * tv[0] + k] + u * vn[3 * tv[1] + k] + v * vn[3 * tv[2] + k];
                            e1[k] = xyz[3 * tv[1] + k] - xyz[3 * tv[0] + k];
                            e2[k] = xyz[3 * tv[2] + k] - xyz[3 * tv[0] + k];
                        }
                    }
                    tcross(e1, e2, ng);
                    tcam_dir(&tc, x + (rep % m + 0.5) / m, y + (rep / m + 0.5) / m, dd);
                    if (ng[0] * dd[0] + ng[1] * dd[1] + ng[2] * dd[2] > 0)
                        ng[0] = -ng[0], ng[1] = -ng[1], ng[2] = -ng[2];
                    l = sqrt(ns[0] * ns[0] + ns[1] * ns[1] + ns[2] * ns[2]);
                    if (ns[0] * ng[0] + ns[1] * ng[1] + ns[2] * ng[2] < 0)
                        l = -l;
                    df = fmax(0.0, (ns[0] * sun[0] + ns[1] * sun[1] + ns[2] * sun[2]) / l);
                    for (k = 0; k < 3; k++)
                        rgb[k] += cnt * 0.72 * (o.ambient + (1 - o.ambient) * df);
                }
                for (k = 0; k < 3; k++)
                    ref[4 * pi + k] = nh ? (uint8_t)(rgb[k] / nh * 255.0 + 0.5) : 0;
                ref[4 * pi + 3] = (uint8_t)((double)nh / mm * 255.0 + 0.5);
                ncov += nh > 0;
            }
        CHECK_MSG(ncov > W * H / 2 && nedge < W * H / 4, "spp %d: %d pixels covered, %d on edges", spp, ncov, nedge);
        for (mode = 0; mode < 3; mode++) {
            /* 0: the pass, representatives only; 1: the pass, every sample
             * traced; 2: the BVH */
            trs_render_buffers bb;
            int32_t *tb = malloc((size_t)W * H * sizeof *tb);
            uint8_t *img = mode == 0 ? img0 : malloc(4 * (size_t)W * H);
            int bad = 0, badtri = 0, maxd = 0, other = 0;
            memset(&bb, 0, sizeof bb);
            bb.rgba = img;
            bb.tri = tb;
            o.spp = spp;
            rc_vis_mode = mode == 2 ? 1 : 2;
            rc_debug_all_samples = mode == 1;
            CHECK(trs_scene_render(ctx, s, &cam, &o, &bb, NULL, NULL, NULL) == TRS_OK);
            rc_vis_mode = 0;
            rc_debug_all_samples = 0;
            for (i = 0; i < (size_t)W * H; i++) {
                int k, dm = 0;
                if (edge[i])
                    continue;
                for (k = 0; k < 4; k++)
                    dm = TRS_MAX(dm, abs((int)img[4 * i + k] - (int)ref[4 * i + k]));
                maxd = TRS_MAX(maxd, dm);
                if (dm > 1 && bad++ < 3)
                    fprintf(stderr, "  spp %d mode %d pixel (%d, %d): %d %d %d %d, referee %d %d %d %d\n", spp, mode,
                            (int)(i % W), (int)(i / W), img[4 * i], img[4 * i + 1], img[4 * i + 2], img[4 * i + 3],
                            ref[4 * i], ref[4 * i + 1], ref[4 * i + 2], ref[4 * i + 3]);
                /* the tri buffer is the centre sample's (9 spp) */
                badtri += m == 3 && tb[i] != rtri[i * 16 + 4];
                other += mode == 1 && memcmp(img + 4 * i, img0 + 4 * i, 4) != 0;
            }
            CHECK_MSG(bad == 0, "spp %d mode %d: %d pixels off the reference (largest difference %d)", spp, mode, bad,
                      maxd);
            CHECK_MSG(badtri == 0, "spp %d mode %d: %d centre triangles off the reference", spp, mode, badtri);
            /* the rule between the two ways of the pass */
            CHECK_MSG(other == 0, "spp %d: tracing every sample differs from the representatives in %d pixels "
                                  "with no sample on an edge", spp, other);
            if (mode)
                free(img);
            free(tb);
        }
        memset(edge, 0, (size_t)W * H);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    free(xyz);
    free(vn);
    free(tri);
    free(rtri);
    free(rb);
    free(edge);
    free(ref);
    free(img0);
}

/* The colour image does not depend on which other buffers are asked for:
 * groups of colours only store their rows whole (render_group1,
 * group_finish), groups with centre buffers pixel by pixel.  A textured
 * UTM-scale terrain in a frame that is no multiple of the 16-pixel tile
 * (clipped groups at the right and bottom), 1 and 4 spp, sky composited
 * or not, on the visibility pass and on the BVH: the colours alone are bit
 * for bit those rendered beside the triangle buffer, and at 1 spp without
 * the sky a pixel is opaque exactly where its centre ray hits (the
 * triangle buffer) and clear elsewhere. */
TEST(render_colours_same_with_or_without_centre_buffers)
{
    const int W = 173, H = 101;
    const size_t n = (size_t)W * H;
    trs_ctx *ctx = mkctx(1);
    trs_scene *s = terrain(ctx, 40, 500, 512000, 4212000, 1);
    trs_camera cam;
    trs_render_opts o;
    uint8_t *a = malloc(4 * n), *b = malloc(4 * n);
    int32_t *tb = malloc(n * sizeof *tb);
    int spp, comp, mode;
    CHECK(s != NULL);
    if (!s)
        return;
    trs_camera_default(ctx, s, (double)W / H, &cam);
    for (spp = 1; spp <= 4; spp += 3)
        for (comp = 0; comp < 2; comp++)
            for (mode = 1; mode <= 2; mode++) {
                trs_render_buffers ba, bb;
                size_t i, hit = 0, opaque = 0, wrong = 0;
                memset(&ba, 0, sizeof ba);
                memset(&bb, 0, sizeof bb);
                ba.rgba = a;
                bb.rgba = b;
                bb.tri = tb;
                trs_render_opts_init(&o);
                o.width = W, o.height = H, o.spp = spp, o.composite_sky = comp;
                rc_vis_mode = mode;
                CHECK(trs_scene_render(ctx, s, &cam, &o, &ba, NULL, NULL, NULL) == TRS_OK);
                CHECK(trs_scene_render(ctx, s, &cam, &o, &bb, NULL, NULL, NULL) == TRS_OK);
                rc_vis_mode = 0;
                CHECK_MSG(!memcmp(a, b, 4 * n), "spp %d sky %d mode %d: colours differ with the triangle buffer",
                          spp, comp, mode);
                for (i = 0; i < n; i++) {
                    hit += tb[i] >= 0;
                    opaque += a[4 * i + 3] == 255;
                    if (spp == 1 && !comp)
                        wrong += (a[4 * i + 3] == 255) != (tb[i] >= 0) || (tb[i] < 0 && a[4 * i + 3] != 0);
                }
                CHECK_MSG(wrong == 0, "spp %d mode %d: %zu pixels whose alpha is not their centre hit", spp, mode,
                          wrong);
                /* the view shows land and sky */
                CHECK_MSG(hit > n / 4 && hit < n, "spp %d: %zu of %zu pixels hit", spp, hit, n);
                CHECK(!comp || opaque == n);
            }
    free(a);
    free(b);
    free(tb);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    RUN(render_single_triangle_camera_convention);
    RUN(texture_alpha_composites_over_ground_once);
    RUN(texture_alpha_opaque_image_untouched_and_nomem_leaves_it);
    RUN(render_checker_plane_from_above);
    RUN(render_checker_plane_at_an_angle);
    RUN(render_watertight_fan);
    RUN(render_ortho_grid_through_vertices);
    RUN(render_bit_identical_across_threads);
    RUN(render_prepared_const_from_threads);
    RUN(render_batched_shading_matches_scalar);
    RUN(render_shadow_rays_one_per_sunlit_hit);
    RUN(render_fid_is_tin_tag);
    RUN(render_box_shadow_where_geometry_says);
    RUN(render_utm_scale_same_image_as_near_origin);
    RUN(render_orbit_convention);
    RUN(render_default_camera_frames_the_parcels);
    RUN(render_view_request_policy);
    RUN(render_exaggeration_scales_about_mean_height);
    RUN(texture_mips_average);
    RUN(texture_sample4_matches_single_lookups);
    RUN(texture_sample4_wide_path_matches_single_lookups);
    RUN(render_preview_covers_2x2);
    RUN(render_stretch_heat_map);
    RUN(render_misuse_and_cancel);
    RUN(render_allocation_failures);
    RUN(render_representatives_match_exact_reference);
    RUN(render_colours_same_with_or_without_centre_buffers);
    return tcheck_summary("render");
}
