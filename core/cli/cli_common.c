/* cli_common.c - what every terrascene command shares: the common input
 * options, loading the inputs from files into a scene (through io_vector
 * and the public scene API), JSON helpers, progress and warnings.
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
#include "io_vector.h"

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
    in->texture_field = IO_TEXTURE_FIELD;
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

/* Value of "--name VALUE" or "--name=VALUE"; NULL if argv[*i] is not --name. */
static const char *opt_value(const char *name, int argc, char **argv, int *i, int *missing)
{
    const char *a = argv[*i];
    size_t n = strlen(name);
    *missing = 0;
    if (strncmp(a, name, n))
        return NULL;
    if (a[n] == '=')
        return a + n + 1;
    if (a[n] != '\0')
        return NULL;
    if (*i + 1 >= argc) {
        *missing = 1;
        return NULL;
    }
    (*i)++;
    return argv[*i];
}

int cli_parse_input_option(cli_inputs *in, int argc, char **argv, int *i)
{
    static const struct {
        const char *name;
        size_t off;
    } strs[] = {
        {"--parcels", offsetof(cli_inputs, parcels)},
        {"--veg", offsetof(cli_inputs, veg)},
        {"--elevation", offsetof(cli_inputs, elevation)},
        {"--z-field", offsetof(cli_inputs, z_field)},
        {"--textures", offsetof(cli_inputs, textures)},
        {"--crs", offsetof(cli_inputs, crs)},
        {"--assume-crs", offsetof(cli_inputs, assume_crs)},
        {"--unused-type", offsetof(cli_inputs, unused_type)},
        {"--texture-field", offsetof(cli_inputs, texture_field)},
    };
    size_t k;
    int missing = 0;
    const char *v;
    const char *a = argv[*i];
    if (!strcmp(a, "--quiet") || !strcmp(a, "-q")) {
        in->quiet = 1;
        (*i)++;
        return 1;
    }
    for (k = 0; k < sizeof strs / sizeof strs[0]; k++) {
        v = opt_value(strs[k].name, argc, argv, i, &missing);
        if (missing) {
            fprintf(stderr, "terrascene: option %s needs a value\n", strs[k].name);
            return -1;
        }
        if (v) {
            if (!*v) {
                fprintf(stderr, "terrascene: option %s needs a non-empty value\n", strs[k].name);
                return -1;
            }
            *(const char **)(void *)((char *)in + strs[k].off) = v;
            (*i)++;
            return 1;
        }
    }
    v = opt_value("--z-scale", argc, argv, i, &missing);
    if (missing || v) {
        char *end;
        double d;
        if (missing) {
            fprintf(stderr, "terrascene: option --z-scale needs a value\n");
            return -1;
        }
        errno = 0;
        d = strtod(v, &end);
        if (end == v || *end || errno || !isfinite(d) || d <= 0) {
            fprintf(stderr, "terrascene: --z-scale must be a positive number (e.g. 0.3048 for "
                            "feet), got '%s'\n",
                    v);
            return -1;
        }
        in->z_scale = d;
        (*i)++;
        return 1;
    }
    v = opt_value("--threads", argc, argv, i, &missing);
    if (missing || v) {
        char *end;
        long t;
        if (missing) {
            fprintf(stderr, "terrascene: option --threads needs a value\n");
            return -1;
        }
        errno = 0;
        t = strtol(v, &end, 10);
        if (end == v || *end || errno || t < 0 || t > 1024) {
            fprintf(stderr, "terrascene: --threads must be 0 (all cores) .. 1024, got '%s'\n", v);
            return -1;
        }
        in->threads = (int)t;
        (*i)++;
        return 1;
    }
    return 0;
}

const char *cli_input_help(void)
{
    return "input options:\n"
           "  --parcels PATH[:LAYER]   parcel layer (GeoPackage, Shapefile, GeoJSON, any OGR\n"
           "                           format); Polygon/MultiPolygon, holes allowed\n"
           "  --veg LIST               vegetation area fields, comma-separated\n"
           "                           (default corn,wheat,barley,unused)\n"
           "  --elevation PATH[:LAYER] elevation: PointZ/MultiPointZ layer, TIN layer of\n"
           "                           triangle PolygonZ features, or a DEM raster\n"
           "  --z-field NAME           take point Z from this numeric field\n"
           "  --textures PATH[:LAYER]  texture table: CSV (id,vegetation,path) or OGR table;\n"
           "                           image paths relative to the table's folder\n"
           "  --crs EPSG:n             working CRS (projected, metres, at most 0.5 % scale\n"
           "                           error at the parcels' centre); default: the\n"
           "                           parcels' CRS if it is such a CRS, else the UTM\n"
           "                           zone of the parcels' centre\n"
           "  --assume-crs EPSG:n      CRS of inputs that have none (else an error)\n"
           "  --z-scale F              multiply Z by F to get metres (0.3048 for feet)\n"
           "  --unused-type NAME       texture type for parcels whose areas are all 0/NULL\n"
           "                           (default unused)\n"
           "  --texture-field NAME     write-back field (default Texture_image; Texture_im\n"
           "                           in Shapefiles)\n"
           "  --threads N              worker threads (0 = all cores)\n"
           "  --quiet, -q              no progress messages\n"
           "rules: invalid parcel geometry is rejected with its fid (not repaired); NULL\n"
           "areas count as none; negative, NaN or infinite areas are errors.\n";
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

/* "terrascene: <what> '<path>' has no CRS..." when a layer has none and no
 * --assume-crs was given (the scene says the same without the file). */
static int need_crs(const char *what, const char *path, const char *layer, const char *crs,
                    const cli_inputs *in)
{
    if (crs || in->assume_crs)
        return 0;
    if (layer)
        fprintf(stderr,
                "terrascene: %s '%s' layer '%s' has no CRS; say which it is with --assume-crs "
                "EPSG:n\n",
                what, path, layer);
    else
        fprintf(stderr, "terrascene: %s '%s' has no CRS; say which it is with --assume-crs EPSG:n\n",
                what, path);
    return 1;
}

/* The first x, y of an ISO little-endian Polygon / MultiPolygon WKB (what
 * io_vector gives); 0 if there is none. */
static int wkb_first_xy(const unsigned char *w, size_t n, double xy[2])
{
    size_t off = 0;
    uint32_t type, cnt;
    int depth;
    for (depth = 0; depth < 2; depth++) {
        if (off + 9 > n || w[off] != 1)
            return 0;
        memcpy(&type, w + off + 1, 4);
        memcpy(&cnt, w + off + 5, 4);
        if (cnt == 0)
            return 0;
        type %= 1000;
        if (type == 6) { /* MultiPolygon: the first part */
            off += 9;
            continue;
        }
        if (type != 3 || off + 13 + 16 > n)
            return 0;
        memcpy(&cnt, w + off + 9, 4);
        if (cnt == 0)
            return 0;
        memcpy(&xy[0], w + off + 13, 8);
        memcpy(&xy[1], w + off + 21, 8);
        return 1;
    }
    return 0;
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

/* 1 if @p path is a GeoJSON file by its name. */
static int is_geojson_path(const char *path)
{
    size_t n = path ? strlen(path) : 0;
    return (n > 8 && !strcmp(path + n - 8, ".geojson")) || (n > 5 && !strcmp(path + n - 5, ".json"));
}

/* 1 if the CRS text is WGS 84 longitude/latitude (GeoJSON's CRS by rule). */
static int is_wgs84_geographic(const char *crs)
{
    return crs && (!strcmp(crs, "EPSG:4326") || !strcmp(crs, "OGC:CRS84") ||
                   !strcmp(crs, "EPSG:4979"));
}

/* A parcel whose first vertex is no longitude/latitude (index into P), or
 * -1 when all are. */
static long not_lonlat(const io_parcels *P, double xy[2])
{
    size_t i;
    for (i = 0; i < P->n; i++)
        if (wkb_first_xy(P->wkb[i], P->wkb_size[i], xy) &&
            !(fabs(xy[0]) <= 360.0 && fabs(xy[1]) <= 90.0))
            return (long)i;
    return -1;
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
    io_parcels P;
    char **veg = NULL;
    size_t nveg = 0;
    const char *parcels_crs = NULL, *elev_crs = NULL;
    int rc;

    *out = NULL;
    memset(&P, 0, sizeof P);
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
    trs_ctx_set_threads(ctx, in->threads);
    trs_scene_opts_init(&so);
    so.working_crs = in->crs;
    so.assume_crs = in->assume_crs;
    so.z_scale = in->z_scale;
    rc = trs_scene_create(ctx, &so, &s);
    if (rc) {
        fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
        goto fail;
    }

    /* parcels */
    rc = io_vector_read_parcels(ctx, in->parcels, nveg, (const char *const *)veg, &P);
    if (rc) {
        g_fid_from_zero = zero_based_format(in->parcels);
        fprintf(stderr, "terrascene: %s%s\n", trs_ctx_errmsg(ctx),
                cli_fid_note(trs_ctx_errmsg(ctx)));
        goto fail;
    }
    {
        size_t i;
        g_fid_from_zero = 0;
        for (i = 0; i < P.n; i++)
            if (P.fid[i] == 0)
                g_fid_from_zero = 1;
    }
    parcels_crs = P.crs;
    if (!P.crs && !in->assume_crs && (need & CLI_CRS_OPTIONAL) && !in->elevation && !in->crs) {
        /* texture selection uses no geometry: no CRS needed */
        parcels_crs = LOCAL_FRAME_CRS;
    } else if (need_crs("parcels", P.path, P.layer, P.crs, in)) {
        rc = TRS_ERR_CRS;
        goto fail;
    }
    if (P.driver && !strcmp(P.driver, "GeoJSON") && is_wgs84_geographic(P.crs)) {
        double xy[2];
        long bad = not_lonlat(&P, xy);
        if (bad >= 0 && in->assume_crs) {
            parcels_crs = in->assume_crs;
        } else if (bad >= 0) {
            fprintf(stderr,
                    "terrascene: parcels '%s': GeoJSON is read as EPSG:4326 (longitude/latitude "
                    "in degrees) by the GeoJSON rules (RFC 7946) when it has no \"crs\" member, "
                    "but fid %lld starts at (%.10g, %.10g), which is no longitude/latitude; if "
                    "the coordinates are metres, say which CRS with --assume-crs EPSG:n (e.g. "
                    "the UTM zone, EPSG:326zz north / 327zz south)%s\n",
                    P.path, (long long)P.fid[bad], xy[0], xy[1], cli_fid_note("fid"));
            rc = TRS_ERR_CRS;
            goto fail;
        }
    }
    rc = trs_scene_add_parcels_wkb(ctx, s, parcels_crs, P.n, (const unsigned char *const *)P.wkb,
                                   P.wkb_size, P.fid, nveg, (const char *const *)veg, P.areas,
                                   nveg * sizeof(double));
    if (rc) {
        fprintf(stderr, "terrascene: parcels '%s' layer '%s': %s%s\n", P.path, P.layer,
                trs_ctx_errmsg(ctx), cli_fid_note(trs_ctx_errmsg(ctx)));
        goto fail;
    }
    if (src) {
        snprintf(src->parcels_layer, sizeof src->parcels_layer, "%s", P.layer);
        snprintf(src->parcels_driver, sizeof src->parcels_driver, "%s", P.driver);
        snprintf(src->parcels_crs, sizeof src->parcels_crs, "%s", P.crs ? P.crs : "");
    }

    /* elevation */
    if (in->elevation) {
        io_elevation E;
        rc = io_vector_read_elevation(ctx, in->elevation, in->z_field, &E);
        if (rc) {
            fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
            goto fail;
        }
        if (need_crs(E.kind == IO_ELEV_DEM ? "elevation DEM" : "elevation", E.path, E.layer, E.crs,
                     in)) {
            io_elevation_free(&E);
            rc = TRS_ERR_CRS;
            goto fail;
        }
        elev_crs = E.crs;
        if (E.kind != IO_ELEV_DEM && E.n && is_geojson_path(E.path) && is_wgs84_geographic(E.crs) &&
            !(fabs(E.xyz[0]) <= 360.0 && fabs(E.xyz[1]) <= 90.0)) {
            /* the same GeoJSON rule as for the parcels */
            if (in->assume_crs) {
                elev_crs = in->assume_crs;
            } else {
                fprintf(stderr,
                        "terrascene: elevation '%s': GeoJSON is read as EPSG:4326 (longitude/"
                        "latitude in degrees) by the GeoJSON rules (RFC 7946) when it has no "
                        "\"crs\" member, but its first point is (%.10g, %.10g), which is no "
                        "longitude/latitude; if the coordinates are metres, say which CRS with "
                        "--assume-crs EPSG:n\n",
                        E.path, E.xyz[0], E.xyz[1]);
                io_elevation_free(&E);
                rc = TRS_ERR_CRS;
                goto fail;
            }
        }
        if (E.kind == IO_ELEV_POINTS)
            rc = trs_scene_add_points(ctx, s, elev_crs, E.n, E.xyz, 3 * sizeof(double));
        else if (E.kind == IO_ELEV_TIN)
            rc = trs_scene_add_tin_triangles(ctx, s, elev_crs, E.n, E.xyz, 9 * sizeof(double));
        else
            rc = trs_scene_add_dem(ctx, s, E.crs, E.w, E.h, E.z, E.w * sizeof(float), E.gt,
                                   E.nodata, 0);
        if (rc) {
            if (E.layer)
                fprintf(stderr, "terrascene: elevation '%s' layer '%s': %s\n", E.path, E.layer,
                        trs_ctx_errmsg(ctx));
            else
                fprintf(stderr, "terrascene: elevation '%s': %s\n", E.path, trs_ctx_errmsg(ctx));
            io_elevation_free(&E);
            goto fail;
        }
        if (src) {
            src->elevation_kind = E.kind == IO_ELEV_POINTS ? "points"
                                  : E.kind == IO_ELEV_TIN  ? "tin"
                                                           : "dem";
            src->elevation_items = E.kind == IO_ELEV_DEM ? E.w * E.h : E.n;
        }
        io_elevation_free(&E);
    }

    /* texture table */
    if (in->textures) {
        io_textures T;
        rc = io_vector_read_textures(ctx, in->textures, NULL, NULL, NULL, &T);
        if (rc) {
            fprintf(stderr, "terrascene: %s\n", trs_ctx_errmsg(ctx));
            goto fail;
        }
        rc = trs_scene_set_textures(ctx, s, T.n, T.ids, (const char *const *)T.veg,
                                    (const char *const *)T.paths);
        if (rc)
            fprintf(stderr, "terrascene: textures '%s': %s\n", T.path, trs_ctx_errmsg(ctx));
        io_textures_free(&T);
        if (rc)
            goto fail;
    }
    io_parcels_free(&P);
    cli_free_list(veg, nveg);
    *out = s;
    return 0;
fail:
    io_parcels_free(&P);
    cli_free_list(veg, nveg);
    trs_scene_destroy(s);
    return 1;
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
