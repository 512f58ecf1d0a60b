/* cmd_info.c - `terrascene info`: summarise the inputs.  GPL-2.0-or-later.
 *
 * --json prints one object:
 *   {"parcels": N, "parts": N, "points": N, "textures": N, "crs": "EPSG:32638",
 *    "extent": [xmin, ymin, xmax, ymax], "origin": [x, y, z],
 *    "vegetation_fields": ["corn", ...], "z_scale": 1,
 *    "parcels_layer": "parcels", "parcels_driver": "GPKG",
 *    "parcels_crs": "EPSG:32638" (the layer's own; null if none),
 *    "crs_choice": "parcels"|"utm"|"option" (the working CRS is the
 *      parcels' own, the UTM zone of their centre, or --crs),
 *    "crs_reason": "" | "geographic" | "not metres" | "scale error" (why
 *      the parcels' CRS was not kept),
 *    "crs_scale_factor": k of the working CRS at the parcels' centre,
 *    "parcels_crs_scale_factor": k of the parcels' CRS there (null if it is
 *      not projected), "crs_max_scale_error": 0.005,
 *    "centre_lonlat": [lon, lat],
 *    "elevation": {"kind": "points"|"tin"|"dem", "items": N} or null}
 * "textures" counts the rows of the texture table (0 without --textures);
 * "extent" covers the parcels and the elevation points, working CRS. */
#include "cli_opt.h"

#include <stdlib.h>
#include <string.h>

static void info_help(const cli_opt *opts)
{
    fputs("usage: terrascene info --parcels PATH[:LAYER] [--elevation ...] [--textures ...] [--json]\n"
          "\n"
          "Read the inputs, bring them into the working CRS and summarise them.\n"
          "\n",
          stdout);
    cli_opt_help(stdout, opts, 27);
    fputs("\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

int cmd_info(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_scene_info info;
    trs_crs_report cr;
    cli_sources src;
    char **veg = NULL;
    size_t nveg = 0, k;
    int json = 0, rc;

    cli_inputs_init(&in);
    {
        cli_opt opts[] = {
            CLI_FLAG("--json", NULL, &json, 1,
                     CLI_HELP("--json", "one JSON object on stdout: parcels, parts, points,\n"
                                        "textures (rows of the table), crs, extent,\n"
                                        "origin, vegetation_fields, z_scale, crs_choice\n"
                                        "(parcels|utm|option), crs_reason, crs_scale_factor,\n"
                                        "parcels_crs_scale_factor, centre_lonlat")),
            CLI_END,
        };
        rc = cli_opt_parse("info", opts, &in, argc, argv, info_help);
        if (rc)
            return rc == 1 ? 0 : rc;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("info", "out of memory");
        return 1;
    }
    rc = cli_load_scene_ex(ctx, &in, 0, &scene, &src);
    if (rc) {
        trs_ctx_destroy(ctx);
        return rc;
    }
    if (trs_scene_get_info(ctx, scene, &info) != TRS_OK ||
        trs_scene_get_crs_report(ctx, scene, &cr) != TRS_OK ||
        cli_split_list(in.veg, &veg, &nveg) != 0) {
        cli_error("info", "%s", trs_ctx_errmsg(ctx));
        trs_scene_destroy(scene);
        trs_ctx_destroy(ctx);
        return 1;
    }
    if (json) {
        printf("{\"parcels\": %zu, \"parts\": %zu, \"points\": %zu, \"textures\": %zu, \"crs\": ",
               info.parcels, info.parts, info.points, info.textures);
        cli_json_str(stdout, info.crs);
        printf(", \"extent\": [");
        for (k = 0; k < 4; k++) {
            if (k)
                printf(", ");
            cli_json_num(stdout, info.extent[k]);
        }
        printf("], \"origin\": [");
        for (k = 0; k < 3; k++) {
            if (k)
                printf(", ");
            cli_json_num(stdout, info.origin[k]);
        }
        printf("], \"vegetation_fields\": [");
        for (k = 0; k < nveg; k++) {
            if (k)
                printf(", ");
            cli_json_str(stdout, veg[k]);
        }
        printf("], \"z_scale\": ");
        cli_json_num(stdout, in.z_scale);
        printf(", \"parcels_layer\": ");
        cli_json_str(stdout, src.parcels_layer);
        printf(", \"parcels_driver\": ");
        cli_json_str(stdout, src.parcels_driver);
        printf(", \"parcels_crs\": ");
        if (src.parcels_crs[0])
            cli_json_str(stdout, src.parcels_crs);
        else
            printf("null");
        printf(", \"crs_choice\": ");
        cli_json_str(stdout, cr.choice_name);
        printf(", \"crs_reason\": ");
        cli_json_str(stdout, cr.reason);
        printf(", \"crs_scale_factor\": ");
        cli_json_num(stdout, cr.scale_factor);
        printf(", \"parcels_crs_scale_factor\": ");
        cli_json_num(stdout, cr.parcels_scale_factor);
        printf(", \"crs_max_scale_error\": ");
        cli_json_num(stdout, cr.max_scale_error);
        printf(", \"centre_lonlat\": [");
        cli_json_num(stdout, cr.centre_lonlat[0]);
        printf(", ");
        cli_json_num(stdout, cr.centre_lonlat[1]);
        printf("]");
        printf(", \"elevation\": ");
        if (src.elevation_kind) {
            printf("{\"kind\": \"%s\", \"items\": %zu}", src.elevation_kind,
                   src.elevation_items);
        } else {
            printf("null");
        }
        printf("}\n");
    } else {
        printf("parcels:           %zu (%zu polygon parts), layer '%s' (%s)\n", info.parcels,
               info.parts, src.parcels_layer, src.parcels_driver);
        printf("elevation points:  %zu\n", info.points);
        if (src.elevation_kind)
            printf("elevation source:  %s, %zu items\n", src.elevation_kind, src.elevation_items);
        printf("texture rows:      %zu\n", info.textures);
        printf("working CRS:       %s (%s%s%s, scale factor %.6g at the centre)\n", info.crs,
               cr.choice == TRS_CRS_FROM_PARCELS ? "the parcels' CRS"
               : cr.choice == TRS_CRS_FROM_UTM   ? "UTM zone of the parcels' centre"
                                                 : "--crs",
               cr.reason[0] ? "; parcels' CRS: " : "", cr.reason, cr.scale_factor);
        printf("extent:            %.3f %.3f %.3f %.3f\n", info.extent[0], info.extent[1],
               info.extent[2], info.extent[3]);
        printf("local origin:      %.3f %.3f %.3f\n", info.origin[0], info.origin[1],
               info.origin[2]);
        printf("vegetation fields:");
        for (k = 0; k < nveg; k++)
            printf(" %s", veg[k]);
        printf("\n");
    }
    cli_free_list(veg, nveg);
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return 0;
}
