/* textable.c - the texture-table rule, one for every front end: the CLI and
 * trs_scene_read_textures (a file through io_vector.c) and the plugin (the
 * rows of an in-memory QGIS table, trs_texture_table_from_rows) hand the
 * table over as cells of text and get the same rows, or the same error.
 *
 * The rule (terrascene.h repeats it):
 *   - columns are found by name, case-insensitively: "vegetation" and "path"
 *     are required, "id" is optional (absent: the row number from 1);
 *   - rows whose cells are all empty are skipped (blank CSV lines); any
 *     other row with an empty id, vegetation or path is an error naming the
 *     row (rows are numbered from 1, the header not counted);
 *   - an id is an integer (a real with no fraction, "3.0", is accepted);
 *   - values are trimmed of surrounding white space;
 *   - relative image paths are made absolute against the table's folder
 *     (lexically: "." and ".." resolved, symbolic links kept);
 *   - vegetation types must be unique; the table must have a row.
 * No GDAL here.  GPL-2.0-or-later. */
#include "textable.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

static char *dup_n(const char *s, size_t n)
{
    char *d = trs_malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = '\0';
    }
    return d;
}

static char *dup_trim(const char *s)
{
    size_t n;
    while (*s && isspace((unsigned char)*s))
        s++;
    n = strlen(s);
    while (n && isspace((unsigned char)s[n - 1]))
        n--;
    return dup_n(s, n);
}

static int is_blank(const char *s)
{
    if (!s)
        return 1;
    while (*s && isspace((unsigned char)*s))
        s++;
    return !*s;
}

void textable_normalize_path(char *p)
{
    char *out = p, *in = p;
    if (*in != '/')
        return;
    while (*in) {
        while (*in == '/')
            in++;
        if (!*in)
            break;
        if (in[0] == '.' && (in[1] == '/' || !in[1])) {
            in += 1;
            continue;
        }
        if (in[0] == '.' && in[1] == '.' && (in[2] == '/' || !in[2])) {
            in += 2;
            while (out > p && *--out != '/')
                ;
            continue;
        }
        *out++ = '/';
        while (*in && *in != '/')
            *out++ = *in++;
    }
    if (out == p)
        *out++ = '/';
    *out = '\0';
}

int textable_abs_dir_of(const char *path, char **out)
{
    const char *slash = strrchr(path, '/');
    char *dir, *res;
    char cwd[PATH_MAX];
    size_t dl, nl;
    *out = NULL;
    if (!slash)
        dir = trs_strdup(".");
    else if (slash == path)
        dir = trs_strdup("/");
    else
        dir = dup_n(path, (size_t)(slash - path));
    if (!dir)
        return TRS_ERR_NOMEM;
    if (dir[0] == '/') {
        textable_normalize_path(dir);
        *out = dir;
        return TRS_OK;
    }
    if (!getcwd(cwd, sizeof cwd)) {
        trs_mfree(dir);
        return TRS_ERR_IO;
    }
    dl = strlen(cwd);
    nl = strlen(dir);
    res = trs_malloc(dl + nl + 2);
    if (!res) {
        trs_mfree(dir);
        return TRS_ERR_NOMEM;
    }
    memcpy(res, cwd, dl);
    res[dl] = '/';
    memcpy(res + dl + 1, dir, nl + 1);
    textable_normalize_path(res);
    trs_mfree(dir);
    *out = res;
    return TRS_OK;
}

/* @p p made absolute against @p dir (NULL: kept as given) and normalised. */
static char *join_abs(const char *dir, const char *p)
{
    char *res;
    size_t a, b;
    if (p[0] == '/' || !dir) {
        res = trs_strdup(p);
        if (res && p[0] == '/')
            textable_normalize_path(res);
        return res;
    }
    a = strlen(dir);
    b = strlen(p);
    res = trs_malloc(a + b + 2);
    if (res) {
        memcpy(res, dir, a);
        res[a] = '/';
        memcpy(res + a + 1, p, b + 1);
        textable_normalize_path(res);
    }
    return res;
}

static int tt_err(trs_ctx *ctx, const char *where, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
static int tt_err(trs_ctx *ctx, const char *where, int code, const char *fmt, ...)
{
    char buf[TRS_ERRMSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    return trs_err(ctx, code, "%s: %s", where, buf);
}

static int find_col(size_t ncols, const char *const *names, const char *want)
{
    size_t c;
    for (c = 0; c < ncols; c++) {
        const char *n = names[c];
        size_t len;
        if (!n)
            continue;
        while (*n && isspace((unsigned char)*n))
            n++;
        len = strlen(n);
        while (len && isspace((unsigned char)n[len - 1]))
            len--;
        if (len == strlen(want) && !strncasecmp(n, want, len))
            return (int)c;
    }
    return -1;
}

/* an integer, or a real without fraction; 0 on success */
static int parse_id(const char *s, int64_t *id)
{
    char *end;
    long long ll;
    double d;
    while (isspace((unsigned char)*s))
        s++;
    errno = 0;
    ll = strtoll(s, &end, 10);
    while (isspace((unsigned char)*end))
        end++;
    if (end != s && !*end && !errno) {
        *id = (int64_t)ll;
        return 0;
    }
    errno = 0;
    d = strtod(s, &end);
    while (isspace((unsigned char)*end))
        end++;
    if (end == s || *end || errno || !isfinite(d) || d != floor(d) || fabs(d) > 9.0e15)
        return -1;
    *id = (int64_t)d;
    return 0;
}

void textable_free(io_textures *t)
{
    size_t i;
    if (!t)
        return;
    for (i = 0; i < t->n; i++) {
        trs_mfree(t->veg[i]);
        trs_mfree(t->paths[i]);
    }
    trs_mfree(t->ids);
    trs_mfree(t->veg);
    trs_mfree(t->paths);
    t->ids = NULL;
    t->veg = t->paths = NULL;
    t->n = 0;
}

int textable_from_cells(trs_ctx *ctx, const char *where, size_t ncols, const char *const *names,
                        size_t nrows, const char *const *cells, const char *base_dir,
                        const char *id_col, const char *veg_col, const char *path_col,
                        io_textures *out)
{
    int ii, vi, pi, rc;
    size_t r, c, k;
    if (!id_col)
        id_col = "id";
    if (!veg_col)
        veg_col = "vegetation";
    if (!path_col)
        path_col = "path";
    ii = find_col(ncols, names, id_col);
    vi = find_col(ncols, names, veg_col);
    pi = find_col(ncols, names, path_col);
    out->n = 0;
    out->ids = NULL;
    out->veg = out->paths = NULL;
    if (vi < 0 || pi < 0) {
        char have[512];
        size_t hl = 0;
        have[0] = '\0';
        for (c = 0; c < ncols; c++) {
            int w = snprintf(have + hl, sizeof have - hl, "%s%s", c ? ", " : "",
                             names[c] ? names[c] : "");
            if (w < 0 || (size_t)w >= sizeof have - hl)
                break;
            hl += (size_t)w;
        }
        return tt_err(ctx, where, TRS_ERR_INPUT,
                      "no column '%s' (the table needs columns %s,%s,%s; it has: %s)",
                      vi < 0 ? veg_col : path_col, id_col, veg_col, path_col, ncols ? have : "none");
    }
    if (nrows && (!(out->ids = trs_mallocarray(nrows, sizeof *out->ids)) ||
                  !(out->veg = trs_calloc(nrows, sizeof *out->veg)) ||
                  !(out->paths = trs_calloc(nrows, sizeof *out->paths)))) {
        rc = tt_err(ctx, where, TRS_ERR_NOMEM, "out of memory");
        goto fail;
    }
    for (r = 0; r < nrows; r++) {
        const char *const *row = cells + r * ncols;
        int64_t id = (int64_t)(r + 1);
        char *v, *p;
        for (c = 0; c < ncols && is_blank(row[c]); c++)
            ;
        if (c == ncols)
            continue; /* a blank line */
        if (ii >= 0) {
            if (is_blank(row[ii])) {
                rc = tt_err(ctx, where, TRS_ERR_INPUT, "row %zu: empty '%s'", r + 1, id_col);
                goto fail;
            }
            if (parse_id(row[ii], &id)) {
                rc = tt_err(ctx, where, TRS_ERR_INPUT, "row %zu: '%s' value '%s' is not an integer",
                            r + 1, id_col, row[ii]);
                goto fail;
            }
        }
        if (is_blank(row[vi]) || is_blank(row[pi])) {
            rc = tt_err(ctx, where, TRS_ERR_INPUT, "row %zu (id %lld): empty '%s'", r + 1,
                        (long long)id, is_blank(row[vi]) ? veg_col : path_col);
            goto fail;
        }
        v = dup_trim(row[vi]);
        p = dup_trim(row[pi]);
        out->paths[out->n] = p ? join_abs(base_dir, p) : NULL;
        trs_mfree(p);
        out->veg[out->n] = v;
        out->ids[out->n] = id;
        out->n++;
        if (!v || !out->paths[out->n - 1]) {
            rc = tt_err(ctx, where, TRS_ERR_NOMEM, "out of memory");
            goto fail;
        }
    }
    if (out->n == 0) {
        rc = tt_err(ctx, where, TRS_ERR_INPUT, "the table has no rows");
        goto fail;
    }
    /* duplicate vegetation types, all of them in one message */
    {
        char dup[512];
        size_t dl = 0, i;
        dup[0] = '\0';
        for (i = 0; i < out->n; i++)
            for (k = 0; k < i; k++)
                if (!strcmp(out->veg[i], out->veg[k])) {
                    int w = snprintf(dup + dl, sizeof dup - dl, "%s'%s' (rows %zu and %zu)",
                                     dl ? ", " : "", out->veg[i], k + 1, i + 1);
                    if (w > 0 && (size_t)w < sizeof dup - dl)
                        dl += (size_t)w;
                    break;
                }
        if (dl) {
            rc = tt_err(ctx, where, TRS_ERR_INPUT,
                        "duplicate vegetation type%s %s; each type needs exactly one row",
                        strchr(dup, ',') ? "s" : "", dup);
            goto fail;
        }
    }
    return TRS_OK;
fail:
    textable_free(out);
    return rc;
}
