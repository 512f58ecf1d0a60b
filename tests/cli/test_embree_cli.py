# CLI check of `terrascene render --mesh` against Intel Embree (the check of
# issue 5): depth and triangle buffers compared pixel by pixel with
# build/tools/embree_ref (tests/tools/embree_ref.c: its own OBJ reader, an
# Embree 3 scene, the pixel-centre ray of the terrascene.h camera convention
# computed in double) on the same OBJ and camera.
#
# Criteria (per camera): at least 99.9% of the pixels agree, where a pixel
# agrees when both miss, or both hit the same triangle, or both hit
# triangles that share an edge or a vertex at the same distance (relative
# 1e-4); and where both hit, t agrees within 1e-4 relative (a pixel whose t
# differs more counts as a disagreement).  The figures are printed
# (pytest -s shows them); a failure lists the disagreeing pixels.
#
#   /usr/bin/python3 -m pytest -q -s tests/cli/test_embree_cli.py
#
# Skipped only when Embree's header /usr/include/embree3/rtcore.h is missing.
# GPL-2.0-or-later.
import math
import os
import subprocess

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRS = os.path.join(ROOT, 'build', 'terrascene')
REF = os.path.join(ROOT, 'build', 'tools', 'embree_ref')
EMBREE_H = '/usr/include/embree3/rtcore.h'

pytestmark = pytest.mark.skipif(
    not os.path.exists(EMBREE_H),
    reason='Intel Embree is not installed (%s missing; apt-get install libembree-dev)' % EMBREE_H)

MIN_AGREE = 0.999      # share of pixels that must agree
T_REL = 1e-4           # relative tolerance on t (unitless)


@pytest.fixture(scope='module', autouse=True)
def embree_ref_built():
    # `make test-cli` builds it first; this keeps a direct pytest run working
    r = subprocess.run(['make', '--no-print-directory', '-s', '-C', ROOT, 'build/tools/embree_ref'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and os.path.exists(REF), 'cannot build embree_ref:\n' + r.stdout + r.stderr


# ---- meshes ---------------------------------------------------------------

def write_obj(path, verts, faces, style='plain'):
    """faces: lists of 0-based vertex indices (polygons allowed).
    style 'mixed' writes some faces with negative (relative) indices and
    some with vt / vn suffixes, to exercise the readers on both sides."""
    with open(path, 'w') as f:
        f.write('# test mesh\n')
        if style == 'mixed':
            f.write('vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n')
        for v in verts:
            f.write('v %.17g %.17g %.17g\n' % tuple(v))
        nv = len(verts)
        for k, fc in enumerate(faces):
            if style == 'mixed' and k % 3 == 1:
                f.write('f ' + ' '.join(str(i - nv) for i in fc) + '\n')
            elif style == 'mixed' and k % 3 == 2:
                f.write('f ' + ' '.join('%d/%d/1' % (i + 1, 1 + j % 3) for j, i in enumerate(fc)) + '\n')
            elif style == 'mixed' and k % 5 == 0:
                f.write('f ' + ' '.join('%d//1' % (i + 1) for i in fc) + '\n')
            else:
                f.write('f ' + ' '.join(str(i + 1) for i in fc) + '\n')
    return path


def terrain_mesh(x0, y0, n=200, size=3000.0):
    """Rolling terrain, n x n cells over size metres, quads (fan-split a,b,d /
    a,d,c by both loaders); 2 n^2 triangles."""
    i = np.arange(n + 1) / n
    fx, fy = np.meshgrid(i, i)
    z = (30 + 60 * np.sin(5.1 * fx + 1) * np.cos(4.3 * fy) + 15 * np.sin(23 * fx * fy)
         + 4 * np.sin(61 * fx + 3 * np.sin(47 * fy)))
    verts = np.stack([x0 + size * fx, y0 + size * fy, z], axis=-1).reshape(-1, 3)
    faces = []
    for j in range(n):
        for k in range(n):
            a = j * (n + 1) + k
            faces.append((a, a + 1, a + n + 2, a + n + 1))
    return verts, faces


def fan_mesh(x0, y0, sectors=240, rings=3, radius=40.0):
    """Fans of thin triangles (1.5 degrees) around shared vertices: a centre
    fan (a shallow cone) and rings of thin quads around it, plus four small
    flat fans around the corners of a square, all sharing vertices."""
    verts = [(x0, y0, 12.0)]
    faces = []
    for r in range(1, rings + 1):
        for s in range(sectors):
            a = 2 * math.pi * s / sectors
            rr = radius * r / rings
            verts.append((x0 + rr * math.cos(a), y0 + rr * math.sin(a), 12.0 - 4.0 * r))
    def ring(r, s):
        return 1 + (r - 1) * sectors + s % sectors
    for s in range(sectors):
        faces.append((0, ring(1, s), ring(1, s + 1)))
    for r in range(1, rings):
        for s in range(sectors):
            faces.append((ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)))
    for cx, cy in ((-60, -60), (60, -60), (60, 60), (-60, 60)):
        c = len(verts)
        verts.append((x0 + cx, y0 + cy, 0.0))
        m = 96
        for s in range(m):
            a = 2 * math.pi * s / m
            verts.append((x0 + cx + 18 * math.cos(a), y0 + cy + 18 * math.sin(a), 0.0))
        for s in range(m):
            faces.append((c, c + 1 + s, c + 1 + (s + 1) % m))
    return np.array(verts), faces


def ridge_mesh(x0, y0, n=120, length=600.0):
    """A steep, narrow ridge: a 150 m high sawtooth crest 30 m wide along x
    with a wavy crest line, on a flat apron; thin steep triangles."""
    ys = np.array([-200, -40, -15, -3, 0, 3, 15, 40, 200], float)
    prof = np.array([0, 5, 60, 140, 150, 140, 60, 5, 0], float)
    verts = []
    for i in range(n + 1):
        x = length * i / n
        wob = 8 * math.sin(x / 37.0)
        for y, h in zip(ys, prof):
            verts.append((x0 + x, y0 + y + wob, h * (0.8 + 0.2 * math.cos(x / 23.0))))
    m = len(ys)
    faces = []
    for i in range(n):
        for k in range(m - 1):
            a = i * m + k
            faces.append((a, a + m, a + m + 1))
            faces.append((a, a + m + 1, a + 1))
    return np.array(verts), faces


def fine_patch_mesh(x0, y0, n=120, cell=0.2):
    """A 24 m patch of 0.2 m cells with bumps of a few cm, at coordinates
    that are not float-representable: at UTM y ~ 3.6e6 a float's spacing is
    0.25 m, more than a cell, so only a renderer that works relative to a
    local origin resolves it."""
    verts = []
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = i * cell, j * cell
            verts.append((x0 + x, y0 + y, 0.3 * math.sin(x / 1.7) * math.cos(y / 2.3) + 0.05 * math.sin(3.1 * x * y)))
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces.append((a, a + 1, a + n + 2))
            faces.append((a, a + n + 2, a + n + 1))
    return np.array(verts), faces


def messy_mesh(x0, y0, n=60, size=600.0):
    """Terrain as an OBJ from the wild: unwelded quads (every other cell has
    its own copies of its corners), zero-area triangles (a corner repeated,
    three collinear corners) and a face listed twice."""
    i = np.arange(n + 1) / n
    fx, fy = np.meshgrid(i, i)
    z = 20 * np.sin(7 * fx) * np.cos(5 * fy) + 5 * np.sin(31 * fx * fy)
    verts = [tuple(v) for v in np.stack([x0 + size * fx, y0 + size * fy, z], axis=-1).reshape(-1, 3)]
    faces = []
    for j in range(n):
        for k in range(n):
            a = j * (n + 1) + k
            q = [a, a + 1, a + n + 2, a + n + 1]
            if (j + k) % 2:
                base = len(verts)
                verts.extend(verts[c] for c in q)
                q = [base, base + 1, base + 2, base + 3]
            faces.append(tuple(q))
            if k % 7 == 0:
                faces.append((q[0], q[1], q[1]))           # repeated corner
            if k % 11 == 0:
                m = len(verts)
                p0, p1 = np.array(verts[q[0]]), np.array(verts[q[1]])
                verts.append(tuple(0.5 * (p0 + p1)))
                faces.append((q[0], m, q[1]))              # collinear corners
            if j == k:
                faces.append(tuple(q))                     # duplicate face
    return np.array(verts), faces


# ---- the comparison -------------------------------------------------------

def cam_args(cam):
    a = ['--pos', '%.17g,%.17g,%.17g' % tuple(cam['pos']), '--look', '%.17g,%.17g,%.17g' % tuple(cam['look']),
         '--vfov', '%.17g' % cam.get('vfov', 45.0)]
    if 'up' in cam:
        a += ['--up', '%.17g,%.17g,%.17g' % tuple(cam['up'])]
    return a


def render_both(tmp_path, obj, cam, W, H, spp=1):
    d1, t1 = tmp_path / 'ours.f32', tmp_path / 'ours.i32'
    d2, t2 = tmp_path / 'ref.f32', tmp_path / 'ref.i32'
    r = subprocess.run([TRS, 'render', '--mesh', str(obj), *cam_args(cam), '--width', str(W), '--height', str(H),
                        '--spp', str(spp), '--depth', str(d1), '--tris', str(t1), '-o', str(tmp_path / 'x.png'),
                        '-q'], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([REF, '--mesh', str(obj), *cam_args(cam), '--width', str(W), '--height', str(H),
                        '--depth', str(d2), '--tris', str(t2), '--quiet'], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    n = W * H
    out = [np.fromfile(p, dt) for p, dt in ((d1, '<f4'), (t1, '<i4'), (d2, '<f4'), (t2, '<i4'))]
    for a in out:
        assert a.size == n, 'buffer size %d, expected %d' % (a.size, n)
    return out


def share_vertex(tris, a, b):
    """Per pixel: triangles a and b (index arrays, both >= 0) share a vertex
    (hence an edge or a vertex)."""
    ta, tb = tris[a], tris[b]
    return (ta[:, :, None] == tb[:, None, :]).any(axis=(1, 2))


def compare(label, tris, W, H, ours_d, ours_t, ref_d, ref_t):
    oh, rh = ours_t >= 0, ref_t >= 0
    # the buffers themselves must follow the format: +inf exactly on a miss
    assert np.all(np.isinf(ours_d[~oh]) & (ours_d[~oh] > 0)), 'ours: depth not +inf on a miss'
    assert np.all(np.isfinite(ours_d[oh])), 'ours: non-finite depth on a hit'
    assert ours_t.max() < len(tris), 'ours: triangle index out of range'
    both = oh & rh
    rel = np.zeros(W * H)
    rel[both] = np.abs(ours_d[both].astype(np.float64) - ref_d[both]) / np.maximum(ref_d[both], 1e-30)
    depth_ok = rel <= T_REL
    same = both & (ours_t == ref_t)
    diff = np.flatnonzero(both & (ours_t != ref_t))
    adj = np.zeros(W * H, bool)
    if diff.size:
        adj[diff] = share_vertex(tris, ours_t[diff], ref_t[diff])
    agree = (~oh & ~rh) | ((same | adj) & depth_ok)
    frac = agree.mean()
    cats = {
        'ours miss, Embree hit': int((~oh & rh).sum()),
        'ours hit, Embree miss': int((oh & ~rh).sum()),
        'different, non-adjacent triangle': int((both & (ours_t != ref_t) & ~adj).sum()),
        'adjacent triangle, t differs > 1e-4': int((adj & ~depth_ok).sum()),
        'same triangle, t differs > 1e-4': int((same & ~depth_ok).sum()),
    }
    print('\n[embree] %-34s %dx%d hit %5.1f%%  agree %.5f%%  (same tri %d, adjacent %d, both miss %d)  '
          'max rel dt %.2e' % (label, W, H, 100 * rh.mean(), 100 * frac, same.sum(), adj.sum(),
                               (~oh & ~rh).sum(), rel[same | adj].max() if (same | adj).any() else 0.0))
    bad = {k: v for k, v in cats.items() if v}
    if bad:
        print('[embree]   disagreements: ' + ', '.join('%s %d' % kv for kv in bad.items()))
    detail = []
    for p in np.flatnonzero(~agree)[:25]:
        detail.append('  pixel (x %d, y %d): ours tri %d t %.9g | Embree tri %d t %.9g' %
                      (p % W, p // W, ours_t[p], ours_d[p], ref_t[p], ref_d[p]))
    return frac, bad, detail


# (mesh, camera) cases.  Coordinates: UTM-like (x ~ 4e5, y ~ 3.6e6) and near 0.
UX, UY = 400000.0, 3600000.0
S = 3000.0


def terrain_cams(x0, y0):
    cx, cy = x0 + S / 2, y0 + S / 2
    return {
        'oblique': dict(pos=(cx - 400, y0 - 1200, 900), look=(cx, cy, 40)),
        'near-horizon': dict(pos=(cx + 300, y0 + 0.2 * S, 140), look=(cx - 200, y0 + 0.9 * S, 95), vfov=40),
        'top-down': dict(pos=(cx, cy, 2600), look=(cx, cy, 0), up=(0, 1, 0), vfov=60),
        'far away': dict(pos=(cx - 14000, cy - 21000, 9000), look=(cx, cy, 30), vfov=9),
        'rolled': dict(pos=(cx + 900, cy - 1500, 500), look=(cx - 300, cy + 600, 20), up=(0.6, 0.2, 1), vfov=70),
    }


CASES = []
for _cam in ('oblique', 'near-horizon', 'top-down', 'far away', 'rolled'):
    CASES.append(('terrain UTM', _cam))
for _cam in ('oblique', 'near-horizon', 'top-down', 'far away'):
    CASES.append(('terrain near 0', _cam))
for _cam in ('top-down', 'oblique', 'near-horizon', 'far away'):
    CASES.append(('fan UTM', _cam))
CASES.append(('fan near 0', 'top-down'))
for _cam in ('top-down', 'oblique', 'near-horizon'):
    CASES.append(('fine patch UTM', _cam))
for _cam in ('oblique', 'near-horizon', 'along crest', 'far away'):
    CASES.append(('ridge UTM', _cam))
for _cam in ('oblique', 'top-down'):
    CASES.append(('messy OBJ UTM', _cam))


def case_setup(tmp_path, mesh_name, cam_name):
    utm = 'UTM' in mesh_name
    x0, y0 = (UX, UY) if utm else (0.0, 0.0)
    if mesh_name.startswith('terrain'):
        verts, faces = terrain_mesh(x0, y0)
        cam = terrain_cams(x0, y0)[cam_name]
        style = 'mixed'
    elif mesh_name.startswith('messy'):
        verts, faces = messy_mesh(x0, y0)
        cx, cy = x0 + 300, y0 + 300
        cam = {
            'oblique': dict(pos=(cx - 200, cy - 700, 350), look=(cx, cy, 0)),
            'top-down': dict(pos=(cx, cy, 700), look=(cx, cy, 0), up=(0, 1, 0), vfov=50),
        }[cam_name]
        style = 'mixed'
    elif mesh_name.startswith('fine patch'):
        px, py = x0 + 1234.567, y0 + 765.4321
        verts, faces = fine_patch_mesh(px, py)
        cx, cy = px + 12, py + 12
        cam = {
            'top-down': dict(pos=(cx, cy, 30), look=(cx, cy, 0), up=(0, 1, 0), vfov=40),
            'oblique': dict(pos=(cx - 6, cy - 20, 9), look=(cx, cy, 0)),
            'near-horizon': dict(pos=(cx + 1, py - 3, 1.2), look=(cx - 2, py + 20, 0.2), vfov=50),
        }[cam_name]
        style = 'plain'
    elif mesh_name.startswith('fan'):
        verts, faces = fan_mesh(x0 + 1234.5, y0 + 678.25)
        cx, cy = x0 + 1234.5, y0 + 678.25
        cam = {
            # odd image: the centre pixel ray goes through the fan's apex, and
            # the rows/columns through it run along edges
            'top-down': dict(pos=(cx, cy, 300), look=(cx, cy, 0), up=(0, 1, 0), vfov=35),
            'oblique': dict(pos=(cx - 70, cy - 130, 110), look=(cx, cy, 5)),
            'near-horizon': dict(pos=(cx + 10, cy - 190, 14), look=(cx, cy, 4), vfov=30),
            'far away': dict(pos=(cx + 3000, cy - 4000, 2500), look=(cx, cy, 0), vfov=3),
        }[cam_name]
        style = 'plain'
    else:
        verts, faces = ridge_mesh(x0, y0)
        cam = {
            'oblique': dict(pos=(x0 + 300, y0 - 500, 400), look=(x0 + 300, y0, 80)),
            'near-horizon': dict(pos=(x0 - 80, y0 - 260, 60), look=(x0 + 400, y0 + 10, 90), vfov=50),
            'along crest': dict(pos=(x0 - 150, y0 + 2, 170), look=(x0 + 600, y0, 120), vfov=30),
            'far away': dict(pos=(x0 + 300, y0 - 9000, 3000), look=(x0 + 300, y0, 70), vfov=5),
        }[cam_name]
        style = 'mixed'
    obj = write_obj(tmp_path / 'm.obj', verts, faces, style)
    # triangles in OBJ face order, fan-split (corner 0, k, k+1), for the
    # adjacency rule only: corners by position (an unwelded mesh's copies of
    # a vertex are one vertex), as the OBJ file gives them
    _, canon = np.unique(np.asarray(verts, np.float64), axis=0, return_inverse=True)
    canon = canon.reshape(-1)
    tris = np.array([(canon[f[0]], canon[f[k]], canon[f[k + 1]]) for f in faces for k in range(1, len(f) - 1)],
                    np.int64)
    return obj, cam, tris


@pytest.mark.parametrize('mesh_name,cam_name', CASES, ids=['%s/%s' % c for c in CASES])
def test_buffers_agree_with_embree(tmp_path, mesh_name, cam_name):
    W, H = (401, 301) if mesh_name.startswith('fan') else (640, 400)
    obj, cam, tris = case_setup(tmp_path, mesh_name, cam_name)
    bufs = render_both(tmp_path, obj, cam, W, H)
    frac, bad, detail = compare('%s / %s' % (mesh_name, cam_name), tris, W, H, *bufs)
    ref_hit = (bufs[3] >= 0).mean()
    assert ref_hit > 0.02, 'camera sees almost nothing (%.2f%% hit): test setup' % (100 * ref_hit)
    assert frac >= MIN_AGREE, ('%s / %s: %.4f%% of pixels agree (< %.1f%%): %s\n%s' %
                               (mesh_name, cam_name, 100 * frac, 100 * MIN_AGREE, bad, '\n'.join(detail)))


def test_buffers_agree_with_embree_at_4_spp(tmp_path):
    """At 4 spp the depth and triangle buffers are still the pixel-centre ray."""
    W, H = 640, 400
    obj, cam, tris = case_setup(tmp_path, 'terrain UTM', 'oblique')
    bufs = render_both(tmp_path, obj, cam, W, H, spp=4)
    frac, bad, detail = compare('terrain UTM / oblique, 4 spp', tris, W, H, *bufs)
    assert frac >= MIN_AGREE, '%.4f%% agree: %s\n%s' % (100 * frac, bad, '\n'.join(detail))


def test_embree_ref_reads_obj_like_terrascene(tmp_path):
    """The reference's own OBJ reader gives the same triangle order as
    terrascene's (fan split, negative indices, vt/vn suffixes): a quad and a
    pentagon seen from above, each triangle coloured by index."""
    verts = [(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0), (20, 0, 0), (30, 0, 0), (32, 8, 0), (25, 12, 0),
             (18, 8, 0)]
    obj = tmp_path / 'p.obj'
    with open(obj, 'w') as f:
        f.write('vt 0 0\nvn 0 0 1\n')
        for v in verts:
            f.write('v %g %g %g\n' % v)
        f.write('f 1/1 2/1/1 3//1 4\n')
        f.write('f -5 -4 -3 -2 -1\n')
    cam = dict(pos=(16, 6, 80), look=(16, 6, 0), up=(0, 1, 0), vfov=30)
    W, H = 201, 121
    ours_d, ours_t, ref_d, ref_t = render_both(tmp_path, obj, cam, W, H)
    assert set(np.unique(ref_t)) == {-1, 0, 1, 2, 3, 4}
    assert (ours_t == ref_t).mean() > 0.995


def test_embree_ref_bench_reports_json(tmp_path):
    """--bench prints one JSON line: every sample ray counted, per call."""
    import json
    verts, faces = terrain_mesh(UX, UY, n=20)
    obj = write_obj(tmp_path / 'b.obj', verts, faces)
    cam = terrain_cams(UX, UY)['oblique']
    r = subprocess.run([REF, '--bench', '--mesh', str(obj), *cam_args(cam), '--width', '64', '--height', '36',
                        '--spp', '4', '--repeat', '1', '--quiet'], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d['triangles'] == 800 and d['threads'] == 1 and d['spp'] == 4
    assert d['ray1']['rays'] == 64 * 36 * 4 and d['ray1']['mrays_per_cpu_s'] > 0
    for k in ('ray4', 'ray8', 'ray16'):
        assert d[k] is None or (d[k]['rays'] == 64 * 36 * 4 and d[k]['hit'] == d['ray1']['hit'])
    print('\n[embree] --bench smoke: ' + ', '.join(
        '%s %.1f Mrays/CPU-s' % (k, d[k]['mrays_per_cpu_s']) for k in ('ray1', 'ray4', 'ray8', 'ray16') if d[k]))
