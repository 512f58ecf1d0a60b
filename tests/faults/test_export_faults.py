"""Fault tests of `terrascene export` (make test-faults): on a disk with too
little room an export either succeeds or fails with every file of the folder
byte-identical, the main file and its sidecars alike (the images, the MTL,
the .bin are put in place together with it, at the end), and leaves no
temporary file.  Uses the full-disk machinery of test_faults.py (a small
tmpfs as root, else RLIMIT_FSIZE).

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/faults/test_export_faults.py
GPL-2.0-or-later.
"""
import numpy as np
import pytest
from osgeo import gdal

from test_faults import BIN, disk, hashes, leftovers, make_parcels, make_points  # noqa: F401

gdal.UseExceptions()
pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene missing")


def small_textures(folder):
    """Four 64 x 64 RGB PNG textures (random, so they do not compress away) and their table."""
    tex = folder / "tex"
    tex.mkdir()
    rng = np.random.default_rng(5)
    drv = gdal.GetDriverByName("MEM")
    for name in ("corn", "wheat", "barley", "soil"):
        ds = drv.Create("", 64, 64, 3, gdal.GDT_Byte)
        for b in range(3):
            ds.GetRasterBand(b + 1).WriteArray(rng.integers(0, 256, (64, 64), dtype=np.uint8))
        gdal.GetDriverByName("PNG").CreateCopy(str(tex / f"{name}.png"), ds)
    p = folder / "textures.csv"
    p.write_text("id,vegetation,path\n1,corn,tex/corn.png\n2,wheat,tex/wheat.png\n"
                 "3,barley,tex/barley.png\n4,unused,tex/soil.png\n")
    return p


@pytest.mark.parametrize("ext", ["glb", "gltf", "obj"])
def test_export_on_a_full_disk_keeps_every_old_file(disk, ext):  # noqa: F811
    work = disk.dir / "e"
    work.mkdir()
    make_parcels(work / "parcels.gpkg", "GPKG", 3)
    make_points(work / "pts.gpkg", 3)
    tex = small_textures(work)
    args = ["export", "--quiet", "--parcels", work / "parcels.gpkg", "--elevation", work / "pts.gpkg",
            "--textures", tex]
    pdir = work / "probe"
    pdir.mkdir()
    probe = disk.run(*args, "-o", pdir / f"scene.{ext}")
    assert probe.returncode == 0, probe.stderr
    need = sum(p.stat().st_size for p in pdir.iterdir())
    sidecars = sorted(p.name for p in pdir.iterdir())
    for p in pdir.iterdir():
        p.unlink()
    pdir.rmdir()
    out = work / f"scene.{ext}"
    for name in sidecars:                      # an earlier export's files
        (work / name).write_bytes(b"old " + name.encode())
    ok = fail = 0
    for k in range(12):
        free = int(k * 1.4 * need / 11)
        before = hashes(work)
        disk.leave_free(free)
        p = disk.run(*args, "-o", out)
        disk.clear()
        if p.returncode == 0:
            ok += 1
            assert out.stat().st_size > 100
            for name in sidecars:
                (work / name).write_bytes(b"old " + name.encode())
        else:
            fail += 1
            assert hashes(work) == before, p.stderr
            assert "scene" in p.stderr
        assert not leftovers(work), leftovers(work)
    assert ok and fail, (ok, fail)
