/* api_input.c - the inputs stage's file edge: reading the parcel layer,
 * the elevation source and the texture table from a path, a number per
 * parcel from a layer field, the all-or-nothing field write-back, and
 * reading an image (the writers and the safe output files are
 * api_output.c's).  Argument validation lives here; the work is in
 * io_vector.c and io_image.cpp, and the data go into the scene through
 * the same public calls an in-memory front end uses (trs_scene_add_*), so
 * a file and a QGIS layer are held to one set of rules.  GPL-2.0-or-later. */
#include "io.h"
#include "io_vector.h"
#include "scene.h"
#include "textable.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---- GeoJSON's CRS rule ---------------------------------------------------
 * GeoJSON without a "crs" member is longitude/latitude (RFC 7946); OGR then
 * reports EPSG:4326.  Files whose coordinates are plainly no degrees (often
 * metres written by a tool that dropped the member) are told so, or read in
 * the scene's assumed CRS when one is given. */

/* The first x, y of an ISO little-endian Polygon / MultiPolygon WKB (what
 * io_vector gives); 0 if there is none. */
static int wkb_first_xy(const unsigned char *w, size_t n, double xy[2])
{
    size_t off = 0;
    uint32_t type, cnt;
    int depth;
    for (depth = 0; depth < 2; depth++) {
        if (off + 9 > n || w[off] != 1)
            return 0;
        memcpy(&type, w + off + 1, 4);
        memcpy(&cnt, w + off + 5, 4);
        if (cnt == 0)
            return 0;
        type %= 1000;
        if (type == 6) { /* MultiPolygon: the first part */
            off += 9;
            continue;
        }
        if (type != 3 || off + 13 + 16 > n)
            return 0;
        memcpy(&cnt, w + off + 9, 4);
        if (cnt == 0)
            return 0;
        memcpy(&xy[0], w + off + 13, 8);
        memcpy(&xy[1], w + off + 21, 8);
        return 1;
    }
    return 0;
}

static int is_geojson_path(const char *path)
{
    size_t n = path ? strlen(path) : 0;
    return (n > 8 && !strcmp(path + n - 8, ".geojson")) || (n > 5 && !strcmp(path + n - 5, ".json"));
}

static int is_wgs84_geographic(const char *crs)
{
    return crs && (!strcmp(crs, "EPSG:4326") || !strcmp(crs, "OGC:CRS84") || !strcmp(crs, "EPSG:4979"));
}

static int is_lonlat(const double xy[2])
{
    return fabs(xy[0]) <= 360.0 && fabs(xy[1]) <= 90.0;
}

/* ctx's message, prefixed: "<what> '<path>'[ layer '<layer>']: <message>" */
static int prefixed(trs_ctx *ctx, int rc, const char *what, const char *path, const char *layer)
{
    char msg[1024];
    snprintf(msg, sizeof msg, "%s", trs_ctx_errmsg(ctx));
    if (layer && *layer)
        return trs_err(ctx, rc, "%s '%s' layer '%s': %s", what, path, layer, msg);
    return trs_err(ctx, rc, "%s '%s': %s", what, path, msg);
}

static void info_set(trs_source_info *info, const char *kind, const char *path, const char *layer,
                     const char *driver, const char *crs, size_t items)
{
    if (!info)
        return;
    memset(info, 0, sizeof *info);
    snprintf(info->path, sizeof info->path, "%s", path ? path : "");
    snprintf(info->layer, sizeof info->layer, "%s", layer ? layer : "");
    snprintf(info->driver, sizeof info->driver, "%s", driver ? driver : "");
    snprintf(info->crs, sizeof info->crs, "%s", crs ? crs : "");
    info->kind = kind;
    info->items = items;
}

TRS_API int trs_scene_read_parcels(trs_ctx *ctx, trs_scene *scene, const char *spec, size_t nveg,
                                   const char *const *veg, trs_source_info *info)
{
    io_parcels P;
    const char *crs;
    size_t i;
    int rc;
    if (!ctx || !scene || !spec || !veg || !nveg)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_read_parcels: NULL argument or no vegetation field");
    for (i = 0; i < nveg; i++)
        if (!veg[i] || !*veg[i])
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_read_parcels: vegetation field %zu has no name",
                           i + 1);
    memset(&P, 0, sizeof P);
    if ((rc = io_vector_read_parcels(ctx, spec, nveg, veg, &P)) != TRS_OK)
        return rc;
    crs = P.crs;
    if (P.driver && !strcmp(P.driver, "GeoJSON") && is_wgs84_geographic(P.crs)) {
        double xy[2];
        for (i = 0; i < P.n; i++)
            if (wkb_first_xy(P.wkb[i], P.wkb_size[i], xy) && !is_lonlat(xy))
                break;
        if (i < P.n && scene->opt_assume_crs) {
            crs = scene->opt_assume_crs;
        } else if (i < P.n) {
            rc = trs_err(ctx, TRS_ERR_CRS,
                         "parcels '%s': GeoJSON is read as EPSG:4326 (longitude/latitude in degrees) "
                         "by the GeoJSON rules (RFC 7946) when it has no \"crs\" member, but fid %lld "
                         "starts at (%.10g, %.10g), which is no longitude/latitude; if the "
                         "coordinates are metres, say which CRS with --assume-crs EPSG:n (e.g. the "
                         "UTM zone, EPSG:326zz north / 327zz south)",
                         P.path, (long long)P.fid[i], xy[0], xy[1]);
            io_parcels_free(&P);
            return rc;
        }
    }
    rc = trs_scene_add_parcels_wkb(ctx, scene, crs, P.n, (const unsigned char *const *)P.wkb,
                                   P.wkb_size, P.fid, nveg, veg, P.areas, nveg * sizeof(double));
    if (rc != TRS_OK)
        rc = prefixed(ctx, rc, "parcels", P.path, P.layer);
    else
        info_set(info, "parcels", P.path, P.layer, P.driver, P.crs, P.n);
    io_parcels_free(&P);
    return rc;
}

TRS_API int trs_scene_read_elevation(trs_ctx *ctx, trs_scene *scene, const char *spec,
                                     const char *z_field, trs_source_info *info)
{
    io_elevation E;
    const char *kind, *crs;
    size_t items;
    int rc;
    if (!ctx || !scene || !spec)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_read_elevation: NULL argument");
    memset(&E, 0, sizeof E);
    if ((rc = io_vector_read_elevation(ctx, spec, z_field, &E)) != TRS_OK)
        return rc;
    crs = E.crs;
    if (E.kind != IO_ELEV_DEM && E.n && is_geojson_path(E.path) && is_wgs84_geographic(E.crs) &&
        !is_lonlat(E.xyz)) {
        /* the same GeoJSON rule as for the parcels */
        if (scene->opt_assume_crs) {
            crs = scene->opt_assume_crs;
        } else {
            rc = trs_err(ctx, TRS_ERR_CRS,
                         "elevation '%s': GeoJSON is read as EPSG:4326 (longitude/latitude in "
                         "degrees) by the GeoJSON rules (RFC 7946) when it has no \"crs\" member, "
                         "but its first point is (%.10g, %.10g), which is no longitude/latitude; "
                         "if the coordinates are metres, say which CRS with --assume-crs EPSG:n",
                         E.path, E.xyz[0], E.xyz[1]);
            io_elevation_free(&E);
            return rc;
        }
    }
    if (E.kind == IO_ELEV_POINTS) {
        kind = "points";
        items = E.n;
        rc = trs_scene_add_points(ctx, scene, crs, E.n, E.xyz, 3 * sizeof(double));
    } else if (E.kind == IO_ELEV_TIN) {
        kind = "tin";
        items = E.n;
        rc = trs_scene_add_tin_triangles(ctx, scene, crs, E.n, E.xyz, 9 * sizeof(double));
    } else {
        kind = "dem";
        items = E.w * E.h;
        rc = trs_scene_add_dem(ctx, scene, E.crs, E.w, E.h, E.z, E.w * sizeof(float), E.gt,
                               E.nodata, 0);
    }
    if (rc != TRS_OK)
        rc = prefixed(ctx, rc, E.kind == IO_ELEV_DEM ? "elevation DEM" : "elevation", E.path, E.layer);
    else
        info_set(info, kind, E.path, E.layer, NULL, E.crs, items);
    io_elevation_free(&E);
    return rc;
}

TRS_API int trs_scene_read_textures(trs_ctx *ctx, trs_scene *scene, const char *spec,
                                    trs_source_info *info)
{
    io_textures T;
    int rc;
    if (!ctx || !scene || !spec)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_read_textures: NULL argument");
    memset(&T, 0, sizeof T);
    if ((rc = io_vector_read_textures(ctx, spec, NULL, NULL, NULL, &T)) != TRS_OK)
        return rc;
    rc = trs_scene_set_textures(ctx, scene, T.n, T.ids, (const char *const *)T.veg,
                                (const char *const *)T.paths);
    if (rc != TRS_OK)
        rc = prefixed(ctx, rc, "textures", T.path, T.layer);
    else
        info_set(info, "textures", T.path, T.layer, NULL, NULL, T.n);
    io_textures_free(&T);
    return rc;
}

/* ---- a texture table without a scene ------------------------------------ */

struct trs_texture_table {
    io_textures t;
};

TRS_API int trs_texture_table_read(trs_ctx *ctx, const char *spec, trs_texture_table **out)
{
    trs_texture_table *tt;
    int rc;
    if (out)
        *out = NULL;
    if (!ctx || !spec || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_texture_table_read: NULL argument");
    if (!(tt = trs_calloc(1, sizeof *tt)))
        return trs_err(ctx, TRS_ERR_NOMEM, "texture table '%s': out of memory", spec);
    if ((rc = io_vector_read_textures(ctx, spec, NULL, NULL, NULL, &tt->t)) != TRS_OK) {
        trs_mfree(tt);
        return rc;
    }
    *out = tt;
    return TRS_OK;
}

TRS_API int trs_texture_table_from_rows(trs_ctx *ctx, const char *where, size_t ncols,
                                        const char *const *names, size_t nrows,
                                        const char *const *cells, const char *base_dir,
                                        trs_texture_table **out)
{
    trs_texture_table *tt;
    char *dir = NULL;
    size_t c;
    int rc;
    if (out)
        *out = NULL;
    if (!ctx || !out || (ncols && !names) || (nrows && ncols && !cells))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_texture_table_from_rows: NULL argument");
    for (c = 0; c < ncols; c++)
        if (!names[c])
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_texture_table_from_rows: column %zu has no name",
                           c + 1);
    if (!where)
        where = "texture table";
    if (base_dir && *base_dir) {
        /* base_dir/x -> its absolute, normalised folder */
        size_t n = strlen(base_dir);
        char *probe = trs_malloc(n + 3);
        if (!probe)
            return trs_err(ctx, TRS_ERR_NOMEM, "%s: out of memory", where);
        memcpy(probe, base_dir, n);
        memcpy(probe + n, "/x", 3);
        rc = textable_abs_dir_of(probe, &dir);
        trs_mfree(probe);
        if (rc)
            return trs_err(ctx, rc, "%s: cannot resolve the folder '%s'", where, base_dir);
    }
    if (!(tt = trs_calloc(1, sizeof *tt))) {
        trs_mfree(dir);
        return trs_err(ctx, TRS_ERR_NOMEM, "%s: out of memory", where);
    }
    rc = textable_from_cells(ctx, where, ncols, names, nrows, cells, dir, NULL, NULL, NULL, &tt->t);
    trs_mfree(dir);
    if (rc) {
        trs_mfree(tt);
        return rc;
    }
    *out = tt;
    return TRS_OK;
}

TRS_API void trs_texture_table_destroy(trs_texture_table *tt)
{
    if (!tt)
        return;
    io_textures_free(&tt->t);
    trs_mfree(tt);
}

TRS_API size_t trs_texture_table_count(const trs_texture_table *tt)
{
    return tt ? tt->t.n : 0;
}

TRS_API int trs_texture_table_row(trs_ctx *ctx, const trs_texture_table *tt, size_t i, int64_t *id,
                                  const char **vegetation, const char **path)
{
    if (!ctx || !tt)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_texture_table_row: NULL argument");
    if (i >= tt->t.n)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_texture_table_row: row %zu of %zu", i, tt->t.n);
    if (id)
        *id = tt->t.ids[i];
    if (vegetation)
        *vegetation = tt->t.veg[i];
    if (path)
        *path = tt->t.paths[i];
    return TRS_OK;
}

/* ---- writing ------------------------------------------------------------- */

TRS_API int trs_layer_write_field(trs_ctx *ctx, const char *spec, const char *field, int type,
                                  size_t n, const int64_t *fid, const char *const *str,
                                  const double *num, char *used_name, size_t used_size,
                                  int *method)
{
    if (!ctx || !spec || !field)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_layer_write_field: NULL argument");
    if (type != TRS_FIELD_STRING && type != TRS_FIELD_REAL)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_layer_write_field: type %d is not a trs_field_type",
                       type);
    return io_vector_write_field(ctx, spec, field,
                                 type == TRS_FIELD_STRING ? IO_FIELD_STRING : IO_FIELD_REAL, n, fid,
                                 str, num, used_name, used_size, method);
}

/* ---- a number per parcel from a layer field ------------------------------ */

TRS_API int trs_scene_read_parcel_numbers(trs_ctx *ctx, const trs_scene *scene, const char *spec,
                                          const char *field, double *out)
{
    io_parcels ip;
    size_t k, j;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !spec || !field || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "reading a parcel field: NULL argument");
    memset(&ip, 0, sizeof ip);
    rc = io_vector_read_parcel_azimuths(ctx, spec, field, &ip);
    if (rc) {
        io_parcels_free(&ip);
        return rc;
    }
    for (k = 0; k < scene->nparcels; k++) {
        out[k] = NAN;
        for (j = 0; j < ip.n; j++)
            if (ip.fid[j] == scene->fid[k]) {
                out[k] = ip.areas[j];
                break;
            }
    }
    io_parcels_free(&ip);
    return TRS_OK;
}

/* ---- images --------------------------------------------------------------- */

TRS_API int trs_image_read(trs_ctx *ctx, const char *path, int *w, int *h, uint8_t **rgba)
{
    trs_image img;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (rgba)
        *rgba = NULL;
    if (!path || !w || !h || !rgba)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_image_read: NULL path or out");
    memset(&img, 0, sizeof img);
    if ((rc = io_image_read(ctx, path, &img)) != TRS_OK)
        return rc;
    *w = img.w;
    *h = img.h;
    *rgba = img.rgba;
    img.rgba = NULL;
    trs_image_clear(&img);
    return TRS_OK;
}
