"""terrascene:render - textured 3D view of the parcels to an image file.

Layer data is read in prepareAlgorithm (main thread), the scene is built and
rendered in processAlgorithm (may be a worker thread: arrays only), and the
optional Texture_image write-back happens in postProcessAlgorithm (main
thread) only when WRITE_TEXTURE_FIELD is true.
"""
import os

from qgis.core import (QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingParameterBoolean,
                       QgsProcessingParameterFileDestination,
                       QgsProcessingParameterNumber, QgsProcessingParameterRasterDestination,
                       QgsProcessingParameterString)

from ..core import adapters, pipeline, writeback
from . import common
from .common import tr

METHODS = ["flatten", "projection"]
SCALES = ["fit", "metric"]
SHADES = ["texture", "stretch"]


def _xyz(text, name):
    if text is None or str(text).strip() == "":
        return None
    try:
        v = [float(t) for t in str(text).replace(";", ",").split(",")]
    except ValueError:
        raise QgsProcessingException("%s: '%s' is not x,y,z" % (name, text)) from None
    if len(v) != 3:
        raise QgsProcessingException("%s: '%s' is not x,y,z" % (name, text))
    return v


ENUMS = {"METHOD": METHODS, "TEXTURE_SCALE": SCALES, "SHADE": SHADES}


def enum_name(value, options, name):
    """An enum parameter's value as its option name: the name itself or its
    index (QGIS's help for enums says numbers are accepted: 1 = options[1]).
    None/"" -> None; anything else raises QgsProcessingException."""
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return None
    if isinstance(value, (list, tuple)) and len(value) == 1:
        value = value[0]
    if isinstance(value, bool):
        value = str(value)
    if isinstance(value, (int, float)) and float(value).is_integer():
        value = int(value)
    text = str(value).strip()
    if text in options:
        return text
    try:
        k = int(text)
    except ValueError:
        k = None
    if k is not None and 0 <= k < len(options):
        return options[k]
    raise QgsProcessingException("%s: '%s' is not one of %s (or their numbers 0-%d)"
                                 % (name, value, ", ".join(options), len(options) - 1))


class RenderAlgorithm(QgsProcessingAlgorithm):
    def __init__(self):
        super().__init__()
        self._inputs = None
        self._layer = None
        self._results = {}
        self._selection = None
        self._write = False
        self._prepare_error = None

    def name(self):
        return "render"

    def displayName(self):  # noqa: N802
        return tr("Render textured 3D view")

    def shortHelpString(self):  # noqa: N802
        return tr("Builds a constrained TIN of the elevation with the parcel boundaries, "
                  "gives each parcel the texture of its dominant vegetation, maps it by "
                  "surface flattening (or top-down projection) and ray-casts the view to an "
                  "image file. Camera parameters are optional: by default the view frames "
                  "the whole scene. The parcel layer is only changed when "
                  "WRITE_TEXTURE_FIELD is true.")

    def createInstance(self):  # noqa: N802
        return RenderAlgorithm()

    #: the render's own outputs (an algorithm built on these inputs may leave them out)
    RENDER_OUTPUTS = True

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_elevation_params(self)
        common.add_texture_param(self)
        num = QgsProcessingParameterNumber
        self.addParameter(num("WIDTH", tr("Image width (pixels)"), num.Integer, 1280, True, 16,
                              16384))
        self.addParameter(num("HEIGHT", tr("Image height (pixels)"), num.Integer, 800, True,
                              16, 16384))
        common.add_enum_param(self, "METHOD", tr("Texture mapping"), METHODS, "flatten")
        common.add_enum_param(self, "TEXTURE_SCALE", tr("Texture scale"), SCALES, "fit")
        self.addParameter(num("METRES_PER_REPEAT", tr("Metres per texture repeat (metric)"),
                              num.Double, 25.0, True, 0.01))
        self.addParameter(num("SPP", tr("Samples per pixel (1, 4, 9, 16)"), num.Integer, 4,
                              True, 1, 16))
        self.addParameter(num("CAMERA_AZIMUTH", tr("Camera azimuth (deg from north, "
                                                   "target to camera)"), num.Double, None,
                              True))
        self.addParameter(num("CAMERA_TILT", tr("Camera tilt (0 top-down, 90 horizontal)"),
                              num.Double, None, True, 0.0, 90.0))
        self.addParameter(num("CAMERA_DISTANCE", tr("Camera distance (m)"), num.Double, None,
                              True, 0.0))
        self.addParameter(QgsProcessingParameterString(
            "CAMERA_TARGET", tr("Camera target x,y,z (working CRS)"), None, False, True))
        self.addParameter(QgsProcessingParameterString(
            "CAMERA_POS", tr("Camera position x,y,z (with CAMERA_LOOK; overrides the orbit)"),
            None, False, True))
        self.addParameter(QgsProcessingParameterString(
            "CAMERA_LOOK", tr("Camera look-at point x,y,z"), None, False, True))
        self.addParameter(num("VFOV", tr("Vertical field of view (deg)"), num.Double, 45.0,
                              True, 1.0, 170.0))
        self.addParameter(num("SUN_AZIMUTH", tr("Sun azimuth (deg)"), num.Double, 315.0, True))
        self.addParameter(num("SUN_ALTITUDE", tr("Sun altitude (deg)"), num.Double, 45.0, True,
                              0.0, 90.0))
        self.addParameter(num("EXAGGERATION", tr("Vertical exaggeration"), num.Double, 1.0,
                              True, 0.01))
        self.addParameter(QgsProcessingParameterBoolean("SHADOWS", tr("Cast shadows"), False,
                                                        True))
        common.add_enum_param(self, "SHADE", tr("Shading: the textures, or the heat map of the "
                                                "mapping's L2 stretch (as render --shade stretch)"),
                              SHADES, "texture")
        self.addParameter(QgsProcessingParameterBoolean("OUTLINES", tr("Draw parcel outlines"),
                                                        False, True))
        if not self.RENDER_OUTPUTS:
            return
        self.addParameter(QgsProcessingParameterBoolean(
            "WRITE_TEXTURE_FIELD", tr("Write Texture_image to the parcel layer"), False, True))
        self.addParameter(QgsProcessingParameterFileDestination(
            "OUTPUT", tr("Rendered image"), tr("Images (*.png *.jpg *.jpeg *.tif *.tiff)")))
        self.addParameter(QgsProcessingParameterRasterDestination(
            "ORTHO_OUTPUT", tr("Orthographic top-down GeoTIFF"), None, True, False))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        """Enums by name or number (METHOD=1 is projection); the rest as QGIS
        checks it."""
        fixed = dict(parameters)
        for name, options in ENUMS.items():
            try:
                v = enum_name(parameters.get(name), options, name)
            except QgsProcessingException as exc:
                return False, str(exc)
            if v is not None:
                fixed[name] = v
        ok, msg = common.check_textures(parameters)
        if not ok:
            return False, msg
        return super().checkParameterValues(fixed, context)

    # -- main thread: read the layers ------------------------------------------------
    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        # an exception here would reach the user only as "There were errors
        # executing the algorithm": keep it for processAlgorithm to raise
        self._prepare_error = None
        try:
            self._read_layers(parameters, context)
        except QgsProcessingException as exc:
            self._prepare_error = str(exc)
        return True

    def _read_layers(self, parameters, context):
        layer, parcels = common.parcels(self, parameters, context)
        elevation = common.elevation(self, parameters, context)
        table = common.textures(self, parameters, context)
        unused = self.parameterAsString(parameters, "UNUSED_TYPE", context) or "unused"
        self._inputs = pipeline.SceneInputs(parcels, elevation, table, unused_type=unused)
        self._layer = layer
        self._write = self.parameterAsBool(parameters, "WRITE_TEXTURE_FIELD", context)
        if self._write:
            # checked before the work: QGIS 3.22 reports an exception of
            # postProcessAlgorithm but still returns the run as a success
            name = adapters.texture_field_name(layer)
            why = writeback.read_only_reason(layer, layer.fields().indexOf(name) < 0)
            if why:
                raise QgsProcessingException("WRITE_TEXTURE_FIELD: %s; nothing was written"
                                             % why)

    def _params(self, parameters, context):
        g = self.parameterAsDouble
        w = self.parameterAsInt(parameters, "WIDTH", context) or 1280
        h = self.parameterAsInt(parameters, "HEIGHT", context) or 800
        method = enum_name(parameters.get("METHOD"), METHODS, "METHOD") or "flatten"
        scale = enum_name(parameters.get("TEXTURE_SCALE"), SCALES, "TEXTURE_SCALE") or "fit"
        spp = self.parameterAsInt(parameters, "SPP", context) or 4
        if spp not in (1, 4, 9, 16):
            raise QgsProcessingException("SPP: %d is not one of 1, 4, 9, 16" % spp)
        cam = None
        pos = _xyz(self.parameterAsString(parameters, "CAMERA_POS", context), "CAMERA_POS")
        look = _xyz(self.parameterAsString(parameters, "CAMERA_LOOK", context), "CAMERA_LOOK")
        vfov = g(parameters, "VFOV", context)
        if pos is not None or look is not None:
            if pos is None or look is None:
                raise QgsProcessingException("CAMERA_POS and CAMERA_LOOK go together")
            cam = {"pos": pos, "look": look, "vfov": vfov}
        else:
            # a view request of what was given; the library frames the rest
            orbit = {}
            for key, pname in (("azimuth", "CAMERA_AZIMUTH"), ("tilt", "CAMERA_TILT"),
                               ("distance", "CAMERA_DISTANCE")):
                if parameters.get(pname) not in (None, ""):
                    orbit[key] = g(parameters, pname, context)
            target = _xyz(self.parameterAsString(parameters, "CAMERA_TARGET", context),
                          "CAMERA_TARGET")
            if target is not None:
                orbit["target"] = target
            if vfov is not None and vfov != 45.0:
                orbit["vfov"] = vfov
            cam = orbit or None
        return pipeline.RenderParams(
            width=w, height=h, method=method, scale=scale, spp=spp,
            metres_per_repeat=g(parameters, "METRES_PER_REPEAT", context) or 25.0,
            sun_azimuth=g(parameters, "SUN_AZIMUTH", context),
            sun_altitude=g(parameters, "SUN_ALTITUDE", context),
            exaggeration=g(parameters, "EXAGGERATION", context) or 1.0,
            shadows=self.parameterAsBool(parameters, "SHADOWS", context),
            outlines=self.parameterAsBool(parameters, "OUTLINES", context), camera=cam,
            shade=enum_name(parameters.get("SHADE"), SHADES, "SHADE") or "texture")

    # -- any thread: arrays only ---------------------------------------------------------
    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        params = self._params(parameters, context)
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        ortho = self.parameterAsOutputLayer(parameters, "ORTHO_OUTPUT", context)
        if not out:
            raise QgsProcessingException("OUTPUT: no image file given")
        if os.path.splitext(out)[1].lower() not in pipeline.IMAGE_FORMATS:
            raise QgsProcessingException("OUTPUT: '%s': use .png, .jpg or .tif" % out)

        def progress(fraction, stage=""):
            feedback.setProgress(100.0 * fraction)
            return not feedback.isCanceled()

        scene = None
        try:
            scene = pipeline.new_scene(self._inputs)
            # one bar: building, the render, the ortho render, by the core's cost model
            b = pipeline.build_share(scene, [params.method], params, 2 if ortho else 1)
            r = b + (1.0 - b) / (2 if ortho else 1)
            scene.run([params.method], progress=pipeline.Stage(progress, 0.0, b),
                      unused_type=self._inputs.unused_type,
                      flatten={"scale": params.scale,
                               "metres_per_repeat": params.metres_per_repeat})
            res = pipeline.render(scene, params, progress=pipeline.Stage(progress, b, r))
            rgb = pipeline.composite_sky(res.rgba, *pipeline.sky_of(res))
            pipeline.save_image(rgb, out)
            if ortho:
                pipeline.write_ortho_geotiff(scene, params, ortho,
                                             pipeline.Stage(progress, r, 1.0))
            self._selection = scene.selection()
            cam = res.camera
            feedback.pushInfo("camera pos %s look %s vfov %.1f; %d triangles, render %.0f ms"
                              % (tuple(round(v, 2) for v in cam.pos),
                                 tuple(round(v, 2) for v in cam.look), cam.vfov,
                                 res.stats.triangles, res.stats.render_ms))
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
        self._results = {"OUTPUT": out}
        if ortho:
            self._results["ORTHO_OUTPUT"] = ortho
        return dict(self._results)

    # -- main thread: optional write-back -----------------------------------------------
    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        if self._write and self._selection is not None:
            try:
                name = writeback.write_provider(self._layer,
                                                pipeline.texture_values(self._selection))
                feedback.pushInfo(tr("wrote %s for %d parcels") % (name, len(self._selection)))
            except writeback.WriteBackError as exc:
                raise QgsProcessingException(str(exc))
        return dict(self._results)
