/* bench_texture.c - the cost of texturing one sample (texture.c's
 * tex_sample4, the renderer's full anisotropic filter, TEX_MAX_ANISO
 * probes at most), old and new formulation in the same run:
 *   old: the SSE path (tex_simd_force(TEX_SIMD_SSE)), the code main had,
 *        kept as the path of CPUs without AVX2;
 *   new: the AVX2 path (probes of the four lanes in one list, eight
 *        bilinear lookups per step, texels by gathers), where the CPU has it.
 * Inputs: quads of four neighbouring samples as the renderer makes them
 * (shade_hit4): the 256 x 256 mipmapped checker and neutral ground of the
 * bench scenes, footprints from magnified to 40 texels, anisotropy 1 to
 * about 12 (about 2.2 probes per sample on average, as perf measured on
 * bench_embree's oblique camera), lanes of a quad close together with
 * nearly the same footprint.  Prints ns per textured sample of each, the
 * ratio old / new, the mean probe count, and whether the two gave the same
 * colours bit for bit.  Best of TRS_BENCH_REPEAT (default 5) interleaved
 * runs; timing on a shared machine is noisy: compare the ratio of one run.
 * Never fails on timing.  GPL-2.0-or-later. */
#include "texture.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/** Quads of samples in the set (inputs and outputs 1.5 MB: in cache, as
 *  the renderer's are), each looked up NPASS times per run. */
#define NQUAD 8192
#define NPASS 24

typedef struct quad {
    const trs_image *img[4];
    float u[4], v[4], dux[4], dvx[4], duy[4], dvy[4];
} quad;

static uint32_t seed = 2026u;
static float rnd(void)
{
    seed = seed * 1664525u + 1013904223u;
    return (float)(seed >> 8) / 16777216.0f;
}

/* the probe count tex_sample takes for one footprint (texels) */
static int probes_of(float ax, float ay, float bx, float by)
{
    float la = ax * ax + ay * ay, lb = bx * bx + by * by;
    float major = sqrtf(la > lb ? la : lb), minor = sqrtf(la > lb ? lb : la);
    int n;
    if (major <= 1.0f)
        return 1;
    n = minor > 0 ? (int)(major / minor + 0.5f) : TEX_MAX_ANISO;
    return n < 1 ? 1 : n > TEX_MAX_ANISO ? TEX_MAX_ANISO : n;
}

static double run(const quad *q, float (*out)[4][4], int level)
{
    double t;
    int i, p;
    tex_simd_force(level);
    t = cpu_now();
    for (p = 0; p < NPASS; p++)
        for (i = 0; i < NQUAD; i++)
            tex_sample4(q[i].img, q[i].u, q[i].v, q[i].dux, q[i].dvx, q[i].duy, q[i].dvy, TEX_MAX_ANISO, 15,
                        out[i]);
    return (cpu_now() - t) / NPASS;
}

int main(void)
{
    trs_image checker, ground;
    quad *q = malloc(sizeof *q * NQUAD);
    float(*o_old)[4][4] = malloc(sizeof *o_old * NQUAD), (*o_new)[4][4] = malloc(sizeof *o_new * NQUAD);
    const char *rep_env = getenv("TRS_BENCH_REPEAT");
    int rep = rep_env ? atoi(rep_env) : 5, r, i, l, wide;
    double best_old = 1e30, best_new = 1e30, probes = 0;
    if (!q || !o_old || !o_new || tex_make_checker(&checker, 256, 8) != TRS_OK ||
        tex_build_mips(&checker) != TRS_OK || tex_make_ground(&ground, TEX_GROUND_SIDE) != TRS_OK ||
        tex_build_mips(&ground) != TRS_OK) {
        printf("bench_texture: out of memory\n");
        return 1;
    }
    if (rep < 1)
        rep = 1;
    for (i = 0; i < NQUAD; i++) {
        /* rows of 32 quads along a scanline, as the renderer's tiles: a
         * footprint of 0.3 .. 40 texels (log-uniform per row, drifting
         * along it), anisotropy 1 .. ~12, any angle; the quad's lanes a
         * pixel apart, within 5 %, the next quad two pixels on */
        static const trs_image *im;
        static float size, ratio, ang, u0, v0;
        float c, s;
        if (i % 32 == 0) {
            im = rnd() < 0.85f ? &checker : &ground;
            size = powf(10.0f, -0.5f + 2.1f * rnd()) / 256.0f;
            ratio = 1.0f + 11.0f * rnd() * rnd() * rnd();
            ang = 6.2831853f * rnd();
            u0 = 100.0f * rnd(), v0 = 100.0f * rnd();
        }
        size *= 1.0f + 0.02f * (rnd() - 0.5f);
        ratio *= 1.0f + 0.02f * (rnd() - 0.5f);
        c = cosf(ang), s = sinf(ang);
        for (l = 0; l < 4; l++) {
            float j = 1.0f + 0.05f * (rnd() - 0.5f);
            float ax = size * j * c, ay = size * j * s, bx = -size * j / ratio * s, by = size * j / ratio * c;
            q[i].img[l] = im;
            q[i].u[l] = u0 + (float)(l & 1) * ax + (float)(l >> 1) * bx;
            q[i].v[l] = v0 + (float)(l & 1) * ay + (float)(l >> 1) * by;
            q[i].dux[l] = ax, q[i].dvx[l] = ay, q[i].duy[l] = bx, q[i].dvy[l] = by;
            probes += probes_of(ax * 256.0f, ay * 256.0f, bx * 256.0f, by * 256.0f);
        }
        u0 += 2.0f * size * c, v0 += 2.0f * size * s;
    }
    wide = tex_simd_force(TEX_SIMD_AVX2) >= 0 && tex_simd_level() == TEX_SIMD_AVX2;
    for (r = 0; r < rep; r++) {
        double a = run(q, o_old, TEX_SIMD_SSE), b = wide ? run(q, o_new, TEX_SIMD_AVX2) : a;
        best_old = a < best_old ? a : best_old;
        best_new = b < best_new ? b : best_new;
    }
    tex_simd_force(-1);
    printf("bench_texture: tex_sample4, full filter (at most %d probes), %d samples, %.2f probes per sample\n",
           TEX_MAX_ANISO, 4 * NQUAD, probes / (4.0 * NQUAD));
    printf("  old (SSE path)  %7.2f ns per sample\n", 1e9 * best_old / (4.0 * NQUAD));
    if (wide) {
        printf("  new (AVX2 path) %7.2f ns per sample\n", 1e9 * best_new / (4.0 * NQUAD));
        printf("  ratio old / new %.2fx; colours bit-identical: %s\n", best_old / best_new,
               memcmp(o_old, o_new, sizeof *o_old * NQUAD) == 0 ? "yes" : "NO");
    } else {
        printf("  new (AVX2 path): this CPU has no AVX2, not measured\n");
    }
    trs_image_clear(&checker);
    trs_image_clear(&ground);
    free(q);
    free(o_old);
    free(o_new);
    return 0;
}
