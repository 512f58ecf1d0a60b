/* io_crs.c - PROJ edge: CRS description, UTM zone, transforms.
 * PLACEHOLDER: the foundation issue fills this in. GPL-2.0-or-later. */
#include "io.h"

void io_crs_ctx_release(trs_ctx *ctx) { (void)ctx; }
