/* support_wkb.h - build WKB polygons in tests. */
#ifndef SUPPORT_WKB_H
#define SUPPORT_WKB_H
#include <stddef.h>
#include <stdint.h>

typedef struct wkbbuf {
    unsigned char *p;
    size_t n, cap;
} wkbbuf;

void wkb_reset(wkbbuf *b);
void wkb_u8(wkbbuf *b, unsigned v);
void wkb_u32(wkbbuf *b, uint32_t v);
void wkb_f64(wkbbuf *b, double v);
/* Polygon from rings: nring rings, ring r has npts[r] xy points (closing
 * point added automatically). */
void wkb_polygon(wkbbuf *b, int nring, const int *npts, const double *const *xy);
void wkb_free(wkbbuf *b);
#endif
