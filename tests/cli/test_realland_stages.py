"""The stages besides build / render --scene (select, tin, flatten, compare,
export) tried on messy real-land-like data, as a demanding GIS analyst
would (issue 19's QA; tests/cli/test_scene_realland.py covered the scene
file).

The data come from tests/tools/realland.py (parcels in Web Mercator in a
GeoPackage with non-ASCII names, survey points in UTM 38N whose hull misses
a parcel corner, RGB and RGBA textures), with what each test adds: survey
points recorded twice (a re-surveyed point, or two merged files whose
coordinates went through a reprojection: the same point a few micrometres
to a few millimetres apart, with its own survey noise), an RGBA texture
whose transparent texels hold magenta.

Expected values come from the inputs or an independent computation: the
land's analytic surface (realland.zf) and its slope, compositing done here
with numpy over the ground texture the export writes (the README's rule),
Pillow for PNG pixels, the Khronos glTF Validator for GLB / glTF.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_realland_stages.py
GPL-2.0-or-later.
"""
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr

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




def png_rgba(data):
    from PIL import Image
    im = Image.open(io.BytesIO(data))
    return np.asarray(im.convert("RGBA"))


# ---- export: RGBA textures as the renderer shows them ------------------------------

MAGENTA = (255, 0, 255)


def magenta_rgba_png(path, n=64, seed=11):
    """A barley texture whose transparent texels hold magenta (what many
    editors leave under alpha 0), 10 % fully transparent, 5 % half."""
    rng = np.random.default_rng(seed)
    rgb = np.clip(np.array((160, 170, 80), float)[:, None, None] + rng.normal(0, 15, (3, n, n)), 0, 255)
    u = rng.uniform(size=(n, n))
    a = np.where(u < 0.10, 0, np.where(u < 0.15, 128, 255))
    rgb[:, a == 0] = np.array(MAGENTA, float)[:, None]
    bands = [rgb[k].astype(np.uint8) for k in range(3)] + [a.astype(np.uint8)]
    mem = gdal.GetDriverByName("MEM").Create("", n, n, 4, gdal.GDT_Byte)
    for k, b in enumerate(bands):
        mem.GetRasterBand(k + 1).WriteArray(b)
    gdal.GetDriverByName("PNG").CreateCopy(str(path), mem)
    return np.dstack(bands)


@pytest.fixture(scope="module")
def rgba_land(tmp_path_factory):
    d, inputs = realland.make(tmp_path_factory.mktemp("rgba"))
    src = magenta_rgba_png(d / "images é" / "barley rgba.png")
    return d, inputs, src


def composite(src, ground):
    """The README's rule, here in numpy: rgb = (a rgb + (255 - a) ground + 127) // 255,
    the ground texture tiled texel for texel from the top-left corner."""
    h, w = src.shape[:2]
    g = np.tile(ground[:, :, :3].astype(np.int64), (h // ground.shape[0] + 1, w // ground.shape[1] + 1, 1))[:h, :w]
    a = src[:, :, 3:4].astype(np.int64)
    rgb = (a * src[:, :, :3].astype(np.int64) + (255 - a) * g + 127) // 255
    return np.dstack([rgb, np.full((h, w, 1), 255)]).astype(np.uint8)


def gltf_images(doc, bin_, folder):
    """{material name: (image bytes, ground?)} of a glTF document."""
    out = {}
    for m in doc["materials"]:
        tex = doc["textures"][m["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
        im = doc["images"][tex["source"]]
        if "uri" in im:
            data = (folder / im["uri"]).read_bytes()
        else:
            bv = doc["bufferViews"][im["bufferView"]]
            data = bin_[bv.get("byteOffset", 0):bv.get("byteOffset", 0) + bv["byteLength"]]
        out[m["name"]] = data
    return out


def glb_doc(path):
    b = Path(path).read_bytes()
    n = int.from_bytes(b[12:16], "little")
    doc = json.loads(b[20:20 + n])
    off = 20 + n
    blen = int.from_bytes(b[off:off + 4], "little")
    return doc, b[off + 8:off + 8 + blen]


def test_export_shows_transparent_texels_as_the_render_does(tmp_path, rgba_land):
    """Exported RGBA textures were the files as they are, under glTF's
    default OPAQUE material (and OBJ's map_Kd), so Blender, three.js and the
    exported web page showed the magenta under alpha 0 where the render
    shows the ground texture through it (README, Transparent textures)."""
    d, inputs, src = rgba_land
    out = tmp_path / "export é"
    out.mkdir()
    for name in ("ferme.glb", "ferme.gltf", "ferme.obj"):
        run("export", *inputs, "-o", out / name)
    doc, bin_ = glb_doc(out / "ferme.glb")
    validate(out / "ferme.glb")
    validate(out / "ferme.gltf")
    gltf = json.loads((out / "ferme.gltf").read_text())
    sets = {"glb": gltf_images(doc, bin_, out), "gltf": gltf_images(gltf, None, out)}
    mtl = (out / "ferme.mtl").read_text().split("newmtl ")[1:]
    sets["obj"] = {b.split()[0]: (out / b.split("map_Kd ")[1].splitlines()[0].strip()).read_bytes() for b in mtl}
    table = {v: name for v, _, _, name in realland.TABLE}
    for kind, imgs in sets.items():
        assert "barley" in imgs and "ground" in imgs, (kind, sorted(imgs))
        ground = png_rgba(imgs["ground"])
        assert ground.shape == (256, 256, 4) and (ground[:, :, 3] == 255).all()
        got = png_rgba(imgs["barley"])
        assert (got[:, :, 3] == 255).all(), "%s: the barley texture keeps transparent texels" % kind
        assert not (got[:, :, :3] == MAGENTA).all(axis=2).any(), "%s: magenta texels shown" % kind
        np.testing.assert_array_equal(got, composite(src, ground), err_msg=kind)
        # opaque images are still the files as they are, byte for byte
        for veg in ("wheat", "corn", "unused"):
            assert imgs[veg] == (d / "images é" / table[veg]).read_bytes(), (kind, veg)
    # the other RGBA texture (rice, 10 % clear) is used by no parcel's dominant crop
    assert "rice" not in sets["glb"]


# ---- tin: survey points recorded twice -----------------------------------------------

OFFSETS = (1e-7, 1e-5, 1e-3, 5e-3)  # metres between the two records of one point


def twice_recorded_points(path, n=2500, ncopy=300, seed=23):
    """realland's survey (UTM 38N, hull missing a parcel corner, 2 cm noise)
    plus a second campaign that re-recorded ncopy of its points OFFSETS
    apart, each record with its own noise.  Returns (points, copies) as
    (x, y, z) arrays."""
    rng = np.random.default_rng(seed)
    x = realland.X0 - 60 + rng.random(n * 2) * 2000
    y = realland.Y0 - 60 + rng.random(n * 2) * 1080
    keep = ~realland.hull_cut(x, y)
    x, y = x[keep][:n], y[keep][:n]
    z = realland.zf(x, y) + rng.normal(0, 0.02, x.size)
    k = rng.choice(x.size, ncopy, replace=False)
    d = np.array(OFFSETS)[np.arange(ncopy) % len(OFFSETS)]
    a = rng.uniform(0, 2 * np.pi, ncopy)
    cx, cy = x[k] + d * np.cos(a), y[k] + d * np.sin(a)
    cz = realland.zf(cx, cy) + rng.normal(0, 0.02, ncopy)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer("relevés", realland.srs(32638), ogr.wkbPoint25D)
    for a_, b_, c_ in zip(np.concatenate([x, cx]), np.concatenate([y, cy]), np.concatenate([z, cz])):
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(float(a_), float(b_), float(c_))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    return np.column_stack([x[k], y[k], z[k]]), np.column_stack([cx, cy, cz]), d


def tin_triangles(path):
    ds = ogr.Open(str(path))
    tris, fids = [], []
    for f in ds.GetLayerByName("tin"):
        r = f.GetGeometryRef().GetGeometryRef(0)
        tris.append([r.GetPoint(i) for i in range(3)])
        v = f.GetField("parcel_fid")
        fids.append(-1 if v is None else v)
    return np.array(tris), np.array(fids)


def slopes_deg(tris):
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    return np.degrees(np.arccos(np.abs(n[:, 2]) / np.linalg.norm(n, axis=1)))


def test_tin_merges_points_recorded_twice_instead_of_raising_needles(tmp_path):
    """Two records of one survey point 1e-7 to 5 mm apart, each with its own
    2 cm noise, were two vertices: needles of 60-90 degrees inside the
    parcels (walls in every render, steep 'terrain' in compare) on land of
    at most 3.5 degrees.  Within --snap (1 cm) they are one vertex with the
    mean Z, like exact duplicates."""
    d, inputs = realland.make(tmp_path)
    pts = d / "relevés fusionnés.gpkg"
    orig, copy, off = twice_recorded_points(pts)
    inputs[inputs.index("--elevation") + 1] = str(pts)
    run("tin", *inputs, "-o", tmp_path / "tin.gpkg")
    tris, fids = tin_triangles(tmp_path / "tin.gpkg")
    inside = fids >= 0
    s = slopes_deg(tris)
    # the land: at most ~3.5 degrees; its noisy survey's own steepest facets stay well under 30
    assert s[inside].max() < 30, "steepest parcel triangle %.1f deg" % s[inside].max()
    V = np.unique(tris.reshape(-1, 3), axis=0)
    for (ox, oy, oz), (cx, cy, cz), dd in zip(orig, copy, off):
        near = np.hypot(V[:, 0] - ox, V[:, 1] - oy) <= 1.5 * dd + 1e-6
        assert near.sum() == 1, ((ox, oy), dd, V[near])
        assert abs(V[near][0, 2] - 0.5 * (oz + cz)) < 1e-6, (dd, V[near][0, 2], oz, cz)
    # --snap 0: only exact duplicates merge (every record a vertex)
    run("tin", *inputs, "--snap", "0", "-o", tmp_path / "tin0.gpkg")
    V0 = np.unique(tin_triangles(tmp_path / "tin0.gpkg")[0].reshape(-1, 3), axis=0)
    assert len(V0) >= len(V) + len(copy)


# ---- compare: a 300 km^2 parcel beside thousands of small ones ----------------------

def hilly_z(x, y):
    """Steeper farmland: the realland tilt plus 400 m hills 900 m apart (slopes to ~25 degrees)."""
    x = np.asarray(x, float) - realland.X0
    y = np.asarray(y, float) - realland.Y0
    return 100 + 0.03 * x + 0.02 * y + 400 * np.sin(x / 900.0) * np.cos(y / 1300.0)


def big_and_small(root, nsmall=2000, nbig=9000, ndense=8000, side=17320.0, seed=29):
    """One 17.3 x 17.3 km parcel (300 km^2) with nbig random survey points over
    it, beside nsmall 23 m parcels on a 25 m grid with ndense points; UTM 38N."""
    rng = np.random.default_rng(seed)
    X0, Y0 = realland.X0, realland.Y0
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(root / "parcelles.gpkg"))
    lyr = ds.CreateLayer("parcelles", realland.srs(32638), ogr.wkbPolygon)
    for v in ("corn", "wheat"):
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    ds.StartTransaction()

    def add(pts, a, b):
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkt("POLYGON (%s)" % realland.ring_wkt(pts)))
        f.SetField("corn", a)
        f.SetField("wheat", b)
        lyr.CreateFeature(f)
    add(realland.rect(X0, Y0, side, side), 1e8, 2e8)
    n, s, bx = int(np.ceil(np.sqrt(nsmall))), 25.0, X0 + side + 20
    for k in range(nsmall):
        add(realland.rect(bx + s * (k % n) + 1, Y0 + s * (k // n) + 1, s - 2, s - 2),
            float(rng.integers(1, 9)), float(rng.integers(1, 9)))
    ds.CommitTransaction()
    ds = None
    x = np.concatenate([X0 - 100 + rng.random(nbig) * (side + 200), bx - 30 + rng.random(ndense) * (n * s + 60)])
    y = np.concatenate([Y0 - 100 + rng.random(nbig) * (side + 200), Y0 - 30 + rng.random(ndense) * (n * s + 60)])
    z = hilly_z(x, y) + rng.normal(0, 0.02, x.size)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(root / "relevés.gpkg"))
    lyr = ds.CreateLayer("relevés", realland.srs(32638), ogr.wkbPoint25D)
    ds.StartTransaction()
    for a, b, c in zip(x, y, z):
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(float(a), float(b), float(c))
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds.CommitTransaction()
    ds = None
    rows = ["id,vegetation,path"]
    for k, (v, rgb) in enumerate((("corn", (60, 150, 40)), ("wheat", (200, 180, 90)), ("unused", (120, 95, 70)))):
        realland.texture_png(root / ("%s.png" % v), rgb, k)
        rows.append("%d,%s,%s.png" % (k + 1, v, v))
    (root / "textures.csv").write_text("\n".join(rows) + "\n")
    return ["--parcels", str(root / "parcelles.gpkg"), "--elevation", str(root / "relevés.gpkg"),
            "--textures", str(root / "textures.csv"), "--veg", "corn,wheat", "-q"]


# README, "What terrascene compare writes"
SUMMARY_KEYS = ("snr_rms", "l2_stretch", "linf_stretch", "angle_distortion", "area_distortion", "flipped",
                "mirrored", "snr_identical", "snr_rms_steep_quarter", "snr_rms_closeup", "surface_area_m2",
                "parcels", "triangles", "snr_reference", "render", "steepest_parcel", "colour_scale", "seed_paper",
                "snr_rms_all_pixels", "l2_stretch_all_parcels", "linf_stretch_all_parcels", "comparison", "labels")
COMPARISON_KEYS = ("verdict_l2", "verdict_linf", "l2_wins", "linf_wins", "l2_wins_all_parcels",
                   "linf_wins_all_parcels", "clean", "all", "artefact", "source_max_slope_deg", "artefact_list")
CSV_COLUMNS = (["fid", "vegetation", "mean_slope_deg", "vertices", "triangles", "surface_area_m2"] +
               ["%s_%s" % (m, k) for m in ("flatten", "projection")
                for k in ("l2", "linf", "angle", "area", "flipped", "mirrored")] +
               ["snr_pixels", "flatten_snr", "projection_snr", "max_slope_deg", "steep_triangles", "artefact",
                "l2_winner", "linf_winner", "reference_l2"])


def test_compare_on_a_300_km2_parcel_beside_2000_small_ones(tmp_path):
    """Every documented key and column is there; the headline (totals,
    medians, area-weighted means, wins, verdicts) is what the per-parcel
    table gives; flattening is never more stretched than draping on any
    parcel (steep hills, so MDS and ARAP both run); memory stays bounded
    (the big parcel's 9000+ vertices as a full N x N MDS matrix would be
    650 MB, past the 512 MiB budget)."""
    import csv
    import resource
    inputs = big_and_small(tmp_path)
    run("compare", *inputs, "-o", tmp_path / "cmp", "--width", "320", "--height", "200", timeout=600)
    rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    assert rss_mb < 450, "compare peaked at %.0f MB" % rss_mb
    s = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    with open(tmp_path / "cmp" / "metrics.csv", newline="") as fh:
        rd = csv.DictReader(fh)
        assert rd.fieldnames == CSV_COLUMNS
        rows = list(rd)
    for k in SUMMARY_KEYS:
        assert k in s, k
    c = s["comparison"]
    for k in COMPARISON_KEYS:
        assert k in c, k
    for k in ("rule", "parcels_used", "pixels_used", "parcels_where_flatten_beats_reference",
              "parcels_where_projection_beats_reference"):
        assert k in s["snr_reference"], k
    assert len(rows) == s["parcels"] == 2001
    assert sum(int(r["triangles"]) for r in rows) == s["triangles"]
    A = np.array([float(r["surface_area_m2"]) for r in rows])
    assert A.sum() == pytest.approx(s["surface_area_m2"], rel=1e-9)
    big = max(rows, key=lambda r: float(r["surface_area_m2"]))
    assert float(big["surface_area_m2"]) > 300e6 and int(big["vertices"]) > 9000
    art = np.array([r["artefact"] == "1" for r in rows])
    col = {m: {k: np.array([float(r["%s_%s" % (m, k)]) for r in rows]) for k in ("l2", "linf")}
           for m in ("flatten", "projection")}
    for name, sel in (("all", np.ones(len(rows), bool)), ("clean", ~art)):
        for m in ("flatten", "projection"):
            l2, li, fig = col[m]["l2"][sel], col[m]["linf"][sel], c[name][m]
            assert fig["l2_stretch"] == pytest.approx(np.sqrt((A[sel] * l2 ** 2).sum() / A[sel].sum()), abs=2e-9)
            assert fig["linf_stretch"] == pytest.approx(li.max(), abs=2e-9)
            assert fig["median_l2"] == pytest.approx(np.median(l2), abs=2e-9)
            assert fig["median_linf"] == pytest.approx(np.median(li), abs=2e-9)
            assert fig["area_mean_l2"] == pytest.approx((A[sel] * l2).sum() / A[sel].sum(), abs=2e-9)
    for m in ("flatten", "projection"):
        assert s["l2_stretch"][m] == c["clean"][m]["l2_stretch"]
        assert s["l2_stretch_all_parcels"][m] == c["all"][m]["l2_stretch"]
    for k, winner in (("l2", "l2_winner"), ("linf", "linf_winner")):
        f, p = col["flatten"][k], col["projection"][k]
        tie = np.abs(f - p) <= 1e-7 * np.maximum(f, p)
        label = np.where(tie, "tie", np.where(f < p, "flatten", "projection"))
        assert [r[winner] for r in rows] == label.tolist()
        got = c["%s_wins_all_parcels" % k]
        assert (got["flatten"], got["projection"], got["ties"]) == \
            ((label == "flatten").sum(), (label == "projection").sum(), tie.sum())
    # never more stretched than draping, and clearly better on the big hilly parcel
    f, p = col["flatten"]["l2"], col["projection"]["l2"]
    assert (f <= p * (1 + 1e-7)).all(), [r["fid"] for r, a, b in zip(rows, f, p) if a > b * (1 + 1e-7)][:5]
    assert float(big["flatten_l2"]) - 1 < 0.5 * (float(big["projection_l2"]) - 1)
    assert c["verdict_l2"] == "flatten" and c["verdict_linf"] == "flatten"


# ---- tin: extrapolation beyond a straight edge of the data ---------------------------

def tilt(x, y):
    """realland's land without its waves: the regional tilt (2.3 degrees)."""
    return 42.0 + 0.035 * (np.asarray(x) - realland.X0) + 0.02 * (np.asarray(y) - realland.Y0)


def test_tin_extrapolates_the_land_s_tilt_beyond_a_dem_tile_s_edge(tmp_path):
    """A DEM tile that ends inside the farm (its east 30 % cut off: the
    small parcels lie partly or wholly beyond it).  The extrapolation's
    trend plane was fitted to the data vertices along the tile's straight
    side alone, so its slope across that side came from their offsets of a
    few metres: 19 m off the land at 600 m beyond the edge, on 2.3 degree
    land with +-1.5 m waves.  The slope across a straight border now comes
    from the plane of all the data: within the waves of the land's tilt.
    Also the survey points' straight diagonal hull (the large parcel's
    corner): 4.0 m off, now within the waves.  And the warning naming the
    parcels beyond the DEM came once per round of the DEM check (twice
    here), now once."""
    d, inputs = realland.make(tmp_path, dem=True)
    src = gdal.Open(str(d / "mnt 4326.tif"))
    cut = tmp_path / "mnt coupé.tif"
    gdal.Translate(str(cut), src, srcWin=[0, 0, int(src.RasterXSize * 0.7), src.RasterYSize])
    gt = gdal.Open(str(cut)).GetGeoTransform()
    east_lon = gt[0] + gt[1] * int(src.RasterXSize * 0.7)
    src = None
    inputs[inputs.index("--elevation") + 1] = str(cut)
    r = run("tin", *inputs, "-o", tmp_path / "tin.gpkg")
    # one warning, not one per round of the DEM check (each rebuilt TIN warned again)
    assert r.stderr.count("lie partly outside the DEM") == 1, r.stderr
    tris, _ = tin_triangles(tmp_path / "tin.gpkg")
    V = np.unique(tris.reshape(-1, 3), axis=0)
    from osgeo import osr
    t = osr.CoordinateTransformation(realland.srs(32638), realland.srs(4326))
    lon = np.array([t.TransformPoint(float(a), float(b))[0] for a, b in V[:, :2]])
    beyond = lon > east_lon + 2e-4  # two cells east of the tile's edge
    assert beyond.sum() > 20 and (V[beyond, 0] - V[beyond, 0].min()).max() > 400
    off = np.abs(V[beyond, 2] - tilt(V[beyond, 0], V[beyond, 1]))
    assert off.max() < 2.5, "extrapolated Z up to %.1f m off the land's tilt" % off.max()
    # the survey points' straight hull: the large parcel's north-west corner
    d2, inputs2 = realland.make(tmp_path / "points")
    run("tin", *inputs2, "-o", tmp_path / "tin2.gpkg")
    V2 = np.unique(tin_triangles(tmp_path / "tin2.gpkg")[0].reshape(-1, 3), axis=0)
    corner = np.hypot(V2[:, 0] - realland.X0, V2[:, 1] - (realland.Y0 + 900)) < 1e-3
    assert corner.sum() == 1
    assert abs(V2[corner, 2][0] - tilt(realland.X0, realland.Y0 + 900)) < 2.0, V2[corner]


# ---- compare: the steepest facet of a DEM in degrees --------------------------------

def dem_facet_slopes(path):
    """Slope (degrees) of both triangles of every DEM cell quad (the cell
    centres (r, c), (r, c+1), (r+1, c) and (r, c+1), (r+1, c+1), (r+1, c)),
    the centres taken to UTM 38N by OGR/PROJ; NaN where a corner is nodata.
    Returns (slopes, centre x, centre y) per triangle."""
    from osgeo import osr
    ds = gdal.Open(str(path))
    b = ds.GetRasterBand(1)
    z = b.ReadAsArray().astype(float)
    nd = b.GetNoDataValue()
    if nd is not None:
        z[z == nd] = np.nan
    gt = ds.GetGeoTransform()
    h, w = z.shape
    cc, rr = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    lon, lat = gt[0] + cc * gt[1] + rr * gt[2], gt[3] + cc * gt[4] + rr * gt[5]
    t = osr.CoordinateTransformation(realland.srs(4326), realland.srs(32638))
    xy = np.array(t.TransformPoints(np.column_stack([lon.ravel(), lat.ravel()])))[:, :2].reshape(h, w, 2)
    P = np.dstack([xy, z])
    out = []
    for a, bb, c in ((P[:-1, :-1], P[:-1, 1:], P[1:, :-1]), (P[:-1, 1:], P[1:, 1:], P[1:, :-1])):
        n = np.cross(bb - a, c - a)
        s = np.degrees(np.arccos(np.abs(n[..., 2]) / np.linalg.norm(n, axis=-1)))
        m = (a + bb + c) / 3
        out.append((s.ravel(), m[..., 0].ravel(), m[..., 1].ravel()))
    return tuple(np.concatenate(k) for k in zip(*out))


def test_compare_measures_a_geographic_dem_s_slopes_in_metres(tmp_path):
    """The comparison's source_max_slope_deg (the bound over which a TIN
    triangle is flagged as an artefact) took a DEM's cell size in its own
    CRS units: for the DEM in EPSG:4326 that is 1e-4 degrees, so 2-3 degree
    land read as 89.99 degrees and no TIN wall could ever be flagged.  Now
    the cells' slopes in metres, as OGR/PROJ and numpy give them here."""
    d, inputs = realland.make(tmp_path, dem=True)
    run("compare", *inputs, "-o", tmp_path / "cmp", "--width", "160", "--height", "100")
    c = json.loads((tmp_path / "cmp" / "summary.json").read_text())["comparison"]
    s, x, y = dem_facet_slopes(d / "mnt 4326.tif")
    ext = np.array([c for _, wkt, _ in realland.parcels() for c in
                    ogr.CreateGeometryFromWkt(wkt).GetEnvelope()]).reshape(-1, 4)
    inner = (x > ext[:, 0].min()) & (x < ext[:, 1].max()) & (y > ext[:, 2].min()) & (y < ext[:, 3].max())
    lo, hi = np.nanmax(s[inner]), np.nanmax(s)
    assert hi < 5  # the land: 2.3 degrees of tilt plus gentle waves
    assert lo - 0.05 <= c["source_max_slope_deg"] <= hi + 0.05, (c["source_max_slope_deg"], lo, hi)
