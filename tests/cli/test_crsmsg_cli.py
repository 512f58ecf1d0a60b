"""CLI tests of the working-CRS rule, transparent textures and user messages
(issue 12 items 5, 6, 9; issue 18's GeoJSON and --azimuth-field messages).

Fixtures are written here with osgeo.ogr / gdal (GeoPackage, Shapefile,
GeoJSON, an RGBA PNG); expected values come from closed formulas (Web
Mercator's scale factors on the WGS 84 ellipsoid), from osr transforms, or
from QGIS 3.22 itself (qgis.core), never from an earlier run of terrascene.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_crsmsg_cli.py
GPL-2.0-or-later.
"""
import json
import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
VEG = ["corn", "wheat", "barley", "unused"]
# internal function names (module prefix + underscore) must never reach users
INTERNAL = re.compile(r"\b(io|tin|mds|fmm|arap|bvh|shade|select|scene|flat|tex|rc|cli|obj)_[a-z_]+\b")

WGS84_A = 6378137.0
WGS84_F = 1 / 298.257223563


def run(*args, **kw):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True,
                          timeout=300, **kw)


def srs(epsg):
    s = osr.SpatialReference()
    s.ImportFromEPSG(epsg)
    s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return s


def to_crs(epsg, lon, lat):
    t = osr.CoordinateTransformation(srs(4326), srs(epsg))
    x, y, _ = t.TransformPoint(lon, lat)
    return x, y


def square(x, y, s):
    return f"POLYGON(({x} {y},{x+s} {y},{x+s} {y+s},{x} {y+s},{x} {y}))"


def make_parcels(path, driver, polys, epsg, values=None):
    """polys: WKT list; values: list of dicts of the VEG fields (default corn)."""
    drv = ogr.GetDriverByName(driver)
    ds = drv.CreateDataSource(str(path))
    lyr = ds.CreateLayer(Path(path).stem, srs(epsg) if epsg else None, ogr.wkbPolygon)
    for v in VEG:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    lyr.CreateField(ogr.FieldDefn("az", ogr.OFTReal))
    for k, wkt in enumerate(polys):
        f = ogr.Feature(lyr.GetLayerDefn())
        vals = (values[k] if values else None) or {"corn": 100.0, "wheat": 0.0, "barley": 0.0,
                                                  "unused": 0.0}
        for name, val in vals.items():
            f.SetField(name, val)
        f.SetField("az", -30.0 + 10 * k)
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        lyr.CreateFeature(f)
    ds = None
    return path


def make_points(path, pts, epsg):
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer("pts", srs(epsg), ogr.wkbPoint25D)
    for x, y, z in pts:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(x, y, z)
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    return path


def write_png(path, rgba):
    h, w, c = rgba.shape
    mem = gdal.GetDriverByName("MEM").Create("", w, h, c, gdal.GDT_Byte)
    for b in range(c):
        mem.GetRasterBand(b + 1).WriteArray(rgba[:, :, b])
    gdal.GetDriverByName("PNG").CreateCopy(str(path), mem)


def make_table(folder, rows):
    """rows: (vegetation, file name); a CSV texture table beside the images."""
    p = Path(folder) / "textures.csv"
    with open(p, "w") as f:
        f.write("id,vegetation,path\n")
        for k, (veg, name) in enumerate(rows):
            f.write(f"{k + 1},{veg},{name}\n")
    return p


def opaque_png(path, colour=(90, 160, 60)):
    a = np.zeros((32, 32, 4), np.uint8)
    a[:, :, :3] = colour
    a[:, :, 3] = 255
    write_png(path, a)
    return path


def web_mercator_hk(lat):
    """Web Mercator's scale factors on the WGS 84 ellipsoid (closed form):
    along the parallel k = sqrt(1 - e2 sin^2) / cos, along the meridian
    h = (1 - e2 sin^2)^1.5 / ((1 - e2) cos)."""
    e2 = WGS84_F * (2 - WGS84_F)
    phi = math.radians(lat)
    w = 1 - e2 * math.sin(phi) ** 2
    return w ** 1.5 / ((1 - e2) * math.cos(phi)), math.sqrt(w) / math.cos(phi)


def no_internal_names(text):
    m = INTERNAL.search(text)
    assert m is None, f"internal name {m.group(0)!r} in: {text}"


# ------------------------------------------------------------------ CRS
LON, LAT = -4.5, 36.6  # southern Spain: UTM zone 30N (EPSG:32630)


def utm_parcels(tmp_path, epsg=32630, driver="GPKG", name="parcels.gpkg"):
    x, y = to_crs(epsg, LON, LAT)
    polys = [square(x + 200 * i, y, 200) for i in range(3)]
    return make_parcels(tmp_path / name, driver, polys, epsg)


def test_explicit_web_mercator_crs_is_refused_with_its_scale_factors(tmp_path):
    p = utm_parcels(tmp_path)
    r = run("info", "--json", "--parcels", p, "--crs", "EPSG:3857")
    assert r.returncode != 0 and r.stdout == ""
    h, k = web_mercator_hk(LAT)  # the centre is within 300 m of LAT: 4 decimals hold
    err = r.stderr
    assert "EPSG:3857" in err, err
    assert f"{k:.4f}" in err and f"{h:.4f}" in err, (h, k, err)
    assert "EPSG:32630" in err, err  # the CRS to use instead
    no_internal_names(err)
    # a metric --crs for the area is taken as given
    r = run("info", "--json", "--parcels", p, "--crs", "EPSG:25830")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["crs"] == "EPSG:25830" and out["crs_choice"] == "option"


def test_parcels_stored_in_web_mercator_get_the_utm_zone(tmp_path):
    p = utm_parcels(tmp_path, epsg=3857)
    r = run("info", "--json", "--parcels", p)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["crs"] == "EPSG:32630"
    assert out["parcels_crs"] == "EPSG:3857"
    assert out["crs_choice"] == "utm" and out["crs_reason"] == "scale error"
    h, k = web_mercator_hk(out["centre_lonlat"][1])
    assert out["parcels_crs_scale_factor"] == pytest.approx(h, abs=1e-6)
    assert abs(out["crs_scale_factor"] - 1) < 0.005
    assert out["crs_max_scale_error"] == 0.005
    assert "EPSG:3857" in r.stderr and "EPSG:32630" in r.stderr, r.stderr  # the warning
    # the extent is the parcels' own, transformed independently with osr
    ds = ogr.Open(str(p))
    lyr = ds.GetLayer(0)
    t = osr.CoordinateTransformation(srs(3857), srs(32630))
    xs, ys = [], []
    for f in lyr:
        ring = f.GetGeometryRef().GetGeometryRef(0)
        for i in range(ring.GetPointCount()):
            x, y, _ = t.TransformPoint(ring.GetX(i), ring.GetY(i))
            xs.append(x)
            ys.append(y)
    assert out["extent"] == pytest.approx([min(xs), min(ys), max(xs), max(ys)], abs=1e-3)


def test_parcels_in_their_utm_zone_are_kept(tmp_path):
    p = utm_parcels(tmp_path)
    r = run("info", "--json", "--parcels", p)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["crs"] == "EPSG:32630" and out["crs_choice"] == "parcels"
    assert out["crs_reason"] == ""
    assert "warning" not in r.stderr


def test_geojson_in_metres_without_crs_says_so_and_takes_assume_crs(tmp_path):
    # A GeoJSON written without a "crs" member, coordinates in UTM 38N metres
    x0, y0 = 445950.0, 3590000.0
    feats = []
    for i in range(2):
        ring = [[x0 + 100 * i, y0], [x0 + 100 * i + 100, y0], [x0 + 100 * i + 100, y0 + 100],
                [x0 + 100 * i, y0 + 100], [x0 + 100 * i, y0]]
        feats.append({"type": "Feature", "properties": {"corn": 1, "wheat": 0, "barley": 0,
                                                        "unused": 0},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
    p = tmp_path / "metres.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    r = run("info", "--json", "--parcels", p)
    assert r.returncode != 0 and r.stdout == ""
    err = r.stderr
    for needle in ("metres.geojson", "EPSG:4326", "GeoJSON", "--assume-crs", "445950"):
        assert needle in err, (needle, err)
    assert err.count("\n") == 1, err  # one line
    no_internal_names(err)
    r = run("info", "--json", "--parcels", p, "--assume-crs", "EPSG:32638")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["crs"] == "EPSG:32638"
    assert out["extent"] == pytest.approx([x0, y0, x0 + 200, y0 + 100], abs=1e-6)


def test_geojson_in_degrees_ignores_assume_crs(tmp_path):
    # A real lon/lat GeoJSON keeps its CRS even when --assume-crs is given
    # (for other layers): it goes to its UTM zone, not read as metres.
    p = tmp_path / "deg.geojson"
    ring = [[44.40, 32.46], [44.41, 32.46], [44.41, 32.47], [44.40, 32.47], [44.40, 32.46]]
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"corn": 1, "wheat": 0, "barley": 0, "unused": 0},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}))
    r = run("info", "--json", "--parcels", p, "--assume-crs", "EPSG:32638")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["crs"] == "EPSG:32638" and out["crs_reason"] == "geographic"
    xy = [to_crs(32638, lon, lat) for lon, lat in ring]
    assert out["extent"] == pytest.approx([min(q[0] for q in xy), min(q[1] for q in xy),
                                           max(q[0] for q in xy), max(q[1] for q in xy)],
                                          abs=1e-3)


# ------------------------------------------------------------ textures
def flat_scene(tmp_path):
    """Three 100 m parcels on gentle (1.5 %) land in UTM 38N, points around."""
    x0, y0 = 446000.0, 3593000.0
    polys = [square(x0 + 100 * i, y0, 100) for i in range(3)]
    parcels = make_parcels(tmp_path / "parcels.gpkg", "GPKG", polys, 32638)
    rng = np.random.default_rng(12)
    pts = [(x, y, 30 + 0.015 * (x - x0) + 0.005 * (y - y0))
           for x, y in zip(rng.uniform(x0 - 60, x0 + 360, 400), rng.uniform(y0 - 60, y0 + 160, 400))]
    elev = make_points(tmp_path / "elev.gpkg", pts, 32638)
    return parcels, elev


def render_ortho(tmp_path, parcels, elev, table, tag):
    out, ids = tmp_path / f"{tag}.tif", tmp_path / f"{tag}.i64"
    r = run("render", "--parcels", parcels, "--elevation", elev, "--textures", table, "--quiet",
            "--ortho", "--width", 300, "--spp", 1, "-o", out, "--ids", ids)
    assert r.returncode == 0, r.stderr
    ds = gdal.Open(str(out))
    img = np.stack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(3)], axis=2)
    fid = np.fromfile(ids, "<i8").reshape(img.shape[:2])
    return img.astype(int), fid, r.stderr


def rgba_texture(alpha_black):
    """256^2 green texture with 16x16-texel blocks of RGB black; those blocks
    (41 % of the texels) have alpha 0 when alpha_black, else 255."""
    rng = np.random.default_rng(7)
    a = np.zeros((256, 256, 4), np.uint8)
    a[:, :, 0], a[:, :, 1], a[:, :, 2] = 70, 150, 50
    a[:, :, 3] = 255
    blocks = rng.permutation(256)[:105]  # 105 of 256 blocks = 41.0 %
    for b in blocks:
        by, bx = divmod(int(b), 16)
        a[by * 16:(by + 1) * 16, bx * 16:(bx + 1) * 16, :3] = 0
        a[by * 16:(by + 1) * 16, bx * 16:(bx + 1) * 16, 3] = 0 if alpha_black else 255
    return a


def test_transparent_texture_renders_ground_not_black(tmp_path):
    parcels, elev = flat_scene(tmp_path)
    tex = rgba_texture(alpha_black=True)
    assert abs((tex[:, :, 3] == 0).mean() - 0.41) < 0.005
    write_png(tmp_path / "rgba.png", tex)
    opaque_png(tmp_path / "other.png")
    table = make_table(tmp_path, [("corn", "rgba.png"), ("wheat", "other.png"),
                                  ("barley", "other.png"), ("unused", "other.png")])
    img, fid, err = render_ortho(tmp_path, parcels, elev, table, "alpha")
    inside = fid >= 0
    assert inside.mean() > 0.3
    dark = (img.max(axis=2) < 60) & inside
    assert dark.sum() == 0, f"{dark.sum()} black pixels of {inside.sum()} in the parcels"
    # the transparent blocks show the ground (earth tones: red > blue), not green
    earth = inside & (img[:, :, 0] > img[:, :, 2] + 10) & (img[:, :, 0] > img[:, :, 1] - 5)
    assert earth.mean() / inside.mean() > 0.2
    # one warning line naming the file and the share of transparent pixels
    lines = [l for l in err.splitlines() if "transparent" in l]
    assert len(lines) == 1 and "rgba.png" in lines[0] and "41.0 %" in lines[0], err

    # control: the same RGB with alpha 255 shows its black blocks (the test
    # can fail), and gives no warning
    write_png(tmp_path / "rgba.png", rgba_texture(alpha_black=False))
    img2, fid2, err2 = render_ortho(tmp_path, parcels, elev, table, "opaque")
    dark2 = (img2.max(axis=2) < 60) & (fid2 >= 0)
    assert dark2.sum() > 0.2 * (fid2 >= 0).sum()
    assert "transparent" not in err2


def test_select_warns_about_transparent_texture(tmp_path):
    parcels, _ = flat_scene(tmp_path)
    a = np.zeros((8, 8, 4), np.uint8)
    a[:, :, 3] = 255
    a[:4, :, 3] = 0  # 50 % transparent
    write_png(tmp_path / "half.png", a)
    table = make_table(tmp_path, [("corn", "half.png"), ("wheat", "half.png"),
                                  ("barley", "half.png"), ("unused", "half.png")])
    # a table naming one image on several rows: a warning per row read
    r = run("select", "--json", "--parcels", parcels, "--textures", table)
    assert r.returncode == 0, r.stderr
    lines = [l for l in r.stderr.splitlines() if "transparent" in l]
    assert lines and all("half.png" in l and "50.0 %" in l for l in lines), r.stderr


# ------------------------------------------------------------ messages
def test_unused_type_without_row_is_named_once(tmp_path):
    parcels = make_parcels(tmp_path / "p.gpkg", "GPKG", [square(446000, 3593000, 100),
                                                         square(446100, 3593000, 100)], 32638,
                           values=[{"corn": 1.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0},
                                   {"corn": 0.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0}])
    opaque_png(tmp_path / "c.png")
    table = make_table(tmp_path, [("corn", "c.png"), ("wheat", "c.png"), ("barley", "c.png")])
    r = run("select", "--json", "--parcels", parcels, "--textures", table)
    assert r.returncode != 0
    assert r.stderr.count("'unused'") == 1, r.stderr
    assert "zero or NULL" in r.stderr
    no_internal_names(r.stderr)


@pytest.mark.parametrize("opt,val,needles", [
    ("--width", 40000, ["--width", "32768", "40000"]),
    ("--height", 0, ["--height", "32768"]),
    ("--width", 12.5, ["--width", "32768"]),
    ("--spp", 3, ["--spp", "1, 4, 9 or 16"]),
    ("--threads", 5000, ["--threads", "1024"]),
])
def test_render_size_limits_are_named(tmp_path, opt, val, needles):
    r = run("render", "--mesh", tmp_path / "none.obj", "-o", tmp_path / "x.png", opt, val)
    assert r.returncode == 2
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


def test_select_reads_a_layer_without_crs(tmp_path):
    polys = [square(1000 + 100 * i, 2000, 100) for i in range(3)]
    vals = [{"corn": 5.0, "wheat": 1.0, "barley": 0.0, "unused": 0.0},
            {"corn": 1.0, "wheat": 7.0, "barley": 0.0, "unused": 0.0},
            {"corn": 0.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0}]
    p = make_parcels(tmp_path / "nocrs.shp", "ESRI Shapefile", polys, None, vals)
    assert not (tmp_path / "nocrs.prj").exists()
    for v in ("c", "w", "b", "u"):
        opaque_png(tmp_path / f"{v}.png")
    table = make_table(tmp_path, [("corn", "c.png"), ("wheat", "w.png"), ("barley", "b.png"),
                                  ("unused", "u.png")])
    r = run("select", "--json", "--parcels", p, "--textures", table)
    assert r.returncode == 0, r.stderr
    got = {q["fid"]: (q["vegetation"], Path(q["texture"]).name) for q in json.loads(r.stdout)["parcels"]}
    assert got == {0: ("corn", "c.png"), 1: ("wheat", "w.png"), 2: ("unused", "u.png")}
    # commands that use the geometry still need a CRS
    r = run("info", "--json", "--parcels", p)
    assert r.returncode != 0 and "--assume-crs" in r.stderr


def test_azimuth_field_message_names_the_option(tmp_path):
    parcels, elev = flat_scene(tmp_path)
    r = run("flatten", "--parcels", parcels, "--elevation", elev, "--quiet",
            "--azimuth-field", "nope", "-o", tmp_path / "f.obj")
    assert r.returncode != 0
    assert "--azimuth-field" in r.stderr and "'nope'" in r.stderr, r.stderr
    assert "vegetation" not in r.stderr, r.stderr
    no_internal_names(r.stderr)
    # negative azimuths (degrees) are values, not "negative areas"
    r = run("flatten", "--parcels", parcels, "--elevation", elev, "--quiet",
            "--azimuth-field", "az", "-o", tmp_path / "f.obj")
    assert r.returncode == 0, r.stderr


def qgis_feature_ids(path):
    """Feature ids as QGIS 3.22 numbers them ($id), in layer order."""
    code = ("import sys\n"
            "from qgis.core import QgsApplication, QgsVectorLayer\n"
            "app = QgsApplication([], False); app.initQgis()\n"
            "vl = QgsVectorLayer(sys.argv[1], 'p', 'ogr')\n"
            "print(','.join(str(f.id()) for f in vl.getFeatures()))\n")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    r = subprocess.run(["/usr/bin/python3", "-c", code, str(path)], capture_output=True,
                       text=True, env=env, timeout=120)
    if r.returncode != 0 or not r.stdout.strip():
        pytest.skip(f"QGIS not usable here: {r.stderr[-300:]}")
    return [int(v) for v in r.stdout.strip().splitlines()[-1].split(",")]


@pytest.mark.parametrize("name,driver", [("p.shp", "ESRI Shapefile"), ("p.geojson", "GeoJSON"),
                                         ("p.gpkg", "GPKG")])
def test_fids_in_messages_are_the_ones_qgis_shows(tmp_path, name, driver):
    polys = [square(446000 + 100 * i, 3593000, 100) for i in range(3)]
    vals = [None, None, {"corn": -5.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0}]
    p = make_parcels(tmp_path / name, driver, polys, 32638, vals)
    ids = qgis_feature_ids(p)
    bad = ids[2]  # QGIS's id of the third feature, the one with the negative area
    r = run("info", "--json", "--parcels", p)
    assert r.returncode != 0
    assert f"fid {bad}:" in r.stderr, r.stderr
    if ids[0] == 0:
        # a layer that counts from 0 says how its fids map to table rows
        assert "counts them from 0" in r.stderr and "row N+1" in r.stderr, r.stderr
    else:
        assert "row N+1" not in r.stderr, r.stderr
    no_internal_names(r.stderr)


def test_no_internal_names_in_crs_messages(tmp_path):
    p = utm_parcels(tmp_path)
    for args in (["--crs", "EPSG:999999"], ["--crs", "EPSG:4326"], ["--crs", "EPSG:3857"],
                 ["--assume-crs", "nonsense"]):
        r = run("info", "--json", "--parcels", p, *args)
        assert r.returncode != 0, args
        no_internal_names(r.stderr)


def test_no_user_facing_message_starts_with_an_internal_name():
    """Every status message a user can meet (input, numeric, I/O, CRS, out of
    memory, cancelled; not misuse / internal, which are programmer errors and
    may name the public function misused) names the stage in words, never an
    internal function such as io_crs_utm_for or mds_classical."""
    pat = re.compile(r'trs_err\s*\(\s*[\w\->]+\s*,\s*(TRS_ERR_\w+)\s*,\s*"([A-Za-z][\w]*_[\w]+):')
    found = []
    for d in ("core/src", "core/cli"):
        for f in sorted((ROOT / d).iterdir()):
            if f.suffix not in (".c", ".cpp"):
                continue
            text = f.read_text()
            for m in pat.finditer(text):
                if m.group(1) in ("TRS_ERR_MISUSE", "TRS_ERR_INTERNAL"):
                    continue
                if m.group(2).startswith("trs_"):
                    continue  # a public function's name, documented in the header
                found.append(f"{f.name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(2)}")
    assert not found, "\n".join(found)


def test_elevation_geojson_in_metres_says_so_and_takes_assume_crs(tmp_path):
    parcels = make_parcels(tmp_path / "p.gpkg", "GPKG", [square(446000, 3593000, 100)], 32638)
    rng = np.random.default_rng(3)
    feats = [{"type": "Feature", "properties": {},
              "geometry": {"type": "Point", "coordinates": [float(x), float(y), 30.0]}}
             for x, y in zip(rng.uniform(445950, 446150, 50), rng.uniform(3592950, 3593150, 50))]
    e = tmp_path / "pts.geojson"
    e.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    r = run("info", "--json", "--parcels", parcels, "--elevation", e)
    assert r.returncode != 0 and r.stdout == ""
    for needle in ("pts.geojson", "EPSG:4326", "GeoJSON", "--assume-crs"):
        assert needle in r.stderr, (needle, r.stderr)
    no_internal_names(r.stderr)
    r = run("info", "--json", "--parcels", parcels, "--elevation", e, "--assume-crs", "EPSG:32638")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["points"] == 50
