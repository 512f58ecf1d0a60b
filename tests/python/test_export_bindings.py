"""Scene.export in the Python bindings: the format table is the library's,
a GLB and an OBJ are written from a scene built through the bindings (the
GLB's parcel nodes are the layer's features, read here with OGR), and bad
arguments raise with the library's message.
"""
import json
import os
import struct
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bindings" / "python"))
LIB = ROOT / "build" / "libterrascene.so"
os.environ.setdefault("TERRASCENE_LIBRARY", str(LIB))
SAMPLE = ROOT / "samples" / "hilla"
pytestmark = pytest.mark.skipif(not LIB.exists() or not SAMPLE.exists(), reason="build or sample missing")


def test_export_from_the_bindings(tmp_path):
    import terrascene as ts
    from terrascene import _lib
    from osgeo import ogr
    lib = _lib.lib()
    n = lib._get("trs_export_format_count")()
    names = set()
    for i in range(n):
        fi = _lib.trs_export_format_info()
        assert lib._get("trs_export_format_get")(i, fi) == 0
        names.add(fi.name.decode())
    assert set(ts.Scene.EXPORT_FORMATS) - {"auto"} == names
    with ts.Scene() as sc:
        sc.read_parcels(str(SAMPLE / "parcels.gpkg") + ":parcels")
        sc.read_elevation(str(SAMPLE / "elevation.gpkg"))
        sc.read_textures(str(SAMPLE / "textures.csv"))
        sc.run(("projection",), prepare=False)
        with pytest.raises(ts.TerrasceneError) as err:
            sc.export(str(tmp_path / "a.glb"))          # the flatten mapping was not built
        assert "flatten" in str(err.value)
        sc.export(str(tmp_path / "a.glb"), method="projection", exaggeration=2.0)
        sc.export(str(tmp_path / "a.obj"), method="projection", outside=False)
        with pytest.raises(ValueError):
            sc.export(str(tmp_path / "a.glb"), format="png")
        with pytest.raises(ts.TerrasceneError) as err:
            sc.export(str(tmp_path / "a.png"), method="projection")
        assert "a.png" in str(err.value)
    data = (tmp_path / "a.glb").read_bytes()
    doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
    assert doc["asset"]["extras"]["exaggeration"] == 2
    ds = ogr.Open(str(SAMPLE / "parcels.gpkg"))
    fids = {"parcel_%d" % f.GetFID() for f in ds.GetLayer("parcels")}
    assert {nd["name"] for nd in doc["nodes"]} == fids | {"outside"}
    obj = (tmp_path / "a.obj").read_text()
    assert "g outside" not in obj and "mtllib a.mtl" in obj


def test_web_assets_beside_the_library(tmp_path):
    """As in the plugin zip (the package with the library and web/ beside it): that web/
    folder is used for the page, TERRASCENE_WEB_DIR pointing nowhere does not matter."""
    import shutil
    import subprocess
    web = ROOT / "build" / "web"
    if not (web / "viewer.js").exists():
        pytest.skip("build/web is not made (make web-deps)")
    pkg = tmp_path / "ext" / "terrascene"
    shutil.copytree(ROOT / "bindings" / "python" / "terrascene", pkg)
    shutil.copy(os.path.realpath(LIB), pkg / "libterrascene.so.0")
    mod = os.path.join(os.path.dirname(os.path.realpath(LIB)), "libterrascene_image.so.0")
    if os.path.exists(mod):
        shutil.copy(mod, pkg / "libterrascene_image.so.0")
    shutil.copytree(web, pkg / "web")
    env = {k: v for k, v in os.environ.items() if k != "TERRASCENE_LIBRARY"}
    env.update(PYTHONPATH=str(tmp_path / "ext"), TERRASCENE_WEB_DIR=str(tmp_path / "nowhere"))
    code = """
import sys, terrascene as ts
S = sys.argv[1]
with ts.Scene() as sc:
    sc.read_parcels(S + "/parcels.gpkg:parcels")
    sc.read_elevation(S + "/elevation.gpkg")
    sc.run(("projection",), prepare=False, select=False)
    sc.export(sys.argv[2], format="web", method="projection")
    try:
        sc.export(sys.argv[2] + "2", format="web", method="projection", web_assets=sys.argv[3])
    except ts.TerrasceneError as e:
        print("refused:", e)
"""
    r = subprocess.run([sys.executable, "-c", code, str(SAMPLE), str(tmp_path / "site"),
                        str(tmp_path / "nowhere")], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "refused:" in r.stdout and "nowhere" in r.stdout
    assert (tmp_path / "site" / "viewer.js").read_bytes() == (web / "viewer.js").read_bytes()
