/* scene.h - the private layout of trs_scene, shared by the modules that
 * fill it (api_scene.c/scene.c inputs, select.c, tin.c glue, flatten.c glue,
 * render glue).  GPL-2.0-or-later. */
#ifndef TRS_SCENE_H
#define TRS_SCENE_H

#include "trs_internal.h"
#include "tin.h"
#include "texture.h"

struct flat_result; /* flatten.h */
struct render_cache; /* raycast.h */

/* Elevation given as a DEM raster (trs_scene_add_dem), kept whole in its
 * own CRS for bilinear sampling at mesh vertices (api_dem.c). */
typedef struct scene_dem {
    size_t w, h;
    float *z;          /* w*h, NaN = missing, already z_scaled */
    double gt[6];      /* GDAL geotransform in the DEM's own CRS (absolute) */
    double igt[4];     /* inverse of gt's linear part: pixel = igt * (X - gt0, Y - gt3) */
    int reproject;     /* non-zero when the DEM's CRS is not the working CRS */
    char *crs;         /* the DEM's CRS (canonical) when reproject, else NULL */
    double origin[2];  /* the scene's origin (working CRS) */
    /* working CRS (relative to origin) -> DEM CRS when reproject: ln x ln
     * nodes over lbox (xmin, ymin, xmax, ymax), row-major from ymin */
    size_t ln;
    double lbox[4];
    double *lxy;
    /* the window of cells under the parcels' extent (+ margin) */
    size_t c0, r0, cw, ch;
    size_t max_vertices; /* 0: no cap */
} scene_dem;

void scene_dem_destroy(scene_dem *d);
/** The plan vectors (working CRS, metres) of one column step and one row
 *  step of the scene's DEM grid at the parcels' centre (the inverse of the
 *  working-CRS -> pixel map's Jacobian there), for slopes of DEM cells
 *  whose CRS is not in metres (api_dem.c).  0 when the grid is degenerate
 *  there. */
int dem_cell_axes(const trs_scene *s, double ecol[2], double erow[2]);
/* The TIN of a scene with a DEM: simplified DEM cells (plus the scene's
 * points) through tin_build with the DEM as zfunc, checked and rebuilt until
 * every DEM cell centre inside the parcels is within the tolerance. */
int dem_build_tin(trs_ctx *ctx, trs_scene *s, tin_input *in, const trs_tin_opts *o, trs_progress *prog,
                  tin_mesh **out);

struct trs_scene {
    trs_scene_opts opts;       /* copied strings below */
    char *opt_working_crs, *opt_assume_crs;

    /* working CRS: canonical text ("EPSG:32638" or WKT) */
    char *crs;
    int have_crs;
    /* how it was chosen (trs_scene_get_crs_report): TRS_CRS_FROM_* */
    int crs_choice;
    const char *crs_reason;    /* static: "", "geographic", "not metres", "scale error" */
    char *crs_parcels;         /* the parcels' CRS, canonical */
    double crs_scale;          /* working CRS's worst scale factor at the centre (NaN: unknown) */
    double crs_parcels_scale;  /* the parcels' CRS's (NaN: not projected / unknown) */
    double crs_centre[2];      /* the parcels' centre, longitude/latitude (degrees) */
    double origin[3];          /* local origin in the working CRS (z = 0) */

    /* parcels (input order) */
    size_t nparcels;
    int64_t *fid;
    size_t nveg;
    char **veg_names;
    double *areas;             /* nparcels * nveg, NaN = NULL */
    /* parcel geometry: rings relative to origin, not closed (last != first) */
    size_t nrings;
    size_t *ring_off;          /* nrings + 1, into ring_xy (points) */
    double *ring_xy;           /* 2 per ring vertex */
    double *ring_z;            /* 1 per ring vertex, NaN if the WKB had no Z */
    int32_t *ring_parcel;      /* parcel index of each ring */
    int32_t *ring_part;        /* part (polygon) index within its parcel */
    uint8_t *ring_hole;        /* 1 for inner rings */
    size_t nparts;
    size_t cap_ring_off, cap_rings, cap_ring_pts; /* allocated capacities */
    double pextent[4];         /* parcels' extent, working CRS (absolute) */

    /* elevation points, relative to origin, z in metres */
    size_t npoints, cap_points;
    double *pts;               /* 3 per point */
    /* existing TIN triangles given as elevation (9 doubles each, relative) */
    size_t ntin_in;
    double *tin_in;
    scene_dem *dem;

    /* texture table */
    size_t ntex;
    int64_t *tex_id;
    char **tex_veg;
    char **tex_path;
    trs_image *tex_img;        /* ntex; .rgba NULL until loaded */

    /* selection */
    int selected;
    int32_t *parcel_tex;       /* texture row per parcel */
    int32_t *parcel_veg;       /* vegetation field per parcel, -1 = unused type */
    char *unused_type;

    /* derived stages */
    tin_mesh *tin;             /* NULL until built */
    int64_t *tri_fid;          /* per TIN triangle */
    int32_t *tri_veg;          /* per TIN triangle: vegetation field of its mixed-crop strip, -1 none;
                                * NULL without strips (api_tin.c, TRS_MIX_STRIPS) */
    struct flat_result *uv[2]; /* per enum trs_mapping, NULL until flattened */
    struct render_cache *rcache;
    struct bvh *bvh_stored;    /* a scene file's render BVH (bvh_io.c) for exaggeration
                                * bvh_stored_exag, taken over by the first render cache
                                * built for it; NULL otherwise */
    double bvh_stored_exag;

    int from_mesh;             /* created by trs_scene_create_from_mesh */
};

/* Drop derived stages from @p stage on: 0 = everything (selection, TIN,
 * texture coordinates, render cache), 1 = TIN and what depends on it,
 * 2 = texture coordinates and the render cache, 3 = the render cache. */
void scene_drop_derived(trs_scene *s, int stage);
/* Drop the texture selection and the render cache (which uses it); the TIN
 * and texture coordinates do not depend on the texture table. */
void scene_drop_selection(trs_scene *s);

/* Read every texture image whose rgba is still NULL (rows in @p rows_needed
 * only when non-NULL: a ntex byte mask).  Collects every failure into one
 * TRS_ERR_IO message listing all unreadable images.  (scene.c) */
void scene_free_textures(trs_scene *s);
/* Make texture row @p row opaque over the ground texture (texture.c) and
 * warn, naming @p path (NULL: an image given in memory), when it had
 * transparent pixels.  TRS_OK, TRS_ERR_NOMEM. */
int scene_texture_alpha(trs_ctx *ctx, trs_scene *s, size_t row, const char *path);
int scene_load_textures(trs_ctx *ctx, trs_scene *s, const uint8_t *rows_needed);
/** The alpha warning of scene_texture_alpha for row @p row's image, from
 *  its composite counts @p st (scene files keep them with the pixels). */
void scene_texture_alpha_warn(trs_ctx *ctx, const trs_scene *s, size_t row, const char *path,
                              const tex_alpha_stats *st);
/** Set need[row] = 1 (need: s->ntex bytes, zeroed by the caller) for every
 *  texture row a render reads (the selection's rows, every vegetation
 *  type's with mixed-crop strips, row 0 of a mesh scene); nonzero if any. */
int scene_texture_rows_needed(const trs_scene *s, uint8_t *need);

/* ---- the scene as the renderer's input (scene.c; raycast.h) -------------- */
struct rc_input;
/* Build the render cache for @p exaggeration and what @p o needs (outlines,
 * stretch, shading records), after loading and mipmapping the textures the
 * render shows.  *build_ms: the cache's build time (0 if it was cached). */
int scene_render_prepare(trs_ctx *ctx, trs_scene *s, double exaggeration, const trs_render_opts *o,
                         double *build_ms);
/* The render cache alone (vertices, normals, BVH) for @p exaggeration. */
int scene_render_cache(trs_ctx *ctx, trs_scene *s, double exaggeration, double *build_ms);
struct bvh;
/* The render BVH a render cache for @p exaggeration has (the scene's own
 * cache's, or one built as rc_prepare builds it: then *owned is it too,
 * for bvh_destroy).  TRS_ERR_NOMEM. */
int scene_render_bvh(trs_ctx *ctx, const trs_scene *s, double exaggeration, const struct bvh **out,
                     struct bvh **owned);
/* TRS_OK when the scene has everything a render with @p o reads (cache for
 * its exaggeration, shading records of its mapping, outline masks, stretch,
 * loaded and mipmapped textures); else TRS_ERR_MISUSE naming what is not
 * prepared. */
int scene_render_ready(trs_ctx *ctx, const trs_scene *s, const trs_render_opts *o);
/* Render a prepared scene (scene_render_prepare for @p o): the scene is
 * only read, so renders of one prepared scene may run side by side. */
int scene_render(trs_ctx *ctx, const trs_scene *s, const trs_camera *cam, const trs_render_opts *o,
                 const trs_render_buffers *bufs, trs_render_stats *stats, trs_progress *prog);

/* Parse one WKB Polygon/MultiPolygon into the scene's ring arrays (scene.c);
 * coordinates are appended as given (no CRS change).  @p prog (may be NULL)
 * is reported during the check of long rings; TRS_ERR_CANCELLED when it
 * cancels. */
int scene_parse_wkb(trs_ctx *ctx, trs_scene *s, int32_t parcel, int64_t fid,
                    const unsigned char *wkb, size_t size, trs_progress *prog);

#endif
