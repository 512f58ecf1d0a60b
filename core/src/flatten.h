/* flatten.h - per-parcel texture coordinates: surface flattening and
 * top-down projection (flatten.c).  GPL-2.0-or-later. */
#ifndef TRS_FLATTEN_H
#define TRS_FLATTEN_H

#include "trs_internal.h"
#include "tin.h"
#include "arap.h"

/** Texture coordinates of one mapping over a TIN. */
typedef struct flat_result {
    size_t nt;
    double *uv;              /* 6 per triangle (corner u,v), v up */
    int32_t *tri_component;  /* surface index within the parcel (-1 outside) */
    size_t *part_start;      /* nparcels + 1: parcel p's surfaces are
                                parts[part_start[p] .. part_start[p + 1]) */
    trs_flatten_part *parts; /* per surface, in parcel order then component order */
    trs_flatten_opts opts;   /* as computed (azimuth pointer cleared) */
} flat_result;

void flat_result_destroy(flat_result *r);

/** What flat_surface did (diagnostics for tests and benchmarks). */
typedef struct flat_stats {
    int embedding;        /* 0 projection, 1 MDS, 2 exact (single triangle),
                             3 projection because MDS failed */
    int reflected;        /* the embedding was mirrored and got reflected */
    int start;            /* the refinement started from: 0 the embedding,
                             1 the projection (lower ARAP energy, or MDS folded) */
    int guard;            /* projection guard: 0 the refined map met the
                             projection's L2 and Linf as it was, 1 parts of it
                             were moved towards the projection, 2 the
                             projection itself was kept */
    int guard_rounds;     /* rounds the guard took */
    size_t guard_moved;   /* vertices the guard moved towards the projection */
    double l2_projection, linf_projection; /* the projection's stretch (the
                             guard's bounds; 0 when not computed) */
    double l2_refined, linf_refined; /* the refined map's, before the guard */
    double mds_s;         /* seconds in fast marching + MDS */
    double refine_s;      /* seconds in ARAP (factor + iterations) */
    arap_info arap;
} flat_stats;

/** Texture coordinates of one connected surface (nv vertices, xyz 3 per
 *  vertex in any metric frame, nt triangles CCW seen from above).  uv gets
 *  2 doubles per vertex, v up: for TRS_MAP_FLATTEN the (landmark) MDS
 *  embedding of fast-marching geodesic distances, reflected if mirrored
 *  (not computed, in auto landmark mode, where the projection is within
 *  FLAT_SKIP_MDS_RTOL of an isometry: the projection is the start then),
 *  refined by opts->refine ARAP iterations, then rotated and translated
 *  (best rigid motion without reflection, vertex-area weighted) onto the
 *  surface's x, y; for TRS_MAP_PROJECTION x, y.  Then rotated by
 *  @p azimuth degrees (the ground bearing that texture +v points to) about
 *  the frame's origin, and scaled: METRIC divides by
 *  opts->metres_per_repeat, FIT maps the bounding box into [0,1]^2 with
 *  its aspect kept, centred.  @p st optional.  Returns TRS_OK,
 *  TRS_ERR_NUMERIC, TRS_ERR_NOMEM, TRS_ERR_CANCELLED. */
int flat_surface(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt, const int32_t *tri,
                 const trs_flatten_opts *opts, double azimuth, double *uv, trs_progress *prog,
                 flat_stats *st);

/** Texture coordinates of every parcel of a TIN, per connected component
 *  of each parcel's triangles (components joined through shared vertices,
 *  numbered from 0 in order of their first triangle).  @p fid (optional)
 *  names parcels in messages.  Outside triangles get uv 0 and component
 *  -1. */
int flat_tin(trs_ctx *ctx, const tin_mesh *tin, const int64_t *fid,
             const trs_flatten_opts *opts, trs_progress *prog, flat_result **out);

/** Distortion of a result over parcel @p parcel's triangles, or the whole
 *  scene (parcels combined as metrics_combine) when parcel == (size_t)-1. */
int flat_distortion(trs_ctx *ctx, const tin_mesh *tin, const flat_result *r, size_t parcel,
                    trs_distortion *out);

#endif
