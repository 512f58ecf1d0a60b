/* demsimp.h - adaptive triangulation of a height grid with a stated
 * vertical error (demsimp.c).  Plain arrays only; no GDAL, no PROJ.
 * GPL-2.0-or-later.
 *
 * Greedy insertion after Garland & Heckbert, "Fast polygonal approximation
 * of terrains and height fields" (CMU-CS-95-181, 1995): start from the two
 * triangles of the grid's corners (large grids: from a lattice of about
 * 32 x 32 rectangles of grid points); repeatedly insert the grid point of
 * largest vertical error into the Delaunay triangulation of the points so
 * far (Lawson flips, exact integer predicates) and rescan only the
 * triangles that changed, until no grid point with data is farther than
 * the tolerance from the surface. */
#ifndef TRS_DEMSIMP_H
#define TRS_DEMSIMP_H

#include "trs_internal.h"

/** Result: the selected grid points and the triangles between them. */
typedef struct demsimp_result {
    size_t npts;
    uint32_t *idx;      /* npts grid indices (row * w + col) */
    size_t ntri;
    uint32_t *tri;      /* 3 per triangle, indices into idx, CCW in (col, row) */
    double max_error;   /* largest |surface - z| over the grid points with data */
    int capped;         /* non-zero when max_points stopped it before the tolerance */
} demsimp_result;

/** Fill the missing samples (NaN) of a w x h grid for use as vertex heights
 *  only: a pull-push average of the data (Gortler et al., "The Lumigraph",
 *  1996), every missing cell taking the mean of the data in the smallest
 *  2^k block around it.  Grids without data get 0.  out may be z.
 *  TRS_OK or TRS_ERR_NOMEM. */
int demsimp_fill(const float *z, size_t w, size_t h, float *out);

/** Greedy insertion on the w x h grid (w, h >= 2, w*h < 2^32).  @p z: the
 *  heights, NaN where there is no data (no error is measured there); @p zv:
 *  the heights used at vertices (z with its gaps filled, or z itself when
 *  it has none).  Stops when every grid point with data is within @p tol
 *  (> 0) of the surface, or at @p max_points points (0 = no cap).
 *  TRS_OK, TRS_ERR_NOMEM (ctx message set), TRS_ERR_MISUSE. */
int demsimp_run(trs_ctx *ctx, const float *z, const float *zv, size_t w, size_t h, double tol,
                size_t max_points, demsimp_result *out);
void demsimp_result_free(demsimp_result *r);

#endif
