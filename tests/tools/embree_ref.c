/* embree_ref.c - an independent reference for `terrascene render --mesh`:
 * loads a plain OBJ with its own small reader, builds an Intel Embree 3
 * scene of it and casts the pixel-centre ray of every pixel with the camera
 * convention of core/include/terrascene.h, writing the depth and triangle
 * buffers in the formats of `terrascene render --depth/--tris`.  With
 * --bench it times rtcIntersect1 and the 4/8/16-wide packet calls on one
 * thread instead.  Used by tests/cli/test_embree_cli.py.
 *
 *   build/tools/embree_ref --help
 *
 * OBJ: `v x y z` and `f` lines (i, i/t, i/t/n, i//n; 1-based or negative
 * = relative to the vertices read so far); polygons are fan-triangulated
 * (corner 0, k, k+1) in face order, so the triangle index is the one of
 * terrascene's own loader (core/cli/objload.c).  Everything else is skipped.
 *
 * Precision: the camera and the rays are computed in double, then moved to
 * a local origin (default: the centre of the mesh's bounding box) before
 * they and the vertices are converted to float for Embree.
 * GPL-2.0-or-later. */
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L
#endif
#include <embree3/rtcore.h>

#include "embree_cast.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- a minimal OBJ reader (independent of core/cli/objload.c) ---------- */

typedef struct mesh {
    size_t nv, nt, capv, capt;
    double *xyz;      /* 3 per vertex */
    uint32_t *tri;    /* 3 per triangle */
} mesh;

static int grow(void **p, size_t *cap, size_t need, size_t sz)
{
    size_t nc = *cap ? *cap : 1024;
    void *q;
    if (need <= *cap)
        return 0;
    while (nc < need)
        nc *= 2;
    q = realloc(*p, nc * sz);
    if (!q)
        return -1;
    *p = q;
    *cap = nc;
    return 0;
}

/* Parse one face corner token "i", "i/t", "i/t/n", "i//n": vertex index. */
static int corner_index(const char *tok, size_t nv, long *out)
{
    char *e;
    long v;
    errno = 0;
    v = strtol(tok, &e, 10);
    if (e == tok || errno || v == 0 || (*e && *e != '/'))
        return -1;
    if (v > 0)
        v -= 1;
    else
        v += (long)nv;
    if (v < 0)
        return -1;
    *out = v;
    return 0;
}

static int load_obj(const char *path, mesh *m)
{
    FILE *f = fopen(path, "rb");
    char line[1 << 16];
    long lineno = 0, *cv = NULL;
    size_t capc = 0, k;
    memset(m, 0, sizeof *m);
    if (!f) {
        fprintf(stderr, "embree_ref: %s: %s\n", path, strerror(errno));
        return -1;
    }
    while (fgets(line, sizeof line, f)) {
        char *s = line, *tok, *save = NULL;
        lineno++;
        while (*s == ' ' || *s == '\t')
            s++;
        if (s[0] == 'v' && (s[1] == ' ' || s[1] == '\t')) {
            double x, y, z;
            if (sscanf(s + 2, "%lf %lf %lf", &x, &y, &z) != 3)
                goto bad;
            if (grow((void **)&m->xyz, &m->capv, 3 * (m->nv + 1), sizeof *m->xyz))
                goto nomem;
            m->xyz[3 * m->nv] = x;
            m->xyz[3 * m->nv + 1] = y;
            m->xyz[3 * m->nv + 2] = z;
            m->nv++;
        } else if (s[0] == 'f' && (s[1] == ' ' || s[1] == '\t')) {
            size_t nc = 0;
            for (tok = strtok_r(s + 2, " \t\r\n", &save); tok && *tok != '#';
                 tok = strtok_r(NULL, " \t\r\n", &save)) {
                long v;
                if (corner_index(tok, m->nv, &v))
                    goto bad;
                if (grow((void **)&cv, &capc, nc + 1, sizeof *cv))
                    goto nomem;
                cv[nc++] = v;
            }
            if (nc < 3)
                goto bad;
            if (grow((void **)&m->tri, &m->capt, 3 * (m->nt + nc - 2), sizeof *m->tri))
                goto nomem;
            for (k = 1; k + 1 < nc; k++) {
                m->tri[3 * m->nt] = (uint32_t)cv[0];
                m->tri[3 * m->nt + 1] = (uint32_t)cv[k];
                m->tri[3 * m->nt + 2] = (uint32_t)cv[k + 1];
                m->nt++;
            }
        }
    }
    fclose(f);
    free(cv);
    for (k = 0; k < 3 * m->nt; k++)
        if (m->tri[k] >= m->nv) {
            fprintf(stderr, "embree_ref: %s: vertex index %u out of range\n", path, m->tri[k] + 1);
            return -1;
        }
    if (m->nv == 0 || m->nt == 0) {
        fprintf(stderr, "embree_ref: %s: no triangles\n", path);
        return -1;
    }
    return 0;
bad:
    fprintf(stderr, "embree_ref: %s:%ld: cannot parse\n", path, lineno);
    fclose(f);
    free(cv);
    return -1;
nomem:
    fprintf(stderr, "embree_ref: out of memory\n");
    fclose(f);
    free(cv);
    return -1;
}

/* ---- camera (convention of terrascene.h), in double ------------------- */

typedef struct camera {
    double pos[3], f[3], r[3], u[3];
    double tx, ty; /* tan(vfov/2) * W/H, tan(vfov/2) */
    int W, H;
} camera;

static void cross(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double normalize(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (l > 0) {
        v[0] /= l;
        v[1] /= l;
        v[2] /= l;
    }
    return l;
}

/* pos and look absolute; c->pos becomes pos - origin. */
static int camera_setup(camera *c, const double pos[3], const double look[3], const double up[3],
                        double vfov_deg, int W, int H, const double origin[3])
{
    int k;
    for (k = 0; k < 3; k++) {
        c->f[k] = look[k] - pos[k];
        c->pos[k] = pos[k] - origin[k];
    }
    if (normalize(c->f) == 0)
        return -1;
    cross(c->f, up, c->r);
    if (normalize(c->r) < 1e-12)
        return -1;
    cross(c->r, c->f, c->u);
    if (!(vfov_deg > 0 && vfov_deg < 180))
        return -1;
    c->ty = tan(0.5 * vfov_deg * (3.14159265358979323846 / 180.0));
    c->tx = c->ty * (double)W / (double)H;
    c->W = W;
    c->H = H;
    return 0;
}

/* Unit direction through film point (fx, fy), pixel units. */
static void camera_dir(const camera *c, double fx, double fy, double d[3])
{
    double sx = (2.0 * fx / c->W - 1.0) * c->tx, sy = (1.0 - 2.0 * fy / c->H) * c->ty;
    int k;
    for (k = 0; k < 3; k++)
        d[k] = c->f[k] + sx * c->r[k] + sy * c->u[k];
    normalize(d);
}

/* ---- Embree ------------------------------------------------------------ */

static void on_error(void *user, enum RTCError code, const char *str)
{
    (void)user;
    fprintf(stderr, "embree_ref: Embree error %d: %s\n", (int)code, str ? str : "");
}

static RTCScene build_scene(RTCDevice dev, const mesh *m, const double origin[3], enum RTCBuildQuality q,
                            int robust)
{
    RTCScene sc = rtcNewScene(dev);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m->nv);
    unsigned *ib =
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), m->nt);
    size_t i;
    if (!vb || !ib)
        return NULL;
    for (i = 0; i < m->nv; i++) {
        vb[3 * i] = (float)(m->xyz[3 * i] - origin[0]);
        vb[3 * i + 1] = (float)(m->xyz[3 * i + 1] - origin[1]);
        vb[3 * i + 2] = (float)(m->xyz[3 * i + 2] - origin[2]);
    }
    memcpy(ib, m->tri, 3 * m->nt * sizeof *ib);
    rtcSetGeometryBuildQuality(g, q);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(sc, g, 0);
    rtcReleaseGeometry(g);
    rtcSetSceneBuildQuality(sc, q);
    if (robust)
        rtcSetSceneFlags(sc, RTC_SCENE_FLAG_ROBUST);
    rtcCommitScene(sc);
    return sc;
}

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void fcam_from(const camera *c, fcam *fc)
{
    int k;
    for (k = 0; k < 3; k++) {
        fc->o[k] = (float)c->pos[k];
        fc->D0[k] = (float)(c->f[k] - c->tx * c->r[k] + c->ty * c->u[k]);
        fc->Dx[k] = (float)(2.0 * c->tx / c->W * c->r[k]);
        fc->Dy[k] = (float)(-2.0 * c->ty / c->H * c->u[k]);
    }
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: embree_ref --mesh M.obj --pos x,y,z --look x,y,z [--up x,y,z (0,0,1)]\n"
            "                  [--vfov deg (45)] [--width W (1280)] [--height H (800)]\n"
            "                  [--depth OUT.f32] [--tris OUT.i32] [--origin bbox|x,y,z]\n"
            "                  [--quality low|medium|high (high)] [--robust | --no-robust]\n"
            "       embree_ref --bench [same camera/mesh options] [--spp 1|4|9|16 (1)] [--repeat N (3)]\n"
            "\n"
            "Reference ray caster on Intel Embree %d.%d.%d for `terrascene render --mesh`.\n"
            "Loads v/f lines of a plain OBJ (polygons fan-triangulated in face order, negative\n"
            "indices relative, vt/vn suffixes ignored), builds an RTC_GEOMETRY_TYPE_TRIANGLE scene\n"
            "(RTC_SCENE_FLAG_ROBUST unless --no-robust) relative to --origin (default: the mesh's\n"
            "bounding-box centre) and casts the pixel-centre ray (x+0.5, y+0.5) of every pixel\n"
            "with the camera convention of terrascene.h, computed in double:\n"
            "  f = normalize(look-pos), r = normalize(f x up), u = r x f,\n"
            "  sx = (2 fx/W - 1) tan(vfov/2) W/H, sy = (1 - 2 fy/H) tan(vfov/2),\n"
            "  dir = normalize(f + sx r + sy u).\n"
            "--depth: float32 t along the unit direction (+inf on a miss); --tris: int32 OBJ\n"
            "face-order triangle index (-1 miss); raw little-endian, W x H, row-major from the\n"
            "top row (the formats of `terrascene render --depth/--tris`).\n"
            "--bench: one Embree thread; times rtcIntersect1 and rtcIntersect4/8/16 (natively\n"
            "supported widths) over all sample rays (spp = n x n stratified, offsets (k+0.5)/n;\n"
            "float ray generation included, no shading), best of --repeat, and prints one JSON\n"
            "line on stdout with Mrays per CPU-second.  Summary on stderr unless --quiet.\n"
            "The bench uses Embree's default scene flags (not robust: faster) unless --robust.\n",
            RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH);
}

static int parse3(const char *s, double v[3])
{
    char *e;
    int k;
    for (k = 0; k < 3; k++) {
        v[k] = strtod(s, &e);
        if (e == s)
            return -1;
        s = e;
        if (k < 2) {
            if (*s != ',')
                return -1;
            s++;
        }
    }
    return *s ? -1 : 0;
}

static int write_raw(const char *path, const void *p, size_t bytes)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(p, 1, bytes, f) != bytes) {
        fprintf(stderr, "embree_ref: cannot write %s\n", path);
        if (f)
            fclose(f);
        return -1;
    }
    return fclose(f) ? -1 : 0;
}

int main(int argc, char **argv)
{
    const char *obj = NULL, *depth_path = NULL, *tris_path = NULL, *origin_arg = "bbox";
    double pos[3], look[3], up[3] = {0, 0, 1}, vfov = 45, origin[3];
    int have_pos = 0, have_look = 0, W = 1280, H = 800, bench = 0, spp = 1, repeat = 3, robust = -1, quiet = 0;
    enum RTCBuildQuality quality = RTC_BUILD_QUALITY_HIGH;
    mesh m;
    camera cam;
    RTCDevice dev;
    RTCScene sc;
    double c0, w0, build_ms;
    int i, k;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--bench")) {
            bench = 1;
        } else if (!strcmp(a, "--no-robust")) {
            robust = 0;
        } else if (!strcmp(a, "--robust")) {
            robust = 1;
        } else if (!strcmp(a, "--quiet")) {
            quiet = 1;
        } else if (!v) {
            fprintf(stderr, "embree_ref: %s needs a value (--help)\n", a);
            return 2;
        } else {
            i++;
            if (!strcmp(a, "--mesh"))
                obj = v;
            else if (!strcmp(a, "--pos"))
                have_pos = parse3(v, pos) == 0;
            else if (!strcmp(a, "--look"))
                have_look = parse3(v, look) == 0;
            else if (!strcmp(a, "--up")) {
                if (parse3(v, up)) {
                    fprintf(stderr, "embree_ref: bad --up\n");
                    return 2;
                }
            } else if (!strcmp(a, "--vfov"))
                vfov = atof(v);
            else if (!strcmp(a, "--width"))
                W = atoi(v);
            else if (!strcmp(a, "--height"))
                H = atoi(v);
            else if (!strcmp(a, "--spp"))
                spp = atoi(v);
            else if (!strcmp(a, "--repeat"))
                repeat = atoi(v) > 0 ? atoi(v) : 1;
            else if (!strcmp(a, "--depth"))
                depth_path = v;
            else if (!strcmp(a, "--tris"))
                tris_path = v;
            else if (!strcmp(a, "--origin"))
                origin_arg = v;
            else if (!strcmp(a, "--quality")) {
                if (!strcmp(v, "low"))
                    quality = RTC_BUILD_QUALITY_LOW;
                else if (!strcmp(v, "medium"))
                    quality = RTC_BUILD_QUALITY_MEDIUM;
                else if (!strcmp(v, "high"))
                    quality = RTC_BUILD_QUALITY_HIGH;
                else {
                    fprintf(stderr, "embree_ref: --quality low|medium|high\n");
                    return 2;
                }
            } else {
                fprintf(stderr, "embree_ref: unknown option %s (--help)\n", a);
                return 2;
            }
        }
    }
    if (!obj || !have_pos || !have_look || W <= 0 || H <= 0 ||
        (spp != 1 && spp != 4 && spp != 9 && spp != 16)) {
        fprintf(stderr, "embree_ref: need --mesh, --pos x,y,z, --look x,y,z, W, H > 0, spp 1|4|9|16 (--help)\n");
        return 2;
    }
    if (robust < 0)
        robust = !bench; /* accuracy for the buffers, Embree's default (fastest) for timing */
    if (load_obj(obj, &m))
        return 1;
    if (!strcmp(origin_arg, "bbox")) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        size_t v;
        for (v = 0; v < m.nv; v++)
            for (k = 0; k < 3; k++) {
                lo[k] = fmin(lo[k], m.xyz[3 * v + k]);
                hi[k] = fmax(hi[k], m.xyz[3 * v + k]);
            }
        for (k = 0; k < 3; k++)
            origin[k] = 0.5 * (lo[k] + hi[k]);
    } else if (parse3(origin_arg, origin)) {
        fprintf(stderr, "embree_ref: --origin bbox|x,y,z\n");
        return 2;
    }
    if (camera_setup(&cam, pos, look, up, vfov, W, H, origin)) {
        fprintf(stderr, "embree_ref: degenerate camera (look == pos, up parallel to the view, or vfov)\n");
        return 2;
    }
    dev = rtcNewDevice("threads=1");
    if (!dev) {
        fprintf(stderr, "embree_ref: rtcNewDevice failed (error %d)\n", (int)rtcGetDeviceError(NULL));
        return 1;
    }
    rtcSetDeviceErrorFunction(dev, on_error, NULL);
    c0 = cpu_now();
    w0 = wall_now();
    sc = build_scene(dev, &m, origin, quality, robust);
    build_ms = 1000 * (wall_now() - w0);
    (void)c0;
    if (!sc || rtcGetDeviceError(dev) != RTC_ERROR_NONE)
        return 1;

    if (!bench) {
        size_t np = (size_t)W * (size_t)H, p;
        float *depth = malloc(np * sizeof *depth);
        int32_t *tris = malloc(np * sizeof *tris);
        struct RTCIntersectContext ic;
        float o[3] = {(float)cam.pos[0], (float)cam.pos[1], (float)cam.pos[2]};
        int x, y;
        uint64_t hits = 0;
        if (!depth || !tris)
            return 1;
        rtcInitIntersectContext(&ic);
        for (y = 0; y < H; y++)
            for (x = 0; x < W; x++) {
                struct RTCRayHit rh;
                double d[3];
                camera_dir(&cam, x + 0.5, y + 0.5, d);
                {
                    const float df[3] = {(float)d[0], (float)d[1], (float)d[2]};
                    embree_ray1(&rh, o, df);
                }
                rtcIntersect1(sc, &ic, &rh);
                p = (size_t)y * (size_t)W + (size_t)x;
                if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
                    depth[p] = rh.ray.tfar;
                    tris[p] = (int32_t)rh.hit.primID;
                    hits++;
                } else {
                    depth[p] = INFINITY;
                    tris[p] = -1;
                }
            }
        if ((depth_path && write_raw(depth_path, depth, np * sizeof *depth)) ||
            (tris_path && write_raw(tris_path, tris, np * sizeof *tris)))
            return 1;
        if (!quiet)
            fprintf(stderr, "embree_ref: %zu triangles, %dx%d, %.2f%% hit, build %.1f ms\n", m.nt, W, H,
                    100.0 * (double)hits / (double)np, build_ms);
        free(depth);
        free(tris);
    } else {
        static const int widths[4] = {1, 4, 8, 16};
        static const enum RTCDeviceProperty native[4] = {
            RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED, RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED,
            RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED};
        int n = spp >= 16 ? 4 : spp >= 9 ? 3 : spp >= 4 ? 2 : 1, wi, r;
        fcam fc;
        fcam_from(&cam, &fc);
        printf("{\"embree\":\"%d.%d.%d\",\"triangles\":%zu,\"width\":%d,\"height\":%d,\"spp\":%d,\"threads\":1,"
               "\"build_ms\":%.1f,\"quality\":\"%s\",\"robust\":%d",
               RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH, m.nt, W, H, n * n, build_ms,
               quality == RTC_BUILD_QUALITY_HIGH ? "high" : quality == RTC_BUILD_QUALITY_MEDIUM ? "medium" : "low",
               robust);
        for (wi = 0; wi < 4; wi++) {
            double best_c = INFINITY, best_w = INFINITY;
            uint64_t rays = 0, hits = 0;
            if (wi > 0 && !rtcGetDeviceProperty(dev, native[wi])) {
                printf(",\"ray%d\":null", widths[wi]);
                continue;
            }
            for (r = 0; r < repeat; r++) {
                double cc = cpu_now(), ww = wall_now();
                hits = embree_cast_all(sc, &fc, W, H, n, widths[wi], &rays);
                cc = cpu_now() - cc;
                ww = wall_now() - ww;
                if (cc < best_c) {
                    best_c = cc;
                    best_w = ww;
                }
            }
            printf(",\"%s\":{\"rays\":%llu,\"hit\":%.4f,\"cpu_s\":%.4f,\"wall_s\":%.4f,\"mrays_per_cpu_s\":%.3f}",
                   wi == 0 ? "ray1" : widths[wi] == 4 ? "ray4" : widths[wi] == 8 ? "ray8" : "ray16",
                   (unsigned long long)rays, (double)hits / (double)rays, best_c, best_w,
                   (double)rays / best_c / 1e6);
            if (!quiet)
                fprintf(stderr, "embree_ref: rtcIntersect%d: %.2f Mrays per CPU-second (%.3f s CPU)\n",
                        widths[wi], (double)rays / best_c / 1e6, best_c);
        }
        printf("}\n");
    }
    rtcReleaseScene(sc);
    rtcReleaseDevice(dev);
    free(m.xyz);
    free(m.tri);
    return 0;
}
