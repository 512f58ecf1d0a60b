/* cli_out.h - every file a CLI command writes goes through io_out (a
 * temporary file beside the target, checked, then renamed), and no output
 * may be one of the command's inputs.  GPL-2.0-or-later. */
#ifndef TRS_CLI_OUT_H
#define TRS_CLI_OUT_H

#include "cli.h"

#include <stdio.h>

typedef struct cli_outfile {
    trs_output *o;
    FILE *f;
    const char *path;
} cli_outfile;

/** Refuse (message, return 2) when any of the @p nouts outputs (NULL
 *  entries skipped) is one of the inputs of @p in (parcels, elevation,
 *  texture table, Shapefile sidecars included), one of the @p nextra
 *  extra input paths, or another of the outputs.  0 when all are distinct. */
int cli_out_check(const char *cmd, const cli_inputs *in, const char *const *outs, size_t nouts,
                  const char *const *extra, size_t nextra);

/** Refuse (message, return 2) when any of the @p nouts outputs (NULL
 *  entries skipped) is one of the texture images of @p scene's texture
 *  table (known only once the table is read: cli_out_check cannot see
 *  them).  0 when none is. */
int cli_out_check_images(const char *cmd, trs_ctx *ctx, const trs_scene *scene, const char *const *outs,
                         size_t nouts);

/** Open a temporary file for @p path ("w" or "wb"); NULL after a message. */
FILE *cli_out_open(const char *cmd, const char *path, const char *mode, cli_outfile *of);

/** Flush, close, check and rename into place; 0, or 1 after a message
 *  (the old file, if any, is then untouched). */
int cli_out_close(const char *cmd, cli_outfile *of);

/** Give up: close and remove the temporary file. */
void cli_out_discard(cli_outfile *of);

#endif
