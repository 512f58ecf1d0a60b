"""The plugin object: actions, menu, layer context menu, provider, dock.

initGui() and unload() mirror each other action for action.
"""
import json
import os

from qgis.core import Qgis, QgsApplication, QgsMapLayerType, QgsProject, QgsWkbTypes
from qgis.PyQt.QtCore import QCoreApplication, Qt
from qgis.PyQt.QtGui import QIcon
from qgis.PyQt.QtWidgets import QAction

from .processing.provider import TerrasceneProvider

ICON = os.path.join(os.path.dirname(os.path.abspath(__file__)), "icon.png")
MENU = "&terrascene"
#: the project entry (scope, key) holding the plugin's state as JSON
PROJECT_SCOPE, PROJECT_KEY = "terrascene", "state"


def tr(text):
    return QCoreApplication.translate("terrascene", text)


PREFIX = "terrascene:"


def strip_prefix(text):
    """``text`` without leading "terrascene:" prefixes (the bar's title says it)."""
    text = str(text).strip()
    while text.lower().startswith(PREFIX):
        text = text[len(PREFIX):].lstrip()
    return text


def summary(text, limit=160):
    """One readable line of a long message: its first line up to the first
    "; " (the library's warnings put the cause first, the details after)."""
    line = (strip_prefix(text).splitlines() or [""])[0]
    cut = line.find("; ")
    if cut > 0:
        line = line[:cut]
    return line if len(line) <= limit else line[:limit - 3].rstrip() + "..."


def _is_polygon(layer):
    return (layer is not None and layer.type() == QgsMapLayerType.VectorLayer
            and layer.geometryType() == QgsWkbTypes.PolygonGeometry)


class TerrascenePlugin:
    """terrascene plugin (``iface`` is None under qgis_process)."""

    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        self.action = None
        self.layer_action = None
        self.toolbar = None
        self.dialog = None
        self.dock = None
        self.tasks = []
        self._layers_hooked = False

    # -- Processing -------------------------------------------------------------
    def initProcessing(self):  # noqa: N802 - QGIS API
        if self.provider is None:
            self.provider = TerrasceneProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    # -- GUI --------------------------------------------------------------------
    def initGui(self):  # noqa: N802
        self.initProcessing()
        mw = self.iface.mainWindow()
        icon = QIcon(ICON)
        self.action = QAction(icon, tr("3D textured view..."), mw)
        self.action.setObjectName("terrasceneOpenDialog")
        self.action.setToolTip(tr("terrascene: render a textured 3D view of a parcel layer"))
        self.action.triggered.connect(self._open_from_toolbar)
        self.toolbar = self.iface.addToolBar("terrascene")
        self.toolbar.setObjectName("TerrasceneToolbar")
        self.toolbar.addAction(self.action)
        self.iface.addPluginToMenu(MENU, self.action)

        self.layer_action = QAction(icon, tr("3D textured view..."), mw)
        self.layer_action.setObjectName("terrasceneLayerContextAction")
        self.layer_action.triggered.connect(self._open_from_layer_menu)
        self.iface.addCustomActionForLayerType(self.layer_action, "",
                                               QgsMapLayerType.VectorLayer, False)
        for layer in QgsProject.instance().mapLayers().values():
            self._hook_layer(layer)
        QgsProject.instance().layersAdded.connect(self._layers_added)
        QgsProject.instance().writeProject.connect(self._write_project)
        QgsProject.instance().readProject.connect(self._read_project)
        QgsProject.instance().cleared.connect(self._project_cleared)
        self._layers_hooked = True
        self.restored = None
        self._read_project()

    def unload(self):
        if self._layers_hooked:
            for sig, slot in ((QgsProject.instance().layersAdded, self._layers_added),
                              (QgsProject.instance().writeProject, self._write_project),
                              (QgsProject.instance().readProject, self._read_project),
                              (QgsProject.instance().cleared, self._project_cleared)):
                try:
                    sig.disconnect(slot)
                except (TypeError, RuntimeError):
                    pass
            self._layers_hooked = False
        if self.layer_action is not None:
            self.iface.removeCustomActionForLayerType(self.layer_action)
            self.layer_action.deleteLater()
            self.layer_action = None
        if self.action is not None:
            self.iface.removePluginMenu(MENU, self.action)
            if self.toolbar is not None:
                self.toolbar.removeAction(self.action)
            self.action.deleteLater()
            self.action = None
        if self.toolbar is not None:
            self.iface.mainWindow().removeToolBar(self.toolbar)
            self.toolbar.deleteLater()
            self.toolbar = None
        for t in list(self.tasks):
            try:
                t.cancel()
            except RuntimeError:
                pass
        self.tasks = []
        if self.dialog is not None:
            self.dialog.close()
            self.dialog.deleteLater()
            self.dialog = None
        if self.dock is not None:
            self.iface.removeDockWidget(self.dock)
            self.dock.release()
            self.dock.deleteLater()
            self.dock = None
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None

    # -- saved with the project ----------------------------------------------------
    def project_state(self):
        """What the .qgz keeps: the dialog's inputs and settings, the dock's
        view (its view request and the resolved camera) and view settings."""
        st = {"version": 1}
        if self.dialog is not None:
            st["dialog"] = self.dialog.state()
        elif self.restored and self.restored.get("dialog"):
            st["dialog"] = self.restored["dialog"]
        d = self.dock
        if d is not None and d.scene is not None:
            cam = d.camera()
            st["view"] = {k: (list(v) if isinstance(v, (tuple, list)) else v)
                          for k, v in (d.orbit or {}).items()}
            st["camera"] = {"pos": list(cam.pos), "look": list(cam.look), "up": list(cam.up),
                            "vfov": cam.vfov}
            st["dock"] = {"quality": d.quality, "distortion": d.distortion,
                          "side_by_side": d.side_by_side, "method": d.params.method,
                          "exaggeration": d.params.exaggeration,
                          "sun_azimuth": d.params.sun_azimuth,
                          "sun_altitude": d.params.sun_altitude,
                          "shadows": d.params.shadows, "outlines": d.params.outlines,
                          "camera_path": [{k: (list(v) if isinstance(v, tuple) else v)
                                           for k, v in key.items()}
                                          for key in d.camera_path]}
        elif self.restored:
            for k in ("view", "camera", "dock"):
                if k in self.restored:
                    st[k] = self.restored[k]
        return st

    def _write_project(self, *_):
        try:
            QgsProject.instance().writeEntry(PROJECT_SCOPE, PROJECT_KEY,
                                             json.dumps(self.project_state()))
        except Exception as exc:  # never break the project's save
            self._message(tr("could not store the 3D view in the project: %s") % exc,
                          Qgis.Warning, 8)

    def _project_cleared(self):
        """A new or another project (File > New, Open): nothing of the old
        one's view stays: the dock's scene is closed and the dock hidden (it
        showed the old farm, identify named layers no longer loaded, and the
        next save wrote the old camera into the new project)."""
        self.restored = None
        if self.dock is not None:
            self.dock.release()
            self.dock.clear_view()
            self.dock.hide()

    def _read_project(self, *_):
        text, ok = QgsProject.instance().readEntry(PROJECT_SCOPE, PROJECT_KEY, "")
        self.restored = None
        if ok and text:
            try:
                self.restored = json.loads(text)
            except ValueError:
                self.restored = None
        if self.restored and self.dialog is not None and self.restored.get("dialog"):
            self.dialog.apply_state(self.restored["dialog"])

    def _hook_layer(self, layer):
        if self.layer_action is not None and _is_polygon(layer):
            self.iface.addCustomActionForLayer(self.layer_action, layer)

    def _layers_added(self, layers):
        for layer in layers:
            self._hook_layer(layer)

    # -- dialog -------------------------------------------------------------------
    def _open_from_toolbar(self):
        layer = self.iface.activeLayer()
        self.open_dialog(layer if _is_polygon(layer) else None)

    def _open_from_layer_menu(self):
        view = self.iface.layerTreeView()
        layer = view.currentLayer() if view is not None else None
        self.open_dialog(layer or self.iface.activeLayer())

    def open_dialog(self, layer=None):
        """Show the dialog, prefilled with ``layer`` when it is a polygon layer."""
        from .gui.dialog import TerrasceneDialog
        if self.dialog is None:
            self.dialog = TerrasceneDialog(self.iface.mainWindow())
            self.dialog.accepted.connect(self._dialog_accepted)
        self.dialog.prefill(layer if _is_polygon(layer) else None)
        st = self.restored or {}
        if st.get("dialog") and (layer is None or layer.id() == st["dialog"].get("parcels")):
            # the project's inputs and settings (reopened project: same view)
            self.dialog.apply_state(st["dialog"])
        self.dialog.show()
        self.dialog.raise_()
        self.dialog.activateWindow()
        return self.dialog

    def _message(self, text, level=Qgis.Info, duration=6, details=None):
        """A message in the bar, titled "terrascene" once: a text that already
        starts with "terrascene:" loses that prefix; a multi-line text (or one
        with ``details``) shows its first line and a "Details" button with
        the whole text."""
        if self.iface is None:
            return None
        text = strip_prefix(text)
        lines = [ln for ln in text.splitlines() if ln.strip()] or [""]
        if details is None and len(lines) > 1:
            details = text
        if details is None:
            self.iface.messageBar().pushMessage("terrascene", text, level, duration)
            return None
        return self._push_details(lines[0], details, level, duration)

    def _push_details(self, first, details, level, duration):
        from qgis.gui import QgsMessageBarItem
        from qgis.PyQt.QtWidgets import QMessageBox, QPushButton
        button = QPushButton(tr("Details"))
        button.setObjectName("terrasceneDetails")
        mw = self.iface.mainWindow()

        def show():
            box = QMessageBox(QMessageBox.Information if level <= Qgis.Info else
                              QMessageBox.Warning, "terrascene", first, QMessageBox.Close, mw)
            box.setObjectName("terrasceneDetailsBox")
            box.setDetailedText(details)
            box.setInformativeText(details if len(details) < 2000 else details[:2000] + "...")
            box.setAttribute(Qt.WA_DeleteOnClose)
            box.show()
            self._details_box = box
        button.clicked.connect(show)
        item = QgsMessageBarItem("terrascene", first, button, level, duration)
        item.setObjectName("terrasceneMessage")
        item.details = details
        item.button = button
        # the item does not take the button (its widget argument is not
        # /Transfer/): once the caller dropped the item's Python wrapper, the
        # garbage collector deleted the button, and in the desktop the bar
        # showed the first line with no Details button.  The item owns it now.
        from qgis.PyQt import sip
        sip.transferto(button, item)
        self.iface.messageBar().pushItem(item)
        return item

    def _dialog_accepted(self):
        from .core.adapters import InputProblem
        job = getattr(self.dialog, "job", None)   # the dialog validated it before closing
        if job is not None:
            self.dialog.job = None
            self.run_job(job)
            return
        try:
            job = self.dialog.collect()
        except InputProblem as exc:
            self._message(str(exc), Qgis.Warning, 10)
            return
        except Exception as exc:  # bindings missing and the like: no traceback for the user
            self._message(str(exc), Qgis.Critical, 10)
            return
        self.run_job(job)

    def run_job(self, job):
        """Start a RenderTask for a dialog job (dict from TerrasceneDialog.collect)."""
        from .core.task import RenderTask
        st = self.restored or {}
        if st.get("camera") and job["params"].camera is None and \
                st.get("dialog", {}).get("parcels") == job.get("layer_id"):
            # the project's saved view: its camera, exactly
            job["params"] = job["params"].copy(camera=dict(st["camera"]))
            job["dock"] = st.get("dock")
        methods = ["flatten", "projection"] if job["side_by_side"] else [job["params"].method]
        task = RenderTask(job["inputs"], job["params"], methods,
                          on_done=lambda t, ok, job=job: self._task_done(t, ok, job))
        self.tasks.append(task)
        QgsApplication.taskManager().addTask(task)
        self._message(tr("rendering %d parcels in the background...")
                      % len(job["inputs"].parcels), Qgis.Info, 3)
        return task

    def _layer_of(self, job):
        """The job's parcel layer if it is still in the project, else None."""
        lid = job.get("layer_id")
        if lid is None:
            lyr = job.get("layer")
            try:
                lid = lyr.id() if lyr is not None else None
            except RuntimeError:   # the C++ layer is gone
                return None
        return QgsProject.instance().mapLayer(lid) if lid else None

    def _task_done(self, task, ok, job):
        if task in self.tasks:
            self.tasks.remove(task)
        if not ok:
            if task.error:
                self._message(task.error, Qgis.Critical, 15)
            else:
                self._message(tr("rendering cancelled; no layer was changed"), Qgis.Info, 5)
            return
        layer = self._layer_of(job)
        if layer is None:
            # removed while the task ran: no half-updated dock, no write
            if task.scene is not None:
                task.scene.close()
                task.scene = None
            self._message(tr("the parcel layer '%s' was removed during the run; the view "
                             "was not shown and nothing was written")
                          % job.get("layer_name", "?"), Qgis.Warning, 12)
            return
        job = dict(job, layer=layer)
        self.show_result(task, job)
        if task.warnings:
            n = len(task.warnings)
            first = summary(task.warnings[0])
            self._message(first if n == 1 else tr("%d warnings: %s ...") % (n, first),
                          Qgis.Warning, 15, details="\n".join(task.warnings))
        if job["write_back"]:
            from .core import pipeline, writeback
            try:
                name = writeback.write_edit_buffer(layer, pipeline.texture_values(task.selection))
                self._message(tr("%s set for %d parcels of '%s' (in the edit buffer: save the "
                                 "layer edits to keep them)") % (name, len(task.selection),
                                                                 layer.name()),
                              Qgis.Success, 8)
            except (writeback.WriteBackError, RuntimeError) as exc:
                self._message(str(exc), Qgis.Warning, 12)

    def _open_layout(self, layout):
        try:
            self.iface.openLayoutDesigner(layout)
        except (AttributeError, RuntimeError, TypeError):
            pass

    def show_result(self, task, job):
        from .gui.dock import ResultDock
        if self.dock is None:
            self.dock = ResultDock(self.iface.mainWindow())
            self.dock.setObjectName("TerrasceneResultDock")
            self.dock.canvas = self.iface.mapCanvas()
            self.dock.notify = lambda text, level: self._message(text, level, 8)
            self.dock.open_layout = self._open_layout
            self.iface.addDockWidget(Qt.RightDockWidgetArea, self.dock)
            mw = self.iface.mainWindow()
            try:
                mw.resizeDocks([self.dock], [max(480, int(mw.width() * 0.45))], Qt.Horizontal)
            except (AttributeError, TypeError):
                pass
        self.dock.set_result(task.scene, task.results, job["params"], job["layer"],
                             side_by_side=job["side_by_side"], inputs=job.get("inputs"))
        task.scene = None  # the dock owns it now
        ds = job.get("dock")
        if ds:
            self.dock.camera_path = [dict(k) for k in ds.get("camera_path") or []]
            self.dock.apply_settings(quality=ds.get("quality"), distortion=ds.get("distortion"))
        self.dock.show()
        self.dock.raise_()
