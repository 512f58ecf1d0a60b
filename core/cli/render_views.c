/* render_views.c - `render --views FILE.csv`: one view request per row,
 * every message naming the line and the column.  GPL-2.0-or-later. */
#include "render_views.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/** Largest views file read (bytes) and most views in one run. */
#define RV_MAX_FILE (16u << 20)
#define RV_MAX_VIEWS 100000
#define RV_MAX_COLS 32

static const char *const RV_COLS[] = {"name", "azimuth", "tilt", "distance", "vfov", "zoom",
                                      "target", "pos", "look", "up", "ortho", NULL};

static void rv_err(const char *path, size_t line, const char *col, const char *fmt, const char *val)
{
    fprintf(stderr, "terrascene render: %s line %zu", path, line);
    if (col)
        fprintf(stderr, ", column %s", col);
    fprintf(stderr, ": ");
    fprintf(stderr, fmt, val ? val : "");
    fputc('\n', stderr);
}

/* One CSV record from *p (RFC 4180: commas, "quoted" cells with ""
 * escapes, CRLF or LF; or semicolons, as a European spreadsheet writes it,
 * when the header row has semicolons and no comma: @p sep).  Cells are
 * NUL-terminated in place (the buffer is rewritten); *line counts newlines.
 * Returns the cell count, -1 on an unterminated quote, -2 on too many cells. */
static int csv_record(char **p, char **cells, size_t *line, char sep)
{
    char *s = *p, *w;
    int n = 0;
    for (;;) {
        if (n == RV_MAX_COLS)
            return -2;
        cells[n++] = w = s;
        if (*s == '"') {
            s++;
            for (;;) {
                if (!*s)
                    return -1;
                if (*s == '"' && s[1] == '"') {
                    *w++ = '"';
                    s += 2;
                } else if (*s == '"') {
                    s++;
                    break;
                } else {
                    if (*s == '\n')
                        (*line)++;
                    *w++ = *s++;
                }
            }
            while (*s && *s != sep && *s != '\n' && *s != '\r')
                *w++ = *s++; /* text after the closing quote: kept */
        } else {
            while (*s && *s != sep && *s != '\n' && *s != '\r')
                *w++ = *s++;
        }
        if (*s == sep) {
            *w = '\0';
            s++;
            continue;
        }
        if (*s == '\r')
            *s++ = '\0';
        if (*s == '\n') {
            s++;
            (*line)++;
        }
        *w = '\0';
        *p = s;
        return n;
    }
}

static char *trim(char *s)
{
    char *e;
    while (isspace((unsigned char)*s))
        s++;
    e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = '\0';
    return s;
}

static int num(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return end == s || *trim(end) || errno || !isfinite(*out) ? -1 : 0;
}

static int vec3(const char *s, double *out)
{
    int i;
    char *end;
    for (i = 0; i < 3; i++) {
        while (isspace((unsigned char)*s) || (i && (*s == ',' || *s == ';')))
            s++;
        out[i] = strtod(s, &end);
        if (end == s || !isfinite(out[i]))
            return -1;
        s = end;
    }
    while (isspace((unsigned char)*s))
        s++;
    return *s ? -1 : 0;
}

/* The whole file (at most RV_MAX_FILE bytes, text) into *buf (malloc'd,
 * NUL-terminated); *start past a UTF-8 byte order mark.  0, 2 (cannot read
 * it: a usage error) or -1, after a message. */
static int read_views_file(const char *path, char **buf, char **start)
{
    FILE *f = fopen(path, "rb");
    size_t len;
    *buf = NULL;
    if (!f) {
        fprintf(stderr, "terrascene render: --views %s: cannot read it: %s\n", path, strerror(errno));
        return 2;
    }
    *buf = malloc(RV_MAX_FILE + 1);
    if (!*buf) {
        fclose(f);
        fprintf(stderr, "terrascene render: out of memory\n");
        return -1;
    }
    len = fread(*buf, 1, RV_MAX_FILE + 1, f);
    fclose(f);
    if (len > RV_MAX_FILE) {
        fprintf(stderr, "terrascene render: --views %s is larger than %u bytes\n", path, RV_MAX_FILE);
        return -1;
    }
    (*buf)[len] = '\0';
    if (memchr(*buf, '\0', len)) {
        fprintf(stderr, "terrascene render: --views %s is not a text (CSV) file\n", path);
        return -1;
    }
    *start = *buf;
    if (len >= 3 && (unsigned char)(*buf)[0] == 0xEF && (unsigned char)(*buf)[1] == 0xBB &&
        (unsigned char)(*buf)[2] == 0xBF)
        *start += 3; /* UTF-8 byte order mark */
    return 0;
}

/* The header row: each column's index in RV_COLS into colkind, their count
 * into *ncol.  0, or -1 after a message. */
static int read_header(const char *path, char **p, size_t *line, int *colkind, int *ncol, char sep)
{
    char *cells[RV_MAX_COLS];
    int k, have_name = 0;
    *ncol = csv_record(p, cells, line, sep);
    if (*ncol <= 0) {
        rv_err(path, 1, NULL, "a header row naming the columns is needed (name,azimuth,tilt,...)%s", NULL);
        return -1;
    }
    for (k = 0; k < *ncol; k++) {
        const char *c = trim(cells[k]);
        int j, m;
        colkind[k] = -1;
        if (!c[0]) { /* an empty file, or a header with an empty cell (a trailing comma) */
            char at[32];
            snprintf(at, sizeof at, "%d", k + 1);
            if (*ncol == 1)
                rv_err(path, 1, NULL, "a header row naming the columns is needed (name,azimuth,tilt,...)%s", NULL);
            else
                rv_err(path, 1, NULL, "header cell %s is empty (a column needs a name; a trailing comma?)", at);
            return -1;
        }
        for (j = 0; RV_COLS[j]; j++) {
            for (m = 0; c[m] && RV_COLS[j][m] && tolower((unsigned char)c[m]) == RV_COLS[j][m]; m++)
                ;
            if (!c[m] && !RV_COLS[j][m])
                colkind[k] = j;
        }
        if (colkind[k] < 0) {
            rv_err(path, 1, c, "unknown column '%s' (known: name, azimuth, tilt, distance, vfov, zoom, target, pos, look, up, ortho)", c);
            return -1;
        }
        for (j = 0; j < k; j++)
            if (colkind[j] == colkind[k]) {
                rv_err(path, 1, c, "column '%s' is given twice", c);
                return -1;
            }
        have_name |= colkind[k] == 0;
    }
    if (!have_name) {
        rv_err(path, 1, NULL, "the header has no 'name' column (it names each view's output files)%s", NULL);
        return -1;
    }
    return 0;
}

/* One non-empty cell @p c of column kind @p kind into the view @p r (pos
 * and look noted in *has_pos / *has_look).  0, or -1 after a message. */
static int read_cell(const char *path, size_t rline, int kind, const char *c, rv_view *r, int *has_pos,
                     int *has_look)
{
    const char *col = RV_COLS[kind];
    double x, xyz[3];
    size_t j;
    switch (kind) {
    case 0:
        if (strlen(c) > RV_MAX_NAME) {
            rv_err(path, rline, col, "name '%s' is longer than 63 characters", c);
            return -1;
        }
        for (j = 0; c[j]; j++)
            if (!isalnum((unsigned char)c[j]) && c[j] != '_' && c[j] != '-' && c[j] != '.') {
                rv_err(path, rline, col,
                       "name '%s' may hold only letters, digits, '_', '-' and '.' (it goes into file names)", c);
                return -1;
            }
        strcpy(r->name, c);
        return 0;
    case 1: case 2: case 3: case 4: case 5:
        if (num(c, &x)) {
            rv_err(path, rline, col, "'%s' is not a number", c);
            return -1;
        }
        if (kind == 1) {
            r->view.azimuth = x;
        } else if (kind == 2) {
            if (!(x >= 0 && x < 180)) {
                rv_err(path, rline, col, "tilt '%s' must be in [0, 180) degrees", c);
                return -1;
            }
            r->view.tilt = x;
        } else if (kind == 3) {
            if (!(x > 0)) {
                rv_err(path, rline, col, "distance '%s' must be > 0 metres", c);
                return -1;
            }
            r->view.distance = x;
        } else if (kind == 4) {
            if (!(x > 0 && x < 180)) {
                rv_err(path, rline, col, "vfov '%s' must be in (0, 180) degrees", c);
                return -1;
            }
            r->view.vfov = x;
        } else {
            if (!(x > 0)) {
                rv_err(path, rline, col, "zoom '%s' must be > 0", c);
                return -1;
            }
            r->view.zoom = x;
        }
        return 0;
    case 6: case 7: case 8: case 9:
        if (vec3(c, xyz)) {
            rv_err(path, rline, col, "'%s' is not three numbers x,y,z", c);
            return -1;
        }
        memcpy(kind == 6 ? r->view.target : kind == 7 ? r->view.pos : kind == 8 ? r->view.look : r->view.up, xyz,
               sizeof xyz);
        *has_pos |= kind == 7;
        *has_look |= kind == 8;
        return 0;
    case 10:
        if (strcmp(c, "0") && strcmp(c, "1")) {
            rv_err(path, rline, col, "ortho '%s' must be 0 or 1", c);
            return -1;
        }
        r->view.ortho = c[0] == '1';
        return 0;
    default:
        return 0;
    }
}

/* The checks of a whole row @p r against the @p nv views before it.  0, or
 * -1 after a message. */
static int check_row(const char *path, size_t rline, const rv_view *v, size_t nv, rv_view *r, int has_pos,
                     int has_look)
{
    size_t j;
    if (!r->name[0]) {
        rv_err(path, rline, "name", "every view needs a name%s", NULL);
        return -1;
    }
    for (j = 0; j < nv; j++) /* in any case: 'a' and 'A' are one file on Windows and macOS disks */
        if (!strcasecmp(v[j].name, r->name)) {
            if (strcmp(v[j].name, r->name))
                rv_err(path, rline, "name", "name '%s' differs from an earlier view's only in case (one file "
                                            "name on Windows and macOS disks)", r->name);
            else
                rv_err(path, rline, "name", "name '%s' is used twice (it names the output files)", r->name);
            return -1;
        }
    if (has_pos != has_look) {
        rv_err(path, rline, has_pos ? "look" : "pos", "pos and look go together%s", NULL);
        return -1;
    }
    if (has_pos)
        r->view.has_pos = 1;
    return 0;
}

int rv_read_csv(const char *path, const trs_view *base, rv_view **out, size_t *n)
{
    char *buf = NULL, *p, *cells[RV_MAX_COLS];
    int colkind[RV_MAX_COLS], ncol, k, rc;
    size_t line = 1, cap = 0, nv = 0, hl;
    char sep;
    rv_view *v = NULL;
    *out = NULL;
    *n = 0;
    rc = read_views_file(path, &buf, &p);
    if (rc) {
        free(buf);
        return rc;
    }
    rc = -1;
    hl = strcspn(p, "\r\n");
    sep = memchr(p, ';', hl) && !memchr(p, ',', hl) ? ';' : ',';
    if (read_header(path, &p, &line, colkind, &ncol, sep))
        goto done;
    while (*p) {
        size_t rline = line;
        int nc = csv_record(&p, cells, &line, sep), empty = 1, has_pos = 0, has_look = 0;
        rv_view *r;
        if (nc == -1) {
            rv_err(path, rline, NULL, "a quoted cell is not closed%s", NULL);
            goto done;
        }
        if (nc == -2 || nc > ncol) {
            rv_err(path, rline, NULL, "more cells than the header's columns%s", NULL);
            goto done;
        }
        for (k = 0; k < nc; k++)
            if (*trim(cells[k]))
                empty = 0;
        if (empty)
            continue; /* blank lines */
        if (nv == RV_MAX_VIEWS) {
            rv_err(path, rline, NULL, "more than 100000 views%s", NULL);
            goto done;
        }
        if (nv == cap) {
            size_t nc2 = cap ? 2 * cap : 16;
            rv_view *nvv = realloc(v, nc2 * sizeof *nvv);
            if (!nvv) {
                fprintf(stderr, "terrascene render: out of memory\n");
                goto done;
            }
            v = nvv;
            cap = nc2;
        }
        r = &v[nv];
        memset(r, 0, sizeof *r);
        r->view = *base;
        for (k = 0; k < nc; k++) {
            const char *c = trim(cells[k]);
            if (*c && read_cell(path, rline, colkind[k], c, r, &has_pos, &has_look))
                goto done;
        }
        if (check_row(path, rline, v, nv, r, has_pos, has_look))
            goto done;
        nv++;
    }
    if (!nv) {
        rv_err(path, line, NULL, "no views (a header and at least one row)%s", NULL);
        goto done;
    }
    *out = v;
    *n = nv;
    v = NULL;
    rc = 0;
done:
    free(v);
    free(buf);
    return rc;
}

char *rv_frame_path(const char *path, const char *name)
{
    const char *dot, *sl;
    size_t stem, n;
    char *o;
    if (!path)
        return NULL;
    dot = strrchr(path, '.');
    sl = strrchr(path, '/');
    stem = dot && (!sl || dot > sl) ? (size_t)(dot - path) : strlen(path);
    n = strlen(path) + strlen(name) + 2;
    o = malloc(n);
    if (o)
        snprintf(o, n, "%.*s_%s%s", (int)stem, path, name, path + stem);
    return o;
}
