"""Headless QGIS tests of the plugin: adapters, write-back, Processing
algorithms, initGui/unload, the task path, the dialog and the dock.

Expected values are recomputed here independently: the dominant
vegetation from the GeoPackage attributes read with OGR, the Processing
image against a render of the same scene made directly through the
bindings from OGR-read inputs.
"""
import csv
import math
import os
import time
from unittest import mock

import numpy as np
import pytest
from osgeo import gdal, ogr

from conftest import needs_render

gdal.UseExceptions()

from qgis.core import (NULL, QgsApplication, QgsCoordinateReferenceSystem, QgsFeature,  # noqa
                       QgsField, QgsGeometry, QgsPointXY, QgsProcessingException, QgsProject,
                       QgsVectorLayer)
from qgis.PyQt.QtCore import QCoreApplication, QEvent, QPoint, Qt, QVariant  # noqa: E402
from qgis.PyQt.QtWidgets import QAction, QMainWindow, QToolBar  # noqa: E402

VEG = ["corn", "wheat", "barley", "unused"]


# ---------------------------------------------------------------------------
# independent helpers
# ---------------------------------------------------------------------------
def read_textures_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    base = os.path.dirname(os.path.abspath(path))
    return [(int(r["id"]), r["vegetation"], os.path.normpath(os.path.join(base, r["path"])))
            for r in rows]


def dominant(attrs, veg, table_veg, unused="unused"):
    vals = [0.0 if attrs[v] is None else float(attrs[v]) for v in veg]
    best = max(vals)
    if best <= 0:
        return unused
    return min((v for v, a in zip(veg, vals) if a == best), key=table_veg.index)


def ogr_parcels(path):
    ds = ogr.Open(path)
    lyr = ds.GetLayer(0)
    out = []
    for f in lyr:
        out.append((f.GetFID(), {k: f.GetField(k) for k in f.keys()},
                    f.GetGeometryRef().ExportToIsoWkb()))
    return out, lyr.GetSpatialRef().GetAuthorityCode(None)


def ogr_points(path):
    ds = ogr.Open(path)
    lyr = ds.GetLayer(0)
    pts = []
    for f in lyr:
        g = f.GetGeometryRef()
        pts.append((g.GetX(), g.GetY(), g.GetZ()))
    return np.array(pts)


def layer(path, name="parcels"):
    lyr = QgsVectorLayer(path, name, "ogr")
    assert lyr.isValid(), path
    return lyr


def memory_parcels(rows, with_null=False):
    """Memory polygon layer (EPSG:32638) with corn/wheat/barley/unused."""
    lyr = QgsVectorLayer("Polygon?crs=EPSG:32638&field=name:string&field=corn:double"
                         "&field=wheat:double&field=barley:double&field=unused:double",
                         "mem_parcels", "memory")
    feats = []
    for k, vals in enumerate(rows):
        f = QgsFeature(lyr.fields())
        x0, y0 = 400000 + 100 * k, 3600000
        f.setGeometry(QgsGeometry.fromPolygonXY([[QgsPointXY(x0, y0), QgsPointXY(x0 + 90, y0),
                                                  QgsPointXY(x0 + 90, y0 + 90),
                                                  QgsPointXY(x0, y0 + 90)]]))
        f.setAttributes(["p%d" % k] + [NULL if v is None else v for v in vals])
        feats.append(f)
    assert lyr.dataProvider().addFeatures(feats)[0]
    return lyr


def write_textures(tmp_path, order=("corn", "wheat", "barley", "unused")):
    from wkbutil import write_png
    colours = {"corn": (40, 150, 40), "wheat": (230, 210, 120), "barley": (200, 180, 60),
               "unused": (120, 90, 60)}
    os.makedirs(str(tmp_path / "tex"), exist_ok=True)
    p = tmp_path / "tex.csv"
    with open(str(p), "w") as fh:
        fh.write("id,vegetation,path\n")
        for k, v in enumerate(order):
            write_png(str(tmp_path / "tex" / ("%s.png" % v)), 8, 8, colours[v])
            fh.write("%d,%s,tex/%s.png\n" % (k + 1, v, v))
    return str(p)


# ---------------------------------------------------------------------------
# adapters
# ---------------------------------------------------------------------------
def test_parcel_adapter_null_is_nan_and_wkb_round_trips(qgis_app):
    from terrascene_qgis.core import adapters
    lyr = memory_parcels([[1, 2, 3, 0], [None, 5, None, 0]])
    d = adapters.parcels_from_layer(lyr, VEG)
    assert d.fid.dtype == np.int64 and list(d.fid) == [f.id() for f in lyr.getFeatures()]
    assert d.areas.shape == (2, 4)
    assert d.areas[0].tolist() == [1, 2, 3, 0]
    assert math.isnan(d.areas[1, 0]) and math.isnan(d.areas[1, 2]) and d.areas[1, 1] == 5
    assert d.crs == "EPSG:32638"
    g = ogr.CreateGeometryFromWkb(d.wkb[0])
    assert g.GetArea() == pytest.approx(8100.0)


def test_parcel_adapter_errors_name_the_problem(qgis_app):
    from terrascene_qgis.core import adapters
    lyr = memory_parcels([[1, 2, 3, 0]])
    with pytest.raises(adapters.InputProblem, match="no field 'rice'"):
        adapters.parcels_from_layer(lyr, ["corn", "rice"])
    with pytest.raises(adapters.InputProblem, match="'name' is not numeric"):
        adapters.parcels_from_layer(lyr, ["name"])
    with pytest.raises(adapters.InputProblem, match="no feature is selected"):
        adapters.parcels_from_layer(lyr, VEG, selected_only=True)
    pts = QgsVectorLayer("Point?crs=EPSG:32638", "pts", "memory")
    with pytest.raises(adapters.InputProblem, match="not a polygon layer"):
        adapters.parcels_from_layer(pts, VEG)


def test_parcel_adapter_selected_only(qgis_app):
    from terrascene_qgis.core import adapters
    lyr = memory_parcels([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]])
    ids = [f.id() for f in lyr.getFeatures()]
    lyr.selectByIds([ids[1]])
    d = adapters.parcels_from_layer(lyr, VEG, selected_only=True)
    assert list(d.fid) == [ids[1]]


def test_point_adapter_z_and_field(qgis_app):
    from terrascene_qgis.core import adapters
    lz = QgsVectorLayer("PointZ?crs=EPSG:32638&field=h:double", "pz", "memory")
    feats = []
    for k in range(4):
        f = QgsFeature(lz.fields())
        f.setGeometry(QgsGeometry.fromWkt("PointZ (%d %d %d)" % (400000 + k, 3600000 + 2 * k,
                                                                  10 + k)))
        f.setAttributes([100.0 + k])
        feats.append(f)
    lz.dataProvider().addFeatures(feats)
    e = adapters.points_from_layer(lz)
    assert e.xyz.shape == (4, 3) and e.xyz[:, 2].tolist() == [10, 11, 12, 13]
    e = adapters.points_from_layer(lz, "h")
    assert e.xyz[:, 2].tolist() == [100, 101, 102, 103]
    l2 = QgsVectorLayer("Point?crs=EPSG:32638", "p2", "memory")
    with pytest.raises(adapters.InputProblem, match="no Z values"):
        adapters.points_from_layer(l2)


def test_dem_and_tin_adapters(qgis_app, tmp_path):
    from qgis.core import QgsRasterLayer
    from terrascene_qgis.core import adapters
    path = str(tmp_path / "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, 5, 4, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((400000, 10, 0, 3600040, 0, -10))
    from osgeo import osr
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds.SetProjection(srs.ExportToWkt())
    z = np.arange(20, dtype=np.float32).reshape(4, 5)
    ds.GetRasterBand(1).WriteArray(z)
    ds.GetRasterBand(1).SetNoDataValue(-9999)
    ds = None
    dem = QgsRasterLayer(path, "dem")
    e = adapters.elevation_from_layer(dem)
    assert e.kind == "dem" and e.z.dtype == np.float32 and np.array_equal(e.z, z)
    assert e.geotransform == (400000, 10, 0, 3600040, 0, -10) and e.nodata == -9999
    assert e.crs == "EPSG:32638"
    tin = QgsVectorLayer("PolygonZ?crs=EPSG:32638", "tin", "memory")
    f = QgsFeature()
    f.setGeometry(QgsGeometry.fromWkt("PolygonZ ((0 0 1, 10 0 2, 0 10 3, 0 0 1))"))
    tin.dataProvider().addFeatures([f])
    t = adapters.elevation_from_layer(tin)
    assert t.kind == "tin" and t.tri.tolist() == [[0, 0, 1, 10, 0, 2, 0, 10, 3]]
    f2 = QgsFeature()
    f2.setGeometry(QgsGeometry.fromWkt("PolygonZ ((0 0 1, 10 0 2, 10 10 2, 0 10 3, 0 0 1))"))
    tin.dataProvider().addFeatures([f2])
    with pytest.raises(adapters.InputProblem, match="not a triangle"):
        adapters.tin_from_layer(tin)


def test_crs_string_authid_or_wkt(qgis_app):
    from terrascene_qgis.core import adapters
    assert adapters.crs_string(QgsCoordinateReferenceSystem("EPSG:32638")) == "EPSG:32638"
    custom = QgsCoordinateReferenceSystem.fromProj(
        "+proj=tmerc +lat_0=0 +lon_0=44.3 +k=1 +x_0=500000 +y_0=0 +ellps=WGS84 +units=m")
    s = adapters.crs_string(custom)
    assert s and not s.startswith("USER:") and ("TRANSVERSE" in s.upper() or "tmerc" in s)
    assert adapters.crs_string(QgsCoordinateReferenceSystem()) is None


def test_texture_csv_reader(tmp_path):
    from terrascene_qgis.core import adapters
    p = write_textures(tmp_path)
    t = adapters.textures_from_csv(p)
    assert t.vegetation == ["corn", "wheat", "barley", "unused"]
    assert t.ids == [1, 2, 3, 4]
    assert t.paths[0] == str(tmp_path / "tex" / "corn.png")
    with pytest.raises(adapters.InputProblem, match="does not exist"):
        adapters.textures_from_csv(str(tmp_path / "nope.csv"))
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(adapters.InputProblem, match="id,vegetation,path"):
        adapters.textures_from_csv(str(bad))


def test_guess_veg_fields(qgis_app):
    from terrascene_qgis.core import adapters
    lyr = QgsVectorLayer("Polygon?field=name:string&field=area:double&field=Wheat:double"
                         "&field=corn:integer&field=fallow_m2:double", "g", "memory")
    assert adapters.guess_veg_fields(lyr) == ["corn", "Wheat", "fallow_m2"]


# ---------------------------------------------------------------------------
# write-back
# ---------------------------------------------------------------------------
def test_edit_buffer_write_is_one_undoable_command(qgis_app):
    from terrascene_qgis.core import writeback
    lyr = memory_parcels([[1, 0, 0, 0], [0, 1, 0, 0]])
    ids = [f.id() for f in lyr.getFeatures()]
    assert lyr.startEditing()
    lyr.changeAttributeValue(ids[0], lyr.fields().indexOf("name"), "pending")  # user's edit
    n0 = lyr.undoStack().count()
    name = writeback.write_edit_buffer(lyr, {ids[0]: "/t/corn.png", ids[1]: "/t/wheat.png"})
    assert name == "Texture_image"
    assert lyr.undoStack().count() == n0 + 1
    got = {f.id(): f["Texture_image"] for f in lyr.getFeatures()}
    assert got == {ids[0]: "/t/corn.png", ids[1]: "/t/wheat.png"}
    assert lyr.isEditable() and lyr.isModified()
    # nothing reached the provider yet
    assert lyr.dataProvider().fields().indexOf("Texture_image") < 0
    lyr.undoStack().undo()
    assert lyr.fields().indexOf("Texture_image") < 0
    assert lyr.getFeature(ids[0])["name"] == "pending"   # the user's edit survives
    lyr.undoStack().redo()
    assert lyr.commitChanges()
    prov_vals = {f.id(): f["Texture_image"] for f in lyr.dataProvider().getFeatures()}
    assert prov_vals[ids[1]] == "/t/wheat.png"


def test_edit_buffer_write_read_only_layer_is_refused(qgis_app):
    from terrascene_qgis.core import writeback
    lyr = memory_parcels([[1, 0, 0, 0]])
    lyr.setReadOnly(True)
    with pytest.raises(writeback.WriteBackError, match="read-only"):
        writeback.write_edit_buffer(lyr, {1: "/x.png"})
    assert lyr.fields().indexOf("Texture_image") < 0 and not lyr.isEditable()


def test_provider_write_failure_reverts(qgis_app):
    from terrascene_qgis.core import writeback
    lyr = memory_parcels([[1, 0, 0, 0], [0, 1, 0, 0]])
    ids = [f.id() for f in lyr.getFeatures()]
    real = lyr.dataProvider().changeAttributeValues
    with mock.patch.object(type(lyr.dataProvider()), "changeAttributeValues",
                           lambda self, m: False):
        with pytest.raises(writeback.WriteBackError, match="unchanged"):
            writeback.write_provider(lyr, {ids[0]: "/a.png", ids[1]: "/b.png"})
    assert lyr.fields().indexOf("Texture_image") < 0
    assert lyr.dataProvider().fields().indexOf("Texture_image") < 0
    assert callable(real)


def test_shapefile_gets_texture_im(qgis_app, tmp_path):
    from terrascene_qgis.core import adapters
    drv = ogr.GetDriverByName("ESRI Shapefile")
    ds = drv.CreateDataSource(str(tmp_path / "p.shp"))
    ds.CreateLayer("p", geom_type=ogr.wkbPolygon)
    ds = None
    lyr = layer(str(tmp_path / "p.shp"))
    assert adapters.texture_field_name(lyr) == "Texture_im"


# ---------------------------------------------------------------------------
# Processing: selecttextures
# ---------------------------------------------------------------------------
def test_selecttextures_on_sample_matches_dominant_vegetation(provider, sample):
    import processing
    gpkg = str(sample / "parcels.gpkg")
    csvp = str(sample / "textures.csv")
    lyr = layer(gpkg)
    res = processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": csvp})
    assert res["COUNT"] == lyr.featureCount()
    table = read_textures_csv(csvp)
    tveg = [v for _i, v, _p in table]
    tpath = {v: p for _i, v, p in table}
    rows, _epsg = ogr_parcels(gpkg)   # re-read from disk with OGR
    assert rows
    for fid, attrs, _w in rows:
        assert attrs["Texture_image"] == tpath[dominant(attrs, VEG, tveg)], fid
    # a second run updates the field in place (no second field)
    processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": csvp})
    assert sum(1 for n in layer(gpkg).fields().names() if n.startswith("Texture")) == 1


def test_selecttextures_tie_goes_to_earlier_table_row(provider, tmp_path):
    import processing
    lyr = memory_parcels([[50, 10, 50, 0], [0, 0, 0, 0], [None, None, None, None],
                          [1, 2, 3, 4]])
    # barley before corn in the table: the corn/barley tie goes to barley
    csvp = write_textures(tmp_path, ("barley", "wheat", "corn", "unused"))
    processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": csvp})
    got = [os.path.basename(f["Texture_image"]) for f in lyr.getFeatures()]
    assert got == ["barley.png", "unused.png", "unused.png", "unused.png"]


def test_selecttextures_bad_input_changes_nothing(provider, tmp_path):
    import processing
    lyr = memory_parcels([[1, 2, 3, 0]])
    csvp = str(tmp_path / "t.csv")
    with open(csvp, "w") as fh:
        fh.write("id,vegetation,path\n1,corn,missing_corn.png\n")
    with pytest.raises(QgsProcessingException) as ei:
        processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": csvp})
    msg = str(ei.value)
    assert "wheat" in msg and "barley" in msg
    assert "Traceback" not in msg
    assert lyr.fields().indexOf("Texture_image") < 0
    with pytest.raises(QgsProcessingException, match="no field 'rice'"):
        processing.run("terrascene:selecttextures",
                       {"PARCELS": lyr, "VEG_FIELDS": ["corn", "rice"], "TEXTURES": csvp})


def test_selecttextures_read_only_layer(provider, tmp_path):
    import processing
    lyr = memory_parcels([[1, 2, 3, 0]])
    lyr.setReadOnly(True)
    csvp = write_textures(tmp_path)
    with pytest.raises(QgsProcessingException, match="read-only"):
        processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": csvp})


def test_selecttextures_table_layer(provider, tmp_path):
    import processing
    csvp = write_textures(tmp_path)
    table = QgsVectorLayer(csvp, "textures", "ogr")
    assert table.isValid()
    lyr = memory_parcels([[0, 9, 1, 0]])
    processing.run("terrascene:selecttextures", {"PARCELS": lyr, "TEXTURES": table})
    assert os.path.basename(next(lyr.getFeatures())["Texture_image"]) == "wheat.png"


# ---------------------------------------------------------------------------
# Processing: render
# ---------------------------------------------------------------------------
def bindings_render(sample, w, h, method="flatten"):
    """The same scene rendered directly through the bindings from OGR reads."""
    import terrascene as ts
    rows, epsg = ogr_parcels(str(sample / "parcels.gpkg"))
    pts = ogr_points(str(sample / "elevation.gpkg"))
    table = read_textures_csv(str(sample / "textures.csv"))
    crs = "EPSG:%s" % epsg
    with ts.Scene() as s:
        s.add_parcels([r[2] for r in rows], [r[0] for r in rows], VEG,
                      [[math.nan if r[1][v] is None else r[1][v] for v in VEG] for r in rows],
                      crs=crs)
        s.add_points(pts, crs=crs)
        s.set_textures([t[0] for t in table], [t[1] for t in table], [t[2] for t in table])
        s.select_textures()
        s.build_tin()
        s.flatten(method=method)
        r = s.render(s.camera_default(w / h), ts.RenderOptions(
            width=w, height=h, method=method, composite_sky=1), buffers=("rgba", "fid"))
        return r.rgba.copy(), r.fid.copy(), s.info()


def read_rgb(path):
    ds = gdal.Open(path)
    return np.dstack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(3)])


@needs_render()
@pytest.mark.parametrize("method", ["flatten", "projection"])
def test_render_matches_bindings_render(provider, sample, tmp_path, method):
    import processing
    out = str(tmp_path / ("r_%s.png" % method))
    lyr = layer(str(sample / "parcels.gpkg"))
    before = lyr.fields().names()
    processing.run("terrascene:render", {
        "PARCELS": lyr, "ELEVATION": str(sample / "elevation.gpkg"),
        "TEXTURES": str(sample / "textures.csv"), "WIDTH": 200, "HEIGHT": 125,
        "METHOD": method, "OUTPUT": out})
    img = read_rgb(out)
    assert img.shape == (125, 200, 3)
    ref, fid, _info = bindings_render(sample, 200, 125, method)
    diff = np.abs(img.astype(int) - ref[..., :3].astype(int))
    assert np.mean(diff.max(axis=2) <= 1) > 0.999, diff.max()
    assert np.mean(fid >= 0) > 0.05                    # parcels fill a good part
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200   # textured, not flat
    assert layer(str(sample / "parcels.gpkg")).fields().names() == before  # no write


@needs_render()
def test_render_write_field_and_ortho(provider, sample, tmp_path):
    import processing
    gpkg = str(sample / "parcels.gpkg")
    lyr = layer(gpkg)
    tif = str(tmp_path / "ortho.tif")
    res = processing.run("terrascene:render", {
        "PARCELS": lyr, "ELEVATION": str(sample / "elevation.gpkg"),
        "TEXTURES": str(sample / "textures.csv"), "WIDTH": 120, "HEIGHT": 80, "SPP": 1,
        "METHOD": "projection", "WRITE_TEXTURE_FIELD": True,
        "OUTPUT": str(tmp_path / "r.jpg"), "ORTHO_OUTPUT": tif})
    assert res["ORTHO_OUTPUT"] == tif and os.path.exists(str(tmp_path / "r.jpg"))
    rows, epsg = ogr_parcels(gpkg)
    table = read_textures_csv(str(sample / "textures.csv"))
    tveg = [t[1] for t in table]
    tpath = {t[1]: t[2] for t in table}
    for fid, attrs, _w in rows:
        assert attrs["Texture_image"] == tpath[dominant(attrs, VEG, tveg)]
    ds = gdal.Open(tif)
    assert ds.RasterCount == 4 and ds.RasterXSize == 120
    gt = ds.GetGeoTransform()
    assert gt[1] == pytest.approx(-gt[5], rel=0.02)          # square pixels
    pts = ogr_points(str(sample / "elevation.gpkg"))
    xmin = min(pts[:, 0].min(), min(ogr.CreateGeometryFromWkb(r[2]).GetEnvelope()[0]
                                    for r in rows))
    assert gt[0] == pytest.approx(xmin, abs=2 * gt[1])
    assert str(epsg) in ds.GetProjection()


@needs_render()
def test_render_camera_parameters(provider, sample, tmp_path):
    import processing
    base = {"PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv"), "WIDTH": 80, "HEIGHT": 50, "SPP": 1}
    a, b = str(tmp_path / "a.png"), str(tmp_path / "b.png")
    processing.run("terrascene:render", dict(base, OUTPUT=a))
    processing.run("terrascene:render", dict(base, OUTPUT=b, CAMERA_AZIMUTH=20, CAMERA_TILT=30))
    assert not np.array_equal(read_rgb(a), read_rgb(b))


def test_render_bad_input_is_a_clear_message(provider, tmp_path):
    import processing
    lyr = memory_parcels([[1, 2, 3, 0]])
    csvp = write_textures(tmp_path)
    pts = QgsVectorLayer("Point?crs=EPSG:32638", "flat", "memory")
    with pytest.raises(QgsProcessingException) as ei:
        processing.run("terrascene:render", {"PARCELS": lyr, "ELEVATION": pts,
                                             "TEXTURES": csvp, "OUTPUT": str(tmp_path / "x.png")})
    assert "no Z values" in str(ei.value) and "Traceback" not in str(ei.value)
    pz = QgsVectorLayer("PointZ?crs=EPSG:32638", "pz", "memory")
    feats = []
    for k in range(3):
        f = QgsFeature()
        f.setGeometry(QgsGeometry.fromWkt("PointZ (%d %d 5)" % (400000 + 50 * k,
                                                                3600000 + 40 * (k % 2))))
        feats.append(f)
    pz.dataProvider().addFeatures(feats)
    with pytest.raises(QgsProcessingException, match="use .png"):
        processing.run("terrascene:render", {"PARCELS": lyr, "TEXTURES": csvp,
                                             "ELEVATION": pz,
                                             "OUTPUT": str(tmp_path / "x.bmp")})
    with pytest.raises(QgsProcessingException, match="ELEVATION"):
        processing.run("terrascene:render", {"PARCELS": lyr, "TEXTURES": csvp,
                                             "OUTPUT": str(tmp_path / "x.png")})


def test_algorithms_and_parameter_names(provider):
    reg = QgsApplication.processingRegistry()
    sel = reg.algorithmById("terrascene:selecttextures")
    ren = reg.algorithmById("terrascene:render")
    assert sel is not None and ren is not None
    names = {p.name() for p in ren.parameterDefinitions()}
    for n in ("PARCELS", "VEG_FIELDS", "ELEVATION", "TEXTURES", "WIDTH", "HEIGHT", "METHOD",
              "CAMERA_AZIMUTH", "CAMERA_TILT", "CAMERA_DISTANCE", "WRITE_TEXTURE_FIELD",
              "OUTPUT", "ORTHO_OUTPUT"):
        assert n in names, n
    d = {p.name(): p for p in ren.parameterDefinitions()}
    assert d["WIDTH"].defaultValue() == 1280 and d["HEIGHT"].defaultValue() == 800
    assert d["METHOD"].defaultValue() == "flatten"
    assert d["WRITE_TEXTURE_FIELD"].defaultValue() is False
    assert list(d["VEG_FIELDS"].defaultValue()) == VEG
    assert d["ORTHO_OUTPUT"].flags() & d["ORTHO_OUTPUT"].FlagOptional
    assert {p.name() for p in sel.parameterDefinitions()} >= {"PARCELS", "VEG_FIELDS",
                                                              "TEXTURES"}


# ---------------------------------------------------------------------------
# initGui / unload
# ---------------------------------------------------------------------------
def make_iface():
    from qgis.gui import QgisInterface
    mw = QMainWindow()
    iface = mock.Mock(spec=QgisInterface)
    iface.mainWindow.return_value = mw
    iface.addToolBar.side_effect = lambda name: mw.addToolBar(name)
    iface.activeLayer.return_value = None
    return iface, mw


def _flush():
    QCoreApplication.sendPostedEvents(None, QEvent.DeferredDelete)
    QCoreApplication.processEvents()


def test_init_gui_and_unload_mirror(qgis_app):
    from terrascene_qgis import classFactory
    reg = QgsApplication.processingRegistry()
    iface, mw = make_iface()
    poly = memory_parcels([[1, 0, 0, 0]])
    pts = QgsVectorLayer("PointZ?crs=EPSG:32638", "pts", "memory")
    QgsProject.instance().addMapLayers([poly, pts])
    try:
        for _round in range(2):           # load, unload, load again
            plugin = classFactory(iface)
            iface.reset_mock()
            plugin.initGui()
            assert reg.providerById("terrascene") is not None
            tb = mw.findChild(QToolBar, "TerrasceneToolbar")
            assert tb is not None and plugin.action in tb.actions()
            iface.addPluginToMenu.assert_called_once_with("&terrascene", plugin.action)
            iface.addCustomActionForLayerType.assert_called_once()
            hooked = [c.args[1] for c in iface.addCustomActionForLayer.call_args_list]
            assert hooked == [poly]                       # polygon layers only
            later = memory_parcels([[0, 1, 0, 0]])
            QgsProject.instance().addMapLayer(later)
            assert [c.args[1] for c in iface.addCustomActionForLayer.call_args_list][-1] is later
            act, lact = plugin.action, plugin.layer_action
            plugin.unload()
            _flush()
            iface.removePluginMenu.assert_called_once_with("&terrascene", act)
            iface.removeCustomActionForLayerType.assert_called_once_with(lact)
            assert mw.findChild(QToolBar, "TerrasceneToolbar") is None
            assert [a for a in mw.findChildren(QAction)
                    if a.objectName().startswith("terrascene")] == []
            assert reg.providerById("terrascene") is None
            QgsProject.instance().removeMapLayer(later.id())
    finally:
        QgsProject.instance().removeAllMapLayers()


def test_init_processing_only(qgis_app):
    from terrascene_qgis import classFactory
    plugin = classFactory(None)           # qgis_process passes iface=None
    plugin.initProcessing()
    try:
        assert QgsApplication.processingRegistry().algorithmById("terrascene:render")
    finally:
        QgsApplication.processingRegistry().removeProvider(plugin.provider)


# ---------------------------------------------------------------------------
# dialog
# ---------------------------------------------------------------------------
def test_dialog_prefill_guess_and_settings(qgis_app, sample):
    from terrascene_qgis.gui.dialog import TerrasceneDialog
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayers([parcels, elev])
    try:
        dlg = TerrasceneDialog()
        dlg.prefill(parcels)
        assert dlg.parcels.currentLayer() is parcels
        assert dlg.veg_fields() == VEG
        assert os.path.samefile(dlg.tex_csv.filePath(), str(sample / "textures.csv"))
        assert dlg.preview.count() == 4
        assert all(not dlg.preview.item(i).icon().isNull() for i in range(4))
        dlg.elev.setLayer(elev)
        dlg.width_.setValue(333)
        dlg.method.setCurrentIndex(1)
        job = dlg.collect()
        assert len(job["inputs"].parcels) == parcels.featureCount()
        assert job["inputs"].elevation[0].xyz.shape[0] == elev.featureCount()
        assert job["params"].width == 333 and job["params"].method == "projection"
        dlg2 = TerrasceneDialog()
        assert dlg2.width_.value() == 333 and dlg2.method.currentData() == "projection"
        dlg2.width_.setValue(1280)
        dlg2.method.setCurrentIndex(0)
        dlg2.save()
    finally:
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# task and dock
# ---------------------------------------------------------------------------
def sample_job(sample, **kw):
    from terrascene_qgis.core import adapters, pipeline
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, VEG),
                                  [adapters.points_from_layer(elev)],
                                  adapters.textures_from_csv(str(sample / "textures.csv")))
    params = pipeline.RenderParams(width=kw.get("width", 160), height=kw.get("height", 100),
                                   spp=1, method=kw.get("method", "flatten"))
    return parcels, inputs, params


def wait_task(task, timeout=120):
    t0 = time.time()
    from qgis.core import QgsTask
    while task.status() not in (QgsTask.Complete, QgsTask.Terminated):
        QCoreApplication.processEvents()
        time.sleep(0.01)
        assert time.time() - t0 < timeout, "task did not finish"
    for _ in range(20):
        QCoreApplication.processEvents()


@needs_render()
def test_task_runs_in_background(qgis_app, sample):
    from terrascene_qgis.core.task import RenderTask
    parcels, inputs, params = sample_job(sample)
    done = {}
    task = RenderTask(inputs, params, ["flatten", "projection"],
                      on_done=lambda t, ok: done.update(ok=ok))
    QgsApplication.taskManager().addTask(task)
    wait_task(task)
    assert done.get("ok") is True, task.error
    assert set(task.results) == {"flatten", "projection"}
    assert task.results["flatten"].rgba.shape == (100, 160, 4)
    assert len(task.selection) == parcels.featureCount()
    task.scene.close()


def test_task_cancel(qgis_app, sample):
    from terrascene_qgis.core.task import RenderTask
    parcels, inputs, params = sample_job(sample)
    done = {}
    task = RenderTask(inputs, params, on_done=lambda t, ok: done.update(ok=ok))
    task.cancel()                     # cancelled before the first progress call
    ok = task.run()
    task.finished(ok)
    # not a failure for QGIS (no "Task failed"), but no result for on_done
    assert ok is True and done["ok"] is False
    assert task.cancelled and task.error is None and task.scene is None
    assert parcels.fields().indexOf("Texture_image") < 0


@needs_render()
def test_task_cancel_while_running(qgis_app, sample):
    from qgis.core import QgsTask
    from terrascene_qgis.core.task import RenderTask
    _parcels, inputs, params = sample_job(sample, width=640, height=400)
    params.spp = 16
    done = {}
    task = RenderTask(inputs, params, on_done=lambda t, ok: done.update(ok=ok))
    seen = []
    orig = task._progress

    def prog(f, s=""):
        seen.append(f)
        if len(seen) == 3:
            task.cancel()
        return orig(f, s)

    task._progress = prog
    ends = []
    task.taskCompleted.connect(lambda: ends.append(QgsTask.Complete))
    task.taskTerminated.connect(lambda: ends.append(QgsTask.Terminated))
    QgsApplication.taskManager().addTask(task)
    wait_task(task)
    assert done.get("ok") is False and task.cancelled and task.error is None
    assert ends == [QgsTask.Complete]    # QGIS says "Task failed" for Terminated


@needs_render()
def test_dock_orbit_identify_save(qgis_app, sample, tmp_path):
    from qgis.PyQt.QtCore import QPointF
    from qgis.PyQt.QtGui import QImage, QMouseEvent
    from qgis.PyQt.QtTest import QTest
    from terrascene_qgis.core.task import RenderTask
    from terrascene_qgis.gui.dock import ResultDock
    parcels, inputs, params = sample_job(sample)
    QgsProject.instance().addMapLayer(parcels)
    task = RenderTask(inputs, params)
    assert task.run(), task.error
    dock = ResultDock()
    dock.resize(500, 420)
    dock.show()
    try:
        dock.set_result(task.scene, task.results, params, parcels)
        t = dock.render_full()            # the view's own size and quality
        vw, vh = t.params.width, t.params.height
        wait_task(dock._task)
        first = dock.results["flatten"].rgba.copy()
        assert first.shape == (vh, vw, 4) and vw <= dock.view.width()
        v = dock.view
        # identify: a pixel whose fid the render says is a parcel
        fid = dock.results["flatten"].fid
        ys, xs = np.nonzero(fid >= 0)
        y, x = int(ys[len(ys) // 2]), int(xs[len(xs) // 2])
        attrs = dock.identify(x, y)
        feat = parcels.getFeature(int(fid[y, x]))
        assert attrs["fid"] == feat.id() and attrs["corn"] == feat["corn"]
        # the fields, then L2/Linf of each mapping computed (flattening here)
        assert dock.table.rowCount() == len(parcels.fields()) + 1 + 2
        assert dock.table.item(len(parcels.fields()) + 1, 0).text() == "L2 stretch (flattening)"
        assert dock.highlight == feat.id()
        shown = dock.view.image
        c0 = shown.pixelColor(x, y)
        assert (c0.red(), c0.green()) != tuple(dock.composed()[y, x, :2])   # tinted
        # drag with the real mouse: preview while dragging, full on release
        c = v.rect().center()
        QTest.mousePress(v, Qt.LeftButton, Qt.NoModifier, c)
        for k in range(1, 6):    # QTest.mouseMove does not reach offscreen widgets
            QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseMove, QPointF(c + QPoint(
                12 * k, 0)), Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
        assert dock.results["flatten"].options.preview == 1
        QTest.mouseRelease(v, Qt.LeftButton, Qt.NoModifier, c + QPoint(60, 0))
        assert dock._task is not None
        wait_task(dock._task)
        assert dock.results["flatten"].options.preview == 0
        assert not np.array_equal(dock.results["flatten"].rgba, first)
        az = dock.orbit["azimuth"]
        assert az == pytest.approx((200 - 60 * 0.4 + 4 * 0.4 * 0) % 360, abs=30)
        cam0 = dock.camera()
        dock._wheel(1.0)
        cam1 = dock.camera()
        assert dock.orbit["zoom"] < 1.0
        d0 = np.linalg.norm(np.subtract(cam0.pos, cam0.look))
        d1 = np.linalg.norm(np.subtract(cam1.pos, cam1.look))
        assert d1 == pytest.approx(0.85 * d0, rel=1e-9)
        assert np.allclose(cam1.look, cam0.look)
        wait_task(dock._task)
        dock.reset_view()
        wait_task(dock._task)
        assert np.array_equal(dock.results["flatten"].rgba, first)
        # side by side with the projection mapping
        dock.act_side.setChecked(True)
        wait_task(dock._task)
        img = dock.composed()
        hw, hh = dock.view_size()
        assert img.shape == (hh, 2 * hw, 3) and 2 * hw <= dock.view.width()
        assert dock.fid_at(hw + x // 2, y) == int(dock.results["projection"].fid[y, x // 2])
        for ext in ("png", "jpg", "tif"):
            p = str(tmp_path / ("view.%s" % ext))
            dock.save_image(p)
            q = QImage(p)
            assert (q.width(), q.height()) == (2 * hw, hh), ext
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


# ---------------------------------------------------------------------------
# the plugin's own flow: dialog -> message bar / task -> dock -> edit buffer
# ---------------------------------------------------------------------------
def _plugin_with_sample(sample):
    from terrascene_qgis import classFactory
    iface, mw = make_iface()
    plugin = classFactory(iface)
    plugin.initGui()
    parcels = layer(str(sample / "parcels.gpkg"))
    elev = layer(str(sample / "elevation.gpkg"), "elevation")
    QgsProject.instance().addMapLayers([elev, parcels])
    dlg = plugin.open_dialog(parcels)
    dlg.elev.setLayer(elev)
    dlg.tex_csv_radio.setChecked(True)
    dlg.tex_csv.setFilePath(str(sample / "textures.csv"))   # not an earlier test's
    return iface, mw, plugin, parcels, dlg


def test_bad_dialog_input_goes_to_the_message_bar(qgis_app, sample):
    from qgis.core import Qgis
    iface, _mw, plugin, parcels, dlg = _plugin_with_sample(sample)
    try:
        for i in range(dlg.veg.count()):
            dlg.veg.item(i).setCheckState(Qt.Unchecked)
        dlg.accept()                      # validated first: the dialog stays open
        assert "no vegetation fields" in dlg.error.text() and plugin.tasks == []
        dlg.accepted.emit()               # accepted without the check: the message bar
        args = iface.messageBar().pushMessage.call_args.args
        assert "no vegetation fields" in args[1] and args[2] == Qgis.Warning
        assert plugin.tasks == []
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_dialog_task_dock_and_edit_buffer_write(qgis_app, sample):
    from qgis.core import Qgis
    iface, _mw, plugin, parcels, dlg = _plugin_with_sample(sample)
    try:
        for i in range(dlg.veg.count()):
            dlg.veg.item(i).setCheckState(Qt.Checked if dlg.veg.item(i).text() in VEG
                                          else Qt.Unchecked)
        dlg.width_.setValue(160)
        dlg.height_.setValue(100)
        dlg.spp.setCurrentIndex(0)
        dlg.write_back.setChecked(True)
        dlg.side_by_side.setChecked(False)
        dlg.accept()
        assert len(plugin.tasks) == 1
        wait_task(plugin.tasks[0])
        assert plugin.dock is not None and plugin.dock.view.image is not None
        iface.addDockWidget.assert_called_once()
        assert parcels.isEditable() and parcels.undoStack().count() == 1
        rows, _e = ogr_parcels(str(sample / "parcels.gpkg"))
        table = read_textures_csv(str(sample / "textures.csv"))
        tpath = {t[1]: t[2] for t in table}
        want = {fid: tpath[dominant(a, VEG, [t[1] for t in table])] for fid, a, _w in rows}
        got = {f.id(): f["Texture_image"] for f in parcels.getFeatures()}
        assert got == want
        last = iface.messageBar().pushMessage.call_args.args
        assert last[2] == Qgis.Success and "edit buffer" in last[1]
        parcels.rollBack()
        assert parcels.fields().indexOf("Texture_image") < 0
    finally:
        plugin.unload()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_render_with_a_dem_only(provider, tmp_path):
    import processing
    from osgeo import osr
    path = str(tmp_path / "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, 60, 20, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((399900, 10, 0, 3600150, 0, -10))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds.SetProjection(srs.ExportToWkt())
    yy, xx = np.mgrid[0:20, 0:60]
    ds.GetRasterBand(1).WriteArray((20 + 5 * np.sin(xx / 6.0) + yy * 0.3).astype(np.float32))
    ds = None
    lyr = memory_parcels([[1, 2, 3, 0], [0, 5, 1, 0], [0, 0, 0, 0], [4, 0, 0, 1]])
    out = str(tmp_path / "dem.png")
    processing.run("terrascene:render", {"PARCELS": lyr, "DEM": path,
                                         "TEXTURES": write_textures(tmp_path), "WIDTH": 96,
                                         "HEIGHT": 60, "SPP": 1, "OUTPUT": out})
    img = read_rgb(out)
    assert img.shape == (60, 96, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 20


@needs_render()
def test_algorithms_chain_in_a_model(provider, sample, tmp_path):
    """selecttextures -> render inside a Processing model (the model builder's
    object), run like any algorithm."""
    import processing
    from qgis.core import (QgsProcessingContext, QgsProcessingFeedback,
                           QgsProcessingModelAlgorithm, QgsProcessingModelChildAlgorithm,
                           QgsProcessingModelChildParameterSource as Src,
                           QgsProcessingModelParameter, QgsProcessingParameterVectorLayer)
    m = QgsProcessingModelAlgorithm("terrascene chain", "tests")
    m.addModelParameter(QgsProcessingParameterVectorLayer("parcels", "parcels"),
                        QgsProcessingModelParameter("parcels"))
    sel = QgsProcessingModelChildAlgorithm("terrascene:selecttextures")
    sel.setChildId("sel")
    sel.addParameterSources("PARCELS", [Src.fromModelParameter("parcels")])
    sel.addParameterSources("TEXTURES", [Src.fromStaticValue(str(sample / "textures.csv"))])
    m.addChildAlgorithm(sel)
    ren = QgsProcessingModelChildAlgorithm("terrascene:render")
    ren.setChildId("ren")
    ren.addParameterSources("PARCELS", [Src.fromChildOutput("sel", "OUTPUT")])
    ren.addParameterSources("ELEVATION", [Src.fromStaticValue(str(sample / "elevation.gpkg"))])
    ren.addParameterSources("TEXTURES", [Src.fromStaticValue(str(sample / "textures.csv"))])
    for k, v in (("WIDTH", 96), ("HEIGHT", 60), ("SPP", 1)):
        ren.addParameterSources(k, [Src.fromStaticValue(v)])
    out = str(tmp_path / "model.png")
    ren.addParameterSources("OUTPUT", [Src.fromStaticValue(out)])
    m.addChildAlgorithm(ren)
    lyr = layer(str(sample / "parcels.gpkg"))
    ctx = QgsProcessingContext()
    fb = QgsProcessingFeedback()
    ok, _res = m.run({"parcels": lyr}, ctx, fb)
    assert ok
    assert read_rgb(out).shape == (60, 96, 3)
    assert lyr.fields().indexOf("Texture_image") >= 0


# ---------------------------------------------------------------------------
# one view request (trs_view): the dock and Processing frame the scene
# ---------------------------------------------------------------------------
def _sample_scene_and_fids(sample, parcels):
    from terrascene_qgis.core import pipeline
    _p, inputs, params = sample_job(sample, width=320, height=200)
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    return scene, params, {f.id() for f in parcels.getFeatures()}


@needs_render()
def test_dock_orbit_keeps_every_parcel_in_frame(qgis_app, sample):
    """Orbiting the dock to 0/90/180/270 at the default tilt keeps the whole
    sample in view: every parcel id is in the id buffer (the old pivot, the
    default camera's look point, lost half the farm at azimuth 20)."""
    from terrascene_qgis.core import pipeline
    from terrascene_qgis.gui.dock import ResultDock
    parcels = layer(str(sample / "parcels.gpkg"))
    scene, params, fids = _sample_scene_and_fids(sample, parcels)
    dock = ResultDock()
    dock.resize(560, 700)                  # a dock taller than wide: a narrow frame
    dock.show()
    try:
        res = pipeline.render(scene, params)
        dock.set_result(scene, {"flatten": res}, params, parcels)
        scene = None    # the dock owns it
        for az in (0, 90, 180, 270, 20):
            dock.orbit["azimuth"] = float(az)
            dock.orbit["tilt"] = 55.0
            dock.render_now(False)         # the dock's own image (its size and aspect)
            r = dock.results["flatten"]
            seen = set(np.unique(r.fid[r.fid >= 0]).tolist())
            assert fids <= seen, (az, sorted(fids - seen))
            # and the parcels are centred left to right
            ys, xs = np.nonzero(r.fid >= 0)
            assert abs(xs.mean() / r.fid.shape[1] - 0.5) < 0.12, az
    finally:
        if scene is not None:
            scene.close()
        dock.release()
        dock.deleteLater()


@needs_render()
@pytest.mark.parametrize("given", [{"CAMERA_AZIMUTH": 20}, {"CAMERA_TILT": 30},
                                   {"CAMERA_AZIMUTH": 120, "CAMERA_TILT": 70}])
def test_processing_partial_camera_frames_every_parcel(provider, sample, given):
    """Processing given only an azimuth (or a tilt) frames the scene like the
    default view instead of keeping the default distance about a new target."""
    from qgis.core import QgsProcessingContext
    from terrascene_qgis.core import pipeline
    parcels = layer(str(sample / "parcels.gpkg"))
    alg = QgsApplication.processingRegistry().createAlgorithmById("terrascene:render")
    params = alg._params(dict({"WIDTH": 320, "HEIGHT": 200, "SPP": 1}, **given),
                         QgsProcessingContext())
    scene, _p, fids = _sample_scene_and_fids(sample, parcels)
    try:
        cam = pipeline.camera_for(scene, params)
        view = scene.view_from_camera(cam)
        for k, v in given.items():
            assert getattr(view, k.split("_")[1].lower()) == pytest.approx(v, abs=1e-9)
        r = pipeline.render(scene, params, camera=cam)
        seen = set(np.unique(r.fid[r.fid >= 0]).tolist())
        assert fids <= seen, sorted(fids - seen)
    finally:
        scene.close()


# ---------------------------------------------------------------------------
# one texture-table rule: the plugin reads tables through the library
# ---------------------------------------------------------------------------
def test_texture_table_one_rule_for_files_and_layers(qgis_app, tmp_path):
    """A CSV read by path, the same table as a GeoPackage path and as a QGIS
    layer give the same rows (the library's rule); column aliases that the
    plugin once accepted and the CLI refused are refused everywhere."""
    from terrascene_qgis.core import adapters
    p = tmp_path / "t.csv"
    p.write_text("id,vegetation,path\n7,corn,img/c.png\n,,\n9, wheat ,/abs/w.png\n")
    a = adapters.textures_from_file(str(p))
    assert (a.ids, a.vegetation) == ([7, 9], ["corn", "wheat"])
    assert a.paths == [str(tmp_path / "img" / "c.png"), "/abs/w.png"]
    gp = str(tmp_path / "t.gpkg")
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(gp)
    lyr = ds.CreateLayer("textures", geom_type=ogr.wkbNone)
    lyr.CreateField(ogr.FieldDefn("id", ogr.OFTInteger))
    for name in ("vegetation", "path"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTString))
    for tid, veg, path in ((7, "corn", "img/c.png"), (9, "wheat", "/abs/w.png")):
        f = ogr.Feature(lyr.GetLayerDefn())
        f["id"], f["vegetation"], f["path"] = tid, veg, path
        lyr.CreateFeature(f)
    ds = None
    b = adapters.textures_from_file(gp)
    c = adapters.textures_from_value(QgsVectorLayer(gp + "|layername=textures", "t", "ogr"))
    for t in (b, c):
        assert (t.ids, t.vegetation, t.paths) == (a.ids, a.vegetation, a.paths)
    alias = tmp_path / "alias.csv"
    alias.write_text("texture_id,veg,image\n1,corn,c.png\n")
    with pytest.raises(adapters.InputProblem, match="no column 'vegetation'"):
        adapters.textures_from_file(str(alias))
    mem = QgsVectorLayer("None?field=veg:string&field=image:string", "m", "memory")
    with pytest.raises(adapters.InputProblem, match="no column 'vegetation'"):
        adapters.textures_from_layer(mem)


@needs_render()
def test_processing_textures_as_geopackage_path(provider, sample, tmp_path):
    """TEXTURES given as a GeoPackage path is read as a table, not as CSV
    (it was parsed as CSV: a UTF-8 decode error)."""
    import processing
    rows = read_textures_csv(str(sample / "textures.csv"))
    gp = str(tmp_path / "tex.gpkg")
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(gp)
    lyr = ds.CreateLayer("textures", geom_type=ogr.wkbNone)
    for name in ("id", "vegetation", "path"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTString))
    for tid, veg, path in rows:
        f = ogr.Feature(lyr.GetLayerDefn())
        f["id"], f["vegetation"] = str(tid), veg
        f["path"] = os.path.join(str(sample), path) if not os.path.isabs(path) else path
        lyr.CreateFeature(f)
    ds = None
    out = str(tmp_path / "r.png")
    processing.run("terrascene:render", {
        "PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
        "TEXTURES": gp, "WIDTH": 80, "HEIGHT": 50, "SPP": 1, "OUTPUT": out})
    assert read_rgb(out).shape == (50, 80, 3)


# ---------------------------------------------------------------------------
# one stage runner: the progress bar follows the time
# ---------------------------------------------------------------------------
def _dem_farm(tmp_path, n=800, cell=5.0, grid=10):
    """A DEM-like scene: an n x n raster of `cell` m (rolling land with
    field-scale relief, UTM 38N) under grid x grid square parcels."""
    from osgeo import osr
    X0, Y1 = 400000.0, 3600000.0 + n * cell
    gy, gx = np.mgrid[0:n, 0:n]
    gx = X0 + (gx + 0.5) * cell
    gy = Y1 - (gy + 0.5) * cell
    z = (30 + 12 * np.sin(gx / 400.0) * np.cos(gy / 520.0) + 4 * np.sin(gx / 90.0 + gy / 110.0)
         + 1.5 * np.sin(gx / 9.0) * np.cos(gy / 11.0))
    path = str(tmp_path / "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, n, n, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((X0, cell, 0, Y1, 0, -cell))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    lyr = QgsVectorLayer("Polygon?crs=EPSG:32638&field=corn:double&field=wheat:double"
                         "&field=barley:double&field=unused:double", "farm", "memory")
    side = (n * cell - 200.0) / grid
    feats = []
    for k in range(grid * grid):
        r, c = divmod(k, grid)
        x0, y0 = X0 + 100 + c * side, 3600000.0 + 100 + r * side
        f = QgsFeature(lyr.fields())
        f.setGeometry(QgsGeometry.fromPolygonXY([[QgsPointXY(x0, y0), QgsPointXY(x0 + side, y0),
                                                  QgsPointXY(x0 + side, y0 + side),
                                                  QgsPointXY(x0, y0 + side)]]))
        f.setAttributes([float(k % 4 == j) for j in range(4)])
        feats.append(f)
    assert lyr.dataProvider().addFeatures(feats)[0]
    return lyr, path


@needs_render()
def test_task_progress_follows_elapsed_time_on_a_dem_scene(qgis_app, tmp_path):
    """The plugin's render task on a DEM scene: at every progress callback the
    fraction shown is within 15 percentage points of the elapsed-time share
    (the old fixed split reached 80 % in the first seconds and sat there).
    Time is measured twice, wall clock and the process's CPU time: on a
    machine shared with other jobs the wall-clock shares are distorted by
    them, so the test passes when either measure is within the bound; on a
    machine busier than its cores it only asserts 35 points (the old split
    was 60-80 off) and skips the fine bound, saying so: timing never fails a
    test."""
    from qgis.core import QgsRasterLayer
    from terrascene_qgis.core import adapters, pipeline
    from terrascene_qgis.core.task import RenderTask
    parcels, dem_path = _dem_farm(tmp_path)
    dem = QgsRasterLayer(dem_path, "dem")
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, VEG),
                                  [adapters.elevation_from_layer(dem)],
                                  adapters.textures_from_file(write_textures(tmp_path)))
    params = pipeline.RenderParams(width=640, height=400, spp=4)
    rec = []

    class Timed(RenderTask):
        def _progress(self, fraction, stage=""):
            rec.append((time.perf_counter(), fraction, stage, time.process_time()))
            return super()._progress(fraction, stage)
    task = Timed(inputs, params)
    t0, c0 = time.perf_counter(), time.process_time()
    assert task.run(), task.error
    t1, c1 = time.perf_counter(), time.process_time()
    assert len(rec) > 10
    worst = max(rec, key=lambda r: abs(r[1] - (r[0] - t0) / (t1 - t0)))
    err = abs(worst[1] - (worst[0] - t0) / (t1 - t0))
    worst_cpu = max(rec, key=lambda r: abs(r[1] - (r[3] - c0) / (c1 - c0)))
    err_cpu = abs(worst_cpu[1] - (worst_cpu[3] - c0) / (c1 - c0))
    print("progress: %d callbacks over %.2f s (%d triangles), worst %.3f at %r (wall), "
          "%.3f at %r (CPU time)" % (len(rec), t1 - t0, task.scene.info().tin_triangles, err,
                                     worst[2], err_cpu, worst_cpu[2]))
    task.scene.close()
    prev = None
    for t, f, st, c in rec:   # the stage boundaries, for the log
        if st != prev:
            print("  %-24s elapsed %.3f cpu %.3f shown %.3f" % (st, (t - t0) / (t1 - t0),
                                                              (c - c0) / (c1 - c0), f))
            prev = st
    # the old fixed split was 0.6-0.8 off: caught on any machine
    assert min(err, err_cpu) <= 0.35, (worst, worst_cpu)
    load = os.getloadavg()[0]
    if min(err, err_cpu) > 0.15 and load > (os.cpu_count() or 1):
        pytest.skip("machine loaded (load %.1f on %d cores): the 15-point bound is not judged "
                    "(wall %.3f, CPU %.3f)" % (load, os.cpu_count() or 1, err, err_cpu))
    assert min(err, err_cpu) <= 0.15, (worst, worst_cpu)
