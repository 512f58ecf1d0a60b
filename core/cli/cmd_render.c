/* cmd_render.c - `terrascene render`: ray-cast the textured scene (or a
 * plain OBJ mesh with --mesh) to an image, with optional raw depth, parcel
 * id and triangle buffers and a --stats JSON line.  GPL-2.0-or-later. */
#if !defined(_DEFAULT_SOURCE)
#define _DEFAULT_SOURCE 1 /* madvise */
#endif
#include "cli.h"
#include "cli_opt.h"
#include "cli_out.h"
#include "objload.h"
#include "render_views.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

static const char *RENDER_HELP =
    "usage: terrascene render [input options] -o OUT.png|.jpg|.tif|.exr [options]\n"
    "       terrascene render --mesh M.obj [--texture IMG] -o OUT [options]\n"
    "       terrascene render --scene SCENE.gpkg -o OUT [options]\n"
    "\n"
    "Ray-casts the textured scene (parcels + elevation + texture table) or a plain\n"
    "OBJ mesh (z up; its vt with --texture IMG or a built-in checker; grey without vt),\n"
    "or a scene file written by `terrascene build` (--scene: nothing is rebuilt; the\n"
    "same image as from the inputs; a scene whose inputs changed since the build is\n"
    "refused, naming them, unless --stale-ok; --scale, --refine, --dem-tolerance are\n"
    "then build options).\n"
    "\n"
    "output:  -o, --output OUT: the image (.png, .jpg, .tif, .exr; with --views or\n"
    "         --orbit one per frame, see views)\n"
    "image:   --width W --height H (default 1280 x 800) --spp 1|4|9|16 (default 4)\n"
    "         --filter box|tent (default tent) --threads N (0 = all cores)\n"
    "         --preview (half resolution, 1 spp, no shadows)\n"
    "camera:  --pos x,y,z --look x,y,z [--vfov deg (45)] [--up x,y,z (0,0,1)]\n"
    "         or --azimuth deg --tilt deg --distance m [--target x,y,z] [--vfov deg] (orbit;\n"
    "         azimuth 200, tilt 55, vfov 45 when not given; a target or distance not given\n"
    "         is the one that frames the parcels at that azimuth, tilt and vfov)\n"
    "         or --ortho: top-down over the scene's extent, GeoTIFF with geotransform and\n"
    "         CRS when OUT is .tif (height from the width for square pixels unless given)\n"
    "         coordinates in the working CRS (scene) or the OBJ's own (--mesh)\n"
    "shading: --method flatten|projection (default flatten) --shade texture|unlit|stretch\n"
    "         --scale fit|metric[:METRES] (texture scale, as terrascene flatten; default fit,\n"
    "         metric: one repeat per 25 m) --refine N (ARAP iterations, as flatten)\n"
    "terrain: --dem-tolerance M (with a DEM: largest vertical error of the TIN, metres,\n"
    "         as tin; default 0.5)\n"
    "         --mix dominant|strips (a parcel with several vegetation types: its\n"
    "         dominant type's texture, default, or strips of each type, as tin)\n"
    "         --sun az,alt (default 315,45) --shadows --exaggeration E (default 1)\n"
    "         --outlines [--outline-width PX] --haze PER_KM --flat (face normals)\n"
    "         --transparent (alpha 0 where nothing is hit instead of the sky)\n"
    "large:   images over 16 Mpx (4096 x 4096) are rendered and written in bands of\n"
    "         256 rows (PNG rows, TIFF strips): memory is one band's, any size up to\n"
    "         32768 x 32768; --band-rows N (a multiple of 16) sets the band, 0 renders\n"
    "         the whole image at once; the pixels are the same either way; --stats\n"
    "         then adds bands (not for --ortho GeoTIFF or --animation frames)\n"
    "views:   --views VIEWS.csv: one frame per row (header row; columns name and any of\n"
    "         azimuth, tilt, distance, vfov, zoom, target, pos, look, up (\"x,y,z\"),\n"
    "         ortho (0/1); an empty cell keeps the command line's camera option)\n"
    "         --orbit N: N frames around the target, azimuth stepping 360/N from the\n"
    "         view's (target and distance of the first frame kept)\n"
    "         every output is then written per frame as OUT_<name>.ext (orbit names\n"
    "         000, 001, ...); --animation OUT.gif assembles the frames (looping,\n"
    "         --fps F, default 10; 256 colours a frame), -o then optional\n"
    "buffers: --depth OUT.f32 --ids OUT.i64 --tris OUT.i32 (raw little-endian, W x H,\n"
    "         row-major from the top row, the pixel-centre ray: t (+inf miss), parcel\n"
    "         fid (-1 miss, -2 outside), triangle index (-1 miss))\n"
    "         --stats: one JSON line on stderr (triangles, build_ms, render_ms, rays,\n"
    "         mrays_per_s, threads, shadow_rays, load_ms and prepare_ms: reading the\n"
    "         --scene file and preparing its render state, 0 otherwise)\n";


static int parse_vec(const char *s, int n, double *out)
{
    int i;
    char *end;
    for (i = 0; i < n; i++) {
        out[i] = strtod(s, &end);
        if (end == s || !isfinite(out[i]))
            return -1;
        s = end;
        if (i < n - 1) {
            if (*s != ',')
                return -1;
            s++;
        }
    }
    return *s ? -1 : 0;
}

static const char *ext_of(const char *path)
{
    const char *d = strrchr(path, '.');
    const char *sl = strrchr(path, '/');
    return d && (!sl || d > sl) ? d + 1 : "";
}

static int ext_is(const char *path, const char *e)
{
    const char *x = ext_of(path);
    size_t i;
    for (i = 0; x[i] && e[i]; i++) {
        char a = x[i] >= 'A' && x[i] <= 'Z' ? (char)(x[i] + 32) : x[i];
        if (a != e[i])
            return 0;
    }
    return !x[i] && !e[i];
}

/* Raw little-endian dump of n elements of @p size bytes (through a
 * temporary file, renamed when complete: cli_out.h). */
static int write_raw(const char *path, const void *data, size_t n, size_t size)
{
    cli_outfile of;
    FILE *f = cli_out_open("render", path, "wb", &of);
    const unsigned char *p = data;
    size_t i;
    int ok = 1;
    const uint16_t probe = 1;
    if (!f)
        return -1;
    if (*(const unsigned char *)&probe == 1) {
        ok = fwrite(data, size, n, f) == n;
    } else {
        for (i = 0; i < n && ok; i++) {
            unsigned char b[8];
            size_t k;
            for (k = 0; k < size; k++)
                b[k] = p[i * size + size - 1 - k];
            ok = fwrite(b, size, 1, f) == 1;
        }
    }
    if (!ok) {
        cli_out_discard(&of);
        return -1;
    }
    return cli_out_close("render", &of) ? -1 : 0;
}

/* A frame buffer of @p n bytes (free() it): from 2 MB up in whole 2 MB
 * pages where the kernel has them, as the library's big arrays, so that
 * filling a 1280 x 800 frame takes two page faults instead of a thousand
 * (several microseconds each in a virtual machine). */
static void *frame_alloc(size_t n)
{
    const size_t huge = (size_t)2 << 20;
    size_t r = (n + huge - 1) & ~(huge - 1);
    void *p = NULL;
    if (n < huge || r < n)
        return malloc(n);
    if (posix_memalign(&p, huge, r) != 0)
        return NULL;
#if defined(MADV_HUGEPAGE)
    madvise(p, r, MADV_HUGEPAGE); /* a hint */
#endif
    return p;
}

/* OBJ -> scene: vertices split where one position carries several vt.
 * *tri_src: per scene triangle its index among the OBJ's triangles when
 * repeated faces were dropped (else NULL), so --tris names the file's. */
static int mesh_scene(trs_ctx *ctx, const char *path, const char *texture, trs_scene **out,
                      int32_t **tri_src)
{
    obj_mesh m;
    char err[512];
    int rc;
    size_t i;
    double *xyz = NULL, *uv = NULL;
    int32_t *tri = NULL;
    size_t nv;
    *out = NULL;
    rc = obj_load(path, &m, err, sizeof err);
    if (rc) {
        fprintf(stderr, "terrascene render: %s\n", err);
        return 1;
    }
    if (!m.nt) {
        fprintf(stderr, "terrascene render: %s: no faces\n", path);
        obj_mesh_free(&m);
        return 1;
    }
    if (m.ndup)
        fprintf(stderr, "terrascene render: warning: %s: %zu repeated face%s dropped (same corners and group as an "
                        "earlier face)\n", path, m.ndup, m.ndup == 1 ? "" : "s");
    if (m.tri_vt && m.nvt) {
        /* one output vertex per distinct (v, vt) pair, found through a
         * per-position list of the vt already used with it */
        int32_t *first = malloc(m.nv * sizeof *first);
        int32_t *nextv = malloc(3 * m.nt * sizeof *nextv), *pv = malloc(3 * m.nt * sizeof *pv),
                *pt = malloc(3 * m.nt * sizeof *pt);
        tri = malloc(3 * m.nt * sizeof *tri);
        nv = 0;
        if (!first || !nextv || !pv || !pt || !tri) {
            free(first), free(nextv), free(pv), free(pt);
            free(tri);
            obj_mesh_free(&m);
            fprintf(stderr, "terrascene render: out of memory\n");
            return 1;
        }
        for (i = 0; i < m.nv; i++)
            first[i] = -1;
        for (i = 0; i < 3 * m.nt; i++) {
            int32_t v = m.tri[i], t = m.tri_vt[i], k;
            for (k = first[v]; k >= 0; k = nextv[k])
                if (pt[k] == t)
                    break;
            if (k < 0) {
                k = (int32_t)nv++;
                pv[k] = v;
                pt[k] = t;
                nextv[k] = first[v];
                first[v] = k;
            }
            tri[i] = k;
        }
        xyz = malloc(nv * 3 * sizeof *xyz);
        uv = malloc(nv * 2 * sizeof *uv);
        if (xyz && uv)
            for (i = 0; i < nv; i++) {
                memcpy(xyz + 3 * i, m.xyz + 3 * (size_t)pv[i], 3 * sizeof *xyz);
                uv[2 * i] = pt[i] >= 0 ? m.vt[2 * (size_t)pt[i]] : 0.0;
                uv[2 * i + 1] = pt[i] >= 0 ? m.vt[2 * (size_t)pt[i] + 1] : 0.0;
            }
        free(first), free(nextv), free(pv), free(pt);
        if (!xyz || !uv) {
            free(xyz), free(uv), free(tri);
            obj_mesh_free(&m);
            fprintf(stderr, "terrascene render: out of memory\n");
            return 1;
        }
        rc = trs_scene_create_from_mesh(ctx, nv, xyz, m.nt, tri, uv, out);
        free(xyz), free(uv), free(tri);
    } else {
        rc = trs_scene_create_from_mesh(ctx, m.nv, m.xyz, m.nt, m.tri, NULL, out);
    }
    *tri_src = m.tri_src;
    m.tri_src = NULL;
    obj_mesh_free(&m);
    if (rc != TRS_OK) {
        fprintf(stderr, "terrascene render: %s: %s\n", path, trs_ctx_errmsg(ctx));
        return 1;
    }
    if (texture) {
        int64_t id = 0;
        const char *veg = "mesh";
        rc = trs_scene_set_textures(ctx, *out, 1, &id, &veg, &texture);
        if (rc != TRS_OK) {
            fprintf(stderr, "terrascene render: --texture %s: %s\n", texture, trs_ctx_errmsg(ctx));
            trs_scene_destroy(*out);
            *out = NULL;
            return 1;
        }
    }
    return 0;
}

/** Largest image side the CLI accepts (the library's own limit). */
#define RENDER_CLI_MAX_SIDE 32768

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int usage_err(const char *msg, const char *arg)
{
    fprintf(stderr, "terrascene render: %s%s%s (terrascene render --help)\n", msg, arg ? " " : "",
            arg ? arg : "");
    return 2;
}

/* What every frame of one run shares. */
typedef struct frame_env {
    trs_ctx *ctx;
    trs_scene *scene;
    trs_render_opts *ro;
    int transparent, stats, mesh;
    double load_ms, prepare_ms;
    const char *crs;           /* --crs (GeoTIFF of a mesh) */
    const int32_t *tri_src;    /* --mesh: scene triangle -> OBJ triangle */
    trs_animation *anim;       /* --animation, or NULL */
    int band_rows;             /* --band-rows: 0 never, < 0 automatic */
    int have_height;           /* --height given (else an --ortho frame's height makes square pixels) */
} frame_env;

/** Images above this many pixels are rendered and written in bands of
 *  RENDER_CLI_BAND_ROWS rows (unless --band-rows says otherwise): memory
 *  then stays the band's, whatever the size. */
#define RENDER_CLI_BAND_PIXELS (16u << 20)
#define RENDER_CLI_BAND_ROWS 256

/* A raw little-endian output written band by band (cli_out.h). */
typedef struct raw_out {
    cli_outfile of;
    FILE *f;
} raw_out;

static int raw_put(FILE *f, const void *data, size_t n, size_t size)
{
    const unsigned char *p = data;
    const uint16_t probe = 1;
    size_t i, k;
    if (*(const unsigned char *)&probe == 1)
        return fwrite(data, size, n, f) == n ? 0 : -1;
    for (i = 0; i < n; i++) {
        unsigned char b[8];
        for (k = 0; k < size; k++)
            b[k] = p[i * size + size - 1 - k];
        if (fwrite(b, size, 1, f) != 1)
            return -1;
    }
    return 0;
}

/* The frame rendered as bands of full-width rows (trs_render_opts.window),
 * each written out before the next is rendered: PNG/TIFF/JPEG rows through
 * trs_image_stream, raw buffers appended.  Pixel for pixel the whole
 * frame's render.  0, or 1 after a message. */
static int render_bands(const frame_env *fe, const trs_camera *cam, int band_rows, const char *out,
                        const char *depth_out, const char *ids_out, const char *tris_out)
{
    trs_ctx *ctx = fe->ctx;
    trs_render_opts ro = *fe->ro;
    trs_render_buffers bufs;
    trs_render_stats st, sum;
    trs_image_stream *img = NULL;
    raw_out raw[3];
    const char *rawp[3] = {depth_out, ids_out, tris_out};
    const size_t rsz[3] = {sizeof(float), sizeof(int64_t), sizeof(int32_t)};
    size_t bpx = (size_t)ro.width * (size_t)band_rows, w;
    int channels = fe->transparent ? 4 : 3, y0, k, rc = 1;
    memset(&bufs, 0, sizeof bufs);
    memset(&sum, 0, sizeof sum);
    memset(raw, 0, sizeof raw);
    bufs.rgba = out ? malloc(bpx * 4) : NULL;
    bufs.depth = depth_out ? malloc(bpx * sizeof(float)) : NULL;
    bufs.fid = ids_out ? malloc(bpx * sizeof(int64_t)) : NULL;
    bufs.tri = tris_out ? malloc(bpx * sizeof(int32_t)) : NULL;
    if ((out && !bufs.rgba) || (depth_out && !bufs.depth) || (ids_out && !bufs.fid) || (tris_out && !bufs.tri)) {
        fprintf(stderr, "terrascene render: out of memory for %d x %d band buffers\n", ro.width, band_rows);
        goto done;
    }
    if (out && trs_image_stream_begin(ctx, out, ro.width, ro.height, channels, &img) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
        goto done;
    }
    for (k = 0; k < 3; k++)
        if (rawp[k] && !(raw[k].f = cli_out_open("render", rawp[k], "wb", &raw[k].of)))
            goto done;
    for (y0 = 0; y0 < ro.height; y0 += band_rows) {
        int rows = band_rows < ro.height - y0 ? band_rows : ro.height - y0;
        size_t npx = (size_t)ro.width * (size_t)rows;
        ro.window[0] = 0;
        ro.window[1] = y0;
        ro.window[2] = ro.width;
        ro.window[3] = rows;
        if (trs_scene_render(ctx, fe->scene, cam, &ro, &bufs, &st, NULL, NULL) != TRS_OK) {
            fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
            goto done;
        }
        sum.build_ms += st.build_ms;
        sum.render_ms += st.render_ms;
        sum.rays += st.rays;
        sum.shadow_rays += st.shadow_rays;
        sum.threads = st.threads;
        sum.triangles = st.triangles;
        if (img) {
            if (channels == 3) /* pack RGB in place */
                for (w = 0; w < npx; w++) {
                    bufs.rgba[3 * w] = bufs.rgba[4 * w];
                    bufs.rgba[3 * w + 1] = bufs.rgba[4 * w + 1];
                    bufs.rgba[3 * w + 2] = bufs.rgba[4 * w + 2];
                }
            if (trs_image_stream_write(ctx, img, rows, bufs.rgba, 0) != TRS_OK) {
                fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
                goto done;
            }
        }
        if (tris_out && fe->tri_src)
            for (w = 0; w < npx; w++)
                if (bufs.tri[w] >= 0)
                    bufs.tri[w] = fe->tri_src[bufs.tri[w]];
        for (k = 0; k < 3; k++)
            if (raw[k].f && raw_put(raw[k].f, k == 0 ? (const void *)bufs.depth : k == 1 ? (const void *)bufs.fid
                                                                                   : (const void *)bufs.tri,
                                    npx, rsz[k])) {
                fprintf(stderr, "terrascene render: cannot write %s\n", rawp[k]);
                goto done;
            }
    }
    if (fe->stats)
        fprintf(stderr,
                "{\"triangles\": %zu, \"build_ms\": %.3f, \"render_ms\": %.3f, \"rays\": %llu, "
                "\"mrays_per_s\": %.3f, \"threads\": %d, \"shadow_rays\": %llu, \"load_ms\": %.3f, "
                "\"prepare_ms\": %.3f, \"bands\": %d}\n",
                sum.triangles, sum.build_ms, sum.render_ms, (unsigned long long)sum.rays,
                sum.render_ms > 0 ? (double)sum.rays / (sum.render_ms * 1000.0) : 0.0, sum.threads,
                (unsigned long long)sum.shadow_rays, fe->load_ms, fe->prepare_ms,
                (ro.height + band_rows - 1) / band_rows);
    rc = 0;
    if (img) {
        int r = trs_image_stream_end(ctx, img);
        img = NULL;
        if (r != TRS_OK) {
            fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
            rc = 1;
        }
    }
    for (k = 0; k < 3; k++)
        if (raw[k].f) {
            raw[k].f = NULL;
            if (cli_out_close("render", &raw[k].of))
                rc = 1;
        }
done:
    trs_image_stream_abort(img);
    for (k = 0; k < 3; k++)
        if (raw[k].f)
            cli_out_discard(&raw[k].of);
    free(bufs.rgba);
    free(bufs.depth);
    free(bufs.fid);
    free(bufs.tri);
    return rc;
}

/* Render one frame with @p cam and write the outputs asked for (NULL: not
 * wanted) and the animation frame.  0, or 1 after a message. */
static int render_frame(const frame_env *fe, const trs_camera *cam, int ortho, const char *out,
                        const char *depth_out, const char *ids_out, const char *tris_out)
{
    trs_ctx *ctx = fe->ctx;
    const trs_render_opts *ro = fe->ro;
    trs_render_buffers bufs;
    trs_render_stats st;
    size_t npx = (size_t)ro->width * (size_t)ro->height;
    int rc = 1, band = fe->band_rows;
    if (band < 0) /* automatic: large stills */
        band = npx > RENDER_CLI_BAND_PIXELS ? RENDER_CLI_BAND_ROWS : 0;
    if (band > 0 && band < ro->height) {
        if (fe->anim) {
            fprintf(stderr, "terrascene render: an animation frame of %d x %d is not rendered by bands: give a "
                            "smaller frame\n", ro->width, ro->height);
            return 1;
        }
        if (ortho && out && (ext_is(out, "tif") || ext_is(out, "tiff"))) {
            fprintf(stderr, "terrascene render: the --ortho GeoTIFF %s (%d x %d) would be written by bands, which "
                            "GeoTIFF output does not do yet: give --band-rows 0 (the whole image in memory) or a "
                            "smaller --width\n", out, ro->width, ro->height);
            return 1;
        }
        return render_bands(fe, cam, band, out, depth_out, ids_out, tris_out);
    }
    memset(&bufs, 0, sizeof bufs);
    bufs.rgba = out || fe->anim ? frame_alloc(npx * 4) : NULL;
    bufs.depth = depth_out ? malloc(npx * sizeof(float)) : NULL;
    bufs.fid = ids_out ? malloc(npx * sizeof(int64_t)) : NULL;
    bufs.tri = tris_out ? malloc(npx * sizeof(int32_t)) : NULL;
    if (((out || fe->anim) && !bufs.rgba) || (depth_out && !bufs.depth) || (ids_out && !bufs.fid) ||
        (tris_out && !bufs.tri)) {
        fprintf(stderr, "terrascene render: out of memory for %d x %d buffers\n", ro->width, ro->height);
        goto freebufs;
    }
    if (trs_scene_render(ctx, fe->scene, cam, ro, &bufs, &st, NULL, NULL) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
        goto freebufs;
    }
    if (fe->stats) {
        fprintf(stderr,
                "{\"triangles\": %zu, \"build_ms\": %.3f, \"render_ms\": %.3f, \"rays\": %llu, "
                "\"mrays_per_s\": %.3f, \"threads\": %d, \"shadow_rays\": %llu, \"load_ms\": %.3f, "
                "\"prepare_ms\": %.3f}\n",
                st.triangles, st.build_ms, st.render_ms, (unsigned long long)st.rays,
                st.render_ms > 0 ? (double)st.rays / (st.render_ms * 1000.0) : 0.0, st.threads,
                (unsigned long long)st.shadow_rays, fe->load_ms, fe->prepare_ms);
    }
    rc = 0;
    if (fe->anim && trs_animation_add_frame(ctx, fe->anim, 4, bufs.rgba, 0) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
        rc = 1;
    }
    if (out) {
        int channels = fe->transparent ? 4 : 3;
        size_t w;
        if (channels == 3) /* pack RGB in place */
            for (w = 0; w < npx; w++) {
                bufs.rgba[3 * w] = bufs.rgba[4 * w];
                bufs.rgba[3 * w + 1] = bufs.rgba[4 * w + 1];
                bufs.rgba[3 * w + 2] = bufs.rgba[4 * w + 2];
            }
        if (ortho && (ext_is(out, "tif") || ext_is(out, "tiff"))) {
            trs_scene_info info;
            const char *crs = fe->crs;
            double gt[6];
            gt[0] = cam->ortho_extent[0];
            gt[1] = (cam->ortho_extent[2] - cam->ortho_extent[0]) / ro->width;
            gt[2] = 0;
            gt[3] = cam->ortho_extent[3];
            gt[4] = 0;
            gt[5] = -(cam->ortho_extent[3] - cam->ortho_extent[1]) / ro->height;
            if (!fe->mesh && trs_scene_get_info(ctx, fe->scene, &info) == TRS_OK && info.crs)
                crs = info.crs;
            if (trs_image_write_geotiff(ctx, out, ro->width, ro->height, channels, bufs.rgba, 0, gt, crs) !=
                TRS_OK) {
                fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
                rc = 1;
            }
        } else if (trs_image_write(ctx, out, ro->width, ro->height, channels, bufs.rgba, 0) != TRS_OK) {
            fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
            rc = 1;
        } else if (ortho) {
            fprintf(stderr, "terrascene render: warning: %s is not a GeoTIFF (.tif): written without georeferencing\n",
                    out);
        }
    }
    if (depth_out && write_raw(depth_out, bufs.depth, npx, sizeof(float))) {
        fprintf(stderr, "terrascene render: cannot write %s\n", depth_out);
        rc = 1;
    }
    if (ids_out && write_raw(ids_out, bufs.fid, npx, sizeof(int64_t))) {
        fprintf(stderr, "terrascene render: cannot write %s\n", ids_out);
        rc = 1;
    }
    if (tris_out && fe->tri_src) /* the OBJ's own triangle numbers */
        for (size_t px = 0; px < npx; px++)
            if (bufs.tri[px] >= 0)
                bufs.tri[px] = fe->tri_src[bufs.tri[px]];
    if (tris_out && write_raw(tris_out, bufs.tri, npx, sizeof(int32_t))) {
        fprintf(stderr, "terrascene render: cannot write %s\n", tris_out);
        rc = 1;
    }
freebufs:
    free(bufs.rgba);
    free(bufs.depth);
    free(bufs.fid);
    free(bufs.tri);
    return rc;
}

/* The --ortho camera over the scene's extent; without --height the frame's
 * height is set from its width for square pixels.  0, or 1 after a message. */
static int ortho_camera(frame_env *fe, trs_camera *cam)
{
    trs_render_opts *ro = fe->ro;
    if (trs_camera_ortho(fe->ctx, fe->scene, NULL, cam) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(fe->ctx));
        return 1;
    }
    if (!fe->have_height) {
        double px = (cam->ortho_extent[2] - cam->ortho_extent[0]) / ro->width;
        double hh = floor((cam->ortho_extent[3] - cam->ortho_extent[1]) / px + 0.5);
        ro->height = hh < 1 ? 1 : hh > RENDER_CLI_MAX_SIDE ? RENDER_CLI_MAX_SIDE : (int)hh;
        /* exactly square pixels: the extent keeps its top edge */
        cam->ortho_extent[1] = cam->ortho_extent[3] - ro->height * px;
    }
    return 0;
}

/* --views FILE / --orbit N: every frame in one run, outputs named
 * OUT_<name>.ext, and the animation.  0, 1 or 2 after a message. */
static int render_views(frame_env *fe, const trs_view *base, const char *views_csv, int orbit_n,
                        const char *out, const char *depth_out, const char *ids_out, const char *tris_out,
                        const char *animation, double fps, int quiet)
{
    trs_ctx *ctx = fe->ctx;
    rv_view *views = NULL;
    size_t nv = 0, k;
    int rc = 1;
    double aspect = (double)fe->ro->width / fe->ro->height;
    if (views_csv) {
        int r = rv_read_csv(views_csv, base, &views, &nv);
        if (r)
            return r < 0 ? 1 : r;
    } else {
        /* an orbit about one target at one distance: the framing of the
         * first azimuth, kept for every frame */
        trs_camera c0;
        trs_view v0;
        int digits = orbit_n > 1000 ? 4 : 3;
        if (base->has_pos || base->ortho) {
            fprintf(stderr, "terrascene render: --orbit turns an orbit camera: not with --pos/--look or --ortho\n");
            return 2;
        }
        if (trs_view_camera(ctx, fe->scene, base, aspect, &c0) != TRS_OK ||
            trs_view_from_camera(ctx, &c0, &v0) != TRS_OK) {
            fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
            return 1;
        }
        views = calloc((size_t)orbit_n, sizeof *views);
        if (!views) {
            fprintf(stderr, "terrascene render: out of memory\n");
            return 1;
        }
        nv = (size_t)orbit_n;
        for (k = 0; k < nv; k++) {
            views[k].view = v0;
            views[k].view.azimuth = fmod(v0.azimuth + 360.0 * (double)k / (double)orbit_n, 360.0);
            snprintf(views[k].name, sizeof views[k].name, "%0*zu", digits, k);
        }
    }
    if (animation && trs_animation_begin(ctx, animation, fe->ro->width, fe->ro->height, fps, &fe->anim) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
        free(views);
        return 1;
    }
    rc = 0;
    for (k = 0; k < nv && !rc; k++) {
        trs_camera cam;
        char *po = rv_frame_path(out, views[k].name), *pd = rv_frame_path(depth_out, views[k].name),
             *pi = rv_frame_path(ids_out, views[k].name), *pt = rv_frame_path(tris_out, views[k].name);
        if ((out && !po) || (depth_out && !pd) || (ids_out && !pi) || (tris_out && !pt)) {
            fprintf(stderr, "terrascene render: out of memory\n");
            rc = 1;
        } else if (trs_view_camera(ctx, fe->scene, &views[k].view, aspect, &cam) != TRS_OK) {
            fprintf(stderr, "terrascene render: view '%s'%s: %s\n", views[k].name, views_csv ? " (--views)" : "",
                    trs_ctx_errmsg(ctx));
            rc = 1;
        } else {
            if (!quiet)
                fprintf(stderr, "terrascene render: view %zu/%zu '%s'\n", k + 1, nv, views[k].name);
            int h = fe->ro->height;
            /* an ortho row sized as --ortho on the command line: square pixels
             * unless --height is given (an animation keeps one frame size) */
            if (views[k].view.ortho && !fe->have_height && !animation)
                rc = ortho_camera(fe, &cam);
            if (!rc)
                rc = render_frame(fe, &cam, views[k].view.ortho, po, pd, pi, pt);
            fe->ro->height = h;
        }
        free(po), free(pd), free(pi), free(pt);
    }
    if (fe->anim) {
        if (rc) {
            trs_animation_abort(fe->anim);
        } else if (trs_animation_end(ctx, fe->anim) != TRS_OK) {
            fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
            rc = 1;
        }
        fe->anim = NULL;
    }
    free(views);
    return rc;
}

/* What the command line asks for (render_parse fills it). */
typedef struct render_args {
    cli_inputs in;
    trs_render_opts ro;
    cli_stage_opts st;       /* --scale, --refine, --dem-tolerance, --mix */
    const char *out, *mesh, *texture, *scene_file, *depth_out, *ids_out, *tris_out, *views_csv,
        *animation;
    int orbit_n, band_rows, stats, transparent, ortho, stale_ok, have_height;
    double fps;
    trs_view view;           /* the camera request (unset fields: the library's defaults) */
    const char *build_opt;   /* the last build option given (refused with --scale) */
} render_args;

static void render_help(const cli_opt *opts)
{
    (void)opts; /* the help is prose, its options checked by tests/cli/test_cli_options.py */
    fputs(RENDER_HELP, stdout);
    fputs(cli_input_help(), stdout);
}

/* --sun az,alt: dst the azimuth, dst2 the altitude (degrees). */
static int parse_sun(const char *cmd, const cli_opt *row, const char *v)
{
    double v2[2];
    if (parse_vec(v, 2, v2) || !(v2[1] >= -90 && v2[1] <= 90)) {
        cli_opt_bad(cmd, row, v);
        return -1;
    }
    *(double *)row->dst = v2[0];
    *(double *)row->dst2 = v2[1];
    return 0;
}

/* The option table and the checks that join several options: 0, 1 (--help
 * printed) or 2 (usage error, printed). */
static int render_parse(render_args *ra, int argc, char **argv)
{
    static const int methods[] = {TRS_MAP_FLATTEN, TRS_MAP_PROJECTION};
    static const int shades[] = {TRS_SHADE_TEXTURE, TRS_SHADE_UNLIT, TRS_SHADE_STRETCH};
    static const int filters[] = {TRS_FILTER_BOX, TRS_FILTER_TENT};
    static const int mixes[] = {TRS_MIX_DOMINANT, TRS_MIX_STRIPS};
    trs_render_opts *ro = &ra->ro;
    trs_view *w = &ra->view;
    double pos[3], look[3], up[3] = {0, 0, 1}, target[3];
    const cli_opt *b;
    int rc;
    cli_opt opts[] = {
        CLI_STR("--output", "-o", &ra->out, "an image path", CLI_NOHELP),
        CLI_STR("--mesh", NULL, &ra->mesh, "an OBJ path", CLI_NOHELP),
        CLI_STR("--scene", NULL, &ra->scene_file, "a scene file from terrascene build", CLI_NOHELP),
        CLI_STR("--views", NULL, &ra->views_csv, "a CSV path", CLI_NOHELP),
        CLI_INT("--orbit", &ra->orbit_n, 1, 3600, "frames", CLI_NOHELP),
        CLI_STR("--animation", NULL, &ra->animation, "a GIF path", CLI_NOHELP),
        {.name = "--band-rows",
         .type = CLI_OPT_INT,
         .dst = &ra->band_rows,
         .lo = 0,
         .hi = RENDER_CLI_MAX_SIDE,
         .ival = TRS_RENDER_WINDOW_ALIGN,
         .note = "rows; 0: the whole image at once"},
        CLI_NUM("--fps", &ra->fps, 0.01, 100, 0, "frames per second", CLI_NOHELP),
        CLI_FLAG("--stale-ok", NULL, &ra->stale_ok, 1, CLI_NOHELP),
        CLI_STR("--texture", NULL, &ra->texture, "an image path", CLI_NOHELP),
        CLI_INT("--width", &ro->width, 1, RENDER_CLI_MAX_SIDE, "pixels, the largest image side", CLI_NOHELP),
        CLI_INT("--height", &ro->height, 1, RENDER_CLI_MAX_SIDE, "pixels, the largest image side",
                CLI_NOHELP),
        {.name = "--spp",
         .type = CLI_OPT_INT,
         .dst = &ro->spp,
         .lo = 1,
         .hi = 16,
         .choices = "1,4,9,16",
         .note = "samples per pixel"},
        CLI_VEC("--pos", pos, 3, "camera position, working CRS", CLI_NOHELP),
        CLI_VEC("--look", look, 3, "point looked at, working CRS", CLI_NOHELP),
        CLI_VEC("--up", up, 3, "up direction", CLI_NOHELP),
        CLI_VEC("--target", target, 3, "orbit centre, working CRS", CLI_NOHELP),
        CLI_NUM("--vfov", &w->vfov, 0, 180, CLI_OPT_LO_OPEN | CLI_OPT_HI_OPEN, "degrees", CLI_NOHELP),
        CLI_NUM("--azimuth", &w->azimuth, -HUGE_VAL, HUGE_VAL, 0, "degrees clockwise from north", CLI_NOHELP),
        CLI_NUM("--tilt", &w->tilt, 0, 180, CLI_OPT_HI_OPEN, "degrees from straight down", CLI_NOHELP),
        CLI_NUM("--distance", &w->distance, 0, HUGE_VAL, CLI_OPT_LO_OPEN, "metres", CLI_NOHELP),
        CLI_FLAG("--ortho", NULL, &ra->ortho, 1, CLI_NOHELP),
        CLI_ENUM("--method", &ro->method, "flatten|projection", methods, CLI_NOHELP),
        CLI_CUSTOM("--scale", &ra->st.uv_scale, &ra->st.uv_metres, cli_opt_scale, "fit or metric[:METRES]",
                   CLI_NOHELP),
        CLI_NUM("--dem-tolerance", &ra->st.dem_tolerance, 1e-6, 1e6, 0, "metres", CLI_NOHELP),
        CLI_ENUM("--mix", &ra->st.mix, "dominant|strips", mixes, CLI_NOHELP),
        CLI_INT("--refine", &ra->st.refine, 0, 1000, "ARAP iterations", CLI_NOHELP),
        CLI_ENUM("--shade", &ro->shade, "texture|unlit|stretch", shades, CLI_NOHELP),
        CLI_ENUM("--filter", &ro->filter, "box|tent", filters, CLI_NOHELP),
        CLI_CUSTOM("--sun", &ro->sun_azimuth, &ro->sun_altitude, parse_sun,
                   "azimuth,altitude in degrees, altitude in [-90, 90]", CLI_NOHELP),
        CLI_FLAG("--shadows", NULL, &ro->shadows, 1, CLI_NOHELP),
        CLI_FLAG("--flat", NULL, &ro->smooth_normals, 0, CLI_NOHELP),
        CLI_FLAG("--preview", NULL, &ro->preview, 1, CLI_NOHELP),
        CLI_NUM("--exaggeration", &ro->exaggeration, 0, HUGE_VAL, CLI_OPT_LO_OPEN, "a factor", CLI_NOHELP),
        CLI_NUM("--haze", &ro->haze, 0, HUGE_VAL, 0, "density per km", CLI_NOHELP),
        CLI_FLAG("--outlines", NULL, &ro->outlines, 1, CLI_NOHELP),
        CLI_NUM("--outline-width", &ro->outline_width, 0, HUGE_VAL, CLI_OPT_LO_OPEN, "pixels", CLI_NOHELP),
        CLI_FLAG("--transparent", NULL, &ra->transparent, 1, CLI_NOHELP),
        CLI_STR("--depth", NULL, &ra->depth_out, "a path", CLI_NOHELP),
        CLI_STR("--ids", NULL, &ra->ids_out, "a path", CLI_NOHELP),
        CLI_STR("--tris", NULL, &ra->tris_out, "a path", CLI_NOHELP),
        CLI_FLAG("--stats", NULL, &ra->stats, 1, CLI_NOHELP),
        CLI_END,
    };
    memset(ra, 0, sizeof *ra);
    cli_inputs_init(&ra->in);
    trs_render_opts_init(ro);
    cli_stage_opts_init(&ra->st);
    trs_view_init(w);
    w->azimuth = w->tilt = w->distance = w->vfov = NAN; /* not given: the library's policy */
    ra->band_rows = -1;
    ra->fps = 10;
    rc = cli_opt_parse("render", opts, &ra->in, argc, argv, render_help);
    if (rc)
        return rc;
    ra->have_height = cli_opt_find(opts, "--height")->given != 0;
    for (b = opts; b->name; b++) /* the last build option given */
        if (b->given && (b->dst == &ra->st.uv_scale || b->dst == &ra->st.dem_tolerance ||
                         b->dst == &ra->st.mix || b->dst == &ra->st.refine) &&
            (!ra->build_opt || b->given > cli_opt_find(opts, ra->build_opt)->given))
            ra->build_opt = b->name;
    if (cli_opt_find(opts, "--target")->given)
        memcpy(w->target, target, sizeof target);
    if ((cli_opt_find(opts, "--pos")->given != 0) != (cli_opt_find(opts, "--look")->given != 0))
        return usage_err("--pos and --look go together", NULL);
    if (cli_opt_find(opts, "--pos")->given) {
        w->has_pos = 1;
        memcpy(w->pos, pos, sizeof pos);
        memcpy(w->look, look, sizeof look);
        memcpy(w->up, up, sizeof up);
    }
    w->ortho = ra->ortho;
    return 0;
}

/* The checks that join several options: 0, or 2 after a message. */
static int render_check(const render_args *ra)
{
    const cli_inputs *in = &ra->in;
    if (!ra->out && !ra->depth_out && !ra->ids_out && !ra->tris_out && !ra->animation)
        return usage_err("nothing to write: give -o OUT (or --depth/--ids/--tris/--animation)", NULL);
    if (ra->views_csv && ra->orbit_n)
        return usage_err("--views and --orbit: give one of them", NULL);
    if (ra->animation && !ra->views_csv && !ra->orbit_n)
        return usage_err("--animation assembles the frames of --views or --orbit", NULL);
    if (ra->scene_file && (ra->mesh || in->parcels || in->elevation || in->textures))
        return usage_err("--scene renders a built scene: give it without --mesh or input options", NULL);
    if (ra->scene_file && ra->build_opt) {
        fprintf(stderr, "terrascene render: %s is a build option: give it to terrascene build (the scene file "
                        "holds the texture coordinates and TIN as built)\n", ra->build_opt);
        return 2;
    }
    if (ra->stale_ok && !ra->scene_file)
        return usage_err("--stale-ok goes with --scene", NULL);
    if (ra->out && ra->transparent && (ext_is(ra->out, "jpg") || ext_is(ra->out, "jpeg")))
        return usage_err("--transparent needs an output with alpha (PNG, TIFF, EXR), not JPEG", NULL);
    {
        const char *outs[5] = {ra->out, ra->depth_out, ra->ids_out, ra->tris_out, ra->animation},
                   *extra[4] = {ra->mesh, ra->texture, ra->scene_file, ra->views_csv};
        if (cli_out_check("render", in, outs, 5, extra, 4))
            return 2;
    }
    return 0;
}

/* A scene file (--scene): read, checked against its inputs, its render
 * state prepared; the times for --stats.  0, or 1 after a message. */
static int load_scene_file(trs_ctx *ctx, const render_args *ra, trs_scene **scene, double *load_ms,
                           double *prepare_ms)
{
    trs_scene_load_opts lo;
    trs_uv_view uvv;
    double t = now_s();
    trs_scene_load_opts_init(&lo);
    lo.check = ra->stale_ok ? TRS_SCENE_CHECK_WARN : TRS_SCENE_CHECK_INPUTS;
    lo.methods = 1u << ra->ro.method; /* the other mapping is not read */
    if (trs_scene_load(ctx, ra->scene_file, &lo, scene) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s%s\n", trs_ctx_errmsg(ctx),
                strstr(trs_ctx_errmsg(ctx), "out of date") ? " (terrascene build; or --stale-ok)" : "");
        return 1;
    }
    if (trs_scene_get_uv(ctx, *scene, ra->ro.method, &uvv) != TRS_OK) {
        fprintf(stderr, "terrascene render: scene file '%s' has no %s texture coordinates\n", ra->scene_file,
                ra->ro.method == TRS_MAP_PROJECTION ? "projection" : "flattening");
        return 1;
    }
    *load_ms = 1000.0 * (now_s() - t);
    t = now_s();
    /* what these options need, nothing more (no stretch, no outline
     * masks unless asked): the BVH and the textures come from the file */
    if (trs_scene_prepare_render_opts(ctx, *scene, &ra->ro, NULL) != TRS_OK) {
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(ctx));
        return 1;
    }
    *prepare_ms = 1000.0 * (now_s() - t);
    return 0;
}

/* The scene to render: a scene file, an OBJ mesh, or the inputs read and
 * run through the stages a render needs.  0, 1 or 2 after a message. */
static int render_load(trs_ctx *ctx, const render_args *ra, trs_scene **scene, int32_t **tri_src,
                       double *load_ms, double *prepare_ms)
{
    const cli_inputs *in = &ra->in;
    unsigned methods;
    if (ra->scene_file)
        return load_scene_file(ctx, ra, scene, load_ms, prepare_ms);
    if (ra->mesh)
        return mesh_scene(ctx, ra->mesh, ra->texture, scene, tri_src);
    if (!in->parcels) {
        fprintf(stderr, "terrascene render: give the inputs (--parcels, --elevation, --textures) "
                        "or --mesh M.obj\n");
        return 2;
    }
    if (cli_load_scene(ctx, in, CLI_NEED_ELEVATION | (in->textures ? CLI_NEED_TEXTURES : 0u), scene))
        return 1;
    /* the stages a render needs, by the library's stage runner */
    methods = ra->ro.shade != TRS_SHADE_UNLIT || in->textures ? 1u << ra->ro.method : 0u;
    return cli_run_stages("render", ctx, *scene, in, &ra->st, methods, methods != 0);
}

/* One view (the command line's camera) or the --views / --orbit frames,
 * rendered and written.  0, 1 or 2 after a message. */
static int render_outputs(frame_env *fe, render_args *ra)
{
    trs_render_opts *ro = &ra->ro;
    trs_camera cam;
    if (ra->views_csv || ra->orbit_n)
        return render_views(fe, &ra->view, ra->views_csv, ra->orbit_n, ra->out, ra->depth_out, ra->ids_out,
                            ra->tris_out, ra->animation, ra->fps, ra->in.quiet);
    if (ra->ortho) {
        if (ortho_camera(fe, &cam))
            return 1;
    } else if (trs_view_camera(fe->ctx, fe->scene, &ra->view, (double)ro->width / ro->height, &cam) != TRS_OK) {
        /* one view request: the policy (defaults, framing) is the library's */
        fprintf(stderr, "terrascene render: %s\n", trs_ctx_errmsg(fe->ctx));
        return 1;
    }
    return render_frame(fe, &cam, ra->ortho, ra->out, ra->depth_out, ra->ids_out, ra->tris_out);
}

int cmd_render(int argc, char **argv)
{
    render_args ra;
    trs_ctx *ctx = NULL;
    trs_scene *scene = NULL;
    int32_t *tri_src = NULL;
    frame_env fe;
    int rc;
    rc = render_parse(&ra, argc, argv);
    if (rc)
        return rc == 1 ? 0 : rc;
    if ((rc = render_check(&ra)) != 0)
        return rc;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        fprintf(stderr, "terrascene render: out of memory\n");
        return 1;
    }
    trs_ctx_set_threads(ctx, ra.in.threads);
    trs_ctx_set_log(ctx, cli_log, NULL);
    memset(&fe, 0, sizeof fe);
    rc = render_load(ctx, &ra, &scene, &tri_src, &fe.load_ms, &fe.prepare_ms);
    if (!rc) { /* no output over a texture image (known now that the table is read) */
        const char *outs[5] = {ra.out, ra.depth_out, ra.ids_out, ra.tris_out, ra.animation};
        rc = cli_out_check_images("render", ctx, scene, outs, 5);
    }
    if (!rc) {
        fe.ctx = ctx;
        fe.scene = scene;
        fe.ro = &ra.ro;
        fe.transparent = ra.transparent;
        fe.stats = ra.stats;
        fe.crs = ra.in.crs;
        fe.mesh = ra.mesh != NULL;
        fe.tri_src = tri_src;
        fe.band_rows = ra.band_rows;
        fe.have_height = ra.have_height;
        ra.ro.composite_sky = !ra.transparent;
        rc = render_outputs(&fe, &ra);
    }
    trs_free(tri_src); /* objload allocates with the core's allocator */
    trs_scene_destroy(scene);
    trs_ctx_destroy(ctx);
    return rc;
}
