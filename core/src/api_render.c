/* api_render.c - public entry points of the render stage: cameras, render
 * options, rendering, and scenes made from a plain mesh.  Argument
 * validation lives here; the work is in camera.c, raycast.c, shade.c,
 * texture.c and bvh.c.  GPL-2.0-or-later. */
#include "flatten.h"
#include "raycast.h"
#include "scene.h"

#include <math.h>
#include <string.h>

/** Default camera: azimuth and tilt (degrees), field of view, framing margin. */
#define DEFAULT_CAM_AZIMUTH 200.0
#define DEFAULT_CAM_TILT 55.0
#define DEFAULT_CAM_VFOV 45.0
#define DEFAULT_CAM_MARGIN 1.02
/** Largest image side accepted (pixels). */
#define RENDER_MAX_SIDE 32768

TRS_API void trs_camera_init(trs_camera *cam)
{
    if (!cam)
        return;
    memset(cam, 0, sizeof *cam);
    cam->look[1] = 1;
    cam->up[2] = 1;
    cam->vfov = DEFAULT_CAM_VFOV;
}

TRS_API void trs_render_opts_init(trs_render_opts *o)
{
    if (!o)
        return;
    memset(o, 0, sizeof *o);
    o->width = 1280;
    o->height = 800;
    o->spp = 4;
    o->filter = TRS_FILTER_TENT;
    o->method = TRS_MAP_FLATTEN;
    o->shade = TRS_SHADE_TEXTURE;
    o->sun_azimuth = 315;
    o->sun_altitude = 45;
    o->ambient = 0.35;
    o->shadows = 0;
    o->smooth_normals = 1;
    o->exaggeration = 1;
    o->haze = 0;
    o->outlines = 0;
    o->outline_width = 1.5;
    o->sky_top[0] = 96;
    o->sky_top[1] = 148;
    o->sky_top[2] = 214;
    o->sky_horizon[0] = 206;
    o->sky_horizon[1] = 222;
    o->sky_horizon[2] = 236;
    o->preview = 0;
    o->stretch_max = 2;
    o->composite_sky = 0;
}

/* Bounds of the scene (absolute) and its mean terrain height: from the TIN
 * when built, else from the parcels' extent and the elevation points. */
static int scene_bounds(trs_ctx *ctx, const trs_scene *s, double lo[3], double hi[3], double *zmean,
                        const char *fn)
{
    size_t i;
    int k;
    double zs = 0;
    for (k = 0; k < 3; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
    if (s->tin && s->tin->nv) {
        for (i = 0; i < s->tin->nv; i++)
            for (k = 0; k < 3; k++) {
                double v = s->tin->xyz[3 * i + (size_t)k] + s->origin[k];
                lo[k] = v < lo[k] ? v : lo[k];
                hi[k] = v > hi[k] ? v : hi[k];
                if (k == 2)
                    zs += v;
            }
        *zmean = zs / (double)s->tin->nv;
        return TRS_OK;
    }
    if (s->nparcels && s->npoints) {
        lo[0] = s->pextent[0];
        lo[1] = s->pextent[1];
        hi[0] = s->pextent[2];
        hi[1] = s->pextent[3];
        for (i = 0; i < s->npoints; i++) {
            double z = s->pts[3 * i + 2] + s->origin[2];
            lo[2] = z < lo[2] ? z : lo[2];
            hi[2] = z > hi[2] ? z : hi[2];
            zs += z;
        }
        *zmean = zs / (double)s->npoints;
        return TRS_OK;
    }
    return trs_err(ctx, TRS_ERR_MISUSE, "%s: the scene has no terrain yet (add parcels and elevation, or build the TIN)",
                   fn);
}

TRS_API int trs_camera_orbit(trs_ctx *ctx, const trs_scene *scene, const double *target,
                             double azimuth, double tilt, double distance, double vfov,
                             trs_camera *out)
{
    double tg[3];
    if (!ctx || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_orbit: NULL argument");
    if (!isfinite(azimuth) || !(tilt >= 0 && tilt < 180) || !(distance > 0) || !isfinite(distance) ||
        !(vfov > 0 && vfov < 180))
        return trs_err(ctx, TRS_ERR_MISUSE,
                       "trs_camera_orbit: need finite azimuth, tilt in [0, 180), distance > 0, vfov in (0, 180) "
                       "(got %g, %g, %g, %g)",
                       azimuth, tilt, distance, vfov);
    if (target) {
        memcpy(tg, target, sizeof tg);
        if (!isfinite(tg[0] + tg[1] + tg[2]))
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_orbit: non-finite target");
    } else {
        double lo[3], hi[3], zm;
        int r;
        if (!scene)
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_orbit: need a scene or a target");
        if ((r = scene_bounds(ctx, scene, lo, hi, &zm, "trs_camera_orbit")) != TRS_OK)
            return r;
        tg[0] = 0.5 * (lo[0] + hi[0]);
        tg[1] = 0.5 * (lo[1] + hi[1]);
        tg[2] = zm;
    }
    trs_camera_init(out);
    cam_orbit(tg, azimuth, tilt, distance, vfov, out);
    return TRS_OK;
}

/* The land the default camera frames (absolute): the parcels' extent, at the
 * lowest and highest terrain within it (TIN vertices once built, else the
 * elevation points; the whole terrain's z range if none lies inside); the
 * whole mesh for a mesh scene or a scene without parcels.  *zmean: mean
 * terrain height (the orbit target's). */
static int frame_bounds(trs_ctx *ctx, const trs_scene *s, double lo[3], double hi[3], double *zmean)
{
    double zl = INFINITY, zh = -INFINITY;
    const double *e = s->pextent;
    size_t i, n = 0;
    int r = scene_bounds(ctx, s, lo, hi, zmean, "trs_camera_default");
    if (r != TRS_OK || s->from_mesh || !s->nparcels || !(e[2] >= e[0]) || !(e[3] >= e[1]) ||
        !isfinite(e[0] + e[1] + e[2] + e[3]))
        return r;
    if (s->tin && s->tin->nv) {
        n = s->tin->nv;
        for (i = 0; i < n; i++) {
            const double *p = s->tin->xyz + 3 * i;
            double x = p[0] + s->origin[0], y = p[1] + s->origin[1], z = p[2] + s->origin[2];
            if (x >= e[0] && x <= e[2] && y >= e[1] && y <= e[3]) {
                zl = z < zl ? z : zl;
                zh = z > zh ? z : zh;
            }
        }
    } else {
        for (i = 0; i < s->npoints; i++) {
            const double *p = s->pts + 3 * i;
            double x = p[0] + s->origin[0], y = p[1] + s->origin[1], z = p[2] + s->origin[2];
            if (x >= e[0] && x <= e[2] && y >= e[1] && y <= e[3]) {
                zl = z < zl ? z : zl;
                zh = z > zh ? z : zh;
            }
        }
    }
    lo[0] = e[0];
    lo[1] = e[1];
    hi[0] = e[2];
    hi[1] = e[3];
    if (zl <= zh) {
        lo[2] = zl;
        hi[2] = zh;
    }
    return TRS_OK;
}

static int frame_camera(trs_ctx *ctx, const trs_scene *scene, double aspect, double azimuth,
                        double tilt, double vfov, trs_camera *out);

TRS_API int trs_camera_default(trs_ctx *ctx, const trs_scene *scene, double aspect,
                               trs_camera *out)
{
    return trs_camera_frame(ctx, scene, aspect, DEFAULT_CAM_AZIMUTH, DEFAULT_CAM_TILT, out);
}

TRS_API int trs_camera_frame(trs_ctx *ctx, const trs_scene *scene, double aspect, double azimuth,
                             double tilt, trs_camera *out)
{
    if (!ctx || !scene || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_frame: NULL argument");
    if (!(aspect > 0) || !isfinite(aspect))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_frame: aspect %g must be > 0", aspect);
    if (!isfinite(azimuth) || !(tilt >= 0 && tilt < 90))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_frame: azimuth %g / tilt %g: tilt must be in [0, 90)",
                       azimuth, tilt);
    return frame_camera(ctx, scene, aspect, azimuth, tilt, DEFAULT_CAM_VFOV, out);
}

/* trs_camera_frame for any vertical field of view (arguments checked). */
static int frame_camera(trs_ctx *ctx, const trs_scene *scene, double aspect, double azimuth,
                        double tilt, double vfov, trs_camera *out)
{
    double lo[3], hi[3], zm, tg[3], ty, tx, f[3], r[3], u[3], l, cx[8], cy[8], cz[8];
    double dist = -INFINITY, xa[2] = {-INFINITY, INFINITY}, ya[2] = {-INFINITY, INFINITY}, pos[3], s;
    int rc, k, c, i;
    if ((rc = frame_bounds(ctx, scene, lo, hi, &zm)) != TRS_OK)
        return rc;
    tg[0] = 0.5 * (lo[0] + hi[0]);
    tg[1] = 0.5 * (lo[1] + hi[1]);
    tg[2] = 0.5 * (lo[2] + hi[2]);
    trs_camera_init(out);
    cam_orbit(tg, azimuth, tilt, 1.0, vfov, out);
    /* camera frame of the orbit direction */
    for (k = 0; k < 3; k++) {
        f[k] = out->look[k] - out->pos[k];
        u[k] = out->up[k];
    }
    r[0] = f[1] * u[2] - f[2] * u[1];
    r[1] = f[2] * u[0] - f[0] * u[2];
    r[2] = f[0] * u[1] - f[1] * u[0];
    l = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (k = 0; k < 3; k++)
        r[k] /= l;
    ty = tan(0.5 * vfov * TRS_PI / 180.0) / DEFAULT_CAM_MARGIN;
    tx = ty * aspect;
    /* the 8 corners in the frame (x right, y up, z along the view) about tg */
    for (c = 0; c < 8; c++) {
        double p[3];
        p[0] = (c & 1 ? hi[0] : lo[0]) - tg[0];
        p[1] = (c & 2 ? hi[1] : lo[1]) - tg[1];
        p[2] = (c & 4 ? hi[2] : lo[2]) - tg[2];
        cx[c] = cy[c] = cz[c] = 0;
        for (k = 0; k < 3; k++) {
            cx[c] += p[k] * r[k];
            cy[c] += p[k] * u[k];
            cz[c] += p[k] * f[k];
        }
    }
    /* Camera at tg - D f + a r + b u, view direction f: corner i is inside
     * horizontally iff |cx_i - a| <= tx (cz_i + D).  Some a fits all corners
     * iff cx_i - cx_j <= tx (cz_i + cz_j + 2 D) for all i, j: the smallest
     * such D, both ways, is the tightest framing; a and b centre the
     * corners' interval. */
    for (c = 0; c < 8; c++)
        for (i = 0; i < 8; i++) {
            dist = fmax(dist, 0.5 * ((cx[c] - cx[i]) / tx - cz[c] - cz[i]));
            dist = fmax(dist, 0.5 * ((cy[c] - cy[i]) / ty - cz[c] - cz[i]));
        }
    for (c = 0; c < 8; c++)
        dist = fmax(dist, 1e-6 - cz[c]); /* every corner in front */
    if (!(dist > 0) || !isfinite(dist))
        dist = 1;
    for (c = 0; c < 8; c++) {
        xa[0] = fmax(xa[0], cx[c] - tx * (cz[c] + dist));
        xa[1] = fmin(xa[1], cx[c] + tx * (cz[c] + dist));
        ya[0] = fmax(ya[0], cy[c] - ty * (cz[c] + dist));
        ya[1] = fmin(ya[1], cy[c] + ty * (cz[c] + dist));
    }
    /* within the feasible offsets, the ones that centre the corners' image:
     * the highest and lowest projected corner equally far from the centre
     * (both decrease as the offset grows: bisection) */
    {
        double ab[2];
        int axis;
        for (axis = 0; axis < 2; axis++) {
            const double *cc = axis ? cy : cx, t = axis ? ty : tx;
            double a0 = axis ? ya[0] : xa[0], a1 = axis ? ya[1] : xa[1], m = 0.5 * (a0 + a1);
            if (a0 <= a1)
                for (i = 0; i < 60; i++) {
                    double pmax = -INFINITY, pmin = INFINITY;
                    m = 0.5 * (a0 + a1);
                    for (c = 0; c < 8; c++) {
                        double pc = (cc[c] - m) / (t * (cz[c] + dist));
                        pmax = fmax(pmax, pc);
                        pmin = fmin(pmin, pc);
                    }
                    if (pmax + pmin > 0)
                        a0 = m;
                    else
                        a1 = m;
                }
            ab[axis] = m;
        }
        for (k = 0; k < 3; k++)
            pos[k] = tg[k] - dist * f[k] + ab[0] * r[k] + ab[1] * u[k];
    }
    /* the orbit target: where the view axis meets the mean terrain height
     * (f points down: tilt < 90) */
    s = f[2] < 0 ? (pos[2] - zm) / -f[2] : dist;
    if (!(s > 0) || !isfinite(s))
        s = dist;
    for (k = 0; k < 3; k++)
        tg[k] = pos[k] + s * f[k];
    cam_orbit(tg, azimuth, tilt, s, vfov, out);
    return TRS_OK;
}

TRS_API int trs_camera_ortho(trs_ctx *ctx, const trs_scene *scene, const double *extent,
                             trs_camera *out)
{
    double lo[3], hi[3], zm, e[4];
    int r;
    if (!ctx || !out || (!scene && !extent))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_ortho: NULL argument");
    lo[2] = 0;
    hi[2] = 0;
    if (scene) {
        if ((r = scene_bounds(ctx, scene, lo, hi, &zm, "trs_camera_ortho")) != TRS_OK)
            return r;
    }
    if (extent) {
        memcpy(e, extent, sizeof e);
    } else {
        e[0] = lo[0];
        e[1] = lo[1];
        e[2] = hi[0];
        e[3] = hi[1];
    }
    if (!(e[2] > e[0]) || !(e[3] > e[1]) || !isfinite(e[0] + e[1] + e[2] + e[3]))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_camera_ortho: empty or non-finite extent");
    trs_camera_init(out);
    out->ortho = 1;
    memcpy(out->ortho_extent, e, sizeof e);
    out->pos[0] = out->look[0] = 0.5 * (e[0] + e[2]);
    out->pos[1] = out->look[1] = 0.5 * (e[1] + e[3]);
    out->pos[2] = hi[2] + 1.0 + 0.01 * (hi[2] - lo[2]);
    out->look[2] = lo[2];
    out->up[0] = 0;
    out->up[1] = 1;
    out->up[2] = 0;
    return TRS_OK;
}

/* ---- view requests ---------------------------------------------------- */

TRS_API void trs_view_init(trs_view *v)
{
    int k;
    if (!v)
        return;
    memset(v, 0, sizeof *v);
    v->azimuth = v->tilt = v->distance = v->vfov = NAN;
    v->zoom = 1;
    for (k = 0; k < 3; k++)
        v->target[k] = v->pos[k] = v->look[k] = v->up[k] = NAN;
    for (k = 0; k < 4; k++)
        v->ortho_extent[k] = NAN;
}

static int is_set(double v) { return !isnan(v); }

/* every asked field finite and in range; the message names the field */
static int check_view(trs_ctx *ctx, const trs_view *v)
{
    int k, nt = 0, ne = 0;
    if (is_set(v->azimuth) && !isfinite(v->azimuth))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: azimuth %g must be finite (degrees)", v->azimuth);
    if (is_set(v->tilt) && !(v->tilt >= 0 && v->tilt < 180))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: tilt %g must be in [0, 180) degrees", v->tilt);
    if (is_set(v->distance) && !(v->distance > 0 && isfinite(v->distance)))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: distance %g must be > 0 metres", v->distance);
    if (is_set(v->vfov) && !(v->vfov > 0 && v->vfov < 180))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: vfov %g must be in (0, 180) degrees", v->vfov);
    if (!(v->zoom > 0 && isfinite(v->zoom)))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: zoom %g must be > 0", v->zoom);
    for (k = 0; k < 3; k++)
        nt += is_set(v->target[k]);
    if (nt && (nt < 3 || !isfinite(v->target[0] + v->target[1] + v->target[2])))
        return trs_err(ctx, TRS_ERR_MISUSE, "view: target needs three finite coordinates");
    if (v->has_pos) {
        double d = 0;
        if (!isfinite(v->pos[0] + v->pos[1] + v->pos[2] + v->look[0] + v->look[1] + v->look[2]))
            return trs_err(ctx, TRS_ERR_MISUSE, "view: pos and look need three finite coordinates each");
        for (k = 0; k < 3; k++)
            d += (v->pos[k] - v->look[k]) * (v->pos[k] - v->look[k]);
        if (!(d > 0))
            return trs_err(ctx, TRS_ERR_MISUSE, "view: pos and look are the same point");
    }
    for (k = 0; k < 4; k++)
        ne += is_set(v->ortho_extent[k]);
    if (ne && ne < 4)
        return trs_err(ctx, TRS_ERR_MISUSE, "view: ortho_extent needs all four of xmin, ymin, xmax, ymax");
    return TRS_OK;
}

TRS_API int trs_view_camera(trs_ctx *ctx, const trs_scene *scene, const trs_view *v, double aspect,
                            trs_camera *out)
{
    double az, tilt, vfov, tg[3], dist, lo[3], hi[3], zm;
    trs_camera fr;
    int rc, k;
    if (!ctx || !scene || !v || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_view_camera: NULL argument");
    if (!(aspect > 0) || !isfinite(aspect))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_view_camera: aspect %g must be > 0", aspect);
    if ((rc = check_view(ctx, v)) != TRS_OK)
        return rc;
    if (v->ortho)
        return trs_camera_ortho(ctx, scene, is_set(v->ortho_extent[0]) ? v->ortho_extent : NULL, out);
    if (v->has_pos) {
        trs_camera_init(out);
        memcpy(out->pos, v->pos, sizeof out->pos);
        memcpy(out->look, v->look, sizeof out->look);
        if (is_set(v->up[0]) || is_set(v->up[1]) || is_set(v->up[2]))
            for (k = 0; k < 3; k++)
                out->up[k] = is_set(v->up[k]) ? v->up[k] : 0;
        out->vfov = is_set(v->vfov) ? v->vfov : DEFAULT_CAM_VFOV;
        return TRS_OK;
    }
    az = is_set(v->azimuth) ? v->azimuth : DEFAULT_CAM_AZIMUTH;
    tilt = is_set(v->tilt) ? v->tilt : DEFAULT_CAM_TILT;
    vfov = is_set(v->vfov) ? v->vfov : DEFAULT_CAM_VFOV;
    if (tilt < 90) {
        /* the framing at this angle gives what is not asked */
        if ((rc = frame_camera(ctx, scene, aspect, az, tilt, vfov, &fr)) != TRS_OK)
            return rc;
    } else {
        /* horizontal or upward: no framing; the scene's centre at the
         * default view's distance */
        if ((rc = frame_camera(ctx, scene, aspect, DEFAULT_CAM_AZIMUTH, DEFAULT_CAM_TILT,
                               DEFAULT_CAM_VFOV, &fr)) != TRS_OK)
            return rc;
        if ((rc = scene_bounds(ctx, scene, lo, hi, &zm, "trs_view_camera")) != TRS_OK)
            return rc;
        fr.look[0] = 0.5 * (lo[0] + hi[0]);
        fr.look[1] = 0.5 * (lo[1] + hi[1]);
        fr.look[2] = zm;
    }
    dist = 0;
    for (k = 0; k < 3; k++)
        dist += (fr.pos[k] - fr.look[k]) * (fr.pos[k] - fr.look[k]);
    dist = sqrt(dist);
    if (is_set(v->distance))
        dist = v->distance;
    for (k = 0; k < 3; k++)
        tg[k] = is_set(v->target[0]) ? v->target[k] : fr.look[k];
    if (!is_set(v->target[0]) && !is_set(v->distance) && v->zoom == 1 && tilt < 90) {
        *out = fr; /* exactly the framed camera (trs_camera_default when nothing is asked) */
        return TRS_OK;
    }
    trs_camera_init(out);
    cam_orbit(tg, az, tilt, dist * v->zoom, vfov, out);
    return TRS_OK;
}

TRS_API int trs_view_from_camera(trs_ctx *ctx, const trs_camera *cam, trs_view *out)
{
    double d[3], len = 0, h;
    int k;
    if (!ctx || !cam || !out)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_view_from_camera: NULL argument");
    trs_view_init(out);
    if (cam->ortho) {
        out->ortho = 1;
        memcpy(out->ortho_extent, cam->ortho_extent, sizeof out->ortho_extent);
        return TRS_OK;
    }
    for (k = 0; k < 3; k++) {
        d[k] = cam->pos[k] - cam->look[k];
        len += d[k] * d[k];
    }
    len = sqrt(len);
    if (!(len > 0) || !isfinite(len))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_view_from_camera: pos and look are the same point");
    h = sqrt(d[0] * d[0] + d[1] * d[1]);
    if (h > 1e-9 * len) {
        out->azimuth = fmod(atan2(d[0], d[1]) * 180.0 / TRS_PI + 360.0, 360.0);
    } else {
        /* straight down: the azimuth is in the up vector, which points away
         * from where an orbit camera at that azimuth stands: -(sin a, cos a) */
        double hu = sqrt(cam->up[0] * cam->up[0] + cam->up[1] * cam->up[1]);
        out->azimuth = hu > 1e-12 ? fmod(atan2(-cam->up[0], -cam->up[1]) * 180.0 / TRS_PI + 360.0, 360.0) : 0.0;
    }
    out->tilt = acos(fmax(-1.0, fmin(1.0, d[2] / len))) * 180.0 / TRS_PI;
    out->distance = len;
    memcpy(out->target, cam->look, sizeof out->target);
    out->vfov = cam->vfov;
    return TRS_OK;
}

static int check_opts(trs_ctx *ctx, const trs_render_opts *o, const trs_render_buffers *b)
{
    if (o->width < 1 || o->height < 1 || o->width > RENDER_MAX_SIDE || o->height > RENDER_MAX_SIDE)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: image size %d x %d outside 1..%d", o->width,
                       o->height, RENDER_MAX_SIDE);
    if (o->spp != 1 && o->spp != 4 && o->spp != 9 && o->spp != 16)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: spp %d is not 1, 4, 9 or 16", o->spp);
    if (o->filter != TRS_FILTER_BOX && o->filter != TRS_FILTER_TENT)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: unknown filter %d", o->filter);
    if (o->method != TRS_MAP_FLATTEN && o->method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: unknown mapping method %d", o->method);
    if (o->shade != TRS_SHADE_TEXTURE && o->shade != TRS_SHADE_UNLIT && o->shade != TRS_SHADE_STRETCH)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: unknown shade mode %d", o->shade);
    if (!isfinite(o->sun_azimuth) || !(o->sun_altitude >= -90 && o->sun_altitude <= 90))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: sun azimuth %g / altitude %g out of range",
                       o->sun_azimuth, o->sun_altitude);
    if (!(o->ambient >= 0 && o->ambient <= 1))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: ambient %g outside [0, 1]", o->ambient);
    if (!(o->exaggeration > 0) || !isfinite(o->exaggeration) || o->exaggeration > 1000)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: exaggeration %g outside (0, 1000]",
                       o->exaggeration);
    if (!(o->haze >= 0) || !isfinite(o->haze))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: haze %g must be >= 0", o->haze);
    if (o->outlines && (!(o->outline_width > 0) || !isfinite(o->outline_width)))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: outline width %g must be > 0", o->outline_width);
    if (o->shade == TRS_SHADE_STRETCH && !(o->stretch_max > 1))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: stretch_max %g must be > 1", o->stretch_max);
    if (o->window[2] || o->window[3] || o->window[0] || o->window[1]) {
        const int *w = o->window;
        if (w[2] < 1 || w[3] < 1 || w[0] < 0 || w[1] < 0 || w[0] > o->width - w[2] || w[1] > o->height - w[3])
            return trs_err(ctx, TRS_ERR_MISUSE,
                           "trs_scene_render: window %d,%d %d x %d is not inside the %d x %d frame (or empty)", w[0],
                           w[1], w[2], w[3], o->width, o->height);
        if (w[0] % TRS_RENDER_WINDOW_ALIGN || w[1] % TRS_RENDER_WINDOW_ALIGN)
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: window origin %d,%d must be a multiple of %d pixels",
                           w[0], w[1], TRS_RENDER_WINDOW_ALIGN);
    }
    if (b->rgba && b->rgba_stride &&
        b->rgba_stride < 4 * (size_t)(o->window[2] > 0 ? o->window[2] : o->width))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: rgba_stride %zu < 4 * width", b->rgba_stride);
    return TRS_OK;
}

TRS_API int trs_scene_render(trs_ctx *ctx, trs_scene *scene, const trs_camera *cam,
                             const trs_render_opts *opts, const trs_render_buffers *bufs,
                             trs_render_stats *stats, trs_progress_fn progress, void *user)
{
    trs_progress prog;
    double build_ms = 0;
    int r;
    if (!ctx || !scene || !cam || !opts || !bufs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: NULL argument");
    if (stats)
        memset(stats, 0, sizeof *stats);
    if ((r = check_opts(ctx, opts, bufs)) != TRS_OK)
        return r;
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: build the TIN first (trs_scene_build_tin)");
    trs_progress_init(&prog, progress, user);
    if ((r = scene_render_prepare(ctx, scene, opts->exaggeration, opts, &build_ms)) != TRS_OK)
        return r;
    r = scene_render(ctx, scene, cam, opts, bufs, stats, progress ? &prog : NULL);
    if (stats)
        stats->build_ms = build_ms;
    return r;
}

TRS_API int trs_scene_prepare_render(trs_ctx *ctx, trs_scene *scene, int method)
{
    trs_render_opts o;
    double ms;
    int r;
    if (!ctx || !scene)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render: NULL argument");
    if (method != TRS_MAP_FLATTEN && method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render: unknown mapping method %d", method);
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render: build the TIN first");
    trs_render_opts_init(&o);
    o.method = method;
    o.outlines = 1;
    if ((r = scene_render_prepare(ctx, scene, scene->rcache ? scene->rcache->exag : 1.0, &o, &ms)) != TRS_OK)
        return r;
    if (scene->uv[method]) {
        o.shade = TRS_SHADE_STRETCH;
        if ((r = scene_render_prepare(ctx, scene, scene->rcache->exag, &o, &ms)) != TRS_OK)
            return r;
    }
    return TRS_OK;
}

TRS_API int trs_scene_prepare_render_opts(trs_ctx *ctx, trs_scene *scene, const trs_render_opts *opts)
{
    double ms;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!scene || !opts)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render_opts: NULL argument");
    if (opts->method != TRS_MAP_FLATTEN && opts->method != TRS_MAP_PROJECTION)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render_opts: unknown mapping method %d", opts->method);
    if (!(opts->exaggeration > 0) || !isfinite(opts->exaggeration))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render_opts: exaggeration %g is not positive",
                       opts->exaggeration);
    if (!scene->tin)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_prepare_render_opts: build the TIN first");
    return scene_render_prepare(ctx, scene, opts->exaggeration, opts, &ms);
}

TRS_API int trs_scene_create_from_mesh(trs_ctx *ctx, size_t nv, const double *xyz, size_t nt,
                                       const int32_t *tris, const double *uv, trs_scene **out)
{
    trs_scene *s;
    tin_mesh *m;
    size_t i;
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    int k;
    if (out)
        *out = NULL;
    if (!ctx || !out || !xyz || !tris)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_create_from_mesh: NULL argument");
    if (nv < 3 || nt < 1 || nv > (size_t)INT32_MAX || nt > (size_t)INT32_MAX / 4)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_create_from_mesh: %zu vertices / %zu triangles out of range",
                       nv, nt);
    for (i = 0; i < nv; i++) {
        if (!isfinite(xyz[3 * i] + xyz[3 * i + 1] + xyz[3 * i + 2]))
            return trs_err(ctx, TRS_ERR_INPUT, "trs_scene_create_from_mesh: vertex %zu is not finite", i);
        for (k = 0; k < 2; k++) {
            lo[k] = xyz[3 * i + (size_t)k] < lo[k] ? xyz[3 * i + (size_t)k] : lo[k];
            hi[k] = xyz[3 * i + (size_t)k] > hi[k] ? xyz[3 * i + (size_t)k] : hi[k];
        }
        if (uv && !isfinite(uv[2 * i] + uv[2 * i + 1]))
            return trs_err(ctx, TRS_ERR_INPUT, "trs_scene_create_from_mesh: uv of vertex %zu is not finite", i);
    }
    for (i = 0; i < 3 * nt; i++)
        if (tris[i] < 0 || (size_t)tris[i] >= nv)
            return trs_err(ctx, TRS_ERR_INPUT, "trs_scene_create_from_mesh: triangle %zu: vertex index %d outside 0..%zu",
                           i / 3, (int)tris[i], nv - 1);
    s = trs_calloc(1, sizeof *s);
    if (!s)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_create_from_mesh: out of memory");
    s->opts.z_scale = 1;
    s->from_mesh = 1;
    s->origin[0] = 0.5 * (lo[0] + hi[0]);
    s->origin[1] = 0.5 * (lo[1] + hi[1]);
    s->origin[2] = 0;
    s->pextent[0] = lo[0];
    s->pextent[1] = lo[1];
    s->pextent[2] = hi[0];
    s->pextent[3] = hi[1];
    s->nparcels = 1;
    s->fid = trs_calloc(1, sizeof *s->fid);
    s->tin = m = trs_calloc(1, sizeof *m);
    if (!s->fid || !m)
        goto nomem;
    m->nv = nv;
    m->nt = nt;
    m->nparcels = 1;
    m->xyz = trs_mallocarray(nv, 3 * sizeof(double));
    m->tri = trs_mallocarray(nt, 3 * sizeof(int32_t));
    m->tri_parcel = trs_calloc(nt, sizeof(int32_t));
    m->parcel_tri_start = trs_calloc(2, sizeof(size_t));
    s->tri_fid = trs_calloc(nt, sizeof(int64_t));
    if (!m->xyz || !m->tri || !m->tri_parcel || !m->parcel_tri_start || !s->tri_fid)
        goto nomem;
    for (i = 0; i < nv; i++)
        for (k = 0; k < 3; k++)
            m->xyz[3 * i + (size_t)k] = xyz[3 * i + (size_t)k] - s->origin[k];
    memcpy(m->tri, tris, nt * 3 * sizeof(int32_t));
    m->parcel_tri_start[1] = nt;
    if (uv) {
        int meth;
        for (meth = 0; meth < 2; meth++) {
            flat_result *fr = trs_calloc(1, sizeof *fr);
            s->uv[meth] = fr;
            if (!fr)
                goto nomem;
            fr->nt = nt;
            fr->opts.method = meth;
            fr->uv = trs_mallocarray(nt, 6 * sizeof(double));
            fr->tri_component = trs_calloc(nt, sizeof(int32_t));
            if (!fr->uv || !fr->tri_component)
                goto nomem;
            for (i = 0; i < nt; i++) {
                int c;
                for (c = 0; c < 3; c++) {
                    fr->uv[6 * i + 2 * (size_t)c] = uv[2 * (size_t)tris[3 * i + (size_t)c]];
                    fr->uv[6 * i + 2 * (size_t)c + 1] = uv[2 * (size_t)tris[3 * i + (size_t)c] + 1];
                }
            }
        }
    }
    *out = s;
    return TRS_OK;
nomem:
    trs_scene_destroy(s);
    return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_create_from_mesh: out of memory (%zu vertices, %zu triangles)",
                   nv, nt);
}

TRS_API int trs_scene_render_prepared(trs_ctx *ctx, const trs_scene *scene, const trs_camera *cam,
                                      const trs_render_opts *opts, const trs_render_buffers *bufs,
                                      trs_render_stats *stats, trs_progress_fn progress, void *user)
{
    trs_progress prog;
    int r;
    if (!ctx || !scene || !cam || !opts || !bufs)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render_prepared: NULL argument");
    if (stats)
        memset(stats, 0, sizeof *stats);
    if ((r = check_opts(ctx, opts, bufs)) != TRS_OK)
        return r;
    if ((r = scene_render_ready(ctx, scene, opts)) != TRS_OK)
        return r;
    trs_progress_init(&prog, progress, user);
    return scene_render(ctx, scene, cam, opts, bufs, stats, progress ? &prog : NULL);
}
