/* terrascene.h - the public C API of terrascene.
 *
 * Copyright (C) 2026 the terrascene authors. GPL-2.0-or-later.
 *
 * terrascene turns a parcel layer (polygons whose attributes hold the area
 * of each vegetation type), elevation points and a texture table into a
 * textured 3D scene: a constrained TIN whose triangles are tagged with their
 * parcel, per-parcel texture coordinates by surface flattening (fast-marching
 * geodesics + classical MDS) or by top-down projection, and a CPU ray caster.
 *
 * OVERVIEW
 *   trs_ctx    A context per thread of use.  Holds the last error message and
 *              the settings (worker threads, memory budget, warning sink).
 *              Every fallible call takes a context first.
 *   trs_scene  The inputs (parcels, elevation, texture table) and everything
 *              derived from them (working CRS and local origin, selection,
 *              TIN, texture coordinates, BVH).  Built on one thread; once the
 *              stages a render needs are built it is read-only for
 *              trs_scene_render(), which may then run from several threads at
 *              once, each with its own trs_ctx.
 *   value structs (trs_camera, trs_render_opts, ...) are plain structs with
 *              an _init function that fills the defaults: always call it
 *              first, then change fields.
 *
 * ERRORS
 *   Every fallible call returns int: TRS_OK (0) or a TRS_ERR_* code.
 *   trs_errstr(code) gives the code's one-line meaning; trs_ctx_errmsg(ctx)
 *   the detail of the last failure on that context (it names the feature id,
 *   field or file), valid until the next call on that context.  On failure a
 *   handle out-parameter is set to NULL.  No call prints, exits or aborts.
 *
 * OWNERSHIP
 *   The caller owns what it passes in: arrays and strings are borrowed for
 *   the duration of the call only; the core copies what it keeps.  Output
 *   buffers are provided by the caller (ask for sizes first).  Pointers the
 *   core returns into its own objects ("borrowed") stay valid until the
 *   object is destroyed or the stage that made them is rebuilt.  Objects the
 *   core allocates are released by their trs_*_destroy (or trs_free for
 *   plain buffers).  Destroying NULL is a no-op.
 *
 * THREADS
 *   A context, and a scene while it is being built, are used by one thread
 *   at a time.  The library starts worker threads (trs_ctx_set_threads) and
 *   joins them before each call returns.  There is no mutable global state
 *   except the test-only allocation-failure hook.
 *
 * UNITS AND COORDINATES
 *   Coordinates that cross this API are in the scene's working CRS (metres),
 *   absolute, unless a field says "relative to the origin".  Internally the
 *   scene works relative to a local origin (the centre of the parcels'
 *   extent) so single-precision stages keep centimetre resolution at UTM
 *   scale.  Z is metres times the scene's z_scale.  Vertical exaggeration is
 *   a render option and never changes the data.  Angles are degrees.
 *
 * PROGRESS
 *   Long calls take `int (*progress)(double fraction, const char *stage,
 *   void *user)` (GDAL's convention): return non-zero to go on, zero to
 *   cancel; the call then returns TRS_ERR_CANCELLED and the scene stays
 *   valid (the stage being built is left unbuilt).  progress may be NULL.
 *   It is called from the calling thread only, at a bounded rate.
 */
#ifndef TERRASCENE_H
#define TERRASCENE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(TRS_BUILDING) && defined(__GNUC__)
#define TRS_API __attribute__((visibility("default")))
#else
#define TRS_API
#endif

#define TRS_VERSION_MAJOR 0
#define TRS_VERSION_MINOR 1
#define TRS_VERSION_PATCH 0
#define TRS_VERSION_STRING "0.1.0"

/* ======================================================================
 * Status codes: one table generates the enum and trs_errstr().
 * ==================================================================== */
#define TRS_STATUS_TABLE(X)                                                    \
    X(TRS_OK, 0, "success")                                                    \
    X(TRS_ERR_MISUSE, 1, "API misuse (NULL handle, bad count, stride or option)") \
    X(TRS_ERR_INPUT, 2, "bad input data (geometry, field or value)")           \
    X(TRS_ERR_NUMERIC, 3, "a numerical method failed")                         \
    X(TRS_ERR_IO, 4, "file or format error")                                   \
    X(TRS_ERR_CRS, 5, "coordinate reference system error")                     \
    X(TRS_ERR_NOMEM, 6, "out of memory")                                       \
    X(TRS_ERR_CANCELLED, 7, "cancelled")                                       \
    X(TRS_ERR_INTERNAL, 8, "internal error (a bug in terrascene)")

#define TRS_STATUS_ENUM_(name, value, text) name = value,
enum trs_status { TRS_STATUS_TABLE(TRS_STATUS_ENUM_) TRS_STATUS_COUNT_ };
#undef TRS_STATUS_ENUM_

/** One-line meaning of a status code ("unknown status" for others).
 *  Returns a static string.  Thread-safe.  Since 0.1. */
TRS_API const char *trs_errstr(int status);

/** Library version, "MAJOR.MINOR.PATCH".  Static string.  Since 0.1. */
TRS_API const char *trs_version(void);

/* ======================================================================
 * Context
 * ==================================================================== */
typedef struct trs_ctx trs_ctx;
typedef struct trs_scene trs_scene;

/** Progress callback: fraction in [0,1], stage name; return 0 to cancel. */
typedef int (*trs_progress_fn)(double fraction, const char *stage, void *user);
/** Warning sink: one message per call (no trailing newline). */
typedef void (*trs_log_fn)(const char *message, void *user);

/** Create a context.
 *  @param[out] out  new context (NULL on failure).
 *  @return TRS_OK, TRS_ERR_MISUSE (out NULL), TRS_ERR_NOMEM.
 *  Free with trs_ctx_destroy.  Any thread.  Since 0.1. */
TRS_API int trs_ctx_create(trs_ctx **out);

/** Destroy a context (NULL: no-op).  Since 0.1. */
TRS_API void trs_ctx_destroy(trs_ctx *ctx);

/** Detail of the last failure on @p ctx ("" if none).  Borrowed, valid
 *  until the next call on ctx.  Returns "" for NULL.  Since 0.1. */
TRS_API const char *trs_ctx_errmsg(const trs_ctx *ctx);

/** Worker threads for long calls: @p n >= 1, or 0 for all cores (default).
 *  @return TRS_OK, TRS_ERR_MISUSE (n < 0 or > 1024).  Since 0.1. */
TRS_API int trs_ctx_set_threads(trs_ctx *ctx, int n);

/** Memory budget in bytes for one dense matrix (default 512 MiB).  Stages
 *  that would exceed it switch to a scalable method (landmark MDS).
 *  @return TRS_OK, TRS_ERR_MISUSE (ctx NULL or bytes < 1 MiB).  Since 0.1. */
TRS_API int trs_ctx_set_mem_budget(trs_ctx *ctx, size_t bytes);

/** Warning sink (NULL: warnings are dropped).  Warnings are data issues that
 *  are not errors (overlapping parcels, parcels outside the elevation
 *  data...).  Called on the calling thread.  Since 0.1. */
TRS_API int trs_ctx_set_log(trs_ctx *ctx, trs_log_fn fn, void *user);

/** Free a plain buffer the core allocated (NULL: no-op).  Since 0.1. */
TRS_API void trs_free(void *ptr);

/** TEST ONLY.  Make the @p n-th allocation from now on (0 = the next) fail,
 *  on this thread; n < 0 disarms.  Returns the number of allocations made
 *  on this thread since the last call (so tests can count a constructor's
 *  allocations and walk the failure point through each).  Since 0.1. */
TRS_API long trs_debug_fail_alloc_after(long n);

/* ======================================================================
 * Scene: inputs
 * ==================================================================== */

/** Scene options. */
typedef struct trs_scene_opts {
    /** Working CRS ("EPSG:n", WKT or PROJ string), or NULL: the parcels'
     *  CRS when it is projected in metres, else the UTM zone of the
     *  parcels' centre. */
    const char *working_crs;
    /** CRS to assume for inputs that come without one (NULL: such inputs
     *  are an error). */
    const char *assume_crs;
    /** Multiplier that turns input Z into metres (default 1; 0.3048 for
     *  feet). */
    double z_scale;
} trs_scene_opts;

/** Fill the defaults.  Since 0.1. */
TRS_API void trs_scene_opts_init(trs_scene_opts *opts);

/** Create an empty scene.
 *  @param opts  options, or NULL for the defaults (copied).
 *  @param[out] out  new scene (NULL on failure).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_CRS (bad working/assume CRS),
 *  TRS_ERR_NOMEM.  Free with trs_scene_destroy.  Since 0.1. */
TRS_API int trs_scene_create(trs_ctx *ctx, const trs_scene_opts *opts, trs_scene **out);

/** Destroy a scene (NULL: no-op).  Since 0.1. */
TRS_API void trs_scene_destroy(trs_scene *scene);

/** Add the parcel layer (once per scene, before elevation).
 *  @param crs    the layer's CRS (EPSG:n / WKT / PROJ), or NULL to use the
 *                scene's assume_crs (error if that is NULL too).
 *  @param n      number of parcels (>= 1).
 *  @param wkb    n WKB geometries (Polygon or MultiPolygon, 2D or Z/M,
 *                ISO or EWKB-less extended codes; Z ignored).
 *  @param wkb_size  n byte sizes.
 *  @param fid    n feature ids (the layer's own, 64-bit; must be unique).
 *  @param nveg   number of vegetation fields (>= 1).
 *  @param veg_names  nveg field names (also the vegetation types matched
 *                against the texture table).
 *  @param areas  n rows of nveg areas (m^2, NaN = NULL), row r at
 *                (const char*)areas + r*row_stride.
 *  @param row_stride  bytes between rows (>= nveg*sizeof(double)).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT (bad geometry, negative /
 *  infinite area, duplicate fid: message names the fid and field),
 *  TRS_ERR_CRS, TRS_ERR_NOMEM.  Invalid (self-intersecting) rings are
 *  rejected with their fid.  Data copied.  Since 0.1. */
TRS_API int trs_scene_add_parcels_wkb(trs_ctx *ctx, trs_scene *scene, const char *crs,
                                      size_t n, const unsigned char *const *wkb,
                                      const size_t *wkb_size, const int64_t *fid,
                                      size_t nveg, const char *const *veg_names,
                                      const double *areas, size_t row_stride);

/** Add elevation points (after the parcels; may be called several times).
 *  @param crs  the points' CRS, or NULL for the scene's assume_crs.
 *  @param xyz  n points of 3 doubles (x, y, z), point i at
 *              (const char*)xyz + i*stride.
 *  @param stride  bytes between points (>= 3*sizeof(double)).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT (NaN/inf coordinate: the
 *  message gives the index), TRS_ERR_CRS, TRS_ERR_NOMEM.  Since 0.1. */
TRS_API int trs_scene_add_points(trs_ctx *ctx, trs_scene *scene, const char *crs, size_t n,
                                 const double *xyz, size_t stride);

/** Add an existing TIN as elevation: n triangles of 9 doubles (x,y,z of
 *  three corners), triangle i at (const char*)xyz + i*stride, stride >=
 *  9*sizeof(double).  Its vertices become elevation points and its
 *  triangles are the terrain's shape between them.  Since 0.1. */
TRS_API int trs_scene_add_tin_triangles(trs_ctx *ctx, trs_scene *scene, const char *crs,
                                        size_t n, const double *xyz, size_t stride);

/** Add a DEM raster as elevation: w x h float32 samples, row-major from the
 *  top row, row stride in bytes; geotransform as GDAL's (gt[0] + col*gt[1]
 *  + row*gt[2], gt[3] + col*gt[4] + row*gt[5], pixel corner convention);
 *  samples equal to nodata (or NaN) are missing.  The TIN is made from the
 *  grid thinned to max_vertices (0: 250000) plus the parcel constraints,
 *  with Z sampled bilinearly.  Since 0.1. */
TRS_API int trs_scene_add_dem(trs_ctx *ctx, trs_scene *scene, const char *crs, size_t w,
                              size_t h, const float *z, size_t row_stride,
                              const double geotransform[6], double nodata,
                              size_t max_vertices);

/** Add the texture table: n rows (id, vegetation type, image path).  Image
 *  paths are used as given (the CLI makes them absolute).  Vegetation types
 *  must be unique (error names the duplicates).  Images are read when the
 *  textures are selected / rendered.  Replaces any earlier table.
 *  Since 0.1. */
TRS_API int trs_scene_set_textures(trs_ctx *ctx, trs_scene *scene, size_t n,
                                   const int64_t *ids, const char *const *vegetation,
                                   const char *const *paths);

/** Give texture row @p row its image in memory (RGBA8, straight alpha, w x h,
 *  row stride in bytes) instead of reading its path.  Copied.  Since 0.1. */
TRS_API int trs_scene_set_texture_rgba(trs_ctx *ctx, trs_scene *scene, size_t row, size_t w,
                                       size_t h, const uint8_t *rgba, size_t row_stride);

/** Scene summary. */
typedef struct trs_scene_info {
    size_t parcels;      /**< parcels added */
    size_t parts;        /**< polygon parts over all parcels */
    size_t points;       /**< elevation points added (after CRS transform) */
    size_t textures;     /**< texture table rows */
    size_t vegetation_fields;
    const char *crs;     /**< working CRS, "EPSG:n" when it has a code, else WKT; borrowed */
    double extent[4];    /**< xmin, ymin, xmax, ymax of parcels and points, working CRS */
    double origin[3];    /**< local origin, working CRS */
    size_t tin_vertices; /**< 0 until the TIN is built */
    size_t tin_triangles;
} trs_scene_info;

/** Summary of the scene.  Borrowed strings live as long as the scene.
 *  @return TRS_OK, TRS_ERR_MISUSE.  Since 0.1. */
TRS_API int trs_scene_get_info(trs_ctx *ctx, const trs_scene *scene, trs_scene_info *out);

/** Parcel @p i (input order): its fid; borrowed. */
TRS_API int trs_scene_parcel_fid(trs_ctx *ctx, const trs_scene *scene, size_t i, int64_t *fid);

/* ======================================================================
 * Texture selection
 * ==================================================================== */
typedef struct trs_select_opts {
    /** Vegetation type used when every area of a parcel is 0 or NULL
     *  (default "unused"). */
    const char *unused_type;
    /** Non-zero (default) to also read every texture image of the table, so
     *  that unreadable images are reported here, all at once. */
    int check_images;
} trs_select_opts;

TRS_API void trs_select_opts_init(trs_select_opts *opts);

/** Pick each parcel's texture: the vegetation field with the largest area;
 *  ties go to the field whose texture row comes first in the table; all
 *  zero/NULL gives the unused type.  Every vegetation field without a
 *  texture row and every unreadable image is listed in one error.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT, TRS_ERR_IO, TRS_ERR_NOMEM.
 *  Since 0.1. */
TRS_API int trs_scene_select_textures(trs_ctx *ctx, trs_scene *scene, const trs_select_opts *opts);

/** Selection result for parcel @p i: texture row (index into the table) and
 *  vegetation type (borrowed: a field name, or the unused type).  Requires
 *  trs_scene_select_textures.  Since 0.1. */
TRS_API int trs_scene_parcel_texture(trs_ctx *ctx, const trs_scene *scene, size_t i,
                                     size_t *texture_row, const char **vegetation);

/** Texture table row: id, vegetation type and path (borrowed). */
TRS_API int trs_scene_texture_row(trs_ctx *ctx, const trs_scene *scene, size_t row,
                                  int64_t *id, const char **vegetation, const char **path);

/* ======================================================================
 * TIN
 * ==================================================================== */
typedef struct trs_tin_opts {
    /** Snap tolerance for nearly coincident parcel vertices / boundaries
     *  (metres, default 0.01). */
    double snap_tolerance;
    /** Refinement: maximum edge length (metres, 0 = none, default 0). */
    double max_edge;
    /** Refinement: minimum angle (degrees, 0 = none, default 0; at most 30).
     *  Refinement (Ruppert style) adds at most 8 vertices per vertex (plus
     *  200000); near very small input angles the bound may not be met. */
    double min_angle;
    /** Non-zero: parcel vertices that carry Z are elevation points too
     *  (default 0). */
    int use_parcel_z;
} trs_tin_opts;

TRS_API void trs_tin_opts_init(trs_tin_opts *opts);

/** Build the constrained TIN (needs parcels and an elevation source).
 *  Rebuilding drops texture coordinates and the BVH.
 *
 *  A constrained Delaunay triangulation (exact predicates) of the
 *  elevation points (plus, for a DEM, its grid thinned to the vertex
 *  budget; for an input TIN, its vertices) in which every parcel ring
 *  segment is an edge or a chain of edges (an input TIN's edges too, as
 *  breaklines, so its surface is kept); away from these it is Delaunay.  It covers the convex hull of the
 *  elevation points and the parcel vertices.  Rules:
 *   - elevation points with the same x, y: one vertex, Z = the mean;
 *   - parcel vertices closer than snap_tolerance to an earlier parcel
 *     vertex become that vertex; a parcel vertex closer than
 *     snap_tolerance to another parcel's boundary segment splits it;
 *     crossing boundaries are split at their intersection; an elevation
 *     point exactly on a boundary splits it (points are never moved); a
 *     parcel vertex within 0.1 mm (or snap_tolerance if smaller) of an
 *     elevation point becomes that point;
 *   - Z of vertices that are not elevation points: bilinear from the DEM
 *     where it has data; else the input TIN triangle containing the
 *     vertex; else linear interpolation in the triangulation of the
 *     elevation points alone, inside their coverage: the points'
 *     Delaunay triangles whose every edge is at most 3 x the local spacing
 *     at one of its ends (sqrt(2 A / n) for the n triangles of area A
 *     around a point).
 *     Outside the data (beyond that coverage, DEM nodata or beyond the
 *     DEM, outside the TIN's triangles) the mesh gets fill vertices
 *     (edges up to 2 median local spacings or the points' mean spacing) and Z is
 *     extrapolated smoothly: the least-squares plane through the data
 *     vertices bordering the gap plus a harmonic fill of the residual
 *     (edge weights 1 / length; exact on planar land).  One warning lists
 *     the parcels concerned with their extrapolated area in m^2 and %
 *     (triangle areas weighted by the share of extrapolated corners) and
 *     names the source ("elevation points", "DEM", "input TIN");
 *   - each triangle is tagged with the parcel that contains it (outer
 *     rings minus holes).  Where parcels overlap, the parcel that comes
 *     first (input order) gets the overlap and one warning lists the
 *     (first, other) fid pairs; land no parcel covers (gaps, slivers,
 *     around the parcels) is "outside".  None of these is an error;
 *   - the surface is the terrain's (the triangulation of the elevation
 *     points alone, or the input TIN): its edges are kept as breaklines
 *     and a boundary gets a vertex wherever it crosses one, so boundaries
 *     are draped on the terrain, not straight 3D lines through hills.
 *     With min_angle > 0 the terrain's edges are released before quality
 *     refinement (every vertex stays on the terrain).
 *  progress: called with stage names "tin: points", "tin: constraints",
 *  "tin: refining", "tin".
 *  @return TRS_OK, TRS_ERR_MISUSE (no parcels / elevation, bad option,
 *  a scene made from a mesh), TRS_ERR_INPUT (fewer than three
 *  non-collinear points...), TRS_ERR_NUMERIC, TRS_ERR_NOMEM,
 *  TRS_ERR_CANCELLED (the previous TIN, if any, is kept).  The TIN is
 *  owned by the scene (trs_scene_get_tin).  One thread at a time per
 *  scene.  Since 0.1. */
TRS_API int trs_scene_build_tin(trs_ctx *ctx, trs_scene *scene, const trs_tin_opts *opts,
                                trs_progress_fn progress, void *user);

/** The TIN, borrowed (valid until the TIN is rebuilt or the scene
 *  destroyed).  Triangles are grouped by parcel: parcel i's triangles are
 *  [parcel_tri_start[i], parcel_tri_start[i+1]); "outside" triangles are
 *  [parcel_tri_start[parcels], triangles).  Corners are counter-clockwise
 *  seen from above. */
typedef struct trs_tin_view {
    size_t vertices;
    const double *xyz;              /**< 3 per vertex, relative to origin */
    double origin[3];               /**< add to xyz for working-CRS coordinates */
    size_t triangles;
    const int32_t *tris;            /**< 3 vertex indices per triangle */
    const int64_t *tri_fid;         /**< parcel fid per triangle, TRS_FID_OUTSIDE for outside */
    const int32_t *tri_parcel;      /**< parcel index per triangle, -1 for outside */
    size_t parcels;
    const size_t *parcel_tri_start; /**< parcels + 1 entries */
} trs_tin_view;

#define TRS_FID_MISS ((int64_t)-1)    /**< id buffer: ray hit nothing */
#define TRS_FID_OUTSIDE ((int64_t)-2) /**< id buffer / tri_fid: land no parcel covers */

/** Borrowed view of the scene's TIN (see trs_tin_view for lifetime).
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, TIN not built).  May be
 *  called from several threads once the TIN is built.  Since 0.1. */
TRS_API int trs_scene_get_tin(trs_ctx *ctx, const trs_scene *scene, trs_tin_view *out);

/** Make a scene from a plain mesh instead of parcels + elevation (for
 *  rendering an OBJ, checks and tests): nv vertices (3 doubles each, any
 *  CRS, z up), nt triangles, optional per-vertex uv (2 doubles each, NULL =
 *  untextured grey).  Every triangle belongs to one pseudo-parcel, fid 0.
 *  Since 0.1. */
TRS_API int trs_scene_create_from_mesh(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                                       const int32_t *tris, const double *uv,
                                       trs_scene **out);

/* ======================================================================
 * Texture coordinates: flattening / projection
 * ==================================================================== */
enum trs_mapping { TRS_MAP_FLATTEN = 0, TRS_MAP_PROJECTION = 1 };
enum trs_uv_scale { TRS_SCALE_FIT = 0, TRS_SCALE_METRIC = 1 };

typedef struct trs_flatten_opts {
    int method;                /**< enum trs_mapping (default FLATTEN) */
    int scale;                 /**< enum trs_uv_scale (default FIT) */
    double metres_per_repeat;  /**< METRIC: ground metres per texture repeat (default 25) */
    int refine;                /**< ARAP refinement iterations (default 8; 0 = off) */
    const double *azimuth;     /**< NULL: map north -> texture +v; else per parcel (input
                                    order) the azimuth (deg clockwise from north) that
                                    texture +v points to; NaN = north */
    size_t landmarks;          /**< landmark count for landmark MDS (0 = auto) */
} trs_flatten_opts;

TRS_API void trs_flatten_opts_init(trs_flatten_opts *opts);

/** Compute texture coordinates for every parcel with opts->method (each
 *  method's result is kept; computing one does not drop the other; the
 *  render cache is dropped).  Per parcel and per connected component of
 *  its triangles: never mirrored, +v towards map north (or opts->azimuth),
 *  FIT: the surface's bounding box fills [0,1]^2 (aspect kept, centred);
 *  METRIC: (u, v) = rotated plane coordinates relative to the scene origin
 *  / metres_per_repeat.  opts NULL: defaults.  Needs the TIN.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_NUMERIC,
 *  TRS_ERR_NOMEM, TRS_ERR_CANCELLED.  Since 0.1. */
TRS_API int trs_scene_flatten(trs_ctx *ctx, trs_scene *scene, const trs_flatten_opts *opts,
                              trs_progress_fn progress, void *user);

/** Texture coordinates of a method, borrowed: 6 doubles per TIN triangle
 *  (u,v of its three corners, v up), and per triangle the surface
 *  (connected component) index within its parcel. */
typedef struct trs_uv_view {
    size_t triangles;
    const double *uv;
    const int32_t *tri_component;
} trs_uv_view;

TRS_API int trs_scene_get_uv(trs_ctx *ctx, const trs_scene *scene, int method, trs_uv_view *out);

/** Distortion of a mapping (Sander et al. 2001 stretch; angle and area
 *  distortion).  Parcel figures scale UV area to surface area first, each
 *  surface (connected component, tri_component) of the parcel on its own;
 *  singular values are those of the map from texture to surface; weights
 *  are surface areas (triangles of zero area carry none). */
typedef struct trs_distortion {
    double l2_stretch;     /**< sqrt(area-weighted mean of squared L2), 1 = isometric */
    double linf_stretch;   /**< max singular value, worst triangle */
    double angle_distortion; /**< area-weighted mean of (s1/s2 + s2/s1)/2, 1 = conformal */
    double area_distortion;  /**< area-weighted mean of (s1*s2 + 1/(s1*s2))/2, 1 = equiareal */
    double surface_area;   /**< m^2 */
    size_t flipped;        /**< triangles whose UV winding is reversed against the parcel */
    size_t mirrored;       /**< triangles of parcels mirrored as a whole */
    size_t triangles;
} trs_distortion;

/** Distortion of @p method for parcel @p parcel (input order), or for the
 *  whole scene when parcel == (size_t)-1.  Since 0.1. */
TRS_API int trs_scene_get_distortion(trs_ctx *ctx, const trs_scene *scene, int method,
                                     size_t parcel, trs_distortion *out);

/** Geodesic distances on a triangle mesh by fast marching (Kimmel-Sethian
 *  1998): nv vertices (3 doubles), nt triangles (3 int32), nsrc source
 *  vertices; dist receives nsrc*nv doubles (row s = distances from
 *  src[s]; +inf where unreachable).  Sources run in parallel threads.
 *  Since 0.1. */
TRS_API int trs_geodesic(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                         const int32_t *tris, size_t nsrc, const int32_t *src, double *dist);

/** Flatten one mesh surface (must be connected, every vertex in a
 *  triangle, triangles counter-clockwise seen from above): uv receives 2
 *  doubles per vertex.  Uses opts->method/scale/refine/landmarks (azimuth
 *  ignored: north = +y).  In METRIC scale, u, v are x, y relative to the
 *  centre of the mesh's bounding box (so a shifted mesh gets the same uv).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT (index out of range,
 *  unused vertex, several connected parts), TRS_ERR_NUMERIC,
 *  TRS_ERR_NOMEM.  Since 0.1. */
TRS_API int trs_mesh_flatten(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                             const int32_t *tris, const trs_flatten_opts *opts, double *uv);

/** Distortion of a per-vertex uv on a mesh (same definitions as above). */
TRS_API int trs_mesh_distortion(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                                const int32_t *tris, const double *uv, trs_distortion *out);

/** SNR_rms(reference, test) = sqrt(sum ref^2 / sum (ref - test)^2) over the
 *  n samples where mask is non-zero (mask NULL = all).  +inf when equal.
 *  Since 0.1. */
TRS_API int trs_snr_rms(trs_ctx *ctx, size_t n, const double *reference, const double *test,
                        const uint8_t *mask, double *out);

/* ======================================================================
 * Rendering
 * ==================================================================== */

/** Camera, working-CRS coordinates (absolute).  Convention (fixed):
 *  z up by default; f = normalize(look - pos), r = normalize(f x up),
 *  u = r x f; pixel (x, y) with y = 0 the top row; film point (fx, fy) in
 *  pixel units: sx = (2 fx / W - 1) tan(vfov/2) W/H,
 *  sy = (1 - 2 fy / H) tan(vfov/2), dir = normalize(f + sx r + sy u); the
 *  hit distance t is along the unit direction; the pixel-centre ray is
 *  (x + 0.5, y + 0.5).  Orthographic (ortho != 0): top-down over
 *  ortho_extent, rays straight down (-z) from above the scene through the
 *  ground point xmin + fx * (xmax - xmin) / W, ymax - fy * (ymax - ymin) / H;
 *  t is measured from the plane z = pos[2]. */
typedef struct trs_camera {
    double pos[3];
    double look[3];
    double up[3];          /**< default (0, 0, 1) */
    double vfov;           /**< vertical field of view, degrees (default 45) */
    int ortho;             /**< non-zero: orthographic top-down */
    double ortho_extent[4];/**< xmin, ymin, xmax, ymax of the ground shown */
} trs_camera;

TRS_API void trs_camera_init(trs_camera *cam);

/** Orbit camera: @p target (NULL: centre of the scene at mean terrain
 *  height), azimuth = compass bearing from target to camera (degrees
 *  clockwise from north, +y), tilt = angle of the view from straight down
 *  (0 top-down, 90 horizontal), distance in metres. */
TRS_API int trs_camera_orbit(trs_ctx *ctx, const trs_scene *scene, const double *target,
                             double azimuth, double tilt, double distance, double vfov,
                             trs_camera *out);

/** A camera that frames the parcels' extent (the land the user cares about;
 *  a mesh scene: the whole mesh) tightly at @p aspect (W/H): the 8 corners
 *  of that extent at the lowest and highest terrain within it fit the 45
 *  degree view both ways with a 2% margin.  Azimuth 200, tilt 55 (an
 *  oblique view from the south-south-west); look = where the view axis
 *  meets the mean terrain height (the orbit target). */
TRS_API int trs_camera_default(trs_ctx *ctx, const trs_scene *scene, double aspect,
                               trs_camera *out);

/** The framing of trs_camera_default for any @p azimuth and @p tilt (tilt
 *  in [0, 90) degrees): the orbit distance and target that fit the same
 *  corners tightly.  trs_camera_default is this at azimuth 200, tilt 55. */
TRS_API int trs_camera_frame(trs_ctx *ctx, const trs_scene *scene, double aspect, double azimuth,
                             double tilt, trs_camera *out);

/** Orthographic top-down camera over @p extent (NULL: the scene's: the TIN's
 *  extent once built, else the parcels').  pos[2] is set above the highest
 *  vertex; rays start above the exaggerated terrain in any case.  The
 *  pixel size is (xmax - xmin) / width; the caller picks the height as
 *  round((ymax - ymin) / pixel size) for square pixels. */
TRS_API int trs_camera_ortho(trs_ctx *ctx, const trs_scene *scene, const double *extent,
                             trs_camera *out);

enum trs_filter { TRS_FILTER_BOX = 0, TRS_FILTER_TENT = 1 };
enum trs_shade_mode { TRS_SHADE_TEXTURE = 0, TRS_SHADE_UNLIT = 1, TRS_SHADE_STRETCH = 2 };

typedef struct trs_render_opts {
    int width, height;     /**< pixels (default 1280 x 800) */
    int spp;               /**< samples per pixel: 1, 4, 9 or 16 (default 4) */
    int filter;            /**< enum trs_filter (default TENT) */
    int method;            /**< which texture coordinates (enum trs_mapping) */
    int shade;             /**< enum trs_shade_mode (default TEXTURE, lit) */
    double sun_azimuth;    /**< degrees clockwise from north (default 315) */
    double sun_altitude;   /**< degrees above the horizon (default 45) */
    double ambient;        /**< ambient light share 0..1 (default 0.35) */
    int shadows;           /**< cast shadows by shadow rays (default 0) */
    int smooth_normals;    /**< vertex normals instead of face normals (default 1) */
    double exaggeration;   /**< vertical exaggeration (default 1): z is scaled about the
                                mean vertex height, so a camera aimed at the terrain stays
                                aimed at it; the BVH is rebuilt when it changes */
    double haze;           /**< haze density per km (0 = off, default 0) */
    int outlines;          /**< draw parcel edges (default 0) */
    double outline_width;  /**< outline width in pixels (default 1.5) */
    uint8_t sky_top[3], sky_horizon[3]; /**< sky gradient */
    int preview;           /**< non-zero: half resolution, 1 spp, no shadows */
    double stretch_max;    /**< STRETCH shade: L2 value at the top of the colour scale (default 2) */
    int composite_sky;     /**< non-zero: the sky is composited into rgba where rays miss
                                (alpha 255 everywhere); 0 (default): straight alpha, alpha =
                                covered share of the pixel, 0 where nothing was hit */
} trs_render_opts;

TRS_API void trs_render_opts_init(trs_render_opts *opts);

/** Output buffers, caller-provided (NULL: not wanted), width x height,
 *  row-major from the top row.  In preview mode the buffers are still
 *  width x height (each preview pixel covers 2x2). */
typedef struct trs_render_buffers {
    uint8_t *rgba;        /**< RGBA8 straight alpha, alpha 0 where nothing was hit */
    size_t rgba_stride;   /**< bytes per row (0: 4*width) */
    float *depth;         /**< t of the pixel-centre ray, +inf on a miss */
    int64_t *fid;         /**< parcel fid, TRS_FID_MISS, TRS_FID_OUTSIDE */
    int32_t *tri;         /**< TIN triangle index, -1 on a miss */
} trs_render_buffers;

typedef struct trs_render_stats {
    double build_ms;      /**< BVH build in this call (0 if cached) */
    double render_ms;     /**< casting and shading */
    uint64_t rays;        /**< primary rays (W*H*spp) */
    uint64_t shadow_rays;
    int threads;
    size_t triangles;
} trs_render_stats;

/** Render the scene.  The output is bit-identical for any thread count.
 *  Textures: with a selection, each parcel's texture row with the texture
 *  coordinates of opts->method (parcels without them are drawn in a neutral
 *  colour); "outside" land in a neutral ground texture; a scene from a mesh
 *  uses texture row 0 if the table has one, else a built-in checker (grey
 *  without uv).  STRETCH shading needs the method's texture coordinates.
 *  rgba gets straight alpha (the share of samples that hit) unless
 *  opts->composite_sky.  Progress is reported per tile; cancel returns
 *  TRS_ERR_CANCELLED with the buffers partly written.
 *  Builds the BVH on first use (not thread-safe then; call
 *  trs_scene_prepare_render first to render from several threads).
 *  @param stats  optional out.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO (a texture image),
 *  TRS_ERR_NOMEM, TRS_ERR_CANCELLED.  Since 0.1. */
TRS_API int trs_scene_render(trs_ctx *ctx, trs_scene *scene, const trs_camera *cam,
                             const trs_render_opts *opts, const trs_render_buffers *bufs,
                             trs_render_stats *stats, trs_progress_fn progress, void *user);

/** Build what rendering needs (BVH, vertex normals, texture images and
 *  mipmaps, outline masks, the stretch of @p method when its texture
 *  coordinates exist) so that the scene can then be rendered from several
 *  threads at once, each with its own context.  The BVH is built for the
 *  exaggeration of the last render (1 if none): render concurrently only
 *  with that exaggeration.  @return TRS_OK, TRS_ERR_MISUSE (no TIN),
 *  TRS_ERR_IO (a texture image), TRS_ERR_NOMEM.  Since 0.1. */
TRS_API int trs_scene_prepare_render(trs_ctx *ctx, trs_scene *scene, int method);

#ifdef __cplusplus
}
#endif
#endif /* TERRASCENE_H */
