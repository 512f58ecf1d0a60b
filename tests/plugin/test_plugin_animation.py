"""Orbit animation (issue 16 feature 5): Processing terrascene:animation and
the dock's "Animate orbit"; frames checked against direct renders of the
orbit's cameras, the GIF decoded with Pillow."""
import os
import time

import numpy as np
import pytest

from conftest import needs_render

from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingException,  # noqa
                       QgsProject)
from qgis.PyQt.QtCore import QCoreApplication  # noqa: E402

PIL = pytest.importorskip("PIL.Image")


def _read_rgb(path):
    return np.asarray(PIL.open(path).convert("RGB"))


@needs_render()
def test_processing_animation_frames_and_gif(provider, sample, tmp_path):
    import processing
    from terrascene_qgis.core import adapters, pipeline
    frames = tmp_path / "frames"
    gif = str(tmp_path / "orbit.gif")
    base = {"PARCELS": str(sample / "parcels.gpkg"), "ELEVATION": str(sample / "elevation.gpkg"),
            "TEXTURES": str(sample / "textures.csv"), "WIDTH": 120, "HEIGHT": 80, "SPP": 1,
            "CAMERA_AZIMUTH": 30, "CAMERA_TILT": 50}
    # only .gif: checked with the parameters, before any work
    alg = QgsApplication.processingRegistry().createAlgorithmById("terrascene:animation")
    ok, msg = alg.checkParameterValues(dict(base, FRAMES=4, OUTPUT=str(tmp_path / "a.mp4")),
                                       QgsProcessingContext())
    assert not ok and "gif" in msg
    res = processing.run("terrascene:animation", dict(base, FRAMES=6, DEGREES=90, FPS=10,
                                                     FRAMES_FOLDER=str(frames), OUTPUT=gif))
    assert res["OUTPUT"] == gif
    paths = sorted(os.listdir(str(frames)))
    assert paths == ["frame_%04d.png" % k for k in range(6)]
    im = PIL.open(gif)
    assert im.n_frames == 6 and im.info.get("loop") == 0 and im.info["duration"] == 100
    # frame k is the view at azimuth 30 + 15 k: a direct render of that request
    from qgis.core import QgsVectorLayer
    pl = QgsVectorLayer(str(sample / "parcels.gpkg"), "p", "ogr")
    el = QgsVectorLayer(str(sample / "elevation.gpkg"), "e", "ogr")
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(pl, adapters.DEFAULT_VEG_FIELDS),
                                  [adapters.points_from_layer(el)],
                                  adapters.textures_from_file(str(sample / "textures.csv")))
    params = pipeline.RenderParams(width=120, height=80, spp=1,
                                   camera={"azimuth": 30.0, "tilt": 50.0})
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    try:
        v = scene.view_from_camera(pipeline.camera_for(scene, params))
        for k in (0, 3, 5):
            cam = scene.view_camera(pipeline.view_of(
                {"azimuth": 30.0 + 15.0 * k, "tilt": v.tilt, "distance": v.distance,
                 "target": tuple(v.target), "vfov": v.vfov}), 1.5)
            want = pipeline.render(scene, params, camera=cam).rgba[..., :3]
            got = _read_rgb(str(frames / ("frame_%04d.png" % k)))
            assert np.abs(got.astype(int) - want.astype(int)).max() <= 1, k
            im.seek(k)
            g = np.asarray(im.convert("RGB")).astype(int)
            assert np.abs(g - want.astype(int)).mean() < 6, k     # 256-colour GIF
        assert not np.array_equal(_read_rgb(str(frames / "frame_0000.png")),
                                  _read_rgb(str(frames / "frame_0005.png")))
    finally:
        scene.close()
    # cancel: a progress callback saying stop ends the frames (the algorithm's
    # feedback and the dock's task both go through it).  Cancelling
    # processing.run of this algorithm here through a feedback made the test
    # process crash at its exit (SIGSEGV after all tests passed; QGIS 3.22,
    # cause not found), so that path is not run in-process
    from terrascene import CancelledError
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    try:
        got = []
        os.makedirs(str(tmp_path / "c"))
        with pytest.raises(CancelledError):
            pipeline.render_frames(scene, params, pipeline.orbit_views({"azimuth": 0.0}, 12),
                                   str(tmp_path / "c"), lambda f, s="": f < 0.4, paths=got)
        assert 0 < len(got) < 12 and len(os.listdir(str(tmp_path / "c"))) == len(got)
    finally:
        scene.close()


@needs_render()
def test_dock_animate_orbit_in_the_background(qgis_app, sample, tmp_path):
    from test_plugin_distortion import _dock, wait_idle
    from terrascene_qgis.core import pipeline
    dock, _parcels = _dock(sample)
    said = []
    dock.notify = lambda text, level: said.append((text, level))
    try:
        dock.orbit.update({"azimuth": 10.0, "tilt": 45.0})
        task = dock.animate(str(tmp_path / "orbit"), frames=8, degrees=360.0, fps=8)
        p, views = task.params, task.views
        wait_idle()
        gif, paths, ok, cancelled = dock.last_animation
        assert ok and not cancelled and gif == str(tmp_path / "orbit.gif")
        assert len(paths) == 8 and PIL.open(gif).n_frames == 8
        assert [round(v["azimuth"], 9) for v in views] == [(10.0 + 45.0 * k) % 360 for k in
                                                           range(8)]
        # frame 2: the orbit's request rendered directly
        cam = dock.scene.view_camera(pipeline.view_of(views[2]), p.width / float(p.height))
        want = pipeline.render(dock.scene, p, camera=cam).rgba[..., :3]
        got = _read_rgb(paths[2])
        assert np.abs(got.astype(int) - want.astype(int)).max() <= 1
        assert "orbit.gif" in said[-1][0]
        # cancel: no failure, fewer frames
        dock.quality = 16
        task = dock.animate(str(tmp_path / "c.gif"), frames=40)
        t0 = time.time()
        while task.progress() < 5 and time.time() - t0 < 60:
            QCoreApplication.processEvents()
            time.sleep(0.01)
        task.cancel()
        wait_idle()
        _g, paths, ok, cancelled = dock.last_animation
        assert cancelled and not ok and 0 < len(paths) < 40
        assert sorted(os.listdir(str(tmp_path / "c_frames"))) == [os.path.basename(q)
                                                                 for q in paths]
        assert not os.path.exists(str(tmp_path / "c.gif"))
        assert "cancelled" in said[-1][0]
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_dock_release_during_an_animation(qgis_app, sample, tmp_path):
    """Unloading the plugin (dock.release) while an orbit renders: the task is
    cancelled and the scene closed only after it stopped reading it."""
    from test_plugin_distortion import _dock, wait_idle
    dock, _parcels = _dock(sample)
    dock.quality = 16
    scene = dock.scene
    task = dock.animate(str(tmp_path / "u.gif"), frames=30)
    t0 = time.time()
    while task.progress() <= 0 and time.time() - t0 < 60:
        QCoreApplication.processEvents()
        time.sleep(0.01)
    dock.release()
    assert not scene.closed          # still read by the task
    wait_idle()
    assert scene.closed and dock.last_animation[3]      # cancelled, then closed
    dock.deleteLater()
    QgsProject.instance().removeAllMapLayers()


@needs_render()
def test_dock_camera_path_animation(qgis_app, sample, tmp_path):
    """Two saved views: the path's first and last frames are those views'
    cameras (1e-6), the middle one lies between them."""
    from test_plugin_distortion import _dock, wait_idle
    from terrascene_qgis.core import pipeline
    dock, _parcels = _dock(sample)
    try:
        dock.orbit.update({"azimuth": 350.0, "tilt": 40.0})
        dock.add_keyframe()
        c0 = dock.camera()
        dock.orbit.update({"azimuth": 30.0, "tilt": 60.0})
        dock.orbit["zoom"] = 0.7
        dock.add_keyframe()
        c1 = dock.camera()
        task = dock.animate_path(str(tmp_path / "path.gif"), frames_per_segment=4)
        views, p = task.views, task.params
        wait_idle()
        gif, paths, ok, _c = dock.last_animation
        assert ok and len(paths) == 5 and PIL.open(gif).n_frames == 5
        asp = p.width / float(p.height)
        for v, want in ((views[0], c0), (views[-1], c1)):
            c = dock.scene.view_camera(pipeline.view_of(v), asp)
            assert np.allclose(c.pos, want.pos, atol=1e-6) and np.allclose(c.look, want.look,
                                                                          atol=1e-6)
        # the short way round 350 -> 30 (through north), tilt in between
        assert views[2]["azimuth"] == pytest.approx(10.0)
        assert views[2]["tilt"] == pytest.approx(50.0)
        with pytest.raises(ValueError):
            pipeline.path_views(dock.camera_path[:1])
    finally:
        dock.release()
        dock.deleteLater()
        QgsProject.instance().removeAllMapLayers()
