/* geo_meshgen.h - test meshes with known geodesics, shared by test_fmm.c,
 * test_mds.c and tests/bench/bench_fmm.c (header-only, static inline).
 *
 *   gm_param_grid   a ni x nj parameter grid mapped by a callback to 3D,
 *                   each cell split by one diagonal (random or fixed), and
 *                   optionally subdivided k x k inside each coarse triangle
 *                   (the fine mesh lies exactly on the coarse polyhedron, so
 *                   its fast-marching distances converge to the coarse
 *                   mesh's exact polyhedral geodesics)
 *   gm_icosphere    subdivided icosahedron on a sphere
 *   gm_cone         apex + rings (geodesic distance from the apex is the 3D
 *                   distance)
 *   gm_fold         a steep developable "folded" terrain z = f(x), f
 *                   piecewise linear with faces up to 80 degrees, vertices
 *                   jittered along y; exact geodesics = planar distances in
 *                   the unfolded (arc length, y) coordinates
 * Plain malloc: these are test fixtures, not library allocations.
 * GPL-2.0-or-later. */
#ifndef GEO_MESHGEN_H
#define GEO_MESHGEN_H

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct gm_mesh {
    size_t nv, nt;
    double *xyz;
    int32_t *tri;
    double *uv; /* optional per-vertex exact unfolding (2 per vertex) or NULL */
} gm_mesh;

static inline void gm_free(gm_mesh *m)
{
    free(m->xyz);
    free(m->tri);
    free(m->uv);
    memset(m, 0, sizeof *m);
}

static inline uint64_t gm_rng(uint64_t *s)
{
    /* splitmix64 */
    uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static inline double gm_unif(uint64_t *s) { return (double)(gm_rng(s) >> 11) / 9007199254740992.0; }

/* Map parameter (s, t) in [0, ni-1] x [0, nj-1] to 3D. */
typedef void (*gm_map_fn)(void *user, double s, double t, double *xyz);

/* diag: 0 all cells "/" , 1 alternate, 2 random (seed). */
static inline int gm_cell_diag(int diag, size_t i, size_t j, uint64_t seed)
{
    if (diag == 0)
        return 0;
    if (diag == 1)
        return (int)((i + j) & 1);
    {
        uint64_t s = seed ^ (i * 0x100000001b3ULL + j * 0xcbf29ce484222325ULL);
        return (int)(gm_rng(&s) & 1);
    }
}

/* Build the parameter grid mesh of ni x nj coarse vertices, each cell split
 * by its diagonal, each coarse triangle subdivided k x k (k >= 1).  The
 * callback gives the coarse vertex positions; fine vertices are linear
 * interpolations inside coarse triangles.  coarse_index (optional, ni*nj)
 * receives the fine index of each coarse vertex. */
static inline int gm_param_grid(size_t ni, size_t nj, size_t k, int diag, uint64_t seed,
                                gm_map_fn fn, void *user, gm_mesh *out, int32_t *coarse_index)
{
    size_t fi = (ni - 1) * k + 1, fj = (nj - 1) * k + 1, a, b, t = 0;
    double *cxyz = malloc(ni * nj * 3 * sizeof *cxyz);
    memset(out, 0, sizeof *out);
    out->nv = fi * fj;
    out->nt = 2 * (fi - 1) * (fj - 1);
    out->xyz = malloc(out->nv * 3 * sizeof *out->xyz);
    out->tri = malloc(out->nt * 3 * sizeof *out->tri);
    if (!cxyz || !out->xyz || !out->tri) {
        free(cxyz);
        gm_free(out);
        return -1;
    }
    for (a = 0; a < ni; a++)
        for (b = 0; b < nj; b++)
            fn(user, (double)a, (double)b, cxyz + 3 * (a * nj + b));
    for (a = 0; a < fi; a++)
        for (b = 0; b < fj; b++) {
            size_t ci = a / k, cj = b / k, d;
            double fs, ft;
            const double *p00, *p10, *p01, *p11;
            if (ci >= ni - 1)
                ci = ni - 2;
            if (cj >= nj - 1)
                cj = nj - 2;
            fs = (double)(a - ci * k) / (double)k;
            ft = (double)(b - cj * k) / (double)k;
            p00 = cxyz + 3 * (ci * nj + cj);
            p10 = cxyz + 3 * ((ci + 1) * nj + cj);
            p01 = cxyz + 3 * (ci * nj + cj + 1);
            p11 = cxyz + 3 * ((ci + 1) * nj + cj + 1);
            for (d = 0; d < 3; d++) {
                double v;
                if (gm_cell_diag(diag, ci, cj, seed) == 0) {
                    /* diagonal p00-p11 */
                    if (fs >= ft)
                        v = p00[d] + fs * (p10[d] - p00[d]) + ft * (p11[d] - p10[d]);
                    else
                        v = p00[d] + ft * (p01[d] - p00[d]) + fs * (p11[d] - p01[d]);
                } else {
                    /* diagonal p10-p01 */
                    if (fs + ft <= 1)
                        v = p00[d] + fs * (p10[d] - p00[d]) + ft * (p01[d] - p00[d]);
                    else
                        v = p11[d] + (1 - fs) * (p01[d] - p11[d]) + (1 - ft) * (p10[d] - p11[d]);
                }
                out->xyz[3 * (a * fj + b) + d] = v;
            }
        }
    for (a = 0; a + 1 < fi; a++)
        for (b = 0; b + 1 < fj; b++) {
            int32_t v00 = (int32_t)(a * fj + b), v10 = (int32_t)((a + 1) * fj + b);
            int32_t v01 = (int32_t)(a * fj + b + 1), v11 = (int32_t)((a + 1) * fj + b + 1);
            int32_t *q = out->tri + 6 * t;
            if (gm_cell_diag(diag, a / k, b / k, seed) == 0) {
                q[0] = v00, q[1] = v10, q[2] = v11;
                q[3] = v00, q[4] = v11, q[5] = v01;
            } else {
                q[0] = v00, q[1] = v10, q[2] = v01;
                q[3] = v10, q[4] = v11, q[5] = v01;
            }
            t++;
        }
    if (coarse_index)
        for (a = 0; a < ni; a++)
            for (b = 0; b < nj; b++)
                coarse_index[a * nj + b] = (int32_t)(a * k * fj + b * k);
    free(cxyz);
    return 0;
}

/* ---- icosphere ---------------------------------------------------------- */
static inline size_t gm_edge_mid(size_t *keys, int32_t *vals, size_t cap, int32_t i, int32_t j,
                                 gm_mesh *m, double r)
{
    size_t key, h;
    if (i > j) {
        int32_t s = i;
        i = j;
        j = s;
    }
    key = (size_t)i * 0x100000000ULL + (size_t)j + 1;
    h = (key * 0x9e3779b97f4a7c15ULL) % cap;
    while (keys[h] && keys[h] != key)
        h = (h + 1) % cap;
    if (!keys[h]) {
        double *p = m->xyz + 3 * m->nv, n;
        size_t d;
        for (d = 0; d < 3; d++)
            p[d] = 0.5 * (m->xyz[3 * (size_t)i + d] + m->xyz[3 * (size_t)j + d]);
        n = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        for (d = 0; d < 3; d++)
            p[d] *= r / n;
        keys[h] = key;
        vals[h] = (int32_t)m->nv++;
    }
    return (size_t)vals[h];
}

/* 10 * 4^level + 2 vertices. */
static inline int gm_icosphere(int level, double r, gm_mesh *out)
{
    static const int32_t F[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                     {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                     {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                     {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    double g = (1 + sqrt(5.0)) / 2;
    double V[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                       {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
    size_t nvmax = (size_t)10 * ((size_t)1 << (2 * level)) + 2, ntmax = (size_t)20 << (2 * level);
    size_t l, t, i;
    memset(out, 0, sizeof *out);
    out->xyz = malloc(nvmax * 3 * sizeof *out->xyz);
    out->tri = malloc(ntmax * 3 * sizeof *out->tri);
    if (!out->xyz || !out->tri) {
        gm_free(out);
        return -1;
    }
    for (i = 0; i < 12; i++) {
        double n = sqrt(V[i][0] * V[i][0] + V[i][1] * V[i][1] + V[i][2] * V[i][2]);
        out->xyz[3 * i] = V[i][0] * r / n;
        out->xyz[3 * i + 1] = V[i][1] * r / n;
        out->xyz[3 * i + 2] = V[i][2] * r / n;
    }
    out->nv = 12;
    memcpy(out->tri, F, sizeof F);
    out->nt = 20;
    for (l = 0; l < (size_t)level; l++) {
        size_t cap = 4 * out->nt * 3 + 17;
        size_t *keys = calloc(cap, sizeof *keys);
        int32_t *vals = malloc(cap * sizeof *vals), *nt2 = malloc(out->nt * 4 * 3 * sizeof *nt2);
        if (!keys || !vals || !nt2) {
            free(keys), free(vals), free(nt2);
            gm_free(out);
            return -1;
        }
        for (t = 0; t < out->nt; t++) {
            int32_t a = out->tri[3 * t], b = out->tri[3 * t + 1], c = out->tri[3 * t + 2];
            int32_t ab = (int32_t)gm_edge_mid(keys, vals, cap, a, b, out, r);
            int32_t bc = (int32_t)gm_edge_mid(keys, vals, cap, b, c, out, r);
            int32_t ca = (int32_t)gm_edge_mid(keys, vals, cap, c, a, out, r);
            int32_t *q = nt2 + 12 * t;
            q[0] = a, q[1] = ab, q[2] = ca;
            q[3] = b, q[4] = bc, q[5] = ab;
            q[6] = c, q[7] = ca, q[8] = bc;
            q[9] = ab, q[10] = bc, q[11] = ca;
        }
        free(out->tri);
        out->tri = nt2;
        out->nt *= 4;
        free(keys);
        free(vals);
    }
    return 0;
}

/* ---- cone ---------------------------------------------------------------- */
/* Apex (vertex 0) at (0,0,h), nr rings of nphi vertices down to radius rb at
 * z = 0; ring vertices are rotated by half a step every other ring. */
static inline int gm_cone(size_t nr, size_t nphi, double rb, double h, gm_mesh *out)
{
    size_t i, j, t = 0;
    memset(out, 0, sizeof *out);
    out->nv = 1 + nr * nphi;
    out->nt = nphi + 2 * (nr - 1) * nphi;
    out->xyz = malloc(out->nv * 3 * sizeof *out->xyz);
    out->tri = malloc(out->nt * 3 * sizeof *out->tri);
    if (!out->xyz || !out->tri) {
        gm_free(out);
        return -1;
    }
    out->xyz[0] = 0, out->xyz[1] = 0, out->xyz[2] = h;
    for (i = 0; i < nr; i++)
        for (j = 0; j < nphi; j++) {
            double f = (double)(i + 1) / (double)nr;
            double ph = 2 * 3.14159265358979323846 * ((double)j + 0.5 * (double)(i & 1)) /
                        (double)nphi;
            double *p = out->xyz + 3 * (1 + i * nphi + j);
            p[0] = f * rb * cos(ph);
            p[1] = f * rb * sin(ph);
            p[2] = h * (1 - f);
        }
    for (j = 0; j < nphi; j++) {
        int32_t *q = out->tri + 3 * t++;
        q[0] = 0, q[1] = (int32_t)(1 + j), q[2] = (int32_t)(1 + (j + 1) % nphi);
    }
    for (i = 0; i + 1 < nr; i++)
        for (j = 0; j < nphi; j++) {
            int32_t a = (int32_t)(1 + i * nphi + j), b = (int32_t)(1 + i * nphi + (j + 1) % nphi);
            int32_t c = (int32_t)(1 + (i + 1) * nphi + j),
                    d = (int32_t)(1 + (i + 1) * nphi + (j + 1) % nphi);
            int32_t *q = out->tri + 3 * t;
            if (i & 1) {
                /* odd ring is shifted +half: its j sits between next ring's j and j+1 */
                q[0] = a, q[1] = c, q[2] = d;
                q[3] = a, q[4] = d, q[5] = b;
            } else {
                /* even ring: next ring's j sits between this ring's j and j+1 */
                q[0] = a, q[1] = c, q[2] = b;
                q[3] = b, q[4] = c, q[5] = d;
            }
            t += 2;
        }
    return 0;
}

/* ---- steep developable fold terrain -------------------------------------- */
/* Profile z = f(x): segments of surface length seg_len[i] (multiples of ds)
 * and slope angle seg_deg[i].  Columns every ds of arc length (so every
 * fold is a column), rows every dy over [0, ny*dy], interior vertices
 * jittered in y by up to +-jit*dy, cells split by random diagonals.
 * out->uv = exact unfolding (arc length, y). */
static inline int gm_fold(size_t nseg, const double *seg_len, const double *seg_deg, double ds,
                          size_t ny, double dy, double jit, uint64_t seed, gm_mesh *out)
{
    size_t ncol = 1, i, j, c, t = 0;
    double *xs, *zs, *ss;
    for (i = 0; i < nseg; i++)
        ncol += (size_t)llround(seg_len[i] / ds);
    xs = malloc(ncol * sizeof *xs);
    zs = malloc(ncol * sizeof *zs);
    ss = malloc(ncol * sizeof *ss);
    memset(out, 0, sizeof *out);
    out->nv = ncol * (ny + 1);
    out->nt = 2 * (ncol - 1) * ny;
    out->xyz = malloc(out->nv * 3 * sizeof *out->xyz);
    out->uv = malloc(out->nv * 2 * sizeof *out->uv);
    out->tri = malloc(out->nt * 3 * sizeof *out->tri);
    if (!xs || !zs || !ss || !out->xyz || !out->uv || !out->tri) {
        free(xs), free(zs), free(ss);
        gm_free(out);
        return -1;
    }
    xs[0] = zs[0] = ss[0] = 0;
    c = 1;
    for (i = 0; i < nseg; i++) {
        size_t n = (size_t)llround(seg_len[i] / ds), q;
        double an = seg_deg[i] * 3.14159265358979323846 / 180;
        for (q = 0; q < n; q++, c++) {
            xs[c] = xs[c - 1] + ds * cos(an);
            zs[c] = zs[c - 1] + ds * sin(an);
            ss[c] = ss[c - 1] + ds;
        }
    }
    for (c = 0; c < ncol; c++)
        for (j = 0; j <= ny; j++) {
            double y = (double)j * dy;
            size_t v = c * (ny + 1) + j;
            if (j > 0 && j < ny)
                y += jit * dy * (2 * gm_unif(&seed) - 1);
            out->xyz[3 * v] = xs[c];
            out->xyz[3 * v + 1] = y;
            out->xyz[3 * v + 2] = zs[c];
            out->uv[2 * v] = ss[c];
            out->uv[2 * v + 1] = y;
        }
    for (c = 0; c + 1 < ncol; c++)
        for (j = 0; j < ny; j++) {
            int32_t v00 = (int32_t)(c * (ny + 1) + j), v10 = (int32_t)((c + 1) * (ny + 1) + j);
            int32_t v01 = v00 + 1, v11 = v10 + 1;
            int32_t *q = out->tri + 6 * t++;
            if (gm_rng(&seed) & 1) {
                q[0] = v00, q[1] = v10, q[2] = v11;
                q[3] = v00, q[4] = v11, q[5] = v01;
            } else {
                q[0] = v00, q[1] = v10, q[2] = v01;
                q[3] = v10, q[4] = v11, q[5] = v01;
            }
        }
    free(xs), free(zs), free(ss);
    return 0;
}

/* Fraction of triangles with an angle above 90 degrees, and the largest
 * face slope (degrees from horizontal). */
static inline void gm_stats(const gm_mesh *m, double *obtuse_frac, double *max_slope_deg)
{
    size_t t, nob = 0;
    double ms = 0;
    for (t = 0; t < m->nt; t++) {
        const double *p[3];
        int k;
        double n[3], e1[3], e2[3], nl;
        for (k = 0; k < 3; k++)
            p[k] = m->xyz + 3 * (size_t)m->tri[3 * t + k];
        for (k = 0; k < 3; k++) {
            const double *a = p[k], *b = p[(k + 1) % 3], *c = p[(k + 2) % 3];
            double d = (b[0] - a[0]) * (c[0] - a[0]) + (b[1] - a[1]) * (c[1] - a[1]) +
                       (b[2] - a[2]) * (c[2] - a[2]);
            if (d < 0) {
                nob++;
                break;
            }
        }
        for (k = 0; k < 3; k++) {
            e1[k] = p[1][k] - p[0][k];
            e2[k] = p[2][k] - p[0][k];
        }
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (nl > 0) {
            double s = acos(fmin(1.0, fabs(n[2]) / nl)) * 180 / 3.14159265358979323846;
            if (s > ms)
                ms = s;
        }
    }
    *obtuse_frac = m->nt ? (double)nob / (double)m->nt : 0;
    *max_slope_deg = ms;
}

#endif
