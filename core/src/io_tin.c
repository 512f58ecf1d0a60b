/* io_tin.c - writing the TIN: GeoPackage (one Polygon Z feature per
 * triangle, fields parcel_fid and texture) and Wavefront OBJ (shared
 * vertices, one group per parcel, "outside" last).  Coordinates leave in
 * the working CRS (the scene's origin is added back).  GDAL errors are
 * captured with a temporary error handler and appended to ours.
 * GPL-2.0-or-later. */
#include "scene.h"
#include "tin.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_api.h>
#include <ogr_srs_api.h>
#pragma GCC diagnostic pop

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/** Triangles written per GeoPackage transaction. */
#define IO_TIN_TXN_ROWS 200000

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
    int rc = TRS_OK, ifid, itex;
    size_t t;

    CPLPushErrorHandlerEx(tcap_handler, &cap);
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    drv = GDALGetDriverByName("GPKG");
    if (!drv) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: GDAL has no GPKG driver");
        goto done;
    }
    if (access(path, F_OK) == 0 && unlink(path) != 0) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot replace '%s': %s", path, strerror(errno));
        goto done;
    }
    ds = GDALCreate(drv, path, 0, 0, 0, GDT_Unknown, NULL);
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
    lyr = GDALDatasetCreateLayer(ds, "tin", srs, wkbPolygon25D, NULL);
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
    if (GDALDatasetStartTransaction(ds, FALSE) != OGRERR_NONE) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': cannot start a transaction: %s", path, cap.err);
        goto done;
    }
    for (t = 0; t < m->nt && !rc; t++) {
        OGRFeatureH f = OGR_F_Create(defn);
        OGRGeometryH poly = OGR_G_CreateGeometry(wkbPolygon25D);
        OGRGeometryH ring = OGR_G_CreateGeometry(wkbLinearRing);
        int32_t p = m->tri_parcel[t];
        const char *tex = tri_texture(ptex, ground, p);
        for (int k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (k % 3)];
            OGR_G_AddPoint(ring, v[0] + s->origin[0], v[1] + s->origin[1], v[2] + s->origin[2]);
        }
        OGR_G_AddGeometryDirectly(poly, ring);
        OGR_F_SetGeometryDirectly(f, poly);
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
        OGR_F_Destroy(f);
        if (!rc && (t + 1) % IO_TIN_TXN_ROWS == 0 &&
            (GDALDatasetCommitTransaction(ds) != OGRERR_NONE ||
             GDALDatasetStartTransaction(ds, FALSE) != OGRERR_NONE))
            rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': commit failed: %s", path, cap.err);
    }
    if (!rc && GDALDatasetCommitTransaction(ds) != OGRERR_NONE)
        rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': commit failed: %s", path, cap.err);
done:
    if (ds) {
        cap.err[0] = '\0';
        GDALClose(ds);
        if (cap.err[0] && !rc)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: closing '%s' failed: %s", path, cap.err);
    }
    if (srs)
        OSRDestroySpatialReference(srs);
    CPLPopErrorHandler();
    if (rc && ds)
        unlink(path);
    return rc;
}

static int write_obj(trs_ctx *ctx, const trs_scene *s, const char *path)
{
    const tin_mesh *m = s->tin;
    FILE *f = fopen(path, "w");
    size_t i, p;
    if (!f)
        return trs_err(ctx, TRS_ERR_IO, "tin: cannot create '%s': %s", path, strerror(errno));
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
    if (ferror(f) | fclose(f)) {
        unlink(path);
        return trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed", path);
    }
    return TRS_OK;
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
