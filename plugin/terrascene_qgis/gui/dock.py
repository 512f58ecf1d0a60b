"""Result dock: the rendered image, orbit / zoom / reset, identify, save,
side-by-side with the projection mapping.

The dock owns the built scene and re-renders it through the bindings: a
preview render (render option preview=1) on the main thread while the mouse
drags, the full-quality render in a QgsTask on release.  A drag frame that
takes the core longer than ``drag_budget_ms`` makes the next ones smaller
(the view size divided by ``drag_div``, up to DRAG_MAX_DIV, scaled up on
screen); they grow back when there is time again.  The still after the
release is always the view's own size and quality.
"""
import math
import os

import numpy as np
from qgis.core import Qgis, QgsApplication, QgsMessageLog, QgsProject, QgsSettings, QgsTask
from qgis.gui import QgsDockWidget
from qgis.PyQt.QtCore import QCoreApplication, QRect, Qt, QTimer, pyqtSignal
from qgis.PyQt.QtGui import QColor, QFont, QImage, QPainter
from qgis.PyQt.QtWidgets import (QAction, QCheckBox, QComboBox, QDoubleSpinBox, QFileDialog,
                                 QHeaderView, QLabel, QMenu, QMessageBox, QSplitter, QTableWidget,
                                 QTableWidgetItem, QToolBar, QToolButton, QVBoxLayout,
                                 QWidget)

from ..bindings import terrascene as _ts
from ..core import pipeline

DRAG_DEG_PER_PX = 0.4
TILT_DEG_PER_PX = 0.3
CLICK_SLOP_PX = 4
MAX_TILT = 88.0
HIGHLIGHT = (255, 230, 0)   # tint of the identified parcel
KEY_ORBIT_DEG = 5.0         # arrows: azimuth / tilt step
KEY_PAN_PX = 40             # shift + arrows: pan step, as a drag of that many pixels
DRAG_BUDGET_MS = 30.0       # core time aimed at for one drag preview frame (~30 fps)
DRAG_MAX_DIV = 4            # drag previews down to a quarter of the view's size
DRAG_GROW_AFTER = 4         # frames under the budget before a drag preview grows again
RESIZE_RENDER_MS = 300      # a resized view is rendered again after this pause
KEYS = (Qt.Key_Left, Qt.Key_Right, Qt.Key_Up, Qt.Key_Down, Qt.Key_Plus, Qt.Key_Minus,
        Qt.Key_Equal, Qt.Key_Home)


def tr(text):
    return QCoreApplication.translate("terrascene", text)


class ImageView(QWidget):
    """Shows a QImage scaled to fit; reports drags, clicks and wheel steps."""

    dragged = pyqtSignal(int, int)       # dx, dy since the last move
    drag_finished = pyqtSignal()
    clicked = pyqtSignal(int, int)       # image pixel x, y
    wheeled = pyqtSignal(float)          # steps (+ = zoom in)
    panned = pyqtSignal(int, int)        # dx, dy of a right (or shift+left) drag
    key = pyqtSignal(int, int)           # Qt key, modifiers
    resized = pyqtSignal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("TerrasceneImageView")
        self.image = None
        self.labels = []
        self.stacked = False     # side by side images one above the other
        self.legend = None       # [(value, (r, g, b))] stops, or [] for numbers only
        self.legend_title = ""
        self._press = None
        self._last = None
        self._moved = False
        self.setMinimumSize(200, 140)
        self.setMouseTracking(False)
        self.setFocusPolicy(Qt.StrongFocus)
        self._pan = False

    def resizeEvent(self, ev):  # noqa: N802
        super().resizeEvent(ev)
        self.resized.emit()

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
            if r.width() > self.image.width() + 1:
                # a reduced drag preview scaled up: smooth, not blocks
                p.setRenderHint(QPainter.SmoothPixmapTransform, True)
            p.drawImage(r, self.image)
            if self.labels:
                p.setPen(QColor(255, 255, 255))
                f = QFont()
                f.setBold(True)
                p.setFont(f)
                n = len(self.labels)
                for k, text in enumerate(self.labels):
                    if self.stacked:
                        p.drawText(r.x() + 8, r.y() + k * r.height() // n + 18, text)
                    else:
                        p.drawText(r.x() + k * r.width() // n + 8, r.y() + 18, text)
            if self.legend is not None:
                self._paint_legend(p, r)
        p.end()

    def legend_rect(self):
        """Where the colour legend is drawn (bottom left of the image)."""
        r = self.target_rect()
        w = max(120, min(260, r.width() // 2))
        return QRect(r.x() + 8, r.bottom() - 8 - 40, w, 40)

    def _paint_legend(self, p, r):
        box = self.legend_rect()
        p.fillRect(box.adjusted(-4, -16, 4, 4), QColor(255, 255, 255, 215))
        p.setPen(QColor(0, 0, 0))
        f = QFont()
        f.setPointSize(8)
        p.setFont(f)
        p.drawText(box.x(), box.y() - 4, self.legend_title)
        bar = QRect(box.x(), box.y() + 2, box.width(), 14)
        stops = self.legend
        if stops:
            lo, hi = stops[0][0], stops[-1][0]
            for x in range(bar.width()):
                v = lo + (hi - lo) * x / max(1, bar.width() - 1)
                c = _lerp_stops(stops, v)
                p.setPen(QColor(*c))
                p.drawLine(bar.x() + x, bar.y(), bar.x() + x, bar.bottom())
            p.setPen(QColor(0, 0, 0))
            for k in (0, len(stops) // 2, len(stops) - 1):
                v = stops[k][0]
                x = bar.x() + int((v - lo) / (hi - lo or 1) * (bar.width() - 1))
                p.drawText(max(box.x(), min(x - 12, bar.right() - 30)), bar.bottom() + 13,
                           "%.3g" % v)
        else:
            p.drawText(bar.x(), bar.bottom(), tr("(colour scale: library too old)"))

    def mousePressEvent(self, ev):  # noqa: N802
        self.setFocus(Qt.MouseFocusReason)
        if ev.button() in (Qt.LeftButton, Qt.RightButton):
            self._press = ev.pos()
            self._last = ev.pos()
            self._moved = False
            self._pan = ev.button() == Qt.RightButton or bool(ev.modifiers() & Qt.ShiftModifier)

    def mouseMoveEvent(self, ev):  # noqa: N802
        if self._press is None:
            return
        if (ev.pos() - self._press).manhattanLength() > CLICK_SLOP_PX:
            self._moved = True
        if self._moved:
            d = ev.pos() - self._last
            self._last = ev.pos()
            if d.x() or d.y():
                (self.panned if self._pan else self.dragged).emit(d.x(), d.y())

    def mouseReleaseEvent(self, ev):  # noqa: N802
        if ev.button() not in (Qt.LeftButton, Qt.RightButton) or self._press is None:
            return
        moved, self._press = self._moved, None
        if moved:
            self.drag_finished.emit()
        elif ev.button() == Qt.LeftButton:
            xy = self.to_image(ev.pos())
            if xy is not None:
                self.clicked.emit(xy[0], xy[1])

    def wheelEvent(self, ev):  # noqa: N802
        self.wheeled.emit(ev.angleDelta().y() / 120.0)

    def keyPressEvent(self, ev):  # noqa: N802
        if ev.key() in KEYS:
            self.key.emit(ev.key(), int(ev.modifiers()))
            ev.accept()
        else:
            super().keyPressEvent(ev)


def _lerp_stops(stops, v):
    """Colour of ``v`` between the scale's stops (for the legend bar only:
    the heat map itself is coloured by the library)."""
    if v <= stops[0][0]:
        return stops[0][1]
    for (a, ca), (b, cb) in zip(stops, stops[1:]):
        if v <= b:
            t = (v - a) / (b - a) if b > a else 0.0
            return tuple(int(round(x + (y - x) * t)) for x, y in zip(ca, cb))
    return stops[-1][1]


METHOD_LABEL = {"flatten": "flattening", "projection": "projection"}


def view_of_camera(cam):
    """The orbit request of a camera (trs_view_from_camera; a top-down
    camera's azimuth comes from its up vector)."""
    return _ts().Scene.view_from_camera(cam)


class _FullRender(QgsTask):
    """Full-quality render of the dock's scene (one or two mappings).

    A superseded render is cancelled by the dock; it then ends as Complete
    (not "Task failed") with ``rendered`` False and its images dropped."""

    def __init__(self, scene, params, camera, methods, done):
        super().__init__(tr("terrascene: render view"), QgsTask.CanCancel)
        self.scene, self.params, self.camera, self.methods = scene, params, camera, methods
        self.done = done
        self.results = {}
        self.error = None
        self.rendered = False

    def run(self):
        ts = _ts()
        try:
            for m in self.methods:
                self.results[m] = pipeline.render(
                    self.scene, self.params.copy(method=m), camera=self.camera,
                    progress=lambda f, s: (self.setProgress(100 * f), not self.isCanceled())[1])
            self.rendered = not self.isCanceled()
            return True
        except ts.CancelledError:
            self.results = {}
            return True
        except Exception as exc:
            self.error = str(exc)
            return False

    def finished(self, ok):
        try:
            self.done(self, ok and self.rendered)
        except RuntimeError:   # the dock was deleted meanwhile (plugin unloaded)
            pass


class _AnimationTask(QgsTask):
    """An orbit of the dock's scene to PNG frames and an animated GIF."""

    def __init__(self, scene, params, views, folder, gif, fps, done):
        super().__init__(tr("terrascene: orbit animation"), QgsTask.CanCancel)
        self.scene, self.params, self.views = scene, params, views
        self.folder, self.gif, self.fps, self.done = folder, gif, fps, done
        self.paths = []
        self.error = None
        self.cancelled = False

    def run(self):
        ts = _ts()
        try:
            pipeline.render_frames(
                self.scene, self.params, self.views, self.folder,
                lambda f, s="": (self.setProgress(97.0 * f), not self.isCanceled())[1],
                paths=self.paths)
            pipeline.write_gif(self.paths, self.gif, self.fps)
            return True
        except ts.CancelledError:
            self.cancelled = True
            return True       # a user's cancel is not "Task failed"
        except (OSError, ts.TerrasceneError) as exc:
            self.error = str(exc)
            return False

    def finished(self, ok):
        try:
            self.done(self, bool(ok) and not self.cancelled)
        except RuntimeError:   # the dock was deleted meanwhile (plugin unloaded)
            pass


class ResultDock(QgsDockWidget):
    """The rendered view; keeps the scene and orbits it."""

    def __init__(self, parent=None):
        super().__init__(tr("terrascene 3D view"), parent)
        self.scene = None
        self.layer_id = None
        self.scene_inputs = None  # pipeline.SceneInputs of the scene shown (set_result)
        self.params = None
        self.results = {}
        self.side_by_side = False
        self.orbit = None
        self.home = None
        self._task = None
        self._tasks = []        # every render still running (superseded ones cancelled)
        self.quality = 4        # the view's own samples per pixel (not the export's)
        self.notify = None      # fn(text, level): the message bar (set by the plugin)
        self.open_layout = None  # fn(layout): open its designer (set by the plugin)
        self.save_folder = None
        self._generation = 0
        self.finished_renders = []   # (generation, rendered) of the last 50 renders
        self._busy = 0
        self._orphans = []
        self.highlight = None
        self.canvas = None      # the map canvas, to flash the identified parcel
        self.distortion = False  # the heat map of the mapping's stretch
        self.figures = {}        # {method: trs_distortion of the scene}
        self._fid_index = None   # {fid: parcel index}
        self._last_exag = None
        self.camera_path = []      # saved view requests (Add view to camera path)
        self.fast_display = True  # the core's buffer straight into the QImage
        self._bufs = {}
        self._shown_buffer = None  # keeps the array behind the shown QImage alive
        self.frame_ms = {}         # the last frame's times: core, display
        self.drag_budget_ms = DRAG_BUDGET_MS  # drag frames over it get smaller
        self.drag_div = 1          # drag previews at the view size / drag_div (adapted)
        self._drag_calm = 0        # frames in a row that would fit a larger size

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
        self.act_side.setIconText(tr("Side by side"))      # the toolbar's shorter label
        self.act_side.setToolTip(tr("Side by side with the projection mapping"))
        self.act_side.setCheckable(True)
        self.act_side.toggled.connect(self.set_side_by_side)
        # "Export 3D scene..." (engineer "export": the library's trs_scene_export)
        self.act_export = QAction(tr("Export 3D scene..."), self)
        self.act_export.setObjectName("terrasceneExportScene")
        self.act_export.triggered.connect(self.export_dialog)
        # scene files (issue 17): what `terrascene build` writes and `render --scene` reads
        self.act_save_scene = QAction(tr("Save scene file..."), self)
        self.act_save_scene.setObjectName("terrasceneSaveSceneFile")
        self.act_save_scene.triggered.connect(self.save_scene_file_dialog)
        self.act_open_scene = QAction(tr("Open scene file..."), self)
        self.act_open_scene.setObjectName("terrasceneOpenSceneFile")
        self.act_open_scene.triggered.connect(self.open_scene_file_dialog)
        # on the export button's drop-down (the bars have no room left at 606 px)
        scene_menu = QMenu(self)
        scene_menu.addAction(self.act_save_scene)
        scene_menu.addAction(self.act_open_scene)
        self.act_export.setMenu(scene_menu)
        for a in (self.act_reset, self.act_save, self.act_export):
            tb.addAction(a)
        lay.addWidget(tb)
        controls = self._build_controls()
        tb.addAction(self.act_layout)
        lay.addWidget(controls)
        split = QSplitter(Qt.Vertical)
        self.view = ImageView()
        self.view.dragged.connect(self._drag)
        self.view.drag_finished.connect(self._drag_done)
        self.view.clicked.connect(self.identify)
        self.view.wheeled.connect(self._wheel)
        self.view.panned.connect(self._pan)
        self.view.key.connect(self._key)
        # a resized view (dock resized, a toolbar row wrapping) is rendered
        # again at its new size once the resizing pauses: not letterboxed
        self._resize_timer = QTimer(self)
        self._resize_timer.setSingleShot(True)
        self._resize_timer.setInterval(RESIZE_RENDER_MS)
        self._resize_timer.timeout.connect(self._view_resized)
        self.view.resized.connect(self._resize_timer.start)
        split.addWidget(self.view)
        self.figures_label = QLabel()
        self.figures_label.setObjectName("TerrasceneFigures")
        self.figures_label.setWordWrap(True)
        self.figures_label.setTextInteractionFlags(Qt.TextSelectableByMouse)
        # two lines, always: the view keeps its size when the text changes
        self.figures_label.setFixedHeight(self.figures_label.fontMetrics().lineSpacing() * 2 + 6)
        split.addWidget(self.figures_label)
        self.table = QTableWidget(0, 2)
        self.table.setObjectName("TerrasceneAttributes")
        self.table.setHorizontalHeaderLabels([tr("Field"), tr("Value")])
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.Stretch)
        split.addWidget(self.table)
        split.setSizes([600, 40, 120])
        lay.addWidget(split, 1)
        self.status = QLabel(tr("Drag to orbit, wheel to zoom, click a parcel to identify it."))
        self.status.setObjectName("TerrasceneStatus")
        self.status.setWordWrap(True)
        lay.addWidget(self.status)
        self.setWidget(w)
        self.setMinimumWidth(420)

    # -- live controls (no rebuild: the scene stays, only the view is rendered) --------
    def _build_controls(self):
        # two rows of toolbars, so that at the dock's width in a 1366 x 768
        # QGIS window (~600 px) nothing hides behind a toolbar's ">>" (in one
        # row, outlines, quality, layout and animation did); what does not fit
        # a narrower dock still goes there
        box = QToolBar()
        box.setObjectName("TerrasceneDockControls")
        box2 = QToolBar()
        box2.setObjectName("TerrasceneDockControls2")
        self.c_method = QComboBox()
        self.c_method.setObjectName("dockMethod")
        self.c_method.addItem(tr("Flattening"), "flatten")
        self.c_method.addItem(tr("Projection"), "projection")
        self.c_method.setToolTip(tr("Texture mapping shown"))
        self.c_distortion = QCheckBox(tr("Distortion"))
        self.c_distortion.setObjectName("dockDistortion")
        self.c_distortion.setToolTip(tr("Heat map of the mapping's L2 stretch (1 = no stretch)"))
        self.c_exag = QDoubleSpinBox()
        self.c_exag.setObjectName("dockExaggeration")
        self.c_exag.setRange(0.1, 100.0)
        self.c_exag.setSingleStep(0.5)
        self.c_exag.setPrefix(tr("z x"))
        self.c_exag.setToolTip(tr("Vertical exaggeration"))
        self.c_sun_az = QDoubleSpinBox()
        self.c_sun_az.setObjectName("dockSunAzimuth")
        self.c_sun_az.setRange(0.0, 360.0)
        self.c_sun_az.setWrapping(True)
        self.c_sun_az.setSingleStep(15.0)
        self.c_sun_az.setToolTip(tr("Sun azimuth (degrees)"))
        self.c_sun_az.setPrefix(tr("sun "))
        self.c_sun_az.setDecimals(0)
        self.c_sun_alt = QDoubleSpinBox()
        self.c_sun_alt.setObjectName("dockSunAltitude")
        self.c_sun_alt.setRange(0.0, 90.0)
        self.c_sun_alt.setSingleStep(5.0)
        self.c_sun_alt.setToolTip(tr("Sun altitude (degrees)"))
        self.c_sun_alt.setPrefix(tr("alt "))
        self.c_sun_alt.setDecimals(0)
        self.c_shadows = QCheckBox(tr("Shadows"))
        self.c_shadows.setObjectName("dockShadows")
        self.c_outlines = QCheckBox(tr("Outlines"))
        self.c_outlines.setObjectName("dockOutlines")
        self.c_quality = QComboBox()
        self.c_quality.setObjectName("dockQuality")
        for n in (1, 4, 9, 16):
            self.c_quality.addItem(tr("%d spp") % n, n)
        self.c_quality.setCurrentIndex(1)
        self.c_quality.setToolTip(tr("View quality (samples per pixel of the dock's view)"))
        for w in (self.c_method, self.c_distortion, self.c_exag, self.c_sun_az, self.c_sun_alt):
            box.addWidget(w)
        for w in (self.c_shadows, self.c_outlines, self.c_quality):
            box2.addWidget(w)
        box2.addAction(self.act_side)
        self.act_layout = QAction(tr("Add view to layout"), self)
        self.act_layout.setObjectName("terrasceneAddToLayout")
        self.act_layout.setToolTip(tr("Put the current view into a print layout, rendered at "
                                      "the layout's resolution, with a caption"))
        self.act_layout.setIconText(tr("Add to layout"))
        self.act_layout.triggered.connect(lambda: self._safe(self.add_to_layout_action))
        self.act_anim = QAction(tr("Animate orbit..."), self)
        self.act_anim.setObjectName("terrasceneAnimate")
        self.act_anim.setToolTip(tr("Render a full orbit of the current view to an animated "
                                    "GIF (and its PNG frames), in the background"))
        self.act_anim.triggered.connect(lambda: self._safe(self.animate_dialog))
        self.act_key = QAction(tr("Add view to camera path"), self)
        self.act_key.setObjectName("terrasceneAddKeyframe")
        self.act_key.setToolTip(tr("Remember the current view as the next point of a camera "
                                   "path (Animate path... renders it)"))
        self.act_key.triggered.connect(lambda: self._safe(self.add_keyframe))
        self.act_path = QAction(tr("Animate path..."), self)
        self.act_path.setObjectName("terrasceneAnimatePath")
        self.act_path.triggered.connect(lambda: self._safe(self.animate_path_dialog))
        # the animation's three actions behind one menu button
        path_menu = QMenu(self)
        path_menu.setObjectName("terrasceneAnimationMenu")
        path_menu.addAction(self.act_anim)
        path_menu.addSeparator()
        path_menu.addAction(self.act_key)
        path_menu.addAction(self.act_path)
        self.path_button = QToolButton()
        self.path_button.setObjectName("terrasceneAnimation")
        self.path_button.setText(tr("Animation"))
        self.path_button.setToolTip(tr("Animate an orbit of the view, or a path of saved views, "
                                       "to an animated GIF"))
        self.path_button.setMenu(path_menu)
        self.path_button.setPopupMode(QToolButton.InstantPopup)
        box2.addWidget(self.path_button)
        self.c_method.currentIndexChanged.connect(self._controls_changed)
        self.c_distortion.toggled.connect(self._controls_changed)
        self.c_exag.valueChanged.connect(self._controls_changed)
        self.c_sun_az.valueChanged.connect(self._controls_changed)
        self.c_sun_alt.valueChanged.connect(self._controls_changed)
        self.c_shadows.toggled.connect(self._controls_changed)
        self.c_outlines.toggled.connect(self._controls_changed)
        self.c_quality.currentIndexChanged.connect(self._controls_changed)
        rows = QWidget()
        rows.setObjectName("TerrasceneDockControlRows")
        v = QVBoxLayout(rows)
        v.setContentsMargins(0, 0, 0, 0)
        v.setSpacing(0)
        v.addWidget(box)
        v.addWidget(box2)
        return rows

    def _sync_controls(self):
        """Show the current settings in the controls (no signals)."""
        p = self.params
        ws = (self.c_method, self.c_distortion, self.c_exag, self.c_sun_az, self.c_sun_alt,
              self.c_shadows, self.c_outlines, self.c_quality)
        for w in ws:
            w.blockSignals(True)
        self.c_method.setCurrentIndex(max(0, self.c_method.findData(p.method)))
        self.c_distortion.setChecked(self.distortion)
        self.c_exag.setValue(p.exaggeration)
        self.c_sun_az.setValue(p.sun_azimuth % 360.0)
        self.c_sun_alt.setValue(p.sun_altitude)
        self.c_shadows.setChecked(p.shadows)
        self.c_outlines.setChecked(p.outlines)
        self.c_quality.setCurrentIndex(max(0, self.c_quality.findData(self.quality)))
        for w in ws:
            w.blockSignals(False)

    def _controls_changed(self, *_):
        if self.params is None or self.scene is None:
            return
        self._safe(self.apply_settings, method=self.c_method.currentData(),
                   distortion=self.c_distortion.isChecked(),
                   exaggeration=self.c_exag.value(), sun_azimuth=self.c_sun_az.value(),
                   sun_altitude=self.c_sun_alt.value(), shadows=self.c_shadows.isChecked(),
                   outlines=self.c_outlines.isChecked(), quality=self.c_quality.currentData())

    def apply_settings(self, method=None, distortion=None, quality=None, **params):
        """Change the view's settings and re-render it, without rebuilding the
        scene: ``method`` ('flatten' | 'projection'; the other mapping is
        computed once when first asked), ``distortion`` (the heat map),
        ``quality`` (spp of the view), and any of RenderParams' exaggeration,
        sun_azimuth, sun_altitude, shadows, outlines."""
        changes = dict(params)
        if method is not None and method != self.params.method:
            self._wait_tasks()
            self._ensure_method(method)
            changes["method"] = method
        if distortion is not None:
            self.distortion = bool(distortion)
            if self.distortion:
                self._wait_tasks()
                for m in pipeline.METHODS:
                    self._ensure_method(m)
        if quality is not None:
            self.quality = int(quality)
        if changes:
            self.params = self.params.copy(**changes)
        self._sync_controls()
        self.update_figures()
        return self.render_full()

    def _wait_tasks(self, timeout_ms=60000):
        """Cancel and wait for the running renders (before the scene changes:
        a new mapping, another exaggeration)."""
        for t in list(self._tasks):
            try:
                t.cancel()
                t.waitForFinished(timeout_ms)
            except (AttributeError, RuntimeError):
                pass

    # -- distortion figures ----------------------------------------------------------
    def fid_index(self):
        if self._fid_index is None:
            n = self.scene.info().parcels
            self._fid_index = {self.scene.parcel_fid(i): i for i in range(n)}
        return self._fid_index

    def scene_figures(self):
        """{method: Distortion} of the whole scene for the mappings computed."""
        out = {}
        for m in pipeline.METHODS:
            try:
                out[m] = self.scene.distortion(m)
            except _ts().TerrasceneError:
                pass
        return out

    def parcel_figures(self, fid):
        """{method: Distortion} of parcel ``fid`` for the mappings computed."""
        i = self.fid_index().get(int(fid))
        if i is None:
            return {}
        out = {}
        for m in pipeline.METHODS:
            try:
                out[m] = self.scene.distortion(m, parcel=i)
            except _ts().TerrasceneError:
                pass
        return out

    def figures_text(self, fid=None):
        def line(what, figs):
            parts = []
            for m in pipeline.METHODS:
                d = figs.get(m)
                if d is not None and d.triangles:
                    parts.append("%s L2 %s, Linf %s" % (METHOD_LABEL[m], pipeline.fmt_stretch(
                        d.l2_stretch), pipeline.fmt_stretch(d.linf_stretch)))
            return "%s: %s" % (what, "; ".join(parts)) if parts else ""
        rows = [line(tr("Scene"), self.figures)]
        if fid is not None:
            rows.append(line(tr("Parcel %d") % fid, self.parcel_figures(fid)))
        return "\n".join(r for r in rows if r)

    def update_figures(self):
        if self.scene is None:
            return
        self.figures = self.scene_figures()
        self.figures_label.setText(self.figures_text(self.highlight))
        if self.distortion:
            stops = pipeline.stretch_scale()
            self.view.legend = stops if stops else []
            self.view.legend_title = tr("L2 stretch of %s (1 = none)") % ", ".join(
                METHOD_LABEL[m] for m in self.methods())
        else:
            self.view.legend = None
        self.view.update()

    # -- scene ownership ---------------------------------------------------------------
    def set_result(self, scene, results, params, layer, side_by_side=False, inputs=None):
        """Take ``scene`` (owned from now on) and show ``results``; ``inputs``
        (pipeline.SceneInputs, optional): what it was built from, whose files
        a saved scene file records."""
        self._drop_scene()
        self.scene, self.params = scene, params
        self.layer_id = layer.id() if layer is not None else None
        self.scene_inputs = inputs
        self.results = dict(results)
        cam = self.results[params.method].camera
        self.home = self._home_of(cam, params)
        self.orbit = dict(self.home)
        self.side_by_side = bool(side_by_side)
        self.highlight = None
        self._fid_index = None
        self.drag_div = 1          # a new scene: its own frame time
        self._sync_controls()
        self.update_figures()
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
        for t in list(self._tasks) + [getattr(self, "_anim", None)]:
            try:
                if t is not None:
                    t.cancel()
            except RuntimeError:
                pass
        self._drop_scene()

    def clear_view(self):
        """Forget the shown view (after release(): the project was closed)."""
        self.results = {}
        self.params = None
        self.layer_id = None
        self.scene_inputs = None
        self.orbit = self.home = None
        self.highlight = None
        self.figures = {}
        self.camera_path = []
        self._bufs = {}
        self._shown_buffer = None
        self.view.set_image(None)
        self.view.legend = None
        self.figures_label.setText("")
        self.table.setRowCount(0)
        self.status.setText(tr("Drag to orbit, wheel to zoom, click a parcel to identify it."))

    def _close_orphans(self):
        """Close the scenes dropped while a task still read them."""
        if not self._busy:
            for s in self._orphans:
                s.close()
            self._orphans = []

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
            v = view_of_camera(cam)
            return {"azimuth": v.azimuth, "tilt": v.tilt, "distance": v.distance,
                    "target": tuple(v.target), "vfov": v.vfov}
        return asked

    def _angles(self):
        """Azimuth and tilt of the current view (read back from its camera when
        the request leaves them to the default)."""
        if "azimuth" not in self.orbit or "tilt" not in self.orbit:
            v = view_of_camera(self.camera())
            self.orbit.setdefault("azimuth", v.azimuth)
            self.orbit.setdefault("tilt", v.tilt)

    def camera(self, size=None):
        """The camera of the dock's current view request (trs_view_camera),
        at the aspect of the view's own images (or of ``size``, w x h)."""
        w, h = size or self.view_size()
        return self.scene.view_camera(pipeline.view_of(self.orbit), w / float(h))

    def view_size(self):
        """The size of one view image: what the widget shows (device pixels),
        never the export size of the dialog (a 4000 x 2500 export must not
        make every orbit step a 4000 x 2500 render)."""
        per = len(self.methods()) if self.params is not None else 1
        ratio = self.devicePixelRatioF() if hasattr(self, "devicePixelRatioF") else 1.0
        vw = int(self.view.width() * ratio)
        vh = int(self.view.height() * ratio)
        if self.stacked():
            vh //= per
        else:
            vw //= per
        return max(16, min(2048, vw)), max(16, min(2048, vh))

    def stacked(self):
        """Side by side: one above the other when that gives each image the
        larger short side (a tall, narrow dock), else left and right."""
        if not self.side_by_side:
            return False
        w, h = self.view.width(), self.view.height()
        return min(w, h / 2.0) > min(w / 2.0, h)

    def view_params(self, preview=False):
        """The export settings with the view's own size and quality."""
        w, h = self.view_size()
        return self.params.copy(width=w, height=h, spp=self.quality, preview=preview,
                                shade="stretch" if self.distortion else "texture")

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
        """The size of the drag preview images: the view's own size divided
        by ``drag_div`` (1 until a drag frame takes longer than the budget)."""
        w, h = self.view_size()
        d = max(1, int(self.drag_div))
        return max(16, w // d), max(16, h // d)

    def render_now(self, preview):
        """Synchronous render of the current camera (the drag preview: render
        option preview=1 at ``preview_size()``, which adapts to the frame
        time; else the view's own size and quality)."""
        size = self.preview_size() if preview else self.view_size()
        cam = self.camera(size)
        p = self.view_params(preview=preview).copy(width=size[0], height=size[1])
        core = 0.0
        for m in self.methods():
            rgba, fid = self._buffers(m, p.width, p.height)
            self.results[m] = pipeline.render(self.scene, p.copy(method=m), camera=cam,
                                              rgba=rgba, fid=fid)
            core += self.results[m].stats.render_ms
        self._show()
        if preview:
            self._adapt_drag(core)

    def _adapt_drag(self, core_ms):
        """The next drag frame's size from this one's core time: smaller at
        once when over ``drag_budget_ms``; larger again after DRAG_GROW_AFTER
        frames in a row for which the larger size (its cost taken as
        proportional to the pixels, an overestimate) stays under it, so that
        a noisy machine does not make the preview flicker between sizes."""
        d = max(1, int(self.drag_div))
        if core_ms > self.drag_budget_ms:
            self._drag_calm = 0
            if d < DRAG_MAX_DIV:
                self.drag_div = d + 1
        elif d > 1 and core_ms * (d / (d - 1.0)) ** 2 < self.drag_budget_ms:
            self._drag_calm += 1
            if self._drag_calm >= DRAG_GROW_AFTER:
                self._drag_calm = 0
                self.drag_div = d - 1
        else:
            self._drag_calm = 0

    def _interrupt_full(self):
        """A drag or pan starts: the full-quality renders still running are
        cancelled (they would take the cores from the preview frames, and
        their image, of an older camera, would replace the preview)."""
        if not self._tasks:
            return
        self._generation += 1
        for t in list(self._tasks):
            try:
                t.cancel()
            except RuntimeError:   # already deleted by the task manager
                pass

    def _buffers(self, method, w, h):
        """The preview's own rgba/fid buffers, reused frame after frame (the
        core renders into them; the shown QImage points at rgba, no copy).
        Background renders get fresh ones."""
        if not self.fast_display:
            return None, None
        key = (method, w, h)
        bufs = self._bufs.get(method)
        if bufs is None or bufs[0] != key:
            bufs = (key, np.zeros((h, w, 4), np.uint8), np.zeros((h, w), np.int64))
            self._bufs[method] = bufs
        return bufs[1], bufs[2]

    def render_full(self):
        """Full-quality render of the view in the background: the newest
        request wins, every older one still running is cancelled."""
        if self.scene is None:
            return None
        self._generation += 1
        gen = self._generation
        if self._last_exag is not None and self.params.exaggeration != self._last_exag:
            # the BVH is rebuilt for a new exaggeration: not while another
            # render reads it; one small render here rebuilds it first
            self._wait_tasks()
            pipeline.render(self.scene, self.params.copy(width=16, height=16, spp=1,
                                                         preview=True), camera=self.camera())
        self._last_exag = self.params.exaggeration
        for old in self._tasks:
            try:
                old.cancel()
            except RuntimeError:   # already deleted by the task manager
                pass
        task = _FullRender(self.scene, self.view_params(), self.camera(), self.methods(),
                           lambda t, ok, gen=gen: self._full_done(t, ok, gen))
        self._busy += 1
        self._task = task
        self._tasks.append(task)
        QgsApplication.taskManager().addTask(task)
        return task

    def _full_done(self, task, ok, gen):
        self._busy -= 1
        if task in self._tasks:
            self._tasks.remove(task)
        self.finished_renders.append((gen, bool(ok)))
        del self.finished_renders[:-50]
        if self._task is task:
            self._task = None
        self._close_orphans()
        if task.error:
            self._say(task.error, Qgis.Critical)
        if ok and gen == self._generation and task.scene is self.scene:
            self.results.update(task.results)
            self._show()

    def _drag(self, dx, dy):
        if self.scene is None:
            return
        self._angles()
        self.orbit["azimuth"] = (self.orbit["azimuth"] - dx * DRAG_DEG_PER_PX) % 360.0
        self.orbit["tilt"] = max(0.0, min(MAX_TILT, self.orbit["tilt"] - dy * TILT_DEG_PER_PX))
        self._interrupt_full()
        self._safe(self.render_now, True)

    def _explicit_orbit(self):
        """Make the view request explicit (azimuth, tilt, distance, target,
        vfov of the current camera) so that moving its target keeps the rest."""
        if not all(k in self.orbit for k in ("azimuth", "tilt", "distance", "target")):
            v = view_of_camera(self.camera())
            self.orbit = {"azimuth": v.azimuth, "tilt": v.tilt, "distance": v.distance,
                          "target": tuple(v.target), "vfov": v.vfov}

    def pan_by(self, dx, dy):
        """Move the view's target so that the ground under the view follows a
        drag of (dx, dy) pixels (right / shift drag, shift + arrows)."""
        self._explicit_orbit()
        cam = self.camera()
        pos, look, up = (np.asarray(cam.pos, float), np.asarray(cam.look, float),
                         np.asarray(cam.up, float))
        fwd = look - pos
        d = float(np.linalg.norm(fwd))
        fwd /= d
        right = np.cross(fwd, up)
        right /= np.linalg.norm(right)
        sup = np.cross(right, fwd)               # screen up
        # their directions on the ground (the target moves in its plane)
        rg = np.array([right[0], right[1], 0.0])
        ug = np.array([sup[0], sup[1], 0.0])
        if np.linalg.norm(ug) < 1e-9:            # horizontal view: up is z
            ug = np.array([fwd[0], fwd[1], 0.0])
        rg /= max(1e-12, np.linalg.norm(rg))
        ug /= max(1e-12, np.linalg.norm(ug))
        per_px = 2.0 * d * math.tan(math.radians(cam.vfov) / 2.0) / max(1, self.view.height())
        # the ground follows the cursor: the target moves the other way
        t = np.asarray(self.orbit["target"], float) - dx * per_px * rg + dy * per_px * ug
        self.orbit["target"] = tuple(float(v) for v in t)

    def _pan(self, dx, dy):
        if self.scene is None:
            return
        self.pan_by(dx, dy)
        self._interrupt_full()
        self._safe(self.render_now, True)

    def _key(self, key, mods):
        if self.scene is None:
            return
        shift = bool(mods & int(Qt.ShiftModifier))
        if key == Qt.Key_Home:
            return self.reset_view()
        if key in (Qt.Key_Plus, Qt.Key_Equal):
            return self._wheel(1.0)
        if key == Qt.Key_Minus:
            return self._wheel(-1.0)
        if shift:
            dx = {Qt.Key_Left: -KEY_PAN_PX, Qt.Key_Right: KEY_PAN_PX}.get(key, 0)
            dy = {Qt.Key_Up: -KEY_PAN_PX, Qt.Key_Down: KEY_PAN_PX}.get(key, 0)
            self.pan_by(dx, dy)
        else:
            self._angles()
            da = {Qt.Key_Left: KEY_ORBIT_DEG, Qt.Key_Right: -KEY_ORBIT_DEG}.get(key, 0.0)
            dt = {Qt.Key_Up: -KEY_ORBIT_DEG, Qt.Key_Down: KEY_ORBIT_DEG}.get(key, 0.0)
            self.orbit["azimuth"] = (self.orbit["azimuth"] + da) % 360.0
            self.orbit["tilt"] = max(0.0, min(MAX_TILT, self.orbit["tilt"] + dt))
        self._safe(self.render_full)

    def _view_resized(self):
        """The view's size changed: the full-quality render at the new size
        (unless a drag is on: its release renders anyway)."""
        if self.scene is None or self.params is None or self.view._press is not None:
            return
        r = self.results.get(self.methods()[0])
        w, h = self.view_size()
        if r is not None and r.rgba is not None and r.rgba.shape[:2] == (h, w):
            return
        if any((t.params.width, t.params.height) == (w, h) for t in self._tasks):
            return      # the render on its way is already at this size
        self._safe(self.render_full)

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
            for t in list(self._tasks):
                try:
                    t.waitForFinished(60000)
                except (AttributeError, RuntimeError):
                    pass
        try:
            for m in self.methods():
                self._ensure_method(m)
        except Exception as exc:
            self._say(str(exc), Qgis.Warning)
            return
        self.update_figures()
        self._safe(self.render_full)

    def _safe(self, fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except Exception as exc:  # show it, no traceback dialog
            self._say(str(exc), Qgis.Warning)

    # -- display ---------------------------------------------------------------------------
    def composed(self):
        """(H, W*k, 3) uint8 of the shown view(s), sky composited."""
        parts = []
        for m in self.methods():
            r = self.results.get(m)
            if r is None or r.rgba is None:
                continue
            if self.fast_display and r.options.composite_sky:
                parts.append(r.rgba[..., :3])    # the core composited the sky
            else:
                parts.append(pipeline.composite_sky(r.rgba, *pipeline.sky_of(r)))
        if not parts:
            return None
        if self.stacked():
            w = min(p.shape[1] for p in parts)
            return np.concatenate([p[:, :w] for p in parts], axis=0)
        h = min(p.shape[0] for p in parts)
        return np.concatenate([p[:h] for p in parts], axis=1)

    def _show(self):
        import time
        t0 = time.perf_counter()
        ms = self.methods()
        r = self.results.get(ms[0])
        if (self.fast_display and len(ms) == 1 and self.highlight is None and r is not None
                and r.rgba is not None and r.options.composite_sky):
            # one view, sky composited by the core (alpha 255): hand its
            # buffer to QImage as it is (no numpy pass, no copy)
            a = r.rgba
            if a.flags.c_contiguous:
                self._shown_buffer = a
                img = QImage(a.data, a.shape[1], a.shape[0], a.strides[0],
                             QImage.Format_RGBA8888)
                self.view.stacked = False
                self.view.set_image(img, [])
                self.frame_ms = {"core": r.stats.render_ms,
                                 "display": 1000.0 * (time.perf_counter() - t0)}
                return
        self._show_composed()
        self.frame_ms = {"core": r.stats.render_ms if r is not None else 0.0,
                         "display": 1000.0 * (time.perf_counter() - t0)}

    def _show_composed(self):
        img = self.composed()
        if img is None:
            return
        if self.highlight is not None:
            ms = self.methods()
            fids = [self.results[m].fid for m in ms if self.results.get(m) is not None]
            if fids and all(f is not None for f in fids):
                if self.stacked():
                    w = min(f.shape[1] for f in fids)
                    mask = np.concatenate([f[:, :w] for f in fids], axis=0) == self.highlight
                else:
                    h = min(f.shape[0] for f in fids)
                    mask = np.concatenate([f[:h] for f in fids], axis=1) == self.highlight
                if mask.shape == img.shape[:2]:
                    img = img.copy()
                    img[mask] = (0.55 * img[mask] + 0.45 * np.array(HIGHLIGHT)).astype(np.uint8)
        labels = [METHOD_LABEL[m] for m in self.methods()] if self.side_by_side else []
        self.view.stacked = self.stacked()
        self.view.set_image(pipeline.to_qimage(img), labels)

    # -- identify ------------------------------------------------------------------------------
    def fid_at(self, x, y):
        """Parcel fid under image pixel (x, y) of the shown image (or -1/-2)."""
        ms = self.methods()
        r0 = self.results.get(ms[0])
        if r0 is None or r0.fid is None:
            return -1
        if self.stacked():
            h = r0.fid.shape[0]
            k = min(len(ms) - 1, y // h)
            r = self.results.get(ms[k])
            return int(r.fid[y - k * h, min(x, r.fid.shape[1] - 1)])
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
        figs = self.parcel_figures(fid)
        for m in pipeline.METHODS:
            d = figs.get(m)
            if d is None or not d.triangles:
                continue
            for what, v in (("L2", d.l2_stretch), ("Linf", d.linf_stretch)):
                r = self.table.rowCount()
                self.table.insertRow(r)
                self.table.setItem(r, 0, QTableWidgetItem(tr("%s stretch (%s)")
                                                          % (what, METHOD_LABEL[m])))
                self.table.setItem(r, 1, QTableWidgetItem(pipeline.fmt_stretch(v)))
                attrs["%s_%s" % (what.lower(), m)] = v
        self.figures_label.setText(self.figures_text(fid))
        self.status.setText(tr("parcel %d of '%s'") % (fid, layer.name()))
        if self.canvas is not None:
            try:
                self.canvas.flashFeatureIds(layer, [fid])   # show it on the map too
            except (AttributeError, RuntimeError, TypeError):
                pass
        return attrs

    # -- save -----------------------------------------------------------------------------------
    # -- print layouts -------------------------------------------------------------------
    LAYOUT_NAME = "terrascene"

    def caption(self):
        """The view's caption: mapping(s) and the scene's figures."""
        figs = self.figures or self.scene_figures()
        parts = []
        for m in self.methods():
            d = figs.get(m)
            txt = METHOD_LABEL[m]
            if d is not None and d.triangles:
                txt += " (L2 stretch %s, Linf %s)" % (pipeline.fmt_stretch(d.l2_stretch),
                                                      pipeline.fmt_stretch(d.linf_stretch))
            parts.append(txt)
        what = tr("distortion of ") if self.distortion else ""
        return tr("terrascene 3D view, %s%s") % (what, "; ".join(parts))

    def add_to_layout(self, layout=None, width_mm=180.0, dpi=None, pos_mm=(15.0, 15.0)):
        """Put the current view into a print ``layout`` (default: the
        project's layout "terrascene", created when missing) as a picture of
        ``width_mm`` at the view's aspect, rendered for the layout's export
        resolution (``dpi``, default the layout's) at the export quality: not
        an upscaled screen grab.  A caption below names the mapping and its
        figures.  Returns (layout, picture, label, (width_px, height_px))."""
        import base64
        from qgis.core import (QgsLayoutItemLabel, QgsLayoutItemPicture, QgsLayoutPoint,
                               QgsLayoutSize, QgsPrintLayout, QgsUnitTypes)
        from qgis.PyQt.QtCore import QBuffer, QByteArray, QIODevice
        if self.scene is None:
            raise OSError(tr("nothing to add: no view yet"))
        prj = QgsProject.instance()
        if layout is None:
            layout = prj.layoutManager().layoutByName(self.LAYOUT_NAME)
            if layout is None:
                layout = QgsPrintLayout(prj)
                layout.initializeDefaults()
                layout.setName(self.LAYOUT_NAME)
                prj.layoutManager().addLayout(layout)
        dpi = float(dpi or layout.renderContext().dpi() or 300.0)
        vw, vh = self.view_size()
        per = len(self.methods())
        if self.stacked():
            aspect = vw / float(vh * per)
        else:
            aspect = vw * per / float(vh)
        height_mm = width_mm / aspect
        wpx = max(16, int(round(width_mm / 25.4 * dpi)))
        hpx = max(16, int(round(height_mm / 25.4 * dpi)))
        one = (wpx // per, hpx) if not self.stacked() else (wpx, hpx // per)
        cam = self.scene.view_camera(pipeline.view_of(self.orbit), one[0] / float(one[1]))
        p = self.params.copy(width=one[0], height=one[1], preview=False,
                             shade="stretch" if self.distortion else "texture")
        parts = []
        for m in self.methods():
            r = pipeline.render(self.scene, p.copy(method=m), camera=cam)
            parts.append(r.rgba[..., :3] if r.options.composite_sky else
                         pipeline.composite_sky(r.rgba, *pipeline.sky_of(r)))
        img = np.concatenate(parts, axis=0 if self.stacked() else 1)
        q = pipeline.to_qimage(img)
        data = QByteArray()
        buf = QBuffer(data)
        buf.open(QIODevice.WriteOnly)
        q.save(buf, "PNG")
        buf.close()
        pic = QgsLayoutItemPicture(layout)
        pic.setId("terrascene view")
        # embedded in the project (base64), no side file to lose
        pic.setPicturePath("base64:" + base64.b64encode(bytes(data)).decode("ascii"),
                           QgsLayoutItemPicture.FormatRaster)
        pic.setResizeMode(QgsLayoutItemPicture.Stretch)
        layout.addLayoutItem(pic)
        # on the export's pixel grid: one image pixel per exported pixel
        mm = 25.4 / dpi
        px0 = (round(pos_mm[0] / mm) * mm, round(pos_mm[1] / mm) * mm)
        pic.attemptMove(QgsLayoutPoint(px0[0], px0[1], QgsUnitTypes.LayoutMillimeters))
        pic.attemptResize(QgsLayoutSize(img.shape[1] * mm, img.shape[0] * mm,
                                        QgsUnitTypes.LayoutMillimeters))
        pos_mm = px0
        label = QgsLayoutItemLabel(layout)
        label.setId("terrascene caption")
        label.setText(self.caption())
        layout.addLayoutItem(label)
        label.attemptMove(QgsLayoutPoint(pos_mm[0], pos_mm[1] + pic.sizeWithUnits().height() + 2,
                                         QgsUnitTypes.LayoutMillimeters))
        label.attemptResize(QgsLayoutSize(width_mm, 12, QgsUnitTypes.LayoutMillimeters))
        self.layout_image = img
        return layout, pic, label, (img.shape[1], img.shape[0])

    def add_to_layout_action(self):
        layout, _pic, _label, size = self.add_to_layout()
        self._say(tr("added the view to the print layout '%s' (%d x %d px at %d dpi)")
                  % (layout.name(), size[0], size[1], layout.renderContext().dpi()),
                  Qgis.Success)
        if self.open_layout is not None:
            # show the result where the user goes on with it (a new user
            # otherwise has to find it under Project > Layouts)
            self.open_layout(layout)
        return layout

    # -- animation ------------------------------------------------------------------------
    def add_keyframe(self):
        """Remember the current view (an explicit request) on the camera path."""
        self._explicit_orbit()
        v = view_of_camera(self.camera())
        key = {"azimuth": v.azimuth, "tilt": v.tilt, "distance": v.distance,
               "target": tuple(v.target), "vfov": v.vfov}
        self.camera_path.append(key)
        n = len(self.camera_path)
        self._say((tr("camera path: 1 view (add another, then Animate path...)") if n == 1 else
                   tr("camera path: %d views") % n), Qgis.Info)
        return key

    def animate(self, gif, frames=36, degrees=360.0, fps=12.0, folder=None, views=None):
        """Start a background orbit of the current view (the view's size and
        quality) to PNG frames in ``folder`` (default: next to ``gif``, in
        "<name>_frames") and the animated GIF ``gif``.  Returns the task."""
        if self.scene is None:
            raise OSError(tr("nothing to animate: no view yet"))
        if os.path.splitext(gif)[1].lower() != ".gif":
            gif += ".gif"
        folder = folder or os.path.splitext(gif)[0] + "_frames"
        os.makedirs(folder, exist_ok=True)
        self._wait_tasks()
        if views is None:
            self._explicit_orbit()
            views = pipeline.orbit_views(self.orbit, frames, degrees)
        w, h = self.view_size() if not self.side_by_side else (self.view.width(),
                                                               self.view.height())
        p = self.view_params().copy(width=w, height=h)
        task = _AnimationTask(self.scene, p, views, folder, gif, fps, self._animation_done)
        self._busy += 1
        self._anim = task
        QgsApplication.taskManager().addTask(task)
        # say so (as the main render does): else nothing but the status
        # bar's small progress bar shows that the click did something
        self._say(tr("rendering the animation in the background: %d frames of %d x %d "
                     "to %s") % (len(views), w, h, gif), Qgis.Info)
        return task

    def _animation_done(self, task, ok):
        self._busy -= 1
        self._anim = None
        self._close_orphans()
        self.last_animation = (task.gif, list(task.paths), bool(ok), task.cancelled)
        if task.error:
            self._say(task.error, Qgis.Critical)
        elif task.cancelled:
            self._say(tr("animation cancelled (%d frames written in %s)")
                      % (len(task.paths), task.folder), Qgis.Info)
        elif ok:
            self._say(tr("wrote the orbit animation %s (%d frames in %s)")
                      % (task.gif, len(task.paths), task.folder), Qgis.Success)

    def animate_path(self, gif, frames_per_segment=24, fps=12.0, folder=None):
        """Animate the saved camera path (at least 2 views) to ``gif``."""
        views = pipeline.path_views(self.camera_path, frames_per_segment)
        return self.animate(gif, fps=fps, folder=folder, views=views)

    def animate_path_dialog(self):
        if len(self.camera_path) < 2:
            raise OSError(tr("the camera path has %d view(s): add at least 2 with 'Add view "
                             "to camera path'") % len(self.camera_path))
        start = os.path.join(os.path.dirname(self.save_start_path()), "terrascene_path.gif")
        path, _f = QFileDialog.getSaveFileName(self, tr("Camera path animation"), start,
                                               tr("Animated GIF (*.gif)"))
        return self.animate_path(path) if path else None

    def animate_dialog(self):
        start = os.path.join(os.path.dirname(self.save_start_path()), "terrascene_orbit.gif")
        path, _f = QFileDialog.getSaveFileName(self, tr("Orbit animation"), start,
                                               tr("Animated GIF (*.gif)"))
        if path:
            return self.animate(path)
        return None

    def _say(self, text, level=Qgis.Info):
        """A result or an error for the user: the message bar when the plugin
        gave one (``notify``), else the status line; always the log."""
        QgsMessageLog.logMessage(text, "terrascene",
                                 Qgis.Info if level in (Qgis.Info, Qgis.Success) else level)
        if self.notify is not None:
            self.notify(text, level)
        else:
            self.status.setText(text)

    def save_image(self, path):
        """Write the shown view; a name without a known suffix gets ".png".
        Returns the path written (raises OSError)."""
        img = self.composed()
        if img is None:
            raise OSError("nothing rendered yet")
        if os.path.splitext(path)[1].lower() not in pipeline.IMAGE_FORMATS:
            path += ".png"
        out = pipeline.save_image(img, path)
        self.save_folder = os.path.dirname(os.path.abspath(out))
        QgsSettings().setValue("terrascene/save_folder", self.save_folder)
        return out

    def save_start_path(self):
        """Where the save dialog opens: the folder of the last save, else the
        project's folder, else the home folder (never the process's cwd)."""
        d = self.save_folder or QgsSettings().value("terrascene/save_folder", "", type=str)
        if not d or not os.path.isdir(d):
            d = QgsProject.instance().homePath() or ""
        if not d or not os.path.isdir(d):
            d = os.path.expanduser("~")
        return os.path.join(d, "terrascene.png")

    def save_dialog(self):
        """Save image...: the current camera rendered at the export size and
        quality of the dialog (not the view's own size), in the background;
        the result or the error goes to the message bar.  Returns the task
        (None when nothing was started)."""
        path, _f = QFileDialog.getSaveFileName(
            self, tr("Save the view"), self.save_start_path(),
            tr("PNG (*.png);;JPEG (*.jpg *.jpeg);;TIFF (*.tif *.tiff)"))
        if not path:
            return None
        try:
            return self.save_export(path)
        except OSError as exc:
            self._say(str(exc), Qgis.Critical)
            return None

    def save_export(self, path):
        """Start the export-size render of the current view to ``path`` (a
        bare name gets .png); raises OSError for a bad name or folder."""
        if self.scene is None:
            raise OSError(tr("nothing rendered yet"))
        if os.path.splitext(path)[1].lower() not in pipeline.IMAGE_FORMATS:
            path += ".png"
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(d):
            raise OSError("cannot write '%s': folder %s does not exist" % (path, d))
        p = self.params.copy(preview=False, shade="stretch" if self.distortion else "texture")
        cam = self.scene.view_camera(pipeline.view_of(self.orbit), p.width / float(p.height))
        stacked = self.stacked()

        def done(task, ok, path=path, stacked=stacked):
            self._busy -= 1
            self._close_orphans()
            if task.error:
                self._say(task.error, Qgis.Critical)
                return
            if not ok:
                self._say(tr("saving %s cancelled") % path, Qgis.Info)
                return
            parts = [task.results[m].rgba[..., :3] if task.results[m].options.composite_sky
                     else pipeline.composite_sky(task.results[m].rgba,
                                                 *pipeline.sky_of(task.results[m]))
                     for m in task.methods]
            img = np.concatenate(parts, axis=0 if stacked else 1)
            try:
                out = pipeline.save_image(img, path)
            except OSError as exc:
                self._say(str(exc), Qgis.Critical)
                return
            self.save_folder = os.path.dirname(os.path.abspath(out))
            QgsSettings().setValue("terrascene/save_folder", self.save_folder)
            self.last_saved = out
            self._say(tr("saved the view to %s (%d x %d)") % (out, img.shape[1], img.shape[0]),
                      Qgis.Success)
        task = _FullRender(self.scene, p, cam, self.methods(), done)
        self._busy += 1
        self._save_task = task
        QgsApplication.taskManager().addTask(task)
        return task

    # -- scene files (the library's trs_scene_save / trs_scene_load) ----------------------------
    SCENE_FILTER = "terrascene scene file (*.gpkg)"

    def save_scene_file(self, path):
        """Save the dock's scene as a scene file (``Scene.save``), the file
        ``terrascene render --scene`` and :meth:`open_scene_file` read; the
        parcel layer's file (when it is one) and the texture images are
        recorded, so that opening it later says when they changed."""
        if self.scene is None:
            raise OSError("nothing to save yet")
        lyr = QgsProject.instance().mapLayer(self.layer_id) if self.layer_id else None
        src = lyr.source().split("|")[0] if lyr is not None else ""
        recs = [("parcels", src)] if src and os.path.isfile(src) else []
        inputs = getattr(self, "scene_inputs", None)
        if inputs is not None:  # the elevation and texture table files too, when they are files
            for e in inputs.elevation:
                if getattr(e, "source", "") and ("elevation", e.source) not in recs:
                    recs.append(("elevation", e.source))
            tfile = getattr(inputs.textures, "file", "")
            if tfile and (os.path.exists(tfile) or os.path.exists(tfile.rsplit(":", 1)[0])):  # PATH[:LAYER]
                recs.append(("textures", tfile))
        try:
            self.scene.save(path, inputs=recs)
        except Exception as exc:  # the bindings' TerrasceneError: show its message
            raise OSError(str(exc)) from None
        return path

    def open_scene_file(self, path, params=None, stale_ok=False):
        """Show the scene file ``path`` (``Scene.load``: nothing rebuilt; an
        input changed since it was saved is an OSError naming it, unless
        ``stale_ok``: then the scene as saved, with a warning in the log) with
        ``params`` (default: the dock's options, the default view)."""
        ts = _ts()
        try:
            scene = ts.Scene.load(path, check=ts.Scene.CHECK_WARN if stale_ok else ts.Scene.CHECK_INPUTS)
        except Exception as exc:
            raise OSError(str(exc)) from None
        if params is None:
            params = self.params.copy(camera=None) if self.params is not None else pipeline.RenderParams()
        try:
            results = {params.method: pipeline.render(scene, params)}
        except Exception as exc:
            scene.close()
            raise OSError(str(exc)) from None
        self.set_result(scene, results, params, None)
        return scene

    def save_scene_file_dialog(self):
        start = os.path.join(os.path.dirname(self.save_start_path()), "terrascene_scene.gpkg")
        path, _f = QFileDialog.getSaveFileName(self, tr("Save scene file"), start, tr(self.SCENE_FILTER))
        if not path:
            return
        if not path.lower().endswith(".gpkg"):
            path += ".gpkg"
        try:
            self.save_scene_file(path)
            self.save_folder = os.path.dirname(os.path.abspath(path))
            QgsSettings().setValue("terrascene/save_folder", self.save_folder)
            self._say(tr("saved %s") % path, Qgis.Success)
        except OSError as exc:
            self._say(str(exc), Qgis.Critical)

    def open_scene_file_dialog(self):
        start = os.path.dirname(self.save_start_path())
        path, _f = QFileDialog.getOpenFileName(self, tr("Open scene file"), start, tr(self.SCENE_FILTER))
        if not path:
            return
        try:
            try:
                self.open_scene_file(path)
            except OSError as exc:  # inputs changed since (a moved project folder too): ask
                if "out of date" not in str(exc) or QMessageBox.question(
                        self, tr("Open scene file"),
                        tr("%s\n\nOpen the scene as it was saved?") % exc) != QMessageBox.Yes:
                    raise
                self.open_scene_file(path, stale_ok=True)
            self._say(tr("opened %s") % path, Qgis.Success)
        except OSError as exc:
            self._say(str(exc), Qgis.Critical)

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
        """Export 3D scene...: opens where Save image... would (the last
        folder written, else the project's, never the process's cwd)."""
        filters = ";;".join(tr(f) for _k, f in self.EXPORT_FILTERS)
        start = os.path.join(os.path.dirname(self.save_start_path()), "terrascene.glb")
        path, chosen = QFileDialog.getSaveFileName(self, tr("Export 3D scene"), start, filters)
        if not path:
            return
        fmt = next((k for k, f in self.EXPORT_FILTERS if tr(f) == chosen), "glb")
        ext = {"glb": ".glb", "gltf": ".gltf", "obj": ".obj"}.get(fmt)
        if ext and not path.lower().endswith(ext):
            path += ext
        try:
            self.export_scene(path, fmt)
            self.save_folder = os.path.dirname(os.path.abspath(path))
            QgsSettings().setValue("terrascene/save_folder", self.save_folder)
            self._say(tr("exported %s") % path, Qgis.Success)
        except OSError as exc:
            self._say(str(exc), Qgis.Critical)
