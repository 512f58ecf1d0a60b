"""Processing provider ``terrascene`` (algorithms selecttextures, render)."""
import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

ICON = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "icon.png")


class TerrasceneProvider(QgsProcessingProvider):
    """The ``terrascene`` provider.  Ids are never translated."""

    def loadAlgorithms(self):  # noqa: N802 - QGIS API
        from .alg_render import RenderAlgorithm
        from .alg_select import SelectTexturesAlgorithm
        self.addAlgorithm(SelectTexturesAlgorithm())
        self.addAlgorithm(RenderAlgorithm())
        from .alg_export import ExportAlgorithm
        self.addAlgorithm(ExportAlgorithm())

    def id(self):
        return "terrascene"

    def name(self):
        return "terrascene"

    def longName(self):  # noqa: N802
        return "terrascene: textured 3D views of parcels"

    def icon(self):
        return QIcon(ICON)
