"""Layer -> array adapters (main thread only).

Everything here reads QGIS layers into plain Python/numpy data
(:class:`ParcelData`, :class:`Elevation`, :class:`TextureTable`) that a
worker thread can hand to the bindings without touching QGIS.  Bad input
raises :class:`InputProblem` with a message that names the layer, field,
feature id or file.
"""
import math
import os

import numpy as np
from qgis.core import (NULL, QgsCoordinateReferenceSystem, QgsFeatureRequest, QgsGeometry,
                       QgsMapLayerType, QgsRasterLayer, QgsVectorLayer, QgsWkbTypes)

DEFAULT_VEG_FIELDS = ("corn", "wheat", "barley", "unused")
#: substrings that make a numeric field look like a vegetation area
VEG_HINTS = ("corn", "maize", "wheat", "barley", "rice", "oat", "rye", "soy", "cotton",
             "unused", "fallow", "bare", "grass", "veg", "crop", "alfalfa", "sorghum",
             "potato", "sugar", "bean", "clover", "millet", "date", "orchard")
TEXTURE_FIELD = "Texture_image"
TEXTURE_FIELD_SHP = "Texture_im"


class InputProblem(ValueError):
    """Bad input that the user can fix; the message says what and where."""


def crs_string(crs):
    """A CRS as "AUTH:CODE" when it has one, else WKT; None if invalid."""
    if crs is None or not crs.isValid():
        return None
    auth = crs.authid()
    if auth and ":" in auth and not auth.upper().startswith("USER:"):
        return auth
    return crs.toWkt(QgsCoordinateReferenceSystem.WKT_PREFERRED) or crs.toProj() or None


def layer_file(layer):
    """The file behind a file-based layer (without '|layername=...'), or ''."""
    src = layer.source() if layer is not None else ""
    path = src.split("|")[0]
    if path.startswith("file://"):
        path = path[7:].split("?")[0]
    return path if os.path.exists(path) else ""


def texture_field_name(layer):
    """Texture_image, or Texture_im for formats with 10-character names."""
    try:
        storage = layer.dataProvider().storageType()
    except Exception:
        storage = ""
    if "shapefile" in (storage or "").lower() or layer_file(layer).lower().endswith(".shp"):
        return TEXTURE_FIELD_SHP
    return TEXTURE_FIELD


#: field names that are identifiers, never areas
ID_FIELDS = ("fid", "ogc_fid", "objectid", "gid")


def may_be_vegetation(layer, index, pk=None):
    """Whether field ``index`` may hold a vegetation area: numeric, not the
    layer's primary key (the GeoPackage ``fid``) nor an id-named field."""
    fld = layer.fields().at(index)
    if not fld.isNumeric():
        return False
    if pk is None:
        pk = set(layer.primaryKeyAttributes()) if hasattr(layer, "primaryKeyAttributes") \
            else set()
    if index in pk or fld.name().lower() in ID_FIELDS:
        return False
    return True


def guess_veg_fields(layer):
    """Numeric fields whose names look like vegetation types (the defaults
    corn, wheat, barley, unused first when present)."""
    if layer is None:
        return []
    numeric = [f.name() for i, f in enumerate(layer.fields()) if may_be_vegetation(layer, i)]
    lower = {n.lower(): n for n in numeric}
    out = [lower[d] for d in DEFAULT_VEG_FIELDS if d in lower]
    for n in numeric:
        if n not in out and any(h in n.lower() for h in VEG_HINTS):
            out.append(n)
    return out


def _num(v):
    if v is None or v == NULL:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def is_polygon_layer(layer):
    return (isinstance(layer, QgsVectorLayer) and layer.isValid()
            and layer.geometryType() == QgsWkbTypes.PolygonGeometry)


class ParcelData:
    """Parcels as arrays: ``wkb`` (list of bytes), ``fid`` (int64),
    ``areas`` ((n, nveg) float64, NaN = NULL), ``veg_names``, ``crs``."""

    def __init__(self, name, wkb, fid, veg_names, areas, crs, attributes=None):
        self.name, self.wkb, self.fid = name, wkb, fid
        self.veg_names, self.areas, self.crs = veg_names, areas, crs

    def __len__(self):
        return len(self.wkb)


def parcels_from_layer(layer, veg_fields, selected_only=False):
    """Read a polygon layer into :class:`ParcelData`.

    Parameters
    ----------
    layer : QgsVectorLayer
        Polygon or MultiPolygon layer.
    veg_fields : sequence of str
        Numeric fields holding each vegetation type's area (m^2).
    selected_only : bool
        Only the selected features (an empty selection is an error).
    """
    if not isinstance(layer, QgsVectorLayer) or not layer.isValid():
        raise InputProblem("terrascene: no valid parcel layer given")
    if layer.geometryType() != QgsWkbTypes.PolygonGeometry:
        raise InputProblem("parcel layer '%s' is not a polygon layer (it has %s geometry)"
                           % (layer.name(), QgsWkbTypes.geometryDisplayString(
                               layer.geometryType())))
    veg_fields = list(veg_fields or [])
    if not veg_fields:
        raise InputProblem("parcel layer '%s': no vegetation fields chosen" % layer.name())
    fields = layer.fields()
    idx = []
    for name in veg_fields:
        i = fields.indexOf(name)
        if i < 0:
            raise InputProblem("parcel layer '%s' has no field '%s' (fields: %s)"
                               % (layer.name(), name, ", ".join(fields.names())))
        if not fields.at(i).isNumeric():
            raise InputProblem("parcel layer '%s': vegetation field '%s' is not numeric (%s)"
                               % (layer.name(), name, fields.at(i).typeName()))
        idx.append(i)
    req = QgsFeatureRequest().setSubsetOfAttributes(idx)
    feats = layer.getSelectedFeatures(req) if selected_only else layer.getFeatures(req)
    wkbs, fids, rows = [], [], []
    for f in feats:
        g = f.geometry()
        if g is None or g.isNull() or g.isEmpty():
            raise InputProblem("parcel layer '%s': feature %d has no geometry"
                               % (layer.name(), f.id()))
        if QgsWkbTypes.isCurvedType(g.wkbType()):
            g = QgsGeometry(g.constGet().segmentize())
        wkbs.append(bytes(g.asWkb()))
        fids.append(f.id())
        rows.append([_num(f.attribute(i)) for i in idx])
    if not wkbs:
        raise InputProblem("parcel layer '%s': %s" % (
            layer.name(), "no feature is selected" if selected_only else "the layer is empty"))
    areas = np.array(rows, dtype=np.float64).reshape(len(wkbs), len(idx))
    return ParcelData(layer.name(), wkbs, np.array(fids, dtype=np.int64), veg_fields, areas,
                      crs_string(layer.crs()))


class Elevation:
    """One elevation source: kind 'points' (xyz (n,3)), 'tin' (tri (n,9)) or
    'dem' (z (h,w) float32, geotransform, nodata); ``source``: the file it was
    read from ('' when it is no file), which a saved scene file records."""

    def __init__(self, kind, crs, **data):
        self.kind, self.crs = kind, crs
        self.source = ""
        self.__dict__.update(data)

    def add_to(self, scene):
        if self.kind == "points":
            scene.add_points(self.xyz, crs=self.crs)
        elif self.kind == "tin":
            scene.add_tin_triangles(self.tri, crs=self.crs)
        else:
            scene.add_dem(self.z, self.geotransform, nodata=self.nodata, crs=self.crs)


def _records_source(read):
    """The Elevation ``read(layer, ...)`` returns knows the layer's file."""
    def wrapped(layer, *args, **kwargs):
        elev = read(layer, *args, **kwargs)
        if isinstance(elev, Elevation) and not elev.source:
            elev.source = layer_file(layer)
        return elev
    wrapped.__name__, wrapped.__doc__ = read.__name__, read.__doc__
    return wrapped


@_records_source
def points_from_layer(layer, z_field=None, selected_only=False):
    """Elevation points from a point layer: Z of the geometry, or ``z_field``."""
    if not isinstance(layer, QgsVectorLayer) or not layer.isValid():
        raise InputProblem("terrascene: no valid elevation layer given")
    if layer.geometryType() != QgsWkbTypes.PointGeometry:
        raise InputProblem("elevation layer '%s' is not a point layer" % layer.name())
    zi = -1
    if z_field:
        zi = layer.fields().indexOf(z_field)
        if zi < 0:
            raise InputProblem("elevation layer '%s' has no field '%s'" % (layer.name(), z_field))
        if not layer.fields().at(zi).isNumeric():
            raise InputProblem("elevation layer '%s': Z field '%s' is not numeric"
                               % (layer.name(), z_field))
    elif not QgsWkbTypes.hasZ(layer.wkbType()):
        raise InputProblem("elevation layer '%s' has no Z values: choose a Z field"
                           % layer.name())
    req = QgsFeatureRequest()
    if zi >= 0:
        req.setSubsetOfAttributes([zi])
    else:
        req.setNoAttributes()
    feats = layer.getSelectedFeatures(req) if selected_only else layer.getFeatures(req)
    out = []
    for f in feats:
        g = f.geometry()
        if g is None or g.isNull():
            continue
        zattr = _num(f.attribute(zi)) if zi >= 0 else None
        for v in g.constGet().vertices():
            z = zattr if zi >= 0 else v.z()
            if not math.isfinite(z):
                raise InputProblem("elevation layer '%s': feature %d has no valid Z (%s)"
                                   % (layer.name(), f.id(), z))
            out.append((v.x(), v.y(), z))
    if len(out) < 3:
        raise InputProblem("elevation layer '%s' has %d points; at least 3 are needed"
                           % (layer.name(), len(out)))
    return Elevation("points", crs_string(layer.crs()), xyz=np.array(out, dtype=np.float64))


@_records_source
def tin_from_layer(layer):
    """Triangles (polygons with Z, 3 corners each) as an existing TIN."""
    if not isinstance(layer, QgsVectorLayer) or not layer.isValid():
        raise InputProblem("terrascene: no valid TIN layer given")
    if not QgsWkbTypes.hasZ(layer.wkbType()):
        raise InputProblem("TIN layer '%s' has no Z values" % layer.name())
    tris = []
    for f in layer.getFeatures(QgsFeatureRequest().setNoAttributes()):
        g = f.geometry()
        if g is None or g.isNull():
            continue
        geom = g.constGet()
        parts = [geom.geometryN(i) for i in range(geom.numGeometries())] \
            if hasattr(geom, "numGeometries") else [geom]
        for p in parts:
            ring = p.exteriorRing() if hasattr(p, "exteriorRing") else p
            pts = [(ring.xAt(i), ring.yAt(i), ring.zAt(i)) for i in range(ring.numPoints())]
            if len(pts) >= 4 and pts[0] == pts[-1]:
                pts = pts[:-1]
            if len(pts) != 3:
                raise InputProblem("TIN layer '%s': feature %d is not a triangle (%d corners)"
                                   % (layer.name(), f.id(), len(pts)))
            tris.append([c for pt in pts for c in pt])
    if not tris:
        raise InputProblem("TIN layer '%s' has no triangles" % layer.name())
    return Elevation("tin", crs_string(layer.crs()), tri=np.array(tris, dtype=np.float64))


@_records_source
def dem_from_raster(layer, band=1):
    """A DEM raster layer's first band as float32 with its geotransform."""
    if not isinstance(layer, QgsRasterLayer) or not layer.isValid():
        raise InputProblem("terrascene: no valid DEM raster layer given")
    path = layer_file(layer)
    if layer.providerType() == "gdal" and path:
        from osgeo import gdal
        ds = gdal.Open(path)
        if ds is not None:
            b = ds.GetRasterBand(band)
            z = np.asarray(b.ReadAsArray(), dtype=np.float32)
            nd = b.GetNoDataValue()
            return Elevation("dem", crs_string(layer.crs()), z=z,
                             geotransform=tuple(ds.GetGeoTransform()),
                             nodata=math.nan if nd is None else float(nd))
    prov = layer.dataProvider()
    w, h = layer.width(), layer.height()
    ext = layer.extent()
    block = prov.block(band, ext, w, h)
    z = np.empty((h, w), dtype=np.float32)
    nodata = math.nan
    if prov.sourceHasNoDataValue(band):
        nodata = float(prov.sourceNoDataValue(band))
    for r in range(h):
        for c in range(w):
            z[r, c] = math.nan if block.isNoData(r, c) else block.value(r, c)
    gt = (ext.xMinimum(), ext.width() / w, 0.0, ext.yMaximum(), 0.0, -ext.height() / h)
    return Elevation("dem", crs_string(layer.crs()), z=z, geotransform=gt, nodata=nodata)


def elevation_from_layer(layer, z_field=None, selected_only=False):
    """Pick the adapter by layer kind: point layer, DEM raster, TIN polygons."""
    if isinstance(layer, QgsRasterLayer) or (layer is not None and
                                             layer.type() == QgsMapLayerType.RasterLayer):
        return dem_from_raster(layer)
    if isinstance(layer, QgsVectorLayer) and layer.geometryType() == QgsWkbTypes.PolygonGeometry:
        return tin_from_layer(layer)
    return points_from_layer(layer, z_field, selected_only)


class TextureTable:
    """Texture rows: ``ids`` (int), ``vegetation`` (str), ``paths`` (absolute)."""

    def __init__(self, ids, vegetation, paths, source=""):
        self.ids, self.vegetation, self.paths, self.source = ids, vegetation, paths, source
        self.file = ""  # the table's file ('' when it is none), which a saved scene file records

    def __len__(self):
        return len(self.vegetation)

    def add_to(self, scene):
        scene.set_textures(self.ids, self.vegetation, self.paths)


def _ts():
    from ..bindings import terrascene
    return terrascene()


def _table(rows, source):
    return TextureTable([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows], source)


def textures_from_file(path):
    """Read a texture table file (CSV, GeoPackage, any OGR table; ``PATH[:LAYER]``)
    with the library's reader: the rule of terrascene.h, the same as the CLI's."""
    if not path:
        raise InputProblem("no texture table given")
    ts = _ts()
    try:
        table = _table(ts.read_texture_table(path), "'%s'" % path)
        table.file = path  # PATH[:LAYER], as a scene file records it
        return table
    except ts.TerrasceneError as exc:
        raise InputProblem(str(exc)) from None


#: the old name (a CSV is one of the formats the library reads)
textures_from_csv = textures_from_file


def textures_from_layer(layer):
    """Read a table layer (any vector layer, its edit buffer included) with the
    library's texture-table rule over its attribute rows."""
    if not isinstance(layer, QgsVectorLayer) or not layer.isValid():
        raise InputProblem("terrascene: no valid texture table layer given")
    header = layer.fields().names()
    rows = [[None if (v is None or v == NULL) else v for v in f.attributes()]
            for f in layer.getFeatures()]
    base = os.path.dirname(layer_file(layer)) if layer_file(layer) else None
    ts = _ts()
    try:
        table = _table(ts.texture_table_from_rows(header, rows, base_dir=base,
                                                  where="layer '%s'" % layer.name()),
                       "layer '%s'" % layer.name())
        table.file = layer_file(layer)
        return table
    except ts.TerrasceneError as exc:
        raise InputProblem(str(exc)) from None


def textures_from_value(value, project=None):
    """A CSV path, a layer, a layer id or a layer name -> TextureTable."""
    if isinstance(value, QgsVectorLayer):
        return textures_from_layer(value)
    if isinstance(value, str) and value:
        if os.path.isfile(value):
            return textures_from_file(value)
        if project is not None:
            lyr = project.mapLayer(value)
            if lyr is None:
                found = project.mapLayersByName(value)
                lyr = found[0] if found else None
            if lyr is not None:
                return textures_from_value(lyr)
        raise InputProblem("texture table '%s' is neither a file nor a layer of the project"
                           % value)
    raise InputProblem("terrascene: no texture table given")
