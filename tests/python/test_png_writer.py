"""The PNG writer on zlib (core/src/io_png.c, reached by trs_image_write for
a .png path): every pixel comes back exactly through Pillow, an independent
reader (which also checks every chunk's CRC), for grey, RGB and RGBA with
random straight alpha, 1-pixel and long thin images, noise (filters that do
not pay) and smooth gradients (filters that do), and an image larger than
one IDAT chunk; and writing it maps no OpenImageIO (the image module).

Run: /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/python/test_png_writer.py
GPL-2.0-or-later."""
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "bindings", "python"))

pytest.importorskip("PIL")


def images():
    rng = np.random.default_rng(5)
    yield "noise_rgba", rng.integers(0, 256, size=(41, 67, 4), dtype=np.uint8)
    yield "noise_rgb", rng.integers(0, 256, size=(17, 5, 3), dtype=np.uint8)
    yield "grey", rng.integers(0, 256, size=(9, 13, 1), dtype=np.uint8)
    yield "one_pixel", np.array([[[200, 10, 30, 7]]], dtype=np.uint8)
    yield "one_row", rng.integers(0, 256, size=(1, 1000, 3), dtype=np.uint8)
    yield "one_column", rng.integers(0, 256, size=(700, 1, 4), dtype=np.uint8)
    y, x = np.mgrid[0:300, 0:410]
    sky = np.stack([(x * 255) // 409, (y * 255) // 299, (x + y) % 256], axis=-1).astype(np.uint8)
    yield "gradient", sky
    # > 256 kB of compressed data: several IDAT chunks
    yield "big_noise", rng.integers(0, 256, size=(420, 380, 3), dtype=np.uint8)


@pytest.mark.parametrize("name,img", list(images()), ids=[n for n, _ in images()])
def test_png_round_trips_through_pillow(tmp_path, name, img):
    from PIL import Image
    import terrascene as ts
    p = tmp_path / (name + ".png")
    ts.write_image(p, img)
    raw = p.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    im = Image.open(p)
    im.load()
    want_mode = {1: "L", 3: "RGB", 4: "RGBA"}[img.shape[2]]
    assert im.mode == want_mode and im.size == (img.shape[1], img.shape[0])
    got = np.asarray(im)
    if got.ndim == 2:
        got = got[..., None]
    assert (got == img).all(), int(np.abs(got.astype(int) - img).max())
    # every chunk's CRC, independently of Pillow; IDAT inflates to one
    # filter byte + one row per row
    pos, idat, types = 8, b"", []
    while pos < len(raw):
        n, = struct.unpack(">I", raw[pos:pos + 4])
        typ, data = raw[pos + 4:pos + 8], raw[pos + 8:pos + 8 + n]
        crc, = struct.unpack(">I", raw[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(typ + data) == crc, typ
        types.append(typ)
        if typ == b"IDAT":
            idat += data
        pos += 12 + n
    assert types[0] == b"IHDR" and types[-1] == b"IEND"
    rows = zlib.decompress(idat)
    h, w, c = img.shape
    assert len(rows) == h * (w * c + 1)
    assert set(rows[:: w * c + 1]) <= {0, 1, 2, 3, 4}
    if name == "big_noise":
        assert types.count(b"IDAT") > 1


def test_png_writing_maps_no_openimageio(tmp_path):
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import numpy as np, terrascene as ts\n"
            "ts.write_image(sys.argv[2], np.zeros((4, 5, 3), np.uint8))\n"
            "print(sum('libterrascene_image' in l or 'OpenImageIO' in l for l in open('/proc/self/maps')))\n")
    r = subprocess.run([sys.executable, "-c", code, os.path.join(ROOT, "bindings", "python"),
                        str(tmp_path / "z.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip() == "0"


def _idat_stream(raw):
    pos, idat = 8, b""
    while pos < len(raw):
        n, = struct.unpack(">I", raw[pos:pos + 4])
        if raw[pos + 4:pos + 8] == b"IDAT":
            idat += raw[pos + 8:pos + 8 + n]
        pos += 12 + n
    return idat


@pytest.mark.parametrize("threads", [1, 2, 3, 8])
def test_png_deflated_in_parallel_segments_reads_back_everywhere(tmp_path, threads):
    """Several threads deflate independent segments behind one zlib header
    (io_png.c): the file is one valid zlib stream (Python's zlib, which
    checks the Adler-32 the writer combined from the segments'), and
    Pillow, GDAL and OpenImageIO, three independent PNG readers, each give
    back every pixel, for each thread count; an image of 1.9 MB of rows
    makes several segments (about 512 kB each) and several rounds."""
    from PIL import Image
    from osgeo import gdal
    import terrascene as ts
    rng = np.random.default_rng(11 + threads)
    h, w = 613, 1031
    y, x = np.mgrid[0:h, 0:w]
    # a render-like image: smooth sky over noisy ground, flat runs between
    img = np.stack([(x * 255) // (w - 1), (y * 255) // (h - 1), (x ^ y) & 255], axis=-1).astype(np.uint8)
    ground = y > h // 3
    img[ground] = rng.integers(0, 256, size=(int(ground.sum()), 3), dtype=np.uint8)
    img[100:140, 200:900] = (10, 200, 30)
    ts.set_threads(threads)
    try:
        p = tmp_path / "par.png"
        ts.write_image(p, img)
    finally:
        ts.set_threads(0)
    raw = p.read_bytes()
    rows = zlib.decompress(_idat_stream(raw))  # raises on a bad stream or Adler-32
    assert len(rows) == h * (w * 3 + 1)
    im = Image.open(p)
    im.load()
    assert (np.asarray(im) == img).all()
    ds = gdal.Open(str(p))
    assert ds is not None and (ds.RasterXSize, ds.RasterYSize, ds.RasterCount) == (w, h, 3)
    got = np.stack([ds.GetRasterBand(b + 1).ReadAsArray() for b in range(3)], axis=-1)
    ds = None
    assert (got == img).all()
    got = ts.read_image(p)  # trs_image_read: OpenImageIO's PNG reader (libpng)
    assert (got[..., :3] == img).all() and (got[..., 3] == 255).all()


def test_png_parallel_file_is_the_same_image_for_any_thread_count(tmp_path):
    """One thread or eight: the same filtered rows (a segment's first row
    is filtered against the image's row above it), so the inflated stream
    is byte-identical."""
    import terrascene as ts
    rng = np.random.default_rng(3)
    img = rng.integers(0, 40, size=(700, 900, 4), dtype=np.uint8)
    streams = []
    for threads in (1, 8):
        ts.set_threads(threads)
        try:
            p = tmp_path / ("t%d.png" % threads)
            ts.write_image(p, img)
        finally:
            ts.set_threads(0)
        streams.append(zlib.decompress(_idat_stream(p.read_bytes())))
    assert streams[0] == streams[1]


def test_png_of_more_segments_than_one_batch_reads_back(tmp_path):
    """2400 x 2500 RGB is 18 MB of rows: 36 segments, more than one batch
    of 32 (io_png.c writes a batch, then deflates the next), on 3 threads:
    one valid zlib stream, every pixel back through Pillow."""
    from PIL import Image
    import terrascene as ts
    h, w = 2500, 2400
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([(x * 7 + y) & 255, (y * 3) & 255, ((x // 16) ^ (y // 16)) & 255], axis=-1).astype(np.uint8)
    img[1200:1300] = np.random.default_rng(2).integers(0, 256, size=(100, w, 3), dtype=np.uint8)
    ts.set_threads(3)
    try:
        p = tmp_path / "batches.png"
        ts.write_image(p, img)
    finally:
        ts.set_threads(0)
    rows = zlib.decompress(_idat_stream(p.read_bytes()))
    assert len(rows) == h * (w * 3 + 1)
    im = Image.open(p)
    im.load()
    assert (np.asarray(im) == img).all()
