"""The dock saves and opens scene files (issue 17 item 1: "The plugin can
save and load it"), headless QGIS, on the messy real-land data of
tests/tools/realland.py (Web Mercator parcels in a non-ASCII folder and
layer, survey points in UTM, five crops with zeros and NULLs, RGBA
textures).  The dock had neither action before.

The reference for the opened scene is the dock's own render of the scene it
saved (the same parameters, the default view): byte-identical buffers.  The
file is read back with OGR and by the CLI (`render --scene`).
"""
import os
import subprocess
import sys

import numpy as np
import pytest
from osgeo import ogr
from qgis.core import QgsProject, QgsVectorLayer

from conftest import ROOT, needs_render

sys.path.insert(0, os.path.join(ROOT, "tests", "tools"))
import realland  # noqa: E402

BIN = os.path.join(ROOT, "build", "terrascene")


def job(d):
    from terrascene_qgis.core import adapters, pipeline
    parcels = QgsVectorLayer("%s|layername=%s" % (d / "parcelles été.gpkg", realland.LAYER), "parcelles été", "ogr")
    elev = QgsVectorLayer(str(d / "relevés utm.gpkg"), "relevés", "ogr")
    assert parcels.isValid() and elev.isValid()
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, list(realland.VEG)),
                                  [adapters.points_from_layer(elev)],
                                  adapters.textures_from_csv(str(d / "textures.csv")))
    params = pipeline.RenderParams(width=160, height=100, spp=1, method="flatten")
    return parcels, inputs, params


@needs_render()
def test_dock_saves_and_opens_a_scene_file_of_messy_land(qgis_app, tmp_path, monkeypatch):
    from qgis.core import Qgis
    from terrascene_qgis.core.task import RenderTask
    from terrascene_qgis.gui import dock as dock_mod
    from terrascene_qgis.gui.dock import ResultDock
    d, _ = realland.make(tmp_path)
    parcels, inputs, params = job(d)
    QgsProject.instance().addMapLayer(parcels)
    task = RenderTask(inputs, params, ["flatten", "projection"])
    assert task.run(), task.error
    dock, dock2 = ResultDock(), ResultDock()
    try:
        names = {a.objectName() for a in dock.findChildren(type(dock.act_export))}
        assert {"terrasceneSaveSceneFile", "terrasceneOpenSceneFile"} <= names
        # on the drop-down of the toolbar's Export 3D scene... button (the bars are full at 606 px)
        from qgis.PyQt.QtWidgets import QToolBar, QToolButton
        assert dock.act_export.menu().actions() == [dock.act_save_scene, dock.act_open_scene]
        bar = next(b for b in dock.findChildren(QToolBar) if dock.act_export in b.actions())
        assert bar.widgetForAction(dock.act_export).popupMode() == QToolButton.MenuButtonPopup
        dock.set_result(task.scene, task.results, params, parcels)
        path = str(d / "scène du dock.gpkg")
        dock.save_scene_file(path)
        ds = ogr.Open(path)
        names = {ds.GetLayer(i).GetName() for i in range(ds.GetLayerCount())}
        assert {"tin", "parcels", "textures", "terrascene_inputs", "terrascene_settings",
                "terrascene_arrays"} <= names
        recs = {(f.GetField("role"), f.GetField("path")) for f in ds.GetLayerByName("terrascene_inputs")}
        assert ("parcels", str(d / "parcelles été.gpkg")) in recs
        assert {p for r, p in recs if r == "texture image"} == {
            str(d / "images é" / n) for _, _, _, n in realland.TABLE}
        fids = {f.GetField("parcel_fid") for f in ds.GetLayerByName("parcels")}
        assert fids == {f.id() for f in parcels.getFeatures()}
        ds = None
        # opened in another dock: the same pixels and parcel ids as the dock that saved it
        dock2.open_scene_file(path, params)
        for m in ("flatten",):
            a, b = task.results[m], dock2.results[m]
            assert np.array_equal(np.asarray(a.rgba), np.asarray(b.rgba))
            assert np.array_equal(np.asarray(a.fid), np.asarray(b.fid))
            assert (np.asarray(b.fid) >= 0).sum() > 100
        # through the dialogs: ".gpkg" added, the message bar told
        said = []
        dock.notify = dock2.notify = lambda text, level: said.append((text, level))
        monkeypatch.setattr(dock_mod.QFileDialog, "getSaveFileName",
                            lambda *a: (str(tmp_path / "par la boîte"), dock_mod.ResultDock.SCENE_FILTER))
        dock.save_scene_file_dialog()
        assert (tmp_path / "par la boîte.gpkg").exists() and said[-1][1] == Qgis.Success, said
        monkeypatch.setattr(dock_mod.QFileDialog, "getOpenFileName",
                            lambda *a: (str(tmp_path / "par la boîte.gpkg"), dock_mod.ResultDock.SCENE_FILTER))
        dock2.open_scene_file_dialog()
        assert said[-1][1] == Qgis.Success, said
        dock2.apply_settings(method="projection")  # the other mapping is in the file too
        assert dock2.params.method == "projection"
        # the CLI reads the plugin's file
        if os.path.exists(BIN):
            r = subprocess.run([BIN, "render", "--scene", path, "-o", str(tmp_path / "cli.png"), "--width", "64",
                                "--height", "40", "-q"], capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
        # the parcel file edited since: opening names it
        ds = ogr.Open(str(d / "parcelles été.gpkg"), 1)
        lyr = ds.GetLayerByName(realland.LAYER)
        f = lyr.GetFeature(3)
        f.SetField("barley", 123.0)
        lyr.SetFeature(f)
        ds = None
        with pytest.raises(OSError) as err:
            ResultDock().open_scene_file(path, params)
        assert str(d / "parcelles été.gpkg") in str(err.value) and "changed" in str(err.value)
        # the dialog asks whether to open it as saved: No leaves the dock as it was, Yes opens it
        asked = []
        monkeypatch.setattr(dock_mod.QFileDialog, "getOpenFileName",
                            lambda *a: (path, dock_mod.ResultDock.SCENE_FILTER))
        for answer in (dock_mod.QMessageBox.No, dock_mod.QMessageBox.Yes):
            monkeypatch.setattr(dock_mod.QMessageBox, "question",
                                lambda parent, title, text, a=answer: asked.append(text) or a)
            dock3 = ResultDock()
            dock3.notify = lambda text, level: said.append((text, level))
            dock3.open_scene_file_dialog()
            assert str(d / "parcelles été.gpkg") in asked[-1]
            assert (dock3.scene is None) == (answer == dock_mod.QMessageBox.No)
            assert said[-1][1] == (Qgis.Critical if answer == dock_mod.QMessageBox.No else Qgis.Success), said
            dock3.close()
        with pytest.raises(OSError):
            ResultDock().save_scene_file(str(tmp_path / "empty.gpkg"))  # nothing to save yet
    finally:
        dock.close()
        dock2.close()
        QgsProject.instance().removeMapLayer(parcels.id())


@needs_render()
@pytest.mark.skipif(not os.path.exists(BIN), reason="build/terrascene not built")
def test_dock_opens_a_scene_file_terrascene_build_wrote(qgis_app, tmp_path):
    """A DEM scene (EPSG:4326 DEM with a nodata hole, Web Mercator parcels,
    mixed-crop strips) built by the CLI opens in the dock; its parcels are
    identified by the fids the layer has."""
    from terrascene_qgis.core import pipeline
    from terrascene_qgis.gui.dock import ResultDock
    d, inputs = realland.make(tmp_path, dem=True)
    path = str(d / "scène cli.gpkg")
    r = subprocess.run([BIN, "build", *inputs, "--mix", "strips", "-o", path], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    dock = ResultDock()
    try:
        params = pipeline.RenderParams(width=200, height=130, spp=1, method="projection")
        dock.open_scene_file(path, params)
        fid = np.asarray(dock.results["projection"].fid)
        seen = set(np.unique(fid[fid >= 0]).tolist())
        assert len(seen) > 10 and seen <= {f for f, _, _ in realland.parcels()}
        assert dock.fid_index() and set(dock.fid_index()) == {f for f, _, _ in realland.parcels()}
    finally:
        dock.close()


@needs_render()
def test_dock_scene_file_records_the_elevation_and_texture_table_files(qgis_app, tmp_path):
    """A scene saved from the dock recorded only the parcel layer's file (and
    the texture images): an edit of the survey points since was not seen
    and the old terrain was shown without a word.  The dock now records the
    files of every input it was built from; opening after an elevation edit
    names that file."""
    from terrascene_qgis.core.task import RenderTask
    from terrascene_qgis.gui.dock import ResultDock
    d, _ = realland.make(tmp_path)
    parcels, inputs, params = job(d)
    elev_file, table_file = str(d / "relevés utm.gpkg"), str(d / "textures.csv")
    assert [e.source for e in inputs.elevation] == [elev_file]
    QgsProject.instance().addMapLayer(parcels)
    task = RenderTask(inputs, params, ["flatten"])
    assert task.run(), task.error
    dock = ResultDock()
    try:
        dock.set_result(task.scene, task.results, params, parcels, inputs=inputs)
        path = str(tmp_path / "scène.gpkg")
        dock.save_scene_file(path)
        ds = ogr.Open(path)
        recs = {(f.GetField("role"), f.GetField("path")) for f in ds.GetLayerByName("terrascene_inputs")}
        ds = None
        assert {("parcels", str(d / "parcelles été.gpkg")), ("elevation", elev_file),
                ("textures", table_file)} <= recs, recs
        ResultDock().open_scene_file(path, params).close()  # unchanged: opens
        # a survey point 2 m higher since the save
        ds = ogr.Open(elev_file, 1)
        lyr = ds.GetLayer(0)
        f = lyr.GetNextFeature()
        g = f.GetGeometryRef().Clone()
        g.SetPoint(0, g.GetX(0), g.GetY(0), g.GetZ(0) + 2.0)
        f.SetGeometry(g)
        lyr.SetFeature(f)
        ds = None
        with pytest.raises(OSError) as err:
            ResultDock().open_scene_file(path, params)
        assert elev_file in str(err.value) and "changed" in str(err.value), str(err.value)
    finally:
        dock.close()
        QgsProject.instance().removeMapLayer(parcels.id())
