/* bench_texture.c - the cost of texturing one sample (texture.c's
 * tex_sample4, the renderer's full anisotropic filter, TEX_MAX_ANISO
 * probes at most) and of shading one (shade.c's shade_hit4: normals, ray
 * differentials, the lookup, Lambert + ambient light, four hits at a
 * time, as the renderer calls it), old and new texture formulation in the
 * same run:
 *   old: the SSE path (tex_simd_force(TEX_SIMD_SSE)), the path of CPUs
 *        without AVX2;
 *   new: the AVX2 + FMA path (probes of the four lanes in one list, eight
 *        bilinear lookups per step, four texel weights per lookup and four
 *        FMAs per channel), where the CPU has it;
 *   eight: tex_sample8 on the AVX2 path (two quads per call: the
 *        footprints on eight lanes, one 8-wide step per mip level), as
 *        shade8 calls it; ratio against new, the same colours bit for bit.
 * (Against main's build: run its build/bench/bench_texture interleaved
 * with this one; both paths share the footprint code, which takes no
 * square root or division since issue 19.)
 * Inputs: quads of four neighbouring samples as the renderer makes them
 * (shade_hit4): the 256 x 256 mipmapped checker and neutral ground of the
 * bench scenes, footprints from magnified to 40 texels, anisotropy 1 to
 * about 12 (about 2.2 probes per sample on average, as perf measured on
 * bench_embree's oblique camera), lanes of a quad close together with
 * nearly the same footprint.  Prints ns per textured sample of each, the
 * ratio old / new, the mean probe count, and the largest difference of
 * the two paths' colours (within 1/255 by tests/c/test_texture.c).  Best of TRS_BENCH_REPEAT (default 5) interleaved
 * runs; timing on a shared machine is noisy: compare the ratio of one run.
 * Never fails on timing.  GPL-2.0-or-later. */
#include "shade.h"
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

static double maxdiff(const float *a, const float *b, size_t n)
{
    double m = 0;
    size_t i;
    for (i = 0; i < n; i++)
        m = fmax(m, fabs((double)a[i] - b[i]));
    return m;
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

/** Eight lanes: quads 2k and 2k + 1 side by side (tex_sample8). */
typedef struct oct {
    const trs_image *img[8];
    float u[8], v[8], dux[8], dvx[8], duy[8], dvy[8];
} oct;

static double run8(const oct *q, float (*out)[8][4])
{
    double t;
    int i, p;
    tex_simd_force(TEX_SIMD_AVX2);
    t = cpu_now();
    for (p = 0; p < NPASS; p++)
        for (i = 0; i < NQUAD / 2; i++)
            tex_sample8(q[i].img, q[i].u, q[i].v, q[i].dux, q[i].dvx, q[i].duy, q[i].dvy, TEX_MAX_ANISO, 255,
                        out[i]);
    return (cpu_now() - t) / NPASS;
}

/* ---- shading: hits of an oblique pinhole camera on a gently rolling
 * gridded terrain (1-4 degree facets, 12 m cells, 25 m per texture repeat,
 * a tenth of the cells "outside" land on the ground texture) ----------- */
#define SH_N 256          /* cells per side */
#define SH_CELL 12.0f     /* metres */
#define SH_W 1920
#define SH_H 1080
#define SH_X0 800         /* the shaded window of the image (pixels) */
#define SH_Y0 600
#define SH_WW 320
#define SH_WH 180
#define SH_NQ (SH_WW / 2 * SH_WH / 2)

typedef struct shade_set {
    struct render_cache rc;
    shade_env env;
    cam_frame cam;
    rc_srec *srec;
    int32_t *tris;
    const trs_image **pimg;
    bvh_ray *rays; /* 4 per quad */
    bvh_hit *hits;
    float *fx, *fy;
} shade_set;

static float frac(float x)
{
    return x - floorf(x);
}

static int shade_set_make(shade_set *S, const trs_image *checker, const trs_image *ground)
{
    const size_t nt = (size_t)SH_N * SH_N * 2, nv = (size_t)(SH_N + 1) * (SH_N + 1);
    const float o[3] = {0.5f * SH_N * SH_CELL, -400.0f, 350.0f};
    float f[3] = {0.0f, 1.0f, -0.45f}, r[3] = {1.0f, 0.0f, 0.0f}, up[3], fl, tx, ty;
    size_t t, v;
    int q, k;
    memset(S, 0, sizeof *S);
    S->srec = malloc(sizeof *S->srec * nt);
    S->tris = malloc(sizeof *S->tris * 3 * nt);
    S->rc.vn = malloc(sizeof(float) * 3 * (nv + 1));
    S->pimg = malloc(sizeof *S->pimg * 16);
    S->rays = malloc(sizeof *S->rays * 4 * SH_NQ);
    S->hits = malloc(sizeof *S->hits * 4 * SH_NQ);
    S->fx = malloc(sizeof(float) * 4 * SH_NQ);
    S->fy = malloc(sizeof(float) * 4 * SH_NQ);
    if (!S->srec || !S->tris || !S->rc.vn || !S->pimg || !S->rays || !S->hits || !S->fx || !S->fy)
        return -1;
    for (k = 0; k < 16; k++)
        S->pimg[k] = checker;
    for (v = 0; v < nv; v++) { /* vertex normals 1-4 degrees off vertical */
        float a = (1.0f + 3.0f * rnd()) * 0.0174533f, b = 6.2831853f * rnd();
        S->rc.vn[3 * v] = sinf(a) * cosf(b), S->rc.vn[3 * v + 1] = sinf(a) * sinf(b), S->rc.vn[3 * v + 2] = cosf(a);
    }
    for (t = 0; t < nt; t++) {
        const size_t cell = t / 2, cx = cell % SH_N, cy = cell / SH_N;
        const int second = (int)(t & 1);
        const float sgn = second ? -1.0f : 1.0f, x0 = (float)(cx + (size_t)second) * SH_CELL,
                    y0 = (float)(cy + (size_t)second) * SH_CELL;
        rc_srec *sr = &S->srec[t];
        float a = (1.0f + 3.0f * rnd()) * 0.0174533f, b = 6.2831853f * rnd();
        const size_t v00 = cy * (SH_N + 1) + cx;
        sr->nx = sinf(a) * cosf(b), sr->ny = sinf(a) * sinf(b), sr->nz = cosf(a);
        /* corner 0 at (x0, y0), 1 and 2 one cell along x and y (mirrored
         * in the second triangle) */
        sr->g1x = sgn / SH_CELL, sr->g1y = 0, sr->g1z = 0;
        sr->g2x = 0, sr->g2y = sgn / SH_CELL, sr->g2z = 0;
        sr->u0 = frac(x0 / 25.0f), sr->v0 = frac(y0 / 25.0f);
        sr->du1 = sgn * SH_CELL / 25.0f, sr->dv1 = 0, sr->du2 = 0, sr->dv2 = sgn * SH_CELL / 25.0f;
        sr->parcel = (cell * 2654435761u >> 7) % 10 == 0 ? -1 : (int32_t)(cell % 16);
        S->tris[3 * t] = (int32_t)(second ? v00 + SH_N + 2 : v00);
        S->tris[3 * t + 1] = (int32_t)(second ? v00 + SH_N + 1 : v00 + 1);
        S->tris[3 * t + 2] = (int32_t)(second ? v00 + 1 : v00 + SH_N + 1);
    }
    /* the camera: up = r x f, tan(vfov / 2) = 0.4 */
    fl = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (k = 0; k < 3; k++)
        f[k] /= fl;
    up[0] = r[1] * f[2] - r[2] * f[1], up[1] = r[2] * f[0] - r[0] * f[2], up[2] = r[0] * f[1] - r[1] * f[0];
    ty = 0.4f, tx = ty * SH_W / SH_H;
    for (k = 0; k < 3; k++) {
        S->cam.D0f[k] = f[k] - tx * r[k] + ty * up[k];
        S->cam.Dxf[k] = 2.0f * tx * r[k] / SH_W;
        S->cam.Dyf[k] = -2.0f * ty * up[k] / SH_H;
    }
    for (q = 0; q < SH_NQ; q++) /* 2 x 2 pixel quads, row by row */
        for (k = 0; k < 4; k++) {
            const int px = SH_X0 + 2 * (q % (SH_WW / 2)) + (k & 1), py = SH_Y0 + 2 * (q / (SH_WW / 2)) + (k >> 1);
            const float fx = (float)px + 0.5f, fy = (float)py + 0.5f;
            float d[3], l, th, hx, hy, lx, ly;
            size_t cx, cy;
            bvh_hit *h = &S->hits[4 * q + k];
            for (l = 0, v = 0; v < 3; v++) {
                d[v] = S->cam.D0f[v] + fx * S->cam.Dxf[v] + fy * S->cam.Dyf[v];
                l += d[v] * d[v];
            }
            for (v = 0; v < 3; v++)
                d[v] /= sqrtf(l);
            bvh_ray_setup(&S->rays[4 * q + k], o, d);
            th = -o[2] / d[2]; /* the plane z = 0 (the facets' tilt only shades) */
            hx = o[0] + th * d[0], hy = o[1] + th * d[1];
            cx = (size_t)fminf(fmaxf(hx / SH_CELL, 0.0f), SH_N - 1.0f);
            cy = (size_t)fminf(fmaxf(hy / SH_CELL, 0.0f), SH_N - 1.0f);
            lx = hx / SH_CELL - (float)cx, ly = hy / SH_CELL - (float)cy;
            lx = fminf(fmaxf(lx, 0.0f), 1.0f), ly = fminf(fmaxf(ly, 0.0f), 1.0f);
            h->t = th;
            if (lx + ly <= 1.0f) {
                h->tri = (int32_t)(2 * (cy * SH_N + cx)), h->b1 = lx, h->b2 = ly;
            } else {
                h->tri = (int32_t)(2 * (cy * SH_N + cx) + 1), h->b1 = 1.0f - lx, h->b2 = 1.0f - ly;
            }
            S->fx[4 * q + k] = fx, S->fy[4 * q + k] = fy;
        }
    S->rc.ground = *ground;
    S->env.rc = &S->rc;
    S->env.tris = S->tris;
    S->env.srec = S->srec;
    S->env.has_uv = 1;
    S->env.parcel_img = S->pimg;
    S->env.nparcels = 16;
    S->env.mode = TRS_SHADE_TEXTURE;
    S->env.smooth = 1;
    S->env.sun[0] = -0.5f, S->env.sun[1] = 0.5f, S->env.sun[2] = 0.70710678f; /* azimuth 315, altitude 45 */
    S->env.ambient = 0.35f;
    S->env.ground_repeat = 40.0f;
    S->env.neutral[0] = 0.80f, S->env.neutral[1] = 0.77f, S->env.neutral[2] = 0.66f;
    S->env.max_aniso = TEX_MAX_ANISO;
    return 0;
}

static void shade_set_free(shade_set *S)
{
    free(S->srec);
    free(S->tris);
    free(S->rc.vn);
    free(S->pimg);
    free(S->rays);
    free(S->hits);
    free(S->fx);
    free(S->fy);
}

static double shade_run(const shade_set *S, float (*rgb)[4][3], int level)
{
    static const int idx[4] = {0, 1, 2, 3};
    const float vis[4] = {-1, -1, -1, -1};
    uint64_t nshadow = 0;
    double t;
    int q, p;
    tex_simd_force(level);
    t = cpu_now();
    for (p = 0; p < NPASS / 4; p++)
        for (q = 0; q < SH_NQ; q++)
            shade_hit4(&S->env, &S->cam, 1.0f, S->rays + 4 * q, S->hits + 4 * q, idx, S->fx + 4 * q, S->fy + 4 * q,
                       vis, rgb[q], &nshadow);
    return (cpu_now() - t) / (NPASS / 4);
}

int main(void)
{
    trs_image checker, ground;
    quad *q = malloc(sizeof *q * NQUAD);
    float(*o_old)[4][4] = malloc(sizeof *o_old * NQUAD), (*o_new)[4][4] = malloc(sizeof *o_new * NQUAD);
    oct *q8 = malloc(sizeof *q8 * (NQUAD / 2));
    float(*o_8)[8][4] = malloc(sizeof *o_8 * (NQUAD / 2));
    const char *rep_env = getenv("TRS_BENCH_REPEAT");
    int rep = rep_env ? atoi(rep_env) : 5, r, i, l, wide;
    double best_old = 1e30, best_new = 1e30, best_8 = 1e30, probes = 0;
    if (!q || !o_old || !o_new || !q8 || !o_8 || tex_make_checker(&checker, 256, 8) != TRS_OK ||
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
    for (i = 0; i < NQUAD / 2; i++)
        for (l = 0; l < 8; l++) {
            const quad *a = &q[2 * i + l / 4];
            q8[i].img[l] = a->img[l % 4], q8[i].u[l] = a->u[l % 4], q8[i].v[l] = a->v[l % 4];
            q8[i].dux[l] = a->dux[l % 4], q8[i].dvx[l] = a->dvx[l % 4];
            q8[i].duy[l] = a->duy[l % 4], q8[i].dvy[l] = a->dvy[l % 4];
        }
    wide = tex_simd_force(TEX_SIMD_AVX2) >= 0 && tex_simd_level() == TEX_SIMD_AVX2;
    for (r = 0; r < rep; r++) {
        double a = run(q, o_old, TEX_SIMD_SSE), b = wide ? run(q, o_new, TEX_SIMD_AVX2) : a;
        double c = wide ? run8(q8, o_8) : a;
        best_old = a < best_old ? a : best_old;
        best_new = b < best_new ? b : best_new;
        best_8 = c < best_8 ? c : best_8;
    }
    tex_simd_force(-1);
    printf("bench_texture: tex_sample4, full filter (at most %d probes), %d samples, %.2f probes per sample\n",
           TEX_MAX_ANISO, 4 * NQUAD, probes / (4.0 * NQUAD));
    printf("  old (SSE path)  %7.2f ns per sample\n", 1e9 * best_old / (4.0 * NQUAD));
    if (wide) {
        printf("  new (AVX2 path) %7.2f ns per sample\n", 1e9 * best_new / (4.0 * NQUAD));
        printf("  ratio old / new %.2fx; max |old - new| %.2g of a channel\n", best_old / best_new,
               maxdiff(&o_old[0][0][0], &o_new[0][0][0], (size_t)16 * NQUAD));
        printf("  eight (tex_sample8, AVX2) %7.2f ns per sample; ratio new / eight %.2fx; max |new - eight| %.2g\n",
               1e9 * best_8 / (4.0 * NQUAD), best_new / best_8,
               maxdiff(&o_new[0][0][0], &o_8[0][0][0], (size_t)16 * NQUAD));
    } else {
        printf("  new (AVX2 path): this CPU has no AVX2, not measured\n");
    }
    {
        shade_set S;
        float(*s_old)[4][3] = malloc(sizeof *s_old * SH_NQ), (*s_new)[4][3] = malloc(sizeof *s_new * SH_NQ);
        double so = 1e30, sn = 1e30;
        if (!s_old || !s_new || shade_set_make(&S, &checker, &ground) != 0) {
            printf("bench_texture: out of memory\n");
            return 1;
        }
        for (r = 0; r < rep; r++) {
            double a = shade_run(&S, s_old, TEX_SIMD_SSE), b = wide ? shade_run(&S, s_new, TEX_SIMD_AVX2) : a;
            so = a < so ? a : so;
            sn = b < sn ? b : sn;
        }
        tex_simd_force(-1);
        printf("shade_hit4, textured + lit (smooth normals, no shadows): oblique camera, %d hits, 1920x1080 "
               "pixel steps\n",
               4 * SH_NQ);
        printf("  old (SSE texture path)  %7.2f ns per shaded sample\n", 1e9 * so / (4.0 * SH_NQ));
        if (wide)
            printf("  new (AVX2 texture path) %7.2f ns per shaded sample; ratio old / new %.2fx; "
                   "max |old - new| %.2g\n",
                   1e9 * sn / (4.0 * SH_NQ), so / sn, maxdiff(&s_old[0][0][0], &s_new[0][0][0], (size_t)12 * SH_NQ));
        shade_set_free(&S);
        free(s_old);
        free(s_new);
    }
    trs_image_clear(&checker);
    trs_image_clear(&ground);
    free(q);
    free(o_old);
    free(o_new);
    free(q8);
    free(o_8);
    return 0;
}
