"""terrascene: Python bindings of the terrascene C core (ctypes + numpy).

Textured 3D scenes of farmland: parcels (WKB + vegetation areas), elevation
points, a texture table -> constrained TIN -> texture coordinates by surface
flattening or projection -> CPU ray-cast render into numpy buffers.

Examples
--------
>>> import terrascene
>>> terrascene.errstr(0)
'success'

The shared library is found next to this package, else through the
``TERRASCENE_LIBRARY`` environment variable, else in the source tree's
``build/``, else in the installed location.  Each Python thread gets its own
core context; errors raise :class:`TerrasceneError` subclasses carrying the
core's message.
"""
from ._lib import (TRS_FID_MISS, TRS_FID_OUTSIDE, TRS_MAP_FLATTEN, TRS_MAP_PROJECTION,
                   CancelledError, CRSError, FileError, InputError, InternalError,
                   LibraryNotFoundError, MisuseError, NoMemoryError, NotAvailableError,
                   NumericError, TerrasceneError, has)
from ._lib import ERRORS as _ERRORS
from ._scene import (Animation, Camera, Comparison, Distortion, FlattenOptions, RenderOptions, RenderResult,
                     RenderStats, Scene, SceneInfo, TinOptions, TinView, UVView, View,
                     debug_fail_alloc_after, errstr, geodesic, mesh_distortion, mesh_flatten,
                     read_texture_table, texture_table_from_rows, write_field, write_geotiff,
                     write_image, stretch_colour, stretch_scale, read_image,
                     synthetic_names, synthetic_surface, fit_similarity, compare_texture,
                     set_mem_budget, set_threads, snr_rms, take_warnings, version)

__version__ = "0.1.0"

#: status code -> exception class
ERRORS = dict(_ERRORS)


def library_path():
    """Path of the loaded shared library."""
    from ._lib import lib
    return lib().path


__all__ = [
    "Scene", "Camera", "RenderOptions", "FlattenOptions", "TinOptions", "RenderResult",
    "RenderStats", "SceneInfo", "Distortion", "TinView", "UVView", "View",
    "TerrasceneError", "MisuseError", "InputError", "NumericError", "FileError", "CRSError",
    "NoMemoryError", "CancelledError", "InternalError", "NotAvailableError",
    "LibraryNotFoundError", "ERRORS", "TRS_FID_MISS", "TRS_FID_OUTSIDE", "TRS_MAP_FLATTEN",
    "TRS_MAP_PROJECTION", "has", "version", "errstr", "set_threads", "set_mem_budget",
    "take_warnings", "debug_fail_alloc_after", "geodesic", "mesh_flatten", "mesh_distortion",
    "snr_rms", "library_path", "read_texture_table", "texture_table_from_rows", "write_field",
    "write_image", "write_geotiff", "Animation", "Comparison", "stretch_colour", "stretch_scale", "read_image",
    "synthetic_names", "synthetic_surface", "fit_similarity", "compare_texture",
]
