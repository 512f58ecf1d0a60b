/* texture.h - RGBA8 images and their mipmaps, filtering (texture.c).
 * GPL-2.0-or-later. */
#ifndef TRS_TEXTURE_H
#define TRS_TEXTURE_H

#include "trs_internal.h"

/** An RGBA8 image, straight alpha, rows top to bottom, tightly packed. */
typedef struct trs_image {
    int w, h;
    uint8_t *rgba;        /* w*h*4, owned */
    void *mips;           /* texture.c: mip chain, built lazily, owned */
} trs_image;

void trs_image_clear(trs_image *img); /* frees rgba and mips, zeroes */

/** Most anisotropic probes along the major axis of a pixel footprint. */
#define TEX_MAX_ANISO 8

/** Build the mip chain of @p img (box-filtered halvings down to 1x1) if it
 *  is not there yet.  Not thread-safe (call before rendering).
 *  TRS_OK, TRS_ERR_NOMEM. */
int tex_build_mips(trs_image *img);

/** Filtered texture lookup: texture coordinates (u, v) (v up, repeat wrap)
 *  and the footprint of a pixel as two uv-space axes (du/dx, dv/dx) and
 *  (du/dy, dv/dy).  Trilinear mipmapping with up to TEX_MAX_ANISO probes
 *  along the major axis (anisotropic), at most @p max_aniso (1 ..
 *  TEX_MAX_ANISO; 1 = isotropic, the level of the major axis); a negative
 *  @p max_aniso: at most -max_aniso probes, each "brilinear" (trilinear
 *  only in the middle half between two levels, one bilinear lookup
 *  elsewhere: the preview's fast mode).  Falls back
 *  to bilinear level 0 without mips.  out: RGBA in [0, 1].  Thread-safe
 *  once the mips exist. */
void tex_sample(const trs_image *img, float u, float v, const float dx[2], const float dy[2], int max_aniso,
                float out[4]);

/** Four lookups of the fast mode at once (SSE, or AVX2 as tex_sample4):
 *  lane l is tex_sample(img[l], u[l], v[l], (dux[l], dvx[l]), (duy[l],
 *  dvy[l]), -1, out[l]), bit for bit.  Thread-safe once the mips exist. */
void tex_sample4_fast(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                      const float dvx[4], const float duy[4], const float dvy[4], float out[4][4]);

/** Four lookups of the full filter at once: lane l is tex_sample(img[l],
 *  u[l], v[l], (dux[l], dvx[l]), (duy[l], dvy[l]), @p max_aniso (1 ..
 *  TEX_MAX_ANISO), out[l]), bit for bit; the footprints, probe counts and
 *  levels of the four lanes in vectors, then either (SSE path) their
 *  probes interleaved lane by lane or (AVX2 path, tex_simd_level) probe i
 *  of all four lanes in one 8-wide step with both mip levels side by side.
 *  Lanes whose bit is clear in @p lanes are not looked up (nor written).
 *  Thread-safe once the mips exist. */
void tex_sample4(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                 const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                 float out[4][4]);

/** Instruction sets of the lookups: tex_sample4 takes the AVX2 path where
 *  the CPU has AVX2 (checked at run time; the build targets SSE4.2), the
 *  SSE path otherwise or when the environment variable TRS_TEX_SIMD is
 *  "sse" when first asked.  Both give the same colours, bit for bit. */
enum { TEX_SIMD_SSE = 0, TEX_SIMD_AVX2 = 1 };
/** The level in use (resolved on first call). */
int tex_simd_level(void);
/** Tests and benchmarks only: use @p level (at most what the CPU has; -1:
 *  back to the automatic choice); returns the previous level.  Not to be
 *  called while another thread renders. */
int tex_simd_force(int level);

/** Fill @p img with a size x size checker of cells x cells squares (light
 *  and dark grey-blue).  TRS_ERR_NOMEM. */
int tex_make_checker(trs_image *img, int size, int cells);

/** Fill @p img with a neutral, seamlessly tiling ground texture (soft value
 *  noise in earth tones), size x size.  TRS_ERR_NOMEM. */
int tex_make_ground(trs_image *img, int size);

/** Side of the neutral ground texture that transparent texels show. */
#define TEX_GROUND_SIDE 256

/** Texel counts of an image's alpha. */
typedef struct tex_alpha_stats {
    size_t texels;  /* w * h */
    size_t clear;   /* alpha 0 */
    size_t partial; /* 0 < alpha < 255 */
} tex_alpha_stats;

/** Make an image opaque by compositing it (straight alpha) over the
 *  neutral ground texture of "outside" land (tex_make_ground, side
 *  TEX_GROUND_SIDE), tiled texel for texel from the image's top-left
 *  corner: rgb = (a rgb + (255 - a) ground) / 255, rounded; alpha 255.
 *  Done once when a texture is loaded, so shading costs nothing more and
 *  transparent texels never render as the black (or whatever) RGB under
 *  them.  An opaque image is not touched.  Fills @p st.  TRS_OK,
 *  TRS_ERR_NOMEM (image unchanged). */
int tex_composite_over_ground(trs_image *img, tex_alpha_stats *st);

#endif
