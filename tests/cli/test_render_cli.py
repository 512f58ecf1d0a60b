# CLI tests of `terrascene render`: buffers and their formats, the camera
# convention recomputed here with numpy, --stats, the ortho GeoTIFF read
# back with GDAL, textured OBJ, the sample scene, usage errors.
# GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q tests/cli/test_render_cli.py
import json
import os
import subprocess

import numpy as np
import pytest
from osgeo import gdal, ogr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRS = os.path.join(ROOT, 'build', 'terrascene')
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')


def run(*args, ok=True):
    r = subprocess.run([TRS, 'render', *map(str, args)], capture_output=True, text=True, timeout=300)
    if ok:
        assert r.returncode == 0, r.stderr
    return r


def write_obj(path, verts, faces, vts=None):
    with open(path, 'w') as f:
        for v in verts:
            f.write('v %.17g %.17g %.17g\n' % tuple(v))
        for t in vts or []:
            f.write('vt %.17g %.17g\n' % tuple(t))
        for fc in faces:
            if vts:
                f.write('f ' + ' '.join('%d/%d' % (i + 1, i + 1) for i in fc) + '\n')
            else:
                f.write('f ' + ' '.join(str(i + 1) for i in fc) + '\n')


def camera_dirs(pos, look, up, vfov, W, H):
    """Pixel-centre ray directions by the documented convention."""
    pos, look, up = map(np.asarray, (pos, look, up))
    f = look - pos
    f = f / np.linalg.norm(f)
    r = np.cross(f, up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    t = np.tan(np.radians(vfov) / 2)
    fx = np.arange(W) + 0.5
    fy = np.arange(H) + 0.5
    sx = (2 * fx / W - 1) * t * W / H
    sy = (1 - 2 * fy / H) * t
    d = f[None, None, :] + sx[None, :, None] * r + sy[:, None, None] * u
    return d / np.linalg.norm(d, axis=2)[:, :, None]


def test_single_triangle_buffers_follow_camera_convention(tmp_path):
    obj = tmp_path / 'tri.obj'
    tri = np.array([[0, 0, 0], [4, 1, 0], [1, 3, 0]], float)
    write_obj(obj, tri, [(0, 1, 2)])
    W, H = 80, 50
    pos, look, up = (1.5, -4, 5), (1.8, 1.2, 0), (0, 0, 1)
    r = run('--mesh', obj, '-o', tmp_path / 'a.png', '--width', W, '--height', H, '--spp', 1,
            '--pos', '1.5,-4,5', '--look', '1.8,1.2,0', '--vfov', 50,
            '--tris', tmp_path / 'a.i32', '--depth', tmp_path / 'a.f32', '--ids', tmp_path / 'a.i64',
            '--stats')
    tris = np.fromfile(tmp_path / 'a.i32', '<i4').reshape(H, W)
    depth = np.fromfile(tmp_path / 'a.f32', '<f4').reshape(H, W)
    ids = np.fromfile(tmp_path / 'a.i64', '<i8').reshape(H, W)
    d = camera_dirs(pos, look, up, 50, W, H)
    t = (0 - pos[2]) / d[:, :, 2]
    px = pos[0] + t * d[:, :, 0]
    py = pos[1] + t * d[:, :, 1]
    # signed edge distances of the CCW triangle
    e = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ax, ay, bx, by = tri[a][0], tri[a][1], tri[b][0], tri[b][1]
        e.append(((bx - ax) * (py - ay) - (by - ay) * (px - ax)) / np.hypot(bx - ax, by - ay))
    m = np.minimum(np.minimum(e[0], e[1]), e[2])
    sure = (np.abs(m) > 1e-4) & (t > 0)
    inside = m > 0
    assert sure.sum() > W * H // 2
    assert np.array_equal((tris == 0)[sure], inside[sure])
    assert np.array_equal(ids[sure & inside], np.zeros((sure & inside).sum()))
    assert np.all(ids[sure & ~inside] == -1) and np.all(tris[sure & ~inside] == -1)
    assert np.all(np.isinf(depth[sure & ~inside]))
    np.testing.assert_allclose(depth[sure & inside], t[sure & inside], rtol=1e-5)
    st = json.loads(r.stderr.strip().splitlines()[-1])
    for k in ('triangles', 'build_ms', 'render_ms', 'rays', 'mrays_per_s', 'threads'):
        assert k in st
    assert st['triangles'] == 1 and st['rays'] == W * H


def test_ortho_geotiff_maps_pixel_centres_to_ground(tmp_path):
    # a UTM-scale tilted quad of four triangles around a centre vertex
    x0, y0 = 400123.0, 3600456.0
    verts = [(x0, y0, 10), (x0 + 300, y0, 20), (x0 + 300, y0 + 200, 40), (x0, y0 + 200, 30),
             (x0 + 150, y0 + 100, 25)]
    faces = [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]
    obj = tmp_path / 'quad.obj'
    write_obj(obj, verts, faces)
    out = tmp_path / 'o.tif'
    run('--mesh', obj, '--ortho', '-o', out, '--width', 150, '--spp', 1, '--crs', 'EPSG:32638',
        '--tris', tmp_path / 'o.i32', '--depth', tmp_path / 'o.f32')
    ds = gdal.Open(str(out))
    W, H = ds.RasterXSize, ds.RasterYSize
    assert (W, H) == (150, 100)  # square pixels: 2 m
    gt = ds.GetGeoTransform()
    np.testing.assert_allclose(gt, (x0, 2.0, 0, y0 + 200, 0, -2.0), atol=1e-6)
    assert '32638' in ds.GetProjection() or 'UTM zone 38N' in ds.GetProjection()
    tris = np.fromfile(tmp_path / 'o.i32', '<i4').reshape(H, W)
    depth = np.fromfile(tmp_path / 'o.f32', '<f4').reshape(H, W)
    V = np.array(verts)
    bad = 0
    ztop = None
    for j in range(H):
        for i in range(W):
            gx = gt[0] + (i + 0.5) * gt[1]
            gy = gt[3] + (j + 0.5) * gt[5]
            k = tris[j, i]
            assert k >= 0
            a, b, c = (V[n] for n in faces[k])
            # barycentrics of the ground point in the hit triangle (xy)
            T = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
            l1, l2 = np.linalg.solve(T, [gx - a[0], gy - a[1]])
            if min(l1, l2, 1 - l1 - l2) < -1e-6:
                bad += 1
            z = a[2] + l1 * (b[2] - a[2]) + l2 * (c[2] - a[2])
            # t counts down from the camera plane: z_hit + t is one constant
            if ztop is None:
                ztop = z + depth[j, i]
            assert abs(z + depth[j, i] - ztop) < 1e-3
    assert bad == 0
    assert ds.RasterCount == 3


def test_textured_obj_and_transparent(tmp_path):
    verts = [(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0)]
    vts = [(0, 0), (1, 0), (1, 1), (0, 1)]
    obj = tmp_path / 'plane.obj'
    write_obj(obj, verts, [(0, 1, 2, 3)], vts)
    # a texture: left half red, right half blue
    tex = np.zeros((64, 64, 4), np.uint8)
    tex[:, :32] = (255, 0, 0, 255)
    tex[:, 32:] = (0, 0, 255, 255)
    drv = gdal.GetDriverByName('MEM').Create('', 64, 64, 4, gdal.GDT_Byte)
    for k in range(4):
        drv.GetRasterBand(k + 1).WriteArray(tex[:, :, k])
    gdal.GetDriverByName('PNG').CreateCopy(str(tmp_path / 'tex.png'), drv)
    out = tmp_path / 'p.png'
    run('--mesh', obj, '--texture', tmp_path / 'tex.png', '-o', out, '--width', 64, '--height', 64,
        '--pos', '5,5,20', '--look', '5,5,0', '--up', '0,1,0', '--vfov', 60, '--shade', 'unlit',
        '--transparent')
    img = gdal.Open(str(out)).ReadAsArray()  # bands, rows, cols
    assert img.shape[0] == 4
    assert img[3, 32, 2] == 0  # beyond the plane: transparent
    assert img[3, 32, 20] == 255 and img[0, 32, 20] > 200 and img[2, 32, 20] < 50
    assert img[3, 32, 44] == 255 and img[2, 32, 44] > 200 and img[0, 32, 44] < 50
    # without --texture: the built-in checker, opaque sky
    run('--mesh', obj, '-o', tmp_path / 'c.png', '--width', 64, '--height', 64, '--pos', '5,5,20',
        '--look', '5,5,0', '--up', '0,1,0')
    img = gdal.Open(str(tmp_path / 'c.png')).ReadAsArray()
    assert img.shape[0] == 3


def test_usage_errors(tmp_path):
    obj = tmp_path / 't.obj'
    write_obj(obj, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    assert run('--mesh', obj, '-o', tmp_path / 'x.png', '--spp', 3, ok=False).returncode == 2
    assert run('--mesh', obj, ok=False).returncode == 2
    assert run('--mesh', obj, '-o', tmp_path / 'x.png', '--pos', '1,2', '--look', '0,0,0',
               ok=False).returncode == 2
    assert run('--mesh', obj, '-o', tmp_path / 'x.jpg', '--transparent', ok=False).returncode == 2
    r = run('--mesh', tmp_path / 'missing.obj', '-o', tmp_path / 'x.png', ok=False)
    assert r.returncode == 1 and 'missing.obj' in r.stderr
    assert run('--help').stdout.startswith('usage: terrascene render')


@pytest.mark.skipif(not os.path.exists(os.path.join(SAMPLES, 'parcels.gpkg')), reason='no samples')
def test_sample_scene_ids_are_parcel_fids(tmp_path):
    W, H = 240, 150
    r = run('--parcels', os.path.join(SAMPLES, 'parcels.gpkg') + ':parcels', '--veg', 'corn,wheat,barley,unused',
            '--elevation', os.path.join(SAMPLES, 'elevation.gpkg'), '--textures',
            os.path.join(SAMPLES, 'textures.csv'), '--quiet', '-o', tmp_path / 's.png', '--width', W,
            '--height', H, '--spp', 1, '--ids', tmp_path / 's.i64', '--outlines', '--stats',
            '--method', 'projection')
    ids = np.fromfile(tmp_path / 's.i64', '<i8')
    assert ids.size == W * H
    ds = ogr.Open(os.path.join(SAMPLES, 'parcels.gpkg'))
    fids = {f.GetFID() for f in ds.GetLayerByName('parcels')}
    vals = set(np.unique(ids).tolist())
    assert vals - {-1, -2} <= fids
    assert len(vals & fids) > len(fids) // 2  # most parcels visible in the default view
    assert -2 in vals  # the land around the parcels
    st = json.loads(r.stderr.strip().splitlines()[-1])
    assert st['rays'] == W * H and st['triangles'] > 1000


def _write_checker_png(path, n=64):
    """2 x 2 checker (black / white cells of n/2 pixels), RGB PNG, standard library only."""
    import struct
    import zlib
    rows = b''
    for y in range(n):
        rows += b'\x00' + bytes(
            (255 if ((x * 2 // n) + (y * 2 // n)) % 2 else 0) for x in range(n) for _ in range(3))
    def chunk(t, d):
        return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
    with open(path, 'wb') as f:
        f.write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', n, n, 8, 2, 0, 0, 0))
                + chunk(b'IDAT', zlib.compress(rows)) + chunk(b'IEND', b''))


def test_texture_scale_metric_repeats_per_ground_metres(tmp_path):
    """--scale metric:M gives one texture repeat (two checker cells) per M metres on flat
    ground: counted along a row of an orthographic render; fit gives one over the parcel."""
    from osgeo import osr
    E, N = 400000.0, 3600000.0
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    drv = ogr.GetDriverByName('GPKG')
    ds = drv.CreateDataSource(str(tmp_path / 'p.gpkg'))
    lyr = ds.CreateLayer('p', srs, ogr.wkbPolygon)
    for name in ('corn', 'wheat', 'barley', 'unused'):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    f = ogr.Feature(lyr.GetLayerDefn())
    f.SetGeometry(ogr.CreateGeometryFromWkt(
        'POLYGON((%f %f,%f %f,%f %f,%f %f,%f %f))' % (E, N, E + 100, N, E + 100, N + 100, E, N + 100, E, N)))
    f.SetField('corn', 10000.0)
    lyr.CreateFeature(f)
    ds = None
    ds = drv.CreateDataSource(str(tmp_path / 'e.gpkg'))
    lyr = ds.CreateLayer('e', srs, ogr.wkbPoint25D)
    for i in range(13):
        for j in range(13):
            f = ogr.Feature(lyr.GetLayerDefn())
            g = ogr.Geometry(ogr.wkbPoint25D)
            g.AddPoint(E - 10 + 10 * i, N - 10 + 10 * j, 5.0)
            f.SetGeometry(g)
            lyr.CreateFeature(f)
    ds = None
    _write_checker_png(tmp_path / 'check.png')
    with open(tmp_path / 't.csv', 'w') as fh:
        fh.write('id,vegetation,path\n1,corn,check.png\n2,wheat,check.png\n3,barley,check.png\n'
                 '4,unused,check.png\n')
    common = ['--parcels', tmp_path / 'p.gpkg', '--elevation', tmp_path / 'e.gpkg', '--textures',
              tmp_path / 't.csv', '--quiet', '--ortho', '--width', 240, '--spp', 4, '--shade', 'unlit']

    def transitions(scale):
        out = tmp_path / ('%s.png' % scale.replace(':', '_'))
        run(*common, '--scale', scale, '--ids', tmp_path / 'ids.i64', '-o', out)
        ids = np.fromfile(tmp_path / 'ids.i64', '<i8').reshape(-1, 240)
        from osgeo import gdal
        img = gdal.Open(str(out)).ReadAsArray()
        lum = img[0].astype(float)
        y = ids.shape[0] // 2
        row = lum[y][ids[y] == 1]           # pixels of the parcel on the middle row
        b = row > 127
        return int(np.count_nonzero(b[1:] != b[:-1])), row.size

    # the ortho view spans the points' 120 m at 240 px: 0.5 m per pixel, the parcel ~200 px
    t10, n = transitions('metric:10')      # a cell per 5 m: 20 cells across 100 m
    print("transitions metric:10", t10, "pixels", n)
    assert 190 <= n <= 202
    assert 17 <= t10 <= 21, t10
    t25, _ = transitions('metric:25')      # a cell per 12.5 m: 8 cells
    assert 6 <= t25 <= 9, t25
    tfit, _ = transitions('fit')           # one repeat over the parcel: 2 cells
    assert tfit <= 2, tfit
    assert run('--mesh', tmp_path / 'none.obj', '--scale', 'metric:x', '-o', tmp_path / 'x.png',
               ok=False).returncode == 2


@pytest.mark.parametrize('threads', [1, 2])
def test_threads_option_is_kept_for_parcel_input(tmp_path, threads):
    """render --threads N with parcels + elevation renders with N threads (the
    scene loader reset the count to all cores: --stats said 2 for --threads 1)."""
    r = run('--parcels', os.path.join(SAMPLES, 'parcels.gpkg'),
            '--elevation', os.path.join(SAMPLES, 'elevation.gpkg'), '--textures',
            os.path.join(SAMPLES, 'textures.csv'), '--quiet', '-o', tmp_path / 't.png',
            '--width', 64, '--height', 40, '--spp', 1, '--threads', threads, '--stats')
    st = json.loads(r.stderr.strip().splitlines()[-1])
    assert st['threads'] == threads


def test_render_dem_tolerance_option(tmp_path):
    """render --dem-tolerance reaches the DEM triangulation as tin's does: a
    finer tolerance gives more triangles (--stats), a bad value is named."""
    from osgeo import osr
    n, cell, x0, y1 = 120, 5.0, 400000.0, 3600600.0
    gy, gx = np.mgrid[0:n, 0:n]
    z = 30 + 6 * np.sin(gx / 9.0) * np.cos(gy / 13.0) + 0.05 * gx
    dem = tmp_path / 'dem.tif'
    ds = gdal.GetDriverByName('GTiff').Create(str(dem), n, n, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((x0, cell, 0, y1, 0, -cell))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    gp = tmp_path / 'p.gpkg'
    ods = ogr.GetDriverByName('GPKG').CreateDataSource(str(gp))
    lyr = ods.CreateLayer('parcels', srs, ogr.wkbPolygon)
    for f in ('corn', 'wheat', 'barley', 'unused'):
        lyr.CreateField(ogr.FieldDefn(f, ogr.OFTReal))
    ft = ogr.Feature(lyr.GetLayerDefn())
    ft.SetGeometry(ogr.CreateGeometryFromWkt('POLYGON ((%f %f, %f %f, %f %f, %f %f, %f %f))' % (
        x0 + 50, y1 - 550, x0 + 550, y1 - 550, x0 + 550, y1 - 50, x0 + 50, y1 - 50, x0 + 50, y1 - 550)))
    ft['corn'] = 1.0
    lyr.CreateFeature(ft)
    ods = None
    tris = {}
    for tol in (2.0, 0.1):
        r = run('--parcels', gp, '--elevation', dem, '--quiet', '-o', tmp_path / 'r.png', '--width', 64,
                '--height', 40, '--spp', 1, '--shade', 'unlit', '--dem-tolerance', tol, '--stats')
        tris[tol] = json.loads(r.stderr.strip().splitlines()[-1])['triangles']
    assert tris[0.1] > 2 * tris[2.0], tris
    r = run('--parcels', gp, '--elevation', dem, '-o', tmp_path / 'r.png', '--dem-tolerance', '-1', ok=False)
    assert r.returncode != 0 and '--dem-tolerance' in r.stderr
