/* test_fmm.c - fast-marching geodesics (core/src/fmm.c) against analytic
 * and exact polyhedral distances.  Limits: tests/data/fmm_accuracy.txt.
 *
 * References used:
 *   plane     Euclidean distance (regular and jittered grids)
 *   cylinder  unrolled distance sqrt((R dphi)^2 + dz^2) on a half cylinder
 *   cone      distance from the apex = 3D distance (rays are rulings)
 *   sphere    great-circle distance R acos(p.q)
 *   fold      steep developable terrain (faces 0..80 degrees, folds on mesh
 *             columns): exact polyhedral geodesic = planar distance in the
 *             exact unfolding (the unfolded domain is a convex rectangle)
 *   terrain   a non-developable steep grid: the exact polyhedral geodesic of
 *             the coarse mesh, approximated by fast marching on the same
 *             polyhedron subdivided 6 x 6 (converged: 3x vs 6x differ by
 *             far less than the tolerance, checked below)
 * GPL-2.0-or-later. */
#include "fmm.h"
#include "geo_meshgen.h"
#include "tcheck.h"

/* The CLI's OBJ reader is not in the library: compile it into this test. */
#include "../../core/cli/objload.c"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- accuracy limits from the data file --------------------------------- */
typedef struct limit {
    char name[64], metric[32];
    double value;
} limit;
static limit limits[128];
static int nlimits = -1;

static void load_limits(void)
{
    static const char *paths[] = {"tests/data/fmm_accuracy.txt", "../tests/data/fmm_accuracy.txt",
                                  "../../tests/data/fmm_accuracy.txt"};
    FILE *f = NULL;
    size_t i;
    char line[512];
    nlimits = 0;
    for (i = 0; i < sizeof paths / sizeof *paths && !f; i++)
        f = fopen(paths[i], "r");
    if (!f)
        return;
    while (fgets(line, sizeof line, f) && nlimits < 128) {
        limit L;
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (sscanf(line, "%63s %31s %lf", L.name, L.metric, &L.value) == 3)
            limits[nlimits++] = L;
    }
    fclose(f);
}

/* The limit for (name, metric); a missing line fails the test. */
static double lim(const char *name, const char *metric)
{
    int i;
    if (nlimits < 0)
        load_limits();
    for (i = 0; i < nlimits; i++)
        if (!strcmp(limits[i].name, name) && !strcmp(limits[i].metric, metric))
            return limits[i].value;
    fprintf(stderr, "fmm_accuracy.txt: no line '%s %s'\n", name, metric);
    tcheck_failed_ = 1;
    return -1;
}

/* ---- helpers ---------------------------------------------------------------- */
typedef double (*exact_fn)(const gm_mesh *m, size_t src, size_t v, void *user);

typedef struct errstat {
    double mean, max;
    size_t n;
} errstat;

static unsigned mesh_flags = FMM_MESH_WIDE; /* what trs_geodesic and the CLI use */

static int run_fmm(const gm_mesh *g, const int32_t *src, size_t nsrc, double *d, int threads)
{
    fmm_mesh *m = NULL;
    trs_ctx *ctx = NULL;
    int rc = trs_ctx_create(&ctx);
    if (rc)
        return rc;
    rc = fmm_mesh_create_ex(ctx, g->nv, g->xyz, g->nt, g->tri, mesh_flags, &m);
    if (!rc)
        rc = fmm_distances(ctx, m, nsrc, src, d, threads, NULL);
    if (rc)
        fprintf(stderr, "fmm: %s\n", trs_ctx_errmsg(ctx));
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    return rc;
}

/* Relative error over vertices with exact distance > rmin. */
static errstat rel_err(const gm_mesh *g, int32_t src, const double *d, exact_fn ex, void *user,
                       double rmin)
{
    errstat e = {0, 0, 0};
    size_t v;
    for (v = 0; v < g->nv; v++) {
        double x = ex(g, (size_t)src, v, user), r;
        if (!(x > rmin))
            continue;
        r = fabs(d[v] - x) / x;
        if (!(r <= e.max)) /* also catches NaN/inf */
            e.max = isfinite(r) ? r : INFINITY;
        e.mean += r;
        e.n++;
    }
    if (e.n)
        e.mean /= (double)e.n;
    return e;
}

static double ex_euclid(const gm_mesh *g, size_t s, size_t v, void *user)
{
    const double *p = g->xyz + 3 * s, *q = g->xyz + 3 * v;
    (void)user;
    return sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                (p[2] - q[2]) * (p[2] - q[2]));
}

static double ex_uv(const gm_mesh *g, size_t s, size_t v, void *user)
{
    const double *p = g->uv + 2 * s, *q = g->uv + 2 * v;
    (void)user;
    return hypot(p[0] - q[0], p[1] - q[1]);
}

static double ex_sphere(const gm_mesh *g, size_t s, size_t v, void *user)
{
    double r = *(const double *)user;
    const double *p = g->xyz + 3 * s, *q = g->xyz + 3 * v;
    double c = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]) / (r * r);
    /* atan2 form: accurate for small and large angles */
    double cx = p[1] * q[2] - p[2] * q[1], cy = p[2] * q[0] - p[0] * q[2],
           cz = p[0] * q[1] - p[1] * q[0];
    (void)c;
    return r * atan2(sqrt(cx * cx + cy * cy + cz * cz), p[0] * q[0] + p[1] * q[1] + p[2] * q[2]);
}

static size_t nearest_vertex(const gm_mesh *g, double x, double y, double z)
{
    size_t v, best = 0;
    double bd = INFINITY;
    for (v = 0; v < g->nv; v++) {
        double dx = g->xyz[3 * v] - x, dy = g->xyz[3 * v + 1] - y, dz = g->xyz[3 * v + 2] - z;
        double d = dx * dx + dy * dy + dz * dz;
        if (d < bd)
            bd = d, best = v;
    }
    return best;
}

/* ---- maps for the parameter grid --------------------------------------- */
typedef struct plane_map {
    double h, jit;
    size_t ni;
    uint64_t seed;
} plane_map;

static void map_plane(void *u, double s, double t, double *p)
{
    plane_map *pm = u;
    uint64_t sd = pm->seed ^ ((uint64_t)s * 7919 + (uint64_t)t * 104729);
    double jx = 0, jy = 0;
    if (s > 0 && t > 0 && s < (double)(pm->ni - 1) && t < (double)(pm->ni - 1)) {
        jx = pm->jit * (2 * gm_unif(&sd) - 1);
        jy = pm->jit * (2 * gm_unif(&sd) - 1);
    }
    p[0] = (s + jx) * pm->h;
    p[1] = (t + jy) * pm->h;
    p[2] = 0;
}

typedef struct cyl_map {
    double r, dphi, dz;
} cyl_map;

static void map_cyl(void *u, double s, double t, double *p)
{
    cyl_map *c = u;
    double ph = s * c->dphi;
    p[0] = c->r * cos(ph);
    p[1] = c->r * sin(ph);
    p[2] = t * c->dz;
}

static double ex_cyl(const gm_mesh *g, size_t s, size_t v, void *user)
{
    double r = *(const double *)user;
    const double *p = g->xyz + 3 * s, *q = g->xyz + 3 * v;
    double a = atan2(p[1], p[0]), b = atan2(q[1], q[0]);
    return hypot(r * (a - b), p[2] - q[2]);
}

typedef struct terr_map {
    double h;
} terr_map;

/* Steep non-developable terrain: faces to ~80 degrees. */
/* amplitude A, B; the window w(x) leaves a gentle valley floor on the low
 * x side when TW is set (slopes to 80 degrees on the rest). */
static double TA = 9.0, TB = 3.0, TW = 0;
static int TD = 2;
static double terr_z(double x, double y)
{
    double w = TW > 0 ? 0.5 * (1 + tanh((x - TW) / 1.5)) : 1;
    return w * (TA * sin(0.9 * x + 0.4) * cos(0.55 * y) + TB * sin(1.7 * y + 0.3 * x)) +
           0.05 * x;
}

static void map_terr(void *u, double s, double t, double *p)
{
    terr_map *tm = u;
    p[0] = s * tm->h;
    p[1] = t * tm->h;
    p[2] = terr_z(p[0], p[1]);
}

/* ---- tests ------------------------------------------------------------------ */

TEST(fmm_rejects_bad_input)
{
    trs_ctx *ctx = NULL;
    fmm_mesh *m = (fmm_mesh *)1;
    double xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, d[3];
    int32_t tri[3] = {0, 1, 3}, src = 5;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, 3, xyz, 1, tri, &m), TRS_ERR_INPUT);
    CHECK(m == NULL);
    CHECK(strstr(trs_ctx_errmsg(ctx), "triangle 0") != NULL);
    CHECK_EQ_INT(fmm_mesh_create(ctx, 3, NULL, 1, tri, &m), TRS_ERR_MISUSE);
    tri[2] = 2;
    xyz[4] = NAN;
    CHECK_EQ_INT(fmm_mesh_create(ctx, 3, xyz, 1, tri, &m), TRS_ERR_INPUT);
    xyz[4] = 0;
    CHECK_EQ_INT(fmm_mesh_create(ctx, 3, xyz, 1, tri, &m), TRS_OK);
    CHECK_EQ_INT(fmm_distances(ctx, m, 1, &src, d, 1, NULL), TRS_ERR_INPUT);
    fmm_mesh_destroy(m);
    /* the public entry point */
    CHECK_EQ_INT(trs_geodesic(ctx, 3, xyz, 1, tri, 1, &src, d), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(ctx), "trs_geodesic") != NULL);
    CHECK_EQ_INT(trs_geodesic(ctx, 0, xyz, 1, tri, 1, &src, d), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_geodesic(ctx, 3, xyz, 1, tri, 1, &src, NULL), TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_geodesic(NULL, 3, xyz, 1, tri, 1, &src, d), TRS_ERR_MISUSE);
    trs_ctx_destroy(ctx);
}

TEST(fmm_single_triangle_and_unreachable)
{
    /* one triangle plus an isolated vertex and a degenerate triangle */
    double xyz[15] = {0, 0, 0, 3, 0, 0, 0, 4, 0, 9, 9, 9, 9, 9, 9};
    int32_t tri[6] = {0, 1, 2, 3, 3, 4}, src = 1;
    double d[5];
    trs_ctx *ctx = NULL;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(trs_geodesic(ctx, 5, xyz, 2, tri, 1, &src, d), TRS_OK);
    CHECK_NEAR(d[1], 0, 0);
    CHECK_NEAR(d[0], 3, 1e-15);
    CHECK_NEAR(d[2], 5, 1e-15);
    CHECK(isinf(d[3]) && isinf(d[4]));
    /* no triangles at all: only the source is reachable */
    CHECK_EQ_INT(trs_geodesic(ctx, 5, xyz, 0, tri, 1, &src, d), TRS_OK);
    CHECK(d[1] == 0 && isinf(d[0]) && isinf(d[2]));
    trs_ctx_destroy(ctx);
}

TEST(fmm_plane_wave_exact_on_a_line_of_sources_direction)
{
    /* On a regular right-triangle grid the distance along a grid line from
     * a source on the boundary is exact (edge updates). */
    plane_map pm = {1.0, 0.0, 11, 1};
    gm_mesh g;
    double *d;
    int32_t s = 0;
    size_t j;
    CHECK(gm_param_grid(11, 11, 1, 0, 1, map_plane, &pm, &g, NULL) == 0);
    d = malloc(g.nv * sizeof *d);
    CHECK(run_fmm(&g, &s, 1, d, 1) == 0);
    for (j = 0; j < 11; j++) {
        CHECK_NEAR(d[j], (double)j, 1e-12);          /* along t */
        CHECK_NEAR(d[j * 11], (double)j, 1e-12);     /* along s */
    }
    free(d);
    gm_free(&g);
}

static void accuracy_series(const char *name, int nres, gm_mesh *meshes, const int32_t *srcs,
                            exact_fn ex, void *user, double rmin_frac)
{
    int r;
    errstat e[3];
    char key[64];
    for (r = 0; r < nres; r++) {
        gm_mesh *g = &meshes[r];
        double *d = malloc(g->nv * sizeof *d), of, ms;
        double diam = 0;
        size_t v;
        CHECK(d && run_fmm(g, &srcs[r], 1, d, 1) == 0);
        for (v = 0; v < g->nv; v++) {
            double x = ex(g, (size_t)srcs[r], v, user);
            if (x > diam)
                diam = x;
        }
        e[r] = rel_err(g, srcs[r], d, ex, user, rmin_frac * diam);
        gm_stats(g, &of, &ms);
        printf("  %-9s res %d: %7zu vertices, %4.1f%% obtuse, max slope %4.1f deg: "
               "mean rel err %.3e, max %.3e\n",
               name, r, g->nv, 100 * of, ms, e[r].mean, e[r].max);
        free(d);
    }
    /* convergence: error decreases with resolution */
    for (r = 1; r < nres; r++)
        CHECK_MSG(e[r].mean < e[r - 1].mean || e[r].mean < 1e-3, "%s: mean error does not decrease (%g -> %g)", name,
                  e[r - 1].mean, e[r].mean);
    snprintf(key, sizeof key, "%s", name);
    CHECK_MSG(e[nres - 1].mean <= lim(key, "mean_rel_err"), "%s: mean %g", name,
              e[nres - 1].mean);
    CHECK_MSG(e[nres - 1].max <= lim(key, "max_rel_err"), "%s: max %g", name, e[nres - 1].max);
}

TEST(fmm_plane_converges)
{
    gm_mesh g[3];
    int32_t s[3];
    size_t n[3] = {21, 41, 81};
    int r;
    for (r = 0; r < 3; r++) {
        plane_map pm = {10.0 / (double)(n[r] - 1), 0.3, n[r], 7};
        gm_param_grid(n[r], n[r], 1, 2, 99, map_plane, &pm, &g[r], NULL);
        s[r] = (int32_t)nearest_vertex(&g[r], 3.1, 4.2, 0);
    }
    accuracy_series("plane", 3, g, s, ex_euclid, NULL, 0.0);
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

TEST(fmm_cylinder_converges)
{
    gm_mesh g[3];
    int32_t s[3];
    size_t n[3] = {16, 31, 61};
    double R = 2.0;
    int r;
    for (r = 0; r < 3; r++) {
        /* a half cylinder, phi in [0, pi], z in [0, 6] */
        cyl_map cm = {R, 3.14159265358979323846 / (double)(n[r] - 1), 6.0 / (double)(n[r] - 1)};
        gm_param_grid(n[r], n[r], 1, 1, 0, map_cyl, &cm, &g[r], NULL);
        s[r] = (int32_t)((n[r] / 3) * n[r] + n[r] / 2);
    }
    accuracy_series("cylinder", 3, g, s, ex_cyl, &R, 0.0);
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

TEST(fmm_cone_converges)
{
    gm_mesh g[3];
    int32_t s[3] = {0, 0, 0};
    size_t n[3] = {10, 20, 40};
    int r;
    for (r = 0; r < 3; r++)
        gm_cone(n[r], 4 * n[r], 3.0, 4.0, &g[r]);
    /* from the apex the geodesic is the ruling: exact even on coarse
     * meshes, so the series checks that no error is introduced */
    for (r = 0; r < 3; r++) {
        double *d = malloc(g[r].nv * sizeof *d);
        errstat e;
        CHECK(run_fmm(&g[r], &s[r], 1, d, 1) == 0);
        e = rel_err(&g[r], 0, d, ex_euclid, NULL, 0.0);
        printf("  cone-apex res %d: %7zu vertices: mean rel err %.3e, max %.3e\n", r, g[r].nv,
               e.mean, e.max);
        CHECK(e.max <= lim("cone_apex", "max_rel_err"));
        free(d);
    }
    /* and from a vertex on the flank: distances to points on the same side
     * of the cone (dphi small) compare with the unrolled sector */
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

/* Unrolled cone: slant length L, base radius rb -> sector angle
 * 2 pi rb / L.  Exact distance between p and q = chord in the sector
 * (valid while the unrolled angle between them is below pi). */
typedef struct cone_ex {
    double rb, h;
} cone_ex;

static double ex_cone(const gm_mesh *g, size_t s, size_t v, void *user)
{
    cone_ex *c = user;
    const double *p = g->xyz + 3 * s, *q = g->xyz + 3 * v;
    double L = hypot(c->rb, c->h), k = c->rb / L;
    double rp = hypot(p[0], p[1]) / k, rq = hypot(q[0], q[1]) / k; /* slant radii */
    double dphi = fabs(atan2(p[1], p[0]) - atan2(q[1], q[0]));
    double a;
    if (dphi > 3.14159265358979323846)
        dphi = 2 * 3.14159265358979323846 - dphi;
    a = dphi * k;
    if (a >= 3.14159265358979323846)
        return rp + rq;
    return sqrt(rp * rp + rq * rq - 2 * rp * rq * cos(a));
}

TEST(fmm_cone_flank_converges)
{
    /* a steep cone (rb = 1, h = 4): sector angle 2 pi / sqrt(17) = 87 deg,
     * so every pair's unrolled angle is below pi and the chord is the
     * geodesic unless it passes the apex (then rp + rq, also handled) */
    gm_mesh g[3];
    int32_t s[3];
    size_t n[3] = {12, 24, 48};
    cone_ex ce = {1.0, 4.0};
    int r;
    for (r = 0; r < 3; r++) {
        gm_cone(n[r], 4 * n[r], ce.rb, ce.h, &g[r]);
        s[r] = (int32_t)nearest_vertex(&g[r], 0.7, 0.0, 4.0 * 0.3);
    }
    accuracy_series("cone", 3, g, s, ex_cone, &ce, 0.0);
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

TEST(fmm_sphere_converges)
{
    gm_mesh g[3];
    int32_t s[3] = {0, 0, 0};
    double R = 1000.0;
    int r;
    for (r = 0; r < 3; r++)
        gm_icosphere(r + 3, R, &g[r]); /* 642, 2562, 10242 vertices */
    accuracy_series("sphere", 3, g, s, ex_sphere, &R, 0.0);
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

TEST(fmm_steep_fold_vs_exact_unfolding)
{
    /* faces 0..80 degrees, exact polyhedral geodesics by unfolding */
    static const double len[] = {6, 8, 10, 12, 6, 10, 8, 6};
    static const double deg[] = {0, 35, 62, 80, -80, -50, 20, 0};
    gm_mesh g[3];
    int32_t s[3];
    double ds[3] = {1.0, 0.5, 0.25};
    int r;
    for (r = 0; r < 3; r++) {
        size_t ny = (size_t)llround(40 / ds[r]);
        gm_fold(8, len, deg, ds[r], ny, ds[r] * 0.9, 0.35, 12345 + (uint64_t)r, &g[r]);
        /* source: a vertex near arc length 20, y = 12 */
        {
            size_t v, best = 0;
            double bd = INFINITY;
            for (v = 0; v < g[r].nv; v++) {
                double d = hypot(g[r].uv[2 * v] - 20, g[r].uv[2 * v + 1] - 12);
                if (d < bd)
                    bd = d, best = v;
            }
            s[r] = (int32_t)best;
        }
    }
    {
        double of, ms;
        gm_stats(&g[2], &of, &ms);
        CHECK_MSG(of >= 0.25, "fold: only %.1f%% obtuse triangles", 100 * of);
        CHECK(ms >= 79.9);
    }
    accuracy_series("fold", 3, g, s, ex_uv, NULL, 0.0);
    for (r = 0; r < 3; r++)
        gm_free(&g[r]);
}

static void terrain_case(const char *name, double A, double B, double W, int diag);

TEST(fmm_steep_terrain_vs_polyhedral_reference)
{
    /* the case: slopes to 80 degrees, gentle floor on one side */
    terrain_case("terrain", 5, 1.5, 12, 2);
    /* harsher: slopes to 84 degrees everywhere, ~87% obtuse */
    terrain_case("terrain_extreme", 9, 3, 0, 2);
    /* the narrow stencils of fmm_mesh_create (the MDS path) */
    mesh_flags = 0;
    terrain_case("terrain_narrow", 5, 1.5, 12, 2);
    mesh_flags = FMM_MESH_WIDE;
}

static void terrain_case(const char *name, double A, double B, double W, int diag)
{
    /* a 61 x 61 steep grid; reference: the same polyhedron subdivided 6x6 */
    char key[64];
    if (!getenv("TA"))
        TA = A, TB = B, TW = W, TD = diag;
    const size_t n = 61, K = 6;
    terr_map tm = {0.4};
    gm_mesh coarse, fine4, fine8;
    int32_t *ci4 = malloc(n * n * sizeof *ci4), *ci8 = malloc(n * n * sizeof *ci8);
    int32_t src = (int32_t)(20 * n + 31), s4, s8;
    double *d = NULL, *d4 = NULL, *d8 = NULL, of, ms, mean = 0, maxe = 0, mean48 = 0, sgn = 0;
    size_t v, cnt = 0;
    CHECK(gm_param_grid(n, n, 1, TD, 5, map_terr, &tm, &coarse, NULL) == 0);
    CHECK(gm_param_grid(n, n, K / 2, TD, 5, map_terr, &tm, &fine4, ci4) == 0);
    CHECK(gm_param_grid(n, n, K, TD, 5, map_terr, &tm, &fine8, ci8) == 0);
    gm_stats(&coarse, &of, &ms);
    printf("  %s: %zu vertices, %.1f%% obtuse, max slope %.1f deg; reference %zu vertices\n",
           name, coarse.nv, 100 * of, ms, fine8.nv);
    CHECK_MSG(of >= 0.25, "terrain: only %.1f%% obtuse", 100 * of);
    CHECK(ms >= 79);
    d = malloc(coarse.nv * sizeof *d);
    d4 = malloc(fine4.nv * sizeof *d4);
    d8 = malloc(fine8.nv * sizeof *d8);
    s4 = ci4[src];
    s8 = ci8[src];
    CHECK(run_fmm(&coarse, &src, 1, d, 1) == 0);
    {
        /* the reference always with the wide stencils */
        unsigned keep = mesh_flags;
        mesh_flags = FMM_MESH_WIDE;
        CHECK(run_fmm(&fine4, &s4, 1, d4, 1) == 0);
        CHECK(run_fmm(&fine8, &s8, 1, d8, 1) == 0);
        mesh_flags = keep;
    }
    for (v = 0; v < coarse.nv; v++) {
        double ref = d8[ci8[v]], e, e48;
        if ((int32_t)v == src)
            continue;
        e = fabs(d[v] - ref) / ref;
        sgn += (d[v] - ref) / ref;
        e48 = fabs(d4[ci4[v]] - ref) / ref;
        mean += e;
        mean48 += e48;
        if (e > maxe)
            maxe = e;
        cnt++;
    }
    mean /= (double)cnt;
    mean48 /= (double)cnt;
    if (mesh_flags == FMM_MESH_WIDE) {
        /* what `terrascene geodesic` does by default: FMM on the input
         * subdivided 3 x 3 (fmm_subdivide), read at the input vertices */
        size_t nv3, nt3;
        double *x3 = NULL, *d3, m3 = 0, mx3 = 0;
        int32_t *t3 = NULL;
        gm_mesh g3;
        CHECK_EQ_INT(fmm_subdivide(NULL, coarse.nv, coarse.xyz, coarse.nt, coarse.tri, 3, &nv3, &x3,
                                   &nt3, &t3),
                     TRS_OK);
        g3.nv = nv3, g3.nt = nt3, g3.xyz = x3, g3.tri = t3, g3.uv = NULL;
        CHECK_EQ_INT(nt3, 9 * coarse.nt);
        d3 = malloc(nv3 * sizeof *d3);
        CHECK(run_fmm(&g3, &src, 1, d3, 1) == 0);
        for (v = 0; v < coarse.nv; v++) {
            double ref = d8[ci8[v]], e;
            if ((int32_t)v == src)
                continue;
            e = fabs(d3[v] - ref) / ref;
            m3 += e;
            if (e > mx3)
                mx3 = e;
        }
        m3 /= (double)cnt;
        printf("  %s, subdivided 3x3 (%zu vertices): mean rel err %.3e, max %.3e\n", name, nv3, m3,
               mx3);
        snprintf(key, sizeof key, "%s_sub3", name);
        CHECK_MSG(m3 <= lim(key, "mean_rel_err"), "%s: %g", key, m3);
        free(d3);
        trs_mfree(x3);
        trs_mfree(t3);
    }
    printf("  %s: mean rel err %.3e (signed %.3e), max %.3e (reference 3x vs 6x: %.3e)\n",
           name, mean, sgn / (double)cnt, maxe, mean48);
    CHECK_MSG(mean <= lim(name, "mean_rel_err"), "%s: %g", name, mean);
    CHECK_MSG(maxe <= lim(name, "max_rel_err"), "%s: %g", name, maxe);
    snprintf(key, sizeof key, "%s_reference", name);
    CHECK_MSG(mean48 <= lim(key, "mean_rel_err"), "%s: %g", key, mean48);
    free(d), free(d4), free(d8), free(ci4), free(ci8);
    gm_free(&coarse), gm_free(&fine4), gm_free(&fine8);
}

TEST(fmm_utm_offset_matches_origin)
{
    gm_mesh g;
    terr_map tm = {0.5};
    double *d0, *d1;
    int32_t src[2] = {5, 700};
    size_t v;
    double maxd = 0;
    gm_param_grid(41, 41, 1, 2, 3, map_terr, &tm, &g, NULL);
    d0 = malloc(2 * g.nv * sizeof *d0);
    d1 = malloc(2 * g.nv * sizeof *d1);
    CHECK(run_fmm(&g, src, 2, d0, 1) == 0);
    for (v = 0; v < g.nv; v++) {
        g.xyz[3 * v] += 412345.678;
        g.xyz[3 * v + 1] += 3612345.678;
        g.xyz[3 * v + 2] += 1234.5;
    }
    CHECK(run_fmm(&g, src, 2, d1, 2) == 0);
    for (v = 0; v < 2 * g.nv; v++)
        maxd = fmax(maxd, fabs(d0[v] - d1[v]));
    printf("  utm offset: max |d0 - d1| = %.3e m\n", maxd);
    CHECK(maxd < 1e-6);
    free(d0), free(d1);
    gm_free(&g);
}

TEST(fmm_threads_match_single_thread)
{
    gm_mesh g;
    int32_t src[7] = {0, 3, 100, 250, 599, 1000, 1680};
    double *a, *b;
    terr_map tm = {0.5};
    gm_param_grid(41, 41, 1, 2, 3, map_terr, &tm, &g, NULL);
    a = malloc(7 * g.nv * sizeof *a);
    b = malloc(7 * g.nv * sizeof *b);
    CHECK(run_fmm(&g, src, 7, a, 1) == 0);
    CHECK(run_fmm(&g, src, 7, b, 3) == 0);
    CHECK(memcmp(a, b, 7 * g.nv * sizeof *a) == 0);
    /* symmetry d(s, t) ~ d(t, s) within the method's error */
    CHECK_NEAR(a[0 * g.nv + 1680], a[6 * g.nv + 0], 0.02 * a[1680]);
    free(a), free(b);
    gm_free(&g);
}

static int cancel_cb(double f, const char *stage, void *user)
{
    (void)stage;
    (void)user;
    return f < 0.3;
}

TEST(fmm_progress_and_cancel)
{
    gm_mesh g;
    terr_map tm = {0.5};
    int32_t src[40];
    double *d;
    trs_ctx *ctx = NULL;
    fmm_mesh *m = NULL;
    trs_progress p;
    int i;
    gm_param_grid(31, 31, 1, 2, 3, map_terr, &tm, &g, NULL);
    for (i = 0; i < 40; i++)
        src[i] = i * 20;
    d = malloc(40 * g.nv * sizeof *d);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(fmm_mesh_create(ctx, g.nv, g.xyz, g.nt, g.tri, &m), TRS_OK);
    trs_progress_init(&p, cancel_cb, NULL);
    CHECK_EQ_INT(fmm_distances(ctx, m, 40, src, d, 1, &p), TRS_ERR_CANCELLED);
    fmm_mesh_destroy(m);
    trs_ctx_destroy(ctx);
    free(d);
    gm_free(&g);
}

TEST(fmm_allocation_failures_are_clean)
{
    gm_mesh g;
    terr_map tm = {0.5};
    int32_t src[3] = {0, 50, 100};
    double *d;
    trs_ctx *ctx = NULL;
    long n, i;
    gm_param_grid(11, 11, 1, 2, 3, map_terr, &tm, &g, NULL);
    d = malloc(3 * g.nv * sizeof *d);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_geodesic(ctx, g.nv, g.xyz, g.nt, g.tri, 3, src, d), TRS_OK);
    n = trs_debug_fail_alloc_after(-1);
    CHECK(n > 3);
    for (i = 0; i < n; i++) {
        int rc;
        trs_debug_fail_alloc_after(i);
        rc = trs_geodesic(ctx, g.nv, g.xyz, g.nt, g.tri, 3, src, d);
        trs_debug_fail_alloc_after(-1);
        /* (a failed shrink of the stencil array is tolerated: rc OK) */
        CHECK_MSG(rc == TRS_ERR_NOMEM || rc == TRS_OK, "allocation %ld: rc %d", i, rc);
    }
    trs_ctx_destroy(ctx);
    free(d);
    gm_free(&g);
}

TEST(fmm_subdivide_structure_and_allocation_failures)
{
    /* two triangles sharing an edge, k = 4: 4 + 5 edges * 3 + 2 * 3 interior */
    double xyz[12] = {0, 0, 0, 4, 0, 0, 0, 4, 0, 4, 4, 2};
    int32_t tri[6] = {0, 1, 2, 1, 3, 2};
    size_t nv2, nt2, t;
    double *x2 = NULL, area = 0;
    int32_t *t2 = NULL;
    long n, i;
    CHECK_EQ_INT(fmm_subdivide(NULL, 4, xyz, 2, tri, 4, &nv2, &x2, &nt2, &t2), TRS_OK);
    CHECK_EQ_INT(nv2, 4 + 5 * 3 + 2 * 3);
    CHECK_EQ_INT(nt2, 2 * 16);
    for (t = 0; t < nt2; t++) {
        const double *a = x2 + 3 * t2[3 * t], *b = x2 + 3 * t2[3 * t + 1], *c = x2 + 3 * t2[3 * t + 2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2], cz = u[0] * w[1] - u[1] * w[0];
        area += 0.5 * sqrt(cx * cx + cy * cy + cz * cz);
        CHECK(cz > 0); /* winding kept (both input triangles face +z) */
    }
    /* the same surface: area of the input = 8 + 0.5 |(0,4,-2) x (-4,4,0)| */
    CHECK_NEAR(area, 8 + 0.5 * sqrt(64 + 64 + 256), 1e-9);
    trs_mfree(x2);
    trs_mfree(t2);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(fmm_subdivide(NULL, 4, xyz, 2, tri, 3, &nv2, &x2, &nt2, &t2), TRS_OK);
    n = trs_debug_fail_alloc_after(-1);
    trs_mfree(x2);
    trs_mfree(t2);
    for (i = 0; i < n; i++) {
        int rc;
        trs_debug_fail_alloc_after(i);
        rc = fmm_subdivide(NULL, 4, xyz, 2, tri, 3, &nv2, &x2, &nt2, &t2);
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(rc, TRS_ERR_NOMEM);
        CHECK(x2 == NULL && t2 == NULL);
    }
    tri[5] = 9;
    CHECK_EQ_INT(fmm_subdivide(NULL, 4, xyz, 2, tri, 3, &nv2, &x2, &nt2, &t2), TRS_ERR_INPUT);
    CHECK_EQ_INT(fmm_subdivide(NULL, 4, xyz, 2, tri, 0, &nv2, &x2, &nt2, &t2), TRS_ERR_MISUSE);
}

TEST(objload_forms_errors_and_allocation_failures)
{
    const char *path = "build/tests/objload_test.obj";
    FILE *f = fopen(path, "w");
    obj_mesh om;
    char err[256];
    long n, i;
    CHECK(f != NULL);
    if (!f)
        return;
    fputs("# t\nv 0 0 0\nv 1 0 0 1\nv 1 1 0 0.5 0.5 0.5\r\nv 0 1 0\nvt 0 0\nvt 1\nvn 0 0 1\n"
          "f 1 2 3\ng  parcel_7 \nf -4/1/1 -3/2/1 -2//1 -1/-1\ns off\nusemtl x\n",
          f);
    fclose(f);
    CHECK_EQ_INT(obj_load(path, &om, err, sizeof err), 0);
    CHECK_EQ_INT(om.nv, 4);
    CHECK_EQ_INT(om.nvt, 2);
    CHECK_EQ_INT(om.nt, 3);
    CHECK_EQ_INT(om.nfaces, 2);
    CHECK_EQ_INT(om.ngroups, 2);
    if (om.ngroups == 2) {
        CHECK(!strcmp(om.groups[0], "default"));
        CHECK(!strcmp(om.groups[1], "parcel_7"));
    }
    if (om.nt == 3 && om.tri_vt) {
        CHECK(om.tri[3] == 0 && om.tri[4] == 1 && om.tri[5] == 2);
        CHECK(om.tri[6] == 0 && om.tri[7] == 2 && om.tri[8] == 3); /* fan */
        CHECK(om.tri_vt[0] == -1 && om.tri_vt[3] == 0 && om.tri_vt[4] == 1 && om.tri_vt[5] == -1);
        CHECK(om.tri_vt[8] == 1 && om.tri_group[0] == 0 && om.tri_group[2] == 1);
    }
    obj_mesh_free(&om);
    /* every allocation failure reports NOMEM and leaks nothing */
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(obj_load(path, &om, err, sizeof err), 0);
    n = trs_debug_fail_alloc_after(-1);
    obj_mesh_free(&om);
    for (i = 0; i < n; i++) {
        int rc;
        trs_debug_fail_alloc_after(i);
        rc = obj_load(path, &om, err, sizeof err);
        trs_debug_fail_alloc_after(-1);
        CHECK_MSG(rc == TRS_ERR_NOMEM, "allocation %ld: rc %d", i, rc);
        CHECK(om.xyz == NULL && om.tri == NULL && om.groups == NULL);
    }
    /* errors name file:line */
    f = fopen(path, "w");
    fputs("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", f);
    fclose(f);
    CHECK_EQ_INT(obj_load(path, &om, err, sizeof err), TRS_ERR_INPUT);
    CHECK(strstr(err, "objload_test.obj:5:") != NULL);
    CHECK_EQ_INT(obj_load("build/tests/no_such.obj", &om, err, sizeof err), TRS_ERR_IO);
    remove(path);
}

int main(void)
{
    if (getenv("TA")) {
        TA = atof(getenv("TA"));
        TB = atof(getenv("TB"));
        TD = atoi(getenv("TD"));
        TW = atof(getenv("TW"));
    }
    RUN(fmm_rejects_bad_input);
    RUN(fmm_single_triangle_and_unreachable);
    RUN(fmm_plane_wave_exact_on_a_line_of_sources_direction);
    RUN(fmm_plane_converges);
    RUN(fmm_cylinder_converges);
    RUN(fmm_cone_converges);
    RUN(fmm_cone_flank_converges);
    RUN(fmm_sphere_converges);
    RUN(fmm_steep_fold_vs_exact_unfolding);
    RUN(fmm_steep_terrain_vs_polyhedral_reference);
    RUN(fmm_utm_offset_matches_origin);
    RUN(fmm_threads_match_single_thread);
    RUN(fmm_progress_and_cancel);
    RUN(fmm_allocation_failures_are_clean);
    RUN(fmm_subdivide_structure_and_allocation_failures);
    RUN(objload_forms_errors_and_allocation_failures);
    return tcheck_summary("fmm");
}
