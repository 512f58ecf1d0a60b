"""Generated flattening corpus (issue 13): scenes of the kinds where the
default `flatten` used to lose to top-down projection.

Each scene is a parcel GeoPackage (MultiPolygon, EPSG:32638, UTM-scale
coordinates) plus an elevation GeoPackage (PointZ), written with OGR from a
fixed seed:

- ``districts``: a few large near-flat parcels (2-4 km across, ragged
  boundaries with vertices every ~150 m) over DEM-like points on a jittered
  ~500 m grid, 10-30 m of smooth relief over ~10 km: the parcel boundaries
  cut the long TIN triangles and add Steiner vertices and slivers;
- ``gentle``: many small parcels (100-400 m) on land sloping under 4
  degrees, random elevation points whose hull misses some parcels, and a
  two-part parcel;
- ``steep``: fields on ridges and valley sides (mean slope ~10-15 degrees).

Usage: /usr/bin/python3 tests/cli/flatten_corpus.py KIND OUTDIR
GPL-2.0-or-later.
"""
import math
import os
import random
import sys

from osgeo import ogr, osr

ogr.UseExceptions()

E0, N0 = 431000.0, 3581000.0  # UTM 38N, near Hilla


def _srs():
    s = osr.SpatialReference()
    s.ImportFromEPSG(32638)
    return s


def _ring(cx, cy, rx, ry, n, rng, rough):
    """A ragged star-shaped ring around (cx, cy) (local metres), CCW."""
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(3)]
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        r = 1.0 + rough * (0.5 * math.sin(3 * a + ph[0]) + 0.3 * math.sin(5 * a + ph[1])
                           + 0.2 * math.sin(7 * a + ph[2])) + rng.uniform(-0.03, 0.03) * rough * 3
        pts.append((cx + rx * r * math.cos(a), cy + ry * r * math.sin(a)))
    return pts


def write_scene(outdir, parcels, points):
    """parcels: list of (fid, [ring, ...]) in local metres (first ring outer)
    or (fid, [[ring, ...], [ring, ...]]) for a multi-part parcel; points:
    list of (x, y, z) in local metres."""
    os.makedirs(outdir, exist_ok=True)
    drv = ogr.GetDriverByName("GPKG")
    pp = os.path.join(outdir, "parcels.gpkg")
    ep = os.path.join(outdir, "elevation.gpkg")
    for p in (pp, ep):
        if os.path.exists(p):
            os.remove(p)
    ds = drv.CreateDataSource(pp)
    lyr = ds.CreateLayer("parcels", _srs(), ogr.wkbMultiPolygon, options=["FID=fid"])
    for name in ("corn", "wheat", "barley", "unused"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for fid, rings in parcels:
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetFID(fid)
        mp = ogr.Geometry(ogr.wkbMultiPolygon)
        polys = rings if isinstance(rings[0][0][0], (list, tuple)) else [rings]
        for prings in polys:
            poly = ogr.Geometry(ogr.wkbPolygon)
            for ring in prings:
                r = ogr.Geometry(ogr.wkbLinearRing)
                for x, y in ring + [ring[0]]:
                    r.AddPoint_2D(E0 + x, N0 + y)
                poly.AddGeometry(r)
            mp.AddGeometry(poly)
        f.SetGeometry(mp)
        f.SetField("corn", 1.0 + fid % 3)
        f.SetField("wheat", 1.0 + fid % 2)
        f.SetField("barley", 0.5)
        f.SetField("unused", 0.0)
        lyr.CreateFeature(f)
    ds = None
    ds = drv.CreateDataSource(ep)
    lyr = ds.CreateLayer("elevation", _srs(), ogr.wkbPoint25D)
    for x, y, z in points:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(E0 + x, N0 + y, z)
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    return pp, ep


def districts(rng):
    """Near-flat large parcels over a coarse DEM-like point grid."""
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(6)]

    def z(x, y):  # 10-30 m of smooth relief over 10 km
        return (300.0 + 9.0 * math.sin(x / 2100.0 + ph[0]) * math.cos(y / 2700.0 + ph[1])
                + 5.0 * math.sin((x + y) / 1300.0 + ph[2]) + 2.0 * math.cos(x / 700.0 + ph[3]))

    pts = []
    step = 500.0
    for i in range(-1, 22):
        for j in range(-1, 22):
            x = i * step + rng.uniform(-150, 150)
            y = j * step + rng.uniform(-150, 150)
            pts.append((x, y, round(z(x, y), 2)))
    parcels = []
    fid = 1
    for cx, cy, rx, ry in ((2600, 2700, 1900, 1500), (7600, 2500, 1600, 1900),
                           (2800, 7600, 1700, 1800), (7400, 7500, 2000, 1600),
                           (5200, 5100, 900, 700)):
        outer = _ring(cx, cy, rx, ry, 90, rng, 0.12)
        rings = [outer]
        if fid == 2:  # a hole
            hole = _ring(cx + 200, cy - 100, 300, 250, 24, rng, 0.05)
            rings.append(hole[::-1])
        parcels.append((fid, rings))
        fid += 1
    return parcels, pts


def gentle(rng):
    """Many small parcels, slopes under 4 degrees; points miss some parcels."""
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(4)]

    def z(x, y):  # tilt ~1.5 deg + undulation, slope < 4 deg
        return (40.0 + 0.022 * x + 0.008 * y + 6.0 * math.sin(x / 190.0 + ph[0]) * math.cos(y / 230.0 + ph[1])
                + 2.0 * math.sin((x - y) / 90.0 + ph[2]))

    pts = []
    for _ in range(1400):
        x = rng.uniform(-100, 2300)
        y = rng.uniform(-100, 2300)
        if x > 1900 and y > 1900:  # a corner without data: parcels there lie outside the hull
            continue
        pts.append((x, y, round(z(x, y), 3)))
    parcels = []
    fid = 10
    for gi in range(8):
        for gj in range(8):
            cx = 130 + gi * 280 + rng.uniform(-30, 30)
            cy = 130 + gj * 280 + rng.uniform(-30, 30)
            rx, ry = rng.uniform(50, 120), rng.uniform(50, 120)
            parcels.append((fid, [_ring(cx, cy, rx, ry, rng.randint(6, 30), rng, 0.15)]))
            fid += 1
    # a two-part parcel astride two grid cells (each part flattened alone)
    parcels.append((fid, [[_ring(830, 830, 40, 30, 12, rng, 0.1)],
                          [_ring(1110, 830, 35, 45, 14, rng, 0.1)]]))
    return parcels, pts


def steep(rng):
    """Fields on ridges and valley sides, mean slope ~10-15 degrees."""
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(4)]

    def z(x, y):
        return (200.0 + 80.0 * math.sin(x / 260.0 + ph[0]) * math.cos(y / 330.0 + ph[1])
                + 25.0 * math.sin((x + 2 * y) / 140.0 + ph[2]))

    pts = []
    for _ in range(2600):
        x = rng.uniform(-80, 2080)
        y = rng.uniform(-80, 2080)
        pts.append((x, y, round(z(x, y), 3)))
    parcels = []
    fid = 100
    for gi in range(5):
        for gj in range(5):
            cx = 200 + gi * 400 + rng.uniform(-40, 40)
            cy = 200 + gj * 400 + rng.uniform(-40, 40)
            rx, ry = rng.uniform(90, 170), rng.uniform(90, 170)
            parcels.append((fid, [_ring(cx, cy, rx, ry, rng.randint(8, 40), rng, 0.12)]))
            fid += 1
    return parcels, pts


KINDS = {"districts": (districts, 1301), "gentle": (gentle, 1302), "steep": (steep, 1303)}


def make(kind, outdir):
    fn, seed = KINDS[kind]
    parcels, pts = fn(random.Random(seed))
    return write_scene(outdir, parcels, pts)


if __name__ == "__main__":
    print(make(sys.argv[1], sys.argv[2]))
