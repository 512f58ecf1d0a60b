# The image module: libterrascene.so does not link OpenImageIO; the CLI maps
# it only when an image is read or written (build/libterrascene_image.so.0,
# dlopen'ed from beside the library, then from PREFIX/lib), and a missing
# module is an error that names it.  GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q tests/cli/test_lazy_image.py
import os
import shutil
import subprocess

import pytest
from osgeo import gdal

gdal.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
B = os.path.join(ROOT, 'build')
TRS = os.path.join(B, 'terrascene')
MODULE = 'libterrascene_image.so.0'
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')


def needed(path):
    out = subprocess.run(['readelf', '-d', path], capture_output=True, text=True, check=True).stdout
    return [l.split('[')[1].rstrip(']') for l in out.splitlines() if '(NEEDED)' in l]


def loaded_files(args, exe=TRS, cwd=None):
    """The shared objects ld.so opens for one run (LD_DEBUG=files), and the run."""
    env = dict(os.environ, LD_DEBUG='files')
    r = subprocess.run([exe, *args], capture_output=True, text=True, timeout=300, env=env, cwd=cwd)
    files = {l.split('file=')[1].split()[0] for l in r.stderr.splitlines() if 'file=' in l}
    return files, r


def write_mesh(path):
    with open(path, 'w') as f:  # a 10 m square, 1 m rise, with texture coordinates
        f.write('v 0 0 0\nv 10 0 0\nv 10 10 1\nv 0 10 1\n'
                'vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n')


def test_library_does_not_link_openimageio():
    lib = needed(os.path.join(B, 'libterrascene.so'))
    assert 'libsqlite3.so.0' in lib, lib  # the probe reads NEEDED (GDAL / PROJ: gdal_lazy.c, test_lazy_gdal.py)
    assert not [n for n in lib if 'OpenImageIO' in n], lib
    assert 'libstdc++.so.6' not in lib, lib
    mod = needed(os.path.join(B, MODULE))
    assert [n for n in mod if n.startswith('libOpenImageIO.so')], mod
    syms = subprocess.run(['nm', '-D', '--defined-only', os.path.join(B, MODULE)], capture_output=True,
                          text=True, check=True).stdout.split('\n')
    names = [l.split()[-1] for l in syms if l.strip() and l.split()[-2] in 'TDBR']
    assert names == ['trs_image_module_open'], names


@pytest.mark.parametrize('args', [['--help'],
                                  ['info', '--json', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg')]])
def test_no_image_no_openimageio(args):
    files, r = loaded_files(args)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not [f for f in files if 'OpenImageIO' in f or MODULE in f], sorted(files)


def test_tiff_render_loads_the_module(tmp_path):
    """The control of the two above: the same probe sees OIIO once an image
    is written through it (a TIFF: PNG has its own zlib writer, below)."""
    write_mesh(tmp_path / 'm.obj')
    files, r = loaded_files(['render', '--mesh', str(tmp_path / 'm.obj'), '--width', '32', '--height', '24',
                             '-o', str(tmp_path / 'm.tif')])
    assert r.returncode == 0, r.stderr[-2000:]
    assert [f for f in files if f.endswith(MODULE)], sorted(files)
    assert [f for f in files if 'libOpenImageIO.so' in f], sorted(files)
    ds = gdal.Open(str(tmp_path / 'm.tif'))
    assert (ds.RasterXSize, ds.RasterYSize, ds.RasterCount) == (32, 24, 3)


def test_png_render_without_texture_reads_maps_no_openimageio(tmp_path):
    """A PNG is written by core/src/io_png.c (zlib), so a render that reads no
    image (a mesh without texture) never maps OIIO, and the file is a PNG
    GDAL reads with the rendered size."""
    write_mesh(tmp_path / 'm.obj')
    files, r = loaded_files(['render', '--mesh', str(tmp_path / 'm.obj'), '--width', '32', '--height', '24',
                             '-o', str(tmp_path / 'm.png')])
    assert r.returncode == 0, r.stderr[-2000:]
    assert not [f for f in files if 'OpenImageIO' in f or MODULE in f], sorted(files)
    ds = gdal.Open(str(tmp_path / 'm.png'))
    assert ds.GetDriver().ShortName == 'PNG'
    assert (ds.RasterXSize, ds.RasterYSize, ds.RasterCount) == (32, 24, 3)


def copy_cli(dst, with_module):
    os.makedirs(dst)
    shutil.copy(TRS, os.path.join(dst, 'terrascene'))
    shutil.copy(os.path.realpath(os.path.join(B, 'libterrascene.so.0')), os.path.join(dst, 'libterrascene.so.0'))
    if with_module:
        shutil.copy(os.path.join(B, MODULE), os.path.join(dst, MODULE))
    return os.path.join(dst, 'terrascene')


def test_module_found_beside_the_library(tmp_path):
    exe = copy_cli(str(tmp_path / 'bin'), True)
    write_mesh(tmp_path / 'm.obj')
    files, r = loaded_files(['render', '--mesh', str(tmp_path / 'm.obj'), '--width', '20', '--height', '10',
                             '-o', str(tmp_path / 'm.tif')], exe=exe)
    assert r.returncode == 0, r.stderr[-2000:]
    assert os.path.join(str(tmp_path / 'bin'), MODULE) in files, sorted(files)
    ds = gdal.Open(str(tmp_path / 'm.tif'))
    assert (ds.RasterXSize, ds.RasterYSize) == (20, 10)


def test_missing_module_is_named(tmp_path):
    for d in ('/usr/local/lib', '/usr/lib'):
        if os.path.exists(os.path.join(d, MODULE)):
            pytest.skip('an installed %s exists in %s' % (MODULE, d))
    exe = copy_cli(str(tmp_path / 'bin'), False)
    write_mesh(tmp_path / 'm.obj')
    out = tmp_path / 'm.tif'  # written through OIIO (a PNG is not: io_png.c)
    out.write_bytes(b'keep me')
    r = subprocess.run([exe, 'render', '--mesh', str(tmp_path / 'm.obj'), '--width', '20', '--height', '10',
                        '-o', str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0
    assert MODULE in r.stderr and str(out) in r.stderr, r.stderr
    assert os.path.join(str(tmp_path / 'bin'), MODULE) in r.stderr, r.stderr  # where it looked, dlerror
    assert 'No such file' in r.stderr, r.stderr
    assert out.read_bytes() == b'keep me'  # the user's file is untouched
    # a texture read (the sample's texture table) names the module and the image file too
    r = subprocess.run([exe, 'render', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg'),
                        '--elevation', os.path.join(SAMPLES, 'elevation.gpkg'),
                        '--textures', os.path.join(SAMPLES, 'textures.csv'), '--preview',
                        '--width', '40', '--height', '25', '-o', str(tmp_path / 's.png')],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode != 0
    assert MODULE in r.stderr and 'read image' in r.stderr, r.stderr
    assert not (tmp_path / 's.png').exists()
