/* select.h - dominant-vegetation texture selection (select.c).
 * GPL-2.0-or-later. */
#ifndef TRS_SELECT_H
#define TRS_SELECT_H

#include "trs_internal.h"

/** For each of @p np parcels (areas row-major np x nveg, NaN = NULL) pick
 *  the field with the largest positive area; ties go to the field whose
 *  texture row (veg_row[j]) is smallest; a parcel whose areas are all zero
 *  or NULL gets unused_row and veg -1.  Writes out_row[i] (texture row)
 *  and out_veg[i] (field index or -1).  Returns the number of parcels that
 *  fell back to the unused type. */
size_t select_dominant(size_t np, size_t nveg, const double *areas, const int32_t *veg_row,
                       int32_t unused_row, int32_t *out_row, int32_t *out_veg);

/** Index of the texture row whose vegetation type equals @p name (exact
 *  match first, then ASCII case-insensitive), or -1. */
int32_t select_find_row(size_t ntex, char *const *tex_veg, const char *name);

#endif
