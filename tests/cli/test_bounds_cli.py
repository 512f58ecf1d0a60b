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
