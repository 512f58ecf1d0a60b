/* io_tin.c - writing the TIN: GeoPackage (one Polygon Z feature per
 * triangle, fields parcel_fid and texture) and Wavefront OBJ (shared
 * vertices, one group per parcel, "outside" last).  Coordinates leave in
 * the working CRS (the scene's origin is added back).  GDAL errors are
 * captured with a temporary error handler and appended to ours.
 * GPL-2.0-or-later. */
#include "io_out.h"
#include "scene.h"
#include "tin.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <ogr_api.h>
#include <ogr_srs_api.h>
#pragma GCC diagnostic pop

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/** SPATIAL_INDEX layer option of the GeoPackage TIN ("YES": the R-tree
 *  every GIS expects; GDAL fills it once, after the rows). */
#define IO_TIN_GPKG_SPATIAL_INDEX "YES"

typedef struct tcap {
    char err[768];
} tcap;

static void CPL_STDCALL tcap_handler(CPLErr cls, CPLErrorNum no, const char *msg)
{
    tcap *c = CPLGetErrorHandlerUserData();
    (void)no;
    if (c && msg && (cls == CE_Failure || cls == CE_Fatal))
        snprintf(c->err, sizeof c->err, "%s", msg);
}

static const char *tri_texture(const char *const *ptex, const char *ground, int32_t parcel)
{
    if (parcel < 0)
        return ground;
    return ptex ? ptex[parcel] : NULL;
}

/* Thread-local GDAL config options set for one write and restored after
 * (no global state changes). */
typedef struct cfg_save {
    const char *key;
    char *old;
} cfg_save;

static void cfg_set(cfg_save *c, const char *key, const char *val)
{
    const char *o = CPLGetThreadLocalConfigOption(key, NULL);
    c->key = key;
    c->old = o ? CPLStrdup(o) : NULL;
    CPLSetThreadLocalConfigOption(key, val);
}

static void cfg_restore(cfg_save *c)
{
    CPLSetThreadLocalConfigOption(c->key, c->old);
    CPLFree(c->old);
    c->old = NULL;
}

/* Re-open a written GeoPackage and check it holds layer 'tin' with
 * exactly @p nt features. */
static int check_gpkg(trs_ctx *ctx, tcap *cap, const char *tmp, const char *path, size_t nt)
{
    const char *drivers[2] = {"GPKG", NULL};
    GDALDatasetH ds = GDALOpenEx(tmp, GDAL_OF_VECTOR | GDAL_OF_READONLY, drivers, NULL, NULL);
    OGRLayerH lyr;
    GIntBig n;
    if (!ds)
        return trs_err(ctx, TRS_ERR_IO, "tin: '%s': the written file cannot be re-opened: %s; the old file is kept",
                       path, cap->err[0] ? cap->err : "not a GeoPackage");
    lyr = GDALDatasetGetLayerByName(ds, "tin");
    n = lyr ? OGR_L_GetFeatureCount(lyr, TRUE) : -1;
    GDALClose(ds);
    if (n != (GIntBig)nt)
        return trs_err(ctx, TRS_ERR_IO,
                       "tin: '%s': the written file holds %lld of %zu triangles; the old file is kept",
                       path, (long long)n, nt);
    return TRS_OK;
}

static int write_gpkg(trs_ctx *ctx, const trs_scene *s, const char *path, const char *const *ptex,
                      const char *ground)
{
    const tin_mesh *m = s->tin;
    tcap cap = {""};
    GDALDriverH drv;
    GDALDatasetH ds = NULL;
    OGRLayerH lyr;
    OGRSpatialReferenceH srs = NULL;
    OGRFieldDefnH fd;
    OGRFeatureDefnH defn;
    OGRFeatureH f = NULL;
    OGRGeometryH ring;
    cfg_save cfg[2];
    char **lopt = NULL;
    io_out out;
    const char *tmp;
    int rc = TRS_OK, ifid, itex;
    size_t t;

    rc = io_out_begin(ctx, "tin output", path, NULL, 0, &out);
    if (rc)
        return rc;
    tmp = out.tmp;
    CPLPushErrorHandlerEx(tcap_handler, &cap);
    /* the temporary file needs no journal and no syncs while it is written:
     * it is fsync'd and checked before it replaces anything */
    cfg_set(&cfg[0], "OGR_SQLITE_JOURNAL", "OFF");
    cfg_set(&cfg[1], "OGR_SQLITE_SYNCHRONOUS", "OFF");
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    drv = GDALGetDriverByName("GPKG");
    if (!drv) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: GDAL has no GPKG driver");
        goto done;
    }
    ds = GDALCreate(drv, tmp, 0, 0, 0, GDT_Unknown, NULL);
    if (!ds) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create '%s': %s", path, cap.err);
        goto done;
    }
    if (s->crs && s->crs[0]) {
        srs = OSRNewSpatialReference(NULL);
        if (OSRSetFromUserInput(srs, s->crs) != OGRERR_NONE) {
            OSRDestroySpatialReference(srs);
            srs = NULL;
        } else {
            OSRSetAxisMappingStrategy(srs, OAMS_TRADITIONAL_GIS_ORDER);
        }
    }
    lopt = CSLSetNameValue(lopt, "SPATIAL_INDEX", IO_TIN_GPKG_SPATIAL_INDEX);
    lyr = GDALDatasetCreateLayer(ds, "tin", srs, wkbPolygon25D, lopt);
    CSLDestroy(lopt);
    if (!lyr) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create layer 'tin' in '%s': %s", path, cap.err);
        goto done;
    }
    fd = OGR_Fld_Create("parcel_fid", OFTInteger64);
    if (OGR_L_CreateField(lyr, fd, TRUE) != OGRERR_NONE)
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create field parcel_fid in '%s': %s", path, cap.err);
    OGR_Fld_Destroy(fd);
    if (rc)
        goto done;
    fd = OGR_Fld_Create("texture", OFTString);
    if (OGR_L_CreateField(lyr, fd, TRUE) != OGRERR_NONE)
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create field texture in '%s': %s", path, cap.err);
    OGR_Fld_Destroy(fd);
    if (rc)
        goto done;
    defn = OGR_L_GetLayerDefn(lyr);
    ifid = OGR_FD_GetFieldIndex(defn, "parcel_fid");
    itex = OGR_FD_GetFieldIndex(defn, "texture");
    /* one feature and one triangle geometry, reused for every row */
    f = OGR_F_Create(defn);
    {
        OGRGeometryH poly = OGR_G_CreateGeometry(wkbPolygon25D);
        ring = OGR_G_CreateGeometry(wkbLinearRing);
        for (int k = 0; k <= 3; k++)
            OGR_G_AddPoint(ring, 0, 0, 0);
        OGR_G_AddGeometryDirectly(poly, ring);
        OGR_F_SetGeometryDirectly(f, poly);
        ring = OGR_G_GetGeometryRef(OGR_F_GetGeometryRef(f), 0);
    }
    if (GDALDatasetStartTransaction(ds, FALSE) != OGRERR_NONE) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': cannot start a transaction: %s", path, cap.err);
        goto done;
    }
    for (t = 0; t < m->nt && !rc; t++) {
        int32_t p = m->tri_parcel[t];
        const char *tex = tri_texture(ptex, ground, p);
        for (int k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (k % 3)];
            OGR_G_SetPoint(ring, k, v[0] + s->origin[0], v[1] + s->origin[1], v[2] + s->origin[2]);
        }
        OGR_F_SetFID(f, OGRNullFID);
        if (p >= 0)
            OGR_F_SetFieldInteger64(f, ifid, (GIntBig)s->fid[p]);
        else
            OGR_F_SetFieldNull(f, ifid);
        if (tex)
            OGR_F_SetFieldString(f, itex, tex);
        else
            OGR_F_SetFieldNull(f, itex);
        if (OGR_L_CreateFeature(lyr, f) != OGRERR_NONE)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': cannot write triangle %zu: %s", path, t, cap.err);
    }
    if (!rc && GDALDatasetCommitTransaction(ds) != OGRERR_NONE)
        rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': commit failed: %s", path, cap.err);
done:
    if (f)
        OGR_F_Destroy(f);
    if (ds) {
        cap.err[0] = '\0';
        GDALClose(ds);
        if (cap.err[0] && !rc)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s", path, cap.err);
    }
    if (srs)
        OSRDestroySpatialReference(srs);
    cfg_restore(&cfg[1]);
    cfg_restore(&cfg[0]);
    if (!rc) {
        cap.err[0] = '\0';
        rc = check_gpkg(ctx, &cap, tmp, path, m->nt);
    }
    CPLPopErrorHandler();
    if (rc) {
        io_out_abort(&out);
        return rc;
    }
    return io_out_commit(ctx, &out, -1);
}

static int write_obj(trs_ctx *ctx, const trs_scene *s, const char *path)
{
    const tin_mesh *m = s->tin;
    io_out out;
    FILE *f;
    size_t i, p;
    int rc = io_out_begin(ctx, "tin output", path, NULL, 0, &out);
    if (rc)
        return rc;
    f = fopen(out.tmp, "w");
    if (!f) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create '%s': %s", path, strerror(errno));
        io_out_abort(&out);
        return rc;
    }
    fprintf(f, "# terrascene TIN: %zu vertices, %zu triangles, working CRS %s\n", m->nv, m->nt,
            s->crs ? s->crs : "(unknown)");
    for (i = 0; i < m->nv; i++)
        fprintf(f, "v %.17g %.17g %.17g\n", m->xyz[3 * i] + s->origin[0],
                m->xyz[3 * i + 1] + s->origin[1], m->xyz[3 * i + 2] + s->origin[2]);
    for (p = 0; p <= m->nparcels; p++) {
        size_t a = m->parcel_tri_start[p], b = p < m->nparcels ? m->parcel_tri_start[p + 1] : m->nt;
        if (a == b)
            continue;
        if (p < m->nparcels)
            fprintf(f, "g parcel_%lld\n", (long long)s->fid[p]);
        else
            fprintf(f, "g outside\n");
        for (i = a; i < b; i++)
            fprintf(f, "f %d %d %d\n", m->tri[3 * i] + 1, m->tri[3 * i + 1] + 1, m->tri[3 * i + 2] + 1);
    }
    if (fflush(f) != 0 || ferror(f)) {
        int e = errno;
        fclose(f);
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s; the old file is kept", path,
                       strerror(e));
    }
    if (fclose(f) != 0) {
        int e = errno;
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s; the old file is kept", path,
                       strerror(e));
    }
    return io_out_commit(ctx, &out, -1);
}

int io_tin_write(trs_ctx *ctx, const trs_scene *s, const char *path, const char *const *parcel_tex,
                 const char *ground_tex)
{
    size_t n;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !path)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: NULL argument");
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: the TIN is not built");
    n = strlen(path);
    if (n > 5 && !strcasecmp(path + n - 5, ".gpkg"))
        return write_gpkg(ctx, s, path, parcel_tex, ground_tex);
    if (n > 4 && !strcasecmp(path + n - 4, ".obj"))
        return write_obj(ctx, s, path);
    return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: '%s': the output must end in .gpkg or .obj", path);
}
