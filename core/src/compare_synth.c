/* compare_synth.c - developable test surfaces with their exact isometric
 * unfolding, for `terrascene compare --synthetic`, and the least-squares
 * similarity alignment of texture coordinates.
 *
 * Every surface is a height field triangulated so that each triangle lies
 * in a plane that the continuous surface is made of piecewise (planar
 * faces; quads between two straight generators of a cylinder or a cone),
 * so the POLYHEDRAL mesh itself is developable and its unfolding below is
 * exact (edge lengths kept to rounding), not an approximation of the
 * smooth surface:
 *   ridge            folded plane, two 40-degree faces meeting at x = 0;
 *                    u = x / cos 40, v = y.
 *   cylinder         section of a horizontal cylinder (radius 50 m, axis
 *                    along y), angles -70..70 degrees from the top: slopes
 *                    up to 70 degrees; u = signed sum of the chords, v = y.
 *   cone             sector (120 degrees) of a cone with 35-degree slopes,
 *                    plan radius 25..100 m; a vertex at plan radius r on
 *                    generator j unfolds to rho (cos psi_j, sin psi_j) with
 *                    rho = r / cos 35 and psi_j = j * (3D angle between
 *                    neighbouring generators).
 *   three-triangles  the seed paper's object: three triangles in a strip
 *                    with five corners at different heights; unfolded by
 *                    laying each triangle down across its shared edge.
 *
 * Similarity: Umeyama (1991), "Least-squares estimation of transformation
 * parameters between two point patterns", restricted to rotations (no
 * reflection); in 2D its solution is the complex least-squares fit
 * z -> c z + t.  Library file (public through api_compare.c: trs_synth_make,
 * trs_fit_similarity); `compare` and the tests use the same surfaces.
 * GPL-2.0-or-later. */
#include "compare_synth.h"
#include "trs_internal.h"

#include <math.h>
#include <string.h>

const char *const synth_names[] = {"ridge", "cylinder", "cone", "three-triangles", NULL};

/** Grid resolution (vertices per side) of the ridge, cylinder and cone. */
#define SYNTH_GRID 41
/** Ridge: half width (m), length (m), face slope (degrees). */
#define RIDGE_HALF 60.0
#define RIDGE_LEN 100.0
#define RIDGE_SLOPE 40.0
/** Cylinder: radius (m), half angle (degrees), length (m). */
#define CYL_R 50.0
#define CYL_HALF 70.0
#define CYL_LEN 120.0
/** Cone: slope (degrees), plan radii (m), sector angle (degrees). */
#define CONE_SLOPE 35.0
#define CONE_R0 25.0
#define CONE_R1 100.0
#define CONE_SECTOR 120.0

void synth_mesh_free(synth_mesh *m)
{
    if (!m)
        return;
    trs_free(m->xyz);
    trs_free(m->tri);
    trs_free(m->uv_exact);
    memset(m, 0, sizeof *m);
}

static int synth_alloc(synth_mesh *m, size_t nv, size_t nt)
{
    m->nv = nv;
    m->nt = nt;
    m->xyz = trs_alloc_array(3 * nv, sizeof *m->xyz);
    m->tri = trs_alloc_array(3 * nt, sizeof *m->tri);
    m->uv_exact = trs_alloc_array(2 * nv, sizeof *m->uv_exact);
    if (!m->xyz || !m->tri || !m->uv_exact) {
        synth_mesh_free(m);
        return TRS_ERR_NOMEM;
    }
    return TRS_OK;
}

/* Triangles of an na x nb vertex grid (vertex b*na + a), counter-clockwise
 * in the (a, b) parameter plane. */
static void grid_tris(synth_mesh *m, int na, int nb)
{
    int a, b;
    size_t t = 0;
    for (b = 0; b + 1 < nb; b++)
        for (a = 0; a + 1 < na; a++) {
            int32_t k00 = b * na + a, k10 = k00 + 1, k01 = k00 + na, k11 = k01 + 1;
            int32_t *p = m->tri + 3 * t;
            p[0] = k00, p[1] = k10, p[2] = k11;
            p[3] = k00, p[4] = k11, p[5] = k01;
            t += 2;
        }
}

static int make_ridge(synth_mesh *m)
{
    const int n = SYNTH_GRID;
    double ts = tan(RIDGE_SLOPE * TRS_PI / 180.0), cs = cos(RIDGE_SLOPE * TRS_PI / 180.0);
    int a, b;
    if (synth_alloc(m, (size_t)n * n, 2 * (size_t)(n - 1) * (n - 1)))
        return TRS_ERR_NOMEM;
    for (b = 0; b < n; b++)
        for (a = 0; a < n; a++) {
            size_t k = (size_t)b * n + a;
            /* a = (n-1)/2 is exactly x = 0: the ridge line is a grid line */
            double x = RIDGE_HALF * (2.0 * a - (n - 1)) / (n - 1);
            double y = RIDGE_LEN * b / (n - 1);
            m->xyz[3 * k] = x;
            m->xyz[3 * k + 1] = y;
            m->xyz[3 * k + 2] = (RIDGE_HALF - fabs(x)) * ts;
            m->uv_exact[2 * k] = x / cs;
            m->uv_exact[2 * k + 1] = y;
        }
    grid_tris(m, n, n);
    m->description = "folded plane: two 40-degree faces, 120 m x 100 m in plan";
    return TRS_OK;
}

static int make_cylinder(synth_mesh *m)
{
    const int n = SYNTH_GRID;
    double half = CYL_HALF * TRS_PI / 180.0, dth = 2.0 * half / (n - 1);
    double chord = 2.0 * CYL_R * sin(0.5 * dth);
    int a, b;
    if (synth_alloc(m, (size_t)n * n, 2 * (size_t)(n - 1) * (n - 1)))
        return TRS_ERR_NOMEM;
    for (b = 0; b < n; b++)
        for (a = 0; a < n; a++) {
            size_t k = (size_t)b * n + a;
            double th = -half + a * dth, y = CYL_LEN * b / (n - 1);
            m->xyz[3 * k] = CYL_R * sin(th);
            m->xyz[3 * k + 1] = y;
            m->xyz[3 * k + 2] = CYL_R * cos(th);
            m->uv_exact[2 * k] = (a - 0.5 * (n - 1)) * chord;
            m->uv_exact[2 * k + 1] = y;
        }
    grid_tris(m, n, n);
    m->description = "cylinder section: radius 50 m, -70..70 degrees, 120 m long";
    return TRS_OK;
}

static int make_cone(synth_mesh *m)
{
    const int na = 31, nb = SYNTH_GRID; /* a: plan radius, b: polar angle */
    double al = CONE_SLOPE * TRS_PI / 180.0, ca = cos(al), sa = sin(al);
    double dphi = CONE_SECTOR * TRS_PI / 180.0 / (nb - 1);
    double gam = acos(ca * ca * cos(dphi) + sa * sa); /* 3D angle between generators */
    double h = CONE_R1 * tan(al);
    int a, b;
    if (synth_alloc(m, (size_t)na * nb, 2 * (size_t)(na - 1) * (nb - 1)))
        return TRS_ERR_NOMEM;
    for (b = 0; b < nb; b++)
        for (a = 0; a < na; a++) {
            size_t k = (size_t)b * na + a;
            double r = CONE_R0 + (CONE_R1 - CONE_R0) * a / (na - 1), phi = b * dphi;
            double rho = r / ca, psi = b * gam;
            m->xyz[3 * k] = r * cos(phi);
            m->xyz[3 * k + 1] = r * sin(phi);
            m->xyz[3 * k + 2] = h - r * tan(al);
            m->uv_exact[2 * k] = rho * cos(psi);
            m->uv_exact[2 * k + 1] = rho * sin(psi);
        }
    grid_tris(m, na, nb);
    m->description = "cone sector: 35-degree slopes, 120 degrees, plan radius 25..100 m";
    return TRS_OK;
}

static double dist3(const double *p, const double *q)
{
    return sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                (p[2] - q[2]) * (p[2] - q[2]));
}

/* The point z at distances dx from x and dy from y, to the left of the
 * directed line x -> y (so that x, y, z is counter-clockwise). */
static void place_left(const double *x, const double *y, double dx, double dy, double *z)
{
    double ex = y[0] - x[0], ey = y[1] - x[1], d = hypot(ex, ey);
    double s = (dx * dx - dy * dy + d * d) / (2.0 * d); /* along x -> y */
    double hh = sqrt(fmax(0.0, dx * dx - s * s));      /* to the left */
    ex /= d, ey /= d;
    z[0] = x[0] + s * ex - hh * ey;
    z[1] = x[1] + s * ey + hh * ex;
}

static int make_three(synth_mesh *m)
{
    /* corners A..E (plan x, y and height z), strip ABC, BDC, CDE */
    static const double P[5][3] = {
        {0, 0, 0}, {120, 0, 25}, {40, 90, 70}, {160, 90, 15}, {90, 170, 85}};
    static const int32_t T[9] = {0, 1, 2, 1, 3, 2, 2, 3, 4};
    double *q;
    if (synth_alloc(m, 5, 3))
        return TRS_ERR_NOMEM;
    memcpy(m->xyz, P, sizeof P);
    memcpy(m->tri, T, sizeof T);
    q = m->uv_exact;
    /* A at the origin, B on +u, then each triangle across its shared edge */
    q[0] = 0, q[1] = 0;
    q[2] = dist3(P[0], P[1]), q[3] = 0;
    place_left(q + 0, q + 2, dist3(P[0], P[2]), dist3(P[1], P[2]), q + 4); /* C: A,B,C */
    place_left(q + 4, q + 2, dist3(P[2], P[3]), dist3(P[1], P[3]), q + 6); /* D: C,B,D */
    place_left(q + 4, q + 6, dist3(P[2], P[4]), dist3(P[3], P[4]), q + 8); /* E: C,D,E */
    m->description = "the seed paper's object: a strip of three triangles, corners at 0..85 m";
    return TRS_OK;
}

int synth_make(const char *name, synth_mesh *out)
{
    int rc;
    memset(out, 0, sizeof *out);
    if (!name)
        return TRS_ERR_MISUSE;
    if (!strcmp(name, "ridge"))
        rc = make_ridge(out), out->name = synth_names[0];
    else if (!strcmp(name, "cylinder"))
        rc = make_cylinder(out), out->name = synth_names[1];
    else if (!strcmp(name, "cone"))
        rc = make_cone(out), out->name = synth_names[2];
    else if (!strcmp(name, "three-triangles"))
        rc = make_three(out), out->name = synth_names[3];
    else
        return TRS_ERR_MISUSE;
    if (rc)
        memset(out, 0, sizeof *out);
    return rc;
}

double synth_isometry_error(const synth_mesh *m, const double *uv)
{
    double worst = 0;
    size_t t;
    int e;
    for (t = 0; t < m->nt; t++)
        for (e = 0; e < 3; e++) {
            int32_t i = m->tri[3 * t + e], j = m->tri[3 * t + (e + 1) % 3];
            double l3 = dist3(m->xyz + 3 * (size_t)i, m->xyz + 3 * (size_t)j);
            double l2 = hypot(uv[2 * (size_t)i] - uv[2 * (size_t)j],
                              uv[2 * (size_t)i + 1] - uv[2 * (size_t)j + 1]);
            double r = fabs(l2 - l3) / l3;
            if (!(r <= worst))
                worst = r;
        }
    return worst;
}

int compare_fit_similarity(size_t n, const double *src, const double *dst, const double *w,
                           double sim[4])
{
    double W = 0, ms[2] = {0, 0}, md[2] = {0, 0}, sxx = 0, re = 0, im = 0;
    size_t i;
    for (i = 0; i < n; i++) {
        double wi = w ? w[i] : 1.0;
        W += wi;
        ms[0] += wi * src[2 * i], ms[1] += wi * src[2 * i + 1];
        md[0] += wi * dst[2 * i], md[1] += wi * dst[2 * i + 1];
    }
    if (W > 0) {
        ms[0] /= W, ms[1] /= W, md[0] /= W, md[1] /= W;
    }
    for (i = 0; i < n; i++) {
        double wi = w ? w[i] : 1.0;
        double ax = src[2 * i] - ms[0], ay = src[2 * i + 1] - ms[1];
        double bx = dst[2 * i] - md[0], by = dst[2 * i + 1] - md[1];
        sxx += wi * (ax * ax + ay * ay);
        /* conj(a) * b */
        re += wi * (ax * bx + ay * by);
        im += wi * (ax * by - ay * bx);
    }
    if (!(sxx > 0)) {
        sim[0] = 1, sim[1] = 0;
        sim[2] = md[0] - ms[0], sim[3] = md[1] - ms[1];
        return -1;
    }
    sim[0] = re / sxx;
    sim[1] = im / sxx;
    sim[2] = md[0] - (sim[0] * ms[0] - sim[1] * ms[1]);
    sim[3] = md[1] - (sim[1] * ms[0] + sim[0] * ms[1]);
    return 0;
}

void compare_apply_similarity(const double sim[4], size_t n, const double *in, double *out)
{
    size_t i;
    for (i = 0; i < n; i++) {
        double x = in[2 * i], y = in[2 * i + 1];
        out[2 * i] = sim[0] * x - sim[1] * y + sim[2];
        out[2 * i + 1] = sim[1] * x + sim[0] * y + sim[3];
    }
}
