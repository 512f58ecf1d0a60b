/* strips.h - mixed-crop strips (strips.c): a parcel with several
 * vegetation types is divided into bands along its crop-row bearing whose
 * plan areas are proportional to the vegetation areas.  Plain arrays only.
 * GPL-2.0-or-later. */
#ifndef TRS_STRIPS_H
#define TRS_STRIPS_H

#include "tin.h"

/** The strips of every parcel.  For parcel p, strips [off[p], off[p+1])
 *  (none when the parcel has fewer than two vegetation types with a
 *  positive area); strip k covers the part of the parcel with
 *  lo[k] <= n . x < hi[k] (n = nrm[2p..2p+1], the unit normal of the
 *  bearing; x relative to the origin). */
typedef struct strip_plan {
    size_t nparcels;
    size_t *off;        /* nparcels + 1 */
    double *nrm;        /* 2 per parcel (0, 0 for unmixed parcels) */
    double *bearing;    /* per parcel: the bearing, degrees clockwise from grid north in [0, 180) (NaN: unmixed) */
    double *hi;         /* per strip: upper bound of n . x (last strip of a parcel: +inf) */
    int32_t *veg;       /* per strip: vegetation field index */
    double *share;      /* per strip: its vegetation's share of the parcel's areas */
    size_t nstrips;
    tin_cut *cuts;      /* the dividing chords, for tin_input */
    size_t ncuts;
} strip_plan;

/** Plan the strips.  @p rings: the parcels' rings as in tin_input;
 *  @p areas: nparcels x nveg vegetation areas (NaN = NULL);
 *  @p veg_rank: per vegetation field its place in the order of strips
 *  (the texture table's row; fields with the same rank keep field order);
 *  @p min_width: a type whose strip would be narrower than this across the
 *  bearing (metres) gets none (its area goes to the others; fewer than two
 *  left: no strips).  TRS_OK, TRS_ERR_NOMEM (the message names the stage). */
int strips_plan(trs_ctx *ctx, const tin_input *rings, size_t nveg, const double *areas, const int32_t *veg_rank,
                double min_width, strip_plan *out);
void strips_free(strip_plan *p);

/** Vegetation field of every triangle of @p m: the strip that holds its
 *  centroid, -1 for triangles of unmixed parcels and outside. */
void strips_tag(const strip_plan *p, const tin_mesh *m, int32_t *tri_veg);

#endif
