/* raycast.c - ray casting (placeholder until the renderer issue lands).
 * GPL-2.0-or-later. */
#include "raycast.h"

void render_cache_destroy(struct render_cache *rc) { (void)rc; }
