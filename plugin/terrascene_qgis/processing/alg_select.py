"""terrascene:selecttextures - pick each parcel's texture, write Texture_image.

The field is added (or updated) IN PLACE on the input layer through its data
provider, all features or none; the output is the same layer.
"""
from qgis.core import (QgsProcessingAlgorithm, QgsProcessingOutputNumber,
                       QgsProcessingOutputVectorLayer, QgsProcessingParameterString)

from ..core import adapters, pipeline, writeback
from . import common
from .common import tr


class SelectTexturesAlgorithm(QgsProcessingAlgorithm):
    def name(self):
        return "selecttextures"

    def displayName(self):  # noqa: N802
        return tr("Select parcel textures (write Texture_image)")

    def shortHelpString(self):  # noqa: N802
        return tr("Gives each parcel the texture of its dominant vegetation (the field with "
                  "the largest area; ties: the earlier texture table row; all zero/NULL: the "
                  "'unused' type) and writes the texture's absolute image path into the "
                  "Texture_image field of the input layer (Texture_im for Shapefiles), in "
                  "place, all features or none.")

    def createInstance(self):  # noqa: N802
        return SelectTexturesAlgorithm()

    def flags(self):
        # it edits the input layer in place: keep that on the main thread
        return super().flags() | QgsProcessingAlgorithm.FlagNoThreading

    def initAlgorithm(self, config=None):  # noqa: N802
        common.add_parcel_params(self)
        common.add_texture_param(self)
        self.addParameter(QgsProcessingParameterString(
            "TEXTURE_FIELD", tr("Field to write"), adapters.TEXTURE_FIELD, False, True))
        self.addOutput(QgsProcessingOutputVectorLayer("OUTPUT", tr("Parcels with textures")))
        self.addOutput(QgsProcessingOutputNumber("COUNT", tr("Parcels written")))

    def checkParameterValues(self, parameters, context):  # noqa: N802
        ok, msg = common.check_textures(parameters)
        if not ok:
            return False, msg
        return super().checkParameterValues(parameters, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        layer, parcels = common.parcels(self, parameters, context)
        table = common.textures(self, parameters, context)
        unused = self.parameterAsString(parameters, "UNUSED_TYPE", context) or "unused"
        fname = self.parameterAsString(parameters, "TEXTURE_FIELD", context) or None
        if fname == adapters.TEXTURE_FIELD:
            fname = None  # let the format decide (Texture_im for Shapefiles)
        ts = common.bindings()
        inputs = pipeline.SceneInputs(parcels, [], table, unused_type=unused)
        try:
            sel = pipeline.select(inputs)
        except ts.TerrasceneError as exc:
            raise common.core_error(exc)
        if feedback.isCanceled():
            return {}
        values = pipeline.texture_values(sel)
        try:
            written = writeback.write_provider(layer, values, fname)
        except writeback.WriteBackError as exc:
            raise common.core_error(exc)
        if written != adapters.TEXTURE_FIELD:
            feedback.pushInfo(tr("The field is named %s (the format limits field names).")
                              % written)
        counts = {}
        for r in sel:
            counts[r["vegetation"]] = counts.get(r["vegetation"], 0) + 1
        feedback.pushInfo(tr("%d parcels: %s") % (len(sel), ", ".join(
            "%s %d" % kv for kv in sorted(counts.items()))))
        return {"OUTPUT": layer.id() if context.project() and
                context.project().mapLayer(layer.id()) else layer.source(),
                "COUNT": len(sel)}
