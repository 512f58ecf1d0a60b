/* export_web.c - the scene as a web page: a folder with index.html, the
 * scene as scene.glb and a three.js viewer (copied from the web assets
 * folder; nothing is fetched at view time).  GPL-2.0-or-later. */
#include "export.h"

int exp_write_web(trs_ctx *ctx, const exp_scene *e, const char *dir)
{
    (void)e;
    return trs_err(ctx, TRS_ERR_MISUSE, "export: '%s': the web page export is not available yet", dir);
}
