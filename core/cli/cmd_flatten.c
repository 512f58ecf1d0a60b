/* cmd_flatten.c - `terrascene flatten`: texture coordinates by surface
 * flattening or top-down projection, written as a textured Wavefront OBJ
 * (+ MTL) and a metrics JSON file.  GPL-2.0-or-later. */
#include "cli.h"
#include "cli_out.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static void help(FILE *f)
{
    fprintf(f,
            "usage: terrascene flatten [input options] --method flatten|projection\n"
            "                          --scale fit|metric[:METRES] [--refine N]\n"
            "                          [-o OUT.obj] [--metrics OUT.json]\n\n"
            "Per-parcel texture coordinates.  flatten: fast-marching geodesic distances\n"
            "on each parcel surface, classical (or landmark) MDS to the plane, never\n"
            "mirrored, then local/global ARAP iterations from the MDS map or the\n"
            "projection (the lower ARAP energy) until converged, bounded by the projection\n"
            "(never worse in L2 or Linf stretch where it is a valid map), rotated so that\n"
            "map north points to texture +v; projection: u, v from x, y (top-down draping).\n\n"
            "options:\n"
            "  --method M           flatten (default) or projection\n"
            "  --scale S            fit (default): each parcel surface fills [0,1]^2, aspect\n"
            "                       kept; metric[:METRES]: one texture repeat per METRES of\n"
            "                       ground (default 25)\n"
            "  --refine N           most ARAP iterations (default 100; 0 = plain MDS); the\n"
            "                       refinement stops earlier when an iteration lowers the\n"
            "                       ARAP energy by less than 1e-4 of itself (converged)\n"
            "  --azimuth DEG        texture +v points to this ground bearing (degrees\n"
            "                       clockwise from north) on every parcel (default 0: north)\n"
            "  --azimuth-field NAME per-parcel bearing from a numeric field of the parcel\n"
            "                       layer (NULL: --azimuth or north)\n"
            "  --mix dominant|strips  TIN: a parcel with several vegetation types gets\n"
            "                       strips of each type (as tin; default dominant)\n"
            "  --landmarks K        force landmark MDS with K landmarks (default: automatic\n"
            "                       by the memory budget; no MDS where the projection is\n"
            "                       within 1e-5 of an isometry, as on gentle land)\n"
            "  -o, --output OUT.obj textured OBJ: 'v' in the working CRS (metres), 'vt' with\n"
            "                       v up, one group per parcel surface 'g parcel_<fid>' (the\n"
            "                       k-th part of a multi-part parcel 'g parcel_<fid>_<k>',\n"
            "                       k from 1), faces 'f v/vt'; only parcels; OUT.mtl beside it\n"
            "                       with one material per texture image (--textures), else\n"
            "                       one grey material\n"
            "  --metrics OUT.json   per-parcel distortion (Sander L2/Linf stretch, angle and\n"
            "                       area distortion, flipped and mirrored triangles) and totals;\n"
            "                       flatten: per parcel surface ('parts') the ARAP iterations,\n"
            "                       final and starting energy, converged, start (mds or\n"
            "                       projection) and guard (none, blend, projection, off)\n"
            "  --json               print the totals as JSON on stdout\n\n%s",
            cli_input_help());
}

static int parse_long(const char *opt, const char *v, long lo, long hi, long *out)
{
    char *end;
    long d;
    if (!v) {
        cli_error("flatten", "%s needs a value", opt);
        return -1;
    }
    errno = 0;
    d = strtol(v, &end, 10);
    if (errno || end == v || *end || d < lo || d > hi) {
        cli_error("flatten", "%s '%s': expected an integer in [%ld, %ld]", opt, v, lo, hi);
        return -1;
    }
    *out = d;
    return 0;
}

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

int cmd_flatten(int argc, char **argv)
{
    cli_inputs in;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    trs_flatten_opts fo;
    trs_tin_opts to;
    const char *outp = NULL, *metp = NULL, *azfield = NULL;
    double az_all = 0, *az = NULL;
    char header[160];
    int i = 1, json = 0, status = 1;
    double t0, t1;

    cli_inputs_init(&in);
    trs_flatten_opts_init(&fo);
    trs_tin_opts_init(&to);
    while (i < argc) {
        int r;
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            help(stdout);
            return 0;
        }
        if (!strcmp(a, "-o") || !strcmp(a, "--output") || !strcmp(a, "--metrics")) {
            if (!v) {
                cli_error("flatten", "%s needs a path", a);
                return 2;
            }
            if (!strcmp(a, "--metrics"))
                metp = v;
            else
                outp = v;
            i += 2;
            continue;
        }
        if (!strcmp(a, "--method")) {
            if (v && !strcmp(v, "flatten"))
                fo.method = TRS_MAP_FLATTEN;
            else if (v && !strcmp(v, "projection"))
                fo.method = TRS_MAP_PROJECTION;
            else {
                cli_error("flatten", "--method '%s': expected flatten or projection", v ? v : "");
                return 2;
            }
            i += 2;
            continue;
        }
        if (!strcmp(a, "--scale")) {
            if (cli_parse_scale("flatten", v, &fo.scale, &fo.metres_per_repeat))
                return 2;
            i += 2;
            continue;
        }
        if (!strcmp(a, "--refine") || !strcmp(a, "--landmarks")) {
            long n;
            if (parse_long(a, v, 0, !strcmp(a, "--refine") ? 10000 : 100000000, &n))
                return 2;
            if (!strcmp(a, "--refine"))
                fo.refine = (int)n;
            else
                fo.landmarks = (size_t)n;
            i += 2;
            continue;
        }
        if (!strcmp(a, "--mix")) {
            if (!v || (strcmp(v, "dominant") && strcmp(v, "strips"))) {
                cli_error("flatten", "--mix wants 'dominant' or 'strips', got '%s'", v ? v : "");
                return 2;
            }
            to.mix = strcmp(v, "strips") ? TRS_MIX_DOMINANT : TRS_MIX_STRIPS;
            i += 2;
            continue;
        }
        if (!strcmp(a, "--azimuth-field")) {
            if (!v) {
                cli_error("flatten", "%s needs a field name", a);
                return 2;
            }
            azfield = v;
            i += 2;
            continue;
        }
        if (!strcmp(a, "--azimuth")) {
            char *end;
            errno = 0;
            az_all = v ? strtod(v, &end) : NAN;
            if (!v || errno || end == v || *end || !isfinite(az_all)) {
                cli_error("flatten", "--azimuth '%s': expected degrees", v ? v : "");
                return 2;
            }
            i += 2;
            continue;
        }
        if (!strcmp(a, "--json")) {
            json = 1;
            i++;
            continue;
        }
        r = cli_parse_input_option(&in, argc, argv, &i);
        if (r < 0)
            return 2;
        if (r == 0) {
            cli_error("flatten", "unknown option '%s' (terrascene flatten --help)", a);
            return 2;
        }
    }
    if (outp) {
        size_t n = strlen(outp);
        if (!(n > 4 && !strcasecmp(outp + n - 4, ".obj"))) {
            cli_error("flatten", "output '%s' must end in .obj", outp);
            return 2;
        }
    }
    {
        const char *outs[2] = {outp, metp};
        if (cli_out_check("flatten", &in, outs, 2, NULL, 0))
            return 2;
    }
    if (trs_ctx_create(&ctx) != TRS_OK) {
        cli_error("flatten", "out of memory");
        return 1;
    }
    if (in.threads)
        trs_ctx_set_threads(ctx, in.threads);
    if (cli_load_scene(ctx, &in, CLI_NEED_ELEVATION, &scene)) {
        trs_ctx_destroy(ctx);
        return 1;
    }
    if (in.textures) {
        trs_select_opts so;
        trs_select_opts_init(&so);
        so.unused_type = in.unused_type;
        so.check_images = 0;
        if (trs_scene_select_textures(ctx, scene, &so) != TRS_OK) {
            cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
            goto done;
        }
    }
    if (trs_scene_build_tin(ctx, scene, &to, in.quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    if (azfield || az_all != 0) {
        trs_scene_info info;
        size_t k;
        if (trs_scene_get_info(ctx, scene, &info) != TRS_OK) {
            cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
            goto done;
        }
        az = malloc((info.parcels + 1) * sizeof *az);
        if (!az) {
            cli_error("flatten", "out of memory");
            goto done;
        }
        for (k = 0; k < info.parcels; k++)
            az[k] = az_all;
        if (azfield) {
            double *field = malloc((info.parcels + 1) * sizeof *field);
            if (!field) {
                cli_error("flatten", "out of memory");
                goto done;
            }
            if (trs_scene_read_parcel_numbers(ctx, scene, in.parcels, azfield, field) != TRS_OK) {
                cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
                free(field);
                goto done;
            }
            for (k = 0; k < info.parcels; k++)
                if (isfinite(field[k]))
                    az[k] = field[k];
            free(field);
        }
        fo.azimuth = az;
    }
    t0 = trs_clock_seconds();
    if (trs_scene_flatten(ctx, scene, &fo, in.quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
        goto done;
    }
    t1 = trs_clock_seconds();
    if (fo.scale == TRS_SCALE_FIT)
        snprintf(header, sizeof header, "method %s, scale fit, refine %d",
                 fo.method == TRS_MAP_FLATTEN ? "flatten" : "projection",
                 fo.method == TRS_MAP_FLATTEN ? fo.refine : 0);
    else
        snprintf(header, sizeof header, "method %s, scale metric:%.6g, refine %d",
                 fo.method == TRS_MAP_FLATTEN ? "flatten" : "projection", fo.metres_per_repeat,
                 fo.method == TRS_MAP_FLATTEN ? fo.refine : 0);
    if (outp && write_obj(ctx, scene, outp, fo.method, header))
        goto done;
    {
        trs_scene_info info;
        trs_distortion tot;
        FILE *mf = NULL;
        size_t p;
        if (trs_scene_get_info(ctx, scene, &info) != TRS_OK ||
            trs_scene_get_distortion(ctx, scene, fo.method, (size_t)-1, &tot) != TRS_OK) {
            cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
            goto done;
        }
        if (metp) {
            trs_uv_view uvv;
            trs_tin_view tv;
            cli_outfile fo_met;
            size_t parts_n = 0, parts_conv = 0;
            int it_max = 0;
            mf = cli_out_open("flatten", metp, "w", &fo_met);
            if (!mf)
                goto done;
            trs_scene_get_uv(ctx, scene, fo.method, &uvv);
            trs_scene_get_tin(ctx, scene, &tv);
            fprintf(mf, "{\"method\": \"%s\", \"scale\": \"%s\", \"metres_per_repeat\": ",
                    fo.method == TRS_MAP_FLATTEN ? "flatten" : "projection",
                    fo.scale == TRS_SCALE_FIT ? "fit" : "metric");
            cli_json_num(mf, fo.scale == TRS_SCALE_FIT ? NAN : fo.metres_per_repeat);
            fprintf(mf, ", \"refine\": %d, \"seconds\": ", fo.method == TRS_MAP_FLATTEN ? fo.refine : 0);
            cli_json_num(mf, t1 - t0);
            fputs(",\n \"parcels\": [", mf);
            for (p = 0; p < tv.parcels; p++) {
                trs_distortion d;
                int64_t fid = 0;
                size_t t;
                int32_t ncomp = 0;
                if (trs_scene_get_distortion(ctx, scene, fo.method, p, &d) != TRS_OK) {
                    cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
                    cli_out_discard(&fo_met);
                    goto done;
                }
                trs_scene_parcel_fid(ctx, scene, p, &fid);
                for (t = tv.parcel_tri_start[p]; t < tv.parcel_tri_start[p + 1]; t++)
                    if (uvv.tri_component[t] + 1 > ncomp)
                        ncomp = uvv.tri_component[t] + 1;
                fprintf(mf, "%s\n  {\"fid\": %lld, \"surfaces\": %d, ", p ? "," : "", (long long)fid, ncomp);
                json_distortion(mf, &d);
                if (fo.method == TRS_MAP_FLATTEN) {
                    size_t np = 0, k;
                    const trs_flatten_part *fp = NULL;
                    if (trs_scene_get_flatten_parts(ctx, scene, fo.method, p, &np, &fp) != TRS_OK) {
                        cli_error("flatten", "%s", trs_ctx_errmsg(ctx));
                        cli_out_discard(&fo_met);
                        goto done;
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
                                fp[k].guard == 0   ? "none"
                                : fp[k].guard == 1 ? "blend"
                                : fp[k].guard == 2 ? "projection"
                                                   : "off");
                        parts_n++;
                        parts_conv += fp[k].converged != 0;
                        if (fp[k].iterations > it_max)
                            it_max = fp[k].iterations;
                    }
                    fputs("]", mf);
                }
                fputs("}", mf);
            }
            fputs("],\n \"total\": {", mf);
            json_distortion(mf, &tot);
            fputs("}", mf);
            if (fo.method == TRS_MAP_FLATTEN)
                fprintf(mf, ",\n \"refinement\": {\"parts\": %zu, \"converged\": %zu, \"iterations_max\": %d}",
                        parts_n, parts_conv, it_max);
            fputs("}\n", mf);
            if (cli_out_close("flatten", &fo_met))
                goto done;
        }
        if (!in.quiet)
            fprintf(stderr,
                    "terrascene: flatten (%s): %zu parcels in %.3f s: L2 stretch %.4f, Linf %.3f, "
                    "%zu flipped, %zu mirrored triangles\n",
                    fo.method == TRS_MAP_FLATTEN ? "flatten" : "projection", info.parcels, t1 - t0,
                    tot.l2_stretch, tot.linf_stretch, tot.flipped, tot.mirrored);
        if (json) {
            printf("{\"method\": \"%s\", \"seconds\": ", fo.method == TRS_MAP_FLATTEN ? "flatten" : "projection");
            cli_json_num(stdout, t1 - t0);
            printf(", \"total\": {");
            json_distortion(stdout, &tot);
            printf("}}\n");
        }
    }
    status = 0;
done:
    free(az);
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return status;
}
