/* arap.h - local/global as-rigid-as-possible refinement of a planar
 * parameterization (Liu, Zhang, Xu, Gotsman & Gortler 2008) and the sparse
 * Cholesky solver it uses (arap.c).  Plain arrays.  GPL-2.0-or-later. */
#ifndef TRS_ARAP_H
#define TRS_ARAP_H

#include "trs_internal.h"

/* ---- sparse Cholesky (symmetric positive definite) ---------------------- */

/** A factor L L^T = P A P^T, P a nested-dissection ordering. */
typedef struct spchol spchol;

/** Factor the n x n symmetric matrix given by its diagonal @p diag and its
 *  off-diagonal entries in symmetric CSR form (row i: columns adj[ptr[i]
 *  .. ptr[i+1]), values val[...], both triangles present, no diagonal).
 *  Row/column @p pinned (or -1 for none) is replaced by the identity (its
 *  off-diagonal entries are dropped).  @p pos (2 per row, optional) are
 *  planar positions used for geometric nested dissection (NULL: natural
 *  order).  Returns TRS_OK, TRS_ERR_NUMERIC (not positive definite),
 *  TRS_ERR_NOMEM, TRS_ERR_CANCELLED. */
int spchol_factor(trs_ctx *ctx, size_t n, const int32_t *ptr, const int32_t *adj,
                  const double *val, const double *diag, long pinned, const double *pos,
                  trs_progress *prog, spchol **out);

/** Solve A x = b for two right-hand sides at once: b holds 2 doubles per
 *  row (interleaved), overwritten by x.  @p work: 2 n doubles. */
void spchol_solve2(const spchol *f, double *b, double *work);

/** Entries of L (diagonal included). */
size_t spchol_nnz(const spchol *f);

void spchol_destroy(spchol *f);

/* ---- ARAP --------------------------------------------------------------- */

typedef struct arap_info {
    int iterations;        /* local/global iterations run */
    int backtracks;        /* step halvings taken to avoid new flips */
    int stopped_on_flip;   /* 1 if an iteration was rejected because it flipped triangles */
    int stopped_on_l2;     /* 1 if stopped because L2 stretch would rise */
    double l2_start, l2_end; /* Sander L2 stretch (area-normalised) before / after */
    size_t flipped_start;  /* triangles with negative UV area before / after */
    size_t flipped_end;
    size_t nnz_l;          /* entries of the Cholesky factor (0: CG was used) */
    long cg_iterations;    /* conjugate-gradient iterations (large meshes) */
    double factor_s;       /* seconds: assembly + ordering + factorization */
    double iterate_s;      /* seconds: the iterations */
} arap_info;

/** Refine @p uv (2 per vertex, in/out, counter-clockwise orientation) of a
 *  connected triangle mesh (xyz: 3 per vertex) by up to @p iters
 *  local/global ARAP iterations with cotangent weights; one vertex is
 *  pinned.  Global steps: sparse Cholesky up to ARAP_DIRECT_MAX vertices,
 *  warm-started preconditioned CG above.  An iteration that would create flipped triangles is
 *  backtracked towards the previous iterate; an iteration that would
 *  raise the L2 stretch (Sander 2001) is undone and ends the refinement;
 *  iterations also stop when the largest vertex move is below ARAP_TOL
 *  times the mesh diameter.
 *  @p info optional.  Returns TRS_OK, TRS_ERR_NUMERIC, TRS_ERR_NOMEM,
 *  TRS_ERR_CANCELLED (uv then holds the last accepted iterate). */
int arap_refine(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                double *uv, int iters, int nthreads, trs_progress *prog, arap_info *info);

#endif
