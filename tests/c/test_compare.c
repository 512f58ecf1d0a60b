/* test_compare.c - the pieces of `terrascene compare` that are not the CLI
 * plumbing: the developable test surfaces and their exact unfolding and the
 * similarity alignment (the library's compare_synth.c, public as
 * trs_synth_make / trs_fit_similarity), the comparison stage, the colour
 * scale, the label format, the bitmap font and the canvas (compare_img.c,
 * a CLI file, is compiled in).  Ground truth is analytic throughout.
 * GPL-2.0-or-later. */
#include "tcheck.h"
#include "trs_internal.h"

#include "../../core/cli/compare_img.c"
#include "compare_synth.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static double tri_area_uv(const double *uv, const int32_t *t)
{
    const double *a = uv + 2 * t[0], *b = uv + 2 * t[1], *c = uv + 2 * t[2];
    return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]));
}

static double tri_area_xy(const double *xyz, const int32_t *t)
{
    const double *a = xyz + 3 * t[0], *b = xyz + 3 * t[1], *c = xyz + 3 * t[2];
    return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]));
}

TEST(synth_surfaces_unfold_exactly_and_keep_orientation)
{
    const char *const *n;
    for (n = synth_names; *n; n++) {
        synth_mesh m;
        size_t t;
        int bad = 0;
        CHECK_EQ_INT(synth_make(*n, &m), TRS_OK);
        CHECK(m.nv >= 5 && m.nt >= 3);
        CHECK_MSG(synth_isometry_error(&m, m.uv_exact) < 1e-12, "%s: %g", *n,
                  synth_isometry_error(&m, m.uv_exact));
        for (t = 0; t < m.nt; t++)
            if (!(tri_area_xy(m.xyz, m.tri + 3 * t) > 0 && tri_area_uv(m.uv_exact, m.tri + 3 * t) > 0))
                bad++;
        CHECK_MSG(bad == 0, "%s: %d triangles not counter-clockwise", *n, bad);
        /* projection (x, y) is NOT isometric on these steep surfaces */
        {
            double *xy = trs_mallocarray(2 * m.nv, sizeof(double));
            size_t v;
            for (v = 0; v < m.nv; v++)
                xy[2 * v] = m.xyz[3 * v], xy[2 * v + 1] = m.xyz[3 * v + 1];
            CHECK_MSG(synth_isometry_error(&m, xy) > 0.1, "%s", *n);
            trs_mfree(xy);
        }
        synth_mesh_free(&m);
    }
}

TEST(ridge_unfolding_is_x_over_cos40)
{
    synth_mesh m;
    size_t v;
    double c = cos(40.0 * TRS_PI / 180.0), worst = 0, top = 0;
    CHECK_EQ_INT(synth_make("ridge", &m), TRS_OK);
    for (v = 0; v < m.nv; v++) {
        worst = fmax(worst, fabs(m.uv_exact[2 * v] - m.xyz[3 * v] / c));
        worst = fmax(worst, fabs(m.uv_exact[2 * v + 1] - m.xyz[3 * v + 1]));
        /* heights: (60 - |x|) tan 40 */
        worst = fmax(worst, fabs(m.xyz[3 * v + 2] - (60.0 - fabs(m.xyz[3 * v])) * tan(40.0 * TRS_PI / 180.0)));
        top = fmax(top, m.xyz[3 * v + 2]);
    }
    CHECK(worst < 1e-9);
    CHECK_NEAR(top, 60.0 * tan(40.0 * TRS_PI / 180.0), 1e-9);
    synth_mesh_free(&m);
}

TEST(cone_unfolding_angle_is_the_developed_sector)
{
    /* the unfolded sector angle of a cone with slope a over plan angle phi
     * is phi cos(a) for the smooth cone; the polyhedral one is within
     * the chord error, and every ring keeps its radius r / cos a */
    synth_mesh m;
    size_t v;
    double a = 35.0 * TRS_PI / 180.0, psi_max = 0, worst = 0;
    CHECK_EQ_INT(synth_make("cone", &m), TRS_OK);
    for (v = 0; v < m.nv; v++) {
        double r = hypot(m.xyz[3 * v], m.xyz[3 * v + 1]);
        double rho = hypot(m.uv_exact[2 * v], m.uv_exact[2 * v + 1]);
        worst = fmax(worst, fabs(rho - r / cos(a)));
        psi_max = fmax(psi_max, atan2(m.uv_exact[2 * v + 1], m.uv_exact[2 * v]));
    }
    CHECK(worst < 1e-9);
    CHECK_NEAR(psi_max, 120.0 * TRS_PI / 180.0 * cos(a), 1e-3);
    synth_mesh_free(&m);
}

TEST(synth_rejects_unknown_names_and_survives_allocation_failure)
{
    synth_mesh m;
    long k;
    CHECK_EQ_INT(synth_make("sphere", &m), TRS_ERR_MISUSE);
    CHECK(m.xyz == NULL && m.nv == 0);
    CHECK_EQ_INT(synth_make(NULL, &m), TRS_ERR_MISUSE);
    for (k = 0; k < 3; k++) {
        int rc;
        trs_debug_fail_alloc_after(k);
        rc = synth_make("cylinder", &m);
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(rc, TRS_ERR_NOMEM);
        CHECK(m.xyz == NULL && m.tri == NULL && m.uv_exact == NULL);
    }
    synth_mesh_free(NULL);
}

TEST(similarity_fit_recovers_a_known_transform)
{
    /* dst = s R src + t with s = 2.5, 30 degrees, t = (4e5, 3.6e6) */
    double src[2 * 50], dst[2 * 50], w[50], sim[4], back[2 * 50];
    double s = 2.5, th = 30.0 * TRS_PI / 180.0, err = 0;
    int i;
    srand(7);
    for (i = 0; i < 50; i++) {
        src[2 * i] = rand() / (double)RAND_MAX * 10.0 - 5.0;
        src[2 * i + 1] = rand() / (double)RAND_MAX * 10.0 - 5.0;
        dst[2 * i] = s * (cos(th) * src[2 * i] - sin(th) * src[2 * i + 1]) + 4e5;
        dst[2 * i + 1] = s * (sin(th) * src[2 * i] + cos(th) * src[2 * i + 1]) + 3.6e6;
        w[i] = 1.0 + (i % 3);
    }
    CHECK_EQ_INT(compare_fit_similarity(50, src, dst, w, sim), 0);
    /* dst near 3.6e6 m: relative precision about 1e-12 of the scale */
    CHECK_NEAR(hypot(sim[0], sim[1]), s, 1e-9);
    CHECK_NEAR(atan2(sim[1], sim[0]), th, 1e-9);
    CHECK_NEAR(sim[2], 4e5, 1e-6);
    CHECK_NEAR(sim[3], 3.6e6, 1e-6);
    compare_apply_similarity(sim, 50, src, back);
    for (i = 0; i < 100; i++)
        err = fmax(err, fabs(back[i] - dst[i]));
    CHECK(err < 1e-6);
}

TEST(similarity_fit_never_reflects)
{
    /* a mirrored copy cannot be matched by a rotation: the best proper
     * similarity leaves a residual (here the fit collapses to scale 0 for
     * a symmetric point set) and its determinant is never negative */
    double src[8] = {1, 0, 0, 1, -1, 0, 0, -1}, dst[8], sim[4];
    int i;
    for (i = 0; i < 4; i++)
        dst[2 * i] = src[2 * i], dst[2 * i + 1] = -src[2 * i + 1];
    CHECK_EQ_INT(compare_fit_similarity(4, src, dst, NULL, sim), 0);
    CHECK(sim[0] * sim[0] + sim[1] * sim[1] >= 0); /* det of [[a,-b],[b,a]] */
    CHECK_NEAR(hypot(sim[0], sim[1]), 0.0, 1e-12);
    /* all source points equal: a translation */
    {
        double one[4] = {2, 3, 2, 3}, d2[4] = {5, 5, 7, 7}, sm[4];
        CHECK_EQ_INT(compare_fit_similarity(2, one, d2, NULL, sm), -1);
        CHECK_NEAR(sm[0], 1, 0);
        CHECK_NEAR(sm[2], 4, 1e-12);
        CHECK_NEAR(sm[3], 3, 1e-12);
    }
}

/* The one stretch colour scale (public: trs_stretch_colour), against the
 * values the README documents. */
static const double DOC_STOPS[7] = {1.00, 1.02, 1.05, 1.10, 1.25, 1.50, 2.00};
static const uint8_t DOC_RGB[7][3] = {{49, 54, 149},  {69, 117, 180}, {116, 173, 209},
                                      {254, 224, 144}, {253, 174, 97}, {244, 109, 67},
                                      {165, 0, 38}};

TEST(colour_scale_hits_its_stops_and_clamps)
{
    uint8_t c[3], inv[3];
    int i, k;
    CHECK_EQ_INT(TRS_STRETCH_STOPS, 7);
    for (i = 0; i < TRS_STRETCH_STOPS; i++) {
        uint8_t sc[3];
        CHECK_NEAR(trs_stretch_scale_stop(i, sc), DOC_STOPS[i], 0);
        cmp_scale_colour(DOC_STOPS[i], c);
        for (k = 0; k < 3; k++) {
            CHECK_EQ_INT(c[k], DOC_RGB[i][k]);
            CHECK_EQ_INT(sc[k], DOC_RGB[i][k]);
        }
    }
    CHECK(isnan(trs_stretch_scale_stop(-1, NULL)) && isnan(trs_stretch_scale_stop(7, NULL)));
    for (i = 0; i + 1 < TRS_STRETCH_STOPS; i++) {
        trs_stretch_colour(0.5 * (DOC_STOPS[i] + DOC_STOPS[i + 1]), c);
        for (k = 0; k < 3; k++)
            CHECK(abs((int)c[k] - (int)lround(0.5 * (DOC_RGB[i][k] + DOC_RGB[i + 1][k]))) <= 1);
    }
    trs_stretch_colour(0.5, c);
    CHECK(c[0] == DOC_RGB[0][0] && c[2] == DOC_RGB[0][2]);
    trs_stretch_colour(1e9, c);
    CHECK(c[0] == DOC_RGB[6][0] && c[1] == DOC_RGB[6][1]);
    trs_stretch_invalid_colour(inv);
    CHECK(inv[0] == 0 && inv[1] == 0 && inv[2] == 0);
    trs_stretch_colour(NAN, c);
    CHECK(c[0] == inv[0] && c[1] == inv[1]);
    trs_stretch_colour(INFINITY, c);
    CHECK(c[2] == inv[2]);
}

/* Labels: two stretch figures that differ must read differently (the old
 * "%.3f" labels read "1.000" for both 1.0001 and 1.0004, and "1.018" for
 * 1.01770 and 1.01771); equal figures read the same; each string is the
 * value to its printed precision. */
TEST(labels_separate_figures_that_differ)
{
    static const double pairs[][2] = {{1.0001, 1.0004},   {1.01770, 1.01771}, {1.0, 1.00001},
                                      {1.5, 1.50001},     {1 + 3e-14, 1.0177}, {1.25, 1.25},
                                      {1.000000001, 1.000000002}};
    size_t i;
    char a[64], b[64];
    for (i = 0; i < sizeof pairs / sizeof pairs[0]; i++) {
        double x = pairs[i][0], y = pairs[i][1], va, vb;
        cmp_fmt_pair(x, y, a, b, sizeof a);
        if (x != y)
            CHECK(strcmp(a, b) != 0);
        else
            CHECK(strcmp(a, b) == 0);
        CHECK(sscanf(a, "1 + %lf", &va) == 1);
        CHECK(sscanf(b, "1 + %lf", &vb) == 1);
        CHECK_NEAR(1.0 + va, x, 1e-3 * fabs(x - 1.0) + 1e-15);
        CHECK_NEAR(1.0 + vb, y, 1e-3 * fabs(y - 1.0) + 1e-15);
    }
    cmp_fmt_pair(NAN, 1.5, a, b, sizeof a);
    CHECK(strcmp(a, "n/a") == 0);
}

TEST(font_draws_every_label_character)
{
    const char *chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 .,:;-+=()/%<>?!_[]'*#|^~";
    const char *q = glyph('?');
    const char *p;
    for (p = chars; *p; p++) {
        const char *g = glyph(*p);
        CHECK(strlen(g) == 35);
        if (*p != '?')
            CHECK_MSG(g != q, "no glyph for '%c'", *p);
    }
    CHECK(glyph('a') == glyph('A'));
    CHECK(glyph('\x01') == q);
    CHECK_EQ_INT(cmp_text_width(2, "L2 = 1.00"), 9 * 12);
}

TEST(canvas_text_and_compositing)
{
    cmp_canvas c;
    const uint8_t white[3] = {255, 255, 255}, red[3] = {200, 0, 0};
    uint8_t rgba[2 * 1 * 4] = {10, 20, 30, 255, 10, 20, 30, 0};
    int x, y, ink = 0;
    CHECK_EQ_INT(cmp_canvas_init(&c, 40, 20, white), TRS_OK);
    CHECK_EQ_INT(cmp_text(&c, 1, 1, 1, "I", red), 6);
    for (y = 0; y < 20; y++)
        for (x = 0; x < 40; x++)
            ink += c.rgb[3 * (y * 40 + x)] == 200;
    /* 'I' has 3 + 5 + 3 = 11 dots */
    CHECK_EQ_INT(ink, 11);
    cmp_blit_rgba(&c, 30, 10, 2, 1, rgba, 0, white);
    CHECK(c.rgb[3 * (10 * 40 + 30)] == 10 && c.rgb[3 * (10 * 40 + 30) + 2] == 30);
    CHECK(c.rgb[3 * (10 * 40 + 31)] == 255); /* alpha 0: the background */
    cmp_fill_rect(&c, -5, -5, 100, 100, red); /* clipped, no overrun */
    CHECK(c.rgb[3 * (19 * 40 + 39)] == 200);
    cmp_canvas_free(&c);
    CHECK(c.rgb == NULL);
    CHECK_EQ_INT(cmp_canvas_init(&c, 0, 5, white), TRS_ERR_MISUSE);
    trs_debug_fail_alloc_after(0);
    CHECK_EQ_INT(cmp_canvas_init(&c, 8, 8, white), TRS_ERR_NOMEM);
    trs_debug_fail_alloc_after(-1);
}

TEST(legend_fits_and_paints_the_scale)
{
    cmp_canvas c;
    const uint8_t white[3] = {255, 255, 255};
    int h = cmp_legend_height(2), x, found = 0;
    CHECK(h > 0);
    CHECK_EQ_INT(cmp_canvas_init(&c, 800, h, white), TRS_OK);
    cmp_legend(&c, 0, 0, 800, 2);
    /* the bar row holds the first and the last colour of the scale */
    for (x = 0; x < 800; x++) {
        const uint8_t *p = c.rgb + 3 * (size_t)(30 * 800 + x);
        if (p[0] == DOC_RGB[0][0] && p[1] == DOC_RGB[0][1] && p[2] == DOC_RGB[0][2])
            found |= 1;
        if (p[0] == DOC_RGB[6][0] && p[1] == DOC_RGB[6][1])
            found |= 2;
    }
    CHECK_EQ_INT(found, 3);
    cmp_canvas_free(&c);
}

/* The comparison stage (trs_compare_run) on the ridge, whose figures are
 * analytic: projection's L2 = sqrt((1/cos 40 + cos 40) / 2) after area
 * scaling, Linf = sqrt(1/cos 40); flattening isometric; the source data is
 * the mesh itself (steepest facet 40 degrees), so nothing is flagged. */
static trs_scene *ridge_scene(trs_ctx *ctx, synth_mesh *m, int both)
{
    trs_scene *s = NULL;
    trs_flatten_opts fo;
    CHECK_EQ_INT(synth_make("ridge", m), TRS_OK);
    CHECK_EQ_INT(trs_scene_create_from_mesh(ctx, m->nv, m->xyz, m->nt, m->tri, NULL, &s), TRS_OK);
    trs_flatten_opts_init(&fo);
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &fo, NULL, NULL), TRS_OK);
    if (both) {
        fo.method = TRS_MAP_PROJECTION;
        CHECK_EQ_INT(trs_scene_flatten(ctx, s, &fo, NULL, NULL), TRS_OK);
    }
    return s;
}

TEST(compare_stage_on_the_ridge_is_analytic)
{
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_compare *c = NULL;
    trs_compare_summary sum;
    trs_compare_parcel p;
    synth_mesh m;
    const double c40 = cos(40.0 * TRS_PI / 180.0);
    const double *l2;
    const uint8_t *steep;
    size_t n, t;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = ridge_scene(ctx, &m, 1);
    CHECK_EQ_INT(trs_compare_run(ctx, s, NULL, &c), TRS_OK);
    CHECK_EQ_INT(trs_compare_get_summary(ctx, c, &sum), TRS_OK);
    CHECK_EQ_INT((int)trs_compare_parcel_count(c), 1);
    CHECK_EQ_INT(trs_compare_get_parcel(ctx, c, 0, &p), TRS_OK);
    CHECK_NEAR(p.method[TRS_MAP_PROJECTION].l2_stretch, sqrt(0.5 * (1.0 / c40 + c40)), 1e-9);
    CHECK_NEAR(p.method[TRS_MAP_PROJECTION].linf_stretch, sqrt(1.0 / c40), 1e-9);
    CHECK_NEAR(p.method[TRS_MAP_FLATTEN].l2_stretch, 1.0, 1e-9);
    CHECK_NEAR(p.mean_slope_deg, 40.0, 1e-9);
    CHECK_NEAR(p.max_slope_deg, 40.0, 1e-9);
    CHECK_NEAR(sum.source_max_slope_deg, 40.0, 1e-9);
    CHECK_EQ_INT((int)p.steep_triangles, 0);
    CHECK_EQ_INT(p.artefact, 0);
    CHECK_EQ_INT((int)p.vertices, (int)m.nv);
    CHECK_EQ_INT((int)p.triangles, (int)m.nt);
    CHECK_EQ_INT(p.l2_winner, TRS_WIN_FLATTEN);
    CHECK_EQ_INT(p.linf_winner, TRS_WIN_FLATTEN);
    CHECK_EQ_INT((int)sum.parcels, 1);
    CHECK_EQ_INT((int)sum.artefact_parcels, 0);
    CHECK_EQ_INT((int)sum.l2_clean.flatten, 1);
    CHECK_EQ_INT(sum.l2_verdict, TRS_WIN_FLATTEN);
    CHECK_EQ_INT(sum.linf_verdict, TRS_WIN_FLATTEN);
    CHECK_NEAR(sum.clean[1].median_l2, p.method[1].l2_stretch, 0);
    CHECK_NEAR(sum.all[1].total.l2_stretch, p.method[1].l2_stretch, 1e-12);
    CHECK(isnan(sum.artefact[1].total.l2_stretch));
    l2 = trs_compare_triangle_l2(c, TRS_MAP_PROJECTION, &n);
    steep = trs_compare_triangle_steep(c, NULL);
    CHECK(l2 != NULL && steep != NULL && n == m.nt);
    for (t = 0; t < n; t++) {
        CHECK_NEAR(l2[t], sqrt(0.5 * (1.0 / c40 + c40)), 1e-9);
        CHECK_EQ_INT(steep[t], 0);
    }
    CHECK(trs_compare_triangle_l2(c, 7, &n) == NULL);
    CHECK_EQ_INT(trs_compare_get_parcel(ctx, c, 1, &p), TRS_ERR_MISUSE);
    /* a margin of 0 still flags nothing: no TIN triangle is steeper than the mesh */
    {
        trs_compare_opts o;
        trs_compare *c2 = NULL;
        trs_compare_opts_init(&o);
        o.steep_margin_deg = 0;
        CHECK_EQ_INT(trs_compare_run(ctx, s, &o, &c2), TRS_OK);
        CHECK_EQ_INT(trs_compare_get_summary(ctx, c2, &sum), TRS_OK);
        CHECK_EQ_INT((int)sum.artefact_parcels, 0);
        trs_compare_destroy(c2);
        o.tie_tolerance = 2;
        CHECK_EQ_INT(trs_compare_run(ctx, s, &o, &c2), TRS_ERR_MISUSE);
        CHECK(c2 == NULL);
    }
    trs_compare_destroy(c);
    trs_compare_destroy(NULL);
    trs_scene_destroy(s);
    synth_mesh_free(&m);
    trs_ctx_destroy(ctx);
}

TEST(compare_stage_needs_both_mappings_and_survives_allocation_failure)
{
    trs_ctx *ctx = NULL;
    trs_scene *s;
    trs_compare *c = (trs_compare *)&c;
    synth_mesh m;
    long k, nalloc;
    int rc;
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = ridge_scene(ctx, &m, 0);
    CHECK_EQ_INT(trs_compare_run(ctx, s, NULL, &c), TRS_ERR_MISUSE);
    CHECK(c == NULL);
    CHECK(strstr(trs_ctx_errmsg(ctx), "both mappings") != NULL);
    CHECK_EQ_INT(trs_compare_run(ctx, NULL, NULL, &c), TRS_ERR_MISUSE);
    trs_scene_destroy(s);
    synth_mesh_free(&m);
    s = ridge_scene(ctx, &m, 1);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(trs_compare_run(ctx, s, NULL, &c), TRS_OK);
    nalloc = trs_debug_fail_alloc_after(-1);
    trs_compare_destroy(c);
    CHECK(nalloc > 0);
    for (k = 0; k < nalloc; k++) {
        trs_debug_fail_alloc_after(k);
        rc = trs_compare_run(ctx, s, NULL, &c);
        trs_debug_fail_alloc_after(-1);
        CHECK_EQ_INT(rc, TRS_ERR_NOMEM);
        CHECK(c == NULL);
    }
    trs_scene_destroy(s);
    synth_mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* The public face of the generator: the same surfaces, names listed, an
 * unknown name refused with the names in the message. */
TEST(public_synth_surfaces_are_the_generators)
{
    trs_ctx *ctx = NULL;
    trs_synth_surface s;
    synth_mesh m;
    size_t i;
    double sim[4], src[4] = {0, 0, 1, 0}, dst[4] = {5, 5, 5, 7}, back[4];
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    for (i = 0; trs_synth_name(i); i++) {
        CHECK(strcmp(trs_synth_name(i), synth_names[i]) == 0);
        CHECK_EQ_INT(trs_synth_make(ctx, trs_synth_name(i), &s), TRS_OK);
        CHECK_EQ_INT(synth_make(synth_names[i], &m), TRS_OK);
        CHECK(s.nv == m.nv && s.nt == m.nt && !strcmp(s.name, m.name));
        CHECK(!memcmp(s.xyz, m.xyz, 3 * s.nv * sizeof(double)));
        CHECK(synth_isometry_error(&s, s.uv_exact) < 1e-12);
        trs_synth_free(&s);
        synth_mesh_free(&m);
    }
    CHECK_EQ_INT((int)i, 4);
    CHECK_EQ_INT(trs_synth_make(ctx, "sphere", &s), TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "sphere") && strstr(trs_ctx_errmsg(ctx), "cylinder"));
    CHECK(s.xyz == NULL);
    trs_synth_free(NULL);
    /* (0,0)->(5,5), (1,0)->(5,7): scale 2, rotation +90 degrees */
    CHECK_EQ_INT(trs_fit_similarity(2, src, dst, NULL, sim), 0);
    CHECK_NEAR(hypot(sim[0], sim[1]), 2.0, 1e-12);
    CHECK_NEAR(atan2(sim[1], sim[0]), 0.5 * TRS_PI, 1e-12);
    trs_apply_similarity(sim, 2, src, back);
    for (i = 0; i < 4; i++)
        CHECK_NEAR(back[i], dst[i], 1e-12);
    trs_ctx_destroy(ctx);
}

/* The alignment stage: a reference given in any similarity frame (here the
 * exact unfolding rotated by 30 degrees, scaled by 3 and moved) comes out
 * in metres from (0, 0); the flattening, isometric on the ridge, aligns
 * onto it to rounding, the projection does not. */
TEST(alignment_stage_normalises_the_reference_and_aligns_the_maps)
{
    trs_ctx *ctx = NULL;
    trs_scene *s;
    synth_mesh m;
    trs_uv_view fv, pv;
    size_t t, k, nsurf = 0;
    double *ref, *al[2], sim[8], lo[2] = {INFINITY, INFINITY}, auv = 0, a3 = 0, err[2] = {0, 0};
    const double *uv[2];
    const double ca = cos(30.0 * TRS_PI / 180.0), sa = sin(30.0 * TRS_PI / 180.0);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = ridge_scene(ctx, &m, 1);
    ref = trs_mallocarray(6 * m.nt, sizeof(double));
    al[0] = trs_mallocarray(6 * m.nt, sizeof(double));
    al[1] = trs_mallocarray(6 * m.nt, sizeof(double));
    CHECK(ref && al[0] && al[1]);
    for (t = 0; t < m.nt; t++)
        for (k = 0; k < 3; k++) {
            const double *q = m.uv_exact + 2 * (size_t)m.tri[3 * t + k];
            ref[6 * t + 2 * k] = 3.0 * (ca * q[0] - sa * q[1]) + 1234.5;
            ref[6 * t + 2 * k + 1] = 3.0 * (sa * q[0] + ca * q[1]) - 77.0;
        }
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_FLATTEN, &fv), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_PROJECTION, &pv), TRS_OK);
    uv[0] = fv.uv, uv[1] = pv.uv;
    CHECK_EQ_INT(trs_compare_align(ctx, s, ref, 2, uv, al, sim, &nsurf), TRS_OK);
    CHECK_EQ_INT((int)nsurf, 1);
    for (t = 0; t < m.nt; t++) {
        const double *g = ref + 6 * t;
        const int32_t *v = m.tri + 3 * t;
        double e1[3], e2[3], cr[3];
        for (k = 0; k < 3; k++) {
            lo[0] = fmin(lo[0], g[2 * k]), lo[1] = fmin(lo[1], g[2 * k + 1]);
            e1[k] = m.xyz[3 * v[1] + k] - m.xyz[3 * v[0] + k];
            e2[k] = m.xyz[3 * v[2] + k] - m.xyz[3 * v[0] + k];
        }
        cr[0] = e1[1] * e2[2] - e1[2] * e2[1], cr[1] = e1[2] * e2[0] - e1[0] * e2[2];
        cr[2] = e1[0] * e2[1] - e1[1] * e2[0];
        a3 += 0.5 * sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
        auv += 0.5 * fabs((g[2] - g[0]) * (g[5] - g[1]) - (g[4] - g[0]) * (g[3] - g[1]));
        for (k = 0; k < 6; k++) {
            err[0] = fmax(err[0], fabs(al[0][6 * t + k] - g[k]));
            err[1] = fmax(err[1], fabs(al[1][6 * t + k] - g[k]));
        }
    }
    CHECK_NEAR(lo[0], 0, 1e-9);
    CHECK_NEAR(lo[1], 0, 1e-9);
    CHECK_NEAR(auv / a3, 1.0, 1e-9);
    CHECK(err[0] < 1e-6);
    CHECK(err[1] > 1.0); /* projection: compressed across the 40-degree faces */
    CHECK(hypot(sim[0], sim[1]) > 100); /* FIT uv: [0, 1] over a ~157 m side */
    CHECK_EQ_INT(trs_compare_align(ctx, s, NULL, 2, uv, al, sim, NULL), TRS_ERR_MISUSE);
    trs_free(ref), trs_free(al[0]), trs_free(al[1]);
    trs_scene_destroy(s);
    synth_mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* One SNR view: the figure is the formula over the returned renders
 * (recomputed here from the RGBA buffers: Rec. 709 luma, pixels the
 * reference covers fully), the isometric flattening is orders of magnitude
 * closer to the exact unfolding than the projection, and the per-parcel
 * sums add up to the view's. */
TEST(snr_view_is_the_formula_over_its_renders)
{
    trs_ctx *ctx = NULL;
    trs_scene *s;
    synth_mesh m;
    trs_uv_view fv, pv;
    trs_snr_view v;
    size_t t, k, i, px = 0, ppx[1] = {0}, npx;
    double *ref, *al[2], snr[2], sums[3] = {0, 0, 0};
    const double *uv[2];
    int ident[2], mth;
    uint8_t *tex, *im[3];
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    s = ridge_scene(ctx, &m, 1);
    ref = trs_mallocarray(6 * m.nt, sizeof(double));
    al[0] = trs_mallocarray(6 * m.nt, sizeof(double));
    al[1] = trs_mallocarray(6 * m.nt, sizeof(double));
    tex = trs_mallocarray(64 * 64, 4);
    memset(&v, 0, sizeof v);
    v.width = 160, v.height = 120, v.spp = 1;
    npx = (size_t)v.width * v.height;
    for (k = 0; k < 3; k++)
        im[k] = trs_mallocarray(npx, 4);
    CHECK(ref && al[0] && al[1] && tex && im[0] && im[1] && im[2]);
    for (i = 0; i < 64 * 64; i++) {
        uint8_t g = (uint8_t)((((i % 64) / 8 + (i / 64) / 8) & 1) ? 200 : 40);
        tex[4 * i] = g, tex[4 * i + 1] = (uint8_t)(255 - g), tex[4 * i + 2] = (uint8_t)(i % 251),
        tex[4 * i + 3] = 255;
    }
    v.texture = tex, v.tex_w = 64, v.tex_h = 64;
    for (t = 0; t < m.nt; t++)
        for (k = 0; k < 3; k++) {
            ref[6 * t + 2 * k] = m.uv_exact[2 * (size_t)m.tri[3 * t + k]];
            ref[6 * t + 2 * k + 1] = m.uv_exact[2 * (size_t)m.tri[3 * t + k] + 1];
        }
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_FLATTEN, &fv), TRS_OK);
    CHECK_EQ_INT(trs_scene_get_uv(ctx, s, TRS_MAP_PROJECTION, &pv), TRS_OK);
    uv[0] = fv.uv, uv[1] = pv.uv;
    CHECK_EQ_INT(trs_compare_align(ctx, s, ref, 2, uv, al, NULL, NULL), TRS_OK);
    CHECK_EQ_INT(trs_camera_default(ctx, s, (double)v.width / v.height, &v.camera), TRS_OK);
    CHECK_EQ_INT(trs_compare_snr(ctx, s, &v, ref, 2, (const double *const *)al, snr, ident, &px,
                                 sums, ppx, im),
                 TRS_OK);
    CHECK(px > npx / 10);
    CHECK_EQ_INT((int)ppx[0], (int)px);
    CHECK(snr[0] > 100.0 * snr[1]);
    CHECK(snr[1] > 1.0 && snr[1] < 50.0);
    for (mth = 0; mth < 2; mth++) {
        double num = 0, den = 0;
        size_t cnt = 0;
        for (i = 0; i < npx; i++) {
            const uint8_t *a = im[0] + 4 * i, *b = im[1 + mth] + 4 * i;
            double ya = 0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2];
            double yb = 0.2126 * b[0] + 0.7152 * b[1] + 0.0722 * b[2];
            if (a[3] != 255)
                continue;
            cnt++;
            num += ya * ya;
            den += (ya - yb) * (ya - yb);
        }
        CHECK_EQ_INT((int)cnt, (int)px);
        CHECK_NEAR(sums[0], num, 1e-6 * num);
        CHECK_NEAR(sums[1 + mth], den, 1e-6 * den + 1e-9);
        if (den > 0) {
            CHECK_EQ_INT(ident[mth], 0);
            CHECK_NEAR(snr[mth], sqrt(num / den), 1e-9 * snr[mth]);
        } else {
            CHECK_EQ_INT(ident[mth], 1);
            CHECK_NEAR(snr[mth], sqrt(num), 1e-9 * snr[mth]);
        }
    }
    v.tex_w = 0;
    CHECK_EQ_INT(trs_compare_snr(ctx, s, &v, ref, 2, (const double *const *)al, snr, ident, NULL,
                                 NULL, NULL, NULL),
                 TRS_ERR_MISUSE);
    for (k = 0; k < 3; k++)
        trs_free(im[k]);
    trs_free(tex), trs_free(ref), trs_free(al[0]), trs_free(al[1]);
    trs_scene_destroy(s);
    synth_mesh_free(&m);
    trs_ctx_destroy(ctx);
}

/* The SNR protocol's rules in the library (issue 14 item 1): on the ridge
 * the exact reference is the surface's own unfolding (L2 exactly 1, so it
 * counts), the one parcel is the steepest, the close-up looks at the area
 * centroid at tilt 55; misuse is refused by name. */
TEST(snr_rules_reference_pool_and_close_up_on_the_ridge)
{
    trs_ctx *ctx = NULL;
    trs_scene *s = NULL;
    trs_compare *c = NULL;
    trs_synth_surface ridge, cone;
    trs_flatten_opts fo;
    trs_camera cam;
    trs_snr_pool pool;
    double *ref, l2 = 0, pl2[1] = {0}, cen[3] = {0, 0, 0}, w = 0, sums[3] = {400, 4, 0};
    double vs[2] = {9.5, 3.25}, d[3];
    int vi[2] = {0, 0}, ok = 0, k;
    size_t t, px[1] = {77};
    memset(&ridge, 0, sizeof ridge);
    memset(&cone, 0, sizeof cone);
    CHECK_EQ_INT(trs_ctx_create(&ctx), TRS_OK);
    CHECK_EQ_INT(trs_synth_make(ctx, "ridge", &ridge), TRS_OK);
    CHECK_EQ_INT(trs_synth_make(ctx, "cone", &cone), TRS_OK);
    CHECK_EQ_INT(trs_scene_create_from_mesh(ctx, ridge.nv, ridge.xyz, ridge.nt, ridge.tri, NULL, &s),
                 TRS_OK);
    trs_flatten_opts_init(&fo);
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &fo, NULL, NULL), TRS_OK);
    fo.method = TRS_MAP_PROJECTION;
    CHECK_EQ_INT(trs_scene_flatten(ctx, s, &fo, NULL, NULL), TRS_OK);
    ref = calloc(6 * ridge.nt, sizeof *ref);
    CHECK(ref != NULL);
    CHECK_EQ_INT(trs_compare_reference(ctx, s, &ridge, -1, NULL, NULL, ref, &l2, pl2), TRS_OK);
    for (t = 0; t < ridge.nt; t++)
        for (k = 0; k < 3; k++) {
            int32_t v = ridge.tri[3 * t + (size_t)k];
            CHECK_NEAR(ref[6 * t + 2 * (size_t)k], ridge.uv_exact[2 * (size_t)v], 0);
            CHECK_NEAR(ref[6 * t + 2 * (size_t)k + 1], ridge.uv_exact[2 * (size_t)v + 1], 0);
        }
    CHECK_NEAR(l2, 1.0, 1e-12);
    CHECK_NEAR(pl2[0], 1.0, 1e-12);
    /* another surface is not this scene's mesh */
    CHECK_EQ_INT(trs_compare_reference(ctx, s, &cone, -1, NULL, NULL, ref, &l2, pl2),
                 TRS_ERR_MISUSE);
    CHECK(strstr(trs_ctx_errmsg(ctx), "cone") != NULL);
    CHECK_EQ_INT(trs_compare_reference(ctx, s, &ridge, -1, NULL, NULL, NULL, NULL, NULL),
                 TRS_ERR_MISUSE);
    CHECK_EQ_INT(trs_compare_run(ctx, s, NULL, &c), TRS_OK);
    CHECK_EQ_INT(trs_compare_snr_counts(c, 0, NULL), 1);
    /* a per-parcel reference counts only when finite and below both methods */
    pl2[0] = 0.5;
    CHECK_EQ_INT(trs_compare_snr_counts(c, 0, pl2), 1);
    pl2[0] = 1e9;
    CHECK_EQ_INT(trs_compare_snr_counts(c, 0, pl2), 0);
    pl2[0] = NAN;
    CHECK_EQ_INT(trs_compare_snr_counts(c, 0, pl2), 0);
    CHECK_EQ_INT(trs_compare_snr_counts(c, 1, NULL), 0);
    CHECK_EQ_INT(trs_compare_snr_counts(NULL, 0, NULL), 0);
    CHECK_EQ_INT((int)trs_compare_steepest_parcel(c), 0);
    /* pooling: one parcel, no steep quarter (n = 1); projection identical */
    pl2[0] = 0.5;
    CHECK_EQ_INT(trs_compare_snr_pool(ctx, c, pl2, sums, px, vs, vi, 123, &pool), TRS_OK);
    CHECK_EQ_INT((int)pool.parcels, 1);
    CHECK_EQ_INT((int)pool.pixels, 77);
    CHECK_NEAR(pool.snr[0], 10.0, 1e-12); /* sqrt(400 / 4) */
    CHECK_NEAR(pool.snr[1], 20.0, 1e-12); /* identical: the bound sqrt(400) */
    CHECK_EQ_INT(pool.identical[0], 0);
    CHECK_EQ_INT(pool.identical[1], 1);
    CHECK_EQ_INT((int)pool.steep_quarter, 0);
    CHECK(isnan(pool.snr_steep[0]) && isnan(pool.snr_steep[1]));
    CHECK_EQ_INT(trs_compare_snr_pool(ctx, c, NULL, sums, px, vs, vi, 123, &pool), TRS_OK);
    CHECK_EQ_INT((int)pool.pixels, 123);
    CHECK_NEAR(pool.snr[0], 9.5, 0);
    CHECK_NEAR(pool.snr[1], 3.25, 0);
    CHECK_EQ_INT(trs_compare_snr_pool(ctx, c, NULL, NULL, px, vs, vi, 123, &pool),
                 TRS_ERR_MISUSE);
    /* the close-up camera: looks at the area centroid, tilt 55, vfov 40 */
    for (t = 0; t < ridge.nt; t++) {
        const int32_t *v = ridge.tri + 3 * t;
        const double *a = ridge.xyz + 3 * (size_t)v[0], *b = ridge.xyz + 3 * (size_t)v[1],
                     *e = ridge.xyz + 3 * (size_t)v[2];
        double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double q[3] = {e[0] - a[0], e[1] - a[1], e[2] - a[2]};
        double n[3] = {u[1] * q[2] - u[2] * q[1], u[2] * q[0] - u[0] * q[2],
                       u[0] * q[1] - u[1] * q[0]};
        double ar = 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (k = 0; k < 3; k++)
            cen[k] += ar * (a[k] + b[k] + e[k]) / 3.0;
        w += ar;
    }
    CHECK_EQ_INT(trs_compare_parcel_camera(ctx, s, 0, 960, 640, &cam, &ok), TRS_OK);
    CHECK_EQ_INT(ok, 1);
    for (k = 0; k < 3; k++) {
        CHECK_NEAR(cam.look[k], cen[k] / w, 1e-6);
        d[k] = cam.look[k] - cam.pos[k];
    }
    CHECK_NEAR(acos(-d[2] / sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])) * 180.0 / TRS_PI, 55.0,
               1e-6);
    CHECK_NEAR(cam.vfov, 40.0, 1e-12);
    CHECK_EQ_INT(trs_compare_parcel_camera(ctx, s, 1, 960, 640, &cam, &ok), TRS_ERR_MISUSE);
    CHECK_EQ_INT(ok, 0);
    CHECK_EQ_INT(trs_compare_parcel_camera(ctx, s, 0, 0, 640, &cam, &ok), TRS_ERR_MISUSE);
    trs_compare_destroy(c);
    trs_scene_destroy(s);
    free(ref);
    trs_synth_free(&ridge);
    trs_synth_free(&cone);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    RUN(synth_surfaces_unfold_exactly_and_keep_orientation);
    RUN(ridge_unfolding_is_x_over_cos40);
    RUN(cone_unfolding_angle_is_the_developed_sector);
    RUN(synth_rejects_unknown_names_and_survives_allocation_failure);
    RUN(similarity_fit_recovers_a_known_transform);
    RUN(similarity_fit_never_reflects);
    RUN(colour_scale_hits_its_stops_and_clamps);
    RUN(labels_separate_figures_that_differ);
    RUN(public_synth_surfaces_are_the_generators);
    RUN(compare_stage_on_the_ridge_is_analytic);
    RUN(alignment_stage_normalises_the_reference_and_aligns_the_maps);
    RUN(snr_view_is_the_formula_over_its_renders);
    RUN(compare_stage_needs_both_mappings_and_survives_allocation_failure);
    RUN(font_draws_every_label_character);
    RUN(canvas_text_and_compositing);
    RUN(legend_fits_and_paints_the_scale);
    RUN(snr_rules_reference_pool_and_close_up_on_the_ridge);
    return tcheck_summary("compare");
}
