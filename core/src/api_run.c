/* api_run.c - the stage runner: one call that builds what a render needs
 * (selection, TIN, each mapping, the prepared render state) with one
 * progress callback.  The stages stay public (trs_scene_select_textures,
 * trs_scene_build_tin, trs_scene_flatten, trs_scene_prepare_render); the
 * runner only calls them in order and splits [0, 1] between them by their
 * expected cost, re-splitting what is left after each stage with what it
 * then knows (after the TIN: the triangle counts).  GPL-2.0-or-later. */
#include "scene.h"
#include "tin.h"

#include <math.h>
#include <string.h>
#include <sys/stat.h>

/* Stage costs in seconds per item, measured on the sample and on a DEM
 * scene (2-core machine, after the adaptive DEM triangulation and the
 * converged flattening; tests/plugin/test_plugin_headless.py checks the
 * split against elapsed time).  Only their ratios matter. */
/** Selection: reading one texture image (the check reads them all), a
 *  fixed part and a part per byte of the image file (decoding). */
#define RUN_COST_SELECT_PER_ROW 0.002
#define RUN_COST_SELECT_PER_FILE_BYTE 2.5e-8
/** TIN: per elevation point, per DEM cell, per parcel boundary vertex. */
#define RUN_COST_TIN_PER_POINT 3e-6
#define RUN_COST_TIN_PER_CELL 4.5e-7
#define RUN_COST_TIN_PER_RING_VERTEX 3e-6
/** Triangles expected per elevation point / DEM cell before the TIN exists
 *  (a DEM is simplified to its tolerance: a few per cent of its cells). */
#define RUN_TRIS_PER_POINT 2.2
#define RUN_TRIS_PER_CELL 0.05
/** Flattening (fast marching + MDS + ARAP to convergence) per parcel
 *  triangle and per parcel (its parts' fixed cost); the projection per
 *  triangle. */
#define RUN_COST_FLATTEN_PER_TRI 2e-6
#define RUN_COST_FLATTEN_PER_PARCEL 2e-4
#define RUN_COST_PROJECTION_PER_TRI 1e-7
/** Preparing the render state (BVH, shading records) per triangle and mapping. */
#define RUN_COST_PREPARE_PER_TRI 8e-7
/** ... and per texture image (mipmaps). */
#define RUN_COST_PREPARE_PER_TEXTURE 0.005
/** Rendering: per primary ray (textured, lit, both threads of the machine
 *  the costs were measured on), and the extra share of shadow rays. */
#define RUN_COST_RENDER_PER_RAY 6e-8
#define RUN_COST_SHADOW_FACTOR 0.8
/** A floor for every stage so that none gets an empty range. */
#define RUN_COST_MIN 1e-3

TRS_API void trs_run_opts_init(trs_run_opts *o)
{
    if (!o)
        return;
    memset(o, 0, sizeof *o);
    o->select = 1;
    o->methods = 1u << TRS_MAP_FLATTEN;
    o->prepare = 1;
}

/* maps a stage's [0, 1] into [lo, hi] of the caller's callback */
typedef struct run_sub {
    trs_progress_fn fn;
    void *user;
    double lo, hi;
} run_sub;

static int sub_cb(double f, const char *stage, void *u)
{
    run_sub *s = u;
    f = f < 0 ? 0 : f > 1 ? 1 : f;
    return s->fn ? s->fn(s->lo + (s->hi - s->lo) * f, stage, s->user) : 1;
}

enum { ST_SELECT, ST_TIN, ST_FLATTEN, ST_PROJECTION, ST_PREPARE, ST_N };

/* expected seconds of each stage still to run, from what the scene holds */
static void costs(const trs_scene *s, const int run[ST_N], int nmethods, double c[ST_N])
{
    double cells = s->dem ? (double)s->dem->w * (double)s->dem->h : 0;
    double pts = (double)s->npoints + 3.0 * (double)s->ntin_in;
    double ring = s->nrings ? (double)s->ring_off[s->nrings] : 0;
    double tris, ptris;
    int k;
    if (s->tin) {
        tris = (double)s->tin->nt;
        ptris = s->tin->nparcels ? (double)s->tin->parcel_tri_start[s->tin->nparcels] : tris;
    } else {
        tris = RUN_TRIS_PER_POINT * (pts + ring) + RUN_TRIS_PER_CELL * cells;
        ptris = tris;
    }
    c[ST_SELECT] = 0;
    if (run[ST_SELECT])
        for (k = 0; k < (int)s->ntex; k++) {
            struct stat sb;
            c[ST_SELECT] += RUN_COST_SELECT_PER_ROW;
            if (s->tex_path && s->tex_path[k] && stat(s->tex_path[k], &sb) == 0)
                c[ST_SELECT] += RUN_COST_SELECT_PER_FILE_BYTE * (double)sb.st_size;
        }
    c[ST_TIN] = RUN_COST_TIN_PER_POINT * pts + RUN_COST_TIN_PER_CELL * cells +
                RUN_COST_TIN_PER_RING_VERTEX * ring;
    c[ST_FLATTEN] = RUN_COST_FLATTEN_PER_TRI * ptris + RUN_COST_FLATTEN_PER_PARCEL * (double)s->nparcels;
    c[ST_PROJECTION] = RUN_COST_PROJECTION_PER_TRI * tris;
    c[ST_PREPARE] = (RUN_COST_PREPARE_PER_TRI * tris + RUN_COST_PREPARE_PER_TEXTURE * (double)s->ntex) *
                    (nmethods > 0 ? nmethods : 1);
    for (k = 0; k < ST_N; k++)
        c[k] = run[k] ? fmax(c[k], RUN_COST_MIN) : 0;
}

static void run_flags(const trs_scene *s, const trs_run_opts *o, int run[ST_N], int *nmethods)
{
    run[ST_SELECT] = o->select && s->ntex > 0;
    run[ST_TIN] = 1;
    run[ST_FLATTEN] = (o->methods >> TRS_MAP_FLATTEN) & 1;
    run[ST_PROJECTION] = (o->methods >> TRS_MAP_PROJECTION) & 1;
    run[ST_PREPARE] = o->prepare != 0;
    *nmethods = run[ST_FLATTEN] + run[ST_PROJECTION];
}

TRS_API double trs_estimate_seconds(const trs_scene *scene, const trs_run_opts *run_opts,
                                    const trs_render_opts *render)
{
    double c[ST_N], t = 0;
    int run[ST_N], nm, k;
    if (!scene)
        return 0;
    if (run_opts) {
        run_flags(scene, run_opts, run, &nm);
        costs(scene, run, nm, c);
        for (k = 0; k < ST_N; k++)
            t += c[k];
    }
    if (render && render->width > 0 && render->height > 0) {
        double rays = (double)render->width * (double)render->height;
        if (render->preview)
            rays *= 0.25;
        else
            rays *= render->spp > 0 ? render->spp : 1;
        t += RUN_COST_RENDER_PER_RAY * rays *
             (1.0 + (render->shadows && !render->preview ? RUN_COST_SHADOW_FACTOR : 0.0));
    }
    return t;
}

TRS_API int trs_scene_run(trs_ctx *ctx, trs_scene *scene, const trs_run_opts *opts,
                          trs_progress_fn progress, void *user)
{
    trs_run_opts def;
    trs_select_opts sel;
    trs_flatten_opts fo;
    int run[ST_N] = {0}, st, rc = TRS_OK, nmethods = 0;
    double done = 0;
    if (!ctx || !scene)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_run: NULL argument");
    if (!opts) {
        trs_run_opts_init(&def);
        opts = &def;
    }
    if (opts->methods & ~((1u << TRS_MAP_FLATTEN) | (1u << TRS_MAP_PROJECTION)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_run: methods 0x%x has bits that are no mapping",
                       opts->methods);
    if (opts->prepare && !opts->methods)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_run: prepare needs a mapping in methods");
    run_flags(scene, opts, run, &nmethods);
    if (progress && !progress(0.0, "starting", user))
        return trs_err(ctx, TRS_ERR_CANCELLED, "cancelled");
    for (st = 0; st < ST_N && rc == TRS_OK; st++) {
        double c[ST_N], left = 0, share;
        run_sub sub;
        int k;
        if (!run[st])
            continue;
        /* this stage's share of what is left, with what is known now */
        costs(scene, run, nmethods, c);
        for (k = st; k < ST_N; k++)
            left += c[k];
        share = left > 0 ? c[st] / left : 1;
        sub.fn = progress;
        sub.user = user;
        sub.lo = done;
        sub.hi = done + (1.0 - done) * share;
        if (st == ST_N - 1 || share >= 1)
            sub.hi = 1.0;
        switch (st) {
        case ST_SELECT:
            trs_select_opts_init(&sel);
            rc = trs_scene_select_textures(ctx, scene, opts->select_opts ? opts->select_opts : &sel);
            break;
        case ST_TIN:
            rc = trs_scene_build_tin(ctx, scene, opts->tin_opts, progress ? sub_cb : NULL, &sub);
            break;
        case ST_FLATTEN:
        case ST_PROJECTION:
            if (opts->flatten_opts)
                fo = *opts->flatten_opts;
            else
                trs_flatten_opts_init(&fo);
            fo.method = st == ST_FLATTEN ? TRS_MAP_FLATTEN : TRS_MAP_PROJECTION;
            rc = trs_scene_flatten(ctx, scene, &fo, progress ? sub_cb : NULL, &sub);
            break;
        case ST_PREPARE:
            if (run[ST_FLATTEN])
                rc = trs_scene_prepare_render(ctx, scene, TRS_MAP_FLATTEN);
            if (rc == TRS_OK && run[ST_PROJECTION])
                rc = trs_scene_prepare_render(ctx, scene, TRS_MAP_PROJECTION);
            break;
        default:
            break;
        }
        done = sub.hi;
        if (rc == TRS_OK && progress &&
            !progress(done, st == ST_SELECT       ? "selection"
                            : st == ST_TIN        ? "tin"
                            : st == ST_PREPARE    ? "prepared"
                                                  : "texture coordinates",
                      user))
            rc = trs_err(ctx, TRS_ERR_CANCELLED, "cancelled");
    }
    return rc;
}
