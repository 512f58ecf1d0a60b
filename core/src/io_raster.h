/* io_raster.h - georeferenced raster output through GDAL (io_raster.c).
 * GPL-2.0-or-later. */
#ifndef TRS_IO_RASTER_H
#define TRS_IO_RASTER_H

#include "trs_internal.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Write w x h pixels of @p channels (1, 3 or 4) 8-bit bands as a GeoTIFF
 *  with GDAL geotransform @p gt (pixel corners) and CRS @p crs (EPSG:n,
 *  WKT or PROJ text; NULL or "" = none).  RGBA gets alpha as band 4.
 *  TRS_ERR_IO (with GDAL's message), TRS_ERR_CRS, TRS_ERR_NOMEM. */
int io_raster_write_geotiff(trs_ctx *ctx, const char *path, int w, int h, int channels,
                            const uint8_t *px, size_t row_stride, const double gt[6],
                            const char *crs);

/** Write an image by extension (io_image_write: .png .jpg .tif ...) through
 *  a temporary file beside @p path, read back and checked (GDAL, or OIIO
 *  for formats GDAL does not read) before it replaces @p path (io_out.h).
 *  The GeoTIFF writer above does the same. */
int io_raster_save_image(trs_ctx *ctx, const char *path, int w, int h, int channels,
                         const uint8_t *px, size_t row_stride);

#ifdef __cplusplus
}
#endif
#endif
