"""CLI tests of scene files: `terrascene build -o scene.gpkg` then
`render --scene scene.gpkg` (issue 17 item 1).

The reference is `render` from the inputs, which rebuilds everything: the
images, depth and parcel-id buffers must be byte-identical.  The scene file
is read back with ogr (an independent reader): its tin layer against `tin
-o X.gpkg`, its texture table against the CSV, its input records against
hashlib's SHA-256 and os.stat.  A DEM scene is generated (gentle 1-4 degree
land, 5 m cells, UTM-scale coordinates, messy parcels with gaps, RGB and
RGBA textures).

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_scene_cli.py
GPL-2.0-or-later.
"""
import hashlib
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLES = ROOT / "samples" / "hilla"

pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene not built")

X0, Y0 = 446000.0, 3593000.0  # UTM 38N


def run(*args, ok=True):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=600)
    if ok:
        assert r.returncode == 0, r.stderr
    return r


def sample_inputs(folder=SAMPLES):
    return ["--parcels", folder / "parcels.gpkg", "--elevation", folder / "elevation.gpkg",
            "--textures", folder / "textures.csv", "--quiet"]


def render_both(tmp_path, inputs, scene, name, *view):
    """Render from the inputs and from the scene file with the same view
    options; returns the bytes of (png, depth, ids) for each."""
    out = {}
    for src, args in (("inputs", inputs), ("scene", ["--scene", scene])):
        p = tmp_path / ("%s_%s" % (name, src))
        r = run("render", *args, "-o", str(p) + ".png", "--depth", str(p) + ".f32", "--ids",
                str(p) + ".i64", "--stats", *view)
        out[src] = tuple(Path(str(p) + e).read_bytes() for e in (".png", ".f32", ".i64"))
        out[src + "_stats"] = json.loads([l for l in r.stderr.splitlines() if l.startswith("{")][-1])
    return out


# ---- the sample ---------------------------------------------------------------

@pytest.fixture(scope="module")
def sample_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene_sample")
    run("build", *sample_inputs(), "-o", d / "scene.gpkg")
    return d / "scene.gpkg"


@pytest.mark.parametrize("view", [
    (),
    ("--azimuth", "35", "--tilt", "62", "--outlines", "--method", "projection", "--spp", "1"),
    ("--ortho", "--width", "300", "--shade", "stretch"),
    ("--pos", "446100,3593300,420", "--look", "446400,3593800,30", "--shadows", "--exaggeration", "3",
     "--haze", "0.5"),
])
def test_render_scene_is_pixel_identical_to_render_from_inputs_on_sample(tmp_path, sample_scene, view):
    view = ("--width", "240", "--height", "150") + tuple(view)
    o = render_both(tmp_path, sample_inputs(), sample_scene, "v", *view)
    assert o["inputs"][0] == o["scene"][0]  # the image
    assert o["inputs"][1] == o["scene"][1]  # depth
    assert o["inputs"][2] == o["scene"][2]  # parcel ids
    ids = np.frombuffer(o["scene"][2], "<i8")
    assert (ids >= 0).sum() > ids.size // 4  # the farm is in view: not trivially equal
    assert o["scene_stats"]["load_ms"] > 0 and o["inputs_stats"]["load_ms"] == 0


def test_scene_file_layers_read_back_with_ogr(tmp_path, sample_scene):
    run("tin", "--parcels", SAMPLES / "parcels.gpkg", "--elevation", SAMPLES / "elevation.gpkg",
        "--textures", SAMPLES / "textures.csv", "--quiet", "-o", tmp_path / "tin.gpkg")

    def tris(path, extra=()):
        ds = ogr.Open(str(path))
        lyr = ds.GetLayerByName("tin")
        rows = {}
        for f in lyr:
            ring = f.GetGeometryRef().GetGeometryRef(0)
            key = tuple(sorted(tuple(round(c, 6) for c in ring.GetPoint(i)) for i in range(3)))
            rows[key] = (None if f.IsFieldNull("parcel_fid") else f.GetFieldAsInteger64("parcel_fid"),
                         f.GetField("texture"), tuple(f.GetField(x) for x in extra))
        return rows

    uvf = ["%s_%s%d" % (m, c, k) for m in ("flatten", "projection") for k in range(3) for c in "uv"]
    ref = tris(tmp_path / "tin.gpkg")
    got = tris(sample_scene, uvf + ["flatten_part", "projection_part"])
    assert set(ref) == set(got) and len(got) > 1000
    for k, (fid, tex, extra) in got.items():
        assert (fid, tex) == ref[k][:2]
        if fid is None:
            assert all(x is None for x in extra)
        else:  # both mappings, corners in the unit square (FIT scale)
            assert all(x is not None for x in extra)
            assert all(-1e-9 <= x <= 1 + 1e-9 for x in extra[:12])
    # the projection's texture coordinates are the plan coordinates, up to
    # one scale and shift per parcel surface: check it on one triangle per parcel
    ds = ogr.Open(str(sample_scene))
    seen = {}
    for f in ds.GetLayerByName("tin"):
        if f.IsFieldNull("parcel_fid"):
            continue
        ring = f.GetGeometryRef().GetGeometryRef(0)
        p = np.array([ring.GetPoint(i)[:2] for i in range(3)])
        uv = np.array([[f.GetField("projection_u%d" % i), f.GetField("projection_v%d" % i)] for i in range(3)])
        e_xy = np.linalg.norm(p[1] - p[0]) / max(np.linalg.norm(p[2] - p[0]), 1e-9)
        e_uv = np.linalg.norm(uv[1] - uv[0]) / max(np.linalg.norm(uv[2] - uv[0]), 1e-12)
        seen.setdefault(f.GetFieldAsInteger64("parcel_fid"), abs(e_xy - e_uv) / e_xy)
    assert len(seen) > 30 and max(seen.values()) < 1e-6
    # parcels layer: one feature per parcel, the parcel's own areas
    src_ds = ogr.Open(str(SAMPLES / "parcels.gpkg"))
    src = {f.GetFID(): f for f in src_ds.GetLayer(0)}
    lyr = ds.GetLayerByName("parcels")
    assert lyr.GetFeatureCount() == len(src)
    for f in lyr:
        s = src[f.GetFieldAsInteger64("parcel_fid")]
        for v in ("corn", "wheat", "barley", "unused"):
            assert f.GetField(v) == s.GetField(v)
        assert abs(f.GetGeometryRef().GetArea() - s.GetGeometryRef().GetArea()) < 1e-6 * s.GetGeometryRef().GetArea()
        areas = {v: s.GetField(v) or 0 for v in ("corn", "wheat", "barley", "unused")}
        best = max(areas.values())
        assert best == 0 or areas[f.GetField("vegetation")] == best
    # texture table as the CSV (paths absolute against its folder)
    rows = [l.split(",") for l in (SAMPLES / "textures.csv").read_text().split("\n")[1:] if l.strip()]
    got = [(f.GetFieldAsInteger64("id"), f.GetField("vegetation"), f.GetField("path"))
           for f in ds.GetLayerByName("textures")]
    assert got == [(int(i), v, str((SAMPLES / p).resolve())) for i, v, p in rows]
    # input records: size, mtime and SHA-256 as read here
    recs = {f.GetField("path"): f for f in ds.GetLayerByName("terrascene_inputs")}
    want = [SAMPLES / "parcels.gpkg", SAMPLES / "elevation.gpkg", SAMPLES / "textures.csv"] + \
           [SAMPLES / p for _, _, p in rows]
    for w in want:
        f = recs[str(w.resolve())]
        st = os.stat(w)
        assert f.GetFieldAsInteger64("size") == st.st_size
        assert f.GetFieldAsInteger64("mtime_ns") == st.st_mtime_ns
        assert f.GetField("sha256") == hashlib.sha256(w.read_bytes()).hexdigest()
    roles = {recs[str((SAMPLES / "parcels.gpkg").resolve())].GetField("role"),
             recs[str((SAMPLES / "textures.csv").resolve())].GetField("role")}
    assert roles == {"parcels", "textures"}
    crs = {f.GetField("key"): f.GetField("value") for f in ds.GetLayerByName("terrascene_settings")}
    assert crs["crs"] == "EPSG:32638" and crs["mappings"] == "flatten,projection"
    assert ds.GetLayerByName("tin").GetSpatialRef().GetAuthorityCode(None) == "32638"
    # the tin layer's R-tree, checked by SQLite itself; a spatial filter finds triangles
    import sqlite3
    con = sqlite3.connect(str(sample_scene))
    assert con.execute("SELECT rtreecheck('rtree_tin_geom')").fetchone()[0] == "ok"
    assert con.execute("SELECT count(*) FROM rtree_tin_geom").fetchone()[0] == len(ref)
    con.close()
    lyr = ds.GetLayerByName("tin")
    lyr.SetSpatialFilterRect(446300, 3593700, 446500, 3593900)
    assert 0 < lyr.GetFeatureCount() < len(ref) // 4


# ---- changed inputs --------------------------------------------------------------

@pytest.fixture()
def copied_sample(tmp_path):
    d = tmp_path / "in"
    shutil.copytree(SAMPLES, d)
    run("build", *sample_inputs(d), "-o", tmp_path / "scene.gpkg")
    return d, tmp_path / "scene.gpkg"


def test_changed_parcels_are_named_and_refused(tmp_path, copied_sample):
    d, scene = copied_sample
    ds = ogr.Open(str(d / "parcels.gpkg"), update=1)
    lyr = ds.GetLayer(0)
    f = lyr.GetNextFeature()
    f.SetField("corn", (f.GetField("corn") or 0) + 1000.0)
    lyr.SetFeature(f)
    ds = None
    r = run("render", "--scene", scene, "-o", tmp_path / "x.png", "--width", 64, "--height", 40, ok=False)
    assert r.returncode == 1
    assert "out of date" in r.stderr and str((d / "parcels.gpkg").resolve()) in r.stderr
    assert "parcels" in r.stderr and "build" in r.stderr
    assert not (tmp_path / "x.png").exists()
    # --stale-ok renders the scene as built, with a warning naming the file
    r = run("render", "--scene", scene, "--stale-ok", "-o", tmp_path / "x.png", "--width", 64, "--height", 40)
    assert "warning" in r.stderr and str((d / "parcels.gpkg").resolve()) in r.stderr
    assert (tmp_path / "x.png").exists()


def test_touched_but_unchanged_input_is_accepted_and_changed_size_named(tmp_path, copied_sample):
    d, scene = copied_sample
    t = time.time() + 5
    os.utime(d / "elevation.gpkg", (t, t))  # new mtime, same content: the hash decides
    r = run("render", "--scene", scene, "-o", tmp_path / "a.png", "--width", 64, "--height", 40)
    assert "warning" not in r.stderr
    with open(d / "textures.csv", "a") as f:  # the texture table grows
        f.write("5,fallow,textures/soil.png\n")
    r = run("render", "--scene", scene, "-o", tmp_path / "b.png", "--width", 64, "--height", 40, ok=False)
    assert r.returncode == 1 and str((d / "textures.csv").resolve()) in r.stderr and "bytes" in r.stderr


def test_changed_texture_image_is_a_warning_and_is_rendered_new(tmp_path, copied_sample):
    d, scene = copied_sample
    img = d / "textures" / "wheat.png"
    a = gdal.Open(str(img)).ReadAsArray()
    mem = gdal.GetDriverByName("MEM").Create("", a.shape[2], a.shape[1], a.shape[0], gdal.GDT_Byte)
    for b in range(a.shape[0]):
        mem.GetRasterBand(b + 1).WriteArray(255 - a[b])
    gdal.GetDriverByName("PNG").CreateCopy(str(img), mem)
    r = run("render", "--scene", scene, "-o", tmp_path / "s.png", "--width", 200, "--height", 120)
    assert "warning" in r.stderr and str(img.resolve()) in r.stderr
    run("render", *sample_inputs(d), "-o", tmp_path / "i.png", "--width", 200, "--height", 120)
    assert (tmp_path / "s.png").read_bytes() == (tmp_path / "i.png").read_bytes()


def test_render_scene_to_png_decodes_no_image_and_builds_no_tree(tmp_path, sample_scene):
    """The scene file keeps the decoded textures and the render BVH: a
    render --scene to PNG never maps the image module (OpenImageIO), and
    gives the image of render from the inputs."""
    env = dict(os.environ, LD_DEBUG="files")
    r = subprocess.run([str(BIN), "render", "--scene", str(sample_scene), "-o", str(tmp_path / "s.png"),
                        "--width", "160", "--height", "100"], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    files = {l.split("file=")[1].split()[0] for l in r.stderr.splitlines() if "file=" in l}
    assert not [f for f in files if "libterrascene_image" in f or "OpenImageIO" in f], sorted(files)
    run("render", *sample_inputs(), "-o", tmp_path / "i.png", "--width", 160, "--height", 100)
    assert (tmp_path / "s.png").read_bytes() == (tmp_path / "i.png").read_bytes()
    import sqlite3
    con = sqlite3.connect(str(sample_scene))
    names = {n for (n,) in con.execute("SELECT name FROM terrascene_arrays")}
    con.close()
    assert "render_bvh" in names and {"texture_%d_rgba" % i for i in range(4)} <= names


def test_texture_changed_in_place_with_the_same_size_is_read_anew(tmp_path):
    """A texture image rewritten with other pixels and the same file size
    (uncompressed PNGs): the SHA-256 tells, so the scene file's decoded
    pixels are not used and the render shows the new image, as render
    from the inputs does."""
    from PIL import Image
    d = tmp_path / "in"
    shutil.copytree(SAMPLES, d)
    for p in (d / "textures").glob("*.png"):  # stored (uncompressed) deflate: size = f(width, height)
        Image.open(p).convert("RGB").save(p, compress_level=0)
    scene = tmp_path / "scene.gpkg"
    run("build", *sample_inputs(d), "-o", scene)
    view = ["--width", 200, "--height", 120]
    run("render", "--scene", scene, "-o", tmp_path / "a.png", *view)
    img = d / "textures" / "wheat.png"
    size = img.stat().st_size
    a = np.asarray(Image.open(img).convert("RGB"))
    Image.fromarray(255 - a).save(img, compress_level=0)
    assert img.stat().st_size == size
    r = run("render", "--scene", scene, "-o", tmp_path / "b.png", *view)
    assert "warning" in r.stderr and str(img.resolve()) in r.stderr and "SHA-256" in r.stderr
    run("render", *sample_inputs(d), "-o", tmp_path / "c.png", *view)
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "c.png").read_bytes()
    assert (tmp_path / "b.png").read_bytes() != (tmp_path / "a.png").read_bytes()


def test_scene_usage_errors(tmp_path, sample_scene):
    r = run("render", "--scene", sample_scene, "--scale", "metric", "-o", tmp_path / "x.png", ok=False)
    assert r.returncode == 2 and "--scale" in r.stderr and "build" in r.stderr
    r = run("render", "--scene", sample_scene, *sample_inputs(), "-o", tmp_path / "x.png", ok=False)
    assert r.returncode == 2
    r = run("render", "--scene", SAMPLES / "parcels.gpkg", "-o", tmp_path / "x.png", ok=False)
    assert r.returncode == 1 and "not a terrascene scene file" in r.stderr and "parcels.gpkg" in r.stderr
    r = run("render", "--scene", tmp_path / "missing.gpkg", "-o", tmp_path / "x.png", ok=False)
    assert r.returncode == 1 and "missing.gpkg" in r.stderr
    r = run("build", *sample_inputs(), "-o", SAMPLES / "parcels.gpkg", ok=False)
    assert r.returncode != 0 and (SAMPLES / "parcels.gpkg").stat().st_size > 0
    # a damaged array is named, not rendered
    bad = tmp_path / "bad.gpkg"
    shutil.copy(sample_scene, bad)
    ds = ogr.Open(str(bad), update=1)
    ds.ExecuteSQL("UPDATE terrascene_arrays SET count = count + 1 WHERE name = 'tin_tri'")
    ds = None
    r = run("render", "--scene", bad, "-o", tmp_path / "x.png", ok=False)
    assert r.returncode == 1 and "tin_tri" in r.stderr and "damaged" in r.stderr


# ---- a DEM scene -------------------------------------------------------------------

def srs(epsg):
    s = osr.SpatialReference()
    s.ImportFromEPSG(epsg)
    s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return s


def land(x, y, seed=11):
    rng = np.random.default_rng(seed)
    z = 30 + 0.025 * (x - X0) - 0.015 * (y - Y0)
    z = z + 2.5 * np.sin((x - X0) / 83.0) * np.cos((y - Y0) / 121.0)
    for _ in range(10):
        cx, cy = X0 + rng.uniform(0, 700), Y0 + rng.uniform(0, 500)
        r, a = rng.uniform(20, 50), rng.uniform(-1.0, 1.0)
        z = z + a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))
    return z


def texture_png(path, rgb, seed, alpha=False):
    rng = np.random.default_rng(seed)
    n = 64
    base = np.array(rgb, float)[:, None, None] + rng.normal(0, 18, (3, n, n))
    rows = (np.arange(n) // 4) % 2  # crop rows
    base = base * (0.85 + 0.15 * rows[None, :, None])
    bands = [np.clip(base, 0, 255).astype(np.uint8)[k] for k in range(3)]
    if alpha:
        bands.append(np.where(rng.uniform(size=(n, n)) < 0.1, 0, 255).astype(np.uint8))
    mem = gdal.GetDriverByName("MEM").Create("", n, n, len(bands), gdal.GDT_Byte)
    for k, b in enumerate(bands):
        mem.GetRasterBand(k + 1).WriteArray(b)
    gdal.GetDriverByName("PNG").CreateCopy(str(path), mem)


@pytest.fixture(scope="module")
def dem_inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene_dem")
    cell = 5.0
    w, h = 160, 120  # 800 x 600 m
    xs = X0 - 50 + cell * (np.arange(w) + 0.5)
    ys = Y0 + 550 - cell * (np.arange(h) + 0.5)
    z = land(xs[None, :], ys[:, None]).astype(np.float32)
    z[40:44, 60:66] = -9999  # a nodata hole
    ds = gdal.GetDriverByName("GTiff").Create(str(d / "dem.tif"), w, h, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((X0 - 50, cell, 0, Y0 + 550, 0, -cell))
    ds.SetProjection(srs(32638).ExportToWkt())
    ds.GetRasterBand(1).SetNoDataValue(-9999)
    ds.GetRasterBand(1).WriteArray(z)
    ds = None
    rng = np.random.default_rng(5)
    size = 90.0
    cx = X0 + size * np.arange(8)[None, :] + rng.uniform(-15, 15, (6, 8))
    cy = Y0 + size * np.arange(6)[:, None] + rng.uniform(-15, 15, (6, 8))
    pd = ogr.GetDriverByName("GPKG").CreateDataSource(str(d / "parcels.gpkg"))
    lyr = pd.CreateLayer("parcels", srs(32638), ogr.wkbPolygon)
    veg = ("corn", "wheat", "barley", "unused")
    for v in veg:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    for j in range(5):
        for i in range(7):
            if rng.uniform() < 0.15:
                continue  # gaps
            ring = ogr.Geometry(ogr.wkbLinearRing)
            for a, b in ((j, i), (j, i + 1), (j + 1, i + 1), (j + 1, i), (j, i)):
                ring.AddPoint_2D(float(cx[a, b]), float(cy[a, b]))
            p = ogr.Geometry(ogr.wkbPolygon)
            p.AddGeometry(ring)
            f = ogr.Feature(lyr.GetLayerDefn())
            f.SetGeometry(p)
            for v in veg:
                f.SetField(v, float(rng.uniform(0, 5000)))
            lyr.CreateFeature(f)
    pd = None
    (d / "tex").mkdir()
    for k, (v, rgb) in enumerate((("corn", (70, 140, 40)), ("wheat", (200, 180, 90)),
                                  ("barley", (160, 170, 80)), ("unused", (120, 95, 70)))):
        texture_png(d / "tex" / (v + ".png"), rgb, k, alpha=(v == "barley"))
    (d / "textures.csv").write_text("id,vegetation,path\n" + "".join(
        "%d,%s,tex/%s.png\n" % (k + 1, v, v) for k, v in enumerate(veg)))
    return d, ["--parcels", d / "parcels.gpkg", "--elevation", d / "dem.tif", "--textures",
               d / "textures.csv", "--quiet"]


def test_render_scene_is_pixel_identical_on_a_dem_scene(tmp_path, dem_inputs):
    d, inputs = dem_inputs
    run("build", *inputs, "-o", tmp_path / "dem_scene.gpkg")
    for k, view in enumerate([("--width", "320", "--height", "200"),
                              ("--width", "200", "--height", "200", "--azimuth", "120", "--tilt", "70",
                               "--method", "projection", "--outlines")]):
        o = render_both(tmp_path, inputs, tmp_path / "dem_scene.gpkg", "d%d" % k, *view)
        assert o["inputs"] == o["scene"]
        ids = np.frombuffer(o["scene"][2], "<i8")
        assert (ids >= 0).sum() > ids.size // 10
    ds = ogr.Open(str(tmp_path / "dem_scene.gpkg"))
    recs = {f.GetField("role") for f in ds.GetLayerByName("terrascene_inputs")}
    assert recs == {"parcels", "elevation", "textures", "texture image"}


# ---- many views from one build (issue 17 item 2) ------------------------------------

def png_rgb(path):
    a = gdal.Open(str(path)).ReadAsArray()
    return np.moveaxis(a[:3], 0, -1).astype(int)


def test_views_csv_rows_render_as_the_same_options_on_the_command_line(tmp_path, sample_scene):
    (tmp_path / "views.csv").write_text(
        "name,azimuth,tilt,target,pos,look,vfov\n"
        "north,0,40,,,,\n"
        "\n"
        "low-east,90,75,\"446400,3593800,30\",,,35\n"
        "eye,,,,\"446000 3593200 500\",\"446400,3593800,30\",\n")
    size = ("--width", "160", "--height", "100", "--spp", "1")
    r = run("render", "--scene", sample_scene, "--views", tmp_path / "views.csv", "-o", tmp_path / "v.png",
            "--ids", tmp_path / "v.i64", *size)
    assert sorted(p.name for p in tmp_path.glob("v_*")) == sorted(
        ["v_north.png", "v_low-east.png", "v_eye.png", "v_north.i64", "v_low-east.i64", "v_eye.i64"])
    single = {"north": ("--azimuth", "0", "--tilt", "40"),
              "low-east": ("--azimuth", "90", "--tilt", "75", "--target", "446400,3593800,30", "--vfov", "35"),
              "eye": ("--pos", "446000,3593200,500", "--look", "446400,3593800,30")}
    for name, opts in single.items():
        run("render", "--scene", sample_scene, "-o", tmp_path / ("s_%s.png" % name), *size, *opts)
        assert (tmp_path / ("v_%s.png" % name)).read_bytes() == (tmp_path / ("s_%s.png" % name)).read_bytes(), name
    assert len({(tmp_path / ("v_%s.png" % n)).read_bytes() for n in single}) == 3
    # the command line's options are every row's defaults: a row without tilt takes --tilt
    (tmp_path / "v2.csv").write_text("name,azimuth\na,30\n")
    run("render", "--scene", sample_scene, "--views", tmp_path / "v2.csv", "--tilt", "20", "-o", tmp_path / "w.png",
        *size)
    run("render", "--scene", sample_scene, "--azimuth", "30", "--tilt", "20", "-o", tmp_path / "w1.png", *size)
    assert (tmp_path / "w_a.png").read_bytes() == (tmp_path / "w1.png").read_bytes()


@pytest.mark.parametrize("text,where", [
    ("name,azimuth,bogus\na,1,2\n", "line 1, column bogus"),
    ("name,azimuth,tilt\na,10,20\nb,10,4x0\n", "line 3, column tilt"),
    ("name,tilt\na,200\n", "line 2, column tilt"),
    ("name,target\na,\"1,2\"\n", "line 2, column target"),
    ("name,azimuth\na,1\na,2\n", "line 3, column name"),
    ("name,azimuth\nx/y,1\n", "line 2, column name"),
    ("azimuth,tilt\n10,20\n", "line 1"),
    ("name,pos\na,\"1,2,3\"\n", "line 2, column look"),
    ("name,azimuth\n\"a,1\n", "line 2"),
])
def test_views_csv_errors_name_the_line_and_column(tmp_path, sample_scene, text, where):
    (tmp_path / "views.csv").write_text(text)
    r = run("render", "--scene", sample_scene, "--views", tmp_path / "views.csv", "-o", tmp_path / "v.png", ok=False)
    assert r.returncode != 0 and "views.csv " + where in r.stderr, r.stderr
    assert not list(tmp_path.glob("v_*"))


def test_orbit_writes_n_frames_and_an_animation_an_independent_reader_counts(tmp_path, sample_scene):
    size = ("--width", "96", "--height", "60", "--spp", "1")
    run("render", "--scene", sample_scene, "--orbit", "36", "--animation", tmp_path / "orbit.gif", "-o",
        tmp_path / "f.png", "--fps", "12.5", *size, "--quiet")
    frames = sorted(tmp_path.glob("f_*.png"))
    assert [p.name for p in frames] == ["f_%03d.png" % k for k in range(36)]
    # ImageMagick reads the GIF: 36 frames of 96 x 60, 8/100 s each
    ident = subprocess.run(["identify", "-format", "%w %h %T\n", str(tmp_path / "orbit.gif")], capture_output=True,
                           text=True, check=True).stdout.split("\n")
    ident = [l for l in ident if l.strip()]
    assert len(ident) == 36 and all(l == "96 60 8" for l in ident)
    # frame 0 is the default view (the orbit starts at its azimuth): equal
    # up to the rounding of turning its camera into an orbit request
    run("render", "--scene", sample_scene, "-o", tmp_path / "d.png", *size)
    d = np.abs(png_rgb(frames[0]) - png_rgb(tmp_path / "d.png"))
    assert (d == 0).mean() > 0.99 and d.mean() < 0.5
    # a full turn: frame k and its opposite differ, neighbours are alike
    imgs = [png_rgb(p) for p in frames]
    near = np.mean([np.abs(imgs[k] - imgs[k + 1]).mean() for k in range(35)])
    far = np.mean([np.abs(imgs[k] - imgs[(k + 18) % 36]).mean() for k in range(36)])
    assert far > 1.5 * near
    # the GIF frame is the PNG frame within the 256-colour quantisation
    gds = gdal.Open(str(tmp_path / "orbit.gif"))  # GDAL: one paletted band per frame
    assert gds.RasterCount == 36
    ct = gds.GetRasterBand(1).GetColorTable()
    lut = np.array([ct.GetColorEntry(i)[:3] for i in range(ct.GetCount())])
    g = lut[gds.GetRasterBand(1).ReadAsArray()]
    assert np.abs(g.astype(int) - imgs[0]).mean() < 12


def test_animation_only_and_usage_errors(tmp_path, sample_scene):
    size = ("--width", "64", "--height", "40", "--spp", "1")
    run("render", "--scene", sample_scene, "--orbit", "3", "--animation", tmp_path / "a.gif", *size, "--quiet")
    assert (tmp_path / "a.gif").stat().st_size > 0 and not list(tmp_path.glob("*.png"))
    r = run("render", "--scene", sample_scene, "--animation", tmp_path / "b.gif", *size, ok=False)
    assert r.returncode == 2 and "--views or --orbit" in r.stderr
    r = run("render", "--scene", sample_scene, "--orbit", "3", "--animation", tmp_path / "b.png", *size, ok=False)
    assert r.returncode == 1 and "b.png" in r.stderr and not (tmp_path / "b.png").exists()
    r = run("render", "--scene", sample_scene, "--orbit", "0", "-o", tmp_path / "c.png", ok=False)
    assert r.returncode == 2


# ---- print-size stills by bands (issue 17 item 3) ------------------------------------

def read_px(path):
    return gdal.Open(str(path)).ReadAsArray()


@pytest.mark.parametrize("opts", [
    (),
    ("--spp", "1", "--outlines"),
    ("--spp", "9", "--transparent", "--shadows"),
    ("--spp", "16", "--filter", "box", "--method", "projection"),
    ("--preview", "--haze", "1"),
    ("--ortho", "--height", "190"),
])
@pytest.mark.parametrize("ext", ["png", "tif"])
def test_banded_render_is_pixel_identical_to_the_whole_image(tmp_path, sample_scene, opts, ext):
    size = ("--width", "250", "--height", "171") if "--height" not in opts else ("--width", "250")
    if "--ortho" in opts and ext == "tif":
        pytest.skip("an --ortho GeoTIFF is written whole (georeferenced), not by bands")
    outs = {}
    for b in ("0", "16", "48", "160"):
        p = tmp_path / ("b%s" % b)
        run("render", "--scene", sample_scene, "-o", "%s.%s" % (p, ext), "--depth", str(p) + ".f32", "--ids",
            str(p) + ".i64", "--tris", str(p) + ".i32", "--band-rows", b, "--stats", *size, *opts, "--quiet")
        outs[b] = (read_px("%s.%s" % (p, ext)).tobytes(),) + tuple(
            Path(str(p) + e).read_bytes() for e in (".f32", ".i64", ".i32"))
    for b in ("16", "48", "160"):
        assert outs[b] == outs["0"], b
    ids = np.frombuffer(outs["0"][2], "<i8")
    assert (ids >= 0).sum() > ids.size // 5


def test_banding_is_automatic_above_16_mpx_and_bad_band_rows_are_refused(tmp_path, sample_scene):
    r = run("render", "--scene", sample_scene, "-o", tmp_path / "big.png", "--width", "4112", "--height", "4096",
            "--spp", "1", "--stats", "--quiet")
    st = json.loads([l for l in r.stderr.splitlines() if l.startswith("{")][-1])
    assert st["bands"] == 16 and st["rays"] == 4112 * 4096
    g = gdal.Open(str(tmp_path / "big.png"))
    assert (g.RasterXSize, g.RasterYSize) == (4112, 4096)
    r = run("render", "--scene", sample_scene, "-o", tmp_path / "x.png", "--band-rows", "20", ok=False)
    assert r.returncode == 2 and "--band-rows" in r.stderr


def test_scene_without_a_texture_table_renders_as_from_its_inputs(tmp_path):
    inputs = ["--parcels", SAMPLES / "parcels.gpkg", "--elevation", SAMPLES / "elevation.gpkg", "--quiet"]
    run("build", *inputs, "-o", tmp_path / "plain.gpkg", "--scale", "metric:10", "--refine", "20")
    for view in (("--shade", "unlit"), ("--shade", "stretch", "--outlines")):
        o = render_both(tmp_path, inputs + ["--scale", "metric:10", "--refine", "20"], tmp_path / "plain.gpkg", "p",
                        "--width", "120", "--height", "80", *view)
        assert o["inputs"] == o["scene"]
    ds = ogr.Open(str(tmp_path / "plain.gpkg"))
    kv = {f.GetField("key"): f.GetField("value") for f in ds.GetLayerByName("terrascene_settings")}
    assert kv["selected"] == "0" and kv["flatten_scale"] == "metric" and kv["flatten_refine"] == "20"
    assert kv["build.metres_per_repeat"] == "10" and ds.GetLayerByName("textures").GetFeatureCount() == 0
