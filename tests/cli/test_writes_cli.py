"""CLI tests of the write paths (issue 18, data loss): every output through a
temporary file renamed when complete and checked, outputs that are inputs
refused, write-backs that keep symlinks, mode, owner and hard links, store
exactly the value (Shapefile encodings), recover after kill -9 (GeoPackage hot
journals, stale temporary folders, journals of multi-file replacements).

Expected values come from the files themselves read with osgeo.ogr, never
from an earlier run.  Full-disk and kill -9 loops: tests/faults (make
test-faults).

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/cli/test_writes_cli.py
GPL-2.0-or-later.
"""
import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from osgeo import ogr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_foundation_cli import (AREA_FIELDS, BASE_PARCELS, X0, Y0, assert_fails,  # noqa: E402
                                 make_layer, make_points, make_textures, run, srs_of,
                                 tree_hashes)

ogr.UseExceptions()


def dead_pid():
    """A process id that ran and is gone."""
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


@pytest.fixture
def fx(tmp_path):
    make_layer(tmp_path / "parcels.gpkg", "GPKG", BASE_PARCELS, AREA_FIELDS, layer="parcels")
    make_layer(tmp_path / "parcels.shp", "ESRI Shapefile", BASE_PARCELS, AREA_FIELDS)
    make_layer(tmp_path / "parcels.geojson", "GeoJSON", BASE_PARCELS, AREA_FIELDS)
    pts = [(X0 - 20 + 37.0 * i, Y0 - 20 + 29.0 * j, 30.0 + 0.02 * i + 0.01 * j)
           for i in range(10) for j in range(10)]
    make_points(tmp_path / "pts.gpkg", pts)
    make_textures(tmp_path)
    return tmp_path


def field_values(path, field):
    ds = ogr.Open(str(path))
    got = {f.GetFID(): f.GetField(field) for f in ds.GetLayer(0)}
    ds = None
    return got


def select_write(fx, spec, *extra, env=None):
    return run("select", "--write", "--json", "--parcels", spec, "--textures",
               fx / "textures.csv", *extra, env=env)


# ---------------------------------------------------------------- outputs
def test_tin_output_that_is_the_parcel_file_is_refused(fx):
    before = tree_hashes(fx)
    p = run("tin", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "pts.gpkg",
            "-o", fx / "parcels.gpkg")
    assert_fails(p, "parcels.gpkg", "input")
    assert tree_hashes(fx) == before


def test_tin_output_that_is_an_input_through_a_symlink_is_refused(fx):
    os.symlink(fx / "pts.gpkg", fx / "alias.gpkg")
    before = tree_hashes(fx)
    p = run("tin", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "pts.gpkg",
            "-o", fx / "alias.gpkg")
    assert_fails(p, "alias.gpkg", "input")
    assert tree_hashes(fx) == before


def test_tin_gpkg_replaces_an_old_output_and_keeps_a_symlink(fx):
    real = fx / "real"
    real.mkdir()
    (real / "tin.gpkg").write_bytes(b"old contents, not a GeoPackage")
    os.chmod(real / "tin.gpkg", 0o640)
    os.symlink(real / "tin.gpkg", fx / "tin.gpkg")
    p = run("tin", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "pts.gpkg",
            "-o", fx / "tin.gpkg", "--json")
    assert p.returncode == 0, p.stderr
    assert os.path.islink(fx / "tin.gpkg")
    assert (os.stat(real / "tin.gpkg").st_mode & 0o777) == 0o640
    ds = ogr.Open(str(real / "tin.gpkg"))
    n = ds.GetLayerByName("tin").GetFeatureCount()
    ds = None
    assert n > 0
    assert not [f for f in os.listdir(real) if f.startswith(".terrascene")]


def test_render_output_that_is_the_texture_table_is_refused(fx):
    before = tree_hashes(fx)
    p = run("render", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "pts.gpkg",
            "--textures", fx / "textures.csv", "-o", fx / "textures.csv")
    assert p.returncode != 0
    assert "textures.csv" in p.stderr and "input" in p.stderr
    assert tree_hashes(fx) == before


# ---------------------------------------------------------------- write-back
def test_write_back_through_a_symlink_keeps_the_link(fx):
    real = fx / "store"
    real.mkdir()
    os.replace(fx / "parcels.geojson", real / "parcels.geojson")
    os.symlink(real / "parcels.geojson", fx / "parcels.geojson")
    p = select_write(fx, fx / "parcels.geojson")
    assert p.returncode == 0, p.stderr
    assert os.path.islink(fx / "parcels.geojson")
    vals = field_values(real / "parcels.geojson", "Texture_image")
    assert len(vals) == len(BASE_PARCELS) and all(v for v in vals.values())


@pytest.mark.skipif(os.geteuid() != 0, reason="changing a file's owner needs root")
@pytest.mark.parametrize("name", ["parcels.geojson", "parcels.shp"])
def test_write_back_keeps_mode_and_owner(fx, name):
    files = [fx / name] if name.endswith("json") else \
        [fx / ("parcels" + e) for e in (".shp", ".shx", ".dbf", ".prj")]
    for f in files:
        os.chmod(f, 0o664)
        os.chown(f, 1234, 4321)
    p = select_write(fx, fx / name)
    assert p.returncode == 0, p.stderr
    for f in files:
        st = os.stat(f)
        assert (st.st_mode & 0o7777, st.st_uid, st.st_gid) == (0o664, 1234, 4321), f


@pytest.mark.parametrize("name,linked", [("parcels.geojson", "parcels.geojson"),
                                         ("parcels.shp", "parcels.dbf")])
def test_write_back_refuses_to_break_a_hard_link(fx, name, linked):
    os.link(fx / linked, fx / ("other_" + linked))
    before = tree_hashes(fx)
    p = select_write(fx, fx / name)
    assert_fails(p, "hard link", "nothing was written")
    assert tree_hashes(fx) == before
    assert os.stat(fx / linked).st_ino == os.stat(fx / ("other_" + linked)).st_ino


def test_shapefile_non_latin1_value_is_stored_as_utf8_with_cpg(fx):
    rows = [(1, "corn", "tex/корн_玉米.png"), (2, "wheat", "tex/wheat.png"),
            (3, "barley", "tex/barley.png"), (4, "unused", "tex/soil.png")]
    (fx / "tex" / "корн_玉米.png").write_bytes((fx / "tex" / "corn.png").read_bytes())
    make_textures(fx, rows, "uni.csv")
    assert not (fx / "parcels.cpg").exists()
    p = run("select", "--write", "--json", "--parcels", fx / "parcels.shp", "--textures",
            fx / "uni.csv")
    assert p.returncode == 0, p.stderr
    assert (fx / "parcels.cpg").read_text().strip().upper() in ("UTF-8", "UTF8")
    got = field_values(fx / "parcels.shp", "Texture_im")
    want = {fid: str((fx / "tex" / "корн_玉米.png").resolve()) for fid in (0,)}
    assert got[0] == want[0]
    assert not any("?" in v for v in got.values() if v)


def test_shapefile_value_its_encoding_cannot_store_is_refused(fx):
    # a Shapefile declared ISO-8859-1 with a Latin-1 value already stored
    drv = ogr.GetDriverByName("ESRI Shapefile")
    ds = drv.CreateDataSource(str(fx / "lat"))
    lyr = ds.CreateLayer("lat", srs_of(32638), ogr.wkbPolygon, options=["ENCODING=ISO-8859-1"])
    for n, t in AREA_FIELDS + [("note", ogr.OFTString)]:
        lyr.CreateField(ogr.FieldDefn(n, t))
    for wkt, vals in BASE_PARCELS:
        f = ogr.Feature(lyr.GetLayerDefn())
        for k, v in vals.items():
            if v is not None:
                f.SetField(k, v)
        f.SetField("note", "café")
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        lyr.CreateFeature(f)
    ds = None
    rows = [(1, "corn", "tex/Ωmega.png"), (2, "wheat", "tex/wheat.png"),
            (3, "barley", "tex/barley.png"), (4, "unused", "tex/soil.png")]
    make_textures(fx, rows, "om.csv")
    (fx / "tex" / "Ωmega.png").write_bytes((fx / "tex" / "corn.png").read_bytes())
    before = tree_hashes(fx)
    p = run("select", "--write", "--json", "--parcels", fx / "lat" / "lat.shp", "--textures",
            fx / "om.csv")
    assert_fails(p, "encoding", "nothing was written")
    assert tree_hashes(fx) == before


def test_stale_write_folders_of_dead_processes_are_cleaned(fx):
    dead = fx / f".terrascene-write-{dead_pid()}-abc123"
    dead.mkdir()
    (dead / "parcels.geojson").write_text("x" * 1000)
    live = fx / f".terrascene-write-{os.getpid()}-def456"
    live.mkdir()
    p = select_write(fx, fx / "parcels.geojson")
    assert p.returncode == 0, p.stderr
    assert not dead.exists()
    assert live.exists()


def test_journal_of_an_interrupted_replacement_is_rolled_forward(fx):
    # the state a kill -9 between two renames leaves: a verified copy still
    # in its folder and the journal naming it
    tmpd = fx / f".terrascene-write-{dead_pid()}-zzz999"
    tmpd.mkdir()
    make_layer(tmpd / "parcels.geojson", "GeoJSON",
               [(w, dict(v, marker=7.0)) for w, v in BASE_PARCELS],
               AREA_FIELDS + [("marker", ogr.OFTReal)])
    (fx / ".terrascene-journal-parcels.geojson").write_text(
        f"{tmpd / 'parcels.geojson'}\t{fx / 'parcels.geojson'}\n")
    p = select_write(fx, fx / "parcels.shp")  # any write-back in the folder
    assert p.returncode == 0, p.stderr
    assert set(field_values(fx / "parcels.geojson", "marker").values()) == {7.0}
    assert not (fx / ".terrascene-journal-parcels.geojson").exists()
    assert not tmpd.exists()


def test_gpkg_hot_journal_after_kill_is_rolled_back_on_read(fx):
    before = (fx / "parcels.gpkg").read_bytes()
    code = ("import sqlite3, os, sys\n"
            "c = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
            "c.execute('PRAGMA cache_size=1')\n"
            "c.execute('BEGIN')\n"
            "c.execute(\"UPDATE gpkg_contents SET description = 'half-written'\")\n"
            "c.execute(\"CREATE TABLE junk(x)\")\n"
            "c.execute(\"INSERT INTO junk SELECT randomblob(4000) FROM (WITH RECURSIVE r(i) AS "
            "(SELECT 1 UNION ALL SELECT i+1 FROM r WHERE i < 500) SELECT i FROM r)\")\n"
            "os.kill(os.getpid(), 9)\n")
    subprocess.run([sys.executable, "-c", code, str(fx / "parcels.gpkg")])
    assert (fx / "parcels.gpkg-journal").exists()
    assert (fx / "parcels.gpkg-journal").stat().st_size > 0
    p = run("select", "--json", "--parcels", fx / "parcels.gpkg", "--textures",
            fx / "textures.csv")
    assert p.returncode == 0, p.stderr
    assert "hot journal" in p.stderr
    ds = ogr.Open(str(fx / "parcels.gpkg"))
    n = ds.GetLayer(0).GetFeatureCount()
    ds = None
    assert n == len(BASE_PARCELS)
    assert (fx / "parcels.gpkg").read_bytes() == before


def test_gpkg_journal_of_a_writer_killed_before_its_sync_is_not_an_error(fx):
    """A writer killed before it synced its journal leaves '<file>-journal'
    with the header magic still zeros (SQLite writes the magic only after
    the sync, and no database page before it): SQLite calls it not hot and
    the database is intact.  Seen in CI after a kill -9 of select --write:
    this must read, even from a read-only file, and say nothing of it."""
    before = (fx / "parcels.gpkg").read_bytes()
    code = ("import sqlite3, os, sys\n"
            "c = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
            "c.execute('PRAGMA cache_size=1')\n"
            "c.execute('BEGIN')\n"
            "c.execute(\"UPDATE gpkg_contents SET description = 'half-written'\")\n"
            "c.execute(\"CREATE TABLE junk(x)\")\n"
            "c.execute(\"INSERT INTO junk SELECT randomblob(4000) FROM (WITH RECURSIVE r(i) AS "
            "(SELECT 1 UNION ALL SELECT i+1 FROM r WHERE i < 500) SELECT i FROM r)\")\n"
            "os.kill(os.getpid(), 9)\n")
    probe = fx / "probe.gpkg"
    probe.write_bytes(before)
    subprocess.run([sys.executable, "-c", code, str(probe)])
    journal = (fx / "probe.gpkg-journal").read_bytes()
    assert len(journal) > 512 and journal[0] != 0  # a real, hot journal ...
    (fx / "probe.gpkg-journal").unlink()
    probe.unlink()
    # ... with its header as it stands before the sync
    (fx / "parcels.gpkg-journal").write_bytes(bytes(28) + journal[28:])
    for mode in (0o644, 0o444):
        (fx / "parcels.gpkg").chmod(mode)
        p = run("select", "--json", "--parcels", fx / "parcels.gpkg", "--textures",
                fx / "textures.csv")
        assert p.returncode == 0, p.stderr
        assert "journal" not in p.stderr
        assert len(json.loads(p.stdout)["parcels"]) == len(BASE_PARCELS)
        assert (fx / "parcels.gpkg").read_bytes() == before
    (fx / "parcels.gpkg").chmod(0o644)
    # the next write-back overwrites that journal and removes it
    p = select_write(fx, fx / "parcels.gpkg")
    assert p.returncode == 0, p.stderr
    assert not (fx / "parcels.gpkg-journal").exists()


def test_tin_gpkg_spatial_index_is_complete_and_valid(fx):
    """The bulk-loaded R-tree: SQLite's own rtreecheck, one entry per
    triangle, and window queries that agree with a brute-force scan of the
    triangles' own bounding boxes (read with OGR)."""
    out = fx / "tin.gpkg"
    p = run("tin", "--parcels", fx / "parcels.gpkg", "--elevation", fx / "pts.gpkg",
            "--max-edge", "15", "-o", out)
    assert p.returncode == 0, p.stderr
    ds = ogr.Open(str(out))
    lyr = ds.GetLayerByName("tin")
    boxes = {f.GetFID(): f.GetGeometryRef().GetEnvelope() for f in lyr}
    ds = None
    assert len(boxes) > 200
    con = sqlite3.connect(str(out))
    assert con.execute("SELECT rtreecheck('rtree_tin_geom')").fetchone()[0] == "ok"
    assert con.execute("SELECT count(*) FROM rtree_tin_geom").fetchone()[0] == len(boxes)
    ext = con.execute("SELECT extension_name FROM gpkg_extensions WHERE table_name = 'tin'").fetchall()
    assert ("gpkg_rtree_index",) in ext
    trig = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'trigger'")}
    assert "rtree_tin_geom_insert" in trig and "rtree_tin_geom_delete" in trig
    import random
    rng = random.Random(4)
    for _ in range(25):
        x = X0 + rng.uniform(-20, 320)
        y = Y0 + rng.uniform(-20, 270)
        w = rng.uniform(1, 60)
        got = {r[0] for r in con.execute(
            "SELECT id FROM rtree_tin_geom WHERE maxx >= ? AND minx <= ? AND maxy >= ? AND miny <= ?",
            (x, x + w, y, y + w))}
        # float32 boxes are rounded outwards: every true hit is found, and
        # no hit is further than float32 rounding (1 m at 3.6e6) away
        want = {fid for fid, (a, b, c, d) in boxes.items()
                if b >= x and a <= x + w and d >= y and c <= y + w}
        near = {fid for fid, (a, b, c, d) in boxes.items()
                if b >= x - 1 and a <= x + w + 1 and d >= y - 1 and c <= y + w + 1}
        assert want <= got <= near
    con.close()
