/* io_raster.c - the GDAL edge for georeferenced raster output (ortho
 * renders as GeoTIFF).  GDAL errors are captured with a temporary
 * thread-local error handler and appended to ours.  GPL-2.0-or-later. */
#include "io_raster.h"
#include "io_png.h"
#include "io.h"
#include "io_out.h"

/* GDAL's headers use enumerators outside int (ogr_core.h) */
#include "gdal_lazy.h" /* GDAL's and PROJ's headers; their functions through the table loaded on first use */
#include <string.h>

typedef struct io_raster_err {
    char msg[512];
} io_raster_err;

static void CPL_STDCALL capture(CPLErr cls, CPLErrorNum no, const char *msg)
{
    io_raster_err *e = CPLGetErrorHandlerUserData();
    (void)no;
    if (e && cls >= CE_Failure && msg && !e->msg[0]) {
        strncpy(e->msg, msg, sizeof e->msg - 1);
        e->msg[sizeof e->msg - 1] = 0;
    }
}

/* Re-open a written raster with GDAL and read every pixel of every band:
 * a truncated or unreadable file fails here, before it replaces anything.
 * TRS_ERR_IO; 1 (no error recorded) when GDAL cannot identify the format. */
static int check_raster(trs_ctx *ctx, io_raster_err *err, const char *tmp, const char *path, int w,
                        int h, int channels)
{
    GDALDatasetH ds;
    uint8_t *row;
    int b, y, rc = TRS_OK, n;
    err->msg[0] = '\0';
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    if (!GDALIdentifyDriverEx(tmp, GDAL_OF_RASTER, NULL, NULL))
        return 1;
    ds = GDALOpenEx(tmp, GDAL_OF_RASTER | GDAL_OF_READONLY, NULL, NULL, NULL);
    if (!ds)
        return trs_err(ctx, TRS_ERR_IO, "image '%s': the written file cannot be read back: %s; the old file is kept",
                       path, err->msg[0] ? err->msg : "unreadable");
    n = GDALGetRasterCount(ds);
    if (GDALGetRasterXSize(ds) != w || GDALGetRasterYSize(ds) != h || n < 1 || n > channels) {
        GDALClose(ds);
        return trs_err(ctx, TRS_ERR_IO, "image '%s': the written file reads back as %dx%d with %d bands, not %dx%d; the old file is kept",
                       path, GDALGetRasterXSize(ds), GDALGetRasterYSize(ds), n, w, h);
    }
    row = trs_malloc((size_t)w);
    if (!row) {
        GDALClose(ds);
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory while checking it", path);
    }
    for (b = 1; b <= n && !rc; b++)
        for (y = 0; y < h && !rc; y++)
            if (GDALRasterIO(GDALGetRasterBand(ds, b), GF_Read, 0, y, w, 1, row, w, 1, GDT_Byte, 0, 0) != CE_None ||
                err->msg[0])
                rc = trs_err(ctx, TRS_ERR_IO, "image '%s': the written file is damaged (%s); the old file is kept",
                             path, err->msg[0] ? err->msg : "read error");
    trs_mfree(row);
    GDALClose(ds);
    return rc;
}

int io_raster_save_image(trs_ctx *ctx, const char *path, int w, int h, int channels,
                         const uint8_t *px, size_t row_stride)
{
    io_out out;
    io_raster_err err;
    int rc = io_out_begin(ctx, "image output", path, NULL, 0, &out);
    if (rc)
        return rc;
    /* PNG by the zlib writer: the OpenImageIO module is not loaded for it */
    uint32_t rows_crc = 0;
    rc = io_png_is_png(path) ? io_png_write(ctx, out.tmp, w, h, channels, px, row_stride, &rows_crc)
                             : io_image_write(ctx, out.tmp, w, h, channels, px, row_stride);
    if (!rc && io_png_is_png(path)) {
        /* read back: the header, and every byte as written (io_png_verify) */
        rc = io_png_verify(ctx, out.tmp, path, w, h, channels, rows_crc);
    } else if (!rc) {
        if (io_gdal_need(ctx, "image '%s'", path) == TRS_OK) {
            memset(&err, 0, sizeof err);
            CPLPushErrorHandlerEx(capture, &err);
            rc = check_raster(ctx, &err, out.tmp, path, w, h, channels);
            CPLPopErrorHandler();
        } else {
            rc = 1; /* GDAL cannot be loaded: the image was written without it, read it back the same way */
        }
        if (rc == 1) { /* a format GDAL does not read: read it back with OIIO */
            trs_image im;
            memset(&im, 0, sizeof im);
            rc = io_image_read(ctx, out.tmp, &im);
            if (rc)
                trs_err(ctx, TRS_ERR_IO, "image '%s': the written file cannot be read back; the old file is kept", path);
            trs_image_clear(&im);
        }
    } else {
        /* name the file the user asked for, not the temporary one */
        char cause[512];
        const char *m = trs_ctx_errmsg(ctx), *c = m ? strstr(m, "': ") : NULL;
        snprintf(cause, sizeof cause, "%s", c ? c + 3 : (m ? m : ""));
        trs_err(ctx, rc, "cannot write image '%s': %s; the old file is kept", path, cause);
    }
    if (rc) {
        io_out_abort(&out);
        return rc;
    }
    return io_out_commit(ctx, &out, -1);
}

static int write_geotiff(trs_ctx *ctx, const char *tmp, const char *path, int w, int h, int channels,
                         const uint8_t *px, size_t row_stride, const double gt[6],
                         const char *crs);

int io_raster_write_geotiff(trs_ctx *ctx, const char *path, int w, int h, int channels,
                            const uint8_t *px, size_t row_stride, const double gt[6],
                            const char *crs)
{
    io_out out;
    io_raster_err err;
    int rc = io_gdal_need(ctx, "GeoTIFF '%s'", path);
    if (rc)
        return rc;
    rc = io_out_begin(ctx, "GeoTIFF output", path, NULL, 0, &out);
    if (rc)
        return rc;
    rc = write_geotiff(ctx, out.tmp, path, w, h, channels, px, row_stride, gt, crs);
    if (!rc) {
        memset(&err, 0, sizeof err);
        CPLPushErrorHandlerEx(capture, &err);
        rc = check_raster(ctx, &err, out.tmp, path, w, h, channels);
        CPLPopErrorHandler();
        if (rc == 1)
            rc = trs_err(ctx, TRS_ERR_IO, "GeoTIFF '%s': GDAL does not recognise the written file; the old file is kept", path);
    }
    if (rc) {
        io_out_abort(&out);
        return rc;
    }
    return io_out_commit(ctx, &out, -1);
}

/* Writes the GeoTIFF into @p tmp (the temporary file beside the target);
 * messages name @p path, the file the user asked for, and the cause. */
static int write_geotiff(trs_ctx *ctx, const char *tmp, const char *path, int w, int h, int channels,
                         const uint8_t *px, size_t row_stride, const double gt[6],
                         const char *crs)
{
    io_raster_err err;
    GDALDriverH drv;
    GDALDatasetH ds;
    char **copts = NULL;
    int b, y, rc = TRS_OK;
    uint8_t *row;
    double g[6];
    if (w <= 0 || h <= 0 || (channels != 1 && channels != 3 && channels != 4))
        return trs_err(ctx, TRS_ERR_MISUSE, "GeoTIFF '%s': bad size %dx%dx%d", path, w, h, channels);
    if (!row_stride)
        row_stride = (size_t)w * (size_t)channels;
    row = trs_malloc((size_t)w);
    if (!row)
        return trs_err(ctx, TRS_ERR_NOMEM, "writing the GeoTIFF: out of memory");
    memset(&err, 0, sizeof err);
    CPLPushErrorHandlerEx(capture, &err);
    GDALAllRegister();
    drv = GDALGetDriverByName("GTiff");
    if (!drv) {
        CPLPopErrorHandler();
        trs_mfree(row);
        return trs_err(ctx, TRS_ERR_IO, "cannot write '%s': GDAL has no GTiff driver", path);
    }
    copts = CSLSetNameValue(copts, "COMPRESS", "DEFLATE");
    if (channels >= 3)
        copts = CSLSetNameValue(copts, "PHOTOMETRIC", "RGB");
    if (channels == 4)
        copts = CSLSetNameValue(copts, "ALPHA", "UNASSOCIATED");
    ds = GDALCreate(drv, tmp, w, h, channels, GDT_Byte, copts);
    CSLDestroy(copts);
    if (!ds) {
        CPLPopErrorHandler();
        trs_mfree(row);
        return trs_err(ctx, TRS_ERR_IO, "cannot create GeoTIFF '%s': %s; the old file is kept", path,
                       err.msg[0] ? err.msg : "GDAL error");
    }
    memcpy(g, gt, sizeof g);
    if (GDALSetGeoTransform(ds, g) != CE_None)
        rc = trs_err(ctx, TRS_ERR_IO, "GeoTIFF '%s': cannot set the geotransform: %s; the old file is kept", path,
                     err.msg[0] ? err.msg : "GDAL error");
    if (rc == TRS_OK && crs && crs[0]) {
        OGRSpatialReferenceH srs = OSRNewSpatialReference(NULL);
        char *wkt = NULL;
        if (!srs || OSRSetFromUserInput(srs, crs) != OGRERR_NONE || OSRExportToWkt(srs, &wkt) != OGRERR_NONE)
            rc = trs_err(ctx, TRS_ERR_CRS, "GeoTIFF '%s': cannot use CRS '%s': %s; the old file is kept", path, crs,
                         err.msg[0] ? err.msg : "not a CRS that GDAL/PROJ recognise (EPSG:n, WKT, PROJ string)");
        else if (GDALSetProjection(ds, wkt) != CE_None)
            rc = trs_err(ctx, TRS_ERR_IO, "GeoTIFF '%s': cannot set the CRS: %s; the old file is kept", path,
                         err.msg[0] ? err.msg : "GDAL error");
        CPLFree(wkt);
        if (srs)
            OSRDestroySpatialReference(srs);
    }
    for (b = 0; rc == TRS_OK && b < channels; b++) {
        GDALRasterBandH band = GDALGetRasterBand(ds, b + 1);
        if (channels == 4 && b == 3)
            GDALSetRasterColorInterpretation(band, GCI_AlphaBand);
        for (y = 0; y < h; y++) {
            const uint8_t *src = px + (size_t)y * row_stride;
            int x;
            for (x = 0; x < w; x++)
                row[x] = src[(size_t)x * (size_t)channels + (size_t)b];
            if (GDALRasterIO(band, GF_Write, 0, y, w, 1, row, w, 1, GDT_Byte, 0, 0) != CE_None) {
                rc = trs_err(ctx, TRS_ERR_IO, "cannot write GeoTIFF '%s': %s; the old file is kept", path,
                             err.msg[0] ? err.msg : "GDAL error");
                break;
            }
        }
    }
    GDALClose(ds);
    CPLPopErrorHandler();
    if (rc == TRS_OK && err.msg[0])
        rc = trs_err(ctx, TRS_ERR_IO, "cannot write GeoTIFF '%s': %s; the old file is kept", path, err.msg);
    trs_mfree(row);
    return rc;
}
