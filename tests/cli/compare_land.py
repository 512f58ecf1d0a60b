"""Generated real-like land for the compare tests (issue 14): gentle fields
(1-4 degree slopes, UTM-scale coordinates, EPSG:32638) whose elevation
points are random and miss the edge parcels (their hull stops short of the
scene's east side), plus, beyond the data, one stray survey point 14 m
above the land: the TIN's extrapolation makes walls there that the source
data does not have.  RGBA textures and a texture table are written too.

Usage: /usr/bin/python3 tests/cli/compare_land.py OUTDIR
GPL-2.0-or-later.
"""
import math
import os
import random
import sys

import numpy as np
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

E0, N0 = 431000.0, 3581000.0
SEED = 1414
STRAY = (655.0, 300.0)  # local metres: beyond the data's hull, inside the stray parcel


def z_land(x, y, ph):
    """Gentle land: a ~1.7 degree tilt plus undulation, slope 1-4 degrees."""
    return (40.0 + 0.025 * x + 0.012 * y + 2.5 * math.sin(x / 120.0 + ph[0]) * math.cos(y / 150.0 + ph[1])
            + 0.8 * math.sin((x - y) / 60.0 + ph[2]))


def _srs():
    s = osr.SpatialReference()
    s.ImportFromEPSG(32638)
    return s


def _ring(cx, cy, rx, ry, n, rng):
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        r = 1.0 + rng.uniform(-0.06, 0.06)
        pts.append((cx + rx * r * math.cos(a), cy + ry * r * math.sin(a)))
    return pts


def parcels_and_points(rng):
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(3)]
    parcels = []
    fid = 1
    for gi in range(4):
        for gj in range(4):
            cx = 90 + gi * 180 + rng.uniform(-15, 15)
            cy = 90 + gj * 180 + rng.uniform(-15, 15)
            parcels.append((fid, _ring(cx, cy, rng.uniform(55, 75), rng.uniform(55, 75),
                                       rng.randint(7, 16), rng)))
            fid += 1
    pts = []
    for _ in range(900):
        x, y = rng.uniform(-20, 600), rng.uniform(-20, 740)
        pts.append((x, y, round(z_land(x, y, ph), 3)))
    sx, sy = STRAY
    pts.append((sx, sy, round(z_land(sx, sy, ph) + 14.0, 3)))
    return parcels, pts


def write(outdir):
    rng = random.Random(SEED)
    parcels, pts = parcels_and_points(rng)
    os.makedirs(os.path.join(outdir, "textures"), exist_ok=True)
    drv = ogr.GetDriverByName("GPKG")
    pp, ep = os.path.join(outdir, "parcels.gpkg"), os.path.join(outdir, "elevation.gpkg")
    for p in (pp, ep):
        if os.path.exists(p):
            os.remove(p)
    ds = drv.CreateDataSource(pp)
    lyr = ds.CreateLayer("parcels", _srs(), ogr.wkbPolygon, options=["FID=fid"])
    for name in ("corn", "wheat"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for fid, ring in parcels:
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetFID(fid)
        poly = ogr.Geometry(ogr.wkbPolygon)
        r = ogr.Geometry(ogr.wkbLinearRing)
        for x, y in ring + [ring[0]]:
            r.AddPoint_2D(E0 + x, N0 + y)
        poly.AddGeometry(r)
        f.SetGeometry(poly)
        f.SetField("corn", float(fid % 3))
        f.SetField("wheat", float((fid + 1) % 3))
        lyr.CreateFeature(f)
    ds = None
    ds = drv.CreateDataSource(ep)
    lyr = ds.CreateLayer("elevation", _srs(), ogr.wkbPoint25D)
    for x, y, z in pts:
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(E0 + x, N0 + y, z)
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    ds = None
    nrng = np.random.default_rng(SEED)
    for name, base in (("corn", (200, 180, 60)), ("wheat", (190, 160, 90))):
        img = np.zeros((4, 64, 64), np.uint8)
        yy, xx = np.mgrid[0:64, 0:64]
        stripe = ((xx // 4) % 2) * 40
        for c in range(3):
            img[c] = np.clip(base[c] - stripe + nrng.integers(-20, 20, (64, 64)), 0, 255)
        img[3] = 255
        out = gdal.GetDriverByName("MEM").Create("", 64, 64, 4, gdal.GDT_Byte)
        for b in range(4):
            out.GetRasterBand(b + 1).WriteArray(img[b])
        gdal.GetDriverByName("PNG").CreateCopy(os.path.join(outdir, "textures", name + ".png"), out)
    with open(os.path.join(outdir, "textures.csv"), "w") as f:
        f.write("id,vegetation,path\n1,corn,textures/corn.png\n2,wheat,textures/wheat.png\n")
    return pp, ep, os.path.join(outdir, "textures.csv")


def write_dem(outdir):
    """The same land as a 10 m DEM (GeoTIFF) whose data stops short of the
    east edge parcels (nodata there), written beside write()'s files."""
    rng = random.Random(SEED)
    ph = [rng.uniform(0, 2 * math.pi) for _ in range(3)]
    w = h = 90
    z = np.full((h, w), np.nan, np.float32)
    for r in range(h):
        for c in range(66):
            x, y = -45.0 + 10 * c, 845.0 - 10 * r
            z[r, c] = z_land(x, y, ph)
    p = os.path.join(outdir, "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(p, w, h, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((E0 - 50.0, 10.0, 0.0, N0 + 850.0, 0.0, -10.0))
    ds.SetProjection(_srs().ExportToWkt())
    b = ds.GetRasterBand(1)
    b.SetNoDataValue(float("nan"))
    b.WriteArray(z)
    ds = None
    return p


if __name__ == "__main__":
    print(write(sys.argv[1]))
