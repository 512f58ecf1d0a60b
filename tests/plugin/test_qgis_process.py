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


def _copies(text, line):
    return sum(1 for ln in text.splitlines() if line in ln)


def test_qgis_process_error_copies_no_more_than_qgis_own(qp, sample, tmp_path):
    """Issue 16 defect 10: "Processing errors printed three times".  QGIS
    3.22's qgis_process itself prints an algorithm's QgsProcessingException
    three times (the message, "ERROR:\t" + message, the message again): a
    built-in C++ algorithm failing the same way (native:fieldcalculator with a
    formula that does not parse) is the yardstick; ours must print its error
    no more often than that (no extra feedback.reportError copies)."""
    r = run_qp(qp, "run", "native:fieldcalculator", "--",
               "INPUT=%s" % (sample / "parcels.gpkg"), "FIELD_NAME=x", "FORMULA=1/",
               "OUTPUT=%s" % (tmp_path / "fc.gpkg"))
    assert r.returncode != 0
    theirs = _copies(r.stdout + r.stderr, 'Parser error with formula expression "1/"')
    assert theirs >= 1, r.stdout + r.stderr
    for params, line in (
            (["SPP=3"], "SPP: 3 is not one of 1, 4, 9, 16"),                  # our own check
            (["ELEVATION=%s" % (sample / "parcels.gpkg")],                   # an input problem
             "ELEVATION: elevation layer 'parcels' is not a point layer")):
        args = ["PARCELS=%s" % (sample / "parcels.gpkg"),
                "ELEVATION=%s" % (sample / "elevation.gpkg"),
                "TEXTURES=%s" % (sample / "textures.csv"), "WIDTH=64", "HEIGHT=40",
                "OUTPUT=%s" % (tmp_path / "o.png")]
        args = [a for a in args if a.split("=")[0] not in {p.split("=")[0] for p in params}]
        r = run_qp(qp, "run", "terrascene:render", "--", *(args + params))
        assert r.returncode != 0
        text = r.stdout + r.stderr
        ours = _copies(text, line)
        assert 1 <= ours <= theirs, (ours, theirs, text[-1500:])
        assert "terrascene: terrascene:" not in text and "Traceback" not in text
