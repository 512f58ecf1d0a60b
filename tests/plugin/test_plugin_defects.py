"""Headless QGIS tests of the defects of issue 16 (each failed before its fix).

The dialog, the plugin's task path and the dock are driven as a user would
(offscreen Qt platform, real QGIS 3.22); expected values are recomputed
here from the inputs (OGR, QgsProject), not taken from the plugin.
"""
import os
import time
from unittest import mock

import numpy as np
import pytest
from osgeo import ogr

from conftest import needs_render

from qgis.core import Qgis, QgsApplication, QgsProject, QgsTask, QgsVectorLayer  # noqa: E402
from qgis.PyQt.QtCore import QCoreApplication, Qt  # noqa: E402
from qgis.PyQt.QtWidgets import QMainWindow  # noqa: E402

VEG = ["corn", "wheat", "barley", "unused"]


@pytest.fixture(autouse=True)
def _clean_settings():
    """The dialog saves its choices in QgsSettings: leave none of this file's
    (temporary) paths for the other test files."""
    yield
    from qgis.core import QgsSettings
    QgsSettings().remove("terrascene")


def layer(path, name="parcels"):
    lyr = QgsVectorLayer(path, name, "ogr")
    assert lyr.isValid(), path
    return lyr


def make_iface():
    from qgis.gui import QgisInterface
    mw = QMainWindow()
    iface = mock.Mock(spec=QgisInterface)
    iface.mainWindow.return_value = mw
    iface.addToolBar.side_effect = lambda name: mw.addToolBar(name)
    iface.activeLayer.return_value = None
    return iface, mw


def wait_task(task, timeout=120):
    t0 = time.time()
    while task.status() not in (QgsTask.Complete, QgsTask.Terminated):
        QCoreApplication.processEvents()
        time.sleep(0.01)
        assert time.time() - t0 < timeout, "task did not finish"
    for _ in range(20):
        QCoreApplication.processEvents()


def wait_idle(timeout=120):
    t0 = time.time()
    while QgsApplication.taskManager().countActiveTasks() > 0:
        QCoreApplication.processEvents()
        time.sleep(0.01)
        assert time.time() - t0 < timeout, "tasks did not finish"
    for _ in range(30):
        QCoreApplication.processEvents()


class LogCatcher:
    """Messages of QGIS's message log (the Log Messages panel) during a test."""

    def __init__(self):
        self.rows = []
        QgsApplication.messageLog().messageReceived.connect(self._got)

    def _got(self, msg, tag, level):
        self.rows.append((msg, tag, level))

    def close(self):
        QgsApplication.messageLog().messageReceived.disconnect(self._got)

    def tracebacks(self):
        return [m for m, _t, _l in self.rows if "Traceback" in m]


def plugin_with_sample(sample):
    from terrascene_qgis import classFactory
    iface, mw = make_iface()
    plugin = classFactory(iface)
    plugin.initGui()
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayers([elev, parcels])
    dlg = plugin.open_dialog(parcels)
    dlg.elev.setLayer(elev)
    dlg.tex_csv_radio.setChecked(True)
    dlg.tex_csv.setFilePath(str(sample / "textures.csv"))
    for i in range(dlg.veg.count()):
        dlg.veg.item(i).setCheckState(Qt.Checked if dlg.veg.item(i).text() in VEG
                                      else Qt.Unchecked)
    dlg.width_.setValue(160)
    dlg.height_.setValue(100)
    dlg.spp.setCurrentIndex(0)
    dlg.write_back.setChecked(False)
    dlg.side_by_side.setChecked(False)
    return iface, mw, plugin, parcels, dlg


def bar_texts(iface):
    """(text, level) of every message the plugin pushed to the message bar."""
    out = []
    bar = iface.messageBar()
    for c in bar.pushMessage.call_args_list:
        out.append((c.args[0] + ": " + c.args[1], c.args[2]))
    for c in bar.pushItem.call_args_list:
        it = c.args[0]
        out.append((it.title() + ": " + it.text(), it.level()))
    return out


# ---------------------------------------------------------------------------
# 1. the dialog fits a 1366 x 768 screen (Render/Cancel visible)
# ---------------------------------------------------------------------------
def test_dialog_fits_1366x768_with_buttons_visible(qgis_app, sample):
    from qgis.PyQt.QtWidgets import QDialogButtonBox
    from terrascene_qgis.gui.dialog import TerrasceneDialog
    parcels = layer(str(sample / "parcels.gpkg"))
    QgsProject.instance().addMapLayers([parcels])
    try:
        dlg = TerrasceneDialog()
        dlg.prefill(parcels)
        # a 1366 x 768 screen less the panel and title bar: 700 px for the dialog
        dlg.resize(700, 700)
        dlg.show()
        for _ in range(10):
            QCoreApplication.processEvents()
        assert dlg.height() <= 700, "the dialog cannot shrink to %d px" % dlg.height()
        assert dlg.minimumSizeHint().height() <= 700
        for b in (QDialogButtonBox.Ok, QDialogButtonBox.Cancel):
            btn = dlg.buttons.button(b)
            assert btn.isVisible()
            r = btn.geometry().translated(btn.parentWidget().mapTo(dlg, btn.pos()) - btn.pos())
            assert 0 <= r.top() and r.bottom() <= dlg.height(), (r, dlg.height())
        dlg.close()
    finally:
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 11. validate before closing
# ---------------------------------------------------------------------------
def test_metres_per_repeat_only_enabled_for_metric_scale(qgis_app, sample):
    """Tried as a new user: "Texture scale: Fit each parcel [25.00 m]" looked
    as if the 25 m counted; it only does for "Metres per repeat"."""
    from qgis.core import QgsSettings
    for saved in ("fit", "metric"):
        QgsSettings().setValue("terrascene/scale", saved)
        _iface, _mw, plugin, _parcels, dlg = plugin_with_sample(sample)
        try:
            assert dlg.scale.currentData() == saved
            assert dlg.mpr.isEnabled() == (saved == "metric")
            dlg.scale.setCurrentIndex(dlg.scale.findData("metric"))
            assert dlg.mpr.isEnabled()
            dlg.scale.setCurrentIndex(dlg.scale.findData("fit"))
            assert not dlg.mpr.isEnabled()
        finally:
            plugin.unload()
            QgsProject.instance().removeAllMapLayers()


@pytest.mark.parametrize("problem", ["no_veg", "two_points", "empty_selection",
                                     "missing_images", "missing_type"])
def test_dialog_validates_before_closing(qgis_app, sample, tmp_path, problem):
    iface, _mw, plugin, parcels, dlg = plugin_with_sample(sample)
    try:
        want = None
        if problem == "no_veg":
            for i in range(dlg.veg.count()):
                dlg.veg.item(i).setCheckState(Qt.Unchecked)
            want = "no vegetation fields"
        elif problem == "two_points":
            pts = QgsVectorLayer("PointZ?crs=EPSG:32638", "two", "memory")
            from qgis.core import QgsFeature, QgsGeometry, QgsPoint
            feats = []
            for x, y, z in ((0, 0, 1), (5, 5, 2)):
                f = QgsFeature()
                f.setGeometry(QgsGeometry(QgsPoint(x, y, z)))
                feats.append(f)
            pts.dataProvider().addFeatures(feats)
            QgsProject.instance().addMapLayer(pts)
            dlg.elev.setLayer(pts)
            want = "2 points"
        elif problem in ("missing_images", "missing_type"):
            # seen as a new user: the dialog closed, then the task failed
            bad = tmp_path / "bad.csv"
            if problem == "missing_images":
                rows = ["%d,%s,nowhere/%s.png" % (k, v, v) for k, v in enumerate(VEG, 1)]
                want = "texture image not found: '%s'" % (tmp_path / "nowhere" / "barley.png")
            else:
                rows = ["1,corn,%s" % os.path.abspath(str(next((sample / "textures")
                                                               .glob("*.png"))))]
                want = "no texture row for vegetation types"
            bad.write_text("id,vegetation,path\n" + "\n".join(rows) + "\n")
            dlg.tex_csv.setFilePath(str(bad))
        else:
            dlg.selected_only.setChecked(True)
            parcels.removeSelection()
            want = "no feature is selected"
        dlg.show()
        dlg.buttons.button(dlg.buttons.Ok).click()
        QCoreApplication.processEvents()
        assert dlg.isVisible(), "the dialog closed on bad input"
        assert want in dlg.error.text() and dlg.error.isVisible()
        assert plugin.tasks == []
        # fixed input: the same click closes it and starts the task
        if problem == "no_veg":
            dlg.veg.item(0).setCheckState(Qt.Checked)
        elif problem == "two_points":
            dlg.elev.setLayer(QgsProject.instance().mapLayersByName("elevation")[0])
        elif problem in ("missing_images", "missing_type"):
            dlg.tex_csv.setFilePath(str(sample / "textures.csv"))
        else:
            parcels.selectByIds([next(parcels.getFeatures()).id()])
        dlg.buttons.button(dlg.buttons.Ok).click()
        QCoreApplication.processEvents()
        assert not dlg.isVisible() and len(plugin.tasks) == 1
        if problem == "empty_selection":
            assert len(plugin.tasks[0].inputs.parcels) == 1
        plugin.tasks[0].cancel()
        wait_idle()
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 14. fid is not a vegetation field; 15. selected-only is per layer
# ---------------------------------------------------------------------------
def test_fid_is_not_offered_as_vegetation_field(qgis_app, sample):
    from terrascene_qgis.core import adapters
    from terrascene_qgis.gui.dialog import TerrasceneDialog
    path = str(sample / "parcels.gpkg")
    ds = ogr.Open(path)
    fid_col = ds.GetLayer(0).GetFIDColumn()
    assert fid_col == "fid"
    parcels = layer(path)
    assert parcels.fields().indexOf(fid_col) >= 0   # QGIS shows it as a field
    QgsProject.instance().addMapLayers([parcels])
    try:
        dlg = TerrasceneDialog()
        dlg.prefill(parcels)
        offered = [dlg.veg.item(i).text() for i in range(dlg.veg.count())]
        assert fid_col not in offered and set(VEG) <= set(offered)
        assert fid_col not in adapters.guess_veg_fields(parcels)
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_selected_only_belongs_to_its_layer(qgis_app, sample):
    from terrascene_qgis.gui.dialog import TerrasceneDialog
    a = layer(str(sample / "parcels.gpkg"), "a")
    b = layer(str(sample / "parcels.gpkg"), "b")
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayers([a, b, elev])
    try:
        a.selectByIds([next(a.getFeatures()).id()])
        dlg = TerrasceneDialog()
        dlg.prefill(a)
        dlg.elev.setLayer(elev)
        dlg.tex_csv.setFilePath(str(sample / "textures.csv"))
        dlg.selected_only.setChecked(True)
        dlg.collect()                       # saves the settings
        dlg2 = TerrasceneDialog()           # a later dialog, another layer
        dlg2.prefill(b)
        assert not dlg2.selected_only.isChecked()
        dlg2.prefill(a)                     # the layer it was set for keeps it
        assert dlg2.selected_only.isChecked()
        a.setCustomProperty("terrascene/selected_only", False)
    finally:
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 2. the parcel layer removed during a run
# ---------------------------------------------------------------------------
@needs_render()
def test_layer_removed_during_run_says_so_without_traceback(qgis_app, sample):
    iface, _mw, plugin, parcels, dlg = plugin_with_sample(sample)
    log = LogCatcher()
    try:
        dlg.write_back.setChecked(True)
        dlg.buttons.button(dlg.buttons.Ok).click()
        assert len(plugin.tasks) == 1
        task = plugin.tasks[0]
        name = parcels.name()
        QgsProject.instance().removeMapLayer(parcels.id())   # deletes the layer
        wait_task(task)
        wait_idle()
        assert log.tracebacks() == []
        msgs = bar_texts(iface)
        hit = [m for m in msgs if "removed during the run" in m[0]]
        assert hit and hit[-1][1] == Qgis.Warning and "'%s'" % name in hit[-1][0]
        assert plugin.dock is None          # no half-updated dock
        assert plugin.tasks == []
    finally:
        log.close()
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 9. warnings in the message bar with details; 10. messages
# ---------------------------------------------------------------------------
def _half_elevation(sample):
    """The sample's elevation points west of their median x (memory layer)
    and the fids of the parcels wholly outside those points' hull (OGR)."""
    from qgis.core import QgsFeature
    src = layer(str(sample / "elevation.gpkg"), "elevation")
    xs = sorted(f.geometry().constGet().x() for f in src.getFeatures())
    mx = xs[len(xs) // 2]
    half = QgsVectorLayer("PointZ?crs=EPSG:32638", "west", "memory")
    feats = []
    hull = ogr.Geometry(ogr.wkbMultiPoint)
    for f in src.getFeatures():
        p = f.geometry().constGet()
        if p.x() < mx:
            g = QgsFeature()
            g.setGeometry(f.geometry())
            feats.append(g)
            pt = ogr.Geometry(ogr.wkbPoint)
            pt.AddPoint_2D(p.x(), p.y())
            hull.AddGeometry(pt)
    half.dataProvider().addFeatures(feats)
    hull = hull.ConvexHull()
    ds = ogr.Open(str(sample / "parcels.gpkg"))
    outside = [f.GetFID() for f in ds.GetLayer(0) if not f.GetGeometryRef().Intersects(hull)]
    return half, outside


@needs_render()
def test_warnings_reach_the_message_bar_with_details(qgis_app, sample):
    iface, _mw, plugin, parcels, dlg = plugin_with_sample(sample)
    try:
        half, outside = _half_elevation(sample)
        assert len(outside) >= 3
        QgsProject.instance().addMapLayer(half)
        dlg.elev.setLayer(half)
        dlg.buttons.button(dlg.buttons.Ok).click()
        wait_task(plugin.tasks[0])
        wait_idle()
        assert plugin.dock is not None and plugin.dock.view.image is not None
        items = [c.args[0] for c in iface.messageBar().pushItem.call_args_list]
        warn = [it for it in items if it.level() == Qgis.Warning
                and "outside the elevation" in it.text()]
        assert warn, [it.text() for it in items]
        it = warn[-1]
        assert "\n" not in it.text() and len(it.text()) < 200   # one readable line
        assert not it.text().lower().startswith("terrascene")
        # the details hold every warning in full: each parcel wholly outside is named
        for fid in outside[:5]:
            assert ("fid %d:" % fid) in it.details, fid
        from qgis.PyQt.QtWidgets import QPushButton
        btn = it.widget()
        assert isinstance(btn, QPushButton) and btn.objectName() == "terrasceneDetails"
        btn.click()
        box = plugin._details_box
        assert box.isVisible() and ("fid %d:" % outside[0]) in box.detailedText()
        box.close()
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


def test_messages_no_doubled_prefix_and_multi_line_kept(qgis_app):
    from terrascene_qgis import classFactory
    iface, _mw = make_iface()
    plugin = classFactory(iface)
    plugin.initGui()
    try:
        plugin._message("terrascene: parcel layer 'p': feature 7 has no geometry",
                        Qgis.Warning)
        title, text = iface.messageBar().pushMessage.call_args.args[:2]
        assert "%s: %s" % (title, text) == \
            "terrascene: parcel layer 'p': feature 7 has no geometry"
        long = "terrascene: cannot read 'a.tif'\nGDAL: not a TIFF file\nline three"
        item = plugin._message(long, Qgis.Critical)
        pushed = iface.messageBar().pushItem.call_args.args[0]
        assert pushed is item and item.text() == "cannot read 'a.tif'"
        assert item.details.endswith("GDAL: not a TIFF file\nline three")
    finally:
        plugin.unload()


def test_details_button_survives_in_a_real_message_bar(qgis_app):
    """Seen in the desktop: a multi-line error (a task's failure) showed its
    first line in the bar but no Details button: nothing kept the button
    alive once _message's caller dropped the item (the mocked bar's call
    records did, so the test above passed): the item's Python wrapper went
    with the bar's (made anew per messageBar() call), and with it the
    Python-owned button."""
    import gc
    from processing.gui.AlgorithmDialog import AlgorithmDialog
    from qgis.PyQt.QtWidgets import QPushButton
    from terrascene_qgis import classFactory
    iface, _mw = make_iface()
    # a bar created by C++ (as QGIS's own; here the one of Processing's
    # dialog base): its Python wrapper is made anew for each messageBar()
    # call and dies after it, as in the desktop
    mw = AlgorithmDialog(QgsApplication.processingRegistry().createAlgorithmById(
        "native:buffer"))
    iface.messageBar.side_effect = lambda: mw.messageBar()
    mw.resize(1060, 300)
    mw.show()
    plugin = classFactory(iface)
    plugin.initGui()
    try:
        def report():            # like _task_done: the returned item is dropped
            plugin._message("terrascene: no texture row for vegetation types 'barley'; also "
                            "1 texture image cannot be read:\n  row 1 (corn): cannot read "
                            "image 'nowhere/corn.png'", Qgis.Critical, 0)
        report()
        gc.collect()
        for _ in range(10):
            QCoreApplication.processEvents()
        item = mw.messageBar().currentItem()
        assert item is not None and item.text().startswith("no texture row")
        btn = item.findChild(QPushButton, "terrasceneDetails")
        assert btn is not None and btn.isVisible()
        assert btn.mapTo(mw, btn.rect().topRight()).x() <= mw.width()
        btn.click()
        box = plugin._details_box
        assert "row 1 (corn): cannot read image" in box.detailedText()
        box.close()
    finally:
        plugin.unload()
        mw.close()


@needs_render()
def test_user_cancel_is_not_a_failure(qgis_app, sample):
    iface, _mw, plugin, parcels, dlg = plugin_with_sample(sample)
    try:
        dlg.width_.setValue(640)
        dlg.height_.setValue(400)
        dlg.spp.setCurrentIndex(3)
        dlg.buttons.button(dlg.buttons.Ok).click()
        task = plugin.tasks[0]
        ends = []
        task.taskCompleted.connect(lambda: ends.append("complete"))
        task.taskTerminated.connect(lambda: ends.append("terminated"))
        t0 = time.time()
        while task.progress() <= 0 and time.time() - t0 < 30:
            QCoreApplication.processEvents()
            time.sleep(0.005)
        task.cancel()
        wait_idle()
        assert ends == ["complete"]       # "terminated" is QGIS's "Task failed"
        msgs = bar_texts(iface)
        assert msgs[-1][1] == Qgis.Info and "cancelled" in msgs[-1][0]
        assert not any(m[1] == Qgis.Critical for m in msgs)
        assert plugin.dock is None
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 7. superseded renders cancelled; 16. the view's own size and quality
# ---------------------------------------------------------------------------
def _dock_with_sample(sample, width=4000, height=2500, spp=16):
    """A shown dock holding the sample scene, as after a big export render
    (the export's params: width x height, spp)."""
    from terrascene_qgis.core import adapters, pipeline
    from terrascene_qgis.gui.dock import ResultDock
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayer(parcels)
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, VEG),
                                  [adapters.points_from_layer(elev)],
                                  adapters.textures_from_file(str(sample / "textures.csv")))
    params = pipeline.RenderParams(width=width, height=height, spp=spp)
    small = params.copy(width=160, height=100, spp=1)
    scene = pipeline.build_scene(inputs, ["flatten"], small)
    res = pipeline.render(scene, small)
    dock = ResultDock()
    dock.resize(520, 460)
    dock.show()
    for _ in range(5):
        QCoreApplication.processEvents()
    dock.set_result(scene, {"flatten": res}, params, parcels)
    return dock, parcels


@needs_render()
def test_dock_renders_at_its_own_size_not_the_export_size(qgis_app, sample):
    dock, _parcels = _dock_with_sample(sample)
    try:
        task = dock.render_full()
        assert (task.params.width, task.params.height) != (4000, 2500)
        assert task.params.width <= dock.view.width() and \
            task.params.height <= dock.view.height()
        assert task.params.spp == dock.quality <= 4
        wait_idle()
        r = dock.results["flatten"]
        assert r.rgba.shape[:2] == (task.params.height, task.params.width)
        # the shown image fills the view's width or height (own aspect)
        tr_ = dock.view.target_rect()
        assert tr_.width() >= dock.view.width() - 2 or tr_.height() >= dock.view.height() - 2
        # the dock's params still hold the export settings (for Save / export)
        assert (dock.params.width, dock.params.height, dock.params.spp) == (4000, 2500, 16)
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_superseded_dock_renders_are_cancelled_latest_wins(qgis_app, sample):
    from terrascene_qgis.core import pipeline
    dock, _parcels = _dock_with_sample(sample)
    try:
        dock.quality = 16               # slow enough that each one is still running
        tasks = []
        for k in range(5):              # five wheel notches in a row
            dock._wheel(1.0)
            tasks.append(dock._task)
        gens = list(range(dock._generation - 4, dock._generation + 1))
        last_params, last_cam = tasks[-1].params, tasks[-1].camera
        wait_idle()
        done = dict(dock.finished_renders[-5:])
        assert set(done) == set(gens)
        assert done[gens[-1]] is True                     # the latest is shown
        assert [done[g] for g in gens[:-1]] == [False] * 4, done   # the others cancelled
        # what is shown is the last request's view: a direct render of its camera
        assert np.allclose(last_cam.pos, dock.camera().pos)   # the last request's camera
        want = pipeline.render(dock.scene, last_params, camera=last_cam)
        assert np.array_equal(dock.results["flatten"].rgba, want.rgba)
        assert dock._tasks == []
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# feature 1, smooth orbit: drag frames over the budget get smaller, the still
# after the release is full size and quality; a drag stops the full renders
# ---------------------------------------------------------------------------
def _mouse_drag(dock, steps, release=True, dx=6):
    from qgis.PyQt.QtCore import QEvent, QPoint, QPointF
    from qgis.PyQt.QtGui import QMouseEvent
    v = dock.view
    c = v.rect().center() - QPoint(60, 0)
    shapes = []
    QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseButtonPress, QPointF(c),
                                              Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
    for k in range(1, steps + 1):
        QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseMove, QPointF(c + QPoint(dx * k, 0)),
                                                  Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
        shapes.append(dock.results["flatten"].rgba.shape[:2])   # dx is over the slop
    if release:
        QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseButtonRelease,
                                                  QPointF(c + QPoint(dx * steps, 0)),
                                                  Qt.LeftButton, Qt.NoButton, Qt.NoModifier))
    return shapes


@needs_render()
def test_drag_frames_over_budget_get_smaller_still_is_full(qgis_app, sample):
    from terrascene_qgis.core import pipeline
    from terrascene_qgis.gui.dock import DRAG_MAX_DIV
    dock, _parcels = _dock_with_sample(sample)
    try:
        vw, vh = dock.view_size()
        dock.drag_budget_ms = 0.0          # every frame is over it
        shapes = _mouse_drag(dock, DRAG_MAX_DIV + 3)
        # each frame one step smaller, down to a quarter of the view's size
        want = [(vh // d, vw // d) for d in range(1, DRAG_MAX_DIV + 1)]
        want += [want[-1]] * (len(shapes) - len(want))
        assert shapes == want
        assert dock.results["flatten"].options.preview == 1
        # the small preview is scaled up to fill the view (not a small stamp)
        tr_ = dock.view.target_rect()
        assert tr_.width() >= dock.view.width() - 8 or tr_.height() >= dock.view.height() - 8
        # the still after the release: the view's own size and quality, the
        # image of a direct render of the request (not the upscaled preview)
        wait_idle()
        r = dock.results["flatten"]
        assert r.rgba.shape[:2] == (vh, vw)
        assert r.options.preview == 0 and r.options.spp == dock.quality
        want = pipeline.render(dock.scene, dock.view_params(), camera=dock.camera())
        assert np.array_equal(r.rgba, want.rgba)
        # frames well under the budget let the size grow back, one step
        # after DRAG_GROW_AFTER such frames in a row (no flicker)
        from terrascene_qgis.gui.dock import DRAG_GROW_AFTER
        dock.drag_budget_ms = 1e12
        shapes = _mouse_drag(dock, 2 + DRAG_GROW_AFTER * DRAG_MAX_DIV)
        sizes = [(vh // d, vw // d) for d in range(DRAG_MAX_DIV, 0, -1)]
        want = [s for s in sizes[:-1] for _ in range(DRAG_GROW_AFTER)]
        assert shapes[:len(want)] == want
        assert shapes[-1] == (vh, vw) and dock.drag_div == 1
        wait_idle()
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_drag_cancels_the_running_full_render(qgis_app, sample):
    """A release's full-quality render still running when the next drag
    starts: it is cancelled (it took the cores from the preview frames) and
    its image, of the older camera, never replaces the drag preview."""
    dock, _parcels = _dock_with_sample(sample)
    try:
        dock.quality = 16                 # slow: still running at the drag
        task = dock.render_full()
        gen = dock._generation
        _mouse_drag(dock, 4, release=False)
        assert task.isCanceled()
        wait_idle()
        assert dict(dock.finished_renders).get(gen) is False
        r = dock.results["flatten"]
        assert r.options.preview == 1     # the drag's frame is what is shown
        assert np.allclose(r.camera.pos, dock.camera(dock.preview_size()).pos)
        assert dock._tasks == []
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_dock_controls_all_visible_at_the_1366x768_dock_width(qgis_app, sample):
    """Tried as a new user on a 1366 x 768 screen: QGIS gave the dock 606 px
    and its one row of controls hid Outlines, quality, Add view to layout and
    the animation behind the toolbar's ">>".  Every control and action is on
    screen at that width now."""
    from qgis.PyQt.QtWidgets import QToolBar
    dock, _parcels = _dock_with_sample(sample, width=320, height=200, spp=1)
    try:
        dock.resize(606, 598)
        for _ in range(20):
            QCoreApplication.processEvents()
        bars = [b for b in dock.findChildren(QToolBar)
                if b.objectName().startswith("TerrasceneDock")]
        assert len(bars) >= 2
        hidden, seen = [], set()
        for b in bars:
            for a in b.actions():
                if a.isSeparator():
                    continue
                w = b.widgetForAction(a)
                name = w.objectName() or a.objectName() or a.text()
                seen.add(name)
                if w is None or not w.isVisible() or \
                        w.mapTo(dock, w.rect().topRight()).x() > dock.width():
                    hidden.append(name)
        assert not hidden, hidden
        for want in ("dockOutlines", "dockQuality", "dockShadows", "dockSunAltitude"):
            assert want in seen, want
        for act in (dock.act_layout, dock.act_anim, dock.act_key, dock.act_path, dock.act_save,
                    dock.act_export, dock.act_side, dock.act_reset):
            reach = [b for b in bars if act in b.actions()]
            if not reach:       # in a menu of a visible button
                btn = dock.path_button
                assert act in btn.menu().actions() and btn.isVisible(), act.objectName()
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_add_to_layout_opens_the_designer_and_path_message(qgis_app, sample):
    """Tried as a new user: "Add view to layout" said "added the view to the
    print layout 'terrascene'" and nothing else opened (the layout is under
    Project > Layouts); it opens that layout's designer now.  And "camera
    path: 1 views"."""
    iface, _mw, plugin, _parcels, dlg = plugin_with_sample(sample)
    try:
        dlg.buttons.button(dlg.buttons.Ok).click()
        wait_idle()
        dock = plugin.dock
        assert dock is not None
        dock.act_layout.trigger()
        layout = QgsProject.instance().layoutManager().layoutByName(dock.LAYOUT_NAME)
        assert layout is not None
        iface.openLayoutDesigner.assert_called_once()
        assert iface.openLayoutDesigner.call_args.args[0].name() == layout.name()
        assert bar_texts(iface)[-1][1] == Qgis.Success
        dock.act_key.trigger()
        text = bar_texts(iface)[-1][0]
        assert "1 view" in text and "1 views" not in text
        dock.act_key.trigger()
        assert "2 views" in bar_texts(iface)[-1][0]
    finally:
        plugin.unload()
        QgsProject.instance().layoutManager().clear()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_resized_view_is_rendered_at_its_new_size(qgis_app, sample):
    """Tried as a new user: after the dock's size changed (a resize, the
    controls wrapping) the view kept the old image, letterboxed between grey
    bars, until the next orbit; it is rendered again at its new size."""
    from terrascene_qgis.core import pipeline
    from terrascene_qgis.gui import dock as dock_mod
    RESIZE_RENDER_MS = getattr(dock_mod, "RESIZE_RENDER_MS", 300)
    dock, _parcels = _dock_with_sample(sample, width=320, height=200, spp=1)
    try:
        dock.render_full()
        wait_idle()
        w0, h0 = dock.view_size()
        assert dock.results["flatten"].rgba.shape[:2] == (h0, w0)
        dock.resize(dock.width() + 120, dock.height() - 90)
        t0 = time.time()
        while time.time() - t0 < 3 * RESIZE_RENDER_MS / 1000.0:
            QCoreApplication.processEvents()
            time.sleep(0.01)
        wait_idle()
        w1, h1 = dock.view_size()
        assert (w1, h1) != (w0, h0)
        r = dock.results["flatten"]
        assert r.rgba.shape[:2] == (h1, w1) and r.options.preview == 0
        want = pipeline.render(dock.scene, dock.view_params(), camera=dock.camera())
        assert np.array_equal(r.rgba, want.rgba)
        # the shown image fills the view's width or height again
        tr_ = dock.view.target_rect()
        assert tr_.width() >= dock.view.width() - 2 and tr_.height() >= dock.view.height() - 2
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_new_project_closes_the_old_view(qgis_app, sample, tmp_path):
    """Tried as a new user: after File > New (or opening another project)
    the dock still showed the old farm, a click named a layer no longer
    loaded, and saving the new project wrote the old camera into it."""
    iface, _mw, plugin, _parcels, dlg = plugin_with_sample(sample)
    try:
        dlg.buttons.button(dlg.buttons.Ok).click()
        wait_idle()
        dock = plugin.dock
        assert dock is not None and dock.scene is not None
        assert "camera" in plugin.project_state()
        dock.show()
        QgsProject.instance().clear()
        wait_idle()
        assert dock.scene is None and dock.view.image is None and dock.isHidden()
        assert dock.results == {} and dock.camera_path == []
        st = plugin.project_state()
        assert "camera" not in st and "view" not in st
        # the dock's controls and keys do nothing (no traceback) without a scene
        said = []
        dock.notify = lambda text, level: said.append((text, level))
        dock.c_exag.setValue(3.0)
        dock._key(Qt.Key_Left, 0)
        dock._drag(10, 0)
        assert dock.scene is None and not [t for t, lv in said if "Traceback" in t]
        # and a new render shows the new view again
        parcels = layer(str(sample / "parcels.gpkg"))
        elev = layer(str(sample / "elevation.gpkg"), "elevation")
        QgsProject.instance().addMapLayers([elev, parcels])
        dlg = plugin.open_dialog(parcels)
        dlg.elev.setLayer(elev)
        dlg.tex_csv.setFilePath(str(sample / "textures.csv"))
        dlg.width_.setValue(160)
        dlg.height_.setValue(100)
        dlg.buttons.button(dlg.buttons.Ok).click()
        wait_idle()
        assert plugin.dock is dock and dock.scene is not None and dock.view.image is not None
        assert not dock.isHidden()
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_animation_says_it_started(qgis_app, sample, tmp_path):
    """Tried as a new user: after Animate orbit... and the file dialog nothing
    said that the animation was on its way (only the status bar's small
    progress bar); the message bar says it, then the result."""
    dock, _parcels = _dock_with_sample(sample, width=320, height=200, spp=1)
    said = []
    dock.notify = lambda text, level: said.append((text, level))
    try:
        dock.quality = 1
        gif = str(tmp_path / "orbit.gif")
        dock.animate(gif, frames=3)
        assert said and said[0][1] == Qgis.Info
        assert "in the background" in said[0][0] and "3 frames" in said[0][0] and gif in said[0][0]
        wait_idle()
        assert said[-1][1] == Qgis.Success and os.path.exists(gif)
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 12. save image: suffix, folder, feedback in the message bar
# ---------------------------------------------------------------------------
@needs_render()
def test_save_image_suffix_folder_and_feedback(qgis_app, sample, tmp_path, monkeypatch):
    from qgis.PyQt.QtGui import QImage
    from terrascene_qgis.gui import dock as dock_mod
    dock, _parcels = _dock_with_sample(sample, width=320, height=200, spp=1)
    said = []
    dock.notify = lambda text, level: said.append((text, level))
    try:
        proj = tmp_path / "project"
        proj.mkdir()
        QgsProject.instance().setFileName(str(proj / "farm.qgz"))
        dock.save_folder = None
        from qgis.core import QgsSettings
        QgsSettings().remove("terrascene/save_folder")
        start = dock.save_start_path()
        assert os.path.dirname(start) == str(proj)          # not the process's cwd
        asked = []

        def fake_dialog(parent, title, start_path, filters):
            asked.append(start_path)
            return str(tmp_path / "out" / "myview"), ""
        (tmp_path / "out").mkdir()
        monkeypatch.setattr(dock_mod.QFileDialog, "getSaveFileName", fake_dialog)
        dock.params = dock.params.copy(width=320, height=200, spp=1)   # the export settings
        task = dock.save_dialog()
        p, cam = task.params, task.camera
        wait_idle()
        out = str(tmp_path / "out" / "myview.png")
        assert dock.last_saved == out
        q = QImage(out)
        # the export size, not the view's: the camera rendered at 320 x 200
        assert (q.width(), q.height()) == (320, 200) and (p.width, p.height) == (320, 200)
        from terrascene_qgis.core import pipeline
        want = pipeline.render(dock.scene, p, camera=cam).rgba[..., :3]
        got = _read_rgb(out)
        assert np.abs(got.astype(int) - want.astype(int)).max() <= 1
        assert said[-1][1] == Qgis.Success and out in said[-1][0]
        # the next dialog opens where the last image went
        dock.save_dialog()
        wait_idle()
        assert os.path.dirname(asked[-1]) == str(tmp_path / "out")
        # an error goes to the message bar too, the status line keeps its hint
        hint = dock.status.text()
        monkeypatch.setattr(dock_mod.QFileDialog, "getSaveFileName",
                            lambda *a: (str(tmp_path / "missing" / "v.png"), ""))
        assert dock.save_dialog() is None
        assert said[-1][1] == Qgis.Critical and "does not exist" in said[-1][0]
        assert dock.status.text() == hint
    finally:
        QgsProject.instance().setFileName("")
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# 6. enum parameters by number, as QGIS's help says
# ---------------------------------------------------------------------------
def _read_rgb(path):
    from osgeo import gdal
    ds = gdal.Open(path)
    return np.dstack([ds.GetRasterBand(i + 1).ReadAsArray() for i in range(3)])


@needs_render()
def test_processing_method_by_number(provider, sample, tmp_path):
    import processing
    from qgis.core import QgsProcessingException
    base = {"PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv"), "WIDTH": 96, "HEIGHT": 60, "SPP": 1}
    imgs = {}
    for key, m in (("name", "projection"), ("int", 1), ("str", "1"), ("flat", 0)):
        out = str(tmp_path / ("%s.png" % key))
        processing.run("terrascene:render", dict(base, METHOD=m, OUTPUT=out))
        imgs[key] = _read_rgb(out)
    assert np.array_equal(imgs["int"], imgs["name"]) and np.array_equal(imgs["str"], imgs["name"])
    assert not np.array_equal(imgs["flat"], imgs["name"])
    help_ = QgsApplication.processingRegistry().algorithmById("terrascene:render")
    assert help_ is not None
    with pytest.raises(QgsProcessingException):
        processing.run("terrascene:render", dict(base, METHOD=2, OUTPUT=str(tmp_path / "x.png")))


# ---------------------------------------------------------------------------
# 13. the ortho GeoTIFF: no GDAL warning when written nor when QGIS opens it
# ---------------------------------------------------------------------------
@needs_render()
def test_ortho_geotiff_without_gdal_warnings(provider, sample, tmp_path):
    import processing
    from osgeo import gdal
    from qgis.core import QgsRasterLayer
    seen = []

    def handler(cls, num, msg):
        if cls in (gdal.CE_Warning, gdal.CE_Failure):
            seen.append((cls, num, msg))
    ortho = str(tmp_path / "ortho.tif")
    log = LogCatcher()          # QGIS's GDAL provider logs GDAL's messages there
    gdal.PushErrorHandler(handler)
    try:
        processing.run("terrascene:render", {
            "PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv"), "WIDTH": 96, "HEIGHT": 60, "SPP": 1,
            "OUTPUT": str(tmp_path / "v.png"), "ORTHO_OUTPUT": ortho})
        rl = QgsRasterLayer(ortho, "ortho")
        assert rl.isValid() and rl.bandCount() == 4
        blk = rl.dataProvider().block(4, rl.extent(), 32, 32)     # read it, as drawing does
        assert blk.isValid()
        QgsProject.instance().addMapLayer(rl)                      # as Processing loads it
        QCoreApplication.processEvents()
        ds = gdal.Open(ortho)
        assert ds.GetRasterBand(4).GetColorInterpretation() == gdal.GCI_AlphaBand
        ds = None
    finally:
        gdal.PopErrorHandler()
        log.close()
        QgsProject.instance().removeAllMapLayers()
    assert seen == []
    gdal_msgs = [r for r in log.rows if r[1] == "GDAL" or "warning" in r[0].lower()]
    assert gdal_msgs == [], gdal_msgs


# ---------------------------------------------------------------------------
# 5. the Processing dialog does not pre-fill TEXTURES with the parcel layer
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("alg_id", ["terrascene:render", "terrascene:selecttextures"])
def test_processing_dialog_leaves_textures_empty(provider, sample, tmp_path, alg_id):
    import processing
    from qgis.core import QgsProcessingContext, QgsProcessingException
    from qgis.gui import QgsGui, QgsProcessingGui, QgsProcessingParameterWidgetContext
    parcels = layer(str(sample / "parcels.gpkg"))
    QgsProject.instance().addMapLayer(parcels)
    try:
        alg = QgsApplication.processingRegistry().createAlgorithmById(alg_id)
        par = alg.parameterDefinition("TEXTURES")
        w = QgsGui.processingGuiRegistry().createParameterWidgetWrapper(
            par, QgsProcessingGui.Standard)
        ctx = QgsProcessingContext()
        ctx.setProject(QgsProject.instance())
        wc = QgsProcessingParameterWidgetContext()
        wc.setProject(QgsProject.instance())
        w.setWidgetContext(wc)
        w.createWrappedWidget(ctx)
        w.setParameterValue(par.defaultValue(), ctx)
        assert w.parameterValue() in (None, "")       # it was the parcel layer
        # still required: a clear message without it, and for a missing file
        for tex, want in ((None, "no texture table given"),
                          (str(tmp_path / "nope.csv"), "does not exist")):
            ok, msg = alg.checkParameterValues(
                {"PARCELS": parcels.id(), "TEXTURES": tex,
                 "OUTPUT": str(tmp_path / "o.png")}, ctx)
            assert not ok and want in msg and msg.startswith("TEXTURES")
        with pytest.raises(QgsProcessingException):
            processing.run(alg_id, {"PARCELS": parcels.id(),
                                    "ELEVATION": str(sample / "elevation.gpkg"),
                                    "OUTPUT": str(tmp_path / "o.png")})
    finally:
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# feature 3: saved with the project, the same view after reopening
# ---------------------------------------------------------------------------
@needs_render()
def test_project_saves_inputs_settings_and_camera(qgis_app, sample, tmp_path):
    from terrascene_qgis import classFactory
    iface, _mw, plugin, parcels, dlg = plugin_with_sample(sample)
    qgz = str(tmp_path / "farm.qgz")
    try:
        dlg.sun_az.setValue(123.0)
        dlg.exag.setValue(2.5)
        dlg.method.setCurrentIndex(1)              # projection
        dlg.buttons.button(dlg.buttons.Ok).click()
        wait_task(plugin.tasks[0])
        wait_idle()
        dock = plugin.dock
        dock.orbit.update({"azimuth": 77.123456789, "tilt": 41.5, "zoom": 0.8})
        dock.apply_settings(quality=1, distortion=True)
        wait_idle()
        dock.add_keyframe()
        keys = [dict(k) for k in dock.camera_path]
        cam = dock.camera()
        saved = (tuple(cam.pos), tuple(cam.look), cam.vfov)
        assert QgsProject.instance().write(qgz)
    finally:
        plugin.unload()
        QgsProject.instance().clear()
    # reopen in a fresh plugin, press the button, Render
    from qgis.core import QgsSettings
    QgsSettings().remove("terrascene")                 # nothing from the settings
    iface2, _mw2 = make_iface()
    plugin2 = classFactory(iface2)
    plugin2.initGui()
    try:
        assert QgsProject.instance().read(qgz)
        lyr = [l for l in QgsProject.instance().mapLayers().values() if l.name() == "parcels"][0]
        iface2.activeLayer.return_value = lyr
        plugin2._open_from_toolbar()
        d2 = plugin2.dialog
        assert d2.parcels.currentLayer().id() == lyr.id()
        assert d2.sun_az.value() == 123.0 and d2.exag.value() == 2.5
        assert d2.method.currentData() == "projection"
        assert d2.elev.currentLayer() is not None and d2.elev.currentLayer().name() == "elevation"
        assert d2.veg_fields() == VEG
        d2.buttons.button(d2.buttons.Ok).click()
        assert plugin2.tasks, d2.error.text()
        wait_task(plugin2.tasks[0])
        wait_idle()
        dock2 = plugin2.dock
        c2 = dock2.camera()
        for a, b in zip(saved[0] + saved[1], tuple(c2.pos) + tuple(c2.look)):
            assert abs(a - b) <= 1e-6, (saved, c2)
        assert abs(saved[2] - c2.vfov) <= 1e-6
        assert dock2.quality == 1 and dock2.distortion
        assert len(dock2.camera_path) == 1
        assert dock2.camera_path[0]["azimuth"] == pytest.approx(keys[0]["azimuth"], abs=1e-9)
        assert np.allclose(dock2.camera_path[0]["target"], keys[0]["target"], atol=1e-6)
        assert dock2.params.method == "projection" and dock2.params.exaggeration == 2.5
    finally:
        plugin2.unload()
        QgsProject.instance().clear()


# ---------------------------------------------------------------------------
# 10. a Processing error is reported once by the algorithm (QGIS adds its log
#     copy); a write-back that cannot happen fails the run, before the work
# ---------------------------------------------------------------------------
CHILD_WRITE_BACK = r"""
import json, os, sys
sys.path[:0] = sys.argv[3].split(os.pathsep)
from qgis.testing import start_app
app = start_app()
from processing.core.Processing import Processing
Processing.initialize()
from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingFeedback,
                       QgsVectorLayer)
from terrascene_qgis.processing.provider import TerrasceneProvider
prov = TerrasceneProvider()
QgsApplication.processingRegistry().addProvider(prov)
sample, out = sys.argv[1], sys.argv[2]
lyr = QgsVectorLayer(os.path.join(sample, "parcels.gpkg"), "parcels", "ogr")
lyr.setReadOnly(True)
seen = []


class FB(QgsProcessingFeedback):
    def reportError(self, error, fatalError=False):
        seen.append(error)
        super().reportError(error, fatalError)


alg = QgsApplication.processingRegistry().createAlgorithmById("terrascene:render")
_res, ok = alg.run({
    "PARCELS": lyr, "ELEVATION": os.path.join(sample, "elevation.gpkg"),
    "TEXTURES": os.path.join(sample, "textures.csv"), "WIDTH": 48, "HEIGHT": 30, "SPP": 1,
    "WRITE_TEXTURE_FIELD": True, "OUTPUT": out}, QgsProcessingContext(), FB())
print("RESULT " + json.dumps({"ok": ok, "seen": seen}))
sys.stdout.flush()
os._exit(0)
"""


@needs_render()
def test_processing_write_back_error_reported_once(qgis_app, sample, tmp_path):
    """Run in a child process: this in-process run made the test process crash
    at its exit (SIGSEGV after every test passed; QGIS 3.22, cause not found)."""
    import json
    import subprocess
    import sys
    from conftest import PLUGIN_DIR, ROOT
    out = tmp_path / "v.png"
    paths = os.pathsep.join([PLUGIN_DIR, os.path.join(ROOT, "bindings", "python"),
                             "/usr/share/qgis/python/plugins"])
    r = subprocess.run([sys.executable, "-c", CHILD_WRITE_BACK, str(sample), str(out), paths],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ))
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(line[-1][len("RESULT "):])
    # the run fails (QGIS 3.22 let a failed write in postProcessAlgorithm pass
    # as a success) before any rendering, with the reason reported once
    assert res["ok"] is False
    hits = [e for e in res["seen"] if "read-only" in e]
    assert len(hits) == 1 and hits[0].startswith("WRITE_TEXTURE_FIELD"), res["seen"]
    assert not out.exists()


@needs_render()
def test_processing_render_stretch_shade(provider, sample, tmp_path):
    """SHADE=stretch (or 1): the heat map of the mapping's stretch, the image a
    direct render with the library's STRETCH shading gives."""
    import processing
    from terrascene_qgis.core import adapters, pipeline
    base = {"PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv"), "WIDTH": 96, "HEIGHT": 60, "SPP": 1}
    imgs = {}
    for key, v in (("tex", "texture"), ("heat", "stretch"), ("num", 1)):
        out = str(tmp_path / ("%s.png" % key))
        processing.run("terrascene:render", dict(base, SHADE=v, OUTPUT=out))
        imgs[key] = _read_rgb(out)
    assert np.array_equal(imgs["heat"], imgs["num"])
    assert not np.array_equal(imgs["heat"], imgs["tex"])
    pl = layer(str(sample / "parcels.gpkg"))
    el = layer(str(sample / "elevation.gpkg"), "e")
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(pl, VEG),
                                  [adapters.points_from_layer(el)],
                                  adapters.textures_from_file(str(sample / "textures.csv")))
    params = pipeline.RenderParams(width=96, height=60, spp=1, shade="stretch")
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    try:
        want = pipeline.render(scene, params).rgba[..., :3]
    finally:
        scene.close()
    assert np.abs(imgs["heat"].astype(int) - want.astype(int)).max() <= 1
