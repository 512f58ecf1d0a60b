/* scenefile.c - scene files: trs_scene_save writes one GeoPackage that holds
 * everything a render needs (GIS layers for the user, exact arrays for the
 * loader) and trs_scene_load reads it back into a scene without rebuilding
 * anything.  The I/O edge of the scene (GDAL/OGR); GDAL errors are captured
 * with a temporary handler and appended to ours.  Layout: terrascene.h,
 * trs_scene_save.  GPL-2.0-or-later. */
#if !defined(_DEFAULT_SOURCE)
#define _DEFAULT_SOURCE 1 /* realpath */
#endif
#include "bvh_io.h"
#include "flatten.h"
#include "io.h"
#include "io_out.h"
#include "scene.h"
#include "scenefile.h"
#include "tin.h"

#include "gdal_lazy.h" /* GDAL's and PROJ's headers; their functions through the table loaded on first use */
#include <pthread.h>
#include <sqlite3.h>

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

/** Files recorded per input at most (a Shapefile has 3-8). */
#define SF_MAX_FILES_PER_INPUT 64
/** Numbers per trs_flatten_part in the <mapping>_parts array. */
#define SF_PART_FIELDS 7
/** SQLite memory-map size while the arrays are read (address space only:
 *  pages are mapped from the file, not copied). */
#define SF_MMAP_BYTES_STR "4294967296"
/** SQLite page size of a scene file (the largest SQLite has). */
#define SF_PAGE_SIZE_STR "65536"
/** Version of the decoded texture pixels a scene file keeps (arrays
 *  texture_<row>_rgba, setting texture_pixels_version): bump it when
 *  reading or compositing a texture (io_image_read,
 *  tex_composite_over_ground) gives other pixels, so that the pixels of
 *  older files are not used (the images are read again instead). */
#define SF_TEXTURE_PIXELS_VERSION 1

static const char *const MAP_NAME[2] = {"flatten", "projection"};



typedef struct sfcap {
    char err[768];
} sfcap;

static void CPL_STDCALL sf_handler(CPLErr cls, CPLErrorNum no, const char *msg)
{
    sfcap *c = CPLGetErrorHandlerUserData();
    (void)no;
    if (c && msg && (cls == CE_Failure || cls == CE_Fatal))
        snprintf(c->err, sizeof c->err, "%s", msg);
}

TRS_API void trs_scene_save_opts_init(trs_scene_save_opts *o)
{
    if (o)
        memset(o, 0, sizeof *o);
}

static int host_is_le(void)
{
    const uint16_t probe = 1;
    return *(const unsigned char *)&probe == 1;
}

/* little-endian <-> host, in place, n elements of @p size bytes */
static void swap_le(void *data, size_t n, size_t size)
{
    unsigned char *p = data;
    size_t i, k;
    if (host_is_le() || size == 1)
        return;
    for (i = 0; i < n; i++, p += size)
        for (k = 0; k < size / 2; k++) {
            unsigned char t = p[k];
            p[k] = p[size - 1 - k];
            p[size - 1 - k] = t;
        }
}

static size_t type_size(const char *t)
{
    if (!strcmp(t, "f64") || !strcmp(t, "i64") || !strcmp(t, "u64"))
        return 8;
    if (!strcmp(t, "i32"))
        return 4;
    if (!strcmp(t, "u8"))
        return 1;
    return 0;
}

/* ======================================================================
 * Input records
 * ==================================================================== */

typedef struct sf_input {
    char *role;
    char *path;    /* absolute */
    int64_t size;
    int64_t mtime_ns;
    char sha[65];
} sf_input;

typedef struct sf_inputs {
    sf_input *v;
    size_t n, cap;
} sf_inputs;

static void inputs_free(sf_inputs *in)
{
    size_t i;
    for (i = 0; i < in->n; i++) {
        trs_mfree(in->v[i].role);
        trs_mfree(in->v[i].path);
    }
    trs_mfree(in->v);
    memset(in, 0, sizeof *in);
}

static int64_t mtime_ns(const struct stat *st)
{
    return (int64_t)st->st_mtim.tv_sec * 1000000000 + (int64_t)st->st_mtim.tv_nsec;
}

/* Record @p file (an existing file) under @p role, once. */
static int inputs_add(trs_ctx *ctx, sf_inputs *in, const char *role, const char *file)
{
    char *abs = realpath(file, NULL), *p;
    struct stat st;
    sf_input *r;
    size_t i;
    int rc;
    if (!abs)
        return trs_err(ctx, TRS_ERR_IO, "scene file: the %s input '%s' cannot be found: %s", role, file,
                       strerror(errno));
    p = trs_strdup(abs);
    free(abs); /* realpath's own allocation */
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    for (i = 0; i < in->n; i++)
        if (!strcmp(in->v[i].path, p)) {
            trs_mfree(p);
            return TRS_OK;
        }
    if (stat(p, &st) != 0 || !S_ISREG(st.st_mode)) {
        rc = trs_err(ctx, TRS_ERR_IO, "scene file: the %s input '%s' is not a readable file", role, p);
        trs_mfree(p);
        return rc;
    }
    if (in->n == in->cap) {
        size_t nc = in->cap ? 2 * in->cap : 8;
        sf_input *nv = trs_reallocarray(in->v, nc, sizeof *nv);
        if (!nv) {
            trs_mfree(p);
            return trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        }
        in->v = nv;
        in->cap = nc;
    }
    r = &in->v[in->n];
    memset(r, 0, sizeof *r);
    r->path = p;
    r->role = trs_strdup(role);
    if (!r->role) {
        trs_mfree(p);
        return trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    }
    r->size = (int64_t)st.st_size;
    r->mtime_ns = mtime_ns(&st);
    in->n++;
    {
        char what[128];
        snprintf(what, sizeof what, "scene file: %s input", role);
        if ((rc = sf_sha256_file(ctx, p, what, r->sha)) != TRS_OK)
            return rc;
    }
    return TRS_OK;
}

/* The files of an input spec "PATH[:LAYER]": every file GDAL lists for the
 * dataset (a Shapefile's parts, side-cars), else the path itself. */
static int inputs_add_spec(trs_ctx *ctx, sf_inputs *in, const char *role, const char *spec)
{
    struct stat st;
    char *path = trs_strdup(spec);
    GDALDatasetH ds;
    char **files;
    int rc = TRS_OK, k;
    if (!path)
        return trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    if (stat(path, &st) != 0) {
        char *c = strrchr(path, ':');
        if (c)
            *c = '\0';
        if (!c || stat(path, &st) != 0) {
            rc = trs_err(ctx, TRS_ERR_IO, "scene file: the %s input '%s' cannot be found", role, spec);
            trs_mfree(path);
            return rc;
        }
    }
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    ds = GDALOpenEx(path, GDAL_OF_VECTOR | GDAL_OF_RASTER | GDAL_OF_READONLY, NULL, NULL, NULL);
    files = ds ? GDALGetFileList(ds) : NULL;
    if (ds)
        GDALClose(ds);
    rc = inputs_add(ctx, in, role, path);
    for (k = 0; rc == TRS_OK && files && files[k] && k < SF_MAX_FILES_PER_INPUT; k++)
        if (stat(files[k], &st) == 0 && S_ISREG(st.st_mode))
            rc = inputs_add(ctx, in, role, files[k]);
    { /* a GeoPackage's (SQLite's) write-ahead log: edits a program holding it open has not written into it yet */
        char wal[PATH_MAX + 8];
        if (rc == TRS_OK && snprintf(wal, sizeof wal, "%s-wal", path) < (int)sizeof wal && stat(wal, &st) == 0 &&
            S_ISREG(st.st_mode) && st.st_size > 0)
            rc = inputs_add(ctx, in, role, wal);
    }
    CSLDestroy(files);
    trs_mfree(path);
    return rc;
}

/* ======================================================================
 * Writing
 * ==================================================================== */

typedef struct sfw {
    trs_ctx *ctx;
    GDALDatasetH ds;
    OGRLayerH set, arr;
    sfcap *cap;
    const char *path;
    int rc;
} sfw;

static OGRLayerH make_table(sfw *w, const char *name, OGRSpatialReferenceH srs, OGRwkbGeometryType g)
{
    OGRLayerH l;
    if (w->rc)
        return NULL;
    l = GDALDatasetCreateLayer(w->ds, name, srs, g, NULL);
    if (!l)
        w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': cannot create table %s: %s", w->path, name,
                        w->cap->err);
    return l;
}

static void make_field(sfw *w, OGRLayerH l, const char *name, OGRFieldType t)
{
    OGRFieldDefnH fd;
    if (w->rc || !l)
        return;
    fd = OGR_Fld_Create(name, t);
    if (OGR_L_CreateField(l, fd, TRUE) != OGRERR_NONE)
        w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': cannot create field %s: %s", w->path, name,
                        w->cap->err);
    OGR_Fld_Destroy(fd);
}

static void put_feature(sfw *w, OGRLayerH l, OGRFeatureH f, const char *what)
{
    if (!w->rc && OGR_L_CreateFeature(l, f) != OGRERR_NONE)
        w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': cannot write %s: %s", w->path, what, w->cap->err);
}

static void put_setting(sfw *w, const char *key, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void put_setting(sfw *w, const char *key, const char *fmt, ...)
{
    char val[2048];
    va_list ap;
    OGRFeatureH f;
    if (w->rc)
        return;
    va_start(ap, fmt);
    vsnprintf(val, sizeof val, fmt, ap);
    va_end(ap);
    f = OGR_F_Create(OGR_L_GetLayerDefn(w->set));
    OGR_F_SetFieldString(f, 0, key);
    OGR_F_SetFieldString(f, 1, val);
    put_feature(w, w->set, f, "a setting");
    OGR_F_Destroy(f);
}

/* A long text value (a CRS's WKT) without the 2 kB cut of put_setting. */
static void put_setting_str(sfw *w, const char *key, const char *val)
{
    OGRFeatureH f;
    if (w->rc)
        return;
    f = OGR_F_Create(OGR_L_GetLayerDefn(w->set));
    OGR_F_SetFieldString(f, 0, key);
    OGR_F_SetFieldString(f, 1, val ? val : "");
    put_feature(w, w->set, f, "a setting");
    OGR_F_Destroy(f);
}

static void put_array(sfw *w, const char *name, const char *type, const void *data, size_t count)
{
    size_t es = type_size(type), bytes = es * count;
    void *le = NULL;
    const void *src = data;
    OGRFeatureH f;
    if (w->rc)
        return;
    if (bytes / (es ? es : 1) != count || bytes > (size_t)INT_MAX) {
        w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': array %s of %zu values is too large for one "
                                            "GeoPackage value (2 GB)", w->path, name, count);
        return;
    }
    if (!host_is_le() && es > 1 && bytes) {
        le = trs_malloc(bytes);
        if (!le) {
            w->rc = trs_err(w->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            return;
        }
        memcpy(le, data, bytes);
        swap_le(le, count, es);
        src = le;
    }
    f = OGR_F_Create(OGR_L_GetLayerDefn(w->arr));
    OGR_F_SetFieldString(f, 0, name);
    OGR_F_SetFieldString(f, 1, type);
    OGR_F_SetFieldInteger64(f, 2, (GIntBig)count);
    OGR_F_SetFieldBinary(f, 3, (int)bytes, bytes ? src : (const void *)"");
    put_feature(w, w->arr, f, name);
    OGR_F_Destroy(f);
    { /* its checksum (setting hash_<name>): render --scene refuses a damaged array */
        char key[96];
        snprintf(key, sizeof key, "hash_%s", name);
        put_setting(w, key, "%016llx", (unsigned long long)trs_hash64(0, src, bytes));
    }
    trs_mfree(le);
}

static const char *const RESERVED_PARCEL_FIELDS[] = {"parcel_fid", "vegetation", "texture_id", "texture", "fid",
                                                     "geom", NULL};

static void parcel_area_field(const char *veg, char *buf, size_t n)
{
    int k;
    for (k = 0; RESERVED_PARCEL_FIELDS[k]; k++)
        if (!strcasecmp(veg, RESERVED_PARCEL_FIELDS[k])) {
            snprintf(buf, n, "area_%s", veg);
            return;
        }
    snprintf(buf, n, "%s", veg);
}

/* vegetation and texture path of parcel p (NULL when not selected) */
static void parcel_choice(const trs_scene *s, int32_t p, const char **veg, const char **tex, int64_t *tex_id)
{
    *veg = *tex = NULL;
    *tex_id = -1;
    if (!s->selected || !s->parcel_tex)
        return;
    if (p < 0) { /* outside: the unused type's texture, as tin -o writes it */
        const char *ut = s->unused_type ? s->unused_type : "unused";
        size_t k;
        for (k = 0; k < s->ntex; k++)
            if (!strcmp(s->tex_veg[k], ut)) {
                *tex = s->tex_path[k];
                *tex_id = s->tex_id[k];
                break;
            }
        return;
    }
    if (s->parcel_veg && s->parcel_veg[p] >= 0 && (size_t)s->parcel_veg[p] < s->nveg)
        *veg = s->veg_names[s->parcel_veg[p]];
    else
        *veg = s->unused_type;
    if (s->parcel_tex[p] >= 0 && (size_t)s->parcel_tex[p] < s->ntex) {
        *tex = s->tex_path[s->parcel_tex[p]];
        *tex_id = s->tex_id[s->parcel_tex[p]];
    }
}

static void write_parcels_layer(sfw *w, const trs_scene *s, OGRSpatialReferenceH srs)
{
    OGRLayerH l = make_table(w, "parcels", srs, wkbMultiPolygon);
    OGRFeatureDefnH defn;
    size_t p, r = 0, v;
    char fname[300];
    make_field(w, l, "parcel_fid", OFTInteger64);
    for (v = 0; v < s->nveg; v++) {
        parcel_area_field(s->veg_names[v], fname, sizeof fname);
        make_field(w, l, fname, OFTReal);
    }
    make_field(w, l, "vegetation", OFTString);
    make_field(w, l, "texture_id", OFTInteger64);
    make_field(w, l, "texture", OFTString);
    if (w->rc)
        return;
    defn = OGR_L_GetLayerDefn(l);
    for (p = 0; p < s->nparcels && !w->rc; p++) {
        OGRFeatureH f = OGR_F_Create(defn);
        OGRGeometryH mp = OGR_G_CreateGeometry(wkbMultiPolygon), poly = NULL;
        int32_t part = -1;
        const char *veg, *tex;
        int64_t tid;
        OGR_F_SetFieldInteger64(f, 0, (GIntBig)s->fid[p]);
        for (v = 0; v < s->nveg; v++) {
            double a = s->areas[p * s->nveg + v];
            if (isnan(a))
                OGR_F_SetFieldNull(f, 1 + (int)v);
            else
                OGR_F_SetFieldDouble(f, 1 + (int)v, a);
        }
        parcel_choice(s, (int32_t)p, &veg, &tex, &tid);
        if (veg)
            OGR_F_SetFieldString(f, 1 + (int)s->nveg, veg);
        if (tid >= 0 || tex)
            OGR_F_SetFieldInteger64(f, 2 + (int)s->nveg, (GIntBig)tid);
        if (tex)
            OGR_F_SetFieldString(f, 3 + (int)s->nveg, tex);
        /* rings are stored parcel by parcel, each part's outer ring first */
        while (r < s->nrings && s->ring_parcel[r] < (int32_t)p)
            r++;
        for (; r < s->nrings && s->ring_parcel[r] == (int32_t)p; r++) {
            OGRGeometryH ring = OGR_G_CreateGeometry(wkbLinearRing);
            size_t a = s->ring_off[r], b = s->ring_off[r + 1], q;
            if (s->ring_part[r] != part || !poly) {
                if (poly)
                    OGR_G_AddGeometryDirectly(mp, poly);
                poly = OGR_G_CreateGeometry(wkbPolygon);
                part = s->ring_part[r];
            }
            for (q = a; q <= b && b > a; q++) {
                size_t k = q < b ? q : a;
                OGR_G_AddPoint_2D(ring, s->ring_xy[2 * k] + s->origin[0], s->ring_xy[2 * k + 1] + s->origin[1]);
            }
            OGR_G_AddGeometryDirectly(poly, ring);
        }
        if (poly)
            OGR_G_AddGeometryDirectly(mp, poly);
        OGR_F_SetGeometryDirectly(f, mp);
        put_feature(w, l, f, "a parcel");
        OGR_F_Destroy(f);
    }
}

static void write_tin_layer(sfw *w, const trs_scene *s, OGRSpatialReferenceH srs)
{
    const tin_mesh *m = s->tin;
    char **lopt = CSLSetNameValue(NULL, "SPATIAL_INDEX", "NO"); /* made at the end, in one statement */
    OGRLayerH l = w->rc ? NULL : GDALDatasetCreateLayer(w->ds, "tin", srs, wkbPolygon25D, lopt);
    OGRFeatureDefnH defn;
    OGRFeatureH f;
    OGRGeometryH ring;
    int mth, k, iuv[2] = {-1, -1}, ipart[2] = {-1, -1};
    size_t t;
    CSLDestroy(lopt);
    if (!l && !w->rc)
        w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': cannot create table tin: %s", w->path, w->cap->err);
    make_field(w, l, "parcel_fid", OFTInteger64);
    make_field(w, l, "vegetation", OFTString);
    make_field(w, l, "texture", OFTString);
    for (mth = 0; mth < 2; mth++) {
        char nm[64];
        if (!s->uv[mth])
            continue;
        for (k = 0; k < 6; k++) {
            snprintf(nm, sizeof nm, "%s_%c%d", MAP_NAME[mth], k % 2 ? 'v' : 'u', k / 2);
            make_field(w, l, nm, OFTReal);
        }
        snprintf(nm, sizeof nm, "%s_part", MAP_NAME[mth]);
        make_field(w, l, nm, OFTInteger);
    }
    if (w->rc)
        return;
    defn = OGR_L_GetLayerDefn(l);
    for (mth = 0, k = 3; mth < 2; mth++)
        if (s->uv[mth]) {
            iuv[mth] = k;
            ipart[mth] = k + 6;
            k += 7;
        }
    f = OGR_F_Create(defn);
    {
        OGRGeometryH poly = OGR_G_CreateGeometry(wkbPolygon25D);
        ring = OGR_G_CreateGeometry(wkbLinearRing);
        for (k = 0; k <= 3; k++)
            OGR_G_AddPoint(ring, 0, 0, 0);
        OGR_G_AddGeometryDirectly(poly, ring);
        OGR_F_SetGeometryDirectly(f, poly);
        ring = OGR_G_GetGeometryRef(OGR_F_GetGeometryRef(f), 0);
    }
    for (t = 0; t < m->nt && !w->rc; t++) {
        int32_t p = m->tri_parcel[t];
        const char *veg, *tex;
        int64_t tid;
        for (k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (size_t)(k % 3)];
            OGR_G_SetPoint(ring, k, v[0] + s->origin[0], v[1] + s->origin[1], v[2] + s->origin[2]);
        }
        OGR_F_SetFID(f, (GIntBig)t + 1);
        if (p >= 0)
            OGR_F_SetFieldInteger64(f, 0, (GIntBig)s->fid[p]);
        else
            OGR_F_SetFieldNull(f, 0);
        parcel_choice(s, p, &veg, &tex, &tid);
        if (veg)
            OGR_F_SetFieldString(f, 1, veg);
        else
            OGR_F_SetFieldNull(f, 1);
        if (tex)
            OGR_F_SetFieldString(f, 2, tex);
        else
            OGR_F_SetFieldNull(f, 2);
        for (mth = 0; mth < 2; mth++) {
            if (iuv[mth] < 0)
                continue;
            if (p < 0) {
                for (k = 0; k < 7; k++)
                    OGR_F_SetFieldNull(f, iuv[mth] + k);
                continue;
            }
            for (k = 0; k < 6; k++)
                OGR_F_SetFieldDouble(f, iuv[mth] + k, s->uv[mth]->uv[6 * t + (size_t)k]);
            OGR_F_SetFieldInteger(f, ipart[mth], s->uv[mth]->tri_component[t]);
        }
        put_feature(w, l, f, "a triangle");
    }
    OGR_F_Destroy(f);
    if (!w->rc) { /* the R-tree from the whole table at once */
        const char *g = OGR_L_GetGeometryColumn(l);
        char sql[256];
        OGRLayerH res;
        snprintf(sql, sizeof sql, "SELECT CreateSpatialIndex('tin', '%s')", g && *g ? g : "geom");
        CPLErrorReset();
        res = GDALDatasetExecuteSQL(w->ds, sql, NULL, NULL);
        if (res)
            GDALDatasetReleaseResultSet(w->ds, res);
        if (CPLGetLastErrorType() >= CE_Failure)
            w->rc = trs_err(w->ctx, TRS_ERR_IO, "scene file '%s': cannot index table tin: %s", w->path, w->cap->err);
    }
}

static void write_arrays(sfw *w, const trs_scene *s)
{
    const tin_mesh *m = s->tin;
    size_t npts = s->nrings ? s->ring_off[s->nrings] : 0;
    int mth;
    put_array(w, "origin", "f64", s->origin, 3);
    put_array(w, "pextent", "f64", s->pextent, 4);
    put_array(w, "crs_centre", "f64", s->crs_centre, 2);
    put_array(w, "parcel_fid", "i64", s->fid, s->nparcels);
    put_array(w, "areas", "f64", s->areas, s->nparcels * s->nveg);
    {
        uint64_t *off = trs_mallocarray(s->nrings + 1, sizeof *off);
        size_t r;
        if (!off) {
            w->rc = w->rc ? w->rc : trs_err(w->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            return;
        }
        for (r = 0; r <= s->nrings; r++)
            off[r] = s->nrings ? (uint64_t)s->ring_off[r] : 0;
        put_array(w, "ring_off", "u64", off, s->nrings + 1);
        trs_mfree(off);
    }
    put_array(w, "ring_xy", "f64", s->ring_xy, 2 * npts);
    put_array(w, "ring_z", "f64", s->ring_z, s->ring_z ? npts : 0);
    put_array(w, "ring_parcel", "i32", s->ring_parcel, s->nrings);
    put_array(w, "ring_part", "i32", s->ring_part, s->nrings);
    put_array(w, "ring_hole", "u8", s->ring_hole, s->nrings);
    put_array(w, "tin_xyz", "f64", m->xyz, 3 * m->nv);
    put_array(w, "tin_tri", "i32", m->tri, 3 * m->nt);
    put_array(w, "tin_tri_parcel", "i32", m->tri_parcel, m->nt);
    if (s->tri_veg) /* mixed-crop strips: per triangle its strip's vegetation field */
        put_array(w, "tin_tri_veg", "i32", s->tri_veg, m->nt);
    {
        uint64_t *st = trs_mallocarray(m->nparcels + 2, sizeof *st);
        size_t p;
        if (!st) {
            w->rc = w->rc ? w->rc : trs_err(w->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            return;
        }
        for (p = 0; p < m->nparcels + 2; p++)
            st[p] = (uint64_t)m->parcel_tri_start[p];
        put_array(w, "tin_parcel_tri_start", "u64", st, m->nparcels + 2);
        trs_mfree(st);
    }
    if (s->selected) {
        put_array(w, "parcel_tex", "i32", s->parcel_tex, s->nparcels);
        put_array(w, "parcel_veg", "i32", s->parcel_veg, s->parcel_veg ? s->nparcels : 0);
    }
    for (mth = 0; mth < 2; mth++) {
        const flat_result *fr = s->uv[mth];
        char nm[64];
        size_t np, i;
        uint64_t *ps;
        double *pv;
        if (!fr)
            continue;
        np = fr->part_start ? fr->part_start[m->nparcels] : 0;
        snprintf(nm, sizeof nm, "%s_uv", MAP_NAME[mth]);
        put_array(w, nm, "f64", fr->uv, 6 * fr->nt);
        snprintf(nm, sizeof nm, "%s_component", MAP_NAME[mth]);
        put_array(w, nm, "i32", fr->tri_component, fr->tri_component ? fr->nt : 0);
        ps = trs_mallocarray(m->nparcels + 1, sizeof *ps);
        pv = trs_mallocarray(SF_PART_FIELDS * np + 1, sizeof *pv);
        if (!ps || !pv) {
            trs_mfree(ps);
            trs_mfree(pv);
            w->rc = w->rc ? w->rc : trs_err(w->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            return;
        }
        for (i = 0; i <= m->nparcels; i++)
            ps[i] = fr->part_start ? (uint64_t)fr->part_start[i] : 0;
        for (i = 0; i < np; i++) {
            const trs_flatten_part *q = &fr->parts[i];
            double *o = pv + SF_PART_FIELDS * i;
            o[0] = q->iterations;
            o[1] = q->converged;
            o[2] = q->energy;
            o[3] = q->energy_start;
            o[4] = q->start;
            o[5] = q->guard;
            o[6] = (double)q->triangles;
        }
        snprintf(nm, sizeof nm, "%s_part_start", MAP_NAME[mth]);
        put_array(w, nm, "u64", ps, fr->part_start ? m->nparcels + 1 : 0);
        snprintf(nm, sizeof nm, "%s_parts", MAP_NAME[mth]);
        put_array(w, nm, "f64", pv, SF_PART_FIELDS * np);
        trs_mfree(ps);
        trs_mfree(pv);
    }
}

/* The decoded, composited pixels of every texture row a render reads, so
 * that `render --scene` decodes no image (and loads no image module): per
 * row the array texture_<row>_rgba and the settings texture_<row>_pixels
 * (width, height, texels, clear, partial: the alpha counts of its warning)
 * and texture_<row>_source (the image's input record).  An image that
 * cannot be read is left out (the render reads it and says why). */
static void write_texture_pixels(sfw *w, const trs_scene *s)
{
    uint8_t *need;
    size_t i;
    if (w->rc || !s->ntex)
        return;
    need = trs_calloc(s->ntex, 1);
    if (!need) {
        w->rc = trs_err(w->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        return;
    }
    scene_texture_rows_needed(s, need);
    put_setting(w, "texture_pixels_version", "%d", SF_TEXTURE_PIXELS_VERSION);
    for (i = 0; i < s->ntex && !w->rc; i++) {
        trs_image im;
        tex_alpha_stats st;
        char nm[64], *abs;
        if (!need[i] || !s->tex_path[i] || !(abs = realpath(s->tex_path[i], NULL)))
            continue;
        memset(&im, 0, sizeof im);
        if (io_image_read(w->ctx, s->tex_path[i], &im) == TRS_OK && tex_composite_over_ground(&im, &st) == TRS_OK) {
            snprintf(nm, sizeof nm, "texture_%zu_rgba", i);
            put_array(w, nm, "u8", im.rgba, (size_t)im.w * (size_t)im.h * 4);
            snprintf(nm, sizeof nm, "texture_%zu_pixels", i);
            put_setting(w, nm, "%d,%d,%zu,%zu,%zu", im.w, im.h, st.texels, st.clear, st.partial);
            snprintf(nm, sizeof nm, "texture_%zu_source", i);
            put_setting_str(w, nm, abs);
        }
        trs_image_clear(&im);
        free(abs); /* realpath's own allocation */
    }
    trs_mfree(need);
}

/** Exaggeration of the render BVH a scene file keeps (the default render's). */
#define SF_BVH_EXAGGERATION 1.0

/* What the render BVH is built from: the TIN's vertices and triangles and
 * the exaggeration (bvh_io's source hash). */
static uint64_t bvh_source(const tin_mesh *m, double exag)
{
    uint64_t h = trs_hash64(0, m->xyz, 3 * m->nv * sizeof *m->xyz);
    h = trs_hash64(h, m->tri, 3 * m->nt * sizeof *m->tri);
    return trs_hash64(h, &exag, sizeof exag);
}

/* The render BVH for exaggeration 1 (array render_bvh, bvh_io.c's bytes),
 * so that `render --scene` does not build it; left out when it would not
 * fit one GeoPackage value. */
static void write_bvh(sfw *w, const trs_scene *s)
{
    const bvh *b;
    bvh *owned = NULL;
    void *blob = NULL;
    size_t n = 0;
    if (w->rc || !s->tin || !s->tin->nt)
        return;
    if ((w->rc = scene_render_bvh(w->ctx, s, SF_BVH_EXAGGERATION, &b, &owned)) != TRS_OK)
        return;
    w->rc = bvh_io_serialise(w->ctx, b, bvh_source(s->tin, SF_BVH_EXAGGERATION), &blob, &n);
    bvh_destroy(owned);
    if (!w->rc && n <= (size_t)INT_MAX) {
        put_array(w, "render_bvh", "u8", blob, n);
        put_setting(w, "render_bvh_exaggeration", "%.17g", SF_BVH_EXAGGERATION);
    }
    trs_mfree(blob);
}

static void write_settings(sfw *w, const trs_scene *s, const trs_scene_save_opts *o)
{
    size_t v;
    int mth;
    put_setting(w, "format_version", "%d", SF_FORMAT_VERSION);
    put_setting(w, "terrascene_version", "%s", TRS_VERSION_STRING);
    put_setting_str(w, "crs", s->crs);
    put_setting(w, "crs_choice", "%d", s->crs_choice);
    put_setting(w, "crs_reason", "%s", s->crs_reason ? s->crs_reason : "");
    put_setting_str(w, "crs_parcels", s->crs_parcels);
    put_setting(w, "crs_scale", "%.17g", s->crs_scale);
    put_setting(w, "crs_parcels_scale", "%.17g", s->crs_parcels_scale);
    put_setting(w, "origin", "%.17g,%.17g,%.17g", s->origin[0], s->origin[1], s->origin[2]);
    put_setting(w, "z_scale", "%.17g", s->opts.z_scale);
    put_setting(w, "parcels", "%zu", s->nparcels);
    put_setting(w, "parts", "%zu", s->nparts);
    put_setting(w, "vegetation_fields", "%zu", s->nveg);
    for (v = 0; v < s->nveg; v++) {
        char key[64];
        snprintf(key, sizeof key, "vegetation_%zu", v);
        put_setting_str(w, key, s->veg_names[v]);
    }
    put_setting(w, "tin_vertices", "%zu", s->tin->nv);
    put_setting(w, "tin_triangles", "%zu", s->tin->nt);
    put_setting(w, "tin_vertices_from_points", "%zu", s->tin->nv_points);
    put_setting(w, "selected", "%d", s->selected ? 1 : 0);
    put_setting_str(w, "unused_type", s->unused_type ? s->unused_type : "");
    put_setting(w, "mappings", "%s%s%s", s->uv[0] ? "flatten" : "", s->uv[0] && s->uv[1] ? "," : "",
                s->uv[1] ? "projection" : "");
    for (mth = 0; mth < 2; mth++) {
        const flat_result *fr = s->uv[mth];
        char key[64];
        if (!fr)
            continue;
        snprintf(key, sizeof key, "%s_scale", MAP_NAME[mth]);
        put_setting(w, key, "%s", fr->opts.scale == TRS_SCALE_METRIC ? "metric" : "fit");
        snprintf(key, sizeof key, "%s_metres_per_repeat", MAP_NAME[mth]);
        put_setting(w, key, "%.17g", fr->opts.metres_per_repeat);
        snprintf(key, sizeof key, "%s_refine", MAP_NAME[mth]);
        put_setting(w, key, "%d", fr->opts.refine);
        snprintf(key, sizeof key, "%s_landmarks", MAP_NAME[mth]);
        put_setting(w, key, "%zu", fr->opts.landmarks);
    }
    if (o && o->settings) { /* the caller's lines, as "build.KEY" */
        const char *p = o->settings;
        while (*p && !w->rc) {
            const char *e = strchr(p, '\n'), *eq;
            size_t n = e ? (size_t)(e - p) : strlen(p);
            char key[256], val[2048];
            eq = memchr(p, '=', n);
            if (eq && eq > p) {
                size_t kn = (size_t)(eq - p), vn = n - kn - 1;
                snprintf(key, sizeof key, "build.%.*s", (int)TRS_MIN(kn, (size_t)200), p);
                snprintf(val, sizeof val, "%.*s", (int)TRS_MIN(vn, sizeof val - 1), eq + 1);
                put_setting_str(w, key, val);
            }
            p += n;
            if (*p == '\n')
                p++;
        }
    }
}

TRS_API int trs_scene_save(trs_ctx *ctx, const trs_scene *s, const char *path, const trs_scene_save_opts *o)
{
    sfcap cap = {""};
    sf_inputs in = {0};
    io_out out;
    sfw w;
    GDALDriverH drv;
    OGRSpatialReferenceH srs = NULL;
    const char **inpaths = NULL;
    size_t i;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !path || !*path)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_save: NULL argument");
    if (s->from_mesh)
        return trs_err(ctx, TRS_ERR_MISUSE, "scene file '%s': a scene made from a mesh cannot be saved", path);
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "scene file '%s': build the TIN first (trs_scene_run)", path);
    if (o && o->ninputs && !o->inputs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_save: ninputs without inputs");
    rc = io_gdal_need(ctx, "scene file '%s'", path); /* GDAL writes the GeoPackage */
    if (rc)
        return rc;
    /* the input records (content hashes) before anything is written */
    CPLPushErrorHandlerEx(sf_handler, &cap);
    rc = TRS_OK;
    for (i = 0; o && i < o->ninputs && rc == TRS_OK; i++)
        if (o->inputs[i])
            rc = inputs_add_spec(ctx, &in, o->input_roles && o->input_roles[i] ? o->input_roles[i] : "input",
                                 o->inputs[i]);
    for (i = 0; i < s->ntex && rc == TRS_OK; i++)
        if (s->tex_path[i]) {
            struct stat st;
            if (stat(s->tex_path[i], &st) == 0)
                rc = inputs_add(ctx, &in, "texture image", s->tex_path[i]);
        }
    if (rc == TRS_OK && in.n) {
        inpaths = trs_calloc(in.n, sizeof *inpaths);
        if (!inpaths)
            rc = trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        for (i = 0; inpaths && i < in.n; i++)
            inpaths[i] = in.v[i].path;
    }
    if (rc == TRS_OK)
        rc = io_out_begin(ctx, "scene file", path, inpaths, in.n, &out);
    trs_mfree(inpaths);
    if (rc != TRS_OK) {
        CPLPopErrorHandler();
        inputs_free(&in);
        return rc;
    }
    memset(&w, 0, sizeof w);
    w.ctx = ctx;
    w.cap = &cap;
    w.path = path;
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    drv = GDALGetDriverByName("GPKG");
    if (!drv)
        w.rc = trs_err(ctx, TRS_ERR_IO, "scene file: GDAL has no GPKG driver");
    else {
        /* 64 kB database pages: a large array is a chain of 16 times fewer
         * overflow pages for the load to walk (a fifth of a 570k-triangle
         * scene's load) */
        char *old = CPLGetThreadLocalConfigOption("OGR_SQLITE_PRAGMA", NULL)
                        ? CPLStrdup(CPLGetThreadLocalConfigOption("OGR_SQLITE_PRAGMA", NULL))
                        : NULL;
        CPLSetThreadLocalConfigOption("OGR_SQLITE_PRAGMA", "page_size=" SF_PAGE_SIZE_STR);
        w.ds = GDALCreate(drv, out.tmp, 0, 0, 0, GDT_Unknown, NULL);
        CPLSetThreadLocalConfigOption("OGR_SQLITE_PRAGMA", old);
        CPLFree(old);
        if (!w.ds)
            w.rc = trs_err(ctx, TRS_ERR_IO, "scene file '%s': cannot create it: %s", path, cap.err);
    }
    if (!w.rc && s->crs && s->crs[0]) {
        srs = OSRNewSpatialReference(NULL);
        if (OSRSetFromUserInput(srs, s->crs) != OGRERR_NONE) {
            OSRDestroySpatialReference(srs);
            srs = NULL;
        } else {
            OSRSetAxisMappingStrategy(srs, OAMS_TRADITIONAL_GIS_ORDER);
        }
    }
    if (!w.rc && GDALDatasetStartTransaction(w.ds, FALSE) != OGRERR_NONE)
        w.rc = trs_err(ctx, TRS_ERR_IO, "scene file '%s': cannot start a transaction: %s", path, cap.err);
    /* attribute tables */
    w.set = make_table(&w, "terrascene_settings", NULL, wkbNone);
    make_field(&w, w.set, "key", OFTString);
    make_field(&w, w.set, "value", OFTString);
    w.arr = make_table(&w, "terrascene_arrays", NULL, wkbNone);
    make_field(&w, w.arr, "name", OFTString);
    make_field(&w, w.arr, "type", OFTString);
    make_field(&w, w.arr, "count", OFTInteger64);
    make_field(&w, w.arr, "data", OFTBinary);
    {
        OGRLayerH l = make_table(&w, "terrascene_inputs", NULL, wkbNone);
        make_field(&w, l, "role", OFTString);
        make_field(&w, l, "path", OFTString);
        make_field(&w, l, "size", OFTInteger64);
        make_field(&w, l, "mtime_ns", OFTInteger64);
        make_field(&w, l, "sha256", OFTString);
        for (i = 0; i < in.n && !w.rc; i++) {
            OGRFeatureH f = OGR_F_Create(OGR_L_GetLayerDefn(l));
            OGR_F_SetFieldString(f, 0, in.v[i].role);
            OGR_F_SetFieldString(f, 1, in.v[i].path);
            OGR_F_SetFieldInteger64(f, 2, (GIntBig)in.v[i].size);
            OGR_F_SetFieldInteger64(f, 3, (GIntBig)in.v[i].mtime_ns);
            OGR_F_SetFieldString(f, 4, in.v[i].sha);
            put_feature(&w, l, f, "an input record");
            OGR_F_Destroy(f);
        }
    }
    {
        OGRLayerH l = make_table(&w, "textures", NULL, wkbNone);
        make_field(&w, l, "id", OFTInteger64);
        make_field(&w, l, "vegetation", OFTString);
        make_field(&w, l, "path", OFTString);
        for (i = 0; i < s->ntex && !w.rc; i++) {
            OGRFeatureH f = OGR_F_Create(OGR_L_GetLayerDefn(l));
            OGR_F_SetFieldInteger64(f, 0, (GIntBig)s->tex_id[i]);
            OGR_F_SetFieldString(f, 1, s->tex_veg[i]);
            OGR_F_SetFieldString(f, 2, s->tex_path[i]);
            put_feature(&w, l, f, "a texture row");
            OGR_F_Destroy(f);
        }
    }
    write_settings(&w, s, o);
    write_arrays(&w, s);
    write_texture_pixels(&w, s);
    write_bvh(&w, s);
    write_parcels_layer(&w, s, srs);
    write_tin_layer(&w, s, srs);
    if (!w.rc && GDALDatasetCommitTransaction(w.ds) != OGRERR_NONE)
        w.rc = trs_err(ctx, TRS_ERR_IO, "scene file '%s': commit failed: %s", path, cap.err);
    if (w.ds) {
        cap.err[0] = '\0';
        GDALClose(w.ds);
        if (cap.err[0] && !w.rc)
            w.rc = trs_err(ctx, TRS_ERR_IO, "scene file '%s': writing failed: %s", path, cap.err);
    }
    if (srs)
        OSRDestroySpatialReference(srs);
    CPLPopErrorHandler();
    inputs_free(&in);
    if (w.rc) {
        io_out_abort(&out);
        return w.rc;
    }
    return io_out_commit(ctx, &out, -1);
}

/* ======================================================================
 * Reading
 * ==================================================================== */

typedef struct sf_arr {
    char *name;
    size_t count, esize;
    void *data; /* host order, trs_malloc'd; NULL when count is 0 or deferred */
    int64_t rowid;
    int deferred; /* not read by read_arrays (render_bvh: load_bvh reads it in place) */
    int hashed;   /* hash is trs_hash64 of the bytes as stored, taken by the thread that read them */
    uint64_t hash;
} sf_arr;

typedef struct sfr {
    trs_ctx *ctx;
    const char *path;
    char **key, **val;
    size_t nset;
    sf_arr *arr;
    size_t narr;
    char **tex_fresh; /* texture images whose input record still holds (absolute paths) */
    size_t ntex_fresh;
    sqlite3 *db;      /* the file, read-only (a GeoPackage is an SQLite database) */
    struct stat id;   /* the file db opened (st_dev, st_ino), id_ok when known: a reader
                         thread's own connection must open the same file */
    int id_ok;
} sfr;

static void sfr_free(sfr *r)
{
    size_t i;
    for (i = 0; i < r->nset; i++) {
        trs_mfree(r->key[i]);
        trs_mfree(r->val[i]);
    }
    trs_mfree(r->key);
    trs_mfree(r->val);
    for (i = 0; i < r->narr; i++) {
        trs_mfree(r->arr[i].name);
        trs_mfree(r->arr[i].data);
    }
    trs_mfree(r->arr);
    for (i = 0; i < r->ntex_fresh; i++)
        trs_mfree(r->tex_fresh[i]);
    trs_mfree(r->tex_fresh);
    sqlite3_close(r->db);
    r->db = NULL;
}

static const char *col_text(sqlite3_stmt *st, int i)
{
    const char *t = (const char *)sqlite3_column_text(st, i);
    return t ? t : "";
}

/* A statement over one of the tables trs_scene_save wrote through OGR; a
 * missing table: TRS_ERR_IO naming it (or @p missing's message). */
static int sq_prepare(sfr *r, const char *sql, const char *table, sqlite3_stmt **st)
{
    if (sqlite3_prepare_v2(r->db, sql, -1, st, NULL) == SQLITE_OK)
        return TRS_OK;
    *st = NULL;
    if (sqlite3_errcode(r->db) == SQLITE_NOTADB)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': cannot open it as a GeoPackage: %s", r->path,
                       sqlite3_errmsg(r->db));
    return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table %s cannot be read (%s): the file is damaged", r->path,
                   table, sqlite3_errmsg(r->db));
}

static int sq_table_exists(sfr *r, const char *table, int *exists)
{
    sqlite3_stmt *st = NULL;
    int rc = sq_prepare(r, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?", "sqlite_master", &st);
    if (rc)
        return rc;
    sqlite3_bind_text(st, 1, table, -1, SQLITE_STATIC);
    rc = sqlite3_step(st);
    *exists = rc == SQLITE_ROW;
    sqlite3_finalize(st);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': cannot open it as a GeoPackage: %s", r->path,
                       sqlite3_errmsg(r->db));
    return TRS_OK;
}

/* Open the file with SQLite alone (no GDAL driver registration, no CRS
 * lookups in PROJ's database: a third of a small scene's load). */
static int sq_open(sfr *r)
{
    if (sqlite3_open_v2(r->path, &r->db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        int rc = trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': cannot open it as a GeoPackage: %s", r->path,
                         r->db ? sqlite3_errmsg(r->db) : "out of memory");
        sqlite3_close(r->db);
        r->db = NULL;
        return rc;
    }
    /* pages straight from the file mapping: no read() copy per page */
    sqlite3_exec(r->db, "PRAGMA mmap_size = " SF_MMAP_BYTES_STR, NULL, NULL, NULL);
    r->id_ok = stat(r->path, &r->id) == 0;
    return TRS_OK;
}

static const char *setting(const sfr *r, const char *key)
{
    size_t i;
    for (i = 0; i < r->nset; i++)
        if (!strcmp(r->key[i], key))
            return r->val[i];
    return NULL;
}

static int setting_num(sfr *r, const char *key, double *out)
{
    const char *v = setting(r, key);
    char *end;
    if (!v)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': setting %s is missing", r->path, key);
    *out = strtod(v, &end);
    if (end == v || *end)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': setting %s = '%s' is not a number", r->path, key, v);
    return TRS_OK;
}

static int setting_size(sfr *r, const char *key, size_t *out)
{
    double d;
    int rc = setting_num(r, key, &d);
    if (rc)
        return rc;
    if (!(d >= 0 && d <= 9e15) || d != floor(d))
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': setting %s = %g is not a count", r->path, key, d);
    *out = (size_t)d;
    return TRS_OK;
}

/* The array @p name of @p count values of @p type, taken out of the reader
 * (the caller owns *out; NULL for count 0).  Missing or of another shape:
 * TRS_ERR_IO naming it. */
static int take(sfr *r, const char *name, const char *type, size_t count, void **out)
{
    size_t i;
    *out = NULL;
    for (i = 0; i < r->narr; i++)
        if (!strcmp(r->arr[i].name, name)) {
            if (r->arr[i].esize != type_size(type) || r->arr[i].count != count)
                return trs_err(r->ctx, TRS_ERR_IO,
                               "scene file '%s': array %s holds %zu values of %zu bytes, expected %zu of %s: the "
                               "file is damaged",
                               r->path, name, r->arr[i].count, r->arr[i].esize, count, type);
            *out = r->arr[i].data; /* NULL for an empty array */
            r->arr[i].data = NULL;
            return TRS_OK;
        }
    return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': array %s is missing: the file is damaged", r->path, name);
}

static int has_array(const sfr *r, const char *name)
{
    size_t i;
    for (i = 0; i < r->narr; i++)
        if (!strcmp(r->arr[i].name, name))
            return 1;
    return 0;
}

static int read_settings(sfr *r)
{
    sqlite3_stmt *st = NULL;
    size_t cap = 0;
    int rc, q, exists = 0;
    if ((rc = sq_table_exists(r, "terrascene_settings", &exists)))
        return rc;
    if (!exists)
        return trs_err(r->ctx, TRS_ERR_IO, "'%s' is not a terrascene scene file (no table terrascene_settings; "
                                           "write one with terrascene build)", r->path);
    if ((rc = sq_prepare(r, "SELECT key, value FROM terrascene_settings ORDER BY fid", "terrascene_settings", &st)))
        return rc;
    while ((q = sqlite3_step(st)) == SQLITE_ROW) {
        if (r->nset == cap) {
            size_t nc = cap ? 2 * cap : 64;
            char **nk = trs_reallocarray(r->key, nc, sizeof *nk), **nv;
            if (nk)
                r->key = nk;
            nv = nk ? trs_reallocarray(r->val, nc, sizeof *nv) : NULL;
            if (nv)
                r->val = nv;
            if (!nk || !nv) {
                sqlite3_finalize(st);
                return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            }
            cap = nc;
        }
        r->key[r->nset] = trs_strdup(col_text(st, 0));
        r->val[r->nset] = trs_strdup(col_text(st, 1));
        if (!r->key[r->nset] || !r->val[r->nset]) {
            trs_mfree(r->key[r->nset]);
            trs_mfree(r->val[r->nset]);
            sqlite3_finalize(st);
            return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        }
        r->nset++;
    }
    sqlite3_finalize(st);
    if (q != SQLITE_DONE)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table terrascene_settings cannot be read: %s", r->path,
                       sqlite3_errmsg(r->db));
    return TRS_OK;
}

/** Bytes of arrays from which a second thread reads about half of them. */
#define SF_SPLIT_READ_BYTES ((size_t)2 << 20)

/* One array's blob into its buffer (sqlite3_blob_read in pieces of at most
 * 1 GB, its int), host order; 0, or -1 with the SQLite message in @p msg. */
static int read_blob_into(sqlite3 *db, sf_arr *a, size_t nb, char *msg, size_t msgsize)
{
    sqlite3_blob *b = NULL;
    size_t k;
    int bad = 0;
    if (sqlite3_blob_open(db, "main", "terrascene_arrays", "data", (sqlite3_int64)a->rowid, 0, &b) != SQLITE_OK)
        bad = 1;
    for (k = 0; !bad && k < nb;) {
        size_t n = TRS_MIN(nb - k, (size_t)1 << 30);
        if (sqlite3_blob_read(b, (char *)a->data + k, (int)n, (int)k) != SQLITE_OK)
            bad = 1;
        k += n;
    }
    if (bad)
        snprintf(msg, msgsize, "%s", sqlite3_errmsg(db));
    sqlite3_blob_close(b);
    if (!bad) { /* the checksum here, on the reading thread, while the bytes are fresh */
        a->hash = trs_hash64(0, a->data, nb);
        a->hashed = 1;
        swap_le(a->data, a->count, a->esize);
    }
    return bad ? -1 : 0;
}

/* The arrays a second thread reads, on its own connection (the copies and
 * their page faults overlap the loader's). */
typedef struct sf_read_job {
    const char *path;
    sf_arr *arr;
    const size_t *idx;
    size_t n;
    size_t failed; /* index into idx + 1 of the array that failed, 0 none */
    const struct stat *id; /* the loader's file, or NULL */
    int replaced;  /* the path is another file now (saved over since the loader opened it):
                      nothing read, the loader reads these arrays from its own file */
    char msg[256];
    pthread_t th;
} sf_read_job;

static void *read_job_run(void *arg)
{
    sf_read_job *j = arg;
    sqlite3 *db = NULL;
    size_t i;
    if (sqlite3_open_v2(j->path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        snprintf(j->msg, sizeof j->msg, "%s", db ? sqlite3_errmsg(db) : "out of memory");
        j->failed = 1;
    } else {
        struct stat st;
        sqlite3_exec(db, "PRAGMA mmap_size = " SF_MMAP_BYTES_STR, NULL, NULL, NULL);
        if (j->id && (stat(j->path, &st) != 0 || st.st_dev != j->id->st_dev || st.st_ino != j->id->st_ino))
            j->replaced = 1;
        for (i = 0; i < j->n && !j->failed && !j->replaced; i++) {
            sf_arr *a = &j->arr[j->idx[i]];
            if (read_blob_into(db, a, a->count * a->esize, j->msg, sizeof j->msg) != 0)
                j->failed = i + 1;
        }
    }
    sqlite3_close(db);
    return NULL;
}

/* Arrays idx[from, to) read on the loader's own connection. */
static int read_here(sfr *r, const size_t *idx, size_t from, size_t to)
{
    size_t i;
    for (i = from; i < to; i++) {
        char msg[256];
        sf_arr *a = &r->arr[idx[i]];
        if (read_blob_into(r->db, a, a->count * a->esize, msg, sizeof msg) != 0)
            return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': array %s cannot be read: %s", r->path, a->name,
                           msg);
    }
    return TRS_OK;
}

/* The exact arrays, straight from SQLite: sqlite3_blob_read copies each
 * blob once into its final buffer (through OGR it was copied three times,
 * a third of a render's time on a 600k-triangle scene).  The GeoPackage is
 * an SQLite database; the table is the one trs_scene_save wrote through OGR
 * (fid = rowid, columns name, type, count, data).  The mappings not asked
 * for are not read.  First every row's shape is checked and its buffer
 * allocated; then, from SF_SPLIT_READ_BYTES on, a second thread reads the
 * largest arrays (about half the bytes) on its own connection while this
 * one reads the rest. */
static int read_arrays(sfr *r, unsigned methods)
{
    sqlite3 *db = r->db;
    sqlite3_stmt *st = NULL;
    size_t cap = 0, total = 0, i, *idx = NULL, nmine = 0, nother = 0, other_bytes = 0;
    int rc = TRS_OK, q;
    sf_read_job job;
    if ((rc = sq_prepare(r, "SELECT fid, name, type, count, length(data) FROM terrascene_arrays",
                         "terrascene_arrays", &st)))
        return rc;
    while (rc == TRS_OK && (q = sqlite3_step(st)) == SQLITE_ROW) {
        sqlite3_int64 rowid = sqlite3_column_int64(st, 0), cnt = sqlite3_column_int64(st, 3),
                      nb = sqlite3_column_int64(st, 4);
        const char *name = (const char *)sqlite3_column_text(st, 1), *type = (const char *)sqlite3_column_text(st, 2);
        size_t es = type_size(type ? type : "");
        int skip = 0, mth;
        sf_arr *a;
        if (!name)
            name = "";
        for (mth = 0; mth < 2; mth++) {
            size_t ln = strlen(MAP_NAME[mth]);
            if (methods && !(methods >> mth & 1u) && !strncmp(name, MAP_NAME[mth], ln) && name[ln] == '_')
                skip = 1;
        }
        if (skip)
            continue;
        if (!es || cnt < 0 || nb < 0 || (uint64_t)cnt * es != (uint64_t)nb || (uint64_t)nb > SIZE_MAX / 2) {
            rc = trs_err(r->ctx, TRS_ERR_IO,
                         "scene file '%s': array %s (%s, %lld values) has %lld bytes: the file is damaged", r->path,
                         name, type ? type : "?", (long long)cnt, (long long)nb);
            break;
        }
        if (r->narr == cap) {
            size_t nc = cap ? 2 * cap : 32;
            sf_arr *na = trs_reallocarray(r->arr, nc, sizeof *na);
            if (!na) {
                rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
                break;
            }
            r->arr = na;
            cap = nc;
        }
        a = &r->arr[r->narr];
        memset(a, 0, sizeof *a);
        a->count = (size_t)cnt;
        a->esize = es;
        a->rowid = (int64_t)rowid;
        a->name = trs_strdup(name);
        if (!strcmp(name, "render_bvh") && es == 1) { /* read by load_bvh straight into the tree */
            a->deferred = 1;
            if (!a->name) {
                rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
                break;
            }
            r->narr++;
            continue;
        }
        a->data = nb > 0 ? trs_malloc_big((size_t)nb, 1) : NULL; /* huge pages: fewer faults */
        if (!a->name || (nb > 0 && !a->data)) {
            trs_mfree(a->name);
            trs_mfree(a->data);
            rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file '%s': out of memory for array %s (%lld bytes)", r->path,
                         name, (long long)nb);
            break;
        }
        r->narr++;
        total += (size_t)nb;
    }
    if (rc == TRS_OK && q != SQLITE_DONE)
        rc = trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table terrascene_arrays cannot be read: %s", r->path,
                     sqlite3_errmsg(db));
    sqlite3_finalize(st);
    if (rc != TRS_OK)
        return rc;
    /* who reads what: the largest arrays to the other thread until it has
     * about half the bytes (idx: [0, nother) the other's, then this one's) */
    idx = trs_mallocarray(r->narr + 1, sizeof *idx);
    if (!idx)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    for (i = 0; i < r->narr; i++)
        if (!r->arr[i].deferred && r->arr[i].data)
            idx[nmine++] = i;
    if (total >= SF_SPLIT_READ_BYTES)
        while (nother < nmine) { /* selection by size, largest first */
            size_t k, best = nother;
            for (k = nother + 1; k < nmine; k++)
                if (r->arr[idx[k]].count * r->arr[idx[k]].esize > r->arr[idx[best]].count * r->arr[idx[best]].esize)
                    best = k;
            if (other_bytes + r->arr[idx[best]].count * r->arr[idx[best]].esize > total / 2 + total / 8 &&
                other_bytes > 0)
                break;
            k = idx[nother];
            idx[nother] = idx[best];
            idx[best] = k;
            other_bytes += r->arr[idx[nother]].count * r->arr[idx[nother]].esize;
            nother++;
        }
    memset(&job, 0, sizeof job);
    job.path = r->path;
    job.arr = r->arr;
    job.idx = idx;
    job.n = nother;
    job.id = r->id_ok ? &r->id : NULL;
    if (nother && pthread_create(&job.th, NULL, read_job_run, &job) != 0)
        read_job_run(&job), nother = 0; /* no thread: read them here, now */
    else if (!nother)
        job.n = 0;
    rc = read_here(r, idx, job.n, nmine);
    if (nother)
        pthread_join(job.th, NULL);
    if (rc == TRS_OK && job.replaced) /* this file's arrays, not the new one's */
        rc = read_here(r, idx, 0, job.n);
    if (rc == TRS_OK && job.failed)
        rc = trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': array %s cannot be read: %s", r->path,
                     r->arr[idx[job.failed - 1 < job.n ? job.failed - 1 : 0]].name, job.msg);
    trs_mfree(idx);
    return rc;
}

/* Every array read against the checksum trs_scene_save stored (setting
 * hash_<name>, the little-endian bytes; files without it are not checked),
 * and every array that has one is there (a mapping not read excepted). */
static int check_array_hashes(sfr *r, unsigned methods)
{
    size_t i, k;
    for (i = 0; host_is_le() && i < r->nset; i++) {
        const char *name = r->key[i] + 5;
        int found = 0, mth;
        if (strncmp(r->key[i], "hash_", 5))
            continue;
        for (k = 0; k < r->narr && !found; k++)
            if (!strcmp(r->arr[k].name, name)) {
                found = 1;
                if (!r->arr[k].deferred && /* render_bvh: bvh_io checks its own hash */
                    strtoull(r->val[i], NULL, 16) !=
                        (r->arr[k].hashed ? r->arr[k].hash
                                          : trs_hash64(0, r->arr[k].data, r->arr[k].count * r->arr[k].esize)))
                    return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': array %s does not match its checksum: the "
                                                       "file is damaged", r->path, name);
            }
        for (mth = 0; mth < 2 && !found; mth++)
            if (methods && !(methods >> mth & 1u) && !strncmp(name, MAP_NAME[mth], strlen(MAP_NAME[mth])))
                found = 1; /* not read */
        if (!found)
            return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': array %s is missing: the file is damaged", r->path,
                           name);
    }
    return TRS_OK;
}

/* Whether terrascene_inputs records @p path. */
static int input_recorded(sfr *r, const char *path)
{
    sqlite3_stmt *q = NULL;
    int found = 0;
    if (sqlite3_prepare_v2(r->db, "SELECT 1 FROM terrascene_inputs WHERE path = ?", -1, &q, NULL) == SQLITE_OK &&
        sqlite3_bind_text(q, 1, path, -1, SQLITE_STATIC) == SQLITE_OK)
        found = sqlite3_step(q) == SQLITE_ROW;
    sqlite3_finalize(q);
    return found;
}

/* The recorded inputs against the files as they are now. */
static int check_inputs(sfr *r, int check)
{
    sqlite3_stmt *q = NULL;
    char msg[4096];
    size_t len = 0, nchanged = 0;
    int rc = TRS_OK, exists = 0, step = SQLITE_DONE;
    msg[0] = '\0';
    if ((rc = sq_table_exists(r, "terrascene_inputs", &exists)))
        return rc;
    if (!exists) /* trs_scene_save always writes it (empty without inputs) */
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table terrascene_inputs is missing: the file is damaged",
                       r->path);
    if ((rc = sq_prepare(r, "SELECT role, path, size, mtime_ns, sha256 FROM terrascene_inputs ORDER BY fid",
                         "terrascene_inputs", &q)))
        return rc;
    while (rc == TRS_OK && (step = sqlite3_step(q)) == SQLITE_ROW) {
        const char *role = col_text(q, 0), *path = col_text(q, 1), *sha = col_text(q, 4);
        int64_t size = (int64_t)sqlite3_column_int64(q, 2), mt = (int64_t)sqlite3_column_int64(q, 3);
        int is_tex = !strcmp(role, "texture image");
        struct stat st;
        char why[PATH_MAX + 200], wal[PATH_MAX + 8];
        int missing = 0;
        why[0] = '\0';
        if (check == TRS_SCENE_CHECK_NONE && !is_tex) /* textures only: is their kept pixels' source intact? */
            continue;
        if (stat(path, &st) != 0) {
            snprintf(why, sizeof why, "is missing");
            missing = 1;
        } else if ((int64_t)st.st_size != size) {
            snprintf(why, sizeof why, "changed: %lld bytes, %lld at the build", (long long)st.st_size,
                     (long long)size);
        } else if (mtime_ns(&st) != mt) {
            char hex[65];
            char what[128];
            snprintf(what, sizeof what, "scene file '%s': its %s input", r->path, role);
            rc = sf_sha256_file(r->ctx, path, what, hex);
            if (rc == TRS_OK && strcmp(hex, sha))
                snprintf(why, sizeof why, "changed: modified since the build and its content differs (SHA-256)");
        }
        if (rc == TRS_OK && !why[0] && !is_tex && snprintf(wal, sizeof wal, "%s-wal", path) < (int)sizeof wal &&
            stat(wal, &st) == 0 && st.st_size > 0 && !input_recorded(r, wal)) /* edited, still in its WAL */
            snprintf(why, sizeof why, "changed: it has edits not yet written into it, in its write-ahead log '%s' (a "
                                      "program such as QGIS holds it open)", wal);
        if (rc == TRS_OK && (!why[0] || missing) && is_tex) { /* its pixels in the file may be used (a moved
                                                               * folder: the only pixels there are) */
            char **nv = trs_reallocarray(r->tex_fresh, r->ntex_fresh + 1, sizeof *nv);
            if (nv)
                r->tex_fresh = nv;
            if (!nv || !(r->tex_fresh[r->ntex_fresh] = trs_strdup(path)))
                rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            else
                r->ntex_fresh++;
        }
        if (rc == TRS_OK && why[0] && check == TRS_SCENE_CHECK_NONE)
            why[0] = '\0'; /* not checked: the image is read as it is now, without a word */
        if (rc == TRS_OK && why[0]) {
            if (is_tex || check == TRS_SCENE_CHECK_WARN) {
                trs_warn(r->ctx, "scene file '%s': its %s '%s' %s%s", r->path, role, path, why,
                         !is_tex  ? "; the scene as built is used"
                         : missing ? "; the render uses the pixels the scene file keeps of it"
                                   : "; the render reads the image as it is now");
            } else {
                int k = snprintf(msg + len, sizeof msg - len, "%s%s '%s' %s", nchanged ? "; " : "", role, path, why);
                if (k > 0 && (size_t)k < sizeof msg - len)
                    len += (size_t)k;
                nchanged++;
            }
        }
    }
    if (rc == TRS_OK && step != SQLITE_ROW && step != SQLITE_DONE)
        rc = trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table terrascene_inputs cannot be read: %s", r->path,
                     sqlite3_errmsg(r->db));
    sqlite3_finalize(q);
    if (rc == TRS_OK && nchanged)
        rc = trs_err(r->ctx, TRS_ERR_INPUT,
                     "scene file '%s' is out of date: its input%s changed since it was built: %s; build it again",
                     r->path, nchanged == 1 ? "" : "s", msg);
    return rc;
}

static int read_textures(sfr *r, trs_scene *s)
{
    sqlite3_stmt *q = NULL;
    size_t n = 0, cap = 0, i;
    int64_t *ids = NULL;
    char **veg = NULL, **path = NULL;
    int rc = TRS_OK, exists = 0, step = SQLITE_DONE;
    if ((rc = sq_table_exists(r, "textures", &exists)))
        return rc;
    if (!exists)
        return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table textures is missing: the file is damaged", r->path);
    if ((rc = sq_prepare(r, "SELECT id, vegetation, path FROM textures ORDER BY fid", "textures", &q)))
        return rc;
    while (rc == TRS_OK && (step = sqlite3_step(q)) == SQLITE_ROW) {
        if (n == cap) {
            size_t nc = cap ? 2 * cap : 16;
            int64_t *ni = trs_reallocarray(ids, nc, sizeof *ni);
            char **nv = ni ? trs_reallocarray(veg, nc, sizeof *nv) : NULL, **np;
            if (ni)
                ids = ni;
            if (nv)
                veg = nv;
            np = nv ? trs_reallocarray(path, nc, sizeof *np) : NULL;
            if (np)
                path = np;
            if (!np) {
                rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
                break;
            }
            cap = nc;
        }
        ids[n] = (int64_t)sqlite3_column_int64(q, 0);
        veg[n] = trs_strdup(col_text(q, 1));
        path[n] = trs_strdup(col_text(q, 2));
        n++;
        if (!veg[n - 1] || !path[n - 1])
            rc = trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    }
    if (rc == TRS_OK && step != SQLITE_ROW && step != SQLITE_DONE)
        rc = trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': table textures cannot be read: %s", r->path,
                     sqlite3_errmsg(r->db));
    sqlite3_finalize(q);
    if (rc == TRS_OK && n)
        rc = trs_scene_set_textures(r->ctx, s, n, ids, (const char *const *)veg, (const char *const *)path);
    for (i = 0; i < n; i++) {
        trs_mfree(veg[i]);
        trs_mfree(path[i]);
    }
    trs_mfree(ids);
    trs_mfree(veg);
    trs_mfree(path);
    return rc;
}

static int damaged(sfr *r, const char *what)
{
    return trs_err(r->ctx, TRS_ERR_IO, "scene file '%s': %s: the file is damaged", r->path, what);
}

/* The kept pixels of the texture rows (write_texture_pixels) whose image is
 * unchanged since the build (its input record holds: size and mtime, or
 * the SHA-256); the other rows are read from their images as they are now
 * when the render needs them. */
static int load_texture_pixels(sfr *r, trs_scene *s)
{
    double ver;
    size_t i, k;
    int rc;
    if (setting_num(r, "texture_pixels_version", &ver) != TRS_OK || ver != SF_TEXTURE_PIXELS_VERSION)
        return TRS_OK; /* none, or of another version: read the images */
    for (i = 0; i < s->ntex; i++) {
        char nm[64];
        const char *px, *src;
        int w, h, n = 0;
        size_t texels, clear, partial;
        void *data;
        tex_alpha_stats st;
        snprintf(nm, sizeof nm, "texture_%zu_pixels", i);
        px = setting(r, nm);
        snprintf(nm, sizeof nm, "texture_%zu_source", i);
        src = setting(r, nm);
        snprintf(nm, sizeof nm, "texture_%zu_rgba", i);
        if (!px || !src || !has_array(r, nm))
            continue;
        for (k = 0; k < r->ntex_fresh && strcmp(r->tex_fresh[k], src); k++)
            ;
        if (k == r->ntex_fresh)
            continue; /* changed or missing since the build */
        if (sscanf(px, "%d,%d,%zu,%zu,%zu%n", &w, &h, &texels, &clear, &partial, &n) != 5 || px[n] || w <= 0 ||
            h <= 0 || (size_t)w > SIZE_MAX / 4 / (size_t)h || texels != (size_t)w * (size_t)h || clear > texels ||
            partial > texels - clear)
            return damaged(r, "a texture's kept pixels have a bad size");
        if ((rc = take(r, nm, "u8", (size_t)w * (size_t)h * 4, &data)))
            return rc;
        trs_image_clear(&s->tex_img[i]);
        s->tex_img[i].w = w;
        s->tex_img[i].h = h;
        s->tex_img[i].rgba = data;
        st.texels = texels;
        st.clear = clear;
        st.partial = partial;
        scene_texture_alpha_warn(r->ctx, s, i, s->tex_path[i], &st);
    }
    return TRS_OK;
}

/* The kept render BVH (write_bvh) into s->bvh_stored when it is of this
 * layout, for this TIN, and intact; otherwise a warning names the scene
 * file and why, and the render builds the tree as from the inputs. */
static int blob_read(void *user, void *dst, size_t n, size_t offset)
{
    sqlite3_blob *b = user;
    size_t k;
    for (k = 0; k < n;) { /* in pieces of at most 1 GB (sqlite3_blob_read's int) */
        size_t m = TRS_MIN(n - k, (size_t)1 << 30);
        if (offset + k > (size_t)INT_MAX || sqlite3_blob_read(b, (char *)dst + k, (int)m, (int)(offset + k)) != SQLITE_OK)
            return -1;
        k += m;
    }
    return 0;
}

/* The kept render BVH, read on a second thread with its own connection
 * while the loader reads the other arrays (the two copies, their page
 * faults and the BVH's hash overlap); its source (the TIN's hash) is
 * compared once the TIN is read. */
typedef struct sf_bvh_job {
    const char *path;
    size_t ntris;
    trs_ctx *ctx;      /* the thread's own (trs_err is not shared) */
    bvh *b;            /* the tree, or NULL */
    uint64_t source;   /* the source hash its header names */
    int rc, present;   /* bvh_io_read's result; the file has one */
    char why[256];
    pthread_t th;
    int started;
} sf_bvh_job;

static void *bvh_job_run(void *arg)
{
    sf_bvh_job *j = arg;
    sqlite3 *db = NULL;
    sqlite3_stmt *st = NULL;
    sqlite3_blob *blob = NULL;
    sqlite3_int64 rowid = 0, nb = 0;
    j->rc = BVH_IO_DAMAGED;
    if (sqlite3_open_v2(j->path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        snprintf(j->why, sizeof j->why, "it cannot be read: %s", db ? sqlite3_errmsg(db) : "out of memory");
        goto out;
    }
    sqlite3_exec(db, "PRAGMA mmap_size = " SF_MMAP_BYTES_STR, NULL, NULL, NULL);
    if (sqlite3_prepare_v2(db, "SELECT fid, length(data) FROM terrascene_arrays WHERE name = 'render_bvh' AND type = "
                               "'u8'", -1, &st, NULL) != SQLITE_OK) {
        snprintf(j->why, sizeof j->why, "it cannot be read: %s", sqlite3_errmsg(db));
        goto out;
    }
    if (sqlite3_step(st) != SQLITE_ROW) {
        j->present = 0; /* an older file: the render builds it */
        j->rc = TRS_OK;
        goto out;
    }
    j->present = 1;
    rowid = sqlite3_column_int64(st, 0);
    nb = sqlite3_column_int64(st, 1);
    if (nb < 0 || sqlite3_blob_open(db, "main", "terrascene_arrays", "data", rowid, 0, &blob) != SQLITE_OK) {
        snprintf(j->why, sizeof j->why, "it cannot be read: %s", sqlite3_errmsg(db));
        goto out;
    }
    if (bvh_io_peek_source(blob_read, blob, (size_t)nb, &j->source) != 0) {
        snprintf(j->why, sizeof j->why, "not a render BVH (no header)");
        goto out;
    }
    j->rc = bvh_io_read(j->ctx, blob_read, blob, (size_t)nb, j->source, j->ntris, &j->b, j->why, sizeof j->why);
out:
    sqlite3_blob_close(blob);
    sqlite3_finalize(st);
    sqlite3_close(db);
    return NULL;
}

/* Start the BVH's reader (on this thread if no other starts). */
static int bvh_job_start(sfr *r, sf_bvh_job *j)
{
    double ex;
    memset(j, 0, sizeof *j);
    j->path = r->path;
    if (setting_num(r, "render_bvh_exaggeration", &ex) != TRS_OK || setting_size(r, "tin_triangles", &j->ntris))
        return TRS_OK; /* no BVH kept (load_bvh says what is wrong) */
    if (trs_ctx_create(&j->ctx) != TRS_OK)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    if (pthread_create(&j->th, NULL, bvh_job_run, j) == 0)
        j->started = 1;
    else
        bvh_job_run(j);
    return TRS_OK;
}

static void bvh_job_finish(sf_bvh_job *j)
{
    if (j->started)
        pthread_join(j->th, NULL);
    j->started = 0;
}

static void bvh_job_free(sf_bvh_job *j)
{
    bvh_job_finish(j);
    bvh_destroy(j->b);
    j->b = NULL;
    trs_ctx_destroy(j->ctx);
    j->ctx = NULL;
}

/* The kept render BVH (write_bvh) into s->bvh_stored when it is of this
 * layout, for this TIN, and intact; otherwise a warning names the scene
 * file and why, and the render builds the tree as from the inputs. */
static int load_bvh(sfr *r, trs_scene *s, sf_bvh_job *j)
{
    double exag;
    int rc;
    if (!j->ctx) { /* not started: no exaggeration or no triangle count */
        size_t i;
        for (i = 0; i < r->narr && strcmp(r->arr[i].name, "render_bvh"); i++)
            ;
        if (i < r->narr && r->arr[i].deferred)
            return damaged(r, "the render BVH's exaggeration is missing");
        return TRS_OK;
    }
    bvh_job_finish(j);
    if (setting_num(r, "render_bvh_exaggeration", &exag) != TRS_OK || !(exag > 0))
        return damaged(r, "the render BVH's exaggeration is missing");
    rc = j->rc;
    if (rc == TRS_OK && !j->present)
        return TRS_OK; /* an older file: the render builds it */
    if (rc == TRS_OK && j->source != bvh_source(s->tin, exag)) {
        snprintf(j->why, sizeof j->why, "it was built for another TIN (%zu triangles, this one has %zu)", j->ntris,
                 s->tin->nt);
        rc = BVH_IO_STALE;
    }
    if (rc == TRS_OK) {
        s->bvh_stored = j->b;
        s->bvh_stored_exag = exag;
        j->b = NULL;
        return TRS_OK;
    }
    if (rc == TRS_ERR_NOMEM)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "%s", trs_ctx_errmsg(j->ctx));
    trs_warn(r->ctx, "scene file '%s': its render BVH is not used (%s%s): the render builds it again%s", r->path,
             rc == BVH_IO_DAMAGED ? "damaged: " : "", j->why,
             rc == BVH_IO_OTHER_LAYOUT ? " (terrascene build writes one of this version)" : "");
    return TRS_OK;
}

/* TIN, tags and mappings from the arrays, every index checked */
static int load_tin(sfr *r, trs_scene *s)
{
    size_t nv, nt, np = s->nparcels, i;
    tin_mesh *m;
    uint64_t *st = NULL;
    int rc, mth;
    if ((rc = setting_size(r, "tin_vertices", &nv)) || (rc = setting_size(r, "tin_triangles", &nt)))
        return rc;
    if (nv > (size_t)INT32_MAX || nt > (size_t)INT32_MAX / 3)
        return damaged(r, "the TIN is too large");
    m = trs_calloc(1, sizeof *m);
    if (!m)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    s->tin = m;
    m->nv = nv;
    m->nt = nt;
    m->nparcels = np;
    if ((rc = take(r, "tin_xyz", "f64", 3 * nv, (void **)&m->xyz)) ||
        (rc = take(r, "tin_tri", "i32", 3 * nt, (void **)&m->tri)) ||
        (rc = take(r, "tin_tri_parcel", "i32", nt, (void **)&m->tri_parcel)) ||
        (rc = take(r, "tin_parcel_tri_start", "u64", np + 2, (void **)&st)))
        return rc;
    if (!m->xyz)
        m->xyz = trs_calloc(1, 3 * sizeof(double));
    if (!m->tri)
        m->tri = trs_calloc(1, 3 * sizeof(int32_t));
    if (!m->tri_parcel)
        m->tri_parcel = trs_calloc(1, sizeof(int32_t));
    m->parcel_tri_start = trs_mallocarray(np + 2, sizeof *m->parcel_tri_start);
    if (!m->xyz || !m->tri || !m->tri_parcel || !m->parcel_tri_start) {
        trs_mfree(st);
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    }
    for (i = 0; i < np + 2; i++)
        m->parcel_tri_start[i] = (size_t)st[i];
    trs_mfree(st);
    {
        double d;
        if (setting_num(r, "tin_vertices_from_points", &d) == TRS_OK && d >= 0)
            m->nv_points = (size_t)d;
    }
    for (i = 0; i < 3 * nv; i++)
        if (!isfinite(m->xyz[i]))
            return damaged(r, "a TIN vertex is not finite");
    for (i = 0; i < 3 * nt; i++)
        if (m->tri[i] < 0 || (size_t)m->tri[i] >= nv)
            return damaged(r, "a TIN triangle names a vertex out of range");
    for (i = 0; i <= np; i++)
        if (m->parcel_tri_start[i] > nt || (i && m->parcel_tri_start[i] < m->parcel_tri_start[i - 1]))
            return damaged(r, "the TIN's parcel ranges are out of order");
    for (i = 0; i < nt; i++) {
        int32_t p = m->tri_parcel[i];
        if (p < -1 || (p >= 0 && (size_t)p >= np))
            return damaged(r, "a TIN triangle names a parcel out of range");
    }
    if (has_array(r, "tin_tri_veg")) { /* mixed-crop strips (--mix strips) */
        if ((rc = take(r, "tin_tri_veg", "i32", nt, (void **)&s->tri_veg)))
            return rc;
        for (i = 0; s->tri_veg && i < nt; i++)
            if (s->tri_veg[i] < -1 || (s->tri_veg[i] >= 0 && (size_t)s->tri_veg[i] >= s->nveg))
                return damaged(r, "a TIN triangle names a vegetation field out of range");
    }
    /* per triangle its parcel's fid, as trs_scene_build_tin makes it */
    s->tri_fid = trs_malloc_big(nt ? nt : 1, sizeof *s->tri_fid);
    if (!s->tri_fid)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    for (i = 0; i < nt; i++)
        s->tri_fid[i] = m->tri_parcel[i] < 0 ? TRS_FID_OUTSIDE : s->fid[m->tri_parcel[i]];
    for (mth = 0; mth < 2; mth++) {
        char nm[64];
        flat_result *fr;
        uint64_t *ps = NULL;
        double *pv = NULL;
        size_t nparts;
        snprintf(nm, sizeof nm, "%s_uv", MAP_NAME[mth]);
        if (!has_array(r, nm))
            continue;
        fr = trs_calloc(1, sizeof *fr);
        if (!fr)
            return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        s->uv[mth] = fr;
        fr->nt = nt;
        if ((rc = take(r, nm, "f64", 6 * nt, (void **)&fr->uv)))
            return rc;
        snprintf(nm, sizeof nm, "%s_component", MAP_NAME[mth]);
        if ((rc = take(r, nm, "i32", nt, (void **)&fr->tri_component)))
            return rc;
        snprintf(nm, sizeof nm, "%s_part_start", MAP_NAME[mth]);
        if ((rc = take(r, nm, "u64", np + 1, (void **)&ps)))
            return rc;
        nparts = ps ? (size_t)ps[np] : 0;
        fr->part_start = trs_mallocarray(np + 1, sizeof *fr->part_start);
        if (!fr->part_start) {
            trs_mfree(ps);
            return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        }
        for (i = 0; i <= np; i++)
            fr->part_start[i] = ps ? (size_t)ps[i] : 0;
        trs_mfree(ps);
        for (i = 1; i <= np; i++)
            if (fr->part_start[i] < fr->part_start[i - 1])
                return damaged(r, "a mapping's surface ranges are out of order");
        snprintf(nm, sizeof nm, "%s_parts", MAP_NAME[mth]);
        if (nparts > (SIZE_MAX / sizeof(double)) / SF_PART_FIELDS)
            return damaged(r, "a mapping has too many surfaces");
        if ((rc = take(r, nm, "f64", SF_PART_FIELDS * nparts, (void **)&pv)))
            return rc;
        fr->parts = trs_calloc(nparts + 1, sizeof *fr->parts);
        if (!fr->parts) {
            trs_mfree(pv);
            return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        }
        for (i = 0; i < nparts; i++) {
            const double *q = pv + SF_PART_FIELDS * i;
            fr->parts[i].iterations = (int)q[0];
            fr->parts[i].converged = (int)q[1];
            fr->parts[i].energy = q[2];
            fr->parts[i].energy_start = q[3];
            fr->parts[i].start = (int)q[4];
            fr->parts[i].guard = (int)q[5];
            fr->parts[i].triangles = q[6] >= 0 ? (size_t)q[6] : 0;
        }
        trs_mfree(pv);
        if (!fr->uv || !fr->tri_component) {
            trs_mfree(fr->uv);
            trs_mfree(fr->tri_component);
            fr->uv = trs_calloc(6 * nt + 1, sizeof *fr->uv);
            fr->tri_component = trs_calloc(nt + 1, sizeof *fr->tri_component);
            if (!fr->uv || !fr->tri_component)
                return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
        }
        for (i = 0; i < nt; i++)
            if (fr->tri_component[i] < -1 ||
                (m->tri_parcel[i] >= 0 &&
                 (size_t)fr->tri_component[i] >=
                     fr->part_start[m->tri_parcel[i] + 1] - fr->part_start[m->tri_parcel[i]]))
                return damaged(r, "a triangle names a surface out of range");
        {
            double d;
            const char *sc;
            fr->opts.method = mth;
            snprintf(nm, sizeof nm, "%s_scale", MAP_NAME[mth]);
            sc = setting(r, nm);
            fr->opts.scale = sc && !strcmp(sc, "metric") ? TRS_SCALE_METRIC : TRS_SCALE_FIT;
            snprintf(nm, sizeof nm, "%s_metres_per_repeat", MAP_NAME[mth]);
            if (setting_num(r, nm, &d) == TRS_OK)
                fr->opts.metres_per_repeat = d;
            snprintf(nm, sizeof nm, "%s_refine", MAP_NAME[mth]);
            if (setting_num(r, nm, &d) == TRS_OK)
                fr->opts.refine = (int)d;
            snprintf(nm, sizeof nm, "%s_landmarks", MAP_NAME[mth]);
            if (setting_num(r, nm, &d) == TRS_OK && d >= 0)
                fr->opts.landmarks = (size_t)d;
        }
    }
    return TRS_OK;
}

static int load_parcels(sfr *r, trs_scene *s)
{
    size_t np, nveg, nparts, nrings, npts, i;
    uint64_t *off = NULL;
    double *v3 = NULL;
    int rc;
    if ((rc = setting_size(r, "parcels", &np)) || (rc = setting_size(r, "vegetation_fields", &nveg)) ||
        (rc = setting_size(r, "parts", &nparts)))
        return rc;
    if (np > (size_t)INT32_MAX || nveg > 65536)
        return damaged(r, "too many parcels or vegetation fields");
    s->nveg = nveg;
    s->veg_names = trs_calloc(nveg + 1, sizeof *s->veg_names);
    if (!s->veg_names)
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    for (i = 0; i < nveg; i++) {
        char key[64];
        const char *v;
        snprintf(key, sizeof key, "vegetation_%zu", i);
        if (!(v = setting(r, key)))
            return damaged(r, "a vegetation field name is missing");
        if (!(s->veg_names[i] = trs_strdup(v)))
            return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    }
    s->nparcels = np;
    s->nparts = nparts;
    if ((rc = take(r, "parcel_fid", "i64", np, (void **)&s->fid)) ||
        (rc = take(r, "areas", "f64", np * nveg, (void **)&s->areas)))
        return rc;
    /* rings */
    for (i = 0; i < r->narr; i++)
        if (!strcmp(r->arr[i].name, "ring_off"))
            break;
    if (i == r->narr || r->arr[i].count < 1)
        return damaged(r, "array ring_off is missing");
    nrings = r->arr[i].count - 1;
    if ((rc = take(r, "ring_off", "u64", nrings + 1, (void **)&off)))
        return rc;
    npts = off ? (size_t)off[nrings] : 0;
    for (i = 0; i < nrings; i++)
        if (off[i + 1] < off[i] || off[i + 1] > npts) {
            trs_mfree(off);
            return damaged(r, "the parcel rings are out of order");
        }
    s->nrings = nrings;
    s->ring_off = trs_mallocarray(nrings + 1, sizeof *s->ring_off);
    if (!s->ring_off) {
        trs_mfree(off);
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    }
    for (i = 0; i <= nrings; i++)
        s->ring_off[i] = (size_t)off[i];
    trs_mfree(off);
    if ((rc = take(r, "ring_xy", "f64", 2 * npts, (void **)&s->ring_xy)) ||
        (rc = take(r, "ring_parcel", "i32", nrings, (void **)&s->ring_parcel)) ||
        (rc = take(r, "ring_part", "i32", nrings, (void **)&s->ring_part)) ||
        (rc = take(r, "ring_hole", "u8", nrings, (void **)&s->ring_hole)))
        return rc;
    for (i = 0; i < r->narr; i++)
        if (!strcmp(r->arr[i].name, "ring_z") && r->arr[i].count)
            if ((rc = take(r, "ring_z", "f64", npts, (void **)&s->ring_z)))
                return rc;
    for (i = 0; i < nrings; i++)
        if (s->ring_parcel[i] < 0 || (size_t)s->ring_parcel[i] >= np)
            return damaged(r, "a ring names a parcel out of range");
    s->cap_ring_off = nrings + 1;
    s->cap_rings = nrings;
    s->cap_ring_pts = npts;
    if ((rc = take(r, "origin", "f64", 3, (void **)&v3)))
        return rc;
    memcpy(s->origin, v3, sizeof s->origin);
    trs_mfree(v3);
    if ((rc = take(r, "pextent", "f64", 4, (void **)&v3)))
        return rc;
    memcpy(s->pextent, v3, sizeof s->pextent);
    trs_mfree(v3);
    if ((rc = take(r, "crs_centre", "f64", 2, (void **)&v3)))
        return rc;
    memcpy(s->crs_centre, v3, sizeof s->crs_centre);
    trs_mfree(v3);
    return TRS_OK;
}

static int load_selection(sfr *r, trs_scene *s)
{
    const char *sel = setting(r, "selected"), *ut = setting(r, "unused_type");
    size_t i;
    int rc;
    if (!sel || strcmp(sel, "1"))
        return TRS_OK;
    if ((rc = take(r, "parcel_tex", "i32", s->nparcels, (void **)&s->parcel_tex)))
        return rc;
    if (has_array(r, "parcel_veg")) {
        for (i = 0; i < r->narr; i++)
            if (!strcmp(r->arr[i].name, "parcel_veg") && r->arr[i].count)
                if ((rc = take(r, "parcel_veg", "i32", s->nparcels, (void **)&s->parcel_veg)))
                    return rc;
    }
    for (i = 0; i < s->nparcels; i++) {
        if (s->parcel_tex && (s->parcel_tex[i] < -1 || (s->parcel_tex[i] >= 0 && (size_t)s->parcel_tex[i] >= s->ntex)))
            return damaged(r, "a parcel names a texture row out of range");
        if (s->parcel_veg && (s->parcel_veg[i] < -1 || (s->parcel_veg[i] >= 0 && (size_t)s->parcel_veg[i] >= s->nveg)))
            return damaged(r, "a parcel names a vegetation field out of range");
    }
    if (ut && *ut && !(s->unused_type = trs_strdup(ut)))
        return trs_err(r->ctx, TRS_ERR_NOMEM, "scene file: out of memory");
    if (!s->parcel_tex && s->nparcels)
        return damaged(r, "the selection is missing");
    s->selected = 1;
    return TRS_OK;
}

TRS_API void trs_scene_load_opts_init(trs_scene_load_opts *o)
{
    if (o) {
        memset(o, 0, sizeof *o);
        o->check = TRS_SCENE_CHECK_INPUTS;
    }
}

TRS_API int trs_scene_load(trs_ctx *ctx, const char *path, const trs_scene_load_opts *opts, trs_scene **out)
{
    trs_scene_load_opts defo;
    sf_bvh_job bj;
    int check;
    trs_scene *s = NULL;
    sfr r;
    int rc;
    double d;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_load: out is NULL");
    *out = NULL;
    if (!path || !*path)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_load: no path");
    if (!opts) {
        trs_scene_load_opts_init(&defo);
        opts = &defo;
    }
    check = opts->check;
    if (check < TRS_SCENE_CHECK_INPUTS || check > TRS_SCENE_CHECK_NONE)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_load: check %d is not an enum trs_scene_check", check);
    memset(&r, 0, sizeof r);
    memset(&bj, 0, sizeof bj);
    r.ctx = ctx;
    r.path = path;
    if ((rc = sq_open(&r)) || (rc = read_settings(&r)))
        goto done;
    if ((rc = setting_num(&r, "format_version", &d)))
        goto done;
    if (d > SF_FORMAT_VERSION) {
        rc = trs_err(ctx, TRS_ERR_IO, "scene file '%s' has format version %g, newer than this terrascene (%s) reads "
                                      "(%d)", path, d, TRS_VERSION_STRING, SF_FORMAT_VERSION);
        goto done;
    }
    if ((rc = check_inputs(&r, check)))
        goto done;
    if (opts->methods & ~((1u << TRS_MAP_FLATTEN) | (1u << TRS_MAP_PROJECTION))) {
        rc = trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_load: methods 0x%x has bits that are no mapping", opts->methods);
        goto done;
    }
    if ((rc = bvh_job_start(&r, &bj)))
        goto done;
    if ((rc = read_arrays(&r, opts->methods)) || (rc = check_array_hashes(&r, opts->methods)))
        goto done;
    if ((rc = trs_scene_create(ctx, NULL, &s)))
        goto done;
    {
        const char *crs = setting(&r, "crs"), *cp = setting(&r, "crs_parcels"), *reason = setting(&r, "crs_reason");
        if (!crs || !*crs) {
            rc = damaged(&r, "the working CRS is missing");
            goto done;
        }
        if (!(s->crs = trs_strdup(crs)) || (cp && *cp && !(s->crs_parcels = trs_strdup(cp)))) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "scene file: out of memory");
            goto done;
        }
        s->have_crs = 1;
        if (setting_num(&r, "crs_choice", &d) == TRS_OK)
            s->crs_choice = (int)d;
        s->crs_reason = !reason ? ""
                        : !strcmp(reason, "geographic") ? "geographic"
                        : !strcmp(reason, "not metres") ? "not metres"
                        : !strcmp(reason, "scale error") ? "scale error"
                                                         : "";
        s->crs_scale = setting_num(&r, "crs_scale", &d) == TRS_OK ? d : NAN;
        s->crs_parcels_scale = setting_num(&r, "crs_parcels_scale", &d) == TRS_OK ? d : NAN;
        if (setting_num(&r, "z_scale", &d) == TRS_OK && d > 0)
            s->opts.z_scale = d;
    }
    if ((rc = load_parcels(&r, s)))
        goto done;
    if ((rc = read_textures(&r, s)))
        goto done;
    if ((rc = load_selection(&r, s)))
        goto done;
    if ((rc = load_texture_pixels(&r, s)))
        goto done;
    if ((rc = load_tin(&r, s)))
        goto done;
    rc = load_bvh(&r, s, &bj);
done:
    bvh_job_free(&bj);
    sfr_free(&r);
    if (rc != TRS_OK) {
        trs_scene_destroy(s);
        return rc;
    }
    *out = s;
    return TRS_OK;
}
