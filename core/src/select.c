/* select.c - each parcel's texture from its dominant vegetation.
 *
 * Rule (documented in terrascene.h): the vegetation field with the largest
 * area wins; ties go to the field whose texture row comes first in the
 * texture table; a parcel whose areas are all zero or NULL gets the texture
 * of the unused type.  GPL-2.0-or-later. */
#include "select.h"

#include <math.h>
#include <string.h>

size_t select_dominant(size_t np, size_t nveg, const double *areas, const int32_t *veg_row,
                       int32_t unused_row, int32_t *out_row, int32_t *out_veg)
{
    size_t i, j, fallback = 0;
    for (i = 0; i < np; i++) {
        const double *a = areas + i * nveg;
        long best = -1;
        double besta = 0;
        for (j = 0; j < nveg; j++) {
            double v = a[j];
            if (isnan(v) || !(v > 0))
                continue;
            if (best < 0 || v > besta || (v == besta && veg_row[j] < veg_row[best])) {
                best = (long)j;
                besta = v;
            }
        }
        if (best < 0) {
            out_row[i] = unused_row;
            out_veg[i] = -1;
            fallback++;
        } else {
            out_row[i] = veg_row[best];
            out_veg[i] = (int32_t)best;
        }
    }
    return fallback;
}

static int ascii_ieq(const char *a, const char *b)
{
    for (; *a && *b; a++, b++) {
        char x = *a, y = *b;
        if (x >= 'A' && x <= 'Z')
            x = (char)(x - 'A' + 'a');
        if (y >= 'A' && y <= 'Z')
            y = (char)(y - 'A' + 'a');
        if (x != y)
            return 0;
    }
    return *a == *b;
}

int32_t select_find_row(size_t ntex, char *const *tex_veg, const char *name)
{
    size_t i;
    for (i = 0; i < ntex; i++)
        if (!strcmp(tex_veg[i], name))
            return (int32_t)i;
    for (i = 0; i < ntex; i++)
        if (ascii_ieq(tex_veg[i], name))
            return (int32_t)i;
    return -1;
}
