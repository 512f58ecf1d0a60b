"""The dock's "Export 3D scene..." action (headless QGIS): the action is on
the dock's toolbar with its object name, and exporting the dock's scene
writes a GLB whose parcel nodes are the layer's features and whose main
texture coordinates are the dock's mapping; OBJ too; errors reach the
status line, not a traceback.
"""
import json
import os
import struct

import pytest
from qgis.core import Qgis, QgsProject

from conftest import needs_render
from test_plugin_headless import sample_job


def glb_json(path):
    with open(path, "rb") as fh:
        data = fh.read()
    assert struct.unpack_from("<I", data, 0)[0] == 0x46546C67
    return json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])


@needs_render()
def test_dock_export_action(qgis_app, sample, tmp_path):
    from terrascene_qgis.core.task import RenderTask
    from terrascene_qgis.gui.dock import ResultDock
    parcels, inputs, params = sample_job(sample)
    QgsProject.instance().addMapLayer(parcels)
    task = RenderTask(inputs, params)
    assert task.run(), task.error
    dock = ResultDock()
    try:
        dock.set_result(task.scene, task.results, params, parcels)
        names = [a.objectName() for a in dock.findChildren(type(dock.act_export))]
        assert "terrasceneExportScene" in names
        out = dock.export_scene(str(tmp_path / "dock.glb"), "glb")
        doc = glb_json(out)
        nodes = {n["name"] for n in doc["nodes"]}
        assert nodes - {"outside"} == {"parcel_%d" % f.id() for f in parcels.getFeatures()}
        assert doc["asset"]["extras"]["mappings"][0] == params.method
        dock.export_scene(str(tmp_path / "dock.obj"), "obj")
        assert (tmp_path / "dock.mtl").exists()
        with pytest.raises(OSError) as err:
            dock.export_scene(str(tmp_path / "dock.png"), "glb")
        assert "dock.png" in str(err.value)
    finally:
        dock.close()
        QgsProject.instance().removeMapLayer(parcels.id())


@needs_render()
def test_dock_export_dialog_opens_in_the_project_folder(qgis_app, sample, tmp_path,
                                                        monkeypatch):
    """Export 3D scene... opened at "terrascene.glb" relative to the process's
    working folder (the Save image defect 12 again); it now opens in the
    project's folder, then where the last export went."""
    from qgis.core import QgsSettings
    from terrascene_qgis.core.task import RenderTask
    from terrascene_qgis.gui import dock as dock_mod
    parcels, inputs, params = sample_job(sample)
    QgsProject.instance().addMapLayer(parcels)
    task = RenderTask(inputs, params)
    assert task.run(), task.error
    dock = dock_mod.ResultDock()
    said = []
    dock.notify = lambda text, level: said.append((text, level))
    proj = tmp_path / "project"
    out = tmp_path / "out"
    proj.mkdir()
    out.mkdir()
    asked = []
    try:
        dock.set_result(task.scene, task.results, params, parcels)
        QgsSettings().remove("terrascene/save_folder")
        dock.save_folder = None
        QgsProject.instance().setFileName(str(proj / "farm.qgz"))

        def fake(parent, title, start, filters):
            asked.append(start)
            return str(out / "myscene"), "glTF binary (*.glb)"
        monkeypatch.setattr(dock_mod.QFileDialog, "getSaveFileName", fake)
        dock.export_dialog()
        assert os.path.isabs(asked[0]) and os.path.dirname(asked[0]) == str(proj)
        assert (out / "myscene.glb").exists() and said[-1][1] == Qgis.Success
        glb_json(str(out / "myscene.glb"))
        dock.export_dialog()
        assert os.path.dirname(asked[1]) == str(out)
    finally:
        QgsProject.instance().setFileName("")
        QgsSettings().remove("terrascene/save_folder")
        dock.close()
        QgsProject.instance().removeMapLayer(parcels.id())
