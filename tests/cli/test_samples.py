# Tests of the sample data set (samples/hilla) and its generator.
# GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q tests/cli/test_samples.py
#
# The checks are independent of the generator's code: the GeoPackages are
# opened with the real GDAL/OGR (and its GeoPackage validator), polygon areas
# are recomputed here with the shoelace formula, slopes from the points.
import csv
import math
import os
import subprocess
import sys
import zlib
import struct

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')
GENERATOR = os.path.join(ROOT, 'samples', 'generate.py')
FILES = ['parcels.gpkg', 'elevation.gpkg', 'textures.csv', 'textures/corn.png',
         'textures/wheat.png', 'textures/barley.png', 'textures/soil.png']
VEG = ('corn', 'wheat', 'barley', 'unused')


def _generate(dest):
    r = subprocess.run([sys.executable, GENERATOR, str(dest)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return dest


@pytest.fixture(scope='module')
def regenerated(tmp_path_factory):
    return _generate(tmp_path_factory.mktemp('hilla_a'))


def _read(path):
    with open(path, 'rb') as f:
        return f.read()


# ---------------------------------------------------------------------------
# determinism
def test_regenerating_gives_byte_identical_files(regenerated):
    import sqlite3
    for name in FILES:
        a = _read(os.path.join(SAMPLES, name))
        b = _read(os.path.join(regenerated, name))
        assert a == b, ('%s differs from a fresh run of samples/generate.py (SQLite %s, '
                        'zlib %s here): regenerate with /usr/bin/python3 samples/generate.py '
                        'samples/hilla and commit' % (name, sqlite3.sqlite_version,
                                                      zlib.ZLIB_VERSION))
    produced = sorted(os.path.relpath(os.path.join(d, f), regenerated)
                      for d, _, fs in os.walk(regenerated) for f in fs)
    assert produced == sorted(FILES)


def test_total_size_is_small():
    total = sum(os.path.getsize(os.path.join(SAMPLES, n)) for n in FILES)
    assert total < 4 * 1024 * 1024, total


# ---------------------------------------------------------------------------
# GeoPackage format, validated by GDAL
@pytest.mark.parametrize('name', ['parcels.gpkg', 'elevation.gpkg'])
def test_geopackage_header_and_gdal_validator(name):
    path = os.path.join(SAMPLES, name)
    head = _read(path)[:100]
    assert head[:16] == b'SQLite format 3\0'
    assert struct.unpack('>I', head[68:72])[0] == 0x47504B47          # application_id 'GPKG'
    assert struct.unpack('>I', head[60:64])[0] in (10200, 10300)       # user_version
    try:
        from osgeo_utils.samples import validate_gpkg
    except ImportError:
        pytest.skip('GDAL validate_gpkg.py not installed')
    validate_gpkg.check(path)           # raises on any non-conformance


def _srs_is_32638(lyr):
    srs = lyr.GetSpatialRef()
    assert srs is not None
    srs.AutoIdentifyEPSG()
    assert srs.GetAuthorityName(None) == 'EPSG' and srs.GetAuthorityCode(None) == '32638'
    ref = osr.SpatialReference()
    ref.ImportFromEPSG(32638)
    assert srs.IsSame(ref)


def _parcels():
    ds = ogr.Open(os.path.join(SAMPLES, 'parcels.gpkg'))
    lyr = ds.GetLayer(0)
    out = []
    for f in lyr:
        g = f.GetGeometryRef()
        polys = []
        for i in range(g.GetGeometryCount()):
            p = g.GetGeometryRef(i)
            polys.append([p.GetGeometryRef(j).GetPoints() for j in range(p.GetGeometryCount())])
        out.append({'fid': f.GetFID(), 'name': f.GetField('name'),
                    'veg': {t: (f.GetField(t) if f.IsFieldSet(t) and not f.IsFieldNull(t)
                                else None) for t in VEG},
                    'polys': polys, 'wkb_type': g.GetGeometryType(),
                    'valid': g.IsValid(), 'geom': g.Clone()})
    return ds, lyr, out


@pytest.fixture(scope='module')
def parcels():
    return _parcels()[2]


def shoelace(ring):
    """Signed area of a closed ring, relative to its first vertex (UTM-sized
    coordinates would otherwise lose digits)."""
    x0, y0 = ring[0][0], ring[0][1]
    a = 0.0
    for (xa, ya, *_), (xb, yb, *_) in zip(ring[:-1], ring[1:]):
        a += (xa - x0) * (yb - y0) - (xb - x0) * (ya - y0)
    return 0.5 * a


def parcel_area(p):
    total = 0.0
    for poly in p['polys']:
        total += abs(shoelace(poly[0]))
        for hole in poly[1:]:
            total -= abs(shoelace(hole))
    return total


def test_parcels_layer_structure():
    ds, lyr, feats = _parcels()
    assert ds.GetLayerCount() == 1
    assert lyr.GetName() == 'parcels'
    assert lyr.GetGeomType() == ogr.wkbMultiPolygon
    _srs_is_32638(lyr)
    defn = lyr.GetLayerDefn()
    fields = {defn.GetFieldDefn(i).GetName(): defn.GetFieldDefn(i).GetType()
              for i in range(defn.GetFieldCount())}
    assert fields['name'] == ogr.OFTString
    for t in VEG:
        assert fields[t] == ogr.OFTReal
    assert 'Texture_image' not in fields      # the tool creates it
    assert lyr.GetFeatureCount() == len(feats) >= 40
    # near Hilla (44.43 E, 32.48 N): every vertex within ~3 km of it
    ct = osr.CoordinateTransformation(lyr.GetSpatialRef(), _wgs84())
    xmin, xmax, ymin, ymax = lyr.GetExtent()
    lat, lon, _ = ct.TransformPoint((xmin + xmax) / 2, (ymin + ymax) / 2)
    assert abs(lon - 44.43) < 0.03 and abs(lat - 32.48) < 0.03, (lon, lat)
    # fids are the layer's own: not simply 1..N
    fids = [p['fid'] for p in feats]
    assert len(set(fids)) == len(fids) and fids != list(range(1, len(fids) + 1))


def _wgs84():
    s = osr.SpatialReference()
    s.ImportFromEPSG(4326)
    s.SetAxisMappingStrategy(osr.OAMS_AUTHORITY_COMPLIANT)
    return s


def test_parcel_geometries_are_valid_ccw_and_varied(parcels):
    areas = []
    for p in parcels:
        assert p['valid'], p['fid']
        assert p['wkb_type'] == ogr.wkbMultiPolygon, p['fid']
        for poly in p['polys']:
            assert shoelace(poly[0]) > 0, 'fid %d: outer ring not counter-clockwise' % p['fid']
            for h in poly[1:]:
                assert shoelace(h) < 0, 'fid %d: hole not clockwise' % p['fid']
            for ring in poly:
                assert ring[0] == ring[-1]
        a = parcel_area(p)
        assert abs(a - p['geom'].GetArea()) < 1e-3 * max(1.0, a)
        areas.append(a)
    assert min(areas) < 5000.0 and min(areas) >= 2500.0     # ~0.3 ha
    assert max(areas) > 60000.0 and max(areas) <= 85000.0   # ~8 ha
    # shapes other than quadrilaterals (L-shapes, canal-bank polygons)
    assert sum(1 for p in parcels if len(p['polys'][0][0]) - 1 > 6) >= 10


def test_parcels_tile_without_overlaps_and_share_vertices(parcels):
    union = ogr.Geometry(ogr.wkbMultiPolygon)
    for p in parcels:
        for k in range(p['geom'].GetGeometryCount()):
            union.AddGeometry(p['geom'].GetGeometryRef(k))
    u = union.UnionCascaded()
    total = sum(parcel_area(p) for p in parcels)
    # no overlaps: the union's area equals the sum of the areas
    assert abs(u.GetArea() - total) < 1e-6 * total + 1.0, (u.GetArea(), total)
    # gaps (land no parcel covers): holes in the union or parts apart
    hull = u.ConvexHull()
    assert hull.GetArea() - u.GetArea() > 20000.0
    # adjacent parcels share vertices exactly: each parcel (but at most a
    # couple) shares at least 2 vertices with another parcel
    owner = {}
    for p in parcels:
        for poly in p['polys']:
            for ring in poly:
                for v in ring[:-1]:
                    owner.setdefault(v, set()).add(p['fid'])
    lonely = [p['fid'] for p in parcels
              if sum(1 for poly in p['polys'] for ring in poly for v in ring[:-1]
                     if len(owner[v]) > 1) < 2]
    assert len(lonely) <= 2, lonely
    # and neighbours touch along edges, not just at points: the touching
    # pairs' intersections are lines of positive length
    shared_len = 0.0
    for i, a in enumerate(parcels):
        for b in parcels[i + 1:]:
            if a['geom'].Touches(b['geom']):
                shared_len += a['geom'].Intersection(b['geom']).Length()
    assert shared_len > 10000.0


def test_required_parcel_features_exist(parcels):
    with_hole = [p for p in parcels if any(len(poly) > 1 for poly in p['polys'])]
    assert len(with_hole) >= 1
    multi = [p for p in parcels if len(p['polys']) >= 2]
    assert len(multi) >= 1
    # the garden fills the orchard's hole exactly (same ring, reversed)
    holes = [h for p in with_hole for poly in p['polys'] for h in poly[1:]]
    outers = [poly[0] for p in parcels for poly in p['polys']]
    assert any(h[::-1] == o for h in holes for o in outers)
    # and the farmhouse yard is a hole nobody fills
    assert any(all(h[::-1] != o for o in outers) for h in holes)


def test_vegetation_areas_sum_to_parcel_area(parcels):
    n_zero = n_tie = n_null = 0
    for p in parcels:
        vals = [p['veg'][t] for t in VEG]
        if any(v is None for v in vals):
            n_null += 1
        nums = [v for v in vals if v is not None]
        for v in nums:
            assert math.isfinite(v) and v >= 0.0, p['fid']
        if all(v == 0.0 for v in nums):
            n_zero += 1
            continue
        a = parcel_area(p)
        assert abs(sum(nums) - a) <= 0.05, (p['fid'], sum(nums), a)
        top = sorted(nums, reverse=True)
        if len(top) >= 2 and top[0] == top[1]:
            n_tie += 1
    assert n_zero >= 3 and n_tie >= 3 and n_null >= 1
    # realistic mix: every vegetation type dominates somewhere
    dom = set()
    for p in parcels:
        vals = {t: (p['veg'][t] or 0.0) for t in VEG}
        if max(vals.values()) > 0:
            dom.add(max(VEG, key=lambda t: vals[t]))
    assert dom == set(VEG)


def test_documented_special_parcels(parcels):
    """samples/README.md names these fids; keep it true."""
    by = {p['fid']: p['veg'] for p in parcels}
    for fid, (a, b) in {9: ('corn', 'wheat'), 3: ('wheat', 'barley'),
                        38: ('corn', 'barley'), 56: ('barley', 'unused')}.items():
        v = by[fid]
        assert v[a] == v[b] and v[a] == max(x or 0.0 for x in v.values()), fid
    for fid in (57, 61, 65):
        assert all(by[fid][t] == 0.0 for t in VEG)
    assert by[52]['barley'] is None
    assert by[53] == {'corn': 0.0, 'wheat': None, 'barley': None, 'unused': 0.0}
    assert 10 not in by and 33 not in by


# ---------------------------------------------------------------------------
# elevation
@pytest.fixture(scope='module')
def points():
    ds = ogr.Open(os.path.join(SAMPLES, 'elevation.gpkg'))
    assert ds.GetLayerCount() == 1
    lyr = ds.GetLayer(0)
    assert lyr.GetName() == 'elevation'
    gt = lyr.GetGeomType()
    assert ogr.GT_Flatten(gt) == ogr.wkbPoint and ogr.GT_HasZ(gt) and not ogr.GT_HasM(gt)
    _srs_is_32638(lyr)
    pts = []
    for f in lyr:
        g = f.GetGeometryRef()
        assert ogr.GT_Flatten(g.GetGeometryType()) == ogr.wkbPoint and ogr.GT_HasZ(
            g.GetGeometryType())
        assert f.GetField('z') == g.GetZ()
        pts.append((g.GetX(), g.GetY(), g.GetZ()))
    return np.array(pts)


def test_elevation_points_count_and_range(points):
    assert len(points) >= 2000
    assert np.all(np.isfinite(points))
    z = points[:, 2]
    assert 30.0 <= np.median(z) <= 35.0          # floodplain
    assert z.min() > 25.0 and z.max() < 60.0
    # no duplicate positions
    assert len({(x, y) for x, y, _ in points}) == len(points)


def _hull(xy):
    """Convex hull (Andrew's monotone chain), counter-clockwise."""
    pts = sorted(set(map(tuple, xy)))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def test_points_surround_the_parcels(points, parcels):
    hull = _hull(points[:, :2])
    verts = [v for p in parcels for poly in p['polys'] for ring in poly for v in ring]
    for (x, y) in verts:
        # inside, and at least 50 m from every hull edge
        for a, b in zip(hull, hull[1:] + hull[:1]):
            ex, ey = b[0] - a[0], b[1] - a[1]
            d = (ex * (y - a[1]) - ey * (x - a[0])) / math.hypot(ex, ey)
            assert d >= 50.0, (x, y, d)
    # and points lie inside the parcels too (not only around them)
    inside = 0
    geoms = [p['geom'] for p in parcels]
    for x, y, _ in points[::7]:
        pt = ogr.Geometry(ogr.wkbPoint)
        pt.AddPoint_2D(float(x), float(y))
        inside += any(g.Contains(pt) for g in geoms)
    assert inside * 7 >= 1000


def _max_pair_slope(pts, dmin=1.5, dmax=15.0):
    """Largest slope (degrees) between two points dmin..dmax apart
    horizontally.  By the mean value theorem, any surface through the points
    is at least this steep somewhere between them."""
    best = 0.0
    order = np.argsort(pts[:, 0])
    p = pts[order]
    for i in range(0, len(p), 500):
        a = p[i:i + 500]
        b = p[(p[:, 0] >= a[0, 0] - dmax) & (p[:, 0] <= a[-1, 0] + dmax)]
        h = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
        dz = np.abs(a[:, None, 2] - b[None, :, 2])
        ok = (h >= dmin) & (h <= dmax)
        if ok.any():
            best = max(best, float(np.degrees(np.arctan(dz[ok] / h[ok])).max()))
    return best


def test_hill_slopes_reach_35_degrees(points):
    top = points[np.argmax(points[:, 2])]
    near = np.hypot(points[:, 0] - top[0], points[:, 1] - top[1]) < 90.0
    assert top[2] - np.median(points[:, 2]) > 10.0       # a real hill
    assert near.sum() >= 300                              # sampled densely
    assert _max_pair_slope(points[near]) >= 35.0


def test_canal_embankment(points):
    """A long, steep, raised feature away from the hill: the levee."""
    top = points[np.argmax(points[:, 2])]
    far = points[np.hypot(points[:, 0] - top[0], points[:, 1] - top[1]) > 200.0]
    plain = np.median(far[:, 2])
    raised = far[far[:, 2] > plain + 2.5]
    # raised points extend over more than 1 km north-south but are narrow
    assert raised[:, 1].max() - raised[:, 1].min() > 1000.0
    assert _max_pair_slope(far) >= 25.0
    # a channel below the plain between the levees
    assert (far[:, 2] < plain - 1.5).sum() >= 50


# ---------------------------------------------------------------------------
# textures
def test_texture_table():
    with open(os.path.join(SAMPLES, 'textures.csv'), newline='') as f:
        rows = list(csv.reader(f))
    assert rows[0] == ['id', 'vegetation', 'path']
    assert [r[1] for r in rows[1:]] == ['corn', 'wheat', 'barley', 'unused']
    assert rows[-1][2] == 'textures/soil.png'
    for r in rows[1:]:
        assert len(r) == 3 and not os.path.isabs(r[2])
        assert os.path.isfile(os.path.join(SAMPLES, r[2]))


def _rgb(name):
    ds = gdal.Open(os.path.join(SAMPLES, 'textures', name + '.png'))
    assert ds.GetDriver().ShortName == 'PNG'
    assert (ds.RasterXSize, ds.RasterYSize) == (512, 512) and ds.RasterCount >= 3
    return np.dstack([ds.GetRasterBand(i + 1).ReadAsArray().astype(float) for i in range(3)])


@pytest.mark.parametrize('name,rows', [('corn', 8), ('wheat', 16), ('barley', 16), ('soil', 8)])
def test_texture_is_seamless_and_structured(name, rows):
    img = _rgb(name)
    lum = img.mean(axis=2)
    # seamless: the step across the wrap edge is like the steps next to it
    # (8 on each side; local, since busy and quiet bands are fine)
    near_x = np.hstack([lum[:, -9:], lum[:, :9]])
    near_y = np.vstack([lum[-9:, :], lum[:9, :]])
    steps_x = np.abs(np.diff(near_x, axis=1)).mean(axis=0)
    steps_y = np.abs(np.diff(near_y, axis=0)).mean(axis=1)
    inner_x = np.delete(steps_x, 8).mean()
    inner_y = np.delete(steps_y, 8).mean()
    seam_x = np.abs(lum[:, 0] - lum[:, -1]).mean()
    seam_y = np.abs(lum[0, :] - lum[-1, :]).mean()
    assert seam_x < 1.5 * inner_x and seam_y < 1.5 * inner_y, (seam_x, inner_x, seam_y, inner_y)
    # structured, not noise: crop rows / furrows along the vertical axis give
    # the column profile a dominant frequency of `rows` cycles per tile
    prof = lum.mean(axis=0)
    spec = np.abs(np.fft.rfft(prof - prof.mean()))
    assert int(np.argmax(spec[1:]) + 1) == rows
    assert spec[rows] > 4.0 * np.median(spec[1:])


def test_texture_colours_read_as_crops():
    corn, wheat, barley, soil = (_rgb(n) for n in ('corn', 'wheat', 'barley', 'soil'))
    # corn: a good share of green plant pixels over dark soil
    green = (corn[..., 1] > corn[..., 0] * 1.3) & (corn[..., 1] > corn[..., 2] * 1.5)
    assert 0.2 < green.mean() < 0.8
    m = lambda im: im.reshape(-1, 3).mean(axis=0)
    w, b, s = m(wheat), m(barley), m(soil)
    assert w[0] > w[1] > w[2] and w[0] > 1.5 * w[2]           # golden
    assert b[1] / b[0] > w[1] / w[0] + 0.1                      # barley greener, paler
    assert b[2] / b[0] > w[2] / w[0]
    assert s[0] > s[1] > s[2] and s.mean() < w.mean()           # brown soil
