/* scenefile_hash.c - SHA-256 (FIPS 180-4, "Secure Hash Standard", 2015,
 * sections 4.1.2, 4.2.2, 5.3.3 and 6.2) of a file, for the input records
 * of scene files (scenefile.c): a changed input is told from a touched one
 * by its content.  Plain C, no foreign header.  GPL-2.0-or-later. */
#include "scenefile.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

/** Bytes read from a file per step while hashing it. */
#define SF_HASH_CHUNK (1u << 20)

typedef struct sha256 {
    uint32_t h[8];
    uint64_t len;      /* bytes hashed */
    unsigned char buf[64];
    size_t nbuf;
} sha256;

static const uint32_t K[64] = {
    0x428a2f98u, 0x71374491u, 0xb5c0fbcfu, 0xe9b5dba5u, 0x3956c25bu, 0x59f111f1u, 0x923f82a4u, 0xab1c5ed5u,
    0xd807aa98u, 0x12835b01u, 0x243185beu, 0x550c7dc3u, 0x72be5d74u, 0x80deb1feu, 0x9bdc06a7u, 0xc19bf174u,
    0xe49b69c1u, 0xefbe4786u, 0x0fc19dc6u, 0x240ca1ccu, 0x2de92c6fu, 0x4a7484aau, 0x5cb0a9dcu, 0x76f988dau,
    0x983e5152u, 0xa831c66du, 0xb00327c8u, 0xbf597fc7u, 0xc6e00bf3u, 0xd5a79147u, 0x06ca6351u, 0x14292967u,
    0x27b70a85u, 0x2e1b2138u, 0x4d2c6dfcu, 0x53380d13u, 0x650a7354u, 0x766a0abbu, 0x81c2c92eu, 0x92722c85u,
    0xa2bfe8a1u, 0xa81a664bu, 0xc24b8b70u, 0xc76c51a3u, 0xd192e819u, 0xd6990624u, 0xf40e3585u, 0x106aa070u,
    0x19a4c116u, 0x1e376c08u, 0x2748774cu, 0x34b0bcb5u, 0x391c0cb3u, 0x4ed8aa4au, 0x5b9cca4fu, 0x682e6ff3u,
    0x748f82eeu, 0x78a5636fu, 0x84c87814u, 0x8cc70208u, 0x90befffau, 0xa4506cebu, 0xbef9a3f7u, 0xc67178f2u};

static uint32_t ror(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

static void sha_block(sha256 *s, const unsigned char *p)
{
    uint32_t w[64], a, b, c, d, e, f, g, h;
    int t;
    for (t = 0; t < 16; t++)
        w[t] = (uint32_t)p[4 * t] << 24 | (uint32_t)p[4 * t + 1] << 16 | (uint32_t)p[4 * t + 2] << 8 |
               (uint32_t)p[4 * t + 3];
    for (t = 16; t < 64; t++) {
        uint32_t s0 = ror(w[t - 15], 7) ^ ror(w[t - 15], 18) ^ (w[t - 15] >> 3);
        uint32_t s1 = ror(w[t - 2], 17) ^ ror(w[t - 2], 19) ^ (w[t - 2] >> 10);
        w[t] = w[t - 16] + s0 + w[t - 7] + s1;
    }
    a = s->h[0], b = s->h[1], c = s->h[2], d = s->h[3];
    e = s->h[4], f = s->h[5], g = s->h[6], h = s->h[7];
    for (t = 0; t < 64; t++) {
        uint32_t t1 = h + (ror(e, 6) ^ ror(e, 11) ^ ror(e, 25)) + ((e & f) ^ (~e & g)) + K[t] + w[t];
        uint32_t t2 = (ror(a, 2) ^ ror(a, 13) ^ ror(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
        h = g, g = f, f = e, e = d + t1;
        d = c, c = b, b = a, a = t1 + t2;
    }
    s->h[0] += a, s->h[1] += b, s->h[2] += c, s->h[3] += d;
    s->h[4] += e, s->h[5] += f, s->h[6] += g, s->h[7] += h;
}

static void sha_init(sha256 *s)
{
    static const uint32_t H0[8] = {0x6a09e667u, 0xbb67ae85u, 0x3c6ef372u, 0xa54ff53au,
                                   0x510e527fu, 0x9b05688cu, 0x1f83d9abu, 0x5be0cd19u};
    memcpy(s->h, H0, sizeof H0);
    s->len = 0;
    s->nbuf = 0;
}

static void sha_update(sha256 *s, const unsigned char *p, size_t n)
{
    s->len += n;
    if (s->nbuf) {
        size_t k = 64 - s->nbuf < n ? 64 - s->nbuf : n;
        memcpy(s->buf + s->nbuf, p, k);
        s->nbuf += k;
        p += k;
        n -= k;
        if (s->nbuf == 64) {
            sha_block(s, s->buf);
            s->nbuf = 0;
        }
    }
    for (; n >= 64; p += 64, n -= 64)
        sha_block(s, p);
    if (n) {
        memcpy(s->buf, p, n);
        s->nbuf = n;
    }
}

static void sha_final(sha256 *s, char hex[65])
{
    static const char hx[] = "0123456789abcdef";
    uint64_t bits = s->len * 8;
    unsigned char pad[72];
    size_t np = (s->nbuf < 56 ? 56 : 120) - s->nbuf, i;
    int k;
    memset(pad, 0, sizeof pad);
    pad[0] = 0x80;
    for (k = 0; k < 8; k++)
        pad[np + (size_t)k] = (unsigned char)(bits >> (56 - 8 * k));
    sha_update(s, pad, np + 8);
    for (i = 0; i < 8; i++)
        for (k = 0; k < 4; k++) {
            unsigned v = (unsigned)(s->h[i] >> (24 - 8 * k)) & 255u;
            hex[8 * i + 2 * (size_t)k] = hx[v >> 4];
            hex[8 * i + 2 * (size_t)k + 1] = hx[v & 15];
        }
    hex[64] = '\0';
}

void sf_sha256_bytes(const void *data, size_t n, char hex[65])
{
    sha256 s;
    sha_init(&s);
    sha_update(&s, data, n);
    sha_final(&s, hex);
}

int sf_sha256_file(trs_ctx *ctx, const char *path, const char *what, char hex[65])
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf;
    sha256 s;
    size_t n;
    int err = 0;
    if (!f)
        return trs_err(ctx, TRS_ERR_IO, "%s '%s': cannot read it: %s", what, path, strerror(errno));
    buf = trs_malloc(SF_HASH_CHUNK);
    if (!buf) {
        fclose(f);
        return trs_err(ctx, TRS_ERR_NOMEM, "%s '%s': out of memory", what, path);
    }
    sha_init(&s);
    while ((n = fread(buf, 1, SF_HASH_CHUNK, f)) > 0)
        sha_update(&s, buf, n);
    if (ferror(f))
        err = errno ? errno : EIO;
    fclose(f);
    trs_mfree(buf);
    if (err)
        return trs_err(ctx, TRS_ERR_IO, "%s '%s': read error: %s", what, path, strerror(err));
    sha_final(&s, hex);
    return TRS_OK;
}
