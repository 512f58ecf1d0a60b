/* compare_synth.h - developable test surfaces with their exact unfolding
 * and the similarity fit (compare_synth.c); public through
 * trs_synth_make / trs_fit_similarity (api_compare.c).  Plain arrays, the
 * library's allocator.  GPL-2.0-or-later. */
#ifndef TRS_COMPARE_SYNTH_H
#define TRS_COMPARE_SYNTH_H

#include "terrascene.h"

#include <stddef.h>
#include <stdint.h>

typedef trs_synth_surface synth_mesh;

/** Names accepted by synth_make, NULL-terminated. */
extern const char *const synth_names[];

/** Make surface @p name.  TRS_OK, TRS_ERR_MISUSE (unknown), TRS_ERR_NOMEM;
 *  on failure @p out is empty. */
int synth_make(const char *name, synth_mesh *out);
void synth_mesh_free(synth_mesh *m);

/** Largest relative edge-length error of a per-vertex uv against the 3D
 *  edges (0 for an exact unfolding). */
double synth_isometry_error(const synth_mesh *m, const double *uv);

int compare_fit_similarity(size_t n, const double *src, const double *dst, const double *w,
                           double sim[4]);
void compare_apply_similarity(const double sim[4], size_t n, const double *in, double *out);

#endif
