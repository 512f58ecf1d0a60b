/* cmd_tin.c - `terrascene tin`: build the constrained TIN and write it as a
 * GeoPackage (.gpkg: one Polygon Z per triangle, fields parcel_fid and
 * texture) or a Wavefront OBJ (.obj: shared vertices, groups per parcel).
 * GPL-2.0-or-later. */
#include "cli.h"
#include "cli_opt.h"
#include "cli_out.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void tin_help(const cli_opt *opts)
{
    fputs("usage: terrascene tin --parcels PATH[:LAYER] --elevation PATH[:LAYER]\n"
          "                      [--textures PATH] -o OUT.gpkg|OUT.obj [tin options]\n"
          "\n"
          "Build the constrained Delaunay TIN of the elevation with every parcel boundary\n"
          "as edges, each triangle tagged with its parcel (or \"outside\"), and write it in\n"
          "the working CRS:\n"
          "  .gpkg  layer 'tin', one Polygon Z feature per triangle, fields parcel_fid\n"
          "         (Integer64, NULL outside parcels), texture (the parcel's image path,\n"
          "         its strip's with --mix strips, the --unused-type texture outside; NULL\n"
          "         without --textures) and vegetation (the strip's or parcel's type; NULL\n"
          "         outside or without --textures)\n"
          "  .obj   'v x y z' once per vertex (shared by adjacent parcels), groups\n"
          "         'g parcel_<fid>' and 'g outside', faces 'f a b c' counter-clockwise\n"
          "         seen from above\n"
          "\n"
          "tin options:\n",
          stdout);
    cli_opt_help(stdout, opts, 27);
    fputs("\n"
          "rules: duplicate elevation points (same x, y, or within --snap of an earlier\n"
          "one) become one vertex with the mean Z; parcel vertices get Z by linear\n"
          "interpolation in the points' triangulation (for a DEM: the triangulation of\n"
          "its adaptively chosen cells, the DEM read in its own CRS, nodata never a\n"
          "height; or the input TIN's triangles); where the data stop being dense\n"
          "(points) or have none (DEM nodata, beyond the data) Z is extrapolated\n"
          "smoothly (trend plane + harmonic fill; warned with each parcel's\n"
          "extrapolated area);\n"
          "overlapping parcels: the overlap goes to the parcel that comes first (warned\n"
          "with fid pairs); gaps and slivers between parcels are \"outside\".\n\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

int cmd_tin(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_tin_opts to;
    trs_tin_view tv;
    const char *outp = NULL;
    int json = 0, status = 1, rc;
    size_t nout = 0;

    cli_inputs_init(&in);
    trs_tin_opts_init(&to);
    {
        static const int mixes[] = {TRS_MIX_DOMINANT, TRS_MIX_STRIPS};
        cli_opt opts[] = {
            CLI_STR("--output", "-o", &outp, "a .gpkg or .obj path",
                    CLI_HELP("-o, --output PATH", "output file (.gpkg or .obj), required")),
            CLI_NUM("--snap", &to.snap_tolerance, 0, 1e6, 0, "metres",
                    CLI_HELP("--snap M", "snap tolerance for nearly coincident parcel\n"
                                         "vertices/boundaries and elevation points,\n"
                                         "metres (default 0.01)")),
            CLI_NUM("--max-edge", &to.max_edge, 0, 1e9, 0, "metres, 0 = off",
                    CLI_HELP("--max-edge M", "refine: longest edge, metres (default 0 = off)")),
            CLI_NUM("--min-angle", &to.min_angle, 0, 30, 0, "degrees, 0 = off",
                    CLI_HELP("--min-angle DEG", "refine: smallest angle, degrees, <= 30 (default 0)")),
            CLI_FLAG("--use-parcel-z", NULL, &to.use_parcel_z, 1,
                     CLI_HELP("--use-parcel-z", "parcel vertices that carry Z are elevation points")),
            CLI_NUM("--dem-tolerance", &to.dem_tolerance, 1e-6, 1e6, 0, "metres",
                    CLI_HELP("--dem-tolerance M", "with a DEM: largest vertical error of the TIN at any\n"
                                                  "DEM cell centre inside the parcels, metres\n"
                                                  "(default 0.5); the DEM is triangulated adaptively")),
            CLI_ENUM("--mix", &to.mix, "dominant|strips", mixes,
                     CLI_HELP("--mix dominant|strips",
                              "a parcel with several vegetation types: its dominant\n"
                              "type's texture (default), or strips along its\n"
                              "crop-row bearing (the long side of its minimum-area\n"
                              "rectangle), one per type, areas proportional to\n"
                              "the types' areas, in texture-table order")),
            CLI_FLAG("--json", NULL, &json, 1, CLI_HELP("--json", "print a JSON summary on stdout")),
            CLI_END,
        };
        rc = cli_opt_parse("tin", opts, &in, argc, argv, tin_help);
        if (rc)
            return rc == 1 ? 0 : rc;
    }
    if (!outp) {
        cli_error("tin", "-o OUT.gpkg or -o OUT.obj is required (terrascene tin --help)");
        return 2;
    }
    {
        size_t n = strlen(outp);
        if (!((n > 5 && !strcasecmp(outp + n - 5, ".gpkg")) || (n > 4 && !strcasecmp(outp + n - 4, ".obj")))) {
            cli_error("tin", "output '%s' must end in .gpkg or .obj", outp);
            return 2;
        }
    }
    if (cli_out_check("tin", &in, &outp, 1, NULL, 0))
        return 2;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("tin", "out of memory");
        return 1;
    }
    rc = cli_load_scene(ctx, &in, CLI_NEED_ELEVATION, &scene);
    if (rc) {
        trs_ctx_destroy(ctx);
        return rc;
    }
    if (in.textures) {
        trs_select_opts so;
        trs_select_opts_init(&so);
        so.unused_type = in.unused_type;
        so.check_images = 0;
        if (trs_scene_select_textures(ctx, scene, &so) != TRS_OK) {
            cli_error("tin", "%s", trs_ctx_errmsg(ctx));
            goto done;
        }
    }
    if (trs_scene_build_tin(ctx, scene, &to, in.quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("tin", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    if (trs_scene_get_tin(ctx, scene, &tv) != TRS_OK) {
        cli_error("tin", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    if (trs_scene_write_tin(ctx, scene, outp) != TRS_OK) {
        cli_error("tin", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    nout = tv.triangles - tv.parcel_tri_start[tv.parcels];
    if (!in.quiet)
        fprintf(stderr, "terrascene: wrote %s: %zu vertices, %zu triangles (%zu outside parcels)\n", outp,
                tv.vertices, tv.triangles, nout);
    if (json) {
        printf("{\"output\": ");
        cli_json_str(stdout, outp);
        printf(", \"vertices\": %zu, \"triangles\": %zu, \"parcels\": %zu, \"outside_triangles\": %zu, "
               "\"origin\": [",
               tv.vertices, tv.triangles, tv.parcels, nout);
        cli_json_num(stdout, tv.origin[0]);
        printf(", ");
        cli_json_num(stdout, tv.origin[1]);
        printf(", ");
        cli_json_num(stdout, tv.origin[2]);
        printf("]}\n");
    }
    status = 0;
done:
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return status;
}
