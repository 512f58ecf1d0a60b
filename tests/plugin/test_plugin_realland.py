"""The Processing algorithms on messy real-land-like data (issue 19's QA):
tests/tools/realland.py's folder (parcels in Web Mercator in a GeoPackage
with non-ASCII folder, file and layer names; survey points in UTM 38N;
RGB and RGBA textures), through processing.run as QGIS runs them.

Expected values come from the inputs (the areas in the table) read back
with OGR, never from a previous run.
GPL-2.0-or-later.
"""
import os
import shutil
import sys

import pytest
from osgeo import gdal, ogr

from conftest import ROOT, needs_render

sys.path.insert(0, os.path.join(ROOT, "tests", "tools"))
import realland  # noqa: E402

from qgis.core import QgsProcessingException, QgsVectorLayer  # noqa: E402

gdal.UseExceptions()
ogr.UseExceptions()
VEG = list(realland.VEG)


def dominant(areas, table_order):
    """The README's rule, here: the largest area; ties to the earlier table
    row; all zero / NULL: unused."""
    best, bv = None, 0.0
    for v in table_order:
        a = areas.get(v)
        if a is not None and a > bv:
            best, bv = v, a
    return best or "unused"


@pytest.fixture
def land(tmp_path):
    d, _ = realland.make(tmp_path)
    return d


def ogr_values(path, layer, field):
    ds = ogr.Open(str(path))
    lyr = ds.GetLayerByName(layer) if layer else ds.GetLayer(0)
    idx = lyr.GetLayerDefn().GetFieldIndex(field)
    return {f.GetFID(): (f.GetField(idx) if idx >= 0 else "<no field>") for f in lyr}


def expected_paths(folder):
    """fid -> the absolute image path the rule gives, from realland's table."""
    order = [v for v, _, _, _ in realland.TABLE]
    img = {v: str(folder / "images é" / name) for v, _, _, name in realland.TABLE}
    return {fid: img[dominant(areas, order)] for fid, _, areas in realland.parcels()}


def shapefile_of(land, tmp_path):
    shp = tmp_path / "parcelles été.shp"
    gdal.VectorTranslate(str(shp), str(land / "parcelles été.gpkg"), format="ESRI Shapefile",
                         layers=[realland.LAYER])
    return shp


@needs_render()
def test_selecttextures_on_a_shapefile_refuses_a_path_it_would_cut(provider, land, tmp_path):
    """Processing selecttextures wrote through QGIS's data provider: on a
    Shapefile a 400-byte image path was cut to 254 bytes and reported as
    written (the CLI refuses it: nothing written), and the non-ASCII paths
    went into the .dbf in QGIS's guessed 8-bit encoding with no .cpg, so
    OGR and the CLI read other text.  Now the library's write-back: refused
    naming the limit with the files unchanged, or UTF-8 with a .cpg."""
    import processing
    deep = tmp_path.joinpath(*["dossier très long " * 6] * 3)
    deep.mkdir(parents=True)
    shutil.copytree(land / "images é", deep / "images é")
    shutil.copy(land / "textures.csv", deep / "textures.csv")
    shp = shapefile_of(land, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    lyr = QgsVectorLayer(str(shp), "parcelles", "ogr")
    assert lyr.isValid()
    with pytest.raises(QgsProcessingException, match="254"):
        processing.run("terrascene:selecttextures",
                       {"PARCELS": lyr, "TEXTURES": str(deep / "textures.csv"), "VEG_FIELDS": VEG})
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    assert lyr.fields().indexOf("Texture_im") < 0
    # paths that fit: every parcel's path, as OGR reads the file, and as the layer shows it
    res = processing.run("terrascene:selecttextures",
                         {"PARCELS": lyr, "TEXTURES": str(land / "textures.csv"), "VEG_FIELDS": VEG})
    assert res["COUNT"] == len(realland.parcels())
    want = {fid - 1: p for fid, p in expected_paths(land).items()}  # a Shapefile counts fids from 0
    assert (tmp_path / "parcelles été.cpg").read_text().strip().upper() in ("UTF-8", "UTF8")
    assert ogr_values(shp, None, "Texture_im") == want
    assert {f.id(): f["Texture_im"] for f in lyr.getFeatures()} == want


@needs_render()
def test_selecttextures_on_the_non_ascii_geopackage_layer(provider, land):
    """The GeoPackage with non-ASCII folder, file and layer names, by the
    fids QGIS shows; a second run updates the same field."""
    import processing
    gpkg = land / "parcelles été.gpkg"
    lyr = QgsVectorLayer("%s|layername=%s" % (gpkg, realland.LAYER), "parcelles", "ogr")
    assert lyr.isValid()
    for _ in range(2):
        res = processing.run("terrascene:selecttextures",
                             {"PARCELS": lyr, "TEXTURES": str(land / "textures.csv"), "VEG_FIELDS": VEG})
        assert res["COUNT"] == len(realland.parcels())
    want = expected_paths(land)
    assert ogr_values(gpkg, realland.LAYER, "Texture_image") == want
    assert {f.id(): f["Texture_image"] for f in lyr.getFeatures()} == want
    assert sum(n.startswith("Texture") for n in lyr.fields().names()) == 1


@needs_render()
@pytest.mark.parametrize("dem", [False, True], ids=["points", "dem"])
def test_processing_tin_tags_triangles_by_the_parcel_under_them(provider, tmp_path, dem):
    """terrascene:tin on the Web Mercator parcels with UTM survey points, or
    the DEM in degrees with a nodata hole: the triangles are the CLI's
    (`tin -o`), and each one's parcel_fid is the parcel OGR finds under its
    centroid, -1 outside them as the help and README say (it wrote the
    core's -2)."""
    import processing
    from osgeo import osr
    from qgis.core import QgsRasterLayer
    d, inputs = realland.make(tmp_path, dem=dem)
    params = {"PARCELS": QgsVectorLayer("%s|layername=%s" % (d / "parcelles été.gpkg", realland.LAYER), "p", "ogr"),
              "VEG_FIELDS": VEG, "OUTPUT": str(tmp_path / "tin.gpkg")}
    if dem:
        params["DEM"] = QgsRasterLayer(str(d / "mnt 4326.tif"), "mnt")
    else:
        params["ELEVATION"] = QgsVectorLayer(str(d / "relevés utm.gpkg"), "relevés", "ogr")
    res = processing.run("terrascene:tin", params)
    ds = ogr.Open(str(tmp_path / "tin.gpkg"))
    lyr = ds.GetLayer(0)
    assert lyr.GetSpatialRef().GetAuthorityCode(None) == "32638"
    tris = [(f.GetField("parcel_fid"), f.GetGeometryRef().Clone()) for f in lyr]
    assert len(tris) == res["TRIANGLES"] > 1000
    # the CLI's TIN of the same inputs: the same triangles
    import subprocess
    r = subprocess.run([os.path.join(ROOT, "build", "terrascene"), "tin", *inputs, "-o", str(tmp_path / "cli.gpkg")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    cds = ogr.Open(str(tmp_path / "cli.gpkg"))
    key = lambda g: tuple(sorted(tuple(round(c, 6) for c in g.GetGeometryRef(0).GetPoint(i)) for i in range(3)))  # noqa: E731
    assert sorted(key(g) for _, g in tris) == sorted(key(f.GetGeometryRef()) for f in cds.GetLayerByName("tin"))
    # the parcels, taken to UTM 38N by OGR
    t = osr.CoordinateTransformation(realland.srs(3857), realland.srs(32638))
    pds = ogr.Open(str(d / "parcelles été.gpkg"))
    polys = []
    for f in pds.GetLayerByName(realland.LAYER):
        g = f.GetGeometryRef().Clone()
        g.AssignSpatialReference(None)
        g.Transform(t)
        polys.append((f.GetFID(), g))
    fids = set()
    for fid, g in tris:
        c = g.Centroid()
        under = [pf for pf, pg in polys if pg.Contains(c)]
        assert fid == (under[0] if under else -1), (fid, under)
        fids.add(fid)
    assert -1 in fids and -2 not in fids and len(fids) == len(polys) + 1


@needs_render()
def test_selecttextures_refuses_while_another_layer_edits_the_file(provider, land, tmp_path):
    """The same Shapefile loaded twice, the second layer in edit mode with a
    change not yet saved, Processing writing the textures through the first.
    Either write loses something at that layer's save: the library's
    (a checked copy renamed over the file) left the editing provider on the
    old file, so the user's edit was gone (rice 10 instead of 77); QGIS's
    provider path (main) rewrote the .dbf with the fields the editing layer
    knew, so the texture field was gone.  Now refused, naming the editing
    layer, the file unchanged; after the user saves, the write goes through
    and the file holds both."""
    import processing
    from qgis.core import QgsProject
    shp = shapefile_of(land, tmp_path)
    a = QgsVectorLayer(str(shp), "parcelles", "ogr")
    b = QgsVectorLayer(str(shp), "parcelles (edit)", "ogr")
    assert a.isValid() and b.isValid()
    QgsProject.instance().addMapLayers([a, b])
    try:
        rice = b.fields().indexOf("rice")
        assert rice >= 0
        assert b.startEditing()
        assert b.changeAttributeValue(0, rice, 77.0)
        before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
        args = {"PARCELS": a, "TEXTURES": str(land / "textures.csv"), "VEG_FIELDS": VEG}
        with pytest.raises(QgsProcessingException, match=r"parcelles \(edit\)' is editing"):
            processing.run("terrascene:selecttextures", args)
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
        assert b.commitChanges(), b.commitErrors()
        res = processing.run("terrascene:selecttextures", args)
        assert res["COUNT"] == len(realland.parcels())
        # the rule on the saved table: the large parcel (fid 0 here) now rice
        order = [v for v, _, _, _ in realland.TABLE]
        img = {v: str(land / "images é" / name) for v, _, _, name in realland.TABLE}
        want = {}
        for fid, _, areas in realland.parcels():
            areas = dict(areas, rice=77.0) if fid == 1 else areas
            want[fid - 1] = img[dominant(areas, order)]
        assert want[0] == img["rice"]
        assert ogr_values(shp, None, "Texture_im") == want
        assert ogr_values(shp, None, "rice")[0] == 77.0
        # the other layer of the file shows the new field too
        assert {f.id(): f["Texture_im"] for f in b.getFeatures()} == want
    finally:
        QgsProject.instance().removeMapLayers([a.id(), b.id()])
