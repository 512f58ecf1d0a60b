/* bvh.c - 4-wide BVH over triangles: binned SAH build (Wald 2007, "On fast
 * construction of SAH-based bounding volume hierarchies"), collapsed to a
 * 4-wide tree (Dammertz et al. 2008, "Shallow bounding volume hierarchies
 * for fast SIMD ray tracing of incoherent rays"), traversed one ray at a
 * time with SSE, four triangles per SSE test with the watertight
 * ray-triangle intersection of Woop, Benthin and Wald 2013 ("Watertight
 * ray/triangle intersection", JCGT 2(1)); box tests made conservative as in
 * Ize 2013 ("Robust BVH ray traversal").
 *
 * The build is deterministic: the tree depends on the triangles only, not on
 * the thread count.  Top levels are split level by level (the nodes of a
 * level in parallel, or one node with its binning spread over threads);
 * below BVH_TASK_PRIMS triangles (or 1/BVH_TASK_SPLIT of all), subtrees are
 * independent tasks built in parallel, largest first.  The 4-wide tree is written in
 * preorder, its lower subtrees by parallel jobs at precounted offsets (on
 * one thread: in one pass).  The large buffers ask for transparent huge
 * pages, and the leaf blocks are written over the triangle boxes' buffer:
 * first-touch page faults were a fifth of the build.
 * The triangles' boxes are kept in build order (each with its index) and
 * moved by the partitions, so that binning and partitioning stream through
 * memory instead of gathering through an index array.
 * Shortcuts that give the same tree as the plain binned SAH: leaves of at
 * most BVH_LEAF_MAX triangles without a SAH test, splits of small nodes
 * swept over their occupied bins only, empty bins never evaluated.
 * GPL-2.0-or-later. */
#include "bvh.h"

#include <float.h>
#include <math.h>
#include <smmintrin.h>
#include <string.h>

/** SAH bins per axis. */
#define BVH_BINS 16
/** Relative cost of visiting a node vs. testing one block of 4 triangles. */
#define BVH_COST_TRAV 1.0f
#define BVH_COST_BLOCK 1.0f
/** Subtrees with at most this many triangles, or at most 1/BVH_TASK_SPLIT of
 *  all, are built as parallel tasks (largest first).  Where the task phase
 *  starts does not change the tree, only the balance between threads. */
#define BVH_TASK_PRIMS 8192
#define BVH_TASK_SPLIT 32
/** Leaves of at most BVH_LEAF_MAX triangles are made without a SAH test when
 *  their box coordinates are within this magnitude: for finite areas the
 *  test (node cost + split cost >= one block's cost) always holds. */
#define BVH_LEAF_SAFE 1e18f
/** Nodes with more triangles than this bin in parallel chunks. */
#define BVH_PAR_BIN_PRIMS 65536
/** Chunk of triangles per parallel binning job. */
#define BVH_BIN_CHUNK 16384
/** Nodes of fewer triangles than this bin with one set of bins, larger ones
 *  with two (even and odd positions, bin_range). */
#define BVH_BIN_PAIRS_MIN 128
/** Nodes of at most this many triangles (<= BVH_BINS) find their split over
 *  their non-empty bins only (the same split as the full sweep). */
#define BVH_SMALL_PRIMS 16
/** Binary depth after which splits become index medians (bounds depth). */
#define BVH_MAX_SAH_DEPTH 48
/** The triangle boxes' buffer is made large enough for the leaf blocks of
 *  leaves of this many triangles on average (most meshes: close to
 *  BVH_LEAF_MAX), so that the blocks are written over the boxes' pages,
 *  already mapped (fresh pages cost their faults and zeroing: 80 MB at 2M
 *  triangles); a tree with more leaves gets a buffer of its own. */
#define BVH_BLOCK_RESERVE 3
/** Traversal stack entries (4-wide: at most 3 per level). */
#define BVH_STACK 512

/* ---- build ------------------------------------------------------------- */

/* Triangle bounds are kept as 4-float boxes (x, y, z, pad) so that binning
 * runs on SSE registers; centroids are used doubled (lo + hi) throughout. */

typedef struct bnode {
    float lo[3], hi[3];
    int32_t a;     /* inner: left child; leaf: first index into idx */
    int32_t b;     /* inner: right child; leaf: -count */
} bnode;

typedef struct bbin {
    _Alignas(16) float lo[4];
    float hi[4];
    int32_t n;
    int32_t pad[3]; /* 48 bytes: a bin never straddles a cache line */
} bbin;

typedef struct btask {
    size_t start, n;
    int32_t node;
    int depth;
    float clo[4], chi[4];
} btask;

typedef struct bbuild {
    float *ref;                  /* 8 per triangle, in build order: box lo x y z, triangle
                                  * index (int32 bits), box hi x y z, 0 (bref_*) */
    int32_t *idx;                /* triangle indices in ref's order (emission) */
    bnode *nodes;                /* 2*nt task slots, then top nodes */
    size_t nt;
    size_t task_prims;           /* top phase: nodes this small become tasks */
    size_t ntop, captop;         /* top nodes at nodes[2*nt + k] */
    btask *tasks;
    size_t ntasks, captasks;
    size_t *order;               /* task indices, largest task first */
    int nthreads;
    int nomem;
    int32_t bump;                /* one thread: the tasks' next node slot */
    /* parallel binning scratch */
    bbin (*chunkbins)[3][BVH_BINS];
    size_t nchunks;
    size_t bin_start;
    __m128 bin_cmin, bin_scale;
} bbuild;

/* A triangle's box in the build order: lo (w: its index's bits), hi (w 0). */
static inline __m128 bref_lo(const float *ref, size_t i) { return _mm_loadu_ps(ref + 8 * i); }
static inline __m128 bref_hi(const float *ref, size_t i) { return _mm_loadu_ps(ref + 8 * i + 4); }
static inline int32_t bref_id(const float *ref, size_t i)
{
    int32_t t;
    memcpy(&t, ref + 8 * i + 3, sizeof t);
    return t;
}
/* Doubled centroid, lanes x y z (w 0: never the index's bits in arithmetic). */
static inline __m128 bref_c2(__m128 lo, __m128 hi) { return _mm_blend_ps(_mm_add_ps(lo, hi), _mm_setzero_ps(), 8); }

static float box_area(const float lo[3], const float hi[3])
{
    float dx = hi[0] - lo[0], dy = hi[1] - lo[1], dz = hi[2] - lo[2];
    if (dx < 0 || dy < 0 || dz < 0)
        return 0.0f;
    return 2.0f * (dx * dy + dy * dz + dz * dx);
}

/* box_area of an SSE box (lanes x, y, z; w ignored), the same float
 * operations in the same order: bit-identical. */
static inline float area4(__m128 lo, __m128 hi)
{
    __m128 d = _mm_sub_ps(hi, lo);
    __m128 p = _mm_mul_ps(d, _mm_shuffle_ps(d, d, _MM_SHUFFLE(3, 0, 2, 1))); /* dx dy, dy dz, dz dx */
    __m128 s;
    if (_mm_movemask_ps(_mm_cmplt_ps(d, _mm_setzero_ps())) & 7)
        return 0.0f;
    s = _mm_add_ss(_mm_add_ss(p, _mm_shuffle_ps(p, p, _MM_SHUFFLE(1, 1, 1, 1))), _mm_movehl_ps(p, p));
    return 2.0f * _mm_cvtss_f32(s);
}

/* n >= 0 */
static float blocks_of(int32_t n) { return (float)((uint32_t)(n + BVH_LEAF_MAX - 1) / BVH_LEAF_MAX); }

static void bins_clear(bbin bins[3][BVH_BINS])
{
    int k, j;
    for (k = 0; k < 3; k++)
        for (j = 0; j < BVH_BINS; j++) {
            _mm_storeu_ps(bins[k][j].lo, _mm_set1_ps(FLT_MAX));
            _mm_storeu_ps(bins[k][j].hi, _mm_set1_ps(-FLT_MAX));
            bins[k][j].n = 0;
        }
}

/* Bin index per axis of a doubled centroid (the one formula used by both
 * binning and partitioning, so that they agree exactly). */
static inline __m128i bin_of(__m128 c2, __m128 cmin, __m128 scale)
{
    __m128i b = _mm_cvttps_epi32(_mm_mul_ps(_mm_sub_ps(c2, cmin), scale));
    return _mm_min_epi32(_mm_max_epi32(b, _mm_setzero_si128()), _mm_set1_epi32(BVH_BINS - 1));
}

static void bin_merge(bbin *d, const bbin *s)
{
    d->n += s->n;
    _mm_storeu_ps(d->lo, _mm_min_ps(_mm_loadu_ps(d->lo), _mm_loadu_ps(s->lo)));
    _mm_storeu_ps(d->hi, _mm_max_ps(_mm_loadu_ps(d->hi), _mm_loadu_ps(s->hi)));
}

/* Bin idx[b, e) on all three axes (an axis of zero extent has scale 0: its
 * triangles all land in bin 0 and find_split ignores it). */
static void bin_range(const bbuild *bb, size_t b, size_t e, bbin bins[3][BVH_BINS], __m128 cmin,
                      __m128 scale)
{
    /* locals: the bin stores cannot then alias the build's pointers.  Two
     * sets of bins, for even and odd positions, merged at the end (min, max
     * and counts: the same bins exactly): neighbouring triangles mostly
     * fall in the same bins, and one set would chain every update on the
     * previous one's store. */
    const float *ref = bb->ref;
    bbin odd[3][BVH_BINS];
    bbin *e0 = bins[0], *e1 = bins[1], *e2 = bins[2], *o0 = odd[0], *o1 = odd[1], *o2 = odd[2];
    size_t i;
    int k, j;
    bins_clear(bins);
    if (e - b < BVH_BIN_PAIRS_MIN)
        o0 = e0, o1 = e1, o2 = e2; /* one set: clearing and merging a second costs more */
    else
        bins_clear(odd);
#define BIN_ADD(bn, l, h)                                                                                          \
    do {                                                                                                           \
        (bn)->n++;                                                                                                 \
        _mm_storeu_ps((bn)->lo, _mm_min_ps(_mm_loadu_ps((bn)->lo), (l)));                                          \
        _mm_storeu_ps((bn)->hi, _mm_max_ps(_mm_loadu_ps((bn)->hi), (h)));                                          \
    } while (0)
    for (i = b; i + 1 < e; i += 2) {
        __m128 lo = bref_lo(ref, i), hi = bref_hi(ref, i), lo2 = bref_lo(ref, i + 1), hi2 = bref_hi(ref, i + 1);
        __m128i bi = bin_of(bref_c2(lo, hi), cmin, scale), bj = bin_of(bref_c2(lo2, hi2), cmin, scale);
        BIN_ADD(e0 + (uint32_t)_mm_cvtsi128_si32(bi), lo, hi);
        BIN_ADD(o0 + (uint32_t)_mm_cvtsi128_si32(bj), lo2, hi2);
        BIN_ADD(e1 + (uint32_t)_mm_extract_epi32(bi, 1), lo, hi);
        BIN_ADD(o1 + (uint32_t)_mm_extract_epi32(bj, 1), lo2, hi2);
        BIN_ADD(e2 + (uint32_t)_mm_extract_epi32(bi, 2), lo, hi);
        BIN_ADD(o2 + (uint32_t)_mm_extract_epi32(bj, 2), lo2, hi2);
    }
    if (i < e) {
        __m128 lo = bref_lo(ref, i), hi = bref_hi(ref, i);
        __m128i bi = bin_of(bref_c2(lo, hi), cmin, scale);
        BIN_ADD(e0 + (uint32_t)_mm_cvtsi128_si32(bi), lo, hi);
        BIN_ADD(e1 + (uint32_t)_mm_extract_epi32(bi, 1), lo, hi);
        BIN_ADD(e2 + (uint32_t)_mm_extract_epi32(bi, 2), lo, hi);
    }
#undef BIN_ADD
    if (o0 != e0)
        for (k = 0; k < 3; k++)
            for (j = 0; j < BVH_BINS; j++)
                if (odd[k][j].n)
                    bin_merge(&bins[k][j], &odd[k][j]);
}

static void bin_chunk_job(void *user, size_t begin, size_t end, int worker)
{
    bbuild *bb = user;
    size_t c;
    TRS_UNUSED(worker);
    for (c = begin; c < end; c++) {
        size_t b = bb->bin_start + c * BVH_BIN_CHUNK;
        bin_range(bb, b, b + BVH_BIN_CHUNK, bb->chunkbins[c], bb->bin_cmin, bb->bin_scale);
    }
}

/* Bounds and doubled-centroid bounds of idx[start, start+n). */
static void range_bounds(const bbuild *bb, size_t start, size_t n, float lo[4], float hi[4],
                         float clo[4], float chi[4])
{
    size_t i;
    __m128 l = _mm_set1_ps(FLT_MAX), h = _mm_set1_ps(-FLT_MAX), cl = l, ch = h;
    for (i = start; i < start + n; i++) {
        __m128 a = bref_lo(bb->ref, i), b = bref_hi(bb->ref, i), c = bref_c2(a, b);
        l = _mm_min_ps(l, a);
        h = _mm_max_ps(h, b);
        cl = _mm_min_ps(cl, c);
        ch = _mm_max_ps(ch, c);
    }
    _mm_storeu_ps(lo, l);
    _mm_storeu_ps(hi, h);
    _mm_storeu_ps(clo, cl);
    _mm_storeu_ps(chi, ch);
}

typedef struct bsplit {
    int axis, bin;        /* axis -1: no SAH split */
    float cost;
    float llo[4], lhi[4], rlo[4], rhi[4];
    __m128 cmin, scale;   /* binning, for the partition */
} bsplit;

/* The split's child boxes: unions of the occupied bins (bit j of
 * @p occupied) before and from sp->bin on the split axis. */
static void split_boxes(const bbin bins[BVH_BINS], uint32_t occupied, bsplit *sp)
{
    __m128 ll = _mm_set1_ps(FLT_MAX), lh = _mm_set1_ps(-FLT_MAX), rl = ll, rh = lh;
    int j;
    for (j = 0; j < BVH_BINS; j++) {
        const bbin *bn = &bins[j];
        if (!(occupied >> j & 1u))
            continue;
        if (j < sp->bin) {
            ll = _mm_min_ps(ll, _mm_loadu_ps(bn->lo));
            lh = _mm_max_ps(lh, _mm_loadu_ps(bn->hi));
        } else {
            rl = _mm_min_ps(rl, _mm_loadu_ps(bn->lo));
            rh = _mm_max_ps(rh, _mm_loadu_ps(bn->hi));
        }
    }
    _mm_storeu_ps(sp->llo, ll);
    _mm_storeu_ps(sp->lhi, lh);
    _mm_storeu_ps(sp->rlo, rl);
    _mm_storeu_ps(sp->rhi, rh);
}

/* find_split for a node of at most BVH_SMALL_PRIMS triangles, all of whose
 * box coordinates are below BVH_LEAF_SAFE in magnitude (else 0, nothing
 * done): bins are filled and swept only where non-empty.  With finite boxes
 * an empty bin leaves a union unchanged, and a split after an empty bin is
 * skipped by find_split too: the same candidates in the same order, the same
 * float costs, the same split. */
static int split_small(const bbuild *bb, size_t start, size_t n, const int ok[3], bsplit *sp)
{
    bbin bins[3][BVH_BINS];
    unsigned mask[3] = {0, 0, 0}, mk; /* mask[k]: the occupied bins of axis k */
    const float *ref = bb->ref;
    const __m128 lim = _mm_set1_ps(BVH_LEAF_SAFE), sign = _mm_set1_ps(-0.0f);
    __m128 good = _mm_castsi128_ps(_mm_set1_epi32(-1));
    size_t i;
    int k;
    /* all bins cleared (cheaper than a mispredicted "first in its bin"
     * branch per triangle and axis) */
    bins_clear(bins);
    for (i = start; i < start + n; i++) {
        __m128 lo = bref_lo(ref, i), hi = bref_hi(ref, i);
        __m128i bv = bin_of(bref_c2(lo, hi), sp->cmin, sp->scale);
        int bi[3];
        good = _mm_and_ps(good, _mm_and_ps(_mm_cmplt_ps(_mm_andnot_ps(sign, lo), lim),
                                           _mm_cmplt_ps(_mm_andnot_ps(sign, hi), lim)));
        bi[0] = _mm_cvtsi128_si32(bv);
        bi[1] = _mm_extract_epi32(bv, 1);
        bi[2] = _mm_extract_epi32(bv, 2);
        for (k = 0; k < 3; k++) {
            bbin *bn = &bins[k][bi[k]];
            mask[k] |= 1u << bi[k];
            bn->n++;
            _mm_storeu_ps(bn->lo, _mm_min_ps(_mm_loadu_ps(bn->lo), lo));
            _mm_storeu_ps(bn->hi, _mm_max_ps(_mm_loadu_ps(bn->hi), hi));
        }
    }
    if ((_mm_movemask_ps(good) & 7) != 7)
        return 0;
    for (k = 0; k < 3; k++) {
        int js[BVH_BINS], m = 0, q;
        float rarea[BVH_BINS];
        int32_t rn[BVH_BINS], an = 0;
        __m128 alo, ahi;
        if (!ok[k])
            continue;
        for (mk = mask[k]; mk; mk &= mk - 1u)
            js[m++] = __builtin_ctz(mk);
        /* rarea[q], rn[q]: the bins js[q..m-1] */
        alo = _mm_set1_ps(FLT_MAX);
        ahi = _mm_set1_ps(-FLT_MAX);
        for (q = m - 1; q > 0; q--) {
            const bbin *bn = &bins[k][js[q]];
            an += bn->n;
            alo = _mm_min_ps(alo, _mm_loadu_ps(bn->lo));
            ahi = _mm_max_ps(ahi, _mm_loadu_ps(bn->hi));
            rarea[q] = area4(alo, ahi);
            rn[q] = an;
        }
        alo = _mm_set1_ps(FLT_MAX);
        ahi = _mm_set1_ps(-FLT_MAX);
        an = 0;
        for (q = 0; q < m - 1; q++) {
            const bbin *bn = &bins[k][js[q]];
            float cost;
            an += bn->n;
            alo = _mm_min_ps(alo, _mm_loadu_ps(bn->lo));
            ahi = _mm_max_ps(ahi, _mm_loadu_ps(bn->hi));
            cost = area4(alo, ahi) * blocks_of(an) + rarea[q + 1] * blocks_of(rn[q + 1]);
            if (cost < sp->cost) {
                sp->cost = cost;
                sp->axis = k;
                sp->bin = js[q] + 1;
            }
        }
    }
    if (sp->axis >= 0)
        split_boxes(bins[sp->axis], mask[sp->axis], sp);
    return 1;
}

/* Find the best SAH split of a node; parallel binning when allowed. */
static void find_split(bbuild *bb, size_t start, size_t n, const float clo[4], const float chi[4],
                       int parallel, bsplit *sp)
{
    bbin bins[3][BVH_BINS];
    int ok[3], k, j;
    float cmin[4] = {0, 0, 0, 0}, scale[4] = {0, 0, 0, 0};
    for (k = 0; k < 3; k++) {
        float ext = chi[k] - clo[k];
        ok[k] = ext > 0.0f;
        cmin[k] = clo[k];
        scale[k] = ok[k] ? (float)BVH_BINS * (1.0f - 1e-6f) / ext : 0.0f;
    }
    sp->axis = -1;
    sp->cost = FLT_MAX;
    sp->cmin = _mm_loadu_ps(cmin);
    sp->scale = _mm_loadu_ps(scale);
    if (!ok[0] && !ok[1] && !ok[2])
        return;
    if (n <= BVH_SMALL_PRIMS && split_small(bb, start, n, ok, sp))
        return;
    if (parallel && n > BVH_PAR_BIN_PRIMS && bb->chunkbins) {
        size_t nch = n / BVH_BIN_CHUNK, c; /* full chunks; the tail below */
        if (nch > bb->nchunks)
            nch = bb->nchunks;
        bb->bin_start = start;
        bb->bin_cmin = sp->cmin;
        bb->bin_scale = sp->scale;
        trs_par_for(bb->nthreads, nch, 1, bin_chunk_job, bb);
        bin_range(bb, start + nch * BVH_BIN_CHUNK, start + n, bins, sp->cmin, sp->scale);
        for (c = 0; c < nch; c++)
            for (k = 0; k < 3; k++)
                for (j = 0; j < BVH_BINS; j++)
                    bin_merge(&bins[k][j], &bb->chunkbins[c][k][j]);
    } else {
        bin_range(bb, start, start + n, bins, sp->cmin, sp->scale);
    }
    for (k = 0; k < 3; k++) {
        /* right side of the split before bin j: count and area of bins j.. */
        float rarea[BVH_BINS];
        int32_t rn[BVH_BINS], an;
        __m128 alo, ahi;
        if (!ok[k])
            continue;
        alo = _mm_set1_ps(FLT_MAX);
        ahi = _mm_set1_ps(-FLT_MAX);
        an = 0;
        for (j = BVH_BINS - 1; j > 0; j--) {
            an += bins[k][j].n;
            alo = _mm_min_ps(alo, _mm_loadu_ps(bins[k][j].lo));
            ahi = _mm_max_ps(ahi, _mm_loadu_ps(bins[k][j].hi));
            rn[j] = an;
            /* only read for a split after a non-empty bin j - 1 */
            if (bins[k][j - 1].n)
                rarea[j] = area4(alo, ahi);
        }
        alo = _mm_set1_ps(FLT_MAX);
        ahi = _mm_set1_ps(-FLT_MAX);
        an = 0;
        /* A split after an empty bin j costs what the split after bin j - 1
         * costs (same sides): it never wins the strict comparison, skipped. */
        for (j = 0; j < BVH_BINS - 1; j++) {
            float cost;
            alo = _mm_min_ps(alo, _mm_loadu_ps(bins[k][j].lo));
            ahi = _mm_max_ps(ahi, _mm_loadu_ps(bins[k][j].hi));
            if (!bins[k][j].n)
                continue;
            an += bins[k][j].n;
            if (rn[j + 1] == 0)
                break; /* nothing on the right from here on */
            cost = area4(alo, ahi) * blocks_of(an) + rarea[j + 1] * blocks_of(rn[j + 1]);
            if (cost < sp->cost) {
                sp->cost = cost;
                sp->axis = k;
                sp->bin = j + 1;
            }
        }
    }
    if (sp->axis < 0)
        return;
    {
        uint32_t occupied = 0;
        for (j = 0; j < BVH_BINS; j++)
            if (bins[sp->axis][j].n)
                occupied |= 1u << j;
        split_boxes(bins[sp->axis], occupied, sp);
    }
}

/* Partition by the split bin; also the doubled-centroid bounds of both sides. */
static size_t partition(bbuild *bb, size_t start, size_t n, const bsplit *sp, float lclo[4],
                        float lchi[4], float rclo[4], float rchi[4])
{
    size_t i = start, j = start + n;
    int k = sp->axis, split = sp->bin;
    float *ref = bb->ref;
    const __m128 cmin = sp->cmin, scale = sp->scale;
    __m128 ll = _mm_set1_ps(FLT_MAX), lh = _mm_set1_ps(-FLT_MAX), rl = ll, rh = lh;
    while (i < j) {
        __m128 lo = bref_lo(ref, i), hi = bref_hi(ref, i), c2 = bref_c2(lo, hi);
        int32_t bi[4];
        _mm_storeu_si128((__m128i *)(void *)bi, bin_of(c2, cmin, scale));
        if (bi[k] < split) {
            ll = _mm_min_ps(ll, c2);
            lh = _mm_max_ps(lh, c2);
            i++;
        } else {
            rl = _mm_min_ps(rl, c2);
            rh = _mm_max_ps(rh, c2);
            j--;
            _mm_storeu_ps(ref + 8 * i, bref_lo(ref, j));
            _mm_storeu_ps(ref + 8 * i + 4, bref_hi(ref, j));
            _mm_storeu_ps(ref + 8 * j, lo);
            _mm_storeu_ps(ref + 8 * j + 4, hi);
        }
    }
    _mm_storeu_ps(lclo, ll);
    _mm_storeu_ps(lchi, lh);
    _mm_storeu_ps(rclo, rl);
    _mm_storeu_ps(rchi, rh);
    return i - start;
}

static int32_t top_alloc(bbuild *bb)
{
    if (bb->ntop == bb->captop) {
        size_t nc = bb->captop ? 2 * bb->captop : 64;
        bnode *nn = trs_reallocarray(bb->nodes, 2 * bb->nt + nc, sizeof *nn);
        if (!nn) {
            bb->nomem = 1;
            return -1;
        }
        bb->nodes = nn;
        bb->captop = nc;
    }
    return (int32_t)(2 * bb->nt + bb->ntop++);
}

static int push_task(bbuild *bb, const btask *t)
{
    if (bb->ntasks == bb->captasks) {
        size_t nc = bb->captasks ? 2 * bb->captasks : 64;
        btask *nt = trs_reallocarray(bb->tasks, nc, sizeof *nt);
        if (!nt) {
            bb->nomem = 1;
            return -1;
        }
        bb->tasks = nt;
        bb->captasks = nc;
    }
    bb->tasks[bb->ntasks++] = *t;
    return 0;
}

/* 1 when all box coordinates of idx[start, start+n) are below
 * BVH_LEAF_SAFE in magnitude (NaN fails): box areas and SAH costs are then
 * finite and a node of at most BVH_LEAF_MAX triangles is always a leaf. */
static int leaf_safe(const bbuild *bb, size_t start, size_t n)
{
    const __m128 lim = _mm_set1_ps(BVH_LEAF_SAFE), sign = _mm_set1_ps(-0.0f);
    __m128 ok = _mm_castsi128_ps(_mm_set1_epi32(-1));
    size_t i;
    for (i = start; i < start + n; i++) {
        __m128 lo = _mm_andnot_ps(sign, bref_lo(bb->ref, i));
        __m128 hi = _mm_andnot_ps(sign, bref_hi(bb->ref, i));
        ok = _mm_and_ps(ok, _mm_and_ps(_mm_cmplt_ps(lo, lim), _mm_cmplt_ps(hi, lim)));
    }
    return (_mm_movemask_ps(ok) & 7) == 7;
}

/* Build the subtree of a task: node @p ni over idx[start, start+n).
 * @p next: the task's node allocator. */
static void build_node(bbuild *bb, int32_t ni, size_t start, size_t n, const float lo[4],
                       const float hi[4], const float clo[4], const float chi[4], int depth,
                       int32_t *next)
{
    bsplit sp;
    size_t nl;
    int32_t ca, cb;
    float area = box_area(lo, hi);
    float lclo[4], lchi[4], rclo[4], rchi[4];
    memcpy(bb->nodes[ni].lo, lo, 3 * sizeof(float));
    memcpy(bb->nodes[ni].hi, hi, 3 * sizeof(float));
    if (n <= BVH_LEAF_MAX && leaf_safe(bb, start, n)) {
        bb->nodes[ni].a = (int32_t)start;
        bb->nodes[ni].b = -(int32_t)n;
        return;
    }
    sp.axis = -1;
    if (depth < BVH_MAX_SAH_DEPTH)
        find_split(bb, start, n, clo, chi, 0, &sp);
    if (n <= BVH_LEAF_MAX &&
        (sp.axis < 0 || BVH_COST_TRAV * area + BVH_COST_BLOCK * sp.cost >=
                            BVH_COST_BLOCK * area * blocks_of((int32_t)n))) {
        bb->nodes[ni].a = (int32_t)start;
        bb->nodes[ni].b = -(int32_t)n;
        return;
    }
    ca = (*next)++;
    cb = (*next)++;
    bb->nodes[ni].a = ca;
    bb->nodes[ni].b = cb;
    if (sp.axis >= 0) {
        nl = partition(bb, start, n, &sp, lclo, lchi, rclo, rchi);
        if (nl == 0 || nl == n) /* cannot happen with consistent binning */
            sp.axis = -1;
    }
    if (sp.axis >= 0) {
        build_node(bb, ca, start, nl, sp.llo, sp.lhi, lclo, lchi, depth + 1, next);
        build_node(bb, cb, start + nl, n - nl, sp.rlo, sp.rhi, rclo, rchi, depth + 1, next);
    } else {
        float l1[4], h1[4], c1[4], d1[4];
        nl = n / 2;
        range_bounds(bb, start, nl, l1, h1, c1, d1);
        build_node(bb, ca, start, nl, l1, h1, c1, d1, depth + 1, next);
        range_bounds(bb, start + nl, n - nl, l1, h1, c1, d1);
        build_node(bb, cb, start + nl, n - nl, l1, h1, c1, d1, depth + 1, next);
    }
}

/* The top phase, level by level: the nodes of one level are split in
 * parallel (each with serial binning) when there are several, else with
 * parallel binning; children get their node slots on the calling thread,
 * and those of at most task_prims triangles become tasks.  Every node is
 * split exactly as build_node splits it (same binning, same in-place
 * partition), so the tree is build_node's; only the top nodes' slots and the
 * tasks' list order differ, and neither reaches the output. */
typedef struct bjob {
    int32_t ni;
    int depth;
    size_t start, n, nl;  /* nl: triangles of the left child, once split */
    float lo[4], hi[4], clo[4], chi[4];
    float c[8][4];        /* children: lo, hi, clo, chi of the left, then the right */
} bjob;

typedef struct btop {
    bbuild *bb;
    bjob *cur;
    int parallel;         /* binning of one node spread over threads */
} btop;

static void top_split(bbuild *bb, bjob *j, int parallel)
{
    bsplit sp;
    size_t n = j->n;
    sp.axis = -1;
    if (j->depth < BVH_MAX_SAH_DEPTH)
        find_split(bb, j->start, n, j->clo, j->chi, parallel, &sp);
    if (sp.axis >= 0) {
        j->nl = partition(bb, j->start, n, &sp, j->c[2], j->c[3], j->c[6], j->c[7]);
        if (j->nl == 0 || j->nl == n) /* cannot happen with consistent binning */
            sp.axis = -1;
    }
    if (sp.axis >= 0) {
        memcpy(j->c[0], sp.llo, sizeof j->c[0]);
        memcpy(j->c[1], sp.lhi, sizeof j->c[1]);
        memcpy(j->c[4], sp.rlo, sizeof j->c[4]);
        memcpy(j->c[5], sp.rhi, sizeof j->c[5]);
    } else {
        j->nl = n / 2;
        range_bounds(bb, j->start, j->nl, j->c[0], j->c[1], j->c[2], j->c[3]);
        range_bounds(bb, j->start + j->nl, n - j->nl, j->c[4], j->c[5], j->c[6], j->c[7]);
    }
}

static void top_job(void *user, size_t begin, size_t end, int worker)
{
    btop *tp = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++)
        top_split(tp->bb, &tp->cur[i], 0);
}

/* Top phase from the root node @p root; 0, or -1 out of memory. */
static int build_top(bbuild *bb, int32_t root, const float lo[4], const float hi[4], const float clo[4],
                     const float chi[4])
{
    /* the nodes of one level have disjoint ranges of more than task_prims
     * triangles each: fewer than nt / task_prims + 1 of them */
    size_t cap = bb->nt / bb->task_prims + 1, ncur = 0, nnext, i;
    bjob *cur = trs_mallocarray(cap, sizeof *cur), *next = trs_mallocarray(cap, sizeof *next);
    btop tp;
    int rc = 0;
    if (!cur || !next) {
        rc = -1;
        goto done;
    }
    memcpy(bb->nodes[root].lo, lo, 3 * sizeof(float));
    memcpy(bb->nodes[root].hi, hi, 3 * sizeof(float));
    if (bb->nt <= bb->task_prims) {
        btask t;
        t.start = 0;
        t.n = bb->nt;
        t.node = root;
        t.depth = 0;
        memcpy(t.clo, clo, sizeof t.clo);
        memcpy(t.chi, chi, sizeof t.chi);
        rc = push_task(bb, &t);
        goto done;
    }
    cur[0].ni = root;
    cur[0].depth = 0;
    cur[0].start = 0;
    cur[0].n = bb->nt;
    memcpy(cur[0].lo, lo, sizeof cur[0].lo);
    memcpy(cur[0].hi, hi, sizeof cur[0].hi);
    memcpy(cur[0].clo, clo, sizeof cur[0].clo);
    memcpy(cur[0].chi, chi, sizeof cur[0].chi);
    ncur = 1;
    while (ncur > 0) {
        if (ncur > 1 && bb->nthreads > 1) {
            tp.bb = bb;
            tp.cur = cur;
            tp.parallel = 0;
            trs_par_for(bb->nthreads, ncur, 1, top_job, &tp);
        } else {
            for (i = 0; i < ncur; i++)
                top_split(bb, &cur[i], 1);
        }
        nnext = 0;
        for (i = 0; i < ncur; i++) {
            const bjob *j = &cur[i];
            int32_t kid[2];
            int s;
            kid[0] = top_alloc(bb);
            kid[1] = top_alloc(bb);
            if (kid[0] < 0 || kid[1] < 0) {
                rc = -1;
                goto done;
            }
            bb->nodes[j->ni].a = kid[0];
            bb->nodes[j->ni].b = kid[1];
            for (s = 0; s < 2; s++) {
                size_t cs = s ? j->start + j->nl : j->start, cn = s ? j->n - j->nl : j->nl;
                const float(*c)[4] = j->c + 4 * s;
                memcpy(bb->nodes[kid[s]].lo, c[0], 3 * sizeof(float));
                memcpy(bb->nodes[kid[s]].hi, c[1], 3 * sizeof(float));
                if (cn <= bb->task_prims) {
                    btask t;
                    t.start = cs;
                    t.n = cn;
                    t.node = kid[s];
                    t.depth = j->depth + 1;
                    memcpy(t.clo, c[2], sizeof t.clo);
                    memcpy(t.chi, c[3], sizeof t.chi);
                    if (push_task(bb, &t) < 0) {
                        rc = -1;
                        goto done;
                    }
                } else {
                    bjob *nj = &next[nnext++];
                    nj->ni = kid[s];
                    nj->depth = j->depth + 1;
                    nj->start = cs;
                    nj->n = cn;
                    memcpy(nj->lo, c[0], sizeof nj->lo);
                    memcpy(nj->hi, c[1], sizeof nj->hi);
                    memcpy(nj->clo, c[2], sizeof nj->clo);
                    memcpy(nj->chi, c[3], sizeof nj->chi);
                }
            }
        }
        {
            bjob *t = cur;
            cur = next;
            next = t;
            ncur = nnext;
        }
    }
done:
    trs_mfree(cur);
    trs_mfree(next);
    return rc;
}

static void task_job(void *user, size_t begin, size_t end, int worker)
{
    bbuild *bb = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++) {
        btask *t = &bb->tasks[bb->order[i]];
        /* a task of n triangles uses at most 2n - 1 slots: from 2 start
         * they never meet another task's; on one thread the tasks run in
         * turn and take their slots one after the other (fewer pages
         * touched; slot numbers do not reach the output) */
        int32_t next = bb->nthreads == 1 ? bb->bump : (int32_t)(2 * t->start);
        float lo[4] = {0, 0, 0, 0}, hi[4] = {0, 0, 0, 0};
        memcpy(lo, bb->nodes[t->node].lo, 3 * sizeof(float));
        memcpy(hi, bb->nodes[t->node].hi, 3 * sizeof(float));
        build_node(bb, t->node, t->start, t->n, lo, hi, t->clo, t->chi, t->depth, &next);
        if (bb->nthreads == 1)
            bb->bump = next;
    }
}

/* Order the tasks largest first (ties by index: any order gives the same
 * tree, this one balances the threads). */
static int order_tasks(bbuild *bb)
{
    size_t i, j;
    bb->order = trs_mallocarray(bb->ntasks ? bb->ntasks : 1, sizeof *bb->order);
    if (!bb->order)
        return -1;
    for (i = 0; i < bb->ntasks; i++) {
        size_t v = i, vn = bb->tasks[i].n;
        for (j = i; j > 0 && bb->tasks[bb->order[j - 1]].n < vn; j--)
            bb->order[j] = bb->order[j - 1];
        bb->order[j] = v;
    }
    return 0;
}

static int is_leaf(const bnode *n) { return n->b < 0; }

static void count_nodes(const bnode *nodes, int32_t ni, size_t *inner, size_t *leaves)
{
    while (!is_leaf(&nodes[ni])) {
        (*inner)++;
        count_nodes(nodes, nodes[ni].a, inner, leaves);
        ni = nodes[ni].b;
    }
    (*leaves)++;
}

/* Emission of the 4-wide tree, in preorder (a node, then its children's
 * subtrees in order; blocks in the order their leaves are met).  The top
 * nodes are emitted on the calling thread; the subtrees below that lie in
 * the task phase's nodes are counted, placed where the serial preorder puts
 * them, and emitted in parallel: the same arrays, byte for byte. */
typedef struct bemit {
    const bbuild *bb;
    const float *vtx;
    const int32_t *tri;
    bvh *out;
    size_t nn, nb; /* next node and block index of this emitter */
} bemit;

/* A subtree emitted by a parallel job. */
typedef struct bdefer {
    int32_t bi;    /* its binary root */
    size_t nn, nb; /* its node and block counts, then its first node and block */
} bdefer;

typedef struct bemitall {
    bemit em;
    bdefer *def;
    size_t ndef, capdef;
    int nomem;
} bemitall;

/* A vertex as (x, y, z, 0), read without going past its three floats. */
static inline __m128 vtx_load(const float *p)
{
    return _mm_movelh_ps(_mm_castsi128_ps(_mm_loadl_epi64((const __m128i *)(const void *)p)), _mm_load_ss(p + 2));
}

static void emit_leaf(bemit *em, const bnode *n)
{
    bvh_tri4 *blk = &em->out->blocks[em->nb++];
    int32_t first = n->a, cnt = -n->b, l;
    const int32_t *tri = em->tri;
    __m128 c[3][4];
    int k;
    for (l = 0; l < 4; l++) {
        if (l < cnt) {
            int32_t t = em->bb->idx[first + l];
            const int32_t *tv = tri + 3 * (size_t)t;
            blk->id[l] = t;
            for (k = 0; k < 3; k++)
                c[k][l] = vtx_load(em->vtx + 3 * (size_t)tv[k]);
        } else {
            blk->id[l] = -1;
            for (k = 0; k < 3; k++)
                c[k][l] = _mm_setzero_ps();
        }
    }
    /* corner k of the four lanes, transposed to v[k][axis][lane] */
    for (k = 0; k < 3; k++) {
        _MM_TRANSPOSE4_PS(c[k][0], c[k][1], c[k][2], c[k][3]);
        _mm_storeu_ps(blk->v[k][0], c[k][0]);
        _mm_storeu_ps(blk->v[k][1], c[k][1]);
        _mm_storeu_ps(blk->v[k][2], c[k][2]);
    }
}

static void node4_set_empty(bvh_node4 *n, int i)
{
    int k;
    for (k = 0; k < 3; k++) {
        n->b[k][i] = FLT_MAX;
        n->b[3 + k][i] = -FLT_MAX;
    }
    n->child[i] = 0;
}

static void node4_set_box(bvh_node4 *n, int i, const bnode *bn)
{
    int k;
    for (k = 0; k < 3; k++) {
        n->b[k][i] = bn->lo[k];
        n->b[3 + k][i] = bn->hi[k];
    }
}

/* The up to four binary nodes that become the children of the 4-wide node
 * made from binary node @p bi: the largest inner one is opened until four. */
static int collapse(const bnode *nodes, int32_t bi, int32_t kids[4])
{
    int nk, i;
    if (is_leaf(&nodes[bi])) {
        kids[0] = bi;
        nk = 1;
    } else {
        kids[0] = nodes[bi].a;
        kids[1] = nodes[bi].b;
        nk = 2;
    }
    while (nk < 4) {
        int best = -1;
        float ba = -1.0f;
        for (i = 0; i < nk; i++) {
            const bnode *c = &nodes[kids[i]];
            float a;
            if (is_leaf(c))
                continue;
            a = box_area(c->lo, c->hi);
            if (a > ba) {
                ba = a;
                best = i;
            }
        }
        if (best < 0)
            break;
        kids[nk] = nodes[kids[best]].b;
        kids[best] = nodes[kids[best]].a;
        nk++;
    }
    return nk;
}

static void node4_set_boxes(bvh_node4 *n4, const bnode *nodes, const int32_t kids[4], int nk)
{
    int i;
    for (i = 0; i < 4; i++) {
        if (i < nk)
            node4_set_box(n4, i, &nodes[kids[i]]);
        else
            node4_set_empty(n4, i);
    }
}

static int32_t emit_node(bemit *em, int32_t bi)
{
    const bnode *nodes = em->bb->nodes;
    int32_t kids[4], me;
    int nk = collapse(nodes, bi, kids), i;
    me = (int32_t)em->nn++;
    node4_set_boxes(&em->out->nodes[me], nodes, kids, nk);
    for (i = 0; i < nk; i++) {
        const bnode *c = &nodes[kids[i]];
        int32_t ref;
        if (is_leaf(c)) {
            ref = ~(int32_t)em->nb;
            emit_leaf(em, c);
        } else {
            ref = emit_node(em, kids[i]);
        }
        em->out->nodes[me].child[i] = ref;
    }
    return me;
}

/* Nodes and blocks that emit_node(bi) writes. */
static void count_emit(const bnode *nodes, int32_t bi, size_t *nn, size_t *nb)
{
    int32_t kids[4];
    int nk = collapse(nodes, bi, kids), i;
    (*nn)++;
    for (i = 0; i < nk; i++) {
        if (is_leaf(&nodes[kids[i]]))
            (*nb)++;
        else
            count_emit(nodes, kids[i], nn, nb);
    }
}

/* The top of the tree, as emit_node; inner children among the task phase's
 * nodes (index below 2 nt) are deferred.  @p place 0: only list them (in
 * preorder); 1: write the top and give each listed subtree its place. */
static int32_t emit_top(bemitall *ea, int32_t bi, int place, size_t *di)
{
    bemit *em = &ea->em;
    const bnode *nodes = em->bb->nodes;
    int32_t kids[4], me;
    int nk = collapse(nodes, bi, kids), i;
    me = (int32_t)em->nn++;
    if (place)
        node4_set_boxes(&em->out->nodes[me], nodes, kids, nk);
    for (i = 0; i < nk; i++) {
        const bnode *c = &nodes[kids[i]];
        int32_t ref = 0;
        if (is_leaf(c)) {
            ref = ~(int32_t)em->nb;
            if (place)
                emit_leaf(em, c);
            else
                em->nb++;
        } else if ((size_t)kids[i] < 2 * em->bb->nt) {
            if (place) {
                bdefer *d = &ea->def[(*di)++];
                size_t cn = d->nn, cb = d->nb;
                ref = (int32_t)em->nn; /* emit_node numbers its root first */
                d->nn = em->nn;
                d->nb = em->nb;
                em->nn += cn;
                em->nb += cb;
            } else {
                if (ea->ndef == ea->capdef) {
                    size_t nc = ea->capdef ? 2 * ea->capdef : 64;
                    bdefer *nd = trs_reallocarray(ea->def, nc, sizeof *nd);
                    if (!nd) {
                        ea->nomem = 1;
                        return me;
                    }
                    ea->def = nd;
                    ea->capdef = nc;
                }
                ea->def[ea->ndef].bi = kids[i];
                ea->def[ea->ndef].nn = ea->def[ea->ndef].nb = 0;
                ea->ndef++;
            }
        } else {
            ref = emit_top(ea, kids[i], place, di);
            if (ea->nomem)
                return me;
        }
        if (place)
            em->out->nodes[me].child[i] = ref;
    }
    return me;
}

static void count_job(void *user, size_t begin, size_t end, int worker)
{
    bemitall *ea = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++)
        count_emit(ea->em.bb->nodes, ea->def[i].bi, &ea->def[i].nn, &ea->def[i].nb);
}

static void emit_job(void *user, size_t begin, size_t end, int worker)
{
    bemitall *ea = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++) {
        bemit em = ea->em;
        em.nn = ea->def[i].nn;
        em.nb = ea->def[i].nb;
        emit_node(&em, ea->def[i].bi);
    }
}

/* Emit the tree from binary root @p root into b->nodes and b->blocks. */
static int emit_tree(bemitall *ea, int32_t root, int nthreads)
{
    size_t di = 0;
    if (nthreads <= 1) {
        /* one thread: the preorder in one pass (what the jobs below write) */
        emit_node(&ea->em, root);
        ea->em.out->nnodes = ea->em.nn;
        ea->em.out->nblocks = ea->em.nb;
        return 0;
    }
    emit_top(ea, root, 0, &di);
    if (ea->nomem)
        return -1;
    trs_par_for(nthreads, ea->ndef, 1, count_job, ea);
    ea->em.nn = ea->em.nb = 0;
    emit_top(ea, root, 1, &di);
    trs_par_for(nthreads, ea->ndef, 1, emit_job, ea);
    ea->em.out->nnodes = ea->em.nn;
    ea->em.out->nblocks = ea->em.nb;
    return 0;
}

typedef struct bprep {
    const float *vtx;
    const int32_t *tri;
    float *ref;
    int32_t *idx;
} bprep;

static void prep_job(void *user, size_t begin, size_t end, int worker)
{
    bprep *p = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++) {
        const float *p0 = p->vtx + 3 * (size_t)p->tri[3 * i], *p1 = p->vtx + 3 * (size_t)p->tri[3 * i + 1],
                    *p2 = p->vtx + 3 * (size_t)p->tri[3 * i + 2];
        float *r = p->ref + 8 * i;
        int32_t id = (int32_t)i;
        int k;
        for (k = 0; k < 3; k++) {
            r[k] = TRS_MIN(p0[k], TRS_MIN(p1[k], p2[k]));
            r[4 + k] = TRS_MAX(p0[k], TRS_MAX(p1[k], p2[k]));
        }
        memcpy(r + 3, &id, sizeof id);
        r[7] = 0.0f;
    }
}

/* The triangle indices in build order, for the emission (the boxes'
 * memory then becomes the blocks). */
static void ids_job(void *user, size_t begin, size_t end, int worker)
{
    bprep *p = user;
    size_t i;
    TRS_UNUSED(worker);
    for (i = begin; i < end; i++)
        p->idx[i] = bref_id(p->ref, i);
}

int bvh_build(trs_ctx *ctx, const float *vtx, size_t nv, const int32_t *tri, size_t nt,
              int nthreads, bvh **out)
{
    bbuild bb;
    bvh *b;
    float *pb = NULL;
    size_t pb_bytes;
    size_t inner = 0, leaves = 0;
    float lo[4], hi[4], clo[4], chi[4];
    int32_t root;
    bemitall ea;
    bprep pp;
    TRS_UNUSED(nv);
    *out = NULL;
    if (nt > (size_t)INT32_MAX / 4)
        return trs_err(ctx, TRS_ERR_MISUSE, "bvh_build: %zu triangles is too many", nt);
    b = trs_calloc(1, sizeof *b);
    if (!b)
        return trs_err(ctx, TRS_ERR_NOMEM, "building the render BVH: out of memory");
    b->ntris = nt;
    b->lo[0] = b->lo[1] = b->lo[2] = FLT_MAX;
    b->hi[0] = b->hi[1] = b->hi[2] = -FLT_MAX;
    if (nt == 0) {
        *out = b;
        return TRS_OK;
    }
    memset(&bb, 0, sizeof bb);
    bb.nt = nt;
    bb.nthreads = nthreads < 1 ? 1 : nthreads;
    bb.task_prims = TRS_MAX((size_t)BVH_TASK_PRIMS, nt / BVH_TASK_SPLIT);
    pb_bytes = nt / BVH_BLOCK_RESERVE + 1 <= SIZE_MAX / sizeof(bvh_tri4) && nt <= SIZE_MAX / (8 * sizeof(float))
                   ? TRS_MAX(nt * 8 * sizeof(float), (nt / BVH_BLOCK_RESERVE + 1) * sizeof(bvh_tri4))
                   : 0;
    pb = pb_bytes ? trs_malloc(pb_bytes) : NULL;
    bb.idx = trs_mallocarray(nt, sizeof(int32_t));
    bb.nodes = trs_mallocarray(2 * nt + 64, sizeof(bnode));
    bb.captop = 64;
    if (nt > BVH_PAR_BIN_PRIMS) {
        bb.nchunks = nt / BVH_BIN_CHUNK + 1;
        bb.chunkbins = trs_mallocarray(bb.nchunks, sizeof *bb.chunkbins);
    }
    if (!pb || !bb.idx || !bb.nodes || (nt > BVH_PAR_BIN_PRIMS && !bb.chunkbins))
        goto nomem;
    trs_hint_huge(pb, pb_bytes);
    trs_hint_huge(bb.idx, nt * 4);
    /* bb.nodes only on one thread: the tasks' slots are used sparsely
     * otherwise (huge pages there zeroed more memory than they saved in
     * faults: 690 against 630 ms) */
    if (bb.nthreads == 1)
        trs_hint_huge(bb.nodes, (2 * nt + 64) * sizeof(bnode));
    bb.ref = pb;
    pp.vtx = vtx;
    pp.tri = tri;
    pp.ref = pb;
    pp.idx = bb.idx;
    trs_par_for(bb.nthreads, nt, BVH_BIN_CHUNK, prep_job, &pp);
    range_bounds(&bb, 0, nt, lo, hi, clo, chi);
    memcpy(b->lo, lo, 3 * sizeof(float));
    memcpy(b->hi, hi, 3 * sizeof(float));
    root = top_alloc(&bb);
    if (root < 0)
        goto nomem;
    if (build_top(&bb, root, lo, hi, clo, chi) < 0 || bb.nomem)
        goto nomem;
    if (order_tasks(&bb) < 0)
        goto nomem;
    trs_par_for(bb.nthreads, bb.ntasks, 1, task_job, &bb);
    trs_par_for(bb.nthreads, nt, BVH_BIN_CHUNK, ids_job, &pp);
    count_nodes(bb.nodes, root, &inner, &leaves);
    /* zeroed: unused child slots and padding are defined bytes */
    b->nodes = trs_calloc(inner + 1, sizeof(bvh_node4));
    if (!b->nodes)
        goto nomem;
    trs_hint_huge(b->nodes, (inner + 1) * sizeof(bvh_node4));
    /* the blocks (every byte written by emit_leaf) over the triangle boxes,
     * no longer needed (their indices are in idx), when they fit */
    if (leaves * sizeof(bvh_tri4) <= pb_bytes) {
        b->blocks = (bvh_tri4 *)(void *)pb;
        pb = NULL;
    } else {
        trs_mfree(pb);
        pb = NULL;
        b->blocks = trs_mallocarray(leaves, sizeof(bvh_tri4));
        if (!b->blocks)
            goto nomem;
        trs_hint_huge(b->blocks, leaves * sizeof(bvh_tri4));
    }
    memset(&ea, 0, sizeof ea);
    ea.em.bb = &bb;
    ea.em.vtx = vtx;
    ea.em.tri = tri;
    ea.em.out = b;
    if (emit_tree(&ea, root, bb.nthreads) < 0) {
        trs_mfree(ea.def);
        goto nomem;
    }
    trs_mfree(ea.def);
    trs_mfree(pb);
    trs_mfree(bb.idx);
    trs_mfree(bb.nodes);
    trs_mfree(bb.tasks);
    trs_mfree(bb.order);
    trs_mfree(bb.chunkbins);
    *out = b;
    return TRS_OK;
nomem:
    trs_mfree(pb);
    trs_mfree(bb.idx);
    trs_mfree(bb.nodes);
    trs_mfree(bb.tasks);
    trs_mfree(bb.order);
    trs_mfree(bb.chunkbins);
    bvh_destroy(b);
    return trs_err(ctx, TRS_ERR_NOMEM, "building the render BVH: out of memory (%zu triangles)", nt);
}

void bvh_destroy(bvh *b)
{
    if (!b)
        return;
    trs_mfree(b->nodes);
    trs_mfree(b->blocks);
    trs_mfree(b);
}

/* ---- traversal ----------------------------------------------------------- */

/** Ize 2013: 1 + 2 gamma(3), widens the box exit distance so that rounding
 *  never culls a box the ray touches. */
#define BVH_BOX_WIDEN 1.0000004f

/* Lane @p l of a block on the exact ray (od, dd) in double precision: the
 * decision for a triangle whose float test is within its error bound of an
 * edge (an edge function exactly zero counts as inside: the ray meets the
 * edge, and the neighbour across it gives the same t). */
static int corners_exact(const float *v0, const float *v1, const float *v2, const bvh_ray *r, float tmin, float tmax,
                         float *t, float *b1, float *b2)
{
    const int kx = r->kx, ky = r->ky, kz = r->kz;
    const double Sz = 1.0 / r->dd[kz], Sx = r->dd[kx] * Sz, Sy = r->dd[ky] * Sz;
    double ax = (double)v0[kx] - r->od[kx], ay = (double)v0[ky] - r->od[ky];
    double az = (double)v0[kz] - r->od[kz];
    double bx = (double)v1[kx] - r->od[kx], by = (double)v1[ky] - r->od[ky];
    double bz = (double)v1[kz] - r->od[kz];
    double cx = (double)v2[kx] - r->od[kx], cy = (double)v2[ky] - r->od[ky];
    double cz = (double)v2[kz] - r->od[kz];
    double U, V, W, det, T, tt;
    ax -= Sx * az, ay -= Sy * az;
    bx -= Sx * bz, by -= Sy * bz;
    cx -= Sx * cz, cy -= Sy * cz;
    U = cx * by - cy * bx;
    V = ax * cy - ay * cx;
    W = bx * ay - by * ax;
    if ((U < 0 || V < 0 || W < 0) && (U > 0 || V > 0 || W > 0))
        return 0;
    det = U + V + W;
    if (det == 0)
        return 0;
    T = (U * az + V * bz + W * cz) * Sz;
    tt = T / det;
    /* the range test on the float t the hit keeps (a tie with an equal
     * triangle seen earlier stays a tie) */
    if (!((float)tt > tmin && (float)tt <= tmax))
        return 0;
    *t = (float)tt;
    *b1 = (float)(V / det);
    *b2 = (float)(W / det);
    return 1;
}
static int lane_exact(const bvh_tri4 *blk, int l, const bvh_ray *r, float tmin, float tmax, float *t,
                      float *b1, float *b2)
{
    float v[3][3];
    int c, k;
    for (c = 0; c < 3; c++)
        for (k = 0; k < 3; k++)
            v[c][k] = blk->v[c][k][l];
    return corners_exact(v[0], v[1], v[2], r, tmin, tmax, t, b1, b2);
}

/* The test of a block of four triangles given its corners relative to the
 * ray origin, unsheared (Az = v[0][kz] - o[kz], AX = v[0][kx] - o[kx],
 * ...); returns non-zero when a lane is hit with t in (tmin, *tmax] and,
 * for closest hit, beats the current hit (smaller t, or equal t and a
 * lower triangle index; *tmax and the hit are updated); any hit: the mask
 * of lanes hit. */
static inline __attribute__((always_inline)) int tri4_test(const bvh_tri4 *blk, const bvh_ray *r, __m128 Az,
                                                           __m128 Bz, __m128 Cz, __m128 AX, __m128 AY,
                                                           __m128 BX, __m128 BY, __m128 CX, __m128 CY,
                                                           float tmin, float *tmax, bvh_hit *hit, int anyhit)
{
    const __m128 sx = _mm_set1_ps(r->sx), sy = _mm_set1_ps(r->sy);
    const __m128 zero = _mm_setzero_ps();
    __m128 Ax = _mm_sub_ps(AX, _mm_mul_ps(sx, Az));
    __m128 Ay = _mm_sub_ps(AY, _mm_mul_ps(sy, Az));
    __m128 Bx = _mm_sub_ps(BX, _mm_mul_ps(sx, Bz));
    __m128 By = _mm_sub_ps(BY, _mm_mul_ps(sy, Bz));
    __m128 Cx = _mm_sub_ps(CX, _mm_mul_ps(sx, Cz));
    __m128 Cy = _mm_sub_ps(CY, _mm_mul_ps(sy, Cz));
    __m128 U = _mm_sub_ps(_mm_mul_ps(Cx, By), _mm_mul_ps(Cy, Bx));
    __m128 V = _mm_sub_ps(_mm_mul_ps(Ax, Cy), _mm_mul_ps(Ay, Cx));
    __m128 W = _mm_sub_ps(_mm_mul_ps(Bx, Ay), _mm_mul_ps(By, Ax));
    __m128 lanes = _mm_castsi128_ps(
        _mm_cmpgt_epi32(_mm_load_si128((const __m128i *)blk->id), _mm_set1_epi32(-1)));
    __m128 mn = _mm_min_ps(_mm_min_ps(U, V), W), mx = _mm_max_ps(_mm_max_ps(U, V), W), same, zl;
    if (r->eo == 0 && r->ed == 0) {
        /* a ray that is its own exact ray (bvh_ray_setup alone: shadow
         * rays): the float watertight test decides, all > 0 or all < 0;
         * an edge function exactly zero goes to double (zl) */
        zl = _mm_and_ps(_mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(U, zero), _mm_cmpeq_ps(V, zero)), _mm_cmpeq_ps(W, zero)),
                        lanes);
        same = _mm_or_ps(_mm_cmpgt_ps(mn, zero), _mm_cmplt_ps(mx, zero));
    } else {
        /* the error bound of the edge functions against the exact ray: the
         * float ray's sheared corners are within E = eo + (ed + 5u) Mz + 2u P
         * of the exact ray's (Mz: the largest corner depth along kz; P: the
         * sum of the sheared coordinates' magnitudes; u = 2^-24: the
         * roundings of v - o, sx Az and the shear), so each edge function is
         * within E (P + 2 E) + 2u P^2 of its exact value */
        const __m128 absm = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        __m128 P = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_and_ps(Ax, absm), _mm_and_ps(Ay, absm)),
                                         _mm_add_ps(_mm_and_ps(Bx, absm), _mm_and_ps(By, absm))),
                              _mm_add_ps(_mm_and_ps(Cx, absm), _mm_and_ps(Cy, absm)));
        __m128 Mz = _mm_max_ps(_mm_max_ps(_mm_and_ps(Az, absm), _mm_and_ps(Bz, absm)), _mm_and_ps(Cz, absm));
        __m128 E = _mm_add_ps(_mm_add_ps(_mm_set1_ps(r->eo), _mm_mul_ps(_mm_set1_ps(r->ed + 5.0f * BVH_ROUND), Mz)),
                              _mm_mul_ps(_mm_set1_ps(2.0f * BVH_ROUND), P));
        __m128 err = _mm_add_ps(
            _mm_mul_ps(P, _mm_add_ps(_mm_add_ps(E, E), _mm_mul_ps(_mm_set1_ps(2.0f * BVH_ROUND), P))),
            _mm_mul_ps(_mm_add_ps(E, E), E));
        __m128 nerr = _mm_xor_ps(err, _mm_set1_ps(-0.0f));
        /* certainly inside: all beyond the bound, of one sign; certainly
         * outside: one beyond it on each side; the rest (zl) is decided on
         * the exact ray (a NaN lane lands there and fails: det and T are
         * NaN) */
        __m128 outside = _mm_and_ps(_mm_cmpgt_ps(mx, err), _mm_cmplt_ps(mn, nerr));
        same = _mm_or_ps(_mm_cmpgt_ps(mn, err), _mm_cmplt_ps(mx, nerr));
        zl = _mm_andnot_ps(_mm_or_ps(same, outside), lanes);
    }
    __m128 det, T, sgn, Ts, adet, valid, sz;
    int m, zm, hitmask = 0, l;
    valid = _mm_andnot_ps(zl, _mm_and_ps(same, lanes));
    m = _mm_movemask_ps(valid);
    zm = _mm_movemask_ps(zl);
    if (!m && !zm)
        return 0;
    sz = _mm_set1_ps(r->sz);
    Az = _mm_mul_ps(sz, Az);
    Bz = _mm_mul_ps(sz, Bz);
    Cz = _mm_mul_ps(sz, Cz);
    if (m) {
        det = _mm_add_ps(_mm_add_ps(U, V), W);
        T = _mm_add_ps(_mm_add_ps(_mm_mul_ps(U, Az), _mm_mul_ps(V, Bz)), _mm_mul_ps(W, Cz));
        sgn = _mm_and_ps(det, _mm_set1_ps(-0.0f));
        Ts = _mm_xor_ps(T, sgn);
        adet = _mm_xor_ps(det, sgn);
        valid = _mm_and_ps(valid, _mm_cmpneq_ps(det, zero));
        valid = _mm_and_ps(valid, _mm_cmpgt_ps(Ts, _mm_mul_ps(_mm_set1_ps(tmin), adet)));
        valid = _mm_and_ps(valid, _mm_cmple_ps(Ts, _mm_mul_ps(_mm_set1_ps(*tmax), adet)));
        m = _mm_movemask_ps(valid);
        if (m) {
            /* t = T / det in all lanes (the IEEE quotient of each lane, as
             * a scalar division gives); the nearest of the lanes with t >
             * tmin, the lowest index among equal t, against the current
             * hit under the same rule */
            __m128 t4, tm;
            float t;
            int cand;
            if (anyhit)
                return m;
            _Alignas(16) float tt[4];
            t4 = _mm_div_ps(T, det);
            valid = _mm_and_ps(valid, _mm_cmpgt_ps(t4, _mm_set1_ps(tmin)));
            cand = _mm_movemask_ps(valid);
            if (cand & (cand - 1)) {
                tm = _mm_blendv_ps(_mm_set1_ps(INFINITY), t4, valid);
                tm = _mm_min_ps(tm, _mm_shuffle_ps(tm, tm, _MM_SHUFFLE(2, 3, 0, 1)));
                tm = _mm_min_ps(tm, _mm_shuffle_ps(tm, tm, _MM_SHUFFLE(1, 0, 3, 2)));
                cand = _mm_movemask_ps(_mm_and_ps(valid, _mm_cmpeq_ps(t4, tm)));
            }
            if (cand) {
                int32_t id;
                l = __builtin_ctz((unsigned)cand);
                id = blk->id[l];
                for (cand &= cand - 1; cand; cand &= cand - 1) {
                    int j = __builtin_ctz((unsigned)cand);
                    if (blk->id[j] < id)
                        id = blk->id[j], l = j;
                }
                _mm_store_ps(tt, t4);
                t = tt[l];
                if (t < *tmax || (t == *tmax && (hit->tri < 0 || id < hit->tri))) {
                    _Alignas(16) float b1[4], b2[4];
                    _mm_store_ps(b1, _mm_div_ps(V, det));
                    _mm_store_ps(b2, _mm_div_ps(W, det));
                    *tmax = t;
                    hit->t = t;
                    hit->b1 = b1[l];
                    hit->b2 = b2[l];
                    hit->tri = id;
                    hitmask |= 1 << l;
                }
            }
        }
    }
    if (zm) {
        for (l = 0; l < 4; l++) {
            float t, b1, b2;
            if (!(zm >> l & 1))
                continue;
            if (!lane_exact(blk, l, r, tmin, *tmax, &t, &b1, &b2))
                continue;
            if (anyhit)
                return 1 << l;
            if (t < *tmax || hit->tri < 0 || blk->id[l] < hit->tri) {
                *tmax = t;
                hit->t = t;
                hit->b1 = b1;
                hit->b2 = b2;
                hit->tri = blk->id[l];
                hitmask |= 1 << l;
            }
        }
    }
    return hitmask;
}

/* Test a block against one ray (tri4_test). */
static inline int block_test(const bvh_tri4 *blk, const bvh_ray *r, float tmin, float *tmax,
                             bvh_hit *hit, int anyhit)
{
    const int kx = r->kx, ky = r->ky, kz = r->kz;
    const __m128 ox = _mm_set1_ps(r->o[kx]), oy = _mm_set1_ps(r->o[ky]), oz = _mm_set1_ps(r->o[kz]);
    return tri4_test(blk, r, _mm_sub_ps(_mm_load_ps(blk->v[0][kz]), oz), _mm_sub_ps(_mm_load_ps(blk->v[1][kz]), oz),
                     _mm_sub_ps(_mm_load_ps(blk->v[2][kz]), oz), _mm_sub_ps(_mm_load_ps(blk->v[0][kx]), ox),
                     _mm_sub_ps(_mm_load_ps(blk->v[0][ky]), oy), _mm_sub_ps(_mm_load_ps(blk->v[1][kx]), ox),
                     _mm_sub_ps(_mm_load_ps(blk->v[1][ky]), oy), _mm_sub_ps(_mm_load_ps(blk->v[2][kx]), ox),
                     _mm_sub_ps(_mm_load_ps(blk->v[2][ky]), oy), tmin, tmax, hit, anyhit);
}

/** Farthest distance (metres) the box widening accounts for: the camera
 *  range of camera.c. */
#define BVH_PAD_RANGE 1e9f

/* How far the boxes are widened for a ray: its float ray's distance from
 * the exact ray anywhere in the tree (t at most sqrt 3 dm, dm the largest
 * coordinate distance from the origin to the bounds); 0 for a float ray
 * that is its own exact ray (the slab tests' rounding is BVH_BOX_WIDEN's). */
static float ray_depth(const bvh *b, const float o[3])
{
    float dm = 0;
    int k;
    for (k = 0; k < 3; k++) {
        float a = b->lo[k] - o[k], c = b->hi[k] - o[k];
        a = a < 0 ? -a : a;
        c = c < 0 ? -c : c;
        dm = a > dm ? a : dm; /* a NaN bound leaves dm */
        dm = c > dm ? c : dm;
    }
    return dm < BVH_PAD_RANGE ? dm : BVH_PAD_RANGE;
}

static float ray_pad(const bvh *b, const bvh_ray *r)
{
    if (r->pe == 0 && r->pd == 0)
        return 0;
    return r->pe + 1.7321f * r->pd * ray_depth(b, r->o);
}

/* The origins of the near and far slab planes of a box widened by @p pad:
 * (lo - pad - o) = (lo - (o + pad)) for a rising direction, and so on. */
static inline void pad_origins(const float o[3], const float d[3], float pad, float on[3], float of[3])
{
    int k;
    for (k = 0; k < 3; k++) {
        float s = d[k] >= 0 ? pad : -pad;
        on[k] = o[k] + s;
        of[k] = o[k] - s;
    }
}

typedef struct bstack {
    int32_t ref;
    float t;
} bstack;

static int traverse(const bvh *b, const bvh_ray *r, float tmin, float tmax, bvh_hit *hit,
                    int anyhit)
{
    bstack stack[BVH_STACK];
    int sp = 0, found = 0;
    const int nx = r->d[0] >= 0 ? 0 : 3, ny = r->d[1] >= 0 ? 1 : 4, nz = r->d[2] >= 0 ? 2 : 5;
    const int fx = 3 - nx, fy = 5 - ny, fz = 7 - nz;
    float on[3], of[3];
    __m128 oxn, oyn, ozn, oxf, oyf, ozf;
    const __m128 ix = _mm_set1_ps(r->inv[0]), iy = _mm_set1_ps(r->inv[1]),
                 iz = _mm_set1_ps(r->inv[2]);
    const __m128 tminv = _mm_set1_ps(tmin), widen = _mm_set1_ps(BVH_BOX_WIDEN);
    float best = tmax;
    int32_t ref;
    if (!b->nnodes)
        return 0;
    pad_origins(r->o, r->d, ray_pad(b, r), on, of);
    oxn = _mm_set1_ps(on[0]), oyn = _mm_set1_ps(on[1]), ozn = _mm_set1_ps(on[2]);
    oxf = _mm_set1_ps(of[0]), oyf = _mm_set1_ps(of[1]), ozf = _mm_set1_ps(of[2]);
    hit->tri = -1;
    hit->t = tmax;
    ref = 0;
    for (;;) {
        if (ref >= 0) {
            const bvh_node4 *n = &b->nodes[ref];
            __m128 t0x = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[nx]), oxn), ix);
            __m128 t1x = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[fx]), oxf), ix);
            __m128 t0y = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[ny]), oyn), iy);
            __m128 t1y = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[fy]), oyf), iy);
            __m128 t0z = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[nz]), ozn), iz);
            __m128 t1z = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(n->b[fz]), ozf), iz);
            __m128 tn = _mm_max_ps(_mm_max_ps(t0x, t0y), _mm_max_ps(t0z, tminv));
            __m128 tf = _mm_min_ps(_mm_min_ps(t1x, t1y), _mm_min_ps(t1z, _mm_set1_ps(best)));
            int mask = _mm_movemask_ps(_mm_cmple_ps(tn, _mm_mul_ps(tf, widen)));
            if (mask) {
                float td[4];
                int i0 = __builtin_ctz((unsigned)mask);
                mask &= mask - 1;
                if (!mask) {
                    ref = n->child[i0];
                    continue;
                }
                _mm_storeu_ps(td, tn);
                {
                    /* sort the hit children by entry distance, nearest first */
                    bstack c[4];
                    int nc = 0, i, j;
                    c[nc].ref = n->child[i0];
                    c[nc++].t = td[i0];
                    while (mask) {
                        int ii = __builtin_ctz((unsigned)mask);
                        mask &= mask - 1;
                        c[nc].ref = n->child[ii];
                        c[nc].t = td[ii];
                        for (j = nc; j > 0 && c[j].t < c[j - 1].t; j--) {
                            bstack tmp = c[j];
                            c[j] = c[j - 1];
                            c[j - 1] = tmp;
                        }
                        nc++;
                    }
                    for (i = nc - 1; i > 0; i--)
                        stack[sp++] = c[i];
                    ref = c[0].ref;
                    continue;
                }
            }
        } else {
            const bvh_tri4 *blk = &b->blocks[~ref];
            if (block_test(blk, r, tmin, &best, hit, anyhit)) {
                found = 1;
                if (anyhit)
                    return 1;
            }
        }
        /* pop */
        for (;;) {
            if (sp == 0)
                return found;
            sp--;
            if (stack[sp].t <= best * BVH_BOX_WIDEN)
                break;
        }
        ref = stack[sp].ref;
    }
}

int bvh_intersect(const bvh *b, const bvh_ray *r, float tmin, float tmax, bvh_hit *hit)
{
    int f = traverse(b, r, tmin, tmax, hit, 0);
    if (!f) {
        hit->tri = -1;
        hit->t = INFINITY;
        hit->b1 = hit->b2 = 0;
    }
    return f;
}

typedef struct bstack4 {
    int32_t ref;
    int32_t mask;   /* rays that entered this child */
    float t[4];     /* their entry distances */
} bstack4;

void bvh_intersect4(const bvh *b, const bvh_ray r[4], int active, float tmin, bvh_hit hit[4])
{
    bstack4 stack[BVH_STACK];
    int sp = 0, l, first = -1, sgn, mask;
    float best[4];
    __m128 ox, oy, oz, ix, iy, iz, bestv, oxf, oyf, ozf;
    const __m128 tminv = _mm_set1_ps(tmin), widen = _mm_set1_ps(BVH_BOX_WIDEN);
    int nx, ny, nz, fx, fy, fz;
    int32_t ref;
    for (l = 0; l < 4; l++) {
        hit[l].tri = -1;
        hit[l].t = INFINITY;
        hit[l].b1 = hit[l].b2 = 0;
        best[l] = INFINITY;
    }
    active &= 15;
    if (!active || !b->nnodes)
        return;
    first = __builtin_ctz((unsigned)active);
    sgn = (r[first].d[0] < 0) | (r[first].d[1] < 0) << 1 | (r[first].d[2] < 0) << 2;
    mask = active;
    for (l = 0; l < 4; l++) {
        int sl;
        if (!(active >> l & 1))
            continue;
        sl = (r[l].d[0] < 0) | (r[l].d[1] < 0) << 1 | (r[l].d[2] < 0) << 2;
        if (sl != sgn) { /* not coherent: alone */
            bvh_intersect(b, &r[l], tmin, INFINITY, &hit[l]);
            mask &= ~(1 << l);
        }
    }
    if (!mask)
        return;
    {
        float t[9][4], on[3], of[3];
        for (l = 0; l < 4; l++) {
            const bvh_ray *rl = &r[(mask >> l & 1) ? l : first];
            pad_origins(rl->o, rl->d, ray_pad(b, rl), on, of);
            t[0][l] = on[0], t[1][l] = on[1], t[2][l] = on[2];
            t[3][l] = rl->inv[0], t[4][l] = rl->inv[1], t[5][l] = rl->inv[2];
            t[6][l] = of[0], t[7][l] = of[1], t[8][l] = of[2];
        }
        ox = _mm_loadu_ps(t[0]), oy = _mm_loadu_ps(t[1]), oz = _mm_loadu_ps(t[2]);
        ix = _mm_loadu_ps(t[3]), iy = _mm_loadu_ps(t[4]), iz = _mm_loadu_ps(t[5]);
        oxf = _mm_loadu_ps(t[6]), oyf = _mm_loadu_ps(t[7]), ozf = _mm_loadu_ps(t[8]);
    }
    nx = sgn & 1 ? 3 : 0, ny = sgn & 2 ? 4 : 1, nz = sgn & 4 ? 5 : 2;
    fx = 3 - nx, fy = 5 - ny, fz = 7 - nz;
    bestv = _mm_set1_ps(INFINITY);
    active = mask;
    ref = 0;
    for (;;) {
        if (ref >= 0) {
            const bvh_node4 *n = &b->nodes[ref];
            __m128 tn[4];
            int rm[4], c, nc = 0, order[4], j;
            float key[4];
            __m128 tfw = _mm_mul_ps(bestv, widen);
            for (c = 0; c < 4; c++) {
                __m128 t0x = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[nx][c]), ox), ix);
                __m128 t1x = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[fx][c]), oxf), ix);
                __m128 t0y = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[ny][c]), oy), iy);
                __m128 t1y = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[fy][c]), oyf), iy);
                __m128 t0z = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[nz][c]), oz), iz);
                __m128 t1z = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(n->b[fz][c]), ozf), iz);
                __m128 a = _mm_max_ps(_mm_max_ps(t0x, t0y), _mm_max_ps(t0z, tminv));
                __m128 f = _mm_min_ps(_mm_min_ps(t1x, t1y), t1z);
                /* same test as the single ray: tn <= min(tf, best) * widen */
                int m = _mm_movemask_ps(_mm_and_ps(_mm_cmple_ps(a, _mm_mul_ps(f, widen)),
                                                   _mm_cmple_ps(a, tfw))) & active;
                tn[c] = a;
                rm[c] = m;
                if (m) {
                    float tt[4];
                    _mm_storeu_ps(tt, a);
                    key[nc] = tt[__builtin_ctz((unsigned)m)];
                    order[nc] = c;
                    for (j = nc; j > 0 && key[j] < key[j - 1]; j--) {
                        float tk = key[j];
                        int to = order[j];
                        key[j] = key[j - 1], order[j] = order[j - 1];
                        key[j - 1] = tk, order[j - 1] = to;
                    }
                    nc++;
                }
            }
            if (nc) {
                for (j = nc - 1; j > 0; j--) {
                    c = order[j];
                    stack[sp].ref = n->child[c];
                    stack[sp].mask = rm[c];
                    _mm_storeu_ps(stack[sp].t, tn[c]);
                    sp++;
                }
                ref = n->child[order[0]];
                active = rm[order[0]];
                continue;
            }
        } else {
            const bvh_tri4 *blk = &b->blocks[~ref];
            int a = active;
            while (a) {
                l = __builtin_ctz((unsigned)a);
                a &= a - 1;
                block_test(blk, &r[l], tmin, &best[l], &hit[l], 0);
            }
            bestv = _mm_loadu_ps(best);
        }
        /* pop */
        for (;;) {
            if (sp == 0)
                goto done;
            sp--;
            active = stack[sp].mask &
                     _mm_movemask_ps(_mm_cmple_ps(_mm_loadu_ps(stack[sp].t), _mm_mul_ps(bestv, widen)));
            if (active)
                break;
        }
        ref = stack[sp].ref;
    }
done:
    for (l = 0; l < 4; l++)
        if ((mask >> l & 1) && hit[l].tri < 0) {
            hit[l].t = INFINITY;
            hit[l].b1 = hit[l].b2 = 0;
        }
}

/* Packet of rays from one common origin with one direction-sign octant
 * (pinhole primary rays): inner nodes are culled with one interval test
 * per node for the whole packet (the reciprocal directions span
 * [ilo, ihi] per axis; (b - o) * inv is monotonic in inv, so the interval
 * bounds every ray's float slab distance exactly, and the packet's entry
 * interval contains each ray's); the box of a leaf block is tested the same
 * way against each group of 4 rays (four groups to a vector), then with
 * the per-ray test of bvh_intersect in the groups that pass, and only the
 * rays inside test the triangles (tri4_test on corners relative to the
 * common origin, subtracted once per block).  Every ray ends with the hit
 * bvh_intersect gives it. */
typedef struct bstackp {
    int32_t ref;
    float t;
} bstackp;

static void packet_common(const bvh *b, const bvh_ray *r, int n, float tmin, bvh_hit *hit)
{
    bstackp stack[BVH_STACK];
    _Alignas(16) float ix[BVH_PACKET_MAX], iy[BVH_PACKET_MAX], iz[BVH_PACKET_MAX], best[BVH_PACKET_MAX];
    float bestmax = INFINITY;
    const int sgn = (r[0].d[0] < 0) | (r[0].d[1] < 0) << 1 | (r[0].d[2] < 0) << 2;
    const int nx = sgn & 1 ? 3 : 0, ny = sgn & 2 ? 4 : 1, nz = sgn & 4 ? 5 : 2;
    const int fx = 3 - nx, fy = 5 - ny, fz = 7 - nz;
    const int ng = (n + 3) / 4, nq = (ng + 3) / 4, gmask = (int)((1u << ng) - 1u);
    __m128 gl[3][BVH_PACKET_MAX / 16], gh[3][BVH_PACKET_MAX / 16];
    const __m128 o3[3] = {_mm_set1_ps(r[0].o[0]), _mm_set1_ps(r[0].o[1]), _mm_set1_ps(r[0].o[2])};
    __m128 oxn, oyn, ozn, oxf, oyf, ozf;
    const __m128 tminv = _mm_set1_ps(tmin), widen = _mm_set1_ps(BVH_BOX_WIDEN);
    __m128 ilx, ily, ilz, ihx, ihy, ihz;
    int sp = 0, l, k;
    int32_t ref = 0;
    {
        /* reciprocal directions to SoA, four rays transposed at a time (the
         * padding lanes of the last group repeat ray 0, and never enter:
         * best -inf), and their bounds per axis in lanes 0..2 (min_ps(v, lo)
         * is v < lo ? v : lo: a NaN v keeps the bound) */
        __m128 lo4 = _mm_set1_ps(INFINITY), hi4 = _mm_set1_ps(-INFINITY);
        const __m128 inf = _mm_set1_ps(INFINITY), ninf = _mm_set1_ps(-INFINITY);
        const __m128i nv = _mm_set1_epi32(n), lane = _mm_setr_epi32(0, 1, 2, 3);
        /* a miss: t +inf, b1 = b2 = 0, tri -1 (bvh_hit: t, b1, b2, tri) */
        const __m128i nohit = _mm_setr_epi32(0x7f800000, 0, 0, -1);
        for (k = 0; k < ng; k++) {
            const int l0 = 4 * k;
            __m128 v0 = _mm_loadu_ps(r[l0].inv), v1 = _mm_loadu_ps(r[l0 + 1 < n ? l0 + 1 : 0].inv);
            __m128 v2 = _mm_loadu_ps(r[l0 + 2 < n ? l0 + 2 : 0].inv);
            __m128 v3 = _mm_loadu_ps(r[l0 + 3 < n ? l0 + 3 : 0].inv);
            __m128i in = _mm_cmpgt_epi32(nv, _mm_add_epi32(lane, _mm_set1_epi32(l0)));
            lo4 = _mm_min_ps(_mm_min_ps(v0, v1), _mm_min_ps(v2, _mm_min_ps(v3, lo4)));
            hi4 = _mm_max_ps(_mm_max_ps(v0, v1), _mm_max_ps(v2, _mm_max_ps(v3, hi4)));
            _MM_TRANSPOSE4_PS(v0, v1, v2, v3);
            _mm_store_ps(ix + l0, v0);
            _mm_store_ps(iy + l0, v1);
            _mm_store_ps(iz + l0, v2);
            _mm_store_ps(best + l0, _mm_blendv_ps(ninf, inf, _mm_castsi128_ps(in)));
        }
        for (l = 0; l < n; l++)
            _mm_storeu_si128((__m128i *)(void *)&hit[l], nohit);
        /* direction bounds per group, four groups to a vector (groups past
         * the last repeat group 0; gmask leaves them out) */
        for (k = 0; k < nq; k++) {
            const float *src[3] = {ix, iy, iz};
            int ax;
            for (ax = 0; ax < 3; ax++) {
                const float *p = src[ax];
                __m128 g0 = _mm_load_ps(p + 16 * k);
                __m128 g1 = _mm_load_ps(p + (4 * k + 1 < ng ? 16 * k + 4 : 0));
                __m128 g2 = _mm_load_ps(p + (4 * k + 2 < ng ? 16 * k + 8 : 0));
                __m128 g3 = _mm_load_ps(p + (4 * k + 3 < ng ? 16 * k + 12 : 0));
                _MM_TRANSPOSE4_PS(g0, g1, g2, g3);
                gl[ax][k] = _mm_min_ps(_mm_min_ps(g0, g1), _mm_min_ps(g2, g3));
                gh[ax][k] = _mm_max_ps(_mm_max_ps(g0, g1), _mm_max_ps(g2, g3));
            }
        }
        {
            /* the boxes widened by the largest pad of the packet's rays
             * (one origin, one octant: the slab planes' origins are the
             * packet's) */
            float pe = 0, pd = 0, pad, on[3], of[3];
            for (l = 0; l < n; l++) {
                pe = r[l].pe > pe ? r[l].pe : pe;
                pd = r[l].pd > pd ? r[l].pd : pd;
            }
            pad = pe == 0 && pd == 0 ? 0.0f : pe + 1.7321f * pd * ray_depth(b, r[0].o);
            pad_origins(r[0].o, r[0].d, pad, on, of);
            oxn = _mm_set1_ps(on[0]), oyn = _mm_set1_ps(on[1]), ozn = _mm_set1_ps(on[2]);
            oxf = _mm_set1_ps(of[0]), oyf = _mm_set1_ps(of[1]), ozf = _mm_set1_ps(of[2]);
        }
        ilx = _mm_shuffle_ps(lo4, lo4, 0x00), ily = _mm_shuffle_ps(lo4, lo4, 0x55), ilz = _mm_shuffle_ps(lo4, lo4, 0xaa);
        ihx = _mm_shuffle_ps(hi4, hi4, 0x00), ihy = _mm_shuffle_ps(hi4, hi4, 0x55), ihz = _mm_shuffle_ps(hi4, hi4, 0xaa);
    }
    for (;;) {
        const bvh_node4 *nd = &b->nodes[ref];
        __m128 ax = _mm_sub_ps(_mm_load_ps(nd->b[nx]), oxn), bx = _mm_sub_ps(_mm_load_ps(nd->b[fx]), oxf);
        __m128 ay = _mm_sub_ps(_mm_load_ps(nd->b[ny]), oyn), by = _mm_sub_ps(_mm_load_ps(nd->b[fy]), oyf);
        __m128 az = _mm_sub_ps(_mm_load_ps(nd->b[nz]), ozn), bz = _mm_sub_ps(_mm_load_ps(nd->b[fz]), ozf);
        __m128 tn = _mm_max_ps(_mm_max_ps(_mm_min_ps(_mm_mul_ps(ax, ilx), _mm_mul_ps(ax, ihx)),
                                          _mm_min_ps(_mm_mul_ps(ay, ily), _mm_mul_ps(ay, ihy))),
                               _mm_max_ps(_mm_min_ps(_mm_mul_ps(az, ilz), _mm_mul_ps(az, ihz)), tminv));
        __m128 tf = _mm_min_ps(_mm_min_ps(_mm_max_ps(_mm_mul_ps(bx, ilx), _mm_mul_ps(bx, ihx)),
                                          _mm_max_ps(_mm_mul_ps(by, ily), _mm_mul_ps(by, ihy))),
                               _mm_min_ps(_mm_max_ps(_mm_mul_ps(bz, ilz), _mm_mul_ps(bz, ihz)),
                                          _mm_set1_ps(bestmax)));
        int mask = _mm_movemask_ps(_mm_cmple_ps(tn, _mm_mul_ps(tf, widen)));
        int32_t next = -1;
        if (mask) {
            _Alignas(16) float td[4], ab[6][4];
            bstackp c[4];
            int nc = 0, i, j, have_ab = 0, nchanged = 0;
            _mm_store_ps(td, tn);
            while (mask) {
                int ci = __builtin_ctz((unsigned)mask);
                mask &= mask - 1;
                if (nd->child[ci] < 0) {
                    /* a leaf block: per-ray box test, then its triangles */
                    const bvh_tri4 *blk = &b->blocks[~nd->child[ci]];
                    __m128 cax, cbx, cay, cby, caz, cbz;
                    if (!have_ab) {
                        _mm_store_ps(ab[0], ax), _mm_store_ps(ab[1], bx), _mm_store_ps(ab[2], ay);
                        _mm_store_ps(ab[3], by), _mm_store_ps(ab[4], az), _mm_store_ps(ab[5], bz);
                        have_ab = 1;
                    }
                    cax = _mm_set1_ps(ab[0][ci]), cbx = _mm_set1_ps(ab[1][ci]), cay = _mm_set1_ps(ab[2][ci]);
                    cby = _mm_set1_ps(ab[3][ci]), caz = _mm_set1_ps(ab[4][ci]), cbz = _mm_set1_ps(ab[5][ci]);
                    int changed = 0, have_rel = 0;
                    _Alignas(16) float rel[3][3][4];
                    int q, gm = 0;
                    const __m128 bmw = _mm_set1_ps(bestmax);
                    /* four groups at once by their direction bounds (the
                     * packet's node test per group): a group outside has
                     * none of its rays inside.  c * v is monotonic in v,
                     * rising for c >= 0, so min(c lo, c hi) is c lo there
                     * and c hi below: one product per plane and axis */
                    const __m128 *sax = ab[0][ci] >= 0 ? gl[0] : gh[0];
                    const __m128 *say = ab[2][ci] >= 0 ? gl[1] : gh[1];
                    const __m128 *saz = ab[4][ci] >= 0 ? gl[2] : gh[2];
                    const __m128 *sbx = ab[1][ci] >= 0 ? gh[0] : gl[0];
                    const __m128 *sby = ab[3][ci] >= 0 ? gh[1] : gl[1];
                    const __m128 *sbz = ab[5][ci] >= 0 ? gh[2] : gl[2];
                    for (q = 0; q < nq; q++) {
                        __m128 a = _mm_max_ps(_mm_max_ps(_mm_mul_ps(cax, sax[q]), _mm_mul_ps(cay, say[q])),
                                              _mm_max_ps(_mm_mul_ps(caz, saz[q]), tminv));
                        __m128 f = _mm_min_ps(_mm_min_ps(_mm_mul_ps(cbx, sbx[q]), _mm_mul_ps(cby, sby[q])),
                                              _mm_min_ps(_mm_mul_ps(cbz, sbz[q]), bmw));
                        gm |= _mm_movemask_ps(_mm_cmple_ps(a, _mm_mul_ps(f, widen))) << 4 * q;
                    }
                    gm &= gmask;
                    for (; gm; gm &= gm - 1) {
                        const int g = __builtin_ctz((unsigned)gm);
                        __m128 vx = _mm_load_ps(ix + 4 * g), vy = _mm_load_ps(iy + 4 * g),
                               vz = _mm_load_ps(iz + 4 * g);
                        __m128 a = _mm_max_ps(_mm_max_ps(_mm_mul_ps(cax, vx), _mm_mul_ps(cay, vy)),
                                              _mm_max_ps(_mm_mul_ps(caz, vz), tminv));
                        __m128 f = _mm_min_ps(_mm_min_ps(_mm_mul_ps(cbx, vx), _mm_mul_ps(cby, vy)),
                                              _mm_mul_ps(cbz, vz));
                        int m = _mm_movemask_ps(
                            _mm_and_ps(_mm_cmple_ps(a, _mm_mul_ps(f, widen)),
                                       _mm_cmple_ps(a, _mm_mul_ps(_mm_load_ps(best + 4 * g), widen))));
                        if (m && !have_rel) {
                            /* the corners relative to the common origin,
                             * once per block (the subtraction each ray's
                             * test would do) */
                            int vc, va;
                            for (vc = 0; vc < 3; vc++)
                                for (va = 0; va < 3; va++)
                                    _mm_store_ps(rel[vc][va], _mm_sub_ps(_mm_load_ps(blk->v[vc][va]), o3[va]));
                            have_rel = 1;
                        }
                        while (m) {
                            int li = 4 * g + __builtin_ctz((unsigned)m);
                            const bvh_ray *rl = &r[li];
                            const int kx = rl->kx, ky = rl->ky, kz = rl->kz;
                            m &= m - 1;
                            if (tri4_test(blk, rl, _mm_load_ps(rel[0][kz]), _mm_load_ps(rel[1][kz]),
                                          _mm_load_ps(rel[2][kz]), _mm_load_ps(rel[0][kx]), _mm_load_ps(rel[0][ky]),
                                          _mm_load_ps(rel[1][kx]), _mm_load_ps(rel[1][ky]), _mm_load_ps(rel[2][kx]),
                                          _mm_load_ps(rel[2][ky]), tmin, &best[li], &hit[li], 0))
                                changed = 1;
                        }
                    }
                    nchanged |= changed;
                    continue;
                }
                c[nc].ref = nd->child[ci];
                c[nc].t = td[ci];
                for (j = nc; j > 0 && c[j].t < c[j - 1].t; j--) {
                    bstackp tmp = c[j];
                    c[j] = c[j - 1];
                    c[j - 1] = tmp;
                }
                nc++;
            }
            if (nchanged) {
                /* the packet's largest best, once per node (the leaves
                 * after the first used a larger one: conservative) */
                __m128 bm = _mm_load_ps(best);
                int g;
                for (g = 1; g < ng; g++)
                    bm = _mm_max_ps(bm, _mm_load_ps(best + 4 * g));
                bm = _mm_max_ps(bm, _mm_shuffle_ps(bm, bm, _MM_SHUFFLE(2, 3, 0, 1)));
                bm = _mm_max_ps(bm, _mm_shuffle_ps(bm, bm, _MM_SHUFFLE(1, 0, 3, 2)));
                bestmax = _mm_cvtss_f32(bm);
            }
            if (nc) {
                for (i = nc - 1; i > 0; i--)
                    stack[sp++] = c[i];
                next = c[0].ref;
            }
        }
        if (next < 0) {
            for (;;) {
                if (sp == 0)
                    goto done;
                sp--;
                if (stack[sp].t <= bestmax * BVH_BOX_WIDEN)
                    break;
            }
            next = stack[sp].ref;
        }
        ref = next;
    }
done:
    return; /* misses keep their initial +inf, 0, 0, -1 */
}

void bvh_intersect_packet(const bvh *b, const bvh_ray *r, int n, float tmin, bvh_hit *hit)
{
    int l, common = n <= BVH_PACKET_MAX;
    if (n <= 0)
        return;
    if (common) {
        /* one origin (o[0..2] == ray 0's, and the same bits: no -0 beside
         * +0, so that corners relative to ray 0's origin are each ray's)
         * and one sign octant (d[0..2] < 0 as ray 0's), lanes 0..2 of
         * loads at o and at d */
        const __m128 zero = _mm_setzero_ps(), o0 = _mm_loadu_ps(r[0].o);
        const __m128 s0 = _mm_cmplt_ps(_mm_loadu_ps(r[0].d), zero);
        __m128 acc = _mm_castsi128_ps(_mm_set1_epi32(-1));
        for (l = 1; l < n; l++) {
            __m128 ol = _mm_loadu_ps(r[l].o);
            __m128 eq = _mm_and_ps(_mm_cmpeq_ps(ol, o0),
                                   _mm_castsi128_ps(_mm_cmpeq_epi32(_mm_castps_si128(ol), _mm_castps_si128(o0))));
            __m128 sd = _mm_xor_ps(_mm_cmplt_ps(_mm_loadu_ps(r[l].d), zero), s0);
            acc = _mm_and_ps(acc, _mm_andnot_ps(sd, eq));
        }
        common = (_mm_movemask_ps(acc) & 7) == 7;
    }
    if (common && b->nnodes) {
        packet_common(b, r, n, tmin, hit);
        return;
    }
    for (l = 0; l < n; l += 4) {
        int cnt = TRS_MIN(4, n - l);
        bvh_intersect4(b, r + l, (1 << cnt) - 1, tmin, hit + l);
    }
}

int bvh_occluded(const bvh *b, const bvh_ray *r, float tmin, float tmax)
{
    bvh_hit h;
    return traverse(b, r, tmin, tmax, &h, 1);
}

/* min_ps / max_ps of one lane: a < b ? a : b, a > b ? a : b (NaN: b) */
static inline float lmin(float a, float b) { return a < b ? a : b; }
static inline float lmax(float a, float b) { return a > b ? a : b; }

int bvh_tri_hit(const bvh_ray *r, const float *v0, const float *v1, const float *v2, int32_t id, bvh_hit *hit)
{
    /* tri4_test's operations on one lane, in the same order (float, no
     * contraction: x86-64-v2 has no FMA), with tmin 0 and tmax +inf */
    const int kx = r->kx, ky = r->ky, kz = r->kz;
    const float sx = r->sx, sy = r->sy, sz = r->sz;
    float Az = v0[kz] - r->o[kz], Bz = v1[kz] - r->o[kz], Cz = v2[kz] - r->o[kz];
    float Ax = (v0[kx] - r->o[kx]) - sx * Az, Ay = (v0[ky] - r->o[ky]) - sy * Az;
    float Bx = (v1[kx] - r->o[kx]) - sx * Bz, By = (v1[ky] - r->o[ky]) - sy * Bz;
    float Cx = (v2[kx] - r->o[kx]) - sx * Cz, Cy = (v2[ky] - r->o[ky]) - sy * Cz;
    float U = Cx * By - Cy * Bx, V = Ax * Cy - Ay * Cx, W = Bx * Ay - By * Ax;
    float mn = lmin(lmin(U, V), W), mx = lmax(lmax(U, V), W);
    int same, zl;
    if (r->eo == 0 && r->ed == 0) {
        zl = U == 0 || V == 0 || W == 0;
        same = mn > 0 || mx < 0;
    } else {
        float P = ((fabsf(Ax) + fabsf(Ay)) + (fabsf(Bx) + fabsf(By))) + (fabsf(Cx) + fabsf(Cy));
        float Mz = lmax(lmax(fabsf(Az), fabsf(Bz)), fabsf(Cz));
        float E = (r->eo + (r->ed + 5.0f * BVH_ROUND) * Mz) + (2.0f * BVH_ROUND) * P;
        float err = P * ((E + E) + (2.0f * BVH_ROUND) * P) + (E + E) * E, nerr = -err;
        int outside = mx > err && mn < nerr;
        same = mn > err || mx < nerr;
        zl = !(same || outside);
    }
    hit->tri = -1;
    if (zl) {
        float t, b1, b2;
        if (!corners_exact(v0, v1, v2, r, 0.0f, INFINITY, &t, &b1, &b2))
            return 0;
        hit->t = t, hit->b1 = b1, hit->b2 = b2, hit->tri = id;
        return 1;
    }
    if (!same)
        return 0;
    {
        float det = (U + V) + W;
        float T = (U * (sz * Az) + V * (sz * Bz)) + W * (sz * Cz);
        float Ts = signbit(det) ? -T : T, adet = fabsf(det), t;
        if (!(det != 0) || !(Ts > 0.0f * adet) || !(Ts <= INFINITY * adet))
            return 0;
        t = T / det;
        if (!(t > 0.0f))
            return 0;
        hit->t = t;
        hit->b1 = V / det;
        hit->b2 = W / det;
        hit->tri = id;
        return 1;
    }
}

int bvh_tri_hit4(const bvh_ray r[4], const float *vtx, const int32_t *tris, const int32_t id[4], bvh_hit hit[4])
{
    const int kx = r[0].kx, ky = r[0].ky, kz = r[0].kz;
    const float *p[4][3];
    int l, c, act = 0, first = -1, took = 0;
    for (l = 0; l < 4; l++)
        hit[l].tri = -1;
    for (l = 0; l < 4; l++) {
        if (id[l] < 0)
            continue;
        act |= 1 << l;
        if (first < 0)
            first = l;
        /* one origin (same bits), one shear, exact-ray error fields set: else one by one */
        if (r[l].kx != kx || r[l].ky != ky || r[l].kz != kz || memcmp(r[l].o, r[0].o, sizeof r[0].o) ||
            (r[l].eo == 0 && r[l].ed == 0)) {
            int q;
            for (q = 0; q < 4; q++) {
                const int32_t *tv = tris + 3 * (size_t)(id[q] < 0 ? 0 : id[q]);
                if (id[q] >= 0 && bvh_tri_hit(&r[q], vtx + 3 * (size_t)tv[0], vtx + 3 * (size_t)tv[1],
                                              vtx + 3 * (size_t)tv[2], id[q], &hit[q]))
                    took |= 1 << q;
            }
            return took;
        }
    }
    if (!act)
        return 0;
    for (l = 0; l < 4; l++) {
        const int32_t *tv = tris + 3 * (size_t)id[id[l] < 0 ? first : l];
        for (c = 0; c < 3; c++)
            p[l][c] = vtx + 3 * (size_t)tv[c];
    }
    {
        /* tri4_test's lane operations, one ray per lane (its own sx, sy,
         * sz and error fields) */
        const __m128 ox = _mm_set1_ps(r[0].o[kx]), oy = _mm_set1_ps(r[0].o[ky]), oz = _mm_set1_ps(r[0].o[kz]);
        const __m128 sx = _mm_setr_ps(r[0].sx, r[1].sx, r[2].sx, r[3].sx);
        const __m128 sy = _mm_setr_ps(r[0].sy, r[1].sy, r[2].sy, r[3].sy);
        const __m128 sz = _mm_setr_ps(r[0].sz, r[1].sz, r[2].sz, r[3].sz);
        const __m128 eo = _mm_setr_ps(r[0].eo, r[1].eo, r[2].eo, r[3].eo);
        const __m128 edc = _mm_setr_ps(r[0].ed + 5.0f * BVH_ROUND, r[1].ed + 5.0f * BVH_ROUND,
                                       r[2].ed + 5.0f * BVH_ROUND, r[3].ed + 5.0f * BVH_ROUND);
        const __m128 zero = _mm_setzero_ps(), absm = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        const __m128 u2 = _mm_set1_ps(2.0f * BVH_ROUND);
#define TH4_LD(c, k) _mm_setr_ps(p[0][c][k], p[1][c][k], p[2][c][k], p[3][c][k])
        __m128 Az = _mm_sub_ps(TH4_LD(0, kz), oz), Bz = _mm_sub_ps(TH4_LD(1, kz), oz), Cz = _mm_sub_ps(TH4_LD(2, kz), oz);
        __m128 Ax = _mm_sub_ps(_mm_sub_ps(TH4_LD(0, kx), ox), _mm_mul_ps(sx, Az));
        __m128 Ay = _mm_sub_ps(_mm_sub_ps(TH4_LD(0, ky), oy), _mm_mul_ps(sy, Az));
        __m128 Bx = _mm_sub_ps(_mm_sub_ps(TH4_LD(1, kx), ox), _mm_mul_ps(sx, Bz));
        __m128 By = _mm_sub_ps(_mm_sub_ps(TH4_LD(1, ky), oy), _mm_mul_ps(sy, Bz));
        __m128 Cx = _mm_sub_ps(_mm_sub_ps(TH4_LD(2, kx), ox), _mm_mul_ps(sx, Cz));
        __m128 Cy = _mm_sub_ps(_mm_sub_ps(TH4_LD(2, ky), oy), _mm_mul_ps(sy, Cz));
#undef TH4_LD
        __m128 U = _mm_sub_ps(_mm_mul_ps(Cx, By), _mm_mul_ps(Cy, Bx));
        __m128 V = _mm_sub_ps(_mm_mul_ps(Ax, Cy), _mm_mul_ps(Ay, Cx));
        __m128 W = _mm_sub_ps(_mm_mul_ps(Bx, Ay), _mm_mul_ps(By, Ax));
        __m128 mn = _mm_min_ps(_mm_min_ps(U, V), W), mx = _mm_max_ps(_mm_max_ps(U, V), W);
        __m128 P = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_and_ps(Ax, absm), _mm_and_ps(Ay, absm)),
                                         _mm_add_ps(_mm_and_ps(Bx, absm), _mm_and_ps(By, absm))),
                              _mm_add_ps(_mm_and_ps(Cx, absm), _mm_and_ps(Cy, absm)));
        __m128 Mz = _mm_max_ps(_mm_max_ps(_mm_and_ps(Az, absm), _mm_and_ps(Bz, absm)), _mm_and_ps(Cz, absm));
        __m128 E = _mm_add_ps(_mm_add_ps(eo, _mm_mul_ps(edc, Mz)), _mm_mul_ps(u2, P));
        __m128 err = _mm_add_ps(_mm_mul_ps(P, _mm_add_ps(_mm_add_ps(E, E), _mm_mul_ps(u2, P))),
                                _mm_mul_ps(_mm_add_ps(E, E), E));
        __m128 nerr = _mm_xor_ps(err, _mm_set1_ps(-0.0f));
        __m128 outside = _mm_and_ps(_mm_cmpgt_ps(mx, err), _mm_cmplt_ps(mn, nerr));
        __m128 same = _mm_or_ps(_mm_cmpgt_ps(mn, err), _mm_cmplt_ps(mx, nerr));
        int zm = ~_mm_movemask_ps(_mm_or_ps(same, outside)) & act;
        int m = _mm_movemask_ps(same) & act & ~zm;
        if (m) {
            __m128 det = _mm_add_ps(_mm_add_ps(U, V), W), T, sgn, Ts, adet, valid;
            _Alignas(16) float tt[4], b1[4], b2[4];
            Az = _mm_mul_ps(sz, Az);
            Bz = _mm_mul_ps(sz, Bz);
            Cz = _mm_mul_ps(sz, Cz);
            T = _mm_add_ps(_mm_add_ps(_mm_mul_ps(U, Az), _mm_mul_ps(V, Bz)), _mm_mul_ps(W, Cz));
            sgn = _mm_and_ps(det, _mm_set1_ps(-0.0f));
            Ts = _mm_xor_ps(T, sgn);
            adet = _mm_xor_ps(det, sgn);
            valid = _mm_cmpneq_ps(det, zero);
            valid = _mm_and_ps(valid, _mm_cmpgt_ps(Ts, _mm_mul_ps(zero, adet)));
            valid = _mm_and_ps(valid, _mm_cmple_ps(Ts, _mm_mul_ps(_mm_set1_ps(INFINITY), adet)));
            T = _mm_div_ps(T, det);
            valid = _mm_and_ps(valid, _mm_cmpgt_ps(T, zero));
            m &= _mm_movemask_ps(valid);
            _mm_store_ps(tt, T);
            _mm_store_ps(b1, _mm_div_ps(V, det));
            _mm_store_ps(b2, _mm_div_ps(W, det));
            for (; m; m &= m - 1) {
                l = __builtin_ctz((unsigned)m);
                hit[l].t = tt[l], hit[l].b1 = b1[l], hit[l].b2 = b2[l], hit[l].tri = id[l];
                took |= 1 << l;
            }
        }
        for (; zm; zm &= zm - 1) {
            float t, b1, b2;
            l = __builtin_ctz((unsigned)zm);
            if (corners_exact(p[l][0], p[l][1], p[l][2], &r[l], 0.0f, INFINITY, &t, &b1, &b2)) {
                hit[l].t = t, hit[l].b1 = b1, hit[l].b2 = b2, hit[l].tri = id[l];
                took |= 1 << l;
            }
        }
    }
    return took;
}

int bvh_tri_intersect(const bvh_ray *r, const float *v0, const float *v1, const float *v2,
                      float tmin, float tmax, bvh_hit *hit)
{
    bvh_tri4 blk;
    int k, c;
    float best = tmax;
    const float *v[3];
    v[0] = v0;
    v[1] = v1;
    v[2] = v2;
    memset(&blk, 0, sizeof blk);
    for (c = 0; c < 3; c++)
        for (k = 0; k < 3; k++)
            blk.v[c][k][0] = v[c][k];
    blk.id[0] = 0;
    blk.id[1] = blk.id[2] = blk.id[3] = -1;
    hit->tri = -1;
    if (!block_test(&blk, r, tmin, &best, hit, 0))
        return 0;
    return 1;
}
