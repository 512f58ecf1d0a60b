"""The one code path from arrays to images (no QGIS layer access here).

:class:`SceneInputs` holds what the adapters copied out of the layers;
:func:`build_scene` runs the core's stages; :func:`render` renders one view.
The Processing algorithms, the dialog's QgsTask and the result dock all go
through these functions, so they may run on a worker thread.
"""
import math
import os

import numpy as np

from ..bindings import terrascene as _ts

METHODS = ("flatten", "projection")
SCALES = ("fit", "metric")


class SceneInputs:
    """Plain data for one scene: parcels, elevation sources, texture table."""

    def __init__(self, parcels, elevation, textures, working_crs=None, unused_type="unused",
                 z_scale=1.0):
        self.parcels = parcels            # adapters.ParcelData
        self.elevation = list(elevation)  # [adapters.Elevation]
        self.textures = textures          # adapters.TextureTable
        self.working_crs = working_crs
        self.unused_type = unused_type
        self.z_scale = z_scale


class RenderParams:
    """Everything a render needs besides the scene (mirrors the dialog)."""

    def __init__(self, **kw):
        self.width = int(kw.get("width", 1280))
        self.height = int(kw.get("height", 800))
        self.method = kw.get("method", "flatten")
        self.spp = int(kw.get("spp", 4))
        self.sun_azimuth = float(kw.get("sun_azimuth", 315.0))
        self.sun_altitude = float(kw.get("sun_altitude", 45.0))
        self.exaggeration = float(kw.get("exaggeration", 1.0))
        self.shadows = bool(kw.get("shadows", False))
        self.outlines = bool(kw.get("outlines", False))
        self.scale = kw.get("scale", "fit")
        self.metres_per_repeat = float(kw.get("metres_per_repeat", 25.0))
        # camera: a view request dict (see view_of): None -> the default view;
        # azimuth/tilt/distance/target/vfov/zoom or pos/look/up/vfov
        self.camera = kw.get("camera")
        self.preview = bool(kw.get("preview", False))
        self.transparent = bool(kw.get("transparent", False))
        # "texture" (lit), or "stretch": the heat map of the mapping's L2
        # stretch on the library's one colour scale
        self.shade = kw.get("shade", "texture")

    def copy(self, **kw):
        d = dict(self.__dict__)
        d.update(kw)
        return RenderParams(**d)


class Stage:
    """Map a stage's [0, 1] progress into [lo, hi] of an overall callback."""

    def __init__(self, progress, lo, hi):
        self.progress, self.lo, self.hi = progress, lo, hi

    def __call__(self, fraction, stage=""):
        if self.progress is None:
            return True
        return self.progress(self.lo + (self.hi - self.lo) * max(0.0, min(1.0, fraction)), stage)


def _tick(progress, value, stage):
    if progress is not None and progress(value, stage) is False:
        raise _ts().CancelledError("cancelled", 7, stage)


def new_scene(inputs):
    """Scene with the inputs added (parcels, elevation, textures)."""
    ts = _ts()
    s = ts.Scene(working_crs=inputs.working_crs, z_scale=inputs.z_scale)
    try:
        p = inputs.parcels
        s.add_parcels(p.wkb, p.fid, p.veg_names, p.areas, crs=p.crs)
        for e in inputs.elevation:
            e.add_to(s)
        inputs.textures.add_to(s)
    except BaseException:
        s.close()
        raise
    return s


def select(inputs, check_images=True):
    """Texture selection only: list of dicts per parcel (fid, vegetation,
    texture path, ...), without elevation."""
    ts = _ts()
    s = ts.Scene(working_crs=inputs.working_crs)
    with s:
        p = inputs.parcels
        s.add_parcels(p.wkb, p.fid, p.veg_names, p.areas, crs=p.crs)
        inputs.textures.add_to(s)
        s.select_textures(unused_type=inputs.unused_type, check_images=check_images)
        return s.selection()


def build_scene(inputs, methods=("flatten",), params=None, progress=None):
    """Build every stage a render of ``methods`` needs.

    Returns
    -------
    terrascene.Scene
        With selection, TIN, texture coordinates for each method, prepared
        for rendering (so several threads may render it).
    """
    params = params or RenderParams()
    _tick(progress, 0.0, "input")
    s = new_scene(inputs)
    try:
        # one library call: selection, TIN, each mapping, prepared; its
        # progress is split by the stages' measured costs
        s.run(list(dict.fromkeys(methods)), progress=progress, unused_type=inputs.unused_type,
              flatten={"scale": params.scale, "metres_per_repeat": params.metres_per_repeat})
    except BaseException:
        s.close()
        raise
    return s


def build_share(inputs_scene, methods, params, renders=1):
    """The share of one progress bar that building takes before ``renders``
    renders of ``params`` (the library's cost model, trs_estimate_seconds)."""
    b = inputs_scene.estimate_seconds(list(dict.fromkeys(methods)))
    r = inputs_scene.estimate_seconds(render=render_options(params), build=False) * renders
    return b / (b + r) if b + r > 0 else 0.9


def view_of(camera):
    """The bindings' View of a camera request dict (None: nothing asked).

    Keys as ``trs_view``'s fields (azimuth, tilt, distance, target, vfov,
    zoom, pos, look, up, ortho, ortho_extent); missing or None = not asked:
    the library's policy (trs_view_camera) fills them, the defaults live there."""
    ts = _ts()
    fields = {k: v for k, v in (camera or {}).items() if v is not None}
    return ts.View(**fields)


def camera_for(scene, params):
    """The Camera of ``params.camera`` (a view request dict; None: the default view)."""
    aspect = params.width / float(params.height)
    return scene.view_camera(view_of(params.camera), aspect)


def render_options(params):
    ts = _ts()
    return ts.RenderOptions(width=params.width, height=params.height, spp=params.spp,
                            method=params.method, sun_azimuth=params.sun_azimuth,
                            sun_altitude=params.sun_altitude,
                            exaggeration=params.exaggeration, shadows=int(params.shadows),
                            outlines=int(params.outlines), preview=int(params.preview),
                            composite_sky=0 if params.transparent else 1,
                            shade=getattr(params, "shade", "texture") or "texture")


def render(scene, params, camera=None, progress=None, rgba=None, fid=None):
    """Render one view; returns the bindings' RenderResult (rgba, depth, fid, tri)."""
    cam = camera if camera is not None else camera_for(scene, params)
    opts = render_options(params)
    return scene.render(cam, opts, rgba=rgba, fid=fid, buffers=("rgba", "fid"),
                        progress=progress)


def stretch_scale():
    """The stops of the library's one stretch colour scale as
    [(l2, (r, g, b))] (the bindings' ``stretch_scale``, i.e.
    trs_stretch_scale_stop), or None when the loaded library predates it."""
    try:
        import terrascene
        return list(terrascene.stretch_scale()["stops"]) or None
    except (ImportError, AttributeError, OSError):
        return None


def fmt_stretch(v):
    """A stretch figure with digits enough to tell two close ones apart:
    "1 + 2.345e-04" near 1, else 5 decimals."""
    if v is None or not math.isfinite(v):
        return "n/a"
    if abs(v - 1.0) < 1e-2:
        return "1 %s %.3e" % ("+" if v >= 1.0 else "-", abs(v - 1.0))
    return "%.5f" % v


def composite_sky(rgba, sky_top=(120, 160, 215), sky_horizon=(215, 225, 235)):
    """RGB (H, W, 3) uint8: straight-alpha ``rgba`` over a vertical sky gradient."""
    h = rgba.shape[0]
    t = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    sky = (np.asarray(sky_top, np.float32) * (1 - t) + np.asarray(sky_horizon, np.float32) * t)
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    rgb = rgba[..., :3].astype(np.float32) * a + sky * (1.0 - a)
    out = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    hit = rgba[..., 3] == 255
    out[hit] = rgba[hit, :3]
    return out


def sky_of(result):
    o = result.options
    return tuple(o.sky_top), tuple(o.sky_horizon)


def to_qimage(arr):
    """QImage (deep copy) from (H, W, 3) or (H, W, 4) uint8."""
    from qgis.PyQt.QtGui import QImage
    a = np.ascontiguousarray(arr)
    h, w, c = a.shape
    fmt = QImage.Format_RGB888 if c == 3 else QImage.Format_RGBA8888
    img = QImage(a.data, w, h, a.strides[0], fmt)
    return img.copy()


IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF"}


def save_image(arr, path):
    """Write (H, W, 3|4) uint8 to PNG/JPEG/TIFF by extension; raises OSError."""
    ext = os.path.splitext(path)[1].lower()
    fmt = IMAGE_FORMATS.get(ext)
    if fmt is None:
        raise OSError("cannot write '%s': use .png, .jpg or .tif" % path)
    if fmt == "JPEG" and arr.shape[2] == 4:
        arr = arr[..., :3]
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise OSError("cannot write '%s': folder %s does not exist" % (path, d))
    img = to_qimage(arr)
    if not img.save(path, fmt, 92 if fmt == "JPEG" else -1):
        raise OSError("cannot write image '%s'" % path)
    return path


def write_ortho_geotiff(scene, params, path, progress=None):
    """Orthographic top-down render of the scene written as an RGBA GeoTIFF
    (square pixels, width = params.width) with the working CRS."""
    info = scene.info()
    xmin, ymin, xmax, ymax = info.extent
    w = max(1, int(params.width))
    px = (xmax - xmin) / w
    h = max(1, int(round((ymax - ymin) / px)))
    cam = scene.camera_ortho(None)
    ext = tuple(cam.ortho_extent)
    p = params.copy(width=w, height=h, camera=None)
    res = scene.render(cam, render_options(p), buffers=("rgba",), progress=progress)
    ts = _ts()
    gt = (ext[0], (ext[2] - ext[0]) / w, 0.0, ext[3], 0.0, -(ext[3] - ext[1]) / h)
    try:
        ts.write_geotiff(path, res.rgba, gt, info.crs)
    except ts.TerrasceneError as exc:
        raise OSError(str(exc)) from None
    return path


def texture_values(selection):
    """{fid: absolute texture path} from a selection list."""
    return {int(r["fid"]): os.path.abspath(r["texture"]) if r["texture"] else r["texture"]
            for r in selection}


# -- animation ------------------------------------------------------------------------
def orbit_views(view, frames, degrees=360.0):
    """``frames`` view requests orbiting ``view`` (a request dict with at
    least azimuth) by ``degrees`` in equal steps (the last step does not
    repeat the first frame of a full turn)."""
    base = dict(view or {})
    az0 = float(base.get("azimuth", 0.0))
    out = []
    for k in range(int(frames)):
        v = dict(base)
        v["azimuth"] = (az0 + degrees * k / float(frames)) % 360.0
        out.append(v)
    return out


def path_views(keys, frames_per_segment=24):
    """View requests along a path of saved views ``keys`` (explicit requests:
    azimuth, tilt, distance, target, vfov): ``frames_per_segment`` steps
    between consecutive keys (azimuth the short way round, distance
    geometric, the rest linear), ending on the last key exactly."""
    keys = [dict(k) for k in keys]
    if len(keys) < 2:
        raise ValueError("a camera path needs at least 2 saved views (%d given)" % len(keys))
    out = []
    n = max(1, int(frames_per_segment))
    for a, b in zip(keys, keys[1:]):
        da = ((float(b["azimuth"]) - float(a["azimuth"]) + 180.0) % 360.0) - 180.0
        for k in range(n):
            t = k / float(n)
            v = {"azimuth": (float(a["azimuth"]) + da * t) % 360.0,
                 "tilt": float(a["tilt"]) + (float(b["tilt"]) - float(a["tilt"])) * t,
                 "distance": float(a["distance"]) * (float(b["distance"]) /
                                                     float(a["distance"])) ** t,
                 "target": tuple(float(x) + (float(y) - float(x)) * t
                                 for x, y in zip(a["target"], b["target"])),
                 "vfov": float(a.get("vfov", 45.0)) + (float(b.get("vfov", 45.0)) -
                                                       float(a.get("vfov", 45.0))) * t}
            out.append(v)
    out.append({k: (tuple(v) if isinstance(v, (list, tuple)) else v)
                for k, v in keys[-1].items() if k in ("azimuth", "tilt", "distance",
                                                      "target", "vfov")})
    return out


def render_frames(scene, params, views, folder, progress=None, stem="frame", paths=None):
    """Render one image per view request into ``folder`` (PNG, numbered from
    0000); ``progress(fraction, stage)`` returning False cancels (raises the
    bindings' CancelledError).  Returns the list of paths (``paths``, when
    given, receives them as they are written).  Memory: one frame at a time."""
    ts = _ts()
    if not os.path.isdir(folder):
        raise OSError("cannot write frames: folder %s does not exist" % folder)
    paths = [] if paths is None else paths
    n = len(views)
    for k, v in enumerate(views):
        if progress is not None and progress(k / float(max(1, n)), "frame %d" % k) is False:
            raise ts.CancelledError("cancelled", 7, "animation")
        p = params.copy(camera=v)
        res = render(scene, p, progress=None if progress is None else Stage(
            progress, k / float(n), (k + 1) / float(n)))
        rgb = res.rgba[..., :3] if res.options.composite_sky else \
            composite_sky(res.rgba, *sky_of(res))
        path = os.path.join(folder, "%s_%04d.png" % (stem, k))
        save_image(rgb, path)
        paths.append(path)
    return paths


def write_gif(paths, out, fps=12.0):
    """An animated GIF (looping) of the PNG ``paths``, written by the
    library (``terrascene.Animation``: trs_animation_*, OpenImageIO's GIF
    writer; the file replaces ``out`` only when complete); raises OSError
    when the write fails."""
    import terrascene
    if not paths:
        raise OSError("cannot write '%s': no frames" % out)
    d = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(d):
        raise OSError("cannot write '%s': folder %s does not exist" % (out, d))
    try:
        first = terrascene.read_image(paths[0])
        h, w = first.shape[:2]
        with terrascene.Animation(out, w, h, fps=fps) as anim:
            for k, p in enumerate(paths):
                img = first if k == 0 else terrascene.read_image(p)
                if img.shape[:2] != (h, w):
                    raise OSError("frame '%s' is %d x %d, the first %d x %d"
                                  % (p, img.shape[1], img.shape[0], w, h))
                anim.add(img)
    except terrascene.TerrasceneError as exc:
        raise OSError("cannot write the animated GIF '%s': %s" % (out, exc)) from None
    return out
