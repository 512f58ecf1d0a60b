/* api_tin.c - public entry points of the TIN stage: argument validation,
 * the scene -> tin_input glue (elevation points, input TIN, DEM sampling)
 * and the borrowed view.  GPL-2.0-or-later. */
#include "scene.h"
#include "tin.h"

#include <math.h>
#include <string.h>

TRS_API void trs_tin_opts_init(trs_tin_opts *opts)
{
    if (opts) {
        tin_opts_defaults(opts);
        opts->dem_tolerance = TRS_DEM_TOLERANCE_DEFAULT;
    }
}

TRS_API int trs_scene_build_tin(trs_ctx *ctx, trs_scene *s, const trs_tin_opts *opts,
                                trs_progress_fn progress, void *user)
{
    trs_tin_opts o;
    tin_input in;
    tin_mesh *m = NULL;
    int64_t *fid = NULL;
    trs_progress prog;
    int rc;
    size_t i;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: scene is NULL");
    if (opts)
        o = *opts;
    else
        trs_tin_opts_init(&o);
    if (!(o.snap_tolerance >= 0) || !isfinite(o.snap_tolerance))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: snap_tolerance %g must be >= 0", o.snap_tolerance);
    if (!(o.max_edge >= 0) || !isfinite(o.max_edge))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: max_edge %g must be >= 0", o.max_edge);
    if (!(o.dem_tolerance >= 0) || !isfinite(o.dem_tolerance))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: dem_tolerance %g must be >= 0 metres",
                       o.dem_tolerance);
    if (!(o.min_angle >= 0 && o.min_angle <= 30))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: min_angle %g must be in [0, 30] degrees",
                       o.min_angle);
    if (s->from_mesh)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_build_tin: the scene was made from a mesh; its TIN is that mesh");
    if (!s->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: add the parcels first");
    if (!s->npoints && !s->ntin_in && !s->dem)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_build_tin: no elevation (add points, TIN triangles or a DEM)");
    memset(&in, 0, sizeof in);
    in.pts = s->pts;
    in.npts = s->npoints;
    in.tri_xyz = s->tin_in;
    in.ntri_in = s->ntin_in;
    in.nrings = s->nrings;
    in.ring_off = s->ring_off;
    in.ring_xy = s->ring_xy;
    in.ring_z = s->ring_z;
    in.ring_parcel = s->ring_parcel;
    in.ring_part = s->ring_part;
    in.ring_hole = s->ring_hole;
    in.nparcels = s->nparcels;
    in.fid = s->fid;
    in.source_kind = s->ntin_in ? "input TIN" : "elevation points";
    trs_progress_init(&prog, progress, user);
    if (s->dem)
        rc = dem_build_tin(ctx, s, &in, &o, &prog, &m);
    else
        rc = tin_build(ctx, &in, &o, &prog, &m);
    if (rc != TRS_OK)
        return rc;
    fid = trs_mallocarray(m->nt ? m->nt : 1, sizeof(int64_t));
    if (!fid) {
        tin_mesh_destroy(m);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_build_tin: out of memory");
    }
    for (i = 0; i < m->nt; i++)
        fid[i] = m->tri_parcel[i] < 0 ? TRS_FID_OUTSIDE : s->fid[m->tri_parcel[i]];
    scene_drop_derived(s, 1);
    s->tin = m;
    s->tri_fid = fid;
    return TRS_OK;
}

TRS_API int trs_scene_get_tin(trs_ctx *ctx, const trs_scene *s, trs_tin_view *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_tin: NULL argument");
    memset(out, 0, sizeof *out);
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_tin: the TIN is not built (trs_scene_build_tin)");
    out->vertices = s->tin->nv;
    out->xyz = s->tin->xyz;
    memcpy(out->origin, s->origin, sizeof out->origin);
    out->triangles = s->tin->nt;
    out->tris = s->tin->tri;
    out->tri_fid = s->tri_fid;
    out->tri_parcel = s->tin->tri_parcel;
    out->parcels = s->tin->nparcels;
    out->parcel_tri_start = s->tin->parcel_tri_start;
    return TRS_OK;
}
