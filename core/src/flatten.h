/* flatten.h - per-parcel texture coordinates: surface flattening and
 * top-down projection (flatten.c).  GPL-2.0-or-later. */
#ifndef TRS_FLATTEN_H
#define TRS_FLATTEN_H

#include "trs_internal.h"
#include "tin.h"

/** Texture coordinates of one mapping over a TIN. */
typedef struct flat_result {
    size_t nt;
    double *uv;              /* 6 per triangle (corner u,v), v up */
    int32_t *tri_component;  /* surface index within the parcel */
    trs_flatten_opts opts;   /* as computed (azimuth pointer cleared) */
} flat_result;

void flat_result_destroy(flat_result *r);

#endif
