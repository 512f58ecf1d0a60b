"""CLI tests of `terrascene compare` (flattening vs. top-down projection).

Drives build/terrascene on the developable test surfaces (--synthetic) and
on samples/hilla.  Figures are checked against an independent computation:
texture stretch recomputed here with numpy from the exported OBJ (Sander et
al. 2001, per group, UV area scaled to surface area first), the metrics
module reached through a different entry point (trs_mesh_distortion over
ctypes, per OBJ group), and the colour scale re-implemented from the
numbers summary.json publishes; never against an earlier terrascene run.

Run: /usr/bin/python3 -m pytest -q tests/cli/test_compare_cli.py
GPL-2.0-or-later.
"""
import csv
import ctypes
import json
import math
import os
import re
import shutil
import subprocess
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from osgeo import gdal, ogr

gdal.UseExceptions()
ogr.UseExceptions()

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TERRASCENE_BIN", ROOT / "build" / "terrascene"))
LIB = ROOT / "build" / "libterrascene.so"
SAMPLE = ROOT / "samples" / "hilla"
SURFACES = ["ridge", "cylinder", "cone", "three-triangles"]
GROUP_RE = re.compile(r"^parcel_(-?\d+)(?:_(\d+))?$")
SMALL = ["--width", "480", "--height", "320"]

pytestmark = pytest.mark.skipif(not BIN.exists(), reason="build/terrascene missing")


def run(*args, env=None, timeout=600):
    e = dict(os.environ)
    if env:
        e.update(env)
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=e)


# ---- independent readers and metrics ----------------------------------------

def read_obj(path):
    """v, vt, and per group the faces as (3 v indices, 3 vt indices), in file order."""
    v, vt, groups, order = [], [], defaultdict(list), []
    cur = None
    mtllib = None
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            v.append([float(x) for x in w[1:4]])
        elif w[0] == "vt":
            vt.append([float(x) for x in w[1:3]])
        elif w[0] == "g":
            cur = line[2:].strip()
        elif w[0] == "mtllib":
            mtllib = w[1]
        elif w[0] == "f":
            c = [[int(i) - 1 for i in x.split("/")[:2]] for x in w[1:]]
            assert len(c) == 3
            groups[cur].append(c)
            order.append((cur, len(groups[cur]) - 1))
    return np.array(v), np.array(vt), dict(groups), order, mtllib


def tri_sv(P, Q):
    """Singular values (smax, smin) of the map texture -> surface per triangle,
    P: (n,3,3) corners, Q: (n,3,2) uv; plus 3D area and signed uv area."""
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    d1, d2 = Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    # S = [e1 e2] inv([d1 d2]) : columns dS/du, dS/dv
    inv = np.stack([np.stack([d2[:, 1], -d2[:, 0]], -1), np.stack([-d1[:, 1], d1[:, 0]], -1)], 1)
    inv = inv / det[:, None, None]
    E = np.stack([e1, e2], -1)  # (n,3,2)
    S = E @ inv
    G = np.transpose(S, (0, 2, 1)) @ S
    a, b, c = G[:, 0, 0], G[:, 0, 1], G[:, 1, 1]
    disc = np.sqrt((a - c) ** 2 + 4 * b * b)
    smax = np.sqrt(0.5 * (a + c + disc))
    smin = np.sqrt(np.maximum(0.0, 0.5 * (a + c - disc)))
    a3 = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    return smax, smin, a3, 0.5 * det


def group_metrics(V, VT, faces):
    f = np.array(faces)
    P, Q = V[f[:, :, 0]], VT[f[:, :, 1]]
    smax, smin, a3, auv = tri_sv(P, Q)
    k = math.sqrt(np.abs(auv).sum() / a3.sum())
    smax, smin = smax * k, smin * k
    l2t = np.sqrt(0.5 * (smax ** 2 + smin ** 2))
    w = a3 > 0
    A = a3[w].sum()
    return {
        "tri_l2": l2t,
        "area": A,
        "l2": math.sqrt((a3[w] * l2t[w] ** 2).sum() / A),
        "linf": smax[w].max(),
        "angle": (a3[w] * 0.5 * (smax[w] / smin[w] + smin[w] / smax[w])).sum() / A,
        "areadist": (a3[w] * 0.5 * (smax[w] * smin[w] + 1 / (smax[w] * smin[w]))).sum() / A,
    }


def combine(parts):
    A = sum(p["area"] for p in parts)
    return {
        "area": A,
        "l2": math.sqrt(sum(p["area"] * p["l2"] ** 2 for p in parts) / A),
        "linf": max(p["linf"] for p in parts),
        "angle": sum(p["area"] * p["angle"] for p in parts) / A,
        "areadist": sum(p["area"] * p["areadist"] for p in parts) / A,
    }


def obj_figures(path):
    V, VT, G, order, _ = read_obj(path)
    per_group = {g: group_metrics(V, VT, f) for g, f in G.items()}
    per_fid = defaultdict(list)
    for g, m in per_group.items():
        per_fid[int(GROUP_RE.match(g).group(1))].append(m)
    per_parcel = {fid: combine(ms) for fid, ms in per_fid.items()}
    total = combine(list(per_parcel.values()))
    face_l2 = np.array([per_group[g]["tri_l2"][i] for g, i in order])
    return per_parcel, total, face_l2, G, V, VT


def scale_colour(l2, scale):
    stops, rgb = scale["stops"], np.array(scale["rgb"], float)
    if not math.isfinite(l2):
        return np.array(scale["invalid"], float)
    if l2 <= stops[0]:
        return rgb[0]
    for i in range(len(stops) - 1):
        if l2 < stops[i + 1]:
            f = (l2 - stops[i]) / (stops[i + 1] - stops[i])
            return rgb[i] + f * (rgb[i + 1] - rgb[i])
    return rgb[-1]


class Distortion(ctypes.Structure):
    _fields_ = [("l2_stretch", ctypes.c_double), ("linf_stretch", ctypes.c_double),
                ("angle_distortion", ctypes.c_double), ("area_distortion", ctypes.c_double),
                ("surface_area", ctypes.c_double), ("flipped", ctypes.c_size_t),
                ("mirrored", ctypes.c_size_t), ("triangles", ctypes.c_size_t)]


def metrics_module(V, VT, faces):
    """trs_mesh_distortion (the metrics module) on one OBJ group."""
    lib = ctypes.CDLL(str(LIB))
    ctx = ctypes.c_void_p()
    assert lib.trs_ctx_create(ctypes.byref(ctx)) == 0
    try:
        f = np.array(faces)
        used, inv = np.unique(f[:, :, 0], return_inverse=True)
        xyz = np.ascontiguousarray(V[used] - V[used].mean(0), dtype=np.float64)
        uv = np.zeros((len(used), 2))
        uv[inv.reshape(-1)] = VT[f[:, :, 1].reshape(-1)]
        tris = np.ascontiguousarray(inv.reshape(-1, 3), dtype=np.int32)
        d = Distortion()
        dp = ctypes.POINTER(ctypes.c_double)
        rc = lib.trs_mesh_distortion(ctx, ctypes.c_size_t(len(used)), xyz.ctypes.data_as(dp),
                                     ctypes.c_size_t(len(tris)),
                                     tris.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                                     np.ascontiguousarray(uv).ctypes.data_as(dp), ctypes.byref(d))
        assert rc == 0
        return d
    finally:
        lib.trs_ctx_destroy(ctx)


def read_png(path):
    return gdal.Open(str(path)).ReadAsArray().astype(np.int32)  # (bands, H, W)


# ---- synthetic surfaces ---------------------------------------------------------

@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    out = {}
    base = tmp_path_factory.mktemp("compare_synth")
    for s in SURFACES:
        d = base / s
        r = run("compare", "--synthetic", s, "-o", d, "-q", *SMALL)
        assert r.returncode == 0, r.stderr
        out[s] = (d, json.loads((d / "summary.json").read_text()))
    return out


@pytest.mark.parametrize("surface", SURFACES)
def test_summary_has_the_keys_scripts_rely_on(synth, surface):
    d, js = synth[surface]
    for k in ("snr_rms", "l2_stretch"):
        assert set(js[k]) >= {"flatten", "projection"}
        assert all(isinstance(js[k][m], float) for m in ("flatten", "projection"))
    for k in ("linf_stretch", "angle_distortion", "area_distortion", "flipped", "mirrored"):
        assert set(js[k]) >= {"flatten", "projection"}
    for f in ("overview.png", "heatmap_flatten.png", "heatmap_projection.png", "heatmaps.png",
              "tris.i32", "snr.png", "metrics.csv", "summary.md", "flatten.obj", "flatten.mtl",
              "projection.obj", "projection.mtl", "reference.obj", "texture.png"):
        assert (d / f).stat().st_size > 0, f


@pytest.mark.parametrize("surface", SURFACES)
def test_flatten_snr_at_least_twice_projection(synth, surface):
    _, js = synth[surface]
    assert js["snr_rms"]["flatten"] >= 2 * js["snr_rms"]["projection"], js["snr_rms"]
    assert js["snr_reference"]["pixels"] > 5000


@pytest.mark.parametrize("surface", SURFACES)
def test_flatten_l2_under_1_01_recomputed_from_obj(synth, surface):
    d, js = synth[surface]
    for m in ("flatten", "projection"):
        _, total, _, G, _, _ = obj_figures(d / f"{m}.obj")
        assert list(G) == ["parcel_0"]
        assert total["l2"] == pytest.approx(js["l2_stretch"][m], rel=1e-6, abs=1e-7)
        assert total["linf"] == pytest.approx(js["linf_stretch"][m], rel=1e-5)
    assert js["l2_stretch"]["flatten"] < 1.01
    # the reference is the exact unfolding: isometric
    _, ref, _, _, _, _ = obj_figures(d / "reference.obj")
    assert ref["l2"] == pytest.approx(1.0, abs=1e-6) and ref["linf"] == pytest.approx(1.0, abs=1e-5)


def test_projection_on_the_ridge_shows_the_slope_stretch(synth):
    # 40-degree faces: top-down UV is compressed by cos 40 across the slope;
    # after scaling UV area to surface area the singular values are
    # sqrt(1/cos40) and sqrt(cos40), so L2 = sqrt((1/c + c)/2) on every triangle
    d, js = synth["ridge"]
    c = math.cos(math.radians(40))
    expect = math.sqrt((1 / c + c) / 2)
    assert js["l2_stretch"]["projection"] == pytest.approx(expect, rel=1e-6)
    assert js["linf_stretch"]["projection"] == pytest.approx(math.sqrt(1 / c), rel=1e-6)


@pytest.mark.parametrize("surface", ["ridge", "cone"])
def test_heat_map_colour_is_the_stretch_of_the_triangle_hit(synth, surface):
    d, js = synth[surface]
    W, H = js["render"]["width"], js["render"]["height"]
    tris = np.fromfile(d / "tris.i32", dtype="<i4").reshape(H, W)
    scale = js["colour_scale"]
    for m in ("flatten", "projection"):
        _, _, face_l2, _, _, _ = obj_figures(d / f"{m}.obj")
        img = read_png(d / f"heatmap_{m}.png")[:3, :H, :W]
        ys, xs = np.nonzero(tris >= 0)
        assert len(ys) > 1000
        exp = np.array([scale_colour(face_l2[t], scale) for t in tris[ys, xs]])
        got = img[:, ys, xs].T
        assert np.abs(got - exp).max() <= 1.0 + 1e-9
        bg = np.nonzero(tris == -1)
        assert (img[:, bg[0], bg[1]].T == np.array(scale["background"])).all()


def render_tris(obj, js, tmp_path):
    """The renderer's own --tris buffer of an OBJ at the camera summary.json gives."""
    c = js["render"]["camera"]
    W, H = js["render"]["width"], js["render"]["height"]
    out = tmp_path / "tris_render.i32"
    r = run("render", "--mesh", obj, "--pos", ",".join("%.6f" % v for v in c["pos"]),
            "--look", ",".join("%.6f" % v for v in c["look"]),
            "--up", ",".join("%.6f" % v for v in c["up"]), "--vfov", "%.6f" % c["vfov"],
            "--width", W, "--height", H, "--spp", 1, "--tris", out, "-o", tmp_path / "r.png")
    if r.returncode != 0:
        pytest.skip("terrascene render --mesh not available: " + r.stderr.strip()[:200])
    return np.fromfile(out, dtype="<i4").reshape(H, W)


@pytest.mark.parametrize("surface", ["ridge", "cylinder"])
def test_heat_map_against_the_renderers_own_triangle_buffer(synth, surface, tmp_path):
    # an independent render of flatten.obj (OBJ face order) at the same camera
    d, js = synth[surface]
    W, H = js["render"]["width"], js["render"]["height"]
    theirs = render_tris(d / "flatten.obj", js, tmp_path)
    ours = np.fromfile(d / "tris.i32", dtype="<i4").reshape(H, W)
    hit = (theirs >= 0) | (ours >= 0)
    agree = (theirs == ours)[hit].mean()
    assert agree > 0.995, agree
    scale = js["colour_scale"]
    for m in ("flatten", "projection"):
        _, _, face_l2, _, _, _ = obj_figures(d / f"{m}.obj")
        img = read_png(d / f"heatmap_{m}.png")[:3, :H, :W]
        ys, xs = np.nonzero((theirs >= 0) & (theirs == ours))
        exp = np.array([scale_colour(face_l2[t], scale) for t in theirs[ys, xs]])
        assert np.abs(img[:, ys, xs].T - exp).max() <= 1.0 + 1e-9


def test_surface_at_utm_scale_gives_the_same_figures(synth, tmp_path):
    d0, js0 = synth["ridge"]
    r = run("compare", "--synthetic", "ridge", "--offset", "400000,3600000", "-o", tmp_path, "-q",
            *SMALL)
    assert r.returncode == 0, r.stderr
    js = json.loads((tmp_path / "summary.json").read_text())
    for m in ("flatten", "projection"):
        assert js["l2_stretch"][m] == pytest.approx(js0["l2_stretch"][m], rel=1e-6)
    assert js["snr_rms"]["projection"] == pytest.approx(js0["snr_rms"]["projection"], rel=0.05)
    assert js["snr_rms"]["flatten"] >= 2 * js["snr_rms"]["projection"]
    V, _, _, _, _ = read_obj(tmp_path / "flatten.obj")
    assert V[:, 0].min() > 399000 and V[:, 1].min() > 3599000


def test_bad_usage_is_refused(tmp_path):
    assert run("compare", "--synthetic", "sphere", "-o", tmp_path).returncode == 2
    assert run("compare", "--synthetic", "ridge").returncode == 2
    assert run("compare", "-o", tmp_path).returncode == 2
    r = run("compare", "--help")
    assert r.returncode == 0 and "--synthetic" in r.stdout


# ---- the sample scene -------------------------------------------------------------

SAMPLE_INPUTS = ["--parcels", SAMPLE / "parcels.gpkg", "--elevation", SAMPLE / "elevation.gpkg",
                 "--textures", SAMPLE / "textures.csv"]
need_sample = pytest.mark.skipif(not (SAMPLE / "parcels.gpkg").exists(), reason="no samples/hilla")


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare_scene") / "out"
    r = run("compare", *SAMPLE_INPUTS, "-o", d, "-q", *SMALL)
    assert r.returncode == 0, r.stderr
    return d, json.loads((d / "summary.json").read_text())


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@need_sample
def test_scene_outputs_and_keys(scene):
    d, js = scene
    assert js["mode"] == "scene"
    for k in ("snr_rms", "l2_stretch", "snr_rms_steep_quarter", "snr_rms_closeup"):
        assert set(js[k]) >= {"flatten", "projection"}
    for f in ("overview.png", "closeup.png", "heatmaps.png", "snr.png", "summary.md"):
        assert (d / f).stat().st_size > 0
    rows = read_csv(d / "metrics.csv")
    assert len(rows) == js["parcels"]
    assert "Worst 10 parcels" in (d / "summary.md").read_text()


@need_sample
def test_metrics_csv_equals_the_metrics_module(scene):
    d, js = scene
    rows = {int(r["fid"]): r for r in read_csv(d / "metrics.csv")}
    for m in ("flatten", "projection"):
        per_parcel, total, _, G, V, VT = obj_figures(d / f"{m}.obj")
        assert total["l2"] == pytest.approx(js["l2_stretch"][m], rel=1e-5)
        assert set(per_parcel) == set(rows)
        # the metrics module through trs_mesh_distortion, group by group
        mod = defaultdict(list)
        for g, faces in G.items():
            dd = metrics_module(V, VT, faces)
            mod[int(GROUP_RE.match(g).group(1))].append(
                {"area": dd.surface_area, "l2": dd.l2_stretch, "linf": dd.linf_stretch,
                 "angle": dd.angle_distortion, "areadist": dd.area_distortion})
        for fid, row in rows.items():
            mm = combine(mod[fid])
            for key, col in (("l2", "l2"), ("linf", "linf"), ("angle", "angle"),
                             ("areadist", "area")):
                v = float(row[f"{m}_{col}"])
                # the OBJ keeps micrometres: a sliver's worst singular value moves a little
                assert v == pytest.approx(mm[key], rel=1e-4 if key == "linf" else 1e-6), (m, fid, col)
                if key != "linf" and mm["linf"] < 50:  # numpy, away from slivers
                    assert v == pytest.approx(per_parcel[fid][key], rel=1e-5), (m, fid, col)
            assert float(row["surface_area_m2"]) == pytest.approx(per_parcel[fid]["area"], rel=1e-6)


@need_sample
def test_scene_heat_map_matches_triangles(scene):
    d, js = scene
    W, H = js["render"]["width"], js["render"]["height"]
    tris = np.fromfile(d / "tris.i32", dtype="<i4").reshape(H, W)
    scale = js["colour_scale"]
    _, _, face_l2, _, _, _ = obj_figures(d / "projection.obj")
    img = read_png(d / "heatmap_projection.png")[:3, :H, :W]
    ys, xs = np.nonzero(tris >= 0)
    exp = np.array([scale_colour(face_l2[t], scale) for t in tris[ys, xs]])
    assert np.abs(img[:, ys, xs].T - exp).max() <= 1.0 + 1e-9
    out = np.nonzero(tris == -2)
    assert (img[:, out[0], out[1]].T == np.array(scale["outside"])).all()


@need_sample
def test_steepest_parcel_is_the_one_with_the_largest_mean_slope(scene):
    d, js = scene
    rows = read_csv(d / "metrics.csv")
    best = max(rows, key=lambda r: float(r["mean_slope_deg"] or "nan"))
    assert js["steepest_parcel"]["fid"] == int(best["fid"])
    # and that slope is the area-weighted mean triangle slope of the OBJ group(s)
    V, _, G, _, _ = read_obj(d / "flatten.obj")
    faces = np.array([f for g, f in G.items() if int(GROUP_RE.match(g).group(1)) == int(best["fid"])
                      for f in f])
    P = V[faces[:, :, 0]]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    a = 0.5 * np.linalg.norm(n, axis=1)
    slope = np.degrees(np.arccos(np.abs(n[:, 2]) / (2 * a)))
    assert float(best["mean_slope_deg"]) == pytest.approx((a * slope).sum() / a.sum(), rel=1e-6)


@need_sample
def test_write_stretch_all_or_nothing(tmp_path):
    src = tmp_path / "parcels.gpkg"
    shutil.copy(SAMPLE / "parcels.gpkg", src)
    inputs = ["--parcels", src, "--elevation", SAMPLE / "elevation.gpkg", "--textures",
              SAMPLE / "textures.csv"]
    # an injected failure leaves the layer as it was
    r = run("compare", *inputs, "-o", tmp_path / "fail", "-q", "--write-stretch", *SMALL,
            env={"TERRASCENE_TEST_FAIL_WRITE_AFTER": "3"})
    assert r.returncode != 0
    ds = ogr.Open(str(src))
    lyr = ds.GetLayer(0)
    assert lyr.GetLayerDefn().GetFieldIndex("tex_stretch") < 0
    ds = None
    r = run("compare", *inputs, "-o", tmp_path / "ok", "-q", "--write-stretch", *SMALL)
    assert r.returncode == 0, r.stderr
    rows = {int(x["fid"]): float(x["flatten_l2"]) for x in read_csv(tmp_path / "ok" / "metrics.csv")
            if x["flatten_l2"]}
    ds = ogr.Open(str(src))
    lyr = ds.GetLayer(0)
    got = {f.GetFID(): f.GetField("tex_stretch") for f in lyr}
    assert set(rows) <= set(got)
    for fid, v in rows.items():
        assert got[fid] == pytest.approx(v, rel=1e-9)
