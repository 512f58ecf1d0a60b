/* io.h - the edges to GDAL/OGR, PROJ and OpenImageIO (io_*.c, io_image.cpp).
 * Only these files include foreign headers; they turn foreign errors into
 * trs status codes with the foreign message appended.  GPL-2.0-or-later. */
#ifndef TRS_IO_H
#define TRS_IO_H

#include "trs_internal.h"
#include "texture.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- io_image.cpp (OpenImageIO) ----
 * In libterrascene.so these eight calls are image_module.c's: it loads the
 * image module libterrascene_image.so.0 (io_image.cpp) on the first call and
 * forwards to it; a missing module is TRS_ERR_IO naming it and the file.
 * The static archive links io_image.cpp's own definitions. */
/** Read PNG/JPEG/TIFF/... into RGBA8 (grey/RGB expanded, alpha 255 when
 *  absent, 16-bit/float converted).  TRS_ERR_IO naming the file. */
int io_image_read(trs_ctx *ctx, const char *path, trs_image *out);
/** Write w x h pixels of @p channels (1, 3 or 4) 8-bit channels, format by
 *  extension (.png .jpg .jpeg .tif .tiff .exr ...).  TRS_ERR_IO. */
int io_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels,
                   const uint8_t *pixels, size_t row_stride);

/* ---- io_image.cpp: multi-frame images (animated GIF) ---- */
typedef struct io_anim io_anim;
/** Open @p path (format by extension; it must support several subimages,
 *  as OIIO's GIF writer does) for frames of w x h RGB8 at @p fps.
 *  TRS_ERR_IO naming the file (a format without frames: says so). */
int io_anim_open(trs_ctx *ctx, const char *path, int w, int h, double fps, io_anim **out);
/** Append one frame: @p channels (3 or 4: alpha dropped) 8-bit channels,
 *  rows of @p row_stride bytes (0: w * channels). */
int io_anim_add(trs_ctx *ctx, io_anim *a, int channels, const uint8_t *px, size_t row_stride);
/** Finish the file (TRS_ERR_MISUSE when no frame was added); frees @p a
 *  (NULL: no-op).  @p ctx may be NULL (no message). */
int io_anim_close(trs_ctx *ctx, io_anim *a);

/* ---- io_image.cpp: an image written band by band (PNG rows, TIFF strips) ---- */
typedef struct io_stream io_stream;
/** Open @p path (format by extension) for w x h pixels of @p channels
 *  (1, 3 or 4) 8-bit channels written top to bottom.  TRS_ERR_IO. */
int io_stream_open(trs_ctx *ctx, const char *path, int w, int h, int channels, io_stream **out);
/** The next @p nrows rows, @p row_stride bytes apart (0: w * channels). */
int io_stream_write(trs_ctx *ctx, io_stream *s, int nrows, const uint8_t *px, size_t row_stride);
/** Close (TRS_ERR_IO when rows are missing or the close fails); frees @p s.
 *  @p ctx may be NULL (no message). */
int io_stream_close(trs_ctx *ctx, io_stream *s);

/* ---- io_crs.c (PROJ) ---- */
/** Canonical name of a CRS text ("EPSG:n" when identifiable, else WKT2),
 *  its kind and unit: *projected = 1 for projected CRSs, *metres = 1 if its
 *  linear unit is the metre.  Malloc'd (trs_mfree). */
int io_crs_describe(trs_ctx *ctx, const char *crs, char **canonical, int *projected,
                    int *metres);
/** The UTM zone CRS ("EPSG:326zz" / "EPSG:327zz") for a lon/lat. */
int io_crs_utm_for(trs_ctx *ctx, double lon, double lat, char *buf, size_t bufsize);
/** Transform n points in place (x,y pairs at xy[2i], xy[2i+1]) from @p src
 *  to @p dst, both as accepted by PROJ; axis order is always x=east/lon,
 *  y=north/lat (traditional GIS order). */
int io_crs_transform(trs_ctx *ctx, const char *src, const char *dst, size_t n, double *xy,
                     size_t stride_doubles);
/** Scale factors of a projected CRS at one point (from PROJ's
 *  proj_factors): known = 0 when the CRS is not projected (geographic,
 *  engineering) or PROJ cannot differentiate it there. */
typedef struct io_crs_scale {
    int known;
    double meridional, parallel, areal; /* h, k, s */
    double worst;                       /* h or k, whichever is further from 1 */
    double error;                       /* max(|h-1|, |k-1|) (lengths) */
    double lon, lat;                    /* the point, degrees (NaN if not projected) */
} io_crs_scale;
/** Scale factors of @p crs at (x, y) given in that CRS.  TRS_ERR_CRS when
 *  the point cannot be brought to longitude/latitude. */
int io_crs_scale_at(trs_ctx *ctx, const char *crs, double x, double y, io_crs_scale *out);
/** The WKT2 (2019, one line) of @p crs; *wkt malloc'd (trs_mfree). */
int io_crs_wkt(trs_ctx *ctx, const char *crs, char **wkt);
/** Release the context's PROJ context (called by trs_ctx_destroy). */
void io_crs_ctx_release(trs_ctx *ctx);

#ifdef __cplusplus
}
#endif
#endif
