/* camera.c - pinhole, orbit and orthographic cameras, resolved relative to
 * the scene's local origin in double precision.  The convention is the one
 * documented with trs_camera in terrascene.h.  GPL-2.0-or-later. */
#include "raycast.h"

#include <math.h>
#include <string.h>

/** Ortho rays start at least this far (metres) above the highest vertex. */
#define CAM_ORTHO_CLEARANCE 1.0
/** A camera position or look point farther than this (metres, per axis)
 *  from the scene's origin is refused: the ray arithmetic would lose every
 *  digit of the scene (and overflow further out). */
#define CAM_MAX_DISTANCE 1e9
/** Smallest sine of the angle between the up vector and the view direction
 *  (about 2e-4 degrees). */
#define CAM_MIN_UP_SINE 1e-12

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double norm3(double v[3])
{
    double l = sqrt(dot3(v, v));
    if (l > 0) {
        v[0] /= l;
        v[1] /= l;
        v[2] /= l;
    }
    return l;
}

int cam_setup(trs_ctx *ctx, const trs_camera *cam, const double origin[3], int W, int H,
              double ztop, cam_frame *out)
{
    int k;
    memset(out, 0, sizeof *out);
    out->W = W;
    out->H = H;
    for (k = 0; k < 3; k++)
        out->pos[k] = cam->pos[k] - origin[k];
    if (cam->ortho) {
        const double *e = cam->ortho_extent;
        double zc = cam->pos[2] - origin[2];
        if (!(e[2] > e[0]) || !(e[3] > e[1]) || !isfinite(e[0] + e[1] + e[2] + e[3]))
            return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: empty or non-finite ortho extent");
        out->ortho = 1;
        out->ext[0] = e[0] - origin[0];
        out->ext[1] = e[1] - origin[1];
        out->ext[2] = e[2] - origin[0];
        out->ext[3] = e[3] - origin[1];
        if (!isfinite(zc))
            zc = ztop + CAM_ORTHO_CLEARANCE;
        out->zstart = zc > ztop + CAM_ORTHO_CLEARANCE ? zc : ztop + CAM_ORTHO_CLEARANCE;
        out->tshift = zc - out->zstart;
        out->f[2] = -1;
        return TRS_OK;
    }
    if (!(cam->vfov > 0 && cam->vfov < 180))
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_render: vfov %g outside (0, 180) degrees",
                       cam->vfov);
    {
        /* say what is wrong with the camera, in the order a user fixes it */
        static const char *const what[3] = {"position", "look point", "up vector"};
        const double *v[3] = {cam->pos, cam->look, cam->up};
        double up[3], m = 0;
        int j;
        for (j = 0; j < 3; j++) {
            if (!isfinite(v[j][0]) || !isfinite(v[j][1]) || !isfinite(v[j][2]))
                return trs_err(ctx, TRS_ERR_MISUSE, "camera %s (%g, %g, %g) is not finite", what[j], v[j][0],
                               v[j][1], v[j][2]);
            for (k = 0; j < 2 && k < 3; k++)
                if (fabs(v[j][k] - origin[k]) > CAM_MAX_DISTANCE)
                    return trs_err(ctx, TRS_ERR_MISUSE,
                                   "camera %s (%g, %g, %g) is more than %g m from the scene: out of range", what[j],
                                   v[j][0], v[j][1], v[j][2], CAM_MAX_DISTANCE);
        }
        for (k = 0; k < 3; k++)
            out->f[k] = (cam->look[k] - origin[k]) - out->pos[k];
        if (!(norm3(out->f) > 0))
            return trs_err(ctx, TRS_ERR_MISUSE, "camera look point equals its position (%g, %g, %g)", cam->pos[0],
                           cam->pos[1], cam->pos[2]);
        /* the up vector's direction only: scaled first, so that a huge or
         * tiny (but non-zero) vector neither overflows nor vanishes */
        for (k = 0; k < 3; k++)
            m = fmax(m, fabs(cam->up[k]));
        if (!(m > 0))
            return trs_err(ctx, TRS_ERR_MISUSE, "camera up vector is zero");
        for (k = 0; k < 3; k++)
            up[k] = cam->up[k] / m;
        norm3(up);
        cross3(out->f, up, out->r);
        if (!(norm3(out->r) > CAM_MIN_UP_SINE))
            return trs_err(ctx, TRS_ERR_MISUSE,
                           "camera up vector (%g, %g, %g) is parallel to the view direction (%g, %g, %g): "
                           "give an up vector that is not along the line of sight",
                           cam->up[0], cam->up[1], cam->up[2], out->f[0], out->f[1], out->f[2]);
    }
    cross3(out->r, out->f, out->u);
    out->ty = tan(0.5 * cam->vfov * TRS_PI / 180.0);
    out->tx = out->ty * (double)W / (double)H;
    /* sx = (2 fx / W - 1) tx and sy = (1 - 2 fy / H) ty are affine in (fx, fy) */
    for (k = 0; k < 3; k++) {
        out->D0[k] = out->f[k] - out->tx * out->r[k] + out->ty * out->u[k];
        out->Dx[k] = 2.0 * out->tx / (double)W * out->r[k];
        out->Dy[k] = -2.0 * out->ty / (double)H * out->u[k];
        out->D0f[k] = (float)out->D0[k];
        out->Dxf[k] = (float)out->Dx[k];
        out->Dyf[k] = (float)out->Dy[k];
    }
    return TRS_OK;
}

void cam_ray_raw(const cam_frame *c, double fx, double fy, double o[3], double d[3])
{
    int k;
    if (c->ortho) {
        o[0] = c->ext[0] + fx * (c->ext[2] - c->ext[0]) / c->W;
        o[1] = c->ext[3] - fy * (c->ext[3] - c->ext[1]) / c->H;
        o[2] = c->zstart;
        d[0] = d[1] = 0;
        d[2] = -1;
        return;
    }
    for (k = 0; k < 3; k++) {
        o[k] = c->pos[k];
        d[k] = c->D0[k] + fx * c->Dx[k] + fy * c->Dy[k];
    }
}

void cam_ray(const cam_frame *c, double fx, double fy, double o[3], double d[3])
{
    cam_ray_raw(c, fx, fy, o, d);
    if (!c->ortho) {
        double il = 1.0 / sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        d[0] *= il;
        d[1] *= il;
        d[2] *= il;
    }
}

void cam_orbit(const double target[3], double azimuth, double tilt, double distance, double vfov,
               trs_camera *out)
{
    double az = azimuth * TRS_PI / 180.0, tl = tilt * TRS_PI / 180.0;
    double h[3], f[3];
    int k;
    /* h: horizontal direction from the camera towards the target */
    h[0] = -sin(az);
    h[1] = -cos(az);
    h[2] = 0;
    for (k = 0; k < 3; k++)
        f[k] = sin(tl) * h[k];
    f[2] = -cos(tl);
    for (k = 0; k < 3; k++) {
        out->look[k] = target[k];
        out->pos[k] = target[k] - distance * f[k];
        out->up[k] = cos(tl) * h[k];
    }
    out->up[2] = sin(tl);
    out->vfov = vfov;
    out->ortho = 0;
}
