/* raycast.h - render cache (BVH, normals, mips) kept in the scene, camera
 * frames (camera.c) and the tiled renderer (raycast.c).
 * GPL-2.0-or-later. */
#ifndef TRS_RAYCAST_H
#define TRS_RAYCAST_H

#include "trs_internal.h"
#include "bvh.h"
#include "texture.h"

/** Per-triangle shading data for one texture mapping (64 bytes, triangle
 *  order), derived once from the corners so that shading a hit reads one
 *  cache line instead of recomputing edges, normal and barycentric
 *  gradients from three scattered vertices. */
typedef struct rc_srec {
    float nx, ny, nz;         /* unit geometric normal (e1 x e2); 0 if degenerate */
    float g1x, g1y, g1z;      /* in-plane gradient of barycentric b1 (1/m) */
    float g2x, g2y, g2z;      /* of b2 */
    float u0, v0;             /* uv of corner 0, integer part removed (repeat wrap) */
    float du1, dv1, du2, dv2; /* uv of corners 1 and 2 minus corner 0 */
    int32_t parcel;           /* parcel index, -1 outside */
} rc_srec;

/** What rendering derives from the TIN, for one vertical exaggeration.
 *  Exaggeration scales z about zref (the mean vertex height), so cameras
 *  aimed at the terrain stay aimed at it. */
struct render_cache {
    double exag;          /* exaggeration this cache was built for */
    double zref;          /* relative to the origin, unexaggerated */
    size_t nv, nt;
    float *vtx;           /* nv*3 relative to origin, z exaggerated */
    float *vn;            /* nv*3 unit smooth vertex normals */
    bvh *bvh;
    uint8_t *edge_mask;   /* nt: bit i = edge opposite corner i is a parcel
                             boundary; NULL until outlines are asked for */
    float *stretch[2];    /* nt per mapping: L2 stretch; NULL until asked */
    rc_srec *srec[2];     /* nt per mapping (uv 0 without one), 64-byte aligned;
                             NULL until rendered */
    void *srec_mem[2];    /* the allocations behind srec */
    trs_image checker;    /* built-in texture of textured meshes without one */
    trs_image ground;     /* neutral texture of "outside" land */
    double lo[3], hi[3];  /* bounds, relative, exaggerated */
};
void render_cache_destroy(struct render_cache *rc);

/** A camera resolved for one image: relative to the scene origin, double. */
typedef struct cam_frame {
    int ortho;
    double pos[3];        /* relative to origin */
    double f[3], r[3], u[3];
    double tx, ty;        /* tan(vfov/2) * W/H, tan(vfov/2) */
    double W, H;
    double ext[4];        /* ortho: extent relative to origin */
    double zstart;        /* ortho: z (relative) where rays start */
    double tshift;        /* ortho: t offset so t counts from the camera plane */
    double D0[3], Dx[3], Dy[3]; /* unnormalised direction D0 + fx Dx + fy Dy */
    float D0f[3], Dxf[3], Dyf[3]; /* the same in float (ray generation, footprints) */
} cam_frame;

/** Resolve @p cam for a W x H image.  TRS_ERR_MISUSE for a degenerate camera
 *  (look == pos, up parallel to the view, vfov outside (0, 180), empty
 *  ortho extent). @p ztop: highest scene z (relative), for ortho rays. */
int cam_setup(trs_ctx *ctx, const trs_camera *cam, const double origin[3], int W, int H,
              double ztop, cam_frame *out);
/** Ray through film point (fx, fy) (pixel units): origin and unit direction
 *  relative to the origin. */
void cam_ray(const cam_frame *c, double fx, double fy, double o[3], double d[3]);
/** The same ray with an unnormalised direction (for ray differentials). */
void cam_ray_raw(const cam_frame *c, double fx, double fy, double o[3], double d[3]);

/** Orbit camera geometry (absolute coordinates). */
void cam_orbit(const double target[3], double azimuth, double tilt, double distance, double vfov,
               trs_camera *out);

/** Build or rebuild the render cache for @p exaggeration (no-op if cached).
 *  *build_ms gets the time spent (0 if cached). */
struct trs_scene;
int rc_prepare(trs_ctx *ctx, struct trs_scene *s, double exaggeration, double *build_ms);
/** Make sure what @p o needs exists: outline masks, stretch of the mapping,
 *  texture images and their mips, procedural textures. */
int rc_prepare_extras(trs_ctx *ctx, struct trs_scene *s, const trs_render_opts *o);
/** Tests only: nonzero makes pinhole renders shade hit by hit with
 *  shade_hit instead of four at a time with shade_hit4 (same colours). */
extern int rc_debug_scalar_shading;

/** Render with a prepared cache (validated arguments). */
int rc_render(trs_ctx *ctx, struct trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
              const trs_render_buffers *bufs, trs_render_stats *stats, trs_progress *prog);

#endif
