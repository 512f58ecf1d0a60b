/* texture.c - texture images: mip chains (box-filtered halvings, Williams
 * 1983 "Pyramidal parametrics"), trilinear filtering with repeat wrap and a
 * simple anisotropic extension (several trilinear probes along the major
 * axis of the pixel footprint, as in Schilling et al. 1996 "Texram"), and
 * procedural textures (checker, neutral ground).  Lookups run four at a
 * time (tex_sample is one lane of it; tex_sample8 eight at a time in AVX2,
 * the same colours) in SSE4.1, or in AVX2 + FMA where the
 * CPU has them (checked at run time: the build targets x86-64-v2); the two
 * paths pick the same probes and levels and agree within 1/255 per channel
 * (tests/c/test_texture.c checks both against a double-precision reference
 * of the definition in texture.h).  GPL-2.0-or-later. */
#include "texture.h"

#include <immintrin.h>
#include <math.h>
#include <smmintrin.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/** Most mip levels (a 2^31 texture side). */
#define TEX_MAX_LEVELS 32

/* The mip chain: level 0 is the image itself (rows w texels apart);
 * every further level is stored with one more column and one more row,
 * copies of its column 0 and row 0, so the two texels of a bilinear
 * lookup's row are always side by side (one 8-byte load) and its second
 * row is always the next one: row stride w + 1 texels.  Memory: about a
 * third of the image (the levels 1 .. n - 1 and their wrap copies). */
typedef struct tex_mips {
    int32_t rec[4];                 /* w, h, n - 1, -1 if (w + 1) (h + 1) 4 < 2^31 (tex_sample4_avx2) */
    int n;                          /* levels, level 0 the image */
    int w[TEX_MAX_LEVELS], h[TEX_MAX_LEVELS];
    uint8_t *lv[TEX_MAX_LEVELS];    /* lv[0] borrowed from the image; the rest (w + 1) x (h + 1), owned */
} tex_mips;

static void mips_free(tex_mips *m)
{
    int i;
    for (i = 1; i < m->n; i++)
        trs_mfree(m->lv[i]);
    trs_mfree(m);
}

void trs_image_clear(trs_image *img)
{
    if (!img)
        return;
    if (img->mips)
        mips_free(img->mips);
    trs_mfree(img->rgba);
    img->rgba = NULL;
    img->mips = NULL;
    img->w = img->h = 0;
}

/* the wrap copies of level @p px (w x h, stride w + 1): column w = column
 * 0, row h = row 0 */
static void mips_pad(uint8_t *px, int w, int h)
{
    const size_t st = (size_t)w + 1;
    int y;
    for (y = 0; y < h; y++)
        memcpy(px + ((size_t)y * st + (size_t)w) * 4, px + (size_t)y * st * 4, 4);
    memcpy(px + (size_t)h * st * 4, px, st * 4);
}

int tex_build_mips(trs_image *img)
{
    tex_mips *m;
    int y;
    if (img->mips || !img->rgba || img->w <= 0 || img->h <= 0)
        return TRS_OK;
    m = trs_calloc(1, sizeof *m);
    if (!m)
        return TRS_ERR_NOMEM;
    m->w[0] = img->w;
    m->h[0] = img->h;
    m->lv[0] = img->rgba;
    m->n = 1;
    while ((m->w[m->n - 1] > 1 || m->h[m->n - 1] > 1) && m->n < TEX_MAX_LEVELS) {
        const int pw = m->w[m->n - 1], ph = m->h[m->n - 1];
        const int w = pw > 1 ? pw / 2 : 1, h = ph > 1 ? ph / 2 : 1;
        const size_t ps = (size_t)pw + (m->n > 1), st = (size_t)w + 1; /* row strides */
        const uint8_t *src = m->lv[m->n - 1];
        uint8_t *dst = trs_mallocarray(st * ((size_t)h + 1), 4);
        int x, c;
        if (!dst) {
            mips_free(m);
            return TRS_ERR_NOMEM;
        }
        for (y = 0; y < h; y++) {
            const size_t y0 = (size_t)TRS_MIN(2 * y, ph - 1), y1 = (size_t)TRS_MIN(2 * y + 1, ph - 1);
            for (x = 0; x < w; x++) {
                const size_t x0 = (size_t)TRS_MIN(2 * x, pw - 1), x1 = (size_t)TRS_MIN(2 * x + 1, pw - 1);
                for (c = 0; c < 4; c++) {
                    unsigned sum = (unsigned)src[(y0 * ps + x0) * 4 + (size_t)c] + src[(y0 * ps + x1) * 4 + (size_t)c] +
                                   src[(y1 * ps + x0) * 4 + (size_t)c] + src[(y1 * ps + x1) * 4 + (size_t)c];
                    dst[((size_t)y * st + (size_t)x) * 4 + (size_t)c] = (uint8_t)((sum + 2) / 4);
                }
            }
        }
        mips_pad(dst, w, h);
        m->w[m->n] = w;
        m->h[m->n] = h;
        m->lv[m->n] = dst;
        m->n++;
    }
    m->rec[0] = img->w, m->rec[1] = img->h, m->rec[2] = m->n - 1;
    m->rec[3] = ((int64_t)img->w + 1) * ((int64_t)img->h + 1) <= INT32_MAX / 4 ? -1 : 0;
    img->mips = m;
    return TRS_OK;
}

static inline int wrap_i(int i, int n)
{
    i %= n;
    return i < 0 ? i + n : i;
}

/* ---- the footprint (shared by both paths) -----------------------------------
 *
 * Four lookups' footprints, probe counts and levels in SSE4.1 vectors,
 * without square roots or divisions: with L and S the squared major and
 * minor axes (texels), round(major / minor) >= k exactly when L >= (k -
 * 1/2)^2 S, so the probe count is 1 plus the number of those comparisons
 * that hold (k = 2 .. the limit), 1 / n and log2 n come from tables along
 * the same comparisons, and lod = log2(L) / 2 - log2 n, log2 from the
 * float's exponent plus a cubic in its mantissa (error below 7e-4, 3.2e-4
 * of a level after the halving).  Plain mul / add (no contraction under
 * -std=c11), so both paths pick the same probes and levels. */

/* (k - 1/2)^2, 1 / k and log2 k for probe counts k = 0 .. TEX_MAX_ANISO */
static const float tex_T[TEX_MAX_ANISO + 1] = {0, 0, 2.25f, 6.25f, 12.25f, 20.25f, 30.25f, 42.25f, 56.25f};
static const float tex_inv[TEX_MAX_ANISO + 1] = {
    1, 1, 0.5f, 1.0f / 3.0f, 0.25f, 0.2f, 1.0f / 6.0f, 1.0f / 7.0f, 0.125f};
static const float tex_l2[TEX_MAX_ANISO + 1] = {
    0, 0, 1, 1.5849625007f, 2, 2.3219280949f, 2.5849625007f, 2.8073549221f, 3};

/* log2(x) / 2 - d for x > 0 finite (error of log2 below 7e-4; +inf gives
 * about 64 - d): the exponent, and a cubic in the mantissa m in [1, 2)
 * (halved coefficients), evaluated as (c0 + c1 m) + m^2 (c2 + c3 m) and
 * the exponent's part beside it, for a short dependency chain */
static inline __m128 half_log2_sub(__m128 x, __m128 d)
{
    const __m128i i = _mm_castps_si128(x);
    const __m128 e = _mm_sub_ps(
        _mm_mul_ps(_mm_cvtepi32_ps(_mm_sub_epi32(_mm_srli_epi32(i, 23), _mm_set1_epi32(127))), _mm_set1_ps(0.5f)), d);
    const __m128 m =
        _mm_castsi128_ps(_mm_or_si128(_mm_and_si128(i, _mm_set1_epi32(0x7fffff)), _mm_set1_epi32(0x3f800000)));
    const __m128 lo = _mm_add_ps(_mm_mul_ps(_mm_set1_ps(1.52393818f), m), _mm_set1_ps(-1.07680869f));
    const __m128 hi = _mm_add_ps(_mm_mul_ps(_mm_set1_ps(0.07912363f), m), _mm_set1_ps(-0.52593452f));
    return _mm_add_ps(e, _mm_add_ps(lo, _mm_mul_ps(_mm_mul_ps(m, m), hi)));
}

/* x - floor(x) in [0, 1) on four lanes; NaN and infinite coordinates give
 * 0 (texel addresses always in bounds) */
static inline __m128 wrap01_4(__m128 x)
{
    x = _mm_sub_ps(x, _mm_floor_ps(x));
    return _mm_and_ps(_mm_cmplt_ps(x, _mm_set1_ps(1.0f)), x);
}

static inline float wrap01(float x)
{
    x -= floorf(x);
    return x < 1.0f ? x : 0.0f;
}

static inline __m128i set4i(int a, int b, int c, int d)
{
    return _mm_insert_epi32(_mm_insert_epi32(_mm_insert_epi32(_mm_cvtsi32_si128(a), b, 1), c, 2), d, 3);
}

/** What footprint4 finds for four lookups. */
typedef struct tex_fp {
    __m128 uw, vw;     /* wrapped coordinates */
    __m128 mu, mv;     /* the major axis (uv) */
    __m128 invn;       /* 1 / probe count */
    __m128 fe;         /* weight of level lvB (0: lvA alone) */
    __m128i n4;        /* probes; 0: lane not looked up */
    __m128i w0, h0;    /* level-0 sizes */
    __m128i lvA, lvB;  /* the two levels (lvB = lvA where fe = 0) */
    int live, nmax;    /* lanes with probes, most probes */
} tex_fp;

/* lane masks of a 4-bit lane set */
static const int32_t tex_lanes[16][4] = {
    {0, 0, 0, 0},  {-1, 0, 0, 0},  {0, -1, 0, 0},  {-1, -1, 0, 0},  {0, 0, -1, 0},  {-1, 0, -1, 0},
    {0, -1, -1, 0}, {-1, -1, -1, 0}, {0, 0, 0, -1}, {-1, 0, 0, -1}, {0, -1, 0, -1}, {-1, -1, 0, -1},
    {0, 0, -1, -1}, {-1, 0, -1, -1}, {0, -1, -1, -1}, {-1, -1, -1, -1}};

/* The definition in texture.h on four lanes: level-0 sizes w0 x h0, last
 * level indices nl, lanes without mips in nomip. */
static inline __attribute__((always_inline)) void footprint4(__m128i w0, __m128i h0, __m128 nl, __m128i nomip,
                                                             const float u[4], const float v[4],
                                                             const float dux[4], const float dvx[4],
                                                             const float duy[4], const float dvy[4],
                                                             int max_aniso, int lanes, tex_fp *F)
{
    const int fast = max_aniso < 0;
    int amax = fast ? -max_aniso : max_aniso, k;
    __m128 wf, hf, ax, ay, bx, by, la, lb, sel, L, S, flat, invn, l2n, lod, fr, c1, mid;
    __m128i n4, l0, idle;
    const __m128i lanem = _mm_loadu_si128((const __m128i *)(const void *)tex_lanes[lanes & 15]);
    if (amax > TEX_MAX_ANISO)
        amax = TEX_MAX_ANISO;
    if (amax < 1)
        amax = 1;
    F->w0 = w0;
    F->h0 = h0;
    wf = _mm_cvtepi32_ps(F->w0);
    hf = _mm_cvtepi32_ps(F->h0);
    F->uw = wrap01_4(_mm_loadu_ps(u));
    F->vw = wrap01_4(_mm_loadu_ps(v));
    ax = _mm_mul_ps(_mm_loadu_ps(dux), wf);
    ay = _mm_mul_ps(_mm_loadu_ps(dvx), hf);
    bx = _mm_mul_ps(_mm_loadu_ps(duy), wf);
    by = _mm_mul_ps(_mm_loadu_ps(dvy), hf);
    la = _mm_add_ps(_mm_mul_ps(ax, ax), _mm_mul_ps(ay, ay));
    lb = _mm_add_ps(_mm_mul_ps(bx, bx), _mm_mul_ps(by, by));
    sel = _mm_cmpge_ps(la, lb);
    L = _mm_blendv_ps(lb, la, sel);
    S = _mm_blendv_ps(la, lb, sel);
    /* one bilinear lookup of level 0: a NaN footprint, major <= 1, no mips */
    flat = _mm_or_ps(_mm_or_ps(_mm_cmpunord_ps(la, lb), _mm_cmple_ps(L, _mm_set1_ps(1.0f))), _mm_castsi128_ps(nomip));
    /* the major axis; 0 for a flat lookup (its one probe, s = 0, stays at
     * the centre even for a NaN axis) */
    F->mu = _mm_andnot_ps(flat, _mm_blendv_ps(_mm_loadu_ps(duy), _mm_loadu_ps(dux), sel));
    F->mv = _mm_andnot_ps(flat, _mm_blendv_ps(_mm_loadu_ps(dvy), _mm_loadu_ps(dvx), sel));
    n4 = _mm_set1_epi32(1);
    invn = _mm_set1_ps(1.0f);
    l2n = _mm_setzero_ps();
    for (k = 2; k <= TEX_MAX_ANISO; k++) { /* unrolled; past the limit L >= inf S fails */
        const __m128 ge = _mm_cmpge_ps(L, _mm_mul_ps(_mm_set1_ps(k <= amax ? tex_T[k] : INFINITY), S));
        n4 = _mm_sub_epi32(n4, _mm_castps_si128(ge));
        invn = _mm_blendv_ps(invn, _mm_set1_ps(tex_inv[k]), ge);
        l2n = _mm_blendv_ps(l2n, _mm_set1_ps(tex_l2[k]), ge);
    }
    n4 = _mm_blendv_epi8(n4, _mm_set1_epi32(1), _mm_castps_si128(flat));
    F->invn = _mm_blendv_ps(invn, _mm_set1_ps(1.0f), flat);
    lod = half_log2_sub(L, l2n);
    /* the levels: lod clamped to [0, the last level] (0 for a flat
     * lookup; max gives 0 for a NaN), level floor(lod) blended with the
     * next by the fraction (the fast mode's fraction as the definition's;
     * its "<= 0.25: level 0" is that rule's f <= 0.25) */
    c1 = _mm_andnot_ps(flat, _mm_cmpge_ps(lod, nl));
    /* the last level is 1 x 1 (tex_build_mips goes down to it): there
     * every probe reads its one texel, so one probe gives their mean */
    n4 = _mm_blendv_epi8(n4, _mm_set1_epi32(1), _mm_castps_si128(c1));
    F->invn = _mm_blendv_ps(F->invn, _mm_set1_ps(1.0f), c1);
    F->mu = _mm_andnot_ps(c1, F->mu);
    F->mv = _mm_andnot_ps(c1, F->mv);
    lod = _mm_andnot_ps(flat, _mm_min_ps(_mm_max_ps(lod, _mm_setzero_ps()), nl));
    l0 = _mm_cvttps_epi32(lod);
    fr = _mm_sub_ps(lod, _mm_cvtepi32_ps(l0));
    if (fast) {
        const __m128 up = _mm_cmpge_ps(fr, _mm_set1_ps(0.75f));
        l0 = _mm_sub_epi32(l0, _mm_castps_si128(up));
        fr = _mm_andnot_ps(_mm_or_ps(up, _mm_cmple_ps(fr, _mm_set1_ps(0.25f))),
                           _mm_mul_ps(_mm_set1_ps(2.0f), _mm_sub_ps(fr, _mm_set1_ps(0.25f))));
    }
    mid = _mm_cmpgt_ps(fr, _mm_setzero_ps());
    F->lvA = l0;
    F->fe = fr;
    F->lvB = _mm_sub_epi32(l0, _mm_castps_si128(mid));
    /* lanes not asked for: no probes, level 0 */
    n4 = _mm_and_si128(n4, lanem);
    idle = _mm_cmpeq_epi32(n4, _mm_setzero_si128());
    F->lvA = _mm_andnot_si128(idle, F->lvA);
    F->lvB = _mm_andnot_si128(idle, F->lvB);
    F->fe = _mm_andnot_ps(_mm_castsi128_ps(idle), F->fe);
    F->n4 = n4;
    F->live = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(n4, _mm_setzero_si128())));
    {
        __m128i t = _mm_max_epi32(n4, _mm_shuffle_epi32(n4, _MM_SHUFFLE(1, 0, 3, 2)));
        F->nmax = _mm_cvtsi128_si32(_mm_max_epi32(t, _mm_shuffle_epi32(t, _MM_SHUFFLE(2, 3, 0, 1))));
    }
}

/* footprint4 of images im[0..3] (all valid), their sizes, last levels and
 * whether they have mips read from the images. */
static inline __attribute__((always_inline)) void footprint_of(const trs_image *const im[4], const float u[4],
                                                               const float v[4], const float dux[4],
                                                               const float dvx[4], const float duy[4],
                                                               const float dvy[4], int max_aniso, int lanes,
                                                               tex_fp *F)
{
#define NL(l) (im[l]->mips ? ((const tex_mips *)im[l]->mips)->n - 1 : 0)
    footprint4(set4i(im[0]->w, im[1]->w, im[2]->w, im[3]->w), set4i(im[0]->h, im[1]->h, im[2]->h, im[3]->h),
               _mm_cvtepi32_ps(set4i(NL(0), NL(1), NL(2), NL(3))),
               set4i(-!im[0]->mips, -!im[1]->mips, -!im[2]->mips, -!im[3]->mips), u, v, dux, dvx, duy, dvy,
               max_aniso, lanes, F);
#undef NL
}

/* ---- the SSE path -------------------------------------------------------- */

/* Bilinear lookup at one level, in texel units (0 .. 255 per channel);
 * u, v already reduced to [0, 1). */
static inline __attribute__((always_inline)) __m128 bilinear(const uint8_t *px, int w, int h, int st, float u,
                                                              float v)
{
    float x = u * (float)w - 0.5f, y = (1.0f - v) * (float)h - 0.5f;
    float fx0 = floorf(x), fy0 = floorf(y);
    float fx = x - fx0, fy = y - fy0;
    int x0 = (int)fx0, y0 = (int)fy0, x1, y1;
    const uint8_t *r0, *r1;
    __m128 a, b, c, d;
    if (x0 < 0)
        x0 += w;
    else if (x0 >= w)
        x0 -= w;
    if (y0 < 0)
        y0 += h;
    else if (y0 >= h)
        y0 -= h;
    x1 = x0 + 1 >= w ? 0 : x0 + 1;
    y1 = y0 + 1 >= h ? 0 : y0 + 1;
    r0 = px + (size_t)y0 * (size_t)st * 4;
    r1 = px + (size_t)y1 * (size_t)st * 4;
#define TEXEL(row, xx)                                                                             \
    _mm_cvtepi32_ps(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(*(const int32_t *)(const void *)((row) + (size_t)(xx) * 4))))
    a = TEXEL(r0, x0);
    b = TEXEL(r0, x1);
    c = TEXEL(r1, x0);
    d = TEXEL(r1, x1);
#undef TEXEL
    /* lerp along x on both rows, then along y */
    a = _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), _mm_set1_ps(fx)));
    c = _mm_add_ps(c, _mm_mul_ps(_mm_sub_ps(d, c), _mm_set1_ps(fx)));
    return _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(c, a), _mm_set1_ps(fy)));
}

/** Which levels a lookup blends: level l (w x h texels at px, rows st
 *  texels apart), and with weight f > 0 the next one (w2 x h2 at px2, rows
 *  st2 apart). */
typedef struct tex_lv {
    const uint8_t *px, *px2;
    int w, h, w2, h2, st, st2;
    float f;
} tex_lv;

/* Both bilinear lookups of a trilinear probe, the texel addressing of the
 * two levels in one vector (lanes x, y of level 1, x, y of level 2): the
 * same operations per coordinate as bilinear(). */
static inline __attribute__((always_inline)) __m128 trilinear2(const tex_lv *L, float u, float v)
{
    const __m128i size = _mm_setr_epi32(L->w, L->h, L->w2, L->h2), zero = _mm_setzero_si128();
    const float iv = 1.0f - v;
    __m128 t = _mm_sub_ps(_mm_mul_ps(_mm_setr_ps(u, iv, u, iv), _mm_cvtepi32_ps(size)), _mm_set1_ps(0.5f));
    __m128 t0 = _mm_floor_ps(t);
    __m128i i0 = _mm_cvttps_epi32(t0), i1;
    _Alignas(16) float fr[4];
    _Alignas(16) int32_t a[4], b[4];
    const uint8_t *r0, *r1, *s0, *s1;
    __m128 c00, c01, c10, c11, d00, d01, d10, d11, c, d;
    _mm_store_ps(fr, _mm_sub_ps(t, t0));
    i0 = _mm_add_epi32(i0, _mm_and_si128(_mm_cmplt_epi32(i0, zero), size));
    i0 = _mm_sub_epi32(i0, _mm_andnot_si128(_mm_cmplt_epi32(i0, size), size));
    i1 = _mm_add_epi32(i0, _mm_set1_epi32(1));
    i1 = _mm_and_si128(i1, _mm_cmplt_epi32(i1, size));
    _mm_store_si128((__m128i *)(void *)a, i0);
    _mm_store_si128((__m128i *)(void *)b, i1);
    r0 = L->px + (size_t)a[1] * (size_t)L->st * 4;
    r1 = L->px + (size_t)b[1] * (size_t)L->st * 4;
    s0 = L->px2 + (size_t)a[3] * (size_t)L->st2 * 4;
    s1 = L->px2 + (size_t)b[3] * (size_t)L->st2 * 4;
#define TEXEL(row, xx)                                                                             \
    _mm_cvtepi32_ps(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(*(const int32_t *)(const void *)((row) + (size_t)(xx) * 4))))
    c00 = TEXEL(r0, a[0]);
    c01 = TEXEL(r0, b[0]);
    c10 = TEXEL(r1, a[0]);
    c11 = TEXEL(r1, b[0]);
    d00 = TEXEL(s0, a[2]);
    d01 = TEXEL(s0, b[2]);
    d10 = TEXEL(s1, a[2]);
    d11 = TEXEL(s1, b[2]);
#undef TEXEL
    c00 = _mm_add_ps(c00, _mm_mul_ps(_mm_sub_ps(c01, c00), _mm_set1_ps(fr[0])));
    c10 = _mm_add_ps(c10, _mm_mul_ps(_mm_sub_ps(c11, c10), _mm_set1_ps(fr[0])));
    c = _mm_add_ps(c00, _mm_mul_ps(_mm_sub_ps(c10, c00), _mm_set1_ps(fr[1])));
    d00 = _mm_add_ps(d00, _mm_mul_ps(_mm_sub_ps(d01, d00), _mm_set1_ps(fr[2])));
    d10 = _mm_add_ps(d10, _mm_mul_ps(_mm_sub_ps(d11, d10), _mm_set1_ps(fr[2])));
    d = _mm_add_ps(d00, _mm_mul_ps(_mm_sub_ps(d10, d00), _mm_set1_ps(fr[3])));
    return _mm_add_ps(c, _mm_mul_ps(_mm_sub_ps(d, c), _mm_set1_ps(L->f)));
}

static inline __attribute__((always_inline)) __m128 probe(const tex_lv *L, float u, float v)
{
    if (L->f > 0.0f)
        return trilinear2(L, u, v);
    return bilinear(L->px, L->w, L->h, L->st, u, v);
}

/* lanes not asked for stand in with the first one asked for; 0: none */
static inline int stand_ins(const trs_image *const img[4], int lanes, const trs_image *im[4])
{
    int first, l;
    if (!(lanes & 15))
        return 0;
    first = __builtin_ctz((unsigned)lanes & 15u);
    for (l = 0; l < 4; l++)
        im[l] = lanes >> l & 1 ? img[l] : img[first];
    return 1;
}

/* tex_sample4 with SSE4.1 for images of any size (size_t texel offsets):
 * the footprints in vectors, the probes one lane at a time, interleaved */
static void tex_sample4_sse_lanes(const trs_image *const img[4], const float u[4], const float v[4],
                                  const float dux[4], const float dvx[4], const float duy[4], const float dvy[4],
                                  int max_aniso, int lanes, float out[4][4])
{
    _Alignas(16) float uw[4], vw[4], mu[4], mv[4], invn[4], fe[4];
    _Alignas(16) int32_t n[4], la[4], lb[4];
    const trs_image *im[4];
    tex_lv L[4];
    tex_fp F;
    __m128 acc[4];
    int l, i;
    if (!stand_ins(img, lanes, im))
        return;
    footprint_of(im, u, v, dux, dvx, duy, dvy, max_aniso, lanes, &F);
    _mm_store_ps(uw, F.uw);
    _mm_store_ps(vw, F.vw);
    _mm_store_ps(mu, F.mu);
    _mm_store_ps(mv, F.mv);
    _mm_store_ps(invn, F.invn);
    _mm_store_ps(fe, F.fe);
    _mm_store_si128((__m128i *)(void *)n, F.n4);
    _mm_store_si128((__m128i *)(void *)la, F.lvA);
    _mm_store_si128((__m128i *)(void *)lb, F.lvB);
    for (l = 0; l < 4; l++) {
        const tex_mips *m = im[l]->mips;
        acc[l] = _mm_setzero_ps();
        if (!n[l])
            continue;
        L[l].f = fe[l];
        if (m) {
            L[l].px = m->lv[la[l]], L[l].w = m->w[la[l]], L[l].h = m->h[la[l]], L[l].st = L[l].w + (la[l] > 0);
            L[l].px2 = m->lv[lb[l]], L[l].w2 = m->w[lb[l]], L[l].h2 = m->h[lb[l]], L[l].st2 = L[l].w2 + (lb[l] > 0);
        } else { /* no mips: the image (level 0 alone) */
            L[l].px = L[l].px2 = im[l]->rgba;
            L[l].w = L[l].w2 = L[l].st = L[l].st2 = im[l]->w;
            L[l].h = L[l].h2 = im[l]->h;
        }
    }
    /* probe i of every lane in turn (independent lookups side by side) */
    for (i = 0; i < F.nmax; i++)
        for (l = 0; l < 4; l++) {
            float s;
            if (i >= n[l])
                continue;
            if (n[l] == 1) {
                acc[l] = probe(&L[l], uw[l], vw[l]);
                continue;
            }
            s = ((float)i + 0.5f) * invn[l] - 0.5f;
            acc[l] = _mm_add_ps(acc[l], probe(&L[l], wrap01(uw[l] + s * mu[l]), wrap01(vw[l] + s * mv[l])));
        }
    for (l = 0; l < 4; l++)
        if (n[l])
            _mm_storeu_ps(out[l], _mm_mul_ps(acc[l], _mm_set1_ps(invn[l] * (1.0f / 255.0f))));
}

int tex_debug_sse_lanes = 0;

/* channel c (0 .. 3) of four texels, as floats (one byte shuffle) */
static inline __m128 chan4(__m128i t, int c)
{
    return _mm_cvtepi32_ps(_mm_shuffle_epi8(
        t, _mm_add_epi32(_mm_add_epi8(_mm_set1_epi32(-0x7f7f8000) /* bytes 00 80 80 80 */, _mm_set1_epi32(c)),
                         _mm_setr_epi32(0, 4, 8, 12))));
}

/* One level's bilinear lookups of probe i for the four lanes (u, v in [0,
 * 1), level W x H texels at bp[l], rows St texels apart), weighted by sc
 * (a lane's level weight / (n 255), 0 past its probes) into the sums. */
static inline __attribute__((always_inline)) void sse_half(const uint8_t *const bp[4], __m128i Wi, __m128i Hi,
                                                           __m128i St, __m128 u, __m128 v, __m128 sc, __m128 acc[4])
{
    const __m128 W = _mm_cvtepi32_ps(Wi), H = _mm_cvtepi32_ps(Hi);
    const __m128i zero = _mm_setzero_si128(), one = _mm_set1_epi32(1);
    const __m128 x = _mm_sub_ps(_mm_mul_ps(u, W), _mm_set1_ps(0.5f));
    const __m128 y = _mm_sub_ps(_mm_sub_ps(H, _mm_mul_ps(v, H)), _mm_set1_ps(0.5f));
    const __m128 fx0 = _mm_floor_ps(x), fy0 = _mm_floor_ps(y);
    const __m128 frx = _mm_sub_ps(x, fx0), fry = _mm_sub_ps(y, fy0);
    const __m128 wy1 = _mm_mul_ps(sc, fry), wy0 = _mm_sub_ps(sc, wy1);
    const __m128 w01 = _mm_mul_ps(wy0, frx), w11 = _mm_mul_ps(wy1, frx);
    const __m128 w00 = _mm_sub_ps(wy0, w01), w10 = _mm_sub_ps(wy1, w11);
    __m128i x0 = _mm_cvttps_epi32(fx0), y0 = _mm_cvttps_epi32(fy0), x1, y1, r0, r1;
    _Alignas(16) uint32_t o00[4], o01[4], o10[4], o11[4];
    __m128i g00, g01, g10, g11;
    int c;
    /* u, v in [0, 1) put x, y in [-1/2, W - 1/2]: -1 is W - 1 (the clamp
     * keeps a rounding at a huge side in bounds); the second column and
     * row wrap */
    x0 = _mm_min_epi32(_mm_add_epi32(x0, _mm_and_si128(_mm_cmpgt_epi32(zero, x0), Wi)), _mm_sub_epi32(Wi, one));
    y0 = _mm_min_epi32(_mm_add_epi32(y0, _mm_and_si128(_mm_cmpgt_epi32(zero, y0), Hi)), _mm_sub_epi32(Hi, one));
    x1 = _mm_add_epi32(x0, one);
    x1 = _mm_and_si128(x1, _mm_cmpgt_epi32(Wi, x1));
    y1 = _mm_add_epi32(y0, one);
    y1 = _mm_and_si128(y1, _mm_cmpgt_epi32(Hi, y1));
    r0 = _mm_mullo_epi32(y0, St), r1 = _mm_mullo_epi32(y1, St);
    _mm_store_si128((__m128i *)(void *)o00, _mm_slli_epi32(_mm_add_epi32(r0, x0), 2));
    _mm_store_si128((__m128i *)(void *)o01, _mm_slli_epi32(_mm_add_epi32(r0, x1), 2));
    _mm_store_si128((__m128i *)(void *)o10, _mm_slli_epi32(_mm_add_epi32(r1, x0), 2));
    _mm_store_si128((__m128i *)(void *)o11, _mm_slli_epi32(_mm_add_epi32(r1, x1), 2));
#define LD(o, k) (*(const int32_t *)(const void *)(bp[k] + o[k]))
#define LD4(o) _mm_setr_epi32(LD(o, 0), LD(o, 1), LD(o, 2), LD(o, 3))
    g00 = LD4(o00), g01 = LD4(o01), g10 = LD4(o10), g11 = LD4(o11);
#undef LD4
#undef LD
    for (c = 0; c < 4; c++)
        acc[c] = _mm_add_ps(acc[c], _mm_add_ps(_mm_add_ps(_mm_mul_ps(w00, chan4(g00, c)), _mm_mul_ps(w01, chan4(g01, c))),
                                               _mm_add_ps(_mm_mul_ps(w10, chan4(g10, c)), _mm_mul_ps(w11, chan4(g11, c)))));
}

/* tex_sample4 with SSE4.1 (max_aniso < 0: the fast mode): the footprints
 * in vectors, then probe i of the four lanes in one step of two times four
 * bilinear lookups (levels A and B), four texel weights per lookup (as
 * the AVX2 path), texels one by one; a huge image (32-bit texel offsets)
 * takes tex_sample4_sse_lanes. */
static void tex_sample4_sse(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                            const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                            float out[4][4])
{
    const trs_image *im[4];
    const uint8_t *pa[4], *pb[4];
    _Alignas(16) int32_t la[4], lb[4];
    tex_fp F;
    __m128i WA, HA, WB, HB, SA, SB, idle;
    __m128 acc[4], k, wA, wB;
    int l, i;
    if (!stand_ins(img, lanes, im))
        return;
    for (l = 0; l < 4; l++)
        if (((int64_t)im[l]->w + 1) * ((int64_t)im[l]->h + 1) > INT32_MAX / 4 || tex_debug_sse_lanes) {
            tex_sample4_sse_lanes(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
            return;
        }
    footprint_of(im, u, v, dux, dvx, duy, dvy, max_aniso, lanes, &F);
    if (!F.live)
        return;
    /* idle lanes (weight 0) read level 0 of their stand-in image */
    idle = _mm_cmpeq_epi32(F.n4, _mm_setzero_si128());
    _mm_store_si128((__m128i *)(void *)la, _mm_andnot_si128(idle, F.lvA));
    _mm_store_si128((__m128i *)(void *)lb, _mm_andnot_si128(idle, F.lvB));
    for (l = 0; l < 4; l++) {
        const tex_mips *m = im[l]->mips;
        pa[l] = m ? m->lv[la[l]] : im[l]->rgba;
        pb[l] = m ? m->lv[lb[l]] : im[l]->rgba;
    }
    {
        /* level sizes max(w >> k, 1) (tex_build_mips), row strides w + 1
         * past level 0 */
        const __m128i one = _mm_set1_epi32(1);
        const __m128i a = _mm_load_si128((const __m128i *)(const void *)la), b = _mm_load_si128((const __m128i *)(const void *)lb);
        _Alignas(16) int32_t w0[4], h0[4], wa[4], ha[4], wb[4], hb[4];
        _mm_store_si128((__m128i *)(void *)w0, F.w0);
        _mm_store_si128((__m128i *)(void *)h0, F.h0);
        for (l = 0; l < 4; l++) {
            wa[l] = w0[l] >> la[l] > 1 ? w0[l] >> la[l] : 1, ha[l] = h0[l] >> la[l] > 1 ? h0[l] >> la[l] : 1;
            wb[l] = w0[l] >> lb[l] > 1 ? w0[l] >> lb[l] : 1, hb[l] = h0[l] >> lb[l] > 1 ? h0[l] >> lb[l] : 1;
        }
        WA = _mm_load_si128((const __m128i *)(const void *)wa), HA = _mm_load_si128((const __m128i *)(const void *)ha);
        WB = _mm_load_si128((const __m128i *)(const void *)wb), HB = _mm_load_si128((const __m128i *)(const void *)hb);
        SA = _mm_add_epi32(WA, _mm_and_si128(_mm_cmpgt_epi32(a, _mm_setzero_si128()), one));
        SB = _mm_add_epi32(WB, _mm_and_si128(_mm_cmpgt_epi32(b, _mm_setzero_si128()), one));
    }
    k = _mm_mul_ps(F.invn, _mm_set1_ps(1.0f / 255.0f));
    wB = _mm_mul_ps(k, F.fe);
    wA = _mm_sub_ps(k, wB);
    for (l = 0; l < 4; l++)
        acc[l] = _mm_setzero_ps();
    for (i = 0; i < F.nmax; i++) {
        const __m128 s = _mm_sub_ps(_mm_mul_ps(_mm_set1_ps((float)i + 0.5f), F.invn), _mm_set1_ps(0.5f));
        const __m128 up = wrap01_4(_mm_add_ps(_mm_mul_ps(s, F.mu), F.uw));
        const __m128 vp = wrap01_4(_mm_add_ps(_mm_mul_ps(s, F.mv), F.vw));
        const __m128 use = _mm_castsi128_ps(_mm_cmpgt_epi32(F.n4, _mm_set1_epi32(i)));
        sse_half(pa, WA, HA, SA, up, vp, _mm_and_ps(wA, use), acc);
        sse_half(pb, WB, HB, SB, up, vp, _mm_and_ps(wB, use), acc);
    }
    _MM_TRANSPOSE4_PS(acc[0], acc[1], acc[2], acc[3]);
    for (l = 0; l < 4; l++)
        if (F.live >> l & 1)
            _mm_storeu_ps(out[l], acc[l]);
}


/* ---- the wide path (AVX2 + FMA, chosen at run time) --------------------------
 *
 * tex_sample4_avx2 below: footprint4's probes and levels, then probe i of
 * the four lanes in one step of eight bilinear lookups (each probe's two
 * mip levels side by side), each lookup's four texel weights formed once
 * (bilinear weights times the level's weight times 1 / (n 255), 0 for a
 * lane past its probe count), per channel four FMAs into the sums; the
 * texels by two 8-byte loads per lookup from the padded levels, or one by
 * one where a lookup of the call reads level 0 (the image, unpadded; the
 * same texels, so the same colours).  The level in use: detected once
 * (CPU, TRS_TEX_SIMD), kept in an atomic; tex_simd_force is for tests and
 * benchmarks. */

static _Atomic int tex_simd = -1; /* resolved level, -1: not yet */

static int tex_simd_best(void)
{
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") ? TEX_SIMD_AVX2 : TEX_SIMD_SSE;
}

static int tex_simd_detect(void)
{
    const char *env = getenv("TRS_TEX_SIMD");
    if (env && strcmp(env, "sse") == 0)
        return TEX_SIMD_SSE;
    return tex_simd_best();
}

int tex_simd_level(void)
{
    int l = atomic_load_explicit(&tex_simd, memory_order_relaxed);
    if (l < 0) {
        l = tex_simd_detect();
        atomic_store_explicit(&tex_simd, l, memory_order_relaxed);
    }
    return l;
}

int tex_simd_force(int level)
{
    int prev = tex_simd_level(), best = tex_simd_best();
    if (level < 0)
        level = tex_simd_detect();
    if (level > best)
        level = best;
    atomic_store_explicit(&tex_simd, level, memory_order_relaxed);
    return prev;
}

#define TEX_AVX2 __attribute__((target("avx2,fma")))

/* wrap01_4 on eight lanes */
static inline TEX_AVX2 __m256 wrap01_8(__m256 x)
{
    x = _mm256_sub_ps(x, _mm256_floor_ps(x));
    return _mm256_and_ps(_mm256_cmp_ps(x, _mm256_set1_ps(1.0f), _CMP_LT_OQ), x);
}

/* channel c (0 .. 3) of eight texels, as floats (one byte shuffle) */
static inline TEX_AVX2 __m256 chan8(__m256i t, int c)
{
    const __m256i pick = _mm256_add_epi8(_mm256_set1_epi32(-0x7f7f8000) /* bytes 00 80 80 80 */, _mm256_set1_epi32(c));
    return _mm256_cvtepi32_ps(_mm256_shuffle_epi8(t, _mm256_add_epi32(pick, _mm256_setr_epi32(0, 4, 8, 12, 0, 4, 8, 12))));
}

static TEX_AVX2 void tex_sample4_avx2(const trs_image *const img[4], const float u[4], const float v[4],
                                      const float dux[4], const float dvx[4], const float duy[4],
                                      const float dvy[4], int max_aniso, int lanes, float out[4][4])
{
    const trs_image *im[4];
    const tex_mips *mm[4];
    const uint8_t *bp[8];
    tex_fp F;
    __m256i Wi, Hi, St;
    __m128i nli, lvA, lvB;
    int l, i, pad;
    if ((lanes & 15) == 15) {
        im[0] = img[0], im[1] = img[1], im[2] = img[2], im[3] = img[3];
    } else if (!stand_ins(img, lanes, im)) {
        return;
    }
    mm[0] = im[0]->mips, mm[1] = im[1]->mips, mm[2] = im[2]->mips, mm[3] = im[3]->mips;
    if (!mm[0] || !mm[1] || !mm[2] || !mm[3]) {
        tex_sample4_sse(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
        return;
    }
    {
        /* each lane's (w, h, last level, 32-bit offsets fit), transposed */
        const __m128i r0 = _mm_loadu_si128((const __m128i *)(const void *)mm[0]->rec);
        const __m128i r1 = _mm_loadu_si128((const __m128i *)(const void *)mm[1]->rec);
        const __m128i r2 = _mm_loadu_si128((const __m128i *)(const void *)mm[2]->rec);
        const __m128i r3 = _mm_loadu_si128((const __m128i *)(const void *)mm[3]->rec);
        const __m128i t0 = _mm_unpacklo_epi32(r0, r1), t1 = _mm_unpacklo_epi32(r2, r3);
        const __m128i t2 = _mm_unpackhi_epi32(r0, r1), t3 = _mm_unpackhi_epi32(r2, r3);
        if (_mm_movemask_ps(_mm_castsi128_ps(_mm_unpackhi_epi64(t2, t3))) != 15) {
            tex_sample4_sse(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out); /* a huge level */
            return;
        }
        nli = _mm_unpacklo_epi64(t2, t3);
        footprint4(_mm_unpacklo_epi64(t0, t1), _mm_unpackhi_epi64(t0, t1), _mm_cvtepi32_ps(nli), _mm_setzero_si128(),
                   u, v, dux, dvx, duy, dvy, max_aniso, lanes, &F);
    }
    if (!F.live)
        return;
    {
        /* each lane's two levels (idle lanes, weight 0, read the last
         * level of their stand-in image, in bounds); all of them past
         * level 0 (the image, unpadded): the padded layout's loads */
        const __m128i one1 = _mm_set1_epi32(1), idle = _mm_cmpeq_epi32(F.n4, _mm_setzero_si128());
        lvA = _mm_blendv_epi8(F.lvA, nli, idle);
        lvB = _mm_blendv_epi8(F.lvB, nli, idle);
        pad = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(lvA, _mm_setzero_si128()))) == 15;
#define LEVELS(l)                                                                                  \
    bp[l] = mm[l]->lv[_mm_extract_epi32(lvA, l)];                                                \
    bp[(l) + 4] = mm[l]->lv[_mm_extract_epi32(lvB, l)]
        LEVELS(0);
        LEVELS(1);
        LEVELS(2);
        LEVELS(3);
#undef LEVELS
        /* level sizes without loads: tex_build_mips halves (rounding
         * down, 1 at least), so level k of a w x h image is
         * max(w >> k, 1) x max(h >> k, 1) */
        Wi = _mm256_set_m128i(_mm_max_epi32(_mm_srlv_epi32(F.w0, lvB), one1), _mm_max_epi32(_mm_srlv_epi32(F.w0, lvA), one1));
        Hi = _mm256_set_m128i(_mm_max_epi32(_mm_srlv_epi32(F.h0, lvB), one1), _mm_max_epi32(_mm_srlv_epi32(F.h0, lvA), one1));
        /* row strides in texels: w + 1 past level 0, w at it */
        St = _mm256_sub_epi32(Wi, _mm256_cmpgt_epi32(_mm256_set_m128i(lvB, lvA), _mm256_setzero_si256()));
    }
    {
        const __m256 W = _mm256_cvtepi32_ps(Wi), Hm = _mm256_sub_ps(_mm256_cvtepi32_ps(Hi), _mm256_set1_ps(0.5f));
        const __m256 H = _mm256_cvtepi32_ps(Hi), half = _mm256_set1_ps(0.5f);
        const __m256i Sb = _mm256_slli_epi32(St, 2); /* row strides in bytes */
        const __m256i Wm1 = _mm256_sub_epi32(Wi, _mm256_set1_epi32(1)), Hm1 = _mm256_sub_epi32(Hi, _mm256_set1_epi32(1));
        const __m128 k = _mm_mul_ps(F.invn, _mm_set1_ps(1.0f / 255.0f));
        /* per lookup: the level's weight / (n 255) (levels A, then B) */
        const __m256 wl = _mm256_set_m128(_mm_mul_ps(k, F.fe), _mm_sub_ps(k, _mm_mul_ps(k, F.fe)));
        const __m256i n8 = _mm256_set_m128i(F.n4, F.n4), zero = _mm256_setzero_si256();
        /* both halves (levels A, B) of the eight lookups at the same points */
        const __m256 uw8 = _mm256_set_m128(F.uw, F.uw), vw8 = _mm256_set_m128(F.vw, F.vw);
        const __m256 mu8 = _mm256_set_m128(F.mu, F.mu), mv8 = _mm256_set_m128(F.mv, F.mv);
        const __m256 invn8 = _mm256_set_m128(F.invn, F.invn);
        __m256 s0 = _mm256_setzero_ps(), s1 = s0, s2 = s0, s3 = s0;
        for (i = 0; i < F.nmax; i++) {
            /* probe i: its point along the major axis (one probe: s = 0,
             * the centre, exactly) */
            const __m256 s = _mm256_fmsub_ps(_mm256_set1_ps((float)i + 0.5f), invn8, _mm256_set1_ps(0.5f));
            const __m256 u8 = wrap01_8(_mm256_fmadd_ps(s, mu8, uw8)), v8 = wrap01_8(_mm256_fmadd_ps(s, mv8, vw8));
            const __m256 sc = _mm256_and_ps(wl, _mm256_castsi256_ps(_mm256_cmpgt_epi32(n8, _mm256_set1_epi32(i))));
            __m256 x, y, fx0, fy0, frx, fry, wy0, wy1, w00, w01, w10, w11;
            __m256i x0, y0, g00, g01, g10, g11;
            /* texel coordinates, floors, fractions; the four weights */
            x = _mm256_fmsub_ps(u8, W, half);
            y = _mm256_fnmadd_ps(v8, H, Hm);
            fx0 = _mm256_floor_ps(x), fy0 = _mm256_floor_ps(y);
            frx = _mm256_sub_ps(x, fx0), fry = _mm256_sub_ps(y, fy0);
            wy1 = _mm256_mul_ps(sc, fry);
            wy0 = _mm256_sub_ps(sc, wy1);
            w01 = _mm256_mul_ps(wy0, frx), w11 = _mm256_mul_ps(wy1, frx);
            w00 = _mm256_sub_ps(wy0, w01), w10 = _mm256_sub_ps(wy1, w11);
            /* the first texel's column and row, wrapped into the level:
             * u, v in [0, 1) put x, y in [-1/2, W - 1/2], so -1 is W - 1;
             * the clamp keeps a rounding at a huge side in bounds */
            x0 = _mm256_cvttps_epi32(fx0), y0 = _mm256_cvttps_epi32(fy0);
            x0 = _mm256_min_epi32(_mm256_add_epi32(x0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, x0), Wi)), Wm1);
            y0 = _mm256_min_epi32(_mm256_add_epi32(y0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, y0), Hi)), Hm1);
            if (!pad) {
                /* level 0 among the lookups: the second column and row
                 * wrapped, texels one by one (the same texels) */
                _Alignas(32) uint32_t o00[8], o01[8], o10[8], o11[8];
                __m256i x1 = _mm256_add_epi32(x0, _mm256_set1_epi32(1)), y1 = _mm256_add_epi32(y0, _mm256_set1_epi32(1));
                __m256i r0 = _mm256_mullo_epi32(y0, St), r1;
                x1 = _mm256_and_si256(x1, _mm256_cmpgt_epi32(Wi, x1));
                y1 = _mm256_and_si256(y1, _mm256_cmpgt_epi32(Hi, y1));
                r1 = _mm256_mullo_epi32(y1, St);
                _mm256_store_si256((__m256i *)(void *)o00, _mm256_slli_epi32(_mm256_add_epi32(r0, x0), 2));
                _mm256_store_si256((__m256i *)(void *)o01, _mm256_slli_epi32(_mm256_add_epi32(r0, x1), 2));
                _mm256_store_si256((__m256i *)(void *)o10, _mm256_slli_epi32(_mm256_add_epi32(r1, x0), 2));
                _mm256_store_si256((__m256i *)(void *)o11, _mm256_slli_epi32(_mm256_add_epi32(r1, x1), 2));
#define LD(o, k) (*(const int32_t *)(const void *)(bp[k] + o[k]))
#define LD8(o) _mm256_setr_epi32(LD(o, 0), LD(o, 1), LD(o, 2), LD(o, 3), LD(o, 4), LD(o, 5), LD(o, 6), LD(o, 7))
                g00 = LD8(o00), g01 = LD8(o01), g10 = LD8(o10), g11 = LD8(o11);
#undef LD8
#undef LD
            } else {
                /* each lookup's two texel pairs by two 8-byte loads (rows
                 * y0 and y0 + 1), two lookups per 16 bytes, then the left
                 * and the right texels of the eight lookups apart */
                _Alignas(32) uint32_t o0[8], o1[8];
                const __m256i off = _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y0, St), x0), 2);
                _mm256_store_si256((__m256i *)(void *)o0, off);
                _mm256_store_si256((__m256i *)(void *)o1, _mm256_add_epi32(off, Sb));
#define PAIR(o, a, b)                                                                              \
    _mm_castpd_ps(_mm_loadh_pd(_mm_castsi128_pd(_mm_loadl_epi64((const __m128i *)(const void *)(bp[a] + o[a]))), \
                               (const double *)(const void *)(bp[b] + o[b])))
                {
                    const __m256 ra = _mm256_set_m128(PAIR(o0, 4, 5), PAIR(o0, 0, 1));
                    const __m256 rb = _mm256_set_m128(PAIR(o0, 6, 7), PAIR(o0, 2, 3));
                    const __m256 qa = _mm256_set_m128(PAIR(o1, 4, 5), PAIR(o1, 0, 1));
                    const __m256 qb = _mm256_set_m128(PAIR(o1, 6, 7), PAIR(o1, 2, 3));
                    g00 = _mm256_castps_si256(_mm256_shuffle_ps(ra, rb, _MM_SHUFFLE(2, 0, 2, 0)));
                    g01 = _mm256_castps_si256(_mm256_shuffle_ps(ra, rb, _MM_SHUFFLE(3, 1, 3, 1)));
                    g10 = _mm256_castps_si256(_mm256_shuffle_ps(qa, qb, _MM_SHUFFLE(2, 0, 2, 0)));
                    g11 = _mm256_castps_si256(_mm256_shuffle_ps(qa, qb, _MM_SHUFFLE(3, 1, 3, 1)));
                }
#undef PAIR
            }
            /* per channel: four FMAs into its sum */
#define CHANNEL(c)                                                                                 \
    do {                                                                                           \
        s##c = _mm256_fmadd_ps(w00, chan8(g00, c), s##c);                                          \
        s##c = _mm256_fmadd_ps(w01, chan8(g01, c), s##c);                                          \
        s##c = _mm256_fmadd_ps(w10, chan8(g10, c), s##c);                                          \
        s##c = _mm256_fmadd_ps(w11, chan8(g11, c), s##c);                                          \
    } while (0)
            CHANNEL(0);
            CHANNEL(1);
            CHANNEL(2);
            CHANNEL(3);
#undef CHANNEL
        }
        {
            /* both levels' halves together, then lanes as rows */
#define FOLD(c) _mm_add_ps(_mm256_castps256_ps128(s##c), _mm256_extractf128_ps(s##c, 1))
            __m128 a0 = FOLD(0), a1 = FOLD(1), a2 = FOLD(2), a3 = FOLD(3);
#undef FOLD
            _MM_TRANSPOSE4_PS(a0, a1, a2, a3);
            {
                const __m128 rows[4] = {a0, a1, a2, a3};
                for (l = 0; l < 4; l++)
                    if (F.live >> l & 1)
                        _mm_storeu_ps(out[l], rows[l]);
            }
        }
    }
}

/* the path in use; max_aniso as tex_sample's (negative: the fast mode) */
static inline void sample4_any(const trs_image *const img[4], const float u[4], const float v[4],
                               const float dux[4], const float dvx[4], const float duy[4], const float dvy[4],
                               int max_aniso, int lanes, float out[4][4])
{
    if (tex_simd_level() >= TEX_SIMD_AVX2)
        tex_sample4_avx2(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
    else
        tex_sample4_sse(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
}

/* ---- eight lookups at once (AVX2 + FMA) ------------------------------------
 *
 * tex_sample8_avx2: footprint4's arithmetic on eight lanes in 256-bit
 * registers (the same operations in the same order: plain mul / add, so
 * the same probes and levels), then probe i of the eight lanes in one or
 * two 8-wide steps (level A of all eight, and level B where a lane blends
 * two levels), with tex_sample4_avx2's texel weights, loads and FMAs per
 * lookup, the sums of the two levels kept apart and added at the end: lane
 * l's colour is tex_sample4_avx2's bit for bit. */

/** What footprint8 finds for eight lookups (tex_fp on eight lanes). */
typedef struct tex_fp8 {
    __m256 uw, vw, mu, mv, invn, fe;
    __m256i n8, lvA, lvB;
    int live, nmax;
} tex_fp8;

/* half_log2_sub on eight lanes */
static inline TEX_AVX2 __m256 half_log2_sub8(__m256 x, __m256 d)
{
    const __m256i i = _mm256_castps_si256(x);
    const __m256 e = _mm256_sub_ps(
        _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_sub_epi32(_mm256_srli_epi32(i, 23), _mm256_set1_epi32(127))),
                      _mm256_set1_ps(0.5f)),
        d);
    const __m256 m = _mm256_castsi256_ps(
        _mm256_or_si256(_mm256_and_si256(i, _mm256_set1_epi32(0x7fffff)), _mm256_set1_epi32(0x3f800000)));
    const __m256 lo = _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(1.52393818f), m), _mm256_set1_ps(-1.07680869f));
    const __m256 hi = _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(0.07912363f), m), _mm256_set1_ps(-0.52593452f));
    return _mm256_add_ps(e, _mm256_add_ps(lo, _mm256_mul_ps(_mm256_mul_ps(m, m), hi)));
}

/* footprint4 on eight lanes (every lane has mips): level-0 sizes w0 x h0,
 * last level indices nl; SSE's cmpge / cmple / cmpgt are the ordered
 * predicates (false on NaN), as here */
static inline __attribute__((always_inline)) TEX_AVX2 void footprint8(__m256i w0, __m256i h0, __m256 nl,
                                                                      const float u[8], const float v[8],
                                                                      const float dux[8], const float dvx[8],
                                                                      const float duy[8], const float dvy[8],
                                                                      int max_aniso, int lanes, tex_fp8 *F)
{
    const int fast = max_aniso < 0;
    int amax = fast ? -max_aniso : max_aniso, k;
    __m256 wf, hf, ax, ay, bx, by, la, lb, sel, L, S, flat, invn, l2n, lod, fr, c1, mid;
    __m256i n8, l0, idle;
    const __m256i lanem = _mm256_cmpgt_epi32(
        _mm256_and_si256(_mm256_set1_epi32(lanes), _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128)),
        _mm256_setzero_si256());
    const __m256 one = _mm256_set1_ps(1.0f);
    if (amax > TEX_MAX_ANISO)
        amax = TEX_MAX_ANISO;
    if (amax < 1)
        amax = 1;
    wf = _mm256_cvtepi32_ps(w0);
    hf = _mm256_cvtepi32_ps(h0);
    F->uw = wrap01_8(_mm256_loadu_ps(u));
    F->vw = wrap01_8(_mm256_loadu_ps(v));
    ax = _mm256_mul_ps(_mm256_loadu_ps(dux), wf);
    ay = _mm256_mul_ps(_mm256_loadu_ps(dvx), hf);
    bx = _mm256_mul_ps(_mm256_loadu_ps(duy), wf);
    by = _mm256_mul_ps(_mm256_loadu_ps(dvy), hf);
    la = _mm256_add_ps(_mm256_mul_ps(ax, ax), _mm256_mul_ps(ay, ay));
    lb = _mm256_add_ps(_mm256_mul_ps(bx, bx), _mm256_mul_ps(by, by));
    sel = _mm256_cmp_ps(la, lb, _CMP_GE_OS);
    L = _mm256_blendv_ps(lb, la, sel);
    S = _mm256_blendv_ps(la, lb, sel);
    flat = _mm256_or_ps(_mm256_cmp_ps(la, lb, _CMP_UNORD_Q), _mm256_cmp_ps(L, one, _CMP_LE_OS));
    F->mu = _mm256_andnot_ps(flat, _mm256_blendv_ps(_mm256_loadu_ps(duy), _mm256_loadu_ps(dux), sel));
    F->mv = _mm256_andnot_ps(flat, _mm256_blendv_ps(_mm256_loadu_ps(dvy), _mm256_loadu_ps(dvx), sel));
    n8 = _mm256_set1_epi32(1);
    invn = one;
    l2n = _mm256_setzero_ps();
    for (k = 2; k <= TEX_MAX_ANISO; k++) {
        const __m256 ge =
            _mm256_cmp_ps(L, _mm256_mul_ps(_mm256_set1_ps(k <= amax ? tex_T[k] : INFINITY), S), _CMP_GE_OS);
        n8 = _mm256_sub_epi32(n8, _mm256_castps_si256(ge));
        invn = _mm256_blendv_ps(invn, _mm256_set1_ps(tex_inv[k]), ge);
        l2n = _mm256_blendv_ps(l2n, _mm256_set1_ps(tex_l2[k]), ge);
    }
    n8 = _mm256_blendv_epi8(n8, _mm256_set1_epi32(1), _mm256_castps_si256(flat));
    F->invn = _mm256_blendv_ps(invn, one, flat);
    lod = half_log2_sub8(L, l2n);
    c1 = _mm256_andnot_ps(flat, _mm256_cmp_ps(lod, nl, _CMP_GE_OS));
    n8 = _mm256_blendv_epi8(n8, _mm256_set1_epi32(1), _mm256_castps_si256(c1));
    F->invn = _mm256_blendv_ps(F->invn, one, c1);
    F->mu = _mm256_andnot_ps(c1, F->mu);
    F->mv = _mm256_andnot_ps(c1, F->mv);
    lod = _mm256_andnot_ps(flat, _mm256_min_ps(_mm256_max_ps(lod, _mm256_setzero_ps()), nl));
    l0 = _mm256_cvttps_epi32(lod);
    fr = _mm256_sub_ps(lod, _mm256_cvtepi32_ps(l0));
    if (fast) {
        const __m256 up = _mm256_cmp_ps(fr, _mm256_set1_ps(0.75f), _CMP_GE_OS);
        l0 = _mm256_sub_epi32(l0, _mm256_castps_si256(up));
        fr = _mm256_andnot_ps(_mm256_or_ps(up, _mm256_cmp_ps(fr, _mm256_set1_ps(0.25f), _CMP_LE_OS)),
                              _mm256_mul_ps(_mm256_set1_ps(2.0f), _mm256_sub_ps(fr, _mm256_set1_ps(0.25f))));
    }
    mid = _mm256_cmp_ps(fr, _mm256_setzero_ps(), _CMP_GT_OS);
    n8 = _mm256_and_si256(n8, lanem);
    idle = _mm256_cmpeq_epi32(n8, _mm256_setzero_si256());
    F->lvA = _mm256_andnot_si256(idle, l0);
    F->lvB = _mm256_andnot_si256(idle, _mm256_sub_epi32(l0, _mm256_castps_si256(mid)));
    F->fe = _mm256_andnot_ps(_mm256_castsi256_ps(idle), fr);
    F->n8 = n8;
    F->live = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(n8, _mm256_setzero_si256())));
    {
        __m128i t = _mm_max_epi32(_mm256_castsi256_si128(n8), _mm256_extracti128_si256(n8, 1));
        t = _mm_max_epi32(t, _mm_shuffle_epi32(t, _MM_SHUFFLE(1, 0, 3, 2)));
        F->nmax = _mm_cvtsi128_si32(_mm_max_epi32(t, _mm_shuffle_epi32(t, _MM_SHUFFLE(2, 3, 0, 1))));
    }
}

/** One mip level of eight lookups (level k of lane l's image at bp[l]). */
typedef struct tex_lv8 {
    const uint8_t *bp[8];
    __m256i Wi, Hi, St, Sb, Wm1, Hm1;
    __m256 W, H, Hm;
    int pad; /* all past level 0: the padded layout's loads */
} tex_lv8;

static inline __attribute__((always_inline)) TEX_AVX2 void lv8_init(tex_lv8 *P, const tex_mips *const mm[8],
                                                                    __m256i w0, __m256i h0, __m256i lv)
{
    _Alignas(32) int32_t k[8];
    const __m256i one = _mm256_set1_epi32(1), pos = _mm256_cmpgt_epi32(lv, _mm256_setzero_si256());
    int l;
    _mm256_store_si256((__m256i *)(void *)k, lv);
    for (l = 0; l < 8; l++)
        P->bp[l] = mm[l]->lv[k[l]];
    /* max(w >> k, 1) x max(h >> k, 1) (tex_build_mips); rows w + 1 texels
     * apart past level 0 */
    P->Wi = _mm256_max_epi32(_mm256_srlv_epi32(w0, lv), one);
    P->Hi = _mm256_max_epi32(_mm256_srlv_epi32(h0, lv), one);
    P->St = _mm256_sub_epi32(P->Wi, pos);
    P->Sb = _mm256_slli_epi32(P->St, 2);
    P->Wm1 = _mm256_sub_epi32(P->Wi, one);
    P->Hm1 = _mm256_sub_epi32(P->Hi, one);
    P->W = _mm256_cvtepi32_ps(P->Wi);
    P->H = _mm256_cvtepi32_ps(P->Hi);
    P->Hm = _mm256_sub_ps(P->H, _mm256_set1_ps(0.5f));
    P->pad = _mm256_movemask_ps(_mm256_castsi256_ps(pos)) == 255;
}

/* one level's bilinear lookups of a probe for the eight lanes at (u8, v8)
 * in [0, 1), weighted by sc, into the sums s[4] (tex_sample4_avx2's
 * operations per lookup) */
static inline __attribute__((always_inline)) TEX_AVX2 void half8(const tex_lv8 *P, __m256 u8, __m256 v8, __m256 sc,
                                                                 __m256 s[4])
{
    const __m256i zero = _mm256_setzero_si256();
    __m256 x, y, fx0, fy0, frx, fry, wy0, wy1, w00, w01, w10, w11;
    __m256i x0, y0, g00, g01, g10, g11;
    _Alignas(32) uint32_t o0[8], o1[8];
    int pairs = 0;
    x = _mm256_fmsub_ps(u8, P->W, _mm256_set1_ps(0.5f));
    y = _mm256_fnmadd_ps(v8, P->H, P->Hm);
    fx0 = _mm256_floor_ps(x), fy0 = _mm256_floor_ps(y);
    frx = _mm256_sub_ps(x, fx0), fry = _mm256_sub_ps(y, fy0);
    wy1 = _mm256_mul_ps(sc, fry);
    wy0 = _mm256_sub_ps(sc, wy1);
    w01 = _mm256_mul_ps(wy0, frx), w11 = _mm256_mul_ps(wy1, frx);
    w00 = _mm256_sub_ps(wy0, w01), w10 = _mm256_sub_ps(wy1, w11);
    x0 = _mm256_cvttps_epi32(fx0), y0 = _mm256_cvttps_epi32(fy0);
    x0 = _mm256_min_epi32(_mm256_add_epi32(x0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, x0), P->Wi)), P->Wm1);
    y0 = _mm256_min_epi32(_mm256_add_epi32(y0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, y0), P->Hi)), P->Hm1);
    if (P->pad) {
        /* rows y0 and y0 + 1 of the padded layout, each lookup's texel
         * pairs by 8-byte loads */
        const __m256i off = _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y0, P->St), x0), 2);
        _mm256_store_si256((__m256i *)(void *)o0, off);
        _mm256_store_si256((__m256i *)(void *)o1, _mm256_add_epi32(off, P->Sb));
        pairs = 1;
    } else {
        /* level 0 among the lookups (the image, unpadded): the second row
         * wrapped; the pairs by 8-byte loads where no lookup is at the
         * last column (both texels in the row), else texels one by one
         * (the same texels either way) */
        __m256i y1 = _mm256_add_epi32(y0, _mm256_set1_epi32(1));
        y1 = _mm256_and_si256(y1, _mm256_cmpgt_epi32(P->Hi, y1));
        if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(P->Wm1, x0))) == 255) {
            _mm256_store_si256((__m256i *)(void *)o0, _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y0, P->St), x0), 2));
            _mm256_store_si256((__m256i *)(void *)o1, _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y1, P->St), x0), 2));
            pairs = 1;
        } else {
            _Alignas(32) uint32_t o00[8], o01[8], o10[8], o11[8];
            __m256i x1 = _mm256_add_epi32(x0, _mm256_set1_epi32(1));
            const __m256i r0 = _mm256_mullo_epi32(y0, P->St), r1 = _mm256_mullo_epi32(y1, P->St);
            x1 = _mm256_and_si256(x1, _mm256_cmpgt_epi32(P->Wi, x1));
            _mm256_store_si256((__m256i *)(void *)o00, _mm256_slli_epi32(_mm256_add_epi32(r0, x0), 2));
            _mm256_store_si256((__m256i *)(void *)o01, _mm256_slli_epi32(_mm256_add_epi32(r0, x1), 2));
            _mm256_store_si256((__m256i *)(void *)o10, _mm256_slli_epi32(_mm256_add_epi32(r1, x0), 2));
            _mm256_store_si256((__m256i *)(void *)o11, _mm256_slli_epi32(_mm256_add_epi32(r1, x1), 2));
#define LD(o, k) (*(const int32_t *)(const void *)(P->bp[k] + o[k]))
#define LD8(o) _mm256_setr_epi32(LD(o, 0), LD(o, 1), LD(o, 2), LD(o, 3), LD(o, 4), LD(o, 5), LD(o, 6), LD(o, 7))
            g00 = LD8(o00), g01 = LD8(o01), g10 = LD8(o10), g11 = LD8(o11);
#undef LD8
#undef LD
        }
    }
    if (pairs) {
        /* two lookups per 16 bytes, then the left and the right texels of
         * the eight lookups apart */
#define PAIR(o, a, b)                                                                              \
    _mm_castpd_ps(_mm_loadh_pd(_mm_castsi128_pd(_mm_loadl_epi64((const __m128i *)(const void *)(P->bp[a] + o[a]))), \
                               (const double *)(const void *)(P->bp[b] + o[b])))
        const __m256 ra = _mm256_set_m128(PAIR(o0, 4, 5), PAIR(o0, 0, 1));
        const __m256 rb = _mm256_set_m128(PAIR(o0, 6, 7), PAIR(o0, 2, 3));
        const __m256 qa = _mm256_set_m128(PAIR(o1, 4, 5), PAIR(o1, 0, 1));
        const __m256 qb = _mm256_set_m128(PAIR(o1, 6, 7), PAIR(o1, 2, 3));
#undef PAIR
        g00 = _mm256_castps_si256(_mm256_shuffle_ps(ra, rb, _MM_SHUFFLE(2, 0, 2, 0)));
        g01 = _mm256_castps_si256(_mm256_shuffle_ps(ra, rb, _MM_SHUFFLE(3, 1, 3, 1)));
        g10 = _mm256_castps_si256(_mm256_shuffle_ps(qa, qb, _MM_SHUFFLE(2, 0, 2, 0)));
        g11 = _mm256_castps_si256(_mm256_shuffle_ps(qa, qb, _MM_SHUFFLE(3, 1, 3, 1)));
    }
#define CHANNEL(c)                                                                                 \
    do {                                                                                           \
        s[c] = _mm256_fmadd_ps(w00, chan8(g00, c), s[c]);                                          \
        s[c] = _mm256_fmadd_ps(w01, chan8(g01, c), s[c]);                                          \
        s[c] = _mm256_fmadd_ps(w10, chan8(g10, c), s[c]);                                          \
        s[c] = _mm256_fmadd_ps(w11, chan8(g11, c), s[c]);                                          \
    } while (0)
    CHANNEL(0);
    CHANNEL(1);
    CHANNEL(2);
    CHANNEL(3);
#undef CHANNEL
}

/* each lane's (w, h, last level, 32-bit offsets fit) of four mip chains,
 * transposed into rows */
static inline __attribute__((always_inline)) void rec4(const tex_mips *const mm[4], __m128i r[4])
{
    const __m128i r0 = _mm_loadu_si128((const __m128i *)(const void *)mm[0]->rec);
    const __m128i r1 = _mm_loadu_si128((const __m128i *)(const void *)mm[1]->rec);
    const __m128i r2 = _mm_loadu_si128((const __m128i *)(const void *)mm[2]->rec);
    const __m128i r3 = _mm_loadu_si128((const __m128i *)(const void *)mm[3]->rec);
    const __m128i t0 = _mm_unpacklo_epi32(r0, r1), t1 = _mm_unpacklo_epi32(r2, r3);
    const __m128i t2 = _mm_unpackhi_epi32(r0, r1), t3 = _mm_unpackhi_epi32(r2, r3);
    r[0] = _mm_unpacklo_epi64(t0, t1), r[1] = _mm_unpackhi_epi64(t0, t1);
    r[2] = _mm_unpacklo_epi64(t2, t3), r[3] = _mm_unpackhi_epi64(t2, t3);
}

/* tex_sample8 as two four-lane calls (the lanes of each half) */
static void sample8_by4(const trs_image *const img[8], const float u[8], const float v[8], const float dux[8],
                        const float dvx[8], const float duy[8], const float dvy[8], int max_aniso, int lanes,
                        float out[8][4])
{
    if (lanes & 15)
        sample4_any(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes & 15, out);
    if (lanes >> 4 & 15)
        sample4_any(img + 4, u + 4, v + 4, dux + 4, dvx + 4, duy + 4, dvy + 4, max_aniso, lanes >> 4 & 15, out + 4);
}

static TEX_AVX2 void tex_sample8_avx2(const trs_image *const img[8], const float u[8], const float v[8],
                                      const float dux[8], const float dvx[8], const float duy[8],
                                      const float dvy[8], int max_aniso, int lanes, float out[8][4])
{
    const tex_mips *mm[8];
    tex_fp8 F;
    tex_lv8 A, B;
    __m256i w0, h0, nli;
    int l, i, useB;
    if ((lanes & 255) == 255) {
        for (l = 0; l < 8; l++)
            mm[l] = img[l]->mips;
    } else {
        const int first = __builtin_ctz((unsigned)lanes & 255u);
        for (l = 0; l < 8; l++)
            mm[l] = (lanes >> l & 1 ? img[l] : img[first])->mips;
    }
    for (l = 0; l < 8; l++)
        if (!mm[l]) {
            sample8_by4(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
            return;
        }
    {
        __m128i a[4], b[4];
        rec4(mm, a);
        rec4(mm + 4, b);
        if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_set_m128i(b[3], a[3]))) != 255) {
            sample8_by4(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out); /* a huge level */
            return;
        }
        w0 = _mm256_set_m128i(b[0], a[0]), h0 = _mm256_set_m128i(b[1], a[1]), nli = _mm256_set_m128i(b[2], a[2]);
    }
    footprint8(w0, h0, _mm256_cvtepi32_ps(nli), u, v, dux, dvx, duy, dvy, max_aniso, lanes, &F);
    if (!F.live)
        return;
    {
        /* idle lanes (weight 0) read the last level of their stand-in
         * image (in bounds); level B only where a lane blends two levels
         * (with weight 0 everywhere its sums would stay +0) */
        const __m256i idle = _mm256_cmpeq_epi32(F.n8, _mm256_setzero_si256());
        lv8_init(&A, mm, w0, h0, _mm256_blendv_epi8(F.lvA, nli, idle));
        useB = _mm256_movemask_ps(_mm256_cmp_ps(F.fe, _mm256_setzero_ps(), _CMP_GT_OQ)) != 0;
        if (useB)
            lv8_init(&B, mm, w0, h0, _mm256_blendv_epi8(F.lvB, nli, idle));
    }
    {
        const __m256 k = _mm256_mul_ps(F.invn, _mm256_set1_ps(1.0f / 255.0f));
        const __m256 wB = _mm256_mul_ps(k, F.fe), wA = _mm256_sub_ps(k, wB);
        __m256 sA[4], sB[4];
        for (l = 0; l < 4; l++)
            sA[l] = sB[l] = _mm256_setzero_ps();
        for (i = 0; i < F.nmax; i++) {
            const __m256 s = _mm256_fmsub_ps(_mm256_set1_ps((float)i + 0.5f), F.invn, _mm256_set1_ps(0.5f));
            const __m256 u8 = wrap01_8(_mm256_fmadd_ps(s, F.mu, F.uw)), v8 = wrap01_8(_mm256_fmadd_ps(s, F.mv, F.vw));
            const __m256 use = _mm256_castsi256_ps(_mm256_cmpgt_epi32(F.n8, _mm256_set1_epi32(i)));
            half8(&A, u8, v8, _mm256_and_ps(wA, use), sA);
            if (useB)
                half8(&B, u8, v8, _mm256_and_ps(wB, use), sB);
        }
        {
            /* level A's sums plus level B's, then lanes as rows (the
             * 4 x 4 transposes work within each 128-bit half) */
            __m256 c0 = _mm256_add_ps(sA[0], sB[0]), c1 = _mm256_add_ps(sA[1], sB[1]);
            __m256 c2 = _mm256_add_ps(sA[2], sB[2]), c3 = _mm256_add_ps(sA[3], sB[3]);
            const __m256 t0 = _mm256_unpacklo_ps(c0, c1), t1 = _mm256_unpacklo_ps(c2, c3);
            const __m256 t2 = _mm256_unpackhi_ps(c0, c1), t3 = _mm256_unpackhi_ps(c2, c3);
            c0 = _mm256_castpd_ps(_mm256_unpacklo_pd(_mm256_castps_pd(t0), _mm256_castps_pd(t1)));
            c1 = _mm256_castpd_ps(_mm256_unpackhi_pd(_mm256_castps_pd(t0), _mm256_castps_pd(t1)));
            c2 = _mm256_castpd_ps(_mm256_unpacklo_pd(_mm256_castps_pd(t2), _mm256_castps_pd(t3)));
            c3 = _mm256_castpd_ps(_mm256_unpackhi_pd(_mm256_castps_pd(t2), _mm256_castps_pd(t3)));
            {
                const __m256 rows[4] = {c0, c1, c2, c3};
                for (l = 0; l < 4; l++) {
                    if (F.live >> l & 1)
                        _mm_storeu_ps(out[l], _mm256_castps256_ps128(rows[l]));
                    if (F.live >> (l + 4) & 1)
                        _mm_storeu_ps(out[l + 4], _mm256_extractf128_ps(rows[l], 1));
                }
            }
        }
    }
}

void tex_sample8(const trs_image *const img[8], const float u[8], const float v[8], const float dux[8],
                 const float dvx[8], const float duy[8], const float dvy[8], int max_aniso, int lanes,
                 float out[8][4])
{
    if (!(lanes & 255))
        return;
    if (tex_simd_level() >= TEX_SIMD_AVX2)
        tex_sample8_avx2(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
    else
        sample8_by4(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
}

void tex_sample(const trs_image *img, float u, float v, const float dx[2], const float dy[2], int max_aniso,
                float out[4])
{
    /* lane 0 of the four-lane code (the same colour as tex_sample4's) */
    const trs_image *const im[4] = {img, img, img, img};
    const float uu[4] = {u, u, u, u}, vv[4] = {v, v, v, v};
    const float ax[4] = {dx[0], dx[0], dx[0], dx[0]}, ay[4] = {dx[1], dx[1], dx[1], dx[1]};
    const float bx[4] = {dy[0], dy[0], dy[0], dy[0]}, by[4] = {dy[1], dy[1], dy[1], dy[1]};
    float o[4][4];
    sample4_any(im, uu, vv, ax, ay, bx, by, max_aniso, 1, o);
    memcpy(out, o[0], sizeof o[0]);
}

void tex_sample4(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                 const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                 float out[4][4])
{
    if (max_aniso > TEX_MAX_ANISO)
        max_aniso = TEX_MAX_ANISO;
    if (max_aniso < 1)
        max_aniso = 1;
    sample4_any(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
}

void tex_sample4_fast(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                      const float dvx[4], const float duy[4], const float dvy[4], float out[4][4])
{
    sample4_any(img, u, v, dux, dvx, duy, dvy, -1, 15, out);
}

int tex_make_checker(trs_image *img, int size, int cells)
{
    int x, y;
    memset(img, 0, sizeof *img);
    img->rgba = trs_mallocarray((size_t)size * (size_t)size, 4);
    if (!img->rgba)
        return TRS_ERR_NOMEM;
    img->w = img->h = size;
    for (y = 0; y < size; y++)
        for (x = 0; x < size; x++) {
            int on = ((x * cells / size) + (y * cells / size)) & 1;
            uint8_t *p = img->rgba + ((size_t)y * (size_t)size + (size_t)x) * 4;
            p[0] = on ? 235 : 60;
            p[1] = on ? 235 : 70;
            p[2] = on ? 225 : 95;
            p[3] = 255;
        }
    return TRS_OK;
}

static uint32_t hash2(int x, int y)
{
    uint32_t h = (uint32_t)x * 374761393u + (uint32_t)y * 668265263u;
    h = (h ^ (h >> 13)) * 1274126177u;
    return h ^ (h >> 16);
}

/* Periodic value noise on a lattice of @p period cells. */
static float vnoise(float x, float y, int period)
{
    int x0 = (int)floorf(x), y0 = (int)floorf(y);
    float fx = x - (float)x0, fy = y - (float)y0;
    float sx = fx * fx * (3 - 2 * fx), sy = fy * fy * (3 - 2 * fy);
    int xa = wrap_i(x0, period), xb = wrap_i(x0 + 1, period);
    int ya = wrap_i(y0, period), yb = wrap_i(y0 + 1, period);
    float a = (float)(hash2(xa, ya) & 0xffff) / 65535.0f;
    float b = (float)(hash2(xb, ya) & 0xffff) / 65535.0f;
    float c = (float)(hash2(xa, yb) & 0xffff) / 65535.0f;
    float d = (float)(hash2(xb, yb) & 0xffff) / 65535.0f;
    return (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy;
}

int tex_make_ground(trs_image *img, int size)
{
    int x, y;
    memset(img, 0, sizeof *img);
    img->rgba = trs_mallocarray((size_t)size * (size_t)size, 4);
    if (!img->rgba)
        return TRS_ERR_NOMEM;
    img->w = img->h = size;
    for (y = 0; y < size; y++)
        for (x = 0; x < size; x++) {
            float fx = (float)x / (float)size, fy = (float)y / (float)size;
            float n = 0.5f * vnoise(fx * 8, fy * 8, 8) + 0.3f * vnoise(fx * 32, fy * 32, 32) +
                      0.2f * vnoise(fx * 64, fy * 64, 64);
            float g = 0.80f + 0.25f * n;
            uint8_t *p = img->rgba + ((size_t)y * (size_t)size + (size_t)x) * 4;
            p[0] = (uint8_t)TRS_MIN(255.0f, 150.0f * g);
            p[1] = (uint8_t)TRS_MIN(255.0f, 140.0f * g);
            p[2] = (uint8_t)TRS_MIN(255.0f, 120.0f * g);
            p[3] = 255;
        }
    return TRS_OK;
}

int tex_composite_over_ground(trs_image *img, tex_alpha_stats *st)
{
    size_t i, n;
    trs_image g;
    memset(st, 0, sizeof *st);
    if (!img || !img->rgba || img->w <= 0 || img->h <= 0)
        return TRS_OK;
    n = (size_t)img->w * (size_t)img->h;
    for (i = 0; i < n; i++) {
        uint8_t a = img->rgba[4 * i + 3];
        if (a == 0)
            st->clear++;
        else if (a < 255)
            st->partial++;
    }
    st->texels = n;
    if (!st->clear && !st->partial)
        return TRS_OK; /* opaque: untouched, bit for bit */
    if (tex_make_ground(&g, TEX_GROUND_SIDE) != TRS_OK)
        return TRS_ERR_NOMEM;
    {
        int x, y;
        for (y = 0; y < img->h; y++) {
            uint8_t *row = img->rgba + (size_t)y * (size_t)img->w * 4;
            const uint8_t *grow = g.rgba + (size_t)(y % TEX_GROUND_SIDE) * TEX_GROUND_SIDE * 4;
            for (x = 0; x < img->w; x++) {
                uint8_t *p = row + (size_t)x * 4;
                const uint8_t *q = grow + (size_t)(x % TEX_GROUND_SIDE) * 4;
                unsigned a = p[3], b = 255u - a, k;
                if (a == 255)
                    continue;
                /* straight alpha: c = a c + (1 - a) ground, rounded */
                for (k = 0; k < 3; k++)
                    p[k] = (uint8_t)((a * p[k] + b * q[k] + 127u) / 255u);
                p[3] = 255;
            }
        }
    }
    trs_image_clear(&g);
    /* mips made from the transparent image are stale */
    if (img->mips) {
        uint8_t *keep = img->rgba;
        int w = img->w, h = img->h;
        img->rgba = NULL;
        trs_image_clear(img);
        img->rgba = keep;
        img->w = w;
        img->h = h;
    }
    return TRS_OK;
}
