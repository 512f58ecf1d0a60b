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
