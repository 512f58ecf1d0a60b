/* api_tin.c - public entry points of the TIN stage: argument validation,
 * the scene -> tin_input glue (elevation points, input TIN, DEM sampling)
 * and the borrowed view.  GPL-2.0-or-later. */
#include "scene.h"
#include "select.h"
#include "strips.h"
#include "tin.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

TRS_API void trs_tin_opts_init(trs_tin_opts *opts)
{
    if (opts) {
        tin_opts_defaults(opts);
        opts->dem_tolerance = TRS_DEM_TOLERANCE_DEFAULT;
    }
}

/** Bytes a TIN vertex costs while refining (triangulation, queues, the
 *  mesh, per-vertex Z and tags; measured: 7.7 GB for 50M vertices). */
#define TIN_BYTES_PER_VERTEX 150.0
/** Area of one triangle of a refined TIN at most: equilateral of side
 *  max_edge (sqrt(3)/4 max_edge^2); a triangulation has about two
 *  triangles per vertex. */
#define TIN_EQUILATERAL_AREA 0.4330127018922193

/** Mixed-crop strips: none narrower than this many snap tolerances, nor
 *  than TIN_STRIP_MIN_WIDTH metres (a chord closer than the snap tolerance
 *  to the boundary or to the next chord would be snapped onto it). */
#define TIN_STRIP_MIN_SNAPS 10.0
#define TIN_STRIP_MIN_WIDTH 0.05

typedef struct hpt {
    double x, y;
} hpt;

static int cmp_hpt(const void *pa, const void *pb)
{
    const hpt *a = pa, *b = pb;
    if (a->x != b->x)
        return a->x < b->x ? -1 : 1;
    return (a->y > b->y) - (a->y < b->y);
}

static double cross3(const hpt *o, const hpt *a, const hpt *b)
{
    return (a->x - o->x) * (b->y - o->y) - (a->y - o->y) * (b->x - o->x);
}

/* Area of the convex hull of the points (Andrew's monotone chain): the TIN
 * covers at least this.  Coordinates are relative to the scene's origin.
 * Returns -1 when out of memory. */
static double hull_area(const tin_input *in)
{
    size_t n = in->npts + in->ring_off[in->nrings] + 3 * in->ntri_in, m = 0, i, k = 0;
    hpt *p = trs_mallocarray(n ? n : 1, sizeof *p), *h;
    double a = 0;
    if (!p)
        return -1;
    for (i = 0; i < in->npts; i++)
        p[m].x = in->pts[3 * i], p[m].y = in->pts[3 * i + 1], m++;
    for (i = 0; i < in->ring_off[in->nrings]; i++)
        p[m].x = in->ring_xy[2 * i], p[m].y = in->ring_xy[2 * i + 1], m++;
    for (i = 0; i < 3 * in->ntri_in; i++)
        p[m].x = in->tri_xyz[3 * i], p[m].y = in->tri_xyz[3 * i + 1], m++;
    if (m < 3) {
        trs_mfree(p);
        return 0;
    }
    h = trs_mallocarray(2 * m + 1, sizeof *h);
    if (!h) {
        trs_mfree(p);
        return -1;
    }
    qsort(p, m, sizeof *p, cmp_hpt);
    for (i = 0; i < m; i++) { /* lower hull */
        while (k >= 2 && cross3(&h[k - 2], &h[k - 1], &p[i]) <= 0)
            k--;
        h[k++] = p[i];
    }
    for (i = m - 1, m = k + 1; i-- > 0;) { /* upper hull */
        while (k >= m && cross3(&h[k - 2], &h[k - 1], &p[i]) <= 0)
            k--;
        h[k++] = p[i];
    }
    for (i = 1; i + 1 < k; i++)
        a += cross3(&h[0], &h[i], &h[i + 1]);
    trs_mfree(p);
    trs_mfree(h);
    return 0.5 * fabs(a);
}

/* Refuse a max_edge refinement whose vertices cannot fit the memory budget,
 * before refining: every triangle of the result has edges <= max_edge, so
 * area <= TIN_EQUILATERAL_AREA max_edge^2, and the TIN covers the hull. */
static int check_refine_budget(trs_ctx *ctx, const tin_input *in, double max_edge)
{
    double area = hull_area(in), need, allowed, emin;
    size_t have = in->npts + in->ring_off[in->nrings] + 3 * in->ntri_in;
    if (area < 0)
        return trs_err(ctx, TRS_ERR_NOMEM, "tin: out of memory");
    need = area / (2.0 * TIN_EQUILATERAL_AREA * max_edge * max_edge); /* vertices: half the triangles */
    allowed = (double)ctx->mem_budget / TIN_BYTES_PER_VERTEX;
    if (need <= (double)have || need - (double)have <= allowed)
        return TRS_OK;
    emin = sqrt(area / (2.0 * TIN_EQUILATERAL_AREA * (allowed + (double)have)));
    return trs_err(ctx, TRS_ERR_INPUT,
                   "a maximum edge of %g m over the %.0f m^2 the TIN covers needs at least %.0f vertices "
                   "(about %.1f GB), more than the memory budget of %zu MiB allows (%.0f vertices); use a "
                   "maximum edge of at least %.3g m or a larger memory budget",
                   max_edge, area, need, need * TIN_BYTES_PER_VERTEX / 1e9, ctx->mem_budget >> 20,
                   allowed + (double)have, emin);
}

TRS_API int trs_scene_build_tin(trs_ctx *ctx, trs_scene *s, const trs_tin_opts *opts,
                                trs_progress_fn progress, void *user)
{
    trs_tin_opts o;
    tin_input in;
    tin_mesh *m = NULL;
    int64_t *fid = NULL;
    int32_t *tveg = NULL;
    strip_plan sp;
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
    if (o.mix != TRS_MIX_DOMINANT && o.mix != TRS_MIX_STRIPS)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_build_tin: mix %d is not TRS_MIX_DOMINANT or TRS_MIX_STRIPS",
                       o.mix);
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
    in.src_kind = s->ntin_in ? TIN_SRC_TIN : TIN_SRC_POINTS;
    if (o.max_edge > 0 && (rc = check_refine_budget(ctx, &in, o.max_edge)) != TRS_OK)
        return rc;
    memset(&sp, 0, sizeof sp);
    if (o.mix == TRS_MIX_STRIPS) {
        /* strips in the order of the texture table (field order without one) */
        int32_t *rank = trs_mallocarray(s->nveg ? s->nveg : 1, sizeof *rank);
        if (!rank)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_build_tin: out of memory");
        for (i = 0; i < s->nveg; i++) {
            int32_t row = s->ntex ? select_find_row(s->ntex, s->tex_veg, s->veg_names[i]) : -1;
            rank[i] = row >= 0 ? row : INT32_MAX;
        }
        rc = strips_plan(ctx, &in, s->nveg, s->areas, rank, TRS_MAX(TIN_STRIP_MIN_SNAPS * o.snap_tolerance,
                                                                     TIN_STRIP_MIN_WIDTH), &sp);
        trs_mfree(rank);
        if (rc != TRS_OK)
            return rc;
        in.cuts = sp.cuts;
        in.ncuts = sp.ncuts;
    }
    trs_progress_init(&prog, progress, user);
    if (s->dem)
        rc = dem_build_tin(ctx, s, &in, &o, &prog, &m);
    else
        rc = tin_build(ctx, &in, &o, &prog, &m);
    if (rc != TRS_OK) {
        strips_free(&sp);
        return rc;
    }
    fid = trs_mallocarray(m->nt ? m->nt : 1, sizeof(int64_t));
    if (o.mix == TRS_MIX_STRIPS)
        tveg = trs_mallocarray(m->nt ? m->nt : 1, sizeof(int32_t));
    if (!fid || (o.mix == TRS_MIX_STRIPS && !tveg)) {
        tin_mesh_destroy(m);
        strips_free(&sp);
        trs_mfree(fid);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_build_tin: out of memory");
    }
    for (i = 0; i < m->nt; i++)
        fid[i] = m->tri_parcel[i] < 0 ? TRS_FID_OUTSIDE : s->fid[m->tri_parcel[i]];
    if (tveg)
        strips_tag(&sp, m, tveg);
    strips_free(&sp);
    scene_drop_derived(s, 1);
    s->tin = m;
    s->tri_fid = fid;
    s->tri_veg = tveg;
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
    out->tri_veg = s->tri_veg;
    return TRS_OK;
}

TRS_API int trs_scene_write_tin(trs_ctx *ctx, const trs_scene *s, const char *path)
{
    const char **ptex = NULL, *ground = NULL;
    size_t i;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !path)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_write_tin: NULL argument");
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_write_tin: the TIN is not built (trs_scene_build_tin)");
    if (s->selected && s->parcel_tex) {
        int32_t g = select_find_row(s->ntex, s->tex_veg, s->unused_type ? s->unused_type : "unused");
        ptex = trs_mallocarray(s->nparcels ? s->nparcels : 1, sizeof *ptex);
        if (!ptex)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_write_tin: out of memory");
        for (i = 0; i < s->nparcels; i++)
            ptex[i] = s->parcel_tex[i] >= 0 && (size_t)s->parcel_tex[i] < s->ntex ? s->tex_path[s->parcel_tex[i]]
                                                                                   : NULL;
        ground = g >= 0 ? s->tex_path[g] : NULL;
    }
    rc = io_tin_write(ctx, s, path, ptex, ground);
    trs_mfree(ptex);
    return rc;
}
