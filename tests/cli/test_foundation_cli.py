"""CLI tests of the foundation: `terrascene info` and `terrascene select`.

Drives build/terrascene on samples/hilla and on small fixture files written
here with osgeo.ogr into a temporary folder (GeoPackage, Shapefile,
GeoJSON).  Expected values are recomputed independently with osgeo.ogr /
osr from the files themselves, never taken from an earlier run.  Every bad
input must give a non-zero exit, a message naming the file / layer / fid /
field, and leave every file byte-identical.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_foundation_cli.py
GPL-2.0-or-later.
"""
import csv
import hashlib
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from osgeo import ogr, osr, gdal

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
VEG = ["corn", "wheat", "barley", "unused"]


# ---------------------------------------------------------------- helpers
def run(*args, env=None, cwd=None):
    e = dict(os.environ)
    e.pop("TERRASCENE_TEST_FAIL_WRITE_AFTER", None)
    if env:
        e.update(env)
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True,
                          env=e, cwd=cwd, timeout=120)


def run_json(*args, **kw):
    p = run(*args, **kw)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout), p


def tree_hashes(folder):
    out = {}
    for dirpath, _, files in os.walk(folder):
        for f in files:
            p = os.path.join(dirpath, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def assert_fails(proc, *needles):
    """Non-zero exit, nothing on stdout, a message on stderr naming each needle."""
    assert proc.returncode != 0, proc.stdout
    assert proc.stdout.strip() == "", proc.stdout
    err = proc.stderr
    assert err.strip(), "no message"
    for n in needles:
        assert str(n) in err, f"{n!r} not in message: {err}"


def srs_of(epsg):
    if epsg is None:
        return None
    s = osr.SpatialReference()
    s.ImportFromEPSG(epsg)
    return s


def make_layer(path, driver, feats, fields, epsg=32638, geom=ogr.wkbPolygon, layer=None):
    """feats: list of (wkt or None, {field: value or None})."""
    drv = ogr.GetDriverByName(driver)
    ds = drv.CreateDataSource(str(path))
    lyr = ds.CreateLayer(layer or Path(path).stem, srs_of(epsg), geom)
    for name, t in fields:
        lyr.CreateField(ogr.FieldDefn(name, t))
    defn = lyr.GetLayerDefn()
    for wkt, vals in feats:
        f = ogr.Feature(defn)
        for k, v in vals.items():
            if v is None:
                f.SetFieldNull(k)
            else:
                f.SetField(k, v)
        if wkt is not None:
            f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        lyr.CreateFeature(f)
    ds = None
    return path


def square(x, y, s=100.0):
    return f"POLYGON(({x} {y},{x+s} {y},{x+s} {y+s},{x} {y+s},{x} {y}))"


X0, Y0 = 446000.0, 3593000.0  # UTM 38N near Hilla

# (geometry, areas): a tie (corn = wheat -> corn, the earlier row), all-zero,
# all-NULL, a hole, a MultiPolygon.
BASE_PARCELS = [
    (square(X0, Y0), {"corn": 6000.0, "wheat": 3000.0, "barley": 1000.0, "unused": 0.0}),
    (square(X0 + 100, Y0), {"corn": 1000.0, "wheat": 8000.0, "barley": 1000.0, "unused": 0.0}),
    (square(X0 + 200, Y0), {"corn": 4500.0, "wheat": 4500.0, "barley": 1000.0, "unused": 0.0}),
    (square(X0, Y0 + 100), {"corn": 0.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0}),
    (square(X0 + 100, Y0 + 100), {"corn": None, "wheat": None, "barley": None, "unused": None}),
    (f"POLYGON(({X0+200} {Y0+100},{X0+300} {Y0+100},{X0+300} {Y0+200},{X0+200} {Y0+200},"
     f"{X0+200} {Y0+100}),({X0+230} {Y0+130},{X0+260} {Y0+130},{X0+260} {Y0+160},"
     f"{X0+230} {Y0+160},{X0+230} {Y0+130}))",
     {"corn": 100.0, "wheat": 200.0, "barley": 9000.0, "unused": 0.0}),
    (f"MULTIPOLYGON((({X0} {Y0+200},{X0+50} {Y0+200},{X0+50} {Y0+250},{X0} {Y0+250},"
     f"{X0} {Y0+200})),(({X0+60} {Y0+200},{X0+100} {Y0+200},{X0+100} {Y0+250},"
     f"{X0+60} {Y0+250},{X0+60} {Y0+200})))",
     {"corn": 0.0, "wheat": 0.0, "barley": 0.0, "unused": 4500.0}),
]
AREA_FIELDS = [(v, ogr.OFTReal) for v in VEG]


def make_textures(folder, rows=None, name="textures.csv"):
    """A texture table with relative paths and copies of the sample images."""
    tex = Path(folder) / "tex"
    tex.mkdir(exist_ok=True)
    for f in ("corn", "wheat", "barley", "soil"):
        shutil.copy(SAMPLE / "textures" / f"{f}.png", tex / f"{f}.png")
    if rows is None:
        rows = [(1, "corn", "tex/corn.png"), (2, "wheat", "tex/wheat.png"),
                (3, "barley", "tex/barley.png"), (4, "unused", "tex/soil.png")]
    p = Path(folder) / name
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["id", "vegetation", "path"])
        w.writerows(rows)
    return p


def make_points(path, pts, epsg=32638, driver="GPKG", z_field=None):
    if z_field:
        feats = [(f"POINT({x} {y})", {z_field: z}) for x, y, z in pts]
        return make_layer(path, driver, feats, [(z_field, ogr.OFTReal)], epsg, ogr.wkbPoint)
    drv = ogr.GetDriverByName(driver)
    ds = drv.CreateDataSource(str(path))
    lyr = ds.CreateLayer(Path(path).stem, srs_of(epsg), ogr.wkbPoint25D)
    for x, y, z in pts:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(x, y, z)  # also NaN / inf, which WKT cannot carry
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    return path


def grid_points(n=5, z=lambda i, j: 30.0 + i + 0.5 * j):
    return [(X0 - 50 + 100 * i, Y0 - 50 + 100 * j, z(i, j)) for i in range(n) for j in range(n)]


def read_table(path):
    base = os.path.dirname(os.path.abspath(path))
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [(int(r["id"]), r["vegetation"], os.path.normpath(os.path.join(base, r["path"])))
            for r in rows]


def expected_selection(spec, table, veg=VEG, unused="unused"):
    """fid -> (vegetation, texture path), recomputed from the layer with ogr."""
    path, _, layer = str(spec).rpartition(":") if not os.path.exists(str(spec)) else (str(spec), "", "")
    ds = ogr.Open(path)
    lyr = ds.GetLayerByName(layer) if layer else ds.GetLayer(0)
    order = {v: i for i, (_, v, _) in enumerate(table)}
    paths = {v: p for _, v, p in table}
    out = {}
    for f in lyr:
        vals = []
        for v in veg:
            a = None if f.IsFieldNull(v) else f.GetField(v)
            vals.append(0.0 if a is None else float(a))
        best = max(vals)
        if best <= 0:
            choice = unused
        else:
            cands = [v for v, a in zip(veg, vals) if a == best]
            choice = min(cands, key=lambda v: order[v])
        out[f.GetFID()] = (choice, paths[choice])
    return out


@pytest.fixture(scope="module", autouse=True)
def built():
    assert BIN.exists(), "build/terrascene missing: run make first"


@pytest.fixture
def sample_guard():
    before = tree_hashes(SAMPLE)
    yield
    assert tree_hashes(SAMPLE) == before, "samples/hilla changed"


@pytest.fixture
def fx(tmp_path):
    """A fixture folder: parcels in three formats, points, texture table."""
    make_layer(tmp_path / "parcels.gpkg", "GPKG", BASE_PARCELS, AREA_FIELDS, layer="parcels")
    make_layer(tmp_path / "parcels.shp", "ESRI Shapefile", BASE_PARCELS, AREA_FIELDS)
    make_layer(tmp_path / "parcels.geojson", "GeoJSON", BASE_PARCELS, AREA_FIELDS)
    make_points(tmp_path / "points.gpkg", grid_points())
    make_textures(tmp_path)
    return tmp_path


# ---------------------------------------------------------------- help
@pytest.mark.parametrize("cmd", ["info", "select"])
def test_help(cmd):
    p = run(cmd, "--help")
    assert p.returncode == 0
    for opt in ["--parcels", "--veg", "--elevation", "--z-field", "--textures", "--crs",
                "--assume-crs", "--z-scale", "--json"]:
        assert opt in p.stdout
    if cmd == "select":
        assert "--write" in p.stdout


def test_unknown_option_is_usage_error():
    p = run("info", "--bogus")
    assert p.returncode == 2
    assert "--bogus" in p.stderr


# ---------------------------------------------------------------- samples/hilla
def sample_extent():
    xs = []
    for name in ("parcels.gpkg", "elevation.gpkg"):
        ds = ogr.Open(str(SAMPLE / name))
        lyr = ds.GetLayer(0)
        for f in lyr:
            g = f.GetGeometryRef()
            xs.append(g.GetEnvelope())
    return [min(e[0] for e in xs), min(e[2] for e in xs), max(e[1] for e in xs),
            max(e[3] for e in xs)]


def count_points(path):
    ds = ogr.Open(str(path))
    n = 0
    for f in ds.GetLayer(0):
        g = f.GetGeometryRef()
        n += g.GetGeometryCount() if g.GetGeometryType() in (ogr.wkbMultiPoint, ogr.wkbMultiPoint25D) else 1
    return n


def test_info_sample(sample_guard):
    out, _ = run_json("info", "--json", "--parcels", SAMPLE / "parcels.gpkg",
                      "--elevation", SAMPLE / "elevation.gpkg",
                      "--textures", SAMPLE / "textures.csv")
    ds = ogr.Open(str(SAMPLE / "parcels.gpkg"))
    assert out["parcels"] == ds.GetLayer(0).GetFeatureCount()
    assert out["points"] == count_points(SAMPLE / "elevation.gpkg")
    with open(SAMPLE / "textures.csv") as fh:
        assert out["textures"] == len(fh.read().strip().splitlines()) - 1
    assert out["crs"] == "EPSG:32638"
    assert out["vegetation_fields"] == VEG
    assert out["parcels_layer"] == ds.GetLayer(0).GetName()
    assert out["parcels_driver"] == "GPKG"
    assert out["elevation"] == {"kind": "points", "items": out["points"]}
    for a, b in zip(out["extent"], sample_extent()):
        assert a == pytest.approx(b, abs=1e-6)


def test_select_sample_matches_independent_computation(sample_guard):
    out, _ = run_json("select", "--json", "--parcels", SAMPLE / "parcels.gpkg",
                      "--textures", SAMPLE / "textures.csv")
    exp = expected_selection(SAMPLE / "parcels.gpkg", read_table(SAMPLE / "textures.csv"))
    got = {p["fid"]: (p["vegetation"], p["texture"]) for p in out["parcels"]}
    assert len(out["parcels"]) == len(exp)
    assert got == exp
    assert all(os.path.isabs(p["texture"]) for p in out["parcels"])
    assert out["written"] is False


def test_select_write_gpkg_sample_copy(tmp_path, sample_guard):
    shutil.copy(SAMPLE / "parcels.gpkg", tmp_path / "parcels.gpkg")
    out, _ = run_json("select", "--write", "--json", "--parcels", tmp_path / "parcels.gpkg",
                      "--textures", SAMPLE / "textures.csv")
    assert out["written"] is True and out["field"] == "Texture_image"
    exp = expected_selection(tmp_path / "parcels.gpkg", read_table(SAMPLE / "textures.csv"))
    ds = ogr.Open(str(tmp_path / "parcels.gpkg"))
    got = {f.GetFID(): f.GetField("Texture_image") for f in ds.GetLayer(0)}
    assert got == {fid: p for fid, (_, p) in exp.items()}
    ds = None
    # a second write replaces the values (field exists now)
    run_json("select", "--write", "--json", "--parcels", tmp_path / "parcels.gpkg",
             "--textures", SAMPLE / "textures.csv")


# ---------------------------------------------------------------- formats
@pytest.mark.parametrize("name", ["parcels.gpkg", "parcels.gpkg:parcels", "parcels.shp",
                                  "parcels.geojson"])
def test_select_formats(fx, name):
    before = tree_hashes(fx)
    out, _ = run_json("select", "--json", "--parcels", fx / name, "--textures",
                      fx / "textures.csv")
    exp = expected_selection(fx / name, read_table(fx / "textures.csv"))
    got = {p["fid"]: (p["vegetation"], p["texture"]) for p in out["parcels"]}
    assert got == exp
    vegs = [p["vegetation"] for p in out["parcels"]]
    # the tie (corn = wheat) goes to corn, the earlier row; zero and NULL -> unused
    assert vegs == ["corn", "wheat", "corn", "unused", "unused", "barley", "unused"]
    assert tree_hashes(fx) == before


def test_info_fixture_extent_and_points(fx):
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation",
                      fx / "points.gpkg")
    assert out["parcels"] == 7
    assert out["points"] == 25
    assert out["textures"] == 0
    assert out["crs"] == "EPSG:32638"
    assert out["extent"] == pytest.approx([X0 - 50, Y0 - 50, X0 + 350, Y0 + 350], abs=1e-9)


def test_multipoint_exploded_and_z_field(fx):
    mp = "MULTIPOINT Z (" + ",".join(f"({x} {y} {z})" for x, y, z in grid_points(3)) + ")"
    make_layer(fx / "mp.gpkg", "GPKG", [(mp, {})], [], 32638, ogr.wkbMultiPoint25D)
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "mp.gpkg")
    assert out["points"] == 9
    make_points(fx / "zf.gpkg", grid_points(4), z_field="elev")
    p = run("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "zf.gpkg")
    assert_fails(p, "zf.gpkg", "no Z", "--z-field", "elev")
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation",
                      fx / "zf.gpkg", "--z-field", "elev")
    assert out["points"] == 16


def test_tin_layer_and_dem_raster_as_elevation(fx):
    tris = []
    for x, y in [(X0, Y0), (X0 + 100, Y0)]:
        tris.append((f"POLYGON Z (({x} {y} 1,{x+100} {y} 2,{x} {y+100} 3,{x} {y} 1))", {}))
    make_layer(fx / "tin.gpkg", "GPKG", tris, [], 32638, ogr.wkbPolygon25D)
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "tin.gpkg")
    assert out["parcels"] == 7
    assert out["elevation"] == {"kind": "tin", "items": 2}
    drv = gdal.GetDriverByName("GTiff")
    ds = drv.Create(str(fx / "dem.tif"), 8, 6, 1, gdal.GDT_Float32)
    ds.SetGeoTransform([X0 - 100, 75, 0, Y0 + 400, 0, -100])
    ds.SetProjection(srs_of(32638).ExportToWkt())
    ds.GetRasterBand(1).Fill(12.5)
    ds = None
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "dem.tif")
    assert out["parcels"] == 7
    assert out["elevation"] == {"kind": "dem", "items": 48}


# ---------------------------------------------------------------- CRS rules
def test_geographic_parcels_get_utm_of_centre(fx):
    # the fixture reprojected to EPSG:4326 (GeoJSON)
    src = ogr.Open(str(fx / "parcels.gpkg"))
    geo = srs_of(4326)
    geo.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)  # lon, lat as GeoJSON stores
    tr = osr.CoordinateTransformation(srs_of(32638), geo)
    feats = []
    for f in src.GetLayer(0):
        g = f.GetGeometryRef().Clone()
        g.Transform(tr)
        feats.append((g.ExportToWkt(), {v: f.GetField(v) for v in VEG}))
    make_layer(fx / "geo.geojson", "GeoJSON", feats, AREA_FIELDS, 4326)
    out, _ = run_json("info", "--json", "--parcels", fx / "geo.geojson")
    assert out["crs"] == "EPSG:32638"
    # back in UTM the extent is the original one (to PROJ round-trip precision)
    assert out["extent"] == pytest.approx([X0, Y0, X0 + 300, Y0 + 250], abs=1e-3)
    out, _ = run_json("info", "--json", "--parcels", fx / "geo.geojson", "--crs", "EPSG:32639")
    assert out["crs"] == "EPSG:32639"


def test_feet_crs_gets_utm(tmp_path):
    # NAD83 / California zone 5 (ftUS), parcels near Los Angeles -> UTM 11N
    tr = osr.CoordinateTransformation(srs_of(4326), srs_of(2229))
    tr_in = srs_of(4326)
    tr_in.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    tr = osr.CoordinateTransformation(tr_in, srs_of(2229))
    x, y, _ = tr.TransformPoint(-118.25, 34.05)
    make_layer(tmp_path / "ft.gpkg", "GPKG", [(square(x, y, 300.0), {"corn": 1.0})],
               [("corn", ogr.OFTReal)], 2229)
    out, _ = run_json("info", "--json", "--parcels", tmp_path / "ft.gpkg", "--veg", "corn")
    assert out["crs"] == "EPSG:32611"


def test_points_in_other_crs_are_reprojected(fx):
    tr_in = srs_of(32638)
    out_srs = srs_of(4326)
    out_srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    tr = osr.CoordinateTransformation(tr_in, out_srs)
    pts = []
    for x, y, z in grid_points():
        lon, lat, _ = tr.TransformPoint(x, y)
        pts.append((lon, lat, z))
    make_points(fx / "pts4326.geojson", pts, 4326, "GeoJSON")
    out, _ = run_json("info", "--json", "--parcels", fx / "parcels.gpkg", "--elevation",
                      fx / "pts4326.geojson")
    assert out["points"] == 25
    assert out["extent"] == pytest.approx([X0 - 50, Y0 - 50, X0 + 350, Y0 + 350], abs=1e-3)


@pytest.mark.parametrize("name", ["nocrs.shp", "nocrs.gpkg", "nocrs_cart.gpkg"])
def test_missing_crs_is_error_unless_assumed(tmp_path, name):
    path = tmp_path / name
    if name.endswith(".shp"):
        make_layer(path, "ESRI Shapefile", BASE_PARCELS, AREA_FIELDS, epsg=None)
        assert not (tmp_path / "nocrs.prj").exists()
    else:
        # GeoPackage layers without a CRS: srs_id 0 ("Undefined geographic
        # SRS", what GDAL and QGIS write) or -1 ("Undefined Cartesian SRS")
        make_layer(path, "GPKG", BASE_PARCELS, AREA_FIELDS, epsg=None)
        if name == "nocrs_cart.gpkg":
            import sqlite3
            con = sqlite3.connect(path)
            con.execute("UPDATE gpkg_geometry_columns SET srs_id = -1")
            con.execute("UPDATE gpkg_contents SET srs_id = -1")
            con.commit()
            con.close()
    before = tree_hashes(tmp_path)
    p = run("info", "--json", "--parcels", path)
    assert_fails(p, name, "no CRS", "--assume-crs")
    out, _ = run_json("info", "--json", "--parcels", path, "--assume-crs", "EPSG:32638")
    assert out["crs"] == "EPSG:32638"
    assert tree_hashes(tmp_path) == before


# ---------------------------------------------------------------- bad inputs
def check_bad(folder, args, *needles, max_lines=3):
    before = tree_hashes(folder)
    p = run(*args)
    assert_fails(p, *needles)
    assert len(p.stderr.strip().splitlines()) <= max_lines, p.stderr
    assert tree_hashes(folder) == before, "a file changed"
    return p


def test_bad_missing_file(fx):
    check_bad(fx, ["info", "--parcels", fx / "nope.gpkg"], "nope.gpkg", "does not exist")
    check_bad(fx, ["select", "--parcels", fx / "parcels.gpkg", "--textures", fx / "none.csv"],
              "none.csv", "does not exist")
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "no.gpkg"],
              "no.gpkg", "does not exist")


def test_bad_unknown_layer(fx):
    check_bad(fx, ["info", "--parcels", f"{fx / 'parcels.gpkg'}:fields"], "parcels.gpkg",
              "no layer 'fields'", "'parcels'")


def test_bad_points_as_parcels(fx, sample_guard):
    check_bad(fx, ["info", "--parcels", fx / "points.gpkg"], "points.gpkg", "Point",
              "not polygons")
    check_bad(SAMPLE, ["info", "--parcels", SAMPLE / "elevation.gpkg"], "elevation.gpkg",
              "not polygons")


def test_bad_missing_and_nonnumeric_vegetation_field(fx):
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--veg", "corn,rice,oats"],
              "parcels.gpkg", "layer 'parcels'", "'rice'", "'oats'")
    feats = [(square(X0, Y0), {"corn": "lots", "wheat": 1.0})]
    make_layer(fx / "str.gpkg", "GPKG", feats, [("corn", ogr.OFTString), ("wheat", ogr.OFTReal)])
    check_bad(fx, ["info", "--parcels", fx / "str.gpkg", "--veg", "corn,wheat"], "str.gpkg",
              "'corn'", "not numeric")


@pytest.mark.parametrize("value,word", [(-5.0, "negative"), (float("inf"), "infinite")])
def test_bad_area_values_gpkg(fx, value, word):
    feats = list(BASE_PARCELS)
    feats[2] = (feats[2][0], dict(feats[2][1], wheat=value))
    make_layer(fx / "bad.gpkg", "GPKG", feats, AREA_FIELDS, layer="parcels")
    check_bad(fx, ["info", "--parcels", fx / "bad.gpkg"], "bad.gpkg", "fid 3", "'wheat'", word)


def test_bad_nan_area_geojson(fx):
    # GeoJSON can hold NaN literally (a GeoPackage stores NaN as NULL)
    text = (fx / "parcels.geojson").read_text()
    d = json.loads(text)
    d["features"][1]["properties"]["barley"] = "NAN_PLACEHOLDER"
    s = json.dumps(d).replace('"NAN_PLACEHOLDER"', "NaN")
    (fx / "nan.geojson").write_text(s)
    p = check_bad(fx, ["info", "--parcels", fx / "nan.geojson"], "nan.geojson", "'barley'", "NaN")
    assert "fid" in p.stderr


def test_bad_empty_and_invalid_geometry(fx):
    feats = list(BASE_PARCELS)
    feats[1] = ("POLYGON EMPTY", feats[1][1])
    make_layer(fx / "empty.gpkg", "GPKG", feats, AREA_FIELDS, layer="parcels")
    check_bad(fx, ["info", "--parcels", fx / "empty.gpkg"], "empty.gpkg", "fid 2", "empty")
    feats = list(BASE_PARCELS)
    feats[4] = (f"POLYGON(({X0} {Y0},{X0+100} {Y0+100},{X0+100} {Y0},{X0} {Y0+100},{X0} {Y0}))",
                feats[4][1])
    make_layer(fx / "bowtie.gpkg", "GPKG", feats, AREA_FIELDS, layer="parcels")
    check_bad(fx, ["info", "--parcels", fx / "bowtie.gpkg"], "bowtie.gpkg", "fid 5", "invalid",
              "Self-intersection")
    feats = list(BASE_PARCELS)
    feats[0] = (None, feats[0][1])
    make_layer(fx / "nogeom.gpkg", "GPKG", feats, AREA_FIELDS, layer="parcels")
    check_bad(fx, ["info", "--parcels", fx / "nogeom.gpkg"], "nogeom.gpkg", "fid 1", "no geometry")


def test_bad_elevation_nan_z_and_collinear(fx):
    pts = grid_points()
    pts[7] = (pts[7][0], pts[7][1], float("nan"))
    make_points(fx / "nanz.gpkg", pts)
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "nanz.gpkg"],
              "nanz.gpkg", "fid 8", "NaN")
    pts = grid_points()
    pts[3] = (pts[3][0], pts[3][1], float("inf"))
    make_points(fx / "infz.gpkg", pts)
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "infz.gpkg"],
              "infz.gpkg", "fid 4", "infinite")
    line = [(X0 + 10 * i, Y0 + 5 * i, 1.0 + i) for i in range(6)]
    make_points(fx / "line.gpkg", line)
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "line.gpkg"],
              "line.gpkg", "fewer than three non-collinear points")
    make_points(fx / "two.gpkg", line[:2])
    check_bad(fx, ["info", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "two.gpkg"],
              "two.gpkg", "fewer than three non-collinear points")


def test_bad_texture_images(fx):
    (fx / "tex" / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nthis is not a png")
    (fx / "tex" / "text.png").write_text("plain text")
    rows = [(1, "corn", "tex/missing.png"), (2, "wheat", "tex/broken.png"),
            (3, "barley", "tex/text.png"), (4, "unused", "tex/soil.png")]
    make_textures(fx, rows, "badimg.csv")
    p = check_bad(fx, ["select", "--parcels", fx / "parcels.gpkg", "--textures", fx / "badimg.csv"],
                  "missing.png", "broken.png", "text.png", max_lines=6)
    assert "soil.png" not in p.stderr


def test_bad_texture_table_duplicates_and_missing_rows(fx):
    rows = [(1, "corn", "tex/corn.png"), (2, "wheat", "tex/wheat.png"),
            (3, "corn", "tex/barley.png"), (4, "unused", "tex/soil.png")]
    make_textures(fx, rows, "dup.csv")
    check_bad(fx, ["select", "--parcels", fx / "parcels.gpkg", "--textures", fx / "dup.csv"],
              "dup.csv", "duplicate", "'corn'")
    rows = [(1, "corn", "tex/corn.png"), (4, "unused", "tex/soil.png")]
    make_textures(fx, rows, "short.csv")
    # every missing vegetation type is listed at once
    check_bad(fx, ["select", "--parcels", fx / "parcels.gpkg", "--textures", fx / "short.csv"],
              "'wheat'", "'barley'")


# ---------------------------------------------------------------- write-back
def expected_paths(fx, spec):
    return {fid: p for fid, (_, p) in expected_selection(spec, read_table(fx / "textures.csv")).items()}


@pytest.mark.parametrize("name,field", [("parcels.gpkg", "Texture_image"),
                                        ("parcels.shp", "Texture_im"),
                                        ("parcels.geojson", "Texture_image")])
def test_write_back_success_reread(fx, name, field):
    p = run("select", "--write", "--json", "--parcels", fx / name, "--textures", fx / "textures.csv")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["written"] is True and out["field"] == field
    if field == "Texture_im":
        assert "Texture_im" in p.stderr and "10 characters" in p.stderr
    ds = ogr.Open(str(fx / name))
    got = {f.GetFID(): f.GetField(field) for f in ds.GetLayer(0)}
    ds = None
    assert got == expected_paths(fx, fx / name)
    assert not [f for f in os.listdir(fx) if f.startswith(".terrascene")]


@pytest.mark.parametrize("name", ["parcels.gpkg", "parcels.shp", "parcels.geojson"])
@pytest.mark.parametrize("after", [0, 3])
def test_write_back_injected_failure_leaves_files_identical(fx, name, after):
    before = tree_hashes(fx)
    p = run("select", "--write", "--json", "--parcels", fx / name, "--textures",
            fx / "textures.csv", env={"TERRASCENE_TEST_FAIL_WRITE_AFTER": str(after)})
    assert_fails(p, "injected", name, "nothing was written")
    assert tree_hashes(fx) == before


def test_write_back_existing_field_of_wrong_type(fx):
    feats = [(w, dict(v, Texture_image=1)) for w, v in BASE_PARCELS]
    make_layer(fx / "wrong.gpkg", "GPKG", feats, AREA_FIELDS + [("Texture_image", ogr.OFTInteger)])
    check_bad(fx, ["select", "--write", "--parcels", fx / "wrong.gpkg", "--textures",
                   fx / "textures.csv"], "wrong.gpkg", "Texture_image", "Integer")


def test_write_back_custom_field_name(fx):
    out, _ = run_json("select", "--write", "--json", "--texture-field", "tex_path",
                      "--parcels", fx / "parcels.gpkg", "--textures", fx / "textures.csv")
    assert out["field"] == "tex_path"
    ds = ogr.Open(str(fx / "parcels.gpkg"))
    got = {f.GetFID(): f.GetField("tex_path") for f in ds.GetLayer(0)}
    assert got == expected_paths(fx, fx / "parcels.gpkg")


def test_without_write_nothing_changes(fx):
    before = tree_hashes(fx)
    run_json("select", "--json", "--parcels", fx / "parcels.shp", "--textures", fx / "textures.csv")
    assert tree_hashes(fx) == before


def test_texture_table_paths_absolute_from_other_cwd(fx, tmp_path_factory):
    other = tmp_path_factory.mktemp("cwd")
    rel_csv = os.path.relpath(fx / "textures.csv", other)
    out, _ = run_json("select", "--json", "--parcels", fx / "parcels.gpkg", "--textures", rel_csv,
                      cwd=other)
    for p in out["parcels"]:
        assert os.path.isabs(p["texture"])
        assert os.path.dirname(p["texture"]) == str(fx / "tex")


def test_texture_table_from_ogr_table(fx):
    # the same table as a non-spatial GeoPackage layer (paths relative to its folder)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(fx / "tt.gpkg"))
    lyr = ds.CreateLayer("textures", None, ogr.wkbNone)
    lyr.CreateField(ogr.FieldDefn("id", ogr.OFTInteger))
    lyr.CreateField(ogr.FieldDefn("vegetation", ogr.OFTString))
    lyr.CreateField(ogr.FieldDefn("path", ogr.OFTString))
    for i, v, pth in [(1, "corn", "tex/corn.png"), (2, "wheat", "tex/wheat.png"),
                      (3, "barley", "tex/barley.png"), (4, "unused", "tex/soil.png")]:
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetField("id", i)
        f.SetField("vegetation", v)
        f.SetField("path", pth)
        lyr.CreateFeature(f)
    ds = None
    out, _ = run_json("select", "--json", "--parcels", fx / "parcels.gpkg", "--textures",
                      f"{fx / 'tt.gpkg'}:textures")
    exp = expected_selection(fx / "parcels.gpkg", read_table(fx / "textures.csv"))
    assert {p["fid"]: (p["vegetation"], p["texture"]) for p in out["parcels"]} == exp


def test_json_escapes_odd_paths(fx):
    odd = fx / 'odd "dir" \\ é\tx'
    odd.mkdir()
    for f in ("corn", "wheat", "barley", "soil"):
        shutil.copy(SAMPLE / "textures" / f"{f}.png", odd / f"{f}.png")
    rows = [(i + 1, v, f"{odd.name}/{f}.png")
            for i, (v, f) in enumerate(zip(VEG, ["corn", "wheat", "barley", "soil"]))]
    make_textures(fx, rows, "odd.csv")
    out, _ = run_json("select", "--json", "--parcels", fx / "parcels.gpkg", "--textures",
                      fx / "odd.csv")
    exp = expected_selection(fx / "parcels.gpkg", read_table(fx / "odd.csv"))
    assert {p["fid"]: (p["vegetation"], p["texture"]) for p in out["parcels"]} == exp
    assert any('"dir"' in p["texture"] for p in out["parcels"])
