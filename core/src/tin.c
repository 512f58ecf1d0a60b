/* tin.c - constrained Delaunay TIN (placeholder until the TIN issue lands).
 * GPL-2.0-or-later. */
#include "tin.h"

void tin_mesh_destroy(tin_mesh *m)
{
    if (!m)
        return;
    trs_mfree(m->xyz);
    trs_mfree(m->tri);
    trs_mfree(m->tri_parcel);
    trs_mfree(m->parcel_tri_start);
    trs_mfree(m);
}
