/* raycast.h - the renderer on plain arrays (rc_input): render cache (BVH,
 * normals, shading records) kept by the caller, camera frames (camera.c)
 * and the tiled renderer (raycast.c).
 * GPL-2.0-or-later. */
#ifndef TRS_RAYCAST_H
#define TRS_RAYCAST_H

#include "trs_internal.h"
#include "bvh.h"
#include "texture.h"

#include <stdatomic.h>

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
    float *cnorm;         /* nt * 9 + 3: per triangle its corners' smooth normals
                             (vn of corners 0, 1, 2, x y z each; 3 floats of
                             padding for 4-float loads), built for the first
                             render with smooth normals; NULL until then */
    struct vis_scratch *vis_scratch; /* the visibility pass's memory (vis.c), kept between
                             frames (at most 24 bytes per vertex, 16 per triangle and
                             20 per triangle and band of the largest frame), or NULL */
    atomic_int vis_busy;  /* a render is using vis_scratch (others plan in their own) */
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

/** The scene as the renderer sees it: plain arrays owned by the caller
 *  (scene.c's scene_render_input fills it from a scene; any other caller
 *  may fill it from its own mesh).  Textures come loaded (and mipmapped:
 *  tex_build_mips) by the caller; the renderer reads nothing else. */
typedef struct rc_input {
    double origin[3];               /* absolute coordinates of the local origin */
    size_t nv, nt;
    const double *xyz;              /* nv * 3, relative to the origin, unexaggerated */
    const int32_t *tri;             /* nt * 3 */
    const int32_t *tri_parcel;      /* nt parcel index per triangle (-1 outside), or NULL: all 0 */
    size_t nparcels;                /* parcels of the TIN's tags */
    const size_t *parcel_tri_start; /* nparcels + 1: the triangles of parcel p are
                                       [start[p], start[p + 1]) (stretch only) */
    const double *uv[2];            /* per mapping (enum trs_mapping): nt * 6, or NULL */
    const int32_t *tri_component[2];/* per mapping: nt connected-part ids, or NULL */
    const trs_image *const *parcel_img; /* nimg (nparcels if nimg is 0): the parcel's texture
                                       (loaded), or NULL; with mixed-crop strips the
                                       texture rows follow the parcels */
    size_t nimg;                    /* entries of parcel_img; 0: nparcels */
    const int32_t *tri_veg;         /* nt: vegetation field of the triangle's mixed-crop
                                       strip (-1 none), or NULL: no strips */
    const int32_t *veg_row;         /* per vegetation field: its texture row (-1 none);
                                       a strip triangle's image is parcel_img[nparcels + row] */
    const int64_t *tri_fid;         /* nt: fid per triangle, or NULL: from parcel_fid */
    const int64_t *parcel_fid;      /* nparcel_fid: fid per parcel (tri_fid NULL) */
    size_t nparcel_fid;
    int from_mesh;                  /* a plain mesh: grey, checker texture, no
                                       outlines on the mesh border */
    bvh **prebuilt;                 /* or NULL: *prebuilt (or NULL), a BVH that bvh_build made
                                       over these triangles at exaggeration prebuilt_exag (a
                                       scene file's, bvh_io.c); rc_prepare takes it over (sets
                                       *prebuilt NULL) instead of building one for that
                                       exaggeration */
    double prebuilt_exag;
} rc_input;

/** Build or rebuild the render cache @p *cache for @p exaggeration (no-op
 *  if *cache was built for it; the old cache is destroyed on a rebuild).
 *  *build_ms gets the time spent (0 if cached). */
int rc_prepare(trs_ctx *ctx, const rc_input *in, double exaggeration, struct render_cache **cache,
               double *build_ms);
/** Make sure what @p o needs exists in @p rc: outline masks, stretch of
 *  the mapping, shading records, procedural textures. */
int rc_prepare_extras(trs_ctx *ctx, struct render_cache *rc, const rc_input *in, const trs_render_opts *o);
/** Tests only: nonzero makes pinhole renders shade hit by hit with
 *  shade_hit instead of four at a time with shade_hit4 (same colours). */
extern int rc_debug_scalar_shading;
/** Tests only: nonzero makes the visibility pass's frames of several
 *  samples per pixel trace every sample (render_tile's general path)
 *  instead of each pixel's triangle representatives only
 *  (render_group_vis in raycast.c): the same colours but in pixels where a
 *  sample lies on an edge within float rounding. */
extern int rc_debug_all_samples;
/** Smooth shading reads the corners' normals beside the shading records
 *  (render_cache.cnorm): 0 (default), or 1 never (the vertex normals
 *  through the corner indices, as shade_env.cnorm NULL; tests compare the
 *  two: the same colours). */
extern int rc_cnorm_mode;
/** Primary visibility of pinhole frames (vis.c) instead of the BVH's
 *  packets: 0 (default) for full pinhole frames of at least RC_VIS_MIN_SPT
 *  (raycast.c) samples per triangle, where it is the faster path; 1 never
 *  (the BVH alone); 2 for every full pinhole frame (tests and benches
 *  compare the paths).  Orthographic cameras and windows always take the
 *  BVH. */
extern int rc_vis_mode;

/** Render with a prepared cache (validated arguments; rc_prepare_extras
 *  done for @p o).  The cache and the input are only read: renders of one
 *  prepared cache may run on several threads at once. */
int rc_render(trs_ctx *ctx, const struct render_cache *rc, const rc_input *in, const trs_camera *cam,
              const trs_render_opts *o, const trs_render_buffers *bufs, trs_render_stats *stats,
              trs_progress *prog);

#endif
