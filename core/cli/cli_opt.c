/* cli_opt.c - the one option parser of the terrascene CLI (cli_opt.h): the
 * rows of a command's table and of the common input options, their values
 * checked against the row's type and range, every message naming the
 * option and what it accepts.  GPL-2.0-or-later. */
#include "cli_opt.h"

#include <stdlib.h>
#include <string.h>

/** Largest edit distance at which an unknown option gets a "did you mean". */
#define CLI_OPT_SUGGEST_DIST 2

/* The common input options (cli.h's cli_inputs), as rows, in --help order. */
static size_t input_rows(cli_inputs *in, cli_opt *r)
{
    size_t n = 0;
    cli_opt rows[] = {
        CLI_STR("--parcels", NULL, &in->parcels, "PATH[:LAYER]",
                CLI_HELP("--parcels PATH[:LAYER]", "parcel layer (GeoPackage, Shapefile, GeoJSON, any OGR\n"
                                                    "format); Polygon/MultiPolygon, holes allowed")),
        CLI_STR("--veg", NULL, &in->veg, "comma-separated field names",
                CLI_HELP("--veg LIST", "vegetation area fields, comma-separated\n"
                                       "(default corn,wheat,barley,unused)")),
        CLI_STR("--elevation", NULL, &in->elevation, "PATH[:LAYER]",
                CLI_HELP("--elevation PATH[:LAYER]", "elevation: PointZ/MultiPointZ layer, TIN layer of\n"
                                                      "triangle PolygonZ features, or a DEM raster")),
        CLI_STR("--z-field", NULL, &in->z_field, "a field name",
                CLI_HELP("--z-field NAME", "take point Z from this numeric field")),
        CLI_STR("--textures", NULL, &in->textures, "PATH[:LAYER]",
                CLI_HELP("--textures PATH[:LAYER]", "texture table: CSV (id,vegetation,path) or OGR table;\n"
                                                     "image paths relative to the table's folder")),
        CLI_STR("--crs", NULL, &in->crs, "EPSG:n",
                CLI_HELP("--crs EPSG:n", "working CRS (projected, metres, at most 0.5 % scale\n"
                                         "error at the parcels' centre); default: the\n"
                                         "parcels' CRS if it is such a CRS, else the UTM\n"
                                         "zone of the parcels' centre")),
        CLI_STR("--assume-crs", NULL, &in->assume_crs, "EPSG:n",
                CLI_HELP("--assume-crs EPSG:n", "CRS of inputs that have none (else an error)")),
        CLI_NUM("--z-scale", &in->z_scale, 0, HUGE_VAL, CLI_OPT_LO_OPEN, "the factor to metres, e.g. 0.3048 for feet",
                CLI_HELP("--z-scale F", "multiply Z by F to get metres (0.3048 for feet)")),
        CLI_STR("--unused-type", NULL, &in->unused_type, "a texture type",
                CLI_HELP("--unused-type NAME", "texture type for parcels whose areas are all 0/NULL\n"
                                               "(default unused)")),
        CLI_STR("--texture-field", NULL, &in->texture_field, "a field name",
                CLI_HELP("--texture-field NAME", "write-back field (default Texture_image; Texture_im\n"
                                                 "in Shapefiles)")),
        CLI_INT("--threads", &in->threads, 0, 1024, "worker threads, 0 = all cores",
                CLI_HELP("--threads N", "worker threads (0 = all cores)")),
        CLI_FLAG("--quiet", "-q", &in->quiet, 1, CLI_HELP("--quiet, -q", "no progress messages")),
    };
    for (n = 0; n < sizeof rows / sizeof rows[0]; n++) {
        r[n] = rows[n];
        if (r[n].type == CLI_OPT_STR)
            r[n].flags |= CLI_OPT_NONEMPTY;
    }
    r[n] = (cli_opt)CLI_END;
    return n;
}
#define INPUT_ROWS_MAX 16 /* room for the rows and CLI_END */

/* "a number in (0, 180)", "an integer in [1, 32768]", ... */
static void describe(const cli_opt *o, char *buf, size_t n)
{
    char lo[32], hi[32];
    const char *what = "a number";
    size_t len;
    buf[0] = '\0';
    switch (o->type) {
    case CLI_OPT_STR:
        snprintf(buf, n, "%s", o->note ? o->note : "a value");
        return;
    case CLI_OPT_FLAG:
        snprintf(buf, n, "no value (a flag)");
        return;
    case CLI_OPT_VEC:
        snprintf(buf, n, "%d comma-separated numbers %s", o->ival, o->ival == 2 ? "x,y" : "x,y,z");
        break;
    case CLI_OPT_ENUM: {
        const char *c = o->choices;
        size_t k = 0, count = 1;
        for (; *c; c++)
            count += *c == '|';
        len = 0;
        buf[0] = '\0';
        for (c = o->choices; *c && len + 8 < n; k++) {
            const char *e = strchr(c, '|');
            size_t w = e ? (size_t)(e - c) : strlen(c);
            len += (size_t)snprintf(buf + len, n - len, "%s%.*s",
                                    k == 0 ? "" : k + 1 == count ? (count == 2 ? " or " : ", or ") : ", ",
                                    (int)w, c);
            c += w + (e != NULL);
        }
        return;
    }
    case CLI_OPT_CUSTOM:
        snprintf(buf, n, "%s", o->note ? o->note : "a value");
        return;
    case CLI_OPT_INT:
    case CLI_OPT_SIZE:
        if (o->choices) { /* "1,4,9,16" -> "1, 4, 9 or 16" */
            const char *c = o->choices, *last = strrchr(c, ',');
            len = (size_t)snprintf(buf, n, "one of ");
            for (; *c && len + 6 < n; c++) {
                if (*c == ',')
                    len += (size_t)snprintf(buf + len, n - len, c == last ? " or " : ", ");
                else
                    buf[len++] = *c;
            }
            buf[len] = '\0';
            break;
        }
        what = "an integer";
        /* fall through */
    case CLI_OPT_NUM:
        snprintf(lo, sizeof lo, "%.10g", o->lo);
        snprintf(hi, sizeof hi, "%.10g", o->hi);
        if (o->type == CLI_OPT_INT && o->ival > 1)
            snprintf(buf, n, "a multiple of %d in [%s, %s]", o->ival, lo, hi);
        else if (isinf(o->lo) && isinf(o->hi))
            snprintf(buf, n, "%s", what);
        else if (isinf(o->hi))
            snprintf(buf, n, "%s %s %s", what, o->flags & CLI_OPT_LO_OPEN ? ">" : ">=", lo);
        else if (isinf(o->lo))
            snprintf(buf, n, "%s %s %s", what, o->flags & CLI_OPT_HI_OPEN ? "<" : "<=", hi);
        else
            snprintf(buf, n, "%s in %c%s, %s%c", what, o->flags & CLI_OPT_LO_OPEN ? '(' : '[', lo, hi,
                     o->flags & CLI_OPT_HI_OPEN ? ')' : ']');
        break;
    }
    len = strlen(buf);
    if (o->note && len + 4 < n)
        snprintf(buf + len, n - len, " (%s)", o->note);
}

void cli_opt_bad(const char *cmd, const cli_opt *row, const char *value)
{
    char d[256];
    describe(row, d, sizeof d);
    cli_error(cmd, "%s '%s': expected %s", row->name, value ? value : "", d);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    double d = strtod(s, &end);
    if (end == s || *end || !isfinite(d))
        return -1;
    *out = d;
    return 0;
}

static int in_range(const cli_opt *o, double d)
{
    if (d < o->lo || d > o->hi)
        return 0;
    if ((o->flags & CLI_OPT_LO_OPEN) && d == o->lo)
        return 0;
    if ((o->flags & CLI_OPT_HI_OPEN) && d == o->hi)
        return 0;
    return 1;
}

/* 1 if the whole number @p d is one of the comma-separated @p list. */
static int in_list(const char *list, double d)
{
    const char *p = list;
    while (*p) {
        char *end;
        double x = strtod(p, &end);
        if (end == p)
            return 0;
        if (x == d)
            return 1;
        p = *end == ',' ? end + 1 : end;
    }
    return 0;
}

/* Store @p v through row @p o: 0, or 2 after a message. */
static int store(const char *cmd, const cli_opt *o, const char *v)
{
    double d;
    switch (o->type) {
    case CLI_OPT_STR:
        if ((o->flags & CLI_OPT_NONEMPTY) && !*v) {
            cli_error(cmd, "%s needs a non-empty value (%s)", o->name, o->note ? o->note : "a value");
            return 2;
        }
        *(const char **)o->dst = v;
        return 0;
    case CLI_OPT_INT:
    case CLI_OPT_SIZE:
        if (parse_double(v, &d) || d != floor(d) || !in_range(o, d) ||
            (o->choices && !in_list(o->choices, d)) || (o->ival > 1 && fmod(d, o->ival) != 0)) {
            cli_opt_bad(cmd, o, v);
            return 2;
        }
        if (o->type == CLI_OPT_INT)
            *(int *)o->dst = (int)d;
        else
            *(size_t *)o->dst = (size_t)d;
        return 0;
    case CLI_OPT_NUM:
        if (parse_double(v, &d) || !in_range(o, d)) {
            cli_opt_bad(cmd, o, v);
            return 2;
        }
        *(double *)o->dst = d;
        return 0;
    case CLI_OPT_VEC: {
        double tmp[4];
        const char *s = v;
        int k;
        for (k = 0; k < o->ival && k < 4; k++) {
            char *end;
            tmp[k] = strtod(s, &end);
            if (end == s || !isfinite(tmp[k]) || (k + 1 < o->ival ? *end != ',' : *end != '\0')) {
                cli_opt_bad(cmd, o, v);
                return 2;
            }
            s = end + (k + 1 < o->ival);
        }
        memcpy(o->dst, tmp, (size_t)o->ival * sizeof tmp[0]);
        return 0;
    }
    case CLI_OPT_ENUM: {
        const char *c = o->choices;
        int k = 0;
        size_t vl = strlen(v);
        while (*c) {
            const char *e = strchr(c, '|');
            size_t w = e ? (size_t)(e - c) : strlen(c);
            if (w == vl && !strncmp(c, v, w)) {
                *(int *)o->dst = o->values ? o->values[k] : k;
                return 0;
            }
            k++;
            c += w + (e != NULL);
        }
        cli_opt_bad(cmd, o, v);
        return 2;
    }
    case CLI_OPT_CUSTOM:
        return o->parse(cmd, o, v) ? 2 : 0;
    default:
        return 2;
    }
}

/* Levenshtein distance of two short strings (capped at 64 characters). */
static size_t edit_distance(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b), i, j, prev[65], cur[65];
    if (la > 64 || lb > 64)
        return 99;
    for (j = 0; j <= lb; j++)
        prev[j] = j;
    for (i = 1; i <= la; i++) {
        cur[0] = i;
        for (j = 1; j <= lb; j++) {
            size_t sub = prev[j - 1] + (a[i - 1] != b[j - 1]), del = prev[j] + 1, ins = cur[j - 1] + 1;
            cur[j] = sub < del ? (sub < ins ? sub : ins) : (del < ins ? del : ins);
        }
        memcpy(prev, cur, (lb + 1) * sizeof cur[0]);
    }
    return prev[lb];
}

const cli_opt *cli_opt_find(const cli_opt *opts, const char *name)
{
    for (; opts && opts->name; opts++)
        if (!strcmp(opts->name, name))
            return opts;
    return NULL;
}

/* The row for argument @p a ("--name", "--name=value" or an alias); *eq
 * points at the "=value" part or is NULL. */
static cli_opt *match(cli_opt *tab, size_t n, const char *a, const char **eq)
{
    size_t k;
    *eq = NULL;
    for (k = 0; k < n; k++) {
        size_t len = strlen(tab[k].name);
        if (!strcmp(a, tab[k].name) || (tab[k].alias && !strcmp(a, tab[k].alias)))
            return &tab[k];
        if (!strncmp(a, tab[k].name, len) && a[len] == '=') {
            *eq = a + len + 1;
            return &tab[k];
        }
    }
    return NULL;
}

const char *cli_nearest(const char *s, const char *const *names, size_t n, size_t stride)
{
    size_t k, best = CLI_OPT_SUGGEST_DIST + 1, dist;
    const char *near = NULL;
    for (k = 0; k < n; k++) {
        const char *name = *(const char *const *)(const void *)((const char *)names + k * stride);
        dist = edit_distance(s, name);
        if (dist < best) {
            best = dist;
            near = name;
        }
    }
    return near;
}

static void unknown(const char *cmd, const cli_opt *tab, size_t n, const char *a)
{
    size_t alen;
    const char *near, *eq = strchr(a, '=');
    char name[80];
    alen = eq ? (size_t)(eq - a) : strlen(a);
    snprintf(name, sizeof name, "%.*s", (int)(alen < 79 ? alen : 79), a);
    near = cli_nearest(name, &tab[0].name, n, sizeof tab[0]);
    if (a[0] != '-')
        cli_error(cmd, "unexpected argument '%s': options start with -- (terrascene %s --help)", a, cmd);
    else if (near)
        cli_error(cmd, "unknown option '%s' (did you mean %s? terrascene %s --help)", a, near, cmd);
    else
        cli_error(cmd, "unknown option '%s' (terrascene %s --help)", a, cmd);
}

int cli_opt_parse(const char *cmd, cli_opt *opts, cli_inputs *in, int argc, char **argv,
                  void (*help)(const cli_opt *opts))
{
    cli_opt *tab, *o;
    size_t n = 0, k, nin;
    int i, rc = 0;
    cli_opt irows[INPUT_ROWS_MAX];
    for (o = opts; o && o->name; o++)
        n++;
    nin = in ? input_rows(in, irows) : 0;
    tab = malloc((n + nin + 1) * sizeof *tab);
    if (!tab) {
        cli_error(cmd, "out of memory");
        return 2;
    }
    if (n)
        memcpy(tab, opts, n * sizeof *tab);
    for (k = 0; k < nin; k++)
        tab[n + k] = irows[k];
    for (i = 1; i < argc && !rc; i++) {
        const char *a = argv[i], *eq, *v;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            if (help)
                help(opts);
            rc = 1;
            break;
        }
        o = match(tab, n + nin, a, &eq);
        if (!o) {
            unknown(cmd, tab, n + nin, a);
            rc = 2;
            break;
        }
        if (o->type == CLI_OPT_FLAG) {
            if (eq) {
                cli_error(cmd, "%s takes no value, got '%s'", o->name, a);
                rc = 2;
                break;
            }
            *(int *)o->dst = o->ival;
        } else {
            if (eq) {
                v = eq;
            } else if (i + 1 < argc) {
                v = argv[++i];
            } else {
                char d[256];
                describe(o, d, sizeof d);
                cli_error(cmd, "%s needs a value: %s", o->name, d);
                rc = 2;
                break;
            }
            rc = store(cmd, o, v);
        }
        o->given = i;
    }
    /* the command's rows get their "given" marks back */
    for (k = 0; k < n; k++)
        opts[k].given = tab[k].given;
    free(tab);
    return rc;
}

int cli_opt_scale(const char *cmd, const cli_opt *row, const char *value)
{
    (void)row;
    return cli_parse_scale(cmd, value, (int *)row->dst, (double *)row->dst2);
}

void cli_opt_help(FILE *f, const cli_opt *opts, int col)
{
    for (; opts && opts->name; opts++) {
        const char *label = opts->label ? opts->label : opts->name, *t = opts->help;
        int len = 2 + (int)strlen(label);
        if (!t)
            continue;
        fprintf(f, "  %s%*s", label, len < col ? col - len : 2, "");
        for (;;) {
            const char *e = strchr(t, '\n');
            fprintf(f, "%.*s\n", (int)(e ? (size_t)(e - t) : strlen(t)), t);
            if (!e)
                break;
            t = e + 1;
            fprintf(f, "%*s", col, "");
        }
    }
}

const char *cli_input_help(void)
{
    static char text[4096];
    static cli_inputs dummy;
    cli_opt rows[INPUT_ROWS_MAX];
    FILE *f;
    if (text[0])
        return text;
    input_rows(&dummy, rows);
    f = fmemopen(text, sizeof text - 1, "w");
    if (!f)
        return "input options: (out of memory)\n";
    fputs("input options:\n", f);
    cli_opt_help(f, rows, 27);
    fputs("rules: invalid parcel geometry is rejected with its fid (not repaired); NULL\n"
          "areas count as none; negative, NaN or infinite areas are errors.\n",
          f);
    fclose(f);
    return text;
}
