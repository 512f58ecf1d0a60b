/* image_module.c - loads the image module (libterrascene_image.so.0, the
 * OpenImageIO shim io_image.cpp) on the first image read or write and
 * forwards the io.h image calls to it, so libterrascene.so does not link
 * OpenImageIO and a process that touches no image never maps it.  The
 * module is looked for beside libterrascene.so (dladdr of this file's own
 * data), then in the installed library folder (TRS_IMAGE_MODULE_DIR,
 * PREFIX/lib).  Not in the static archive: that one links io_image.cpp
 * directly.  GPL-2.0-or-later. */
#define _GNU_SOURCE 1
#include "image_module.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#ifndef TRS_IMAGE_MODULE_DIR
#define TRS_IMAGE_MODULE_DIR "/usr/local/lib"
#endif

static pthread_mutex_t module_lock = PTHREAD_MUTEX_INITIALIZER;
static const trs_image_module *module_table; /* under module_lock */
static const char module_anchor;              /* an address inside libterrascene.so */

static size_t host_mem_budget(const trs_ctx *ctx)
{
    return ctx ? ctx->mem_budget : SIZE_MAX;
}

static const trs_image_host module_host = {
    TRS_IMAGE_MODULE_ABI, trs_err, trs_warn, trs_mallocarray, trs_mfree, host_mem_budget,
};

/* One dlopen try: the table, or NULL with the reason in @p why. */
static const trs_image_module *try_open(const char *path, char *why, size_t whysize)
{
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    void *sym;
    trs_image_module_open_fn open_fn;
    const trs_image_module *m;
    if (!h) {
        const char *e = dlerror();
        snprintf(why, whysize, "%s", e ? e : "unknown dlopen error");
        return NULL;
    }
    sym = dlsym(h, TRS_IMAGE_MODULE_ENTRY);
    if (!sym) {
        const char *e = dlerror();
        snprintf(why, whysize, "%s: not a terrascene image module (%s)", path, e ? e : "no entry");
        dlclose(h);
        return NULL;
    }
    memcpy(&open_fn, &sym, sizeof open_fn); /* object to function pointer (POSIX) */
    m = open_fn(&module_host);
    if (!m || m->abi != TRS_IMAGE_MODULE_ABI) {
        snprintf(why, whysize, "%s was built for another version of libterrascene", path);
        dlclose(h);
        return NULL;
    }
    return m; /* never closed: OpenImageIO keeps threads and plugins */
}

/* The module's table, loading it on first use; NULL with an error in @p ctx
 * naming @p what ("read image", ...), @p path, the module and dlerror. */
static const trs_image_module *module_get(trs_ctx *ctx, const char *what, const char *path)
{
    char beside[4096] = "", why1[1024] = "", why2[1024] = "";
    const trs_image_module *m;
    pthread_mutex_lock(&module_lock);
    m = module_table;
    if (!m) {
        Dl_info info;
        const char *slash;
        if (dladdr(&module_anchor, &info) && info.dli_fname && (slash = strrchr(info.dli_fname, '/')) &&
            (size_t)(slash - info.dli_fname) + sizeof TRS_IMAGE_MODULE_NAME + 1 < sizeof beside) {
            snprintf(beside, sizeof beside, "%.*s/%s", (int)(slash - info.dli_fname), info.dli_fname,
                     TRS_IMAGE_MODULE_NAME);
            m = try_open(beside, why1, sizeof why1);
        }
        if (!m)
            m = try_open(TRS_IMAGE_MODULE_DIR "/" TRS_IMAGE_MODULE_NAME, why2, sizeof why2);
        module_table = m;
    }
    pthread_mutex_unlock(&module_lock);
    if (!m)
        trs_err(ctx, TRS_ERR_IO,
                "cannot %s '%s': the image module " TRS_IMAGE_MODULE_NAME
                " (OpenImageIO) could not be loaded: %s%s%s (it is looked for beside libterrascene.so, then in "
                TRS_IMAGE_MODULE_DIR ")",
                what, path, why1, why1[0] ? "; " : "", why2);
    return m;
}

int io_image_read(trs_ctx *ctx, const char *path, trs_image *out)
{
    const trs_image_module *m;
    memset(out, 0, sizeof *out);
    m = module_get(ctx, "read image", path);
    return m ? m->image_read(ctx, path, out) : TRS_ERR_IO;
}

int io_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                   size_t row_stride)
{
    const trs_image_module *m = module_get(ctx, "write image", path);
    return m ? m->image_write(ctx, path, w, h, channels, pixels, row_stride) : TRS_ERR_IO;
}

int io_anim_open(trs_ctx *ctx, const char *path, int w, int h, double fps, io_anim **out)
{
    const trs_image_module *m;
    *out = NULL;
    m = module_get(ctx, "write animation", path);
    return m ? m->anim_open(ctx, path, w, h, fps, out) : TRS_ERR_IO;
}

/* An io_anim / io_stream exists only when the module is loaded. */
static const trs_image_module *module_loaded(void)
{
    const trs_image_module *m;
    pthread_mutex_lock(&module_lock);
    m = module_table;
    pthread_mutex_unlock(&module_lock);
    return m;
}

int io_anim_add(trs_ctx *ctx, io_anim *a, int channels, const uint8_t *px, size_t row_stride)
{
    return module_loaded()->anim_add(ctx, a, channels, px, row_stride);
}

int io_anim_close(trs_ctx *ctx, io_anim *a)
{
    return a ? module_loaded()->anim_close(ctx, a) : TRS_OK;
}

int io_stream_open(trs_ctx *ctx, const char *path, int w, int h, int channels, io_stream **out)
{
    const trs_image_module *m;
    *out = NULL;
    m = module_get(ctx, "write image", path);
    return m ? m->stream_open(ctx, path, w, h, channels, out) : TRS_ERR_IO;
}

int io_stream_write(trs_ctx *ctx, io_stream *s, int nrows, const uint8_t *px, size_t row_stride)
{
    return module_loaded()->stream_write(ctx, s, nrows, px, row_stride);
}

int io_stream_close(trs_ctx *ctx, io_stream *s)
{
    return s ? module_loaded()->stream_close(ctx, s) : TRS_OK;
}
