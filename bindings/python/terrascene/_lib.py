"""The one module that talks to libterrascene (private).

It finds and loads the shared library, declares the ctypes layout of every
public struct and the argument/return types of EVERY function of
``core/include/terrascene.h``, turns status codes into exceptions, and keeps
one ``trs_ctx`` per Python thread.  No other module calls the library.

Library search order
--------------------
1. next to the package: ``terrascene/libterrascene.so.0`` (the plugin zip puts
   it there), then the package's parent folder;
2. the file named by the environment variable ``TERRASCENE_LIBRARY``;
3. the source tree's ``build/libterrascene.so.0`` (when the package is used
   from ``bindings/python`` of a built checkout);
4. the installed location: the dynamic loader's search path (ldconfig cache,
   ``LD_LIBRARY_PATH``), then ``/usr/local/lib`` and ``/usr/lib``.

Image reading and writing are in the library's image module
``libterrascene_image.so.0`` (OpenImageIO), which the library itself loads
from beside its own file on the first image use (then from its install
folder): a copy of ``libterrascene.so.0`` needs the module next to it.

Functions are looked up lazily: declaring a function that the loaded library
does not export yet does not break ``import terrascene``; calling it raises
:class:`NotAvailableError` (a :class:`TerrasceneError`).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import threading
from ctypes import (CFUNCTYPE, POINTER, Structure, c_char, c_char_p, c_double, c_float, c_int,
                    c_int32, c_int64, c_long, c_size_t, c_uint, c_uint8, c_uint64, c_void_p)

__all__ = ["lib", "has", "check", "context", "TerrasceneError"]

_log = logging.getLogger("terrascene")

SONAME = "libterrascene.so.0"

# ---------------------------------------------------------------------------
# status codes (core/include/terrascene.h, TRS_STATUS_TABLE)
# ---------------------------------------------------------------------------
TRS_OK = 0
TRS_ERR_MISUSE = 1
TRS_ERR_INPUT = 2
TRS_ERR_NUMERIC = 3
TRS_ERR_IO = 4
TRS_ERR_CRS = 5
TRS_ERR_NOMEM = 6
TRS_ERR_CANCELLED = 7
TRS_ERR_INTERNAL = 8

STATUS_NAMES = {
    TRS_OK: "TRS_OK", TRS_ERR_MISUSE: "TRS_ERR_MISUSE", TRS_ERR_INPUT: "TRS_ERR_INPUT",
    TRS_ERR_NUMERIC: "TRS_ERR_NUMERIC", TRS_ERR_IO: "TRS_ERR_IO", TRS_ERR_CRS: "TRS_ERR_CRS",
    TRS_ERR_NOMEM: "TRS_ERR_NOMEM", TRS_ERR_CANCELLED: "TRS_ERR_CANCELLED",
    TRS_ERR_INTERNAL: "TRS_ERR_INTERNAL",
}

TRS_FID_MISS = -1
TRS_FID_OUTSIDE = -2

TRS_MAP_FLATTEN = 0
TRS_MAP_PROJECTION = 1
TRS_SCALE_FIT = 0
TRS_SCALE_METRIC = 1
TRS_FILTER_BOX = 0
TRS_FILTER_TENT = 1
TRS_SHADE_TEXTURE = 0
TRS_SHADE_UNLIT = 1
TRS_SHADE_STRETCH = 2


# ---------------------------------------------------------------------------
# exceptions: a base class and one subclass per status code
# ---------------------------------------------------------------------------
class TerrasceneError(Exception):
    """A terrascene call failed.

    Attributes
    ----------
    status : int or None
        The ``TRS_ERR_*`` code (None for :class:`NotAvailableError`).
    message : str
        The context's detail (``trs_ctx_errmsg``): names the feature id,
        field or file; falls back to ``trs_errstr(status)``.
    function : str
        The C function that failed.
    """

    status = None

    def __init__(self, message, status=None, function=""):
        super().__init__(message)
        self.message = message
        if status is not None:
            self.status = status
        self.function = function


class MisuseError(TerrasceneError, ValueError):
    """TRS_ERR_MISUSE: API misuse (NULL handle, bad count, stride or option)."""
    status = TRS_ERR_MISUSE


class InputError(TerrasceneError, ValueError):
    """TRS_ERR_INPUT: bad input data (geometry, field or value)."""
    status = TRS_ERR_INPUT


class NumericError(TerrasceneError, ArithmeticError):
    """TRS_ERR_NUMERIC: a numerical method failed."""
    status = TRS_ERR_NUMERIC


class FileError(TerrasceneError):
    """TRS_ERR_IO: file or format error (texture images included)."""
    status = TRS_ERR_IO


class CRSError(TerrasceneError):
    """TRS_ERR_CRS: coordinate reference system error."""
    status = TRS_ERR_CRS


class NoMemoryError(TerrasceneError, MemoryError):
    """TRS_ERR_NOMEM: out of memory."""
    status = TRS_ERR_NOMEM


class CancelledError(TerrasceneError):
    """TRS_ERR_CANCELLED: the progress callback asked to stop."""
    status = TRS_ERR_CANCELLED


class InternalError(TerrasceneError):
    """TRS_ERR_INTERNAL: a bug in terrascene."""
    status = TRS_ERR_INTERNAL


class NotAvailableError(TerrasceneError, NotImplementedError):
    """The loaded library does not export this function (yet)."""


class LibraryNotFoundError(TerrasceneError, ImportError):
    """libterrascene.so.0 could not be found or loaded."""


ERRORS = {
    TRS_ERR_MISUSE: MisuseError, TRS_ERR_INPUT: InputError, TRS_ERR_NUMERIC: NumericError,
    TRS_ERR_IO: FileError, TRS_ERR_CRS: CRSError, TRS_ERR_NOMEM: NoMemoryError,
    TRS_ERR_CANCELLED: CancelledError, TRS_ERR_INTERNAL: InternalError,
}

# ---------------------------------------------------------------------------
# callback types
# ---------------------------------------------------------------------------
#: int (*trs_progress_fn)(double fraction, const char *stage, void *user)
PROGRESS_FN = CFUNCTYPE(c_int, c_double, c_char_p, c_void_p)
#: void (*trs_log_fn)(const char *message, void *user)
LOG_FN = CFUNCTYPE(None, c_char_p, c_void_p)

# Trailing bytes after each struct: the C side may append fields to a struct
# (the header allows it); a larger Python allocation keeps _init and the
# getters from writing past the end until the declaration catches up.
_SLACK = ("_reserved", c_uint8 * 256)


# ---------------------------------------------------------------------------
# structs (field order and types exactly as in terrascene.h)
# ---------------------------------------------------------------------------
class trs_scene_opts(Structure):
    _fields_ = [("working_crs", c_char_p), ("assume_crs", c_char_p), ("z_scale", c_double),
                _SLACK]


class trs_scene_info(Structure):
    _fields_ = [("parcels", c_size_t), ("parts", c_size_t), ("points", c_size_t),
                ("textures", c_size_t), ("vegetation_fields", c_size_t), ("crs", c_char_p),
                ("extent", c_double * 4), ("origin", c_double * 3),
                ("tin_vertices", c_size_t), ("tin_triangles", c_size_t), _SLACK]


class trs_source_info(Structure):
    _fields_ = [("path", c_char * 1024), ("layer", c_char * 256), ("driver", c_char * 64),
                ("crs", c_char * 1024), ("kind", c_char_p), ("items", c_size_t), _SLACK]


class trs_crs_report(Structure):
    _fields_ = [("crs", c_char_p), ("choice", c_int), ("choice_name", c_char_p),
                ("parcels_crs", c_char_p), ("reason", c_char_p), ("scale_factor", c_double),
                ("parcels_scale_factor", c_double), ("max_scale_error", c_double),
                ("centre_lonlat", c_double * 2), _SLACK]


class trs_select_opts(Structure):
    _fields_ = [("unused_type", c_char_p), ("check_images", c_int), _SLACK]


class trs_tin_opts(Structure):
    _fields_ = [("snap_tolerance", c_double), ("max_edge", c_double), ("min_angle", c_double),
                ("use_parcel_z", c_int), ("dem_tolerance", c_double),
                ("mix", c_int), _SLACK]  # mix: TRS_MIX_DOMINANT 0 / TRS_MIX_STRIPS 1 (tinmix)


class trs_tin_view(Structure):
    _fields_ = [("vertices", c_size_t), ("xyz", POINTER(c_double)), ("origin", c_double * 3),
                ("triangles", c_size_t), ("tris", POINTER(c_int32)),
                ("tri_fid", POINTER(c_int64)), ("tri_parcel", POINTER(c_int32)),
                ("parcels", c_size_t), ("parcel_tri_start", POINTER(c_size_t)),
                ("tri_veg", POINTER(c_int32)), _SLACK]  # tri_veg: mixed-crop strips (tinmix)


class trs_geodesic_opts(Structure):
    _fields_ = [("solver", c_int), ("subdivide", c_int), _SLACK]  # tinmix: trs_geodesic_ex


class trs_flatten_opts(Structure):
    _fields_ = [("method", c_int), ("scale", c_int), ("metres_per_repeat", c_double),
                ("refine", c_int), ("azimuth", POINTER(c_double)), ("landmarks", c_size_t),
                _SLACK]


class trs_uv_view(Structure):
    _fields_ = [("triangles", c_size_t), ("uv", POINTER(c_double)),
                ("tri_component", POINTER(c_int32)), _SLACK]


class trs_distortion(Structure):
    _fields_ = [("l2_stretch", c_double), ("linf_stretch", c_double),
                ("angle_distortion", c_double), ("area_distortion", c_double),
                ("surface_area", c_double), ("flipped", c_size_t), ("mirrored", c_size_t),
                ("triangles", c_size_t), _SLACK]


class trs_run_opts(Structure):
    _fields_ = [("select", c_int), ("select_opts", POINTER(trs_select_opts)),
                ("tin_opts", POINTER(trs_tin_opts)), ("flatten_opts", POINTER(trs_flatten_opts)),
                ("methods", c_uint), ("prepare", c_int), _SLACK]


class trs_scene_save_opts(Structure):
    # scene files (scene engineer's block)
    _fields_ = [("ninputs", c_size_t), ("inputs", POINTER(c_char_p)),
                ("input_roles", POINTER(c_char_p)), ("settings", c_char_p), _SLACK]


class trs_scene_load_opts(Structure):
    _fields_ = [("check", c_int), ("methods", c_uint), _SLACK]


class trs_flatten_part(Structure):
    # read as an array the library owns: exact layout, no slack
    _fields_ = [("iterations", c_int), ("converged", c_int), ("energy", c_double),
                ("energy_start", c_double), ("start", c_int), ("guard", c_int),
                ("triangles", c_size_t)]


class trs_camera(Structure):
    _fields_ = [("pos", c_double * 3), ("look", c_double * 3), ("up", c_double * 3),
                ("vfov", c_double), ("ortho", c_int), ("ortho_extent", c_double * 4), _SLACK]


class trs_view(Structure):
    _fields_ = [("azimuth", c_double), ("tilt", c_double), ("distance", c_double),
                ("target", c_double * 3), ("vfov", c_double), ("zoom", c_double),
                ("has_pos", c_int), ("pos", c_double * 3), ("look", c_double * 3),
                ("up", c_double * 3), ("ortho", c_int), ("ortho_extent", c_double * 4), _SLACK]


class trs_render_opts(Structure):
    _fields_ = [("width", c_int), ("height", c_int), ("spp", c_int), ("filter", c_int),
                ("method", c_int), ("shade", c_int), ("sun_azimuth", c_double),
                ("sun_altitude", c_double), ("ambient", c_double), ("shadows", c_int),
                ("smooth_normals", c_int), ("exaggeration", c_double), ("haze", c_double),
                ("outlines", c_int), ("outline_width", c_double), ("sky_top", c_uint8 * 3),
                ("sky_horizon", c_uint8 * 3), ("preview", c_int), ("stretch_max", c_double),
                ("composite_sky", c_int), ("window", c_int * 4), _SLACK]


class trs_render_buffers(Structure):
    _fields_ = [("rgba", POINTER(c_uint8)), ("rgba_stride", c_size_t),
                ("depth", POINTER(c_float)), ("fid", POINTER(c_int64)),
                ("tri", POINTER(c_int32)), _SLACK]


class trs_render_stats(Structure):
    _fields_ = [("build_ms", c_double), ("render_ms", c_double), ("rays", c_uint64),
                ("shadow_rays", c_uint64), ("threads", c_int), ("triangles", c_size_t),
                _SLACK]


# ---- comparison (issue 14; api_compare.c) ----------------------------------
# embedded in other structs: exact layouts (no slack); the outer ones get it
_DISTORTION_FIELDS = [f for f in trs_distortion._fields_ if not f[0].startswith("_")]


class _trs_distortion_exact(Structure):
    _fields_ = _DISTORTION_FIELDS


class trs_compare_opts(Structure):
    _fields_ = [("tie_tolerance", c_double), ("steep_margin_deg", c_double), _SLACK]


class trs_compare_parcel(Structure):
    _fields_ = [("fid", c_int64), ("method", _trs_distortion_exact * 2),
                ("mean_slope_deg", c_double), ("max_slope_deg", c_double),
                ("surface_area", c_double), ("vertices", c_size_t), ("triangles", c_size_t),
                ("steep_triangles", c_size_t), ("steep_area", c_double), ("artefact", c_int),
                ("l2_winner", c_int), ("linf_winner", c_int), _SLACK]


class trs_compare_tally(Structure):
    _fields_ = [("flatten", c_size_t), ("projection", c_size_t), ("ties", c_size_t)]


class trs_compare_figures(Structure):
    _fields_ = [("total", _trs_distortion_exact), ("median_l2", c_double),
                ("median_linf", c_double), ("area_mean_l2", c_double)]


class trs_compare_summary(Structure):
    _fields_ = [("parcels", c_size_t), ("artefact_parcels", c_size_t),
                ("source_max_slope_deg", c_double), ("all", trs_compare_figures * 2),
                ("clean", trs_compare_figures * 2), ("artefact", trs_compare_figures * 2),
                ("l2_clean", trs_compare_tally), ("linf_clean", trs_compare_tally),
                ("l2_all", trs_compare_tally), ("linf_all", trs_compare_tally),
                ("l2_verdict", c_int), ("linf_verdict", c_int), _SLACK]


class trs_synth_surface(Structure):
    _fields_ = [("name", c_char_p), ("description", c_char_p), ("nv", c_size_t),
                ("nt", c_size_t), ("xyz", POINTER(c_double)), ("tri", POINTER(c_int32)),
                ("uv_exact", POINTER(c_double)), _SLACK]


class _trs_camera_exact(Structure):
    _fields_ = [f for f in trs_camera._fields_ if not f[0].startswith("_")]


class trs_snr_view(Structure):
    _fields_ = [("width", c_int), ("height", c_int), ("spp", c_int),
                ("camera", _trs_camera_exact), ("texture", POINTER(c_uint8)), ("tex_w", c_int),
                ("tex_h", c_int), ("texture_name", c_char_p), _SLACK]


class trs_snr_pool(Structure):
    _fields_ = [("parcels", c_size_t), ("pixels", c_size_t), ("snr", c_double * 2),
                ("identical", c_int * 2), ("ref_beaten", c_size_t * 2),
                ("steep_quarter", c_size_t), ("steep_quarter_min_slope_deg", c_double),
                ("snr_steep", c_double * 2), ("steep_identical", c_int * 2), _SLACK]


TRS_COMPARE_REF_REFINE = 200
TRS_COMPARE_TEXTURE_SIDE = 512
TRS_WIN_TIE, TRS_WIN_FLATTEN, TRS_WIN_PROJECTION, TRS_WIN_MIXED = 0, 1, 2, 3
TRS_STRETCH_STOPS = 7


# ---- export (trs_scene_export; engineer "export") ----
class trs_export_format_info(Structure):
    # filled by the library from its static table: exact layout, no slack
    _fields_ = [("format", c_int), ("name", c_char_p), ("extension", c_char_p),
                ("description", c_char_p)]


class trs_export_opts(Structure):
    _fields_ = [("format", c_int), ("method", c_int), ("both_mappings", c_int),
                ("exaggeration", c_double), ("outside", c_int), ("copy_textures", c_int),
                ("producer", c_char_p), ("comment", c_char_p), ("web_assets", c_char_p),
                ("camera_aspect", c_double), _SLACK]


#: struct name in terrascene.h -> ctypes class (tests compare the fields)
STRUCTS = {cls.__name__: cls for cls in (
    trs_scene_opts, trs_scene_info, trs_crs_report, trs_source_info, trs_select_opts, trs_tin_opts,
    trs_tin_view, trs_flatten_opts, trs_uv_view, trs_distortion, trs_flatten_part, trs_run_opts,
    trs_camera, trs_view, trs_render_opts,
    trs_render_buffers, trs_render_stats,
    trs_compare_opts, trs_compare_parcel, trs_compare_tally, trs_compare_figures,
    trs_compare_summary, trs_synth_surface, trs_snr_view, trs_snr_pool,
    trs_export_format_info, trs_export_opts)}

# ---------------------------------------------------------------------------
# every foreign function: name -> (restype, argtypes)
# ---------------------------------------------------------------------------
_P = POINTER
c_ctx_p = c_void_p      # trs_ctx *
c_scene_p = c_void_p    # trs_scene *
_dptr = _P(c_double)
_i32ptr = _P(c_int32)

FUNCTIONS = {
    # errors, version
    "trs_errstr": (c_char_p, [c_int]),
    "trs_version": (c_char_p, []),
    # context
    "trs_ctx_create": (c_int, [_P(c_ctx_p)]),
    "trs_ctx_destroy": (None, [c_ctx_p]),
    "trs_ctx_errmsg": (c_char_p, [c_ctx_p]),
    "trs_ctx_set_threads": (c_int, [c_ctx_p, c_int]),
    "trs_ctx_set_mem_budget": (c_int, [c_ctx_p, c_size_t]),
    "trs_ctx_set_log": (c_int, [c_ctx_p, LOG_FN, c_void_p]),
    "trs_free": (None, [c_void_p]),
    "trs_alloc": (c_void_p, [c_size_t]),
    "trs_alloc_resize": (c_void_p, [c_void_p, c_size_t, c_size_t]),
    "trs_debug_fail_alloc_after": (c_long, [c_long]),
    # scene input
    "trs_scene_opts_init": (None, [_P(trs_scene_opts)]),
    "trs_scene_create": (c_int, [c_ctx_p, _P(trs_scene_opts), _P(c_scene_p)]),
    "trs_scene_destroy": (None, [c_scene_p]),
    "trs_scene_add_parcels_wkb": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t,
                                          _P(c_char_p), _P(c_size_t), _P(c_int64), c_size_t,
                                          _P(c_char_p), _dptr, c_size_t]),
    "trs_scene_add_parcels_wkb_progress": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t,
                                                   _P(c_char_p), _P(c_size_t), _P(c_int64),
                                                   c_size_t, _P(c_char_p), _dptr, c_size_t,
                                                   PROGRESS_FN, c_void_p]),
    "trs_scene_add_points": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t, _dptr, c_size_t]),
    "trs_scene_add_tin_triangles": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t, _dptr,
                                            c_size_t]),
    "trs_scene_add_dem": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t, c_size_t,
                                  _P(c_float), c_size_t, _dptr, c_double, c_size_t]),
    "trs_scene_set_textures": (c_int, [c_ctx_p, c_scene_p, c_size_t, _P(c_int64),
                                       _P(c_char_p), _P(c_char_p)]),
    "trs_scene_set_texture_rgba": (c_int, [c_ctx_p, c_scene_p, c_size_t, c_size_t, c_size_t,
                                           _P(c_uint8), c_size_t]),
    "trs_scene_get_info": (c_int, [c_ctx_p, c_scene_p, _P(trs_scene_info)]),
    "trs_scene_get_crs_report": (c_int, [c_ctx_p, c_scene_p, _P(trs_crs_report)]),
    # inputs and outputs by path (the library's file edge)
    "trs_scene_read_parcels": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_size_t, _P(c_char_p),
                                       _P(trs_source_info)]),
    "trs_scene_read_elevation": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_char_p,
                                         _P(trs_source_info)]),
    "trs_scene_read_textures": (c_int, [c_ctx_p, c_scene_p, c_char_p, _P(trs_source_info)]),
    "trs_texture_table_read": (c_int, [c_ctx_p, c_char_p, _P(c_void_p)]),
    "trs_texture_table_from_rows": (c_int, [c_ctx_p, c_char_p, c_size_t, _P(c_char_p),
                                            c_size_t, _P(c_char_p), c_char_p, _P(c_void_p)]),
    "trs_texture_table_destroy": (None, [c_void_p]),
    "trs_texture_table_count": (c_size_t, [c_void_p]),
    "trs_texture_table_row": (c_int, [c_ctx_p, c_void_p, c_size_t, _P(c_int64), _P(c_char_p),
                                      _P(c_char_p)]),
    "trs_layer_write_field": (c_int, [c_ctx_p, c_char_p, c_char_p, c_int, c_size_t,
                                      _P(c_int64), _P(c_char_p), _dptr, c_char_p, c_size_t,
                                      _P(c_int)]),
    "trs_output_begin": (c_int, [c_ctx_p, c_char_p, _P(c_void_p)]),
    "trs_output_tmp_path": (c_char_p, [c_void_p]),
    "trs_output_commit": (c_int, [c_ctx_p, c_void_p]),
    "trs_output_abort": (None, [c_void_p]),
    "trs_output_collides": (c_int, [c_ctx_p, c_char_p, c_char_p]),
    "trs_same_file": (c_int, [c_char_p, c_char_p]),
    "trs_image_write": (c_int, [c_ctx_p, c_char_p, c_int, c_int, c_int, _P(c_uint8), c_size_t]),
    "trs_image_write_geotiff": (c_int, [c_ctx_p, c_char_p, c_int, c_int, c_int, _P(c_uint8),
                                        c_size_t, _dptr, c_char_p]),
    "trs_scene_parcel_fid": (c_int, [c_ctx_p, c_scene_p, c_size_t, _P(c_int64)]),
    # selection
    "trs_select_opts_init": (None, [_P(trs_select_opts)]),
    "trs_scene_select_textures": (c_int, [c_ctx_p, c_scene_p, _P(trs_select_opts)]),
    "trs_scene_parcel_texture": (c_int, [c_ctx_p, c_scene_p, c_size_t, _P(c_size_t),
                                         _P(c_char_p)]),
    "trs_scene_texture_row": (c_int, [c_ctx_p, c_scene_p, c_size_t, _P(c_int64), _P(c_char_p),
                                      _P(c_char_p)]),
    # TIN
    "trs_tin_opts_init": (None, [_P(trs_tin_opts)]),
    "trs_scene_build_tin": (c_int, [c_ctx_p, c_scene_p, _P(trs_tin_opts), PROGRESS_FN,
                                    c_void_p]),
    "trs_scene_get_tin": (c_int, [c_ctx_p, c_scene_p, _P(trs_tin_view)]),
    "trs_scene_write_tin": (c_int, [c_ctx_p, c_scene_p, c_char_p]),
    "trs_scene_create_from_mesh": (c_int, [c_ctx_p, c_size_t, _dptr, c_size_t, _i32ptr, _dptr,
                                           _P(c_scene_p)]),
    # texture coordinates
    "trs_flatten_opts_init": (None, [_P(trs_flatten_opts)]),
    "trs_scene_flatten": (c_int, [c_ctx_p, c_scene_p, _P(trs_flatten_opts), PROGRESS_FN,
                                  c_void_p]),
    "trs_scene_get_uv": (c_int, [c_ctx_p, c_scene_p, c_int, _P(trs_uv_view)]),
    "trs_scene_get_distortion": (c_int, [c_ctx_p, c_scene_p, c_int, c_size_t,
                                         _P(trs_distortion)]),
    "trs_scene_get_flatten_parts": (c_int, [c_ctx_p, c_scene_p, c_int, c_size_t, _P(c_size_t),
                                            _P(_P(trs_flatten_part))]),
    "trs_geodesic": (c_int, [c_ctx_p, c_size_t, _dptr, c_size_t, _i32ptr, c_size_t, _i32ptr,
                             _dptr]),
    "trs_geodesic_opts_init": (None, [_P(trs_geodesic_opts)]),
    "trs_geodesic_ex": (c_int, [c_ctx_p, c_size_t, _dptr, c_size_t, _i32ptr, c_size_t, _i32ptr,
                                _P(trs_geodesic_opts), _dptr]),
    "trs_mesh_flatten": (c_int, [c_ctx_p, c_size_t, _dptr, c_size_t, _i32ptr,
                                 _P(trs_flatten_opts), _dptr]),
    "trs_mesh_distortion": (c_int, [c_ctx_p, c_size_t, _dptr, c_size_t, _i32ptr, _dptr,
                                    _P(trs_distortion)]),
    "trs_snr_rms": (c_int, [c_ctx_p, c_size_t, _dptr, _dptr, _P(c_uint8), _dptr]),
    # rendering
    "trs_camera_init": (None, [_P(trs_camera)]),
    "trs_camera_orbit": (c_int, [c_ctx_p, c_scene_p, _dptr, c_double, c_double, c_double,
                                 c_double, _P(trs_camera)]),
    "trs_camera_default": (c_int, [c_ctx_p, c_scene_p, c_double, _P(trs_camera)]),
    "trs_camera_frame": (c_int, [c_ctx_p, c_scene_p, c_double, c_double, c_double,
                                 _P(trs_camera)]),
    "trs_camera_ortho": (c_int, [c_ctx_p, c_scene_p, _dptr, _P(trs_camera)]),
    "trs_run_opts_init": (None, [_P(trs_run_opts)]),
    "trs_scene_run": (c_int, [c_ctx_p, c_scene_p, _P(trs_run_opts), PROGRESS_FN, c_void_p]),
    "trs_estimate_seconds": (c_double, [c_scene_p, _P(trs_run_opts), _P(trs_render_opts)]),
    # export (one format table)
    "trs_export_format_count": (c_size_t, []),
    "trs_export_format_get": (c_int, [c_size_t, _P(trs_export_format_info)]),
    "trs_export_format_from_path": (c_int, [c_char_p]),
    "trs_export_opts_init": (None, [_P(trs_export_opts)]),
    "trs_scene_export": (c_int, [c_ctx_p, c_scene_p, c_char_p, _P(trs_export_opts), PROGRESS_FN,
                                 c_void_p]),
    "trs_scene_read_parcel_numbers": (c_int, [c_ctx_p, c_scene_p, c_char_p, c_char_p, _dptr]),
    "trs_clock_seconds": (c_double, []),
    "trs_view_init": (None, [_P(trs_view)]),
    "trs_view_camera": (c_int, [c_ctx_p, c_scene_p, _P(trs_view), c_double, _P(trs_camera)]),
    "trs_view_from_camera": (c_int, [c_ctx_p, _P(trs_camera), _P(trs_view)]),
    "trs_render_opts_init": (None, [_P(trs_render_opts)]),
    "trs_scene_render": (c_int, [c_ctx_p, c_scene_p, _P(trs_camera), _P(trs_render_opts),
                                 _P(trs_render_buffers), _P(trs_render_stats), PROGRESS_FN,
                                 c_void_p]),
    "trs_scene_prepare_render": (c_int, [c_ctx_p, c_scene_p, c_int]),
    # comparison (issue 14; api_compare.c)
    "trs_compare_opts_init": (None, [_P(trs_compare_opts)]),
    "trs_compare_run": (c_int, [c_ctx_p, c_scene_p, _P(trs_compare_opts), _P(c_void_p)]),
    "trs_compare_destroy": (None, [c_void_p]),
    "trs_compare_get_summary": (c_int, [c_ctx_p, c_void_p, _P(trs_compare_summary)]),
    "trs_compare_parcel_count": (c_size_t, [c_void_p]),
    "trs_compare_get_parcel": (c_int, [c_ctx_p, c_void_p, c_size_t, _P(trs_compare_parcel)]),
    "trs_compare_triangle_l2": (_dptr, [c_void_p, c_int, _P(c_size_t)]),
    "trs_compare_triangle_steep": (_P(c_uint8), [c_void_p, _P(c_size_t)]),
    "trs_compare_snr": (c_int, [c_ctx_p, c_scene_p, _P(trs_snr_view), _dptr, c_size_t, _P(_dptr),
                                _dptr, _P(c_int), _P(c_size_t), _dptr, _P(c_size_t),
                                _P(_P(c_uint8))]),
    "trs_compare_align": (c_int, [c_ctx_p, c_scene_p, _dptr, c_size_t, _P(_dptr), _P(_dptr), _dptr,
                                  _P(c_size_t)]),
    "trs_compare_reference": (c_int, [c_ctx_p, c_scene_p, _P(trs_synth_surface), c_int,
                                      PROGRESS_FN, c_void_p, _dptr, _dptr, _dptr]),
    "trs_compare_snr_counts": (c_int, [c_void_p, c_size_t, _dptr]),
    "trs_compare_texture": (None, [_P(c_uint8)]),
    "trs_compare_steepest_parcel": (c_size_t, [c_void_p]),
    "trs_compare_snr_pool": (c_int, [c_ctx_p, c_void_p, _dptr, _dptr, _P(c_size_t), _dptr,
                                     _P(c_int), c_size_t, _P(trs_snr_pool)]),
    "trs_compare_parcel_camera": (c_int, [c_ctx_p, c_scene_p, c_size_t, c_int, c_int,
                                          _P(trs_camera), _P(c_int)]),
    "trs_alloc_array": (c_void_p, [c_size_t, c_size_t]),
    "trs_alloc_zero": (c_void_p, [c_size_t, c_size_t]),
    "trs_image_read": (c_int, [c_ctx_p, c_char_p, _P(c_int), _P(c_int), _P(_P(c_uint8))]),
    "trs_stretch_colour": (None, [c_double, _P(c_uint8)]),
    "trs_stretch_scale_stop": (c_double, [c_int, _P(c_uint8)]),
    "trs_stretch_invalid_colour": (None, [_P(c_uint8)]),
    "trs_synth_name": (c_char_p, [c_size_t]),
    "trs_synth_make": (c_int, [c_ctx_p, c_char_p, _P(trs_synth_surface)]),
    "trs_synth_free": (None, [_P(trs_synth_surface)]),
    "trs_fit_similarity": (c_int, [c_size_t, _dptr, _dptr, _dptr, _dptr]),
    "trs_apply_similarity": (None, [_dptr, c_size_t, _dptr, _dptr]),
    # scene files (build once, render many)
    "trs_scene_save_opts_init": (None, [_P(trs_scene_save_opts)]),
    "trs_scene_save": (c_int, [c_ctx_p, c_scene_p, c_char_p, _P(trs_scene_save_opts)]),
    "trs_scene_load_opts_init": (None, [_P(trs_scene_load_opts)]),
    "trs_scene_load": (c_int, [c_ctx_p, c_char_p, _P(trs_scene_load_opts), _P(c_scene_p)]),
    "trs_scene_prepare_render_opts": (c_int, [c_ctx_p, c_scene_p, _P(trs_render_opts)]),
    "trs_animation_begin": (c_int, [c_ctx_p, c_char_p, c_int, c_int, c_double, _P(c_void_p)]),
    "trs_animation_add_frame": (c_int, [c_ctx_p, c_void_p, c_int, _P(c_uint8), c_size_t]),
    "trs_animation_end": (c_int, [c_ctx_p, c_void_p]),
    "trs_animation_abort": (None, [c_void_p]),
    "trs_image_stream_begin": (c_int, [c_ctx_p, c_char_p, c_int, c_int, c_int, _P(c_void_p)]),
    "trs_image_stream_write": (c_int, [c_ctx_p, c_void_p, c_int, _P(c_uint8), c_size_t]),
    "trs_image_stream_end": (c_int, [c_ctx_p, c_void_p]),
    "trs_image_stream_abort": (None, [c_void_p]),
    # render block: the const render of a prepared scene
    "trs_scene_render_prepared": (c_int, [c_ctx_p, c_scene_p, _P(trs_camera), _P(trs_render_opts),
                                          _P(trs_render_buffers), _P(trs_render_stats), PROGRESS_FN,
                                          c_void_p]),
}


# ---------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------
def _candidates():
    here = os.path.dirname(os.path.abspath(__file__))
    yield os.path.join(here, SONAME)
    yield os.path.join(os.path.dirname(here), SONAME)
    env = os.environ.get("TERRASCENE_LIBRARY")
    if env:
        yield env
    # source tree: bindings/python/terrascene -> ../../../build
    yield os.path.normpath(os.path.join(here, "..", "..", "..", "build", SONAME))
    found = ctypes.util.find_library("terrascene")
    if found:
        yield found
    yield SONAME  # dynamic loader search path
    for d in ("/usr/local/lib", "/usr/lib", "/usr/lib/x86_64-linux-gnu"):
        yield os.path.join(d, SONAME)


def _load():
    tried = []
    for cand in _candidates():
        if os.sep in cand and not os.path.exists(cand):
            tried.append(cand + " (missing)")
            continue
        try:
            dll = ctypes.CDLL(cand)
        except OSError as exc:
            tried.append("%s (%s)" % (cand, exc))
            continue
        return dll, cand
    raise LibraryNotFoundError(
        "terrascene: cannot load %s; tried: %s.  Build it with `make`, or set "
        "TERRASCENE_LIBRARY to its path." % (SONAME, "; ".join(tried)))


class _Library:
    """The loaded library; attributes are the typed foreign functions.

    ``lib.trs_scene_render`` returns the ctypes function with argtypes and
    restype set, or raises :class:`NotAvailableError` when the library does
    not export it.
    """

    def __init__(self):
        self._dll, self.path = _load()
        self._funcs = {}
        # re-entrant: setting restype/argtypes below can run the garbage
        # collector, whose finalizers (a Scene's destroy) look functions up
        # here on the same thread; a plain Lock hung the process there
        self._lock = threading.RLock()

    def has(self, name):
        """True when the library exports the declared function ``name``."""
        try:
            self._get(name)
        except NotAvailableError:
            return False
        return True

    def _get(self, name):
        f = self._funcs.get(name)
        if f is not None:
            return f
        if name not in FUNCTIONS:
            raise AttributeError("terrascene: %s is not declared in _lib.FUNCTIONS" % name)
        with self._lock:
            try:
                f = getattr(self._dll, name)
            except AttributeError:
                raise NotAvailableError(
                    "%s is not available in %s (this build of the library does not "
                    "implement it yet)" % (name, self.path), None, name) from None
            f.restype, f.argtypes = FUNCTIONS[name][0], FUNCTIONS[name][1]
            self._funcs[name] = f
        return f

    def __getattr__(self, name):
        if name.startswith("trs_"):
            return self._get(name)
        raise AttributeError(name)

    def exported(self):
        """Names of the declared functions the library exports."""
        return sorted(n for n in FUNCTIONS if self.has(n))


_lib_instance = None
_lib_lock = threading.Lock()


def lib():
    """The process-wide :class:`_Library` (loaded on first use)."""
    global _lib_instance
    if _lib_instance is None:
        with _lib_lock:
            if _lib_instance is None:
                _lib_instance = _Library()
    return _lib_instance


def has(name):
    """True when the loaded library exports ``name`` (e.g. ``'trs_scene_render'``)."""
    try:
        return lib().has(name)
    except LibraryNotFoundError:
        return False


def errstr(status):
    """``trs_errstr``: the one-line meaning of a status code."""
    s = lib().trs_errstr(int(status))
    return s.decode("utf-8", "replace") if s else "unknown status"


def make_error(status, ctx_handle, function):
    """Exception for ``status`` with the context's detail message."""
    msg = ""
    if ctx_handle:
        raw = lib().trs_ctx_errmsg(ctx_handle)
        msg = raw.decode("utf-8", "replace") if raw else ""
    if not msg:
        msg = "%s: %s" % (function, errstr(status))
    cls = ERRORS.get(status, TerrasceneError)
    return cls(msg, status, function)


# ---------------------------------------------------------------------------
# per-thread context
# ---------------------------------------------------------------------------
class Context:
    """One ``trs_ctx`` (owned).  Use :func:`context` for the thread's own.

    Warnings from the core go to the ``terrascene`` logger and are kept in
    :attr:`warnings` (the latest 1000) until :meth:`take_warnings`.
    """

    def __init__(self):
        self._lib = lib()
        h = c_void_p()
        st = self._lib.trs_ctx_create(ctypes.byref(h))
        if st != TRS_OK:
            raise make_error(st, None, "trs_ctx_create")
        self.handle = h
        self.warnings = []
        self._log_cb = LOG_FN(self._on_log)   # keep a reference while ctx lives
        self._lib.trs_ctx_set_log(self.handle, self._log_cb, None)

    def _on_log(self, message, _user):
        try:
            text = message.decode("utf-8", "replace") if message else ""
            if len(self.warnings) >= 1000:
                del self.warnings[0]
            self.warnings.append(text)
            _log.warning("%s", text)
        except BaseException:  # never let an exception reach C
            pass

    def take_warnings(self):
        """Return and clear the warnings collected so far."""
        w, self.warnings = self.warnings, []
        return w

    def close(self):
        h, self.handle = getattr(self, "handle", None), None
        if h:
            try:
                self._lib.trs_ctx_destroy(h)
            except Exception:  # interpreter shutdown
                pass

    def __del__(self):
        self.close()


_tls = threading.local()


def context():
    """The calling thread's :class:`Context`, created on first use."""
    ctx = getattr(_tls, "ctx", None)
    if ctx is None or ctx.handle is None:
        ctx = Context()
        _tls.ctx = ctx
    return ctx


def call(name, *args):
    """Call ``name(ctx, *args)`` on the thread's context; raise on failure."""
    ctx = context()
    f = lib()._get(name)
    st = f(ctx.handle, *args)
    if st != TRS_OK:
        raise make_error(st, ctx.handle, name)
    return st


# ---------------------------------------------------------------------------
# progress callbacks
# ---------------------------------------------------------------------------
class Progress:
    """Wrap a Python progress callable as a ``trs_progress_fn``.

    ``callback(fraction, stage)`` returns True/None to go on and False (or
    0) to cancel.  Safe to use from a worker thread: ctypes takes the GIL for
    the call.  An exception raised by the callback never reaches C: it is
    stored, the core is told to cancel (0) and :meth:`reraise` raises it
    after the call.  The instance keeps the ctypes thunk alive for as long
    as it exists; hold it across the foreign call.
    """

    def __init__(self, callback):
        self.callback = callback
        self.error = None
        self.cancelled = False
        self.fn = PROGRESS_FN(self._thunk) if callback is not None else PROGRESS_FN()

    def _thunk(self, fraction, stage, _user):
        try:
            r = self.callback(float(fraction), stage.decode("utf-8", "replace") if stage else "")
            if r is None or r:
                return 1
            self.cancelled = True
            return 0
        except BaseException as exc:  # noqa: B902 - nothing may escape into C
            if self.error is None:
                self.error = exc
            self.cancelled = True
            return 0

    def call(self, name, *args):
        """Call ``name(ctx, *args, fn, NULL)``; re-raise a callback error."""
        try:
            return call(name, *args, self.fn, None)
        except CancelledError as exc:
            if self.error is not None:
                raise exc from self.error
            raise
