/* raycast.h - render cache (BVH, normals, mips) kept in the scene.
 * GPL-2.0-or-later. */
#ifndef TRS_RAYCAST_H
#define TRS_RAYCAST_H

#include "trs_internal.h"

struct render_cache;
void render_cache_destroy(struct render_cache *rc);

#endif
