/* io_png.c - an 8-bit PNG writer on zlib (the PNG specification, ISO/IEC
 * 15948: signature, IHDR, IDAT, IEND; the Paeth filter on every row:
 * filter_row says why).  The rows are cut into segments of about
 * IO_PNG_SEGMENT bytes, each filtered and deflated as an independent raw
 * deflate stream on its own thread (ending on a byte boundary,
 * Z_SYNC_FLUSH; the last one with the final block) by whichever thread
 * is free, a batch of IO_PNG_BATCH at a time, written in order behind one
 * zlib header, with the Adler-32 of the whole from the segments'
 * (adler32_combine): one valid zlib stream, as RFC 1950/1951 allow.
 * Memory is a batch's output (at most 16 MB), whatever the image's size.  The read-back check compares the re-read file's CRC-32 with the
 * bytes written.  The I/O edge: zlib errors and file errors become
 * TRS_ERR_IO naming the file.  GPL-2.0-or-later. */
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

/* The filtered row (filter byte first) into out[0 .. n]: the Paeth filter
 * (type 4) on every row.  Measured on 1280 x 800 renders (the DEM scene's,
 * the sample's) deflated as io_png_write does, it comes within 0.1-0.7 %
 * of the size of choosing per row among sub, up and Paeth by the smallest
 * sum of signed residuals (Paeth was that choice for 70-80 % of the rows;
 * always sub: +1.2-2.5 %, always up: +5-13 %; a --transparent RGBA render
 * of the sample: +3 %), for about 20 % less CPU in the write: one residual
 * per byte, no candidates, no sums, no copy.  The predictor reads
 * only unfiltered bytes, so the loop has no carried dependency.  @p prev:
 * the row above (a row of zeros above the first). */
static void filter_row(const uint8_t *cur, const uint8_t *prev, size_t n, int bpp, uint8_t *out)
{
    size_t i, nb = TRS_MIN((size_t)bpp, n);
    uint8_t *o = out + 1;
    out[0] = 4;
    for (i = 0; i < nb; i++) /* no left neighbour: Paeth predicts the row above */
        o[i] = (uint8_t)(cur[i] - prev[i]);
    for (; i < n; i++) {
        int a = cur[i - (size_t)bpp], b = prev[i], c = prev[i - (size_t)bpp];
        int pa = abs(b - c), pb = abs(a - c), pc = abs(a + b - 2 * c); /* |p - a|, |p - b|, |p - c| */
        /* branch-free selects (noisy land makes the branches unpredictable) */
        int bc = pb <= pc ? b : c, abc = pa <= pb && pa <= pc ? a : bc;
        o[i] = (uint8_t)(cur[i] - abc);
    }
}

/** Filtered bytes per deflate segment, about (a segment is whole rows). */
#define IO_PNG_SEGMENT (512u * 1024u)
/** Most deflating threads. */
#define IO_PNG_MAX_WORKERS 16
/** Segments deflated per batch (taken by whichever thread is free), then
 *  written in order: memory is a batch's output, whatever the image's size. */
#define IO_PNG_BATCH 32

/* One thread's deflate state, reused segment after segment: a raw deflate
 * stream (no zlib header or trailer) and its row buffers. */
typedef struct png_worker {
    z_stream z;
    int zinit;
    uint8_t *row; /* the filtered row, a row of zeros */
} png_worker;

/* One segment's output. */
typedef struct png_seg {
    uint8_t *out;
    size_t cap, len;
    uLong adler; /* Adler-32 of the segment's filtered rows */
    int err;
} png_seg;

typedef struct png_job {
    const uint8_t *pixels;
    size_t row_stride, n, rows_per_seg, seg0; /* seg0: the batch's first segment */
    int h, bpp;
    png_worker *wk;
    png_seg *seg;
} png_job;

/* Segments seg0 + [begin, end): rows filtered (the row above from the
 * image: the same bytes as one stream) and deflated as independent raw
 * streams ending on a byte boundary (Z_SYNC_FLUSH), the image's last
 * segment with the final block (Z_FINISH).  With Z_RLE the streams lose
 * nothing by starting afresh (matches reach one byte back only). */
static void png_segment(void *user, size_t begin, size_t end, int worker)
{
    const png_job *j = user;
    png_worker *w = &j->wk[worker];
    size_t i;
    for (i = begin; i < end; i++) {
        png_seg *s = &j->seg[i];
        size_t seg = j->seg0 + i, y0 = seg * j->rows_per_seg, y1 = TRS_MIN(y0 + j->rows_per_seg, (size_t)j->h), y;
        const uint8_t *zeros = w->row + (j->n + 1);
        int zr = Z_OK;
        s->len = 0;
        s->adler = adler32(0L, Z_NULL, 0);
        s->err = deflateReset(&w->z) != Z_OK;
        w->z.next_out = s->out;
        w->z.avail_out = (uInt)s->cap;
        for (y = y0; y < y1 && !s->err; y++) {
            const uint8_t *cur = j->pixels + y * j->row_stride, *prev = y ? cur - j->row_stride : zeros;
            int flush = y + 1 < y1 ? Z_NO_FLUSH : y1 == (size_t)j->h ? Z_FINISH : Z_SYNC_FLUSH;
            filter_row(cur, prev, j->n, j->bpp, w->row);
            s->adler = adler32(s->adler, w->row, (uInt)(j->n + 1));
            w->z.next_in = w->row;
            w->z.avail_in = (uInt)(j->n + 1);
            zr = deflate(&w->z, flush);
            /* out holds deflateBound of the segment: all of it in one call */
            if (zr == Z_STREAM_ERROR || w->z.avail_in != 0 || w->z.avail_out == 0 ||
                (flush == Z_FINISH && zr != Z_STREAM_END))
                s->err = 1;
        }
        s->len = s->cap - w->z.avail_out;
    }
}

typedef struct png_file {
    FILE *f;
    uLong crc; /* CRC-32 of every byte written */
} png_file;

static int put(png_file *pf, const void *p, size_t n)
{
    if (!n)
        return 1;
    pf->crc = crc32(pf->crc, p, (uInt)n);
    return fwrite(p, 1, n, pf->f) == n;
}

/* one chunk: length, type, data, CRC of type + data */
static int put_chunk2(png_file *pf, const char type[4], const unsigned char *data, uint32_t n)
{
    unsigned char hd[8], crc[4];
    uLong c = crc32(0L, Z_NULL, 0);
    be32(hd, n);
    memcpy(hd + 4, type, 4);
    c = crc32(c, hd + 4, 4);
    if (n)
        c = crc32(c, data, n);
    be32(crc, (uint32_t)c);
    return put(pf, hd, 8) && put(pf, data, n) && put(pf, crc, 4);
}

/* @p n bytes of zlib stream as IDAT chunks of at most IO_PNG_CHUNK */
static int put_idat(png_file *pf, const uint8_t *p, size_t n)
{
    while (n) {
        size_t k = TRS_MIN(n, (size_t)IO_PNG_CHUNK);
        if (!put_chunk2(pf, "IDAT", p, (uint32_t)k))
            return 0;
        p += k;
        n -= k;
    }
    return 1;
}

int io_png_write(trs_ctx *ctx, const char *path, int w, int h, int channels, const uint8_t *pixels,
                 size_t row_stride, uint32_t *file_crc)
{
    static const unsigned char SIG[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    /* zlib header: deflate, 32 kB window, "fastest" level, no dictionary */
    static const unsigned char ZHDR[2] = {0x78, 0x01};
    unsigned char ihdr[13], tail[4];
    png_worker wk[IO_PNG_MAX_WORKERS];
    png_seg seg[IO_PNG_BATCH];
    png_job j;
    png_file pf;
    size_t n, nseg, rows_per_seg, s0, i, nwk, nbatch, rowbytes;
    uLong adler;
    int rc = TRS_OK;
    if (w <= 0 || h <= 0 || (channels != 1 && channels != 3 && channels != 4) || !pixels)
        return trs_err(ctx, TRS_ERR_MISUSE, "cannot write image '%s': bad size %dx%dx%d", path, w, h, channels);
    n = (size_t)w * (size_t)channels;
    if (!row_stride)
        row_stride = n;
    /* segments of whole rows, about IO_PNG_SEGMENT each (at least one per
     * thread), deflated a batch at a time by whichever thread is free and
     * written in order */
    rowbytes = n + 1;
    nwk = (size_t)TRS_MAX(1, TRS_MIN(trs_ctx_nthreads(ctx), IO_PNG_MAX_WORKERS));
    if ((size_t)h * rowbytes < IO_PNG_SEGMENT / 4) /* a thumbnail: threads cost more than they save */
        nwk = 1;
    rows_per_seg = TRS_MAX((size_t)1, IO_PNG_SEGMENT / rowbytes);
    if ((size_t)h < nwk * rows_per_seg) /* a small image: one segment per thread */
        rows_per_seg = ((size_t)h + nwk - 1) / nwk;
    nseg = ((size_t)h + rows_per_seg - 1) / rows_per_seg;
    nwk = TRS_MIN(nwk, nseg);
    nbatch = TRS_MIN(nseg, (size_t)IO_PNG_BATCH);
    memset(wk, 0, sizeof wk);
    memset(seg, 0, sizeof seg);
    memset(&pf, 0, sizeof pf);
    for (i = 0; i < nwk && rc == TRS_OK; i++) {
        if (deflateInit2(&wk[i].z, IO_PNG_ZLEVEL, Z_DEFLATED, -15, 8, IO_PNG_ZSTRATEGY) != Z_OK) {
            rc = trs_err(ctx, TRS_ERR_NOMEM, "cannot write image '%s': zlib cannot start (out of memory)", path);
            break;
        }
        wk[i].zinit = 1;
        if (!(wk[i].row = trs_calloc(2, rowbytes)))
            rc = trs_err(ctx, TRS_ERR_NOMEM, "cannot write image '%s': out of memory", path);
    }
    for (i = 0; i < nbatch && rc == TRS_OK; i++) {
        seg[i].cap = (size_t)deflateBound(&wk[0].z, (uLong)(rows_per_seg * rowbytes)) + 64;
        if (!(seg[i].out = trs_malloc(seg[i].cap))) /* only what is written is touched */
            rc = trs_err(ctx, TRS_ERR_NOMEM, "cannot write image '%s': out of memory", path);
    }
    if (rc != TRS_OK)
        goto done;
    pf.crc = crc32(0L, Z_NULL, 0);
    pf.f = fopen(path, "wb");
    if (!pf.f) {
        rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, strerror(errno));
        goto done;
    }
    be32(ihdr, (uint32_t)w);
    be32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8;                                          /* bit depth */
    ihdr[9] = channels == 1 ? 0 : channels == 3 ? 2 : 6; /* grey, RGB, RGBA */
    ihdr[10] = ihdr[11] = ihdr[12] = 0;                  /* deflate, adaptive filters, no interlace */
    if (!put(&pf, SIG, 8) || !put_chunk2(&pf, "IHDR", ihdr, 13) || !put_chunk2(&pf, "IDAT", ZHDR, 2))
        goto werr;
    j.pixels = pixels;
    j.row_stride = row_stride;
    j.n = n;
    j.rows_per_seg = rows_per_seg;
    j.h = h;
    j.bpp = channels;
    j.wk = wk;
    j.seg = seg;
    adler = adler32(0L, Z_NULL, 0);
    for (s0 = 0; s0 < nseg; s0 += nbatch) {
        size_t nb = TRS_MIN(nbatch, nseg - s0);
        j.seg0 = s0;
        trs_par_for((int)TRS_MIN(nwk, nb), nb, 1, png_segment, &j);
        for (i = 0; i < nb; i++) {
            size_t y0 = (s0 + i) * rows_per_seg, y1 = TRS_MIN(y0 + rows_per_seg, (size_t)h);
            if (seg[i].err) {
                rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': zlib failed", path);
                goto done;
            }
            /* the stream's Adler-32 from the segments' (zlib's combine) */
            adler = adler32_combine(adler, seg[i].adler, (z_off_t)((y1 - y0) * rowbytes));
            if (!put_idat(&pf, seg[i].out, seg[i].len))
                goto werr;
        }
    }
    be32(tail, (uint32_t)adler);
    if (!put_chunk2(&pf, "IDAT", tail, 4) || !put_chunk2(&pf, "IEND", NULL, 0))
        goto werr;
    if (fclose(pf.f) != 0) {
        pf.f = NULL;
        goto werr;
    }
    pf.f = NULL;
    if (file_crc)
        *file_crc = (uint32_t)pf.crc;
    goto done;
werr:
    rc = trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, errno ? strerror(errno) : "write error");
done:
    if (pf.f)
        fclose(pf.f);
    for (i = 0; i < IO_PNG_MAX_WORKERS; i++) {
        if (wk[i].zinit)
            deflateEnd(&wk[i].z);
        trs_mfree(wk[i].row);
    }
    for (i = 0; i < IO_PNG_BATCH; i++)
        trs_mfree(seg[i].out);
    return rc;
}

static uint32_t rd32(const unsigned char *p)
{
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

int io_png_verify(trs_ctx *ctx, const char *path, const char *target, int w, int h, int channels,
                  uint32_t file_crc)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf = NULL, head[33], end[12];
    static const unsigned char IEND[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
    long sz;
    size_t got;
    uLong crc = crc32(0L, Z_NULL, 0);
    int ok = 0;
    const char *why = "unreadable";
    if (!f || fseek(f, 0, SEEK_END) != 0 || (sz = ftell(f)) < 33 + 12 || fseek(f, 0, SEEK_SET) != 0)
        goto done;
    buf = trs_malloc(IO_PNG_CHUNK);
    if (!buf) {
        fclose(f);
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory while checking it", target);
    }
    /* the signature and the header: this image's */
    if (fread(head, 1, sizeof head, f) != sizeof head || memcmp(head, "\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR", 16)) {
        why = "it is not a PNG";
        goto done;
    }
    if (rd32(head + 16) != (uint32_t)w || rd32(head + 20) != (uint32_t)h || head[24] != 8 ||
        head[25] != (channels == 1 ? 0 : channels == 3 ? 2 : 6)) {
        why = "its header is not the image's";
        goto done;
    }
    /* every byte as written: the CRC-32 of the whole file */
    crc = crc32(crc, head, sizeof head);
    while ((got = fread(buf, 1, IO_PNG_CHUNK, f)) > 0) {
        crc = crc32(crc, buf, (uInt)got);
        if (got >= sizeof end)
            memcpy(end, buf + got - sizeof end, sizeof end);
        else { /* the last bytes straddle two reads */
            memmove(end, end + got, sizeof end - got);
            memcpy(end + sizeof end - got, buf, got);
        }
    }
    if (ferror(f))
        goto done;
    if (memcmp(end, IEND, sizeof end)) {
        why = "it is truncated";
        goto done;
    }
    if ((uint32_t)crc != file_crc) {
        why = "its bytes differ from what was written";
        goto done;
    }
    ok = 1;
done:
    if (f)
        fclose(f);
    trs_mfree(buf);
    return ok ? TRS_OK
              : trs_err(ctx, TRS_ERR_IO, "image '%s': the written file does not read back (%s); the old file is kept",
                        target, why);
}
