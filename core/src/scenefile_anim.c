/* scenefile_anim.c - animations from rendered frames (trs_animation_*):
 * argument checks and the safe output around io_image.cpp's multi-frame
 * writer.  GPL-2.0-or-later. */
#include "io.h"
#include "io_out.h"

#include <math.h>
#include <string.h>

/** Largest frame side of an animation (pixels) and frame-rate range. */
#define ANIM_MAX_SIDE 16384
#define ANIM_MIN_FPS 0.01
#define ANIM_MAX_FPS 100.0

struct trs_animation {
    io_out out;
    io_anim *a;
    int w, h, frames;
};

TRS_API int trs_animation_begin(trs_ctx *ctx, const char *path, int w, int h, double fps, trs_animation **out)
{
    trs_animation *an;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || !path || !*path)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_animation_begin: NULL argument");
    *out = NULL;
    if (w < 1 || h < 1 || w > ANIM_MAX_SIDE || h > ANIM_MAX_SIDE)
        return trs_err(ctx, TRS_ERR_MISUSE, "animation '%s': frame size %d x %d is outside 1 .. %d pixels a side", path,
                       w, h, ANIM_MAX_SIDE);
    if (!(fps >= ANIM_MIN_FPS && fps <= ANIM_MAX_FPS))
        return trs_err(ctx, TRS_ERR_MISUSE, "animation '%s': %g frames per second is outside %g .. %g", path, fps,
                       ANIM_MIN_FPS, ANIM_MAX_FPS);
    an = trs_calloc(1, sizeof *an);
    if (!an)
        return trs_err(ctx, TRS_ERR_NOMEM, "animation '%s': out of memory", path);
    if ((rc = io_out_begin(ctx, "animation", path, NULL, 0, &an->out)) != TRS_OK) {
        trs_mfree(an);
        return rc;
    }
    if ((rc = io_anim_open(ctx, an->out.tmp, w, h, fps, &an->a)) != TRS_OK) {
        io_out_abort(&an->out);
        trs_mfree(an);
        return rc;
    }
    an->w = w;
    an->h = h;
    *out = an;
    return TRS_OK;
}

TRS_API int trs_animation_add_frame(trs_ctx *ctx, trs_animation *an, int channels, const uint8_t *px,
                                    size_t row_stride)
{
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!an || !px)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_animation_add_frame: NULL argument");
    if ((channels != 3 && channels != 4) || (row_stride && row_stride < (size_t)an->w * (size_t)channels))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_animation_add_frame: %d channels / row stride %zu (3 or 4 channels, "
                                            "stride >= %d x channels)", channels, row_stride, an->w);
    rc = io_anim_add(ctx, an->a, channels, px, row_stride);
    if (rc == TRS_OK)
        an->frames++;
    return rc;
}

TRS_API int trs_animation_end(trs_ctx *ctx, trs_animation *an)
{
    int rc;
    if (!ctx) {
        trs_animation_abort(an);
        return TRS_ERR_MISUSE;
    }
    if (!an)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_animation_end: NULL animation");
    rc = io_anim_close(ctx, an->a);
    an->a = NULL;
    if (rc == TRS_OK)
        rc = io_out_commit(ctx, &an->out, -1);
    else
        io_out_abort(&an->out);
    trs_mfree(an);
    return rc;
}

TRS_API void trs_animation_abort(trs_animation *an)
{
    if (!an)
        return;
    io_anim_close(NULL, an->a); /* messages need a context: none here */
    io_out_abort(&an->out);
    trs_mfree(an);
}
