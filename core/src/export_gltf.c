/* export_gltf.c - the scene as glTF 2.0 (Khronos, glTF 2.0 specification,
 * 2021): GLB (one file, images embedded) or .gltf + .bin + images beside
 * it.  Layout and axes: see trs_scene_export in terrascene.h.  Binary data
 * are written little-endian (glTF's byte order; the library is built for
 * little-endian x86-64 / arm64 only).  GPL-2.0-or-later. */
#include "export.h"
#include "io_out.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define GLB_MAGIC 0x46546C67u
#define GLB_CHUNK_JSON 0x4E4F534Au
#define GLB_CHUNK_BIN 0x004E4942u
#define GL_FLOAT 5126
#define GL_USHORT 5123
#define GL_UINT 5125
#define GL_ARRAY_BUFFER 34962
#define GL_ELEMENT_ARRAY_BUFFER 34963
#define GL_LINEAR 9729
#define GL_LINEAR_MIPMAP_LINEAR 9987
#define GL_REPEAT 10497

/* Per surface: its local vertices (first corner that uses each) and the
 * byte offsets of its arrays in the binary buffer. */
typedef struct gl_prim {
    size_t nl;             /* local vertices */
    size_t l0;             /* offset into lsrc */
    float pmin[3], pmax[3];
    size_t off_pos, off_nrm, off_uv[2], off_idx, idx_bytes;
    int wide;              /* uint32 indices */
} gl_prim;

typedef struct gl_image {
    int row;               /* texture row, -1 ground */
    unsigned char *data;
    size_t n;
    const char *mime, *ext;
    size_t off;            /* GLB: offset in the binary buffer */
    char *file;            /* glTF: file name beside the .gltf */
} gl_image;

typedef struct gl_state {
    const exp_scene *e;
    float *nrm;            /* 3 per TIN vertex, glTF frame, unit */
    int32_t *lsrc;         /* corner index (3 t + k) of each local vertex */
    int32_t *lidx;         /* local index per corner, in surface order */
    gl_prim *prim;
    size_t binlen;         /* geometry bytes (images follow in GLB) */
    gl_image img[1024];
    size_t nimg;
    int tex_image[1024];   /* texture row -> image index (-1 none) */
    int ground_image;
} gl_state;

static size_t pad4(size_t n)
{
    return (n + 3) & ~(size_t)3;
}

static int vertex_normals(const exp_scene *e, float *nrm)
{
    double *acc = trs_calloc(3 * e->nv + 1, sizeof *acc);
    size_t t, v;
    if (!acc)
        return -1;
    for (t = 0; t < e->nt; t++) {
        double p[3][3], a[3], b[3], c[3];
        int k;
        for (k = 0; k < 3; k++)
            exp_gltf_pos(e, e->tris[3 * t + (size_t)k], p[k]);
        for (k = 0; k < 3; k++) {
            a[k] = p[1][k] - p[0][k];
            b[k] = p[2][k] - p[0][k];
        }
        c[0] = a[1] * b[2] - a[2] * b[1];
        c[1] = a[2] * b[0] - a[0] * b[2];
        c[2] = a[0] * b[1] - a[1] * b[0];
        for (k = 0; k < 3; k++) {
            double *q = acc + 3 * (size_t)e->tris[3 * t + (size_t)k];
            q[0] += c[0];
            q[1] += c[1];
            q[2] += c[2];
        }
    }
    for (v = 0; v < e->nv; v++) {
        double *q = acc + 3 * v, l = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        if (!(l > 0) || !isfinite(l)) {
            nrm[3 * v] = 0.0f;
            nrm[3 * v + 1] = 1.0f;
            nrm[3 * v + 2] = 0.0f;
        } else {
            nrm[3 * v] = (float)(q[0] / l);
            nrm[3 * v + 1] = (float)(q[1] / l);
            nrm[3 * v + 2] = (float)(q[2] / l);
        }
    }
    trs_mfree(acc);
    return 0;
}

/* Local vertices of every surface, min/max, and the binary layout. */
static int layout(gl_state *g)
{
    const exp_scene *e = g->e;
    int32_t *mark = trs_mallocarray(e->nv + 1, sizeof *mark);
    size_t s, i, nl_total = 0, off = 0;
    if (!mark)
        return -1;
    for (i = 0; i < e->nv; i++)
        mark[i] = -1;
    for (s = 0; s < e->nsurf; s++) {
        const exp_surface *sf = &e->surf[s];
        gl_prim *pr = &g->prim[s];
        int k, j;
        pr->l0 = nl_total;
        pr->nl = 0;
        for (k = 0; k < 3; k++) {
            pr->pmin[k] = INFINITY;
            pr->pmax[k] = -INFINITY;
        }
        for (i = sf->t0; i < sf->t1; i++) {
            size_t t = (size_t)e->order[i];
            for (k = 0; k < 3; k++) {
                int32_t v = e->tris[3 * t + (size_t)k];
                if (mark[v] < 0) {
                    double p[3];
                    mark[v] = (int32_t)pr->nl;
                    g->lsrc[nl_total + pr->nl] = (int32_t)(3 * t + (size_t)k);
                    pr->nl++;
                    exp_gltf_pos(e, v, p);
                    for (j = 0; j < 3; j++) {
                        float f = (float)p[j];
                        if (f < pr->pmin[j])
                            pr->pmin[j] = f;
                        if (f > pr->pmax[j])
                            pr->pmax[j] = f;
                    }
                }
                g->lidx[3 * i + (size_t)k] = mark[v];
            }
        }
        for (i = sf->t0; i < sf->t1; i++) /* reset the marks of this surface */
            for (k = 0; k < 3; k++)
                mark[e->tris[3 * (size_t)e->order[i] + (size_t)k]] = -1;
        nl_total += pr->nl;
        pr->wide = pr->nl > 65535;
        pr->off_pos = off;
        off += 12 * pr->nl;
        pr->off_nrm = off;
        off += 12 * pr->nl;
        for (j = 0; j < e->nmaps; j++) {
            pr->off_uv[j] = off;
            off += 8 * pr->nl;
        }
        pr->off_idx = off;
        pr->idx_bytes = (sf->t1 - sf->t0) * 3 * (pr->wide ? 4 : 2);
        off += pad4(pr->idx_bytes);
    }
    g->binlen = off;
    trs_mfree(mark);
    return 0;
}

/* uv of local vertex l of primitive s for map j, glTF convention (v down). */
static void local_uv(const gl_state *g, size_t s, size_t l, int j, float out[2])
{
    const exp_scene *e = g->e;
    int32_t c = g->lsrc[g->prim[s].l0 + l];
    if (e->surf[s].parcel < 0) {
        const double *p = e->xyz + 3 * (size_t)e->tris[c];
        out[0] = (float)(p[0] / EXP_GROUND_REPEAT);
        out[1] = (float)(1.0 - p[1] / EXP_GROUND_REPEAT);
        return;
    }
    out[0] = (float)e->uv[j][2 * (size_t)c];
    out[1] = (float)(1.0 - e->uv[j][2 * (size_t)c + 1]);
}

/* Stream the geometry of every primitive to @p f (or append to @p mem). */
static int write_geometry(trs_ctx *ctx, gl_state *g, FILE *f)
{
    const exp_scene *e = g->e;
    size_t s, maxl = 0, maxi = 0;
    unsigned char *scratch;
    int rc = TRS_OK;
    for (s = 0; s < e->nsurf; s++) {
        if (g->prim[s].nl > maxl)
            maxl = g->prim[s].nl;
        if (pad4(g->prim[s].idx_bytes) > maxi)
            maxi = pad4(g->prim[s].idx_bytes);
    }
    scratch = trs_malloc(TRS_MAX(12 * maxl, maxi) + 16);
    if (!scratch)
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    for (s = 0; s < e->nsurf && rc == TRS_OK; s++) {
        const gl_prim *pr = &g->prim[s];
        const exp_surface *sf = &e->surf[s];
        float *fl = (float *)(void *)scratch;
        size_t l, i, n;
        int j;
        for (l = 0; l < pr->nl; l++) {
            double p[3];
            exp_gltf_pos(e, e->tris[g->lsrc[pr->l0 + l]], p);
            fl[3 * l] = (float)p[0];
            fl[3 * l + 1] = (float)p[1];
            fl[3 * l + 2] = (float)p[2];
        }
        if (fwrite(scratch, 12, pr->nl, f) != pr->nl)
            goto io;
        for (l = 0; l < pr->nl; l++)
            memcpy(fl + 3 * l, g->nrm + 3 * (size_t)e->tris[g->lsrc[pr->l0 + l]], 12);
        if (fwrite(scratch, 12, pr->nl, f) != pr->nl)
            goto io;
        for (j = 0; j < e->nmaps; j++) {
            for (l = 0; l < pr->nl; l++)
                local_uv(g, s, l, j, fl + 2 * l);
            if (fwrite(scratch, 8, pr->nl, f) != pr->nl)
                goto io;
        }
        n = 3 * (sf->t1 - sf->t0);
        memset(scratch, 0, pad4(pr->idx_bytes));
        if (pr->wide) {
            uint32_t *u = (uint32_t *)(void *)scratch;
            for (i = 0; i < n; i++)
                u[i] = (uint32_t)g->lidx[3 * sf->t0 + i];
        } else {
            uint16_t *u = (uint16_t *)(void *)scratch;
            for (i = 0; i < n; i++)
                u[i] = (uint16_t)g->lidx[3 * sf->t0 + i];
        }
        if (fwrite(scratch, 1, pad4(pr->idx_bytes), f) != pad4(pr->idx_bytes))
            goto io;
        rc = trs_progress_report(ctx, e->prog, 0.1 + 0.85 * (double)(s + 1) / (double)e->nsurf, "export");
    }
    trs_mfree(scratch);
    return rc;
io:
    trs_mfree(scratch);
    return trs_err(ctx, TRS_ERR_IO, "export: writing the glTF geometry failed: %s", strerror(errno));
}

/* URI-escape a file name (RFC 3986 unreserved kept). */
static void uri_add(exp_buf *b, const char *s)
{
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
            c == '.' || c == '~')
            exp_buf_add(b, s, 1);
        else
            exp_buf_printf(b, "%%%02X", c);
    }
}

static void json_extras_asset(exp_buf *b, const exp_scene *e)
{
    int j;
    exp_buf_lit(b, "\"extras\":{\"crs\":");
    exp_buf_json_str(b, e->crs);
    exp_buf_lit(b, ",\"crs_wkt\":");
    exp_buf_json_str(b, e->crs_wkt);
    exp_buf_printf(b, ",\"epsg\":%d,\"origin\":[", e->epsg);
    for (j = 0; j < 3; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_num(b, e->origin[j]);
    }
    exp_buf_lit(b, "],\"z_scale\":");
    exp_buf_json_num(b, e->z_scale);
    exp_buf_lit(b, ",\"exaggeration\":");
    exp_buf_json_num(b, e->exaggeration);
    exp_buf_lit(b, ",\"axes\":\"x east, y up, z south (glTF y-up, right-handed); working CRS: "
                   "X = origin[0] + x, Y = origin[1] - z, Z = origin[2] + y / exaggeration\"");
    exp_buf_lit(b, ",\"mappings\":[");
    for (j = 0; j < e->nmaps; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_str(b, exp_map_name(e->map[j]));
    }
    exp_buf_printf(b, "],\"textured\":%s,\"sun\":{\"azimuth\":315,\"altitude\":45,\"ambient\":0.35},",
                   e->textured ? "true" : "false");
    exp_buf_lit(b, "\"camera\":{\"position\":[");
    for (j = 0; j < 3; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_num(b, e->camera[0][j]);
    }
    exp_buf_lit(b, "],\"target\":[");
    for (j = 0; j < 3; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_num(b, e->camera[1][j]);
    }
    exp_buf_lit(b, "],\"up\":[");
    for (j = 0; j < 3; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_num(b, e->camera[2][j]);
    }
    exp_buf_lit(b, "],\"vfov\":");
    exp_buf_json_num(b, e->camera_vfov);
    exp_buf_lit(b, ",\"aspect\":");
    exp_buf_json_num(b, e->camera_aspect);
    exp_buf_lit(b, "}}");
}

static void json_extras_parcel(exp_buf *b, const exp_scene *e, int32_t p, int32_t nsurf)
{
    size_t k;
    int j;
    exp_buf_printf(b, "\"extras\":{\"fid\":%lld,\"vegetation\":", (long long)e->fid[p]);
    if (e->parcel_veg[p])
        exp_buf_json_str(b, e->parcel_veg[p]);
    else
        exp_buf_lit(b, "null");
    if (e->parcel_tex && e->parcel_tex[p] >= 0 && (size_t)e->parcel_tex[p] < e->ntex)
        exp_buf_printf(b, ",\"texture_id\":%lld", (long long)e->tex[e->parcel_tex[p]].id);
    else
        exp_buf_lit(b, ",\"texture_id\":null");
    exp_buf_lit(b, ",\"areas\":{");
    for (k = 0; k < e->nveg; k++) {
        if (k)
            exp_buf_lit(b, ",");
        exp_buf_json_str(b, e->veg_names[k]);
        exp_buf_lit(b, ":");
        exp_buf_json_num(b, e->areas[(size_t)p * e->nveg + k]);
    }
    exp_buf_lit(b, "},\"stretch\":{");
    for (j = 0; j < e->nmaps; j++) {
        if (j)
            exp_buf_lit(b, ",");
        exp_buf_json_str(b, exp_map_name(e->map[j]));
        exp_buf_lit(b, ":{\"l2\":");
        exp_buf_json_num(b, e->stretch[p][j][0]);
        exp_buf_lit(b, ",\"linf\":");
        exp_buf_json_num(b, e->stretch[p][j][1]);
        exp_buf_lit(b, "}");
    }
    exp_buf_printf(b, "},\"surfaces\":%d}", nsurf);
}

static int material_of(const gl_state *g, const exp_surface *sf)
{
    const exp_scene *e = g->e;
    int32_t parcel = sf->parcel;
    /* materials: one per image (in image order), then "parcel" (grey) */
    if (parcel < 0)
        return g->ground_image;
    if (sf->tex_row >= 0 && (size_t)sf->tex_row < e->ntex && g->tex_image[sf->tex_row] >= 0)
        return g->tex_image[sf->tex_row]; /* a mixed-crop strip: its crop's */
    if (e->parcel_tex && e->parcel_tex[parcel] >= 0 && g->tex_image[e->parcel_tex[parcel]] >= 0)
        return g->tex_image[e->parcel_tex[parcel]];
    return (int)g->nimg;
}

static int build_json(gl_state *g, exp_buf *b, int binary, const char *bin_name)
{
    const exp_scene *e = g->e;
    size_t s, acc = 0, nview = 0, nodes = 0, i;
    int j, need_grey = 0;
    exp_buf_printf(b, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"terrascene %s\",", trs_version());
    json_extras_asset(b, e);
    exp_buf_lit(b, "},\"scene\":0,\"scenes\":[{\"name\":\"terrascene\",\"nodes\":[");
    for (s = 0; s < e->nsurf; s++)
        if (s == 0 || e->surf[s].parcel != e->surf[s - 1].parcel) {
            exp_buf_printf(b, "%s%zu", nodes ? "," : "", nodes);
            nodes++;
        }
    exp_buf_lit(b, "]}],\"nodes\":[");
    nodes = 0;
    for (s = 0; s < e->nsurf; s++) {
        int32_t p = e->surf[s].parcel;
        if (s && p == e->surf[s - 1].parcel)
            continue;
        if (nodes)
            exp_buf_lit(b, ",");
        if (p >= 0) {
            exp_buf_printf(b, "{\"name\":\"parcel_%lld\",\"mesh\":%zu,", (long long)e->fid[p], nodes);
            json_extras_parcel(b, e, p, e->surf[s].ncomp);
        } else {
            exp_buf_printf(b, "{\"name\":\"outside\",\"mesh\":%zu,\"extras\":{\"outside\":true}", nodes);
        }
        exp_buf_lit(b, "}");
        nodes++;
    }
    exp_buf_lit(b, "],\"meshes\":[");
    for (s = 0; s < e->nsurf; s++) {
        int32_t p = e->surf[s].parcel;
        int first = s == 0 || p != e->surf[s - 1].parcel;
        int last = s + 1 == e->nsurf || e->surf[s + 1].parcel != p;
        int mat = material_of(g, &e->surf[s]);
        if (first) {
            if (s)
                exp_buf_lit(b, ",");
            if (p >= 0)
                exp_buf_printf(b, "{\"name\":\"parcel_%lld\",\"primitives\":[", (long long)e->fid[p]);
            else
                exp_buf_lit(b, "{\"name\":\"outside\",\"primitives\":[");
        } else {
            exp_buf_lit(b, ",");
        }
        if (mat == (int)g->nimg)
            need_grey = 1;
        exp_buf_printf(b, "{\"attributes\":{\"POSITION\":%zu,\"NORMAL\":%zu,\"TEXCOORD_0\":%zu", acc, acc + 1,
                       acc + 2);
        if (e->nmaps > 1)
            exp_buf_printf(b, ",\"TEXCOORD_1\":%zu", acc + 3);
        exp_buf_printf(b, "},\"indices\":%zu,\"material\":%d,\"mode\":4", acc + 2 + (size_t)e->nmaps, mat);
        if (e->surf[s].tex_row >= 0) { /* a mixed-crop strip: its crop */
            const exp_texture *tx = &e->tex[e->surf[s].tex_row];
            exp_buf_lit(b, ",\"extras\":{\"strip_vegetation\":");
            exp_buf_json_str(b, tx->vegetation);
            exp_buf_printf(b, ",\"texture_id\":%lld}", (long long)tx->id);
        }
        exp_buf_lit(b, "}");
        acc += 3 + (size_t)e->nmaps;
        if (last)
            exp_buf_lit(b, "]}");
    }
    exp_buf_lit(b, "],\"materials\":[");
    for (i = 0; i < g->nimg; i++) {
        const char *name = g->img[i].row >= 0 ? e->tex[g->img[i].row].material : "ground";
        exp_buf_lit(b, ",{\"name\":" + (i ? 0 : 1));
        exp_buf_json_str(b, name);
        exp_buf_printf(b, ",\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":%zu,\"texCoord\":0},"
                          "\"metallicFactor\":0,\"roughnessFactor\":1}}",
                       i);
    }
    if (need_grey || !g->nimg)
        exp_buf_printf(b, "%s{\"name\":\"parcel\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[0.7,0.7,0.7,1],"
                          "\"metallicFactor\":0,\"roughnessFactor\":1}}",
                       g->nimg ? "," : "");
    exp_buf_lit(b, "]");
    if (g->nimg) {
        exp_buf_lit(b, ",\"samplers\":[{\"magFilter\":9729,\"minFilter\":9987,\"wrapS\":10497,\"wrapT\":10497}]");
        exp_buf_lit(b, ",\"textures\":[");
        for (i = 0; i < g->nimg; i++)
            exp_buf_printf(b, "%s{\"sampler\":0,\"source\":%zu}", i ? "," : "", i);
        exp_buf_lit(b, "],\"images\":[");
        for (i = 0; i < g->nimg; i++) {
            const char *name = g->img[i].row >= 0 ? e->tex[g->img[i].row].material : "ground";
            exp_buf_lit(b, ",{\"name\":" + (i ? 0 : 1));
            exp_buf_json_str(b, name);
            if (binary) {
                exp_buf_printf(b, ",\"bufferView\":%zu,\"mimeType\":\"%s\"}", (3 + (size_t)e->nmaps) * e->nsurf + i, g->img[i].mime);
            } else {
                exp_buf_lit(b, ",\"uri\":\"");
                uri_add(b, g->img[i].file);
                exp_buf_lit(b, "\"}");
            }
        }
        exp_buf_lit(b, "]");
    }
    /* accessors, in primitive order: POSITION, NORMAL, TEXCOORD_0 (, _1), indices */
    exp_buf_lit(b, ",\"accessors\":[");
    for (s = 0; s < e->nsurf; s++) {
        const gl_prim *pr = &g->prim[s];
        size_t base = s * (3 + (size_t)e->nmaps);
        exp_buf_printf(b, "%s{\"bufferView\":%zu,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC3\",\"min\":[",
                       s ? "," : "", base, pr->nl);
        for (j = 0; j < 3; j++)
            exp_buf_printf(b, "%s%.9g", j ? "," : "", (double)pr->pmin[j]);
        exp_buf_lit(b, "],\"max\":[");
        for (j = 0; j < 3; j++)
            exp_buf_printf(b, "%s%.9g", j ? "," : "", (double)pr->pmax[j]);
        exp_buf_printf(b, "]},{\"bufferView\":%zu,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC3\"}", base + 1,
                       pr->nl);
        for (j = 0; j < e->nmaps; j++)
            exp_buf_printf(b, ",{\"bufferView\":%zu,\"componentType\":5126,\"count\":%zu,\"type\":\"VEC2\"}",
                           base + 2 + (size_t)j, pr->nl);
        exp_buf_printf(b, ",{\"bufferView\":%zu,\"componentType\":%d,\"count\":%zu,\"type\":\"SCALAR\"}",
                       base + 2 + (size_t)e->nmaps, pr->wide ? GL_UINT : GL_USHORT,
                       3 * (e->surf[s].t1 - e->surf[s].t0));
    }
    exp_buf_lit(b, "],\"bufferViews\":[");
    for (s = 0; s < e->nsurf; s++) {
        const gl_prim *pr = &g->prim[s];
        exp_buf_printf(b, "%s{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu,\"target\":%d}", s ? "," : "",
                       pr->off_pos, 12 * pr->nl, GL_ARRAY_BUFFER);
        exp_buf_printf(b, ",{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu,\"target\":%d}", pr->off_nrm,
                       12 * pr->nl, GL_ARRAY_BUFFER);
        for (j = 0; j < e->nmaps; j++)
            exp_buf_printf(b, ",{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu,\"target\":%d}", pr->off_uv[j],
                           8 * pr->nl, GL_ARRAY_BUFFER);
        exp_buf_printf(b, ",{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu,\"target\":%d}", pr->off_idx,
                       pr->idx_bytes, GL_ELEMENT_ARRAY_BUFFER);
        nview += 3 + (size_t)e->nmaps;
    }
    if (binary)
        for (i = 0; i < g->nimg; i++)
            exp_buf_printf(b, ",{\"buffer\":0,\"byteOffset\":%zu,\"byteLength\":%zu}", g->img[i].off, g->img[i].n);
    (void)nview;
    if (binary) {
        size_t total = g->binlen;
        for (i = 0; i < g->nimg; i++)
            total = g->img[i].off + pad4(g->img[i].n);
        exp_buf_printf(b, "],\"buffers\":[{\"byteLength\":%zu}]}", total);
    } else {
        exp_buf_printf(b, "],\"buffers\":[{\"byteLength\":%zu,\"uri\":\"", g->binlen);
        uri_add(b, bin_name);
        exp_buf_lit(b, "\"}]}");
    }
    return b->failed ? -1 : 0;
}

static const char *base_name(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

/* dir (with trailing '/', or "" for the current folder) and stem of path */
static int split_path(const char *path, char **dir, char **stem)
{
    const char *bn = base_name(path), *dot = strrchr(bn, '.');
    size_t dl = (size_t)(bn - path), sl = dot && dot > bn ? (size_t)(dot - bn) : strlen(bn);
    *dir = trs_malloc(dl + 2);
    *stem = trs_malloc(sl + 1);
    if (!*dir || !*stem)
        return -1;
    memcpy(*dir, path, dl);
    (*dir)[dl] = 0;
    memcpy(*stem, bn, sl);
    (*stem)[sl] = 0;
    return 0;
}

static void gl_free(gl_state *g)
{
    size_t i;
    trs_mfree(g->nrm);
    trs_mfree(g->lsrc);
    trs_mfree(g->lidx);
    trs_mfree(g->prim);
    for (i = 0; i < g->nimg; i++) {
        trs_mfree(g->img[i].data);
        trs_mfree(g->img[i].file);
    }
}

static int load_images(trs_ctx *ctx, gl_state *g, const char *dir, const char *stem, int binary)
{
    const exp_scene *e = g->e;
    size_t r, i, off = g->binlen, n;
    int outside = 0, rc;
    const char *scratch = dir[0] ? dir : ".";
    char *sdir = NULL;
    for (i = 0; i < e->nsurf; i++)
        if (e->surf[i].parcel < 0)
            outside = 1;
    for (r = 0; r < 1024; r++)
        g->tex_image[r] = -1;
    g->ground_image = -1;
    if (e->ntex > 1000)
        return trs_err(ctx, TRS_ERR_INPUT, "export: %zu texture rows: at most 1000 are exported", e->ntex);
    n = strlen(scratch);
    sdir = trs_malloc(n + 1);
    if (!sdir)
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    memcpy(sdir, scratch, n + 1);
    if (n > 1 && sdir[n - 1] == '/')
        sdir[n - 1] = 0;
    for (r = 0; r <= e->ntex; r++) {
        int row = r < e->ntex ? (int)r : -1;
        gl_image *im;
        if (row >= 0 && !(e->textured && e->tex[row].used))
            continue;
        if (row < 0 && !outside)
            continue;
        im = &g->img[g->nimg];
        im->row = row;
        rc = exp_image_bytes(ctx, e, row, sdir, &im->data, &im->n, &im->mime, &im->ext);
        if (rc) {
            trs_mfree(sdir);
            return rc;
        }
        if (row >= 0)
            g->tex_image[row] = (int)g->nimg;
        else
            g->ground_image = (int)g->nimg;
        im->off = off;
        off += pad4(im->n);
        if (!binary) {
            const char *mat = row >= 0 ? e->tex[row].material : "ground";
            size_t len = strlen(stem) + strlen(mat) + 8;
            im->file = trs_malloc(len);
            if (!im->file) {
                trs_mfree(sdir);
                return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
            }
            snprintf(im->file, len, "%s_%s%s", stem, mat, im->ext);
        }
        g->nimg++;
    }
    trs_mfree(sdir);
    return TRS_OK;
}

int exp_write_gltf(trs_ctx *ctx, const exp_scene *e, const char *path, int binary)
{
    gl_state *g = trs_calloc(1, sizeof *g);
    exp_buf json;
    char *dir = NULL, *stem = NULL, *binname = NULL, *fpath = NULL;
    io_out out;
    exp_pending *pend = NULL;
    FILE *f = NULL;
    int rc = TRS_OK, have_out = 0;
    size_t i;
    memset(&json, 0, sizeof json);
    if (!g)
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    g->e = e;
    g->nrm = trs_mallocarray(3 * e->nv + 1, sizeof *g->nrm);
    g->lsrc = trs_mallocarray(3 * e->nt + 1, sizeof *g->lsrc);
    g->lidx = trs_mallocarray(3 * e->nt + 1, sizeof *g->lidx);
    g->prim = trs_calloc(e->nsurf + 1, sizeof *g->prim);
    if (!g->nrm || !g->lsrc || !g->lidx || !g->prim || split_path(path, &dir, &stem) || vertex_normals(e, g->nrm) ||
        layout(g)) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        goto done;
    }
    rc = trs_progress_report(ctx, e->prog, 0.05, "export");
    if (rc)
        goto done;
    rc = load_images(ctx, g, dir, stem, binary);
    if (rc)
        goto done;
    if (!binary) {
        size_t len = strlen(stem) + 8;
        binname = trs_malloc(len);
        if (!binname) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
            goto done;
        }
        snprintf(binname, len, "%s.bin", stem);
    }
    if (build_json(g, &json, binary, binname)) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        goto done;
    }
    if (!binary) {
        /* images and the .bin beside the .gltf, then the .gltf last */
        size_t len = strlen(dir) + strlen(stem) + 1200;
        fpath = trs_malloc(len);
        if (!fpath) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
            goto done;
        }
        pend = exp_pending_new();
        if (!pend) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
            goto done;
        }
        for (i = 0; i < g->nimg && rc == TRS_OK; i++) {
            snprintf(fpath, len, "%s%s", dir, g->img[i].file);
            rc = exp_write_file(ctx, pend, "glTF texture image", fpath, g->img[i].data, g->img[i].n);
        }
        if (rc)
            goto done;
        snprintf(fpath, len, "%s%s", dir, binname);
        rc = io_out_begin(ctx, "glTF buffer", fpath, NULL, 0, &out);
        if (rc)
            goto done;
        have_out = 1;
        f = fopen(out.tmp, "wb");
        if (!f) {
            rc = trs_err(ctx, TRS_ERR_IO, "export: cannot create '%s': %s", fpath, strerror(errno));
            goto done;
        }
        rc = write_geometry(ctx, g, f);
        if (rc)
            goto done;
        if (fclose(f) != 0) {
            f = NULL;
            rc = trs_err(ctx, TRS_ERR_IO, "export: writing '%s' failed: %s", fpath, strerror(errno));
            goto done;
        }
        f = NULL;
        have_out = 0;
        rc = exp_pending_add(ctx, pend, &out, (long long)g->binlen);
        if (rc == TRS_OK)
            rc = exp_write_file(ctx, pend, "glTF output", path, json.p, json.n);
        /* every file written: now all of them go in place, the .gltf last */
        if (rc == TRS_OK)
            rc = exp_pending_commit(ctx, pend);
        goto done;
    }
    /* GLB: header, JSON chunk (padded with spaces), BIN chunk (zeros) */
    {
        uint32_t hdr[3], ch[2];
        size_t jlen = pad4(json.n), blen = g->binlen, total;
        for (i = 0; i < g->nimg; i++)
            blen = g->img[i].off + pad4(g->img[i].n);
        total = 12 + 8 + jlen + 8 + blen;
        if (total > 0xFFFFFFFFu) {
            rc = trs_err(ctx, TRS_ERR_INPUT, "export: the GLB would be %zu bytes, over glTF's 4 GiB limit", total);
            goto done;
        }
        while (json.n < jlen)
            exp_buf_add(&json, " ", 1);
        if (json.failed) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
            goto done;
        }
        rc = io_out_begin(ctx, "GLB output", path, NULL, 0, &out);
        if (rc)
            goto done;
        have_out = 1;
        f = fopen(out.tmp, "wb");
        if (!f) {
            rc = trs_err(ctx, TRS_ERR_IO, "export: cannot create '%s': %s", path, strerror(errno));
            goto done;
        }
        hdr[0] = GLB_MAGIC;
        hdr[1] = 2;
        hdr[2] = (uint32_t)total;
        ch[0] = (uint32_t)jlen;
        ch[1] = GLB_CHUNK_JSON;
        if (fwrite(hdr, 4, 3, f) != 3 || fwrite(ch, 4, 2, f) != 2 || fwrite(json.p, 1, jlen, f) != jlen)
            goto io;
        ch[0] = (uint32_t)blen;
        ch[1] = GLB_CHUNK_BIN;
        if (fwrite(ch, 4, 2, f) != 2)
            goto io;
        rc = write_geometry(ctx, g, f);
        if (rc)
            goto done;
        for (i = 0; i < g->nimg; i++) {
            static const unsigned char zero[4] = {0, 0, 0, 0};
            if (fwrite(g->img[i].data, 1, g->img[i].n, f) != g->img[i].n ||
                fwrite(zero, 1, pad4(g->img[i].n) - g->img[i].n, f) != pad4(g->img[i].n) - g->img[i].n)
                goto io;
        }
        if (fflush(f) != 0 || ferror(f))
            goto io;
        if (fclose(f) != 0) {
            f = NULL;
            goto io;
        }
        f = NULL;
        have_out = 0;
        rc = io_out_commit(ctx, &out, (long long)total);
        goto done;
    }
io:
    rc = trs_err(ctx, TRS_ERR_IO, "export: writing '%s' failed: %s; the old file is kept", path, strerror(errno));
done:
    if (f)
        fclose(f);
    if (have_out)
        io_out_abort(&out);
    exp_pending_free(pend);
    exp_buf_free(&json);
    trs_mfree(dir);
    trs_mfree(stem);
    trs_mfree(binname);
    trs_mfree(fpath);
    gl_free(g);
    trs_mfree(g);
    return rc;
}
