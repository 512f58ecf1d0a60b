/* bench_export.c - exporting a big scene (issue 15 item 5): a TIN of about
 * 2M triangles (a 1001 x 1001 grid of elevation points at UTM coordinates,
 * gentle rolling land, 100 parcels of 290 x 290 m with 10 m gaps, outside
 * land around them), projection texture coordinates, exported by
 * trs_scene_export as GLB, glTF, textured OBJ and the TIN OBJ of `tin -o`
 * (the baseline, same run, interleaved: best of 2).  Prints wall seconds,
 * bytes per triangle and the ratios.  Never fails on timing.
 *
 *   build/bench/bench_export [grid_side]   (default 1001: 2M triangles)
 *   BENCH_EXPORT_KEEP=DIR keeps the last GLB as DIR/bench.glb (to validate it)
 *
 * Public API only.  GPL-2.0-or-later. */
#include "terrascene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static double fsize(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0 ? (double)st.st_size : -1;
}

static void put_u32(unsigned char **p, uint32_t v)
{
    memcpy(*p, &v, 4);
    *p += 4;
}

static void put_f64(unsigned char **p, double v)
{
    memcpy(*p, &v, 8);
    *p += 8;
}

int main(int argc, char **argv)
{
    int side = argc > 1 ? atoi(argv[1]) : 1001;
    const double x0 = 400000, y0 = 3600000, size = 3000;
    const int np = 10; /* parcels per row */
    trs_ctx *ctx = NULL;
    trs_scene *s = NULL;
    trs_scene_info info;
    trs_flatten_opts fo;
    double *pts, t0;
    unsigned char *wkb[100];
    size_t wsz[100];
    int64_t fid[100];
    double areas[100];
    const char *veg[1] = {"corn"};
    char dir[] = "/tmp/trs-bench-export-XXXXXX", path[4][96];
    double best[4] = {1e30, 1e30, 1e30, 1e30}, bytes[4] = {0, 0, 0, 0};
    const char *names[4] = {"scene.glb", "scene.gltf", "scene.obj", "tin.obj"};
    int i, j, k, round;
    if (side < 3)
        side = 3;
    if (trs_ctx_create(&ctx) != TRS_OK || trs_scene_create(ctx, NULL, &s) != TRS_OK || !mkdtemp(dir))
        return 0;
    /* parcels: np x np squares, 10 m apart */
    for (k = 0; k < np * np; k++) {
        double cx = x0 + 150 + (k % np) * 300.0, cy = y0 + 150 + (k / np) * 300.0, h = 145;
        double ring[5][2] = {{cx - h, cy - h}, {cx + h, cy - h}, {cx + h, cy + h}, {cx - h, cy + h}, {cx - h, cy - h}};
        unsigned char *p;
        wsz[k] = 1 + 4 + 4 + 4 + 5 * 16;
        wkb[k] = p = malloc(wsz[k]);
        *p++ = 1;
        put_u32(&p, 3);
        put_u32(&p, 1);
        put_u32(&p, 5);
        for (i = 0; i < 5; i++) {
            put_f64(&p, ring[i][0]);
            put_f64(&p, ring[i][1]);
        }
        fid[k] = k + 1;
        areas[k] = 1000.0 + k;
    }
    if (trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", (size_t)(np * np), (const unsigned char *const *)wkb, wsz, fid,
                                  1, veg, areas, sizeof(double)) != TRS_OK) {
        printf("bench_export: %s\n", trs_ctx_errmsg(ctx));
        return 0;
    }
    pts = malloc((size_t)side * (size_t)side * 3 * sizeof *pts);
    for (j = 0; j < side; j++)
        for (i = 0; i < side; i++) {
            double fx = (double)i / (side - 1), fy = (double)j / (side - 1), *q = pts + 3 * ((size_t)j * side + i);
            q[0] = x0 - 20 + (size + 40) * fx;
            q[1] = y0 - 20 + (size + 40) * fy;
            q[2] = 30 + 20 * sin(5.1 * fx + 1) * cos(4.3 * fy) + 3 * sin(23 * fx * fy);
        }
    t0 = trs_clock_seconds();
    if (trs_scene_add_points(ctx, s, "EPSG:32638", (size_t)side * side, pts, 3 * sizeof(double)) != TRS_OK ||
        trs_scene_build_tin(ctx, s, NULL, NULL, NULL) != TRS_OK) {
        printf("bench_export: %s\n", trs_ctx_errmsg(ctx));
        return 0;
    }
    trs_flatten_opts_init(&fo);
    fo.method = TRS_MAP_PROJECTION;
    fo.scale = TRS_SCALE_METRIC;
    if (trs_scene_flatten(ctx, s, &fo, NULL, NULL) != TRS_OK) {
        printf("bench_export: %s\n", trs_ctx_errmsg(ctx));
        return 0;
    }
    trs_scene_get_info(ctx, s, &info);
    printf("bench_export: %zu parcels, TIN of %zu vertices, %zu triangles (built in %.1f s), to %s\n", info.parcels,
           info.tin_vertices, info.tin_triangles, trs_clock_seconds() - t0, dir);
    for (k = 0; k < 4; k++)
        snprintf(path[k], sizeof path[k], "%s/%s", dir, names[k]);
    for (round = 0; round < 2; round++)
        for (k = 0; k < 4; k++) {
            trs_export_opts eo;
            double t;
            trs_export_opts_init(&eo);
            eo.method = TRS_MAP_PROJECTION;
            eo.format = k == 0 ? TRS_EXPORT_GLB : k == 1 ? TRS_EXPORT_GLTF : k == 2 ? TRS_EXPORT_OBJ : TRS_EXPORT_TIN_OBJ;
            t = trs_clock_seconds();
            if (trs_scene_export(ctx, s, path[k], &eo, NULL, NULL) != TRS_OK)
                printf("  %s: %s\n", names[k], trs_ctx_errmsg(ctx));
            t = trs_clock_seconds() - t;
            if (t < best[k])
                best[k] = t;
            bytes[k] = fsize(path[k]);
            if (k == 1) {
                char bin[128];
                snprintf(bin, sizeof bin, "%s/scene.bin", dir);
                bytes[k] += fsize(bin);
                unlink(bin);
            }
            printf("  round %d  %-10s %6.2f s  %8.1f MB\n", round + 1, names[k], t, bytes[k] / 1048576.0);
            if (k == 0 && round == 1 && getenv("BENCH_EXPORT_KEEP")) {
                char keep[512];
                snprintf(keep, sizeof keep, "%s/bench.glb", getenv("BENCH_EXPORT_KEEP"));
                if (rename(path[k], keep) != 0)
                    printf("  could not keep %s as %s\n", path[k], keep);
            }
            unlink(path[k]);
            if (k == 2) {
                char mtl[128];
                snprintf(mtl, sizeof mtl, "%s/scene.mtl", dir);
                unlink(mtl);
                snprintf(mtl, sizeof mtl, "%s/scene_ground.png", dir);
                unlink(mtl);
            }
        }
    {
        char g[128];
        snprintf(g, sizeof g, "%s/scene_ground.png", dir);
        unlink(g);
    }
    printf("bench_export: GLB %.2f s (goal < 3 s), %.1f bytes per triangle with the ground texture (goal <= 40 + "
           "textures); glTF %.2f s; textured OBJ %.2f s; tin -o .obj (baseline) %.2f s; GLB / baseline = %.2fx\n",
           best[0], bytes[0] / (double)info.tin_triangles, best[1], best[2], best[3], best[0] / best[3]);
    rmdir(dir);
    for (k = 0; k < np * np; k++)
        free(wkb[k]);
    free(pts);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    return 0;
}
