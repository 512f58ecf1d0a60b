/* compare_lib.h - pieces of `terrascene compare` (cmd_compare.c): the
 * developable test surfaces with their exact unfolding (compare_synth.c),
 * the similarity alignment of texture coordinates and per-triangle stretch
 * (compare_synth.c), and image composition: canvas, built-in bitmap font,
 * the fixed stretch colour scale and its legend (compare_img.c).
 *
 * Plain arrays, no GDAL/PROJ/OIIO; allocation through trs_alloc_array & co (the library's allocator) so
 * the C tests (tests/c/test_compare.c, which compiles these files in) can
 * inject failures.  GPL-2.0-or-later. */
#ifndef TRS_CLI_COMPARE_LIB_H
#define TRS_CLI_COMPARE_LIB_H

#include "terrascene.h"

#include <stddef.h>
#include <stdint.h>

#define CMP_PI 3.14159265358979323846

/* ---- synthetic developable surfaces (compare_synth.c) ------------------ */

/** A test surface: a height field (triangles counter-clockwise seen from
 *  above) whose exact isometric unfolding is known.  All arrays owned
 *  (synth_mesh_free). */
typedef struct synth_mesh {
    const char *name;        /* "ridge", "cylinder", "cone", "three-triangles" (static) */
    const char *description; /* one line, static */
    size_t nv, nt;
    double *xyz;             /* 3 per vertex, metres, near (0, 0) */
    int32_t *tri;            /* 3 per triangle */
    double *uv_exact;        /* 2 per vertex: the exact unfolding (metres, isometric,
                                same orientation as the surface seen from above) */
} synth_mesh;

/** Names accepted by synth_make, NULL-terminated. */
extern const char *const synth_names[];

/** Make surface @p name (one of synth_names).  Returns TRS_OK,
 *  TRS_ERR_MISUSE (unknown name), TRS_ERR_NOMEM; on failure @p out is
 *  empty. */
int synth_make(const char *name, synth_mesh *out);
void synth_mesh_free(synth_mesh *m);

/** Largest relative edge-length error of a per-vertex uv against the 3D
 *  edges (0 for an exact unfolding) -- a self-check of synth_make. */
double synth_isometry_error(const synth_mesh *m, const double *uv);

/* ---- similarity alignment ------------------------------------------------ */

/** Least-squares similarity without reflection (Umeyama 1991 restricted
 *  to proper rotations; in 2D the closed form z -> c z + t with complex
 *  c): dst ~ s R src + t.  n points of 2 doubles, optional weights w
 *  (NULL = 1).  sim receives {a, b, tx, ty} with s R = [[a, -b], [b, a]]
 *  (s = hypot(a, b), rotation atan2(b, a)).  Returns 0, or -1 when the
 *  source points are all equal (sim is then a pure translation). */
int compare_fit_similarity(size_t n, const double *src, const double *dst, const double *w,
                           double sim[4]);
/** Apply a similarity to n points of 2 doubles (in place allowed). */
void compare_apply_similarity(const double sim[4], size_t n, const double *in, double *out);

/* ---- images (compare_img.c) ------------------------------------------------ */

/** An RGB8 canvas, rows top to bottom, tightly packed. */
typedef struct cmp_canvas {
    int w, h;
    uint8_t *rgb;
} cmp_canvas;

int cmp_canvas_init(cmp_canvas *c, int w, int h, const uint8_t bg[3]); /* TRS_OK / NOMEM */
void cmp_canvas_free(cmp_canvas *c);
void cmp_fill_rect(cmp_canvas *c, int x, int y, int w, int h, const uint8_t rgb[3]);
/** Composite a straight-alpha RGBA8 image (w x h, stride bytes) over
 *  background @p bg and paste it at (x, y). */
void cmp_blit_rgba(cmp_canvas *c, int x, int y, int w, int h, const uint8_t *rgba, size_t stride,
                   const uint8_t bg[3]);
/** Draw text with the built-in 5x7 font at pixel scale @p scale (glyph cell
 *  6*scale x 8*scale; lower case drawn as upper case; unknown characters
 *  as '?').  Returns the width drawn. */
int cmp_text(cmp_canvas *c, int x, int y, int scale, const char *s, const uint8_t rgb[3]);
int cmp_text_width(int scale, const char *s);

/* The stretch colour scale is the library's (trs_stretch_colour,
 * trs_stretch_scale_stop, trs_stretch_invalid_colour in terrascene.h), the
 * same as render --shade stretch and the plugin's. */
extern const uint8_t CMP_COLOUR_OUTSIDE[3]; /* land outside every parcel */
extern const uint8_t CMP_COLOUR_BACKGROUND[3]; /* nothing hit */
/** Colour of L2 value @p l2 on the scale (trs_stretch_colour). */
void cmp_scale_colour(double l2, uint8_t rgb[3]);
/** Two figures near 1 (stretch) as "1 + d.dde-0x", with as many digits as
 *  it takes for the two strings to differ whenever the values do (up to 12
 *  significant digits of x - 1); "n/a" for a non-finite value.  sa, sb: n
 *  bytes each. */
void cmp_fmt_pair(double a, double b, char *sa, char *sb, size_t n);
/** Height of the legend strip drawn by cmp_legend at @p scale. */
int cmp_legend_height(int scale);
/** Draw the labelled legend (title, colour bar with equal-width segments
 *  between stops, tick labels) into the strip at y of width w. */
void cmp_legend(cmp_canvas *c, int x, int y, int w, int scale);

#endif
