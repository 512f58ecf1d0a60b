/* texture.c - texture images: mip chains (box-filtered halvings, Williams
 * 1983 "Pyramidal parametrics"), trilinear filtering with repeat wrap and a
 * simple anisotropic extension (several trilinear probes along the major
 * axis of the pixel footprint, as in Schilling et al. 1996 "Texram"), and
 * procedural textures (checker, neutral ground).  The renderer's four
 * lookups at a time (tex_sample4) run in SSE4.1, or in AVX2 where the CPU
 * has it (checked at run time: the build targets x86-64-v2), both with the
 * same float operations per channel as tex_sample, so the same colours bit
 * for bit.  GPL-2.0-or-later. */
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

typedef struct tex_mips {
    int n;                          /* levels, level 0 is the image itself */
    int w[TEX_MAX_LEVELS], h[TEX_MAX_LEVELS];
    uint8_t *lv[TEX_MAX_LEVELS];    /* lv[0] borrowed from the image */
} tex_mips;

void trs_image_clear(trs_image *img)
{
    tex_mips *m;
    int i;
    if (!img)
        return;
    m = img->mips;
    if (m) {
        for (i = 1; i < m->n; i++)
            trs_mfree(m->lv[i]);
        trs_mfree(m);
    }
    trs_mfree(img->rgba);
    img->rgba = NULL;
    img->mips = NULL;
    img->w = img->h = 0;
}

int tex_build_mips(trs_image *img)
{
    tex_mips *m;
    int l;
    if (img->mips || !img->rgba || img->w <= 0 || img->h <= 0)
        return TRS_OK;
    m = trs_calloc(1, sizeof *m);
    if (!m)
        return TRS_ERR_NOMEM;
    m->n = 1;
    m->w[0] = img->w;
    m->h[0] = img->h;
    m->lv[0] = img->rgba;
    while ((m->w[m->n - 1] > 1 || m->h[m->n - 1] > 1) && m->n < TEX_MAX_LEVELS) {
        int pw = m->w[m->n - 1], ph = m->h[m->n - 1];
        int w = pw > 1 ? pw / 2 : 1, h = ph > 1 ? ph / 2 : 1, x, y, c;
        const uint8_t *src = m->lv[m->n - 1];
        uint8_t *dst = trs_mallocarray((size_t)w * (size_t)h, 4);
        if (!dst) {
            for (l = 1; l < m->n; l++)
                trs_mfree(m->lv[l]);
            trs_mfree(m);
            return TRS_ERR_NOMEM;
        }
        for (y = 0; y < h; y++) {
            int y0 = TRS_MIN(2 * y, ph - 1), y1 = TRS_MIN(2 * y + 1, ph - 1);
            for (x = 0; x < w; x++) {
                int x0 = TRS_MIN(2 * x, pw - 1), x1 = TRS_MIN(2 * x + 1, pw - 1);
                for (c = 0; c < 4; c++) {
                    unsigned s = (unsigned)src[((size_t)y0 * (size_t)pw + (size_t)x0) * 4 + (size_t)c] +
                                 src[((size_t)y0 * (size_t)pw + (size_t)x1) * 4 + (size_t)c] +
                                 src[((size_t)y1 * (size_t)pw + (size_t)x0) * 4 + (size_t)c] +
                                 src[((size_t)y1 * (size_t)pw + (size_t)x1) * 4 + (size_t)c];
                    dst[((size_t)y * (size_t)w + (size_t)x) * 4 + (size_t)c] = (uint8_t)((s + 2) / 4);
                }
            }
        }
        m->w[m->n] = w;
        m->h[m->n] = h;
        m->lv[m->n] = dst;
        m->n++;
    }
    img->mips = m;
    return TRS_OK;
}

/* log2 for mip levels: exponent plus a quadratic in the mantissa (error
 * below 0.005 of a level), x > 0. */
static inline float lod_log2(float x)
{
    uint32_t i;
    float m, e;
    memcpy(&i, &x, sizeof i);
    e = (float)((int)(i >> 23) - 128);
    i = (i & 0x7fffffu) | 0x3f800000u;
    memcpy(&m, &i, sizeof m);
    return e + (-0.34484843f * m + 2.02466578f) * m - 0.67487759f;
}

static inline int wrap_i(int i, int n)
{
    i %= n;
    return i < 0 ? i + n : i;
}

/* Bilinear lookup at one level, in texel units (0 .. 255 per channel);
 * u, v already reduced to [0, 1). */
static inline __attribute__((always_inline)) __m128 bilinear(const uint8_t *px, int w, int h, float u, float v)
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
    r0 = px + (size_t)y0 * (size_t)w * 4;
    r1 = px + (size_t)y1 * (size_t)w * 4;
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

/** Which levels a lookup blends: level l (w x h texels at px), and with
 *  weight f > 0 the next one (w2 x h2 at px2). */
typedef struct tex_lv {
    const uint8_t *px, *px2;
    int w, h, w2, h2;
    float f;
} tex_lv;

/* Levels for @p lod: trilinear (blend of the two levels around lod), or
 * the fast "brilinear" mode: trilinear only within the middle half of each
 * level interval (the weight rescaled to [0, 1] over it), one bilinear
 * lookup elsewhere (about half the lookups, without the visible seams of
 * the nearest level). */
static inline void pick_levels(const trs_image *img, const tex_mips *m, float lod, int fast, tex_lv *L)
{
    int l0;
    float f;
    L->f = 0.0f;
    L->px2 = NULL;
    L->w2 = L->h2 = 1;
    if (!m || lod <= (fast ? 0.25f : 0.0f)) {
        L->px = img->rgba, L->w = img->w, L->h = img->h;
        return;
    }
    if (lod >= (float)(m->n - 1)) {
        L->px = m->lv[m->n - 1], L->w = m->w[m->n - 1], L->h = m->h[m->n - 1];
        return;
    }
    l0 = (int)lod;
    f = lod - (float)l0;
    if (fast) {
        if (f >= 0.75f) {
            l0++;
            f = 0.0f;
        } else {
            f = f <= 0.25f ? 0.0f : 2.0f * (f - 0.25f);
        }
    }
    L->px = m->lv[l0], L->w = m->w[l0], L->h = m->h[l0];
    if (f > 0.0f) {
        L->f = f;
        L->px2 = m->lv[l0 + 1], L->w2 = m->w[l0 + 1], L->h2 = m->h[l0 + 1];
    }
}

/* Both bilinear lookups of a trilinear probe, the texel addressing of the
 * two levels in one vector (lanes x, y of level 1, x, y of level 2): the
 * same operations per coordinate as bilinear(), so the same colour. */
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
    r0 = L->px + (size_t)a[1] * (size_t)L->w * 4;
    r1 = L->px + (size_t)b[1] * (size_t)L->w * 4;
    s0 = L->px2 + (size_t)a[3] * (size_t)L->w2 * 4;
    s1 = L->px2 + (size_t)b[3] * (size_t)L->w2 * 4;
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
    return bilinear(L->px, L->w, L->h, u, v);
}

/* x - floor(x) in [0, 1); NaN and infinite coordinates give 0 (texel
 * addresses always in bounds) */
static inline float wrap01(float x)
{
    x -= floorf(x);
    return x < 1.0f ? x : 0.0f;
}

/* wrap01 on four lanes (the same operations) */
static inline __m128 wrap01_4(__m128 x)
{
    x = _mm_sub_ps(x, _mm_floor_ps(x));
    return _mm_and_ps(_mm_cmplt_ps(x, _mm_set1_ps(1.0f)), x);
}

void tex_sample(const trs_image *img, float u, float v, const float dx[2], const float dy[2], int max_aniso,
                float out[4])
{
    int fast = max_aniso < 0;
    const tex_mips *m = img->mips;
    float ax = dx[0] * (float)img->w, ay = dx[1] * (float)img->h;
    float bx = dy[0] * (float)img->w, by = dy[1] * (float)img->h;
    float la = ax * ax + ay * ay, lb = bx * bx + by * by;
    float major, minor, mu, mv, lod;
    int n, i;
    tex_lv L;
    __m128 acc;
    u = wrap01(u);
    v = wrap01(v);
    if (!(la == la) || !(lb == lb)) { /* NaN footprint: plain bilinear */
        _mm_storeu_ps(out, _mm_mul_ps(bilinear(img->rgba, img->w, img->h, u, v), _mm_set1_ps(1.0f / 255.0f)));
        return;
    }
    if (la >= lb) {
        major = sqrtf(la);
        minor = sqrtf(lb);
        mu = dx[0];
        mv = dx[1];
    } else {
        major = sqrtf(lb);
        minor = sqrtf(la);
        mu = dy[0];
        mv = dy[1];
    }
    if (major <= 1.0f || !m) {
        pick_levels(img, m, major > 0.0f ? lod_log2(major) : 0.0f, fast, &L);
        _mm_storeu_ps(out, _mm_mul_ps(probe(&L, u, v), _mm_set1_ps(1.0f / 255.0f)));
        return;
    }
    if (fast)
        max_aniso = -max_aniso;
    if (max_aniso > TEX_MAX_ANISO)
        max_aniso = TEX_MAX_ANISO;
    /* probes: the axis ratio rounded (a footprint less than 1.5 times longer
     * than wide takes one probe at the level of its major axis: slightly
     * softer across, never aliased) */
    n = minor > 0.0f ? (int)(major / minor + 0.5f) : max_aniso;
    if (n > max_aniso)
        n = max_aniso;
    if (n < 1)
        n = 1;
    lod = lod_log2(major / (float)n);
    pick_levels(img, m, lod, fast, &L);
    if (n == 1) {
        _mm_storeu_ps(out, _mm_mul_ps(probe(&L, u, v), _mm_set1_ps(1.0f / 255.0f)));
        return;
    }
    acc = _mm_setzero_ps();
    {
        float inv_n = 1.0f / (float)n;
        for (i = 0; i < n; i++) {
            float s = ((float)i + 0.5f) * inv_n - 0.5f;
            acc = _mm_add_ps(acc, probe(&L, wrap01(u + s * mu), wrap01(v + s * mv)));
        }
        _mm_storeu_ps(out, _mm_mul_ps(acc, _mm_set1_ps(inv_n / 255.0f)));
    }
}

/* lod_log2 on four lanes (the same operations) */
static inline __m128 lod_log2_4(__m128 x)
{
    __m128i i = _mm_castps_si128(x);
    __m128 e = _mm_cvtepi32_ps(_mm_sub_epi32(_mm_srli_epi32(i, 23), _mm_set1_epi32(128)));
    __m128 m = _mm_castsi128_ps(_mm_or_si128(_mm_and_si128(i, _mm_set1_epi32(0x7fffff)), _mm_set1_epi32(0x3f800000)));
    return _mm_sub_ps(
        _mm_add_ps(e, _mm_mul_ps(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(-0.34484843f), m), _mm_set1_ps(2.02466578f)), m)),
        _mm_set1_ps(0.67487759f));
}

/* bilinear() at four points of four images (level px[l], w[l] x h[l]),
 * u, v in [0, 1): the same operations lane by lane. */
static inline void bilinear4(const uint8_t *const px[4], const int32_t w[4], const int32_t h[4], __m128 u,
                             __m128 v, __m128 out[4])
{
    const __m128i wi = _mm_loadu_si128((const __m128i *)(const void *)w),
                  hi = _mm_loadu_si128((const __m128i *)(const void *)h), zero = _mm_setzero_si128(),
                  one = _mm_set1_epi32(1);
    __m128 x = _mm_sub_ps(_mm_mul_ps(u, _mm_cvtepi32_ps(wi)), _mm_set1_ps(0.5f));
    __m128 y = _mm_sub_ps(_mm_mul_ps(_mm_sub_ps(_mm_set1_ps(1.0f), v), _mm_cvtepi32_ps(hi)), _mm_set1_ps(0.5f));
    __m128 fx0 = _mm_floor_ps(x), fy0 = _mm_floor_ps(y);
    __m128i x0 = _mm_cvttps_epi32(fx0), y0 = _mm_cvttps_epi32(fy0), x1, y1;
    _Alignas(16) float fx[4], fy[4];
    _Alignas(16) int32_t ax0[4], ax1[4], ay0[4], ay1[4];
    int l;
    _mm_store_ps(fx, _mm_sub_ps(x, fx0));
    _mm_store_ps(fy, _mm_sub_ps(y, fy0));
    x0 = _mm_add_epi32(x0, _mm_and_si128(_mm_cmplt_epi32(x0, zero), wi));
    x0 = _mm_sub_epi32(x0, _mm_andnot_si128(_mm_cmplt_epi32(x0, wi), wi));
    y0 = _mm_add_epi32(y0, _mm_and_si128(_mm_cmplt_epi32(y0, zero), hi));
    y0 = _mm_sub_epi32(y0, _mm_andnot_si128(_mm_cmplt_epi32(y0, hi), hi));
    x1 = _mm_add_epi32(x0, one);
    x1 = _mm_and_si128(x1, _mm_cmplt_epi32(x1, wi));
    y1 = _mm_add_epi32(y0, one);
    y1 = _mm_and_si128(y1, _mm_cmplt_epi32(y1, hi));
    _mm_store_si128((__m128i *)(void *)ax0, x0);
    _mm_store_si128((__m128i *)(void *)ax1, x1);
    _mm_store_si128((__m128i *)(void *)ay0, y0);
    _mm_store_si128((__m128i *)(void *)ay1, y1);
    for (l = 0; l < 4; l++) {
        const uint8_t *r0 = px[l] + (size_t)ay0[l] * (size_t)w[l] * 4, *r1 = px[l] + (size_t)ay1[l] * (size_t)w[l] * 4;
#define TEXEL(row, xx)                                                                             \
    _mm_cvtepi32_ps(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(*(const int32_t *)(const void *)((row) + (size_t)(xx) * 4))))
        __m128 a = TEXEL(r0, ax0[l]), b = TEXEL(r0, ax1[l]), c = TEXEL(r1, ax0[l]), d = TEXEL(r1, ax1[l]);
#undef TEXEL
        a = _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), _mm_set1_ps(fx[l])));
        c = _mm_add_ps(c, _mm_mul_ps(_mm_sub_ps(d, c), _mm_set1_ps(fx[l])));
        out[l] = _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(c, a), _mm_set1_ps(fy[l])));
    }
}

/* tex_sample4_fast with SSE4.1 */
static void tex_sample4_fast_sse(const trs_image *const img[4], const float u[4], const float v[4],
                                 const float dux[4], const float dvx[4], const float duy[4], const float dvy[4],
                                 float out[4][4])
{
    _Alignas(16) float wf[4], hf[4], lod[4], la4[4], lb4[4];
    const uint8_t *px[4], *px2[4];
    int32_t w[4], h[4], w2[4], h2[4], two = 0, l;
    __m128 uu, vv, ax, ay, bx, by, la, lb, major, c0[4], c1[4];
    tex_lv L[4];
    for (l = 0; l < 4; l++) {
        wf[l] = (float)img[l]->w;
        hf[l] = (float)img[l]->h;
    }
    uu = wrap01_4(_mm_loadu_ps(u));
    vv = wrap01_4(_mm_loadu_ps(v));
    ax = _mm_mul_ps(_mm_loadu_ps(dux), _mm_load_ps(wf));
    ay = _mm_mul_ps(_mm_loadu_ps(dvx), _mm_load_ps(hf));
    bx = _mm_mul_ps(_mm_loadu_ps(duy), _mm_load_ps(wf));
    by = _mm_mul_ps(_mm_loadu_ps(dvy), _mm_load_ps(hf));
    la = _mm_add_ps(_mm_mul_ps(ax, ax), _mm_mul_ps(ay, ay));
    lb = _mm_add_ps(_mm_mul_ps(bx, bx), _mm_mul_ps(by, by));
    /* the major axis (la >= lb: la, else lb, as tex_sample), its level */
    major = _mm_sqrt_ps(_mm_blendv_ps(lb, la, _mm_cmpge_ps(la, lb)));
    _mm_store_ps(lod, _mm_and_ps(_mm_cmpgt_ps(major, _mm_setzero_ps()), lod_log2_4(major)));
    _mm_store_ps(la4, la);
    _mm_store_ps(lb4, lb);
    for (l = 0; l < 4; l++) {
        if (!(la4[l] == la4[l]) || !(lb4[l] == lb4[l])) {
            /* a NaN footprint: tex_sample's plain bilinear */
            float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
            tex_sample(img[l], u[l], v[l], dx, dy, -1, out[l]);
            L[l].px = NULL;
            continue;
        }
        pick_levels(img[l], img[l]->mips, lod[l], 1, &L[l]);
    }
    for (l = 0; l < 4; l++) {
        const tex_lv *q = &L[l];
        if (!q->px) { /* a NaN lane: any valid level keeps the loads in bounds */
            int o;
            for (o = 0; o < 4 && !L[o].px; o++)
                ;
            if (o == 4)
                return; /* every lane done by tex_sample */
            q = &L[o];
        }
        px[l] = q->px, w[l] = q->w, h[l] = q->h;
        px2[l] = q->f > 0.0f ? q->px2 : q->px;
        w2[l] = q->f > 0.0f ? q->w2 : q->w;
        h2[l] = q->f > 0.0f ? q->h2 : q->h;
        two |= L[l].px && L[l].f > 0.0f;
    }
    bilinear4(px, w, h, uu, vv, c0);
    if (two)
        bilinear4(px2, w2, h2, uu, vv, c1);
    for (l = 0; l < 4; l++) {
        __m128 c = c0[l];
        if (!L[l].px)
            continue;
        if (L[l].f > 0.0f)
            c = _mm_add_ps(c, _mm_mul_ps(_mm_sub_ps(c1[l], c), _mm_set1_ps(L[l].f)));
        _mm_storeu_ps(out[l], _mm_mul_ps(c, _mm_set1_ps(1.0f / 255.0f)));
    }
}

/* ---- the wide path (AVX2, chosen at run time) -------------------------------
 *
 * tex_sample4_avx2 below: the same float operations per channel in the same
 * order as tex_sample4_sse / tex_sample, eight bilinear lookups per step
 * (probe i of the four lanes, each probe's two mip levels side by side), so
 * the colours are bit for bit the SSE path's (tests/c/test_render.c runs
 * both).  Compiled for AVX2 without FMA (and -std=c11 keeps floating-point
 * contraction off).  The level in use: detected once (CPU, TRS_TEX_SIMD),
 * kept in an atomic; tex_simd_force is for tests and benchmarks. */

static _Atomic int tex_simd = -1; /* resolved level, -1: not yet */

static int tex_simd_detect(void)
{
    const char *env = getenv("TRS_TEX_SIMD");
    if (env && strcmp(env, "sse") == 0)
        return TEX_SIMD_SSE;
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") ? TEX_SIMD_AVX2 : TEX_SIMD_SSE;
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
    int prev = tex_simd_level(), best;
    __builtin_cpu_init();
    best = __builtin_cpu_supports("avx2") ? TEX_SIMD_AVX2 : TEX_SIMD_SSE;
    if (level < 0)
        level = tex_simd_detect();
    if (level > best)
        level = best;
    atomic_store_explicit(&tex_simd, level, memory_order_relaxed);
    return prev;
}

#define TEX_AVX2 __attribute__((target("avx2")))

/* channel c (0 .. 3) of eight texels, as floats (one byte shuffle) */
static inline TEX_AVX2 __m256 chan8(__m256i t, int c)
{
    const __m256i pick = _mm256_add_epi8(_mm256_set1_epi32(-0x7f7f8000) /* bytes 00 80 80 80 */, _mm256_set1_epi32(c));
    return _mm256_cvtepi32_ps(_mm256_shuffle_epi8(t, _mm256_add_epi32(pick, _mm256_setr_epi32(0, 4, 8, 12, 0, 4, 8, 12))));
}

static void tex_sample4_sse(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                            const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                            float out[4][4]);

static inline TEX_AVX2 __m128i set4i(int a, int b, int c, int d)
{
    return _mm_insert_epi32(_mm_insert_epi32(_mm_insert_epi32(_mm_cvtsi32_si128(a), b, 1), c, 2), d, 3);
}

/* tex_sample4 with AVX2: the footprints, probe counts and levels of the
 * four lanes in vectors (the same operations as tex_sample's, lane by
 * lane), then probe i of every lane in one step, each probe's two levels
 * side by side (lookups l and l + 4; a bilinear probe repeats its level
 * and blends with weight 0, which leaves c + (d - c) * 0 = c as it is for
 * c >= 0), per channel in structure of arrays, texels by plain loads, lanes
 * past their probe count adding 0 (acc + 0 = acc). */
static TEX_AVX2 void tex_sample4_avx2(const trs_image *const img[4], const float u[4], const float v[4],
                                      const float dux[4], const float dvx[4], const float duy[4],
                                      const float dvy[4], int max_aniso, int lanes, float out[4][4])
{
    int l, i, nmax, first, live;
    const tex_mips *mm[4];
    const uint8_t *bp[8];
    __m128 wf, hf, nl, uw, vw, ax, ay, bx, by, la, lb, sel, major, minor, mu, mv, lodA, lod, ok, single, fe;
    __m128i n4, k4, nomip, w0, h0;
    __m256i Wi, Hi;
    const trs_image *im[4];
    const int fast = max_aniso < 0; /* tex_sample4_fast's filter */
    if (!(lanes & 15))
        return;
    /* lanes not asked for stand in with the first one asked for (their
     * probe count is 0): every lane's fields loaded without branches */
    first = __builtin_ctz((unsigned)lanes & 15u);
    for (l = 0; l < 4; l++)
        im[l] = lanes >> l & 1 ? img[l] : img[first];
    if ((int64_t)im[0]->w * im[0]->h > INT32_MAX / 4 || (int64_t)im[1]->w * im[1]->h > INT32_MAX / 4 ||
        (int64_t)im[2]->w * im[2]->h > INT32_MAX / 4 || (int64_t)im[3]->w * im[3]->h > INT32_MAX / 4) {
        if (fast) /* 32-bit texel indices */
            tex_sample4_fast_sse(img, u, v, dux, dvx, duy, dvy, out);
        else
            tex_sample4_sse(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
        return;
    }
    for (l = 0; l < 4; l++)
        mm[l] = im[l]->mips;
    /* vectors from scalars by inserts (not through memory: a vector load
     * of four scalar stores waits for them) */
#define LANES4(f) set4i(f(0), f(1), f(2), f(3))
#define IW(l) (im[l]->w)
#define IH(l) (im[l]->h)
#define NL(l) (mm[l] ? mm[l]->n - 1 : 0)
#define NOMIP(l) (-!mm[l])
#define LANE(l) (-(lanes >> (l) & 1))
    w0 = LANES4(IW);
    h0 = LANES4(IH);
    wf = _mm_cvtepi32_ps(w0); /* (float)w: the same rounding */
    hf = _mm_cvtepi32_ps(h0);
    nl = _mm_cvtepi32_ps(LANES4(NL));
    uw = wrap01_4(_mm_loadu_ps(u));
    vw = wrap01_4(_mm_loadu_ps(v));
    ax = _mm_mul_ps(_mm_loadu_ps(dux), wf);
    ay = _mm_mul_ps(_mm_loadu_ps(dvx), hf);
    bx = _mm_mul_ps(_mm_loadu_ps(duy), wf);
    by = _mm_mul_ps(_mm_loadu_ps(dvy), hf);
    la = _mm_add_ps(_mm_mul_ps(ax, ax), _mm_mul_ps(ay, ay));
    lb = _mm_add_ps(_mm_mul_ps(bx, bx), _mm_mul_ps(by, by));
    sel = _mm_cmpge_ps(la, lb);
    major = _mm_sqrt_ps(_mm_blendv_ps(lb, la, sel));
    minor = _mm_sqrt_ps(_mm_blendv_ps(la, lb, sel));
    mu = _mm_blendv_ps(_mm_loadu_ps(duy), _mm_loadu_ps(dux), sel);
    mv = _mm_blendv_ps(_mm_loadu_ps(dvy), _mm_loadu_ps(dvx), sel);
    lodA = _mm_and_ps(_mm_cmpgt_ps(major, _mm_setzero_ps()), lod_log2_4(major));
    /* lanes looked up here: asked for, footprint not NaN */
    ok = _mm_and_ps(_mm_castsi128_ps(LANES4(LANE)), _mm_cmpord_ps(la, lb));
    /* probe counts: 1 for a small footprint or no mips, else the axis
     * ratio rounded, clamped to 1 .. max_aniso (as tex_sample) */
    nomip = LANES4(NOMIP);
    single = _mm_or_ps(_mm_cmple_ps(major, _mm_set1_ps(1.0f)), _mm_castsi128_ps(nomip));
#undef LANES4
#undef IW
#undef IH
#undef NL
#undef NOMIP
#undef LANE
    if (fast) { /* the preview's mode: one probe at the major axis' level */
        n4 = _mm_and_si128(_mm_set1_epi32(1), _mm_castps_si128(ok));
        lod = lodA;
    } else {
        k4 = _mm_cvttps_epi32(_mm_add_ps(_mm_div_ps(major, minor), _mm_set1_ps(0.5f)));
        k4 = _mm_blendv_epi8(_mm_set1_epi32(max_aniso), k4, _mm_castps_si128(_mm_cmpgt_ps(minor, _mm_setzero_ps())));
        k4 = _mm_max_epi32(_mm_min_epi32(k4, _mm_set1_epi32(max_aniso)), _mm_set1_epi32(1));
        n4 = _mm_blendv_epi8(k4, _mm_set1_epi32(1), _mm_castps_si128(single));
        n4 = _mm_and_si128(n4, _mm_castps_si128(ok));
        lod = _mm_blendv_ps(lod_log2_4(_mm_div_ps(major, _mm_cvtepi32_ps(k4))), lodA, single);
    }
    /* pick_levels: level 0 at lod <= 0 (fast: 0.25) or without mips, the
     * last at lod >= its index, else (int)lod and, with the fraction as
     * weight where it is > 0, the next (fast, "brilinear": a fraction >=
     * 0.75 takes the next level alone, <= 0.25 this one alone, between
     * them the weight 2 (f - 0.25)) */
    {
        __m128i l0 = _mm_cvttps_epi32(lod);
        __m128 fr = _mm_sub_ps(lod, _mm_cvtepi32_ps(l0));
        const __m128 c0 = _mm_or_ps(_mm_cmple_ps(lod, _mm_set1_ps(fast ? 0.25f : 0.0f)), _mm_castsi128_ps(nomip));
        const __m128 c1 = _mm_andnot_ps(c0, _mm_cmpge_ps(lod, nl));
        __m128 mid;
        if (fast) {
            const __m128 up = _mm_cmpge_ps(fr, _mm_set1_ps(0.75f));
            l0 = _mm_sub_epi32(l0, _mm_castps_si128(up));
            fr = _mm_andnot_ps(_mm_or_ps(up, _mm_cmple_ps(fr, _mm_set1_ps(0.25f))),
                               _mm_mul_ps(_mm_set1_ps(2.0f), _mm_sub_ps(fr, _mm_set1_ps(0.25f))));
        }
        mid = _mm_andnot_ps(_mm_or_ps(c0, c1), _mm_cmpgt_ps(fr, _mm_setzero_ps()));
        const int nan_lanes = lanes & ~_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(n4, _mm_setzero_si128())));
        __m128i lvA = _mm_blendv_epi8(l0, _mm_cvttps_epi32(nl), _mm_castps_si128(c1)), lvB;
        lvA = _mm_andnot_si128(_mm_castps_si128(c0), lvA);
        fe = _mm_and_ps(mid, fr);
        lvB = _mm_sub_epi32(lvA, _mm_castps_si128(mid));
        live = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(n4, _mm_setzero_si128())));
        for (l = 0; l < 4; l++)
            if (nan_lanes >> l & 1) { /* a NaN footprint: tex_sample's plain bilinear */
                float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
                tex_sample(img[l], u[l], v[l], dx, dy, max_aniso, out[l]);
            }
        if (!live)
            return;
        {
            /* idle lanes: level 0, no blend */
            const __m128i idle = _mm_cmpeq_epi32(n4, _mm_setzero_si128());
            lvA = _mm_andnot_si128(idle, lvA);
            lvB = _mm_andnot_si128(idle, lvB);
            fe = _mm_andnot_ps(_mm_castsi128_ps(idle), fe);
        }
        {
            /* each lane's two levels (level 0: the image; idle lanes, probe
             * count 0, read level 0 of their stand-in image, in bounds) */
            const __m128i one1 = _mm_set1_epi32(1);
#define LEVELS(l)                                                                                  \
    const tex_mips *m##l = im[l]->mips;                                                          \
    const int a##l = _mm_extract_epi32(lvA, l), b##l = _mm_extract_epi32(lvB, l);                \
    const uint8_t *pa##l = a##l ? m##l->lv[a##l] : im[l]->rgba, *pb##l = b##l ? m##l->lv[b##l] : im[l]->rgba
            LEVELS(0);
            LEVELS(1);
            LEVELS(2);
            LEVELS(3);
#undef LEVELS
            bp[0] = pa0, bp[1] = pa1, bp[2] = pa2, bp[3] = pa3;
            bp[4] = pb0, bp[5] = pb1, bp[6] = pb2, bp[7] = pb3;
            /* level sizes without loads: tex_build_mips halves (rounding
             * down, 1 at least), so level k of a w x h image is
             * max(w >> k, 1) x max(h >> k, 1) */
            Wi = _mm256_set_m128i(_mm_max_epi32(_mm_srlv_epi32(w0, lvB), one1), _mm_max_epi32(_mm_srlv_epi32(w0, lvA), one1));
            Hi = _mm256_set_m128i(_mm_max_epi32(_mm_srlv_epi32(h0, lvB), one1), _mm_max_epi32(_mm_srlv_epi32(h0, lvA), one1));
        }
    }
    {
        __m128i t = _mm_max_epi32(n4, _mm_shuffle_epi32(n4, _MM_SHUFFLE(1, 0, 3, 2)));
        nmax = _mm_cvtsi128_si32(_mm_max_epi32(t, _mm_shuffle_epi32(t, _MM_SHUFFLE(2, 3, 0, 1))));
    }
    {
        const __m256 W = _mm256_cvtepi32_ps(Wi), H = _mm256_cvtepi32_ps(Hi);
        const __m128 nf = _mm_cvtepi32_ps(n4), one = _mm_castsi128_ps(_mm_cmpeq_epi32(n4, _mm_set1_epi32(1)));
        const __m128 invn = _mm_div_ps(_mm_set1_ps(1.0f), _mm_max_ps(nf, _mm_set1_ps(1.0f)));
        const __m256i zero = _mm256_setzero_si256();
        __m128 acc0 = _mm_setzero_ps(), acc1 = acc0, acc2 = acc0, acc3 = acc0, scale;
        for (i = 0; i < nmax; i++) {
            /* probe i: tex_sample's point along the major axis */
            const __m128 s = _mm_sub_ps(_mm_mul_ps(_mm_set1_ps((float)i + 0.5f), invn), _mm_set1_ps(0.5f));
            const __m128 up = _mm_blendv_ps(wrap01_4(_mm_add_ps(uw, _mm_mul_ps(s, mu))), uw, one);
            const __m128 vp = _mm_blendv_ps(wrap01_4(_mm_add_ps(vw, _mm_mul_ps(s, mv))), vw, one);
            const __m128 use = _mm_castsi128_ps(_mm_cmpgt_epi32(n4, _mm_set1_epi32(i)));
            const __m256 u8 = _mm256_insertf128_ps(_mm256_castps128_ps256(up), up, 1);
            const __m256 v8 = _mm256_insertf128_ps(_mm256_castps128_ps256(vp), vp, 1);
            __m256 x, y, fx0, fy0, frx, fry;
            __m256i x0, y0, x1, y1, r0, r1;
            __m256i g00, g01, g10, g11;
            /* bilinear() on both levels: texel coordinates, floors, fractions */
            x = _mm256_sub_ps(_mm256_mul_ps(u8, W), _mm256_set1_ps(0.5f));
            y = _mm256_sub_ps(_mm256_mul_ps(_mm256_sub_ps(_mm256_set1_ps(1.0f), v8), H), _mm256_set1_ps(0.5f));
            fx0 = _mm256_floor_ps(x), fy0 = _mm256_floor_ps(y);
            frx = _mm256_sub_ps(x, fx0), fry = _mm256_sub_ps(y, fy0);
            x0 = _mm256_cvttps_epi32(fx0), y0 = _mm256_cvttps_epi32(fy0);
            x0 = _mm256_add_epi32(x0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, x0), Wi));
            x0 = _mm256_sub_epi32(x0, _mm256_andnot_si256(_mm256_cmpgt_epi32(Wi, x0), Wi));
            y0 = _mm256_add_epi32(y0, _mm256_and_si256(_mm256_cmpgt_epi32(zero, y0), Hi));
            y0 = _mm256_sub_epi32(y0, _mm256_andnot_si256(_mm256_cmpgt_epi32(Hi, y0), Hi));
            x1 = _mm256_add_epi32(x0, _mm256_set1_epi32(1));
            x1 = _mm256_and_si256(x1, _mm256_cmpgt_epi32(Wi, x1));
            y1 = _mm256_add_epi32(y0, _mm256_set1_epi32(1));
            y1 = _mm256_and_si256(y1, _mm256_cmpgt_epi32(Hi, y1));
            r0 = _mm256_mullo_epi32(y0, Wi), r1 = _mm256_mullo_epi32(y1, Wi);
            {
                /* texels by plain loads (faster than AVX2 gathers on the
                 * CPUs measured), byte offsets within each lookup's level */
                _Alignas(32) uint32_t o00[8], o01[8], o10[8], o11[8];
                _mm256_store_si256((__m256i *)(void *)o00, _mm256_slli_epi32(_mm256_add_epi32(r0, x0), 2));
                _mm256_store_si256((__m256i *)(void *)o01, _mm256_slli_epi32(_mm256_add_epi32(r0, x1), 2));
                _mm256_store_si256((__m256i *)(void *)o10, _mm256_slli_epi32(_mm256_add_epi32(r1, x0), 2));
                _mm256_store_si256((__m256i *)(void *)o11, _mm256_slli_epi32(_mm256_add_epi32(r1, x1), 2));
#define LD(o, k) (*(const int32_t *)(const void *)(bp[k] + o[k]))
#define LD8(o) _mm256_setr_epi32(LD(o, 0), LD(o, 1), LD(o, 2), LD(o, 3), LD(o, 4), LD(o, 5), LD(o, 6), LD(o, 7))
                g00 = LD8(o00), g01 = LD8(o01), g10 = LD8(o10), g11 = LD8(o11);
#undef LD8
#undef LD
            }
            /* per channel (unrolled: the sums stay in registers) */
#define CHANNEL(c)                                                                                 \
    do {                                                                                           \
        __m256 a = chan8(g00, c), b = chan8(g01, c), cc = chan8(g10, c), d = chan8(g11, c), r;     \
        __m128 lo, hi;                                                                             \
        a = _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), frx));                             \
        cc = _mm256_add_ps(cc, _mm256_mul_ps(_mm256_sub_ps(d, cc), frx));                          \
        r = _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(cc, a), fry));                            \
        /* trilinear2's blend of the two levels, then the sum */                                   \
        lo = _mm256_castps256_ps128(r), hi = _mm256_extractf128_ps(r, 1);                          \
        lo = _mm_add_ps(lo, _mm_mul_ps(_mm_sub_ps(hi, lo), fe));                                   \
        acc##c = _mm_add_ps(acc##c, _mm_and_ps(lo, use));                                          \
    } while (0)
            CHANNEL(0);
            CHANNEL(1);
            CHANNEL(2);
            CHANNEL(3);
#undef CHANNEL
        }
        /* 1 / n / 255 (1 / 255 for one probe: the same number) */
        scale = _mm_div_ps(invn, _mm_set1_ps(255.0f));
        acc0 = _mm_mul_ps(acc0, scale);
        acc1 = _mm_mul_ps(acc1, scale);
        acc2 = _mm_mul_ps(acc2, scale);
        acc3 = _mm_mul_ps(acc3, scale);
        _MM_TRANSPOSE4_PS(acc0, acc1, acc2, acc3);
        {
            const __m128 rows[4] = {acc0, acc1, acc2, acc3};
            for (l = 0; l < 4; l++)
                if (live >> l & 1)
                    _mm_storeu_ps(out[l], rows[l]);
        }
    }
}

void tex_sample4(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                 const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                 float out[4][4])
{
    if (max_aniso > TEX_MAX_ANISO)
        max_aniso = TEX_MAX_ANISO;
    if (tex_simd_level() >= TEX_SIMD_AVX2)
        tex_sample4_avx2(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
    else
        tex_sample4_sse(img, u, v, dux, dvx, duy, dvy, max_aniso, lanes, out);
}

void tex_sample4_fast(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                      const float dvx[4], const float duy[4], const float dvy[4], float out[4][4])
{
    if (tex_simd_level() >= TEX_SIMD_AVX2)
        tex_sample4_avx2(img, u, v, dux, dvx, duy, dvy, -1, 15, out);
    else
        tex_sample4_fast_sse(img, u, v, dux, dvx, duy, dvy, out);
}

/* tex_sample4 with SSE4.1: the footprints in vectors, the probes one lane
 * at a time, interleaved */
static void tex_sample4_sse(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                            const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                            float out[4][4])
{
    _Alignas(16) float wf[4] = {1, 1, 1, 1}, hf[4] = {1, 1, 1, 1}, uw[4], vw[4], la4[4], lb4[4], maj4[4],
                       min4[4], mu4[4], mv4[4], lodA[4], ratio[4];
    tex_lv L[4];
    int n[4], maxn = 0, l, i;
    __m128 ax, ay, bx, by, la, lb, sel, major, minor, acc[4];
    if (max_aniso > TEX_MAX_ANISO)
        max_aniso = TEX_MAX_ANISO;
    for (l = 0; l < 4; l++)
        if (lanes >> l & 1) {
            wf[l] = (float)img[l]->w;
            hf[l] = (float)img[l]->h;
        }
    /* tex_sample's footprint, lane by lane the same operations */
    _mm_store_ps(uw, wrap01_4(_mm_loadu_ps(u)));
    _mm_store_ps(vw, wrap01_4(_mm_loadu_ps(v)));
    ax = _mm_mul_ps(_mm_loadu_ps(dux), _mm_load_ps(wf));
    ay = _mm_mul_ps(_mm_loadu_ps(dvx), _mm_load_ps(hf));
    bx = _mm_mul_ps(_mm_loadu_ps(duy), _mm_load_ps(wf));
    by = _mm_mul_ps(_mm_loadu_ps(dvy), _mm_load_ps(hf));
    la = _mm_add_ps(_mm_mul_ps(ax, ax), _mm_mul_ps(ay, ay));
    lb = _mm_add_ps(_mm_mul_ps(bx, bx), _mm_mul_ps(by, by));
    sel = _mm_cmpge_ps(la, lb);
    major = _mm_sqrt_ps(_mm_blendv_ps(lb, la, sel));
    minor = _mm_sqrt_ps(_mm_blendv_ps(la, lb, sel));
    _mm_store_ps(la4, la);
    _mm_store_ps(lb4, lb);
    _mm_store_ps(maj4, major);
    _mm_store_ps(min4, minor);
    _mm_store_ps(mu4, _mm_blendv_ps(_mm_loadu_ps(duy), _mm_loadu_ps(dux), sel));
    _mm_store_ps(mv4, _mm_blendv_ps(_mm_loadu_ps(dvy), _mm_loadu_ps(dvx), sel));
    _mm_store_ps(lodA, _mm_and_ps(_mm_cmpgt_ps(major, _mm_setzero_ps()), lod_log2_4(major)));
    _mm_store_ps(ratio, _mm_add_ps(_mm_div_ps(major, minor), _mm_set1_ps(0.5f)));
    for (l = 0; l < 4; l++) {
        n[l] = 0;
        if (!(lanes >> l & 1))
            continue;
        if (!(la4[l] == la4[l]) || !(lb4[l] == lb4[l])) {
            float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
            tex_sample(img[l], u[l], v[l], dx, dy, max_aniso, out[l]);
            continue;
        }
        if (maj4[l] <= 1.0f || !img[l]->mips) {
            pick_levels(img[l], img[l]->mips, lodA[l], 0, &L[l]);
            n[l] = 1;
        } else {
            int k = min4[l] > 0.0f ? _mm_cvttss_si32(_mm_set_ss(ratio[l])) : max_aniso;
            if (k > max_aniso)
                k = max_aniso;
            if (k < 1)
                k = 1;
            n[l] = k;
            pick_levels(img[l], img[l]->mips, lod_log2(maj4[l] / (float)k), 0, &L[l]);
        }
        maxn = n[l] > maxn ? n[l] : maxn;
        acc[l] = _mm_setzero_ps();
    }
    /* probe i of every lane in turn (independent lookups side by side),
     * each lane's sum in tex_sample's order */
    for (i = 0; i < maxn; i++)
        for (l = 0; l < 4; l++) {
            if (i >= n[l])
                continue;
            if (n[l] == 1) {
                acc[l] = probe(&L[l], uw[l], vw[l]);
            } else {
                float inv_n = 1.0f / (float)n[l], s = ((float)i + 0.5f) * inv_n - 0.5f;
                acc[l] = _mm_add_ps(acc[l], probe(&L[l], wrap01(uw[l] + s * mu4[l]), wrap01(vw[l] + s * mv4[l])));
            }
        }
    for (l = 0; l < 4; l++)
        if (n[l] == 1)
            _mm_storeu_ps(out[l], _mm_mul_ps(acc[l], _mm_set1_ps(1.0f / 255.0f)));
        else if (n[l] > 1)
            _mm_storeu_ps(out[l], _mm_mul_ps(acc[l], _mm_set1_ps(1.0f / (float)n[l] / 255.0f)));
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
