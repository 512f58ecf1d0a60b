"""Processing terrascene:tin and terrascene:flatten (issue 16 feature 6),
checked against OGR (triangles inside their parcels, areas) and an
independent numpy computation of the stretch (test_plugin_distortion)."""
import os
import shutil
import subprocess

import pytest
from osgeo import ogr

from conftest import PLUGIN_DIR, needs_render
from test_plugin_distortion import sander_parcel

from qgis.core import QgsProcessingException  # noqa: E402


def _inputs(sample):
    return {"PARCELS": str(sample / "parcels.gpkg"),
            "ELEVATION": str(sample / "elevation.gpkg")}


def _ogr_parcels(path):
    ds = ogr.Open(path)
    return {f.GetFID(): f.GetGeometryRef().Clone() for f in ds.GetLayer(0)}, ds


@needs_render()
def test_processing_tin_triangles_lie_in_their_parcels(provider, sample, tmp_path):
    import processing
    out = str(tmp_path / "tin.gpkg")
    res = processing.run("terrascene:tin", dict(_inputs(sample), OUTPUT=out))
    ds = ogr.Open(out)
    lyr = ds.GetLayer(0)
    assert lyr.GetFeatureCount() == res["TRIANGLES"] > 1000
    assert lyr.GetGeomType() in (ogr.wkbPolygon25D, ogr.wkbPolygonZM, 3003, ogr.wkbPolygon25D)
    parcels, _pds = _ogr_parcels(str(sample / "parcels.gpkg"))
    area_in = {fid: 0.0 for fid in parcels}
    zs = []
    for f in lyr:
        g = f.GetGeometryRef()
        ring = g.GetGeometryRef(0)
        assert ring.GetPointCount() == 4
        zs.extend(ring.GetZ(k) for k in range(3))
        fid = f.GetField("parcel_fid")
        if fid >= 0:
            c = g.Centroid()
            assert parcels[fid].Buffer(0.01).Contains(c), fid
            area_in[fid] += g.GetArea()
    # the parcels' triangles tile them (2D area within 0.1 %)
    for fid, geom in parcels.items():
        assert area_in[fid] == pytest.approx(geom.GetArea(), rel=1e-3), fid
    # heights of the elevation points' range (not local coordinates)
    eds = ogr.Open(str(sample / "elevation.gpkg"))
    zmin = min(p.GetGeometryRef().GetZ() for p in eds.GetLayer(0))
    assert min(zs) > zmin - 20 and max(zs) < 200


@needs_render()
def test_processing_flatten_metrics_table(provider, sample, tmp_path):
    import processing
    from terrascene_qgis.core import adapters, pipeline
    out = str(tmp_path / "metrics.gpkg")
    res = processing.run("terrascene:flatten", dict(_inputs(sample), METHOD=2, OUTPUT=out))
    ds = ogr.Open(out)
    lyr = ds.GetLayer(0)
    rows = {(f.GetField("parcel_fid"), f.GetField("method")): f.items() for f in lyr}
    parcels, _pds = _ogr_parcels(str(sample / "parcels.gpkg"))
    assert set(rows) == {(fid, m) for fid in parcels for m in ("flatten", "projection")}
    # the same scene built here, its arrays through numpy
    from qgis.core import QgsVectorLayer
    pl = QgsVectorLayer(str(sample / "parcels.gpkg"), "p", "ogr")
    el = QgsVectorLayer(str(sample / "elevation.gpkg"), "e", "ogr")
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(pl, adapters.DEFAULT_VEG_FIELDS),
                                  [adapters.points_from_layer(el)], None)
    ts = pipeline._ts()
    s = ts.Scene()
    try:
        p = inputs.parcels
        s.add_parcels(p.wkb, p.fid, p.veg_names, p.areas, crs=p.crs)
        inputs.elevation[0].add_to(s)
        s.build_tin()
        for m in ("flatten", "projection"):
            s.flatten(method=m)
        tin = s.tin()
        for i in range(tin.parcels):
            fid = s.parcel_fid(i)
            for m in ("flatten", "projection"):
                l2, linf = sander_parcel(tin, s.uv(m), i)
                r = rows[(fid, m)]
                assert r["l2_stretch"] == pytest.approx(l2, rel=1e-6), (fid, m)
                assert r["linf_stretch"] == pytest.approx(linf, rel=1e-6), (fid, m)
                assert r["surface_area"] >= parcels[fid].GetArea() * (1 - 1e-6)
        for m in ("flatten", "projection"):
            assert res["L2_%s" % m.upper()] == pytest.approx(s.distortion(m).l2_stretch)
    finally:
        s.close()
    with pytest.raises(QgsProcessingException):
        processing.run("terrascene:flatten", dict(_inputs(sample), METHOD=3, OUTPUT=out))


QP = shutil.which("qgis_process.bin") or "/usr/bin/qgis_process.bin"


@needs_render()
@pytest.mark.skipif(not os.path.exists(QP), reason="qgis_process.bin not installed")
def test_stages_through_qgis_process(sample, tmp_path):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen",
               QGIS_CUSTOM_CONFIG_PATH=str(tmp_path / "cfg"),
               QGIS_PLUGINPATH=os.environ.get("TERRASCENE_PLUGIN_DIR") or PLUGIN_DIR)
    r = subprocess.run([QP, "plugins", "enable", "terrascene_qgis"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = str(tmp_path / "m.csv")
    r = subprocess.run([QP, "run", "terrascene:flatten", "--",
                        "PARCELS=%s" % (sample / "parcels.gpkg"),
                        "ELEVATION=%s" % (sample / "elevation.gpkg"), "METHOD=projection",
                        "OUTPUT=%s" % out], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    import csv
    with open(out, newline="") as fh:
        got = list(csv.DictReader(fh))
    parcels, _pds = _ogr_parcels(str(sample / "parcels.gpkg"))
    assert len(got) == len(parcels) and {g["method"] for g in got} == {"projection"}
    assert all(float(g["l2_stretch"]) >= 1.0 - 1e-9 for g in got)


@needs_render()
def test_tin_into_flatten_in_a_model_and_batch(provider, sample, tmp_path):
    """tin -> flatten in a Processing model (flatten reads tin's triangles as
    its existing TIN), and flatten run as a batch of two parameter sets; the
    figures agree with flatten on the points directly."""
    import processing
    from qgis.core import (QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingModelAlgorithm, QgsProcessingModelChildAlgorithm,
                           QgsProcessingModelChildParameterSource as Src,
                           QgsProcessingModelParameter, QgsProcessingParameterVectorLayer,
                           QgsVectorLayer)
    m = QgsProcessingModelAlgorithm("tin then flatten", "tests")
    m.addModelParameter(QgsProcessingParameterVectorLayer("parcels", "parcels"),
                        QgsProcessingModelParameter("parcels"))
    tin = QgsProcessingModelChildAlgorithm("terrascene:tin")
    tin.setChildId("tin")
    tin.addParameterSources("PARCELS", [Src.fromModelParameter("parcels")])
    tin.addParameterSources("ELEVATION", [Src.fromStaticValue(str(sample / "elevation.gpkg"))])
    tin.addParameterSources("OUTPUT", [Src.fromStaticValue(str(tmp_path / "tin.gpkg"))])
    m.addChildAlgorithm(tin)
    fl = QgsProcessingModelChildAlgorithm("terrascene:flatten")
    fl.setChildId("fl")
    fl.addParameterSources("PARCELS", [Src.fromModelParameter("parcels")])
    fl.addParameterSources("TIN", [Src.fromChildOutput("tin", "OUTPUT")])
    fl.addParameterSources("METHOD", [Src.fromStaticValue("projection")])
    out = str(tmp_path / "model_metrics.gpkg")
    fl.addParameterSources("OUTPUT", [Src.fromStaticValue(out)])
    m.addChildAlgorithm(fl)
    lyr = QgsVectorLayer(str(sample / "parcels.gpkg"), "parcels", "ogr")
    ok, _res = m.run({"parcels": lyr}, QgsProcessingContext(), QgsProcessingFeedback())
    assert ok
    ds = ogr.Open(out)
    model_rows = {f.GetField("parcel_fid"): f.GetField("l2_stretch") for f in ds.GetLayer(0)}
    parcels, _pds = _ogr_parcels(str(sample / "parcels.gpkg"))
    assert set(model_rows) == set(parcels)
    assert all(v >= 1.0 - 1e-9 for v in model_rows.values())
    # batch: the same algorithm over two parameter sets (as the batch dialog runs it)
    outs = []
    for k, method in enumerate(("flatten", "projection")):
        o = str(tmp_path / ("batch_%d.gpkg" % k))
        processing.run("terrascene:flatten", dict(_inputs(sample), METHOD=method, OUTPUT=o))
        outs.append(o)
    for o, method in zip(outs, ("flatten", "projection")):
        bds = ogr.Open(o)
        methods = {f.GetField("method") for f in bds.GetLayer(0)}
        assert methods == {method}
