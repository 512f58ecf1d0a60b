"""Issue 17 (scene files, many views, print-size stills, mixed-crop strips)
tried on messy real-land-like data, as a demanding GIS analyst would.

The data (tests/tools/realland.py): parcels in Web Mercator in a GeoPackage
whose folder, file and layer names hold spaces and non-ASCII letters; a
1.2 x 0.9 km parcel beside 27 small ones, a MultiPolygon, a hole, a concave
L; five vegetation fields with zeros, an all-zero row, NULLs, one crop, five
equal crops, a 0.2 % share; a stale Texture_image field on one dataset and
none on the other; survey points in UTM 38N whose hull misses a parcel
corner, or a DEM in EPSG:4326 with a nodata hole; RGB and RGBA textures.

Expected values come from the inputs or an independent tool: render from
the inputs (it rebuilds everything) for the scene file's images, OGR/PROJ
(osgeo) for coordinates and areas, the Khronos glTF Validator for GLBs,
Pillow for GIF frames and PNG pixels, hashlib/sqlite3 for the file's bytes.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_scene_realland.py
GPL-2.0-or-later.
"""
import json
import math
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "tools"))
import realland  # noqa: E402
from gltf_check import validate  # noqa: E402

gdal.UseExceptions()
ogr.UseExceptions()

BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene not built")


def run(*args, ok=True, timeout=300):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if ok:
        assert r.returncode == 0, r.stderr
    return r


def errors(r):
    """stderr without the expected warnings about transparent texels and Web Mercator."""
    return "\n".join(l for l in r.stderr.splitlines()
                     if "transparent pixels" not in l and "is not metric at their centre" not in l)


@pytest.fixture(scope="module")
def pts_land(tmp_path_factory):
    """Survey points, a stale Texture_image field; scenes built with both mixes."""
    d, inputs = realland.make(tmp_path_factory.mktemp("pts"), texture_field=True)
    for mix in ("dominant", "strips"):
        run("build", *inputs, "--mix", mix, "-o", d / ("scène %s.gpkg" % mix))
    return d, inputs


@pytest.fixture(scope="module")
def dem_land(tmp_path_factory):
    """A DEM in degrees with a nodata hole, no Texture_image field."""
    d, inputs = realland.make(tmp_path_factory.mktemp("dem"), dem=True)
    for mix in ("dominant", "strips"):
        run("build", *inputs, "--mix", mix, "-o", d / ("scène %s.gpkg" % mix))
    return d, inputs


def land(request, name):
    return request.getfixturevalue(name)


# ---- 1. build then render --scene: the same pixels as from the inputs ----------------

@pytest.mark.parametrize("which", ["pts_land", "dem_land"])
@pytest.mark.parametrize("mix", ["dominant", "strips"])
@pytest.mark.parametrize("view", [
    ("--width", "200", "--height", "130"),
    ("--width", "160", "--height", "160", "--method", "projection", "--exaggeration", "4", "--azimuth", "120",
     "--tilt", "65", "--outlines", "--spp", "1"),
])
def test_render_scene_equals_render_from_the_messy_inputs(request, tmp_path, which, mix, view):
    d, inputs = land(request, which)
    out = {}
    for src, args in (("in", inputs + ["--mix", mix]), ("sc", ["--scene", d / ("scène %s.gpkg" % mix)])):
        p = str(tmp_path / src)
        run("render", *args, "-o", p + ".png", "--ids", p + ".i64", "--depth", p + ".f32", *view, "-q")
        out[src] = [Path(p + e).read_bytes() for e in (".png", ".i64", ".f32")]
    assert out["in"] == out["sc"]
    ids = np.frombuffer(out["sc"][1], "<i8")
    seen = set(np.unique(ids[ids >= 0]).tolist())
    assert len(seen) > 10 and 1 in seen  # the farm is in view, the large parcel too


def layer_fields(ds, name):
    lyr = ds.GetLayerByName(name)
    assert lyr is not None, name
    dfn = lyr.GetLayerDefn()
    return [dfn.GetFieldDefn(k).GetName() for k in range(dfn.GetFieldCount())]


def test_scene_file_opens_in_gdal_with_the_layers_the_readme_names(pts_land):
    d, _ = pts_land
    scene = d / "scène strips.gpkg"
    r = subprocess.run(["ogrinfo", "-al", "-so", str(scene)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for name in ("tin", "parcels", "textures", "terrascene_inputs", "terrascene_settings", "terrascene_arrays"):
        assert "Layer name: %s\n" % name in r.stdout
    ds = ogr.Open(str(scene))
    uv = ["%s_%s%d" % (m, c, k) for m in ("flatten", "projection") for k in range(3) for c in "uv"]
    assert set(layer_fields(ds, "tin")) == {"parcel_fid", "vegetation", "texture", "flatten_part",
                                            "projection_part", *uv}
    assert layer_fields(ds, "parcels") == ["parcel_fid", *realland.VEG, "vegetation", "texture_id", "texture"]
    assert layer_fields(ds, "textures") == ["id", "vegetation", "path"]
    assert layer_fields(ds, "terrascene_inputs") == ["role", "path", "size", "mtime_ns", "sha256"]
    # the texture table as written in the CSV (non-ASCII paths resolved against its folder)
    rows = [(f.GetField("id"), f.GetField("vegetation"), f.GetField("path")) for f in ds.GetLayerByName("textures")]
    assert rows == [(k + 1, v, str(d / "images é" / name)) for k, (v, _, _, name) in enumerate(realland.TABLE)]
    # every parcel is there, by the fid QGIS shows, with its own areas (NULL stays NULL)
    want = {fid: areas for fid, _, areas in realland.parcels()}
    got = {}
    for f in ds.GetLayerByName("parcels"):
        got[f.GetField("parcel_fid")] = {v: f.GetField(v) for v in realland.VEG}
    assert set(got) == set(want)
    for fid, areas in want.items():
        for v in realland.VEG:
            assert got[fid][v] == areas.get(v), (fid, v)


def test_build_settings_keep_long_paths_and_the_mix(tmp_path, dem_land):
    """Inputs under a deep folder (Shapefile, GeoTIFF, CSV: 900-byte paths):
    the build.* settings were cut at 2 kB (build.textures truncated, the
    rest missing); build.mix was never recorded."""
    d, _ = dem_land
    deep = tmp_path.joinpath(*["dossier très long " * 12] * 4)
    deep.mkdir(parents=True)
    gdal.VectorTranslate(str(deep / "parcelles.shp"), str(d / "parcelles été.gpkg"), format="ESRI Shapefile",
                         layers=[realland.LAYER])
    shutil.copy(d / "mnt 4326.tif", deep)
    shutil.copy(d / "textures.csv", deep)
    shutil.copytree(d / "images é", deep / "images é")
    ins = {"parcels": deep / "parcelles.shp", "elevation": deep / "mnt 4326.tif", "textures": deep / "textures.csv"}
    run("build", "--parcels", ins["parcels"], "--elevation", ins["elevation"], "--textures", ins["textures"],
        "--veg", ",".join(realland.VEG), "--mix", "strips", "-q", "-o", tmp_path / "s.gpkg")
    ds = ogr.Open(str(tmp_path / "s.gpkg"))
    kv = {f.GetField("key"): f.GetField("value") for f in ds.GetLayerByName("terrascene_settings")}
    for role, path in ins.items():
        assert kv["build." + role] == str(path)
    assert kv["build.unused_type"] == "unused" and kv["build.mix"] == "strips"
    ds = ogr.Open(str(d / "scène dominant.gpkg"))  # kept while its layer is read
    kv = {f.GetField("key"): f.GetField("value") for f in ds.GetLayerByName("terrascene_settings")}
    assert kv["build.mix"] == "dominant"


def utm_corners(wkt):
    """The input parcel's corners as the user's file holds them (EPSG:3857),
    taken to UTM 38N by OGR/PROJ, independently of terrascene."""
    t3857 = osr.CoordinateTransformation(realland.srs(32638), realland.srs(3857))
    back = osr.CoordinateTransformation(realland.srs(3857), realland.srs(32638))
    g = ogr.CreateGeometryFromWkt(wkt)
    g.Transform(t3857)  # what write_parcels stored
    g.Transform(back)
    pts = []
    for poly in (g if g.GetGeometryType() in (ogr.wkbMultiPolygon,) else [g]):
        for ring in poly:
            pts += [ring.GetPoint_2D(i) for i in range(ring.GetPointCount() - 1)]
    return pts


@pytest.mark.parametrize("which", ["pts_land", "dem_land"])
def test_scene_coordinates_put_vertices_back_where_the_inputs_are(request, which):
    d, _ = land(request, which)
    ds = ogr.Open(str(d / "scène strips.gpkg"))
    kv = {f.GetField("key"): f.GetField("value") for f in ds.GetLayerByName("terrascene_settings")}
    assert kv["crs"] == "EPSG:32638" and kv["crs_parcels"] == "EPSG:3857"
    srs = ds.GetLayerByName("tin").GetSpatialRef()
    assert srs.GetAuthorityCode(None) == "32638"
    corners = [c for _, wkt, _ in realland.parcels() for c in utm_corners(wkt)]
    # origin: the centre of the parcels' extent, rounded to the metre (README, Precision)
    xs, ys = [c[0] for c in corners], [c[1] for c in corners]
    ox, oy, oz = (float(v) for v in kv["origin"].split(","))
    assert (ox, oy) == (round((min(xs) + max(xs)) / 2), round((min(ys) + max(ys)) / 2))
    verts = []
    for f in ds.GetLayerByName("tin"):
        ring = f.GetGeometryRef().GetGeometryRef(0)
        verts += [ring.GetPoint(i) for i in range(3)]
    v = np.unique(np.round(np.array(verts), 6), axis=0)
    for cx, cy in corners:  # every parcel corner is a TIN vertex within 1 mm of PROJ's
        dist = np.hypot(v[:, 0] - cx, v[:, 1] - cy)
        k = int(np.argmin(dist))
        assert dist[k] < 1e-3, (cx, cy, dist[k])
        # and its Z is the land's (survey noise 2 cm, DEM cells ~10 m on gentle land), except
        # the large parcel's corner outside the points' hull: extrapolated (0.7 m off there on
        # this wavy land since issue 19's QA, 4 m before; 2 cm on a plane; checked in
        # tests/cli/test_realland_stages.py)
        if which == "dem_land" or not realland.hull_cut(cx + 60, cy - 60):
            assert abs(v[k, 2] - realland.zf(cx, cy)) < 0.6, (cx, cy, v[k, 2], realland.zf(cx, cy))
    # what render --scene reads: the arrays, relative to the origin array, put them there too
    ds = None
    db = sqlite3.connect(str(d / "scène strips.gpkg"))
    arr = {n: bytes(b) for n, b in db.execute("SELECT name, data FROM terrascene_arrays WHERE name IN "
                                              "('origin', 'tin_xyz')")}
    db.close()
    o = np.frombuffer(arr["origin"], "<f8")
    assert tuple(o[:2]) == (ox, oy)
    xyz = np.frombuffer(arr["tin_xyz"], "<f8").reshape(-1, 3) + o
    for cx, cy in corners:
        assert np.hypot(xyz[:, 0] - cx, xyz[:, 1] - cy).min() < 1e-3, (cx, cy)


def glb_doc(path):
    b = Path(path).read_bytes()
    n = int.from_bytes(b[12:16], "little")
    doc = json.loads(b[20:20 + n])
    off = 20 + n
    blen = int.from_bytes(b[off:off + 4], "little")
    return doc, b[off + 8:off + 8 + blen]




@pytest.mark.parametrize("which", ["pts_land", "dem_land"])
def test_export_scene_gives_the_glb_of_the_inputs_valid_and_in_place(request, tmp_path, which):
    """`export --scene` (issue 17 item 1) did not exist: 'unknown option --scene'."""
    d, inputs = land(request, which)
    out = tmp_path / "sortie é"
    out.mkdir()
    r = run("export", "--scene", d / "scène strips.gpkg", "-o", out / "scène.glb", "--exaggeration", "2", "-q", ok=False)
    assert r.returncode == 0, r.stderr
    run("export", *inputs, "--mix", "strips", "-o", out / "inputs.glb", "--exaggeration", "2")
    assert (out / "scène.glb").read_bytes() == (out / "inputs.glb").read_bytes()
    rep = validate(out / "scène.glb")
    assert rep["info"]["hasTextures"] and rep["info"]["totalTriangleCount"] > 1000
    # positions back in the working CRS: X = origin0 + x, Y = origin1 - z
    doc, bin_ = glb_doc(out / "scène.glb")
    origin = doc["asset"]["extras"]["origin"]
    assert doc["asset"]["extras"]["epsg"] == 32638
    pos = []
    for node in doc["nodes"]:
        if not node.get("name", "").startswith("parcel_"):
            continue
        for prim in doc["meshes"][node["mesh"]]["primitives"]:
            acc = doc["accessors"][prim["attributes"]["POSITION"]]
            bv = doc["bufferViews"][acc["bufferView"]]
            a = np.frombuffer(bin_, "<f4", acc["count"] * 3, bv.get("byteOffset", 0) + acc.get("byteOffset", 0))
            pos.append(a.reshape(-1, 3).astype(float))
    pos = np.concatenate(pos)
    X, Y = origin[0] + pos[:, 0], origin[1] - pos[:, 2]
    for fid, wkt, _ in realland.parcels()[:6]:
        for cx, cy in utm_corners(wkt):
            assert np.hypot(X - cx, Y - cy).min() < 1e-3, (fid, cx, cy)


def test_export_scene_usage_and_staleness(tmp_path, pts_land):
    d, inputs = pts_land
    scene = d / "scène dominant.gpkg"
    r = run("export", "--scene", scene, *inputs[:2], "-o", tmp_path / "a.glb", ok=False)
    assert r.returncode == 2 and "without input options" in r.stderr
    r = run("export", "--scene", scene, "--mix", "strips", "-o", tmp_path / "a.glb", ok=False)
    assert r.returncode == 2 and "--mix is a build option" in r.stderr
    r = run("export", *inputs, "--stale-ok", "-o", tmp_path / "a.glb", ok=False)
    assert r.returncode == 2 and "--stale-ok goes with --scene" in r.stderr
    copy = tmp_path / "copie"
    shutil.copytree(d, copy)
    inputs2 = [str(a).replace(str(d), str(copy)) for a in inputs]
    run("build", *inputs2, "-o", copy / "s.gpkg")
    csv = copy / "textures.csv"
    csv.write_text(csv.read_text(encoding="utf-8") + "\n", encoding="utf-8")
    r = run("export", "--scene", copy / "s.gpkg", "-o", tmp_path / "b.glb", ok=False)
    assert r.returncode == 1 and str(csv) in r.stderr and "out of date" in r.stderr and "--stale-ok" in r.stderr
    assert not (tmp_path / "b.glb").exists()
    r = run("export", "--scene", copy / "s.gpkg", "-o", tmp_path / "b.glb", "--stale-ok")
    assert str(csv) in r.stderr and (tmp_path / "b.glb").stat().st_size > 1000


# ---- 2. staleness and damaged scene files ---------------------------------------------

@pytest.fixture()
def fresh(tmp_path, request):
    """A private copy of a dataset (points or DEM) and a scene built from it."""
    which = getattr(request, "param", "pts_land")
    d, inputs = request.getfixturevalue(which)
    copy = tmp_path / "copie de travail"
    shutil.copytree(d, copy)
    inputs = [str(a).replace(str(d), str(copy)) for a in inputs]
    run("build", *inputs, "-o", copy / "s.gpkg")
    return copy, inputs, copy / "s.gpkg"


def render_scene(scene, out, *extra):
    return run("render", "--scene", scene, "-o", out, "--width", "64", "--height", "40", "--spp", "1", "-q",
               *extra, ok=False)


def edit_parcels(d):
    ds = ogr.Open(str(d / "parcelles été.gpkg"), 1)
    lyr = ds.GetLayerByName(realland.LAYER)
    f = lyr.GetFeature(5)
    f.SetField("barley", 9000.0)
    lyr.SetFeature(f)
    ds = None
    return d / "parcelles été.gpkg", "parcels"


def edit_points(d):
    ds = ogr.Open(str(d / "relevés utm.gpkg"), 1)
    lyr = ds.GetLayer(0)
    f = lyr.GetFeature(7)
    g = f.GetGeometryRef()
    g.SetPoint(0, g.GetX(), g.GetY(), g.GetZ() + 0.5)
    f.SetGeometry(g)
    lyr.SetFeature(f)
    ds = None
    return d / "relevés utm.gpkg", "elevation"


def edit_dem(d):
    ds = gdal.Open(str(d / "mnt 4326.tif"), gdal.GA_Update)
    b = ds.GetRasterBand(1)
    a = b.ReadAsArray()
    a[5, 5] += 1.0
    b.WriteArray(a)
    ds = None
    return d / "mnt 4326.tif", "elevation"


def move_parcels(d):
    (d / "parcelles été.gpkg").rename(d / "parcelles été (old).gpkg")
    return d / "parcelles été.gpkg", "parcels"


def delete_elevation(d):
    p = d / ("relevés utm.gpkg" if (d / "relevés utm.gpkg").exists() else "mnt 4326.tif")
    p.unlink()
    return p, "elevation"


def edit_table(d):
    p = d / "textures.csv"
    p.write_text(p.read_text(encoding="utf-8").replace("1,wheat", "1,Wheat"), encoding="utf-8")
    return p, "textures"


@pytest.mark.parametrize("fresh,change", [
    ("pts_land", edit_parcels), ("pts_land", edit_points), ("dem_land", edit_dem), ("pts_land", move_parcels),
    ("pts_land", delete_elevation), ("dem_land", delete_elevation), ("pts_land", edit_table),
], indirect=["fresh"], ids=lambda x: getattr(x, "__name__", x))
def test_a_changed_moved_or_deleted_input_is_named_and_stale_ok_renders(tmp_path, fresh, change):
    d, inputs, scene = fresh
    r = render_scene(scene, tmp_path / "before.png")
    assert r.returncode == 0, r.stderr
    path, role = change(d)
    r = render_scene(scene, tmp_path / "a.png")
    assert r.returncode == 1 and "out of date" in r.stderr, r.stderr
    assert "%s '%s'" % (role, path) in r.stderr, r.stderr
    assert not (tmp_path / "a.png").exists()
    r = render_scene(scene, tmp_path / "b.png", "--stale-ok")
    assert r.returncode == 0 and str(path) in r.stderr and "warning" in r.stderr, r.stderr
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "before.png").read_bytes()  # the scene as built


def test_touched_inputs_and_another_working_folder_are_not_stale(tmp_path, fresh):
    d, inputs, scene = fresh
    r = render_scene(scene, tmp_path / "a.png")
    for p in (d / "parcelles été.gpkg", d / "relevés utm.gpkg", d / "textures.csv", d / "images é" / "corn.png"):
        os.utime(p)  # touched, not changed
    r2 = subprocess.run([str(BIN), "render", "--scene", str(scene), "-o", str(tmp_path / "b.png"), "--width", "64",
                         "--height", "40", "--spp", "1", "-q"], capture_output=True, text=True, cwd="/")
    assert r2.returncode == 0 and not errors(r2), r2.stderr
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_changed_texture_image_warns_and_a_deleted_one_is_named(tmp_path, fresh):
    d, inputs, scene = fresh
    img = d / "images é" / "corn.png"
    render_scene(scene, tmp_path / "built.png", "--width", "200", "--height", "130")
    realland.texture_png(img, (250, 20, 20), 99)
    r = render_scene(scene, tmp_path / "a.png", "--width", "200", "--height", "130")
    assert r.returncode == 0 and "texture image '%s' changed" % img in r.stderr, r.stderr
    assert (tmp_path / "a.png").read_bytes() != (tmp_path / "built.png").read_bytes()  # the image as it is now
    img.unlink()  # gone: the pixels the scene file keeps of it (it failed: "cannot read image")
    r = render_scene(scene, tmp_path / "b.png", "--width", "200", "--height", "130")
    assert r.returncode == 0 and "texture image '%s' is missing" % img in r.stderr, r.stderr
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "built.png").read_bytes()


def test_a_moved_project_folder_renders_as_built_with_stale_ok(tmp_path, fresh):
    """The whole folder (inputs, images, scene file) moved or copied to
    another machine: every input is named as missing; --stale-ok renders
    the scene as built, textures from the pixels the file keeps (it failed
    on the first missing image)."""
    d, inputs, scene = fresh
    r = render_scene(scene, tmp_path / "built.png", "--width", "200", "--height", "130")
    moved = tmp_path / "ailleurs" / "projet déplacé"
    shutil.move(str(d), str(moved))
    r = render_scene(moved / "s.gpkg", tmp_path / "a.png")
    assert r.returncode == 1 and "parcels '%s' is missing" % (d / "parcelles été.gpkg") in r.stderr, r.stderr
    r = render_scene(moved / "s.gpkg", tmp_path / "b.png", "--width", "200", "--height", "130", "--stale-ok")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "built.png").read_bytes()


def open_in_wal_mode(path):
    """The GeoPackage opened for update as QGIS does (SQLite write-ahead log):
    committed edits stay in PATH-wal until the last connection closes."""
    gdal.SetConfigOption("OGR_SQLITE_JOURNAL", "WAL")
    try:
        return ogr.Open(str(path), 1)
    finally:
        gdal.SetConfigOption("OGR_SQLITE_JOURNAL", None)


def test_parcel_edits_still_in_the_geopackage_wal_are_stale(tmp_path, fresh):
    """QGIS keeps an edited GeoPackage open in WAL mode: the edits are in
    'parcelles été.gpkg-wal', the .gpkg itself keeps its bytes and mtime, and
    render --scene said nothing while render from the inputs drew the edit."""
    d, inputs, scene = fresh
    gpkg = d / "parcelles été.gpkg"
    open_in_wal_mode(gpkg)  # a GeoPackage QGIS has edited once is in WAL mode (its header says so)
    run("build", *inputs, "-o", scene)
    ds = open_in_wal_mode(gpkg)
    r = render_scene(scene, tmp_path / "a.png")  # open, not edited: not stale
    assert r.returncode == 0, r.stderr
    lyr = ds.GetLayerByName(realland.LAYER)
    f = lyr.GetFeature(5)
    f.SetField("barley", 777.0)
    lyr.SetFeature(f)
    ds.FlushCache()
    assert Path(str(gpkg) + "-wal").stat().st_size > 0
    r = render_scene(scene, tmp_path / "b.png")
    assert r.returncode == 1 and "out of date" in r.stderr and str(gpkg) + "-wal" in r.stderr, r.stderr
    # a scene built while the edits are in the log is not stale while they stay there
    run("build", *inputs, "-o", d / "s2.gpkg")
    r = render_scene(d / "s2.gpkg", tmp_path / "c.png")
    assert r.returncode == 0, r.stderr
    ds = None  # closed: the edits go into the .gpkg, which then differs from the first build
    r = render_scene(scene, tmp_path / "d.png")
    assert r.returncode == 1 and "parcels '%s' changed" % gpkg in r.stderr, r.stderr


@pytest.mark.parametrize("src", ["inputs", "scene"])
def test_a_render_is_never_written_over_a_texture_image(tmp_path, fresh, src):
    """render -o onto one of the texture images (an input: the scene file
    records them) silently replaced the user's image with the render."""
    d, inputs, scene = fresh
    args = inputs if src == "inputs" else ["--scene", scene]
    imgs = sorted((d / "images é").iterdir())
    before = {p: p.read_bytes() for p in imgs}
    (tmp_path / "lien.png").symlink_to(d / "images é" / "riz.png")
    for extra in (("-o", d / "images é" / "corn.png"),
                  ("-o", tmp_path / "ok.png", "--ids", d / "images é" / ".." / "images é" / "blé dur.png"),
                  ("-o", tmp_path / "lien.png")):
        r = run("render", *args, *extra, "--width", "40", "--height", "30", "--spp", "1", "-q", ok=False)
        assert r.returncode == 2 and "is the texture image of" in r.stderr and "refusing" in r.stderr, r.stderr
    assert {p: p.read_bytes() for p in imgs} == before and not (tmp_path / "ok.png").exists()


def damage_array(name, where):
    def f(db):
        d = bytearray(db.execute("SELECT data FROM terrascene_arrays WHERE name=?", (name,)).fetchone()[0])
        d[7 if where == "head" else len(d) // 2] ^= 0x5A
        db.execute("UPDATE terrascene_arrays SET data=? WHERE name=?", (bytes(d), name))
    return f


# each of these rendered a different image without a word before the
# arrays' checksums (hash_<name> settings)
@pytest.mark.parametrize("what,damage,named", [
    ("origin", damage_array("origin", "head"), "array origin does not match its checksum"),
    ("pextent", damage_array("pextent", "head"), "array pextent"),
    ("parcel_fid", damage_array("parcel_fid", "mid"), "array parcel_fid"),
    ("tin_xyz", damage_array("tin_xyz", "head"), "array tin_xyz"),
    ("tin_tri", damage_array("tin_tri", "mid"), "array tin_tri"),
    ("flatten_uv", damage_array("flatten_uv", "head"), "array flatten_uv"),
    ("texture", damage_array("texture_1_rgba", "mid"), "array texture_1_rgba"),
    ("no strips", lambda db: db.execute("DELETE FROM terrascene_arrays WHERE name='tin_tri_veg'"),
     "array tin_tri_veg is missing"),
    ("no input records", lambda db: db.execute("DROP TABLE terrascene_inputs"), "table terrascene_inputs is missing"),
])
def test_a_damaged_scene_file_is_refused_naming_what(tmp_path, pts_land, what, damage, named):
    d, _ = pts_land
    scene = tmp_path / "abîmé.gpkg"
    shutil.copy(d / "scène strips.gpkg", scene)
    db = sqlite3.connect(str(scene))
    damage(db)
    db.commit()
    db.close()
    r = render_scene(scene, tmp_path / "a.png")
    assert r.returncode == 1 and named in r.stderr and "damaged" in r.stderr, r.stderr
    assert not (tmp_path / "a.png").exists()


def test_truncated_or_scribbled_scene_files_are_refused_never_rendered(tmp_path, pts_land):
    d, _ = pts_land
    data = (d / "scène strips.gpkg").read_bytes()
    rng = np.random.default_rng(1)
    cases = {"half": data[:len(data) // 2], "last page": data[:len(data) - 4096], "empty": b""}
    for k in range(4):  # 20 random bytes flipped anywhere
        b = bytearray(data)
        for p in rng.integers(0, len(b), 20):
            b[p] ^= 0xFF
        cases["flip%d" % k] = bytes(b)
    ref = render_scene(d / "scène strips.gpkg", tmp_path / "ref.png")
    assert ref.returncode == 0
    for name, b in cases.items():
        p = tmp_path / (name + ".gpkg")
        p.write_bytes(b)
        r = render_scene(p, tmp_path / (name + ".png"))
        assert r.returncode in (0, 1), (name, r.returncode, r.stderr)  # no crash
        if r.returncode == 0:  # a flip in a page nobody reads (free space, GIS layers): the same image
            assert (tmp_path / (name + ".png")).read_bytes() == (tmp_path / "ref.png").read_bytes(), name
        else:
            assert str(p) in r.stderr and not (tmp_path / (name + ".png")).exists(), (name, r.stderr)


# ---- 3. many views: messy CSV rows, outputs stay in the folder, orbits, kills ----------

@pytest.mark.parametrize("text,where", [
    ("name,azimuth,colour\na,10,red\n", "line 1, column colour"),
    ("name,azimuth\na,1O\n", "line 2, column azimuth"),
    ("name,azimuth\na,nan\n", "line 2, column azimuth"),
    ("name,tilt\n,10\n", "line 2, column name"),
    ("name,tilt\n   ,10\n", "line 2, column name"),
    ("name,azimuth\nnord,10\nsud,20\nnord,30\n", "line 4, column name"),
    ("name,azimuth\nnord,10\nNord,30\n", "line 3, column name"),  # one file on Windows/macOS disks
    ("name,azimuth\n../up,10\n", "line 2, column name"),
    ("name,azimuth\nsub/dir,10\n", "line 2, column name"),
    ("name,azimuth\n/abs,10\n", "line 2, column name"),
    ("name,azimuth\nété,10\n", "line 2, column name"),
    ("name,azimuth\na,10,20\n", "line 2"),
    ("name,distance\na,-5\n", "line 2, column distance"),
    ("", "line 1: a header row naming the columns is needed"),  # said: unknown column ''
    ("name,azimuth,\na,10,\n", "line 1: header cell 3 is empty"),
])
def test_views_csv_errors_name_the_row_and_column_and_write_nothing(tmp_path, pts_land, text, where):
    d, _ = pts_land
    out = tmp_path / "vues é"
    out.mkdir()
    (tmp_path / "views.csv").write_text(text, encoding="utf-8")
    r = run("render", "--scene", d / "scène dominant.gpkg", "--views", tmp_path / "views.csv", "-o", out / "v.png",
            "--width", "40", "--height", "30", "--spp", "1", "-q", ok=False)
    assert r.returncode != 0 and "views.csv " + where in r.stderr, r.stderr
    assert "column ''" not in r.stderr and "column :" not in r.stderr, r.stderr
    assert sorted(os.listdir(tmp_path)) == ["views.csv", "vues é"] and not os.listdir(out)


def test_views_csv_messy_but_valid_rows_stay_in_the_output_folder(tmp_path, pts_land):
    d, _ = pts_land
    out = tmp_path / "vues é"
    out.mkdir()
    # a BOM, CRLF, spaces around cells, a quoted name, a blank line, a column in another case,
    # names that look like paths ('..', '.hidden') but are plain file-name parts
    (tmp_path / "views.csv").write_bytes(
        "\ufeffname , Azimuth,tilt\r\n  nord , 10 , 40 \r\n\r\n\"est\",90,\r\n..,180,30\r\n.cache,270,\r\n"
        .encode("utf-8"))
    size = ("--width", "48", "--height", "30", "--spp", "1")
    run("render", "--scene", d / "scène dominant.gpkg", "--views", tmp_path / "views.csv", "-o", out / "v.png",
        "--tilt", "50", *size, "-q")
    assert sorted(os.listdir(out)) == ["v_...png", "v_.cache.png", "v_est.png", "v_nord.png"]
    assert sorted(os.listdir(tmp_path)) == ["views.csv", "vues é"]
    for name, opts in (("nord", ("--azimuth", "10", "--tilt", "40")), ("est", ("--azimuth", "90", "--tilt", "50"))):
        run("render", "--scene", d / "scène dominant.gpkg", "-o", tmp_path / "one.png", *opts, *size, "-q")
        assert (out / ("v_%s.png" % name)).read_bytes() == (tmp_path / "one.png").read_bytes(), name


def test_views_csv_from_a_european_spreadsheet_with_semicolons(tmp_path, pts_land):
    """Excel and LibreOffice in French/German locales write 'name;azimuth;tilt'
    (the texture table, read by GDAL, accepts it): it was one unknown column
    'name;azimuth;tilt'."""
    d, _ = pts_land
    scene = d / "scène dominant.gpkg"
    (tmp_path / "vues.csv").write_bytes("\ufeffname;azimuth;tilt;target\r\nnord;10;40;\r\n"
                                         "est;90;;\"446400,3593300,30\"\r\n".encode("utf-8"))
    size = ("--width", "48", "--height", "30", "--spp", "1", "-q")
    run("render", "--scene", scene, "--views", tmp_path / "vues.csv", "-o", tmp_path / "v.png", *size)
    for name, opts in (("nord", ("--azimuth", "10", "--tilt", "40")),
                       ("est", ("--azimuth", "90", "--target", "446400,3593300,30"))):
        run("render", "--scene", scene, "-o", tmp_path / "one.png", *opts, *size)
        assert (tmp_path / ("v_%s.png" % name)).read_bytes() == (tmp_path / "one.png").read_bytes(), name


@pytest.mark.parametrize("ext", ["tif", "png"])
def test_an_ortho_views_row_is_the_ortho_still_of_the_command_line(tmp_path, pts_land, ext):
    """A views row with ortho 1 and no --height came out 60 x 800 (the default
    height: pixels 33 m x 1.35 m, a stretched GeoTIFF) where --ortho --width 60
    gives square pixels (60 x 32)."""
    from PIL import Image
    d, _ = pts_land
    scene = d / "scène strips.gpkg"
    (tmp_path / "views.csv").write_text("name,ortho,azimuth\nhaut,1,\ncôté,0,90\n".replace("côté", "cote"))
    run("render", "--scene", scene, "--views", tmp_path / "views.csv", "-o", tmp_path / ("v." + ext), "--width", "60",
        "--ids", tmp_path / "v.i64", "-q")
    run("render", "--scene", scene, "--ortho", "-o", tmp_path / ("one." + ext), "--width", "60", "--ids",
        tmp_path / "one.i64", "-q")
    assert (tmp_path / ("v_haut." + ext)).read_bytes() == (tmp_path / ("one." + ext)).read_bytes()
    assert (tmp_path / "v_haut.i64").read_bytes() == (tmp_path / "one.i64").read_bytes()
    w, h = Image.open(tmp_path / ("v_haut." + ext)).size
    assert w == 60 and h < 60
    if ext == "tif":
        gt = gdal.Open(str(tmp_path / "v_haut.tif")).GetGeoTransform()
        assert abs(gt[1] + gt[5]) < 1e-9 * gt[1]  # square pixels
    assert Image.open(tmp_path / ("v_cote." + ext)).size == (60, 800)  # the perspective row: the frame size


def test_orbit_36_frames_and_a_36_frame_gif_in_a_non_ascii_folder(tmp_path, dem_land):
    from PIL import Image
    d, _ = dem_land
    out = tmp_path / "orbite é"
    out.mkdir()
    run("render", "--scene", d / "scène strips.gpkg", "--orbit", "36", "--animation", out / "tour complet.gif", "-o",
        out / "f.png", "--width", "64", "--height", "40", "--spp", "1", "-q")
    assert sorted(os.listdir(out)) == sorted(["tour complet.gif"] + ["f_%03d.png" % k for k in range(36)])
    im = Image.open(out / "tour complet.gif")
    assert im.n_frames == 36 and im.size == (64, 40)
    frames = [np.asarray(Image.open(out / ("f_%03d.png" % k)).convert("RGB"), float) for k in range(36)]
    assert np.abs(frames[0] - frames[18]).mean() > 1.5 * np.abs(frames[0] - frames[1]).mean()


@pytest.mark.parametrize("name", ["tour.mp4", "tour.png", "tour"])
def test_an_animation_that_is_not_a_gif_is_named_as_the_user_gave_it(tmp_path, pts_land, name):
    """--animation tour.mp4 (the issue says "(or .mp4)") said: cannot write animation
    './.terrascene-tmp-22587-1-tour.mp4': OpenImageIO could not find a format writer
    for ...: a temporary file the user never named."""
    d, _ = pts_land
    r = run("render", "--scene", d / "scène dominant.gpkg", "--orbit", "2", "--animation", tmp_path / name,
            "--width", "40", "--height", "30", "-q", ok=False)
    assert r.returncode == 1 and "animation '%s'" % (tmp_path / name) in r.stderr and ".gif" in r.stderr, r.stderr
    assert "terrascene-tmp" not in r.stderr and "OpenImageIO" not in r.stderr, r.stderr
    assert os.listdir(tmp_path) == []


def test_a_killed_orbit_leaves_only_whole_frames_and_no_animation(tmp_path, pts_land):
    from PIL import Image
    d, _ = pts_land
    out = tmp_path / "tué"
    out.mkdir()
    p = subprocess.Popen([str(BIN), "render", "--scene", str(d / "scène strips.gpkg"), "--orbit", "36",
                          "--animation", str(out / "a.gif"), "-o", str(out / "f.png"), "--width", "320", "--height",
                          "200", "-q"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while time.time() - t0 < 60 and len(list(out.glob("f_*.png"))) < 3:
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)
    p.wait(30)
    names = os.listdir(out)
    assert "a.gif" not in names and any(n.startswith("f_") for n in names)
    for n in names:
        if n.startswith("f_"):
            Image.open(out / n).load()  # every frame there is whole
        else:
            assert n.startswith(".terrascene-tmp-%d-" % p.pid), n  # a temporary file only, of that process
    # the next write into that folder removes the dead process's temporary files
    run("render", "--scene", d / "scène strips.gpkg", "-o", out / "next.png", "--width", "32", "--height", "20", "-q")
    assert not [n for n in os.listdir(out) if n.startswith(".terrascene-tmp")]


# ---- 4. print-size stills: bands equal the whole image ---------------------------------

@pytest.mark.parametrize("ext", ["png", "tif"])
def test_a_banded_5000_x_300_still_equals_the_whole_image(tmp_path, dem_land, ext):
    from PIL import Image
    d, _ = dem_land
    outs = {}
    for b in ("0", "16", "112"):
        p = str(tmp_path / ("b" + b))
        run("render", "--scene", d / "scène strips.gpkg", "-o", "%s.%s" % (p, ext), "--ids", p + ".i64", "--depth",
            p + ".f32", "--width", "5000", "--height", "300", "--spp", "1", "--tilt", "80", "--vfov", "20",
            "--band-rows", b, "--outlines", "-q")
        px = np.asarray(Image.open("%s.%s" % (p, ext)))
        outs[b] = (px.shape, px.tobytes(), Path(p + ".i64").read_bytes(), Path(p + ".f32").read_bytes())
    assert outs["0"][0][:2] == (300, 5000)
    assert outs["16"] == outs["0"] and outs["112"] == outs["0"]
    ids = np.frombuffer(outs["0"][2], "<i8")
    assert (ids >= 0).mean() > 0.1  # parcels in view: not trivially equal


# ---- 5. mixed-crop strips on the messy rows --------------------------------------------

@pytest.fixture(scope="module")
def strips_tin(pts_land):
    d, inputs = pts_land
    run("tin", *inputs, "--mix", "strips", "-o", d / "tin strips.gpkg")
    ds = ogr.Open(str(d / "tin strips.gpkg"))
    area, tex = defaultdict(float), defaultdict(set)
    for f in ds.GetLayerByName("tin"):
        fid = f.GetField("parcel_fid")
        if fid is not None:
            key = (fid, f.GetField("vegetation"))
            area[key] += f.GetGeometryRef().Area()  # OGR's plan area
            tex[key].add(f.GetField("texture"))
    return area, tex


def test_strip_areas_are_the_table_shares_on_messy_rows(pts_land, strips_tin):
    area, _ = strips_tin
    total = defaultdict(float)
    for (fid, _), a in area.items():
        total[fid] += a
    for fid, wkt, areas in realland.parcels():
        # the parcel's own area from its polygon (through PROJ): strips cover it exactly
        g = ogr.CreateGeometryFromWkt(wkt)
        assert abs(total[fid] - g.Area()) < 1e-3 * g.Area() + 0.05, fid  # 3857 round trip: sub-mm
        pos = {v: a for v, a in areas.items() if a}
        got = {v: a / total[fid] for (f, v), a in area.items() if f == fid}
        if len(pos) <= 1:  # one crop, all zero, all NULL: one texture, the dominant's or 'unused'
            assert list(got) == [next(iter(pos)) if pos else "unused"], (fid, got)
            continue
        s = sum(pos.values())
        assert set(got) == set(pos), (fid, got)
        for v, a in pos.items():
            assert abs(got[v] - a / s) < 0.005 * (a / s), (fid, v, got[v], a / s)  # within 0.5 %


def test_every_strip_has_its_crops_texture(pts_land, strips_tin):
    d, _ = pts_land
    _, tex = strips_tin
    want = {v: str(d / "images é" / name) for v, _, _, name in realland.TABLE}
    for (fid, v), t in tex.items():
        assert t == {want[v]}, (fid, v, t)


def test_strips_with_a_tiny_share_flatten_to_finite_metrics(tmp_path, pts_land):
    d, inputs = pts_land
    run("flatten", *inputs, "--mix", "strips", "-o", tmp_path / "f.obj", "--metrics", tmp_path / "m.json")
    m = json.loads((tmp_path / "m.json").read_text())

    def finite(x):
        if isinstance(x, dict):
            return all(finite(v) for v in x.values())
        if isinstance(x, list):
            return all(finite(v) for v in x)
        return not isinstance(x, float) or math.isfinite(x)

    assert finite(m)
    by = {p["fid"]: p for p in m["parcels"]}
    assert set(by) == {fid for fid, _, _ in realland.parcels()}
    for fid in by:  # gentle land: flattening stretches nothing much, no flipped triangle
        assert by[fid]["flipped"] == 0 and by[fid]["linf_stretch"] < 1.2, by[fid]
