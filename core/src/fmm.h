/* fmm.h - geodesic distances by fast marching on triangulated domains
 * (Kimmel & Sethian 1998), fmm.c.  Plain arrays.  GPL-2.0-or-later. */
#ifndef TRS_FMM_H
#define TRS_FMM_H

#include "trs_internal.h"

/** Immutable mesh connectivity prepared once for many fast-marching runs
 *  (vertex -> incident triangles, edge lengths...).  Thread-safe to share
 *  between concurrent fmm_run calls.
 *
 *  Memory: 32 bytes per update entry (two per stencil; a stencil per
 *  triangle corner, two where an obtuse angle is unfolded), plus 32 bytes
 *  per vertex (offsets, coordinates).  On steep terrain grids (~7.3
 *  stencils per vertex, 63% of triangles obtuse) that is ~500 bytes per
 *  vertex held: ~100 MB at 200,704 vertices (was ~840 bytes/vertex with
 *  56-byte entries).  fmm_mesh_create peaks at about 1.8x that while the
 *  stencils are staged (48 bytes each) and grouped.  FMM_MESH_WIDE adds
 *  up to 2 stencils per acute corner (~1.5-2x).  Bounded: O(nv + nt). */
typedef struct fmm_mesh fmm_mesh;

int fmm_mesh_create(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                    fmm_mesh **out);
void fmm_mesh_destroy(fmm_mesh *m);

/** Linear k x k subdivision of every triangle (same polyhedral surface,
 *  k^2 times the triangles): fast marching on it converges to the exact
 *  polyhedral geodesics of the input.  Vertex i of the input stays vertex
 *  i; new edge and interior points follow.  Outputs allocated with
 *  trs_malloc (free with trs_mfree).  k in 1..64. */
int fmm_subdivide(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                  int k, size_t *nv_out, double **xyz_out, size_t *nt_out, int32_t **tri_out);

/** fmm_mesh_create_ex flags. */
enum fmm_mesh_flags {
    /** Also give each acute corner C of triangle (A, B, C) the two wider
     *  stencils through the vertex across AB (when it unfolds inside the
     *  angle ACB).  More accurate on stretched triangles (steep terrain:
     *  mean error 0.42% -> 0.34% in test_fmm), about 1.5-2x the time and
     *  memory.  trs_geodesic and `terrascene geodesic` use it; the MDS path
     *  (fmm_mesh_create) does not. */
    FMM_MESH_WIDE = 1u
};

/** fmm_mesh_create with options (flags: enum fmm_mesh_flags). */
int fmm_mesh_create_ex(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                       unsigned flags, fmm_mesh **out);

/** Distances from @p nsrc sources, row s of @p dist (nv doubles) from
 *  src[s]; sources spread over @p nthreads threads.  +inf unreachable. */
int fmm_distances(trs_ctx *ctx, const fmm_mesh *m, size_t nsrc, const int32_t *src,
                  double *dist, int nthreads, trs_progress *prog);

/** Local update solvers (fmm_mesh_set_solver; set before any run). */
enum fmm_solver {
    FMM_SOLVER_POINT = 0,  /**< default: circular front from a virtual point source */
    FMM_SOLVER_PLANAR = 1  /**< Kimmel-Sethian planar front */
};
void fmm_mesh_set_solver(fmm_mesh *m, int solver);

/** The mesh's vertex coordinates relative to their centroid (3 per
 *  vertex, borrowed, valid while the mesh lives). */
const double *fmm_mesh_xyz(const fmm_mesh *m);

/** Vertex count of a prepared mesh. */
size_t fmm_mesh_vertices(const fmm_mesh *m);

/** Bytes the prepared mesh holds; *peak (optional): bytes held at the
 *  peak of its creation (both exact for the arrays, allocator overhead
 *  aside). */
size_t fmm_mesh_bytes(const fmm_mesh *m, size_t *peak);

/** Diagnostics: triangle corners with an obtuse angle, and how many of
 *  them were split by unfolding (the rest get edge updates only). */
void fmm_mesh_stats(const fmm_mesh *m, size_t *obtuse, size_t *unfolded);

#endif
