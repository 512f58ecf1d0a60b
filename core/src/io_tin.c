/* io_tin.c - writing the TIN: GeoPackage (one Polygon Z feature per
 * triangle, fields parcel_fid and texture) and Wavefront OBJ (shared
 * vertices, one group per parcel, "outside" last).  Coordinates leave in
 * the working CRS (the scene's origin is added back).  GDAL errors are
 * captured with a temporary error handler and appended to ours.
 * GPL-2.0-or-later. */
#include "io_out.h"
#include "scene.h"
#include "select.h"
#include "tin.h"

#include "gdal_lazy.h" /* GDAL's and PROJ's headers; their functions through the table loaded on first use */
#include <sqlite3.h>

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/** Most R-tree triggers a GeoPackage table has (GDAL 3.6 makes 6-7). */
#define IO_TIN_MAX_TRIGGERS 16

typedef struct tcap {
    char err[768];
} tcap;

static void CPL_STDCALL tcap_handler(CPLErr cls, CPLErrorNum no, const char *msg)
{
    tcap *c = CPLGetErrorHandlerUserData();
    (void)no;
    if (c && msg && (cls == CE_Failure || cls == CE_Fatal))
        snprintf(c->err, sizeof c->err, "%s", msg);
}

static const char *tri_texture(const trs_scene *s, const char *const *ptex, const char *ground, size_t t,
                               int32_t parcel)
{
    if (parcel < 0)
        return ground;
    if (ptex && s->tri_veg && s->tri_veg[t] >= 0) { /* a mixed-crop strip: its type's row */
        int32_t row = select_find_row(s->ntex, s->tex_veg, s->veg_names[s->tri_veg[t]]);
        if (row >= 0)
            return s->tex_path[row];
    }
    return ptex ? ptex[parcel] : NULL;
}

/* The vegetation type of triangle t: its strip's, else its parcel's
 * selected type; NULL outside and without a selection. */
static const char *tri_vegetation(const trs_scene *s, size_t t, int32_t parcel)
{
    if (parcel < 0)
        return NULL;
    if (s->tri_veg && s->tri_veg[t] >= 0)
        return s->veg_names[s->tri_veg[t]];
    if (s->selected && s->parcel_veg && (size_t)parcel < s->nparcels)
        return s->parcel_veg[parcel] >= 0 ? s->veg_names[s->parcel_veg[parcel]] : s->unused_type;
    return NULL;
}

/* Thread-local GDAL config options set for one write and restored after
 * (no global state changes). */
typedef struct cfg_save {
    const char *key;
    char *old;
} cfg_save;

static void cfg_set(cfg_save *c, const char *key, const char *val)
{
    const char *o = CPLGetThreadLocalConfigOption(key, NULL);
    c->key = key;
    c->old = o ? CPLStrdup(o) : NULL;
    CPLSetThreadLocalConfigOption(key, val);
}

static void cfg_restore(cfg_save *c)
{
    CPLSetThreadLocalConfigOption(c->key, c->old);
    CPLFree(c->old);
    c->old = NULL;
}

/* ---- GeoPackage R-tree, bulk-loaded ------------------------------------------
 * GDAL fills a GeoPackage's R-tree (SQLite's rtree module, the
 * gpkg_rtree_index extension) one row at a time, which costs 2-3x the
 * whole OBJ output at 1M triangles.  Here the index is made by GDAL while
 * the table is still empty (CreateSpatialIndex: virtual table, triggers,
 * extension row), its triggers are set aside while the rows go in, and the
 * tree is then written directly into the rtree module's node, rowid and
 * parent tables, packed bottom-up from the triangles sorted along a Morton
 * curve (a sort-tile packing in the spirit of Leutenegger et al. 1997,
 * "STR: a simple and efficient algorithm for R-tree packing").  The node
 * layout is SQLite's (rtree.c file format: 2-byte depth on the root, 2-byte
 * cell count, cells of a 64-bit id and four 32-bit floats, big-endian; lower
 * bounds rounded down and upper bounds up to float).  Then the triggers
 * come back.  Tests check the tree with SQLite's rtreecheck(). */

/** R-tree nodes per multi-row INSERT of the bulk load (a few MB of SQL). */
#define IO_TIN_RTREE_BATCH 2048

typedef struct rt_box { /* a cell of a node */
    float b[4];      /* minx, maxx, miny, maxy */
    uint32_t id;     /* fid (leaves) or child node number */
} rt_box;

/* A leaf in the packing order: 8 bytes per triangle (the writer's one
 * array per triangle; its box is computed again from the mesh when its
 * node is written) */
typedef struct rt_leaf {
    uint32_t key;    /* Morton key of the box's centre */
    uint32_t id;     /* fid: triangle + 1 */
} rt_leaf;

static float f_down(double d)
{
    float f = (float)d;
    if ((double)f > d)
        f = nextafterf(f, -INFINITY);
    return f;
}

static float f_up(double d)
{
    float f = (float)d;
    if ((double)f < d)
        f = nextafterf(f, INFINITY);
    return f;
}

/* Sort @p n leaves by their 32-bit key: LSD radix sort, 4 passes of 8
 * bits (stable; a tenth of qsort's time at 1M boxes).  -1 on no memory. */
static int rt_sort(rt_leaf *box, size_t n)
{
    rt_leaf *tmp = trs_mallocarray(n ? n : 1, sizeof *tmp), *src = box, *dst = tmp, *sw;
    size_t cnt[256], i;
    int pass;
    if (!tmp)
        return -1;
    for (pass = 0; pass < 4; pass++) {
        int sh = 8 * pass;
        size_t sum = 0;
        memset(cnt, 0, sizeof cnt);
        for (i = 0; i < n; i++)
            cnt[(src[i].key >> sh) & 255]++;
        for (i = 0; i < 256; i++) {
            size_t c = cnt[i];
            cnt[i] = sum;
            sum += c;
        }
        for (i = 0; i < n; i++)
            dst[cnt[(src[i].key >> sh) & 255]++] = src[i];
        sw = src;
        src = dst;
        dst = sw;
    }
    /* after 4 passes the sorted boxes are back in box */
    trs_mfree(tmp);
    return 0;
}

static uint64_t spread16(uint32_t v)
{
    uint64_t x = v & 0xffffu;
    x = (x | (x << 8)) & 0x00ff00ffu;
    x = (x | (x << 4)) & 0x0f0f0f0fu;
    x = (x | (x << 2)) & 0x33333333u;
    x = (x | (x << 1)) & 0x55555555u;
    return x;
}

static void put_be64(unsigned char *p, uint64_t v)
{
    for (int k = 7; k >= 0; k--, v >>= 8)
        p[k] = (unsigned char)(v & 0xff);
}

static void put_bef(unsigned char *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    p[0] = (unsigned char)(u >> 24);
    p[1] = (unsigned char)(u >> 16);
    p[2] = (unsigned char)(u >> 8);
    p[3] = (unsigned char)u;
}

/* A growing SQL text buffer. */
typedef struct sqlbuf {
    char *s;
    size_t n, cap;
    int bad;
} sqlbuf;

static void sb_add(sqlbuf *b, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void sb_add(sqlbuf *b, const char *fmt, ...)
{
    va_list ap;
    int k;
    if (b->bad)
        return;
    for (;;) {
        size_t room = b->cap - b->n;
        va_start(ap, fmt);
        k = vsnprintf(b->s ? b->s + b->n : NULL, b->s ? room : 0, fmt, ap);
        va_end(ap);
        if (k < 0) {
            b->bad = 1;
            return;
        }
        if (b->s && (size_t)k < room) {
            b->n += (size_t)k;
            return;
        }
        {
            size_t nc = (b->cap ? 2 * b->cap : 65536) + (size_t)k;
            char *ns = trs_realloc(b->s, nc);
            if (!ns) {
                b->bad = 1;
                return;
            }
            b->s = ns;
            b->cap = nc;
        }
    }
}

static int sql_exec(GDALDatasetH ds, const char *sql)
{
    OGRLayerH rs;
    CPLErrorReset();
    rs = GDALDatasetExecuteSQL(ds, sql, NULL, NULL);
    if (rs)
        GDALDatasetReleaseResultSet(ds, rs);
    return CPLGetLastErrorType() >= CE_Failure ? -1 : 0;
}

static int sb_flush(GDALDatasetH ds, sqlbuf *b)
{
    int r = 0;
    if (b->bad)
        return -1;
    if (b->n)
        r = sql_exec(ds, b->s);
    b->n = 0;
    if (b->s)
        b->s[0] = '\0';
    return r;
}

/* Triangle @p t's box in the working CRS: minx, maxx, miny, maxy. */
static void tri_box(const trs_scene *s, size_t t, double bx[4])
{
    const tin_mesh *m = s->tin;
    bx[0] = bx[2] = INFINITY;
    bx[1] = bx[3] = -INFINITY;
    for (int k = 0; k < 3; k++) {
        const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + k];
        double x = v[0] + s->origin[0], y = v[1] + s->origin[1];
        bx[0] = fmin(bx[0], x);
        bx[1] = fmax(bx[1], x);
        bx[2] = fmin(bx[2], y);
        bx[3] = fmax(bx[3], y);
    }
}

/* ... as the R-tree stores it: rounded outwards to float */
static void tri_fbox(const trs_scene *s, size_t t, float b[4])
{
    double bx[4];
    tri_box(s, t, bx);
    b[0] = f_down(bx[0]);
    b[1] = f_up(bx[1]);
    b[2] = f_down(bx[2]);
    b[3] = f_up(bx[3]);
}

/* Append "[v0,v1,...]" of @p n integers to @p b. */
static void sb_json_ints(sqlbuf *b, const int32_t *v, size_t n)
{
    size_t i;
    sb_add(b, "[");
    for (i = 0; i < n; i++)
        sb_add(b, i ? ",%lld" : "%lld", (long long)v[i]);
    sb_add(b, "]");
}

/* Writing the nodes of rtree @p rt: with @p db (GDAL's own SQLite
 * connection) through prepared statements with bound blobs, else as SQL
 * text through GDAL (few statements: GDAL's ExecuteSQL costs per call;
 * multi-row INSERTs of IO_TIN_RTREE_BATCH nodes, the rowid and parent
 * tables from one JSON array each). */
typedef struct rt_writer {
    GDALDatasetH ds;
    sqlite3 *db;
    const char *rt;
    size_t node_size;
    unsigned char *node;          /* the node being written */
    sqlite3_stmt *st_node, *st_root;
    sqlbuf nodes;                 /* SQL text: the pending statement */
    size_t nnodes;                /* SQL text: nodes in the pending INSERT */
} rt_writer;

static int rt_writer_init(rt_writer *w, GDALDatasetH ds, sqlite3 *db, const char *rt, size_t node_size)
{
    memset(w, 0, sizeof *w);
    w->ds = ds;
    w->db = db;
    w->rt = rt;
    w->node_size = node_size;
    w->node = trs_malloc(node_size);
    if (!w->node)
        return -1;
    if (db) {
        char q[400];
        snprintf(q, sizeof q, "INSERT INTO \"%s_node\"(nodeno, data) VALUES (?, ?)", rt);
        if (sqlite3_prepare_v2(db, q, -1, &w->st_node, NULL) != SQLITE_OK)
            return -1;
        snprintf(q, sizeof q, "UPDATE \"%s_node\" SET data = ? WHERE nodeno = 1", rt);
        if (sqlite3_prepare_v2(db, q, -1, &w->st_root, NULL) != SQLITE_OK)
            return -1;
    }
    return 0;
}

static void rt_writer_free(rt_writer *w)
{
    sqlite3_finalize(w->st_node);
    sqlite3_finalize(w->st_root);
    trs_mfree(w->nodes.s);
    trs_mfree(w->node);
}

/* Fill w->node with the cells lvl[a, b) (the tree's depth on the root
 * only) and their bounds in @p bb; each child's parent node is recorded
 * (leaf_of by fid - 1 on the leaf level, else parent_of by node - 2). */
static void rt_node_fill(rt_writer *w, const rt_box *lvl, size_t a, size_t b, int is_root, size_t depth,
                         int32_t nodeno, float bb[4], int32_t *leaf_of, int32_t *parent_of)
{
    unsigned char *node = w->node;
    memset(node, 0, w->node_size);
    node[0] = (unsigned char)(is_root ? depth >> 8 : 0);
    node[1] = (unsigned char)(is_root ? depth & 0xff : 0);
    node[2] = (unsigned char)((b - a) >> 8);
    node[3] = (unsigned char)((b - a) & 0xff);
    bb[0] = bb[2] = INFINITY;
    bb[1] = bb[3] = -INFINITY;
    for (size_t c = a; c < b; c++) {
        unsigned char *cell = node + 4 + 24 * (c - a);
        put_be64(cell, (uint64_t)lvl[c].id);
        for (int j = 0; j < 4; j++)
            put_bef(cell + 8 + 4 * j, lvl[c].b[j]);
        bb[0] = fminf(bb[0], lvl[c].b[0]);
        bb[1] = fmaxf(bb[1], lvl[c].b[1]);
        bb[2] = fminf(bb[2], lvl[c].b[2]);
        bb[3] = fmaxf(bb[3], lvl[c].b[3]);
        if (depth == 0)
            leaf_of[lvl[c].id - 1] = nodeno;
        else
            parent_of[lvl[c].id - 2] = nodeno;
    }
}

/* Write w->node as node @p nodeno (the root, 1, exists already: updated). */
static int rt_node_put(rt_writer *w, int32_t nodeno, int is_root)
{
    static const char hx[] = "0123456789ABCDEF";
    int rc = 0;
    if (w->db) {
        sqlite3_stmt *q = is_root ? w->st_root : w->st_node;
        if (is_root) {
            sqlite3_bind_blob(q, 1, w->node, (int)w->node_size, SQLITE_STATIC);
        } else {
            sqlite3_bind_int64(q, 1, (sqlite3_int64)nodeno);
            sqlite3_bind_blob(q, 2, w->node, (int)w->node_size, SQLITE_STATIC);
        }
        if (sqlite3_step(q) != SQLITE_DONE)
            rc = -1;
        sqlite3_reset(q);
        return rc;
    }
    if (is_root) {
        if (sb_flush(w->ds, &w->nodes))
            rc = -1;
        w->nnodes = 0;
        sb_add(&w->nodes, "UPDATE \"%s_node\" SET data = x'", w->rt);
    } else {
        if (w->nnodes == 0)
            sb_add(&w->nodes, "INSERT INTO \"%s_node\"(nodeno,data) VALUES ", w->rt);
        sb_add(&w->nodes, "%s(%lld,x'", w->nnodes ? "," : "", (long long)nodeno);
    }
    /* the node's bytes as hex, straight into the statement */
    sb_add(&w->nodes, "%*s", (int)(2 * w->node_size), "");
    if (!w->nodes.bad) {
        char *hex = w->nodes.s + w->nodes.n - 2 * w->node_size;
        for (size_t k = 0; k < w->node_size; k++) {
            hex[2 * k] = hx[w->node[k] >> 4];
            hex[2 * k + 1] = hx[w->node[k] & 15];
        }
    }
    if (is_root) {
        sb_add(&w->nodes, "' WHERE nodeno = 1");
        if (sb_flush(w->ds, &w->nodes))
            rc = -1;
    } else {
        sb_add(&w->nodes, "')");
        if (++w->nnodes == IO_TIN_RTREE_BATCH) {
            w->nnodes = 0;
            if (sb_flush(w->ds, &w->nodes))
                rc = -1;
        }
    }
    return rc;
}

/* The rowid table (leaf node of every fid 1..n) and the parent table (of
 * nodes 2 .. nparent + 1). */
static int rt_links(rt_writer *w, const int32_t *leaf_of, size_t n, const int32_t *parent_of, size_t nparent)
{
    int rc = 0;
    if (w->db) {
        sqlite3_stmt *q = NULL;
        char sqlq[400];
        snprintf(sqlq, sizeof sqlq, "INSERT INTO \"%s_rowid\"(rowid, nodeno) VALUES (?, ?)", w->rt);
        if (sqlite3_prepare_v2(w->db, sqlq, -1, &q, NULL) != SQLITE_OK)
            rc = -1;
        for (size_t k = 0; !rc && k < n; k++) {
            sqlite3_bind_int64(q, 1, (sqlite3_int64)k + 1);
            sqlite3_bind_int64(q, 2, (sqlite3_int64)leaf_of[k]);
            if (sqlite3_step(q) != SQLITE_DONE)
                rc = -1;
            sqlite3_reset(q);
        }
        sqlite3_finalize(q);
        q = NULL;
        snprintf(sqlq, sizeof sqlq, "INSERT INTO \"%s_parent\"(nodeno, parentnode) VALUES (?, ?)", w->rt);
        if (!rc && nparent && sqlite3_prepare_v2(w->db, sqlq, -1, &q, NULL) != SQLITE_OK)
            rc = -1;
        for (size_t k = 0; !rc && k < nparent; k++) {
            sqlite3_bind_int64(q, 1, (sqlite3_int64)k + 2);
            sqlite3_bind_int64(q, 2, (sqlite3_int64)parent_of[k]);
            if (sqlite3_step(q) != SQLITE_DONE)
                rc = -1;
            sqlite3_reset(q);
        }
        sqlite3_finalize(q);
        return rc;
    }
    {
        sqlbuf js = {0};
        sb_add(&js, "INSERT INTO \"%s_rowid\"(rowid,nodeno) SELECT key + 1, value FROM json_each('", w->rt);
        sb_json_ints(&js, leaf_of, n);
        sb_add(&js, "')");
        if (sb_flush(w->ds, &js))
            rc = -1;
        if (!rc && nparent) {
            sb_add(&js, "INSERT INTO \"%s_parent\"(nodeno,parentnode) SELECT key + 2, value FROM json_each('", w->rt);
            sb_json_ints(&js, parent_of, nparent);
            sb_add(&js, "')");
            if (sb_flush(w->ds, &js))
                rc = -1;
        }
        trs_mfree(js.s);
    }
    return rc;
}

/* Write the packed tree of the @p n triangles of @p s (leaves sorted in
 * place along their keys; ids are the fids 1..n) into the shadow tables of
 * rtree @p rt whose nodes are @p node_size bytes: level by level from the
 * leaves, @p per cells a node, the root (node 1) last; then the rowid and
 * parent tables.  @p db: GDAL's own SQLite connection (prepared
 * statements), or NULL (SQL text). */
static int rtree_load(GDALDatasetH ds, sqlite3 *db, const char *rt, const trs_scene *s, rt_leaf *leaves, size_t n,
                      size_t node_size)
{
    size_t per = (node_size - 4) / 24, level_n = n, k, depth = 0, total_nodes = 0;
    int32_t next_node = 2;
    rt_box *lvl = NULL, *up = NULL, *cells = NULL;
    int32_t *leaf_of = trs_mallocarray(n ? n : 1, sizeof *leaf_of);
    int32_t *parent_of = NULL; /* by node number - 2 */
    rt_writer w;
    int rc = rt_writer_init(&w, ds, db, rt, node_size);
    for (k = n; k > 1; k = (k + per - 1) / per)
        total_nodes += (k + per - 1) / per;
    if (!rc && (!leaf_of || per < 2 || !(parent_of = trs_mallocarray(total_nodes + 1, sizeof *parent_of)) ||
                !(cells = trs_mallocarray(per, sizeof *cells)) || rt_sort(leaves, n)))
        rc = -1;
    while (!rc) {
        size_t groups = (level_n + per - 1) / per, g;
        int is_root = groups == 1;
        up = is_root ? NULL : trs_mallocarray(groups, sizeof *up);
        if (!is_root && !up) {
            rc = -1;
            break;
        }
        for (g = 0; g < groups && !rc; g++) {
            int32_t nodeno = is_root ? 1 : next_node++;
            size_t a = g * per, b = TRS_MIN(level_n, a + per);
            float bb[4];
            if (depth == 0) { /* the leaves' boxes, from their triangles */
                for (size_t c = a; c < b; c++) {
                    cells[c - a].id = leaves[c].id;
                    tri_fbox(s, (size_t)leaves[c].id - 1, cells[c - a].b);
                }
                rt_node_fill(&w, cells, 0, b - a, is_root, depth, nodeno, bb, leaf_of, parent_of);
            } else {
                rt_node_fill(&w, lvl, a, b, is_root, depth, nodeno, bb, leaf_of, parent_of);
            }
            rc = rt_node_put(&w, nodeno, is_root);
            if (!is_root) {
                up[g].id = (uint32_t)nodeno;
                memcpy(up[g].b, bb, sizeof bb);
            }
        }
        trs_mfree(lvl);
        lvl = up;
        if (rc || !up)
            break;
        level_n = groups;
        depth++;
    }
    trs_mfree(lvl);
    if (!rc)
        rc = rt_links(&w, leaf_of, n, parent_of, (size_t)next_node - 2);
    rt_writer_free(&w);
    trs_mfree(cells);
    trs_mfree(leaf_of);
    trs_mfree(parent_of);
    return rc;
}

/* Re-open a written GeoPackage and check it holds layer 'tin' with
 * exactly @p nt features. */
static int check_gpkg(trs_ctx *ctx, tcap *cap, const char *tmp, const char *path, size_t nt)
{
    const char *drivers[2] = {"GPKG", NULL};
    GDALDatasetH ds = GDALOpenEx(tmp, GDAL_OF_VECTOR | GDAL_OF_READONLY, drivers, NULL, NULL);
    OGRLayerH lyr;
    GIntBig n;
    if (!ds)
        return trs_err(ctx, TRS_ERR_IO, "tin: '%s': the written file cannot be re-opened: %s; the old file is kept",
                       path, cap->err[0] ? cap->err : "not a GeoPackage");
    lyr = GDALDatasetGetLayerByName(ds, "tin");
    n = lyr ? OGR_L_GetFeatureCount(lyr, TRUE) : -1;
    GDALClose(ds);
    if (n != (GIntBig)nt)
        return trs_err(ctx, TRS_ERR_IO,
                       "tin: '%s': the written file holds %lld of %zu triangles; the old file is kept",
                       path, (long long)n, nt);
    return TRS_OK;
}

/* ---- rows through SQLite prepared statements ----------------------------------
 * OGR_L_CreateFeature costs about 6x the whole OBJ output per triangle
 * (feature and geometry objects, generic binding, per-row bookkeeping).
 * The rows go instead through one prepared INSERT on GDAL's own SQLite
 * connection (GDALGetInternalHandle "SQLITE_HANDLE"), inside GDAL's
 * transaction, each geometry encoded here as a GeoPackage blob (header
 * "GP", version 0, XY envelope, then ISO WKB Polygon Z, 1003).  GDAL did
 * not see these rows, so the layer's extent (gpkg_contents) and feature
 * count (gpkg_ogr_contents) are written here too. */

/** Bytes of one triangle's GeoPackage geometry: 8 header + 32 envelope +
 *  13 WKB polygon header + 4 points of 3 doubles. */
#define IO_TIN_GPKG_BLOB (8 + 32 + 13 + 4 * 24)
/** SQLite page size of a written GeoPackage (bytes). */
#define IO_TIN_GPKG_PAGE 65536

static void put_u32(unsigned char *p, uint32_t v)
{
    memcpy(p, &v, 4);
}

static void put_f64(unsigned char *p, double v)
{
    memcpy(p, &v, 8);
}

/* The layer's extent grows by a triangle's box @p bx. */
static void ext_add(double ext[4], const double bx[4])
{
    ext[0] = fmin(ext[0], bx[0]);
    ext[1] = fmax(ext[1], bx[1]);
    ext[2] = fmin(ext[2], bx[2]);
    ext[3] = fmax(ext[3], bx[3]);
}

/* 0: rows written; -1: SQLite failed (message in cap), -2: no handle (use OGR) */
static int gpkg_rows_sqlite(GDALDatasetH ds, const trs_scene *s, const char *const *ptex, const char *ground,
                            const char *fidcol, const char *gcol, double ext[4], tcap *cap)
{
    const tin_mesh *m = s->tin;
    sqlite3 *db = GDALGetInternalHandle(ds, "SQLITE_HANDLE");
    sqlite3_stmt *st = NULL;
    char sql[512];
    unsigned char blob[IO_TIN_GPKG_BLOB];
    const uint16_t one = 1;
    const unsigned char le = *(const unsigned char *)&one; /* host byte order: the blob's */
    int32_t srs_id = 0;
    int rc = -1;
    size_t t;
    if (!db)
        return -2;
    snprintf(sql, sizeof sql, "SELECT srs_id FROM gpkg_geometry_columns WHERE lower(table_name) = 'tin'");
    if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
        goto done;
    if (sqlite3_step(st) == SQLITE_ROW)
        srs_id = sqlite3_column_int(st, 0);
    sqlite3_finalize(st);
    snprintf(sql, sizeof sql,
             "INSERT INTO \"tin\" (\"%s\", \"%s\", \"parcel_fid\", \"texture\", \"vegetation\") "
             "VALUES (?, ?, ?, ?, ?)",
             fidcol, gcol);
    if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
        goto done;
    blob[0] = 'G', blob[1] = 'P', blob[2] = 0;
    blob[3] = (unsigned char)(le | (1u << 1)); /* byte order, envelope [minx, maxx, miny, maxy] */
    memcpy(blob + 4, &srs_id, 4);
    blob[40] = le;
    put_u32(blob + 41, 1003u); /* Polygon Z */
    put_u32(blob + 45, 1u);
    put_u32(blob + 49, 4u);
    for (t = 0; t < m->nt; t++) {
        int32_t p = m->tri_parcel[t];
        const char *tex = tri_texture(s, ptex, ground, t, p), *veg = tri_vegetation(s, t, p);
        double bx[4] = {INFINITY, -INFINITY, INFINITY, -INFINITY};
        for (int k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (k % 3)];
            double x = v[0] + s->origin[0], y = v[1] + s->origin[1];
            put_f64(blob + 53 + 24 * k, x);
            put_f64(blob + 61 + 24 * k, y);
            put_f64(blob + 69 + 24 * k, v[2] + s->origin[2]);
            bx[0] = fmin(bx[0], x);
            bx[1] = fmax(bx[1], x);
            bx[2] = fmin(bx[2], y);
            bx[3] = fmax(bx[3], y);
        }
        for (int k = 0; k < 4; k++)
            put_f64(blob + 8 + 8 * k, bx[k]);
        ext_add(ext, bx);
        sqlite3_bind_int64(st, 1, (sqlite3_int64)t + 1);
        sqlite3_bind_blob(st, 2, blob, (int)sizeof blob, SQLITE_STATIC);
        if (p >= 0)
            sqlite3_bind_int64(st, 3, (sqlite3_int64)s->fid[p]);
        else
            sqlite3_bind_null(st, 3);
        if (tex)
            sqlite3_bind_text(st, 4, tex, -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(st, 4);
        if (veg)
            sqlite3_bind_text(st, 5, veg, -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(st, 5);
        if (sqlite3_step(st) != SQLITE_DONE)
            goto done;
        sqlite3_reset(st);
    }
    sqlite3_finalize(st);
    st = NULL;
    /* what GDAL would have recorded for these rows */
    snprintf(sql, sizeof sql,
             "UPDATE gpkg_contents SET min_x = ?, max_x = ?, min_y = ?, max_y = ? WHERE lower(table_name) = 'tin'");
    if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
        goto done;
    for (int k = 0; k < 4; k++) {
        if (m->nt)
            sqlite3_bind_double(st, k + 1, ext[k]);
        else
            sqlite3_bind_null(st, k + 1);
    }
    if (sqlite3_step(st) != SQLITE_DONE)
        goto done;
    sqlite3_finalize(st);
    st = NULL;
    snprintf(sql, sizeof sql, "UPDATE gpkg_ogr_contents SET feature_count = %zu WHERE lower(table_name) = 'tin'",
             m->nt);
    if (sqlite3_exec(db, sql, NULL, NULL, NULL) != SQLITE_OK)
        goto done;
    rc = 0;
done:
    if (rc)
        snprintf(cap->err, sizeof cap->err, "%s", sqlite3_errmsg(db));
    sqlite3_finalize(st);
    return rc;
}

/* What write_gpkg's steps hand each other. */
typedef struct gpkg_w {
    trs_ctx *ctx;
    const trs_scene *s;
    const char *path;        /* the user's path (messages) */
    tcap cap;
    GDALDatasetH ds;
    OGRLayerH lyr;
    OGRSpatialReferenceH srs;
    char rtname[300];        /* the R-tree's virtual table */
    size_t node_size;        /* its node size (bytes) */
    int ntrig;               /* the table's triggers, set aside while loading */
    char *trig_name[IO_TIN_MAX_TRIGGERS], *trig_sql[IO_TIN_MAX_TRIGGERS];
    double ext[4];           /* the layer's extent: minx, maxx, miny, maxy */
} gpkg_w;

/* The dataset at @p tmp and its layer 'tin' (Polygon Z, the working CRS)
 * with the fields parcel_fid, texture, vegetation; no spatial index yet. */
static int gpkg_create(gpkg_w *g, const char *tmp)
{
    static const struct {
        const char *name;
        OGRFieldType type;
    } fields[3] = {{"parcel_fid", OFTInteger64}, {"texture", OFTString}, {"vegetation", OFTString}};
    const trs_scene *s = g->s;
    GDALDriverH drv;
    char **lopt = NULL;
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    drv = GDALGetDriverByName("GPKG");
    if (!drv)
        return trs_err(g->ctx, TRS_ERR_IO, "tin: GDAL has no GPKG driver");
    g->ds = GDALCreate(drv, tmp, 0, 0, 0, GDT_Unknown, NULL);
    if (!g->ds)
        return trs_err(g->ctx, TRS_ERR_IO, "tin: cannot create '%s': %s", g->path, g->cap.err);
    if (s->crs && s->crs[0]) {
        g->srs = OSRNewSpatialReference(NULL);
        if (OSRSetFromUserInput(g->srs, s->crs) != OGRERR_NONE) {
            OSRDestroySpatialReference(g->srs);
            g->srs = NULL;
        } else {
            OSRSetAxisMappingStrategy(g->srs, OAMS_TRADITIONAL_GIS_ORDER);
        }
    }
    lopt = CSLSetNameValue(lopt, "SPATIAL_INDEX", "NO"); /* made below, bulk-loaded */
    g->lyr = GDALDatasetCreateLayer(g->ds, "tin", g->srs, wkbPolygon25D, lopt);
    CSLDestroy(lopt);
    if (!g->lyr)
        return trs_err(g->ctx, TRS_ERR_IO, "tin: cannot create layer 'tin' in '%s': %s", g->path, g->cap.err);
    for (int k = 0; k < 3; k++) {
        OGRFieldDefnH fd = OGR_Fld_Create(fields[k].name, fields[k].type);
        int bad = OGR_L_CreateField(g->lyr, fd, TRUE) != OGRERR_NONE;
        OGR_Fld_Destroy(fd);
        if (bad)
            return trs_err(g->ctx, TRS_ERR_IO, "tin: cannot create field %s in '%s': %s", fields[k].name, g->path,
                           g->cap.err);
    }
    return TRS_OK;
}

/* The R-tree while the table is empty (GDAL's CreateSpatialIndex), every
 * trigger of the table saved and dropped (the R-tree's and GDAL's feature
 * count: one UPDATE of gpkg_ogr_contents per row otherwise), the node size
 * read back. */
static int gpkg_index_begin(gpkg_w *g)
{
    char sql[512];
    const char *gcol = OGR_L_GetGeometryColumn(g->lyr);
    OGRLayerH res;
    OGRFeatureH tf;
    snprintf(g->rtname, sizeof g->rtname, "rtree_tin_%s", gcol && *gcol ? gcol : "geom");
    snprintf(sql, sizeof sql, "SELECT CreateSpatialIndex('tin', '%s')", gcol && *gcol ? gcol : "geom");
    if (sql_exec(g->ds, sql))
        return trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': cannot create the spatial index: %s", g->path, g->cap.err);
    snprintf(sql, sizeof sql, "SELECT name, sql FROM sqlite_master WHERE type = 'trigger' AND "
                              "lower(tbl_name) = 'tin'");
    res = GDALDatasetExecuteSQL(g->ds, sql, NULL, NULL);
    while (res && (tf = OGR_L_GetNextFeature(res)) != NULL) {
        if (g->ntrig < IO_TIN_MAX_TRIGGERS) {
            g->trig_name[g->ntrig] = trs_strdup(OGR_F_GetFieldAsString(tf, 0));
            g->trig_sql[g->ntrig] = trs_strdup(OGR_F_GetFieldAsString(tf, 1));
            g->ntrig++;
        }
        OGR_F_Destroy(tf);
    }
    if (res)
        GDALDatasetReleaseResultSet(g->ds, res);
    snprintf(sql, sizeof sql, "SELECT length(data) FROM \"%s_node\" WHERE nodeno = 1", g->rtname);
    res = GDALDatasetExecuteSQL(g->ds, sql, NULL, NULL);
    if (res && (tf = OGR_L_GetNextFeature(res)) != NULL) {
        g->node_size = (size_t)OGR_F_GetFieldAsInteger(tf, 0);
        OGR_F_Destroy(tf);
    }
    if (res)
        GDALDatasetReleaseResultSet(g->ds, res);
    for (int k = 0; k < g->ntrig; k++) {
        if (!g->trig_name[k] || !g->trig_sql[k])
            return trs_err(g->ctx, TRS_ERR_NOMEM, "tin: out of memory");
        snprintf(sql, sizeof sql, "DROP TRIGGER \"%s\"", g->trig_name[k]);
        if (sql_exec(g->ds, sql))
            return trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': cannot prepare the spatial index: %s", g->path,
                           g->cap.err);
    }
    if (g->ntrig == 0 || g->node_size < 4 + 2 * 24)
        return trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': the spatial index has an unexpected layout", g->path);
    return TRS_OK;
}

/* Fallback when GDAL gives no SQLite handle: triangles from @p t0 on through
 * OGR_L_CreateFeature (one feature and one geometry, reused). */
static int gpkg_rows_ogr(gpkg_w *g, const char *const *ptex, const char *ground, size_t t0)
{
    const trs_scene *s = g->s;
    const tin_mesh *m = s->tin;
    OGRFeatureDefnH defn = OGR_L_GetLayerDefn(g->lyr);
    int ifid = OGR_FD_GetFieldIndex(defn, "parcel_fid"), itex = OGR_FD_GetFieldIndex(defn, "texture");
    int iveg = OGR_FD_GetFieldIndex(defn, "vegetation"), rc = TRS_OK;
    OGRFeatureH f;
    OGRGeometryH ring;
    size_t t;
    if (t0 >= m->nt)
        return TRS_OK;
    f = OGR_F_Create(defn);
    {
        OGRGeometryH poly = OGR_G_CreateGeometry(wkbPolygon25D);
        ring = OGR_G_CreateGeometry(wkbLinearRing);
        for (int k = 0; k <= 3; k++)
            OGR_G_AddPoint(ring, 0, 0, 0);
        OGR_G_AddGeometryDirectly(poly, ring);
        OGR_F_SetGeometryDirectly(f, poly);
        ring = OGR_G_GetGeometryRef(OGR_F_GetGeometryRef(f), 0);
    }
    for (t = t0; t < m->nt && !rc; t++) {
        int32_t p = m->tri_parcel[t];
        const char *tex = tri_texture(s, ptex, ground, t, p), *veg = tri_vegetation(s, t, p);
        double bx[4] = {INFINITY, -INFINITY, INFINITY, -INFINITY};
        for (int k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (k % 3)];
            double x = v[0] + s->origin[0], y = v[1] + s->origin[1];
            OGR_G_SetPoint(ring, k, x, y, v[2] + s->origin[2]);
            bx[0] = fmin(bx[0], x);
            bx[1] = fmax(bx[1], x);
            bx[2] = fmin(bx[2], y);
            bx[3] = fmax(bx[3], y);
        }
        ext_add(g->ext, bx);
        OGR_F_SetFID(f, (GIntBig)t + 1);
        if (p >= 0)
            OGR_F_SetFieldInteger64(f, ifid, (GIntBig)s->fid[p]);
        else
            OGR_F_SetFieldNull(f, ifid);
        if (tex)
            OGR_F_SetFieldString(f, itex, tex);
        else
            OGR_F_SetFieldNull(f, itex);
        if (veg)
            OGR_F_SetFieldString(f, iveg, veg);
        else
            OGR_F_SetFieldNull(f, iveg);
        if (OGR_L_CreateFeature(g->lyr, f) != OGRERR_NONE)
            rc = trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': cannot write triangle %zu: %s", g->path, t, g->cap.err);
    }
    OGR_F_Destroy(f);
    return rc;
}

/* The R-tree, packed from the leaves in Morton order of their centres,
 * then its triggers back. */
static int gpkg_index_end(gpkg_w *g)
{
    const double *ext = g->ext;
    size_t nt = g->s->tin->nt;
    double sx = ext[1] > ext[0] ? 65535.0 / (ext[1] - ext[0]) : 0.0;
    double sy = ext[3] > ext[2] ? 65535.0 / (ext[3] - ext[2]) : 0.0;
    rt_leaf *leaves = trs_mallocarray(nt ? nt : 1, sizeof *leaves);
    int bad;
    if (!leaves)
        return trs_err(g->ctx, TRS_ERR_NOMEM, "tin: out of memory for the spatial index of %zu triangles", nt);
    for (size_t t = 0; t < nt; t++) {
        float b[4];
        double cx, cy;
        uint32_t qx, qy;
        tri_fbox(g->s, t, b);
        cx = 0.5 * ((double)b[0] + b[1]) - ext[0];
        cy = 0.5 * ((double)b[2] + b[3]) - ext[2];
        qx = (uint32_t)fmin(65535.0, fmax(0.0, cx * sx));
        qy = (uint32_t)fmin(65535.0, fmax(0.0, cy * sy));
        leaves[t].key = (uint32_t)(spread16(qx) | (spread16(qy) << 1));
        leaves[t].id = (uint32_t)(t + 1);
    }
    bad = rtree_load(g->ds, GDALGetInternalHandle(g->ds, "SQLITE_HANDLE"), g->rtname, g->s, leaves, nt,
                     g->node_size);
    trs_mfree(leaves);
    if (bad)
        return trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': cannot write the spatial index: %s", g->path,
                       g->cap.err[0] ? g->cap.err : "out of memory");
    for (int k = 0; k < g->ntrig; k++)
        if (sql_exec(g->ds, g->trig_sql[k]))
            return trs_err(g->ctx, TRS_ERR_IO, "tin: '%s': cannot restore the spatial index triggers: %s", g->path,
                           g->cap.err);
    return TRS_OK;
}

/* The GeoPackage: written to a temporary file (no journal, no syncs, 64 KiB
 * pages), the rows in one transaction, the R-tree bulk-loaded, then
 * re-opened and checked before it replaces @p path. */
static int write_gpkg(trs_ctx *ctx, const trs_scene *s, const char *path, const char *const *ptex,
                      const char *ground)
{
    const tin_mesh *m = s->tin;
    gpkg_w gg, *g = &gg;
    cfg_save cfg[3];
    char pragma[512];
    io_out out;
    int rc;

    memset(g, 0, sizeof *g);
    g->ctx = ctx;
    g->s = s;
    g->path = path;
    g->ext[0] = g->ext[2] = INFINITY;
    g->ext[1] = g->ext[3] = -INFINITY;
    rc = io_gdal_need(ctx, "tin '%s'", path);
    if (rc)
        return rc;
    rc = io_out_begin(ctx, "tin output", path, NULL, 0, &out);
    if (rc)
        return rc;
    CPLPushErrorHandlerEx(tcap_handler, &g->cap);
    /* the temporary file needs no journal and no syncs while it is written:
     * it is fsync'd and checked before it replaces anything */
    cfg_set(&cfg[0], "OGR_SQLITE_JOURNAL", "OFF");
    cfg_set(&cfg[1], "OGR_SQLITE_SYNCHRONOUS", "OFF");
    /* 64 KiB pages (SQLite's largest; set before the first table): a
     * sixth less CPU for the rows and the R-tree than 4 KiB (bench_gpkg) */
    {
        const char *up = CPLGetConfigOption("OGR_SQLITE_PRAGMA", NULL);
        snprintf(pragma, sizeof pragma, "%s%spage_size=%d", up && *up ? up : "", up && *up ? "," : "",
                 IO_TIN_GPKG_PAGE);
        cfg_set(&cfg[2], "OGR_SQLITE_PRAGMA", pragma);
    }
    if (!(rc = gpkg_create(g, out.tmp)) && !(rc = gpkg_index_begin(g))) {
        if (GDALDatasetStartTransaction(g->ds, FALSE) != OGRERR_NONE)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': cannot start a transaction: %s", path, g->cap.err);
    }
    if (!rc) {
        const char *fidcol = OGR_L_GetFIDColumn(g->lyr), *gcol = OGR_L_GetGeometryColumn(g->lyr);
        int r = gpkg_rows_sqlite(g->ds, s, ptex, ground, fidcol && *fidcol ? fidcol : "fid",
                                 gcol && *gcol ? gcol : "geom", g->ext, &g->cap);
        if (r == -1)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': cannot write the triangles: %s", path, g->cap.err);
        else /* done, or the OGR fallback */
            rc = gpkg_rows_ogr(g, ptex, ground, r == 0 ? m->nt : 0);
    }
    if (!rc)
        rc = gpkg_index_end(g);
    if (!rc && GDALDatasetCommitTransaction(g->ds) != OGRERR_NONE)
        rc = trs_err(ctx, TRS_ERR_IO, "tin: '%s': commit failed: %s", path, g->cap.err);
    for (int k = 0; k < g->ntrig; k++) {
        trs_mfree(g->trig_name[k]);
        trs_mfree(g->trig_sql[k]);
    }
    if (g->ds) {
        g->cap.err[0] = '\0';
        GDALClose(g->ds);
        if (g->cap.err[0] && !rc)
            rc = trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s", path, g->cap.err);
    }
    if (g->srs)
        OSRDestroySpatialReference(g->srs);
    cfg_restore(&cfg[2]);
    cfg_restore(&cfg[1]);
    cfg_restore(&cfg[0]);
    if (!rc) {
        g->cap.err[0] = '\0';
        rc = check_gpkg(ctx, &g->cap, out.tmp, path, m->nt);
    }
    CPLPopErrorHandler();
    if (rc) {
        io_out_abort(&out);
        return rc;
    }
    return io_out_commit(ctx, &out, -1);
}

static int write_obj(trs_ctx *ctx, const trs_scene *s, const char *path)
{
    const tin_mesh *m = s->tin;
    io_out out;
    FILE *f;
    size_t i, p;
    int rc = io_out_begin(ctx, "tin output", path, NULL, 0, &out);
    if (rc)
        return rc;
    f = fopen(out.tmp, "w");
    if (!f) {
        rc = trs_err(ctx, TRS_ERR_IO, "tin: cannot create '%s': %s", path, strerror(errno));
        io_out_abort(&out);
        return rc;
    }
    fprintf(f, "# terrascene TIN: %zu vertices, %zu triangles, working CRS %s\n", m->nv, m->nt,
            s->crs ? s->crs : "(unknown)");
    for (i = 0; i < m->nv; i++)
        fprintf(f, "v %.17g %.17g %.17g\n", m->xyz[3 * i] + s->origin[0],
                m->xyz[3 * i + 1] + s->origin[1], m->xyz[3 * i + 2] + s->origin[2]);
    for (p = 0; p <= m->nparcels; p++) {
        size_t a = m->parcel_tri_start[p], b = p < m->nparcels ? m->parcel_tri_start[p + 1] : m->nt;
        if (a == b)
            continue;
        if (p < m->nparcels)
            fprintf(f, "g parcel_%lld\n", (long long)s->fid[p]);
        else
            fprintf(f, "g outside\n");
        for (i = a; i < b; i++)
            fprintf(f, "f %d %d %d\n", m->tri[3 * i] + 1, m->tri[3 * i + 1] + 1, m->tri[3 * i + 2] + 1);
    }
    if (fflush(f) != 0 || ferror(f)) {
        int e = errno;
        fclose(f);
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s; the old file is kept", path,
                       strerror(e));
    }
    if (fclose(f) != 0) {
        int e = errno;
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_IO, "tin: writing '%s' failed: %s; the old file is kept", path,
                       strerror(e));
    }
    return io_out_commit(ctx, &out, -1);
}

int io_tin_write(trs_ctx *ctx, const trs_scene *s, const char *path, const char *const *parcel_tex,
                 const char *ground_tex)
{
    size_t n;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !path)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: NULL argument");
    if (!s->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: the TIN is not built");
    n = strlen(path);
    if (n > 5 && !strcasecmp(path + n - 5, ".gpkg"))
        return write_gpkg(ctx, s, path, parcel_tex, ground_tex);
    if (n > 4 && !strcasecmp(path + n - 4, ".obj"))
        return write_obj(ctx, s, path);
    return trs_err(ctx, TRS_ERR_MISUSE, "io_tin_write: '%s': the output must end in .gpkg or .obj", path);
}
