/* flatten.c - per-parcel texture coordinates (placeholder until the
 * flattening issue lands).  GPL-2.0-or-later. */
#include "flatten.h"

void flat_result_destroy(flat_result *r)
{
    if (!r)
        return;
    trs_mfree(r->uv);
    trs_mfree(r->tri_component);
    trs_mfree(r);
}
