"""terrascene:animation - an orbit of the scene rendered to numbered PNG
frames and an animated GIF (written by the library), with progress and cancel.

Takes the render algorithm's inputs and settings (camera parameters give the
first frame; the library frames the rest), plus FRAMES, DEGREES and FPS.
"""
import os
import tempfile

from qgis.core import (QgsProcessingException, QgsProcessingParameterFileDestination,
                       QgsProcessingParameterFolderDestination, QgsProcessingParameterNumber)

from ..core import pipeline
from . import common
from .alg_render import RenderAlgorithm
from .common import tr


class AnimationAlgorithm(RenderAlgorithm):
    RENDER_OUTPUTS = False
    def name(self):
        return "animation"

    def displayName(self):  # noqa: N802
        return tr("Render an orbit animation")

    def shortHelpString(self):  # noqa: N802
        return tr("Renders FRAMES views orbiting the scene by DEGREES (360 = a full turn) "
                  "about the view of the camera parameters (default: the framed default "
                  "view), as numbered PNG frames in FRAMES_FOLDER and an animated GIF "
                  "(OUTPUT, looping, FPS frames a second).")

    def createInstance(self):  # noqa: N802
        return AnimationAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        super().initAlgorithm(config)        # the render's inputs, not its outputs
        num = QgsProcessingParameterNumber
        self.addParameter(num("FRAMES", tr("Frames"), num.Integer, 36, False, 2, 3600))
        self.addParameter(num("DEGREES", tr("Orbit (degrees)"), num.Double, 360.0, False,
                              -3600.0, 3600.0))
        self.addParameter(num("FPS", tr("Frames per second"), num.Double, 12.0, False, 0.5,
                              60.0))
        self.addParameter(QgsProcessingParameterFolderDestination(
            "FRAMES_FOLDER", tr("Frames folder (PNG)"), None, True))
        self.addParameter(QgsProcessingParameterFileDestination(
            "OUTPUT", tr("Animated GIF"), tr("GIF (*.gif)")))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        out = parameters.get("OUTPUT")
        if isinstance(out, str) and out and os.path.splitext(out)[1].lower() != ".gif":
            return False, "OUTPUT: '%s': the animation is a .gif file" % out
        return super().checkParameterValues(parameters, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        params = self._params(parameters, context)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        if not out or os.path.splitext(out)[1].lower() != ".gif":
            raise QgsProcessingException("OUTPUT: '%s': the animation is a .gif file" % out)
        folder = self.parameterAsString(parameters, "FRAMES_FOLDER", context) or ""
        if not folder:
            folder = tempfile.mkdtemp(prefix="terrascene-frames-")
        os.makedirs(folder, exist_ok=True)
        n = self.parameterAsInt(parameters, "FRAMES", context)
        deg = self.parameterAsDouble(parameters, "DEGREES", context)
        fps = self.parameterAsDouble(parameters, "FPS", context)

        def progress(fraction, stage=""):
            feedback.setProgress(100.0 * fraction)
            return not feedback.isCanceled()

        scene = None
        try:
            scene = pipeline.new_scene(self._inputs)
            b = pipeline.build_share(scene, [params.method], params, n)
            scene.run([params.method], progress=pipeline.Stage(progress, 0.0, b),
                      unused_type=self._inputs.unused_type,
                      flatten={"scale": params.scale,
                               "metres_per_repeat": params.metres_per_repeat})
            cam = pipeline.camera_for(scene, params)
            v = scene.view_from_camera(cam)
            start = {"azimuth": v.azimuth, "tilt": v.tilt, "distance": v.distance,
                     "target": tuple(v.target), "vfov": v.vfov}
            paths = pipeline.render_frames(scene, params, pipeline.orbit_views(start, n, deg),
                                           folder, pipeline.Stage(progress, b, 0.97))
            pipeline.write_gif(paths, out, fps)
            feedback.setProgress(100.0)
            feedback.pushInfo(tr("%d frames in %s; GIF %s") % (len(paths), folder, out))
        except ts.CancelledError:
            raise QgsProcessingException(tr("cancelled"))
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        except OSError as exc:
            raise QgsProcessingException(str(exc))
        finally:
            if scene is not None:
                scene.close()
        self._results = {"OUTPUT": out, "FRAMES_FOLDER": folder}
        return dict(self._results)

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        return dict(self._results)   # no write-back here
