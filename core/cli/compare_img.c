/* compare_img.c - image composition for `terrascene compare`: an RGB
 * canvas, straight-alpha compositing, a built-in 5x7 bitmap font for the
 * labels, and the fixed colour scale of L2 texture stretch with its
 * legend.  GPL-2.0-or-later. */
#include "compare_lib.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---- the stretch colour scale: the library's one (trs_stretch_colour) --- */
const uint8_t CMP_COLOUR_OUTSIDE[3] = {150, 150, 150};
const uint8_t CMP_COLOUR_BACKGROUND[3] = {255, 255, 255};

void cmp_scale_colour(double l2, uint8_t rgb[3])
{
    trs_stretch_colour(l2, rgb);
}

/* Two figures near 1 (stretch) as "1 + d.dde-0x" with as many digits as it
 * takes for the two to read differently whenever they differ (up to 12
 * significant digits of x - 1): labels that separate the methods. */
void cmp_fmt_pair(double a, double b, char *sa, char *sb, size_t n)
{
    int d;
    for (d = 2; d <= 11; d++) {
        if (isfinite(a))
            snprintf(sa, n, "1 + %.*e", d, a - 1.0);
        else
            snprintf(sa, n, "n/a");
        if (isfinite(b))
            snprintf(sb, n, "1 + %.*e", d, b - 1.0);
        else
            snprintf(sb, n, "n/a");
        if (strcmp(sa, sb) || a == b)
            return;
    }
}

/* ---- canvas ---------------------------------------------------------------- */
int cmp_canvas_init(cmp_canvas *c, int w, int h, const uint8_t bg[3])
{
    size_t i, n;
    memset(c, 0, sizeof *c);
    if (w <= 0 || h <= 0)
        return TRS_ERR_MISUSE;
    n = (size_t)w * (size_t)h;
    c->rgb = trs_alloc_array(n, 3);
    if (!c->rgb)
        return TRS_ERR_NOMEM;
    c->w = w, c->h = h;
    for (i = 0; i < n; i++)
        memcpy(c->rgb + 3 * i, bg, 3);
    return TRS_OK;
}

void cmp_canvas_free(cmp_canvas *c)
{
    if (!c)
        return;
    trs_free(c->rgb);
    memset(c, 0, sizeof *c);
}

static void put(cmp_canvas *c, int x, int y, const uint8_t rgb[3])
{
    if (x < 0 || y < 0 || x >= c->w || y >= c->h)
        return;
    memcpy(c->rgb + 3 * ((size_t)y * (size_t)c->w + (size_t)x), rgb, 3);
}

void cmp_fill_rect(cmp_canvas *c, int x, int y, int w, int h, const uint8_t rgb[3])
{
    int i, j;
    for (j = 0; j < h; j++)
        for (i = 0; i < w; i++)
            put(c, x + i, y + j, rgb);
}

void cmp_blit_rgba(cmp_canvas *c, int x, int y, int w, int h, const uint8_t *rgba, size_t stride,
                   const uint8_t bg[3])
{
    int i, j, k;
    if (!stride)
        stride = 4 * (size_t)w;
    for (j = 0; j < h; j++)
        for (i = 0; i < w; i++) {
            const uint8_t *p = rgba + (size_t)j * stride + 4 * (size_t)i;
            uint8_t o[3];
            for (k = 0; k < 3; k++)
                o[k] = (uint8_t)((p[k] * p[3] + bg[k] * (255 - p[3]) + 127) / 255);
            put(c, x + i, y + j, o);
        }
}

/* ---- 5x7 bitmap font ----------------------------------------------------------
 * Each glyph: 7 rows of 5 columns, '#' = ink. */
static const struct {
    char c;
    const char *rows;
} font[] = {
    {' ', "..................................."},
    {'A', ".###.#...##...#######...##...##...#"},
    {'B', "####.#...##...#####.#...##...#####."},
    {'C', ".###.#...##....#....#....#...#.###."},
    {'D', "####.#...##...##...##...##...#####."},
    {'E', "######....#....####.#....#....#####"},
    {'F', "######....#....####.#....#....#...."},
    {'G', ".###.#...##....#.####...##...#.####"},
    {'H', "#...##...##...#######...##...##...#"},
    {'I', ".###...#....#....#....#....#...###."},
    {'J', "..###...#....#....#....#.#..#..##.."},
    {'K', "#...##..#.#.#..##...#.#..#..#.#...#"},
    {'L', "#....#....#....#....#....#....#####"},
    {'M', "#...###.###.#.##.#.##...##...##...#"},
    {'N', "#...##...###..##.#.##..###...##...#"},
    {'O', ".###.#...##...##...##...##...#.###."},
    {'P', "####.#...##...#####.#....#....#...."},
    {'Q', ".###.#...##...##...##.#.##..#..##.#"},
    {'R', "####.#...##...#####.#.#..#..#.#...#"},
    {'S', ".#####....#.....###.....#....#####."},
    {'T', "#####..#....#....#....#....#....#.."},
    {'U', "#...##...##...##...##...##...#.###."},
    {'V', "#...##...##...##...##...#.#.#...#.."},
    {'W', "#...##...##...##.#.##.#.##.#.#.#.#."},
    {'X', "#...##...#.#.#...#...#.#.#...##...#"},
    {'Y', "#...##...#.#.#...#....#....#....#.."},
    {'Z', "#####....#...#...#...#...#....#####"},
    {'0', ".###.#...##..###.#.###..##...#.###."},
    {'1', "..#...##....#....#....#....#...###."},
    {'2', ".###.#...#....#...#...#...#...#####"},
    {'3', "#####...#...#.....#.....##...#.###."},
    {'4', "...#...##..#.#.#..#.#####...#....#."},
    {'5', "######....####.....#....##...#.###."},
    {'6', "..##..#...#....####.#...##...#.###."},
    {'7', "#####....#...#...#...#....#....#..."},
    {'8', ".###.#...##...#.###.#...##...#.###."},
    {'9', ".###.#...##...#.####....#...#..##.."},
    {'.', "..........................##...##.."},
    {',', ".....................##....#...#..."},
    {':', "......##...##........##...##......."},
    {';', "......##...##........##....#...#..."},
    {'-', "...............#####..............."},
    {'+', ".......#....#..#####..#....#......."},
    {'=', "..........#####.....#####.........."},
    {'(', "...#...#...#....#....#.....#.....#."},
    {')', ".#.....#.....#....#....#...#...#..."},
    {'/', ".........#...#...#...#...#........."},
    {'%', "##...##..#...#...#...#...#..##...##"},
    {'<', "...#...#...#...#.....#.....#.....#."},
    {'>', ".#.....#.....#.....#...#...#...#..."},
    {'?', ".###.#...#....#...#...#.........#.."},
    {'!', "..#....#....#....#....#.........#.."},
    {'_', "..............................#####"},
    {'[', ".###..#....#....#....#....#....###."},
    {']', ".###....#....#....#....#....#..###."},
    {'\'', "..#....#...#......................."},
    {'*', ".......#..#.#.#.###.#.#.#..#......."},
    {'#', ".#.#..#.#.#####.#.#.#####.#.#..#.#."},
    {'|', "..#....#....#....#....#....#....#.."},
    {'^', "..#...#.#.#...#...................."},
    {'~', "...........#...#.#.#...#..........."},

};

static const char *glyph(char ch)
{
    size_t i;
    if (ch >= 'a' && ch <= 'z')
        ch = (char)(ch - 'a' + 'A');
    for (i = 0; i < sizeof font / sizeof font[0]; i++)
        if (font[i].c == ch && strlen(font[i].rows) == 35)
            return font[i].rows;
    return ".###.#...#....#...#...#.........#.."; /* '?' */
}

int cmp_text_width(int scale, const char *s)
{
    return (int)strlen(s) * 6 * scale;
}

int cmp_text(cmp_canvas *c, int x, int y, int scale, const char *s, const uint8_t rgb[3])
{
    int x0 = x;
    for (; *s; s++, x += 6 * scale) {
        const char *g = glyph(*s);
        int r, col;
        for (r = 0; r < 7; r++)
            for (col = 0; col < 5; col++)
                if (g[5 * r + col] == '#')
                    cmp_fill_rect(c, x + col * scale, y + r * scale, scale, scale, rgb);
    }
    return x - x0;
}

/* ---- legend ------------------------------------------------------------------- */
int cmp_legend_height(int scale)
{
    return 8 * scale /* title */ + 4 * scale + 14 * scale /* bar */ + 2 * scale +
           8 * scale /* ticks */ + 4 * scale + 8 * scale /* swatches */ + 4 * scale;
}

void cmp_legend(cmp_canvas *c, int x, int y, int w, int scale)
{
    static const uint8_t ink[3] = {20, 20, 20};
    int margin = 4 * scale + 2 * cmp_text_width(scale, "2.00+") / 3;
    int barw = w - 2 * margin, nseg = TRS_STRETCH_STOPS - 1, i, px;
    uint8_t invalid[3];
    int ybar = y + 12 * scale, hbar = 14 * scale, ytick = ybar + hbar + 2 * scale;
    int ysw = ytick + 12 * scale;
    char buf[32];
    cmp_text(c, x + margin, y, scale, "L2 texture stretch per triangle (1.00 = none)", ink);
    if (barw < nseg)
        return;
    for (px = 0; px < barw; px++) {
        /* equal-width segments between stops; L2 linear within each */
        double s = (px + 0.5) * nseg / barw;
        int seg = (int)s;
        uint8_t rgb[3];
        double l2;
        if (seg >= nseg)
            seg = nseg - 1;
        l2 = trs_stretch_scale_stop(seg, NULL) +
             (s - seg) * (trs_stretch_scale_stop(seg + 1, NULL) - trs_stretch_scale_stop(seg, NULL));
        cmp_scale_colour(l2, rgb);
        cmp_fill_rect(c, x + margin + px, ybar, 1, hbar, rgb);
    }
    for (i = 0; i < TRS_STRETCH_STOPS; i++) {
        int tx = x + margin + (int)lround((double)i * barw / nseg);
        int tw;
        snprintf(buf, sizeof buf, i + 1 == TRS_STRETCH_STOPS ? "%.2f+" : "%.2f",
                 trs_stretch_scale_stop(i, NULL));
        tw = cmp_text_width(scale, buf);
        cmp_fill_rect(c, tx - scale / 2, ybar + hbar, scale > 1 ? scale : 1, 2 * scale, ink);
        cmp_text(c, tx - (i + 1 == TRS_STRETCH_STOPS ? cmp_text_width(scale, "2.00") / 2 : tw / 2),
                 ytick + scale, scale, buf, ink);
    }
    px = x + margin;
    cmp_fill_rect(c, px, ysw, 8 * scale, 7 * scale, CMP_COLOUR_OUTSIDE);
    px += 10 * scale;
    px += cmp_text(c, px, ysw, scale, "outside parcels", ink) + 6 * scale;
    trs_stretch_invalid_colour(invalid);
    cmp_fill_rect(c, px, ysw, 8 * scale, 7 * scale, invalid);
    px += 10 * scale;
    cmp_text(c, px, ysw, scale, "degenerate texture triangle", ink);
}
