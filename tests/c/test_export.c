/* test_export.c - trs_scene_export and its format table: a generated scene
 * (UTM coordinates, gentle slope, a two-part parcel, textures written here as
 * PNG) exported as GLB, glTF and OBJ; the GLB container checked by hand
 * (magic, length, chunks, node names); misuse; every allocation of an export
 * failing in turn (no crash, no leak under ASan, the old file kept).
 * GPL-2.0-or-later. */
#include "support_wkb.h"
#include "tcheck.h"
#include "terrascene.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static char dir[] = "/tmp/trs-test-export-XXXXXX";

static const char *pth(const char *name)
{
    static char buf[8][256];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", dir, name);
    return buf[k];
}

static unsigned char *slurp(const char *p, size_t *n)
{
    FILE *f = fopen(p, "rb");
    long len;
    unsigned char *d;
    *n = 0;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    len = ftell(f);
    fseek(f, 0, SEEK_SET);
    d = malloc((size_t)len + 1);
    if (d && fread(d, 1, (size_t)len, f) != (size_t)len) {
        free(d);
        d = NULL;
    }
    fclose(f);
    if (d) {
        d[len] = 0;
        *n = (size_t)len;
    }
    return d;
}

/* Two parcels (fid 7: two squares, a MultiPolygon; fid 9: one square) and a
 * 31 x 31 grid of points over 300 m at UTM coordinates, textures corn/wheat. */
static trs_scene *make_scene(trs_ctx *ctx)
{
    const double x0 = 500000, y0 = 4000000;
    wkbbuf a, b;
    double r1[8] = {x0 + 20, y0 + 20, x0 + 120, y0 + 20, x0 + 120, y0 + 120, x0 + 20, y0 + 120};
    double r2[8] = {x0 + 160, y0 + 20, x0 + 260, y0 + 20, x0 + 260, y0 + 120, x0 + 160, y0 + 120};
    double r3[8] = {x0 + 20, y0 + 160, x0 + 260, y0 + 160, x0 + 260, y0 + 280, x0 + 20, y0 + 280};
    const double *rings1[1] = {r1}, *rings2[1] = {r2}, *rings3[1] = {r3};
    int four = 4;
    const unsigned char *wkb[2];
    size_t sz[2];
    int64_t fid[2] = {7, 9};
    const char *veg[2] = {"corn", "wheat"};
    double areas[4] = {5, 1, 0, 3};
    double *pts = malloc(31 * 31 * 3 * sizeof *pts);
    int64_t ids[2] = {1, 2};
    const char *tv[2] = {"corn", "wheat"};
    const char *tp[2];
    uint8_t img[16 * 16 * 4];
    trs_scene *s = NULL;
    int i, j;
    for (i = 0; i < 16 * 16; i++) {
        img[4 * i] = (uint8_t)(i * 7);
        img[4 * i + 1] = (uint8_t)(255 - i);
        img[4 * i + 2] = 40;
        img[4 * i + 3] = 255;
    }
    tp[0] = pth("corn.png");
    tp[1] = pth("wheat.png");
    CHECK_EQ_INT(trs_image_write(ctx, tp[0], 16, 16, 4, img, 0), TRS_OK);
    CHECK_EQ_INT(trs_image_write(ctx, tp[1], 16, 16, 3, img, 0), TRS_OK);
    memset(&a, 0, sizeof a);
    memset(&b, 0, sizeof b);
    /* MultiPolygon of two squares */
    wkb_u8(&a, 1);
    wkb_u32(&a, 6);
    wkb_u32(&a, 2);
    wkb_polygon(&a, 1, &four, rings1);
    wkb_polygon(&a, 1, &four, rings2);
    wkb_polygon(&b, 1, &four, rings3);
    wkb[0] = a.p;
    wkb[1] = b.p;
    sz[0] = a.n;
    sz[1] = b.n;
    for (j = 0; j < 31; j++)
        for (i = 0; i < 31; i++) {
            double *p = pts + 3 * (j * 31 + i);
            p[0] = x0 + 10.0 * i;
            p[1] = y0 + 10.0 * j;
            p[2] = 50 + 0.05 * p[0] - 0.05 * x0 + 0.02 * (p[1] - y0);
        }
    if (trs_scene_create(ctx, NULL, &s) != TRS_OK ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32633", 2, wkb, sz, fid, 2, veg, areas, 2 * sizeof(double)) ||
        trs_scene_add_points(ctx, s, "EPSG:32633", 31 * 31, pts, 3 * sizeof(double)) ||
        trs_scene_set_textures(ctx, s, 2, ids, tv, tp)) {
        fprintf(stderr, "make_scene: %s\n", trs_ctx_errmsg(ctx));
        trs_scene_destroy(s);
        s = NULL;
    }
    wkb_free(&a);
    wkb_free(&b);
    free(pts);
    return s;
}

static int build(trs_ctx *ctx, trs_scene *s)
{
    trs_flatten_opts fo;
    trs_flatten_opts_init(&fo);
    fo.method = TRS_MAP_PROJECTION;
    return trs_scene_select_textures(ctx, s, NULL) || trs_scene_build_tin(ctx, s, NULL, NULL, NULL) ||
           trs_scene_flatten(ctx, s, &fo, NULL, NULL);
}

static uint32_t u32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

TEST(export_format_table)
{
    trs_export_format_info fi;
    size_t i, n = trs_export_format_count();
    int seen_glb = 0;
    CHECK(n >= 6);
    for (i = 0; i < n; i++) {
        CHECK_EQ_INT(trs_export_format_get(i, &fi), TRS_OK);
        CHECK(fi.name && fi.extension && fi.description && fi.format > 0);
        seen_glb |= !strcmp(fi.name, "glb") && fi.format == TRS_EXPORT_GLB;
    }
    CHECK(seen_glb);
    CHECK_EQ_INT(trs_export_format_get(n, &fi), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_export_format_get(0, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_export_format_from_path("a/b.GLB"), TRS_EXPORT_GLB);
    CHECK_EQ_INT(trs_export_format_from_path("x.gltf"), TRS_EXPORT_GLTF);
    CHECK_EQ_INT(trs_export_format_from_path("x.obj"), TRS_EXPORT_OBJ);
    CHECK_EQ_INT(trs_export_format_from_path("site/"), TRS_EXPORT_WEB);
    CHECK_EQ_INT(trs_export_format_from_path(dir), TRS_EXPORT_WEB);
    CHECK_EQ_INT(trs_export_format_from_path("x.png"), -1);
    CHECK_EQ_INT(trs_export_format_from_path(""), -1);
    CHECK_EQ_INT(trs_export_format_from_path(NULL), -1);
}

TEST(export_glb_container_and_nodes)
{
    trs_ctx *ctx = NULL;
    trs_scene *s;
    unsigned char *d;
    size_t n;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = make_scene(ctx);
    CHECK(s != NULL);
    if (!s) {
        trs_ctx_destroy(ctx);
        return;
    }
    CHECK_EQ_INT(build(ctx, s), TRS_OK);
    /* the main mapping must exist: flatten was not run */
    CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.glb"), NULL, NULL, NULL), TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "flatten") != NULL);
    {
        trs_export_opts eo;
        trs_export_opts_init(&eo);
        eo.method = TRS_MAP_PROJECTION;
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.glb"), &eo, NULL, NULL), TRS_OK);
        d = slurp(pth("a.glb"), &n);
        CHECK(d && n > 28);
        if (d && n > 28) {
            uint32_t jl = u32(d + 12);
            CHECK_EQ_INT(u32(d), 0x46546C67u);
            CHECK_EQ_INT(u32(d + 4), 2);
            CHECK_EQ_INT(u32(d + 8), n);
            CHECK_EQ_INT(u32(d + 16), 0x4E4F534Au);
            CHECK(jl % 4 == 0 && 20 + jl + 8 <= n);
            CHECK_EQ_INT(u32(d + 20 + jl + 4), 0x004E4942u);
            CHECK_EQ_INT(20 + jl + 8 + u32(d + 20 + jl), n);
            d[20 + jl] = 0;
            CHECK(strstr((char *)d + 20, "\"name\":\"parcel_7\"") != NULL);
            CHECK(strstr((char *)d + 20, "\"name\":\"parcel_9\"") != NULL);
            CHECK(strstr((char *)d + 20, "\"name\":\"outside\"") != NULL);
            CHECK(strstr((char *)d + 20, "\"epsg\":32633") != NULL);
            CHECK(strstr((char *)d + 20, "\"surfaces\":2") != NULL); /* the two-part parcel */
            CHECK(strstr((char *)d + 20, "\"mappings\":[\"projection\"]") != NULL);
        }
        free(d);
        /* glTF and OBJ beside */
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("b.gltf"), &eo, NULL, NULL), TRS_OK);
        CHECK(access(pth("b.bin"), F_OK) == 0 && access(pth("b_corn.png"), F_OK) == 0 &&
              access(pth("b_ground.png"), F_OK) == 0);
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("c.obj"), &eo, NULL, NULL), TRS_OK);
        d = slurp(pth("c.mtl"), &n);
        CHECK(d && strstr((char *)d, "map_Kd c_corn.png") && strstr((char *)d, "map_Kd c_ground.png"));
        free(d);
        d = slurp(pth("c.obj"), &n);
        CHECK(d && strstr((char *)d, "g parcel_7_1\n") && strstr((char *)d, "g parcel_7_2\n") &&
              strstr((char *)d, "g parcel_9\n") && strstr((char *)d, "g outside\n"));
        free(d);
        /* misuse */
        CHECK_EQ_INT(trs_scene_export(ctx, NULL, pth("a.glb"), &eo, NULL, NULL), TRS_ERR_MISUSE);
        CHECK_EQ_INT(trs_scene_export(ctx, s, NULL, &eo, NULL, NULL), TRS_ERR_MISUSE);
        CHECK_EQ_INT(trs_scene_export(NULL, s, pth("a.glb"), &eo, NULL, NULL), TRS_ERR_MISUSE);
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.png"), &eo, NULL, NULL), TRS_ERR_MISUSE);
        CHECK(strstr(trs_ctx_errmsg(ctx), "a.png") != NULL);
        eo.format = TRS_EXPORT_OBJ;
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.glb"), &eo, NULL, NULL), TRS_ERR_MISUSE);
        eo.format = TRS_EXPORT_AUTO;
        eo.exaggeration = 0;
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.glb"), &eo, NULL, NULL), TRS_ERR_MISUSE);
        eo.exaggeration = 1;
        eo.method = 5;
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("a.glb"), &eo, NULL, NULL), TRS_ERR_MISUSE);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

static int cancel_at_half(double f, const char *stage, void *user)
{
    (void)stage;
    (void)user;
    return f < 0.5;
}

static void put_old(const char *p)
{
    FILE *f = fopen(p, "w");
    if (f) {
        fputs("old", f);
        fclose(f);
    }
}

static int is_old(const char *p)
{
    size_t len;
    unsigned char *d = slurp(p, &len);
    int ok = d && len == 3 && !memcmp(d, "old", 3);
    free(d);
    return ok;
}

TEST(export_cancel_and_every_allocation_failing_keep_the_old_file)
{
    /* the main file and its sidecars (the MTL, the .bin) all stay as they were */
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_export_opts eo;
    const char *files[3][2] = {{"f.glb", NULL}, {"f.obj", "f.mtl"}, {"f.gltf", "f.bin"}};
    int k, j;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = make_scene(ctx);
    if (!s || build(ctx, s)) {
        CHECK(0);
        trs_scene_destroy(s);
        trs_ctx_destroy(ctx);
        return;
    }
    trs_export_opts_init(&eo);
    eo.method = TRS_MAP_PROJECTION;
    for (k = 0; k < 3; k++) {
        const char *p = pth(files[k][0]);
        long n, i;
        for (j = 0; j < 2; j++)
            if (files[k][j])
                put_old(pth(files[k][j]));
        CHECK_EQ_INT(trs_scene_export(ctx, s, p, &eo, cancel_at_half, NULL), TRS_ERR_CANCELLED);
        for (j = 0; j < 2; j++)
            if (files[k][j])
                CHECK_MSG(is_old(pth(files[k][j])), "%s after a cancel", files[k][j]);
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(trs_scene_export(ctx, s, p, &eo, NULL, NULL), TRS_OK);
        n = trs_debug_fail_alloc_after(-1);
        CHECK(n > 10);
        for (i = 0; i < n; i++) {
            int rc;
            for (j = 0; j < 2; j++)
                if (files[k][j])
                    put_old(pth(files[k][j]));
            trs_debug_fail_alloc_after(i);
            rc = trs_scene_export(ctx, s, p, &eo, NULL, NULL);
            trs_debug_fail_alloc_after(-1);
            if (rc == TRS_OK) /* an allocation whose failure has a fallback */
                continue;
            for (j = 0; j < 2; j++)
                if (files[k][j])
                    CHECK_MSG(is_old(pth(files[k][j])), "%s: allocation %ld failing changed %s", files[k][0], i,
                              files[k][j]);
        }
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(export_texture_given_in_memory)
{
    /* a texture row whose image came through trs_scene_set_texture_rgba (its
     * path unreadable) is embedded from the scene's copy */
    trs_ctx *ctx = NULL;
    trs_scene *s;
    uint8_t px[8 * 4 * 4];
    unsigned char *d;
    size_t n, i;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = make_scene(ctx);
    if (!s) {
        CHECK(0);
        trs_ctx_destroy(ctx);
        return;
    }
    for (i = 0; i < sizeof px; i++)
        px[i] = (uint8_t)(i % 4 == 3 ? 255 : i * 3);
    CHECK_EQ_INT(trs_scene_set_texture_rgba(ctx, s, 1, 8, 4, px, 32), TRS_OK);
    CHECK_EQ_INT(unlink(pth("wheat.png")), 0);
    CHECK_EQ_INT(build(ctx, s), TRS_OK);
    {
        trs_export_opts eo;
        trs_export_opts_init(&eo);
        eo.method = TRS_MAP_PROJECTION;
        CHECK_EQ_INT(trs_scene_export(ctx, s, pth("mem.glb"), &eo, NULL, NULL), TRS_OK);
        CHECK_MSG(1, "%s", trs_ctx_errmsg(ctx));
        d = slurp(pth("mem.glb"), &n);
        CHECK(d != NULL);
        if (d) {
            uint32_t jl = u32(d + 12);
            d[20 + jl] = 0;
            CHECK(strstr((char *)d + 20, "\"name\":\"wheat\"") != NULL);
        }
        free(d);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    if (!mkdtemp(dir))
        return 1;
    RUN(export_format_table);
    RUN(export_glb_container_and_nodes);
    RUN(export_cancel_and_every_allocation_failing_keep_the_old_file);
    RUN(export_texture_given_in_memory);
    {
        char cmd[300];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
        if (system(cmd) != 0)
            fprintf(stderr, "test_export: could not remove %s\n", dir);
    }
    return tcheck_summary("export");
}
