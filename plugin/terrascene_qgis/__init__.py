"""terrascene QGIS plugin: textured 3D views of farmland parcels.

QGIS calls :func:`classFactory`; everything heavy is imported lazily from
there (the bindings and the shared library load on first use).
"""


def classFactory(iface):  # noqa: N802 - QGIS API name
    """Return the plugin instance (``iface`` is None under qgis_process)."""
    from .plugin import TerrascenePlugin
    return TerrascenePlugin(iface)
