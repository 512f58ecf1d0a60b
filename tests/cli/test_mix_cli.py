"""CLI tests of mixed-crop strips (`--mix strips`, issue 17 item 4).

Generated land at UTM scale (EPSG:32638, near Hilla): random elevation
points on a gentle (about 2 degree) surface whose hull misses part of the
parcels; a rotated rectangle, a concave U, a square with a hole (each
with two or three crops), and one-crop parcels.  Expected values come
from the inputs (the attribute table's areas, the parcels' own polygons
through OGR, the rectangle's analytic widths), never from an earlier run.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_mix_cli.py
GPL-2.0-or-later.
"""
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
pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene not built")

X0, Y0 = 442000.0, 3598000.0
VEG = ("corn", "wheat", "barley", "unused")
# texture table order (barley first on purpose: strips follow the table, not the fields)
TABLE = (("barley", (40, 60, 220)), ("corn", (220, 40, 40)), ("wheat", (40, 200, 40)),
         ("unused", (120, 100, 80)))


def run(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300)


def rot(pts, deg, cx, cy):
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return [(cx + c * (x - cx) - s * (y - cy), cy + s * (x - cx) + c * (y - cy)) for x, y in pts]


def ring_wkt(pts):
    pts = list(pts) + [pts[0]]
    return "(" + ", ".join(f"{x!r} {y!r}" for x, y in pts) + ")"


# the rectangle: 300 m x 120 m, long side at 30 degrees from the x axis
RECT_L, RECT_W, RECT_DEG = 300.0, 120.0, 30.0
RECT_C = (X0 + 200.0, Y0 + 200.0)


def parcels():
    cx, cy = RECT_C
    rect = rot([(cx - RECT_L / 2, cy - RECT_W / 2), (cx + RECT_L / 2, cy - RECT_W / 2),
                (cx + RECT_L / 2, cy + RECT_W / 2), (cx - RECT_L / 2, cy + RECT_W / 2)], RECT_DEG, cx, cy)
    ux, uy = X0 + 500.0, Y0 + 20.0  # U: 240 wide, 200 tall, notch 80 x 140 from the top
    u = [(ux, uy), (ux + 240, uy), (ux + 240, uy + 200), (ux + 160, uy + 200), (ux + 160, uy + 60),
         (ux + 80, uy + 60), (ux + 80, uy + 200), (ux, uy + 200)]
    u = rot(u, -12.0, ux, uy)
    hx, hy = X0 + 520.0, Y0 + 330.0  # square 200 with a 70 m hole, rotated 8 degrees
    sq = rot([(hx, hy), (hx + 200, hy), (hx + 200, hy + 200), (hx, hy + 200)], 8.0, hx + 100, hy + 100)
    hole = rot([(hx + 50, hy + 90), (hx + 50, hy + 160), (hx + 120, hy + 160), (hx + 120, hy + 90)], 8.0,
               hx + 100, hy + 100)
    one_a = [(X0 + 20, Y0 + 420), (X0 + 180, Y0 + 420), (X0 + 180, Y0 + 560), (X0 + 20, Y0 + 560)]
    # a one-crop neighbour sharing the U's right edge (exactly shared vertices)
    ur = u[1], u[2]
    nb = [ur[0], (ur[0][0] + 90, ur[0][1] + 10), (ur[1][0] + 90, ur[1][1] + 5), ur[1]]
    return [
        (1, f"POLYGON ({ring_wkt(rect)})", {"corn": 5.5, "wheat": 3.0, "barley": 1.5}),
        (2, f"POLYGON ({ring_wkt(u)})", {"corn": 2.0, "wheat": 1.0}),
        (3, f"POLYGON ({ring_wkt(sq)}, {ring_wkt(hole)})", {"wheat": 4.0, "barley": 3.0, "unused": 1.0}),
        (4, f"POLYGON ({ring_wkt(one_a)})", {"wheat": 7.0}),
        (5, f"POLYGON ({ring_wkt(nb)})", {"barley": 2.0, "corn": None}),
    ]


def zf(x, y):
    # about 2 degrees of slope plus gentle waves (metres)
    return 35.0 + 0.035 * (x - X0) + 0.012 * (y - Y0) + 1.5 * math.sin((x - X0) / 90.0) * math.cos((y - Y0) / 70.0)


def write_inputs(d, plist, seed=7):
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    drv = ogr.GetDriverByName("GPKG")
    ds = drv.CreateDataSource(str(d / "parcels.gpkg"))
    lyr = ds.CreateLayer("parcels", srs, ogr.wkbPolygon)
    for v in VEG:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    for fid, wkt, areas in plist:
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetFID(fid)
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        for v in VEG:
            if areas.get(v) is None:
                f.SetFieldNull(v)
            else:
                f.SetField(v, areas[v])
        lyr.CreateFeature(f)
    ds = None
    rng = np.random.default_rng(seed)
    # points over most of the land, the hull misses the parcels' far corners
    pts = np.column_stack([X0 + 30 + rng.random(2500) * 760, Y0 + 40 + rng.random(2500) * 500])
    ds = drv.CreateDataSource(str(d / "elev.gpkg"))
    lyr = ds.CreateLayer("elev", srs, ogr.wkbPoint25D)
    for x, y in pts:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(float(x), float(y), zf(x, y))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    rows = ["id,vegetation,path"]
    for k, (v, rgb) in enumerate(TABLE):
        png = d / f"{v}.png"
        mem = gdal.GetDriverByName("MEM").Create("", 16, 16, 4, gdal.GDT_Byte)
        for b in range(3):
            mem.GetRasterBand(b + 1).Fill(rgb[b])
        mem.GetRasterBand(4).Fill(255)
        gdal.GetDriverByName("PNG").CreateCopy(str(png), mem)
        rows.append(f"{k + 1},{v},{png.name}")
    (d / "textures.csv").write_text("\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def land(tmp_path_factory):
    d = tmp_path_factory.mktemp("mix")
    write_inputs(d, parcels())
    return d


def inputs(d):
    return ["--parcels", d / "parcels.gpkg", "--elevation", d / "elev.gpkg", "--textures", d / "textures.csv", "-q"]


def tin_triangles(path):
    """(fid, vegetation, texture, [(x, y, z) * 3]) per triangle, via OGR."""
    ds = ogr.Open(str(path))
    lyr = ds.GetLayer("tin")
    out = []
    for f in lyr:
        r = f.GetGeometryRef().GetGeometryRef(0)
        out.append((f.GetField("parcel_fid"), f.GetField("vegetation"), f.GetField("texture"),
                    [r.GetPoint(i) for i in range(3)]))
    return out


def plan_area(p):
    (ax, ay, _), (bx, by, _), (cx, cy, _) = p
    return 0.5 * abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


@pytest.fixture(scope="module")
def strips_tin(land):
    out = land / "strips.gpkg"
    r = run("tin", *inputs(land), "--mix", "strips", "-o", out)
    assert r.returncode == 0, r.stderr
    return tin_triangles(out)


def test_strip_areas_are_the_vegetation_shares(land, strips_tin):
    area = defaultdict(float)
    total = defaultdict(float)
    for fid, veg, _, p in strips_tin:
        if fid is None:
            continue
        a = plan_area(p)
        area[(fid, veg)] += a
        total[fid] += a
    ds = ogr.Open(str(land / "parcels.gpkg"))
    seen = 0
    for f in ds.GetLayer(0):
        fid = f.GetFID()
        # the parcel's own polygon (OGR) against the triangles tagged with it
        assert total[fid] == pytest.approx(f.GetGeometryRef().GetArea(), rel=1e-9)
        vals = {v: f.GetField(v) for v in VEG if f.GetField(v) is not None and f.GetField(v) > 0}
        if len(vals) < 2:
            continue
        s = sum(vals.values())
        for v, a in vals.items():
            share = a / s
            got = area[(fid, v)] / total[fid]
            assert abs(got / share - 1) <= 0.005, (fid, v, share, got)
            seen += 1
        # no other type in the parcel
        assert {v for (q, v) in area if q == fid} == set(vals)
    assert seen == 3 + 2 + 3


def test_every_strip_has_its_crops_texture(land, strips_tin):
    rows = {}
    for line in (land / "textures.csv").read_text().splitlines()[1:]:
        _, veg, path = line.split(",")
        rows[veg] = os.path.realpath(land / path)
    n = 0
    for fid, veg, tex, _ in strips_tin:
        if fid is None:
            assert veg is None
            assert os.path.realpath(tex) == rows["unused"]
            continue
        assert veg in rows
        assert os.path.realpath(tex) == rows[veg], (fid, veg, tex)
        n += 1
    assert n > 100


def test_rectangle_strips_run_along_the_long_side_in_table_order(strips_tin):
    # analytic: strips are bands parallel to the long side (30 degrees), of
    # widths share x 120 m, in texture-table order (barley, corn, wheat)
    a = math.radians(RECT_DEG)
    nx, ny = -math.sin(a), math.cos(a)  # normal of the long side
    cx, cy = RECT_C
    band = defaultdict(lambda: [math.inf, -math.inf])
    for fid, veg, _, p in strips_tin:
        if fid != 1:
            continue
        for x, y, _ in p:
            w = (x - cx) * nx + (y - cy) * ny
            band[veg][0] = min(band[veg][0], w)
            band[veg][1] = max(band[veg][1], w)
    shares = {"corn": 5.5 / 10, "wheat": 3.0 / 10, "barley": 1.5 / 10}
    for v, s in shares.items():
        assert band[v][1] - band[v][0] == pytest.approx(s * RECT_W, abs=1e-6), v
    # the bearing is 60 degrees (clockwise from north); the strips follow
    # one another to its left, i.e. along (nx, ny), in table order
    order = sorted(band, key=lambda v: band[v][0])
    assert order == ["barley", "corn", "wheat"]
    assert band["barley"][0] == pytest.approx(-RECT_W / 2, abs=1e-6)


def test_one_crop_parcels_are_unchanged(land, strips_tin):
    out = land / "dominant.gpkg"
    r = run("tin", *inputs(land), "-o", out)
    assert r.returncode == 0, r.stderr
    dom = tin_triangles(out)
    # fid 4 touches no mixed parcel: the same triangles, x and y bit for bit;
    # Z too, except at its corners outside the points' coverage, whose Z is
    # the harmonic fill: one smooth solve over all extrapolated vertices, so
    # the strips' new vertices elsewhere move it by below a centimetre
    a = sorted(tuple(map(tuple, p)) for fid, _, _, p in dom if fid == 4)
    b = sorted(tuple(map(tuple, p)) for fid, _, _, p in strips_tin if fid == 4)
    assert a and len(a) == len(b)
    same_z = 0
    for ta, tb in zip(a, b):
        for pa, pb in zip(ta, tb):
            assert pa[:2] == pb[:2]
            assert abs(pa[2] - pb[2]) < 1e-2
            same_z += pa[2] == pb[2]
    assert same_z >= 0.9 * 3 * len(a)
    # its texture and type are the dominant (only) one's
    assert {(v, os.path.basename(t)) for fid, v, t, _ in strips_tin if fid == 4} == {("wheat", "wheat.png")}
    # dominant mode: one type per parcel, the largest area's
    dom_veg = defaultdict(set)
    for fid, v, _, _ in dom:
        dom_veg[fid].add(v)
    assert dom_veg[1] == {"corn"} and dom_veg[3] == {"wheat"} and dom_veg[5] == {"barley"}


def test_only_one_crop_parcels_give_identical_files(tmp_path):
    pl = [(fid, wkt, {"wheat": 1.0}) for fid, wkt, _ in parcels()]
    write_inputs(tmp_path, pl, seed=11)
    outs = []
    for mode in ("dominant", "strips"):
        o = tmp_path / f"{mode}.obj"
        r = run("tin", *inputs(tmp_path), "--mix", mode, "-o", o)
        assert r.returncode == 0, r.stderr
        outs.append(o.read_bytes())
    assert outs[0] == outs[1]


def test_render_shows_each_crop_in_its_share(land):
    # top-down, unlit, one flat colour per crop: the pixels of the rectangle
    # parcel (id buffer) split by colour in the vegetation shares
    w = h = 600
    img, ids = land / "mix.png", land / "mix.i64"
    r = run("render", *inputs(land), "--mix", "strips", "--ortho", "--shade", "unlit", "--width", w,
            "--height", h, "--ids", ids, "-o", img)
    assert r.returncode == 0, r.stderr
    fid = np.fromfile(ids, dtype="<i8").reshape(h, w)
    ds = gdal.Open(str(img))
    rgb = np.stack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(3)], axis=-1).astype(int)
    colours = dict(TABLE)
    mask = fid == 1
    n = mask.sum()
    assert n > 5000
    for v, s in {"corn": 0.55, "wheat": 0.30, "barley": 0.15}.items():
        c = np.array(colours[v])
        near = (np.abs(rgb[mask] - c).max(axis=1) <= 30).sum()
        assert near / n == pytest.approx(s, abs=0.02), v


def test_scene_file_keeps_the_strips(land):
    """build --mix strips, then render --scene: the same image, ids and
    depth as render --mix strips from the inputs (the scene file carries each
    triangle's strip), and unlike the dominant-crop render."""
    common = ["--ortho", "--shade", "unlit", "--width", 320, "--height", 240]
    scene = land / "mix_scene.gpkg"
    r = run("build", *inputs(land), "--mix", "strips", "-o", scene)
    assert r.returncode == 0, r.stderr
    outs = {}
    for name, args in (("direct", [*inputs(land), "--mix", "strips"]),
                       ("scene", ["--scene", scene, "-q"]),
                       ("dominant", inputs(land))):
        img, ids = land / f"sc_{name}.png", land / f"sc_{name}.i64"
        r = run("render", *args, *common, "--ids", ids, "-o", img)
        assert r.returncode == 0, r.stderr
        ds = gdal.Open(str(img))
        outs[name] = (ds.ReadAsArray(), np.fromfile(ids, dtype="<i8"))
    assert np.array_equal(outs["scene"][0], outs["direct"][0])
    assert np.array_equal(outs["scene"][1], outs["direct"][1])
    assert not np.array_equal(outs["dominant"][0], outs["direct"][0])


def _glb_json(path):
    import json
    import struct
    data = Path(path).read_bytes()
    magic, _version, _length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    clen, ctype = struct.unpack_from("<II", data, 12)
    assert ctype == 0x4E4F534A  # JSON
    return json.loads(data[20:20 + clen])


def test_export_strips_are_primitives_with_their_crop(land, strips_tin):
    """export --mix strips: a mixed parcel's node has one primitive per strip
    (and part), with its crop's material and extras; per parcel and crop the
    triangle count is the TIN's (tin -o X.gpkg --mix strips, read by OGR)."""
    out = land / "mix.glb"
    r = run("export", *inputs(land), "--mix", "strips", "-o", out)
    assert r.returncode == 0, r.stderr
    g = _glb_json(out)
    want = defaultdict(int)
    for fid, veg, _, _p in strips_tin:
        if fid is not None:
            want[(fid, veg)] += 1
    got = defaultdict(int)
    mixed = set()
    for node in g["nodes"]:
        if not node.get("name", "").startswith("parcel_"):
            continue
        fid = node["extras"]["fid"]
        for prim in g["meshes"][node["mesh"]]["primitives"]:
            veg = prim.get("extras", {}).get("strip_vegetation")
            if veg is None:
                continue
            mixed.add(fid)
            mat = g["materials"][prim["material"]]["name"]
            assert veg in mat, (fid, veg, mat)
            got[(fid, veg)] += g["accessors"][prim["indices"]]["count"] // 3
    assert mixed, "no strip primitive"
    for fid in mixed:
        for key in [k for k in want if k[0] == fid]:
            assert got[key] == want[key], key
    # without --mix strips: no strip primitive at all
    r = run("export", *inputs(land), "-o", land / "dom.glb")
    assert r.returncode == 0, r.stderr
    g = _glb_json(land / "dom.glb")
    assert not any("extras" in p for m in g["meshes"] for p in m["primitives"])


def test_bad_mix_value_is_named(land):
    for cmd in ("tin", "render", "flatten"):
        r = run(cmd, *inputs(land), "--mix", "stripes", "-o", land / ("x.gpkg" if cmd == "tin" else "x.png"))
        assert r.returncode == 2
        assert "--mix" in r.stderr and "stripes" in r.stderr


def test_gpkg_rows_keep_gdal_metadata_and_triggers(land, strips_tin):
    # the rows go in through SQLite prepared statements (issue 12 item 8):
    # what GDAL would record must still be there, checked independently of
    # GDAL's cache (sqlite3) and through GDAL after an edit
    import shutil
    import sqlite3
    path = land / "meta.gpkg"
    shutil.copy(land / "strips.gpkg", path)
    xs = [q[0] for _, _, _, p in strips_tin for q in p]
    ys = [q[1] for _, _, _, p in strips_tin for q in p]
    db = sqlite3.connect(str(path))
    n = db.execute("SELECT count(*) FROM tin").fetchone()[0]
    assert n == len(strips_tin)
    assert db.execute("SELECT feature_count FROM gpkg_ogr_contents WHERE table_name = 'tin'").fetchone()[0] == n
    ext = db.execute("SELECT min_x, min_y, max_x, max_y FROM gpkg_contents WHERE table_name = 'tin'").fetchone()
    assert ext == (min(xs), min(ys), max(xs), max(ys))
    trig = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'trigger' AND tbl_name = 'tin'")}
    assert any(t.startswith("rtree_tin_") for t in trig)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()
    # an edit through GDAL afterwards: the count and the R-tree follow it
    ds = ogr.Open(str(path), 1)
    lyr = ds.GetLayer("tin")
    f = ogr.Feature(lyr.GetLayerDefn())
    f.SetGeometry(ogr.CreateGeometryFromWkt("POLYGON Z ((0 0 1, 1 0 1, 0 1 1, 0 0 1))"))
    lyr.CreateFeature(f)
    ds = None
    ds = ogr.Open(str(path))
    lyr = ds.GetLayer("tin")
    assert lyr.GetFeatureCount() == n + 1
    lyr.SetSpatialFilterRect(-1, -1, 2, 2)
    assert lyr.GetFeatureCount() == 1
    ds = None


def test_strips_on_a_dem(land):
    # the DEM path rebuilds the TIN until every cell is within tolerance:
    # the strips' chords go in every round
    dem = land / "dem.tif"
    if not dem.exists():
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(32638)
        nx, ny, cs = 170, 130, 5.0
        ds = gdal.GetDriverByName("GTiff").Create(str(dem), nx, ny, 1, gdal.GDT_Float32)
        ds.SetGeoTransform((X0 - 25, cs, 0, Y0 + 625, 0, -cs))
        ds.SetProjection(srs.ExportToWkt())
        xs = X0 - 25 + cs * (np.arange(nx) + 0.5)
        ys = Y0 + 625 - cs * (np.arange(ny) + 0.5)
        z = np.array([[zf(x, y) for x in xs] for y in ys], dtype=np.float32)
        ds.GetRasterBand(1).WriteArray(z)
        ds = None
    out = land / "dem_strips.gpkg"
    r = run("tin", "--parcels", land / "parcels.gpkg", "--elevation", dem, "--textures", land / "textures.csv",
            "-q", "--mix", "strips", "-o", out)
    assert r.returncode == 0, r.stderr
    area = defaultdict(float)
    total = defaultdict(float)
    for fid, veg, _, p in tin_triangles(out):
        if fid is not None:
            area[(fid, veg)] += plan_area(p)
            total[fid] += plan_area(p)
    for fid, _, vals in parcels():
        vals = {v: a for v, a in vals.items() if a}
        if len(vals) < 2:
            continue
        s = sum(vals.values())
        for v, a in vals.items():
            assert abs(area[(fid, v)] / total[fid] / (a / s) - 1) <= 0.005, (fid, v)
