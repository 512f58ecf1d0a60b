/* api_flatten.c - public entry points of the texture-coordinate stage
 * (flattening / projection) and the distortion metrics: argument
 * validation, then flatten.c / metrics.c.  GPL-2.0-or-later. */
#include "trs_internal.h"
#include "flatten.h"
#include "metrics.h"
#include "scene.h"

#include <math.h>
#include <string.h>

/** Default cap on ARAP iterations.  The refinement stops earlier when
 *  converged (relative energy tolerance, arap.h): 20-55 iterations on
 *  the generated corpus (tests/cli/test_flatten_corpus.py) and on steep
 *  terrain of 2k-150k vertices. */
#define FLAT_DEFAULT_REFINE 100
/** Default METRIC scale: ground metres per texture repeat. */
#define FLAT_DEFAULT_METRES 25.0
/** Most ARAP iterations accepted. */
#define FLAT_MAX_REFINE 10000

TRS_API void trs_flatten_opts_init(trs_flatten_opts *opts)
{
    if (!opts)
        return;
    memset(opts, 0, sizeof *opts);
    opts->method = TRS_MAP_FLATTEN;
    opts->scale = TRS_SCALE_FIT;
    opts->metres_per_repeat = FLAT_DEFAULT_METRES;
    opts->refine = FLAT_DEFAULT_REFINE;
    opts->azimuth = NULL;
    opts->landmarks = 0;
}

static int check_opts(trs_ctx *ctx, const char *fn, const trs_flatten_opts *o)
{
    if (o->method != TRS_MAP_FLATTEN && o->method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: method %d is not TRS_MAP_FLATTEN or TRS_MAP_PROJECTION", fn,
                       o->method);
    if (o->scale != TRS_SCALE_FIT && o->scale != TRS_SCALE_METRIC)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: scale %d is not TRS_SCALE_FIT or TRS_SCALE_METRIC", fn,
                       o->scale);
    if (o->scale == TRS_SCALE_METRIC && !(o->metres_per_repeat > 0 && isfinite(o->metres_per_repeat)))
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: metres_per_repeat %g must be positive and finite", fn,
                       o->metres_per_repeat);
    if (o->refine < 0 || o->refine > FLAT_MAX_REFINE)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: refine %d out of range 0..%d", fn, o->refine,
                       FLAT_MAX_REFINE);
    return TRS_OK;
}

static int check_mesh(trs_ctx *ctx, const char *fn, size_t nv, const double *xyz, size_t nt,
                      const int32_t *tris)
{
    size_t i;
    if (!xyz || !tris)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: NULL xyz or tris", fn);
    if (nv < 3 || nt < 1)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: need at least 3 vertices and 1 triangle (got %zu, %zu)",
                       fn, nv, nt);
    if (nv > (size_t)INT32_MAX)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: %zu vertices is too many", fn, nv);
    for (i = 0; i < 3 * nv; i++)
        if (!isfinite(xyz[i]))
            return trs_err(ctx, TRS_ERR_INPUT, "%s: vertex %zu has a non-finite coordinate", fn, i / 3);
    for (i = 0; i < 3 * nt; i++)
        if (tris[i] < 0 || (size_t)tris[i] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT, "%s: triangle %zu has vertex index %ld out of range 0..%zu",
                           fn, i / 3, (long)tris[i], nv - 1);
    return TRS_OK;
}

TRS_API int trs_scene_flatten(trs_ctx *ctx, trs_scene *scene, const trs_flatten_opts *opts,
                              trs_progress_fn progress, void *user)
{
    trs_flatten_opts o;
    trs_progress prog;
    flat_result *r = NULL;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_flatten: NULL scene");
    if (opts)
        o = *opts;
    else
        trs_flatten_opts_init(&o);
    rc = check_opts(ctx, "trs_scene_flatten", &o);
    if (rc)
        return rc;
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_flatten: the scene has no TIN yet (trs_scene_build_tin)");
    if (o.azimuth && scene->tin->nparcels > scene->nparcels && !scene->from_mesh)
        return trs_err(ctx, TRS_ERR_INTERNAL, "trs_scene_flatten: TIN has more parcels than the scene");
    if (o.azimuth) {
        size_t i;
        for (i = 0; i < scene->tin->nparcels; i++)
            if (isinf(o.azimuth[i]))
                return trs_err(ctx, TRS_ERR_INPUT, "trs_scene_flatten: parcel %zu: infinite azimuth", i);
    }
    trs_progress_init(&prog, progress, user);
    rc = flat_tin(ctx, scene->tin,
                  scene->tin->nparcels <= scene->nparcels ? scene->fid : NULL, &o, &prog, &r);
    if (rc)
        return rc;
    rc = trs_progress_report(ctx, &prog, 1.0, "flattening");
    if (rc) {
        flat_result_destroy(r);
        return rc;
    }
    scene_drop_derived(scene, 3);
    flat_result_destroy(scene->uv[o.method]);
    scene->uv[o.method] = r;
    return TRS_OK;
}

TRS_API int trs_scene_get_uv(trs_ctx *ctx, const trs_scene *scene, int method, trs_uv_view *out)
{
    const flat_result *r;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: NULL scene or out");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: method %d is not a trs_mapping", method);
    r = scene->uv[method];
    if (!r)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_uv: no texture coordinates for method %d yet (trs_scene_flatten)",
                       method);
    out->triangles = r->nt;
    out->uv = r->uv;
    out->tri_component = r->tri_component;
    return TRS_OK;
}

TRS_API int trs_scene_get_distortion(trs_ctx *ctx, const trs_scene *scene, int method,
                                     size_t parcel, trs_distortion *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: NULL scene or out");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: method %d is not a trs_mapping", method);
    if (!scene->tin || !scene->uv[method])
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: no texture coordinates for method %d yet",
                       method);
    if (parcel != (size_t)-1 && parcel >= scene->tin->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_distortion: parcel %zu out of range (%zu parcels)",
                       parcel, scene->tin->nparcels);
    return flat_distortion(ctx, scene->tin, scene->uv[method], parcel, out);
}

TRS_API int trs_scene_get_flatten_parts(trs_ctx *ctx, const trs_scene *scene, int method,
                                        size_t parcel, size_t *count,
                                        const trs_flatten_part **parts)
{
    const flat_result *r;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !count || !parts)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: NULL scene, count or parts");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: method %d is not a trs_mapping",
                       method);
    r = scene->uv[method];
    if (!scene->tin || !r || !r->part_start)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_get_flatten_parts: no texture coordinates for method %d yet", method);
    if (parcel >= scene->tin->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_flatten_parts: parcel %zu out of range (%zu parcels)",
                       parcel, scene->tin->nparcels);
    *count = r->part_start[parcel + 1] - r->part_start[parcel];
    *parts = r->parts + r->part_start[parcel];
    return TRS_OK;
}

static int32_t uf_root(int32_t *par, int32_t x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

TRS_API int trs_mesh_flatten(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                             const int32_t *tris, const trs_flatten_opts *opts, double *uv)
{
    trs_flatten_opts o;
    double *p = NULL, bb[6] = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
    int32_t *par = NULL;
    size_t i, roots = 0;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (opts)
        o = *opts;
    else
        trs_flatten_opts_init(&o);
    o.azimuth = NULL;
    rc = check_opts(ctx, "trs_mesh_flatten", &o);
    if (!rc)
        rc = check_mesh(ctx, "trs_mesh_flatten", nv, xyz, nt, tris);
    if (!rc && !uv)
        rc = trs_err(ctx, TRS_ERR_MISUSE, "trs_mesh_flatten: NULL uv");
    if (rc)
        return rc;
    /* connected, and every vertex used */
    par = trs_mallocarray(nv, sizeof *par);
    p = trs_mallocarray(3 * nv, sizeof *p);
    if (!par || !p) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_mesh_flatten: out of memory (%zu vertices)", nv);
        goto done;
    }
    for (i = 0; i < nv; i++)
        par[i] = -1;
    for (i = 0; i < nt; i++) {
        int k;
        for (k = 0; k < 3; k++)
            if (par[tris[3 * i + k]] < 0)
                par[tris[3 * i + k]] = tris[3 * i + k];
    }
    for (i = 0; i < nv; i++)
        if (par[i] < 0) {
            rc = trs_err(ctx, TRS_ERR_INPUT, "trs_mesh_flatten: vertex %zu is in no triangle", i);
            goto done;
        }
    for (i = 0; i < nt; i++) {
        int32_t a = uf_root(par, tris[3 * i]), b = uf_root(par, tris[3 * i + 1]);
        par[b] = a;
        par[uf_root(par, tris[3 * i + 2])] = a;
    }
    for (i = 0; i < nv; i++)
        if (uf_root(par, (int32_t)i) == (int32_t)i)
            roots++;
    if (roots != 1) {
        rc = trs_err(ctx, TRS_ERR_INPUT, "trs_mesh_flatten: the mesh has %zu connected parts (flatten each)",
                     roots);
        goto done;
    }
    /* relative to the bounding-box centre, so results do not depend on
     * where the mesh lies */
    for (i = 0; i < nv; i++) {
        int k;
        for (k = 0; k < 3; k++) {
            bb[k] = fmin(bb[k], xyz[3 * i + (size_t)k]);
            bb[3 + k] = fmax(bb[3 + k], xyz[3 * i + (size_t)k]);
        }
    }
    for (i = 0; i < nv; i++) {
        int k;
        for (k = 0; k < 3; k++)
            p[3 * i + (size_t)k] = xyz[3 * i + (size_t)k] - 0.5 * (bb[k] + bb[3 + k]);
    }
    rc = flat_surface(ctx, nv, p, nt, tris, &o, 0.0, uv, NULL, NULL);
done:
    trs_mfree(par);
    trs_mfree(p);
    return rc;
}

TRS_API int trs_mesh_distortion(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                                const int32_t *tris, const double *uv, trs_distortion *out)
{
    double *c;
    size_t t;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    rc = check_mesh(ctx, "trs_mesh_distortion", nv, xyz, nt, tris);
    if (rc)
        return rc;
    if (!uv || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_mesh_distortion: NULL uv or out");
    c = trs_mallocarray(6 * nt, sizeof *c);
    if (!c)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_mesh_distortion: out of memory (%zu triangles)", nt);
    for (t = 0; t < nt; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            c[6 * t + 2 * (size_t)k] = uv[2 * (size_t)tris[3 * t + k]];
            c[6 * t + 2 * (size_t)k + 1] = uv[2 * (size_t)tris[3 * t + k] + 1];
        }
    }
    rc = metrics_distortion(ctx, xyz, nt, tris, c, NULL, out, NULL);
    trs_mfree(c);
    return rc;
}

TRS_API int trs_snr_rms(trs_ctx *ctx, size_t n, const double *reference, const double *test,
                        const uint8_t *mask, double *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || (n && (!reference || !test)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_snr_rms: NULL reference, test or out");
    *out = metrics_snr_rms(n, reference, test, mask);
    return TRS_OK;
}
