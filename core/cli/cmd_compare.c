/* cmd_compare.c - `terrascene compare`: flattening vs. top-down projection
 * (ArcScene-style draping) on the user's land or on developable test
 * surfaces with a known exact unfolding.  GPL-2.0-or-later.
 *
 *   terrascene compare [input options] -o DIR [--write-stretch]
 *   terrascene compare --synthetic ridge|cylinder|cone|three-triangles -o DIR
 *
 * Writes into DIR: overview.png (and closeup.png of the steepest parcel),
 * both methods side by side, same camera and light; heatmap_flatten.png,
 * heatmap_projection.png (render W x H on top, legend below) and
 * heatmaps.png; tris.i32 (per pixel of the heat maps: 0-based face index in
 * flatten.obj / projection.obj, -1 nothing hit, -2 land outside parcels);
 * snr.png (the unlit renders the SNR compares); metrics.csv; summary.md;
 * summary.json; flatten.obj / projection.obj (+ .mtl, the layout of
 * `terrascene flatten -o`); reference.obj in synthetic mode.
 *
 * SNR_rms protocol (the README section "Does flattening help?"): the reference texture mapping is the
 * exact unfolding (synthetic surfaces) or, on real land that has none, the
 * converged as-rigid-as-possible map (--reference-refine iterations).  Each
 * surface's reference is scaled to one texture repeat over its longest
 * side; each method's texture coordinates are aligned to it per surface by
 * the least-squares similarity without reflection (compare_synth.c); the
 * three versions are rendered unlit with the same camera and compared as
 * Rec. 709 luma over the pixels whose centre ray hits the surface and that
 * are fully covered.  The protocol's steps and rules are the library's
 * (trs_compare_run, _reference, _align, _snr, _snr_pool, _snr_counts,
 * _steepest_parcel, _parcel_camera, _texture); this file orders them and
 * draws and writes the reports. */
#include "cli_opt.h"
#include "cli_out.h"
#include "compare_lib.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/** Render size and samples per pixel of each panel (defaults). */
/* a number macro as a string literal (the --help defaults) */
#define CMP_STR_(x) #x
#define CMP_XSTR(x) CMP_STR_(x)
#define CMP_DEFAULT_W 960
#define CMP_DEFAULT_H 640
#define CMP_DEFAULT_SPP 4
/** ARAP iterations of the reference map on real terrain (no exact unfolding). */
#define CMP_REF_REFINE TRS_COMPARE_REF_REFINE
/** Side of the procedural texture (pixels; the library's). */
#define CMP_TEX_SIDE TRS_COMPARE_TEXTURE_SIDE
/** Label scale of the bitmap font in figures (pixel size of one font dot). */
#define CMP_FONT 2
/** Rows listed in summary.md's worst-parcel tables. */
#define CMP_WORST 10

static const char *CMD = "compare";
static const char *METHOD_NAME[2] = {"flatten", "projection"};
static const uint8_t PANEL_BG[3] = {214, 226, 238};
static const uint8_t FIG_BG[3] = {250, 250, 250};
static const uint8_t INK[3] = {20, 20, 20};

/* The texture of the SNR renders: RGBA8, w x h, tightly packed. */
typedef struct cmp_texture {
    int w, h;
    uint8_t *rgba;
} cmp_texture;

typedef struct cmp_opts {
    const char *outdir, *synthetic, *texture, *field;
    int width, height, spp, refine, ref_refine, method, write_stretch;
    double offset[2];
} cmp_opts;

/* The mesh compared: borrowed arrays (TIN view or the synthetic mesh). */
typedef struct cmp_mesh {
    size_t nv, nt, nparcels;
    const double *xyz;   /* relative to origin */
    double origin[3];
    const int32_t *tri;
    const size_t *pstart; /* nparcels + 1 */
    int64_t *fid;         /* owned, per parcel */
} cmp_mesh;

typedef struct cmp_method {
    const double *uv;       /* borrowed, 6 per triangle */
    const int32_t *comp;    /* borrowed */
    const double *tri_l2;   /* per triangle, NaN outside (borrowed from cmp) */
    trs_distortion total;   /* the clean parcels' (all when none is flagged) */
    trs_distortion total_all; /* every parcel's */
    trs_distortion *parcel; /* nparcels */
    double *aligned;        /* 6 per parcel triangle: aligned to the reference */
    double sim[4];          /* synthetic: the alignment (one surface) */
    double snr;
    int snr_exact;          /* renders identical: snr is a lower bound */
    double snr_steep;       /* pooled over the steepest quarter of the parcels */
    int snr_steep_exact;
    double snr_close;       /* close-up view of the steepest parcel */
    int snr_close_exact;
    uint8_t *over, *close, *unlit; /* RGBA renders */
} cmp_method;

typedef struct cmp_run {
    cmp_opts o;
    trs_ctx *ctx;
    trs_scene *scene;
    int synthetic;
    trs_synth_surface syn;
    double *syn_xyz; /* synthetic vertices with the offset (absolute) */
    cmp_mesh m;
    size_t np_tri;   /* triangles of parcels: pstart[nparcels] */
    size_t *pvert;
    double *pslope, *parea;
    const char **pveg;
    size_t *ptex;
    cmp_method M[2];
    trs_compare *cmp;          /* the library's comparison */
    trs_compare_summary sum;
    trs_compare_parcel *cpar;  /* nparcels */
    double *ref;     /* 6 per parcel triangle, normalised reference */
    double ref_l2;   /* stretch of the reference map */
    double *ref_pl2; /* per parcel: the reference map's L2 stretch */
    size_t snr_ok_parcels;        /* real land: parcels whose reference is less stretched
                                     than both methods (SNR counted there) */
    size_t ref_beaten[2];         /* parcels where a method is no more stretched than the reference */
    double snr_ok[2];             /* pooled SNR over those parcels */
    int snr_ok_exact[2];
    size_t snr_ok_pixels;
    char lab_over[2][200], lab_close[2][200], lab_heat[2][200]; /* per method, as drawn */
    uint8_t *ref_rgba;
    size_t snr_pixels, nsurf, snr_close_pixels;
    double *snr_acc;  /* 3 per parcel: sum ref^2, sum diff^2 flatten, projection */
    size_t *snr_px;   /* SNR pixels per parcel */
    size_t steep_q;   /* parcels in the steepest quarter */
    double steep_q_slope; /* their smallest mean slope */
    cmp_texture tex;
    char tex_desc[1024];
    trs_camera cam_over, cam_close;
    int have_close;
    size_t steep;
    int32_t *tris_buf;
    int32_t *obj_face; /* per triangle: face index in the OBJs, -1 outside */
    int wrote_field;
    char field_used[64];
    int quiet;
} cmp_run;

/* ---- small helpers ---------------------------------------------------------- */

static int fail(cmp_run *r, const char *what)
{
    cli_error(CMD, "%s: %s", what, trs_ctx_errmsg(r->ctx));
    return 1;
}

static int nomem(void)
{
    cli_error(CMD, "out of memory");
    return 1;
}

static char *path_in(const cmp_run *r, const char *name)
{
    size_t n = strlen(r->o.outdir) + strlen(name) + 2;
    char *p = trs_alloc_array(n, 1);
    if (p)
        snprintf(p, n, "%s/%s", r->o.outdir, name);
    return p;
}

/* Output files go through a temporary file renamed when complete
 * (cli_out.h); the open ones are kept here, looked up by their FILE. */
#define CMP_OPEN_OUTS 4
static cli_outfile open_outs[CMP_OPEN_OUTS];
static char *open_paths[CMP_OPEN_OUTS];

static FILE *open_out(const cmp_run *r, const char *name)
{
    char *p = path_in(r, name);
    FILE *f = NULL;
    int k;
    if (!p) {
        cli_error(CMD, "out of memory");
        return NULL;
    }
    for (k = 0; k < CMP_OPEN_OUTS && open_outs[k].f; k++)
        ;
    if (k == CMP_OPEN_OUTS) {
        cli_error(CMD, "cannot write %s: too many files open", p);
        trs_free(p);
        return NULL;
    }
    f = cli_out_open(CMD, p, "wb", &open_outs[k]);
    if (f)
        open_paths[k] = p;
    else
        trs_free(p);
    return f;
}

static int close_out(FILE *f, const cmp_run *r, const char *name)
{
    int k, rc;
    (void)r;
    (void)name;
    for (k = 0; k < CMP_OPEN_OUTS && open_outs[k].f != f; k++)
        ;
    if (k == CMP_OPEN_OUTS)
        return 1;
    rc = cli_out_close(CMD, &open_outs[k]);
    trs_free(open_paths[k]);
    open_paths[k] = NULL;
    return rc;
}

/* Give up an open output (the temporary file is removed). */
static void discard_out(FILE *f)
{
    int k;
    for (k = 0; k < CMP_OPEN_OUTS && open_outs[k].f != f; k++)
        ;
    if (k == CMP_OPEN_OUTS)
        return;
    cli_out_discard(&open_outs[k]);
    trs_free(open_paths[k]);
    open_paths[k] = NULL;
}

static int mkdir_p(const char *dir)
{
    char buf[4096];
    size_t i, n = strlen(dir);
    struct stat st;
    if (n == 0 || n >= sizeof buf)
        return -1;
    memcpy(buf, dir, n + 1);
    for (i = 1; i <= n; i++)
        if (buf[i] == '/' || buf[i] == '\0') {
            char c = buf[i];
            buf[i] = '\0';
            if (mkdir(buf, 0777) && errno != EEXIST)
                return -1;
            buf[i] = c;
        }
    return stat(dir, &st) == 0 && S_ISDIR(st.st_mode) ? 0 : -1;
}

/* A JSON number that always reads back as a float ("1.0", not "1"). */
static void jnum(FILE *f, double v)
{
    char b[40];
    if (!isfinite(v)) {
        fputs("null", f);
        return;
    }
    snprintf(b, sizeof b, "%.10g", v);
    fputs(b, f);
    if (!strpbrk(b, ".eEn"))
        fputs(".0", f);
}

/* A CSV number: empty for NaN, "inf" for +inf (identical SNR renders). */
static void csvnum(FILE *f, double v)
{
    if (isfinite(v))
        fprintf(f, "%.12g", v);
    else if (isinf(v) && v > 0)
        fputs("inf", f);
}

/* ---- procedural texture ---------------------------------------------------------
 * Tileable 512 x 512 structure at several scales (so that stretch changes
 * what a pixel sees): a 64-pixel checker, crop-row-like sinusoidal stripes,
 * and 4-pixel value noise. */
/* The built-in texture of the SNR renders (the library's trs_compare_texture). */
static int make_texture(cmp_texture *img)
{
    const int n = TRS_COMPARE_TEXTURE_SIDE;
    img->rgba = trs_alloc_array((size_t)n * n, 4);
    if (!img->rgba)
        return TRS_ERR_NOMEM;
    img->w = img->h = n;
    trs_compare_texture(img->rgba);
    return TRS_OK;
}

static int set_texture(cmp_run *r, trs_scene *s)
{
    int64_t id = 1;
    const char *veg = "compare";
    const char *path = r->tex_desc;
    if (trs_scene_set_textures(r->ctx, s, 1, &id, &veg, &path) ||
        trs_scene_set_texture_rgba(r->ctx, s, 0, (size_t)r->tex.w, (size_t)r->tex.h, r->tex.rgba,
                                   4 * (size_t)r->tex.w))
        return fail(r, "setting the texture");
    return 0;
}

/* ---- loading ------------------------------------------------------------------ */

static int load_synthetic(cmp_run *r)
{
    size_t i;
    int rc = trs_synth_make(r->ctx, r->o.synthetic, &r->syn);
    if (rc == TRS_ERR_MISUSE) {
        cli_error(CMD, "--synthetic: unknown surface '%s' (ridge, cylinder, cone, three-triangles)",
                  r->o.synthetic);
        return 2;
    }
    if (rc)
        return nomem();
    r->syn_xyz = trs_alloc_array(3 * r->syn.nv, sizeof(double));
    r->m.fid = trs_alloc_zero(1, sizeof(int64_t));
    r->m.pstart = NULL;
    if (!r->syn_xyz || !r->m.fid)
        return nomem();
    for (i = 0; i < r->syn.nv; i++) {
        r->syn_xyz[3 * i] = r->syn.xyz[3 * i] + r->o.offset[0];
        r->syn_xyz[3 * i + 1] = r->syn.xyz[3 * i + 1] + r->o.offset[1];
        r->syn_xyz[3 * i + 2] = r->syn.xyz[3 * i + 2];
    }
    if (trs_scene_create_from_mesh(r->ctx, r->syn.nv, r->syn_xyz, r->syn.nt, r->syn.tri, NULL,
                                   &r->scene))
        return fail(r, "making the surface's scene");
    if (set_texture(r, r->scene))
        return 1;
    /* the mesh as compared: relative to the offset (the OBJs add it back) */
    r->m.nv = r->syn.nv;
    r->m.nt = r->syn.nt;
    r->m.nparcels = 1;
    r->m.xyz = r->syn.xyz;
    r->m.origin[0] = r->o.offset[0];
    r->m.origin[1] = r->o.offset[1];
    r->m.origin[2] = 0;
    r->m.tri = r->syn.tri;
    return 0;
}

static size_t synth_pstart[2];

static int load_scene(cmp_run *r, cli_inputs *in)
{
    trs_select_opts so;
    trs_tin_opts to;
    trs_tin_view tv;
    size_t i;
    if (cli_load_scene(r->ctx, in, CLI_NEED_ELEVATION | CLI_NEED_TEXTURES, &r->scene))
        return 1;
    trs_select_opts_init(&so);
    so.unused_type = in->unused_type;
    if (trs_scene_select_textures(r->ctx, r->scene, &so))
        return fail(r, "selecting textures");
    trs_tin_opts_init(&to);
    if (trs_scene_build_tin(r->ctx, r->scene, &to, r->quiet ? NULL : cli_progress, NULL))
        return fail(r, "building the TIN");
    if (trs_scene_get_tin(r->ctx, r->scene, &tv))
        return fail(r, "reading the TIN");
    r->m.nv = tv.vertices;
    r->m.nt = tv.triangles;
    r->m.nparcels = tv.parcels;
    r->m.xyz = tv.xyz;
    memcpy(r->m.origin, tv.origin, sizeof r->m.origin);
    r->m.tri = tv.tris;
    r->m.pstart = tv.parcel_tri_start;
    r->m.fid = trs_alloc_array(tv.parcels ? tv.parcels : 1, sizeof(int64_t));
    if (!r->m.fid)
        return nomem();
    for (i = 0; i < tv.parcels; i++)
        if (trs_scene_parcel_fid(r->ctx, r->scene, i, &r->m.fid[i]))
            return fail(r, "reading parcel ids");
    return 0;
}

/* ---- texture coordinates and metrics --------------------------------------------- */

static int flatten_method(cmp_run *r, int method, int refine)
{
    trs_flatten_opts fo;
    trs_flatten_opts_init(&fo);
    fo.method = method;
    if (refine >= 0)
        fo.refine = refine;
    if (trs_scene_flatten(r->ctx, r->scene, &fo, r->quiet ? NULL : cli_progress, NULL))
        return fail(r, method == TRS_MAP_FLATTEN ? "flattening" : "projecting");
    return 0;
}

/* The library's comparison (trs_compare_run): per parcel both methods'
 * figures, slopes and the artefact flag; per triangle the L2 stretch; the
 * robust figures and the verdict.  Also the texture coordinates used for
 * the OBJs, alignment and renders. */
static int compare_stage(cmp_run *r)
{
    size_t p;
    int mth;
    for (mth = 0; mth < 2; mth++) {
        cmp_method *M = &r->M[mth];
        trs_uv_view uv;
        if (trs_scene_get_uv(r->ctx, r->scene, mth, &uv))
            return fail(r, "reading texture coordinates");
        if (uv.triangles != r->m.nt) {
            cli_error(CMD, "internal: %zu uv triangles for %zu TIN triangles", uv.triangles,
                      r->m.nt);
            return 1;
        }
        M->uv = uv.uv;
        M->comp = uv.tri_component;
    }
    if (trs_compare_run(r->ctx, r->scene, NULL, &r->cmp) ||
        trs_compare_get_summary(r->ctx, r->cmp, &r->sum))
        return fail(r, "comparing the methods");
    r->cpar = trs_alloc_zero(r->m.nparcels ? r->m.nparcels : 1, sizeof *r->cpar);
    for (mth = 0; mth < 2; mth++)
        r->M[mth].parcel = trs_alloc_zero(r->m.nparcels ? r->m.nparcels : 1, sizeof(trs_distortion));
    if (!r->cpar || !r->M[0].parcel || !r->M[1].parcel)
        return nomem();
    for (p = 0; p < r->m.nparcels; p++) {
        if (trs_compare_get_parcel(r->ctx, r->cmp, p, &r->cpar[p]))
            return fail(r, "comparing the methods");
        for (mth = 0; mth < 2; mth++)
            r->M[mth].parcel[p] = r->cpar[p].method[mth];
    }
    for (mth = 0; mth < 2; mth++) {
        r->M[mth].tri_l2 = trs_compare_triangle_l2(r->cmp, mth, NULL);
        r->M[mth].total = r->sum.clean[mth].total;
        r->M[mth].total_all = r->sum.all[mth].total;
    }
    return 0;
}

static int parcel_stats(cmp_run *r)
{
    size_t p, np = r->m.nparcels;
    r->pvert = trs_alloc_zero(np ? np : 1, sizeof *r->pvert);
    r->pslope = trs_alloc_zero(np ? np : 1, sizeof *r->pslope);
    r->parea = trs_alloc_zero(np ? np : 1, sizeof *r->parea);
    r->pveg = trs_alloc_zero(np ? np : 1, sizeof *r->pveg);
    r->ptex = trs_alloc_zero(np ? np : 1, sizeof *r->ptex);
    if (!r->pvert || !r->pslope || !r->parea || !r->pveg || !r->ptex)
        return nomem();
    for (p = 0; p < np; p++) {
        r->pvert[p] = r->cpar[p].vertices;
        r->pslope[p] = r->cpar[p].mean_slope_deg;
        r->parea[p] = r->cpar[p].surface_area;
        if (r->synthetic) {
            r->pveg[p] = "synthetic";
            r->ptex[p] = 0;
        } else if (trs_scene_parcel_texture(r->ctx, r->scene, p, &r->ptex[p], &r->pveg[p])) {
            r->pveg[p] = "";
            r->ptex[p] = 0;
        }
    }
    r->steep = trs_compare_steepest_parcel(r->cmp);
    return 0;
}

/* ---- reference map and alignment ---------------------------------------------------- */

/* Scale each surface of the reference to metres and align each method to it
 * per surface (the library's trs_compare_align).  The texture scale of a
 * view is set when rendering (snr_view). */
static int align_methods(cmp_run *r)
{
    size_t n = r->np_tri;
    const double *uv[2];
    double *al[2], sim[8] = {1, 0, 0, 0, 1, 0, 0, 0};
    int mth;
    for (mth = 0; mth < 2; mth++) {
        r->M[mth].aligned = trs_alloc_array(6 * (n ? n : 1), sizeof(double));
        if (!r->M[mth].aligned)
            return nomem();
        uv[mth] = r->M[mth].uv;
        al[mth] = r->M[mth].aligned;
    }
    if (trs_compare_align(r->ctx, r->scene, r->ref, 2, uv, al, sim, &r->nsurf))
        return fail(r, "aligning the maps to the reference");
    for (mth = 0; mth < 2; mth++)
        memcpy(r->M[mth].sim, sim + 4 * mth, sizeof r->M[mth].sim);
    return 0;
}

/* The SNR reference map (the library's trs_compare_reference): the exact
 * unfolding of a synthetic surface, the refined ARAP map on real land. */
static int make_reference(cmp_run *r)
{
    size_t n = r->np_tri, np = r->m.nparcels;
    r->ref = trs_alloc_array(6 * (n ? n : 1), sizeof(double));
    r->ref_pl2 = trs_alloc_zero(np ? np : 1, sizeof *r->ref_pl2);
    if (!r->ref || !r->ref_pl2)
        return nomem();
    if (trs_compare_reference(r->ctx, r->scene, r->synthetic ? &r->syn : NULL, r->o.ref_refine,
                              r->quiet ? NULL : cli_progress, NULL, r->ref, &r->ref_l2,
                              r->ref_pl2))
        return fail(r, "making the SNR reference map");
    return 0;
}

/* ---- OBJ output (the layout of `terrascene flatten -o`) ----------------------------- */

/* Material name of texture row @p row: its vegetation type, with characters
 * other than [A-Za-z0-9_-] replaced by '_' (as `terrascene flatten`). */
static void mtl_name(const cmp_run *r, size_t row, char *buf, size_t n)
{
    int64_t id;
    const char *veg = NULL, *path, *s;
    size_t i = 0;
    if (r->synthetic) {
        snprintf(buf, n, "texture");
        return;
    }
    if (trs_scene_texture_row(r->ctx, r->scene, row, &id, &veg, &path))
        veg = NULL;
    for (s = veg ? veg : ""; *s && i + 1 < n; s++)
        buf[i++] = ((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') ||
                    *s == '-' || *s == '_')
                       ? *s
                       : '_';
    buf[i] = 0;
    if (!i)
        snprintf(buf, n, "texture_%zu", row);
}

static int write_mtl(cmp_run *r, const char *name)
{
    FILE *f = open_out(r, name);
    size_t i, ntex = 0;
    if (!f)
        return 1;
    fprintf(f, "# terrascene compare: one material per texture image\n");
    if (r->synthetic) {
        fprintf(f, "newmtl texture\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd texture.png\n");
    } else {
        trs_scene_info info;
        if (!trs_scene_get_info(r->ctx, r->scene, &info))
            ntex = info.textures;
        for (i = 0; i < ntex; i++) {
            int64_t id;
            const char *veg, *path;
            if (trs_scene_texture_row(r->ctx, r->scene, i, &id, &veg, &path))
                continue;
            char mn[128];
            mtl_name(r, i, mn, sizeof mn);
            fprintf(f, "\nnewmtl %s\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd %s\n", mn,
                    path);
        }
    }
    return close_out(f, r, name);
}

/* Faces in parcel order, within a parcel by surface (component); the same
 * face order (r->obj_face) and group names for every file. */
static int write_obj(cmp_run *r, const char *name, const char *mtl, const double *uv6,
                     const int32_t *comp, const char *what)
{
    FILE *f = open_out(r, name);
    int32_t *vt_of = trs_alloc_array(r->m.nv ? r->m.nv : 1, sizeof *vt_of);
    int32_t *v_of = trs_alloc_array(r->m.nv ? r->m.nv : 1, sizeof *v_of);
    size_t *vt_stamp = trs_alloc_zero(r->m.nv ? r->m.nv : 1, sizeof *vt_stamp);
    size_t p, t, v, nvt = 0, stamp = 0, face = 0, nvo = 0;
    int k;
    if (!f || !vt_of || !vt_stamp || !v_of) {
        if (f)
            discard_out(f);
        trs_free(vt_of), trs_free(vt_stamp), trs_free(v_of);
        return f ? nomem() : 1;
    }
    fprintf(f, "# terrascene compare: %s texture coordinates\n", what);
    fprintf(f, "# v: working CRS (metres, no exaggeration); vt: v up; one group per parcel surface\n");
    fprintf(f, "mtllib %s\n", mtl);
    /* only the parcels' vertices, in order of first use */
    for (v = 0; v < r->m.nv; v++)
        v_of[v] = -1;
    for (t = 0; t < r->np_tri; t++)
        for (k = 0; k < 3; k++) {
            int32_t vv = r->m.tri[3 * t + (size_t)k];
            const double *q = r->m.xyz + 3 * (size_t)vv;
            if (v_of[vv] >= 0)
                continue;
            v_of[vv] = (int32_t)nvo++;
            fprintf(f, "v %.9f %.9f %.9f\n", q[0] + r->m.origin[0], q[1] + r->m.origin[1],
                    q[2] + r->m.origin[2]);
        }
    for (p = 0; p < r->m.nparcels; p++) {
        size_t a = r->m.pstart[p], b = r->m.pstart[p + 1];
        int32_t c, ncomp = 0;
        for (t = a; t < b; t++)
            if (comp[t] + 1 > ncomp)
                ncomp = comp[t] + 1;
        for (c = 0; c < ncomp; c++) {
            int any = 0;
            stamp++;
            for (t = a; t < b; t++) {
                if (comp[t] != c)
                    continue;
                if (!any) {
                    if (ncomp > 1)
                        fprintf(f, "g parcel_%lld_%d\n", (long long)r->m.fid[p], (int)c + 1);
                    else
                        fprintf(f, "g parcel_%lld\n", (long long)r->m.fid[p]);
                    {
                        char mn[128];
                        mtl_name(r, r->ptex[p], mn, sizeof mn);
                        fprintf(f, "usemtl %s\n", mn);
                    }
                    any = 1;
                }
                for (k = 0; k < 3; k++) {
                    int32_t vv = r->m.tri[3 * t + (size_t)k];
                    if (vt_stamp[vv] != stamp) {
                        vt_stamp[vv] = stamp;
                        vt_of[vv] = (int32_t)nvt++;
                        fprintf(f, "vt %.12g %.12g\n", uv6[6 * t + 2 * (size_t)k],
                                uv6[6 * t + 2 * (size_t)k + 1]);
                    }
                }
                fprintf(f, "f %d/%d %d/%d %d/%d\n", v_of[r->m.tri[3 * t]] + 1,
                        vt_of[r->m.tri[3 * t]] + 1, v_of[r->m.tri[3 * t + 1]] + 1,
                        vt_of[r->m.tri[3 * t + 1]] + 1, v_of[r->m.tri[3 * t + 2]] + 1,
                        vt_of[r->m.tri[3 * t + 2]] + 1);
                if (r->obj_face)
                    r->obj_face[t] = (int32_t)face;
                face++;
            }
        }
    }
    trs_free(vt_of), trs_free(vt_stamp), trs_free(v_of);
    return close_out(f, r, name);
}

/* ---- rendering ------------------------------------------------------------------------ */

static int render(cmp_run *r, trs_scene *s, const trs_camera *cam, int method, int shade, int spp,
                  uint8_t *rgba, int32_t *tri)
{
    trs_render_opts ro;
    trs_render_buffers b;
    trs_render_opts_init(&ro);
    ro.width = r->o.width;
    ro.height = r->o.height;
    ro.spp = spp;
    ro.method = method;
    ro.shade = shade;
    /* the lit views show the parcel edges; the compared renders do not */
    ro.outlines = shade == TRS_SHADE_TEXTURE && !r->synthetic;
    memset(&b, 0, sizeof b);
    b.rgba = rgba;
    b.tri = tri;
    if (trs_scene_render(r->ctx, s, cam, &ro, &b, NULL, NULL, NULL))
        return fail(r, "rendering");
    return 0;
}

static uint8_t *alloc_rgba(const cmp_run *r)
{
    return trs_alloc_array((size_t)r->o.width * (size_t)r->o.height, 4);
}

/* Side-by-side figure: title, then each panel with its label above. */
static int write_panels(cmp_run *r, const char *name, const char *title, int n,
                        uint8_t *const *rgba, const char *const *labels, const uint8_t *bg,
                        int legend)
{
    int W = r->o.width, H = r->o.height, gap = 12, sc = CMP_FONT;
    int th = 8 * sc + 2 * gap, lh = 8 * sc + gap / 2, i;
    int cw = n * W + (n + 1) * gap;
    int ch = th + lh + H + gap + (legend ? cmp_legend_height(sc) + gap : 0);
    cmp_canvas c;
    char *path;
    int rc;
    if (cmp_canvas_init(&c, cw, ch, FIG_BG))
        return nomem();
    cmp_text(&c, gap, gap, sc, title, INK);
    for (i = 0; i < n; i++) {
        int x = gap + i * (W + gap);
        cmp_text(&c, x, th, sc, labels[i], INK);
        cmp_blit_rgba(&c, x, th + lh, W, H, rgba[i], 0, bg);
    }
    if (legend)
        cmp_legend(&c, gap, th + lh + H + gap, cw - 2 * gap, sc);
    path = path_in(r, name);
    rc = path ? trs_image_write(r->ctx, path, c.w, c.h, 3, c.rgb, 3 * (size_t)c.w) : TRS_ERR_NOMEM;
    trs_free(path);
    cmp_canvas_free(&c);
    if (rc)
        return fail(r, "writing a figure");
    return 0;
}

/* The close-up camera of parcel p (the library's trs_compare_parcel_camera);
 * *ok = 0 if it has no area. */
static int parcel_camera(cmp_run *r, size_t p, trs_camera *cam, int *ok)
{
    if (trs_compare_parcel_camera(r->ctx, r->scene, p, r->o.width, r->o.height, cam, ok))
        return fail(r, "placing the close-up camera");
    return 0;
}

static int render_views(cmp_run *r)
{
    int mth;
    char lab[2][160];
    const char *labels[2];
    uint8_t *im[2];
    if (r->synthetic) {
        /* the one surface, seen from where it faces */
        int ok = 0;
        if (parcel_camera(r, 0, &r->cam_over, &ok))
            return 1;
        if (!ok && trs_camera_default(r->ctx, r->scene, (double)r->o.width / r->o.height,
                                      &r->cam_over))
            return fail(r, "placing the camera");
    } else {
        if (trs_camera_default(r->ctx, r->scene, (double)r->o.width / r->o.height, &r->cam_over))
            return fail(r, "placing the camera");
        if (parcel_camera(r, r->steep, &r->cam_close, &r->have_close))
            return 1;
    }
    for (mth = 0; mth < 2; mth++) {
        cmp_method *M = &r->M[mth];
        M->over = alloc_rgba(r);
        M->close = r->have_close ? alloc_rgba(r) : NULL;
        if (!M->over || (r->have_close && !M->close))
            return nomem();
        if (render(r, r->scene, &r->cam_over, mth, TRS_SHADE_TEXTURE, r->o.spp, M->over, NULL))
            return 1;
        if (r->have_close &&
            render(r, r->scene, &r->cam_close, mth, TRS_SHADE_TEXTURE, r->o.spp, M->close, NULL))
            return 1;
    }
    /* projection left, flatten right */
    {
        char fl[64], pr[64];
        cmp_fmt_pair(r->M[TRS_MAP_FLATTEN].total.l2_stretch, r->M[TRS_MAP_PROJECTION].total.l2_stretch,
                 fl, pr, sizeof fl);
        snprintf(lab[0], sizeof lab[0], "projection (top-down draping)  L2 %s", pr);
        snprintf(lab[1], sizeof lab[1], "flatten (geodesic MDS + ARAP)  L2 %s", fl);
        memcpy(r->lab_over[TRS_MAP_PROJECTION], lab[0], sizeof lab[0]);
        memcpy(r->lab_over[TRS_MAP_FLATTEN], lab[1], sizeof lab[1]);
    }
    labels[0] = lab[0], labels[1] = lab[1];
    im[0] = r->M[TRS_MAP_PROJECTION].over, im[1] = r->M[TRS_MAP_FLATTEN].over;
    {
        char title[200];
        if (r->synthetic)
            snprintf(title, sizeof title, "terrascene compare: %s, same camera and light",
                     r->syn.name);
        else
            snprintf(title, sizeof title, "terrascene compare: overview, same camera and light");
        if (write_panels(r, "overview.png", title, 2, im, labels, PANEL_BG, 0))
            return 1;
    }
    if (r->have_close) {
        char title[200];
        size_t p = r->steep;
        snprintf(title, sizeof title, "close-up: steepest parcel, fid %lld, mean slope %.1f deg",
                 (long long)r->m.fid[p], r->pslope[p]);
        {
            char fl[64], pr[64], fi[64], pi[64];
            cmp_fmt_pair(r->M[TRS_MAP_FLATTEN].parcel[p].l2_stretch,
                     r->M[TRS_MAP_PROJECTION].parcel[p].l2_stretch, fl, pr, sizeof fl);
            cmp_fmt_pair(r->M[TRS_MAP_FLATTEN].parcel[p].linf_stretch,
                     r->M[TRS_MAP_PROJECTION].parcel[p].linf_stretch, fi, pi, sizeof fi);
            snprintf(lab[0], sizeof lab[0], "projection  L2 %s  Linf %s", pr, pi);
            snprintf(lab[1], sizeof lab[1], "flatten  L2 %s  Linf %s", fl, fi);
            memcpy(r->lab_close[TRS_MAP_PROJECTION], lab[0], sizeof lab[0]);
            memcpy(r->lab_close[TRS_MAP_FLATTEN], lab[1], sizeof lab[1]);
        }
        im[0] = r->M[TRS_MAP_PROJECTION].close, im[1] = r->M[TRS_MAP_FLATTEN].close;
        if (write_panels(r, "closeup.png", title, 2, im, labels, PANEL_BG, 0))
            return 1;
    }
    return 0;
}

static void heat_pixel(const cmp_run *r, int mth, int32_t t, uint8_t *px)
{
    if (t < 0) {
        memcpy(px, CMP_COLOUR_BACKGROUND, 3);
        px[3] = 0;
        return;
    }
    if ((size_t)t >= r->np_tri)
        memcpy(px, CMP_COLOUR_OUTSIDE, 3);
    else
        cmp_scale_colour(r->M[mth].tri_l2[t], px);
    px[3] = 255;
}

static int heat_maps(cmp_run *r)
{
    size_t npx = (size_t)r->o.width * (size_t)r->o.height, i;
    int32_t *tri = trs_alloc_array(npx, sizeof *tri);
    uint8_t *heat[2] = {alloc_rgba(r), alloc_rgba(r)};
    int mth, rc = 1;
    char lab[2][160];
    const char *labels[2];
    uint8_t *im[2];
    FILE *f;
    r->tris_buf = trs_alloc_array(npx, sizeof *r->tris_buf);
    if (!tri || !heat[0] || !heat[1] || !r->tris_buf) {
        nomem();
        goto done;
    }
    /* one pixel-centre ray per pixel: the colour is that triangle's, exactly */
    if (render(r, r->scene, &r->cam_over, TRS_MAP_FLATTEN, TRS_SHADE_UNLIT, 1, NULL, tri))
        goto done;
    for (i = 0; i < npx; i++) {
        int32_t t = tri[i];
        r->tris_buf[i] = t < 0 ? -1 : (size_t)t >= r->np_tri ? -2 : r->obj_face[t];
        for (mth = 0; mth < 2; mth++)
            heat_pixel(r, mth, t, heat[mth] + 4 * i);
    }
    f = open_out(r, "tris.i32");
    if (!f)
        goto done;
    for (i = 0; i < npx; i++) {
        uint32_t u = (uint32_t)r->tris_buf[i];
        uint8_t le[4] = {(uint8_t)u, (uint8_t)(u >> 8), (uint8_t)(u >> 16), (uint8_t)(u >> 24)};
        fwrite(le, 1, 4, f);
    }
    if (close_out(f, r, "tris.i32"))
        goto done;
    /* one file per method: the render (W x H, top) and a legend strip */
    for (mth = 0; mth < 2; mth++) {
        int W = r->o.width, H = r->o.height, sc = CMP_FONT, lh = 8 * sc + 8;
        cmp_canvas c;
        char name[64], *path, text[200];
        int wr;
        if (cmp_canvas_init(&c, W, H + lh + cmp_legend_height(sc) + 8, FIG_BG)) {
            nomem();
            goto done;
        }
        cmp_blit_rgba(&c, 0, 0, W, H, heat[mth], 0, CMP_COLOUR_BACKGROUND);
        {
            char fl[64], pr[64];
            cmp_fmt_pair(r->M[0].total.l2_stretch, r->M[1].total.l2_stretch, fl, pr, sizeof fl);
            snprintf(text, sizeof text, "%s: L2 stretch %s", METHOD_NAME[mth], mth ? pr : fl);
            snprintf(r->lab_heat[mth], sizeof r->lab_heat[mth], "%s", text);
        }
        cmp_text(&c, 8, H + 6, sc, text, INK);
        cmp_legend(&c, 0, H + lh + 4, W, sc);
        snprintf(name, sizeof name, "heatmap_%s.png", METHOD_NAME[mth]);
        path = path_in(r, name);
        wr = path ? trs_image_write(r->ctx, path, c.w, c.h, 3, c.rgb, 3 * (size_t)c.w)
                  : TRS_ERR_NOMEM;
        trs_free(path);
        cmp_canvas_free(&c);
        if (wr) {
            fail(r, "writing a heat map");
            goto done;
        }
    }
    {
        char fl[64], pr[64];
        cmp_fmt_pair(r->M[0].total.l2_stretch, r->M[1].total.l2_stretch, fl, pr, sizeof fl);
        snprintf(lab[0], sizeof lab[0], "projection: L2 stretch %s", pr);
        snprintf(lab[1], sizeof lab[1], "flatten: L2 stretch %s", fl);
    }
    labels[0] = lab[0], labels[1] = lab[1];
    im[0] = heat[TRS_MAP_PROJECTION], im[1] = heat[TRS_MAP_FLATTEN];
    rc = write_panels(r, "heatmaps.png", "texture stretch per triangle, fixed colour scale", 2, im,
                      labels, CMP_COLOUR_BACKGROUND, 1);
done:
    trs_free(tri), trs_free(heat[0]), trs_free(heat[1]);
    return rc;
}

/* ---- SNR_rms ----------------------------------------------------------------------------- */

/* SNR_rms of one view (the library's trs_compare_snr).  out[m]: value (the
 * bound sqrt(sum ref^2) when the renders are identical, exact[m] = 1); acc
 * (optional, 3 per parcel: sum ref^2, sum diff^2 flatten, sum diff^2
 * projection) and px (pixels per parcel) accumulate per parcel. */
static int snr_view(cmp_run *r, const trs_camera *cam, uint8_t *ref_rgba, uint8_t *const *rgba,
                    double out[2], int exact[2], size_t *pixels, double *acc, size_t *px)
{
    trs_snr_view v;
    const double *maps[2];
    uint8_t *im[3];
    memset(&v, 0, sizeof v);
    v.width = r->o.width;
    v.height = r->o.height;
    v.spp = r->o.spp;
    v.camera = *cam;
    v.texture = r->tex.rgba;
    v.tex_w = r->tex.w;
    v.tex_h = r->tex.h;
    v.texture_name = r->tex_desc;
    maps[0] = r->M[0].aligned, maps[1] = r->M[1].aligned;
    im[0] = ref_rgba, im[1] = rgba[0], im[2] = rgba[1];
    if (trs_compare_snr(r->ctx, r->scene, &v, r->ref, 2, maps, out, exact, pixels, acc, px, im))
        return fail(r, "SNR renders");
    return 0;
}

/* Does parcel p's SNR count (the library's rule, trs_compare_snr_counts)? */
static int ref_ok(const cmp_run *r, size_t p)
{
    return trs_compare_snr_counts(r->cmp, p, r->synthetic ? NULL : r->ref_pl2);
}

/* SNR_rms from sums; identical renders (den 0) give +inf. */
static double snr_of(double num, double den)
{
    return den > 0 ? sqrt(num / den) : num > 0 ? INFINITY : NAN;
}

static int snr(cmp_run *r)
{
    int mth, ex[2];
    double v[2];
    size_t np = r->m.nparcels;
    r->ref_rgba = alloc_rgba(r);
    r->M[0].unlit = alloc_rgba(r);
    r->M[1].unlit = alloc_rgba(r);
    r->snr_acc = trs_alloc_zero(3 * (np ? np : 1), sizeof(double));
    r->snr_px = trs_alloc_zero(np ? np : 1, sizeof(size_t));
    if (!r->ref_rgba || !r->M[0].unlit || !r->M[1].unlit || !r->snr_acc || !r->snr_px)
        return nomem();
    {
        uint8_t *im[2] = {r->M[0].unlit, r->M[1].unlit};
        if (snr_view(r, &r->cam_over, r->ref_rgba, im, v, ex, &r->snr_pixels, r->snr_acc,
                     r->snr_px))
            return 1;
        for (mth = 0; mth < 2; mth++)
            r->M[mth].snr = v[mth], r->M[mth].snr_exact = ex[mth];
    }
    /* which parcels' SNR counts, the steepest quarter: the library's pooling */
    {
        trs_snr_pool pool;
        double vs[2] = {r->M[0].snr, r->M[1].snr};
        int vi[2] = {r->M[0].snr_exact, r->M[1].snr_exact};
        if (trs_compare_snr_pool(r->ctx, r->cmp, r->synthetic ? NULL : r->ref_pl2, r->snr_acc,
                                 r->snr_px, vs, vi, r->snr_pixels, &pool))
            return fail(r, "pooling the SNR");
        r->snr_ok_parcels = pool.parcels;
        r->snr_ok_pixels = pool.pixels;
        r->steep_q = pool.steep_quarter;
        r->steep_q_slope = pool.steep_quarter_min_slope_deg;
        for (mth = 0; mth < 2; mth++) {
            r->snr_ok[mth] = pool.snr[mth];
            r->snr_ok_exact[mth] = pool.identical[mth];
            r->ref_beaten[mth] = pool.ref_beaten[mth];
            r->M[mth].snr_steep = pool.snr_steep[mth];
            r->M[mth].snr_steep_exact = pool.steep_identical[mth];
        }
    }
    if (r->have_close) {
        uint8_t *ref = alloc_rgba(r), *im[2] = {alloc_rgba(r), alloc_rgba(r)};
        int rc = 1;
        if (ref && im[0] && im[1])
            rc = snr_view(r, &r->cam_close, ref, im, v, ex, &r->snr_close_pixels, NULL, NULL);
        else
            nomem();
        trs_free(ref), trs_free(im[0]), trs_free(im[1]);
        if (rc)
            return 1;
        for (mth = 0; mth < 2; mth++)
            r->M[mth].snr_close = ref_ok(r, r->steep) ? v[mth] : NAN,
            r->M[mth].snr_close_exact = ex[mth] && ref_ok(r, r->steep);
    }
    {
        char lab[3][160], title[200];
        const char *labels[3];
        uint8_t *im[3];
        snprintf(lab[0], sizeof lab[0], "reference (%s)",
                 r->synthetic ? "exact unfolding" : "converged ARAP map");
        if (r->snr_ok_pixels) {
            snprintf(lab[1], sizeof lab[1], "flatten  SNR_rms %s%.4g%s",
                     r->snr_ok_exact[TRS_MAP_FLATTEN] ? ">= " : "", r->snr_ok[TRS_MAP_FLATTEN],
                     r->snr_ok_exact[TRS_MAP_FLATTEN] ? " (identical)" : "");
            snprintf(lab[2], sizeof lab[2], "projection  SNR_rms %s%.4g%s",
                     r->snr_ok_exact[TRS_MAP_PROJECTION] ? ">= " : "", r->snr_ok[TRS_MAP_PROJECTION],
                     r->snr_ok_exact[TRS_MAP_PROJECTION] ? " (identical)" : "");
        } else {
            snprintf(lab[1], sizeof lab[1], "flatten  SNR_rms n/a (no valid reference)");
            snprintf(lab[2], sizeof lab[2], "projection  SNR_rms n/a (no valid reference)");
        }
        labels[0] = lab[0], labels[1] = lab[1], labels[2] = lab[2];
        im[0] = r->ref_rgba, im[1] = r->M[TRS_MAP_FLATTEN].unlit,
        im[2] = r->M[TRS_MAP_PROJECTION].unlit;
        snprintf(title, sizeof title,
                 "SNR_rms: unlit, same camera, uv aligned to the reference by a similarity");
        return write_panels(r, "snr.png", title, 3, im, labels, PANEL_BG, 0);
    }
}

/* ---- tables --------------------------------------------------------------------------------- */

static const char *WIN_NAME[4] = {"tie", "flatten", "projection", "mixed"};

static int write_csv(cmp_run *r)
{
    FILE *f = open_out(r, "metrics.csv");
    size_t p;
    int mth;
    if (!f)
        return 1;
    fprintf(f, "fid,vegetation,mean_slope_deg,vertices,triangles,surface_area_m2");
    for (mth = 0; mth < 2; mth++)
        fprintf(f, ",%s_l2,%s_linf,%s_angle,%s_area,%s_flipped,%s_mirrored", METHOD_NAME[mth],
                METHOD_NAME[mth], METHOD_NAME[mth], METHOD_NAME[mth], METHOD_NAME[mth],
                METHOD_NAME[mth]);
    fprintf(f, ",snr_pixels,flatten_snr,projection_snr,max_slope_deg,steep_triangles,artefact,"
               "l2_winner,linf_winner,reference_l2\n");
    for (p = 0; p < r->m.nparcels; p++) {
        const char *v = r->pveg[p];
        fprintf(f, "%lld,", (long long)r->m.fid[p]);
        if (strpbrk(v, ",\"\n")) {
            fputc('"', f);
            for (; *v; v++) {
                if (*v == '"')
                    fputc('"', f);
                fputc(*v, f);
            }
            fputc('"', f);
        } else {
            fputs(v, f);
        }
        fputc(',', f);
        csvnum(f, r->pslope[p]);
        fprintf(f, ",%zu,%zu,", r->pvert[p], r->m.pstart[p + 1] - r->m.pstart[p]);
        csvnum(f, r->parea[p]);
        for (mth = 0; mth < 2; mth++) {
            const trs_distortion *d = &r->M[mth].parcel[p];
            fputc(',', f), csvnum(f, d->l2_stretch);
            fputc(',', f), csvnum(f, d->linf_stretch);
            fputc(',', f), csvnum(f, d->angle_distortion);
            fputc(',', f), csvnum(f, d->area_distortion);
            fprintf(f, ",%zu,%zu", d->flipped, d->mirrored);
        }
        fprintf(f, ",%zu,", r->snr_px[p]);
        csvnum(f, snr_of(r->snr_acc[3 * p], r->snr_acc[3 * p + 1]));
        fputc(',', f);
        csvnum(f, snr_of(r->snr_acc[3 * p], r->snr_acc[3 * p + 2]));
        fputc(',', f);
        csvnum(f, r->cpar[p].max_slope_deg);
        fprintf(f, ",%zu,%d,%s,%s,", r->cpar[p].steep_triangles, r->cpar[p].artefact ? 1 : 0,
                r->cpar[p].triangles ? WIN_NAME[r->cpar[p].l2_winner] : "",
                r->cpar[p].triangles ? WIN_NAME[r->cpar[p].linf_winner] : "");
        csvnum(f, r->ref_pl2 ? r->ref_pl2[r->synthetic ? 0 : p] : NAN);
        fputc('\n', f);
    }
    return close_out(f, r, "metrics.csv");
}

static const cmp_run *sort_run;
static int sort_method;
static int by_l2_desc(const void *a, const void *b)
{
    double x = sort_run->M[sort_method].parcel[*(const size_t *)a].l2_stretch;
    double y = sort_run->M[sort_method].parcel[*(const size_t *)b].l2_stretch;
    if (!isfinite(x))
        x = -1;
    if (!isfinite(y))
        y = -1;
    return x < y ? 1 : x > y ? -1 : 0;
}

static void json_dist_pair(FILE *f, const char *key, double a, double b, int last)
{
    fprintf(f, "  \"%s\": {\"flatten\": ", key);
    jnum(f, a);
    fputs(", \"projection\": ", f);
    jnum(f, b);
    fprintf(f, "}%s\n", last ? "" : ",");
}

static void json_camera(FILE *f, const trs_camera *c)
{
    fprintf(f, "{\"pos\": [%.6f, %.6f, %.6f], \"look\": [%.6f, %.6f, %.6f], "
               "\"up\": [%.6f, %.6f, %.6f], \"vfov\": %.6f}",
            c->pos[0], c->pos[1], c->pos[2], c->look[0], c->look[1], c->look[2], c->up[0],
            c->up[1], c->up[2], c->vfov);
}

static void json_tally(FILE *f, const char *key, const trs_compare_tally *t, int last)
{
    fprintf(f, "    \"%s\": {\"flatten\": %zu, \"projection\": %zu, \"ties\": %zu}%s\n", key,
            t->flatten, t->projection, t->ties, last ? "" : ",");
}

static void json_figs(FILE *f, const char *key, const trs_compare_figures *F,
                      const trs_compare_figures *P, int last)
{
    const trs_compare_figures *x[2] = {F, P};
    int m;
    fprintf(f, "    \"%s\": {", key);
    for (m = 0; m < 2; m++) {
        fprintf(f, "%s\"%s\": {\"l2_stretch\": ", m ? ", " : "", METHOD_NAME[m]);
        jnum(f, x[m]->total.l2_stretch);
        fputs(", \"linf_stretch\": ", f);
        jnum(f, x[m]->total.linf_stretch);
        fputs(", \"median_l2\": ", f);
        jnum(f, x[m]->median_l2);
        fputs(", \"median_linf\": ", f);
        jnum(f, x[m]->median_linf);
        fputs(", \"area_mean_l2\": ", f);
        jnum(f, x[m]->area_mean_l2);
        fputs(", \"surface_area_m2\": ", f);
        jnum(f, x[m]->total.surface_area);
        fputs("}", f);
    }
    fprintf(f, "}%s\n", last ? "" : ",");
}

/* "comparison": the per-parcel outcome, robust figures, artefact parcels. */
static void json_comparison(FILE *f, const cmp_run *r)
{
    const trs_compare_summary *S = &r->sum;
    size_t p, k = 0;
    json_dist_pair(f, "l2_stretch_all_parcels", S->all[0].total.l2_stretch,
                   S->all[1].total.l2_stretch, 0);
    json_dist_pair(f, "linf_stretch_all_parcels", S->all[0].total.linf_stretch,
                   S->all[1].total.linf_stretch, 0);
    fprintf(f, "  \"comparison\": {\n    \"verdict_l2\": \"%s\",\n    \"verdict_linf\": \"%s\",\n",
            WIN_NAME[S->l2_verdict], WIN_NAME[S->linf_verdict]);
    fputs("    \"totals_cover\": ", f);
    cli_json_str(f, S->artefact_parcels && S->artefact_parcels < S->parcels
                        ? "parcels not flagged as TIN artefacts"
                        : "every parcel");
    fprintf(f, ",\n    \"parcels\": %zu,\n    \"artefact_parcels\": %zu,\n", S->parcels,
            S->artefact_parcels);
    fputs("    \"source_max_slope_deg\": ", f);
    jnum(f, S->source_max_slope_deg);
    fprintf(f, ",\n    \"tie_tolerance\": %g,\n", TRS_COMPARE_TIE);
    json_tally(f, "l2_wins", &S->l2_clean, 0);
    json_tally(f, "linf_wins", &S->linf_clean, 0);
    json_tally(f, "l2_wins_all_parcels", &S->l2_all, 0);
    json_tally(f, "linf_wins_all_parcels", &S->linf_all, 0);
    json_figs(f, "clean", &S->clean[0], &S->clean[1], 0);
    json_figs(f, "all", &S->all[0], &S->all[1], 0);
    json_figs(f, "artefact", &S->artefact[0], &S->artefact[1], 0);
    fputs("    \"artefact_list\": [", f);
    for (p = 0; p < r->m.nparcels; p++) {
        const trs_compare_parcel *c = &r->cpar[p];
        if (!c->artefact)
            continue;
        fprintf(f, "%s\n      {\"fid\": %lld, \"steep_triangles\": %zu, \"steep_area_m2\": ",
                k++ ? "," : "", (long long)c->fid, c->steep_triangles);
        jnum(f, c->steep_area);
        fputs(", \"max_slope_deg\": ", f);
        jnum(f, c->max_slope_deg);
        fputs(", \"l2_stretch\": {\"flatten\": ", f);
        jnum(f, c->method[0].l2_stretch);
        fputs(", \"projection\": ", f);
        jnum(f, c->method[1].l2_stretch);
        fputs("}}", f);
    }
    fprintf(f, "%s]\n  },\n", k ? "\n    " : "");
}

static int write_json(cmp_run *r)
{
    uint8_t inv[3];
    FILE *f = open_out(r, "summary.json");
    const trs_distortion *F = &r->M[TRS_MAP_FLATTEN].total, *P = &r->M[TRS_MAP_PROJECTION].total;
    int i, mth;
    size_t nv = 0, p;
    if (!f)
        return 1;
    for (p = 0; p < r->m.nparcels; p++)
        nv += r->pvert[p];
    fprintf(f, "{\n  \"mode\": \"%s\",\n", r->synthetic ? "synthetic" : "scene");
    if (r->synthetic) {
        fputs("  \"surface\": ", f);
        cli_json_str(f, r->syn.name);
        fputs(",\n  \"description\": ", f);
        cli_json_str(f, r->syn.description);
        fputs(",\n", f);
    }
    json_dist_pair(f, "snr_rms", r->snr_ok[0], r->snr_ok[1], 0);
    fprintf(f, "  \"snr_identical\": {\"flatten\": %s, \"projection\": %s},\n",
            r->snr_ok_exact[0] ? "true" : "false", r->snr_ok_exact[1] ? "true" : "false");
    json_dist_pair(f, "snr_rms_all_pixels", r->M[0].snr, r->M[1].snr, 0);
    if (r->steep_q) {
        json_dist_pair(f, "snr_rms_steep_quarter", r->M[0].snr_steep, r->M[1].snr_steep, 0);
        fprintf(f, "  \"snr_steep_quarter_identical\": {\"flatten\": %s, \"projection\": %s},\n",
                r->M[0].snr_steep_exact ? "true" : "false",
                r->M[1].snr_steep_exact ? "true" : "false");
        fprintf(f, "  \"steep_quarter\": {\"parcels\": %zu, \"min_mean_slope_deg\": ", r->steep_q);
        jnum(f, r->steep_q_slope);
        fputs("},\n", f);
    }
    if (r->have_close) {
        json_dist_pair(f, "snr_rms_closeup", r->M[0].snr_close, r->M[1].snr_close, 0);
        fprintf(f, "  \"snr_closeup_identical\": {\"flatten\": %s, \"projection\": %s},\n",
                r->M[0].snr_close_exact ? "true" : "false",
                r->M[1].snr_close_exact ? "true" : "false");
    }
    json_dist_pair(f, "l2_stretch", F->l2_stretch, P->l2_stretch, 0);
    json_dist_pair(f, "linf_stretch", F->linf_stretch, P->linf_stretch, 0);
    json_dist_pair(f, "angle_distortion", F->angle_distortion, P->angle_distortion, 0);
    json_dist_pair(f, "area_distortion", F->area_distortion, P->area_distortion, 0);
    json_dist_pair(f, "flipped", (double)F->flipped, (double)P->flipped, 0);
    json_dist_pair(f, "mirrored", (double)F->mirrored, (double)P->mirrored, 0);
    json_comparison(f, r);
    fputs("  \"surface_area_m2\": ", f);
    jnum(f, F->surface_area);
    fprintf(f, ",\n  \"parcels\": %zu,\n  \"surfaces\": %zu,\n  \"triangles\": %zu,\n"
               "  \"parcel_vertices\": %zu,\n",
            r->m.nparcels, r->nsurf, r->np_tri, nv);
    fputs("  \"snr_reference\": {\"kind\": ", f);
    cli_json_str(f, r->synthetic ? "exact unfolding" : "converged ARAP map");
    if (!r->synthetic)
        fprintf(f, ", \"refine\": %d", r->o.ref_refine);
    fputs(", \"l2_stretch\": ", f);
    jnum(f, r->ref_l2);
    fputs(", \"rule\": ", f);
    cli_json_str(f, r->synthetic ? "ground truth: every parcel"
                                 : "SNR only over parcels whose reference L2 is lower than both "
                                   "methods' L2");
    fprintf(f, ", \"parcels_used\": %zu, \"pixels_used\": %zu, "
               "\"parcels_where_flatten_beats_reference\": %zu, "
               "\"parcels_where_projection_beats_reference\": %zu",
            r->snr_ok_parcels, r->snr_ok_pixels, r->ref_beaten[0], r->ref_beaten[1]);
    fprintf(f, ", \"pixels\": %zu, \"luma\": \"Rec. 709\", \"texture\": ", r->snr_pixels);
    cli_json_str(f, r->tex_desc);
    fputs("},\n", f);
    if (r->synthetic) {
        fputs("  \"alignment\": {", f);
        for (mth = 0; mth < 2; mth++) {
            const double *s = r->M[mth].sim;
            fprintf(f, "%s\"%s\": {\"scale\": ", mth ? ", " : "", METHOD_NAME[mth]);
            jnum(f, hypot(s[0], s[1]));
            fputs(", \"rotation_deg\": ", f);
            jnum(f, atan2(s[1], s[0]) * 180.0 / CMP_PI);
            fputs(", \"tx\": ", f);
            jnum(f, s[2]);
            fputs(", \"ty\": ", f);
            jnum(f, s[3]);
            fputs("}", f);
        }
        fputs("},\n", f);
    }
    fputs("  \"seed_paper\": {\"snr_rms\": {\"flatten\": 2.445, \"projection\": 2.407}},\n", f);
    fprintf(f, "  \"render\": {\"width\": %d, \"height\": %d, \"spp\": %d, \"camera\": ",
            r->o.width, r->o.height, r->o.spp);
    json_camera(f, &r->cam_over);
    if (r->have_close) {
        fputs(", \"closeup_camera\": ", f);
        json_camera(f, &r->cam_close);
    }
    fputs("},\n", f);
    if (!r->synthetic && r->m.nparcels) {
        fprintf(f, "  \"steepest_parcel\": {\"fid\": %lld, \"mean_slope_deg\": ",
                (long long)r->m.fid[r->steep]);
        jnum(f, r->pslope[r->steep]);
        fputs("},\n", f);
    }
    fputs("  \"colour_scale\": {\"quantity\": \"per-triangle L2 stretch\", \"stops\": [", f);
    for (i = 0; i < TRS_STRETCH_STOPS; i++)
        fprintf(f, "%s%.2f", i ? ", " : "", trs_stretch_scale_stop(i, NULL));
    fputs("], \"rgb\": [", f);
    for (i = 0; i < TRS_STRETCH_STOPS; i++) {
        uint8_t c[3];
        trs_stretch_scale_stop(i, c);
        fprintf(f, "%s[%d, %d, %d]", i ? ", " : "", c[0], c[1], c[2]);
    }
    trs_stretch_invalid_colour(inv);
    fprintf(f, "], \"interpolation\": \"linear in L2 between stops, clamped\", "
               "\"invalid\": [%d, %d, %d], \"outside\": [%d, %d, %d], \"background\": [%d, %d, %d]},\n",
            inv[0], inv[1], inv[2],
            CMP_COLOUR_OUTSIDE[0], CMP_COLOUR_OUTSIDE[1], CMP_COLOUR_OUTSIDE[2],
            CMP_COLOUR_BACKGROUND[0], CMP_COLOUR_BACKGROUND[1], CMP_COLOUR_BACKGROUND[2]);
    fputs("  \"labels\": {", f);
    {
        const char *nm[3] = {"overview", "closeup", "heatmap"};
        char(*L[3])[200] = {r->lab_over, r->lab_close, r->lab_heat};
        int k, first = 1;
        for (k = 0; k < 3; k++) {
            if (!L[k][0][0])
                continue;
            fprintf(f, "%s\"%s\": {\"flatten\": ", first ? "" : ", ", nm[k]);
            cli_json_str(f, L[k][0]);
            fputs(", \"projection\": ", f);
            cli_json_str(f, L[k][1]);
            fputs("}", f);
            first = 0;
        }
    }
    fputs("},\n", f);
    if (r->wrote_field) {
        fputs("  \"stretch_field\": ", f);
        cli_json_str(f, r->field_used);
        fprintf(f, ", \"stretch_field_method\": \"%s\",\n", METHOD_NAME[r->o.method]);
    }
    fputs("  \"files\": [\"overview.png\", ", f);
    if (r->have_close)
        fputs("\"closeup.png\", ", f);
    fputs("\"heatmap_flatten.png\", \"heatmap_projection.png\", \"heatmaps.png\", \"tris.i32\", "
          "\"snr.png\", \"metrics.csv\", \"summary.md\", \"flatten.obj\", \"flatten.mtl\", "
          "\"projection.obj\", \"projection.mtl\"",
          f);
    fputs(", \"reference.obj\", \"reference.mtl\"", f);
    if (r->synthetic)
        fputs(", \"texture.png\"", f);
    fputs("]\n}\n", f);
    return close_out(f, r, "summary.json");
}

static void md_worst(FILE *f, cmp_run *r, size_t *order, int method)
{
    size_t k, n = r->m.nparcels < CMP_WORST ? r->m.nparcels : CMP_WORST;
    sort_run = r;
    sort_method = method;
    qsort(order, r->m.nparcels, sizeof *order, by_l2_desc);
    fprintf(f, "\n### Worst %zu parcels by %s L2 stretch\n\n", n, METHOD_NAME[method]);
    fprintf(f, "| fid | vegetation | mean slope (deg) | vertices | projection L2 | projection Linf "
               "| flatten L2 | flatten Linf |\n|---:|---|---:|---:|---:|---:|---:|---:|\n");
    for (k = 0; k < n; k++) {
        size_t p = order[k];
        const trs_distortion *F = &r->M[TRS_MAP_FLATTEN].parcel[p],
                             *P = &r->M[TRS_MAP_PROJECTION].parcel[p];
        fprintf(f, "| %lld | %s | %.1f | %zu | %.4f | %.4f | %.4f | %.4f |\n",
                (long long)r->m.fid[p], r->pveg[p], r->pslope[p], r->pvert[p], P->l2_stretch,
                P->linf_stretch, F->l2_stretch, F->linf_stretch);
    }
}

/* An SNR table cell: "n/a (no valid reference)" for NaN. */
static void snr_cell(double v, int exact, char *buf, size_t n)
{
    if (isnan(v))
        snprintf(buf, n, "n/a (no valid reference)");
    else
        snprintf(buf, n, "%s%.4g", exact ? "&ge; " : "", v);
}

/* The verdict paragraph: per-parcel outcome first, then what the totals
 * say, and whether the two agree. */
static void md_verdict(FILE *f, const cmp_run *r)
{
    const trs_compare_summary *S = &r->sum;
    size_t nclean = S->parcels - (S->artefact_parcels < S->parcels ? S->artefact_parcels : 0);
    static const char *VERDICT[4] = {"neither (a tie)", "flattening", "projection",
                                     "mixed: the totals and the per-parcel majority disagree"};
    fprintf(f, "**Lower L2 stretch: %s.**  Lower Linf stretch: %s.\n\n", VERDICT[S->l2_verdict],
            VERDICT[S->linf_verdict]);
    fprintf(f, "Per parcel (%zu%s; a tie = within %g relative): L2 lower with flattening on %zu, "
               "with projection on %zu, tied on %zu; Linf: %zu / %zu / %zu.\n\n",
            nclean, S->artefact_parcels && S->artefact_parcels < S->parcels
                        ? " not flagged as TIN artefacts"
                        : "",
            TRS_COMPARE_TIE, S->l2_clean.flatten, S->l2_clean.projection, S->l2_clean.ties,
            S->linf_clean.flatten, S->linf_clean.projection, S->linf_clean.ties);
    if (S->artefact_parcels) {
        size_t p;
        fprintf(f, "**%zu parcel(s) flagged as TIN artefacts**: their TIN has triangles steeper "
                   "than the source data's steepest facet (%.2f deg) by more than %.1f deg "
                   "(walls where Z is extrapolated beyond the data).  They are reported apart: the "
                   "table's totals, medians and means below cover the other parcels, its rows "
                   "\"every parcel\" and \"flagged parcel(s) only\" include them.%s\n\n",
                S->artefact_parcels, S->source_max_slope_deg, TRS_COMPARE_STEEP_MARGIN,
                S->artefact_parcels == S->parcels ? "  (Every parcel is flagged: the totals cover them all.)" : "");
        fprintf(f, "| fid | steep triangles | steep area (m^2) | steepest (deg) | flatten L2 | "
                   "projection L2 |\n|---:|---:|---:|---:|---:|---:|\n");
        for (p = 0; p < r->m.nparcels; p++) {
            const trs_compare_parcel *c = &r->cpar[p];
            char a1[64], b1[64];
            if (!c->artefact)
                continue;
            cmp_fmt_pair(c->method[0].l2_stretch, c->method[1].l2_stretch, a1, b1, sizeof a1);
            fprintf(f, "| %lld | %zu | %.1f | %.1f | %s | %s |\n", (long long)c->fid,
                    c->steep_triangles, c->steep_area, c->max_slope_deg, a1, b1);
        }
        fputc('\n', f);
    } else if (!r->synthetic) {
        fprintf(f, "No parcel has TIN triangles steeper than the source data's steepest facet "
                   "(%.2f deg).\n\n",
                S->source_max_slope_deg);
    }
    if (!r->synthetic) {
        fprintf(f, "SNR reference: the as-rigid-as-possible map refined for %d iterations, which "
                   "is derived from flattening; SNR is therefore counted only over the %zu "
                   "parcel(s) (%zu pixels) where that reference is less stretched (L2) than both "
                   "methods.  ",
                r->o.ref_refine, r->snr_ok_parcels, r->snr_ok_pixels);
        if (r->ref_beaten[0] || r->ref_beaten[1])
            fprintf(f, "The reference is no better than flattening on %zu parcel(s) and no "
                       "better than projection on %zu: there a method beats the reference and "
                       "SNR says nothing.",
                    r->ref_beaten[0], r->ref_beaten[1]);
        fputs("\n\n", f);
    }
}

static int write_md(cmp_run *r)
{
    FILE *f = open_out(r, "summary.md");
    const trs_distortion *F = &r->M[TRS_MAP_FLATTEN].total, *P = &r->M[TRS_MAP_PROJECTION].total;
    size_t *order, p;
    if (!f)
        return 1;
    if (r->synthetic)
        fprintf(f, "# terrascene compare: %s\n\n%s.\n\n", r->syn.name, r->syn.description);
    else
        fprintf(f, "# terrascene compare: flattening vs. projection\n\n");
    md_verdict(f, r);
    fprintf(f, "| | flatten | projection |\n|---|---:|---:|\n");
    if (r->snr_ok_pixels)
        fprintf(f, "| SNR_rms vs. %s (larger is better)%s | %s%.4g | %s%.4g |\n",
                r->synthetic ? "exact unfolding" : "converged ARAP map",
                r->synthetic ? "" : ", parcels where the reference is less stretched than both",
                r->snr_ok_exact[0] ? "&ge; " : "", r->snr_ok[0], r->snr_ok_exact[1] ? "&ge; " : "",
                r->snr_ok[1]);
    else
        fprintf(f, "| SNR_rms | not reported: no parcel's reference map is less stretched than "
                   "both methods | |\n");
    if (!r->synthetic)
        fprintf(f, "| SNR_rms over all pixels (reference derived from flattening) | %s%.4g | "
                   "%s%.4g |\n",
                r->M[0].snr_exact ? "&ge; " : "", r->M[0].snr, r->M[1].snr_exact ? "&ge; " : "",
                r->M[1].snr);
    if (r->steep_q) {
        char a1[48], b1[48];
        snr_cell(r->M[0].snr_steep, r->M[0].snr_steep_exact, a1, sizeof a1);
        snr_cell(r->M[1].snr_steep, r->M[1].snr_steep_exact, b1, sizeof b1);
        fprintf(f, "| SNR_rms, steepest quarter of the parcels (%zu, mean slope >= %.1f deg)%s | "
                   "%s | %s |\n",
                r->steep_q, r->steep_q_slope,
                r->synthetic ? "" : ", where the reference is less stretched than both", a1, b1);
    }
    if (r->have_close) {
        char a1[48], b1[48];
        snr_cell(r->M[0].snr_close, r->M[0].snr_close_exact, a1, sizeof a1);
        snr_cell(r->M[1].snr_close, r->M[1].snr_close_exact, b1, sizeof b1);
        fprintf(f, "| SNR_rms, close-up of the steepest parcel | %s | %s |\n", a1, b1);
    }
    {
        char a1[64], b1[64];
        const trs_compare_summary *S = &r->sum;
        const char *which = S->artefact_parcels && S->artefact_parcels < S->parcels
                                ? ", parcels not flagged"
                                : "";
        cmp_fmt_pair(F->l2_stretch, P->l2_stretch, a1, b1, sizeof a1);
        fprintf(f, "| L2 stretch (1 = isometric)%s | %s | %s |\n", which, a1, b1);
        cmp_fmt_pair(F->linf_stretch, P->linf_stretch, a1, b1, sizeof a1);
        fprintf(f, "| Linf stretch (worst triangle)%s | %s | %s |\n", which, a1, b1);
        cmp_fmt_pair(S->clean[0].median_l2, S->clean[1].median_l2, a1, b1, sizeof a1);
        fprintf(f, "| median parcel L2%s | %s | %s |\n", which, a1, b1);
        cmp_fmt_pair(S->clean[0].median_linf, S->clean[1].median_linf, a1, b1, sizeof a1);
        fprintf(f, "| median parcel Linf%s | %s | %s |\n", which, a1, b1);
        cmp_fmt_pair(S->clean[0].area_mean_l2, S->clean[1].area_mean_l2, a1, b1, sizeof a1);
        fprintf(f, "| area-weighted mean parcel L2%s | %s | %s |\n", which, a1, b1);
        if (S->artefact_parcels) {
            cmp_fmt_pair(S->all[0].total.l2_stretch, S->all[1].total.l2_stretch, a1, b1, sizeof a1);
            fprintf(f, "| L2 stretch, every parcel (artefacts included) | %s | %s |\n", a1, b1);
            cmp_fmt_pair(S->artefact[0].total.l2_stretch, S->artefact[1].total.l2_stretch, a1, b1,
                     sizeof a1);
            fprintf(f, "| L2 stretch, the %zu flagged parcel(s) only | %s | %s |\n",
                    S->artefact_parcels, a1, b1);
        }
    }
    fprintf(f, "| angle distortion (1 = conformal) | %.4f | %.4f |\n", F->angle_distortion,
            P->angle_distortion);
    fprintf(f, "| area distortion (1 = equiareal) | %.4f | %.4f |\n", F->area_distortion,
            P->area_distortion);
    fprintf(f, "| flipped / mirrored triangles | %zu / %zu | %zu / %zu |\n", F->flipped,
            F->mirrored, P->flipped, P->mirrored);
    fprintf(f, "\nSeed paper (one close-up, reference image not stated): SNR_rms 2.445 "
               "(flattening) vs. 2.407 (projection).\n");
    fprintf(f, "\n%zu parcel(s), %zu surface(s), %zu triangles, %.0f m^2 of surface.  SNR over %zu "
               "pixels (Rec. 709 luma, unlit, %dx%d, %d spp); reference map L2 stretch %.4f; "
               "texture: %s.\n",
            r->m.nparcels, r->nsurf, r->np_tri, F->surface_area, r->snr_pixels, r->o.width,
            r->o.height, r->o.spp, r->ref_l2, r->tex_desc);
    if (!r->synthetic)
        fprintf(f, "\nOn real land there is no exact unfolding: the SNR reference is the "
                   "as-rigid-as-possible map refined for %d iterations (its own L2 stretch "
                   "above), so the SNR says how close each method comes to the best map "
                   "found, not to a ground truth.\n",
                r->o.ref_refine);
    fprintf(f, "\n## Figures\n\n![overview](overview.png)\n\n");
    if (r->have_close)
        fprintf(f, "![close-up of the steepest parcel (fid %lld, %.1f deg)](closeup.png)\n\n",
                (long long)r->m.fid[r->steep], r->pslope[r->steep]);
    fprintf(f, "![texture stretch heat maps](heatmaps.png)\n\n![SNR renders](snr.png)\n");
    order = trs_alloc_array(r->m.nparcels ? r->m.nparcels : 1, sizeof *order);
    if (order && r->m.nparcels > 1) {
        for (p = 0; p < r->m.nparcels; p++)
            order[p] = p;
        md_worst(f, r, order, TRS_MAP_PROJECTION);
        md_worst(f, r, order, TRS_MAP_FLATTEN);
    }
    trs_free(order);
    fprintf(f, "\nPer-parcel figures: metrics.csv.  Texture coordinates: flatten.obj, "
               "projection.obj%s.\n",
            r->synthetic ? ", reference.obj (exact unfolding)" : "");
    return close_out(f, r, "summary.md");
}

static int write_stretch_field(cmp_run *r, const cli_inputs *in)
{
    size_t n = r->m.nparcels, p;
    double *v = trs_alloc_array(n ? n : 1, sizeof *v);
    int method = 0, rc;
    if (!v)
        return nomem();
    for (p = 0; p < n; p++)
        v[p] = r->M[r->o.method].parcel[p].l2_stretch;
    rc = trs_layer_write_field(r->ctx, in->parcels, r->o.field, TRS_FIELD_REAL, n, r->m.fid, NULL,
                               v, r->field_used, sizeof r->field_used, &method);
    trs_free(v);
    if (rc)
        return fail(r, method == TRS_WRITE_PARTIAL ? "writing the stretch field (stopped half-way)"
                                                  : "writing the stretch field (the layer is unchanged)");
    r->wrote_field = 1;
    if (!r->quiet)
        fprintf(stderr, "terrascene compare: wrote %s L2 stretch of %zu parcels to field %s (%s)\n",
                METHOD_NAME[r->o.method], n, r->field_used,
                method == TRS_WRITE_TRANSACTION ? "one transaction" : "copy and rename");
    return 0;
}

/* ---- command line ------------------------------------------------------------------------------ */

static void compare_help(const cli_opt *opts)
{
    fputs("usage: terrascene compare [input options] -o DIR [options]\n"
          "       terrascene compare --synthetic ridge|cylinder|cone|three-triangles -o DIR\n"
          "\n"
          "Flattening vs. top-down projection (ArcScene-style draping): side-by-side renders\n"
          "(overview.png, closeup.png of the steepest parcel), per-triangle texture stretch\n"
          "heat maps on a fixed colour scale (heatmap_*.png, heatmaps.png, tris.i32),\n"
          "metrics.csv per parcel, summary.md, summary.json (snr_rms, l2_stretch, ...),\n"
          "flatten.obj / projection.obj (the layout of terrascene flatten -o), snr.png.\n"
          "\n"
          "options:\n",
          stdout);
    cli_opt_help(stdout, opts, 26);
    fputs("\n",
          stdout);
    fputs(cli_input_help(), stdout);
}

/* The option table and the checks that join options: 0, -1 (--help
 * printed) or 2 (usage error, printed). */
static int parse_args(cmp_run *r, cli_inputs *in, int argc, char **argv)
{
    static const int methods[] = {TRS_MAP_FLATTEN, TRS_MAP_PROJECTION};
    cmp_opts *o = &r->o;
    int rc;
    cli_opt opts[] = {
        CLI_STR("--output", "-o", &o->outdir, "a folder",
                CLI_HELP("-o, --output DIR", "output folder (created)")),
        CLI_STR("--synthetic", NULL, &o->synthetic, "ridge, cylinder, cone or three-triangles",
                CLI_HELP("--synthetic NAME", "a developable test surface with its exact unfolding\n"
                                             "as the SNR reference instead of input layers")),
        CLI_VEC("--offset", o->offset, 2, "map units",
                CLI_HELP("--offset X,Y", "synthetic: place the surface at X, Y (e.g.\n"
                                         "400000,3600000 for UTM-scale coordinates)")),
        CLI_STR("--texture", NULL, &o->texture, "an image path",
                CLI_HELP("--texture PATH", "texture image of the SNR renders (default: a built-in\n"
                                           "procedural texture)")),
        CLI_INT("--width", &o->width, 16, 8192, "pixels",
                CLI_HELP("--width N, --height N", "panel size in pixels (default " CMP_XSTR(
                                                      CMP_DEFAULT_W) " x " CMP_XSTR(CMP_DEFAULT_H) ")")),
        CLI_INT("--height", &o->height, 16, 8192, "pixels", CLI_NOHELP),
        {.name = "--spp",
         .type = CLI_OPT_INT,
         .dst = &o->spp,
         .lo = 1,
         .hi = 16,
         .choices = "1,4,9,16",
         .note = "samples per pixel",
         CLI_HELP("--spp N", "samples per pixel 1, 4, 9 or 16 (default " CMP_XSTR(CMP_DEFAULT_SPP) ")")},
        CLI_INT("--refine", &o->refine, 0, 10000, "ARAP iterations",
                CLI_HELP("--refine N", "flattening ARAP iterations (default: the library's)")),
        CLI_INT("--reference-refine", &o->ref_refine, 1, 10000, "ARAP iterations",
                CLI_HELP("--reference-refine N", "ARAP iterations of the SNR reference on real land\n"
                                                 "(default " CMP_XSTR(CMP_REF_REFINE) ")")),
        CLI_FLAG("--write-stretch", NULL, &o->write_stretch, 1,
                 CLI_HELP("--write-stretch", "store each parcel's L2 stretch in the parcel layer\n"
                                             "(all parcels or none)")),
        CLI_STR("--stretch-field", NULL, &o->field, "a field name",
                CLI_HELP("--stretch-field NAME", "field name (default tex_stretch)")),
        CLI_ENUM("--method", &o->method, "flatten|projection", methods,
                 CLI_HELP("--method flatten|projection", "whose stretch --write-stretch stores (default\n"
                                                         "flatten)")),
        CLI_END,
    };
    rc = cli_opt_parse(CMD, opts, in, argc, argv, compare_help);
    if (rc)
        return rc == 1 ? -1 : rc;
    if (!r->o.outdir) {
        cli_error(CMD, "-o DIR is required");
        return 2;
    }
    if (r->o.synthetic && (in->parcels || in->elevation || in->textures)) {
        cli_error(CMD, "--synthetic takes no input layers");
        return 2;
    }
    if (r->o.synthetic && r->o.write_stretch) {
        cli_error(CMD, "--write-stretch needs a parcel layer, not --synthetic");
        return 2;
    }
    if (!r->o.synthetic && !in->parcels) {
        cli_error(CMD, "give --parcels, --elevation and --textures, or --synthetic NAME");
        return 2;
    }
    return 0;
}

static void run_free(cmp_run *r)
{
    int mth;
    for (mth = 0; mth < 2; mth++) {
        cmp_method *M = &r->M[mth];
        trs_free(M->parcel), trs_free(M->aligned);
        trs_free(M->over), trs_free(M->close), trs_free(M->unlit);
    }
    trs_free(r->snr_acc), trs_free(r->snr_px), trs_free(r->ref_pl2), trs_free(r->cpar);
    trs_compare_destroy(r->cmp);
    trs_free(r->ref), trs_free(r->ref_rgba), trs_free(r->tris_buf), trs_free(r->obj_face);
    trs_free(r->pvert), trs_free(r->pslope), trs_free(r->parea);
    trs_free((void *)r->pveg), trs_free(r->ptex), trs_free(r->m.fid), trs_free(r->syn_xyz);
    trs_free(r->tex.rgba);
    trs_synth_free(&r->syn);
    trs_scene_destroy(r->scene);
    trs_ctx_destroy(r->ctx);
}

int cmd_compare(int argc, char **argv)
{
    cmp_run R;
    cli_inputs in;
    int rc;
    memset(&R, 0, sizeof R);
    cli_inputs_init(&in);
    R.o.width = CMP_DEFAULT_W;
    R.o.height = CMP_DEFAULT_H;
    R.o.spp = CMP_DEFAULT_SPP;
    R.o.refine = -1;
    R.o.ref_refine = CMP_REF_REFINE;
    R.o.method = TRS_MAP_FLATTEN;
    R.o.field = "tex_stretch";
    rc = parse_args(&R, &in, argc, argv);
    if (rc)
        return rc < 0 ? 0 : rc;
    R.quiet = in.quiet;
    R.synthetic = R.o.synthetic != NULL;
    if (trs_ctx_create(&R.ctx)) {
        cli_error(CMD, "cannot create a context");
        return 1;
    }
    trs_ctx_set_threads(R.ctx, in.threads);
    trs_ctx_set_log(R.ctx, cli_log, NULL);
    rc = 1;
    if (mkdir_p(R.o.outdir)) {
        cli_error(CMD, "cannot create folder %s: %s", R.o.outdir, strerror(errno));
        goto out;
    }
    /* the texture of the SNR renders (and of the synthetic surfaces) */
    if (R.o.texture) {
        if (trs_image_read(R.ctx, R.o.texture, &R.tex.w, &R.tex.h, &R.tex.rgba)) {
            fail(&R, "--texture");
            goto out;
        }
        snprintf(R.tex_desc, sizeof R.tex_desc, "%s", R.o.texture);
    } else {
        if (make_texture(&R.tex)) {
            nomem();
            goto out;
        }
        snprintf(R.tex_desc, sizeof R.tex_desc, "built-in procedural %dx%d", CMP_TEX_SIDE,
                 CMP_TEX_SIDE);
    }
    if (R.synthetic) {
        if ((rc = load_synthetic(&R)) != 0)
            goto out;
        synth_pstart[0] = 0;
        synth_pstart[1] = R.syn.nt;
        R.m.pstart = synth_pstart;
        rc = 1;
    } else if (load_scene(&R, &in)) {
        goto out;
    }
    R.np_tri = R.m.pstart[R.m.nparcels];
    R.obj_face = trs_alloc_array(R.m.nt ? R.m.nt : 1, sizeof *R.obj_face);
    if (!R.obj_face) {
        nomem();
        goto out;
    }
    memset(R.obj_face, 0xff, (R.m.nt ? R.m.nt : 1) * sizeof *R.obj_face);
    if (make_reference(&R) || flatten_method(&R, TRS_MAP_FLATTEN, R.o.refine) ||
        flatten_method(&R, TRS_MAP_PROJECTION, R.o.refine) || compare_stage(&R) ||
        parcel_stats(&R))
        goto out;
    if (!R.quiet)
        fprintf(stderr, "terrascene compare: L2 stretch flatten %.4f, projection %.4f\n",
                R.M[0].total.l2_stretch, R.M[1].total.l2_stretch);
    /* files other tools recompute the figures from */
    if (write_mtl(&R, "flatten.mtl") || write_mtl(&R, "projection.mtl") ||
        write_obj(&R, "flatten.obj", "flatten.mtl", R.M[0].uv, R.M[0].comp, "flatten") ||
        write_obj(&R, "projection.obj", "projection.mtl", R.M[1].uv, R.M[0].comp, "projection"))
        goto out;
    if (R.synthetic) {
        char *tp = path_in(&R, "texture.png");
        int w = tp ? trs_image_write(R.ctx, tp, R.tex.w, R.tex.h, 4, R.tex.rgba, 4 * (size_t)R.tex.w)
                   : TRS_ERR_NOMEM;
        trs_free(tp);
        if (w) {
            fail(&R, "writing texture.png");
            goto out;
        }
    }
    if (write_mtl(&R, "reference.mtl") ||
        write_obj(&R, "reference.obj", "reference.mtl", R.ref, R.M[0].comp,
                  R.synthetic ? "exact unfolding (SNR reference)"
                              : "converged ARAP map (SNR reference)"))
        goto out;
    if (align_methods(&R) || render_views(&R) || heat_maps(&R) || snr(&R))
        goto out;
    if (R.o.write_stretch && write_stretch_field(&R, &in))
        goto out;
    if (write_csv(&R) || write_json(&R) || write_md(&R))
        goto out;
    if (!R.quiet)
        fprintf(stderr, "terrascene compare: SNR_rms flatten %.3f, projection %.3f; wrote %s/\n",
                R.M[0].snr, R.M[1].snr, R.o.outdir);
    rc = 0;
out:
    run_free(&R);
    return rc;
}
