"""Messy real-land-like inputs for the issue-17 checks (tests/cli/test_scene_realland.py).

What a GIS analyst's folder looks like, small enough for `make test`:
- parcels in Web Mercator (EPSG:3857, the QGIS default), in a GeoPackage whose
  folder and layer names are not ASCII and hold spaces; one large parcel
  (1.2 km x 0.9 km) beside many small ones (jittered 70-110 m), a
  MultiPolygon of two parts, a parcel with a hole, a concave L;
- the attribute table: five vegetation fields (corn, wheat, barley, unused,
  rice) with zeros, an all-zero row, NULLs, one crop only, five crops, a
  tiny share (0.2 %), a 55/45 split, and optionally a stale Texture_image
  field;
- elevation either as survey points in UTM 38N (EPSG:32638) whose convex hull
  misses the north-east corner of one parcel, or as a DEM GeoTIFF in
  EPSG:4326 (degrees) with a nodata hole inside a parcel; both sample the
  same gentle land (1-4 degrees of slope);
- RGB and RGBA textures (10 % transparent texels), one with a non-ASCII
  name, paths relative to the texture table's folder.

Every expected value in the tests comes from these inputs (the areas in the
table, the polygons through OGR/PROJ), never from a previous run.
GPL-2.0-or-later.
"""
import math
from pathlib import Path

import numpy as np
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

X0, Y0 = 446000.0, 3593000.0  # UTM 38N, near Hilla
VEG = ("corn", "wheat", "barley", "unused", "rice")
TABLE = (("wheat", (200, 180, 90), False, "blé dur.png"), ("corn", (60, 150, 40), False, "corn.png"),
         ("barley", (160, 170, 80), True, "barley rgba.png"), ("unused", (120, 95, 70), False, "unused.png"),
         ("rice", (90, 200, 190), True, "riz.png"))
LAYER = "parcelles_été"


def srs(epsg):
    s = osr.SpatialReference()
    s.ImportFromEPSG(epsg)
    s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return s


def zf(x, y):
    """The land, metres: about 2.3 degrees of slope plus gentle waves (at most ~3.5 degrees)."""
    x = np.asarray(x, float) - X0
    y = np.asarray(y, float) - Y0
    return 42.0 + 0.035 * x + 0.02 * y + 1.5 * np.sin(x / 70.0) * np.cos(y / 90.0)


def rect(x, y, w, h):
    return [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]


def ring_wkt(pts):
    pts = list(pts) + [pts[0]]
    return "(" + ", ".join("%r %r" % (float(a), float(b)) for a, b in pts) + ")"


def parcels():
    """[(fid, WKT in UTM 38N, {veg: area or None})]: the messy table."""
    rng = np.random.default_rng(17)
    out = []
    # the large parcel: 1.2 km x 0.9 km, five crops
    out.append((1, "POLYGON (%s)" % ring_wkt(rect(X0, Y0, 1200, 900)),
                {"corn": 30.0, "wheat": 25.0, "barley": 20.0, "unused": 15.0, "rice": 10.0}))
    kinds = [
        {"wheat": 55.0, "barley": 45.0},                       # 55/45
        {"corn": 0.0, "wheat": 0.0, "barley": 0.0, "unused": 0.0, "rice": 0.0},  # all zeros
        {"corn": None, "wheat": None},                         # NULLs (and no other area): all none
        {"barley": 8000.0},                                    # one crop only
        {"corn": 998.0, "rice": 2.0},                          # a tiny share, 0.2 %
        {"corn": 10.0, "wheat": 0.0, "barley": None, "rice": 5.0},  # zeros and NULLs mixed
        {"corn": 1.0, "wheat": 1.0, "barley": 1.0, "unused": 1.0, "rice": 1.0},  # five equal: ties
    ]
    fid = 2
    # a 6 x 4 grid of small parcels east of the large one, jittered corners, gaps between them
    x1, y1, s = X0 + 1230.0, Y0 + 20.0, 115.0
    for j in range(4):
        for i in range(6):
            x, y = x1 + s * i + rng.uniform(0, 8), y1 + s * j + rng.uniform(0, 8)
            w, h = rng.uniform(70, 105), rng.uniform(70, 105)
            pts = rect(x, y, w, h)
            pts = [(a + rng.uniform(-3, 3), b + rng.uniform(-3, 3)) for a, b in pts]
            out.append((fid, "POLYGON (%s)" % ring_wkt(pts), dict(kinds[(fid - 2) % len(kinds)])))
            fid += 1
    # north of the grid: a MultiPolygon of two parts, a parcel with a hole, a concave L
    yb = Y0 + 20.0 + 4 * s + 10
    out.append((fid, "MULTIPOLYGON (((%s)), ((%s)))" % (ring_wkt(rect(x1, yb, 90, 80))[1:-1],
                                                         ring_wkt(rect(x1 + 110, yb + 5, 60, 70))[1:-1]),
                {"wheat": 3.0, "rice": 1.0}))
    fid += 1
    out.append((fid, "POLYGON (%s, %s)" % (ring_wkt(rect(x1 + 200, yb, 150, 130)),
                                           ring_wkt(rect(x1 + 250, yb + 40, 40, 45))),
                {"corn": 2.0, "barley": 1.0, "unused": 1.0}))
    fid += 1
    L = [(x1 + 380, yb), (x1 + 520, yb), (x1 + 520, yb + 50), (x1 + 430, yb + 50), (x1 + 430, yb + 140),
         (x1 + 380, yb + 140)]
    out.append((fid, "POLYGON (%s)" % ring_wkt(L), {"barley": 6.0, "corn": 4.0}))
    return out


def hull_cut(x, y):
    """True where no survey point is placed: a corner of the survey area, so that
    the points' convex hull misses the north-west corner of the large parcel."""
    return (y - Y0) - (x - X0) > 900 - 140


def write_parcels(path, plist, texture_field=False, layer=LAYER):
    t = osr.CoordinateTransformation(srs(32638), srs(3857))
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer(layer, srs(3857), ogr.wkbMultiPolygon)
    for v in VEG:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    if texture_field:
        lyr.CreateField(ogr.FieldDefn("Texture_image", ogr.OFTString))
    for fid, wkt, areas in plist:
        g = ogr.CreateGeometryFromWkt(wkt)
        g.Transform(t)
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetFID(fid)
        f.SetGeometry(g)
        for v in VEG:
            if areas.get(v) is None:
                f.SetFieldNull(v)
            else:
                f.SetField(v, areas[v])
        if texture_field:
            f.SetField("Texture_image", "/old/place/stale.png")
        lyr.CreateFeature(f)
    ds = None


def write_points(path, n=2500, seed=3):
    rng = np.random.default_rng(seed)
    x = X0 - 60 + rng.random(n * 2) * 2000
    y = Y0 - 60 + rng.random(n * 2) * 1080
    keep = ~hull_cut(x, y)
    x, y = x[keep][:n], y[keep][:n]
    z = zf(x, y) + rng.normal(0, 0.02, x.size)  # survey noise, 2 cm
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer("relevés", srs(32638), ogr.wkbPoint25D)
    for a, b, c in zip(x, y, z):
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(float(a), float(b), float(c))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None


def write_dem(path):
    """A DEM in EPSG:4326 covering the parcels, about 9 m cells, a nodata hole in the large parcel."""
    t = osr.CoordinateTransformation(srs(32638), srs(4326))
    lon0, lat0, _ = t.TransformPoint(X0 - 100, Y0 - 100)
    lon1, lat1, _ = t.TransformPoint(X0 + 2050, Y0 + 1100)
    d = 1e-4  # degrees (about 9.4 m east-west, 11 m north-south)
    w, h = int(math.ceil((lon1 - lon0) / d)), int(math.ceil((lat1 - lat0) / d))
    lon = lon0 + d * (np.arange(w) + 0.5)
    lat = lat1 - d * (np.arange(h) + 0.5)
    LON, LAT = np.meshgrid(lon, lat)
    back = osr.CoordinateTransformation(srs(4326), srs(32638))
    xy = np.array(back.TransformPoints(np.column_stack([LON.ravel(), LAT.ravel()])))
    z = zf(xy[:, 0], xy[:, 1]).reshape(h, w).astype(np.float32)
    z[h // 2 - 3:h // 2 + 3, w // 4 - 4:w // 4 + 4] = -32768  # the hole (inside the large parcel)
    ds = gdal.GetDriverByName("GTiff").Create(str(path), w, h, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((lon0, d, 0, lat1, 0, -d))
    ds.SetProjection(srs(4326).ExportToWkt())
    ds.GetRasterBand(1).SetNoDataValue(-32768)
    ds.GetRasterBand(1).WriteArray(z)
    ds = None


def texture_png(path, rgb, seed, alpha=False, n=64):
    rng = np.random.default_rng(seed)
    base = np.array(rgb, float)[:, None, None] + rng.normal(0, 15, (3, n, n))
    rows = (np.arange(n) // 4) % 2  # crop rows
    base = base * (0.85 + 0.15 * rows[None, :, None])
    bands = [np.clip(base, 0, 255).astype(np.uint8)[k] for k in range(3)]
    if alpha:
        bands.append(np.where(rng.uniform(size=(n, n)) < 0.1, 0, 255).astype(np.uint8))
    mem = gdal.GetDriverByName("MEM").Create("", n, n, len(bands), gdal.GDT_Byte)
    for k, b in enumerate(bands):
        mem.GetRasterBand(k + 1).WriteArray(b)
    gdal.GetDriverByName("PNG").CreateCopy(str(path), mem)


def write_textures(folder):
    (folder / "images é").mkdir(exist_ok=True)
    rows = ["id,vegetation,path"]
    for k, (v, rgb, alpha, name) in enumerate(TABLE):
        texture_png(folder / "images é" / name, rgb, k, alpha=alpha)
        rows.append('%d,%s,"images é/%s"' % (k + 1, v, name))
    (folder / "textures.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")


def make(root, texture_field=False, dem=False, plist=None):
    """Writes a messy dataset under ROOT/'données terrain' and returns (folder, input options)."""
    d = Path(root) / "données terrain"
    d.mkdir(parents=True, exist_ok=True)
    write_parcels(d / "parcelles été.gpkg", plist or parcels(), texture_field)
    if dem:
        write_dem(d / "mnt 4326.tif")
        elev = d / "mnt 4326.tif"
    else:
        write_points(d / "relevés utm.gpkg")
        elev = d / "relevés utm.gpkg"
    write_textures(d)
    return d, ["--parcels", "%s:%s" % (d / "parcelles été.gpkg", LAYER), "--elevation", str(elev),
               "--textures", str(d / "textures.csv"), "--veg", ",".join(VEG), "--quiet"]
