/* metrics.h - distortion of texture coordinates over a triangle mesh
 * (texture stretch after Sander, Snyder, Gortler & Hoppe 2001; angle and
 * area distortion from the same singular values) and SNR_rms (metrics.c).
 * Plain arrays.  GPL-2.0-or-later. */
#ifndef TRS_METRICS_H
#define TRS_METRICS_H

#include "trs_internal.h"

/** Singular values of the affine map from texture space (q: 3 corners x
 *  (u, v)) to the surface (p: 3 corners x (x, y, z)): *smax >= *smin >= 0
 *  (Sander's Gamma and gamma).  *uv_area gets the signed UV area (> 0 for
 *  counter-clockwise corners), *area3d the surface area.  When the UV
 *  triangle is degenerate (zero area) both singular values are +inf. */
void metrics_tri_sv(const double p[9], const double q[6], double *smax, double *smin,
                    double *uv_area, double *area3d);

/** Distortion of a set of triangles given with corner texture coordinates.
 *  xyz: vertex positions (3 per vertex); tri: 3 vertex indices per
 *  triangle; uv: 6 doubles per triangle (u, v of its corners); comp:
 *  surface index per triangle (NULL: one surface).  Each surface's UV area
 *  is scaled to its surface area first (the singular values are divided by
 *  sqrt(surface area / |UV area|)); a surface is mirrored when its summed
 *  signed UV area, taken relative to each triangle's winding seen from
 *  above (+z), is negative: all its triangles count as mirrored; a
 *  triangle is flipped when its orientation disagrees with its surface's.
 *  Triangles of zero surface area carry no weight.  Figures as in
 *  trs_distortion (area weights = surface areas).  tri_sv (optional, 2
 *  per triangle) receives each triangle's scaled (smax, smin).
 *  Returns TRS_OK or TRS_ERR_NOMEM (scratch for up to 64 surfaces is on
 *  the stack; more allocate). */
int metrics_distortion(trs_ctx *ctx, const double *xyz, size_t nt, const int32_t *tri,
                       const double *uv, const int32_t *comp, trs_distortion *out,
                       double *tri_sv);

/** Combine per-parcel figures into the scene's: L2 as the square root of
 *  the area-weighted mean of squared L2, angle and area distortion as
 *  area-weighted means, Linf the maximum, counts summed. */
void metrics_combine(size_t n, const trs_distortion *parts, trs_distortion *out);

/** SNR_rms = sqrt(sum ref^2 / sum (ref - test)^2) over samples with mask
 *  non-zero (mask NULL = all): +inf when equal (0/0 counts as +inf too). */
double metrics_snr_rms(size_t n, const double *ref, const double *test, const uint8_t *mask);

#endif
