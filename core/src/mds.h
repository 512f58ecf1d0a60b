/* mds.h - classical and landmark multidimensional scaling (mds.c).
 * Torgerson/Gower classical MDS; landmark MDS after de Silva & Tenenbaum
 * (2004).  GPL-2.0-or-later. */
#ifndef TRS_MDS_H
#define TRS_MDS_H

#include "trs_internal.h"
#include "fmm.h"

/** 2D embedding of a mesh's vertices from geodesic distances: full
 *  classical MDS when an n x n double matrix fits @p mem_budget bytes,
 *  landmark MDS otherwise (or when landmarks > 0 forces it).  xy receives
 *  2 doubles per vertex. */
int mds_embed_mesh(trs_ctx *ctx, const fmm_mesh *m, size_t nv, size_t mem_budget,
                   size_t landmarks, int nthreads, double *xy, trs_progress *prog);

/** Classical MDS of an n x n matrix of squared distances (row-major,
 *  overwritten): top two eigenpairs of the double-centred matrix;
 *  xy = 2 per point. */
int mds_classical(trs_ctx *ctx, size_t n, double *d2, double *xy);

#endif
