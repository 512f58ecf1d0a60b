"""The one dialog: inputs, mapping, image and light settings (QgsSettings)."""
import os

from qgis.core import QgsFieldProxyModel, QgsMapLayerProxyModel, QgsProject, QgsSettings
from qgis.gui import QgsFieldComboBox, QgsFileWidget, QgsMapLayerComboBox
from qgis.PyQt.QtCore import QCoreApplication, QSize, Qt
from qgis.PyQt.QtGui import QIcon, QPixmap
from qgis.PyQt.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox,
                                 QDoubleSpinBox, QFormLayout, QGroupBox, QHBoxLayout, QLabel,
                                 QListView, QListWidget, QListWidgetItem, QRadioButton,
                                 QScrollArea, QSpinBox, QVBoxLayout, QWidget)

from ..core import adapters, pipeline

S = "terrascene/"
ELEV_KINDS = ("points", "dem", "tin")


def tr(text):
    return QCoreApplication.translate("terrascene", text)


class TerrasceneDialog(QDialog):
    """Pick the inputs and settings; ``collect()`` copies the layers to arrays."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("TerrasceneDialog")
        self.setWindowTitle(tr("terrascene: 3D textured view"))
        outer = QVBoxLayout(self)
        # the settings scroll (they need ~980 px); the error line and the
        # Render/Cancel buttons stay visible on a 1366 x 768 screen
        body = QWidget()
        body.setObjectName("settingsBody")
        lay = QVBoxLayout(body)
        lay.setContentsMargins(0, 0, 0, 0)
        self.scroll = QScrollArea()
        self.scroll.setObjectName("settingsScroll")
        self.scroll.setWidgetResizable(True)
        self.scroll.setFrameShape(QScrollArea.NoFrame)
        self.scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarAlwaysOff)
        self.scroll.setWidget(body)
        outer.addWidget(self.scroll, 1)
        self.job = None

        # parcels ---------------------------------------------------------------
        g = QGroupBox(tr("Parcels"))
        f = QFormLayout(g)
        self.parcels = QgsMapLayerComboBox()
        self.parcels.setObjectName("parcelLayer")
        self.parcels.setFilters(QgsMapLayerProxyModel.PolygonLayer)
        self.parcels.layerChanged.connect(self._parcels_changed)
        f.addRow(tr("Parcel layer"), self.parcels)
        self.selected_only = QCheckBox(tr("Selected features only"))
        f.addRow("", self.selected_only)
        self.veg = QListWidget()
        self.veg.setObjectName("vegFields")
        self.veg.setMaximumHeight(110)
        f.addRow(tr("Vegetation fields"), self.veg)
        lay.addWidget(g)

        # elevation -----------------------------------------------------------------
        g = QGroupBox(tr("Elevation"))
        f = QFormLayout(g)
        self.elev_kind = QComboBox()
        self.elev_kind.setObjectName("elevationKind")
        self.elev_kind.addItem(tr("Point layer (Z or a field)"), "points")
        self.elev_kind.addItem(tr("DEM raster"), "dem")
        self.elev_kind.addItem(tr("TIN layer (triangles with Z)"), "tin")
        self.elev_kind.currentIndexChanged.connect(self._elev_kind_changed)
        f.addRow(tr("Source"), self.elev_kind)
        self.elev = QgsMapLayerComboBox()
        self.elev.setObjectName("elevationLayer")
        self.elev.layerChanged.connect(self._elev_changed)
        f.addRow(tr("Layer"), self.elev)
        self.zfield = QgsFieldComboBox()
        self.zfield.setObjectName("zField")
        self.zfield.setFilters(QgsFieldProxyModel.Numeric)
        self.zfield.setAllowEmptyFieldName(True)
        f.addRow(tr("Z field (empty: geometry Z)"), self.zfield)
        lay.addWidget(g)

        # textures ----------------------------------------------------------------
        g = QGroupBox(tr("Textures"))
        f = QFormLayout(g)
        row = QHBoxLayout()
        self.tex_csv_radio = QRadioButton(tr("CSV file"))
        self.tex_layer_radio = QRadioButton(tr("Table layer"))
        self.tex_csv_radio.setChecked(True)
        row.addWidget(self.tex_csv_radio)
        row.addWidget(self.tex_layer_radio)
        w = QWidget()
        w.setLayout(row)
        f.addRow(tr("Texture table"), w)
        self.tex_csv = QgsFileWidget()
        self.tex_csv.setObjectName("textureCsv")
        self.tex_csv.setFilter(tr("CSV (*.csv *.txt)"))
        self.tex_csv.fileChanged.connect(self._update_preview)
        f.addRow(tr("CSV file"), self.tex_csv)
        self.tex_layer = QgsMapLayerComboBox()
        self.tex_layer.setObjectName("textureLayer")
        self.tex_layer.setFilters(QgsMapLayerProxyModel.NoGeometry)
        self.tex_layer.setAllowEmptyLayer(True)
        self.tex_layer.layerChanged.connect(self._update_preview)
        f.addRow(tr("Table layer"), self.tex_layer)
        self.tex_csv_radio.toggled.connect(self._update_preview)
        self.preview = QListWidget()
        self.preview.setObjectName("texturePreview")
        self.preview.setViewMode(QListView.IconMode)
        self.preview.setIconSize(QSize(64, 64))
        self.preview.setMaximumHeight(110)
        self.preview.setFlow(QListView.LeftToRight)
        self.preview.setWrapping(False)
        f.addRow(tr("Preview"), self.preview)
        lay.addWidget(g)

        # mapping and image -----------------------------------------------------------
        g = QGroupBox(tr("Mapping and image"))
        f = QFormLayout(g)
        self.method = QComboBox()
        self.method.setObjectName("method")
        self.method.addItem(tr("Flattening (geodesic + MDS)"), "flatten")
        self.method.addItem(tr("Projection (top-down draping)"), "projection")
        f.addRow(tr("Mapping"), self.method)
        self.side_by_side = QCheckBox(tr("Also render projection mapping side by side"))
        self.side_by_side.setObjectName("sideBySide")
        f.addRow("", self.side_by_side)
        row = QHBoxLayout()
        self.scale = QComboBox()
        self.scale.setObjectName("textureScale")
        self.scale.addItem(tr("Fit each parcel"), "fit")
        self.scale.addItem(tr("Metres per repeat"), "metric")
        self.mpr = QDoubleSpinBox()
        self.mpr.setRange(0.1, 10000)
        self.mpr.setValue(25)
        self.mpr.setSuffix(" m")
        self.mpr.setObjectName("metresPerRepeat")
        self.mpr.setToolTip(tr("Ground metres per texture repeat (Metres per repeat only)"))
        # the metres only count for "Metres per repeat": greyed out for "Fit"
        self.scale.currentIndexChanged.connect(
            lambda _i: self.mpr.setEnabled(self.scale.currentData() == "metric"))
        self.mpr.setEnabled(False)
        row.addWidget(self.scale)
        row.addWidget(self.mpr)
        w = QWidget()
        w.setLayout(row)
        f.addRow(tr("Texture scale"), w)
        row = QHBoxLayout()
        self.width_ = QSpinBox()
        self.width_.setObjectName("imageWidth")
        self.width_.setRange(16, 16384)
        self.width_.setValue(1280)
        self.height_ = QSpinBox()
        self.height_.setObjectName("imageHeight")
        self.height_.setRange(16, 16384)
        self.height_.setValue(800)
        row.addWidget(self.width_)
        row.addWidget(QLabel("x"))
        row.addWidget(self.height_)
        w = QWidget()
        w.setLayout(row)
        f.addRow(tr("Image size"), w)
        self.spp = QComboBox()
        self.spp.setObjectName("antialiasing")
        for n in (1, 4, 9, 16):
            self.spp.addItem(tr("%d samples per pixel") % n, n)
        self.spp.setCurrentIndex(1)
        f.addRow(tr("Anti-aliasing"), self.spp)
        row = QHBoxLayout()
        self.sun_az = QDoubleSpinBox()
        self.sun_az.setRange(0, 360)
        self.sun_az.setValue(315)
        self.sun_alt = QDoubleSpinBox()
        self.sun_alt.setRange(0, 90)
        self.sun_alt.setValue(45)
        row.addWidget(QLabel(tr("azimuth")))
        row.addWidget(self.sun_az)
        row.addWidget(QLabel(tr("altitude")))
        row.addWidget(self.sun_alt)
        w = QWidget()
        w.setLayout(row)
        f.addRow(tr("Sun"), w)
        self.exag = QDoubleSpinBox()
        self.exag.setRange(0.1, 100)
        self.exag.setValue(1.0)
        self.exag.setSingleStep(0.5)
        f.addRow(tr("Vertical exaggeration"), self.exag)
        self.shadows = QCheckBox(tr("Cast shadows"))
        self.outlines = QCheckBox(tr("Draw parcel outlines"))
        row = QHBoxLayout()
        row.addWidget(self.shadows)
        row.addWidget(self.outlines)
        w = QWidget()
        w.setLayout(row)
        f.addRow("", w)
        self.write_back = QCheckBox(tr("Write Texture_image to the parcel layer (edit buffer)"))
        self.write_back.setObjectName("writeBack")
        f.addRow("", self.write_back)
        lay.addWidget(g)

        self.buttons = QDialogButtonBox(QDialogButtonBox.Ok | QDialogButtonBox.Cancel)
        self.buttons.setObjectName("buttons")
        self.buttons.button(QDialogButtonBox.Ok).setText(tr("Render"))
        self.buttons.button(QDialogButtonBox.Ok).setObjectName("renderButton")
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        self.error = QLabel()
        self.error.setObjectName("inputError")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color: #b00000;")
        self.error.hide()
        outer.addWidget(self.error)
        outer.addWidget(self.buttons)
        body.adjustSize()
        self.scroll.setMinimumWidth(body.sizeHint().width() + 24)
        self._elev_kind_changed()
        self.restore()

    def sizeHint(self):  # noqa: N802
        """The settings' natural size, no taller than the screen's available
        height less a margin (the rest scrolls)."""
        hint = super().sizeHint()
        body = self.scroll.widget().sizeHint()
        h = body.height() + self.buttons.sizeHint().height() + 40
        screen = self.screen() if hasattr(self, "screen") else None
        if screen is not None:
            h = min(h, screen.availableGeometry().height() - 60)
        return QSize(max(hint.width(), self.scroll.minimumWidth() + 24), max(200, h))

    # -- validate before closing ---------------------------------------------------
    def accept(self):
        """Render: read and check the inputs first; on a problem the dialog
        stays open and says what to fix (``self.job`` holds the result)."""
        self.job = None
        try:
            job = self.collect()
            self.check_textures(job["inputs"])
            self.job = job
        except adapters.InputProblem as exc:
            self.show_error(str(exc))
            return
        except Exception as exc:  # the library's error, bindings missing: no traceback
            self.show_error(str(exc))
            return
        self.error.hide()
        super().accept()

    @staticmethod
    def check_textures(inputs):
        """The texture table against the parcels before the dialog closes
        (they failed in the background task after it had gone): the
        library's selection without elevation (vegetation types without a
        row) and that the chosen images exist (reading them all would cost
        ~0.3 s on the sample; the task still reads them).  Raises the
        library's error or InputProblem."""
        sel = pipeline.select(inputs, check_images=False)
        missing = sorted({d["texture"] for d in sel
                          if d["texture"] and not os.path.isfile(d["texture"])})
        if missing:
            more = len(missing) - 3
            raise adapters.InputProblem(
                tr("texture image not found: %s") % ", ".join("'%s'" % m for m in missing[:3])
                + (tr(" and %d more") % more if more > 0 else "")
                + tr(" (paths in the texture table are relative to its file)"))

    def show_error(self, text):
        self.error.setText(text)
        self.error.show()

    # -- state ---------------------------------------------------------------------
    def restore(self):
        s = QgsSettings()
        self.tex_csv.setFilePath(s.value(S + "textures_csv", "", type=str))
        self.tex_layer_radio.setChecked(s.value(S + "textures_from_layer", False, type=bool))
        kind = s.value(S + "elevation_kind", "points", type=str)
        self.elev_kind.setCurrentIndex(ELEV_KINDS.index(kind) if kind in ELEV_KINDS else 0)
        self.method.setCurrentIndex(max(0, self.method.findData(
            s.value(S + "method", "flatten", type=str))))
        self.side_by_side.setChecked(s.value(S + "side_by_side", False, type=bool))
        self.scale.setCurrentIndex(max(0, self.scale.findData(s.value(S + "scale", "fit",
                                                                      type=str))))
        self.mpr.setValue(s.value(S + "metres_per_repeat", 25.0, type=float))
        self.width_.setValue(s.value(S + "width", 1280, type=int))
        self.height_.setValue(s.value(S + "height", 800, type=int))
        self.spp.setCurrentIndex(max(0, self.spp.findData(s.value(S + "spp", 4, type=int))))
        self.sun_az.setValue(s.value(S + "sun_azimuth", 315.0, type=float))
        self.sun_alt.setValue(s.value(S + "sun_altitude", 45.0, type=float))
        self.exag.setValue(s.value(S + "exaggeration", 1.0, type=float))
        self.shadows.setChecked(s.value(S + "shadows", False, type=bool))
        self.outlines.setChecked(s.value(S + "outlines", False, type=bool))
        self.write_back.setChecked(s.value(S + "write_back", False, type=bool))
        self._saved_veg = s.value(S + "veg_fields", [], type=list) or []
        self._saved_elev = s.value(S + "elevation_layer", "", type=str)

    def save(self):
        s = QgsSettings()
        s.setValue(S + "textures_csv", self.tex_csv.filePath())
        s.setValue(S + "textures_from_layer", self.tex_layer_radio.isChecked())
        s.setValue(S + "elevation_kind", self.elev_kind.currentData())
        s.setValue(S + "method", self.method.currentData())
        s.setValue(S + "side_by_side", self.side_by_side.isChecked())
        s.setValue(S + "scale", self.scale.currentData())
        s.setValue(S + "metres_per_repeat", self.mpr.value())
        s.setValue(S + "width", self.width_.value())
        s.setValue(S + "height", self.height_.value())
        s.setValue(S + "spp", self.spp.currentData())
        s.setValue(S + "sun_azimuth", self.sun_az.value())
        s.setValue(S + "sun_altitude", self.sun_alt.value())
        s.setValue(S + "exaggeration", self.exag.value())
        s.setValue(S + "shadows", self.shadows.isChecked())
        s.setValue(S + "outlines", self.outlines.isChecked())
        s.setValue(S + "write_back", self.write_back.isChecked())
        pl = self.parcels.currentLayer()
        if pl is not None:   # per layer, in the project: a selection belongs to its layer
            pl.setCustomProperty(S + "selected_only", self.selected_only.isChecked())
        s.setValue(S + "veg_fields", self.veg_fields())
        el = self.elev.currentLayer()
        s.setValue(S + "elevation_layer", el.name() if el is not None else "")

    # -- the project's copy (saved in the .qgz, restored on open) ----------------------
    def state(self):
        """The dialog's inputs and settings as plain JSON-able values (layers
        by id)."""
        def lid(combo):
            lyr = combo.currentLayer()
            return lyr.id() if lyr is not None else None
        return {"parcels": lid(self.parcels), "veg_fields": self.veg_fields(),
                "selected_only": self.selected_only.isChecked(),
                "elevation_kind": self.elev_kind.currentData(), "elevation": lid(self.elev),
                "z_field": self.zfield.currentField() or "",
                "textures_from_layer": self.tex_layer_radio.isChecked(),
                "textures_csv": self.tex_csv.filePath(), "textures_layer": lid(self.tex_layer),
                "side_by_side": self.side_by_side.isChecked(),
                "write_back": self.write_back.isChecked(),
                "params": {k: v for k, v in self.params().__dict__.items()
                           if k not in ("camera", "preview", "transparent")}}

    def apply_state(self, st):
        """Set the dialog from :meth:`state` (missing layers are skipped)."""
        prj = QgsProject.instance()

        def layer(key):
            return prj.mapLayer(st.get(key) or "") if st.get(key) else None
        pl = layer("parcels")
        if pl is not None:
            self.parcels.setLayer(pl)
            self._parcels_changed(pl)
            want = set(st.get("veg_fields") or [])
            if want:
                for i in range(self.veg.count()):
                    it = self.veg.item(i)
                    it.setCheckState(Qt.Checked if it.text() in want else Qt.Unchecked)
        self.selected_only.setChecked(bool(st.get("selected_only", False)))
        kind = st.get("elevation_kind")
        if kind in ELEV_KINDS:
            self.elev_kind.setCurrentIndex(ELEV_KINDS.index(kind))
        el = layer("elevation")
        if el is not None:
            self.elev.setLayer(el)
            self._elev_changed(el)
            if st.get("z_field"):
                self.zfield.setField(st["z_field"])
        self.tex_layer_radio.setChecked(bool(st.get("textures_from_layer")))
        self.tex_csv_radio.setChecked(not st.get("textures_from_layer"))
        if st.get("textures_csv"):
            self.tex_csv.setFilePath(st["textures_csv"])
        tl = layer("textures_layer")
        if tl is not None:
            self.tex_layer.setLayer(tl)
        self.side_by_side.setChecked(bool(st.get("side_by_side")))
        self.write_back.setChecked(bool(st.get("write_back")))
        p = st.get("params") or {}
        self.method.setCurrentIndex(max(0, self.method.findData(p.get("method", "flatten"))))
        self.scale.setCurrentIndex(max(0, self.scale.findData(p.get("scale", "fit"))))
        self.mpr.setValue(float(p.get("metres_per_repeat", self.mpr.value())))
        self.width_.setValue(int(p.get("width", self.width_.value())))
        self.height_.setValue(int(p.get("height", self.height_.value())))
        self.spp.setCurrentIndex(max(0, self.spp.findData(int(p.get("spp", 4)))))
        self.sun_az.setValue(float(p.get("sun_azimuth", self.sun_az.value())))
        self.sun_alt.setValue(float(p.get("sun_altitude", self.sun_alt.value())))
        self.exag.setValue(float(p.get("exaggeration", self.exag.value())))
        self.shadows.setChecked(bool(p.get("shadows", False)))
        self.outlines.setChecked(bool(p.get("outlines", False)))
        self._update_preview()

    # -- prefill -------------------------------------------------------------------
    def prefill(self, layer=None):
        """Select ``layer`` as parcels; guess elevation and texture table."""
        if layer is not None:
            self.parcels.setLayer(layer)
        self._parcels_changed(self.parcels.currentLayer())
        if self.elev.currentLayer() is None or self._saved_elev:
            for lyr in QgsProject.instance().mapLayersByName(self._saved_elev or ""):
                self.elev.setLayer(lyr)
                break
        pl = self.parcels.currentLayer()
        if pl is not None and not os.path.isfile(self.tex_csv.filePath() or ""):
            d = os.path.dirname(adapters.layer_file(pl))
            guess = os.path.join(d, "textures.csv") if d else ""
            if guess and os.path.isfile(guess):
                self.tex_csv.setFilePath(guess)
        self._update_preview()

    def _parcels_changed(self, layer):
        self.veg.clear()
        self.selected_only.setChecked(False)
        if layer is None:
            return
        v = layer.customProperty(S + "selected_only", False)
        self.selected_only.setChecked(v in (True, "true", "1", 1))
        pk = set(layer.primaryKeyAttributes()) if hasattr(layer, "primaryKeyAttributes") else set()
        guessed = adapters.guess_veg_fields(layer)
        saved = [n for n in getattr(self, "_saved_veg", []) if layer.fields().indexOf(n) >= 0]
        chosen = set(saved or guessed)
        for i, fld in enumerate(layer.fields()):
            if not fld.isNumeric() or not adapters.may_be_vegetation(layer, i, pk):
                continue
            it = QListWidgetItem(fld.name())
            it.setFlags(it.flags() | Qt.ItemIsUserCheckable)
            it.setCheckState(Qt.Checked if fld.name() in chosen else Qt.Unchecked)
            self.veg.addItem(it)

    def veg_fields(self):
        return [self.veg.item(i).text() for i in range(self.veg.count())
                if self.veg.item(i).checkState() == Qt.Checked]

    def _elev_kind_changed(self, *_):
        kind = self.elev_kind.currentData()
        self.elev.setFilters({"points": QgsMapLayerProxyModel.PointLayer,
                              "dem": QgsMapLayerProxyModel.RasterLayer,
                              "tin": QgsMapLayerProxyModel.PolygonLayer}[kind])
        self.zfield.setEnabled(kind == "points")
        self._elev_changed(self.elev.currentLayer())

    def _elev_changed(self, layer):
        if self.elev_kind.currentData() == "points" and layer is not None:
            self.zfield.setLayer(layer)
        else:
            self.zfield.setLayer(None)

    def texture_table(self):
        if self.tex_layer_radio.isChecked():
            return adapters.textures_from_value(self.tex_layer.currentLayer())
        return adapters.textures_from_file(self.tex_csv.filePath())

    def _update_preview(self, *_):
        self.preview.clear()
        try:
            table = self.texture_table()
        except adapters.InputProblem as exc:
            self.preview.setToolTip(str(exc))
            return
        self.preview.setToolTip(table.source)
        for veg, path in zip(table.vegetation, table.paths):
            pm = QPixmap(path)
            it = QListWidgetItem(veg)
            if pm.isNull():
                it.setText("%s (unreadable)" % veg)
            else:
                it.setIcon(QIcon(pm.scaled(64, 64, Qt.KeepAspectRatio, Qt.SmoothTransformation)))
            it.setToolTip(path)
            self.preview.addItem(it)

    # -- result ----------------------------------------------------------------------
    def params(self):
        return pipeline.RenderParams(
            width=self.width_.value(), height=self.height_.value(),
            method=self.method.currentData(), spp=self.spp.currentData(),
            sun_azimuth=self.sun_az.value(), sun_altitude=self.sun_alt.value(),
            exaggeration=self.exag.value(), shadows=self.shadows.isChecked(),
            outlines=self.outlines.isChecked(), scale=self.scale.currentData(),
            metres_per_repeat=self.mpr.value())

    def collect(self):
        """Copy the chosen layers into arrays (main thread); raises InputProblem.

        Returns
        -------
        dict
            ``inputs`` (SceneInputs), ``params`` (RenderParams), ``layer``,
            ``side_by_side``, ``write_back``.
        """
        layer = self.parcels.currentLayer()
        if layer is None:
            raise adapters.InputProblem(tr("choose a parcel layer"))
        parcels = adapters.parcels_from_layer(layer, self.veg_fields(),
                                              self.selected_only.isChecked())
        el = self.elev.currentLayer()
        if el is None:
            raise adapters.InputProblem(tr("choose an elevation layer"))
        kind = self.elev_kind.currentData()
        if kind == "points":
            elev = adapters.points_from_layer(el, self.zfield.currentField() or None)
        elif kind == "dem":
            elev = adapters.dem_from_raster(el)
        else:
            elev = adapters.tin_from_layer(el)
        table = self.texture_table()
        self.save()
        return {"inputs": pipeline.SceneInputs(parcels, [elev], table), "params": self.params(),
                "layer": layer, "layer_id": layer.id(), "layer_name": layer.name(),
                "side_by_side": self.side_by_side.isChecked(),
                "write_back": self.write_back.isChecked()}
