/* vis.h - primary visibility of a pinhole frame by rasterisation (vis.c):
 * which triangle is nearest at each sample position of the renderer's
 * sample grid, decided over the screen band by band instead of per ray in
 * the BVH.  Plain arrays only.  GPL-2.0-or-later. */
#ifndef TRS_VIS_H
#define TRS_VIS_H

#include "trs_internal.h"
#include "raycast.h"

/** Grid pixels per band side (the renderer's tile): a band is one row of
 *  tiles, the fallback cells are the tiles. */
#define VIS_CELL 16

/** Memory for the visibility pass kept between frames (a render cache's:
 *  the projections, boxes and bins of its last planned frame, so that the
 *  next frame reuses the pages instead of faulting fresh ones in). */
typedef struct vis_scratch {
    void *mem[4];
    size_t cap[4];
} vis_scratch;
void vis_scratch_free(vis_scratch *sc);

/** A frame's visibility plan: each vertex projected once, the triangles in
 *  front of the camera binned to the bands of VIS_CELL grid rows their
 *  sample rows touch (ascending index in each band), and the cells a
 *  triangle crossing the camera plane may cover (their samples go to the
 *  BVH).  Samples are the renderer's: column c = gx * n + sx at film x
 *  ((gx - gx % step) + (gx % step + off[sx])) * scale, rows the same.
 *  Memory: 24 bytes per vertex, 16 per triangle (while planning) and 20
 *  per (triangle, band) pair, plus 16 per sample column, 20 per sample row
 *  and 8 per band for each of at most 64 chunks of triangles binned in
 *  parallel; a band buffer (per worker) 12 bytes per sample of VIS_CELL grid
 *  rows. */
typedef struct vis_plan {
    const struct render_cache *rc;
    const int32_t *tri;
    vis_scratch *sc;      /* where p, band_tris, band_box live (NULL: own) */
    int ncol, nrow, n, nband, ncx, ncy;
    double cn;            /* sample columns per film unit (n / scale) */
    int periodic;         /* sample g * n + s at (g + off[s]) * scale exactly, scale a power of 2: sample_box by formula */
    double scale, iscale, offd[4]; /* scale, 1 / scale, off[] */
    int ngx, ngy;         /* grid pixels across, down */
    struct vis_pt *p;     /* per vertex */
    double *xs, *ys;      /* film position of each sample column, row (xs[-1] -inf, xs[ncol] +inf; ys the same) */
    size_t *band_start;   /* nband + 1 */
    int32_t *band_tris;
    int64_t *band_box;    /* per entry: its triangle's sample columns c0 | c1 << 32, rows r0 | r1 << 32 */
    uint8_t *fallback;    /* ncx * ncy */
} vis_plan;

/** The samples of one band (a worker's buffer, reused band after band):
 *  the nearest triangle per sample of rows [row0, row0 + nrow). */
typedef struct vis_band {
    int row0, nrow, ncol;
    int32_t *tri;         /* nrow * ncol, -1: none */
    double *w;            /* 1 / depth of the kept triangle */
} vis_band;

/** Plan the frame of pinhole camera @p cam over a gw x gh grid (@p scale
 *  film pixels per grid pixel, n x n samples per grid pixel at offsets
 *  @p off, groups of @p step pixels).  *out NULL (and TRS_OK) for a frame
 *  the pass does not take: orthographic, sample positions not ascending
 *  with their index, or a triangle through the camera's own position.
 *  Projection and boxes on @p nthreads threads (the plan does not depend
 *  on it).  @p sc: scratch memory the plan uses until vis_plan_destroy
 *  (one plan at a time), or NULL.  TRS_ERR_NOMEM. */
int vis_plan_build(trs_ctx *ctx, const struct render_cache *rc, const int32_t *tri, const cam_frame *cam, int gw,
                   int gh, int scale, int n, const float off[4], int step, int nthreads, vis_scratch *sc,
                   vis_plan **out);
void vis_plan_destroy(vis_plan *v);
/** The first sample column of @p v (@p rows nonzero: row) whose film
 *  position is >= @p x (the count of those before it), and the last whose
 *  position is <= @p x (-1: none): the searches of the plan's boxes. */
int vis_first_sample(const vis_plan *v, int rows, double x);
int vis_last_sample(const vis_plan *v, int rows, double x);
/** The share of the mesh's vertices in front of pinhole camera @p cam and
 *  on its film (every VIS_VIEW_STRIDE-th vertex: about 0.2 ms per million
 *  vertices), an estimate of the share of the triangles the pass would
 *  draw; 1 for an orthographic camera or a mesh without vertices. */
double vis_view_fraction(const struct render_cache *rc, const cam_frame *cam);
/** A band buffer for @p v (0 or TRS_ERR_NOMEM); vis_band_free releases it. */
int vis_band_alloc(const vis_plan *v, vis_band *b);
void vis_band_free(vis_band *b);
/** Rasterise band @p band of @p v into @p b: each sample keeps the
 *  triangle whose plane is nearest along its ray (ties: the lower index,
 *  as the BVH), coverage by edge functions in double on the projected
 *  corners, evaluated the same way for both triangles of a shared edge (no
 *  sample falls between them).  Boxes of VIS_SPAN_MIN sample columns and
 *  more are drawn over each row's span: found from the edges' crossings and
 *  checked with the same edge functions (monotone along a row as
 *  evaluated), so the samples kept are those a test of every sample keeps. */
void vis_band_raster(const vis_plan *v, int band, vis_band *b);

/** Nonzero if grid pixel (gx, gy)'s cell must go to the BVH. */
static inline int vis_fallback(const vis_plan *v, int gx, int gy)
{
    return v->fallback[(size_t)(gy / VIS_CELL) * (size_t)v->ncx + (size_t)(gx / VIS_CELL)];
}
/** The triangle kept at sample column @p c, row @p r of band @p b (-1: none). */
static inline int32_t vis_at(const vis_band *b, int c, int r)
{
    return b->tri[(size_t)(r - b->row0) * (size_t)b->ncol + (size_t)c];
}

#endif
