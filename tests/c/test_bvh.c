/* test_bvh.c - BVH build and traversal against brute force; watertight
 * triangle test; determinism of the parallel build.  GPL-2.0-or-later. */
#include "tcheck.h"

#include "bvh.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static uint32_t rng_state = 12345u;
static float frand(void)
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return (float)(rng_state >> 8) / 16777216.0f;
}

/* A height-field grid: (n+1)^2 vertices, 2 n^2 triangles over [0, size]^2. */
static void grid_mesh(int n, float size, float **vtx, int32_t **tri, size_t *nv, size_t *nt)
{
    int i, j;
    *nv = (size_t)(n + 1) * (size_t)(n + 1);
    *nt = 2 * (size_t)n * (size_t)n;
    *vtx = malloc(*nv * 3 * sizeof(float));
    *tri = malloc(*nt * 3 * sizeof(int32_t));
    for (j = 0; j <= n; j++)
        for (i = 0; i <= n; i++) {
            float *p = *vtx + 3 * ((size_t)j * (size_t)(n + 1) + (size_t)i);
            p[0] = size * (float)i / (float)n;
            p[1] = size * (float)j / (float)n;
            p[2] = 0.05f * size * sinf(0.3f * (float)i) * cosf(0.2f * (float)j);
        }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            int32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
            int32_t *t = *tri + 6 * ((size_t)j * (size_t)n + (size_t)i);
            t[0] = a, t[1] = b, t[2] = d;
            t[3] = a, t[4] = d, t[5] = c;
        }
}

static int brute(const float *vtx, const int32_t *tri, size_t nt, const bvh_ray *r, bvh_hit *best)
{
    size_t i;
    best->tri = -1;
    best->t = INFINITY;
    for (i = 0; i < nt; i++) {
        bvh_hit h;
        if (bvh_tri_intersect(r, vtx + 3 * tri[3 * i], vtx + 3 * tri[3 * i + 1], vtx + 3 * tri[3 * i + 2],
                              0.0f, best->t, &h) &&
            (h.t < best->t || best->tri < 0)) {
            *best = h;
            best->tri = (int32_t)i;
        }
    }
    return best->tri >= 0;
}

/* The nearest triangle of the exact ray o + t d in long double (an
 * independent computation: triple products of the corners relative to o);
 * *margin gets the smallest barycentric coordinate of its hit. */
static int32_t ref_nearest(const float *vtx, const int32_t *tri, size_t nt, const double o[3], const double d[3],
                           double *margin)
{
    size_t i;
    int32_t best = -1;
    long double bt = INFINITY;
    *margin = 0;
    for (i = 0; i < nt; i++) {
        long double p[3][3], l[3], sum, t, n[3];
        int c, k;
        for (c = 0; c < 3; c++)
            for (k = 0; k < 3; k++)
                p[c][k] = (long double)vtx[3 * tri[3 * i + (size_t)c] + (size_t)k] - o[k];
        for (c = 0; c < 3; c++) {
            const long double *a = p[(c + 1) % 3], *b = p[(c + 2) % 3];
            l[c] = d[0] * (a[1] * b[2] - a[2] * b[1]) + d[1] * (a[2] * b[0] - a[0] * b[2]) +
                   d[2] * (a[0] * b[1] - a[1] * b[0]);
        }
        sum = l[0] + l[1] + l[2];
        if (sum == 0 || l[0] / sum < 0 || l[1] / sum < 0 || l[2] / sum < 0)
            continue;
        for (k = 0; k < 3; k++)
            n[k] = 0;
        for (c = 0; c < 3; c++) {
            const long double *a = p[(c + 1) % 3], *b = p[(c + 2) % 3];
            n[0] += a[1] * b[2] - a[2] * b[1];
            n[1] += a[2] * b[0] - a[0] * b[2];
            n[2] += a[0] * b[1] - a[1] * b[0];
        }
        t = (p[0][0] * n[0] + p[0][1] * n[1] + p[0][2] * n[2]) / sum;
        if (t > 0 && t < bt) {
            long double m = l[0] / sum;
            m = l[1] / sum < m ? l[1] / sum : m;
            m = l[2] / sum < m ? l[2] / sum : m;
            bt = t;
            best = (int32_t)i;
            *margin = (double)m;
        }
    }
    return best;
}

TEST(bvh_exact_rays_give_the_exact_nearest_triangle)
{
    /* pinhole packets from a far camera whose double origin and directions
     * are not floats: single rays, packets and brute force agree, and a
     * triangle other than the long-double nearest one is only taken when
     * that one is entered within 1e-7 of its edge */
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    int k, l, bad = 0, badref = 0, hits = 0;
    grid_mesh(40, 100.0f, &vtx, &tri, &nv, &nt);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 2, &b) == TRS_OK);
    for (k = 0; k < 100; k++) {
        bvh_ray r[BVH_PACKET_MAX];
        bvh_hit hp[BVH_PACKET_MAX];
        const double o[3] = {-29000.3 - 7000 * frand(), -25000.7 - 3000 * frand(), 600.1 + 8000 * frand()};
        const double c0[3] = {100 * frand(), 100 * frand(), 0};
        const double px = 0.04 + 0.4 * frand();
        for (l = 0; l < BVH_PACKET_MAX; l++) {
            double d[3] = {c0[0] + px * (l % 8) - o[0], c0[1] + px * (l / 8) - o[1], c0[2] - o[2]}, len;
            float of[3], df[3];
            int q;
            len = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (q = 0; q < 3; q++) {
                d[q] /= len;
                of[q] = (float)o[q];
                df[q] = (float)d[q];
            }
            bvh_ray_setup(&r[l], of, df);
            bvh_ray_exact(&r[l], o, d);
        }
        bvh_intersect_packet(b, r, BVH_PACKET_MAX, 0.0f, hp);
        for (l = 0; l < BVH_PACKET_MAX; l++) {
            bvh_hit h1, hb;
            double m = 0;
            int32_t ref;
            bvh_intersect(b, &r[l], 0.0f, INFINITY, &h1);
            brute(vtx, tri, nt, &r[l], &hb);
            if (h1.tri != hp[l].tri || hb.tri != h1.tri)
                bad++;
            ref = ref_nearest(vtx, tri, nt, r[l].od, r[l].dd, &m);
            hits += ref >= 0;
            if (ref != h1.tri && m > 1e-7)
                badref++;
        }
    }
    CHECK_EQ_INT(bad, 0);
    CHECK_EQ_INT(badref, 0);
    CHECK(hits > 1000);
    bvh_destroy(b);
    free(vtx);
    free(tri);
}

TEST(bvh_empty_and_single)
{
    bvh *b = NULL;
    float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    int32_t t[3] = {0, 1, 2};
    bvh_ray r;
    bvh_hit h;
    float o[3] = {0.25f, 0.25f, 1}, d[3] = {0, 0, -1};
    CHECK(bvh_build(NULL, v, 3, t, 0, 1, &b) == TRS_OK);
    bvh_ray_setup(&r, o, d);
    CHECK(!bvh_intersect(b, &r, 0, INFINITY, &h));
    CHECK_EQ_INT(h.tri, -1);
    bvh_destroy(b);
    CHECK(bvh_build(NULL, v, 3, t, 1, 1, &b) == TRS_OK);
    CHECK(bvh_intersect(b, &r, 0, INFINITY, &h));
    CHECK_EQ_INT(h.tri, 0);
    CHECK_NEAR(h.t, 1.0, 1e-6);
    CHECK_NEAR(h.b1, 0.25, 1e-6);
    CHECK_NEAR(h.b2, 0.25, 1e-6);
    CHECK(bvh_occluded(b, &r, 0, INFINITY));
    CHECK(!bvh_occluded(b, &r, 0, 0.5f)); /* blocker beyond tmax */
    o[0] = 0.6f, o[1] = 0.6f; /* outside the hypotenuse */
    bvh_ray_setup(&r, o, d);
    CHECK(!bvh_intersect(b, &r, 0, INFINITY, &h));
    bvh_destroy(b);
}

TEST(bvh_matches_brute_force)
{
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    int k, bad = 0, hits = 0;
    grid_mesh(40, 100.0f, &vtx, &tri, &nv, &nt);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 2, &b) == TRS_OK);
    for (k = 0; k < 3000; k++) {
        float o[3] = {-20 + 140 * frand(), -20 + 140 * frand(), 10 + 40 * frand()};
        float tg[3] = {100 * frand(), 100 * frand(), 0};
        float d[3] = {tg[0] - o[0], tg[1] - o[1], tg[2] - o[2]};
        float l = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        bvh_ray r;
        bvh_hit a, bf;
        d[0] /= l, d[1] /= l, d[2] /= l;
        bvh_ray_setup(&r, o, d);
        bvh_intersect(b, &r, 0, INFINITY, &a);
        brute(vtx, tri, nt, &r, &bf);
        if (bf.tri >= 0)
            hits++;
        if (a.tri != bf.tri && !(a.tri >= 0 && bf.tri >= 0 && a.t == bf.t))
            bad++;
        else if (a.tri >= 0 && fabsf(a.t - bf.t) > 1e-6f * bf.t)
            bad++;
        CHECK_EQ_INT(bvh_occluded(b, &r, 0, INFINITY), bf.tri >= 0);
    }
    CHECK_EQ_INT(bad, 0);
    CHECK(hits > 2500);
    bvh_destroy(b);
    free(vtx);
    free(tri);
}

TEST(bvh_build_independent_of_threads)
{
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *a = NULL, *c = NULL;
    grid_mesh(200, 1000.0f, &vtx, &tri, &nv, &nt); /* 80000 tris: parallel binning */
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 1, &a) == TRS_OK);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 3, &c) == TRS_OK);
    CHECK_EQ_INT(a->nnodes, c->nnodes);
    CHECK_EQ_INT(a->nblocks, c->nblocks);
    CHECK(a->nnodes == c->nnodes && !memcmp(a->nodes, c->nodes, a->nnodes * sizeof *a->nodes));
    CHECK(a->nblocks == c->nblocks && !memcmp(a->blocks, c->blocks, a->nblocks * sizeof *a->blocks));
    bvh_destroy(a);
    bvh_destroy(c);
    free(vtx);
    free(tri);
}

TEST(bvh_build_independent_of_threads_large)
{
    /* over 262144 triangles: tasks start above BVH_TASK_PRIMS (1/32 of all) */
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *a = NULL, *c = NULL;
    grid_mesh(370, 1000.0f, &vtx, &tri, &nv, &nt);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 1, &a) == TRS_OK);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 2, &c) == TRS_OK);
    CHECK(a->nnodes == c->nnodes && !memcmp(a->nodes, c->nodes, a->nnodes * sizeof *a->nodes));
    CHECK(a->nblocks == c->nblocks && !memcmp(a->blocks, c->blocks, a->nblocks * sizeof *a->blocks));
    bvh_destroy(a);
    bvh_destroy(c);
    free(vtx);
    free(tri);
}

TEST(bvh_build_survives_allocation_failures)
{
    /* every allocation of a parallel build fails in turn: TRS_ERR_NOMEM, out
     * NULL, nothing leaked (ASan) */
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    trs_ctx *ctx = NULL;
    long n, i;
    grid_mesh(200, 1000.0f, &vtx, &tri, &nv, &nt);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(bvh_build(ctx, vtx, nv, tri, nt, 2, &b), TRS_OK);
    n = trs_debug_fail_alloc_after(-1);
    CHECK(n >= 5);
    bvh_destroy(b);
    for (i = 0; i < n; i++) {
        int rc;
        b = (bvh *)&rc; /* must come back NULL */
        trs_debug_fail_alloc_after(i);
        rc = bvh_build(ctx, vtx, nv, tri, nt, 2, &b);
        trs_debug_fail_alloc_after(-1);
        CHECK_MSG(rc == TRS_ERR_NOMEM && b == NULL, "allocation %ld: rc %d", i, rc);
    }
    trs_ctx_destroy(ctx);
    free(vtx);
    free(tri);
}

TEST(bvh_nonfinite_and_huge_coordinates)
{
    /* a grid plus triangles with a NaN, an infinite or a 1e30 corner (the
     * build's general path, not its finite-box shortcuts): hits still match
     * brute force */
    float *vtx, *v2;
    int32_t *tri, *t2;
    size_t nv, nt, k;
    bvh *b = NULL;
    int bad = 0, hits = 0, r;
    grid_mesh(30, 100.0f, &vtx, &tri, &nv, &nt);
    v2 = malloc((nv + 3) * 3 * sizeof *v2);
    t2 = malloc((nt + 60) * 3 * sizeof *t2);
    memcpy(v2, vtx, nv * 3 * sizeof *v2);
    memcpy(t2, tri, nt * 3 * sizeof *t2);
    v2[3 * nv] = NAN, v2[3 * nv + 1] = 50, v2[3 * nv + 2] = 0;
    v2[3 * nv + 3] = 50, v2[3 * nv + 4] = INFINITY, v2[3 * nv + 5] = 0;
    v2[3 * nv + 6] = 1e30f, v2[3 * nv + 7] = 1e30f, v2[3 * nv + 8] = -1e30f;
    for (k = 0; k < 60; k++) { /* each odd corner joined to grid vertices */
        t2[3 * (nt + k)] = (int32_t)(nv + k % 3);
        t2[3 * (nt + k) + 1] = (int32_t)(7 * k % nv);
        t2[3 * (nt + k) + 2] = (int32_t)((7 * k + 1) % nv);
    }
    CHECK(bvh_build(NULL, v2, nv + 3, t2, nt + 60, 2, &b) == TRS_OK);
    for (r = 0; r < 2000; r++) {
        float o[3] = {-20 + 140 * frand(), -20 + 140 * frand(), 10 + 40 * frand()};
        float tg[3] = {100 * frand(), 100 * frand(), 0};
        float d[3] = {tg[0] - o[0], tg[1] - o[1], tg[2] - o[2]};
        float l = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        bvh_ray ray;
        bvh_hit a, bf;
        d[0] /= l, d[1] /= l, d[2] /= l;
        bvh_ray_setup(&ray, o, d);
        bvh_intersect(b, &ray, 0, INFINITY, &a);
        brute(v2, t2, nt + 60, &ray, &bf);
        if (bf.tri >= 0)
            hits++;
        if (a.tri != bf.tri && !(a.tri >= 0 && bf.tri >= 0 && a.t == bf.t))
            bad++;
    }
    CHECK_EQ_INT(bad, 0);
    CHECK(hits > 1500);
    bvh_destroy(b);
    free(vtx);
    free(tri);
    free(v2);
    free(t2);
}

TEST(bvh_degenerate_input)
{
    /* all triangles identical and zero-area ones mixed in: must build and not hit */
    size_t nt = 1000, i;
    float v[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.5f, 0, 0};
    int32_t *tri = malloc(nt * 3 * sizeof *tri);
    bvh *b = NULL;
    bvh_ray r;
    bvh_hit h;
    float o[3] = {0.2f, 0.2f, 1}, d[3] = {0, 0, -1};
    for (i = 0; i < nt; i++) {
        tri[3 * i] = 0;
        tri[3 * i + 1] = i & 1 ? 3 : 1; /* odd: collinear 0,3,... degenerate with 2? no: (0,3,1) */
        tri[3 * i + 2] = i & 1 ? 1 : 2;
    }
    CHECK(bvh_build(NULL, v, 4, tri, nt, 2, &b) == TRS_OK);
    bvh_ray_setup(&r, o, d);
    CHECK(bvh_intersect(b, &r, 0, INFINITY, &h));
    CHECK(h.tri >= 0 && (h.tri & 1) == 0);
    CHECK_NEAR(h.t, 1.0, 1e-6);
    bvh_destroy(b);
    free(tri);
}

TEST(bvh_blocks_of_small_leaves)
{
    /* clusters of 5 coincident triangles: a cluster cannot be split by its
     * centroids and is halved (2 + 3), so leaves hold 2.5 triangles on
     * average and the blocks outgrow the boxes' buffer (bvh_build's
     * BVH_BLOCK_RESERVE 3): the blocks get a buffer of their own.  Every
     * triangle in exactly one lane, the same tree on 1 and 2 threads, rays
     * hit their own cluster, and every allocation may fail. */
    const size_t nc = 300, nt = 5 * nc;
    float *v = malloc(nc * 9 * sizeof *v);
    int32_t *tri = malloc(nt * 3 * sizeof *tri), *seen = calloc(nt, sizeof *seen);
    bvh *a = NULL, *c = NULL;
    trs_ctx *ctx = NULL;
    size_t i, k, bad = 0;
    long n, f;
    for (i = 0; i < nc; i++) {
        const float x = 10.0f * (float)i, y = 3.0f * (float)(i % 7);
        const float p[9] = {x, y, 0, x + 1, y, 0, x, y + 1, 0};
        memcpy(v + 9 * i, p, sizeof p);
        for (k = 0; k < 5; k++) {
            tri[3 * (5 * i + k)] = (int32_t)(3 * i);
            tri[3 * (5 * i + k) + 1] = (int32_t)(3 * i + 1);
            tri[3 * (5 * i + k) + 2] = (int32_t)(3 * i + 2);
        }
    }
    CHECK(bvh_build(NULL, v, 3 * nc, tri, nt, 1, &a) == TRS_OK);
    CHECK(bvh_build(NULL, v, 3 * nc, tri, nt, 2, &c) == TRS_OK);
    CHECK_MSG(a->nblocks > nt / 3 + 1, "%zu blocks for %zu triangles", a->nblocks, nt);
    CHECK(a->nnodes == c->nnodes && !memcmp(a->nodes, c->nodes, a->nnodes * sizeof *a->nodes));
    CHECK(a->nblocks == c->nblocks && !memcmp(a->blocks, c->blocks, a->nblocks * sizeof *a->blocks));
    for (i = 0; i < a->nblocks; i++)
        for (k = 0; k < 4; k++) {
            int32_t t = a->blocks[i].id[k];
            if (t >= 0 && (size_t)t < nt)
                seen[t]++;
            else if (t != -1)
                bad++;
        }
    for (i = 0; i < nt; i++)
        bad += seen[i] != 1;
    CHECK_EQ_INT(bad, 0);
    for (i = 0; i < nc; i++) {
        bvh_ray r;
        bvh_hit h;
        float o[3] = {10.0f * (float)i + 0.25f, 3.0f * (float)(i % 7) + 0.25f, 5}, d[3] = {0, 0, -1};
        bvh_ray_setup(&r, o, d);
        if (!bvh_intersect(a, &r, 0, INFINITY, &h) || h.tri / 5 != (int32_t)i)
            bad++;
    }
    CHECK_EQ_INT(bad, 0);
    bvh_destroy(a);
    bvh_destroy(c);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(bvh_build(ctx, v, 3 * nc, tri, nt, 1, &a), TRS_OK);
    n = trs_debug_fail_alloc_after(-1);
    bvh_destroy(a);
    for (f = 0; f < n; f++) {
        int rc;
        a = (bvh *)&rc; /* must come back NULL */
        trs_debug_fail_alloc_after(f);
        rc = bvh_build(ctx, v, 3 * nc, tri, nt, 1, &a);
        trs_debug_fail_alloc_after(-1);
        CHECK_MSG(rc == TRS_ERR_NOMEM && a == NULL, "allocation %ld: rc %d", f, rc);
    }
    trs_ctx_destroy(ctx);
    free(v);
    free(tri);
    free(seen);
}

TEST(bvh_watertight_shared_edges)
{
    /* rays through exact vertices and edges of a grid, straight down and
     * slanted: none falls through */
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    int i, j, miss = 0;
    grid_mesh(16, 16.0f, &vtx, &tri, &nv, &nt);
    for (i = 0; i < (int)nv; i++)
        vtx[3 * i + 2] = 0; /* flat: every ray below hits */
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 1, &b) == TRS_OK);
    for (j = 2; j <= 28; j++)
        for (i = 2; i <= 28; i++) {
            float o[3] = {0.5f * (float)i, 0.5f * (float)j, 5}, d[3] = {0, 0, -1};
            float d2[3] = {0.3f, -0.2f, -1};
            float o2[3] = {0.5f * (float)i - 1.5f, 0.5f * (float)j + 1.0f, 5};
            bvh_ray r;
            bvh_hit h;
            bvh_ray_setup(&r, o, d);
            if (!bvh_intersect(b, &r, 0, INFINITY, &h))
                miss++;
            bvh_ray_setup(&r, o2, d2);
            if (!bvh_intersect(b, &r, 0, INFINITY, &h))
                miss++;
        }
    CHECK_EQ_INT(miss, 0);
    bvh_destroy(b);
    free(vtx);
    free(tri);
}

TEST(bvh_packets_match_single_rays)
{
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    int k, l, bad = 0, hits = 0;
    grid_mesh(60, 100.0f, &vtx, &tri, &nv, &nt);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 2, &b) == TRS_OK);
    for (k = 0; k < 4000; k++) {
        bvh_ray r[4];
        bvh_hit h4[4];
        float o[3] = {-20 + 140 * frand(), -20 + 140 * frand(), 10 + 40 * frand()};
        float spread = k % 3 == 0 ? 40.0f : 0.5f; /* some packets incoherent */
        int active = k % 7 == 0 ? (int)(frand() * 16) : 15;
        for (l = 0; l < 4; l++) {
            float tg[3] = {50 + 60 * (frand() - 0.5f) + spread * frand(), 50 + 60 * (frand() - 0.5f), 0};
            float d[3] = {tg[0] - o[0], tg[1] - o[1], tg[2] - o[2]};
            float len;
            if (k % 5 == 0)
                d[2] = -d[2] * (l & 1 ? 1.0f : -0.1f); /* mixed signs */
            len = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            d[0] /= len, d[1] /= len, d[2] /= len;
            bvh_ray_setup(&r[l], o, d);
        }
        bvh_intersect4(b, r, active, 0.0f, h4);
        for (l = 0; l < 4; l++) {
            bvh_hit h;
            if (!(active >> l & 1))
                continue;
            bvh_intersect(b, &r[l], 0.0f, INFINITY, &h);
            hits += h.tri >= 0;
            if (h.tri != h4[l].tri || (h.tri >= 0 && (h.t != h4[l].t || h.b1 != h4[l].b1)))
                bad++;
        }
    }
    CHECK_EQ_INT(bad, 0);
    CHECK(hits > 3000);
    bvh_destroy(b);
    free(vtx);
    free(tri);
}

TEST(bvh_big_packets_match_single_rays)
{
    /* packets of 1..64 rays from one origin (the interval-culled path), some
     * with grazing, vertical or axis-parallel directions, some with a
     * second origin or mixed signs (the fallback): every hit bit-equal to
     * the single ray's */
    float *vtx;
    int32_t *tri;
    size_t nv, nt;
    bvh *b = NULL;
    int k, l, bad = 0, hits = 0;
    grid_mesh(80, 100.0f, &vtx, &tri, &nv, &nt);
    for (k = 0; k < (int)nv; k++)
        vtx[3 * k + 2] = 3.0f * sinf(0.2f * vtx[3 * k]) * cosf(0.15f * vtx[3 * k + 1]);
    CHECK(bvh_build(NULL, vtx, nv, tri, nt, 2, &b) == TRS_OK);
    for (k = 0; k < 1500; k++) {
        bvh_ray r[BVH_PACKET_MAX];
        bvh_hit hp[BVH_PACKET_MAX];
        float o[3] = {-20 + 140 * frand(), -20 + 140 * frand(), 5 + 60 * frand()};
        float spread = k % 3 == 0 ? 40.0f : 1.0f;
        float c[3] = {100 * frand(), 100 * frand(), 0};
        int n = 1 + (int)(frand() * BVH_PACKET_MAX);
        if (n > BVH_PACKET_MAX)
            n = BVH_PACKET_MAX;
        for (l = 0; l < n; l++) {
            float d[3] = {c[0] + spread * (frand() - 0.5f) - o[0], c[1] + spread * (frand() - 0.5f) - o[1], -o[2]};
            float oo[3] = {o[0], o[1], o[2]}, len;
            if (k % 11 == 0)
                d[0] = d[1] = 0; /* straight down */
            if (k % 13 == 0)
                d[2] = -0.02f * o[2]; /* grazing */
            if (k % 17 == 0 && l == n - 1)
                oo[0] += 1.0f; /* a second origin: fallback */
            if (k % 19 == 0 && l == 0)
                d[2] = -d[2]; /* mixed signs: fallback */
            len = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            d[0] /= len, d[1] /= len, d[2] /= len;
            bvh_ray_setup(&r[l], oo, d);
        }
        bvh_intersect_packet(b, r, n, 0.0f, hp);
        for (l = 0; l < n; l++) {
            bvh_hit h;
            bvh_intersect(b, &r[l], 0.0f, INFINITY, &h);
            hits += h.tri >= 0;
            if (h.tri != hp[l].tri || h.t != hp[l].t || h.b1 != hp[l].b1 || h.b2 != hp[l].b2)
                bad++;
        }
    }
    CHECK_EQ_INT(bad, 0);
    CHECK(hits > 20000);
    bvh_destroy(b);
    free(vtx);
    free(tri);
}

TEST(bvh_packet_ties_pick_lowest_id)
{
    /* every triangle twice (the copy's corners rotated, so it lies in other
     * lanes and blocks): equal t on both, and the packet must give the
     * lower index, as brute force over all triangles does; pinhole packets
     * of 64 and of 4 x 16 rays, t and barycentrics bit-equal */
    float *vtx;
    int32_t *tri, *tri2;
    size_t nv, nt, i;
    bvh *b = NULL;
    int k, l, bad = 0, badt = 0, hits = 0;
    grid_mesh(24, 100.0f, &vtx, &tri, &nv, &nt);
    tri2 = malloc(2 * nt * 3 * sizeof *tri2);
    for (i = 0; i < nt; i++) {
        size_t d = (i * 7919) % nt; /* the copy at a scattered index */
        memcpy(tri2 + 3 * i, tri + 3 * i, 3 * sizeof *tri2);
        tri2[3 * (nt + d)] = tri[3 * i], tri2[3 * (nt + d) + 1] = tri[3 * i + 1];
        tri2[3 * (nt + d) + 2] = tri[3 * i + 2];
    }
    /* 7919 is prime and does not divide nt = 1152: d is a permutation */
    CHECK(bvh_build(NULL, vtx, nv, tri2, 2 * nt, 2, &b) == TRS_OK);
    for (k = 0; k < 300; k++) {
        bvh_ray r[BVH_PACKET_MAX];
        bvh_hit hp[BVH_PACKET_MAX];
        float o[3] = {-30 + 160 * frand(), -30 + 160 * frand(), 10 + 80 * frand()};
        float c[3] = {100 * frand(), 100 * frand(), 0}, px = 0.02f + 2.0f * frand();
        for (l = 0; l < BVH_PACKET_MAX; l++) {
            /* k even: 8 x 8 pixels; odd: 4 x 4 pixels of 4 samples each */
            float fx = k & 1 ? (float)(l / 4 % 4) + 0.25f + 0.5f * (float)(l & 1) : (float)(l % 8);
            float fy = k & 1 ? (float)(l / 16) + 0.25f + 0.5f * (float)(l >> 1 & 1) : (float)(l / 8);
            float d[3] = {c[0] + px * fx - o[0], c[1] + px * fy - o[1], c[2] - o[2]}, len;
            len = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            d[0] /= len, d[1] /= len, d[2] /= len;
            bvh_ray_setup(&r[l], o, d);
        }
        bvh_intersect_packet(b, r, BVH_PACKET_MAX, 0.0f, hp);
        for (l = 0; l < BVH_PACKET_MAX; l++) {
            bvh_hit h;
            brute(vtx, tri2, 2 * nt, &r[l], &h);
            hits += h.tri >= 0;
            if (h.tri != hp[l].tri)
                bad++;
            else if (h.tri >= 0 && (h.t != hp[l].t || h.b1 != hp[l].b1 || h.b2 != hp[l].b2))
                badt++;
        }
    }
    CHECK_EQ_INT(bad, 0);
    CHECK_EQ_INT(badt, 0);
    CHECK(hits > 10000);
    bvh_destroy(b);
    free(vtx);
    free(tri);
    free(tri2);
}

int main(void)
{
    RUN(bvh_packets_match_single_rays);
    RUN(bvh_big_packets_match_single_rays);
    RUN(bvh_packet_ties_pick_lowest_id);
    RUN(bvh_exact_rays_give_the_exact_nearest_triangle);
    RUN(bvh_empty_and_single);
    RUN(bvh_matches_brute_force);
    RUN(bvh_build_independent_of_threads);
    RUN(bvh_build_independent_of_threads_large);
    RUN(bvh_build_survives_allocation_failures);
    RUN(bvh_nonfinite_and_huge_coordinates);
    RUN(bvh_degenerate_input);
    RUN(bvh_blocks_of_small_leaves);
    RUN(bvh_watertight_shared_edges);
    return tcheck_summary("bvh");
}
