"""Fault tests (make test-faults): full disks, kill -9 during write-backs and
outputs, and outputs that are inputs.  Any data loss fails.

Full disk: a small tmpfs mounted here (root); where mounting is not allowed,
RLIMIT_FSIZE on the child (every write past N bytes of a file fails, EFBIG)
stands in for it.  At each level of free space a run must either succeed with
a file that reads back with the values meant, or fail with every file of the
folder byte-identical (and no temporary left behind).

kill -9: a write-back or a `tin -o` is killed at spread-out moments; after
each kill the dataset must open (read-only, as a user's tool would) and hold
either all the old values or all the new ones, and the next write cleans the
leftovers.

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/faults
GPL-2.0-or-later.
"""
import hashlib
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from osgeo import ogr, osr

ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
VEG = ["corn", "wheat", "barley", "unused"]
X0, Y0 = 446000.0, 3593000.0
#: tmpfs size for the full-disk scans (bytes)
FS_SIZE = 4 << 20
#: free-space levels per format (34, as in the campaign of issue 18)
LEVELS = 34


# ------------------------------------------------------------------ fixtures
def srs():
    s = osr.SpatialReference()
    s.ImportFromEPSG(32638)
    return s


def make_parcels(path, driver, n_side, layer="parcels"):
    ds = ogr.GetDriverByName(driver).CreateDataSource(str(path))
    lyr = ds.CreateLayer(layer, srs(), ogr.wkbPolygon)
    for v in VEG:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    rng = random.Random(7)
    lyr.StartTransaction()
    for i in range(n_side):
        for j in range(n_side):
            f = ogr.Feature(lyr.GetLayerDefn())
            x, y = X0 + 40.0 * i, Y0 + 40.0 * j
            f.SetGeometry(ogr.CreateGeometryFromWkt(
                f"POLYGON(({x} {y},{x+40} {y},{x+40} {y+40},{x} {y+40},{x} {y}))"))
            for v in VEG:
                f.SetField(v, rng.uniform(0, 1000))
            lyr.CreateFeature(f)
    lyr.CommitTransaction()
    ds = None


def make_points(path, n_side):
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    lyr = ds.CreateLayer("pts", srs(), ogr.wkbPoint25D)
    rng = random.Random(3)
    lyr.StartTransaction()
    for k in range(n_side * n_side * 4):
        x = X0 - 30 + rng.uniform(0, 40.0 * n_side + 60)
        y = Y0 - 30 + rng.uniform(0, 40.0 * n_side + 60)
        f = ogr.Feature(lyr.GetLayerDefn())
        g = ogr.Geometry(ogr.wkbPoint25D)
        g.AddPoint(x, y, 30 + 0.03 * (x - X0) + 0.01 * (y - Y0) + rng.gauss(0, 0.05))
        f.SetGeometry(g)
        lyr.CreateFeature(f)
    lyr.CommitTransaction()
    ds = None


def make_textures(folder):
    tex = Path(folder) / "tex"
    tex.mkdir(exist_ok=True)
    for f in ("corn", "wheat", "barley", "soil"):
        shutil.copy(SAMPLE / "textures" / f"{f}.png", tex / f"{f}.png")
    p = Path(folder) / "textures.csv"
    p.write_text("id,vegetation,path\n1,corn,tex/corn.png\n2,wheat,tex/wheat.png\n"
                 "3,barley,tex/barley.png\n4,unused,tex/soil.png\n")
    return p


def hashes(folder, skip=("filler",)):
    out = {}
    for dp, dirs, files in os.walk(folder):
        for f in files:
            if f in skip:
                continue
            p = os.path.join(dp, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = hashlib.sha256(fh.read()).hexdigest()
    return out


class Disk:
    """A small file system whose free space can be set: a tmpfs when root can
    mount one, else a per-file size limit (RLIMIT_FSIZE) on the child."""

    def __init__(self):
        self.dir = Path(tempfile.mkdtemp(prefix="trs-faults-"))
        self.mounted = False
        self.limit = None
        if os.geteuid() == 0 and shutil.which("mount"):
            r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={FS_SIZE}", "tmpfs",
                                str(self.dir)], capture_output=True)
            self.mounted = r.returncode == 0

    def free(self):
        st = os.statvfs(self.dir)
        return st.f_bavail * st.f_frsize

    def leave_free(self, nbytes):
        """Fill the disk so that about nbytes stay free (tmpfs), or limit
        every file the child writes to nbytes (fallback)."""
        filler = self.dir / "filler"
        if filler.exists():
            filler.unlink()
        if not self.mounted:
            self.limit = max(0, nbytes)
            return
        want = self.free() - nbytes
        if want > 0:
            with open(filler, "wb") as fh:
                try:
                    fh.write(b"\0" * want)
                except OSError:
                    pass

    def clear(self):
        (self.dir / "filler").unlink(missing_ok=True)
        self.limit = None

    def run(self, *args, timeout=120):
        lim = self.limit

        def pre():
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            if lim is not None:
                resource.setrlimit(resource.RLIMIT_FSIZE, (lim, lim))
        return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True,
                              timeout=timeout, preexec_fn=pre)

    def close(self):
        if self.mounted:
            subprocess.run(["umount", str(self.dir)], capture_output=True)
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture
def disk():
    d = Disk()
    yield d
    d.close()


def field_of(path, field):
    ds = ogr.Open(str(path))
    lyr = ds.GetLayer(0)
    idx = lyr.GetLayerDefn().GetFieldIndex(field)
    got = {f.GetFID(): (f.GetField(field) if idx >= 0 else None) for f in lyr}
    ds = None
    return got


def leftovers(folder):
    return [f for f in os.listdir(folder) if f.startswith(".terrascene")]


# ------------------------------------------------------------------ full disk
FORMATS = [("parcels.gpkg", "GPKG", "Texture_image"),
           ("parcels.shp", "ESRI Shapefile", "Texture_im"),
           ("parcels.geojson", "GeoJSON", "Texture_image")]


@pytest.mark.parametrize("name,driver,field", FORMATS)
def test_write_back_on_a_full_disk_never_loses_data(disk, name, driver, field):
    work = disk.dir / "w"
    work.mkdir()
    make_parcels(work / name, driver, 12)
    tex = make_textures(work)
    size = sum(f.stat().st_size for f in work.iterdir() if f.is_file())
    ok = fail = 0
    for k in range(LEVELS):
        # from nothing free to a little more than a full copy (the region
        # where writers run out mid-way)
        free = int(k * 4.0 * size / (LEVELS - 1))
        before = hashes(work)
        disk.leave_free(free)
        p = disk.run("select", "--write", "--json", "--parcels", work / name, "--textures", tex)
        disk.clear()
        if p.returncode == 0:
            ok += 1
            vals = field_of(work / name, field)
            assert len(vals) == 144 and all(v and v.endswith(".png") for v in vals.values()), \
                f"level {free}: exit 0 but the field reads back wrong"
            # the next level starts from the written file: drop the field again
            make_parcels_fresh(work, name, driver)
        else:
            fail += 1
            assert hashes(work) == before, f"level {free} B free: failed write changed files:\n{p.stderr}"
            assert "replaced" not in p.stderr
            assert p.stderr.strip()
        assert not leftovers(work), f"level {free}: temporaries left: {leftovers(work)}"
    assert ok and fail, (ok, fail)  # the scan crossed the point where it starts to fit


def make_parcels_fresh(work, name, driver):
    for f in list(work.iterdir()):
        if f.is_file() and f.stem == "parcels":
            f.unlink()
    make_parcels(work / name, driver, 12)


@pytest.mark.parametrize("ext", ["gpkg", "obj"])
def test_tin_output_on_a_full_disk_keeps_the_old_file(disk, ext):
    work = disk.dir / "t"
    work.mkdir()
    make_parcels(work / "parcels.gpkg", "GPKG", 4)
    make_points(work / "pts.gpkg", 4)
    out = work / f"tin.{ext}"
    out.write_bytes(b"the previous output")
    probe = disk.run("tin", "--parcels", work / "parcels.gpkg", "--elevation", work / "pts.gpkg",
                     "-o", work / f"probe.{ext}")
    assert probe.returncode == 0, probe.stderr
    need = (work / f"probe.{ext}").stat().st_size
    (work / f"probe.{ext}").unlink()
    ok = fail = 0
    for k in range(12):
        free = int(k * 1.5 * need / 11)
        before = hashes(work)
        disk.leave_free(free)
        p = disk.run("tin", "--parcels", work / "parcels.gpkg", "--elevation", work / "pts.gpkg",
                     "-o", out)
        disk.clear()
        if p.returncode == 0:
            ok += 1
            assert out.stat().st_size > 100
            if ext == "gpkg":
                ds = ogr.Open(str(out))
                assert ds.GetLayerByName("tin").GetFeatureCount() > 0
                ds = None
            out.write_bytes(b"the previous output")
        else:
            fail += 1
            assert hashes(work) == before, p.stderr
        assert not leftovers(work), leftovers(work)
    assert ok and fail, (ok, fail)


def test_png_output_on_a_full_disk_keeps_the_old_file(disk):
    work = disk.dir / "r"
    work.mkdir()
    make_parcels(work / "parcels.gpkg", "GPKG", 3)
    make_points(work / "pts.gpkg", 3)
    tex = make_textures(work)
    out = work / "view.png"
    out.write_bytes(b"old png")
    args = ["render", "--parcels", work / "parcels.gpkg", "--elevation", work / "pts.gpkg",
            "--textures", tex, "--width", "160", "--height", "120"]
    probe = disk.run(*args, "-o", work / "probe.png")
    assert probe.returncode == 0, probe.stderr
    need = (work / "probe.png").stat().st_size
    (work / "probe.png").unlink()
    ok = fail = 0
    for k in range(10):
        free = int(k * 1.4 * need / 9)
        before = hashes(work)
        disk.leave_free(free)
        p = disk.run(*args, "-o", out)
        disk.clear()
        if p.returncode == 0:
            ok += 1
            assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            out.write_bytes(b"old png")
        else:
            fail += 1
            assert hashes(work) == before, p.stderr
        assert not leftovers(work), leftovers(work)
    assert ok and fail, (ok, fail)


# ------------------------------------------------------------------ kill -9
@pytest.mark.parametrize("name,driver,field", FORMATS)
def test_kill_during_write_back_loses_nothing(tmp_path, name, driver, field):
    make_parcels(tmp_path / name, driver, 40)
    tex = make_textures(tmp_path)
    probe_dir = tmp_path / "probe"
    probe_dir.mkdir()
    make_parcels(probe_dir / name, driver, 40)
    t0 = time.monotonic()
    p = subprocess.run([str(BIN), "select", "--write", "--quiet", "--parcels", probe_dir / name,
                        "--textures", tex], capture_output=True, text=True)
    dt = time.monotonic() - t0
    assert p.returncode == 0, p.stderr
    rng = random.Random(11)
    kills = 0
    for k in range(10):
        delay = rng.uniform(0.02, 1.0) * dt
        proc = subprocess.Popen([str(BIN), "select", "--write", "--quiet", "--parcels",
                                 tmp_path / name, "--textures", tex],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
        # a read-only open through terrascene (rolls a hot journal back) ...
        r = subprocess.run([str(BIN), "info", "--json", "--parcels", tmp_path / name],
                           capture_output=True, text=True)
        assert r.returncode == 0, f"after kill {k}: {r.stderr}"
        # ... then the data: all old (no field / unset) or all new
        vals = field_of(tmp_path / name, field)
        assert len(vals) == 1600
        kinds = {bool(v) for v in vals.values()}
        assert len(kinds) == 1, f"after kill {k}: half-written field"
    assert kills >= 3, kills
    # the next write-back completes and cleans every leftover
    p = subprocess.run([str(BIN), "select", "--write", "--quiet", "--parcels", tmp_path / name,
                        "--textures", tex], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert not leftovers(tmp_path), leftovers(tmp_path)
    assert not (tmp_path / (name + "-journal")).exists()


def test_kill_during_tin_output_keeps_the_old_file(tmp_path):
    make_parcels(tmp_path / "parcels.gpkg", "GPKG", 10)
    make_points(tmp_path / "pts.gpkg", 30)
    out = tmp_path / "tin.gpkg"
    args = [str(BIN), "tin", "--quiet", "--parcels", tmp_path / "parcels.gpkg", "--elevation",
            tmp_path / "pts.gpkg", "-o", out]
    t0 = time.monotonic()
    assert subprocess.run(args).returncode == 0
    dt = time.monotonic() - t0
    ds = ogr.Open(str(out))
    n_old = ds.GetLayerByName("tin").GetFeatureCount()
    ds = None
    rng = random.Random(5)
    for k in range(8):
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 1.0) * dt)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        ds = ogr.Open(str(out))
        n = ds.GetLayerByName("tin").GetFeatureCount()
        ds = None
        assert n == n_old  # the old file or the complete new one, never a part
    assert subprocess.run(args).returncode == 0
    assert not leftovers(tmp_path), leftovers(tmp_path)


def test_gpkg_write_back_on_a_nearly_full_disk_leaves_it_byte_identical(disk):
    """Issue 18 item 7: the levels where SQLite runs out mid-transaction (a
    few pages free) changed gpkg_contents.last_change on the old code."""
    work = disk.dir / "g"
    work.mkdir()
    make_parcels(work / "parcels.gpkg", "GPKG", 12)
    tex = make_textures(work)
    for free in list(range(0, 80 * 1024, 4096)) + [4 << 20]:
        before = hashes(work)
        disk.leave_free(free)
        p = disk.run("select", "--write", "--parcels", work / "parcels.gpkg", "--textures", tex)
        disk.clear()
        if p.returncode == 0:
            assert free > 80 * 1024, f"{free} B free: written where it cannot fit?"
            vals = field_of(work / "parcels.gpkg", "Texture_image")
            assert all(v and v.endswith(".png") for v in vals.values())
        else:
            assert hashes(work) == before, f"{free} B free: a failed write changed the file:\n{p.stderr}"
            assert "nothing was written" in p.stderr
