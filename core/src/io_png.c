/* io_png.c - an 8-bit PNG writer on zlib (the PNG specification, ISO/IEC
 * 15948: signature, IHDR, IDAT, IEND; filter types 1-4 chosen per row by
 * the smallest sum of absolute signed residuals, the heuristic the
 * specification suggests).  Rows are filtered and deflated one at a time,
 * so memory is two rows and one output buffer.  The I/O edge: zlib errors
 * and file errors become TRS_ERR_IO naming the file.  GPL-2.0-or-later. */
#include "io_png.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

/** Bytes of compressed data per IDAT chunk (and of the output buffer). */
#define IO_PNG_CHUNK (256u * 1024u)

int io_png_is_png(const char *path)
{
    size_t n = path ? strlen(path) : 0;
    const char *e;
    if (n < 4)
        return 0;
    e = path + n - 4;
    return e[0] == '.' && (e[1] == 'p' || e[1] == 'P') && (e[2] == 'n' || e[2] == 'N') &&
           (e[3] == 'g' || e[3] == 'G');
}

static void be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* one chunk: length, type, data, CRC of type + data */
static int put_chunk(FILE *f, const char type[4], const unsigned char *data, uint32_t n)
{
    unsigned char hd[8], crc[4];
    uLong c = crc32(0L, Z_NULL, 0);
    be32(hd, n);
    memcpy(hd + 4, type, 4);
    c = crc32(c, hd + 4, 4);
    if (n)
        c = crc32(c, data, n);
    be32(crc, (uint32_t)c);
    return fwrite(hd, 1, 8, f) == 8 && (!n || fwrite(data, 1, n, f) == n) && fwrite(crc, 1, 4, f) == 4;
}

static int absdiff_paeth(int a, int b, int c)
{
    int p = a + b - c, pa = abs(p - a), pb = abs(p - b), pc = abs(p - c);
    return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

/* |r| of a residual read as a signed byte */
static unsigned mag(uint8_t r)
{
    return r < 128 ? r : 256u - r;
}

/* The filtered row (filter byte first) into out[0 .. n]: the filter of
 * types 1 (sub), 2 (up), 4 (Paeth) whose residuals, read as signed bytes,
 * have the smallest sum of magnitudes.  @p prev: the row above (a row of
 * zeros above the first). */
static void filter_row(const uint8_t *cur, const uint8_t *prev, size_t n, int bpp, uint8_t *cand[3],
                       uint8_t *out)
{
    static const uint8_t TYPE[3] = {1, 2, 4};
    unsigned long s0 = 0, s1 = 0, s2 = 0;
    uint8_t *c0 = cand[0], *c1 = cand[1], *c2 = cand[2];
    size_t i, best = 0, nb = TRS_MIN((size_t)bpp, n);
    for (i = 0; i < nb; i++) { /* no left neighbour: Paeth predicts the row above */
        c0[i] = cur[i];
        c1[i] = c2[i] = (uint8_t)(cur[i] - prev[i]);
        s0 += mag(c0[i]);
        s1 += mag(c1[i]);
    }
    s2 = s1;
    for (; i < n; i++) {
        int a = cur[i - (size_t)bpp], b = prev[i], c = prev[i - (size_t)bpp], x = cur[i];
        c0[i] = (uint8_t)(x - a);
        c1[i] = (uint8_t)(x - b);
        c2[i] = (uint8_t)(x - absdiff_paeth(a, b, c));
        s0 += mag(c0[i]);
        s1 += mag(c1[i]);
        s2 += mag(c2[i]);
    }
    if (s1 < s0)
        best = 1;
    if (s2 < (best ? s1 : s0))
        best = 2;
    out[0] = TYPE[best];
    memcpy(out + 1, cand[best], n);
}

int io_png_write(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                 size_t row_stride, uint32_t *rows_crc)
{
    static const unsigned char SIG[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    unsigned char ihdr[13];
    uint8_t *buf = NULL, *row = NULL, *cand[3];
    size_t n, y;
    z_stream z;
    FILE *f = NULL;
    uLong crc;
    int rc = TRS_OK, zinit = 0, zr = Z_OK;
    if (w <= 0 || h <= 0 || (channels != 1 && channels != 3 && channels != 4) || !pixels)
        return trs_err(ctx, TRS_ERR_MISUSE, "cannot write image '%s': bad size %dx%dx%d", path, w, h, channels);
    n = (size_t)w * (size_t)channels;
    if (!row_stride)
        row_stride = n;
    buf = trs_malloc(IO_PNG_CHUNK);
    row = trs_calloc(5, n + 1); /* the filtered row, three candidates, a row of zeros */
    if (!buf || !row) {
        trs_mfree(buf);
        trs_mfree(row);
        return trs_err(ctx, TRS_ERR_NOMEM, "cannot write image '%s': out of memory", path);
    }
    cand[0] = row + (n + 1);
    cand[1] = cand[0] + (n + 1);
    cand[2] = cand[1] + (n + 1);
    memset(&z, 0, sizeof z);
    if (deflateInit2(&z, IO_PNG_ZLEVEL, Z_DEFLATED, 15, 8, IO_PNG_ZSTRATEGY) != Z_OK) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "cannot write image '%s': zlib cannot start (out of memory)", path);
        goto done;
    }
    zinit = 1;
    f = fopen(path, "wb");
    if (!f) {
        rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, strerror(errno));
        goto done;
    }
    be32(ihdr, (uint32_t)w);
    be32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8;                                          /* bit depth */
    ihdr[9] = channels == 1 ? 0 : channels == 3 ? 2 : 6; /* grey, RGB, RGBA */
    ihdr[10] = ihdr[11] = ihdr[12] = 0;                  /* deflate, adaptive filters, no interlace */
    if (fwrite(SIG, 1, 8, f) != 8 || !put_chunk(f, "IHDR", ihdr, 13))
        goto werr;
    z.next_out = buf;
    z.avail_out = IO_PNG_CHUNK;
    crc = crc32(0L, Z_NULL, 0);
    for (y = 0; y <= (size_t)h; y++) {
        int flush = y == (size_t)h ? Z_FINISH : Z_NO_FLUSH;
        if (y < (size_t)h) {
            const uint8_t *cur = pixels + y * row_stride, *prev = y ? cur - row_stride : cand[2] + (n + 1);
            filter_row(cur, prev, n, channels, cand, row);
            crc = crc32(crc, row, (uInt)(n + 1));
            z.next_in = row;
            z.avail_in = (uInt)(n + 1);
        } else {
            z.next_in = NULL;
            z.avail_in = 0;
        }
        do {
            zr = deflate(&z, flush);
            if (zr == Z_STREAM_ERROR) {
                rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': zlib failed", path);
                goto done;
            }
            if (z.avail_out == 0 || (flush == Z_FINISH && zr == Z_STREAM_END)) {
                if (!put_chunk(f, "IDAT", buf, (uint32_t)(IO_PNG_CHUNK - z.avail_out)))
                    goto werr;
                z.next_out = buf;
                z.avail_out = IO_PNG_CHUNK;
            }
        } while (z.avail_in > 0 || (flush == Z_FINISH && zr != Z_STREAM_END));
    }
    if (!put_chunk(f, "IEND", NULL, 0))
        goto werr;
    if (fclose(f) != 0) {
        f = NULL;
        goto werr;
    }
    f = NULL;
    if (rows_crc)
        *rows_crc = (uint32_t)crc;
    goto done;
werr:
    rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, errno ? strerror(errno) : "write error");
done:
    if (f)
        fclose(f);
    if (zinit)
        deflateEnd(&z);
    trs_mfree(buf);
    trs_mfree(row);
    return rc;
}

static uint32_t rd32(const unsigned char *p)
{
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

int io_png_verify(trs_ctx *ctx, const char *path, const char *target, int w, int h, int channels,
                  uint32_t rows_crc)
{
    FILE *f = fopen(path, "rb");
    unsigned char *file = NULL, *rows = NULL;
    long sz;
    size_t n = (size_t)w * (size_t)channels, pos = 8, y, got = 0, need = (n + 1) * (size_t)h;
    z_stream z;
    int zinit = 0, ok = 0, seen_ihdr = 0, seen_end = 0;
    const char *why = "unreadable";
    if (!f || fseek(f, 0, SEEK_END) != 0 || (sz = ftell(f)) < 8 || fseek(f, 0, SEEK_SET) != 0)
        goto done;
    file = trs_malloc((size_t)sz);
    rows = trs_malloc(need);
    if (!file || !rows) {
        if (f)
            fclose(f);
        trs_mfree(file);
        trs_mfree(rows);
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory while checking it", target);
    }
    if (fread(file, 1, (size_t)sz, f) != (size_t)sz || memcmp(file, "\x89PNG\r\n\x1a\n", 8))
        goto done;
    memset(&z, 0, sizeof z);
    if (inflateInit(&z) != Z_OK)
        goto done;
    zinit = 1;
    z.next_out = rows;
    z.avail_out = (uInt)need;
    why = "a chunk is damaged";
    while (pos + 12 <= (size_t)sz && !seen_end) {
        uint32_t len = rd32(file + pos);
        const unsigned char *typ = file + pos + 4, *data = file + pos + 8;
        if (len > (size_t)sz - pos - 12 ||
            crc32(crc32(0L, Z_NULL, 0), typ, len + 4) != rd32(file + pos + 8 + len))
            goto done;
        if (!memcmp(typ, "IHDR", 4)) {
            if (len != 13 || rd32(data) != (uint32_t)w || rd32(data + 4) != (uint32_t)h || data[8] != 8 ||
                data[9] != (channels == 1 ? 0 : channels == 3 ? 2 : 6)) {
                why = "its header is not the image's";
                goto done;
            }
            seen_ihdr = 1;
        } else if (!memcmp(typ, "IDAT", 4)) {
            int zr;
            z.next_in = (unsigned char *)(uintptr_t)data;
            z.avail_in = len;
            zr = inflate(&z, Z_NO_FLUSH);
            if (zr != Z_OK && zr != Z_STREAM_END && !(zr == Z_BUF_ERROR && z.avail_in == 0)) {
                why = "its pixel data do not inflate";
                goto done;
            }
        } else if (!memcmp(typ, "IEND", 4)) {
            seen_end = 1;
        }
        pos += 12 + len;
    }
    got = need - z.avail_out;
    if (!seen_ihdr || !seen_end || got != need) {
        why = "it is truncated";
        goto done;
    }
    why = "its pixel data differ from what was written";
    for (y = 0; y < (size_t)h; y++)
        if (rows[y * (n + 1)] > 4)
            goto done;
    if ((uint32_t)crc32(crc32(0L, Z_NULL, 0), rows, (uInt)need) != rows_crc)
        goto done;
    ok = 1;
done:
    if (f)
        fclose(f);
    if (zinit)
        inflateEnd(&z);
    trs_mfree(file);
    trs_mfree(rows);
    return ok ? TRS_OK
              : trs_err(ctx, TRS_ERR_IO, "image '%s': the written file does not read back (%s); the old file is kept",
                        target, why);
}
