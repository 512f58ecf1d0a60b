/* api_output.c - the output edge in the API: safe output files (a
 * temporary file beside the target, checked, renamed: trs_output_*),
 * output-is-input checks, and the image writers (PNG/JPEG/TIFF, GeoTIFF).
 * Validates its public arguments (like every api_<stage>.c).
 * GPL-2.0-or-later. */
#include "trs_internal.h"
#include "io.h"
#include "io_out.h"
#include "io_raster.h"
#include "io_vector.h"

#include <string.h>

/* ---- safe output files ----------------------------------------------------- */

struct trs_output {
    io_out o;
};

TRS_API int trs_output_begin(trs_ctx *ctx, const char *path, trs_output **out)
{
    trs_output *o;
    int rc;
    if (out)
        *out = NULL;
    if (!ctx || !path || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_output_begin: NULL argument");
    if (!(o = trs_calloc(1, sizeof *o)))
        return trs_err(ctx, TRS_ERR_NOMEM, "output '%s': out of memory", path);
    if ((rc = io_out_begin(ctx, "output", path, NULL, 0, &o->o)) != TRS_OK) {
        trs_mfree(o);
        return rc;
    }
    *out = o;
    return TRS_OK;
}

TRS_API const char *trs_output_tmp_path(const trs_output *o)
{
    return o ? o->o.tmp : NULL;
}

TRS_API int trs_output_commit(trs_ctx *ctx, trs_output *o)
{
    int rc;
    if (!ctx || !o) {
        trs_output_abort(o);
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_output_commit: NULL argument");
    }
    rc = io_out_commit(ctx, &o->o, -1);
    trs_mfree(o);
    return rc;
}

TRS_API void trs_output_abort(trs_output *o)
{
    if (!o)
        return;
    io_out_abort(&o->o);
    trs_mfree(o);
}

TRS_API int trs_output_collides(trs_ctx *ctx, const char *output, const char *input_spec)
{
    char *path = NULL, *layer = NULL;
    int hit;
    if (!ctx || !output || !input_spec || io_vector_split_spec(ctx, input_spec, &path, &layer) != TRS_OK)
        return 0;
    hit = io_out_collides(output, path) != 0;
    trs_mfree(path);
    trs_mfree(layer);
    return hit;
}

TRS_API int trs_same_file(const char *a, const char *b)
{
    return a && b && io_out_same_file(a, b) != 0;
}

static int check_pixels(trs_ctx *ctx, const char *fn, const char *path, int w, int h, int channels,
                        const uint8_t *px, size_t row_stride)
{
    if (!ctx || !path || !px)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: NULL argument", fn);
    if (w < 1 || h < 1 || (channels != 1 && channels != 3 && channels != 4))
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: '%s': %d x %d pixels of %d channels (need >= 1 x 1 of 1, 3 or 4)",
                       fn, path, w, h, channels);
    if (row_stride && row_stride < (size_t)w * (size_t)channels)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: '%s': row stride %zu < %d x %d bytes", fn, path,
                       row_stride, w, channels);
    return TRS_OK;
}

TRS_API int trs_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels,
                            const uint8_t *px, size_t row_stride)
{
    int rc = check_pixels(ctx, "trs_image_write", path, w, h, channels, px, row_stride);
    if (rc != TRS_OK)
        return rc;
    return io_raster_save_image(ctx, path, w, h, channels, px,
                          row_stride ? row_stride : (size_t)w * (size_t)channels);
}

TRS_API int trs_image_write_geotiff(trs_ctx *ctx, const char *path, int w, int h, int channels,
                                    const uint8_t *px, size_t row_stride, const double gt[6],
                                    const char *crs)
{
    int rc = check_pixels(ctx, "trs_image_write_geotiff", path, w, h, channels, px, row_stride);
    if (rc != TRS_OK)
        return rc;
    if (!gt)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_image_write_geotiff: NULL geotransform");
    return io_raster_write_geotiff(ctx, path, w, h, channels, px,
                                   row_stride ? row_stride : (size_t)w * (size_t)channels, gt, crs);
}
