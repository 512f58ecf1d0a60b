/* io_png.h - an 8-bit PNG writer on zlib alone (io_png.c), so that writing
 * a rendered image does not load the OpenImageIO module (its start-up, some
 * 150 shared libraries, costs more than a small render).  GPL-2.0-or-later. */
#ifndef TRS_IO_PNG_H
#define TRS_IO_PNG_H

#include "trs_internal.h"

/** zlib level and strategy of the PNG writer.  Measured on a 1280 x 800
 *  render of the sample, the rows filtered as io_png_write does: run-length
 *  matching (Z_RLE) deflates in 22 ms for 1.253 MB, level 2 in 37 ms for
 *  1.242 MB, level 6 (OpenImageIO's default) in 114 ms for 1.217 MB. */
#define IO_PNG_ZLEVEL 1
#define IO_PNG_ZSTRATEGY Z_RLE

/** Nonzero if @p path ends in ".png" (any case). */
int io_png_is_png(const char *path);

/** Write w x h pixels of @p channels (1 grey, 3 RGB, 4 RGBA straight alpha)
 *  8-bit channels, rows of @p row_stride bytes (0: w * channels), top row
 *  first, as a PNG (no gamma, colour-space or text chunk), deflated on
 *  trs_ctx_nthreads threads; *file_crc (when not NULL) gets the CRC-32 of
 *  every byte it wrote, for io_png_verify.  TRS_ERR_MISUSE for a bad size,
 *  TRS_ERR_IO naming the file, TRS_ERR_NOMEM. */
int io_png_write(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                 size_t row_stride, uint32_t *file_crc);

/** Re-open the PNG @p path and check it is what io_png_write wrote: the
 *  signature, the header (w x h, 8-bit, the colour type of @p channels),
 *  the IEND at its end, and the CRC-32 of all its bytes equal to
 *  @p file_crc.  What it protects: the bytes a new open reads back are
 *  exactly the bytes the writer produced (no write lost or cut short, as
 *  on a full disk, no byte changed), before the temporary file replaces
 *  the target.  It does not inflate the pixels again: that the writer's
 *  stream decodes to the image is its tests' job (tests/python/
 *  test_png_writer.py: Pillow, GDAL and OpenImageIO read every pixel
 *  back), and a CRC re-read costs a millisecond where a decode cost 20 on
 *  a 1280 x 800 render.  TRS_ERR_IO naming @p target (the file the user
 *  asked for) and what is wrong; the caller keeps the old file.
 *  TRS_ERR_NOMEM. */
int io_png_verify(trs_ctx *ctx, const char *path, const char *target, int w, int h, int channels,
                  uint32_t file_crc);

#endif
