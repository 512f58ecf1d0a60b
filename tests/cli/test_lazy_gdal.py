# GDAL and PROJ loaded on first use (core/src/gdal_lazy.c): libterrascene.so
# does not link libgdal / libproj; a process that reads no GIS file and
# transforms no coordinate (render --scene, --help, render --mesh) never maps
# them, the commands that need them work as before, and a GDAL / PROJ that
# cannot be loaded is an error naming the library and the loader's cause.
# GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_lazy_gdal.py
#
# TRS_TEST_CLI=/path/to/terrascene runs the process checks on another build
# (e.g. a build from before the loader, where they fail); TRS_REF_CLI names
# a reference build whose outputs the GDAL commands must reproduce byte for
# byte (default: /work/main/build/terrascene when it exists, else those
# comparisons are skipped).  TRS_GDAL_SONAME / TRS_PROJ_SONAME are the
# library's test hooks: they replace the SONAMEs found at build time.
import json
import os
import re
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from osgeo import gdal, ogr, osr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
B = os.path.join(ROOT, 'build')
TRS = os.environ.get('TRS_TEST_CLI') or os.path.join(B, 'terrascene')
LIB = os.path.join(os.path.dirname(os.path.realpath(TRS)), 'libterrascene.so.0')
REF = os.environ.get('TRS_REF_CLI') or '/work/main/build/terrascene'
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')
HILLA = ['--parcels', os.path.join(SAMPLES, 'parcels.gpkg'), '--elevation',
         os.path.join(SAMPLES, 'elevation.gpkg'), '--textures', os.path.join(SAMPLES, 'textures.csv')]
SMALL = ['--preview', '--width', '80', '--height', '50']
MISSING_GDAL = 'libgdal.so.999'
MISSING_PROJ = 'libproj.so.999'


def is_gdal_or_proj(path):
    name = os.path.basename(path)
    return name.startswith('libgdal.so') or name.startswith('libproj.so')


def needed(path):
    out = subprocess.run(['readelf', '-d', path], capture_output=True, text=True, check=True).stdout
    return [l.split('[')[1].rstrip(']') for l in out.splitlines() if '(NEEDED)' in l]


def run(args, exe=None, env=None, cwd=None):
    return subprocess.run([exe or TRS, *args], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, **(env or {})), cwd=cwd)


def loaded_files(args, exe=None, env=None):
    """The shared objects ld.so opens for one run (LD_DEBUG=files: dlopen'ed
    ones included), and the run."""
    r = run(args, exe=exe, env=dict(env or {}, LD_DEBUG='files'))
    files = {l.split('file=')[1].split()[0] for l in r.stderr.splitlines() if 'file=' in l}
    return files, r


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    """The sample's scene file, built once with `terrascene build`, and a mesh."""
    d = tmp_path_factory.mktemp('lazy_gdal')
    r = run(['build', *HILLA, '--quiet', '-o', str(d / 'hilla.gpkg')])
    assert r.returncode == 0, r.stderr[-2000:]
    with open(d / 'm.obj', 'w') as f:  # a 10 m square, 1 m rise, with texture coordinates
        f.write('v 0 0 0\nv 10 0 0\nv 10 10 1\nv 0 10 1\n'
                'vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n')
    return d


def test_library_and_cli_do_not_link_gdal_or_proj():
    for path in (LIB, TRS):
        names = needed(path)
        assert not [n for n in names if is_gdal_or_proj(n)], (path, names)
    lib = needed(LIB)
    assert 'libsqlite3.so.0' in lib and 'libz.so.1' in lib, lib  # cheap ones stay linked


def no_gdal_commands(work):
    return {
        'help': ['--help'],
        'render-help': ['render', '--help'],
        'render-scene': ['render', '--scene', str(work / 'hilla.gpkg'), *SMALL, '-o', str(work / 'scene.png')],
        'render-mesh': ['render', '--mesh', str(work / 'm.obj'), '--width', '32', '--height', '24',
                        '-o', str(work / 'mesh.png')],
    }


@pytest.mark.parametrize('which', ['help', 'render-help', 'render-scene', 'render-mesh'])
def test_commands_without_gis_files_map_neither_gdal_nor_proj(work, which):
    files, r = loaded_files(no_gdal_commands(work)[which])
    assert r.returncode == 0, r.stderr[-2000:]
    assert not [f for f in files if is_gdal_or_proj(f)], sorted(files)


def test_render_scene_works_without_any_gdal(work):
    """The strongest form: with both SONAMEs pointing nowhere, render --scene
    still renders, and its image is the one the loadable build makes."""
    a, b = work / 'a.png', work / 'b.png'
    r = run(['render', '--scene', str(work / 'hilla.gpkg'), *SMALL, '-o', str(a)])
    assert r.returncode == 0, r.stderr[-2000:]
    r = run(['render', '--scene', str(work / 'hilla.gpkg'), *SMALL, '-o', str(b)],
            env={'TRS_GDAL_SONAME': MISSING_GDAL, 'TRS_PROJ_SONAME': MISSING_PROJ})
    assert r.returncode == 0, r.stderr[-2000:]
    assert a.read_bytes() == b.read_bytes()


def test_render_scene_jpeg_without_gdal_is_read_back_by_openimageio(work):
    """A JPEG (or any non-PNG image) is written through OpenImageIO and read
    back by GDAL when GDAL can be loaded; when it cannot, the read-back is
    OpenImageIO's, and the render succeeds with the same pixels (it failed
    with "GDAL could not be loaded" before)."""
    a, b = work / 'with_gdal.jpg', work / 'without_gdal.jpg'
    scene = str(work / 'hilla.gpkg')
    r = run(['render', '--scene', scene, *SMALL, '-o', str(a)])
    assert r.returncode == 0, r.stderr[-2000:]
    r = run(['render', '--scene', scene, *SMALL, '-o', str(b)], env={'TRS_GDAL_SONAME': MISSING_GDAL})
    assert r.returncode == 0, r.stderr[-2000:]
    assert same_pixels(a, b)


def test_gdal_commands_load_it(work):
    """The control of the checks above: the same probe sees libgdal and
    libproj once a GeoPackage is read."""
    files, r = loaded_files(['info', '--json', *HILLA])
    assert r.returncode == 0, r.stderr[-2000:]
    assert [f for f in files if os.path.basename(f).startswith('libgdal.so')], sorted(files)
    assert [f for f in files if os.path.basename(f).startswith('libproj.so')], sorted(files)


# ---- GDAL commands: the same outputs as a reference build ------------------------


def same_pixels(a, b):
    """The two images' pixels (GDAL reads them) are the same scene: the PNG
    bytes may differ between builds (filters, deflate segments), and a
    reference build of other renderer code may round a texture lookup the
    other way (the filter is specified within 1/255 of its definition,
    tests/c/test_texture.c), so a pixel may differ by one 8-bit step in at
    most 15 % of the pixels; data read or projected differently moves the
    land and changes far more."""
    da, db = gdal.Open(str(a)), gdal.Open(str(b))
    assert da is not None and db is not None
    pa, pb = da.ReadAsArray().astype(np.int16), db.ReadAsArray().astype(np.int16)
    if pa.shape != pb.shape:
        return False
    d = np.abs(pa - pb)
    return int(d.max()) <= 1 and float(np.count_nonzero(d.max(axis=0))) <= 0.15 * d[0].size


def ref_cli():
    if not (os.path.isfile(REF) and os.access(REF, os.X_OK)):
        pytest.skip('no reference build at %s (TRS_REF_CLI)' % REF)
    if os.path.realpath(REF) == os.path.realpath(TRS):
        pytest.skip('the reference build is the build under test')
    return REF


def gpkg_dump(path):
    """The GeoPackage's SQL dump with GDAL's time stamps (gpkg_contents
    last_change) blanked: two writes of the same content differ only there."""
    con = sqlite3.connect(str(path))
    try:
        return [re.sub(r"'\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z'", "'T'", l) for l in con.iterdump()]
    finally:
        con.close()


def hilla_extent():
    ds = gdal.OpenEx(os.path.join(SAMPLES, 'parcels.gpkg'), gdal.OF_VECTOR)
    lyr = ds.GetLayer(0)
    x0, x1, y0, y1 = lyr.GetExtent()
    return x0, y0, x1, y1, lyr.GetSpatialRef().ExportToWkt()


def write_dem(path, seed=17):
    """A gentle DEM around the sample's parcels (2-3 degrees of slope, a
    low hill, noise; a nodata corner), 10 m cells, UTM coordinates."""
    x0, y0, x1, y1, wkt = hilla_extent()
    cell = 10.0
    x0, y0, x1, y1 = x0 - 105, y0 - 95, x1 + 95, y1 + 105
    nx, ny = int((x1 - x0) / cell), int((y1 - y0) / cell)
    gx, gy = np.meshgrid(np.arange(nx) * cell, np.arange(ny) * cell)
    rng = np.random.default_rng(seed)
    z = (400 + 0.045 * gx + 0.02 * gy + 12 * np.exp(-((gx - 700) ** 2 + (gy - 800) ** 2) / 9e4)
         + rng.normal(0, 0.15, gx.shape))
    z[:4, :4] = -9999.0
    ds = gdal.GetDriverByName('GTiff').Create(str(path), nx, ny, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((x0, cell, 0, y1, 0, -cell))
    ds.SetProjection(wkt)
    ds.GetRasterBand(1).SetNoDataValue(-9999.0)
    ds.GetRasterBand(1).WriteArray(z[::-1].astype(np.float32))
    ds = None
    return path


def write_lonlat_parcels(path):
    """The sample's parcels in EPSG:4326 (so the run picks UTM through PROJ)."""
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    gdal.VectorTranslate(str(path), os.path.join(SAMPLES, 'parcels.gpkg'), format='GPKG', dstSRS=srs)
    return path


def test_render_from_geopackage_same_pixels_as_reference(work):
    ref = ref_cli()
    a, b = work / 'new.png', work / 'ref.png'
    assert run(['render', *HILLA, *SMALL, '-o', str(a)]).returncode == 0
    assert run(['render', *HILLA, *SMALL, '-o', str(b)], exe=ref).returncode == 0
    assert same_pixels(a, b)


def test_tin_gpkg_same_content_as_reference(work):
    ref = ref_cli()
    a, b = work / 'tin_new.gpkg', work / 'tin_ref.gpkg'
    args = ['tin', *HILLA[:4]]
    r = run([*args, '-o', str(a)])
    assert r.returncode == 0, r.stderr[-2000:]
    assert run([*args, '-o', str(b)], exe=ref).returncode == 0
    da = gpkg_dump(a)
    assert len(da) > 1000  # one INSERT per triangle at least
    assert da == gpkg_dump(b)


def test_dem_read_same_pixels_as_reference(work):
    ref = ref_cli()
    dem = write_dem(work / 'dem.tif')
    args = ['render', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg'), '--elevation', str(dem),
            '--textures', os.path.join(SAMPLES, 'textures.csv'), *SMALL]
    a, b = work / 'dem_new.png', work / 'dem_ref.png'
    r = run([*args, '-o', str(a)])
    assert r.returncode == 0, r.stderr[-2000:]
    assert run([*args, '-o', str(b)], exe=ref).returncode == 0
    assert same_pixels(a, b)


def test_reprojection_same_as_reference(work):
    """Parcels in longitude/latitude: the working CRS is chosen (UTM) and the
    parcels transformed through PROJ; info and the render match the
    reference build, and the CRS PROJ picked is the sample's own zone."""
    ref = ref_cli()
    src = write_lonlat_parcels(work / 'lonlat.gpkg')
    args = ['--parcels', str(src), '--elevation', os.path.join(SAMPLES, 'elevation.gpkg'),
            '--textures', os.path.join(SAMPLES, 'textures.csv')]
    r1, r2 = run(['info', '--json', *args]), run(['info', '--json', *args], exe=ref)
    assert r1.returncode == 0, r1.stderr[-2000:]
    assert r1.stdout == r2.stdout
    info = json.loads(r1.stdout)
    assert info['crs'] == 'EPSG:32638' and info['parcels_crs'] == 'EPSG:4326', info
    a, b = work / 'll_new.png', work / 'll_ref.png'
    assert run(['render', *args, *SMALL, '-o', str(a)]).returncode == 0
    assert run(['render', *args, *SMALL, '-o', str(b)], exe=ref).returncode == 0
    assert same_pixels(a, b)


# ---- a GDAL / PROJ that cannot be loaded ------------------------------------------

def test_missing_gdal_is_named(work):
    out = work / 'keep.png'
    out.write_bytes(b'keep me')
    parcels = os.path.join(SAMPLES, 'parcels.gpkg')
    r = run(['render', *HILLA, *SMALL, '-o', str(out)], env={'TRS_GDAL_SONAME': MISSING_GDAL})
    assert r.returncode == 1, (r.returncode, r.stderr)
    msg = r.stderr.strip().splitlines()[-1]
    assert "reading parcels '%s': GDAL could not be loaded (%s: cannot open shared object file" % (
        parcels, MISSING_GDAL) in msg, msg
    assert out.read_bytes() == b'keep me'  # the user's file is untouched
    # every GDAL command says it the same way, naming its file
    r = run(['tin', *HILLA[:4], '-o', str(work / 'nogdal.gpkg')], env={'TRS_GDAL_SONAME': MISSING_GDAL})
    assert r.returncode == 1 and 'GDAL could not be loaded (%s' % MISSING_GDAL in r.stderr, r.stderr
    assert parcels in r.stderr
    assert not (work / 'nogdal.gpkg').exists()


def gdal_commands(work):
    """Every kind of command that needs GDAL: (args, the file the message
    must name, the output that must not appear / must keep its bytes)."""
    p, t = os.path.join(SAMPLES, 'parcels.gpkg'), os.path.join(SAMPLES, 'textures.csv')
    scene = str(work / 'hilla.gpkg')
    return {
        'info': (['info', '--json', *HILLA], "reading parcels '%s'" % p, None),
        'select': (['select', '--json', '--parcels', p, '--textures', t], "reading parcels '%s'" % p, None),
        'select-write': (['select', '--write', '--parcels', str(work / 'wb.gpkg'), '--textures', t],
                         "reading parcels '%s'" % (work / 'wb.gpkg'), work / 'wb.gpkg'),
        'tin': (['tin', *HILLA[:4], '-o', str(work / 'ng_tin.gpkg')], "reading parcels '%s'" % p,
                work / 'ng_tin.gpkg'),
        'build': (['build', *HILLA, '-o', str(work / 'ng_scene.gpkg')], "reading parcels '%s'" % p,
                  work / 'ng_scene.gpkg'),
        'export': (['export', *HILLA, '-o', str(work / 'ng.glb')], "reading parcels '%s'" % p, work / 'ng.glb'),
        # a scene file needs no GDAL to render, but a GeoTIFF output does ...
        'render-scene-geotiff': (['render', '--scene', scene, '--ortho', '--width', '40', '-o', str(work / 'ng.tif')],
                                 "GeoTIFF '%s'" % (work / 'ng.tif'), work / 'ng.tif'),
    }


@pytest.mark.parametrize('which', ['info', 'select', 'select-write', 'tin', 'build', 'export',
                                   'render-scene-geotiff'])
def test_every_gdal_command_names_missing_gdal(work, which):
    """No GDAL call comes before the check: each command that needs GDAL
    stops with the loader's message (not a GDAL-looking failure from a
    stub), exit status 1, and no output is made or changed."""
    args, names, out = gdal_commands(work)[which]
    if which == 'select-write':
        gdal.VectorTranslate(str(out), os.path.join(SAMPLES, 'parcels.gpkg'), format='GPKG')
    elif out is not None and which.startswith('render'):
        out.write_bytes(b'keep me')  # an old file the failed write must keep
    before = out.read_bytes() if out is not None and out.exists() else None
    r = run(args, env={'TRS_GDAL_SONAME': MISSING_GDAL})
    assert r.returncode == 1, (r.returncode, r.stderr[-2000:])
    assert '%s: GDAL could not be loaded (%s: cannot open shared object file' % (names, MISSING_GDAL) \
        in r.stderr, r.stderr[-2000:]
    if before is None:
        assert out is None or not out.exists()
    else:
        assert out.read_bytes() == before


def test_gdal_that_is_not_gdal_is_named(work):
    """A library that loads but lacks GDAL's functions: the missing symbol is named."""
    sqlite = subprocess.run(['cc', '-print-file-name=libsqlite3.so.0'], capture_output=True, text=True).stdout.strip()
    if not os.path.isabs(sqlite):
        sqlite = 'libsqlite3.so.0'
    r = run(['info', '--json', *HILLA], env={'TRS_GDAL_SONAME': sqlite})
    assert r.returncode == 1
    assert 'GDAL could not be loaded' in r.stderr and 'undefined symbol' in r.stderr, r.stderr


def test_missing_proj_is_named(work):
    """GDAL loads (and maps its own libproj), but the library's PROJ table
    cannot be filled: the CRS step names PROJ, the library and the CRS."""
    r = run(['info', '--json', *HILLA], env={'TRS_PROJ_SONAME': MISSING_PROJ})
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert "CRS 'EPSG:32638': PROJ could not be loaded (%s: cannot open shared object file" % MISSING_PROJ \
        in r.stderr, r.stderr
    assert os.path.join(SAMPLES, 'parcels.gpkg') in r.stderr  # and the file it was reading


# ---- the bindings: a scene made from arrays ---------------------------------------

BINDINGS_PROBE = r'''
import os, sys, threading
sys.path.insert(0, os.path.join(%(root)r, 'bindings', 'python'))
import numpy as np
import terrascene as ts

def mapped():
    with open('/proc/self/maps') as f:
        names = {os.path.basename(l.split()[-1]) for l in f if '/' in l}
    return sorted(n for n in names if n.startswith(('libgdal.so', 'libproj.so')))

print('import', mapped())
E0, N0 = 446000.0, 3593000.0
def square(x, y, s):
    import struct
    pts = [(x, y), (x + s, y), (x + s, y + s), (x, y + s), (x, y)]
    return struct.pack('<BII', 1, 3, 1) + struct.pack('<I', 5) + b''.join(struct.pack('<dd', *p) for p in pts)

errors = []
def make(k):  # several threads reach the first PROJ use together
    try:
        s = ts.Scene()
        s.add_parcels([square(E0 + 100 * i, N0, 100) for i in range(3)], [1, 2, 3], ['corn', 'wheat'],
                      np.array([[1.0, 2.0], [3.0, 1.0], [0.0, 0.0]]), crs='EPSG:32638')
        gx, gy = np.meshgrid(np.arange(-50.0, 351, 25), np.arange(-50.0, 151, 25))
        z = 10 + 0.04 * gx + 0.01 * gy
        s.add_points(np.column_stack([gx.ravel() + E0, gy.ravel() + N0, z.ravel()]), crs='EPSG:32638')
        s.build_tin()
        return s
    except Exception as e:
        errors.append(repr(e))
threads = [threading.Thread(target=make, args=(k,)) for k in range(6)]
for t in threads: t.start()
for t in threads: t.join()
print('threads', errors)
s = make(0)
print('tin', mapped())
try:
    s.write_tin(os.path.join(%(tmp)r, 'x.gpkg'))
    print('write_tin ok', os.path.getsize(os.path.join(%(tmp)r, 'x.gpkg')) > 0)
except ts.TerrasceneError as e:
    print('write_tin error', type(e).__name__, str(e).replace('\n', ' '))
print('end', mapped())
'''


def bindings_probe(tmp_path, env):
    code = BINDINGS_PROBE % {'root': ROOT, 'tmp': str(tmp_path)}
    e = dict(os.environ, TERRASCENE_LIBRARY=LIB, **env)
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, env=e)
    assert r.returncode == 0, r.stderr[-3000:]
    return dict(l.split(' ', 1) for l in r.stdout.strip().splitlines())


def test_bindings_load_gdal_only_to_write(tmp_path):
    """Importing the bindings maps neither library; scenes made from arrays
    in six threads at once map PROJ only (the CRS); writing the TIN as a
    GeoPackage maps GDAL, and the file is written."""
    out = bindings_probe(tmp_path, {})
    assert out['import'] == '[]', out
    assert out['threads'] == '[]', out
    assert out['tin'] == "['libproj.so.25']" or ('libproj.so' in out['tin'] and 'libgdal' not in out['tin']), out
    assert out['write_tin'] == 'ok True', out
    assert 'libgdal.so' in out['end'], out


SCENE_PROBE = r'''
import os, sys
sys.path.insert(0, os.path.join(%(root)r, 'bindings', 'python'))
import numpy as np
import terrascene as ts
with ts.Scene.load(%(scene)r) as s:
    img = s.render(width=64, height=40)
    print('pixels', int((img.fid >= 0).sum()))
with open('/proc/self/maps') as f:
    names = {os.path.basename(l.split()[-1]) for l in f if '/' in l}
print('mapped', sorted(n for n in names if n.startswith(('libgdal.so', 'libproj.so'))))
'''


def test_bindings_scene_file_render_maps_neither(work):
    """The dock's path outside QGIS: a scene file loaded and rendered through
    the bindings maps neither library, and the render shows parcels."""
    code = SCENE_PROBE % {'root': ROOT, 'scene': str(work / 'hilla.gpkg')}
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, TERRASCENE_LIBRARY=LIB))
    assert r.returncode == 0, r.stderr[-3000:]
    out = dict(l.split(' ', 1) for l in r.stdout.strip().splitlines())
    assert int(out['pixels']) > 64 * 40 // 4, out
    assert out['mapped'] == '[]', out


def test_bindings_missing_gdal_is_an_exception(tmp_path):
    out = bindings_probe(tmp_path, {'TRS_GDAL_SONAME': MISSING_GDAL})
    assert out['threads'] == '[]', out  # PROJ alone still does the CRS work
    assert out['write_tin'].startswith('error IOError') or out['write_tin'].startswith('error'), out
    assert "tin '%s': GDAL could not be loaded (%s" % (os.path.join(str(tmp_path), 'x.gpkg'), MISSING_GDAL) \
        in out['write_tin'], out
    assert not os.path.exists(os.path.join(str(tmp_path), 'x.gpkg'))
    assert 'libgdal' not in out['end'], out
