/* test_ring.c - ring validation (ring.c): the O(n log n) sweep against an
 * independent brute-force check on many random rings, degenerate cases,
 * comb-shaped rings of 200k vertices, cancellation, area at UTM scale,
 * and the scene's messages for such rings. */
#include "ring.h"
#include "predicates.h"
#include "scene.h"
#include "support_wkb.h"
#include "tcheck.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- the oracle: every pair of segments, O(n^2) ---------------------------
 * The check scene.c used before the sweep (pairs of segments, closed
 * intersection; neighbours only when they fold back onto each other), run
 * over all pairs and with the exact orientation so that it is the same
 * question at UTM coordinates.  A vertex used twice makes two
 * non-neighbouring segments touch, so it needs no rule of its own. */
static int o_sgn(double v)
{
    return (v > 0) - (v < 0);
}

static int o_on_seg(const double *a, const double *b, const double *p)
{
    return fmin(a[0], b[0]) <= p[0] && p[0] <= fmax(a[0], b[0]) && fmin(a[1], b[1]) <= p[1] &&
           p[1] <= fmax(a[1], b[1]);
}

static int o_cross(const double *a, const double *b, const double *c, const double *d)
{
    int o1 = o_sgn(pred_orient2d(a, b, c)), o2 = o_sgn(pred_orient2d(a, b, d));
    int o3 = o_sgn(pred_orient2d(c, d, a)), o4 = o_sgn(pred_orient2d(c, d, b));
    if (o1 * o2 < 0 && o3 * o4 < 0)
        return 1;
    return (o1 == 0 && o_on_seg(a, b, c)) || (o2 == 0 && o_on_seg(a, b, d)) ||
           (o3 == 0 && o_on_seg(c, d, a)) || (o4 == 0 && o_on_seg(c, d, b));
}

/* segments p-q and q-r fold back: r on p-q (not q), or p on q-r (not q) */
static int o_fold(const double *p, const double *q, const double *r)
{
    if (pred_orient2d(p, q, r) != 0)
        return 0;
    return (o_on_seg(p, q, r) && !(r[0] == q[0] && r[1] == q[1])) ||
           (o_on_seg(q, r, p) && !(p[0] == q[0] && p[1] == q[1]));
}

static int oracle(const double *xy, size_t n)
{
    size_t i, j;
    if (n < 3)
        return 1;
    for (i = 0; i < n; i++) {
        size_t i2 = (i + 1) % n;
        for (j = i + 1; j < n; j++) {
            size_t j2 = (j + 1) % n;
            if (j == i2) {
                if (o_fold(&xy[2 * i], &xy[2 * i2], &xy[2 * j2]))
                    return 1;
            } else if (j2 == i) {
                if (o_fold(&xy[2 * j], &xy[2 * i], &xy[2 * i2]))
                    return 1;
            } else if (o_cross(&xy[2 * i], &xy[2 * i2], &xy[2 * j], &xy[2 * j2])) {
                return 1;
            }
        }
    }
    return 0;
}

/* ---- random rings ------------------------------------------------------------ */
static uint64_t rs = 0x2545F4914F6CDD1Dull;
static double urand(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (double)(rs >> 11) * (1.0 / 9007199254740992.0);
}
static int irand(int k)
{
    return (int)(urand() * k);
}

/* drops consecutive duplicates (also last == first), as scene.c does */
static size_t dedup(double *xy, size_t n)
{
    size_t m = 0, i;
    for (i = 0; i < n; i++) {
        if (m > 0 && xy[2 * (m - 1)] == xy[2 * i] && xy[2 * (m - 1) + 1] == xy[2 * i + 1])
            continue;
        xy[2 * m] = xy[2 * i];
        xy[2 * m + 1] = xy[2 * i + 1];
        m++;
    }
    while (m > 1 && xy[0] == xy[2 * (m - 1)] && xy[1] == xy[2 * (m - 1) + 1])
        m--;
    return m;
}

/* kind 0: n points of a small integer grid in random order (degenerate:
 * collinear, touching, overlapping); kind 1: star-shaped rings (mostly
 * simple) snapped to a coarse grid (touching, collinear); kind 2: a star
 * at UTM coordinates with one vertex moved onto another vertex or onto a
 * segment's midpoint; kind 3: a fine star at UTM scale, unsnapped. */
static size_t make_ring(int kind, size_t n, double *xy)
{
    size_t i;
    double ox = 445950.0, oy = 3594000.0;
    if (kind == 0) {
        int g = 2 + irand(6);
        for (i = 0; i < n; i++) {
            xy[2 * i] = irand(g);
            xy[2 * i + 1] = irand(g);
        }
        return dedup(xy, n);
    }
    {
        double *ang = malloc(n * sizeof *ang), q = kind == 1 ? 1.0 : (kind == 2 ? 0.5 : 0);
        for (i = 0; i < n; i++)
            ang[i] = urand() * 2 * TRS_PI;
        for (i = 1; i < n; i++) { /* insertion sort: n is small */
            double a = ang[i];
            size_t j = i;
            while (j > 0 && ang[j - 1] > a) {
                ang[j] = ang[j - 1];
                j--;
            }
            ang[j] = a;
        }
        for (i = 0; i < n; i++) {
            double r = 2 + 8 * urand();
            double x = r * cos(ang[i]), y = r * sin(ang[i]);
            if (q > 0) {
                x = floor(x / q + 0.5) * q;
                y = floor(y / q + 0.5) * q;
            }
            xy[2 * i] = (kind >= 2 ? ox : 0) + x;
            xy[2 * i + 1] = (kind >= 2 ? oy : 0) + y;
        }
        free(ang);
    }
    if (kind == 2 && n > 4) {
        size_t a = (size_t)irand((int)n), b = (size_t)irand((int)n), b2 = (b + 1) % n;
        if (irand(2)) {
            xy[2 * a] = xy[2 * b];
            xy[2 * a + 1] = xy[2 * b + 1];
        } else { /* midpoints of a 0.5 grid are exact doubles */
            xy[2 * a] = 0.5 * (xy[2 * b] + xy[2 * b2]);
            xy[2 * a + 1] = 0.5 * (xy[2 * b + 1] + xy[2 * b2 + 1]);
        }
    }
    return dedup(xy, n);
}

TEST(ring_sweep_agrees_with_brute_force_on_random_rings)
{
    double xy[2 * 64];
    int trial, kind, bad = 0;
    long simple = 0, nonsimple = 0;
    for (kind = 0; kind < 4; kind++)
        for (trial = 0; trial < 6000; trial++) {
            size_t n = (size_t)(3 + irand(kind == 0 ? 8 : 40)), m = make_ring(kind, n, xy);
            int want, got;
            if (m < 3)
                continue;
            want = oracle(xy, m);
            got = ring_self_intersects(NULL, xy, m, NULL);
            if (want)
                nonsimple++;
            else
                simple++;
            if (got != want && bad++ < 5) {
                size_t i;
                fprintf(stderr, "kind %d ring of %zu: sweep %d, brute force %d:", kind, m, got, want);
                for (i = 0; i < m; i++)
                    fprintf(stderr, " (%.17g %.17g)", xy[2 * i], xy[2 * i + 1]);
                fputc('\n', stderr);
            }
        }
    CHECK_EQ_INT(bad, 0);
    /* both answers are well exercised */
    CHECK_MSG(simple > 3000 && nonsimple > 3000, "simple %ld, not simple %ld", simple, nonsimple);
}

TEST(ring_degenerate_cases)
{
    /* a square: simple; every vertex order of it that crosses: not */
    const double sq[] = {0, 0, 1, 0, 1, 1, 0, 1};
    const double bow[] = {0, 0, 1, 1, 1, 0, 0, 1};
    /* vertex on the interior of a non-neighbouring segment */
    const double touch[] = {0, 0, 4, 0, 4, 4, 2, 0.0, 0, 4};
    /* fold-back: 0,0 -> 2,0 -> 1,0 (vertical version too) */
    const double fold[] = {0, 0, 2, 0, 1, 0, 1, 5};
    const double foldv[] = {0, 0, 0, 2, 0, 1, 5, 1};
    /* a vertex used twice (figure eight touching at one point) */
    const double eight[] = {0, 0, 2, 0, 2, 2, 4, 2, 4, 4, 2, 4, 2, 2, 0, 2};
    /* collinear consecutive vertices going on straight: fine */
    const double straight[] = {0, 0, 1, 0, 2, 0, 2, 2, 0, 2};
    /* a collinear triangle */
    const double flat[] = {0, 0, 1, 0, 2, 0};
    /* vertical segments at the same x that overlap, non-neighbouring */
    const double vov[] = {0, 0, 0, 3, -1, 3, -1, 4, 1, 4, 1, 2, 0, 2, 0, 1, 2, 1, 2, 0};
    CHECK_EQ_INT(ring_self_intersects(NULL, sq, 4, NULL), 0);
    CHECK_EQ_INT(ring_self_intersects(NULL, bow, 4, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, touch, 5, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, fold, 4, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, foldv, 4, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, eight, 8, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, straight, 5, NULL), 0);
    CHECK_EQ_INT(ring_self_intersects(NULL, flat, 3, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, vov, 10, NULL), 1);
    CHECK_EQ_INT(ring_self_intersects(NULL, sq, 2, NULL), 1);
    CHECK_EQ_INT(oracle(vov, 10), 1);
    CHECK_EQ_INT(oracle(eight, 8), 1);
}

/* A comb: teeth of width 1 and height 100 with gaps of 1 along y = 0, at
 * UTM coordinates; 4 vertices per tooth.  Simple by construction. */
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
    /* the back of the comb */
    xy[2 * m] = ox, xy[2 * m + 1] = oy + 2.0 * (double)teeth, m++;
    xy[2 * m] = ox - 10, xy[2 * m + 1] = oy + 2.0 * (double)teeth, m++;
    xy[2 * m] = ox - 10, xy[2 * m + 1] = oy, m++;
    return m;
}

TEST(ring_comb_of_200k_vertices_is_checked_exactly)
{
    size_t teeth = 50000, m;
    double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy);
    m = make_comb(teeth, xy);
    CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 0);
    /* one tooth's far corner onto the next tooth's corner: touches */
    {
        size_t v = 4 * 777 + 2;
        double y0 = xy[2 * v + 1];
        xy[2 * v + 1] += 1.0;
        CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 1);
        xy[2 * v + 1] = y0;
        /* a corner 1e-9 m (2 ulp) past the next tooth's edge: crosses it */
        v = 4 * 31000 + 2;
        y0 = xy[2 * v + 1];
        xy[2 * v] -= 50.0;
        xy[2 * v + 1] += 1.0 + 1e-9;
        CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 1);
        /* and exactly on it (a touch), then just short of it (simple) */
        xy[2 * v + 1] = y0 + 1.0;
        CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 1);
        xy[2 * v + 1] = y0 + 1.0 - 1e-9;
        CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 0);
        xy[2 * v] += 50.0;
        xy[2 * v + 1] = y0;
    }
    CHECK_EQ_INT(ring_self_intersects(NULL, xy, m, NULL), 0);
    free(xy);
}

static int cancel_at_half(double f, const char *stage, void *user)
{
    (void)stage;
    (*(int *)user)++;
    return f < 0.5;
}

TEST(ring_check_reports_progress_and_cancels)
{
    size_t teeth = 100000, m;
    double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy);
    trs_ctx *ctx;
    trs_progress p;
    int calls = 0;
    trs_ctx_create(&ctx);
    m = make_comb(teeth, xy);
    trs_progress_init(&p, cancel_at_half, &calls);
    CHECK_EQ_INT(ring_self_intersects(ctx, xy, m, &p), -2);
    CHECK(calls >= 2);
    CHECK(strstr(trs_ctx_errmsg(ctx), "cancel") != NULL);
    trs_ctx_destroy(ctx);
    free(xy);
}

TEST(ring_allocation_failure_is_reported)
{
    const double sq[] = {0, 0, 1, 0, 1, 1, 0, 1};
    long k;
    for (k = 0; k < 2; k++) { /* the sweep makes two allocations */
        int r;
        trs_debug_fail_alloc_after(k);
        r = ring_self_intersects(NULL, sq, 4, NULL);
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(r, -1);
    }
}

TEST(ring_area_of_small_square_at_utm_scale)
{
    /* a 1e-6 m square at UTM coordinates: 2 * area = 2e-12 m^2 */
    double e = 445950.123, nn = 3594000.456, d = 1e-6;
    double sq[8];
    sq[0] = e, sq[1] = nn, sq[2] = e + d, sq[3] = nn, sq[4] = e + d, sq[5] = nn + d, sq[6] = e, sq[7] = nn + d;
    /* the side lengths as rounded at these coordinates, the analytic area */
    CHECK_NEAR(ring_area2(sq, 4), 2 * (sq[2] - sq[0]) * (sq[5] - sq[3]), 1e-20);
    CHECK(ring_area2(sq, 4) > 0);
    {
        const double tri[] = {3, 1, 10, 2, 4, 8}; /* shoelace by hand: -4 + 72 - 20 = 48 */
        CHECK_NEAR(ring_area2(tri, 3), 48.0, 1e-12);
    }
}

/* ---- through the scene: messages ---------------------------------------------- */
static int add_one(trs_ctx *ctx, trs_scene *s, int64_t fid, int npts, const double *xy)
{
    wkbbuf a = {0};
    const double *r1[] = {xy};
    int n1[] = {npts};
    const unsigned char *w[1];
    size_t sz[1];
    static const char *const veg[] = {"corn"};
    static const double areas[] = {1};
    int rc;
    wkb_polygon(&a, 1, n1, r1);
    w[0] = a.p;
    sz[0] = a.n;
    rc = trs_scene_add_parcels_wkb(ctx, s, "EPSG:32638", 1, w, sz, &fid, 1, veg, areas, sizeof(double));
    wkb_free(&a);
    return rc;
}

TEST(scene_accepts_tiny_square_at_utm_coordinates)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    double e = 445950.0, nn = 3594000.0, d = 1e-6;
    const double sq[] = {e, nn, e + d, nn, e + d, nn + d, e, nn + d};
    trs_ctx_create(&ctx);
    trs_scene_create(ctx, NULL, &s);
    CHECK_MSG(add_one(ctx, s, 7, 4, sq) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
}

TEST(scene_comb_parcel_of_200k_vertices_is_accepted)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    size_t teeth = 50000, m;
    double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy);
    m = make_comb(teeth, xy);
    trs_ctx_create(&ctx);
    trs_scene_create(ctx, NULL, &s);
    CHECK_MSG(add_one(ctx, s, 5, (int)m, xy) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    trs_scene_destroy(s);
    s = NULL;
    xy[2 * (4 * 777 + 2) + 1] += 1.0;
    trs_scene_create(ctx, NULL, &s);
    CHECK(add_one(ctx, s, 5, (int)m, xy) == TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "fid 5") && strstr(trs_ctx_errmsg(ctx), "self-intersects"));
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    free(xy);
}

static int cancel_second(double f, const char *stage, void *user)
{
    int *calls = user;
    (void)f;
    if (strstr(stage, "ring check"))
        return ++*calls < 2;
    return 1;
}

TEST(scene_parcel_ring_check_can_be_cancelled_and_the_scene_stays_usable)
{
    trs_ctx *ctx;
    trs_scene *s = NULL;
    size_t teeth = 100000, m;
    double *xy = malloc((4 * teeth + 3) * 2 * sizeof *xy);
    wkbbuf a = {0};
    const double *r1[1];
    int n1[1], calls = 0;
    const unsigned char *w[1];
    size_t sz[1];
    int64_t fid = 9;
    static const char *const veg[] = {"corn"};
    static const double areas[] = {1};
    m = make_comb(teeth, xy);
    r1[0] = xy;
    n1[0] = (int)m;
    wkb_polygon(&a, 1, n1, r1);
    w[0] = a.p;
    sz[0] = a.n;
    trs_ctx_create(&ctx);
    trs_scene_create(ctx, NULL, &s);
    CHECK_EQ_INT(trs_scene_add_parcels_wkb_progress(ctx, s, "EPSG:32638", 1, w, sz, &fid, 1, veg, areas,
                                                    sizeof(double), cancel_second, &calls),
                 TRS_ERR_CANCELLED);
    CHECK_EQ_INT(calls, 2);
    CHECK(strstr(trs_ctx_errmsg(ctx), "cancelled") != NULL);
    CHECK_EQ_INT(s->nparcels, 0);
    /* the same scene takes the parcels afterwards */
    CHECK_MSG(trs_scene_add_parcels_wkb_progress(ctx, s, "EPSG:32638", 1, w, sz, &fid, 1, veg, areas,
                                                 sizeof(double), NULL, NULL) == TRS_OK,
              "%s", trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(s->nparcels, 1);
    CHECK_EQ_INT(s->nrings, 1);
    wkb_free(&a);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    free(xy);
}

int main(void)
{
    RUN(ring_sweep_agrees_with_brute_force_on_random_rings);
    RUN(ring_degenerate_cases);
    RUN(ring_comb_of_200k_vertices_is_checked_exactly);
    RUN(ring_check_reports_progress_and_cancels);
    RUN(ring_allocation_failure_is_reported);
    RUN(ring_area_of_small_square_at_utm_scale);
    RUN(scene_accepts_tiny_square_at_utm_coordinates);
    RUN(scene_comb_parcel_of_200k_vertices_is_accepted);
    RUN(scene_parcel_ring_check_can_be_cancelled_and_the_scene_stays_usable);
    return tcheck_summary("ring");
}
