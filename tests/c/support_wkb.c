/* support_wkb.c - build WKB polygons in tests (little-endian ISO WKB). */
#include "support_wkb.h"
#include <stdlib.h>
#include <string.h>

static void put(wkbbuf *b, const void *d, size_t n)
{
    if (b->n + n > b->cap) {
        b->cap = (b->cap + n) * 2 + 64;
        b->p = realloc(b->p, b->cap);
    }
    memcpy(b->p + b->n, d, n);
    b->n += n;
}
void wkb_reset(wkbbuf *b) { b->n = 0; }
void wkb_u8(wkbbuf *b, unsigned v)
{
    unsigned char c = (unsigned char)v;
    put(b, &c, 1);
}
void wkb_u32(wkbbuf *b, uint32_t v) { put(b, &v, 4); }
void wkb_f64(wkbbuf *b, double v) { put(b, &v, 8); }
void wkb_polygon(wkbbuf *b, int nring, const int *npts, const double *const *xy)
{
    int r, i;
    wkb_u8(b, 1);
    wkb_u32(b, 3);
    wkb_u32(b, (uint32_t)nring);
    for (r = 0; r < nring; r++) {
        wkb_u32(b, (uint32_t)npts[r] + 1);
        for (i = 0; i <= npts[r]; i++) {
            int k = i % npts[r];
            wkb_f64(b, xy[r][2 * k]);
            wkb_f64(b, xy[r][2 * k + 1]);
        }
    }
}
void wkb_free(wkbbuf *b)
{
    free(b->p);
    b->p = NULL;
    b->n = b->cap = 0;
}
