/* export_web.c - the scene as a web page: a folder with index.html, the
 * scene as scene.glb (and scene_glb.js, the same bytes in base64 so that the
 * page also works opened from the disk, where browsers refuse fetch()), and
 * the viewer (viewer.js over three.js's three.min.js, copied from the web
 * assets folder that `make web-deps` fills from npm; nothing is fetched
 * from the network at view time).  GPL-2.0-or-later. */
#include "export.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* The build's web assets folder (build/web) and the installed one
 * (PREFIX/share/terrascene/web), set by the Makefile; tried in this order
 * after opts->web_assets and TERRASCENE_WEB_DIR. */
#ifndef TRS_WEB_DIR
#define TRS_WEB_DIR "build/web"
#endif
#ifndef TRS_WEB_DIR_INSTALLED
#define TRS_WEB_DIR_INSTALLED "/usr/local/share/terrascene/web"
#endif

/** The files of the viewer copied into every exported site. */
static const char *const web_files[] = {"index.html", "viewer.js", "three.min.js", "three.LICENSE"};
#define WEB_NFILES (sizeof web_files / sizeof web_files[0])

static char *join(const char *dir, const char *name)
{
    size_t a = strlen(dir), b = strlen(name);
    char *p = trs_malloc(a + b + 2);
    if (!p)
        return NULL;
    memcpy(p, dir, a);
    if (a && dir[a - 1] != '/')
        p[a++] = '/';
    memcpy(p + a, name, b + 1);
    return p;
}

static void base64(exp_buf *b, const unsigned char *d, size_t n)
{
    static const char tab[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    size_t i;
    char q[4];
    for (i = 0; i + 2 < n; i += 3) {
        unsigned v = (unsigned)d[i] << 16 | (unsigned)d[i + 1] << 8 | d[i + 2];
        q[0] = tab[v >> 18];
        q[1] = tab[(v >> 12) & 63];
        q[2] = tab[(v >> 6) & 63];
        q[3] = tab[v & 63];
        exp_buf_add(b, q, 4);
    }
    if (i < n) {
        unsigned v = (unsigned)d[i] << 16 | (i + 1 < n ? (unsigned)d[i + 1] << 8 : 0u);
        q[0] = tab[v >> 18];
        q[1] = tab[(v >> 12) & 63];
        q[2] = i + 1 < n ? tab[(v >> 6) & 63] : '=';
        q[3] = '=';
        exp_buf_add(b, q, 4);
    }
}

int exp_write_web(trs_ctx *ctx, const exp_scene *e, const char *dir)
{
    const char *assets = e->opts->web_assets;
    char *p = NULL, *src = NULL;
    unsigned char *data = NULL;
    size_t n = 0, i;
    exp_buf js;
    struct stat st;
    int rc = TRS_OK;
    memset(&js, 0, sizeof js);
    if (!assets || !assets[0])
        assets = getenv("TERRASCENE_WEB_DIR");
    if (!assets || !assets[0]) {
        struct stat bs;
        char *probe = join(TRS_WEB_DIR, "viewer.js");
        if (!probe)
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        assets = stat(probe, &bs) == 0 ? TRS_WEB_DIR : TRS_WEB_DIR_INSTALLED;
        trs_mfree(probe);
    }
    for (i = 0; i < WEB_NFILES; i++) {
        src = join(assets, web_files[i]);
        if (!src)
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        if (stat(src, &st) != 0) {
            rc = trs_err(ctx, TRS_ERR_IO,
                         "export: the web viewer's file '%s' is missing (%s): run `make web-deps` (three.js "
                         "from npm) or set TERRASCENE_WEB_DIR to a folder holding index.html, viewer.js, "
                         "three.min.js and three.LICENSE",
                         src, strerror(errno));
            trs_mfree(src);
            return rc;
        }
        trs_mfree(src);
    }
    if (stat(dir, &st) != 0) {
        if (mkdir(dir, 0777) != 0)
            return trs_err(ctx, TRS_ERR_IO, "export: cannot create the web page folder '%s': %s", dir, strerror(errno));
    } else if (!S_ISDIR(st.st_mode)) {
        return trs_err(ctx, TRS_ERR_MISUSE, "export: '%s' is a file, not a folder for the web page", dir);
    }
    /* the scene first (the long part), then the viewer */
    p = join(dir, "scene.glb");
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    rc = exp_write_gltf(ctx, e, p, 1);
    if (rc == TRS_OK)
        rc = exp_read_file(ctx, "the exported scene", p, &data, &n);
    trs_mfree(p);
    p = NULL;
    if (rc == TRS_OK) {
        exp_buf_lit(&js, "/* terrascene export --web: scene.glb in base64 (for pages opened from the disk) */\n"
                         "window.TRS_SCENE_GLB_BASE64 = \"");
        base64(&js, data, n);
        exp_buf_lit(&js, "\";\n");
        if (js.failed)
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    }
    trs_mfree(data);
    data = NULL;
    if (rc == TRS_OK) {
        p = join(dir, "scene_glb.js");
        rc = p ? exp_write_file(ctx, NULL, "web page", p, js.p, js.n) : trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        trs_mfree(p);
        p = NULL;
    }
    exp_buf_free(&js);
    for (i = 0; i < WEB_NFILES && rc == TRS_OK; i++) {
        src = join(assets, web_files[i]);
        p = join(dir, web_files[i]);
        if (!src || !p)
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        if (rc == TRS_OK)
            rc = exp_read_file(ctx, "web viewer file", src, &data, &n);
        if (rc == TRS_OK)
            rc = exp_write_file(ctx, NULL, "web page", p, data, n);
        trs_mfree(data);
        data = NULL;
        trs_mfree(src);
        trs_mfree(p);
        src = p = NULL;
    }
    return rc;
}
