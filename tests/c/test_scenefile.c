/* test_scenefile.c - scene files (trs_scene_save / trs_scene_load), their
 * SHA-256 input records, and render windows (trs_render_opts.window).
 * Ground truth: the FIPS 180-2 example digests; the scene that was saved
 * (a load must give it back bit for bit); the whole frame's render (a
 * window must be its sub-rectangle).  GPL-2.0-or-later. */
#include "bvh_io.h"
#include "raycast.h"
#include "scene.h"
#include "scenefile.h"
#include "support_wkb.h"
#include "tcheck.h"
#include "terrascene.h"

#include <sqlite3.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const double E0 = 446000.0, N0 = 3593000.0; /* UTM 38N */
static char g_dir[256];

TEST(sha256_matches_the_fips_examples)
{
    char hex[65], *m = malloc(1000000);
    sf_sha256_bytes("", 0, hex);
    CHECK(!strcmp(hex, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"));
    sf_sha256_bytes("abc", 3, hex);
    CHECK(!strcmp(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"));
    sf_sha256_bytes("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq", 56, hex);
    CHECK(!strcmp(hex, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"));
    CHECK(m != NULL);
    if (m) {
        memset(m, 'a', 1000000);
        sf_sha256_bytes(m, 1000000, hex);
        CHECK(!strcmp(hex, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"));
        free(m);
    }
}

/* Three parcels (one with a hole) on gentle land with @p npts random
 * points around them, two textures written here, the mappings @p methods
 * built. */
static trs_scene *build_scene_n(trs_ctx *ctx, size_t npts, unsigned methods)
{
    static const char *const veg[] = {"corn", "wheat", "unused"};
    const double areas[9] = {500, 100, 0, 0, 900, 0, 0, 0, 0};
    double ring[3][8], hole[8], *pts;
    const double *r0[2], *r1[1], *r2[1];
    int n2[2] = {4, 4}, n1[1] = {4};
    wkbbuf b[3] = {{0}, {0}, {0}};
    const unsigned char *w[3];
    size_t sz[3], i;
    int64_t fid[3] = {7, 9, 30}, ids[3] = {1, 2, 3};
    const char *tveg[3] = {"corn", "wheat", "unused"};
    char paths[3][300];
    const char *pp[3];
    trs_scene *s = NULL;
    trs_run_opts run;
    uint8_t img[16 * 16 * 3];
    unsigned seed = 12345;
    for (i = 0; i < 3; i++) {
        double x0 = E0 + 120.0 * (double)i, y0 = N0 + (i == 2 ? 130.0 : 0.0);
        double q[8] = {x0, y0, x0 + 110, y0 + 3, x0 + 108, y0 + 115, x0 - 2, y0 + 112};
        memcpy(ring[i], q, sizeof q);
    }
    {
        double h[8] = {E0 + 30, N0 + 30, E0 + 60, N0 + 30, E0 + 60, N0 + 60, E0 + 30, N0 + 60};
        memcpy(hole, h, sizeof h);
    }
    r0[0] = ring[0];
    r0[1] = hole;
    r1[0] = ring[1];
    r2[0] = ring[2];
    wkb_polygon(&b[0], 2, n2, r0);
    wkb_polygon(&b[1], 1, n1, r1);
    wkb_polygon(&b[2], 1, n1, r2);
    for (i = 0; i < 3; i++) {
        w[i] = b[i].p;
        sz[i] = b[i].n;
    }
    if (trs_scene_create(ctx, NULL, &s) != TRS_OK ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 3, w, sz, fid, 3, veg, areas, 3 * sizeof(double)) != TRS_OK)
        goto fail;
    pts = malloc(npts * 3 * sizeof *pts);
    if (!pts)
        goto fail;
    for (i = 0; i < npts; i++) { /* random points whose hull misses a corner */
        double u, v;
        seed = seed * 1103515245u + 12345u;
        u = (double)(seed >> 8 & 0xffff) / 65535.0;
        seed = seed * 1103515245u + 12345u;
        v = (double)(seed >> 8 & 0xffff) / 65535.0;
        pts[3 * i] = E0 - 20 + 380 * u;
        pts[3 * i + 1] = N0 - 20 + 260 * v;
        pts[3 * i + 2] = 30 + 0.03 * (pts[3 * i] - E0) + 2 * sin((pts[3 * i + 1] - N0) / 40.0);
    }
    if (trs_scene_add_points(ctx, s, "EPSG:32638", npts, pts, 3 * sizeof(double)) != TRS_OK) {
        free(pts);
        goto fail;
    }
    free(pts);
    for (i = 0; i < 3; i++) {
        size_t k;
        for (k = 0; k < sizeof img; k++)
            img[k] = (uint8_t)((k * (i + 3) + (k / 48) * 17) & 255);
        snprintf(paths[i], sizeof paths[i], "%s/t%zu.png", g_dir, i);
        pp[i] = paths[i];
        if (trs_image_write(ctx, paths[i], 16, 16, 3, img, 0) != TRS_OK)
            goto fail;
    }
    if (trs_scene_set_textures(ctx, s, 3, ids, tveg, pp) != TRS_OK)
        goto fail;
    trs_run_opts_init(&run);
    run.methods = methods;
    if (trs_scene_run(ctx, s, &run, NULL, NULL) != TRS_OK)
        goto fail;
    for (i = 0; i < 3; i++)
        wkb_free(&b[i]);
    return s;
fail:
    fprintf(stderr, "build_scene: %s\n", trs_ctx_errmsg(ctx));
    for (i = 0; i < 3; i++)
        wkb_free(&b[i]);
    trs_scene_destroy(s);
    return NULL;
}

static trs_scene *build_scene(trs_ctx *ctx)
{
    return build_scene_n(ctx, 400, 1u << TRS_MAP_FLATTEN | 1u << TRS_MAP_PROJECTION);
}

/* Render @p s at W x H (optionally a window) into fresh buffers. */
static int render(trs_ctx *ctx, trs_scene *s, int W, int H, const int *window, int method, uint8_t **rgba,
                  int64_t **fid, float **depth)
{
    trs_camera cam;
    trs_render_opts ro;
    trs_render_buffers bu;
    int w = window ? window[2] : W, h = window ? window[3] : H, rc;
    trs_render_opts_init(&ro);
    ro.width = W;
    ro.height = H;
    ro.method = method;
    ro.outlines = 1;
    if (window)
        memcpy(ro.window, window, sizeof ro.window);
    if ((rc = trs_camera_default(ctx, s, (double)W / H, &cam)) != TRS_OK)
        return rc;
    memset(&bu, 0, sizeof bu);
    bu.rgba = *rgba = malloc((size_t)w * (size_t)h * 4);
    bu.fid = *fid = malloc((size_t)w * (size_t)h * sizeof(int64_t));
    bu.depth = *depth = malloc((size_t)w * (size_t)h * sizeof(float));
    if (!bu.rgba || !bu.fid || !bu.depth)
        return TRS_ERR_NOMEM;
    return trs_scene_render(ctx, s, &cam, &ro, &bu, NULL, NULL, NULL);
}

static void free3(uint8_t *a, int64_t *b, float *c)
{
    free(a);
    free(b);
    free(c);
}

TEST(scene_file_round_trip_is_bit_exact)
{
    trs_ctx *ctx;
    trs_scene *s, *l = NULL;
    char path[300];
    trs_tin_view t1, t2;
    trs_uv_view u1, u2;
    trs_scene_save_opts so;
    int m;
    size_t i;
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    snprintf(path, sizeof path, "%s/scene.gpkg", g_dir);
    trs_scene_save_opts_init(&so);
    CHECK_MSG(trs_scene_save(ctx, s, path, &so) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_MSG(trs_scene_load(ctx, path, NULL, &l) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    if (!l) {
        trs_scene_destroy(s);
        trs_ctx_destroy(ctx);
        return;
    }
    CHECK(trs_scene_get_tin(ctx, s, &t1) == TRS_OK && trs_scene_get_tin(ctx, l, &t2) == TRS_OK);
    CHECK_EQ_INT(t1.vertices, t2.vertices);
    CHECK_EQ_INT(t1.triangles, t2.triangles);
    CHECK(t1.triangles > 50);
    CHECK(!memcmp(t1.xyz, t2.xyz, 3 * t1.vertices * sizeof(double)));
    CHECK(!memcmp(t1.origin, t2.origin, sizeof t1.origin));
    CHECK(!memcmp(t1.tris, t2.tris, 3 * t1.triangles * sizeof(int32_t)));
    CHECK(!memcmp(t1.tri_fid, t2.tri_fid, t1.triangles * sizeof(int64_t)));
    CHECK(!memcmp(t1.tri_parcel, t2.tri_parcel, t1.triangles * sizeof(int32_t)));
    CHECK(!memcmp(t1.parcel_tri_start, t2.parcel_tri_start, (t1.parcels + 1) * sizeof(size_t)));
    for (m = 0; m < 2; m++) {
        trs_distortion d1, d2;
        CHECK(trs_scene_get_uv(ctx, s, m, &u1) == TRS_OK && trs_scene_get_uv(ctx, l, m, &u2) == TRS_OK);
        CHECK(!memcmp(u1.uv, u2.uv, 6 * u1.triangles * sizeof(double)));
        CHECK(!memcmp(u1.tri_component, u2.tri_component, u1.triangles * sizeof(int32_t)));
        CHECK(trs_scene_get_distortion(ctx, s, m, (size_t)-1, &d1) == TRS_OK);
        CHECK(trs_scene_get_distortion(ctx, l, m, (size_t)-1, &d2) == TRS_OK);
        CHECK(d1.l2_stretch == d2.l2_stretch && d1.linf_stretch == d2.linf_stretch);
    }
    for (i = 0; i < 3; i++) {
        size_t r1, r2;
        const char *v1, *v2;
        CHECK(trs_scene_parcel_texture(ctx, s, i, &r1, &v1) == TRS_OK);
        CHECK(trs_scene_parcel_texture(ctx, l, i, &r2, &v2) == TRS_OK);
        CHECK(r1 == r2 && !strcmp(v1, v2));
    }
    {
        trs_camera c1, c2;
        CHECK(trs_camera_default(ctx, s, 1.5, &c1) == TRS_OK && trs_camera_default(ctx, l, 1.5, &c2) == TRS_OK);
        CHECK(!memcmp(&c1, &c2, sizeof c1));
    }
    for (m = 0; m < 2; m++) {
        uint8_t *a1, *a2;
        int64_t *f1, *f2;
        float *z1, *z2;
        CHECK(render(ctx, s, 96, 64, NULL, m, &a1, &f1, &z1) == TRS_OK);
        CHECK(render(ctx, l, 96, 64, NULL, m, &a2, &f2, &z2) == TRS_OK);
        CHECK(!memcmp(a1, a2, 96 * 64 * 4) && !memcmp(f1, f2, 96 * 64 * 8) && !memcmp(z1, z2, 96 * 64 * 4));
        free3(a1, f1, z1);
        free3(a2, f2, z2);
    }
    /* only one mapping asked: the other is not there */
    trs_scene_destroy(l);
    {
        trs_scene_load_opts lo;
        trs_scene_load_opts_init(&lo);
        lo.methods = 1u << TRS_MAP_PROJECTION;
        l = NULL;
        CHECK(trs_scene_load(ctx, path, &lo, &l) == TRS_OK);
        CHECK(l && trs_scene_get_uv(ctx, l, TRS_MAP_FLATTEN, &u2) == TRS_ERR_MISUSE);
        CHECK(l && trs_scene_get_uv(ctx, l, TRS_MAP_PROJECTION, &u2) == TRS_OK);
        trs_scene_destroy(l);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(render_window_is_the_whole_frames_sub_rectangle)
{
    trs_ctx *ctx;
    trs_scene *s;
    const int W = 100, H = 70;
    const int wins[][4] = {{0, 0, 100, 70}, {16, 32, 48, 20}, {0, 48, 100, 22}, {96, 64, 4, 6}, {32, 0, 1, 1}};
    uint8_t *a, *b;
    int64_t *fa, *fb;
    float *za, *zb;
    size_t k;
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    CHECK(render(ctx, s, W, H, NULL, TRS_MAP_FLATTEN, &a, &fa, &za) == TRS_OK);
    for (k = 0; k < sizeof wins / sizeof wins[0]; k++) {
        const int *w = wins[k];
        int y, ok = 1;
        CHECK_MSG(render(ctx, s, W, H, w, TRS_MAP_FLATTEN, &b, &fb, &zb) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
        for (y = 0; y < w[3]; y++) {
            size_t so = (size_t)(w[1] + y) * W + (size_t)w[0], bo = (size_t)y * (size_t)w[2];
            ok &= !memcmp(a + 4 * so, b + 4 * bo, 4 * (size_t)w[2]);
            ok &= !memcmp(fa + so, fb + bo, sizeof *fa * (size_t)w[2]);
            ok &= !memcmp(za + so, zb + bo, sizeof *za * (size_t)w[2]);
        }
        CHECK_MSG(ok, "window %d,%d %dx%d", w[0], w[1], w[2], w[3]);
        free3(b, fb, zb);
    }
    {
        const int bad[][4] = {{8, 0, 10, 10}, {0, 8, 10, 10}, {96, 0, 8, 10}, {0, 0, 0, 10}, {-16, 0, 4, 4}};
        for (k = 0; k < sizeof bad / sizeof bad[0]; k++) {
            CHECK_EQ_INT(render(ctx, s, W, H, bad[k], TRS_MAP_FLATTEN, &b, &fb, &zb), TRS_ERR_MISUSE);
            CHECK(strstr(trs_ctx_errmsg(ctx), "window") != NULL);
            free3(b, fb, zb);
        }
    }
    free3(a, fa, za);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

/* ---- the render BVH kept in the file -------------------------------------- */

static void log_keep(const char *msg, void *user)
{
    char *buf = user;
    size_t n = strlen(buf);
    snprintf(buf + n, 2048 - n, "%s\n", msg);
}

/* The bytes of array @p name in @p path's terrascene_arrays (malloc'd). */
static unsigned char *read_blob(const char *path, const char *name, int *n)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *st = NULL;
    unsigned char *out = NULL;
    *n = 0;
    if (sqlite3_open(path, &db) == SQLITE_OK &&
        sqlite3_prepare_v2(db, "SELECT data FROM terrascene_arrays WHERE name = ?", -1, &st, NULL) == SQLITE_OK) {
        sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
        if (sqlite3_step(st) == SQLITE_ROW) {
            *n = sqlite3_column_bytes(st, 0);
            out = malloc((size_t)*n + 1);
            if (out)
                memcpy(out, sqlite3_column_blob(st, 0), (size_t)*n);
        }
    }
    sqlite3_finalize(st);
    sqlite3_close(db);
    return out;
}

/* Replace array @p name's bytes (@p n) and value count in @p path. */
static int write_blob(const char *path, const char *name, const unsigned char *data, int n, int count)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *st = NULL;
    int ok = 0;
    if (sqlite3_open(path, &db) == SQLITE_OK &&
        sqlite3_prepare_v2(db, "UPDATE terrascene_arrays SET data = ?, count = ? WHERE name = ?", -1, &st, NULL) ==
            SQLITE_OK) {
        sqlite3_bind_blob(st, 1, data, n, SQLITE_TRANSIENT);
        sqlite3_bind_int(st, 2, count);
        sqlite3_bind_text(st, 3, name, -1, SQLITE_STATIC);
        ok = sqlite3_step(st) == SQLITE_DONE && sqlite3_changes(db) == 1;
    }
    sqlite3_finalize(st);
    sqlite3_close(db);
    return ok;
}

static int same_render_method(trs_ctx *ctx, trs_scene *a, trs_scene *b, int method)
{
    uint8_t *a1 = NULL, *a2 = NULL;
    int64_t *f1 = NULL, *f2 = NULL;
    float *z1 = NULL, *z2 = NULL;
    int same = render(ctx, a, 96, 64, NULL, method, &a1, &f1, &z1) == TRS_OK &&
               render(ctx, b, 96, 64, NULL, method, &a2, &f2, &z2) == TRS_OK &&
               !memcmp(a1, a2, 96 * 64 * 4) && !memcmp(f1, f2, 96 * 64 * 8) && !memcmp(z1, z2, 96 * 64 * 4);
    free3(a1, f1, z1);
    free3(a2, f2, z2);
    return same;
}

static int same_render(trs_ctx *ctx, trs_scene *a, trs_scene *b)
{
    return same_render_method(ctx, a, b, TRS_MAP_FLATTEN);
}

TEST(scene_file_render_bvh_is_the_built_tree_and_is_taken_over)
{
    trs_ctx *ctx;
    trs_scene *s, *l = NULL;
    char path[300];
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    snprintf(path, sizeof path, "%s/scene_bvh.gpkg", g_dir);
    CHECK_MSG(trs_scene_save(ctx, s, path, NULL) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_MSG(trs_scene_load(ctx, path, NULL, &l) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK(l && l->bvh_stored && l->bvh_stored_exag == 1.0);
    CHECK(same_render(ctx, s, l));
    /* the render took the stored tree over; it is the tree the built scene's
     * render made for itself, node for node */
    CHECK(l && !l->bvh_stored && l->rcache && l->rcache->bvh);
    if (l && l->rcache && s->rcache) {
        const bvh *x = s->rcache->bvh, *y = l->rcache->bvh;
        CHECK(x->nnodes == y->nnodes && x->nblocks == y->nblocks && x->ntris == y->ntris);
        CHECK(x->nnodes == y->nnodes && !memcmp(x->nodes, y->nodes, x->nnodes * sizeof *x->nodes));
        CHECK(x->nblocks == y->nblocks && !memcmp(x->blocks, y->blocks, x->nblocks * sizeof *x->blocks));
    }
    trs_scene_destroy(l);
    /* another exaggeration: the stored tree (for 1) is not used, and the
     * render is still the built scene's */
    l = NULL;
    CHECK(trs_scene_load(ctx, path, NULL, &l) == TRS_OK);
    if (l) {
        trs_render_opts ro;
        trs_render_opts_init(&ro);
        ro.exaggeration = 3;
        CHECK(trs_scene_prepare_render_opts(ctx, l, &ro, NULL) == TRS_OK);
        CHECK(l->bvh_stored != NULL && l->rcache && l->rcache->exag == 3);
    }
    trs_scene_destroy(l);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_file_render_bvh_of_another_layout_damaged_or_stale_is_built_again)
{
    trs_ctx *ctx;
    trs_scene *s, *l;
    char path[300], log[2048];
    unsigned char *blob, *bad;
    int n, v;
    static const char *const want[4] = {"version 99", "damaged", "damaged", "another TIN"};
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    snprintf(path, sizeof path, "%s/scene_bvh_bad.gpkg", g_dir);
    CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
    blob = read_blob(path, "render_bvh", &n);
    CHECK(blob != NULL && n > 200);
    trs_ctx_set_log(ctx, log_keep, log);
    for (v = 0; blob && v < 4; v++) {
        int nb = n;
        CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
        bad = malloc((size_t)n);
        memcpy(bad, blob, (size_t)n);
        if (v == 0) { /* the layout version word (after the 8-byte magic) */
            uint64_t ver = 99;
            memcpy(bad + 8, &ver, 8);
        } else if (v == 1) {
            bad[n - 5] ^= 0x40; /* a bit of the last leaf block */
        } else if (v == 2) {
            nb = n - 16; /* truncated */
        }
        if (v == 3) { /* another TIN: one vertex moved 1 cm */
            int nx;
            unsigned char *xyz = read_blob(path, "tin_xyz", &nx);
            double z;
            CHECK(xyz != NULL && nx >= 24);
            memcpy(&z, xyz + 16, 8);
            z += 0.01;
            memcpy(xyz + 16, &z, 8);
            CHECK(xyz && write_blob(path, "tin_xyz", xyz, nx, nx / 8));
            free(xyz);
            { /* as in a file without the arrays' checksums (those refuse the moved vertex) */
                sqlite3 *db = NULL;
                CHECK(sqlite3_open(path, &db) == SQLITE_OK);
                CHECK(sqlite3_exec(db, "DELETE FROM terrascene_settings WHERE key = 'hash_tin_xyz'", NULL, NULL,
                                   NULL) == SQLITE_OK);
                sqlite3_close(db);
            }
        } else {
            CHECK(write_blob(path, "render_bvh", bad, nb, nb));
        }
        free(bad);
        log[0] = '\0';
        l = NULL;
        CHECK_MSG(trs_scene_load(ctx, path, NULL, &l) == TRS_OK, "variant %d: %s", v, trs_ctx_errmsg(ctx));
        CHECK_MSG(strstr(log, "render BVH") && strstr(log, want[v]) && strstr(log, path), "variant %d: %s", v, log);
        CHECK(l && !l->bvh_stored);
        if (l && v < 3)
            CHECK_MSG(same_render(ctx, s, l), "variant %d", v); /* built again: the same image */
        trs_scene_destroy(l);
    }
    free(blob);
    /* a file written before the BVH, the texture pixels and the arrays'
     * checksums were kept (the rows removed): loaded without a word, the tree built and the images
     * read at the render, the same image */
    CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
    {
        sqlite3 *db = NULL;
        CHECK(sqlite3_open(path, &db) == SQLITE_OK);
        CHECK(sqlite3_exec(db,
                           "DELETE FROM terrascene_arrays WHERE name = 'render_bvh' OR name LIKE 'texture_%';"
                           "DELETE FROM terrascene_settings WHERE key LIKE 'texture_%' OR key LIKE 'render_bvh%' "
                           "OR key LIKE 'hash_%'",
                           NULL, NULL, NULL) == SQLITE_OK);
        sqlite3_close(db);
    }
    log[0] = '\0';
    l = NULL;
    CHECK_MSG(trs_scene_load(ctx, path, NULL, &l) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK_MSG(!strstr(log, "render BVH"), "%s", log);
    CHECK(l && !l->bvh_stored && l->ntex == 3 && !l->tex_img[0].rgba && !l->tex_img[1].rgba);
    if (l)
        CHECK(same_render(ctx, s, l));
    trs_scene_destroy(l);
    /* and the current file keeps the pixels of the rows the render shows */
    CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
    l = NULL;
    CHECK(trs_scene_load(ctx, path, NULL, &l) == TRS_OK);
    if (l) {
        size_t i, kept = 0;
        for (i = 0; i < l->ntex; i++)
            kept += l->tex_img[i].rgba != NULL && l->tex_img[i].w == 16 && l->tex_img[i].h == 16;
        CHECK(kept >= 1);
    }
    trs_scene_destroy(l);
    trs_ctx_set_log(ctx, NULL, NULL);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(bvh_deserialise_refuses_references_out_of_range)
{
    trs_ctx *ctx;
    bvh b, *out = (bvh *)1;
    bvh_node4 nodes[2];
    bvh_tri4 blk[1];
    void *data = NULL;
    size_t n = 0;
    char why[200];
    int k;
    trs_ctx_create(&ctx);
    memset(&b, 0, sizeof b);
    memset(nodes, 0, sizeof nodes);
    memset(blk, 0, sizeof blk);
    for (k = 0; k < 4; k++)
        blk[0].id[k] = k < 3 ? k : -1;
    nodes[0].child[0] = 1;
    nodes[0].child[1] = ~0;
    nodes[1].child[0] = ~0;
    b.nnodes = 2;
    b.nblocks = 1;
    b.ntris = 3;
    b.nodes = nodes;
    b.blocks = blk;
    /* a good one first (the control) */
    CHECK(bvh_io_serialise(ctx, &b, 42, &data, &n) == TRS_OK);
    CHECK(bvh_io_deserialise(ctx, data, n, 42, 3, &out, why, sizeof why) == TRS_OK && out);
    bvh_destroy(out);
    CHECK(bvh_io_deserialise(ctx, data, n, 43, 3, &out, why, sizeof why) == BVH_IO_STALE && !out);
    trs_mfree(data);
    nodes[1].child[1] = 1; /* a cycle: a child not after its parent */
    CHECK(bvh_io_serialise(ctx, &b, 42, &data, &n) == TRS_OK);
    CHECK(bvh_io_deserialise(ctx, data, n, 42, 3, &out, why, sizeof why) == BVH_IO_DAMAGED && !out);
    CHECK(strstr(why, "child") != NULL);
    trs_mfree(data);
    nodes[1].child[1] = ~1; /* a leaf block that does not exist */
    CHECK(bvh_io_serialise(ctx, &b, 42, &data, &n) == TRS_OK);
    CHECK(bvh_io_deserialise(ctx, data, n, 42, 3, &out, why, sizeof why) == BVH_IO_DAMAGED && !out);
    trs_mfree(data);
    nodes[1].child[1] = 0;
    blk[0].id[3] = 3; /* a triangle that does not exist */
    CHECK(bvh_io_serialise(ctx, &b, 42, &data, &n) == TRS_OK);
    CHECK(bvh_io_deserialise(ctx, data, n, 42, 3, &out, why, sizeof why) == BVH_IO_DAMAGED && !out);
    CHECK(strstr(why, "triangle") != NULL);
    trs_mfree(data);
    trs_ctx_destroy(ctx);
}

TEST(scene_load_survives_every_allocation_failure)
{
    trs_ctx *ctx;
    trs_scene *s, *l = NULL;
    char path[300];
    long n, count;
    int fails = 0, rc;
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    snprintf(path, sizeof path, "%s/scene_af.gpkg", g_dir);
    CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK(trs_scene_load(ctx, path, NULL, &l) == TRS_OK);
    count = trs_debug_fail_alloc_after(-1);
    trs_scene_destroy(l);
    CHECK(count > 10);
    for (n = 0; n < count; n++) {
        l = (trs_scene *)1;
        trs_debug_fail_alloc_after(n);
        rc = trs_scene_load(ctx, path, NULL, &l);
        trs_debug_fail_alloc_after(-1);
        if (rc != TRS_OK) {
            fails++;
            CHECK(l == NULL);
            CHECK_MSG(rc == TRS_ERR_NOMEM, "allocation %ld: %d %s", n, rc, trs_ctx_errmsg(ctx));
        } else {
            trs_scene_destroy(l);
        }
    }
    CHECK(fails > count / 2);
    /* and the save: never a half-written file in place */
    for (n = 0; n < 400; n += 7) {
        trs_debug_fail_alloc_after(n);
        rc = trs_scene_save(ctx, s, path, NULL);
        trs_debug_fail_alloc_after(-1);
        CHECK(rc == TRS_OK || rc == TRS_ERR_NOMEM || rc == TRS_ERR_IO);
    }
    l = NULL;
    CHECK(trs_scene_load(ctx, path, NULL, &l) == TRS_OK); /* the last good file is there */
    trs_scene_destroy(l);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_load_refuses_what_is_not_a_scene_file)
{
    trs_ctx *ctx;
    trs_scene *l = (trs_scene *)1;
    char path[300];
    FILE *f;
    trs_ctx_create(&ctx);
    snprintf(path, sizeof path, "%s/not_a_scene.gpkg", g_dir);
    f = fopen(path, "wb");
    CHECK(f != NULL);
    if (f) {
        fputs("hello", f);
        fclose(f);
    }
    CHECK_EQ_INT(trs_scene_load(ctx, path, NULL, &l), TRS_ERR_IO);
    CHECK(l == NULL && strstr(trs_ctx_errmsg(ctx), "not_a_scene.gpkg") != NULL);
    CHECK_EQ_INT(trs_scene_load(ctx, NULL, NULL, &l), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_scene_save(ctx, NULL, path, NULL), TRS_ERR_MISUSE);
    trs_ctx_destroy(ctx);
}

/* Over 2 MB of arrays the load reads about half of them (the largest, the
 * mapping's uv here) on a second thread and connection, and the render BVH
 * on a third: what comes back is what was saved, bit for bit, the tree
 * is taken over and renders the same image; a damaged array read beside
 * those threads fails the load naming it and the file (and, under ASan,
 * leaks nothing of what the threads read). */
TEST(scene_file_arrays_read_on_two_threads_are_bit_exact_and_damage_is_named)
{
    trs_ctx *ctx;
    trs_scene *s, *l = NULL;
    trs_scene_load_opts lo;
    char path[300];
    unsigned char *tri;
    int n;
    trs_ctx_create(&ctx);
    s = build_scene_n(ctx, 16000, 1u << TRS_MAP_PROJECTION);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    snprintf(path, sizeof path, "%s/scene_split.gpkg", g_dir);
    CHECK_MSG(trs_scene_save(ctx, s, path, NULL) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    { /* the arrays (the BVH apart) are over the split's 2 MB: the test reads on two threads */
        sqlite3 *db = NULL;
        sqlite3_stmt *st = NULL;
        sqlite3_int64 bytes = 0;
        CHECK(sqlite3_open(path, &db) == SQLITE_OK);
        CHECK(sqlite3_prepare_v2(db, "SELECT sum(length(data)) FROM terrascene_arrays WHERE name <> 'render_bvh'", -1,
                                 &st, NULL) == SQLITE_OK);
        if (sqlite3_step(st) == SQLITE_ROW)
            bytes = sqlite3_column_int64(st, 0);
        sqlite3_finalize(st);
        sqlite3_close(db);
        CHECK_MSG(bytes >= (sqlite3_int64)2 << 20, "%lld bytes", (long long)bytes);
    }
    trs_scene_load_opts_init(&lo);
    lo.methods = 1u << TRS_MAP_PROJECTION;
    CHECK_MSG(trs_scene_load(ctx, path, &lo, &l) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    if (l) {
        const tin_mesh *a = s->tin, *b = l->tin;
        CHECK(b->nv == a->nv && b->nt == a->nt);
        CHECK(!memcmp(a->xyz, b->xyz, 3 * a->nv * sizeof *a->xyz));
        CHECK(!memcmp(a->tri, b->tri, 3 * a->nt * sizeof *a->tri));
        CHECK(!memcmp(a->tri_parcel, b->tri_parcel, a->nt * sizeof *a->tri_parcel));
        trs_uv_view ua, ub;
        CHECK(trs_scene_get_uv(ctx, l, TRS_MAP_FLATTEN, &ub) == TRS_ERR_MISUSE);
        if (trs_scene_get_uv(ctx, s, TRS_MAP_PROJECTION, &ua) == TRS_OK &&
            trs_scene_get_uv(ctx, l, TRS_MAP_PROJECTION, &ub) == TRS_OK) {
            CHECK(!memcmp(ua.uv, ub.uv, 6 * a->nt * sizeof(double)));
            CHECK(!memcmp(ua.tri_component, ub.tri_component, a->nt * sizeof(int32_t)));
        } else {
            CHECK_MSG(0, "%s", trs_ctx_errmsg(ctx));
        }
        CHECK(l->bvh_stored != NULL);
        CHECK(same_render_method(ctx, s, l, TRS_MAP_PROJECTION));
        trs_scene_destroy(l);
        l = NULL;
    }
    /* a triangle naming a vertex past the end */
    tri = read_blob(path, "tin_tri", &n);
    CHECK(tri != NULL && n >= 12);
    if (tri) {
        int32_t bad = (int32_t)s->tin->nv + 5;
        memcpy(tri + 4, &bad, 4);
        CHECK(write_blob(path, "tin_tri", tri, n, n / 4));
        free(tri);
        CHECK_EQ_INT(trs_scene_load(ctx, path, &lo, &l), TRS_ERR_IO);
        CHECK(l == NULL);
        CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "tin_tri does not match its checksum") && strstr(trs_ctx_errmsg(ctx), path), "%s",
                  trs_ctx_errmsg(ctx));
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_load_refuses_an_array_that_no_longer_matches_its_checksum)
{
    /* a flipped byte in an array (here a vertex's x, one bit of its
     * exponent) loaded silently and rendered another image; each array
     * now has a checksum (setting hash_<name>) */
    static const char *const names[3] = {"tin_xyz", "tin_tri_parcel", "parcel_fid"};
    trs_ctx *ctx;
    trs_scene *s, *l;
    char path[300];
    int k;
    trs_ctx_create(&ctx);
    s = build_scene(ctx);
    CHECK(s != NULL);
    snprintf(path, sizeof path, "%s/scene_flipped.gpkg", g_dir);
    for (k = 0; s && k < 3; k++) {
        int n = 0;
        unsigned char *b;
        CHECK(trs_scene_save(ctx, s, path, NULL) == TRS_OK);
        b = read_blob(path, names[k], &n);
        CHECK(b != NULL && n >= 8);
        if (!b)
            continue;
        b[7] ^= 0x01;
        CHECK(write_blob(path, names[k], b, n, k == 0 ? n / 8 : k == 1 ? n / 4 : n / 8));
        free(b);
        l = (trs_scene *)1;
        CHECK_EQ_INT(trs_scene_load(ctx, path, NULL, &l), TRS_ERR_IO);
        CHECK_MSG(l == NULL && strstr(trs_ctx_errmsg(ctx), names[k]) && strstr(trs_ctx_errmsg(ctx), "checksum") &&
                      strstr(trs_ctx_errmsg(ctx), "scene_flipped.gpkg"),
                  "%s: %s", names[k], trs_ctx_errmsg(ctx));
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    char tmpl[] = "/tmp/trs_scenefile_XXXXXX";
    char cmd[400];
    if (!mkdtemp(tmpl))
        return 1;
    snprintf(g_dir, sizeof g_dir, "%s", tmpl);
    RUN(sha256_matches_the_fips_examples);
    RUN(scene_file_round_trip_is_bit_exact);
    RUN(render_window_is_the_whole_frames_sub_rectangle);
    RUN(scene_file_render_bvh_is_the_built_tree_and_is_taken_over);
    RUN(scene_file_render_bvh_of_another_layout_damaged_or_stale_is_built_again);
    RUN(bvh_deserialise_refuses_references_out_of_range);
    RUN(scene_load_survives_every_allocation_failure);
    RUN(scene_load_refuses_what_is_not_a_scene_file);
    RUN(scene_file_arrays_read_on_two_threads_are_bit_exact_and_damage_is_named);
    RUN(scene_load_refuses_an_array_that_no_longer_matches_its_checksum);
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", g_dir);
    return tcheck_summary("scenefile");
}
