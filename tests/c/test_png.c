/* test_png.c - the zlib PNG writer's read-back check (io_png.c): a file as
 * written passes; a flipped byte anywhere, a truncated file, a file of
 * another image, or a CRC of other rows fails, naming the target file.  The
 * pixels themselves are checked against Pillow (tests/python/
 * test_png_writer.py).  GPL-2.0-or-later. */
#include "io_png.h"
#include "tcheck.h"
#include "terrascene.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char g_dir[256];

static long file_size(const char *p)
{
    FILE *f = fopen(p, "rb");
    long n = -1;
    if (f && fseek(f, 0, SEEK_END) == 0)
        n = ftell(f);
    if (f)
        fclose(f);
    return n;
}

static void flip_byte(const char *p, long at)
{
    FILE *f = fopen(p, "r+b");
    int c;
    if (!f)
        return;
    fseek(f, at, SEEK_SET);
    c = fgetc(f);
    fseek(f, at, SEEK_SET);
    fputc(c ^ 0x10, f);
    fclose(f);
}

TEST(png_verify_passes_the_file_as_written_and_refuses_any_change)
{
    trs_ctx *ctx;
    int w = 97, h = 61, k;
    uint8_t *px = malloc((size_t)w * (size_t)h * 3);
    char path[300];
    uint32_t crc = 0;
    unsigned seed = 3;
    long n, at[4];
    trs_ctx_create(&ctx);
    for (k = 0; k < w * h * 3; k++) { /* a gradient with noise */
        seed = seed * 1103515245u + 12345u;
        px[k] = (uint8_t)((k / 3 % w) * 2 + (seed >> 28));
    }
    snprintf(path, sizeof path, "%s/v.png", g_dir);
    CHECK(io_png_write(ctx, path, w, h, 3, px, 0, &crc) == TRS_OK);
    CHECK_MSG(io_png_verify(ctx, path, "target.png", w, h, 3, crc) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    /* the CRC of other rows, another size or colour type */
    CHECK(io_png_verify(ctx, path, "target.png", w, h, 3, crc ^ 1u) == TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(ctx), "target.png") != NULL);
    CHECK(io_png_verify(ctx, path, "target.png", w + 1, h, 3, crc) == TRS_ERR_IO);
    CHECK(io_png_verify(ctx, path, "target.png", w, h, 4, crc) == TRS_ERR_IO);
    /* a flipped byte in the signature, the header, the pixel data, the end */
    n = file_size(path);
    CHECK(n > 100);
    at[0] = 3;
    at[1] = 20;
    at[2] = n / 2;
    at[3] = n - 6;
    for (k = 0; k < 4; k++) {
        CHECK(io_png_write(ctx, path, w, h, 3, px, 0, &crc) == TRS_OK);
        flip_byte(path, at[k]);
        CHECK_MSG(io_png_verify(ctx, path, "target.png", w, h, 3, crc) == TRS_ERR_IO, "byte %ld", at[k]);
    }
    /* truncated */
    CHECK(io_png_write(ctx, path, w, h, 3, px, 0, &crc) == TRS_OK);
    CHECK(truncate(path, n - 30) == 0);
    CHECK(io_png_verify(ctx, path, "target.png", w, h, 3, crc) == TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(ctx), "target.png") != NULL);
    /* missing */
    unlink(path);
    CHECK(io_png_verify(ctx, path, "target.png", w, h, 3, crc) == TRS_ERR_IO);
    /* a bad size is misuse, nothing written */
    CHECK(io_png_write(ctx, path, 0, h, 3, px, 0, &crc) == TRS_ERR_MISUSE);
    CHECK(io_png_write(ctx, path, w, h, 2, px, 0, &crc) == TRS_ERR_MISUSE);
    CHECK(access(path, F_OK) != 0);
    free(px);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    char tmpl[] = "/tmp/trs_png_XXXXXX";
    char cmd[400];
    int rc;
    if (!mkdtemp(tmpl))
        return 1;
    snprintf(g_dir, sizeof g_dir, "%s", tmpl);
    RUN(png_verify_passes_the_file_as_written_and_refuses_any_change);
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    rc = tcheck_summary("png");
    if (system(cmd) != 0)
        return 1;
    return rc;
}
