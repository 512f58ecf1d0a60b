/* tin.h - constrained Delaunay TIN with parcel tags (tin.c).
 * Plain arrays only; no GDAL.  GPL-2.0-or-later.
 *
 * Rules (documented for users in terrascene.h, trs_scene_build_tin):
 *  - Elevation points with the same (x, y) become one vertex whose Z is the
 *    mean of their Z values.
 *  - Every parcel ring segment is an edge or a chain of edges.  Ring
 *    vertices closer than snap_tolerance to an earlier ring vertex become
 *    that vertex; a ring vertex closer than snap_tolerance to another ring's
 *    segment splits that segment; a crossing vertex made on another
 *    segment splits it only when that segment runs along it (within
 *    TIN_STEINER_SNAP_SIN), never at a corner; crossing segments are split
 *    at their intersection; an elevation point exactly on a segment splits
 *    it (elevation points are never moved); a ring vertex within 0.1 mm (or
 *    snap_tolerance if smaller) of an elevation point becomes that point.
 *    A segment shared by neighbours (same two end vertices, after
 *    snapping) is inserted once: the neighbour's ring marks the same chain
 *    of edges, so exactly shared boundaries stay shared with any snap
 *    tolerance, 0 included, and snapping moves nothing already exact.
 *  - Z of vertices that are not elevation points: zfunc (DEM) when given and
 *    finite there (NaN = no data here: nodata or outside the DEM); else the
 *    input TIN triangle containing it; else linear interpolation in the
 *    Delaunay triangulation of the elevation points alone, inside its
 *    coverage: the triangles whose every edge is at most TIN_COVER_K (3)
 *    x the local spacing at one of its ends (sqrt(2 A / n) for the n
 *    triangles of area A around a point).  Everywhere else (outside that coverage, where zfunc
 *    is NaN, outside the input TIN) Z is extrapolated: the uncovered part
 *    gets fill vertices (a refinement of it to edges of TIN_FILL_K (2)
 *    median local spacings or the mean point spacing; a segment passing an
 *    elevation point closer than 5 % of that is split at the point's foot,
 *    which takes the point's Z), then the extrapolated vertices take the
 *    least-squares plane of the data vertices bordering them (across a
 *    nearly straight border, TIN_TREND_ASPECT: all the data's slope) plus a
 *    harmonic fill of the residual (1/length edge weights): smooth, exact
 *    on planar land.  The parcels concerned are listed in one warning with
 *    their extrapolated area (m^2 and %), naming the source (src_kind).
 *  - Tags: a triangle belongs to a parcel when it lies inside the parcel
 *    (outer rings minus holes, by ring parity).  Where parcels overlap, the
 *    parcel that comes first in input order gets the triangle, and one
 *    warning lists the (first, other) fid pairs.  Land no parcel covers
 *    (gaps, slivers, around the parcels) is "outside" (-1).
 *  - The terrain is the piecewise-linear surface of the Delaunay
 *    triangulation of the elevation points (for a DEM: of the thinned
 *    grid; for an input TIN: the input's own triangles), and the mesh has
 *    exactly that surface: the terrain's edges are breaklines (constraints
 *    that belong to no parcel), so a parcel vertex lands inside one terrain
 *    triangle (or splits a terrain edge), and a boundary segment gets a
 *    Steiner vertex wherever it crosses a terrain edge (Z linear along that
 *    edge; the segment bends through the edge's end only when the crossing
 *    is within 1e-8 m of it or too close to be inserted).  Boundaries are draped on the terrain, never
 *    straight 3D lines through hills; no triangle is steeper than the
 *    terrain's steepest (with a DEM, Steiner vertices take the DEM's
 *    bilinear Z instead, like every vertex that is not a grid point).
 *    The mesh is Delaunay except across constraints (parcel segments and
 *    terrain edges).
 *  - Refinement: max_edge alone keeps the terrain's edges (they are split
 *    like parcel segments).  min_angle > 0 releases them first (their own
 *    small angles would make quality refinement cascade without end): the
 *    mesh is then constrained Delaunay on the parcel segments only, every
 *    vertex still on the terrain, the surface between vertices a chord of
 *    it.  Angles between two constrained edges are not refined; segments
 *    with one corner end are split on concentric shells.  Refinement never
 *    inserts a vertex that would make a triangle of plan area below 1e-4
 *    m^2 (TIN_REFINE_MIN_AREA); the coverage's boundary stays a breakline
 *    through max_edge refinement (min_angle releases it like every terrain
 *    edge).
 *  - The mesh covers the convex hull of the elevation points and the parcel
 *    vertices. */
#ifndef TRS_TIN_H
#define TRS_TIN_H

#include "trs_internal.h"

/** A chord that divides a parcel (mixed-crop strips, strips.c): a
 *  straight segment from a to b inside the parcel, each end on a segment of
 *  one of its rings (ring_a's segment from vertex seg_a to seg_a + 1, in
 *  ring order, wrapping; likewise b).  tin_build makes it a chain of edges
 *  (a breakline of no parcel) whose ends split those boundary segments. */
typedef struct tin_cut {
    double a[2], b[2];
    int32_t ring_a, seg_a, ring_b, seg_b;
} tin_cut;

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
    /* what the elevation is, for messages (TIN_SRC_*; AUTO: DEM when
     * zfunc is set, else input TIN when tri_xyz is, else points) */
    int src_kind;
    /* optional chords inserted after the parcel boundaries (NULL: none) */
    const tin_cut *cuts;
    size_t ncuts;
} tin_input;

enum { TIN_SRC_AUTO = 0, TIN_SRC_POINTS = 1, TIN_SRC_DEM = 2, TIN_SRC_TIN = 3 };

/** The mesh.  Triangles are grouped by parcel (parcel_tri_start, nparcels+1
 *  entries), outside triangles last; CCW seen from above. */
typedef struct tin_mesh {
    size_t nv;
    double *xyz;              /* 3 per vertex, relative to origin */
    size_t nt;
    int32_t *tri;             /* 3 per triangle */
    int32_t *tri_parcel;      /* parcel index, -1 outside */
    size_t nparcels;
    size_t *parcel_tri_start; /* nparcels + 1 (+1 spare: the end of "outside") */
    /* statistics (added by the TIN module) */
    size_t nv_points;         /* vertices that are elevation points */
    double seconds[4];        /* CPU seconds of the calling thread: points, constraints, refinement, Z+tags+mesh
                               * (the Z pass runs on the ctx's threads, its workers' share is not in [3]) */
} tin_mesh;

/** Fill the defaults of trs_tin_opts (snap 0.01 m, no refinement). */
void tin_opts_defaults(trs_tin_opts *o);

/** Build the constrained TIN.  opts NULL = defaults.  prog may be NULL.
 *  Z of the vertices that are not elevation points is computed on the
 *  ctx's worker threads (one thread when in->zfunc is set: the callback
 *  need not be thread-safe); the result does not depend on the count.
 *  Returns TRS_OK, TRS_ERR_INPUT (fewer than three non-collinear points),
 *  TRS_ERR_NUMERIC, TRS_ERR_INTERNAL, TRS_ERR_NOMEM, TRS_ERR_CANCELLED;
 *  on failure *out = NULL and nothing leaks. */
int tin_build(trs_ctx *ctx, const tin_input *in, const trs_tin_opts *opts,
              trs_progress *prog, tin_mesh **out);
void tin_mesh_destroy(tin_mesh *m);

/* ---- io_tin.c (GDAL edge) ----
 * Write the scene's TIN to @p path: ".gpkg" = GeoPackage, layer "tin", one
 * Polygon Z per triangle (ring = the three corners, closed), fields
 * parcel_fid (Integer64, NULL for outside) and texture (parcel_tex[parcel
 * index], ground_tex for outside; NULL when not given); ".obj" = Wavefront
 * OBJ, "v x y z" once per vertex, groups "g parcel_<fid>" in parcel order
 * then "g outside", faces "f a b c" counter-clockwise from above.  Both in
 * the working CRS (origin added).  An existing file is replaced.
 * TRS_ERR_MISUSE (no TIN, bad extension), TRS_ERR_IO. */
int io_tin_write(trs_ctx *ctx, const trs_scene *s, const char *path, const char *const *parcel_tex,
                 const char *ground_tex);

#endif
