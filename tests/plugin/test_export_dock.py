"""The dock's "Export 3D scene..." action (headless QGIS): the action is on
the dock's toolbar with its object name, and exporting the dock's scene
writes a GLB whose parcel nodes are the layer's features and whose main
texture coordinates are the dock's mapping; OBJ too; errors reach the
status line, not a traceback.
"""
import json
import struct

import pytest
from qgis.core import QgsProject

from conftest import needs_render
from test_plugin_headless import sample_job


def glb_json(path):
    data = open(path, "rb").read()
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
