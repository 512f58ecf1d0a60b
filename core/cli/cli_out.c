/* cli_out.c - the CLI's outputs through io_out (see cli_out.h).
 * GPL-2.0-or-later. */
#include "cli_out.h"
#include "io_vector.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

/* The file path of a "PATH[:LAYER]" spec (malloc'd by the core), or NULL. */
static char *spec_path(trs_ctx *ctx, const char *spec)
{
    char *path = NULL, *layer = NULL;
    if (!spec || io_vector_split_spec(ctx, spec, &path, &layer) != TRS_OK)
        return NULL;
    trs_mfree(layer);
    return path;
}

int cli_out_check(const char *cmd, const cli_inputs *in, const char *const *outs, size_t nouts,
                  const char *const *extra, size_t nextra)
{
    trs_ctx *ctx = NULL;
    char *ins[3] = {NULL, NULL, NULL};
    const char *names[3] = {"--parcels", "--elevation", "--textures"};
    size_t i, k;
    int bad = 0;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error(cmd, "out of memory");
        return 2;
    }
    if (in) {
        ins[0] = spec_path(ctx, in->parcels);
        ins[1] = spec_path(ctx, in->elevation);
        ins[2] = spec_path(ctx, in->textures);
    }
    for (i = 0; i < nouts && !bad; i++) {
        if (!outs[i])
            continue;
        for (k = 0; k < 3 && !bad; k++)
            if (ins[k] && io_out_collides(outs[i], ins[k])) {
                cli_error(cmd, "output '%s' is the %s input '%s' (or one of its files): refusing "
                          "to overwrite an input; choose another output path",
                          outs[i], names[k], ins[k]);
                bad = 1;
            }
        for (k = 0; k < nextra && !bad; k++)
            if (extra[k] && io_out_collides(outs[i], extra[k])) {
                cli_error(cmd, "output '%s' is the input '%s': refusing to overwrite an input; "
                          "choose another output path",
                          outs[i], extra[k]);
                bad = 1;
            }
        for (k = 0; k < i && !bad; k++)
            if (outs[k] && (!strcmp(outs[k], outs[i]) || io_out_same_file(outs[k], outs[i]))) {
                cli_error(cmd, "output '%s' is given twice", outs[i]);
                bad = 1;
            }
    }
    for (k = 0; k < 3; k++)
        trs_mfree(ins[k]);
    trs_ctx_destroy(ctx);
    return bad ? 2 : 0;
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
    if (io_out_begin(ctx, "output", path, NULL, 0, &of->o) != TRS_OK) {
        cli_error(cmd, "%s", trs_ctx_errmsg(ctx));
        trs_ctx_destroy(ctx);
        return NULL;
    }
    trs_ctx_destroy(ctx);
    of->f = fopen(of->o.tmp, mode);
    if (!of->f) {
        cli_error(cmd, "cannot write %s: %s", path, strerror(errno));
        io_out_abort(&of->o);
        return NULL;
    }
    return of->f;
}

int cli_out_close(const char *cmd, cli_outfile *of)
{
    trs_ctx *ctx = NULL;
    int bad, e = 0;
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
        io_out_abort(&of->o);
        return 1;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error(cmd, "out of memory");
        io_out_abort(&of->o);
        return 1;
    }
    if (io_out_commit(ctx, &of->o, -1) != TRS_OK) {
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
    io_out_abort(&of->o);
}
