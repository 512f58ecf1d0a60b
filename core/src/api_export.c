/* api_export.c - the export stage's public entry points: the format table
 * (one row per format, one writer per row), argument checks, and the
 * exporters' view of the scene (export.h: surfaces, mappings, textures,
 * georeference).  The writers are export_gltf.c (GLB, glTF), export_obj.c
 * (textured OBJ + MTL), export_web.c (web page) and io_tin.c (TIN as
 * GeoPackage / OBJ).  GPL-2.0-or-later. */
#include "export.h"
#include "io.h"
#include "io_out.h"
#include "scene.h"
#include "select.h"
#include "texture.h"
#include "tin.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

/** Default aspect (W/H) of the camera stored in a glTF asset's extras: the
 *  renderer's default 1280 x 800. */
#define EXP_DEFAULT_ASPECT 1.6

/* ---- the format table ---------------------------------------------------- */
static const trs_export_format_info exp_formats[] = {
    {TRS_EXPORT_GLB, "glb", ".glb", "glTF 2.0 binary: nodes per parcel, textures embedded, georeferenced extras"},
    {TRS_EXPORT_GLTF, "gltf", ".gltf", "glTF 2.0 JSON + .bin + texture images beside it"},
    {TRS_EXPORT_OBJ, "obj", ".obj", "textured Wavefront OBJ + MTL, texture images copied beside it"},
    {TRS_EXPORT_WEB, "web", "/", "a folder: index.html, scene.glb and a three.js viewer (no network needed)"},
    {TRS_EXPORT_TIN_GPKG, "tin-gpkg", ".gpkg", "the TIN as GeoPackage (one Polygon Z per triangle)"},
    {TRS_EXPORT_TIN_OBJ, "tin-obj", ".obj", "the TIN as untextured OBJ (shared vertices, a group per parcel)"},
};
#define EXP_NFORMATS (sizeof exp_formats / sizeof exp_formats[0])

TRS_API size_t trs_export_format_count(void)
{
    return EXP_NFORMATS;
}

TRS_API int trs_export_format_get(size_t i, trs_export_format_info *out)
{
    if (!out || i >= EXP_NFORMATS)
        return TRS_ERR_MISUSE;
    *out = exp_formats[i];
    return TRS_OK;
}

static int ends_with(const char *s, const char *suf)
{
    size_t n = strlen(s), m = strlen(suf);
    return n > m && !strcasecmp(s + n - m, suf);
}

TRS_API int trs_export_format_from_path(const char *path)
{
    struct stat st;
    size_t n;
    if (!path || !path[0])
        return -1;
    n = strlen(path);
    if (path[n - 1] == '/' || (stat(path, &st) == 0 && S_ISDIR(st.st_mode)))
        return TRS_EXPORT_WEB;
    if (ends_with(path, ".glb"))
        return TRS_EXPORT_GLB;
    if (ends_with(path, ".gltf"))
        return TRS_EXPORT_GLTF;
    if (ends_with(path, ".obj"))
        return TRS_EXPORT_OBJ;
    return -1;
}

TRS_API void trs_export_opts_init(trs_export_opts *o)
{
    if (!o)
        return;
    memset(o, 0, sizeof *o);
    o->format = TRS_EXPORT_AUTO;
    o->method = TRS_MAP_FLATTEN;
    o->both_mappings = 1;
    o->exaggeration = 1.0;
    o->outside = 1;
    o->copy_textures = 1;
    o->producer = "export";
    o->comment = NULL;
    o->web_assets = NULL;
    o->camera_aspect = EXP_DEFAULT_ASPECT;
}

/* ---- buffers -------------------------------------------------------------- */
void exp_buf_free(exp_buf *b)
{
    trs_mfree(b->p);
    memset(b, 0, sizeof *b);
}

static int buf_reserve(exp_buf *b, size_t extra)
{
    size_t cap;
    char *p;
    if (b->failed)
        return -1;
    if (b->n + extra + 1 <= b->cap)
        return 0;
    cap = b->cap ? b->cap : 4096;
    while (cap < b->n + extra + 1)
        cap *= 2;
    p = trs_realloc(b->p, cap);
    if (!p) {
        b->failed = 1;
        return -1;
    }
    b->p = p;
    b->cap = cap;
    return 0;
}

void exp_buf_add(exp_buf *b, const void *data, size_t n)
{
    if (buf_reserve(b, n))
        return;
    memcpy(b->p + b->n, data, n);
    b->n += n;
    b->p[b->n] = 0;
}

void exp_buf_printf(exp_buf *b, const char *fmt, ...)
{
    va_list ap;
    int k;
    char small[256];
    va_start(ap, fmt);
    k = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (k < 0) {
        b->failed = 1;
        return;
    }
    if ((size_t)k < sizeof small) {
        exp_buf_add(b, small, (size_t)k);
        return;
    }
    if (buf_reserve(b, (size_t)k))
        return;
    va_start(ap, fmt);
    vsnprintf(b->p + b->n, (size_t)k + 1, fmt, ap);
    va_end(ap);
    b->n += (size_t)k;
}

void exp_buf_json_str(exp_buf *b, const char *s)
{
    const unsigned char *c = (const unsigned char *)(s ? s : "");
    exp_buf_add(b, "\"", 1);
    for (; *c; c++) {
        if (*c == '"' || *c == '\\') {
            char e[2] = {'\\', (char)*c};
            exp_buf_add(b, e, 2);
        } else if (*c < 0x20) {
            exp_buf_printf(b, "\\u%04x", *c);
        } else {
            exp_buf_add(b, c, 1);
        }
    }
    exp_buf_add(b, "\"", 1);
}

void exp_buf_json_num(exp_buf *b, double v)
{
    if (!isfinite(v))
        exp_buf_add(b, "null", 4);
    else if (v == floor(v) && fabs(v) < 1e15)
        exp_buf_printf(b, "%.0f", v);
    else
        exp_buf_printf(b, "%.17g", v);
}

/* ---- helpers shared by the writers --------------------------------------- */
const char *exp_map_name(int method)
{
    return method == TRS_MAP_PROJECTION ? "projection" : "flatten";
}

void exp_gltf_pos(const exp_scene *e, int32_t v, double out[3])
{
    const double *p = e->xyz + 3 * (size_t)v;
    out[0] = p[0];
    out[1] = p[2] * e->exaggeration;
    out[2] = -p[1];
}

int exp_read_file(trs_ctx *ctx, const char *what, const char *path, unsigned char **data, size_t *n)
{
    FILE *f = fopen(path, "rb");
    long len;
    unsigned char *d;
    *data = NULL;
    *n = 0;
    if (!f)
        return trs_err(ctx, TRS_ERR_IO, "export: cannot read %s '%s': %s", what, path, strerror(errno));
    if (fseek(f, 0, SEEK_END) != 0 || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return trs_err(ctx, TRS_ERR_IO, "export: cannot read %s '%s': not a regular file", what, path);
    }
    d = trs_malloc((size_t)len + 1);
    if (!d) {
        fclose(f);
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory reading %s '%s'", what, path);
    }
    if (fread(d, 1, (size_t)len, f) != (size_t)len) {
        int e = errno;
        fclose(f);
        trs_mfree(d);
        return trs_err(ctx, TRS_ERR_IO, "export: cannot read %s '%s': %s", what, path, strerror(e));
    }
    fclose(f);
    *data = d;
    *n = (size_t)len;
    return TRS_OK;
}

struct exp_pending {
    io_out *out;
    long long *expect;
    size_t n, cap;
};

exp_pending *exp_pending_new(void)
{
    return trs_calloc(1, sizeof(exp_pending));
}

int exp_pending_add(trs_ctx *ctx, exp_pending *set, io_out *o, long long expect)
{
    if (!set)
        return io_out_commit(ctx, o, expect);
    if (set->n == set->cap) {
        size_t cap = set->cap ? 2 * set->cap : 8;
        io_out *no = trs_reallocarray(set->out, cap, sizeof *no);
        long long *ne;
        if (no)
            set->out = no;
        ne = no ? trs_reallocarray(set->expect, cap, sizeof *ne) : NULL;
        if (ne)
            set->expect = ne;
        if (!no || !ne) {
            io_out_abort(o);
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        }
        set->cap = cap;
    }
    set->out[set->n] = *o;
    set->expect[set->n] = expect;
    set->n++;
    return TRS_OK;
}

int exp_pending_commit(trs_ctx *ctx, exp_pending *set)
{
    size_t i;
    int rc = TRS_OK;
    if (!set)
        return TRS_OK;
    for (i = 0; i < set->n; i++) {
        if (rc == TRS_OK)
            rc = io_out_commit(ctx, &set->out[i], set->expect[i]);
        else
            io_out_abort(&set->out[i]);
    }
    set->n = 0;
    return rc;
}

void exp_pending_free(exp_pending *set)
{
    size_t i;
    if (!set)
        return;
    for (i = 0; i < set->n; i++)
        io_out_abort(&set->out[i]);
    trs_mfree(set->out);
    trs_mfree(set->expect);
    trs_mfree(set);
}

int exp_write_file(trs_ctx *ctx, exp_pending *set, const char *what, const char *path, const void *data, size_t n)
{
    io_out out;
    FILE *f;
    int rc = io_out_begin(ctx, what, path, NULL, 0, &out);
    if (rc)
        return rc;
    f = fopen(out.tmp, "wb");
    if (!f) {
        rc = trs_err(ctx, TRS_ERR_IO, "%s: cannot create '%s': %s", what, path, strerror(errno));
        io_out_abort(&out);
        return rc;
    }
    if ((n && fwrite(data, 1, n, f) != n) || fflush(f) != 0 || ferror(f)) {
        int e = errno;
        fclose(f);
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "%s: writing '%s' failed: %s; the old file is kept", what, path,
                       strerror(e));
    }
    if (fclose(f) != 0) {
        int e = errno;
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "%s: writing '%s' failed: %s; the old file is kept", what, path,
                       strerror(e));
    }
    return exp_pending_add(ctx, set, &out, (long long)n);
}

/* Can this PNG hold transparent texels: colour type 4 or 6 (an alpha
 * channel) or a tRNS chunk before the first IDAT?  Anything it cannot read
 * as PNG chunks counts as yes (the image is then decoded and checked). */
static int png_may_have_alpha(const unsigned char *d, size_t n)
{
    size_t at = 8;
    if (n < 33 || d[25] == 4 || d[25] == 6)
        return 1;
    while (at + 12 <= n) {
        size_t len = ((size_t)d[at] << 24) | ((size_t)d[at + 1] << 16) | ((size_t)d[at + 2] << 8) | d[at + 3];
        if (!memcmp(d + at + 4, "tRNS", 4))
            return 1;
        if (!memcmp(d + at + 4, "IDAT", 4) || !memcmp(d + at + 4, "IEND", 4))
            return 0;
        if (len > n - at - 12)
            return 1;
        at += 12 + len;
    }
    return 1;
}

int exp_image_bytes(trs_ctx *ctx, const exp_scene *e, int row, const char *scratch_dir, unsigned char **data,
                    size_t *n, const char **mime, const char **ext)
{
    trs_image img;
    const trs_image *src = NULL;
    char *tmp = NULL;
    size_t len;
    int rc;
    *data = NULL;
    *n = 0;
    memset(&img, 0, sizeof img);
    if (row >= 0) {
        const char *path = e->tex[row].path;
        const trs_image *mem = e->tex[row].img;
        tex_alpha_stats st;
        int png;
        rc = exp_read_file(ctx, "texture image", path, data, n);
        if (rc && mem && mem->rgba) {
            /* not readable as a file (an image given in memory): encode the scene's copy */
            size_t bytes = (size_t)mem->w * (size_t)mem->h * 4;
            ctx->errmsg[0] = 0;
            img.rgba = trs_malloc(bytes);
            if (!img.rgba)
                return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory copying texture '%s'", path);
            memcpy(img.rgba, mem->rgba, bytes);
            img.w = mem->w;
            img.h = mem->h;
        } else if (rc) {
            return rc;
        } else {
            png = *n >= 8 && !memcmp(*data, "\x89PNG\r\n\x1a\n", 8);
            if (png && !png_may_have_alpha(*data, *n)) {
                *mime = "image/png";
                *ext = ".png";
                return TRS_OK;
            }
            if (*n >= 3 && (*data)[0] == 0xFF && (*data)[1] == 0xD8 && (*data)[2] == 0xFF) {
                *mime = "image/jpeg";
                *ext = ".jpg";
                return TRS_OK;
            }
            rc = io_image_read(ctx, path, &img);
            if (rc) {
                trs_mfree(*data);
                *data = NULL;
                *n = 0;
                return rc;
            }
            if (png) {
                /* an alpha channel: the file as it is only if every texel is opaque */
                size_t i, np = (size_t)img.w * (size_t)img.h;
                for (i = 0; i < np && img.rgba[4 * i + 3] == 255; i++)
                    ;
                if (i == np) {
                    trs_image_clear(&img);
                    *mime = "image/png";
                    *ext = ".png";
                    return TRS_OK;
                }
            }
            trs_mfree(*data);
            *data = NULL;
            *n = 0;
        }
        /* transparent texels as the renderer shows them: composited over the
         * ground texture (viewers of an opaque material would show the RGB
         * under alpha 0 instead) */
        if (tex_composite_over_ground(&img, &st) != TRS_OK) {
            trs_image_clear(&img);
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory compositing texture '%s'", path);
        }
        src = &img;
    } else {
        if (tex_make_ground(&img, EXP_GROUND_SIDE) != TRS_OK)
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory making the ground texture");
        src = &img;
    }
    /* re-encode as PNG through a scratch file beside the output */
    len = strlen(scratch_dir) + 64;
    tmp = trs_malloc(len);
    if (!tmp) {
        trs_image_clear(&img);
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    }
    snprintf(tmp, len, "%s/.terrascene-tmp-%ld-img%d.png", scratch_dir, (long)getpid(), row);
    rc = io_image_write(ctx, tmp, src->w, src->h, 4, src->rgba, (size_t)src->w * 4);
    trs_image_clear(&img);
    if (rc == TRS_OK)
        rc = exp_read_file(ctx, "encoded texture image", tmp, data, n);
    unlink(tmp);
    trs_mfree(tmp);
    *mime = "image/png";
    *ext = ".png";
    return rc;
}

/* ---- the exporters' view of the scene -------------------------------------- */
static void mtl_name(char *buf, size_t n, const char *veg, size_t row)
{
    size_t i = 0;
    const char *s = veg ? veg : "";
    for (; *s && i + 1 < n; s++)
        buf[i++] = ((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') ||
                    *s == '-' || *s == '_')
                       ? *s
                       : '_';
    buf[i] = 0;
    if (!i)
        snprintf(buf, n, "texture_%zu", row);
}

static void exp_scene_free(exp_scene *e)
{
    trs_mfree(e->surf);
    trs_mfree(e->order);
    trs_mfree((void *)e->parcel_veg);
    trs_mfree(e->stretch);
    trs_mfree(e->tex);
    trs_mfree(e->crs_wkt);
}

/* The texture row of triangle @p t's mixed-crop strip, -1: none (the
 * parcel's own texture). */
static int32_t strip_row(const trs_scene *s, const int32_t *veg_row, size_t t)
{
    int32_t v;
    if (!veg_row)
        return -1;
    v = s->tri_veg[t];
    return v >= 0 && (size_t)v < s->nveg ? veg_row[v] : -1;
}

static int exp_scene_build(trs_ctx *ctx, const trs_scene *s, const trs_export_opts *o, exp_scene *e)
{
    const tin_mesh *m = s->tin;
    trs_uv_view uv;
    size_t p, k, t, nsurf = 0, pos = 0, first;
    int32_t *count = NULL, *veg_row = NULL;
    memset(e, 0, sizeof *e);
    e->opts = o;
    e->nv = m->nv;
    e->nt = m->nt;
    e->xyz = m->xyz;
    e->tris = m->tri;
    memcpy(e->origin, s->origin, sizeof e->origin);
    e->nmaps = 1;
    e->map[0] = o->method;
    e->map[1] = -1;
    if (trs_scene_get_uv(ctx, s, o->method, &uv) != TRS_OK)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: the scene has no %s texture coordinates yet "
                                            "(trs_scene_flatten with that method first)",
                       exp_map_name(o->method));
    e->uv[0] = uv.uv;
    e->comp = uv.tri_component;
    if (o->both_mappings && o->format != TRS_EXPORT_OBJ) {
        trs_uv_view uv2;
        if (s->uv[1 - o->method] && trs_scene_get_uv(ctx, s, 1 - o->method, &uv2) == TRS_OK) {
            e->map[1] = 1 - o->method;
            e->uv[1] = uv2.uv;
            e->nmaps = 2;
        }
    }
    e->nparcels = m->nparcels;
    e->fid = s->fid;
    e->nveg = s->nveg;
    e->veg_names = s->veg_names;
    e->areas = s->areas;
    e->z_scale = s->opts.z_scale;
    e->exaggeration = o->exaggeration;
    e->crs = s->crs;
    e->textured = s->selected && s->ntex > 0 && s->parcel_tex;
    e->parcel_tex = e->textured ? s->parcel_tex : NULL;
    e->parcel_veg = trs_calloc(e->nparcels + 1, sizeof *e->parcel_veg);
    e->stretch = trs_calloc(e->nparcels + 1, sizeof *e->stretch);
    e->ntex = s->ntex;
    e->tex = trs_calloc(s->ntex + 1, sizeof *e->tex);
    e->surf = trs_calloc(m->nt + 2, sizeof *e->surf); /* at most one per triangle, + outside */
    e->order = trs_mallocarray(m->nt + 1, sizeof *e->order);
    if (!e->parcel_veg || !e->stretch || !e->tex || !e->surf || !e->order)
        goto nomem;
    for (k = 0; k < s->ntex; k++) {
        e->tex[k].id = s->tex_id[k];
        e->tex[k].vegetation = s->tex_veg[k];
        e->tex[k].path = s->tex_path[k];
        e->tex[k].img = s->tex_img ? &s->tex_img[k] : NULL;
        mtl_name(e->tex[k].material, sizeof e->tex[k].material, s->tex_veg[k], k);
    }
    for (p = 0; p < e->nparcels; p++) {
        int j;
        if (s->selected) {
            const char *veg = NULL;
            size_t row = 0;
            if (trs_scene_parcel_texture(ctx, s, p, &row, &veg) == TRS_OK) {
                e->parcel_veg[p] = veg;
                if (e->textured && row < e->ntex)
                    e->tex[row].used = 1;
            }
        }
        for (j = 0; j < 2; j++) {
            trs_distortion d;
            int meth = j == 0 ? e->map[0] : e->map[1];
            e->stretch[p][j][0] = e->stretch[p][j][1] = NAN;
            if (meth >= 0 && trs_scene_get_distortion(ctx, s, meth, p, &d) == TRS_OK) {
                e->stretch[p][j][0] = d.l2_stretch;
                e->stretch[p][j][1] = d.linf_stretch;
            }
        }
    }
    ctx->errmsg[0] = 0;
    /* mixed-crop strips (--mix strips): each strip triangle takes its crop's
     * texture row; a component is split by row, the parcel's own texture
     * first */
    if (e->textured && s->tri_veg && s->nveg) {
        veg_row = trs_mallocarray(s->nveg, sizeof *veg_row);
        if (!veg_row)
            goto nomem;
        for (k = 0; k < s->nveg; k++)
            veg_row[k] = select_find_row(s->ntex, s->tex_veg, s->veg_names[k]);
    }
    /* surfaces: each parcel's components in order (counting sort), then outside */
    count = trs_calloc(m->nt + 2, sizeof *count);
    if (!count)
        goto nomem;
    for (p = 0; p < e->nparcels; p++) {
        size_t a = m->parcel_tri_start[p], b = m->parcel_tri_start[p + 1];
        int32_t ncomp = 0, c;
        for (t = a; t < b; t++)
            if (e->comp[t] + 1 > ncomp)
                ncomp = e->comp[t] + 1;
        if (ncomp > (int32_t)(b - a))
            ncomp = (int32_t)(b - a);
        for (c = 0; c <= ncomp; c++)
            count[c] = 0;
        for (t = a; t < b; t++)
            if (e->comp[t] >= 0 && e->comp[t] < ncomp)
                count[e->comp[t]]++;
        first = nsurf;
        for (c = 0; c < ncomp; c++) {
            int32_t row, rmax = veg_row ? (int32_t)e->ntex - 1 : -1;
            if (!count[c])
                continue;
            for (row = -1; row <= rmax; row++) {
                size_t start = pos;
                for (t = a; t < b; t++)
                    if (e->comp[t] == c && strip_row(s, veg_row, t) == row)
                        e->order[pos++] = (int32_t)t;
                if (pos == start)
                    continue;
                if (row >= 0)
                    e->tex[row].used = 1;
                e->surf[nsurf].parcel = (int32_t)p;
                /* without strips: the mapping's component, as flatten -o names it */
                e->surf[nsurf].component = veg_row ? (int32_t)(nsurf - first) : c;
                e->surf[nsurf].tex_row = row;
                e->surf[nsurf].t0 = start;
                e->surf[nsurf].t1 = pos;
                nsurf++;
            }
        }
        for (k = first; k < nsurf; k++) /* surfaces of this parcel: components (x strips) */
            e->surf[k].ncomp = veg_row ? (int32_t)(nsurf - first) : ncomp;
    }
    if (o->outside && m->parcel_tri_start[m->nparcels] < m->nt) {
        e->surf[nsurf].parcel = -1;
        e->surf[nsurf].component = 0;
        e->surf[nsurf].ncomp = 1;
        e->surf[nsurf].tex_row = -1;
        e->surf[nsurf].t0 = pos;
        for (t = m->parcel_tri_start[m->nparcels]; t < m->nt; t++)
            e->order[pos++] = (int32_t)t;
        e->surf[nsurf].t1 = pos;
        nsurf++;
    }
    e->nsurf = nsurf;
    trs_mfree(count);
    trs_mfree(veg_row);
    return TRS_OK;
nomem:
    trs_mfree(count);
    trs_mfree(veg_row);
    exp_scene_free(e);
    return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
}

/* CRS WKT, EPSG code and the default camera (glTF only). */
static int exp_scene_georef(trs_ctx *ctx, const trs_scene *s, exp_scene *e)
{
    trs_camera cam;
    int rc, j;
    e->epsg = 0;
    if (e->crs && !strncasecmp(e->crs, "EPSG:", 5))
        e->epsg = atoi(e->crs + 5);
    if (e->crs) {
        rc = io_crs_wkt(ctx, e->crs, &e->crs_wkt);
        if (rc)
            return rc;
    }
    rc = trs_camera_default(ctx, s, e->opts->camera_aspect, &cam);
    if (rc)
        return rc;
    for (j = 0; j < 2; j++) {
        const double *q = j == 0 ? cam.pos : cam.look;
        e->camera[j][0] = q[0] - e->origin[0];
        e->camera[j][1] = (q[2] - e->origin[2]) * e->exaggeration;
        e->camera[j][2] = -(q[1] - e->origin[1]);
    }
    e->camera[2][0] = cam.up[0];
    e->camera[2][1] = cam.up[2];
    e->camera[2][2] = -cam.up[1];
    e->camera_vfov = cam.vfov;
    e->camera_aspect = e->opts->camera_aspect;
    return TRS_OK;
}

static int tin_export(trs_ctx *ctx, const trs_scene *s, const char *path)
{
    const char **ptex = NULL, *ground = NULL;
    size_t p;
    int rc;
    if (s->selected && s->parcel_tex && s->ntex) {
        ptex = trs_calloc(s->nparcels + 1, sizeof *ptex);
        if (!ptex)
            return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        for (p = 0; p < s->nparcels; p++)
            ptex[p] = s->parcel_tex[p] >= 0 ? s->tex_path[s->parcel_tex[p]] : NULL;
    }
    rc = io_tin_write(ctx, s, path, ptex, ground);
    trs_mfree(ptex);
    return rc;
}

TRS_API int trs_scene_export(trs_ctx *ctx, const trs_scene *scene, const char *path,
                             const trs_export_opts *opts, trs_progress_fn progress, void *user)
{
    trs_export_opts o;
    trs_progress prog;
    exp_scene e;
    int fmt, rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    ctx->errmsg[0] = 0;
    if (!scene || !path || !path[0])
        return trs_err(ctx, TRS_ERR_MISUSE, "export: no scene or no output path");
    if (opts)
        o = *opts;
    else
        trs_export_opts_init(&o);
    if (!o.producer)
        o.producer = "export";
    fmt = o.format == TRS_EXPORT_AUTO ? trs_export_format_from_path(path) : o.format;
    if (fmt < TRS_EXPORT_GLB || fmt > TRS_EXPORT_TIN_OBJ)
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "export: '%s': the output must end in .glb, .gltf or .obj, or be a folder (web page)",
                       path);
    o.format = fmt;
    if (o.method != TRS_MAP_FLATTEN && o.method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: method %d is not flatten (0) or projection (1)", o.method);
    if (!isfinite(o.exaggeration) || o.exaggeration <= 0 || o.exaggeration > 1000)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: exaggeration %g is not in (0, 1000]", o.exaggeration);
    if (!isfinite(o.camera_aspect) || o.camera_aspect <= 0 || o.camera_aspect > 100)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: camera aspect %g is not in (0, 100]", o.camera_aspect);
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: the TIN is not built (trs_scene_build_tin first)");
    if (scene->from_mesh)
        return trs_err(ctx, TRS_ERR_MISUSE, "export: a scene made from a mesh has no parcels to export");
    if (fmt == TRS_EXPORT_TIN_GPKG || fmt == TRS_EXPORT_TIN_OBJ) {
        if (fmt == TRS_EXPORT_TIN_GPKG && !ends_with(path, ".gpkg"))
            return trs_err(ctx, TRS_ERR_MISUSE, "export: '%s': a GeoPackage TIN must end in .gpkg", path);
        if (fmt == TRS_EXPORT_TIN_OBJ && !ends_with(path, ".obj"))
            return trs_err(ctx, TRS_ERR_MISUSE, "export: '%s': an OBJ TIN must end in .obj", path);
        return tin_export(ctx, scene, path);
    }
    if ((fmt == TRS_EXPORT_GLB && !ends_with(path, ".glb")) || (fmt == TRS_EXPORT_GLTF && !ends_with(path, ".gltf")) ||
        (fmt == TRS_EXPORT_OBJ && !ends_with(path, ".obj")))
        return trs_err(ctx, TRS_ERR_MISUSE, "export: '%s': the %s format needs the extension %s", path,
                       exp_formats[fmt - 1].name, exp_formats[fmt - 1].extension);
    rc = exp_scene_build(ctx, scene, &o, &e);
    if (rc)
        return rc;
    trs_progress_init(&prog, progress, user);
    e.prog = &prog;
    if (fmt != TRS_EXPORT_OBJ)
        rc = exp_scene_georef(ctx, scene, &e);
    if (rc == TRS_OK)
        rc = trs_progress_report(ctx, &prog, 0.0, "export");
    if (rc == TRS_OK) {
        if (fmt == TRS_EXPORT_GLB || fmt == TRS_EXPORT_GLTF)
            rc = exp_write_gltf(ctx, &e, path, fmt == TRS_EXPORT_GLB);
        else if (fmt == TRS_EXPORT_OBJ)
            rc = exp_write_obj(ctx, &e, path);
        else
            rc = exp_write_web(ctx, &e, path);
    }
    if (rc == TRS_OK)
        rc = trs_progress_report(ctx, &prog, 1.0, "export");
    exp_scene_free(&e);
    return rc;
}
