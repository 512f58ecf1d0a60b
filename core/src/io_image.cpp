// io_image.cpp - the one C++ file: an extern "C" shim over OpenImageIO for
// reading textures into RGBA8 and writing rendered images.  No exception
// escapes these functions.  Built twice: with -DTRS_IMAGE_MODULE it is the
// image module build/libterrascene_image.so.0 that libterrascene.so loads on
// first image use (image_module.c; its io_* functions are then hidden and
// reached through the table of image_module.h, and it calls the library's
// error, warning and allocator through the host table it is given);
// without, the static archive's io_image.o, linked directly.
// GPL-2.0-or-later.
#include "io.h"
#include "image_module.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <memory>
#include <string>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#ifdef TRS_IMAGE_MODULE
/* the library's calls, through the host table (set by trs_image_module_open) */
static trs_image_host host;
#define trs_err(...) host.err(__VA_ARGS__)
#define trs_warn(...) host.warn(__VA_ARGS__)
#define trs_mallocarray(n, s) host.mallocarray((n), (s))
#define trs_mfree(p) host.mfree(p)
#define IO_MEM_BUDGET(ctx) host.mem_budget(ctx)
#else
#define IO_MEM_BUDGET(ctx) ((ctx) ? (ctx)->mem_budget : SIZE_MAX)
#endif

using OIIO::ImageInput;
using OIIO::ImageOutput;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

/* Largest texture side kept (pixels): a larger image is box-filtered down
 * by the smallest integer factor that brings both sides to at most this,
 * while it is decoded (a warning says so).  8192^2 RGBA8 is 256 MiB, plus a
 * third for the mip chain. */
#define IO_TEXTURE_MAX_SIDE 8192
/* Channels read from a texture: the first four (R, G, B, A); any further
 * channel is not decoded. */
#define IO_TEXTURE_MAX_CHANNELS 4
/* Largest image read at all (input pixels; decoding cost grows with it). */
#define IO_TEXTURE_MAX_PIXELS ((uint64_t)1 << 30)
/* Largest input row (pixels): one row of rows is decoded at a time. */
#define IO_TEXTURE_MAX_WIDTH (1 << 20)
/* Input rows decoded per call (rounded to whole output rows). */
#define IO_TEXTURE_STRIP_ROWS 32

/* All pending errors of @p in, as one line, and none left behind: OIIO
 * prints errors that were never retrieved to stderr when the ImageInput is
 * destroyed, which would put a decoder's lines beside ours. */
static std::string take_errors(ImageInput *in)
{
    std::string all;
    for (int k = 0; k < 8 && in->has_error(); k++) {
        std::string e = in->geterror();
        if (e.empty())
            break;
        if (!all.empty())
            all += "; ";
        all += e;
    }
    for (char &c : all)
        if (c == '\n' || c == '\r')
            c = ' ';
    return all;
}

/* Close @p in and drop anything it still has to say (see take_errors). */
static void close_quietly(ImageInput *in)
{
    in->close();
    (void)take_errors(in);
    (void)OIIO::geterror(); /* the global list, printed at exit otherwise */
}

/* ---- PNG structure check --------------------------------------------------
 * libpng prints "libpng error: ..." to stderr itself when OIIO's handler
 * returns, and OIIO reports its own lines; a damaged PNG is therefore
 * checked here first (chunk layout and every chunk's CRC-32, PNG spec
 * section 5), so that it is refused with one message of ours and the
 * decoder only sees well-formed files. */
static uint32_t crc_table[256];
static int crc_ready = 0;

static void crc_init()
{
    for (uint32_t n = 0; n < 256; n++) {
        uint32_t c = n;
        for (int k = 0; k < 8; k++)
            c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        crc_table[n] = c;
    }
    crc_ready = 1; /* the same values from any thread: a benign race */
}

static uint32_t crc_update(uint32_t c, const unsigned char *b, size_t n)
{
    for (size_t i = 0; i < n; i++)
        c = crc_table[(c ^ b[i]) & 0xFF] ^ (c >> 8);
    return c;
}

static uint32_t be32(const unsigned char *b)
{
    return (uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | (uint32_t)b[3];
}

/* TRS_OK for a file that is not a PNG (left to OIIO) or a well-formed one. */
static int png_check(trs_ctx *ctx, const char *path)
{
    static const unsigned char sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    unsigned char hdr[8], buf[65536];
    int nchunk = 0, rc = TRS_OK;
    FILE *f = std::fopen(path, "rb");
    if (!f)
        return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, std::strerror(errno));
    if (std::fread(hdr, 1, 8, f) != 8 || std::memcmp(hdr, sig, 8) != 0) {
        std::fclose(f);
        return TRS_OK;
    }
    if (!crc_ready)
        crc_init();
    for (;;) {
        char type[5];
        uint32_t len, crc, want;
        if (std::fread(hdr, 1, 8, f) != 8) {
            rc = trs_err(ctx, TRS_ERR_IO, "image '%s' is a truncated PNG (it ends before its IEND chunk)", path);
            break;
        }
        len = be32(hdr);
        std::memcpy(type, hdr + 4, 4);
        type[4] = 0;
        for (int k = 0; k < 4; k++)
            if (!((type[k] >= 'A' && type[k] <= 'Z') || (type[k] >= 'a' && type[k] <= 'z'))) {
                rc = trs_err(ctx, TRS_ERR_IO, "image '%s' is a damaged PNG (chunk %d has an invalid type)", path,
                             nchunk + 1);
                break;
            }
        if (rc != TRS_OK)
            break;
        if (len > 0x7FFFFFFFu || (nchunk == 0 && std::strcmp(type, "IHDR") != 0)) {
            rc = trs_err(ctx, TRS_ERR_IO, "image '%s' is a damaged PNG (chunk %d '%s')", path, nchunk + 1, type);
            break;
        }
        crc = crc_update(0xFFFFFFFFu, hdr + 4, 4);
        while (len > 0) {
            size_t want_n = len < sizeof buf ? len : sizeof buf;
            if (std::fread(buf, 1, want_n, f) != want_n)
                break;
            crc = crc_update(crc, buf, want_n);
            len -= (uint32_t)want_n;
        }
        if (len > 0 || std::fread(hdr, 1, 4, f) != 4) {
            rc = trs_err(ctx, TRS_ERR_IO, "image '%s' is a truncated PNG (it ends inside chunk '%s')", path, type);
            break;
        }
        want = be32(hdr);
        if ((crc ^ 0xFFFFFFFFu) != want) {
            rc = trs_err(ctx, TRS_ERR_IO, "image '%s' is a damaged PNG (chunk '%s' fails its CRC check)", path,
                         type);
            break;
        }
        nchunk++;
        if (!std::strcmp(type, "IEND"))
            break;
    }
    std::fclose(f);
    return rc;
}

/* Only regular files are read: a FIFO or a device (/dev/zero) would block
 * or never end.  Checked by path, then again on a non-blocking descriptor
 * (so that a FIFO swapped in is not waited on). */
static int regular_file(trs_ctx *ctx, const char *path)
{
    struct stat st;
    int fd;
    const char *kind;
    if (stat(path, &st) != 0)
        return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, std::strerror(errno));
    if (S_ISREG(st.st_mode)) {
        fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0)
            return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, std::strerror(errno));
        if (fstat(fd, &st) != 0)
            st.st_mode = 0;
        close(fd);
        if (S_ISREG(st.st_mode))
            return TRS_OK;
    }
    kind = S_ISDIR(st.st_mode)    ? "a folder"
           : S_ISFIFO(st.st_mode) ? "a named pipe"
           : S_ISCHR(st.st_mode)  ? "a character device"
           : S_ISBLK(st.st_mode)  ? "a block device"
           : S_ISSOCK(st.st_mode) ? "a socket"
                                  : "not a regular file";
    return trs_err(ctx, TRS_ERR_IO, "image '%s' is %s: only regular image files are read", path, kind);
}

extern "C" int io_image_read(trs_ctx *ctx, const char *path, trs_image *out)
{
    uint8_t *rgba = nullptr;
    try {
        std::memset(out, 0, sizeof *out);
        int rc = regular_file(ctx, path);
        if (rc == TRS_OK)
            rc = png_check(ctx, path);
        if (rc != TRS_OK)
            return rc;
        /* straight (unassociated) alpha, as the writer and the compositing
         * over the ground (tex_composite_over_ground) take it: by default
         * OIIO premultiplies colours by a partial alpha when reading */
        ImageSpec config;
        config.attribute("oiio:UnassociatedAlpha", 1);
        auto in = ImageInput::open(path, &config);
        if (!in) {
            std::string e = OIIO::geterror();
            for (char &c : e)
                if (c == '\n' || c == '\r')
                    c = ' ';
            return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, e.c_str());
        }
        const ImageSpec &spec = in->spec();
        int w = spec.width, h = spec.height, nc = spec.nchannels;
        if (w <= 0 || h <= 0 || nc <= 0 || w > IO_TEXTURE_MAX_WIDTH ||
            (uint64_t)w * (uint64_t)h > IO_TEXTURE_MAX_PIXELS) {
            close_quietly(in.get());
            return trs_err(ctx, TRS_ERR_IO,
                           "image '%s': unsupported size %dx%d with %d channels (textures are read up to "
                           "%d pixels wide and %llu pixels in all)",
                           path, w, h, nc, IO_TEXTURE_MAX_WIDTH, (unsigned long long)IO_TEXTURE_MAX_PIXELS);
        }
        int ncr = nc < IO_TEXTURE_MAX_CHANNELS ? nc : IO_TEXTURE_MAX_CHANNELS;
        int side = w > h ? w : h;
        int f = (side + IO_TEXTURE_MAX_SIDE - 1) / IO_TEXTURE_MAX_SIDE;
        int ow = (w + f - 1) / f, oh = (h + f - 1) / f;
        size_t bytes = (size_t)ow * (size_t)oh * 4, need = bytes + bytes / 3; /* + mip chain */
        if (need > IO_MEM_BUDGET(ctx)) {
            close_quietly(in.get());
            return trs_err(ctx, TRS_ERR_NOMEM,
                           "image '%s' (%dx%d) needs %zu MiB as a texture, more than the memory budget of %zu MiB",
                           path, ow, oh, (need + (1u << 20) - 1) >> 20, IO_MEM_BUDGET(ctx) >> 20);
        }
        if (nc > IO_TEXTURE_MAX_CHANNELS)
            trs_warn(ctx, "image '%s' has %d channels: only the first %d (RGBA) are read", path, nc,
                     IO_TEXTURE_MAX_CHANNELS);
        if (f > 1)
            trs_warn(ctx, "image '%s' is %dx%d: reduced to %dx%d on load (textures are at most %d pixels a side)",
                     path, w, h, ow, oh, IO_TEXTURE_MAX_SIDE);
        rgba = (uint8_t *)trs_mallocarray((size_t)ow * (size_t)oh, 4);
        if (!rgba)
            return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory (%dx%d)", path, ow, oh);
        int rows = f * (IO_TEXTURE_STRIP_ROWS / f > 0 ? IO_TEXTURE_STRIP_ROWS / f : 1);
        std::vector<uint8_t> strip((size_t)rows * (size_t)w * (size_t)ncr);
        std::vector<uint32_t> acc((size_t)ow * (size_t)ncr);
        int y0 = spec.y, z0 = spec.z;
        for (int ys = 0; ys < h; ys += rows) {
            int ye = ys + rows < h ? ys + rows : h;
            if (!in->read_scanlines(0, 0, y0 + ys, y0 + ye, z0, 0, ncr, TypeDesc::UINT8, strip.data())) {
                std::string e = in->geterror();
                close_quietly(in.get());
                trs_mfree(rgba);
                return trs_err(ctx, TRS_ERR_IO, "image '%s' is corrupt or truncated: %s", path, e.c_str());
            }
            for (int oy = ys / f; oy * f < ye; oy++) {
                int ya = oy * f, yb = ya + f < h ? ya + f : h;
                std::fill(acc.begin(), acc.end(), 0u);
                for (int y = ya; y < yb; y++) {
                    const uint8_t *row = &strip[(size_t)(y - ys) * (size_t)w * (size_t)ncr];
                    for (int x = 0; x < w; x++)
                        for (int c = 0; c < ncr; c++)
                            acc[(size_t)(x / f) * (size_t)ncr + (size_t)c] += row[(size_t)x * (size_t)ncr + (size_t)c];
                }
                for (int ox = 0; ox < ow; ox++) {
                    int xa = ox * f, xb = xa + f < w ? xa + f : w;
                    uint32_t cnt = (uint32_t)(xb - xa) * (uint32_t)(yb - ya);
                    uint8_t s[IO_TEXTURE_MAX_CHANNELS];
                    uint8_t *d = &rgba[((size_t)oy * (size_t)ow + (size_t)ox) * 4];
                    for (int c = 0; c < ncr; c++)
                        s[c] = (uint8_t)((acc[(size_t)ox * (size_t)ncr + (size_t)c] + cnt / 2) / cnt);
                    if (ncr == 1 || ncr == 2) {
                        d[0] = d[1] = d[2] = s[0];
                        d[3] = ncr == 2 ? s[1] : 255;
                    } else {
                        d[0] = s[0];
                        d[1] = s[1];
                        d[2] = s[2];
                        d[3] = ncr >= 4 ? s[3] : 255;
                    }
                }
            }
        }
        close_quietly(in.get());
        out->w = ow;
        out->h = oh;
        out->rgba = rgba;
        out->mips = nullptr;
        return TRS_OK;
    } catch (const std::bad_alloc &) {
        trs_mfree(rgba);
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory", path);
    } catch (const std::exception &e) {
        trs_mfree(rgba);
        return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, e.what());
    } catch (...) {
        trs_mfree(rgba);
        return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': unknown error", path);
    }
}

extern "C" int io_image_write(trs_ctx *ctx, const char *path, int w, int h, int channels,
                              const uint8_t *pixels, size_t row_stride)
{
    try {
        if (w <= 0 || h <= 0 || (channels != 1 && channels != 3 && channels != 4))
            return trs_err(ctx, TRS_ERR_MISUSE, "io_image_write '%s': bad size %dx%dx%d", path, w, h,
                           channels);
        auto outp = ImageOutput::create(path);
        if (!outp) {
            std::string e = OIIO::geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.c_str());
        }
        ImageSpec spec(w, h, channels, TypeDesc::UINT8);
        std::string fmt = outp->format_name();
        if (channels == 4 && (fmt == "jpeg"))
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': JPEG has no alpha channel", path);
        if (fmt == "jpeg")
            spec.attribute("CompressionQuality", 92);
        if (channels == 4) {
            /* our alpha is straight (unassociated): without this OIIO takes
             * the pixels as premultiplied and divides PNG colours by alpha */
            spec.alpha_channel = 3;
            spec.attribute("oiio:UnassociatedAlpha", 1);
        }
        if (!outp->open(path, spec)) {
            std::string e = outp->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.c_str());
        }
        if (!outp->write_image(TypeDesc::UINT8, pixels, (OIIO::stride_t)channels,
                               (OIIO::stride_t)(row_stride ? row_stride : (size_t)w * channels))) {
            std::string e = outp->geterror();
            outp->close();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.c_str());
        }
        if (!outp->close()) {
            std::string e = outp->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot finish image '%s': %s", path, e.c_str());
        }
        return TRS_OK;
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.what());
    } catch (...) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': unknown error", path);
    }
}

/* ---- multi-frame images (scenefile_anim.c: trs_animation_*) -------------
 * OIIO writes one subimage per frame (ImageOutput::AppendSubimage), so a
 * frame goes to the file as soon as it is rendered: memory is one frame. */
struct io_anim {
    std::unique_ptr<ImageOutput> out;
    ImageSpec spec;
    std::string path;
    int frames;
    std::vector<uint8_t> rgb;
};

extern "C" int io_anim_open(trs_ctx *ctx, const char *path, int w, int h, double fps, io_anim **out)
{
    *out = nullptr;
    try {
        std::unique_ptr<io_anim> a(new io_anim());
        a->out = ImageOutput::create(path);
        if (!a->out) {
            std::string e = OIIO::geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': %s", path, e.c_str());
        }
        if (!a->out->supports("multiimage") || !a->out->supports("appendsubimage"))
            return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': the %s format holds one image, not frames "
                                            "(use .gif)", path, a->out->format_name());
        a->spec = ImageSpec(w, h, 3, TypeDesc::UINT8);
        int num = (int)std::lround(fps * 100.0), den = 100;
        int rat[2] = {num > 0 ? num : 1, den};
        a->spec.attribute("FramesPerSecond", OIIO::TypeRational, rat);
        a->spec.attribute("oiio:LoopCount", 0); /* loop forever */
        a->path = path;
        a->frames = 0;
        a->rgb.resize((size_t)w * (size_t)h * 3);
        *out = a.release();
        return TRS_OK;
    } catch (const std::bad_alloc &) {
        return trs_err(ctx, TRS_ERR_NOMEM, "animation '%s': out of memory", path);
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': %s", path, e.what());
    } catch (...) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': unknown error", path);
    }
}

extern "C" int io_anim_add(trs_ctx *ctx, io_anim *a, int channels, const uint8_t *px, size_t row_stride)
{
    try {
        int w = a->spec.width, h = a->spec.height;
        size_t rs = row_stride ? row_stride : (size_t)w * (size_t)channels;
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++)
                for (int c = 0; c < 3; c++)
                    a->rgb[((size_t)y * (size_t)w + (size_t)x) * 3 + (size_t)c] =
                        px[(size_t)y * rs + (size_t)x * (size_t)channels + (size_t)c];
        if (!a->out->open(a->path, a->spec, a->frames ? ImageOutput::AppendSubimage : ImageOutput::Create)) {
            std::string e = a->out->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write frame %d of animation '%s': %s", a->frames + 1,
                           a->path.c_str(), e.c_str());
        }
        if (!a->out->write_image(TypeDesc::UINT8, a->rgb.data())) {
            std::string e = a->out->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write frame %d of animation '%s': %s", a->frames + 1,
                           a->path.c_str(), e.c_str());
        }
        a->frames++;
        return TRS_OK;
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': %s", a->path.c_str(), e.what());
    } catch (...) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write animation '%s': unknown error", a->path.c_str());
    }
}

extern "C" int io_anim_close(trs_ctx *ctx, io_anim *a)
{
    int rc = TRS_OK;
    if (!a)
        return TRS_OK;
    try {
        if (a->frames && !a->out->close()) {
            std::string e = a->out->geterror();
            rc = trs_err(ctx, TRS_ERR_IO, "cannot finish animation '%s': %s", a->path.c_str(), e.c_str());
        }
        if (!a->frames)
            rc = trs_err(ctx, TRS_ERR_MISUSE, "animation '%s': no frames", a->path.c_str());
    } catch (...) {
        rc = trs_err(ctx, TRS_ERR_IO, "cannot finish animation '%s'", a->path.c_str());
    }
    delete a;
    return rc;
}

/* ---- an image written band by band (scenefile_anim.c: trs_image_stream_*) --
 * OIIO's PNG and TIFF writers take scanlines in order and write them out
 * (PNG rows through libpng, TIFF strips): memory is the caller's band. */
struct io_stream {
    std::unique_ptr<ImageOutput> out;
    std::string path;
    int w, h, channels, y;
};

extern "C" int io_stream_open(trs_ctx *ctx, const char *path, int w, int h, int channels, io_stream **out)
{
    *out = nullptr;
    try {
        std::unique_ptr<io_stream> s(new io_stream());
        s->out = ImageOutput::create(path);
        if (!s->out) {
            std::string e = OIIO::geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.c_str());
        }
        std::string fmt = s->out->format_name();
        if (channels == 4 && fmt == "jpeg")
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': JPEG has no alpha channel", path);
        ImageSpec spec(w, h, channels, TypeDesc::UINT8);
        if (fmt == "jpeg")
            spec.attribute("CompressionQuality", 92);
        if (fmt == "tiff")
            spec.attribute("tiff:RowsPerStrip", 16);
        if (channels == 4) {
            spec.alpha_channel = 3;
            spec.attribute("oiio:UnassociatedAlpha", 1);
        }
        if (!s->out->open(path, spec)) {
            std::string e = s->out->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.c_str());
        }
        s->path = path;
        s->w = w;
        s->h = h;
        s->channels = channels;
        s->y = 0;
        *out = s.release();
        return TRS_OK;
    } catch (const std::bad_alloc &) {
        return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory", path);
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", path, e.what());
    } catch (...) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': unknown error", path);
    }
}

extern "C" int io_stream_write(trs_ctx *ctx, io_stream *s, int nrows, const uint8_t *px, size_t row_stride)
{
    try {
        size_t rs = row_stride ? row_stride : (size_t)s->w * (size_t)s->channels;
        if (nrows < 0 || nrows > s->h - s->y)
            return trs_err(ctx, TRS_ERR_MISUSE, "image '%s': %d rows more than the %d left", s->path.c_str(), nrows,
                           s->h - s->y);
        if (nrows && !s->out->write_scanlines(s->y, s->y + nrows, 0, TypeDesc::UINT8, px,
                                              (OIIO::stride_t)s->channels, (OIIO::stride_t)rs)) {
            std::string e = s->out->geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s' (rows %d-%d): %s", s->path.c_str(), s->y,
                           s->y + nrows - 1, e.c_str());
        }
        s->y += nrows;
        return TRS_OK;
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': %s", s->path.c_str(), e.what());
    } catch (...) {
        return trs_err(ctx, TRS_ERR_IO, "cannot write image '%s': unknown error", s->path.c_str());
    }
}

extern "C" int io_stream_close(trs_ctx *ctx, io_stream *s)
{
    int rc = TRS_OK;
    if (!s)
        return TRS_OK;
    try {
        if (s->y != s->h)
            rc = trs_err(ctx, TRS_ERR_IO, "image '%s': %d of %d rows written", s->path.c_str(), s->y, s->h);
        if (!s->out->close() && rc == TRS_OK) {
            std::string e = s->out->geterror();
            rc = trs_err(ctx, TRS_ERR_IO, "cannot finish image '%s': %s", s->path.c_str(), e.c_str());
        }
    } catch (...) {
        rc = trs_err(ctx, TRS_ERR_IO, "cannot finish image '%s'", s->path.c_str());
    }
    delete s;
    return rc;
}

#ifdef TRS_IMAGE_MODULE
/* ---- the module's one exported symbol (image_module.h) ---- */
static const trs_image_module module_table = {
    TRS_IMAGE_MODULE_ABI, io_image_read,  io_image_write, io_anim_open,    io_anim_add,
    io_anim_close,        io_stream_open, io_stream_write, io_stream_close,
};

extern "C" __attribute__((visibility("default"))) const trs_image_module *
trs_image_module_open(const trs_image_host *h)
{
    if (!h || h->abi != TRS_IMAGE_MODULE_ABI)
        return nullptr;
    host = *h;
    return &module_table;
}
#endif
