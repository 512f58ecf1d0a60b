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
 *  is not there yet: level 0 is the image itself, every further level is
 *  stored with a wrap column and row (memory: about a third of the image,
 *  beside it).  Not thread-safe (call before rendering).  TRS_OK,
 *  TRS_ERR_NOMEM. */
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
 *  once the mips exist.
 *
 *  The definition (tests/c/test_texture.c holds an independent
 *  double-precision reference of it; the SIMD code meets it within 1/255
 *  per channel, floats, FMA and a polynomial log2 being its only
 *  departures):
 *  - wrap: u' = u - floor(u), v' likewise (a NaN or infinite coordinate
 *    reads as 0);
 *  - texel-space axes a = (du/dx w, dv/dx h), b = (du/dy w, dv/dy h) of
 *    the w x h image; the major axis is a if |a| >= |b|, else b;
 *    major = max(|a|, |b|), minor = min(|a|, |b|);
 *  - a footprint with a NaN component, major <= 1 or no mips: one bilinear
 *    lookup of level 0 at (u', v');
 *  - else n = round(major / minor) (halves up; minor = 0: the limit),
 *    clamped to 1 .. the probe limit (1 in the fast mode without a count),
 *    and lod = log2(major / n);
 *  - levels: lod <= 0 (fast mode: <= 0.25) level 0; lod >= the last
 *    level's index the last level; else level l = floor(lod) blended with
 *    l + 1 by f = lod - l (fast mode: f >= 0.75 takes l + 1 alone, f <=
 *    0.25 level l alone, between them the weight 2 (f - 0.25));
 *  - the result is the mean of n probes at (u', v') + s_i (du, dv) of the
 *    major axis, s_i = (i + 1/2) / n - 1/2, i = 0 .. n - 1, each position
 *    wrapped, each probe (1 - f) B(l) + f B(l + 1);
 *  - B(level of W x H texels) at (u, v) in [0, 1): x = u W - 1/2,
 *    y = (1 - v) H - 1/2 (row 0 on top), texels (floor x + {0, 1}) mod W,
 *    (floor y + {0, 1}) mod H, weights of the fractions of x and y;
 *    channel values / 255.
 *  Level k of the mip chain is the box mean of 2 x 2 texels of level k - 1
 *  (clamped at an odd edge, rounded half up), max(w >> k, 1) x
 *  max(h >> k, 1) texels, down to 1 x 1. */
void tex_sample(const trs_image *img, float u, float v, const float dx[2], const float dy[2], int max_aniso,
                float out[4]);

/** Four lookups of the fast mode at once (SSE, or AVX2 as tex_sample4):
 *  lane l is tex_sample(img[l], u[l], v[l], (dux[l], dvx[l]), (duy[l],
 *  dvy[l]), -1, out[l]), bit for bit on one instruction-set path.
 *  Thread-safe once the mips exist. */
void tex_sample4_fast(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                      const float dvx[4], const float duy[4], const float dvy[4], float out[4][4]);

/** Four lookups of the full filter at once: lane l is tex_sample(img[l],
 *  u[l], v[l], (dux[l], dvx[l]), (duy[l], dvy[l]), @p max_aniso (1 ..
 *  TEX_MAX_ANISO), out[l]), bit for bit on one instruction-set path
 *  (tex_sample is this code on one lane), where every lane's image has mips
 *  and at most 2^29 texels: a call with a lane whose image has none, or
 *  more, takes the SSE per-lane code for all its lanes (within 1/255 of
 *  the definition, not bit for bit).  The renderer's textures always have
 *  mips and image files are capped at 8192 per side, so only an in-memory
 *  image over about 23k x 23k (trs_scene_set_texture_rgba) reaches that.  The footprints, probe counts and levels of the four
 *  lanes in vectors without square roots or divisions (n from comparisons
 *  of the squared axes against (k - 1/2)^2, lod from the squared major
 *  axis' exponent and a cubic), then either (SSE path) their probes
 *  interleaved lane by lane or (AVX2 + FMA path, tex_simd_level) probe i
 *  of all four lanes in one 8-wide step with both mip levels side by side.
 *  Lanes whose bit is clear in @p lanes are not looked up (nor written).
 *  Thread-safe once the mips exist. */
void tex_sample4(const trs_image *const img[4], const float u[4], const float v[4], const float dux[4],
                 const float dvx[4], const float duy[4], const float dvy[4], int max_aniso, int lanes,
                 float out[4][4]);

/** Eight lookups at once: lane l (bit l of @p lanes set; the others are
 *  not looked up nor written) is tex_sample(img[l], u[l], v[l], (dux[l],
 *  dvx[l]), (duy[l], dvy[l]), @p max_aniso, out[l]) (max_aniso as
 *  tex_sample's: negative is the fast mode), bit for bit on one
 *  instruction-set path where every lane's image has mips (a group of
 *  four with an image without takes the SSE code, as in tex_sample4:
 *  within 1/255, not bit for bit).  AVX2 + FMA path: tex_sample4's footprint
 *  arithmetic on eight lanes in 256-bit registers, then probe i of the
 *  eight lanes in one 8-wide step per mip level (the second level only
 *  where a lane blends two); SSE path: two tex_sample4 calls.  Thread-safe
 *  once the mips exist. */
void tex_sample8(const trs_image *const img[8], const float u[8], const float v[8], const float dux[8],
                 const float dvx[8], const float duy[8], const float dvy[8], int max_aniso, int lanes,
                 float out[8][4]);

/** Instruction sets of the lookups: tex_sample and tex_sample4 take the
 *  AVX2 + FMA path where the CPU has both (checked at run time; the build
 *  targets SSE4.2), the SSE path otherwise or when the environment
 *  variable TRS_TEX_SIMD is "sse" when first asked.  The two agree with
 *  each other and with the definition within 1/255 per channel (not bit
 *  for bit: FMA rounds once). */
enum { TEX_SIMD_SSE = 0, TEX_SIMD_AVX2 = 1 };
/** The level in use (resolved on first call). */
int tex_simd_level(void);
/** Tests and benchmarks only: use @p level (at most what the CPU has; -1:
 *  back to the automatic choice); returns the previous level.  Not to be
 *  called while another thread renders. */
int tex_simd_force(int level);
/** Tests only: non-zero sends the SSE path's lookups through its per-lane
 *  code, the one images of more than 2^29 texels take (size_t offsets). */
extern int tex_debug_sse_lanes;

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
