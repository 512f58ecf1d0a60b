"""CLI tests of `terrascene geodesic --mesh M.obj --source I`.

Meshes are written here as OBJ files whose exact geodesic distances are
known independently:
  * a flat jittered grid (Euclidean distance);
  * a steep developable fold (faces 0..80 degrees, every fold on a mesh
    column): the exact polyhedral geodesic is the planar distance in the
    exact unfolding (arc length along the profile, y), since the unfolded
    domain is a convex rectangle.
Also checked: the output format (one number per line, one line per vertex,
nothing else), OBJ forms (v/vt/vn, negative indices, quads, groups),
UTM-scale offsets, and the errors (exit status, message, empty stdout).

Run: /usr/bin/python3 -m pytest -q tests/cli/test_geodesic_cli.py
GPL-2.0-or-later.
"""
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))


def run(*args):
    return subprocess.run([str(BIN), "geodesic", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def write_obj(path, xyz, faces, extra=""):
    with open(path, "w") as f:
        f.write("# test mesh\n" + extra)
        for p in xyz:
            f.write("v %.17g %.17g %.17g\n" % tuple(p))
        for t in faces:
            f.write("f " + " ".join(str(i + 1) for i in t) + "\n")


def grid_faces(nc, nr, rng):
    faces = []
    for c in range(nc - 1):
        for j in range(nr - 1):
            v00, v10 = c * nr + j, (c + 1) * nr + j
            v01, v11 = v00 + 1, v10 + 1
            if rng.random() < 0.5:
                faces += [(v00, v10, v11), (v00, v11, v01)]
            else:
                faces += [(v00, v10, v01), (v10, v11, v01)]
    return faces


def fold_mesh(ds=0.5, seed=3):
    """Steep folded terrain z = f(x), faces up to 80 degrees; returns xyz,
    faces and the exact unfolding uv."""
    rng = np.random.default_rng(seed)
    segs = [(6, 0), (8, 35), (10, 62), (12, 80), (6, -80), (10, -50), (8, 20), (6, 0)]
    xs, zs, ss = [0.0], [0.0], [0.0]
    for length, deg in segs:
        a = math.radians(deg)
        for _ in range(int(round(length / ds))):
            xs.append(xs[-1] + ds * math.cos(a))
            zs.append(zs[-1] + ds * math.sin(a))
            ss.append(ss[-1] + ds)
    ny = int(round(30 / ds))
    dy = 0.9 * ds
    xyz, uv = [], []
    for c in range(len(xs)):
        for j in range(ny + 1):
            y = j * dy
            if 0 < j < ny:
                y += 0.35 * dy * (2 * rng.random() - 1)
            xyz.append((xs[c], y, zs[c]))
            uv.append((ss[c], y))
    return np.array(xyz), grid_faces(len(xs), ny + 1, rng), np.array(uv)


def parse(stdout, n):
    lines = stdout.split("\n")
    assert lines[-1] == "", "output must end with a newline"
    lines = lines[:-1]
    assert len(lines) == n, "one line per vertex"
    vals = []
    for ln in lines:
        assert ln.strip() == ln and " " not in ln, "exactly one number per line: %r" % ln
        vals.append(float(ln))
    return np.array(vals)


def test_help():
    r = run("--help")
    assert r.returncode == 0
    assert "--mesh" in r.stdout and "--source" in r.stdout


def test_plane_is_euclidean(tmp_path):
    rng = np.random.default_rng(1)
    n = 25
    xyz = []
    for i in range(n):
        for j in range(n):
            jx = jy = 0.0
            if 0 < i < n - 1 and 0 < j < n - 1:
                jx, jy = 0.3 * (2 * rng.random(2) - 1)
            xyz.append(((i + jx) * 2.0, (j + jy) * 2.0, 0.0))
    xyz = np.array(xyz)
    faces = grid_faces(n, n, rng)
    p = tmp_path / "plane.obj"
    write_obj(p, xyz, faces)
    src = 12 * n + 7
    r = run("--mesh", p, "--source", src)
    assert r.returncode == 0, r.stderr
    d = parse(r.stdout, len(xyz))
    exact = np.linalg.norm(xyz - xyz[src], axis=1)
    assert d[src] == 0
    mask = exact > 0
    rel = np.abs(d[mask] - exact[mask]) / exact[mask]
    assert rel.mean() < 1e-3 and rel.max() < 0.05


def test_steep_fold_vs_exact_polyhedral_geodesics(tmp_path):
    xyz, faces, uv = fold_mesh()
    p = tmp_path / "fold.obj"
    write_obj(p, xyz, faces)
    # more than a third of the triangles obtuse, slopes to 80 degrees
    tri = xyz[np.array(faces)]
    obt = 0
    for k in range(3):
        a, b, c = tri[:, k], tri[:, (k + 1) % 3], tri[:, (k + 2) % 3]
        obt = obt | (np.einsum("ij,ij->i", b - a, c - a) < 0)
    assert obt.mean() > 1 / 3
    for src in (0, len(xyz) // 2 + 7, len(xyz) - 1):
        r = run("--mesh", p, "--source", src)
        assert r.returncode == 0, r.stderr
        d = parse(r.stdout, len(xyz))
        exact = np.linalg.norm(uv - uv[src], axis=1)
        mask = exact > 0
        rel = np.abs(d[mask] - exact[mask]) / exact[mask]
        assert rel.mean() < 0.01, (src, rel.mean())


def test_subdivide_one_is_the_plain_mesh_and_default_is_at_least_as_accurate(tmp_path):
    # a steep non-developable bump: the default (3 x 3 subdivision) and
    # --subdivide 1 must agree closely, and both be exact at the source
    n = 21
    xs = np.linspace(0, 10, n)
    xyz = np.array([(x, y, 6 * math.exp(-((x - 5) ** 2 + (y - 5) ** 2) / 4)) for x in xs for y in xs])
    faces = grid_faces(n, n, np.random.default_rng(2))
    p = tmp_path / "bump.obj"
    write_obj(p, xyz, faces)
    r1, r3 = run("--mesh", p, "--source", 0, "--subdivide", 1), run("--mesh", p, "--source", 0)
    assert r1.returncode == 0 and r3.returncode == 0
    d1, d3 = parse(r1.stdout, len(xyz)), parse(r3.stdout, len(xyz))
    assert d1[0] == 0 and d3[0] == 0
    rel = np.abs(d1[1:] - d3[1:]) / d3[1:]
    assert rel.mean() < 0.02
    # fast marching overestimates on coarse meshes: refined distances are not larger on average
    assert np.mean(d3[1:] - d1[1:]) <= 1e-9


def test_utm_offset_gives_the_same_distances(tmp_path):
    xyz, faces, _ = fold_mesh(ds=1.0)
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    write_obj(a, xyz, faces)
    write_obj(b, xyz + np.array([412345.678, 3612345.678, 512.25]), faces)
    ra, rb = run("--mesh", a, "--source", 17), run("--mesh", b, "--source", 17)
    assert ra.returncode == 0 and rb.returncode == 0
    da, db = parse(ra.stdout, len(xyz)), parse(rb.stdout, len(xyz))
    assert np.max(np.abs(da - db)) < 1e-6


def test_obj_forms_quads_negative_indices_groups(tmp_path):
    # a 2 x 1 strip of unit quads written with every face-corner form
    text = """mtllib x.mtl
v 0 0 0
v 1 0 0
v 2 0 0
v 0 1 0
v 1 1 0
v 2 1 0
vt 0 0
vn 0 0 1
g left
usemtl a
f 1/1/1 2/1/1 5/1/1 4/1/1
g right
s off
f -5//1 -4//1 -1//1 -2//1
"""
    p = tmp_path / "forms.obj"
    p.write_text(text)
    r = run("--mesh", p, "--source", 0)
    assert r.returncode == 0, r.stderr
    d = parse(r.stdout, 6)
    exact = [0, 1, 2, 1, math.sqrt(2), math.sqrt(5)]
    assert np.allclose(d, exact, rtol=0, atol=1e-9)
    # negative --source counts from the end
    r2 = run("--mesh", p, "--source", -1)
    assert r2.returncode == 0
    assert abs(parse(r2.stdout, 6)[0] - math.sqrt(5)) < 1e-9


def test_unreachable_vertices_print_inf(tmp_path):
    p = tmp_path / "two.obj"
    write_obj(p, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (5, 5, 5)], [(0, 1, 2)])
    r = run("--mesh", p, "--source", 0)
    assert r.returncode == 0
    d = parse(r.stdout, 4)
    assert math.isinf(d[3]) and abs(d[1] - 1) < 1e-12


@pytest.mark.parametrize("args,status,needle", [
    (["--source", "0"], 2, "--mesh"),
    (["--mesh", "X"], 2, "--source"),
    (["--mesh", "MISSING", "--source", "0"], 1, "cannot open"),
    (["--mesh", "BAD", "--source", "0"], 1, ":3:"),
    (["--mesh", "GOOD", "--source", "3"], 2, "out of range"),
    (["--mesh", "GOOD", "--source", "x"], 2, "integer"),
    (["--mesh", "GOOD", "--source", "0", "--bogus"], 2, "unknown option"),
    (["--mesh", "GOOD", "--source", "0", "--subdivide", "0"], 2, "--subdivide"),
])
def test_errors(tmp_path, args, status, needle):
    good = tmp_path / "good.obj"
    write_obj(good, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    sub = {"GOOD": good, "BAD": bad, "MISSING": tmp_path / "missing.obj"}
    r = run(*[sub.get(a, a) for a in args])
    assert r.returncode == status
    assert r.stdout == ""
    assert needle in r.stderr
