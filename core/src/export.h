/* export.h - the scene as the exporters see it (api_export.c builds it;
 * export_gltf.c, export_obj.c and export_web.c write it).  Plain arrays
 * borrowed from the scene plus the grouping of triangles into surfaces.
 * GPL-2.0-or-later. */
#ifndef TRS_EXPORT_H
#define TRS_EXPORT_H

#include "trs_internal.h"

#include <string.h>

/** Metres of ground per repeat of the ground texture on outside land (the
 *  renderer's RC_GROUND_REPEAT). */
#define EXP_GROUND_REPEAT 40.0
/** Side of the ground texture image written for outside land. */
#define EXP_GROUND_SIDE 256

/** A growable byte buffer (JSON text, binary chunks). */
typedef struct exp_buf {
    char *p;
    size_t n, cap;
    int failed; /* an allocation failed: the content is incomplete */
} exp_buf;

void exp_buf_free(exp_buf *b);
void exp_buf_add(exp_buf *b, const void *data, size_t n);
/** Append a string literal. */
#define exp_buf_lit(b, s) exp_buf_add((b), (s), strlen(s))
void exp_buf_printf(exp_buf *b, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/** A JSON string (quotes and escapes). */
void exp_buf_json_str(exp_buf *b, const char *s);
/** A JSON number (%.17g, or null when not finite). */
void exp_buf_json_num(exp_buf *b, double v);

/** One surface: the triangles of one connected part of a parcel (parcel
 *  >= 0, component = its tri_component), or all of outside (parcel -1). */
typedef struct exp_surface {
    int32_t parcel;
    int32_t component;
    int32_t ncomp;         /* surfaces of this parcel */
    int32_t tex_row;       /* a mixed-crop strip's texture row, -1: the parcel's texture */
    size_t t0, t1;         /* range in exp_scene.order */
} exp_surface;

typedef struct exp_texture {
    int used;              /* a parcel of the export uses it */
    int64_t id;
    const char *vegetation;
    const char *path;
    const struct trs_image *img; /* the scene's decoded image (NULL / rgba NULL: not loaded) */
    char material[128];    /* material name: vegetation with [A-Za-z0-9_-] kept */
} exp_texture;

typedef struct exp_scene {
    /* TIN (relative to origin) */
    size_t nv, nt;
    const double *xyz;
    const int32_t *tris;
    double origin[3];
    /* mappings: map[0] = the main one, map[1] the other (or -1) */
    int nmaps;
    int map[2];
    const double *uv[2];   /* 6 per triangle, v up */
    const int32_t *comp;   /* tri_component of map[0] */
    /* surfaces in output order: parcels (input order, components), outside */
    size_t nsurf;
    exp_surface *surf;
    int32_t *order;        /* triangle indices, grouped by surface */
    /* parcels */
    size_t nparcels;
    const int64_t *fid;
    const int32_t *parcel_tex; /* texture row per parcel, NULL without selection */
    const char **parcel_veg;   /* vegetation type per parcel (NULL entries without) */
    size_t nveg;
    char *const *veg_names;
    const double *areas;       /* nparcels * nveg */
    double (*stretch)[2][2];   /* per parcel, per map: l2, linf (NaN: unknown) */
    /* textures */
    size_t ntex;
    exp_texture *tex;
    int textured;          /* a texture table and a selection */
    /* georeference */
    const char *crs;
    char *crs_wkt;
    int epsg;
    double z_scale;
    double exaggeration;
    double camera[3][3];   /* default camera pos, look, up in the glTF frame */
    double camera_vfov, camera_aspect;
    const trs_export_opts *opts;
    trs_progress *prog;
} exp_scene;

/** Name of a mapping ("flatten", "projection"). */
const char *exp_map_name(int method);
/** Position of TIN vertex @p v in the glTF frame (x east, y up, z south). */
void exp_gltf_pos(const exp_scene *e, int32_t v, double out[3]);
/** Bytes of a file (trs_mfree); TRS_ERR_IO naming @p what and the path. */
int exp_read_file(trs_ctx *ctx, const char *what, const char *path, unsigned char **data, size_t *n);
/** Files of one export written to their temporary names and put in place
 * together at the end (exp_pending_commit, in the order added: the main
 * file last), so that a failure before that leaves every old file as it
 * was.  (api_export.c) */
typedef struct exp_pending exp_pending;
struct io_out;
exp_pending *exp_pending_new(void);
/** Take over a finished temporary file @p o (expected size, -1: any); on
 *  failure (out of memory) @p o is aborted.  @p set NULL: commit now. */
int exp_pending_add(trs_ctx *ctx, exp_pending *set, struct io_out *o, long long expect);
/** Commit every file in order; on the first failure the rest are dropped. */
int exp_pending_commit(trs_ctx *ctx, exp_pending *set);
/** Drop what was not committed and free @p set (NULL: no-op). */
void exp_pending_free(exp_pending *set);
/** Write @p n bytes to @p path safely: its temporary file goes to @p set
 *  (NULL: put in place at once). */
int exp_write_file(trs_ctx *ctx, exp_pending *set, const char *what, const char *path, const void *data, size_t n);
/** The image bytes to embed or copy for texture row @p row (-1: the ground
 *  texture): PNG and JPEG files as they are, others re-encoded as PNG.
 *  *mime "image/png" or "image/jpeg", *ext ".png" / ".jpg". */
int exp_image_bytes(trs_ctx *ctx, const exp_scene *e, int row, const char *scratch_dir,
                    unsigned char **data, size_t *n, const char **mime, const char **ext);

int exp_write_gltf(trs_ctx *ctx, const exp_scene *e, const char *path, int binary);
int exp_write_obj(trs_ctx *ctx, const exp_scene *e, const char *path);
int exp_write_web(trs_ctx *ctx, const exp_scene *e, const char *dir);

#endif
