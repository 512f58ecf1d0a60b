"""Parameters and input reading shared by the terrascene algorithms."""
import os

from qgis.core import (QgsProcessing, QgsProcessingException, QgsProcessingParameterBoolean,
                       QgsProcessingParameterField, QgsProcessingParameterMapLayer,
                       QgsProcessingParameterString, QgsProcessingParameterVectorLayer)
from qgis.PyQt.QtCore import QCoreApplication

from ..core import adapters

DEFAULT_VEG = list(adapters.DEFAULT_VEG_FIELDS)


def tr(text):
    return QCoreApplication.translate("terrascene", text)


def add_parcel_params(alg):
    alg.addParameter(QgsProcessingParameterVectorLayer(
        "PARCELS", tr("Parcel layer (polygons)"), [QgsProcessing.TypeVectorPolygon]))
    alg.addParameter(QgsProcessingParameterField(
        "VEG_FIELDS", tr("Vegetation area fields"), DEFAULT_VEG, "PARCELS",
        QgsProcessingParameterField.Numeric, True, True))
    alg.addParameter(QgsProcessingParameterBoolean(
        "SELECTED_ONLY", tr("Selected parcels only"), False, True))


def add_texture_param(alg):
    # flagged optional only so that the Processing dialog does not pre-fill it
    # with the first vector layer (the parcels); check_textures requires it
    p = QgsProcessingParameterMapLayer(
        "TEXTURES", tr("Texture table (CSV / GeoPackage file id,vegetation,path, or a "
                       "table layer; required)"),
        None, True, [QgsProcessing.TypeVector])
    alg.addParameter(p)
    alg.addParameter(QgsProcessingParameterString(
        "UNUSED_TYPE", tr("Vegetation type for parcels without any area"), "unused",
        False, True))


def check_textures(parameters):
    """(ok, message) for checkParameterValues: TEXTURES must be given."""
    raw = parameters.get("TEXTURES")
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        return False, tr("TEXTURES: no texture table given (a CSV or GeoPackage file with "
                         "columns id, vegetation, path, or a table layer)")
    if isinstance(raw, str) and os.sep in raw:
        path = raw.split("|")[0]
        spec = path.rsplit(":", 1)[0] if ":" in os.path.basename(path) else path  # PATH:LAYER
        if not os.path.exists(path) and not os.path.exists(spec):
            return False, tr("TEXTURES: the file '%s' does not exist") % raw
    return True, ""


def fail(msg):
    raise QgsProcessingException(msg)


def veg_fields(alg, parameters, context, layer):
    fields = alg.parameterAsFields(parameters, "VEG_FIELDS", context) or DEFAULT_VEG
    out = []
    for f in fields:
        out.extend(x.strip() for x in str(f).replace(";", ",").split(",") if x.strip())
    return out


def parcels(alg, parameters, context):
    layer = alg.parameterAsVectorLayer(parameters, "PARCELS", context)
    if layer is None:
        fail(tr("PARCELS: the parcel layer '%s' could not be loaded")
             % parameters.get("PARCELS"))
    sel = alg.parameterAsBool(parameters, "SELECTED_ONLY", context)
    try:
        data = adapters.parcels_from_layer(layer, veg_fields(alg, parameters, context, layer),
                                           sel)
    except adapters.InputProblem as exc:
        what = "VEG_FIELDS" if ("field" in str(exc) and "feature" not in str(exc)) else "PARCELS"
        fail("%s: %s" % (what, exc))
    return layer, data


def textures(alg, parameters, context):
    raw = parameters.get("TEXTURES")
    ok, msg = check_textures(parameters)
    if not ok:
        fail(msg)
    try:
        if isinstance(raw, str) and os.path.isfile(raw):
            return adapters.textures_from_file(raw)
        lyr = alg.parameterAsLayer(parameters, "TEXTURES", context)
        if lyr is None:
            fail(tr("TEXTURES: '%s' is neither a table file nor a table layer") % raw)
        return adapters.textures_from_value(lyr)
    except adapters.InputProblem as exc:
        fail("TEXTURES: %s" % exc)


def bindings():
    """The terrascene bindings, or a QgsProcessingException saying why not."""
    from ..bindings import BindingsUnavailable, terrascene
    try:
        return terrascene()
    except BindingsUnavailable as exc:
        raise QgsProcessingException(str(exc)) from None


def core_error(exc):
    """QgsProcessingException from a bindings error (no traceback for the user)."""
    return QgsProcessingException(str(exc))


def add_enum_param(alg, name, label, options, default):
    """An optional enum parameter whose value is the option's name (static
    strings; enum_name also takes its number)."""
    from qgis.core import QgsProcessingParameterEnum
    e = QgsProcessingParameterEnum(name, label, options, False, default, True)
    e.setUsesStaticStrings(True)
    alg.addParameter(e)


def add_elevation_params(alg):
    """ELEVATION (points), Z_FIELD, DEM, TIN: at least one of them."""
    from qgis.core import QgsProcessingParameterRasterLayer
    alg.addParameter(QgsProcessingParameterVectorLayer(
        "ELEVATION", tr("Elevation points (PointZ, or a Z field)"),
        [QgsProcessing.TypeVectorPoint], None, True))
    alg.addParameter(QgsProcessingParameterField(
        "Z_FIELD", tr("Z field of the elevation points (empty: the geometry's Z)"), None,
        "ELEVATION", QgsProcessingParameterField.Numeric, False, True))
    alg.addParameter(QgsProcessingParameterRasterLayer(
        "DEM", tr("DEM raster (instead of or besides the points)"), None, True))
    alg.addParameter(QgsProcessingParameterVectorLayer(
        "TIN", tr("Existing TIN (triangles with Z)"), [QgsProcessing.TypeVectorPolygon],
        None, True))


def elevation(alg, parameters, context):
    """[adapters.Elevation] of ELEVATION / DEM / TIN (main thread)."""
    out = []
    ev = alg.parameterAsVectorLayer(parameters, "ELEVATION", context)
    zf = alg.parameterAsString(parameters, "Z_FIELD", context) or None
    try:
        if ev is not None:
            out.append(adapters.points_from_layer(ev, zf))
        dem = alg.parameterAsRasterLayer(parameters, "DEM", context)
        if dem is not None:
            out.append(adapters.dem_from_raster(dem))
        tin = alg.parameterAsVectorLayer(parameters, "TIN", context)
        if tin is not None:
            out.append(adapters.tin_from_layer(tin))
    except adapters.InputProblem as exc:
        fail("ELEVATION: %s" % exc)
    if not out:
        fail(tr("ELEVATION: give elevation points, a DEM or a TIN"))
    return out
