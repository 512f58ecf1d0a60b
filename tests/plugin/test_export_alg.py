"""terrascene:export through qgis_process.bin (the plugin enabled in a fresh
profile, as test_qgis_process.py does): the sample to a GLB that the Khronos
glTF Validator accepts (0 errors, 0 warnings) and whose parcel nodes are the
layer's features (read here with OGR); FORMAT=web writes the page; a wrong
extension is refused with a message naming OUTPUT.
"""
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import pytest
from osgeo import ogr

from conftest import PLUGIN_DIR, ROOT, needs_render

QP = shutil.which("qgis_process.bin") or "/usr/bin/qgis_process.bin"
VALIDATOR = Path(ROOT) / "tests" / "tools" / "gltf_validate.mjs"
pytestmark = pytest.mark.skipif(not os.path.exists(QP), reason="qgis_process.bin not installed")


def run_qp(env, *args, timeout=300):
    return subprocess.run([QP] + list(args), env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def qp(tmp_path_factory):
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(tmp_path_factory.mktemp("qgis_process_export") / "cfg")
    env["QGIS_PLUGINPATH"] = os.environ.get("TERRASCENE_PLUGIN_DIR") or PLUGIN_DIR
    r = run_qp(env, "plugins", "enable", "terrascene_qgis")
    assert r.returncode == 0, r.stdout + r.stderr
    return env


def inputs(sample):
    return ["PARCELS=%s" % (sample / "parcels.gpkg"), "ELEVATION=%s" % (sample / "elevation.gpkg"),
            "TEXTURES=%s" % (sample / "textures.csv")]


@needs_render()
def test_qgis_process_export_glb(qp, sample, tmp_path):
    out = str(tmp_path / "farm.glb")
    r = run_qp(qp, "--json", "run", "terrascene:export", "--", *inputs(sample), "FORMAT=glb",
               "OUTPUT=%s" % out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{"):])
    assert res["results"]["OUTPUT"] == out
    data = Path(out).read_bytes()
    assert struct.unpack_from("<I", data, 0)[0] == 0x46546C67
    jl = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jl])
    names = {n["name"] for n in doc["nodes"]}
    ds = ogr.Open(str(sample / "parcels.gpkg"))
    fids = {"parcel_%d" % f.GetFID() for f in ds.GetLayer(0)}
    assert fids <= names and names - fids == {"outside"}
    if shutil.which("node") and (Path(ROOT) / "core" / "web" / "node_modules" / "gltf-validator").is_dir():
        v = subprocess.run(["node", str(VALIDATOR), out], capture_output=True, text=True, timeout=300)
        rep = json.loads(v.stdout)
        assert rep["numErrors"] == 0 and rep["numWarnings"] == 0, rep["messages"][:5]


@needs_render()
def test_qgis_process_export_web_and_bad_extension(qp, sample, tmp_path):
    site = tmp_path / "site"
    r = run_qp(qp, "run", "terrascene:export", "--", *inputs(sample), "FORMAT=web",
               "OUTPUT=%s" % site)
    web_ok = (Path(ROOT) / "build" / "web" / "three.min.js").exists()
    if web_ok:
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        assert (site / "index.html").exists() and (site / "scene.glb").exists()
    r = run_qp(qp, "run", "terrascene:export", "--", *inputs(sample), "FORMAT=glb",
               "OUTPUT=%s" % (tmp_path / "farm.obj"))
    assert r.returncode != 0
    assert "OUTPUT" in r.stdout + r.stderr and "Traceback" not in r.stdout + r.stderr
