"""Texture_image write-back (main thread only).

Two ways, as the issue asks:

* :func:`write_edit_buffer` (the dialog): through the layer's edit buffer as
  ONE undoable edit command; the user saves the edits as with any QGIS edit;
  a layer already in edit mode keeps its other pending edits.
* :func:`write_provider` (Processing ``selecttextures``, ``render``): a
  layer read from a file (OGR, not being edited, no subset) is written by
  the library's all-or-nothing write-back (``trs_layer_write_field``, the
  CLI's ``select --write``: a transaction, or a checked copy renamed over
  the file; a value the format cannot hold, such as a path over 254 bytes
  in a Shapefile, is refused instead of stored cut; a Shapefile's text is
  UTF-8 with its .cpg), then the layer and the project's other layers of
  that file re-read it; other layers (memory, database) through the data
  provider, all features or none (one changeAttributeValues call after the
  field is added; on failure the field/values are put back).  Refused,
  nothing written, while another layer of the project is editing the same
  file (its save would lose the edits or the new field).

Both raise :class:`WriteBackError` with a message for the user (read-only
layers included) and leave the layer unchanged on failure.
"""
import os

from qgis.core import QgsField, QgsProject, QgsProviderRegistry, QgsVectorDataProvider, QgsVectorLayer
from qgis.PyQt.QtCore import QVariant

from .adapters import texture_field_name


class WriteBackError(RuntimeError):
    """The texture field could not be written; the layer is unchanged."""


def _check_layer(layer):
    if not isinstance(layer, QgsVectorLayer) or not layer.isValid():
        raise WriteBackError("terrascene: no valid parcel layer to write to")


def _caps(layer):
    return layer.dataProvider().capabilities()


def read_only_reason(layer, need_add_field):
    """None when ``layer`` accepts the write, else why not (for the user)."""
    caps = _caps(layer)
    if layer.readOnly():
        return "layer '%s' is read-only" % layer.name()
    if not caps & QgsVectorDataProvider.ChangeAttributeValues:
        return ("layer '%s' cannot change attribute values (its format or provider is "
                "read-only)" % layer.name())
    if need_add_field and not caps & QgsVectorDataProvider.AddAttributes:
        return "layer '%s' cannot add the field (its format does not allow it)" % layer.name()
    return None


def _new_field(name):
    return QgsField(name, QVariant.String, "String", 254)


def write_edit_buffer(layer, values, field_name=None):
    """Write {fid: path} into the edit buffer as one undoable command.

    Returns
    -------
    str
        The field name written (Texture_image, or Texture_im for Shapefiles).
    """
    _check_layer(layer)
    name = field_name or texture_field_name(layer)
    idx = layer.fields().indexOf(name)
    why = read_only_reason(layer, idx < 0)
    if why:
        raise WriteBackError("terrascene: %s; %s was not written" % (why, name))
    started = False
    if not layer.isEditable():
        if not layer.startEditing():
            raise WriteBackError("terrascene: layer '%s' cannot be edited; %s was not written"
                                 % (layer.name(), name))
        started = True
    layer.beginEditCommand("terrascene: set %s" % name)
    ok = True
    try:
        if idx < 0:
            ok = layer.addAttribute(_new_field(name))
            idx = layer.fields().indexOf(name)
            ok = ok and idx >= 0
        if ok:
            for fid, path in values.items():
                if not layer.changeAttributeValue(int(fid), idx, path):
                    ok = False
                    break
    except Exception:
        ok = False
    if not ok:
        layer.destroyEditCommand()
        if started:
            layer.rollBack()
        raise WriteBackError("terrascene: could not write %s to layer '%s'; nothing was changed"
                             % (name, layer.name()))
    layer.endEditCommand()
    return name


def _ogr_path(layer):
    """The file an OGR layer reads ("" for another provider or no file)."""
    if layer.providerType() != "ogr":
        return ""
    try:
        return QgsProviderRegistry.instance().decodeUri("ogr", layer.source()).get("path") or ""
    except Exception:
        return ""


def same_file_layers(layer, path):
    """The project's other vector layers that read the file at @p path."""
    real = os.path.realpath(path)
    out = []
    for other in QgsProject.instance().mapLayers().values():
        if other is layer or not isinstance(other, QgsVectorLayer):
            continue
        p = _ogr_path(other)
        if p and os.path.realpath(p) == real:
            out.append(other)
    return out


def file_spec(layer):
    """(path, ``PATH[:LAYER]``) of a layer the library can write in its file
    (OGR, not in edit mode, no subset), else None."""
    if layer.providerType() != "ogr" or layer.isEditable() or layer.subsetString():
        return None
    try:
        parts = QgsProviderRegistry.instance().decodeUri("ogr", layer.source())
    except Exception:
        return None
    path = parts.get("path") or ""
    if not path or not os.path.isfile(path) or parts.get("subset"):
        return None
    name = parts.get("layerName") or ""
    if not name:
        if parts.get("layerId") not in (None, "", 0, "0"):
            return None  # a layer by index in a multi-layer file: leave it to the provider
        return path, path
    return path, "%s:%s" % (path, name)


def _write_file(layer, path, spec, values, name):
    from ..bindings import terrascene as _bindings
    ts = _bindings()
    fids = [int(f) for f in values]
    try:
        used, _method = ts.write_field(spec, name, fids, [values[f] for f in values])
    except ts.TerrasceneError as exc:
        raise WriteBackError("terrascene: %s (layer '%s'); the layer is unchanged"
                             % (exc, layer.name()))
    # the file changed under the provider: read it again (new field, values),
    # in UTF-8 where the write gave a Shapefile its .cpg (QGIS chose the
    # encoding when it opened the file without one)
    cpg = os.path.splitext(path)[0] + ".cpg"
    try:
        with open(cpg, encoding="ascii", errors="replace") as fh:
            utf8 = fh.read().strip().lower().replace("-", "") == "utf8"
    except OSError:
        utf8 = False
    if utf8 and layer.dataProvider().encoding().lower().replace("-", "") != "utf8":
        layer.setProviderEncoding("UTF-8")
    for lyr in [layer] + same_file_layers(layer, path):
        # the layer written and the project's other layers of that file
        # (none of them editing it: write_provider) read it again
        if lyr is not layer and utf8 and lyr.dataProvider().encoding().lower().replace("-", "") != "utf8":
            lyr.setProviderEncoding("UTF-8")
        lyr.dataProvider().reloadData()
        lyr.updateFields()
        lyr.reload()
        lyr.triggerRepaint()
    return used


def write_provider(layer, values, field_name=None):
    """Write {fid: path} in the layer's file (the library's write-back) or
    through the data provider; all features or none."""
    _check_layer(layer)
    name = field_name or texture_field_name(layer)
    prov = layer.dataProvider()
    idx = layer.fields().indexOf(name)
    if idx >= 0 and layer.fields().fieldOrigin(idx) not in (layer.fields().OriginProvider,):
        raise WriteBackError("terrascene: field %s of layer '%s' is not a field of the data "
                             "source (it is virtual or joined)" % (name, layer.name()))
    why = read_only_reason(layer, idx < 0)
    if why:
        raise WriteBackError("terrascene: %s; %s was not written" % (why, name))
    path = _ogr_path(layer)
    editing = [o.name() for o in same_file_layers(layer, path) if o.isEditable()] if path else []
    if editing:
        # either write would lose something at that layer's save: its
        # provider keeps the file it opened (a Shapefile renamed over: the
        # edits go to the old file) or rewrites the table with the fields it
        # knew (the new field gone)
        raise WriteBackError("terrascene: layer '%s' is editing the file of layer '%s' (%s): save or "
                             "discard its edits first; %s was not written"
                             % ("', '".join(editing), layer.name(), path, name))
    where = file_spec(layer)
    if where is not None and values:
        return _write_file(layer, where[0], where[1], values, name)
    added = False
    if idx < 0:
        if not prov.addAttributes([_new_field(name)]):
            raise WriteBackError("terrascene: could not add field %s to layer '%s': %s"
                                 % (name, layer.name(), "; ".join(prov.errors()) or "refused"))
        layer.updateFields()
        added = True
    pidx = prov.fields().indexOf(name)
    if pidx < 0:
        raise WriteBackError("terrascene: field %s did not appear in layer '%s'"
                             % (name, layer.name()))
    old = {}
    if not added:
        for f in layer.getFeatures():
            if f.id() in values:
                old[f.id()] = {pidx: f.attribute(name)}
    ok = prov.changeAttributeValues({int(fid): {pidx: v} for fid, v in values.items()})
    if not ok:
        msg = "; ".join(prov.errors()) or "the provider refused the change"
        if added:
            prov.deleteAttributes([pidx])
        elif old:
            prov.changeAttributeValues(old)
        layer.updateFields()
        raise WriteBackError("terrascene: could not write %s to layer '%s' (%s); the layer is "
                             "unchanged" % (name, layer.name(), msg))
    layer.updateFields()
    layer.triggerRepaint()
    return name
