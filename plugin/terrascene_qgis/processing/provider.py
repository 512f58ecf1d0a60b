"""Processing provider ``terrascene`` (algorithms selecttextures, render, tin, flatten, animation, export, compare)."""
import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

ICON = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "icon.png")


class TerrasceneProvider(QgsProcessingProvider):
    """The ``terrascene`` provider.  Ids are never translated."""

    def loadAlgorithms(self):  # noqa: N802 - QGIS API
        from .alg_render import RenderAlgorithm
        from .alg_select import SelectTexturesAlgorithm
        from .alg_tin import FlattenAlgorithm, TinAlgorithm
        self.addAlgorithm(SelectTexturesAlgorithm())
        self.addAlgorithm(RenderAlgorithm())
        self.addAlgorithm(TinAlgorithm())
        self.addAlgorithm(FlattenAlgorithm())
        from .alg_animation import AnimationAlgorithm
        self.addAlgorithm(AnimationAlgorithm())
        from .alg_export import ExportAlgorithm
        self.addAlgorithm(ExportAlgorithm())
        from .alg_compare import CompareAlgorithm
        self.addAlgorithm(CompareAlgorithm())

    def id(self):
        return "terrascene"

    def name(self):
        return "terrascene"

    def longName(self):  # noqa: N802
        return "terrascene: textured 3D views of parcels"

    def icon(self):
        return QIcon(ICON)
