"""terrascene:export - the textured scene as glTF 2.0 (GLB / .gltf), a
textured OBJ + MTL, or a web page (a folder), through the library's one
export format table (``Scene.export`` -> ``trs_scene_export``).

Inputs as terrascene:render (the layers are read in prepareAlgorithm on the
main thread, by the same code); the scene is built and exported in
processAlgorithm (arrays only).
"""
import os

from qgis.core import (QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingParameterBoolean,
                       QgsProcessingParameterFileDestination, QgsProcessingParameterNumber)

from ..core import pipeline
from . import common
from .alg_render import METHODS, SCALES, RenderAlgorithm
from .common import tr

#: FORMAT values (static strings) -> the library's format names
FORMATS = ["glb", "gltf", "obj", "web"]
EXTENSIONS = {"glb": ".glb", "gltf": ".gltf", "obj": ".obj"}


class ExportAlgorithm(QgsProcessingAlgorithm):
    def __init__(self):
        super().__init__()
        self._inputs = None
        self._layer = None
        self._write = False
        self._prepare_error = None

    def name(self):
        return "export"

    def displayName(self):  # noqa: N802
        return tr("Export 3D scene (glTF, OBJ, web page)")

    def shortHelpString(self):  # noqa: N802
        return tr("Builds the scene as terrascene:render does and exports it: GLB (glTF 2.0 "
                  "binary, textures embedded), glTF (JSON + .bin + images beside it), textured "
                  "OBJ + MTL (images copied beside it) or a web page (OUTPUT is a folder: "
                  "index.html + scene.glb + a three.js viewer, no network needed). glTF: a node "
                  "per parcel 'parcel_<fid>', node 'outside', extras with the fid, vegetation, "
                  "areas and stretch per parcel and the working CRS (WKT, EPSG), local origin "
                  "and axes (x east, y up, z south) on the asset.")

    def createInstance(self):  # noqa: N802
        return ExportAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_elevation_params(self)
        common.add_texture_param(self)
        num = QgsProcessingParameterNumber
        common.add_enum_param(self, "METHOD", tr("Texture mapping"), METHODS, "flatten")
        common.add_enum_param(self, "TEXTURE_SCALE", tr("Texture scale"), SCALES, "fit")
        self.addParameter(num("METRES_PER_REPEAT", tr("Metres per texture repeat (metric)"),
                              num.Double, 25.0, True, 0.01))
        self.addParameter(num("EXAGGERATION", tr("Vertical exaggeration (baked into the model)"),
                              num.Double, 1.0, True, 0.01, 1000.0))
        self.addParameter(QgsProcessingParameterBoolean(
            "BOTH_MAPPINGS", tr("Also export the other mapping (glTF TEXCOORD_1, the web "
                                "page's toggle)"), True, True))
        self.addParameter(QgsProcessingParameterBoolean(
            "OUTSIDE", tr("Include the land outside the parcels"), True, True))
        common.add_enum_param(self, "FORMAT", tr("Format"), FORMATS, "glb")
        self.addParameter(QgsProcessingParameterFileDestination(
            "OUTPUT", tr("Output file (a folder for the web page)"),
            tr("glTF binary (*.glb);;glTF (*.gltf);;Wavefront OBJ (*.obj);;All files (*)")))

    # -- main thread: read the layers (the same code as terrascene:render) ---------------
    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self._prepare_error = None
        try:
            RenderAlgorithm._read_layers(self, parameters, context)
        except QgsProcessingException as exc:
            self._prepare_error = str(exc)
        return True

    # -- any thread: arrays only -----------------------------------------------------------
    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        fmt = self.parameterAsEnumString(parameters, "FORMAT", context) or "glb"
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        if not out:
            raise QgsProcessingException("OUTPUT: no output given")
        if fmt != "web" and os.path.splitext(out)[1].lower() != EXTENSIONS[fmt]:
            raise QgsProcessingException("OUTPUT: '%s': the %s format needs a %s file"
                                         % (out, fmt, EXTENSIONS[fmt]))
        if fmt == "web" and os.path.splitext(out)[1].lower() in (".glb", ".gltf", ".obj", ".html"):
            out = os.path.splitext(out)[0]  # QGIS adds an extension to destinations
        method = self.parameterAsEnumString(parameters, "METHOD", context) or "flatten"
        scale = self.parameterAsEnumString(parameters, "TEXTURE_SCALE", context) or "fit"
        both = self.parameterAsBool(parameters, "BOTH_MAPPINGS", context)
        methods = [method] + ([m for m in METHODS if m != method] if both and fmt != "obj" else [])

        def progress(fraction, stage=""):
            feedback.setProgress(100.0 * fraction)
            return not feedback.isCanceled()

        scene = None
        try:
            scene = pipeline.new_scene(self._inputs)
            scene.run(methods, progress=pipeline.Stage(progress, 0.0, 0.9),
                      unused_type=self._inputs.unused_type, prepare=False,
                      flatten={"scale": scale,
                               "metres_per_repeat": self.parameterAsDouble(
                                   parameters, "METRES_PER_REPEAT", context) or 25.0})
            scene.export(out, format=fmt, method=method, both_mappings=both,
                         exaggeration=self.parameterAsDouble(parameters, "EXAGGERATION",
                                                             context) or 1.0,
                         outside=self.parameterAsBool(parameters, "OUTSIDE", context),
                         progress=pipeline.Stage(progress, 0.9, 1.0))
            info = scene.info()
            feedback.pushInfo("exported %d parcels, %d triangles as %s to %s"
                              % (info.parcels, info.tin_triangles, fmt, out))
            for w in ts.take_warnings():
                feedback.pushWarning(w) if hasattr(feedback, "pushWarning") else \
                    feedback.pushInfo(w)
        except ts.CancelledError:
            raise QgsProcessingException(tr("terrascene: cancelled"))
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        except OSError as exc:
            raise QgsProcessingException(str(exc))
        finally:
            if scene is not None:
                scene.close()
        return {"OUTPUT": out}
