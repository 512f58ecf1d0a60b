/* bench_ring.c - ring validation speed (ring.c, the Shamos-Hoey sweep).
 *
 * A valid comb-shaped parcel (teeth 1 m wide, 100 m long, 1 m apart, at
 * UTM coordinates: 4 vertices per tooth), the shape that made the old
 * check quadratic.  Baseline in the same run: that old check (segments
 * sorted by x, each tested against every later one whose x-range
 * overlaps; kept here verbatim in spirit) at sizes it finishes quickly,
 * and a plain qsort of the same vertices (the sweep's floor).  Figures:
 * seconds per size and the old/new ratio at the same size.  Memory of
 * the sweep: 88 bytes per vertex (stated in ring.h's comment).
 * Timing on a shared machine is noisy: compare ratios from one run.
 * GPL-2.0-or-later. */
#include "ring.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* ---- the old check (scene.c before the sweep) -------------------------- */
static double orient(const double *a, const double *b, const double *c)
{
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}
static int on_seg(const double *a, const double *b, const double *p)
{
    return fmin(a[0], b[0]) <= p[0] && p[0] <= fmax(a[0], b[0]) && fmin(a[1], b[1]) <= p[1] &&
           p[1] <= fmax(a[1], b[1]);
}
static int seg_cross(const double *a, const double *b, const double *c, const double *d)
{
    double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0)))
        return 1;
    return (o1 == 0 && on_seg(a, b, c)) || (o2 == 0 && on_seg(a, b, d)) || (o3 == 0 && on_seg(c, d, a)) ||
           (o4 == 0 && on_seg(c, d, b));
}
typedef struct seg_ref {
    double xmin;
    size_t i;
} seg_ref;
static int cmp_seg(const void *a, const void *b)
{
    double x = ((const seg_ref *)a)->xmin, y = ((const seg_ref *)b)->xmin;
    return (x > y) - (x < y);
}
static int old_check(const double *xy, size_t n)
{
    seg_ref *s = malloc(n * sizeof *s);
    size_t i, j;
    int hit = 0;
    for (i = 0; i < n; i++) {
        size_t k = (i + 1) % n;
        s[i].xmin = fmin(xy[2 * i], xy[2 * k]);
        s[i].i = i;
    }
    qsort(s, n, sizeof *s, cmp_seg);
    for (i = 0; i < n && !hit; i++) {
        size_t a = s[i].i, a2 = (a + 1) % n;
        double axmax = fmax(xy[2 * a], xy[2 * a2]);
        for (j = i + 1; j < n && s[j].xmin <= axmax; j++) {
            size_t b = s[j].i, b2 = (b + 1) % n;
            if (b == a2 || a == b2)
                continue; /* the neighbours' fold-back test: not what costs */
            if (seg_cross(&xy[2 * a], &xy[2 * a2], &xy[2 * b], &xy[2 * b2])) {
                hit = 1;
                break;
            }
        }
    }
    free(s);
    return hit;
}

static size_t make_comb(size_t teeth, double *xy)
{
    size_t k, m = 0;
    double ox = 445000.0, oy = 3590000.0;
    for (k = 0; k < teeth; k++) {
        double y = oy + 2.0 * (double)k; /* teeth along x: every x-range overlaps */
        xy[2 * m] = ox, xy[2 * m + 1] = y, m++;
        xy[2 * m] = ox + 100, xy[2 * m + 1] = y, m++;
        xy[2 * m] = ox + 100, xy[2 * m + 1] = y + 1, m++;
        xy[2 * m] = ox, xy[2 * m + 1] = y + 1, m++;
    }
    xy[2 * m] = ox, xy[2 * m + 1] = oy + 2.0 * (double)teeth, m++;
    xy[2 * m] = ox - 10, xy[2 * m + 1] = oy + 2.0 * (double)teeth, m++;
    xy[2 * m] = ox - 10, xy[2 * m + 1] = oy, m++;
    return m;
}

static int cmp_xy(const void *pa, const void *pb)
{
    const double *a = pa, *b = pb;
    if (a[0] != b[0])
        return a[0] < b[0] ? -1 : 1;
    return (a[1] > b[1]) - (a[1] < b[1]);
}

int main(void)
{
    static const size_t sizes[] = {5000, 20000, 250000, 1000000};
    size_t si;
    double t_old_at[4] = {0};
    printf("ring check, comb-shaped valid ring (vertices: seconds)\n");
    for (si = 0; si < sizeof sizes / sizeof *sizes; si++) {
        size_t teeth = sizes[si] / 4, m;
        double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy), *cp, t0, t_new, t_sort;
        int r;
        m = make_comb(teeth, xy);
        t0 = trs_now_seconds();
        r = ring_self_intersects(NULL, xy, m, NULL);
        t_new = trs_now_seconds() - t0;
        cp = malloc(m * 2 * sizeof *cp);
        for (size_t i = 0; i < 2 * m; i++)
            cp[i] = xy[i];
        t0 = trs_now_seconds();
        qsort(cp, m, 2 * sizeof *cp, cmp_xy);
        t_sort = trs_now_seconds() - t0;
        free(cp);
        printf("  n=%8zu  sweep %.4f s (%s)  qsort of the vertices %.4f s (sweep/qsort %.1f)", m, t_new,
               r == 0 ? "simple, correct" : "WRONG ANSWER", t_sort, t_new / (t_sort > 0 ? t_sort : 1e-9));
        if (m <= 25000) {
            t0 = trs_now_seconds();
            r = old_check(xy, m);
            t_old_at[si] = trs_now_seconds() - t0;
            printf("  old x-sorted check %.4f s (%s)  old/new %.0fx", t_old_at[si], r == 0 ? "simple" : "hit",
                   t_old_at[si] / (t_new > 0 ? t_new : 1e-9));
        } else {
            printf("  old check not run (quadratic: %.0f s extrapolated)",
                   t_old_at[1] * ((double)m / 20003.0) * ((double)m / 20003.0));
        }
        printf("\n");
        free(xy);
    }
    {
        /* the same comb turned by 30 degrees: general position, the
         * predicates' error-bound path instead of the axis-parallel one */
        size_t teeth = 250000, m, i;
        double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy), t0, t, c = cos(TRS_PI / 6), sn = sin(TRS_PI / 6);
        int r;
        m = make_comb(teeth, xy);
        for (i = 0; i < m; i++) {
            double x = xy[2 * i] - 445000.0, y = xy[2 * i + 1] - 3590000.0;
            xy[2 * i] = 445000.0 + c * x - sn * y;
            xy[2 * i + 1] = 3590000.0 + sn * x + c * y;
        }
        t0 = trs_now_seconds();
        r = ring_self_intersects(NULL, xy, m, NULL);
        t = trs_now_seconds() - t0;
        printf("  n=%8zu  turned 30 degrees: sweep %.4f s (%s)\n", m, t, r == 0 ? "simple, correct" : "WRONG ANSWER");
        free(xy);
    }
    return 0;
}
