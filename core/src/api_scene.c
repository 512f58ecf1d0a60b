/* api_scene.c - the scene and its in-memory inputs: creation, parcels (WKB),
 * elevation points, TIN triangles, the texture table as arrays, the working
 * CRS choice, scene queries.  Like every api_<stage>.c, it validates the
 * public arguments before calling into the modules.
 * GPL-2.0-or-later. */
#include "trs_internal.h"
#include "io.h"
#include "scene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>


/** Largest accepted number of parcels / points / texture rows (guards
 *  against garbage counts; ~2^31 keeps int32 indices valid). */
#define TRS_MAX_ITEMS ((size_t)INT32_MAX - 1)

TRS_API void trs_scene_opts_init(trs_scene_opts *opts)
{
    if (!opts)
        return;
    memset(opts, 0, sizeof *opts);
    opts->z_scale = 1.0;
}

TRS_API int trs_scene_create(trs_ctx *ctx, const trs_scene_opts *opts, trs_scene **out)
{
    trs_scene *s;
    trs_scene_opts def;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_create: out is NULL");
    *out = NULL;
    if (!opts) {
        trs_scene_opts_init(&def);
        opts = &def;
    }
    if (!isfinite(opts->z_scale) || opts->z_scale <= 0)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_create: z_scale must be a positive number, got %g",
                       opts->z_scale);
    s = trs_calloc(1, sizeof *s);
    if (!s)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_create: out of memory");
    s->opts = *opts;
    if (opts->working_crs) {
        int proj = 0, metres = 0, rc;
        char *canon = NULL;
        rc = io_crs_describe(ctx, opts->working_crs, &canon, &proj, &metres);
        if (rc != TRS_OK) {
            trs_scene_destroy(s);
            return rc;
        }
        if (!proj || !metres) {
            trs_mfree(canon);
            trs_scene_destroy(s);
            return trs_err(ctx, TRS_ERR_CRS, "working CRS '%s' is not a projected CRS in metres",
                           opts->working_crs);
        }
        s->opt_working_crs = canon;
    }
    if (opts->assume_crs) {
        int proj = 0, metres = 0, rc;
        char *canon = NULL;
        rc = io_crs_describe(ctx, opts->assume_crs, &canon, &proj, &metres);
        if (rc != TRS_OK) {
            trs_scene_destroy(s);
            return rc;
        }
        s->opt_assume_crs = canon;
    }
    s->opts.working_crs = s->opt_working_crs;
    s->opts.assume_crs = s->opt_assume_crs;
    *out = s;
    return TRS_OK;
}

/* Resolves an input layer's CRS: its own, else the assumed one, else error. */
static int input_crs(trs_ctx *ctx, const trs_scene *s, const char *crs, const char *what,
                     const char **use)
{
    if (crs && *crs) {
        *use = crs;
        return TRS_OK;
    }
    if (s->opt_assume_crs) {
        *use = s->opt_assume_crs;
        return TRS_OK;
    }
    return trs_err(ctx, TRS_ERR_CRS, "the %s have no CRS; say which it is (--assume-crs EPSG:n)", what);
}

/* Transforms xy pairs (stride in doubles) from @p src into the working CRS
 * when they differ. */
static int to_working(trs_ctx *ctx, const trs_scene *s, const char *src, size_t n, double *xy,
                      size_t stride, const char *what)
{
    char *canon = NULL;
    int proj, metres, rc, same;
    rc = io_crs_describe(ctx, src, &canon, &proj, &metres);
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (CRS of the %s)", what);
        return rc;
    }
    same = strcmp(canon, s->crs) == 0;
    trs_mfree(canon);
    if (same)
        return TRS_OK;
    rc = io_crs_transform(ctx, src, s->crs, n, xy, stride);
    if (rc != TRS_OK)
        trs_err_append(ctx, " (reprojecting the %s)", what);
    return rc;
}

/* "UTM zone 38N" for "EPSG:32638" (else ""). */
static void utm_zone_name(const char *code, char *buf, size_t size)
{
    int c = 0;
    buf[0] = '\0';
    if (sscanf(code, "EPSG:%d", &c) == 1 && ((c > 32600 && c <= 32660) || (c > 32700 && c <= 32760)))
        snprintf(buf, size, "UTM zone %d%c", c % 100, c < 32700 ? 'N' : 'S');
}

/* "36.6 N, 44.4 E" */
static void lonlat_text(const double c[2], char *buf, size_t size)
{
    snprintf(buf, size, "%.1f %c, %.1f %c", fabs(c[1]), c[1] < 0 ? 'S' : 'N', fabs(c[0]),
             c[0] < 0 ? 'W' : 'E');
}

/* The extent of the parcels' npts ring vertices (still in their own CRS)
 * and its centre. */
static void parcels_extent(const trs_scene *s, size_t npts, double lo[2], double hi[2], double mid[2])
{
    size_t i;
    lo[0] = lo[1] = INFINITY;
    hi[0] = hi[1] = -INFINITY;
    for (i = 0; i < npts; i++) {
        lo[0] = fmin(lo[0], s->ring_xy[2 * i]);
        lo[1] = fmin(lo[1], s->ring_xy[2 * i + 1]);
        hi[0] = fmax(hi[0], s->ring_xy[2 * i]);
        hi[1] = fmax(hi[1], s->ring_xy[2 * i + 1]);
    }
    mid[0] = 0.5 * (lo[0] + hi[0]);
    mid[1] = 0.5 * (lo[1] + hi[1]);
}

/* Parcels in a geographic CRS: their coordinates must be longitudes and
 * latitudes; the message names the coordinate that is none. */
static int check_lonlat_range(trs_ctx *ctx, const char *canon, const double lo[2], const double hi[2],
                              const double mid[2])
{
    double bad[2];
    if (lo[0] >= -540.0 && hi[0] <= 540.0 && lo[1] >= -90.0 && hi[1] <= 90.0)
        return TRS_OK;
    if (!(lo[0] >= -540.0 && hi[0] <= 540.0)) {
        bad[0] = fabs(lo[0]) > fabs(hi[0]) ? lo[0] : hi[0];
        bad[1] = mid[1];
    } else {
        bad[0] = mid[0];
        bad[1] = fabs(lo[1]) > fabs(hi[1]) ? lo[1] : hi[1];
    }
    return trs_err(ctx, TRS_ERR_CRS,
                   "the parcels' CRS %.200s is geographic (longitude/latitude in "
                   "degrees) but their coordinates reach (%.10g, %.10g), which is no "
                   "longitude/latitude",
                   canon, bad[0], bad[1]);
}

/* The parcels' centre @p mid (in @p src) as longitude/latitude @p ll and,
 * for a projected CRS in metres, the CRS's scale there (*psc; the report's
 * crs_parcels_scale).  *local: an engineering (local) frame in metres with
 * no longitude/latitude, when no working CRS is asked: nothing to measure. */
static int centre_lonlat(trs_ctx *ctx, trs_scene *s, const char *src, int proj, int metres,
                         const double mid[2], double ll[2], io_crs_scale *psc, int *local)
{
    int rc;
    *local = 0;
    ll[0] = mid[0];
    ll[1] = mid[1];
    if (!proj)
        return TRS_OK;
    rc = io_crs_transform(ctx, src, "EPSG:4326", 1, ll, 2);
    if (rc != TRS_OK && metres && !s->opt_working_crs) {
        ctx->errmsg[0] = '\0';
        *local = 1;
        return TRS_OK;
    }
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (the centre of the parcels)");
        return rc;
    }
    if (metres) {
        rc = io_crs_scale_at(ctx, src, mid[0], mid[1], psc);
        if (rc != TRS_OK)
            return rc;
        if (psc->known)
            s->crs_parcels_scale = psc->worst;
    }
    return TRS_OK;
}

/* The place names of the messages: the centre as text, its UTM zone's
 * code ("EPSG:32638") and name ("UTM zone 38N"). */
typedef struct crs_place {
    char where[64], utm[32], zone[32];
} crs_place;

/* --crs: kept unless its scale error at the parcels' centre exceeds
 * TRS_CRS_MAX_SCALE_ERROR. */
static int use_option_crs(trs_ctx *ctx, trs_scene *s, const char *src, const double mid[2],
                          const crs_place *pl)
{
    double w[2] = {mid[0], mid[1]};
    io_crs_scale sc;
    int rc;
    s->crs_choice = TRS_CRS_FROM_OPTION;
    rc = io_crs_transform(ctx, src, s->opt_working_crs, 1, w, 2);
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (the centre of the parcels)");
        return rc;
    }
    rc = io_crs_scale_at(ctx, s->opt_working_crs, w[0], w[1], &sc);
    if (rc != TRS_OK)
        return rc;
    if (sc.known && sc.error > TRS_CRS_MAX_SCALE_ERROR)
        return trs_err(ctx, TRS_ERR_CRS,
                       "working CRS %.200s is not metric at the parcels' centre (%s): its "
                       "scale factor there is %.4f east-west and %.4f north-south (lengths "
                       "%+.2f %%, areas %+.2f %%; at most %g %% on lengths is accepted); use "
                       "a CRS made for the area, e.g. %s (%s)",
                       s->opt_working_crs, pl->where, sc.parallel, sc.meridional,
                       100.0 * (sc.worst - 1.0), 100.0 * (sc.areal - 1.0),
                       100.0 * TRS_CRS_MAX_SCALE_ERROR, pl->utm, pl->zone);
    s->crs_scale = sc.known ? sc.worst : NAN;
    s->crs = trs_strdup(s->opt_working_crs);
    return s->crs ? TRS_OK : TRS_ERR_NOMEM;
}

/* The UTM zone of the centre @p ll, for the reason given; its scale there. */
static int use_utm(trs_ctx *ctx, trs_scene *s, const char *reason, const double ll[2], const crs_place *pl)
{
    double w[2] = {ll[0], ll[1]};
    io_crs_scale sc;
    int rc;
    s->crs_choice = TRS_CRS_FROM_UTM;
    s->crs_reason = reason;
    s->crs = trs_strdup(pl->utm);
    if (!s->crs)
        return TRS_ERR_NOMEM;
    rc = io_crs_transform(ctx, "EPSG:4326", pl->utm, 1, w, 2);
    if (rc == TRS_OK)
        rc = io_crs_scale_at(ctx, pl->utm, w[0], w[1], &sc);
    if (rc != TRS_OK)
        return rc;
    s->crs_scale = sc.known ? sc.worst : NAN;
    return TRS_OK;
}

/* The parcels' own CRS as the working CRS (*scale: its scale factor). */
static int use_parcels_crs(trs_scene *s, const char *canon, double scale)
{
    s->crs_choice = TRS_CRS_FROM_PARCELS;
    s->crs_scale = scale;
    s->crs = trs_strdup(canon);
    return s->crs ? TRS_OK : TRS_ERR_NOMEM;
}

/* The working CRS of a scene whose parcels (s->ring_xy, npts points, still
 * in @p src) were just read: --crs if given (refused when its scale error
 * at the parcels' centre exceeds TRS_CRS_MAX_SCALE_ERROR), else the
 * parcels' CRS when it is projected in metres and within that error, else
 * the UTM zone of the centre.  Fills s->crs and the crs_* report fields. */
static int choose_working_crs(trs_ctx *ctx, trs_scene *s, const char *src, size_t npts)
{
    char *canon = NULL;
    int proj = 0, metres = 0, local = 0, rc;
    double lo[2], hi[2], mid[2], ll[2];
    io_crs_scale psc;
    crs_place pl;

    memset(&psc, 0, sizeof psc);
    s->crs_scale = s->crs_parcels_scale = NAN;
    s->crs_reason = "";
    s->crs_centre[0] = s->crs_centre[1] = NAN;
    rc = io_crs_describe(ctx, src, &canon, &proj, &metres);
    if (rc != TRS_OK) {
        trs_err_append(ctx, " (CRS of the parcels)");
        return rc;
    }
    s->crs_parcels = canon;
    parcels_extent(s, npts, lo, hi, mid);
    if (!proj && (rc = check_lonlat_range(ctx, canon, lo, hi, mid)) != TRS_OK)
        return rc;
    rc = centre_lonlat(ctx, s, src, proj, metres, mid, ll, &psc, &local);
    if (rc != TRS_OK)
        return rc;
    if (local) /* kept as it is */
        return use_parcels_crs(s, canon, NAN);
    s->crs_centre[0] = ll[0];
    s->crs_centre[1] = ll[1];
    lonlat_text(ll, pl.where, sizeof pl.where);
    rc = io_crs_utm_for(ctx, ll[0], ll[1], pl.utm, sizeof pl.utm);
    if (rc != TRS_OK)
        return rc;
    utm_zone_name(pl.utm, pl.zone, sizeof pl.zone);

    if (s->opt_working_crs)
        return use_option_crs(ctx, s, src, mid, &pl);
    if (proj && metres) {
        /* kept unless PROJ measures a scale error beyond the threshold */
        if (!psc.known || psc.error <= TRS_CRS_MAX_SCALE_ERROR)
            return use_parcels_crs(s, canon, psc.known ? psc.worst : NAN);
        trs_warn(ctx,
                 "the parcels' CRS %.200s is not metric at their centre (%s): scale factor "
                 "%.4f east-west and %.4f north-south (lengths %+.2f %%, areas %+.2f %%; at "
                 "most %g %% on lengths is accepted); working in %s (%s) instead",
                 canon, pl.where, psc.parallel, psc.meridional, 100.0 * (psc.worst - 1.0),
                 100.0 * (psc.areal - 1.0), 100.0 * TRS_CRS_MAX_SCALE_ERROR, pl.utm, pl.zone);
    }
    return use_utm(ctx, s, !proj ? "geographic" : !metres ? "not metres" : "scale error", ll, &pl);
}

TRS_API int trs_scene_get_crs_report(trs_ctx *ctx, const trs_scene *s, trs_crs_report *out)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_crs_report: NULL argument");
    memset(out, 0, sizeof *out);
    if (!s->have_crs || !s->crs_choice)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_crs_report: the scene has no parcels");
    out->crs = s->crs;
    out->choice = s->crs_choice;
    out->choice_name = s->crs_choice == TRS_CRS_FROM_PARCELS ? "parcels"
                       : s->crs_choice == TRS_CRS_FROM_UTM   ? "utm"
                                                             : "option";
    out->parcels_crs = s->crs_parcels ? s->crs_parcels : "";
    out->reason = s->crs_reason ? s->crs_reason : "";
    out->scale_factor = s->crs_scale;
    out->parcels_scale_factor = s->crs_parcels_scale;
    out->max_scale_error = TRS_CRS_MAX_SCALE_ERROR;
    out->centre_lonlat[0] = s->crs_centre[0];
    out->centre_lonlat[1] = s->crs_centre[1];
    return TRS_OK;
}

/** Largest |x| or |y| of an input in the working CRS (metres): the
 *  Earth's circumference is 4e7 m; beyond this a coordinate is a unit or
 *  CRS mistake, and the exact predicates would overflow further out. */
#define TRS_MAX_COORD 1e9
/** Largest |Z| (metres, after z_scale): no terrain is 1000 km high; beyond
 *  this flattening and shading overflow. */
#define TRS_MAX_Z 1e6

/* Message for a vertex or point whose value is beyond the limits above;
 * "" when it is within them.  @p z may be NaN (no Z). */
static const char *range_problem(double x, double y, double z)
{
    if (!isfinite(x) || !isfinite(y))
        return "x/y is not finite in the working CRS";
    if (fabs(x) > TRS_MAX_COORD || fabs(y) > TRS_MAX_COORD)
        return "x/y is out of range (at most 1e9 m from the working CRS's origin)";
    if (isinf(z))
        return "Z is not finite after the z-scale (overflow)";
    if (fabs(z) > TRS_MAX_Z)
        return "Z is out of range after the z-scale (at most 1e6 m)";
    return "";
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

TRS_API int trs_scene_add_parcels_wkb(trs_ctx *ctx, trs_scene *s, const char *crs, size_t n,
                                      const unsigned char *const *wkb, const size_t *wkb_size,
                                      const int64_t *fid, size_t nveg,
                                      const char *const *veg_names, const double *areas,
                                      size_t row_stride)
{
    return trs_scene_add_parcels_wkb_progress(ctx, s, crs, n, wkb, wkb_size, fid, nveg, veg_names, areas,
                                              row_stride, NULL, NULL);
}

/* The row of parcel @p i's vegetation areas (@p row_stride bytes apart). */
static const double *area_row(const double *areas, size_t row_stride, size_t i)
{
    return (const double *)(const void *)((const char *)areas + i * row_stride);
}

/* Arguments of trs_scene_add_parcels_wkb: handles, counts, stride,
 * vegetation names, one geometry per parcel. */
static int parcels_check_args(trs_ctx *ctx, const trs_scene *s, size_t n,
                              const unsigned char *const *wkb, const size_t *wkb_size,
                              const int64_t *fid, size_t nveg, const char *const *veg_names,
                              const double *areas, size_t row_stride)
{
    size_t i, j;
    if (!s || !wkb || !wkb_size || !fid || !veg_names || !areas)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_parcels_wkb: NULL argument");
    if (s->nparcels || s->from_mesh)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_parcels_wkb: the scene already has parcels");
    if (n == 0)
        return trs_err(ctx, TRS_ERR_INPUT, "the parcel layer has no features");
    if (n > TRS_MAX_ITEMS || nveg == 0 || nveg > 4096)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_parcels_wkb: bad count (n=%zu, nveg=%zu)", n, nveg);
    if (row_stride < nveg * sizeof(double) || row_stride % sizeof(double))
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_scene_add_parcels_wkb: row_stride %zu must be a multiple of 8 and >= %zu",
                       row_stride, nveg * sizeof(double));
    for (j = 0; j < nveg; j++) {
        size_t k;
        if (!veg_names[j] || !*veg_names[j])
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_parcels_wkb: vegetation name %zu is empty", j);
        for (k = 0; k < j; k++)
            if (!strcmp(veg_names[j], veg_names[k]))
                return trs_err(ctx, TRS_ERR_INPUT, "vegetation field '%s' is given twice", veg_names[j]);
    }
    for (i = 0; i < n; i++)
        if (!wkb[i] || wkb_size[i] == 0)
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: empty geometry", (long long)fid[i]);
    return TRS_OK;
}

/* Every area finite (NaN = none) and >= 0. */
static int parcels_check_areas(trs_ctx *ctx, size_t n, const int64_t *fid, size_t nveg,
                               const char *const *veg_names, const double *areas, size_t row_stride)
{
    size_t i, j;
    for (i = 0; i < n; i++) {
        const double *row = area_row(areas, row_stride, i);
        for (j = 0; j < nveg; j++)
            if (isinf(row[j]) || row[j] < 0)
                return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: field '%s' has %s area %g",
                               (long long)fid[i], veg_names[j], isinf(row[j]) ? "an infinite" : "a negative",
                               row[j]);
    }
    return TRS_OK;
}

/* No fid twice. */
static int parcels_check_unique_fids(trs_ctx *ctx, size_t n, const int64_t *fid)
{
    int64_t *sorted = trs_mallocarray(n, sizeof *sorted);
    size_t i;
    if (!sorted)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_add_parcels_wkb: out of memory");
    memcpy(sorted, fid, n * sizeof *sorted);
    qsort(sorted, n, sizeof *sorted, cmp_i64);
    for (i = 1; i < n; i++)
        if (sorted[i] == sorted[i - 1]) {
            long long d = (long long)sorted[i];
            trs_mfree(sorted);
            return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld appears twice", d);
        }
    trs_mfree(sorted);
    return TRS_OK;
}

/* Copies the fids, the vegetation names and the area table into the scene
 * (TRS_ERR_NOMEM without a message; parcels_drop frees a partial copy). */
static int parcels_copy_attributes(trs_scene *s, size_t n, const int64_t *fid, size_t nveg,
                                   const char *const *veg_names, const double *areas, size_t row_stride)
{
    size_t i, j;
    s->fid = trs_mallocarray(n, sizeof *s->fid);
    s->areas = trs_mallocarray(n * nveg, sizeof *s->areas);
    s->veg_names = trs_calloc(nveg, sizeof *s->veg_names);
    if (!s->fid || !s->areas || !s->veg_names)
        return TRS_ERR_NOMEM;
    s->nveg = nveg;
    for (j = 0; j < nveg; j++)
        if (!(s->veg_names[j] = trs_strdup(veg_names[j])))
            return TRS_ERR_NOMEM;
    for (i = 0; i < n; i++) {
        s->fid[i] = fid[i];
        memcpy(s->areas + i * nveg, area_row(areas, row_stride, i), nveg * sizeof(double));
    }
    return TRS_OK;
}

/* Every parcel's WKB into the scene's rings, one progress step each. */
static int parcels_parse_geometries(trs_ctx *ctx, trs_scene *s, size_t n, const unsigned char *const *wkb,
                                    const size_t *wkb_size, const int64_t *fid, trs_progress_fn progress,
                                    void *user)
{
    trs_progress prog;
    size_t i;
    int rc;
    trs_progress_init(&prog, progress, user);
    for (i = 0; i < n; i++) {
        trs_progress sub = trs_progress_sub(&prog, (double)i / (double)n, (double)(i + 1) / (double)n);
        rc = trs_progress_report(ctx, &prog, (double)i / (double)n, "parcels");
        if (rc == TRS_OK)
            rc = scene_parse_wkb(ctx, s, (int32_t)i, fid[i], wkb[i], wkb_size[i], progress ? &sub : NULL);
        if (rc != TRS_OK)
            return rc;
    }
    return TRS_OK;
}

/* The rings' npts vertices from @p src into the working CRS, Z scaled, each
 * within the limits (range_problem). */
static int parcels_to_working(trs_ctx *ctx, trs_scene *s, const char *src, size_t npts)
{
    size_t i, j;
    int rc = to_working(ctx, s, src, npts, s->ring_xy, 2, "parcels");
    if (rc != TRS_OK)
        return rc;
    for (i = 0; i < npts; i++)
        if (!isnan(s->ring_z[i]))
            s->ring_z[i] *= s->opts.z_scale;
    for (j = 0; j < s->nrings; j++)
        for (i = s->ring_off[j]; i < s->ring_off[j + 1]; i++) {
            const char *why = range_problem(s->ring_xy[2 * i], s->ring_xy[2 * i + 1], s->ring_z[i]);
            if (*why)
                return trs_err(ctx, TRS_ERR_INPUT, "parcel fid %lld: vertex (%.10g, %.10g, Z %g): %s",
                               (long long)s->fid[s->ring_parcel[j]], s->ring_xy[2 * i], s->ring_xy[2 * i + 1],
                               s->ring_z[i], why);
        }
    return TRS_OK;
}

/* The parcels' extent and the local origin (its centre, rounded to the
 * metre); the rings made relative to it. */
static void parcels_set_origin(trs_scene *s, size_t npts)
{
    double ext[4] = {INFINITY, INFINITY, -INFINITY, -INFINITY};
    size_t i;
    for (i = 0; i < npts; i++) {
        ext[0] = fmin(ext[0], s->ring_xy[2 * i]);
        ext[1] = fmin(ext[1], s->ring_xy[2 * i + 1]);
        ext[2] = fmax(ext[2], s->ring_xy[2 * i]);
        ext[3] = fmax(ext[3], s->ring_xy[2 * i + 1]);
    }
    memcpy(s->pextent, ext, sizeof ext);
    s->origin[0] = floor(0.5 * (ext[0] + ext[2]) + 0.5);
    s->origin[1] = floor(0.5 * (ext[1] + ext[3]) + 0.5);
    s->origin[2] = 0;
    for (i = 0; i < npts; i++) {
        s->ring_xy[2 * i] -= s->origin[0];
        s->ring_xy[2 * i + 1] -= s->origin[1];
    }
}

/* Leaves the scene as it was before a failed add: no parcels. */
static void parcels_drop(trs_scene *s, size_t nveg)
{
    size_t j;
    trs_mfree(s->fid);
    trs_mfree(s->areas);
    if (s->veg_names)
        for (j = 0; j < nveg; j++)
            trs_mfree(s->veg_names[j]);
    trs_mfree(s->veg_names);
    trs_mfree(s->crs);
    trs_mfree(s->crs_parcels);
    s->crs_parcels = NULL;
    s->fid = NULL;
    s->areas = NULL;
    s->veg_names = NULL;
    s->crs = NULL;
    s->have_crs = 0;
    s->nveg = 0;
    s->nrings = 0;
    s->nparts = 0;
}

TRS_API int trs_scene_add_parcels_wkb_progress(trs_ctx *ctx, trs_scene *s, const char *crs, size_t n,
                                               const unsigned char *const *wkb, const size_t *wkb_size,
                                               const int64_t *fid, size_t nveg,
                                               const char *const *veg_names, const double *areas,
                                               size_t row_stride, trs_progress_fn progress, void *user)
{
    const char *src = NULL;
    size_t npts;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    /* the arguments, then the values, before the scene changes */
    rc = parcels_check_args(ctx, s, n, wkb, wkb_size, fid, nveg, veg_names, areas, row_stride);
    if (rc == TRS_OK)
        rc = input_crs(ctx, s, crs, "parcels", &src);
    if (rc == TRS_OK)
        rc = parcels_check_areas(ctx, n, fid, nveg, veg_names, areas, row_stride);
    if (rc == TRS_OK)
        rc = parcels_check_unique_fids(ctx, n, fid);
    if (rc != TRS_OK)
        return rc;

    /* attributes, rings, working CRS, local origin */
    rc = parcels_copy_attributes(s, n, fid, nveg, veg_names, areas, row_stride);
    if (rc == TRS_ERR_NOMEM)
        rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_add_parcels_wkb: out of memory");
    if (rc == TRS_OK)
        rc = parcels_parse_geometries(ctx, s, n, wkb, wkb_size, fid, progress, user);
    npts = rc == TRS_OK ? s->ring_off[s->nrings] : 0;
    if (rc == TRS_OK) {
        rc = choose_working_crs(ctx, s, src, npts);
        if (rc == TRS_ERR_NOMEM)
            rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_add_parcels_wkb: out of memory");
    }
    if (rc == TRS_OK) {
        s->have_crs = 1;
        rc = parcels_to_working(ctx, s, src, npts);
    }
    if (rc != TRS_OK) {
        parcels_drop(s, nveg);
        return rc;
    }
    parcels_set_origin(s, npts);
    s->nparcels = n;
    scene_drop_derived(s, 0);
    return TRS_OK;
}

/* Copies n xyz points (byte stride) into a new array, transformed into the
 * working CRS and made relative to the origin; z scaled. */
static int import_xyz(trs_ctx *ctx, trs_scene *s, const char *crs, size_t n, const double *xyz,
                      size_t stride, size_t per_item, const char *what, double **out)
{
    const char *src = NULL;
    double *p;
    size_t i, k;
    int rc;
    *out = NULL;
    rc = input_crs(ctx, s, crs, what, &src);
    if (rc != TRS_OK)
        return rc;
    p = trs_mallocarray(n * per_item, 3 * sizeof(double));
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "out of memory copying %zu %s", n, what);
    for (i = 0; i < n; i++) {
        const double *q = (const double *)(const void *)((const char *)xyz + i * stride);
        for (k = 0; k < 3 * per_item; k++) {
            if (!isfinite(q[k])) {
                trs_mfree(p);
                return trs_err(ctx, TRS_ERR_INPUT, "%s: item %zu has a %s coordinate (%s)", what, i,
                               isnan(q[k]) ? "NaN" : "infinite", (k % 3) == 2 ? "z" : (k % 3) ? "y" : "x");
            }
            p[3 * i * per_item + k] = q[k];
        }
    }
    rc = to_working(ctx, s, src, n * per_item, p, 3, what);
    if (rc != TRS_OK) {
        trs_mfree(p);
        return rc;
    }
    for (i = 0; i < n * per_item; i++) {
        const char *why;
        p[3 * i + 2] *= s->opts.z_scale;
        why = range_problem(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
        if (*why) {
            rc = trs_err(ctx, TRS_ERR_INPUT, "%s: item %zu (%.10g, %.10g, Z %g): %s", what, i / per_item, p[3 * i],
                         p[3 * i + 1], p[3 * i + 2], why);
            trs_mfree(p);
            return rc;
        }
        p[3 * i] -= s->origin[0];
        p[3 * i + 1] -= s->origin[1];
    }
    *out = p;
    return TRS_OK;
}

TRS_API int trs_scene_add_points(trs_ctx *ctx, trs_scene *s, const char *crs, size_t n,
                                 const double *xyz, size_t stride)
{
    double *p;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || (!xyz && n))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_points: NULL argument");
    if (!s->have_crs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_points: add the parcels first (they fix the working CRS)");
    if (stride < 3 * sizeof(double) || n > TRS_MAX_ITEMS - s->npoints)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_points: bad stride %zu or count %zu", stride, n);
    if (n == 0)
        return TRS_OK;
    rc = import_xyz(ctx, s, crs, n, xyz, stride, 1, "elevation points", &p);
    if (rc != TRS_OK)
        return rc;
    if (s->npoints + n > s->cap_points) {
        size_t c = s->cap_points ? s->cap_points : 1024;
        double *q;
        while (c < s->npoints + n)
            c *= 2;
        q = trs_reallocarray(s->pts, c, 3 * sizeof(double));
        if (!q) {
            trs_mfree(p);
            return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_add_points: out of memory");
        }
        s->pts = q;
        s->cap_points = c;
    }
    memcpy(s->pts + 3 * s->npoints, p, n * 3 * sizeof(double));
    s->npoints += n;
    trs_mfree(p);
    scene_drop_derived(s, 1);
    return TRS_OK;
}

TRS_API int trs_scene_add_tin_triangles(trs_ctx *ctx, trs_scene *s, const char *crs, size_t n,
                                        const double *xyz, size_t stride)
{
    double *p, *q;
    int rc;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || (!xyz && n))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_tin_triangles: NULL argument");
    if (!s->have_crs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_tin_triangles: add the parcels first");
    if (stride < 9 * sizeof(double) || n > TRS_MAX_ITEMS / 3 - s->ntin_in)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_add_tin_triangles: bad stride %zu or count %zu", stride, n);
    if (n == 0)
        return TRS_OK;
    rc = import_xyz(ctx, s, crs, n, xyz, stride, 3, "TIN triangles", &p);
    if (rc != TRS_OK)
        return rc;
    q = trs_reallocarray(s->tin_in, s->ntin_in + n, 9 * sizeof(double));
    if (!q) {
        trs_mfree(p);
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_add_tin_triangles: out of memory");
    }
    s->tin_in = q;
    memcpy(s->tin_in + 9 * s->ntin_in, p, n * 9 * sizeof(double));
    s->ntin_in += n;
    trs_mfree(p);
    scene_drop_derived(s, 1);
    return TRS_OK;
}

/* trs_scene_add_dem: api_dem.c */

TRS_API int trs_scene_set_textures(trs_ctx *ctx, trs_scene *s, size_t n, const int64_t *ids,
                                   const char *const *veg, const char *const *paths)
{
    size_t i, j;
    char dup[1024];
    size_t dlen = 0;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || (n && (!ids || !veg || !paths)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_set_textures: NULL argument");
    if (n > 65536)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_set_textures: %zu rows is too many", n);
    if (n == 0)
        return trs_err(ctx, TRS_ERR_INPUT, "the texture table has no rows");
    dup[0] = 0;
    for (i = 0; i < n; i++) {
        if (!veg[i] || !*veg[i])
            return trs_err(ctx, TRS_ERR_INPUT, "texture table row %zu (id %lld): empty vegetation type", i + 1,
                           (long long)ids[i]);
        if (!paths[i] || !*paths[i])
            return trs_err(ctx, TRS_ERR_INPUT, "texture table row %zu (%s): empty image path", i + 1, veg[i]);
        for (j = 0; j < i; j++)
            if (!strcmp(veg[i], veg[j])) {
                int w = snprintf(dup + dlen, sizeof dup - dlen, "%s'%s' (rows %zu and %zu)", dlen ? ", " : "",
                                 veg[i], j + 1, i + 1);
                if (w > 0 && (size_t)w < sizeof dup - dlen)
                    dlen += (size_t)w;
                break;
            }
    }
    if (dlen)
        return trs_err(ctx, TRS_ERR_INPUT, "the texture table has duplicate vegetation types: %s", dup);
    scene_drop_selection(s); /* the TIN and texture coordinates do not depend on textures */
    scene_free_textures(s);
    s->tex_id = trs_mallocarray(n, sizeof *s->tex_id);
    s->tex_veg = trs_calloc(n, sizeof *s->tex_veg);
    s->tex_path = trs_calloc(n, sizeof *s->tex_path);
    s->tex_img = trs_calloc(n, sizeof *s->tex_img);
    s->ntex = n;
    if (!s->tex_id || !s->tex_veg || !s->tex_path || !s->tex_img)
        goto nomem;
    for (i = 0; i < n; i++) {
        s->tex_id[i] = ids[i];
        if (!(s->tex_veg[i] = trs_strdup(veg[i])) || !(s->tex_path[i] = trs_strdup(paths[i])))
            goto nomem;
    }
    return TRS_OK;
nomem:
    scene_free_textures(s);
    return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_set_textures: out of memory");
}

TRS_API int trs_scene_set_texture_rgba(trs_ctx *ctx, trs_scene *s, size_t row, size_t w, size_t h,
                                       const uint8_t *rgba, size_t row_stride)
{
    uint8_t *p;
    size_t y;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !rgba)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_set_texture_rgba: NULL argument");
    if (row >= s->ntex)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_set_texture_rgba: row %zu out of range (%zu rows)", row,
                       s->ntex);
    if (w == 0 || h == 0 || w > 32768 || h > 32768 || (row_stride && row_stride < 4 * w))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_set_texture_rgba: bad size %zux%zu / stride", w, h);
    if (!row_stride)
        row_stride = 4 * w;
    p = trs_mallocarray(w * h, 4);
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_set_texture_rgba: out of memory");
    for (y = 0; y < h; y++)
        memcpy(p + y * 4 * w, rgba + y * row_stride, 4 * w);
    trs_image_clear(&s->tex_img[row]);
    s->tex_img[row].w = (int)w;
    s->tex_img[row].h = (int)h;
    s->tex_img[row].rgba = p;
    scene_drop_derived(s, 3);
    return scene_texture_alpha(ctx, s, row, NULL);
}

TRS_API int trs_scene_get_info(trs_ctx *ctx, const trs_scene *s, trs_scene_info *out)
{
    size_t i;
    double e[4];
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_get_info: NULL argument");
    memset(out, 0, sizeof *out);
    out->parcels = s->nparcels;
    out->parts = s->nparts;
    out->points = s->npoints;
    out->textures = s->ntex;
    out->vegetation_fields = s->nveg;
    out->crs = s->crs ? s->crs : "";
    memcpy(e, s->pextent, sizeof e);
    if (!s->nparcels)
        e[0] = e[1] = e[2] = e[3] = NAN;
    for (i = 0; i < s->npoints; i++) {
        double x = s->pts[3 * i] + s->origin[0], y = s->pts[3 * i + 1] + s->origin[1];
        e[0] = fmin(e[0], x);
        e[1] = fmin(e[1], y);
        e[2] = fmax(e[2], x);
        e[3] = fmax(e[3], y);
    }
    memcpy(out->extent, e, sizeof e);
    memcpy(out->origin, s->origin, sizeof out->origin);
    if (s->tin) {
        out->tin_vertices = s->tin->nv;
        out->tin_triangles = s->tin->nt;
    }
    return TRS_OK;
}

TRS_API int trs_scene_parcel_fid(trs_ctx *ctx, const trs_scene *s, size_t i, int64_t *fid)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s || !fid)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_parcel_fid: NULL argument");
    if (i >= s->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_parcel_fid: index %zu out of range (%zu parcels)", i,
                       s->nparcels);
    *fid = s->fid[i];
    return TRS_OK;
}
