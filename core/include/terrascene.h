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
    /** Snap tolerance for nearly coincident parcel vertices / boundaries
     *  (metres, default 0.01). */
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
} trs_tin_opts;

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
 *   - elevation points with the same x, y: one vertex, Z = the mean;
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
 *     data vertices bordering the gap plus a harmonic fill of the residual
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
    int refine;                /**< cap on ARAP refinement iterations, which stop earlier
                                    when converged (trs_flatten_part; default 100; 0 = off) */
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

#ifdef __cplusplus
}
#endif
#endif /* TERRASCENE_H */
