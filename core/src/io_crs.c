/* io_crs.c - the PROJ edge: CRS description, UTM zone, transforms.
 *
 * terrascene core, GPL-2.0-or-later.
 *
 * Rules (the scene applies them through these functions; see scene.c):
 *   - A CRS is given as text that PROJ accepts: "AUTH:CODE" ("EPSG:32638"),
 *     WKT1/WKT2, PROJJSON or a PROJ string ("+proj=utm +zone=38 ..."; a
 *     PROJ string without "+type=crs" gets it appended, so it means a CRS).
 *   - io_crs_describe names a CRS canonically: "AUTH:CODE" when the object
 *     carries an identifier, or when proj_identify() finds an EPSG entry
 *     with confidence >= IO_CRS_IDENTIFY_MIN; otherwise its WKT2 (2019).
 *     It says whether it is projected (projected and engineering CRSs
 *     count; a compound CRS is judged by its horizontal part, a bound CRS
 *     by its source) and whether its first axis is in metres.
 *   - The working CRS policy (projected metric kept when its scale error
 *     at the data's centre, io_crs_scale_at, is within
 *     TRS_CRS_MAX_SCALE_ERROR; geographic, feet or distorting -> UTM of the
 *     data's centre; --crs overrides but must be within the same error;
 *     missing CRS is an error unless --assume-crs) is applied by the scene
 *     (api_scene.c) with these answers.
 *   - Messages name the CRS and the cause, never a function of this file.
 *   - Axis order is always x = east / longitude, y = north / latitude
 *     (proj_normalize_for_visualization), whatever the authority says.
 *
 * PROJ state: one PJ_CONTEXT per trs_ctx, created on first use and kept in
 * ctx->proj (an io_proj wrapper that also holds the last PROJ log message),
 * released by io_crs_ctx_release() from trs_ctx_destroy().  PROJ's log
 * callback writes into that wrapper; error messages then end with
 * ": PROJ: <message>".  Nothing is printed.
 */
#include "io.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "gdal_lazy.h" /* GDAL's and PROJ's headers; their functions through the table loaded on first use */

/** Minimum proj_identify() confidence (percent) for naming a CRS by the
 *  EPSG code PROJ found for it (90: equivalent up to axis order). */
#define IO_CRS_IDENTIFY_MIN 90

/** Size of the buffer keeping the last PROJ log message. */
#define IO_PROJ_MSG_MAX 512

typedef struct io_proj {
    PJ_CONTEXT *pc;
    char msg[IO_PROJ_MSG_MAX]; /* last PROJ error/log message, "" if none */
} io_proj;

static void proj_log_cb(void *user, int level, const char *msg)
{
    io_proj *p = user;
    size_t len;
    if (!p || !msg || level > PJ_LOG_ERROR)
        return;
    /* Keep the last message, without its trailing newline. */
    snprintf(p->msg, sizeof p->msg, "%s", msg);
    len = strlen(p->msg);
    while (len > 0 && (p->msg[len - 1] == '\n' || p->msg[len - 1] == '\r'))
        p->msg[--len] = '\0';
}

/* The context's PROJ state, created on first use (loading PROJ first: no
 * PROJ call happens before this; @p crs names the CRS in the error). */
static int proj_state(trs_ctx *ctx, const char *crs, io_proj **out)
{
    io_proj *p = ctx->proj;
    int st;
    *out = NULL;
    if (p) {
        p->msg[0] = '\0';
        *out = p;
        return TRS_OK;
    }
    st = io_proj_need(ctx, "CRS '%.200s'", crs);
    if (st)
        return st;
    p = trs_calloc(1, sizeof *p);
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "out of memory creating the PROJ context");
    p->pc = proj_context_create();
    if (!p->pc) {
        trs_mfree(p);
        return trs_err(ctx, TRS_ERR_CRS, "PROJ could not create a context");
    }
    proj_log_level(p->pc, PJ_LOG_ERROR);
    proj_log_func(p->pc, p, proj_log_cb);
    ctx->proj = p;
    *out = p;
    return TRS_OK;
}

void io_crs_ctx_release(trs_ctx *ctx)
{
    io_proj *p;
    if (!ctx || !ctx->proj)
        return;
    p = ctx->proj;
    if (p->pc)
        proj_context_destroy(p->pc);
    trs_mfree(p);
    ctx->proj = NULL;
}

/* Append PROJ's last logged message (else the error text of @p obj, when
 * given) to the context's error. */
static int proj_fail(trs_ctx *ctx, io_proj *p, int code, PJ *obj)
{
    int e = obj ? proj_errno(obj) : 0;
    if (p->msg[0])
        trs_err_append(ctx, ": PROJ: %s", p->msg);
    else if (e)
        trs_err_append(ctx, ": PROJ: %s", proj_context_errno_string(p->pc, e));
    p->msg[0] = '\0';
    return code;
}

/* Parse a CRS text into a PJ that is a CRS (*out NULL on failure). */
static int crs_create(trs_ctx *ctx, io_proj *p, const char *text, const char *what, PJ **out)
{
    PJ *obj = NULL;
    *out = NULL;
    if (text[0] == '+' && !strstr(text, "type=crs")) {
        size_t len = strlen(text);
        char *t = trs_malloc(len + sizeof " +type=crs");
        if (!t)
            return trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a CRS");
        memcpy(t, text, len);
        memcpy(t + len, " +type=crs", sizeof " +type=crs");
        obj = proj_create(p->pc, t);
        trs_mfree(t);
    } else {
        obj = proj_create(p->pc, text);
    }
    if (!obj) {
        trs_err(ctx, TRS_ERR_CRS, "%s CRS '%.200s' is not understood", what, text);
        return proj_fail(ctx, p, TRS_ERR_CRS, NULL);
    }
    if (!proj_is_crs(obj)) {
        proj_destroy(obj);
        return trs_err(ctx, TRS_ERR_CRS,
                       "%s '%.200s' is not a coordinate reference system", what, text);
    }
    *out = obj;
    return TRS_OK;
}

/* The horizontal part of a CRS (source of a bound CRS, first component of
 * a compound one), as a new reference. */
static PJ *crs_horizontal(io_proj *p, PJ *crs)
{
    PJ *cur = proj_clone(p->pc, crs);
    int guard;
    for (guard = 0; cur && guard < 4; guard++) {
        PJ_TYPE t = proj_get_type(cur);
        PJ *next;
        if (t == PJ_TYPE_BOUND_CRS)
            next = proj_get_source_crs(p->pc, cur);
        else if (t == PJ_TYPE_COMPOUND_CRS)
            next = proj_crs_get_sub_crs(p->pc, cur, 0);
        else
            break;
        proj_destroy(cur);
        cur = next;
    }
    return cur;
}

/* "AUTH:CODE" of a CRS if it has (or is identified with) one; malloc'd.
 * *out NULL when there is none.  Returns a status. */
static int crs_code(trs_ctx *ctx, io_proj *p, PJ *crs, char **out)
{
    const char *auth = proj_get_id_auth_name(crs, 0);
    const char *code = proj_get_id_code(crs, 0);
    char buf[128];
    *out = NULL;
    if (auth && code) {
        snprintf(buf, sizeof buf, "%s:%s", auth, code);
    } else {
        int *conf = NULL;
        PJ_OBJ_LIST *list = proj_identify(p->pc, crs, "EPSG", NULL, &conf);
        buf[0] = '\0';
        if (list && conf && proj_list_get_count(list) > 0 && conf[0] >= IO_CRS_IDENTIFY_MIN) {
            PJ *best = proj_list_get(p->pc, list, 0);
            if (best) {
                auth = proj_get_id_auth_name(best, 0);
                code = proj_get_id_code(best, 0);
                if (auth && code)
                    snprintf(buf, sizeof buf, "%s:%s", auth, code);
                proj_destroy(best);
            }
        }
        proj_int_list_destroy(conf);
        proj_list_destroy(list);
        p->msg[0] = '\0'; /* identification failures are not errors */
        if (!buf[0])
            return TRS_OK;
    }
    *out = trs_strdup(buf);
    if (!*out)
        return trs_err(ctx, TRS_ERR_NOMEM, "out of memory reading a CRS");
    return TRS_OK;
}

int io_crs_describe(trs_ctx *ctx, const char *crs, char **canonical, int *projected,
                    int *metres)
{
    io_proj *p;
    PJ *obj, *h, *cs;
    int st, is_proj = 0, is_m = 0;
    char *name = NULL;
    if (canonical)
        *canonical = NULL;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!crs || !crs[0])
        return trs_err(ctx, TRS_ERR_MISUSE, "empty CRS text");
    st = proj_state(ctx, crs, &p);
    if (st)
        return st;
    st = crs_create(ctx, p, crs, "the", &obj);
    if (st)
        return st;
    h = crs_horizontal(p, obj);
    if (h) {
        PJ_TYPE t = proj_get_type(h);
        is_proj = (t == PJ_TYPE_PROJECTED_CRS || t == PJ_TYPE_ENGINEERING_CRS);
        cs = proj_crs_get_coordinate_system(p->pc, h);
        if (cs) {
            double factor = 0.0;
            const char *unit_name = NULL;
            if (proj_cs_get_axis_info(p->pc, cs, 0, NULL, NULL, NULL, &factor, &unit_name, NULL,
                                      NULL) &&
                is_proj)
                is_m = fabs(factor - 1.0) < 1e-12;
            proj_destroy(cs);
        }
        proj_destroy(h);
    }
    p->msg[0] = '\0';
    if (canonical) {
        st = crs_code(ctx, p, obj, &name);
        if (st) {
            proj_destroy(obj);
            return st;
        }
        if (!name) {
            const char *opts[] = {"MULTILINE=NO", NULL};
            const char *wkt = proj_as_wkt(p->pc, obj, PJ_WKT2_2019, opts);
            if (!wkt) {
                proj_destroy(obj);
                trs_err(ctx, TRS_ERR_CRS, "cannot export the CRS '%.200s' as WKT", crs);
                return proj_fail(ctx, p, TRS_ERR_CRS, NULL);
            }
            name = trs_strdup(wkt);
            if (!name) {
                proj_destroy(obj);
                return trs_err(ctx, TRS_ERR_NOMEM, "out of memory naming a CRS");
            }
        }
        *canonical = name;
    }
    proj_destroy(obj);
    if (projected)
        *projected = is_proj;
    if (metres)
        *metres = is_m;
    return TRS_OK;
}

int io_crs_utm_for(trs_ctx *ctx, double lon, double lat, char *buf, size_t bufsize)
{
    int zone, code;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!buf || bufsize < 11)
        return trs_err(ctx, TRS_ERR_MISUSE, "UTM zone name: buffer too small");
    buf[0] = '\0';
    if (!isfinite(lon) || !isfinite(lat) || lat < -90.0 || lat > 90.0)
        return trs_err(ctx, TRS_ERR_CRS, "cannot choose a UTM zone: (%.10g, %.10g) is not a longitude/latitude",
                       lon, lat);
    lon = fmod(lon + 180.0, 360.0);
    if (lon < 0)
        lon += 360.0;
    lon -= 180.0; /* [-180, 180) */
    zone = (int)floor((lon + 180.0) / 6.0) + 1;
    if (zone > 60)
        zone = 60;
    /* The UTM grid's exceptions: south-west Norway and Svalbard. */
    if (lat >= 56.0 && lat < 64.0 && lon >= 3.0 && lon < 12.0)
        zone = 32;
    if (lat >= 72.0 && lat < 84.0) {
        if (lon >= 0.0 && lon < 9.0)
            zone = 31;
        else if (lon >= 9.0 && lon < 21.0)
            zone = 33;
        else if (lon >= 21.0 && lon < 33.0)
            zone = 35;
        else if (lon >= 33.0 && lon < 42.0)
            zone = 37;
    }
    code = (lat >= 0.0 ? 32600 : 32700) + zone;
    snprintf(buf, bufsize, "EPSG:%d", code);
    return TRS_OK;
}

int io_crs_transform(trs_ctx *ctx, const char *src, const char *dst, size_t n, double *xy,
                     size_t stride_doubles)
{
    io_proj *p;
    PJ *s = NULL, *d = NULL, *op = NULL, *norm = NULL;
    size_t i, ntrans;
    int st = TRS_OK;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!src || !dst || !src[0] || !dst[0] || (n && !xy) || stride_doubles < 2)
        return trs_err(ctx, TRS_ERR_MISUSE, "coordinate transformation: bad arguments");
    if (n == 0 || !strcmp(src, dst))
        return TRS_OK;
    st = proj_state(ctx, src, &p);
    if (st)
        return st;
    st = crs_create(ctx, p, src, "source", &s);
    if (st)
        return st;
    st = crs_create(ctx, p, dst, "target", &d);
    if (st) {
        proj_destroy(s);
        return st;
    }
    if (proj_is_equivalent_to_with_ctx(p->pc, s, d, PJ_COMP_EQUIVALENT)) {
        proj_destroy(s);
        proj_destroy(d);
        return TRS_OK;
    }
    op = proj_create_crs_to_crs_from_pj(p->pc, s, d, NULL, NULL);
    if (!op) {
        trs_err(ctx, TRS_ERR_CRS, "no transformation from %.200s to %.200s",
                src, dst);
        st = proj_fail(ctx, p, TRS_ERR_CRS, NULL);
        goto done;
    }
    norm = proj_normalize_for_visualization(p->pc, op);
    if (!norm) {
        trs_err(ctx, TRS_ERR_CRS, "cannot normalise the axis order of %.200s -> %.200s",
                src, dst);
        st = proj_fail(ctx, p, TRS_ERR_CRS, NULL);
        goto done;
    }
    ntrans = proj_trans_generic(norm, PJ_FWD, xy, stride_doubles * sizeof(double), n, xy + 1,
                              stride_doubles * sizeof(double), n, NULL, 0, 0, NULL, 0, 0);
    for (i = 0; i < n; i++) {
        const double *q = xy + i * stride_doubles;
        if (!isfinite(q[0]) || !isfinite(q[1]) || q[0] == HUGE_VAL || q[1] == HUGE_VAL)
            break;
    }
    if (i < n || ntrans != n) {
        trs_err(ctx, TRS_ERR_CRS,
                "point %zu of %zu cannot be transformed from %.200s to %.200s", i + 1, n, src,
                dst);
        st = proj_fail(ctx, p, TRS_ERR_CRS, norm);
        proj_errno_reset(norm);
    }
done:
    proj_destroy(norm);
    proj_destroy(op);
    proj_destroy(d);
    proj_destroy(s);
    return st;
}

int io_crs_scale_at(trs_ctx *ctx, const char *crs, double x, double y, io_crs_scale *out)
{
    io_proj *p;
    PJ *obj = NULL, *h = NULL, *geo = NULL, *op = NULL, *norm = NULL;
    PJ_COORD c;
    PJ_FACTORS f;
    int st;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!crs || !crs[0] || !out)
        return TRS_ERR_MISUSE;
    memset(out, 0, sizeof *out);
    out->meridional = out->parallel = out->areal = out->worst = NAN;
    out->lon = out->lat = NAN;
    st = proj_state(ctx, crs, &p);
    if (st)
        return st;
    st = crs_create(ctx, p, crs, "the", &obj);
    if (st)
        return st;
    h = crs_horizontal(p, obj);
    if (!h || proj_get_type(h) != PJ_TYPE_PROJECTED_CRS) {
        /* geographic, engineering or other: no map projection to measure */
        st = TRS_OK;
        goto done;
    }
    geo = proj_crs_get_geodetic_crs(p->pc, h);
    if (geo)
        op = proj_create_crs_to_crs_from_pj(p->pc, h, geo, NULL, NULL);
    if (op)
        norm = proj_normalize_for_visualization(p->pc, op);
    if (!norm) {
        trs_err(ctx, TRS_ERR_CRS, "cannot find the longitude/latitude of (%g, %g) in %.200s", x, y,
                crs);
        st = proj_fail(ctx, p, TRS_ERR_CRS, NULL);
        goto done;
    }
    c = proj_coord(x, y, 0, 0);
    c = proj_trans(norm, PJ_FWD, c);
    if (!isfinite(c.xy.x) || !isfinite(c.xy.y) || c.xy.x == HUGE_VAL ||
        fabs(c.xy.y) > 90.0) {
        trs_err(ctx, TRS_ERR_CRS, "(%g, %g) is outside the area where %.200s is defined", x, y,
                crs);
        st = proj_fail(ctx, p, TRS_ERR_CRS, norm);
        goto done;
    }
    out->lon = c.xy.x;
    out->lat = c.xy.y;
    /* proj_factors takes the projected CRS itself (PROJ >= 8.2) and a
     * longitude/latitude in radians, in that order, on its base CRS. */
    f = proj_factors(h, proj_coord(proj_torad(c.xy.x), proj_torad(c.xy.y), 0, 0));
    if (proj_errno(h) || !isfinite(f.meridional_scale) || !isfinite(f.parallel_scale) ||
        !isfinite(f.areal_scale) || f.meridional_scale <= 0 || f.parallel_scale <= 0) {
        /* PROJ cannot differentiate this projection here: say unknown */
        proj_errno_reset(h);
        p->msg[0] = '\0';
        st = TRS_OK;
        goto done;
    }
    out->known = 1;
    out->meridional = f.meridional_scale;
    out->parallel = f.parallel_scale;
    out->areal = f.areal_scale;
    /* the scale factor furthest from 1 (as a ratio, either way) */
    out->worst = f.meridional_scale;
    if (fabs(log(f.parallel_scale)) > fabs(log(out->worst)))
        out->worst = f.parallel_scale;
    out->error = fabs(out->worst - 1.0);
    st = TRS_OK;
done:
    proj_destroy(norm);
    proj_destroy(op);
    proj_destroy(geo);
    proj_destroy(h);
    proj_destroy(obj);
    return st;
}

/* The WKT2 (2019, one line) of a CRS text; malloc'd (trs_mfree).  For
 * exports that carry the working CRS (glTF extras). */
int io_crs_wkt(trs_ctx *ctx, const char *crs, char **wkt_out)
{
    io_proj *p;
    PJ *obj;
    const char *opts[] = {"MULTILINE=NO", NULL};
    const char *wkt;
    int st;
    if (wkt_out)
        *wkt_out = NULL;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!crs || !crs[0] || !wkt_out)
        return trs_err(ctx, TRS_ERR_MISUSE, "empty CRS text");
    st = proj_state(ctx, crs, &p);
    if (st)
        return st;
    st = crs_create(ctx, p, crs, "the", &obj);
    if (st)
        return st;
    wkt = proj_as_wkt(p->pc, obj, PJ_WKT2_2019, opts);
    if (!wkt) {
        proj_destroy(obj);
        trs_err(ctx, TRS_ERR_CRS, "cannot export the CRS '%.200s' as WKT", crs);
        return proj_fail(ctx, p, TRS_ERR_CRS, NULL);
    }
    *wkt_out = trs_strdup(wkt);
    proj_destroy(obj);
    p->msg[0] = '\0';
    return *wkt_out ? TRS_OK : trs_err(ctx, TRS_ERR_NOMEM, "out of memory writing a CRS as WKT");
}
