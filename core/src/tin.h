/* tin.h - constrained Delaunay TIN with parcel tags (tin.c).
 * Plain arrays only; no GDAL.  GPL-2.0-or-later. */
#ifndef TRS_TIN_H
#define TRS_TIN_H

#include "trs_internal.h"

/** What tin_build triangulates.  All coordinates relative to the local
 *  origin (metres). */
typedef struct tin_input {
    const double *pts;        /* npts * 3 (x, y, z) elevation points */
    size_t npts;
    const double *tri_xyz;    /* optional existing TIN, ntri_in * 9, NULL if none */
    size_t ntri_in;
    /* parcel rings: ring r has vertices [ring_off[r], ring_off[r+1]) in
     * ring_xy (2 doubles each), not closed; outer rings CCW or CW (any). */
    size_t nrings;
    const size_t *ring_off;
    const double *ring_xy;
    const double *ring_z;     /* optional per ring vertex Z (NaN = none), or NULL */
    const int32_t *ring_parcel;
    const int32_t *ring_part;
    const uint8_t *ring_hole;
    size_t nparcels;
    const int64_t *fid;       /* for warnings/messages */
    /* optional Z source overriding linear interpolation (DEM): returns Z at
     * (x, y) relative to origin, NaN outside the data. */
    double (*zfunc)(void *user, double x, double y);
    void *zuser;
} tin_input;

/** The mesh.  Triangles are grouped by parcel (parcel_tri_start, nparcels+1
 *  entries), outside triangles last; CCW seen from above. */
typedef struct tin_mesh {
    size_t nv;
    double *xyz;              /* 3 per vertex, relative to origin */
    size_t nt;
    int32_t *tri;             /* 3 per triangle */
    int32_t *tri_parcel;      /* parcel index, -1 outside */
    size_t nparcels;
    size_t *parcel_tri_start; /* nparcels + 1 */
} tin_mesh;

int tin_build(trs_ctx *ctx, const tin_input *in, const trs_tin_opts *opts,
              trs_progress *prog, tin_mesh **out);
void tin_mesh_destroy(tin_mesh *m);

#endif
