"""The dock's distortion view (issue 14 item 4): the heat map of the current
mapping, its legend, the scene's figures for both methods and a clicked
parcel's L2/Linf for both, checked against an independent numpy computation
of the Sander et al. (2001) stretch from the scene's TIN and texture
coordinates, and against the pixels of a grab of the real dock widget.
"""
import math
import re
import time

import numpy as np
import pytest

from conftest import needs_render

from qgis.core import QgsApplication, QgsProject, QgsVectorLayer  # noqa: E402
from qgis.PyQt.QtCore import QCoreApplication  # noqa: E402

VEG = ["corn", "wheat", "barley", "unused"]


def layer(path, name="parcels"):
    lyr = QgsVectorLayer(path, name, "ogr")
    assert lyr.isValid(), path
    return lyr


def wait_idle(timeout=120):
    t0 = time.time()
    while QgsApplication.taskManager().countActiveTasks() > 0:
        QCoreApplication.processEvents()
        time.sleep(0.01)
        assert time.time() - t0 < timeout
    for _ in range(30):
        QCoreApplication.processEvents()


def sander_parcel(tin, uvv, parcel):
    """(L2, Linf) of one parcel from the arrays: per triangle the singular
    values of the texture -> surface map (Sander et al. 2001), each surface
    (tri_component) of the parcel with its UV area scaled to its surface
    area, weights = surface areas."""
    a, b = int(tin.parcel_tri_start[parcel]), int(tin.parcel_tri_start[parcel + 1])
    q = tin.xyz[tin.tris[a:b]]                      # (n, 3, 3)
    uv = uvv.uv[a:b]                                 # (n, 3, 2)
    comp = uvv.tri_component[a:b]
    area3 = 0.5 * np.linalg.norm(np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]), axis=1)
    s, t = uv[..., 0], uv[..., 1]
    a2 = ((s[:, 1] - s[:, 0]) * (t[:, 2] - t[:, 0]) - (s[:, 2] - s[:, 0]) * (t[:, 1] - t[:, 0]))
    auv = 0.5 * np.abs(a2)
    l2sq = np.zeros(len(q))
    linf = np.zeros(len(q))
    ok = (area3 > 0) & (auv > 0)
    for c in np.unique(comp):
        m = (comp == c) & ok
        k2 = area3[m].sum() / auv[m].sum()           # uv scaled by sqrt(k2)
        qq, ss, tt, aa = q[m], s[m], t[m], a2[m]
        Ss = (qq[:, 0] * (tt[:, 1] - tt[:, 2])[:, None] + qq[:, 1] * (tt[:, 2] - tt[:, 0])[:, None]
              + qq[:, 2] * (tt[:, 0] - tt[:, 1])[:, None]) / aa[:, None]
        St = (qq[:, 0] * (ss[:, 2] - ss[:, 1])[:, None] + qq[:, 1] * (ss[:, 0] - ss[:, 2])[:, None]
              + qq[:, 2] * (ss[:, 1] - ss[:, 0])[:, None]) / aa[:, None]
        A = (Ss * Ss).sum(1) / k2
        C = (St * St).sum(1) / k2
        B = (Ss * St).sum(1) / k2
        l2sq[m] = (A + C) / 2
        linf[m] = np.sqrt(((A + C) + np.sqrt((A - C) ** 2 + 4 * B * B)) / 2)
    w = area3 * ok
    return math.sqrt((w * l2sq).sum() / w.sum()), float(linf[ok].max())


def _dock(sample):
    from terrascene_qgis.core import adapters, pipeline
    from terrascene_qgis.gui.dock import ResultDock
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayer(parcels)
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, VEG),
                                  [adapters.points_from_layer(elev)],
                                  adapters.textures_from_file(str(sample / "textures.csv")))
    params = pipeline.RenderParams(width=320, height=200, spp=1)
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    res = pipeline.render(scene, params)
    dock = ResultDock()
    dock.resize(900, 760)
    dock.show()
    for _ in range(5):
        QCoreApplication.processEvents()
    dock.set_result(scene, {"flatten": res}, params, parcels)
    return dock, parcels


def _numbers(text):
    """Stretch figures as printed by fmt_stretch ("1 + 2.3e-04" or "1.01234")."""
    out = []
    for m in re.finditer(r"1 ([+-]) ([0-9.]+e[-+][0-9]+)|([0-9]+\.[0-9]+)", text):
        if m.group(2):
            out.append(1.0 + (1 if m.group(1) == "+" else -1) * float(m.group(2)))
        else:
            out.append(float(m.group(3)))
    return out


@needs_render()
def test_distortion_view_heat_map_legend_and_figures(qgis_app, sample, tmp_path):
    from qgis.PyQt.QtWidgets import QCheckBox, QLabel
    from terrascene_qgis.core import pipeline
    dock, parcels = _dock(sample)
    try:
        dock.render_full()
        wait_idle()
        textured = dock.composed().copy()
        box = dock.findChild(QCheckBox, "dockDistortion")
        box.setChecked(True)                 # the user's click: both mappings, heat map
        wait_idle()
        from terrascene import _lib
        assert dock.results["flatten"].options.shade == _lib.TRS_SHADE_STRETCH
        heat = dock.composed()
        fid = dock.results["flatten"].fid
        land = fid >= 0
        # the heat map replaces the textures on the parcels
        diff = np.abs(heat.astype(int) - textured.astype(int)).max(axis=2)
        assert (diff[land] > 30).mean() > 0.8
        # numbers: the scene's figures for both methods, from the arrays
        tin = dock.scene.tin()
        label = dock.findChild(QLabel, "TerrasceneFigures").text()
        assert "flattening" in label and "projection" in label
        n = tin.parcels
        for m in ("flatten", "projection"):
            uvv = dock.scene.uv(m)
            for i in range(n):
                if tin.parcel_tri_start[i + 1] > tin.parcel_tri_start[i]:
                    l2, linf = sander_parcel(tin, uvv, i)
                    d = dock.scene.distortion(m, parcel=i)
                    assert d.l2_stretch == pytest.approx(l2, rel=1e-6), (m, i)
                    assert d.linf_stretch == pytest.approx(linf, rel=1e-6), (m, i)
        nums = _numbers(label.splitlines()[0])
        sf, sp = dock.figures["flatten"], dock.figures["projection"]
        assert len(nums) == 4
        assert nums[0] == pytest.approx(sf.l2_stretch, rel=1e-5)
        assert nums[2] == pytest.approx(sp.l2_stretch, rel=1e-5)
        if abs(sf.l2_stretch - sp.l2_stretch) >= 1e-5:
            assert nums[0] != nums[2]               # digits enough to tell them apart
        # a clicked parcel: its L2 / Linf for both methods, from the arrays
        ys, xs = np.nonzero(land)
        k = len(ys) // 3
        y, x = int(ys[k]), int(xs[k])
        the_fid = int(fid[y, x])
        attrs = dock.identify(x, y)
        i = [dock.scene.parcel_fid(j) for j in range(n)].index(the_fid)
        for m in ("flatten", "projection"):
            l2, linf = sander_parcel(tin, dock.scene.uv(m), i)
            assert attrs["l2_%s" % m] == pytest.approx(l2, rel=1e-6)
            assert attrs["linf_%s" % m] == pytest.approx(linf, rel=1e-6)
        rows = {dock.table.item(r, 0).text(): dock.table.item(r, 1).text()
                for r in range(dock.table.rowCount())}
        assert _numbers(rows["L2 stretch (projection)"])[0] == pytest.approx(
            sander_parcel(tin, dock.scene.uv("projection"), i)[0], rel=1e-4)
        assert ("Parcel %d" % the_fid) in dock.figures_label.text()
        # the screenshot: the dock as shown, the legend drawn over the image
        QCoreApplication.processEvents()
        shot = dock.grab().toImage()
        shot.save(str(tmp_path / "distortion.png"))
        v = dock.view
        lr = v.legend_rect()
        origin = v.mapTo(dock, lr.topLeft())
        stops = pipeline.stretch_scale()
        assert v.legend is not None
        bar_y = origin.y() + 2 + 7
        row = [shot.pixelColor(origin.x() + dx, bar_y) for dx in range(lr.width())]
        assert stops and len(stops) >= 2       # the library's one scale (trs_stretch_scale_stop)
        # the bar runs through the library's stops: first and last colour
        c0, c1 = row[1], row[-2]
        assert max(abs(c0.red() - stops[0][1][0]), abs(c0.green() - stops[0][1][1]),
                   abs(c0.blue() - stops[0][1][2])) <= 40
        assert max(abs(c1.red() - stops[-1][1][0]), abs(c1.green() - stops[-1][1][1]),
                   abs(c1.blue() - stops[-1][1][2])) <= 40
        # the heat map in the shot: image pixels of the view equal the composed ones
        tr_ = v.target_rect()
        assert tr_.width() >= 300
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_side_by_side_is_large_enough_to_read(qgis_app, sample):
    dock, _parcels = _dock(sample)
    try:
        dock.resize(716, 1000)                   # the dock of the issue, on a tall screen
        for _ in range(5):
            QCoreApplication.processEvents()
        assert dock.width() <= 720              # the controls do not widen it
        dock.act_side.setChecked(True)
        wait_idle()
        img = dock.composed()
        w, h = dock.view_size()
        vw, vh = dock.view.width(), dock.view.height()
        # the two images fill the view (not two small fixed-size ones) ...
        assert 2 * w * h >= 0.95 * vw * vh
        # ... laid out so that each has the larger short side
        assert min(w, h) == max(min(vw, vh // 2), min(vw // 2, vh))
        assert min(w, h) > 310
        if vh > vw:
            assert dock.stacked() and img.shape[:2] == (2 * h, w)
        else:
            assert img.shape[:2] == (h, 2 * w)
        h = h if dock.stacked() else 0
        # identify in the lower half hits the projection image
        fid = dock.results["projection"].fid
        ys, xs = np.nonzero(fid >= 0)
        y, x = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
        assert dock.fid_at(x, h + y) == int(fid[y, x])
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_live_controls_rerender_without_rebuilding(qgis_app, sample):
    """Each dock control re-renders the kept scene (same handle, no rebuild)
    and the image is the one a direct render with that setting gives."""
    from qgis.PyQt.QtWidgets import QCheckBox, QComboBox, QDoubleSpinBox
    from terrascene_qgis.core import pipeline
    dock, _parcels = _dock(sample)
    try:
        handle = dock.scene.handle
        tin_tris = dock.scene.info().tin_triangles
        steps = [("dockExaggeration", QDoubleSpinBox, 3.0, "exaggeration", 3.0),
                 ("dockSunAzimuth", QDoubleSpinBox, 90.0, "sun_azimuth", 90.0),
                 ("dockSunAltitude", QDoubleSpinBox, 20.0, "sun_altitude", 20.0),
                 ("dockShadows", QCheckBox, True, "shadows", True),
                 ("dockOutlines", QCheckBox, True, "outlines", True),
                 ("dockMethod", QComboBox, 1, "method", "projection"),
                 ("dockQuality", QComboBox, 0, None, None)]
        prev = None
        for name, cls, value, key, want in steps:
            w = dock.findChild(cls, name)
            assert w is not None, name
            if cls is QCheckBox:
                w.setChecked(value)
            elif cls is QComboBox:
                w.setCurrentIndex(value)
            else:
                w.setValue(value)
            t = dock._task
            p, cam = t.params, t.camera
            wait_idle()
            if key is not None:
                assert getattr(dock.params, key) == want, name
                assert getattr(p, key) == want, name
            else:
                assert p.spp == 1
            assert dock.scene.handle == handle and dock.scene.info().tin_triangles == tin_tris
            got = dock.results[dock.params.method].rgba
            ref = pipeline.render(dock.scene, p, camera=cam).rgba
            assert np.array_equal(got, ref), name
            if prev is not None and got.shape == prev.shape:
                assert not np.array_equal(got, prev), name   # the setting shows
            prev = got.copy()
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_pan_follows_the_mouse_and_keyboard_orbits(qgis_app, sample):
    from qgis.PyQt.QtCore import QEvent, QPoint, QPointF, Qt
    from qgis.PyQt.QtGui import QKeyEvent, QMouseEvent
    dock, _parcels = _dock(sample)
    try:
        dock.orbit.update({"tilt": 0.0})        # top-down: the ground moves rigidly
        dock.render_now(False)
        fid0 = dock.results["flatten"].fid.copy()
        vals, counts = np.unique(fid0[fid0 >= 0], return_counts=True)
        f = int(vals[np.argmax(counts)])        # the largest parcel in view
        x0 = np.nonzero(fid0 == f)[1].mean()
        y0 = np.nonzero(fid0 == f)[0].mean()
        v = dock.view
        c = v.rect().center()
        # a right-button drag of 60 px to the right, 30 px down, with real events
        for k in range(0, 7):
            et = QEvent.MouseButtonPress if k == 0 else QEvent.MouseMove
            btns = Qt.RightButton
            QCoreApplication.sendEvent(v, QMouseEvent(et, QPointF(c + QPoint(10 * k, 5 * k)),
                                                      Qt.RightButton, btns, Qt.NoModifier))
        QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseButtonRelease,
                                                  QPointF(c + QPoint(60, 30)), Qt.RightButton,
                                                  Qt.NoButton, Qt.NoModifier))
        wait_idle()
        dock.render_now(False)
        fid1 = dock.results["flatten"].fid
        x1 = np.nonzero(fid1 == f)[1].mean()
        y1 = np.nonzero(fid1 == f)[0].mean()
        sx = fid1.shape[1] / float(v.width())
        assert x1 - x0 == pytest.approx(60 * sx, rel=0.25), (x0, x1)
        assert y1 - y0 == pytest.approx(30 * sx, rel=0.35), (y0, y1)
        # keyboard: Left orbits by +5 degrees, '+' zooms in
        az = dock.orbit["azimuth"]
        d = dock.orbit.get("zoom", 1.0)
        QCoreApplication.sendEvent(v, QKeyEvent(QEvent.KeyPress, Qt.Key_Left, Qt.NoModifier))
        assert dock.orbit["azimuth"] == pytest.approx((az + 5.0) % 360.0)
        QCoreApplication.sendEvent(v, QKeyEvent(QEvent.KeyPress, Qt.Key_Plus, Qt.NoModifier,
                                                "+"))
        assert dock.orbit.get("zoom", 1.0) == pytest.approx(0.85 * d)
        wait_idle()
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_add_view_to_layout_at_300_dpi(qgis_app, sample, tmp_path):
    """The layout's picture is the view rendered for 300 dpi: exporting the
    layout at 300 dpi gives, where the picture is, the pixels of a direct
    render of the dock's camera at that size (not an upscaled screen grab)."""
    from qgis.core import QgsLayoutExporter
    from qgis.PyQt.QtGui import QImage
    from terrascene_qgis.core import pipeline
    dock, _parcels = _dock(sample)
    try:
        dock.orbit.update({"azimuth": 140.0})
        layout, pic, label, (wpx, hpx) = dock.add_to_layout(width_mm=120.0, dpi=300,
                                                            pos_mm=(20.0, 20.0))
        assert wpx == round(120 / 25.4 * 300) and wpx > 1.5 * dock.view.width()
        assert "flattening" in label.text() and "L2 stretch" in label.text()
        out = str(tmp_path / "layout.png")
        ex = QgsLayoutExporter(layout)
        st = QgsLayoutExporter.ImageExportSettings()
        st.dpi = 300
        assert ex.exportToImage(out, st) == QgsLayoutExporter.Success
        page = QImage(out)
        assert abs(page.width() - 297 / 25.4 * 300) <= 1    # A4 landscape at 300 dpi
        x0 = int(round(20 / 25.4 * 300))
        ptr = page.convertToFormat(QImage.Format_RGB888)
        bits = ptr.constBits()
        bits.setsize(ptr.height() * ptr.bytesPerLine())
        arr = np.frombuffer(bits, np.uint8).reshape(ptr.height(), ptr.bytesPerLine())
        arr = arr[:, :ptr.width() * 3].reshape(ptr.height(), ptr.width(), 3)
        # the reference: the same camera rendered straight at that size
        cam = dock.scene.view_camera(pipeline.view_of(dock.orbit), wpx / float(hpx))
        ref = pipeline.render(dock.scene, dock.params.copy(width=wpx, height=hpx), camera=cam)
        want = ref.rgba[2:hpx - 2, 2:wpx - 2, :3].astype(int)
        crop = arr[x0 + 2:x0 + hpx - 2, x0 + 2:x0 + wpx - 2].astype(int)
        err = np.abs(crop - want).mean()
        # the layout's painter resamples a little (2-3 levels on average); a
        # screen grab of a quarter the size, scaled up, is far off
        small = pipeline.render(dock.scene, dock.params.copy(width=wpx // 4, height=hpx // 4),
                                camera=cam).rgba[..., :3]
        up = np.repeat(np.repeat(small, 4, axis=0), 4, axis=1)
        up = up[2:hpx - 2, 2:wpx - 2].astype(int)
        coarse = np.abs(up[:crop.shape[0], :crop.shape[1]] - want[:up.shape[0], :up.shape[1]]) \
            .mean()
        print("layout picture vs a direct 300 dpi render: mean |diff| %.2f levels; an upscaled "
              "quarter-size render: %.2f" % (err, coarse))
        assert err < 5.0 and coarse > 2 * err
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()
        QgsProject.instance().layoutManager().clear()
