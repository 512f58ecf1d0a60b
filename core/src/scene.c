/* scene.c - scene storage: WKB parsing into rings, ring validation,
 * derived-stage bookkeeping, texture loading, destruction.
 * Public argument validation is in the api_<stage>.c files (api_scene.c for
 * the inputs).  GPL-2.0-or-later. */
#include "scene.h"
#include "flatten.h"
#include "io.h"
#include "raycast.h"
#include "ring.h"
#include "select.h"
#include "texture.h"
#include "tin.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- ring storage -------------------------------------------------------- */

/* Capacity growth (doubling) of an array of @p elem-byte items. */
static int grow(void **p, size_t *cap, size_t need, size_t elem)
{
    size_t c = *cap;
    void *q;
    if (need <= c)
        return 1;
    if (c < 16)
        c = 16;
    while (c < need)
        c *= 2;
    q = trs_reallocarray(*p, c, elem);
    if (!q)
        return 0;
    *p = q;
    *cap = c;
    return 1;
}

static int rings_reserve(trs_scene *s, size_t add_rings, size_t add_pts)
{
    size_t nr = s->nrings + add_rings;
    size_t np = (s->ring_off ? s->ring_off[s->nrings] : 0) + add_pts;
    size_t c;
    if (!s->ring_off) {
        s->ring_off = trs_calloc(16, sizeof *s->ring_off);
        if (!s->ring_off)
            return 0;
        s->cap_ring_off = 16;
    }
    if (!grow((void **)&s->ring_off, &s->cap_ring_off, nr + 1, sizeof *s->ring_off))
        return 0;
    c = s->cap_rings;
    if (!grow((void **)&s->ring_parcel, &c, nr, sizeof *s->ring_parcel))
        return 0;
    c = s->cap_rings;
    if (!grow((void **)&s->ring_part, &c, nr, sizeof *s->ring_part))
        return 0;
    c = s->cap_rings;
    if (!grow((void **)&s->ring_hole, &c, nr, sizeof *s->ring_hole))
        return 0;
    s->cap_rings = c;
    c = s->cap_ring_pts;
    if (!grow((void **)&s->ring_xy, &c, np, 2 * sizeof *s->ring_xy))
        return 0;
    c = s->cap_ring_pts;
    if (!grow((void **)&s->ring_z, &c, np, sizeof *s->ring_z))
        return 0;
    s->cap_ring_pts = c;
    return 1;
}

/* ---- WKB ------------------------------------------------------------------ */

/** Largest |x| or |y| of a parcel vertex in its own CRS (metres, feet or
 *  degrees): far beyond any real CRS, and small enough that the ring
 *  check's exact predicates cannot overflow (products stay below 1e25). */
#define SCENE_MAX_INPUT_COORD 1e12

typedef struct wkb_reader {
    const unsigned char *p;
    size_t size, pos;
    int little;
} wkb_reader;

static int rd_u32(wkb_reader *r, uint32_t *v)
{
    const unsigned char *b;
    if (r->size - r->pos < 4)
        return 0;
    b = r->p + r->pos;
    r->pos += 4;
    if (r->little)
        *v = (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
    else
        *v = (uint32_t)b[3] | (uint32_t)b[2] << 8 | (uint32_t)b[1] << 16 | (uint32_t)b[0] << 24;
    return 1;
}

static int rd_f64(wkb_reader *r, double *v)
{
    unsigned char b[8];
    int i;
    if (r->size - r->pos < 8)
        return 0;
    for (i = 0; i < 8; i++)
        b[i] = r->p[r->pos + (size_t)(r->little ? i : 7 - i)];
    r->pos += 8;
    memcpy(v, b, 8);
    return 1;
}

/* Reads a geometry header: byte order, base type (1..7), dims (2, 3 or 4),
 * hasz. */
static int rd_header(wkb_reader *r, uint32_t *base, int *ncoord, int *hasz)
{
    uint32_t t;
    int hz = 0, hm = 0;
    if (r->size - r->pos < 1)
        return 0;
    r->little = r->p[r->pos] == 1;
    if (r->p[r->pos] > 1)
        return 0;
    r->pos++;
    if (!rd_u32(r, &t))
        return 0;
    if (t & 0x80000000u)
        hz = 1;
    if (t & 0x40000000u)
        hm = 1;
    if (t & 0x20000000u) { /* EWKB SRID */
        uint32_t srid;
        if (!rd_u32(r, &srid))
            return 0;
    }
    t &= 0x0FFFFFFFu;
    if (t >= 3000) {
        hz = 1;
        hm = 1;
        t -= 3000;
    } else if (t >= 2000) {
        hm = 1;
        t -= 2000;
    } else if (t >= 1000) {
        hz = 1;
        t -= 1000;
    }
    *base = t;
    *ncoord = 2 + hz + hm;
    *hasz = hz;
    return 1;
}

/* Reads one polygon body (after its header) as part @p part of parcel. */
/* Ring @p k's @p np vertices from the WKB into the scene's next ring slot
 * (reserved: xy, ring_z from @p base), consecutive duplicates dropped;
 * *n is the number kept (the closing vertex included). */
static int read_ring_vertices(trs_ctx *ctx, trs_scene *s, wkb_reader *r, int ncoord, int hasz, int64_t fid,
                              uint32_t k, uint32_t np, size_t base, size_t *n_out)
{
    double *xy = s->ring_xy + 2 * base;
    size_t n = 0;
    uint32_t i;
    for (i = 0; i < np; i++) {
        double c[4] = {0, 0, NAN, 0};
        int d;
        for (d = 0; d < ncoord; d++)
            if (!rd_f64(r, &c[d]))
                return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: truncated WKB", (long long)fid);
        if (!isfinite(c[0]) || !isfinite(c[1]))
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: ring %u vertex %u is not finite",
                           (long long)fid, k, i);
        if (fabs(c[0]) > SCENE_MAX_INPUT_COORD || fabs(c[1]) > SCENE_MAX_INPUT_COORD)
            return trs_err(ctx, TRS_ERR_INPUT,
                           "parcel fid %lld: ring %u vertex %u (%g, %g) is out of range (at most %g in the "
                           "layer's CRS)",
                           (long long)fid, k, i, c[0], c[1], SCENE_MAX_INPUT_COORD);
        if (!hasz)
            c[2] = NAN;
        /* drop consecutive duplicates */
        if (n > 0 && xy[2 * (n - 1)] == c[0] && xy[2 * (n - 1) + 1] == c[1])
            continue;
        xy[2 * n] = c[0];
        xy[2 * n + 1] = c[1];
        s->ring_z[base + n] = c[2];
        n++;
    }
    *n_out = n;
    return TRS_OK;
}

/* Ring @p k (@p n vertices read, the closing one included) must be closed,
 * simple and of non-zero area; *n loses the closing vertex. */
static int check_ring(trs_ctx *ctx, const double *xy, size_t *n, int64_t fid, uint32_t k, trs_progress *prog)
{
    int si;
    if (*n < 2 || xy[0] != xy[2 * (*n - 1)] || xy[1] != xy[2 * (*n - 1) + 1])
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: ring %u is not closed", (long long)fid, k);
    (*n)--; /* drop the closing vertex */
    if (*n < 3)
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: ring %u has zero area", (long long)fid, k);
    /* self-intersection first: a symmetric bow-tie also has zero signed area */
    si = ring_self_intersects(ctx, xy, *n, prog);
    if (si == -2)
        return TRS_ERR_CANCELLED; /* the message is set */
    if (si < 0)
        return trs_err(ctx, TRS_ERR_NOMEM, "parcel fid %lld: out of memory", (long long)fid);
    if (si)
        return trs_err(ctx, TRS_ERR_INPUT,
                       "parcel fid %lld: ring %u self-intersects (invalid geometry; repair it, "
                       "e.g. with QGIS 'Fix geometries')",
                       (long long)fid, k);
    if (ring_area2(xy, *n) == 0.0)
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: ring %u has zero area", (long long)fid, k);
    return TRS_OK;
}

static int parse_polygon(trs_ctx *ctx, trs_scene *s, wkb_reader *r, int ncoord, int hasz,
                         int32_t parcel, int64_t fid, int32_t part, trs_progress *prog)
{
    uint32_t nr, k;
    if (!rd_u32(r, &nr))
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: truncated WKB", (long long)fid);
    if (nr == 0)
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: empty polygon", (long long)fid);
    for (k = 0; k < nr; k++) {
        uint32_t np;
        size_t base, n = 0;
        int rc;
        if (!rd_u32(r, &np))
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: truncated WKB", (long long)fid);
        if ((size_t)np > (r->size - r->pos) / (size_t)(8 * ncoord))
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: truncated WKB ring", (long long)fid);
        if (np < 4)
            return trs_err(ctx, TRS_ERR_INPUT,
                           "parcel fid %lld: ring %u has %u points (a closed ring needs at least 4)",
                           (long long)fid, k, np);
        if (!rings_reserve(s, 1, np))
            return trs_err(ctx, TRS_ERR_NOMEM, "parcel fid %lld: out of memory", (long long)fid);
        base = s->ring_off[s->nrings];
        rc = read_ring_vertices(ctx, s, r, ncoord, hasz, fid, k, np, base, &n);
        if (rc == TRS_OK)
            rc = check_ring(ctx, s->ring_xy + 2 * base, &n, fid, k, prog);
        if (rc != TRS_OK)
            return rc;
        s->ring_parcel[s->nrings] = parcel;
        s->ring_part[s->nrings] = part;
        s->ring_hole[s->nrings] = k > 0;
        s->nrings++;
        s->ring_off[s->nrings] = base + n;
    }
    return TRS_OK;
}

int scene_parse_wkb(trs_ctx *ctx, trs_scene *s, int32_t parcel, int64_t fid,
                    const unsigned char *wkb, size_t size, trs_progress *prog)
{
    wkb_reader r = {wkb, size, 0, 1};
    uint32_t base;
    int ncoord, hasz, rc;
    size_t rings0 = s->nrings;
    if (!rd_header(&r, &base, &ncoord, &hasz))
        return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: not a valid WKB geometry", (long long)fid);
    if (base == 3) {
        rc = parse_polygon(ctx, s, &r, ncoord, hasz, parcel, fid, 0, prog);
        if (rc == TRS_OK)
            s->nparts++;
    } else if (base == 6) {
        uint32_t np, k;
        if (!rd_u32(&r, &np))
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: truncated WKB", (long long)fid);
        if (np == 0)
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: empty geometry", (long long)fid);
        rc = TRS_OK;
        for (k = 0; k < np && rc == TRS_OK; k++) {
            uint32_t b2;
            int nc2, hz2;
            if (!rd_header(&r, &b2, &nc2, &hz2) || b2 != 3) {
                rc = trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: MultiPolygon part %u is not a polygon",
                             (long long)fid, k);
                break;
            }
            rc = parse_polygon(ctx, s, &r, nc2, hz2, parcel, fid, (int32_t)k, prog);
            if (rc == TRS_OK)
                s->nparts++;
        }
    } else {
        static const char *const names[] = {"Geometry", "Point", "LineString", "Polygon", "MultiPoint",
                                             "MultiLineString", "MultiPolygon", "GeometryCollection"};
        return trs_err(ctx, TRS_ERR_INPUT,
                       "parcel fid %lld: geometry is a %s, parcels must be Polygon or MultiPolygon",
                       (long long)fid, base < 8 ? names[base] : "curve or surface type");
    }
    if (rc != TRS_OK)
        s->nrings = rings0; /* forget this parcel's partial rings */
    return rc;
}

/* ---- derived stages, textures, destruction ------------------------------------ */

void scene_drop_derived(trs_scene *s, int stage)
{
    int m;
    if (stage <= 3) {
        render_cache_destroy(s->rcache);
        s->rcache = NULL;
    }
    /* a scene made from a mesh has its TIN and uv as inputs: never dropped */
    if (s->from_mesh && stage <= 2)
        stage = 3;
    if (stage <= 2)
        for (m = 0; m < 2; m++) {
            flat_result_destroy(s->uv[m]);
            s->uv[m] = NULL;
        }
    if (stage <= 1) {
        tin_mesh_destroy(s->tin);
        s->tin = NULL;
        trs_mfree(s->tri_fid);
        s->tri_fid = NULL;
        trs_mfree(s->tri_veg);
        s->tri_veg = NULL;
        bvh_destroy(s->bvh_stored);
        s->bvh_stored = NULL;
    }
    if (stage <= 0) {
        trs_mfree(s->parcel_tex);
        trs_mfree(s->parcel_veg);
        s->parcel_tex = NULL;
        s->parcel_veg = NULL;
        s->selected = 0;
    }
}

void scene_drop_selection(trs_scene *s)
{
    render_cache_destroy(s->rcache);
    s->rcache = NULL;
    trs_mfree(s->parcel_tex);
    trs_mfree(s->parcel_veg);
    s->parcel_tex = NULL;
    s->parcel_veg = NULL;
    s->selected = 0;
}

int scene_texture_alpha(trs_ctx *ctx, trs_scene *s, size_t row, const char *path)
{
    tex_alpha_stats st;
    trs_image *img = &s->tex_img[row];
    if (tex_composite_over_ground(img, &st) != TRS_OK) {
        trs_image_clear(img);
        return trs_err(ctx, TRS_ERR_NOMEM, "out of memory making texture '%s' opaque",
                       path ? path : s->tex_veg[row]);
    }
    scene_texture_alpha_warn(ctx, s, row, path, &st);
    return TRS_OK;
}

void scene_texture_alpha_warn(trs_ctx *ctx, const trs_scene *s, size_t row, const char *path,
                              const tex_alpha_stats *stp)
{
    tex_alpha_stats st = *stp;
    if ((st.clear || st.partial) && st.texels) {
        double pc = 100.0 * (double)st.clear / (double)st.texels;
        double pp = 100.0 * (double)st.partial / (double)st.texels;
        if (path)
            trs_warn(ctx,
                     "texture '%s' has transparent pixels (%.1f %% fully, %.1f %% partly): the "
                     "neutral ground texture shows through them",
                     path, pc, pp);
        else
            trs_warn(ctx,
                     "texture row %zu ('%s', an image given in memory) has transparent pixels "
                     "(%.1f %% fully, %.1f %% partly): the neutral ground texture shows through "
                     "them",
                     row + 1, s->tex_veg[row], pc, pp);
    }
}

int scene_load_textures(trs_ctx *ctx, trs_scene *s, const uint8_t *rows_needed)
{
    size_t i, bad = 0;
    char msg[TRS_ERRMSG_MAX];
    size_t len = 0;
    int nomem = 0;
    msg[0] = 0;
    for (i = 0; i < s->ntex; i++) {
        int rc;
        if (s->tex_img[i].rgba || (rows_needed && !rows_needed[i]))
            continue;
        rc = io_image_read(ctx, s->tex_path[i], &s->tex_img[i]);
        if (rc == TRS_OK)
            rc = scene_texture_alpha(ctx, s, i, s->tex_path[i]);
        if (rc == TRS_OK)
            continue;
        if (rc == TRS_ERR_NOMEM)
            nomem = 1;
        bad++;
        if (len < sizeof msg - 8) {
            int w = snprintf(msg + len, sizeof msg - len, "\n  row %zu (%s): %s", i + 1, s->tex_veg[i], trs_ctx_errmsg(ctx));
            if (w > 0)
                len += (size_t)w < sizeof msg - len ? (size_t)w : sizeof msg - len - 1;
        }
    }
    if (!bad)
        return TRS_OK;
    if (nomem)
        return trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading texture images");
    return trs_err(ctx, TRS_ERR_IO, "%zu texture image%s of the texture table cannot be read:%s", bad,
                   bad == 1 ? "" : "s", msg);
}

static void free_strv(char **v, size_t n)
{
    size_t i;
    if (!v)
        return;
    for (i = 0; i < n; i++)
        trs_mfree(v[i]);
    trs_mfree(v);
}

void scene_free_textures(trs_scene *s)
{
    size_t i;
    for (i = 0; s->tex_img && i < s->ntex; i++)
        trs_image_clear(&s->tex_img[i]);
    trs_mfree(s->tex_img);
    trs_mfree(s->tex_id);
    free_strv(s->tex_veg, s->ntex);
    free_strv(s->tex_path, s->ntex);
    s->tex_img = NULL;
    s->tex_id = NULL;
    s->tex_veg = s->tex_path = NULL;
    s->ntex = 0;
}

TRS_API void trs_scene_destroy(trs_scene *s)
{
    if (!s)
        return;
    s->from_mesh = 0; /* so that the mesh's TIN and uv are freed too */
    scene_drop_derived(s, 0);
    scene_free_textures(s);
    trs_mfree(s->opt_working_crs);
    trs_mfree(s->opt_assume_crs);
    trs_mfree(s->crs);
    trs_mfree(s->crs_parcels);
    trs_mfree(s->fid);
    free_strv(s->veg_names, s->nveg);
    trs_mfree(s->areas);
    trs_mfree(s->ring_off);
    trs_mfree(s->ring_xy);
    trs_mfree(s->ring_z);
    trs_mfree(s->ring_parcel);
    trs_mfree(s->ring_part);
    trs_mfree(s->ring_hole);
    trs_mfree(s->pts);
    trs_mfree(s->tin_in);
    scene_dem_destroy(s->dem);
    trs_mfree(s->unused_type);
    trs_mfree(s);
}

/* ---- the scene as the renderer's input ------------------------------------ */

/* The plain arrays the renderer reads; @p pimg gets
 * the parcels' textures (s->tin->nparcels entries, NULL: none; the caller
 * frees it).  TRS_ERR_NOMEM. */
static int render_input(trs_ctx *ctx, const trs_scene *s, rc_input *in, const trs_image ***pimg)
{
    const tin_mesh *m = s->tin;
    const trs_image **img = NULL;
    size_t i;
    memset(in, 0, sizeof *in);
    memcpy(in->origin, s->origin, sizeof in->origin);
    in->nv = m->nv;
    in->nt = m->nt;
    in->xyz = m->xyz;
    in->tri = m->tri;
    in->tri_parcel = m->tri_parcel;
    in->nparcels = m->nparcels;
    in->parcel_tri_start = m->parcel_tri_start;
    for (i = 0; i < 2; i++) {
        in->uv[i] = s->uv[i] ? s->uv[i]->uv : NULL;
        in->tri_component[i] = s->uv[i] ? s->uv[i]->tri_component : NULL;
    }
    in->tri_fid = s->tri_fid;
    in->parcel_fid = s->fid;
    in->nparcel_fid = s->nparcels;
    in->from_mesh = s->from_mesh;
    *pimg = NULL;
    if (m->nparcels) {
        /* mixed-crop strips: the texture rows follow the parcels' images,
         * and the field -> row table after them (one block, one free) */
        int strips = s->tri_veg && s->selected && s->ntex && s->nveg;
        size_t nimg = m->nparcels + (strips ? s->ntex : 0);
        img = trs_calloc(nimg + (strips ? s->nveg : 0), sizeof *img);
        if (!img)
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
        if (strips) {
            int32_t *vr = (int32_t *)(void *)(img + nimg);
            for (i = 0; i < s->ntex; i++)
                img[m->nparcels + i] = &s->tex_img[i];
            for (i = 0; i < s->nveg; i++)
                vr[i] = select_find_row(s->ntex, s->tex_veg, s->veg_names[i]);
            in->nimg = nimg;
            in->tri_veg = s->tri_veg;
            in->veg_row = vr;
        }
        for (i = 0; i < m->nparcels; i++) {
            if (s->selected && s->parcel_tex && i < s->nparcels && s->parcel_tex[i] >= 0 &&
                (size_t)s->parcel_tex[i] < s->ntex)
                img[i] = &s->tex_img[s->parcel_tex[i]];
            else if (s->from_mesh && s->ntex)
                img[i] = &s->tex_img[0];
        }
    }
    in->parcel_img = img;
    *pimg = img;
    return TRS_OK;
}

int scene_texture_rows_needed(const trs_scene *s, uint8_t *need)
{
    size_t i;
    int any = 0;
    if (s->selected && s->parcel_tex) {
        for (i = 0; i < s->nparcels; i++)
            if (s->parcel_tex[i] >= 0 && (size_t)s->parcel_tex[i] < s->ntex) {
                need[s->parcel_tex[i]] = 1;
                any = 1;
            }
        for (i = 0; s->tri_veg && i < s->nveg; i++) { /* mixed-crop strips: every type's row */
            int32_t row = select_find_row(s->ntex, s->tex_veg, s->veg_names[i]);
            if (row >= 0)
                need[row] = 1, any = 1;
        }
    } else if (s->from_mesh && s->ntex) {
        need[0] = 1;
        any = 1;
    }
    return any;
}

/* Texture rows the render uses: from a selection, or row 0 of a mesh
 * scene; read and mipmapped. */
static int render_textures(trs_ctx *ctx, trs_scene *s, int method)
{
    uint8_t *need;
    size_t i;
    int rc_code = TRS_OK, any = 0;
    if (!s->ntex || !s->uv[method])
        return TRS_OK;
    need = trs_calloc(s->ntex, 1);
    if (!need)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory");
    any = scene_texture_rows_needed(s, need);
    if (any)
        rc_code = scene_load_textures(ctx, s, need);
    for (i = 0; rc_code == TRS_OK && i < s->ntex; i++)
        if (need[i] && s->tex_img[i].rgba && tex_build_mips(&s->tex_img[i]) != TRS_OK)
            rc_code = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_render: out of memory (mipmaps)");
    trs_mfree(need);
    return rc_code;
}

int scene_render_bvh(trs_ctx *ctx, const trs_scene *s, double exaggeration, const bvh **out, bvh **owned)
{
    rc_input in;
    const trs_image **pimg;
    struct render_cache *rc = NULL;
    double ms;
    int r;
    *out = NULL;
    *owned = NULL;
    if (s->rcache && s->rcache->exag == exaggeration && s->rcache->bvh) {
        *out = s->rcache->bvh;
        return TRS_OK;
    }
    if ((r = render_input(ctx, s, &in, &pimg)) != TRS_OK)
        return r;
    r = rc_prepare(ctx, &in, exaggeration, &rc, &ms);
    trs_mfree(pimg);
    if (r != TRS_OK)
        return r;
    *out = *owned = rc->bvh;
    rc->bvh = NULL;
    render_cache_destroy(rc);
    return TRS_OK;
}

int scene_render_cache(trs_ctx *ctx, trs_scene *s, double exaggeration, double *build_ms)
{
    rc_input in;
    const trs_image **pimg;
    int r;
    *build_ms = 0;
    if ((r = render_input(ctx, s, &in, &pimg)) != TRS_OK)
        return r;
    in.prebuilt = &s->bvh_stored;
    in.prebuilt_exag = s->bvh_stored_exag;
    r = rc_prepare(ctx, &in, exaggeration, &s->rcache, build_ms);
    trs_mfree(pimg);
    return r;
}

int scene_render_prepare(trs_ctx *ctx, trs_scene *s, double exaggeration, const trs_render_opts *o,
                         double *build_ms)
{
    rc_input in;
    const trs_image **pimg;
    int method = o->method == TRS_MAP_PROJECTION ? TRS_MAP_PROJECTION : TRS_MAP_FLATTEN, r;
    *build_ms = 0;
    if (o->shade != TRS_SHADE_STRETCH && (r = render_textures(ctx, s, method)) != TRS_OK)
        return r;
    if ((r = render_input(ctx, s, &in, &pimg)) != TRS_OK)
        return r;
    in.prebuilt = &s->bvh_stored;
    in.prebuilt_exag = s->bvh_stored_exag;
    r = rc_prepare(ctx, &in, exaggeration, &s->rcache, build_ms);
    if (r == TRS_OK)
        r = rc_prepare_extras(ctx, s->rcache, &in, o);
    trs_mfree(pimg);
    return r;
}

int scene_render(trs_ctx *ctx, const trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                 const trs_render_buffers *bufs, trs_render_stats *stats, trs_progress *prog)
{
    rc_input in;
    const trs_image **pimg;
    int r;
    if (!s->rcache)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: the scene is not prepared for rendering");
    if ((r = render_input(ctx, s, &in, &pimg)) != TRS_OK)
        return r;
    r = rc_render(ctx, s->rcache, &in, cam, o, bufs, stats, prog);
    trs_mfree(pimg);
    return r;
}

int scene_render_ready(trs_ctx *ctx, const trs_scene *s, const trs_render_opts *o)
{
    static const char *const what = "trs_scene_render_prepared: the scene is not prepared for these options";
    const struct render_cache *rc = s->rcache;
    int method = o->method == TRS_MAP_PROJECTION ? TRS_MAP_PROJECTION : TRS_MAP_FLATTEN;
    size_t i;
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: build the TIN first (trs_scene_build_tin)", what);
    if (!rc)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: call trs_scene_prepare_render or trs_scene_render first", what);
    if (rc->exag != o->exaggeration)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: prepared for exaggeration %g, asked for %g", what, rc->exag,
                       o->exaggeration);
    if (!rc->srec[method] || !rc->ground.rgba)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: the %s mapping is not prepared", what,
                       method == TRS_MAP_PROJECTION ? "projection" : "flattening");
    if (o->outlines && !rc->edge_mask)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: outlines are not prepared", what);
    if (o->shade == TRS_SHADE_STRETCH && !rc->stretch[method])
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: stretch shading is not prepared", what);
    if (o->shade != TRS_SHADE_STRETCH && s->uv[method]) {
        if (s->from_mesh && !s->ntex && !rc->checker.rgba)
            return trs_err(ctx, TRS_ERR_MISUSE, "%s: the checker texture is not prepared", what);
        for (i = 0; i < s->ntex; i++) {
            int need = s->selected && s->parcel_tex ? 0 : s->from_mesh && i == 0;
            size_t p;
            for (p = 0; !need && s->selected && s->parcel_tex && p < s->nparcels; p++)
                need = s->parcel_tex[p] == (int32_t)i;
            if (need && (!s->tex_img[i].rgba || !s->tex_img[i].mips))
                return trs_err(ctx, TRS_ERR_MISUSE, "%s: texture row %zu ('%s') is not loaded", what, i + 1,
                               s->tex_veg && s->tex_veg[i] ? s->tex_veg[i] : "");
        }
    }
    return TRS_OK;
}
