"""Scene, option structs and free functions over the core (see _lib.py).

Arrays go in as numpy arrays (converted to the dtype the core takes only
when they are not already; strided rows pass as they are) and come out as
numpy views of the core's memory or of buffers the caller owns.
"""
from __future__ import annotations

import ctypes
import math
import os
from ctypes import POINTER, byref, c_char_p, c_double, c_float, c_int32, c_int64, c_size_t, c_uint8

import numpy as np

from . import _lib
from ._lib import (TRS_MAP_FLATTEN, TRS_MAP_PROJECTION, TRS_SCALE_FIT, TRS_SCALE_METRIC,
                   MisuseError, Progress, call, lib)

METHODS = {"flatten": TRS_MAP_FLATTEN, "projection": TRS_MAP_PROJECTION}
SCALES = {"fit": TRS_SCALE_FIT, "metric": TRS_SCALE_METRIC, "metres": TRS_SCALE_METRIC}
FILTERS = {"box": _lib.TRS_FILTER_BOX, "tent": _lib.TRS_FILTER_TENT}
SHADES = {"texture": _lib.TRS_SHADE_TEXTURE, "unlit": _lib.TRS_SHADE_UNLIT,
          "stretch": _lib.TRS_SHADE_STRETCH}


def _enum(value, table, what):
    if isinstance(value, str):
        try:
            return table[value.lower()]
        except KeyError:
            raise ValueError("unknown %s %r (expected one of %s)"
                             % (what, value, ", ".join(sorted(table)))) from None
    return int(value)


def _enc(s):
    if s is None:
        return None
    if isinstance(s, bytes):
        return s
    return str(s).encode("utf-8")


def _dec(b):
    return b.decode("utf-8", "replace") if b else ""


def _ptr(arr, ctype):
    return arr.ctypes.data_as(POINTER(ctype))


def _rows(a, dtype, ncols, name):
    """2-D array of ``dtype`` with >= ncols columns, contiguous within a row.

    Returns (array, row_stride_bytes).  No copy when ``a`` already fits
    (a view such as ``pts[:, :3]`` of an (n, 4) array passes as it is).
    """
    arr = np.asarray(a)
    if arr.dtype != dtype:
        arr = arr.astype(dtype)
    if arr.ndim == 1 and ncols > 0 and arr.size % ncols == 0 and arr.size:
        arr = arr.reshape(-1, ncols)
    if arr.ndim != 2 or arr.shape[1] < ncols:
        raise ValueError("%s: expected an (n, %d) array, got shape %s" % (name, ncols, arr.shape))
    item = arr.dtype.itemsize
    if arr.shape[0] > 0 and (arr.strides[1] != item or arr.strides[0] < ncols * item):
        arr = np.ascontiguousarray(arr)
    stride = arr.strides[0] if arr.shape[0] > 1 else ncols * item
    return arr, stride


def _vec(a, dtype, n, name):
    arr = np.ascontiguousarray(a, dtype=dtype)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        raise ValueError("%s: expected %s values, got shape %s"
                         % (name, n if n is not None else "a 1-D array of", arr.shape))
    return arr


# ---------------------------------------------------------------------------
# option / value structs: ctypes structs whose constructor fills the defaults
# ---------------------------------------------------------------------------
class _Struct:
    _init = None
    _enums = {}

    def _setup(self, kwargs):
        lib()._get(self._init)(byref(self))
        for k, v in kwargs.items():
            self._set(k, v)

    def _set(self, k, v):
        if k.startswith("_") or k not in [f[0] for f in self._fields_]:
            raise TypeError("%s has no field %r" % (type(self).__name__, k))
        if k in self._enums:
            v = _enum(v, self._enums[k][0], self._enums[k][1])
        cur = getattr(self, k)
        if isinstance(cur, ctypes.Array):
            vals = list(v)
            if len(vals) != len(cur):
                raise ValueError("%s.%s takes %d values" % (type(self).__name__, k, len(cur)))
            for i, x in enumerate(vals):
                cur[i] = x
        else:
            setattr(self, k, v)

    def as_dict(self):
        d = {}
        for name, _t in self._fields_:
            if name.startswith("_"):
                continue
            v = getattr(self, name)
            if isinstance(v, ctypes.Array):
                v = tuple(v)
            elif isinstance(v, bytes):
                v = v.decode("utf-8", "replace")
            d[name] = v
        return d

    def replace(self, **kwargs):
        """A copy with some fields changed."""
        c = type(self).__new__(type(self))
        ctypes.memmove(byref(c), byref(self), ctypes.sizeof(self))
        for k, v in kwargs.items():
            c._set(k, v)
        return c

    def __repr__(self):
        return "%s(%s)" % (type(self).__name__,
                           ", ".join("%s=%r" % kv for kv in self.as_dict().items()))


class Camera(_lib.trs_camera, _Struct):
    """A camera (``trs_camera``), working-CRS coordinates.

    Parameters
    ----------
    **fields
        ``pos``, ``look``, ``up`` (3 floats each), ``vfov`` (degrees),
        ``ortho`` (int), ``ortho_extent`` (xmin, ymin, xmax, ymax).  The
        rest keep the defaults of ``trs_camera_init``.

    Examples
    --------
    >>> cam = Camera(pos=(0, -100, 50), look=(0, 0, 0), vfov=40)
    >>> tuple(cam.up)
    (0.0, 0.0, 1.0)
    """
    _init = "trs_camera_init"

    def __init__(self, **fields):
        super().__init__()
        self._setup(fields)


class View(_lib.trs_view, _Struct):
    """A view request (``trs_view``): what a user asks of the camera; unset
    fields are NaN and the library's policy fills them (``Scene.view_camera``).

    Parameters
    ----------
    **fields
        ``azimuth``, ``tilt``, ``distance``, ``vfov`` (degrees / metres),
        ``target`` (3 floats), ``zoom`` (distance factor, default 1),
        ``pos`` / ``look`` / ``up`` (giving ``pos`` sets ``has_pos``),
        ``ortho``, ``ortho_extent``.

    Examples
    --------
    >>> v = View(azimuth=90)
    >>> (v.azimuth, math.isnan(v.tilt), v.zoom)
    (90.0, True, 1.0)
    """
    _init = "trs_view_init"

    def __init__(self, **fields):
        super().__init__()
        if "pos" in fields and "has_pos" not in fields:
            fields["has_pos"] = 1
        self._setup(fields)

    def is_set(self, name):
        """True when field ``name`` was asked (not NaN)."""
        v = getattr(self, name)
        if isinstance(v, ctypes.Array):
            return not any(math.isnan(x) for x in v)
        return not (isinstance(v, float) and math.isnan(v))


class RenderOptions(_lib.trs_render_opts, _Struct):
    """Render options (``trs_render_opts``), defaults from the core.

    Enumerated fields take names: ``method`` ('flatten' | 'projection'),
    ``filter`` ('box' | 'tent'), ``shade`` ('texture' | 'unlit' |
    'stretch').

    Examples
    --------
    >>> o = RenderOptions(width=320, height=200, method="projection", preview=1)
    >>> (o.width, o.height, o.method)
    (320, 200, 1)
    """
    _init = "trs_render_opts_init"
    _enums = {"method": (METHODS, "mapping method"), "filter": (FILTERS, "filter"),
              "shade": (SHADES, "shade mode")}

    def __init__(self, **fields):
        super().__init__()
        self._setup(fields)


class FlattenOptions(_lib.trs_flatten_opts, _Struct):
    """Flattening options (``trs_flatten_opts``); ``azimuth`` is set by
    :meth:`Scene.flatten`/:func:`mesh_flatten` from an array."""
    _init = "trs_flatten_opts_init"
    _enums = {"method": (METHODS, "mapping method"), "scale": (SCALES, "texture scale")}

    def __init__(self, **fields):
        super().__init__()
        self._setup(fields)


class TinOptions(_lib.trs_tin_opts, _Struct):
    """TIN options (``trs_tin_opts``)."""
    _init = "trs_tin_opts_init"

    def __init__(self, **fields):
        super().__init__()
        self._setup(fields)


def _fields_only(struct):
    d = {}
    for name, _t in struct._fields_:
        if not name.startswith("_"):
            v = getattr(struct, name)
            d[name] = tuple(v) if isinstance(v, ctypes.Array) else v
    return d


class SceneInfo:
    """Summary of a scene (``trs_scene_info``), plain Python values."""

    def __init__(self, s):
        d = _fields_only(s)
        d["crs"] = _dec(s.crs)
        self.__dict__.update(d)

    def as_dict(self):
        return dict(self.__dict__)

    def __repr__(self):
        return "SceneInfo(%s)" % ", ".join("%s=%r" % kv for kv in self.__dict__.items())


class Distortion(SceneInfo):
    """Distortion figures (``trs_distortion``)."""

    def __init__(self, s):  # noqa: D401 - no strings in this struct
        self.__dict__.update(_fields_only(s))

    def __repr__(self):
        return "Distortion(%s)" % ", ".join("%s=%r" % kv for kv in self.__dict__.items())


class RenderStats(Distortion):
    """Render statistics (``trs_render_stats``)."""

    def __repr__(self):
        return "RenderStats(%s)" % ", ".join("%s=%r" % kv for kv in self.__dict__.items())


class RenderResult:
    """What :meth:`Scene.render` returns.

    Attributes
    ----------
    rgba : numpy.ndarray or None
        (H, W, 4) uint8, straight alpha, alpha 0 where nothing was hit; the
        very array passed in (or allocated for the call).
    depth : numpy.ndarray or None
        (H, W) float32, hit distance, +inf on a miss.
    fid : numpy.ndarray or None
        (H, W) int64 parcel fid, -1 (TRS_FID_MISS) or -2 (TRS_FID_OUTSIDE).
    tri : numpy.ndarray or None
        (H, W) int32 TIN triangle index, -1 on a miss.
    stats : RenderStats
    camera : Camera
    """

    def __init__(self, rgba, depth, fid, tri, stats, camera, options):
        self.rgba, self.depth, self.fid, self.tri = rgba, depth, fid, tri
        self.stats, self.camera, self.options = stats, camera, options


_NP_OF = {c_double: np.float64, c_int32: np.int32, c_int64: np.int64, c_size_t: np.uintp}


class TinView:
    """The scene's TIN (``trs_tin_view``) as numpy arrays.

    With ``copy=False`` the arrays are read-only views of the core's memory,
    valid until the TIN is rebuilt or the scene closed (the view keeps the
    scene object alive, not the stage).
    """

    def __init__(self, scene, v, copy):
        def arr(p, n, ctype, shape):
            if n == 0 or not p:
                return np.zeros(shape, dtype=_NP_OF[ctype])
            a = np.ctypeslib.as_array(ctypes.cast(p, POINTER(ctype)), shape=shape)
            if copy:
                return a.copy()
            a.flags.writeable = False
            return a

        self._scene = scene
        self.origin = tuple(v.origin)
        self.xyz = arr(v.xyz, v.vertices, c_double, (v.vertices, 3))
        self.tris = arr(v.tris, v.triangles, c_int32, (v.triangles, 3))
        self.tri_fid = arr(v.tri_fid, v.triangles, c_int64, (v.triangles,))
        self.tri_parcel = arr(v.tri_parcel, v.triangles, c_int32, (v.triangles,))
        self.parcel_tri_start = arr(v.parcel_tri_start, v.parcels + 1, c_size_t,
                                    (v.parcels + 1,))
        self.vertices, self.triangles, self.parcels = v.vertices, v.triangles, v.parcels
        # mixed-crop strips: vegetation field per triangle (-1 none); None without strips
        self.tri_veg = (arr(v.tri_veg, v.triangles, c_int32, (v.triangles,))
                        if v.tri_veg else None)


class UVView:
    """Texture coordinates of one mapping: ``uv`` (T, 3, 2) float64 (u, v of
    each corner, v up) and ``tri_component`` (T,) int32.  Same lifetime rules
    as :class:`TinView`."""

    def __init__(self, scene, v, copy):
        self._scene = scene
        self.triangles = v.triangles
        if v.triangles and v.uv:
            uv = np.ctypeslib.as_array(v.uv, shape=(v.triangles, 3, 2))
            comp = (np.ctypeslib.as_array(v.tri_component, shape=(v.triangles,))
                    if v.tri_component else np.zeros(v.triangles, np.int32))
        else:
            uv, comp = np.zeros((0, 3, 2)), np.zeros(0, np.int32)
        if copy:
            uv, comp = uv.copy(), comp.copy()
        else:
            uv.flags.writeable = False
            comp.flags.writeable = False
        self.uv, self.tri_component = uv, comp


def _mesh_args(xyz, tris):
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    if xyz.ndim == 1:
        xyz = xyz.reshape(-1, 3)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError("xyz: expected an (nv, 3) array, got shape %s" % (xyz.shape,))
    tris = np.ascontiguousarray(tris, dtype=np.int32)
    if tris.ndim == 1:
        tris = tris.reshape(-1, 3)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError("tris: expected an (nt, 3) array, got shape %s" % (tris.shape,))
    return xyz, tris


def _check_buffer(a, dtype, shape, name):
    if not isinstance(a, np.ndarray):
        raise TypeError("%s: expected a numpy array, got %s" % (name, type(a).__name__))
    if a.dtype != dtype:
        raise TypeError("%s: expected dtype %s, got %s" % (name, np.dtype(dtype), a.dtype))
    if a.shape != shape:
        raise ValueError("%s: expected shape %s, got %s" % (name, shape, a.shape))
    if not a.flags.writeable:
        raise ValueError("%s: the array is read-only" % name)


# ---------------------------------------------------------------------------
# Scene
# ---------------------------------------------------------------------------
class Scene:
    """A terrascene scene (owns one ``trs_scene``).

    Parameters
    ----------
    working_crs : str, optional
        Working CRS ("EPSG:n", WKT or PROJ string); default: the parcels'
        CRS when projected in metres, else the UTM zone of their centre.
    assume_crs : str, optional
        CRS for inputs given without one.
    z_scale : float, optional
        Multiplier turning input Z into metres (default 1).

    Examples
    --------
    >>> with Scene(assume_crs="EPSG:32638") as s:   # doctest: +SKIP
    ...     s.add_parcels([wkb], [1], ["corn"], [[100.0]])
    ...     s.add_points(xyz)
    ...     s.select_textures()
    """

    def __init__(self, working_crs=None, assume_crs=None, z_scale=None, _handle=None):
        self._h = None
        if _handle is not None:
            self._h = _handle
            return
        opts = _lib.trs_scene_opts()
        lib().trs_scene_opts_init(byref(opts))
        self._crs_bytes = (_enc(working_crs), _enc(assume_crs))
        if working_crs is not None:
            opts.working_crs = self._crs_bytes[0]
        if assume_crs is not None:
            opts.assume_crs = self._crs_bytes[1]
        if z_scale is not None:
            opts.z_scale = float(z_scale)
        h = ctypes.c_void_p()
        call("trs_scene_create", byref(opts), byref(h))
        self._h = h

    @classmethod
    def from_mesh(cls, xyz, tris, uv=None):
        """Scene from a plain mesh (``trs_scene_create_from_mesh``).

        Parameters
        ----------
        xyz : array_like, (nv, 3) float64
        tris : array_like, (nt, 3) int32
        uv : array_like, (nv, 2) float64, optional (None: untextured grey)

        Examples
        --------
        >>> s = Scene.from_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])  # doctest: +SKIP
        """
        xyz, tris = _mesh_args(xyz, tris)
        uvp = None
        if uv is not None:
            uv = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 2)
            if uv.shape[0] != xyz.shape[0]:
                raise ValueError("uv: expected (%d, 2), got %s" % (xyz.shape[0], uv.shape))
            uvp = _ptr(uv, c_double)
        h = ctypes.c_void_p()
        call("trs_scene_create_from_mesh", xyz.shape[0], _ptr(xyz, c_double), tris.shape[0],
             _ptr(tris, c_int32), uvp, byref(h))
        return cls(_handle=h)

    # -- scene files (trs_scene_save / trs_scene_load) ---------------------
    CHECK_INPUTS, CHECK_WARN, CHECK_NONE = 0, 1, 2

    @classmethod
    def load(cls, path, check=0, methods=None):
        """Open a scene file written by :meth:`save` or ``terrascene build``
        (``trs_scene_load``): TIN, mappings, selection and texture table as
        saved, nothing rebuilt.

        Parameters
        ----------
        path : str
            The GeoPackage scene file.
        check : int
            ``Scene.CHECK_INPUTS`` (default: an input changed since the build
            raises :class:`InputError` naming it), ``Scene.CHECK_WARN`` (a
            warning) or ``Scene.CHECK_NONE``.
        methods : sequence of str, optional
            Mappings to read ("flatten", "projection"); default all saved.

        Examples
        --------
        >>> with Scene.load("scene.gpkg") as s:   # doctest: +SKIP
        ...     img = s.render(width=640, height=400)
        """
        o = _lib.trs_scene_load_opts()
        lib().trs_scene_load_opts_init(byref(o))
        o.check = int(check)
        if methods:
            names = {"flatten": TRS_MAP_FLATTEN, "projection": TRS_MAP_PROJECTION}
            for m in methods:
                if m not in names:
                    raise ValueError("methods: %r is not 'flatten' or 'projection'" % (m,))
                o.methods |= 1 << names[m]
        h = ctypes.c_void_p()
        call("trs_scene_load", os.fsencode(path), byref(o), byref(h))
        return cls(_handle=h)

    def save(self, path, inputs=(), settings=None):
        """Write this scene (its TIN built) as a scene file (``trs_scene_save``).

        Parameters
        ----------
        path : str
            GeoPackage to write (replaced only when complete).
        inputs : sequence of (role, spec)
            Input files to record (size, mtime, SHA-256) so that a later
            :meth:`load` notices when they changed, e.g.
            ``[("parcels", "parcels.gpkg"), ("elevation", "dem.tif")]``.
            The texture images are recorded always.
        settings : dict, optional
            Build settings recorded as ``build.KEY`` in terrascene_settings.

        Examples
        --------
        >>> s.save("scene.gpkg", inputs=[("parcels", "parcels.gpkg")])  # doctest: +SKIP
        """
        o = _lib.trs_scene_save_opts()
        lib().trs_scene_save_opts_init(byref(o))
        inputs = list(inputs)
        specs = [os.fsencode(sp) for _, sp in inputs]
        roles = [_enc(r) for r, _ in inputs]
        arr_s = (c_char_p * max(len(specs), 1))(*specs)
        arr_r = (c_char_p * max(len(roles), 1))(*roles)
        o.ninputs = len(specs)
        o.inputs = ctypes.cast(arr_s, ctypes.POINTER(c_char_p))
        o.input_roles = ctypes.cast(arr_r, ctypes.POINTER(c_char_p))
        text = None
        if settings:
            text = _enc("".join("%s=%s\n" % (k, v) for k, v in settings.items()))
            o.settings = text
        call("trs_scene_save", self.handle, os.fsencode(path), byref(o))

    # -- lifetime -----------------------------------------------------------
    @property
    def handle(self):
        if not self._h:
            raise MisuseError("terrascene: the scene is closed", _lib.TRS_ERR_MISUSE)
        return self._h

    @property
    def closed(self):
        return not self._h

    def close(self):
        """Destroy the scene (idempotent)."""
        h, self._h = self._h, None
        if h:
            lib().trs_scene_destroy(h)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # -- inputs -------------------------------------------------------------
    def add_parcels(self, wkb, fid, veg_names, areas, crs=None):
        """Add the parcel layer (``trs_scene_add_parcels_wkb``).

        Parameters
        ----------
        wkb : sequence of bytes
            One WKB Polygon/MultiPolygon per parcel.
        fid : array_like of int64, (n,)
            The layer's feature ids (unique).
        veg_names : sequence of str
            The vegetation field names.
        areas : array_like of float64, (n, nveg)
            Areas in m^2, NaN for NULL.  Row-strided arrays pass uncopied.
        crs : str, optional
            The layer's CRS (EPSG:n / WKT / PROJ); None: the scene's assume_crs.

        Raises
        ------
        InputError
            Bad geometry, area or duplicate fid (the message names the fid).
        """
        n = len(wkb)
        blobs = [b if isinstance(b, bytes) else bytes(b) for b in wkb]
        wkb_arr = (c_char_p * max(n, 1))(*blobs)
        sizes = (c_size_t * max(n, 1))(*[len(b) for b in blobs])
        fids = _vec(fid, np.int64, n, "fid")
        names = [_enc(v) for v in veg_names]
        nveg = len(names)
        names_arr = (c_char_p * max(nveg, 1))(*names)
        a = np.asarray(areas, dtype=np.float64)
        if a.ndim == 1 and nveg == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2 or a.shape != (n, nveg):
            raise ValueError("areas: expected shape (%d, %d), got %s" % (n, nveg, a.shape))
        a, stride = _rows(a, np.float64, nveg, "areas")
        call("trs_scene_add_parcels_wkb", self.handle, _enc(crs), n, wkb_arr, sizes,
             _ptr(fids, c_int64), nveg, names_arr, _ptr(a, c_double), stride)

    def add_points(self, xyz, crs=None):
        """Add elevation points (``trs_scene_add_points``).

        Parameters
        ----------
        xyz : array_like of float64, (n, >=3)
            x, y, z per row (extra columns are skipped through the stride).
        crs : str, optional
        """
        arr, stride = _rows(xyz, np.float64, 3, "xyz")
        call("trs_scene_add_points", self.handle, _enc(crs), arr.shape[0], _ptr(arr, c_double),
             stride)

    def add_tin_triangles(self, xyz, crs=None):
        """Add an existing TIN: (n, 9) or (n, 3, 3) float64 corner coordinates."""
        a = np.asarray(xyz, dtype=np.float64)
        if a.ndim == 3:
            a = np.ascontiguousarray(a).reshape(a.shape[0], -1)
        arr, stride = _rows(a, np.float64, 9, "xyz")
        call("trs_scene_add_tin_triangles", self.handle, _enc(crs), arr.shape[0],
             _ptr(arr, c_double), stride)

    def add_dem(self, z, geotransform, nodata=float("nan"), crs=None, max_vertices=0):
        """Add a DEM raster (``trs_scene_add_dem``).

        Parameters
        ----------
        z : array_like of float32, (h, w), top row first
        geotransform : 6 floats, GDAL convention
        nodata : float
        crs : str, optional
        max_vertices : int, optional
            Cap on the DEM cells the adaptive triangulation may choose
            (0 = none: ``TinOptions.dem_tolerance`` alone decides).
        """
        arr = np.asarray(z, dtype=np.float32)
        if arr.ndim != 2:
            raise ValueError("z: expected an (h, w) array, got shape %s" % (arr.shape,))
        if arr.strides[1] != 4 or arr.strides[0] < 4 * arr.shape[1]:
            arr = np.ascontiguousarray(arr)
        gt = (c_double * 6)(*[float(v) for v in geotransform])
        call("trs_scene_add_dem", self.handle, _enc(crs), arr.shape[1], arr.shape[0],
             _ptr(arr, c_float), arr.strides[0] if arr.shape[0] > 1 else 4 * arr.shape[1],
             gt, float(nodata), int(max_vertices))

    def set_textures(self, ids, vegetation, paths):
        """Set the texture table (``trs_scene_set_textures``): rows of
        (id, vegetation type, image path)."""
        n = len(vegetation)
        idarr = _vec(ids, np.int64, n, "ids")
        if len(paths) != n:
            raise ValueError("paths: expected %d paths, got %d" % (n, len(paths)))
        veg = (c_char_p * max(n, 1))(*[_enc(v) for v in vegetation])
        pth = (c_char_p * max(n, 1))(*[os.fsencode(p) for p in paths])
        call("trs_scene_set_textures", self.handle, n, _ptr(idarr, c_int64), veg, pth)

    def read_parcels(self, spec, vegetation=("corn", "wheat", "barley", "unused")):
        """Read the parcel layer ``PATH[:LAYER]`` with the library's reader
        (``trs_scene_read_parcels``, the CLI's rules); returns the source info."""
        names = [_enc(v) for v in vegetation]
        arr = (c_char_p * max(len(names), 1))(*names)
        info = _lib.trs_source_info()
        call("trs_scene_read_parcels", self.handle, os.fsencode(spec), len(names), arr,
             byref(info))
        return _source_info(info)

    def read_elevation(self, spec, z_field=None):
        """Read elevation (points, TIN layer or DEM raster) from ``PATH[:LAYER]``."""
        info = _lib.trs_source_info()
        call("trs_scene_read_elevation", self.handle, os.fsencode(spec), _enc(z_field),
             byref(info))
        return _source_info(info)

    def read_textures(self, spec):
        """Read the texture table ``PATH[:LAYER]`` (the one rule of terrascene.h)."""
        info = _lib.trs_source_info()
        call("trs_scene_read_textures", self.handle, os.fsencode(spec), byref(info))
        return _source_info(info)

    def set_texture_rgba(self, row, rgba):
        """Give texture row ``row`` an in-memory RGBA8 image, (h, w, 4) uint8."""
        a = np.asarray(rgba, dtype=np.uint8)
        if a.ndim != 3 or a.shape[2] != 4:
            raise ValueError("rgba: expected an (h, w, 4) uint8 array, got shape %s" % (a.shape,))
        if a.strides[2] != 1 or a.strides[1] != 4:
            a = np.ascontiguousarray(a)
        call("trs_scene_set_texture_rgba", self.handle, int(row), a.shape[1], a.shape[0],
             _ptr(a, c_uint8), a.strides[0] if a.shape[0] > 1 else 4 * a.shape[1])

    # -- queries ------------------------------------------------------------
    def info(self):
        """Scene summary (:class:`SceneInfo`)."""
        s = _lib.trs_scene_info()
        call("trs_scene_get_info", self.handle, byref(s))
        return SceneInfo(s)

    def crs_report(self):
        """How the working CRS was chosen (``trs_scene_get_crs_report``).

        Returns
        -------
        dict
            ``crs``, ``choice`` ("parcels", "utm" or "option"), ``parcels_crs``,
            ``reason`` ("" or why the parcels' CRS was not kept: "geographic",
            "not metres", "scale error"), ``scale_factor`` and
            ``parcels_scale_factor`` (at the parcels' centre; NaN if unknown),
            ``max_scale_error`` (0.005) and ``centre_lonlat``.

        Examples
        --------
        >>> scene.crs_report()["choice"]  # doctest: +SKIP
        'utm'
        """
        r = _lib.trs_crs_report()
        call("trs_scene_get_crs_report", self.handle, byref(r))
        dec = lambda b: b.decode() if b else ""
        return {"crs": dec(r.crs), "choice": dec(r.choice_name), "parcels_crs": dec(r.parcels_crs),
                "reason": dec(r.reason), "scale_factor": r.scale_factor,
                "parcels_scale_factor": r.parcels_scale_factor,
                "max_scale_error": r.max_scale_error,
                "centre_lonlat": (r.centre_lonlat[0], r.centre_lonlat[1])}

    def parcel_fid(self, i):
        """Feature id of parcel ``i`` (input order)."""
        v = c_int64()
        call("trs_scene_parcel_fid", self.handle, int(i), byref(v))
        return v.value

    # -- selection ----------------------------------------------------------
    def select_textures(self, unused_type=None, check_images=None):
        """Pick each parcel's texture (``trs_scene_select_textures``).

        Parameters
        ----------
        unused_type : str, optional
            Type for parcels whose areas are all 0/NULL (default "unused").
        check_images : bool, optional
            Also read every texture image (default True).

        Raises
        ------
        InputError, FileError
            Every missing texture row / unreadable image, listed at once.
        """
        o = _lib.trs_select_opts()
        lib().trs_select_opts_init(byref(o))
        keep = _enc(unused_type)
        if unused_type is not None:
            o.unused_type = keep
        if check_images is not None:
            o.check_images = 1 if check_images else 0
        call("trs_scene_select_textures", self.handle, byref(o))

    def parcel_texture(self, i):
        """(texture row, vegetation type) chosen for parcel ``i``."""
        row = c_size_t()
        veg = c_char_p()
        call("trs_scene_parcel_texture", self.handle, int(i), byref(row), byref(veg))
        return row.value, _dec(veg.value)

    def texture_row(self, row):
        """(id, vegetation type, path) of texture table row ``row``."""
        tid = c_int64()
        veg, path = c_char_p(), c_char_p()
        call("trs_scene_texture_row", self.handle, int(row), byref(tid), byref(veg), byref(path))
        return tid.value, _dec(veg.value), os.fsdecode(path.value or b"")

    def selection(self):
        """After :meth:`select_textures`: one dict per parcel, input order,
        ``{"fid", "vegetation", "texture_row", "texture_id", "texture"}``."""
        info = self.info()
        rows = {}
        out = []
        for i in range(info.parcels):
            r, veg = self.parcel_texture(i)
            if r not in rows:
                rows[r] = self.texture_row(r)
            out.append({"fid": self.parcel_fid(i), "vegetation": veg, "texture_row": r,
                        "texture_id": rows[r][0], "texture": rows[r][2]})
        return out

    # -- TIN ----------------------------------------------------------------
    def build_tin(self, options=None, progress=None, **fields):
        """Build the constrained TIN (``trs_scene_build_tin``).

        Parameters
        ----------
        options : TinOptions, optional
        progress : callable(fraction, stage) -> bool, optional
            Return False to cancel (raises :class:`CancelledError`).
        **fields
            TinOptions fields (snap_tolerance, max_edge, min_angle, use_parcel_z,
            dem_tolerance, mix: 0 dominant, 1 mixed-crop strips).
        """
        o = options.replace(**fields) if options is not None else TinOptions(**fields)
        Progress(progress).call("trs_scene_build_tin", self.handle, byref(o))

    def tin(self, copy=False):
        """The TIN as a :class:`TinView` (views unless ``copy``)."""
        v = _lib.trs_tin_view()
        call("trs_scene_get_tin", self.handle, byref(v))
        return TinView(self, v, copy)

    def write_tin(self, path):
        """Write the TIN as GeoPackage (.gpkg) or OBJ (``trs_scene_write_tin``).

        >>> scene.write_tin("tin.gpkg")  # doctest: +SKIP
        """
        call("trs_scene_write_tin", self.handle, os.fsencode(path))

    # -- texture coordinates ---------------------------------------------------
    def flatten(self, options=None, progress=None, azimuth=None, **fields):
        """Compute texture coordinates (``trs_scene_flatten``).

        Parameters
        ----------
        options : FlattenOptions, optional
        progress : callable(fraction, stage) -> bool, optional
        azimuth : array_like of float64, (parcels,), optional
            Per parcel the bearing texture +v points to (NaN = north).
        **fields
            FlattenOptions fields: method ('flatten' | 'projection'), scale
            ('fit' | 'metric'), metres_per_repeat, refine, landmarks.
        """
        o = options.replace(**fields) if options is not None else FlattenOptions(**fields)
        az = None
        if azimuth is not None:
            az = _vec(azimuth, np.float64, self.info().parcels, "azimuth")
            o.azimuth = _ptr(az, c_double)
        Progress(progress).call("trs_scene_flatten", self.handle, byref(o))

    def run(self, methods=("flatten",), progress=None, select=True, unused_type=None,
            tin=None, flatten=None, prepare=True):
        """Build what a render needs in one call (``trs_scene_run``): texture
        selection, the TIN, the texture coordinates of each of ``methods``
        and the prepared render state, with one progress callback split by
        the stages' measured costs.

        Parameters
        ----------
        methods : sequence of 'flatten' | 'projection'
        progress : callable(fraction, stage) -> bool, optional
        select : bool
            Run the texture selection (when a texture table is set).
        unused_type : str, optional
        tin : TinOptions or dict, optional
        flatten : FlattenOptions or dict, optional (its method is ignored)
        prepare : bool

        Examples
        --------
        >>> scene.run(("flatten", "projection"), progress=print)   # doctest: +SKIP
        """
        o, _keep = _run_opts(methods, select, unused_type, tin, flatten, prepare)
        Progress(progress).call("trs_scene_run", self.handle, byref(o))

    # -- export (one format table in the library; engineer "export") -----------
    EXPORT_FORMATS = {"auto": 0, "glb": 1, "gltf": 2, "obj": 3, "web": 4, "tin-gpkg": 5, "tin-obj": 6}

    def export(self, path, format="auto", method="flatten", both_mappings=True, exaggeration=1.0,
               outside=True, copy_textures=True, progress=None, web_assets=None):
        """Export the scene (``trs_scene_export``): glTF 2.0 binary (.glb),
        glTF JSON (.gltf + .bin + images), textured OBJ (.obj + .mtl +
        images), a web page (a folder), or the TIN (tin-gpkg, tin-obj).

        Parameters
        ----------
        path : str
            The output file (or folder for 'web').
        format : 'auto' | 'glb' | 'gltf' | 'obj' | 'web' | 'tin-gpkg' | 'tin-obj'
            'auto': by the extension (a folder or a trailing '/' is 'web').
        method : 'flatten' | 'projection'
            The main texture coordinates (TEXCOORD_0, OBJ vt); needs that mapping.
        both_mappings : bool
            glTF / web: also the other mapping as TEXCOORD_1 when it was built.
        exaggeration : float
            Vertical exaggeration baked into the positions (stated in the extras).
        outside : bool
            Also the land outside the parcels (node / group "outside").
        copy_textures : bool
            OBJ: copy the texture images beside it (map_Kd names the copies).
        progress : callable(fraction, stage) -> bool, optional
        web_assets : str, optional
            Folder of the web viewer's files (default: ``web/`` beside the loaded
            library when it has them, as in the plugin zip, else the library's own
            default: ``TERRASCENE_WEB_DIR`` or the build's ``build/web``).

        Examples
        --------
        >>> scene.run(("flatten", "projection"), prepare=False)     # doctest: +SKIP
        >>> scene.export("farm.glb")                                 # doctest: +SKIP
        """
        if format not in self.EXPORT_FORMATS:
            raise ValueError("format must be one of %s, got %r" % (sorted(self.EXPORT_FORMATS), format))
        if method not in ("flatten", "projection"):
            raise ValueError("method must be 'flatten' or 'projection', got %r" % (method,))
        o = _lib.trs_export_opts()
        lib()._get("trs_export_opts_init")(byref(o))
        o.format = self.EXPORT_FORMATS[format]
        o.method = 0 if method == "flatten" else 1
        o.both_mappings = 1 if both_mappings else 0
        o.exaggeration = float(exaggeration)
        o.outside = 1 if outside else 0
        o.copy_textures = 1 if copy_textures else 0
        if web_assets is None and format == "web":
            # a plugin zip carries the viewer files in web/ beside the library
            beside = os.path.join(os.path.dirname(os.path.abspath(lib().path or "")), "web")
            if os.path.isfile(os.path.join(beside, "viewer.js")):
                web_assets = beside
        keep = _enc(web_assets)
        o.web_assets = keep
        Progress(progress).call("trs_scene_export", self.handle, _enc(str(path)), byref(o))

    def estimate_seconds(self, methods=("flatten",), render=None, build=True, **run_fields):
        """The runner's cost model (``trs_estimate_seconds``): expected seconds
        of :meth:`run` with ``methods`` (when ``build``) plus one render with
        the :class:`RenderOptions` ``render`` (when given).  Only ratios mean
        something: front ends use it to split one progress bar."""
        o, _keep = _run_opts(methods, **run_fields) if build else (None, None)
        return float(lib()._get("trs_estimate_seconds")(
            self.handle, byref(o) if o is not None else None,
            byref(render) if render is not None else None))

    def uv(self, method="flatten", copy=False):
        """Texture coordinates of ``method`` as a :class:`UVView`."""
        v = _lib.trs_uv_view()
        call("trs_scene_get_uv", self.handle, _enum(method, METHODS, "mapping method"), byref(v))
        return UVView(self, v, copy)

    def distortion(self, method="flatten", parcel=None):
        """Distortion of ``method`` for parcel index ``parcel`` (None: whole scene)."""
        d = _lib.trs_distortion()
        p = ctypes.c_size_t(-1).value if parcel is None else int(parcel)
        call("trs_scene_get_distortion", self.handle, _enum(method, METHODS, "mapping method"),
             p, byref(d))
        return Distortion(d)

    def compare(self, tie_tolerance=None, steep_margin_deg=None):
        """Compare the two mappings (both must be computed: ``flatten`` with
        ``method="flatten"`` and ``"projection"``, or ``run`` with both):
        ``trs_compare_run``.  Returns a :class:`Comparison` with per-parcel
        L2/Linf of both methods, TIN-artefact flags, winners, per-triangle
        L2 and the scene's robust figures (see terrascene.h)."""
        o = _lib.trs_compare_opts()
        _lib.lib().trs_compare_opts_init(byref(o))
        if tie_tolerance is not None:
            o.tie_tolerance = float(tie_tolerance)
        if steep_margin_deg is not None:
            o.steep_margin_deg = float(steep_margin_deg)
        h = ctypes.c_void_p()
        call("trs_compare_run", self.handle, byref(o), byref(h))
        return Comparison(h)

    def compare_reference(self, refine=None, progress=None, exact=None):
        """The SNR reference map (``trs_compare_reference``).  With ``exact``
        (a dict of :func:`synthetic_surface` whose mesh this scene was made
        from, :meth:`from_mesh`): its exact unfolding.  Without (real land):
        the flattening refined with ``refine`` ARAP iterations (None:
        ``TRS_COMPARE_REF_REFINE``, 200), computed into the scene's flatten
        mapping (flatten again afterwards for the method under test).
        Returns ``(ref, l2, parcel_l2)``: ref an (n, 6) array per parcel
        triangle, the reference's L2 and an array of each TIN parcel's L2
        (for :meth:`Comparison.snr_counts` / ``snr_pool``)."""
        tv = _lib.trs_tin_view()
        call("trs_scene_get_tin", self.handle, byref(tv))
        n = int(tv.parcel_tri_start[tv.parcels]) if tv.parcels else 0
        ref = np.zeros((max(n, 1), 6))
        pl2 = np.zeros(max(int(tv.parcels), 1))
        l2 = c_double()
        fn = _lib.Progress(progress)
        ex, keep = None, None
        if exact is not None:
            keep = (np.ascontiguousarray(exact["xyz"], dtype=np.float64),
                    np.ascontiguousarray(exact["tris"], dtype=np.int32),
                    np.ascontiguousarray(exact["uv_exact"], dtype=np.float64),
                    _enc(str(exact.get("name", "surface"))))
            ex = _lib.trs_synth_surface()
            ex.name = keep[3]
            ex.nv, ex.nt = keep[0].shape[0], keep[1].shape[0]
            ex.xyz = _ptr(keep[0], c_double)
            ex.tri = _ptr(keep[1], c_int32)
            ex.uv_exact = _ptr(keep[2], c_double)
            ex = byref(ex)
        call("trs_compare_reference", self.handle, ex,
             _lib.TRS_COMPARE_REF_REFINE if refine is None else int(refine), fn.fn, None,
             _ptr(ref, c_double), byref(l2), _ptr(pl2, c_double))
        return ref[:n].copy(), l2.value, pl2[:int(tv.parcels)].copy()

    def parcel_camera(self, parcel, width=960, height=640):
        """The compare close-up camera of parcel index ``parcel`` for a
        ``width`` x ``height`` view (``trs_compare_parcel_camera``: downhill
        side looking uphill, tilt 55, framing the parcel); None when the
        parcel has no area."""
        cam = Camera()
        ok = ctypes.c_int()
        call("trs_compare_parcel_camera", self.handle, int(parcel), int(width), int(height),
             byref(cam), byref(ok))
        return cam if ok.value else None

    def flatten_parts(self, parcel, method="flatten"):
        """How the flattening of each surface of parcel index ``parcel`` went
        (``trs_scene_get_flatten_parts``): a list of dicts with iterations,
        converged, energy, energy_start (m^2), start (0 MDS, 1 projection),
        guard (0 none, 1 blend, 2 projection, -1 off) and triangles.

        Examples
        --------
        >>> scene.flatten_parts(0)[0]["converged"]   # doctest: +SKIP
        1
        """
        n = ctypes.c_size_t()
        arr = ctypes.POINTER(_lib.trs_flatten_part)()
        call("trs_scene_get_flatten_parts", self.handle, _enum(method, METHODS, "mapping method"),
             int(parcel), byref(n), byref(arr))
        return [_fields_only(arr[i]) for i in range(n.value)]

    # -- cameras ------------------------------------------------------------
    def camera_default(self, aspect=1280 / 800):
        """Camera that frames the parcels at ``aspect`` (W/H), azimuth 200, tilt 55."""
        cam = Camera()
        call("trs_camera_default", self.handle, float(aspect), byref(cam))
        return cam

    def camera_frame(self, azimuth, tilt, aspect=1280 / 800):
        """Camera at compass bearing ``azimuth`` and ``tilt`` (degrees) that frames the
        parcels tightly at ``aspect`` (``trs_camera_frame``; the default camera is
        ``camera_frame(200, 55)``).

        Examples
        --------
        >>> cam = scene.camera_frame(100, 40)   # doctest: +SKIP
        """
        cam = Camera()
        call("trs_camera_frame", self.handle, float(aspect), float(azimuth), float(tilt),
             byref(cam))
        return cam

    def camera_orbit(self, azimuth, tilt, distance, target=None, vfov=45.0):
        """Orbit camera (``trs_camera_orbit``): azimuth = bearing target->camera,
        tilt from straight down, distance in metres; target None = scene centre."""
        cam = Camera()
        t = None if target is None else (c_double * 3)(*[float(v) for v in target])
        call("trs_camera_orbit", self.handle, t, float(azimuth), float(tilt), float(distance),
             float(vfov), byref(cam))
        return cam

    def view_camera(self, view=None, aspect=1280 / 800, **fields):
        """The camera of a view request (``trs_view_camera``): ``view`` a
        :class:`View` (or None) and/or its fields as keywords; what is not
        asked comes from the library's policy (azimuth 200, tilt 55, vfov 45;
        target and distance framing the parcels at that angle).

        Examples
        --------
        >>> cam = scene.view_camera(azimuth=90, aspect=16 / 9)   # doctest: +SKIP
        """
        v = View(**fields) if view is None else (view.replace(**fields) if fields else view)
        if fields and view is not None and "pos" in fields and "has_pos" not in fields:
            v.has_pos = 1
        cam = Camera()
        call("trs_view_camera", self.handle, byref(v), float(aspect), byref(cam))
        return cam

    @staticmethod
    def view_from_camera(camera):
        """The orbit :class:`View` whose camera is ``camera`` (``trs_view_from_camera``)."""
        v = View()
        call("trs_view_from_camera", byref(camera), byref(v))
        return v

    def camera_ortho(self, extent=None):
        """Orthographic top-down camera over ``extent`` (None: the scene's)."""
        cam = Camera()
        e = None if extent is None else (c_double * 4)(*[float(v) for v in extent])
        call("trs_camera_ortho", self.handle, e, byref(cam))
        return cam

    # -- rendering ----------------------------------------------------------
    def prepare_render(self, method="flatten"):
        """Build what rendering needs so that renders may run in parallel."""
        call("trs_scene_prepare_render", self.handle, _enum(method, METHODS, "mapping method"))

    def _prepare_render_opts(self, o):
        ms = c_double(0.0)
        call("trs_scene_prepare_render_opts", self.handle, byref(o), byref(ms))
        return ms.value

    def prepare_render_for(self, options=None, **fields):
        """Prepare the scene for exactly these render options
        (``trs_scene_prepare_render_opts``): the exaggeration's BVH, the
        mapping's shading, its textures, outlines, stretch; what
        :meth:`render` would otherwise prepare on its first call with them.

        Writes the scene: call it from one thread while no render of the
        scene runs; the renders with these options that follow only read
        it (``trs_scene_render_prepared``) and may run from several threads.

        Parameters
        ----------
        options : RenderOptions, optional
        **fields
            RenderOptions fields (method, shade, outlines, exaggeration, ...).

        Returns
        -------
        float
            Milliseconds spent building (0.0 when all was prepared).

        Examples
        --------
        >>> scene.prepare_render_for(width=320, height=200, exaggeration=2.0)  # doctest: +SKIP
        """
        o = options.replace(**fields) if options is not None else RenderOptions(**fields)
        return self._prepare_render_opts(o)

    def render(self, camera=None, options=None, *, rgba=None, depth=None, fid=None, tri=None,
               buffers=("rgba", "depth", "fid", "tri"), progress=None, prepared=False, **fields):
        """Render the scene into numpy buffers: the const render of a
        prepared scene (``trs_scene_render_prepared``), preceded by the
        explicit prepare (``trs_scene_prepare_render_opts``, as
        :meth:`prepare_render_for`) only when the scene is not yet prepared
        for these options; the image, buffers and statistics are
        ``trs_scene_render``'s.  Once prepared for the options (by
        :meth:`prepare_render_for`, :meth:`prepare_render` or an earlier
        render with them), a render only reads the scene: renders from
        several threads at once are safe.

        Parameters
        ----------
        camera : Camera, optional
            Default: :meth:`camera_default` at the image's aspect.
        options : RenderOptions, optional
        rgba : numpy.ndarray, optional
            (H, W, 4) uint8 the core renders into (rows may be padded);
            allocated when missing and named in ``buffers``.
        depth, fid, tri : numpy.ndarray, optional
            (H, W) float32 / int64 / int32, C-contiguous.
        buffers : sequence of str
            Which buffers to allocate when not given.
        progress : callable(fraction, stage) -> bool, optional
            Return False to cancel (raises :class:`CancelledError`); safe
            from a worker thread.
        prepared : bool
            Only the const ``trs_scene_render_prepared``, never a prepare:
            the scene must have been prepared for these options
            (:meth:`prepare_render_for`, :meth:`prepare_render` or an
            earlier render); else :class:`MisuseError` names what is missing.
        **fields
            RenderOptions fields (width, height, spp, method, preview, ...).

        Returns
        -------
        RenderResult
            Whose arrays ARE the arrays passed in (no copies).

        Examples
        --------
        >>> buf = np.zeros((200, 320, 4), np.uint8)
        >>> r = scene.render(rgba=buf, width=320, height=200)   # doctest: +SKIP
        >>> r.rgba is buf                                        # doctest: +SKIP
        True
        """
        o = options.replace(**fields) if options is not None else RenderOptions(**fields)
        if rgba is not None and options is None and "width" not in fields and "height" not in fields:
            if isinstance(rgba, np.ndarray) and rgba.ndim == 3:
                o.height, o.width = rgba.shape[0], rgba.shape[1]
        w, h = int(o.width), int(o.height)
        if w <= 0 or h <= 0:
            raise ValueError("render: width and height must be positive, got %d x %d" % (w, h))
        if camera is None:
            camera = self.camera_default(w / h)
        if o.window[2] > 0:  # a window of the w x h frame: the buffers are its size
            w, h = int(o.window[2]), int(o.window[3])
        want = set(buffers)
        if rgba is None and "rgba" in want:
            rgba = np.zeros((h, w, 4), np.uint8)
        if depth is None and "depth" in want:
            depth = np.empty((h, w), np.float32)
        if fid is None and "fid" in want:
            fid = np.empty((h, w), np.int64)
        if tri is None and "tri" in want:
            tri = np.empty((h, w), np.int32)
        b = _lib.trs_render_buffers()
        if rgba is not None:
            if not isinstance(rgba, np.ndarray) or rgba.dtype != np.uint8:
                raise TypeError("rgba: expected a uint8 numpy array")
            if rgba.ndim != 3 or rgba.shape != (h, w, 4):
                raise ValueError("rgba: expected shape %s, got %s" % ((h, w, 4), rgba.shape))
            if rgba.strides[2] != 1 or rgba.strides[1] != 4 or rgba.strides[0] < 4 * w:
                raise ValueError("rgba: pixels must be contiguous (strides (>=%d, 4, 1), got %s)"
                                 % (4 * w, rgba.strides))
            if not rgba.flags.writeable:
                raise ValueError("rgba: the array is read-only")
            b.rgba = _ptr(rgba, c_uint8)
            b.rgba_stride = rgba.strides[0]
        for name, arr, dt, ct in (("depth", depth, np.float32, c_float),
                                  ("fid", fid, np.int64, c_int64),
                                  ("tri", tri, np.int32, c_int32)):
            if arr is None:
                continue
            _check_buffer(arr, dt, (h, w), name)
            if not arr.flags.c_contiguous:
                raise ValueError("%s: expected a C-contiguous array" % name)
            setattr(b, name, _ptr(arr, ct))
        st = _lib.trs_render_stats()
        args = (self.handle, byref(camera), byref(o), byref(b), byref(st))
        if prepared:
            Progress(progress).call("trs_scene_render_prepared", *args)
        elif not _lib.has("trs_scene_prepare_render_opts"):   # a library older than 0.2
            Progress(progress).call("trs_scene_render", *args)
        else:
            # the const render when the scene is prepared for these options
            # (it only reads the scene); else the explicit prepare, then it
            try:
                Progress(progress).call("trs_scene_render_prepared", *args)
            except MisuseError:
                build_ms = self._prepare_render_opts(o)
                Progress(progress).call("trs_scene_render_prepared", *args)
                st.build_ms = build_ms
        return RenderResult(rgba, depth, fid, tri, RenderStats(st), camera, o)


# ---------------------------------------------------------------------------
# free functions
# ---------------------------------------------------------------------------
def version():
    """Library version string, e.g. ``'0.1.0'``."""
    return _dec(lib().trs_version())


def errstr(status):
    """One-line meaning of a status code (``trs_errstr``).

    Examples
    --------
    >>> errstr(0)
    'success'
    """
    return _lib.errstr(status)


def set_threads(n):
    """Worker threads for this Python thread's context (0 = all cores)."""
    call("trs_ctx_set_threads", int(n))


def set_mem_budget(nbytes):
    """Memory budget (bytes) for one dense matrix, this thread's context."""
    call("trs_ctx_set_mem_budget", int(nbytes))


def take_warnings():
    """Warnings the core reported on this thread since the last call."""
    return _lib.context().take_warnings()


def debug_fail_alloc_after(n):
    """TEST ONLY: make the n-th allocation from now on (this thread) fail."""
    return int(lib().trs_debug_fail_alloc_after(int(n)))


def geodesic(xyz, tris, sources):
    """Geodesic distances by fast marching (``trs_geodesic``).

    Returns
    -------
    numpy.ndarray, (len(sources), nv) float64
        Row s: distances from vertex sources[s] (+inf where unreachable).

    Examples
    --------
    >>> d = geodesic([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], [0])  # doctest: +SKIP
    """
    xyz, tris = _mesh_args(xyz, tris)
    src = np.ascontiguousarray(sources, dtype=np.int32).reshape(-1)
    out = np.empty((src.shape[0], xyz.shape[0]), np.float64)
    call("trs_geodesic", xyz.shape[0], _ptr(xyz, c_double), tris.shape[0], _ptr(tris, c_int32),
         src.shape[0], _ptr(src, c_int32), _ptr(out, c_double))
    return out


def mesh_flatten(xyz, tris, options=None, **fields):
    """Flatten one connected mesh surface (``trs_mesh_flatten``): (nv, 2) uv."""
    xyz, tris = _mesh_args(xyz, tris)
    o = options.replace(**fields) if options is not None else FlattenOptions(**fields)
    uv = np.empty((xyz.shape[0], 2), np.float64)
    call("trs_mesh_flatten", xyz.shape[0], _ptr(xyz, c_double), tris.shape[0],
         _ptr(tris, c_int32), byref(o), _ptr(uv, c_double))
    return uv


def mesh_distortion(xyz, tris, uv):
    """Distortion of a per-vertex uv on a mesh (:class:`Distortion`)."""
    xyz, tris = _mesh_args(xyz, tris)
    uv = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 2)
    if uv.shape[0] != xyz.shape[0]:
        raise ValueError("uv: expected (%d, 2), got %s" % (xyz.shape[0], uv.shape))
    d = _lib.trs_distortion()
    call("trs_mesh_distortion", xyz.shape[0], _ptr(xyz, c_double), tris.shape[0],
         _ptr(tris, c_int32), _ptr(uv, c_double), byref(d))
    return Distortion(d)


def _run_opts(methods=("flatten",), select=True, unused_type=None, tin=None, flatten=None,
              prepare=True):
    """A trs_run_opts and the objects it points into (keep them alive)."""
    o = _lib.trs_run_opts()
    lib()._get("trs_run_opts_init")(byref(o))
    o.select = 1 if select else 0
    o.prepare = 1 if prepare else 0
    o.methods = 0
    for m in methods:
        o.methods |= 1 << _enum(m, METHODS, "mapping method")
    keep = []
    if unused_type is not None:
        so = _lib.trs_select_opts()
        lib().trs_select_opts_init(byref(so))
        keep.append(_enc(unused_type))
        so.unused_type = keep[-1]
        keep.append(so)
        o.select_opts = ctypes.pointer(so)
    if tin is not None:
        to = tin if isinstance(tin, TinOptions) else TinOptions(**tin)
        keep.append(to)
        o.tin_opts = ctypes.cast(ctypes.pointer(to), POINTER(_lib.trs_tin_opts))
    if flatten is not None:
        fo = flatten if isinstance(flatten, FlattenOptions) else FlattenOptions(**flatten)
        keep.append(fo)
        o.flatten_opts = ctypes.cast(ctypes.pointer(fo), POINTER(_lib.trs_flatten_opts))
    return o, keep


def _source_info(info):
    return {"path": os.fsdecode(info.path), "layer": info.layer.decode("utf-8", "replace"),
            "driver": info.driver.decode(), "crs": info.crs.decode("utf-8", "replace"),
            "kind": info.kind.decode() if info.kind else None, "items": int(info.items)}


def _table_rows(handle):
    f = lib()._get
    rows = []
    try:
        for i in range(f("trs_texture_table_count")(handle)):
            tid, veg, path = c_int64(), c_char_p(), c_char_p()
            call("trs_texture_table_row", handle, i, byref(tid), byref(veg), byref(path))
            rows.append((int(tid.value), veg.value.decode("utf-8"), os.fsdecode(path.value)))
    finally:
        f("trs_texture_table_destroy")(handle)
    return rows


def read_texture_table(spec):
    """Rows ``(id, vegetation, absolute image path)`` of the texture table at
    ``PATH[:LAYER]``, by the one rule written in terrascene.h (the CLI's).

    Examples
    --------
    >>> read_texture_table("samples/hilla/textures.csv")[0][1]   # doctest: +SKIP
    'corn'
    """
    h = ctypes.c_void_p()
    call("trs_texture_table_read", os.fsencode(spec), byref(h))
    return _table_rows(h)


def texture_table_from_rows(names, rows, base_dir=None, where=None):
    """The same rule over a table held in memory: ``names`` the column names,
    ``rows`` sequences of cell values (None = unset; other values are turned
    into text), relative paths joined to ``base_dir``."""
    ncol = len(names)
    cells = []
    for r in rows:
        r = list(r)
        if len(r) != ncol:
            raise ValueError("texture_table_from_rows: a row has %d cells, expected %d"
                             % (len(r), ncol))
        for v in r:
            if v is None:
                cells.append(None)
            elif isinstance(v, float) and v == int(v):
                cells.append(_enc(str(int(v))))
            else:
                cells.append(_enc(str(v)))
    name_arr = (c_char_p * max(ncol, 1))(*[_enc(n) for n in names])
    cell_arr = (c_char_p * max(len(cells), 1))(*cells)
    h = ctypes.c_void_p()
    call("trs_texture_table_from_rows", _enc(where), ncol, name_arr, len(rows), cell_arr,
         None if base_dir is None else os.fsencode(base_dir), byref(h))
    return _table_rows(h)


def write_field(spec, field, fids, values):
    """Write one field of layer ``PATH[:LAYER]``, all features or none
    (``trs_layer_write_field``): ``fids[i]`` gets ``values[i]`` (strings, or
    numbers with NaN as NULL).  Returns ``(name used, method)``, method
    'transaction' or 'copy'."""
    n = len(fids)
    if len(values) != n:
        raise ValueError("write_field: %d fids but %d values" % (n, len(values)))
    fid = np.ascontiguousarray(fids, dtype=np.int64)
    strs = all(isinstance(v, str) for v in values) and n > 0
    used = ctypes.create_string_buffer(256)
    method = ctypes.c_int()
    if strs:
        arr = (c_char_p * max(n, 1))(*[_enc(v) for v in values])
        call("trs_layer_write_field", os.fsencode(spec), _enc(field), 0, n,
             _ptr(fid, c_int64), arr, None, used, 256, byref(method))
    else:
        num = np.ascontiguousarray(values, dtype=np.float64)
        call("trs_layer_write_field", os.fsencode(spec), _enc(field), 1, n,
             _ptr(fid, c_int64), None, _ptr(num, c_double), used, 256, byref(method))
    return used.value.decode("utf-8"), "transaction" if method.value == 1 else "copy"


def _pixels(img):
    a = np.asarray(img, dtype=np.uint8)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise ValueError("image: expected an (h, w), (h, w, 3) or (h, w, 4) uint8 array, got %s"
                         % (a.shape,))
    if a.strides[2] != 1 or a.strides[1] != a.shape[2]:
        a = np.ascontiguousarray(a)
    return a


def write_image(path, img):
    """Write an (h, w[, 1|3|4]) uint8 array as PNG / JPEG / TIFF (by extension)."""
    a = _pixels(img)
    call("trs_image_write", os.fsencode(path), a.shape[1], a.shape[0], a.shape[2],
         _ptr(a, c_uint8), a.strides[0])


def write_geotiff(path, img, geotransform, crs=None):
    """Write an image as a georeferenced GeoTIFF (GDAL geotransform, CRS text)."""
    a = _pixels(img)
    gt = (c_double * 6)(*[float(v) for v in geotransform])
    call("trs_image_write_geotiff", os.fsencode(path), a.shape[1], a.shape[0], a.shape[2],
         _ptr(a, c_uint8), a.strides[0], gt, _enc(crs))


class Animation:
    """An animated GIF written frame by frame (``trs_animation_*``): the file
    replaces ``path`` only at :meth:`close` (an exception inside ``with``
    drops it).

    Examples
    --------
    >>> with Animation("orbit.gif", 320, 200, fps=12) as a:   # doctest: +SKIP
    ...     for az in range(0, 360, 10):
    ...         a.add(scene.render(width=320, height=200, camera=cam_at(az)).rgba)
    """

    def __init__(self, path, width, height, fps=10.0):
        h = ctypes.c_void_p()
        call("trs_animation_begin", os.fsencode(path), int(width), int(height), float(fps), byref(h))
        self._h, self.width, self.height = h, int(width), int(height)

    def add(self, img):
        """Append an (h, w, 3|4) uint8 frame (alpha dropped)."""
        if not self._h:
            raise MisuseError("terrascene: the animation is closed", _lib.TRS_ERR_MISUSE)
        a = _pixels(img)
        if a.shape[:2] != (self.height, self.width) or a.shape[2] not in (3, 4):
            raise ValueError("frame: expected (%d, %d, 3|4), got %s" % (self.height, self.width, a.shape))
        call("trs_animation_add_frame", self._h, a.shape[2], _ptr(a, c_uint8), a.strides[0])

    def close(self):
        """Finish the file (idempotent)."""
        h, self._h = self._h, None
        if h:
            call("trs_animation_end", h)

    def abort(self):
        """Drop the unfinished file."""
        h, self._h = self._h, None
        if h:
            lib().trs_animation_abort(h)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False

    def __del__(self):
        try:
            self.abort()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def snr_rms(reference, test, mask=None):
    """SNR_rms = sqrt(sum ref^2 / sum (ref - test)^2) over the mask.

    Examples
    --------
    >>> snr_rms([1.0, 2.0], [1.0, 2.0])   # doctest: +SKIP
    inf
    """
    ref = np.ascontiguousarray(reference, dtype=np.float64).reshape(-1)
    tst = np.ascontiguousarray(test, dtype=np.float64).reshape(-1)
    if ref.shape != tst.shape:
        raise ValueError("snr_rms: reference and test differ in size (%d, %d)"
                         % (ref.size, tst.size))
    mp = None
    if mask is not None:
        m = np.ascontiguousarray(mask, dtype=np.uint8).reshape(-1)
        if m.shape != ref.shape:
            raise ValueError("snr_rms: mask has %d values, expected %d" % (m.size, ref.size))
        mp = _ptr(m, c_uint8)
    out = c_double()
    call("trs_snr_rms", ref.size, _ptr(ref, c_double), _ptr(tst, c_double), mp, byref(out))
    return out.value if not math.isnan(out.value) else float("nan")


# ---- comparison and the stretch colour scale (issue 14; api_compare.c) ------
WINNERS = {0: "tie", 1: "flatten", 2: "projection", 3: "mixed"}


def _figures(f):
    return {"total": Distortion(f.total), "median_l2": f.median_l2,
            "median_linf": f.median_linf, "area_mean_l2": f.area_mean_l2}


class Comparison:
    """Result of :meth:`Scene.compare` (``trs_compare``): a snapshot.

    ``summary()`` -> dict (parcels, artefact_parcels, source_max_slope_deg,
    ``all`` / ``clean`` / ``artefact`` figures per method, tallies, verdicts as
    "flatten" / "projection" / "tie" / "mixed"); ``parcel(i)`` -> dict
    (fid, ``flatten`` and ``projection`` :class:`Distortion`, slopes, flags,
    winners); ``parcels()`` all of them; ``triangle_l2(method)`` and
    ``triangle_steep()`` numpy copies per TIN triangle.
    """

    def __init__(self, handle):
        self.handle = handle

    def close(self):
        h, self.handle = getattr(self, "handle", None), None
        if h:
            try:
                _lib.lib().trs_compare_destroy(h)
            except Exception:  # interpreter shutdown
                pass

    def __del__(self):
        self.close()

    def __len__(self):
        return int(_lib.lib().trs_compare_parcel_count(self.handle))

    def summary(self):
        s = _lib.trs_compare_summary()
        call("trs_compare_get_summary", self.handle, byref(s))
        out = {"parcels": s.parcels, "artefact_parcels": s.artefact_parcels,
               "source_max_slope_deg": s.source_max_slope_deg,
               "l2_verdict": WINNERS[s.l2_verdict], "linf_verdict": WINNERS[s.linf_verdict]}
        for key in ("all", "clean", "artefact"):
            arr = getattr(s, key)
            out[key] = {"flatten": _figures(arr[0]), "projection": _figures(arr[1])}
        for key in ("l2_clean", "linf_clean", "l2_all", "linf_all"):
            t = getattr(s, key)
            out[key] = {"flatten": t.flatten, "projection": t.projection, "ties": t.ties}
        return out

    def parcel(self, i):
        p = _lib.trs_compare_parcel()
        call("trs_compare_get_parcel", self.handle, int(i), byref(p))
        d = {k: getattr(p, k) for k in ("fid", "mean_slope_deg", "max_slope_deg", "surface_area",
                                        "vertices", "triangles", "steep_triangles", "steep_area")}
        d["artefact"] = bool(p.artefact)
        d["flatten"] = Distortion(p.method[0])
        d["projection"] = Distortion(p.method[1])
        d["l2_winner"] = WINNERS[p.l2_winner]
        d["linf_winner"] = WINNERS[p.linf_winner]
        return d

    def parcels(self):
        return [self.parcel(i) for i in range(len(self))]

    def steepest_parcel(self):
        """Index of the parcel with the largest mean slope
        (``trs_compare_steepest_parcel``: compare's close-up parcel)."""
        return int(_lib.lib().trs_compare_steepest_parcel(self.handle))

    def snr_counts(self, i, ref_parcel_l2=None):
        """Does parcel ``i``'s SNR count (``trs_compare_snr_counts``)?  With
        ``ref_parcel_l2`` None (an exact reference) always; else only where
        the reference's L2 there is finite and below both methods'."""
        pl2 = None
        if ref_parcel_l2 is not None:
            pl2 = np.ascontiguousarray(ref_parcel_l2, dtype=np.float64)
            if pl2.size < len(self):
                raise ValueError("snr_counts: ref_parcel_l2 has %d values for %d parcels"
                                 % (pl2.size, len(self)))
            pl2 = _ptr(pl2, c_double)
        return bool(_lib.lib().trs_compare_snr_counts(self.handle, int(i), pl2))

    def snr_pool(self, parcel_sums, parcel_pixels, view_snr, view_identical, view_pixels,
                 ref_parcel_l2=None):
        """Pool one view's SNR sums (``trs_compare_snr_pool``): parcel_sums
        (parcels, 3) = sum ref^2, sum diff^2 flatten, projection; parcel_pixels
        per parcel; the whole view's (flatten, projection) SNR and identical
        flags and its pixel count.  Returns a dict: parcels, pixels, snr,
        identical, ref_beaten (each {"flatten", "projection"}), steep_quarter,
        steep_quarter_min_slope_deg, snr_steep, steep_identical."""
        n = len(self)
        sums = np.ascontiguousarray(parcel_sums, dtype=np.float64).reshape(-1)
        px = np.ascontiguousarray(parcel_pixels, dtype=np.uint64).reshape(-1)
        if sums.size < 3 * n or px.size < n:
            raise ValueError("snr_pool: %d sums / %d pixel counts for %d parcels"
                             % (sums.size, px.size, n))
        pl2 = None
        if ref_parcel_l2 is not None:
            pl2a = np.ascontiguousarray(ref_parcel_l2, dtype=np.float64)
            if pl2a.size < n:
                raise ValueError("snr_pool: ref_parcel_l2 has %d values for %d parcels"
                                 % (pl2a.size, n))
            pl2 = _ptr(pl2a, c_double)
        vs = (c_double * 2)(*[float(v) for v in view_snr])
        vi = (ctypes.c_int * 2)(*[int(bool(v)) for v in view_identical])
        o = _lib.trs_snr_pool()
        call("trs_compare_snr_pool", self.handle, pl2, _ptr(sums, c_double), _ptr(px, c_size_t),
             vs, vi, int(view_pixels), byref(o))

        def pair(a, cast):
            return {"flatten": cast(a[0]), "projection": cast(a[1])}
        return {"parcels": o.parcels, "pixels": o.pixels, "snr": pair(o.snr, float),
                "identical": pair(o.identical, bool), "ref_beaten": pair(o.ref_beaten, int),
                "steep_quarter": o.steep_quarter,
                "steep_quarter_min_slope_deg": o.steep_quarter_min_slope_deg,
                "snr_steep": pair(o.snr_steep, float),
                "steep_identical": pair(o.steep_identical, bool)}

    def triangle_l2(self, method="flatten"):
        n = c_size_t()
        ptr = _lib.lib().trs_compare_triangle_l2(self.handle, _enum(method, METHODS, "mapping method"),
                                                 byref(n))
        if not ptr:
            raise _lib.MisuseError("no comparison (closed)", _lib.TRS_ERR_MISUSE, "trs_compare_triangle_l2")
        return np.ctypeslib.as_array(ptr, shape=(n.value,)).copy() if n.value else np.zeros(0)

    def triangle_steep(self):
        n = c_size_t()
        ptr = _lib.lib().trs_compare_triangle_steep(self.handle, byref(n))
        if not ptr:
            raise _lib.MisuseError("no comparison (closed)", _lib.TRS_ERR_MISUSE, "trs_compare_triangle_steep")
        return (np.ctypeslib.as_array(ptr, shape=(n.value,)).astype(bool) if n.value
                else np.zeros(0, bool))


def stretch_colour(l2):
    """RGB (0-255 ints) of L2 stretch ``l2`` on the one stretch colour scale
    (``trs_stretch_colour``; the heat maps of compare, render --shade stretch)."""
    c = (c_uint8 * 3)()
    _lib.lib().trs_stretch_colour(float(l2), c)
    return tuple(int(v) for v in c)


def stretch_scale():
    """The scale's stops: a list of (L2 value, (r, g, b)), plus the colour of
    invalid values as the key ``None``: ``{"stops": [...], "invalid": rgb}``."""
    stops = []
    for i in range(_lib.TRS_STRETCH_STOPS):
        c = (c_uint8 * 3)()
        v = _lib.lib().trs_stretch_scale_stop(i, c)
        stops.append((float(v), tuple(int(x) for x in c)))
    inv = (c_uint8 * 3)()
    _lib.lib().trs_stretch_invalid_colour(inv)
    return {"stops": stops, "invalid": tuple(int(x) for x in inv)}


def read_image(path):
    """Read an image file as an (h, w, 4) uint8 RGBA array (``trs_image_read``)."""
    w, h = ctypes.c_int(), ctypes.c_int()
    px = POINTER(c_uint8)()
    call("trs_image_read", os.fsencode(path), byref(w), byref(h), byref(px))
    try:
        return np.ctypeslib.as_array(px, shape=(h.value, w.value, 4)).copy()
    finally:
        _lib.lib().trs_free(ctypes.cast(px, ctypes.c_void_p))


def compare_texture():
    """The built-in texture of compare's SNR renders (``trs_compare_texture``)
    as a (512, 512, 4) uint8 RGBA array."""
    n = _lib.TRS_COMPARE_TEXTURE_SIDE
    out = np.zeros((n, n, 4), dtype=np.uint8)
    _lib.lib().trs_compare_texture(_ptr(out, c_uint8))
    return out


def synthetic_names():
    """Names of the developable test surfaces (``trs_synth_name``)."""
    out, i = [], 0
    while True:
        n = _lib.lib().trs_synth_name(i)
        if not n:
            return out
        out.append(n.decode())
        i += 1


def synthetic_surface(name):
    """A developable test surface with its exact unfolding (``trs_synth_make``,
    the surfaces of ``compare --synthetic``): dict with ``name``,
    ``description``, ``xyz`` (n, 3), ``tris`` (m, 3) int32, ``uv_exact`` (n, 2)."""
    s = _lib.trs_synth_surface()
    call("trs_synth_make", _enc(name), byref(s))
    try:
        return {"name": s.name.decode(), "description": s.description.decode(),
                "xyz": np.ctypeslib.as_array(s.xyz, shape=(s.nv, 3)).copy(),
                "tris": np.ctypeslib.as_array(s.tri, shape=(s.nt, 3)).copy(),
                "uv_exact": np.ctypeslib.as_array(s.uv_exact, shape=(s.nv, 2)).copy()}
    finally:
        _lib.lib().trs_synth_free(byref(s))


def fit_similarity(src, dst, weights=None):
    """Least-squares similarity without reflection mapping ``src`` (n, 2) onto
    ``dst`` (``trs_fit_similarity``): (a, b, tx, ty), s R = [[a, -b], [b, a]]."""
    a = np.ascontiguousarray(src, dtype=np.float64).reshape(-1, 2)
    b = np.ascontiguousarray(dst, dtype=np.float64).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError("fit_similarity: src and dst differ in size (%d, %d)" % (len(a), len(b)))
    w = None
    if weights is not None:
        w = np.ascontiguousarray(weights, dtype=np.float64).reshape(-1)
        if w.size != len(a):
            raise ValueError("fit_similarity: %d weights for %d points" % (w.size, len(a)))
    sim = (c_double * 4)()
    _lib.lib().trs_fit_similarity(len(a), _ptr(a, c_double), _ptr(b, c_double),
                                  _ptr(w, c_double) if w is not None else None, sim)
    return tuple(sim)
