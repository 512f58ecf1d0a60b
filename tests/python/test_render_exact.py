"""The renderer's nearest triangle per pixel against an exact-arithmetic
referee (issue 19 item 3).

For every pixel of a 1-spp render the referee takes the pixel-centre ray in
double precision (the camera frame documented with trs_camera in
terrascene.h: f = look - pos, r = f x up, u = r x f, the image plane at
tan(vfov / 2)), and the mesh's vertices as the renderer holds them (float:
the fixture's coordinates are floats relative to the scene origin, so they
are exact), and decides in rational arithmetic (fractions.Fraction) which
triangle the ray meets first.  A pixel fails when the renderer names
another triangle (or none) while the exact nearest one is entered with a
barycentric margin above 1e-7, or names a triangle the exact ray misses by
more than 1e-7.  Doubles only pick the candidates (generously); every
decision that could go either way is made exactly.

The fixture is real-land-like: a jittered 2.5 m grid at UTM-scale
coordinates, a 1.7 degree slope with sharp ridges (grazing silhouettes),
and cameras far away with narrow fields of view (a telephoto horizon view,
an oblique view, a high top-down view): the ray origin and direction are
then far from representable in float, which is where the float ray setup
lost up to 1e-3 of a triangle.
"""
from fractions import Fraction
import math

import numpy as np
import pytest

import terrascene as ts
from terrascene import _lib

MARGIN = 1e-7
W, H = 160, 120


def fixture_mesh(seed=19):
    rng = np.random.default_rng(seed)
    n, step = 41, 2.5
    x0, y0, z0 = 400000.0, 3600000.0, 250.0
    gx, gy = np.meshgrid(np.arange(n) * step, np.arange(n) * step)
    jx = np.round(rng.uniform(-0.5, 0.5, gx.shape) * 64) / 64
    jy = np.round(rng.uniform(-0.5, 0.5, gy.shape) * 64) / 64
    jx[:, [0, -1]] = 0
    jy[[0, -1], :] = 0
    x = gx + jx
    y = gy + jy
    z = 0.03 * x
    for yr, hgt in ((30.0, 3.0), (55.0, 4.5), (80.0, 2.5)):
        z += hgt * np.maximum(0.0, 1.0 - np.abs(y - yr) / 4.0)
    z += rng.uniform(0, 0.2, z.shape)
    z = np.round(z * 256) / 256
    xyz = np.stack([x.ravel() + x0, y.ravel() + y0, z.ravel() + z0], axis=1)
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            if (i + j) % 2:
                tris += [(a, b, d), (a, d, c)]
            else:
                tris += [(a, b, c), (b, d, c)]
    return xyz, np.array(tris, np.int32)


def local_vertices(xyz):
    """The vertices relative to the scene origin of trs_scene_create_from_mesh
    (the centre of the xy extent); exact in float by construction."""
    origin = np.array([0.5 * (xyz[:, 0].min() + xyz[:, 0].max()),
                       0.5 * (xyz[:, 1].min() + xyz[:, 1].max()), 0.0])
    v = xyz - origin
    assert np.array_equal(v.astype(np.float32).astype(np.float64), v)
    return v, origin


def pixel_rays(cam, origin):
    """The double-precision pixel-centre rays (origin, unnormalised
    directions), from the frame documented with trs_camera."""
    pos = np.array(cam.pos[:]) - origin
    look = np.array(cam.look[:]) - origin
    f = look - pos
    f /= math.sqrt(f @ f)
    up = np.array(cam.up[:], float)
    up /= math.sqrt(up @ up)
    r = np.cross(f, up)
    r /= math.sqrt(r @ r)
    u = np.cross(r, f)
    ty = math.tan(0.5 * cam.vfov * math.pi / 180)
    tx = ty * W / H
    fx, fy = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    sx = (2 * fx / W - 1) * tx
    sy = (1 - 2 * fy / H) * ty
    d = f + sx[..., None] * r + sy[..., None] * u
    return pos, d.reshape(-1, 3)


def candidates(o, d, v, tris, chunk=256):
    """Per ray, the triangles a double-precision test says are hit or
    within 1e-5 (barycentric) of being hit, t > 0."""
    a, b, c = v[tris[:, 0]] - o, v[tris[:, 1]] - o, v[tris[:, 2]] - o
    bc, ca, ab = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    nrm = bc + ca + ab
    out = []
    for s in range(0, d.shape[0], chunk):
        dd = d[s:s + chunk]
        la, lb, lc = dd @ bc.T, dd @ ca.T, dd @ ab.T
        den = la + lb + lc
        with np.errstate(divide="ignore", invalid="ignore"):
            m = np.minimum(np.minimum(la / den, lb / den), lc / den)
            t = (a * nrm).sum(axis=1)[None, :] / den
        ok = (m > -1e-5) & (t > 0) & np.isfinite(m)
        for i, row in enumerate(ok):
            idx = np.nonzero(row)[0]
            out.append((idx, m[i, idx], t[i, idx]))
    return out


def clear_in_double(mine, cm, ct):
    """True when doubles alone settle the pixel with room to spare: no
    candidate within 1e-6 of an edge, and the nearest hit (ours) at least
    1e-9 (relative) nearer than the next."""
    if np.any(np.abs(cm) <= 1e-6):
        return False
    hit = cm > 0
    if not hit.any():
        return mine < 0
    th = np.sort(ct[hit])
    return len(th) == 1 or th[1] - th[0] > 1e-9 * th[1]


def exact_hit(o, d, v, tri):
    """(t, margin) of the exact ray o + t d against triangle tri: margin is
    the smallest barycentric coordinate of the ray's point in the
    triangle's plane (< 0: outside); t None when the ray is parallel."""
    O = [Fraction(x) for x in o]
    D = [Fraction(x) for x in d]
    P = [[Fraction(float(v[i][k])) - O[k] for k in range(3)] for i in tri]

    def cross(p, q):
        return (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])

    def dot(p, q):
        return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]
    lam = (dot(D, cross(P[1], P[2])), dot(D, cross(P[2], P[0])), dot(D, cross(P[0], P[1])))
    s = lam[0] + lam[1] + lam[2]
    if s == 0:
        return None, -1.0
    nrm = [cross(P[1], P[2])[k] + cross(P[2], P[0])[k] + cross(P[0], P[1])[k] for k in range(3)]
    t = dot(P[0], nrm) / s
    return t, float(min(x / s for x in lam))


def check_pixels(ours, o, d, v, tris):
    """The failing pixels: (pixel, ours, exact nearest, its margin)."""
    cand = candidates(o, d, v, tris)
    fails = []
    for p, (cs, cm, ct) in enumerate(cand):
        mine = int(ours[p])
        if clear_in_double(mine, cm, ct):
            if mine < 0 or mine == int(cs[cm > 0][np.argmin(ct[cm > 0])]):
                continue
        hits = []
        for tri in cs:
            t, m = exact_hit(o, d[p], v, tris[tri])
            if t is not None and t > 0 and m >= 0:
                hits.append((t, m, int(tri)))
        if not hits:
            if mine >= 0:
                t, m = exact_hit(o, d[p], v, tris[mine])
                if not (t is not None and t > 0 and m >= -MARGIN):
                    fails.append((p, mine, -1, m))
            continue
        tbest = min(h[0] for h in hits)
        nearest = [h for h in hits if h[0] == tbest]
        if any(h[2] == mine for h in nearest):
            continue
        m = max(h[1] for h in nearest)
        if m > MARGIN:
            fails.append((p, mine, nearest[0][2], m))
    return fails


def cameras(origin, v):
    c = origin + np.array([0.0, 0.0, 0.0])
    zc = 254.0
    cams = []
    # telephoto horizon view across the ridges, 30 km away
    cams.append(((c[0] + 500.0, c[1] - 30000.0, zc + 150.0), (c[0], c[1], zc), 0.03))
    # oblique view from 2.4 km
    cams.append(((c[0] - 1500.0, c[1] - 1700.0, zc + 900.0), (c[0], c[1], zc), 1.6))
    # oblique telephoto from 20 km, low over the ridges
    cams.append(((c[0] - 12000.0, c[1] - 16000.0, zc + 700.0), (c[0], c[1], zc), 0.12))
    # high top-down view (slightly off vertical)
    cams.append(((c[0] + 35.0, c[1] - 60.0, zc + 8000.0), (c[0], c[1], zc), 0.8))
    out = []
    for pos, look, vfov in cams:
        cam = _lib.trs_camera()
        cam.pos[:] = pos
        cam.look[:] = look
        cam.up[:] = (0.0, 0.0, 1.0)
        cam.vfov = vfov
        cam.ortho = 0
        out.append(cam)
    return out


@pytest.fixture(scope="module")
def scene():
    xyz, tris = fixture_mesh()
    s = ts.Scene.from_mesh(xyz, tris)
    yield s, xyz, tris
    s.close()


@pytest.mark.parametrize("which", [0, 1, 2, 3], ids=["horizon", "oblique", "far-oblique", "topdown"])
def test_nearest_triangle_is_exact_at_every_pixel(scene, which):
    s, xyz, tris = scene
    v, origin = local_vertices(xyz)
    cam = cameras(origin, v)[which]
    r = s.render(cam, width=W, height=H, spp=1, buffers=("tri",))
    o, d = pixel_rays(cam, origin)
    ours = r.tri.ravel()
    hit = np.count_nonzero(ours >= 0)
    assert hit > W * H // 8, "the camera must see the mesh (%d pixels hit)" % hit
    fails = check_pixels(ours, o, d, v, tris)
    assert not fails, "%d pixels differ from the exact nearest triangle, e.g. %s" % (
        len(fails), sorted(fails, key=lambda f: -f[3])[:5])
