# terrascene's flattening against CGAL's ARAP parameterizer (issue 13, item
# 3): on three generated steep terrains (single-parcel meshes at UTM-scale
# coordinates) and on a multi-parcel scene parcel by parcel, terrascene's
# default flattening (trs_mesh_flatten / trs_scene_flatten through the
# Python bindings) has an L2 stretch no worse than CGAL's
# Surface_mesh_parameterization::ARAP_parameterizer_3 (build/tools/
# cgal_arap_ref, tests/tools/cgal_arap_ref.cpp, CGAL's defaults) + 1e-4,
# and no flipped triangle.
#
# Both maps are measured here with an independent implementation of Sander,
# Snyder, Gortler and Hoppe 2001 ("Texture mapping progressive meshes"):
# per triangle the Jacobian of the map from texture (s, t) to the surface,
# S_s = (q1 (t2 - t3) + q2 (t3 - t1) + q3 (t1 - t2)) / (2 A),
# S_t = (q1 (s3 - s2) + q2 (s1 - s3) + q3 (s2 - s1)) / (2 A),
# a = S_s.S_s, c = S_t.S_t, b = S_s.S_t, L2(T) = sqrt((a + c) / 2),
# Linf(T) = sqrt((a + c + sqrt((a - c)^2 + 4 b^2)) / 2); the mesh L2 is
# sqrt(sum L2(T)^2 A3(T) / sum A3(T)) with A3 the surface areas, after the
# texture is scaled so that its area equals the surface's (the measure is
# scale-dependent; terrascene's own metrics.c is not used).  Figures and
# times are printed (pytest -s shows them).
#
#   /usr/bin/python3 -m pytest -q -s tests/cli/test_cgal_arap_cli.py
#
# Skipped only when CGAL's or Eigen's headers are missing (apt-get install
# libcgal-dev libeigen3-dev).  GPL-2.0-or-later.
import json
import math
import os
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REF = os.path.join(ROOT, 'build', 'tools', 'cgal_arap_ref')
CGAL_H = '/usr/include/CGAL/Surface_mesh_parameterization/ARAP_parameterizer_3.h'
EIGEN_H = '/usr/include/eigen3/Eigen/Sparse'

pytestmark = pytest.mark.skipif(
    not (os.path.exists(CGAL_H) and os.path.exists(EIGEN_H)),
    reason='CGAL or Eigen is not installed (apt-get install libcgal-dev libeigen3-dev)')

L2_SLACK = 1e-4   # terrascene L2 <= CGAL L2 + this (unitless)

sys.path.insert(0, os.path.join(ROOT, 'bindings', 'python'))
if not os.environ.get('TERRASCENE_LIBRARY'):
    os.environ['TERRASCENE_LIBRARY'] = os.path.join(ROOT, 'build', 'libterrascene.so')


@pytest.fixture(scope='module', autouse=True)
def cgal_ref_built():
    # `make test-cli` builds it first; this keeps a direct pytest run working
    r = subprocess.run(['make', '--no-print-directory', '-s', '-C', ROOT, 'build/tools/cgal_arap_ref'],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and os.path.exists(REF), 'cannot build cgal_arap_ref:\n' + r.stdout + r.stderr


# ---- the independent stretch measure ----------------------------------------

def stretch(xyz, tris, uv):
    """(L2, Linf, flipped) of a per-vertex uv map (Sander et al. 2001)."""
    xyz = np.asarray(xyz, float)
    uv = np.asarray(uv, float)
    q1, q2, q3 = (xyz[tris[:, k]] for k in range(3))
    s1, s2, s3 = (uv[tris[:, k], 0] for k in range(3))
    t1, t2, t3 = (uv[tris[:, k], 1] for k in range(3))
    a_uv = 0.5 * ((s2 - s1) * (t3 - t1) - (s3 - s1) * (t2 - t1))  # signed
    a3 = 0.5 * np.linalg.norm(np.cross(q2 - q1, q3 - q1), axis=1)
    # texture area = surface area (the orientation of the whole map is free)
    k = math.sqrt(a3.sum() / abs(a_uv.sum()))
    a_uv = a_uv * k * k
    s1, s2, s3, t1, t2, t3 = (x * k for x in (s1, s2, s3, t1, t2, t3))
    sign = 1.0 if a_uv.sum() > 0 else -1.0
    flipped = int(np.count_nonzero(a_uv * sign <= 0))
    with np.errstate(divide='ignore', invalid='ignore'):
        ss = (q1 * (t2 - t3)[:, None] + q2 * (t3 - t1)[:, None] + q3 * (t1 - t2)[:, None]) / (2 * a_uv)[:, None]
        st = (q1 * (s3 - s2)[:, None] + q2 * (s1 - s3)[:, None] + q3 * (s2 - s1)[:, None]) / (2 * a_uv)[:, None]
    a = (ss * ss).sum(1)
    b = (ss * st).sum(1)
    c = (st * st).sum(1)
    ok = a3 > 0
    l2 = math.sqrt(float(((a + c) / 2 * a3)[ok].sum() / a3[ok].sum()))
    linf = float(np.sqrt((a + c + np.sqrt((a - c) ** 2 + 4 * b * b)) / 2)[ok].max())
    return l2, linf, flipped


def test_stretch_measure_on_known_maps():
    """The measure itself: an isometric unfolding has L2 = Linf = 1; a map
    stretched by 2 along u has Linf = 2 and L2 = sqrt((4 + 1) / 2) / sqrt(2)
    after the area normalisation (singular values 2, 1 -> scaled by
    1/sqrt(2): sqrt((2 + 1/2) / 2))."""
    g = np.arange(6, dtype=float)
    x, y = np.meshgrid(g, g)
    xyz0 = np.stack([x.ravel(), y.ravel(), np.zeros(36)], 1)
    tris = np.array([[j * 6 + i, j * 6 + i + 1, j * 6 + i + 7] for j in range(5) for i in range(5)] +
                    [[j * 6 + i, j * 6 + i + 7, j * 6 + i + 6] for j in range(5) for i in range(5)])
    # a plane tilted by 40 degrees, unfolded exactly
    ang = math.radians(40)
    xyz = np.stack([xyz0[:, 0] * math.cos(ang), xyz0[:, 1], xyz0[:, 0] * math.sin(ang)], 1)
    l2, linf, fl = stretch(xyz, tris, xyz0[:, :2])
    assert abs(l2 - 1) < 1e-12 and abs(linf - 1) < 1e-12 and fl == 0
    # texture squeezed by 2 along u: surface/texture singular values 2, 1
    l2, linf, fl = stretch(xyz0, tris, xyz0[:, :2] * [0.5, 1.0])
    assert abs(l2 - math.sqrt((2.0 + 0.5) / 2)) < 1e-12
    assert abs(linf - math.sqrt(2.0)) < 1e-12 and fl == 0
    # one vertex pushed across its neighbours: flipped triangles counted
    uv = xyz0[:, :2].copy()
    uv[14] = [3.5, 3.5]
    assert stretch(xyz0, tris, uv)[2] > 0


# ---- steep terrains ---------------------------------------------------------

X0, Y0 = 441234.0, 3612345.0   # UTM-scale coordinates (metres)


def grid(n, size, zf, seed):
    """(n+1)^2 jittered vertices over size metres at UTM coordinates,
    2 n^2 triangles (CCW from above, alternating diagonals), z = zf(x, y)
    with x, y relative to the corner."""
    rng = np.random.default_rng(seed)
    i = np.arange(n + 1, dtype=float)
    gx, gy = np.meshgrid(i, i)
    jit = 0.3 * size / n
    x = gx * size / n + rng.uniform(-jit, jit, gx.shape) * ((gx > 0) & (gx < n))
    y = gy * size / n + rng.uniform(-jit, jit, gy.shape) * ((gy > 0) & (gy < n))
    z = zf(x, y)
    xyz = np.stack([X0 + x.ravel(), Y0 + y.ravel(), z.ravel()], 1)
    tris = []
    for j in range(n):
        for k in range(n):
            a = j * (n + 1) + k
            b, c, d = a + 1, a + n + 2, a + n + 1
            tris += [[a, b, c], [a, c, d]] if (j + k) % 2 else [[a, b, d], [b, c, d]]
    return xyz, np.array(tris, np.int32)


def ridges(x, y, L=600.0):
    # meandering ridges and valleys, slopes to ~60 degrees, on a tilted plain
    return L * (0.15 * np.sin(2 * np.pi * (x + 0.03 * L * np.sin(2 * np.pi * y / L)) / (0.3 * L)) + 0.1 * y / L)


def hill(x, y, L=600.0):
    # a steep round hill (a tell) with a terrace ring, on a gentle slope
    r2 = ((x - 0.5 * L) ** 2 + (y - 0.45 * L) ** 2) / (0.22 * L) ** 2
    return 0.45 * L * np.exp(-r2) + 0.04 * L * np.tanh(6 * (np.sqrt(r2) - 1.4)) + 0.03 * x


def folds(x, y, L=600.0):
    # a folded valley side: sharp creases across a steep slope
    return 0.35 * y + 0.12 * L * np.abs(np.sin(2 * np.pi * (x + 0.2 * y) / (0.35 * L))) ** 1.5


TERRAINS = [('ridges', ridges, 40, 1), ('hill', hill, 49, 2), ('folds', folds, 36, 3)]


def write_obj(path, xyz, tris):
    with open(path, 'w') as f:
        for v in xyz:
            f.write('v %.17g %.17g %.17g\n' % tuple(v))
        for t in tris:
            f.write('f %d %d %d\n' % (t[0] + 1, t[1] + 1, t[2] + 1))


def read_vt(path, nv):
    uv = [list(map(float, ln.split()[1:3])) for ln in open(path) if ln.startswith('vt ')]
    assert len(uv) == nv, '%s: %d vt lines for %d vertices' % (path, len(uv), nv)
    return np.array(uv)


def cgal_arap(tmp_path, name, xyz, tris):
    src, dst = str(tmp_path / (name + '.obj')), str(tmp_path / (name + '_cgal.obj'))
    write_obj(src, xyz, tris)
    r = subprocess.run([REF, src, dst], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    return read_vt(dst, len(xyz)), info['seconds']


@pytest.mark.parametrize('name,zf,n,seed', TERRAINS, ids=[t[0] for t in TERRAINS])
def test_flatten_no_worse_than_cgal_arap(tmp_path, name, zf, n, seed):
    import terrascene as ts
    xyz, tris = grid(n, 600.0, zf, seed)
    t0 = time.perf_counter()
    uv = ts.mesh_flatten(xyz, tris)
    ours_s = time.perf_counter() - t0
    ref_uv, ref_s = cgal_arap(tmp_path, name, xyz, tris)
    ours = stretch(xyz, tris, uv)
    ref = stretch(xyz, tris, ref_uv)
    proj = stretch(xyz, tris, xyz[:, :2])
    print('\n  %s: %d vertices, %d triangles: L2 terrascene %.6f, CGAL ARAP %.6f, projection %.6f; '
          'Linf %.3f / %.3f / %.3f; flipped %d / %d; %.3f s vs CGAL %.3f s (ratio %.2f)'
          % (name, len(xyz), len(tris), ours[0], ref[0], proj[0], ours[1], ref[1], proj[1], ours[2], ref[2],
             ours_s, ref_s, ours_s / ref_s if ref_s > 0 else float('nan')))
    assert proj[0] > 1.05, 'terrain %s is not steep enough to tell maps apart' % name
    assert ours[2] == 0
    assert ours[0] <= ref[0] + L2_SLACK


# ---- a multi-parcel scene, parcel by parcel ---------------------------------

def rect_wkb(x0, y0, x1, y1):
    """WKB Polygon (little-endian, type 3) of an axis-aligned rectangle."""
    ring = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    return struct.pack('<BII', 1, 3, 1) + struct.pack('<I', 5) + b''.join(struct.pack('<dd', *q) for q in ring)


# Before the converged refinement (issue 13 items 1-2) parcel 4 (264
# vertices, cut by the constrained boundaries) ended at L2 1.00675 (Linf
# 2.51) with --refine 8, 50 and 500 alike, CGAL ARAP at 1.00040.
def test_scene_parcels_no_worse_than_cgal_arap(tmp_path):
    """A steep scene of 6 parcels (rectangles over the ridge terrain's
    points, the TIN built by terrascene with the parcel boundaries as
    edges): each parcel's flattening against CGAL ARAP on that parcel's
    own triangles."""
    import terrascene as ts
    rng = np.random.default_rng(7)
    L = 600.0
    pts = np.column_stack([rng.uniform(-20, L + 20, 2500), rng.uniform(-20, L + 20, 2500)])
    z = ridges(pts[:, 0], pts[:, 1])
    pxyz = np.column_stack([X0 + pts[:, 0], Y0 + pts[:, 1], z])
    rects = [(30, 30, 280, 200), (300, 30, 570, 230), (30, 220, 200, 560), (220, 250, 400, 420),
             (420, 250, 575, 560), (220, 440, 400, 575)]
    wkbs = [rect_wkb(X0 + a, Y0 + b, X0 + c, Y0 + d) for a, b, c, d in rects]
    with ts.Scene() as sc:
        sc.add_parcels(wkbs, np.arange(1, len(wkbs) + 1), ['corn'], np.ones((len(wkbs), 1)),
                       crs='EPSG:32638')
        sc.add_points(pxyz, crs='EPSG:32638')
        sc.build_tin()
        sc.flatten()
        tin = sc.tin(copy=True)
        uvv = sc.uv('flatten', copy=True)
        xyz_all, tri_all, tp, uvt = tin.xyz, tin.tris, tin.tri_parcel, uvv.uv
        worse = []
        for p in range(len(wkbs)):
            sel = np.nonzero(tp == p)[0]
            assert np.all(uvv.tri_component[sel] == 0), 'parcel %d is in several parts' % (p + 1)
            used, inv = np.unique(tri_all[sel].ravel(), return_inverse=True)
            xyz = xyz_all[used]
            tris = inv.reshape(-1, 3).astype(np.int32)
            # terrascene's uv per corner -> per vertex (one part per parcel here)
            uv = np.zeros((len(used), 2))
            uv[tris.ravel()] = uvt[sel].reshape(-1, 2)
            ref_uv, ref_s = cgal_arap(tmp_path, 'parcel%d' % p, xyz, tris)
            ours, ref = stretch(xyz, tris, uv), stretch(xyz, tris, ref_uv)
            print('\n  parcel %d: %d vertices: L2 terrascene %.6f, CGAL ARAP %.6f; flipped %d / %d (CGAL %.3f s)'
                  % (p + 1, len(xyz), ours[0], ref[0], ours[2], ref[2], ref_s))
            if ours[2] != 0 or ours[0] > ref[0] + L2_SLACK:
                worse.append((p + 1, ours, ref))
        assert not worse, worse
