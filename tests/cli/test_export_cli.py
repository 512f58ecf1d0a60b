"""CLI tests of `terrascene export` (glTF 2.0 / GLB, textured OBJ).

The GLB and glTF are read back here by a small reader of our own (struct +
numpy over the glTF 2.0 layout, not the writer's code) and checked against
independent outputs: the triangles and surface area of each parcel against
`tin -o X.obj` (double-precision OBJ), the texture coordinates against
`flatten -o X.obj`, and the georeference (origin + CRS in the asset's
extras) by putting vertices back into the working CRS.  The Khronos glTF
Validator (npm gltf-validator, pinned in core/web/package.json, installed
by `make web-deps`) must report 0 errors and 0 warnings on the sample's GLB
and glTF and on a generated steep scene.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_export_cli.py
GPL-2.0-or-later.
"""
import json
import math
import os
import shutil
import struct
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from osgeo import ogr, osr
from scipy.spatial import cKDTree

ogr.UseExceptions()
osr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
INPUTS = ["--parcels", str(SAMPLE / "parcels.gpkg") + ":parcels", "--veg", "corn,wheat,barley,unused",
          "--elevation", SAMPLE / "elevation.gpkg", "--textures", SAMPLE / "textures.csv", "--quiet"]
TEXFILE = {"corn": "corn.png", "wheat": "wheat.png", "barley": "barley.png", "unused": "soil.png"}
VALIDATOR = ROOT / "tests" / "tools" / "gltf_validate.mjs"
sys.path.insert(0, str(ROOT / "tests" / "tools"))
from gltf_check import validate  # noqa: E402

pytestmark = pytest.mark.skipif(not BIN.exists() or not SAMPLE.exists(),
                                reason="build/terrascene or samples/hilla missing")


def run(*args, check=True):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=600)
    if check:
        assert r.returncode == 0, r.stderr
    return r


# ---- an independent glTF reader ----------------------------------------------------------
COMP = {5126: ("<f4", 4), 5125: ("<u4", 4), 5123: ("<u2", 2), 5121: ("u1", 1)}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_gltf(path):
    """(json, [buffer bytes]) of a .glb or .gltf."""
    path = Path(path)
    data = path.read_bytes()
    if path.suffix == ".glb":
        magic, version, length = struct.unpack_from("<III", data, 0)
        assert magic == 0x46546C67 and version == 2 and length == len(data)
        off, doc, bins = 12, None, []
        while off < length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if ctype == 0x4E4F534A:
                doc = json.loads(chunk.decode("utf-8"))
            elif ctype == 0x004E4942:
                bins.append(chunk)
            off += 8 + clen
        return doc, bins
    doc = json.loads(data.decode("utf-8"))
    from urllib.parse import unquote
    bins = [(path.parent / unquote(b["uri"])).read_bytes() for b in doc["buffers"]]
    return doc, bins


def accessor(doc, bins, i):
    a = doc["accessors"][i]
    bv = doc["bufferViews"][a["bufferView"]]
    dt, size = COMP[a["componentType"]]
    n = NCOMP[a["type"]]
    start = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
    arr = np.frombuffer(bins[bv["buffer"]], dtype=dt, count=a["count"] * n, offset=start)
    return arr.reshape(a["count"], n) if n > 1 else arr


def nodes_by_name(doc):
    return {n["name"]: n for n in doc["nodes"]}


def tri_area(p):
    """Areas of triangles p (n, 3, 3)."""
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def read_obj(path):
    """v, vt, groups {name: {"mtl", "f": [[(v, vt|None) x 3]]}}, mtllib."""
    v, vt, groups, mtllib, cur = [], [], {}, None, None
    with open(path) as fh:
        for line in fh:
            s = line.split()
            if not s or s[0].startswith("#"):
                continue
            if s[0] == "v":
                v.append([float(x) for x in s[1:4]])
            elif s[0] == "vt":
                vt.append([float(x) for x in s[1:3]])
            elif s[0] == "mtllib":
                mtllib = s[1]
            elif s[0] == "g":
                cur = groups.setdefault(s[1], {"mtl": None, "f": []})
            elif s[0] == "usemtl":
                cur["mtl"] = s[1]
            elif s[0] == "f":
                face = []
                for c in s[1:]:
                    parts = c.split("/")
                    face.append((int(parts[0]) - 1, int(parts[1]) - 1 if len(parts) > 1 and parts[1] else None))
                cur["f"].append(face)
    return np.array(v), np.array(vt), groups, mtllib


def world_positions(doc, pos):
    """glTF frame (x east, y up, z south, relative) -> working CRS, by the asset's extras."""
    ex = doc["asset"]["extras"]
    o = ex["origin"]
    e = ex["exaggeration"]
    p = pos.astype(np.float64)
    return np.column_stack([o[0] + p[:, 0], o[1] - p[:, 2], o[2] + p[:, 1] / e])


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    run("export", *INPUTS, "-o", d / "scene.glb")
    (d / "gltf").mkdir()
    run("export", *INPUTS, "-o", d / "gltf" / "scene.gltf")
    (d / "obj").mkdir()
    run("export", *INPUTS, "-o", d / "obj" / "scene.obj")
    run("tin", *INPUTS, "-o", d / "tin.obj")
    run("flatten", *INPUTS, "--method", "flatten", "-o", d / "flat.obj")
    run("flatten", *INPUTS, "--method", "projection", "-o", d / "proj.obj")
    return d




def test_validator_sample_glb_and_gltf(out):
    rep = validate(out / "scene.glb")
    assert rep["info"]["hasTextures"] and rep["info"]["totalTriangleCount"] > 1000
    rep2 = validate(out / "gltf" / "scene.gltf")
    assert rep2["info"]["totalTriangleCount"] == rep["info"]["totalTriangleCount"]


def test_validator_catches_a_broken_glb(out, tmp_path):
    """The validator run is a real check: a GLB whose accessor overruns its view fails."""
    doc, bins = read_gltf(out / "scene.glb")
    doc["accessors"][0]["count"] += 1000
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    b = bins[0]
    glb = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(b)) + \
        struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(b), 0x004E4942) + b
    (tmp_path / "bad.glb").write_bytes(glb)
    if shutil.which("node") is None:
        pytest.skip("node is not installed")
    r = subprocess.run(["node", str(VALIDATOR), str(tmp_path / "bad.glb")], capture_output=True, text=True,
                       timeout=300)
    assert json.loads(r.stdout)["numErrors"] > 0


def test_parcel_nodes_match_tin_output(out):
    """Per parcel node: triangle count and surface area equal `tin -o` output's group."""
    doc, bins = read_gltf(out / "scene.glb")
    tv, _, tgroups, _ = read_obj(out / "tin.obj")
    nodes = nodes_by_name(doc)
    names = [n for n in tgroups]
    assert set(names) == set(nodes), set(names) ^ set(nodes)
    for name in names:
        faces = np.array([[c[0] for c in f] for f in tgroups[name]["f"]])
        ref_area = tri_area(tv[faces]).sum()
        mesh = doc["meshes"][nodes[name]["mesh"]]
        ntri, area = 0, 0.0
        for prim in mesh["primitives"]:
            assert prim["mode"] == 4
            pos = accessor(doc, bins, prim["attributes"]["POSITION"]).astype(np.float64)
            idx = accessor(doc, bins, prim["indices"]).reshape(-1, 3)
            ntri += len(idx)
            area += tri_area(pos[idx]).sum()
        assert ntri == len(faces), name
        assert area == pytest.approx(ref_area, rel=1e-5), name
        if name != "outside":
            assert nodes[name]["extras"]["fid"] == int(name.split("_")[1])


def test_uvs_match_flatten_obj(out):
    """TEXCOORD_0 (flatten) and TEXCOORD_1 (projection) equal `flatten -o`'s vt within 1e-6
    at the same vertex, per parcel surface (glTF stores v downwards: 1 - v)."""
    doc, bins = read_gltf(out / "scene.glb")
    assert doc["asset"]["extras"]["mappings"] == ["flatten", "projection"]
    nodes = nodes_by_name(doc)
    for which, objname in ((0, "flat.obj"), (1, "proj.obj")):
        fv, fvt, fgroups, _ = read_obj(out / objname)
        tree = cKDTree(fv[:, :2])
        checked = 0
        for name, node in nodes.items():
            if name == "outside":
                continue
            prims = doc["meshes"][node["mesh"]]["primitives"]
            for k, prim in enumerate(prims):
                g = fgroups[name if len(prims) == 1 else "%s_%d" % (name, k + 1)]
                vt_of = {}
                for f in g["f"]:
                    for vi, ti in f:
                        vt_of[vi] = fvt[ti]
                pos = world_positions(doc, accessor(doc, bins, prim["attributes"]["POSITION"]))
                uv = accessor(doc, bins, prim["attributes"]["TEXCOORD_%d" % which]).astype(np.float64)
                dist, near = tree.query(pos[:, :2])
                assert dist.max() < 1e-3, name
                ref = np.array([vt_of[i] for i in near])
                assert np.abs(uv[:, 0] - ref[:, 0]).max() < 1e-6, name
                assert np.abs((1.0 - uv[:, 1]) - ref[:, 1]).max() < 1e-6, name
                checked += len(uv)
        assert checked > 1000


def test_georeference_puts_vertices_back(out):
    """origin + CRS from the asset's extras: every vertex within 1 mm of the TIN's (double) vertex;
    the WKT is the working CRS; axes x east, y up, z south."""
    doc, bins = read_gltf(out / "scene.glb")
    ex = doc["asset"]["extras"]
    with open(out / "tin.obj") as fh:
        fh.readline()
        header = fh.readline()
    work = osr.SpatialReference()
    work.SetFromUserInput(ex["crs"])
    wkt = osr.SpatialReference()
    wkt.ImportFromWkt(ex["crs_wkt"])
    assert wkt.IsSame(work)
    assert ex["epsg"] == 32638 and "EPSG:32638" in open(out / "tin.obj").readline()
    assert ex["z_scale"] == 1 and ex["exaggeration"] == 1
    assert "x east, y up, z south" in ex["axes"]
    tv, _, _, _ = read_obj(out / "tin.obj")
    tree = cKDTree(tv)
    worst = 0.0
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            p = world_positions(doc, accessor(doc, bins, prim["attributes"]["POSITION"]))
            d, _ = tree.query(p)
            worst = max(worst, d.max())
    assert worst < 1e-3
    # the land is the right way round: north (+Y) is glTF -z, up is +y (normals point up)
    for mesh in doc["meshes"]:
        n = accessor(doc, bins, mesh["primitives"][0]["attributes"]["NORMAL"])
        assert np.all(n[:, 1] > 0.5)
        assert np.abs(np.linalg.norm(n, axis=1) - 1).max() < 1e-5


def test_parcel_extras_areas_from_the_layer(out):
    """Node extras carry the layer's vegetation areas (read here with OGR) and the selection."""
    doc, _ = read_gltf(out / "scene.glb")
    nodes = nodes_by_name(doc)
    ds = ogr.Open(str(SAMPLE / "parcels.gpkg"))
    lyr = ds.GetLayerByName("parcels")
    n = 0
    for f in lyr:
        ex = nodes["parcel_%d" % f.GetFID()]["extras"]
        for veg in ("corn", "wheat", "barley", "unused"):
            val = f.GetField(veg)
            assert (ex["areas"][veg] is None) if val is None else ex["areas"][veg] == pytest.approx(val)
        vals = {v: (f.GetField(v) or 0.0) for v in ("corn", "wheat", "barley", "unused")}
        best = max(vals.values())
        if best > 0:
            assert vals[ex["vegetation"]] == best
        assert ex["stretch"]["flatten"]["l2"] >= 1 - 1e-9
        assert ex["stretch"]["flatten"]["l2"] <= ex["stretch"]["projection"]["l2"] + 1e-9
        n += 1
    assert n == sum(1 for k in nodes if k.startswith("parcel_"))


def test_materials_embedded_textures_repeat(out):
    doc, bins = read_gltf(out / "scene.glb")
    assert doc["samplers"][0]["wrapS"] == 10497 and doc["samplers"][0]["wrapT"] == 10497
    names = {m["name"] for m in doc["materials"]}
    assert {"corn", "wheat", "barley", "ground"} <= names
    for img in doc["images"]:
        bv = doc["bufferViews"][img["bufferView"]]
        data = bins[0][bv["byteOffset"]: bv["byteOffset"] + bv["byteLength"]]
        if img["name"] != "ground":
            assert data == (SAMPLE / "textures" / TEXFILE[img["name"]]).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    out_node = nodes_by_name(doc)["outside"]
    mat = doc["materials"][doc["meshes"][out_node["mesh"]]["primitives"][0]["material"]]
    assert mat["name"] == "ground"


def test_gltf_matches_glb(out):
    d1, b1 = read_gltf(out / "scene.glb")
    d2, b2 = read_gltf(out / "gltf" / "scene.gltf")
    for i in range(len(d1["accessors"])):
        assert np.array_equal(accessor(d1, b1, i), accessor(d2, b2, i))
    for img in d2["images"]:
        assert (out / "gltf" / img["uri"]).exists()


def test_textured_obj(out):
    """OBJ + MTL: map_Kd names copies beside it; parcels' vt equal flatten -o's; outside grouped."""
    v, vt, groups, mtllib = read_obj(out / "obj" / "scene.obj")
    fv, fvt, fgroups, _ = read_obj(out / "flat.obj")
    tv, _, tgroups, _ = read_obj(out / "tin.obj")
    assert mtllib == "scene.mtl"
    mats = {}
    cur = None
    for line in open(out / "obj" / "scene.mtl"):
        s = line.split()
        if s and s[0] == "newmtl":
            cur = s[1]
        elif s and s[0] == "map_Kd":
            mats[cur] = s[1]
    assert {"corn", "wheat", "barley", "ground"} <= set(mats)
    for m, f in mats.items():
        p = out / "obj" / f
        assert p.exists() and "/" not in f
        if m != "ground":
            assert p.read_bytes() == (SAMPLE / "textures" / TEXFILE[m]).read_bytes()
    assert "outside" in groups and len(groups["outside"]["f"]) == len(tgroups["outside"]["f"])
    assert groups["outside"]["mtl"] == "ground"
    for name, g in fgroups.items():
        a = [[(tuple(v[c[0]]), tuple(vt[c[1]])) for c in f] for f in groups[name]["f"]]
        b = [[(tuple(fv[c[0]]), tuple(fvt[c[1]])) for c in f] for f in g["f"]]
        assert a == b, name


def test_outside_omit_and_exaggeration(tmp_path):
    run("export", *INPUTS, "--outside", "omit", "--exaggeration", "3", "--mappings", "one",
        "-o", tmp_path / "a.glb")
    run("export", *INPUTS, "-o", tmp_path / "b.glb")
    da, ba = read_gltf(tmp_path / "a.glb")
    db, bb = read_gltf(tmp_path / "b.glb")
    assert "outside" not in nodes_by_name(da) and "outside" in nodes_by_name(db)
    assert da["asset"]["extras"]["exaggeration"] == 3 and da["asset"]["extras"]["mappings"] == ["flatten"]
    na, nb = nodes_by_name(da), nodes_by_name(db)
    for name in na:
        pa = accessor(da, ba, da["meshes"][na[name]["mesh"]]["primitives"][0]["attributes"]["POSITION"])
        pb = accessor(db, bb, db["meshes"][nb[name]["mesh"]]["primitives"][0]["attributes"]["POSITION"])
        assert np.allclose(pa[:, 1], 3 * pb[:, 1], rtol=1e-6, atol=1e-4)
        assert np.array_equal(pa[:, 0], pb[:, 0])
        assert "TEXCOORD_1" not in da["meshes"][na[name]["mesh"]]["primitives"][0]["attributes"]
        # the extras put the exaggerated vertex back at the same place
        assert np.allclose(world_positions(da, pa), world_positions(db, pb), atol=1e-3)


def test_bad_output_and_inputs_are_named(tmp_path):
    r = run("export", *INPUTS, "-o", tmp_path / "scene.png", check=False)
    assert r.returncode == 2 and "scene.png" in r.stderr and ".glb" in r.stderr
    r = run("export", *INPUTS, "--outside", "maybe", "-o", tmp_path / "a.glb", check=False)
    assert r.returncode == 2 and "--outside" in r.stderr
    r = run("export", *INPUTS, "--exaggeration", "0", "-o", tmp_path / "a.glb", check=False)
    assert r.returncode == 2 and "--exaggeration" in r.stderr
    csv = tmp_path / "tex.csv"
    csv.write_text("id,vegetation,path\n1,corn,%s\n2,wheat,%s\n3,barley,%s\n4,unused,%s\n" % (
        SAMPLE / "textures" / "corn.png", tmp_path / "missing_wheat.png", SAMPLE / "textures" / "barley.png",
        SAMPLE / "textures" / "soil.png"))
    args = [a if a != SAMPLE / "textures.csv" else csv for a in INPUTS]
    (tmp_path / "keep.glb").write_bytes(b"old")
    r = run("export", *args, "-o", tmp_path / "keep.glb", check=False)
    assert r.returncode == 1 and "missing_wheat.png" in r.stderr
    assert (tmp_path / "keep.glb").read_bytes() == b"old"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".terrascene-tmp")]


def test_help():
    r = run("export", "--help")
    for s in ("--method", "--exaggeration", "--outside", "--web", "parcel_<fid>", "x east, y up, z south"):
        assert s in r.stdout


# ---- a generated steep scene (UTM scale, 20-30 degree slopes, points missing a corner) ----
def make_steep(d, seed=7):
    rng = np.random.default_rng(seed)
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32633)
    x0, y0 = 512000.0, 4650000.0
    drv = ogr.GetDriverByName("GPKG")
    ds = drv.CreateDataSource(str(d / "steep_parcels.gpkg"))
    lyr = ds.CreateLayer("parcels", srs, ogr.wkbPolygon)
    for name in ("corn", "wheat"):
        lyr.CreateField(ogr.FieldDefn(name, ogr.OFTReal))
    polys = [[(0, 0), (140, 10), (150, 130), (-5, 120)],
             [(150, 0), (300, -5), (310, 140), (160, 130)]]
    for i, ring in enumerate(polys):
        f = ogr.Feature(lyr.GetLayerDefn())
        wkt = "POLYGON((%s))" % ",".join("%f %f" % (x0 + x, y0 + y) for x, y in ring + ring[:1])
        f.SetGeometry(ogr.CreateGeometryFromWkt(wkt))
        f.SetField("corn", 10.0 * (i + 1))
        f.SetField("wheat", 30.0 - 10 * i)
        lyr.CreateFeature(f)
    ds = None
    ds = drv.CreateDataSource(str(d / "steep_points.gpkg"))
    lyr = ds.CreateLayer("points", srs, ogr.wkbPoint25D)
    pts = rng.uniform([-20, -20], [330, 160], size=(900, 2))
    pts = pts[~((pts[:, 0] > 280) & (pts[:, 1] > 110))]  # the hull misses a corner of a parcel
    for x, y in pts:
        z = 200 + 0.5 * y + 18 * math.sin(x / 40.0) + rng.normal(0, 0.2)
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkt("POINT Z (%f %f %f)" % (x0 + x, y0 + y, z)))
        lyr.CreateFeature(f)
    ds = None
    (d / "steep_tex.csv").write_text("id,vegetation,path\n1,corn,%s\n2,wheat,%s\n3,unused,%s\n" % (
        SAMPLE / "textures" / "corn.png", SAMPLE / "textures" / "wheat.png", SAMPLE / "textures" / "soil.png"))
    return ["--parcels", d / "steep_parcels.gpkg", "--veg", "corn,wheat", "--elevation", d / "steep_points.gpkg",
            "--textures", d / "steep_tex.csv", "--quiet"]


def test_validator_steep_scene(tmp_path):
    args = make_steep(tmp_path)
    run("export", *args, "-o", tmp_path / "steep.glb")
    run("export", *args, "-o", tmp_path / "steep.gltf")
    validate(tmp_path / "steep.glb")
    validate(tmp_path / "steep.gltf")
    doc, bins = read_gltf(tmp_path / "steep.glb")
    assert doc["asset"]["extras"]["epsg"] == 32633
    run("tin", *args, "-o", tmp_path / "tin.obj")
    tv, _, tg, _ = read_obj(tmp_path / "tin.obj")
    nodes = nodes_by_name(doc)
    for name, g in tg.items():
        faces = np.array([[c[0] for c in f] for f in g["f"]])
        area = 0.0
        for prim in doc["meshes"][nodes[name]["mesh"]]["primitives"]:
            pos = accessor(doc, bins, prim["attributes"]["POSITION"]).astype(np.float64)
            area += tri_area(pos[accessor(doc, bins, prim["indices"]).reshape(-1, 3)]).sum()
        assert area == pytest.approx(tri_area(tv[faces]).sum(), rel=1e-5)


def test_web_without_viewer_files_is_named(tmp_path):
    """--web with a web assets folder that lacks the viewer: a message naming the missing file
    and how to get it; nothing written."""
    env = dict(os.environ, TERRASCENE_WEB_DIR=str(tmp_path / "nowhere"))
    r = subprocess.run([str(BIN), "export", *map(str, INPUTS), "-o", str(tmp_path / "site"), "--web"],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 1
    assert "nowhere/index.html" in r.stderr and "make web-deps" in r.stderr
    assert not (tmp_path / "site").exists()


STEEP = ROOT / "samples" / "steep"


@pytest.mark.skipif(not (STEEP / "parcels.gpkg").exists(), reason="samples/steep missing")
def test_validator_bundled_steep_sample(tmp_path):
    """The bundled steep sample (samples/steep, fields on 20-40 degree
    slopes): its GLB and glTF pass the Khronos validator with 0 errors and 0
    warnings, one node per parcel of the layer."""
    args = ["--parcels", str(STEEP / "parcels.gpkg") + ":parcels", "--veg",
            "wheat,barley,vineyard,unused", "--elevation", STEEP / "elevation.gpkg", "--textures",
            STEEP / "textures.csv", "--quiet"]
    run("export", *args, "-o", tmp_path / "steep.glb")
    run("export", *args, "-o", tmp_path / "steep.gltf")
    rep = validate(tmp_path / "steep.glb")
    assert rep["info"]["hasTextures"]
    assert validate(tmp_path / "steep.gltf")["info"]["totalTriangleCount"] == \
        rep["info"]["totalTriangleCount"]
    doc, _bins = read_gltf(tmp_path / "steep.glb")
    ds = ogr.Open(str(STEEP / "parcels.gpkg"))
    n = ds.GetLayerByName("parcels").GetFeatureCount()
    ds = None
    assert sum(1 for nd in doc["nodes"] if nd.get("name", "").startswith("parcel_")) == n
