/* api_geodesic.c - public entry point of the geodesic stage: argument
 * validation, then fmm.c.  GPL-2.0-or-later. */
#include "fmm.h"

#include <math.h>

TRS_API int trs_geodesic(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                         const int32_t *tris, size_t nsrc, const int32_t *src, double *dist)
{
    fmm_mesh *m = NULL;
    size_t i;
    int rc;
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
    if (nsrc == 0)
        return TRS_OK;
    rc = fmm_mesh_create_ex(ctx, nv, xyz, nt, tris, FMM_MESH_WIDE, &m);
    if (rc)
        return rc;
    rc = fmm_distances(ctx, m, nsrc, src, dist, trs_ctx_nthreads(ctx), NULL);
    fmm_mesh_destroy(m);
    return rc;
}
