"""Bindings of the comparison stage and the stretch colour scale (issue 14):
Scene.compare() (trs_compare_run), stretch_colour / stretch_scale,
read_image.  Ground truth: the metrics through another entry point
(Scene.distortion), triangle areas and slopes recomputed with numpy from the
TIN, the README's documented colour stops, the generated land's stray point
found with OGR.  GPL-2.0-or-later.
"""
import math
import os
import sys

import numpy as np
import pytest
from osgeo import ogr

import terrascene as ts

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "cli"))
import compare_land  # noqa: E402

DOC_STOPS = [(1.00, (49, 54, 149)), (1.02, (69, 117, 180)), (1.05, (116, 173, 209)),
             (1.10, (254, 224, 144)), (1.25, (253, 174, 97)), (1.50, (244, 109, 67)),
             (2.00, (165, 0, 38))]


@pytest.fixture(scope="module")
def land(tmp_path_factory):
    d = tmp_path_factory.mktemp("bind_compare")
    pp, ep, tp = compare_land.write(str(d))
    s = ts.Scene()
    s.read_parcels(pp + ":parcels", ("corn", "wheat"))
    s.read_elevation(ep)
    s.read_textures(tp)
    s.run(("flatten", "projection"), prepare=False)
    return s, s.compare(), pp


def tri_geometry(tin):
    P = tin.xyz[tin.tris]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    nn = np.linalg.norm(n, axis=1)
    return 0.5 * nn, np.degrees(np.arccos(np.clip(np.abs(n[:, 2]) / np.where(nn > 0, nn, 1), 0, 1)))


def test_per_parcel_figures_are_the_metrics_modules(land):
    s, c, _ = land
    assert len(c) == s.info().parcels
    for i in range(len(c)):
        p = c.parcel(i)
        assert p["fid"] == s.parcel_fid(i)
        for m in ("flatten", "projection"):
            d = s.distortion(m, parcel=i)
            assert p[m].l2_stretch == pytest.approx(d.l2_stretch, rel=1e-12)
            assert p[m].linf_stretch == pytest.approx(d.linf_stretch, rel=1e-12)


def test_triangle_l2_aggregates_to_the_parcel_figure(land):
    s, c, _ = land
    tin = s.tin()
    area, _ = tri_geometry(tin)
    for m in ("flatten", "projection"):
        l2 = c.triangle_l2(m)
        assert l2.shape == (len(tin.tris),)
        assert np.isnan(l2[tin.tri_parcel < 0]).all()
        for i in range(len(c)):
            a, b = tin.parcel_tri_start[i], tin.parcel_tri_start[i + 1]
            w = area[a:b] > 0
            rms = math.sqrt((area[a:b][w] * l2[a:b][w] ** 2).sum() / area[a:b][w].sum())
            assert rms == pytest.approx(c.parcel(i)[m].l2_stretch, rel=1e-9)


def test_steep_triangles_and_artefact_flags(land):
    s, c, pp = land
    tin = s.tin()
    _, slope = tri_geometry(tin)
    summ = c.summary()
    steep = c.triangle_steep()
    thr = summ["source_max_slope_deg"] + 1.0  # TRS_COMPARE_STEEP_MARGIN, the default
    inside = tin.tri_parcel >= 0
    assert (steep[inside] == (slope[inside] > thr)).all()
    flagged = set()
    for i in range(len(c)):
        p = c.parcel(i)
        a, b = tin.parcel_tri_start[i], tin.parcel_tri_start[i + 1]
        assert p["steep_triangles"] == int(steep[a:b].sum())
        assert p["artefact"] == (p["steep_triangles"] > 0)
        if p["artefact"]:
            flagged.add(p["fid"])
    assert summ["artefact_parcels"] == len(flagged) >= 1
    ds = ogr.Open(pp)
    pt = ogr.Geometry(ogr.wkbPoint)
    pt.AddPoint_2D(compare_land.E0 + compare_land.STRAY[0], compare_land.N0 + compare_land.STRAY[1])
    stray = [f.GetFID() for f in ds.GetLayer(0) if f.GetGeometryRef().Contains(pt)]
    assert stray and stray[0] in flagged


def test_tallies_and_verdict(land):
    _, c, _ = land
    summ = c.summary()
    ps = [p for p in c.parcels() if p["triangles"] and not p["artefact"]]
    for fig in ("l2", "linf"):
        t = summ[fig + "_clean"]
        w = [p[fig + "_winner"] for p in ps]
        assert (t["flatten"], t["projection"], t["ties"]) == \
            (w.count("flatten"), w.count("projection"), w.count("tie"))
        # the winner of each parcel is the lower figure (ties within 1e-7)
        for p in ps:
            f = getattr(p["flatten"], fig + "_stretch")
            q = getattr(p["projection"], fig + "_stretch")
            if abs(f - q) > 1e-7 * max(f, q):
                assert p[fig + "_winner"] == ("flatten" if f < q else "projection")
    assert summ["l2_verdict"] in ("flatten", "projection", "tie", "mixed")
    med = np.median([p["flatten"].l2_stretch for p in ps])
    assert summ["clean"]["flatten"]["median_l2"] == pytest.approx(med, rel=1e-12)


def test_compare_needs_both_mappings(tmp_path):
    pp, ep, tp = compare_land.write(str(tmp_path))
    s = ts.Scene()
    s.read_parcels(pp + ":parcels", ("corn", "wheat"))
    s.read_elevation(ep)
    s.run(("flatten",), select=False, prepare=False)
    with pytest.raises(ts.MisuseError) as e:
        s.compare()
    assert "both mappings" in str(e.value)


def test_stretch_scale_is_the_documented_one():
    sc = ts.stretch_scale()
    assert [(round(v, 6), rgb) for v, rgb in sc["stops"]] == DOC_STOPS
    assert sc["invalid"] == (0, 0, 0)
    for v, rgb in DOC_STOPS:
        assert ts.stretch_colour(v) == rgb
    assert ts.stretch_colour(0.3) == DOC_STOPS[0][1]
    assert ts.stretch_colour(7.0) == DOC_STOPS[-1][1]
    assert ts.stretch_colour(float("nan")) == (0, 0, 0)
    mid = ts.stretch_colour(1.075)
    want = [round(0.5 * (a + b)) for a, b in zip(DOC_STOPS[2][1], DOC_STOPS[3][1])]
    assert all(abs(x - y) <= 1 for x, y in zip(mid, want))


def test_read_image_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (13, 17, 4), dtype=np.uint8)
    img[..., 3] = 255  # (OpenImageIO associates a partial alpha on reading)
    p = tmp_path / "x.png"
    ts.write_image(p, img)
    back = ts.read_image(p)
    assert back.shape == (13, 17, 4) and (back == img).all()
    with pytest.raises(ts.FileError) as e:
        ts.read_image(tmp_path / "missing.png")
    assert "missing.png" in str(e.value)


def test_synthetic_surfaces_unfold_isometrically():
    """The generator compare --synthetic uses, through the bindings: every
    edge keeps its 3D length in the exact unfolding (numpy), triangles keep
    their orientation seen from above."""
    names = ts.synthetic_names()
    assert names == ["ridge", "cylinder", "cone", "three-triangles"]
    for n in names:
        s = ts.synthetic_surface(n)
        X, T, U = s["xyz"], s["tris"], s["uv_exact"]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            l3 = np.linalg.norm(X[T[:, b]] - X[T[:, a]], axis=1)
            l2 = np.linalg.norm(U[T[:, b]] - U[T[:, a]], axis=1)
            assert np.abs(l2 / l3 - 1).max() < 1e-9, n
        P, Q = X[T][:, :, :2], U[T]
        sa = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        sb = np.cross(Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0])
        assert (sa > 0).all() and (sb > 0).all(), n
    ridge = ts.synthetic_surface("ridge")
    assert np.degrees(np.arctan(np.abs(ridge["xyz"][:, 2]).max() / np.abs(ridge["xyz"][:, 0]).max())) \
        == pytest.approx(40.0, abs=1e-9)
    with pytest.raises(ts.MisuseError) as e:
        ts.synthetic_surface("sphere")
    assert "sphere" in str(e.value)


def test_fit_similarity_recovers_a_rotation_and_scale():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(30, 2))
    ang, sc, t = 0.7, 1.9, np.array([4.0, -2.0])
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    dst = sc * src @ R.T + t
    a, b, tx, ty = ts.fit_similarity(src, dst)
    assert math.hypot(a, b) == pytest.approx(sc, rel=1e-12)
    assert math.atan2(b, a) == pytest.approx(ang, abs=1e-12)
    assert (tx, ty) == pytest.approx(tuple(t), abs=1e-12)


# ---- the SNR protocol's rules in the library (issue 14 item 1) --------------
# trs_compare_reference / _snr_counts / _steepest_parcel / _snr_pool /
# _parcel_camera: what `compare` used to decide in cmd_compare.c.  Ground
# truth: the rule as README / terrascene.h state it, computed here with numpy
# from the comparison's per-parcel figures and the TIN.

def _pooled(num, den):
    if den > 0:
        return math.sqrt(num / den), False
    return math.sqrt(num), True


def test_snr_counts_and_pool_follow_the_stated_rule(land):
    s, c, _ = land
    n = len(c)
    assert n >= 8
    pars = c.parcels()
    rng = np.random.default_rng(14)
    # a reference whose per-parcel L2 is below both methods on some parcels,
    # above one of them on others, NaN on one
    pl2 = np.empty(n)
    for i, p in enumerate(pars):
        lo = min(p["flatten"].l2_stretch, p["projection"].l2_stretch)
        pl2[i] = lo - 1e-6 if i % 3 else max(p["flatten"].l2_stretch, p["projection"].l2_stretch)
    pl2[1] = float("nan")
    expect = [p["triangles"] > 0 and math.isfinite(pl2[i])
              and pl2[i] < p["flatten"].l2_stretch and pl2[i] < p["projection"].l2_stretch
              for i, p in enumerate(pars)]
    assert 0 < sum(expect) < n
    assert [c.snr_counts(i, pl2) for i in range(n)] == expect
    assert all(c.snr_counts(i) for i in range(n))  # exact reference: all count
    assert not c.snr_counts(n, pl2)                # out of range

    sums = rng.uniform(1.0, 10.0, (n, 3))
    sums[:, 0] *= 100.0
    px = rng.integers(0, 500, n)
    sums[4, 2] = 0.0  # projection identical to the reference on parcel 4
    got = c.snr_pool(sums, px, (11.0, 7.0), (False, True), 12345, ref_parcel_l2=pl2)
    idx = [i for i in range(n) if expect[i]]
    assert got["parcels"] == len(idx)
    assert got["pixels"] == int(px[idx].sum())
    num = sums[idx, 0].sum()
    for k, m in enumerate(("flatten", "projection")):
        v, ident = _pooled(num, sums[idx, 1 + k].sum())
        assert got["snr"][m] == pytest.approx(v, rel=1e-12)
        assert got["identical"][m] == ident
        beaten = sum(1 for i, p in enumerate(pars)
                     if p["triangles"] > 0 and not (pl2[i] < p[m].l2_stretch))
        assert got["ref_beaten"][m] == beaten
    # the steepest quarter: ceil(n / 4) parcels by mean slope, counted ones pooled
    slopes = np.array([p["mean_slope_deg"] for p in pars])
    q = (n + 3) // 4
    top = list(np.argsort(-slopes, kind="stable")[:q])
    assert got["steep_quarter"] == q
    assert got["steep_quarter_min_slope_deg"] == pytest.approx(slopes[top].min(), rel=1e-12)
    topc = [i for i in top if expect[i]]
    for k, m in enumerate(("flatten", "projection")):
        if topc:
            v, ident = _pooled(sums[topc, 0].sum(), sums[topc, 1 + k].sum())
            assert got["snr_steep"][m] == pytest.approx(v, rel=1e-12)
            assert got["steep_identical"][m] == ident
        else:
            assert math.isnan(got["snr_steep"][m])
    # an exact reference: the whole view's figures as given, nothing beaten
    ex = c.snr_pool(sums, px, (11.0, 7.0), (False, True), 12345)
    assert ex["parcels"] == n and ex["pixels"] == 12345
    assert ex["snr"] == {"flatten": 11.0, "projection": 7.0}
    assert ex["identical"] == {"flatten": False, "projection": True}
    assert ex["ref_beaten"] == {"flatten": 0, "projection": 0}


def test_steepest_parcel_and_its_close_up_camera(land):
    s, c, _ = land
    tin = s.tin()
    P = tin.xyz[tin.tris]
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    slope = np.degrees(np.arccos(np.clip(np.abs(nrm[:, 2]) / np.where(area > 0, 2 * area, 1), 0, 1)))
    mean = []
    for i in range(len(c)):
        a, b = tin.parcel_tri_start[i], tin.parcel_tri_start[i + 1]
        mean.append((area[a:b] * slope[a:b]).sum() / area[a:b].sum() if b > a else float("nan"))
    best = int(np.nanargmax(mean))
    assert c.steepest_parcel() == best
    cam = s.parcel_camera(best, 960, 640)
    assert cam is not None
    a, b = tin.parcel_tri_start[best], tin.parcel_tri_start[best + 1]
    cen = (area[a:b, None] * P[a:b].mean(axis=1)).sum(axis=0) / area[a:b].sum() + np.array(tin.origin)
    look = np.array(cam.look[:])
    pos = np.array(cam.pos[:])
    assert look[:2] == pytest.approx(cen[:2], abs=1e-6)
    # it stands downhill: the horizontal view direction points along -(mean normal)
    n_mean = nrm[a:b].sum(axis=0)
    d = look - pos
    assert np.dot(d[:2], n_mean[:2]) < 0
    # tilt 55 degrees from straight down; every corner of the parcel in the view cone
    tilt = math.degrees(math.acos(-d[2] / np.linalg.norm(d)))
    assert tilt == pytest.approx(55.0, abs=1e-6)
    assert cam.vfov == pytest.approx(40.0)
    corners = P[a:b].reshape(-1, 3) + np.array(tin.origin)
    rays = corners - pos
    cosang = rays @ d / (np.linalg.norm(rays, axis=1) * np.linalg.norm(d))
    assert (cosang > math.cos(math.radians(20.0))).all()


def test_real_land_reference_is_the_refined_flattening(tmp_path):
    pp, ep, tp = compare_land.write(str(tmp_path))
    s = ts.Scene()
    s.read_parcels(pp + ":parcels", ("corn", "wheat"))
    s.read_elevation(ep)
    s.read_textures(tp)
    s.build_tin()
    ref, l2, pl2 = s.compare_reference(refine=30)
    uv = s.uv("flatten", copy=True)
    tin = s.tin()
    n = int(tin.parcel_tri_start[len(pl2)])
    assert ref.shape == (n, 6)
    assert np.array_equal(ref, np.asarray(uv.uv).reshape(-1, 6)[:n])
    assert l2 == pytest.approx(s.distortion("flatten").l2_stretch, rel=1e-12)
    for i in range(len(pl2)):
        assert pl2[i] == pytest.approx(s.distortion("flatten", parcel=i).l2_stretch, rel=1e-12,
                                       nan_ok=True)


def test_exact_reference_is_the_surfaces_unfolding():
    """On a synthetic surface the reference is its exact unfolding, whose L2
    stretch is exactly 1 (isometric); the projection's is sqrt((1/c + c)/2)
    on the 40-degree ridge, so the one parcel counts."""
    surf = ts.synthetic_surface("ridge")
    s = ts.Scene.from_mesh(surf["xyz"], surf["tris"])
    s.flatten(method="flatten")
    s.flatten(method="projection")
    ref, l2, pl2 = s.compare_reference(exact=surf)
    want = surf["uv_exact"][surf["tris"]].reshape(-1, 6)
    assert np.array_equal(ref, want)
    assert l2 == pytest.approx(1.0, abs=1e-12) and pl2[0] == pytest.approx(1.0, abs=1e-12)
    c = s.compare()
    c40 = math.cos(math.radians(40.0))
    assert c.parcel(0)["projection"].l2_stretch == pytest.approx(math.sqrt(0.5 * (1 / c40 + c40)))
    # the exact reference always counts; another surface is not this mesh
    assert c.snr_counts(0)
    other = ts.synthetic_surface("cone")
    with pytest.raises(ts.MisuseError):
        s.compare_reference(exact=other)


def test_compare_texture_is_the_documented_pattern():
    """trs_compare_texture against the formula terrascene.h states: checker
    (95 / 165, 64 px) + 35 sin(2 pi (x + y/4) / 32) + block noise in -25..25
    constant over 4 x 4 pixels; R, B = 0.85, 0.55 of G; opaque."""
    t = ts.compare_texture()
    assert t.shape == (512, 512, 4) and t.dtype == np.uint8
    assert (t[..., 3] == 255).all()
    y, x = np.mgrid[0:512, 0:512]
    base = np.where(((x // 64 + y // 64) & 1) == 1, 165.0, 95.0)
    base += 35.0 * np.sin(2.0 * np.pi * (x + 0.25 * y) / 32.0)
    g = t[..., 1].astype(float)
    free = (base > 26) & (base < 229)  # never clamped
    res = (g - base)[free]
    assert res.min() >= -25.5 - 1e-9 and res.max() <= 25.5 + 1e-9
    assert res.max() - res.min() > 40  # the noise is there
    # constant over 4 x 4 blocks: the residual varies by rounding only
    r = np.where(free, g - base, np.nan).reshape(128, 4, 128, 4)
    spread = np.nanmax(r, axis=(1, 3)) - np.nanmin(r, axis=(1, 3))
    assert np.nanmax(spread) <= 1.0 + 1e-9
    assert (np.abs(t[..., 0] - 0.85 * g) <= 0.5 + 0.85 * 0.5 + 1e-9).all()
    assert (np.abs(t[..., 2] - 0.55 * g) <= 0.5 + 0.55 * 0.5 + 1e-9).all()
