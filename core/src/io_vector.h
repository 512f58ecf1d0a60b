/* io_vector.h - the GDAL/OGR edge: reading parcels, elevation, texture
 * tables from files, and the all-or-nothing write-back of one field.
 *
 * terrascene core, GPL-2.0-or-later.  Used by the CLI and the headless
 * harness; the plugin hands QGIS features to the public API instead.
 *
 * Data sources are named "PATH[:LAYER]".  If PATH:LAYER exists as a file
 * as given, it is the path (no layer).  Otherwise it is split at the last
 * ':'.  Without a layer, a dataset with one layer uses it; with several,
 * the first layer whose geometry suits the purpose (polygons for parcels,
 * points or triangles for elevation, any for tables) is used.
 *
 * Rules (see io_vector.c for details):
 *   - parcels: Polygon / MultiPolygon (curved types are linearised; Z and M
 *     are ignored by the scene).  A feature with no geometry, an empty
 *     geometry, a non-polygon geometry or an INVALID geometry (GEOS
 *     IsValid: self-intersection, ring crossing a hole...) is REJECTED with
 *     its fid; nothing is repaired.  Vegetation fields must exist and be
 *     numeric (Integer, Integer64, Real); NULL/unset -> NaN ("no area");
 *     a stored NaN, infinite or negative value is an error naming the fid
 *     and field.
 *   - elevation: PointZ / MultiPointZ (multipoints are exploded), Z from
 *     the geometry or from a numeric field (z_field); a TIN layer of
 *     triangle PolygonZ / TriangleZ / TINZ / PolyhedralSurfaceZ features;
 *     or a DEM raster (band 1).  NaN / infinite Z is an error with the
 *     fid; fewer than three non-collinear points is an error.
 *   - CRS: each layer's CRS is exported as "AUTH:CODE" when it has an
 *     authority code, else as WKT2; NULL when the layer has none (the
 *     caller then needs an assumed CRS).
 *   - texture table: CSV (header id,vegetation,path by default) or any OGR
 *     table; "id" may be absent (then the row number, from 1); relative
 *     image paths are made absolute against the table's folder.
 *
 * Every error message names the file, the layer, and the fid or field
 * where there is one, and ends with GDAL's own message when GDAL gave one
 * (captured with a temporary thread-local CPL error handler; nothing is
 * printed). */
#ifndef TRS_IO_VECTOR_H
#define TRS_IO_VECTOR_H

#include "trs_internal.h"

/** Split "PATH[:LAYER]" (rules above).  *path and *layer are trs_malloc'd
 *  (*layer NULL when none). */
int io_vector_split_spec(trs_ctx *ctx, const char *spec, char **path, char **layer);

/* ---- parcels ----------------------------------------------------------- */
typedef struct io_parcels {
    size_t n;
    unsigned char **wkb;  /* n ISO WKB geometries (little-endian) */
    size_t *wkb_size;     /* n byte sizes */
    int64_t *fid;         /* n OGR feature ids */
    size_t nveg;
    double *areas;        /* n rows of nveg values, NaN = NULL */
    char *crs;            /* "AUTH:CODE" or WKT; NULL if the layer has none */
    char *path;           /* dataset path as opened */
    char *layer;          /* layer name as opened */
    char *driver;         /* GDAL driver short name ("GPKG", "ESRI Shapefile", ...) */
} io_parcels;

/** Read a parcel layer with @p nveg vegetation fields named @p veg. */
int io_vector_read_parcels(trs_ctx *ctx, const char *spec, size_t nveg, const char *const *veg,
                           io_parcels *out);
/** The same for one numeric field of azimuths in degrees (--azimuth-field):
 *  any finite value, NULL = NaN; messages name --azimuth-field. */
int io_vector_read_parcel_azimuths(trs_ctx *ctx, const char *spec, const char *field,
                                   io_parcels *out);
void io_parcels_free(io_parcels *p);

/* ---- elevation ----------------------------------------------------------- */
enum io_elev_kind { IO_ELEV_POINTS = 1, IO_ELEV_TIN = 2, IO_ELEV_DEM = 3 };

typedef struct io_elevation {
    int kind;             /* enum io_elev_kind */
    size_t n;             /* POINTS: points (3 doubles); TIN: triangles (9 doubles) */
    double *xyz;
    /* DEM */
    size_t w, h;
    float *z;             /* w*h, row-major from the top row */
    double gt[6];         /* GDAL geotransform */
    double nodata;        /* NaN when the band has none */
    char *crs;            /* as for parcels */
    char *path, *layer;   /* layer NULL for a raster */
} io_elevation;

/** Read elevation: a vector layer of points (Z or @p z_field), a TIN layer,
 *  or a raster (tried when the dataset has no vector layer). */
int io_vector_read_elevation(trs_ctx *ctx, const char *spec, const char *z_field,
                             io_elevation *out);
void io_elevation_free(io_elevation *e);

/* ---- texture table ------------------------------------------------------- */
typedef struct io_textures {
    size_t n;
    int64_t *ids;
    char **veg;
    char **paths;         /* absolute */
    char *path, *layer;
} io_textures;

/** Read a texture table; column names NULL = "id", "vegetation", "path". */
int io_vector_read_textures(trs_ctx *ctx, const char *spec, const char *id_col,
                            const char *veg_col, const char *path_col, io_textures *out);
void io_textures_free(io_textures *t);

/* ---- write-back ------------------------------------------------------------ */
enum io_field_type { IO_FIELD_STRING = 0, IO_FIELD_REAL = 1 };

/** How io_vector_write_field made the change. */
enum io_write_method { IO_WRITE_TRANSACTION = 1, IO_WRITE_COPY_RENAME = 2,
                       /* on failure only: a multi-file replacement stopped
                        * half-way; its journal completes it on the next
                        * write-back (the message says so) */
                       IO_WRITE_PARTIAL = 3 };

/** Write one field of the features of a layer, all of them or none.
 *  @param field   field name (created if missing, as String or Real).  In
 *                 formats with 10-character field names (Shapefile/dBase)
 *                 a longer name is cut to 10 characters and the user is
 *                 told through trs_warn; the name used is returned in
 *                 @p used_name (may be NULL).
 *  @param type    enum io_field_type.
 *  @param n       number of features to write: fid[i] gets str[i] (STRING)
 *                 or num[i] (REAL, NaN written as NULL).  Every fid must
 *                 exist in the layer.
 *  @param method  out, may be NULL: enum io_write_method used.
 *  Formats with transactions (GPKG, SQLite, PostgreSQL) are written in one
 *  dataset transaction, rolled back on any error (field creation included:
 *  it is transactional there).  Other formats are copied (all the files
 *  GDAL lists for the dataset) into a temporary folder next to the
 *  original, written there, and each file is then rename()d over its
 *  original; on error the copy is deleted and the originals are untouched.
 *  Before any rename the copy is fsync'd, re-opened and checked (feature
 *  count, every written value read back); the folder is fsync'd after.
 *  Symbolic links are kept (the files they point to are replaced), as are
 *  mode and owner; a file with several hard links is refused.  Only the
 *  files whose bytes changed are replaced (a Shapefile field: the .dbf
 *  alone, so one atomic rename); several are replaced under a journal
 *  (".terrascene-journal-<pid>-<name>", rolled forward by the next open
 *  of a dataset in that folder, once that process is gone).
 *  A Shapefile without .cpg whose .dbf is ASCII gets a .cpg "UTF-8" when a
 *  value is not ASCII; a value the layer's encoding cannot store is
 *  refused (TRS_ERR_INPUT), never stored as something else.  Stale
 *  ".terrascene-write-<pid>-*" folders of dead processes are removed.
 *  TEST HOOK: the environment variable TERRASCENE_TEST_FAIL_WRITE_AFTER=N
 *  makes the write fail (TRS_ERR_IO) after N features were written.
 *  @return TRS_OK, TRS_ERR_MISUSE, TRS_ERR_IO, TRS_ERR_INPUT (unknown fid,
 *  existing field of another type, string too long for the format),
 *  TRS_ERR_NOMEM. */
int io_vector_write_field(trs_ctx *ctx, const char *spec, const char *field, int type, size_t n,
                          const int64_t *fid, const char *const *str, const double *num,
                          char *used_name, size_t used_size, int *method);

/** The default write-back field and the 10-character variant. */
#define IO_TEXTURE_FIELD TRS_TEXTURE_FIELD

#endif
