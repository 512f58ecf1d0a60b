"""terrascene:tin and terrascene:flatten - the CLI's `tin` and `flatten`
stages as Processing algorithms (models, batch, qgis_process).

Layers are read in prepareAlgorithm (main thread); the library runs in
processAlgorithm on arrays only; the outputs are feature sinks:

- tin: the constrained TIN as PolygonZ triangles in the working CRS, fields
  ``parcel_fid`` (the parcel's feature id, -1 = land outside the parcels)
  and ``parcel`` (its input index, -1 outside).
- flatten: a metrics table, one row per parcel and mapping: ``parcel_fid``,
  ``method``, ``l2_stretch``, ``linf_stretch``, ``angle_distortion``,
  ``area_distortion``, ``surface_area`` (m^2), ``flipped``, ``triangles``
  (trs_scene_get_distortion); the scene's L2 / Linf as numeric outputs.
"""
from qgis.core import (QgsCoordinateReferenceSystem, QgsFeature, QgsFeatureSink, QgsField,
                       QgsFields, QgsGeometry, QgsLineString, QgsPoint, QgsPolygon,
                       QgsProcessing, QgsProcessingAlgorithm, QgsProcessingException,
                       QgsProcessingOutputNumber,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterNumber,
                       QgsWkbTypes)
from qgis.PyQt.QtCore import QVariant

from ..core import pipeline
from . import common
from .alg_render import enum_name
from .common import tr

FLATTEN_METHODS = ["flatten", "projection", "both"]
SCALES = ["fit", "metric"]


class _StageAlgorithm(QgsProcessingAlgorithm):
    def __init__(self):
        super().__init__()
        self._inputs = None
        self._prepare_error = None

    def checkParameterValues(self, parameters, context):  # noqa: N802
        fixed = dict(parameters)
        for name, options in self.ENUMS.items():
            try:
                v = enum_name(parameters.get(name), options, name)
            except QgsProcessingException as exc:
                return False, str(exc)
            if v is not None:
                fixed[name] = v
        return super().checkParameterValues(fixed, context)

    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self._prepare_error = None
        try:
            _layer, parcels = common.parcels(self, parameters, context)
            elevation = common.elevation(self, parameters, context)
            self._inputs = pipeline.SceneInputs(parcels, elevation, None)
        except QgsProcessingException as exc:
            self._prepare_error = str(exc)
        return True

    def _scene(self):
        """A scene with the parcels and elevation (no textures)."""
        ts = common.bindings()
        s = ts.Scene(working_crs=self._inputs.working_crs)
        try:
            p = self._inputs.parcels
            s.add_parcels(p.wkb, p.fid, p.veg_names, p.areas, crs=p.crs)
            for e in self._inputs.elevation:
                e.add_to(s)
        except BaseException:
            s.close()
            raise
        return s

    @staticmethod
    def _progress(feedback, lo=0.0, hi=1.0):
        def progress(fraction, stage=""):
            feedback.setProgress(100.0 * (lo + (hi - lo) * fraction))
            return not feedback.isCanceled()
        return progress


def _tin_params(alg):
    num = QgsProcessingParameterNumber
    alg.addParameter(num("MAX_EDGE", tr("Longest triangle edge (m, 0 = no limit)"),
                         num.Double, 0.0, True, 0.0))
    alg.addParameter(num("DEM_TOLERANCE", tr("DEM triangulation: vertical error (m, 0 = "
                                             "the library's default)"), num.Double, 0.0,
                         True, 0.0))


def _tin_options(alg, parameters, context):
    opts = {}
    me = alg.parameterAsDouble(parameters, "MAX_EDGE", context)
    if me and me > 0:
        opts["max_edge"] = me
    dt = alg.parameterAsDouble(parameters, "DEM_TOLERANCE", context)
    if dt and dt > 0:
        opts["dem_tolerance"] = dt
    return opts


class TinAlgorithm(_StageAlgorithm):
    ENUMS = {}

    def name(self):
        return "tin"

    def displayName(self):  # noqa: N802
        return tr("Build the constrained TIN")

    def shortHelpString(self):  # noqa: N802
        return tr("Triangulates the elevation (points, a DEM or a TIN) with the parcel "
                  "boundaries as constraints, as `terrascene tin` does. Output: one PolygonZ "
                  "triangle per feature in the working CRS, with the parcel's feature id "
                  "(parcel_fid, -1 outside the parcels) and input index (parcel).")

    def createInstance(self):  # noqa: N802
        return TinAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_elevation_params(self)
        _tin_params(self)
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", tr("TIN triangles"), QgsProcessing.TypeVectorPolygon))
        self.addOutput(QgsProcessingOutputNumber("TRIANGLES", tr("Triangles")))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        fields = QgsFields()
        fields.append(QgsField("parcel_fid", QVariant.LongLong))
        fields.append(QgsField("parcel", QVariant.Int))
        scene = None
        try:
            scene = self._scene()
            scene.build_tin(progress=self._progress(feedback, 0.0, 0.8),
                            **_tin_options(self, parameters, context))
            info = scene.info()
            crs = QgsCoordinateReferenceSystem(info.crs) if info.crs else \
                QgsCoordinateReferenceSystem()
            sink, dest = self.parameterAsSink(parameters, "OUTPUT", context, fields,
                                              QgsWkbTypes.PolygonZ, crs)
            if sink is None:
                raise QgsProcessingException(tr("OUTPUT: the TIN layer could not be created"))
            tin = scene.tin(copy=True)
            ox, oy, oz = tin.origin
            xyz = tin.xyz + (ox, oy, oz)
            n = tin.triangles
            for t in range(n):
                if t % 4096 == 0:
                    if feedback.isCanceled():
                        break
                    feedback.setProgress(80.0 + 20.0 * t / max(1, n))
                a, b, c = (xyz[k] for k in tin.tris[t])
                ring = QgsLineString([QgsPoint(*a), QgsPoint(*b), QgsPoint(*c), QgsPoint(*a)])
                poly = QgsPolygon()
                poly.setExteriorRing(ring)
                f = QgsFeature(fields)
                f.setGeometry(QgsGeometry(poly))
                # -1 outside the parcels, as documented (the core's
                # TRS_FID_OUTSIDE is -2)
                fid = int(tin.tri_fid[t])
                f.setAttributes([fid if fid >= 0 else -1, int(tin.tri_parcel[t])])
                sink.addFeature(f, QgsFeatureSink.FastInsert)
            for w in ts.take_warnings():
                feedback.pushInfo(w)
        except ts.CancelledError:
            raise QgsProcessingException(tr("cancelled"))
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        finally:
            if scene is not None:
                scene.close()
        return {"OUTPUT": dest, "TRIANGLES": n}


class FlattenAlgorithm(_StageAlgorithm):
    ENUMS = {"METHOD": FLATTEN_METHODS, "TEXTURE_SCALE": SCALES}

    def name(self):
        return "flatten"

    def displayName(self):  # noqa: N802
        return tr("Flatten the parcels (distortion metrics)")

    def shortHelpString(self):  # noqa: N802
        return tr("Builds the TIN and maps each parcel to the texture plane by surface "
                  "flattening (geodesic distances, MDS, ARAP) or top-down projection, as "
                  "`terrascene flatten` does. Output: a table with one row per parcel and "
                  "mapping: parcel_fid, method, l2_stretch and linf_stretch (1 = no "
                  "stretch), angle_distortion, area_distortion, surface_area (m2), flipped, "
                  "triangles; the scene's L2 and Linf stretch as numbers. METHOD takes a "
                  "name or its number (both = 2).")

    def createInstance(self):  # noqa: N802
        return FlattenAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_elevation_params(self)
        _tin_params(self)
        common.add_enum_param(self, "METHOD", tr("Mapping"), FLATTEN_METHODS, "flatten")
        common.add_enum_param(self, "TEXTURE_SCALE", tr("Texture scale"), SCALES, "fit")
        num = QgsProcessingParameterNumber
        self.addParameter(num("METRES_PER_REPEAT", tr("Metres per texture repeat (metric)"),
                              num.Double, 25.0, True, 0.01))
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", tr("Distortion metrics"), QgsProcessing.TypeVector))
        for m in ("flatten", "projection"):
            self.addOutput(QgsProcessingOutputNumber("L2_%s" % m.upper(),
                                                     tr("Scene L2 stretch (%s)") % m))
            self.addOutput(QgsProcessingOutputNumber("LINF_%s" % m.upper(),
                                                     tr("Scene Linf stretch (%s)") % m))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        which = enum_name(parameters.get("METHOD"), FLATTEN_METHODS, "METHOD") or "flatten"
        methods = ["flatten", "projection"] if which == "both" else [which]
        scale = enum_name(parameters.get("TEXTURE_SCALE"), SCALES, "TEXTURE_SCALE") or "fit"
        mpr = self.parameterAsDouble(parameters, "METRES_PER_REPEAT", context) or 25.0
        fields = QgsFields()
        fields.append(QgsField("parcel_fid", QVariant.LongLong))
        fields.append(QgsField("method", QVariant.String))
        for name in ("l2_stretch", "linf_stretch", "angle_distortion", "area_distortion",
                     "surface_area"):
            fields.append(QgsField(name, QVariant.Double))
        fields.append(QgsField("flipped", QVariant.Int))
        fields.append(QgsField("triangles", QVariant.Int))
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context, fields,
                                          QgsWkbTypes.NoGeometry, QgsCoordinateReferenceSystem())
        if sink is None:
            raise QgsProcessingException(tr("OUTPUT: the metrics table could not be created"))
        results = {"OUTPUT": dest}
        scene = None
        try:
            scene = self._scene()
            scene.build_tin(progress=self._progress(feedback, 0.0, 0.3),
                            **_tin_options(self, parameters, context))
            span = 0.7 / len(methods)
            for k, m in enumerate(methods):
                scene.flatten(method=m, scale=scale, metres_per_repeat=mpr,
                              progress=self._progress(feedback, 0.3 + k * span,
                                                      0.3 + (k + 1) * span))
            n = scene.info().parcels
            for m in methods:
                for i in range(n):
                    d = scene.distortion(m, parcel=i)
                    f = QgsFeature(fields)
                    f.setAttributes([scene.parcel_fid(i), m, d.l2_stretch, d.linf_stretch,
                                     d.angle_distortion, d.area_distortion, d.surface_area,
                                     int(d.flipped), int(d.triangles)])
                    sink.addFeature(f, QgsFeatureSink.FastInsert)
                d = scene.distortion(m)
                results["L2_%s" % m.upper()] = d.l2_stretch
                results["LINF_%s" % m.upper()] = d.linf_stretch
                feedback.pushInfo(tr("%s: scene L2 stretch %s, Linf %s") % (
                    m, pipeline.fmt_stretch(d.l2_stretch), pipeline.fmt_stretch(d.linf_stretch)))
            for w in ts.take_warnings():
                feedback.pushInfo(w)
        except ts.CancelledError:
            raise QgsProcessingException(tr("cancelled"))
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        finally:
            if scene is not None:
                scene.close()
        return results
