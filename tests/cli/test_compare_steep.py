"""The steep sample (samples/steep, issue 14 item 5): generated and
byte-deterministic like samples/hilla, fields on 20-40 degree slopes, and the
demo's close-up of it.

Independent checks: slopes from scipy's Delaunay triangulation of the
elevation points read with OGR (facets whose centroid OGR finds inside the
parcel), the projection's stretch of a planar slope from geometry
(singular values sqrt(1/cos t), sqrt(cos t) after area scaling), the PNG read
with GDAL.  GPL-2.0-or-later.
"""
import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
STEEP = ROOT / "samples" / "steep"
GEN = ROOT / "samples" / "generate_steep.py"
FILES = ["parcels.gpkg", "elevation.gpkg", "textures.csv"]
VEG = "wheat,barley,vineyard,unused"
INPUTS = ["--parcels", STEEP / "parcels.gpkg:parcels", "--veg", VEG, "--elevation",
          STEEP / "elevation.gpkg", "--textures", STEEP / "textures.csv"]


def test_generator_is_byte_deterministic_and_matches_the_committed_files(tmp_path):
    r = subprocess.run([sys.executable, str(GEN), str(tmp_path / "a")], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for f in FILES:
        assert (tmp_path / "a" / f).read_bytes() == (STEEP / f).read_bytes(), f


def _points():
    ds = ogr.Open(str(STEEP / "elevation.gpkg"))
    return np.array([f.GetGeometryRef().GetPoint() for f in ds.GetLayer("elevation")])


def parcel_slopes():
    from scipy.spatial import Delaunay
    P = _points()
    T = P[Delaunay(P[:, :2]).simplices]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    slope = np.degrees(np.arccos(np.abs(n[:, 2]) / (2 * area)))
    cen = T.mean(1)
    out = {}
    ds = ogr.Open(str(STEEP / "parcels.gpkg"))
    for f in ds.GetLayer("parcels"):
        g = f.GetGeometryRef()
        xmin, xmax, ymin, ymax = g.GetEnvelope()
        cand = np.nonzero((cen[:, 0] > xmin) & (cen[:, 0] < xmax) & (cen[:, 1] > ymin)
                          & (cen[:, 1] < ymax))[0]
        inside = []
        for k in cand:
            pt = ogr.Geometry(ogr.wkbPoint)
            pt.AddPoint_2D(float(cen[k, 0]), float(cen[k, 1]))
            if g.Contains(pt):
                inside.append(k)
        inside = np.array(inside)
        a, c = area[inside], np.cos(np.radians(slope[inside]))
        # projection: texture -> surface singular values 1/cos t (down the
        # slope) and 1, times k = sqrt(plan area / surface area)
        k2 = (a * c).sum() / a.sum()
        l2 = math.sqrt((a * 0.5 * (k2 / c ** 2 + k2)).sum() / a.sum())
        out[f.GetFID()] = (f.GetField("name"), (a * slope[inside]).sum() / a.sum(), l2)
    return out


def test_fields_lie_on_20_to_40_degree_slopes():
    s = parcel_slopes()
    assert len(s) >= 25
    kinds = {}
    for fid, (name, sl, _) in s.items():
        kinds.setdefault(name.rsplit(" ", 1)[0], []).append(sl)
        if name.startswith("Valley floor"):
            assert sl < 5, (fid, name, sl)
        else:
            assert 20 <= sl <= 40, (fid, name, sl)
    assert set(kinds) == {"Valley field", "Valley floor field", "Hillside terrace", "Cone vineyard"}
    assert len(kinds["Cone vineyard"]) >= 5 and len(kinds["Hillside terrace"]) >= 10


pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene missing")


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    d = tmp_path_factory.mktemp("steep_cmp") / "out"
    r = subprocess.run([str(BIN), "compare", *map(str, INPUTS), "-o", str(d), "-q",
                        "--width", "480", "--height", "320"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return d, json.loads((d / "summary.json").read_text())


def test_projection_stretch_is_what_the_slopes_predict(compared):
    """Projection's L2 per parcel from geometry alone: on each facet of the
    points' triangulation the map texture -> surface stretches by 1/cos t
    down the slope and 1 across it, then the parcel's texture area is scaled
    to its surface area.  Flattening stays isometric."""
    d, js = compared
    slopes = parcel_slopes()
    rows = list(csv.DictReader(open(d / "metrics.csv", newline="")))
    assert len(rows) == len(slopes)
    for r in rows:
        name, sl, want = slopes[int(r["fid"])]
        if name.startswith("Valley floor"):
            continue
        assert float(r["projection_l2"]) - 1 == pytest.approx(want - 1, rel=0.05), r["fid"]
        assert float(r["flatten_l2"]) - 1 < 1e-4
        assert abs(float(r["mean_slope_deg"]) - sl) < 1.5
    assert js["comparison"]["verdict_l2"] == "flatten"
    assert js["comparison"]["l2_wins"]["flatten"] == js["parcels"]


def test_make_demo_writes_the_steep_closeup(tmp_path):
    env = dict(os.environ, OUT=str(tmp_path / "out"), TRS=str(BIN))
    r = subprocess.run(["sh", str(ROOT / "tests" / "tools" / "demo.sh")], cwd=str(ROOT),
                       capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stderr + r.stdout
    out = tmp_path / "out"
    for f in ("steep_view.png", "steep_closeup.png", "compare_steep/summary.json",
              "view1.png", "compare_ridge/summary.json"):
        assert (out / f).stat().st_size > 0, f
    img = gdal.Open(str(out / "steep_closeup.png"))
    assert img.RasterXSize > 1.8 * img.RasterYSize  # two panels side by side
    js = json.loads((out / "compare_steep" / "summary.json").read_text())
    lab = js["labels"]["closeup"]
    assert lab["flatten"] != lab["projection"] and "L2 1 + " in lab["projection"]
    fid = js["steepest_parcel"]["fid"]
    assert 20 <= js["steepest_parcel"]["mean_slope_deg"] <= 40
    assert parcel_slopes()[fid][0].startswith(("Cone vineyard", "Hillside terrace", "Valley field"))
