/* test_predicates.c - orient2d / incircle against exact integer arithmetic.
 *
 * Integer coordinates (scaled by powers of two, shifted to UTM-like
 * magnitudes, so every double is exact) make the determinants exactly
 * computable with __int128; the predicates must return the same sign, in
 * particular on the degenerate (zero) cases the floating-point filter
 * cannot decide.  GPL-2.0-or-later. */
#include "tcheck.h"
#include "predicates.h"

#include <stdint.h>

__extension__ typedef __int128 i128;

static uint64_t rs = 0x1234567887654321ull;
static uint64_t rnd(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return rs;
}

static int sgn128(i128 v) { return (v > 0) - (v < 0); }
static int sgnd(double v) { return (v > 0) - (v < 0); }

static int orient_int(const int64_t *a, const int64_t *b, const int64_t *c)
{
    i128 d = (i128)(a[0] - c[0]) * (b[1] - c[1]) - (i128)(a[1] - c[1]) * (b[0] - c[0]);
    return sgn128(d);
}

/* incircle with |coordinate differences| < 2^24 so every product fits */
static int incircle_int(const int64_t *a, const int64_t *b, const int64_t *c, const int64_t *d)
{
    i128 adx = a[0] - d[0], ady = a[1] - d[1], bdx = b[0] - d[0], bdy = b[1] - d[1];
    i128 cdx = c[0] - d[0], cdy = c[1] - d[1];
    i128 al = adx * adx + ady * ady, bl = bdx * bdx + bdy * bdy, cl = cdx * cdx + cdy * cdy;
    i128 det = al * (bdx * cdy - cdx * bdy) + bl * (cdx * ady - adx * cdy) + cl * (adx * bdy - bdx * ady);
    return sgn128(det);
}

static void to_d(const int64_t *p, double off_x, double off_y, double scale, double *q)
{
    q[0] = off_x + (double)p[0] * scale;
    q[1] = off_y + (double)p[1] * scale;
}

TEST(orient2d_random_and_collinear_match_exact)
{
    int bad = 0, zeros = 0;
    for (int it = 0; it < 200000; it++) {
        int64_t p[3][2];
        double q[3][2];
        /* small range -> many collinear triples; at UTM offset with 2^-20 m steps */
        int64_t R = (it & 1) ? 8 : (1 << 22);
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 2; j++)
                p[k][j] = (int64_t)(rnd() % (uint64_t)(2 * R + 1)) - R;
        if (it % 3 == 0) { /* force exact collinearity */
            int64_t t = (int64_t)(rnd() % 7) - 3;
            p[2][0] = p[0][0] + t * (p[1][0] - p[0][0]);
            p[2][1] = p[0][1] + t * (p[1][1] - p[0][1]);
        }
        for (int k = 0; k < 3; k++)
            to_d(p[k], 4.0e5, 3.6e6, 1.0 / 1048576.0, q[k]);
        {
            int e = orient_int(p[0], p[1], p[2]);
            int g = sgnd(pred_orient2d(q[0], q[1], q[2]));
            zeros += e == 0;
            bad += e != g;
        }
    }
    CHECK_MSG(bad == 0, "%d orient2d signs differ", bad);
    CHECK(zeros > 1000);
}

TEST(incircle_cocircular_and_random_match_exact)
{
    int bad = 0, zeros = 0;
    /* points on circles through lattice points: x^2 + y^2 = 25, 65, 325 ... */
    static const int64_t circ[][2] = {{5, 0}, {4, 3}, {3, 4}, {0, 5}, {-3, 4}, {-4, 3}, {-5, 0},
                                      {-4, -3}, {-3, -4}, {0, -5}, {3, -4}, {4, -3}};
    for (int it = 0; it < 200000; it++) {
        int64_t p[4][2];
        double q[4][2];
        if (it % 2 == 0) {
            int64_t s = (int64_t)(rnd() % 1000) + 1, cx = (int64_t)(rnd() % 100000), cy = (int64_t)(rnd() % 100000);
            for (int k = 0; k < 4; k++) {
                const int64_t *c = circ[rnd() % 12];
                p[k][0] = cx + s * c[0];
                p[k][1] = cy + s * c[1];
            }
            if (it % 4 == 0) /* nudge one point by one unit: tiny non-zero determinants */
                p[3][rnd() & 1] += (rnd() & 1) ? 1 : -1;
        } else {
            for (int k = 0; k < 4; k++)
                for (int j = 0; j < 2; j++)
                    p[k][j] = (int64_t)(rnd() % (1u << 20));
        }
        /* make a, b, c counter-clockwise when possible */
        if (orient_int(p[0], p[1], p[2]) < 0) {
            int64_t t0 = p[1][0], t1 = p[1][1];
            p[1][0] = p[2][0], p[1][1] = p[2][1];
            p[2][0] = t0, p[2][1] = t1;
        }
        for (int k = 0; k < 4; k++)
            to_d(p[k], 4.0e5, 3.6e6, 1.0 / 4096.0, q[k]);
        {
            int e = incircle_int(p[0], p[1], p[2], p[3]);
            int g = sgnd(pred_incircle(q[0], q[1], q[2], q[3]));
            zeros += e == 0;
            bad += e != g;
        }
    }
    CHECK_MSG(bad == 0, "%d incircle signs differ", bad);
    CHECK(zeros > 1000);
}

TEST(predicates_near_degenerate_tiny_perturbation)
{
    /* a, b on a line at UTM scale; c one ulp off it */
    double a[2] = {400000.125, 3600000.5}, b[2] = {400010.125, 3600010.5}, c[2] = {400005.125, 3600005.5};
    CHECK(pred_orient2d(a, b, c) == 0);
    c[1] = nextafter(c[1], 1e300);
    CHECK(pred_orient2d(a, b, c) > 0);
    c[1] = nextafter(nextafter(c[1], 0), 0);
    CHECK(pred_orient2d(a, b, c) < 0);
    CHECK(pred_orient2d_exact(a, b, a) == 0);
}

int main(void)
{
    RUN(orient2d_random_and_collinear_match_exact);
    RUN(incircle_cocircular_and_random_match_exact);
    RUN(predicates_near_degenerate_tiny_perturbation);
    return tcheck_summary("predicates");
}
