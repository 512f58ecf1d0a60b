/* io_vector.c - the GDAL/OGR edge: parcels, elevation (points, TIN layer,
 * DEM raster) and texture tables from files; the all-or-nothing write-back
 * of one field (Texture_image, tex_stretch, ...).
 *
 * terrascene core, GPL-2.0-or-later.  The rules are listed in io_vector.h;
 * in short:
 *   - INVALID GEOMETRY IS REJECTED, NOT REPAIRED: a parcel whose geometry
 *     is missing, empty, not polygonal, or not valid by GEOS (OGR_G_IsValid:
 *     self-intersecting rings, holes outside their shell, overlapping
 *     parts...) stops the read with an error naming the file, layer and fid
 *     (and GEOS's reason).  Repairing silently would change areas the user
 *     entered per parcel; the user fixes the layer (QGIS "Fix geometries").
 *   - NULL vegetation values are NaN ("no area"); stored NaN, infinite or
 *     negative values are errors naming the fid and field.
 *   - CRS: exported per layer as "AUTH:CODE" or WKT2; the scene applies the
 *     working-CRS policy (projected metric kept, geographic / feet -> UTM of
 *     the centre, --crs overrides, no CRS is an error unless --assume-crs).
 *
 * GDAL errors are captured with a temporary thread-local error handler
 * (CPLPushErrorHandlerEx) for the duration of each call and appended to the
 * context's message as ": GDAL: <text>".  Nothing is printed.
 */
#include "io_vector.h"
#include "io_out.h"
#include "textable.h"

/* GDAL's headers use enumerators beyond int (wkbPoint25D...): not -Wpedantic clean. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <ogr_api.h>
#include <ogr_srs_api.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

/** Longest field name in dBase-based formats (Shapefile). */
#define IO_DBF_NAME_MAX 10
/** Longest string a dBase field holds. */
#define IO_DBF_STRING_MAX 254
/** Largest DEM accepted (cells), about 1 GiB of float32. */
#define IO_DEM_MAX_CELLS ((size_t)1 << 28)
/** Relative tolerance for "collinear" elevation points (of the extent). */
#define IO_COLLINEAR_EPS 1e-9
/** Environment variable of the write-back failure-injection test hook. */
#define IO_FAIL_WRITE_ENV "TERRASCENE_TEST_FAIL_WRITE_AFTER"
/** Relative tolerance when a written Real field is read back (dBase
 *  stores decimal text with 15 digits after the point). */
#define IO_VERIFY_REL 1e-9
/** Free-space check before a transactional write-back (check_room): bytes
 *  counted per written row besides its value, and a fixed margin. */
#define IO_ROOM_PER_ROW 64
#define IO_ROOM_MARGIN (256u * 1024u)

/* ---- GDAL error capture ----------------------------------------------------- */

typedef struct gdal_cap {
    char err[768];  /* last CE_Failure/CE_Fatal message */
    char warn[512]; /* last CE_Warning message */
} gdal_cap;

static void CPL_STDCALL cap_handler(CPLErr cls, CPLErrorNum no, const char *msg)
{
    gdal_cap *c = CPLGetErrorHandlerUserData();
    (void)no;
    if (!c || !msg)
        return;
    if (cls == CE_Failure || cls == CE_Fatal)
        snprintf(c->err, sizeof c->err, "%s", msg);
    else if (cls == CE_Warning)
        snprintf(c->warn, sizeof c->warn, "%s", msg);
}

static void cap_begin(gdal_cap *c)
{
    c->err[0] = c->warn[0] = '\0';
    CPLPushErrorHandlerEx(cap_handler, c);
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
}

static void cap_end(void) { CPLPopErrorHandler(); }

static void cap_clear(gdal_cap *c) { c->err[0] = c->warn[0] = '\0'; }

/* Where an error happened: "parcels 'a.gpkg' layer 'p'". */
typedef struct src_ref {
    const char *what;
    const char *path;
    const char *layer;
} src_ref;

/* Record "<what> '<path>' layer '<layer>': <message>[: GDAL: <gdal>]". */
static int src_err(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
static int src_err(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, int code, const char *fmt, ...)
{
    char buf[TRS_ERRMSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (r && r->layer)
        trs_err(ctx, code, "%s '%s' layer '%s': %s", r->what, r->path, r->layer, buf);
    else if (r)
        trs_err(ctx, code, "%s '%s': %s", r->what, r->path, buf);
    else
        trs_err(ctx, code, "%s", buf);
    if (cap && cap->err[0])
        trs_err_append(ctx, ": GDAL: %s", cap->err);
    if (cap)
        cap_clear(cap);
    return code;
}

static int nomem(trs_ctx *ctx, const src_ref *r)
{
    return src_err(ctx, NULL, r, TRS_ERR_NOMEM, "out of memory");
}

/* ---- small helpers ------------------------------------------------------------ */

static char *dup_n(const char *s, size_t n)
{
    char *d = trs_malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = '\0';
    }
    return d;
}

/* Grow an array to hold @p need elements (doubling). */
static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    size_t c;
    void *q;
    if (need <= *cap)
        return 0;
    c = *cap ? *cap : 64;
    while (c < need)
        c *= 2;
    q = trs_reallocarray(*p, c, elem);
    if (!q)
        return -1;
    *p = q;
    *cap = c;
    return 0;
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0;
}

int io_vector_split_spec(trs_ctx *ctx, const char *spec, char **path, char **layer)
{
    const char *colon;
    *path = *layer = NULL;
    if (!spec || !*spec)
        return trs_err(ctx, TRS_ERR_MISUSE, "empty layer path");
    colon = strrchr(spec, ':');
    if (is_file(spec) || !colon) {
        *path = trs_strdup(spec);
        return *path ? TRS_OK : trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a layer name");
    }
    {
        size_t plen = (size_t)(colon - spec);
        char *prefix = dup_n(spec, plen);
        if (!prefix)
            return trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a layer name");
        /* "PG:dbname=..." and other connection strings have a bare prefix */
        if (plen && (is_file(prefix) || strchr(prefix, '/') || strchr(prefix, '.'))) {
            *path = prefix;
            if (colon[1]) {
                *layer = trs_strdup(colon + 1);
                if (!*layer) {
                    trs_mfree(prefix);
                    *path = NULL;
                    return trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a layer name");
                }
            }
            return TRS_OK;
        }
        trs_mfree(prefix);
    }
    *path = trs_strdup(spec);
    return *path ? TRS_OK : trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a layer name");
}

/* The path must exist unless it is a GDAL connection string / virtual path. */
static int check_exists(trs_ctx *ctx, const src_ref *r)
{
    if (is_file(r->path) || strchr(r->path, ':') || !strncmp(r->path, "/vsi", 4))
        return TRS_OK;
    return trs_err(ctx, TRS_ERR_IO, "%s: file '%s' does not exist", r->what, r->path);
}

/* "AUTH:CODE" or WKT2 of an SRS; *out NULL for no SRS. */
static int srs_text(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, OGRSpatialReferenceH srs,
                    char **out)
{
    const char *auth, *code;
    *out = NULL;
    if (!srs)
        return TRS_OK;
    auth = OSRGetAuthorityName(srs, NULL);
    /* A GeoPackage layer written without a CRS carries srs_id 0 ("Undefined
     * geographic SRS") or -1 ("Undefined Cartesian SRS"): that is no CRS. */
    if (!auth) {
        const char *name = OSRGetName(srs);
        if (name && !strncmp(name, "Undefined ", 10))
            return TRS_OK;
    }
    code = OSRGetAuthorityCode(srs, NULL);
    if (auth && code) {
        char buf[128];
        snprintf(buf, sizeof buf, "%s:%s", auth, code);
        *out = trs_strdup(buf);
    } else {
        char *wkt = NULL;
        const char *opts[] = {"FORMAT=WKT2_2019", "MULTILINE=NO", NULL};
        if (OSRExportToWktEx(srs, &wkt, opts) != OGRERR_NONE || !wkt) {
            CPLFree(wkt);
            return src_err(ctx, cap, r, TRS_ERR_CRS, "cannot export the layer's CRS as WKT");
        }
        *out = trs_strdup(wkt);
        CPLFree(wkt);
    }
    return *out ? TRS_OK : nomem(ctx, r);
}

enum purpose { PURPOSE_POLYGONS, PURPOSE_ELEVATION, PURPOSE_TABLE };

static int is_polygonal(OGRwkbGeometryType t)
{
    t = OGR_GT_Flatten(t);
    return t == wkbPolygon || t == wkbMultiPolygon || t == wkbCurvePolygon || t == wkbMultiSurface;
}

static int is_pointlike(OGRwkbGeometryType t)
{
    t = OGR_GT_Flatten(t);
    return t == wkbPoint || t == wkbMultiPoint;
}

static int is_trianglelike(OGRwkbGeometryType t)
{
    t = OGR_GT_Flatten(t);
    return t == wkbPolygon || t == wkbMultiPolygon || t == wkbTriangle || t == wkbTIN ||
           t == wkbPolyhedralSurface;
}

static int suits(OGRLayerH l, enum purpose p)
{
    OGRwkbGeometryType t = OGR_L_GetGeomType(l);
    switch (p) {
    case PURPOSE_POLYGONS:
        return is_polygonal(t);
    case PURPOSE_ELEVATION:
        return is_pointlike(t) || is_trianglelike(t);
    default:
        return 1;
    }
}

/* Comma-separated layer names, for messages. */
static void layer_names(GDALDatasetH ds, char *buf, size_t size)
{
    int i, n = GDALDatasetGetLayerCount(ds);
    size_t len = 0;
    buf[0] = '\0';
    for (i = 0; i < n && len + 1 < size; i++) {
        int w = snprintf(buf + len, size - len, "%s'%s'", i ? ", " : "",
                         OGR_L_GetName(GDALDatasetGetLayer(ds, i)));
        if (w < 0)
            break;
        len += (size_t)w;
    }
    if (len >= size && size > 4)
        memcpy(buf + size - 4, "...", 4);
}

/* Pick the layer named r->layer, or (none named) the only one / the first
 * one suiting @p p.  Sets r->layer to the layer's name (borrowed from
 * GDAL, valid while ds is open). */
static int pick_layer(trs_ctx *ctx, gdal_cap *cap, src_ref *r, GDALDatasetH ds, enum purpose p,
                      OGRLayerH *out)
{
    int i, n = GDALDatasetGetLayerCount(ds);
    char names[512];
    *out = NULL;
    if (r->layer) {
        OGRLayerH l = GDALDatasetGetLayerByName(ds, r->layer);
        if (!l) {
            const char *want = r->layer;
            layer_names(ds, names, sizeof names);
            r->layer = NULL;
            return src_err(ctx, cap, r, TRS_ERR_INPUT, "no layer '%s' (layers: %s)", want,
                           n ? names : "none");
        }
        *out = l;
        return TRS_OK;
    }
    if (n <= 0)
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "the dataset has no vector layer");
    *out = GDALDatasetGetLayer(ds, 0);
    if (n > 1)
        for (i = 0; i < n; i++) {
            OGRLayerH l = GDALDatasetGetLayer(ds, i);
            if (suits(l, p)) {
                *out = l;
                break;
            }
        }
    r->layer = OGR_L_GetName(*out);
    return TRS_OK;
}

static int recover_journals(const char *dir);

/* A write-back killed between the renames of a multi-file replacement
 * left a journal beside the dataset: complete it before anything reads. */
static void recover_dataset_dir(trs_ctx *ctx, const src_ref *r)
{
    char *real = io_out_resolve(r->path), *sl;
    if (!real)
        return;
    sl = strrchr(real, '/');
    if (sl && sl != real)
        *sl = '\0';
    else if (sl)
        sl[1] = '\0';
    if (recover_journals(sl ? real : ".") > 0)
        trs_warn(ctx, "%s '%s': completed an interrupted earlier write-back (its journal)", r->what,
                 r->path);
    trs_mfree(real);
}

/* Whether "<file>-journal" is hot by SQLite's own test: present, not
 * empty, and its first byte not zero.  A writer killed before it synced its
 * journal leaves one whose header magic is still zeros (SQLite writes the
 * magic only after the sync, and no page of the database before it): the
 * database is intact, SQLite ignores that journal and overwrites it on the
 * next write, so it is not an interrupted write. */
static int journal_is_hot(const char *j)
{
    struct stat st;
    unsigned char first = 0;
    FILE *f;
    if (stat(j, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0)
        return 0;
    f = fopen(j, "rb");
    if (!f)
        return 1; /* cannot tell: let the read-write open decide */
    if (fread(&first, 1, 1, f) != 1)
        first = 0;
    fclose(f);
    return first != 0;
}

/* A GeoPackage / SQLite file whose writer was killed keeps a hot journal
 * ("<file>-journal"); SQLite rolls it back only on a read-write open, and
 * until then every read-only open fails ("attempt to write a readonly
 * database").  Roll it back here with one read-write open, or say exactly
 * that when the file is not writable. */
static int recover_hot_journal(trs_ctx *ctx, gdal_cap *cap, const src_ref *r)
{
    size_t n = strlen(r->path);
    char *j = trs_malloc(n + 9);
    GDALDatasetH ds;
    if (!j)
        return nomem(ctx, r);
    memcpy(j, r->path, n);
    memcpy(j + n, "-journal", 9);
    if (!journal_is_hot(j)) {
        trs_mfree(j);
        return TRS_OK;
    }
    if (access(r->path, W_OK) != 0) {
        int rc = src_err(ctx, NULL, r, TRS_ERR_IO,
                         "holds an interrupted write (hot journal '%s') that SQLite rolls back "
                         "only when the file is opened read-write, and it is not writable here: "
                         "open it once read-write as its owner (e.g. ogrinfo '%s')",
                         j, r->path);
        trs_mfree(j);
        return rc;
    }
    ds = GDALOpenEx(r->path, GDAL_OF_VECTOR | GDAL_OF_UPDATE, NULL, NULL, NULL);
    if (ds) {
        GDALDatasetGetLayerCount(ds);
        GDALClose(ds);
    }
    if (journal_is_hot(j)) {
        int rc = src_err(ctx, cap, r, TRS_ERR_IO,
                         "holds an interrupted write (hot journal '%s') that could not be rolled "
                         "back",
                         j);
        trs_mfree(j);
        return rc;
    }
    trs_warn(ctx, "%s '%s': rolled back an interrupted earlier write (hot journal '%s')", r->what,
             r->path, j);
    trs_mfree(j);
    cap_clear(cap);
    return TRS_OK;
}

static GDALDatasetH open_vector(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, int update,
                                int *rc)
{
    GDALDatasetH ds;
    unsigned flags = GDAL_OF_VECTOR | (update ? GDAL_OF_UPDATE : GDAL_OF_READONLY);
    *rc = TRS_OK;
    recover_dataset_dir(ctx, r);
    if (!update && (*rc = recover_hot_journal(ctx, cap, r)) != TRS_OK)
        return NULL;
    ds = GDALOpenEx(r->path, flags | GDAL_OF_VERBOSE_ERROR, NULL, NULL, NULL);
    if (!ds)
        *rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot open as a vector dataset%s",
                      update ? " for writing" : "");
    return ds;
}

static int field_is_numeric(OGRFieldType t)
{
    return t == OFTInteger || t == OFTInteger64 || t == OFTReal;
}

/* Names and types of the fields of a layer, for messages. */
static void field_list(OGRFeatureDefnH defn, int numeric_only, char *buf, size_t size)
{
    int i, n = OGR_FD_GetFieldCount(defn);
    size_t len = 0;
    buf[0] = '\0';
    for (i = 0; i < n && len + 1 < size; i++) {
        OGRFieldDefnH f = OGR_FD_GetFieldDefn(defn, i);
        int w;
        if (numeric_only && !field_is_numeric(OGR_Fld_GetType(f)))
            continue;
        w = snprintf(buf + len, size - len, "%s%s", len ? ", " : "", OGR_Fld_GetNameRef(f));
        if (w < 0)
            break;
        len += (size_t)w;
    }
    if (!len)
        snprintf(buf, size, "none");
}

static int have_geos(void)
{
    int a = 0, b = 0, c = 0;
    return OGRGetGEOSVersion(&a, &b, &c) ? 1 : 0;
}

/* ---- parcels ------------------------------------------------------------------ */

void io_parcels_free(io_parcels *p)
{
    size_t i;
    if (!p)
        return;
    if (p->wkb)
        for (i = 0; i < p->n; i++)
            trs_mfree(p->wkb[i]);
    trs_mfree(p->wkb);
    trs_mfree(p->wkb_size);
    trs_mfree(p->fid);
    trs_mfree(p->areas);
    trs_mfree(p->crs);
    trs_mfree(p->path);
    trs_mfree(p->layer);
    trs_mfree(p->driver);
    memset(p, 0, sizeof *p);
}

/* Checks one parcel geometry; returns a linear copy in *lin when it had
 * curves (caller destroys). */
static int check_parcel_geom(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, long long fid,
                             OGRGeometryH g, int geos, OGRGeometryH *lin)
{
    OGRwkbGeometryType t;
    *lin = NULL;
    if (!g)
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld has no geometry", fid);
    t = OGR_G_GetGeometryType(g);
    if (!is_polygonal(t))
        return src_err(ctx, cap, r, TRS_ERR_INPUT,
                       "fid %lld is a %s, not a Polygon or MultiPolygon", fid,
                       OGRGeometryTypeToName(t));
    if (OGR_G_IsEmpty(g))
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld has an empty geometry", fid);
    if (OGR_G_HasCurveGeometry(g, TRUE)) {
        *lin = OGR_G_GetLinearGeometry(g, 0.0, NULL);
        if (!*lin)
            return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld: cannot linearise its curves",
                           fid);
        g = *lin;
    }
    if (geos) {
        cap_clear(cap);
        if (!OGR_G_IsValid(g)) {
            char why[sizeof cap->err];
            snprintf(why, sizeof why, "%s", cap->warn[0] ? cap->warn : cap->err);
            cap_clear(cap);
            if (*lin) {
                OGR_G_DestroyGeometry(*lin);
                *lin = NULL;
            }
            return src_err(ctx, cap, r, TRS_ERR_INPUT,
                           "fid %lld has an invalid geometry (%s); invalid parcels are "
                           "rejected, not repaired: fix the layer (e.g. QGIS Fix geometries)",
                           fid, why[0] ? why : "GEOS says invalid");
        }
    }
    return TRS_OK;
}

/* @p azimuth: the one field is --azimuth-field (degrees, any finite value),
 * not vegetation areas; messages name it so. */
static int read_parcels(trs_ctx *ctx, const char *spec, size_t nveg, const char *const *veg,
                        int azimuth, io_parcels *out)
{
    gdal_cap cap;
    src_ref r = {"parcels", NULL, NULL};
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    OGRFeatureDefnH defn;
    OGRFeatureH f = NULL;
    int *idx = NULL, rc, geos;
    size_t cap_sz = 0, cap_fid = 0, cap_area = 0, cap_wkb = 0, j;
    char *path = NULL, *layer = NULL;

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || !veg || nveg == 0)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_parcels: bad arguments");
    memset(out, 0, sizeof *out);
    rc = io_vector_split_spec(ctx, spec, &path, &layer);
    if (rc)
        return rc;
    out->path = path;
    r.path = path;
    r.layer = layer;
    rc = check_exists(ctx, &r);
    if (rc) {
        trs_mfree(layer);
        io_parcels_free(out);
        return rc;
    }
    cap_begin(&cap);
    ds = open_vector(ctx, &cap, &r, 0, &rc);
    if (!ds)
        goto fail;
    rc = pick_layer(ctx, &cap, &r, ds, PURPOSE_POLYGONS, &lyr);
    if (rc)
        goto fail;
    if (!(out->layer = trs_strdup(r.layer)) ||
        !(out->driver = trs_strdup(GDALGetDriverShortName(GDALGetDatasetDriver(ds))))) {
        rc = nomem(ctx, &r);
        goto fail;
    }
    r.layer = out->layer;
    {
        OGRwkbGeometryType lt = OGR_L_GetGeomType(lyr);
        if (OGR_GT_Flatten(lt) != wkbUnknown && !is_polygonal(lt)) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "the layer holds %s geometries, not polygons (a parcel layer needs "
                         "Polygon or MultiPolygon features)",
                         lt == wkbNone ? "no" : OGRGeometryTypeToName(lt));
            goto fail;
        }
    }
    defn = OGR_L_GetLayerDefn(lyr);
    idx = trs_mallocarray(nveg, sizeof *idx);
    if (!idx) {
        rc = nomem(ctx, &r);
        goto fail;
    }
    {
        char missing[512], bad[512];
        size_t ml = 0, bl = 0;
        missing[0] = bad[0] = '\0';
        for (j = 0; j < nveg; j++) {
            int w;
            idx[j] = OGR_FD_GetFieldIndex(defn, veg[j]);
            if (idx[j] < 0) {
                w = snprintf(missing + ml, sizeof missing - ml, "%s'%s'", ml ? ", " : "", veg[j]);
                if (w > 0 && (size_t)w < sizeof missing - ml)
                    ml += (size_t)w;
            } else {
                OGRFieldType t = OGR_Fld_GetType(OGR_FD_GetFieldDefn(defn, idx[j]));
                if (!field_is_numeric(t)) {
                    w = snprintf(bad + bl, sizeof bad - bl, "%s'%s' is %s", bl ? ", " : "",
                                 veg[j], OGR_GetFieldTypeName(t));
                    if (w > 0 && (size_t)w < sizeof bad - bl)
                        bl += (size_t)w;
                }
            }
        }
        if (ml || bl) {
            char fields[512];
            field_list(defn, 0, fields, sizeof fields);
            if (ml && azimuth)
                rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                             "--azimuth-field %s is not a field of the layer (its fields: %s)",
                             missing, fields);
            else if (ml)
                rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                             "missing vegetation field%s %s%s%s (the layer's fields: %s)",
                             strchr(missing, ',') ? "s" : "", missing, bl ? "; non-numeric: " : "",
                             bad, fields);
            else
                rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                             "%s%s %s, not numeric (%s must be numbers)",
                             azimuth ? "--azimuth-field" : "vegetation field",
                             !azimuth && strchr(bad, ',') ? "s" : "", bad,
                             azimuth ? "azimuths" : "areas");
            goto fail;
        }
    }
    geos = have_geos();
    OGR_L_ResetReading(lyr);
    cap_clear(&cap);
    while ((f = OGR_L_GetNextFeature(lyr)) != NULL) {
        OGRGeometryH g = OGR_F_GetGeometryRef(f), lin = NULL;
        long long fid = (long long)OGR_F_GetFID(f);
        size_t n = out->n, sz;
        double *row;
        rc = check_parcel_geom(ctx, &cap, &r, fid, g, geos, &lin);
        if (rc)
            goto fail;
        if (lin)
            g = lin;
        if (grow((void **)&out->wkb, &cap_wkb, n + 1, sizeof *out->wkb) ||
            grow((void **)&out->wkb_size, &cap_sz, n + 1, sizeof *out->wkb_size) ||
            grow((void **)&out->fid, &cap_fid, n + 1, sizeof *out->fid) ||
            grow((void **)&out->areas, &cap_area, (n + 1) * nveg, sizeof *out->areas)) {
            if (lin)
                OGR_G_DestroyGeometry(lin);
            rc = nomem(ctx, &r);
            goto fail;
        }
        sz = OGR_G_WkbSizeEx(g);
        out->wkb[n] = trs_malloc(sz);
        if (!out->wkb[n]) {
            if (lin)
                OGR_G_DestroyGeometry(lin);
            rc = nomem(ctx, &r);
            goto fail;
        }
        out->n = n + 1; /* owns wkb[n] from here */
        if (OGR_G_ExportToIsoWkb(g, wkbNDR, out->wkb[n]) != OGRERR_NONE) {
            if (lin)
                OGR_G_DestroyGeometry(lin);
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "fid %lld: cannot export its geometry", fid);
            goto fail;
        }
        if (lin)
            OGR_G_DestroyGeometry(lin);
        out->wkb_size[n] = sz;
        out->fid[n] = (int64_t)fid;
        row = out->areas + n * nveg;
        for (j = 0; j < nveg; j++) {
            double v;
            if (!OGR_F_IsFieldSetAndNotNull(f, idx[j])) {
                row[j] = NAN;
                continue;
            }
            v = OGR_F_GetFieldAsDouble(f, idx[j]);
            if (azimuth && !isfinite(v)) {
                rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                             "fid %lld: --azimuth-field '%s' is %s; azimuths are finite degrees "
                             "(leave it NULL for the default)",
                             fid, veg[j], isnan(v) ? "NaN" : "infinite");
                goto fail;
            }
            if (!azimuth && (!isfinite(v) || v < 0)) {
                rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                             "fid %lld: vegetation field '%s' has %s area (%g); areas must be "
                             "finite and >= 0 (leave it NULL for none)",
                             fid, veg[j], isnan(v) ? "a NaN" : isinf(v) ? "an infinite" : "a negative", v);
                goto fail;
            }
            row[j] = v;
        }
        OGR_F_Destroy(f);
        f = NULL;
    }
    if (cap.err[0]) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_IO, "reading the features failed");
        goto fail;
    }
    if (out->n == 0) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "the layer has no features");
        goto fail;
    }
    out->nveg = nveg;
    rc = srs_text(ctx, &cap, &r, OGR_L_GetSpatialRef(lyr), &out->crs);
    if (rc)
        goto fail;
    trs_mfree(idx);
    trs_mfree(layer);
    GDALClose(ds);
    cap_end();
    return TRS_OK;
fail:
    if (f)
        OGR_F_Destroy(f);
    trs_mfree(idx);
    trs_mfree(layer);
    if (ds)
        GDALClose(ds);
    cap_end();
    io_parcels_free(out);
    return rc;
}

int io_vector_read_parcels(trs_ctx *ctx, const char *spec, size_t nveg, const char *const *veg,
                           io_parcels *out)
{
    return read_parcels(ctx, spec, nveg, veg, 0, out);
}

int io_vector_read_parcel_azimuths(trs_ctx *ctx, const char *spec, const char *field,
                                   io_parcels *out)
{
    const char *names[1];
    names[0] = field;
    return read_parcels(ctx, spec, 1, names, 1, out);
}

/* ---- elevation ---------------------------------------------------------------- */

void io_elevation_free(io_elevation *e)
{
    if (!e)
        return;
    trs_mfree(e->xyz);
    trs_mfree(e->z);
    trs_mfree(e->crs);
    trs_mfree(e->path);
    trs_mfree(e->layer);
    memset(e, 0, sizeof *e);
}

/* At least three points not on one line (relative tolerance). */
static int has_three_noncollinear(const double *xyz, size_t n, size_t stride)
{
    size_t i, far = 0;
    double dmax = 0, ux, uy, len;
    if (n < 3)
        return 0;
    for (i = 1; i < n; i++) {
        double dx = xyz[i * stride] - xyz[0], dy = xyz[i * stride + 1] - xyz[1];
        double d = dx * dx + dy * dy;
        if (d > dmax) {
            dmax = d;
            far = i;
        }
    }
    if (dmax <= 0)
        return 0;
    len = sqrt(dmax);
    ux = (xyz[far * stride] - xyz[0]) / len;
    uy = (xyz[far * stride + 1] - xyz[1]) / len;
    for (i = 1; i < n; i++) {
        double dx = xyz[i * stride] - xyz[0], dy = xyz[i * stride + 1] - xyz[1];
        if (fabs(ux * dy - uy * dx) > IO_COLLINEAR_EPS * len)
            return 1;
    }
    return 0;
}

static int add_xyz(trs_ctx *ctx, const src_ref *r, io_elevation *e, size_t *capv, double x,
                   double y, double z)
{
    if (grow((void **)&e->xyz, capv, 3 * (e->n + 1), sizeof *e->xyz))
        return nomem(ctx, r);
    e->xyz[3 * e->n] = x;
    e->xyz[3 * e->n + 1] = y;
    e->xyz[3 * e->n + 2] = z;
    e->n++;
    return TRS_OK;
}

static int check_xyz(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, long long fid, double x,
                     double y, double z)
{
    if (!isfinite(x) || !isfinite(y))
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld has a NaN or infinite x/y", fid);
    if (!isfinite(z))
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld has %s Z", fid,
                       isnan(z) ? "a NaN" : "an infinite");
    return TRS_OK;
}

/* One triangle (ring of 3 distinct corners, closed or not) into 9 doubles. */
static int read_triangle(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, long long fid,
                         OGRGeometryH poly, io_elevation *e, size_t *capv)
{
    OGRGeometryH ring;
    int np, k;
    if (OGR_G_GetGeometryCount(poly) != 1)
        return src_err(ctx, cap, r, TRS_ERR_INPUT,
                       "fid %lld: a TIN triangle must be one ring without holes", fid);
    ring = OGR_G_GetGeometryRef(poly, 0);
    np = OGR_G_GetPointCount(ring);
    if (np == 4 && (OGR_G_GetX(ring, 0) != OGR_G_GetX(ring, 3) ||
                    OGR_G_GetY(ring, 0) != OGR_G_GetY(ring, 3)))
        np = 5; /* four distinct corners */
    if (np != 3 && np != 4)
        return src_err(ctx, cap, r, TRS_ERR_INPUT,
                       "fid %lld is not a triangle (%d ring points); a TIN layer holds triangles",
                       fid, OGR_G_GetPointCount(ring));
    for (k = 0; k < 3; k++) {
        double x = OGR_G_GetX(ring, k), y = OGR_G_GetY(ring, k), z = OGR_G_GetZ(ring, k);
        int rc = check_xyz(ctx, cap, r, fid, x, y, z);
        if (!rc)
            rc = add_xyz(ctx, r, e, capv, x, y, z);
        if (rc)
            return rc;
    }
    return TRS_OK;
}

static int read_dem(trs_ctx *ctx, gdal_cap *cap, src_ref *r, io_elevation *out)
{
    GDALDatasetH ds;
    GDALRasterBandH band;
    size_t w, h;
    int has = 0, rc;
    double nd;
    ds = GDALOpenEx(r->path, GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR, NULL, NULL,
                    NULL);
    if (!ds)
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "cannot open as a vector layer or a raster (DEM)");
    r->what = "elevation DEM";
    if (GDALGetRasterCount(ds) < 1) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "the raster has no band");
    }
    w = (size_t)GDALGetRasterXSize(ds);
    h = (size_t)GDALGetRasterYSize(ds);
    if (w < 2 || h < 2 || w * h > IO_DEM_MAX_CELLS) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_INPUT, "DEM size %zux%zu is out of range (2x2 .. %zu cells)",
                       w, h, IO_DEM_MAX_CELLS);
    }
    if (GDALGetGeoTransform(ds, out->gt) != CE_None) {
        GDALClose(ds);
        cap_clear(cap);
        return src_err(ctx, cap, r, TRS_ERR_INPUT,
                       "the raster has no geotransform (no georeferencing, or a zero pixel size)");
    }
    out->z = trs_mallocarray(w * h, sizeof(float));
    if (!out->z) {
        GDALClose(ds);
        return nomem(ctx, r);
    }
    band = GDALGetRasterBand(ds, 1);
    if (GDALRasterIO(band, GF_Read, 0, 0, (int)w, (int)h, out->z, (int)w, (int)h, GDT_Float32, 0,
                     0) != CE_None) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_IO, "cannot read band 1");
    }
    nd = GDALGetRasterNoDataValue(band, &has);
    out->nodata = has ? nd : NAN;
    out->w = w;
    out->h = h;
    out->kind = IO_ELEV_DEM;
    rc = srs_text(ctx, cap, r, GDALGetSpatialRef(ds), &out->crs);
    GDALClose(ds);
    return rc;
}

int io_vector_read_elevation(trs_ctx *ctx, const char *spec, const char *z_field,
                             io_elevation *out)
{
    gdal_cap cap;
    src_ref r = {"elevation", NULL, NULL};
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    OGRFeatureH f = NULL;
    OGRwkbGeometryType lt;
    int rc, zi = -1, mode = 0; /* mode: IO_ELEV_POINTS / IO_ELEV_TIN, 0 = undecided */
    size_t capv = 0;
    char *path = NULL, *layer = NULL;

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_elevation: out is NULL");
    memset(out, 0, sizeof *out);
    out->nodata = NAN;
    rc = io_vector_split_spec(ctx, spec, &path, &layer);
    if (rc)
        return rc;
    out->path = path;
    r.path = path;
    r.layer = layer;
    rc = check_exists(ctx, &r);
    if (rc)
        goto fail_nocap;
    cap_begin(&cap);
    ds = GDALOpenEx(path, GDAL_OF_VECTOR | GDAL_OF_READONLY, NULL, NULL, NULL);
    if (!ds || GDALDatasetGetLayerCount(ds) == 0) {
        if (ds)
            GDALClose(ds);
        ds = NULL;
        cap_clear(&cap);
        if (layer) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_IO, "cannot open as a vector dataset");
            goto fail;
        }
        rc = read_dem(ctx, &cap, &r, out);
        if (rc)
            goto fail;
        cap_end();
        return TRS_OK;
    }
    rc = pick_layer(ctx, &cap, &r, ds, PURPOSE_ELEVATION, &lyr);
    if (rc)
        goto fail;
    if (!(out->layer = trs_strdup(r.layer))) {
        rc = nomem(ctx, &r);
        goto fail;
    }
    r.layer = out->layer;
    lt = OGR_L_GetGeomType(lyr);
    if (OGR_GT_Flatten(lt) != wkbUnknown) {
        if (is_pointlike(lt))
            mode = IO_ELEV_POINTS;
        else if (is_trianglelike(lt))
            mode = IO_ELEV_TIN;
        else {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "the layer holds %s geometries; elevation needs points with Z (or a "
                         "Z field), a TIN layer of triangles, or a DEM raster",
                         lt == wkbNone ? "no" : OGRGeometryTypeToName(lt));
            goto fail;
        }
    }
    if (mode == IO_ELEV_TIN && !OGR_GT_HasZ(lt)) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                     "the layer holds 2D %s geometries; elevation needs points with Z (or a Z "
                     "field), a TIN layer of triangles with Z, or a DEM raster",
                     OGRGeometryTypeToName(lt));
        goto fail;
    }
    if (z_field) {
        OGRFeatureDefnH defn = OGR_L_GetLayerDefn(lyr);
        char fields[512];
        zi = OGR_FD_GetFieldIndex(defn, z_field);
        if (zi < 0 || !field_is_numeric(OGR_Fld_GetType(OGR_FD_GetFieldDefn(defn, zi)))) {
            field_list(defn, 1, fields, sizeof fields);
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "%s Z field '%s' (numeric fields: %s)",
                         zi < 0 ? "no" : "non-numeric", z_field, fields);
            goto fail;
        }
        if (mode == IO_ELEV_TIN) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "--z-field applies to point layers; a TIN layer needs triangles with Z");
            goto fail;
        }
    } else if (mode == IO_ELEV_POINTS && !OGR_GT_HasZ(lt)) {
        char fields[512];
        field_list(OGR_L_GetLayerDefn(lyr), 1, fields, sizeof fields);
        rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                     "the points have no Z; name the field holding the elevation with --z-field "
                     "(numeric fields: %s)",
                     fields);
        goto fail;
    }
    OGR_L_ResetReading(lyr);
    cap_clear(&cap);
    while ((f = OGR_L_GetNextFeature(lyr)) != NULL) {
        OGRGeometryH g = OGR_F_GetGeometryRef(f);
        long long fid = (long long)OGR_F_GetFID(f);
        OGRwkbGeometryType t;
        int fmode;
        if (!g || OGR_G_IsEmpty(g)) {
            /* OGR reads a point with a NaN x or y as an empty point (the
             * GeoPackage encoding of POINT EMPTY is NaN coordinates) */
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         !g ? "fid %lld has no geometry"
                            : "fid %lld has an empty geometry or a NaN coordinate (read as empty)",
                         fid);
            goto fail;
        }
        t = OGR_G_GetGeometryType(g);
        fmode = is_pointlike(t) ? IO_ELEV_POINTS : is_trianglelike(t) ? IO_ELEV_TIN : 0;
        if (!fmode || (mode && fmode != mode)) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "fid %lld is a %s; expected %s", fid,
                         OGRGeometryTypeToName(t),
                         mode == IO_ELEV_TIN ? "triangles" : "points (or a TIN of triangles)");
            goto fail;
        }
        mode = fmode;
        if (!OGR_G_Is3D(g) && zi < 0) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "fid %lld has no Z (give --z-field NAME for points)", fid);
            goto fail;
        }
        if (mode == IO_ELEV_POINTS) {
            double zf = 0;
            int k, np = OGR_GT_Flatten(t) == wkbMultiPoint ? OGR_G_GetGeometryCount(g) : 1;
            if (zi >= 0) {
                if (!OGR_F_IsFieldSetAndNotNull(f, zi)) {
                    rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "fid %lld: Z field '%s' is NULL",
                                 fid, z_field);
                    goto fail;
                }
                zf = OGR_F_GetFieldAsDouble(f, zi);
            }
            for (k = 0; k < np; k++) {
                OGRGeometryH p = OGR_GT_Flatten(t) == wkbMultiPoint ? OGR_G_GetGeometryRef(g, k) : g;
                double x = OGR_G_GetX(p, 0), y = OGR_G_GetY(p, 0);
                double z = zi >= 0 ? zf : OGR_G_GetZ(p, 0);
                if (OGR_G_IsEmpty(p))
                    continue;
                rc = check_xyz(ctx, &cap, &r, fid, x, y, z);
                if (!rc)
                    rc = add_xyz(ctx, &r, out, &capv, x, y, z);
                if (rc)
                    goto fail;
            }
        } else {
            OGRwkbGeometryType ft = OGR_GT_Flatten(t);
            if (ft == wkbPolygon || ft == wkbTriangle) {
                rc = read_triangle(ctx, &cap, &r, fid, g, out, &capv);
            } else {
                int k, ng = OGR_G_GetGeometryCount(g);
                rc = TRS_OK;
                for (k = 0; k < ng && !rc; k++)
                    rc = read_triangle(ctx, &cap, &r, fid, OGR_G_GetGeometryRef(g, k), out, &capv);
            }
            if (rc)
                goto fail;
        }
        OGR_F_Destroy(f);
        f = NULL;
    }
    if (cap.err[0]) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_IO, "reading the features failed");
        goto fail;
    }
    if (!has_three_noncollinear(out->xyz, out->n, 3)) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                     "fewer than three non-collinear points (%zu point%s); a terrain needs at "
                     "least three points not on one line",
                     out->n, out->n == 1 ? "" : "s");
        goto fail;
    }
    out->kind = mode;
    if (mode == IO_ELEV_TIN)
        out->n /= 3; /* triangles */
    rc = srs_text(ctx, &cap, &r, OGR_L_GetSpatialRef(lyr), &out->crs);
    if (rc)
        goto fail;
    trs_mfree(layer);
    GDALClose(ds);
    cap_end();
    return TRS_OK;
fail:
    if (f)
        OGR_F_Destroy(f);
    if (ds)
        GDALClose(ds);
    cap_end();
fail_nocap:
    trs_mfree(layer);
    io_elevation_free(out);
    return rc;
}

/* ---- texture table --------------------------------------------------------------- */

void io_textures_free(io_textures *t)
{
    size_t i;
    if (!t)
        return;
    for (i = 0; i < t->n; i++) {
        if (t->veg)
            trs_mfree(t->veg[i]);
        if (t->paths)
            trs_mfree(t->paths[i]);
    }
    trs_mfree(t->ids);
    trs_mfree(t->veg);
    trs_mfree(t->paths);
    trs_mfree(t->path);
    trs_mfree(t->layer);
    memset(t, 0, sizeof *t);
}

int io_vector_read_textures(trs_ctx *ctx, const char *spec, const char *id_col,
                            const char *veg_col, const char *path_col, io_textures *out)
{
    gdal_cap cap;
    src_ref r = {"textures", NULL, NULL};
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    OGRFeatureDefnH defn;
    OGRFeatureH f = NULL;
    int rc, nf = 0, c;
    size_t ncells = 0, cap_cells = 0, nrows = 0, i;
    char *path = NULL, *layer = NULL, *dir = NULL, *where = NULL;
    char **names = NULL, **cells = NULL;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_textures: out is NULL");
    memset(out, 0, sizeof *out);
    rc = io_vector_split_spec(ctx, spec, &path, &layer);
    if (rc)
        return rc;
    out->path = path;
    r.path = path;
    r.layer = layer;
    rc = check_exists(ctx, &r);
    if (rc) {
        trs_mfree(layer);
        io_textures_free(out);
        return rc;
    }
    rc = textable_abs_dir_of(path, &dir);
    if (rc) {
        trs_mfree(layer);
        if (rc == TRS_ERR_NOMEM)
            nomem(ctx, &r);
        else
            trs_err(ctx, rc, "textures '%s': cannot resolve its folder: %s", path, strerror(errno));
        io_textures_free(out);
        return rc;
    }
    cap_begin(&cap);
    ds = open_vector(ctx, &cap, &r, 0, &rc);
    if (!ds)
        goto fail;
    rc = pick_layer(ctx, &cap, &r, ds, PURPOSE_TABLE, &lyr);
    if (rc)
        goto fail;
    if (!(out->layer = trs_strdup(r.layer))) {
        rc = nomem(ctx, &r);
        goto fail;
    }
    r.layer = out->layer;
    /* the table as cells of text; the rule is textable.c's */
    defn = OGR_L_GetLayerDefn(lyr);
    nf = OGR_FD_GetFieldCount(defn);
    if (nf > 0 && !(names = trs_calloc((size_t)nf, sizeof *names))) {
        rc = nomem(ctx, &r);
        goto fail;
    }
    for (c = 0; c < nf; c++)
        if (!(names[c] = trs_strdup(OGR_Fld_GetNameRef(OGR_FD_GetFieldDefn(defn, c))))) {
            rc = nomem(ctx, &r);
            goto fail;
        }
    OGR_L_ResetReading(lyr);
    cap_clear(&cap);
    while ((f = OGR_L_GetNextFeature(lyr)) != NULL) {
        if (grow((void **)&cells, &cap_cells, ncells + (size_t)nf + 1, sizeof *cells)) {
            rc = nomem(ctx, &r);
            goto fail;
        }
        for (c = 0; c < nf; c++) {
            const char *v = OGR_F_IsFieldSetAndNotNull(f, c) ? OGR_F_GetFieldAsString(f, c) : NULL;
            cells[ncells] = v ? trs_strdup(v) : NULL;
            if (v && !cells[ncells]) {
                rc = nomem(ctx, &r);
                goto fail;
            }
            ncells++;
        }
        nrows++;
        OGR_F_Destroy(f);
        f = NULL;
    }
    if (cap.err[0]) {
        rc = src_err(ctx, &cap, &r, TRS_ERR_IO, "reading the rows failed");
        goto fail;
    }
    {
        size_t wl = strlen(path) + strlen(r.layer) + 32;
        if (!(where = trs_malloc(wl))) {
            rc = nomem(ctx, &r);
            goto fail;
        }
        snprintf(where, wl, "textures '%s' layer '%s'", path, r.layer);
    }
    rc = textable_from_cells(ctx, where, (size_t)nf, (const char *const *)names, nrows,
                             (const char *const *)cells, dir, id_col, veg_col, path_col, out);
    if (rc)
        goto fail;
    for (i = 0; i < ncells; i++)
        trs_mfree(cells[i]);
    for (c = 0; c < nf; c++)
        trs_mfree(names[c]);
    trs_mfree(cells);
    trs_mfree(names);
    trs_mfree(where);
    trs_mfree(dir);
    trs_mfree(layer);
    GDALClose(ds);
    cap_end();
    return TRS_OK;
fail:
    if (f)
        OGR_F_Destroy(f);
    for (i = 0; i < ncells; i++)
        trs_mfree(cells[i]);
    for (c = 0; names && c < nf; c++)
        trs_mfree(names[c]);
    trs_mfree(cells);
    trs_mfree(names);
    trs_mfree(where);
    trs_mfree(dir);
    trs_mfree(layer);
    if (ds)
        GDALClose(ds);
    cap_end();
    io_textures_free(out);
    return rc;
}

/* ---- write-back -------------------------------------------------------------------- */

/* TERRASCENE_TEST_FAIL_WRITE_AFTER=N, or -1 when unset. */
static long fail_write_after(void)
{
    const char *s = getenv(IO_FAIL_WRITE_ENV);
    char *end;
    long v;
    if (!s || !*s)
        return -1;
    v = strtol(s, &end, 10);
    return (*end || v < 0) ? -1 : v;
}

typedef struct write_job {
    const char *name;  /* field name to write (possibly shortened) */
    int type;
    size_t n;
    const int64_t *fid;
    const char *const *str;
    const double *num;
    int width;         /* String width for a new field (0 = unlimited) */
} write_job;

/* Create the field if missing and write every feature; no commit/rollback. */
static int write_features(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, OGRLayerH lyr,
                          const write_job *job)
{
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(lyr);
    int fi = OGR_FD_GetFieldIndex(defn, job->name);
    long hook = fail_write_after();
    size_t i;
    if (fi < 0) {
        OGRFieldDefnH fd = OGR_Fld_Create(job->name, job->type == IO_FIELD_STRING ? OFTString : OFTReal);
        OGRErr e;
        if (!fd)
            return nomem(ctx, r);
        if (job->width > 0)
            OGR_Fld_SetWidth(fd, job->width);
        e = OGR_L_CreateField(lyr, fd, FALSE);
        OGR_Fld_Destroy(fd);
        if (e != OGRERR_NONE)
            return src_err(ctx, cap, r, TRS_ERR_IO, "cannot create field '%s'", job->name);
        defn = OGR_L_GetLayerDefn(lyr);
        fi = OGR_FD_GetFieldIndex(defn, job->name);
        if (fi < 0)
            return src_err(ctx, cap, r, TRS_ERR_IO, "field '%s' was not created", job->name);
    }
    for (i = 0; i < job->n; i++) {
        OGRFeatureH f;
        OGRErr e;
        if (hook >= 0 && (long)i == hook)
            return src_err(ctx, NULL, r, TRS_ERR_IO,
                           "injected write failure after %ld features (%s)", hook,
                           IO_FAIL_WRITE_ENV);
        f = OGR_L_GetFeature(lyr, (GIntBig)job->fid[i]);
        if (!f)
            return src_err(ctx, cap, r, TRS_ERR_INPUT, "fid %lld not found while writing",
                           (long long)job->fid[i]);
        if (job->type == IO_FIELD_STRING)
            OGR_F_SetFieldString(f, fi, job->str[i]);
        else if (isfinite(job->num[i]))
            OGR_F_SetFieldDouble(f, fi, job->num[i]);
        else
            OGR_F_SetFieldNull(f, fi);
        e = OGR_L_SetFeature(lyr, f);
        OGR_F_Destroy(f);
        if (e != OGRERR_NONE)
            return src_err(ctx, cap, r, TRS_ERR_IO, "cannot write fid %lld",
                           (long long)job->fid[i]);
    }
    if (cap->err[0])
        return src_err(ctx, cap, r, TRS_ERR_IO, "writing failed");
    return TRS_OK;
}

/* Close a dataset after a failed, rolled-back write without letting the
 * driver write anything more: GDAL's GeoPackage driver updates
 * gpkg_contents.last_change on close even after a rollback (and on a full
 * disk that small write may succeed), so the connection is made read-only
 * first (SQLite's query_only) and the file stays byte-identical. */
static void close_after_failure(GDALDatasetH ds, gdal_cap *cap, int rollback)
{
    char saved[sizeof cap->err];
    OGRLayerH rs;
    memcpy(saved, cap->err, sizeof saved);
    rs = GDALDatasetExecuteSQL(ds, "PRAGMA query_only = 1", NULL, NULL);
    if (rs)
        GDALDatasetReleaseResultSet(ds, rs);
    if (rollback)
        GDALDatasetRollbackTransaction(ds);
    GDALClose(ds);
    memcpy(cap->err, saved, sizeof saved);
}

/* Free space a transactional write-back of a file dataset needs before it
 * starts: its rollback journal can hold every page of the file, plus the
 * growth of the new values (twice: table and journal), plus a margin.
 * Checked first because GDAL's GeoPackage driver, once SQLite reports a
 * full disk mid-transaction, may commit a gpkg_contents.last_change update
 * on its own; with this much room SQLite never gets there. */
static int check_room(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, const write_job *job)
{
    struct stat st;
    struct statvfs vs;
    unsigned long long need, have, grow = 0;
    size_t i;
    char *dir;
    const char *sl;
    if (stat(r->path, &st) != 0 || !S_ISREG(st.st_mode))
        return TRS_OK; /* not a file (a database server): nothing to check */
    for (i = 0; i < job->n; i++)
        grow += IO_ROOM_PER_ROW + (job->type == IO_FIELD_STRING ? strlen(job->str[i]) : 8);
    need = (unsigned long long)st.st_size + 2 * grow + IO_ROOM_MARGIN;
    sl = strrchr(r->path, '/');
    dir = sl ? dup_n(r->path, sl == r->path ? 1 : (size_t)(sl - r->path)) : trs_strdup(".");
    if (!dir)
        return nomem(ctx, r);
    if (statvfs(dir, &vs) != 0) {
        trs_mfree(dir);
        return TRS_OK;
    }
    trs_mfree(dir);
    have = (unsigned long long)vs.f_bavail * vs.f_frsize;
    if (have < need)
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "not enough free space to write safely: %llu KiB free, %llu KiB needed "
                       "(the file, its journal and the new values); nothing was written",
                       have / 1024, (need + 1023) / 1024);
    return TRS_OK;
}

static int write_transaction(trs_ctx *ctx, gdal_cap *cap, src_ref *r, const write_job *job)
{
    int rc = check_room(ctx, cap, r, job);
    GDALDatasetH ds;
    OGRLayerH lyr;
    if (rc)
        return rc;
    ds = open_vector(ctx, cap, r, 1, &rc);
    if (!ds)
        return rc;
    lyr = GDALDatasetGetLayerByName(ds, r->layer);
    if (!lyr) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_IO, "layer vanished on reopening");
    }
    if (GDALDatasetStartTransaction(ds, FALSE) != OGRERR_NONE) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot start a transaction");
        close_after_failure(ds, cap, 0);
        return rc;
    }
    rc = write_features(ctx, cap, r, lyr, job);
    if (rc) {
        close_after_failure(ds, cap, 1);
        cap_clear(cap);
        return rc;
    }
    if (GDALDatasetCommitTransaction(ds) != OGRERR_NONE) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "commit failed; nothing was written");
        close_after_failure(ds, cap, 1);
        cap_clear(cap);
        return rc;
    }
    GDALClose(ds);
    if (cap->err[0])
        return src_err(ctx, cap, r, TRS_ERR_IO, "closing after the commit failed");
    return TRS_OK;
}

static const char *base_name(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

static char *path_join(const char *dir, const char *name)
{
    size_t a = strlen(dir), b = strlen(name);
    char *s = trs_malloc(a + b + 2);
    if (s) {
        memcpy(s, dir, a);
        s[a] = '/';
        memcpy(s + a + 1, name, b + 1);
    }
    return s;
}

/* ---- copy-and-rename helpers ---------------------------------------------- */

/** Name of the journal of a multi-file replacement, beside the dataset:
 *  ".terrascene-journal-<pid>-<main file name>"; one line per rename
 *  "<temporary file>\t<target>", written and fsync'd before the first
 *  rename, removed after the last.  A journal left by a killed or failed
 *  run is rolled forward (every temporary file it lists was verified before
 *  the journal was written) by io_vector_recover_dir on the next write. */
#define IO_JOURNAL_PREFIX ".terrascene-journal-"

/* Roll forward every journal in @p dir; returns the number of journals
 * completed, -1 when one could not be (left in place). */
static int recover_journals(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int done = 0;
    if (!d)
        return 0;
    while ((e = readdir(d)) != NULL) {
        char *jp, line[2 * PATH_MAX + 2];
        FILE *jf;
        int ok = 1;
        if (strncmp(e->d_name, IO_JOURNAL_PREFIX, sizeof IO_JOURNAL_PREFIX - 1))
            continue;
        {   /* ".terrascene-journal-<pid>-<name>": a live writer's is its own */
            const char *q = e->d_name + sizeof IO_JOURNAL_PREFIX - 1;
            char *end;
            long pid = strtol(q, &end, 10);
            if (end != q && *end == '-' && pid > 0 && pid != (long)getpid() &&
                (kill((pid_t)pid, 0) == 0 || errno == EPERM))
                continue;
        }
        jp = path_join(dir, e->d_name);
        if (!jp)
            break;
        jf = fopen(jp, "r");
        if (!jf) {
            trs_mfree(jp);
            continue;
        }
        while (fgets(line, sizeof line, jf)) {
            char *tab = strchr(line, '\t'), *nl = strchr(line, '\n');
            struct stat st;
            if (!tab || !nl) {
                ok = 0; /* a journal cut short was never complete: no rename was made */
                break;
            }
            *tab = '\0';
            *nl = '\0';
            if (lstat(line, &st) == 0 && rename(line, tab + 1) != 0)
                ok = -1;
        }
        fclose(jf);
        if (ok >= 0) {
            io_out_fsync_dir(dir);
            unlink(jp);
            io_out_fsync_dir(dir);
            done++;
        } else {
            done = -1;
        }
        trs_mfree(jp);
    }
    closedir(d);
    return done;
}

/* 1 when every byte of the records of a .dbf is ASCII (so the file reads
 * the same in any ASCII-compatible encoding, UTF-8 included). */
static int dbf_is_ascii(const char *path)
{
    unsigned char hdr[32], buf[16384];
    FILE *f = fopen(path, "rb");
    size_t hl, k, i;
    int ok = 1;
    if (!f)
        return 0;
    if (fread(hdr, 1, sizeof hdr, f) != sizeof hdr) {
        fclose(f);
        return 0;
    }
    hl = (size_t)hdr[8] | ((size_t)hdr[9] << 8);
    if (fseek(f, (long)hl, SEEK_SET) != 0) {
        fclose(f);
        return 0;
    }
    while (ok && (k = fread(buf, 1, sizeof buf, f)) > 0)
        for (i = 0; i < k; i++)
            if (buf[i] >= 0x80) {
                ok = 0;
                break;
            }
    fclose(f);
    return ok;
}

static int is_ascii(const char *s)
{
    for (; *s; s++)
        if ((unsigned char)*s >= 0x80)
            return 0;
    return 1;
}

/* Re-open the written copy and check it: the same feature count as the
 * original and, for every fid written, the value that was meant. */
static int verify_copy(trs_ctx *ctx, gdal_cap *cap, const src_ref *r, const char *tmp_main,
                       const char *driver, const write_job *job, GIntBig count0)
{
    const char *drivers[2] = {driver, NULL};
    GDALDatasetH ds;
    OGRLayerH lyr;
    int fi, rc = TRS_OK;
    size_t i;
    GIntBig n;
    double prec_tol;
    cap_clear(cap);
    ds = GDALOpenEx(tmp_main, GDAL_OF_VECTOR | GDAL_OF_READONLY, drivers, NULL, NULL);
    if (!ds)
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "the written copy cannot be re-opened (disk full?); nothing was written");
    lyr = GDALDatasetGetLayerByName(ds, r->layer);
    n = lyr ? OGR_L_GetFeatureCount(lyr, TRUE) : -1;
    if (n != count0) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "the written copy holds %lld of %lld features (disk full?); nothing was "
                       "written",
                       (long long)n, (long long)count0);
    }
    fi = OGR_FD_GetFieldIndex(OGR_L_GetLayerDefn(lyr), job->name);
    if (fi < 0) {
        GDALClose(ds);
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "the written copy has no field '%s'; nothing was written", job->name);
    }
    {
        int prec = OGR_Fld_GetPrecision(OGR_FD_GetFieldDefn(OGR_L_GetLayerDefn(lyr), fi));
        /* a stored decimal rounds to the field's precision */
        prec_tol = prec > 0 ? 0.5 * pow(10.0, -prec) * (1 + 1e-9) : 0.0;
    }
    for (i = 0; i < job->n && !rc; i++) {
        OGRFeatureH f = OGR_L_GetFeature(lyr, (GIntBig)job->fid[i]);
        if (!f) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO,
                         "fid %lld is missing from the written copy; nothing was written",
                         (long long)job->fid[i]);
            break;
        }
        if (job->type == IO_FIELD_STRING) {
            const char *got = OGR_F_IsFieldSetAndNotNull(f, fi) ? OGR_F_GetFieldAsString(f, fi) : "";
            if (strcmp(got, job->str[i]))
                rc = src_err(ctx, NULL, r, TRS_ERR_INPUT,
                             "fid %lld: field '%s' reads back as '%s' instead of '%s' (the "
                             "format's encoding cannot store the value); nothing was written",
                             (long long)job->fid[i], job->name, got, job->str[i]);
        } else {
            double want = job->num[i];
            int set = OGR_F_IsFieldSetAndNotNull(f, fi);
            double got = set ? OGR_F_GetFieldAsDouble(f, fi) : NAN;
            if (isfinite(want) != set ||
                (set && !(fabs(got - want) <= fmax(prec_tol, IO_VERIFY_REL * fmax(1.0, fabs(want))))))
                rc = src_err(ctx, NULL, r, TRS_ERR_IO,
                             "fid %lld: field '%s' reads back as %.17g instead of %.17g; nothing "
                             "was written",
                             (long long)job->fid[i], job->name, got, want);
        }
        OGR_F_Destroy(f);
    }
    GDALClose(ds);
    return rc;
}

/* Copy a regular file, fsync'd; mode and owner kept. */
static int copy_file(const char *from, const char *to)
{
    char buf[65536];
    struct stat st;
    int in, out, ok = 1, e = 0;
    ssize_t k;
    in = open(from, O_RDONLY);
    if (in < 0)
        return -1;
    if (fstat(in, &st) != 0 || !S_ISREG(st.st_mode)) {
        close(in);
        errno = EINVAL;
        return -1;
    }
    out = open(to, O_WRONLY | O_CREAT | O_EXCL, st.st_mode & 07777);
    if (out < 0) {
        e = errno;
        close(in);
        errno = e;
        return -1;
    }
    while (ok && (k = read(in, buf, sizeof buf)) != 0) {
        ssize_t off = 0;
        if (k < 0) {
            if (errno == EINTR)
                continue;
            ok = 0;
            break;
        }
        while (off < k) {
            ssize_t w = write(out, buf + off, (size_t)(k - off));
            if (w < 0) {
                if (errno == EINTR)
                    continue;
                ok = 0;
                break;
            }
            off += w;
        }
    }
    if (ok && fsync(out) != 0)
        ok = 0;
    if (ok && fchmod(out, st.st_mode & 07777) != 0)
        ok = 0;
    if (ok && (st.st_uid != geteuid() || st.st_gid != getegid()) && fchown(out, st.st_uid, st.st_gid) != 0)
        ok = 0;
    if (!ok)
        e = errno;
    close(in);
    if (close(out) != 0 && ok) {
        ok = 0;
        e = errno;
    }
    if (!ok)
        errno = e;
    return ok ? 0 : -1;
}

/* Remove the files of a temporary folder and the folder. */
static void remove_tmpdir(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    if (d) {
        while ((e = readdir(d)) != NULL) {
            char *p;
            if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
                continue;
            p = path_join(dir, e->d_name);
            if (p) {
                unlink(p);
                trs_mfree(p);
            }
        }
        closedir(d);
    }
    rmdir(dir);
}

/* 1 when two files have the same bytes (0 also when either is unreadable). */
static int files_equal(const char *a, const char *b)
{
    char ba[16384], bb[16384];
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int eq = fa && fb;
    while (eq) {
        size_t na = fread(ba, 1, sizeof ba, fa), nb = fread(bb, 1, sizeof bb, fb);
        if (na != nb || memcmp(ba, bb, na))
            eq = 0;
        else if (na == 0)
            break;
    }
    if (fa)
        fclose(fa);
    if (fb)
        fclose(fb);
    return eq;
}

static int fsync_path(const char *p)
{
    int fd = open(p, O_RDONLY), rc;
    if (fd < 0)
        return -1;
    rc = fsync(fd);
    close(fd);
    return rc;
}

/* One file to replace: the written copy and the file it replaces. */
typedef struct repl {
    char *from, *to;
    int is_new; /* GDAL added it (e.g. a .cpg) */
} repl;

static int write_copy_rename(trs_ctx *ctx, gdal_cap *cap, src_ref *r, const write_job *job,
                             char **files, const char *driver, GIntBig count0, int *partial)
{
    char *dir = NULL, *tmpl = NULL, *tmp_main = NULL, *main_real = NULL, *jpath = NULL;
    char **real = NULL;
    const char *drivers[2] = {driver, NULL};
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    int rc = TRS_OK, i, made = 0, nfiles = 0, need_cpg = 0;
    size_t nrep = 0, k, done_k = 0;
    repl *rep = NULL;
    DIR *d = NULL;
    struct dirent *e;
    dev_t dev = 0;

    *partial = 0;
    if (!files || !files[0])
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "the %s format has neither transactions nor files to copy: cannot write "
                       "all-or-nothing",
                       driver);
    for (nfiles = 0; files[nfiles]; nfiles++)
        ;
    real = trs_calloc((size_t)nfiles + 1, sizeof *real);
    if (!real)
        return nomem(ctx, r);
    /* every file of the dataset: followed through symlinks, a plain file
     * with one link, all in one folder (where the copy is made) */
    for (i = 0; i < nfiles; i++) {
        struct stat st;
        const char *fs;
        char *fdir;
        real[i] = io_out_resolve(files[i]);
        if (!real[i]) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot follow '%s': %s; nothing was written",
                         files[i], strerror(errno));
            goto done;
        }
        if (stat(real[i], &st) != 0 || !S_ISREG(st.st_mode)) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO,
                         "cannot write all-or-nothing: dataset file '%s' is not a plain file; "
                         "nothing was written",
                         files[i]);
            goto done;
        }
        if (st.st_nlink > 1) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO,
                         "dataset file '%s' has %lu hard links, which a copy-and-rename write "
                         "would break: nothing was written (remove the other links, or convert "
                         "the layer to GeoPackage)",
                         files[i], (unsigned long)st.st_nlink);
            goto done;
        }
        fs = strrchr(real[i], '/');
        fdir = fs ? dup_n(real[i], fs == real[i] ? 1 : (size_t)(fs - real[i])) : trs_strdup(".");
        if (!fdir) {
            rc = nomem(ctx, r);
            goto done;
        }
        if (!dir) {
            dir = fdir;
            dev = st.st_dev;
        } else {
            int same = !strcmp(dir, fdir) && st.st_dev == dev;
            trs_mfree(fdir);
            if (!same) {
                rc = src_err(ctx, cap, r, TRS_ERR_IO,
                             "cannot write all-or-nothing: the dataset's files (symbolic links "
                             "followed) are in different folders ('%s' is not beside the "
                             "others); nothing was written",
                             files[i]);
                goto done;
            }
        }
    }
    main_real = io_out_resolve(r->path);
    if (!main_real) {
        rc = nomem(ctx, r);
        goto done;
    }
    /* a journal left by a killed run completes first; then stale folders go */
    if (recover_journals(dir) < 0) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO,
                     "an earlier interrupted write-back in '%s' cannot be completed (see its "
                     "%s* file); nothing was written",
                     dir, IO_JOURNAL_PREFIX);
        goto done;
    }
    io_out_clean_stale(dir);
    {
        char nm[64];
        snprintf(nm, sizeof nm, ".terrascene-write-%ld-XXXXXX", (long)getpid());
        tmpl = path_join(dir, nm);
    }
    if (!tmpl) {
        rc = nomem(ctx, r);
        goto done;
    }
    if (!mkdtemp(tmpl)) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO,
                     "cannot create a temporary folder in '%s': %s; nothing was written", dir,
                     strerror(errno));
        goto done;
    }
    made = 1;
    for (i = 0; i < nfiles; i++) {
        char *to = path_join(tmpl, base_name(files[i]));
        if (!to) {
            rc = nomem(ctx, r);
            goto done;
        }
        if (copy_file(real[i], to) != 0) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot copy '%s' to '%s': %s; nothing was written",
                         files[i], to, strerror(errno));
            trs_mfree(to);
            goto done;
        }
        trs_mfree(to);
    }
    tmp_main = path_join(tmpl, base_name(r->path));
    if (!tmp_main) {
        rc = nomem(ctx, r);
        goto done;
    }
    /* Shapefile without a .cpg: GDAL would store non-Latin-1 text as '?'.
     * When the .dbf holds ASCII only, add a .cpg saying UTF-8 (the old
     * values read the same) and write UTF-8. */
    if (!strcmp(driver, "ESRI Shapefile") && job->type == IO_FIELD_STRING) {
        int any = 0, has_cpg = 0;
        size_t j;
        for (j = 0; j < job->n && !any; j++)
            any = !is_ascii(job->str[j]);
        for (i = 0; i < nfiles; i++) {
            size_t L = strlen(files[i]);
            if (L > 4 && !strcasecmp(files[i] + L - 4, ".cpg"))
                has_cpg = 1;
        }
        if (any && !has_cpg) {
            char *dbf = NULL;
            for (i = 0; i < nfiles; i++) {
                size_t L = strlen(files[i]);
                if (L > 4 && !strcasecmp(files[i] + L - 4, ".dbf"))
                    dbf = real[i];
            }
            if (dbf && dbf_is_ascii(dbf))
                need_cpg = 1;
        }
    }
    if (need_cpg) {
        size_t L = strlen(tmp_main);
        char *cpg = trs_malloc(L + 5);
        FILE *cf;
        const char *dot = strrchr(base_name(tmp_main), '.');
        if (!cpg) {
            rc = nomem(ctx, r);
            goto done;
        }
        memcpy(cpg, tmp_main, L + 1);
        if (dot)
            cpg[L - strlen(dot)] = '\0';
        strcat(cpg, ".cpg");
        cf = fopen(cpg, "w");
        if (!cf || fputs("UTF-8\n", cf) < 0 || fflush(cf) != 0 || fsync(fileno(cf)) != 0) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot write '%s': %s; nothing was written", cpg,
                         strerror(errno));
            if (cf)
                fclose(cf);
            trs_mfree(cpg);
            goto done;
        }
        fclose(cf);
        trs_mfree(cpg);
    }
    ds = GDALOpenEx(tmp_main, GDAL_OF_VECTOR | GDAL_OF_UPDATE | GDAL_OF_VERBOSE_ERROR, drivers,
                    NULL, NULL);
    if (!ds) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot open the temporary copy for writing; nothing was written");
        goto done;
    }
    lyr = GDALDatasetGetLayerByName(ds, r->layer);
    if (!lyr) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "layer missing in the temporary copy; nothing was written");
        goto done;
    }
    rc = write_features(ctx, cap, r, lyr, job);
    if (rc)
        goto done;
    GDALClose(ds); /* flushes */
    ds = NULL;
    if (cap->err[0]) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "flushing the temporary copy failed; nothing was written");
        goto done;
    }
    /* every file of the copy on disk, then read back and checked */
    d = opendir(tmpl);
    if (!d) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot list '%s': %s; nothing was written", tmpl,
                     strerror(errno));
        goto done;
    }
    while ((e = readdir(d)) != NULL) {
        char *from;
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        from = path_join(tmpl, e->d_name);
        if (!from) {
            rc = nomem(ctx, r);
            goto done;
        }
        if (fsync_path(from) != 0) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot sync the written copy '%s': %s; nothing was written",
                         from, strerror(errno));
            trs_mfree(from);
            goto done;
        }
        trs_mfree(from);
    }
    closedir(d);
    d = NULL;
    rc = verify_copy(ctx, cap, r, tmp_main, driver, job, count0);
    if (rc)
        goto done;
    /* the replacements: each changed file of the copy (including any GDAL
     * added) over its original; unchanged ones are left alone, so that for
     * a Shapefile field only the .dbf is replaced, in one atomic rename */
    d = opendir(tmpl);
    if (!d) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot list '%s': %s; nothing was written", tmpl,
                     strerror(errno));
        goto done;
    }
    while ((e = readdir(d)) != NULL) {
        char *from, *to = NULL;
        repl *nr;
        int is_new = 1;
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        from = path_join(tmpl, e->d_name);
        for (i = 0; i < nfiles; i++)
            if (!strcmp(base_name(files[i]), e->d_name)) {
                to = trs_strdup(real[i]);
                is_new = 0;
                break;
            }
        if (is_new)
            to = path_join(dir, e->d_name);
        if (!from || !to) {
            trs_mfree(from);
            trs_mfree(to);
            rc = nomem(ctx, r);
            goto done;
        }
        if (files_equal(from, to)) {
            trs_mfree(from);
            trs_mfree(to);
            continue;
        }
        if (!is_new) { /* GDAL may have made the file anew: the original's mode and owner */
            struct stat so, sn;
            if (stat(to, &so) != 0 || stat(from, &sn) != 0 ||
                ((sn.st_uid != so.st_uid || sn.st_gid != so.st_gid) && chown(from, so.st_uid, so.st_gid) != 0) ||
                chmod(from, so.st_mode & 07777) != 0) {
                rc = src_err(ctx, cap, r, TRS_ERR_IO,
                             "cannot give the written copy of '%s' its mode and owner: %s; nothing "
                             "was written",
                             to, strerror(errno));
                trs_mfree(from);
                trs_mfree(to);
                goto done;
            }
        }
        nr = trs_realloc(rep, (nrep + 1) * sizeof *rep);
        if (!nr) {
            trs_mfree(from);
            trs_mfree(to);
            rc = nomem(ctx, r);
            goto done;
        }
        rep = nr;
        rep[nrep].from = from;
        rep[nrep].to = to;
        rep[nrep].is_new = is_new;
        nrep++;
    }
    closedir(d);
    d = NULL;
    /* new files first (a .cpg saying UTF-8 beside an ASCII .dbf changes
     * nothing that is already there), then the changed ones */
    for (k = 1; k < nrep; k++)
        if (rep[k].is_new && !rep[0].is_new) {
            repl t = rep[0];
            rep[0] = rep[k];
            rep[k] = t;
        }
    if (nrep > 1) {
        FILE *jf;
        char nm[PATH_MAX];
        snprintf(nm, sizeof nm, "%s%ld-%s", IO_JOURNAL_PREFIX, (long)getpid(), base_name(main_real));
        jpath = path_join(dir, nm);
        if (!jpath) {
            rc = nomem(ctx, r);
            goto done;
        }
        jf = fopen(jpath, "w");
        for (k = 0; jf && k < nrep; k++)
            fprintf(jf, "%s\t%s\n", rep[k].from, rep[k].to);
        if (!jf || fflush(jf) != 0 || ferror(jf) || fsync(fileno(jf)) != 0 || fclose(jf) != 0 ||
            io_out_fsync_dir(dir) != 0) {
            rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot write the journal '%s': %s; nothing was written",
                         jpath, strerror(errno));
            unlink(jpath);
            trs_mfree(jpath);
            jpath = NULL;
            goto done;
        }
        made = 0; /* the journal now owns the temporary folder */
    }
    for (k = 0; k < nrep; k++) {
        if (rename(rep[k].from, rep[k].to) != 0) {
            int en = errno;
            if (k == 0) {
                rc = src_err(ctx, cap, r, TRS_ERR_IO, "cannot replace '%s' by its written copy: %s; nothing was written",
                             rep[k].to, strerror(en));
                if (jpath) {
                    unlink(jpath);
                    made = 1;
                }
            } else {
                *partial = 1;
                rc = src_err(ctx, cap, r, TRS_ERR_IO,
                             "replacing the dataset's files stopped after %zu of %zu (%s: %s): "
                             "the field is PARTLY written; the journal '%s' completes it on the "
                             "next write-back to this folder",
                             k, nrep, rep[k].to, strerror(en), jpath);
            }
            goto done;
        }
        done_k = k + 1;
    }
    if (io_out_fsync_dir(dir) != 0) {
        rc = src_err(ctx, cap, r, TRS_ERR_IO, "the field was written, but syncing '%s' failed: %s", dir,
                     strerror(errno));
        *partial = 1;
    }
    if (jpath && done_k == nrep) {
        unlink(jpath);
        io_out_fsync_dir(dir);
        made = 1;
    }
done:
    if (d)
        closedir(d);
    if (ds)
        GDALClose(ds);
    if (made)
        remove_tmpdir(tmpl);
    for (k = 0; k < nrep; k++) {
        trs_mfree(rep[k].from);
        trs_mfree(rep[k].to);
    }
    trs_mfree(rep);
    if (real)
        for (i = 0; i < nfiles; i++)
            trs_mfree(real[i]);
    trs_mfree(real);
    trs_mfree(jpath);
    trs_mfree(main_real);
    trs_mfree(tmp_main);
    trs_mfree(tmpl);
    trs_mfree(dir);
    return rc;
}

int io_vector_write_field(trs_ctx *ctx, const char *spec, const char *field, int type, size_t n,
                          const int64_t *fid, const char *const *str, const double *num,
                          char *used_name, size_t used_size, int *method)
{
    gdal_cap cap;
    src_ref r = {"parcels", NULL, NULL};
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    OGRFeatureDefnH defn;
    char *path = NULL, *layer = NULL, *lname = NULL, *driver = NULL, **files = NULL;
    char name[64];
    int rc, fi, transactional, partial = 0;
    size_t i, maxlen = 0;
    write_job job;
    GIntBig count0;

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (method)
        *method = 0;
    if (used_name && used_size)
        used_name[0] = '\0';
    if (!field || !*field || strlen(field) >= sizeof name || n == 0 || !fid ||
        (type == IO_FIELD_STRING && !str) || (type == IO_FIELD_REAL && !num) ||
        (type != IO_FIELD_STRING && type != IO_FIELD_REAL))
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_write_field: bad arguments");
    if (type == IO_FIELD_STRING)
        for (i = 0; i < n; i++)
            if (!str[i])
                return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_write_field: string %zu is NULL", i);
    rc = io_vector_split_spec(ctx, spec, &path, &layer);
    if (rc)
        return rc;
    r.path = path;
    r.layer = layer;
    rc = check_exists(ctx, &r);
    if (rc) {
        trs_mfree(path);
        trs_mfree(layer);
        return rc;
    }
    cap_begin(&cap);
    /* 1. checks on a read-only open: nothing on disk changes if they fail */
    ds = open_vector(ctx, &cap, &r, 0, &rc);
    if (!ds)
        goto done;
    rc = pick_layer(ctx, &cap, &r, ds, PURPOSE_POLYGONS, &lyr);
    if (rc)
        goto done;
    lname = trs_strdup(r.layer);
    driver = trs_strdup(GDALGetDriverShortName(GDALGetDatasetDriver(ds)));
    if (!lname || !driver) {
        rc = nomem(ctx, &r);
        goto done;
    }
    r.layer = lname;
    if (!strcmp(driver, "ESRI Shapefile"))
        maxlen = IO_DBF_NAME_MAX;
    snprintf(name, sizeof name, "%s", field);
    if (maxlen && strlen(name) > maxlen) {
        name[maxlen] = '\0';
        trs_warn(ctx,
                 "%s '%s': the %s format limits field names to %zu characters: writing field "
                 "'%s' for '%s'",
                 r.what, path, driver, maxlen, name, field);
    }
    defn = OGR_L_GetLayerDefn(lyr);
    fi = OGR_FD_GetFieldIndex(defn, name);
    job.width = 0;
    if (fi >= 0) {
        OGRFieldDefnH fd = OGR_FD_GetFieldDefn(defn, fi);
        OGRFieldType t = OGR_Fld_GetType(fd);
        if ((type == IO_FIELD_STRING && t != OFTString) || (type == IO_FIELD_REAL && t != OFTReal)) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "field '%s' exists as %s; it must be %s to be written", name,
                         OGR_GetFieldTypeName(t), type == IO_FIELD_STRING ? "String" : "Real");
            goto done;
        }
        if (type == IO_FIELD_STRING && OGR_Fld_GetWidth(fd) > 0)
            for (i = 0; i < n; i++)
                if (strlen(str[i]) > (size_t)OGR_Fld_GetWidth(fd)) {
                    rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                                 "fid %lld: the value (%zu characters) does not fit field '%s' "
                                 "(width %d)",
                                 (long long)fid[i], strlen(str[i]), name, OGR_Fld_GetWidth(fd));
                    goto done;
                }
    } else if (type == IO_FIELD_STRING && maxlen) {
        size_t w = 1;
        for (i = 0; i < n; i++)
            w = TRS_MAX(w, strlen(str[i]));
        if (w > IO_DBF_STRING_MAX) {
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT,
                         "a value of %zu characters does not fit a %s string field (%d at most)",
                         w, driver, IO_DBF_STRING_MAX);
            goto done;
        }
        job.width = (int)w;
    }
    for (i = 0; i < n; i++) {
        OGRFeatureH f = OGR_L_GetFeature(lyr, (GIntBig)fid[i]);
        if (!f) {
            cap_clear(&cap);
            rc = src_err(ctx, &cap, &r, TRS_ERR_INPUT, "no feature with fid %lld",
                         (long long)fid[i]);
            goto done;
        }
        OGR_F_Destroy(f);
    }
    count0 = OGR_L_GetFeatureCount(lyr, TRUE);
    transactional = GDALDatasetTestCapability(ds, ODsCTransactions);
    if (!transactional) {
        char **fl = GDALGetFileList(ds);
        int k, cnt = CSLCount(fl);
        files = trs_calloc((size_t)cnt + 1, sizeof *files);
        if (!files) {
            CSLDestroy(fl);
            rc = nomem(ctx, &r);
            goto done;
        }
        for (k = 0; k < cnt; k++)
            if (!(files[k] = trs_strdup(fl[k]))) {
                CSLDestroy(fl);
                rc = nomem(ctx, &r);
                goto done;
            }
        CSLDestroy(fl);
    }
    GDALClose(ds);
    ds = NULL;
    cap_clear(&cap);

    /* 2. write */
    job.name = name;
    job.type = type;
    job.n = n;
    job.fid = fid;
    job.str = str;
    job.num = num;
    if (transactional) {
        rc = write_transaction(ctx, &cap, &r, &job);
        if (!rc && method)
            *method = IO_WRITE_TRANSACTION;
    } else {
        rc = write_copy_rename(ctx, &cap, &r, &job, files, driver, count0, &partial);
        if (method && (!rc || partial))
            *method = partial ? IO_WRITE_PARTIAL : IO_WRITE_COPY_RENAME;
    }
    if (!rc && used_name && used_size)
        snprintf(used_name, used_size, "%s", name);
done:
    if (ds)
        GDALClose(ds);
    cap_end();
    if (files)
        for (i = 0; files[i]; i++)
            trs_mfree(files[i]);
    trs_mfree(files);
    trs_mfree(driver);
    trs_mfree(lname);
    trs_mfree(layer);
    trs_mfree(path);
    return rc;
}
