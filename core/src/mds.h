/* mds.h - classical and landmark multidimensional scaling (mds.c).
 * Torgerson/Gower classical MDS; landmark MDS after de Silva & Tenenbaum
 * (2004).  GPL-2.0-or-later. */
#ifndef TRS_MDS_H
#define TRS_MDS_H

#include "trs_internal.h"
#include "fmm.h"

/** @p landmarks value asking for the full path (all-pairs geodesics and
 *  classical MDS) whatever the size, memory budget permitting. */
#define MDS_LANDMARKS_FULL ((size_t)-1)

/** 2D embedding of a mesh's vertices from geodesic distances.
 *  landmarks 0 (auto): full classical MDS up to MDS_AUTO_FULL_MAX (32)
 *  vertices when an n x n double matrix fits @p mem_budget bytes,
 *  landmark MDS above (its cost grows as n log n against the full
 *  path's n^2 log n: measured 13 ms against 2.4 ms at 169 vertices);
 *  landmarks > 0 forces landmark MDS with that many; MDS_LANDMARKS_FULL
 *  asks for the full path (landmark MDS if the matrix does not fit).  xy
 *  receives 2 doubles per vertex. */
int mds_embed_mesh(trs_ctx *ctx, const fmm_mesh *m, size_t nv, size_t mem_budget,
                   size_t landmarks, int nthreads, double *xy, trs_progress *prog);

/** Classical MDS of an n x n matrix of squared distances (row-major,
 *  overwritten): top two eigenpairs of the double-centred matrix;
 *  xy = 2 per point. */
int mds_classical(trs_ctx *ctx, size_t n, double *d2, double *xy);

/** Eigen-decomposition of a small dense symmetric matrix (Householder
 *  tridiagonalisation + implicit symmetric QR): a n x n row-major
 *  (destroyed), w the n eigenvalues (unsorted), v n x n with column j the
 *  unit eigenvector of w[j] (v[i*n + j]), work n doubles of scratch. */
void mds_sym_eigen(size_t n, double *a, double *w, double *v, double *work);

#endif
