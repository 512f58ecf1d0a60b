"""Result dock: the rendered image, orbit / zoom / reset, identify, save,
side-by-side with the projection mapping.

The dock owns the built scene and re-renders it through the bindings: a
preview render (render option preview=1) on the main thread while the mouse
drags, the full-quality render in a QgsTask on release.
"""
import math

import numpy as np
from qgis.core import Qgis, QgsApplication, QgsMessageLog, QgsProject, QgsTask
from qgis.gui import QgsDockWidget
from qgis.PyQt.QtCore import QCoreApplication, QPoint, QRect, Qt, pyqtSignal
from qgis.PyQt.QtGui import QColor, QFont, QPainter
from qgis.PyQt.QtWidgets import (QAction, QFileDialog, QLabel, QTableWidget, QTableWidgetItem,
                                 QToolBar, QVBoxLayout, QWidget, QSplitter, QHeaderView)

from ..bindings import terrascene as _ts
from ..core import pipeline

DRAG_DEG_PER_PX = 0.4
TILT_DEG_PER_PX = 0.3
CLICK_SLOP_PX = 4
MAX_TILT = 88.0
HIGHLIGHT = (255, 230, 0)   # tint of the identified parcel


def tr(text):
    return QCoreApplication.translate("terrascene", text)


class ImageView(QWidget):
    """Shows a QImage scaled to fit; reports drags, clicks and wheel steps."""

    dragged = pyqtSignal(int, int)       # dx, dy since the last move
    drag_finished = pyqtSignal()
    clicked = pyqtSignal(int, int)       # image pixel x, y
    wheeled = pyqtSignal(float)          # steps (+ = zoom in)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("TerrasceneImageView")
        self.image = None
        self.labels = []
        self._press = None
        self._last = None
        self._moved = False
        self.setMinimumSize(200, 140)
        self.setMouseTracking(False)

    def set_image(self, image, labels=()):
        self.image = image
        self.labels = list(labels)
        self.update()

    def target_rect(self):
        if self.image is None or self.image.isNull():
            return QRect()
        iw, ih = self.image.width(), self.image.height()
        s = min(self.width() / iw, self.height() / ih)
        w, h = int(iw * s), int(ih * s)
        return QRect((self.width() - w) // 2, (self.height() - h) // 2, w, h)

    def to_image(self, pos):
        r = self.target_rect()
        if r.isEmpty() or not r.contains(pos):
            return None
        x = int((pos.x() - r.x()) * self.image.width() / r.width())
        y = int((pos.y() - r.y()) * self.image.height() / r.height())
        return min(x, self.image.width() - 1), min(y, self.image.height() - 1)

    def paintEvent(self, _ev):  # noqa: N802
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(60, 60, 60))
        if self.image is not None:
            r = self.target_rect()
            p.drawImage(r, self.image)
            if self.labels:
                p.setPen(QColor(255, 255, 255))
                f = QFont()
                f.setBold(True)
                p.setFont(f)
                n = len(self.labels)
                for k, text in enumerate(self.labels):
                    p.drawText(r.x() + k * r.width() // n + 8, r.y() + 18, text)
        p.end()

    def mousePressEvent(self, ev):  # noqa: N802
        if ev.button() == Qt.LeftButton:
            self._press = ev.pos()
            self._last = ev.pos()
            self._moved = False

    def mouseMoveEvent(self, ev):  # noqa: N802
        if self._press is None:
            return
        if (ev.pos() - self._press).manhattanLength() > CLICK_SLOP_PX:
            self._moved = True
        if self._moved:
            d = ev.pos() - self._last
            self._last = ev.pos()
            if d.x() or d.y():
                self.dragged.emit(d.x(), d.y())

    def mouseReleaseEvent(self, ev):  # noqa: N802
        if ev.button() != Qt.LeftButton or self._press is None:
            return
        moved, self._press = self._moved, None
        if moved:
            self.drag_finished.emit()
        else:
            xy = self.to_image(ev.pos())
            if xy is not None:
                self.clicked.emit(xy[0], xy[1])

    def wheelEvent(self, ev):  # noqa: N802
        self.wheeled.emit(ev.angleDelta().y() / 120.0)


class _FullRender(QgsTask):
    """Full-quality render of the dock's scene (one or two mappings)."""

    def __init__(self, scene, params, camera, methods, done):
        super().__init__(tr("terrascene: render view"), QgsTask.CanCancel)
        self.scene, self.params, self.camera, self.methods = scene, params, camera, methods
        self.done = done
        self.results = {}
        self.error = None

    def run(self):
        ts = _ts()
        try:
            for m in self.methods:
                self.results[m] = pipeline.render(
                    self.scene, self.params.copy(method=m), camera=self.camera,
                    progress=lambda f, s: (self.setProgress(100 * f), not self.isCanceled())[1])
            return True
        except ts.CancelledError:
            return False
        except Exception as exc:
            self.error = str(exc)
            return False

    def finished(self, ok):
        self.done(self, ok)


class ResultDock(QgsDockWidget):
    """The rendered view; keeps the scene and orbits it."""

    def __init__(self, parent=None):
        super().__init__(tr("terrascene 3D view"), parent)
        self.scene = None
        self.layer_id = None
        self.params = None
        self.results = {}
        self.side_by_side = False
        self.orbit = None
        self.home = None
        self._task = None
        self._generation = 0
        self._busy = 0
        self._orphans = []
        self.highlight = None
        self.canvas = None      # the map canvas, to flash the identified parcel

        w = QWidget()
        lay = QVBoxLayout(w)
        lay.setContentsMargins(2, 2, 2, 2)
        tb = QToolBar()
        tb.setObjectName("TerrasceneDockToolbar")
        self.act_reset = QAction(tr("Reset view"), self)
        self.act_reset.setObjectName("terrasceneResetView")
        self.act_reset.triggered.connect(self.reset_view)
        self.act_save = QAction(tr("Save image..."), self)
        self.act_save.setObjectName("terrasceneSaveImage")
        self.act_save.triggered.connect(self.save_dialog)
        self.act_side = QAction(tr("Side by side with projection"), self)
        self.act_side.setObjectName("terrasceneSideBySide")
        self.act_side.setCheckable(True)
        self.act_side.toggled.connect(self.set_side_by_side)
        # "Export 3D scene..." (engineer "export": the library's trs_scene_export)
        self.act_export = QAction(tr("Export 3D scene..."), self)
        self.act_export.setObjectName("terrasceneExportScene")
        self.act_export.triggered.connect(self.export_dialog)
        for a in (self.act_reset, self.act_save, self.act_side, self.act_export):
            tb.addAction(a)
        lay.addWidget(tb)
        split = QSplitter(Qt.Vertical)
        self.view = ImageView()
        self.view.dragged.connect(self._drag)
        self.view.drag_finished.connect(self._drag_done)
        self.view.clicked.connect(self.identify)
        self.view.wheeled.connect(self._wheel)
        split.addWidget(self.view)
        self.table = QTableWidget(0, 2)
        self.table.setObjectName("TerrasceneAttributes")
        self.table.setHorizontalHeaderLabels([tr("Field"), tr("Value")])
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.Stretch)
        split.addWidget(self.table)
        split.setSizes([400, 120])
        lay.addWidget(split, 1)
        self.status = QLabel(tr("Drag to orbit, wheel to zoom, click a parcel to identify it."))
        self.status.setObjectName("TerrasceneStatus")
        self.status.setWordWrap(True)
        lay.addWidget(self.status)
        self.setWidget(w)
        self.setMinimumWidth(420)

    # -- scene ownership ---------------------------------------------------------------
    def set_result(self, scene, results, params, layer, side_by_side=False):
        """Take ``scene`` (owned from now on) and show ``results``."""
        self._drop_scene()
        self.scene, self.params = scene, params
        self.layer_id = layer.id() if layer is not None else None
        self.results = dict(results)
        cam = self.results[params.method].camera
        self.home = self._home_of(cam, params)
        self.orbit = dict(self.home)
        self.side_by_side = bool(side_by_side)
        self.highlight = None
        self.act_side.blockSignals(True)
        self.act_side.setChecked(self.side_by_side)
        self.act_side.blockSignals(False)
        self._show()

    def _drop_scene(self):
        if self.scene is not None:
            if self._busy:
                self._orphans.append(self.scene)
            else:
                self.scene.close()
        self.scene = None

    def release(self):
        """Close the scene (plugin unload)."""
        if self._task is not None:
            try:
                self._task.cancel()
            except RuntimeError:
                pass
        self._drop_scene()

    def closeEvent(self, ev):  # noqa: N802
        super().closeEvent(ev)

    # -- camera --------------------------------------------------------------------------
    @staticmethod
    def _home_of(cam, params):
        """The dock's view request at the start: what the user asked (the
        library frames the rest about the scene); an explicit position becomes
        an orbit about its look point."""
        asked = {k: v for k, v in (params.camera or {}).items() if v is not None}
        if asked.get("pos") is not None:
            v = _ts().Scene.view_from_camera(cam)
            return {"azimuth": v.azimuth, "tilt": v.tilt, "distance": v.distance,
                    "target": tuple(v.target), "vfov": v.vfov}
        return asked

    def _angles(self):
        """Azimuth and tilt of the current view (read back from its camera when
        the request leaves them to the default)."""
        if "azimuth" not in self.orbit or "tilt" not in self.orbit:
            v = _ts().Scene.view_from_camera(self.camera())
            self.orbit.setdefault("azimuth", v.azimuth)
            self.orbit.setdefault("tilt", v.tilt)

    def camera(self):
        """The camera of the dock's current view request (trs_view_camera)."""
        aspect = self.params.width / float(self.params.height)
        return self.scene.view_camera(pipeline.view_of(self.orbit), aspect)

    def methods(self):
        m = [self.params.method]
        if self.side_by_side:
            m.append("projection" if self.params.method == "flatten" else "flatten")
        return m

    def _ensure_method(self, method):
        try:
            self.scene.uv(method)
        except _ts().TerrasceneError:
            self.scene.flatten(method=method, scale=self.params.scale,
                               metres_per_repeat=self.params.metres_per_repeat)
            self.scene.prepare_render(method)

    def preview_size(self):
        """The output size scaled down to what the view shows (never up)."""
        w, h = self.params.width, self.params.height
        per = len(self.methods())
        vw, vh = max(16, self.view.width() // per), max(16, self.view.height())
        s = min(1.0, vw / float(w), vh / float(h))
        return max(16, int(w * s)), max(16, int(h * s))

    def render_now(self, preview):
        """Synchronous render of the current camera (the drag preview: render
        option preview=1 at the size the view shows)."""
        cam = self.camera()
        p = self.params.copy(preview=preview)
        if preview:
            p.width, p.height = self.preview_size()
        for m in self.methods():
            self.results[m] = pipeline.render(self.scene, p.copy(method=m), camera=cam)
        self._show()

    def render_full(self):
        """Full-quality render in the background; the newest request wins."""
        if self.scene is None:
            return
        self._generation += 1
        gen = self._generation
        task = _FullRender(self.scene, self.params, self.camera(), self.methods(),
                           lambda t, ok, gen=gen: self._full_done(t, ok, gen))
        self._busy += 1
        self._task = task
        QgsApplication.taskManager().addTask(task)

    def _full_done(self, task, ok, gen):
        self._busy -= 1
        if self._task is task:
            self._task = None
        if not self._busy:
            for s in self._orphans:
                s.close()
            self._orphans = []
        if task.error:
            self.status.setText(task.error)
            QgsMessageLog.logMessage(task.error, "terrascene", Qgis.Critical)
        if ok and gen == self._generation and task.scene is self.scene:
            self.results.update(task.results)
            self._show()

    def _drag(self, dx, dy):
        if self.scene is None:
            return
        self._angles()
        self.orbit["azimuth"] = (self.orbit["azimuth"] - dx * DRAG_DEG_PER_PX) % 360.0
        self.orbit["tilt"] = max(0.0, min(MAX_TILT, self.orbit["tilt"] - dy * TILT_DEG_PER_PX))
        self._safe(self.render_now, True)

    def _drag_done(self):
        self._safe(self.render_full)

    def _wheel(self, steps):
        if self.scene is None:
            return
        self.orbit["zoom"] = self.orbit.get("zoom", 1.0) * 0.85 ** steps
        self._safe(self.render_full)

    def reset_view(self):
        if self.scene is None:
            return
        self.orbit = dict(self.home)
        self._safe(self.render_full)

    def set_side_by_side(self, on):
        self.side_by_side = bool(on)
        if self.scene is None:
            return
        if self._busy:
            # computing the other mapping changes the scene: not while a
            # background render reads it
            try:
                self._task.waitForFinished(60000)
            except (AttributeError, RuntimeError):
                pass
        try:
            for m in self.methods():
                self._ensure_method(m)
        except Exception as exc:
            self.status.setText(str(exc))
            return
        self._safe(self.render_full)

    def _safe(self, fn, *args):
        try:
            fn(*args)
        except Exception as exc:  # show it, no traceback dialog
            self.status.setText(str(exc))
            QgsMessageLog.logMessage(str(exc), "terrascene", Qgis.Warning)

    # -- display ---------------------------------------------------------------------------
    def composed(self):
        """(H, W*k, 3) uint8 of the shown view(s), sky composited."""
        parts = []
        for m in self.methods():
            r = self.results.get(m)
            if r is None or r.rgba is None:
                continue
            parts.append(pipeline.composite_sky(r.rgba, *pipeline.sky_of(r)))
        if not parts:
            return None
        h = min(p.shape[0] for p in parts)
        return np.concatenate([p[:h] for p in parts], axis=1)

    def _show(self):
        img = self.composed()
        if img is None:
            return
        if self.highlight is not None:
            ms = self.methods()
            fids = [self.results[m].fid for m in ms if self.results.get(m) is not None]
            if fids and all(f is not None for f in fids):
                h = min(f.shape[0] for f in fids)
                mask = np.concatenate([f[:h] for f in fids], axis=1) == self.highlight
                if mask.shape == img.shape[:2]:
                    img = img.copy()
                    img[mask] = (0.55 * img[mask] + 0.45 * np.array(HIGHLIGHT)).astype(np.uint8)
        labels = self.methods() if self.side_by_side else []
        self.view.set_image(pipeline.to_qimage(img), labels)

    # -- identify ------------------------------------------------------------------------------
    def fid_at(self, x, y):
        """Parcel fid under image pixel (x, y) of the shown image (or -1/-2)."""
        ms = self.methods()
        r0 = self.results.get(ms[0])
        if r0 is None or r0.fid is None:
            return -1
        w = r0.fid.shape[1]
        k = min(len(ms) - 1, x // w)
        r = self.results.get(ms[k])
        return int(r.fid[min(y, r.fid.shape[0] - 1), x - k * w])

    def identify(self, x, y):
        fid = self.fid_at(x, y)
        self.table.setRowCount(0)
        self.highlight = fid if fid >= 0 else None
        self._show()
        if fid < 0:
            self.status.setText(tr("no parcel here") if fid == -1 else
                                tr("land outside the parcels"))
            return None
        layer = QgsProject.instance().mapLayer(self.layer_id) if self.layer_id else None
        if layer is None:
            self.status.setText(tr("parcel %d (the layer is no longer in the project)") % fid)
            return {"fid": fid}
        feat = layer.getFeature(fid)
        attrs = {"fid": fid}
        self.table.setRowCount(len(layer.fields()) + 1)
        self.table.setItem(0, 0, QTableWidgetItem(tr("feature id")))
        self.table.setItem(0, 1, QTableWidgetItem(str(fid)))
        for i, fld in enumerate(layer.fields()):
            v = feat.attribute(i) if feat.isValid() else None
            attrs[fld.name()] = v
            self.table.setItem(i + 1, 0, QTableWidgetItem(fld.name()))
            self.table.setItem(i + 1, 1, QTableWidgetItem("" if v is None else str(v)))
        self.status.setText(tr("parcel %d of '%s'") % (fid, layer.name()))
        if self.canvas is not None:
            try:
                self.canvas.flashFeatureIds(layer, [fid])   # show it on the map too
            except (AttributeError, RuntimeError, TypeError):
                pass
        return attrs

    # -- save -----------------------------------------------------------------------------------
    def save_image(self, path):
        img = self.composed()
        if img is None:
            raise OSError("nothing rendered yet")
        return pipeline.save_image(img, path)

    def save_dialog(self):
        path, _f = QFileDialog.getSaveFileName(
            self, tr("Save the view"), "terrascene.png",
            tr("PNG (*.png);;JPEG (*.jpg *.jpeg);;TIFF (*.tif *.tiff)"))
        if path:
            try:
                self.save_image(path)
                self.status.setText(tr("saved %s") % path)
            except OSError as exc:
                self.status.setText(str(exc))

    # -- export (the library's format table: GLB, glTF, OBJ, web page) --------------------------
    EXPORT_FILTERS = (("glb", "glTF binary (*.glb)"), ("gltf", "glTF (*.gltf)"),
                      ("obj", "Wavefront OBJ, textured (*.obj)"), ("web", "Web page (a folder) (*)"))

    def export_scene(self, path, fmt="glb"):
        """Export the dock's scene with its mapping and exaggeration (``Scene.export``)."""
        if self.scene is None:
            raise OSError("nothing to export yet")
        try:
            self.scene.export(path, format=fmt, method=self.params.method,
                              exaggeration=getattr(self.params, "exaggeration", 1.0) or 1.0)
        except Exception as exc:  # the bindings' TerrasceneError: show its message
            raise OSError(str(exc)) from None
        return path

    def export_dialog(self):
        filters = ";;".join(tr(f) for _k, f in self.EXPORT_FILTERS)
        path, chosen = QFileDialog.getSaveFileName(self, tr("Export 3D scene"), "terrascene.glb",
                                                   filters)
        if not path:
            return
        fmt = next((k for k, f in self.EXPORT_FILTERS if tr(f) == chosen), "glb")
        ext = {"glb": ".glb", "gltf": ".gltf", "obj": ".obj"}.get(fmt)
        if ext and not path.lower().endswith(ext):
            path += ext
        try:
            self.export_scene(path, fmt)
            self.status.setText(tr("exported %s") % path)
        except OSError as exc:
            self.status.setText(str(exc))
