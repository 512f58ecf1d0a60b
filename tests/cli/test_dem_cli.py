"""CLI tests of DEMs as elevation (`terrascene tin --elevation DEM.tif`).

Every DEM here is generated (gentle 1-4 degree land of sines and random
bumps, 5 m cells, UTM-scale coordinates; nodata holes and a ragged nodata
border; the same land written in EPSG:4326) and written once with
osgeo.gdal.  The checks are independent of terrascene's code: the TIN is
read back from the GeoPackage with ogr, the DEM is sampled with numpy at
its cell centres (transformed with osr where its CRS differs), and the
vertical error and slopes are computed here.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_dem_cli.py
GPL-2.0-or-later.
"""
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))

pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene not built")

X0, Y0 = 446000.0, 3593000.0  # UTM 38N, near Hilla
FLT_NODATA = -3.40282346638529e38  # GDAL's usual float nodata, as GeoTIFF stores it (text)


def run(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=300)


def srs(epsg):
    s = osr.SpatialReference()
    s.ImportFromEPSG(epsg)
    s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return s


def land(x, y, seed=7):
    """Gentle farmland: a 2 % regional slope, long swells and small bumps
    (slopes 1-4 degrees), metres."""
    rng = np.random.default_rng(seed)
    z = 30 + 0.02 * (x - X0) - 0.012 * (y - Y0)
    z = z + 3.0 * np.sin((x - X0) / 97.0) * np.cos((y - Y0) / 131.0)
    for _ in range(12):
        cx, cy = X0 + rng.uniform(0, 900), Y0 + rng.uniform(0, 700)
        r, a = rng.uniform(20, 60), rng.uniform(-1.2, 1.2)
        z = z + a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * r * r))
    return z


def write_dem(path, z, gt, epsg, nodata=None):
    h, w = z.shape
    ds = gdal.GetDriverByName("GTiff").Create(str(path), w, h, 1, gdal.GDT_Float32)
    ds.SetGeoTransform(gt)
    if epsg:
        ds.SetProjection(srs(epsg).ExportToWkt())
    b = ds.GetRasterBand(1)
    if nodata is not None:
        b.SetNoDataValue(nodata)
    b.WriteArray(z.astype(np.float32))
    ds = None


def write_polys(path, polys, epsg=32638):
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer("parcels", srs(epsg), ogr.wkbPolygon)
    for name in ("corn", "wheat", "barley", "unused"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    for ring in polys:
        g = ogr.Geometry(ogr.wkbLinearRing)
        for x, y in list(ring) + [ring[0]]:
            g.AddPoint_2D(float(x), float(y))
        p = ogr.Geometry(ogr.wkbPolygon)
        p.AddGeometry(g)
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(p)
        for name in ("corn", "wheat", "barley", "unused"):
            f.SetField(name, 1.0)
        lyr.CreateFeature(f)
    ds = None


def messy_parcels(x0, y0, nx, ny, size, seed=3):
    """nx x ny irregular quads/pentagons (shared corners jittered, some
    left out so there are gaps), UTM metres."""
    rng = np.random.default_rng(seed)
    cx = x0 + size * np.arange(nx + 1)[None, :] + rng.uniform(-0.2, 0.2, (ny + 1, nx + 1)) * size
    cy = y0 + size * np.arange(ny + 1)[:, None] + rng.uniform(-0.2, 0.2, (ny + 1, nx + 1)) * size
    polys = []
    for j in range(ny):
        for i in range(nx):
            if rng.uniform() < 0.15:
                continue
            ring = [(cx[j, i], cy[j, i]), (cx[j, i + 1], cy[j, i + 1])]
            if rng.uniform() < 0.5:  # a fifth vertex on the right side
                ring.append((0.5 * (cx[j, i + 1] + cx[j + 1, i + 1]) + rng.uniform(-3, 3),
                             0.5 * (cy[j, i + 1] + cy[j + 1, i + 1]) + rng.uniform(-3, 3)))
            ring += [(cx[j + 1, i + 1], cy[j + 1, i + 1]), (cx[j + 1, i], cy[j + 1, i])]
            polys.append(ring)
    return polys


def read_tin(path):
    ds = ogr.Open(str(path))
    lyr = ds.GetLayer(0)
    tris, fids = [], []
    for f in lyr:
        ring = f.GetGeometryRef().GetGeometryRef(0)
        tris.append([ring.GetPoint(i) for i in range(3)])
        fids.append(None if f.IsFieldNull("parcel_fid") else f.GetFieldAsInteger64("parcel_fid"))
    return np.array(tris), fids


def tri_slopes_deg(tris):
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    n = np.cross(b - a, c - a)
    return np.degrees(np.arctan2(np.hypot(n[:, 0], n[:, 1]), np.abs(n[:, 2])))


def dem_max_slope_deg(z, px, py):
    """Steepest cell-to-cell slope of the DEM (axis and diagonal
    neighbours, and the gradient of each 2x2 block), over data only."""
    s = []
    dx = np.abs(np.diff(z, axis=1)) / px
    dy = np.abs(np.diff(z, axis=0)) / py
    dd = np.abs(z[1:, 1:] - z[:-1, :-1]) / math.hypot(px, py)
    da = np.abs(z[1:, :-1] - z[:-1, 1:]) / math.hypot(px, py)
    gx = 0.5 * (np.diff(z, axis=1)[1:, :] + np.diff(z, axis=1)[:-1, :]) / px
    gy = 0.5 * (np.diff(z, axis=0)[:, 1:] + np.diff(z, axis=0)[:, :-1]) / py
    for a in (dx, dy, dd, da, np.hypot(gx, gy)):
        a = a[np.isfinite(a)]
        if a.size:
            s.append(a.max())
    return math.degrees(math.atan(max(s)))


def max_error_at_cells(tris, fids, cx, cy, cz):
    """max |Z_tin - Z_dem| over the cell centres (cx, cy: working CRS;
    cz: the DEM's value, NaN = no data) inside the in-parcel triangles;
    also the number of cells checked."""
    ok = np.isfinite(cz)
    cx, cy, cz = cx[ok], cy[ok], cz[ok]
    order = np.argsort(cx)
    cx, cy, cz = cx[order], cy[order], cz[order]
    worst, n = 0.0, 0
    for t, fid in zip(tris, fids):
        if fid is None:
            continue
        x, y, z = t[:, 0], t[:, 1], t[:, 2]
        lo, hi = np.searchsorted(cx, x.min() - 1e-6), np.searchsorted(cx, x.max() + 1e-6)
        if hi <= lo:
            continue
        px, py, pz = cx[lo:hi], cy[lo:hi], cz[lo:hi]
        sel = (py >= y.min() - 1e-6) & (py <= y.max() + 1e-6)
        px, py, pz = px[sel], py[sel], pz[sel]
        det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
        if abs(det) < 1e-12 or px.size == 0:
            continue
        l1 = ((px - x[0]) * (y[2] - y[0]) - (py - y[0]) * (x[2] - x[0])) / det
        l2 = ((x[1] - x[0]) * (py - y[0]) - (y[1] - y[0]) * (px - x[0])) / det
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
        if not inside.any():
            continue
        zt = z[0] + l1 * (z[1] - z[0]) + l2 * (z[2] - z[0])
        e = np.abs(zt - pz)[inside]
        n += int(inside.sum())
        worst = max(worst, float(e.max()))
    return worst, n


def cell_centres(gt, w, h):
    col, row = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    return gt[0] + col * gt[1] + row * gt[2], gt[3] + col * gt[4] + row * gt[5]


PX = 5.0
W, H = 200, 160
GT = (X0 - 50, PX, 0, Y0 + 750, 0, -PX)


@pytest.fixture(scope="module")
def utm_case(tmp_path_factory):
    d = tmp_path_factory.mktemp("dem")
    xs, ys = cell_centres(GT, W, H)
    z = land(xs, ys)
    write_dem(d / "dem.tif", z, GT, 32638)
    write_polys(d / "p.gpkg", messy_parcels(X0 + 20, Y0 + 30, 9, 7, 90))
    return d, z


def test_tolerance_holds_at_every_cell_centre_inside_parcels(utm_case, tmp_path):
    d, z = utm_case
    xs, ys = cell_centres(GT, W, H)
    for tol in (0.5, 0.1):
        out = tmp_path / ("t%g.gpkg" % tol)
        p = run("tin", "--parcels", d / "p.gpkg", "--elevation", d / "dem.tif", "--dem-tolerance", tol,
                "-o", out, "-q")
        assert p.returncode == 0, p.stderr
        tris, fids = read_tin(out)
        worst, n = max_error_at_cells(tris, fids, xs.ravel(), ys.ravel(), z.ravel().astype(np.float32))
        assert n > 0.5 * W * H, n  # the parcels cover most of the DEM
        assert worst <= tol + 1e-6, (tol, worst)
        # adaptive: far fewer triangles than the 2 (W-1)(H-1) of cell-by-cell use
        assert len(tris) < 0.25 * 2 * W * H, len(tris)
        slope = tri_slopes_deg(tris[[f is not None for f in fids]])
        assert slope.max() <= dem_max_slope_deg(z, PX, PX) + 2, (slope.max(), dem_max_slope_deg(z, PX, PX))


def test_default_tolerance_is_half_a_metre(utm_case, tmp_path):
    d, z = utm_case
    xs, ys = cell_centres(GT, W, H)
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", d / "p.gpkg", "--elevation", d / "dem.tif", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    tris, fids = read_tin(out)
    worst, _ = max_error_at_cells(tris, fids, xs.ravel(), ys.ravel(), z.ravel().astype(np.float32))
    assert worst <= 0.5 + 1e-6
    # and 0.5 m is not met by chance: a coarser TIN has larger errors
    out2 = tmp_path / "t2.gpkg"
    assert run("tin", "--parcels", d / "p.gpkg", "--elevation", d / "dem.tif", "--dem-tolerance", 2,
               "-o", out2, "-q").returncode == 0
    t2, f2 = read_tin(out2)
    w2, _ = max_error_at_cells(t2, f2, xs.ravel(), ys.ravel(), z.ravel().astype(np.float32))
    assert 0.5 < w2 <= 2 + 1e-6 and len(t2) < len(tris)


def nodata_dem(z, nd, seed=11):
    """z with round nodata holes and a ragged nodata border (left and top)."""
    rng = np.random.default_rng(seed)
    z = z.copy()
    h, w = z.shape
    rr, cc = np.mgrid[0:h, 0:w]
    for _ in range(6):
        r0, c0, rad = rng.uniform(20, h - 20), rng.uniform(20, w - 20), rng.uniform(3, 9)
        z[(rr - r0) ** 2 + (cc - c0) ** 2 < rad * rad] = nd
    edge = np.cumsum(rng.integers(-2, 3, h)).clip(-8, 8) + 14
    for r in range(h):
        z[r, : edge[r]] = nd
    top = np.cumsum(rng.integers(-2, 3, w)).clip(-6, 6) + 10
    for c in range(w):
        z[: top[c], c] = nd
    return z


def test_nodata_holes_and_ragged_border_are_never_heights(tmp_path):
    xs, ys = cell_centres(GT, W, H)
    z = land(xs, ys)
    zn = nodata_dem(z, FLT_NODATA)
    write_dem(tmp_path / "dem.tif", zn, GT, 32638, nodata=FLT_NODATA)
    # parcels reach over the holes and past the ragged border
    write_polys(tmp_path / "p.gpkg", messy_parcels(X0 - 40, Y0 + 30, 10, 8, 90, seed=5))
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "dem.tif", "--dem-tolerance",
            0.3, "-o", out)
    assert p.returncode == 0, p.stderr
    assert "DEM" in p.stderr  # the extrapolation warning names the source kind
    assert "hull" not in p.stderr
    tris, fids = read_tin(out)
    valid = zn > -1e30
    zmin, zmax = z[valid].min(), z[valid].max()
    assert np.isfinite(tris[:, :, 2]).all()
    assert tris[:, :, 2].min() > zmin - 5 and tris[:, :, 2].max() < zmax + 5, (tris[:, :, 2].min(), zmin)
    zc = np.where(valid, zn, np.nan).astype(np.float32)
    worst, n = max_error_at_cells(tris, fids, xs.ravel(), ys.ravel(), zc.ravel())
    assert n > 0.4 * W * H and worst <= 0.3 + 1e-6, (n, worst)
    inpar = [f is not None for f in fids]
    smax = dem_max_slope_deg(np.where(valid, zn, np.nan), PX, PX)
    assert tri_slopes_deg(tris[inpar]).max() <= smax + 2, (tri_slopes_deg(tris[inpar]).max(), smax)


def test_dem_in_epsg4326_under_utm_parcels_gives_no_walls(tmp_path):
    # the same land sampled on a longitude/latitude grid of about 5 m
    tr = osr.CoordinateTransformation(srs(32638), srs(4326))
    lon0, lat0, _ = tr.TransformPoint(X0 - 60, Y0 + 760)
    dlon, dlat = 5.0 / 89500.0, 5.0 / 110900.0
    w, h = 212, 170
    gt = (lon0, dlon, 0, lat0, 0, -dlat)
    lon, lat = cell_centres(gt, w, h)
    back = osr.CoordinateTransformation(srs(4326), srs(32638))
    pts = np.array(back.TransformPoints(np.c_[lon.ravel(), lat.ravel()]))
    ux, uy = pts[:, 0].reshape(h, w), pts[:, 1].reshape(h, w)
    z = land(ux, uy)
    write_dem(tmp_path / "dem.tif", z, gt, 4326)
    write_polys(tmp_path / "p.gpkg", messy_parcels(X0 + 20, Y0 + 30, 9, 7, 90))
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "dem.tif", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    tris, fids = read_tin(out)
    inpar = [f is not None for f in fids]
    slopes = tri_slopes_deg(tris)
    assert slopes.max() < 80 and (slopes > 60).sum() == 0, slopes.max()
    # slopes of the land in metres: the DEM's steepest measured on the UTM positions of its cells
    smax = math.degrees(math.atan(max(
        (np.abs(np.diff(z, axis=1)) / np.hypot(np.diff(ux, axis=1), np.diff(uy, axis=1))).max(),
        (np.abs(np.diff(z, axis=0)) / np.hypot(np.diff(ux, axis=0), np.diff(uy, axis=0))).max())))
    assert slopes[inpar].max() <= smax + 2, (slopes[inpar].max(), smax)
    worst, n = max_error_at_cells(tris, fids, ux.ravel(), uy.ravel(), z.ravel().astype(np.float32))
    assert n > 0.5 * w * h and worst <= 0.5 + 1e-6, (n, worst)


def test_dem_message_all_nodata(tmp_path):
    write_polys(tmp_path / "p.gpkg", [[(X0 + 10, Y0 + 10), (X0 + 60, Y0 + 10), (X0 + 60, Y0 + 60)]])
    write_dem(tmp_path / "empty.tif", np.full((20, 20), -9999.0), (X0, 5, 0, Y0 + 100, 0, -5), 32638, -9999)
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "empty.tif", "-o",
            tmp_path / "t.gpkg")
    assert p.returncode != 0
    assert "empty.tif" in p.stderr and "nodata" in p.stderr, p.stderr
    assert "fewer than three" not in p.stderr


@pytest.mark.parametrize("px", ["0", "nan"])
@pytest.mark.parametrize("fmt", ["tif", "vrt"])
def test_dem_message_bad_pixel_size(tmp_path, px, fmt):
    write_polys(tmp_path / "p.gpkg", [[(X0 + 10, Y0 + 10), (X0 + 60, Y0 + 10), (X0 + 60, Y0 + 60)]])
    if fmt == "tif":  # GeoTIFF: GDAL reads a zero scale as "no geotransform"
        path = tmp_path / "bad.tif"
        write_dem(path, np.ones((20, 20)), (X0, float(px), 0, Y0 + 100, 0, -5), 32638)
    else:  # a VRT hands the geotransform through as written
        write_dem(tmp_path / "ok.tif", np.ones((20, 20)), (X0, 5, 0, Y0 + 100, 0, -5), 32638)
        path = tmp_path / "bad.vrt"
        path.write_text(
            '<VRTDataset rasterXSize="20" rasterYSize="20"><SRS>EPSG:32638</SRS>'
            "<GeoTransform>%r, %s, 0, %r, 0, -5</GeoTransform>"
            '<VRTRasterBand dataType="Float32" band="1"><SimpleSource>'
            '<SourceFilename relativeToVRT="1">ok.tif</SourceFilename><SourceBand>1</SourceBand>'
            "</SimpleSource></VRTRasterBand></VRTDataset>" % (X0, px, Y0 + 100))
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", path, "-o", tmp_path / "t.gpkg")
    assert p.returncode != 0
    assert path.name in p.stderr and "pixel size" in p.stderr, p.stderr
    assert "fewer than three" not in p.stderr


def test_dem_message_overflow(tmp_path):
    write_polys(tmp_path / "p.gpkg", [[(X0 + 10, Y0 + 10), (X0 + 60, Y0 + 10), (X0 + 60, Y0 + 60)]])
    path = tmp_path / "big.tif"
    write_dem(path, np.full((20, 20), 1000.0), (X0, 5, 0, Y0 + 100, 0, -5), 32638)
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", path, "--z-scale", "1e308", "-o",
            tmp_path / "t.gpkg")
    assert p.returncode != 0
    assert "big.tif" in p.stderr and "out of range" in p.stderr and "z-scale" in p.stderr, p.stderr


def test_dem_message_no_overlap(tmp_path):
    write_polys(tmp_path / "p.gpkg", [[(X0 + 10, Y0 + 10), (X0 + 60, Y0 + 10), (X0 + 60, Y0 + 60)]])
    path = tmp_path / "far.tif"
    write_dem(path, np.ones((20, 20)), (X0 + 5000, 5, 0, Y0 + 100, 0, -5), 32638)
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", path, "-o", tmp_path / "t.gpkg")
    assert p.returncode != 0
    assert "far.tif" in p.stderr and "does not overlap" in p.stderr, p.stderr


def test_dem_tolerance_option_checked(tmp_path):
    p = run("tin", "--dem-tolerance", "-1", "-o", tmp_path / "t.gpkg")
    assert p.returncode == 2 and "--dem-tolerance" in p.stderr


def test_parcels_beyond_the_dem_take_no_height_from_outside(tmp_path):
    # parcels reach 150 m past the DEM's west and south edges
    xs, ys = cell_centres(GT, W, H)
    z = land(xs, ys)
    write_dem(tmp_path / "dem.tif", z, GT, 32638, nodata=-9999)
    write_polys(tmp_path / "p.gpkg", messy_parcels(X0 - 200, Y0 - 180, 6, 5, 90, seed=9))
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "dem.tif", "-o", out)
    assert p.returncode == 0, p.stderr
    assert "outside the DEM" in p.stderr and "extrapolated area" in p.stderr, p.stderr
    tris, fids = read_tin(out)
    assert np.isfinite(tris[:, :, 2]).all()
    assert tris[:, :, 2].min() >= z.min() - 1e-3 and tris[:, :, 2].max() <= z.max() + 1e-3
    worst, n = max_error_at_cells(tris, fids, xs.ravel(), ys.ravel(), z.ravel().astype(np.float32))
    assert n > 1000 and worst <= 0.5 + 1e-6, (n, worst)


def test_rotated_dem_grid_gives_no_walls(tmp_path):
    # a DEM whose grid is rotated 10 degrees in the parcels' own CRS: its
    # cells' outer rows are not exactly collinear in floating point
    a = math.radians(10)
    gt = (X0 - 150, PX * math.cos(a), PX * math.sin(a), Y0 + 700, PX * math.sin(a), -PX * math.cos(a))
    w, h = 230, 190
    xs, ys = cell_centres(gt, w, h)
    z = land(xs, ys)
    write_dem(tmp_path / "dem.tif", z, gt, 32638)
    write_polys(tmp_path / "p.gpkg", messy_parcels(X0 + 20, Y0 + 30, 6, 5, 90))
    out = tmp_path / "t.gpkg"
    p = run("tin", "--parcels", tmp_path / "p.gpkg", "--elevation", tmp_path / "dem.tif", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    tris, fids = read_tin(out)
    slopes = tri_slopes_deg(tris)
    assert slopes.max() < 60, slopes.max()
    worst, n = max_error_at_cells(tris, fids, xs.ravel(), ys.ravel(), z.ravel().astype(np.float32))
    assert n > 1000 and worst <= 0.5 + 1e-6, (n, worst)
