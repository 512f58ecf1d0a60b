"""Desktop end-to-end check, exec()'d by `qgis --code` under Xvfb.

Environment: TERRASCENE_E2E_OUT (folder for result.json and screenshots),
TERRASCENE_E2E_DATA (folder with parcels.gpkg, elevation.gpkg, textures.csv).

Steps: load the sample, check the toolbar button and the layer-tree context
menu entry, CLICK the toolbar button (QTest on the real button widget), fill
what the dialog did not guess, check that it fits 700 px (a 1366 x 768
screen) with its buttons visible, click its Render button, wait for the
dock's image, orbit it with mouse events, click a parcel, side by side, click
the Distortion box (heat map, legend in the screenshot's pixels, the scene's
and a clicked parcel's figures for both methods), save screenshots, write
result.json, leave QGIS.  Every step is guarded: a failure is written to
result.json and QGIS quits (os._exit as a last resort), never a modal dialog.
"""
import json
import os
import time
import traceback

from qgis.core import QgsProject, QgsVectorLayer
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
    # a 1366 x 768 screen: the dialog shrinks to 700 px (settings scroll) and
    # Render / Cancel stay inside it (they were off-screen at 984 px)
    dlg.move(0, 0)
    dlg.resize(dlg.width(), 700)
    later(1000, lambda: dialog_fits(dlg))
    later(1500, lambda: click_render(dlg))


def dialog_fits(dlg):
    btn = dlg.findChild(QPushButton, "renderButton")
    top = btn.mapTo(dlg, QPoint(0, 0)).y()
    log("dialog-1366x768", height=dlg.height(), render_button_top=top,
        visible=btn.isVisible())
    assert dlg.height() <= 700 and btn.isVisible() and top + btn.height() <= dlg.height(), \
        "the dialog does not fit 700 px with its buttons visible"
    shot("01_dialog.png")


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
    wait_for(lambda: not d._tasks and d.results[d.params.method].options.preview == 0,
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
    tb = [b for b in d.findChildren(QToolBar) if d.act_side in b.actions()][0]
    QTest.mouseClick(tb.widgetForAction(d.act_side), Qt.LeftButton)
    wait_for(lambda: not d._tasks and "projection" in d.results and
             d.results["projection"].options.preview == 0 and
             (d.view.image.width(), d.view.image.height()) ==
             tuple(reversed(d.composed().shape[:2])),
             lambda: side_by_side(d), "the side-by-side render")


def side_by_side(d):
    w, h = d.view_size()
    log("side-by-side", image=[d.view.image.width(), d.view.image.height()], half=[w, h],
        stacked=d.stacked(), view=[d.view.width(), d.view.height()])
    assert min(w, h) > 310, "the side-by-side halves are small (%dx%d)" % (w, h)
    later(800, lambda: (shot("05_side_by_side.png"), distortion(d)))


def distortion(d):
    """Click the dock's Distortion box: the heat map, its legend and the figures."""
    from qgis.PyQt.QtWidgets import QCheckBox
    STATE["textured"] = d.composed().copy()
    box = d.findChild(QCheckBox, "dockDistortion")
    assert box is not None and box.isVisible(), "no Distortion control in the dock"
    QTest.mouseClick(box, Qt.LeftButton, Qt.NoModifier, QPoint(8, box.height() // 2))
    log("click-distortion", checked=box.isChecked())
    wait_for(lambda: not d._tasks and d.distortion and
             all(r.options.shade == 2 for r in d.results.values()),
             lambda: later(800, lambda: distortion_shown(d)), "the distortion view")


def distortion_shown(d):
    import numpy as np
    from qgis.PyQt.QtWidgets import QLabel
    heat = d.composed()
    tex = STATE.pop("textured")
    fid = np.concatenate([d.results[m].fid for m in d.methods()],
                         axis=0 if d.stacked() else 1)
    same_shape = heat.shape == tex.shape
    changed = float((np.abs(heat.astype(int) - tex.astype(int)).max(axis=2)[fid >= 0] > 30)
                    .mean()) if same_shape else 1.0
    label = d.findChild(QLabel, "TerrasceneFigures")
    log("distortion", changed_share=changed, figures=label.text(), legend=d.view.legend)
    assert changed > 0.8, "the heat map does not replace the textures"
    assert "flattening L2" in label.text() and "projection L2" in label.text(), label.text()
    # the screenshot, checked by its pixels: the legend's white box over the image
    p = os.path.join(OUT, "06_distortion.png")
    QApplication.primaryScreen().grabWindow(0).save(p)
    from qgis.PyQt.QtGui import QImage
    shotimg = QImage(p)
    lr = d.view.legend_rect()
    g = d.view.mapToGlobal(lr.topLeft())
    c = shotimg.pixelColor(g.x() - 2, g.y() + 20)
    log("distortion-screenshot", path=p, legend_pixel=[c.red(), c.green(), c.blue()])
    assert min(c.red(), c.green(), c.blue()) > 200, "no legend in the screenshot"
    # a parcel's figures for both methods on a click
    ys, xs = np.nonzero(d.results[d.methods()[0]].fid >= 0)
    k = len(ys) // 2
    y, x = int(ys[k]), int(xs[k])
    f = int(d.results[d.methods()[0]].fid[y, x])
    r = d.view.target_rect()
    img = d.view.image
    px = QPoint(r.x() + int((x + 0.5) * r.width() / img.width()),
                r.y() + int((y + 0.5) * r.height() / img.height()))
    QTest.mouseClick(d.view, Qt.LeftButton, Qt.NoModifier, px)
    later(800, lambda: parcel_figures(d, f))


def parcel_figures(d, fid):
    from qgis.PyQt.QtWidgets import QLabel
    text = d.findChild(QLabel, "TerrasceneFigures").text()
    rows = [d.table.item(i, 0).text() for i in range(d.table.rowCount())]
    log("parcel-figures", fid=fid, figures=text, rows=rows[-4:])
    assert ("Parcel %d" % fid) in text, text
    assert "L2 stretch (flattening)" in rows and "L2 stretch (projection)" in rows, rows
    later(500, lambda: (shot("07_distortion_parcel.png"), finish(True)))


QTimer.singleShot(500, watchdog)
later(1500, start)
