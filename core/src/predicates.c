/* predicates.c - exact fallbacks of the orientation and in-circle tests.
 *
 * Floating-point expansion arithmetic after J. R. Shewchuk, "Adaptive
 * Precision Floating-Point Arithmetic and Fast Robust Geometric
 * Predicates" (1997): a number is held as a sum of non-overlapping doubles
 * ordered by increasing magnitude; Two-Sum / Two-Product give the exact
 * rounding error of one operation, and the expansion sum / scale routines
 * below keep every intermediate exact.  The sign of an expansion is the
 * sign of its largest (last non-zero) component.  The fast filtered paths
 * are the inline functions of predicates.h.  GPL-2.0-or-later. */
#include "predicates.h"

#include <stddef.h>

/** 2^ceil(53/2) + 1: splits a double into two 26-bit halves (Dekker). */
#define PRED_SPLITTER 134217729.0

/* The compiler must not keep intermediates in wider registers: volatile-free
 * code is correct under SSE2 double arithmetic (x86-64), which the build
 * uses. */

static inline void two_sum(double a, double b, double *x, double *y)
{
    double s = a + b;
    double bv = s - a;
    double av = s - bv;
    *x = s;
    *y = (a - av) + (b - bv);
}

static inline void split(double a, double *hi, double *lo)
{
    double c = PRED_SPLITTER * a;
    double abig = c - a;
    *hi = c - abig;
    *lo = a - *hi;
}

static inline void two_product(double a, double b, double *x, double *y)
{
    double p = a * b, ahi, alo, bhi, blo, err;
    split(a, &ahi, &alo);
    split(b, &bhi, &blo);
    err = p - ahi * bhi;
    err -= alo * bhi;
    err -= ahi * blo;
    *x = p;
    *y = alo * blo - err;
}

/** h = e + f (both non-overlapping, increasing magnitude); zero components
 *  removed.  h has room for elen + flen.  Returns the length of h.
 *  (Shewchuk's Fast-Expansion-Sum with zero elimination.) */
static int expansion_sum(int elen, const double *e, int flen, const double *f, double *h)
{
    double q, qnew, hh, enow, fnow;
    int ei = 0, fi = 0, hi = 0;
    if (elen == 0) {
        for (int i = 0; i < flen; i++)
            h[i] = f[i];
        return flen;
    }
    if (flen == 0) {
        for (int i = 0; i < elen; i++)
            h[i] = e[i];
        return elen;
    }
    enow = e[0];
    fnow = f[0];
    if ((fnow > enow) == (fnow > -enow)) {
        q = enow;
        ei++;
    } else {
        q = fnow;
        fi++;
    }
    if (ei < elen && fi < flen) {
        enow = e[ei];
        fnow = f[fi];
        if ((fnow > enow) == (fnow > -enow)) {
            /* Fast-Two-Sum(enow, q): |enow| >= |q| is guaranteed here */
            qnew = enow + q;
            hh = q - (qnew - enow);
            ei++;
        } else {
            qnew = fnow + q;
            hh = q - (qnew - fnow);
            fi++;
        }
        q = qnew;
        if (hh != 0.0)
            h[hi++] = hh;
        while (ei < elen && fi < flen) {
            enow = e[ei];
            fnow = f[fi];
            if ((fnow > enow) == (fnow > -enow)) {
                two_sum(q, enow, &qnew, &hh);
                ei++;
            } else {
                two_sum(q, fnow, &qnew, &hh);
                fi++;
            }
            q = qnew;
            if (hh != 0.0)
                h[hi++] = hh;
        }
    }
    while (ei < elen) {
        two_sum(q, e[ei++], &qnew, &hh);
        q = qnew;
        if (hh != 0.0)
            h[hi++] = hh;
    }
    while (fi < flen) {
        two_sum(q, f[fi++], &qnew, &hh);
        q = qnew;
        if (hh != 0.0)
            h[hi++] = hh;
    }
    if (q != 0.0 || hi == 0)
        h[hi++] = q;
    return hi;
}

/** h = b * e, zero components removed; h has room for 2 * elen.
 *  (Shewchuk's Scale-Expansion with zero elimination.) */
static int scale_expansion(int elen, const double *e, double b, double *h)
{
    double q, sum, hh, p1, p0, bhi, blo, ahi, alo, err;
    int hi = 0;
    split(b, &bhi, &blo);
    /* two_product with b pre-split */
#define TP_(a, x, y)                                                                    \
    do {                                                                                \
        x = (a) * b;                                                                    \
        split((a), &ahi, &alo);                                                         \
        err = x - ahi * bhi;                                                            \
        err -= alo * bhi;                                                               \
        err -= ahi * blo;                                                               \
        y = alo * blo - err;                                                            \
    } while (0)
    TP_(e[0], q, hh);
    if (hh != 0.0)
        h[hi++] = hh;
    for (int i = 1; i < elen; i++) {
        TP_(e[i], p1, p0);
        two_sum(q, p0, &sum, &hh);
        if (hh != 0.0)
            h[hi++] = hh;
        /* Fast-Two-Sum(p1, sum): |p1| >= |sum| */
        q = p1 + sum;
        hh = sum - (q - p1);
        if (hh != 0.0)
            h[hi++] = hh;
    }
#undef TP_
    if (q != 0.0 || hi == 0)
        h[hi++] = q;
    return hi;
}

/** h = e * f; tmp has room for 2*elen*flen... uses two scratch buffers of
 *  that size.  Returns the length of h (which is one of the scratch
 *  buffers or @p h). */
static int expansion_mul(int elen, const double *e, int flen, const double *f, double *h,
                         double *s1, double *s2)
{
    int hlen = 0;
    double *acc = h, *other = s2;
    for (int i = 0; i < flen; i++) {
        int tlen = scale_expansion(elen, e, f[i], s1);
        int nlen = expansion_sum(hlen, acc, tlen, s1, other);
        double *t = acc;
        acc = other;
        other = t;
        hlen = nlen;
    }
    if (acc != h)
        for (int i = 0; i < hlen; i++)
            h[i] = acc[i];
    if (hlen == 0) {
        h[0] = 0.0;
        hlen = 1;
    }
    return hlen;
}

static double expansion_sign_value(int n, const double *e)
{
    for (int i = n - 1; i >= 0; i--)
        if (e[i] != 0.0)
            return e[i];
    return 0.0;
}

double pred_orient2d_exact(const double *a, const double *b, const double *c)
{
    /* det = ax*by - ay*bx + bx*cy - by*cx + cx*ay - cy*ax, every product exact */
    double p[6][2], s1[4], s2[4], s3[4], t1[8], t[12];
    int n1, n2, n3, n4, n;
    two_product(a[0], b[1], &p[0][1], &p[0][0]);
    two_product(-a[1], b[0], &p[1][1], &p[1][0]);
    two_product(b[0], c[1], &p[2][1], &p[2][0]);
    two_product(-b[1], c[0], &p[3][1], &p[3][0]);
    two_product(c[0], a[1], &p[4][1], &p[4][0]);
    two_product(-c[1], a[0], &p[5][1], &p[5][0]);
    /* a two_product result (x, y) is non-overlapping with |y| <= ulp(x)/2:
     * as an expansion it is {y, x} in increasing order. */
    n1 = expansion_sum(2, p[0], 2, p[1], s1);
    n2 = expansion_sum(2, p[2], 2, p[3], s2);
    n3 = expansion_sum(2, p[4], 2, p[5], s3);
    n4 = expansion_sum(n1, s1, n2, s2, t1);
    n = expansion_sum(n4, t1, n3, s3, t);
    return expansion_sign_value(n, t);
}

/** Exact a - b as an expansion of length 1 or 2 (increasing magnitude). */
static int diff2(double a, double b, double *h)
{
    double x = a - b;
    double bv = a - x;
    double av = x + bv;
    double y = (a - av) + (bv - b);
    if (y != 0.0) {
        h[0] = y;
        h[1] = x;
        return 2;
    }
    h[0] = x;
    return 1;
}

double pred_incircle_exact(const double *a, const double *b, const double *c, const double *d)
{
    /* differences exactly, then det = alift*(bdx*cdy - cdx*bdy)
     *                                + blift*(cdx*ady - adx*cdy)
     *                                + clift*(adx*bdy - bdx*ady) */
    double adx[2], ady[2], bdx[2], bdy[2], cdx[2], cdy[2];
    int nadx, nady, nbdx, nbdy, ncdx, ncdy;
    double u[8], v[8], s1[16], s2[16], cross[16], lift1[8], lift2[8], lift[16];
    double term[3][512], tmp[1024], tot[1536];
    double m1[512], m2[512];
    int nterm[3], nc, nl, n1, n2, nt, ntot;
    const double *dx[3], *dy[3];
    int ndx[3], ndy[3];

    nadx = diff2(a[0], d[0], adx);
    nady = diff2(a[1], d[1], ady);
    nbdx = diff2(b[0], d[0], bdx);
    nbdy = diff2(b[1], d[1], bdy);
    ncdx = diff2(c[0], d[0], cdx);
    ncdy = diff2(c[1], d[1], cdy);
    dx[0] = adx, dx[1] = bdx, dx[2] = cdx;
    dy[0] = ady, dy[1] = bdy, dy[2] = cdy;
    ndx[0] = nadx, ndx[1] = nbdx, ndx[2] = ncdx;
    ndy[0] = nady, ndy[1] = nbdy, ndy[2] = ncdy;

    for (int k = 0; k < 3; k++) {
        int i = (k + 1) % 3, j = (k + 2) % 3;
        /* cross_k = dx_i*dy_j - dx_j*dy_i */
        n1 = expansion_mul(ndx[i], dx[i], ndy[j], dy[j], u, m1, m2);
        n2 = expansion_mul(ndx[j], dx[j], ndy[i], dy[i], v, m1, m2);
        for (int q = 0; q < n2; q++)
            v[q] = -v[q];
        nc = expansion_sum(n1, u, n2, v, cross);
        /* lift_k = dx_k^2 + dy_k^2 */
        n1 = expansion_mul(ndx[k], dx[k], ndx[k], dx[k], lift1, m1, m2);
        n2 = expansion_mul(ndy[k], dy[k], ndy[k], dy[k], lift2, m1, m2);
        nl = expansion_sum(n1, lift1, n2, lift2, lift);
        nterm[k] = expansion_mul(nl, lift, nc, cross, term[k], m1, m2);
    }
    (void)s1;
    (void)s2;
    nt = expansion_sum(nterm[0], term[0], nterm[1], term[1], tmp);
    ntot = expansion_sum(nt, tmp, nterm[2], term[2], tot);
    return expansion_sign_value(ntot, tot);
}
