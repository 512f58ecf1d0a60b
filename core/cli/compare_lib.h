/* compare_lib.h - pieces of `terrascene compare` (cmd_compare.c): image
 * composition (compare_img.c): canvas, built-in bitmap font, the labels'
 * number format, the stretch colour scale's legend.
 *
 * Plain arrays, no GDAL/PROJ/OIIO; allocation through trs_alloc_array & co
 * (the library's allocator) so the C tests (tests/c/test_compare.c, which
 * compiles compare_img.c in) can inject failures.  GPL-2.0-or-later. */
#ifndef TRS_CLI_COMPARE_LIB_H
#define TRS_CLI_COMPARE_LIB_H

#include "terrascene.h"

#include <stddef.h>
#include <stdint.h>

#define CMP_PI 3.14159265358979323846

/* The synthetic surfaces and the similarity fit are the library's
 * (trs_synth_make, trs_fit_similarity in terrascene.h). */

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
