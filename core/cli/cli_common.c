/* cli_common.c - what every terrascene command shares: the common input
 * options (their rows are in cli_opt.c), loading the inputs from files into a scene (through the
 * library's file readers, trs_scene_read_*), JSON helpers, progress and
 * warnings.
 * GPL-2.0-or-later.
 *
 * Input rules (the library applies them; listed here for --help):
 *   - parcels: any OGR vector format, PATH[:LAYER]; Polygon/MultiPolygon;
 *     invalid geometry (GEOS) is rejected with its fid, never repaired;
 *     vegetation fields numeric, NULL = no area; negative/NaN/inf = error.
 *   - CRS: the parcels' CRS is the working CRS when it is projected in
 *     metres and its scale error at the parcels' centre is at most 0.5 %
 *     (TRS_CRS_MAX_SCALE_ERROR; Web Mercator is not); a geographic CRS,
 *     one in feet or one that distorts gets the UTM zone of the parcels'
 *     centre; --crs EPSG:n overrides (refused beyond 0.5 %); other layers
 *     are reprojected; a layer without a CRS is an error unless
 *     --assume-crs EPSG:n (select, which uses no geometry, accepts it).
 *   - GeoJSON is read as EPSG:4326 by the GeoJSON rules (RFC 7946) unless
 *     it has a "crs" member; one whose coordinates are not longitudes /
 *     latitudes is refused with that said, or read in --assume-crs.
 *   - Feature ids in messages are the layer's fids as QGIS shows them
 *     ($id, Identify, "fid" of a GeoPackage).  Shapefile and GeoJSON count
 *     them from 0 (QGIS 3.22 too), while QGIS's attribute table numbers its
 *     rows from 1: the first message naming a fid of such a layer says so.
 *   - Z in metres unless --z-scale (0.3048 for feet).
 */
#include "cli.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

void cli_inputs_init(cli_inputs *in)
{
    memset(in, 0, sizeof *in);
    in->veg = "corn,wheat,barley,unused";
    in->z_scale = 1.0;
    in->unused_type = "unused";
    in->texture_field = TRS_TEXTURE_FIELD;
    in->threads = 0;
}

void cli_error(const char *cmd, const char *fmt, ...)
{
    va_list ap;
    char buf[4096];
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fprintf(stderr, "terrascene %s: %s%s\n", cmd ? cmd : "", buf, cli_fid_note(buf));
}

int cli_split_list(const char *s, char ***items, size_t *n)
{
    size_t cnt = 1, k = 0;
    const char *p;
    char **v;
    *items = NULL;
    *n = 0;
    for (p = s; *p; p++)
        if (*p == ',')
            cnt++;
    v = calloc(cnt, sizeof *v);
    if (!v)
        return -1;
    p = s;
    for (;;) {
        const char *e = strchr(p, ',');
        size_t len = e ? (size_t)(e - p) : strlen(p);
        while (len && isspace((unsigned char)*p)) {
            p++;
            len--;
        }
        while (len && isspace((unsigned char)p[len - 1]))
            len--;
        if (!len) {
            cli_free_list(v, k);
            return -2;
        }
        v[k] = malloc(len + 1);
        if (!v[k]) {
            cli_free_list(v, k);
            return -1;
        }
        memcpy(v[k], p, len);
        v[k][len] = '\0';
        k++;
        if (!e)
            break;
        p = e + 1;
    }
    *items = v;
    *n = k;
    return 0;
}

void cli_free_list(char **items, size_t n)
{
    size_t i;
    if (!items)
        return;
    for (i = 0; i < n; i++)
        free(items[i]);
    free(items);
}

int cli_progress(double fraction, const char *stage, void *user)
{
    static char last_stage[64];
    static int last_pct = -1;
    const cli_inputs *in = user;
    int pct = (int)floor(fraction * 100.0 + 1e-9);
    int tty = isatty(2);
    if (in && in->quiet)
        return 1;
    if (!stage)
        stage = "";
    if (strncmp(stage, last_stage, sizeof last_stage - 1)) {
        if (tty && last_pct >= 0)
            fputc('\n', stderr);
        snprintf(last_stage, sizeof last_stage, "%s", stage);
        last_pct = -1;
    }
    /* a tty gets every percent on one line; a log gets every 10 % */
    if (pct == last_pct || (!tty && pct / 10 == last_pct / 10 && pct < 100))
        return 1;
    last_pct = pct;
    if (tty)
        fprintf(stderr, "\rterrascene: %s %3d%%%s", stage, pct, pct >= 100 ? "\n" : "");
    else
        fprintf(stderr, "terrascene: %s %d%%\n", stage, pct);
    if (pct >= 100)
        last_pct = -1, last_stage[0] = '\0';
    return 1;
}

/* Set by cli_load_scene_ex when the parcel layer numbers its features from
 * 0 (Shapefile, GeoJSON, ...): the first message naming a fid then says how
 * that relates to QGIS's attribute table.  One process, one scene. */
static int g_fid_from_zero, g_fid_note_done;

const char *cli_fid_note(const char *msg)
{
    static const char note[] =
        " (fids as QGIS shows them in $id and Identify: this layer counts them from 0, so fid N "
        "is row N+1 of its unsorted attribute table)";
    if (!g_fid_from_zero || g_fid_note_done || !msg || !strstr(msg, "fid"))
        return "";
    g_fid_note_done = 1;
    return note;
}

void cli_log(const char *msg, void *user)
{
    (void)user;
    fprintf(stderr, "terrascene: warning: %s%s\n", msg, cli_fid_note(msg));
}

void cli_json_str(FILE *f, const char *s)
{
    const unsigned char *p = (const unsigned char *)(s ? s : "");
    fputc('"', f);
    for (; *p; p++) {
        switch (*p) {
        case '"':
            fputs("\\\"", f);
            break;
        case '\\':
            fputs("\\\\", f);
            break;
        case '\n':
            fputs("\\n", f);
            break;
        case '\r':
            fputs("\\r", f);
            break;
        case '\t':
            fputs("\\t", f);
            break;
        case '\b':
            fputs("\\b", f);
            break;
        case '\f':
            fputs("\\f", f);
            break;
        default:
            if (*p < 0x20)
                fprintf(f, "\\u%04x", *p);
            else
                fputc(*p, f);
        }
    }
    fputc('"', f);
}

void cli_json_num(FILE *f, double v)
{
    char buf[40];
    if (!isfinite(v)) {
        fputs("null", f);
        return;
    }
    if (v == floor(v) && fabs(v) < 9007199254740992.0) {
        fprintf(f, "%.0f", v);
        return;
    }
    /* shortest of 15/17 significant digits that reads back exactly */
    snprintf(buf, sizeof buf, "%.15g", v);
    if (strtod(buf, NULL) != v)
        snprintf(buf, sizeof buf, "%.17g", v);
    fputs(buf, f);
}

/* 1 if a layer spec (PATH[:LAYER]) names a format whose OGR fids are
 * record numbers from 0 (Shapefile, GeoJSON): for messages about a layer
 * that could not be read whole. */
static int zero_based_format(const char *spec)
{
    static const char *const ext[] = {".shp", ".dbf", ".geojson", ".json", ".geojsonl",
                                      ".geojsons"};
    size_t k, n = strlen(spec);
    for (k = 0; k < sizeof ext / sizeof ext[0]; k++) {
        size_t e = strlen(ext[k]);
        const char *hit = NULL, *q = spec;
        /* the extension, at the end or before ":LAYER" */
        while ((q = strstr(q, ext[k])) != NULL) {
            if (q[e] == '\0' || q[e] == ':')
                hit = q;
            q++;
        }
        if (hit)
            return 1;
        (void)n;
    }
    return 0;
}

/** A local metric frame for parcels without a CRS when the command uses no
 *  geometry (select). */
static const char LOCAL_FRAME_CRS[] =
    "ENGCRS[\"local frame of a layer without CRS\",EDATUM[\"unknown\"],CS[Cartesian,2],"
    "AXIS[\"easting (X)\",east,ORDER[1],LENGTHUNIT[\"metre\",1]],"
    "AXIS[\"northing (Y)\",north,ORDER[2],LENGTHUNIT[\"metre\",1]]]";

int cli_load_scene(trs_ctx *ctx, const cli_inputs *in, unsigned need, trs_scene **out)
{
    return cli_load_scene_ex(ctx, in, need, out, NULL);
}

int cli_load_scene_ex(trs_ctx *ctx, const cli_inputs *in, unsigned need, trs_scene **out,
                      cli_sources *src)
{
    trs_scene_opts so;
    trs_scene *s = NULL;
    trs_source_info info;
    char **veg = NULL;
    size_t nveg = 0, i;
    int rc;

    *out = NULL;
    if (src)
        memset(src, 0, sizeof *src);
    if (!in->parcels) {
        fprintf(stderr, "terrascene: --parcels PATH[:LAYER] is required\n");
        return 2;
    }
    if ((need & CLI_NEED_ELEVATION) && !in->elevation) {
        fprintf(stderr, "terrascene: --elevation PATH[:LAYER] is required\n");
        return 2;
    }
    if ((need & CLI_NEED_TEXTURES) && !in->textures) {
        fprintf(stderr, "terrascene: --textures PATH is required\n");
        return 2;
    }
    if (in->z_field && !in->elevation) {
        fprintf(stderr, "terrascene: --z-field needs --elevation\n");
        return 2;
    }
    rc = cli_split_list(in->veg, &veg, &nveg);
    if (rc) {
        fprintf(stderr, rc == -2 ? "terrascene: --veg '%s' has an empty field name\n"
                                 : "terrascene: out of memory reading --veg '%s'\n",
                in->veg);
        return 2;
    }
    trs_ctx_set_log(ctx, cli_log, NULL);
    if (in->threads > 0) /* else keep what the command set (render --threads) */
        trs_ctx_set_threads(ctx, in->threads);
    trs_scene_opts_init(&so);
    so.working_crs = in->crs;
    so.assume_crs = in->assume_crs;
    so.z_scale = in->z_scale;
    if (!in->assume_crs && (need & CLI_CRS_OPTIONAL) && !in->elevation && !in->crs)
        so.assume_crs = LOCAL_FRAME_CRS; /* texture selection uses no geometry: no CRS needed */
    rc = trs_scene_create(ctx, &so, &s);
    if (rc) {
        fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
        goto fail;
    }

    /* the inputs, through the library's file readers (one set of rules) */
    rc = trs_scene_read_parcels(ctx, s, in->parcels, nveg, (const char *const *)veg, &info);
    if (rc) {
        g_fid_from_zero = zero_based_format(in->parcels);
        fprintf(stderr, "terrascene: %s%s\n", trs_ctx_errmsg(ctx), cli_fid_note(trs_ctx_errmsg(ctx)));
        goto fail;
    }
    g_fid_from_zero = 0;
    for (i = 0; i < info.items && !g_fid_from_zero; i++) {
        int64_t fid;
        if (trs_scene_parcel_fid(ctx, s, i, &fid) == TRS_OK && fid == 0)
            g_fid_from_zero = 1;
    }
    if (src) {
        snprintf(src->parcels_layer, sizeof src->parcels_layer, "%s", info.layer);
        snprintf(src->parcels_driver, sizeof src->parcels_driver, "%s", info.driver);
        /* the CRS is cut to the report's field (a WKT may be longer) */
        memcpy(src->parcels_crs, info.crs, sizeof src->parcels_crs - 1);
        src->parcels_crs[sizeof src->parcels_crs - 1] = '\0';
    }
    if (in->elevation) {
        rc = trs_scene_read_elevation(ctx, s, in->elevation, in->z_field, &info);
        if (rc) {
            fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
            goto fail;
        }
        if (src) {
            src->elevation_kind = info.kind;
            src->elevation_items = info.items;
        }
    }
    if (in->textures) {
        rc = trs_scene_read_textures(ctx, s, in->textures, &info);
        if (rc) {
            fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
            goto fail;
        }
    }
    cli_free_list(veg, nveg);
    *out = s;
    return 0;
fail:
    cli_free_list(veg, nveg);
    trs_scene_destroy(s);
    return 1;
}

void cli_stage_opts_init(cli_stage_opts *o)
{
    o->uv_scale = TRS_SCALE_FIT;
    o->uv_metres = 0;
    o->refine = -1;
    o->dem_tolerance = NAN;
    o->mix = TRS_MIX_DOMINANT;
}

void cli_stage_resolve(const cli_inputs *in, const cli_stage_opts *o, trs_select_opts *so,
                       trs_flatten_opts *fo, trs_tin_opts *to)
{
    trs_select_opts_init(so);
    if (in->unused_type)
        so->unused_type = in->unused_type;
    trs_flatten_opts_init(fo);
    fo->scale = o->uv_scale;
    if (o->uv_metres > 0)
        fo->metres_per_repeat = o->uv_metres;
    if (o->refine >= 0)
        fo->refine = o->refine;
    trs_tin_opts_init(to);
    if (!isnan(o->dem_tolerance))
        to->dem_tolerance = o->dem_tolerance;
    to->mix = o->mix;
}

int cli_run_stages(const char *cmd, trs_ctx *ctx, trs_scene *scene, const cli_inputs *in,
                   const cli_stage_opts *o, unsigned methods, int prepare)
{
    trs_select_opts so;
    trs_flatten_opts fo;
    trs_tin_opts to;
    trs_run_opts run;
    cli_stage_resolve(in, o, &so, &fo, &to);
    trs_run_opts_init(&run);
    run.tin_opts = &to;
    run.select = in->textures != NULL;
    run.select_opts = &so;
    run.flatten_opts = &fo;
    run.methods = methods;
    run.prepare = prepare;
    if (trs_scene_run(ctx, scene, &run, in->quiet ? NULL : cli_progress, NULL) != TRS_OK) {
        cli_error(cmd, "%s", trs_ctx_errmsg(ctx));
        return 1;
    }
    return 0;
}

int cli_parse_scale(const char *cmd, const char *v, int *scale, double *metres)
{
    if (v && !strcmp(v, "fit")) {
        *scale = TRS_SCALE_FIT;
        return 0;
    }
    if (v && !strncmp(v, "metric", 6) && (v[6] == 0 || v[6] == ':')) {
        *scale = TRS_SCALE_METRIC;
        if (v[6] == ':') {
            char *end;
            double d;
            errno = 0;
            d = strtod(v + 7, &end);
            if (errno || end == v + 7 || *end || !isfinite(d) || !(d > 0)) {
                cli_error(cmd, "--scale '%s': METRES must be a positive number", v);
                return -1;
            }
            *metres = d;
        }
        return 0;
    }
    cli_error(cmd, "--scale '%s': expected fit or metric[:METRES]", v ? v : "");
    return -1;
}
