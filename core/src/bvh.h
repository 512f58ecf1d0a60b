/* bvh.h - 4-wide bounding volume hierarchy over triangles (bvh.c), single
 * rays traversed with SSE, watertight ray-triangle intersection.
 * Plain arrays only.  GPL-2.0-or-later. */
#ifndef TRS_BVH_H
#define TRS_BVH_H

#include "trs_internal.h"

/** Most triangles in one leaf (one SoA block of 4). */
#define BVH_LEAF_MAX 4

/** Four triangles in structure-of-arrays form: v[corner][axis][lane].
 *  Unused lanes hold a degenerate triangle (all zero) and id -1. */
typedef struct bvh_tri4 {
    float v[3][3][4];
    int32_t id[4];
} bvh_tri4;

/** A 4-wide node: child boxes in SoA, b[0..2] = min x,y,z, b[3..5] = max.
 *  child[i] >= 0: an inner node; < 0: leaf, ~child[i] = tri4 block index.
 *  Empty slots have an inverted box (never hit). */
typedef struct bvh_node4 {
    float b[6][4];
    int32_t child[4];
    int32_t pad[4];
} bvh_node4;

typedef struct bvh {
    size_t nnodes, nblocks, ntris;
    bvh_node4 *nodes;  /* node 0 is the root (when ntris > 0) */
    bvh_tri4 *blocks;
    float lo[3], hi[3]; /* bounds of everything */
} bvh;

/** Build over nt triangles with corners tri[3i..3i+2] into vtx (3 floats per
 *  vertex).  Deterministic: the tree does not depend on @p nthreads.
 *  Degenerate triangles are kept (never hit).  TRS_ERR_NOMEM. */
int bvh_build(trs_ctx *ctx, const float *vtx, size_t nv, const int32_t *tri, size_t nt,
              int nthreads, bvh **out);
void bvh_destroy(bvh *b);

/** A ray prepared for traversal (origin, unit or any direction). */
typedef struct bvh_ray {
    float o[3], d[3];
    float inv[3];
    int kx, ky, kz;
    float sx, sy, sz;
} bvh_ray;

typedef struct bvh_hit {
    float t;        /* along d, FLT_MAX / +inf on a miss */
    float b1, b2;   /* barycentric weights of corners 1 and 2 */
    int32_t tri;    /* triangle index, -1 on a miss */
} bvh_hit;

void bvh_ray_setup(bvh_ray *r, const float o[3], const float d[3]);
/** Closest hit with t in (tmin, tmax]; returns 1 on a hit. */
int bvh_intersect(const bvh *b, const bvh_ray *r, float tmin, float tmax, bvh_hit *hit);
/** Closest hits of up to four coherent rays at once (a packet: the lanes
 *  whose bit is set in @p active), t in (tmin, inf).  Each hit is the one
 *  bvh_intersect gives for that ray; rays whose direction signs differ
 *  from the first active ray's are traced alone. */
void bvh_intersect4(const bvh *b, const bvh_ray r[4], int active, float tmin, bvh_hit hit[4]);
/** Most rays of one bvh_intersect_packet call. */
#define BVH_PACKET_MAX 64
/** Closest hits of @p n (1 .. BVH_PACKET_MAX) coherent rays, t in (tmin,
 *  inf); each hit is the one bvh_intersect gives for that ray.  Rays from
 *  one common origin with one direction-sign octant (pinhole primary rays)
 *  are traversed as a packet, culled by one interval test per node; other
 *  packets fall back to bvh_intersect4 by fours. */
void bvh_intersect_packet(const bvh *b, const bvh_ray *r, int n, float tmin, bvh_hit *hit);
/** Any hit with t in (tmin, tmax); returns 1 if occluded. */
int bvh_occluded(const bvh *b, const bvh_ray *r, float tmin, float tmax);

/** Watertight test of one triangle (Woop et al. 2013), for tests and the
 *  brute-force baseline: returns 1 with t and barycentrics on a hit. */
int bvh_tri_intersect(const bvh_ray *r, const float *v0, const float *v1, const float *v2,
                      float tmin, float tmax, bvh_hit *hit);

#endif
