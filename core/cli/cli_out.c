/* cli_out.c - the CLI's outputs through the library's safe output files
 * (trs_output_*; see cli_out.h).
 * GPL-2.0-or-later. */
#include "cli_out.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

int cli_out_check(const char *cmd, const cli_inputs *in, const char *const *outs, size_t nouts,
                  const char *const *extra, size_t nextra)
{
    trs_ctx *ctx = NULL;
    const char *ins[3] = {NULL, NULL, NULL};
    const char *names[3] = {"--parcels", "--elevation", "--textures"};
    size_t i, k;
    int bad = 0;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error(cmd, "out of memory");
        return 2;
    }
    if (in) {
        ins[0] = in->parcels;
        ins[1] = in->elevation;
        ins[2] = in->textures;
    }
    for (i = 0; i < nouts && !bad; i++) {
        if (!outs[i])
            continue;
        for (k = 0; k < 3 && !bad; k++)
            if (ins[k] && trs_output_collides(ctx, outs[i], ins[k])) {
                cli_error(cmd, "output '%s' is the %s input '%s' (or one of its files): refusing "
                          "to overwrite an input; choose another output path",
                          outs[i], names[k], ins[k]);
                bad = 1;
            }
        for (k = 0; k < nextra && !bad; k++)
            if (extra[k] && trs_output_collides(ctx, outs[i], extra[k])) {
                cli_error(cmd, "output '%s' is the input '%s': refusing to overwrite an input; "
                          "choose another output path",
                          outs[i], extra[k]);
                bad = 1;
            }
        for (k = 0; k < i && !bad; k++)
            if (outs[k] && (!strcmp(outs[k], outs[i]) || trs_same_file(outs[k], outs[i]))) {
                cli_error(cmd, "output '%s' is given twice", outs[i]);
                bad = 1;
            }
    }
    trs_ctx_destroy(ctx);
    return bad ? 2 : 0;
}

int cli_out_check_images(const char *cmd, trs_ctx *ctx, const trs_scene *scene, const char *const *outs,
                         size_t nouts)
{
    trs_scene_info info;
    size_t i, k;
    if (!scene || trs_scene_get_info(ctx, scene, &info) != TRS_OK)
        return 0;
    for (k = 0; k < info.textures; k++) {
        int64_t id;
        const char *veg, *path;
        if (trs_scene_texture_row(ctx, scene, k, &id, &veg, &path) != TRS_OK || !path)
            continue;
        for (i = 0; i < nouts; i++)
            if (outs[i] && trs_output_collides(ctx, outs[i], path)) {
                cli_error(cmd, "output '%s' is the texture image of '%s' (texture table row %zu): refusing to "
                               "overwrite an input; choose another output path", outs[i], veg ? veg : "", k + 1);
                return 2;
            }
    }
    return 0;
}

FILE *cli_out_open(const char *cmd, const char *path, const char *mode, cli_outfile *of)
{
    trs_ctx *ctx = NULL;
    memset(of, 0, sizeof *of);
    of->path = path;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error(cmd, "out of memory");
        return NULL;
    }
    if (trs_output_begin(ctx, path, &of->o) != TRS_OK) {
        cli_error(cmd, "%s", trs_ctx_errmsg(ctx));
        trs_ctx_destroy(ctx);
        return NULL;
    }
    trs_ctx_destroy(ctx);
    of->f = fopen(trs_output_tmp_path(of->o), mode);
    if (!of->f) {
        cli_error(cmd, "cannot write %s: %s", path, strerror(errno));
        trs_output_abort(of->o);
        of->o = NULL;
        return NULL;
    }
    return of->f;
}

int cli_out_close(const char *cmd, cli_outfile *of)
{
    trs_ctx *ctx = NULL;
    int bad, e = 0, rc;
    if (!of->f)
        return 1;
    bad = fflush(of->f) != 0 || ferror(of->f);
    if (bad)
        e = errno;
    if (fclose(of->f) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    of->f = NULL;
    if (bad) {
        cli_error(cmd, "writing %s failed: %s; the old file, if any, is kept", of->path,
                  e ? strerror(e) : "I/O error");
        trs_output_abort(of->o);
        of->o = NULL;
        return 1;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error(cmd, "out of memory");
        trs_output_abort(of->o);
        of->o = NULL;
        return 1;
    }
    rc = trs_output_commit(ctx, of->o);
    of->o = NULL;
    if (rc != TRS_OK) {
        cli_error(cmd, "%s", trs_ctx_errmsg(ctx));
        trs_ctx_destroy(ctx);
        return 1;
    }
    trs_ctx_destroy(ctx);
    return 0;
}

void cli_out_discard(cli_outfile *of)
{
    if (of->f)
        fclose(of->f);
    of->f = NULL;
    trs_output_abort(of->o);
    of->o = NULL;
}
