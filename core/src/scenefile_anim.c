/* scenefile_anim.c - scene outputs written as they are rendered:
 * animations (trs_animation_*: one frame at a time) and images written band
 * by band (trs_image_stream_*: print-size stills in bounded memory).
 * Argument checks and the safe output around io_image.cpp's writers.
 * GPL-2.0-or-later. */
#include "io.h"
#include "io_out.h"

#include <math.h>
#include <string.h>
#include <strings.h>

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
    { /* the one format written: said with the user's path, not the temporary file's and OIIO's words */
        const char *dot = strrchr(path, '.');
        if (!dot || strchr(dot, '/') || strcasecmp(dot, ".gif"))
            return trs_err(ctx, TRS_ERR_IO, "animation '%s': only GIF animations are written (give a .gif path)",
                           path);
    }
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

/** Largest streamed image side (pixels). */
#define STREAM_MAX_SIDE 65536

struct trs_image_stream {
    io_out out;
    io_stream *s;
};

TRS_API int trs_image_stream_begin(trs_ctx *ctx, const char *path, int w, int h, int channels,
                                   trs_image_stream **out)
{
    trs_image_stream *st;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out || !path || !*path)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_image_stream_begin: NULL argument");
    *out = NULL;
    if (w < 1 || h < 1 || w > STREAM_MAX_SIDE || h > STREAM_MAX_SIDE || (channels != 1 && channels != 3 && channels != 4))
        return trs_err(ctx, TRS_ERR_MISUSE, "image '%s': %d x %d x %d channels (sides 1 .. %d, 1, 3 or 4 channels)",
                       path, w, h, channels, STREAM_MAX_SIDE);
    st = trs_calloc(1, sizeof *st);
    if (!st)
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory", path);
    if ((rc = io_out_begin(ctx, "image output", path, NULL, 0, &st->out)) != TRS_OK) {
        trs_mfree(st);
        return rc;
    }
    if ((rc = io_stream_open(ctx, st->out.tmp, w, h, channels, &st->s)) != TRS_OK) {
        io_out_abort(&st->out);
        trs_mfree(st);
        return rc;
    }
    *out = st;
    return TRS_OK;
}

TRS_API int trs_image_stream_write(trs_ctx *ctx, trs_image_stream *st, int nrows, const uint8_t *px,
                                   size_t row_stride)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!st || (!px && nrows))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_image_stream_write: NULL argument");
    return io_stream_write(ctx, st->s, nrows, px, row_stride);
}

TRS_API int trs_image_stream_end(trs_ctx *ctx, trs_image_stream *st)
{
    int rc;
    if (!ctx) {
        trs_image_stream_abort(st);
        return TRS_ERR_MISUSE;
    }
    if (!st)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_image_stream_end: NULL stream");
    rc = io_stream_close(ctx, st->s);
    st->s = NULL;
    if (rc == TRS_OK)
        rc = io_out_commit(ctx, &st->out, -1);
    else
        io_out_abort(&st->out);
    trs_mfree(st);
    return rc;
}

TRS_API void trs_image_stream_abort(trs_image_stream *st)
{
    if (!st)
        return;
    io_stream_close(NULL, st->s);
    io_out_abort(&st->out);
    trs_mfree(st);
}
