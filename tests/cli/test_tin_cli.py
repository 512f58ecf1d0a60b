"""CLI tests of `terrascene tin` (constrained TIN, GeoPackage and OBJ output).

Drives build/terrascene on samples/hilla and on small fixtures written here
with osgeo.ogr / gdal.  Expected values come from the input files
themselves (parcel polygon areas by OGR, a plane sampled into a DEM, the
input TIN's own triangles), never from an earlier run of terrascene.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_tin_cli.py
GPL-2.0-or-later.
"""
import json
import math
import os
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
PARCELS = SAMPLE / "parcels.gpkg"
ELEV = SAMPLE / "elevation.gpkg"
TEXTURES = SAMPLE / "textures.csv"

pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene not built")


def run(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300)


def parcel_areas(path):
    ds = ogr.Open(str(path))
    lyr = ds.GetLayer(0)
    return {f.GetFID(): f.GetGeometryRef().GetArea() for f in lyr}


def ring_area(pts):
    x0, y0 = pts[0][0], pts[0][1]
    s = 0.0
    for i in range(1, len(pts) - 1):
        s += (pts[i][0] - x0) * (pts[i + 1][1] - y0) - (pts[i][1] - y0) * (pts[i + 1][0] - x0)
    return 0.5 * s


def read_obj(path):
    verts, faces, group = [], [], []
    g = None
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append(tuple(float(t) for t in line.split()[1:4]))
            elif line.startswith("g "):
                g = line.split()[1]
            elif line.startswith("f "):
                faces.append(tuple(int(t) - 1 for t in line.split()[1:4]))
                group.append(g)
    return np.array(verts), np.array(faces, dtype=np.int64), group


def read_gpkg(path):
    ds = ogr.Open(str(path))
    assert ds.GetLayerCount() == 1
    lyr = ds.GetLayer(0)
    tris = []
    for f in lyr:
        g = f.GetGeometryRef()
        ring = g.GetGeometryRef(0)
        pts = [ring.GetPoint(i) for i in range(ring.GetPointCount())]
        fid = None if f.IsFieldNull("parcel_fid") else f.GetFieldAsInteger64("parcel_fid")
        tex = None if f.IsFieldNull("texture") else f.GetFieldAsString("texture")
        tris.append((fid, tex, pts))
    return ds, lyr, tris


def check_obj_mesh(verts, faces, single_loop=True):
    # unique coordinates
    keys = {tuple(v) for v in verts}
    assert len(keys) == len(verts), "two vertices share coordinates"
    # CCW, non-degenerate
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (cross > 0).all(), f"{(cross <= 0).sum()} faces not counter-clockwise"
    # edge manifoldness
    use = defaultdict(list)
    for f in faces:
        for k in range(3):
            use[(int(f[k]), int(f[(k + 1) % 3]))].append(1)
    bad = 0
    boundary = []
    for (u, v), l in use.items():
        if len(l) > 1:
            bad += 1
        n_rev = len(use.get((v, u), []))
        if n_rev == 0:
            boundary.append((u, v))
        elif n_rev != 1:
            bad += 1
    assert bad == 0, f"{bad} non-manifold edges"
    # every vertex used
    assert len(set(faces.ravel().tolist())) == len(verts)
    if single_loop:
        nxt = {}
        for u, v in boundary:
            assert u not in nxt, "boundary pinches at a vertex"
            nxt[u] = v
        start = boundary[0][0]
        cur, n = start, 0
        while True:
            cur = nxt[cur]
            n += 1
            if cur == start:
                break
            assert n <= len(boundary)
        assert n == len(boundary), "boundary is more than one loop"


# ---------------------------------------------------------------- the sample
@pytest.fixture(scope="module")
def sample_out(tmp_path_factory):
    d = tmp_path_factory.mktemp("tin")
    gp, ob = d / "hilla.gpkg", d / "hilla.obj"
    p = run("tin", "--parcels", PARCELS, "--elevation", ELEV, "--textures", TEXTURES, "-o", gp, "--json", "-q")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    p2 = run("tin", "--parcels", PARCELS, "--elevation", ELEV, "-o", ob, "-q")
    assert p2.returncode == 0, p2.stderr
    return gp, ob, summary, p.stderr


def test_gpkg_layout(sample_out):
    gp, _, summary, _ = sample_out
    ds, lyr, tris = read_gpkg(gp)
    defn = lyr.GetLayerDefn()
    assert defn.GetFieldDefn(defn.GetFieldIndex("parcel_fid")).GetType() == ogr.OFTInteger64
    assert defn.GetFieldDefn(defn.GetFieldIndex("texture")).GetType() == ogr.OFTString
    assert ogr.GT_Flatten(lyr.GetGeomType()) == ogr.wkbPolygon and ogr.GT_HasZ(lyr.GetGeomType())
    srs = lyr.GetSpatialRef()
    assert srs is not None and srs.GetAuthorityCode(None) == "32638"
    assert len(tris) == summary["triangles"]
    soil = str((SAMPLE / "textures" / "soil.png").resolve())
    for fid, tex, pts in tris:
        assert len(pts) == 4 and pts[0] == pts[3]
        assert tex is not None and os.path.exists(tex)
        if fid is None:
            assert os.path.realpath(tex) == os.path.realpath(soil)
        assert ring_area(pts) > 0  # counter-clockwise
        assert 445000 < pts[0][0] < 448000 and 3592000 < pts[0][1] < 3595000  # working CRS


def test_gpkg_parcel_areas(sample_out):
    gp, _, _, _ = sample_out
    want = parcel_areas(PARCELS)
    _, _, tris = read_gpkg(gp)
    got = defaultdict(float)
    for fid, _, pts in tris:
        if fid is not None:
            got[fid] += ring_area(pts)
    assert set(got) == set(want)
    for fid, a in want.items():
        assert abs(got[fid] - a) <= 1e-6 * a, (fid, got[fid], a)


def test_obj_mesh(sample_out):
    _, ob, summary, _ = sample_out
    verts, faces, groups = read_obj(ob)
    assert len(faces) == summary["triangles"] and len(verts) == summary["vertices"]
    check_obj_mesh(verts, faces, single_loop=True)
    want = parcel_areas(PARCELS)
    assert {g for g in groups} == {f"parcel_{f}" for f in want} | {"outside"}
    # groups are contiguous: parcels in layer order, outside last
    order = []
    for g in groups:
        if not order or order[-1] != g:
            order.append(g)
    assert len(order) == len(set(order)) and order[-1] == "outside"
    # per-group area
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    acc = defaultdict(float)
    for g, ar in zip(groups, area):
        acc[g] += ar
    for fid, w in want.items():
        assert abs(acc[f"parcel_{fid}"] - w) <= 1e-6 * w


def polygon_topology(path):
    """fid -> (parts, holes) from the parcel layer itself."""
    ds = ogr.Open(str(path))
    out = {}
    for f in ds.GetLayer(0):
        g = f.GetGeometryRef()
        polys = [g.GetGeometryRef(i) for i in range(g.GetGeometryCount())] \
            if ogr.GT_Flatten(g.GetGeometryType()) == ogr.wkbMultiPolygon else [g]
        out[f.GetFID()] = (len(polys), sum(p.GetGeometryCount() - 1 for p in polys))
    return out


def test_obj_parcel_submeshes_euler(sample_out):
    _, ob, _, _ = sample_out
    verts, faces, groups = read_obj(ob)
    topo = polygon_topology(PARCELS)
    by = defaultdict(list)
    for f, g in zip(faces, groups):
        by[g].append(f)
    for fid, (parts, holes) in topo.items():
        fs = np.array(by[f"parcel_{fid}"])
        edges = {tuple(sorted((int(f[k]), int(f[(k + 1) % 3])))) for f in fs for k in range(3)}
        nv = len(set(fs.ravel().tolist()))
        assert nv - len(edges) + len(fs) == parts - holes, (fid, parts, holes)


def test_obj_vertices_include_elevation_points(sample_out):
    _, ob, _, _ = sample_out
    verts, _, _ = read_obj(ob)
    keys = {(v[0], v[1]): v[2] for v in verts}
    ds = ogr.Open(str(ELEV))
    lyr = ds.GetLayer(0)
    for f in lyr:
        g = f.GetGeometryRef()
        x, y, z = g.GetX(), g.GetY(), g.GetZ()
        assert (x, y) in keys
        assert abs(keys[(x, y)] - z) < 1e-9


def test_refinement_max_edge(tmp_path):
    out = tmp_path / "r.obj"
    p = run("tin", "--parcels", PARCELS, "--elevation", ELEV, "-o", out, "--max-edge", "25", "--min-angle", "20", "-q")
    assert p.returncode == 0, p.stderr
    verts, faces, groups = read_obj(out)
    check_obj_mesh(verts, faces, single_loop=True)
    e = np.concatenate([np.linalg.norm(verts[faces[:, k], :2] - verts[faces[:, (k + 1) % 3], :2], axis=1)
                        for k in range(3)])
    assert e.max() <= 25.0 + 1e-6, e.max()
    want = parcel_areas(PARCELS)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    acc = defaultdict(float)
    for g, ar in zip(groups, area):
        acc[g] += ar
    for fid, w in want.items():
        assert abs(acc[f"parcel_{fid}"] - w) <= 1e-6 * w


# ---------------------------------------------------------------- fixtures
def srs32638():
    s = osr.SpatialReference()
    s.ImportFromEPSG(32638)
    return s


def write_polys(path, polys):
    drv = ogr.GetDriverByName("GPKG")
    ds = drv.CreateDataSource(str(path))
    lyr = ds.CreateLayer("parcels", srs32638(), ogr.wkbPolygon)
    for name in ("corn", "wheat", "barley", "unused"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for wkt in polys:
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        for name in ("corn", "wheat", "barley", "unused"):
            f.SetField(name, 1.0)
        lyr.CreateFeature(f)
    ds = None


def write_points(path, xyz):
    drv = ogr.GetDriverByName("GPKG")
    ds = drv.CreateDataSource(str(path))
    lyr = ds.CreateLayer("points", srs32638(), ogr.wkbPoint25D)
    for x, y, z in xyz:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(float(x), float(y), float(z))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None


X0, Y0 = 446000.0, 3593000.0


def sq(x, y, s):
    return f"POLYGON(({x} {y},{x+s} {y},{x+s} {y+s},{x} {y+s},{x} {y}))"


def test_overlap_goes_to_first_parcel_with_warning(tmp_path):
    write_polys(tmp_path / "p.gpkg", [sq(X0, Y0, 100), sq(X0 + 50, Y0 + 50, 100)])
    rng = np.random.default_rng(1)
    pts = [(X0 - 50 + 250 * u, Y0 - 50 + 250 * v, 10 + u) for u, v in rng.random((400, 2))]
    write_points(tmp_path / "e.gpkg", pts)
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "e.gpkg", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    assert "overlapping" in p.stderr and "(1, 2)" in p.stderr, p.stderr
    _, _, tris = read_gpkg(out)
    got = defaultdict(float)
    for fid, _, pts3 in tris:
        if fid is not None:
            got[fid] += ring_area(pts3)
    assert abs(got[1] - 10000) < 1e-6 * 10000
    assert abs(got[2] - 7500) < 1e-6 * 7500


def test_partly_outside_points_warns_and_meshes_whole(tmp_path):
    write_polys(tmp_path / "p.gpkg", [sq(X0, Y0, 100), sq(X0 + 100, Y0, 100)])
    rng = np.random.default_rng(2)
    # points cover only x < X0 + 150
    pts = [(X0 - 20 + 170 * u, Y0 - 20 + 140 * v, 5 + 0.01 * u) for u, v in rng.random((300, 2))]
    write_points(tmp_path / "e.gpkg", pts)
    out = tmp_path / "t.obj"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "e.gpkg", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    assert "outside" in p.stderr and "fid 2" in p.stderr, p.stderr
    verts, faces, groups = read_obj(out)
    check_obj_mesh(verts, faces, single_loop=True)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    acc = defaultdict(float)
    for g, ar in zip(groups, area):
        acc[g] += ar
    assert abs(acc["parcel_2"] - 10000) < 1e-6 * 10000
    assert np.isfinite(verts[:, 2]).all()
    # the extrapolation continues the trend plane of the bordering data
    # (here 0.01 m over 170 m): 60 m beyond the data it stays within 1 cm
    zmin, zmax = min(p[2] for p in pts), max(p[2] for p in pts)
    assert verts[:, 2].min() >= zmin - 0.01 and verts[:, 2].max() <= zmax + 0.01
    assert "outside the elevation points' coverage" in p.stderr, p.stderr


def test_dem_plane_sampled_bilinearly(tmp_path):
    write_polys(tmp_path / "p.gpkg", [sq(X0 + 13.3, Y0 + 7.1, 60), sq(X0 + 73.3, Y0 + 7.1, 60)])
    w, h, px = 80, 60, 2.5
    gt = (X0 - 20, px, 0, Y0 + 130, 0, -px)
    col, row = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    xs, ys = gt[0] + col * px, gt[3] - row * px
    plane = lambda x, y: 20 + 0.01 * (x - X0) - 0.02 * (y - Y0)
    z = plane(xs, ys).astype(np.float32)
    ds = gdal.GetDriverByName("GTiff").Create(str(tmp_path / "dem.tif"), w, h, 1, gdal.GDT_Float32)
    ds.SetGeoTransform(gt)
    ds.SetProjection(srs32638().ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z)
    ds = None
    out = tmp_path / "t.obj"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "dem.tif", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    verts, faces, groups = read_obj(out)
    check_obj_mesh(verts, faces, single_loop=True)
    err = np.abs(verts[:, 2] - plane(verts[:, 0], verts[:, 1]))
    assert err.max() < 1e-3, err.max()  # float32 samples


def test_tin_layer_as_elevation(tmp_path, sample_out):
    gp, ob, _, _ = sample_out
    out = tmp_path / "again.obj"
    p = run("tin", "--parcels", PARCELS, "--elevation", gp, "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    v1, f1, _ = read_obj(ob)
    v2, f2, _ = read_obj(out)
    check_obj_mesh(v2, f2, single_loop=True)
    z1 = {(v[0], v[1]): v[2] for v in v1}
    common = [(v, z1[(v[0], v[1])]) for v in v2 if (v[0], v[1]) in z1]
    assert len(common) >= 0.99 * len(v1)
    assert max(abs(v[2] - z) for v, z in common) < 1e-6


def test_usage_errors(tmp_path):
    assert run("tin", "--help").returncode == 0
    p = run("tin", "--parcels", PARCELS, "--elevation", ELEV)
    assert p.returncode == 2 and "-o" in p.stderr
    p = run("tin", "--parcels", PARCELS, "--elevation", ELEV, "-o", tmp_path / "x.txt")
    assert p.returncode == 2 and ".gpkg" in p.stderr
    p = run("tin", "--parcels", PARCELS, "--elevation", ELEV, "-o", tmp_path / "x.obj", "--min-angle", "40")
    assert p.returncode == 2
    p = run("tin", "--parcels", PARCELS, "-o", tmp_path / "x.obj")
    assert p.returncode != 0 and "elevation" in p.stderr
    assert not (tmp_path / "x.obj").exists()


# ------------------------------------------- boundaries draped on the terrain
def _slopes_deg(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    return np.degrees(np.arccos(np.clip(np.abs(n[:, 2]) / np.linalg.norm(n, axis=1), 0.0, 1.0)))


def _coverage(xy, simplices):
    """The data's coverage by the documented rule (tin.h): Delaunay
    triangles whose every edge is at most 3 x the local spacing of one of
    its ends, sqrt(2 A / n) for the n triangles of total area A around the
    vertex."""
    p = xy[simplices]
    ar = 0.5 * np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    a_sum = np.bincount(simplices.ravel(), np.repeat(ar, 3), minlength=len(xy))
    cnt = np.bincount(simplices.ravel(), minlength=len(xy))
    sp = np.sqrt(2 * a_sum / np.maximum(cnt, 1))
    ok = np.ones(len(simplices), bool)
    for k in range(3):
        a, b = simplices[:, k], simplices[:, (k + 1) % 3]
        ok &= np.linalg.norm(xy[b] - xy[a], axis=1) <= 3.0 * np.maximum(sp[a], sp[b])
    return ok


def test_sample_mesh_is_the_points_terrain(sample_out):
    """Every OBJ vertex inside the points' coverage lies on the
    piecewise-linear surface of the elevation points (scipy's Delaunay
    triangulation, an independent implementation: Qhull), and no in-parcel
    triangle is steeper than the steepest covered triangle of that surface
    + 2 degrees (issue 12's check), no outside one steeper than the
    surface's steepest: parcel boundaries are draped on the terrain, not cut
    through hills as straight 3D lines (before the fix: 31 triangles over 80
    degrees on this sample, against a terrain whose steepest is ~72)."""
    spatial = pytest.importorskip("scipy.spatial")
    _, ob, _, _ = sample_out
    verts, faces, _groups = read_obj(ob)
    pts = defaultdict(list)
    ds = ogr.Open(str(ELEV))
    for f in ds.GetLayer(0):
        g = f.GetGeometryRef()
        pts[(g.GetX(), g.GetY())].append(g.GetZ())
    xy = np.array(list(pts.keys()))
    z = np.array([np.mean(v) for v in pts.values()])  # duplicates: mean Z (tin.h)
    o = xy.mean(axis=0)
    dt = spatial.Delaunay(xy - o)
    simp = dt.find_simplex(verts[:, :2] - o)
    assert (simp >= 0).all(), "the sample's points surround its parcels"
    cov = _coverage(xy - o, dt.simplices)
    assert cov.mean() > 0.9
    inside = cov[simp]
    verts_all, verts = verts, verts[inside]
    simp = simp[inside]
    tr = dt.transform[simp]
    bary2 = np.einsum("nij,nj->ni", tr[:, :2, :], verts[:, :2] - o - tr[:, 2, :])
    bary = np.column_stack([bary2, 1 - bary2.sum(axis=1)])
    zref = (z[dt.simplices[simp]] * bary).sum(axis=1)
    err = np.abs(zref - verts[:, 2])
    assert err.max() <= 1e-6, f"{(err > 1e-6).sum()} vertices off the terrain, worst {err.max():.3g} m"
    tv = np.column_stack([xy - o, z])
    sl_ref = _slopes_deg(tv, dt.simplices)
    steep_ref, steep_all = sl_ref[cov].max(), sl_ref.max()
    steep = _slopes_deg(np.column_stack([verts_all[:, :2] - o, verts_all[:, 2]]), faces)
    inp = np.array([g != "outside" for g in _groups])
    assert steep[inp].max() <= steep_ref + 2.0, \
        f"{(steep[inp] > steep_ref + 2.0).sum()} in-parcel triangles steeper than the covered terrain's {steep_ref:.3f} + 2 deg (max {steep[inp].max():.3f})"
    assert steep[~inp].max() <= steep_all + 1e-9, \
        f"{(steep[~inp] > steep_all + 1e-9).sum()} outside triangles steeper than the terrain's {steep_all:.3f} deg"


# ------------------------------------------- issue 12: no walls at the data's edges
def _edge_scene(tmp_path, seed=5):
    """Random survey points over a block whose convex hull lies inside the
    outer parcels of a 6 x 6 grid of adjacent parcels (UTM 38N), on
    gentle land (2-3 degrees and a low swell, 2 mm noise)."""
    rng = np.random.default_rng(seed)
    polys = []
    s = 100.0
    for j in range(6):
        for i in range(6):
            polys.append(sq(X0 + i * s, Y0 + j * s, s))
    write_polys(tmp_path / "p.gpkg", polys)
    uv = rng.random((4000, 2))
    x = X0 + 60 + 470 * uv[:, 0]
    y = Y0 + 40 + 500 * uv[:, 1]
    z = 30 + 0.04 * (x - X0) + 0.02 * (y - Y0) + 1.5 * np.sin((x - X0) / 90) * np.cos((y - Y0) / 110)
    z += 0.002 * (rng.random(len(z)) - 0.5)
    pts = np.column_stack([x, y, z])
    write_points(tmp_path / "e.gpkg", pts)
    return pts


def _issue_bound(pts):
    """Issue 12's reference: the steepest of the points' own Delaunay
    triangles (Qhull) with no edge longer than 3 x the median edge."""
    spatial = pytest.importorskip("scipy.spatial")
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    dt = spatial.Delaunay(xy)
    e = np.stack([np.linalg.norm(xy[dt.simplices[:, (k + 1) % 3]] - xy[dt.simplices[:, k]], axis=1) for k in range(3)], axis=1)
    keep = (e <= 3.0 * np.median(e)).all(axis=1)
    return _slopes_deg(np.column_stack([xy, pts[:, 2]]), dt.simplices[keep]).max()


@pytest.mark.parametrize("refine", [False, True])
def test_no_walls_where_the_points_end(tmp_path, refine):
    """`tin -o X.gpkg` on points whose hull lies inside the outer parcels:
    every in-parcel triangle is at most the issue's bound (+ 2 degrees), with
    and without --min-angle 25 --max-edge 20; the warning names the elevation
    points and gives the extrapolated area per parcel in m^2 and %."""
    pts = _edge_scene(tmp_path)
    bound = _issue_bound(pts)
    out = tmp_path / "t.gpkg"
    args = ["tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "e.gpkg", "-o", out]
    if refine:
        args += ["--min-angle", "25", "--max-edge", "20"]
    p = run(*args)
    assert p.returncode == 0, p.stderr
    assert "outside the elevation points' coverage" in p.stderr and "m^2 (" in p.stderr, p.stderr
    # the corner parcel (fid 1, [X0, X0+100] x [Y0, Y0+100]) is 60 % outside
    # the block in x and 40 % in y: 1 - 0.4 * 0.6 = 76 % of it lies outside
    # the points (their hull is a bit smaller than the block)
    import re
    m = re.search(r"fid 1: ([0-9.]+) m\^2 \(([0-9.]+) %\)", p.stderr)
    assert m, p.stderr
    assert 7600 - 1 <= float(m.group(1)) <= 10000 and 76 - 0.01 <= float(m.group(2)) <= 100
    _, _, tris = read_gpkg(out)
    sl = []
    for fid, _, pts3 in tris:
        if fid is None:
            continue
        v = np.array(pts3[:3])
        sl.append(_slopes_deg(v[None, :, :].reshape(3, 3) - v[0], np.array([[0, 1, 2]]))[0])
    sl = np.array(sl)
    assert sl.max() <= bound + 2.0, f"{(sl > bound + 2).sum()} in-parcel triangles over {bound:.2f} + 2 deg (max {sl.max():.2f})"


# ------------------------------------------- issue 12: shared boundaries stay shared
@pytest.mark.parametrize("snap", ["0", "0.01", "0.1"])
def test_shared_boundaries_exact_at_any_snap(tmp_path, snap):
    """A jittered lattice of quadrilateral parcels sharing their corners bit
    for bit (UTM 38N), 20k random points: `tin --snap S -o X.gpkg` gives no
    overlap warning and tagged areas equal to OGR's polygon areas within
    1e-9 relative, with --snap 0 too (before: 110 overlapping pairs and
    zero-area triangles at 0, areas off 1e-7 / 1e-3 at 0.01 / 0.1)."""
    rng = np.random.default_rng(12)
    nx, ny = 7, 6
    gx = X0 + 60.0 * np.arange(nx + 1)[:, None] + 0.1234567 * np.arange(ny + 1)[None, :]
    gy = Y0 + 55.0 * np.arange(ny + 1)[None, :] + 0.0987654 * np.arange(nx + 1)[:, None]
    jx, jy = 25 * (rng.random(gx.shape) - 0.5), 25 * (rng.random(gy.shape) - 0.5)
    jx[[0, -1], :] = 0
    jy[:, [0, -1]] = 0
    gx, gy = gx + jx, gy + jy
    polys = []
    for j in range(ny):
        for i in range(nx):
            c = [(gx[i, j], gy[i, j]), (gx[i + 1, j], gy[i + 1, j]), (gx[i + 1, j + 1], gy[i + 1, j + 1]), (gx[i, j + 1], gy[i, j + 1])]
            polys.append("POLYGON((" + ",".join(f"{x!r} {y!r}" for x, y in c + c[:1]) + "))")
    write_polys(tmp_path / "p.gpkg", polys)
    uv = rng.random((20000, 2))
    x, y = X0 - 20 + 470 * uv[:, 0], Y0 - 20 + 380 * uv[:, 1]
    write_points(tmp_path / "e.gpkg", np.column_stack([x, y, 20 + 0.01 * (x - X0) + np.sin((y - Y0) / 40)]))
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "e.gpkg", "--snap", snap, "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    assert "overlapping" not in p.stderr, p.stderr
    want = parcel_areas(tmp_path / "p.gpkg")
    _, _, tris = read_gpkg(out)
    got = defaultdict(float)
    for fid, _, pts3 in tris:
        assert ring_area(pts3) > 0
        if fid is not None:
            got[fid] += ring_area(pts3)
    worst = max(abs(got[f] - a) / a for f, a in want.items())
    assert worst <= 1e-9, f"tagged areas off by up to {worst:.3g} relative"
