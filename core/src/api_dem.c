/* api_dem.c - a DEM raster as elevation: trs_scene_add_dem (validation,
 * nodata, the DEM's own CRS), bilinear sampling in the DEM's CRS, and the
 * DEM part of trs_scene_build_tin: the adaptive triangulation (demsimp.c)
 * of the DEM cells under the parcels' extent, then a check of the final
 * constrained TIN against every DEM cell centre inside the parcels, adding
 * cells and rebuilding until the stated vertical error holds.
 *
 * The DEM is never warped: where its CRS differs from the working CRS, a
 * point of the working CRS is mapped into the DEM's CRS through a lattice
 * of DEM_LATTICE_N^2 nodes transformed by PROJ once (io_crs_transform),
 * bilinear between nodes (the map is smooth: at 150 m spacing, a 10 km
 * extent, the error of UTM -> longitude/latitude is below 1 mm; it grows
 * with the square of the extent), and the DEM cells chosen as
 * vertices are transformed exactly.  GPL-2.0-or-later. */
#include "demsimp.h"
#include "io.h"
#include "scene.h"
#include "tin.h"

#include <math.h>
#include <string.h>

/** Nodes per side of the working -> DEM CRS lattice. */
#define DEM_LATTICE_N 65
/** Cells added around the parcels' extent (its image in the DEM's grid)
 *  to make the window that is triangulated and checked. */
#define DEM_WINDOW_MARGIN_CELLS 2
/** Points along each side of the parcels' extent mapped into the DEM's
 *  grid to find the window (the map may bend the sides). */
#define DEM_EXTENT_SIDE_SAMPLES 64
/** Rounds of "check the final TIN, add the cells that exceed the
 *  tolerance, rebuild" before giving up with a warning. */
#define DEM_VERIFY_ROUNDS 8
/** Rounds that add only the worst cell of each failing triangle; later
 *  rounds add every failing cell. */
#define DEM_VERIFY_WORST_ROUNDS 3

/* ---- mapping: working CRS (relative to origin) -> DEM pixel (col, row) */

static void dem_to_pixel(const scene_dem *d, double X, double Y, double *col, double *row)
{
    double dx = X - d->gt[0], dy = Y - d->gt[3];
    *col = d->igt[0] * dx + d->igt[1] * dy;
    *row = d->igt[2] * dx + d->igt[3] * dy;
}

/* (x, y) relative to the scene origin in the working CRS -> DEM CRS. */
static void work_to_dem(const scene_dem *d, double x, double y, double *X, double *Y)
{
    double u, v, fu, fv;
    long i, j;
    size_t n = d->ln;
    const double *p00, *p10, *p01, *p11;
    if (!d->reproject) {
        *X = x + d->origin[0];
        *Y = y + d->origin[1];
        return;
    }
    u = (x - d->lbox[0]) / (d->lbox[2] - d->lbox[0]) * (double)(n - 1);
    v = (y - d->lbox[1]) / (d->lbox[3] - d->lbox[1]) * (double)(n - 1);
    i = (long)floor(u);
    j = (long)floor(v);
    /* outside the lattice: the border cell's bilinear map, extended */
    i = i < 0 ? 0 : (i > (long)n - 2 ? (long)n - 2 : i);
    j = j < 0 ? 0 : (j > (long)n - 2 ? (long)n - 2 : j);
    fu = u - (double)i;
    fv = v - (double)j;
    p00 = d->lxy + 2 * ((size_t)j * n + (size_t)i);
    p10 = p00 + 2;
    p01 = p00 + 2 * n;
    p11 = p01 + 2;
    *X = (1 - fv) * ((1 - fu) * p00[0] + fu * p10[0]) + fv * ((1 - fu) * p01[0] + fu * p11[0]);
    *Y = (1 - fv) * ((1 - fu) * p00[1] + fu * p10[1]) + fv * ((1 - fu) * p01[1] + fu * p11[1]);
}

static void work_to_pixel(const scene_dem *d, double x, double y, double *col, double *row)
{
    double X, Y;
    work_to_dem(d, x, y, &X, &Y);
    dem_to_pixel(d, X, Y, col, row);
}

/* Bilinear Z of the DEM at (x, y) (working CRS, relative to the origin),
 * sampled in the DEM's own CRS: between the four nearest cell centres,
 * renormalised over the ones that have data (nodata is never a height);
 * NaN outside the raster's footprint or where none of the four has data. */
static double dem_sample(const scene_dem *d, double x, double y)
{
    double col, row, u, v, fu, fv, wsum = 0, zsum = 0;
    long c0, r0;
    work_to_pixel(d, x, y, &col, &row);
    if (!(col >= 0 && row >= 0 && col <= (double)d->w && row <= (double)d->h))
        return NAN;
    u = col - 0.5;
    v = row - 0.5;
    u = u < 0 ? 0 : (u > (double)(d->w - 1) ? (double)(d->w - 1) : u);
    v = v < 0 ? 0 : (v > (double)(d->h - 1) ? (double)(d->h - 1) : v);
    c0 = (long)floor(u);
    r0 = (long)floor(v);
    if (c0 >= (long)d->w - 1)
        c0 = (long)d->w - 2;
    if (r0 >= (long)d->h - 1)
        r0 = (long)d->h - 2;
    fu = u - (double)c0;
    fv = v - (double)r0;
    for (int k = 0; k < 4; k++) {
        long cc = c0 + (k & 1), rr = r0 + (k >> 1);
        double w = ((k & 1) ? fu : 1 - fu) * ((k >> 1) ? fv : 1 - fv);
        float z = d->z[(size_t)rr * d->w + (size_t)cc];
        if (w > 0 && !isnan(z)) {
            wsum += w;
            zsum += w * (double)z;
        }
    }
    if (!(wsum > 1e-12))
        return NAN;
    return zsum / wsum;
}

void scene_dem_destroy(scene_dem *d)
{
    if (!d)
        return;
    trs_mfree(d->z);
    trs_mfree(d->lxy);
    trs_mfree(d->crs);
    trs_mfree(d);
}

/* Is float sample v missing?  NaN, or the nodata value compared in float
 * precision too: GeoTIFF stores nodata as text, and "-3.40282346638529e+38"
 * read back as a double is not exactly -FLT_MAX. */
static int dem_missing(float v, double nodata)
{
    if (isnan(v))
        return 1;
    if (isnan(nodata))
        return 0;
    if ((double)v == nodata)
        return 1;
    return fabs(nodata) <= 3.4028234663852886e38 && v == (float)nodata;
}

/* The lattice: DEM_LATTICE_N^2 nodes over the parcels' extent (plus a
 * margin), relative to the origin, each transformed into the DEM's CRS. */
static int dem_lattice(trs_ctx *ctx, const trs_scene *s, scene_dem *d, const char *src)
{
    size_t n = DEM_LATTICE_N, i, j;
    double ex = s->pextent[2] - s->pextent[0], ey = s->pextent[3] - s->pextent[1];
    double mx = 0.1 * ex + 50, my = 0.1 * ey + 50;
    int rc;
    d->ln = n;
    d->lbox[0] = s->pextent[0] - mx - s->origin[0];
    d->lbox[1] = s->pextent[1] - my - s->origin[1];
    d->lbox[2] = s->pextent[2] + mx - s->origin[0];
    d->lbox[3] = s->pextent[3] + my - s->origin[1];
    d->lxy = trs_mallocarray(n * n, 2 * sizeof(double));
    if (!d->lxy)
        return trs_err(ctx, TRS_ERR_NOMEM, "DEM: out of memory");
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            d->lxy[2 * (j * n + i)] = s->origin[0] + d->lbox[0] + (d->lbox[2] - d->lbox[0]) * (double)i / (double)(n - 1);
            d->lxy[2 * (j * n + i) + 1] = s->origin[1] + d->lbox[1] + (d->lbox[3] - d->lbox[1]) * (double)j / (double)(n - 1);
        }
    rc = io_crs_transform(ctx, s->crs, src, n * n, d->lxy, 2);
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (mapping the parcels' extent into the DEM's CRS)");
        return rc;
    }
    for (i = 0; i < 2 * n * n; i++)
        if (!isfinite(d->lxy[i]))
            return trs_err(ctx, TRS_ERR_CRS,
                           "the parcels' extent cannot be transformed into the DEM's CRS %.200s (PROJ gives no "
                           "coordinates there)",
                           src);
    return TRS_OK;
}

/* The window of cells under the parcels' extent plus DEM_WINDOW_MARGIN_CELLS,
 * clipped to the raster; TRS_ERR_INPUT when they do not overlap. */
static int dem_window(trs_ctx *ctx, const trs_scene *s, scene_dem *d)
{
    double cmin = INFINITY, cmax = -INFINITY, rmin = INFINITY, rmax = -INFINITY;
    double x0 = s->pextent[0] - s->origin[0], y0 = s->pextent[1] - s->origin[1];
    double x1 = s->pextent[2] - s->origin[0], y1 = s->pextent[3] - s->origin[1];
    long c0, c1, r0, r1;
    for (int k = 0; k <= DEM_EXTENT_SIDE_SAMPLES; k++) {
        double f = (double)k / DEM_EXTENT_SIDE_SAMPLES;
        double px[4] = {x0 + f * (x1 - x0), x1, x1 - f * (x1 - x0), x0};
        double py[4] = {y0, y0 + f * (y1 - y0), y1, y1 - f * (y1 - y0)};
        for (int e = 0; e < 4; e++) {
            double c, r;
            work_to_pixel(d, px[e], py[e], &c, &r);
            cmin = fmin(cmin, c);
            cmax = fmax(cmax, c);
            rmin = fmin(rmin, r);
            rmax = fmax(rmax, r);
        }
    }
    /* cell k's centre is at k + 0.5 */
    if (!(cmax >= -0.5 - DEM_WINDOW_MARGIN_CELLS && rmax >= -0.5 - DEM_WINDOW_MARGIN_CELLS &&
          cmin <= (double)d->w + 0.5 + DEM_WINDOW_MARGIN_CELLS && rmin <= (double)d->h + 0.5 + DEM_WINDOW_MARGIN_CELLS))
        return trs_err(ctx, TRS_ERR_INPUT,
                       "the DEM does not overlap the parcels' extent (the parcels map to DEM columns %.1f .. %.1f, "
                       "rows %.1f .. %.1f; the DEM has %zu x %zu cells)",
                       cmin, cmax, rmin, rmax, d->w, d->h);
    c0 = (long)floor(cmin - 0.5) - DEM_WINDOW_MARGIN_CELLS;
    c1 = (long)ceil(cmax - 0.5) + DEM_WINDOW_MARGIN_CELLS;
    r0 = (long)floor(rmin - 0.5) - DEM_WINDOW_MARGIN_CELLS;
    r1 = (long)ceil(rmax - 0.5) + DEM_WINDOW_MARGIN_CELLS;
    c0 = c0 < 0 ? 0 : c0;
    r0 = r0 < 0 ? 0 : r0;
    c1 = c1 > (long)d->w - 1 ? (long)d->w - 1 : c1;
    r1 = r1 > (long)d->h - 1 ? (long)d->h - 1 : r1;
    /* at least 2 x 2 cells for the triangulation */
    if (c1 - c0 < 1) {
        if (c0 > 0)
            c0--;
        else
            c1++;
    }
    if (r1 - r0 < 1) {
        if (r0 > 0)
            r0--;
        else
            r1++;
    }
    d->c0 = (size_t)c0;
    d->r0 = (size_t)r0;
    d->cw = (size_t)(c1 - c0 + 1);
    d->ch = (size_t)(r1 - r0 + 1);
    return TRS_OK;
}

TRS_API int trs_scene_add_dem(trs_ctx *ctx, trs_scene *s, const char *crs, size_t w, size_t h,
                              const float *z, size_t row_stride, const double gt[6], double nodata,
                              size_t max_vertices)
{
    const char *src = NULL;
    char *canon = NULL;
    int rc, proj, metres;
    size_t r, c, ndata = 0, nwin = 0;
    double det;
    scene_dem *d;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !z || !gt)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_dem: NULL argument");
    if (!s->have_crs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_dem: add the parcels first");
    if (w < 2 || h < 2 || w > 65536 || h > 65536 || row_stride < w * sizeof(float))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_dem: bad size %zux%zu or stride %zu", w, h, row_stride);
    if (s->dem)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_dem: the scene already has a DEM");
    for (int k = 0; k < 6; k++)
        if (!isfinite(gt[k]))
            return trs_err(ctx, TRS_ERR_INPUT,
                           "the DEM's origin or pixel size is not finite (geotransform %g, %g, %g, %g, %g, %g)", gt[0],
                           gt[1], gt[2], gt[3], gt[4], gt[5]);
    det = gt[1] * gt[5] - gt[2] * gt[4];
    if (!(det != 0) || !isfinite(det) || !isfinite(1 / det))
        return trs_err(ctx, TRS_ERR_INPUT,
                       "the DEM's pixel size is zero or degenerate (%g x %g, rotation %g, %g)", gt[1], gt[5], gt[2],
                       gt[4]);
    if (crs && *crs)
        src = crs;
    else if (s->opt_assume_crs)
        src = s->opt_assume_crs;
    else
        return trs_err(ctx, TRS_ERR_CRS, "the DEM has no CRS; say which it is (--assume-crs EPSG:n)");
    rc = io_crs_describe(ctx, src, &canon, &proj, &metres);
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (CRS of the DEM)");
        return rc;
    }
    d = trs_calloc(1, sizeof *d);
    if (!d || !(d->z = trs_mallocarray(w * h, sizeof(float)))) {
        trs_mfree(canon);
        trs_mfree(d);
        return trs_err(ctx, TRS_ERR_NOMEM, "DEM: out of memory (%zux%zu cells)", w, h);
    }
    d->w = w;
    d->h = h;
    memcpy(d->gt, gt, sizeof d->gt);
    d->igt[0] = gt[5] / det;
    d->igt[1] = -gt[2] / det;
    d->igt[2] = -gt[4] / det;
    d->igt[3] = gt[1] / det;
    d->origin[0] = s->origin[0];
    d->origin[1] = s->origin[1];
    d->max_vertices = max_vertices;
    d->reproject = strcmp(canon, s->crs) != 0;
    if (d->reproject) {
        d->crs = canon;
        canon = NULL;
    }
    trs_mfree(canon);
    for (r = 0; r < h; r++)
        for (c = 0; c < w; c++) {
            float v = ((const float *)(const void *)((const char *)z + r * row_stride))[c];
            double zz;
            if (dem_missing(v, nodata)) {
                d->z[r * w + c] = NAN;
                continue;
            }
            zz = (double)v * s->opts.z_scale;
            if (!isfinite(v) || !(fabs(zz) <= 3.4028234663852886e38)) {
                rc = trs_err(ctx, TRS_ERR_INPUT,
                             "the DEM's cell at row %zu, column %zu (value %g, z-scale %g) is out of range "
                             "(non-finite or beyond float)",
                             r + 1, c + 1, (double)v, s->opts.z_scale);
                goto fail;
            }
            d->z[r * w + c] = (float)zz;
            ndata++;
        }
    if (!ndata) {
        if (isnan(nodata))
            rc = trs_err(ctx, TRS_ERR_INPUT, "every cell of the DEM (%zux%zu) is NaN (no data)", w, h);
        else
            rc = trs_err(ctx, TRS_ERR_INPUT, "every cell of the DEM (%zux%zu) is nodata (%g)", w, h, nodata);
        goto fail;
    }
    if (d->reproject && (rc = dem_lattice(ctx, s, d, d->crs)) != TRS_OK)
        goto fail;
    if ((rc = dem_window(ctx, s, d)) != TRS_OK)
        goto fail;
    for (r = 0; r < d->ch; r++)
        for (c = 0; c < d->cw; c++)
            nwin += !isnan(d->z[(d->r0 + r) * w + d->c0 + c]);
    if (nwin < 3) {
        rc = trs_err(ctx, TRS_ERR_INPUT,
                     "the DEM has %zu cell(s) with data under the parcels' extent (columns %zu .. %zu, rows %zu "
                     ".. %zu); at least 3 are needed",
                     nwin, d->c0 + 1, d->c0 + d->cw, d->r0 + 1, d->r0 + d->ch);
        goto fail;
    }
    s->dem = d;
    scene_drop_derived(s, 1);
    return TRS_OK;
fail:
    scene_dem_destroy(d);
    return rc;
}

/* ---- the DEM's TIN ------------------------------------------------------ */

typedef struct dem_pts {
    double *p; /* 3 per point, relative to the origin */
    size_t n, cap;
} dem_pts;

static int pts_reserve(dem_pts *P, size_t more)
{
    if (P->n + more > P->cap) {
        size_t nc = P->cap * 2 > P->n + more ? P->cap * 2 : P->n + more;
        double *q = trs_reallocarray(P->p, nc, 3 * sizeof(double));
        if (!q)
            return -1;
        P->p = q;
        P->cap = nc;
    }
    return 0;
}

/* Append window cells idx[0..n) (window grid indices) as points in the
 * working CRS, relative to the origin; marks them in @p used. */
static int add_cells(trs_ctx *ctx, const trs_scene *s, const scene_dem *d, const uint32_t *idx, size_t n,
                     uint8_t *used, dem_pts *P)
{
    size_t i, k = P->n;
    if (pts_reserve(P, n))
        return trs_err(ctx, TRS_ERR_NOMEM, "DEM: out of memory");
    for (i = 0; i < n; i++) {
        size_t c = d->c0 + idx[i] % d->cw, r = d->r0 + idx[i] / d->cw;
        float z = d->z[r * d->w + c];
        if (isnan(z) || used[idx[i]])
            continue;
        used[idx[i]] = 1;
        P->p[3 * k] = d->gt[0] + ((double)c + 0.5) * d->gt[1] + ((double)r + 0.5) * d->gt[2];
        P->p[3 * k + 1] = d->gt[3] + ((double)c + 0.5) * d->gt[4] + ((double)r + 0.5) * d->gt[5];
        P->p[3 * k + 2] = z;
        k++;
    }
    if (d->reproject) {
        int rc = io_crs_transform(ctx, d->crs, s->crs, k - P->n, P->p + 3 * P->n, 3);
        if (rc != TRS_OK) {
            trs_err_append(ctx, " (DEM cells into the working CRS)");
            return rc;
        }
    }
    for (i = P->n; i < k; i++) {
        P->p[3 * i] -= s->origin[0];
        P->p[3 * i + 1] -= s->origin[1];
        if (!isfinite(P->p[3 * i]) || !isfinite(P->p[3 * i + 1]))
            return trs_err(ctx, TRS_ERR_CRS, "a DEM cell cannot be transformed into the working CRS %.200s", s->crs);
    }
    P->n = k;
    return TRS_OK;
}

static int push_u32(uint32_t **a, size_t *n, size_t *cap, uint32_t v)
{
    if (*n == *cap) {
        size_t nc = *cap ? 2 * *cap : 256;
        uint32_t *q = trs_reallocarray(*a, nc, sizeof *q);
        if (!q)
            return -1;
        *a = q;
        *cap = nc;
    }
    (*a)[(*n)++] = v;
    return 0;
}

int dem_cell_axes(const trs_scene *s, double ecol[2], double erow[2])
{
    const scene_dem *d = s->dem;
    double cx = 0.5 * (s->pextent[0] + s->pextent[2]) - s->origin[0];
    double cy = 0.5 * (s->pextent[1] + s->pextent[3]) - s->origin[1];
    double c0, r0, c1, r1, c2, r2, a, b, c, e, det;
    if (!d)
        return 0;
    work_to_pixel(d, cx, cy, &c0, &r0);
    work_to_pixel(d, cx + 1, cy, &c1, &r1);
    work_to_pixel(d, cx, cy + 1, &c2, &r2);
    /* J = d(col, row) / d(x, y) = [a b; c e]; its inverse's columns */
    a = c1 - c0, b = c2 - c0, c = r1 - r0, e = r2 - r0;
    det = a * e - b * c;
    if (!(fabs(det) > 0) || !isfinite(det))
        return 0;
    ecol[0] = e / det, ecol[1] = -c / det;
    erow[0] = -b / det, erow[1] = a / det;
    return 1;
}

/* A DEM whose grid is not aligned with the working CRS's axes (another CRS,
 * or a rotated geotransform) has cells whose outer rows are not exactly
 * collinear there: their hull would be a chain of slivers, near-vertical
 * walls along the data's edges.  So the DEM's points are clipped to the
 * parcels' extent plus one cell, and that rectangle's sides get points one
 * cell apart with the DEM's bilinear Z (exactly collinear in the working
 * CRS).  Points from index @p first on are the DEM's. */
static int add_frame(trs_ctx *ctx, const trs_scene *s, const scene_dem *d, size_t first, dem_pts *P)
{
    double cx = 0.5 * (s->pextent[0] + s->pextent[2]) - s->origin[0];
    double cy = 0.5 * (s->pextent[1] + s->pextent[3]) - s->origin[1];
    double c0, r0, c1, r1, c2, r2, det, cell, box[4];
    size_t i, k, n[2];
    work_to_pixel(d, cx, cy, &c0, &r0);
    work_to_pixel(d, cx + 1, cy, &c1, &r1);
    work_to_pixel(d, cx, cy + 1, &c2, &r2);
    det = fabs((c1 - c0) * (r2 - r0) - (r1 - r0) * (c2 - c0));
    if (!(det > 0) || !isfinite(det))
        return trs_err(ctx, TRS_ERR_CRS, "the DEM's grid is degenerate in the working CRS %.200s", s->crs);
    cell = sqrt(1 / det); /* metres per cell */
    box[0] = s->pextent[0] - s->origin[0] - cell;
    box[1] = s->pextent[1] - s->origin[1] - cell;
    box[2] = s->pextent[2] - s->origin[0] + cell;
    box[3] = s->pextent[3] - s->origin[1] + cell;
    for (i = k = first; i < P->n; i++) {
        const double *p = P->p + 3 * i;
        if (p[0] > box[0] && p[0] < box[2] && p[1] > box[1] && p[1] < box[3]) {
            memmove(P->p + 3 * k, p, 3 * sizeof(double));
            k++;
        }
    }
    P->n = k;
    n[0] = (size_t)ceil((box[2] - box[0]) / cell);
    n[1] = (size_t)ceil((box[3] - box[1]) / cell);
    if (pts_reserve(P, 2 * (n[0] + n[1])))
        return trs_err(ctx, TRS_ERR_NOMEM, "DEM: out of memory");
    for (int side = 0; side < 4; side++) {
        size_t m = n[side & 1];
        for (i = 0; i < m; i++) {
            double f = (double)i / (double)m, x, y, z;
            switch (side) {
            case 0: x = box[0] + f * (box[2] - box[0]), y = box[1]; break;
            case 1: x = box[2], y = box[1] + f * (box[3] - box[1]); break;
            case 2: x = box[2] - f * (box[2] - box[0]), y = box[3]; break;
            default: x = box[0], y = box[3] - f * (box[3] - box[1]); break;
            }
            z = dem_sample(d, x, y);
            if (isnan(z))
                continue;
            P->p[3 * P->n] = x;
            P->p[3 * P->n + 1] = y;
            P->p[3 * P->n + 2] = z;
            P->n++;
        }
    }
    return TRS_OK;
}

/* Check every window cell with data that lies in an in-parcel triangle of
 * @p m: |Z_tin - Z_dem| <= tol.  Failing cells are appended to *fail (the
 * worst one per triangle when worst_only).  *maxerr: the largest error
 * seen. */
static int verify(const scene_dem *d, const tin_mesh *m, double tol, int worst_only, uint32_t **fail,
                  size_t *nfail, size_t *cfail, double *maxerr)
{
    double emax = 0;
    for (size_t t = 0; t < m->nt; t++) {
        double gx[3], gy[3], gz[3], det, y0, y1, best = 0;
        uint32_t bi = 0;
        long yy;
        if (m->tri_parcel[t] < 0)
            continue;
        for (int k = 0; k < 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + k];
            work_to_pixel(d, v[0], v[1], &gx[k], &gy[k]);
            gx[k] -= 0.5 + (double)d->c0;
            gy[k] -= 0.5 + (double)d->r0;
            gz[k] = v[2];
        }
        det = (gx[1] - gx[0]) * (gy[2] - gy[0]) - (gy[1] - gy[0]) * (gx[2] - gx[0]);
        if (!(fabs(det) > 1e-300))
            continue;
        y0 = fmax(0, ceil(fmin(gy[0], fmin(gy[1], gy[2])) - 1e-9));
        y1 = fmin((double)d->ch - 1, floor(fmax(gy[0], fmax(gy[1], gy[2])) + 1e-9));
        for (yy = (long)y0; yy <= (long)y1; yy++) {
            double y = (double)yy, xl = INFINITY, xr = -INFINITY;
            long xa, xb;
            for (int k = 0; k < 3; k++) {
                double px = gx[k], py = gy[k], qx = gx[(k + 1) % 3], qy = gy[(k + 1) % 3];
                if (y < fmin(py, qy) - 1e-9 || y > fmax(py, qy) + 1e-9)
                    continue;
                if (fabs(qy - py) < 1e-12) {
                    xl = fmin(xl, fmin(px, qx));
                    xr = fmax(xr, fmax(px, qx));
                } else {
                    double f = (y - py) / (qy - py), xi;
                    f = f < 0 ? 0 : (f > 1 ? 1 : f);
                    xi = px + f * (qx - px);
                    xl = fmin(xl, xi);
                    xr = fmax(xr, xi);
                }
            }
            if (!(xl <= xr))
                continue;
            xa = (long)fmax(0, ceil(xl - 1e-9));
            xb = (long)fmin((double)d->cw - 1, floor(xr + 1e-9));
            for (long x = xa; x <= xb; x++) {
                float zd = d->z[(d->r0 + (size_t)yy) * d->w + d->c0 + (size_t)x];
                double l1, l2, zt, e;
                if (isnan(zd))
                    continue;
                l1 = (((double)x - gx[0]) * (gy[2] - gy[0]) - (y - gy[0]) * (gx[2] - gx[0])) / det;
                l2 = ((gx[1] - gx[0]) * (y - gy[0]) - (gy[1] - gy[0]) * ((double)x - gx[0])) / det;
                zt = gz[0] + l1 * (gz[1] - gz[0]) + l2 * (gz[2] - gz[0]);
                e = fabs(zt - (double)zd);
                if (e > emax)
                    emax = e;
                if (e > tol) {
                    uint32_t gi = (uint32_t)((size_t)yy * d->cw + (size_t)x);
                    if (worst_only) {
                        if (e > best) {
                            best = e;
                            bi = gi;
                        }
                    } else if (push_u32(fail, nfail, cfail, gi)) {
                        return -1;
                    }
                }
            }
        }
        if (worst_only && best > tol && push_u32(fail, nfail, cfail, bi))
            return -1;
    }
    *maxerr = emax;
    return 0;
}

/** Progress of dem_build_tin's rounds (see there): the share of a round's
 *  range its build takes, round 0's share of what follows the
 *  simplification, and the extra rounds expected. */
#define DEM_PROGRESS_BUILD 0.6
#define DEM_PROGRESS_ROUND0 0.3
#define DEM_PROGRESS_ROUNDS 4

/* The warnings of dem_build_tin's rounds: those of a round whose TIN is
 * built again are dropped, the final round's reach the context's log after
 * it (each round warned: the same "parcels lie partly outside the DEM" line
 * came two to six times).  Kept as NUL-separated lines; a line that does not
 * fit in memory goes to the log at once. */
typedef struct dem_log {
    trs_log_fn log;
    void *user;
    char *text;
    size_t n, cap;
} dem_log;

static void dem_log_keep(const char *msg, void *user)
{
    dem_log *l = user;
    size_t k = strlen(msg) + 1;
    if (l->n + k > l->cap) {
        size_t cap = TRS_MAX(2 * l->cap, l->n + k + 256);
        char *p = trs_realloc(l->text, cap);
        if (!p) {
            l->log(msg, l->user);
            return;
        }
        l->text = p;
        l->cap = cap;
    }
    memcpy(l->text + l->n, msg, k);
    l->n += k;
}

int dem_build_tin(trs_ctx *ctx, trs_scene *s, tin_input *in, const trs_tin_opts *o, trs_progress *prog,
                  tin_mesh **out)
{
    dem_log L = {NULL, NULL, NULL, 0, 0};
    scene_dem *d = s->dem;
    size_t nw = d->cw * d->ch, r, nfail = 0, cfail = 0;
    float *zw = NULL, *zf = NULL;
    uint8_t *used = NULL;
    uint32_t *fail = NULL;
    demsimp_result R;
    dem_pts P = {NULL, 0, 0};
    tin_mesh *m = NULL;
    double tol = o->dem_tolerance > 0 ? o->dem_tolerance : TRS_DEM_TOLERANCE_DEFAULT, emax = 0;
    int rc = TRS_OK, gaps = 0, round;
    double lo;
    trs_progress sub;
    memset(&R, 0, sizeof R);
    *out = NULL;
    /* No zfunc: vertices that are not DEM cells (parcel vertices, Steiner
     * vertices) take Z linearly on the simplified terrain, so every triangle
     * lies in one terrain facet and is no steeper than it.  The DEM's
     * bilinear Z there (tried first) made slivers between close boundary
     * vertices up to 14 degrees steep on 3 degree land. */
    in->zfunc = NULL;
    in->zuser = NULL;
    in->src_kind = TIN_SRC_DEM;
    zw = trs_mallocarray(nw, sizeof *zw);
    used = trs_calloc(nw, 1);
    if (!zw || !used)
        goto nomem;
    for (r = 0; r < d->ch; r++) {
        memcpy(zw + r * d->cw, d->z + (d->r0 + r) * d->w + d->c0, d->cw * sizeof *zw);
        for (size_t c = 0; c < d->cw && !gaps; c++)
            gaps = isnan(zw[r * d->cw + c]);
    }
    if ((rc = trs_progress_report(ctx, prog, 0.0, "tin: DEM")))
        goto done;
    if (gaps) {
        zf = trs_mallocarray(nw, sizeof *zf);
        if (!zf || demsimp_fill(zw, d->cw, d->ch, zf))
            goto nomem;
    }
    rc = demsimp_run(ctx, zw, gaps ? zf : zw, d->cw, d->ch, tol, d->max_vertices, &R);
    trs_mfree(zf);
    zf = NULL;
    trs_mfree(zw);
    zw = NULL;
    if (rc)
        goto done;
    if (R.capped)
        trs_warn(ctx,
                 "DEM: the vertex cap (%zu) stopped the simplification at a vertical error of %.3g m, above the "
                 "tolerance %.3g m",
                 d->max_vertices, R.max_error, tol);
    if ((rc = trs_progress_report(ctx, prog, 0.3, "tin: DEM")))
        goto done;
    if (pts_reserve(&P, s->npoints + R.npts))
        goto nomem;
    if (s->npoints)
        memcpy(P.p, s->pts, s->npoints * 3 * sizeof(double));
    P.n = s->npoints;
    if ((rc = add_cells(ctx, s, d, R.idx, R.npts, used, &P)))
        goto done;
    demsimp_result_free(&R);
    if (d->reproject || d->gt[2] != 0 || d->gt[4] != 0) {
        if ((rc = add_frame(ctx, s, d, s->npoints, &P)))
            goto done;
    }
    /* progress: the simplification took [0, 0.3]; each round is a full
     * build (DEM_PROGRESS_BUILD of its range) and a check of every cell
     * (the rest); round 0 gets DEM_PROGRESS_ROUND0 of what is left, later
     * rounds share what remains as if DEM_PROGRESS_ROUNDS more came
     * (measured on generated land: 1 to 5 extra rounds, each about as long
     * as round 0 without the simplification) */
    lo = 0.3;
    if (ctx->log) {
        L.log = ctx->log;
        L.user = ctx->log_user;
        ctx->log = dem_log_keep;
        ctx->log_user = &L;
    }
    for (round = 0;; round++) {
        size_t before = P.n;
        L.n = 0; /* the previous round's TIN is built again: its warnings go */
        double hi = round == 0 ? lo + DEM_PROGRESS_ROUND0 * (1.0 - lo)
                               : lo + (1.0 - lo) / TRS_MAX(2.0, (double)(DEM_PROGRESS_ROUNDS + 1 - round));
        in->pts = P.p;
        in->npts = P.n;
        sub = trs_progress_sub(prog, lo, lo + DEM_PROGRESS_BUILD * (hi - lo));
        if (round && (rc = trs_progress_report(ctx, prog, lo, "tin: DEM check")))
            goto done;
        if ((rc = tin_build(ctx, in, o, &sub, &m)))
            goto done;
        if ((rc = trs_progress_report(ctx, prog, lo + DEM_PROGRESS_BUILD * (hi - lo), "tin: DEM check")))
            goto done;
        nfail = 0;
        if (verify(d, m, tol, round < DEM_VERIFY_WORST_ROUNDS, &fail, &nfail, &cfail, &emax))
            goto nomem;
        if ((rc = trs_progress_report(ctx, prog, hi, "tin: DEM check")))
            goto done;
        lo = hi;
        if (!nfail)
            break;
        if (round + 1 < DEM_VERIFY_ROUNDS) {
            if ((rc = add_cells(ctx, s, d, fail, nfail, used, &P)))
                goto done;
        }
        if (round + 1 >= DEM_VERIFY_ROUNDS || P.n == before) {
            trs_warn(ctx,
                     "DEM: %zu cell centre(s) inside the parcels are still up to %.3g m from the TIN (tolerance "
                     "%.3g m) after %d rounds of added cells",
                     nfail, emax, tol, round + 1);
            break;
        }
        tin_mesh_destroy(m);
        m = NULL;
    }
    *out = m;
    m = NULL;
    goto done;
nomem:
    rc = trs_err(ctx, TRS_ERR_NOMEM, "DEM: out of memory (%zux%zu cells under the parcels)", d->cw, d->ch);
done:
    if (L.log) {
        ctx->log = L.log;
        ctx->log_user = L.user;
        for (size_t k = 0; k < L.n; k += strlen(L.text + k) + 1)
            L.log(L.text + k, L.user);
        trs_mfree(L.text);
    }
    tin_mesh_destroy(m);
    trs_mfree(zw);
    trs_mfree(zf);
    trs_mfree(used);
    trs_mfree(fail);
    trs_mfree(P.p);
    demsimp_result_free(&R);
    in->pts = NULL;
    in->npts = 0;
    return rc;
}
