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

/** A ray prepared for traversal (origin, unit or any direction): the float
 *  ray the traversal uses, and the ray it stands for (od, dd: the pixel's
 *  double-precision ray, or the float ray itself).  The traversal keeps
 *  every box the exact ray enters (boxes widened by a bound on the distance
 *  between the two rays) and decides in double precision, on the exact
 *  ray, every triangle whose float test is within its error bound of an
 *  edge: the hit is the exact ray's nearest triangle up to double rounding.
 *  A ray set up by bvh_ray_setup alone (its own exact ray: shadow rays)
 *  keeps the float watertight test, double only on an edge function that
 *  is exactly zero. */
typedef struct bvh_ray {
    float o[3], d[3];
    float inv[3];
    int kx, ky, kz;
    float sx, sy, sz;
    double od[3], dd[3];
    float eo, ed; /* error bound of the float ray's tests: eo + ed * depth (bvh_ray_exact) */
    float pe, pd; /* distance of the float ray from the exact one: pe + pd * t (0: the same ray) */
} bvh_ray;

/** Unit roundoff of float (2^-24): the float tests' error bounds. */
#define BVH_ROUND 5.9604645e-8f

typedef struct bvh_hit {
    float t;        /* along d, FLT_MAX / +inf on a miss */
    float b1, b2;   /* barycentric weights of corners 1 and 2 */
    int32_t tri;    /* triangle index, -1 on a miss */
} bvh_hit;

/** Guard for zero direction components (keeps 1/d finite). */
#define BVH_DIR_EPS 1e-20f

/** Prepare a ray: reciprocal direction, and the shear of Woop et al. (the
 *  axis kz of the largest |d| component, kx, ky the others, swapped when
 *  d[kz] < 0 to keep the winding). */
static inline void bvh_ray_setup(bvh_ray *r, const float o[3], const float d[3])
{
    float ad0 = d[0] < 0 ? -d[0] : d[0], ad1 = d[1] < 0 ? -d[1] : d[1], ad2 = d[2] < 0 ? -d[2] : d[2];
    float g0 = ad0 < BVH_DIR_EPS ? (d[0] < 0 ? -BVH_DIR_EPS : BVH_DIR_EPS) : d[0];
    float g1 = ad1 < BVH_DIR_EPS ? (d[1] < 0 ? -BVH_DIR_EPS : BVH_DIR_EPS) : d[1];
    float g2 = ad2 < BVH_DIR_EPS ? (d[2] < 0 ? -BVH_DIR_EPS : BVH_DIR_EPS) : d[2];
    int kz = ad1 > ad0 ? 1 : 0, kx, ky;
    if (ad2 > (kz ? ad1 : ad0))
        kz = 2;
    r->o[0] = o[0], r->o[1] = o[1], r->o[2] = o[2];
    r->d[0] = d[0], r->d[1] = d[1], r->d[2] = d[2];
    r->inv[0] = 1.0f / g0;
    r->inv[1] = 1.0f / g1;
    r->inv[2] = 1.0f / g2;
    kx = kz == 2 ? 0 : kz + 1;
    ky = kx == 2 ? 0 : kx + 1;
    if (d[kz] < 0) {
        int t = kx;
        kx = ky;
        ky = t;
    }
    r->kx = kx, r->ky = ky, r->kz = kz;
    r->sz = r->inv[kz]; /* |d[kz]| is the largest component: never guarded */
    r->sx = d[kx] * r->sz;
    r->sy = d[ky] * r->sz;
    r->od[0] = o[0], r->od[1] = o[1], r->od[2] = o[2];
    r->dd[0] = d[0], r->dd[1] = d[1], r->dd[2] = d[2];
    r->eo = r->ed = 0; /* the float ray is its own exact ray */
    r->pe = r->pd = 0;
}

/** Set the exact ray a prepared float ray stands for (after
 *  bvh_ray_setup): origin @p o and unit direction @p d, which the float
 *  ray rounds (t along both is the same). */
static inline void bvh_ray_exact(bvh_ray *r, const double o[3], const double d[3])
{
    double e0 = o[0] - (double)r->o[0], e1 = o[1] - (double)r->o[1], e2 = o[2] - (double)r->o[2];
    double f0 = d[0] - (double)r->d[0], f1 = d[1] - (double)r->d[1], f2 = d[2] - (double)r->d[2];
    double eo, ed, ao;
    e0 = e0 < 0 ? -e0 : e0, e1 = e1 < 0 ? -e1 : e1, e2 = e2 < 0 ? -e2 : e2;
    f0 = f0 < 0 ? -f0 : f0, f1 = f1 < 0 ? -f1 : f1, f2 = f2 < 0 ? -f2 : f2;
    eo = e0 > e1 ? e0 : e1;
    eo = eo > e2 ? eo : e2;
    ed = f0 > f1 ? f0 : f1;
    ed = ed > f2 ? ed : f2;
    ao = (o[0] < 0 ? -o[0] : o[0]) + (o[1] < 0 ? -o[1] : o[1]) + (o[2] < 0 ? -o[2] : o[2]);
    r->od[0] = o[0], r->od[1] = o[1], r->od[2] = o[2];
    r->dd[0] = d[0], r->dd[1] = d[1], r->dd[2] = d[2];
    /* the float ray's distance from the exact ray in the sheared frame at
     * depth z along kz: the origin error (times 1 + |sx| + |sy| <= 3) plus
     * z times the shear's error, (|dd x| + |sx| |dd z|) / |d z| <= 2 sqrt 3 ed
     * (|d z| >= 1 / sqrt 3 for a unit direction) */
    r->eo = (float)(3.03 * eo);
    r->ed = (float)(3.5 * ed);
    /* |float ray (t) - exact ray (t)| <= eo + t ed per axis; the boxes are
     * widened by that (and the rounding of o +- pad) */
    r->pe = eo > 0 || ed > 0 ? (float)(1.01 * eo + 2.4e-7 * ao) : 0.0f;
    r->pd = (float)(1.01 * ed);
}
/** The error fields bvh_ray_exact sets, for rays whose float direction is
 *  their exact unit direction rounded to float (each component within
 *  2^-24 of it) and whose origin @p o rounds to the float origin @p of:
 *  the same for every ray of one origin (set them with bvh_ray_errors). */
typedef struct bvh_ray_err {
    float eo, ed, pe, pd;
} bvh_ray_err;
static inline bvh_ray_err bvh_ray_rounded_err(const double o[3], const float of[3])
{
    bvh_ray_err e;
    double eo = 0, ao = 0;
    int k;
    for (k = 0; k < 3; k++) {
        double a = o[k] - (double)of[k];
        a = a < 0 ? -a : a;
        eo = a > eo ? a : eo;
        ao += o[k] < 0 ? -o[k] : o[k];
    }
    /* as bvh_ray_exact with ed = 2^-24 */
    e.eo = (float)(3.03 * eo);
    e.ed = (float)(3.5 * 5.9604645e-8);
    e.pe = (float)(1.01 * eo + 2.4e-7 * ao);
    e.pd = (float)(1.01 * 5.9604645e-8);
    return e;
}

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
 *  one common origin (the same float bits) with one direction-sign octant
 *  (pinhole primary rays) are traversed as a packet, culled by one interval
 *  test per node and per group of rays; other packets fall back to
 *  bvh_intersect4 by fours. */
void bvh_intersect_packet(const bvh *b, const bvh_ray *r, int n, float tmin, bvh_hit *hit);
/** Any hit with t in (tmin, tmax); returns 1 if occluded. */
int bvh_occluded(const bvh *b, const bvh_ray *r, float tmin, float tmax);

/** Watertight test of one triangle (Woop et al. 2013), for tests and the
 *  brute-force baseline: returns 1 with t and barycentrics on a hit. */
int bvh_tri_intersect(const bvh_ray *r, const float *v0, const float *v1, const float *v2,
                      float tmin, float tmax, bvh_hit *hit);
/** The hit of one triangle (index @p id) that the traversals give for
 *  @p r with t in (0, inf): bvh_tri_intersect's test with tmin 0 and tmax
 *  +inf, bit for bit, without building a block (the visibility pass, vis.c,
 *  intersects each sample's ray with its triangle only).  Returns 1 with
 *  *hit set, 0 (hit->tri -1) when the test does not take the ray. */
int bvh_tri_hit(const bvh_ray *r, const float *v0, const float *v1, const float *v2, int32_t id, bvh_hit *hit);
/** bvh_tri_hit for four rays at once, lane l: ray r[l] and triangle id[l]
 *  (corners tris[3 id .. 3 id + 2] into vtx; id < 0: none, hit->tri -1).
 *  The same bits as bvh_tri_hit lane by lane (rays of one origin and
 *  shear in SSE, others one by one).  Returns the mask of lanes hit. */
int bvh_tri_hit4(const bvh_ray r[4], const float *vtx, const int32_t *tris, const int32_t id[4], bvh_hit hit[4]);

#endif
