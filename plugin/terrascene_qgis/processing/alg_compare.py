"""terrascene:compare - flattening vs. top-down projection per parcel, the
library's comparison stage (``Scene.compare()`` -> ``trs_compare_run``) as a
Processing algorithm (models, batch, qgis_process).

Inputs: the scene inputs of terrascene:render (parcels, vegetation fields,
elevation points / DEM / TIN, texture table; read in prepareAlgorithm on the
main thread by the same code), the tie tolerance and the TIN-artefact
margin.  processAlgorithm builds the TIN, computes both mappings and
compares them (arrays only).  Outputs:

- OUTPUT: a table without geometry (WITH_GEOMETRY: the parcels' polygons
  in the layer's CRS), one row per parcel (input order):
  ``parcel_fid``, ``flatten_l2``, ``flatten_linf``, ``projection_l2``,
  ``projection_linf``, ``l2_winner``, ``linf_winner`` ("flatten",
  "projection", "tie"), ``artefact`` (1: its TIN has triangles steeper than
  the source data, reported apart), ``steep_triangles``, ``mean_slope_deg``,
  ``max_slope_deg``, ``surface_area`` (m^2), ``triangles``.
- SUMMARY: a JSON file, the library's summary: ``parcels``,
  ``artefact_parcels``, ``source_max_slope_deg``, ``l2_verdict`` /
  ``linf_verdict``, ``l2_stretch`` / ``linf_stretch`` as ``{"flatten": x,
  "projection": y}`` (the clean parcels' totals), ``all`` / ``clean`` /
  ``artefact`` figures per method, the per-parcel tallies, the flagged
  parcels' fids.
"""
import json
import math
import os

from qgis.core import (QgsCoordinateReferenceSystem, QgsFeature, QgsFeatureRequest,
                       QgsFeatureSink, QgsField, QgsFields, QgsGeometry, QgsProcessingAlgorithm,
                       QgsProcessingException, QgsProcessingParameterBoolean,
                       QgsProcessingParameterFeatureSink, QgsProcessingParameterFileDestination,
                       QgsProcessingParameterNumber, QgsWkbTypes)
from qgis.PyQt.QtCore import QVariant

from ..core import pipeline
from . import common
from .alg_render import RenderAlgorithm
from .common import tr

#: OUTPUT's columns: name -> QVariant type (documented above; add, never rename)
COLUMNS = [("parcel_fid", QVariant.LongLong), ("flatten_l2", QVariant.Double),
           ("flatten_linf", QVariant.Double), ("projection_l2", QVariant.Double),
           ("projection_linf", QVariant.Double), ("l2_winner", QVariant.String),
           ("linf_winner", QVariant.String), ("artefact", QVariant.Int),
           ("steep_triangles", QVariant.Int), ("mean_slope_deg", QVariant.Double),
           ("max_slope_deg", QVariant.Double), ("surface_area", QVariant.Double),
           ("triangles", QVariant.Int)]


def _num(v):
    """JSON-safe number: NaN / inf become null."""
    v = float(v)
    return v if math.isfinite(v) else None


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "l2_stretch"):  # a Distortion
        return {k: _jsonable(v) for k, v in vars(obj).items()}
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    try:
        return _num(obj)
    except (TypeError, ValueError):
        return str(obj)


def summary_dict(cmp):
    """The JSON SUMMARY of a bindings Comparison."""
    s = _jsonable(cmp.summary())
    out = {"l2_stretch": {m: s["clean"][m]["total"]["l2_stretch"]
                          for m in ("flatten", "projection")},
           "linf_stretch": {m: s["clean"][m]["total"]["linf_stretch"]
                            for m in ("flatten", "projection")}}
    out.update(s)
    out["artefact_fids"] = [int(p["fid"]) for p in cmp.parcels() if p["artefact"]]
    return out


class CompareAlgorithm(QgsProcessingAlgorithm):
    def __init__(self):
        super().__init__()
        self._inputs = None
        self._layer = None
        self._write = False
        self._prepare_error = None
        self._geoms = None
        self._geom_type = QgsWkbTypes.NoGeometry
        self._crs = QgsCoordinateReferenceSystem()

    def name(self):
        return "compare"

    def displayName(self):  # noqa: N802
        return tr("Compare flattening and projection (per parcel)")

    def shortHelpString(self):  # noqa: N802
        return tr("Builds the scene as terrascene:render does, computes both texture mappings "
                  "(surface flattening and top-down projection) and compares their texture "
                  "stretch per parcel (the library's comparison, as `terrascene compare`): a "
                  "table with each parcel's L2 / Linf stretch for both methods, the winners, "
                  "the TIN-artefact flag (triangles steeper than the source data: reported "
                  "apart), slopes; and a JSON summary (verdicts, totals over the clean "
                  "parcels, medians, area-weighted means, per-parcel tallies).")

    def createInstance(self):  # noqa: N802
        return CompareAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_elevation_params(self)
        common.add_texture_param(self)
        num = QgsProcessingParameterNumber
        self.addParameter(num("TIE_TOLERANCE", tr("Relative tie tolerance of two figures"),
                              num.Double, 1e-7, True, 0.0, 0.999999))
        self.addParameter(num("STEEP_MARGIN", tr("TIN-artefact margin over the source data's "
                                                 "steepest facet (degrees)"),
                              num.Double, 1.0, True, 0.0, 90.0))
        self.addParameter(QgsProcessingParameterBoolean(
            "WITH_GEOMETRY", tr("Give the table the parcels' polygons (to map the winners)"),
            False, True))
        self.addParameter(QgsProcessingParameterFeatureSink(
            "OUTPUT", tr("Per-parcel comparison")))
        self.addParameter(QgsProcessingParameterFileDestination(
            "SUMMARY", tr("Summary (JSON)"), tr("JSON (*.json)")))

    # -- main thread: read the layers (the same code as terrascene:render) ---------------
    def prepareAlgorithm(self, parameters, context, feedback):  # noqa: N802
        self._prepare_error = None
        self._geoms = None
        self._geom_type = QgsWkbTypes.NoGeometry
        self._crs = QgsCoordinateReferenceSystem()
        try:
            RenderAlgorithm._read_layers(self, parameters, context)
            if self.parameterAsBool(parameters, "WITH_GEOMETRY", context):
                # copies of the parcels' polygons (the worker thread reads no layer)
                layer = self._layer
                fids = [int(f) for f in self._inputs.parcels.fid]
                req = QgsFeatureRequest().setFilterFids(fids)
                self._geoms = {f.id(): QgsGeometry(f.geometry()) for f in layer.getFeatures(req)}
                self._geom_type = layer.wkbType()
                self._crs = layer.crs()
        except QgsProcessingException as exc:
            self._prepare_error = str(exc)
        return True

    # -- any thread: arrays only -----------------------------------------------------------
    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        if self._prepare_error:
            raise QgsProcessingException(self._prepare_error)
        ts = common.bindings()
        summary_path = self.parameterAsFileOutput(parameters, "SUMMARY", context)
        tie = self.parameterAsDouble(parameters, "TIE_TOLERANCE", context)
        margin = self.parameterAsDouble(parameters, "STEEP_MARGIN", context)
        fields = QgsFields()
        for name, typ in COLUMNS:
            fields.append(QgsField(name, typ))
        sink, dest = self.parameterAsSink(parameters, "OUTPUT", context, fields,
                                          self._geom_type, self._crs)
        if sink is None:
            raise QgsProcessingException("OUTPUT: the table could not be created")

        def progress(fraction, stage=""):
            feedback.setProgress(100.0 * fraction)
            return not feedback.isCanceled()

        scene = cmp = None
        try:
            scene = pipeline.new_scene(self._inputs)
            scene.run(("flatten", "projection"), progress=pipeline.Stage(progress, 0.0, 0.95),
                      unused_type=self._inputs.unused_type, prepare=False)
            cmp = scene.compare(tie_tolerance=tie, steep_margin_deg=margin)
            for p in cmp.parcels():
                f = QgsFeature(fields)
                if self._geoms is not None and int(p["fid"]) in self._geoms:
                    f.setGeometry(self._geoms[int(p["fid"])])
                f.setAttributes([int(p["fid"]), _num(p["flatten"].l2_stretch),
                                 _num(p["flatten"].linf_stretch),
                                 _num(p["projection"].l2_stretch),
                                 _num(p["projection"].linf_stretch), p["l2_winner"],
                                 p["linf_winner"], 1 if p["artefact"] else 0,
                                 int(p["steep_triangles"]), _num(p["mean_slope_deg"]),
                                 _num(p["max_slope_deg"]), _num(p["surface_area"]),
                                 int(p["triangles"])])
                sink.addFeature(f, QgsFeatureSink.FastInsert)
            summ = summary_dict(cmp)
            if summary_path:
                d = os.path.dirname(summary_path)
                if d:
                    os.makedirs(d, exist_ok=True)
                # whole or not at all: a temporary file beside it, flushed
                # to disk, renamed over it; removed if anything fails
                tmp = summary_path + ".tmp"
                try:
                    with open(tmp, "w", encoding="utf-8") as fh:
                        json.dump(summ, fh, indent=2)
                        fh.write("\n")
                        fh.flush()
                        os.fsync(fh.fileno())
                    os.replace(tmp, summary_path)
                except BaseException:
                    try:
                        os.unlink(tmp)
                    except OSError:
                        pass
                    raise
            feedback.setProgress(100.0)
            feedback.pushInfo("compared %d parcels (%d flagged as TIN artefacts): L2 stretch "
                              "flatten %.6f, projection %.6f; L2 verdict %s"
                              % (summ["parcels"], summ["artefact_parcels"],
                                 summ["l2_stretch"]["flatten"] or float("nan"),
                                 summ["l2_stretch"]["projection"] or float("nan"),
                                 summ["l2_verdict"]))
            for w in ts.take_warnings():
                feedback.pushWarning(w) if hasattr(feedback, "pushWarning") else \
                    feedback.pushInfo(w)
        except ts.CancelledError:
            raise QgsProcessingException(tr("terrascene: cancelled"))
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        except OSError as exc:
            raise QgsProcessingException("SUMMARY: %s" % exc)
        finally:
            if cmp is not None:
                cmp.close()
            if scene is not None:
                scene.close()
        return {"OUTPUT": dest, "SUMMARY": summary_path}
