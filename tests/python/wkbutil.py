"""Independent helpers for the tests: WKB writer, tiny texture PNGs."""
import struct
import zlib


def polygon_wkb(rings, z=None):
    """ISO WKB Polygon (type 3, or 1003 with z) from rings of (x, y) tuples
    (closed here)."""
    out = [struct.pack("<BII", 1, 1003 if z is not None else 3, len(rings))]
    for ring in rings:
        pts = list(ring) + [ring[0]]
        out.append(struct.pack("<I", len(pts)))
        for p in pts:
            out.append(struct.pack("<ddd", p[0], p[1], z) if z is not None
                       else struct.pack("<dd", p[0], p[1]))
    return b"".join(out)


def multipolygon_wkb(polys):
    out = [struct.pack("<BII", 1, 6, len(polys))]
    out.extend(polygon_wkb(p) for p in polys)
    return b"".join(out)


def square(x0, y0, s):
    return [(x0, y0), (x0 + s, y0), (x0 + s, y0 + s), (x0, y0 + s)]


def write_png(path, w, h, rgb):
    """Solid-colour RGB PNG written with zlib only."""
    raw = b"".join(b"\x00" + bytes(rgb) * w for _ in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                 + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return path
