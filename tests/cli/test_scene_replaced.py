"""A scene file saved over (build -o to the same path, the dock's "Save
scene file...") while a render loads it: the load reads some arrays on
other threads through their own SQLite connections, opened by path; those
must come from the file the loader opened, not from the new one.  An
LD_PRELOAD shim (built here with cc) renames the second scene file over
the first at the second sqlite3_open_v2 of the process, the moment a
concurrent `build` would.  Before the fix the render failed with "array
... does not match its checksum: the file is damaged" (or, for files
without checksums, mixed the two files' arrays)."""
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__)))
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
CLI = os.environ.get('TRS_TEST_CLI', os.path.join(ROOT, 'build', 'terrascene'))
S = os.path.join(ROOT, 'samples', 'hilla')
INPUTS = ['--parcels', os.path.join(S, 'parcels.gpkg'), '--elevation', os.path.join(S, 'elevation.gpkg'),
          '--textures', os.path.join(S, 'textures.csv')]

SHIM = r'''
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
static int calls;
int sqlite3_open_v2(const char *f, void **db, int flags, const char *vfs)
{
    int (*real)(const char *, void **, int, const char *);
    const char *src = getenv("TRS_TEST_REPLACE_WITH"), *dst = getenv("TRS_TEST_REPLACE");
    *(void **)(&real) = dlsym(RTLD_NEXT, "sqlite3_open_v2");
    if (src && dst && __sync_add_and_fetch(&calls, 1) == 2 && !strcmp(f, dst) && rename(src, f) == 0)
        fprintf(stderr, "[test shim] %s saved over before the second connection\n", f);
    return real(f, db, flags, vfs);
}
'''


def run(args, env=None):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([CLI, *args], capture_output=True, text=True, env=e, timeout=300)


@pytest.fixture(scope='module')
def shim(tmp_path_factory):
    if not shutil.which('cc'):
        pytest.skip('no C compiler for the LD_PRELOAD shim')
    d = tmp_path_factory.mktemp('shim')
    (d / 'shim.c').write_text(SHIM)
    so = d / 'shim.so'
    subprocess.run(['cc', '-shared', '-fPIC', '-O1', '-o', str(so), str(d / 'shim.c'), '-ldl'], check=True)
    return so


def read_ids(path):
    return np.fromfile(path, dtype='<i4')


def test_scene_saved_over_while_it_loads_renders_the_file_that_was_opened(tmp_path, shim):
    a, b = tmp_path / 'a.gpkg', tmp_path / 'b.gpkg'
    r = run(['build', *INPUTS, '-o', str(a)])
    assert r.returncode == 0, r.stderr[-2000:]
    # another scene of the same inputs: the mixed-crop strips, so another TIN and other arrays
    r = run(['build', *INPUTS, '--mix', 'strips', '-o', str(b)])
    assert r.returncode == 0, r.stderr[-2000:]
    view = ['--width', '160', '--height', '100', '--spp', '1']
    ref = tmp_path / 'ref.png'
    r = run(['render', '--scene', str(a), *view, '-o', str(ref), '--ids', str(tmp_path / 'ref.ids')])
    assert r.returncode == 0, r.stderr[-2000:]
    cur = tmp_path / 'cur.gpkg'
    shutil.copyfile(a, cur)
    out = tmp_path / 'out.png'
    r = run(['render', '--scene', str(cur), *view, '-o', str(out), '--ids', str(tmp_path / 'out.ids')],
            env={'LD_PRELOAD': str(shim), 'TRS_TEST_REPLACE': str(cur), 'TRS_TEST_REPLACE_WITH': str(b)})
    assert '[test shim]' in r.stderr, 'the shim did not replace the file: ' + r.stderr[-2000:]
    assert r.returncode == 0, r.stderr[-2000:]
    assert not b.exists() and cur.exists()
    assert np.array_equal(read_ids(tmp_path / 'out.ids'), read_ids(tmp_path / 'ref.ids'))
    from osgeo import gdal
    assert np.array_equal(gdal.Open(str(out)).ReadAsArray(), gdal.Open(str(ref)).ReadAsArray())
