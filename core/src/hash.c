/* hash.c - trs_hash64 (trs_internal.h): a fast 64-bit hash of a byte
 * string for integrity checks of the library's own data (the scene file's
 * stored BVH and its source arrays, the TIN builder's rebuilt points
 * triangulation); not cryptographic (the scene file's inputs are checked
 * by SHA-256, scenefile_hash.c).  GPL-2.0-or-later. */
#include "trs_internal.h"

#include <string.h>

static uint64_t mix(uint64_t h, uint64_t w)
{
    h = (h ^ (w * 0x9E3779B97F4A7C15ull)) * 0xff51afd7ed558ccdull;
    return h ^ (h >> 29);
}

uint64_t trs_hash64(uint64_t h, const void *data, size_t n)
{
    /* four lanes of 64-bit words, each mixed in with multiplies and a
     * shift (independent chains: several bytes per cycle), then the tail
     * byte by byte, then the lanes folded */
    const unsigned char *p = data;
    uint64_t l[4] = {h ^ 1, h ^ 2, h ^ 3, h ^ ((uint64_t)n * 0x9E3779B97F4A7C15ull)};
    size_t i = 0;
    int k;
    for (; i + 32 <= n; i += 32)
        for (k = 0; k < 4; k++) {
            uint64_t w;
            memcpy(&w, p + i + 8 * (size_t)k, 8);
            l[k] = mix(l[k], w);
        }
    for (; i < n; i++)
        l[0] = (l[0] ^ p[i]) * 0x100000001b3ull;
    h = mix(mix(mix(mix(0, l[0]), l[1]), l[2]), l[3]);
    h ^= h >> 33;
    h *= 0xc4ceb9fe1a85ec53ull;
    return h ^ (h >> 33);
}
