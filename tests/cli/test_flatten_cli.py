"""CLI tests of `terrascene flatten` (textured OBJ + MTL, metrics JSON).

Drives build/terrascene on samples/hilla.  Every figure checked is
recomputed here from the OBJ with numpy (Sander et al. 2001 stretch from
each triangle's Jacobian, per group, UV area scaled to surface area), or
taken from the input layer with OGR; never from an earlier terrascene run.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_flatten_cli.py
GPL-2.0-or-later.
"""
import json
import math
import os
import re
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from osgeo import ogr, osr

ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
INPUTS = ["--parcels", SAMPLE / "parcels.gpkg", "--elevation", SAMPLE / "elevation.gpkg",
          "--textures", SAMPLE / "textures.csv"]

pytestmark = pytest.mark.skipif(not BIN.exists() or not SAMPLE.exists(),
                                reason="build/terrascene or samples/hilla missing")

GROUP_RE = re.compile(r"^parcel_(\d+)(?:_(\d+))?$")


def run(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300)


def read_obj(path):
    """v, vt, and per group: material and faces [(v, vt) x 3] (0-based)."""
    v, vt, groups, mtllib = [], [], {}, None
    cur = None
    with open(path) as fh:
        for line in fh:
            s = line.split()
            if not s or s[0].startswith("#"):
                continue
            if s[0] == "v":
                v.append([float(x) for x in s[1:4]])
            elif s[0] == "vt":
                vt.append([float(x) for x in s[1:3]])
            elif s[0] == "mtllib":
                mtllib = s[1]
            elif s[0] == "g":
                assert s[1] not in groups, "group %s repeated" % s[1]
                cur = groups[s[1]] = {"mtl": None, "f": []}
            elif s[0] == "usemtl":
                cur["mtl"] = s[1]
            elif s[0] == "f":
                assert len(s) == 4, "faces are triangles"
                cur["f"].append([tuple(int(i) - 1 for i in w.split("/")) for w in s[1:]])
    return np.array(v), np.array(vt), groups, mtllib


def group_stretch(V, T, faces):
    """Independent Sander stretch of one group: per-triangle singular values
    of d(surface)/d(uv) from the edge vectors, UV area scaled to surface area."""
    f = np.array(faces)
    P = V[f[:, :, 0]]
    Q = T[f[:, :, 1]]
    e3 = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)  # n,3,2
    e2 = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], axis=2)  # n,2,2
    auv = 0.5 * np.linalg.det(e2)
    a3 = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    axy = 0.5 * ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1]) -
                 (P[:, 2, 0] - P[:, 0, 0]) * (P[:, 1, 1] - P[:, 0, 1]))
    J = e3 @ np.linalg.inv(e2)  # n,3,2: maps uv to surface
    sv = np.linalg.svd(J, compute_uv=False)  # n,2
    k = math.sqrt(np.abs(auv).sum() / a3.sum())
    sv = sv * k
    l2sq = 0.5 * (sv ** 2).sum(axis=1)
    orient = auv * np.sign(axy)
    return {
        "area": a3.sum(),
        "l2sq": (a3 * l2sq).sum() / a3.sum(),
        "linf": sv[:, 0].max(),
        "flipped": int((orient <= 0).sum()) if orient.sum() > 0 else int((orient >= 0).sum()),
        "mirrored": bool(orient.sum() < 0),
        "slope": float((a3 * np.degrees(np.arccos(np.clip(np.abs(2 * axy) / np.maximum(2 * a3, 1e-300), 0, 1)))).sum() / a3.sum()),
        "uv_area": np.abs(auv).sum(),
    }


def parcel_figures(V, T, groups):
    """Per parcel fid: area-weighted L2 over its groups, mean slope, flags."""
    acc = defaultdict(lambda: {"area": 0.0, "l2sq": 0.0, "slope": 0.0, "flipped": 0, "mirrored": False,
                               "linf": 0.0})
    for name, g in groups.items():
        fid = int(GROUP_RE.match(name).group(1))
        s = group_stretch(V, T, g["f"])
        a = acc[fid]
        a["area"] += s["area"]
        a["l2sq"] += s["area"] * s["l2sq"]
        a["slope"] += s["area"] * s["slope"]
        a["flipped"] += s["flipped"]
        a["mirrored"] |= s["mirrored"]
        a["linf"] = max(a["linf"], s["linf"])
    out = {}
    for fid, a in acc.items():
        out[fid] = {"l2": math.sqrt(a["l2sq"] / a["area"]), "slope": a["slope"] / a["area"],
                    "flipped": a["flipped"], "mirrored": a["mirrored"], "area": a["area"], "linf": a["linf"]}
    return out


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("flatten")
    res = {}
    for method in ("flatten", "projection"):
        obj, met = d / ("%s.obj" % method), d / ("%s.json" % method)
        p = run("flatten", *INPUTS, "--method", method, "--scale", "fit", "-o", obj, "--metrics", met, "-q")
        assert p.returncode == 0, p.stderr
        res[method] = (obj, met)
    return res


def layer_info():
    ds = ogr.Open(str(SAMPLE / "parcels.gpkg"))
    lyr = ds.GetLayer(0)
    fids = {f.GetFID(): f.GetGeometryRef().GetGeometryCount() for f in lyr}
    ext = lyr.GetExtent()  # minx, maxx, miny, maxy
    return fids, ext


def test_obj_layout_groups_materials(outputs):
    fids, ext = layer_info()
    for method, (obj, _) in outputs.items():
        V, T, groups, mtllib = read_obj(obj)
        assert mtllib and (obj.parent / mtllib).exists()
        mtl = (obj.parent / mtllib).read_text()
        names = set(re.findall(r"^newmtl (\S+)$", mtl, re.M))
        maps = re.findall(r"^map_Kd (.+)$", mtl, re.M)
        assert len(maps) == len(names) and all(Path(m).exists() for m in maps)
        seen = set()
        for name, g in groups.items():
            m = GROUP_RE.match(name)
            assert m, "group %s" % name
            fid = int(m.group(1))
            assert fid in fids, "unknown fid %d" % fid
            seen.add(fid)
            assert g["mtl"] in names
            assert g["f"]
        assert "outside" not in groups
        assert seen == set(fids), "every parcel has a group"
        # v in the working CRS: within the parcels' extent (EPSG:32638 metres)
        assert V[:, 0].min() >= ext[0] - 1 and V[:, 0].max() <= ext[1] + 1
        assert V[:, 1].min() >= ext[2] - 1 and V[:, 1].max() <= ext[3] + 1
        # fit: every vt in [0, 1]
        assert T.min() >= -1e-9 and T.max() <= 1 + 1e-9
    # the same group names whatever the method
    assert set(read_obj(outputs["flatten"][0])[2]) == set(read_obj(outputs["projection"][0])[2])


def test_metrics_json_matches_independent_stretch(outputs):
    for method, (obj, met) in outputs.items():
        V, T, groups, _ = read_obj(obj)
        mine = parcel_figures(V, T, groups)
        js = json.loads(met.read_text())
        assert js["method"] == method
        assert len(js["parcels"]) == len(mine)
        for p in js["parcels"]:
            r = mine[p["fid"]]
            # OBJ text keeps 12 significant digits in vt and 1e-6 m in v
            assert p["l2_stretch"] == pytest.approx(r["l2"], rel=1e-4), p["fid"]
            assert p["surface_area"] == pytest.approx(r["area"], rel=1e-6)
            assert p["flipped"] == r["flipped"]
            assert (p["mirrored"] > 0) == r["mirrored"]
        tot = js["total"]
        w = sum(r["area"] for r in mine.values())
        l2 = math.sqrt(sum(r["area"] * r["l2"] ** 2 for r in mine.values()) / w)
        assert tot["l2_stretch"] == pytest.approx(l2, rel=1e-4)


def test_steepest_quarter_flatten_beats_projection(outputs):
    Vf, Tf, gf, _ = read_obj(outputs["flatten"][0])
    Vp, Tp, gp, _ = read_obj(outputs["projection"][0])
    f = parcel_figures(Vf, Tf, gf)
    p = parcel_figures(Vp, Tp, gp)
    steep = sorted(f, key=lambda k: -f[k]["slope"])[: max(1, len(f) // 4)]
    mf = float(np.mean([f[k]["l2"] for k in steep]))
    mp = float(np.mean([p[k]["l2"] for k in steep]))
    print("steepest quarter (%d parcels, mean slope %.1f deg): flatten L2 %.4f, projection L2 %.4f"
          % (len(steep), np.mean([f[k]["slope"] for k in steep]), mf, mp))
    assert mf <= 1.03
    assert mf < mp
    assert not any(f[k]["mirrored"] for k in f), "no parcel mirrored"
    assert sum(f[k]["flipped"] for k in f) == 0, "no flipped triangle"


def test_north_points_up(outputs):
    """Projection's v is y up to scale; flattening keeps north: per group,
    the correlation between vt v and y is strongly positive."""
    V, T, groups, _ = read_obj(outputs["flatten"][0])
    for name, g in groups.items():
        f = np.array(g["f"])
        if len(f) < 4:
            continue
        y = V[f[:, :, 0]].reshape(-1, 3)[:, 1]
        x = V[f[:, :, 0]].reshape(-1, 3)[:, 0]
        vv = T[f[:, :, 1]].reshape(-1, 2)[:, 1]
        uu = T[f[:, :, 1]].reshape(-1, 2)[:, 0]
        if np.ptp(y) > 1 and np.ptp(x) > 1:
            assert np.corrcoef(y, vv)[0, 1] > 0.9, name
            assert np.corrcoef(x, uu)[0, 1] > 0.9, name


def test_metric_scale(tmp_path):
    obj = tmp_path / "m.obj"
    p = run("flatten", *INPUTS, "--method", "flatten", "--scale", "metric:10", "-o", obj, "-q")
    assert p.returncode == 0, p.stderr
    V, T, groups, _ = read_obj(obj)
    for name, g in groups.items():
        s = group_stretch(V, T, g["f"])
        # one repeat per 10 m of ground: UV area * 100 = surface area
        assert s["uv_area"] * 100 == pytest.approx(s["area"], rel=0.03), name


def test_refine_zero_and_usage_errors(tmp_path):
    p = run("flatten", *INPUTS, "--refine", "0", "--json", "-q")
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    assert js["total"]["mirrored"] == 0
    for bad in (["--method", "bogus"], ["--scale", "metric:0"], ["--scale", "wide"], ["--refine", "-1"],
                ["-o", tmp_path / "x.txt"], ["--nope"]):
        q = run("flatten", *INPUTS, *bad, "-q")
        assert q.returncode == 2, (bad, q.stderr)
        assert q.stderr.startswith("terrascene")
    assert run("flatten", "--help").returncode == 0


def test_azimuth_90_points_east_up(tmp_path):
    """--azimuth 90: texture +v points east, so v follows x (and u follows -y)."""
    obj = tmp_path / "az.obj"
    p = run("flatten", *INPUTS, "--azimuth", "90", "-o", obj, "-q")
    assert p.returncode == 0, p.stderr
    V, T, groups, _ = read_obj(obj)
    checked = 0
    for name, g in groups.items():
        f = np.array(g["f"])
        x = V[f[:, :, 0]].reshape(-1, 3)[:, 0]
        y = V[f[:, :, 0]].reshape(-1, 3)[:, 1]
        uu = T[f[:, :, 1]].reshape(-1, 2)[:, 0]
        vv = T[f[:, :, 1]].reshape(-1, 2)[:, 1]
        if len(f) >= 4 and np.ptp(x) > 1 and np.ptp(y) > 1:
            assert np.corrcoef(x, vv)[0, 1] > 0.9, name
            assert np.corrcoef(y, uu)[0, 1] < -0.9, name
            checked += 1
    assert checked > 0
    q = run("flatten", *INPUTS, "--azimuth-field", "no_such_field", "-q")
    assert q.returncode == 1 and "no_such_field" in q.stderr


# ------------------------------------------------ a steep synthetic scene
def _srs():
    s = osr.SpatialReference()
    s.ImportFromEPSG(32638)
    return s


def _steep_fixture(d):
    """4 x 4 square parcels of 80 m at UTM scale on hills with slopes to
    about 50 degrees; one parcel is a MultiPolygon, one has a hole."""
    X0, Y0 = 446000.0, 3593000.0
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(d / "p.gpkg"))
    lyr = ds.CreateLayer("parcels", _srs(), ogr.wkbMultiPolygon)
    for name in ("corn", "wheat", "barley", "unused"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for j in range(4):
        for i in range(4):
            x, y = X0 + 80 * i, Y0 + 80 * j
            if (i, j) == (1, 1):
                wkt = ("MULTIPOLYGON(((%f %f,%f %f,%f %f,%f %f,%f %f)),((%f %f,%f %f,%f %f,%f %f,%f %f)))"
                       % (x, y, x + 80, y, x + 80, y + 35, x, y + 35, x, y,
                          x, y + 45, x + 80, y + 45, x + 80, y + 80, x, y + 80, x, y + 45))
            elif (i, j) == (2, 2):
                wkt = ("POLYGON((%f %f,%f %f,%f %f,%f %f,%f %f),(%f %f,%f %f,%f %f,%f %f,%f %f))"
                       % (x, y, x + 80, y, x + 80, y + 80, x, y + 80, x, y,
                          x + 30, y + 30, x + 30, y + 50, x + 50, y + 50, x + 50, y + 30, x + 30, y + 30))
            else:
                wkt = "POLYGON((%f %f,%f %f,%f %f,%f %f,%f %f))" % (x, y, x + 80, y, x + 80, y + 80, x, y + 80, x, y)
            f = ogr.Feature(lyr.GetLayerDefn())
            f.SetGeometry(ogr.ForceToMultiPolygon(ogr.CreateGeometryFromWkt(wkt)))
            for k, name in enumerate(("corn", "wheat", "barley", "unused")):
                f.SetField(name, float((i + j + k) % 4))
            lyr.CreateFeature(f)
    ds = None
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(d / "e.gpkg"))
    lyr = ds.CreateLayer("points", _srs(), ogr.wkbPoint25D)
    for yy in np.arange(-10, 331, 6.0):
        for xx in np.arange(-10, 331, 6.0):
            xj, yj = xx + 1.3 * math.sin(0.37 * xx + yy), yy + 1.1 * math.cos(0.29 * yy - xx)
            z = 20 * math.sin(xj / 35.0) * math.cos(yj / 45.0) + 0.6 * xj
            g = ogr.Geometry(ogr.wkbPoint25D)
            g.AddPoint(X0 + xj, Y0 + yj, z)
            f = ogr.Feature(lyr.GetLayerDefn())
            f.SetGeometry(g)
            lyr.CreateFeature(f)
    ds = None
    return ["--parcels", d / "p.gpkg", "--elevation", d / "e.gpkg"]


def test_steep_scene_flatten_vs_projection(tmp_path):
    inputs = _steep_fixture(tmp_path)
    figs = {}
    for method in ("flatten", "projection"):
        obj = tmp_path / ("%s.obj" % method)
        p = run("flatten", *inputs, "--method", method, "-o", obj, "-q")
        assert p.returncode == 0, p.stderr
        V, T, groups, _ = read_obj(obj)
        assert "parcel_6_1" in groups and "parcel_6_2" in groups  # the MultiPolygon (fid 6)
        figs[method] = parcel_figures(V, T, groups)
    f, p = figs["flatten"], figs["projection"]
    steep = sorted(f, key=lambda k: -f[k]["slope"])[:4]
    mf = float(np.mean([f[k]["l2"] for k in steep]))
    mp = float(np.mean([p[k]["l2"] for k in steep]))
    print("steep fixture, steepest quarter (mean slope %.1f deg): flatten L2 %.4f, projection L2 %.4f"
          % (np.mean([f[k]["slope"] for k in steep]), mf, mp))
    assert np.mean([f[k]["slope"] for k in steep]) > 25
    # projection on a plane of slope s stretches by 1/cos s along the slope; with texture
    # area scaled to surface area its L2 is sqrt((1/cos s + cos s) / 2) (1.018 at 40 deg,
    # 1.03 at 45 deg): a visible but modest figure once the TIN follows the terrain
    s_mean = math.radians(np.mean([f[k]["slope"] for k in steep]))
    plane = math.sqrt((1 / math.cos(s_mean) + math.cos(s_mean)) / 2)
    assert mf <= 1.03 and mf < mp and mp > 1.01 and mp > 0.99 * plane
    assert not any(f[k]["mirrored"] for k in f)
    assert sum(f[k]["flipped"] for k in f) == 0
