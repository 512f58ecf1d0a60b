/* predicates.h - robust geometric predicates (predicates.c).
 *
 * After J. R. Shewchuk, "Adaptive Precision Floating-Point Arithmetic and
 * Fast Robust Geometric Predicates", Discrete & Computational Geometry 18
 * (1997).  Each predicate first evaluates in double with a forward error
 * bound (Shewchuk's stage A bound); only when the sign is not certain does
 * it recompute the determinant exactly with floating-point expansions.  The
 * sign of the result is always exact (for finite input, no overflow).
 * Requires IEEE-754 double with round-to-nearest and no extended precision
 * or fused multiply-add contraction (the build uses -std=c11, x86-64 SSE2).
 * GPL-2.0-or-later. */
#ifndef TRS_PREDICATES_H
#define TRS_PREDICATES_H

#include <math.h>

/** Exact fallbacks (predicates.c); the sign is exact. */
double pred_orient2d_exact(const double *a, const double *b, const double *c);
double pred_incircle_exact(const double *a, const double *b, const double *c, const double *d);

/* eps = 2^-53; bounds from Shewchuk (1997), section 4. */
#define PRED_EPS 1.1102230246251565e-16
#define PRED_CCWERRBOUND_A ((3.0 + 16.0 * PRED_EPS) * PRED_EPS)
#define PRED_ICCERRBOUND_A ((10.0 + 96.0 * PRED_EPS) * PRED_EPS)

/** > 0 if a, b, c are counter-clockwise, < 0 clockwise, 0 collinear. */
static inline double pred_orient2d(const double *a, const double *b, const double *c)
{
    double detl = (a[0] - c[0]) * (b[1] - c[1]);
    double detr = (a[1] - c[1]) * (b[0] - c[0]);
    double det = detl - detr, sum;
    if (detl > 0.0) {
        if (detr <= 0.0)
            return det;
        sum = detl + detr;
    } else if (detl < 0.0) {
        if (detr >= 0.0)
            return det;
        sum = -detl - detr;
    } else {
        return pred_orient2d_exact(a, b, c);
    }
    if (det >= PRED_CCWERRBOUND_A * sum || -det >= PRED_CCWERRBOUND_A * sum)
        return det;
    return pred_orient2d_exact(a, b, c);
}

/** > 0 if d lies inside the circle through a, b, c (counter-clockwise),
 *  < 0 outside, 0 on it. */
static inline double pred_incircle(const double *a, const double *b, const double *c,
                                   const double *d)
{
    double adx = a[0] - d[0], ady = a[1] - d[1];
    double bdx = b[0] - d[0], bdy = b[1] - d[1];
    double cdx = c[0] - d[0], cdy = c[1] - d[1];
    double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
    double alift = adx * adx + ady * ady;
    double cdxady = cdx * ady, adxcdy = adx * cdy;
    double blift = bdx * bdx + bdy * bdy;
    double adxbdy = adx * bdy, bdxady = bdx * ady;
    double clift = cdx * cdx + cdy * cdy;
    double det = alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady);
    double perm = (fabs(bdxcdy) + fabs(cdxbdy)) * alift + (fabs(cdxady) + fabs(adxcdy)) * blift +
                  (fabs(adxbdy) + fabs(bdxady)) * clift;
    double bound = PRED_ICCERRBOUND_A * perm;
    if (det > bound || -det > bound)
        return det;
    return pred_incircle_exact(a, b, c, d);
}

#endif
