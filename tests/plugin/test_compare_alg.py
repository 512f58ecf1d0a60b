"""terrascene:compare through qgis_process.bin (the plugin enabled in a fresh
profile, as test_export_alg.py does): on the sample the per-parcel table
(read back with OGR) and the JSON summary carry exactly the figures the
bindings' Scene.compare() gives for the same inputs (computed here in this
process, an independent run of the library), every parcel of the layer has
one row, and the summary keeps l2_stretch as {"flatten", "projection"}.
A missing elevation input is refused naming ELEVATION.
"""
import json
import math
import os
import shutil
import subprocess

import pytest
from osgeo import ogr

from conftest import PLUGIN_DIR, needs_render

QP = shutil.which("qgis_process.bin") or "/usr/bin/qgis_process.bin"
pytestmark = pytest.mark.skipif(not os.path.exists(QP), reason="qgis_process.bin not installed")


def run_qp(env, *args, timeout=300):
    return subprocess.run([QP] + list(args), env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def qp(tmp_path_factory):
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(tmp_path_factory.mktemp("qgis_process_compare") / "cfg")
    env["QGIS_PLUGINPATH"] = os.environ.get("TERRASCENE_PLUGIN_DIR") or PLUGIN_DIR
    r = run_qp(env, "plugins", "enable", "terrascene_qgis")
    assert r.returncode == 0, r.stdout + r.stderr
    return env


def bindings_comparison(sample):
    """Scene.compare() on the sample, straight through the bindings."""
    import terrascene as ts
    s = ts.Scene()
    s.read_parcels(str(sample / "parcels.gpkg"), ("corn", "wheat", "barley", "unused"))
    s.read_elevation(str(sample / "elevation.gpkg"))
    s.read_textures(str(sample / "textures.csv"))
    s.run(("flatten", "projection"), prepare=False)
    c = s.compare()
    return s, c


def same(a, b):
    if a is None or b is None:
        return a is None and (b is None or not math.isfinite(b))
    return a == pytest.approx(b, rel=1e-9, abs=1e-12)


@needs_render()
def test_qgis_process_compare_table_and_summary_are_the_bindings_figures(qp, sample, tmp_path):
    table = str(tmp_path / "cmp.gpkg")
    summ = str(tmp_path / "summary.json")
    r = run_qp(qp, "--json", "run", "terrascene:compare", "--",
               "PARCELS=%s" % (sample / "parcels.gpkg"),
               "ELEVATION=%s" % (sample / "elevation.gpkg"),
               "TEXTURES=%s" % (sample / "textures.csv"),
               "OUTPUT=%s" % table, "SUMMARY=%s" % summ)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{"):])
    assert res["results"]["SUMMARY"] == summ
    ds = ogr.Open(table)
    lyr = ds.GetLayer(0)
    assert lyr.GetGeomType() == ogr.wkbNone
    rows = {f.GetField("parcel_fid"): f for f in lyr}
    pds = ogr.Open(str(sample / "parcels.gpkg"))
    layer_fids = {f.GetFID() for f in pds.GetLayer(0)}
    assert set(rows) == layer_fids

    s, c = bindings_comparison(sample)
    assert len(c) == len(rows)
    for p in c.parcels():
        f = rows[p["fid"]]
        for m in ("flatten", "projection"):
            assert same(f.GetField(m + "_l2"), p[m].l2_stretch)
            assert same(f.GetField(m + "_linf"), p[m].linf_stretch)
        assert f.GetField("l2_winner") == p["l2_winner"]
        assert f.GetField("linf_winner") == p["linf_winner"]
        assert f.GetField("artefact") == int(p["artefact"])
        assert f.GetField("steep_triangles") == p["steep_triangles"]
        assert f.GetField("triangles") == p["triangles"]
        assert same(f.GetField("mean_slope_deg"), p["mean_slope_deg"])
    with open(summ, encoding="utf-8") as fh:
        js = json.load(fh)
    bs = c.summary()
    for m in ("flatten", "projection"):
        assert same(js["l2_stretch"][m], bs["clean"][m]["total"].l2_stretch)
        assert same(js["linf_stretch"][m], bs["clean"][m]["total"].linf_stretch)
        assert same(js["all"][m]["median_l2"], bs["all"][m]["median_l2"])
    assert js["parcels"] == bs["parcels"]
    assert js["artefact_parcels"] == bs["artefact_parcels"]
    assert js["l2_verdict"] == bs["l2_verdict"]
    assert js["l2_clean"] == bs["l2_clean"]
    assert sorted(js["artefact_fids"]) == sorted(p["fid"] for p in c.parcels() if p["artefact"])
    # the table's own majority is the summary's tally (an independent count)
    wins = [f.GetField("l2_winner") for fid, f in rows.items() if not f.GetField("artefact")]
    assert js["l2_clean"]["flatten"] == wins.count("flatten")
    assert js["l2_clean"]["projection"] == wins.count("projection")
    c.close()
    s.close()


def test_qgis_process_compare_needs_elevation(qp, sample, tmp_path):
    r = run_qp(qp, "run", "terrascene:compare", "--",
               "PARCELS=%s" % (sample / "parcels.gpkg"),
               "TEXTURES=%s" % (sample / "textures.csv"),
               "OUTPUT=%s" % (tmp_path / "t.gpkg"), "SUMMARY=%s" % (tmp_path / "s.json"))
    assert r.returncode != 0
    out = r.stdout + r.stderr
    assert "ELEVATION" in out and "Traceback" not in out
    assert not (tmp_path / "s.json").exists()
