/* cmd_export.c - `terrascene export`: the textured scene as glTF 2.0 (GLB or
 * .gltf), a textured OBJ + MTL, or a web page, through the library's export
 * format table (trs_scene_export).  GPL-2.0-or-later. */
#include "cli_opt.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void export_help(const cli_opt *opts)
{
    fputs("usage: terrascene export [input options] -o OUT.glb|OUT.gltf|OUT.obj|DIR/ [--web]\n"
          "       terrascene export --scene SCENE.gpkg [--stale-ok] -o OUT [options]\n"
          "                         [--method flatten|projection] [--mappings one|both]\n"
          "                         [--exaggeration E] [--outside include|omit]\n"
          "                         [--scale fit|metric[:METRES]] [--refine N] [--dem-tolerance M]\n"
          "\n"
          "Builds the scene as `render` does (selection, TIN, texture coordinates) and\n"
          "exports it (--scene: the scene file written by `terrascene build`, nothing\n"
          "rebuilt; its inputs are checked as by render --scene):\n"
          "  OUT.glb    glTF 2.0 binary, texture images embedded\n"
          "  OUT.gltf   glTF 2.0 JSON + OUT.bin + the texture images beside it\n"
          "             (OUT_<material>.png|jpg)\n"
          "  OUT.obj    textured Wavefront OBJ + OUT.mtl, the texture images copied beside\n"
          "             it (OUT_<material>.png|jpg, map_Kd names them): Blender and\n"
          "             MeshLab open it textured; 'v' in the working CRS (metres)\n"
          "  DIR --web  a web page: DIR/index.html + DIR/scene.glb + a three.js viewer\n"
          "             (orbit, parcel picking, the renderer's sun, a mapping toggle); it\n"
          "             needs no network (open it through any local web server)\n"
          "\n"
          "glTF layout: a node per parcel 'parcel_<fid>' (a primitive per connected part),\n"
          "node 'outside' (ground texture), a material per texture image (REPEAT sampler);\n"
          "extras per parcel (fid, vegetation, texture_id, areas, L2/Linf stretch) and on the\n"
          "asset (crs, crs_wkt, epsg, origin, z_scale, exaggeration, axes, mappings, sun,\n"
          "camera).  Axes x east, y up, z south; positions are float metres relative to\n"
          "the origin: X = origin[0] + x, Y = origin[1] - z, Z = origin[2] + y / exaggeration.\n"
          "\n"
          "options:\n",
          stdout);
    cli_opt_help(stdout, opts, 23);
    fputs("\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

int cmd_export(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_flatten_opts fo;
    trs_export_opts eo;
    const char *outp = NULL;
    int web = 0, both = 1, json = 0, status = 1;
    double dem_tol = NAN, t0, t1;
    int mix = TRS_MIX_DOMINANT, stale_ok = 0;
    const char *scene_file = NULL, *build_opt = NULL;

    cli_inputs_init(&in);
    trs_flatten_opts_init(&fo);
    trs_export_opts_init(&eo);
    {
        static const int methods[] = {TRS_MAP_FLATTEN, TRS_MAP_PROJECTION};
        static const int mixes[] = {TRS_MIX_DOMINANT, TRS_MIX_STRIPS};
        static const int one_both[] = {0, 1}, include_omit[] = {1, 0};
        int rc;
        cli_opt opts[] = {
            CLI_STR(
                "--output", "-o", &outp, "a .glb, .gltf or .obj path, or a folder with --web",
                CLI_HELP("-o, --output PATH", "the output (format by its extension; a folder with --web)")),
            CLI_FLAG("--web", NULL, &web, 1, CLI_HELP("--web", "PATH is a folder: write the web page there")),
            CLI_ENUM("--method", &eo.method, "flatten|projection", methods,
                     CLI_HELP("--method M", "main texture coordinates: flatten (default) or projection")),
            CLI_ENUM("--mappings", &both, "one|both", one_both,
                     CLI_HELP("--mappings one|both",
                              "glTF / web: also export the other mapping as TEXCOORD_1\n"
                              "(default both; the web page toggles between them)")),
            CLI_NUM("--exaggeration", &eo.exaggeration, 0, 1000, CLI_OPT_LO_OPEN, "a factor",
                    CLI_HELP("--exaggeration E",
                             "vertical exaggeration baked into the positions (default 1,\n"
                             "(0, 1000]; stated in the asset's extras)")),
            CLI_ENUM("--outside", &eo.outside, "include|omit", include_omit,
                     CLI_HELP("--outside include|omit", "land outside the parcels (default include)")),
            CLI_CUSTOM("--scale", &fo.scale, &fo.metres_per_repeat, cli_opt_scale, "fit or metric[:METRES]",
                       CLI_HELP("--scale S", "texture scale, as flatten: fit (default) or metric[:METRES]")),
            CLI_INT("--refine", &fo.refine, 0, 10000, "ARAP iterations",
                    CLI_HELP("--refine N", "ARAP iterations, as flatten (default 100)")),
            CLI_NUM("--dem-tolerance", &dem_tol, 1e-6, 1e6, 0, "metres",
                    CLI_HELP("--dem-tolerance M", "with a DEM: the TIN's largest vertical error (as tin)")),
            CLI_ENUM("--mix", &mix, "dominant|strips", mixes,
                     CLI_HELP("--mix dominant|strips",
                              "mixed-crop parcels as render: strips are primitives with\n"
                              "their crop's material (extras strip_vegetation, texture_id)")),
            CLI_STR("--scene", NULL, &scene_file, "a scene file from terrascene build",
                    CLI_HELP("--scene SCENE.gpkg", "export a scene file from terrascene build (no input\n"
                                                   "options; --scale, --refine, --dem-tolerance, --mix are\n"
                                                   "then build options)")),
            CLI_FLAG("--stale-ok", NULL, &stale_ok, 1,
                     CLI_HELP("--stale-ok", "with --scene: export it as built even if its inputs changed")),
            CLI_FLAG("--json", NULL, &json, 1, CLI_HELP("--json", "print a summary as JSON on stdout")),
            CLI_END,
        };
        const cli_opt *b;
        rc = cli_opt_parse("export", opts, &in, argc, argv, export_help);
        if (rc)
            return rc == 1 ? 0 : rc;
        for (b = opts; b->name; b++) /* a build option, refused with --scene */
            if (b->given && (b->dst == &fo.scale || b->dst == &fo.refine || b->dst == &dem_tol || b->dst == &mix))
                build_opt = b->name;
    }
    if (scene_file && (in.parcels || in.elevation || in.textures)) {
        cli_error("export", "--scene exports a built scene: give it without input options");
        return 2;
    }
    if (scene_file && build_opt) {
        cli_error("export", "%s is a build option: give it to terrascene build (the scene file holds the TIN and "
                            "texture coordinates as built)", build_opt);
        return 2;
    }
    if (stale_ok && !scene_file) {
        cli_error("export", "--stale-ok goes with --scene");
        return 2;
    }
    if (!outp) {
        cli_error("export", "no output: give -o OUT.glb, OUT.gltf, OUT.obj or -o DIR --web");
        return 2;
    }
    if (!scene_file && (!in.parcels || !in.elevation)) {
        cli_error("export", "give the inputs --parcels and --elevation (and --textures)");
        return 2;
    }
    if (web) {
        eo.format = TRS_EXPORT_WEB;
    } else {
        int f = trs_export_format_from_path(outp);
        if (f != TRS_EXPORT_GLB && f != TRS_EXPORT_GLTF && f != TRS_EXPORT_OBJ) {
            cli_error("export", "output '%s' must end in .glb, .gltf or .obj (or give --web for a folder)", outp);
            return 2;
        }
        eo.format = f;
    }
    eo.both_mappings = both;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("export", "out of memory");
        return 1;
    }
    if (in.threads)
        trs_ctx_set_threads(ctx, in.threads);
    trs_ctx_set_log(ctx, cli_log, NULL);
    if (scene_file) {
        trs_scene_load_opts lo;
        trs_scene_load_opts_init(&lo);
        lo.check = stale_ok ? TRS_SCENE_CHECK_WARN : TRS_SCENE_CHECK_INPUTS;
        if (trs_scene_load(ctx, scene_file, &lo, &scene) != TRS_OK) {
            cli_error("export", "%s%s", trs_ctx_errmsg(ctx),
                      strstr(trs_ctx_errmsg(ctx), "out of date") ? " (terrascene build; or --stale-ok)" : "");
            goto done;
        }
    } else if (cli_load_scene(ctx, &in, CLI_NEED_ELEVATION | (in.textures ? CLI_NEED_TEXTURES : 0u), &scene)) {
        goto done;
    } else {
        cli_stage_opts st;
        unsigned methods = 1u << eo.method;
        if (both && eo.format != TRS_EXPORT_OBJ)
            methods |= 1u << (1 - eo.method);
        cli_stage_opts_init(&st);
        st.uv_scale = fo.scale;
        st.uv_metres = fo.metres_per_repeat;
        st.refine = fo.refine;
        st.dem_tolerance = dem_tol;
        st.mix = mix;
        if (cli_run_stages("export", ctx, scene, &in, &st, methods, 0))
            goto done;
    }
    t0 = trs_clock_seconds();
    if (trs_scene_export(ctx, scene, outp, &eo, in.quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("export", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    t1 = trs_clock_seconds();
    {
        trs_scene_info info;
        trs_scene_get_info(ctx, scene, &info);
        if (!in.quiet)
            fprintf(stderr, "terrascene: export: %zu parcels, %zu triangles to '%s' in %.3f s\n", info.parcels,
                    info.tin_triangles, outp, t1 - t0);
        if (json) {
            printf("{\"output\": ");
            cli_json_str(stdout, outp);
            printf(", \"parcels\": %zu, \"triangles\": %zu, \"export_seconds\": ", info.parcels, info.tin_triangles);
            cli_json_num(stdout, t1 - t0);
            printf("}\n");
        }
    }
    status = 0;
done:
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return status;
}
