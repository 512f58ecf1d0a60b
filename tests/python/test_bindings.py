"""Tests of the ctypes bindings (bindings/python/terrascene).

Expectations come from the header text, from the fixture's own design
(dominant vegetation recomputed here from the areas) or from geometry
(orthographic pixel -> ground point), never from earlier outputs.
"""
import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import terrascene as ts
from terrascene import _lib

from wkbutil import multipolygon_wkb, polygon_wkb, square, write_png

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
HEADER = os.path.join(ROOT, "core", "include", "terrascene.h")

E0, N0 = 400000.0, 3600000.0      # UTM-scale origin of the fixture (EPSG:32638)
CELL = 100.0
VEG = ["corn", "wheat", "barley", "unused"]
# texture table order differs from the field order so that the tie rule
# (earlier TABLE row wins) is distinguishable from "earlier field wins"
TEX_ORDER = ["barley", "wheat", "corn", "unused"]
TEX_RGB = {"barley": (200, 180, 60), "wheat": (230, 210, 120), "corn": (40, 150, 40),
           "unused": (120, 90, 60)}
FIDS = [10, 11, 12, 13, 14, 15]
AREAS = np.array([
    [5000, 2000, 1000, 0],            # corn
    [0, 6000, 100, 0],                # wheat
    [3000, 1000, 3000, 0],            # tie corn/barley -> barley (table row 0)
    [0, 0, 0, 0],                     # all zero -> unused
    [np.nan, np.nan, np.nan, np.nan], # all NULL -> unused
    [np.nan, 10, 20, 9000],           # unused field largest
], dtype=np.float64)


def needs(*names):
    missing = [n for n in names if not _lib.has(n)]
    return pytest.mark.skipif(bool(missing), reason="core does not export %s yet"
                              % ", ".join(missing))


def expected_vegetation(areas, veg, table_order, unused="unused"):
    """Independent dominant-vegetation rule: max area; ties -> earlier table row;
    all zero/NULL -> unused."""
    out = []
    for row in areas:
        vals = [0.0 if math.isnan(v) else v for v in row]
        best = max(vals)
        if best <= 0:
            out.append(unused)
            continue
        cands = [veg[i] for i, v in enumerate(vals) if v == best]
        out.append(min(cands, key=table_order.index))
    return out


def parcels_wkb():
    wkb = []
    for k in range(6):
        r, c = divmod(k, 3)
        wkb.append(polygon_wkb([square(E0 + c * CELL, N0 + r * CELL, CELL)]))
    return wkb


def elevation_points(step=20.0):
    xs = np.arange(-60.0, 3 * CELL + 61, step)
    ys = np.arange(-60.0, 2 * CELL + 61, step)
    gx, gy = np.meshgrid(xs, ys)
    z = 30.0 + 0.05 * gx + 8.0 * np.exp(-((gx - 150) ** 2 + (gy - 100) ** 2) / 4000.0)
    return np.column_stack([gx.ravel() + E0, gy.ravel() + N0, z.ravel()])


@pytest.fixture
def textures(tmp_path):
    paths = [write_png(str(tmp_path / ("%s.png" % v)), 16, 16, TEX_RGB[v]) for v in TEX_ORDER]
    return [1, 2, 3, 4], TEX_ORDER, paths


@pytest.fixture
def scene(textures):
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    s = ts.Scene()
    s.add_parcels(parcels_wkb(), FIDS, VEG, AREAS, crs="EPSG:32638")
    s.add_points(elevation_points(), crs="EPSG:32638")
    s.set_textures(*textures)
    yield s
    s.close()


# ---------------------------------------------------------------------------
# the declarations match the header
# ---------------------------------------------------------------------------
def _header_text():
    with open(HEADER) as fh:
        text = fh.read()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return text


def test_every_header_function_is_declared():
    text = _header_text()
    names = set(re.findall(r"TRS_API\s+[\w\s\*]+?\b(trs_\w+)\s*\(", text))
    assert len(names) >= 40
    assert names == set(_lib.FUNCTIONS), (names ^ set(_lib.FUNCTIONS))


def test_function_arity_matches_header():
    text = _header_text()
    for m in re.finditer(r"TRS_API\s+[\w\s\*]+?\b(trs_\w+)\s*\(([^;]*?)\)\s*;", text, re.S):
        name, args = m.group(1), m.group(2).strip()
        n = 0 if args in ("", "void") else args.count(",") + 1
        assert len(_lib.FUNCTIONS[name][1]) == n, name


def _c_struct_fields(text, name):
    m = re.search(r"typedef struct %s \{(.*?)\}\s*%s;" % (name, name), text, re.S)
    assert m, name
    fields = []
    for decl in m.group(1).split(";"):
        decl = decl.strip()
        if not decl:
            continue
        decl = re.sub(r"\[[^\]]*\]", "", decl)
        parts = decl.split(",")
        first = parts[0].split()
        fields.append(first[-1].lstrip("*"))
        fields.extend(p.strip().lstrip("*") for p in parts[1:])
    return fields


def test_struct_layouts_match_header():
    text = _header_text()
    for name, cls in _lib.STRUCTS.items():
        ours = [f for f, _t in cls._fields_ if not f.startswith("_")]
        assert ours == _c_struct_fields(text, name), name


def test_status_codes_match_header():
    text = _header_text()
    codes = dict((n, int(v)) for n, v in re.findall(r"X\((TRS_\w+), (\d+),", text))
    for name, value in codes.items():
        assert getattr(_lib, name) == value
        if value:
            assert ts.ERRORS[value].status == value
            assert issubclass(ts.ERRORS[value], ts.TerrasceneError)
    assert len(set(ts.ERRORS.values())) == len(codes) - 1


# ---------------------------------------------------------------------------
# errors, contexts, loading
# ---------------------------------------------------------------------------
def test_version_and_errstr():
    assert ts.version() == "0.1.0"
    assert ts.errstr(0) == "success"
    assert ts.errstr(7) == "cancelled"
    assert ts.errstr(999) == "unknown status"


def test_misuse_becomes_exception_with_core_message():
    with pytest.raises(ts.MisuseError) as ei:
        ts.set_threads(-3)
    assert ei.value.status == 1
    assert "trs_ctx_set_threads" in str(ei.value) and "-3" in str(ei.value)
    assert isinstance(ei.value, ValueError)
    ts.set_threads(0)
    with pytest.raises(ts.MisuseError, match="1 MiB"):
        ts.set_mem_budget(1000)


def test_context_per_thread():
    here = _lib.context()
    assert _lib.context() is here
    seen = {}

    def work():
        seen["ctx"] = _lib.context()
        try:
            ts.set_threads(5000)
        except ts.MisuseError as exc:
            seen["msg"] = str(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen["ctx"] is not here
    assert "5000" in seen["msg"]
    # the other thread's failure did not touch this thread's message
    assert "5000" not in (_lib.lib().trs_ctx_errmsg(here.handle) or b"").decode()


def test_missing_symbol_raises_not_available():
    _lib.FUNCTIONS["trs_not_exported_anywhere"] = (ctypes.c_int, [])
    try:
        assert not _lib.has("trs_not_exported_anywhere")
        with pytest.raises(ts.NotAvailableError) as ei:
            _lib.lib().trs_not_exported_anywhere
        assert isinstance(ei.value, NotImplementedError)
        assert isinstance(ei.value, ts.TerrasceneError)
    finally:
        del _lib.FUNCTIONS["trs_not_exported_anywhere"]


def _probe(env, pkg_parent):
    code = ("import sys; sys.path.insert(0, %r); import terrascene; "
            "print(terrascene.library_path())" % pkg_parent)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_library_search_order(tmp_path):
    lib_real = os.path.realpath(_lib.lib().path)
    pkg = os.path.join(ROOT, "bindings", "python", "terrascene")
    # 1. next to the package wins over TERRASCENE_LIBRARY
    shutil.copytree(pkg, str(tmp_path / "a" / "terrascene"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(lib_real, str(tmp_path / "a" / "terrascene" / "libterrascene.so.0"))
    env = dict(os.environ, TERRASCENE_LIBRARY=lib_real)
    assert _probe(env, str(tmp_path / "a")) == str(tmp_path / "a" / "terrascene" /
                                                     "libterrascene.so.0")
    # 2. TERRASCENE_LIBRARY when nothing is next to the package
    shutil.copytree(pkg, str(tmp_path / "b" / "terrascene"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    other = str(tmp_path / "copy.so")
    shutil.copy(lib_real, other)
    env = dict(os.environ, TERRASCENE_LIBRARY=other)
    assert _probe(env, str(tmp_path / "b")) == other
    # 3. a clear error when nothing is found
    env = {k: v for k, v in os.environ.items() if k not in ("TERRASCENE_LIBRARY",
                                                            "LD_LIBRARY_PATH")}
    code = ("import sys; sys.path.insert(0, %r); import terrascene\n"
            "try:\n terrascene.version()\nexcept terrascene.LibraryNotFoundError as e:\n"
            " print('NOTFOUND', e)" % str(tmp_path / "b"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60)
    if os.path.exists("/usr/local/lib/libterrascene.so.0") or os.path.exists(
            "/usr/lib/libterrascene.so.0"):
        pytest.skip("an installed libterrascene.so.0 exists on this machine")
    assert "NOTFOUND" in out.stdout and "TERRASCENE_LIBRARY" in out.stdout, out.stderr


def test_import_is_lazy_about_the_library(tmp_path):
    pkg = os.path.join(ROOT, "bindings", "python", "terrascene")
    shutil.copytree(pkg, str(tmp_path / "terrascene"), ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "TERRASCENE_LIBRARY"}
    code = "import sys; sys.path.insert(0, %r); import terrascene; print('OK')" % str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.stdout.strip() == "OK", out.stderr


def test_option_structs_defaults():
    if not _lib.has("trs_render_opts_init"):
        pytest.skip("core does not export trs_render_opts_init yet")
    o = ts.RenderOptions(width=320, height=200, method="projection", filter="box")
    assert (o.width, o.height, o.method, o.filter) == (320, 200, 1, 0)
    d = ts.RenderOptions()
    assert (d.width, d.height, d.spp, d.sun_azimuth, d.sun_altitude) == (1280, 800, 4, 315, 45)
    assert d.exaggeration == 1.0 and d.preview == 0
    with pytest.raises(ValueError):
        ts.RenderOptions(method="sideways")
    with pytest.raises(TypeError):
        ts.RenderOptions(colour=3)


@needs("trs_camera_init")
def test_camera_struct():
    c = ts.Camera(pos=(1, 2, 3), look=(4, 5, 6))
    assert tuple(c.up) == (0.0, 0.0, 1.0) and c.vfov == 45.0
    assert tuple(c.pos) == (1.0, 2.0, 3.0)


# ---------------------------------------------------------------------------
# scene input, selection
# ---------------------------------------------------------------------------
def test_scene_info_and_fids(scene):
    info = scene.info()
    assert info.parcels == 6 and info.parts == 6 and info.textures == 4
    assert info.vegetation_fields == 4
    assert info.points == len(elevation_points())
    assert info.crs == "EPSG:32638"
    ext = info.extent
    pts = elevation_points()
    assert ext[0] == pytest.approx(min(pts[:, 0].min(), E0), abs=1e-6)
    assert ext[3] == pytest.approx(max(pts[:, 1].max(), N0 + 2 * CELL), abs=1e-6)
    assert [scene.parcel_fid(i) for i in range(6)] == FIDS


def test_selection_matches_independent_rule(scene, textures):
    scene.select_textures()
    want = expected_vegetation(AREAS, VEG, TEX_ORDER)
    sel = scene.selection()
    assert [r["fid"] for r in sel] == FIDS
    assert [r["vegetation"] for r in sel] == want
    for r in sel:
        row = TEX_ORDER.index(r["vegetation"])
        assert r["texture_row"] == row
        assert r["texture"] == textures[2][row]
        assert r["texture_id"] == textures[0][row]
    assert scene.texture_row(2) == (3, "corn", textures[2][2])


def test_select_unused_type_option(textures):
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb()[:4], FIDS[:4], VEG[:3], AREAS[:4, :3], crs="EPSG:32638")
        s.set_textures([1, 2, 3, 9], ["barley", "wheat", "corn", "bare"],
                       textures[2][:3] + [textures[2][3]])
        s.select_textures(unused_type="bare")
        assert s.parcel_texture(3) == (3, "bare")


def test_missing_texture_and_unreadable_image_are_listed(tmp_path):
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb(), FIDS, VEG, AREAS, crs="EPSG:32638")
        bad = str(tmp_path / "nothere.png")
        good = write_png(str(tmp_path / "g.png"), 4, 4, (1, 2, 3))
        s.set_textures([1, 2], ["corn", "wheat"], [good, bad])
        with pytest.raises(ts.TerrasceneError) as ei:
            s.select_textures()
        msg = str(ei.value)
        assert "barley" in msg and "unused" in msg
        assert isinstance(ei.value, (ts.InputError, ts.FileError))


def test_bad_input_names_the_fid():
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    with ts.Scene() as s:
        with pytest.raises(ts.InputError, match="12"):
            s.add_parcels(parcels_wkb()[:3], [11, 12, 12], VEG, AREAS[:3], crs="EPSG:32638")
    with ts.Scene() as s:
        a = AREAS[:2].copy()
        a[1, 2] = -5
        with pytest.raises(ts.InputError, match="11"):
            s.add_parcels(parcels_wkb()[:2], [10, 11], VEG, a, crs="EPSG:32638")
    with ts.Scene() as s:
        with pytest.raises(ts.TerrasceneError):
            s.add_parcels([b"\x01\x03\x00"], [1], VEG, AREAS[:1], crs="EPSG:32638")
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb()[:1], [1], VEG, AREAS[:1], crs="EPSG:32638")
        pts = elevation_points()[:10].copy()
        pts[7, 2] = np.nan
        with pytest.raises(ts.InputError, match="7"):
            s.add_points(pts, crs="EPSG:32638")


def test_shape_errors_are_raised_in_python():
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    with ts.Scene() as s:
        with pytest.raises(ValueError, match="areas"):
            s.add_parcels(parcels_wkb()[:2], [1, 2], VEG, AREAS[:3], crs="EPSG:32638")
        with pytest.raises(ValueError, match="fid"):
            s.add_parcels(parcels_wkb()[:2], [1, 2, 3], VEG, AREAS[:2], crs="EPSG:32638")
        with pytest.raises(ValueError, match="xyz"):
            s.add_points(np.zeros((4, 2)))


def test_strided_arrays_pass_without_copy(textures):
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    pts4 = np.zeros((len(elevation_points()), 4))
    pts4[:, :3] = elevation_points()
    pts4[:, 3] = 1e300            # must be skipped by the stride
    wide = np.full((6, 7), -1.0)
    wide[:, :4] = AREAS          # areas with a padded row
    view = wide[:, :4]
    assert not view.flags.c_contiguous
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb(), FIDS, VEG, view, crs="EPSG:32638")
        s.add_points(pts4[:, :3], crs="EPSG:32638")
        s.set_textures(*textures)
        info = s.info()
        assert info.points == len(pts4)
        assert info.extent[2] < 1e7   # the 4th column was not read as x/y/z
        s.select_textures()
        assert [r["vegetation"] for r in s.selection()] == expected_vegetation(
            AREAS, VEG, TEX_ORDER)


def test_multipolygon_and_hole_parts():
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    mp = multipolygon_wkb([[square(E0, N0, 50)], [square(E0 + 100, N0, 50)]])
    holed = polygon_wkb([square(E0 + 200, N0, 90), square(E0 + 230, N0 + 30, 20)[::-1]])
    with ts.Scene() as s:
        s.add_parcels([mp, holed], [1, 2], ["corn"], [[1.0], [2.0]], crs="EPSG:32638")
        assert s.info().parts == 3


def test_scene_close_and_with():
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    s = ts.Scene()
    with s:
        assert not s.closed
    assert s.closed
    s.close()     # idempotent
    with pytest.raises(ts.MisuseError, match="closed"):
        s.info()


def test_allocation_failure_becomes_nomem():
    if not _lib.has("trs_scene_create"):
        pytest.skip("core does not export trs_scene_create yet")
    _lib.context()   # the context itself must not be the failing allocation
    ts.debug_fail_alloc_after(0)
    try:
        with pytest.raises(ts.NoMemoryError):
            ts.Scene(working_crs="EPSG:32638")
    finally:
        ts.debug_fail_alloc_after(-1)
    ts.Scene().close()


# ---------------------------------------------------------------------------
# free functions
# ---------------------------------------------------------------------------
def _grid_mesh(n=21, size=10.0, z=lambda x, y: 0.0 * x):
    xs = np.linspace(0, size, n)
    gx, gy = np.meshgrid(xs, xs)
    xyz = np.column_stack([gx.ravel(), gy.ravel(), z(gx, gy).ravel()])
    tris = []
    for r in range(n - 1):
        for c in range(n - 1):
            a = r * n + c
            tris += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return xyz, np.array(tris, np.int32)


@needs("trs_geodesic")
def test_geodesic_on_a_plane_is_euclidean():
    xyz, tris = _grid_mesh()
    src = [0, 220]
    d = ts.geodesic(xyz, tris, src)
    assert d.shape == (2, len(xyz))
    for k, s in enumerate(src):
        exact = np.linalg.norm(xyz - xyz[s], axis=1)
        assert d[k, s] == 0.0
        assert np.max(np.abs(d[k] - exact)) < 0.05 * 10.0


@needs("trs_snr_rms")
def test_snr_rms_against_numpy():
    rng = np.random.default_rng(3)
    ref = rng.normal(size=500)
    test = ref + rng.normal(scale=0.1, size=500)
    mask = (rng.random(500) > 0.3).astype(np.uint8)
    want = math.sqrt(np.sum(ref[mask == 1] ** 2) / np.sum((ref - test)[mask == 1] ** 2))
    assert ts.snr_rms(ref, test, mask) == pytest.approx(want, rel=1e-12)
    assert ts.snr_rms(ref, ref) == math.inf


@needs("trs_mesh_flatten", "trs_mesh_distortion", "trs_flatten_opts_init")
def test_mesh_flatten_of_a_plane_is_isometric():
    xyz, tris = _grid_mesh(n=9, size=8.0)
    uv = ts.mesh_flatten(xyz, tris, scale="metric", metres_per_repeat=1.0)
    assert uv.shape == (len(xyz), 2)
    d = ts.mesh_distortion(xyz, tris, uv)
    assert d.l2_stretch == pytest.approx(1.0, abs=0.02)
    assert d.flipped == 0


# ---------------------------------------------------------------------------
# TIN, flattening, rendering
# ---------------------------------------------------------------------------
RENDER = ("trs_scene_build_tin", "trs_scene_flatten", "trs_scene_render", "trs_camera_ortho",
          "trs_render_opts_init", "trs_camera_init", "trs_camera_default")


@pytest.fixture
def built(scene):
    for n in RENDER + ("trs_scene_get_tin",):
        if not _lib.has(n):
            pytest.skip("core does not export %s yet" % n)
    scene.select_textures()
    stages = []
    scene.build_tin(progress=lambda f, s: stages.append((f, s)))
    scene.flatten(method="flatten")
    scene.flatten(method="projection")
    return scene


def test_tin_view_arrays(built):
    tin = built.tin()
    assert tin.xyz.shape == (tin.vertices, 3) and tin.tris.shape == (tin.triangles, 3)
    assert not tin.xyz.flags.writeable
    assert tin.parcel_tri_start[0] == 0 and len(tin.parcel_tri_start) == 7
    for i, fid in enumerate(FIDS):
        a, b = tin.parcel_tri_start[i], tin.parcel_tri_start[i + 1]
        assert b > a
        assert np.all(tin.tri_fid[a:b] == fid) and np.all(tin.tri_parcel[a:b] == i)
    # triangle area of parcel 0 sums to its planimetric area (100 m x 100 m)
    a, b = tin.parcel_tri_start[0], tin.parcel_tri_start[1]
    p = tin.xyz[tin.tris[a:b]]
    area = 0.5 * np.abs(np.cross(p[:, 1, :2] - p[:, 0, :2], p[:, 2, :2] - p[:, 0, :2]))
    assert area.sum() == pytest.approx(CELL * CELL, rel=1e-6)
    copy = built.tin(copy=True)
    assert copy.xyz.flags.writeable and np.array_equal(copy.xyz, tin.xyz)


def test_flatten_parts_report_convergence(built):
    """Per-surface records: each parcel's surfaces sum to its triangles, the
    energy fell from the start, the refinement converged below the cap."""
    tin = built.tin()
    for i in range(len(FIDS)):
        parts = built.flatten_parts(i)
        comp = built.uv().tri_component[tin.parcel_tri_start[i]:tin.parcel_tri_start[i + 1]]
        assert len(parts) == int(comp.max()) + 1
        assert sum(p["triangles"] for p in parts) == len(comp)
        for p in parts:
            assert p["converged"] == 1 and 0 <= p["iterations"] < 100
            assert 0 <= p["energy"] <= p["energy_start"]
            assert p["start"] in (0, 1) and p["guard"] in (0, 1, 2)
    with pytest.raises(ts.TerrasceneError):
        built.flatten_parts(len(FIDS))


def _ortho(built, w):
    cam = built.camera_ortho()
    ext = tuple(cam.ortho_extent)
    h = int(round((ext[3] - ext[1]) / ((ext[2] - ext[0]) / w)))
    return cam, ext, h


def test_render_buffers_are_the_callers_arrays(built):
    cam, ext, h = _ortho(built, 150)
    w = 150
    big = np.zeros((h, w + 10, 4), np.uint8)       # padded rows: a strided view
    rgba = big[:, :w]
    depth = np.zeros((h, w), np.float32)
    fid = np.zeros((h, w), np.int64)
    tri = np.zeros((h, w), np.int32)
    r = built.render(cam, ts.RenderOptions(width=w, height=h, spp=1, shade="unlit"),
                     rgba=rgba, depth=depth, fid=fid, tri=tri)
    assert r.rgba is rgba and r.depth is depth and r.fid is fid and r.tri is tri
    assert np.all(big[:, w:] == 0)                  # the padding was not written
    # every pixel centre -> ground point (header convention) -> expected parcel
    for py in range(0, h, 7):
        for px in range(0, w, 7):
            gx = ext[0] + (px + 0.5) * (ext[2] - ext[0]) / w
            gy = ext[3] - (py + 0.5) * (ext[3] - ext[1]) / h
            cx, cy = (gx - E0) / CELL, (gy - N0) / CELL
            if min(abs(cx - round(cx)), abs(cy - round(cy))) * CELL < 2.0:
                continue                            # too close to a parcel edge
            if 0 < cx < 3 and 0 < cy < 2:
                want = FIDS[int(cy) * 3 + int(cx)]
            else:
                want = ts.TRS_FID_OUTSIDE
            got = fid[py, px]
            assert got == want or (got == ts.TRS_FID_MISS and want == ts.TRS_FID_OUTSIDE), \
                (px, py, got, want)
    # unlit texture colour of each parcel's centre = its texture's colour
    sel = {s["fid"]: s["vegetation"] for s in built.selection()}
    for k, f in enumerate(FIDS):
        rr, cc = divmod(k, 3)
        gx, gy = E0 + (cc + 0.5) * CELL, N0 + (rr + 0.5) * CELL
        px = int((gx - ext[0]) / (ext[2] - ext[0]) * w)
        py = int((ext[3] - gy) / (ext[3] - ext[1]) * h)
        assert fid[py, px] == f
        assert np.abs(rgba[py, px, :3].astype(int) - TEX_RGB[sel[f]]).max() <= 3
        assert rgba[py, px, 3] == 255
        assert tri[py, px] >= 0 and math.isfinite(depth[py, px])


def test_render_allocates_when_not_given(built):
    r = built.render(width=64, height=40, spp=1)
    assert r.rgba.shape == (40, 64, 4) and r.fid.shape == (40, 64)
    assert r.stats.rays == 64 * 40
    assert r.camera is not None


def test_render_rejects_wrong_buffers(built):
    with pytest.raises(TypeError, match="depth"):
        built.render(width=8, height=8, depth=np.zeros((8, 8), np.float64))
    with pytest.raises(ValueError, match="fid"):
        built.render(width=8, height=8, fid=np.zeros((8, 9), np.int64))
    with pytest.raises(ValueError, match="rgba"):
        built.render(width=8, height=8, rgba=np.zeros((8, 8, 3), np.uint8))


def test_cancel_from_callback_stops_render(built):
    calls = []

    def cb(f, stage):
        calls.append(f)
        return False

    buf = np.zeros((200, 320, 4), np.uint8)
    t0 = time.perf_counter()
    with pytest.raises(ts.CancelledError):
        built.render(width=320, height=200, spp=16, rgba=buf, progress=cb)
    assert calls and len(calls) <= 3
    # after a cancel the scene is still valid
    r = built.render(width=32, height=20, spp=1)
    assert r.rgba.shape == (20, 32, 4)
    assert time.perf_counter() - t0 < 60


def test_exception_in_callback_cancels_and_is_chained(built):
    def cb(f, stage):
        raise KeyError("boom")

    with pytest.raises(ts.CancelledError) as ei:
        built.render(width=64, height=40, spp=1, progress=cb)
    assert isinstance(ei.value.__cause__, KeyError)


def test_render_from_worker_thread_with_progress(built):
    built.prepare_render("flatten")
    out = {}

    def work():
        try:
            fr = []
            r = built.render(width=96, height=60, spp=1,
                             progress=lambda f, s: fr.append(
                                 threading.current_thread().name) or True)
            out["ok"] = r.rgba.shape
            out["threads"] = set(fr)
        except Exception as exc:   # reported below
            out["err"] = exc

    t = threading.Thread(target=work, name="render-worker")
    t.start()
    t.join(120)
    assert "err" not in out, out.get("err")
    assert out["ok"] == (60, 96, 4)
    assert out["threads"] <= {"render-worker"}


@needs("trs_scene_render_prepared")
def test_prepared_render_from_threads_equals_render(built):
    """The const render of a prepared scene (textured parcels) from three
    threads at once: each image is the plain render's; before preparing
    for the options (here: other exaggeration) it is refused by name."""
    built.prepare_render("flatten")
    ref = built.render(width=96, height=60, spp=4)
    with pytest.raises(ts.MisuseError, match="exaggeration"):
        built.render(width=96, height=60, spp=4, exaggeration=2.0, prepared=True)
    out = [None] * 3

    def work(i):
        out[i] = built.render(width=96, height=60, spp=4, prepared=True)

    ths = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in ths:
        t.start()
    for t in ths:
        t.join(120)
    for r in out:
        assert r is not None
        assert np.array_equal(r.rgba, ref.rgba)
        assert np.array_equal(r.tri, ref.tri)
        assert np.array_equal(r.fid, ref.fid)


def _lazy_render(scene, monkeypatch, *args, **kw):
    """Scene.render through the library's lazy, non-const trs_scene_render
    (the bindings' path for a library without trs_scene_prepare_render_opts):
    the reference the explicit prepare + const render must equal."""
    real_has = _lib.has
    with monkeypatch.context() as m:
        m.setattr(_lib, "has", lambda n: n != "trs_scene_prepare_render_opts" and real_has(n))
        return scene.render(*args, **kw)


def _timing_free(stats):
    return {k: v for k, v in stats.__dict__.items() if not k.endswith("_ms") and not k.endswith("_s")}


@needs("trs_scene_render_prepared", "trs_scene_prepare_render_opts")
def test_scene_render_is_an_explicit_prepare_then_the_const_render(built, monkeypatch):
    """Scene.render prepares explicitly (trs_scene_prepare_render_opts) only
    when the scene is not prepared for the options, then renders through the
    const trs_scene_render_prepared: its buffers and statistics are those of
    the lazy trs_scene_render; after the prepare, renders from four threads
    at once call no function that writes the scene (no trs_scene_render, no
    prepare) and are bit-identical to a one-thread render."""
    opts = dict(width=96, height=60, spp=4, exaggeration=1.7, outlines=1)
    cam = built.camera_default(96 / 60)
    # not prepared for exaggeration 1.7: the explicit prepare builds it
    first = built.render(cam, **opts)
    assert first.stats.build_ms > 0
    lazy = _lazy_render(built, monkeypatch, cam, **opts)
    assert lazy.stats.build_ms == 0   # nothing left for trs_scene_render to build
    for name in ("rgba", "depth", "fid", "tri"):
        assert np.array_equal(getattr(first, name), getattr(lazy, name)), name
    assert _timing_free(first.stats) == _timing_free(lazy.stats)
    assert built.prepare_render_for(**opts) == 0.0   # nothing to build any more

    # which library functions each thread calls, by name (the real calls run)
    L = _lib.lib()
    real_get = L._get
    seen = []

    def spy(name):
        f = real_get(name)

        def called(*args):
            seen.append((threading.current_thread().name, name))
            return f(*args)
        return called

    monkeypatch.setattr(L, "_get", spy)
    out = [None] * 4

    def work(i):
        out[i] = built.render(cam, **opts)

    ths = [threading.Thread(target=work, args=(i,), name="render-%d" % i) for i in range(4)]
    for t in ths:
        t.start()
    for t in ths:
        t.join(120)
    names = {n for th, n in seen if th.startswith("render-")}
    assert "trs_scene_render_prepared" in names
    assert not names & {"trs_scene_render", "trs_scene_prepare_render_opts",
                        "trs_scene_prepare_render"}, names
    for r in out:
        assert r is not None
        for name in ("rgba", "depth", "fid", "tri"):
            assert np.array_equal(getattr(r, name), getattr(first, name)), name
        assert r.stats.build_ms == 0


@needs("trs_scene_prepare_render_opts")
def test_prepare_render_for_refuses_bad_options_and_a_scene_without_tin(scene):
    with pytest.raises(ts.MisuseError, match="build the TIN first"):
        scene.prepare_render_for(width=32, height=20)
    with pytest.raises(ts.MisuseError, match="build the TIN first"):
        scene.render(width=32, height=20)


def test_uv_and_distortion_views(built):
    tin = built.tin()
    for m in ("flatten", "projection"):
        uv = built.uv(m)
        assert uv.uv.shape == (tin.triangles, 3, 2)
        assert np.all(np.isfinite(uv.uv[:tin.parcel_tri_start[6]]))
        d = built.distortion(m)
        assert d.triangles > 0 and d.l2_stretch >= 1.0 - 1e-9
        assert built.distortion(m, parcel=0).triangles == \
            tin.parcel_tri_start[1] - tin.parcel_tri_start[0]


def test_camera_orbit_convention(built):
    target = (E0 + 150, N0 + 100, 40.0)
    cam = built.camera_orbit(90.0, 60.0, 500.0, target=target)
    d = np.array(cam.pos) - np.array(target)
    assert np.linalg.norm(d) == pytest.approx(500.0, rel=1e-9)
    # azimuth 90: the camera is east of the target; tilt 60 from straight down
    assert d[0] == pytest.approx(500 * math.sin(math.radians(60)), rel=1e-6)
    assert d[1] == pytest.approx(0.0, abs=1e-6)
    assert d[2] == pytest.approx(500 * math.cos(math.radians(60)), rel=1e-6)


def test_camera_frame_bearing_and_default(built):
    # the default camera is the framed view from bearing 200, tilt 55
    a, b = built.camera_frame(200.0, 55.0, aspect=1.6), built.camera_default(1.6)
    assert np.allclose(a.pos, b.pos) and np.allclose(a.look, b.look)
    cam = built.camera_frame(90.0, 60.0, aspect=1.6)
    d = np.array(cam.pos) - np.array(cam.look)
    d /= np.linalg.norm(d)
    # bearing 90 = the camera is due east of its look point; tilt 60 from straight down
    assert math.degrees(math.atan2(d[0], d[1])) == pytest.approx(90.0, abs=1e-6)
    assert math.degrees(math.acos(d[2])) == pytest.approx(60.0, abs=1e-6)


def test_mesh_scene_renders(tmp_path):
    for n in ("trs_scene_create_from_mesh", "trs_scene_render", "trs_camera_init"):
        if not _lib.has(n):
            pytest.skip("core does not export %s yet" % n)
    xyz = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float)
    with ts.Scene.from_mesh(xyz, [[0, 1, 2]]) as s:
        cam = ts.Camera(pos=(2, 2, 20), look=(2, 2, 0), up=(0, 1, 0), vfov=30)
        r = s.render(cam, width=32, height=32, spp=1)
        assert r.tri[16, 16] == 0 and r.fid[16, 16] == 0
        assert r.rgba[16, 16, 3] == 255
        assert r.depth[16, 16] == pytest.approx(20.0, rel=1e-3)


# ---------------------------------------------------------------------------
# other elevation sources, in-memory textures, warnings
# ---------------------------------------------------------------------------
def _plane(x, y):
    return 12.0 + 0.02 * (x - E0) - 0.01 * (y - N0)


@needs("trs_scene_add_dem", "trs_scene_build_tin", "trs_scene_get_tin")
def test_dem_elevation_gives_the_plane():
    w, h, px = 60, 40, 10.0
    x0, y1 = E0 - 100, N0 + 2 * CELL + 100
    cols = x0 + (np.arange(w) + 0.5) * px
    rows = y1 - (np.arange(h) + 0.5) * px
    z = _plane(cols[None, :], rows[:, None]).astype(np.float32)
    gt = (x0, px, 0.0, y1, 0.0, -px)
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb(), FIDS, VEG, AREAS, crs="EPSG:32638")
        s.add_dem(z, gt, nodata=-9999, crs="EPSG:32638")
        s.build_tin()
        tin = s.tin()
        xyz = tin.xyz + np.array(tin.origin)
        inside = tin.tris[:tin.parcel_tri_start[6]].ravel()
        p = xyz[np.unique(inside)]
        # DEM samples sit at pixel centres; Z is bilinear: exact on a plane
        assert np.max(np.abs(p[:, 2] - _plane(p[:, 0], p[:, 1]))) < 1e-3


@needs("trs_scene_add_tin_triangles", "trs_scene_build_tin", "trs_scene_get_tin")
def test_tin_triangles_elevation_gives_the_plane():
    corners = [(E0 - 80, N0 - 80), (E0 + 380, N0 - 80), (E0 + 380, N0 + 280),
               (E0 - 80, N0 + 280), (E0 + 150, N0 + 100)]
    c = [(x, y, _plane(x, y)) for x, y in corners]
    tri = np.array([c[0] + c[1] + c[4], c[1] + c[2] + c[4], c[2] + c[3] + c[4],
                    c[3] + c[0] + c[4]], dtype=np.float64)
    with ts.Scene() as s:
        s.add_parcels(parcels_wkb(), FIDS, VEG, AREAS, crs="EPSG:32638")
        s.add_tin_triangles(tri.reshape(4, 3, 3), crs="EPSG:32638")
        s.build_tin()
        tin = s.tin()
        xyz = tin.xyz + np.array(tin.origin)
        assert np.max(np.abs(xyz[:, 2] - _plane(xyz[:, 0], xyz[:, 1]))) < 1e-3


@needs(*RENDER)
def test_in_memory_texture_is_used(scene):
    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[...] = (10, 20, 250, 255)
    scene.set_texture_rgba(TEX_ORDER.index("wheat"), rgba)
    scene.select_textures()
    scene.build_tin()
    scene.flatten(method="projection")
    cam, ext, h = _ortho(scene, 90)
    r = scene.render(cam, ts.RenderOptions(width=90, height=h, spp=1, shade="unlit",
                                           method="projection"))
    gx, gy = E0 + 1.5 * CELL, N0 + 0.5 * CELL        # parcel 11 (wheat)
    px = int((gx - ext[0]) / (ext[2] - ext[0]) * 90)
    py = int((ext[3] - gy) / (ext[3] - ext[1]) * h)
    assert r.fid[py, px] == 11
    assert np.abs(r.rgba[py, px, :3].astype(int) - (10, 20, 250)).max() <= 3


@needs("trs_scene_build_tin")
def test_core_warnings_reach_python(textures):
    a = polygon_wkb([square(E0, N0, 100)])
    b = polygon_wkb([square(E0 + 50, N0 + 50, 100)])   # overlaps a
    ts.take_warnings()
    with ts.Scene() as s:
        s.add_parcels([a, b], [1, 2], VEG, AREAS[:2], crs="EPSG:32638")
        s.add_points(elevation_points(), crs="EPSG:32638")
        s.build_tin()
    w = ts.take_warnings()
    assert any("overlap" in m for m in w), w
    assert ts.take_warnings() == []


@needs(*RENDER)
def test_render_releases_the_gil(built):
    built.prepare_render("flatten")
    done = threading.Event()
    res = {}

    def work():
        try:
            res["r"] = built.render(width=480, height=300, spp=4)
        finally:
            done.set()

    t = threading.Thread(target=work)
    count = 0
    t.start()
    while not done.is_set():      # pure Python: runs only if the call let go of the GIL
        count += 1
    t.join()
    assert res["r"].stats.render_ms > 0
    # some tens of ms of rendering; even a loaded core does > 1e4 iterations in that
    assert count > 10000, count


def test_docstring_examples_run():
    import doctest
    import terrascene._scene as sc
    for mod in (ts, sc):
        res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        assert res.failed == 0, mod.__name__


def test_file_edge_readers_and_writers(tmp_path):
    """Scene.read_* go through the library's readers (the CLI's rules) and
    write_field / write_image / write_geotiff through its writers; values
    are read back with GDAL/OGR."""
    from osgeo import gdal, ogr, osr
    gp = str(tmp_path / "p.gpkg")
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(gp)
    lyr = ds.CreateLayer("parcels", srs, ogr.wkbPolygon)
    for v in VEG:
        lyr.CreateField(ogr.FieldDefn(v, ogr.OFTReal))
    for k, w in enumerate(parcels_wkb()):
        f = ogr.Feature(lyr.GetLayerDefn())
        f.SetGeometry(ogr.CreateGeometryFromWkb(w))
        for j, v in enumerate(VEG):
            f[v] = float(AREAS[k][j]) if not np.isnan(AREAS[k][j]) else None
        lyr.CreateFeature(f)
    ds = None
    csvp = tmp_path / "t.csv"
    csvp.write_text("id,vegetation,path\n" + "".join(
        "%d,%s,%s.png\n" % (i + 1, v, v) for i, v in enumerate(TEX_ORDER)))
    with ts.Scene() as s:
        info = s.read_parcels(gp, VEG)
        assert info["kind"] == "parcels" and info["items"] == 6 and info["crs"] == "EPSG:32638"
        t = s.read_textures(str(csvp))
        assert t["items"] == len(TEX_ORDER)
        assert s.info().parcels == 6
    rows = ts.read_texture_table(str(csvp))
    assert [r[1] for r in rows] == list(TEX_ORDER)
    assert rows[0][2] == str(tmp_path / (TEX_ORDER[0] + ".png"))
    with pytest.raises(ts.InputError, match="row 1"):
        ts.texture_table_from_rows(["id", "vegetation", "path"], [["x", "corn", "a.png"]])
    name, method = ts.write_field(gp, "Texture_image", [1, 2], ["a.png", "b.png"])
    assert (name, method) == ("Texture_image", "transaction")
    ds = ogr.Open(gp)
    got = {f.GetFID(): f["Texture_image"] for f in ds.GetLayer(0)}
    assert got[1] == "a.png" and got[2] == "b.png" and got[3] is None
    ds = None
    img = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    ts.write_image(str(tmp_path / "a.png"), img)
    ts.write_geotiff(str(tmp_path / "a.tif"), img, (E0, 1, 0, N0, 0, -1), "EPSG:32638")
    for name in ("a.png", "a.tif"):
        r = gdal.Open(str(tmp_path / name))
        assert np.array_equal(np.dstack([r.GetRasterBand(b + 1).ReadAsArray() for b in range(4)]),
                              img)
    assert gdal.Open(str(tmp_path / "a.tif")).GetGeoTransform() == (E0, 1, 0, N0, 0, -1)


def test_geotiff_failure_names_the_file_asked_for_and_keeps_the_old_one(tmp_path):
    """A GeoTIFF that cannot be written (a CRS nobody knows) fails naming the
    file the user asked for (not the temporary file beside it it was being
    written to), the CRS and a cause; the old file is byte-identical and no
    temporary file is left beside it."""
    target = tmp_path / "ortho.tif"
    target.write_bytes(b"the old ortho")
    img = np.zeros((2, 3, 4), np.uint8)
    with pytest.raises(ts.TerrasceneError) as ei:
        ts.write_geotiff(str(target), img, (E0, 1, 0, N0, 0, -1), "NOT_A_CRS")
    msg = str(ei.value)
    assert "'%s'" % target in msg, msg
    assert ".terrascene-tmp" not in msg, msg
    cause = msg.split("'NOT_A_CRS': ", 1)[1].split(";")[0]
    assert cause.strip(), msg
    assert target.read_bytes() == b"the old ortho"
    assert [p.name for p in tmp_path.iterdir()] == ["ortho.tif"]


def test_stage_runner_matches_the_stages_one_by_one(textures):
    """Scene.run (trs_scene_run) = select + TIN + each mapping + prepare, with
    one monotonic progress in [0, 1] ending at 1; cancelling stops it with the
    scene still usable; the cost model grows with the work asked."""
    def fresh():
        s = ts.Scene()
        s.add_parcels(parcels_wkb(), FIDS, VEG, AREAS, crs="EPSG:32638")
        s.add_points(elevation_points(), crs="EPSG:32638")
        s.set_textures(*textures)
        return s
    with fresh() as a, fresh() as b:
        seen = []
        a.run(("flatten", "projection"), progress=lambda f, st: seen.append(f) or True)
        assert seen[0] == 0.0 and seen[-1] == 1.0
        assert all(x <= y + 1e-12 for x, y in zip(seen, seen[1:]))
        b.select_textures()
        b.build_tin()
        b.flatten(method="flatten")
        b.flatten(method="projection")
        for m in ("flatten", "projection"):
            assert np.array_equal(a.uv(m).uv, b.uv(m).uv)
        assert a.selection() == b.selection()
        assert a.info().tin_triangles == b.info().tin_triangles
    with fresh() as c:
        e1 = c.estimate_seconds(("flatten",))
        e2 = c.estimate_seconds(("flatten", "projection"))
        r1 = c.estimate_seconds(render=ts.RenderOptions(spp=1), build=False)
        r4 = c.estimate_seconds(render=ts.RenderOptions(spp=4), build=False)
        assert 0 < e1 < e2 and 0 < r1 < r4 and r4 == pytest.approx(4 * r1)
        calls = []

        def stop(f, st):
            calls.append(st)
            return "tin" not in st    # cancel once the TIN stage reports
        with pytest.raises(ts.CancelledError):
            c.run(progress=stop)
        c.run()                       # and the scene is still usable
        assert c.uv("flatten").uv.shape[0] == c.info().tin_triangles


# ---- scene files (trs_scene_save / trs_scene_load) -----------------------------

SAMPLE = os.path.join(ROOT, "samples", "hilla")


@needs("trs_scene_save", "trs_scene_load")
def test_scene_save_load_renders_the_same_and_notices_a_changed_input(tmp_path):
    shutil.copy(os.path.join(SAMPLE, "parcels.gpkg"), tmp_path / "parcels.gpkg")
    with ts.Scene() as s:
        s.read_parcels(str(tmp_path / "parcels.gpkg"))
        s.read_elevation(os.path.join(SAMPLE, "elevation.gpkg"))
        s.read_textures(os.path.join(SAMPLE, "textures.csv"))
        s.run(methods=("flatten", "projection"))
        want = s.render(width=160, height=100)
        tin = s.tin(copy=True)
        s.save(str(tmp_path / "scene.gpkg"), inputs=[("parcels", str(tmp_path / "parcels.gpkg"))],
               settings={"note": "bindings test"})
    with ts.Scene.load(str(tmp_path / "scene.gpkg")) as s2:
        got = s2.render(width=160, height=100)
        assert np.array_equal(got.rgba, want.rgba)
        t2 = s2.tin(copy=True)
        assert np.array_equal(t2.xyz, tin.xyz) and np.array_equal(t2.tris, tin.tris)
        assert s2.info().tin_triangles == tin.tris.shape[0]
    with open(tmp_path / "parcels.gpkg", "ab") as f:  # the recorded input grows
        f.write(b"\0" * 4096)
    with pytest.raises(ts.InputError) as ei:
        ts.Scene.load(str(tmp_path / "scene.gpkg"))
    assert "parcels.gpkg" in str(ei.value) and "out of date" in str(ei.value)
    ts.Scene.load(str(tmp_path / "scene.gpkg"), check=ts.Scene.CHECK_NONE).close()


def test_render_window_is_the_frames_sub_rectangle(tmp_path):
    with ts.Scene() as s:
        s.read_parcels(os.path.join(SAMPLE, "parcels.gpkg"))
        s.read_elevation(os.path.join(SAMPLE, "elevation.gpkg"))
        s.read_textures(os.path.join(SAMPLE, "textures.csv"))
        s.run(methods=("flatten",))
        full = s.render(width=120, height=80, spp=1)
        part = s.render(width=120, height=80, spp=1, window=(32, 16, 50, 40))
        assert part.rgba.shape == (40, 50, 4)
        assert np.array_equal(part.rgba, full.rgba[16:56, 32:82])
        with pytest.raises(ts.MisuseError):
            s.render(width=120, height=80, spp=1, window=(8, 0, 10, 10))


def test_animation_writes_frames_gdal_counts(tmp_path):
    frames = [np.full((24, 32, 3), v, np.uint8) for v in (0, 120, 250)]
    frames[1][:, :16] = (200, 30, 30)
    with ts.Animation(str(tmp_path / "a.gif"), 32, 24, fps=5) as a:
        for f in frames:
            a.add(f)
    ds = gdal_open(tmp_path / "a.gif")
    assert ds.RasterCount == 3 and (ds.RasterXSize, ds.RasterYSize) == (32, 24)
    ct = ds.GetRasterBand(2).GetColorTable() or ds.GetRasterBand(1).GetColorTable()
    lut = np.array([ct.GetColorEntry(i)[:3] for i in range(ct.GetCount())])
    got = lut[ds.GetRasterBand(2).ReadAsArray()]
    assert np.abs(got.astype(int) - frames[1]).max() <= 8
    with pytest.raises(ValueError):
        with ts.Animation(str(tmp_path / "b.gif"), 32, 24) as b:
            b.add(np.zeros((10, 10, 3), np.uint8))
    assert not (tmp_path / "b.gif").exists()
    with pytest.raises(ts.FileError):
        ts.Animation(str(tmp_path / "c.png"), 32, 24)


def gdal_open(path):
    from osgeo import gdal
    gdal.UseExceptions()
    return gdal.Open(str(path))
