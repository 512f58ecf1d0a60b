/* test_image.c - texture decoding (io_image.cpp): only regular files are
 * read (a FIFO or /dev/zero used to block forever), the channel cap, the
 * size cap (box-filtered down on load, checked against an independent
 * box filter here), the memory budget checked before allocating. */
#define _DEFAULT_SOURCE 1
#include "io.h"
#include "tcheck.h"
#include "texture.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#include <gdal.h>
#pragma GCC diagnostic pop

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#define DIR_ "build/tests/image_tmp"

typedef struct logbuf {
    char text[2048];
    int n;
} logbuf;

static void log_cb(const char *msg, void *user)
{
    logbuf *b = user;
    size_t l = strlen(b->text);
    b->n++;
    snprintf(b->text + l, sizeof b->text - l, "%s\n", msg);
}

TEST(image_fifo_device_and_folder_are_refused_without_blocking)
{
    trs_ctx *ctx;
    trs_image img;
    const char *fifo = DIR_ "/pipe.png";
    trs_ctx_create(&ctx);
    unlink(fifo);
    CHECK(mkfifo(fifo, 0600) == 0);
    /* reading it used to wait forever for a writer */
    CHECK_EQ_INT(io_image_read(ctx, fifo, &img), TRS_ERR_IO);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "pipe.png") && strstr(trs_ctx_errmsg(ctx), "named pipe"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK(img.rgba == NULL);
    unlink(fifo);
    CHECK_EQ_INT(io_image_read(ctx, "/dev/zero", &img), TRS_ERR_IO);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "/dev/zero") && strstr(trs_ctx_errmsg(ctx), "character device"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(io_image_read(ctx, DIR_, &img), TRS_ERR_IO);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "a folder"), "%s", trs_ctx_errmsg(ctx));
    CHECK_EQ_INT(io_image_read(ctx, DIR_ "/none.png", &img), TRS_ERR_IO);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "none.png") && strstr(trs_ctx_errmsg(ctx), "No such file"), "%s",
              trs_ctx_errmsg(ctx));
    trs_ctx_destroy(ctx);
}

static uint8_t pat(int x, int y, int c)
{
    return (uint8_t)((x * 7 + y * 13 + c * 61 + (x * y) % 17) & 255);
}

TEST(image_wider_than_8192_is_box_filtered_down_with_a_warning)
{
    trs_ctx *ctx;
    trs_image img;
    logbuf lb = {{0}, 0};
    int w = 8195, h = 5, x, y, c, bad = 0;
    const char *path = DIR_ "/wide.png";
    uint8_t *px = malloc((size_t)w * h * 3);
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++)
            for (c = 0; c < 3; c++)
                px[((size_t)y * w + x) * 3 + c] = pat(x, y, c);
    trs_ctx_create(&ctx);
    trs_ctx_set_log(ctx, log_cb, &lb);
    CHECK_EQ_INT(io_image_write(ctx, path, w, h, 3, px, 0), TRS_OK);
    CHECK_MSG(io_image_read(ctx, path, &img) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    /* factor 2: ceil(8195 / 2) x ceil(5 / 2) */
    CHECK_EQ_INT(img.w, 4098);
    CHECK_EQ_INT(img.h, 3);
    CHECK_MSG(lb.n == 1 && strstr(lb.text, "wide.png") && strstr(lb.text, "4098x3"), "%s", lb.text);
    if (img.rgba && img.w == 4098 && img.h == 3)
        for (y = 0; y < 3; y++)
            for (x = 0; x < 4098; x++) {
                /* the mean of the (up to) 2x2 block, rounded to nearest */
                for (c = 0; c < 3; c++) {
                    unsigned s = 0, n = 0;
                    int yy, xx;
                    for (yy = 2 * y; yy < 2 * y + 2 && yy < h; yy++)
                        for (xx = 2 * x; xx < 2 * x + 2 && xx < w; xx++)
                            s += pat(xx, yy, c), n++;
                    if (img.rgba[((size_t)y * 4098 + x) * 4 + c] != (s + n / 2) / n)
                        bad++;
                }
                if (img.rgba[((size_t)y * 4098 + x) * 4 + 3] != 255)
                    bad++;
            }
    CHECK_EQ_INT(bad, 0);
    trs_image_clear(&img);
    unlink(path);
    free(px);
    trs_ctx_destroy(ctx);
}

TEST(image_channels_beyond_four_are_not_decoded)
{
    /* a 64-band TIFF (the sparse one of the report allocated 64 bytes a
     * pixel before failing): read as RGBA from the first four bands */
    trs_ctx *ctx;
    trs_image img;
    logbuf lb = {{0}, 0};
    const char *path = DIR_ "/bands64.tif";
    GDALDriverH drv;
    GDALDatasetH ds;
    int w = 16, h = 8, b, x, y, bad = 0;
    uint8_t row[16];
    GDALAllRegister();
    drv = GDALGetDriverByName("GTiff");
    ds = GDALCreate(drv, path, w, h, 64, GDT_Byte, NULL);
    CHECK(ds != NULL);
    if (!ds)
        return;
    for (b = 0; b < 64; b++)
        for (y = 0; y < h; y++) {
            for (x = 0; x < w; x++)
                row[x] = (uint8_t)(b * 3 + x + 16 * y);
            CHECK(GDALRasterIO(GDALGetRasterBand(ds, b + 1), GF_Write, 0, y, w, 1, row, w, 1, GDT_Byte, 0, 0) ==
                  CE_None);
        }
    GDALClose(ds);
    trs_ctx_create(&ctx);
    trs_ctx_set_log(ctx, log_cb, &lb);
    CHECK_MSG(io_image_read(ctx, path, &img) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK(img.w == w && img.h == h);
    CHECK_MSG(strstr(lb.text, "64 channels"), "%s", lb.text);
    if (img.rgba && img.w == w && img.h == h)
        for (y = 0; y < h; y++)
            for (x = 0; x < w; x++)
                for (b = 0; b < 4; b++)
                    if (img.rgba[((size_t)y * w + x) * 4 + b] != (uint8_t)(b * 3 + x + 16 * y))
                        bad++;
    CHECK_EQ_INT(bad, 0);
    trs_image_clear(&img);
    unlink(path);
    trs_ctx_destroy(ctx);
}

TEST(image_beyond_the_memory_budget_is_refused_before_decoding)
{
    trs_ctx *ctx;
    trs_image img;
    const char *path = DIR_ "/big.png";
    int w = 1024, h = 768;
    uint8_t *px = calloc((size_t)w * h, 1);
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(io_image_write(ctx, path, w, h, 1, px, 0), TRS_OK);
    /* 1024 x 768 RGBA8 + its mip chain: 4 MiB; the budget is 1 MiB */
    CHECK_EQ_INT(trs_ctx_set_mem_budget(ctx, (size_t)1 << 20), TRS_OK);
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(io_image_read(ctx, path, &img), TRS_ERR_NOMEM);
    CHECK_EQ_INT(trs_debug_fail_alloc_after(-1), 0); /* refused before allocating */
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "big.png") && strstr(trs_ctx_errmsg(ctx), "memory budget of 1 MiB"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK(img.rgba == NULL);
    CHECK_EQ_INT(trs_ctx_set_mem_budget(ctx, (size_t)8 << 20), TRS_OK);
    CHECK_MSG(io_image_read(ctx, path, &img) == TRS_OK, "%s", trs_ctx_errmsg(ctx));
    CHECK(img.w == w && img.h == h);
    trs_image_clear(&img);
    unlink(path);
    free(px);
    trs_ctx_destroy(ctx);
}

TEST(image_allocation_failure_is_nomem)
{
    trs_ctx *ctx;
    trs_image img;
    const char *path = DIR_ "/small.png";
    uint8_t px[4 * 4 * 3] = {0};
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(io_image_write(ctx, path, 4, 4, 3, px, 0), TRS_OK);
    trs_debug_fail_alloc_after(0);
    CHECK_EQ_INT(io_image_read(ctx, path, &img), TRS_ERR_NOMEM);
    trs_debug_fail_alloc_after(-1);
    CHECK(img.rgba == NULL);
    unlink(path);
    trs_ctx_destroy(ctx);
}

/* Reads @p path with stderr sent to a file; returns the status, and in
 * @p said what the decoder libraries printed there. */
static int read_capturing_stderr(trs_ctx *ctx, const char *path, trs_image *img, char *said, size_t n)
{
    const char *cap = DIR_ "/stderr.txt";
    int saved, fd, rc;
    FILE *f;
    fflush(stderr);
    saved = dup(2);
    fd = open(cap, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    dup2(fd, 2);
    close(fd);
    rc = io_image_read(ctx, path, img);
    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    said[0] = 0;
    f = fopen(cap, "r");
    if (f) {
        size_t k = fread(said, 1, n - 1, f);
        said[k] = 0;
        fclose(f);
    }
    unlink(cap);
    return rc;
}

TEST(image_damaged_png_is_one_message_of_ours_and_nothing_on_stderr)
{
    trs_ctx *ctx;
    trs_image img;
    const char *path = DIR_ "/damaged.png";
    uint8_t px[64 * 64 * 3];
    char said[1024];
    long size;
    unsigned char *bytes;
    FILE *f;
    int i;
    for (i = 0; i < (int)sizeof px; i++)
        px[i] = (uint8_t)(i * 31 + (i >> 7));
    trs_ctx_create(&ctx);
    CHECK_EQ_INT(io_image_write(ctx, path, 64, 64, 3, px, 0), TRS_OK);
    f = fopen(path, "rb");
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    rewind(f);
    bytes = malloc((size_t)size);
    CHECK(fread(bytes, 1, (size_t)size, f) == (size_t)size);
    fclose(f);
    /* intact: read, nothing printed */
    CHECK_EQ_INT(read_capturing_stderr(ctx, path, &img, said, sizeof said), TRS_OK);
    CHECK_MSG(said[0] == 0, "%s", said);
    trs_image_clear(&img);
    /* truncated in the middle of its data */
    f = fopen(path, "wb");
    fwrite(bytes, 1, (size_t)size / 2, f);
    fclose(f);
    CHECK_EQ_INT(read_capturing_stderr(ctx, path, &img, said, sizeof said), TRS_ERR_IO);
    CHECK_MSG(said[0] == 0, "printed: %s", said); /* was "libpng error: ..." and OIIO's lines */
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "damaged.png") && strstr(trs_ctx_errmsg(ctx), "truncated"), "%s",
              trs_ctx_errmsg(ctx));
    CHECK(!strchr(trs_ctx_errmsg(ctx), '\n'));
    /* one byte of the image data flipped */
    bytes[size / 2] ^= 0x5A;
    f = fopen(path, "wb");
    fwrite(bytes, 1, (size_t)size, f);
    fclose(f);
    CHECK_EQ_INT(read_capturing_stderr(ctx, path, &img, said, sizeof said), TRS_ERR_IO);
    CHECK_MSG(said[0] == 0, "printed: %s", said);
    CHECK_MSG(strstr(trs_ctx_errmsg(ctx), "damaged PNG") && strstr(trs_ctx_errmsg(ctx), "CRC"), "%s",
              trs_ctx_errmsg(ctx));
    free(bytes);
    unlink(path);
    trs_ctx_destroy(ctx);
}

int main(void)
{
    mkdir("build", 0755);
    mkdir("build/tests", 0755);
    mkdir(DIR_, 0755);
    RUN(image_fifo_device_and_folder_are_refused_without_blocking);
    RUN(image_wider_than_8192_is_box_filtered_down_with_a_warning);
    RUN(image_channels_beyond_four_are_not_decoded);
    RUN(image_beyond_the_memory_budget_is_refused_before_decoding);
    RUN(image_allocation_failure_is_nomem);
    RUN(image_damaged_png_is_one_message_of_ours_and_nothing_on_stderr);
    rmdir(DIR_);
    return tcheck_summary("image");
}
