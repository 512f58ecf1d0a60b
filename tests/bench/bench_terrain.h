/* bench_terrain.h - what bench_render.c and bench_embree.c share: the CPU
 * clock, the rolling test terrain and its three cameras.  Header-only
 * (static functions), included by one benchmark each.  GPL-2.0-or-later. */
#ifndef TRS_BENCH_TERRAIN_H
#define TRS_BENCH_TERRAIN_H

#include "terrascene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double bench_cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Rolling terrain of about @p ntri triangles over 3 km at UTM coordinates,
 * texture coordinates of 25 m per repeat; *size_out = 3000 (metres). */
static trs_scene *bench_terrain(trs_ctx *ctx, size_t ntri, double *size_out)
{
    int n = (int)floor(sqrt((double)ntri / 2.0) + 0.5);
    size_t nv = (size_t)(n + 1) * (size_t)(n + 1), nt = 2 * (size_t)n * (size_t)n, v;
    double *xyz = malloc(nv * 3 * sizeof *xyz), *uv = malloc(nv * 2 * sizeof *uv);
    int32_t *tri = malloc(nt * 3 * sizeof *tri);
    const double size = 3000, x0 = 400000, y0 = 3600000;
    trs_scene *s = NULL;
    int i, j;
    if (!xyz || !uv || !tri) {
        fprintf(stderr, "bench: out of memory (%zu triangles)\n", nt);
        free(xyz);
        free(uv);
        free(tri);
        return NULL;
    }
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            double fx = (double)i / n, fy = (double)j / n;
            v = (size_t)j * (size_t)(n + 1) + (size_t)i;
            xyz[3 * v] = x0 + size * fx;
            xyz[3 * v + 1] = y0 + size * fy;
            xyz[3 * v + 2] = 30 + 60 * sin(5.1 * fx + 1) * cos(4.3 * fy) + 15 * sin(23 * fx * fy) +
                             4 * sin(61 * fx + 3 * sin(47 * fy));
            uv[2 * v] = size * fx / 25.0; /* 25 m per repeat */
            uv[2 * v + 1] = size * fy / 25.0;
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            int32_t *t = tri + 6 * ((size_t)j * (size_t)n + (size_t)i);
            t[0] = a, t[1] = b, t[2] = d;
            t[3] = a, t[4] = d, t[5] = c;
        }
    if (trs_scene_create_from_mesh(ctx, nv, xyz, nt, tri, uv, &s) != TRS_OK)
        fprintf(stderr, "bench: %s\n", trs_ctx_errmsg(ctx));
    free(xyz);
    free(uv);
    free(tri);
    *size_out = size;
    return s;
}

/* The three cameras: cams[0] the default view of the whole terrain,
 * cams[1] a frame-filling oblique view, cams[2] a horizon view a few tens
 * of metres above the hills. */
static void bench_cameras(trs_ctx *ctx, trs_scene *s, double size, double aspect, trs_camera cams[3])
{
    double t1[3] = {400000 + 0.5 * size, 3600000 + 0.5 * size, 40};
    double t2[3] = {400000 + 0.5 * size, 3600000 + 0.35 * size, 60};
    trs_camera_default(ctx, s, aspect, &cams[0]);
    trs_camera_orbit(ctx, s, t1, 200, 55, 0.5 * size, 45, &cams[1]);
    trs_camera_orbit(ctx, s, t2, 200, 84, 0.45 * size, 50, &cams[2]);
    cams[2].pos[2] = 130;
}

#endif
