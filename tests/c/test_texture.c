/* test_texture.c - the texture filter (texture.c) against an independent
 * reference: plain double-precision C written from the definition in
 * texture.h's comment on tex_sample (mip chain, wrap, footprint axes,
 * probe count, level and blend, probe positions, bilinear lookup), not
 * from texture.c.  Both instruction-set paths (SSE4.1, and AVX2 + FMA where
 * the CPU has them), one lookup (tex_sample) and four (tex_sample4,
 * tex_sample4_fast) and eight (tex_sample8), must stay within 1/255 per
 * channel of it, and of each other, on random footprints: isotropic and
 * anisotropic up to 40:1, minified and magnified, coordinates far outside
 * [0, 1) (wrap at the edges), NaN and infinite coordinates and footprints, a zero minor axis,
 * textures 1 x 1, 1 x 16, 37 x 23, 100 x 3 and a 64 x 64 checker, random
 * RGBA with alpha, with and without mips.
 *
 * Where the definition's two discrete decisions (major <= 1, and the
 * rounding of major / minor) are within float precision of their
 * threshold, either side is right: the reference evaluates both and takes
 * the nearer.  GPL-2.0-or-later. */
#include "tcheck.h"
#include "texture.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define TOL (1.0 / 255.0)

/* ---- the reference ----------------------------------------------------- */

#define REF_LEVELS 32

typedef struct ref_tex {
    int n; /* levels (1: no mips) */
    int w[REF_LEVELS], h[REF_LEVELS];
    uint8_t *px[REF_LEVELS]; /* px[0]: a copy of the image */
} ref_tex;

/* level k: box mean of 2 x 2 texels of level k - 1, clamped at an odd
 * edge, rounded half up; max(w >> k, 1) x max(h >> k, 1), down to 1 x 1 */
static void ref_make(ref_tex *R, const trs_image *img, int with_mips)
{
    int k;
    memset(R, 0, sizeof *R);
    R->w[0] = img->w, R->h[0] = img->h;
    R->px[0] = malloc((size_t)img->w * (size_t)img->h * 4);
    memcpy(R->px[0], img->rgba, (size_t)img->w * (size_t)img->h * 4);
    R->n = 1;
    if (!with_mips)
        return;
    for (k = 1; R->w[k - 1] > 1 || R->h[k - 1] > 1; k++) {
        const int pw = R->w[k - 1], ph = R->h[k - 1];
        const int w = img->w >> k > 1 ? img->w >> k : 1, h = img->h >> k > 1 ? img->h >> k : 1;
        int x, y, c;
        R->w[k] = w, R->h[k] = h;
        R->px[k] = malloc((size_t)w * (size_t)h * 4);
        for (y = 0; y < h; y++)
            for (x = 0; x < w; x++)
                for (c = 0; c < 4; c++) {
                    int xs[2] = {2 * x, 2 * x + 1}, ys[2] = {2 * y, 2 * y + 1}, s = 0, i, j;
                    for (j = 0; j < 2; j++)
                        for (i = 0; i < 2; i++) {
                            const int xx = xs[i] < pw ? xs[i] : pw - 1, yy = ys[j] < ph ? ys[j] : ph - 1;
                            s += R->px[k - 1][((size_t)yy * (size_t)pw + (size_t)xx) * 4 + (size_t)c];
                        }
                    R->px[k][((size_t)y * (size_t)w + (size_t)x) * 4 + (size_t)c] = (uint8_t)((s + 2) / 4);
                }
        R->n = k + 1;
    }
}

static void ref_free(ref_tex *R)
{
    int k;
    for (k = 0; k < R->n; k++)
        free(R->px[k]);
}

static double ref_wrap(double x)
{
    double r;
    if (!isfinite(x))
        return 0.0;
    r = x - floor(x);
    return r < 1.0 ? r : 0.0;
}

static int imod(long long i, int n)
{
    long long r = i % n;
    return (int)(r < 0 ? r + n : r);
}

/* B(level) at (u, v) in [0, 1), channels / 255 */
static void ref_bilinear(const ref_tex *R, int k, double u, double v, double out[4])
{
    const int W = R->w[k], H = R->h[k];
    const double x = u * W - 0.5, y = (1.0 - v) * H - 0.5, fx0 = floor(x), fy0 = floor(y);
    const double fx = x - fx0, fy = y - fy0;
    const int x0 = imod((long long)fx0, W), x1 = imod((long long)fx0 + 1, W);
    const int y0 = imod((long long)fy0, H), y1 = imod((long long)fy0 + 1, H);
    int c;
    for (c = 0; c < 4; c++) {
#define T(xx, yy) ((double)R->px[k][((size_t)(yy) * (size_t)W + (size_t)(xx)) * 4 + (size_t)c])
        const double top = T(x0, y0) * (1 - fx) + T(x1, y0) * fx, bot = T(x0, y1) * (1 - fx) + T(x1, y1) * fx;
#undef T
        out[c] = (top * (1 - fy) + bot * fy) / 255.0;
    }
}

/* one probe: (1 - f) B(l) + f B(l + 1) per the level rule */
static void ref_probe(const ref_tex *R, double lod, int fast, double u, double v, double out[4])
{
    double a[4], b[4], f;
    int l, c;
    if (lod <= (fast ? 0.25 : 0.0)) {
        ref_bilinear(R, 0, u, v, out);
        return;
    }
    if (lod >= R->n - 1) {
        ref_bilinear(R, R->n - 1, u, v, out);
        return;
    }
    l = (int)floor(lod);
    f = lod - l;
    if (fast) {
        if (f >= 0.75)
            l++, f = 0;
        else if (f <= 0.25)
            f = 0;
        else
            f = 2 * (f - 0.25);
    }
    ref_bilinear(R, l, u, v, a);
    if (f > 0) {
        ref_bilinear(R, l + 1, u, v, b);
        for (c = 0; c < 4; c++)
            a[c] = (1 - f) * a[c] + f * b[c];
    }
    memcpy(out, a, sizeof a);
}

/* The definition with its two decisions given: @p flat (one lookup of
 * level 0) and, when not, @p n probes. */
static void ref_eval(const ref_tex *R, double u, double v, const double ax[2], int flat, int n, double major, int fast,
                     double out[4])
{
    double acc[4] = {0, 0, 0, 0}, p[4];
    int i, c;
    u = ref_wrap(u), v = ref_wrap(v);
    if (flat) {
        ref_bilinear(R, 0, u, v, out);
        return;
    }
    for (i = 0; i < n; i++) {
        const double s = (i + 0.5) / n - 0.5;
        ref_probe(R, log2(major / n), fast, ref_wrap(u + s * ax[0]), ref_wrap(v + s * ax[1]), p);
        for (c = 0; c < 4; c++)
            acc[c] += p[c];
    }
    for (c = 0; c < 4; c++)
        out[c] = acc[c] / n;
}

/* max |got - reference| per channel over the readings of the definition
 * that float rounding may take (the nearest of them) */
static double ref_err(const ref_tex *R, float uf, float vf, const float dx[2], const float dy[2], int max_aniso,
                      const float got[4])
{
    const double u = uf, v = vf, w = R->w[0], h = R->h[0];
    const double a[2] = {dx[0] * w, dx[1] * h}, b[2] = {dy[0] * w, dy[1] * h};
    const double la = a[0] * a[0] + a[1] * a[1], lb = b[0] * b[0] + b[1] * b[1];
    const int fast = max_aniso < 0;
    int amax = fast ? -max_aniso : max_aniso, flats[2], nf = 0, ns[3], nn = 0, i, j, c;
    double major, minor, best = 1e30, r[4];
    double axis[2];
    if (amax > TEX_MAX_ANISO)
        amax = TEX_MAX_ANISO;
    if (amax < 1)
        amax = 1;
    if (isnan(la) || isnan(lb) || R->n == 1) {
        ref_eval(R, u, v, a, 1, 1, 0, fast, r);
        for (best = 0, c = 0; c < 4; c++)
            best = fmax(best, fabs(got[c] - r[c]));
        return best;
    }
    major = sqrt(la >= lb ? la : lb), minor = sqrt(la >= lb ? lb : la);
    axis[0] = la >= lb ? dx[0] : dy[0], axis[1] = la >= lb ? dx[1] : dy[1];
    flats[nf++] = major <= 1.0;
    if (fabs(major - 1.0) < 1e-5)
        flats[nf++] = !(major <= 1.0);
    {
        const double q = minor > 0 ? major / minor : INFINITY;
        int n = minor > 0 ? (int)fmin(floor(q + 0.5), 1e6) : amax;
        n = n < 1 ? 1 : n > amax ? amax : n;
        ns[nn++] = n;
        if (minor > 0 && isfinite(q)) { /* q + 1/2 near an integer */
            const double k = floor(q + 0.5);
            if (fabs(q - (k - 0.5)) < 1e-5 * q) {
                int lo = (int)fmin(k - 1, 1e6), hi = (int)fmin(k, 1e6);
                lo = lo < 1 ? 1 : lo > amax ? amax : lo;
                hi = hi < 1 ? 1 : hi > amax ? amax : hi;
                ns[nn++] = lo, ns[nn++] = hi;
            }
        }
    }
    for (i = 0; i < nf; i++)
        for (j = 0; j < (flats[i] ? 1 : nn); j++) {
            double e = 0;
            ref_eval(R, u, v, axis, flats[i], ns[j], major, fast, r);
            for (c = 0; c < 4; c++)
                e = fmax(e, fabs(got[c] - r[c]));
            best = fmin(best, e);
        }
    return best;
}

/* ---- the cases ----------------------------------------------------------- */

static uint32_t seed = 20261222u;
static double rnd(void)
{
    seed = seed * 1664525u + 1013904223u;
    return (double)(seed >> 8) / 16777216.0;
}

#define NIMG 6

typedef struct texset {
    trs_image img[NIMG];
    ref_tex ref[NIMG];
} texset;

static void random_rgba(trs_image *img, int w, int h)
{
    int k;
    img->w = w, img->h = h, img->mips = NULL;
    img->rgba = malloc((size_t)w * (size_t)h * 4);
    for (k = 0; k < w * h * 4; k++)
        img->rgba[k] = (uint8_t)(rnd() * 256.0);
}

/* 1 x 1, 1 x 16, 37 x 23, 100 x 3 (random RGBA, alpha too), a 64 x 64
 * checker, all mipmapped; and 37 x 23 without mips */
static void texset_make(texset *T)
{
    int k;
    random_rgba(&T->img[0], 1, 1);
    random_rgba(&T->img[1], 1, 16);
    random_rgba(&T->img[2], 37, 23);
    random_rgba(&T->img[3], 100, 3);
    CHECK(tex_make_checker(&T->img[4], 64, 8) == TRS_OK);
    random_rgba(&T->img[5], 37, 23);
    for (k = 0; k < NIMG; k++) {
        if (k != 5)
            CHECK(tex_build_mips(&T->img[k]) == TRS_OK);
        ref_make(&T->ref[k], &T->img[k], k != 5);
    }
}

static void texset_free(texset *T)
{
    int k;
    for (k = 0; k < NIMG; k++) {
        trs_image_clear(&T->img[k]);
        ref_free(&T->ref[k]);
    }
}

/* one random lookup: a footprint of 1e-4 .. 3 texture widths, axis ratio
 * 1 .. 40 at any angle, coordinates in [-50, 50), now and then NaN or
 * infinite coordinates or footprints, or a zero minor axis */
static void random_lookup(float *u, float *v, float dx[2], float dy[2])
{
    const double size = pow(10.0, -4.0 + 4.5 * rnd()), ratio = 1.0 + 39.0 * rnd() * rnd();
    const double ang = 6.283185307179586 * rnd(), c = cos(ang), s = sin(ang);
    *u = (float)(-50.0 + 100.0 * rnd());
    *v = (float)(-50.0 + 100.0 * rnd());
    dx[0] = (float)(size * c), dx[1] = (float)(size * s);
    dy[0] = (float)(-size / ratio * s), dy[1] = (float)(size / ratio * c);
    if (rnd() < 0.5) {
        float t = dx[0];
        dx[0] = dy[0], dy[0] = t;
        t = dx[1], dx[1] = dy[1], dy[1] = t;
    }
    if (rnd() < 0.02)
        *u = rnd() < 0.5 ? NAN : INFINITY;
    if (rnd() < 0.02)
        *v = -INFINITY;
    if (rnd() < 0.02)
        dx[0] = rnd() < 0.5 ? NAN : -INFINITY;
    if (rnd() < 0.02)
        dy[0] = dy[1] = 0.0f;
}

/* max error of tex_sample, tex_sample4 and tex_sample4_fast on path
 * @p level against the reference; their colours in @p keep (for the
 * comparison of the paths) */
#define NTRIAL 6000

typedef struct trial {
    int img[4], aniso, lanes;
    float u[4], v[4], dux[4], dvx[4], duy[4], dvy[4];
} trial;

static double worst_of_path(const texset *T, const trial *tr, int level, float (*keep)[3][4][4], long *looked)
{
    const int prev = tex_simd_force(level);
    double worst = 0;
    int t, l;
    *looked = 0;
    for (t = 0; t < NTRIAL; t++) {
        const trial *q = &tr[t];
        const trs_image *im4[4];
        float o4[4][4], of[4][4], one[4];
        for (l = 0; l < 4; l++)
            im4[l] = &T->img[q->img[l]];
        memset(o4, 0, sizeof o4);
        tex_sample4(im4, q->u, q->v, q->dux, q->dvx, q->duy, q->dvy, q->aniso, q->lanes, o4);
        tex_sample4_fast(im4, q->u, q->v, q->dux, q->dvx, q->duy, q->dvy, of);
        for (l = 0; l < 4; l++) {
            const float dx[2] = {q->dux[l], q->dvx[l]}, dy[2] = {q->duy[l], q->dvy[l]};
            const ref_tex *R = &T->ref[q->img[l]];
            double e;
            /* tex_sample with a fast count of up to 4 now and then */
            const int a1 = (t + l) % 7 == 0 ? -4 : q->aniso;
            tex_sample(im4[l], q->u[l], q->v[l], dx, dy, a1, one);
            e = ref_err(R, q->u[l], q->v[l], dx, dy, a1, one);
            worst = fmax(worst, e);
            CHECK_MSG(e <= TOL, "path %d, trial %d lane %d, tex_sample (aniso %d): error %.6f", level, t, l, a1, e);
            memcpy(keep[t][0][l], one, sizeof one);
            e = ref_err(R, q->u[l], q->v[l], dx, dy, -1, of[l]);
            worst = fmax(worst, e);
            CHECK_MSG(e <= TOL, "path %d, trial %d lane %d, tex_sample4_fast: error %.6f", level, t, l, e);
            memcpy(keep[t][1][l], of[l], sizeof one);
            if (q->lanes >> l & 1) {
                e = ref_err(R, q->u[l], q->v[l], dx, dy, q->aniso, o4[l]);
                worst = fmax(worst, e);
                CHECK_MSG(e <= TOL, "path %d, trial %d lane %d, tex_sample4 (aniso %d): error %.6f", level, t, l,
                          q->aniso, e);
                (*looked)++;
            } else {
                CHECK(o4[l][0] == 0 && o4[l][1] == 0 && o4[l][2] == 0 && o4[l][3] == 0); /* not written */
                memset(o4[l], 0, sizeof o4[l]);
            }
            memcpy(keep[t][2][l], o4[l], sizeof one);
        }
    }
    tex_simd_force(prev);
    return worst;
}

static void make_trials(trial *tr)
{
    int t, l;
    for (t = 0; t < NTRIAL; t++) {
        trial *q = &tr[t];
        q->aniso = t & 1 ? TEX_MAX_ANISO : 1 + t % TEX_MAX_ANISO;
        q->lanes = 1 + (int)(rnd() * 15.0);
        for (l = 0; l < 4; l++) {
            float dx[2], dy[2];
            q->img[l] = (int)(rnd() * NIMG);
            random_lookup(&q->u[l], &q->v[l], dx, dy);
            q->dux[l] = dx[0], q->dvx[l] = dx[1], q->duy[l] = dy[0], q->dvy[l] = dy[1];
        }
    }
}

TEST(texture_paths_meet_the_reference)
{
    texset T;
    trial *tr = malloc(sizeof *tr * NTRIAL);
    float(*ks)[3][4][4] = malloc(sizeof *ks * NTRIAL), (*kw)[3][4][4] = malloc(sizeof *kw * NTRIAL);
    double wsse, wlanes, wavx = 0, between = 0;
    long looked, looked2 = 0;
    int t, l, c, j, wide;
    texset_make(&T);
    make_trials(tr);
    /* the SSE path's per-lane code (images past 2^29 texels) too */
    tex_debug_sse_lanes = 1;
    wlanes = worst_of_path(&T, tr, TEX_SIMD_SSE, kw, &looked);
    tex_debug_sse_lanes = 0;
    CHECK(looked > 10000);
    wsse = worst_of_path(&T, tr, TEX_SIMD_SSE, ks, &looked);
    CHECK(looked > 10000);
    tex_simd_force(TEX_SIMD_AVX2);
    wide = tex_simd_level() == TEX_SIMD_AVX2;
    tex_simd_force(-1);
    if (wide) {
        wavx = worst_of_path(&T, tr, TEX_SIMD_AVX2, kw, &looked2);
        /* the two paths within the same bound of each other */
        for (t = 0; t < NTRIAL; t++)
            for (j = 0; j < 3; j++)
                for (l = 0; l < 4; l++)
                    for (c = 0; c < 4; c++)
                        between = fmax(between, fabs((double)ks[t][j][l][c] - kw[t][j][l][c]));
        CHECK_MSG(between <= TOL, "SSE and AVX2 paths differ by %.6f", between);
    }
    fprintf(stderr,
            "texture: max |error| vs the reference: SSE %.6f (per-lane code %.6f), AVX2 %s%.6f; SSE vs AVX2 %.6f "
            "(bound %.6f)\n",
            wsse, wlanes, wide ? "" : "(no AVX2) ", wavx, between, TOL);
    texset_free(&T);
    free(tr);
    free(ks);
    free(kw);
}

/* tex_sample8 on both paths against the same reference: eight lanes of
 * random lookups (the footprints of random_lookup, mostly mipmapped
 * images so the 8-wide code runs, now and then the unmipmapped one),
 * random lane sets, full filter counts 1 .. TEX_MAX_ANISO and the fast
 * mode (-1, -4); lanes not asked for are not written; where every lane's
 * image has mips, each lane is tex_sample's colour of the same path bit
 * for bit (the header's promise; an image without mips sends its group of
 * four to the SSE code, as tex_sample4 does). */
TEST(texture_sample8_meets_the_reference)
{
    texset T;
    int level, t, l;
    texset_make(&T);
    for (level = TEX_SIMD_SSE; level <= TEX_SIMD_AVX2; level++) {
        const int prev = tex_simd_force(level);
        double worst = 0;
        long looked = 0, same = 0, differ = 0;
        if (tex_simd_level() != level) { /* no AVX2 here */
            tex_simd_force(prev);
            continue;
        }
        for (t = 0; t < NTRIAL; t++) {
            const trs_image *im8[8];
            float u[8], v[8], dux[8], dvx[8], duy[8], dvy[8], o8[8][4];
            const int aniso = t % 5 == 0 ? -1 : t % 11 == 0 ? -4 : 1 + t % TEX_MAX_ANISO;
            const int lanes = t % 3 == 0 ? 255 : 1 + (int)(rnd() * 255.0);
            int mipped = 1;
            for (l = 0; l < 8; l++) {
                float dx[2], dy[2];
                im8[l] = &T.img[t % 7 == 0 ? (int)(rnd() * NIMG) : (int)(rnd() * 5)];
                mipped &= im8[l]->mips != NULL;
                random_lookup(&u[l], &v[l], dx, dy);
                dux[l] = dx[0], dvx[l] = dx[1], duy[l] = dy[0], dvy[l] = dy[1];
            }
            memset(o8, 0, sizeof o8);
            tex_sample8(im8, u, v, dux, dvx, duy, dvy, aniso, lanes, o8);
            for (l = 0; l < 8; l++) {
                const float dx[2] = {dux[l], dvx[l]}, dy[2] = {duy[l], dvy[l]};
                float one[4];
                double e;
                if (!(lanes >> l & 1)) {
                    CHECK(o8[l][0] == 0 && o8[l][1] == 0 && o8[l][2] == 0 && o8[l][3] == 0); /* not written */
                    continue;
                }
                e = ref_err(&T.ref[im8[l] - T.img], u[l], v[l], dx, dy, aniso, o8[l]);
                worst = fmax(worst, e);
                CHECK_MSG(e <= TOL, "path %d, trial %d lane %d, tex_sample8 (aniso %d): error %.6f", level, t, l,
                          aniso, e);
                tex_sample(im8[l], u[l], v[l], dx, dy, aniso, one);
                if (mipped) {
                    differ += memcmp(one, o8[l], sizeof one) != 0;
                    same++;
                }
                looked++;
            }
        }
        CHECK(looked > 20000 && same > 20000);
        CHECK_MSG(differ == 0, "path %d: %ld of %ld tex_sample8 lanes differ from tex_sample", level, differ, same);
        fprintf(stderr, "texture: tex_sample8 on path %d: max |error| vs the reference %.6f over %ld lookups\n",
                level, worst, looked);
        tex_simd_force(prev);
    }
    texset_free(&T);
}

/* The reference tells filters apart: a wrong filter (every footprint
 * looked up isotropically, one probe at the major axis' level) misses it
 * by more than the bound in many anisotropic lookups, so the bound above
 * does constrain the filter. */
TEST(texture_reference_rejects_a_wrong_filter)
{
    texset T;
    int t, far = 0, aniso = 0;
    texset_make(&T);
    for (t = 0; t < 3000; t++) {
        float u, v, dx[2], dy[2], iso[4];
        const int k = 2 + t % 3; /* 37 x 23, 100 x 3, checker */
        const double w = T.img[k].w, h = T.img[k].h;
        random_lookup(&u, &v, dx, dy);
        if (!isfinite(u) || !isfinite(v) || !isfinite(dx[0]) || dy[1] == 0.0f)
            continue;
        {
            const double la = dx[0] * w * dx[0] * w + dx[1] * h * dx[1] * h;
            const double lb = dy[0] * w * dy[0] * w + dy[1] * h * dy[1] * h;
            if (sqrt(fmax(la, lb)) < 2 || fmax(la, lb) < 6.25 * fmin(la, lb) || fmax(la, lb) > 1e4)
                continue;
        }
        aniso++;
        tex_sample(&T.img[k], u, v, dx, dy, 1, iso);
        far += ref_err(&T.ref[k], u, v, dx, dy, TEX_MAX_ANISO, iso) > TOL;
    }
    CHECK(aniso > 200);
    CHECK_MSG(far > aniso / 4, "%d of %d", far, aniso);
    texset_free(&T);
}

/* Known values, no reference needed: a footprint covering the texture
 * gives the mean colour; a texel centre magnified gives the texel; a 1 x 1
 * texture gives its texel everywhere. */
TEST(texture_known_values)
{
    trs_image img;
    float dx[2] = {1, 0}, dy[2] = {0, 1}, c[4];
    int lv;
    CHECK(tex_make_checker(&img, 64, 8) == TRS_OK);
    CHECK(tex_build_mips(&img) == TRS_OK);
    for (lv = TEX_SIMD_SSE; lv <= TEX_SIMD_AVX2; lv++) {
        const int prev = tex_simd_force(lv);
        dx[0] = 1, dx[1] = 0, dy[0] = 0, dy[1] = 1;
        tex_sample(&img, 0.3f, 0.6f, dx, dy, TEX_MAX_ANISO, c);
        CHECK_NEAR(c[0], (235 + 60) / 2.0 / 255, 1.0 / 255);
        CHECK_NEAR(c[2], (225 + 95) / 2.0 / 255, 1.0 / 255);
        CHECK_NEAR(c[3], 1.0, 1e-6);
        dx[0] = 1e-4f, dx[1] = 0, dy[0] = 0, dy[1] = 1e-4f;
        tex_sample(&img, 0.5f / 64, 1 - 0.5f / 64, dx, dy, TEX_MAX_ANISO, c);
        CHECK_NEAR(c[0], 60 / 255.0, 1e-4);
        tex_sample(&img, 3 + 0.5f / 64, -2 - 0.5f / 64 + 1, dx, dy, TEX_MAX_ANISO, c);
        CHECK_NEAR(c[0], 60 / 255.0, 1e-4);
        tex_simd_force(prev);
    }
    trs_image_clear(&img);
    {
        uint8_t px[4] = {10, 200, 77, 128};
        trs_image one;
        one.w = one.h = 1, one.mips = NULL;
        one.rgba = malloc(4);
        memcpy(one.rgba, px, 4);
        CHECK(tex_build_mips(&one) == TRS_OK);
        dx[0] = 3.5f, dx[1] = 0.1f, dy[0] = 0, dy[1] = 0.02f;
        tex_sample(&one, 12.3f, -7.7f, dx, dy, TEX_MAX_ANISO, c);
        CHECK_NEAR(c[0], 10 / 255.0, 1e-5);
        CHECK_NEAR(c[1], 200 / 255.0, 1e-5);
        CHECK_NEAR(c[3], 128 / 255.0, 1e-5);
        trs_image_clear(&one);
    }
}

int main(void)
{
    RUN(texture_paths_meet_the_reference);
    RUN(texture_sample8_meets_the_reference);
    RUN(texture_reference_rejects_a_wrong_filter);
    RUN(texture_known_values);
    return tcheck_summary("texture");
}
