/* cmd_flatten.c - `terrascene flatten`: texture coordinates by surface
 * flattening or top-down projection, written as a textured Wavefront OBJ
 * (+ MTL) and a metrics JSON file.  GPL-2.0-or-later. */
#include "cli.h"
#include "cli_opt.h"
#include "cli_out.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void json_distortion(FILE *f, const trs_distortion *d)
{
    fputs("\"triangles\": ", f);
    fprintf(f, "%zu", d->triangles);
    fputs(", \"surface_area\": ", f);
    cli_json_num(f, d->surface_area);
    fputs(", \"l2_stretch\": ", f);
    cli_json_num(f, d->l2_stretch);
    fputs(", \"linf_stretch\": ", f);
    cli_json_num(f, d->linf_stretch);
    fputs(", \"angle_distortion\": ", f);
    cli_json_num(f, d->angle_distortion);
    fputs(", \"area_distortion\": ", f);
    cli_json_num(f, d->area_distortion);
    fprintf(f, ", \"flipped\": %zu, \"mirrored\": %zu", d->flipped, d->mirrored);
}

/* The OBJ through the library's export table: parcels only, map_Kd naming
 * the texture table's images where they are (the layout flatten -o has
 * always written). */
static int write_obj(trs_ctx *ctx, trs_scene *scene, const char *outp, int method, const char *header)
{
    trs_export_opts eo;
    trs_export_opts_init(&eo);
    eo.format = TRS_EXPORT_OBJ;
    eo.method = method;
    eo.both_mappings = 0;
    eo.outside = 0;
    eo.copy_textures = 0;
    eo.producer = "flatten";
    eo.comment = header;
    if (trs_scene_export(ctx, scene, outp, &eo, NULL, NULL) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    return 0;
}

static void flatten_help(const cli_opt *opts)
{
    fputs("usage: terrascene flatten [input options] --method flatten|projection\n"
          "                          --scale fit|metric[:METRES] [--refine N]\n"
          "                          [-o OUT.obj] [--metrics OUT.json]\n"
          "\n"
          "Per-parcel texture coordinates.  flatten: fast-marching geodesic distances\n"
          "on each parcel surface, classical (or landmark) MDS to the plane, never\n"
          "mirrored, then local/global ARAP iterations from the MDS map or the\n"
          "projection (the lower ARAP energy) until converged, bounded by the projection\n"
          "(never worse in L2 or Linf stretch where it is a valid map), rotated so that\n"
          "map north points to texture +v; projection: u, v from x, y (top-down draping).\n"
          "\n"
          "options:\n",
          stdout);
    cli_opt_help(stdout, opts, 23);
    fputs("\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

/* What the command line asks for. */
typedef struct flatten_args {
    cli_inputs in;
    trs_flatten_opts fo;
    trs_tin_opts to;
    const char *outp, *metp, *azfield;
    double az_all;
    int json;
} flatten_args;

/* The option table: 0, 1 (--help printed) or 2 (usage error, printed). */
static int flatten_parse(flatten_args *fa, int argc, char **argv)
{
    static const int methods[] = {TRS_MAP_FLATTEN, TRS_MAP_PROJECTION};
    static const int mixes[] = {TRS_MIX_DOMINANT, TRS_MIX_STRIPS};
    int rc;
    cli_opt opts[] = {
        CLI_ENUM("--method", &fa->fo.method, "flatten|projection", methods,
                 CLI_HELP("--method M", "flatten (default) or projection")),
        CLI_CUSTOM("--scale", &fa->fo.scale, &fa->fo.metres_per_repeat, cli_opt_scale,
                   "fit or metric[:METRES]",
                   CLI_HELP("--scale S", "fit (default): each parcel surface fills [0,1]^2, aspect\n"
                                         "kept; metric[:METRES]: one texture repeat per METRES of\n"
                                         "ground (default 25)")),
        CLI_INT("--refine", &fa->fo.refine, 0, 10000, "ARAP iterations",
                CLI_HELP("--refine N", "most ARAP iterations (default 100; 0 = plain MDS); the\n"
                                       "refinement stops earlier when an iteration lowers the\n"
                                       "ARAP energy by less than 1e-4 of itself (converged)")),
        CLI_NUM("--azimuth", &fa->az_all, -HUGE_VAL, HUGE_VAL, 0, "degrees clockwise from north",
                CLI_HELP("--azimuth DEG", "texture +v points to this ground bearing (degrees\n"
                                          "clockwise from north) on every parcel (default 0: north)")),
        CLI_STR("--azimuth-field", NULL, &fa->azfield, "a numeric field name",
                CLI_HELP("--azimuth-field NAME", "per-parcel bearing from a numeric field of the parcel\n"
                                                 "layer (NULL: --azimuth or north)")),
        CLI_ENUM("--mix", &fa->to.mix, "dominant|strips", mixes,
                 CLI_HELP("--mix dominant|strips", "TIN: a parcel with several vegetation types gets\n"
                                                   "strips of each type (as tin; default dominant)")),
        CLI_SIZE("--landmarks", &fa->fo.landmarks, 0, 100000000, "landmark count, 0 = automatic",
                 CLI_HELP("--landmarks K", "force landmark MDS with K landmarks (default: automatic\n"
                                           "by the memory budget; no MDS where the projection is\n"
                                           "within 1e-5 of an isometry, as on gentle land)")),
        CLI_STR("--output", "-o", &fa->outp, "an .obj path",
                CLI_HELP("-o, --output OUT.obj",
                         "textured OBJ: 'v' in the working CRS (metres), 'vt' with\n"
                         "v up, one group per parcel surface 'g parcel_<fid>' (the\n"
                         "k-th part of a multi-part parcel 'g parcel_<fid>_<k>',\n"
                         "k from 1), faces 'f v/vt'; only parcels; OUT.mtl beside it\n"
                         "with one material per texture image (--textures), else\n"
                         "one grey material")),
        CLI_STR("--metrics", NULL, &fa->metp, "a .json path",
                CLI_HELP("--metrics OUT.json",
                         "per-parcel distortion (Sander L2/Linf stretch, angle and\n"
                         "area distortion, flipped and mirrored triangles) and totals;\n"
                         "flatten: per parcel surface ('parts') the ARAP iterations,\n"
                         "final and starting energy, converged, start (mds or\n"
                         "projection) and guard (none, blend, projection, off)")),
        CLI_FLAG("--json", NULL, &fa->json, 1, CLI_HELP("--json", "print the totals as JSON on stdout")),
        CLI_END,
    };
    memset(fa, 0, sizeof *fa);
    cli_inputs_init(&fa->in);
    trs_flatten_opts_init(&fa->fo);
    trs_tin_opts_init(&fa->to);
    rc = cli_opt_parse("flatten", opts, &fa->in, argc, argv, flatten_help);
    if (rc)
        return rc;
    if (fa->outp) {
        size_t n = strlen(fa->outp);
        if (!(n > 4 && !strcasecmp(fa->outp + n - 4, ".obj"))) {
            cli_error("flatten", "output '%s' must end in .obj", fa->outp);
            return 2;
        }
    }
    {
        const char *outs[2] = {fa->outp, fa->metp};
        if (cli_out_check("flatten", &fa->in, outs, 2, NULL, 0))
            return 2;
    }
    return 0;
}

/* The per-parcel bearings of texture +v (--azimuth, --azimuth-field) into
 * *az (malloc'd, NULL when north everywhere).  0, or 1 after a message. */
static int parcel_azimuths(trs_ctx *ctx, trs_scene *scene, const flatten_args *fa, double **az)
{
    trs_scene_info info;
    double *field;
    size_t k;
    *az = NULL;
    if (!fa->azfield && fa->az_all == 0)
        return 0;
    if (trs_scene_get_info(ctx, scene, &info) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    *az = malloc((info.parcels + 1) * sizeof **az);
    if (!*az) {
        cli_error("flatten", "out of memory");
        return 1;
    }
    for (k = 0; k < info.parcels; k++)
        (*az)[k] = fa->az_all;
    if (!fa->azfield)
        return 0;
    field = malloc((info.parcels + 1) * sizeof *field);
    if (!field) {
        cli_error("flatten", "out of memory");
        return 1;
    }
    if (trs_scene_read_parcel_numbers(ctx, scene, fa->in.parcels, fa->azfield, field) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        free(field);
        return 1;
    }
    for (k = 0; k < info.parcels; k++)
        if (isfinite(field[k]))
            (*az)[k] = field[k];
    free(field);
    return 0;
}

/* The inputs read, the texture selection (with --textures) and the TIN.
 * 0, or 1 after a message. */
static int flatten_load(trs_ctx *ctx, const flatten_args *fa, trs_scene **scene)
{
    const cli_inputs *in = &fa->in;
    if (cli_load_scene(ctx, in, CLI_NEED_ELEVATION, scene))
        return 1;
    if (in->textures) {
        trs_select_opts so;
        trs_select_opts_init(&so);
        so.unused_type = in->unused_type;
        so.check_images = 0;
        if (trs_scene_select_textures(ctx, *scene, &so) != TRS_OK) {
            cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
            return 1;
        }
    }
    if (trs_scene_build_tin(ctx, *scene, &fa->to, in->quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    return 0;
}

static const char *guard_name(int guard)
{
    return guard == 0 ? "none" : guard == 1 ? "blend" : guard == 2 ? "projection" : "off";
}

/* One parcel's object of the metrics file; the refinement tallies added
 * to @p parts_n, @p parts_conv, @p it_max.  0, or 1 after a message. */
static int metrics_parcel(FILE *mf, trs_ctx *ctx, trs_scene *scene, const trs_flatten_opts *fo,
                          const trs_uv_view *uvv, const trs_tin_view *tv, size_t p, size_t *parts_n,
                          size_t *parts_conv, int *it_max)
{
    trs_distortion d;
    int64_t fid = 0;
    size_t t, np = 0, k;
    int32_t ncomp = 0;
    const trs_flatten_part *fp = NULL;
    if (trs_scene_get_distortion(ctx, scene, fo->method, p, &d) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    trs_scene_parcel_fid(ctx, scene, p, &fid);
    for (t = tv->parcel_tri_start[p]; t < tv->parcel_tri_start[p + 1]; t++)
        if (uvv->tri_component[t] + 1 > ncomp)
            ncomp = uvv->tri_component[t] + 1;
    fprintf(mf, "%s\n  {\"fid\": %lld, \"surfaces\": %d, ", p ? "," : "", (long long)fid, ncomp);
    json_distortion(mf, &d);
    if (fo->method == TRS_MAP_FLATTEN) {
        if (trs_scene_get_flatten_parts(ctx, scene, fo->method, p, &np, &fp) != TRS_OK) {
            cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
            return 1;
        }
        fputs(", \"parts\": [", mf);
        for (k = 0; k < np; k++) {
            fprintf(mf, "%s{\"triangles\": %zu, \"iterations\": %d, \"energy\": ", k ? ", " : "",
                    fp[k].triangles, fp[k].iterations);
            cli_json_num(mf, fp[k].energy);
            fputs(", \"energy_start\": ", mf);
            cli_json_num(mf, fp[k].energy_start);
            fprintf(mf, ", \"converged\": %s, \"start\": \"%s\", \"guard\": \"%s\"}",
                    fp[k].converged ? "true" : "false", fp[k].start ? "projection" : "mds",
                    guard_name(fp[k].guard));
            (*parts_n)++;
            *parts_conv += fp[k].converged != 0;
            if (fp[k].iterations > *it_max)
                *it_max = fp[k].iterations;
        }
        fputs("]", mf);
    }
    fputs("}", mf);
    return 0;
}

/* --metrics OUT.json: per-parcel distortion and totals (the layout in
 * --help).  0, or 1 after a message. */
static int write_metrics(trs_ctx *ctx, trs_scene *scene, const flatten_args *fa, const trs_distortion *tot,
                         double seconds)
{
    const trs_flatten_opts *fo = &fa->fo;
    trs_uv_view uvv;
    trs_tin_view tv;
    cli_outfile of;
    size_t parts_n = 0, parts_conv = 0, p;
    int it_max = 0;
    FILE *mf = cli_out_open("flatten", fa->metp, "w", &of);
    if (!mf)
        return 1;
    trs_scene_get_uv(ctx, scene, fo->method, &uvv);
    trs_scene_get_tin(ctx, scene, &tv);
    fprintf(mf, "{\"method\": \"%s\", \"scale\": \"%s\", \"metres_per_repeat\": ",
            fo->method == TRS_MAP_FLATTEN ? "flatten" : "projection", fo->scale == TRS_SCALE_FIT ? "fit" : "metric");
    cli_json_num(mf, fo->scale == TRS_SCALE_FIT ? NAN : fo->metres_per_repeat);
    fprintf(mf, ", \"refine\": %d, \"seconds\": ", fo->method == TRS_MAP_FLATTEN ? fo->refine : 0);
    cli_json_num(mf, seconds);
    fputs(",\n \"parcels\": [", mf);
    for (p = 0; p < tv.parcels; p++)
        if (metrics_parcel(mf, ctx, scene, fo, &uvv, &tv, p, &parts_n, &parts_conv, &it_max)) {
            cli_out_discard(&of);
            return 1;
        }
    fputs("],\n \"total\": {", mf);
    json_distortion(mf, tot);
    fputs("}", mf);
    if (fo->method == TRS_MAP_FLATTEN)
        fprintf(mf, ",\n \"refinement\": {\"parts\": %zu, \"converged\": %zu, \"iterations_max\": %d}", parts_n,
                parts_conv, it_max);
    fputs("}\n", mf);
    return cli_out_close("flatten", &of) ? 1 : 0;
}

/* The OBJ, the metrics file, the summary on stderr and --json.  0, or 1
 * after a message. */
static int flatten_outputs(trs_ctx *ctx, trs_scene *scene, const flatten_args *fa, double seconds)
{
    const trs_flatten_opts *fo = &fa->fo;
    const char *mname = fo->method == TRS_MAP_FLATTEN ? "flatten" : "projection";
    trs_scene_info info;
    trs_distortion tot;
    char header[160];
    int refine = fo->method == TRS_MAP_FLATTEN ? fo->refine : 0;
    if (fo->scale == TRS_SCALE_FIT)
        snprintf(header, sizeof header, "method %s, scale fit, refine %d", mname, refine);
    else
        snprintf(header, sizeof header, "method %s, scale metric:%.6g, refine %d", mname, fo->metres_per_repeat,
                 refine);
    if (fa->outp && write_obj(ctx, scene, fa->outp, fo->method, header))
        return 1;
    if (trs_scene_get_info(ctx, scene, &info) != TRS_OK ||
        trs_scene_get_distortion(ctx, scene, fo->method, (size_t)-1, &tot) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    if (fa->metp && write_metrics(ctx, scene, fa, &tot, seconds))
        return 1;
    if (!fa->in.quiet)
        fprintf(stderr,
                "terrascene: flatten (%s): %zu parcels in %.3f s: L2 stretch %.4f, Linf %.3f, "
                "%zu flipped, %zu mirrored triangles\n",
                mname, info.parcels, seconds, tot.l2_stretch, tot.linf_stretch, tot.flipped, tot.mirrored);
    if (fa->json) {
        printf("{\"method\": \"%s\", \"seconds\": ", mname);
        cli_json_num(stdout, seconds);
        printf(", \"total\": {");
        json_distortion(stdout, &tot);
        printf("}}\n");
    }
    return 0;
}

int cmd_flatten(int argc, char **argv)
{
    flatten_args fa;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    double *az = NULL, t0;
    int status = 1, rc;

    rc = flatten_parse(&fa, argc, argv);
    if (rc)
        return rc == 1 ? 0 : rc;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("flatten", "out of memory");
        return 1;
    }
    if (fa.in.threads)
        trs_ctx_set_threads(ctx, fa.in.threads);
    if (flatten_load(ctx, &fa, &scene) || parcel_azimuths(ctx, scene, &fa, &az))
        goto done;
    fa.fo.azimuth = az;
    t0 = trs_clock_seconds();
    if (trs_scene_flatten(ctx, scene, &fa.fo, fa.in.quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    status = flatten_outputs(ctx, scene, &fa, trs_clock_seconds() - t0);
done:
    free(az);
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return status;
}
