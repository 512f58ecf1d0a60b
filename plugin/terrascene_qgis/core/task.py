"""QgsTask that builds and renders a scene off the main thread.

The layer data is copied into :class:`SceneInputs` on the main thread
before the task starts; ``run()`` touches no layer or project.  Progress
goes to the task manager, cancel (``QgsTask.cancel``) reaches the core
through the progress callback's return value.  ``finished()`` runs on the
main thread and hands the outcome to ``on_done(task)``.
"""
import traceback

from qgis.core import Qgis, QgsMessageLog, QgsTask

from ..bindings import terrascene as _ts
from . import pipeline

LOG_TAG = "terrascene"


class RenderTask(QgsTask):
    """Build the scene and render it (both mappings when side-by-side).

    Attributes after ``finished``: ``scene`` (kept for orbiting; owned by
    whoever takes it), ``results`` ({method: RenderResult}), ``selection``,
    ``error`` (message for the user, or None), ``cancelled``.
    """

    def __init__(self, inputs, params, methods=("flatten",), on_done=None,
                 description="terrascene: 3D textured view"):
        super().__init__(description, QgsTask.CanCancel)
        self.inputs, self.params = inputs, params
        self.methods = list(dict.fromkeys([params.method] + list(methods)))
        self.on_done = on_done
        self.scene = None
        self.results = {}
        self.selection = None
        self.error = None
        self.cancelled = False
        self.warnings = []

    def _progress(self, fraction, _stage=""):
        self.setProgress(100.0 * max(0.0, min(1.0, fraction)))
        return not self.isCanceled()

    def run(self):
        try:
            ts = _ts()
        except ImportError as exc:   # BindingsUnavailable: the library did not load
            self.error = str(exc)
            return False
        try:
            self.scene = pipeline.new_scene(self.inputs)
            # one bar for building and rendering, split by the library's cost model
            b = pipeline.build_share(self.scene, self.methods, self.params, len(self.methods))
            self.scene.run(self.methods, progress=pipeline.Stage(self._progress, 0, b),
                           unused_type=self.inputs.unused_type,
                           flatten={"scale": self.params.scale,
                                    "metres_per_repeat": self.params.metres_per_repeat})
            self.selection = self.scene.selection()
            span = (1.0 - b) / len(self.methods)
            for k, m in enumerate(self.methods):
                p = self.params.copy(method=m)
                self.results[m] = pipeline.render(
                    self.scene, p, progress=pipeline.Stage(self._progress, b + k * span,
                                                           b + (k + 1) * span))
            self.warnings = ts.take_warnings()
            if self.isCanceled():
                self.cancelled = True
            else:
                return True
        except ts.CancelledError:
            self.cancelled = True
        except ts.TerrasceneError as exc:
            self.error = str(exc)
        except Exception as exc:  # a bug: keep the traceback in the log, not in a dialog
            self.error = "terrascene: unexpected error: %s" % exc
            QgsMessageLog.logMessage(traceback.format_exc(), LOG_TAG, Qgis.Critical)
        if self.scene is not None:
            self.scene.close()
            self.scene = None
        # a user's cancel is not a failure: QGIS reports a task that returns
        # False as "Task failed"; on_done gets ok=False and cancelled=True
        return self.cancelled and not self.error

    def finished(self, ok):
        if not ok and not self.error:
            self.cancelled = True
        ok = bool(ok) and not self.cancelled and self.scene is not None
        if self.error:
            QgsMessageLog.logMessage(self.error, LOG_TAG, Qgis.Critical)
        for w in self.warnings:
            QgsMessageLog.logMessage(w, LOG_TAG, Qgis.Warning)
        if self.on_done is not None:
            try:
                self.on_done(self, ok)
            except Exception:
                QgsMessageLog.logMessage(traceback.format_exc(), LOG_TAG, Qgis.Critical)
        if not ok and self.scene is not None:
            self.scene.close()
            self.scene = None

    def cancel(self):
        self.cancelled = True
        super().cancel()
