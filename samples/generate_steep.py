#!/usr/bin/python3
# terrascene steep sample generator (issue 14).  GPL-2.0-or-later.
#
#   /usr/bin/python3 samples/generate_steep.py samples/steep
#
# Writes, deterministically (fixed seeds, Python standard library only, no
# clock, no float formatting; the GeoPackage writer of samples/generate.py),
# into the given folder:
#
#   parcels.gpkg    layer `parcels`, MultiPolygon, EPSG:32638: 29 fields on
#                   20-40 degree slopes in hill country (UTM 38N, near
#                   Amadiya): both sides of a valley, contour terraces up its
#                   east side, vineyards around a volcanic cone on the
#                   plateau, a flat field on the valley floor for contrast;
#                   wheat/barley/vineyard/unused areas in square metres
#   elevation.gpkg  layer `elevation`, PointZ (+ a `z` field): a jittered
#                   10 m grid of ground points
#   textures.csv    id,vegetation,path: the images of samples/hilla/textures
#                   (vineyard rows: corn.png), so nothing is duplicated
#
# Where projection's smearing is plain to see: on a 30 degree slope draping
# from above stretches the texture by 1/cos 30 = 1.155 across the slope;
# flattening keeps it isometric.  See samples/README.md.

import math
import os
import random
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate as G  # noqa: E402  (the GeoPackage writer)

E0 = 352000.0            # local (0, 0) in UTM 38N: hill country near Amadiya
N0 = 4102000.0
SIZE = 900.0             # the scene: [0, SIZE] x [0, SIZE] local metres
SEED = 20261221
VEG = ('wheat', 'barley', 'vineyard', 'unused')

AXIS_X = 300.0           # the valley's axis (at y = 0; it bends a little)
FLOOR = 14.0             # half width of the flat valley floor
WEST = math.tan(math.radians(26.0))   # valley sides
EAST = math.tan(math.radians(31.0))
PLATEAU_X = 620.0        # the east side ends on a plateau here
CONE = (770.0, 470.0, 150.0, 100.0)   # centre x, y, base radius, height (33.7 deg)


def axis_x(y):
    return AXIS_X + 18.0 * math.sin(y / 260.0)


def cone_dz(x, y):
    cx, cy, rb, h = CONE
    r = math.hypot(x - cx, y - cy)
    if r >= rb:
        return 0.0
    z = h * (1.0 - r / rb)
    if r < 12.0:                      # a rounded crater rim, not a spike
        z = h * (1.0 - 12.0 / rb) - 0.5 * (12.0 - r) ** 2 / 24.0 + 3.0 * (1 - r / 12.0)
    return z


def terrain_z(x, y):
    d = x - axis_x(y)
    if abs(d) <= FLOOR:
        z = 400.0 + 0.02 * (y - 450.0) * 0.1
    elif d < 0:
        z = 400.0 + WEST * (-d - FLOOR)
    else:
        run = min(d, PLATEAU_X - axis_x(y)) - FLOOR
        z = 400.0 + EAST * run + 0.03 * max(0.0, d - (PLATEAU_X - axis_x(y)))
    # gentle undulation so no slope is a perfect plane
    z += 1.2 * math.sin(x / 47.0 + 0.7) * math.cos(y / 61.0) + 0.02 * (y - 450.0)
    return z + cone_dz(x, y)


def make_points():
    rng = random.Random(SEED + 1)
    pts = []
    step = 10.0
    n = int(SIZE / step) + 3
    for i in range(-1, n - 1):
        for j in range(-1, n - 1):
            x = G.r2(i * step + rng.uniform(-3.0, 3.0))
            y = G.r2(j * step + rng.uniform(-3.0, 3.0))
            pts.append((x, y, G.r2(terrain_z(x, y))))
    return pts


def quad(x0, x1, y0, y1, bend=True, n=6):
    """A field between two lines parallel to the valley axis (x offsets from
    it, x0 < x1) from y0 to y1 (south to north), counter-clockwise."""
    south = [(axis_x(y0) + x0 + (x1 - x0) * k / 2.0, y0) for k in range(3)]
    east = [(axis_x(y0 + (y1 - y0) * k / n) + x1, y0 + (y1 - y0) * k / n) for k in range(1, n)]
    north = [(axis_x(y1) + x1 - (x1 - x0) * k / 2.0, y1) for k in range(3)]
    west = [(axis_x(y1 - (y1 - y0) * k / n) + x0, y1 - (y1 - y0) * k / n) for k in range(1, n)]
    ring = [(G.r2(x), G.r2(y)) for x, y in south + east + north + west]
    return ring + [ring[0]]


def wedge(r0, r1, a0, a1):
    """A vineyard: the annulus sector r0..r1, a0..a1 (degrees) around the cone."""
    cx, cy = CONE[0], CONE[1]
    steps = max(2, int(abs(a1 - a0) / 6.0))
    outer = [(cx + r1 * math.cos(math.radians(a0 + (a1 - a0) * k / steps)),
              cy + r1 * math.sin(math.radians(a0 + (a1 - a0) * k / steps))) for k in range(steps + 1)]
    inner = [(cx + r0 * math.cos(math.radians(a1 - (a1 - a0) * k / steps)),
              cy + r0 * math.sin(math.radians(a1 - (a1 - a0) * k / steps))) for k in range(steps + 1)]
    ring = [(G.r2(x), G.r2(y)) for x, y in outer + inner]
    return ring + [ring[0]]


def make_parcels(rng):
    parcels = []
    # west side of the valley (26 degrees): two columns of fields
    for (x0, x1) in ((-270.0, -150.0), (-140.0, -22.0)):
        y = 40.0
        while y < 820.0:
            h = rng.uniform(120.0, 170.0)
            y1 = min(860.0, y + h)
            parcels.append(('barley', 'Valley field', quad(x0, x1, y, y1)))
            y = y1 + 8.0
    # the valley floor (flat): one long field
    parcels.append(('wheat', 'Valley floor field', quad(-FLOOR + 2.0, FLOOR - 2.0, 60.0, 840.0,
                                                         n=12)))
    # east side (31 degrees): contour terraces, 45-55 m up the slope each
    x = FLOOR + 6.0
    while x < 300.0:
        w = rng.uniform(45.0, 55.0)
        x1 = min(x + w, 305.0)
        y = 30.0
        while y < 820.0:
            h = rng.uniform(220.0, 300.0)
            y1 = min(870.0, y + h)
            parcels.append(('wheat', 'Hillside terrace', quad(x, x1, y, y1, n=8)))
            y = y1 + 6.0
        x = x1 + 5.0
    # vineyards on the cone (34 degrees): sectors of an annulus
    a = 0.0
    while a < 359.0:
        da = rng.uniform(50.0, 70.0)
        a1 = min(360.0, a + da)
        if 360.0 - a1 < 20.0:
            a1 = 360.0
        parcels.append(('vineyard', 'Cone vineyard', wedge(22.0, 138.0, a + 1.0, a1 - 1.0)))
        a = a1
    out = []
    for k, (veg, name, ring) in enumerate(parcels):
        area = abs(G.ring_area(ring))
        v = {t: 0.0 for t in VEG}
        v[veg] = G.r2(area * rng.uniform(0.80, 0.95))
        v['unused'] = G.r2(area - v[veg])
        out.append({'fid': k + 1, 'name': '%s %d' % (name, k + 1), 'rings': [[ring]], 'veg': v})
    return out


def write_parcels(path, parcels):
    xs = [E0 + x for p in parcels for poly in p['rings'] for rg in poly for (x, _) in rg]
    ys = [N0 + y for p in parcels for poly in p['rings'] for rg in poly for (_, y) in rg]
    db = G.gpkg_open(path)
    G.gpkg_layer(db, 'parcels', 'MULTIPOLYGON', 0,
                 [('name', 'TEXT')] + [(t, 'REAL') for t in VEG],
                 'Fields on 20-40 degree slopes: valley sides, hillside terraces, cone '
                 'vineyards (synthetic, terrascene steep sample); areas in square metres',
                 (min(xs), min(ys), max(xs), max(ys)))
    for p in parcels:
        ex = [E0 + x for poly in p['rings'] for (x, _) in poly[0]]
        ey = [N0 + y for poly in p['rings'] for (_, y) in poly[0]]
        blob = G.gpkg_header(G.SRS_ID, (min(ex), max(ex), min(ey), max(ey))) + \
            G.wkb_multipolygon(p['rings'])
        v = p['veg']
        db.execute('INSERT INTO parcels VALUES (?,?,?,?,?,?,?)',
                   (p['fid'], blob, p['name'], v['wheat'], v['barley'], v['vineyard'],
                    v['unused']))
    G.gpkg_close(db)


def write_elevation(path, pts):
    db = G.gpkg_open(path)
    G.gpkg_layer(db, 'elevation', 'POINT', 1, [('z', 'REAL')],
                 'Ground elevation points (m), synthetic hill country: valley, terraced '
                 'hillside, plateau with a cone',
                 (E0 + min(p[0] for p in pts), N0 + min(p[1] for p in pts),
                  E0 + max(p[0] for p in pts), N0 + max(p[1] for p in pts)))
    db.executemany('INSERT INTO elevation VALUES (?,?,?)',
                   [(k + 1, G.gpkg_header(G.SRS_ID, None) + G.wkb_pointz(x, y, z), z)
                    for k, (x, y, z) in enumerate(pts)])
    G.gpkg_close(db)


def main(argv):
    if len(argv) != 2:
        sys.stderr.write('usage: %s OUTDIR\n' % argv[0])
        return 2
    outdir = argv[1]
    os.makedirs(outdir, exist_ok=True)
    G.E0, G.N0 = E0, N0          # the WKB writers place local metres at this origin
    parcels = make_parcels(random.Random(SEED))
    write_parcels(os.path.join(outdir, 'parcels.gpkg'), parcels)
    pts = make_points()
    write_elevation(os.path.join(outdir, 'elevation.gpkg'), pts)
    with open(os.path.join(outdir, 'textures.csv'), 'w', newline='\n') as f:
        f.write('id,vegetation,path\n1,wheat,../hilla/textures/wheat.png\n'
                '2,barley,../hilla/textures/barley.png\n3,vineyard,../hilla/textures/corn.png\n'
                '4,unused,../hilla/textures/soil.png\n')
    sys.stderr.write('generate_steep.py: %d parcels, %d elevation points in %s\n'
                     % (len(parcels), len(pts), outdir))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
