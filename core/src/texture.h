/* texture.h - RGBA8 images and their mipmaps, filtering (texture.c).
 * GPL-2.0-or-later. */
#ifndef TRS_TEXTURE_H
#define TRS_TEXTURE_H

#include "trs_internal.h"

/** An RGBA8 image, straight alpha, rows top to bottom, tightly packed. */
typedef struct trs_image {
    int w, h;
    uint8_t *rgba;        /* w*h*4, owned */
    void *mips;           /* texture.c: mip chain, built lazily, owned */
} trs_image;

void trs_image_clear(trs_image *img); /* frees rgba and mips, zeroes */

#endif
