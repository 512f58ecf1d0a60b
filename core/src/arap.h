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
 *  order); with @p nthreads > 1 the two halves of the first dissection
 *  split are factored on two threads (the same factor, bit for bit).
 *  Returns TRS_OK, TRS_ERR_NUMERIC (not positive definite),
 *  TRS_ERR_NOMEM, TRS_ERR_CANCELLED. */
int spchol_factor(trs_ctx *ctx, size_t n, const int32_t *ptr, const int32_t *adj,
                  const double *val, const double *diag, long pinned, const double *pos,
                  int nthreads, trs_progress *prog, spchol **out);

/** Solve A x = b for two right-hand sides at once: b holds 2 doubles per
 *  row (interleaved), overwritten by x.  @p work: 2 n doubles. */
void spchol_solve2(const spchol *f, double *b, double *work);

/** Entries of L (diagonal included). */
size_t spchol_nnz(const spchol *f);

void spchol_destroy(spchol *f);

/* ---- ARAP --------------------------------------------------------------- */

typedef struct arap_info {
    int iterations;        /* local/global iterations run (global steps taken) */
    int backtracks;        /* step halvings taken to avoid new flips */
    int stopped_on_flip;   /* 1 if an iteration was rejected because it flipped triangles */
    int converged;         /* 1 if the energy stopped falling (ARAP_ENERGY_RTOL), reached
                              ~0, or the vertices stopped moving; 0 if stopped by the cap
                              or the flip guard */
    double energy_start;   /* ARAP energy sum_t A_t ||J_t - R_t||_F^2 (m^2) at the start */
    double energy_end;     /* ... at the result */
    size_t flipped_start;  /* triangles with negative UV area before / after */
    size_t flipped_end;
    size_t nnz_l;          /* entries of the Cholesky factor (0: CG was used) */
    long cg_iterations;    /* conjugate-gradient iterations (large meshes) */
    double factor_s;       /* seconds: assembly + ordering + factorization */
    double iterate_s;      /* seconds: the iterations */
} arap_info;

/** ARAP energy of @p uv (2 per vertex) on the mesh: sum over triangles of
 *  area * ||J - R||_F^2, J the Jacobian from the triangle's isometric
 *  layout to UV and R the closest rotation (cotangent form, as
 *  arap_refine minimises it).  Metres squared. */
double arap_energy(const double *xyz, size_t nt, const int32_t *tri, const double *uv);

/** Refine @p uv (2 per vertex, in/out, counter-clockwise orientation) of a
 *  connected triangle mesh (xyz: 3 per vertex) by local/global ARAP
 *  iterations with cotangent weights (Liu et al. 2008); one vertex is
 *  pinned.  Global steps: sparse Cholesky up to ARAP_DIRECT_MAX vertices,
 *  warm-started preconditioned CG above; each iteration lowers the
 *  energy (arap_energy).  Stops when converged: an iteration lowers the
 *  energy by less than ARAP_ENERGY_RTOL (1e-4) of itself, the energy is
 *  below ARAP_ENERGY_ATOL times the surface area, or no vertex moves more
 *  than ARAP_TOL of the diameter; or after @p iters iterations (the cap);
 *  or when an iteration would create flipped triangles even after
 *  ARAP_MAX_HALVINGS step halvings (backtracked towards the previous
 *  iterate, which is kept).  Flipped triangles left are repaired locally.
 *  @p info optional.  Returns TRS_OK, TRS_ERR_NUMERIC, TRS_ERR_NOMEM,
 *  TRS_ERR_CANCELLED (uv then holds the last accepted iterate). */
int arap_refine(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                double *uv, int iters, int nthreads, trs_progress *prog, arap_info *info);

#endif
