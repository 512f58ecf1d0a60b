/* cmd_select.c - `terrascene select`: each parcel's texture (the vegetation
 * with the largest area; ties: the earlier texture-table row; all zero or
 * NULL: the unused type), optionally written back to the parcel layer.
 * GPL-2.0-or-later.
 *
 * --json prints one object:
 *   {"parcels": [{"fid": 1, "vegetation": "wheat", "texture": "/abs/path.png",
 *                 "texture_id": 2}, ...],
 *    "written": false}                      (or, with --write:)
 *    "written": true, "field": "Texture_image", "write_method": "transaction"
 * With --write the texture field (created if missing) gets the absolute
 * image path of every parcel, all parcels or none: one transaction where
 * the format has them (GeoPackage, SQLite, PostGIS), else a temporary copy
 * that is re-opened and verified before it is renamed over the files (see
 * io_vector.h for links, encodings and journals).  Without --write nothing
 * on disk changes.  The JSON is printed only after a successful write. */
#include "cli_opt.h"

#include <stdlib.h>
#include <string.h>

static void select_help(const cli_opt *opts)
{
    fputs("usage: terrascene select --parcels PATH[:LAYER] --textures PATH [--write] [--json]\n"
          "\n"
          "Pick each parcel's texture: the vegetation field with the largest area; ties go\n"
          "to the field whose texture row comes first in the table; parcels whose areas are\n"
          "all zero or NULL get the --unused-type texture.  A vegetation field without a\n"
          "texture row, or an unreadable image, is an error listing every missing item.\n"
          "\n",
          stdout);
    cli_opt_help(stdout, opts, 27);
    fputs("\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

int cmd_select(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_scene_info info;
    trs_select_opts so;
    int json = 0, write = 0, check_images = 1, rc, method = 0, status = 1;
    size_t k, n = 0;
    int64_t *fids = NULL;
    const char **paths = NULL, **vegs = NULL;
    int64_t *tids = NULL;
    char used[64] = "";

    cli_inputs_init(&in);
    {
        cli_opt opts[] = {
            CLI_FLAG("--write", NULL, &write, 1,
                     CLI_HELP("--write", "store the absolute image path in the parcels'\n"
                                         "--texture-field (default Texture_image; Texture_im in\n"
                                         "Shapefiles), all parcels or none")),
            CLI_FLAG("--json", NULL, &json, 1,
                     CLI_HELP("--json", "one JSON object on stdout:\n"
                                        "{\"parcels\": [{\"fid\", \"vegetation\", \"texture\",\n"
                                        "\"texture_id\"}...], \"written\"} and, with --write,\n"
                                        "\"field\" and \"write_method\"")),
            CLI_FLAG("--no-check-images", NULL, &check_images, 0,
                     CLI_HELP("--no-check-images", "do not read the images (only the table)")),
            CLI_END,
        };
        rc = cli_opt_parse("select", opts, &in, argc, argv, select_help);
        if (rc)
            return rc == 1 ? 0 : rc;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("select", "out of memory");
        return 1;
    }
    rc = cli_load_scene(ctx, &in, CLI_NEED_TEXTURES | CLI_CRS_OPTIONAL, &scene);
    if (rc) {
        trs_ctx_destroy(ctx);
        return rc;
    }
    trs_select_opts_init(&so);
    so.unused_type = in.unused_type;
    so.check_images = check_images;
    if (trs_scene_select_textures(ctx, scene, &so) != TRS_OK) {
        cli_error("select", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    if (trs_scene_get_info(ctx, scene, &info) != TRS_OK) {
        cli_error("select", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    n = info.parcels;
    fids = calloc(n ? n : 1, sizeof *fids);
    tids = calloc(n ? n : 1, sizeof *tids);
    paths = calloc(n ? n : 1, sizeof *paths);
    vegs = calloc(n ? n : 1, sizeof *vegs);
    if (!fids || !tids || !paths || !vegs) {
        cli_error("select", "out of memory");
        goto done;
    }
    for (k = 0; k < n; k++) {
        size_t row = 0;
        if (trs_scene_parcel_fid(ctx, scene, k, &fids[k]) != TRS_OK ||
            trs_scene_parcel_texture(ctx, scene, k, &row, &vegs[k]) != TRS_OK ||
            trs_scene_texture_row(ctx, scene, row, &tids[k], NULL, &paths[k]) != TRS_OK) {
            cli_error("select", "%s", trs_ctx_errmsg(ctx));
            goto done;
        }
    }
    if (write) {
        if (trs_layer_write_field(ctx, in.parcels, in.texture_field, TRS_FIELD_STRING, n, fids,
                                  paths, NULL, used, sizeof used, &method) != TRS_OK) {
            if (method == TRS_WRITE_PARTIAL)
                cli_error("select", "%s", trs_ctx_errmsg(ctx));
            else
                cli_error("select", "nothing was written: %s", trs_ctx_errmsg(ctx));
            goto done;
        }
        if (!in.quiet)
            fprintf(stderr, "terrascene: wrote field '%s' of %zu parcels (%s)\n", used, n,
                    method == TRS_WRITE_TRANSACTION ? "one transaction"
                                                    : "temporary copy, verified, then renamed");
    }
    if (json) {
        printf("{\"parcels\": [");
        for (k = 0; k < n; k++) {
            printf("%s\n  {\"fid\": %lld, \"vegetation\": ", k ? "," : "", (long long)fids[k]);
            cli_json_str(stdout, vegs[k]);
            printf(", \"texture\": ");
            cli_json_str(stdout, paths[k]);
            printf(", \"texture_id\": %lld}", (long long)tids[k]);
        }
        printf("%s], \"written\": %s", n ? "\n" : "", write ? "true" : "false");
        if (write) {
            printf(", \"field\": ");
            cli_json_str(stdout, used);
            printf(", \"write_method\": \"%s\"",
                   method == TRS_WRITE_TRANSACTION ? "transaction" : "copy-rename");
        }
        printf("}\n");
    } else {
        for (k = 0; k < n; k++)
            printf("%lld\t%s\t%s\n", (long long)fids[k], vegs[k], paths[k]);
    }
    status = 0;
done:
    free(fids);
    free(tids);
    free(paths);
    free(vegs);
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return status;
}
