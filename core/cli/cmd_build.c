/* cmd_build.c - `terrascene build -o scene.gpkg`: run the stages a render
 * needs once (selection, TIN, both mappings) and write them as a scene
 * file (trs_scene_save) that `render --scene` uses without rebuilding.
 * GPL-2.0-or-later. */
#include "cli.h"
#include "cli_opt.h"
#include "cli_out.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *BUILD_HELP =
    "usage: terrascene build [input options] -o SCENE.gpkg [options]\n"
    "\n"
    "Builds what a render needs once (texture selection, the TIN, the flattening and\n"
    "the projection texture coordinates) and writes it as one GeoPackage scene file\n"
    "that `terrascene render --scene SCENE.gpkg` renders without rebuilding, any\n"
    "number of times, with any camera and shading options.  A GIS user can open it:\n"
    "  tin        one Polygon Z per triangle: parcel_fid (NULL outside), vegetation,\n"
    "             texture, flatten_u0..v2 / projection_u0..v2 (the corners' texture\n"
    "             coordinates), flatten_part / projection_part (surface index)\n"
    "  parcels    the parcels with their vegetation areas, the selected vegetation,\n"
    "             texture_id and texture\n"
    "  textures   the texture table (id, vegetation, image path)\n"
    "  terrascene_inputs    every input file with its size, mtime and SHA-256: render\n"
    "             --scene refuses a scene whose inputs changed since (names them)\n"
    "  terrascene_settings  working CRS, origin, the build options\n"
    "  terrascene_arrays    the same data as exact arrays (what render --scene reads)\n"
    "\n"
    "options: -o, --output SCENE.gpkg (required)\n"
    "         --scale fit|metric[:METRES] --refine N (texture coordinates, as render)\n"
    "         --dem-tolerance M (with a DEM, as render)\n"
    "         --mix dominant|strips (mixed-crop parcels, as render; the strips are kept)\n"
    "         --json (a summary on stdout)\n";

static int usage_err(const char *msg, const char *arg)
{
    fprintf(stderr, "terrascene build: %s%s%s (terrascene build --help)\n", msg, arg ? " " : "", arg ? arg : "");
    return 2;
}

static void build_help(const cli_opt *opts)
{
    (void)opts; /* the help is prose, its options checked by tests/cli/test_cli_options.py */
    fputs(BUILD_HELP, stdout);
    fputs(cli_input_help(), stdout);
}

int cmd_build(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_flatten_opts fo;
    trs_select_opts so;
    trs_tin_opts tin_o;
    trs_scene_save_opts sv;
    trs_scene_info info;
    const char *out = NULL, *specs[3], *roles[3];
    char settings[3 * 4096 + 2048]; /* three input paths of up to PATH_MAX and the rest */
    int rc = 1, uv_scale = TRS_SCALE_FIT, refine = -1, json = 0;
    double uv_metres = 0, dem_tol = NAN;
    int mix = TRS_MIX_DOMINANT;
    size_t n = 0;
    cli_inputs_init(&in);
    {
        static const int mixes[] = {TRS_MIX_DOMINANT, TRS_MIX_STRIPS};
        cli_opt opts[] = {
            CLI_STR("--output", "-o", &out, "a scene file path (.gpkg)", CLI_NOHELP),
            CLI_CUSTOM("--scale", &uv_scale, &uv_metres, cli_opt_scale, "fit or metric[:METRES]", CLI_NOHELP),
            CLI_INT("--refine", &refine, 0, 1000, "ARAP iterations", CLI_NOHELP),
            CLI_NUM("--dem-tolerance", &dem_tol, 1e-6, 1e6, 0, "metres", CLI_NOHELP),
            CLI_ENUM("--mix", &mix, "dominant|strips", mixes, CLI_NOHELP),
            CLI_FLAG("--json", NULL, &json, 1, CLI_NOHELP),
            CLI_END,
        };
        rc = cli_opt_parse("build", opts, &in, argc, argv, build_help);
        if (rc)
            return rc == 1 ? 0 : rc;
        rc = 1;
    }
    if (!out)
        return usage_err("give the scene file to write: -o SCENE.gpkg", NULL);
    {
        const char *outs[1] = {out};
        if (cli_out_check("build", &in, outs, 1, NULL, 0))
            return 2;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        fprintf(stderr, "terrascene build: out of memory\n");
        return 1;
    }
    if (in.threads > 0)
        trs_ctx_set_threads(ctx, in.threads);
    trs_ctx_set_log(ctx, cli_log, NULL);
    if (cli_load_scene(ctx, &in, CLI_NEED_ELEVATION | (in.textures ? CLI_NEED_TEXTURES : 0u), &scene))
        goto done;
    {
        cli_stage_opts st;
        cli_stage_opts_init(&st);
        st.uv_scale = uv_scale;
        st.uv_metres = uv_metres;
        st.refine = refine;
        st.dem_tolerance = dem_tol;
        st.mix = mix;
        /* both mappings; a render prepares its own */
        cli_stage_resolve(&in, &st, &so, &fo, &tin_o); /* the settings recorded below */
        if (cli_run_stages("build", ctx, scene, &in, &st, 1u << TRS_MAP_FLATTEN | 1u << TRS_MAP_PROJECTION, 0))
            goto done;
    }
    specs[n] = in.parcels, roles[n++] = "parcels";
    if (in.elevation)
        specs[n] = in.elevation, roles[n++] = "elevation";
    if (in.textures)
        specs[n] = in.textures, roles[n++] = "textures";
    snprintf(settings, sizeof settings,
             "parcels=%s\nvegetation=%s\nelevation=%s\nz_field=%s\ntextures=%s\nscale=%s\nmetres_per_repeat=%.17g\n"
             "refine=%d\ndem_tolerance=%.17g\nunused_type=%s\nmix=%s\n",
             in.parcels, in.veg ? in.veg : "", in.elevation ? in.elevation : "", in.z_field ? in.z_field : "",
             in.textures ? in.textures : "", uv_scale == TRS_SCALE_METRIC ? "metric" : "fit", fo.metres_per_repeat,
             fo.refine, tin_o.dem_tolerance, so.unused_type ? so.unused_type : "",
             mix == TRS_MIX_STRIPS ? "strips" : "dominant");
    trs_scene_save_opts_init(&sv);
    sv.ninputs = n;
    sv.inputs = specs;
    sv.input_roles = roles;
    sv.settings = settings;
    if (trs_scene_save(ctx, scene, out, &sv) != TRS_OK) {
        fprintf(stderr, "terrascene build: %s\n", trs_ctx_errmsg(ctx));
        goto done;
    }
    rc = 0;
    if (json && trs_scene_get_info(ctx, scene, &info) == TRS_OK) {
        printf("{\"scene\": ");
        cli_json_str(stdout, out);
        printf(", \"parcels\": %zu, \"tin_vertices\": %zu, \"tin_triangles\": %zu, \"crs\": ", info.parcels,
               info.tin_vertices, info.tin_triangles);
        cli_json_str(stdout, info.crs);
        printf("}\n");
    }
done:
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return rc;
}
