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
import sys

import pytest
from osgeo import ogr

from conftest import PLUGIN_DIR, ROOT, needs_render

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


@needs_render()
def test_compare_in_a_model_after_tin_and_as_a_batch(provider, sample, tmp_path):
    """tin -> compare in a Processing model (compare reads tin's triangles as
    its existing TIN: the parcels' figures come out for every parcel), and
    compare run as a batch of two parameter sets on generated land with TIN
    walls: with STEEP_MARGIN=90 no parcel can be flagged; with 0 exactly the
    parcels whose steepest TIN triangle is steeper than the source data's
    steepest facet are (at least one)."""
    import processing
    from qgis.core import (QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingModelAlgorithm, QgsProcessingModelChildAlgorithm,
                           QgsProcessingModelChildParameterSource as Src,
                           QgsProcessingModelParameter, QgsProcessingParameterVectorLayer,
                           QgsVectorLayer)
    m = QgsProcessingModelAlgorithm("tin then compare", "tests")
    m.addModelParameter(QgsProcessingParameterVectorLayer("parcels", "parcels"),
                        QgsProcessingModelParameter("parcels"))
    tin = QgsProcessingModelChildAlgorithm("terrascene:tin")
    tin.setChildId("tin")
    tin.addParameterSources("PARCELS", [Src.fromModelParameter("parcels")])
    tin.addParameterSources("ELEVATION", [Src.fromStaticValue(str(sample / "elevation.gpkg"))])
    tin.addParameterSources("OUTPUT", [Src.fromStaticValue(str(tmp_path / "tin.gpkg"))])
    m.addChildAlgorithm(tin)
    cp = QgsProcessingModelChildAlgorithm("terrascene:compare")
    cp.setChildId("cmp")
    cp.addParameterSources("PARCELS", [Src.fromModelParameter("parcels")])
    cp.addParameterSources("TIN", [Src.fromChildOutput("tin", "OUTPUT")])
    cp.addParameterSources("TEXTURES", [Src.fromStaticValue(str(sample / "textures.csv"))])
    out = str(tmp_path / "model_cmp.gpkg")
    cp.addParameterSources("OUTPUT", [Src.fromStaticValue(out)])
    cp.addParameterSources("SUMMARY", [Src.fromStaticValue(str(tmp_path / "model.json"))])
    m.addChildAlgorithm(cp)
    lyr = QgsVectorLayer(str(sample / "parcels.gpkg"), "parcels", "ogr")
    ok, _res = m.run({"parcels": lyr}, QgsProcessingContext(), QgsProcessingFeedback())
    assert ok
    ds = ogr.Open(out)
    rows = {f.GetField("parcel_fid"): f.GetField("projection_l2") for f in ds.GetLayer(0)}
    pds = ogr.Open(str(sample / "parcels.gpkg"))
    assert set(rows) == {f.GetFID() for f in pds.GetLayer(0)}
    assert all(v >= 1.0 - 1e-9 for v in rows.values() if v is not None)
    # batch: two parameter sets, on generated real-like land whose stray
    # survey point beyond the data makes TIN walls (tests/cli/compare_land.py)
    sys.path.insert(0, os.path.join(ROOT, "tests", "cli"))
    import compare_land
    pp, ep, tp = compare_land.write(str(tmp_path / "land"))
    base = {"PARCELS": pp, "ELEVATION": ep, "TEXTURES": tp,
            "VEG_FIELDS": ["corn", "wheat"]}
    got = {}
    for margin in (0.0, 90.0):  # 0: flagged when steeper than the source at all
        o = str(tmp_path / ("batch_%d.gpkg" % margin))
        j = str(tmp_path / ("batch_%d.json" % margin))
        processing.run("terrascene:compare", dict(base, STEEP_MARGIN=margin, OUTPUT=o, SUMMARY=j))
        bds = ogr.Open(o)
        feats = [(f.GetField("artefact"), f.GetField("max_slope_deg"), f.GetField("triangles"))
                 for f in bds.GetLayer(0)]
        with open(j, encoding="utf-8") as fh:
            got[margin] = (feats, json.load(fh))
    feats, js = got[90.0]
    assert all(a == 0 for a, _, _ in feats) and js["artefact_parcels"] == 0
    feats, js = got[0.0]
    src = js["source_max_slope_deg"]
    expect = sum(1 for _, mx, n in feats if n and mx > src)
    assert sum(a for a, _, _ in feats) == expect == js["artefact_parcels"]
    assert expect >= 1  # the generated land's stray point makes TIN walls
    assert len(js["artefact_fids"]) == expect


@needs_render()
def test_compare_with_geometry_gives_each_row_its_parcel(provider, sample, tmp_path):
    """WITH_GEOMETRY=true: each row carries its parcel's polygon (area and
    centroid equal to the parcel's in the source file, read with OGR); the
    figures are those of the table without geometry."""
    import processing
    base = {"PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv")}
    g_out, t_out = str(tmp_path / "geom.gpkg"), str(tmp_path / "table.gpkg")
    processing.run("terrascene:compare", dict(base, WITH_GEOMETRY=True, OUTPUT=g_out,
                                              SUMMARY=str(tmp_path / "g.json")))
    processing.run("terrascene:compare", dict(base, OUTPUT=t_out, SUMMARY=str(tmp_path / "t.json")))
    pds = ogr.Open(str(sample / "parcels.gpkg"))
    src = {f.GetFID(): f.GetGeometryRef().Clone() for f in pds.GetLayer(0)}
    gds, tds = ogr.Open(g_out), ogr.Open(t_out)
    glyr = gds.GetLayer(0)
    assert ogr.GT_Flatten(glyr.GetGeomType()) in (ogr.wkbPolygon, ogr.wkbMultiPolygon)
    assert glyr.GetSpatialRef() is not None
    trows = {f.GetField("parcel_fid"): f.GetField("flatten_l2") for f in tds.GetLayer(0)}
    n = 0
    for f in glyr:
        fid = f.GetField("parcel_fid")
        g = f.GetGeometryRef()
        assert g is not None
        assert g.GetArea() == pytest.approx(src[fid].GetArea(), rel=1e-9)
        c1, c2 = g.Centroid(), src[fid].Centroid()
        assert (c1.GetX(), c1.GetY()) == pytest.approx((c2.GetX(), c2.GetY()), abs=1e-6)
        assert f.GetField("flatten_l2") == trows[fid]
        n += 1
    assert n == len(src) == len(trows)
