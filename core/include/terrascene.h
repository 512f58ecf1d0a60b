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
 *  that would exceed it switch to a scalable method (landmark MDS).  It
 *  also bounds one decoded texture image (with its mip chain) and the
 *  vertices a TIN refinement (max_edge) may add; beyond it they are
 *  refused before anything is allocated.
 *  @return TRS_OK, TRS_ERR_MISUSE (ctx NULL or bytes < 1 MiB).  Since 0.1. */
TRS_API int trs_ctx_set_mem_budget(trs_ctx *ctx, size_t bytes);

/** Warning sink (NULL: warnings are dropped).  Warnings are data issues that
 *  are not errors (overlapping parcels, parcels outside the elevation
 *  data...).  Called on the calling thread.  Since 0.1. */
TRS_API int trs_ctx_set_log(trs_ctx *ctx, trs_log_fn fn, void *user);

/** Free a plain buffer the core allocated (NULL: no-op).  Since 0.1. */
TRS_API void trs_free(void *ptr);

/** The library's allocator, for front ends whose buffers go to or come
 *  from the library (released with trs_free): the core's own wrapper, so
 *  trs_debug_fail_alloc_after reaches them too.  trs_alloc_resize is
 *  realloc of @p count x @p size bytes with the product checked for
 *  overflow.  NULL on failure (the old block is then kept).  Since 0.2. */
TRS_API void *trs_alloc(size_t size);
TRS_API void *trs_alloc_resize(void *ptr, size_t count, size_t size);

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
     *  CRS when it is projected in metres and its scale error at the
     *  parcels' centre is at most TRS_CRS_MAX_SCALE_ERROR, else the UTM
     *  zone of the parcels' centre.  A working CRS given here must be
     *  projected in metres (checked by trs_scene_create) and within
     *  TRS_CRS_MAX_SCALE_ERROR at the parcels' centre (checked by
     *  trs_scene_add_parcels_wkb: TRS_ERR_CRS naming its scale factor). */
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

/** trs_scene_add_parcels_wkb with a progress callback (stage "parcels",
 *  then "parcels: ring check" inside long rings, whose simplicity check is
 *  O(n log n): a 1M-vertex ring takes under a second).  Returning 0 from
 *  @p progress cancels: TRS_ERR_CANCELLED, and the scene stays without
 *  parcels.  Parcel vertices beyond 1e12 in their CRS or 1e9 m in the
 *  working CRS, and Z beyond 1e6 m after z_scale, are TRS_ERR_INPUT naming
 *  the fid (both functions).  Since 0.1. */
TRS_API int trs_scene_add_parcels_wkb_progress(trs_ctx *ctx, trs_scene *scene, const char *crs,
                                               size_t n, const unsigned char *const *wkb,
                                               const size_t *wkb_size, const int64_t *fid,
                                               size_t nveg, const char *const *veg_names,
                                               const double *areas, size_t row_stride,
                                               trs_progress_fn progress, void *user);

/** Add elevation points (after the parcels; may be called several times).
 *  @param crs  the points' CRS, or NULL for the scene's assume_crs.
 *  @param xyz  n points of 3 doubles (x, y, z), point i at
 *              (const char*)xyz + i*stride.
 *  @param stride  bytes between points (>= 3*sizeof(double)).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT (NaN/inf coordinate, x/y
 *  beyond 1e9 m in the working CRS, Z overflowing or beyond 1e6 m after
 *  z_scale: the message gives the index and the point), TRS_ERR_CRS,
 *  TRS_ERR_NOMEM.  Since 0.1. */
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
 *  + row*gt[2], gt[3] + col*gt[4] + row*gt[5], pixel corner convention) in
 *  the DEM's own CRS @p crs (NULL: the scene's assume_crs); samples equal
 *  to nodata (compared as double and as float) or NaN are missing.
 *  The DEM is kept in its own CRS, never warped: a TIN vertex's Z is the
 *  DEM's bilinear value at that vertex transformed into the DEM's CRS
 *  (renormalised over the neighbouring cells that have data; none: no
 *  value, and the TIN's rule for "outside the data" applies).  At
 *  trs_scene_build_tin, the cells under the parcels' extent (plus 2 cells)
 *  are triangulated adaptively (greedy insertion, Garland & Heckbert 1995)
 *  to trs_tin_opts.dem_tolerance, at most max_vertices cells (0: no cap;
 *  a cap that stops it early gives a warning).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_INPUT (every cell nodata, zero,
 *  degenerate or non-finite pixel size, a value that is infinite or
 *  overflows float with the z-scale, fewer than 3 cells with data under
 *  the parcels, no overlap with the parcels: the message says which),
 *  TRS_ERR_CRS, TRS_ERR_NOMEM.  Data copied.  Since 0.1. */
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
 *  row stride in bytes) instead of reading its path.  Copied.  Transparent
 *  pixels (alpha < 255), here as in images read from paths, are composited
 *  once over the neutral ground texture of "outside" land (tiled texel for
 *  texel) and the image becomes opaque, with a warning; they never render
 *  as the RGB under them.  Since 0.1. */
TRS_API int trs_scene_set_texture_rgba(trs_ctx *ctx, trs_scene *scene, size_t row, size_t w,
                                       size_t h, const uint8_t *rgba, size_t row_stride);

/* ---- Inputs from files (GDAL/OGR), the same rules for every front end ----
 *
 * A source is "PATH[:LAYER]": any OGR vector format (GeoPackage, Shapefile,
 * GeoJSON, CSV, ...) or, for elevation, a GDAL raster.  LAYER may be left
 * out when the dataset has one suitable layer (else the error lists them).
 * Every message names the file, the layer, and the feature id or field.
 *
 * GDAL and PROJ are loaded on first use (the library does not link them; a
 * process that reads no GIS file and names no CRS, e.g. one that only
 * loads a scene file and renders, never maps them; inside QGIS the copy
 * QGIS has loaded is used).  A call that needs one that cannot be loaded
 * returns TRS_ERR_IO: "<file or CRS>: GDAL could not be loaded (<the
 * loader's cause>)".  Thread-safe; since 0.1.
 *
 * Texture table rule (one for all front ends, files and in-memory tables
 * alike): a CSV with a header row `id,vegetation,path`, or any OGR table
 * with those fields (names matched case-insensitively); `id` may be absent
 * (the row number from 1 is used); rows whose cells are all empty are
 * skipped; any other row with an empty id, vegetation or path is an error
 * naming the row; an id is an integer ("3.0" is accepted); values are
 * trimmed; vegetation types must be unique; image paths relative to the
 * table's folder are made absolute against it (lexically). */

/** What was read, for reports.  Fixed-size strings (cut if longer). */
typedef struct trs_source_info {
    char path[1024];     /**< dataset path as opened */
    char layer[256];     /**< layer name ("" for a raster) */
    char driver[64];     /**< GDAL driver short name (parcels) */
    char crs[1024];      /**< the source's CRS as read ("" when it has none) */
    const char *kind;    /**< "parcels", "points", "tin", "dem" or "textures" (static) */
    size_t items;        /**< features, points, triangles, DEM cells or rows read */
} trs_source_info;

/** Read the parcel layer @p spec with the @p nveg vegetation fields @p veg
 *  and add it to the scene (trs_scene_add_parcels_wkb).  A layer without a
 *  CRS uses the scene's assume_crs.  @param info  optional out.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO (file, layer, missing field),
 *  TRS_ERR_INPUT, TRS_ERR_CRS, TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_scene_read_parcels(trs_ctx *ctx, trs_scene *scene, const char *spec, size_t nveg,
                                   const char *const *veg, trs_source_info *info);

/** Read elevation from @p spec and add it: a vector layer of points (Z from
 *  the geometry, or from the numeric field @p z_field when not NULL), a TIN
 *  layer of triangle PolygonZ features, or a raster (a DEM, band 1; tried
 *  when the dataset has no vector layer).  @return as
 *  trs_scene_read_parcels.  Since 0.2. */
TRS_API int trs_scene_read_elevation(trs_ctx *ctx, trs_scene *scene, const char *spec,
                                     const char *z_field, trs_source_info *info);

/** Read the texture table @p spec (rule above) and set it on the scene
 *  (trs_scene_set_textures).  Since 0.2. */
TRS_API int trs_scene_read_textures(trs_ctx *ctx, trs_scene *scene, const char *spec,
                                    trs_source_info *info);

/** A texture table read from a file without a scene (for dialogs). */
typedef struct trs_texture_table trs_texture_table;

/** Read a texture table (rule above).  *out NULL on failure; release with
 *  trs_texture_table_destroy.  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO,
 *  TRS_ERR_INPUT, TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_texture_table_read(trs_ctx *ctx, const char *spec, trs_texture_table **out);

/** The same rule over a table the caller holds (a QGIS layer in memory):
 *  @p names the @p ncols column names, @p cells nrows x ncols texts row by
 *  row (NULL = unset), @p base_dir the folder relative paths are joined to
 *  (NULL: kept as given), @p where names the table in messages (NULL:
 *  "texture table").  Copied.  Since 0.2. */
TRS_API int trs_texture_table_from_rows(trs_ctx *ctx, const char *where, size_t ncols,
                                        const char *const *names, size_t nrows,
                                        const char *const *cells, const char *base_dir,
                                        trs_texture_table **out);
TRS_API void trs_texture_table_destroy(trs_texture_table *table);
/** Number of rows (0 for NULL). */
TRS_API size_t trs_texture_table_count(const trs_texture_table *table);
/** Row @p i: id, vegetation type and absolute image path (borrowed, valid
 *  while the table lives).  @return TRS_OK, TRS_ERR_MISUSE. */
TRS_API int trs_texture_table_row(trs_ctx *ctx, const trs_texture_table *table, size_t i,
                                  int64_t *id, const char **vegetation, const char **path);

/** The parcel field the chosen texture's path is written to by default. */
#define TRS_TEXTURE_FIELD "Texture_image"

enum trs_field_type { TRS_FIELD_STRING = 0, TRS_FIELD_REAL = 1 };
enum trs_write_method { TRS_WRITE_TRANSACTION = 1, TRS_WRITE_COPY_RENAME = 2,
                        /** on failure only: a multi-file replacement stopped
                         *  half-way; a journal beside the data completes it
                         *  on the next open (the message says so).  Since 0.2. */
                        TRS_WRITE_PARTIAL = 3 };

/** Write one field of the features of layer @p spec, all of them or none
 *  (the user's data is never left half-written).  Feature fid[i] gets
 *  str[i] (TRS_FIELD_STRING) or num[i] (TRS_FIELD_REAL, NaN = NULL); the
 *  field is created when missing.  Formats with transactions (GeoPackage,
 *  SQLite, PostgreSQL) are written in one transaction rolled back on any
 *  error (after checking the free space it needs); others are written on a
 *  copy beside the original, re-opened and verified (feature count, every
 *  value read back), that replaces it only then (symlinks, mode and owner
 *  kept; a hard-linked file is refused; a value the encoding cannot store
 *  is refused).  Formats with 10-character names (Shapefile) cut
 *  a longer name (a warning says so); the name used goes to @p used_name
 *  (may be NULL).  @param method  optional out: enum trs_write_method.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO, TRS_ERR_INPUT (unknown fid,
 *  a field of another type, a value the format cannot hold), TRS_ERR_NOMEM.
 *  Since 0.2. */
TRS_API int trs_layer_write_field(trs_ctx *ctx, const char *spec, const char *field, int type,
                                  size_t n, const int64_t *fid, const char *const *str,
                                  const double *num, char *used_name, size_t used_size,
                                  int *method);

/** An output file written safely: to a temporary file beside @p path that
 *  replaces it only at trs_output_commit, after it was flushed, checked
 *  (non-empty, readable back) and fsync'd, keeping the old file's mode and
 *  owner and writing through a symlink.  What the caller writes goes to
 *  trs_output_tmp_path.  Since 0.2. */
typedef struct trs_output trs_output;

/** Start an output.  *out NULL on failure.  @return TRS_OK, TRS_ERR_MISUSE,
 *  TRS_ERR_IO (folder not writable, a hard-linked target), TRS_ERR_NOMEM. */
TRS_API int trs_output_begin(trs_ctx *ctx, const char *path, trs_output **out);
/** The temporary file to write (borrowed, valid until commit or abort). */
TRS_API const char *trs_output_tmp_path(const trs_output *out);
/** Check and rename into place; frees @p out whatever the result (on
 *  failure the old file is kept).  @return TRS_OK, TRS_ERR_IO. */
TRS_API int trs_output_commit(trs_ctx *ctx, trs_output *out);
/** Drop the temporary file; frees @p out (NULL: no-op). */
TRS_API void trs_output_abort(trs_output *out);
/** 1 when writing @p output would overwrite the input @p input_spec
 *  ("PATH[:LAYER]"; the same file through links, or one of a Shapefile's
 *  files), 0 when not (or when the spec cannot be read). */
TRS_API int trs_output_collides(trs_ctx *ctx, const char *output, const char *input_spec);
/** 1 when @p a and @p b name the same existing file (device and inode). */
TRS_API int trs_same_file(const char *a, const char *b);

/** Write w x h pixels of @p channels (1, 3 or 4) 8-bit channels as an image,
 *  format by the extension (.png, .jpg/.jpeg, .tif/.tiff), rows of
 *  @p row_stride bytes (0: w * channels) from the top.  Written to a
 *  temporary file beside @p path, read back and checked, then renamed over
 *  it: a failed write leaves an existing file as it was (also for the
 *  GeoTIFF below).
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO (naming the file).  Since 0.2. */
TRS_API int trs_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels,
                            const uint8_t *px, size_t row_stride);

/** The same as a georeferenced GeoTIFF: GDAL geotransform @p gt (pixel
 *  corners) and CRS @p crs (EPSG:n, WKT or PROJ text; NULL or "" = none);
 *  RGBA gets its alpha as band 4.  @return TRS_OK, TRS_ERR_MISUSE,
 *  TRS_ERR_IO, TRS_ERR_CRS, TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_image_write_geotiff(trs_ctx *ctx, const char *path, int w, int h, int channels,
                                    const uint8_t *px, size_t row_stride, const double gt[6],
                                    const char *crs);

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

/** Largest relative scale error of lengths (max |h-1|, |k-1|: meridional
 *  and parallel scale factors from PROJ's proj_factors, at the parcels'
 *  centre; areas then err by about twice that) for which a projected CRS in
 *  metres is used as the working CRS: 0.5 %.  UTM keeps within 0.1 % over
 *  its zone (0.4 % half a zone beyond it); Web Mercator (EPSG:3857) is about
 *  1/cos(latitude) (1.2441 east-west, 1.2495 north-south at 36.6 N).
 *  A parcel layer in a CRS beyond it gets the UTM zone of its centre (with
 *  a warning); a working_crs beyond it is an error naming its scale factor. */
#define TRS_CRS_MAX_SCALE_ERROR 0.005

/** How the working CRS was chosen (trs_crs_report.choice). */
enum trs_crs_choice {
    TRS_CRS_FROM_PARCELS = 1, /**< the parcels' own CRS (projected, metres, small scale error) */
    TRS_CRS_FROM_UTM = 2,     /**< the UTM zone of the parcels' centre */
    TRS_CRS_FROM_OPTION = 3   /**< trs_scene_opts.working_crs (--crs) */
};

/** The working CRS and why it was chosen. */
typedef struct trs_crs_report {
    const char *crs;          /**< working CRS (as trs_scene_info.crs); borrowed */
    int choice;               /**< enum trs_crs_choice */
    const char *choice_name;  /**< "parcels", "utm" or "option"; static */
    const char *parcels_crs;  /**< the parcels' CRS, canonical; borrowed */
    /** Why the parcels' CRS was not kept, "" when it was (or --crs was
     *  given): "geographic", "not metres", "scale error"; static. */
    const char *reason;
    double scale_factor;      /**< working CRS: scale factor furthest from 1 (meridional
                                   or parallel) at the parcels' centre; NaN if unknown */
    double parcels_scale_factor; /**< the same for the parcels' CRS; NaN if not projected */
    double max_scale_error;   /**< TRS_CRS_MAX_SCALE_ERROR */
    double centre_lonlat[2];  /**< the parcels' centre, degrees (NaN if unknown) */
} trs_crs_report;

/** How the working CRS was chosen (after trs_scene_add_parcels_wkb).
 *  @return TRS_OK, TRS_ERR_MISUSE (no parcels yet).  Borrowed strings live
 *  as long as the scene.  Since 0.2. */
TRS_API int trs_scene_get_crs_report(trs_ctx *ctx, const trs_scene *scene, trs_crs_report *out);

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
    /** Snap tolerance for nearly coincident parcel vertices / boundaries,
     *  and for elevation points (within it of an earlier point: merged,
     *  the mean Z; 0: only exact duplicates) (metres, default 0.01). */
    double snap_tolerance;
    /** Refinement: maximum edge length (metres, 0 = none, default 0).  A
     *  request whose vertices (at least the area the TIN covers over
     *  sqrt(3)/2 max_edge^2) would not fit the context's memory budget at
     *  150 bytes a vertex is refused before refining (TRS_ERR_INPUT; the
     *  message gives the vertices it needs and the smallest max_edge that
     *  fits). */
    double max_edge;
    /** Refinement: minimum angle (degrees, 0 = none, default 0; at most 30).
     *  Refinement (Ruppert style) adds at most 8 vertices per vertex (plus
     *  200000); near very small input angles the bound may not be met. */
    double min_angle;
    /** Non-zero: parcel vertices that carry Z are elevation points too
     *  (default 0). */
    int use_parcel_z;
    /** With a DEM: the largest vertical error (metres) of the TIN at any DEM
     *  cell centre with data inside the parcels (default
     *  TRS_DEM_TOLERANCE_DEFAULT; 0 = that default).  Since 0.2. */
    double dem_tolerance;
    /** How a parcel with several vegetation types is drawn: TRS_MIX_DOMINANT
     *  (default: one texture, the largest area's) or TRS_MIX_STRIPS (strips,
     *  see below).  Since 0.3. */
    int mix;
} trs_tin_opts;

/** trs_tin_opts.mix values.
 *
 *  TRS_MIX_STRIPS: every parcel with two or more vegetation fields of
 *  positive area is divided into parallel strips, one per type, whose
 *  plan areas are proportional to the types' areas (a type below 0.01 %
 *  of the parcel's total, or whose strip would be narrower than 10 snap
 *  tolerances and 5 cm, gets none: its area goes to the others).  The strips run along the parcel's
 *  crop-row bearing: the long side of the minimum-area rectangle around
 *  its outer rings (one side on a convex-hull edge); they follow one
 *  another across it (towards the left of the bearing) in the order of the
 *  texture table (the row of each type; field order without a table, or
 *  for types without a row), the table as it is when the TIN is built.
 *  The dividing lines are edges of the TIN (breaklines: Steiner vertices
 *  where they meet the boundary and terrain edges), so every triangle lies
 *  in one strip; trs_tin_view.tri_veg gives its type and the render, the
 *  TIN writers and the export use that type's texture.  Texture
 *  coordinates are still computed per parcel (a strip is flattened as part
 *  of its parcel).  A parcel with one type is triangulated as with
 *  TRS_MIX_DOMINANT (its boundary may get extra vertices where a mixed
 *  neighbour's strip line ends on a shared edge). */
enum { TRS_MIX_DOMINANT = 0, TRS_MIX_STRIPS = 1 };

/** Default trs_tin_opts.dem_tolerance, metres: keeps the relief of gentle
 *  farmland DEMs (1-4 degree slopes, 1-10 m cells, decimetre vertical
 *  resolution) to within half a metre with 10-100x fewer triangles than
 *  cells. */
#define TRS_DEM_TOLERANCE_DEFAULT 0.5

TRS_API void trs_tin_opts_init(trs_tin_opts *opts);

/** Build the constrained TIN (needs parcels and an elevation source).
 *  Rebuilding drops texture coordinates and the BVH.
 *
 *  A constrained Delaunay triangulation (exact predicates) of the
 *  elevation points (plus, for a DEM, the cells chosen by its adaptive
 *  triangulation to opts->dem_tolerance, see trs_scene_add_dem; for an
 *  input TIN, its vertices) in which every parcel ring
 *  segment is an edge or a chain of edges (an input TIN's edges too, as
 *  breaklines, so its surface is kept); away from these it is Delaunay.  It covers the convex hull of the
 *  elevation points and the parcel vertices.  Rules:
 *   - elevation points with the same x, y, or within snap_tolerance of
 *     an earlier one (a point recorded twice: otherwise a needle of up
 *     to 90 degrees): one vertex at one of their places, Z = the mean
 *     (an input TIN's corners: exact duplicates only);
 *   - parcel vertices closer than snap_tolerance to an earlier parcel
 *     vertex become that vertex; a parcel vertex closer than
 *     snap_tolerance to another parcel's boundary segment splits it;
 *     crossing boundaries are split at their intersection; an elevation
 *     point exactly on a boundary splits it (points are never moved); a
 *     parcel vertex within 0.1 mm (or snap_tolerance if smaller) of an
 *     elevation point becomes that point;
 *   - Z of vertices that are not elevation points: the input TIN
 *     triangle containing the vertex; else linear interpolation in the
 *     triangulation of the elevation points alone, inside their coverage:
 *     the points' Delaunay triangles whose every edge is at most 3 x the
 *     local spacing at one of its ends (sqrt(2 A / n) for the n triangles
 *     of area A around a point).  For a DEM: linear on its chosen cells
 *     (so no triangle is steeper than that surface's facets); then every
 *     DEM cell centre with data inside the parcels is checked against the
 *     final TIN and cells off by more than dem_tolerance are added, the
 *     TIN rebuilt.
 *     Outside the data (beyond the points' coverage, outside the DEM's
 *     data, outside the TIN's triangles) the mesh gets fill vertices
 *     (edges up to 2 median local spacings or the points' mean spacing)
 *     and Z is extrapolated smoothly: the least-squares plane through the
 *     data vertices bordering the gap (across a nearly straight border:
 *     the slope of all the data's plane) plus a harmonic fill of the residual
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
    /** Per triangle: the vegetation field (index into the scene's
     *  vegetation fields) of its mixed-crop strip (TRS_MIX_STRIPS), -1 for
     *  triangles of unmixed parcels, outside, or without strips; NULL when
     *  the TIN was built without strips.  Since 0.3. */
    const int32_t *tri_veg;
} trs_tin_view;

#define TRS_FID_MISS ((int64_t)-1)    /**< id buffer: ray hit nothing */
#define TRS_FID_OUTSIDE ((int64_t)-2) /**< id buffer / tri_fid: land no parcel covers */

/** Borrowed view of the scene's TIN (see trs_tin_view for lifetime).
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, TIN not built).  May be
 *  called from several threads once the TIN is built.  Since 0.1. */
TRS_API int trs_scene_get_tin(trs_ctx *ctx, const trs_scene *scene, trs_tin_view *out);

/** Write the TIN to @p path (working CRS, origin added; an existing file is
 *  replaced through the safe output helpers):
 *   - ".gpkg": GeoPackage, layer "tin", one Polygon Z feature per triangle
 *     (the three corners, closed), fields parcel_fid (Integer64, NULL
 *     outside), texture (the image path: the triangle's mixed-crop strip's
 *     type's row, else its parcel's selected row, outside the unused type's
 *     row; NULL without trs_scene_select_textures) and vegetation (the
 *     strip's type, else the parcel's selected type; NULL outside or
 *     without a selection); an R-tree spatial index;
 *   - ".obj": Wavefront OBJ, "v x y z" once per vertex, groups
 *     "g parcel_<fid>" in parcel order then "g outside", faces "f a b c"
 *     counter-clockwise seen from above.
 *  @return TRS_OK, TRS_ERR_MISUSE (no TIN, another extension),
 *  TRS_ERR_IO (the message names the file), TRS_ERR_NOMEM.  One thread at
 *  a time per scene.  Since 0.3. */
TRS_API int trs_scene_write_tin(trs_ctx *ctx, const trs_scene *scene, const char *path);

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
    int refine;                /**< cap on ARAP refinement iterations, which stop earlier
                                    when converged (trs_flatten_part; default 100; 0 = off) */
    const double *azimuth;     /**< NULL: map north -> texture +v; else per parcel (input
                                    order) the azimuth (deg clockwise from north) that
                                    texture +v points to; NaN = north */
    size_t landmarks;          /**< landmark count for landmark MDS (0 = auto; auto also
                                    skips MDS where the projection's ARAP energy is at
                                    most 1e-5 of the surface area, starting from it) */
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

/** How the flattening of one surface (connected part of a parcel) went.
 *  The ARAP refinement (Liu et al. 2008) starts from the MDS embedding or
 *  from the top-down projection, whichever has the lower ARAP energy (the
 *  projection also when MDS folded a triangle), and iterates until one
 *  iteration lowers the energy by less than 1e-4 of itself (converged),
 *  or opts->refine iterations (the cap), or a step that would fold a
 *  triangle even when shortened.  On ground where the projection is a
 *  valid map (every triangle counter-clockwise seen from above, as on a
 *  TIN) the result is then bounded by it: vertices near triangles where
 *  the refined map is worse than the projection in Linf (or everywhere
 *  when L2 is worse) are moved back towards the projection until the
 *  surface is no worse than the projection in L2 and Linf, with no folded
 *  triangle ("guard"). */
typedef struct trs_flatten_part {
    int iterations;        /**< ARAP iterations run */
    int converged;         /**< 1: stopped on the energy tolerance; 0: on the cap or a fold */
    double energy;         /**< final ARAP energy sum_t area_t ||J_t - R_t||_F^2, m^2 */
    double energy_start;   /**< ARAP energy of the starting map, m^2 */
    int start;             /**< 0: the MDS embedding, 1: the projection */
    int guard;             /**< 0: kept as refined, 1: partly moved towards the
                                projection, 2: the projection kept; -1: no guard
                                (projection not a valid map, or refine 0) */
    size_t triangles;      /**< triangles of this surface */
} trs_flatten_part;

/** Per-surface flattening records of parcel @p parcel (input order) for
 *  @p method: *count gets the parcel's surface count (its tri_component
 *  values 0 .. count-1), *parts a borrowed array of them, valid until the
 *  method is flattened again or the scene is destroyed (all zero for
 *  TRS_MAP_PROJECTION).  @return TRS_OK, TRS_ERR_MISUSE.  Since 0.2. */
TRS_API int trs_scene_get_flatten_parts(trs_ctx *ctx, const trs_scene *scene, int method,
                                        size_t parcel, size_t *count,
                                        const trs_flatten_part **parts);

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

/** trs_geodesic_opts.solver: the fast-marching local update. */
enum { TRS_GEODESIC_POINT = 0,  /**< default: the unfolded front's virtual point source */
       TRS_GEODESIC_PLANAR = 1  /**< Kimmel-Sethian planar front */ };

/** Options of trs_geodesic_ex (trs_geodesic_opts_init: point solver, no
 *  subdivision). */
typedef struct trs_geodesic_opts {
    int solver;    /**< TRS_GEODESIC_POINT or TRS_GEODESIC_PLANAR */
    /** k x k linear subdivision of every triangle before marching (the same
     *  surface; distances converge to the exact polyhedral geodesics as k
     *  grows); 1 = none, 0 = by size (3 up to 200k vertices, 2 up to 2M,
     *  else 1), at most 16.  Distances are returned for the input's
     *  vertices. */
    int subdivide;
} trs_geodesic_opts;

TRS_API void trs_geodesic_opts_init(trs_geodesic_opts *opts);

/** trs_geodesic with options (NULL: defaults, the same as trs_geodesic).
 *  @return as trs_geodesic; TRS_ERR_MISUSE for a bad option.  Since 0.3. */
TRS_API int trs_geodesic_ex(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tris,
                            size_t nsrc, const int32_t *src, const trs_geodesic_opts *opts, double *dist);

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

/** What a user asks of the camera (a view request): every front end (CLI,
 *  Processing, the plugin's dialog and dock, compare) fills one of these and
 *  turns it into a camera with trs_view_camera, so the defaults and the
 *  policy below live in one place.  NAN (or 0 for the flags) = not asked.
 *  trs_view_init sets everything unset (zoom 1).
 *
 *  Policy of trs_view_camera, in this order:
 *  - ortho: trs_camera_ortho over ortho_extent (unset: the scene's);
 *  - has_pos: the camera at pos looking at look (up unset: +z; vfov unset: 45);
 *  - otherwise an orbit: azimuth unset = 200, tilt unset = 55, vfov unset =
 *    45.  For tilt < 90 the framing of trs_camera_frame at that azimuth,
 *    tilt and vfov gives the target and distance that are not asked (so a
 *    new angle alone frames the parcels as the default view does, and
 *    orbiting keeps them centred); for tilt >= 90 the unasked target is the
 *    scene's centre at mean terrain height and the distance the default
 *    view's.  Finally the distance is multiplied by zoom (< 1: closer).
 *  Nothing asked gives exactly trs_camera_default.  Since 0.2. */
typedef struct trs_view {
    double azimuth;        /**< compass bearing target -> camera, degrees */
    double tilt;           /**< from straight down, degrees: [0, 180) */
    double distance;       /**< camera to target, metres (> 0) */
    double target[3];      /**< orbit target, working CRS (all three or none) */
    double vfov;           /**< vertical field of view, degrees (0, 180) */
    double zoom;           /**< distance factor applied last (default 1; > 0) */
    int has_pos;           /**< non-zero: pos / look / up below, no orbit */
    double pos[3], look[3];/**< working CRS */
    double up[3];          /**< unset (NAN): (0, 0, 1) */
    int ortho;             /**< non-zero: orthographic top-down */
    double ortho_extent[4];/**< xmin, ymin, xmax, ymax; unset (NAN): the scene's */
} trs_view;

TRS_API void trs_view_init(trs_view *view);

/** The camera of a view request for @p scene at @p aspect (W / H) (policy:
 *  see trs_view).  @return TRS_OK, TRS_ERR_MISUSE (NULL, out-of-range
 *  field: the message names it and its range; a scene without terrain when
 *  framing is needed).  Thread use: reads the scene only.  Since 0.2. */
TRS_API int trs_view_camera(trs_ctx *ctx, const trs_scene *scene, const trs_view *view,
                            double aspect, trs_camera *out);

/** The inverse for interactive orbiting: the orbit view request (azimuth,
 *  tilt, distance, target = cam->look, vfov; zoom 1) whose trs_view_camera
 *  is @p cam (to rounding) for a perspective camera with the default up
 *  convention; an ortho camera gives an ortho request over its extent.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL, pos == look).  Since 0.2. */
TRS_API int trs_view_from_camera(trs_ctx *ctx, const trs_camera *cam, trs_view *out);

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
    double stretch_max;    /**< STRETCH shade: L2 value at the top stop of the stretch colour scale
                                (trs_stretch_colour; default 2 = the scale as documented, other values
                                stretch it linearly from 1) */
    int composite_sky;     /**< non-zero: the sky is composited into rgba where rays miss
                                (alpha 255 everywhere); 0 (default): straight alpha, alpha =
                                covered share of the pixel, 0 where nothing was hit */
    /** A window of the width x height frame to render: x, y, w, h in pixels
     *  (w = 0, the default: the whole frame).  The buffers are then w x h
     *  and get exactly the pixels of the whole frame's render there (the
     *  camera is the whole frame's), so a large image can be rendered and
     *  written band by band in bounded memory.  x and y must be multiples
     *  of TRS_RENDER_WINDOW_ALIGN; the window must lie inside the frame.
     *  Since 0.2. */
    int window[4];
} trs_render_opts;

/** Alignment of trs_render_opts.window's x and y (pixels): the renderer
 *  traces 8 x 8-pixel groups (16 x 16 in preview). */
#define TRS_RENDER_WINDOW_ALIGN 16

TRS_API void trs_render_opts_init(trs_render_opts *opts);

/** Output buffers, caller-provided (NULL: not wanted), width x height (the
 *  window's w x h when trs_render_opts.window is set), row-major from the
 *  top row.  In preview mode the buffers are still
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
 *  trs_scene_prepare_render first to render from several threads, or
 *  trs_scene_render_prepared, which takes the scene const).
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

/* ---- rendering a prepared scene (render block) ---- */

/** Render a prepared scene: the same image as trs_scene_render, but the
 *  scene is const, so renders may run from several threads at once (each
 *  with its own context) by the types.  Prepared means: rendered or
 *  trs_scene_prepare_render'd before with what @p opts needs (the same
 *  exaggeration, mapping method, outlines, stretch, textures); otherwise
 *  TRS_ERR_MISUSE names what is missing and changes nothing.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_NOMEM, TRS_ERR_CANCELLED.
 *  Since 0.2. */
TRS_API int trs_scene_render_prepared(trs_ctx *ctx, const trs_scene *scene, const trs_camera *cam,
                                      const trs_render_opts *opts, const trs_render_buffers *bufs,
                                      trs_render_stats *stats, trs_progress_fn progress, void *user);

/* ---- preparing for one set of render options (split block) ---- */

/** Prepare the scene for exactly what @p opts needs (the exaggeration's
 *  BVH, the mapping's shading records, its textures and mipmaps, outlines,
 *  stretch): what trs_scene_render does lazily before it renders, so that
 *  trs_scene_prepare_render_opts + trs_scene_render_prepared with the same
 *  @p opts gives trs_scene_render's image.  Nothing is rebuilt that is
 *  already prepared.  Writes the scene: one thread, while no render of it
 *  runs; the renders that follow (const) may run from several threads.
 *  The Python bindings' Scene.render and `render --scene` take this path.
 *  Outline masks are built only with opts->outlines, the stretch only for
 *  TRS_SHADE_STRETCH.  A scene from trs_scene_load takes the file's render
 *  BVH and decoded textures where they hold (see trs_scene_save).
 *  @param opts      in: the render options (validated as by trs_scene_render;
 *                   the image size and window are checked, not used).
 *  @param build_ms  optional out: milliseconds spent building (0 when
 *                   everything was prepared already; trs_render_stats'
 *                   build_ms of the lazy path).
 *  @return TRS_OK, TRS_ERR_MISUSE (bad options, no TIN), TRS_ERR_IO (a
 *  texture image), TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_scene_prepare_render_opts(trs_ctx *ctx, trs_scene *scene, const trs_render_opts *opts,
                                          double *build_ms);

/* ======================================================================
 * Stage runner
 * ==================================================================== */

/** What trs_scene_run builds.  trs_run_opts_init: selection on, the
 *  flatten mapping, prepared for rendering, every stage's own defaults. */
typedef struct trs_run_opts {
    int select;                          /**< non-zero: texture selection (when a table is set) */
    const trs_select_opts *select_opts;  /**< NULL: defaults */
    const trs_tin_opts *tin_opts;        /**< NULL: defaults */
    const trs_flatten_opts *flatten_opts;/**< NULL: defaults (its method is set per mapping) */
    unsigned methods;                    /**< mappings: bits 1u << TRS_MAP_FLATTEN / PROJECTION */
    int prepare;                         /**< non-zero: trs_scene_prepare_render each mapping */
} trs_run_opts;

TRS_API void trs_run_opts_init(trs_run_opts *opts);

/** Build what a render needs, in order: texture selection, the TIN, the
 *  texture coordinates of each mapping in opts->methods, the prepared render
 *  state; the same as calling those stages one by one (they stay public),
 *  with one @p progress callback whose sub-ranges follow each stage's
 *  measured cost (per texture image, elevation point, DEM cell, triangle),
 *  re-split after each stage with what is then known.  opts NULL: defaults.
 *  Needs parcels and elevation.  @return any status of the stages it runs;
 *  TRS_ERR_CANCELLED when the callback returns 0 (the scene stays valid
 *  with the stages that finished).  Since 0.2. */
TRS_API int trs_scene_run(trs_ctx *ctx, trs_scene *scene, const trs_run_opts *opts,
                          trs_progress_fn progress, void *user);

/** The runner's cost model, for front ends that split one progress bar
 *  between building and rendering: the expected seconds of trs_scene_run
 *  with @p run (NULL: not counted) plus one render with @p render (NULL: not
 *  counted), from what the scene holds now.  Only ratios are meaningful
 *  (the constants were measured on one 2-core machine).  0 for a NULL
 *  scene.  Since 0.2. */
TRS_API double trs_estimate_seconds(const trs_scene *scene, const trs_run_opts *run,
                                    const trs_render_opts *render);

/* ======================================================================
 * Comparison: flattening vs. projection (issue 14; api_compare.c)
 * ==================================================================== */

/** Options of trs_compare_run (trs_compare_opts_init fills the defaults). */
typedef struct trs_compare_opts {
    /** Two per-parcel figures are a tie when they differ by at most
     *  tie_tolerance times the larger (default TRS_COMPARE_TIE, 1e-7). */
    double tie_tolerance;
    /** A parcel is flagged as a TIN artefact when one of its triangles is
     *  steeper than the source data's steepest facet by more than this
     *  (degrees, default TRS_COMPARE_STEEP_MARGIN, 1). */
    double steep_margin_deg;
} trs_compare_opts;

#define TRS_COMPARE_TIE 1e-7
#define TRS_COMPARE_STEEP_MARGIN 1.0

TRS_API void trs_compare_opts_init(trs_compare_opts *opts);

/** Which method is better on one figure (lower stretch). */
enum trs_compare_winner {
    TRS_WIN_TIE = 0,    /**< within tie_tolerance */
    TRS_WIN_FLATTEN = 1,    /**< flattening lower */
    TRS_WIN_PROJECTION = 2,  /**< projection lower */
    TRS_WIN_MIXED = 3       /**< summary only: the clean totals and the
                                      per-parcel majority disagree */
};

/** One parcel of a comparison (input order). */
typedef struct trs_compare_parcel {
    int64_t fid;
    trs_distortion method[2];  /**< per enum trs_mapping */
    double mean_slope_deg;     /**< area-weighted mean slope of its TIN triangles */
    double max_slope_deg;      /**< its steepest TIN triangle */
    double surface_area;       /**< m^2 (3D) */
    size_t vertices, triangles;
    size_t steep_triangles;    /**< triangles steeper than the source data (+ margin) */
    double steep_area;         /**< their surface area, m^2 */
    int artefact;              /**< non-zero: steep_triangles > 0 (reported apart) */
    int l2_winner, linf_winner;/**< enum trs_compare_winner (never MIXED) */
} trs_compare_parcel;

/** Per-parcel outcome counts of one figure. */
typedef struct trs_compare_tally {
    size_t flatten, projection, ties; /**< parcels where each is lower / ties */
} trs_compare_tally;

/** Robust figures of one method over a set of parcels. */
typedef struct trs_compare_figures {
    trs_distortion total;      /**< combined (L2: sqrt of the area-weighted mean of
                                    squared L2; Linf the maximum) */
    double median_l2, median_linf; /**< medians of the per-parcel figures */
    double area_mean_l2;       /**< area-weighted mean of per-parcel L2 */
} trs_compare_figures;

/** The scene's comparison.  "clean" = the parcels not flagged as
 *  artefacts (all parcels when none is); "all" = every parcel with
 *  triangles; "artefact" = the flagged ones. */
typedef struct trs_compare_summary {
    size_t parcels;            /**< parcels with triangles */
    size_t artefact_parcels;
    double source_max_slope_deg; /**< steepest facet of the source data: the
                                    elevation points' own triangles in the TIN
                                    (three point corners), an input TIN's
                                    triangles, the DEM's cells (two triangles
                                    each), or a mesh scene's triangles */
    trs_compare_figures all[2], clean[2], artefact[2]; /**< per enum trs_mapping */
    trs_compare_tally l2_clean, linf_clean, l2_all, linf_all;
    /** Verdict on L2 over the clean parcels (enum trs_compare_winner): the
     *  method with the lower clean total and the per-parcel majority (wins
     *  vs. losses, ties aside) when they agree or one of them is a tie;
     *  TIE when both are (or there are no parcels); MIXED when they point
     *  to opposite methods. */
    int l2_verdict;
    int linf_verdict;          /**< the same for Linf */
} trs_compare_summary;

/** The SNR protocol's alignment (README "Does flattening help?"), per
 *  surface (parcel and tri_component of the flattening) of the scene's
 *  parcel triangles (the first parcel_tri_start[parcels] TIN triangles):
 *  @p reference (6 doubles per such triangle: corner u, v) is scaled in
 *  place to metres (its UV area to the surface's 3D area) and moved to
 *  start at (0, 0); then each of the @p n maps uv[k] (6 doubles per TIN
 *  triangle, e.g. trs_uv_view.uv) is mapped onto it by the least-squares
 *  similarity without reflection (trs_fit_similarity), corners weighted by
 *  a third of their triangle's area, into aligned[k] (6 per parcel
 *  triangle).  first_sim (optional, 4 per map) gets each map's similarity
 *  on the first surface, *surfaces (optional) the surface count.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, no TIN or flattening),
 *  TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_compare_align(trs_ctx *ctx, const trs_scene *scene, double *reference, size_t n,
                              const double *const *uv, double *const *aligned, double *first_sim,
                              size_t *surfaces);

/** One view of the SNR protocol (README "Does flattening help?"). */
typedef struct trs_snr_view {
    int width, height, spp;     /**< render size and samples per pixel (1, 4, 9, 16) */
    trs_camera camera;
    const uint8_t *texture;     /**< RGBA8, tex_w x tex_h, tightly packed; it tiles */
    int tex_w, tex_h;
    const char *texture_name;   /**< for messages (NULL: "texture") */
} trs_snr_view;

/** SNR_rms of @p n maps against @p reference in one view: the scene's
 *  parcel triangles (as trs_compare_align: 6 doubles per parcel triangle,
 *  reference and maps aligned to it, in metres) rendered unlit with the
 *  texture, one repeat set so that the texture is magnified everywhere in
 *  view (a texel spans at least 1.5 pixels, grazing views counted up to
 *  cos = 0.25); Rec. 709 luma over the pixels whose centre ray hits a parcel
 *  and that are fully covered.  snr[k] gets map k's SNR_rms; identical
 *  renders (+inf) give the bound for one luma level in one pixel,
 *  sqrt(sum ref^2), with identical[k] = 1.  *pixels (optional) the pixels
 *  counted; per parcel (optional): parcel_sums 1 + n doubles (sum ref^2,
 *  then sum (ref - map k)^2), parcel_pixels, accumulated (+=);
 *  rgba (optional, n + 1 buffers of width * height * 4): the reference's
 *  then each map's render.  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_NOMEM,
 *  TRS_ERR_CANCELLED never (no progress).  Since 0.2. */
TRS_API int trs_compare_snr(trs_ctx *ctx, const trs_scene *scene, const trs_snr_view *view,
                            const double *reference, size_t n, const double *const *maps,
                            double *snr, int *identical, size_t *pixels, double *parcel_sums,
                            size_t *parcel_pixels, uint8_t *const *rgba);

/* For a distortion view (the plugin's dock): run trs_compare_run once both
 * mappings exist; colour TIN triangle t by trs_stretch_colour(
 * trs_compare_triangle_l2(cmp, method, NULL)[t]) (NaN: outside land, draw
 * it neutral; trs_render_buffers.tri gives the TIN triangle per
 * pixel), draw the legend from trs_stretch_scale_stop; the scene's figures
 * for both methods are trs_compare_get_summary's clean[] / all[] and the
 * verdicts, a clicked parcel's (the fid buffer -> parcel index) are
 * trs_compare_get_parcel's method[TRS_MAP_FLATTEN / _PROJECTION] L2 and
 * Linf.  Costs about 1 microsecond per triangle (9 ms for the 12,864
 * triangles of samples/hilla). */
typedef struct trs_compare trs_compare;

/** Compare the two mappings of @p scene (both must have been computed,
 *  trs_scene_flatten with TRS_MAP_FLATTEN and TRS_MAP_PROJECTION, or
 *  trs_scene_run with both bits): per parcel the distortion of each
 *  method, slopes, the TIN-artefact flag and the winner of L2 and Linf;
 *  per triangle each method's L2 stretch (scaled as in trs_distortion,
 *  per surface); the scene's robust figures and verdict.  The result is
 *  a snapshot: it does not change when the scene does.  opts NULL:
 *  defaults.  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, a mapping
 *  missing, bad option), TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_compare_run(trs_ctx *ctx, const trs_scene *scene, const trs_compare_opts *opts,
                            trs_compare **out);
TRS_API void trs_compare_destroy(trs_compare *cmp);

/** The summary.  @return TRS_OK, TRS_ERR_MISUSE. */
TRS_API int trs_compare_get_summary(trs_ctx *ctx, const trs_compare *cmp,
                                    trs_compare_summary *out);
/** Parcels compared (the scene's TIN parcels, with or without triangles). */
TRS_API size_t trs_compare_parcel_count(const trs_compare *cmp);
/** Parcel @p i (input order).  @return TRS_OK, TRS_ERR_MISUSE (range). */
TRS_API int trs_compare_get_parcel(trs_ctx *ctx, const trs_compare *cmp, size_t i,
                                   trs_compare_parcel *out);
/** Per TIN triangle L2 stretch of @p method, borrowed (valid while @p cmp
 *  lives): *count gets the TIN's triangle count; NaN for "outside" and
 *  zero-area triangles, +inf for degenerate UV triangles.  NULL on misuse. */
TRS_API const double *trs_compare_triangle_l2(const trs_compare *cmp, int method, size_t *count);
/** Per TIN triangle: non-zero when it is steeper than the source data
 *  (+ margin), borrowed as above. */
TRS_API const uint8_t *trs_compare_triangle_steep(const trs_compare *cmp, size_t *count);

/* ---- the SNR protocol's rules (what `compare` reports; issue 14) ----------
 * The steps of `terrascene compare`'s SNR, in order: trs_compare_reference
 * (the reference map), trs_compare_align, trs_compare_snr per view with
 * per-parcel sums, trs_compare_snr_pool (which parcels count, the steepest
 * quarter), and trs_compare_parcel_camera for the close-up of
 * trs_compare_steepest_parcel. */

/** ARAP iterations of the real-land reference map (`compare
 *  --reference-refine` default). */
#define TRS_COMPARE_REF_REFINE 200

/** The SNR reference map of @p scene's parcel triangles into @p ref (6
 *  doubles per parcel triangle: corner u, v).  With @p exact (a synthetic
 *  surface whose mesh @p scene was made from, trs_scene_create_from_mesh):
 *  its exact unfolding; *ref_l2 and parcel_l2[0] its own L2 stretch.
 *  Without (real land, which has none): the flattening refined with
 *  @p refine ARAP iterations (< 0: the default trs_flatten_opts), computed
 *  into the scene's TRS_MAP_FLATTEN mapping (flatten again afterwards for
 *  the method under test); *ref_l2 the scene's L2 and parcel_l2[p] (one per
 *  TIN parcel) each parcel's.  ref_l2 / parcel_l2 optional.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, no TIN, @p exact not the
 *  scene's mesh), TRS_ERR_NOMEM, a flattening error.  Since 0.2. */
struct trs_synth_surface;
TRS_API int trs_compare_reference(trs_ctx *ctx, trs_scene *scene,
                                  const struct trs_synth_surface *exact,
                                  int refine, trs_progress_fn progress, void *user, double *ref,
                                  double *ref_l2, double *parcel_l2);

/** Does parcel @p p's SNR count?  Always with an exact reference
 *  (@p ref_parcel_l2 NULL); on real land only where the parcel has
 *  triangles and its reference map's L2 (@p ref_parcel_l2[p], from
 *  trs_compare_reference) is finite and lower than both methods' (so that
 *  SNR against it means something).  0 on misuse. */
TRS_API int trs_compare_snr_counts(const trs_compare *cmp, size_t p, const double *ref_parcel_l2);

/** The parcel with the largest mean slope (the first of equals; a parcel
 *  without triangles never wins over one with).  0 when there is none. */
TRS_API size_t trs_compare_steepest_parcel(const trs_compare *cmp);

/** SNR figures pooled from one view's per-parcel sums. */
typedef struct trs_snr_pool {
    /** Over the parcels whose SNR counts (trs_compare_snr_counts): with an
     *  exact reference the whole view's figures as given. */
    size_t parcels, pixels;
    double snr[2];             /**< per enum trs_mapping; NaN when no pixel counts */
    int identical[2];          /**< renders identical there: snr is the bound */
    /** Real land: parcels (with triangles) where a method is no more
     *  stretched (L2) than the reference; 0 with an exact reference. */
    size_t ref_beaten[2];
    /** The steepest quarter of the parcels (ceil(n / 4) by mean slope,
     *  n > 1 TIN parcels; 0 otherwise), pooled over those whose SNR counts. */
    size_t steep_quarter;
    double steep_quarter_min_slope_deg; /**< their smallest mean slope */
    double snr_steep[2];       /**< NaN when none of them counts */
    int steep_identical[2];
} trs_snr_pool;

/** Pool one view's SNR sums (trs_compare_snr's parcel_sums with n = 2 and
 *  parcel_pixels, one set per TIN parcel) per the rules above;
 *  @p view_snr / @p view_identical / @p view_pixels are that call's whole
 *  view figures (used as they are with an exact reference).  A pooled
 *  figure is sqrt(sum ref^2 / sum (ref - map)^2); identical renders give
 *  the bound sqrt(sum ref^2) with identical = 1.  Memory: one index per
 *  parcel while it runs.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument), TRS_ERR_NOMEM.
 *  Since 0.2. */
TRS_API int trs_compare_snr_pool(trs_ctx *ctx, const trs_compare *cmp, const double *ref_parcel_l2,
                                 const double *parcel_sums, const size_t *parcel_pixels,
                                 const double view_snr[2], const int view_identical[2],
                                 size_t view_pixels, trs_snr_pool *out);

/** Side of the built-in texture of compare's SNR renders (pixels). */
#define TRS_COMPARE_TEXTURE_SIDE 512

/** The built-in texture of compare's SNR renders (when no --texture is
 *  given) into @p rgba (TRS_COMPARE_TEXTURE_SIDE^2 RGBA8 pixels, rows top to
 *  bottom, the caller's): grey level v = a checker of 64-pixel squares (95 /
 *  165) + 35 sin(2 pi (x + y / 4) / 32) + a noise of -25..25 constant over
 *  4 x 4 pixel blocks, clamped to 0..255; R, G, B = 0.85 v, v, 0.55 v
 *  (rounded), alpha 255.  It tiles (every term's period divides the side)
 *  and is the same on every machine.  Since 0.2. */
TRS_API void trs_compare_texture(uint8_t *rgba);

/** Close-up camera tilt (degrees from straight down), vertical field of
 *  view (degrees) and margin on the parcel's radius. */
#define TRS_COMPARE_CLOSE_TILT 55.0
#define TRS_COMPARE_CLOSE_VFOV 40.0
#define TRS_COMPARE_CLOSE_MARGIN 1.15

/** The close-up camera of TIN parcel @p p for a @p width x @p height view:
 *  on the parcel's downhill side (the bearing of its area-weighted mean
 *  normal; 200 degrees when level) looking uphill at its area centroid,
 *  tilt TRS_COMPARE_CLOSE_TILT, distance framing the whole parcel.
 *  *ok = 0 (camera untouched) when the parcel has no area.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL argument, no TIN, range).
 *  Since 0.2. */
TRS_API int trs_compare_parcel_camera(trs_ctx *ctx, const trs_scene *scene, size_t p, int width,
                                      int height, trs_camera *cam, int *ok);

/* ---- developable test surfaces and the similarity fit ---------------------
 * The surfaces `compare --synthetic` and the tests use (compare_synth.c):
 * height fields whose triangulation is itself developable, with the exact
 * isometric unfolding: "ridge" (two 40-degree faces), "cylinder" (slopes to
 * 70 degrees), "cone" (35 degrees), "three-triangles" (the seed paper's
 * strip). */
typedef struct trs_synth_surface {
    const char *name;        /**< static */
    const char *description; /**< one line, static */
    size_t nv, nt;
    double *xyz;             /**< 3 per vertex, metres, near (0, 0) */
    int32_t *tri;            /**< 3 per triangle, counter-clockwise seen from above */
    double *uv_exact;        /**< 2 per vertex: the exact unfolding (metres, isometric,
                                  the orientation of the surface seen from above) */
} trs_synth_surface;

/** Name of surface @p i (0 ..), NULL past the last.  Since 0.2. */
TRS_API const char *trs_synth_name(size_t i);
/** Make surface @p name into @p out (its arrays are the caller's:
 *  trs_synth_free).  @return TRS_OK, TRS_ERR_MISUSE (unknown name: the
 *  message lists the names), TRS_ERR_NOMEM; on failure @p out is empty.
 *  Since 0.2. */
TRS_API int trs_synth_make(trs_ctx *ctx, const char *name, trs_synth_surface *out);
TRS_API void trs_synth_free(trs_synth_surface *s);

/** Least-squares similarity without reflection (Umeyama 1991 restricted to
 *  rotations; in 2D z -> c z + t): dst ~ s R src + t over @p n points of 2
 *  doubles, optional weights @p w (NULL = 1); sim = {a, b, tx, ty} with
 *  s R = [[a, -b], [b, a]].  @return 0, or -1 when the source points are
 *  all equal (sim is then a translation).  Since 0.2. */
TRS_API int trs_fit_similarity(size_t n, const double *src, const double *dst, const double *w,
                               double sim[4]);
/** Apply @p sim to n points of 2 doubles (in place allowed).  Since 0.2. */
TRS_API void trs_apply_similarity(const double sim[4], size_t n, const double *in, double *out);

/* ---- helpers for front ends written in C (the CLI) ----------------------- */

/** Allocate @p count x @p size bytes through the library's allocator (so
 *  trs_debug_fail_alloc_after reaches the caller's allocations too), NULL
 *  on overflow or failure; release with trs_free.  _zero: zeroed.
 *  Since 0.2. */
TRS_API void *trs_alloc_array(size_t count, size_t size);
TRS_API void *trs_alloc_zero(size_t count, size_t size);

/** Read an image file (PNG, JPEG, TIFF, ... through OpenImageIO) as RGBA8,
 *  rows top to bottom, tightly packed (grey / RGB expanded, alpha 255 when
 *  absent; straight alpha: colours as stored, not multiplied by a partial
 *  alpha): *rgba is the caller's (trs_free).  @return TRS_OK,
 *  TRS_ERR_MISUSE, TRS_ERR_IO (naming the file), TRS_ERR_NOMEM.
 *  Since 0.2. */
TRS_API int trs_image_read(trs_ctx *ctx, const char *path, int *w, int *h, uint8_t **rgba);

/* ---- the one stretch colour scale ----------------------------------------
 * Used by render --shade stretch, compare's heat maps and the plugin's
 * distortion view: piecewise linear in L2 stretch between TRS_STRETCH_STOPS
 * stops (trs_stretch_scale_stop), clamped below the first and above the
 * last; a non-finite value (degenerate UV triangle) gets the "invalid"
 * colour. */
#define TRS_STRETCH_STOPS 7

/** Colour of L2 stretch @p l2 on the scale (RGB8, rounded to nearest).
 *  Thread-safe, no context.  Since 0.2. */
TRS_API void trs_stretch_colour(double l2, uint8_t rgb[3]);
/** Stop @p i (0 .. TRS_STRETCH_STOPS-1): its L2 value and colour.
 *  @return the value, NaN for i out of range (rgb untouched). */
TRS_API double trs_stretch_scale_stop(int i, uint8_t rgb[3]);
/** The colour of non-finite values (a degenerate UV triangle). */
TRS_API void trs_stretch_invalid_colour(uint8_t rgb[3]);

/* ====================================================================
 * Export (api_export.c): one call, one format table, one writer file per
 * format (export_gltf.c, export_obj.c, export_web.c; the TIN formats are
 * io_tin.c's).  Adding a format = one row in api_export.c + its writer.
 * ==================================================================== */

/** Export formats (rows of the format table, trs_export_format_get). */
enum trs_export_format {
    TRS_EXPORT_AUTO = 0,     /**< from the path: .glb .gltf .obj, a folder ("/" at the end
                                  or an existing folder): WEB */
    TRS_EXPORT_GLB = 1,      /**< glTF 2.0 binary, textures embedded */
    TRS_EXPORT_GLTF = 2,     /**< glTF 2.0 JSON + <name>.bin + texture images beside it */
    TRS_EXPORT_OBJ = 3,      /**< textured Wavefront OBJ + MTL (+ texture images beside it) */
    TRS_EXPORT_WEB = 4,      /**< a folder: index.html + scene.glb + a three.js viewer */
    TRS_EXPORT_TIN_GPKG = 5, /**< the TIN as GeoPackage (what `tin -o X.gpkg` writes) */
    TRS_EXPORT_TIN_OBJ = 6   /**< the TIN as untextured OBJ (what `tin -o X.obj` writes) */
};

/** One row of the format table. */
typedef struct trs_export_format_info {
    int format;              /**< enum trs_export_format */
    const char *name;        /**< "glb", "gltf", "obj", "web", "tin-gpkg", "tin-obj" */
    const char *extension;   /**< ".glb", ...; "/" for a folder */
    const char *description; /**< one line */
} trs_export_format_info;

/** Number of rows in the format table.  Since 0.2. */
TRS_API size_t trs_export_format_count(void);
/** Row @p i (0 .. count-1) of the format table (static strings).
 *  @return TRS_OK, TRS_ERR_MISUSE (i out of range, out NULL).  Since 0.2. */
TRS_API int trs_export_format_get(size_t i, trs_export_format_info *out);
/** The format of @p path by its extension (TRS_EXPORT_AUTO's rule; the TIN
 *  formats are never guessed), or -1 when none fits.  Since 0.2. */
TRS_API int trs_export_format_from_path(const char *path);

/** Export options.  trs_export_opts_init fills the defaults. */
typedef struct trs_export_opts {
    int format;            /**< enum trs_export_format (default AUTO) */
    int method;            /**< the mapping whose texture coordinates are the main ones
                                (glTF TEXCOORD_0, OBJ vt; default TRS_MAP_FLATTEN) */
    int both_mappings;     /**< glTF/GLB/web: non-zero (default) also exports the other
                                mapping as TEXCOORD_1 when the scene has it */
    double exaggeration;   /**< vertical exaggeration baked into the positions (default 1;
                                z is scaled about the origin's z; the factor is in the
                                asset's extras) */
    int outside;           /**< non-zero (default): land outside the parcels too
                                (node/group "outside", the ground texture) */
    int copy_textures;     /**< OBJ: non-zero (default) copies the texture images beside
                                the OBJ (<stem>_<material>.<ext>) and map_Kd names the copy;
                                0: map_Kd names the table's path (flatten -o's layout) */
    const char *producer;  /**< OBJ/MTL comment: the command named in the header
                                (default "export") */
    const char *comment;   /**< OBJ: text after the producer on the first line (NULL: the
                                mapping's name) */
    const char *web_assets;/**< WEB: folder holding index.html, viewer.js, three.min.js and
                                three.LICENSE (NULL: TERRASCENE_WEB_DIR from the environment,
                                else the build's build/web when it has them, else the
                                installed PREFIX/share/terrascene/web) */
    double camera_aspect;  /**< glTF/web: aspect (W/H) of the default camera stored in the
                                asset's extras (default 1.6) */
} trs_export_opts;

TRS_API void trs_export_opts_init(trs_export_opts *opts);

/** Export the scene to @p path.  Needs the TIN and the texture coordinates
 *  of opts->method (the TIN formats: the TIN only).  Every file goes
 *  through the safe output helpers (a failed export leaves an existing
 *  file as it was).
 *
 *  glTF 2.0 (GLB, glTF; the web page's scene.glb) layout:
 *   - one node per parcel named "parcel_<fid>" (input order; a parcel the
 *     TIN gave no triangle has none), its mesh one
 *     primitive per connected surface of the parcel, then node "outside"
 *     (opts->outside); attributes POSITION, NORMAL (smooth, area-weighted
 *     over the whole TIN), TEXCOORD_0 (opts->method), TEXCOORD_1 (the other
 *     mapping, when exported), indices;
 *   - axes: x east, y up, z south (glTF's y-up right-handed frame); float
 *     positions relative to the scene's local origin:
 *       X = origin[0] + x,  Y = origin[1] - z,  Z = origin[2] + y / exaggeration
 *     (working CRS, metres); texture coordinates (u, 1 - v) (glTF's v down);
 *     outside land: the ground texture, one repeat per 40 m;
 *   - one material per texture image used (metallic 0, roughness 1), named
 *     after the vegetation type; "ground" for outside; sampler REPEAT,
 *     linear / mipmapped filters (mipmaps left to the viewer); GLB embeds
 *     the images (PNG and JPEG as they are, other formats as PNG);
 *   - node extras: fid, vegetation, texture_id, areas {field: m^2 or null},
 *     stretch {mapping: {l2, linf}}; asset extras: crs (as the scene names
 *     it), crs_wkt (WKT2 2019), epsg (0 when none), origin [3], z_scale,
 *     exaggeration, axes, mappings ["flatten", ...] in TEXCOORD order, sun
 *     {azimuth, altitude} (the renderer's defaults), camera {position,
 *     target, vfov, aspect} (trs_camera_default, in the glTF frame).
 *  OBJ: 'v' in the working CRS (absolute, metres), 'vt' with v up, one group
 *  per parcel surface "g parcel_<fid>" ("parcel_<fid>_<k>" for the k-th of
 *  several, k from 1), then "g outside", faces "f v/vt"; <stem>.mtl beside
 *  it, one material per texture image (map_Kd), "ground" for outside (its
 *  image <stem>_ground.png is written beside), "parcel" (grey) without a
 *  texture table.  With outside = 0 and copy_textures = 0 this is exactly
 *  the OBJ `flatten -o` writes.
 *  progress: stage "export".
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL, bad option, no TIN or mapping, a
 *  format that does not fit the path), TRS_ERR_IO (a file; a texture image
 *  that cannot be read), TRS_ERR_CRS, TRS_ERR_NOMEM, TRS_ERR_CANCELLED.
 *  Reads the scene only.  Since 0.2. */
TRS_API int trs_scene_export(trs_ctx *ctx, const trs_scene *scene, const char *path,
                             const trs_export_opts *opts, trs_progress_fn progress, void *user);

/** Per-parcel number read from a numeric field of the parcel layer @p spec
 *  (e.g. a texture azimuth): @p out gets one value per scene parcel (input
 *  order), matched by fid; NaN for NULL or a fid the layer lacks.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO (file, layer, missing or
 *  non-numeric field), TRS_ERR_NOMEM.  Since 0.2. */
TRS_API int trs_scene_read_parcel_numbers(trs_ctx *ctx, const trs_scene *scene, const char *spec,
                                          const char *field, double *out);

/** Monotonic clock in seconds (for front ends' timings).  Since 0.2. */
TRS_API double trs_clock_seconds(void);

/* ======================================================================
 * Scene files: build once, render many (scenefile.c)
 * ==================================================================== */

/** What trs_scene_save records besides the scene.  trs_scene_save_opts_init:
 *  nothing. */
typedef struct trs_scene_save_opts {
    /** The inputs the scene was built from ("PATH[:LAYER]", as given to the
     *  readers): each file of each (a Shapefile's parts, a raster's
     *  side-cars, as GDAL lists them) is recorded with its absolute path,
     *  size, modification time and SHA-256 so that trs_scene_load can tell
     *  when one changed.  The texture images of the table are recorded
     *  too, always. */
    size_t ninputs;
    const char *const *inputs;
    const char *const *input_roles; /**< per input: "parcels", "elevation",
                                         "textures"... (NULL: "input") */
    /** Build settings to record, "key=value" lines (table
     *  terrascene_settings, for the user and for reports; NULL: none). */
    const char *settings;
} trs_scene_save_opts;

TRS_API void trs_scene_save_opts_init(trs_scene_save_opts *opts);

/** Write everything a render needs to the GeoPackage @p path, through a
 *  temporary file that replaces it only when complete.  Layers a GIS user
 *  can open: "tin" (one Polygon Z per triangle, working CRS: parcel_fid,
 *  NULL outside; vegetation and texture of its parcel; flatten_u0..v2 and
 *  projection_u0..v2, the corners' texture coordinates of each mapping
 *  built, and flatten_part / projection_part, the surface index), "parcels"
 *  (MultiPolygon, parcel_fid, the vegetation areas, the selected
 *  vegetation, texture_id and texture), the attribute tables "textures"
 *  (id, vegetation, path), "terrascene_inputs" (role, path, size, mtime_ns,
 *  sha256), "terrascene_settings" (key, value: format version, working
 *  CRS, origin, the mappings' options, the caller's settings) and
 *  "terrascene_arrays" (name, type, count, data: the same TIN, mappings,
 *  selection and parcels as exact little-endian arrays, which
 *  trs_scene_load reads; editing the GIS layers does not change a load;
 *  also, so that `render --scene` decodes and builds nothing: the render
 *  BVH for exaggeration 1, array render_bvh, in a layout with a version
 *  number, and the decoded, opaque pixels of every texture image the
 *  render shows, arrays texture_<row>_rgba with settings
 *  texture_<row>_pixels "width,height,texels,clear,partial" and
 *  texture_<row>_source, the image's input record).
 *  Needs the TIN (not a scene from a mesh); saves each mapping built and
 *  the selection when made.  An output that is one of the inputs is
 *  refused.
 *  @return TRS_OK, TRS_ERR_MISUSE (NULL, no TIN, a mesh scene),
 *  TRS_ERR_IO (the file, an input that cannot be read for its hash),
 *  TRS_ERR_NOMEM.  Reads the scene only.  Since 0.2. */
TRS_API int trs_scene_save(trs_ctx *ctx, const trs_scene *scene, const char *path,
                           const trs_scene_save_opts *opts);

/** How trs_scene_load treats the recorded inputs. */
enum trs_scene_check {
    /** An input whose size, or modification time and SHA-256, differ from
     *  the record (or that is missing) is TRS_ERR_INPUT naming the file
     *  and what changed; a changed texture image is a warning only (images
     *  are read when rendering, so the render uses the new one). */
    TRS_SCENE_CHECK_INPUTS = 0,
    /** Changed inputs are warnings; the saved scene is loaded as it is. */
    TRS_SCENE_CHECK_WARN = 1,
    /** No check. */
    TRS_SCENE_CHECK_NONE = 2
};

/** What trs_scene_load reads.  trs_scene_load_opts_init: check the
 *  inputs, every mapping. */
typedef struct trs_scene_load_opts {
    int check;          /**< enum trs_scene_check */
    /** Mappings to read: bits 1u << TRS_MAP_FLATTEN / PROJECTION; 0 = every
     *  one saved.  A render needs only its own: the other is not read (a
     *  third of the file on a large TIN). */
    unsigned methods;
} trs_scene_load_opts;

TRS_API void trs_scene_load_opts_init(trs_scene_load_opts *opts);

/** Read a scene file written by trs_scene_save into a new scene that holds
 *  the working CRS, origin, parcels, selection, texture table, TIN and
 *  the mappings asked for exactly as saved (bit for bit): renders,
 *  cameras, exports and queries on it give what they gave on the saved
 *  scene.  It has no elevation inputs: rebuilding its TIN is refused.
 *  Texture images are read from their recorded paths when rendering,
 *  except those whose decoded pixels the file keeps and whose image is
 *  unchanged since the build (size and mtime, or SHA-256, as recorded);
 *  the render BVH the file keeps is used when it is of this terrascene's
 *  layout, for this TIN and intact (else a warning says why and the
 *  render builds it).
 *  @param opts  NULL: trs_scene_load_opts_init's defaults.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO (not a terrascene scene file,
 *  a newer format, a damaged array: the message names the file and the
 *  array), TRS_ERR_INPUT (changed inputs, see enum trs_scene_check),
 *  TRS_ERR_NOMEM.  *out NULL on failure; free with trs_scene_destroy.
 *  Since 0.2. */
TRS_API int trs_scene_load(trs_ctx *ctx, const char *path, const trs_scene_load_opts *opts,
                           trs_scene **out);

/** An animation being written (several frames of one size), e.g. an orbit
 *  of rendered views.  Frames go to the file as they come (memory: one
 *  frame), through a temporary file beside the target that replaces it
 *  only at trs_animation_end.  Since 0.2. */
typedef struct trs_animation trs_animation;

/** Start an animation @p path of @p w x @p h frames at @p fps frames per
 *  second (looping).  Format by extension: .gif (OpenImageIO's GIF writer:
 *  256 colours per frame).  *out NULL on failure.
 *  @return TRS_OK, TRS_ERR_MISUSE (size, fps), TRS_ERR_IO (a format
 *  without frames, the folder not writable), TRS_ERR_NOMEM. */
TRS_API int trs_animation_begin(trs_ctx *ctx, const char *path, int w, int h, double fps,
                                trs_animation **out);
/** Append a frame of @p channels (3 or 4; alpha is dropped) 8-bit
 *  channels, rows of @p row_stride bytes (0: w * channels) from the top.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO. */
TRS_API int trs_animation_add_frame(trs_ctx *ctx, trs_animation *anim, int channels,
                                    const uint8_t *px, size_t row_stride);
/** Finish: close, check and rename into place; frees @p anim whatever the
 *  result.  @return TRS_OK, TRS_ERR_MISUSE (no frame), TRS_ERR_IO. */
TRS_API int trs_animation_end(trs_ctx *ctx, trs_animation *anim);
/** Drop an unfinished animation (the target is untouched); NULL: no-op. */
TRS_API void trs_animation_abort(trs_animation *anim);

/** An image written band by band (rows top to bottom), for stills larger
 *  than memory wants whole: PNG (rows through libpng), TIFF (strips of 16
 *  rows), JPEG; memory is the caller's band.  Through a temporary file
 *  beside @p path that replaces it only at trs_image_stream_end, when every
 *  row was written.  Since 0.2. */
typedef struct trs_image_stream trs_image_stream;

/** Start @p path: @p w x @p h pixels of @p channels (1, 3 or 4) 8-bit
 *  channels (format by extension).  *out NULL on failure.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO, TRS_ERR_NOMEM. */
TRS_API int trs_image_stream_begin(trs_ctx *ctx, const char *path, int w, int h, int channels,
                                   trs_image_stream **out);
/** The next @p nrows rows, @p row_stride bytes apart (0: w * channels).
 *  @return TRS_OK, TRS_ERR_MISUSE (more rows than are left), TRS_ERR_IO. */
TRS_API int trs_image_stream_write(trs_ctx *ctx, trs_image_stream *st, int nrows,
                                   const uint8_t *px, size_t row_stride);
/** Finish: every row written, closed, checked, renamed into place; frees
 *  @p st whatever the result.  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO. */
TRS_API int trs_image_stream_end(trs_ctx *ctx, trs_image_stream *st);
/** Drop an unfinished image (the target is untouched); NULL: no-op. */
TRS_API void trs_image_stream_abort(trs_image_stream *st);

#ifdef __cplusplus
}
#endif
#endif /* TERRASCENE_H */
