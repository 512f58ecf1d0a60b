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
 *
 * Every reader and the write-back reach their source through one helper,
 * ogr_src: src_locate (PATH[:LAYER], must exist), src_open (capture GDAL's
 * errors, open, pick the layer), src_close (on every path); each then
 * reads in phases (layer type, fields, features, CRS) of its own.
 */
#include "io_vector.h"
#include "io_out.h"
#include "textable.h"

/* GDAL's headers use enumerators beyond int (wkbPoint25D...): not -Wpedantic clean. */
#include "gdal_lazy.h" /* GDAL's and PROJ's headers; their functions through the table loaded on first use */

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

/* ---- one OGR source: PATH[:LAYER] located, opened, its layer picked, closed ---- */

/* A vector source being read or checked: the names messages use (r), the
 * GDAL error capture, the dataset and its chosen layer.  src_locate, then
 * src_open (or the steps it is made of), then src_close on every path. */
typedef struct ogr_src {
    gdal_cap cap;
    src_ref r;       /* what, path, layer: "<what> '<path>' layer '<layer>'" */
    char *path;      /* PATH of PATH[:LAYER], owned (src_take hands it on) */
    char *layer_arg; /* LAYER of PATH[:LAYER], NULL when none; owned */
    char *layer;     /* the chosen layer's name once picked (r.layer), owned */
    GDALDatasetH ds;
    OGRLayerH lyr;
    int capturing;   /* GDAL errors are captured (cap_begin): src_close ends it */
} ogr_src;

/* Splits @p spec into PATH[:LAYER] (io_vector_split_spec's rules),
 * checks that the path exists and loads GDAL (every reader and the
 * write-back start here: no GDAL call comes before it); messages name
 * @p what. */
static int src_locate(trs_ctx *ctx, ogr_src *o, const char *what, const char *spec)
{
    int rc;
    memset(o, 0, sizeof *o);
    o->r.what = what;
    rc = io_vector_split_spec(ctx, spec, &o->path, &o->layer_arg);
    if (rc)
        return rc;
    o->r.path = o->path;
    o->r.layer = o->layer_arg;
    rc = check_exists(ctx, &o->r);
    if (rc)
        return rc;
    return io_gdal_need(ctx, "reading %s '%s'", what, o->path);
}

/* From here GDAL's errors go into o->cap (and GDAL is registered). */
static void src_capture(ogr_src *o)
{
    cap_begin(&o->cap);
    o->capturing = 1;
}

/* Picks the layer (pick_layer's rule for @p p) and keeps its name. */
static int src_pick_layer(trs_ctx *ctx, ogr_src *o, enum purpose p)
{
    int rc = pick_layer(ctx, &o->cap, &o->r, o->ds, p, &o->lyr);
    if (rc)
        return rc;
    if (!(o->layer = trs_strdup(o->r.layer)))
        return nomem(ctx, &o->r);
    o->r.layer = o->layer;
    return TRS_OK;
}

/* Captures GDAL's errors, opens the dataset (read-only: after completing
 * an interrupted write-back; open_vector) and picks the layer for @p p. */
static int src_open(trs_ctx *ctx, ogr_src *o, int update, enum purpose p)
{
    int rc;
    src_capture(o);
    o->ds = open_vector(ctx, &o->cap, &o->r, update, &rc);
    if (!o->ds)
        return rc;
    return src_pick_layer(ctx, o, p);
}

/* The dataset's driver short name, copied; NULL when out of memory. */
static char *src_driver(const ogr_src *o)
{
    return trs_strdup(GDALGetDriverShortName(GDALGetDatasetDriver(o->ds)));
}

/* Closes the dataset (the names and the capture stay for messages). */
static void src_close_dataset(ogr_src *o)
{
    if (o->ds)
        GDALClose(o->ds);
    o->ds = NULL;
    o->lyr = NULL;
}

/* Hands an owned string of @p o on to the caller. */
static char *src_take(char **s)
{
    char *t = *s;
    *s = NULL;
    return t;
}

/* Closes everything src_locate / src_open made; safe on any path. */
static void src_close(ogr_src *o)
{
    src_close_dataset(o);
    if (o->capturing)
        cap_end();
    o->capturing = 0;
    trs_mfree(o->path);
    trs_mfree(o->layer_arg);
    trs_mfree(o->layer);
    o->path = o->layer_arg = o->layer = NULL;
}

/* "reading the <things> failed" when GDAL reported an error while the
 * features were read. */
static int src_check_read(trs_ctx *ctx, ogr_src *o, const char *things)
{
    if (o->cap.err[0])
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_IO, "reading the %s failed", things);
    return TRS_OK;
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

/* The layer's declared geometry type must be polygonal (or unknown). */
static int parcels_check_layer_type(trs_ctx *ctx, ogr_src *o)
{
    OGRwkbGeometryType lt = OGR_L_GetGeomType(o->lyr);
    if (OGR_GT_Flatten(lt) != wkbUnknown && !is_polygonal(lt))
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       "the layer holds %s geometries, not polygons (a parcel layer needs "
                       "Polygon or MultiPolygon features)",
                       lt == wkbNone ? "no" : OGRGeometryTypeToName(lt));
    return TRS_OK;
}

/* The index of each of the @p nveg fields (vegetation areas, or the one
 * --azimuth-field); every missing or non-numeric one named at once. */
static int parcels_field_indexes(trs_ctx *ctx, ogr_src *o, size_t nveg, const char *const *veg,
                                 int azimuth, int **idx_out)
{
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(o->lyr);
    char missing[512], bad[512], fields[512];
    size_t ml = 0, bl = 0, j;
    int *idx = trs_mallocarray(nveg, sizeof *idx);
    *idx_out = idx;
    if (!idx)
        return nomem(ctx, &o->r);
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
                w = snprintf(bad + bl, sizeof bad - bl, "%s'%s' (%s)", bl ? ", " : "", veg[j],
                             OGR_GetFieldTypeName(t));
                if (w > 0 && (size_t)w < sizeof bad - bl)
                    bl += (size_t)w;
            }
        }
    }
    if (!ml && !bl)
        return TRS_OK;
    field_list(defn, 0, fields, sizeof fields);
    if (ml && azimuth)
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       "--azimuth-field %s is not a field of the layer (its fields: %s)", missing,
                       fields);
    if (ml)
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       "missing vegetation field%s %s%s%s (the layer's fields: %s)",
                       strchr(missing, ',') ? "s" : "", missing, bl ? "; non-numeric: " : "", bad,
                       fields);
    return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "%s%s %s %s not numeric (%s must be numbers)",
                   azimuth ? "--azimuth-field" : "vegetation field",
                   !azimuth && strchr(bad, ',') ? "s" : "", bad, strchr(bad, ',') ? "are" : "is",
                   azimuth ? "azimuths" : "areas");
}

/* Room in the parcel arrays of @p out for one more parcel. */
typedef struct parcel_caps {
    size_t wkb, sz, fid, area;
} parcel_caps;

/* Feature @p fid's geometry, checked (check_parcel_geom) and linearised,
 * as ISO WKB at out->wkb[out->n] (out->n grows by one once it owns it). */
static int parcels_add_geometry(trs_ctx *ctx, ogr_src *o, OGRFeatureH f, long long fid, int geos,
                                size_t nveg, parcel_caps *caps, io_parcels *out)
{
    OGRGeometryH g = OGR_F_GetGeometryRef(f), lin = NULL;
    size_t n = out->n, sz;
    int rc = check_parcel_geom(ctx, &o->cap, &o->r, fid, g, geos, &lin);
    if (rc)
        return rc;
    if (lin)
        g = lin;
    if (grow((void **)&out->wkb, &caps->wkb, n + 1, sizeof *out->wkb) ||
        grow((void **)&out->wkb_size, &caps->sz, n + 1, sizeof *out->wkb_size) ||
        grow((void **)&out->fid, &caps->fid, n + 1, sizeof *out->fid) ||
        grow((void **)&out->areas, &caps->area, (n + 1) * nveg, sizeof *out->areas)) {
        rc = nomem(ctx, &o->r);
    } else {
        sz = OGR_G_WkbSizeEx(g);
        out->wkb[n] = trs_malloc(sz);
        if (!out->wkb[n]) {
            rc = nomem(ctx, &o->r);
        } else {
            out->n = n + 1; /* owns wkb[n] from here */
            if (OGR_G_ExportToIsoWkb(g, wkbNDR, out->wkb[n]) != OGRERR_NONE)
                rc = src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "fid %lld: cannot export its geometry", fid);
            else
                out->wkb_size[n] = sz;
        }
    }
    if (lin)
        OGR_G_DestroyGeometry(lin);
    return rc;
}

/* Feature @p fid's @p nveg values into @p row: NULL is NaN; areas finite
 * and >= 0, azimuths finite. */
static int parcels_read_values(trs_ctx *ctx, ogr_src *o, OGRFeatureH f, long long fid, size_t nveg,
                               const char *const *veg, const int *idx, int azimuth, double *row)
{
    size_t j;
    for (j = 0; j < nveg; j++) {
        double v;
        if (!OGR_F_IsFieldSetAndNotNull(f, idx[j])) {
            row[j] = NAN;
            continue;
        }
        v = OGR_F_GetFieldAsDouble(f, idx[j]);
        if (azimuth && !isfinite(v))
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                           "fid %lld: --azimuth-field '%s' is %s; azimuths are finite degrees "
                           "(leave it NULL for the default)",
                           fid, veg[j], isnan(v) ? "NaN" : "infinite");
        if (!azimuth && (!isfinite(v) || v < 0))
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                           "fid %lld: vegetation field '%s' has %s area (%g); areas must be "
                           "finite and >= 0 (leave it NULL for none)",
                           fid, veg[j], isnan(v) ? "a NaN" : isinf(v) ? "an infinite" : "a negative", v);
        row[j] = v;
    }
    return TRS_OK;
}

/* Every feature of the layer: its geometry as WKB, its fid, its values. */
static int parcels_read_features(trs_ctx *ctx, ogr_src *o, size_t nveg, const char *const *veg,
                                 const int *idx, int azimuth, io_parcels *out)
{
    parcel_caps caps = {0, 0, 0, 0};
    OGRFeatureH f;
    int geos = have_geos(), rc = TRS_OK;
    OGR_L_ResetReading(o->lyr);
    cap_clear(&o->cap);
    while (rc == TRS_OK && (f = OGR_L_GetNextFeature(o->lyr)) != NULL) {
        long long fid = (long long)OGR_F_GetFID(f);
        rc = parcels_add_geometry(ctx, o, f, fid, geos, nveg, &caps, out);
        if (rc == TRS_OK) {
            size_t n = out->n - 1;
            out->fid[n] = (int64_t)fid;
            rc = parcels_read_values(ctx, o, f, fid, nveg, veg, idx, azimuth, out->areas + n * nveg);
        }
        OGR_F_Destroy(f);
    }
    if (rc == TRS_OK)
        rc = src_check_read(ctx, o, "features");
    if (rc == TRS_OK && out->n == 0)
        rc = src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "the layer has no features");
    return rc;
}

/* @p azimuth: the one field is --azimuth-field (degrees, any finite value),
 * not vegetation areas; messages name it so. */
static int read_parcels(trs_ctx *ctx, const char *spec, size_t nveg, const char *const *veg,
                        int azimuth, io_parcels *out)
{
    ogr_src o;
    int *idx = NULL, rc;

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || !veg || nveg == 0)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_parcels: bad arguments");
    memset(out, 0, sizeof *out);
    rc = src_locate(ctx, &o, "parcels", spec);
    if (!rc)
        rc = src_open(ctx, &o, 0, PURPOSE_POLYGONS);
    if (!rc && !(out->driver = src_driver(&o)))
        rc = nomem(ctx, &o.r);
    if (!rc)
        rc = parcels_check_layer_type(ctx, &o);
    if (!rc)
        rc = parcels_field_indexes(ctx, &o, nveg, veg, azimuth, &idx);
    if (!rc)
        rc = parcels_read_features(ctx, &o, nveg, veg, idx, azimuth, out);
    if (!rc) {
        out->nveg = nveg;
        rc = srs_text(ctx, &o.cap, &o.r, OGR_L_GetSpatialRef(o.lyr), &out->crs);
    }
    trs_mfree(idx);
    if (!rc) {
        out->path = src_take(&o.path);
        out->layer = src_take(&o.layer);
    }
    src_close(&o);
    if (rc)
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

/* What the layer's declared geometry type says it holds: *mode
 * IO_ELEV_POINTS / IO_ELEV_TIN, or 0 (unknown: the features decide). */
static int elev_layer_mode(trs_ctx *ctx, ogr_src *o, int *mode)
{
    OGRwkbGeometryType lt = OGR_L_GetGeomType(o->lyr);
    *mode = 0;
    if (OGR_GT_Flatten(lt) != wkbUnknown) {
        if (is_pointlike(lt))
            *mode = IO_ELEV_POINTS;
        else if (is_trianglelike(lt))
            *mode = IO_ELEV_TIN;
        else
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                           "the layer holds %s geometries; elevation needs points with Z (or a "
                           "Z field), a TIN layer of triangles, or a DEM raster",
                           lt == wkbNone ? "no" : OGRGeometryTypeToName(lt));
    }
    if (*mode == IO_ELEV_TIN && !OGR_GT_HasZ(lt))
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       "the layer holds 2D %s geometries; elevation needs points with Z (or a Z "
                       "field), a TIN layer of triangles with Z, or a DEM raster",
                       OGRGeometryTypeToName(lt));
    return TRS_OK;
}

/* The index of --z-field (*zi, -1 without one): numeric, points only; a
 * point layer without Z needs one. */
static int elev_z_field(trs_ctx *ctx, ogr_src *o, const char *z_field, int mode, int *zi)
{
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(o->lyr);
    char fields[512];
    *zi = -1;
    if (z_field) {
        *zi = OGR_FD_GetFieldIndex(defn, z_field);
        if (*zi < 0 || !field_is_numeric(OGR_Fld_GetType(OGR_FD_GetFieldDefn(defn, *zi)))) {
            field_list(defn, 1, fields, sizeof fields);
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "%s Z field '%s' (numeric fields: %s)",
                           *zi < 0 ? "no" : "non-numeric", z_field, fields);
        }
        if (mode == IO_ELEV_TIN)
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                           "--z-field applies to point layers; a TIN layer needs triangles with Z");
    } else if (mode == IO_ELEV_POINTS && !OGR_GT_HasZ(OGR_L_GetGeomType(o->lyr))) {
        field_list(defn, 1, fields, sizeof fields);
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       "the points have no Z; name the field holding the elevation with --z-field "
                       "(numeric fields: %s)",
                       fields);
    }
    return TRS_OK;
}

/* The points of a Point / MultiPoint feature, Z from the geometry or from
 * field @p zi. */
static int elev_add_points(trs_ctx *ctx, ogr_src *o, OGRFeatureH f, OGRGeometryH g, long long fid,
                           int zi, const char *z_field, io_elevation *out, size_t *capv)
{
    OGRwkbGeometryType t = OGR_G_GetGeometryType(g);
    double zf = 0;
    int k, rc, multi = OGR_GT_Flatten(t) == wkbMultiPoint, np = multi ? OGR_G_GetGeometryCount(g) : 1;
    if (zi >= 0) {
        if (!OGR_F_IsFieldSetAndNotNull(f, zi))
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "fid %lld: Z field '%s' is NULL", fid,
                           z_field);
        zf = OGR_F_GetFieldAsDouble(f, zi);
    }
    for (k = 0; k < np; k++) {
        OGRGeometryH p = multi ? OGR_G_GetGeometryRef(g, k) : g;
        double x = OGR_G_GetX(p, 0), y = OGR_G_GetY(p, 0);
        double z = zi >= 0 ? zf : OGR_G_GetZ(p, 0);
        if (OGR_G_IsEmpty(p))
            continue;
        rc = check_xyz(ctx, &o->cap, &o->r, fid, x, y, z);
        if (!rc)
            rc = add_xyz(ctx, &o->r, out, capv, x, y, z);
        if (rc)
            return rc;
    }
    return TRS_OK;
}

/* The triangles of a Polygon / Triangle / MultiPolygon / TIN /
 * PolyhedralSurface feature. */
static int elev_add_triangles(trs_ctx *ctx, ogr_src *o, OGRGeometryH g, long long fid, io_elevation *out,
                              size_t *capv)
{
    OGRwkbGeometryType ft = OGR_GT_Flatten(OGR_G_GetGeometryType(g));
    int k, ng, rc = TRS_OK;
    if (ft == wkbPolygon || ft == wkbTriangle)
        return read_triangle(ctx, &o->cap, &o->r, fid, g, out, capv);
    ng = OGR_G_GetGeometryCount(g);
    for (k = 0; k < ng && !rc; k++)
        rc = read_triangle(ctx, &o->cap, &o->r, fid, OGR_G_GetGeometryRef(g, k), out, capv);
    return rc;
}

/* One feature: a geometry of the layer's one kind (*mode fixed by the
 * first feature when the layer did not say), with Z. */
static int elev_add_feature(trs_ctx *ctx, ogr_src *o, OGRFeatureH f, int *mode, int zi,
                            const char *z_field, io_elevation *out, size_t *capv)
{
    OGRGeometryH g = OGR_F_GetGeometryRef(f);
    long long fid = (long long)OGR_F_GetFID(f);
    OGRwkbGeometryType t;
    int fmode;
    if (!g || OGR_G_IsEmpty(g))
        /* OGR reads a point with a NaN x or y as an empty point (the
         * GeoPackage encoding of POINT EMPTY is NaN coordinates) */
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                       !g ? "fid %lld has no geometry"
                          : "fid %lld has an empty geometry or a NaN coordinate (read as empty)",
                       fid);
    t = OGR_G_GetGeometryType(g);
    fmode = is_pointlike(t) ? IO_ELEV_POINTS : is_trianglelike(t) ? IO_ELEV_TIN : 0;
    if (!fmode || (*mode && fmode != *mode))
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "fid %lld is a %s; expected %s", fid,
                       OGRGeometryTypeToName(t),
                       *mode == IO_ELEV_TIN ? "triangles" : "points (or a TIN of triangles)");
    *mode = fmode;
    if (!OGR_G_Is3D(g) && zi < 0)
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "fid %lld has no Z (give --z-field NAME for points)",
                       fid);
    if (*mode == IO_ELEV_POINTS)
        return elev_add_points(ctx, o, f, g, fid, zi, z_field, out, capv);
    return elev_add_triangles(ctx, o, g, fid, out, capv);
}

/* Every feature of the layer, then the checks on the whole: no read
 * error, three non-collinear points. */
static int elev_read_features(trs_ctx *ctx, ogr_src *o, int mode, int zi, const char *z_field,
                              io_elevation *out)
{
    OGRFeatureH f;
    size_t capv = 0;
    int rc = TRS_OK;
    OGR_L_ResetReading(o->lyr);
    cap_clear(&o->cap);
    while (rc == TRS_OK && (f = OGR_L_GetNextFeature(o->lyr)) != NULL) {
        rc = elev_add_feature(ctx, o, f, &mode, zi, z_field, out, &capv);
        OGR_F_Destroy(f);
    }
    if (rc == TRS_OK)
        rc = src_check_read(ctx, o, "features");
    if (rc == TRS_OK && !has_three_noncollinear(out->xyz, out->n, 3))
        rc = src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                     "fewer than three non-collinear points (%zu point%s); a terrain needs at "
                     "least three points not on one line",
                     out->n, out->n == 1 ? "" : "s");
    if (rc == TRS_OK) {
        out->kind = mode;
        if (mode == IO_ELEV_TIN)
            out->n /= 3; /* triangles */
    }
    return rc;
}

/* Opens @p o's path as a vector dataset with layers (*is_vector 1) or, when
 * it is none and no layer was named, reads it as a DEM raster into @p out
 * (*is_vector 0). */
static int elev_open(trs_ctx *ctx, ogr_src *o, io_elevation *out, int *is_vector)
{
    *is_vector = 0;
    src_capture(o);
    o->ds = GDALOpenEx(o->path, GDAL_OF_VECTOR | GDAL_OF_READONLY, NULL, NULL, NULL);
    if (o->ds && GDALDatasetGetLayerCount(o->ds) > 0) {
        *is_vector = 1;
        return TRS_OK;
    }
    src_close_dataset(o);
    cap_clear(&o->cap);
    if (o->layer_arg)
        return src_err(ctx, &o->cap, &o->r, TRS_ERR_IO, "cannot open as a vector dataset");
    return read_dem(ctx, &o->cap, &o->r, out);
}

int io_vector_read_elevation(trs_ctx *ctx, const char *spec, const char *z_field,
                             io_elevation *out)
{
    ogr_src o;
    int rc, is_vector = 0, zi = -1, mode = 0; /* mode: IO_ELEV_POINTS / IO_ELEV_TIN, 0 = undecided */

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_elevation: out is NULL");
    memset(out, 0, sizeof *out);
    out->nodata = NAN;
    rc = src_locate(ctx, &o, "elevation", spec);
    if (!rc)
        rc = elev_open(ctx, &o, out, &is_vector);
    if (!rc && is_vector) {
        rc = src_pick_layer(ctx, &o, PURPOSE_ELEVATION);
        if (!rc)
            rc = elev_layer_mode(ctx, &o, &mode);
        if (!rc)
            rc = elev_z_field(ctx, &o, z_field, mode, &zi);
        if (!rc)
            rc = elev_read_features(ctx, &o, mode, zi, z_field, out);
        if (!rc)
            rc = srs_text(ctx, &o.cap, &o.r, OGR_L_GetSpatialRef(o.lyr), &out->crs);
        if (!rc)
            out->layer = src_take(&o.layer);
    }
    if (!rc)
        out->path = src_take(&o.path);
    src_close(&o);
    if (rc)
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

/* The texture table as cells of text (NULL for a NULL cell), row by row:
 * the layer's field names and every row's values; the rule is textable.c's. */
typedef struct tex_cells {
    int nf;
    char **names;
    size_t ncells, cap, nrows;
    char **cells;
} tex_cells;

static void tex_cells_free(tex_cells *t)
{
    size_t i;
    int c;
    for (i = 0; i < t->ncells; i++)
        trs_mfree(t->cells[i]);
    for (c = 0; t->names && c < t->nf; c++)
        trs_mfree(t->names[c]);
    trs_mfree(t->cells);
    trs_mfree(t->names);
    memset(t, 0, sizeof *t);
}

/* The layer's field names. */
static int tex_read_names(trs_ctx *ctx, ogr_src *o, tex_cells *t)
{
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(o->lyr);
    int c;
    t->nf = OGR_FD_GetFieldCount(defn);
    if (t->nf > 0 && !(t->names = trs_calloc((size_t)t->nf, sizeof *t->names)))
        return nomem(ctx, &o->r);
    for (c = 0; c < t->nf; c++)
        if (!(t->names[c] = trs_strdup(OGR_Fld_GetNameRef(OGR_FD_GetFieldDefn(defn, c)))))
            return nomem(ctx, &o->r);
    return TRS_OK;
}

/* One row's cells. */
static int tex_read_row(trs_ctx *ctx, ogr_src *o, OGRFeatureH f, tex_cells *t)
{
    int c;
    if (grow((void **)&t->cells, &t->cap, t->ncells + (size_t)t->nf + 1, sizeof *t->cells))
        return nomem(ctx, &o->r);
    for (c = 0; c < t->nf; c++) {
        const char *v = OGR_F_IsFieldSetAndNotNull(f, c) ? OGR_F_GetFieldAsString(f, c) : NULL;
        t->cells[t->ncells] = v ? trs_strdup(v) : NULL;
        if (v && !t->cells[t->ncells])
            return nomem(ctx, &o->r);
        t->ncells++;
    }
    t->nrows++;
    return TRS_OK;
}

/* Every row of the layer. */
static int tex_read_rows(trs_ctx *ctx, ogr_src *o, tex_cells *t)
{
    OGRFeatureH f;
    int rc = TRS_OK;
    OGR_L_ResetReading(o->lyr);
    cap_clear(&o->cap);
    while (rc == TRS_OK && (f = OGR_L_GetNextFeature(o->lyr)) != NULL) {
        rc = tex_read_row(ctx, o, f, t);
        OGR_F_Destroy(f);
    }
    return rc == TRS_OK ? src_check_read(ctx, o, "rows") : rc;
}

/* The cells as texture rows (textable_from_cells: ids, types, image paths
 * resolved against @p dir), messages naming "textures '<path>' layer '<l>'". */
static int tex_rows_from_cells(trs_ctx *ctx, ogr_src *o, const tex_cells *t, const char *dir,
                               const char *id_col, const char *veg_col, const char *path_col,
                               io_textures *out)
{
    size_t wl = strlen(o->path) + strlen(o->r.layer) + 32;
    char *where = trs_malloc(wl);
    int rc;
    if (!where)
        return nomem(ctx, &o->r);
    snprintf(where, wl, "textures '%s' layer '%s'", o->path, o->r.layer);
    rc = textable_from_cells(ctx, where, (size_t)t->nf, (const char *const *)t->names, t->nrows,
                             (const char *const *)t->cells, dir, id_col, veg_col, path_col, out);
    trs_mfree(where);
    return rc;
}

int io_vector_read_textures(trs_ctx *ctx, const char *spec, const char *id_col,
                            const char *veg_col, const char *path_col, io_textures *out)
{
    ogr_src o;
    tex_cells t;
    char *dir = NULL;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_read_textures: out is NULL");
    memset(out, 0, sizeof *out);
    memset(&t, 0, sizeof t);
    rc = src_locate(ctx, &o, "textures", spec);
    if (!rc) {
        /* image paths are relative to the table's folder */
        rc = textable_abs_dir_of(o.path, &dir);
        if (rc == TRS_ERR_NOMEM)
            nomem(ctx, &o.r);
        else if (rc)
            trs_err(ctx, rc, "textures '%s': cannot resolve its folder: %s", o.path, strerror(errno));
    }
    if (!rc)
        rc = src_open(ctx, &o, 0, PURPOSE_TABLE);
    if (!rc)
        rc = tex_read_names(ctx, &o, &t);
    if (!rc)
        rc = tex_read_rows(ctx, &o, &t);
    if (!rc)
        rc = tex_rows_from_cells(ctx, &o, &t, dir, id_col, veg_col, path_col, out);
    tex_cells_free(&t);
    trs_mfree(dir);
    if (!rc) {
        out->path = src_take(&o.path);
        out->layer = src_take(&o.layer);
    }
    src_close(&o);
    if (rc)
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

/* A copy-and-rename write-back in progress: the dataset's files, the
 * temporary folder beside them holding the written copy, the replacements
 * and their journal.  Each phase below fills its part; copy_cleanup frees
 * all (and removes the temporary folder unless the journal owns it). */
typedef struct copy_job {
    trs_ctx *ctx;
    gdal_cap *cap;
    src_ref *r;
    const write_job *job;
    char **files;       /* the dataset's files (GDALGetFileList), borrowed */
    const char *driver;
    int nfiles;
    char **real;        /* each file followed through symbolic links */
    char *dir;          /* their one folder */
    char *main_real;    /* the main file, followed */
    char *tmpl;         /* the temporary folder */
    int made;           /* the temporary folder is ours to remove */
    char *tmp_main;     /* the main file's copy in it */
    repl *rep;          /* the changed files of the copy over their originals */
    size_t nrep, done_k;
    char *jpath;        /* the journal of a multi-file replacement */
} copy_job;

/* Every file of the dataset: followed through symlinks, a plain file with
 * one link, all in one folder (where the copy is made). */
static int copy_resolve_files(copy_job *c)
{
    trs_ctx *ctx = c->ctx;
    gdal_cap *cap = c->cap;
    src_ref *r = c->r;
    dev_t dev = 0;
    int i;
    for (c->nfiles = 0; c->files[c->nfiles]; c->nfiles++)
        ;
    c->real = trs_calloc((size_t)c->nfiles + 1, sizeof *c->real);
    if (!c->real)
        return nomem(ctx, r);
    for (i = 0; i < c->nfiles; i++) {
        struct stat st;
        const char *fs;
        char *fdir;
        const char *file = c->files[i];
        c->real[i] = io_out_resolve(file);
        if (!c->real[i])
            return src_err(ctx, cap, r, TRS_ERR_IO, "cannot follow '%s': %s; nothing was written", file,
                           strerror(errno));
        if (stat(c->real[i], &st) != 0 || !S_ISREG(st.st_mode))
            return src_err(ctx, cap, r, TRS_ERR_IO,
                           "cannot write all-or-nothing: dataset file '%s' is not a plain file; "
                           "nothing was written",
                           file);
        if (st.st_nlink > 1)
            return src_err(ctx, cap, r, TRS_ERR_IO,
                           "dataset file '%s' has %lu hard links, which a copy-and-rename write "
                           "would break: nothing was written (remove the other links, or convert "
                           "the layer to GeoPackage)",
                           file, (unsigned long)st.st_nlink);
        fs = strrchr(c->real[i], '/');
        fdir = fs ? dup_n(c->real[i], fs == c->real[i] ? 1 : (size_t)(fs - c->real[i])) : trs_strdup(".");
        if (!fdir)
            return nomem(ctx, r);
        if (!c->dir) {
            c->dir = fdir;
            dev = st.st_dev;
        } else {
            int same = !strcmp(c->dir, fdir) && st.st_dev == dev;
            trs_mfree(fdir);
            if (!same)
                return src_err(ctx, cap, r, TRS_ERR_IO,
                               "cannot write all-or-nothing: the dataset's files (symbolic links "
                               "followed) are in different folders ('%s' is not beside the "
                               "others); nothing was written",
                               file);
        }
    }
    c->main_real = io_out_resolve(r->path);
    return c->main_real ? TRS_OK : nomem(ctx, r);
}

/* A journal left by a killed run completes first; then stale folders go;
 * then the temporary folder of this write is made beside the files. */
static int copy_make_tmpdir(copy_job *c)
{
    char nm[64];
    if (recover_journals(c->dir) < 0)
        return src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                       "an earlier interrupted write-back in '%s' cannot be completed (see its "
                       "%s* file); nothing was written",
                       c->dir, IO_JOURNAL_PREFIX);
    io_out_clean_stale(c->dir);
    snprintf(nm, sizeof nm, ".terrascene-write-%ld-XXXXXX", (long)getpid());
    c->tmpl = path_join(c->dir, nm);
    if (!c->tmpl)
        return nomem(c->ctx, c->r);
    if (!mkdtemp(c->tmpl))
        return src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                       "cannot create a temporary folder in '%s': %s; nothing was written", c->dir,
                       strerror(errno));
    c->made = 1;
    return TRS_OK;
}

/* Every file of the dataset copied into the temporary folder. */
static int copy_files(copy_job *c)
{
    int i;
    for (i = 0; i < c->nfiles; i++) {
        char *to = path_join(c->tmpl, base_name(c->files[i]));
        if (!to)
            return nomem(c->ctx, c->r);
        if (copy_file(c->real[i], to) != 0) {
            int rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "cannot copy '%s' to '%s': %s; nothing was written",
                             c->files[i], to, strerror(errno));
            trs_mfree(to);
            return rc;
        }
        trs_mfree(to);
    }
    c->tmp_main = path_join(c->tmpl, base_name(c->r->path));
    return c->tmp_main ? TRS_OK : nomem(c->ctx, c->r);
}

/* Shapefile without a .cpg: GDAL would store non-Latin-1 text as '?'.
 * When the .dbf holds ASCII only, add a .cpg saying UTF-8 (the old values
 * read the same) and write UTF-8. */
static int copy_add_cpg(copy_job *c)
{
    const write_job *job = c->job;
    int any = 0, has_cpg = 0, i;
    char *dbf = NULL, *cpg;
    size_t j, L;
    FILE *cf;
    const char *dot;
    if (strcmp(c->driver, "ESRI Shapefile") || job->type != IO_FIELD_STRING)
        return TRS_OK;
    for (j = 0; j < job->n && !any; j++)
        any = !is_ascii(job->str[j]);
    for (i = 0; i < c->nfiles; i++) {
        size_t fl = strlen(c->files[i]);
        if (fl > 4 && !strcasecmp(c->files[i] + fl - 4, ".cpg"))
            has_cpg = 1;
    }
    if (!any || has_cpg)
        return TRS_OK;
    for (i = 0; i < c->nfiles; i++) {
        size_t fl = strlen(c->files[i]);
        if (fl > 4 && !strcasecmp(c->files[i] + fl - 4, ".dbf"))
            dbf = c->real[i];
    }
    if (!dbf || !dbf_is_ascii(dbf))
        return TRS_OK;
    L = strlen(c->tmp_main);
    cpg = trs_malloc(L + 5);
    dot = strrchr(base_name(c->tmp_main), '.');
    if (!cpg)
        return nomem(c->ctx, c->r);
    memcpy(cpg, c->tmp_main, L + 1);
    if (dot)
        cpg[L - strlen(dot)] = '\0';
    strcat(cpg, ".cpg");
    cf = fopen(cpg, "w");
    if (!cf || fputs("UTF-8\n", cf) < 0 || fflush(cf) != 0 || fsync(fileno(cf)) != 0) {
        int rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "cannot write '%s': %s; nothing was written", cpg,
                         strerror(errno));
        if (cf)
            fclose(cf);
        trs_mfree(cpg);
        return rc;
    }
    fclose(cf);
    trs_mfree(cpg);
    return TRS_OK;
}

/* The field written into the temporary copy, which is then closed. */
static int copy_write(copy_job *c)
{
    const char *drivers[2] = {c->driver, NULL};
    GDALDatasetH ds;
    OGRLayerH lyr;
    int rc;
    ds = GDALOpenEx(c->tmp_main, GDAL_OF_VECTOR | GDAL_OF_UPDATE | GDAL_OF_VERBOSE_ERROR, drivers, NULL, NULL);
    if (!ds)
        return src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                       "cannot open the temporary copy for writing; nothing was written");
    lyr = GDALDatasetGetLayerByName(ds, c->r->layer);
    if (!lyr) {
        rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "layer missing in the temporary copy; nothing was written");
        GDALClose(ds);
        return rc;
    }
    rc = write_features(c->ctx, c->cap, c->r, lyr, c->job);
    GDALClose(ds); /* flushes */
    if (rc)
        return rc;
    if (c->cap->err[0])
        return src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "flushing the temporary copy failed; nothing was written");
    return TRS_OK;
}

/* @p fn on every file of the copy (each name but "." and ".."), until one
 * fails. */
static int copy_each(copy_job *c, int (*fn)(copy_job *, const char *))
{
    DIR *d = opendir(c->tmpl);
    struct dirent *e;
    int rc = TRS_OK;
    if (!d)
        return src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "cannot list '%s': %s; nothing was written", c->tmpl,
                       strerror(errno));
    while (rc == TRS_OK && (e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            rc = fn(c, e->d_name);
    closedir(d);
    return rc;
}

/* One file of the copy, @p name, on disk (fsync). */
static int copy_sync_one(copy_job *c, const char *name)
{
    char *from = path_join(c->tmpl, name);
    int rc = TRS_OK;
    if (!from)
        rc = nomem(c->ctx, c->r);
    else if (fsync_path(from) != 0)
        rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "cannot sync the written copy '%s': %s; nothing was written",
                     from, strerror(errno));
    trs_mfree(from);
    return rc;
}

/* Every file of the copy on disk (fsync). */
static int copy_sync(copy_job *c)
{
    return copy_each(c, copy_sync_one);
}

/* One file of the copy, @p name: its replacement (into c->rep) when it
 * differs from the file it replaces (or is new); a replaced file keeps the
 * original's mode and owner. */
static int copy_collect_one(copy_job *c, const char *name)
{
    char *from, *to = NULL;
    repl *nr;
    int is_new = 1, i, rc;
    from = path_join(c->tmpl, name);
    for (i = 0; i < c->nfiles; i++)
        if (!strcmp(base_name(c->files[i]), name)) {
            to = trs_strdup(c->real[i]);
            is_new = 0;
            break;
        }
    if (is_new)
        to = path_join(c->dir, name);
    if (!from || !to) {
        rc = nomem(c->ctx, c->r);
        goto drop;
    }
    if (files_equal(from, to)) {
        rc = TRS_OK;
        goto drop;
    }
    if (!is_new) { /* GDAL may have made the file anew: the original's mode and owner */
        struct stat so, sn;
        if (stat(to, &so) != 0 || stat(from, &sn) != 0 ||
            ((sn.st_uid != so.st_uid || sn.st_gid != so.st_gid) && chown(from, so.st_uid, so.st_gid) != 0) ||
            chmod(from, so.st_mode & 07777) != 0) {
            rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                         "cannot give the written copy of '%s' its mode and owner: %s; nothing "
                         "was written",
                         to, strerror(errno));
            goto drop;
        }
    }
    nr = trs_realloc(c->rep, (c->nrep + 1) * sizeof *c->rep);
    if (!nr) {
        rc = nomem(c->ctx, c->r);
        goto drop;
    }
    c->rep = nr;
    c->rep[c->nrep].from = from;
    c->rep[c->nrep].to = to;
    c->rep[c->nrep].is_new = is_new;
    c->nrep++;
    return TRS_OK;
drop:
    trs_mfree(from);
    trs_mfree(to);
    return rc;
}

/* The replacements: each changed file of the copy (including any GDAL
 * added) over its original; unchanged ones are left alone, so that for a
 * Shapefile field only the .dbf is replaced, in one atomic rename. */
static int copy_collect(copy_job *c)
{
    return copy_each(c, copy_collect_one);
}

/* New files first (a .cpg saying UTF-8 beside an ASCII .dbf changes
 * nothing that is already there), then the changed ones; with more than
 * one rename, the journal that completes them after a crash, on disk
 * before the first. */
static int copy_write_journal(copy_job *c)
{
    FILE *jf;
    char nm[PATH_MAX];
    size_t k;
    for (k = 1; k < c->nrep; k++)
        if (c->rep[k].is_new && !c->rep[0].is_new) {
            repl t = c->rep[0];
            c->rep[0] = c->rep[k];
            c->rep[k] = t;
        }
    if (c->nrep <= 1)
        return TRS_OK;
    snprintf(nm, sizeof nm, "%s%ld-%s", IO_JOURNAL_PREFIX, (long)getpid(), base_name(c->main_real));
    c->jpath = path_join(c->dir, nm);
    if (!c->jpath)
        return nomem(c->ctx, c->r);
    jf = fopen(c->jpath, "w");
    for (k = 0; jf && k < c->nrep; k++)
        fprintf(jf, "%s\t%s\n", c->rep[k].from, c->rep[k].to);
    if (!jf || fflush(jf) != 0 || ferror(jf) || fsync(fileno(jf)) != 0 || fclose(jf) != 0 ||
        io_out_fsync_dir(c->dir) != 0) {
        int rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "cannot write the journal '%s': %s; nothing was written",
                         c->jpath, strerror(errno));
        unlink(c->jpath);
        trs_mfree(c->jpath);
        c->jpath = NULL;
        return rc;
    }
    c->made = 0; /* the journal now owns the temporary folder */
    return TRS_OK;
}

/* The renames; *partial when some but not all were made. */
static int copy_replace(copy_job *c, int *partial)
{
    size_t k;
    int rc = TRS_OK;
    for (k = 0; k < c->nrep; k++) {
        if (rename(c->rep[k].from, c->rep[k].to) != 0) {
            int en = errno;
            if (k == 0) {
                rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                             "cannot replace '%s' by its written copy: %s; nothing was written", c->rep[k].to,
                             strerror(en));
                if (c->jpath) {
                    unlink(c->jpath);
                    c->made = 1;
                }
            } else {
                *partial = 1;
                rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO,
                             "replacing the dataset's files stopped after %zu of %zu (%s: %s): "
                             "the field is PARTLY written; the journal '%s' completes it on the "
                             "next write-back to this folder",
                             k, c->nrep, c->rep[k].to, strerror(en), c->jpath);
            }
            return rc;
        }
        c->done_k = k + 1;
    }
    if (io_out_fsync_dir(c->dir) != 0) {
        rc = src_err(c->ctx, c->cap, c->r, TRS_ERR_IO, "the field was written, but syncing '%s' failed: %s", c->dir,
                     strerror(errno));
        *partial = 1;
    }
    if (c->jpath && c->done_k == c->nrep) {
        unlink(c->jpath);
        io_out_fsync_dir(c->dir);
        c->made = 1;
    }
    return rc;
}

static void copy_cleanup(copy_job *c)
{
    size_t k;
    int i;
    if (c->made)
        remove_tmpdir(c->tmpl);
    for (k = 0; k < c->nrep; k++) {
        trs_mfree(c->rep[k].from);
        trs_mfree(c->rep[k].to);
    }
    trs_mfree(c->rep);
    if (c->real)
        for (i = 0; i < c->nfiles; i++)
            trs_mfree(c->real[i]);
    trs_mfree(c->real);
    trs_mfree(c->jpath);
    trs_mfree(c->main_real);
    trs_mfree(c->tmp_main);
    trs_mfree(c->tmpl);
    trs_mfree(c->dir);
}

/* The write-back of a format without transactions: the dataset's files are
 * copied beside it, the field is written into the copy, the copy is
 * synced and read back (verify_copy), then each changed file replaces its
 * original by rename (several: through a journal). */
static int write_copy_rename(trs_ctx *ctx, gdal_cap *cap, src_ref *r, const write_job *job,
                             char **files, const char *driver, GIntBig count0, int *partial)
{
    copy_job c;
    int rc;
    *partial = 0;
    if (!files || !files[0])
        return src_err(ctx, cap, r, TRS_ERR_IO,
                       "the %s format has neither transactions nor files to copy: cannot write "
                       "all-or-nothing",
                       driver);
    memset(&c, 0, sizeof c);
    c.ctx = ctx;
    c.cap = cap;
    c.r = r;
    c.job = job;
    c.files = files;
    c.driver = driver;
    rc = copy_resolve_files(&c);
    if (!rc)
        rc = copy_make_tmpdir(&c);
    if (!rc)
        rc = copy_files(&c);
    if (!rc)
        rc = copy_add_cpg(&c);
    if (!rc)
        rc = copy_write(&c);
    if (!rc)
        rc = copy_sync(&c);
    if (!rc)
        rc = verify_copy(ctx, cap, r, c.tmp_main, driver, job, count0);
    if (!rc)
        rc = copy_collect(&c);
    if (!rc)
        rc = copy_write_journal(&c);
    if (!rc)
        rc = copy_replace(&c, partial);
    copy_cleanup(&c);
    return rc;
}

/* io_vector_write_field's arguments. */
static int write_check_args(trs_ctx *ctx, const char *field, int type, size_t n, const int64_t *fid,
                            const char *const *str, const double *num, size_t name_max)
{
    size_t i;
    if (!field || !*field || strlen(field) >= name_max || n == 0 || !fid ||
        (type == IO_FIELD_STRING && !str) || (type == IO_FIELD_REAL && !num) ||
        (type != IO_FIELD_STRING && type != IO_FIELD_REAL))
        return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_write_field: bad arguments");
    if (type == IO_FIELD_STRING)
        for (i = 0; i < n; i++)
            if (!str[i])
                return trs_err(ctx, TRS_ERR_MISUSE, "io_vector_write_field: string %zu is NULL", i);
    return TRS_OK;
}

/* The name written: @p field, shortened (with a warning) to the format's
 * limit (dBase: IO_DBF_NAME_MAX); *maxlen is that limit, 0 for none. */
static void write_field_name(trs_ctx *ctx, const ogr_src *o, const char *driver, const char *field,
                             char *name, size_t size, size_t *maxlen)
{
    *maxlen = !strcmp(driver, "ESRI Shapefile") ? IO_DBF_NAME_MAX : 0;
    snprintf(name, size, "%s", field);
    if (*maxlen && strlen(name) > *maxlen) {
        name[*maxlen] = '\0';
        trs_warn(ctx,
                 "%s '%s': the %s format limits field names to %zu characters: writing field "
                 "'%s' for '%s'",
                 o->r.what, o->path, driver, *maxlen, name, field);
    }
}

/* An existing field must have the type written and room for each value; a
 * new String field of a dBase file gets the longest value's width
 * (*width, 0 = the driver's default). */
static int write_check_field(trs_ctx *ctx, ogr_src *o, const char *driver, const char *name, size_t maxlen,
                             const write_job *job, int *width)
{
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(o->lyr);
    int fi = OGR_FD_GetFieldIndex(defn, name);
    size_t i;
    *width = 0;
    if (fi >= 0) {
        OGRFieldDefnH fd = OGR_FD_GetFieldDefn(defn, fi);
        OGRFieldType t = OGR_Fld_GetType(fd);
        if ((job->type == IO_FIELD_STRING && t != OFTString) || (job->type == IO_FIELD_REAL && t != OFTReal))
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "field '%s' exists as %s; it must be %s to be written",
                           name, OGR_GetFieldTypeName(t), job->type == IO_FIELD_STRING ? "String" : "Real");
        if (job->type == IO_FIELD_STRING && OGR_Fld_GetWidth(fd) > 0)
            for (i = 0; i < job->n; i++)
                if (strlen(job->str[i]) > (size_t)OGR_Fld_GetWidth(fd))
                    return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                                   "fid %lld: the value (%zu characters) does not fit field '%s' "
                                   "(width %d)",
                                   (long long)job->fid[i], strlen(job->str[i]), name, OGR_Fld_GetWidth(fd));
    } else if (job->type == IO_FIELD_STRING && maxlen) {
        size_t w = 1;
        for (i = 0; i < job->n; i++)
            w = TRS_MAX(w, strlen(job->str[i]));
        if (w > IO_DBF_STRING_MAX)
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT,
                           "a value of %zu characters does not fit a %s string field (%d at most)", w, driver,
                           IO_DBF_STRING_MAX);
        *width = (int)w;
    }
    return TRS_OK;
}

/* Every fid written is a feature of the layer. */
static int write_check_fids(trs_ctx *ctx, ogr_src *o, const write_job *job)
{
    size_t i;
    for (i = 0; i < job->n; i++) {
        OGRFeatureH f = OGR_L_GetFeature(o->lyr, (GIntBig)job->fid[i]);
        if (!f) {
            cap_clear(&o->cap);
            return src_err(ctx, &o->cap, &o->r, TRS_ERR_INPUT, "no feature with fid %lld",
                           (long long)job->fid[i]);
        }
        OGR_F_Destroy(f);
    }
    return TRS_OK;
}

/* The dataset's files (GDALGetFileList), copied, NULL-terminated. */
static int write_file_list(trs_ctx *ctx, ogr_src *o, char ***out)
{
    char **fl = GDALGetFileList(o->ds);
    int k, cnt = CSLCount(fl), rc = TRS_OK;
    char **files = trs_calloc((size_t)cnt + 1, sizeof *files);
    *out = files;
    if (!files)
        rc = nomem(ctx, &o->r);
    for (k = 0; files && k < cnt; k++)
        if (!(files[k] = trs_strdup(fl[k]))) {
            rc = nomem(ctx, &o->r);
            break;
        }
    CSLDestroy(fl);
    return rc;
}

static void free_file_list(char **files)
{
    size_t i;
    if (files)
        for (i = 0; files[i]; i++)
            trs_mfree(files[i]);
    trs_mfree(files);
}

int io_vector_write_field(trs_ctx *ctx, const char *spec, const char *field, int type, size_t n,
                          const int64_t *fid, const char *const *str, const double *num,
                          char *used_name, size_t used_size, int *method)
{
    ogr_src o;
    char *driver = NULL, **files = NULL;
    char name[64];
    int rc, transactional = 0, partial = 0;
    size_t maxlen = 0;
    write_job job;
    GIntBig count0 = 0;

    if (!ctx)
        return TRS_ERR_MISUSE;
    if (method)
        *method = 0;
    if (used_name && used_size)
        used_name[0] = '\0';
    rc = write_check_args(ctx, field, type, n, fid, str, num, sizeof name);
    if (rc)
        return rc;
    memset(&job, 0, sizeof job);
    job.name = name;
    job.type = type;
    job.n = n;
    job.fid = fid;
    job.str = str;
    job.num = num;

    /* 1. checks on a read-only open: nothing on disk changes if they fail */
    rc = src_locate(ctx, &o, "parcels", spec);
    if (!rc)
        rc = src_open(ctx, &o, 0, PURPOSE_POLYGONS);
    if (!rc && !(driver = src_driver(&o)))
        rc = nomem(ctx, &o.r);
    if (!rc) {
        write_field_name(ctx, &o, driver, field, name, sizeof name, &maxlen);
        rc = write_check_field(ctx, &o, driver, name, maxlen, &job, &job.width);
    }
    if (!rc)
        rc = write_check_fids(ctx, &o, &job);
    if (!rc) {
        count0 = OGR_L_GetFeatureCount(o.lyr, TRUE);
        transactional = GDALDatasetTestCapability(o.ds, ODsCTransactions);
        if (!transactional)
            rc = write_file_list(ctx, &o, &files);
    }
    src_close_dataset(&o);

    /* 2. write: in one transaction, else on a copy renamed over the files */
    if (!rc) {
        cap_clear(&o.cap);
        if (transactional) {
            rc = write_transaction(ctx, &o.cap, &o.r, &job);
            if (!rc && method)
                *method = IO_WRITE_TRANSACTION;
        } else {
            rc = write_copy_rename(ctx, &o.cap, &o.r, &job, files, driver, count0, &partial);
            if (method && (!rc || partial))
                *method = partial ? IO_WRITE_PARTIAL : IO_WRITE_COPY_RENAME;
        }
        if (!rc && used_name && used_size)
            snprintf(used_name, used_size, "%s", name);
    }
    src_close(&o);
    free_file_list(files);
    trs_mfree(driver);
    return rc;
}
