/* bench_png.c - the PNG writer (io_png.c: Paeth rows deflated at level 1
 * in independent segments on the context's threads, then the CRC re-read
 * check), through the public trs_image_write, on a render-sized RGB image
 * (4096 x 2560: smooth shading, texture noise, sky) at 1 and 2 threads;
 * baseline in the same run: zlib's compress2 at its default level 6 on the
 * same bytes unfiltered, one thread (what a plain single-stream writer
 * pays, as the OpenImageIO PNG writer did before io_png.c).  Prints wall
 * and CPU ms, MB/s of raw pixels, the file size, and the ratios.  Best of
 * TRS_BENCH_REPEAT (default 3) interleaved runs; never fails on timing.
 * GPL-2.0-or-later. */
#include "terrascene.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <zlib.h>

static double now(int clk)
{
    struct timespec ts;
    clock_gettime(clk, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(void)
{
    const int W = 4096, H = 2560;
    const size_t n = (size_t)W * H * 3;
    const char *env = getenv("TRS_BENCH_REPEAT");
    int rep = env && atoi(env) > 0 ? atoi(env) : 3, r, k, x, y;
    unsigned seed = 11;
    double best_w[2] = {1e30, 1e30}, best_c[2] = {1e30, 1e30}, zw = 1e30;
    uLongf zlen = 0;
    unsigned char *px = malloc(n), *z = NULL;
    uLong zcap = compressBound((uLong)n);
    char dir[] = "/tmp/trs_bench_png_XXXXXX", path[300];
    struct stat st;
    trs_ctx *ctx = NULL;
    if (!px || !mkdtemp(dir) || trs_ctx_create(&ctx) != TRS_OK)
        return 1;
    z = malloc(zcap);
    if (!z)
        return 1;
    for (y = 0; y < H; y++) /* sky above, shaded textured land below */
        for (x = 0; x < W; x++) {
            unsigned char *p = px + 3 * ((size_t)y * W + x);
            seed = seed * 1103515245u + 12345u;
            if (y < H / 4) {
                p[0] = (unsigned char)(150 + y * 60 / H), p[1] = (unsigned char)(190 + y * 40 / H), p[2] = 235;
            } else {
                int shade = 120 + (x * 37 / W + y * 53 / H) % 60, t = (int)(seed >> 26);
                p[0] = (unsigned char)(shade * 7 / 10 + t), p[1] = (unsigned char)(shade * 8 / 10 + t),
                p[2] = (unsigned char)(shade * 4 / 10 + t / 2);
            }
        }
    snprintf(path, sizeof path, "%s/bench.png", dir);
    for (r = 0; r < rep; r++) {
        double w0, c0;
        for (k = 0; k < 2; k++) {
            trs_ctx_set_threads(ctx, k + 1);
            w0 = now(CLOCK_MONOTONIC);
            c0 = now(CLOCK_PROCESS_CPUTIME_ID);
            if (trs_image_write(ctx, path, W, H, 3, px, 0) != TRS_OK) {
                fprintf(stderr, "bench_png: %s\n", trs_ctx_errmsg(ctx));
                return 1;
            }
            if (now(CLOCK_MONOTONIC) - w0 < best_w[k]) {
                best_w[k] = now(CLOCK_MONOTONIC) - w0;
                best_c[k] = now(CLOCK_PROCESS_CPUTIME_ID) - c0;
            }
        }
        w0 = now(CLOCK_MONOTONIC);
        zlen = zcap;
        if (compress2(z, &zlen, px, (uLong)n, 6) != Z_OK)
            return 1;
        if (now(CLOCK_MONOTONIC) - w0 < zw)
            zw = now(CLOCK_MONOTONIC) - w0;
    }
    stat(path, &st);
    printf("bench_png: %d x %d RGB (%.1f MB raw), trs_image_write to PNG, best of %d:\n", W, H, (double)n / 1e6, rep);
    for (k = 0; k < 2; k++)
        printf("  %d thread%s: %.1f ms wall, %.1f ms CPU (%.0f MB/s of pixels), file %.1f MB\n", k + 1, k ? "s" : "",
               1e3 * best_w[k], 1e3 * best_c[k], (double)n / 1e6 / best_w[k], (double)st.st_size / 1e6);
    printf("  baseline zlib compress2 level 6, unfiltered, 1 thread: %.1f ms wall, %.1f MB\n", 1e3 * zw,
           (double)zlen / 1e6);
    printf("  baseline / ours: %.2fx at 1 thread, %.2fx at 2 threads; 2 threads / 1 thread %.2fx\n",
           zw / best_w[0], zw / best_w[1], best_w[0] / best_w[1]);
    unlink(path);
    rmdir(dir);
    trs_ctx_destroy(ctx);
    free(px);
    free(z);
    return 0;
}
