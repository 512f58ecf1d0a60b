"""Orbit frame time in the plugin's dock (issue 16: smooth orbit).

50 drag steps with real mouse events on the dock's view (QGIS 3.22, Qt
offscreen platform) at dock size; per step the wall time from the mouse event
to the painted view, split into the core's render (render_ms) and the rest
(Python, numpy, QImage, painting).  Baseline in the same run: the display path
of before (numpy sky pass, fresh buffers, QImage copy: fast_display=False).
Then the drag preview's frame-time budget (the dock's drag_budget_ms: a frame
over it makes the next ones smaller, scaled up on screen) against the fixed
view-size preview of before (budget off), interleaved, and the full-quality
still after the release (the view's size and quality: its time from the
release to the painted image, and that it is full size).
Scenes: samples/hilla (points) and a DEM scene of ~300k TIN triangles.
Figures are medians; nothing here fails on timing.

    QT_QPA_PLATFORM=offscreen /usr/bin/python3 tests/bench/bench_plugin_orbit.py
"""
import os
import shutil
import statistics
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path[:0] = [os.path.join(ROOT, "plugin"), os.path.join(ROOT, "bindings", "python"),
                "/usr/share/qgis/python/plugins"]
try:
    import numpy as np
    from qgis.core import QgsProject, QgsRasterLayer, QgsVectorLayer
except ImportError:
    print("bench_plugin_orbit: SKIPPED (QGIS Python bindings not installed)")
    sys.exit(0)

STEPS = 50
try:
    from terrascene_qgis.gui.dock import DRAG_BUDGET_MS as DEFAULT_BUDGET
except ImportError:
    DEFAULT_BUDGET = 30.0
VIEW = (700, 460)       # the dock's view, pixels


def dem_scene(tmp, n=420, cell=5.0):
    """A rolling DEM (n x n cells, with 1 m of seeded survey noise, so the
    TIN keeps ~300k triangles) under 10 x 10 parcels, UTM 38N."""
    from osgeo import gdal, osr
    from qgis.core import QgsFeature, QgsGeometry, QgsPointXY
    x0, y1 = 400000.0, 3600000.0 + n * cell
    gy, gx = np.mgrid[0:n, 0:n]
    gx = x0 + (gx + 0.5) * cell
    gy = y1 - (gy + 0.5) * cell
    z = (30 + 12 * np.sin(gx / 400.0) * np.cos(gy / 520.0) + 4 * np.sin(gx / 90.0 + gy / 110.0)
         + 1.5 * np.sin(gx / 9.0) * np.cos(gy / 11.0)
         + np.random.default_rng(16).normal(0.0, 1.0, gx.shape))
    path = os.path.join(tmp, "dem.tif")
    ds = gdal.GetDriverByName("GTiff").Create(path, n, n, 1, gdal.GDT_Float32)
    ds.SetGeoTransform((x0, cell, 0, y1, 0, -cell))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(32638)
    ds.SetProjection(srs.ExportToWkt())
    ds.GetRasterBand(1).WriteArray(z.astype(np.float32))
    ds = None
    lyr = QgsVectorLayer("Polygon?crs=EPSG:32638&field=corn:double&field=wheat:double"
                         "&field=barley:double&field=unused:double", "farm", "memory")
    feats = []
    side = n * cell / 10.0
    for i in range(10):
        for j in range(10):
            xa, ya = x0 + i * side + 2, y1 - (j + 1) * side + 2
            ring = [QgsPointXY(xa, ya), QgsPointXY(xa + side - 4, ya),
                    QgsPointXY(xa + side - 4, ya + side - 4), QgsPointXY(xa, ya + side - 4)]
            f = QgsFeature()
            f.setGeometry(QgsGeometry.fromPolygonXY([ring]))
            f.setAttributes([float((i + j) % 3 == 0), float((i + j) % 3 == 1),
                             float((i + j) % 3 == 2), 0.0])
            feats.append(f)
    lyr.dataProvider().addFeatures(feats)
    return lyr, QgsRasterLayer(path, "dem")


def build_dock(parcels, elev, textures):
    from qgis.PyQt.QtCore import QCoreApplication
    from terrascene_qgis.core import adapters, pipeline
    from terrascene_qgis.gui.dock import ResultDock
    QgsProject.instance().addMapLayer(parcels)
    inputs = pipeline.SceneInputs(adapters.parcels_from_layer(parcels, ["corn", "wheat",
                                                                        "barley", "unused"]),
                                  [adapters.elevation_from_layer(elev)],
                                  adapters.textures_from_file(textures))
    params = pipeline.RenderParams(width=VIEW[0], height=VIEW[1], spp=1)
    scene = pipeline.build_scene(inputs, ["flatten"], params)
    res = pipeline.render(scene, params)
    dock = ResultDock()
    dock.show()
    dock.resize(VIEW[0] + 20, VIEW[1] + 291)   # the view itself ~716 x 458
    for _ in range(10):
        QCoreApplication.processEvents()
    dock.set_result(scene, {"flatten": res}, params, parcels)
    return dock


def drag(dock, fast, budget=float("inf"), still=False):
    """Median (total, core, other) ms per step of a 50-step drag, the shown
    image's (h, w), the median drag_div; with ``still`` also the ms from the
    release to the full-quality still (and its (h, w))."""
    from qgis.PyQt.QtCore import QCoreApplication, QEvent, QPoint, QPointF, Qt
    from qgis.PyQt.QtGui import QMouseEvent
    dock.fast_display = fast
    dock.drag_budget_ms = budget
    dock.drag_div = 1
    divs = []
    v = dock.view
    c = v.rect().center() - QPoint(100, 0)
    QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseButtonPress, QPointF(c),
                                              Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
    tot, core = [], []
    for k in range(1, STEPS + 2):
        t0 = time.perf_counter()
        QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseMove, QPointF(c + QPoint(4 * k, 0)),
                                                  Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
        v.repaint()        # paint now (what the screen would show)
        t1 = time.perf_counter()
        if k > 1:          # the first step passes the click slop
            tot.append(1000.0 * (t1 - t0))
            core.append(dock.results["flatten"].stats.render_ms)
            divs.append(dock.drag_div)
    shape = dock.results["flatten"].rgba.shape[:2]
    t0 = time.perf_counter()
    QCoreApplication.sendEvent(v, QMouseEvent(QEvent.MouseButtonRelease, QPointF(c),
                                              Qt.LeftButton, Qt.NoButton, Qt.NoModifier))
    st = None
    if still:      # the full-quality render ends and is shown
        while dock._busy and time.perf_counter() - t0 < 120:
            QCoreApplication.processEvents()
            time.sleep(0.001)
        v.repaint()
        st = (1000.0 * (time.perf_counter() - t0), dock.results["flatten"].rgba.shape[:2],
              dock.results["flatten"].options.spp)
    dock._wait_tasks()
    mt, mc = statistics.median(tot), statistics.median(core)
    other = statistics.median([a - b for a, b in zip(tot, core)])
    return mt, mc, other, shape, statistics.median(divs), st


def main():
    from qgis.testing import start_app
    start_app()
    tmp = tempfile.mkdtemp(prefix="bench-plugin-")
    try:
        sample = os.path.join(ROOT, "samples", "hilla")
        scenes = [("hilla", QgsVectorLayer(os.path.join(sample, "parcels.gpkg"), "parcels",
                                           "ogr"),
                   QgsVectorLayer(os.path.join(sample, "elevation.gpkg"), "elevation", "ogr"))]
        farm, dem = dem_scene(tmp)
        scenes.append(("dem", farm, dem))
        textures = os.path.join(sample, "textures.csv")
        for name, parcels, elev in scenes:
            dock = build_dock(parcels, elev, textures)
            tris = dock.scene.info().tin_triangles
            rows = {}
            for rnd in range(2):          # interleaved: baseline, new, baseline, new
                for fast in (False, True):
                    rows.setdefault(fast, []).append(drag(dock, fast))
            for fast in (False, True):
                best = min(rows[fast], key=lambda r: r[0])
                label = "zero-copy display" if fast else "baseline (copying display)"
                print("bench_plugin_orbit %-6s %7d triangles, preview %dx%d, %-27s median "
                      "frame %6.1f ms (%5.1f fps): core %6.1f ms, Python/Qt %5.1f ms"
                      % (name, tris, best[3][1], best[3][0], label, best[0],
                         1000.0 / best[0], best[1], best[2]))
            b = min(rows[False], key=lambda r: r[0])
            f = min(rows[True], key=lambda r: r[0])
            print("bench_plugin_orbit %-6s Python/Qt time per frame: %.2fx of the baseline; "
                  "frame time %.2fx" % (name, f[2] / b[2] if b[2] > 0 else float("nan"),
                                        f[0] / b[0]))
            # the drag preview's frame budget (the dock's default) against the
            # fixed view-size preview of before; the full-quality still after
            rows = {}
            for rnd in range(2):
                for budget in (float("inf"), None):
                    rows.setdefault(budget, []).append(
                        drag(dock, True, budget if budget is not None else DEFAULT_BUDGET,
                             still=budget is None))
            for budget in (float("inf"), None):
                best = min(rows[budget], key=lambda r: r[0])
                label = ("fixed preview (before)" if budget is not None else
                         "frame budget %.0f ms" % DEFAULT_BUDGET)
                print("bench_plugin_orbit %-6s drag, %-23s median frame %6.1f ms (%5.1f fps): "
                      "core %6.1f ms, Python/Qt %5.1f ms; last preview %dx%d (median size 1/%g)"
                      % (name, label, best[0], 1000.0 / best[0], best[1], best[2],
                         best[3][1], best[3][0], best[4]))
            f0 = min(rows[float("inf")], key=lambda r: r[0])
            f1 = min(rows[None], key=lambda r: r[0])
            print("bench_plugin_orbit %-6s drag frame time with the budget: %.2fx of the fixed "
                  "preview" % (name, f1[0] / f0[0]))
            sts = sorted(r[5][0] for r in rows[None])
            s1 = rows[None][-1][5]
            print("bench_plugin_orbit %-6s still after the release: %.0f ms (best of %d) to the "
                  "full-quality image %dx%d, %d spp"
                  % (name, sts[0], len(sts), s1[1][1], s1[1][0], s1[2]))
            dock.release()
            dock.deleteLater()
            QgsProject.instance().removeAllMapLayers()
    finally:
        shutil.rmtree(tmp, True)


if __name__ == "__main__":
    main()
