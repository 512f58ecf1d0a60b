# The texture filter's two instruction-set paths (texture.c: SSE4.1, and
# AVX2 + FMA chosen at run time where the CPU has them) through the real
# CLI: the sample scene rendered with the automatic choice and with
# TRS_TEX_SIMD=sse (the path of a CPU without AVX2) must give the same
# image within one 8-bit step per channel (the paths agree within 1/255
# of a texture channel, tests/c/test_texture.c; shading scales that by at
# most 1 before rounding), at 1 and 4 spp, from the default camera and a
# grazing one (long anisotropic footprints, many probes), and in the
# preview; nearly all pixels bit for bit.
# GPL-2.0-or-later.
#
#   /usr/bin/python3 -m pytest -q tests/cli/test_tex_simd.py
import os
import subprocess

import numpy as np
import pytest
from osgeo import gdal

gdal.UseExceptions()

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRS = os.path.join(ROOT, 'build', 'terrascene')
SAMPLES = os.path.join(ROOT, 'samples', 'hilla')


def cpu_has_avx2():
    try:
        with open('/proc/cpuinfo') as f:
            return any(line.startswith('flags') and ' avx2' in line for line in f)
    except OSError:
        return False


def render(out, extra, sse):
    env = dict(os.environ)
    env.pop('TRS_TEX_SIMD', None)
    if sse:
        env['TRS_TEX_SIMD'] = 'sse'
    args = [TRS, 'render', '--parcels', os.path.join(SAMPLES, 'parcels.gpkg'),
            '--elevation', os.path.join(SAMPLES, 'elevation.gpkg'),
            '--textures', os.path.join(SAMPLES, 'textures.csv'),
            '--width', '320', '--height', '200', '--threads', '1', '-o', str(out), *extra]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    ds = gdal.Open(str(out))
    return np.stack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(ds.RasterCount)])


@pytest.mark.skipif(not cpu_has_avx2(), reason='this CPU has no AVX2: both runs take the SSE path')
@pytest.mark.parametrize('extra', [
    ['--spp', '1'],
    ['--spp', '4'],
    ['--spp', '1', '--azimuth', '30', '--tilt', '82'],
    ['--preview'],
], ids=['1spp', '4spp', 'grazing', 'preview'])
def test_sse_and_avx2_paths_render_the_same_image(tmp_path, extra):
    wide = render(tmp_path / 'wide.png', extra, sse=False)
    sse = render(tmp_path / 'sse.png', extra, sse=True)
    assert wide.shape == sse.shape
    # a real textured view, not a blank frame: many distinct colours
    assert len(np.unique(wide[:3].reshape(3, -1), axis=1).T) > 500
    d = np.abs(wide.astype(np.int16) - sse.astype(np.int16))
    far = np.argwhere(np.any(d > 1, axis=0))
    assert len(far) == 0, 'pixels differ by more than 1 between the texture paths, first at (row, col) %s' % (
        far[:5].tolist(),)
    # the paths differ only in rounding: few pixels differ at all
    differ = int(np.count_nonzero(np.any(d > 0, axis=0)))
    assert differ <= d.shape[1] * d.shape[2] // 100, '%d pixels differ' % differ
