/* objload.c - a small, strict-but-tolerant Wavefront OBJ reader for the
 * command-line tool (see objload.h for what it accepts).
 * GPL-2.0-or-later. */
#include "objload.h"

#include "terrascene.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The library's allocator (terrascene.h): the mesh goes to the core and is
 * released with trs_free, and the allocation-failure hook reaches it. */
static void *obj_malloc(size_t n) { return trs_alloc(n); }
static void *obj_mallocarray(size_t c, size_t n) { return trs_alloc_resize(NULL, c, n); }
static void *obj_realloc(void *p, size_t n) { return trs_alloc_resize(p, n, 1); }
static void *obj_reallocarray(void *p, size_t c, size_t n) { return trs_alloc_resize(p, c, n); }
static char *obj_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = obj_malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

/** Initial capacity (elements) of the growing arrays. */
#define OBJ_INITIAL_CAP 256
/** Most triangles a mesh may have: callers number the 3 corners of each
 *  in int32. */
#define OBJ_MAX_TRIANGLES ((size_t)INT32_MAX / 3)
/** Initial line buffer size (bytes); lines of any length are read. */
#define OBJ_LINE_CAP 256

typedef struct obj_reader {
    const char *path;
    long line;
    char *err;
    size_t errlen;
    /* growing arrays */
    size_t cap_v, cap_vt, cap_t, cap_g;
    /* face corner scratch */
    int32_t *cv, *ct;
    size_t cap_c;
    /* current group */
    char *gname;     /* current name (owned) */
    long gindex;     /* its index in groups, -1 until a face uses it */
    int any_vt;      /* some corner named a vt */
    /* deferred checks of positive indices */
    long max_v, max_v_line, max_vt, max_vt_line;
} obj_reader;

static int obj_fail(obj_reader *r, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static int obj_fail(obj_reader *r, int code, const char *fmt, ...)
{
    va_list ap;
    int n;
    if (!r->err || r->errlen == 0)
        return code;
    if (r->line > 0)
        n = snprintf(r->err, r->errlen, "%s:%ld: ", r->path, r->line);
    else
        n = snprintf(r->err, r->errlen, "%s: ", r->path);
    if (n < 0 || (size_t)n >= r->errlen)
        return code;
    va_start(ap, fmt);
    vsnprintf(r->err + n, r->errlen - (size_t)n, fmt, ap);
    va_end(ap);
    return code;
}

/* Grow *p (elements of size sz, capacity *cap) to hold at least need. */
static int obj_grow(void **p, size_t *cap, size_t need, size_t sz)
{
    size_t nc;
    void *q;
    if (need <= *cap)
        return 0;
    nc = *cap ? *cap : OBJ_INITIAL_CAP;
    while (nc < need) {
        if (nc > SIZE_MAX / 2 / sz)
            return -1;
        nc *= 2;
    }
    q = obj_reallocarray(*p, nc, sz);
    if (!q)
        return -1;
    *p = q;
    *cap = nc;
    return 0;
}

/* Read one line (any length) into *buf; returns 1 on a line, 0 at EOF,
 * -1 on a read error, -2 out of memory.  The newline is removed. */
static int obj_getline(FILE *f, char **buf, size_t *cap)
{
    size_t len = 0;
    if (!*buf) {
        *buf = obj_malloc(OBJ_LINE_CAP);
        if (!*buf)
            return -2;
        *cap = OBJ_LINE_CAP;
    }
    for (;;) {
        if (!fgets(*buf + len, (int)(*cap - len < (size_t)0x7fffffff ? *cap - len : (size_t)0x7fffffff), f)) {
            if (ferror(f))
                return -1;
            if (len == 0)
                return 0;
            break;
        }
        len += strlen(*buf + len);
        if (len > 0 && (*buf)[len - 1] == '\n')
            break;
        if (feof(f))
            break;
        if (len + 1 >= *cap) {
            char *nb;
            if (*cap > SIZE_MAX / 2)
                return -2;
            nb = obj_realloc(*buf, *cap * 2);
            if (!nb)
                return -2;
            *buf = nb;
            *cap *= 2;
        }
    }
    while (len > 0 && ((*buf)[len - 1] == '\n' || (*buf)[len - 1] == '\r'))
        (*buf)[--len] = '\0';
    return 1;
}

static char *skip_ws(char *s)
{
    while (*s == ' ' || *s == '\t' || *s == '\f' || *s == '\v')
        s++;
    return s;
}

/* Parse up to maxn doubles from s; returns how many were read (stops at
 * the end of the line), or -1 on a malformed or non-finite number. */
static int parse_doubles(char *s, double *out, int maxn, int *extra)
{
    int n = 0;
    *extra = 0;
    for (;;) {
        char *e;
        double x;
        s = skip_ws(s);
        if (*s == '\0' || *s == '#')
            return n;
        errno = 0;
        x = strtod(s, &e);
        if (e == s || (*e && !isspace((unsigned char)*e) && *e != '#'))
            return -1;
        if (!isfinite(x))
            return -1;
        if (n < maxn)
            out[n++] = x;
        else
            *extra = 1;
        s = e;
    }
}

/* Parse one index token part ("12", "-3"); sets *out to the raw value.
 * Returns pointer past it or NULL on a bad token. */
static char *parse_index(char *s, long *out)
{
    char *e;
    long v;
    errno = 0;
    v = strtol(s, &e, 10);
    if (e == s || errno == ERANGE)
        return NULL;
    *out = v;
    return e;
}

/* Resolve a raw OBJ index (1-based or negative) against count; -1 = bad. */
static long resolve(long raw, size_t count)
{
    if (raw > 0)
        return raw - 1;
    /* -raw would overflow for LONG_MIN: compare in unsigned arithmetic */
    if (raw < 0 && count <= (size_t)LONG_MAX && 0UL - (unsigned long)raw <= (unsigned long)count)
        return (long)count + raw;
    return -1;
}

static int set_group(obj_reader *r, const char *name)
{
    char *copy = obj_strdup(name);
    if (!copy)
        return -1;
    trs_free(r->gname);
    r->gname = copy;
    r->gindex = -1;
    return 0;
}

/* Index of the current group in m->groups, adding it on first use. */
static long current_group(obj_reader *r, obj_mesh *m)
{
    size_t i;
    if (r->gindex >= 0)
        return r->gindex;
    for (i = m->ngroups; i-- > 0;)
        if (!strcmp(m->groups[i], r->gname))
            return r->gindex = (long)i;
    if (obj_grow((void **)&m->groups, &r->cap_g, m->ngroups + 1, sizeof *m->groups))
        return -1;
    m->groups[m->ngroups] = obj_strdup(r->gname);
    if (!m->groups[m->ngroups])
        return -1;
    r->gindex = (long)m->ngroups++;
    return r->gindex;
}

static int read_face(obj_reader *r, obj_mesh *m, char *s)
{
    size_t nc = 0, k;
    long g;
    for (;;) {
        long vi, ti = 0, rv, rt = -1, dummy;
        char *p;
        s = skip_ws(s);
        if (*s == '\0' || *s == '#')
            break;
        p = parse_index(s, &vi);
        if (!p || vi == 0)
            return obj_fail(r, TRS_ERR_INPUT, "bad vertex index in face near '%.20s'", s);
        if (*p == '/') {
            p++;
            if (*p != '/') {
                p = parse_index(p, &ti);
                if (!p || ti == 0)
                    return obj_fail(r, TRS_ERR_INPUT, "bad texture index in face near '%.20s'",
                                    s);
            }
            if (*p == '/') {
                p++;
                if (*p && !isspace((unsigned char)*p)) {
                    p = parse_index(p, &dummy);
                    if (!p || dummy == 0)
                        return obj_fail(r, TRS_ERR_INPUT,
                                        "bad normal index in face near '%.20s'", s);
                }
            }
        }
        if (*p && !isspace((unsigned char)*p) && *p != '#')
            return obj_fail(r, TRS_ERR_INPUT, "bad face corner near '%.20s'", s);
        rv = resolve(vi, m->nv);
        if (rv < 0 || rv > INT32_MAX - 1)
            return obj_fail(r, TRS_ERR_INPUT, "vertex index %ld out of range (%zu vertices so far)",
                            vi, m->nv);
        if (vi > 0 && rv >= r->max_v) {
            r->max_v = rv;
            r->max_v_line = r->line;
        }
        if (ti != 0) {
            rt = resolve(ti, m->nvt);
            if (rt < 0 || rt > INT32_MAX - 1)
                return obj_fail(r, TRS_ERR_INPUT,
                                "texture index %ld out of range (%zu texture coordinates so far)",
                                ti, m->nvt);
            if (ti > 0 && rt >= r->max_vt) {
                r->max_vt = rt;
                r->max_vt_line = r->line;
            }
            r->any_vt = 1;
        }
        if (nc + 1 > r->cap_c) {
            /* cv and ct grow in lock-step (same capacity) */
            size_t cap2 = r->cap_c;
            int32_t *q;
            if (obj_grow((void **)&r->cv, &cap2, nc + 1, sizeof *r->cv))
                return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
            q = obj_reallocarray(r->ct, cap2, sizeof *r->ct);
            if (!q)
                return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
            r->ct = q;
            r->cap_c = cap2;
        }
        r->cv[nc] = (int32_t)rv;
        r->ct[nc] = (int32_t)rt;
        nc++;
        s = p;
    }
    if (nc < 3)
        return obj_fail(r, TRS_ERR_INPUT, "face with %zu corner%s (at least 3 needed)", nc,
                        nc == 1 ? "" : "s");
    g = current_group(r, m);
    if (g < 0)
        return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
    {
        size_t need, cap = r->cap_t;
        /* corners are numbered in int32 by the callers: 3 * triangles must fit */
        if (nc - 2 > OBJ_MAX_TRIANGLES - m->nt)
            return obj_fail(r, TRS_ERR_INPUT, "too many triangles (more than %lu)",
                            (unsigned long)OBJ_MAX_TRIANGLES);
        need = m->nt + nc - 2;
        if (obj_grow((void **)&m->tri, &cap, need * 3, sizeof *m->tri))
            return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
        if (cap != r->cap_t) {
            int32_t *q1 = obj_reallocarray(m->tri_vt, cap, sizeof *m->tri_vt);
            int32_t *q2;
            if (!q1)
                return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
            m->tri_vt = q1;
            q2 = obj_reallocarray(m->tri_group, cap / 3 + 1, sizeof *m->tri_group);
            if (!q2)
                return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
            m->tri_group = q2;
            r->cap_t = cap;
        }
    }
    for (k = 1; k + 1 < nc; k++) {
        size_t t = m->nt++;
        m->tri[3 * t] = r->cv[0];
        m->tri[3 * t + 1] = r->cv[k];
        m->tri[3 * t + 2] = r->cv[k + 1];
        m->tri_vt[3 * t] = r->ct[0];
        m->tri_vt[3 * t + 1] = r->ct[k];
        m->tri_vt[3 * t + 2] = r->ct[k + 1];
        m->tri_group[t] = (int32_t)g;
    }
    m->nfaces++;
    return 0;
}

static int read_line(obj_reader *r, obj_mesh *m, char *s)
{
    char *kw;
    size_t kl;
    s = skip_ws(s);
    if (*s == '\0' || *s == '#')
        return 0;
    kw = s;
    while (*s && !isspace((unsigned char)*s))
        s++;
    kl = (size_t)(s - kw);
    if (kl == 1 && kw[0] == 'v') {
        double x[3];
        int extra, n = parse_doubles(s, x, 3, &extra);
        if (n < 3)
            return obj_fail(r, TRS_ERR_INPUT, "vertex needs 3 finite coordinates");
        if (m->nv >= (size_t)INT32_MAX)
            return obj_fail(r, TRS_ERR_INPUT, "too many vertices");
        if (obj_grow((void **)&m->xyz, &r->cap_v, 3 * (m->nv + 1), sizeof *m->xyz))
            return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
        memcpy(m->xyz + 3 * m->nv, x, sizeof x);
        m->nv++;
        return 0;
    }
    if (kl == 2 && kw[0] == 'v' && kw[1] == 't') {
        double x[3] = {0, 0, 0};
        int extra, n = parse_doubles(s, x, 3, &extra);
        if (n < 1 || extra)
            return obj_fail(r, TRS_ERR_INPUT, "texture coordinate needs 1 to 3 finite numbers");
        if (m->nvt >= (size_t)INT32_MAX)
            return obj_fail(r, TRS_ERR_INPUT, "too many texture coordinates");
        if (obj_grow((void **)&m->vt, &r->cap_vt, 2 * (m->nvt + 1), sizeof *m->vt))
            return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
        m->vt[2 * m->nvt] = x[0];
        m->vt[2 * m->nvt + 1] = x[1];
        m->nvt++;
        return 0;
    }
    if (kl == 1 && kw[0] == 'f')
        return read_face(r, m, s);
    if (kl == 1 && kw[0] == 'g') {
        char *e;
        s = skip_ws(s);
        e = s + strlen(s);
        while (e > s && isspace((unsigned char)e[-1]))
            e--;
        *e = '\0';
        if (set_group(r, *s ? s : "default"))
            return obj_fail(r, TRS_ERR_NOMEM, "out of memory");
        return 0;
    }
    /* vn, vp, o, s, usemtl, mtllib, l, p, cstype...: not needed here */
    return 0;
}

/* Key of triangle t for finding repeats: its three (vertex, vt) corners
 * sorted, then its group (7 words). */
#define OBJ_KEY 7
static void tri_key(const obj_mesh *m, size_t t, uint32_t k[OBJ_KEY])
{
    uint64_t c[3], x;
    int i;
    for (i = 0; i < 3; i++)
        c[i] = (uint64_t)(uint32_t)m->tri[3 * t + (size_t)i] << 32 |
               (uint32_t)(m->tri_vt ? m->tri_vt[3 * t + (size_t)i] : -1);
    if (c[0] > c[1])
        x = c[0], c[0] = c[1], c[1] = x;
    if (c[1] > c[2])
        x = c[1], c[1] = c[2], c[2] = x;
    if (c[0] > c[1])
        x = c[0], c[0] = c[1], c[1] = x;
    for (i = 0; i < 3; i++) {
        k[2 * i] = (uint32_t)(c[i] >> 32);
        k[2 * i + 1] = (uint32_t)c[i];
    }
    k[6] = (uint32_t)m->tri_group[t];
}

static uint64_t key_hash(const uint32_t k[OBJ_KEY])
{
    uint64_t h = 0x2545F4914F6CDD1Dull;
    int i;
    for (i = 0; i < OBJ_KEY; i++) {
        h ^= k[i];
        h *= 0x9E3779B97F4A7C15ull;
        h ^= h >> 29;
    }
    return h;
}

/* Drop triangles that repeat an earlier one: the same three corners
 * (vertex and vt, in any order or winding) in the same group; keeps the
 * first, in file order.  O(n) with a hash table of 2 slots per triangle.
 * Returns 0, or -1 out of memory. */
static int dedup_triangles(obj_mesh *m)
{
    size_t cap = 16, mask, t, w = 0;
    int32_t *slot, *src;
    while (cap < 2 * m->nt)
        cap *= 2;
    mask = cap - 1;
    slot = obj_mallocarray(cap, sizeof *slot);
    src = obj_mallocarray(m->nt + 1, sizeof *src);
    if (!slot || !src) {
        trs_free(slot);
        trs_free(src);
        return -1;
    }
    for (t = 0; t < cap; t++)
        slot[t] = -1;
    for (t = 0; t < m->nt; t++) {
        uint32_t k[OBJ_KEY], q[OBJ_KEY];
        size_t h;
        tri_key(m, t, k);
        for (h = (size_t)key_hash(k) & mask; slot[h] >= 0; h = (h + 1) & mask) {
            tri_key(m, (size_t)slot[h], q);
            if (!memcmp(q, k, sizeof k))
                break;
        }
        if (slot[h] >= 0)
            continue; /* repeats the (kept) triangle slot[h] */
        /* keep t: moved down to w (w <= t; the table names kept ones only) */
        if (w != t) {
            memcpy(m->tri + 3 * w, m->tri + 3 * t, 3 * sizeof *m->tri);
            if (m->tri_vt)
                memcpy(m->tri_vt + 3 * w, m->tri_vt + 3 * t, 3 * sizeof *m->tri_vt);
            m->tri_group[w] = m->tri_group[t];
        }
        slot[h] = (int32_t)w;
        src[w] = (int32_t)t;
        w++;
    }
    trs_free(slot);
    m->ndup = m->nt - w;
    m->nt = w;
    if (m->ndup)
        m->tri_src = src;
    else
        trs_free(src);
    return 0;
}

void obj_mesh_free(obj_mesh *m)
{
    size_t i;
    if (!m)
        return;
    trs_free(m->xyz);
    trs_free(m->vt);
    trs_free(m->tri);
    trs_free(m->tri_vt);
    trs_free(m->tri_group);
    trs_free(m->tri_src);
    for (i = 0; i < m->ngroups; i++)
        trs_free(m->groups[i]);
    trs_free(m->groups);
    memset(m, 0, sizeof *m);
}

int obj_load(const char *path, obj_mesh *out, char *err, size_t errlen)
{
    obj_reader r;
    FILE *f;
    char *buf = NULL;
    size_t cap = 0;
    int rc = 0, got;
    if (err && errlen)
        err[0] = '\0';
    memset(&r, 0, sizeof r);
    r.path = path ? path : "(null)";
    r.err = err;
    r.errlen = errlen;
    r.max_v = r.max_vt = -1;
    if (!out)
        return obj_fail(&r, TRS_ERR_INPUT, "no output");
    memset(out, 0, sizeof *out);
    if (!path)
        return obj_fail(&r, TRS_ERR_IO, "no file name");
    f = fopen(path, "rb");
    if (!f)
        return obj_fail(&r, TRS_ERR_IO, "cannot open: %s", strerror(errno));
    if (set_group(&r, "default")) {
        fclose(f);
        return obj_fail(&r, TRS_ERR_NOMEM, "out of memory");
    }
    for (;;) {
        got = obj_getline(f, &buf, &cap);
        if (got == 0)
            break;
        r.line++;
        if (got == -1) {
            rc = obj_fail(&r, TRS_ERR_IO, "read error");
            break;
        }
        if (got == -2) {
            rc = obj_fail(&r, TRS_ERR_NOMEM, "out of memory");
            break;
        }
        rc = read_line(&r, out, buf);
        if (rc)
            break;
    }
    fclose(f);
    trs_free(buf);
    if (!rc) {
        if (r.max_v >= 0 && (size_t)r.max_v >= out->nv) {
            r.line = r.max_v_line;
            rc = obj_fail(&r, TRS_ERR_INPUT, "vertex index %ld out of range (%zu vertices)",
                          r.max_v + 1, out->nv);
        } else if (r.max_vt >= 0 && (size_t)r.max_vt >= out->nvt) {
            r.line = r.max_vt_line;
            rc = obj_fail(&r, TRS_ERR_INPUT,
                          "texture index %ld out of range (%zu texture coordinates)",
                          r.max_vt + 1, out->nvt);
        } else if (out->nv == 0) {
            r.line = 0;
            rc = obj_fail(&r, TRS_ERR_INPUT, "no vertices");
        }
    }
    if (!rc && out->nt > 0 && dedup_triangles(out)) {
        r.line = 0;
        rc = obj_fail(&r, TRS_ERR_NOMEM, "out of memory");
    }
    if (!rc && !r.any_vt) {
        trs_free(out->tri_vt);
        out->tri_vt = NULL;
    }
    trs_free(r.cv);
    trs_free(r.ct);
    trs_free(r.gname);
    if (rc)
        obj_mesh_free(out);
    return rc;
}
