/* cmd_export.c - `terrascene export`: the textured scene as glTF 2.0 (GLB or
 * .gltf), a textured OBJ + MTL, or a web page, through the library's export
 * format table (trs_scene_export).  GPL-2.0-or-later. */
#include "cli.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void help(FILE *f)
{
    fprintf(f,
            "usage: terrascene export [input options] -o OUT.glb|OUT.gltf|OUT.obj|DIR/ [--web]\n"
            "                         [--method flatten|projection] [--mappings one|both]\n"
            "                         [--exaggeration E] [--outside include|omit]\n"
            "                         [--scale fit|metric[:METRES]] [--refine N] [--dem-tolerance M]\n\n"
            "Builds the scene as `render` does (selection, TIN, texture coordinates) and\n"
            "exports it:\n"
            "  OUT.glb    glTF 2.0 binary, texture images embedded\n"
            "  OUT.gltf   glTF 2.0 JSON + OUT.bin + the texture images beside it\n"
            "             (OUT_<material>.png|jpg)\n"
            "  OUT.obj    textured Wavefront OBJ + OUT.mtl, the texture images copied beside\n"
            "             it (OUT_<material>.png|jpg, map_Kd names them): Blender and\n"
            "             MeshLab open it textured; 'v' in the working CRS (metres)\n"
            "  DIR --web  a web page: DIR/index.html + DIR/scene.glb + a three.js viewer\n"
            "             (orbit, parcel picking, the renderer's sun, a mapping toggle); it\n"
            "             needs no network (open it through any local web server)\n\n"
            "glTF layout: a node per parcel 'parcel_<fid>' (a primitive per connected part),\n"
            "node 'outside' (ground texture), a material per texture image (REPEAT sampler);\n"
            "extras per parcel (fid, vegetation, texture_id, areas, L2/Linf stretch) and on the\n"
            "asset (crs, crs_wkt, epsg, origin, z_scale, exaggeration, axes, mappings, sun,\n"
            "camera).  Axes x east, y up, z south; positions are float metres relative to\n"
            "the origin: X = origin[0] + x, Y = origin[1] - z, Z = origin[2] + y / exaggeration.\n\n"
            "options:\n"
            "  -o, --output PATH    the output (format by its extension; a folder with --web)\n"
            "  --web                PATH is a folder: write the web page there\n"
            "  --method M           main texture coordinates: flatten (default) or projection\n"
            "  --mappings one|both  glTF / web: also export the other mapping as TEXCOORD_1\n"
            "                       (default both; the web page toggles between them)\n"
            "  --exaggeration E     vertical exaggeration baked into the positions (default 1,\n"
            "                       (0, 1000]; stated in the asset's extras)\n"
            "  --outside include|omit  land outside the parcels (default include)\n"
            "  --scale S            texture scale, as flatten: fit (default) or metric[:METRES]\n"
            "  --refine N           ARAP iterations, as flatten (default 100)\n"
            "  --dem-tolerance M    with a DEM: the TIN's largest vertical error (as tin)\n"
            "  --mix dominant|strips  mixed-crop parcels as render: strips are primitives with\n"
            "                       their crop's material (extras strip_vegetation, texture_id)\n"
            "  --json               print a summary as JSON on stdout\n\n%s",
            cli_input_help());
}

static int bad(const char *opt, const char *v, const char *want)
{
    cli_error("export", "%s '%s': %s", opt, v ? v : "", want);
    return 2;
}

static int num(const char *v, double lo, double hi, double *out)
{
    char *end;
    double d;
    if (!v)
        return -1;
    errno = 0;
    d = strtod(v, &end);
    if (errno || end == v || *end || !isfinite(d) || d < lo || d > hi)
        return -1;
    *out = d;
    return 0;
}

int cmd_export(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_flatten_opts fo;
    trs_export_opts eo;
    const char *outp = NULL;
    int i = 1, web = 0, both = 1, json = 0, status = 1;
    double dem_tol = NAN, t0, t1;
    int mix = TRS_MIX_DOMINANT;

    cli_inputs_init(&in);
    trs_flatten_opts_init(&fo);
    trs_export_opts_init(&eo);
    while (i < argc) {
        int r;
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            help(stdout);
            return 0;
        }
        if (!strcmp(a, "--web") || !strcmp(a, "--json")) {
            if (a[2] == 'w')
                web = 1;
            else
                json = 1;
            i++;
            continue;
        }
        if (!strcmp(a, "-o") || !strcmp(a, "--output")) {
            if (!v)
                return bad(a, v, "needs a path");
            outp = v;
        } else if (!strcmp(a, "--method")) {
            if (v && !strcmp(v, "flatten"))
                eo.method = TRS_MAP_FLATTEN;
            else if (v && !strcmp(v, "projection"))
                eo.method = TRS_MAP_PROJECTION;
            else
                return bad(a, v, "expected flatten or projection");
        } else if (!strcmp(a, "--mappings")) {
            if (v && !strcmp(v, "one"))
                both = 0;
            else if (v && !strcmp(v, "both"))
                both = 1;
            else
                return bad(a, v, "expected one or both");
        } else if (!strcmp(a, "--outside")) {
            if (v && !strcmp(v, "include"))
                eo.outside = 1;
            else if (v && !strcmp(v, "omit"))
                eo.outside = 0;
            else
                return bad(a, v, "expected include or omit");
        } else if (!strcmp(a, "--exaggeration")) {
            if (num(v, 1e-9, 1000, &eo.exaggeration) || eo.exaggeration <= 0)
                return bad(a, v, "expected a factor in (0, 1000]");
        } else if (!strcmp(a, "--scale")) {
            if (cli_parse_scale("export", v, &fo.scale, &fo.metres_per_repeat))
                return 2;
        } else if (!strcmp(a, "--refine")) {
            double d;
            if (num(v, 0, 10000, &d) || d != floor(d))
                return bad(a, v, "expected an integer in [0, 10000]");
            fo.refine = (int)d;
        } else if (!strcmp(a, "--dem-tolerance")) {
            if (num(v, 1e-6, 1e6, &dem_tol))
                return bad(a, v, "expected metres in [1e-6, 1e6]");
        } else if (!strcmp(a, "--mix")) {
            if (!v || (strcmp(v, "dominant") && strcmp(v, "strips")))
                return bad(a, v, "expected dominant or strips");
            mix = strcmp(v, "strips") ? TRS_MIX_DOMINANT : TRS_MIX_STRIPS;
        } else {
            r = cli_parse_input_option(&in, argc, argv, &i);
            if (r < 0)
                return 2;
            if (r == 0) {
                cli_error("export", "unknown option '%s' (terrascene export --help)", a);
                return 2;
            }
            continue;
        }
        i += 2;
    }
    if (!outp) {
        cli_error("export", "no output: give -o OUT.glb, OUT.gltf, OUT.obj or -o DIR --web");
        return 2;
    }
    if (!in.parcels || !in.elevation) {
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
    if (cli_load_scene(ctx, &in, CLI_NEED_ELEVATION | (in.textures ? CLI_NEED_TEXTURES : 0u), &scene))
        goto done;
    {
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
