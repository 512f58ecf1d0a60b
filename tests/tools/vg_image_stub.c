/* vg_image_stub.c - image I/O stand-in for the valgrind build of the C tests.
 * OpenImageIO pulls in libhwy, whose start-up code executes an instruction
 * valgrind does not emulate (SIGILL in hwy::platform::TimerResolution), so
 * `make test-valgrind` links the C tests with this file instead of
 * io_image.cpp: reading or writing an image fails cleanly with TRS_ERR_IO,
 * naming the file, exactly like an unreadable file. */
#include "io.h"

#include <string.h>

int io_image_read(trs_ctx *ctx, const char *path, trs_image *out)
{
    memset(out, 0, sizeof *out);
    return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': image I/O is not built into this test binary", path);
}

int io_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                   size_t row_stride)
{
    (void)w;
    (void)h;
    (void)channels;
    (void)pixels;
    (void)row_stride;
    return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': image I/O is not built into this test binary", path);
}
