/* image_module.h - the plain C function table between libterrascene.so and
 * its image module libterrascene_image.so.0 (io_image.cpp built with
 * -DTRS_IMAGE_MODULE), which the library loads with dlopen on the first
 * image read or write (image_module.c), so that a process that reads or
 * writes no image never maps OpenImageIO.  The module calls back into the
 * library only through trs_image_host (errors, warnings, the allocator).
 * GPL-2.0-or-later. */
#ifndef TRS_IMAGE_MODULE_H
#define TRS_IMAGE_MODULE_H

#include "io.h"

#ifdef __cplusplus
extern "C" {
#endif

/* File name of the module: looked for beside libterrascene.so, then in the
 * installed library folder (PREFIX/lib). */
#define TRS_IMAGE_MODULE_NAME "libterrascene_image.so.0"
/* Bumped whenever either table below changes. */
#define TRS_IMAGE_MODULE_ABI 1
/* The one symbol the module exports. */
#define TRS_IMAGE_MODULE_ENTRY "trs_image_module_open"

/** What the library lends the module (its error, warning and allocator). */
typedef struct trs_image_host {
    int abi; /* TRS_IMAGE_MODULE_ABI */
    int (*err)(trs_ctx *ctx, int code, const char *fmt, ...);
    void (*warn)(trs_ctx *ctx, const char *fmt, ...);
    void *(*mallocarray)(size_t count, size_t size);
    void (*mfree)(void *ptr);
    size_t (*mem_budget)(const trs_ctx *ctx); /* SIZE_MAX for a NULL ctx */
} trs_image_host;

/** The module's functions: the io.h image calls, one for one. */
typedef struct trs_image_module {
    int abi; /* TRS_IMAGE_MODULE_ABI */
    int (*image_read)(trs_ctx *ctx, const char *path, trs_image *out);
    int (*image_write)(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                       size_t row_stride);
    int (*anim_open)(trs_ctx *ctx, const char *path, int w, int h, double fps, io_anim **out);
    int (*anim_add)(trs_ctx *ctx, io_anim *a, int channels, const uint8_t *px, size_t row_stride);
    int (*anim_close)(trs_ctx *ctx, io_anim *a);
    int (*stream_open)(trs_ctx *ctx, const char *path, int w, int h, int channels, io_stream **out);
    int (*stream_write)(trs_ctx *ctx, io_stream *s, int nrows, const uint8_t *px, size_t row_stride);
    int (*stream_close)(trs_ctx *ctx, io_stream *s);
} trs_image_module;

/** The module's entry (TRS_IMAGE_MODULE_ENTRY): keeps @p host and returns its
 *  table, or NULL when host->abi is not the module's TRS_IMAGE_MODULE_ABI. */
typedef const trs_image_module *(*trs_image_module_open_fn)(const trs_image_host *host);

#ifdef __cplusplus
}
#endif

#endif
