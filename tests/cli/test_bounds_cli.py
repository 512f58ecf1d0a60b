# CLI tests of bounded inputs (issue 18, "hangs and blow-ups"): repeated OBJ
# faces, texture paths that are not regular files, texture images beyond
# the decode caps, refinement requests beyond the vertex budget, messages
# about out-of-range values.  GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_bounds_cli.py
import os
import subprocess

import numpy as np
from osgeo import gdal

gdal.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRS = os.path.join(ROOT, 'build', 'terrascene')
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')


def trs(*args, timeout=120):
    return subprocess.run([TRS, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def read_rgba(path):
    ds = gdal.Open(str(path))
    return np.stack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(ds.RasterCount)])


def test_render_drops_repeated_faces_and_renders_the_same_image(tmp_path):
    head = 'v 0 0 0\nv 10 0 0\nv 10 10 1\nv 0 10 1\n'
    (tmp_path / 'one.obj').write_text(head + 'f 1 2 3\nf 1 3 4\n')
    # 200k repeats of the two faces (rotated, both windings): the BVH used to
    # get 200k coincident triangles
    reps = ['f 1 2 3\nf 1 3 4\n', 'f 2 3 1\nf 4 1 3\n', 'f 3 2 1\nf 4 3 1\n']
    (tmp_path / 'dup.obj').write_text(head + ''.join(reps[i % 3] for i in range(100000)))
    cam = ['--width', 64, '--height', 48, '--spp', 1, '--pos', '5,-20,15', '--look', '5,5,0']
    a = trs('render', '--mesh', tmp_path / 'one.obj', '-o', tmp_path / 'one.png', *cam)
    assert a.returncode == 0, a.stderr
    b = trs('render', '--mesh', tmp_path / 'dup.obj', '-o', tmp_path / 'dup.png', *cam)
    assert b.returncode == 0, b.stderr
    assert '199998 repeated faces dropped' in b.stderr
    assert np.array_equal(read_rgba(tmp_path / 'one.png'), read_rgba(tmp_path / 'dup.png'))


def test_render_refuses_obj_index_long_min(tmp_path):
    (tmp_path / 'm.obj').write_text('v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775808\n')
    r = trs('render', '--mesh', tmp_path / 'm.obj', '-o', tmp_path / 'x.png', '--width', 8, '--height', 8)
    assert r.returncode == 1
    assert 'm.obj:4:' in r.stderr and 'out of range' in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _texture_table(tmp_path, corn_path):
    t = tmp_path / 'textures.csv'
    tex = os.path.join(SAMPLES, 'textures')
    t.write_text('id,vegetation,path\n1,corn,%s\n2,wheat,%s\n3,barley,%s\n4,unused,%s\n' % (
        corn_path, os.path.join(tex, 'wheat.png'), os.path.join(tex, 'barley.png'),
        os.path.join(tex, 'soil.png')))
    return t


def test_select_and_render_refuse_a_fifo_or_device_texture_without_blocking(tmp_path):
    fifo = tmp_path / 'corn.png'
    os.mkfifo(fifo)
    for corn in (fifo, '/dev/zero'):
        table = _texture_table(tmp_path, corn)
        # used to block forever (no writer on the FIFO; /dev/zero never ends)
        r = trs('select', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg'), '--textures', table,
                timeout=60)
        assert r.returncode != 0
        kind = 'named pipe' if corn == fifo else 'character device'
        assert str(corn) in r.stderr and kind in r.stderr, r.stderr
        r = trs('render', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg'), '--elevation',
                os.path.join(SAMPLES, 'elevation.gpkg'), '--textures', table, '--quiet',
                '-o', tmp_path / 'x.png', '--width', 32, '--height', 24, timeout=120)
        assert r.returncode != 0
        assert kind in r.stderr, r.stderr


def _square_and_points(tmp_path, z_of=lambda x, y: 30 + 0.035 * x, extra=None):
    from osgeo import ogr, osr
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    e, n = 445000.0, 3594000.0
    d = ogr.GetDriverByName('GPKG').CreateDataSource(str(tmp_path / 'sq.gpkg'))
    lyr = d.CreateLayer('parcels', srs, ogr.wkbPolygon)
    lyr.CreateField(ogr.FieldDefn('corn', ogr.OFTReal))
    f = ogr.Feature(lyr.GetLayerDefn())
    f.SetGeometry(ogr.CreateGeometryFromWkt('POLYGON((%r %r,%r %r,%r %r,%r %r,%r %r))' % (
        e, n, e + 300, n, e + 300, n + 300, e, n + 300, e, n)))
    f.SetField('corn', 1.0)
    lyr.CreateFeature(f)
    d = None
    rng = np.random.default_rng(7)
    d = ogr.GetDriverByName('GPKG').CreateDataSource(str(tmp_path / 'pts.gpkg'))
    lyr = d.CreateLayer('pts', srs, ogr.wkbPoint25D)
    pts = [(e - 20 + 340 * rng.random(), n - 20 + 340 * rng.random()) for _ in range(150)]
    pts += [(e - 30, n - 30), (e + 330, n - 30), (e + 330, n + 330), (e - 30, n + 330)]
    for i, (x, y) in enumerate(pts):
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        if extra and i == 40:
            x = extra
        g.AddPoint(x, y, z_of(x - e, y - n))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    d = None
    return tmp_path / 'sq.gpkg', tmp_path / 'pts.gpkg'


def test_tin_max_edge_beyond_the_budget_is_refused_at_once(tmp_path):
    par, pts = _square_and_points(tmp_path)
    # 300 m square at 0.05 m: >= 41.6M vertices (it used to build 50M, 7.7 GB)
    r = trs('tin', '--parcels', par, '--elevation', pts, '--veg', 'corn', '--max-edge', '0.05',
            '-o', tmp_path / 't.obj', timeout=60)
    assert r.returncode == 1
    assert 'memory budget' in r.stderr and 'tin: tin:' not in r.stderr, r.stderr
    need = float(r.stderr.split('needs at least ')[1].split()[0])
    assert need >= 300 * 300 / (3 ** 0.5 / 2 * 0.05 ** 2)
    assert not (tmp_path / 't.obj').exists()
    r = trs('tin', '--parcels', par, '--elevation', pts, '--veg', 'corn', '--max-edge', '10',
            '-o', tmp_path / 't.obj', timeout=60)
    assert r.returncode == 0, r.stderr


def test_nan_point_and_overflowing_z_are_named(tmp_path):
    par, pts = _square_and_points(tmp_path, extra=float('nan'))
    r = trs('tin', '--parcels', par, '--elevation', pts, '--veg', 'corn', '-o', tmp_path / 't.obj')
    assert r.returncode == 1
    assert 'fid 41' in r.stderr and 'NaN coordinate' in r.stderr, r.stderr
    par, pts = _square_and_points(tmp_path)
    r = trs('tin', '--parcels', par, '--elevation', pts, '--veg', 'corn', '--z-scale', '1e308',
            '-o', tmp_path / 't.obj')
    assert r.returncode == 1
    assert 'not finite after the z-scale' in r.stderr and 'collinear' not in r.stderr, r.stderr
    par, pts = _square_and_points(tmp_path, z_of=lambda x, y: 1e300 * (1 + x))
    r = trs('flatten', '--parcels', par, '--elevation', pts, '--veg', 'corn', '--method', 'flatten',
            '--scale', 'fit', '-o', tmp_path / 'f.obj')
    assert r.returncode == 1, r.stderr  # used to exit 0 writing 'vt -nan'
    assert 'Z is out of range' in r.stderr, r.stderr
