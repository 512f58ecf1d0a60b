"""Desktop end-to-end check, exec()'d by `qgis --code` under Xvfb.

Environment: TERRASCENE_E2E_OUT (folder for result.json and screenshots),
TERRASCENE_E2E_DATA (folder with parcels.gpkg, elevation.gpkg, textures.csv).

Steps: load the sample, check the toolbar button and the layer-tree context
menu entry, CLICK the toolbar button (QTest on the real button widget), fill
what the dialog did not guess, click its Render button, wait for the dock's
image, orbit it with mouse events, click a parcel, save screenshots, write
result.json, leave QGIS.  Every step is guarded: a failure is written to
result.json and QGIS quits (os._exit as a last resort), never a modal dialog.
"""
import json
import os
import time
import traceback

from qgis.core import QgsApplication, QgsProject, QgsVectorLayer
from qgis.PyQt.QtCore import QEvent, QPoint, QPointF, Qt, QTimer
from qgis.PyQt.QtGui import QMouseEvent
from qgis.PyQt.QtTest import QTest
from qgis.PyQt.QtWidgets import QApplication, QDialog, QDockWidget, QPushButton, QToolBar
from qgis.utils import iface

OUT = os.environ.get("TERRASCENE_E2E_OUT", "/tmp/terrascene-e2e")
DATA = os.environ["TERRASCENE_E2E_DATA"]
os.makedirs(OUT, exist_ok=True)
STATE = {"ok": False, "steps": [], "t0": time.time()}


def log(step, **kw):
    kw["step"] = step
    kw["t"] = round(time.time() - STATE["t0"], 2)
    STATE["steps"].append(kw)
    with open(os.path.join(OUT, "progress.json"), "w") as fh:
        json.dump(STATE, fh, indent=1, default=str)


def finish(ok, error=None):
    if STATE.get("modal_dialogs"):
        ok = False
        error = (error or "") + "; modal dialogs appeared: %s" % STATE["modal_dialogs"]
    STATE["ok"] = bool(ok)
    if error:
        STATE["error"] = error
    with open(os.path.join(OUT, "result.json"), "w") as fh:
        json.dump(STATE, fh, indent=1, default=str)
    try:
        QgsProject.instance().clear()
        QgsProject.instance().setDirty(False)
    except Exception:
        pass
    QTimer.singleShot(300, lambda: iface.actionExit().trigger())
    QTimer.singleShot(8000, lambda: os._exit(0 if ok else 3))


def guarded(fn):
    def run():
        try:
            fn()
        except Exception:
            finish(False, traceback.format_exc())
    return run


def shot(name):
    """Whole screen (the dialog is a window of its own)."""
    p = os.path.join(OUT, name)
    QApplication.primaryScreen().grabWindow(0).save(p)
    log("screenshot", path=p)


def later(ms, fn):
    QTimer.singleShot(ms, guarded(fn))


def wait_for(cond, then, what, timeout=150.0, every=300):
    t_end = time.time() + timeout

    def poll():
        if cond():
            then()
        elif time.time() > t_end:
            finish(False, "timed out waiting for %s" % what)
        else:
            later(every, poll)
    later(every, poll)


def watchdog():
    """A modal dialog would block the run until the timeout: record it and close it."""
    w = QApplication.activeModalWidget()
    if w is not None:
        STATE.setdefault("modal_dialogs", []).append("%s: %s" % (
            type(w).__name__, getattr(w, "text", lambda: w.windowTitle())()))
        log("modal-dialog-closed", what=STATE["modal_dialogs"][-1])
        w.close()
    QTimer.singleShot(500, watchdog)


def install_from_zip():
    """Plugins > Manage and Install Plugins > Install from ZIP, as a user would."""
    zpath = os.environ.get("TERRASCENE_E2E_ZIP")
    if not zpath:
        return
    import pyplugin_installer
    import qgis.utils
    assert "terrascene_qgis" not in qgis.utils.plugins, "the plugin was already loaded"
    pyplugin_installer.instance().installFromZipFile(zpath)
    assert "terrascene_qgis" in qgis.utils.active_plugins, "Install from ZIP did not start it"
    import terrascene_qgis
    log("installed-from-zip", zip=zpath, path=os.path.dirname(terrascene_qgis.__file__))


def start():
    mw = iface.mainWindow()
    mw.setGeometry(0, 0, 1600, 1000)
    install_from_zip()
    parcels = QgsVectorLayer(os.path.join(DATA, "parcels.gpkg"), "parcels", "ogr")
    elev = QgsVectorLayer(os.path.join(DATA, "elevation.gpkg"), "elevation", "ogr")
    assert parcels.isValid() and elev.isValid(), "sample layers did not load"
    QgsProject.instance().addMapLayers([elev, parcels])
    iface.setActiveLayer(parcels)
    iface.mapCanvas().setExtent(parcels.extent())
    STATE["parcels"] = parcels.id()
    tb = mw.findChild(QToolBar, "TerrasceneToolbar")
    assert tb is not None, "the terrascene toolbar is missing"
    act = [a for a in tb.actions() if a.objectName() == "terrasceneOpenDialog"]
    assert act, "the toolbar has no terrascene button"
    view = iface.layerTreeView()
    view.setCurrentLayer(parcels)
    menu = view.menuProvider().createContextMenu()
    names = [a.objectName() for a in menu.actions()]
    log("context-menu", has_entry="terrasceneLayerContextAction" in names,
        texts=[a.text() for a in menu.actions() if "3D" in a.text()])
    assert "terrasceneLayerContextAction" in names, "no '3D textured view...' in the layer menu"
    view.setCurrentLayer(elev)
    menu2 = view.menuProvider().createContextMenu()
    assert "terrasceneLayerContextAction" not in [a.objectName() for a in menu2.actions()], \
        "the context entry shows on a point layer"
    view.setCurrentLayer(parcels)
    button = tb.widgetForAction(act[0])
    tb.show()
    wait_for(lambda: button.isVisible() and tb.isVisible(), lambda: click_button(button),
             "the toolbar button to show", timeout=30)


def click_button(button):
    shot("00_toolbar.png")
    log("click-toolbar", visible=button.isVisible(),
        at=[button.mapTo(iface.mainWindow(), QPoint(0, 0)).x(),
            button.mapTo(iface.mainWindow(), QPoint(0, 0)).y()])
    QTest.mouseClick(button, Qt.LeftButton)
    later(800, fill_dialog)


def fill_dialog():
    mw = iface.mainWindow()
    dlg = mw.findChild(QDialog, "TerrasceneDialog")
    assert dlg is not None and dlg.isVisible(), "the dialog did not open"
    assert dlg.parcels.currentLayer() is not None and \
        dlg.parcels.currentLayer().id() == STATE["parcels"], "the dialog is not prefilled"
    log("dialog", veg=dlg.veg_fields(), csv=dlg.tex_csv.filePath(),
        elev=dlg.elev.currentLayer().name() if dlg.elev.currentLayer() else None,
        previews=dlg.preview.count())
    if not dlg.tex_csv.filePath():
        dlg.tex_csv.setFilePath(os.path.join(DATA, "textures.csv"))
    dlg.width_.setValue(800)
    dlg.height_.setValue(500)
    later(1200, lambda: shot("01_dialog.png"))
    later(1500, lambda: click_render(dlg))


def click_render(dlg):
    btn = dlg.findChild(QPushButton, "renderButton")
    assert btn is not None, "no Render button"
    QTest.mouseClick(btn, Qt.LeftButton)
    log("click-render")
    wait_for(dock_has_image, dock_shown, "the result dock")


def the_dock():
    return iface.mainWindow().findChild(QDockWidget, "TerrasceneResultDock")


def dock_has_image():
    d = the_dock()
    return d is not None and d.isVisible() and d.view.image is not None


def dock_shown():
    d = the_dock()
    d.raise_()
    img = d.view.image
    import terrascene
    log("dock", image=[img.width(), img.height()], library=terrascene.library_path())
    later(1200, lambda: (shot("02_dock.png"), orbit(d)))


def orbit(d):
    v = d.view
    first = d.results[d.params.method].rgba.copy()
    STATE["first_sum"] = int(first.sum())
    c = v.rect().center()
    QTest.mousePress(v, Qt.LeftButton, Qt.NoModifier, c)
    for k in range(1, 8):
        QApplication.sendEvent(v, QMouseEvent(QEvent.MouseMove, QPointF(c + QPoint(15 * k, 4 * k)),
                                              Qt.LeftButton, Qt.LeftButton, Qt.NoModifier))
    log("drag", preview=int(d.results[d.params.method].options.preview),
        azimuth=d.orbit["azimuth"], tilt=d.orbit["tilt"])
    QTest.mouseRelease(v, Qt.LeftButton, Qt.NoModifier, c + QPoint(105, 28))
    wait_for(lambda: d._task is None and d.results[d.params.method].options.preview == 0,
             lambda: orbited(d, first), "the full-quality render after the drag")


def orbited(d, first):
    import numpy as np
    now = d.results[d.params.method].rgba
    changed = not np.array_equal(now, first)
    log("orbited", changed=changed)
    assert changed, "the view did not change after the drag"
    fid = d.results[d.params.method].fid
    ys, xs = np.nonzero(fid >= 0)
    assert len(ys), "no parcel visible"
    k = len(ys) // 2
    y, x = int(ys[k]), int(xs[k])
    r = d.view.target_rect()
    img = d.view.image
    px = QPoint(r.x() + int((x + 0.5) * r.width() / img.width()),
                r.y() + int((y + 0.5) * r.height() / img.height()))
    QTest.mouseClick(d.view, Qt.LeftButton, Qt.NoModifier, px)
    later(500, lambda: identified(d, int(fid[y, x])))


def identified(d, fid):
    rows = d.table.rowCount()
    first = d.table.item(0, 1).text() if rows else None
    log("identify", fid=fid, rows=rows, status=d.status.text(), table_fid=first)
    assert rows > 1 and first == str(fid), "the click did not identify parcel %d" % fid
    shot("03_orbit_identify.png")
    d.save_image(os.path.join(OUT, "view.png"))
    iface.mainWindow().grab().save(os.path.join(OUT, "04_main_window.png"))
    # side by side with the projection mapping: click the dock's toolbar button
    tb = d.findChild(QToolBar, "TerrasceneDockToolbar")
    QTest.mouseClick(tb.widgetForAction(d.act_side), Qt.LeftButton)
    wait_for(lambda: d._task is None and "projection" in d.results and
             d.view.image.width() == 2 * d.results[d.params.method].rgba.shape[1],
             lambda: side_by_side(d), "the side-by-side render")


def side_by_side(d):
    log("side-by-side", image=[d.view.image.width(), d.view.image.height()])
    later(800, lambda: (shot("05_side_by_side.png"), finish(True)))


QTimer.singleShot(500, watchdog)
later(1500, start)
