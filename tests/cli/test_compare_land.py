"""The honest real-land report of `terrascene compare` (issue 14 item 2), on
generated gentle land (tests/cli/compare_land.py: 1-4 degree fields at UTM
scale, random elevation points whose hull misses the edge parcels, one stray
point beyond the data that makes TIN walls).

Checked against independent computations: per-parcel L2/Linf recomputed with
numpy from the exported OBJs (test_compare_cli's Sander et al. helpers),
triangle slopes from the OBJ vertices, the source data's steepest facet from
scipy's Delaunay triangulation of the elevation points, the stray parcel by
point-in-polygon with OGR; never against an earlier terrascene run.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_compare_land.py
GPL-2.0-or-later.
"""
import csv
import importlib.util
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from osgeo import ogr

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import compare_land  # noqa: E402

_spec = importlib.util.spec_from_file_location("cmpcli", HERE / "test_compare_cli.py")
cc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cc)

pytestmark = pytest.mark.skipif(not cc.BIN.exists(), reason="build/terrascene missing")
TIE = 1e-7
MARGIN = 1.0


@pytest.fixture(scope="module")
def land(tmp_path_factory):
    base = tmp_path_factory.mktemp("compare_land")
    pp, ep, tp = compare_land.write(str(base / "in"))
    out = base / "out"
    r = cc.run("compare", "--parcels", pp, "--veg", "corn,wheat", "--elevation", ep,
               "--textures", tp, "-o", out, "-q", *cc.SMALL)
    assert r.returncode == 0, r.stderr
    return {"dir": out, "js": json.loads((out / "summary.json").read_text()), "parcels": pp,
            "elevation": ep, "md": (out / "summary.md").read_text()}


def obj_parcels(path):
    per_parcel, _, _, G, V, _ = cc.obj_figures(path)
    return per_parcel, G, V


def slopes(V, faces):
    f = np.array(faces)
    P = V[f[:, :, 0]]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    return np.degrees(np.arccos(np.clip(np.abs(n[:, 2]) / np.linalg.norm(n, axis=1), 0, 1)))


def source_max_slope(elev):
    from scipy.spatial import Delaunay
    ds = ogr.Open(str(elev))
    P = np.array([f.GetGeometryRef().GetPoint() for f in ds.GetLayer(0)])
    T = P[Delaunay(P[:, :2]).simplices]
    e = np.stack([np.linalg.norm(T[:, (k + 1) % 3, :2] - T[:, k, :2], axis=1) for k in range(3)], 1)
    keep = e.max(1) <= 3 * np.median(e.max(1))
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    s = np.degrees(np.arccos(np.abs(n[:, 2]) / np.linalg.norm(n, axis=1)))
    return s[keep].max()


def winner(f, p):
    if abs(f - p) <= TIE * max(abs(f), abs(p)):
        return "tie"
    return "flatten" if f < p else "projection"


def near_tie(f, p):
    d = abs(f - p) / max(abs(f), abs(p))
    return 0.1 * TIE < d < 10 * TIE


def test_parcels_with_walls_are_flagged_and_listed(land):
    js, d = land["js"], land["dir"]
    cmp = js["comparison"]
    _, G, V = obj_parcels(d / "flatten.obj")
    smax = {}
    for g, faces in G.items():
        fid = int(cc.GROUP_RE.match(g).group(1))
        smax[fid] = max(smax.get(fid, 0.0), slopes(V, faces).max())
    src = source_max_slope(land["elevation"])
    # the source's steepest facet: the gentle land, not a wall
    assert src < 20
    # the same facets up to the coverage rule at the hull (the TIN splits some)
    assert cmp["source_max_slope_deg"] == pytest.approx(src, abs=1.0)
    listed = {a["fid"] for a in cmp["artefact_list"]}
    thr = cmp["source_max_slope_deg"] + MARGIN
    expect = {fid for fid, s in smax.items() if s > thr}
    assert listed == expect
    # the parcel around the stray point has walls: found with OGR, not the tool
    ds = ogr.Open(str(land["parcels"]))
    pt = ogr.Geometry(ogr.wkbPoint)
    pt.AddPoint_2D(compare_land.E0 + compare_land.STRAY[0], compare_land.N0 + compare_land.STRAY[1])
    stray = [f.GetFID() for f in ds.GetLayer(0) if f.GetGeometryRef().Contains(pt)]
    assert len(stray) == 1 and stray[0] in listed
    assert cmp["artefact_parcels"] == len(listed) >= 1
    # reported apart in summary.md, with its fid
    assert "flagged as TIN artefacts" in land["md"]
    for fid in listed:
        assert re.search(r"^\| %d \|" % fid, land["md"], re.M)
    # metrics.csv marks the same parcels
    rows = list(csv.DictReader(open(d / "metrics.csv", newline="")))
    assert {int(r["fid"]) for r in rows if r["artefact"] == "1"} == listed


def test_wins_losses_ties_recomputed_from_the_objs(land):
    js, d = land["js"], land["dir"]
    cmp = js["comparison"]
    F, _, _ = obj_parcels(d / "flatten.obj")
    P, _, _ = obj_parcels(d / "projection.obj")
    rows = {int(r["fid"]): r for r in csv.DictReader(open(d / "metrics.csv", newline=""))}
    flagged = {a["fid"] for a in cmp["artefact_list"]}
    for key, fig in (("l2_wins", "l2"), ("linf_wins", "linf")):
        checked = 0
        count = {"flatten": 0, "projection": 0, "tie": 0}
        for fid in F:
            w = rows[fid][fig + "_winner"]
            f, p = F[fid][fig], P[fid][fig]
            # the OBJ keeps 12 digits: parcels at the tie tolerance itself are not decidable here
            if not near_tie(f, p):
                assert w == winner(f, p), (fid, fig, f, p)
                checked += 1
            if fid not in flagged:
                count[w] += 1
        assert checked >= 3, (fig, checked)
        got = cmp[key]
        assert (got["flatten"], got["projection"], got["ties"]) == \
            (count["flatten"], count["projection"], count["tie"]), key
    assert cmp["l2_wins"]["flatten"] >= 1


def expected_verdict(tot, maj):
    """The totals' winner and the majority's: one method when they agree or
    one is a tie, "mixed" only when they name opposite methods."""
    if tot == maj or maj == "tie":
        return tot
    if tot == "tie":
        return maj
    return "mixed"


def test_totals_agree_with_the_per_parcel_majority_or_say_mixed(land):
    js = land["js"]
    cmp = js["comparison"]
    f, p = js["l2_stretch"]["flatten"], js["l2_stretch"]["projection"]
    tot = winner(f, p)
    w = cmp["l2_wins"]
    maj = "flatten" if w["flatten"] > w["projection"] else \
        "projection" if w["projection"] > w["flatten"] else "tie"
    assert cmp["verdict_l2"] == expected_verdict(tot, maj)
    # the clean totals leave the flagged parcels out: recomputed from the OBJ
    F, _, _ = obj_parcels(land["dir"] / "flatten.obj")
    flagged = {a["fid"] for a in cmp["artefact_list"]}
    clean = cc.combine([m for fid, m in F.items() if fid not in flagged])
    allp = cc.combine(list(F.values()))
    assert f == pytest.approx(clean["l2"], rel=1e-9, abs=1e-9)
    assert js["l2_stretch_all_parcels"]["flatten"] == pytest.approx(allp["l2"], rel=1e-9, abs=1e-9)
    # the medians beside them
    med = np.median([m["l2"] for fid, m in F.items() if fid not in flagged])
    assert cmp["clean"]["flatten"]["median_l2"] == pytest.approx(med, abs=1e-9)


def label_value(text, what="L2"):
    m = re.search(what + r"(?: stretch)? 1 \+ (-?\d\.\d+e[-+]\d+)", text)
    assert m, text
    return 1.0 + float(m.group(1)), len(m.group(1).split("e")[0]) - 2


def check_labels(js, pairs):
    for view, (f, p) in pairs.items():
        lab = js["labels"][view]
        vf, df = label_value(lab["flatten"])
        vp, dp = label_value(lab["projection"])
        # each label is the figure to its printed precision
        for v, x, dd in ((vf, f, df), (vp, p, dp)):
            # (+ the 10 significant digits summary.json keeps)
            assert abs(v - x) <= 0.51 * 10 ** (math.floor(math.log10(abs(x - 1) or 1e-300)) - dd) + 1e-9
        num_f = lab["flatten"].split("L2")[1]
        num_p = lab["projection"].split("L2")[1]
        if abs(f - p) >= 1e-5 or f != p:
            assert num_f != num_p, (view, lab)


def test_labels_separate_the_methods(land):
    js = land["js"]
    fid = js["steepest_parcel"]["fid"]
    F, _, _ = obj_parcels(land["dir"] / "flatten.obj")
    P, _, _ = obj_parcels(land["dir"] / "projection.obj")
    pairs = {"overview": (js["l2_stretch"]["flatten"], js["l2_stretch"]["projection"]),
             "heatmap": (js["l2_stretch"]["flatten"], js["l2_stretch"]["projection"]),
             "closeup": (F[fid]["l2"], P[fid]["l2"])}
    check_labels(js, pairs)


def test_snr_only_where_the_reference_is_less_stretched(land):
    js, d = land["js"], land["dir"]
    ref = js["snr_reference"]
    R, _, _ = obj_parcels(d / "reference.obj")
    F, _, _ = obj_parcels(d / "flatten.obj")
    P, _, _ = obj_parcels(d / "projection.obj")
    beats = {"flatten": 0, "projection": 0}
    ok = 0
    for fid in R:
        good = True
        for name, M in (("flatten", F), ("projection", P)):
            if not R[fid]["l2"] < M[fid]["l2"] * (1 - 1e-9):
                if R[fid]["l2"] <= M[fid]["l2"] * (1 + 1e-9) and R[fid]["l2"] >= M[fid]["l2"] * (1 - 1e-9):
                    pass  # equal within the OBJ's rounding: counted as beaten by the tool
                beats[name] += 1
                good = False
        ok += good
    assert ref["parcels_where_flatten_beats_reference"] == beats["flatten"]
    assert ref["parcels_where_projection_beats_reference"] == beats["projection"]
    assert ref["parcels_used"] == ok
    if ok == 0:
        assert js["snr_rms"] == {"flatten": None, "projection": None}
        assert "not reported" in land["md"]
    else:
        assert all(isinstance(v, float) for v in js["snr_rms"].values())
    assert "derived from flattening" in land["md"]
    # the old all-pixel figures stay available under their own key
    assert set(js["snr_rms_all_pixels"]) == {"flatten", "projection"}


# ---- the one stretch colour scale (item 3) ------------------------------------

DOC_SCALE = {"stops": [1.00, 1.02, 1.05, 1.10, 1.25, 1.50, 2.00],
             "rgb": [[49, 54, 149], [69, 117, 180], [116, 173, 209], [254, 224, 144],
                     [253, 174, 97], [244, 109, 67], [165, 0, 38]], "invalid": [0, 0, 0]}


def test_render_shade_stretch_uses_the_compare_scale(tmp_path):
    """render --shade stretch colours the ridge's projection (L2 1.0177 on
    every face, recomputed from the OBJ) with the README's scale: lit, so
    every surface pixel is the scale colour times a light factor."""
    d = tmp_path / "ridge"
    r = cc.run("compare", "--synthetic", "ridge", "-o", d, "-q", *cc.SMALL)
    assert r.returncode == 0, r.stderr
    _, _, face_l2, _, _, _ = cc.obj_figures(d / "projection.obj")
    assert np.ptp(face_l2) < 1e-6
    want = cc.scale_colour(float(face_l2[0]), DOC_SCALE)
    want = want / np.linalg.norm(want)
    out = tmp_path / "stretch.png"
    r = cc.run("render", "--mesh", d / "projection.obj", "--shade", "stretch", "--width", 200,
               "--height", 150, "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    px = cc.read_png(out)[:3].reshape(3, -1).T.astype(float)
    cos = (px / np.maximum(np.linalg.norm(px, axis=1), 1e-9)[:, None]) @ want
    # the ridge fills a good part of the frame; the rest is sky
    assert (cos > 0.9999).mean() > 0.1
    # and the compare heat map of the same surface has the unlit colour itself
    js = json.loads((d / "summary.json").read_text())
    assert js["colour_scale"]["stops"] == DOC_SCALE["stops"]
    assert js["colour_scale"]["rgb"] == DOC_SCALE["rgb"]


def test_verdict_on_a_dem_scene_whose_totals_tie(tmp_path):
    """Gentle land from a DEM: both totals within the tie tolerance while
    flattening wins the parcels that are not ties; the verdict is then
    flattening, not "mixed" (it was)."""
    pp, _, tp = compare_land.write(str(tmp_path / "in"))
    dem = compare_land.write_dem(str(tmp_path / "in"))
    out = tmp_path / "out"
    r = cc.run("compare", "--parcels", pp, "--veg", "corn,wheat", "--elevation", dem,
               "--textures", tp, "-o", out, "-q", *cc.SMALL)
    assert r.returncode == 0, r.stderr
    js = json.loads((out / "summary.json").read_text())
    cmp = js["comparison"]
    tot = winner(js["l2_stretch"]["flatten"], js["l2_stretch"]["projection"])
    w = cmp["l2_wins"]
    maj = "flatten" if w["flatten"] > w["projection"] else \
        "projection" if w["projection"] > w["flatten"] else "tie"
    assert cmp["verdict_l2"] == expected_verdict(tot, maj)
    assert cmp["verdict_l2"] != "mixed" or {tot, maj} == {"flatten", "projection"}
    # the DEM's own cells are the source facets: gentle land
    assert cmp["source_max_slope_deg"] < 6
