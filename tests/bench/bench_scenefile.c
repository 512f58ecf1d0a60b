/* bench_scenefile.c - scene files: what `render --scene` adds to the ray
 * casting.  A terrain of TRS_BENCH_POINTS jittered elevation points
 * (default 250000: about 500k TIN triangles) under a 10 x 10 grid of
 * parcels with two crops and RGBA textures is built (projection mapping),
 * saved, and loaded back; the in-process baseline, measured in the same
 * run, is the ray casting alone on the built scene (render state
 * preparation + one 1280 x 800, 4 spp render).  Prints save, load, prepare
 * and render seconds, the scene file's size, and load / ray casting.
 * Then the figure of issue 17: the CLI, `terrascene render --scene
 * S.gpkg -o X.png --stats` (TRS_BENCH_CLI, default build/terrascene; and a
 * baseline build TRS_BENCH_CLI_BASE when set, e.g. the main branch's, run
 * by run interleaved with it), on that DEM scene and on the sample
 * (samples/hilla, built with `terrascene build`): wall time of the whole
 * process (best of 5) against its own render_ms (the ray casting alone,
 * from --stats), the ratio, and whether wall <= 1.1 x render_ms + 0.2 s;
 * the wall broken down into start-up (`terrascene --help`, measured
 * apart), load_ms, prepare_ms, render_ms and the rest (image write, its
 * read-back check, fsyncs, exit), and the figure without the start-up.
 * Never fails on timing.
 * GPL-2.0-or-later. */
#define _GNU_SOURCE
#include "support_wkb.h"
#include "terrascene.h"
#include "trs_internal.h"

#include <fcntl.h>
#include <math.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

static const double E0 = 446000.0, N0 = 3593000.0;

static double now(void) { return trs_now_seconds(); }

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int raycast(trs_ctx *ctx, trs_scene *s, double *prep_s, double *render_s)
{
    trs_render_opts ro;
    trs_camera cam;
    trs_render_buffers b;
    double t0 = now();
    int rc;
    if ((rc = trs_scene_prepare_render(ctx, s, TRS_MAP_PROJECTION)) != TRS_OK)
        return rc;
    *prep_s = now() - t0;
    trs_render_opts_init(&ro);
    ro.method = TRS_MAP_PROJECTION;
    if ((rc = trs_camera_default(ctx, s, (double)ro.width / ro.height, &cam)) != TRS_OK)
        return rc;
    memset(&b, 0, sizeof b);
    b.rgba = malloc((size_t)ro.width * (size_t)ro.height * 4);
    if (!b.rgba)
        return TRS_ERR_NOMEM;
    t0 = now();
    rc = trs_scene_render(ctx, s, &cam, &ro, &b, NULL, NULL, NULL);
    *render_s = now() - t0;
    free(b.rgba);
    return rc;
}

/* One CLI run: wall seconds of the process, and the --stats figures
 * (render_ms, load_ms, prepare_ms) it printed; 0 on success. */
static int cli_run(char *const argv[], const char *errfile, double *wall, double st[3])
{
    posix_spawn_file_actions_t fa;
    pid_t pid;
    int status = 0;
    double t0;
    FILE *f;
    char line[1024];
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 2, errfile, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    t0 = now();
    if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) != 0) {
        posix_spawn_file_actions_destroy(&fa);
        return -1;
    }
    waitpid(pid, &status, 0);
    *wall = now() - t0;
    posix_spawn_file_actions_destroy(&fa);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        return -1;
    st[0] = st[1] = st[2] = -1;
    f = fopen(errfile, "r");
    while (f && fgets(line, sizeof line, f)) {
        const char *k[3] = {"\"render_ms\": ", "\"load_ms\": ", "\"prepare_ms\": "};
        int i;
        for (i = 0; i < 3; i++) {
            const char *p = strstr(line, k[i]);
            if (p)
                st[i] = strtod(p + strlen(k[i]), NULL);
        }
    }
    if (f)
        fclose(f);
    return st[0] >= 0 ? 0 : -1;
}

/** Runs of each CLI per figure (best by wall). */
#define BENCH_CLI_REPS 5

/* Wall seconds of `CLI --help` (the process start-up: the shared
 * libraries loaded and relocated, nothing read), 0 on success. */
static int cli_startup(const char *cli, const char *dir, double *wall)
{
    char err[400];
    char *argv[3];
    posix_spawn_file_actions_t fa;
    pid_t pid;
    int status = 1;
    double t0;
    snprintf(err, sizeof err, "%s/help.out", dir);
    argv[0] = (char *)cli;
    argv[1] = "--help";
    argv[2] = NULL;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, err, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    t0 = now();
    if (posix_spawn(&pid, cli, &fa, NULL, argv, environ) == 0)
        waitpid(pid, &status, 0);
    *wall = now() - t0;
    posix_spawn_file_actions_destroy(&fa);
    unlink(err);
    return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : -1;
}

typedef struct cli_best {
    const char *cli;
    double wall, st[3], startup; /* best wall, its --stats (render, load, prepare ms), best start-up */
    int failed;
} cli_best;

/* `render --scene` of @p scene by each of @p ncli CLIs, interleaved run by
 * run (a shared machine's load hits all alike), best of BENCH_CLI_REPS by
 * wall; prints the figure of each with its breakdown. */
static void cli_figure(cli_best *cb, int ncli, const char *what, const char *scene, const char *method,
                       const char *dir)
{
    char out[400], err[400];
    char *argv[12];
    int rep, n = 0, c;
    snprintf(out, sizeof out, "%s/cli.png", dir);
    snprintf(err, sizeof err, "%s/cli.err", dir);
    argv[n++] = NULL;
    argv[n++] = "render";
    argv[n++] = "--scene";
    argv[n++] = (char *)scene;
    argv[n++] = "-o";
    argv[n++] = out;
    argv[n++] = "--stats";
    if (method) {
        argv[n++] = "--method";
        argv[n++] = (char *)method;
    }
    argv[n] = NULL;
    for (c = 0; c < ncli; c++) {
        cb[c].wall = INFINITY;
        cb[c].failed = 0;
    }
    for (rep = 0; rep < BENCH_CLI_REPS; rep++)
        for (c = 0; c < ncli; c++) {
            double wall, st[3];
            if (cb[c].failed)
                continue;
            argv[0] = (char *)cb[c].cli;
            if (cli_run(argv, err, &wall, st) != 0) {
                cb[c].failed = 1;
                continue;
            }
            if (wall < cb[c].wall) {
                cb[c].wall = wall;
                memcpy(cb[c].st, st, sizeof st);
            }
        }
    printf("  %s:\n", what);
    for (c = 0; c < ncli; c++) {
        double r = cb[c].st[0] / 1000, l = cb[c].st[1] / 1000, p = cb[c].st[2] / 1000, target = 1.1 * r + 0.2;
        double rest = cb[c].wall - cb[c].startup - l - p - r;
        if (cb[c].failed) {
            printf("    %s: `render --scene` failed (see a run by hand)\n", cb[c].cli);
            continue;
        }
        printf("    %s: render --scene wall %.3f s = start-up %.3f + load %.3f + prepare %.3f + ray casting "
               "(render_ms) %.3f + rest %.3f (image write, its read-back check, fsyncs, exit); best of %d\n"
               "      wall / ray casting %.2f; target wall <= 1.1 x ray casting + 0.2 s = %.3f s: %s (margin %.3f s); "
               "without the start-up: %.3f s: %s\n",
               cb[c].cli, cb[c].wall, cb[c].startup, l, p, r, rest, BENCH_CLI_REPS, cb[c].wall / r, target,
               cb[c].wall <= target ? "met" : "NOT met", target - cb[c].wall, cb[c].wall - cb[c].startup,
               cb[c].wall - cb[c].startup <= target ? "met" : "NOT met");
    }
    unlink(out);
    unlink(err);
}

/* The sample built with the (first) CLI, then its render --scene figure. */
static void cli_sample(cli_best *cb, int ncli, const char *dir)
{
    char scene[400], err[400];
    char *argv[] = {(char *)cb[ncli - 1].cli, "build", "--parcels", "samples/hilla/parcels.gpkg", "--elevation",
                    "samples/hilla/elevation.gpkg", "--textures", "samples/hilla/textures.csv", "--quiet", "-o",
                    scene, NULL};
    posix_spawn_file_actions_t fa;
    pid_t pid;
    int status = 1;
    snprintf(scene, sizeof scene, "%s/hilla.gpkg", dir);
    snprintf(err, sizeof err, "%s/build.err", dir);
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 2, err, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) == 0)
        waitpid(pid, &status, 0);
    posix_spawn_file_actions_destroy(&fa);
    unlink(err);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        printf("  sample: `%s build` failed\n", argv[0]);
        return;
    }
    cli_figure(cb, ncli, "sample (samples/hilla, 1280 x 800, 4 spp)", scene, NULL, dir);
    unlink(scene);
}

/* The CLIs to compare: TRS_BENCH_CLI_BASE (a baseline build, e.g. the main
 * branch's, when set and runnable) and TRS_BENCH_CLI; their start-up
 * measured interleaved, best of BENCH_CLI_REPS.  The number of CLIs. */
static int cli_list(cli_best cb[2], const char *cli, const char *dir)
{
    const char *base = getenv("TRS_BENCH_CLI_BASE");
    int n = 0, rep, c;
    memset(cb, 0, 2 * sizeof *cb);
    if (base && *base && access(base, X_OK) == 0)
        cb[n++].cli = base;
    cb[n++].cli = cli;
    for (c = 0; c < n; c++)
        cb[c].startup = INFINITY;
    for (rep = 0; rep < BENCH_CLI_REPS; rep++)
        for (c = 0; c < n; c++) {
            double w;
            if (cli_startup(cb[c].cli, dir, &w) == 0 && w < cb[c].startup)
                cb[c].startup = w;
        }
    for (c = 0; c < n; c++)
        if (!isfinite(cb[c].startup))
            cb[c].startup = 0;
    return n;
}

int main(void)
{
    const char *env = getenv("TRS_BENCH_POINTS");
    size_t npts = env ? (size_t)strtoul(env, NULL, 10) : 250000, i;
    static const char *const veg[] = {"corn", "wheat"};
    static const int64_t tex_ids[2] = {1, 2};
    char tex_path[2][300];
    const char *tex_pp[2];
    const char *cli = getenv("TRS_BENCH_CLI") ? getenv("TRS_BENCH_CLI") : "build/terrascene";
    double side = 2000.0, *pts = NULL, *areas = NULL;
    unsigned seed = 7;
    trs_ctx *ctx = NULL;
    trs_scene *s = NULL, *l = NULL;
    trs_run_opts run;
    wkbbuf wb[100];
    const unsigned char *w[100];
    size_t sz[100];
    int64_t fid[100];
    char dir[] = "/tmp/trs_bench_scenefile_XXXXXX", path[300];
    double t0, save_s, load_s, p0, r0, p1, r1;
    struct stat st;
    int k, rc = 1;
    if (npts < 1000)
        npts = 1000;
    if (!mkdtemp(dir))
        return 1;
    snprintf(path, sizeof path, "%s/scene.gpkg", dir);
    memset(wb, 0, sizeof wb);
    trs_ctx_create(&ctx);
    for (k = 0; k < 100; k++) { /* 10 x 10 parcels of 180 m with 20 m lanes */
        double x0 = E0 + 100 + 180.0 * (k % 10), y0 = N0 + 100 + 180.0 * (k / 10);
        double q[8] = {x0, y0, x0 + 160, y0, x0 + 160, y0 + 160, x0, y0 + 160};
        const double *r[1] = {q};
        int n[1] = {4};
        wkb_polygon(&wb[k], 1, n, r);
        w[k] = wb[k].p;
        sz[k] = wb[k].n;
        fid[k] = k + 1;
    }
    areas = calloc(200, sizeof *areas);
    for (k = 0; k < 200; k++) { /* mixed parcels: the larger area picks the texture */
        seed = seed * 1103515245u + 12345u;
        areas[k] = (double)(seed >> 8 & 0xffff);
    }
    pts = malloc(npts * 3 * sizeof *pts);
    if (!areas || !pts || trs_scene_create(ctx, NULL, &s) != TRS_OK ||
        trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 100, w, sz, fid, 2, veg, areas, 2 * sizeof(double)) != TRS_OK)
        goto fail;
    for (k = 0; k < 2; k++) { /* 512 x 512 RGBA textures, a tenth of the texels half transparent */
        uint8_t *img = malloc(512 * 512 * 4);
        size_t t;
        if (!img)
            goto fail;
        for (t = 0; t < 512 * 512; t++) {
            seed = seed * 1103515245u + 12345u;
            img[4 * t] = (uint8_t)(80 + 60 * k + (seed >> 20 & 63));
            img[4 * t + 1] = (uint8_t)(120 - 30 * k + (seed >> 14 & 63));
            img[4 * t + 2] = (uint8_t)(40 + (seed >> 26 & 31));
            img[4 * t + 3] = (uint8_t)((seed >> 9) % 10 ? 255 : 128);
        }
        snprintf(tex_path[k], sizeof tex_path[k], "%s/%s.png", dir, veg[k]);
        tex_pp[k] = tex_path[k];
        rc = trs_image_write(ctx, tex_path[k], 512, 512, 4, img, 0);
        free(img);
        if (rc != TRS_OK)
            goto fail;
    }
    rc = 1;
    if (trs_scene_set_textures(ctx, s, 2, tex_ids, veg, tex_pp) != TRS_OK)
        goto fail;
    for (i = 0; i < npts; i++) {
        double u, v;
        seed = seed * 1103515245u + 12345u;
        u = (double)(seed >> 8 & 0xffffff) / 16777215.0;
        seed = seed * 1103515245u + 12345u;
        v = (double)(seed >> 8 & 0xffffff) / 16777215.0;
        pts[3 * i] = E0 + side * u;
        pts[3 * i + 1] = N0 + side * v;
        pts[3 * i + 2] = 30 + 0.02 * side * u + 3 * sin(side * v / 90.0) * cos(side * u / 130.0);
    }
    if (trs_scene_add_points(ctx, s, "EPSG:32638", npts, pts, 3 * sizeof(double)) != TRS_OK)
        goto fail;
    trs_run_opts_init(&run);
    run.select = 1;
    run.methods = 1u << TRS_MAP_PROJECTION;
    run.prepare = 0;
    if (trs_scene_run(ctx, s, &run, NULL, NULL) != TRS_OK)
        goto fail;
    t0 = now();
    if (trs_scene_save(ctx, s, path, NULL) != TRS_OK)
        goto fail;
    save_s = now() - t0;
    /* interleaved, best of 3: baseline, load, ray casting on the loaded
     * scene (a shared machine is noisy; CPU seconds are steadier) */
    {
        double bl = INFINITY, bl_cpu = INFINITY, bb = INFINITY, bp = 0, br = 0, lb = INFINITY, lp = 0, lr = 0;
        trs_scene_info info;
        int rep;
        for (rep = 0; rep < 3; rep++) {
            double c0;
            trs_flatten_opts fo;
            trs_scene_destroy(l);
            l = NULL;
            trs_flatten_opts_init(&fo);
            fo.method = TRS_MAP_PROJECTION;
            if (trs_scene_flatten(ctx, s, &fo, NULL, NULL) != TRS_OK) /* drops the render state */
                goto fail;
            if (raycast(ctx, s, &p0, &r0) != TRS_OK)
                goto fail;
            if (p0 + r0 < bb) {
                bb = p0 + r0;
                bp = p0;
                br = r0;
            }
            t0 = now();
            c0 = cpu_now();
            if (trs_scene_load(ctx, path, NULL, &l) != TRS_OK)
                goto fail;
            load_s = now() - t0;
            if (load_s < bl) {
                bl = load_s;
                bl_cpu = cpu_now() - c0;
            }
            if (raycast(ctx, l, &p1, &r1) != TRS_OK)
                goto fail;
            if (p1 + r1 < lb) {
                lb = p1 + r1;
                lp = p1;
                lr = r1;
            }
        }
        trs_scene_get_info(ctx, s, &info);
        stat(path, &st);
        printf("scene file, %zu points, %zu triangles: save %.3f s (%.1f MB); load %.3f s wall, %.3f s CPU (best of "
               "3)\n", npts, info.tin_triangles, save_s, (double)st.st_size / 1e6, bl, bl_cpu);
        printf("  ray casting on the built scene: prepare %.3f s + render %.3f s = %.3f s\n", bp, br, bb);
        printf("  ray casting on the loaded scene: prepare %.3f s + render %.3f s = %.3f s\n", lp, lr, lb);
        printf("  load / ray casting: %.3f (target: load <= 0.1 x ray casting + 0.2 s: %s)\n", bl / bb,
               bl <= 0.1 * bb + 0.2 ? "met" : "NOT met");
    }
    /* the CLI figure: the whole process against its own ray casting */
    trs_scene_destroy(l);
    l = NULL;
    trs_scene_destroy(s);
    s = NULL;
    if (access(cli, X_OK) == 0) {
        cli_best cb[2];
        int ncli = cli_list(cb, cli, dir), c;
        printf("CLI (issue 17's figure; TRS_BENCH_CLI_BASE=%s, runs interleaved):\n",
               ncli > 1 ? cb[0].cli : "(none)");
        for (c = 0; c < ncli; c++)
            printf("  start-up of %s (`--help`, best of %d): %.3f s\n", cb[c].cli, BENCH_CLI_REPS, cb[c].startup);
        cli_figure(cb, ncli, "DEM scene (1280 x 800, 4 spp)", path, "projection", dir);
        cli_sample(cb, ncli, dir);
    } else {
        printf("CLI %s not built: no CLI figure\n", cli);
    }
    rc = 0;
    goto done;
fail:
    fprintf(stderr, "bench_scenefile: %s\n", trs_ctx_errmsg(ctx));
done:
    if (getenv("TRS_BENCH_KEEP")) { /* keep the DEM scene file (and its textures) for a run by hand */
        printf("kept: %s\n", path);
        return rc;
    }
    unlink(path);
    for (k = 0; k < 2; k++) {
        char tp[300];
        snprintf(tp, sizeof tp, "%s/%s.png", dir, veg[k]);
        unlink(tp);
    }
    rmdir(dir);
    for (k = 0; k < 100; k++)
        wkb_free(&wb[k]);
    free(pts);
    free(areas);
    trs_scene_destroy(l);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    return rc;
}
