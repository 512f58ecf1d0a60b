/* api_geodesic.c - public entry point of the geodesic stage: argument
 * validation, then fmm.c.  GPL-2.0-or-later. */
#include "fmm.h"

#include <math.h>

TRS_API void trs_geodesic_opts_init(trs_geodesic_opts *opts)
{
    if (opts) {
        opts->solver = TRS_GEODESIC_POINT;
        opts->subdivide = 1;
    }
}

/* The CLI's automatic subdivision: 3x3 up to 200k vertices, 2x2 up to 2M,
 * none above (memory and time grow with the square). */
static int auto_subdivide(size_t nv)
{
    return nv > 2000000 ? 1 : nv > 200000 ? 2 : 3;
}

static int geodesic_run(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tris, size_t nsrc,
                        const int32_t *src, const trs_geodesic_opts *o, double *dist);

TRS_API int trs_geodesic(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                         const int32_t *tris, size_t nsrc, const int32_t *src, double *dist)
{
    return trs_geodesic_ex(ctx, nv, xyz, nt, tris, nsrc, src, NULL, dist);
}

TRS_API int trs_geodesic_ex(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tris,
                            size_t nsrc, const int32_t *src, const trs_geodesic_opts *opts, double *dist)
{
    trs_geodesic_opts o;
    size_t i;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (nv == 0)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic: no vertices");
    if (!xyz || (nt && !tris) || (nsrc && (!src || !dist)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic: NULL array");
    if (nv > (size_t)INT32_MAX || nt > (size_t)INT32_MAX / 3)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic: mesh too large (%zu vertices, %zu triangles)",
                       nv, nt);
    if (nsrc && nv > SIZE_MAX / sizeof(double) / nsrc)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic: %zu sources x %zu vertices overflows",
                       nsrc, nv);
    for (i = 0; i < nsrc; i++)
        if (src[i] < 0 || (size_t)src[i] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT, "trs_geodesic: source %zu: vertex %ld out of range (%zu vertices)",
                           i, (long)src[i], nv);
    for (i = 0; i < 3 * nt; i++)
        if (tris[i] < 0 || (size_t)tris[i] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT,
                           "trs_geodesic: triangle %zu: vertex index %ld out of range (%zu vertices)",
                           i / 3, (long)tris[i], nv);
    for (i = 0; i < 3 * nv; i++)
        if (!isfinite(xyz[i]))
            return trs_err(ctx, TRS_ERR_INPUT, "trs_geodesic: vertex %zu: non-finite coordinate",
                           i / 3);
    if (opts)
        o = *opts;
    else
        trs_geodesic_opts_init(&o);
    if (o.solver != TRS_GEODESIC_POINT && o.solver != TRS_GEODESIC_PLANAR)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic_ex: solver %d is not TRS_GEODESIC_POINT or _PLANAR",
                       o.solver);
    if (o.subdivide < 0 || o.subdivide > 16)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_geodesic_ex: subdivide %d must be in 0..16", o.subdivide);
    if (nsrc == 0)
        return TRS_OK;
    return geodesic_run(ctx, nv, xyz, nt, tris, nsrc, src, &o, dist);
}

static int geodesic_run(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tris, size_t nsrc,
                        const int32_t *src, const trs_geodesic_opts *o, double *dist)
{
    fmm_mesh *m = NULL;
    int sub = o->subdivide ? o->subdivide : auto_subdivide(nv), rc;
    size_t fnv = nv, fnt = nt;
    const double *fxyz = xyz;
    const int32_t *ftri = tris;
    double *sxyz = NULL, *sd = NULL;
    int32_t *stri = NULL;
    if (sub > 1) {
        /* the subdivided mesh keeps the input's vertices first */
        if ((rc = fmm_subdivide(ctx, nv, xyz, nt, tris, sub, &fnv, &sxyz, &fnt, &stri)))
            return rc;
        fxyz = sxyz;
        ftri = stri;
        sd = trs_mallocarray(fnv, nsrc * sizeof(double));
        if (!sd) {
            trs_mfree(sxyz);
            trs_mfree(stri);
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_geodesic: out of memory (%zu vertices subdivided)", fnv);
        }
    }
    rc = fmm_mesh_create_ex(ctx, fnv, fxyz, fnt, ftri, FMM_MESH_WIDE, &m);
    if (!rc) {
        fmm_mesh_set_solver(m, o->solver == TRS_GEODESIC_PLANAR ? FMM_SOLVER_PLANAR : FMM_SOLVER_POINT);
        rc = fmm_distances(ctx, m, nsrc, src, sd ? sd : dist, trs_ctx_nthreads(ctx), NULL);
    }
    if (!rc && sd)
        for (size_t s = 0; s < nsrc; s++)
            for (size_t v = 0; v < nv; v++)
                dist[s * nv + v] = sd[s * fnv + v];
    fmm_mesh_destroy(m);
    trs_mfree(sd);
    trs_mfree(sxyz);
    trs_mfree(stri);
    return rc;
}
