// io_image.cpp - the one C++ file: an extern "C" shim over OpenImageIO for
// reading textures into RGBA8 and writing rendered images.  No exception
// escapes these functions.  GPL-2.0-or-later.
#include "io.h"

#include <OpenImageIO/imageio.h>

#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

using OIIO::ImageInput;
using OIIO::ImageOutput;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

extern "C" int io_image_read(trs_ctx *ctx, const char *path, trs_image *out)
{
    try {
        std::memset(out, 0, sizeof *out);
        auto in = ImageInput::open(path);
        if (!in) {
            std::string e = OIIO::geterror();
            return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, e.c_str());
        }
        const ImageSpec &spec = in->spec();
        int w = spec.width, h = spec.height, nc = spec.nchannels;
        if (w <= 0 || h <= 0 || nc <= 0 || (size_t)w * (size_t)h > ((size_t)1 << 28)) {
            in->close();
            return trs_err(ctx, TRS_ERR_IO, "image '%s': unsupported size %dx%d with %d channels", path, w,
                           h, nc);
        }
        std::vector<uint8_t> buf((size_t)w * h * nc);
        if (!in->read_image(0, 0, 0, nc, TypeDesc::UINT8, buf.data())) {
            std::string e = in->geterror();
            in->close();
            return trs_err(ctx, TRS_ERR_IO, "image '%s' is corrupt or truncated: %s", path, e.c_str());
        }
        in->close();
        uint8_t *rgba = (uint8_t *)trs_mallocarray((size_t)w * h, 4);
        if (!rgba)
            return trs_err(ctx, TRS_ERR_NOMEM, "image '%s': out of memory (%dx%d)", path, w, h);
        for (size_t i = 0, n = (size_t)w * h; i < n; i++) {
            const uint8_t *s = &buf[i * nc];
            uint8_t *d = &rgba[i * 4];
            if (nc == 1 || nc == 2) {
                d[0] = d[1] = d[2] = s[0];
                d[3] = nc == 2 ? s[1] : 255;
            } else {
                d[0] = s[0];
                d[1] = s[1];
                d[2] = s[2];
                d[3] = nc >= 4 ? s[3] : 255;
            }
        }
        out->w = w;
        out->h = h;
        out->rgba = rgba;
        out->mips = nullptr;
        return TRS_OK;
    } catch (const std::exception &e) {
        return trs_err(ctx, TRS_ERR_IO, "cannot read image '%s': %s", path, e.what());
    } catch (...) {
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
