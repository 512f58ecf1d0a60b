"""`terrascene export --web`: the page in headless Chromium (Debian chromium,
software WebGL through SwiftShader).  The screenshot from the page's default
camera must draw the land where terrascene's own render from the same camera
(the asset's extras put back into the working CRS) draws it: hit/miss agree
on >= 95 % of the pixels (the id buffer of `render --ids` says hit or miss;
the page's background is its sky colour).  Picking a pixel in the page must
name the parcel the id buffer has there.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_export_web.py
GPL-2.0-or-later.
"""
import json
import os
import re
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal

gdal.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
SAMPLE = ROOT / "samples" / "hilla"
INPUTS = ["--parcels", str(SAMPLE / "parcels.gpkg") + ":parcels", "--veg", "corn,wheat,barley,unused",
          "--elevation", SAMPLE / "elevation.gpkg", "--textures", SAMPLE / "textures.csv", "--quiet"]
W, H = 800, 500
SKY = np.array([0x9F, 0xC3, 0xE6])
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [pytest.mark.skipif(not BIN.exists() or not SAMPLE.exists(),
                                 reason="build/terrascene or samples/hilla missing"),
              pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium is not installed (make deps)")]


def run(*args):
    r = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def chromium(url, *extra):
    cmd = [CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--hide-scrollbars", "--window-size=%d,%d" % (W, H), "--virtual-time-budget=30000", *extra, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("web")
    run("export", *INPUTS, "-o", d / "site", "--web")
    data = (d / "site" / "scene.glb").read_bytes()
    jl = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jl])
    ex = doc["asset"]["extras"]
    o = ex["origin"]

    def world(p):
        return [o[0] + p[0], o[1] - p[2], o[2] + p[1] / ex["exaggeration"]]

    cam = ex["camera"]
    run("render", *INPUTS, "--pos", ",".join("%.6f" % v for v in world(cam["position"])),
        "--look", ",".join("%.6f" % v for v in world(cam["target"])), "--vfov", cam["vfov"],
        "--width", W, "--height", H, "--ids", d / "ids.i64", "-o", d / "render.png")
    ids = np.fromfile(d / "ids.i64", dtype="<i8").reshape(H, W)
    return d, doc, ids


def test_files_and_no_network(site):
    d, doc, _ = site
    names = sorted(p.name for p in (d / "site").iterdir())
    assert names == ["index.html", "scene.glb", "scene_glb.js", "three.LICENSE", "three.min.js", "viewer.js"]
    html = (d / "site" / "index.html").read_text()
    for src in re.findall(r'src="([^"]+)"', html):
        assert "//" not in src and (d / "site" / src).exists()
    js = (d / "site" / "viewer.js").read_text()
    assert "http://" not in js and "https://" not in js
    assert doc["asset"]["extras"]["mappings"] == ["flatten", "projection"]


def test_screenshot_hit_miss_agrees_with_render(site):
    d, _, ids = site
    shot = d / "shot.png"
    r = chromium((d / "site" / "index.html").as_uri() + "?shot", "--screenshot=%s" % shot)
    assert shot.exists(), r.stderr[-2000:]
    a = gdal.Open(str(shot)).ReadAsArray()[:3].transpose(1, 2, 0).astype(int)
    assert a.shape == (H, W, 3)
    hit_page = np.abs(a - SKY).sum(axis=2) > 12
    hit_ref = ids != -1
    assert 0.2 < hit_ref.mean() < 0.95  # the view shows land and sky
    agree = (hit_page == hit_ref).mean()
    assert agree >= 0.95, agree
    # the parcels are textured, not one flat colour
    assert a[hit_page].std(axis=0).mean() > 10


def test_mapping_toggle_changes_the_picture(site):
    d, _, _ = site
    s0, s1 = d / "m0.png", d / "m1.png"
    chromium((d / "site" / "index.html").as_uri() + "?shot", "--screenshot=%s" % s0)
    chromium((d / "site" / "index.html").as_uri() + "?shot&mapping=1", "--screenshot=%s" % s1)
    a = gdal.Open(str(s0)).ReadAsArray().astype(int)
    b = gdal.Open(str(s1)).ReadAsArray().astype(int)
    # on this gentle land the two mappings differ little (flattening ~ projection);
    # the toggle must change texels somewhere and move no land
    diff = np.abs(a - b).sum(axis=0) > 30
    assert 0.001 < diff.mean() < 0.5, diff.mean()
    land_a = np.abs(a[:3].transpose(1, 2, 0) - SKY).sum(axis=2) > 12
    land_b = np.abs(b[:3].transpose(1, 2, 0) - SKY).sum(axis=2) > 12
    assert (land_a == land_b).mean() > 0.999


def test_picking_names_the_parcel_of_the_id_buffer(site):
    d, _, ids = site
    ys, xs = np.nonzero(ids >= 0)
    rng = np.random.default_rng(3)
    url = (d / "site" / "index.html").as_uri()
    good = 0
    picks = rng.choice(len(xs), 6, replace=False)
    for k in picks:
        x, y = int(xs[k]), int(ys[k])
        # a pixel well inside its parcel (its 5x5 neighbourhood has the same id)
        if not np.all(ids[max(0, y - 2):y + 3, max(0, x - 2):x + 3] == ids[y, x]):
            continue
        r = chromium(url + "?shot&size=%d,%d&pick=%d,%d" % (W, H, x, y), "--dump-dom")
        m = re.search(r"<title>([^<]*)</title>", r.stdout)
        assert m and "ready" in m.group(1), r.stdout[-500:]
        assert "pick: fid=%d " % ids[y, x] in m.group(1), (x, y, ids[y, x], m.group(1))
        good += 1
    assert good >= 2
