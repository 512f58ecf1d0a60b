"""terrascene:render through qgis_process.bin with the plugin folder
terrascene_qgis enabled in a fresh profile (QGIS 3.22: the /usr/bin/qgis_process
wrapper passes --noversioncheck, which 3.22 rejects, so the .bin is called).

The plugin folder is TERRASCENE_PLUGIN_DIR (run_plugin_tests.sh points it at
the unpacked plugin zip) or the source tree's plugin/.
"""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import PLUGIN_DIR, needs_render
from test_plugin_headless import bindings_render, read_rgb

QP = shutil.which("qgis_process.bin") or "/usr/bin/qgis_process.bin"
pytestmark = pytest.mark.skipif(not os.path.exists(QP), reason="qgis_process.bin not installed")


def qp_env(tmp_path):
    env = dict(os.environ)
    env["QT_QPA_PLATFORM"] = "offscreen"
    env["QGIS_CUSTOM_CONFIG_PATH"] = str(tmp_path / "cfg")
    env["QGIS_PLUGINPATH"] = os.environ.get("TERRASCENE_PLUGIN_DIR") or PLUGIN_DIR
    return env


def run_qp(env, *args, timeout=180):
    return subprocess.run([QP] + list(args), env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def qp(tmp_path_factory):
    env = qp_env(tmp_path_factory.mktemp("qgis_process"))
    r = run_qp(env, "plugins", "enable", "terrascene_qgis")
    assert r.returncode == 0, r.stdout + r.stderr
    return env


@needs_render()
def test_qgis_process_render(qp, sample, tmp_path):
    out = str(tmp_path / "out.png")
    r = run_qp(qp, "--json", "run", "terrascene:render", "--",
               "PARCELS=%s" % (sample / "parcels.gpkg"),
               "ELEVATION=%s" % (sample / "elevation.gpkg"),
               "TEXTURES=%s" % (sample / "textures.csv"),
               "WIDTH=640", "HEIGHT=400", "OUTPUT=%s" % out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(r.stdout[r.stdout.index("{"):])
    assert res["results"]["OUTPUT"] == out
    img = read_rgb(out)
    assert img.shape == (400, 640, 3)
    ref, fid, _info = bindings_render(sample, 640, 400)
    same = np.abs(img.astype(int) - ref[..., :3].astype(int)).max(axis=2) <= 1
    assert same.mean() > 0.999
    assert len(np.unique(img[fid >= 0], axis=0)) > 500       # textured parcels


def test_qgis_process_bad_input(qp, sample, tmp_path):
    bad = tmp_path / "t.csv"
    bad.write_text("id,vegetation,path\n1,corn,nowhere/corn.png\n")
    r = run_qp(qp, "run", "terrascene:selecttextures", "--",
               "PARCELS=%s" % (sample / "parcels.gpkg"), "TEXTURES=%s" % bad)
    assert r.returncode != 0
    text = r.stdout + r.stderr
    assert "wheat" in text and "barley" in text
    assert "Traceback" not in text


def test_qgis_process_lists_algorithms(qp):
    r = run_qp(qp, "list")
    assert r.returncode == 0
    assert "terrascene:render" in r.stdout and "terrascene:selecttextures" in r.stdout
